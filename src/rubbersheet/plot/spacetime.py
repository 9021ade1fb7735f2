"""Figures of the effective spacetime (paper Fig. 4a, 4b and Fig. S3).

- :func:`potential_figure`: V(r; ell) (eq. effPot) for a family of ell, the
  circular orbits marked (Fig. 4a).
- :func:`precession_figure`: precession per radial period against 1/ell, by
  quadrature of eq. du2 and by the perturbative formula (Fig. 4b).
- :func:`geodesics_figure`: the vehicle's path, the geodesic of its metric and
  the sheet's spatial geodesic (eq. spaGeod) on one plot (Fig. S3).

Each ``draw_*`` function draws on a given matplotlib Axes (to combine panels);
each ``*_figure`` function returns a new :class:`matplotlib.figure.Figure` on
the Agg canvas, without pyplot (no global state, nothing to close). Write them
with :func:`rubbersheet.io.files.save_figure`; :func:`new_figure` gives an
empty one to draw several panels on. The data functions
(:func:`potential_family`, :func:`precession_against_inverse_ell`) compute
what is drawn, for checks.
"""

from __future__ import annotations

import functools
import math
from typing import Optional

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

FRACTIONS = (1.0, 0.97, 0.92, 0.85, 0.75)   # ell / ell_max of the curves of Fig. 4a
CURVE_POINTS = 600
PRECESSION_STARTS = 41                      # starts (heading 90 deg) across the domain for Fig. 4b


def _quiet(function):
    """Evaluate with log(0) and 1/0 quiet: V and h are infinite at r = 0 of a
    sheet without a cap, which the library handles."""

    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with np.errstate(divide="ignore"):
            return function(*args, **kwargs)

    return wrapper


def new_figure(size) -> Figure:
    """A Figure of ``size`` (inches) on the Agg canvas, constrained layout."""
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _radii(st, r=None):
    if r is not None:
        return np.asarray(r, dtype=float)
    lo, hi = st.turning.r_min, st.turning.r_max
    return np.linspace(lo + 1e-3 * (hi - lo), hi, CURVE_POINTS)   # V is infinite at r = 0


def reference_orbit(st, r_circular: Optional[float] = None):
    """The stable circular orbit whose ell_max scales the family of Fig. 4a:
    the one at ``r_circular`` if given (the orbit a vehicle oscillates about),
    else the first stable one; None if there is none."""
    stable = [o for o in st.circular_orbits() if o.stable]
    if not stable:
        return None
    if r_circular is None:
        return stable[0]
    return min(stable, key=lambda o: abs(o.radius - r_circular))


@_quiet
def potential_family(st, fractions=FRACTIONS, r=None, orbit=None):
    """``(orbit, r, curves)``: the reference circular orbit (see
    :func:`reference_orbit`), the radii r (m) and for each ell = fraction *
    ell_max: ``(ell, V(r; ell), radii of the minima of V)``. ValueError if the
    spacetime has no stable circular orbit and none is given."""
    orbit = reference_orbit(st) if orbit is None else orbit
    if orbit is None:
        raise ValueError("the spacetime has no stable circular orbit at this speed: no family of ell to draw")
    r = _radii(st, r)
    curves = [(f * orbit.ell, st.effective_potential(r, f * orbit.ell), st.potential_minima(f * orbit.ell))
              for f in fractions]
    return orbit, r, curves


@_quiet
def precession_against_inverse_ell(st, radii, heading: float = math.pi / 2, *, perturbative: bool = False):
    """Rows ``(1/|ell| (s/m^2), precession (deg))`` for starts at each r0 in
    ``radii`` (m) with ``heading`` (rad); the quadrature of eq. du2, or with
    ``perturbative`` a third column, the perturbative formula (NaN where
    undefined). Starts whose orbit is not bound are left out."""
    rows = []
    for r0 in radii:
        p = st.predict_orbit(float(r0), heading)
        if p.precession_quadrature is None:
            continue
        row = [1 / abs(p.ell), math.degrees(p.precession_quadrature)]
        if perturbative:
            pert = p.precession_perturbative
            row.append(math.nan if pert is None else math.degrees(pert))
        rows.append(row)
    return np.array(rows, dtype=float).reshape(-1, 3 if perturbative else 2)


