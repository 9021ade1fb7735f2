"""The Python API of ``import rubbersheet as rs`` (rubbersheet.api): lazy
top-level names, starts in degrees, one car over many starts, the Run's
Dataset, summary and apsides table, suggestions for misspelled names, the
doctests and the README's example."""

import doctest
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rubbersheet as rs
from rubbersheet import api
from rubbersheet.engine import simulate as engine
from rubbersheet.engine.fields import MembraneField
from rubbersheet.io import presets as scenario_presets
from rubbersheet.io.scenario import ScenarioError, parse
from rubbersheet.sweep.spec import SweepError, parse_sweep
from support.scenarios import two_cars

README = Path(__file__).resolve().parents[2] / "README.md"
SHEET = rs.Membrane.preset("paper-D13.9")
CAR = rs.Vehicle.preset("paper-heavy")

SCENARIO = two_cars(4.0, 20.0)


def test_import_rubbersheet_loads_neither_numba_nor_xarray():
    code = ("import sys, rubbersheet as rs; heavy = [m for m in ('numba', 'xarray', 'pandas', 'rubbersheet.api') "
            "if m in sys.modules]; print(heavy, sorted(rs.__all__))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.startswith("[] ")
    for name in ("Membrane", "Vehicle", "simulate", "sweep", "analyze", "load_scenario", "presets"):
        assert repr(name) in out


def test_top_level_names_are_the_layers_own():
    from rubbersheet.physics.membrane import Membrane
    from rubbersheet.physics.vehicle import Vehicle

    assert rs.Membrane is Membrane and rs.Vehicle is Vehicle
    assert rs.simulate is api.simulate and rs.analyze is api.analyze and rs.load_scenario is api.load_scenario
    assert rs.presets is scenario_presets and rs.polar_starts is engine.polar_starts
    import rubbersheet.sweep as sweep_package  # importing the subpackage sets rs.sweep to it: still callable

    assert rs.sweep is sweep_package and callable(rs.sweep)
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        rs.simulat


@pytest.mark.parametrize("module", [api, engine], ids=["api", "engine.simulate"])
def test_doctests(module):
    """Every public top-level function's example runs (small durations)."""
    finder = doctest.DocTestFinder(exclude_empty=True)
    tests = [t for t in finder.find(module) if t.examples]
    names = {t.name.rpartition(".")[2] for t in tests}
    expected = {"simulate", "sweep", "analyze", "load_scenario", "validate", "predict"} if module is api else {"polar_starts",
                                                                                     "initial_state"}
    assert expected <= names
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for t in tests:
        runner.run(t)
    assert runner.failures == 0 and runner.tries >= len(expected)


# -- starts in degrees -----------------------------------------------------------

@pytest.mark.parametrize("name, args", [("heading0", (0.8, 0.0, 90.0)), ("phi0", (0.8, 180.0, 1.0))])
def test_initial_state_refuses_degrees_given_as_radians(name, args):
    with pytest.raises(ValueError, match=rf"^{name} = 90.0 is not allowed|^{name} = 180.0 is not allowed") as e:
        engine.initial_state(*args)
    assert f"{name}_deg=" in str(e.value) and "radians" in str(e.value)


def test_initial_state_keeps_its_radians():
    assert engine.initial_state(0.8, -2 * math.pi, math.pi) == pytest.approx((0.8, 0.0, -math.pi))
    with pytest.raises(ValueError, match="heading0 = nan is not allowed: must be finite"):
        engine.initial_state(0.8, 0.0, math.nan)


def test_polar_starts_broadcast_and_agree_with_initial_state():
    starts = engine.polar_starts([0.5, 0.7], phi0_deg=30.0, heading0_deg=[90.0, -90.0])
    expected = [engine.initial_state(0.5, math.radians(30), math.pi / 2),
                engine.initial_state(0.7, math.radians(30), -math.pi / 2)]
    np.testing.assert_allclose(starts, expected, rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match=r"r0 = -0.1 is not allowed: start radii must be > 0"):
        engine.polar_starts(-0.1)
    with pytest.raises(ValueError, match="lengths \\[2, 1, 3\\]"):
        engine.polar_starts([0.5, 0.6], 0.0, [1.0, 2.0, 3.0])


def test_scenario_angles_beyond_one_turn_reduce_to_the_same_start():
    text = SCENARIO.replace("heading0 = 90.0", "heading0 = 450.0").replace("phi0 = 180.0", "phi0 = -540.0")
    a, b = parse(text).vehicles
    assert a.heading0 == math.radians(90.0) and abs(b.phi0) == math.pi  # -540 degrees: half a turn
    kept = parse(SCENARIO).vehicles
    assert kept[1].phi0 == math.radians(180.0)  # within one turn: as given
    x, y, psi = engine.initial_state(b.r0, b.phi0, b.heading0)
    x1, y1, psi1 = engine.initial_state(kept[1].r0, kept[1].phi0, kept[1].heading0)
    np.testing.assert_allclose([x, y, math.cos(psi), math.sin(psi)],
                               [x1, y1, math.cos(psi1), math.sin(psi1)], atol=1e-12)


@pytest.mark.parametrize("given", ["heading0", "phi0"])
def test_simulate_names_the_degrees_parameter_for_bare_angles(given):
    with pytest.raises(ValueError, match=rf"{given} = 90 is not allowed \(90 rad is 14.3 turns.*{given}_deg"):
        rs.simulate(SHEET, CAR, r0=0.6, duration=1.0, **{given: 90})


@pytest.mark.parametrize("kwargs, message", [
    (dict(r0=0.6), "duration is missing"),
    (dict(duration=1.0), "r0 is missing"),
    (dict(r0=[0.6, 0.7], duration=1.0, cars=[CAR]), "cars has 1 vehicles and there are 2 starts"),
    (dict(r0=0.6, duration=1.0, cars="paper-heavy"), "cars = 'paper-heavy' is not allowed"),
    (dict(r0=0.6, duration=1.0, speed=-1), "speed = -1 is not allowed"),
    (dict(r0=[0.6, 0.7], duration=1.0, speed=[0.2]), "speed has 1 entries"),
    (dict(r0=[0.6, 0.7], duration=1.0, names=["a"]), "names has 1 entries"),
])
def test_simulate_bad_input(kwargs, message):
    kwargs = {"cars": CAR, **kwargs}
    with pytest.raises(ValueError, match=re.escape(message)):
        rs.simulate(SHEET, kwargs.pop("cars"), **kwargs)


# -- one car over many starts --------------------------------------------------------

@pytest.fixture(scope="module")
def batch():
    """One car from three starts, as one call."""
    return rs.simulate(SHEET, CAR, r0=np.array([0.5, 0.6, 0.7]), heading0_deg=np.array([90.0, 80.0, 100.0]),
                       duration=8.0, sample_rate=10.0, speed=0.25)


def test_one_car_over_many_starts_is_the_batch_of_copies(batch):
    runs = batch
    from rubbersheet.physics.speed import constant

    starts = [engine.initial_state(r, 0.0, math.radians(h)) for r, h in ((0.5, 90.0), (0.6, 80.0), (0.7, 100.0))]
    # atol: rtol x 1e-3 on every road (engine.spec.RunOptions), as in scenario files
    by_hand = engine.simulate(MembraneField(SHEET), [CAR] * 3, starts, 8.0, sample_rate=10.0, coupled=False,
                              speeds=[constant(0.25)] * 3, atol=1e-9 * 1e-3)
    assert runs.names == ["vehicle0", "vehicle1", "vehicle2"] and runs.states.shape == (81, 3, 3)
    np.testing.assert_array_equal(runs.states, by_hand.states)
    np.testing.assert_array_equal(runs.observed, by_hand.observed)
    for mine, theirs in zip(runs.apsides, by_hand.apsides):
        np.testing.assert_array_equal(mine, theirs)
    assert np.allclose(runs.observed[:, :, 1], 0.25)  # the speed given as a number


def test_a_list_of_cars_loads_the_sheet_together():
    """One car per start, coupled as in a scenario; the same as the engine's
    call with the lab-frame states, which ``initial=`` also takes."""
    light = rs.Vehicle.preset("paper-light")
    run = rs.simulate(SHEET, [CAR, light], r0=[0.6, 0.9], phi0_deg=[0.0, 180.0], heading0_deg=[90.0, 80.0],
                      duration=3.0, sample_rate=10.0, names=["a", "b"])
    starts = [engine.initial_state(0.6, 0.0, math.pi / 2), engine.initial_state(0.9, math.pi, math.radians(80))]
    by_hand = engine.simulate(MembraneField(SHEET), [CAR, light], starts, 3.0, sample_rate=10.0, atol=1e-9 * 1e-3)
    np.testing.assert_allclose(run.states, by_hand.states, rtol=0, atol=1e-12)
    assert run.names == ["a", "b"] and run.coupling == by_hand.coupling
    again = rs.simulate(SHEET, [CAR, light], initial=starts, duration=3.0, sample_rate=10.0)
    np.testing.assert_array_equal(again.states, by_hand.states)


def test_apsides_table_names_the_columns(batch):
    runs = batch
    for i in range(3):
        table, raw = runs.apsides_table(i), runs.apsides[i]
        assert list(table.columns) == ["t", "r", "phi", "kind", "sense"] and len(table) == len(raw) > 0
        np.testing.assert_array_equal(table[["t", "r", "phi"]].to_numpy(), raw[:, :3])
        assert table["kind"].tolist() == ["peri" if k > 0 else "apo" for k in raw[:, 3]]
        assert table["sense"].tolist() == ["ccw" if s > 0 else "cw" for s in raw[:, 4]]
    assert set().union(*(runs.apsides_table(i)["kind"] for i in range(3))) == {"peri", "apo"}
    with pytest.raises(ValueError, match="vehicle = 3 is not allowed: the run has 3 vehicle"):
        runs.apsides_table(3)


# -- a scenario through the API is what `rubbersheet simulate` writes -----------------

def test_run_of_a_scenario_is_the_netcdf_and_json_of_simulate(tmp_path):
    from typer.testing import CliRunner

    from rubbersheet.cli import app
    from rubbersheet.io.trajectory import read_netcdf

    path = tmp_path / "two.toml"
    path.write_text(SCENARIO)
    result = CliRunner().invoke(app, ["simulate", str(path), "-o", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    cli_summary = json.loads(result.stdout)
    run = rs.simulate(rs.load_scenario(path))
    assert run.names == ["a", "b"] and run.duration == 4.0
    files = cli_summary.pop("files")  # what the command wrote; a Run writes nothing
    assert files == [cli_summary["output"], cli_summary.pop("figure")]
    written = read_netcdf(cli_summary.pop("output"))
    ds = run.to_dataset()
    import xarray as xr

    xr.testing.assert_identical(ds, written)
    assert ds.attrs["scenario"] == SCENARIO
    mine = run.summary()
    assert mine.pop("output") == ""
    assert json.loads(json.dumps(mine)) == cli_summary
    copy = run.to_netcdf(tmp_path / "copy.nc")
    xr.testing.assert_identical(read_netcdf(copy), written)


def test_scenario_runs_take_nothing_else():
    with pytest.raises(ValueError, match="r0, duration: not allowed with a scenario"):
        rs.simulate(rs.load_scenario(text=SCENARIO), r0=0.6, duration=3.0)
    with pytest.raises(ValueError, match="heading0_deg, sample_rate: not allowed with a scenario"):
        rs.simulate(rs.load_scenario(text=SCENARIO), heading0_deg=90.0, sample_rate=10.0)
    noisy = SCENARIO.replace("[run]", "[run]\ntrials = 2")
    with pytest.raises(ValueError, match="runs as an ensemble"):
        rs.simulate(rs.load_scenario(text=noisy))


# -- did you mean ...? ------------------------------------------------------------------

@pytest.mark.parametrize("change, hint", [
    (("duration = 4.0", "duraton = 4.0"), "(did you mean 'run.duration'?)"),
    (('preset = "paper-D13.9"', 'preset = "paper-D13.8"'), "(did you mean 'paper-D13.9'?)"),
    (('preset = "paper-heavy"', 'preset = "paper-heavey"'), "(did you mean 'paper-heavy'?)"),
    (("[run]", "[rum]"), "(did you mean 'run'?)"),
    (("heading0 = 80.0", "heading = 80.0"), "(did you mean 'vehicle.1.heading0'?)"),
    (("[run]", '[run]\nintegrator = "dop835"'), "(did you mean 'dop853'?)"),
])
def test_a_misspelled_scenario_name_gets_the_nearest(change, hint):
    with pytest.raises(ScenarioError) as e:
        parse(SCENARIO.replace(*change, 1))
    assert str(e.value).endswith(hint)


def test_a_name_near_nothing_gets_no_suggestion():
    with pytest.raises(ScenarioError) as e:
        parse(SCENARIO.replace("duration = 4.0", "zzzzz = 4.0"))
    assert "did you mean" not in str(e.value)


def test_a_misspelled_preset_gets_the_nearest():
    with pytest.raises(ValueError, match=re.escape("(did you mean 'cohesion-m21-1.37'?)")):
        rs.load_scenario("cohesion-m12-1.37")
    with pytest.raises(ValueError, match=re.escape("(did you mean 'paper-D13.9'?)")):
        rs.Membrane.preset("paper-D13")
    with pytest.raises(SweepError, match=re.escape("(did you mean 'fig2c'?)")):
        rs.sweep("fig2cc", "unused.nc")


SWEEP = SCENARIO.replace("[membrane]", "[base.membrane]").replace("[[vehicle]]", "[[base.vehicle]]").replace(
    "[run]", "[base.run]") + '\n[axes]\n"vehicle.0.r0" = [0.6, 0.7]\n'


@pytest.mark.parametrize("change, hint", [
    (('"vehicle.0.r0"', '"vehicle.0.ro"'), "(did you mean 'vehicle.0.r0'?)"),
    (('"vehicle.0.r0"', '"membrane.depresion"'), "(did you mean 'membrane.depression'?)"),
    (("[axes]", "[axis]"), "(did you mean 'axes'?)"),
    (("[axes]", "[measure]\nseparation_time = [1.0]\n[axes]"), "(did you mean 'measure.separation_times'?)"),
])
def test_a_misspelled_sweep_key_gets_the_nearest(change, hint):
    parse_sweep(SWEEP)  # the sweep itself is allowed
    with pytest.raises(SweepError) as e:
        parse_sweep(SWEEP.replace(*change, 1))
    assert str(e.value).endswith(hint)


# -- the README -------------------------------------------------------------------------

def test_readme_python_example_runs_with_only_import_rubbersheet(capsys):
    text = README.read_text()
    section = text[text.index("## Using it"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    imports = [line for line in code.splitlines() if re.match(r"\s*(import|from) ", line)]
    assert imports == ["import rubbersheet as rs"]
    namespace = {}
    exec(compile(code, str(README), "exec"), namespace)
    printed = capsys.readouterr().out
    run, runs = namespace["run"], namespace["runs"]
    assert run.summary()["vehicles"][0]["precession_deg"] < 0  # the heavy car's retrograde precession
    assert len(runs.names) == 4 and runs.states.shape[1] == 4
    assert "peri" in printed and "apo" in printed and namespace["ds"].sizes["vehicle"] == 1
    assert namespace["orbit"].measures.outcome == "bound"


def test_validate_and_predict_choose_the_model_as_the_commands_do(tmp_path):
    card = rs.validate("motor", ["speed-drops-when-close"])
    assert card["model"] == "motor" and card["n_claims"] == 1
    calibrated = rs.validate(claims=["turning-constant-measured"], calibrated=True)
    assert calibrated["model"] == "default+calibrated" and calibrated["n_agree"] == 1
    (row,) = rs.predict("rigid-imu", ["parked-imu-tilt"], calibrated=True)
    assert row["command"] == "rubbersheet predict --only parked-imu-tilt --model rigid-imu --calibrated"
    assert row["low"] < row["value"] < row["high"] and row["varies"] == "paper-heavy.com_offset"
    with pytest.raises(ValueError, match="calibrated with parameters .* is not allowed: choose one"):
        rs.predict(calibrated=True, parameters=tmp_path / "calibration.json")
    with pytest.raises(ValueError, match="model = 'nope' is not allowed"):
        rs.validate("nope")
