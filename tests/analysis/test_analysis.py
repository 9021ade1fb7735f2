"""Orbit analysis of recordings: synthetic Motive exports of simulated orbits,
with 0.5 mm noise at 120 Hz and dropped frames, measured against the
noise-free simulation (paper "Trajectory collecting", Figs. 2-3, S1, S2, S8)."""

import json
import math
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from examples.synthetic_recording import dropped_frames, simulate_orbit, synthetic_recording
from rubbersheet import Membrane
from rubbersheet.analysis.apsides import find_apsides, fit_orbit, measure_orbit
from rubbersheet.analysis.fit import fit_membrane, fit_vehicle
from rubbersheet.analysis.maps import binned_map, precession_map
from rubbersheet.analysis.orbits import precession_per_period
from rubbersheet.analysis.prepare import prepare, tracks
from rubbersheet.analysis.turning import heading_dependence, model_turning, turning_law
from rubbersheet.cli import app
from rubbersheet.io.mocap import read_recording
from rubbersheet.io.trajectory import write_netcdf
from rubbersheet.physics.vehicle import Vehicle

EPSILON = 0.05
CENTRE = (0.35, 0.25)  # the sheet's centre in the z-up frame of the synthetic lab (x = X, y = -Z)


@pytest.fixture(scope="module")
def orbit():
    """The heavy car, epsilon = 0.05, 120 s at 120 Hz: about ten radial periods.

    On the paper's height-profile model (r_c = 0.574 m), the orbit these
    tolerances were set on; on the tilt model (r_c = 0.586 m, a less
    eccentric orbit from r0 = 0.65 m) the recordings' apsides precession
    misses the simulation's by 1.8 degrees. These tests measure the
    analysis, not the slope model."""
    return simulate_orbit(vehicle=Vehicle.preset("paper-heavy", epsilon=EPSILON), duration=120.0,
                          membrane=Membrane.preset("paper-D13.9", slope="height-profile"))


@pytest.fixture(scope="module")
def truth(orbit):
    """The noise-free simulation's own measures: the events' precession and
    the orbit fit of the exact path."""
    (track,) = tracks(prepare(orbit.ds))  # a simulation: centred already
    return dict(precession=precession_per_period(orbit.run.apsides[0]), fit=measure_orbit(track).fit)


@pytest.fixture(scope="module")
def recordings(orbit, tmp_path_factory):
    """Quaternion in millimetres and Euler in metres, both with 1 % of frames
    dropped in runs of 1-3, a 5-frame gap and three rows missing."""
    folder = tmp_path_factory.mktemp("recordings")
    tracked = dropped_frames(orbit.ds.sizes["time"])
    quaternion = synthetic_recording(folder / "quaternion-mm.csv", orbit, tracked=tracked,
                                     missing_rows=(700, 701, 9000))
    euler = synthetic_recording(folder / "euler-m.csv", orbit, tracked=tracked, rotation="XYZ", units="Meters",
                                seed=11)
    return dict(quaternion=quaternion, euler=euler, tracked=tracked)


@pytest.fixture(scope="module", params=["quaternion", "euler"])
def measured(request, recordings):
    prepared = prepare(read_recording(recordings[request.param]))
    (track,) = tracks(prepared)
    return prepared, track


def test_centre_is_fitted_and_gaps_are_filled(measured, recordings):
    prepared, track = measured
    assert prepared.attrs["centre_method"] == "dynamics-fit"
    assert math.hypot(prepared.attrs["centre_x"] - CENTRE[0], prepared.attrs["centre_y"] - CENTRE[1]) < 0.002
    assert track.attrs["position_noise"] == pytest.approx(0.0005, rel=0.1)
    # every gap was short: one segment, all filled and flagged
    assert prepared["gap_filled"].values.all() and prepared["gap_frames"].values.max() == 5
    assert track["interpolated"].values.sum() == prepared["gap_frames"].values.sum()
    assert np.all(np.isfinite(track["x"].values))


def test_precession_within_one_degree(measured, truth):
    _, track = measured
    m = measure_orbit(track)
    assert m.n_periapsides >= 8 and m.outcome == "bound"
    assert abs(math.degrees(m.precession - truth["precession"])) < 1.0
    assert abs(math.degrees(m.fit.precession - truth["precession"])) < 1.0
    # the fit's uncertainty covers its error
    assert abs(m.fit.precession - truth["fit"].precession) < 3 * m.fit.precession_se