@_quiet
def draw_potential(ax, st, *, ell: Optional[float] = None, r_turning=None, r_circular: Optional[float] = None,
                   fractions=FRACTIONS, r=None, label: str = "vehicle"):
    """Fig. 4a on ``ax``: V(r; ell) for ell = fraction * ell_max of the
    reference circular orbit (minima as black dots), every circular orbit at
    (r_c, 1/2) (filled: stable, open: unstable), the allowed level V = 1/2,
    and, if ``ell`` is given, the vehicle's own curve with its turning points."""
    r = _radii(st, r)
    orbit = reference_orbit(st, r_circular)
    values = []
    if orbit is not None:
        _, _, curves = potential_family(st, fractions, r, orbit)
        for (e, V, minima), f in zip(curves, fractions):
            ax.plot(r, V, lw=1, label=f"ell = {f:g} ell_max = {e:.4g} m$^2$/s")
            values.append(V)
            for m in minima:
                ax.plot(m, float(st.effective_potential(m, e)), "k.", ms=5)
    if ell is not None:
        V = st.effective_potential(r, ell)
        values.append(V)
        ax.plot(r, V, "k-", lw=2, label=f"{label}: ell = {ell:.4g} m$^2$/s")
        for rt in r_turning or ():
            ax.plot(rt, 0.5, "kx", ms=7)
    for o in st.circular_orbits():
        ax.plot(o.radius, 0.5, "o", color="red", mfc="red" if o.stable else "white", ms=6,
                label=f"circular, r_c = {o.radius:.3f} m ({'stable' if o.stable else 'unstable'})")
    ax.axhline(0.5, ls="--", c="gray", lw=0.8)
    if values:
        finite = np.concatenate([v[np.isfinite(v)] for v in values])
        low = float(min(np.min(finite), 0.5)) if finite.size else 0.5
        span = max(0.5 - low, 1e-4)
        ax.set_ylim(low - 0.15 * span, 0.5 + 0.6 * span)
    ax.set(xlabel="r (m)", ylabel="V(r; ell) (dimensionless, in units of c$^2$)", xlim=(r[0], r[-1]),
           title=f"effective potential, v = {st.speed:g} m/s")
    ax.legend(fontsize=6, loc="upper right")


def potential_figure(st, **options) -> Figure:
    """Fig. 4a as a Figure (options as for :func:`draw_potential`)."""
    fig = new_figure((5.5, 4.0))
    draw_potential(fig.add_subplot(), st, **options)
    return fig


@_quiet
def draw_precession(ax, st, *, radii=None, heading: float = math.pi / 2, mark=None, label: str = "vehicle"):
    """Fig. 4b on ``ax``: precession per radial period (deg; > 0 prograde)
    against 1/|ell| for starts across the domain (``radii``, m) at
    ``heading`` (rad): the quadrature of eq. du2 and the perturbative formula
    2 pi / omega - 2 pi. ``mark = (ell, precession_deg)``: the vehicle's own
    orbit."""
    if radii is None:
        lo, hi = st.turning.r_min, st.turning.r_max
        radii = np.linspace(lo, hi, PRECESSION_STARTS + 2)[1:-1]
    data = precession_against_inverse_ell(st, radii, heading, perturbative=True)
    if len(data):
        order = np.argsort(data[:, 0])
        data = data[order]
        ax.plot(data[:, 0], data[:, 1], ".-", label="quadrature (eq. du2)")
        ax.plot(data[:, 0], data[:, 2], "--", lw=1, label="perturbative, 2 pi/omega - 2 pi")
    else:
        ax.text(0.5, 0.5, "no bound orbits from these starts", transform=ax.transAxes, ha="center")
    if mark is not None and mark[0] and mark[1] is not None:
        ax.plot(1 / abs(mark[0]), mark[1], "r*", ms=11, label=label)
    ax.set(xlabel="1/ell (s/m$^2$)", ylabel="precession per radial period (deg)",
           title=f"precession, starts at {math.degrees(heading):g} deg, v = {st.speed:g} m/s")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)


def precession_figure(st, **options) -> Figure:
    """Fig. 4b as a Figure (options as for :func:`draw_precession`)."""
    fig = new_figure((5.5, 4.0))
    draw_precession(fig.add_subplot(), st, **options)
    return fig


