"""Outputs for the lab (issue 15, items 3-6): the citation in every file,
plain and Motive CSV out (round trips through the readers and `analyze`),
movies and the 3-D view of the sheet."""

import json
import math
import subprocess

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from rubbersheet.cli import app
from rubbersheet.io.citation import ARXIV_ID, BIBTEX, CITATION, with_citation
from rubbersheet.io.export import body_quaternions, plain_csv_paths, write_motive_csv, write_plain_csv
from rubbersheet.io.mocap import read_motive_csv, read_plain_csv, read_recording
from rubbersheet.io.trajectory import read_netcdf
from support.scenarios import two_cars

runner = CliRunner()

ORBIT = """
[membrane]
preset = "paper-D13.9"

[[vehicle]]
name = "heavy"
preset = "paper-heavy"
speed = 0.2
r0 = 0.8
heading0 = 90.0

[run]
duration = 30.0
sample_rate = 30.0
"""


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """One run through the CLI with every export: (summary, output directory)."""
    tmp = tmp_path_factory.mktemp("outputs")
    scenario = tmp / "orbit.toml"
    scenario.write_text(ORBIT)
    result = runner.invoke(app, ["simulate", str(scenario), "-o", str(tmp / "out"), "--json", "--csv", "--motive"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout), tmp / "out"


def synthetic(n_time=50, names=("a", "b,c")):
    """A hand-made trajectory: two vehicles on circles, the second ending early."""
    t = np.arange(n_time) / 20.0
    phase = np.array([0.0, 2.0])
    r = np.array([0.5, 0.7])
    x = r * np.cos(0.3 * t[:, None] + phase)
    y = r * np.sin(0.3 * t[:, None] + phase)
    heading = np.angle(np.exp(1j * (0.3 * t[:, None] + phase + math.pi / 2)))
    tilt = np.broadcast_to([0.1, 0.05], x.shape).copy()
    z = -0.1 + 0.01 * np.cos(t)[:, None] + 0 * x
    for v in (x, y, z, heading, tilt):
        v[n_time // 2:, 1] = np.nan
    speed = np.where(np.isfinite(x), 0.3 * r, np.nan)
    data = dict(x=x, y=y, z=z, heading=heading, speed=speed, tilt=tilt)
    return xr.Dataset({k: (("time", "vehicle"), v) for k, v in data.items()},
                      coords=dict(time=t, vehicle=list(names)))


# -- citation ------------------------------------------------------------------------

def test_cite_prints_the_arxiv_reference_and_a_bibtex_entry():
    result = runner.invoke(app, ["cite"])
    assert result.exit_code == 0
    assert "arXiv:2004.03549" in result.stdout and ARXIV_ID == "2004.03549"
    assert "Field-mediated locomotor dynamics on highly deformable surfaces" in result.stdout
    assert BIBTEX in result.stdout
    entry = runner.invoke(app, ["cite", "--bibtex"]).stdout
    assert entry.strip() == BIBTEX.strip()
    assert entry.count("{") == entry.count("}") and "eprint        = {2004.03549}" in entry
    assert "doi" not in entry.lower()  # no journal reference could be confirmed: none is given


def test_every_output_file_carries_the_citation(simulated):
    from PIL import Image

    summary, out = simulated
    assert summary["citation"] == CITATION and "arXiv:2004.03549" in CITATION
    assert read_netcdf(out / "orbit.nc").attrs["citation"] == CITATION
    assert CITATION in Image.open(out / "orbit.png").text["Comment"]
    assert (out / "orbit.csv").read_text().splitlines()[0] == f"# {CITATION}"
    assert read_motive_csv(out / "orbit-motive.csv").attrs["take_name"] == "orbit"
    assert CITATION in (out / "orbit-motive.csv").read_text().splitlines()[0]
    assert with_citation({"a": 1}) == {"a": 1, "citation": CITATION}


def test_the_report_page_carries_the_citation():
    from rubbersheet.report.html import render

    page = render([], "t", "p", "f")
    assert CITATION.replace("'", "&#x27;") in page and "https://" not in page  # self-contained


# -- CSV out ----------------------------------------------------------------------------

def test_plain_csv_round_trip_one_file_per_vehicle(tmp_path):
    ds = synthetic()
    paths = write_plain_csv(ds, tmp_path / "run.csv")
    assert paths == plain_csv_paths(ds, tmp_path / "run.csv") == [tmp_path / "run-a.csv", tmp_path / "run-b_c.csv"]
    for i, path in enumerate(paths):
        back = read_plain_csv(path)
        assert back.sizes["time"] == ds.sizes["time"]
        for k in ("x", "y", "z"):  # blank cells after the run ended read as NaN
            np.testing.assert_allclose(back[k].values[:, 0], ds[k].values[:, i], rtol=0, atol=1e-9, equal_nan=True)
        np.testing.assert_allclose(back.time.values, ds.time.values, rtol=0, atol=1e-6)
    assert np.isnan(read_plain_csv(paths[1]).x.values[-1, 0])
    one = write_plain_csv(ds.isel(vehicle=[0]), tmp_path / "single.csv")
    assert one == [tmp_path / "single.csv"]


def test_motive_csv_round_trip_positions_tilt_and_heading(tmp_path):
    from scipy.spatial.transform import Rotation

    ds = synthetic()
    path = write_motive_csv(ds, tmp_path / "take.csv")
    back = read_recording(path)  # detected as Motive, Y-up turned to z-up
    assert back.attrs["format"] == "motive" and list(back.vehicle.values) == ["a", "b,c"]
    assert back.attrs["frame_rate"] == pytest.approx(20.0)
    for k in ("x", "y", "z", "tilt"):
        np.testing.assert_allclose(back[k].values, ds[k].values, rtol=0, atol=1e-8, equal_nan=True)
    # yaw: the body's forward axis, turned back to z-up, points along the heading
    from rubbersheet.io.export import TO_Y_UP

    q = body_quaternions(ds.heading.values[:, 0], ds.tilt.values[:, 0], ds.x.values[:, 0], ds.y.values[:, 0])
    forward = TO_Y_UP.T @ Rotation.from_quat(q).as_matrix() @ TO_Y_UP
    np.testing.assert_allclose(np.arctan2(forward[:, 1, 0], forward[:, 0, 0]), ds.heading.values[:, 0], atol=1e-12)
    # the body's up axis leans towards the centre (lone vehicle on an axisymmetric sheet)
    up = forward[:, :, 2]
    radial = np.column_stack([ds.x.values[:, 0], ds.y.values[:, 0]])
    assert np.all(np.einsum("ij,ij->i", up[:, :2], radial) < 0)
    np.testing.assert_allclose(np.arccos(up[:, 2]), ds.tilt.values[:, 0], atol=1e-12)


def test_motive_csv_leaves_out_samples_off_the_frame_grid_and_checks_its_unit(tmp_path):
    ds = synthetic(n_time=21)
    times = ds.time.values.copy()
    times[-1] = times[-2] + 0.01  # an event sample between frames
    back = read_motive_csv(write_motive_csv(ds.assign_coords(time=times), tmp_path / "t.csv",
                                            length_unit="Meters"))
    assert back.sizes["time"] == 20
    with pytest.raises(ValueError, match="length_unit = 'Furlongs' is not allowed"):
        write_motive_csv(ds, tmp_path / "u.csv", length_unit="Furlongs")


def test_simulate_motive_analyze_recovers_the_precession(simulated):
    summary, out = simulated
    simulated_precession = summary["vehicles"][0]["precession_deg"]
    assert summary["exports"] == [str(out / "orbit.csv"), str(out / "orbit-motive.csv")]
    for name in ("orbit-motive.csv", "orbit.csv"):
        result = runner.invoke(app, ["analyze", str(out / name), "--membrane", "paper-D13.9", "--centre", "0,0",
                                     "--json", "-o", str(out / "analysis")])
        assert result.exit_code == 0, result.output
        measured = json.loads(result.stdout)["trajectories"][0]
        assert measured["n_periapsides"] == summary["vehicles"][0]["n_periapsides"]
        # apsides from 30 Hz samples against the engine's dense output
        assert measured["precession_deg"] == pytest.approx(simulated_precession, abs=0.05)


# -- movies ------------------------------------------------------------------------------

def _movie_inputs():
    from rubbersheet.physics import Membrane

    return dict(membrane=Membrane.preset("paper-D13.9"), masses=[0.165, 0.045], radii=[0.05, 0.04])


def test_frame_times_follow_the_speed_or_the_count():
    from rubbersheet.plot.movie import frame_times

    times = np.array([0.0, 30.0])
    assert len(frame_times(times, fps=20, speed=1.5)) == 401  # 20 s of movie at 20 fps, both ends
    assert len(frame_times(times, fps=10)) == 201  # default: at most 20 s of movie
    np.testing.assert_allclose(frame_times(times, frames=7), np.linspace(0, 30, 7))
    with pytest.raises(ValueError, match="frames = 1 is not allowed"):
        frame_times(times, frames=1)
    with pytest.raises(ValueError, match="speed = -1.0 is not allowed"):
        frame_times(times, speed=-1.0)


def test_gif_has_the_frames_asked_for_and_the_citation(tmp_path):
    from PIL import Image

    from rubbersheet.plot.movie import animate

    seen = []
    path = animate(synthetic(), tmp_path / "m.gif", frames=9, size=160, resolution=41, progress=seen.append,
                   **_movie_inputs())
    with Image.open(path) as gif:
        assert gif.n_frames == 9 and gif.size[0] == 160
        assert CITATION in gif.info["comment"].decode()
    assert seen[-1] == 1.0 and len(seen) == 9
    assert [p.name for p in tmp_path.iterdir()] == ["m.gif"]  # no temporary file left


def test_mp4_has_the_frames_asked_for_and_follows_a_vehicle(tmp_path):
    import imageio_ffmpeg

    from rubbersheet.plot.movie import animate

    path = animate(synthetic(), tmp_path / "m.mp4", frames=11, size=160, resolution=41, follow="b,c",
                   **_movie_inputs())
    n_frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert n_frames == 11 and seconds == pytest.approx(11 / 20, abs=0.06)
    metadata = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-i", str(path), "-f", "ffmetadata",
                               "-"], capture_output=True, text=True, check=True).stdout
    assert f"comment=Cite: {CITATION}" in metadata


