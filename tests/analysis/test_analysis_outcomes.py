"""Analysis results that must not mislead (issue 12): still bodies, estimates
at a bound of their search, inf cells reported as gaps."""

import json
import math

import pytest

from typer.testing import CliRunner

from rubbersheet.cli import app
from support.scenarios import one_car

runner = CliRunner()

ORBIT = one_car(1.0, 10.0, name="car")

# two minutes, six orbits: a centre fitted to a shorter stretch of this precessing
# orbit (40 s: two and a half radial periods) is centimetres off and the
# precession with it (the rosette is not yet symmetric about the centre)
ORBITING = ORBIT.replace("duration = 1.0\nsample_rate = 10.0", "duration = 120.0\nsample_rate = 30.0")


def _take(tmp_path, centre=(0.3, 0.2), still_at=((1.5, 1.4), (-1.4, 0.9))):
    """A lab-frame take: the simulated car's orbit shifted to ``centre`` and
    still bodies (a reference on the frame, a parked car); the truth is the
    simulation's own precession."""
    import numpy as np
    import xarray as xr

    from rubbersheet.experiments import run_scenario
    from rubbersheet.io.scenario import parse

    run, ds, summary = run_scenario(parse(ORBITING))
    x, y = ds.x.values[:, 0] + centre[0], ds.y.values[:, 0] + centre[1]
    rng = np.random.default_rng(5)
    xs = [x] + [np.full_like(x, sx) + 2e-4 * rng.standard_normal(x.size) for sx, _ in still_at]
    ys = [y] + [np.full_like(y, sy) + 2e-4 * rng.standard_normal(y.size) for _, sy in still_at]
    names = ["car"] + [f"still{k}" for k in range(len(still_at))]
    take = xr.Dataset({k: (("time", "vehicle"), np.column_stack(v)) for k, v in (("x", xs), ("y", ys))},
                      coords=dict(time=ds.time.values, vehicle=names), attrs=dict(coordinates="lab"))
    path = tmp_path / "take.nc"
    take.to_netcdf(path)
    return path, summary["vehicles"][0]["precession_deg"]


