"""The heading diffusion D of a car, estimated from recordings (issue 15; engine.noise).

The heading psi_k of the chord between recorded positions k and k + 1 (the
recording thinned to every ``stride``-th frame) differs from the model's by

    r_k = psi_k - psi_0 - int_0^{t_k} omega dt,

with ``omega = (C g / v)[(grad z x u) + epsilon (grad z . u)]`` the model's
turning rate (engine.dynamics) evaluated along the recorded path, at each
chord's position, heading and speed. For a car with heading diffusion D and
white position noise, the increments of the residual obey

    Var(r_{k+L} - r_k) = 2 D L dt + 2 s^2   (L >= 2),

where ``s^2`` is the variance of a chord heading's sampling error (the
position noise over the chord, ~ 2 sigma_p^2 / (v dt)^2; neighbouring chords
share a position, so the lag 1 is left out). A straight-line fit over the lags
gives D from the slope and the sampling noise from the intercept; its
standard error comes from the spread of the estimates over independent
blocks of the recording.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from ..physics.vehicle import GRAVITY

MIN_LAG = 2
BLOCKS = 8


@dataclasses.dataclass(frozen=True)
class HeadingDiffusion:
    """Result of :func:`heading_diffusion`: ``D`` (rad^2/s) and its standard
    error ``D_se``, the chord-heading sampling variance ``s2`` (rad^2), the
    chord interval ``dt`` (s), the lags used and the number of chords."""

    D: float
    D_se: float
    s2: float
    dt: float
    lags: tuple
    n: int

    @property
    def D_err(self) -> float:
        """The old name of :attr:`D_se`."""
        return self.D_se

    def as_dict(self) -> dict:
        num = lambda v: float(v) if math.isfinite(v) else None
        return dict(heading_diffusion=num(self.D), heading_diffusion_se=num(self.D_se),
                    heading_sampling_variance=num(self.s2), chord_interval=self.dt, lags=list(self.lags),
                    n_chords=self.n)


def heading_residuals(time: np.ndarray, position: np.ndarray, membrane, vehicle, stride: int = 1):
    """Chord times (s) and residual headings r_k (rad) of one path (positions
    (n, 2) in the sheet frame, m) against the model of ``vehicle`` (C,
    epsilon, mass, radius) alone on ``membrane``."""
    t, p = np.asarray(time, float)[::stride], np.asarray(position, float)[::stride]
    d = np.diff(p, axis=0)
    dt = np.diff(t)
    mid = (p[1:] + p[:-1]) / 2
    psi = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    v = np.hypot(d[:, 0], d[:, 1]) / dt
    _, grad = membrane.lone_vehicle_heights(mid, vehicle.mass, vehicle.radius)
    c, s = np.cos(psi), np.sin(psi)
    zx, zy = grad[:, 0], grad[:, 1]
    omega = vehicle.turning * GRAVITY / v * ((zx * s - zy * c) + vehicle.bias * (zx * c + zy * s))
    tc = (t[1:] + t[:-1]) / 2
    drift = np.concatenate([[0.0], np.cumsum((omega[1:] + omega[:-1]) / 2 * np.diff(tc))])
    return tc, psi - psi[0] - drift


def _lag_fit(r: Sequence[np.ndarray], dt: float, lags: np.ndarray):
    var = np.array([np.mean(np.concatenate([(x[L:] - x[:-L]) ** 2 for x in r if x.size > L]) if any(
        x.size > L for x in r) else np.nan) for L in lags])
    slope, intercept = np.polyfit(lags * dt, var, 1)
    return slope / 2, intercept / 2


def heading_diffusion(paths: Sequence[tuple], membrane, vehicle, *, stride: int = 1,
                      max_lag: int = 10) -> HeadingDiffusion:
    """Estimate D (rad^2/s) from recorded paths ``(time, position)`` of one
    car (the module docstring's estimator). ``stride`` thins the recording
    (a longer chord makes the sampling noise smaller); lags ``2 .. max_lag``
    chords are fitted. Raises ValueError for paths too short to fit."""
    if not (isinstance(stride, int) and stride >= 1):
        raise ValueError(f"stride = {stride!r} is not allowed: must be an integer >= 1")
    if not (isinstance(max_lag, int) and max_lag >= MIN_LAG + 2):
        raise ValueError(f"max_lag = {max_lag!r} is not allowed: must be an integer >= {MIN_LAG + 2}")
    residuals, steps = [], []
    for t, p in paths:
        tc, r = heading_residuals(t, p, membrane, vehicle, stride)
        residuals.append(r)
        steps.append(np.diff(tc))
    n = sum(r.size for r in residuals)
    if n < BLOCKS * 4 * max_lag:
        raise ValueError(f"paths have {n} chords: need at least {BLOCKS * 4 * max_lag} to estimate the heading "
                         f"diffusion with lags up to {max_lag} (record longer or lower stride / max_lag)")
    dt = float(np.median(np.concatenate(steps)))
    lags = np.arange(MIN_LAG, max_lag + 1)
    D, s2 = _lag_fit(residuals, dt, lags)
    blocks = [b for r in residuals for b in np.array_split(r, max(1, round(BLOCKS * r.size / n)))]
    per_block = np.array([_lag_fit([b], dt, lags)[0] for b in blocks if b.size > 4 * max_lag])
    err = float(per_block.std(ddof=1) / math.sqrt(per_block.size)) if per_block.size > 1 else math.inf
    return HeadingDiffusion(float(D), err, float(s2), dt, tuple(int(x) for x in lags), int(n))