def test_a_swarm_is_drawn_as_dots_over_the_bare_sheet(tmp_path):
    from PIL import Image

    from rubbersheet.physics import Membrane
    from rubbersheet.plot import plt
    from rubbersheet.plot.movie import MAX_LOADED, SheetMovie, animate, vehicles_of

    n = MAX_LOADED + 6
    rng = np.random.default_rng(1)
    r, phi = rng.uniform(0.2, 1.0, n), rng.uniform(0, 2 * np.pi, n)
    t = np.arange(4) / 10.0
    x = r * np.cos(phi + 0.1 * t[:, None])
    y = r * np.sin(phi + 0.1 * t[:, None])
    ds = xr.Dataset(dict(x=(("time", "vehicle"), x), y=(("time", "vehicle"), y)),
                    coords=dict(time=t, vehicle=[f"v{k}" for k in range(n)]))
    inputs = dict(membrane=Membrane.preset("paper-D13.9"), masses=0.045, radii=0.01)
    movie = SheetMovie(ds, *vehicles_of(ds, **inputs), t, resolution=21)
    movie.draw(3)
    np.testing.assert_allclose(movie.dots.get_offsets(), np.column_stack([x[3], y[3]]))
    assert not movie.loaded and not hasattr(movie, "discs")
    plt.close(movie.fig)
    assert Image.open(animate(ds, tmp_path / "swarm.gif", frames=3, size=120, resolution=21, **inputs)).n_frames == 3


