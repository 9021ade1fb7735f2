"""The elastic membrane: parameters, presets, bare shape and vehicle heights.

The sheet obeys ``Laplacian Z = (1 + P~) / lam`` inside the circular frame of
radius ``R`` (paper S9), ``P~`` the vehicles' areal density over the sheet's.
``Z = 0`` on the frame; with a rigid central cap of radius ``R0`` pushed to
depth ``D``, ``Z = -D`` on the cap's rim (paper S8.1). Lengths in metres,
masses in kilograms.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import warnings

import numpy as np

from . import greens

PAPER_RADIUS = 1.2  # m, frame radius (paper: "Active agent on membrane")
PAPER_LAM = 6.5  # m, membrane constant (paper S8.1)
PAPER_AREAL_DENSITY = 0.137  # kg/m^2 (paper S9)
PAPER_CAP_RADIUS = 0.05  # m

SLOPE_MODELS = tuple(greens.SLOPE_WEIGHTS)  # ("tilt", "height-profile"): declared in physics.greens
SLOPE_MODEL_DOCS = greens.SLOPE_DOCS

PRESETS: dict[str, dict[str, float]] = {
    **{
        f"paper-D{label}": dict(
            radius=PAPER_RADIUS,
            lam=PAPER_LAM,
            areal_density=PAPER_AREAL_DENSITY,
            cap_radius=PAPER_CAP_RADIUS,
            depression=depth,
        )
        for label, depth in (("5.3", 0.053), ("9.6", 0.096), ("13.9", 0.139), ("17", 0.17))
    },
    "paper-flat": dict(radius=PAPER_RADIUS, lam=PAPER_LAM, areal_density=PAPER_AREAL_DENSITY),
}


def _require(name: str, value: float, ok: bool, allowed: str) -> None:
    if not ok:
        raise ValueError(f"{name} = {value!r} is not allowed: {allowed}")


def _finite(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not allowed: must be a real number") from None
    _require(name, value, math.isfinite(value), "must be finite")
    return value


@dataclasses.dataclass(frozen=True)
class Membrane:
    """A circular elastic sheet, optionally pushed down by a central cap.

    Parameters
    ----------
    radius : float
        Frame radius R (m).
    lam : float
        Membrane constant lambda (m): ``Laplacian Z = 1 / lam`` under self-weight
        (paper S8.1; 6.5 m in the paper).
    areal_density : float
        Membrane areal density sigma (kg/m^2; 0.137 in the paper).
    cap_radius : float
        Radius R0 of the rigid central cap (m); 0 for a sheet without one.
    depression : float
        Depth D of the cap below the frame (m); 0 without a cap.
    green : {"exact", "disc"}
        Green's function through which the vehicles load the sheet. "exact"
        (default): that of the actual domain, the annulus when there is a
        cap, so the cap pins the vehicles' dents. "disc": the disc's image
        charges even with a cap, the paper's model (eq. analSlnMem on top of
        the bare shape of eq. freeSln); then the heights are not the rim mean
        of a solution with the cap, and ``fem`` does not reproduce them.
    slope : {"tilt", "height-profile"}
        The slope that turns a vehicle (and that its tilt controller reads).
        "tilt" (default): the tilt of the loaded sheet under it, bare slope
        plus the other vehicles' dents plus the field-point gradient of its
        own dent's image part, half of ``d/dx_i H(x_i, x_i)``.
        "height-profile": the gradient of its height z_i(x_i) with respect to
        its own position, the paper's model (Fig. 6a, eq. analSlnMem), which
        counts that image term in full. Heights are the same in both;
        docs/membrane.md derives the difference.
    """

    radius: float
    lam: float
    areal_density: float
    cap_radius: float = 0.0
    depression: float = 0.0
    green: str = "exact"
    slope: str = "tilt"

    def __post_init__(self):
        _require("green", self.green, self.green in ("exact", "disc"), "'exact' or 'disc'")
        _require("slope", self.slope, self.slope in SLOPE_MODELS,
                 " or ".join(repr(m) for m in SLOPE_MODELS))
        for field in dataclasses.fields(self):
            if field.name not in ("green", "slope"):
                object.__setattr__(self, field.name, _finite(field.name, getattr(self, field.name)))
        for name in ("radius", "lam", "areal_density"):
            value = getattr(self, name)
            _require(name, value, value > 0, "must be > 0")
        _require("cap_radius", self.cap_radius, 0 <= self.cap_radius < self.radius,
                 f"must satisfy 0 <= cap_radius < radius = {self.radius}")
        if self.cap_radius == 0:
            _require("depression", self.depression, self.depression == 0,
                     "must be 0 without a cap (set cap_radius > 0)")
        sheets = {model: greens.sheet_array(self.radius, self.lam, self.areal_density, self.cap_radius,
                                            self.depression, self.green == "disc", model)
                  for model in SLOPE_MODELS}
        object.__setattr__(self, "_sheets", sheets)
        object.__setattr__(self, "_sheet", sheets[self.slope])

    # -- construction -------------------------------------------------------
    @classmethod
    def preset(cls, name: str, **overrides) -> "Membrane":
        """A named membrane of the paper, with any parameter overridden.

        Names: ``paper-D5.3``, ``paper-D9.6``, ``paper-D13.9``, ``paper-D17``
        (cap of 5 cm pushed to D = 5.3 ... 17 cm) and ``paper-flat`` (no cap).
        """
        if name not in PRESETS:
            near = difflib.get_close_matches(str(name), PRESETS, n=1)
            raise ValueError(f"preset = {name!r} is not allowed: choose one of {', '.join(PRESETS)}"
                             + (f" (did you mean {near[0]!r}?)" if near else ""))
        unknown = set(overrides) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError(f"unknown membrane parameter(s) {sorted(unknown)}: "
                             f"allowed are {[f.name for f in dataclasses.fields(cls)]}")
        return cls(**{**PRESETS[name], **overrides})

    def replace(self, **changes) -> "Membrane":
        """A copy with some parameters changed."""
        return dataclasses.replace(self, **changes)

    # -- derived ------------------------------------------------------------
    @property
    def sheet(self) -> np.ndarray:
        """The packed parameter array the compiled core reads (read-only copy)."""
        return self._sheet.copy()

    @property
    def has_cap(self) -> bool:
        return self.cap_radius > 0

    @property
    def log_coefficient(self) -> float:
        """C1 (m) of paper eq. freeSln, written as the coefficient of log(r/R)."""
        return float(self._sheet[greens.C_LOG])

    # -- bare sheet ---------------------------------------------------------
    def bare_height(self, x, y):
        """Height Z (m) of the unloaded sheet at (x, y) (m), vectorised.

        ``Z = (r^2 - R^2) / (4 lam) + C1 log(r / R)`` (paper eq. freeSln);
        ``C1 = 0`` on the disc. Points on the cap give ``-D``; points outside
        the frame raise ValueError.
        """
        r = np.hypot(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        self._check_radii("r", r)
        r = np.clip(r, self.cap_radius, self.radius)
        z = (r**2 - self.radius**2) / (4 * self.lam)
        if self.has_cap:
            z = z + self.log_coefficient * np.log(r / self.radius)
        return z

    def bare_height_grid(self, n: int = 161):
        """The unloaded sheet over the frame's square [-R, R]^2 on an n x n
        grid: ``(g, Z)``, ``g`` (n,) the coordinates (m) along x and along y,
        ``Z`` (n, n) the height (m) at ``(x, y) = (g[j], g[i])``, NaN outside
        the frame (the background of the paths figure,
        :func:`rubbersheet.plot.paths_figure`)."""
        g = np.linspace(-self.radius, self.radius, n)
        r = np.hypot(*np.meshgrid(g, g))
        return g, np.where(r <= self.radius, self.bare_height(np.minimum(r, self.radius), 0 * r), np.nan)

    def bare_slope(self, r):
        """dZ/dr of the unloaded sheet at radius r (m), vectorised."""
        r = np.asarray(r, dtype=float)
        self._check_radii("r", r)
        slope = r / (2 * self.lam)
        if self.has_cap:
            slope = slope + self.log_coefficient / np.maximum(r, self.cap_radius)
        return slope

    def _check_radii(self, name, r):
        # points on the frame computed in floating point may sit 1e-16 outside
        bad = ~(np.isfinite(r) & (r <= self.radius * (1 + 1e-12)))
        if np.any(bad):
            value = float(r[bad].flat[0]) if r.ndim else float(r)
            raise ValueError(f"{name} = {value!r} is not allowed: points must lie within the "
                             f"frame, r <= {self.radius} m")

    # -- vehicles -----------------------------------------------------------
    def check_vehicles(self, positions, masses, radii, overlap: bool = True):
        """Validate vehicles; return float arrays (N, 2), (N,), (N,).
        ``overlap=False`` leaves out the test that no two overlap (vehicles
        that do not interact, each alone on the sheet).

        Raises ValueError naming the first offending parameter.
        """
        positions = np.array(positions, dtype=float, ndmin=2)
        if positions.size == 0:
            return np.zeros((0, 2)), np.zeros(0), np.zeros(0)
        if positions.ndim != 2 or positions.shape[1] != 2:
            raise ValueError(f"positions has shape {positions.shape}: must be (N, 2)")
        n = positions.shape[0]
        masses = np.broadcast_to(np.asarray(masses, dtype=float), (n,)).copy()
        radii = np.broadcast_to(np.asarray(radii, dtype=float), (n,)).copy()
        for name, arr in (("positions", positions), ("masses", masses), ("radii", radii)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} = {arr.tolist()!r} is not allowed: must be finite")
        for name, arr in (("masses", masses), ("radii", radii)):
            for k, value in enumerate(arr):
                _require(f"{name}[{k}]", float(value), value > 0, "must be > 0")
        r = np.hypot(positions[:, 0], positions[:, 1])
        for k in range(n):
            lo, hi = self.cap_radius + radii[k], self.radius - radii[k]
            where = "off the cap and inside the frame" if self.has_cap else "inside the frame"
            _require(f"positions[{k}] (r = {r[k]:.6g} m)", positions[k].tolist(),
                     (lo <= r[k] <= hi) if self.has_cap else r[k] <= hi,
                     f"the vehicle must lie {where}: {lo:.6g} <= r <= {hi:.6g} m"
                     if self.has_cap else f"the vehicle must lie {where}: r <= {hi:.6g} m")
        for k in range(n if overlap else 0):
            gaps = np.hypot(*(positions[k + 1:] - positions[k]).T) - radii[k + 1:] - radii[k]
            for j in np.flatnonzero(gaps < 0):
                j = j + k + 1
                raise ValueError(
                    f"positions[{k}] and positions[{j}] = {positions[k].tolist()}, "
                    f"{positions[j].tolist()} are not allowed: the vehicles overlap "
                    f"(distance {np.hypot(*(positions[j] - positions[k])):.6g} m < "
                    f"radii sum {radii[k] + radii[j]:.6g} m)")
        return positions, masses, radii

    def vehicle_heights(self, positions, masses, radii):
        """Height z_i (m) of every vehicle: the rim mean of the loaded sheet.

        Exact for non-overlapping vehicles on the disc (then it is paper eq.
        analSlnMem plus the constant ``R_v^2 / (4 lam)`` that the paper drops
        by taking the self-weight term at the centre) and on the annulus with
        the cap (Green's function by repeated images). docs/membrane.md.

        Parameters
        ----------
        positions : array (N, 2), m
        masses, radii : array (N,) or scalar, kg and m
        """
        p, m, a = self.check_vehicles(positions, masses, radii)
        return greens.coupled_heights(p, m, a, self._sheet)[0]

    def vehicle_height_gradients(self, positions, masses, radii):
        """grad z_i (dimensionless), shape (N, 2), with respect to vehicle i's
        own position, the other vehicles held fixed (analytic): the slope of
        the height profile (paper Fig. 6a, eq. analSlnMem), whatever ``slope``."""
        p, m, a = self.check_vehicles(positions, masses, radii)
        return greens.coupled_heights(p, m, a, self._sheets["height-profile"])[1]

    def vehicle_tilt_gradients(self, positions, masses, radii):
        """The gradient (dimensionless), shape (N, 2), of the surface that
        tilts each vehicle in this membrane's ``slope`` model; the tilt angle
        (rad) is ``atan |gradient|``. For "tilt" (default) the gradient of
        the plane under vehicle i, ``grad Z_bare + sum_{j != i} k_j grad_1 G(x_i, x_j)
        + k_i grad_1 H(x_i, x_i)`` (``k = m / (sigma lam)``), which differs from
        :meth:`vehicle_height_gradients` by ``-k_i grad_1 H(x_i, x_i)``, half of
        the self-image term ``k_i d/dx_i H(x_i, x_i)`` (docs/membrane.md); for
        "height-profile" the same as :meth:`vehicle_height_gradients`.

        Parameters
        ----------
        positions : array (N, 2), m
        masses, radii : array (N,) or scalar, kg and m
        """
        p, m, a = self.check_vehicles(positions, masses, radii)
        return greens.coupled_heights(p, m, a, self._sheet)[1]

    def vehicle_slopes(self, positions, masses, radii):
        """Deprecated name of :meth:`vehicle_tilt_gradients` (it returns a
        gradient vector, not a slope angle); goes in the next release."""
        warnings.warn("Membrane.vehicle_slopes is deprecated: use Membrane.vehicle_tilt_gradients "
                      "(the same gradient vectors); the old name goes in the next release",
                      DeprecationWarning, stacklevel=2)
        return self.vehicle_tilt_gradients(positions, masses, radii)

    def lone_vehicle_heights(self, points, mass, radius):
        """Height (m) and tilt gradient (N, 2, as :meth:`vehicle_tilt_gradients`) of one vehicle
        placed alone at each of many query points (N, 2): the field the
        vehicle steers by."""
        points = np.array(points, dtype=float, ndmin=2)
        for k in range(points.shape[0]):
            self.check_vehicles(points[k:k + 1], mass, radius)
        return greens.lone_heights(points, float(mass), float(radius), self._sheet)

    def height(self, points, positions=(), masses=(), radii=()):
        """Height Z (m) of the sheet loaded by the given vehicles at query
        points (M, 2); no vehicles: the bare sheet."""
        points = np.array(points, dtype=float, ndmin=2)
        r = np.hypot(points[:, 0], points[:, 1])
        self._check_radii("points", r)
        p, m, a = self.check_vehicles(positions, masses, radii)
        inside = r >= self.cap_radius
        out = np.full(points.shape[0], -self.depression)
        out[inside] = greens.field_heights(points[inside], p, m, a, self._sheet)
        return out
