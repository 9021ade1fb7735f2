"""Figures of the analysis of recordings (docs/analysis.md), as ``rubbersheet
analyze``, ``fit`` and ``fit-membrane`` write them: a track's path, r(t) and
k(r); the precession map; a vehicle fit; a membrane fit."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..analysis.apsides import azimuth_travelled
from ..io.text import with_se


def track_figure(track, measures, law, membrane=None, model_k=None, title=""):
    """Path with numbered periapsides (paper Fig. prograde c), r(t) with the
    orbit fit, and k(r) with its spread (Fig. 3c) against the model's."""
    fig, (path_ax, r_ax, k_ax) = plt.subplots(1, 3, figsize=(15, 4.6), constrained_layout=True)
    x, y = track["x"].values, track["y"].values
    path_ax.plot(x, y, lw=0.6, color="tab:blue")
    path_ax.plot(x[np.isfinite(x)][:1], y[np.isfinite(y)][:1], "o", color="tab:green", ms=5, label="start")
    peri = measures.apsides[measures.apsides[:, 3] > 0] if len(measures.apsides) else np.zeros((0, 5))
    for n, (t, r, phi, _, _) in enumerate(peri, start=1):
        px, py = r * math.cos(phi), r * math.sin(phi)
        path_ax.plot(px, py, "o", color="tab:red", ms=4)
        path_ax.annotate(str(n), (px, py), color="tab:red", fontsize=8, xytext=(3, 3), textcoords="offset points")
    if membrane is not None and membrane.has_cap:
        path_ax.add_patch(plt.Circle((0, 0), membrane.cap_radius, color="black"))
    path_ax.set_aspect("equal")
    path_ax.set(xlabel="x (m)", ylabel="y (m)", title=title or "path (periapsides numbered)")
    path_ax.legend(fontsize=8)

    t = track["time"].values
    r_ax.plot(t, np.hypot(x, y), lw=0.5, color="tab:blue", label="measured")
    if measures.fit is not None:
        phi = azimuth_travelled(track)
        f = measures.fit
        label = ("fit: precession not measured" if f.precession_reason else
                 f"fit: {with_se(math.degrees(f.precession), math.degrees(f.precession_se), sign=True)} deg/period")
        if not f.half_life_reason:
            label += f", half-life {with_se(f.half_life_rev, f.half_life_se_rev)} rev"
        if not f.precession_reason:
            label += " (+- standard error)"
        r_ax.plot(t, f.radius(phi), lw=1, color="black", alpha=0.7, label=label)
    if len(measures.apsides):
        a = measures.apsides
        r_ax.plot(a[:, 0], a[:, 1], "v", ms=3, color="tab:red", label="apsides")
    r_ax.set(xlabel="time (s)", ylabel="r (m)", title="distance from the centre")
    r_ax.legend(fontsize=8)
    r_ax.grid(alpha=0.3)

    ok = np.isfinite(law.k)
    k_ax.fill_between(law.r[ok], law.k[ok] - law.k_spread[ok], law.k[ok] + law.k_spread[ok], alpha=0.3,
                      color="tab:blue", label="spread of the samples")
    k_ax.plot(law.r[ok], law.k[ok], "o-", ms=3, color="tab:blue", label="k = a / sin(theta)")
    if model_k is not None and ok.any():
        rr = np.linspace(law.r[ok].min(), law.r[ok].max(), 100)
        k_ax.plot(rr, model_k(rr), color="black", lw=1, label="model C g dz/dr")
    eps = "" if not math.isfinite(law.epsilon) else f" (epsilon = {law.epsilon:+.3f})"
    k_ax.set(xlabel="r (m)", ylabel="k (m/s^2)", title="turning law" + eps)
    k_ax.legend(fontsize=8)
    k_ax.grid(alpha=0.3)
    return fig


def map_figure(samples):
    """Precession against effective initial conditions (paper Fig. 2c)."""
    fig, ax = plt.subplots(figsize=(6.5, 4.8), constrained_layout=True)
    sc = ax.scatter(samples["r"].values, np.degrees(samples["theta"].values), s=2,
                    c=np.degrees(samples["precession"].values), cmap="coolwarm")
    bar = fig.colorbar(sc, ax=ax, label="precession (deg per radial period)")
    bar.formatter.set_useOffset(False)
    ax.set(xlabel="r (m)", ylabel="heading angle theta (deg)", title="precession map")
    return fig


def fit_figure(result):
    """Measured against fitted paths, and the position residual over time."""
    fig, (path_ax, res_ax) = plt.subplots(1, 2, figsize=(11, 4.6), constrained_layout=True)
    for m, sim in zip(result.measured, result.simulated):
        line, = path_ax.plot(m.position[:, 0], m.position[:, 1], ".", ms=1, alpha=0.5)
        path_ax.plot(sim[:, 0], sim[:, 1], lw=1, color="black")
        res_ax.plot(m.time, 1000 * np.hypot(*(sim - m.position).T), lw=0.6, color=line.get_color(),
                    label=Path(m.name).name)
    v = result.values
    path_ax.set_aspect("equal")
    path_ax.set(xlabel="x (m)", ylabel="y (m)",
                title=f"measured (dots) and fitted (line): C = {v.get('C', result.vehicle.turning):.4f}, "
                      f"epsilon = {v.get('epsilon', result.vehicle.bias):+.4f}")
    res_ax.set(xlabel="time (s)", ylabel="|fitted - measured| (mm)", title=f"rms {1000 * result.rms:.2f} mm")
    res_ax.legend(fontsize=8)
    res_ax.grid(alpha=0.3)
    return fig


def membrane_fit_figure(result):
    """Measured against fitted radial profiles of the bare sheet (paper S8)."""
    fig, (prof, spread) = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    r = np.linspace(result.membrane.cap_radius, result.membrane.radius, 300)
    prof.plot(100 * r, 100 * result.membrane.bare_height(r, 0 * r), color="black",
              label=f"fit: lambda = {with_se(result.lam, result.lam_se)} m (+- standard error)")
    prof.plot(100 * result.r, 100 * result.measured_profile, "o", ms=4, label="measured (azimuthal mean)")
    prof.set(xlabel="r (cm)", ylabel="height (cm)", title="bare sheet profile")
    prof.legend(fontsize=8)
    prof.grid(alpha=0.3)
    spread.plot(100 * result.r, 100 * result.spread_fraction, "o-", ms=3)
    spread.axhline(5, color="gray", ls="--", lw=0.8)
    spread.set(xlabel="r (cm)", ylabel="azimuthal spread (% of D)", title="isotropy (S8.2)")
    spread.grid(alpha=0.3)
    return fig
