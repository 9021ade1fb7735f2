"""Compile every built-in engine up front: ``rubbersheet compile`` and
:func:`compile_engines`.

The built-in entry points (engine.builtin, spacetime.cached) compile on first
use and are cached on disk (``physics/jitcache.py``). A lab, a cluster image
or a container build may rather wait once, at a time it chooses: each target
here runs the smallest run that reaches its entry points through the front
door a user takes (:func:`rubbersheet.engine.simulate.simulate`,
:func:`rubbersheet.spacetime.geodesic.geodesic`), and says whether they
compiled or came from the cache, and how long that took.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Callable, Optional, Sequence

import numpy as np


@dataclasses.dataclass(frozen=True)
class Target:
    """A group of entry points called ``name``: its numba dispatchers
    (``dispatchers()``) and the small run (``warm_up()``) that reaches them."""

    name: str
    dispatchers: Callable[[], Sequence]
    warm_up: Callable[[], object]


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


def _vehicle_run(integrator: str, grid: bool, batch: bool):
    """A 0.5 s run of the heavy car (two lone cars for a batch) on paper-D13.9
    or on a small grid of a paraboloid, sampled at 2 Hz (the observer compiles too)."""
    from ..engine.fields import MembraneField, grid_field
    from ..engine.simulate import initial_state, simulate

    sheet, car = _sheet_and_car()
    if grid:
        axis = np.linspace(-1.0, 1.0, 21)
        gx, gy = np.meshgrid(axis, axis, indexing="ij")
        field = grid_field(axis, axis, 0.05 * (gx ** 2 + gy ** 2))
    else:
        field = MembraneField(sheet)
    starts = [initial_state(0.6, 0.0, math.pi / 2), initial_state(0.5, 1.0, 2.0)][:2 if batch else 1]
    return simulate(field, [car] * len(starts), starts, 0.5, sample_rate=2.0, coupled=not batch,
                    integrator=integrator)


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

        return [getattr(builtin, name) for name in names]
    return dispatchers


def _cached(*names):
    def dispatchers():
        from ..spacetime import cached

        return [getattr(cached, name) for name in names]
    return dispatchers


TARGETS = (
    Target("dop853_membrane", _builtin("dop853_membrane", "observe_samples"),
           lambda: _vehicle_run("dop853", False, False)),
    Target("dop853_membrane_batch", _builtin("dop853_membrane_batch"),
           lambda: _vehicle_run("dop853", False, True)),
    Target("dopri_membrane", _builtin("dopri_membrane"), lambda: _vehicle_run("dopri5", False, False)),
    Target("dopri_membrane_batch", _builtin("dopri_membrane_batch"), lambda: _vehicle_run("dopri5", False, True)),
    Target("dop853_grid", _builtin("dop853_grid"), lambda: _vehicle_run("dop853", True, False)),
    Target("dop853_grid_batch", _builtin("dop853_grid_batch"), lambda: _vehicle_run("dop853", True, True)),
    Target("dopri_grid", _builtin("dopri_grid"), lambda: _vehicle_run("dopri5", True, False)),
    Target("dopri_grid_batch", _builtin("dopri_grid_batch"), lambda: _vehicle_run("dopri5", True, True)),
    Target("schwarzschild_geodesic", _cached("schwarzschild_integrate", "schwarzschild_monitor"),
           _schwarzschild_geodesic),
    Target("vehicle_geodesic", _cached("axisymmetric_integrate", "axisymmetric_monitor"), _vehicle_geodesic),
)
"""Every built-in entry point, the one-run entry points before the batches that call them."""

TARGET_NAMES = tuple(target.name for target in TARGETS)


def _misses(dispatchers) -> int:
    return sum(sum(d.stats.cache_misses.values()) for d in dispatchers)


def compile_engines(names: Optional[Sequence[str]] = None,
                    progress: Optional[Callable[[int, int, str], None]] = None) -> list[Compiled]:
    """Compile (or load from numba's cache) the built-in entry points.

    Parameters
    ----------
    names : sequence of str, optional
        Targets of :data:`TARGET_NAMES` (default: all of them).
    progress : callable, optional
        ``progress(done, total, name)`` before each target and once at the end
        (``name`` then ``""``).

    Returns
    -------
    list of Compiled
        One entry per target, in order: its wall time (s) and whether numba
        compiled it (else it was loaded from the on-disk cache).
    """
    from ..engine import builtin

    chosen = _chosen(names)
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
    if progress is not None:
        progress(len(chosen), len(chosen), "")
    return done


def _chosen(names) -> list[Target]:
    if names is None:
        return list(TARGETS)
    unknown = [name for name in names if name not in TARGET_NAMES]
    if unknown:
        raise ValueError(f"compile: unknown target {unknown[0]!r}; allowed: {', '.join(TARGET_NAMES)}")
    return [target for target in TARGETS if target.name in names]
