"""Compile every built-in engine up front: ``rubbersheet compile`` and
:func:`compile_engines`.

The built-in entry points (engine.builtin, spacetime.cached) compile on first
use and are cached on disk (``physics/jitcache.py``). A lab, a cluster image
or a container build may rather wait once, at a time it chooses: each target
here runs the smallest run that reaches its entry points through the front
door a user takes (:func:`rubbersheet.engine.simulate.simulate`,
:func:`rubbersheet.spacetime.geodesic.geodesic`), and says whether they
compiled or came from the cache, and how long that took.

numba compiles on one core. With ``jobs`` above one the targets compile in
that many fresh processes at once, each a chain of targets (a batch after
the one-run target whose compiled code it calls or shares, which it would
otherwise compile again); numba's cache is written file by file with an
atomic rename, so the processes share it safely.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import os
import queue
import signal
import time
from typing import Callable, Optional, Sequence

import numpy as np


@dataclasses.dataclass(frozen=True)
class Target:
    """A group of entry points called ``name``: its numba dispatchers
    (``dispatchers()``), the small run (``warm_up()``) that reaches them, and
    the target to compile before it in the same process (``calls``): the grid
    batches and the membrane's runs one by one call that target's entry
    point, the membrane's lanes share its right-hand side, observer and
    Green's functions (some 10 s of compiling they would otherwise repeat)."""

    name: str
    dispatchers: Callable[[], Sequence]
    warm_up: Callable[[], object]
    calls: Optional[str] = None


@dataclasses.dataclass(frozen=True)
class Compiled:
    """What :func:`compile_engines` did for a target: ``seconds`` of wall time,
    ``compiled`` (True: numba compiled it; False: loaded from the cache)."""

    name: str
    seconds: float
    compiled: bool


def _sheet_and_car():
    from ..physics.membrane import Membrane
    from ..physics.vehicle import Vehicle

    return Membrane.preset("paper-D13.9"), Vehicle.preset("paper-heavy")


def _vehicle_run(integrator: str, grid: bool = False, cars: int = 1, coupled: bool = True,
                 lanes: Optional[bool] = None):
    """A 0.5 s run of the heavy car (``cars`` of them, 1 or 2, ``coupled`` or
    lone cars in a batch) on paper-D13.9 or on a small grid of a paraboloid,
    without samples (the observer is a target of its own: :func:`_observer_run`);
    a membrane batch in ``lanes`` or run by run
    (:func:`rubbersheet.engine.builtin.batch_for`)."""
    from ..engine import builtin
    from ..engine.simulate import initial_state, simulate

    if lanes is not None:
        with builtin.lanes_chosen(lanes):
            return _vehicle_run(integrator, grid, cars, coupled)
    field, car = _field(grid), _sheet_and_car()[1]
    starts = [initial_state(0.6, 0.0, math.pi / 2), initial_state(0.5, 1.0, 2.0)][:cars]
    return simulate(field, [car] * len(starts), starts, 0.5, sample_rate=0.0, coupled=coupled,
                    integrator=integrator)


def _observer_run(grid: bool = False):
    """The samples' observer of the membrane (or of a small grid: the target
    ``dop853_grid`` compiles it) at two states
    (:func:`rubbersheet.engine.simulate.observe_states`), nothing integrated."""
    from ..engine.simulate import observe_states

    return observe_states(_field(grid), [_sheet_and_car()[1]], [[0.6, 0.0, math.pi / 2], [0.5, 0.2, 2.0]])


def _field(grid: bool):
    """paper-D13.9's membrane, or a small grid of a paraboloid."""
    from ..engine.fields import MembraneField, grid_field

    if not grid:
        return MembraneField(_sheet_and_car()[0])
    axis = np.linspace(-1.0, 1.0, 21)
    gx, gy = np.meshgrid(axis, axis, indexing="ij")
    return grid_field(axis, axis, 0.05 * (gx ** 2 + gy ** 2))


def _schwarzschild_geodesic():
    from ..spacetime.geodesic import geodesic, timelike_velocity
    from ..spacetime.schwarzschild import schwarzschild

    metric = schwarzschild(1.0)
    position = np.array([0.0, 20.0, math.pi / 2, 0.0])
    velocity = timelike_velocity(metric, position, [0.0, 0.0, 0.2 / 20.0])
    return geodesic(metric, position, velocity, (0.0, 1.0), samples=np.linspace(0.0, 1.0, 3))


