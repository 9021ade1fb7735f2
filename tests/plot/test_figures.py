"""Figures a paper would print: every axis labelled with its unit, an
ensemble drawn as mean +- spread, a panel of one point that says why, and
movie text readable at 320 px. Cheap: hand-made results, no integration."""

import math
import re

import matplotlib.text
import numpy as np
import pytest

from rubbersheet import plot
from rubbersheet.physics import Membrane
from rubbersheet.physics.vehicle import Vehicle
from rubbersheet.plot.movie import MIN_FONT_PX, SheetMovie, vehicles_of
from rubbersheet.plot.surface import membrane_3d_figure
from rubbersheet.spacetime import AxisymmetricSpacetime, TurningLaw
from rubbersheet.plot import spacetime as spacetime_figures

SHEET = Membrane.preset("paper-D13.9")
UNIT = re.compile(r"[(\[][^()\[\]]+[)\]]")  # "(m)", "[m/s]", "(dimensionless)", ...
COUNTS = ("number of",)  # a count needs no unit


def unlabelled(fig):
    """Every axis with tick labels whose label is empty or names no unit:
    (axes title, axis, label)."""
    fig.canvas.draw()
    bad = []
    for ax in fig.axes:
        for name in ("xaxis", "yaxis", "zaxis"):
            axis = getattr(ax, name, None)
            if axis is None or not axis.get_visible() or not any(t.get_visible() and t.get_text().strip()
                                                                 for t in axis.get_ticklabels()):
                continue  # no scale shown (a twin's shared x, a colour bar's short side)
            label = axis.get_label_text().strip()
            if not label or not (UNIT.search(label) or label.startswith(COUNTS)):
                bad.append((ax.get_title(), name, label))
    plot.plt.close(fig)
    return bad


def orbit(n=200, trials=1, r0=0.6, seed=0):
    """Circles with a little noise: (times, x, y), x and y (n, trials)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 20.0, n)
    r = r0 + 0.05 * np.sin(t)[:, None] + 0.01 * rng.standard_normal((1, trials)) * t[:, None] / 20
    phi = 0.3 * t[:, None] + 0.01 * rng.standard_normal((1, trials))
    return t, r * np.cos(phi), r * np.sin(phi)


def paths_data(trials=1, names=None):
    t, x, y = orbit(trials=trials)
    data = dict(time=t, vehicle=np.array(names or [f"v{k}" for k in range(trials)], dtype=object), x=x, y=y)
    return data


def ensemble_data(trials=12):
    data = paths_data(trials, [f"light.t{k}" for k in range(trials)])
    data["x"][150:, 0] = data["y"][150:, 0] = np.nan  # a trial that reached the cap
    return data | dict(template=np.array(["light"] * trials))


def controller_result(gains):
    t = np.linspace(0, 10, 50)
    runs = [dict(gain=g, times=t, speed=0.1 + 0 * t, tilt=0.05 + 0 * t, touched=g < 2,
                 relative=np.column_stack([0.2 + 0.01 * t, 0.01 * t]), margin=0.1 + 0.02 * g) for g in gains]
    return dict(gains=list(gains), gamma0_deg=2.9, runs=runs, contact_distance=0.1)


def cohesion_result(ratios):
    t = np.linspace(0, 30, 60)
    one = lambda s: dict(times=t, separation=s - 0.001 * t, time_to_contact=None, separation_at=s - 0.03, at=30.0)  # noqa: E731
    return dict(ratios=list(ratios), coupled=[one(0.45) for _ in ratios], uncoupled=[one(0.47) for _ in ratios],
                contact_distance=0.1)


def heavy_spacetime():
    return AxisymmetricSpacetime(TurningLaw.membrane(Membrane.preset("paper-D9.6"), Vehicle.preset("paper-heavy")),
                                 0.2)


FIGURES = {
    "membrane": lambda: plot.membrane_figure(SHEET, [(0.6, 0.0)], [0.165], [0.05], resolution=41),
    "membrane-3d": lambda: membrane_3d_figure(SHEET, [(0.6, 0.0)], [0.165], [0.05]),
    "paths": lambda: plot.paths_figure(SHEET, paths_data(2)),
    "ensemble": lambda: plot.paths_figure(SHEET, ensemble_data()),
    "swarm": lambda: plot.swarm_figure(SHEET, paths_data(30)),
    "cohesion": lambda: plot.separation_figure(cohesion_result([1.0, 1.3, 1.37])),
    "cohesion-one-ratio": lambda: plot.separation_figure(cohesion_result([1.37])),
    "controller": lambda: plot.controller_figure(controller_result([0.0, 2.0, 8.0])),
    "controller-one-gain": lambda: plot.controller_figure(controller_result([4.0])),
    "rhs-cost": lambda: plot.rhs_cost_figure({"direct": (np.array([10, 100]), np.array([1e-5, 1e-3]))},
                                             {"direct": 2.0}),
    "potential": lambda: spacetime_figures.potential_figure(heavy_spacetime()),
    "precession": lambda: spacetime_figures.precession_figure(heavy_spacetime(), radii=np.linspace(0.45, 0.75, 4)),
    "geodesics": lambda: spacetime_figures.geodesics_figure(1.2, *[np.column_stack(orbit()[1:])[:, :2]] * 3,
                                                            cap_radius=0.05),
}


@pytest.mark.parametrize("name", FIGURES)
def test_every_axis_has_a_label_with_its_unit(name):
    assert unlabelled(FIGURES[name]()) == []


def test_the_reports_cheap_figures_have_their_units(monkeypatch, tmp_path):
    """The report's sections that integrate nothing (k(r), circular orbits)."""
    from rubbersheet.report import sections

    drawn = []
    ctx = sections.Context(tmp_path, quick=True)
    monkeypatch.setattr(ctx, "figure", lambda fig, name: drawn.append((name, unlabelled(fig))) or name)
    sections.turning_constant_section(ctx)
    sections.circular_orbits(ctx)
    assert drawn == [("turning.png", []), ("circular.png", [])]