def test_tau_within_five_percent(measured, truth):
    """tau of exp(-phi / tau): the noise-free fit's, and 2 / epsilon (paper S2)."""
    _, track = measured
    fit = measure_orbit(track).fit
    assert fit.tau == pytest.approx(truth["fit"].tau, rel=0.05)
    assert fit.tau == pytest.approx(2 / EPSILON, rel=0.05)
    assert truth["fit"].tau == pytest.approx(2 / EPSILON, rel=0.02)
    assert fit.half_life_rev == pytest.approx(2 * math.log(2) / EPSILON / (2 * math.pi), rel=0.05)


def test_turning_law_within_five_percent_of_the_model(measured, orbit):
    _, track = measured
    law = turning_law([track])
    sampled = np.isfinite(law.k)
    assert sampled.sum() >= 6
    model = model_turning(orbit.membrane, orbit.vehicle, law.r[sampled])
    np.testing.assert_allclose(law.k[sampled], model, rtol=0.05)
    # the imbalance read from the turning law (Fig. S1): a / sin theta = k (1 + epsilon cot theta)
    assert law.epsilon_se < 0.02
    assert abs(law.epsilon - EPSILON) < 3 * law.epsilon_se


def test_a_balanced_car_has_no_heading_dependence(orbit):
    car = Vehicle.preset("paper-heavy", epsilon=0.0)
    balanced = simulate_orbit(vehicle=car, duration=60.0, heading0=math.radians(70))
    biased = simulate_orbit(vehicle=Vehicle.preset("paper-heavy", epsilon=0.1), duration=60.0,
                            heading0=math.radians(70))
    spreads = []
    for o in (balanced, biased):
        bands = heading_dependence(tracks(prepare(o.ds)), theta_edges_deg=(50, 80, 100, 130))["k"].values
        both = np.isfinite(bands[0]) & np.isfinite(bands[2])
        spreads.append(np.max(np.abs(bands[0, both] / bands[2, both] - 1)))
    assert spreads[0] < 0.01 < spreads[1]


def test_clockwise_orbit_keeps_the_simulators_sign_convention():
    cw = simulate_orbit(heading0=-math.radians(80), duration=60.0,
                        vehicle=Vehicle.preset("paper-heavy", epsilon=-EPSILON))
    (track,) = tracks(prepare(cw.ds))
    aps = find_apsides(track)
    assert np.all(aps[:, 4] == -1)
    m = measure_orbit(track)
    expected = precession_per_period(cw.run.apsides[0])
    assert expected < 0 and abs(m.precession - expected) < math.radians(0.2)
    assert abs(m.fit.precession - expected) < math.radians(1)
    # epsilon < 0 on a clockwise orbit also circularises (paper S2)
    assert m.fit.tau == pytest.approx(2 / EPSILON, rel=0.05)


def _gap_take(orbit, path):
    """The orbit's recording untracked for 100 frames (0.83 s) from frame 3000 and
    300 frames (2.5 s) from frame 7000, besides the usual dropped frames."""
    tracked = dropped_frames(orbit.ds.sizes["time"], long_gap=(3000, 100))
    tracked[7000:7300] = False
    return synthetic_recording(path, orbit, tracked=tracked)


def test_a_short_untracked_stretch_is_bridged_and_a_long_one_splits(orbit, tmp_path):
    ds = read_recording(_gap_take(orbit, tmp_path / "gap.csv"))
    prepared = prepare(ds, centre=CENTRE)
    parts = tracks(prepared)
    assert [p.attrs["segment"] for p in parts] == [0, 1]
    long = prepared["gap_frames"].values > 5
    assert list(prepared["gap_action"].values[long]) == ["bridged", "split"]
    assert prepared["gap_duration"].values[long] == pytest.approx([100 / 120, 300 / 120])
    assert list(prepared["gap_filled"].values[long]) == [True, False]
    assert prepared["gap_start"].values[long][0] == pytest.approx(3000 / 120)
    assert parts[0]["time"].values[-1] < 7000 / 120 < parts[1]["time"].values[0]
    # the bridge is flagged (left out of k(r) and the fits) and follows the true path to the noise
    bridged = slice(3000, 3100)
    assert parts[0]["interpolated"].values[bridged].all()
    miss = np.hypot(prepared["x"].values[bridged, 0] - orbit.ds.x.values[bridged, 0],
                    prepared["y"].values[bridged, 0] - orbit.ds.y.values[bridged, 0])
    assert miss.max() < 0.001
    for part in parts:  # each piece still measures the precession
        assert abs(measure_orbit(part).precession - precession_per_period(orbit.run.apsides[0])) < math.radians(1)
    # the limit is an option: at 0.5 s the 100-frame stretch splits too
    assert len(tracks(prepare(ds, centre=CENTRE, split_gap=0.5))) == 3
    with pytest.raises(ValueError, match=r"split_gap = -1 is not allowed"):
        prepare(ds, split_gap=-1)


