"""Bad input of every kind (issue 12): usage errors, files that are not what
they claim, absurd numbers. Each ends in one line on stderr and exit 2."""

import subprocess
import sys

import pytest
from typer.testing import CliRunner

from rubbersheet import __version__
from rubbersheet.cli import app
from support.scenarios import one_car

runner = CliRunner()


def one_line_exit_2(result, *words):
    assert result.exit_code == 2, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.output
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


# -- the command line itself -------------------------------------------------------------

def test_version_and_short_help():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.stdout.strip() == f"rubbersheet {__version__}"
    assert runner.invoke(app, ["-h"]).exit_code == 0
    result = runner.invoke(app, ["simulate", "-h"])
    assert result.exit_code == 0 and "--list-presets" in result.stdout


def test_flags_show_no_value_type_in_help():
    for command in ("simulate", "sweep", "analyze", "reproduce"):
        result = runner.invoke(app, [command, "--help"], terminal_width=200)
        assert result.exit_code == 0
        assert "<bool>" not in result.stdout, command


@pytest.mark.parametrize("args, words", [
    (["simulate", "--bogus"], ["No such option: --bogus", "simulate --help"]),
    (["bogus"], ["No such command 'bogus'"]),
    (["analyze"], ["Missing argument"]),
    (["sweep", "x.toml", "--chunk-size", "0"], ["--chunk-size"]),
])
def test_usage_errors_are_one_line(args, words):
    one_line_exit_2(runner.invoke(app, args), *words)


