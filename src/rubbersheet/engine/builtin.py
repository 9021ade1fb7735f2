"""The built-in systems, compiled once per machine and cached on disk.

numba cannot cache a function that receives a compiled function as a value,
so the generic integrators (:mod:`.dopri`, :mod:`.dop853`), which take the
right-hand side as an argument, compile again in every process for a
user-supplied kernel. For the built-in fields and speed laws this module
names the right-hand sides at module level: one per field kind,
:func:`membrane_rhs` (disc or annulus, any slope model: all in the ``sheet``
array) and :func:`grid_rhs` (a tuple of arrays); each branches on the speed
law by its *kind*, the index in :data:`rubbersheet.physics.speed.BUILTIN_LAWS`,
passed as ``shared[4]``.

The one-run entry points below (one per integrator and field kind, in
``ENTRY_POINTS``; :func:`observe_samples`) pass them to the integrator as
:class:`rubbersheet.engine.kernels.Ref` (``MEMBRANE_RHS`` ...), so they
contain the integrator's step loop with direct calls of the right-hand side
(compiled once and called: a copy in every stage doubled the compile time)
and of its cold pieces (:mod:`.dopri`, ``_COLD``), and numba caches them
(``cache=True``; kept fresh by :mod:`rubbersheet.physics.jitcache`).
The grid's batch entry points are each an
:class:`rubbersheet.engine.threads.Batch`: its compiled share
(``*_share``, ``nogil=True``) over shares of the runs on threads; a
share calls the one-run entry point for each run
(:func:`rubbersheet.engine.dopri.runs_loop`), so it compiles none of the
integrator again. On the membrane both integrators run in lanes, in a
``prange`` (:mod:`.lanes`, through three closures per method made here for
the membrane's right-hand sides; their code is cached inside the batch entry
point, which is a module-level function: a closure's own cache entry, keyed
by its closure variables, would not be found by another process), once the
lanes are compiled; until then the runs go one by one, as on the grid
(``*_membrane_runs``, :func:`batch_for`).

``shared = (field data, bounds, groups, n_groups, speed kind)``: the layout of
engine.simulate with the kind appended. A new field kind is a type of field
data, its ``*_rhs`` and four entry points here, and one branch in
:func:`field_height`; a new
built-in speed law is one entry in ``BUILTIN_LAWS``.
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
import warnings

import numba as nb
from numba.core.errors import NumbaIRAssumptionWarning
from numba.extending import overload

from ..physics import greens, jitcache
from ..physics.speed import BUILT_IN, READS_TILT, builtin_speed, constant_speed
from . import dop853, dopri, lanes, threads
from .kernels import Ref
from .dynamics import (_speed_params, driven_speed, heading_rates, lane_system_events, lone_system_events,
                       rates_at_speed, sensed_tilt, system_events)
from .fields import grid_height, grid_slope, lone_membrane_slope, membrane_height, membrane_slope
from .layout import BIAS, MASS, MOTOR, NP, RADIUS, TURNING
from .sincos import REDUCTION_LIMIT, reduced_sincos

FIELD_SLOPES = (membrane_slope, grid_slope)
"""The slope kernels of the built-in fields (those with entry points here)."""

SPEED_KIND = 4  # index of the speed law's kind in shared
CONSTANT_KIND = BUILT_IN.index(constant_speed)

# membrane_rhs inlines the speed-law dispatch twice (lone and coupled branch);
# numba's internal check then names a renamed variable, harmlessly
warnings.filterwarnings("ignore", message=r"variable '_dispatch__locals__impl", category=NumbaIRAssumptionWarning)


def field_height(t, i, y, run, data):
    """(z, dz/dx, dz/dy) of vehicle i on the built-in field whose data this is."""


@overload(field_height, inline="always")
def _field_height(t, i, y, run, data):
    kernel = membrane_height if isinstance(data, nb.types.Array) else grid_height

    def impl(t, i, y, run, data):
        return kernel(t, i, y, run, data)
    return impl


@nb.njit(inline="always")
def rates(slope, t, y, shared, run, dydt):
    """The right-hand side of engine.dynamics.make_rhs for a field's slope
    kernel and the built-in speed law of kind ``shared[4]`` (eqs. eomGen1/2
    with S1, docs/dynamics.md); the speed law reads the tilt only if it needs it."""
    data, kind = shared[0], shared[SPEED_KIND]
    reads_tilt = READS_TILT[kind]
    for i in range(y.shape[0] // 3):
        zx, zy = slope(t, i, y, run, data)
        tilt = sensed_tilt(zx, zy, y[3 * i + 2], run, NP * i) if reads_tilt else 0.0
        v = builtin_speed(kind, t, tilt, _speed_params(run, NP * i))
        rates_at_speed(i, v, zx, zy, y, run, dydt)


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def coupled_membrane_rhs(t, y, shared, run, dydt):
    """:func:`rates` on the membrane for two or more coupled vehicles (the
    pair sum). It allocates nothing, so it runs without numba's reference
    counting of its arrays (``_nrt=False``: 64 -> 24 ns a call)."""
    rates(membrane_slope, t, y, shared, run, dydt)


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def lone_membrane_rhs(t, y, shared, run, dydt):
    """:func:`rates` on the membrane for a lone vehicle, with the small
    kernel :func:`lone_membrane_slope` (the same values as the pair sum).
    Compiled once and called by the entry points (inlined into every stage it
    made their first compilation about twice as long, docs/performance.md);
    it allocates nothing, hence ``_nrt=False`` as
    :func:`coupled_membrane_rhs`."""
    rates(lone_membrane_slope, t, y, shared, run, dydt)


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def membrane_rhs(t, y, shared, run, dydt):
    """:func:`lone_membrane_rhs` for one vehicle, :func:`coupled_membrane_rhs` for more."""
    if y.shape[0] == 3:
        lone_membrane_rhs(t, y, shared, run, dydt)
    else:
        coupled_membrane_rhs(t, y, shared, run, dydt)


@nb.njit(cache=True, error_model="numpy", inline="always")
def membrane_lane_rhs(t, y, shared, params, columns, dydt, scratch):
    """:func:`membrane_rhs` of lone vehicles, one per lane (engine.lanes): the
    same arithmetic, in three loops over the lanes. The slopes and the rates
    vectorise (on a disc, :func:`rubbersheet.physics.greens.disc_slope`; the
    heading's sine and cosine without a call, engine.sincos); the speed law,
    which may call atan, runs lane by lane between them."""
    sheet, kind = shared[0], shared[SPEED_KIND]
    nl = y.shape[1]
    if int(sheet[greens.N_TERMS]) == 0:
        inv_radius, inv_two_lam = sheet[greens.INV_RADIUS], sheet[greens.INV_TWO_LAM]
        c_log, weight, dent = sheet[greens.C_LOG], sheet[greens.SELF_WEIGHT], sheet[greens.DENT_PER_MASS]
        for l in range(nl):
            scratch[0, l], scratch[1, l] = greens.disc_slope(y[0, l], y[1, l], columns[MASS, l], inv_radius,
                                                             inv_two_lam, c_log, weight, dent)
    else:
        for l in range(nl):
            scratch[0, l], scratch[1, l] = greens.lone_slope(y[0, l], y[1, l], columns[MASS, l],
                                                             columns[RADIUS, l], sheet)
    if kind == CONSTANT_KIND:  # a law of the heading's tilt calls atan: lane by lane
        for l in range(nl):
            scratch[2, l] = builtin_speed(CONSTANT_KIND, t[l], 0.0, _speed_params(params, NP * l))
    else:
        reads_tilt = READS_TILT[kind]
        for l in range(nl):
            tilt = sensed_tilt(scratch[0, l], scratch[1, l], y[2, l], params, NP * l) if reads_tilt else 0.0
            scratch[2, l] = builtin_speed(kind, t[l], tilt, _speed_params(params, NP * l))
    for l in range(nl):
        s, c = reduced_sincos(y[2, l])
        dydt[0, l], dydt[1, l], dydt[2, l] = heading_rates(scratch[2, l], scratch[0, l], scratch[1, l], s, c,
                                                           columns[TURNING, l], columns[BIAS, l],
                                                           columns[MOTOR, l])
    beyond = False
    for l in range(nl):
        beyond |= abs(y[2, l]) > REDUCTION_LIMIT
    for l in range(nl if beyond else 0):
        if abs(y[2, l]) > REDUCTION_LIMIT:  # beyond the branch-free reduction: as sincos does
            s, c = math.sin(y[2, l]), math.cos(y[2, l])
            dydt[0, l], dydt[1, l], dydt[2, l] = heading_rates(scratch[2, l], scratch[0, l], scratch[1, l], s,
                                                               c, columns[TURNING, l], columns[BIAS, l],
                                                               columns[MOTOR, l])


@nb.njit(cache=True, error_model="numpy")
def grid_rhs(t, y, shared, run, dydt):
    """:func:`rates` on a grid field."""
    rates(grid_slope, t, y, shared, run, dydt)


@nb.njit(cache=True)
def observe(t, y, shared, run, out):
    """Height, speed (the motor's, under its load) and tilt of every vehicle
    (engine.dynamics.make_observer)."""
    data, kind = shared[0], shared[SPEED_KIND]
    for i in range(y.shape[0] // 3):
        z, zx, zy = field_height(t, i, y, run, data)
        tilt = sensed_tilt(zx, zy, y[3 * i + 2], run, NP * i)
        out[i, 0] = z
        out[i, 1] = driven_speed(builtin_speed(kind, t, tilt, _speed_params(run, NP * i)), zx, zy, y[3 * i + 2],
                                 run[NP * i + MOTOR])
        out[i, 2] = tilt


@nb.njit(cache=True)
def observe_samples(times, states, shared, run, out):
    """:func:`observe` at each sample ``states[k]`` (flat system state) whose
    first component is finite, into ``out[k]`` (N, 3); other rows are kept."""
    for k in range(states.shape[0]):
        if math.isfinite(states[k, 0]):
            observe(times[k], states[k], shared, run, out[k])


# The right-hand sides and events as the entry points pass them to the
# integrators (engine.kernels: numba caches a function that passes a Ref; one
# that passes the compiled function itself as a value to a piece that is
# called, not inlined, it does not).
MEMBRANE_RHS, LONE_MEMBRANE_RHS, GRID_RHS = Ref(membrane_rhs), Ref(lone_membrane_rhs), Ref(grid_rhs)
SYSTEM_EVENTS, LONE_SYSTEM_EVENTS = Ref(system_events), Ref(lone_system_events)


# The entry points, one per integrator, field kind and system/batch.
@nb.njit(cache=True, error_model="numpy")
def dopri_membrane(y0, t0, t_end, shared, run, sample_times, rtol, atol, terminal, max_steps, event_tol,
                   first_step):
    """:func:`rubbersheet.engine.dopri.integrate` of :func:`membrane_rhs` and the system's events."""
    return dopri.integrate_inlined(MEMBRANE_RHS, SYSTEM_EVENTS, y0, t0, t_end, shared, run, sample_times, rtol,
                           atol, terminal, max_steps, event_tol, first_step)


@nb.njit(cache=True, error_model="numpy")
def dopri_grid(y0, t0, t_end, shared, run, sample_times, rtol, atol, terminal, max_steps, event_tol,
               first_step):
    """:func:`rubbersheet.engine.dopri.integrate` of :func:`grid_rhs` and the system's events."""
    return dopri.integrate_inlined(GRID_RHS, SYSTEM_EVENTS, y0, t0, t_end, shared, run, sample_times, rtol,
                           atol, terminal, max_steps, event_tol, first_step)


@nb.njit(cache=True, error_model="numpy")
def dop853_membrane(y0, t0, t_end, shared, run, sample_times, rtol, atol, terminal, max_steps, event_tol,
                    first_step):
    """:func:`rubbersheet.engine.dop853.integrate` of :func:`membrane_rhs` and the system's events."""
    return dop853.integrate_inlined(MEMBRANE_RHS, SYSTEM_EVENTS, y0, t0, t_end, shared, run, sample_times, rtol,
                            atol, terminal, max_steps, event_tol, first_step)


@nb.njit(cache=True, error_model="numpy")
def dopri_membrane_lone(y0, t0, t_end, shared, run, sample_times, rtol, atol, terminal, max_steps, event_tol,
                        first_step):
    """:func:`dopri_membrane` of one vehicle: its right-hand side and events
    alone (:func:`lone_membrane_rhs`, ``lone_system_events``), so it compiles
    none of the pair sums and contact search (some 8 s)."""
    return dopri.integrate_inlined(LONE_MEMBRANE_RHS, LONE_SYSTEM_EVENTS, y0, t0, t_end, shared, run,
                                   sample_times, rtol, atol, terminal, max_steps, event_tol, first_step)


@nb.njit(cache=True, error_model="numpy")
def dop853_membrane_lone(y0, t0, t_end, shared, run, sample_times, rtol, atol, terminal, max_steps, event_tol,
                         first_step):
    """:func:`dop853_membrane` of one vehicle (as :func:`dopri_membrane_lone`)."""
    return dop853.integrate_inlined(LONE_MEMBRANE_RHS, LONE_SYSTEM_EVENTS, y0, t0, t_end, shared, run,
                                    sample_times, rtol, atol, terminal, max_steps, event_tol, first_step)


@nb.njit(cache=True, error_model="numpy")
def dop853_grid(y0, t0, t_end, shared, run, sample_times, rtol, atol, terminal, max_steps, event_tol,
                first_step):
    """:func:`rubbersheet.engine.dop853.integrate` of :func:`grid_rhs` and the system's events."""
    return dop853.integrate_inlined(GRID_RHS, SYSTEM_EVENTS, y0, t0, t_end, shared, run, sample_times, rtol,
                            atol, terminal, max_steps, event_tol, first_step)


@nb.njit(cache=True, error_model="numpy", parallel=True)
def dopri_membrane_batch(y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps,
                         event_tol, first_step):
    """:func:`rubbersheet.engine.dopri.integrate_batch` of :func:`membrane_rhs`
    for lone vehicles (3 state components a run), with the same results, in
    lanes (:func:`dopri_membrane_lanes`; the integrator inlined in a
    ``prange`` took 6 minutes to compile, docs/performance.md)."""
    return lanes.batch_in_lanes(dopri_membrane_lanes, y0s, t0, t_end, shared, runs, sample_times, rtol, atol,
                                terminal, max_steps, event_tol, first_step)


# the lanes' closures for the membrane's right-hand sides (engine.lanes), per method
_START_LANE_853 = lanes.make_start_lane(LONE_MEMBRANE_RHS, LONE_SYSTEM_EVENTS, 8.0)
_LANE_STEPS_853 = lanes.make_lane_steps(membrane_lane_rhs, lane_system_events, lanes.trial_step_dop853,
                                        dop853.after_trial, dop853.N_STAGES, dop853.N_STAGES - 1)
_ACCEPT_LANES_853 = lanes.make_accept_handed_over(LONE_MEMBRANE_RHS, LONE_SYSTEM_EVENTS, dop853._accept_step,
                                                  dop853.N_STAGES)
_START_LANE_5 = lanes.make_start_lane(LONE_MEMBRANE_RHS, LONE_SYSTEM_EVENTS, 5.0)
_LANE_STEPS_5 = lanes.make_lane_steps(membrane_lane_rhs, lane_system_events, lanes.trial_step_dopri5,
                                      dopri._after_trial, dopri.FSAL, dopri.FSAL)
_ACCEPT_LANES_5 = lanes.make_accept_handed_over(LONE_MEMBRANE_RHS, LONE_SYSTEM_EVENTS, dopri._accept_step,
                                                dopri.FSAL)


@nb.njit(cache=True, error_model="numpy")
def dop853_membrane_lanes(lo, hi, y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps,
                          event_tol, first_step, samples, scal_i, t_final, y_final, ix, dr, tm, st):
    """:func:`rubbersheet.engine.lanes.integrate_lanes` of :func:`membrane_rhs`
    (runs lo..hi-1 of a batch of lone vehicles)."""
    lanes.integrate_lanes(_START_LANE_853, _LANE_STEPS_853, _ACCEPT_LANES_853, dop853.scratch, dop853.N_STAGES + 1,
                          lo, hi, y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps,
                          event_tol, first_step, samples, scal_i, t_final, y_final, ix, dr, tm, st)


@nb.njit(cache=True, error_model="numpy")
def dopri_membrane_lanes(lo, hi, y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps,
                         event_tol, first_step, samples, scal_i, t_final, y_final, ix, dr, tm, st):
    """:func:`rubbersheet.engine.lanes.integrate_lanes` with DOPRI5, of
    :func:`membrane_rhs` (runs lo..hi-1 of a batch of lone vehicles)."""
    lanes.integrate_lanes(_START_LANE_5, _LANE_STEPS_5, _ACCEPT_LANES_5, dopri._scratch, dopri.FSAL + 1, lo, hi,
                          y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps, event_tol,
                          first_step, samples, scal_i, t_final, y_final, ix, dr, tm, st)


@nb.njit(cache=True, error_model="numpy", parallel=True)
def dop853_membrane_batch(y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps,
                          event_tol, first_step):
    """:func:`rubbersheet.engine.dop853.integrate_batch` of :func:`membrane_rhs`
    for lone vehicles (3 state components a run), with the same results: the
    batch in shares of runs, each integrated ``lanes.LANES`` runs in lock-step
    (:func:`dop853_membrane_lanes`)."""
    return lanes.batch_in_lanes(dop853_membrane_lanes, y0s, t0, t_end, shared, runs, sample_times, rtol, atol,
                                terminal, max_steps, event_tol, first_step)


# The batches that integrate each run of a share with a one-run entry point
# (dopri.runs_loop; engine.threads runs the shares): the grid's, and the
# membrane's until its lanes are compiled. Each is a module-level function:
# numba keys a closure's cache entry by its closure variables, and a
# dispatcher among them pickles differently in every process, so a closure
# entry point would compile in every process.
@nb.njit(cache=True, error_model="numpy", nogil=True)
def dop853_membrane_share(y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps, event_tol,
                          first_step):
    """:func:`dop853_membrane_lone` for each run of a share."""
    return dopri.runs_loop(dop853_membrane_lone, y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal,
                           max_steps, event_tol, first_step)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def dopri_membrane_share(y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps, event_tol,
                         first_step):
    """:func:`dopri_membrane_lone` for each run of a share."""
    return dopri.runs_loop(dopri_membrane_lone, y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal,
                           max_steps, event_tol, first_step)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def dop853_grid_share(y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps, event_tol,
                      first_step):
    """:func:`dop853_grid` for each run of a share."""
    return dopri.runs_loop(dop853_grid, y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal,
                           max_steps, event_tol, first_step)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def dopri_grid_share(y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps, event_tol,
                     first_step):
    """:func:`dopri_grid` for each run of a share."""
    return dopri.runs_loop(dopri_grid, y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal,
                           max_steps, event_tol, first_step)


# The membrane's lanes keep numba's prange: they ran 5-11 % faster called from
# its parallel wrapper than from a share, worth the wrapper's 6-7 s of
# compiling once per machine (docs/performance.md).
dop853_grid_batch = threads.Batch(dop853_grid_share, "dop853_grid_batch")
dopri_grid_batch = threads.Batch(dopri_grid_share, "dopri_grid_batch")
dop853_membrane_runs = threads.Batch(dop853_membrane_share, "dop853_membrane_runs")
dopri_membrane_runs = threads.Batch(dopri_membrane_share, "dopri_membrane_runs")

LANES_FROM_RUNS = 100_000
"""Runs of a batch (or a sweep) from which its lanes are compiled if they
are not yet: one by one such a batch takes 15 s or more (0.15-0.34 ms a run
of 120 s), which the lanes cut by a factor of 1.7-3.7 in this batch and every
later one, for 70-125 s of compiling once; below, :func:`batch_for` runs
them one by one (docs/performance.md, "Lanes once compiled")."""

ONE_BY_ONE = {dop853_membrane_batch: dop853_membrane_runs, dopri_membrane_batch: dopri_membrane_runs}
"""The membrane's batches in lanes, and the same batches run by run."""

_LANES_CHOSEN = [None]


@contextlib.contextmanager
def lanes_chosen(lanes):
    """Within: :func:`batch_for` chooses the lanes (``lanes=True``) or the
    runs one by one (False), whatever is compiled (``rubbersheet compile``,
    a large sweep, tests); None: as outside."""
    _LANES_CHOSEN.append(_LANES_CHOSEN[-1] if lanes is None else bool(lanes))
    try:
        yield
    finally:
        _LANES_CHOSEN.pop()


def batch_for(batch, n_runs: int):
    """The entry point that integrates a batch of ``n_runs`` lone vehicles
    for ``batch`` (of :data:`ENTRY_POINTS`), with the same results bit for bit.

    The membrane's lanes run 1.7 to 3.7 times faster a run than the runs one
    by one, but take 70 to 125 s to compile; the one-run entry point the
    runs would otherwise use is compiled already (the first ``demo``), or
    takes a third of that. So the lanes are used once they are compiled (in
    this process, or in numba's cache: ``rubbersheet compile`` compiles
    them), or for a batch of at least :data:`LANES_FROM_RUNS` runs, whose
    time they repay; a smaller batch of :data:`LANES_HINT_FROM` runs or more
    says how to get them (:func:`hint_lanes`).
    """
    runs = ONE_BY_ONE.get(batch)
    if runs is None:
        return batch
    if _LANES_CHOSEN[-1] is not None:
        return batch if _LANES_CHOSEN[-1] else runs
    if n_runs >= LANES_FROM_RUNS or compiled_or_cached(batch):
        return batch
    hint_lanes(n_runs)
    return runs


def compiled_or_cached(dispatcher) -> bool:
    """Whether a ``cache=True`` dispatcher is compiled in this process or
    in numba's cache (so that its first call here does not compile)."""
    return bool(dispatcher.signatures) or jitcache.is_cached(dispatcher)


LANES_HINT_FROM = 10_000
"""Runs one by one from which :func:`hint_lanes` says that the lanes would be faster."""

_HINTED = []


def hint_lanes(n_runs: int) -> None:
    """Say once a process, on stderr, that ``n_runs`` runs (at least
    :data:`LANES_HINT_FROM`) go one by one, and how to get the lanes."""
    if n_runs < LANES_HINT_FROM or _HINTED or not _ANNOUNCE[-1]:
        return
    _HINTED.append(n_runs)
    announce(f"{n_runs:,} runs one by one; `rubbersheet compile` builds the lanes once (1-2 minutes), which run "
             "such batches 1.7-3.7 times faster")


LONE = {dop853_membrane: dop853_membrane_lone, dopri_membrane: dopri_membrane_lone}
"""The membrane's one-run entry points, and the same for one vehicle alone."""


def system_for(system, n_vehicles: int):
    """The one-run entry point for a system of ``n_vehicles`` (``system`` of
    :data:`ENTRY_POINTS`): one vehicle on the membrane takes its lone entry
    point (the same results bit for bit, compiled without the pairs' code)."""
    return LONE.get(system, system) if n_vehicles == 1 else system


def compiled(entry_point):
    """numba's dispatcher of an entry point (a batch's is its share's)."""
    return getattr(entry_point, "share", entry_point)


# (integrator, field slope kernel) -> (system, batch)
ENTRY_POINTS = {
    ("dopri5", membrane_slope): (dopri_membrane, dopri_membrane_batch),
    ("dopri5", grid_slope): (dopri_grid, dopri_grid_batch),
    ("dop853", membrane_slope): (dop853_membrane, dop853_membrane_batch),
    ("dop853", grid_slope): (dop853_grid, dop853_grid_batch),
}


def covers(field, speed_kind: int) -> bool:
    """Whether the built-in right-hand sides cover this field and speed-law kind."""
    return speed_kind >= 0 and getattr(field, "slope", None) in FIELD_SLOPES


_ANNOUNCE = [True]


@contextlib.contextmanager
def quiet():
    """Within: :func:`call` says nothing (``rubbersheet compile`` shows its own progress)."""
    _ANNOUNCE.append(False)
    try:
        yield
    finally:
        _ANNOUNCE.pop()


_ELSEWHERE = {}
"""Entry points that another process is compiling into numba's cache: name -> that process."""


def compiling_elsewhere(dispatcher, process) -> None:
    """Say that ``process`` (with ``is_alive()`` and ``join()``: a process of
    rubbersheet.api.precompile.compile_in_background) is compiling
    ``dispatcher`` into numba's cache: :func:`call` waits for it before the
    dispatcher's next call here, which then loads it instead of compiling it
    a second time."""
    _ELSEWHERE[compiled(dispatcher).__name__] = process


def call(dispatcher, *args):
    """``dispatcher(*args)``, saying on stderr when it compiles, and how long it took.

    A compiled entry point found in numba's cache loads in milliseconds; one
    not there compiles (tens of seconds) and is stored for later processes.
    One that another process compiles (:func:`compiling_elsewhere`) is
    waited for first.
    """
    probe = compiled(dispatcher)
    elsewhere = _ELSEWHERE.pop(probe.__name__, None)
    if elsewhere is not None:
        if elsewhere.is_alive():
            announce(f"waiting for {probe.__name__}, compiling in another process ...")
        elsewhere.join()
    if probe.signatures or not _ANNOUNCE[-1]:
        return dispatcher(*args)
    if not compiled_or_cached(probe):
        announce(f"compiling the engine ({dispatcher.__name__}), once per machine ...")
    misses = sum(probe.stats.cache_misses.values())
    start = time.perf_counter()
    out = dispatcher(*args)
    if sum(probe.stats.cache_misses.values()) > misses:
        announce(f"compiled {dispatcher.__name__} in {time.perf_counter() - start:.1f} s (cached on disk for later "
                 "runs)")
    return out


def announce(message: str) -> None:
    """One line on stderr about the engine's compiling, ``rubbersheet: MESSAGE``
    (nothing within :func:`quiet`)."""
    if _ANNOUNCE[-1]:
        print(f"rubbersheet: {message}", file=sys.stderr, flush=True)