def test_tilted_frame_is_levelled_by_the_plane_fit(orbit, tmp_path):
    tilt = Rotation.from_rotvec([math.radians(1.5), 0.0, math.radians(-1.0)])
    ds = read_recording(synthetic_recording(tmp_path / "tilted.csv", orbit, frame_tilt=tilt))
    normal_lab = tilt.apply([0.0, 1.0, 0.0])
    expected = np.array([normal_lab[0], -normal_lab[2], normal_lab[1]])
    prepared = prepare(ds, plane="fit")
    angle = math.degrees(math.acos(min(1.0, float(np.dot(prepared.attrs["plane_normal"], expected)))))
    assert angle < 0.2
    (track,) = tracks(prepared)
    assert abs(measure_orbit(track).fit.precession
               - precession_per_period(orbit.run.apsides[0])) < math.radians(1)


def test_simulated_netcdf_is_analysed_in_the_sheet_frame(orbit, tmp_path):
    ds = read_recording(write_netcdf(orbit.ds, tmp_path / "run.nc"))
    prepared = prepare(ds)
    assert (prepared.attrs["centre_x"], prepared.attrs["centre_y"]) == (0.0, 0.0)
    (track,) = tracks(prepared)
    assert abs(measure_orbit(track).precession - precession_per_period(orbit.run.apsides[0])) < math.radians(0.1)


def test_outcomes_bound_cap_frame():
    sheet = Membrane.preset("paper-D13.9")
    crash = simulate_orbit(heading0=math.radians(170), r0=0.5, duration=30.0)
    escape = simulate_orbit(heading0=math.radians(15), r0=0.9, duration=30.0)
    assert crash.run.outcome == ["cap"] and escape.run.outcome == ["frame"]
    for o, expected in ((crash, "cap"), (escape, "frame")):
        (track,) = tracks(prepare(o.ds, window=0.5))
        assert measure_orbit(track, sheet, o.vehicle.radius, fit=False).outcome == expected


def test_orbit_fit_recovers_a_model_curve():
    """The fit on an exact model curve with noise: parameters and honest errors."""
    rng = np.random.default_rng(5)
    phi = np.linspace(0, 40, 8000)
    r = 0.6 + np.exp(-phi / 30) * (0.004 * np.cos(phi + 0.3) + 0.08 * np.cos(1.3 * phi - 1.0))
    fit = fit_orbit(phi, r + rng.normal(0, 0.0005, phi.size))
    assert fit.omega == pytest.approx(1.3, abs=4 * fit.omega_se)
    assert fit.tau == pytest.approx(30, abs=4 * fit.tau_se)
    assert fit.r_c == pytest.approx(0.6, abs=4 * fit.r_c_se)
    assert fit.A1 == pytest.approx(0.004, abs=3e-4) and fit.phi2 == pytest.approx(-1.0, abs=0.01)
    assert fit.precession == pytest.approx(2 * math.pi / 1.3 - 2 * math.pi, abs=4 * fit.precession_se)
    with pytest.raises(ValueError, match="one revolution"):
        fit_orbit(phi[:500], r[:500])


def test_precession_map_pools_trajectories(orbit, measured):
    _, track = measured
    other = simulate_orbit(r0=0.55, heading0=math.radians(95), duration=60.0)
    (second,) = tracks(prepare(other.ds))
    samples = precession_map([track, second])
    assert set(np.unique(samples["track"].values)) == {0, 1}
    assert np.all((samples["theta"].values >= 0) & (samples["theta"].values <= math.pi))
    first = samples["precession"].values[samples["track"].values == 0]
    assert np.all(first == first[0]) and abs(first[0] - precession_per_period(orbit.run.apsides[0])) < 0.02
    assert samples.sizes["sample"] == pytest.approx((track.sizes["time"] + second.sizes["time"]) / 12, rel=0.02)
    grid = binned_map(samples, np.linspace(0.3, 0.8, 11), np.radians(np.linspace(0, 180, 13)))
    assert np.isfinite(grid.values).sum() >= 10


