"""Noisy vehicles and ensembles of trials (issue 15, item 1).

Per-vehicle noise in the equations of motion of :mod:`rubbersheet.engine.dynamics`:

    dx = v (1 + xi) cos psi dt,   dy = v (1 + xi) sin psi dt,
    dpsi = (C g / (v (1 + xi))) [ (grad z x u) + epsilon (grad z . u) ] dt + sqrt(2 D) dW,

with

- ``D`` the heading diffusion (rad^2/s): on a level sheet ``Var psi(t) = 2 D t``;
- ``xi`` the relative speed jitter, an Ornstein-Uhlenbeck process of standard
  deviation ``sigma_v`` and correlation time ``tau`` (s),
  ``d xi = -xi / tau dt + sigma_v sqrt(2 / tau) dW'``, started from its
  stationary law; the speed factor ``1 + xi`` is clipped at
  ``MIN_SPEED_FRACTION`` like the speed laws;
- optionally a random imbalance: each trial draws ``epsilon`` once from a
  normal of mean the vehicle's ``epsilon`` and standard deviation ``bias_std``.

The drift is the engine's own right-hand side (the compiled ``rhs`` of
:func:`rubbersheet.engine.dynamics.make_rhs`: today's ``vehicle_rates`` and the
field's slope kernel), rescaled by the speed factor: ``dx, dy`` times
``1 + xi`` and ``dpsi`` divided by it, which is the same as replacing ``v`` by
``v (1 + xi)`` in every speed law.

Scheme (fixed step ``h``): the stochastic Heun method for the additive heading
noise (strong order 1, Kloeden & Platen 1992, sec. 11.1; the deterministic part
is Heun's order-2 method), with the OU process advanced by its exact update
``xi_{n+1} = a xi_n + sigma_v sqrt(1 - a^2) N``, ``a = exp(-h / tau)``:

    y~ = y_n + h f(t_n, y_n, xi_n) + G dW_n,
    y_{n+1} = y_n + h/2 [f(t_n, y_n, xi_n) + f(t_{n+1}, y~, xi_{n+1})] + G dW_n.

Events (cap, frame, contact: the engine's ``system_events``) are checked after
every step and located by linear interpolation of the event function within
the step; apsides (the ``APSIS`` event, ``r . u = 0``) are logged the same way.
Samples are interpolated linearly between steps. The resolution of events and
samples is therefore one step.

Random numbers: trial ``k`` of a run with seed ``s`` draws from its own stream,
``PCG64(SeedSequence(s, spawn_key=(k,)))`` (for uncoupled vehicles
``spawn_key=(k, i)``), in a fixed order (the imbalances, the initial ``xi``,
then per step the heading and OU normals of every vehicle). A trial's numbers
depend only on ``(seed, k)``: runs split into chunks, across processes, resumed
or on Dask give identical results, bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numba as nb
import numpy as np

from ..physics.speed import MIN_SPEED_FRACTION
from ..physics.speed import constant
from ..physics.vehicle import Vehicle
from .dynamics import system_events
from . import contact as contact_mod
from .layout import BIAS, EVENTS_PER_VEHICLE, RADIUS
from .simulate import (STOP_REASONS, Run, _apsides, _observe, _outcome_of, _sample_loop, _touching,
                       common_speed_kernel, compiled, pack_vehicles, simulate, terminal_flags)

DEFAULT_STEP = 1e-3  # s
MAX_NORMALS_BYTES = 2**30  # the random numbers of one trial's system, drawn at once


@dataclasses.dataclass(frozen=True)
class Noise:
    """Noise of one vehicle.

    Parameters
    ----------
    heading_diffusion : float
        D (rad^2/s), >= 0: ``dpsi += sqrt(2 D) dW``.
    speed_jitter : float
        sigma_v, >= 0, < 1: standard deviation of the relative speed jitter xi.
    speed_correlation_time : float
        tau (s), > 0: correlation time of xi (``<xi(t) xi(t+s)> = sigma_v^2 exp(-|s|/tau)``).
    bias_std : float
        Standard deviation of the imbalance epsilon drawn once per trial, >= 0.
    """

    heading_diffusion: float = 0.0
    speed_jitter: float = 0.0
    speed_correlation_time: float = 1.0
    bias_std: float = 0.0

    def __post_init__(self):
        for name, ok, allowed in (
                ("heading_diffusion", lambda v: v >= 0, ">= 0 (rad^2/s)"),
                ("speed_jitter", lambda v: 0 <= v < 1, "in [0, 1) (relative)"),
                ("speed_correlation_time", lambda v: v > 0, "> 0 (s)"),
                ("bias_std", lambda v: 0 <= v < 1, "in [0, 1)")):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or not ok(value):
                raise ValueError(f"{name} = {value!r} is not allowed: must be a finite number {allowed}")
            object.__setattr__(self, name, float(value))

    @property
    def is_zero(self) -> bool:
        return self.heading_diffusion == 0 and self.speed_jitter == 0 and self.bias_std == 0


def trial_rng(seed: int, trial: int, vehicle: int | None = None) -> np.random.Generator:
    """The random stream of one trial (and, for uncoupled vehicles, one vehicle)."""
    key = (int(trial),) if vehicle is None else (int(trial), int(vehicle))
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(int(seed), spawn_key=key)))


def draw_trial(rng: np.random.Generator, noises: Sequence[Noise], n_steps: int):
    """The random numbers of one trial in their fixed order: imbalance offsets
    (N,), initial xi (N,), standard normals (n_steps, 2 N) (columns: heading
    of every vehicle, then OU of every vehicle)."""
    n = len(noises)
    bias = rng.standard_normal(n) * np.array([q.bias_std for q in noises])
    xi0 = rng.standard_normal(n) * np.array([q.speed_jitter for q in noises])
    normals = rng.standard_normal((n_steps, 2 * n))
    return bias, xi0, normals


@nb.njit(inline="always")
def _drift(rhs, t, y, shared, run, xi, out):
    """The engine's rhs with every vehicle's speed scaled by 1 + xi_i."""
    rhs(t, y, shared, run, out)
    for i in range(xi.shape[0]):
        s = max(1.0 + xi[i], MIN_SPEED_FRACTION)
        out[3 * i] *= s
        out[3 * i + 1] *= s
        out[3 * i + 2] /= s


_STEPPERS: dict = {}


@nb.njit(inline="always")
def _heun_step(rhs, t, h, k, y, xi, xi_new, f0, f1, pred, ynew, heading_std, ou_decay, ou_kick, normals, shared,
               run):
    """Step k of the stochastic Heun scheme (module docstring): the OU speed
    factors into xi_new, the trial state into ynew."""
    n = xi.shape[0]
    _drift(rhs, t, y, shared, run, xi, f0)
    for i in range(n):
        xi_new[i] = ou_decay[i] * xi[i] + ou_kick[i] * normals[k, n + i]
    for j in range(y.shape[0]):
        pred[j] = y[j] + h * f0[j]
    for i in range(n):
        pred[3 * i + 2] += heading_std[i] * normals[k, i]
    _drift(rhs, t + h, pred, shared, run, xi_new, f1)
    for j in range(y.shape[0]):
        ynew[j] = y[j] + 0.5 * h * (f0[j] + f1[j])
    for i in range(n):
        ynew[3 * i + 2] += heading_std[i] * normals[k, i]


@nb.njit(inline="always")
def _log_crossings(t, h, y, ynew, g0, g1, terminal, ev_index, ev_dir, ev_time, ev_rows):
    """Log every event that changes sign over the step, located by linear
    interpolation; returns the fraction of the step at the first terminal
    one (2.0: none)."""
    stop_at = 2.0
    for e in range(g0.shape[0]):
        rising = g0[e] < 0.0 <= g1[e]
        falling = g0[e] > 0.0 >= g1[e]
        if rising or falling:
            theta = g0[e] / (g0[e] - g1[e])
            ev_index.append(e)
            ev_dir.append(1 if rising else -1)
            ev_time.append(t + theta * h)
            ev_rows.append(y + theta * (ynew - y))
            if terminal[e]:
                stop_at = min(stop_at, theta)
    return stop_at


@nb.njit(inline="always")
def _event_log(ev_index, ev_dir, ev_time, ev_rows, dim):
    """The event log's lists as arrays: index, direction, time, state (m, dim)."""
    m = len(ev_index)
    idx = np.empty(m, np.int64)
    dirs = np.empty(m, np.int64)
    tev = np.empty(m)
    sev = np.empty((m, dim))
    for q in range(m):
        idx[q], dirs[q], tev[q], sev[q] = ev_index[q], ev_dir[q], ev_time[q], ev_rows[q]
    return idx, dirs, tev, sev


