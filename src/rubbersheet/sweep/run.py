"""Running a sweep: chunks, local batches or Dask, the journal, the NetCDF file.

Chunks
    The points ``0 .. size-1`` (C order over the axes) are cut into contiguous
    chunks of ``chunk_size`` points (:func:`default_chunk_size`: a few seconds
    of one core's work); on resume, the points no journal record holds are cut
    the same way. Chunk boundaries never change a result: every run is
    computed alone (the batch engine gives each run exactly what a lone run
    gives, whatever the batch or the thread count), so the output is bit
    identical however the sweep is split, resumed or distributed (on one
    platform: the same compiled code).
Local
    One chunk at a time in this process; inside a chunk the runs that share a
    membrane, run options and speed law go to the
    engine as one batch (:func:`rubbersheet.engine.spec.run`, with the
    point's options uncoupled: :func:`lone_options`), which runs them on all cores, handing runs to
    whichever thread is free. Coupled multi-vehicle points are one engine
    call each.
Dask
    ``scheduler="tcp://HOST:PORT"`` (an existing cluster), ``"local:N"`` (a
    :class:`distributed.LocalCluster` of N one-thread worker processes on
    loopback) or a :class:`distributed.Client`. Each chunk is one task;
    results are journaled as they finish. Within a worker process tasks take
    turns on the engine, each using as many numba threads as the worker has
    threads.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import re
import threading
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import xarray as xr

from .. import __version__
from ..analysis.orbits import final_outcomes
from ..engine.spec import RunOptions, RunSpec, run as run_spec, run_ensemble as run_spec_ensemble
from ..io.files import atomic_path
from ..io.scenario import ScenarioError
from ..io.trajectory import CITATION
from . import measures
from .journal import Journal, journal_path, read_journal
from .spec import Sweep, SweepError, check_size

#: Target single-core seconds of work per chunk.
CHUNK_SECONDS = 2.0
#: Seconds to wait for a Dask scheduler to answer.
CONNECT_TIMEOUT = 3.0
#: Single-core seconds per vehicle-second of a lone run (rtol 1e-9; measured).
_COST_PER_VEHICLE_SECOND = 1.5e-5
_COST_PER_SAMPLE = 4e-6

_ENGINE_LOCK = threading.Lock()


@dataclasses.dataclass
class SweepResult:
    """What :func:`run_sweep` did. ``invalid``: up to 20 ``(point, message)``
    of points whose scenario was not allowed (outcome ``invalid``)."""

    dataset: xr.Dataset
    path: Path | None
    n_points: int
    n_computed: int
    n_resumed: int
    seconds: float
    n_invalid: int
    invalid: list

    @property
    def runs_per_second(self) -> float:
        return self.n_computed / self.seconds if self.seconds > 0 else math.nan


@dataclasses.dataclass
class ChunkResult:
    start: int
    stop: int
    arrays: dict
    invalid: list


# ---------------------------------------------------------------- chunks


def estimated_run_seconds(sweep: Sweep) -> float:
    """Rough single-core cost of one point (s), from the base scenario."""
    scenario = sweep.base_scenario
    n = len(scenario.vehicles)
    work = scenario.duration * (n * n if scenario.coupled else n) * _COST_PER_VEHICLE_SECOND
    if n > 1:
        work += scenario.duration * scenario.sample_rate * n * _COST_PER_SAMPLE
    return work


def default_chunk_size(sweep: Sweep, workers: int = 1) -> int:
    """Points per chunk: about :data:`CHUNK_SECONDS` of one core's work, and
    at least four chunks per worker where the sweep has enough points."""
    by_cost = max(1, int(CHUNK_SECONDS / max(estimated_run_seconds(sweep), 1e-9)))
    by_spread = max(1, math.ceil(sweep.size / (4 * max(1, workers))))
    return min(by_cost, by_spread, 20_000)


def chunk_ranges(size: int, chunk_size: int, done=()) -> list[tuple[int, int]]:
    """Contiguous ``(start, stop)`` chunks covering the points not in ``done``
    (a list of ranges), each at most ``chunk_size`` long."""
    if chunk_size < 1:
        raise SweepError(f"chunk_size = {chunk_size!r} is not allowed: must be >= 1")
    covered = np.zeros(size, dtype=bool)
    for start, stop in done:
        covered[start:stop] = True
    chunks = []
    todo = np.flatnonzero(~covered)
    if todo.size == 0:
        return chunks
    breaks = np.flatnonzero(np.diff(todo) > 1)
    starts = np.concatenate([[todo[0]], todo[breaks + 1]])
    stops = np.concatenate([todo[breaks] + 1, [todo[-1] + 1]])
    for a, b in zip(starts.tolist(), stops.tolist()):
        chunks.extend((s, min(s + chunk_size, b)) for s in range(a, b, chunk_size))
    return chunks


# ---------------------------------------------------------------- one chunk


def compute_chunk(sweep: Sweep, start: int, stop: int) -> ChunkResult:
    """Run points ``start <= p < stop`` and measure them (arrays with a
    leading axis of ``stop - start``). Every run goes through the engine's
    front door (engine.spec.run) with its point's RunOptions."""
    ensemble = is_ensemble(sweep)
    out = measures.empty_results(stop - start, len(sweep.vehicle_names), len(sweep.separation_times), ensemble)
    invalid = []
    lone = defaultdict(list)       # (membrane, RunOptions, speed kernel) -> [(row, vehicle index, setup)]
    pending = {}                   # row -> (scenario, {vehicle index: (states, final, t_end)})
    coupled = []
    templates = {}
    for row, point in enumerate(range(start, stop)):
        try:
            scenario = sweep.scenario(point, templates)
        except ScenarioError as exc:
            invalid.append((point, str(exc)))
            continue
        if ensemble:
            _noisy_point(out, row, scenario)
        elif len(scenario.vehicles) > 1 and scenario.coupled:
            coupled.append((row, scenario))
        else:
            if len(scenario.vehicles) > 1:
                pending[row] = (scenario, {})
            options = lone_options(scenario)
            for k, setup in enumerate(scenario.vehicles):
                lone[scenario.membrane, options, setup.speed.kernel].append((row, k, setup))
    _run_lone(out, lone, pending)
    for row, (scenario, parts) in pending.items():
        _measure_pairs(out, row, sweep, scenario, parts)
    for row, scenario in coupled:
        _coupled_point(out, row, sweep, scenario)
    return ChunkResult(start, stop, out, invalid)