def test_without_ffmpeg_the_movie_falls_back_to_gif(tmp_path, monkeypatch):
    from PIL import Image

    from rubbersheet.plot import movie

    monkeypatch.setattr(movie, "ffmpeg_executable", lambda: None)
    with pytest.warns(UserWarning, match="no ffmpeg"):
        path = movie.animate(synthetic(), tmp_path / "m.mp4", frames=3, size=120, resolution=21,
                             **_movie_inputs())
    assert path == tmp_path / "m.gif" and Image.open(path).n_frames == 3


def test_movie_bad_input_names_the_parameter(tmp_path):
    from rubbersheet.plot.movie import animate

    with pytest.raises(ValueError, match="must end in .mp4 or .gif"):
        animate(synthetic(), tmp_path / "m.avi", **_movie_inputs())
    with pytest.raises(ValueError, match="follow = 'nobody' is not allowed"):
        animate(synthetic(), tmp_path / "m.gif", follow="nobody", **_movie_inputs())
    with pytest.raises(ValueError, match="no 'scenario' attribute"):
        animate(synthetic(), tmp_path / "m.gif")


def test_animate_command_rebuilds_the_sheet_from_the_run(simulated):
    from PIL import Image

    _, out = simulated
    result = runner.invoke(app, ["animate", str(out / "orbit.nc"), "-o", str(out / "orbit.gif"), "--frames", "5",
                                 "--size", "120", "--resolution", "31", "--follow", "heavy"])
    assert result.exit_code == 0, result.output
    assert Image.open(out / "orbit.gif").n_frames == 5
    bad = runner.invoke(app, ["animate", str(out / "orbit.nc"), "-o", str(out / "orbit.avi")])
    assert bad.exit_code == 2 and "must end in .mp4 or .gif" in bad.output


# -- the 3-D view -------------------------------------------------------------------------