def test_still_bodies_are_reported_still_and_left_out_of_the_centre_fit(tmp_path):
    path, truth = _take(tmp_path)
    result = runner.invoke(app, ["analyze", str(path), "-o", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    reports = {r["vehicle"]: r for r in json.loads(result.stdout)["trajectories"]}
    assert reports["still0"]["outcome"] == reports["still1"]["outcome"] == "still"
    assert reports["still0"]["precession_deg"] is None and reports["still0"]["figure"] is None
    car = reports["car"]
    assert car["outcome"] == "bound"
    centre = car["centre"]  # the dynamics of the car alone fix it
    assert [centre["x"], centre["y"]] == pytest.approx([0.3, 0.2], abs=0.004)
    assert centre["bodies"] == "fitted to car" and centre["method"] == "dynamics-fit"
    assert car["precession_deg"] == pytest.approx(truth, abs=0.3)
    human = runner.invoke(app, ["analyze", str(path), "-o", str(tmp_path / "out")])
    assert "still0" in human.stderr and "left out of the fit of the centre" in " ".join(human.stderr.split())


def test_epsilon_of_a_circular_arc_is_null_with_a_reason(tmp_path):
    import math

    lines = "t,x,y\n" + "".join(f"{k / 30:.6f},{0.6 * math.cos(k / 30 / 3):.6f},{0.6 * math.sin(k / 30 / 3):.6f}\n"
                                for k in range(900))
    path = tmp_path / "arc.csv"
    path.write_text(lines)
    result = runner.invoke(app, ["analyze", str(path), "--centre", "0,0", "-o", str(tmp_path / "o"), "--json"])
    assert result.exit_code == 0, result.output
    law = json.loads(result.stdout)["trajectories"][0]["k_of_r"]
    assert law["epsilon"] is None and "not identified" in law["epsilon_note"]


def test_epsilon_at_the_search_bound_is_not_an_estimate():
    import numpy as np

    from rubbersheet.analysis.turning import EPSILON_BOUND, TurningSamples, turning_law

    rng = np.random.default_rng(2)
    n = 20000
    theta = rng.uniform(0.3, np.pi - 0.3, n)
    r = rng.uniform(0.3, 0.9, n)
    k = 0.2 * np.ones(n)
    fields = dict(r=r, theta=theta, speed=np.full(n, 0.2), time=np.arange(n) * 0.01, track=np.zeros(n, int))
    for epsilon, at_bound in [(0.2, False), (2.0, True)]:
        accel = k * (np.sin(theta) + epsilon * np.cos(theta))
        law = turning_law(TurningSamples(accel=accel, **fields))
        if at_bound:
            assert math.isnan(law.epsilon) and f"{EPSILON_BOUND:+g}" in law.epsilon_note
            assert law.as_dict()["epsilon"] is None
        else:
            assert law.epsilon == pytest.approx(epsilon, abs=1e-6) and law.epsilon_note == ""


def test_an_inf_cell_is_reported_as_a_gap(tmp_path):
    import math

    rows = [f"{k / 30:.6f},{0.6 * math.cos(k / 90):.6f},{0.6 * math.sin(k / 90):.6f}" for k in range(300)]
    rows[150] = rows[150].rsplit(",", 1)[0] + ",inf"
    path = tmp_path / "take.csv"
    path.write_text("t,x,y\n" + "\n".join(rows) + "\n")
    result = runner.invoke(app, ["analyze", str(path), "--centre", "0,0", "-o", str(tmp_path / "o"), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)["trajectories"][0]
    assert report["infinite_cells"] == 1 and report["gaps"] == 1
    human = runner.invoke(app, ["analyze", str(path), "--centre", "0,0", "-o", str(tmp_path / "o")])
    assert "1 frame(s) hold inf" in " ".join(human.stderr.split())


def test_fit_flags_an_estimate_at_a_bound_of_its_search(tmp_path):
    """A fast, strongly turning car fitted on a much shallower sheet: C runs
    to the edge of its search; the fit says so instead of reporting it. One
    second of the track: over all five seconds (3 m of path) the fit from the
    preset's C stalls in a local minimum instead (rms 0.4 m)."""
    path = tmp_path / "c1.toml"
    path.write_text(ORBIT.replace("speed = 0.2", "C = 1.0\nspeed = 0.6")
                    .replace("duration = 1.0\nsample_rate = 10.0", "duration = 5.0\nsample_rate = 30.0"))
    assert runner.invoke(app, ["simulate", str(path), "-o", str(tmp_path)]).exit_code == 0
    args = ["fit", str(tmp_path / "c1.nc"), "--membrane", "paper-D5.3", "--params", "C", "--duration", "1",
            "--centre", "0,0", "-o", str(tmp_path)]
    result = runner.invoke(app, args + ["--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert "C" in report["at_bound"] and report["values"]["C"] is None and report["se"]["C"] is None
    stopped = report["not_estimated"]["C"]
    assert min(abs(stopped["stopped_at"] - 1e-4), abs(1.0 - stopped["stopped_at"])) <= 1e-5
    assert "bound of the search" in stopped["reason"]
    human = runner.invoke(app, args)
    assert "(at the search bound)" in human.stdout and "not an estimate" in " ".join(human.stderr.split())


def stopped_by(outcomes, t_end, i):
    """The definition, vehicle by vehicle: the first vehicle whose event ended
    the run at running vehicle i's t_end (the quadratic code stoppers replaced)."""
    if outcomes[i] != "running":
        return None
    for j, event in enumerate(outcomes):
        if event != "running" and t_end[j] == t_end[i]:
            return j, event
    return None


def test_every_vehicles_stopper_in_one_pass_is_each_ones_stopped_by():
    """stoppers (one pass) gives what stopped_by gives vehicle by vehicle:
    the first vehicle whose event ended the run at a running one's t_end."""
    import numpy as np

    from rubbersheet.analysis.orbits import final_outcomes, stoppers

    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(1, 12))
        outcomes = list(rng.choice(["running", "cap", "frame", "contact"], n, p=[0.55, 0.15, 0.15, 0.15]))
        t_end = rng.choice([5.0, 7.5, 10.0, math.nan], n)  # ties, and NaN that equals nothing
        expected = [stopped_by(outcomes, t_end, i) for i in range(n)]
        assert stoppers(outcomes, t_end) == expected
        assert final_outcomes(outcomes, t_end) == ["stopped" if e else o for o, e in zip(outcomes, expected)]
    assert stoppers(["running", "frame", "cap"], [10.0, 10.0, 10.0]) == [(1, "frame"), None, None]