def lone_options(scenario) -> RunOptions:
    """The options each vehicle of an uncoupled (or one-vehicle) point runs
    with, alone in a batch of such runs: the point's own, uncoupled, with no
    contact to stop it, and samples only where pairs of vehicles are measured."""
    several = len(scenario.vehicles) > 1
    return dataclasses.replace(scenario.run, coupled=False, sample_rate=scenario.sample_rate if several else 0.0,
                               stop_on=tuple(sorted(set(scenario.stop_on) - {"contact"})))


def _run_lone(out: dict, lone: dict, pending: dict) -> None:
    """One engine batch per (membrane, options, speed law) of lone runs."""
    for (membrane, options, _), rows in lone.items():
        setups = tuple(setup for _, _, setup in rows)
        with _dynamic_schedule():
            run = run_spec(RunSpec(membrane, setups, options))
        outcomes = final_outcomes(run.outcome, run.t_end)
        for m, (row, k, setup) in enumerate(rows):
            measures.fill_vehicle(out, row, k, run, m, setup.r0, outcomes)
            if row in pending:
                pending[row][1][k] = (run.times, run.states[:, m, :2], run.final[m, :2], run.t_end[m])


def _measure_pairs(out: dict, row: int, sweep: Sweep, scenario, parts: dict) -> None:
    """The pair measures of an uncoupled point from its vehicles' lone runs."""
    n_vehicles = len(sweep.vehicle_names)
    times = parts[0][0]
    positions = np.stack([parts[k][1] for k in range(n_vehicles)], axis=1)
    finals = np.array([parts[k][2] for k in range(n_vehicles)])
    t_end = np.array([parts[k][3] for k in range(n_vehicles)])
    measures.fill_pairs(out, row, times, scenario.sample_rate, positions, finals, t_end,
                        [v.vehicle.radius for v in scenario.vehicles], sweep.pairs, sweep.separation_times,
                        math.nan)