def test_usage_error_from_the_console_entry_point():
    """The installed command (python -m rubbersheet), not only the test runner."""
    result = subprocess.run([sys.executable, "-m", "rubbersheet", "simulate", "--bogus"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "No such option: --bogus" in result.stderr
    assert "╭" not in result.stderr


def test_membrane_vehicle_with_nan_names_the_nan(tmp_path):
    line = one_line_exit_2(runner.invoke(app, ["membrane", "--vehicle", "nan,0,0.165,0.05", "-o", str(tmp_path)]),
                           "--vehicle", "'nan,0,0.165,0.05'", "x is nan", "finite")
    assert "positions" not in line
    one_line_exit_2(runner.invoke(app, ["membrane", "-v", "0.6,0,inf,0.05", "-o", str(tmp_path)]), "mass is inf")


# -- recordings that are not what they claim ---------------------------------------------

TAKE = "t,x,y\n" + "".join(f"{0.05 * k:.2f},{0.6 * __import__('math').cos(0.1 * k):.6f},"
                           f"{0.6 * __import__('math').sin(0.1 * k):.6f}\n" for k in range(200))


def _analyze_json(path, tmp_path):
    import json

    result = runner.invoke(app, ["analyze", str(path), "-o", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)["trajectories"][0]
    report.pop("source", None)
    return report


def test_bare_cr_and_utf16_read_like_lf(tmp_path):
    lf = tmp_path / "take.csv"
    lf.write_text(TAKE)
    expected = _analyze_json(lf, tmp_path)
    (tmp_path / "cr").mkdir()
    cr = tmp_path / "cr" / "take.csv"
    cr.write_bytes(TAKE.replace("\n", "\r").encode())
    assert _analyze_json(cr, tmp_path) == expected
    (tmp_path / "u16").mkdir()
    u16 = tmp_path / "u16" / "take.csv"
    u16.write_bytes(TAKE.replace("\n", "\r\n").encode("utf-16"))
    assert _analyze_json(u16, tmp_path) == expected


def test_bare_cr_errors_name_the_users_file_and_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_bytes(b"t,x,y\r0,0.6,0\r0.1,oops,0.02\r0.2,0.6,0.03\r")
    line = one_line_exit_2(runner.invoke(app, ["analyze", str(bad), "-o", str(tmp_path / "o")]),
                           f"{bad}:3", "'oops'")
    assert "rubbersheet-" not in line  # not the temporary copy's name


def test_binary_file_given_as_csv_is_one_short_line(tmp_path):
    import random

    rng = random.Random(3)
    for name, data in [("png.csv", b"\x89PNG\r\n\x1a\n" + bytes(rng.randrange(256) for _ in range(4000))),
                       ("noise.csv", bytes(rng.randrange(1, 256) for _ in range(4000)))]:
        path = tmp_path / name
        path.write_bytes(data)
        for command in (["analyze", str(path)], ["fit-membrane", str(path), "--depression", "0.1"]):
            line = one_line_exit_2(runner.invoke(app, command + ["-o", str(tmp_path / "o")]), "binary file")
            assert len(line) < 300


# -- numbers: every scenario value has a range -------------------------------------------

SCENARIO = one_car(1.0, 20.0, name="car")


@pytest.mark.parametrize("old, new, words", [
    ("duration = 1.0", "duration = 1e308", ["run.duration = 1e+308", "(0, 86400] (s)"]),
    ("speed = 0.2", "speed = 1e-300", ["vehicle.0.speed = 1e-300", "[0.0001, 100] (m/s)"]),
    ('preset = "paper-D13.9"', 'preset = "paper-D13.9"\nlam = 1e-300', ["membrane.lam = 1e-300", "(m)"]),
    ('preset = "paper-D13.9"', 'preset = "paper-D13.9"\nareal_density = 1e300', ["membrane.areal_density"]),
    ("r0 = 0.6", "r0 = 0.6\nmass = 1e300", ["vehicle.0.mass = 1e+300", "(kg)"]),
    ("r0 = 0.6", "r0 = 0.6\nphi0 = 1e300", ["vehicle.0.phi0", "degrees"]),
    ("heading0 = 90.0", "heading0 = -1e300", ["vehicle.0.heading0", "degrees"]),
    ("sample_rate = 20.0", "sample_rate = 1e300", ["run.sample_rate", "(Hz)"]),
    ("sample_rate = 20.0", "sample_rate = 1e-300", ["run.sample_rate", "(Hz)"]),
    ("r0 = 0.6", "r0 = 0.6\ncom_offset = 1e300", ["vehicle.0.com_offset"]),
    ("r0 = 0.6", "r0 = 0.6\n[vehicle.controller]\nkind = 'tilt'\ngain = 4.0\ngamma0 = 15.0\nv0 = 1e-300",
     ["vehicle.0.controller.v0"]),
])
def test_absurd_finite_numbers_name_their_range(tmp_path, old, new, words):
    assert old in SCENARIO
    path = tmp_path / "absurd.toml"
    path.write_text(SCENARIO.replace(old, new, 1))
    one_line_exit_2(runner.invoke(app, ["simulate", str(path), "-o", str(tmp_path / "o")]),
                    "absurd.toml", "is not allowed", *words)
    assert not (tmp_path / "o").exists()


def test_membrane_overrides_have_the_same_ranges(tmp_path):
    one_line_exit_2(runner.invoke(app, ["membrane", "--lam", "1e-300", "-o", str(tmp_path)]), "membrane.lam")


def test_a_failed_integration_says_which_vehicle_when_and_why(tmp_path):
    """The integrator limited to a few steps (run.max_steps): the failure is one line, exit 2."""
    path = tmp_path / "short.toml"
    path.write_text(SCENARIO.replace("[run]\n", "[run]\nmax_steps = 2\n"))
    line = one_line_exit_2(runner.invoke(app, ["simulate", str(path), "-o", str(tmp_path / "o")]),
                           "short.toml", "vehicle 'car'", "failed at t = ", "max_steps exceeded")
    t = float(line.split("failed at t = ")[1].split(" s")[0])
    assert 0 < t < 1.0


def test_integration_error_blames_the_vehicle_whose_state_is_not_finite():
    import numpy as np

    from rubbersheet.engine.simulate import IntegrationError, _check_status

    y = np.array([0.5, 0.0, 1.0, np.nan, 0.2, 0.0])
    with pytest.raises(IntegrationError) as info:
        _check_status(-2, 3.5, y)
    assert info.value.vehicle == 1 and info.value.t == 3.5 and "non-finite" in info.value.reason
    _check_status(0, 1.0, y)  # success raises nothing


@pytest.mark.parametrize("value", ["1e308", "nan", "0", "-1"])
def test_experiment_duration_has_the_scenario_range(tmp_path, value):
    one_line_exit_2(runner.invoke(app, ["experiment", "cohesion", "--duration", value, "-o", str(tmp_path)]),
                    "--duration", "(0, 86400] (s)")


@pytest.mark.parametrize("args, words", [
    (["analyze", "--window", "1e308"], ["window = 1e+308", "<= 600 (s)"]),
    (["analyze", "--centre", "1e308,0"], ["--centre", "at most 1000 m"]),
    (["fit", "--mass", "1e308"], ["--mass = 1e+308", "(kg)"]),
    (["fit", "--radius", "nan"], ["--radius = nan", "(m)"]),
])
def test_absurd_analysis_options_name_their_range(tmp_path, args, words):
    take = tmp_path / "take.csv"
    take.write_text(TAKE)
    command, *options = args
    one_line_exit_2(runner.invoke(app, [command, str(take), *options, "-o", str(tmp_path / "o")]), *words)


def test_absurd_positions_in_a_recording_are_refused(tmp_path):
    """Finite but absurd coordinates (1e308 m) get one line naming the value and body, exit 2."""
    path = tmp_path / "far.csv"
    path.write_text("t,x,y\n0,0.6,0\n0.1,1e308,0.02\n0.2,0.6,0.04\n")
    result = runner.invoke(app, ["analyze", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "1e+308" in lines[0] and "within 1000 m" in " ".join(result.stderr.split())


@pytest.mark.parametrize("value", ["0", "-2"])
def test_compile_jobs_must_be_at_least_one(value):
    one_line_exit_2(runner.invoke(app, ["compile", "dop853_membrane", "--jobs", value]),
                    f"jobs must be a whole number of at least 1, not {value}")


@pytest.mark.parametrize("args, words", [
    (["--r", "-1"], ["--r = -1.0", "off the cap and inside the frame: 0.1 <= r <= 1.15 m"]),
    (["--r", "5"], ["--r = 5.0"]),
    (["--preset", "paper-flat", "--r", "-0.1"], ["--r = -0.1", "inside the frame: 0 <= r"]),
    (["--r", "nan"], ["--r = nan", "must be finite"]),
    (["--heading", "inf"], ["--heading = inf", "must be finite"]),
    (["--phi", "-inf"], ["--phi = -inf", "must be finite"]),
])
def test_pose_names_a_bad_stand(args, words):
    one_line_exit_2(runner.invoke(app, ["pose", *args]), *words)


@pytest.mark.parametrize("command, option", [("validate", "--claims"), ("predict", "--only")])
def test_a_list_of_ids_that_names_none_is_refused_before_any_file(tmp_path, command, option):
    out = tmp_path / "out"
    line = one_line_exit_2(runner.invoke(app, [command, option, " , ", "-o", str(out)]), f"{option} = ' , '",
                           "name at least one id")
    assert "leave the option out" in line and not out.exists()
