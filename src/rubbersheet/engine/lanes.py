"""DOP853 and DOPRI5 for a batch of independent lone vehicles, several runs in lock-step (numba).

:func:`rubbersheet.engine.dop853.integrate_batch` integrates one run after
another; a lone car's state has three components, too few for the CPU's
vector units. Here ``LANES`` runs advance together, one trial step each per
pass, with every array laid out ``[..., component, lane]``: the stages, the
right-hand side and the error norm are loops over the lanes that LLVM
vectorises (4 doubles an AVX2 instruction). Each lane keeps its own time, step
size and step control; a lane whose run ends takes the next run of its share
of the batch, so the lanes stay busy.

The arithmetic is that of :func:`rubbersheet.engine.dop853.integrate` (or
:func:`rubbersheet.engine.dopri.integrate`), in the same order, and its
step control (``before_trial``, ``after_trial``, ``next_step``) is the same
code: the results are identical, bit for bit, to the one-run-at-a-time
integrator (tests/engine/test_lanes.py). An accepted step in
which an event function changes sign or a sample time falls is handed, for
that lane alone, to the one-run code (``_accept_step``: dense output,
root finding, the event log and the samples); so are the start of a run
(``HINIT``) and the events at its first point.

The work is in three closures, each compiled once and called by
:func:`integrate_lanes` (engine.builtin makes them, and numba caches them
with the entry point that names them):

* ``make_start_lane(rhs, events)``: a run's start in a lane;
* ``make_lane_steps(lane_rhs, lane_events, trial_step, ...)``: the trial
  steps of all lanes (:func:`trial_step_dop853` or :func:`trial_step_dopri5`)
  and their step control, until a lane needs the caller (its step handed
  over or its run ended); it allocates nothing and runs without numba's
  reference counting;
* ``make_accept_handed_over(rhs, events, accept_step, fsal)``: the
  handed-over steps;

with ``rhs(t, y, shared, run, dydt)`` and ``events(t, y, shared, run, out)``
the one-run right-hand side and events, as for dop853.integrate;
``lane_rhs(t, y, shared, params, columns, dydt, scratch)`` the same
right-hand side for all lanes at once, t (nl,), y and dydt (n, nl),
``params`` the lanes' parameter rows one after another (nl * NP),
``columns`` the same as (NP, nl), ``scratch`` (3, nl); and
``lane_events(y, shared, columns, out)`` the events of all lanes, out (ne, nl).
Each lane's scalars are columns of three small tables (``ints``, ``floats``,
``flags``; their rows named below).

Lanes whose run has ended compute on their last state until they are given a
new one; their results are not used.

Split so, DOP853's lanes compile in about 88 s instead of about 115 s and
run 4-7 % slower than the single function of 188 lines they replace (the
whole pass inlined; docs/performance.md); every split measured, inlined or
not, cost about as much. DOPRI5's batch, the integrator inlined into a
``prange`` before, compiled in about 6 minutes; in lanes, in about 2.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from . import kernels
from .dop853 import A, B, C, E3, E5, N_STAGES, before_trial, next_step
from .dopri import (A21, A31, A32, A41, A42, A43, A51, A52, A53, A54, A61, A62, A63, A64, A65, A71, A73, A74,
                    A75, A76, C2, C3, C4, C5, E1, E4, E6, E7, _as_vector, _batch_out, _batch_result, _hinit,
                    _resize)
from .dopri import E3 as E3_5
from .dopri import E5 as E5_5
from .layout import NP

LANES = 16  # runs in lock-step: four AVX2 vectors of doubles (against 8 and 32: docs/performance.md)
CHUNK_RUNS = 128  # runs in a share of a batch: the lanes idle for about half a run at its end (3 %)
MIN_CHUNKS = 8  # shares of a smaller batch, for the threads


@nb.njit(cache=True)
def n_chunks(n_runs):
    """Number of shares of a batch of n_runs: about CHUNK_RUNS runs each, at
    least MIN_CHUNKS (for the threads; numba's thread count is not read here:
    that would keep the entry point out of the cache), none under LANES runs."""
    return max(1, min(n_runs // LANES, max(MIN_CHUNKS, n_runs // CHUNK_RUNS)))


@nb.njit(cache=True, error_model="numpy", inline="always")
def _combine(y, k, rows, h, acc, out):
    """out[m] = y[m] + h[m] sum_j rows[j] k[j, m], summed in j order (as
    dop853._stage), over the flat index m = component * nl + lane: loops of
    3 nl, long enough for the vector units (``rows``: the tableau row; h each
    lane's step repeated per component; ``acc`` scratch)."""
    nm = y.size
    for m in range(nm):
        acc[m] = 0.0
    for j in range(rows.size):
        a = rows[j]
        for m in range(nm):
            acc[m] += a * k[j, m]
    for m in range(nm):
        out[m] = y[m] + h[m] * acc[m]


@nb.njit(cache=True, error_model="numpy", inline="always")
def _error_norms(y, ynew, k, h, atol, rtol, acc5, acc3, err5, err3, finite, err):
    """dop853._error_norm of every lane into err (nl,): y, ynew (n, nl), k and
    the scratch acc5, acc3 flat as in :func:`_combine`; err5, err3, finite
    scratch (nl,)."""
    n, nl = y.shape
    for m in range(n * nl):
        acc5[m] = 0.0
        acc3[m] = 0.0
    for j in range(N_STAGES):
        c5 = E5[j]
        c3 = E3[j]
        for m in range(n * nl):
            acc5[m] += c5 * k[j, m]
            acc3[m] += c3 * k[j, m]
    for l in range(nl):
        err5[l] = 0.0
        err3[l] = 0.0
        finite[l] = True
    for i in range(n):
        for l in range(nl):
            sk = atol[i] + rtol[i] * max(abs(y[i, l]), abs(ynew[i, l]))
            e5 = acc5[i * nl + l]
            e3 = acc3[i * nl + l]
            err5[l] += (e5 / sk) ** 2 if e5 != 0.0 else 0.0  # (atol = 0 and a component identically 0: 0/0)
            err3[l] += (e3 / sk) ** 2 if e3 != 0.0 else 0.0
            finite[l] = finite[l] and math.isfinite(ynew[i, l])
    for l in range(nl):
        deno = err5[l] + 0.01 * err3[l]
        if not finite[l]:
            err[l] = np.inf
        elif deno <= 0.0:
            err[l] = 0.0
        else:
            err[l] = abs(h[l]) * err5[l] / math.sqrt(n * deno)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _sign_change(g_old, g_new, l):
    """Whether any event function of lane l crosses zero in the step (the
    test of dopri's accept_step)."""
    for j in range(g_old.shape[0]):
        go = g_old[j, l]
        gn = g_new[j, l]
        if (go < 0.0 and gn >= 0.0) or (go > 0.0 and gn <= 0.0):
            return True
    return False


# Each lane's integers, floats and flags: one row each, a column a lane.
N_STEPS, N_REJECTED, N_EVALS, N_LOGGED, ISAMP, RUN_OF, STATUS = range(7)
T, H, H_NEW, FACOLD, T_STAGE, ERR, ERR5, ERR3 = range(8)
ACTIVE, LAST, REJECT, FINITE, HANDED_OVER, ENDED = range(6)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _finish(l, status, t, y, ints, logs, scal_i, t_final, y_final, ix, dr, tm, st):
    """Store the results of lane l's run (dopri._store's layout)."""
    r = ints[RUN_OF, l]
    n_logged = ints[N_LOGGED, l]
    for i in range(y.shape[0]):
        y_final[r, i] = y[i, l]
    t_final[r] = t
    scal_i[r, 0] = ints[ISAMP, l]
    scal_i[r, 1] = status
    scal_i[r, 2] = n_logged
    scal_i[r, 3] = ints[N_STEPS, l]
    scal_i[r, 4] = ints[N_REJECTED, l]
    scal_i[r, 5] = ints[N_EVALS, l]
    ix[r], dr[r], tm[r], st[r] = _resize(logs[0][l], logs[1][l], logs[2][l], logs[3][l], n_logged, n_logged)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _end(l, status, flags, ints):
    """Lane l's run has ended with this status (its results are stored by
    :func:`integrate_lanes` before the lane takes another run)."""
    flags[ACTIVE, l] = False
    flags[ENDED, l] = True
    ints[STATUS, l] = status


@nb.njit(cache=True, error_model="numpy", inline="always")
def _prepare_trial(l, t_end, d, max_steps, floats, flags, ints):
    """dop853's before_trial for lane l's next trial step; a run it stops ends."""
    status, floats[H, l], flags[LAST, l] = before_trial(floats[T, l], floats[H, l], t_end, d,
                                                        ints[N_STEPS, l] + ints[N_REJECTED, l], max_steps)
    if status != 0:
        _end(l, status, flags, ints)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _close_step(l, t_end, d, hmax, max_steps, floats, flags, ints):
    """After lane l's accepted step: its run ends at t_end, or it takes the
    next step size (dop853's next_step, from H_NEW) and prepares the trial."""
    if flags[LAST, l]:
        _end(l, 0, flags, ints)
        return
    floats[H, l] = next_step(floats[H, l], floats[H_NEW, l], flags[REJECT, l], d, hmax)
    flags[REJECT, l] = False
    _prepare_trial(l, t_end, d, max_steps, floats, flags, ints)


def make_start_lane(rhs, events, order):
    """``start_lane``: a run's start in a lane, for this right-hand side,
    these events and the method's ``order`` (HINIT's first step); a closure,
    compiled once and called (inlined, it made the lanes 4-5 % slower,
    docs/performance.md)."""

    @nb.njit(cache=True, error_model="numpy")
    @kernels.named(f"{kernels.short_name(rhs)}_order{order:g}")
    def start_lane(l, r, y0s, t0, t_end, hmax, d, first_step, max_steps, shared, runs, sample_times, atol_v, rtol_v,
                   samples, params, columns, y, y1, k, k1, ynew1, g_old, g_old1, floats, flags, ints, logs, empty_log):
        """Load run r into lane l and take its first point as dop853.integrate
        does (the samples at t0, the right-hand side, the events, HINIT,
        before_trial); the lane runs, or its run ends there (0: an empty
        interval, -2: a state or slope that is not finite)."""
        n, ne, ns = y.shape[0], g_old.shape[0], sample_times.size
        run = runs[r]
        for q in range(NP):
            params[NP * l + q] = run[q]
            columns[q, l] = run[q]
        for i in range(n):
            y[i, l] = y0s[r, i]
            y1[i] = y0s[r, i]
        ints[:, l] = 0
        ints[RUN_OF, l] = r
        logs[0][l], logs[1][l], logs[2][l], logs[3][l] = _resize(empty_log[0], empty_log[1], empty_log[2],
                                                                 empty_log[3], 0, 16)
        while ints[ISAMP, l] < ns and (sample_times[ints[ISAMP, l]] - t0) * d <= 0.0:
            for i in range(n):
                samples[r, ints[ISAMP, l], i] = y1[i]
            ints[ISAMP, l] += 1
        floats[T, l] = t0
        if hmax <= 0.0:
            return _end(l, 0, flags, ints)
        rhs(t0, y1, shared, run, k1[0])
        ints[N_EVALS, l] = 1
        for i in range(n):
            if not (math.isfinite(y1[i]) and math.isfinite(k1[0, i])):
                return _end(l, -2, flags, ints)
        if ne > 0:
            events(t0, y1, shared, run, g_old1)
            for j in range(ne):
                g_old[j, l] = g_old1[j]
        if first_step > 0.0:
            floats[H, l] = d * min(first_step, hmax)
        else:
            floats[H, l] = _hinit(rhs, t0, y1, d, k1[0], hmax, atol_v, rtol_v, shared, run, ynew1, k1[1], order)
            ints[N_EVALS, l] += 1
        for i in range(n):
            k[0, i, l] = k1[0, i]
        floats[FACOLD, l] = 1e-4
        flags[ACTIVE, l], flags[REJECT, l] = True, False
        _prepare_trial(l, t_end, d, max_steps, floats, flags, ints)
    return start_lane


@nb.njit(cache=True, error_model="numpy", inline="always")
def trial_step_dop853(lane_rhs, lane_events, floats, flags, y, ynew, ytmp, k, y_flat, ynew_flat, ytmp_flat,
                      k_flat, h_flat, acc5, acc3, g_new, shared, params, columns, rhs_scratch, atol_v, rtol_v):
    """One DOP853 trial step of every lane (dop853's stages, error norm, FSAL
    stage and the events at the step's end), into ynew, k, the ERR row and
    g_new (``*_flat``: y, ynew, ytmp and k flat over component and lane)."""
    n, nl = y.shape
    t, h, t_stage = floats[T], floats[H], floats[T_STAGE]
    for i in range(n):
        for l in range(nl):
            h_flat[i * nl + l] = h[l]
    for s in range(1, N_STAGES):
        _combine(y_flat, k_flat, A[s, :s], h_flat, acc5, ytmp_flat)
        for l in range(nl):
            t_stage[l] = t[l] + C[s] * h[l]
        lane_rhs(t_stage, ytmp, shared, params, columns, k[s], rhs_scratch)
    _combine(y_flat, k_flat, B, h_flat, acc5, ynew_flat)
    _error_norms(y, ynew, k_flat, h, atol_v, rtol_v, acc5, acc3, floats[ERR5], floats[ERR3], flags[FINITE],
                 floats[ERR])
    for l in range(nl):
        t_stage[l] = t[l] + h[l]
    lane_rhs(t_stage, ynew, shared, params, columns, k[N_STAGES], rhs_scratch)  # FSAL, all lanes
    if g_new.shape[0] > 0:
        lane_events(ynew, shared, columns, g_new)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _error_norms_dopri5(y, ynew, k, h, atol, rtol, err):
    """dopri._error_norm of every lane into err (nl,), in its order of operations."""
    n, nl = y.shape
    for l in range(nl):
        err[l] = 0.0
    for i in range(n):
        for l in range(nl):
            sk = atol[i] + rtol[i] * max(abs(y[i, l]), abs(ynew[i, l]))
            ei = h[l] * (E1 * k[0, i, l] + E3_5 * k[2, i, l] + E4 * k[3, i, l] + E5_5 * k[4, i, l]
                         + E6 * k[5, i, l] + E7 * k[6, i, l])
            if ei != 0.0:  # (atol = 0 and a component identically 0: 0/0)
                err[l] += (ei / sk) ** 2
            if not (math.isfinite(ynew[i, l]) and math.isfinite(k[6, i, l])):
                err[l] = np.inf
    for l in range(nl):
        err[l] = math.sqrt(err[l] / n)


@nb.njit(cache=True, error_model="numpy", inline="always")
def trial_step_dopri5(lane_rhs, lane_events, floats, flags, y, ynew, ytmp, k, y_flat, ynew_flat, ytmp_flat,
                      k_flat, h_flat, acc5, acc3, g_new, shared, params, columns, rhs_scratch, atol_v, rtol_v):
    """One DOPRI5 trial step of every lane (dopri._stages, each stage's sum
    written as there, and its error norm), into ynew, k, the ERR row and
    g_new; the arguments as :func:`trial_step_dop853`'s."""
    n, nl = y.shape
    t, h, t_stage = floats[T], floats[H], floats[T_STAGE]
    nm = n * nl
    for i in range(n):
        for l in range(nl):
            h_flat[i * nl + l] = h[l]
    k0, k1, k2, k3, k4, k5 = k_flat[0], k_flat[1], k_flat[2], k_flat[3], k_flat[4], k_flat[5]
    for m in range(nm):
        ytmp_flat[m] = y_flat[m] + h_flat[m] * A21 * k0[m]
    for l in range(nl):
        t_stage[l] = t[l] + C2 * h[l]
    lane_rhs(t_stage, ytmp, shared, params, columns, k[1], rhs_scratch)
    for m in range(nm):
        ytmp_flat[m] = y_flat[m] + h_flat[m] * (A31 * k0[m] + A32 * k1[m])
    for l in range(nl):
        t_stage[l] = t[l] + C3 * h[l]
    lane_rhs(t_stage, ytmp, shared, params, columns, k[2], rhs_scratch)
    for m in range(nm):
        ytmp_flat[m] = y_flat[m] + h_flat[m] * (A41 * k0[m] + A42 * k1[m] + A43 * k2[m])
    for l in range(nl):
        t_stage[l] = t[l] + C4 * h[l]
    lane_rhs(t_stage, ytmp, shared, params, columns, k[3], rhs_scratch)
    for m in range(nm):
        ytmp_flat[m] = y_flat[m] + h_flat[m] * (A51 * k0[m] + A52 * k1[m] + A53 * k2[m] + A54 * k3[m])
    for l in range(nl):
        t_stage[l] = t[l] + C5 * h[l]
    lane_rhs(t_stage, ytmp, shared, params, columns, k[4], rhs_scratch)
    for m in range(nm):
        ytmp_flat[m] = y_flat[m] + h_flat[m] * (A61 * k0[m] + A62 * k1[m] + A63 * k2[m] + A64 * k3[m]
                                                + A65 * k4[m])
    for l in range(nl):
        t_stage[l] = t[l] + h[l]
    lane_rhs(t_stage, ytmp, shared, params, columns, k[5], rhs_scratch)
    for m in range(nm):
        ynew_flat[m] = y_flat[m] + h_flat[m] * (A71 * k0[m] + A73 * k2[m] + A74 * k3[m] + A75 * k4[m]
                                                + A76 * k5[m])
    lane_rhs(t_stage, ynew, shared, params, columns, k[6], rhs_scratch)
    _error_norms_dopri5(y, ynew, k, h, atol_v, rtol_v, floats[ERR])
    if g_new.shape[0] > 0:
        lane_events(ynew, shared, columns, g_new)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _step_control(after_trial, fsal, trial_evals, t_end, d, hmax, max_steps, floats, flags, ints, y, ynew, k, g_old,
                  g_new, sample_times):
    """Accept or reject every running lane's trial step (dop853's step
    control). An accepted step in which a sample falls or an event function
    changes sign is flagged HANDED_OVER, its next size in H_NEW (for
    ``accept_handed_over``); any other step advances the lane, or not, and
    prepares its next trial."""
    for l in range(y.shape[1]):
        flags[HANDED_OVER, l] = False
        if not flags[ACTIVE, l]:
            continue
        ints[N_EVALS, l] += trial_evals
        e = floats[ERR, l]
        if trial_evals < fsal and e <= 1.0:  # (DOP853) the FSAL stage counts, and must be finite, only here
            ints[N_EVALS, l] += 1
            for i in range(y.shape[0]):
                if not math.isfinite(k[fsal, i, l]):
                    e = np.inf
        accepted, floats[H, l], floats[H_NEW, l] = after_trial(e, floats[H, l], floats[FACOLD, l])
        if not accepted:
            ints[N_REJECTED, l] += 1
            flags[REJECT, l] = True
            _prepare_trial(l, t_end, d, max_steps, floats, flags, ints)
            continue
        floats[FACOLD, l] = max(e, 1e-4)
        ints[N_STEPS, l] += 1
        t_new = t_end if flags[LAST, l] else floats[T, l] + floats[H, l]
        i_sample = ints[ISAMP, l]
        if (i_sample < sample_times.size and (sample_times[i_sample] - t_new) * d <= 0.0) or (
                g_old.shape[0] > 0 and _sign_change(g_old, g_new, l)):
            flags[HANDED_OVER, l] = True
            continue
        floats[T, l] = t_new
        for i in range(y.shape[0]):
            y[i, l] = ynew[i, l]
            k[0, i, l] = k[fsal, i, l]
        for j in range(g_old.shape[0]):
            g_old[j, l] = g_new[j, l]
        _close_step(l, t_end, d, hmax, max_steps, floats, flags, ints)


def make_lane_steps(lane_rhs, lane_events, trial_step, after_trial, fsal, trial_evals):
    """``lane_steps``: trial steps of every lane and their step control, for
    this right-hand side and these events of the lanes, until a lane needs
    the caller (a closure compiled once and called, without numba's
    reference counting: it allocates nothing). The method: its
    ``trial_step`` (:func:`trial_step_dop853`, :func:`trial_step_dopri5`),
    its ``after_trial``, the stage ``fsal`` that is f(t + h, y_new), and the
    right-hand sides a trial counts (DOP853's FSAL stage counts only once its
    trial passes: ``trial_evals < fsal``)."""

    @nb.njit(cache=True, error_model="numpy", _nrt=False)
    @kernels.named(kernels.short_name(trial_step))
    def lane_steps(t_end, d, hmax, max_steps, floats, flags, ints, y, ynew, ytmp, k, y_flat, ynew_flat, ytmp_flat,
                   k_flat, h_flat, acc5, acc3, g_old, g_new, shared, params, columns, rhs_scratch, atol_v, rtol_v,
                   sample_times):
        """Step until a lane's step is HANDED_OVER, a run has ENDED or no lane runs."""
        while True:
            trial_step(lane_rhs, lane_events, floats, flags, y, ynew, ytmp, k, y_flat, ynew_flat, ytmp_flat,
                       k_flat, h_flat, acc5, acc3, g_new, shared, params, columns, rhs_scratch, atol_v, rtol_v)
            _step_control(after_trial, fsal, trial_evals, t_end, d, hmax, max_steps, floats, flags, ints, y, ynew, k,
                          g_old, g_new, sample_times)
            for l in range(y.shape[1]):
                if flags[HANDED_OVER, l] or flags[ENDED, l]:
                    return
            running = False
            for l in range(y.shape[1]):
                running |= flags[ACTIVE, l]
            if not running:
                return
    return lane_steps


def make_accept_handed_over(rhs, events, accept_step, fsal):
    """``accept_handed_over``: the lanes' accepted steps that were handed
    over, each through the method's one-run ``accept_step``
    (dopri.make_accept_step) with ``k[fsal]`` = f(t + h, y_new), for this
    right-hand side and these events (a closure, compiled once and called)."""

    @nb.njit(cache=True, error_model="numpy")
    @kernels.named(f"fsal{fsal}")
    def accept_handed_over(t_end, d, hmax, max_steps, floats, flags, ints, y, ynew, k, g_old, shared, runs, terminal,
                           event_tol, sample_times, samples, logs, y1, ynew1, k1, rc1, ytmp1, g_old1, g_new1, gtmp1,
                           fired_j, fired_s, fired_t):
        """Each HANDED_OVER lane's step through the one-run accept_step (dense
        output, root finding, the event log, the samples), the lane updated
        from it: a terminal event ends the run, otherwise the step closes."""
        n, ne = y.shape[0], g_old.shape[0]
        for l in range(y.shape[1]):
            if not flags[HANDED_OVER, l]:
                continue
            r = ints[RUN_OF, l]
            for i in range(n):
                y1[i] = y[i, l]
                ynew1[i] = ynew[i, l]
                for j in range(fsal + 1):
                    k1[j, i] = k[j, i, l]
            for j in range(ne):
                g_old1[j] = g_old[j, l]
            t_new = t_end if flags[LAST, l] else floats[T, l] + floats[H, l]
            (stop, floats[T, l], ints[ISAMP, l], ints[N_LOGGED, l], nd, logs[0][l], logs[1][l], logs[2][l],
             logs[3][l]) = accept_step(rhs, events, floats[T, l], t_new, floats[H, l], d, y1, ynew1, k1, fsal,
                                        rc1, shared, runs[r], ytmp1, g_old1, g_new1, gtmp1, fired_j, fired_s,
                                        fired_t, terminal, event_tol, sample_times, samples[r], ints[ISAMP, l],
                                        logs[0][l], logs[1][l], logs[2][l], logs[3][l], ints[N_LOGGED, l])
            ints[N_EVALS, l] += nd
            for i in range(n):
                y[i, l] = y1[i]
                k[0, i, l] = k1[0, i]
            for j in range(ne):
                g_old[j, l] = g_old1[j]
            if stop:
                _end(l, 1, flags, ints)
            else:
                _close_step(l, t_end, d, hmax, max_steps, floats, flags, ints)
    return accept_handed_over


@nb.njit(error_model="numpy", inline="always")
def integrate_lanes(start_lane, lane_steps, accept_handed_over, scratch, n_k, lo, hi, y0s, t0, t_end, shared, runs,
                    sample_times, rtol, atol, terminal, max_steps, event_tol, first_step, samples, scal_i, t_final,
                    y_final, ix, dr, tm, st):
    """Runs lo..hi-1 of a batch, written into the batch's result arrays
    (dopri._batch_out: samples, scal_i, t_final, y_final and the per-run
    event-log lists); the arguments and results as dop853.integrate_batch.
    ``start_lane``, ``lane_steps`` and ``accept_handed_over``: this module's
    closures made for the system's right-hand sides, events and method,
    whose one-run work arrays ``scratch(n, ne)`` makes and whose trial step
    has ``n_k`` stages (k[n_k - 1] = f(t + h, y_new))."""
    n, ne, nl = y0s.shape[1], terminal.size, min(LANES, hi - lo)
    if nl <= 0:
        return
    atol_v, rtol_v = _as_vector(atol, n), _as_vector(rtol, n)
    d = 1.0 if t_end >= t0 else -1.0
    hmax = abs(t_end - t0)
    y, ynew, ytmp = np.empty((n, nl)), np.empty((n, nl)), np.empty((n, nl))
    k = np.empty((n_k, n, nl))
    y_flat, ynew_flat, ytmp_flat = y.reshape(n * nl), ynew.reshape(n * nl), ytmp.reshape(n * nl)
    k_flat = k.reshape((n_k, n * nl))
    h_flat, acc5, acc3 = np.empty(n * nl), np.empty(n * nl), np.empty(n * nl)  # h_flat: h once per component
    g_old, g_new = np.empty((ne, nl)), np.empty((ne, nl))
    params, columns, rhs_scratch = np.empty(nl * NP), np.empty((NP, nl)), np.empty((3, nl))
    floats, flags, ints = np.zeros((8, nl)), np.zeros((6, nl), np.bool_), np.zeros((7, nl), np.int64)
    empty_log = _resize(np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0), np.empty((0, n)), 0, 0)
    logs = ([empty_log[0]] * nl, [empty_log[1]] * nl, [empty_log[2]] * nl, [empty_log[3]] * nl)
    y1 = np.empty(n)  # one run's arrays, for the steps handed to the one-run code
    ynew1, ytmp1, k1, rc1, g_old1, g_new1, gtmp1, fired_j, fired_s, fired_t = scratch(n, ne)

    next_run = lo
    while True:
        n_active = 0
        for l in range(nl):  # store the ended runs, give their lanes the next ones
            while True:
                if flags[ENDED, l]:
                    flags[ENDED, l] = False
                    _finish(l, ints[STATUS, l], floats[T, l], y, ints, logs, scal_i, t_final, y_final, ix, dr, tm,
                            st)
                if flags[ACTIVE, l] or next_run >= hi:
                    break
                start_lane(l, next_run, y0s, t0, t_end, hmax, d, first_step, max_steps, shared, runs, sample_times,
                           atol_v, rtol_v, samples, params, columns, y, y1, k, k1, ynew1, g_old, g_old1, floats,
                           flags, ints, logs, empty_log)
                next_run += 1
            n_active += flags[ACTIVE, l]
        if n_active == 0:
            break
        lane_steps(t_end, d, hmax, max_steps, floats, flags, ints, y, ynew, ytmp, k, y_flat, ynew_flat, ytmp_flat,
                   k_flat, h_flat, acc5, acc3, g_old, g_new, shared, params, columns, rhs_scratch, atol_v, rtol_v,
                   sample_times)
        accept_handed_over(t_end, d, hmax, max_steps, floats, flags, ints, y, ynew, k, g_old, shared, runs, terminal,
                           event_tol, sample_times, samples, logs, y1, ynew1, k1, rc1, ytmp1, g_old1, g_new1, gtmp1,
                           fired_j, fired_s, fired_t)


@nb.njit(error_model="numpy", inline="always")
def batch_in_lanes(run_lanes, y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps,
                   event_tol, first_step):
    """The body of a batch entry point of lone vehicles (3 state components a
    run) in lanes, inlined into its ``parallel=True`` caller: the batch in
    shares over the threads (a ``prange``, :func:`n_chunks`), each integrated
    by ``run_lanes(lo, hi, ...)``, an entry point of :func:`integrate_lanes`;
    the arguments and results as dop853.integrate_batch."""
    if y0s.shape[1] != 3:
        raise ValueError("a batch in lanes integrates lone vehicles: 3 state components a run")
    M = y0s.shape[0]
    samples, scal_i, t_final, y_final, ix, dr, tm, st = _batch_out(M, sample_times.size, 3)
    chunks = n_chunks(M)
    for c in nb.prange(chunks):
        run_lanes(c * M // chunks, (c + 1) * M // chunks, y0s, t0, t_end, shared, runs, sample_times, rtol, atol,
                  terminal, max_steps, event_tol, first_step, samples, scal_i, t_final, y_final, ix, dr, tm, st)
    return _batch_result(samples, scal_i, t_final, y_final, ix, dr, tm, st)