def draw_geodesics(ax, sheet_radius: float, vehicle_xy, geodesic_xy, spatial_xy, *, cap_radius: float = 0.0,
                   labels=("vehicle (engine)", "geodesic of the vehicle metric", "spatial geodesic of the sheet")):
    """Fig. S3 on ``ax``: the vehicle's path, its spacetime geodesic and the
    sheet's spatial geodesic, each (n, 2) positions (m; NaN rows are gaps),
    inside the frame (radius ``sheet_radius``) and around the cap."""
    ax.plot(*np.asarray(vehicle_xy).T, lw=3, c="0.7", label=labels[0])
    ax.plot(*np.asarray(geodesic_xy).T, "r--", lw=1, label=labels[1])
    ax.plot(*np.asarray(spatial_xy).T, "b-", lw=1, label=labels[2])
    for xy in (vehicle_xy, geodesic_xy, spatial_xy):
        xy = np.asarray(xy)
        if len(xy):
            ax.plot(*xy[0], "k.", ms=6)
    ax.add_patch(Circle((0, 0), sheet_radius, fill=False))
    if cap_radius > 0:
        ax.add_patch(Circle((0, 0), cap_radius, fill=False, ls=":"))
    ax.set(aspect="equal", xlabel="x (m)", ylabel="y (m)", xlim=(-1.05 * sheet_radius, 1.05 * sheet_radius),
           ylim=(-1.05 * sheet_radius, 1.05 * sheet_radius))
    ax.legend(fontsize=7, loc="lower left")


def geodesics_figure(sheet_radius: float, vehicle_xy, geodesic_xy, spatial_xy, *, title: str = "",
                     **options) -> Figure:
    """Fig. S3 as a Figure (options as for :func:`draw_geodesics`)."""
    fig = new_figure((4.8, 4.8))
    ax = fig.add_subplot()
    draw_geodesics(ax, sheet_radius, vehicle_xy, geodesic_xy, spatial_xy, **options)
    if title:
        ax.set_title(title, fontsize=9)
    return fig


def design_figure(near, precession, eccentric=None, path=None) -> Figure:
    """The programmed Schwarzschild analog (docs/spacetime.md): (a) target
    against simulated precession per radial period, (b) the speed law g
    against tilt (knots and the table), (c) the eccentric design's simulated
    path beside the Schwarzschild geodesic.

    ``near``: a :class:`~rubbersheet.spacetime.design.SpeedDesign`;
    ``precession``: dict with arrays ``radius`` (m), ``target``, ``simulated``
    (rad); ``eccentric`` (optional): (design, dict with ``phi`` (rad),
    ``r_car``, ``r_geodesic`` (m), ``max_error`` (m))."""
    from ..physics.speed import hermite, table_knots

    panels = 3 if eccentric is not None else 2
    fig = new_figure((4.2 * panels, 4.0))
    axes = [fig.add_subplot(1, panels, k + 1) for k in range(panels)]
    r = np.linspace(near.r_min, near.r_max, 200)
    ax = axes[0]
    ax.plot(r, np.degrees(near.target(r)), "k-", lw=1, label="target")
    ax.plot(precession["radius"], np.degrees(precession["simulated"]), "ro", ms=5, mfc="none",
            label="simulated (engine)")
    ax.set(xlabel="r_c (m)", ylabel="precession per radial period (deg)", title="near-circular orbits")
    ax.legend(fontsize=8)
    ax = axes[1]
    for design, style, label in ((near, "b", "near-circular design"),
                                 (eccentric[0] if eccentric is not None else None, "g", "eccentric design")):
        if design is None:
            continue
        tilts, g, _ = table_knots(design.law)
        x = np.linspace(tilts[0], tilts[-1], 300)
        p = design.law.packed
        ax.plot(np.degrees(x), [hermite(float(t), p) for t in x], style + "-", lw=1, label=label)
        ax.plot(np.degrees(tilts), g, style + "o", ms=3)
    ax.set(xlabel="tilt gamma (deg)", ylabel="g = v / v0 (dimensionless)", title="speed tables (knots: dots)")
    ax.legend(fontsize=8)
    if eccentric is not None:
        design, path = eccentric
        ax = axes[2]
        phi = path["phi"]
        ax.plot(path["r_geodesic"] * np.cos(phi), path["r_geodesic"] * np.sin(phi), lw=3, c="0.75",
                label="Schwarzschild geodesic")
        ax.plot(path["r_car"] * np.cos(phi), path["r_car"] * np.sin(phi), "r-", lw=0.8, label="car (engine)")
        ax.set(aspect="equal", xlabel="x (m)", ylabel="y (m)",
               title=f"M = {design.orbit['mass']:g} m: max |dr| = {1e3 * path['max_error']:.2g} mm")
        ax.legend(fontsize=8, loc="lower left")
    return fig