def test_an_ensemble_is_its_mean_and_spread_with_the_trials_faint():
    data = ensemble_data(12)
    fig = plot.paths_figure(SHEET, data)
    top, side = fig.axes[:2]
    (band,) = side.collections
    r = np.hypot(data["x"], data["y"])
    mean, spread = np.nanmean(r, axis=1), np.nanstd(r, axis=1)
    vertices = band.get_paths()[0].vertices
    assert vertices[:, 1].max() == pytest.approx(np.max(mean + spread)) and \
        vertices[:, 1].min() == pytest.approx(np.min(mean - spread))
    solid = [line for line in side.lines if line.get_alpha() is None]
    assert len(solid) == 1 and np.allclose(solid[0].get_ydata(), mean)  # the mean: the one solid line
    faint = [line for line in side.lines + top.lines if line.get_alpha() is not None]
    assert len(faint) == 2 * 12 and all(line.get_alpha() <= 0.3 for line in faint)
    assert [t.get_text() for t in top.get_legend().get_texts()] == ["light: 12 trials"]
    plot.plt.close(fig)


@pytest.mark.parametrize("kind, make, words", [
    ("controller", lambda: plot.controller_figure(controller_result([4.0])), "one gain (A = 4)"),
    ("cohesion", lambda: plot.separation_figure(cohesion_result([1.37])), "one mass ratio (m21 = 1.37)"),
])
def test_a_panel_of_one_point_says_why(kind, make, words):
    fig = make()
    panel = fig.axes[-1]
    assert any(words in t.get_text() for t in panel.texts), [t.get_text() for t in panel.texts]
    plot.plt.close(fig)
    several = controller_result([0.0, 2.0]) if kind == "controller" else cohesion_result([1.0, 1.3])
    fig = plot.controller_figure(several) if kind == "controller" else plot.separation_figure(several)
    assert len(fig.axes[-1].texts) == 0
    plot.plt.close(fig)


@pytest.mark.parametrize("size", [320, 640])
def test_movie_text_is_at_least_the_minimum_in_pixels_and_inside_the_frame(size, monkeypatch):
    """Font size in pixels = points * dpi / 72, the frame's dpi being size / 6.4 in.
    Only the text a frame draws counts (an axis keeps tick labels beyond its
    limits that it does not draw)."""
    import xarray as xr

    (t, x1, y1), (_, x2, y2) = orbit(n=20, r0=0.5), orbit(n=20, r0=0.9)
    x, y = np.hstack([x1, -x2]), np.hstack([y1, -y2])
    ds = xr.Dataset(dict(x=(("time", "vehicle"), x), y=(("time", "vehicle"), y)),
                    coords=dict(time=t, vehicle=["heavy", "light"]))
    movie = SheetMovie(ds, *vehicles_of(ds, SHEET, [0.165, 0.045], [0.05, 0.04]), t[[0, -1]], size=size,
                       resolution=21, title="run.nc")
    movie.draw(1)
    drawn, draw_text = [], matplotlib.text.Text.draw

    def recorded(text, renderer):
        if text.get_visible() and text.get_text().strip():
            drawn.append(text)
        return draw_text(text, renderer)

    monkeypatch.setattr(matplotlib.text.Text, "draw", recorded)
    movie.fig.canvas.draw()
    renderer = movie.fig.canvas.get_renderer()
    width, height = movie.fig.canvas.get_width_height()
    assert (width, height) == (size, round(size * 5.5 / 6.4))
    assert len(drawn) >= 10  # title, time, names, axis labels, ticks
    for text in drawn:
        pixels = text.get_fontsize() * movie.fig.dpi / 72
        assert pixels >= MIN_FONT_PX - 1e-9, (text.get_text(), pixels)
        if text in (movie.labels[0], movie.labels[1]):
            continue  # the names follow the cars (near the frame's edge they may leave the view)
        box = text.get_window_extent(renderer)
        assert box.x0 >= -1 and box.y0 >= -1 and box.x1 <= width + 1 and box.y1 <= height + 1, text.get_text()
    assert math.isclose(movie.fig.dpi, size / 6.4)
    plot.plt.close(movie.fig)
