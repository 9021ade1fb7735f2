"""``rubbersheet compile``'s library side (api.precompile): every built-in
entry point has a target, and a target compiled once is not compiled again."""

import pytest

from rubbersheet.api import precompile
from rubbersheet.engine import builtin
from rubbersheet.spacetime import cached


def test_every_entry_point_has_a_target():
    covered = {d.__name__ for target in precompile.TARGETS for d in target.dispatchers()}
    entry_points = ({builtin.compiled(f).__name__ for pair in builtin.ENTRY_POINTS.values() for f in pair}
                    | {builtin.compiled(f).__name__ for f in (*builtin.ONE_BY_ONE.values(), *builtin.LONE.values())}
                    | {"observe_samples"})
    integrators = {name for name, f in vars(cached).items() if name.endswith(("_integrate", "_monitor"))
                   and getattr(f, "__module__", None) == cached.__name__}
    assert covered == entry_points | integrators


def test_a_compiled_target_is_not_compiled_again():
    calls = []
    first = precompile.compile_engines(["dop853_membrane"], progress=lambda *a: calls.append(a))
    second = precompile.compile_engines(["dop853_membrane"])
    assert [entry.name for entry in first] == ["dop853_membrane"] and first[0].seconds > 0
    assert calls == [(0, 1, "dop853_membrane"), (1, 1, "")]
    assert second[0].compiled is False and second[0].seconds < 1.0


def test_an_unknown_target_is_named_with_the_allowed_ones():
    with pytest.raises(ValueError, match=r"unknown target 'dop853'; allowed: observe_samples, dop853_membrane_lone, "):
        precompile.compile_engines(["dop853"])


def test_the_api_offers_it():
    import rubbersheet as rs

    assert rs.compile_engines is precompile.compile_engines


def test_a_batch_compiles_in_the_chain_of_the_entry_points_it_calls():
    chains = precompile._chains(precompile._chosen(None))
    assert [[target.name for target in chain] for chain in chains] == [
        ["observe_samples"], ["dop853_membrane_lone", "dop853_membrane_runs", "dop853_membrane_batch"],
        ["dop853_membrane"],
        ["dopri_membrane_lone", "dopri_membrane_runs", "dopri_membrane_batch"], ["dopri_membrane"],
        ["dop853_grid", "dop853_grid_batch"], ["dopri_grid", "dopri_grid_batch"],
        ["schwarzschild_geodesic"], ["vehicle_geodesic"]]
    alone = precompile._chains(precompile._chosen(["dop853_membrane_batch", "vehicle_geodesic"]))
    assert [[target.name for target in chain] for chain in alone] == [["dop853_membrane_batch"], ["vehicle_geodesic"]]


def test_with_jobs_the_chains_compile_in_other_processes(monkeypatch):
    def not_here(*args, **kwargs):
        raise AssertionError("compiled in the calling process")

    monkeypatch.setattr(precompile, "_compile_here", not_here)  # the spawned processes import their own
    calls = []
    done = precompile.compile_engines(["vehicle_geodesic", "schwarzschild_geodesic"], jobs=2,
                                      progress=lambda *a: calls.append(a))
    assert [entry.name for entry in done] == ["schwarzschild_geodesic", "vehicle_geodesic"]
    assert all(entry.seconds > 0 for entry in done)
    assert calls[0] == (0, 2, "schwarzschild_geodesic") and calls[1] == (0, 2, "schwarzschild_geodesic, vehicle_geodesic")
    assert calls[-1] == (2, 2, "")


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True])
def test_jobs_must_be_a_whole_number_of_at_least_one(jobs):
    with pytest.raises(ValueError, match=rf"compile: jobs must be a whole number of at least 1, not {jobs!r}"):
        precompile.compile_engines(["dop853_membrane"], jobs=jobs)


def test_ctrl_c_during_a_parallel_compile_ends_its_processes_in_one_line(tmp_path):
    """SIGINT to ``rubbersheet compile --jobs 2`` while it compiles (an empty
    cache): exit 130, one line after the progress lines, and no process of
    it left (they carry the parent's environment: a marker finds them)."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    marker = f"RUBBERSHEET_TEST_MARKER_{os.getpid()}"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), marker: "1"}
    command = subprocess.Popen([sys.executable, "-m", "rubbersheet", "compile", "--jobs", "2",
                                "schwarzschild_geodesic", "vehicle_geodesic"], env=env, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    started = [command.stderr.readline() for _ in range(2)]  # both chains started (each takes 10-20 s)
    time.sleep(1.0)  # the processes spawned and compiling
    command.send_signal(signal.SIGINT)
    _, stderr = command.communicate(timeout=60)
    lines = [line for line in "".join(started).splitlines() + stderr.splitlines() if line.strip()]
    assert command.returncode == 130, stderr
    assert "Traceback" not in stderr and lines[-1].startswith("interrupted"), lines
    assert all(line.startswith("rubbersheet: compiling") for line in lines[:-1]), lines
    time.sleep(0.5)
    left = [p for p in Path("/proc").glob("[0-9]*") if _has(p / "environ", marker)]
    assert not left, left


def _has(environ, marker):
    try:
        return marker.encode() in environ.read_bytes()
    except OSError:  # gone, or not ours to read
        return False


def test_the_observer_compiles_meanwhile_where_it_is_not_compiled(monkeypatch):
    started = []

    class Process:
        def is_alive(self):
            return False

        def join(self):
            started.append("joined")

    monkeypatch.setattr(precompile, "compile_in_background", lambda names: started.append(tuple(names)) or Process())
    monkeypatch.setattr(precompile, "available_cores", lambda: 2)
    monkeypatch.setattr(builtin, "compiled_or_cached", lambda dispatcher: False)
    process = precompile.observer_in_background()
    assert started == [("observe_samples",)] and builtin._ELSEWHERE["observe_samples"] is process
    # the observer's next call waits for that process, then runs here (loaded from numba's cache it filled)
    precompile._observer_run()
    assert started == [("observe_samples",), "joined"] and "observe_samples" not in builtin._ELSEWHERE
    monkeypatch.setattr(precompile, "available_cores", lambda: 1)  # no second core: nothing to overlap
    assert precompile.observer_in_background() is None


def test_a_background_compile_refuses_an_unknown_target_before_it_starts():
    with pytest.raises(ValueError, match="unknown target 'observer'"):
        precompile.compile_in_background(["observer"])


def test_the_run_says_when_it_waits_for_the_other_process(monkeypatch, capsys):
    class Compiling:
        joined = False

        def is_alive(self):
            return not self.joined

        def join(self):
            self.joined = True

    process = Compiling()
    builtin.compiling_elsewhere(builtin.observe_samples, process)
    precompile._observer_run()
    assert process.joined
    assert "rubbersheet: waiting for observe_samples, compiling in another process ..." in capsys.readouterr().err