def stepper(rhs):
    """The compiled fixed-step integrator for a right-hand side (cached per rhs).

    ``integrate(y0, xi0, t0, h, heading_std, ou_decay, ou_kick, normals,
    shared, run, times, terminal, n_events)``: ``heading_std[i] = sqrt(2 D_i
    h)``, ``ou_decay = exp(-h / tau)``, ``ou_kick = sigma_v sqrt(1 -
    ou_decay^2)``, ``normals`` (n_steps, 2 N). Returns samples (S, 3N),
    n_filled, status (0 done, 1 terminal event), t_final, y_final, the event
    log (index, direction, time, state) and the number of steps taken.
    """
    if rhs in _STEPPERS:
        return _STEPPERS[rhs]

    @nb.njit
    def integrate(y0, xi0, t0, h, heading_std, ou_decay, ou_kick, normals, shared, run, times, terminal,
                  n_events):
        n = xi0.shape[0]
        dim = y0.shape[0]
        samples = np.full((times.shape[0], dim), np.nan)
        y = y0.copy()
        xi = xi0.copy()
        xi_new = np.empty(n)
        f0, f1, pred, ynew = np.empty(dim), np.empty(dim), np.empty(dim), np.empty(dim)
        g0 = np.empty(n_events)
        g1 = np.empty(n_events)
        ev_index, ev_dir, ev_time, ev_rows = [0], [0], [0.0], [y0.copy()]
        ev_index.pop(), ev_dir.pop(), ev_time.pop(), ev_rows.pop()
        system_events(t0, y, shared, run, g0)
        t = t0
        isamp = 0
        while isamp < times.shape[0] and times[isamp] <= t0:
            samples[isamp] = y
            isamp += 1
        status = 0
        steps = 0
        for k in range(normals.shape[0]):
            _heun_step(rhs, t, h, k, y, xi, xi_new, f0, f1, pred, ynew, heading_std, ou_decay, ou_kick, normals,
                       shared, run)
            steps += 1
            system_events(t + h, ynew, shared, run, g1)
            stop_at = _log_crossings(t, h, y, ynew, g0, g1, terminal, ev_index, ev_dir, ev_time, ev_rows)
            t_next = t + h if stop_at > 1.0 else t + stop_at * h
            while isamp < times.shape[0] and times[isamp] <= t_next + 1e-12 * h:
                theta = (times[isamp] - t) / h
                samples[isamp] = y + theta * (ynew - y)
                isamp += 1
            if stop_at <= 1.0:
                y = y + stop_at * (ynew - y)
                t = t_next
                status = 1
                break
            y[:] = ynew
            xi[:] = xi_new
            g0[:] = g1
            t = t0 + (k + 1) * h
        idx, dirs, tev, sev = _event_log(ev_index, ev_dir, ev_time, ev_rows, dim)
        return samples, isamp, status, t, y, idx, dirs, tev, sev, steps

    _STEPPERS[rhs] = integrate
    return integrate


