"""``rubbersheet spacetime`` (issue 5, item 7) and the rubbersheet side of
benchmarks/geodesic_vs_einsteinpy.py on a shortened orbit."""

import importlib.util
import json
import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rubbersheet import Membrane
from rubbersheet.cli import app
from rubbersheet.physics.vehicle import Vehicle
from rubbersheet.spacetime import AxisymmetricSpacetime, TurningLaw

runner = CliRunner()
KEYS = {"name", "ell", "r_turning", "r_circular", "precession_deg_quadrature", "precession_deg_perturbative",
        "figures", "notes"}

SCENARIO = """
[membrane]
preset = "paper-D13.9"

[[vehicle]]
name = "heavy"
preset = "paper-heavy"
speed = 0.2
r0 = 0.7
phi0 = 17.0
heading0 = 75.0

[[vehicle]]
name = "blind car"          # C = 0: no turning, no circular orbit, not bound
preset = "paper-heavy"
C = 0.0
speed = 0.2
r0 = 0.5
phi0 = 180.0
heading0 = 90.0

[run]
duration = 8.0
coupled = false
"""


def write(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def json_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("spacetime")
    out = tmp / "figures"
    result = runner.invoke(app, ["spacetime", str(write(tmp, SCENARIO)), "--json", "-o", str(out)])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout), out


def test_json_has_exactly_the_keys_and_the_library_values(json_run):
    summary, _ = json_run
    assert set(summary) == {"vehicles", "files", "citation"}
    assert "arXiv:2004.03549" in summary["citation"]
    heavy, blind = summary["vehicles"]
    assert set(heavy) == KEYS and set(blind) == KEYS
    assert heavy["name"] == "heavy" and blind["name"] == "blind car"

    st = AxisymmetricSpacetime(TurningLaw.membrane(Membrane.preset("paper-D13.9"), Vehicle.preset("paper-heavy")),
                               0.2)
    p = st.predict_orbit(0.7, math.radians(75.0))
    assert heavy["ell"] == pytest.approx(p.ell, rel=1e-14)
    assert heavy["r_turning"] == pytest.approx([p.r_minus, p.r_plus], rel=1e-13)
    assert heavy["r_circular"] == pytest.approx([o.radius for o in st.circular_orbits()], rel=1e-13)
    assert heavy["precession_deg_quadrature"] == pytest.approx(math.degrees(p.precession_quadrature), rel=1e-12)
    assert heavy["precession_deg_perturbative"] == pytest.approx(math.degrees(p.precession_perturbative),
                                                                 rel=1e-12)
    # the heavy car: retrograde, about -76 deg with the tilt (-116 deg with the height-profile slope)
    assert -80 < heavy["precession_deg_quadrature"] < -72
    assert heavy["r_turning"][0] < heavy["r_circular"][0] < heavy["r_turning"][1]

    assert blind["ell"] == pytest.approx(0.2 * 0.5)               # K = 0: ell = v r0 sin(90 deg)
    assert blind["r_turning"] is None and blind["r_circular"] == []
    assert blind["precession_deg_quadrature"] is None and blind["precession_deg_perturbative"] is None
    assert heavy["notes"] == [] and blind["notes"] == []


