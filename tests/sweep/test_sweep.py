"""Sweeps: the file format and bad input, determinism however a sweep is split
or distributed, the journal across a real SIGKILL, and the presets."""

import json
import logging
import math
import os
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from rubbersheet.cli import app
from rubbersheet.io.scenario import parse
from rubbersheet.experiments import run_scenario
from rubbersheet.sweep import SweepError, load_sweep, parse_sweep, run_sweep
from rubbersheet.sweep.journal import Journal, journal_path, read_journal
from rubbersheet.sweep.presets import PRESETS
from rubbersheet.sweep.run import chunk_ranges, layout_of, read_dataset
from rubbersheet.sweep.spec import toml_text

runner = CliRunner()

ORBIT = """\
[membrane]
preset = "paper-D13.9"

[[vehicle]]
name = "heavy"
preset = "paper-heavy"
speed = 0.2
r0 = 0.6
heading0 = 90.0

[run]
duration = DURATION
"""

PAIR = """\
[base.membrane]
preset = "paper-flat"

[[base.vehicle]]
name = "trailing"
preset = "paper-heavy"
speed = 0.2
r0 = 0.6
heading0 = 90.0

[[base.vehicle]]
name = "leading"
preset = "paper-heavy"
speed = 0.2
r0 = 0.6
phi0 = 45.0
heading0 = 90.0

[base.run]
duration = 6.0

[axes]
"vehicle.1.mass" = [0.165, 0.25]
"run.coupled" = [true, false]

[measure]
separation_times = [2.5, 6.0]
"""


def write_sweep(tmp_path, axes, duration=30.0, name="sweep.toml", extra=""):
    (tmp_path / "orbit.toml").write_text(ORBIT.replace("DURATION", repr(duration)))
    path = tmp_path / name
    path.write_text(f'base = "orbit.toml"\n{extra}\n[axes]\n{axes}\n')
    return path


def same_bits(a, b):
    """Variables equal bit for bit (NaN payloads included)."""
    assert set(a.data_vars) == set(b.data_vars)
    for name in a.data_vars:
        x, y = a[name].values, b[name].values
        assert x.shape == y.shape and x.dtype == y.dtype, name
        if x.dtype.kind == "f":
            assert np.array_equal(x.view(np.uint64), y.view(np.uint64)), name
        else:
            assert np.array_equal(x, y), name
    for name in a.coords:
        assert np.array_equal(a[name].values, b[name].values), name


# ---------------------------------------------------------------- the file


def test_axes_as_lists_ranges_nested_keys_and_inline_base(tmp_path):
    path = write_sweep(tmp_path, '"vehicle.0.r0" = {start = 0.25, stop = 1.0, num = 76}\n'
                                 '"vehicle.0.heading0" = [60, 90.0, 120.0]\n'
                                 'membrane.depression = [0.053, 0.096, 0.139]')
    sweep = load_sweep(path)
    assert sweep.shape == (76, 3, 3) and sweep.size == 684
    assert [a.key for a in sweep.axes] == ["vehicle.0.r0", "vehicle.0.heading0", "membrane.depression"]
    assert sweep.axes[0].values[1] == pytest.approx(0.26) and sweep.axes[1].values == (60.0, 90.0, 120.0)
    # point numbering is C order over the axes as written; angles stay in degrees in the document
    assert sweep.point_values(0) == (0.25, 60.0, 0.053) and sweep.point_values(13) == (0.26, 90.0, 0.096)
    doc = sweep.document(13)
    assert doc["vehicle"][0]["r0"] == 0.26 and doc["membrane"]["depression"] == 0.096
    assert sweep.base["vehicle"][0]["r0"] == 0.6  # the base is never changed
    scenario = sweep.scenario(13)
    assert scenario.vehicles[0].heading0 == pytest.approx(math.pi / 2)
    assert scenario.membrane.depression == 0.096
    # reusing the validated parts of earlier points gives the same scenarios
    cache = {}
    assert all(sweep.scenario(i, cache) == sweep.scenario(i) for i in range(0, sweep.size, 7))
    assert len(cache) == 3  # one per depression
    # an inline base; a key of a vehicle's controller table
    inline = parse_sweep(PAIR.replace('"run.coupled" = [true, false]', '"vehicle.1.controller.gain" = [0.0, 2.0]')
                         .replace("speed = 0.2\nr0 = 0.6\nphi0", "speed = 0.2\nr0 = 0.6\n"
                                  "controller = {kind = \"tilt\", gain = 1.0, gamma0 = 15.0}\nphi0"))
    assert inline.scenario(3).vehicles[1].speed.params[1] == 2.0
    assert inline.vehicle_names == ("trailing", "leading") and inline.pair_names == ("trailing-leading",)
    # the digest follows the content, not the layout of the file
    again = parse_sweep(path.read_text().replace("[axes]", "# a comment\n[axes]"), "other.toml", tmp_path)
    assert again.digest == sweep.digest
    assert write_sweep(tmp_path, '"vehicle.0.r0" = [0.3, 0.6]', name="b.toml") and \
        load_sweep(tmp_path / "b.toml").digest != sweep.digest


