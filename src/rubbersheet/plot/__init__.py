"""Figures. Thin: each function draws what the layers above computed."""

from __future__ import annotations

import warnings

import matplotlib

matplotlib.use("Agg")  # files only; never needs a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def membrane_figure(membrane, positions=(), masses=(), radii=(), resolution=181):
    """Top view of the loaded sheet and its radial profile.

    Left: Z(x, y) with the vehicles outlined. Right: the bare profile Z(r) and,
    for each vehicle, the height z(r) it would have alone at radius r (the
    curve whose slope steers it), with its actual height marked.
    """
    positions = np.array(positions, dtype=float).reshape(-1, 2)
    n = len(positions)
    masses = np.broadcast_to(np.asarray(masses, dtype=float), (n,))
    radii = np.broadcast_to(np.asarray(radii, dtype=float), (n,))
    R = membrane.radius
    fig, (top, side) = plt.subplots(1, 2, figsize=(11, 4.6), constrained_layout=True)

    grid = np.linspace(-R, R, resolution)
    gx, gy = np.meshgrid(grid, grid)
    inside = np.hypot(gx, gy) <= R
    z = np.full(gx.shape, np.nan)
    z[inside] = membrane.height(np.column_stack([gx[inside], gy[inside]]), positions, masses, radii)
    mesh = top.pcolormesh(gx, gy, 100 * z, shading="auto", cmap="viridis")
    top.contour(gx, gy, 100 * z, levels=12, colors="white", linewidths=0.4)
    fig.colorbar(mesh, ax=top, label="height Z (cm)")
    for k, (p, a) in enumerate(zip(positions, radii)):
        top.add_patch(plt.Circle(p, a, fill=False, color="red", lw=1.2))
        top.annotate(str(k), p, color="red", ha="center", va="center", fontsize=8)
    top.add_patch(plt.Circle((0, 0), R, fill=False, color="black", lw=1))
    top.set_aspect("equal")
    top.set(xlabel="x (m)", ylabel="y (m)", title="loaded sheet")

    r = np.linspace(membrane.cap_radius, R, 400)
    side.plot(r, 100 * membrane.bare_height(r, 0 * r), color="black", label="bare sheet Z(r)")
    heights = membrane.vehicle_heights(positions, masses, radii) if n else []
    for k in range(n):
        lo, hi = membrane.cap_radius + radii[k], R - radii[k]
        rr = np.linspace(lo, hi, 300)
        zr, _ = membrane.lone_vehicle_heights(np.column_stack([rr, 0 * rr]), masses[k], radii[k])
        line, = side.plot(rr, 100 * zr, lw=1, label=f"vehicle {k} alone ({1000 * masses[k]:.0f} g)")
        side.plot(np.hypot(*positions[k]), 100 * heights[k], "o", color=line.get_color())
    side.set(xlabel="r (m)", ylabel="height (cm)", title="radial profile")
    side.legend(fontsize=8)
    side.grid(alpha=0.3)
    return fig


PATHS_LEVELS = 20  # filled contours of the paths figure's bare sheet
# The paths figures' fixed layout (fractions of the 11 x 4.6 in figure): the
# axes as constrained_layout places them, at a fraction of its cost
# (constrained_layout solves the layout at every draw: about half the time of
# drawing and saving the figure).
PATHS_LAYOUT = dict(left=0.02, right=0.985, bottom=0.105, top=0.94, wspace=0.17)


def paths_figure(membrane, ds, title=""):
    """Vehicle paths over the bare sheet (top view) and r(t) of each vehicle.

    ``membrane``: a :class:`~rubbersheet.physics.membrane.Membrane`; ``ds``:
    the trajectory (an xarray Dataset, a
    :class:`~rubbersheet.io.trajectory.Trajectory`, or any mapping with
    ``time``, ``vehicle``, ``x`` and ``y``)."""
    grid, z = membrane.bare_height_grid()
    return draw_paths(paths_background(membrane.radius, membrane.cap_radius, grid, z), ds, title)


