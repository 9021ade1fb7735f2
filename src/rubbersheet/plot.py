"""Figures. Thin: each function draws what the layers above computed."""

from __future__ import annotations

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


def paths_figure(membrane, ds, title=""):
    """Vehicle paths over the bare sheet (top view) and r(t) of each vehicle."""
    R = membrane.radius
    fig, (top, side) = plt.subplots(1, 2, figsize=(11, 4.6), constrained_layout=True)
    grid = np.linspace(-R, R, 161)
    gx, gy = np.meshgrid(grid, grid)
    r = np.hypot(gx, gy)
    z = np.where(r <= R, membrane.bare_height(np.minimum(r, R), 0 * r), np.nan)
    top.contourf(gx, gy, 100 * z, levels=20, cmap="Greys_r", alpha=0.6)
    top.add_patch(plt.Circle((0, 0), R, fill=False, color="black", lw=1))
    if membrane.has_cap:
        top.add_patch(plt.Circle((0, 0), membrane.cap_radius, color="black"))
    for name in ds.vehicle.values:
        v = ds.sel(vehicle=name)
        line, = top.plot(v.x, v.y, lw=0.8, label=str(name))
        top.plot(v.x[0], v.y[0], "o", color=line.get_color(), ms=4)
        side.plot(ds.time, np.hypot(v.x, v.y), lw=0.8, color=line.get_color(), label=str(name))
    top.set_aspect("equal")
    top.set(xlim=(-R, R), ylim=(-R, R), xlabel="x (m)", ylabel="y (m)", title=title or "paths")
    side.set(xlabel="time (s)", ylabel="r (m)", title="distance from the centre")
    side.grid(alpha=0.3)
    side.legend(fontsize=8)
    return fig
