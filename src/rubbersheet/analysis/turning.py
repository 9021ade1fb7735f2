"""The turning law from data: k = a / sin(theta) against r (paper Fig. 3c, S1, S2).

A car at constant speed accelerates only normally to its path. The model
(paper "Minimal model", S1, S2) says the normal acceleration is

    a = k(r) (sin theta + epsilon cos theta),    k(r) = C g dz/dr,

with theta the heading angle (signed, counter-clockwise from the outward
radial direction, as :func:`rubbersheet.analysis.prepare.prepare` gives it)
and a signed positive to the left. So a / sin(theta) = k (1 + epsilon cot
theta): its mean at theta = 90 degrees is k(r) (Fig. 3c), its slope against
cot theta is the imbalance (Fig. S1). :func:`turning_law` bins k by radius and
reads epsilon from all the samples at once.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import numpy as np
import xarray as xr
from scipy.optimize import minimize_scalar

from ..physics.vehicle import GRAVITY

MIN_SIN = 0.3  # |sin theta| below this makes a / sin theta ill-conditioned
MIN_COUNT = 100  # samples for a bin to count
BIN_WIDTH = 0.02  # m
EPSILON_BOUND = 0.5
# epsilon is read from how a / sin(theta) varies with cot(theta) within a
# radial bin; with less spread of cos(theta) than this (a circular arc:
# theta = 90 degrees throughout) it is not identified.
MIN_COS_SPREAD = 0.05
JACKKNIFE_BLOCKS = 20


@dataclasses.dataclass(frozen=True)
class TurningSamples:
    """Usable samples pooled from tracks: radius (m), signed heading angle
    theta (rad), normal acceleration (m/s^2), speed (m/s), track index and
    time (s)."""

    r: np.ndarray
    theta: np.ndarray
    accel: np.ndarray
    speed: np.ndarray
    track: np.ndarray
    time: np.ndarray

    @property
    def k(self) -> np.ndarray:
        """a / sin(theta) of every sample (m/s^2)."""
        return self.accel / np.sin(self.theta)

    def select(self, mask) -> "TurningSamples":
        return TurningSamples(*(getattr(self, f.name)[mask] for f in dataclasses.fields(self)))


def turning_samples(tracks: Sequence[xr.Dataset], min_sin: float = MIN_SIN) -> TurningSamples:
    """Pool the samples of the tracks where a / sin(theta) is measurable:
    tracked (not interpolated), away from segment ends (``edge``), moving
    (speed above a fifth of the median) and |sin theta| >= ``min_sin``."""
    parts = []
    for n, tr in enumerate(tracks):
        r, theta = tr["r"].values, tr["theta"].values
        accel, speed = tr["accel_normal"].values, tr["speed"].values
        ok = np.isfinite(r) & np.isfinite(theta) & np.isfinite(accel) & np.isfinite(speed)
        for flag in ("interpolated", "edge"):
            if flag in tr:
                ok &= ~tr[flag].values
        if ok.any():
            ok &= speed > 0.2 * np.median(speed[ok])
        ok &= np.abs(np.sin(theta)) >= min_sin
        parts.append((r[ok], theta[ok], accel[ok], speed[ok], np.full(ok.sum(), n), tr["time"].values[ok]))
    if not parts:
        empty = np.zeros(0)
        return TurningSamples(empty, empty, empty, empty, empty.astype(int), empty)
    return TurningSamples(*(np.concatenate(c) for c in zip(*parts)))


def _bin_index(r, edges):
    index = np.digitize(r, edges) - 1
    index[(index < 0) | (index >= len(edges) - 1)] = -1
    return index


def _profile(samples: TurningSamples, index, n_bins, epsilon):
    """Per-bin k minimising sum (a - k (sin + eps cos))^2 for one epsilon;
    returns k (n_bins,) and the residual sum of squares."""
    g = np.sin(samples.theta) + epsilon * np.cos(samples.theta)
    ok = index >= 0
    num = np.bincount(index[ok], weights=(samples.accel * g)[ok], minlength=n_bins)
    den = np.bincount(index[ok], weights=(g * g)[ok], minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        k = num / den
    rss = float(np.sum((samples.accel[ok] - k[index[ok]] * g[ok]) ** 2))
    return k, rss


def _best_epsilon(samples, index, n_bins):
    sol = minimize_scalar(lambda e: _profile(samples, index, n_bins, e)[1], bounds=(-EPSILON_BOUND, EPSILON_BOUND),
                          method="bounded", options=dict(xatol=1e-7))
    return float(sol.x)


@dataclasses.dataclass(frozen=True)
class TurningLaw:
    """k(r) binned: bin centres ``r`` and ``edges`` (m), ``k`` (m/s^2; with
    the imbalance removed when it was fitted), its spread ``k_spread``
    (sample standard deviation of the samples' k in the bin, Fig. 3c's
    shading: how much one sample scatters, not the error of k), ``count``;
    and the imbalance ``epsilon`` with its standard error ``epsilon_se``
    (block jackknife; NaN when not fitted). ``k_std`` and ``epsilon_err``
    are the old names."""

    r: np.ndarray
    edges: np.ndarray
    k: np.ndarray
    k_spread: np.ndarray
    count: np.ndarray
    epsilon: float
    epsilon_se: float
    epsilon_note: str = ""    # why epsilon is NaN although it was to be fitted

    @property
    def k_std(self) -> np.ndarray:
        return self.k_spread

    @property
    def epsilon_err(self) -> float:
        return self.epsilon_se

    def as_dict(self) -> dict:
        def nums(a):
            return [None if not math.isfinite(v) else float(v) for v in a]

        return dict(r=nums(self.r), k=nums(self.k), k_spread=nums(self.k_spread),
                    count=[int(c) for c in self.count],
                    epsilon=None if not math.isfinite(self.epsilon) else self.epsilon,
                    epsilon_se=None if not math.isfinite(self.epsilon_se) else self.epsilon_se,
                    epsilon_note=self.epsilon_note or None)


def radial_bins(r: np.ndarray, width: float = BIN_WIDTH) -> np.ndarray:
    """Bin edges of ``width`` (m) covering the radii sampled."""
    r = r[np.isfinite(r)]
    if r.size == 0:
        return np.array([0.0, width])
    lo = math.floor(r.min() / width) * width
    hi = math.ceil(r.max() / width) * width
    return np.arange(lo, hi + width / 2, width) if hi > lo else np.array([lo, lo + width])


def turning_law(tracks_or_samples, edges: Optional[np.ndarray] = None, *, fit_imbalance: bool = True,
                min_count: int = MIN_COUNT) -> TurningLaw:
    """k(r) from measured trajectories (paper Fig. 3c) and the imbalance
    epsilon (S1, S2).

    With ``fit_imbalance``, a = k_b (sin theta + epsilon cos theta) is fitted
    by least squares with one k_b per radial bin and one epsilon for all:
    the outward and inward legs of an orbit cross each radius with cot theta
    of both signs, which separates k from epsilon. Without it k_b is the
    mean of a / sin(theta) in the bin. Bins with fewer than ``min_count``
    samples are NaN.
    """
    samples = (tracks_or_samples if isinstance(tracks_or_samples, TurningSamples)
               else turning_samples(tracks_or_samples))
    edges = radial_bins(samples.r) if edges is None else np.asarray(edges, float)
    n_bins = len(edges) - 1
    index = _bin_index(samples.r, edges)
    count = np.bincount(index[index >= 0], minlength=n_bins)
    enough = count >= min_count
    index = np.where((index >= 0) & enough[np.maximum(index, 0)], index, -1)
    epsilon = epsilon_se = math.nan
    note = ""
    if fit_imbalance and np.any(index >= 0):
        best = _best_epsilon(samples, index, n_bins)
        note = _unidentified(samples, index, n_bins, best)
        epsilon = math.nan if note else best
    if math.isfinite(epsilon):
        k, _ = _profile(samples, index, n_bins, epsilon)
        g = np.sin(samples.theta) + epsilon * np.cos(samples.theta)
        epsilon_se = _jackknife(samples, index, n_bins, epsilon)
    else:
        g = np.sin(samples.theta)
        ok = index >= 0
        total = np.bincount(index[ok], weights=samples.k[ok], minlength=n_bins)
        with np.errstate(invalid="ignore", divide="ignore"):
            k = total / count
    per_sample = samples.accel / g
    ok = index >= 0
    mean = np.bincount(index[ok], weights=per_sample[ok], minlength=n_bins)
    square = np.bincount(index[ok], weights=per_sample[ok] ** 2, minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = mean / count
        std = np.sqrt(np.maximum(square / count - mean**2, 0) * count / np.maximum(count - 1, 1))
    k = np.where(enough, k, np.nan)
    std = np.where(enough, std, np.nan)
    return TurningLaw((edges[:-1] + edges[1:]) / 2, edges, k, std, count, epsilon, epsilon_se, note)


def _unidentified(samples, index, n_bins, epsilon) -> str:
    """Why ``epsilon`` (the best fit) is not an estimate, or "": the headings
    do not vary within the radial bins, or the fit stopped at the search bound."""
    ok = index >= 0
    cos = np.cos(samples.theta[ok])
    count = np.bincount(index[ok], minlength=n_bins)
    mean = np.bincount(index[ok], weights=cos, minlength=n_bins) / np.maximum(count, 1)
    spread = float(np.sqrt(np.mean((cos - mean[index[ok]]) ** 2))) if cos.size else 0.0
    if spread < MIN_COS_SPREAD:
        return (f"not identified: the heading hardly varies at each radius (spread of cos theta "
                f"{spread:.3g} < {MIN_COS_SPREAD}; a circular path cannot separate epsilon from k)")
    if abs(epsilon) >= EPSILON_BOUND * (1 - 1e-4):
        return (f"not identified: the best fit is at the search bound {math.copysign(EPSILON_BOUND, epsilon):+g} "
                "(no minimum inside it)")
    return ""


def _jackknife(samples, index, n_bins, epsilon):
    """Standard error of epsilon by a delete-one-block jackknife over blocks
    of consecutive samples (which keeps the correlation of neighbours)."""
    order = np.lexsort((samples.time, samples.track))
    blocks = np.array_split(order, JACKKNIFE_BLOCKS)
    if len(samples.r) < 10 * JACKKNIFE_BLOCKS:
        return math.nan
    estimates = []
    for b in blocks:
        keep = np.ones(len(samples.r), bool)
        keep[b] = False
        estimates.append(_best_epsilon(samples.select(keep), index[keep], n_bins))
    estimates = np.array(estimates)
    m = len(estimates)
    return float(math.sqrt((m - 1) / m * np.sum((estimates - estimates.mean()) ** 2)))


def heading_dependence(tracks_or_samples, r_edges: Optional[np.ndarray] = None,
                       theta_edges_deg: Sequence[float] = (20, 50, 70, 80, 100, 110, 130, 160),
                       min_count: int = MIN_COUNT // 2) -> xr.Dataset:
    """Mean a / sin(theta) by radius and heading band (paper Fig. S1): a
    balanced car's bands coincide; an imbalance spreads them as k epsilon cot
    theta. Headings are |theta| in degrees (clockwise orbits folded onto
    counter-clockwise ones by theta -> -theta, a -> -a)."""
    samples = (tracks_or_samples if isinstance(tracks_or_samples, TurningSamples)
               else turning_samples(tracks_or_samples))
    r_edges = radial_bins(samples.r) if r_edges is None else np.asarray(r_edges, float)
    theta_edges = np.asarray(theta_edges_deg, float)
    heading = np.degrees(np.abs(samples.theta))
    k = samples.k  # a / sin theta is even under theta -> -theta, a -> -a
    ri = _bin_index(samples.r, r_edges)
    ti = _bin_index(heading, theta_edges)
    nr, nth = len(r_edges) - 1, len(theta_edges) - 1
    ok = (ri >= 0) & (ti >= 0)
    flat = ti[ok] * nr + ri[ok]
    count = np.bincount(flat, minlength=nr * nth).reshape(nth, nr)
    total = np.bincount(flat, weights=k[ok], minlength=nr * nth).reshape(nth, nr)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count >= min_count, total / count, np.nan)
    return xr.Dataset(dict(k=(("theta", "r"), mean, {"units": "m/s^2"}), count=(("theta", "r"), count)),
                      coords=dict(theta=("theta", (theta_edges[:-1] + theta_edges[1:]) / 2, {"units": "deg"}),
                                  r=("r", (r_edges[:-1] + r_edges[1:]) / 2, {"units": "m"})))


def model_turning(membrane, vehicle, r) -> np.ndarray:
    """The model's k(r) = C g dz/dr (m/s^2), dz/dr the slope of the height
    of the vehicle alone on the sheet (paper eq. analSlnMem; S1)."""
    r = np.atleast_1d(np.asarray(r, float))
    _, grad = membrane.lone_vehicle_heights(np.column_stack([r, np.zeros_like(r)]), vehicle.mass,
                                            vehicle.radius)
    return vehicle.turning * GRAVITY * grad[:, 0]

