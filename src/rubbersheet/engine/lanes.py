"""DOP853 for a batch of independent lone vehicles, several runs in lock-step (numba).

:func:`rubbersheet.engine.dop853.integrate_batch` integrates one run after
another; a lone car's state has three components, too few for the CPU's
vector units. Here ``LANES`` runs advance together, one trial step each per
pass, with every array laid out ``[..., component, lane]``: the stages, the
right-hand side and the error norm are loops over the lanes that LLVM
vectorises (4 doubles an AVX2 instruction). Each lane keeps its own time, step
size and step control; a lane whose run ends takes the next run of its share
of the batch, so the lanes stay busy.

The arithmetic is that of :func:`rubbersheet.engine.dop853.integrate`, in the
same order, and its step control (``before_trial``, ``after_trial``,
``next_step``) is the same code: the results are identical, bit for bit, to
the one-run-at-a-time integrator (tests/engine/test_lanes.py). An accepted step in
which an event function changes sign or a sample time falls is handed, for
that lane alone, to the one-run code (``dop853._accept_step``: dense output,
root finding, the event log and the samples); so are the start of a run
(``HINIT``) and the events at its first point.

The caller supplies, as compile-time arguments (numba then caches the entry
point that names them, engine.builtin):

* ``rhs(t, y, shared, run, dydt)`` and ``events(t, y, shared, run, out)``:
  the one-run right-hand side and events, as for dop853.integrate;
* ``lane_rhs(t, y, shared, params, columns, dydt, scratch)``: the same
  right-hand side for all lanes at once, t (nl,), y and dydt (n, nl),
  ``params`` the lanes' parameter rows one after another (nl * NP),
  ``columns`` the same as (NP, nl), ``scratch`` (3, nl);
* ``lane_events(y, shared, columns, out)``: the events of all lanes, out (ne, nl).

Lanes whose run has ended compute on their last state until they are given a
new one; their results are not used.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .dop853 import A, B, C, E3, E5, N_STAGES, _accept_step, after_trial, before_trial, next_step, scratch
from .dopri import _as_vector, _hinit, _resize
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


@nb.njit(cache=True, error_model="numpy", inline="always")
def _finish(r, l, status, t, y, isamp, counts, logs, scal_i, t_final, y_final, ix, dr, tm, st):
    """Store the results of run r from lane l (dopri._store's layout)."""
    n_logged = counts[3, l]
    for i in range(y.shape[0]):
        y_final[r, i] = y[i, l]
    t_final[r] = t
    scal_i[r, 0] = isamp
    scal_i[r, 1] = status
    scal_i[r, 2] = n_logged
    scal_i[r, 3] = counts[0, l]
    scal_i[r, 4] = counts[1, l]
    scal_i[r, 5] = counts[2, l]
    ix[r], dr[r], tm[r], st[r] = _resize(logs[0][l], logs[1][l], logs[2][l], logs[3][l], n_logged, n_logged)


@nb.njit(error_model="numpy", inline="always")
def integrate_lanes(rhs, lane_rhs, events, lane_events, lo, hi, y0s, t0, t_end, shared, runs, sample_times,
                    rtol, atol, terminal, max_steps, event_tol, first_step, samples, scal_i, t_final,
                    y_final, ix, dr, tm, st):
    """Runs lo..hi-1 of a batch, written into the batch's result arrays
    (dopri._batch_out: samples, scal_i, t_final, y_final and the per-run
    event-log lists); the arguments and results as dop853.integrate_batch."""
    n = y0s.shape[1]
    ne = terminal.size
    ns = sample_times.size
    nl = min(LANES, hi - lo)
    if nl <= 0:
        return
    atol_v = _as_vector(atol, n)
    rtol_v = _as_vector(rtol, n)
    d = 1.0 if t_end >= t0 else -1.0
    hmax = abs(t_end - t0)

    y = np.empty((n, nl))
    ynew = np.empty((n, nl))
    ytmp = np.empty((n, nl))
    k = np.empty((N_STAGES + 1, n, nl))
    g_old = np.empty((ne, nl))
    g_new = np.empty((ne, nl))
    params = np.empty(nl * NP)
    columns = np.empty((NP, nl))
    rhs_scratch = np.empty((3, nl))
    y_flat, ynew_flat, ytmp_flat = y.reshape(n * nl), ynew.reshape(n * nl), ytmp.reshape(n * nl)
    k_flat = k.reshape((N_STAGES + 1, n * nl))
    h_flat = np.empty(n * nl)  # each lane's h, once per component
    acc5, acc3 = np.empty(n * nl), np.empty(n * nl)
    t = np.empty(nl)
    h = np.empty(nl)
    t_stage = np.empty(nl)
    facold = np.empty(nl)
    err = np.empty(nl)
    err5, err3 = np.empty(nl), np.empty(nl)
    finite = np.empty(nl, np.bool_)
    run_of = np.full(nl, -1, np.int64)
    active = np.zeros(nl, np.bool_)
    last = np.zeros(nl, np.bool_)
    reject = np.zeros(nl, np.bool_)
    isamp = np.zeros(nl, np.int64)
    counts = np.zeros((4, nl), np.int64)  # n_steps, n_rejected, n_rhs_evals, n_logged
    empty_log = _resize(np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0), np.empty((0, n)), 0, 0)
    logs = ([empty_log[0]] * nl, [empty_log[1]] * nl, [empty_log[2]] * nl, [empty_log[3]] * nl)

    # one run's arrays, for the steps handed to the one-run code
    y1 = np.empty(n)
    ynew1, ytmp1, k1, rc1, g_old1, g_new1, gtmp1, fired_j, fired_s, fired_t = scratch(n, ne)

    next_run = lo
    n_active = 0
    while True:
        for l in range(nl):  # give idle lanes the next runs
            while not active[l] and next_run < hi:
                r = next_run
                next_run += 1
                run = runs[r]
                for q in range(NP):
                    params[NP * l + q] = run[q]
                    columns[q, l] = run[q]
                for i in range(n):
                    y[i, l] = y0s[r, i]
                    y1[i] = y0s[r, i]
                counts[:, l] = 0
                logs[0][l], logs[1][l], logs[2][l], logs[3][l] = _resize(
                    empty_log[0], empty_log[1], empty_log[2], empty_log[3], 0, 16)
                isamp[l] = 0
                while isamp[l] < ns and (sample_times[isamp[l]] - t0) * d <= 0.0:
                    for i in range(n):
                        samples[r, isamp[l], i] = y1[i]
                    isamp[l] += 1
                t[l] = t0
                status = 0
                if hmax > 0.0:
                    rhs(t0, y1, shared, run, k1[0])
                    counts[2, l] = 1
                    ok = True
                    for i in range(n):
                        ok = ok and math.isfinite(y1[i]) and math.isfinite(k1[0, i])
                    if ok:
                        if ne > 0:
                            events(t0, y1, shared, run, g_old1)
                            for j in range(ne):
                                g_old[j, l] = g_old1[j]
                        if first_step > 0.0:
                            h[l] = d * min(first_step, hmax)
                        else:
                            h[l] = _hinit(rhs, t0, y1, d, k1[0], hmax, atol_v, rtol_v, shared, run, ynew1,
                                          k1[1], 8.0)
                            counts[2, l] += 1
                        for i in range(n):
                            k[0, i, l] = k1[0, i]
                        facold[l] = 1e-4
                        reject[l] = False
                        run_of[l] = r
                        active[l] = True
                        n_active += 1
                        continue
                    status = -2
                _finish(r, l, status, t0, y, isamp[l], counts, logs, scal_i, t_final, y_final, ix, dr, tm, st)
        if n_active == 0:
            break

        for l in range(nl):
            if active[l]:
                status, h[l], last[l] = before_trial(t[l], h[l], t_end, d, counts[0, l] + counts[1, l],
                                                     max_steps)
                if status != 0:
                    _finish(run_of[l], l, status, t[l], y, isamp[l], counts, logs, scal_i, t_final, y_final,
                            ix, dr, tm, st)
                    active[l] = False
                    n_active -= 1

        for i in range(n):
            for l in range(nl):
                h_flat[i * nl + l] = h[l]
        for s in range(1, N_STAGES):
            _combine(y_flat, k_flat, A[s, :s], h_flat, acc5, ytmp_flat)
            for l in range(nl):
                t_stage[l] = t[l] + C[s] * h[l]
            lane_rhs(t_stage, ytmp, shared, params, columns, k[s], rhs_scratch)
        _combine(y_flat, k_flat, B, h_flat, acc5, ynew_flat)
        _error_norms(y, ynew, k_flat, h, atol_v, rtol_v, acc5, acc3, err5, err3, finite, err)
        for l in range(nl):
            t_stage[l] = t[l] + h[l]
        lane_rhs(t_stage, ynew, shared, params, columns, k[N_STAGES], rhs_scratch)  # FSAL, all lanes
        if ne > 0:
            lane_events(ynew, shared, columns, g_new)

        for l in range(nl):
            if not active[l]:
                continue
            counts[2, l] += N_STAGES - 1
            e = err[l]
            if e <= 1.0:  # the FSAL stage counts, and must be finite, only here
                counts[2, l] += 1
                for i in range(n):
                    if not math.isfinite(k[N_STAGES, i, l]):
                        e = np.inf
            accepted, h[l], h_new = after_trial(e, h[l], facold[l])
            if not accepted:
                counts[1, l] += 1
                reject[l] = True
                continue
            facold[l] = max(e, 1e-4)
            counts[0, l] += 1
            t_new = t_end if last[l] else t[l] + h[l]
            r = run_of[l]
            if (isamp[l] < ns and (sample_times[isamp[l]] - t_new) * d <= 0.0) or (
                    ne > 0 and _sign_change(g_old, g_new, l)):
                for i in range(n):
                    y1[i] = y[i, l]
                    ynew1[i] = ynew[i, l]
                    for j in range(N_STAGES + 1):
                        k1[j, i] = k[j, i, l]
                for j in range(ne):
                    g_old1[j] = g_old[j, l]
                stop, t[l], isamp[l], counts[3, l], nd, logs[0][l], logs[1][l], logs[2][l], logs[3][l] = \
                    _accept_step(rhs, events, t[l], t_new, h[l], d, y1, ynew1, k1, N_STAGES, rc1, shared,
                                 runs[r], ytmp1, g_old1, g_new1, gtmp1, fired_j, fired_s, fired_t, terminal,
                                 event_tol, sample_times, samples[r], isamp[l], logs[0][l], logs[1][l],
                                 logs[2][l], logs[3][l], counts[3, l])
                counts[2, l] += nd
                for i in range(n):
                    y[i, l] = y1[i]
                    k[0, i, l] = k1[0, i]
                for j in range(ne):
                    g_old[j, l] = g_old1[j]
                if stop:
                    _finish(r, l, 1, t[l], y, isamp[l], counts, logs, scal_i, t_final, y_final, ix, dr, tm, st)
                    active[l] = False
                    n_active -= 1
                    continue
            else:
                t[l] = t_new
                for i in range(n):
                    y[i, l] = ynew[i, l]
                    k[0, i, l] = k[N_STAGES, i, l]
                for j in range(ne):
                    g_old[j, l] = g_new[j, l]
            if last[l]:
                _finish(r, l, 0, t[l], y, isamp[l], counts, logs, scal_i, t_final, y_final, ix, dr, tm, st)
                active[l] = False
                n_active -= 1
                continue
            h[l] = next_step(h[l], h_new, reject[l], d, hmax)
            reject[l] = False
