"""Run vehicles on a field: one coupled system, or a batch of independent runs.

:func:`simulate` is the checked entry point: it packs the vehicles, calls the
compiled integrator (:mod:`rubbersheet.engine.dopri`) and returns a
:class:`Run` with the trajectory Dataset and the apsides.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from ..physics.speed import (SPEED_PARAMS, SpeedLaw, builtin_kind, constant, constant_speed, pack as pack_speed,
                             tilt_controlled_speed)
from ..physics.vehicle import Vehicle
from . import builtin
from . import contact as contact_mod
from . import coupling as coupling_mod
from . import dop853, dopri, swarm, threads
from .dynamics import (make_group_observer, make_group_rhs, make_observer, make_rhs, per_vehicle_heights,
                       per_vehicle_slopes, system_events)
from .layout import (APSIS, BIAS, CAP, EVENTS_PER_VEHICLE, FRAME, LEVEL_PITCH, MASS, MOTOR, NP, RADIUS, SENSOR,
                     SPEED, TURNING)

INTEGRATORS = {"dopri5": dopri, "dop853": dop853}
AUTO_DOP853_RTOL = 1e-7  # integrator="auto": DOP853 at rtol <= this, DOPRI5 above (docs/performance.md)
SEGMENT = 1.0  # s: coupled systems summed as a group are integrated in segments this long

OUTCOMES = ("running", "cap", "frame", "contact")
STOP_REASONS = ("cap", "frame", "contact")
CONTACT_MODES = ("stop", "cohere")

_COMPILED: dict = {}


def compiled(field, speed_kernel):
    """The rhs and observer for a field and speed law, compiled once per process."""
    key = (field.slope, field.height, speed_kernel)
    if key not in _COMPILED:
        _COMPILED[key] = (make_rhs(field.slope, speed_kernel), make_observer(field.height, speed_kernel))
    return _COMPILED[key]


def compiled_group(field, speed_kernel, method: str, cohere: bool):
    """The all-vehicles rhs and observer (engine.dynamics.make_group_rhs) for a
    coupling method (``per-vehicle``, ``direct``, ``fmm``), compiled once."""
    key = (field.slope, field.height, speed_kernel, method, bool(cohere))
    if key not in _COMPILED:
        if method == "direct":
            slopes, heights = coupling_mod.direct_slopes, coupling_mod.direct_heights
        elif method == "fmm":
            slopes, heights = coupling_mod.fmm_slopes, coupling_mod.fmm_heights
        else:
            slopes, heights = per_vehicle_slopes(field.slope), per_vehicle_heights(field.height)
        _COMPILED[key] = (make_group_rhs(slopes, speed_kernel, bool(cohere)),
                          make_group_observer(heights, speed_kernel))
    return _COMPILED[key]


def choose_integrator(integrator: str, rtol: float) -> str:
    """The integrator's name; ``"auto"`` is the cheaper at this tolerance:
    DOP853 for rtol <= ``AUTO_DOP853_RTOL``, DOPRI5 above (docs/performance.md)."""
    if integrator == "auto":
        return "dop853" if rtol <= AUTO_DOP853_RTOL else "dopri5"
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator = {integrator!r} is not allowed: choose one of "
                         f"{['auto', *INTEGRATORS]}")
    return integrator


def engine_for(field, speed_kernel, method: str, cohere: bool, integrator: str, n_vehicles: int, n_runs: int):
    """``(system, batch, observe)`` for a system: ``system(y0, t0, t_end, shared,
    run, sample_times, rtol, atol, terminal, max_steps, event_tol, first_step)``
    integrates one system (the result tuple of engine.dopri.integrate),
    ``batch`` the same for rows of y0s and runs (integrate_batch), ``observe``
    as engine.dynamics.make_observer. The built-in fields and speed laws use
    the cached entry points of :mod:`rubbersheet.engine.builtin` (``shared``
    then ends with the speed law's kind; the system's chosen for
    ``n_vehicles``, :func:`rubbersheet.engine.builtin.system_for`, the
    batch's for ``n_runs`` runs, :func:`rubbersheet.engine.builtin.batch_for`);
    others compile in this process."""
    kind = builtin_kind(speed_kernel)
    if method == "per-vehicle" and not cohere and builtin.covers(field, kind):
        system, batch = builtin.ENTRY_POINTS[integrator, field.slope]
        system, batch = builtin.system_for(system, n_vehicles), builtin.batch_for(batch, n_runs)
        return ((lambda *args: builtin.call(system, *args)), (lambda *args: builtin.call(batch, *args)),
                (lambda *args: builtin.call(builtin.observe_samples, *args)))
    if method == "per-vehicle" and not cohere:
        rhs, observe = compiled(field, speed_kernel)
    else:
        rhs, observe = compiled_group(field, speed_kernel, method, cohere)
    solver = INTEGRATORS[integrator]
    return ((lambda *args: solver.integrate(rhs, system_events, *args)),
            (lambda *args: solver.integrate_batch(rhs, system_events, *args)), _sample_loop(observe))


def _sample_loop(observe):
    """``observe_samples(times, states, shared, run, out)`` from a compiled
    per-state observer (as engine.builtin.observe_samples, in Python)."""

    def observe_samples(times, states, shared, run, out):
        for k, (t, y) in enumerate(zip(times, states)):
            if np.isfinite(y[0]):
                observe(t, y.copy(), shared, run, out[k])

    return observe_samples


FULL_TURN = 2 * math.pi  # rad: initial_state refuses angles beyond one turn (degrees given as radians)


def initial_state(r0: float, phi0: float, heading0: float) -> tuple[float, float, float]:
    """(x (m), y (m), psi (rad)) from a polar start: radius r0 (m), azimuth phi0
    (rad), heading0 (rad) from the outward radial direction to the velocity,
    counter-clockwise positive (+pi/2: moving counter-clockwise; pi: straight
    at the centre). For starts in degrees, or many at once, see :func:`polar_starts`.

    Raises ValueError for an angle beyond one turn (|angle| > 2 pi): 90 meant
    as degrees is 14 turns in radians.

    >>> initial_state(0.8, 0.0, math.pi / 2)
    (0.8, 0.0, 1.5707963267948966)
    """
    for name, value in (("phi0", phi0), ("heading0", heading0)):
        if not math.isfinite(value):
            raise ValueError(f"{name} = {value!r} is not allowed: must be finite (rad)")
        if abs(value) > FULL_TURN * (1 + 1e-12):
            raise ValueError(f"{name} = {value!r} is not allowed: initial_state takes radians, |{name}| <= 2 pi; "
                             f"for degrees pass {name}_deg={value!r} to polar_starts (or rubbersheet.simulate), "
                             f"or math.radians({value!r})")
    return r0 * math.cos(phi0), r0 * math.sin(phi0), phi0 + heading0


def polar_starts(r0, phi0_deg=0.0, heading0_deg=90.0) -> np.ndarray:
    """Initial states (N, 3): x (m), y (m), psi (rad, lab frame), from polar
    starts given in degrees, as scenario files give them.

    Parameters
    ----------
    r0 : float or array (N,)
        Start radius (m), > 0.
    phi0_deg : float or array (N,)
        Start azimuth (degrees).
    heading0_deg : float or array (N,)
        Heading from the outward radial direction to the velocity (degrees,
        counter-clockwise positive): 90 (default) moves counter-clockwise,
        -90 clockwise, 180 straight at the centre.

    The three broadcast against each other (numpy rules); N is the broadcast
    length (1 for scalars). Raises ValueError naming the parameter for a
    value that is not finite, or r0 <= 0.

    >>> polar_starts([0.6, 0.8], heading0_deg=90.0).round(6).tolist()
    [[0.6, 0.0, 1.570796], [0.8, 0.0, 1.570796]]
    """
    arrays = {}
    for name, value in (("r0", r0), ("phi0_deg", phi0_deg), ("heading0_deg", heading0_deg)):
        try:
            a = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name} = {value!r} is not allowed: must be a number or an array of numbers") from None
        if a.ndim > 1 or not np.all(np.isfinite(a)):
            raise ValueError(f"{name} = {value!r} is not allowed: must be finite, a number or a 1-D array")
        arrays[name] = a
    if np.any(arrays["r0"] <= 0):
        raise ValueError(f"r0 = {r0!r} is not allowed: start radii must be > 0 (m)")
    try:
        r, phi_deg, heading_deg = np.broadcast_arrays(*arrays.values())
    except ValueError:
        raise ValueError("r0, phi0_deg, heading0_deg have lengths "
                         f"{[a.size for a in arrays.values()]}: give arrays of one length N, or scalars") from None
    phi = np.radians(np.atleast_1d(phi_deg))
    r = np.atleast_1d(r)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), phi + np.radians(np.atleast_1d(heading_deg))])


def common_speed_kernel(laws: Sequence[SpeedLaw]):
    """One compiled speed law for all vehicles of a system, with per-vehicle
    parameters. Constant speeds join the tilt controller as gain 0."""
    kernels = {law.kernel for law in laws}
    packed = {}  # per distinct law object: a batch often repeats one law
    for law in laws:
        if id(law) not in packed:
            packed[id(law)] = law.packed
    if len(kernels) == 1:
        return kernels.pop(), [packed[id(law)] for law in laws]
    if kernels == {constant_speed, tilt_controlled_speed}:
        as_tilt = {key: p if law.kernel is tilt_controlled_speed else _as_tilt(p)
                   for law in laws for key, p in [(id(law), packed[id(law)])]}
        return tilt_controlled_speed, [as_tilt[id(law)] for law in laws]
    raise ValueError("speed laws: vehicles of one coupled system must share one speed-law kernel "
                     "(built-in constant and tilt laws mix freely)")


def _as_tilt(p):
    """A constant law's packed parameters as the tilt controller's (gain 0)."""
    p = p.copy()
    p[1], p[2] = 0.0, 1.0
    return p


def pack_vehicles(vehicles: Sequence[Vehicle], params: Sequence[tuple]) -> np.ndarray:
    """Per-vehicle parameter table (N, NP), layout in engine.layout; ``params``
    per vehicle: a law's ``packed`` array, or its parameters alone (then the
    default motor limits, physics.speed.pack)."""
    rows, which = {}, []  # one row per distinct (vehicle, parameters) pair: batches repeat them
    for vehicle, p in zip(vehicles, params):
        key = (id(vehicle), id(p))
        if key not in rows:
            row = np.zeros(NP)
            row[MASS], row[RADIUS] = vehicle.mass, vehicle.radius
            row[TURNING], row[BIAS] = vehicle.turning, vehicle.bias
            row[SPEED:MOTOR] = p if len(p) == SPEED_PARAMS else pack_speed(p)
            row[MOTOR] = vehicle.motor_droop
            row[SENSOR:LEVEL_PITCH + 1] = vehicle.sensor
            rows[key] = len(rows), row
        which.append(rows[key][0])
    if not rows:
        return np.zeros((0, NP))
    return np.array([row for _, row in rows.values()])[which]


def terminal_flags(n_vehicles: int, coupled: bool, stop_on: Sequence[str]) -> np.ndarray:
    """Which events end a run: per vehicle (cap, frame, apsis), then one
    contact event for all pairs (coupled systems of two or more vehicles)."""
    unknown = set(stop_on) - set(STOP_REASONS)
    if unknown:
        raise ValueError(f"stop_on = {sorted(unknown)} is not allowed: choose from {list(STOP_REASONS)}")
    n = n_vehicles if coupled else 1
    flags = np.zeros(EVENTS_PER_VEHICLE * n + (1 if n > 1 else 0), dtype=np.bool_)
    flags[CAP:EVENTS_PER_VEHICLE * n:EVENTS_PER_VEHICLE] = "cap" in stop_on
    flags[FRAME:EVENTS_PER_VEHICLE * n:EVENTS_PER_VEHICLE] = "frame" in stop_on
    flags[EVENTS_PER_VEHICLE * n:] = "contact" in stop_on
    return flags


@dataclasses.dataclass
class Run:
    """What a simulation produced.

    ``times`` (s) and ``states`` (n_samples, N, 3: x, y, heading) sampled at
    the fixed rate, NaN for a vehicle after its run ended; ``observed``
    (n_samples, N, 3: z, speed, tilt); per vehicle: ``outcome``, ``t_end``,
    ``final`` state, and ``apsides`` (list of arrays with columns t, r, phi,
    kind (+1 periapsis, -1 apoapsis), orbit sense (+1 ccw); empty for systems
    of more than ``swarm.APSIDES_MAX`` vehicles). ``contacts``: one
    ``(t, i, j)`` per pair that touched (the run ended there with
    ``contact = "stop"``; they went on as one rigid group with ``"cohere"``);
    ``groups``: the final rigid-group label of each vehicle (-1: alone);
    ``coupling``: the method that coupled the vehicles; ``contact_events``:
    how often some gap closed to zero (contacts that did not stop the run
    included, when ``"contact"`` is not in ``stop_on``; -1: not watched, for
    more than ``swarm.APSIDES_MAX`` vehicles whose contacts neither stop nor
    join). :meth:`apsides_table` gives one vehicle's apsides with named
    columns.
    """

    times: np.ndarray
    states: np.ndarray
    observed: np.ndarray
    outcome: list
    t_end: np.ndarray
    final: np.ndarray
    apsides: list
    n_steps: np.ndarray
    contacts: list = dataclasses.field(default_factory=list)
    groups: np.ndarray = None
    coupling: str = "per-vehicle"
    contact_events: int = 0

    def apsides_table(self, vehicle: int = 0):
        """The apsides of vehicle ``vehicle`` (index) as a pandas DataFrame:
        ``t`` (s), ``r`` (m), ``phi`` (rad, azimuth), ``kind`` (``"peri"`` or
        ``"apo"``), ``sense`` (``"ccw"`` or ``"cw"``: the orbit's sense at the
        apsis); one row per apsis, as the rows of ``apsides[vehicle]``
        (columns t, r, phi, kind +1/-1, sense +1/-1)."""
        import pandas as pd

        if not -len(self.apsides) <= vehicle < len(self.apsides):
            raise ValueError(f"vehicle = {vehicle!r} is not allowed: the run has {len(self.apsides)} "
                             f"vehicle(s) with apsides, 0 .. {len(self.apsides) - 1}")
        a = np.asarray(self.apsides[vehicle], dtype=float).reshape(-1, 5)
        return pd.DataFrame({"t": a[:, 0], "r": a[:, 1], "phi": a[:, 2],
                             "kind": np.where(a[:, 3] > 0, "peri", "apo"),
                             "sense": np.where(a[:, 4] > 0, "ccw", "cw")})


def simulate(field, vehicles: Sequence[Vehicle], initial, duration: float, *, speeds=None,
             sample_rate: float = 120.0, rtol: float = 1e-9, atol: float = 1e-12, coupled: bool = True,
             stop_on: Sequence[str] = STOP_REASONS, max_steps: int = 10_000_000, contact: str = "stop",
             coupling: str = "auto", progress=None, integrator: str = "auto") -> Run:
    """Drive vehicles on a field for ``duration`` seconds.

    Parameters
    ----------
    field : MembraneField or a field from engine.fields
    vehicles : list of Vehicle
    initial : array (N, 3)
        x (m), y (m), heading psi (rad, lab frame); see :func:`initial_state`.
    speeds : list of SpeedLaw, optional
        Default: constant 0.2 m/s for every vehicle.
    sample_rate : float
        Output samples per second (Hz); 0 for none (batch statistics only).
    coupled : bool
        True: one system, every vehicle loading the membrane the others feel.
        False: each vehicle alone on the sheet, run in parallel.
    contact : {"stop", "cohere"}
        ``stop``: a contact is an event like the others (it ends the run when
        ``"contact"`` is in ``stop_on``). ``cohere``: touching vehicles go on
        as one rigid group (docs/many-vehicles.md); ``stop_on`` then governs
        only the cap and the frame.
    coupling : {"auto", "direct", "fmm"}
        How the coupled vehicles' slopes are summed (engine.swarm): by
        default the field's own kernel up to 16 vehicles (as before), a
        parallel direct sum below 8000, the fast multipole method from there.
    integrator : {"auto", "dopri5", "dop853"}
        Dormand-Prince 5(4) or 8(5,3); ``"auto"`` (default) takes the cheaper
        at the requested tolerance: DOP853 for rtol <= 1e-7
        (``AUTO_DOP853_RTOL``), DOPRI5 above (docs/performance.md).
    progress : callable, optional
        ``progress(fraction)`` is called as the run advances. Systems summed
        as a group (more than 16 coupled vehicles) are always integrated in
        segments of ``SEGMENT`` seconds, so their results do not depend on
        whether progress is shown; batches report per chunk of runs.

    Raises ValueError for bad input: coupled vehicles that overlap at the
    start, a run that would not fit in memory (with the estimate), and the
    checks of the parameters.
    """
    initial, speeds = _checked_inputs(vehicles, initial, speeds, duration, rtol, atol, sample_rate, contact)
    n = len(vehicles)
    integrator = choose_integrator(integrator, rtol)
    n_samples = int(math.floor(duration * sample_rate + 1e-9)) + 1 if sample_rate > 0 else 0
    method = swarm.coupling_method(field, n, coupled, coupling)
    swarm.check_memory(n, n_samples, method)
    kernel, params = common_speed_kernel(speeds)
    table = pack_vehicles(vehicles, params)
    if coupled and n > 1:
        contact_mod.check_no_overlap(initial[:, :2], table[:, RADIUS])
    cohere = contact == "cohere" and coupled and n > 1
    system, batch, observe = engine_for(field, kernel, method, cohere, integrator, n if coupled else 1,
                                        1 if coupled else n)
    shared = _shared(field, n if coupled else 1, kernel, n <= swarm.APSIDES_MAX or not coupled)
    times = np.arange(n_samples) / sample_rate if sample_rate > 0 else np.zeros(0)
    terminal = _terminal(n, coupled, stop_on, cohere)
    if coupled:
        segment = SEGMENT if method != "per-vehicle" else math.inf
        return _coupled_segments(system, observe, initial.ravel().copy(), float(duration), shared, table,
                                 times, rtol, atol, terminal, max_steps, n, cohere, method, segment,
                                 progress or (lambda fraction: None))
    r = _batch_in_chunks(batch, initial, float(duration), shared, table, times, rtol, atol, terminal,
                         max_steps, progress)
    return _batch_run(r, times, n, table, shared, observe)


def _shared(field, n_vehicles: int, kernel, track_apsides: bool) -> tuple:
    """What every vehicle of a system shares in the entry points: the field's
    data, its bounds (inner, outer radius, whether apsides are logged), the
    vehicles' cohesion groups (none yet), their count and the speed law's kind."""
    bounds = np.array([field.bounds[0], field.bounds[1], 1.0 if track_apsides else 0.0])
    return (field.data, bounds, np.full(n_vehicles, -1, np.int64), 0, builtin_kind(kernel))


def observe_states(field, vehicles: Sequence[Vehicle], states, times=None, speeds=None) -> np.ndarray:
    """What a run's samples report at given states, without integrating:
    each vehicle's height z (m), its speed (m/s, the motor's under its load)
    and the tilt it senses (rad), shape (S, N, 3), all the vehicles on the
    sheet together (as one coupled run's samples; a lone car's as its own).

    ``states``: (S, N, 3) or, for one vehicle, (S, 3): x, y (m), heading psi
    (rad, lab frame); ``times`` (S,) s (default 0; a speed law may read it);
    ``speeds``: one SpeedLaw per vehicle (default constant 0.2 m/s).

    >>> from rubbersheet.engine.fields import MembraneField
    >>> from rubbersheet.physics.membrane import Membrane
    >>> from rubbersheet.physics.vehicle import Vehicle
    >>> out = observe_states(MembraneField(Membrane.preset("paper-D13.9")), [Vehicle.preset("paper-heavy")],
    ...                      [[0.6, 0.0, 1.5708]])
    >>> out.shape, round(math.degrees(out[0, 0, 2]), 1)
    ((1, 1, 3), 5.4)
    """
    n = len(vehicles)
    states = np.array(states, dtype=float)
    states = states.reshape(states.shape[0], 1, 3) if states.ndim == 2 and n == 1 else states
    if states.ndim != 3 or states.shape[1:] != (n, 3) or not np.all(np.isfinite(states)):
        raise ValueError(f"states has shape {states.shape}: must be finite, (S, {n}, 3) for {n} vehicles")
    times = np.zeros(states.shape[0]) if times is None else np.array(times, dtype=float).reshape(-1)
    if times.shape != (states.shape[0],) or not np.all(np.isfinite(times)):
        raise ValueError(f"times has shape {times.shape}: must be finite, one per state ({states.shape[0]})")
    speeds = [constant(0.2)] * n if speeds is None else list(speeds)
    kernel, params = common_speed_kernel(speeds)
    table = pack_vehicles(vehicles, params)
    _, _, observe = engine_for(field, kernel, "per-vehicle", False, "dop853", n, 1)
    return _observe(times, states.reshape(states.shape[0], 3 * n), table, _shared(field, n, kernel, True),
                    observe, n)


def _checked_inputs(vehicles, initial, speeds, duration, rtol, atol, sample_rate, contact) -> tuple:
    """``(initial as an (N, 3) array, one speed law per vehicle)``; a
    ValueError naming the first parameter of :func:`simulate` not allowed."""
    initial = np.array(initial, dtype=float, ndmin=2)
    n = len(vehicles)
    if initial.shape != (n, 3) or not np.all(np.isfinite(initial)):
        raise ValueError(f"initial has shape {initial.shape}: must be finite, ({n}, 3) for {n} vehicles")
    speeds = [constant(0.2)] * n if speeds is None else list(speeds)
    if len(speeds) != n:
        raise ValueError(f"speeds has {len(speeds)} entries: need one per vehicle ({n})")
    for name, value, ok in (("duration", duration, duration > 0), ("rtol", rtol, 0 < rtol < 1),
                            ("atol", atol, atol > 0), ("sample_rate", sample_rate, sample_rate >= 0)):
        if not (math.isfinite(value) and ok):
            raise ValueError(f"{name} = {value!r} is not allowed: must be finite and "
                             + {"rtol": "in (0, 1)", "sample_rate": ">= 0"}.get(name, "> 0"))
    if contact not in CONTACT_MODES:
        raise ValueError(f"contact = {contact!r} is not allowed: choose one of {list(CONTACT_MODES)}")
    return initial, speeds


def _terminal(n: int, coupled: bool, stop_on, cohere: bool) -> np.ndarray:
    """The run's terminal flags (:func:`terminal_flags`): with cohesion a
    contact always ends the segment (the vehicles join); for many coupled
    vehicles whose contacts neither stop nor join, no contact event at all
    (each logged event stores the whole state)."""
    terminal = terminal_flags(n, coupled, stop_on)
    if cohere:
        terminal[EVENTS_PER_VEHICLE * n] = True
    elif coupled and n > swarm.APSIDES_MAX and "contact" not in stop_on:
        terminal = terminal[:EVENTS_PER_VEHICLE * n]
    return terminal


def _batch_in_chunks(batch, initial, duration, shared, table, times, rtol, atol, terminal, max_steps,
                     progress):
    """integrate_batch over all runs, or in about 20 chunks of runs when
    progress is shown (each run is computed alone: the results are the same)."""
    n = len(initial)
    step = n if progress is None else max(1, -(-n // 20))
    parts = []
    for start in range(0, n, step):
        stop = min(n, start + step)
        parts.append(batch(initial[start:stop].copy(), 0.0, duration, shared, table[start:stop].copy(),
                           times, float(rtol), float(atol), terminal, int(max_steps), 1e-12, 0.0))
        if progress:
            progress(stop / n)
    return threads.stack_results(parts)


class IntegrationError(RuntimeError, ValueError):
    """The integrator gave up: ``reason``, at time ``t`` (s); ``vehicle`` is
    the index of the first vehicle whose state is not finite, or of the
    independent run that failed, None if no single vehicle is to blame.

    Also a ValueError: what the input asked for cannot be integrated, so the
    command line reports it in one line with exit code 2 wherever it arises."""

    def __init__(self, reason: str, t: float, vehicle=None):
        self.reason, self.t, self.vehicle = reason, float(t), vehicle
        who = "" if vehicle is None else f", vehicle {vehicle}"
        super().__init__(f"integration failed at t = {self.t:.6g} s{who}: {reason}")


def _check_status(status, t=math.nan, y=None, first=0):
    """Raise IntegrationError for a failed integration (``y``: its last state,
    3 per vehicle; ``first``: the index of its first vehicle)."""
    if status < 0:
        vehicle = None
        if y is not None:
            bad = ~np.isfinite(np.asarray(y, dtype=float).reshape(-1, 3)).all(axis=1)
            vehicle = first + int(np.argmax(bad)) if bad.any() else (first if y.size == 3 else None)
        raise IntegrationError(dopri.STATUS[int(status)], t, vehicle)


def _observe(times, states, table, shared, observe, n_vehicles):
    """z, speed, tilt at every sample of each system (states: (S, N*3)); no
    call of the observer without samples (which would compile it)."""
    out = np.full((states.shape[0], n_vehicles, 3), np.nan)
    if out.size == 0:
        return out
    observe(np.ascontiguousarray(times, dtype=float), np.ascontiguousarray(states), shared,
            table.ravel().copy(), out)
    return out


def _outcome_of(ev_index, terminal_index, n, touching=()):
    """Outcome of each vehicle from the last (terminal) event of a system;
    ``touching``: the pairs in contact when it was the contact event."""
    outcome = ["running"] * n
    if terminal_index is None:
        return outcome
    per = EVENTS_PER_VEHICLE * n
    if terminal_index < per:
        i, kind = divmod(terminal_index, EVENTS_PER_VEHICLE)
        outcome[i] = "cap" if kind == CAP else "frame"
    else:
        for pair in touching:
            for i in pair:
                outcome[i] = "contact"
    return outcome


def _touching(y, table, groups):
    """Pairs (i, j) not in one group that touch in state y (to TOUCH_TOLERANCE);
    the closest pair if none is that close."""
    n = table.shape[0]
    pos = y.reshape(n, 3)[:, :2].copy()
    radii = table[:, RADIUS].copy()
    pi, pj = contact_mod.touching_pairs(pos, radii, groups, contact_mod.TOUCH_TOLERANCE)
    if pi.size == 0:
        pi, pj = contact_mod.touching_pairs(pos, radii, groups, math.inf if n <= contact_mod.ALL_PAIRS_MAX
                                            else 4 * radii.max())
        if pi.size == 0:
            return []
        gaps = np.hypot(*(pos[pi] - pos[pj]).T) - radii[pi] - radii[pj]
        k = int(np.argmin(gaps))
        return [(int(pi[k]), int(pj[k]))]
    return [(int(i), int(j)) for i, j in zip(pi, pj)]


def _coupled_segments(system, observe, y0, duration, shared, table, times, rtol, atol, terminal,
                      max_steps, n, cohere, method, segment, progress):
    """Integrate one coupled system in segments of ``segment`` seconds; with
    cohesion, restart after every contact with the touching vehicles joined
    into rigid groups."""
    run_params = table.ravel().copy()
    contact_index = EVENTS_PER_VEHICLE * n
    samples = np.full((len(times), 3 * n), np.nan)
    logs = ([], [], [], [])
    contacts = []
    t, y = 0.0, y0
    groups = shared[2]
    n_groups = 0
    n_steps = 0
    isamp = 0
    first_step = 0.0  # automatic; after a contact, the mean step of the segment before
    while True:
        t_stop = min(duration, t + segment)
        until = isamp + int(np.searchsorted(times[isamp:], t_stop, side="right"))
        r = system(y, t, t_stop, shared, run_params, times[isamp:until], float(rtol), float(atol), terminal,
                   int(max_steps - n_steps), 1e-12, float(first_step))
        seg, n_filled, status, t_final, y_final, ev_index, ev_dir, ev_time, ev_state = r[:9]
        _check_status(status, t_final, y_final)
        samples[isamp:isamp + n_filled] = seg[:n_filled]
        isamp += n_filled
        for log, part in zip(logs, (ev_index, ev_dir, ev_time, ev_state)):
            log.append(part)
        n_steps += int(r[10])
        terminal_index = int(ev_index[-1]) if status == 1 else None
        touching = []
        if terminal_index == contact_index:
            touching = _touching(y_final, table, groups)
            contacts.extend((float(t_final), i, j) for i, j in touching)
        progress(float(t_final) / duration)
        if status == 0 and t_final < duration:       # end of a segment
            first_step = (float(t_final) - t) / max(int(r[10]), 1)
            t, y = float(t_final), y_final.copy()
            continue
        if not (cohere and terminal_index == contact_index and t_final < duration):
            break
        groups, n_groups = contact_mod.merged_groups(groups, touching)
        # vehicles that touch at the restart join too (contacts at one instant)
        while True:
            more = [p for p in _touching(y_final, table, groups)
                    if math.hypot(*(y_final[3 * p[0]:3 * p[0] + 2] - y_final[3 * p[1]:3 * p[1] + 2]))
                    - table[p[0], RADIUS] - table[p[1], RADIUS] <= contact_mod.TOUCH_TOLERANCE]
            if not more:
                break
            contacts.extend((float(t_final), i, j) for i, j in more)
            groups, n_groups = contact_mod.merged_groups(groups, more)
        shared = (shared[0], shared[1], groups, n_groups) + shared[4:]
        first_step = (float(t_final) - t) / max(int(r[10]), 1)
        t, y = float(t_final), y_final.copy()
    ev_index, ev_dir, ev_time = (np.concatenate(x) for x in logs[:3])
    ev_state = np.concatenate(logs[3]).reshape(-1, 3 * n)
    closing = (int(np.count_nonzero((ev_index == contact_index) & (ev_dir < 0)))
               if terminal.size > contact_index else -1)
    states = samples.reshape(len(times), n, 3)
    observed = _observe(times, samples, table, shared, observe, n)
    outcome = _outcome_of(ev_index, terminal_index, n, touching) if not (
        cohere and terminal_index == contact_index) else ["running"] * n
    return Run(times, states, observed, outcome, np.full(n, t_final), y_final.reshape(n, 3),
               [_apsides(ev_index, ev_dir, ev_time, ev_state, i) for i in range(n)],
               np.full(n, n_steps), contacts, np.asarray(groups).copy(), method, closing)


def _apsides(ev_index, ev_dir, ev_time, ev_state, vehicle):
    """The apsis events of one vehicle of a system: rows (t, r, phi, kind, sense)."""
    hit = ev_index == EVENTS_PER_VEHICLE * vehicle + APSIS
    return _apsis_rows(ev_time[hit], ev_dir[hit], ev_state[hit][:, 3 * vehicle:3 * vehicle + 3])


def _apsis_rows(t, kind, state):
    """Rows (t, r, phi, kind (+1 periapsis, -1 apoapsis), orbit sense (+1 ccw))
    of apsis events at times t with states (x, y, psi)."""
    x, y, psi = state[:, 0], state[:, 1], state[:, 2]
    sense = np.copysign(1.0, x * np.sin(psi) - y * np.cos(psi))
    return np.column_stack([t, np.hypot(x, y), np.arctan2(y, x), kind.astype(float), sense]).reshape(-1, 5)


def _batch_run(r, times, n, table, shared, observe):
    """The :class:`Run` of a batch of lone-vehicle systems (vectorised over runs:
    per-run Python here would cost as much as the integration itself)."""
    samples, n_filled, status, t_final, y_final, ev_index, ev_dir, ev_time, ev_state, n_logged = r[:10]
    failed = np.flatnonzero(status < 0)
    if failed.size:
        i = int(failed[0])
        _check_status(status[i], t_final[i], y_final[i], i)
    logged = np.arange(ev_index.shape[1]) < n_logged[:, None]
    last = (ev_index[np.arange(n), np.maximum(n_logged - 1, 0)] if ev_index.shape[1]
            else np.full(n, -1))
    # _outcome_of for every run at once (one vehicle each: the event index is its kind)
    outcome = np.where(status != 1, "running", np.where(last == CAP, "cap", "frame")).tolist()
    hit = logged & (ev_index == APSIS)
    rows = _apsis_rows(ev_time[hit], ev_dir[hit], ev_state[hit])
    ends = np.cumsum(hit.sum(axis=1)).tolist()
    apsides = [rows[a:b] for a, b in zip([0] + ends[:-1], ends)]  # (np.split: 6x slower)
    observed = np.full((len(times), n, 3), np.nan)
    if len(times):
        for i in range(n):
            observed[:, i] = _observe(times, samples[i], table[i:i + 1], shared, observe, 1)[:, 0]
    states = np.transpose(samples, (1, 0, 2))
    return Run(times, states, observed, outcome, t_final.copy(), y_final.copy(), apsides, r[10].copy())
