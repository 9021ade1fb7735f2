"""Precession maps (paper Fig. 2c): every sample of a trajectory is an
effective initial condition (r, theta) of the same orbit, so it carries the
orbit's precession. Pooling many trajectories fills the (r, theta) plane.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
import xarray as xr

from .apsides import find_apsides
from .orbits import precession_per_period


def precession_map(tracks: Sequence[xr.Dataset], precessions: Optional[Sequence[Optional[float]]] = None,
                   stride: int = 12) -> xr.Dataset:
    """Samples (r, |theta|) of the tracks, each with its track's precession.

    Parameters
    ----------
    tracks : one-dimensional track Datasets (analysis.prepare.tracks)
    precessions : per track, rad (None to skip a track); default measured
        from each track's apsides (:func:`~rubbersheet.analysis.apsides.find_apsides`).
    stride : keep every ``stride``-th sample (120 Hz data: 10 per second)

    Returns
    -------
    Dataset on dimension ``sample``: ``r`` (m), ``theta`` (rad in [0, pi],
    the heading angle's magnitude as in the paper), ``precession`` (rad,
    positive prograde), ``track`` (index into ``tracks``), ``source``.
    """
    if stride < 1:
        raise ValueError(f"stride = {stride!r} is not allowed: must be >= 1")
    rows = []
    for n, tr in enumerate(tracks):
        value = (precession_per_period(find_apsides(tr)) if precessions is None else precessions[n])
        if value is None or not np.isfinite(value):
            continue
        r, theta = tr["r"].values[::stride], tr["theta"].values[::stride]
        ok = np.isfinite(r) & np.isfinite(theta)
        if "interpolated" in tr:
            ok &= ~tr["interpolated"].values[::stride]
        label = f"{tr.attrs.get('source', '')}[{tr.attrs.get('vehicle', n)}]"
        rows.append((r[ok], np.abs(theta[ok]), np.full(ok.sum(), float(value)), np.full(ok.sum(), n),
                     np.full(ok.sum(), label, dtype=object)))
    if rows:
        r, theta, prec, track, source = (np.concatenate(c) for c in zip(*rows))
    else:
        r = theta = prec = np.zeros(0)
        track, source = np.zeros(0, int), np.zeros(0, object)
    return xr.Dataset(dict(r=("sample", r, {"units": "m"}), theta=("sample", theta, {"units": "rad"}),
                           precession=("sample", prec, {"units": "rad"}), track=("sample", track),
                           source=("sample", source)))


def binned_map(samples: xr.Dataset, r_edges: np.ndarray, theta_edges: np.ndarray) -> xr.DataArray:
    """Mean precession (rad) in cells of the (theta, r) plane; NaN where empty."""
    ri = np.digitize(samples["r"].values, r_edges) - 1
    ti = np.digitize(samples["theta"].values, theta_edges) - 1
    nr, nt = len(r_edges) - 1, len(theta_edges) - 1
    ok = (ri >= 0) & (ri < nr) & (ti >= 0) & (ti < nt)
    flat = ti[ok] * nr + ri[ok]
    count = np.bincount(flat, minlength=nr * nt).reshape(nt, nr)
    total = np.bincount(flat, weights=samples["precession"].values[ok], minlength=nr * nt).reshape(nt, nr)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, total / count, np.nan)
    return xr.DataArray(mean, dims=("theta", "r"), name="precession", attrs={"units": "rad"},
                        coords=dict(theta=(theta_edges[:-1] + theta_edges[1:]) / 2,
                                    r=(r_edges[:-1] + r_edges[1:]) / 2))
