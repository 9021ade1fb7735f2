"""Motor limits, the tabulated speed law, and the Schwarzschild analog
verified by simulation (docs/spacetime.md, "Programming a Schwarzschild analog")."""

import json
import math

import numba
import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline

from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.simulate import initial_state, simulate
from rubbersheet.experiments import schwarzschild as analog
from rubbersheet.io import scenario as scenarios
from rubbersheet.io import speedtable
from rubbersheet.physics import speed as speed_laws
from rubbersheet.physics.membrane import Membrane
from rubbersheet.physics.vehicle import Vehicle
from rubbersheet.spacetime import AxisymmetricSpacetime, TurningLaw
from rubbersheet.spacetime import design

SHEET = Membrane.preset("paper-D13.9")
HEAVY = Vehicle.preset("paper-heavy")
M = 0.02


@pytest.fixture(scope="module")
def near():
    return design.design_near_circular(SHEET, HEAVY, design.schwarzschild_target(M), 0.4, 0.8)


# -- the table law ----------------------------------------------------------------

def test_table_is_the_cubic_hermite_spline_with_those_slopes():
    x = np.radians([1.0, 2.0, 3.5, 5.0, 8.0])
    g = np.array([0.8, 0.9, 1.0, 1.3, 1.4])
    d = speed_laws.monotone_slopes(x, g)
    law = speed_laws.table(x, g, 0.2, slopes=d, max_speed=1.0)
    t = np.linspace(x[0], x[-1], 97)
    np.testing.assert_allclose(law.speeds(t), 0.2 * CubicHermiteSpline(x, g, d)(t), rtol=1e-13)
    # beyond the ends: the tangent line
    assert law(0.0, x[-1] + 0.01) == pytest.approx(0.2 * (g[-1] + d[-1] * 0.01), rel=1e-12)


def test_fritsch_carlson_slopes_keep_monotone_data_monotone_and_c1():
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 0.3, 12))
    g = np.cumsum(rng.exponential(1.0, 12) * (rng.uniform(size=12) > 0.3)) + 0.1   # flat steps too
    law = speed_laws.table(x, g, 1.0, max_speed=1e3, min_speed=1e-3)
    t = np.linspace(x[0], x[-1], 4001)
    v = law.speeds(t)
    assert np.all(np.diff(v) >= -1e-12)
    h = 1e-6
    f = lambda s: law(0, s)
    for knot in x[1:-1]:   # second-order one-sided derivatives agree at every knot
        left = (3 * f(knot) - 4 * f(knot - h) + f(knot - 2 * h)) / (2 * h)
        right = (-3 * f(knot) + 4 * f(knot + h) - f(knot + 2 * h)) / (2 * h)
        assert abs(left - right) < 1e-4 * max(1.0, abs(left))
    # a kink would fail this: the piecewise linear interpolant's one-sided slopes differ
    linear = lambda s: np.interp(s, x, g)
    k = x[np.argmax(np.abs(np.diff(np.diff(g) / np.diff(x))))+1]
    assert abs((linear(k + h) - linear(k)) - (linear(k) - linear(k - h))) / h > 1e-2


def test_motor_limits_clip_every_law_and_a_user_kernel():
    law = speed_laws.table(np.radians([0.0, 10.0]), [1.0, 3.0], 0.15, max_speed=0.3, min_speed=0.1)
    assert law(0, math.radians(10)) == pytest.approx(0.3)
    assert law(0, math.radians(-20)) == pytest.approx(0.1)
    assert speed_laws.constant(0.5).max_speed == 0.5          # a car set faster than the paper's motor
    assert speed_laws.constant(0.2).limits == pytest.approx((0.01, speed_laws.PAPER_MOTOR_MAX_SPEED))

    @numba.njit
    def doubling(t, tilt, p):
        return p[0] * 2.0 ** t

    user = speed_laws.SpeedLaw(doubling, (0.1,), max_speed=0.25)
    assert user(1.0, 0.0) == pytest.approx(0.2) and user(3.0, 0.0) == pytest.approx(0.25)
    with pytest.raises(ValueError, match="max_speed"):
        speed_laws.constant(0.2, min_speed=0.3, max_speed=0.25)
    with pytest.raises(ValueError, match="tilts"):
        speed_laws.table(np.radians([3.0, 1.0]), [1.0, 1.0], 0.2)