def paths_background(radius, cap_radius, grid, z):
    """The paths figure before the paths: the bare sheet ``z`` (m, on
    ``grid`` x ``grid``, m; :meth:`~rubbersheet.physics.membrane.Membrane.bare_height_grid`)
    in a frame of ``radius`` (m) with a cap of ``cap_radius`` (m, 0: none),
    and the axes of r(t). Plain numbers and arrays, so that it can be drawn
    in a process without the compiled physics (:mod:`rubbersheet.plot.worker`)."""
    R = radius
    fig, (top, side) = plt.subplots(1, 2, figsize=(11, 4.6))
    fig.subplots_adjust(**PATHS_LAYOUT)
    gx, gy = np.meshgrid(grid, grid)
    top.contourf(gx, gy, 100 * np.asarray(z), levels=PATHS_LEVELS, cmap="Greys_r", alpha=0.6)
    top.add_patch(plt.Circle((0, 0), R, fill=False, color="black", lw=1))
    if cap_radius > 0:
        top.add_patch(plt.Circle((0, 0), cap_radius, color="black"))
    top.set_aspect("equal")
    top.set(xlim=(-R, R), ylim=(-R, R), xlabel="x (m)", ylabel="y (m)", title="paths")
    side.set(xlabel="time (s)", ylabel="r (m)", title="distance from the centre")
    side.grid(alpha=0.3)
    return fig


def draw_paths(fig, ds, title=""):
    """Add the paths of ``ds`` (see :func:`paths_figure`) to a
    :func:`paths_background`; returns the figure. A noisy ensemble (``ds``
    has ``template``: each column's vehicle) is drawn by :func:`draw_ensemble`."""
    if "template" in ds:
        return draw_ensemble(fig, ds, title)
    top, side = fig.axes[:2]
    times, x, y = np.asarray(ds["time"]), np.asarray(ds["x"]), np.asarray(ds["y"])
    for k, name in enumerate(np.asarray(ds["vehicle"])):
        line, = top.plot(x[:, k], y[:, k], lw=0.8, label=str(name))
        top.plot(x[0, k], y[0, k], "o", color=line.get_color(), ms=4)
        side.plot(times, np.hypot(x[:, k], y[:, k]), lw=0.8, color=line.get_color(), label=str(name))
    if title:
        top.set_title(title)
    side.legend(fontsize=8)
    return fig


FAINT_TRIALS = 60  # trials drawn (faintly) behind an ensemble's mean; the band is over all of them


def draw_ensemble(fig, ds, title=""):
    """The trials of a noisy ensemble on a :func:`paths_background`: for each
    vehicle (``ds["template"]``: the vehicle of each column; docs/noise.md)
    its trials faint in the top view, and r(t) as the mean over its trials
    still running with a band of one standard deviation either side, the
    trials faint behind. Returns the figure."""
    top, side = fig.axes[:2]
    times, x, y = np.asarray(ds["time"]), np.asarray(ds["x"]), np.asarray(ds["y"])
    template = np.asarray(ds["template"]).astype(str)
    r = np.hypot(x, y)
    for k, name in enumerate(dict.fromkeys(template)):
        columns = np.flatnonzero(template == name)
        colour = f"C{k % 10}"
        faint = columns[:FAINT_TRIALS]
        top.plot(x[:, faint], y[:, faint], lw=0.5, color=colour, alpha=0.25)
        top.plot(x[0, columns[0]], y[0, columns[0]], "o", color=colour, ms=4,
                 label=f"{name}: {len(columns)} trials")
        side.plot(times, r[:, faint], lw=0.4, color=colour, alpha=0.2)
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # no trial running at some times: NaN, not drawn
            mean, spread = np.nanmean(r[:, columns], axis=1), np.nanstd(r[:, columns], axis=1)
        side.fill_between(times, mean - spread, mean + spread, color=colour, alpha=0.3, lw=0,
                          label=f"{name}: mean +- 1 s.d.")
        side.plot(times, mean, color=colour, lw=1.6)
    if title:
        top.set_title(title)
    top.legend(fontsize=8)
    side.set_title("distance from the centre (trials still running)")
    side.legend(fontsize=8)
    return fig