def _vehicle_geodesic():
    from ..spacetime.turning import TurningLaw
    from ..spacetime.axisymmetric import AxisymmetricSpacetime

    sheet, car = _sheet_and_car()
    spacetime = AxisymmetricSpacetime(TurningLaw.membrane(sheet, car), 0.2)
    return spacetime.vehicle_geodesic(0.6, 0.0, math.pi / 2, 0.5, sample_times=np.linspace(0.0, 0.5, 3))


def _builtin(*names):
    def dispatchers():
        from ..engine import builtin

        return [builtin.compiled(getattr(builtin, name)) for name in names]
    return dispatchers


def _cached(*names):
    def dispatchers():
        from ..spacetime import cached

        return [getattr(cached, name) for name in names]
    return dispatchers


TARGETS = (
    Target("observe_samples", _builtin("observe_samples"), _observer_run),
    Target("dop853_membrane_lone", _builtin("dop853_membrane_lone"), lambda: _vehicle_run("dop853")),
    Target("dop853_membrane", _builtin("dop853_membrane"), lambda: _vehicle_run("dop853", cars=2)),
    Target("dop853_membrane_runs", _builtin("dop853_membrane_runs"),
           lambda: _vehicle_run("dop853", cars=2, coupled=False, lanes=False), calls="dop853_membrane_lone"),
    Target("dop853_membrane_batch", _builtin("dop853_membrane_batch"),
           lambda: _vehicle_run("dop853", cars=2, coupled=False, lanes=True), calls="dop853_membrane_lone"),
    Target("dopri_membrane_lone", _builtin("dopri_membrane_lone"), lambda: _vehicle_run("dopri5")),
    Target("dopri_membrane", _builtin("dopri_membrane"), lambda: _vehicle_run("dopri5", cars=2)),
    Target("dopri_membrane_runs", _builtin("dopri_membrane_runs"),
           lambda: _vehicle_run("dopri5", cars=2, coupled=False, lanes=False), calls="dopri_membrane_lone"),
    Target("dopri_membrane_batch", _builtin("dopri_membrane_batch"),
           lambda: _vehicle_run("dopri5", cars=2, coupled=False, lanes=True), calls="dopri_membrane_lone"),
    Target("dop853_grid", _builtin("dop853_grid"),  # and the observer of a grid
           lambda: (_vehicle_run("dop853", grid=True), _observer_run(grid=True))),
    Target("dop853_grid_batch", _builtin("dop853_grid_batch"),
           lambda: _vehicle_run("dop853", grid=True, cars=2, coupled=False), calls="dop853_grid"),
    Target("dopri_grid", _builtin("dopri_grid"), lambda: _vehicle_run("dopri5", grid=True)),
    Target("dopri_grid_batch", _builtin("dopri_grid_batch"),
           lambda: _vehicle_run("dopri5", grid=True, cars=2, coupled=False), calls="dopri_grid"),
    Target("schwarzschild_geodesic", _cached("schwarzschild_integrate", "schwarzschild_monitor"),
           _schwarzschild_geodesic),
    Target("vehicle_geodesic", _cached("axisymmetric_integrate", "axisymmetric_monitor"), _vehicle_geodesic),
)
"""Every built-in entry point, the one-run entry points before the batches that call them."""

TARGET_NAMES = tuple(target.name for target in TARGETS)


def _misses(dispatchers) -> int:
    return sum(sum(d.stats.cache_misses.values()) for d in dispatchers)


def compile_engines(names: Optional[Sequence[str]] = None,
                    progress: Optional[Callable[[int, int, str], None]] = None,
                    jobs: Optional[int] = None) -> list[Compiled]:
    """Compile (or load from numba's cache) the built-in entry points.

    Parameters
    ----------
    names : sequence of str, optional
        Targets of :data:`TARGET_NAMES` (default: all of them).
    progress : callable, optional
        ``progress(done, total, name)`` as targets start (``done`` of ``total``
        finished; ``name`` the targets compiling then, comma-separated) and
        once at the end (``name`` then ``""``).
    jobs : int, optional
        Processes compiling at once (default: one per core this process may
        use), at most one per chain of targets; 1 compiles in this process.

    Returns
    -------
    list of Compiled
        One entry per target, in the order of :data:`TARGETS`: its wall time
        (s) and whether numba compiled it (else it was loaded from the cache).
    """
    chosen = _chosen(names)
    jobs = available_cores() if jobs is None else jobs
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"compile: jobs must be a whole number of at least 1, not {jobs!r}")
    chains = _chains(chosen)
    if min(jobs, len(chains)) > 1:
        done = _compile_in_processes(chains, min(jobs, len(chains)), progress)
    else:
        done = _compile_here(chosen, progress)
    if progress is not None:
        progress(len(chosen), len(chosen), "")
    return sorted(done, key=lambda entry: TARGET_NAMES.index(entry.name))