def test_a_motor_that_slows_under_load_is_named_and_its_spacetime_is_the_level_speed_s(tmp_path):
    """The spacetime of a car whose speed depends on its heading is that of
    its level-ground speed; the command says so on stderr and in --json."""
    one = SCENARIO.split("[[vehicle]]")
    text = one[0] + "[[vehicle]]" + one[1].replace("heading0 = 75.0", "heading0 = 75.0\ndrive_compliance = 0.0853") \
        + "[run]\nduration = 2.0\n"
    result = runner.invoke(app, ["spacetime", str(write(tmp_path, text)), "--json", "-o", str(tmp_path / "o")])
    assert result.exit_code == 0, result.output
    (motor,) = json.loads(result.stdout)["vehicles"]
    (note,) = motor["notes"]
    assert "depends on its heading" in note and "0.2 m/s" in note and "alpha = 0.69" in note
    assert "motor slows under load" in " ".join(result.stderr.split())
    plain = runner.invoke(app, ["spacetime", str(write(tmp_path, text.replace("drive_compliance = 0.0853\n", ""),
                                                        "plain.toml")), "--json", "-o", str(tmp_path / "p")])
    (level,) = json.loads(plain.stdout)["vehicles"]
    # the same spacetime (at the level speed) and the same figures, under the two files' names
    same = lambda record: {k: v for k, v in record.items() if k not in ("notes", "figures")}
    assert same(motor) == same(level)
    assert [Path(f).name.replace("scenario-", "") for f in motor["figures"]] == [
        Path(f).name.replace("plain-", "") for f in level["figures"]]


def test_figures_are_written_for_each_vehicle(json_run):
    summary, out = json_run
    for stem, vehicle in zip(("scenario-heavy", "scenario-blind_car"), summary["vehicles"]):
        paths = [str(out / f"{stem}-{kind}.png") for kind in ("potential", "precession", "geodesics")]
        assert vehicle["figures"] == paths
        for path in paths:
            assert Path(path).stat().st_size > 10_000, path
    assert summary["files"] == [p for v in summary["vehicles"] for p in v["figures"]]
    assert not list(out.glob(".*part"))


def test_human_summary_names_the_vehicles_and_figures(tmp_path):
    text = SCENARIO.split("[[vehicle]]")[0] + "[[vehicle]]" + SCENARIO.split("[[vehicle]]")[1] + \
        "[run]\nduration = 4.0\n"
    result = runner.invoke(app, ["spacetime", str(write(tmp_path, text, "one.toml")), "-o", str(tmp_path / "o")])
    assert result.exit_code == 0, result.output
    assert "heavy" in result.stdout and "-76.0" in result.stdout
    assert str(tmp_path / "o" / "one-heavy-geodesics.png") in result.stdout.replace("\n", "")


@pytest.mark.parametrize("text, message", [
    (None, "cannot read"),
    (SCENARIO.replace("r0 = 0.7", "r0 = 5.0"), "vehicle.0.r0 = 5.0 is not allowed"),
    ("[membrane]\npreset = 'paper-D13.9'\n", "vehicle is missing"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, text, message):
    path = tmp_path / "missing.toml" if text is None else write(tmp_path, text)
    result = runner.invoke(app, ["spacetime", str(path), "--json", "-o", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert message in " ".join(result.stderr.split())
    assert result.stdout == ""
    assert not (tmp_path / "o").exists()


# -- the benchmark's two sides on a shortened orbit ---------------------------------------

@pytest.fixture(scope="module")
def bench():
    path = Path(__file__).resolve().parents[2] / "benchmarks" / "geodesic_vs_einsteinpy.py"
    spec = importlib.util.spec_from_file_location("geodesic_vs_einsteinpy", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_benchmark_rubbersheet_side_is_exact_to_1e_9_over_one_radial_period(bench):
    exact = bench.exact().precession
    value, geo = bench.rubbersheet_precession(periods=1)
    assert len(geo.apsides) == 2                                   # periapsis, then apoapsis
    assert abs(value / exact - 1) < 1e-9                           # measured: 2e-11
    assert max(geo.drift().values()) < 1e-10


def test_benchmark_einsteinpy_side_when_installed(bench):
    pytest.importorskip("einsteinpy")
    exact = bench.exact().precession
    value, seconds, steps = bench.einsteinpy_precession(order=2, delta=1.0, periods=1)   # about 4 s
    assert abs(value / exact - 1) < 1e-3                           # measured: 2e-4 (order 2, step 1 M)
    ours, _ = bench.rubbersheet_precession(periods=1)
    assert abs(ours / exact - 1) < 1e-3 * abs(value / exact - 1)