def _coupled_point(out: dict, row: int, sweep: Sweep, scenario) -> None:
    """A coupled point: one engine call, its vehicles' and pairs' measures."""
    setups = scenario.vehicles
    run = run_spec(scenario.spec)
    outcomes = final_outcomes(run.outcome, run.t_end)
    for k, setup in enumerate(setups):
        measures.fill_vehicle(out, row, k, run, k, setup.r0, outcomes)
    touches = [float(c[0]) for c in getattr(run, "contacts", None) or ()]
    contact = min(touches) if touches else float(run.t_end[0]) if "contact" in run.outcome else math.nan
    measures.fill_pairs(out, row, run.times, scenario.sample_rate, run.states[:, :, :2],
                        run.final[:, :2], run.t_end, [s.vehicle.radius for s in setups], sweep.pairs,
                        sweep.separation_times, contact)


def is_ensemble(sweep: Sweep) -> bool:
    """Whether the sweep's points are ensembles of noisy trials: a noisy base,
    or an axis over a noise key or the number of trials (a seed alone adds no noise)."""
    return sweep.base_scenario.noisy or any("noise" in axis.path or axis.key == "run.trials" for axis in sweep.axes)


def _noisy_point(out: dict, row: int, scenario) -> None:
    """A noisy point's trials (engine.noise; each trial's numbers come from
    (seed, trial) alone, so chunks, resumes and Dask give the same values):
    per-vehicle means and spreads over the trials (measures.fill_ensemble)."""
    from ..analysis.ensemble import NOISY_APSIS_TOLERANCE
    from ..analysis.orbits import clean_apsides

    setups = scenario.vehicles
    unsampled = dataclasses.replace(scenario.run, sample_rate=0.0)
    e = run_spec_ensemble(dataclasses.replace(scenario.spec, options=unsampled))
    e.run.apsides = [clean_apsides(a, NOISY_APSIS_TOLERANCE) for a in e.run.apsides]
    for k, setup in enumerate(setups):
        measures.fill_ensemble(out, row, k, e.run, np.flatnonzero(e.vehicle == k), setup.r0)


@contextlib.contextmanager
def _dynamic_schedule(runs_per_grab: int = 8):
    """numba prange hands out runs in grabs of ``runs_per_grab`` to whichever
    thread is free (its default splits a batch into one fixed share per
    thread, so a thread that draws the expensive runs, or loses its core to
    another process, holds up the batch). Thread-local; results unchanged."""
    import numba

    previous = numba.get_parallel_chunksize()
    numba.set_parallel_chunksize(runs_per_grab)
    try:
        yield
    finally:
        numba.set_parallel_chunksize(previous)


def _dask_chunk(sweep: Sweep, start: int, stop: int, lanes=None) -> ChunkResult:
    """A chunk on a Dask worker: one engine call at a time per process, with
    as many numba threads as the worker has threads; ``lanes`` as
    :func:`rubbersheet.engine.builtin.lanes_chosen`."""
    import numba

    from ..engine import builtin

    try:
        from distributed import get_worker

        threads = get_worker().state.nthreads
    except (ImportError, ValueError):
        threads = numba.config.NUMBA_NUM_THREADS
    with _ENGINE_LOCK:
        previous = numba.get_num_threads()
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
        try:
            with builtin.lanes_chosen(lanes):
                return compute_chunk(sweep, start, stop)
        finally:
            numba.set_num_threads(previous)


# ---------------------------------------------------------------- schedulers


_ADDRESS = re.compile(r"^[a-z][a-z0-9+.-]*://\S+$")