def test_the_engine_saturates_and_the_summary_says_so():
    from rubbersheet.analysis.summary import summarize

    laws = [speed_laws.tilt_controller(0.15, 8.0, math.radians(2.0)), speed_laws.constant(0.15)]
    run = simulate(MembraneField(SHEET), [HEAVY, HEAVY], [initial_state(0.6, 0.0, math.pi / 2),
                                                          initial_state(0.6, math.pi, math.pi / 2)],
                   5.0, speeds=laws, sample_rate=20.0, coupled=False)
    assert np.nanmax(run.observed[:, 0, 1]) == pytest.approx(speed_laws.PAPER_MOTOR_MAX_SPEED, rel=1e-12)
    summary = summarize(run, ["fast", "plain"], 5.0, speeds=laws)
    fast, plain = summary["vehicles"]
    assert fast["saturated"] and fast["max_speed"] == speed_laws.PAPER_MOTOR_MAX_SPEED
    assert not plain["saturated"] and plain["speed_law"] == "constant"


def test_a_constant_car_at_its_own_top_speed_is_not_saturated():
    """v0 = 0.6 m/s sets the top speed to v0 (max(0.32 m/s, v0)): the car runs at
    its setting, which the summary must not call a motor limit; limits that
    clip v0 make it saturated throughout."""
    from rubbersheet.analysis.summary import summarize

    laws = [speed_laws.constant(0.6), speed_laws.constant(0.2, max_speed=0.15)]
    run = simulate(MembraneField(SHEET), [HEAVY, HEAVY], [initial_state(0.6, 0.0, math.pi / 2)] * 2, 2.0,
                   speeds=laws, sample_rate=20.0, coupled=False)
    for i, v in ((0, 0.6), (1, 0.15)):
        speeds = run.observed[:, i, 1]
        np.testing.assert_allclose(speeds[np.isfinite(speeds)], v, rtol=1e-12)
    own, clipped = summarize(run, ["own", "clipped"], 2.0, speeds=laws)["vehicles"]
    assert not own["saturated"] and own["saturated_fraction"] == 0.0
    assert clipped["saturated"] and clipped["saturated_fraction"] == 1.0


def test_scenario_table_inline_and_from_csv(tmp_path, near):
    csv = speedtable.write_table(tmp_path / "t.csv", near.law)
    tilts, g, slopes = speedtable.read_table(csv)
    np.testing.assert_allclose(np.c_[tilts, g, slopes], np.c_[speed_laws.table_knots(near.law)], rtol=1e-10)
    base = scenarios.DEMO.replace("heading0 = 90.0\n", "heading0 = 90.0\n[vehicle.controller]\nkind = \"table\"\n")
    (tmp_path / "s.toml").write_text(base + "")
    text = base.replace('kind = "table"\n', 'kind = "table"\nfile = "t.csv"\nmax_speed = 0.3\n')
    (tmp_path / "s.toml").write_text(text)
    law = scenarios.load(tmp_path / "s.toml").vehicles[0].speed
    assert law.max_speed == 0.3 and law.kernel is speed_laws.table_speed
    x = near.sheet.tilt(np.array([0.55]))[0]
    assert law(0, x) == pytest.approx(0.2 / near.reference_speed * near.law(0, x), rel=1e-9)
    inline = base.replace('kind = "table"\n', 'kind = "table"\ntilts = [2.0, 4.0]\nrelative_speeds = [1.0, 1.5]\n')
    assert scenarios.parse(inline).vehicles[0].speed(0, math.radians(3.0)) == pytest.approx(0.25)
    with pytest.raises(scenarios.ScenarioError, match="relative_speeds"):
        scenarios.parse(inline.replace("[1.0, 1.5]", "[1.0, -1.5]"))