def test_toml_text_round_trips_a_scenario_document():
    import tomllib

    doc = parse_sweep(PAIR).base
    doc["vehicle"][0]["controller"] = {"kind": "tilt", "gain": 4.0, "v0": 0.15, "gamma0": 15.0}
    doc["run"]["stop_on"] = ["cap", "frame"]
    assert tomllib.loads(toml_text(doc)) == doc
    parse(toml_text(doc))


@pytest.mark.parametrize("axes, message", [
    ('"vehicle.0.rr0" = [0.3]', "unknown key 'vehicle.0.rr0'"),
    ('"vehicle.1.r0" = [0.3]', "names vehicle 1, but the base scenario has 1 vehicle"),
    ('"membrane.tension" = [1.0]', "unknown key 'membrane.tension'"),
    ('"run.stop_on" = ["cap"]', "unknown key 'run.stop_on'"),
    ('"vehicle.0.name" = ["a", "b"]', "vehicle names label the output"),
    ('"vehicle.0.r0" = []', "axes.vehicle.0.r0 = [] is empty"),
    ('"vehicle.0.r0" = {start = 0.3, stop = 0.6, num = 0}', "is empty (num = 0)"),
    ('"vehicle.0.r0" = {start = 0.3, stop = 0.6}', "missing ['num']"),
    ('"vehicle.0.r0" = [0.3, "x"]', "all numbers, all strings or all booleans"),
    ('"vehicle.0.r0" = [0.3, 0.3]', "repeats the value 0.3"),
    ('"vehicle.0.r0" = [0.3, -1.0]', "vehicle.0.r0 = -1.0 is not allowed: must be a number in [0, 100] (m)"),
    ('"vehicle.0.r0" = [0.3, 1.19]', "vehicle.0.r0 = 1.19 is not allowed"),
    ('"membrane.preset" = ["paper-D99"]', "membrane.preset = 'paper-D99' is not allowed"),
])
def test_bad_axes_are_refused_naming_file_key_and_value(tmp_path, axes, message):
    path = write_sweep(tmp_path, axes)
    with pytest.raises(SweepError, match=None) as info:
        load_sweep(path)
    assert message in str(info.value) and str(path) in str(info.value)
    result = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "out.nc")])
    assert result.exit_code == 2 and message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "out.nc").exists() and not journal_path(tmp_path / "out.nc").exists()


@pytest.mark.parametrize("text, message", [
    ('[axes]\n"vehicle.0.r0" = [0.3]', "base is missing"),
    ('base = "nowhere.toml"\n[axes]\n"vehicle.0.r0" = [0.3]', "cannot read"),
    ('base = "orbit.toml"', "axes is missing or empty"),
    ('base = "orbit.toml"\nsteps = 3\n[axes]\n"vehicle.0.r0" = [0.3]', "unknown key steps"),
    ('base = "orbit.toml"\n[axes]\n"vehicle.0.r0" = [0.3]\n[measure]\nseparation_times = [1.0]',
     "the base scenario has one vehicle"),
    ('base = "orbit.toml"\n[axes\n', "not valid TOML"),
])
def test_bad_sweep_files_are_refused(tmp_path, text, message):
    write_sweep(tmp_path, '"vehicle.0.r0" = [0.3]')
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SweepError) as info:
        load_sweep(path)
    assert message in str(info.value)