def available_cores() -> int:
    """The cores this process may run on (its affinity where the system tells it)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        return os.cpu_count() or 1


def _compile_here(chosen, progress=None) -> list[Compiled]:
    """Compile the targets ``chosen`` in this process, in order, timed."""
    from ..engine import builtin

    done = []
    with builtin.quiet():
        for k, target in enumerate(chosen):
            if progress is not None:
                progress(k, len(chosen), target.name)
            dispatchers = target.dispatchers()
            misses = _misses(dispatchers)
            start = time.perf_counter()
            target.warm_up()
            done.append(Compiled(target.name, time.perf_counter() - start, _misses(dispatchers) > misses))
    return done


def _compile_chain(names) -> list[Compiled]:
    """A worker process's task: the targets ``names`` (a chain), in order."""
    return _compile_here(_chosen(names))


def _ignore_interrupts():
    """A worker process's start: Ctrl-C reaches the parent, which ends the
    workers; a worker of its own would print a traceback."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _chains(chosen) -> list[list[Target]]:
    """The targets ``chosen`` as chains, in the order of :data:`TARGETS`: each
    target after the one it calls (when that is chosen too)."""
    chains, chain_of = [], {}
    for target in chosen:
        if target.calls in chain_of:
            chain_of[target.calls].append(target)
            chain_of[target.name] = chain_of[target.calls]
        else:
            chains.append([target])
            chain_of[target.name] = chains[-1]
    return chains


def _compile_in_processes(chains, jobs, progress) -> list[Compiled]:
    """The chains in ``jobs`` fresh processes (spawned: no numba state is
    shared), the longest first; a new chain starts as one finishes. An
    interrupt or a failure ends the processes at once."""
    total = sum(map(len, chains))
    waiting = sorted(chains, key=len, reverse=True)
    finished = queue.Queue()
    running, done = {}, []
    pool = multiprocessing.get_context("spawn").Pool(jobs, _ignore_interrupts)
    try:
        while waiting or running:
            while waiting and len(running) < jobs:
                names = tuple(target.name for target in waiting.pop(0))
                running[names] = pool.apply_async(_compile_chain, (names,), callback=finished.put,
                                                  error_callback=finished.put)
                if progress is not None:
                    progress(len(done), total, ", ".join(name for chain in running for name in chain))
            result = finished.get()
            if isinstance(result, BaseException):
                raise result
            done += result
            running.pop(tuple(entry.name for entry in result))
    finally:
        pool.terminate()
        pool.join()
    return done


def compile_in_background(names: Sequence[str]):
    """Start compiling the targets ``names`` (in the order of
    :data:`TARGETS`) in a fresh spawned process, and return it (``join()``
    waits for it; it ignores Ctrl-C, which reaches this process, and ends
    with it)."""
    _chosen(names)  # unknown names refused here, not in the process
    process = multiprocessing.get_context("spawn").Process(target=_compile_chain_ignoring_interrupts,
                                                           args=(tuple(names),), daemon=True)
    process.start()
    return process


def _compile_chain_ignoring_interrupts(names) -> None:
    _ignore_interrupts()
    _compile_chain(names)


def observer_in_background():
    """The first run with samples on a machine compiles two things one after
    the other, its integrator and the samples' observer (about 40 s and 10 s of
    a first ``rubbersheet demo`` on 2 cores). Where there is a second core and
    neither numba's cache nor this process holds the observer, compile it in
    another process meanwhile (:func:`compile_in_background`), registered with
    :func:`rubbersheet.engine.builtin.compiling_elsewhere` so that the run
    waits for it and loads it; returns that process, or None."""
    from ..engine import builtin

    if available_cores() < 2 or builtin.compiled_or_cached(builtin.observe_samples):
        return None
    process = compile_in_background(["observe_samples"])
    builtin.compiling_elsewhere(builtin.observe_samples, process)
    builtin.announce("compiling the samples' observer (observe_samples) in another process, meanwhile")
    return process


def _chosen(names) -> list[Target]:
    if names is None:
        return list(TARGETS)
    unknown = [name for name in names if name not in TARGET_NAMES]
    if unknown:
        raise ValueError(f"compile: unknown target {unknown[0]!r}; allowed: {', '.join(TARGET_NAMES)}")
    return [target for target in TARGETS if target.name in names]