@dataclasses.dataclass
class Trial:
    """One system's trial: what :func:`run_trial` returns (SI, radians)."""

    samples: np.ndarray      # (S, 3N), NaN after a terminal event
    status: int
    t_final: float
    y_final: np.ndarray
    events: tuple            # (index, direction, time, state)
    bias: np.ndarray         # the imbalance epsilon used by each vehicle
    n_steps: int


@dataclasses.dataclass
class Ensemble:
    """Trials of a noisy system: ``run`` has one column ("vehicle") per
    (trial, vehicle), trial-major; ``trial[c]`` and ``vehicle[c]`` say which;
    ``bias[c]`` is the imbalance epsilon that column drove with."""

    run: Run
    trial: np.ndarray
    vehicle: np.ndarray
    bias: np.ndarray


def run_trial(rhs, y0, duration: float, step: float, shared, table: np.ndarray, noises: Sequence[Noise],
              rng: np.random.Generator, times: np.ndarray, terminal: np.ndarray) -> Trial:
    """One trial of one system (``table``: its per-vehicle parameters, (N, NP)),
    integrated with fixed ``step`` (s) up to ``duration`` (s); the step is
    shortened to divide the duration into a whole number of steps."""
    n_steps = max(1, int(math.ceil(duration / step - 1e-9)))
    h = duration / n_steps
    bias, xi0, normals = draw_trial(rng, noises, n_steps)
    table = table.copy()
    table[:, BIAS] += bias
    tau = np.array([q.speed_correlation_time for q in noises])
    sigma = np.array([q.speed_jitter for q in noises])
    decay = np.exp(-h / tau)
    kick = sigma * np.sqrt(-np.expm1(-2 * h / tau))
    heading_std = np.sqrt(2 * h * np.array([q.heading_diffusion for q in noises]))
    integrate = stepper(rhs)
    r = integrate(np.asarray(y0, float).copy(), xi0, 0.0, h, heading_std, decay, kick, normals, shared,
                  table.ravel().copy(), times, terminal, terminal.size)
    samples, _, status, t_final, y_final, idx, dirs, tev, sev, steps = r
    return Trial(samples, int(status), float(t_final), y_final, (idx, dirs, tev, sev), table[:, BIAS].copy(),
                 int(steps))