def test_separation_times_must_lie_on_the_sample_grid():
    with pytest.raises(SweepError, match="sample grid of run.sample_rate = 120.0 Hz"):
        parse_sweep(PAIR.replace("[2.5, 6.0]", "[2.501]"))
    with pytest.raises(SweepError, match="must be <= run.duration"):
        parse_sweep(PAIR.replace("[2.5, 6.0]", "[7.0]"))


def test_a_sweep_over_the_limit_needs_yes(tmp_path):
    path = write_sweep(tmp_path, '"vehicle.0.r0" = {start = 0.3, stop = 0.9, num = 1001}\n'
                                 '"vehicle.0.heading0" = {start = 60.0, stop = 120.0, num = 101}')
    result = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "big.nc")])
    assert result.exit_code == 2
    assert "101,101 runs" in result.output and "limit of 100,000" in result.output and "--yes" in result.output
    assert not list(tmp_path.glob("big.nc*"))


def test_chunks_cover_what_is_left_in_order():
    assert chunk_ranges(10, 4) == [(0, 4), (4, 8), (8, 10)]
    assert chunk_ranges(10, 3, done=[(2, 5), (7, 8)]) == [(0, 2), (5, 7), (8, 10)]
    assert chunk_ranges(5, 2, done=[(0, 5)]) == []


# ---------------------------------------------------------------- determinism


@pytest.fixture(scope="module")
def loopback_cluster():
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tcp",
                      host="127.0.0.1", dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR) as cluster:
        yield cluster.scheduler_address


def test_same_bits_however_split_or_distributed(tmp_path, loopback_cluster):
    path = write_sweep(tmp_path, '"vehicle.0.r0" = {start = 0.2, stop = 1.1, num = 13}\n'
                                 '"vehicle.0.heading0" = [40.0, 90.0, 145.0]', duration=40.0)
    sweep = load_sweep(path)
    whole = run_sweep(sweep, tmp_path / "whole.nc")
    assert whole.n_computed == 39 and not journal_path(tmp_path / "whole.nc").exists()
    split = run_sweep(sweep, tmp_path / "split.nc", chunk_size=5)
    assert loopback_cluster.startswith("tcp://127.0.0.1:")
    dask = run_sweep(sweep, tmp_path / "dask.nc", scheduler=loopback_cluster, chunk_size=4)
    a = read_dataset(tmp_path / "whole.nc")
    same_bits(a, read_dataset(tmp_path / "split.nc"))
    same_bits(a, read_dataset(tmp_path / "dask.nc"))
    same_bits(a, whole.dataset)
    assert set(np.unique(a.outcome.values)) <= {"running", "cap", "frame"} and (a.outcome == "running").any()
    assert a.attrs["rubbersheet_version"] and "paper-D13.9" in a.attrs["base_scenario"]
    assert json.loads(a.attrs["axes"])[1] == ["vehicle.0.heading0", [40.0, 90.0, 145.0]]
    assert a["vehicle.0.heading0"].attrs["units"] == "degree"
    assert dask.n_computed == 39
    # a point equals the run summary of the same scenario run alone (rubbersheet simulate)
    point = sweep.document(5 * 3 + 1)
    _, _, summary = run_scenario(parse(toml_text(point)))
    cell = a.isel({"vehicle.0.r0": 5, "vehicle.0.heading0": 1}).sel(vehicle="heavy")
    (v,) = summary["vehicles"]
    assert cell.outcome.item() == v["outcome"] and cell.t_end.item() == v["t_end"]
    assert cell.r_min.item() == v["r_min"] and cell.r_max.item() == v["r_max"]
    assert cell.n_periapsides.item() == v["n_periapsides"] and cell.precession_deg.item() == v["precession_deg"]
    assert cell.precession_deg.item() < 0  # retrograde, as on the real sheet