# -- many vehicles (docs/many-vehicles.md) -------------------------------------

def separation_figure(result):
    """Cohesion (paper Fig. 7c-d): separation against time for each mass ratio,
    coupled (solid) and uncoupled (dashed), and the separation at 30 s against
    m21. ``result``: :func:`rubbersheet.experiments.cohesion_experiment`."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    cmap = plt.get_cmap("viridis")
    ratios = result["ratios"]
    for k, (ratio, on, off) in enumerate(zip(ratios, result["coupled"], result["uncoupled"])):
        color = cmap(k / max(len(ratios) - 1, 1))
        left.plot(on["times"], 100 * on["separation"], color=color, lw=1.2, label=f"m21 = {ratio:.2f}")
        left.plot(off["times"], 100 * off["separation"], color=color, lw=0.9, ls="--")
        if on["time_to_contact"] is not None:
            left.axvline(on["time_to_contact"], color=color, lw=0.6, ls=":")
    left.axhline(100 * result["contact_distance"], color="red", lw=0.8, label="contact (2 R_v)")
    left.set(xlabel="time (s)", ylabel="separation |r1 - r2| (cm)",
             title="separation (solid: coupled, dashed: each car alone)")
    left.grid(alpha=0.3)
    left.legend(fontsize=7, ncol=2)
    right.plot(ratios, [100 * on["separation_at"] for on in result["coupled"]], "o-", label="coupled")
    right.plot(ratios, [100 * off["separation_at"] for off in result["uncoupled"]], "s--",
               label="coupling off")
    right.axhline(100 * result["contact_distance"], color="red", lw=0.8, label="contact")
    at = result["coupled"][0]["at"] if result["coupled"] else 30.0
    right.set(xlabel="mass ratio m21 = m2 / m1, leading / trailing (dimensionless)",
              ylabel=f"separation at {at:g} s (cm)", title=f"separation at {at:g} s against m21")
    if len(ratios) == 1:
        _one_point_note(right, f"one mass ratio (m21 = {ratios[0]:g}): rubbersheet experiment cohesion\n"
                        "runs the range of m21")
    right.grid(alpha=0.3)
    right.legend(fontsize=8)
    return fig


def controller_figure(result):
    """The tilt controller (paper Fig. 8d-f): speed and tilt of the controlled
    car against time, its path relative to the passive car (lab orientation)
    with the exclusion circle 2 R_v, and the margin b / 2 R_v against the gain.
    ``result``: :func:`rubbersheet.experiments.controller_experiment`."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.4), constrained_layout=True)
    (speed, tilt), (path, margin) = axes
    cmap = plt.get_cmap("plasma")
    gains = result["gains"]
    two_rv = result["contact_distance"]
    for k, m in enumerate(result["runs"]):
        color = cmap(0.85 * k / max(len(gains) - 1, 1))
        label = f"A = {m['gain']:g}" + (" (touch)" if m["touched"] else "")
        speed.plot(m["times"], m["speed"], color=color, lw=1, label=label)
        tilt.plot(m["times"], np.degrees(m["tilt"]), color=color, lw=1, label=label)
        rel = m["relative"]
        path.plot(100 * rel[:, 0], 100 * rel[:, 1], color=color, lw=1, label=label)
        path.plot(100 * rel[0, 0], 100 * rel[0, 1], "o", color=color, ms=4)
    tilt.axhline(result["gamma0_deg"], color="black", lw=0.8, ls="--", label="gamma0")
    path.add_patch(plt.Circle((0, 0), 100 * two_rv, color="red", alpha=0.25, label="exclusion zone 2 R_v"))
    path.plot(0, 0, "k+")
    speed.set(xlabel="time (s)", ylabel="speed (m/s)", title="controlled car: speed")
    tilt.set(xlabel="time (s)", ylabel="tilt (deg)", title="controlled car: tilt")
    path.set(xlabel="x_c - x_p (cm)", ylabel="y_c - y_p (cm)", title="controlled car seen from the passive car")
    path.set_aspect("equal", adjustable="datalim")
    ratios = [m["margin"] / two_rv for m in result["runs"]]
    margin.plot(gains, ratios, "o-", label="margin b / 2 R_v")
    margin.axhline(1.0, color="red", lw=0.8, label="contact")
    margin.set_ylim(0.0, 1.15 * max(1.0, *ratios))
    margin.set(xlabel="gain A (dimensionless)", ylabel="margin b / 2 R_v (dimensionless)",
               title=f"margin (gamma0 = {result['gamma0_deg']:.3g} deg)")
    if len(gains) == 1:
        margin.set_xlim(gains[0] - 2, gains[0] + 2)
        _one_point_note(margin, f"one gain (A = {gains[0]:g}): rubbersheet experiment controller\n"
                        "runs the range of A")
    for ax in (speed, tilt, path, margin):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    return fig