def simulate_ensemble(field, vehicles: Sequence[Vehicle], initial, duration: float, noises: Sequence[Noise], *,
                      trials: int = 1, seed: int = 0, first_trial: int = 0, step: float = DEFAULT_STEP,
                      speeds=None, sample_rate: float = 120.0, coupled: bool = True,
                      stop_on: Sequence[str] = STOP_REASONS, rtol: float = 1e-9, atol: float = 1e-12,
                      max_steps: int = 10_000_000, contact: str = "stop", coupling: str = "auto",
                      integrator: str = "auto", force_scheme: bool = False, progress=None) -> Ensemble:
    """Trials ``first_trial, ..., first_trial + trials - 1`` of noisy vehicles.

    Parameters as :func:`rubbersheet.engine.simulate.simulate` (``duration``
    > 0 s), and
    ``noises`` (one :class:`Noise` per vehicle), ``seed`` (int >= 0),
    ``step`` (s, the fixed step of the scheme). Every trial is the whole
    system (``coupled``) or each vehicle alone (each with its own stream).

    With no noise at all (every ``Noise.is_zero``) every trial is the
    deterministic engine's run with these ``rtol``, ``atol``, ``max_steps``,
    ``contact``, ``coupling`` and ``integrator``, bit for bit; otherwise (or
    with ``force_scheme``, to measure the scheme's own deterministic error,
    O(h^2)) the fixed-step scheme of the module docstring runs: it sums the
    slopes vehicle by vehicle (``coupling = "fmm"`` is refused) and has no
    adaptive integrator (``integrator`` is not used). Contacts stop a trial
    when ``"contact"`` is in ``stop_on``; cohesion (``contact = "cohere"``)
    is refused with noise. ``progress(fraction)`` is called after each trial.
    """
    initial = np.array(initial, dtype=float, ndmin=2)
    n = len(vehicles)
    noises = list(noises)
    _check_trials(duration, trials, seed, first_trial, step, noises, n)
    if all(q.is_zero for q in noises) and not force_scheme:
        det = simulate(field, vehicles, initial, duration, speeds=speeds, sample_rate=sample_rate, rtol=rtol,
                       atol=atol, coupled=coupled, stop_on=stop_on, max_steps=max_steps, contact=contact,
                       coupling=coupling, integrator=integrator, progress=progress)
        return _tiled(det, n, trials, first_trial, np.array([v.bias for v in vehicles]))
    _check_scheme_options(contact, coupling)
    speeds = [constant(0.2)] * n if speeds is None else list(speeds)
    if initial.shape != (n, 3) or not np.all(np.isfinite(initial)):
        raise ValueError(f"initial has shape {initial.shape}: must be finite, ({n}, 3) for {n} vehicles")
    if len(speeds) != n:
        raise ValueError(f"speeds has {len(speeds)} entries: need one per vehicle ({n})")
    if not (math.isfinite(sample_rate) and sample_rate >= 0):
        raise ValueError(f"sample_rate = {sample_rate!r} is not allowed: must be finite and >= 0")
    per_system = n if coupled else 1
    need = math.ceil(duration / step - 1e-9) * 2 * per_system * 8
    if need > MAX_NORMALS_BYTES:
        raise ValueError(f"step = {step!r} is not allowed here: a trial draws its normals at once, "
                         f"{need / 2**30:.1f} GiB for {per_system} vehicles over {duration} s (at most "
                         f"{MAX_NORMALS_BYTES / 2**30:.0f} GiB): use a larger step, fewer vehicles or a shorter run")
    kernel, params = common_speed_kernel(speeds)
    table = pack_vehicles(vehicles, params)
    if coupled and n > 1:
        contact_mod.check_no_overlap(initial[:, :2], table[:, RADIUS])
    rhs, observe_state = compiled(field, kernel)
    observe = _sample_loop(observe_state)
    n_samples = int(math.floor(duration * sample_rate + 1e-9)) + 1 if sample_rate > 0 else 0
    times = np.arange(n_samples) / sample_rate if sample_rate > 0 else np.zeros(0)
    systems = [list(range(n))] if coupled else [[i] for i in range(n)]
    parts = []
    for k in range(first_trial, first_trial + trials):
        for members in systems:
            m = len(members)
            bounds = np.array([field.bounds[0], field.bounds[1], 1.0])
            shared = (field.data, bounds, np.full(m, -1, np.int64), 0)
            rng = trial_rng(seed, k, None if coupled else members[0])
            trial = run_trial(rhs, initial[members].ravel(), duration, step, shared, table[members],
                              [noises[i] for i in members], rng, times, terminal_flags(m, True, stop_on))
            parts.append((k, members, trial, shared, observe))
        if progress:
            progress((k - first_trial + 1) / trials)
    return _assembled(parts, times, n, trials, first_trial, table)