@contextlib.contextmanager
def connect(scheduler, timeout: float = CONNECT_TIMEOUT):
    """A :class:`distributed.Client` for ``scheduler`` (None: yields None).

    ``"local:N"`` starts a LocalCluster of N single-thread worker processes
    on 127.0.0.1; an address such as ``tcp://HOST:PORT`` connects to a
    running scheduler within ``timeout`` seconds or raises SweepError.
    """
    if scheduler is None:
        yield None
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - dask[distributed] is a dependency
        raise SweepError("--scheduler needs dask[distributed]: pip install 'dask[distributed]'") from None
    if isinstance(scheduler, Client):
        yield scheduler
        return
    text = str(scheduler)
    match = re.fullmatch(r"local:(\d+)", text)
    if match:
        n = int(match.group(1))
        if not 1 <= n <= 1024:
            raise SweepError(f"--scheduler = {text!r} is not allowed: local:N needs 1 <= N <= 1024")
        try:
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
        except Exception as exc:
            raise SweepError(f"--scheduler = {text!r}: cannot start a LocalCluster ({type(exc).__name__}: "
                             f"{exc}); nothing was written") from None
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
            cluster.close()
        return
    if not _ADDRESS.match(text):
        raise SweepError(f"--scheduler = {text!r} is not allowed: give a scheduler address "
                         "(tcp://HOST:PORT) or local:N")
    try:
        client = Client(text, timeout=f"{timeout}s")
    except Exception as exc:  # OSError, TimeoutError, or garbage from a non-Dask server
        raise SweepError(f"--scheduler = {text!r}: cannot reach the Dask scheduler within "
                         f"{timeout:g} s ({type(exc).__name__}: {exc}); nothing was written") from None
    try:
        yield client
    finally:
        client.close()


def _workers(client) -> int:
    if client is None:
        return 1
    return max(1, sum(client.nthreads().values()))


def _lanes_for(n_points: int):
    """True for a sweep of at least ``engine.builtin.LANES_FROM_RUNS`` points
    to compute: its batches of lone cars then run in lanes, compiled first if
    need be, in every chunk (a chunk alone is too small to choose them); else
    None, each batch's own choice (:func:`rubbersheet.engine.builtin.batch_for`)."""
    from ..engine.builtin import LANES_FROM_RUNS

    return True if n_points >= LANES_FROM_RUNS else None


def _local_results(sweep, chunks, lanes):
    from ..engine import builtin

    with builtin.lanes_chosen(lanes):
        for start, stop in chunks:
            yield compute_chunk(sweep, start, stop)


def _dask_results(client, sweep, chunks, lanes):
    from distributed import as_completed

    shared = client.scatter(sweep, broadcast=True)
    futures = [client.submit(_dask_chunk, shared, start, stop, lanes, pure=False,
                             key=f"rubbersheet-sweep-{sweep.digest[:12]}-{start}-{stop}")
               for start, stop in chunks]
    try:
        for future, result in as_completed(futures, with_results=True):
            future.release()
            yield result
    finally:
        client.cancel(futures)


# ---------------------------------------------------------------- progress


def format_rate(runs_per_second: float) -> str:
    """A rate to about three significant figures: 1,234, 56.7, 0.885."""
    if not math.isfinite(runs_per_second):
        return "--"
    if runs_per_second >= 100:
        return f"{runs_per_second:,.0f}"
    return f"{runs_per_second:.3g}" if runs_per_second >= 1e-3 else f"{runs_per_second:.1e}"


class _Progress:
    """A rich progress bar on stderr: runs done, runs per second, time left.

    The rate is the runs computed in this session over the time since it
    began (rich's own estimate spans only the first to the last update, which
    for a few chunks finished close together is far too high)."""

    def __init__(self, enabled, total: int, done: int, description: str):
        self.bar = None
        if not enabled:
            return
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, ProgressColumn, TextColumn
        from rich.text import Text

        began = time.perf_counter()

        def rate(task):
            elapsed = time.perf_counter() - began
            computed = task.completed - done
            return computed / elapsed if computed > 0 and elapsed > 0 else math.nan

        class RateColumn(ProgressColumn):
            def render(self, task):
                return Text(f"{format_rate(rate(task))} runs/s", style="progress.data.speed")

        class ClockColumn(ProgressColumn):
            def render(self, task):
                elapsed = time.perf_counter() - began
                speed = rate(task)
                left = (task.total - task.completed) / speed if math.isfinite(speed) else math.nan
                return Text(f"{_clock(elapsed)} elapsed · {_clock(left)} left", style="progress.elapsed")

        console = enabled if not isinstance(enabled, bool) else Console(stderr=True)
        self.bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(bar_width=30),
                            MofNCompleteColumn(), TextColumn("runs ·"), RateColumn(), TextColumn("·"),
                            ClockColumn(), console=console)
        self.task = self.bar.add_task(description, total=total, completed=done)
        self.bar.start()

    def advance(self, n: int):
        if self.bar is not None:
            self.bar.advance(self.task, n)

    def close(self):
        if self.bar is not None:
            self.bar.stop()


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "-:--:--"
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


