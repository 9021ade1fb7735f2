"""The sheet's centre from the dynamics: the point about which the turning law is axisymmetric.

A lone car on an axisymmetric sheet turns by the paper's law (S1, S2;
docs/dynamics.md)

    a = k(r) (sin theta + epsilon cos theta),

with r and theta measured from the sheet's centre. The normal acceleration
``a`` does not depend on where the centre is put; r and theta do. About any
other point the same accelerations are not a function of (r, theta) alone,
so the centre is the point that makes them so. :func:`dynamics_centre` fits
it with k(r) a free cubic in r and one epsilon per vehicle: no vehicle or
membrane constant enters, only the form of the law, the form that
``rubbersheet fit`` (analysis.fit) integrates with the model's k(r). The
circle fit (analysis.prepare.fit_centre) instead assumes the positions lie
symmetrically about the centre, which a precessing rosette cut after a
non-integer number of turns does not: on a 120 s orbit it misses by 1-2 cm,
the dynamics by a fraction of a millimetre.

The accelerations are Savitzky-Golay second derivatives, so their errors are
correlated over the smoothing window (and beyond: the derivative filter's
correlation has negative lobes); the standard errors are therefore the
sandwich (heteroskedasticity- and autocorrelation-consistent) estimate with
the residuals' scores summed over blocks of ``BLOCK_SECONDS``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np
from scipy.optimize import least_squares

K_DEGREE = 3  # k(r) as a cubic in r: the membrane's slope is smooth over an orbit's radii
BLOCK_SECONDS = 2.0  # s: blocks of the sandwich estimate, longer than the smoothing window
MIN_SAMPLES = 200  # usable samples per vehicle for its law to count
MAX_SHIFT = 0.3  # m: a dynamics centre farther than this from the circle fit's is not trusted
MAX_SE = 0.005  # m: a centre less certain than this is not used (a circular orbit: see CentreFit)


@dataclasses.dataclass(frozen=True)
class CentreSamples:
    """One vehicle's samples for the fit: smoothed position (m) in the frame
    of the trial centre, velocity (m/s), normal acceleration (m/s^2,
    positive to the left) and time (s)."""

    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    accel: np.ndarray
    time: np.ndarray


@dataclasses.dataclass(frozen=True)
class CentreFit:
    """Result of :func:`dynamics_centre`: the ``shift`` (m) from the trial
    centre to the fitted one, its standard errors ``shift_se`` (m), the
    vehicles' imbalances ``epsilon``, the rms residual acceleration (m/s^2),
    the number of samples, and ``reason``: empty when the fit is to be used,
    else why not (too few samples, not converged, a standard error above
    ``MAX_SE``, as on a circular orbit, where r and theta hardly vary and a
    shifted centre is absorbed by k(r) and epsilon)."""

    shift: tuple[float, float]
    shift_se: tuple[float, float]
    epsilon: tuple
    rms: float
    n: int
    reason: str = ""

    @property
    def usable(self) -> bool:
        return not self.reason


def _design(s: CentreSamples, centre, epsilon):
    """The law's linear design matrix for one vehicle about ``centre``:
    columns u^j (sin theta + epsilon cos theta), u the standardised radius."""
    x, y = s.x - centre[0], s.y - centre[1]
    r = np.hypot(x, y)
    v = np.hypot(s.vx, s.vy)
    sin = (x * s.vy - y * s.vx) / (r * v)  # r_hat x u
    cos = (x * s.vx + y * s.vy) / (r * v)  # r_hat . u
    u = (r - r.mean()) / max(float(r.std()), 1e-6)
    return np.vander(u, K_DEGREE + 1, increasing=True) * (sin + epsilon * cos)[:, None]


def _residual(samples, p):
    """Residual accelerations with each vehicle's k(r) projected out (variable
    projection: only the centre and the epsilons are searched)."""
    parts = []
    for k, s in enumerate(samples):
        A = _design(s, p[:2], p[2 + k])
        coef, *_ = np.linalg.lstsq(A, s.accel, rcond=None)
        parts.append(A @ coef - s.accel)
    return np.concatenate(parts)


def _sandwich(jac, res, samples) -> np.ndarray:
    """Covariance (J'J)^-1 (sum_b g_b g_b') (J'J)^-1, g_b the score J_b' r_b
    summed over blocks of BLOCK_SECONDS of each vehicle."""
    meat = np.zeros((jac.shape[1], jac.shape[1]))
    at = 0
    for s in samples:
        block = np.floor((s.time - s.time[0]) / BLOCK_SECONDS).astype(int)
        rows = slice(at, at + s.time.size)
        scores = jac[rows] * res[rows, None]
        for b in np.unique(block):
            g = scores[block == b].sum(axis=0)
            meat += np.outer(g, g)
        at += s.time.size
    bread = np.linalg.inv(jac.T @ jac)
    return bread @ meat @ bread


def dynamics_centre(samples: Sequence[CentreSamples]) -> CentreFit:
    """Fit the centre (and per vehicle k(r), epsilon) of the turning law.

    Parameters
    ----------
    samples : per moving vehicle, its usable samples (tracked, away from
        segment ends) in the frame of a trial centre (the circle fit)

    Returns
    -------
    CentreFit, its shift relative to the trial centre (m).
    """
    samples = [s for s in samples if s.time.size >= MIN_SAMPLES]
    nothing = CentreFit((0.0, 0.0), (math.nan, math.nan), (), math.nan, 0)
    if not samples:
        return dataclasses.replace(nothing, reason=f"fewer than {MIN_SAMPLES} usable samples of a moving body")
    p0 = np.zeros(2 + len(samples))
    sol = least_squares(lambda p: _residual(samples, p), p0, x_scale=np.r_[0.001, 0.001, [0.01] * len(samples)],
                        diff_step=1e-6, xtol=1e-10, ftol=1e-12)
    res = sol.fun
    try:
        se = np.sqrt(np.abs(np.diag(_sandwich(sol.jac, res, samples))))
    except np.linalg.LinAlgError:
        se = np.full(p0.size, math.inf)
    shift, shift_se = (float(sol.x[0]), float(sol.x[1])), (float(se[0]), float(se[1]))
    fit = CentreFit(shift, shift_se, tuple(float(e) for e in sol.x[2:]), float(np.sqrt(np.mean(res**2))),
                    int(res.size))
    if not sol.success:
        return dataclasses.replace(fit, reason=f"the fit did not converge ({sol.message})")
    if math.hypot(*shift) > MAX_SHIFT:
        return dataclasses.replace(fit, reason=f"it lies {math.hypot(*shift):.2f} m from the circle fit's "
                                               f"(more than {MAX_SHIFT:g} m)")
    if not max(shift_se) <= MAX_SE:
        return dataclasses.replace(fit, reason=f"its standard error {1000 * max(shift_se):.1f} mm exceeds "
                                               f"{1000 * MAX_SE:g} mm (a near-circular path does not fix it)")
    return fit