def test_surface_grid_is_the_loaded_sheet_and_resolves_each_dent():
    from rubbersheet.physics import Membrane
    from rubbersheet.plot.surface import surface_grid

    sheet = Membrane.preset("paper-D13.9")
    car = dict(positions=[[0.6, 0.0]], masses=[0.165], radii=[0.05])
    x, y, z = surface_grid(sheet, n_radii=30, n_angles=36, **car)
    r = np.hypot(x, y)
    assert r.min() == pytest.approx(sheet.cap_radius) and r.max() == pytest.approx(sheet.radius)
    assert np.sum(np.abs(r[:, 0] - 0.6) <= 0.1) >= 17  # refined around the car's radius
    k = np.argmin(np.abs(r[:, 0] - 0.6))
    assert z[k, 0] == pytest.approx(sheet.height([[x[k, 0], y[k, 0]]], **car)[0], abs=1e-15)
    assert z[k, 0] < sheet.bare_height(r[k, 0], 0.0) - 1e-3  # the car's dent, millimetres deep
    np.testing.assert_allclose(z[0], z[0, 0])  # the cap's rim is level with the cap


def test_3d_figure_puts_each_car_at_its_height(tmp_path):
    from rubbersheet.physics import Membrane
    from rubbersheet.plot.surface import membrane_3d_figure

    sheet = Membrane.preset("paper-D13.9")
    positions, masses, radii = [[0.6, 0.0], [-0.3, 0.5]], [0.165, 0.045], [0.05, 0.04]
    fig = membrane_3d_figure(sheet, positions, masses, radii, exaggeration=2.0)
    ax = fig.axes[0]
    assert ax.name == "3d"
    labels = {t.get_text(): t for t in ax.texts}
    heights = sheet.vehicle_heights(positions, masses, radii)
    for k, zk in enumerate(heights):
        assert labels[str(k)].get_position_3d()[2] == pytest.approx(100 * zk + 1.5)
    with pytest.raises(ValueError, match="exaggeration = 0 is not allowed"):
        membrane_3d_figure(sheet, exaggeration=0)


def test_membrane_command_draws_the_3d_view(tmp_path):
    from PIL import Image

    result = runner.invoke(app, ["membrane", "-v", "0.6,0,0.165,0.05", "--3d", "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    with Image.open(tmp_path / "membrane-3d.png") as png:
        assert png.size[0] > 500 and CITATION in png.text["Comment"]


def test_lab_outputs_example_runs(tmp_path):
    from PIL import Image

    from examples import lab_outputs

    result = lab_outputs.main(tmp_path, frames=4, size=120)
    assert result["measured"] == pytest.approx(result["simulated"], abs=0.05)
    names = sorted(p.name for p in result["paths"])
    assert names == ["orbit-motive.csv", "orbit.csv", "orbit.mp4", "sheet-3d.png"]
    assert CITATION in Image.open(tmp_path / "sheet-3d.png").text["Comment"]


TWO_CARS = two_cars(3.0, 30.0)


def test_motive_bodies_of_coupled_cars_lean_down_the_loaded_sheet(tmp_path):
    from scipy.spatial.transform import Rotation

    from rubbersheet.experiments.runner import run_scenario
    from rubbersheet.io.export import TO_Y_UP, sheet_slopes
    from rubbersheet.io.scenario import parse
    from rubbersheet.physics import Membrane

    _, ds, _ = run_scenario(parse(TWO_CARS, "two"))
    slopes = sheet_slopes(ds)
    # the engine's tilt is arctan |grad z| of the sheet loaded by both cars
    np.testing.assert_allclose(np.arctan(np.hypot(slopes[..., 0], slopes[..., 1])), ds.tilt.values, atol=1e-14)
    sheet = Membrane.preset("paper-D13.9")
    k = 40
    positions = np.column_stack([ds.x.values[k], ds.y.values[k]])
    np.testing.assert_allclose(slopes[k], sheet.vehicle_tilt_gradients(positions, [0.165, 0.045], [0.05, 0.04]),
                               atol=1e-14)
    q = body_quaternions(ds.heading.values, ds.tilt.values, ds.x.values, ds.y.values, slopes)
    up = (TO_Y_UP.T @ Rotation.from_quat(q.reshape(-1, 4)).as_matrix() @ TO_Y_UP)[:, :, 2].reshape(q.shape[:2] + (3,))
    normal = np.concatenate([-slopes, np.ones(slopes.shape[:2] + (1,))], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    np.testing.assert_allclose(up, normal, atol=1e-12)  # the body's up axis is the sheet's normal
    assert sheet_slopes(ds.drop_attrs()) is None
