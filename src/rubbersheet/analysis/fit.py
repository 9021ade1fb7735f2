"""Fitting the model to experiments.

:func:`fit_vehicle` finds the vehicle constants (C, epsilon; optionally the
membrane constant lambda and each trajectory's speed) whose simulated paths
best match measured ones: least squares on the positions, every simulation
started from its measured trajectory's first state (position and heading,
refined as nuisance parameters unless ``align="start"``). The standard errors
come from the Jacobian at the optimum, scaled by the residuals' correlation
length (analysis.apsides.correlation_length). Results are keyed by
parameter name: the shared ones in ``values``, the centre per source file,
the speed and start per trajectory.

:func:`fit_membrane` fits the bare sheet (paper S8.1, eq. freeSln) to a
measured point cloud: the centre, the height of the frame and lambda given R,
R0 and D; and reports the azimuthal spread of the heights at each radius as
a fraction of D (S8.2).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import numpy as np
import xarray as xr
from scipy.optimize import least_squares

from ..engine.fields import MembraneField
from ..engine.simulate import simulate
from ..physics.membrane import PAPER_AREAL_DENSITY, Membrane
from ..physics.speed import constant
from ..physics.vehicle import Vehicle
from .apsides import correlation_length

FITTABLE = ("C", "epsilon", "lam", "speed")
MISSING_PENALTY = 0.5  # m: residual where the simulated car has already stopped (cap or frame)


@dataclasses.dataclass(frozen=True)
class Measured:
    """One measured trajectory as the fit uses it: times from 0 (s), positions
    (n, 2) in the sheet frame (m), its start (x0, y0, heading) and speed;
    ``centre`` (m): where that frame's origin lies in its file's frame (the
    centre prepare chose)."""

    name: str
    source: str
    time: np.ndarray
    position: np.ndarray
    start: tuple[float, float, float]
    speed: float
    frame_rate: float
    centre: tuple[float, float] = (0.0, 0.0)


def measured_from_track(track: xr.Dataset, duration: Optional[float] = None) -> Measured:
    """The tracked (not interpolated) positions of a prepared track, up to
    ``duration`` seconds from its start; the start state from the smoothed
    path and velocity at the first sample; the speed its median."""
    t = track["time"].values
    t = t - t[0]
    keep = np.isfinite(track["x"].values) & np.isfinite(track["y"].values)
    if "interpolated" in track:
        keep &= ~track["interpolated"].values
    if duration is not None:
        keep &= t <= duration + 1e-9
    r0, phi0 = float(track["r"].values[0]), float(track["phi"].values[0])
    start = (r0 * math.cos(phi0), r0 * math.sin(phi0), float(track["heading"].values[0]))
    speed = track["speed"].values
    inner = np.isfinite(speed) & ~(track["edge"].values if "edge" in track else False)
    v = float(np.median(speed[inner] if inner.any() else speed[np.isfinite(speed)]))
    rate = float(track.attrs.get("frame_rate", 1.0 / np.median(np.diff(t))))
    source = str(track.attrs.get("source", ""))
    name = f"{source}[{track.attrs.get('vehicle', '')}]"
    centre = (float(track.attrs.get("centre_x", 0.0)), float(track.attrs.get("centre_y", 0.0)))
    return Measured(name, source, t[keep], np.column_stack([track["x"].values[keep], track["y"].values[keep]]),
                    start, v, rate, centre)


@dataclasses.dataclass(frozen=True)
class VehicleFit:
    """Result of :func:`fit_vehicle`, keyed by parameter name.

    ``values`` and ``se`` (standard errors): the shared parameters fitted
    (``C``, ``epsilon``, ``lam``); ``centres``: per source file, the sheet's
    centre found (``x``, ``y`` and their ``x_se``, ``y_se``, m, in the
    file's levelled frame; ``shift_x``, ``shift_y``: its move from the
    centre prepare gave; ``fitted`` False when held); ``trajectories``: per
    trajectory its ``name``, ``source``, ``speed`` (m/s; ``speed_se``,
    ``speed_fitted``) and start ``x0``, ``y0`` (m, sheet frame),
    ``heading0`` (rad) with their standard errors. Also the fitted vehicle
    and membrane, the rms position residual (m), and per trajectory the
    measured and simulated paths for the figure; ``at_bound``: the
    parameters whose estimate stopped at a bound of the search (C in
    [1e-4, 1], epsilon in [-0.9, 0.9], lam in [0.05, 1000] m, a speed within
    0.05 to 20 times the measured one, named ``speed of NAME``): not
    estimates, the data ask for more."""

    values: dict
    se: dict
    centres: list
    trajectories: list
    vehicle: Vehicle
    membrane: Membrane
    rms: float
    n: int
    correlation: float
    measured: list
    simulated: list  # (n_k, 2) positions at the measured times
    success: bool
    message: str
    evaluations: int
    at_bound: tuple = ()

    @property
    def errors(self) -> dict:
        """The old name of :attr:`se`."""
        return self.se

    def as_dict(self) -> dict:
        """JSON: an estimate at a bound of the search is null in ``values``
        (``se``, a trajectory's ``speed``) and listed in ``at_bound``, with
        where it stopped and why in ``not_estimated``."""
        stopped = set(self.at_bound)

        def estimate(name, v):
            return None if name in stopped else _num(v)

        trajectories = []
        for t in self.trajectories:
            row = {k: _num(v) if isinstance(v, float) else v for k, v in t.items()}
            if f"speed of {t['name']}" in stopped:
                row.update(speed=None, speed_se=None)
            trajectories.append(row)
        speeds = {f"speed of {t['name']}": t["speed"] for t in self.trajectories}
        not_estimated = {name: dict(stopped_at=_num(self.values.get(name, speeds.get(name, math.nan))),
                                    reason="stopped at a bound of the search: the paths ask for a value "
                                           "outside it (check the membrane and vehicle given)")
                         for name in self.at_bound}
        return dict(values={k: estimate(k, v) for k, v in self.values.items()},
                    se={k: estimate(k, v) for k, v in self.se.items()},
                    centres=[{k: _num(v) if isinstance(v, float) else v for k, v in c.items()} for c in self.centres],
                    trajectories=trajectories, rms=_num(self.rms), n=self.n, success=self.success,
                    message=self.message, evaluations=self.evaluations, at_bound=list(self.at_bound),
                    not_estimated=not_estimated)


def _num(v):
    return None if v is None or not math.isfinite(v) else float(v)


BOUND_TOLERANCE = 1e-3  # of a parameter's scale: closer to a bound than this is "at the bound"


def _simulate_paths(membrane, vehicle, measured, starts, speeds, rtol):
    field = MembraneField(membrane)
    paths = []
    for m, start, v in zip(measured, starts, speeds):
        duration = float(m.time[-1]) if m.time[-1] > 0 else 1.0 / m.frame_rate
        try:
            run = simulate(field, [vehicle], [start], duration, speeds=[constant(v)], sample_rate=m.frame_rate,
                           rtol=rtol, atol=rtol * 1e-3)
        except (RuntimeError, ValueError):  # a trial start off the sheet, or a failed integration
            paths.append(np.full((len(m.time), 2), np.nan))
            continue
        index = np.minimum(np.round(m.time * m.frame_rate).astype(int), len(run.times) - 1)
        paths.append(run.states[index, 0, :2])
    return paths


def fit_vehicle(tracks: Sequence, membrane: Membrane, vehicle: Vehicle, *,
                fit: Sequence[str] = ("C", "epsilon"), duration: Optional[float] = None,
                align: str = "fit", centre: bool = True, rtol: float = 1e-10) -> VehicleFit:
    """Fit the vehicle constants to measured trajectories.

    Parameters
    ----------
    tracks : prepared tracks (analysis.prepare.tracks) or :class:`Measured`
    membrane : the sheet they ran on (its lambda is the start of a fit of ``lam``)
    vehicle : mass and radius of the car; its C and epsilon start the fit
    fit : any of ``C``, ``epsilon``, ``lam``, ``speed`` (one per trajectory;
        otherwise each trajectory's measured median speed is used)
    duration : seconds of each trajectory to fit (default: all); short
        stretches fit faster and suffer less from slow drifts of the real car
    align : ``fit`` (start position and heading refined with the rest) or
        ``start`` (held at the measured first state)
    centre : refine the sheet's centre, one shift (m) per source file: a
        centre fitted to a short recording (analysis.prepare.fit_centre) can
        be centimetres off, and the dynamics pin it down
    """
    _check_options(fit, align)
    measured = _measured(tracks, duration)
    sources = list(dict.fromkeys(m.source for m in measured))
    table = _parameter_table(measured, sources, membrane, vehicle, fit, align, centre)
    model = _Model(measured, sources, membrane, vehicle, table.position, rtol)
    sol = least_squares(model.residual, table.start_values(), x_scale=np.array(table.scale),
                        bounds=(table.lower, table.upper), method="trf", diff_step=1e-7, xtol=1e-10, ftol=1e-12,
                        gtol=1e-12, max_nfev=200 * len(table.names))
    return _result(sol, table, model)


def _check_options(fit, align):
    """ValueError for parameters outside FITTABLE, none, or an unknown ``align``."""
    unknown = [p for p in fit if p not in FITTABLE]
    if unknown or not fit:
        raise ValueError(f"fit = {list(fit)!r} is not allowed: choose from {', '.join(FITTABLE)}")
    if align not in ("fit", "start"):
        raise ValueError(f"align = {align!r} is not allowed: 'fit' or 'start'")


def _measured(tracks, duration) -> list:
    """The tracks as :class:`Measured`, each with at least 10 tracked samples."""
    measured = [t if isinstance(t, Measured) else measured_from_track(t, duration) for t in tracks]
    if not measured:
        raise ValueError("fit: no trajectories to fit")
    for m in measured:
        if len(m.time) < 10:
            raise ValueError(f"fit: trajectory {m.name} has fewer than 10 tracked samples")
    return measured


@dataclasses.dataclass
class _Parameters:
    """The fitted parameters in the order of the search vector: name, start,
    scale and bounds of each."""

    names: list = dataclasses.field(default_factory=list)
    start: list = dataclasses.field(default_factory=list)
    scale: list = dataclasses.field(default_factory=list)
    lower: list = dataclasses.field(default_factory=list)
    upper: list = dataclasses.field(default_factory=list)

    def add(self, name, value, s, lo, hi):
        self.names.append(name)
        self.start.append(value)
        self.scale.append(s)
        self.lower.append(lo)
        self.upper.append(hi)

    @property
    def position(self) -> dict:
        """Index of each name in the search vector."""
        return {n: i for i, n in enumerate(self.names)}

    def start_values(self) -> np.ndarray:
        """The start, moved just inside the bounds."""
        return np.clip(np.array(self.start), np.array(self.lower) + 1e-12, np.array(self.upper) - 1e-12)


def _parameter_table(measured, sources, membrane, vehicle, fit, align, centre) -> _Parameters:
    """The shared parameters asked for, the centre shift per source file and
    per trajectory its speed and start, with their scales and bounds."""
    table = _Parameters()
    add = table.add
    if "C" in fit:
        add("C", vehicle.turning, 0.01, 1e-4, 1.0)
    if "epsilon" in fit:
        add("epsilon", vehicle.bias, 0.01, -0.9, 0.9)
    if "lam" in fit:
        add("lam", membrane.lam, 0.5, 0.05, 1e3)
    if centre:
        for s in range(len(sources)):
            add(f"centre_x[{s}]", 0.0, 0.001, -np.inf, np.inf)
            add(f"centre_y[{s}]", 0.0, 0.001, -np.inf, np.inf)
    for k, m in enumerate(measured):
        if "speed" in fit:
            add(f"speed[{k}]", m.speed, 0.005, 0.05 * m.speed, 20 * m.speed)
        if align == "fit":
            x0, y0, h0 = m.start
            add(f"x0[{k}]", x0, 0.001, -np.inf, np.inf)
            add(f"y0[{k}]", y0, 0.001, -np.inf, np.inf)
            add(f"heading0[{k}]", h0, 0.005, -np.inf, np.inf)
    return table


@dataclasses.dataclass
class _Model:
    """The simulated paths as a function of the search vector."""

    measured: list
    sources: list
    membrane: Membrane
    vehicle: Vehicle
    position: dict
    rtol: float

    def unpack(self, p):
        """``(vehicle, membrane, speeds, starts, shifts)`` at the search vector ``p``."""
        position, measured, sources, vehicle, membrane = (self.position, self.measured, self.sources,
                                                          self.vehicle, self.membrane)
        get = lambda key, default: p[position[key]] if key in position else default  # noqa: E731
        car = dataclasses.replace(vehicle, C=float(get("C", vehicle.turning)),
                                  epsilon=float(get("epsilon", vehicle.bias)))
        sheet = membrane.replace(lam=float(get("lam", membrane.lam))) if "lam" in position else membrane
        speeds = [float(get(f"speed[{k}]", m.speed)) for k, m in enumerate(measured)]
        shifts = [np.array([get(f"centre_x[{sources.index(m.source)}]", 0.0),
                            get(f"centre_y[{sources.index(m.source)}]", 0.0)]) for m in measured]
        starts = [(get(f"x0[{k}]", m.start[0] - shifts[k][0]), get(f"y0[{k}]", m.start[1] - shifts[k][1]),
                   get(f"heading0[{k}]", m.start[2])) for k, m in enumerate(measured)]
        return car, sheet, speeds, starts, shifts

    def residual(self, p):
        """Simulated minus measured positions (m), all trajectories, x and y
        interleaved; MISSING_PENALTY where the simulated car has stopped."""
        car, sheet, speeds, starts, shifts = self.unpack(p)
        paths = _simulate_paths(sheet, car, self.measured, starts, speeds, self.rtol)
        parts = []
        for m, path, shift in zip(self.measured, paths, shifts):
            d = (path - (m.position - shift)).ravel()
            parts.append(np.where(np.isfinite(d), d, MISSING_PENALTY))
        return np.concatenate(parts)


def _standard_errors(sol, measured, n_parameters):
    """``(errors, correlation length)``: from the Jacobian at the optimum,
    scaled by the residuals' variance and correlation length (inf where the
    normal matrix is singular)."""
    res = sol.fun
    dof = max(1, res.size - n_parameters)
    corr = float(np.mean([correlation_length(r) for r in _split(res, measured)]))
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * (res @ res / dof) * corr
        err = np.sqrt(np.abs(np.diag(cov)))
    except np.linalg.LinAlgError:
        err = np.full(n_parameters, np.inf)
    return err, corr


def _result(sol, table, model) -> VehicleFit:
    """The :class:`VehicleFit` of the optimum ``sol``."""
    names, measured = table.names, model.measured
    err, corr = _standard_errors(sol, measured, len(names))
    res = sol.fun
    car, sheet, speeds, starts, shifts = model.unpack(sol.x)
    simulated = [path + shift for path, shift in
                 zip(_simulate_paths(sheet, car, measured, starts, speeds, model.rtol), shifts)]
    flat = dict(zip(names, (float(v) for v in sol.x)))
    flat_se = dict(zip(names, (float(e) for e in err)))
    at_bound = tuple(_public_name(n, measured) for n, v, active, s, lo, hi in
                     zip(names, sol.x, sol.active_mask, table.scale, table.lower, table.upper)
                     if active != 0 or min(abs(v - lo), abs(hi - v)) <= BOUND_TOLERANCE * s)
    shared = [n for n in ("C", "epsilon", "lam") if n in flat]
    return VehicleFit({n: flat[n] for n in shared}, {n: flat_se[n] for n in shared},
                      _centres(model.sources, measured, flat, flat_se),
                      _trajectories(measured, flat, flat_se, speeds, starts),
                      car, sheet, float(np.sqrt(np.mean(res**2))), int(res.size), corr,
                      measured, simulated, bool(sol.success), str(sol.message), int(sol.nfev), at_bound)


def _public_name(name, measured):
    """``speed[k]`` -> ``speed of NAME``; shared names unchanged."""
    if "[" not in name:
        return name
    base, k = name.rstrip("]").split("[")
    return f"{base} of {measured[int(k)].name}"


def _centres(sources, measured, flat, flat_se) -> list:
    """Per source, the sheet's centre in its file's frame: prepare's plus the fitted shift."""
    out = []
    for s, source in enumerate(sources):
        origin = next(m.centre for m in measured if m.source == source)
        sx, sy = flat.get(f"centre_x[{s}]", 0.0), flat.get(f"centre_y[{s}]", 0.0)
        out.append(dict(source=source, x=origin[0] + sx, y=origin[1] + sy,
                        x_se=flat_se.get(f"centre_x[{s}]", math.nan), y_se=flat_se.get(f"centre_y[{s}]", math.nan),
                        shift_x=sx, shift_y=sy, fitted=f"centre_x[{s}]" in flat))
    return out


def _trajectories(measured, flat, flat_se, speeds, starts) -> list:
    """Per trajectory: its speed (fitted or the measured median) and start, with standard errors."""
    out = []
    for k, (m, v, start) in enumerate(zip(measured, speeds, starts)):
        out.append(dict(name=m.name, source=m.source, speed=float(v), speed_se=flat_se.get(f"speed[{k}]", math.nan),
                        speed_fitted=f"speed[{k}]" in flat, x0=float(start[0]), y0=float(start[1]),
                        heading0=float(start[2]), x0_se=flat_se.get(f"x0[{k}]", math.nan),
                        y0_se=flat_se.get(f"y0[{k}]", math.nan), heading0_se=flat_se.get(f"heading0[{k}]", math.nan)))
    return out


def _split(res, measured):
    out, at = [], 0
    for m in measured:
        n = 2 * len(m.time)
        chunk = res[at:at + n].reshape(-1, 2)
        out.extend([chunk[:, 0], chunk[:, 1]])
        at += n
    return out


# -- the bare sheet (S8.1, S8.2) ------------------------------------------------------

SPREAD_BIN = 0.05  # m


@dataclasses.dataclass(frozen=True)
class MembraneFit:
    """The bare sheet fitted to measured heights: ``lam`` (m) and its standard error ``lam_se``,
    ``centre`` (m) and ``frame_height`` (m, the frame's z in the data's
    frame), the rms residual (m); per radial bin ``r``: the azimuthal mean of
    the measured heights relative to the frame, the fitted profile, and the
    spread (standard deviation over azimuth) as a fraction of D."""

    lam: float
    lam_se: float
    centre: tuple[float, float]
    frame_height: float
    rms: float
    n: int
    r: np.ndarray
    measured_profile: np.ndarray
    fitted_profile: np.ndarray
    spread_fraction: np.ndarray
    membrane: Membrane

    @property
    def lam_err(self) -> float:
        """The old name of :attr:`lam_se`."""
        return self.lam_se

    @property
    def max_spread_fraction(self) -> float:
        s = self.spread_fraction[np.isfinite(self.spread_fraction)]
        return float(s.max()) if s.size else math.nan

    def as_dict(self) -> dict:
        def nums(a):
            return [None if not math.isfinite(v) else float(v) for v in a]

        return dict(lam=self.lam, lam_se=_num(self.lam_se), centre=list(self.centre), frame_height=self.frame_height,
                    rms=self.rms, n=self.n, r=nums(self.r), spread_fraction=nums(self.spread_fraction),
                    max_spread_fraction=self.max_spread_fraction)


def fit_membrane(points, radius: float, cap_radius: float, depression: float, *, centre=None,
                 lam: float = 6.5) -> MembraneFit:
    """Fit lambda, the centre and the frame height to heights of the bare
    sheet (points (N, 3): x, y, z in m, z up), given R, R0 and D (paper
    S8.1: Z = r^2 / (4 lambda) + C1 log r + C2; lambda = 6.5 m in the paper).
    Points on the cap or outside the frame are left out. ``centre`` fixes
    the centre instead of fitting it."""
    pts = np.asarray(points, float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points has shape {pts.shape}: must be (N, 3) (x, y, z in m)")
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 10:
        raise ValueError(f"points: {len(pts)} finite points: need at least 10")
    base = Membrane(radius=radius, lam=lam, areal_density=PAPER_AREAL_DENSITY, cap_radius=cap_radius,
                    depression=depression)
    if centre is None:
        top = pts[:, 2] >= np.quantile(pts[:, 2], 0.8)  # start: the weighted centre of the lowest points
        low = ~top
        w = (pts[low, 2].max() - pts[low, 2]) + 1e-9
        c0 = [float(np.sum(w * pts[low, 0]) / w.sum()), float(np.sum(w * pts[low, 1]) / w.sum())]
    else:
        c0 = [float(c) for c in centre]
    fixed_centre = centre is not None

    def split(p):
        cx, cy = (c0 if fixed_centre else p[:2])
        return cx, cy, p[-2], p[-1]

    def residual(p):
        cx, cy, log_lam, z_frame = split(p)
        x, y = pts[:, 0] - cx, pts[:, 1] - cy
        r = np.hypot(x, y)
        inside = (r > cap_radius) & (r < radius)
        sheet = base.replace(lam=float(math.exp(log_lam)))
        out = np.zeros(len(pts))
        out[inside] = z_frame + sheet.bare_height(x[inside], y[inside]) - pts[inside, 2]
        return out

    z_frame0 = float(np.quantile(pts[:, 2], 0.99))
    p0 = ([] if fixed_centre else c0) + [math.log(lam), z_frame0]
    sol = least_squares(residual, np.array(p0), x_scale=np.array(([0.01, 0.01] if not fixed_centre else [])
                                                                  + [0.1, 0.005]), method="lm",
                        xtol=1e-12, ftol=1e-12)
    cx, cy, log_lam, z_frame = split(sol.x)
    res = sol.fun
    dof = max(1, len(res) - len(sol.x))
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * (res @ res / dof)
        lam_se = float(math.exp(log_lam) * math.sqrt(abs(cov[-2, -2])))
    except np.linalg.LinAlgError:
        lam_se = math.inf
    sheet = base.replace(lam=float(math.exp(log_lam)))
    x, y = pts[:, 0] - cx, pts[:, 1] - cy
    r = np.hypot(x, y)
    inside = (r > cap_radius) & (r < radius)
    edges = np.arange(cap_radius, radius + SPREAD_BIN / 2, SPREAD_BIN)
    index = np.digitize(r[inside], edges) - 1
    height = pts[inside, 2] - z_frame
    centres, mean, spread, fitted = [], [], [], []
    for b in range(len(edges) - 1):
        sel = index == b
        centres.append((edges[b] + edges[b + 1]) / 2)
        if sel.sum() >= 3:
            mean.append(float(height[sel].mean()))
            # azimuthal spread about the fitted profile (removes the radial trend within the bin)
            spread.append(float(np.std(-res[inside][sel], ddof=1)) / depression if depression > 0 else math.nan)
        else:
            mean.append(math.nan)
            spread.append(math.nan)
        fitted.append(float(sheet.bare_height(centres[-1], 0.0)))
    return MembraneFit(float(math.exp(log_lam)), lam_se, (float(cx), float(cy)), float(z_frame),
                       float(np.sqrt(np.mean(res[inside] ** 2))), int(inside.sum()), np.array(centres),
                       np.array(mean), np.array(fitted), np.array(spread), sheet)