def _check_trials(duration, trials, seed, first_trial, step, noises, n) -> None:
    """A ValueError naming the first of simulate_ensemble's own parameters not allowed."""
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration = {duration!r} is not allowed: must be finite and > 0 (s)")
    for name, value, ok, allowed in (("trials", trials, isinstance(trials, (int, np.integer)) and trials >= 1,
                                      "an integer >= 1"),
                                     ("seed", seed, isinstance(seed, (int, np.integer)) and seed >= 0,
                                      "an integer >= 0"),
                                     ("first_trial", first_trial,
                                      isinstance(first_trial, (int, np.integer)) and first_trial >= 0,
                                      "an integer >= 0"),
                                     ("step", step, isinstance(step, (int, float)) and math.isfinite(step)
                                      and 0 < step <= duration, f"a number in (0, duration = {duration}] (s)")):
        if isinstance(value, bool) or not ok:
            raise ValueError(f"{name} = {value!r} is not allowed: must be {allowed}")
    if len(noises) != n or not all(isinstance(q, Noise) for q in noises):
        raise ValueError(f"noises has {len(noises)} entries: need one Noise per vehicle ({n})")


def _check_scheme_options(contact: str, coupling: str) -> None:
    """ValueErrors for what the noisy scheme cannot do: cohesion, the FMM."""
    if contact != "stop":
        raise ValueError(f"contact = {contact!r} is not allowed with noise: noisy trials stop at a contact "
                         "(contact = 'stop')")
    if coupling not in ("auto", "direct"):
        raise ValueError(f"coupling = {coupling!r} is not allowed with noise: the noisy scheme sums the "
                         "slopes vehicle by vehicle ('auto' or 'direct')")