# ---------------------------------------------------------------- the dataset


def layout_of(sweep: Sweep) -> dict:
    """Journal layout: variable -> [dtype, trailing shape]."""
    empty = measures.empty_results(0, len(sweep.vehicle_names), len(sweep.separation_times),
                                   is_ensemble(sweep))
    return {name: [a.dtype.newbyteorder("<").str, list(a.shape[1:])] for name, a in empty.items()}


def assemble(sweep: Sweep, arrays: dict) -> xr.Dataset:
    """The sweep's Dataset from per-point arrays (leading axis: all points)."""
    dims = tuple(axis.key for axis in sweep.axes)
    coords = {axis.key: (axis.key, np.array(axis.values), {"units": axis.units} if axis.units else {})
              for axis in sweep.axes}
    coords["vehicle"] = ("vehicle", list(sweep.vehicle_names))
    if len(sweep.vehicle_names) > 1:
        coords["pair"] = ("pair", list(sweep.pair_names))
    if sweep.separation_times:
        coords["separation_time"] = ("separation_time", np.array(sweep.separation_times), {"units": "s"})
    trailing = {"vehicle": ("vehicle",), "run": (), "pair": ("pair",), "pair-time": ("pair", "separation_time")}
    data = {}
    for name, values in arrays.items():
        dtype, per, units, long_name = measures.VARIABLES[name]
        values = values.reshape(*sweep.shape, *values.shape[1:])
        attrs = {"long_name": long_name, **({"units": units} if units else {})}
        if name == "outcome":
            values = np.array(measures.OUTCOMES)[values]
        data[name] = (dims + trailing[per], values, attrs)
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(
        title=sweep.title or f"sweep {sweep.source}", rubbersheet_version=__version__,
        base_scenario=sweep.base_text, base_source=sweep.base_source,
        axes=json.dumps([[axis.key, list(axis.values)] for axis in sweep.axes]),
        separation_times=json.dumps(list(sweep.separation_times)),
        sweep=sweep.canonical, sweep_digest=sweep.digest, sweep_source=sweep.source,
        sweep_text=sweep.text, citation=CITATION)
    return ds