def test_two_vehicle_measures_and_determinism(tmp_path, loopback_cluster):
    sweep = parse_sweep(PAIR, "pair.toml")
    local = run_sweep(sweep, tmp_path / "a.nc", chunk_size=1).dataset
    dask = run_sweep(sweep, tmp_path / "b.nc", scheduler=loopback_cluster, chunk_size=3).dataset
    same_bits(read_dataset(tmp_path / "a.nc"), read_dataset(tmp_path / "b.nc"))
    assert local.separation.dims == ("vehicle.1.mass", "run.coupled", "pair", "separation_time")
    # the separation at 2.5 s is the distance of the simulated cars at that sample
    run, ds, _ = run_scenario(parse(toml_text(sweep.document(2))))  # heavier leader, coupled
    xy = ds.isel(time=300)[["x", "y"]]
    expected = math.hypot(float(xy.x[0] - xy.x[1]), float(xy.y[0] - xy.y[1]))
    cell = local.sel({"vehicle.1.mass": 0.25, "run.coupled": True}).isel(pair=0)
    assert cell.separation.sel(separation_time=2.5).item() == expected
    assert cell.margin.item() == pytest.approx(cell.min_separation.item() - 0.1, abs=1e-15)
    assert cell.min_separation.item() <= expected
    assert np.isnan(local.first_contact_time).all()
    # the coupling closes the gap; independent cars do not attract
    coupled = local.sel({"run.coupled": True}).separation.sel(separation_time=6.0).isel(pair=0)
    alone = local.sel({"run.coupled": False}).separation.sel(separation_time=6.0).isel(pair=0)
    assert (coupled < alone).all()


def test_a_combination_that_is_not_allowed_is_marked_invalid(tmp_path):
    path = write_sweep(tmp_path, '"vehicle.0.r0" = [0.6, 0.3]\n"membrane.cap_radius" = [0.05, 0.5]', duration=2.0)
    result = run_sweep(load_sweep(path), tmp_path / "out.nc")
    assert result.n_invalid == 1 and "vehicle.0.r0 = 0.3" in result.invalid[0][1]
    outcome = result.dataset.outcome.isel(vehicle=0)
    assert outcome.sel({"vehicle.0.r0": 0.3, "membrane.cap_radius": 0.5}).item() == "invalid"
    assert (outcome == "running").sum() == 3
    assert np.isnan(result.dataset.t_end.sel({"vehicle.0.r0": 0.3, "membrane.cap_radius": 0.5})).all()


# ---------------------------------------------------------------- journal and resume