def _assembled(parts, times, n, trials, first_trial, table) -> Ensemble:
    """One Run with a "vehicle" per (trial, vehicle), trial-major."""
    total = n * trials
    states = np.full((len(times), total, 3), np.nan)
    observed = np.full((len(times), total, 3), np.nan)
    outcome, apsides = [None] * total, [None] * total
    t_end, final, n_steps, bias = np.zeros(total), np.zeros((total, 3)), np.zeros(total, np.int64), np.zeros(total)
    for k, members, trial, shared, observe in parts:
        m = len(members)
        idx, dirs, tev, sev = trial.events
        terminal_index = int(idx[-1]) if trial.status == 1 else None
        members_table = trial_table(table, members, trial.bias)
        # a trial stopped by a contact: the touching pair's outcome is "contact", as in the engine's runs
        touching = (_touching(trial.y_final, members_table, np.full(m, -1, np.int64))
                    if terminal_index is not None and terminal_index >= EVENTS_PER_VEHICLE * m else ())
        outs = _outcome_of(idx, terminal_index, m, touching)
        block = trial.samples.reshape(len(times), m, 3)
        obs = _observe(times, trial.samples, members_table, shared, observe, m)
        for j, i in enumerate(members):
            col = (k - first_trial) * n + i
            states[:, col], observed[:, col] = block[:, j], obs[:, j]
            outcome[col], t_end[col], n_steps[col], bias[col] = outs[j], trial.t_final, trial.n_steps, trial.bias[j]
            final[col] = trial.y_final[3 * j:3 * j + 3]
            apsides[col] = _apsides(idx, dirs, tev, sev, j)
    run = Run(times, states, observed, outcome, t_end, final, apsides, n_steps, coupling="per-vehicle")
    return Ensemble(run, np.repeat(np.arange(first_trial, first_trial + trials), n), np.tile(np.arange(n), trials),
                    bias)


def trial_table(table, members, bias):
    """The parameter table of a trial's system, with its drawn imbalances."""
    table = table[members].copy()
    table[:, BIAS] = bias
    return table


def _tiled(det: Run, n: int, trials: int, first_trial: int, bias) -> Ensemble:
    """The deterministic run repeated for every trial (no noise)."""
    reps = lambda a: np.concatenate([a] * trials, axis=1)
    run = Run(det.times, reps(det.states), reps(det.observed), det.outcome * trials, np.tile(det.t_end, trials),
              np.concatenate([det.final] * trials), det.apsides * trials, np.tile(det.n_steps, trials),
              det.contacts, None, det.coupling, det.contact_events)
    return Ensemble(run, np.repeat(np.arange(first_trial, first_trial + trials), n), np.tile(np.arange(n), trials),
                    np.tile(bias, trials))
