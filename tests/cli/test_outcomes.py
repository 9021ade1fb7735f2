"""Results that must not mislead (issue 12): outcomes, still bodies, estimates
at a search bound, gaps, sweep journals and axes, progress."""

import json
import math

import pytest

from typer.testing import CliRunner

from rubbersheet.cli import app

runner = CliRunner()

TWO = """
[membrane]
preset = "paper-D13.9"

[[vehicle]]
name = "leaver"
preset = "paper-heavy"
speed = 0.2
r0 = 1.05
heading0 = 0.0

[[vehicle]]
name = "orbiter"
preset = "paper-heavy"
speed = 0.2
r0 = 0.6
phi0 = 180.0
heading0 = 90.0

[run]
duration = 6.0
sample_rate = 20.0
"""


def _simulate(tmp_path, text):
    path = tmp_path / "two.toml"
    path.write_text(text)
    result = runner.invoke(app, ["simulate", str(path), "-o", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    return {v["name"]: v for v in json.loads(result.stdout)["vehicles"]}


def test_survivor_of_a_coupled_run_is_stopped_by_the_other_vehicle(tmp_path):
    v = _simulate(tmp_path, TWO)
    assert v["leaver"]["outcome"] == "frame" and v["leaver"]["stopped_by"] is None
    assert v["orbiter"]["outcome"] == "stopped"
    assert v["orbiter"]["stopped_by"] == {"vehicle": "leaver", "event": "frame"}
    assert v["orbiter"]["t_end"] == v["leaver"]["t_end"] < 6.0


def test_independent_runs_reach_the_end_alone(tmp_path):
    v = _simulate(tmp_path, TWO + "coupled = false\n")
    assert v["leaver"]["outcome"] == "frame"
    assert v["orbiter"]["outcome"] == "running" and v["orbiter"]["t_end"] == 6.0
    assert v["orbiter"]["stopped_by"] is None


def test_human_summary_says_who_stopped_the_run(tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(TWO)
    result = runner.invoke(app, ["simulate", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 0
    assert "orbiter: stopped (by leaver: frame) at t = " in result.stdout


# -- sweeps ----------------------------------------------------------------------------------

ORBIT = """
[membrane]
preset = "paper-D13.9"

[[vehicle]]
name = "car"
preset = "paper-heavy"
speed = 0.2
r0 = 0.6
heading0 = 90.0

[run]
duration = 1.0
sample_rate = 10.0
"""


def _sweep_files(tmp_path, axes):
    (tmp_path / "orbit.toml").write_text(ORBIT)
    path = tmp_path / "s.toml"
    path.write_text(f'base = "orbit.toml"\n\n[axes]\n{axes}\n')
    return path


def test_linspace_axes_are_the_decimals_a_user_types_and_sel_finds_them(tmp_path):
    from rubbersheet.sweep.run import read_dataset

    path = _sweep_files(tmp_path, '"vehicle.0.r0" = {start = 0.3, stop = 0.9, num = 7}')
    result = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "s.nc"), "--json"])
    assert result.exit_code == 0, result.output
    ds = read_dataset(tmp_path / "s.nc")
    assert list(ds["vehicle.0.r0"].values) == [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    point = ds.sel({"vehicle.0.r0": 0.6})
    assert float(point.r_max.sel(vehicle="car")) >= 0.6 - 1e-9


def test_decimal_linspace_against_numpy():
    import numpy as np

    from rubbersheet.sweep.spec import decimal_linspace

    for start, stop, num in [(0.3, 0.9, 7), (0.0, 1.0, 4), (60.0, 120.0, 101), (1.1, 0.2, 13), (0.25, 1.0, 76)]:
        ours = np.array(decimal_linspace(start, stop, num))
        np.testing.assert_allclose(ours, np.linspace(start, stop, num), rtol=4e-16, atol=1e-15)
        assert ours[0] == start and ours[-1] == stop
    assert decimal_linspace(0.25, 1.0, 76)[1] == 0.26 and decimal_linspace(0.0, 1.0, 11)[3] == 0.3


def test_resume_with_a_changed_sweep_file_refuses(tmp_path):
    path = _sweep_files(tmp_path, '"vehicle.0.r0" = [0.5, 0.6]')
    out = tmp_path / "s.nc"
    assert runner.invoke(app, ["sweep", str(path), "-o", str(out)]).exit_code == 0
    before = out.read_bytes()
    again = runner.invoke(app, ["sweep", str(path), "-o", str(out), "--resume"])
    assert again.exit_code == 0 and "0 computed" in again.stdout and "2 from" in again.stdout
    path.write_text(path.read_text().replace("[0.5, 0.6]", "[0.5, 0.7]"))
    result = runner.invoke(app, ["sweep", str(path), "-o", str(out), "--resume"])
    assert result.exit_code == 2
    message = " ".join(result.stderr.split())
    assert "does not match" in message and "without --resume" in message
    assert out.read_bytes() == before
    assert runner.invoke(app, ["sweep", str(path), "-o", str(out)]).exit_code == 0  # asked: afresh
    assert out.read_bytes() != before


def test_sweep_never_replaces_a_file_that_is_not_a_sweep(tmp_path):
    path = _sweep_files(tmp_path, '"vehicle.0.r0" = [0.5, 0.6]')
    out = tmp_path / "mine.nc"
    out.write_text("the user's")
    result = runner.invoke(app, ["sweep", str(path), "-o", str(out)])
    assert result.exit_code == 2 and "not the output of a rubbersheet sweep" in " ".join(result.stderr.split())
    assert out.read_text() == "the user's"
    assert not list(tmp_path.glob("*.journal"))


def test_progress_rate_counts_runs_over_the_whole_time():
    import io
    import time

    from rich.console import Console

    from rubbersheet.sweep.run import _Progress, format_rate

    console = Console(file=io.StringIO(), force_terminal=True, width=120)
    bar = _Progress(console, 10, 0, "t")
    time.sleep(0.5)
    bar.advance(5)
    bar.advance(5)  # two chunks that finish together
    task = bar.bar.tasks[0]
    shown = [str(column.render(task)) for column in bar.bar.columns if type(column).__name__ == "RateColumn"]
    bar.close()
    rate = float(shown[0].split(" runs/s")[0].replace(",", ""))
    assert task.speed is None or task.speed > 50  # rich's own estimate: hundreds of runs/s
    assert 5 < rate <= 20          # 10 runs in 0.5 s or a little more, not hundreds
    assert format_rate(0.885) == "0.885" and format_rate(1234.4) == "1,234" and format_rate(56.71) == "56.7"


def test_simulate_progress_bar_keeps_its_width_at_80_columns(monkeypatch):
    import io

    from rich.console import Console

    from rubbersheet.cli import common, simulate

    console = Console(file=io.StringIO(), force_terminal=True, width=80)
    monkeypatch.setattr(common, "err", console)
    with common.run_progress(simulate.PROGRESS_LABEL) as advance:
        advance(0.5)
    lines = [line for line in console.file.getvalue().splitlines() if simulate.PROGRESS_LABEL in line]
    assert lines and max(line.count("━") + line.count("╸") + line.count("╺") for line in lines) >= 30


# -- analyze: still bodies, estimates at a bound, inf cells ----------------------------------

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