def test_sigkill_mid_sweep_then_resume_finishes_without_recomputing(tmp_path):
    path = write_sweep(tmp_path, '"vehicle.0.r0" = {start = 0.2, stop = 1.1, num = 100}\n'
                                 '"vehicle.0.heading0" = {start = 60.0, stop = 120.0, num = 20}', duration=120.0)
    output = tmp_path / "out" / "kill.nc"
    journal = journal_path(output)
    command = [sys.executable, "-c", "from rubbersheet.cli import app; app()", "sweep", str(path), "-o",
               str(output), "--chunk-size", "25"]
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if journal.exists() and journal.read_bytes().count(b"\n") >= 2:  # header + one chunk
                break
            time.sleep(0.005)
        assert proc.poll() is None, proc.stderr.read().decode()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    assert not output.exists()
    _, records, _ = read_journal(journal)
    done = sum(stop - start for start, stop, *_ in records)
    assert 25 <= done < 2000
    with open(journal, "ab") as f:      # a record cut short by the kill is ignored
        f.write(b'{"start":1975,"stop":2000,"crc32":1,"inva')
    result = runner.invoke(app, ["sweep", str(path), "-o", str(output), "--resume", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["n_resumed"] == done and summary["n_computed"] == 2000 - done
    assert not journal.exists() and not list(output.parent.glob(".*part"))
    resumed = read_dataset(output)
    assert resumed.outcome.size == 2000 and not (resumed.outcome == "invalid").any()
    reference = run_sweep(load_sweep(path), tmp_path / "reference.nc")
    same_bits(read_dataset(tmp_path / "reference.nc"), resumed)
    # resuming a finished sweep does nothing
    again = runner.invoke(app, ["sweep", str(path), "-o", str(output), "--resume", "--json"])
    assert again.exit_code == 0 and json.loads(again.stdout)["n_computed"] == 0
    assert reference.n_computed == 2000


def test_a_journal_of_another_sweep_is_refused(tmp_path):
    first = load_sweep(write_sweep(tmp_path, '"vehicle.0.r0" = [0.3, 0.6]', name="first.toml"))
    second = load_sweep(write_sweep(tmp_path, '"vehicle.0.r0" = [0.3, 0.7]', name="second.toml"))
    output = tmp_path / "out.nc"
    Journal.create(journal_path(output), first, layout_of(first)).close()
    with pytest.raises(SweepError, match="belongs to a different sweep .*first.toml.*refusing to resume"):
        run_sweep(second, output, resume=True)
    result = runner.invoke(app, ["sweep", str(tmp_path / "second.toml"), "-o", str(output), "--resume"])
    assert result.exit_code == 2 and "different sweep" in result.output
    result = runner.invoke(app, ["sweep", str(tmp_path / "first.toml"), "-o", str(output)])
    assert result.exit_code == 2 and "pass --resume" in result.output
    journal_path(output).write_text("not a journal\n")
    with pytest.raises(SweepError, match="not a rubbersheet sweep journal"):
        run_sweep(first, output, resume=True)
    assert not output.exists()


def test_a_journal_in_use_is_refused(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, '"vehicle.0.r0" = [0.3, 0.6]'))
    output = tmp_path / "out.nc"
    with Journal.create(journal_path(output), sweep, layout_of(sweep)):
        with pytest.raises(SweepError, match="in use by another running sweep"):
            run_sweep(sweep, output, resume=True)


# ---------------------------------------------------------------- schedulers


def test_an_unreachable_scheduler_fails_fast_and_writes_nothing(tmp_path):
    with socket.socket() as s:          # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    path = write_sweep(tmp_path, '"vehicle.0.r0" = [0.3, 0.6]')
    output = tmp_path / "out" / "x.nc"
    began = time.monotonic()
    result = runner.invoke(app, ["sweep", str(path), "-o", str(output), "--scheduler", f"tcp://127.0.0.1:{port}"])
    assert time.monotonic() - began < 8
    assert result.exit_code == 2 and "cannot reach the Dask scheduler" in result.output
    assert not (tmp_path / "out").exists()
    result = runner.invoke(app, ["sweep", str(path), "-o", str(output), "--scheduler", "somewhere"])
    assert result.exit_code == 2 and "tcp://HOST:PORT" in result.output


# ---------------------------------------------------------------- presets


def test_presets_are_valid_sweeps_and_one_writes_its_figure(tmp_path):
    sizes = {name: p.sweep().size for name, p in PRESETS.items()}
    assert sizes == {"fig2c": 5551, "fig2d": 273, "fig5": 380, "fig7d": 50, "fig8f": 9}
    listing = runner.invoke(app, ["sweep", "--list-presets"])
    assert listing.exit_code == 0 and all(name in listing.stdout for name in PRESETS)
    output = tmp_path / "fig8f.nc"
    result = runner.invoke(app, ["sweep", "--preset", "fig8f", "-o", str(output)])
    assert result.exit_code == 0, result.output
    ds = read_dataset(output)
    assert ds.margin.dims == ("vehicle.0.controller.gain", "pair")
    assert "note: the model contradicts the paper's claim controller-margin-grows" in result.output
    assert (tmp_path / "fig8f.png").stat().st_size > 10_000
    result = runner.invoke(app, ["sweep", "--preset", "fig99"])
    assert result.exit_code == 2 and "fig2c" in result.output


@pytest.mark.slow
def test_local_process_cluster_from_the_command_line(tmp_path):
    """--scheduler local:1: a worker process of its own (it compiles the engine once)."""
    path = write_sweep(tmp_path, '"vehicle.0.r0" = [0.3, 0.6, 0.9]\n"vehicle.0.heading0" = [80.0, 100.0]',
                       duration=10.0)
    result = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "dask.nc"), "--scheduler", "local:1",
                                 "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["n_computed"] == 6
    run_sweep(load_sweep(path), tmp_path / "local.nc")
    same_bits(read_dataset(tmp_path / "local.nc"), read_dataset(tmp_path / "dask.nc"))