# -- the design -----------------------------------------------------------------

def test_design_gives_the_target_in_the_spacetime_module(near):
    """The relation k_eff = k / g^2 through the project's own spacetime code:
    a constant-speed car with k_eff has the target's perturbative precession."""
    keff = TurningLaw.function(lambda r: near.exact_k_eff(r), 0.38, 0.82)
    for rc in (0.4, 0.6, 0.8):
        v0 = near.nominal_speed(rc)
        st = AxisymmetricSpacetime(keff, v0)
        assert st.precession_perturbative(rc) == pytest.approx(float(near.target(rc)), abs=1e-6)
    assert near.table_error < 1e-5
    # the tabulated law itself, through effective_turning (motor limits included)
    st = AxisymmetricSpacetime(design.effective_turning(SHEET, HEAVY, near.law_for(0.6)), near.nominal_speed(0.6))
    orbit = min(st.circular_orbits(), key=lambda o: abs(o.radius - 0.6))
    assert orbit.radius == pytest.approx(0.6, abs=1e-6)
    assert math.degrees(orbit.precession_perturbative) == pytest.approx(math.degrees(float(near.target(0.6))),
                                                                        abs=0.01)


def test_simulated_precession_follows_schwarzschild(near):
    """The engine's precession per radial period against 2 pi (1/sqrt(1 - 6M/r) - 1)
    over a factor 2 of radii (near-circular starts), within 0.05 deg."""
    radii = np.geomspace(0.4, 0.8, 4)
    result = analog.near_circular_precession(near, radii, periods=2)
    target = 2 * math.pi * (1 / np.sqrt(1 - 6 * M / radii) - 1)
    assert np.all(np.abs(np.degrees(result["simulated"] - target)) < 0.05)
    assert not np.any(result["saturated"])
    # the sheet's own precession is far from it: the table does the work
    plain = AxisymmetricSpacetime(TurningLaw.membrane(SHEET, HEAVY), 0.2).circular_orbits()[0]
    assert abs(math.degrees(plain.precession_perturbative) - math.degrees(float(near.target(plain.radius)))) > 20


def test_eccentric_design_follows_the_geodesic():
    ecc = design.design_eccentric(SHEET, HEAVY, M, 0.5, 0.7)
    path = analog.eccentric_path(ecc, periods=5)
    assert path["max_error"] < 1e-3
    assert path["precession"]["simulated"] == pytest.approx(path["precession"]["geodesic"], abs=1e-4)
    # the geodesic itself against the closed form of spacetime.schwarzschild
    from rubbersheet.spacetime import schwarzschild_precession
    exact = schwarzschild_precession(M, 0.7, ecc.orbit["angular_momentum"])
    assert exact.r_periapsis == pytest.approx(0.5, rel=1e-10)
    assert path["precession"]["geodesic"] == pytest.approx(exact.precession, abs=1e-6)


def test_design_refuses_what_it_cannot_do():
    with pytest.raises(ValueError, match="motor limits"):
        design.design_near_circular(SHEET, HEAVY, design.schwarzschild_target(M), 0.5, 1.0)
    with pytest.raises(ValueError, match="monotone|turns outward|domain"):
        design.design_near_circular(Membrane.preset("paper-D9.6"), HEAVY, design.schwarzschild_target(M), 0.2, 0.5)
    with pytest.raises(ValueError, match="target"):
        design.design_near_circular(SHEET, HEAVY, design.schwarzschild_target(0.1), 0.4, 0.8)