@pytest.fixture(scope="module")
def short_recording(tmp_path_factory):
    """30 s of a car with C = 0.08 and epsilon = 0.04, 0.5 mm noise, dropped frames."""
    car = Vehicle(mass=0.165, radius=0.05, C=0.08, epsilon=0.04)
    o = simulate_orbit(vehicle=car, duration=30.0, r0=0.65, heading0=math.radians(75))
    path = tmp_path_factory.mktemp("fit") / "short.csv"
    synthetic_recording(path, o, tracked=dropped_frames(o.ds.sizes["time"], short_gap=(1000, 4)), seed=21)
    return path


def test_fit_recovers_C_and_epsilon_within_two_percent(short_recording):
    parts = tracks(prepare(read_recording(short_recording)))
    start = Vehicle.preset("paper-heavy")  # C = 0.074 from the geometry, epsilon = 0
    result = fit_vehicle(parts, Membrane.preset("paper-D13.9"), start, fit=("C", "epsilon"))
    assert result.success
    assert result.values["C"] == pytest.approx(0.08, rel=0.02)
    assert result.values["epsilon"] == pytest.approx(0.04, rel=0.02)
    for name, true in (("C", 0.08), ("epsilon", 0.04)):  # the errors are honest
        assert abs(result.values[name] - true) < 4 * result.errors[name]
    assert result.rms == pytest.approx(0.0005, rel=0.1)  # down to the noise
    # results keyed by parameter name: the shared ones, the centre per file, the rest per trajectory
    assert set(result.values) == set(result.se) == {"C", "epsilon"}
    (centre,) = result.centres
    assert centre["fitted"] and math.hypot(centre["x"] - CENTRE[0], centre["y"] - CENTRE[1]) < 0.002
    (trajectory,) = result.trajectories
    assert trajectory["name"].endswith("short.csv[car]") and not trajectory["speed_fitted"]
    assert trajectory["speed"] == pytest.approx(0.2, rel=0.01)
    assert not any("[" in key for key in result.as_dict()["values"])


def test_membrane_constant_from_a_point_cloud():
    """lambda = 6.5 m back from 1 mm noisy heights with a 3 % of D anisotropy (S8)."""
    rng = np.random.default_rng(2)
    sheet = Membrane.preset("paper-D13.9")
    r = rng.uniform(0.08, 1.15, 4000)
    phi = rng.uniform(0, 2 * math.pi, r.size)
    x, y = r * np.cos(phi), r * np.sin(phi)
    bump = 0.03 * sheet.depression * np.cos(2 * phi) * np.sin(math.pi * (r - 0.05) / 1.15)
    z = 0.731 + sheet.bare_height(x, y) + bump + rng.normal(0, 0.001, r.size)
    result = fit_membrane(np.column_stack([x + 0.2, y - 0.1, z]), 1.2, 0.05, 0.139)
    assert result.lam == pytest.approx(6.5, rel=0.02)
    assert abs(result.lam - 6.5) < 4 * result.lam_se + 0.02
    assert result.centre == pytest.approx((0.2, -0.1), abs=0.003)
    assert result.frame_height == pytest.approx(0.731, abs=0.002)
    assert 0.01 < result.max_spread_fraction < 0.05


# -- the command line ----------------------------------------------------------------------

runner = CliRunner()