@pytest.mark.slow  # a noisy sweep three ways, one of them on a local Dask cluster (about 17 s)
def test_a_noisy_sweep_gives_mean_and_spread_the_same_however_split(tmp_path, loopback_cluster):
    """Each point's trials draw from (seed, trial) alone: one chunk, one
    point per chunk or Dask give the same bits, and a point equals the ensemble
    statistics of its scenario simulated alone."""
    noisy = ORBIT.replace("heading0 = 90.0\n", "heading0 = 90.0\n[vehicle.noise]\nheading_diffusion = 1e-3\n"
                          "bias_std = 0.005\n") + "seed = 3\ntrials = 4\nnoise_step = 0.005\n"
    (tmp_path / "orbit.toml").write_text(noisy.replace("DURATION", "40.0"))
    path = tmp_path / "sweep.toml"
    path.write_text('base = "orbit.toml"\n[axes]\n"vehicle.0.r0" = [0.5, 0.6, 0.7]\n')
    sweep = load_sweep(path)
    whole = run_sweep(sweep, tmp_path / "whole.nc").dataset
    split = run_sweep(sweep, tmp_path / "split.nc", chunk_size=1).dataset
    dask = run_sweep(sweep, tmp_path / "dask.nc", scheduler=loopback_cluster, chunk_size=2).dataset
    same_bits(whole, split)
    same_bits(whole, dask)
    assert {"precession_deg_std", "half_life_std", "n_precessing", "n_running"} <= set(whole.data_vars)
    _, _, summary = run_scenario(parse(toml_text(sweep.document(1))))
    (stats,) = summary["ensemble"]
    cell = whole.isel({"vehicle.0.r0": 1}).sel(vehicle="heavy")
    assert stats["trials"] == 4 and cell.n_precessing.item() == stats["precession_deg"]["n"] >= 2
    assert cell.precession_deg.item() == pytest.approx(stats["precession_deg"]["mean"], abs=1e-12)
    assert cell.precession_deg_std.item() == pytest.approx(stats["precession_deg"]["spread"], abs=1e-12)
    assert cell.precession_deg_std.item() > 0


def test_an_axis_over_the_noise_makes_every_point_an_ensemble(tmp_path):
    path = write_sweep(tmp_path, '"vehicle.0.noise.heading_diffusion" = [0.0, 2e-3]', duration=40.0)
    ds = run_sweep(load_sweep(path), tmp_path / "noise.nc").dataset
    assert "precession_deg_std" in ds.data_vars
    quiet = ds.isel({"vehicle.0.noise.heading_diffusion": 0}).sel(vehicle="heavy")
    noisy = ds.isel({"vehicle.0.noise.heading_diffusion": 1}).sel(vehicle="heavy")
    _, _, summary = run_scenario(parse(ORBIT.replace("DURATION", "40.0")))
    (v,) = summary["vehicles"]
    assert quiet.precession_deg.item() == v["precession_deg"] and quiet.r_min.item() == v["r_min"]
    assert noisy.precession_deg.item() != v["precession_deg"]
    with pytest.raises(SweepError, match="vehicle.<k>.noise.<key> \\(heading_diffusion"):
        load_sweep(write_sweep(tmp_path, '"vehicle.0.noise.heading" = [0.0]', name="bad.toml"))


def test_a_large_sweep_runs_its_lone_cars_in_lanes_and_a_small_one_leaves_the_choice(monkeypatch):
    """Each chunk is too small to choose the lanes (engine.builtin.batch_for),
    so a sweep of LANES_FROM_RUNS points or more chooses them for all of its chunks."""
    from rubbersheet.engine import builtin
    from rubbersheet.sweep import run as sweep_run

    assert sweep_run._lanes_for(builtin.LANES_FROM_RUNS) is True
    assert sweep_run._lanes_for(builtin.LANES_FROM_RUNS - 1) is None
    seen = []
    monkeypatch.setattr(sweep_run, "compute_chunk", lambda sweep, start, stop: seen.append(builtin._LANES_CHOSEN[-1]))
    for lanes in (True, None):
        list(sweep_run._local_results(None, [(0, 1), (1, 2)], lanes))
        sweep_run._dask_chunk(None, 0, 1, lanes)
    assert seen == [True, True, True, None, None, None]
