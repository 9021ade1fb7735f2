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

from ..physics.speed import SPEED_PARAMS, SpeedLaw, constant, constant_speed, tilt_controlled_speed
from ..physics.vehicle import Vehicle
from . import dopri
from .dynamics import make_observer, make_rhs, vehicle_events
from .layout import APSIS, BIAS, CAP, EVENTS_PER_VEHICLE, FRAME, MASS, NP, RADIUS, SPEED, TURNING

OUTCOMES = ("running", "cap", "frame", "contact")
STOP_REASONS = ("cap", "frame", "contact")

_COMPILED: dict = {}


def compiled(field, speed_kernel):
    """The rhs and observer for a field and speed law, compiled once per process."""
    key = (field.slope, field.height, speed_kernel)
    if key not in _COMPILED:
        _COMPILED[key] = (make_rhs(field.slope, speed_kernel), make_observer(field.height, speed_kernel))
    return _COMPILED[key]


def initial_state(r0: float, phi0: float, heading0: float) -> tuple[float, float, float]:
    """(x, y, psi) from polar start: radius r0 (m), azimuth phi0 (rad), heading0
    (rad) from the outward radial direction to the velocity, counter-clockwise
    positive (+pi/2: moving counter-clockwise; pi: straight at the centre)."""
    return r0 * math.cos(phi0), r0 * math.sin(phi0), phi0 + heading0


def common_speed_kernel(laws: Sequence[SpeedLaw]):
    """One compiled speed law for all vehicles of a system, with per-vehicle
    parameters. Constant speeds join the tilt controller as gain 0."""
    kernels = {law.kernel for law in laws}
    if len(kernels) == 1:
        return kernels.pop(), [law.params for law in laws]
    if kernels == {constant_speed, tilt_controlled_speed}:
        return tilt_controlled_speed, [law.params if law.kernel is tilt_controlled_speed
                                       else (law.params[0], 0.0, 1.0) for law in laws]
    raise ValueError("speed laws: vehicles of one coupled system must share one speed-law kernel "
                     "(built-in constant and tilt laws mix freely)")


def pack_vehicles(vehicles: Sequence[Vehicle], params: Sequence[tuple]) -> np.ndarray:
    """Per-vehicle parameter table (N, NP), layout in engine.layout."""
    table = np.zeros((len(vehicles), NP))
    for row, vehicle, p in zip(table, vehicles, params):
        row[MASS], row[RADIUS] = vehicle.mass, vehicle.radius
        row[TURNING], row[BIAS] = vehicle.turning, vehicle.bias
        row[SPEED:SPEED + len(p)] = p
    return table


def terminal_flags(n_vehicles: int, coupled: bool, stop_on: Sequence[str]) -> np.ndarray:
    """Which events end a run: per vehicle (cap, frame, apsis), then pairs."""
    unknown = set(stop_on) - set(STOP_REASONS)
    if unknown:
        raise ValueError(f"stop_on = {sorted(unknown)} is not allowed: choose from {list(STOP_REASONS)}")
    n = n_vehicles if coupled else 1
    flags = np.zeros(EVENTS_PER_VEHICLE * n + n * (n - 1) // 2, dtype=np.bool_)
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
    kind (+1 periapsis, -1 apoapsis), orbit sense (+1 ccw)).
    """

    times: np.ndarray
    states: np.ndarray
    observed: np.ndarray
    outcome: list
    t_end: np.ndarray
    final: np.ndarray
    apsides: list
    n_steps: np.ndarray


def simulate(field, vehicles: Sequence[Vehicle], initial, duration: float, *, speeds=None,
             sample_rate: float = 120.0, rtol: float = 1e-9, atol: float = 1e-12, coupled: bool = True,
             stop_on: Sequence[str] = STOP_REASONS, max_steps: int = 10_000_000) -> Run:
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
    """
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
    kernel, params = common_speed_kernel(speeds)
    table = pack_vehicles(vehicles, params)
    rhs, observe = compiled(field, kernel)
    shared = (field.data, field.bounds)
    times = (np.arange(int(math.floor(duration * sample_rate + 1e-9)) + 1) / sample_rate
             if sample_rate > 0 else np.zeros(0))
    terminal = terminal_flags(n, coupled, stop_on)
    if coupled:
        r = dopri.integrate(rhs, vehicle_events, initial.ravel().copy(), 0.0, float(duration), shared,
                            table.ravel().copy(), times, rtol, atol, terminal, max_steps, 1e-12, 0.0)
        return _coupled_run(r, times, n, table, shared, observe)
    r = dopri.integrate_batch(rhs, vehicle_events, initial.copy(), 0.0, float(duration), shared,
                              table.copy(), times, rtol, atol, terminal, max_steps, 1e-12, 0.0)
    return _batch_run(r, times, n, table, shared, observe)