def test_analyze_json_and_figures(recordings, truth, tmp_path):
    result = runner.invoke(app, ["analyze", str(recordings["quaternion"]), str(recordings["euler"]),
                                 "--vehicle", "paper-heavy", "-o", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert len(report["trajectories"]) == 2
    for item in report["trajectories"]:
        assert set(item) >= {"source", "n_frames", "gaps", "outcome", "precession_deg", "precession_se_deg",
                             "precession_spread_deg", "precession_n", "r_c", "half_life_rev", "k_of_r", "centre"}
        assert "precession_std_deg" not in item and "k_std" not in item["k_of_r"]
        # a standard error is the spread over the square root of the periods it averages
        assert item["precession_se_deg"] == pytest.approx(item["precession_spread_deg"]
                                                          / math.sqrt(item["precession_n"]))
        assert item["centre"]["method"] == "dynamics-fit" and item["centre"]["x_se"] < 0.002
        assert item["n_frames"] == 14401 and item["gaps"] > 50 and item["outcome"] == "bound"
        assert abs(item["precession_deg"] - math.degrees(truth["precession"])) < 1.0
        assert item["half_life_rev"] == pytest.approx(2 * math.log(2) / EPSILON / (2 * math.pi), rel=0.05)
        assert len(item["k_of_r"]["r"]) == len(item["k_of_r"]["k"]) > 5
    for png in report["figures"]:
        assert (tmp_path / png.split("/")[-1]).stat().st_size > 10_000
    assert any(p.endswith("precession-map.png") for p in report["figures"])


def test_fit_command(short_recording, tmp_path):
    result = runner.invoke(app, ["fit", str(short_recording), "--membrane", "paper-D13.9", "-o", str(tmp_path),
                                 "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["values"]["C"] == pytest.approx(0.08, rel=0.02)
    assert report["values"]["epsilon"] == pytest.approx(0.04, rel=0.02)
    assert (tmp_path / "fit.png").stat().st_size > 10_000
    bad = runner.invoke(app, ["fit", str(short_recording), "--params", "C,mass", "-o", str(tmp_path)])
    assert bad.exit_code == 2 and "not allowed" in bad.output


def test_fit_membrane_command(tmp_path):
    sheet = Membrane.preset("paper-D9.6")
    rng = np.random.default_rng(4)
    r, phi = rng.uniform(0.08, 1.15, 600), rng.uniform(0, 2 * math.pi, 600)
    x, y = r * np.cos(phi), r * np.sin(phi)
    z = sheet.bare_height(x, y) + rng.normal(0, 0.0005, r.size)
    path = tmp_path / "sheet.csv"
    path.write_text("x,y,z\n" + "\n".join(f"{a:.5f},{b:.5f},{c:.5f}" for a, b, c in zip(x, y, z)) + "\n")
    result = runner.invoke(app, ["fit-membrane", str(path), "--depression", "0.096", "-o", str(tmp_path),
                                 "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["lam"] == pytest.approx(6.5, rel=0.02)


# -- the default centre, gaps and what the data cannot support -------------------------------

@pytest.fixture(scope="module")
def tilt_take(tmp_path_factory):
    """A clean take as a user would record it: the heavy car (epsilon = 0.05)
    on the default (tilt) sheet for 120 s at 120 Hz with 0.5 mm noise, the
    sheet's centre at (0.35, 0.25) m of the lab. A circle fitted to this
    rosette misses the centre by 1.2 cm and the precession by 1.8 degrees."""
    o = simulate_orbit()
    path = synthetic_recording(tmp_path_factory.mktemp("tilt") / "take.csv", o)
    return path, math.degrees(precession_per_period(o.run.apsides[0]))


def test_the_default_centre_is_the_one_the_dynamics_fix(tilt_take):
    path, truth = tilt_take
    ds = read_recording(path)
    prepared = prepare(ds)
    a = prepared.attrs
    assert a["centre_method"] == "dynamics-fit" and a["centre_note"] == ""
    off = (a["centre_x"] - CENTRE[0], a["centre_y"] - CENTRE[1])
    assert math.hypot(*off) < 0.004
    assert abs(off[0]) < 4 * a["centre_x_se"] and abs(off[1]) < 4 * a["centre_y_se"]  # honest errors
    (track,) = tracks(prepared)
    m = measure_orbit(track)
    assert abs(math.degrees(m.precession) - truth) < 0.3
    assert abs(math.degrees(m.fit.precession) - truth) < 0.3
    # what a circle fit gives on this take (the old default): the reason for the new one
    circle = prepare(ds, centre="circle")
    assert circle.attrs["centre_method"] == "circle-fit" and math.isnan(circle.attrs["centre_x_se"])
    assert math.hypot(circle.attrs["centre_x"] - CENTRE[0], circle.attrs["centre_y"] - CENTRE[1]) > 0.008


def test_analyze_reports_the_centre_and_its_method(tilt_take, tmp_path):
    path, truth = tilt_take
    result = runner.invoke(app, ["analyze", str(path), "-o", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    (item,) = json.loads(result.stdout)["trajectories"]
    centre = item["centre"]
    assert centre["method"] == "dynamics-fit" and centre["bodies"] == "fitted to car"
    assert math.hypot(centre["x"] - CENTRE[0], centre["y"] - CENTRE[1]) < 0.004 and 0 < centre["x_se"] < 0.004
    assert item["precession_deg"] == pytest.approx(truth, abs=0.3)
    assert item["half_life_reason"] is None and item["eccentricity"] == "decaying"
    # the table: the centre with its standard errors and how it was found, the spread named and counted
    human = runner.invoke(app, ["analyze", str(path), "-o", str(tmp_path / "human")])
    assert human.exit_code == 0, human.output
    said = " ".join(human.stdout.split())
    x, x_se = re.search(r"centre of .*?: x = (\S+) \+- (\S+) m, y = \S+ \+- \S+ m "
                        r"\(the centre of the turning law\)", said).groups()
    assert float(x) == pytest.approx(centre["x"], abs=float(x_se))
    assert float(x_se) == pytest.approx(centre["x_se"], rel=0.1)
    assert "orbit analysis (+- one standard error)" in said


def test_analyze_reports_bridged_and_splitting_gaps(orbit, tmp_path):
    path = _gap_take(orbit, tmp_path / "gap.csv")
    args = ["analyze", str(path), "--centre", f"{CENTRE[0]},{CENTRE[1]}", "-o", str(tmp_path / "out")]
    result = runner.invoke(app, args + ["--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    first, second = report["trajectories"]
    assert (first["segment"], second["segment"]) == (0, 1)
    (bridge,) = first["gap_detail"]["bridged"]
    assert bridge["frames"] == 100 and bridge["duration_s"] == pytest.approx(100 / 120, abs=1e-4)
    assert bridge["start_s"] == pytest.approx(3000 / 120, abs=1e-4)
    assert first["gaps"] == first["gap_detail"]["interpolated"] + 1 and first["gap_detail"]["split_gap_s"] == 2.0
    (split,) = first["gap_detail"]["split"]
    assert split["frames"] == 300 and first["centre"]["method"] == "given" and first["centre"]["x_se"] is None
    # the two pieces are one trial, not two
    (ensemble,) = report["ensemble"]
    assert ensemble["trials"] == 1 and ensemble["segments"] == 2
    human = runner.invoke(app, args)
    assert human.exit_code == 0
    said = " ".join(human.stderr.split())
    assert "untracked for 0.833 s (100 frames)" in said and "bridged within the track" in said
    assert "untracked for 2.5 s" in said and "split there" in said
    assert "trials" not in human.stdout
    assert "centre of" in human.stdout and "(given)" in human.stdout



def test_a_hundred_untracked_frames_leave_one_trial_and_one_gap(orbit, tmp_path):
    """The take otherwise tracked in every frame: one track, one trial, one gap (bridged)."""
    tracked = np.ones(orbit.ds.sizes["time"], bool)
    tracked[5000:5100] = False  # 0.83 s, under the 2 s limit
    path = synthetic_recording(tmp_path / "hundred.csv", orbit, tracked=tracked)
    result = runner.invoke(app, ["analyze", str(path), "--centre", f"{CENTRE[0]},{CENTRE[1]}",
                                 "-o", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    (item,) = report["trajectories"]
    assert item["segment"] == 0 and item["n_frames"] == orbit.ds.sizes["time"]
    assert item["gaps"] == 1 and item["gap_detail"]["interpolated"] == 0 and item["gap_detail"]["split"] == []
    (bridge,) = item["gap_detail"]["bridged"]
    assert bridge["frames"] == 100 and bridge["start_s"] == pytest.approx(5000 / 120, abs=1e-4)
    (ensemble,) = report["ensemble"]
    assert ensemble["trials"] == 1 and ensemble["segments"] == 1
    assert abs(item["precession_deg"] - math.degrees(precession_per_period(orbit.run.apsides[0]))) < 1.0


def test_the_api_analyze_uses_the_dynamics_centre(tilt_take):
    import rubbersheet as rs

    path, truth = tilt_take
    (one,) = rs.analyze(path)
    a = one.track.attrs
    assert a["centre_method"] == "dynamics-fit" and 0 < a["centre_x_se"] < 0.004
    assert math.hypot(a["centre_x"] - CENTRE[0], a["centre_y"] - CENTRE[1]) < 0.004
    assert abs(math.degrees(one.measures.precession) - truth) < 0.3
    (given,) = rs.analyze(path, centre=CENTRE)  # an explicit centre still overrides
    assert given.track.attrs["centre_method"] == "given" and given.track.attrs["centre_x"] == CENTRE[0]

def _model_curve(phi, decay, A2=0.08, noise=0.0005, seed=5):
    rng = np.random.default_rng(seed)
    r = 0.6 + np.exp(-decay * phi) * (0.004 * np.cos(phi + 0.3) + A2 * np.cos(1.3 * phi - 1.0))
    return r + rng.normal(0, noise, phi.size)


def test_a_track_shorter_than_two_radial_periods_has_no_fit_precession():
    phi = np.linspace(0, 2 * math.pi * 1.2, 3000)  # 1.56 radial periods
    fit = fit_orbit(phi, _model_curve(phi, 1 / 30))
    assert fit.radial_periods == pytest.approx(1.56, abs=0.05)
    assert math.isnan(fit.precession) and math.isnan(fit.half_life_rev)
    assert "1.6 radial periods" in fit.precession_reason and "needs 2" in fit.precession_reason
    d = fit.as_dict()
    assert d["precession_deg"] is None and d["half_life_rev"] is None and d["tau"] is None
    assert d["precession_reason"] == d["half_life_reason"] == fit.precession_reason
    assert d["r_c"] == pytest.approx(0.6, abs=0.005)  # the mean radius is still measured


def test_a_growing_eccentricity_is_growing_not_a_negative_half_life():
    phi = np.linspace(0, 40, 8000)
    fit = fit_orbit(phi, _model_curve(phi, -1 / 30, A2=0.02))
    assert fit.eccentricity == "growing" and not fit.precession_reason
    assert math.isnan(fit.half_life_rev) and fit.half_life_reason.startswith("growing")
    assert fit.doubling_rev == pytest.approx(30 * math.log(2) / (2 * math.pi), rel=0.05)
    d = fit.as_dict()
    assert d["half_life_rev"] is None and d["eccentricity"] == "growing" and d["doubling_rev"] > 0
    assert d["decay_per_rad"] == pytest.approx(-1 / 30, rel=0.05)


def test_a_steady_or_barely_changing_eccentricity_has_no_half_life():
    phi = np.linspace(0, 40, 8000)  # 6.4 revolutions
    steady = fit_orbit(phi, _model_curve(phi, 0.0))
    assert steady.eccentricity == "steady" and math.isnan(steady.half_life_rev)
    assert steady.half_life_reason.startswith("steady") and not steady.precession_reason
    # significant but slow: a half-life of 66 rev, ten takes
    slow = fit_orbit(phi, _model_curve(phi, 1 / 600, noise=1e-6))
    assert slow.eccentricity == "decaying" and math.isnan(slow.half_life_rev)
    assert "too slowly" in slow.half_life_reason and "5 times" in slow.half_life_reason


def test_a_circular_orbit_or_a_failed_fit_measures_no_precession():
    import dataclasses

    phi = np.linspace(0, 40, 8000)
    circular = fit_orbit(phi, _model_curve(phi, 1 / 30, A2=0.0005))
    assert math.isnan(circular.precession) and "no radial oscillation" in circular.precession_reason
    good = fit_orbit(phi, _model_curve(phi, 1 / 30))
    assert not good.precession_reason and not good.half_life_reason
    failed = dataclasses.replace(good, converged=False, message="the iterations ran out")
    assert math.isnan(failed.precession) and "did not converge" in failed.half_life_reason


def test_the_apsides_precession_needs_two_periapsides():
    from rubbersheet.analysis.apsides import OrbitMeasures

    one = np.array([[1.0, 0.5, 0.0, 1.0, 1.0], [5.0, 0.7, 2.0, -1.0, 1.0]])
    m = OrbitMeasures(one, np.zeros(0), "bound", 0.5, 0.7, None, "the orbit fit needs at least one revolution")
    assert m.precession is None and m.precession_se is None and m.precession_spread is None
    assert m.precession_reason == "1 periapsis found: the precession needs 2 (a radial period)"
    two = OrbitMeasures(one, np.array([2 * math.pi - 1.0]), "bound", 0.5, 0.7, None)
    assert two.precession == pytest.approx(-1.0) and two.precession_spread is None and not two.precession_reason