def test_cli_design_writes_its_outputs(tmp_path):
    from typer.testing import CliRunner

    from rubbersheet.cli import app

    result = CliRunner().invoke(app, ["design", "-o", str(tmp_path), "--radii", "2", "--periods", "2",
                                      "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert summary["near_circular"]["max_abs_difference_deg"] < 0.5
    assert summary["eccentric"]["max_error_m"] < 1e-3
    for name in ("speed-table.csv", "design.toml", "design.png", "design.json", "speed-table-eccentric.csv"):
        assert (tmp_path / name).stat().st_size > 0
    # --json lists every file written, design.json too, and the folder holds nothing else
    assert sorted(summary["files"]) == sorted(str(p) for p in tmp_path.iterdir()) and \
        str(tmp_path / "design.json") in summary["files"] and summary["figure"] == str(tmp_path / "design.png")
    sc = scenarios.load(tmp_path / "design.toml")
    assert sc.vehicles[0].speed.kernel is speed_laws.table_speed
    bad = CliRunner().invoke(app, ["design", "-o", str(tmp_path), "--target", "import os"])
    assert bad.exit_code == 2


def test_the_engine_passes_every_speed_parameter():
    from rubbersheet.engine.dynamics import _speed_params

    from rubbersheet.engine.layout import LEVEL_PITCH, MOTOR, NP, SENSOR, SPEED
    run = np.arange(3 * NP, dtype=float)
    # the speed law's parameters, then the motor's droop and the sensor's four:
    # the law sees every one of its own and nothing else
    assert MOTOR == SPEED + speed_laws.SPEED_PARAMS and SENSOR == MOTOR + 1 and NP == LEVEL_PITCH + 1 == MOTOR + 5
    assert _speed_params.py_func(run, NP) == tuple(run[NP + SPEED:NP + MOTOR])


def test_a_sweep_turns_the_speed_knob_of_a_designed_table(tmp_path, near):
    """The same table at several nominal speeds: a sweep over vehicle.0.speed
    with a base scenario whose table is a CSV beside it."""
    from rubbersheet.sweep.spec import load_sweep

    speedtable.write_table(tmp_path / "base" / "table.csv", near.law)
    (tmp_path / "base" / "orbit.toml").write_text(scenarios.DEMO.replace(
        "heading0 = 90.0\n", 'heading0 = 90.0\n[vehicle.controller]\nkind = "table"\nfile = "table.csv"\n'))
    speeds = [round(near.nominal_speed(r), 6) for r in (0.45, 0.7)]
    (tmp_path / "sweep.toml").write_text(f'base = "base/orbit.toml"\n[axes]\n"vehicle.0.speed" = {speeds}\n')
    sweep = load_sweep(tmp_path / "sweep.toml")
    laws = [sweep.scenario(i).vehicles[0].speed for i in range(2)]
    assert [law.nominal_speed for law in laws] == speeds
    assert all(law.kernel is speed_laws.table_speed for law in laws)
    np.testing.assert_allclose(laws[0].packed[1:-2], near.law.packed[1:-2], rtol=1e-10)   # 12 digits in the CSV


def test_rubbersheet_spacetime_sees_the_table(tmp_path, near):
    """`rubbersheet spacetime` on a designed scenario: the circular orbit and
    its precession are the design's (k_eff), not the bare sheet's."""
    from rubbersheet.cli.spacetime import vehicle_spacetime

    speedtable.write_table(tmp_path / "t.csv", near.law)
    v0 = near.nominal_speed(0.6)
    text = scenarios.DEMO.replace("speed = 0.2", f"speed = {v0!r}").replace(
        "heading0 = 90.0\n", 'heading0 = 90.0\n[vehicle.controller]\nkind = "table"\nfile = "t.csv"\n')
    (tmp_path / "s.toml").write_text(text)
    sc = scenarios.load(tmp_path / "s.toml")
    st = vehicle_spacetime(sc.membrane, sc.vehicles[0])
    orbit = min(st.circular_orbits(), key=lambda o: abs(o.radius - 0.6))
    assert orbit.radius == pytest.approx(0.6, abs=1e-5)
    assert math.degrees(orbit.precession_perturbative) == pytest.approx(math.degrees(float(near.target(0.6))),
                                                                        abs=0.01)