def _one_point_note(ax, text):
    """Say, on a panel of a quantity against a parameter, why it has one point
    (a preset run has one value of the parameter)."""
    ax.text(0.5, 0.06, text, transform=ax.transAxes, ha="center", va="bottom", fontsize=8,
            bbox=dict(facecolor="white", alpha=0.85, lw=0))


def swarm_figure(membrane, ds, title=""):
    """Many vehicles: start and end positions (top view) and the spread of r
    against time (median and 5-95 % band). ``membrane``, ``ds``: see
    :func:`paths_figure`."""
    return draw_swarm(membrane.radius, membrane.cap_radius, ds, title)


def draw_swarm(radius, cap_radius, ds, title=""):
    """:func:`swarm_figure` of a frame of ``radius`` (m) with a cap of
    ``cap_radius`` (m, 0: none): plain numbers, as :func:`paths_background`."""
    R = radius
    fig, (top, side) = plt.subplots(1, 2, figsize=(11, 4.6))
    fig.subplots_adjust(**PATHS_LAYOUT)
    times, x, y = np.asarray(ds["time"]), np.asarray(ds["x"]), np.asarray(ds["y"])
    top.add_patch(plt.Circle((0, 0), R, fill=False, color="black", lw=1))
    if cap_radius > 0:
        top.add_patch(plt.Circle((0, 0), cap_radius, color="black"))
    top.scatter(x[0], y[0], s=0.5, color="0.6", label="start")
    last = np.array([np.flatnonzero(np.isfinite(col))[-1] if np.isfinite(col).any() else 0 for col in x.T])
    top.scatter(x[last, np.arange(x.shape[1])], y[last, np.arange(x.shape[1])], s=0.5, color="C0",
                label="end")
    top.set_aspect("equal")
    top.set(xlim=(-R, R), ylim=(-R, R), xlabel="x (m)", ylabel="y (m)",
            title=title or f"{x.shape[1]} vehicles")
    top.legend(fontsize=8, markerscale=10)
    r = np.hypot(x, y)
    with np.errstate(all="ignore"):
        lo, mid, hi = np.nanpercentile(r, [5, 50, 95], axis=1)
    side.fill_between(times, lo, hi, alpha=0.3, label="5-95 %")
    side.plot(times, mid, label="median")
    side.set(xlabel="time (s)", ylabel="r (m)", title="distance from the centre")
    side.grid(alpha=0.3)
    side.legend(fontsize=8)
    return fig


def rhs_cost_figure(costs, slopes):
    """Cost of one right-hand side against N, log-log, per method and sheet.
    ``costs``: {label: (N array, seconds array)}; ``slopes``: {label: fitted
    slope of log cost against log N}."""
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True)
    for label, (n, sec) in costs.items():
        ax.loglog(n, sec, "o-", label=f"{label}: slope {slopes[label]:.2f}")
    ax.set(xlabel="number of vehicles N", ylabel="time of one right-hand side (s)",
           title="membrane coupling: direct sum against FMM")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig
