"""The figure of ``simulate`` / ``demo`` drawn by a worker process (issue 13:
start-up): the commands' outputs from the command line, what they import,
the worker's protocol, its failures and interrupts."""

import io
import json
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import rubbersheet
from rubbersheet.cli import app
from rubbersheet.cli import figures as figures_mod
from rubbersheet.cli.figures import FigureError, FigureWorker
from rubbersheet.io.trajectory import read_netcdf

SRC = str(Path(rubbersheet.__file__).resolve().parent.parent)
PNG = b"\x89PNG\r\n\x1a\n"


def assert_group_gone(process):
    """Every process of the command's group (the figure worker included) has ended."""
    for _ in range(100):
        try:
            os.killpg(process.pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.1)
    pytest.fail("a process of the command's group is still running")


def env(extra_path=()):
    return {**os.environ, "PYTHONPATH": os.pathsep.join([*map(str, extra_path), SRC])}


def command(args, cwd, extra_path=(), flags=(), **kw):
    return subprocess.run([sys.executable, *flags, "-m", "rubbersheet", *args], cwd=cwd, env=env(extra_path),
                          capture_output=True, text=True, **kw)


SLOW_IMPORTS = ("xarray", "pandas", "dask", "distributed", "matplotlib")


def loaded(stderr):
    """The modules of SLOW_IMPORTS a process run with ``python -X importtime``
    imported (that log, on its stderr, names every module it imports)."""
    names = {line.rsplit("|", 1)[-1].strip().split(".")[0] for line in stderr.splitlines()
             if line.startswith("import time:")}
    return [m for m in SLOW_IMPORTS if m in names]


def is_png(path) -> bool:
    return path.read_bytes()[:8] == PNG and path.stat().st_size > 10_000


def sheet_message(radius=1.2, cap_radius=0.05, n=41):
    """A bare sheet from plain numbers (a bowl), as the parent sends it."""
    grid = np.linspace(-radius, radius, n)
    r = np.hypot(*np.meshgrid(grid, grid))
    return ("sheet", radius, cap_radius, grid, np.where(r <= radius, r**2 - radius**2, np.nan), 60)


def paths(n_vehicles=2, n_time=200):
    t = np.linspace(0, 10, n_time)
    x = np.stack([0.5 * np.cos(t + k) for k in range(n_vehicles)], axis=1)
    y = np.stack([0.5 * np.sin(t + k) for k in range(n_vehicles)], axis=1)
    return dict(time=t, vehicle=np.array([f"v{k}" for k in range(n_vehicles)], dtype=object), x=x, y=y)


# The two commands from the command line, each run once (python -m rubbersheet,
# with -X importtime for the import test below) and checked by the tests after.
@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("demo")
    return cwd, command(["demo", "-o", str(cwd / "out"), "--json"], cwd, flags=["-X", "importtime"])


@pytest.fixture(scope="module")
def simulate_run(tmp_path_factory, two_cars_text):
    cwd = tmp_path_factory.mktemp("simulate")
    (cwd / "two.toml").write_text(two_cars_text)
    return cwd, command(["simulate", "two.toml", "-o", "out"], cwd, flags=["-X", "importtime"])


def test_demo_from_the_command_line_writes_its_two_files_and_nothing_else(demo_run):
    tmp_path, done = demo_run
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == ["demo.nc", "demo.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert summary["output"] == str(out / "demo.nc") and is_png(out / "demo.png")
    ds = read_netcdf(out / "demo.nc")
    assert ds.sizes == {"time": 14401, "vehicle": 1} and ds.x.attrs["units"] == "m"
    assert "Traceback" not in done.stderr


def test_simulate_from_the_command_line_draws_every_vehicle(simulate_run):
    tmp_path, done = simulate_run
    assert done.returncode == 0, done.stderr
    assert f"figure: {Path('out') / 'two.png'}" in done.stdout
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["two.nc", "two.png"]
    assert is_png(tmp_path / "out" / "two.png")
    assert list(read_netcdf(tmp_path / "out" / "two.nc").vehicle.values) == ["a", "b"]


@pytest.mark.parametrize("run, figure", [("demo_run", "demo.png"), ("simulate_run", "two.png")],
                         ids=["demo", "simulate"])
def test_the_commands_import_neither_xarray_pandas_dask_nor_matplotlib(run, figure, request):
    """Not timed: the modules whose import made the start-up slow stay out
    of the command's process (matplotlib is the worker's, a process of its
    own, not run with -X importtime); the figure is drawn all the same."""
    tmp_path, done = request.getfixturevalue(run)
    assert done.returncode == 0, done.stderr
    assert "import time:" in done.stderr  # the log is there to read
    assert loaded(done.stderr) == [], loaded(done.stderr)
    assert is_png(tmp_path / "out" / figure)


WORKER = """
import io, pickle, sys
from rubbersheet.plot.worker import main
messages = pickle.loads(sys.stdin.buffer.read())
stdin = io.BytesIO(b"".join(pickle.dumps(m) for m in messages))
code = main(stdin, sys.stdout)
print("numba" in sys.modules, "rubbersheet.physics" in sys.modules, code)
"""


@pytest.mark.parametrize("n_vehicles, kind", [(2, "paths"), (30, "swarm")])
def test_the_worker_draws_from_plain_arrays_without_numba(tmp_path, n_vehicles, kind):
    path = tmp_path / "figure.png"
    messages = [sheet_message(), ("draw", kind, str(path), "title", 60, paths(n_vehicles))]
    done = subprocess.run([sys.executable, "-c", WORKER], input=pickle.dumps(messages), env=env(),
                          capture_output=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.decode().split() == ["ok", str(path), "False", "False", "0"]
    assert path.read_bytes()[:8] == PNG and sorted(p.name for p in tmp_path.iterdir()) == ["figure.png"]


@pytest.mark.parametrize("messages", [[], [sheet_message()], ["garbage"]], ids=["nothing", "sheet", "garbage"])
def test_the_worker_writes_nothing_at_the_end_of_its_input(tmp_path, messages):
    worker = FigureWorker.spawn()
    process = worker._process
    for m in messages:
        process.stdin.write(pickle.dumps(m) if m != "garbage" else b"not a pickle")
    process.stdin.close()
    assert process.wait(60) == 0
    assert process.stdout.read() == b""
    process.stdout.close()
    worker._done = True
    assert list(tmp_path.iterdir()) == []


def test_a_figure_that_cannot_be_written_is_one_line(tmp_path):
    (tmp_path / "file").write_text("")
    worker = FigureWorker.spawn()
    worker._send(*sheet_message())
    worker.draw("paths", tmp_path / "file" / "figure.png", "t", 60, paths())
    with pytest.raises(FigureError) as info:
        worker.result()
    assert str(info.value) == f"File exists: {tmp_path / 'file'}"
    worker.stop()


def test_a_worker_that_fails_is_reported_in_one_line_without_a_traceback(tmp_path):
    broken = tmp_path / "broken" / "matplotlib"
    broken.mkdir(parents=True)
    (broken / "__init__.py").write_text("raise ImportError('matplotlib is broken here')\n")
    done = command(["demo", "-o", "out"], tmp_path, extra_path=[tmp_path / "broken"])
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert lines == [f"error: the figure {Path('out') / 'demo.png'} was not written: cannot start the "
                     "figure worker: matplotlib is broken here"], done.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["demo.nc"]


def test_a_worker_that_cannot_start_leaves_the_figure_to_this_process(tmp_path, monkeypatch, runner):
    def no_process(*args, **kwargs):
        raise OSError("no processes here")

    monkeypatch.setattr(figures_mod.subprocess, "Popen", no_process)
    assert FigureWorker.spawn() is None
    monkeypatch.setattr(FigureWorker, "start", classmethod(lambda cls: cls.spawn()))
    result = runner.invoke(app, ["demo", "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo.nc", "demo.png"] and is_png(tmp_path / "demo.png")


def test_with_matplotlib_loaded_the_figure_is_drawn_here(two_cars, out_dir, runner):
    import matplotlib.pyplot  # noqa: F401

    assert FigureWorker.start() is None
    result = runner.invoke(app, ["simulate", str(two_cars), "-o", str(out_dir)])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out_dir.iterdir()) == ["two.nc", "two.png"]


@pytest.fixture
def sigpipe_default():
    """SIGPIPE at its default action, which ends the process (gmsh leaves it so)."""
    old = signal.signal(signal.SIGPIPE, signal.SIG_DFL) if hasattr(signal, "SIGPIPE") else None
    yield
    if old is not None:
        signal.signal(signal.SIGPIPE, old)


@pytest.mark.parametrize("delay", [0.3, 1.0, 1.8])
def test_an_interrupted_worker_leaves_no_partial_file(tmp_path, delay, sigpipe_default):
    """SIGTERM (what stop() sends) at some moment of the drawing: the figure
    is complete or absent, never half-written; and a worker gone while its
    input is still being written costs this process nothing, even with
    SIGPIPE at its default."""
    worker = FigureWorker.spawn()
    path = tmp_path / "figure.png"
    worker._send(*sheet_message(n=161))
    worker.draw("paths", path, "t", 120, paths(3, 20_000))
    time.sleep(delay)
    worker.stop()
    assert worker._process.returncode in (0, 130, -signal.SIGTERM)
    names = [p.name for p in tmp_path.iterdir()]
    assert names in ([], ["figure.png"]), names
    if names:
        assert path.read_bytes()[:8] == PNG


def test_an_error_the_interrupt_causes_counts_as_the_interrupt(monkeypatch):
    """SIGTERM can surface as another exception where it cuts short a
    library's callback (a font or file read inside matplotlib's C code): the
    worker still exits 130, without an error line."""
    import io

    from rubbersheet.plot import worker

    def serve(stdin, stdout):
        try:
            worker._interrupt(signal.SIGTERM, None)
        except KeyboardInterrupt:
            raise RuntimeError("Can not load face") from None

    monkeypatch.setattr(worker, "_serve", serve)
    monkeypatch.setattr(worker, "_INTERRUPTED", [False])
    handlers = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    out = io.StringIO()
    try:
        assert worker.main(io.BytesIO(), out) == 130
    finally:
        signal.signal(signal.SIGINT, handlers[0])
        signal.signal(signal.SIGTERM, handlers[1])
    assert out.getvalue() == ""


def children(pid):
    try:
        return Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return []


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs /proc to see the worker start")
@pytest.mark.parametrize("delay", [0.0, 0.8])
def test_ctrl_c_leaves_no_partial_file_and_no_worker(tmp_path, delay):
    """Ctrl-C (SIGINT to the command's process group, as the terminal sends
    it) once the worker runs, and ``delay`` seconds later. (Python itself
    prints a traceback for an interrupt that lands in its start or in typer's
    parsing, so only the files and the processes are checked.)"""
    process = subprocess.Popen([sys.executable, "-m", "rubbersheet", "demo", "-o", "out"], cwd=tmp_path, env=env(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    for _ in range(600):
        if children(process.pid) or process.poll() is not None:
            break
        time.sleep(0.05)
    time.sleep(delay)
    os.killpg(process.pid, signal.SIGINT)
    process.communicate(timeout=120)
    assert_group_gone(process)  # the worker, in the same group, is gone too
    out = tmp_path / "out"
    names = sorted(p.name for p in out.iterdir()) if out.exists() else []
    assert set(names) <= {"demo.nc", "demo.png"}, names
    for name in names:
        assert (out / name).stat().st_size > 10_000


@pytest.mark.parametrize("args, code", [(["simulate", "--list-presets"], 0), (["demo", "-o", "file"], 2),
                                        (["simulate", "--bogus"], 2), (["demo", "--help"], 0)])
def test_a_command_that_draws_nothing_leaves_no_worker(tmp_path, args, code):
    """The worker started before the arguments are parsed (cli.figures.prestart)
    ends with a command that does not take it."""
    (tmp_path / "file").write_text("")
    process = subprocess.Popen([sys.executable, "-m", "rubbersheet", *args], cwd=tmp_path, env=env(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == code, stderr.decode()
    assert b"Traceback" not in stderr
    assert_group_gone(process)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
