"""Orbit measures of noisy trajectories: apsides, precession, the paper's fit.

Works on one track (a Dataset on ``time`` from
:func:`rubbersheet.analysis.prepare.tracks`). The apsides have the columns of
the simulator's (:mod:`rubbersheet.analysis.orbits`: t, r, phi, kind +1
periapsis / -1 apoapsis, orbit sense +1 counter-clockwise), so
:func:`~rubbersheet.analysis.orbits.precession_per_period` gives the
precession with the same convention as ``rubbersheet simulate``'s summary:
mean periapsis advance per radial period minus 2 pi, positive prograde.

:func:`fit_orbit` is the paper's least-squares model ("Trajectory
collecting"): r(phi) = r_c + exp(-phi/tau) (A1 cos(phi + phi1) + A2 cos(omega
phi + phi2)), phi the azimuth travelled; the precession is 2 pi / omega - 2 pi
and the eccentricity half-life tau log 2 / (2 pi) revolutions (supplement S2:
tau = 2 / epsilon for a car of imbalance epsilon).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np
from scipy.optimize import least_squares

from .orbits import clean_apsides, periapsis_advances

NOISE_FACTOR = 5.0  # apsides closer in radius than this many noise rms are noise
MIN_TOLERANCE = 1e-4  # m
OUTCOMES = ("bound", "cap", "frame")
# What the orbit fit must see to measure (docs/analysis.md, "When a number is null"):
MIN_RADIAL_PERIODS = 2.0  # radial periods of data for omega (and the decay) to be timed
MIN_AMPLITUDE = 5.0  # the radial oscillation A2 must exceed this many rms residuals
SIGNIFICANCE = 2.0  # standard errors by which the decay rate must differ from 0
MAX_HALF_LIFE_TAKES = 5.0  # a half-life longer than this many takes is not timed


def _usable(track):
    ok = np.isfinite(track["r"].values) & np.isfinite(track["radial_velocity"].values)
    if "edge" in track:
        ok &= ~track["edge"].values
    return ok


def orbit_sense(track) -> float:
    """+1 for a counter-clockwise orbit (seen from above), -1 clockwise: the
    sign of the mean angular momentum x vy - y vx."""
    x, y = track["x"].values, track["y"].values
    L = x * track["vy"].values - y * track["vx"].values
    return 1.0 if np.nanmean(L) >= 0 else -1.0


def azimuth_travelled(track) -> np.ndarray:
    """Azimuth (rad) travelled since the first sample, in the sense of motion
    (increasing), from the smoothed positions."""
    phi = np.unwrap(np.nan_to_num(track["phi"].values))
    return orbit_sense(track) * (phi - phi[0])


def find_apsides(track, tolerance: Optional[float] = None) -> np.ndarray:
    """Apsides of a measured orbit: where the smoothed radial velocity changes
    sign, located by linear interpolation between samples, radius and azimuth
    from the smoothed path. Pairs closer in radius than ``tolerance`` (m;
    default five times the track's position noise, at least 0.1 mm) are
    dropped as noise (:func:`~rubbersheet.analysis.orbits.clean_apsides`).

    Returns an array (n, 5): t, r, phi, kind (+1 periapsis, -1 apoapsis), sense.
    """
    t = track["time"].values
    vr = track["radial_velocity"].values
    ok = _usable(track)
    if tolerance is None:
        noise = float(track.attrs.get("position_noise", np.nan))
        tolerance = max(NOISE_FACTOR * noise, MIN_TOLERANCE) if math.isfinite(noise) else MIN_TOLERANCE
    k = np.flatnonzero(ok[:-1] & ok[1:] & (np.sign(vr[:-1]) != np.sign(vr[1:])) & (vr[:-1] != 0))
    if k.size == 0:
        return np.zeros((0, 5))
    frac = vr[k] / (vr[k] - vr[k + 1])
    tk = t[k] + frac * (t[k + 1] - t[k])
    r = track["r"].values
    phi = np.unwrap(np.nan_to_num(track["phi"].values))
    rk = r[k] + frac * (r[k + 1] - r[k])
    pk = np.angle(np.exp(1j * (phi[k] + frac * (phi[k + 1] - phi[k]))))
    kind = np.where(vr[k] < 0, 1.0, -1.0)
    sense = np.full(k.size, orbit_sense(track))
    return clean_apsides(np.column_stack([tk, rk, pk, kind, sense]), tolerance)


@dataclasses.dataclass(frozen=True)
class OrbitFit:
    """The paper's fit r(phi) = r_c + exp(-phi/tau)(A1 cos(phi + phi1) +
    A2 cos(omega phi + phi2)). Angles in rad; ``decay`` = 1 / tau per rad of
    azimuth (negative: the eccentricity grows); ``*_se`` one standard error,
    from the Jacobian, scaled by the residuals' correlation length;
    ``azimuth_span`` the azimuth travelled by the data (rad).

    What the data support (docs/analysis.md, "When a number is null"):
    :attr:`precession_reason` and :attr:`half_life_reason` are empty when
    the fit measures the precession and the half-life, else say why not;
    the properties ``precession`` and ``half_life_rev`` are then NaN."""

    r_c: float
    A1: float
    phi1: float
    A2: float
    phi2: float
    omega: float
    decay: float  # 1 / tau (1/rad)
    r_c_se: float
    omega_se: float
    decay_se: float
    rms: float  # m
    n: int
    correlation: float  # residual correlation length (samples) used to scale the errors
    azimuth_span: float = math.inf  # rad of azimuth travelled by the fitted data
    converged: bool = True
    message: str = ""

    @property
    def revolutions(self) -> float:
        """Revolutions (of azimuth) the data cover."""
        return self.azimuth_span / (2 * math.pi)

    @property
    def radial_periods(self) -> float:
        """Radial periods the data cover (omega per revolution of azimuth)."""
        return self.omega * self.revolutions

    @property
    def precession_reason(self) -> str:
        """Why the fit does not measure the precession ("" when it does)."""
        if not self.converged:
            return f"the orbit fit did not converge ({self.message})"
        if not self.radial_periods >= MIN_RADIAL_PERIODS:
            return (f"the track covers {self.radial_periods:.1f} radial periods; the orbit fit needs "
                    f"{MIN_RADIAL_PERIODS:g}")
        if not self.A2 >= MIN_AMPLITUDE * self.rms:
            return (f"no radial oscillation to time: its amplitude {1000 * self.A2:.2g} mm is below "
                    f"{MIN_AMPLITUDE:g} times the fit's rms residual ({1000 * self.rms:.2g} mm)")
        if not math.isfinite(self.omega_se):
            return "the orbit fit's standard error is not finite (its parameters are degenerate)"
        return ""

    @property
    def precession(self) -> float:
        """2 pi / omega - 2 pi (rad per radial period, positive prograde); NaN
        where :attr:`precession_reason` says why not."""
        return math.nan if self.precession_reason else self.model_precession

    @property
    def model_precession(self) -> float:
        """2 pi / omega - 2 pi of the fitted curve, supported or not (rad)."""
        return 2 * math.pi / self.omega - 2 * math.pi

    @property
    def precession_se(self) -> float:
        return math.nan if self.precession_reason else 2 * math.pi * self.omega_se / self.omega**2

    @property
    def eccentricity(self) -> str:
        """``decaying`` or ``growing`` when the decay rate differs from 0 by
        more than ``SIGNIFICANCE`` standard errors, else ``steady``; "" when
        the fit does not support it."""
        if self.precession_reason and not self.precession_reason.startswith("no radial"):
            return ""
        if not abs(self.decay) > SIGNIFICANCE * self.decay_se:
            return "steady"
        return "decaying" if self.decay > 0 else "growing"

    @property
    def half_life_reason(self) -> str:
        """Why the eccentricity half-life is not measured ("" when it is):
        the fit's own reason, a decay rate within ``SIGNIFICANCE`` standard
        errors of 0, a half-life (or doubling time) longer than
        ``MAX_HALF_LIFE_TAKES`` times the take, or a growing eccentricity
        (its doubling time is :attr:`doubling_rev`)."""
        reason = self.precession_reason
        if reason:
            return reason
        if self.eccentricity == "steady":
            return (f"steady: the decay rate 1/tau = {self.decay:.2g} +- {self.decay_se:.1g} per rad does not "
                    f"differ from 0 by {SIGNIFICANCE:g} standard errors")
        time_scale = math.log(2) / abs(self.decay) / (2 * math.pi)
        if time_scale > MAX_HALF_LIFE_TAKES * self.revolutions:
            return (f"the eccentricity changes too slowly to time: {time_scale:.3g} rev is more than "
                    f"{MAX_HALF_LIFE_TAKES:g} times the {self.revolutions:.1f} revolutions of the track")
        if self.decay < 0:
            return f"growing: the eccentricity doubles every {time_scale:.3g} rev"
        return ""

    @property
    def tau(self) -> float:
        """tau (rad of azimuth) of a decaying eccentricity; NaN where the half-life is not measured."""
        return math.nan if self.half_life_reason else 1.0 / self.decay

    @property
    def tau_se(self) -> float:
        return math.nan if self.half_life_reason else self.decay_se / self.decay**2

    @property
    def half_life_rev(self) -> float:
        """Eccentricity half-life tau log 2 in revolutions; NaN where
        :attr:`half_life_reason` says why not."""
        return math.nan if self.half_life_reason else math.log(2) / self.decay / (2 * math.pi)

    @property
    def half_life_se_rev(self) -> float:
        return math.nan if self.half_life_reason else math.log(2) * self.decay_se / self.decay**2 / (2 * math.pi)

    @property
    def doubling_rev(self) -> float:
        """Doubling time (revolutions) of a growing eccentricity that the track times, else NaN."""
        if self.eccentricity != "growing" or not self.half_life_reason.startswith("growing"):
            return math.nan
        return math.log(2) / -self.decay / (2 * math.pi)

    def radius(self, phi):
        """r(phi) of the fitted model (m)."""
        phi = np.asarray(phi, float)
        return self.r_c + np.exp(-self.decay * phi) * (self.A1 * np.cos(phi + self.phi1)
                                                       + self.A2 * np.cos(self.omega * phi + self.phi2))

    def as_dict(self) -> dict:
        """JSON: the supported measures (null with a ``*_reason`` where not),
        the fitted curve's parameters, its rms (m) and size."""
        return dict(r_c=_num(self.r_c), r_c_se=_num(self.r_c_se), omega=_num(self.omega),
                    omega_se=_num(self.omega_se), radial_periods=_num(self.radial_periods),
                    precession_deg=_num(math.degrees(self.precession)),
                    precession_se_deg=_num(math.degrees(self.precession_se)),
                    precession_reason=self.precession_reason or None,
                    decay_per_rad=_num(self.decay), decay_se_per_rad=_num(self.decay_se),
                    eccentricity=self.eccentricity or None, tau=_num(self.tau), tau_se=_num(self.tau_se),
                    half_life_rev=_num(self.half_life_rev), half_life_se_rev=_num(self.half_life_se_rev),
                    doubling_rev=_num(self.doubling_rev), half_life_reason=self.half_life_reason or None,
                    A1=_num(self.A1), A2=_num(self.A2), rms=_num(self.rms), n=self.n, converged=self.converged)


