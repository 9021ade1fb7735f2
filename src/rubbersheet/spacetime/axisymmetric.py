"""The effective spacetime of a vehicle on an axisymmetric sheet (paper:
"Understanding the dynamic features through spacetime mapping", S4-S6).

    ds^2 = -alpha^2 c^2 dt^2 + Phi^2 (Psi^2 dr^2 + r^2 dphi^2)     (eq. metrics)
    alpha^2 = E^2 (1 - beta^2 e^{-K/v^2})                           (eq. alpha1)
    Phi^2   = E^2 e^{-K/v^2} (1 - beta^2 e^{-K/v^2})                (eq. Phi1)

with ``K(r) = int_{r_min}^r k Psi dr``, ``v`` the vehicle's speed, ``c`` the
metric's speed of light (``speed_unit``; the paper's formulas are written with
c = 1 m/s) and ``beta = v / c < 1``. Psi = sqrt(1 + z'^2) with
``surface=True`` (the paper's model, speed measured along the sheet), Psi = 1
otherwise (the engine's model: speed and heading in the plane). docs/spacetime.md
has the derivations, units and the points where the paper needs correcting.

:class:`AxisymmetricSpacetime` is the checked API; the compiled, unit-free core
is :func:`axisymmetric_kernel` (a :mod:`~rubbersheet.spacetime.geodesic` metric
kernel in the chart ``(c t, r, phi)``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numba as nb
import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..physics import greens
from ..physics.membrane import _finite, _require
from . import _ppoly
from .geodesic import Geodesic, Metric, geodesic, timelike_velocity
from .turning import TurningLaw

# layout of the kernel's params
E2, BETA2, INV_V2, SOURCE, MASS, VRADIUS, CG, Z_REF, K_OFFSET, SURFACE, SPATIAL = range(11)
N_PARAMS = 11

SCAN_POINTS = 4001        # grid on which sign changes of h(r) and r k Psi - v^2 are bracketed
QUADRATURE_NODES = 64     # first midpoint rule in chi; doubled until converged
NEARLY_CIRCULAR = 3e-5    # below this eccentricity the quadrature's rounding (~1e-16 / e^2) exceeds the
                          # perturbative formula's error (~e^2, 1e-9 rad): the latter is used


@nb.njit(cache=True)
def profile(r, params, data):
    """``(k Psi, K, Psi, dPsi/dr)`` at radius r (SI): the turning law of the
    compiled core (membrane closed form or spline; Psi = 1 unless SURFACE)."""
    sheet, kb, kc, Kc, sb, sc = data
    if params[SOURCE] == 0.0:
        _, z, zx, zy = greens.lone_height_and_potential(r, 0.0, params[MASS], params[VRADIUS], sheet)
        kpsi = params[CG] * zx
        big_k = params[CG] * (z - params[Z_REF])
    else:
        kpsi = _ppoly.value(r, kb, kc)
        big_k = _ppoly.value(r, kb, Kc) - params[K_OFFSET]
    if params[SURFACE] != 0.0:
        s, ds = _ppoly.value_and_derivative(r, sb, sc)
        psi = math.sqrt(1.0 + s * s)
        dpsi = s * ds / psi
    else:
        psi = 1.0
        dpsi = 0.0
    return kpsi, big_k, psi, dpsi


@nb.njit(cache=True)
def axisymmetric_kernel(x, params, data, g, dg):
    """Metric eq. metrics with eqs. alpha1, Phi1 in the chart (c t, r, phi),
    and its exact derivatives: with X = e^{-K/v^2}, p = k Psi / v^2,

        (alpha^2)' = E^2 beta^2 p X,   (Phi^2)' = E^2 p X (2 beta^2 X - 1)

    (paper eqs. k1, k2). SPATIAL: the sheet's own metric -c^2 dt^2 + Psi^2
    dr^2 + r^2 dphi^2 (eq. spaGeod), whose geodesics are the spatial ones."""
    r = x[1]
    kpsi, big_k, psi, dpsi = profile(r, params, data)
    for a in range(3):
        for b in range(3):
            g[a, b] = 0.0
            for c in range(3):
                dg[c, a, b] = 0.0
    if params[SPATIAL] != 0.0:
        A, dA, B, dB = 1.0, 0.0, 1.0, 0.0
    else:
        e2, beta2 = params[E2], params[BETA2]
        X = math.exp(-big_k * params[INV_V2])
        p = kpsi * params[INV_V2]
        A = e2 * (1.0 - beta2 * X)
        dA = e2 * beta2 * p * X
        B = X * A
        dB = e2 * p * X * (2.0 * beta2 * X - 1.0)
    g[0, 0] = -A
    g[1, 1] = B * psi * psi
    g[2, 2] = B * r * r
    dg[1, 0, 0] = -dA
    dg[1, 1, 1] = dB * psi * psi + 2.0 * B * psi * dpsi
    dg[1, 2, 2] = dB * r * r + 2.0 * B * r


@dataclasses.dataclass(frozen=True)
class ConstantsOfMotion:
    """Constants of a vehicle geodesic (paper eqs. E, L; S6).

    energy : E = alpha^2 dt/dtau, dimensionless; equal to the metric's E for
        every vehicle path (the speed is v only on geodesics with that energy).
    angular_momentum : L = Phi^2 r^2 dphi/dtau (m, metric units).
    ell : L / E in the paper's units, c L / E = v r sin(theta) e^{-K/v^2} (m^2/s).
    """

    energy: float
    angular_momentum: float
    ell: float


@dataclasses.dataclass(frozen=True)
class CircularOrbit:
    """A circular orbit: r k(r) Psi = v^2 (paper: r_c = v^2 / k_c).

    radius (m), ell (m^2/s) = ell_max = v r_c e^{-K(r_c)/v^2} (paper S6),
    omega_squared = (1 + r_c (k Psi)'_c / (k Psi)_c) / Psi_c^2 (the paper's
    1 + r_c k'_c / k_c for Psi = 1), stable when > 0,
    precession_perturbative = 2 pi / omega - 2 pi (rad; None if unstable).
    """

    radius: float
    ell: float
    omega_squared: float
    stable: bool
    precession_perturbative: Optional[float]


@dataclasses.dataclass(frozen=True)
class OrbitPrediction:
    """What the spacetime predicts for a start (r0, heading0).

    ell (m^2/s, signed: > 0 counter-clockwise); r_turning (r_minus, r_plus)
    (m) or None where the orbit reaches the domain's edge (then r_minus or
    r_plus is None); r_circular: the circular orbit the motion oscillates
    about (the maximum of h = log(v r / ell) - K / v^2 between the turning
    points); eccentricity (r_plus - r_minus) / (r_plus + r_minus);
    precession per radial period (rad, > 0 prograde) by quadrature of
    eq. du2 and by the perturbative formula.
    """

    ell: float
    r_minus: Optional[float]
    r_plus: Optional[float]
    r_circular: Optional[float]
    eccentricity: Optional[float]
    precession_quadrature: Optional[float]
    precession_perturbative: Optional[float]

    @property
    def bound(self) -> bool:
        return self.r_minus is not None and self.r_plus is not None


class AxisymmetricSpacetime:
    """The vehicle's effective spacetime on an axisymmetric sheet.

    Parameters
    ----------
    turning : TurningLaw
        k(r) (m/s^2): :meth:`TurningLaw.membrane` (heavy or light car, any
        preset), :meth:`TurningLaw.function` or :meth:`TurningLaw.samples`.
    speed : float
        v (m/s), the vehicle's constant speed.
    speed_unit : float
        c (m/s), the speed of light of the metric: the time coordinate is
        ``c t``. The paper's formulas use c = 1 m/s (the default). The
        vehicle's paths do not depend on c; the metric needs v / c < 1.
    energy : float
        E, the metric's constant (eq. alpha1); only a conformal scale.
    surface : bool
        Psi = sqrt(1 + z'^2) (speed along the sheet, the paper's eqs. ref1/2)
        or Psi = 1 (the engine's planar model; default).

    Raises
    ------
    ValueError
        For v >= c (v / c >= 1 in metric units), or alpha^2 <= 0 somewhere
        on the domain.
    """

    def __init__(self, turning: TurningLaw, speed: float, *, speed_unit: float = 1.0,
                 energy: float = 1.0, surface: bool = False):
        if not isinstance(turning, TurningLaw):
            raise ValueError(f"turning = {turning!r} is not allowed: must be a TurningLaw")
        speed, speed_unit, energy = (_finite(n, v) for n, v in
                                     (("speed", speed), ("speed_unit", speed_unit), ("energy", energy)))
        _require("speed", speed, speed > 0, "must be > 0 (m/s)")
        _require("speed_unit", speed_unit, speed_unit > 0, "must be > 0 (m/s)")
        _require("energy", energy, energy > 0, "must be > 0")
        _require("speed", speed, speed < speed_unit,
                 f"the vehicle plays a massive particle and must be slower than the metric's speed of "
                 f"light: v / c = {speed / speed_unit:.6g} >= 1 in metric units (c = speed_unit = "
                 f"{speed_unit} m/s); choose a larger speed_unit")
        if surface and not turning.has_slope:
            raise ValueError("surface = True is not allowed: the turning law does not know the slope "
                             "dz/dr (give slope= when building it)")
        self.turning, self.speed, self.speed_unit = turning, speed, speed_unit
        self.energy, self.surface = energy, bool(surface)
        self.beta = speed / speed_unit
        r = np.linspace(turning.r_min, turning.r_max, SCAN_POINTS)
        a2 = self.lapse_squared(r)
        if not np.all(a2 > 0):
            bad = r[~(a2 > 0)][0]
            raise ValueError(f"speed = {speed!r} is not allowed: alpha^2 = E^2 (1 - (v/c)^2 e^(-K/v^2)) <= 0 at "
                             f"r = {bad:.6g} m (K < 0 there); choose a larger speed_unit")
        self._metric = None
        self._spatial = None
        self._circular_orbits = None

    @classmethod
    def membrane(cls, membrane, vehicle, speed: float, **options) -> "AxisymmetricSpacetime":
        """The spacetime of ``vehicle`` alone on ``membrane`` at ``speed`` (m/s):
        k from :meth:`TurningLaw.membrane`; ``options`` as for the constructor."""
        return cls(TurningLaw.membrane(membrane, vehicle), speed, **options)

    # -- metric functions (paper eqs. alpha1, Phi1) ------------------------------
    def exponent(self, r):
        """K(r) / v^2 (dimensionless), vectorised; r in m."""
        return self.turning.integral(r, self.surface) / self.speed**2

    def lapse_squared(self, r):
        """alpha^2 = E^2 (1 - beta^2 e^{-K/v^2}) (eq. alpha1; metric units)."""
        return self.energy**2 * (1.0 - self.beta**2 * np.exp(-self.exponent(r)))

    def conformal_factor_squared(self, r):
        """Phi^2 = E^2 e^{-K/v^2} (1 - beta^2 e^{-K/v^2}) (eq. Phi1)."""
        x = np.exp(-self.exponent(r))
        return self.energy**2 * x * (1.0 - self.beta**2 * x)

    def radial_factor(self, r):
        """Psi (1 unless surface=True)."""
        return self.turning.psi(r, self.surface)

    def light_speed(self, r):
        """Coordinate speed of light c alpha / Phi = c e^{K/(2 v^2)} in the
        tangential direction (m/s): the vehicle's v stays below it."""
        return self.speed_unit * np.exp(0.5 * self.exponent(r))

    # -- constants of motion and the effective potential -------------------------
    def ell(self, r0: float, heading0: float) -> float:
        """ell = L/E = v r0 sin(heading0) e^{-K(r0)/v^2} (m^2/s; paper S6 for
        heading 90 deg, any heading here). heading0 (rad) from the outward
        radial direction, counter-clockwise positive."""
        r0 = float(self.turning.check_radius("r0", _finite("r0", r0)))
        heading0 = _finite("heading0", heading0)
        return float(self.speed * r0 * math.sin(heading0) * math.exp(-self.exponent(r0)))

    def constants_of_motion(self, r0: float, heading0: float) -> ConstantsOfMotion:
        """E, L and ell of the vehicle started at radius r0 (m) with heading0 (rad)."""
        ell = self.ell(r0, heading0)
        return ConstantsOfMotion(self.energy, self.energy * ell / self.speed_unit, ell)

    def effective_potential(self, r, ell: float):
        """V = (ell^2 e^{K/v^2} / (c r)^2 + 1 - beta^2 e^{-K/v^2}) / 2 (eq. effPot;
        with c = 1 m/s the paper's formula). The motion has script-E = 1/2 =
        m r_dot^2 / 2 + V, so V <= 1/2 is the allowed region."""
        r = self.turning.check_radius("r", r)
        q = self.exponent(r)
        ell_m = _finite("ell", ell) / self.speed_unit
        return 0.5 * (ell_m**2 * np.exp(q) / r**2 + 1.0 - self.beta**2 * np.exp(-q))

    def potential_minima(self, ell: float) -> list:
        """Radii (m) of the local minima of V(r; ell) on the domain (the black
        dots of paper Fig. 4a). Only for ell = ell_max of a circular orbit is the
        minimum at r_c with V = 1/2; for smaller ell it lies below 1/2 and moves
        away from r_c (docs/spacetime.md)."""
        law = self.turning
        r = np.linspace(law.r_min, law.r_max, SCAN_POINTS)
        V = self.effective_potential(r, ell)
        out = []
        for j in np.flatnonzero((V[1:-1] < V[:-2]) & (V[1:-1] <= V[2:])) + 1:
            res = minimize_scalar(lambda s: float(self.effective_potential(s, ell)), bounds=(r[j - 1], r[j + 1]),
                                  method="bounded", options={"xatol": 1e-12})
            out.append(float(res.x))
        return out

    def effective_mass(self, r):
        """m = Phi^2 Psi^2 / alpha^2 = e^{-K/v^2} Psi^2 (text after eq. r3)."""
        return np.exp(-self.exponent(r)) * self.radial_factor(r) ** 2

    def _h(self, r, ell_abs):
        """h = log(v r / |ell|) - K/v^2: V - 1/2 = (ell^2 e^{K/v^2}/(2 c^2 r^2)) (1 - e^{2h});
        the allowed region is h >= 0 (eq. du2)."""
        return np.log(self.speed * r / ell_abs) - self.exponent(r)

    def turning_points(self, ell: float, r0: float):
        """(r_minus, r_plus) (m): the roots of V(r; ell) = 1/2 (paper: r_pm =
        ell e^{K_pm/v^2} / v) that bound the allowed region holding r0; either
        is None where the region reaches the domain's edge."""
        ell_abs = abs(_finite("ell", ell))
        _require("ell", ell, ell_abs > 0, "must be non-zero (a radial start has no turning points)")
        r0 = float(self.turning.check_radius("r0", _finite("r0", r0)))
        h0 = float(self._h(r0, ell_abs))
        _require("ell", ell, h0 > -1e-12, f"r0 = {r0} m lies in the forbidden region of this ell (V > 1/2)")
        lo, hi = self.turning.r_min, self.turning.r_max
        f = lambda s: float(self._h(s, ell_abs))
        dh0 = 1.0 / r0 - float(self.turning(r0) * self.radial_factor(r0)) / self.speed**2
        at_apsis = abs(h0) < 1e-12
        # from r0 towards each edge, finely near r0 (near-circular orbits), then uniformly
        steps = np.concatenate([[0.0], np.geomspace(1e-10, 1e-3, 71), np.linspace(1e-3, 1.0, SCAN_POINTS)[1:]])
        result = []
        for side, edge in ((-1, lo), (1, hi)):
            if at_apsis and side * dh0 <= 0:
                result.append(r0)      # h falls off on this side: r0 is this turning point
                continue
            grid = r0 + (edge - r0) * steps
            values = self._h(grid, ell_abs)
            neg = np.flatnonzero(values[1:] < 0) + 1
            if neg.size == 0:
                result.append(None)    # allowed up to the edge: the orbit leaves the domain
                continue
            j = neg[0]
            if j == 1 and at_apsis:
                result.append(r0)      # circular to 1e-10 of the range
                continue
            a, b = sorted((grid[j - 1], grid[j]))
            result.append(brentq(f, a, b, xtol=1e-15, rtol=1e-15, maxiter=200))
        return result[0], result[1]

    def circular_orbits(self) -> list:
        """Every circular orbit on the domain: roots of r k Psi = v^2, with
        ell, omega^2 and stability (see :class:`CircularOrbit`)."""
        if self._circular_orbits is not None:
            return list(self._circular_orbits)
        law = self.turning
        r = np.linspace(law.r_min, law.r_max, SCAN_POINTS)
        f = lambda s: s * law(s) * self.radial_factor(s) - self.speed**2
        values = f(r)
        orbits = []
        for j in range(r.size - 1):
            if values[j] == 0.0:
                rc = r[j]
            elif values[j] * values[j + 1] < 0:
                rc = brentq(lambda s: float(f(s)), r[j], r[j + 1], xtol=1e-15, rtol=1e-15)
            else:
                continue
            if not orbits or abs(orbits[-1].radius - rc) > 1e-12:
                orbits.append(self._circular(float(rc)))
        self._circular_orbits = tuple(orbits)
        return orbits

    def _circular(self, rc: float) -> CircularOrbit:
        law = self.turning
        kpsi = float(law(rc) * self.radial_factor(rc))
        psi = float(self.radial_factor(rc))
        dkpsi = float(law.derivative(rc, self.surface))
        omega2 = (1.0 + rc * dkpsi / kpsi) / psi**2
        stable = omega2 > 0
        prec = 2 * math.pi / math.sqrt(omega2) - 2 * math.pi if stable else None
        ell = self.speed * rc * math.exp(-float(self.exponent(rc)))
        return CircularOrbit(rc, ell, omega2, bool(stable), prec)

    def precession_perturbative(self, r_circular: float) -> float:
        """2 pi / omega - 2 pi (rad) about the circular orbit at r_circular
        (m): the paper's Delta phi_prec with omega^2 = 1 + r_c k'_c / k_c."""
        rc = float(self.turning.check_radius("r_circular", _finite("r_circular", r_circular)))
        orbit = self._circular(rc)
        if not orbit.stable:
            raise ValueError(f"r_circular = {rc} is not allowed: the circular orbit there is unstable "
                             f"(omega^2 = {orbit.omega_squared:.6g} <= 0)")
        return orbit.precession_perturbative

    def precession_first_order(self, r_circular: float) -> float:
        """-pi r_c k'_c / k_c (rad, > 0 prograde) at the circular orbit at
        r_circular (m): the paper's first-order expansion of Delta phi_prec =
        2 pi / omega - 2 pi for omega^2 near 1 (main text after eq. ddu,
        "Delta phi_prec = 2 pi/omega_c - 2 pi ~ -pi r_c k'_c/k_c"). In general
        -pi (omega^2 - 1) with the omega^2 of :class:`CircularOrbit` (the
        paper's formula for Psi = 1); defined for unstable orbits too. Its
        error is of order (omega^2 - 1)^2: for the heavy car, where r_c k'/k is
        of order 1, only its sign is meaningful."""
        rc = float(self.turning.check_radius("r_circular", _finite("r_circular", r_circular)))
        return -math.pi * (self._circular(rc).omega_squared - 1.0)

    def radial_period_angle(self, r_minus: float, r_plus: float, *, nodes: int = QUADRATURE_NODES) -> float:
        """Azimuth swept in one radial period (rad), 2 int_{r-}^{r+} dphi/dr dr,
        with dphi/dr = Psi / (r sqrt(v^2 r^2 e^{-2K/v^2} / ell^2 - 1)) from eq.
        du2 (with Psi^2 restored), ell fixed by the turning points.

        Substituting r = m - d cos(chi) removes the inverse square roots at the
        turning points; the integrand is then smooth and periodic in chi and
        the midpoint rule converges exponentially. To keep that accuracy near
        the turning points, h is formed without cancellation: relative to
        r_minus, ``h(r) = log(r / r_-) - int_{r_-}^r k Psi dr / v^2`` (which
        fixes ell), with r_plus re-solved as the root of this same function
        and the upper half taken relative to it (Gauss-Legendre for the
        integrals of k Psi). The result is good to ~1e-12 rad, and to
        ~1e-16 / e^2 relative for nearly circular orbits (eccentricity e;
        there 2 pi / omega is exact to e^2 anyway). ``nodes`` is doubled until
        two results agree to that level.
        """
        lo, hi = float(r_minus), float(r_plus)
        if not hi > lo:
            raise ValueError(f"r_minus, r_plus = {r_minus}, {r_plus} are not allowed: need r_minus < r_plus")
        v2 = self.speed**2
        law, surface = self.turning, self.surface
        h_lo = lambda r: float(np.log1p((r - lo) / lo) - law.integral_between(lo, r, surface) / v2)
        eps = 1e-12 * hi
        while True:   # the root of h_lo next to r_plus
            a, b = max(hi - eps, 0.5 * (lo + hi)), min(hi + eps, law.r_max)
            if h_lo(a) > 0 > h_lo(b) or eps > 0.5 * (hi - lo):
                break
            eps *= 10
        if h_lo(a) > 0 > h_lo(b):
            hi = brentq(h_lo, a, b, xtol=1e-16, rtol=1e-15, maxiter=200)
        h_hi0 = h_lo(hi)
        m, d = 0.5 * (lo + hi), 0.5 * (hi - lo)
        previous = None
        n = int(nodes)
        while True:
            chi = (np.arange(n) + 0.5) * math.pi / n
            near_lo = chi < 0.5 * math.pi
            base = np.where(near_lo, lo, hi)
            # r - base without rounding: r - r_- = 2 d sin^2(chi/2), r - r_+ = -2 d cos^2(chi/2)
            offset = np.where(near_lo, 2 * d * np.sin(0.5 * chi) ** 2, -2 * d * np.cos(0.5 * chi) ** 2)
            r = base + offset
            h = (np.log1p(offset / base) - law.integral_between(base, r, surface) / v2
                 + np.where(near_lo, 0.0, h_hi0))
            G = np.expm1(2.0 * h) / (d * np.sin(chi)) ** 2
            if np.any(G <= 0):
                raise ValueError("r_minus, r_plus do not bound one allowed region of a single ell")
            f = self.radial_factor(r) / (r * np.sqrt(G))
            total = 2.0 * math.pi / n * float(np.sum(f))
            tol = 1e-11 + 1e-15 * total / float(np.max(h))
            if previous is not None and abs(total - previous) < tol:
                return total
            if n >= 4096:
                if abs(total - previous) < 100 * tol:
                    return total
                raise RuntimeError(f"quadrature of eq. du2 did not converge: {previous!r}, {total!r}")
            previous = total
            n *= 2

    def predict_orbit(self, r0: float, heading0: float) -> OrbitPrediction:
        """Turning points, circular orbit, eccentricity and precession for the
        vehicle started at r0 (m) with heading0 (rad, from the outward radial)."""
        ell = self.ell(r0, heading0)
        if ell == 0:
            return OrbitPrediction(ell, None, None, None, None, None, None)
        r_minus, r_plus = self.turning_points(ell, r0)
        if r_minus is None or r_plus is None:
            return OrbitPrediction(ell, r_minus, r_plus, None, None, None, None)
        ecc = (r_plus - r_minus) / (r_plus + r_minus)
        if ecc < NEARLY_CIRCULAR:
            rc = self._peak(abs(ell), r_minus, r_plus) if r_plus > r_minus else r_minus
            rc = 0.5 * (r_minus + r_plus) if rc is None else rc
            prec = self._circular(rc).precession_perturbative
            return OrbitPrediction(ell, r_minus, r_plus, rc, ecc, prec, prec)
        rc = self._peak(abs(ell), r_minus, r_plus)
        pert = self._circular(rc).precession_perturbative if rc is not None else None
        quad = self.radial_period_angle(r_minus, r_plus) - 2 * math.pi
        return OrbitPrediction(ell, r_minus, r_plus, rc, ecc, quad, pert)

    def _peak(self, ell_abs, lo, hi):
        """The circular orbit between lo and hi where h is largest."""
        inside = [o.radius for o in self.circular_orbits() if lo <= o.radius <= hi]
        if not inside:
            return None
        return max(inside, key=lambda s: float(self._h(s, ell_abs)))

    def precession_quadrature(self, r0: float, heading0: float) -> Optional[float]:
        """Precession per radial period (rad, > 0 prograde) by exact quadrature
        of eq. du2 between the turning points; None if the orbit is not bound.
        Below eccentricity 3e-5 the perturbative value (then exact to 1e-9 rad)."""
        return self.predict_orbit(r0, heading0).precession_quadrature

    # -- geodesics ------------------------------------------------------------------
    def _params(self, spatial: bool):
        source, mass, radius, cg, z_ref, offset, data = self.turning.profile(self.surface or spatial)
        params = np.zeros(N_PARAMS)
        params[E2], params[BETA2], params[INV_V2] = self.energy**2, self.beta**2, 1.0 / self.speed**2
        params[SOURCE], params[MASS], params[VRADIUS] = source, mass, radius
        params[CG], params[Z_REF], params[K_OFFSET] = cg, z_ref, offset
        params[SURFACE] = 1.0 if (self.surface or spatial) else 0.0
        params[SPATIAL] = 1.0 if spatial else 0.0
        return params, data

    def metric(self) -> Metric:
        """This metric for :func:`~rubbersheet.spacetime.geodesic.geodesic`:
        chart (c t, r, phi), metric units (time coordinate c t in m)."""
        if self._metric is None:
            params, data = self._params(False)
            self._metric = Metric(axisymmetric_kernel, 3, params, data, chart="polar", stationary=True,
                                  axisymmetric=True, speed_unit=self.speed_unit,
                                  name=f"vehicle metric, v = {self.speed} m/s")
        return self._metric

    def sheet_metric(self) -> Metric:
        """-c^2 dt^2 + Psi^2 dr^2 + r^2 dphi^2: its geodesics trace the spatial
        geodesics of the sheet (eq. spaGeod), Psi from the vehicle's height."""
        if not self.turning.has_slope:
            raise ValueError("the sheet's metric needs the slope dz/dr of the turning law (give slope=)")
        if self._spatial is None:
            params, data = self._params(True)
            self._spatial = Metric(axisymmetric_kernel, 3, params, data, chart="polar", stationary=True,
                                   axisymmetric=True, speed_unit=self.speed_unit, name="sheet (eq. spaGeod)")
        return self._spatial

    def _start(self, metric, r0, phi0, heading0, psi):
        r0 = float(self.turning.check_radius("r0", _finite("r0", r0)))
        phi0, heading0 = _finite("phi0", phi0), _finite("heading0", heading0)
        _require("r0", r0, r0 > 0, "must be > 0 (polar chart)")
        b = self.beta
        w = [b * math.cos(heading0) / psi(r0), b * math.sin(heading0) / r0]
        x0 = np.array([0.0, r0, phi0])
        return x0, timelike_velocity(metric, x0, w)

    def _run(self, metric, r0, phi0, heading0, duration, sample_times, psi, rtol, atol):
        duration = _finite("duration", duration)
        _require("duration", duration, duration > 0, "must be > 0 (s)")
        x0, u0 = self._start(metric, r0, phi0, heading0, psi)
        c = self.speed_unit
        samples = None if sample_times is None else np.asarray(sample_times, dtype=float) * c
        return geodesic(metric, x0, u0, (0.0, duration * c), parameter="coordinate_time", samples=samples,
                        radius_bounds=(self.turning.r_min, self.turning.r_max), rtol=rtol, atol=atol)

    def vehicle_geodesic(self, r0: float, phi0: float, heading0: float, duration: float, *,
                         sample_times=None, rtol: float = 1e-12, atol: float = 1e-14) -> Geodesic:
        """The geodesic of this metric through the vehicle's start, in
        coordinate time: r0 (m), azimuth phi0 (rad), heading0 (rad, from the
        outward radial, counter-clockwise positive; as
        :func:`rubbersheet.engine.simulate.initial_state`), for ``duration``
        seconds, sampled at ``sample_times`` (s). Ends at the domain's edges."""
        return self._run(self.metric(), r0, phi0, heading0, duration, sample_times,
                         lambda r: float(self.radial_factor(r)), rtol, atol)

    def spatial_geodesic(self, r0: float, phi0: float, heading0: float, duration: float, *,
                         sample_times=None, rtol: float = 1e-12, atol: float = 1e-14) -> Geodesic:
        """The sheet's spatial geodesic (eq. spaGeod) from the same start,
        traversed at the vehicle's speed along the sheet (heading measured on
        the sheet, as a car with locked wheels, paper S3)."""
        psi = lambda r: float(self.turning.psi(r, True))
        return self._run(self.sheet_metric(), r0, phi0, heading0, duration, sample_times, psi, rtol, atol)

    def __repr__(self):
        return (f"AxisymmetricSpacetime({self.turning!r}, speed={self.speed}, speed_unit={self.speed_unit}, "
                f"energy={self.energy}, surface={self.surface})")