def write_dataset(ds: xr.Dataset, path) -> Path:
    """Write the NetCDF file atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="netcdf4")
    return path


def read_dataset(path) -> xr.Dataset:
    with xr.open_dataset(path, engine="netcdf4") as ds:
        return ds.load()


# ---------------------------------------------------------------- the sweep


def _finished_sweep(output: Path) -> xr.Dataset:
    """The sweep NetCDF at ``output``; SweepError if the file is anything else
    (a user's file is never replaced)."""
    try:
        finished = read_dataset(output)
    except (OSError, ValueError):
        finished = None
    if finished is None or "sweep_digest" not in finished.attrs:
        raise SweepError(f"{output} exists and is not the output of a rubbersheet sweep: refusing to "
                         "replace it; choose another output or move it away")
    return finished


def run_sweep(sweep: Sweep, output, *, scheduler=None, resume: bool = False, yes: bool = False,
              chunk_size: int | None = None, progress=False) -> SweepResult:
    """Run every point of ``sweep`` and write ``output`` (NetCDF) atomically.

    Parameters
    ----------
    output : path
        The NetCDF file; its journal is ``output + ".journal"`` while the sweep runs.
    scheduler : None, ``"local:N"``, ``"tcp://HOST:PORT"`` or a distributed.Client
        None: this process, all cores.
    resume : bool
        Finish the sweep of an existing journal (refused if the journal
        belongs to another sweep). Without it an existing journal is an error.
        With no journal, a finished output of this sweep is returned as it
        is, one of another sweep is refused, and with neither the sweep
        starts. An existing output that is not a sweep's is never replaced.
    yes : bool
        Allow more than :data:`rubbersheet.sweep.spec.MAX_RUNS` runs.
    chunk_size : int, optional
        Points per chunk (default :func:`default_chunk_size`); never changes the results.
    progress : bool or rich Console
        Show a progress bar (on stderr, or on the given console).
    """
    check_size(sweep, yes)
    if chunk_size is not None and (not isinstance(chunk_size, int) or chunk_size < 1):
        raise SweepError(f"--chunk-size = {chunk_size!r} is not allowed: must be a whole number >= 1")
    output = Path(output)
    jpath = journal_path(output)
    finished = _existing_output(sweep, output, jpath, resume)
    if finished is not None:
        return finished
    with connect(scheduler) as client:   # before anything is written: an unreachable scheduler writes nothing
        output.parent.mkdir(parents=True, exist_ok=True)
        if resume and jpath.exists():
            journal, records = Journal.resume(jpath, sweep, layout_of(sweep))
        else:
            journal, records = Journal.create(jpath, sweep, layout_of(sweep)), []
        with journal:
            collected = _Collected(sweep, jpath)
            for start, stop, values, bad in records:
                if not collected.filled[start:stop].any():
                    collected.take(start, stop, values, bad)
            n_resumed = int(collected.filled.sum())
            size = chunk_size or default_chunk_size(sweep, _workers(client))
            chunks = chunk_ranges(sweep.size, size, [(r[0], r[1]) for r in records])
            bar = _Progress(progress, sweep.size, n_resumed, Path(sweep.source).name)
            began = time.perf_counter()
            lanes = _lanes_for(sweep.size - n_resumed)
            try:
                results = (_local_results(sweep, chunks, lanes) if client is None
                           else _dask_results(client, sweep, chunks, lanes))
                for chunk in results:
                    journal.append(chunk.start, chunk.stop, chunk.arrays, chunk.invalid)
                    collected.take(chunk.start, chunk.stop, chunk.arrays, chunk.invalid)
                    bar.advance(chunk.stop - chunk.start)
            finally:
                bar.close()
            seconds = time.perf_counter() - began
            if not collected.filled.all():
                raise SweepError(f"{jpath}: {int((~collected.filled).sum())} points are missing after the sweep")
            ds = assemble(sweep, collected.arrays)
            write_dataset(ds, output)
            journal.remove()
    return SweepResult(ds, output, sweep.size, sweep.size - n_resumed, n_resumed, seconds, collected.n_invalid,
                       collected.invalid)


def _existing_output(sweep: Sweep, output: Path, jpath: Path, resume: bool):
    """What is already there: an unfinished journal without ``resume`` is an
    error; with ``resume`` and no journal, a finished output of this sweep is
    the result (returned), one of another sweep an error; else None."""
    if jpath.exists() and not resume:
        header, records, _ = read_journal(jpath)
        done = sum(r[1] - r[0] for r in records)
        raise SweepError(f"{jpath} exists (an unfinished sweep, {done:,} of {header.get('n_points')} runs "
                         "done): pass --resume to finish it, or delete it to start again")
    if jpath.exists() or not output.exists():
        return None
    finished = _finished_sweep(output)
    if resume and finished.attrs.get("sweep_digest") != sweep.digest:
        raise SweepError(f"--resume: there is no journal {jpath.name} to finish, and {output} holds "
                         f"another sweep (content hash {str(finished.attrs.get('sweep_digest'))[:12]}; "
                         f"{sweep.source} has {sweep.digest[:12]}): the journal does not match, refusing; "
                         "run without --resume to replace it, or choose another output")
    if not resume:
        return None
    return SweepResult(finished, output, sweep.size, 0, sweep.size, 0.0,
                       int((finished.outcome == "invalid").any("vehicle").sum()), [])


class _Collected:
    """The sweep's arrays as chunks arrive (from the journal or the runs),
    each point once; the first 20 invalid points and their count."""

    def __init__(self, sweep: Sweep, jpath: Path):
        self.arrays = measures.empty_results(sweep.size, len(sweep.vehicle_names), len(sweep.separation_times),
                                             is_ensemble(sweep))
        self.filled = np.zeros(sweep.size, dtype=bool)
        self.invalid, self.n_invalid, self.jpath = [], 0, jpath

    def take(self, start: int, stop: int, values: dict, bad: list) -> None:
        if self.filled[start:stop].any():
            raise SweepError(f"{self.jpath}: points {start}..{stop - 1} arrived twice")
        for name in self.arrays:
            self.arrays[name][start:stop] = values[name]
        self.filled[start:stop] = True
        self.n_invalid += len(bad)
        self.invalid.extend(bad[:max(0, 20 - len(self.invalid))])