def _num(v):
    return None if v is None or not math.isfinite(v) else float(v)


def _basis(phi, omega, decay):
    e = np.exp(-decay * phi)
    return np.column_stack([np.ones_like(phi), e * np.cos(phi), e * np.sin(phi),
                            e * np.cos(omega * phi), e * np.sin(omega * phi)])


def _linear(phi, r, omega, decay):
    A = _basis(phi, omega, decay)
    coef, *_ = np.linalg.lstsq(A, r, rcond=None)
    return coef, float(np.sum((A @ coef - r) ** 2))


def correlation_length(residuals: np.ndarray) -> float:
    """Integrated autocorrelation time (samples) of a residual series, summed
    over the initial positive part of its autocorrelation; 1 for white noise."""
    res = residuals - residuals.mean()
    n = res.size
    if n < 8 or not np.any(res):
        return 1.0
    f = np.fft.rfft(res, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n]
    acf /= acf[0]
    negative = np.flatnonzero(acf[1:] <= 0)
    stop = negative[0] + 1 if negative.size else n
    return float(max(1.0, 1.0 + 2.0 * acf[1:stop].sum()))


def fit_orbit(phi: np.ndarray, r: np.ndarray, omega0: Optional[float] = None) -> OrbitFit:
    """Least-squares fit of the paper's model to r(phi) (m, rad travelled).

    ``omega0`` starts the search (for example 2 pi over the mean periapsis
    advance); without it a grid over omega in [0.3, 3] is searched. The model
    is linear in r_c and the four cosine/sine amplitudes, so only omega and
    1/tau are searched; a final least squares over all seven parameters gives
    the covariance.
    """
    phi = np.asarray(phi, float)
    r = np.asarray(r, float)
    ok = np.isfinite(phi) & np.isfinite(r)
    phi, r = phi[ok], r[ok]
    if phi.size < 20 or np.ptp(phi) < 2 * math.pi:
        raise ValueError(f"the orbit fit needs at least one revolution of data (got {np.ptp(phi) / (2 * math.pi):.2f})")
    sub = slice(None, None, max(1, phi.size // 2000))
    ps, rs = phi[sub], r[sub]
    if omega0 is None or not math.isfinite(omega0):
        grid = np.arange(0.3, 3.0, 0.004)
        grid = grid[np.abs(grid - 1) > 0.02]
        omega0 = float(grid[np.argmin([_linear(ps, rs, w, 0.0)[1] for w in grid])])
    decays = np.linspace(-0.08, 0.08, 33)
    best = min(((_linear(ps, rs, w, d)[1], w, d) for w in omega0 + np.linspace(-0.02, 0.02, 9) for d in decays))
    _, omega0, decay0 = best
    coef, _ = _linear(phi, r, omega0, decay0)

    def model(p):
        rc, a1, b1, a2, b2, w, d = p
        e = np.exp(-d * phi)
        return rc + e * (a1 * np.cos(phi) + b1 * np.sin(phi) + a2 * np.cos(w * phi) + b2 * np.sin(w * phi))

    def jacobian(p):
        rc, a1, b1, a2, b2, w, d = p
        e = np.exp(-d * phi)
        c1, s1, c2, s2 = np.cos(phi), np.sin(phi), np.cos(w * phi), np.sin(w * phi)
        total = e * (a1 * c1 + b1 * s1 + a2 * c2 + b2 * s2)
        return np.column_stack([np.ones_like(phi), e * c1, e * s1, e * c2, e * s2,
                                e * phi * (-a2 * s2 + b2 * c2), -phi * total])

    start = np.concatenate([coef, [omega0, decay0]])
    sol = least_squares(lambda p: model(p) - r, start, jac=jacobian, method="lm", xtol=1e-12, ftol=1e-12)
    p = sol.x
    res = sol.fun
    dof = max(1, res.size - p.size)
    corr = correlation_length(res)
    J = sol.jac
    try:
        cov = np.linalg.inv(J.T @ J) * (res @ res / dof) * corr
        err = np.sqrt(np.abs(np.diag(cov)))
    except np.linalg.LinAlgError:
        err = np.full(p.size, np.inf)
    rc, a1, b1, a2, b2, w, d = p
    if w < 0:  # cos(w phi + phi2) is even in w: report omega > 0
        w, b2 = -w, -b2
    return OrbitFit(r_c=float(rc), A1=float(math.hypot(a1, b1)), phi1=float(math.atan2(-b1, a1)),
                    A2=float(math.hypot(a2, b2)), phi2=float(math.atan2(-b2, a2)), omega=float(w),
                    decay=float(d), r_c_se=float(err[0]), omega_se=float(err[5]), decay_se=float(err[6]),
                    rms=float(np.sqrt(np.mean(res**2))), n=int(res.size), correlation=corr,
                    azimuth_span=float(np.ptp(phi)), converged=bool(sol.success), message=str(sol.message))


def classify(track, membrane=None, vehicle_radius: float = 0.05, margin: float = 0.02) -> str:
    """``cap`` if the track ends within ``margin`` (m) of touching the cap,
    ``frame`` if within ``margin`` of the frame, else ``bound``. Without a
    membrane every track is ``bound``."""
    if membrane is None:
        return "bound"
    r = track["r"].values
    r = r[np.isfinite(r)]
    if r.size == 0:
        return "bound"
    end = float(r[-1])
    if membrane.has_cap and end <= membrane.cap_radius + vehicle_radius + margin:
        return "cap"
    if end >= membrane.radius - vehicle_radius - margin:
        return "frame"
    return "bound"


@dataclasses.dataclass(frozen=True)
class OrbitMeasures:
    """What :func:`measure_orbit` finds on one track. Angles in rad.
    ``fit_reason``: why there is no orbit fit (``fit`` None)."""

    apsides: np.ndarray
    advances: np.ndarray  # periapsis advances (rad), one per radial period
    outcome: str
    r_min: float
    r_max: float
    fit: Optional[OrbitFit]
    fit_reason: str = ""

    @property
    def n_periapsides(self) -> int:
        return int(np.sum(self.apsides[:, 3] > 0)) if len(self.apsides) else 0

    @property
    def n_periods(self) -> int:
        """Radial periods timed by the apsides (periapsis advances)."""
        return int(self.advances.size)

    @property
    def precession(self) -> Optional[float]:
        """Mean periapsis advance minus 2 pi (rad); None with fewer than two periapsides."""
        return None if self.advances.size == 0 else float(self.advances.mean() - 2 * math.pi)

    @property
    def precession_reason(self) -> str:
        """Why :attr:`precession` is None ("" when it is not)."""
        if self.advances.size:
            return ""
        found = f"{self.n_periapsides} periapsis" if self.n_periapsides == 1 else f"{self.n_periapsides} periapsides"
        return f"{found} found: the precession needs 2 (a radial period)"

    @property
    def precession_spread(self) -> Optional[float]:
        """Spread (sample standard deviation, ddof 1) of the per-period
        precessions (rad): how much one period's value scatters; None with
        fewer than two periods."""
        return None if self.advances.size < 2 else float(self.advances.std(ddof=1))

    @property
    def precession_se(self) -> Optional[float]:
        """Standard error of :attr:`precession` (rad): the spread over the
        square root of the number of periods (the periods' errors are
        independent once the centre is right: each period's advance is
        timed by its own apsides); None with fewer than two periods."""
        spread = self.precession_spread
        return None if spread is None else spread / math.sqrt(self.advances.size)

    @property
    def precession_std(self) -> Optional[float]:
        """The old name of :attr:`precession_spread` (a spread, not an error)."""
        return self.precession_spread

    @property
    def fit_error(self) -> str:
        """The old name of :attr:`fit_reason`."""
        return self.fit_reason


def measure_orbit(track, membrane=None, vehicle_radius: float = 0.05, fit: bool = True) -> OrbitMeasures:
    """Apsides, precession, outcome and (if the track covers a revolution)
    the paper's fit of one track, on its tracked samples (not on those
    filled in or bridged across gaps)."""
    apsides = find_apsides(track)
    advances = periapsis_advances(apsides)
    r = track["r"].values
    r = r[np.isfinite(r)]
    result, why = None, ""
    if fit:
        phi = azimuth_travelled(track)
        radius = np.hypot(track["x"].values, track["y"].values)
        if "interpolated" in track:
            radius = np.where(track["interpolated"].values, np.nan, radius)
        omega0 = 2 * math.pi / advances.mean() if advances.size else None
        try:
            result = fit_orbit(phi, radius, omega0)
        except (ValueError, np.linalg.LinAlgError) as exc:
            why = str(exc)
    return OrbitMeasures(apsides, advances, classify(track, membrane, vehicle_radius),
                         float(r.min()) if r.size else math.nan, float(r.max()) if r.size else math.nan,
                         result, why)