def _check_status(status):
    if status < 0:
        raise RuntimeError(f"integration failed: {dopri.STATUS[int(status)]}")


def _observe(times, states, table, shared, observe, n_vehicles):
    """z, speed, tilt at every sample of each system (states: (S, N*3))."""
    out = np.full((states.shape[0], n_vehicles, 3), np.nan)
    buf = np.empty((n_vehicles, 3))
    run = table.ravel().copy()
    for k, (t, y) in enumerate(zip(times, states)):
        if np.isfinite(y[0]):
            observe(t, y.copy(), shared, run, buf)
            out[k] = buf
    return out


def _outcome_of(ev_index, terminal_index, n):
    """Outcome of each vehicle from the last (terminal) event of a system."""
    outcome = ["running"] * n
    if terminal_index is None:
        return outcome
    per = EVENTS_PER_VEHICLE * n
    if terminal_index < per:
        i, kind = divmod(terminal_index, EVENTS_PER_VEHICLE)
        outcome[i] = "cap" if kind == CAP else "frame"
    else:
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        for i in pairs[terminal_index - per]:
            outcome[i] = "contact"
    return outcome


def _apsides(ev_index, ev_dir, ev_time, ev_state, vehicle, n):
    rows = []
    for idx, d, t, y in zip(ev_index, ev_dir, ev_time, ev_state):
        if idx == EVENTS_PER_VEHICLE * vehicle + APSIS:
            x0, y0, psi = y[3 * vehicle:3 * vehicle + 3]
            sense = math.copysign(1.0, x0 * math.sin(psi) - y0 * math.cos(psi))
            rows.append((t, math.hypot(x0, y0), math.atan2(y0, x0), float(d), sense))
    return np.array(rows).reshape(-1, 5)


def _coupled_run(r, times, n, table, shared, observe):
    samples, n_filled, status, t_final, y_final, ev_index, ev_dir, ev_time, ev_state = r[:9]
    _check_status(status)
    terminal_index = int(ev_index[-1]) if status == 1 else None
    states = samples.reshape(len(times), n, 3)
    observed = _observe(times, samples, table, shared, observe, n)
    return Run(times, states, observed, _outcome_of(ev_index, terminal_index, n),
               np.full(n, t_final), y_final.reshape(n, 3),
               [_apsides(ev_index, ev_dir, ev_time, ev_state, i, n) for i in range(n)],
               np.full(n, r[10]))


def _batch_run(r, times, n, table, shared, observe):
    samples, n_filled, status, t_final, y_final, ev_index, ev_dir, ev_time, ev_state, n_logged = r[:10]
    for s in status:
        _check_status(s)
    outcome, apsides = [], []
    observed = np.full((len(times), n, 3), np.nan)
    for i in range(n):
        log = slice(0, n_logged[i])
        terminal_index = int(ev_index[i, n_logged[i] - 1]) if status[i] == 1 else None
        outcome.append(_outcome_of(ev_index[i, log], terminal_index, 1)[0])
        apsides.append(_apsides(ev_index[i, log], ev_dir[i, log], ev_time[i, log], ev_state[i, log], 0, 1))
        observed[:, i] = _observe(times, samples[i], table[i:i + 1], shared, observe, 1)[:, 0]
    states = np.transpose(samples, (1, 0, 2))
    return Run(times, states, observed, outcome, t_final.copy(), y_final.copy(), apsides, r[10].copy())
