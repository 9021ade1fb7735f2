"""The command line: outputs, the JSON summary, and bad input (exit code 2)."""

import json
import math

import pytest
from typer.testing import CliRunner

from rubbersheet.cli import app
from rubbersheet.io import scenario as scenario_io
from rubbersheet.io.files import atomic_path
from rubbersheet.io.trajectory import read_netcdf

runner = CliRunner()


def write(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_demo_writes_trajectory_and_figure_and_prints_pure_json(tmp_path):
    result = runner.invoke(app, ["demo", "-o", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    (vehicle,) = summary["vehicles"]
    assert vehicle["outcome"] == "running" and vehicle["t_end"] == 120.0
    assert vehicle["n_periapsides"] >= 5 and vehicle["precession_deg"] < 0  # retrograde
    ds = read_netcdf(summary["output"])
    assert ds.sizes == {"time": 14401, "vehicle": 1}
    assert set(ds.data_vars) == {"x", "y", "z", "heading", "speed", "tilt"}
    assert "paper-D13.9" in ds.attrs["scenario"] and ds.attrs["rubbersheet_version"]
    assert (tmp_path / "demo.png").stat().st_size > 10_000
    assert not list(tmp_path.glob(".*part"))


def test_simulate_coupled_scenario(two_cars, out_dir):
    result = runner.invoke(app, ["simulate", str(two_cars), "-o", str(out_dir), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert [v["name"] for v in summary["vehicles"]] == ["a", "b"]
    ds = read_netcdf(out_dir / "two.nc")
    assert list(ds.vehicle.values) == ["a", "b"]
    assert float(ds.x.sel(vehicle="b")[0]) == pytest.approx(-0.9)
    assert float(ds.heading.sel(vehicle="b")[0]) == pytest.approx(math.radians(180 + 80 - 360))


@pytest.mark.parametrize("change, words", [
    (("speed = 0.2\nr0 = 0.6", "speed = 0.2\nr0 = 0.6\ncolour = 1"), ["vehicle.0.colour", "unknown"]),
    (("duration = 5.0", 'duration = "long"'), ["run.duration", "'long'", "number in (0, 86400] (s)"]),
    (("speed = 0.2\nr0 = 0.6", "r0 = 0.6"), ["vehicle.0.speed", "missing"]),
    (('preset = "paper-heavy"\nspeed', 'preset = "paper-heavy"\nmass = -0.1\nspeed'), ["vehicle.0.mass", "-0.1"]),
    (("speed = 0.2\nr0 = 0.6", "speed = 0.0\nr0 = 0.6"), ["vehicle.0.speed", "0.0", "[0.0001, 100] (m/s)"]),
    (("r0 = 0.6", "r0 = 1.3"), ["vehicle.0.r0", "1.3"]),
    (("r0 = 0.6", "r0 = 0.07"), ["vehicle.0.r0", "0.07", "off the cap"]),
    (("r0 = 0.9\nphi0 = 180.0", "r0 = 0.6\nphi0 = 3.0"), ["overlap"]),
    (('preset = "paper-D13.9"', 'preset = "paper-D99"'), ["membrane.preset", "paper-D99"]),
    (('preset = "paper-D13.9"', 'preset = "paper-D13.9"\nslope = "paper"'),
     ["membrane.slope", "paper", "height-profile"]),
])
def test_bad_scenarios_exit_2_with_one_message_and_no_output(tmp_path, two_cars_text, change, words):
    old, new = change
    assert old in two_cars_text
    path = write(tmp_path, two_cars_text.replace(old, new, 1))
    out = tmp_path / "out"
    result = runner.invoke(app, ["simulate", str(path), "-o", str(out)])
    assert result.exit_code == 2
    message = " ".join(result.stderr.split())
    assert str(path) in message.replace(" ", "") or "scenario.toml" in message
    for word in words:
        assert word in message, message
    assert not out.exists()


def test_independent_runs_may_share_a_start(two_cars_text):
    text = two_cars_text.replace("r0 = 0.9\nphi0 = 180.0", "r0 = 0.6\nphi0 = 3.0") + "coupled = false\n"
    scenario = scenario_io.parse(text)
    assert not scenario.coupled and len(scenario.vehicles) == 2


def test_not_toml_and_missing_file(tmp_path):
    result = runner.invoke(app, ["simulate", str(write(tmp_path, "[membrane\n"))])
    assert result.exit_code == 2 and "not valid TOML" in result.stderr
    result = runner.invoke(app, ["simulate", str(tmp_path / "none.toml")])
    assert result.exit_code == 2 and "cannot read" in result.stderr


def test_membrane_command(tmp_path):
    result = runner.invoke(app, ["membrane", "--vehicle", "0.6,0,0.165,0.05", "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "-0.1403" in result.stdout  # z of the heavy car at r = 0.6 m on paper-D13.9
    assert (tmp_path / "membrane.png").exists()
    result = runner.invoke(app, ["membrane", "--vehicle", "0.6,0,-1,0.05", "-o", str(tmp_path / "x")])
    assert result.exit_code == 2 and "masses[0]" in result.stderr
    assert not (tmp_path / "x").exists()


def test_membrane_command_shows_the_tilt_or_the_height_profile(tmp_path):
    """The table's slope is the tilt under the car (default) or, with --slope
    height-profile, the gradient of its height profile (paper-D13.9, r = 0.6 m:
    Membrane.vehicle_tilt_gradients and vehicle_height_gradients)."""
    car = ["--vehicle", "0.6,0,0.165,0.05"]
    tilt = runner.invoke(app, ["membrane", *car, "-o", str(tmp_path / "a")])
    profile = runner.invoke(app, ["membrane", *car, "--slope", "height-profile", "-o", str(tmp_path / "b")])
    assert tilt.exit_code == 0 == profile.exit_code, tilt.output + profile.output
    assert "0.095395" in tilt.stdout and "slope = tilt" in " ".join(tilt.stdout.split())
    assert "0.100736" in profile.stdout and "-0.1403" in profile.stdout  # same height
    bad = runner.invoke(app, ["membrane", *car, "--slope", "paper", "-o", str(tmp_path / "c")])
    assert bad.exit_code == 2 and "slope = 'paper'" in bad.stderr
    assert not (tmp_path / "c").exists()


def test_scenario_selects_the_slope_model(two_cars_text):
    text = two_cars_text.replace('preset = "paper-D13.9"', 'preset = "paper-D13.9"\nslope = "height-profile"', 1)
    assert scenario_io.parse(text).membrane.slope == "height-profile"
    assert scenario_io.parse(two_cars_text).membrane.slope == "tilt"


def test_interrupted_write_leaves_nothing(tmp_path):
    target = tmp_path / "result.nc"
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []
