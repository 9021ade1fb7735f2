"""Adaptive Dormand–Prince 5(4) integrator with dense output and events (numba).

Unit-free compiled core, no validation inside: the checked Python entry point
is :func:`solve`. The method, error norm, step-size controller, initial step
and dense output follow Hairer, Norsett & Wanner, *Solving ODEs I*, code
DOPRI5 (FSAL, PI controller with beta = 0.04, safety 0.9, step factors in
[0.2, 10], HINIT, CONTD5 4th-order continuous extension).

Callables (all ``@njit``)
-------------------------
``rhs(t, y, shared, run, dydt) -> None``
    writes dy/dt into ``dydt``. ``y`` and ``dydt`` are C-contiguous float64
    1-D arrays; ``shared`` is any numba-typable value common to all runs
    (typically a tuple of arrays); ``run`` is a float64 1-D array of per-run
    parameters.
``events(t, y, shared, run, out) -> None``
    fills ``out[k]`` for k < n_events = ``terminal.size``. Event k happens
    where ``out[k]`` changes sign within a step: from < 0 to >= 0 is direction
    +1, from > 0 to <= 0 is direction -1 (a 0 at t0 does not fire). The time
    reported is the end, on the "after" side, of a bracket of width
    <= ``event_tol`` found by an Illinois/bisection search on the dense
    output. Sign changes that cancel within one step are not seen. Pass
    :func:`no_events` with an empty ``terminal`` for none.

Core: :func:`integrate` returns the tuple (layout ``RESULT_FIELDS``)::

    (samples (n_samples, n), n_filled, status, t_final, y_final (n,),
     ev_index (L,), ev_dir (L,), ev_time (L,), ev_state (L, n), n_logged,
     n_steps, n_rejected, n_rhs_evals)

``samples[i]`` is the state at ``sample_times[i]`` for ``i < n_filled``; the
rows not reached are NaN. ``sample_times`` must be sorted in the direction of
integration and lie within [t0, t_end] (backward integration, t_end < t0, is
allowed). Event logs hold every event in time order (terminal ones included),
L = n_logged; events at exactly the same time are logged non-terminal first,
then by index, and logging ends with the first terminal event, so with
status 1 the stopping event is ``ev_index[-1]`` at ``t_final`` (state
``y_final``). ``n_steps`` counts accepted steps, ``max_steps`` bounds accepted
plus rejected ones; ``n_rhs_evals`` includes the one of the initial-step
guess. Status codes (``STATUS``): 0 reached t_end, 1 terminal event, -1
max_steps exceeded, -2 step size underflow or non-finite state (y0, f(t0, y0),
or a trial state that stays non-finite as the step shrinks to underflow);
``t_final``/``y_final`` are then the last accepted, finite, state.

The callables must be thread-safe (no writes to ``shared``) for the batch.
Arguments are not checked: ``rtol > 0`` and ``atol >= 0`` (scalars or
length-n arrays), ``event_tol > 0``, sorted ``sample_times`` within the span
(times before t0 get y0, times beyond t_end stay NaN).

Batch: :func:`integrate_batch` runs :func:`integrate` for each row of
``y0s``/``runs``, in shares over threads (:mod:`rubbersheet.engine.threads`), and stacks the results with a leading run
axis; event logs are padded to the largest count over runs (index -1,
direction 0, time and state NaN) with the per-run count in ``n_logged``.
Each run is computed exactly as a lone :func:`integrate` call: results are
bit-identical and independent of the number of threads.

Compile time: every (rhs, events, argument types) combination compiles
``integrate`` (7-9 s on the 2-core development machine, 2026-12-22);
``integrate_batch`` calls that same compiled ``integrate`` (not inlined:
numba would copy, type and lower the whole integrator again in it) and
adds a few seconds more. Pass arrays that
are already C-contiguous float64 (a different layout or dtype, a bool vs int
``terminal``, scalar vs array tolerances each give one more compilation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from . import kernels, threads

# error_model="numpy" everywhere: a float division by zero gives inf/NaN (then
# handled as a non-finite state) instead of raising ZeroDivisionError.
# No cache=True for functions taking rhs/events arguments: their signature
# holds the compiled function's type. A cached entry point passes them a
# kernels.Ref (engine.builtin, spacetime.cached), which numba caches; a
# compiled function passed as a plain value is an address in this process,
# which it would not. The pieces run at every step (the stages, the error,
# the accepted step's bookkeeping) are inline="always", so the step loop is one
# function (called, the runs took about a fifth longer); those run once a
# run or only where an event fires (_COLD: start_run, _hinit, the root finder,
# the event log) are compiled once and called, which takes about a sixth off
# an entry point's compile (docs/performance.md). Helpers with plain signatures
# are cached (cache=True).
_CACHE = False
_INLINE = "always"
_COLD = "never"

STATUS = {
    0: "reached t_end",
    1: "terminal event",
    -1: "max_steps exceeded",
    -2: "step size underflow or non-finite state",
}
RESULT_FIELDS = (
    "samples", "n_filled", "status", "t_final", "y_final", "ev_index", "ev_dir",
    "ev_time", "ev_state", "n_logged", "n_steps", "n_rejected", "n_rhs_evals",
)

# Dormand–Prince 5(4) tableau (c6 = c7 = 1).
C2, C3, C4, C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63, A64, A65 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
A71, A73, A74, A75, A76 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
# Error estimate: 5th- minus 4th-order weights.
E1, E3, E4, E5, E6, E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0,
                          -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0)
# Dense output (Hairer's CONTD5).
D1 = -12715105075.0 / 11282082432.0
D3 = 87487479700.0 / 32700410799.0
D4 = -10690763975.0 / 1880347072.0
D5 = 701980252875.0 / 199316789632.0
D6 = -1453857185.0 / 822651844.0
D7 = 69997945.0 / 29380423.0

FSAL = 6  # k[FSAL] = f(t + h, y_new): the last of the 7 stages, the next step's first
SAFE, FAC_MIN, FAC_MAX, BETA = 0.9, 0.2, 10.0, 0.04
EXPO1 = 0.2 - 0.75 * BETA
EPS = 2.220446049250313e-16


@nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
def no_events(t, y, shared, run, out):
    """Event function for no events (use with an empty ``terminal``)."""
    return None


@nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
def _stages(rhs, t, y, h, k, shared, run, ytmp, ynew):
    """One dopri5 step from (t, y), k[0] = f(t, y): fills k[1..6], ynew."""
    n = y.size
    for i in range(n):
        ytmp[i] = y[i] + h * A21 * k[0, i]
    rhs(t + C2 * h, ytmp, shared, run, k[1])
    for i in range(n):
        ytmp[i] = y[i] + h * (A31 * k[0, i] + A32 * k[1, i])
    rhs(t + C3 * h, ytmp, shared, run, k[2])
    for i in range(n):
        ytmp[i] = y[i] + h * (A41 * k[0, i] + A42 * k[1, i] + A43 * k[2, i])
    rhs(t + C4 * h, ytmp, shared, run, k[3])
    for i in range(n):
        ytmp[i] = y[i] + h * (A51 * k[0, i] + A52 * k[1, i] + A53 * k[2, i] + A54 * k[3, i])
    rhs(t + C5 * h, ytmp, shared, run, k[4])
    for i in range(n):
        ytmp[i] = y[i] + h * (A61 * k[0, i] + A62 * k[1, i] + A63 * k[2, i] + A64 * k[3, i]
                              + A65 * k[4, i])
    rhs(t + h, ytmp, shared, run, k[5])
    for i in range(n):
        ynew[i] = y[i] + h * (A71 * k[0, i] + A73 * k[2, i] + A74 * k[3, i] + A75 * k[4, i]
                              + A76 * k[5, i])
    rhs(t + h, ynew, shared, run, k[6])


@nb.njit(cache=True, error_model="numpy")
def _dense(rc, y, ynew, k, h):
    """Coefficients of the continuous extension of the step just taken."""
    for i in range(y.size):
        dy = ynew[i] - y[i]
        b = h * k[0, i] - dy
        rc[0, i] = y[i]
        rc[1, i] = dy
        rc[2, i] = b
        rc[3, i] = dy - h * k[6, i] - b
        rc[4, i] = h * (D1 * k[0, i] + D3 * k[2, i] + D4 * k[3, i] + D5 * k[4, i]
                        + D6 * k[5, i] + D7 * k[6, i])


@nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
def _dense_step(rhs, t, y, ynew, h, k, shared, run, ytmp, rc):
    """:func:`_dense` with the signature :func:`_accept_step` expects; 0 extra rhs evaluations."""
    _dense(rc, y, ynew, k, h)
    return 0


@nb.njit(cache=True, error_model="numpy")
def _interp(rc, theta, out):
    """Dense-output state at t + theta h."""
    th1 = 1.0 - theta
    for i in range(out.size):
        out[i] = rc[0, i] + theta * (rc[1, i] + th1 * (rc[2, i] + theta * (rc[3, i] + th1 * rc[4, i])))


def _method(interp) -> str:
    """The integrator module of an interpolant, as the tag of the cold
    closures made around it (kernels.named): "dopri", "dop853"."""
    return interp.py_func.__module__.rsplit(".", 1)[-1]


def make_locate(interp):
    """Event root finder on the dense output ``interp(rc, theta, out)`` of a step (t, h)."""

    @nb.njit(cache=_CACHE, error_model="numpy", inline=_COLD)
    @kernels.named(_method(interp))
    def locate(events, j, s, t, h, a, b, fa, fb, rc, shared, run, ytmp, gtmp, tol):
        """First time in (a, b] where s * g_j >= 0, to within tol; fa < 0 <= fb.

        Illinois (regula falsi with halving of a retained end value), with a
        bisection whenever one end has been kept three times in a row.
        """
        side = 0
        keep = 0
        for _ in range(300):
            if fb == 0.0 or abs(b - a) <= max(tol, 4.0 * EPS * max(abs(a), abs(b))):
                break
            x = b - fb * (b - a) / (fb - fa)
            if keep >= 3 or not ((x - a) * (x - b) < 0.0):
                x = 0.5 * (a + b)
                keep = 0
            if x == a or x == b:
                break
            interp(rc, (x - t) / h, ytmp)
            events(x, ytmp, shared, run, gtmp)
            fx = s * gtmp[j]
            if fx >= 0.0:
                b, fb = x, fx
                if side == 1:
                    fa *= 0.5
                    keep += 1
                else:
                    keep = 1
                side = 1
            else:
                a, fa = x, fx
                if side == -1:
                    fb *= 0.5
                    keep += 1
                else:
                    keep = 1
                side = -1
        return b

    return locate


@nb.njit(cache=True, error_model="numpy")
def _copy(dst, src):
    for i in range(dst.size):
        dst[i] = src[i]


@nb.njit(cache=True, error_model="numpy")
def _resize(ev_index, ev_dir, ev_time, ev_state, m, cap):
    """Event-log arrays of capacity cap holding the first m entries."""
    n = ev_state.shape[1]
    ix = np.empty(cap, np.int64)
    dr = np.empty(cap, np.int64)
    tm = np.empty(cap)
    st = np.empty((cap, n))
    for i in range(m):
        ix[i] = ev_index[i]
        dr[i] = ev_dir[i]
        tm[i] = ev_time[i]
        for j in range(n):
            st[i, j] = ev_state[i, j]
    return ix, dr, tm, st


def _as_vector(v, n):
    """Scalar or length-n array v as a new float64 array of length n (jitted)."""


@nb.extending.overload(_as_vector)
def _as_vector_impl(v, n):
    if isinstance(v, nb.types.Array):
        def impl(v, n):
            out = np.empty(n)
            for i in range(n):
                out[i] = v[i]
            return out
    else:
        def impl(v, n):
            out = np.empty(n)
            for i in range(n):
                out[i] = v
            return out
    return impl


@nb.njit(cache=_CACHE, error_model="numpy", inline=_COLD)
def _hinit(rhs, t, y, d, f0, hmax, atol, rtol, shared, run, y1, f1, order):
    """Initial step size (Hairer's HINIT) for a method of the given order; d = +-1 is the direction."""
    n = y.size
    dnf = 0.0
    dny = 0.0
    for i in range(n):
        sk = atol[i] + rtol[i] * abs(y[i])
        if sk > 0.0:  # (atol = 0 and y = 0: no scale, skipped)
            dnf += (f0[i] / sk) ** 2
            dny += (y[i] / sk) ** 2
    h = 1e-6 if (dnf <= 1e-10 or dny <= 1e-10) else math.sqrt(dny / dnf) * 0.01
    h = min(h, hmax)
    for i in range(n):
        y1[i] = y[i] + d * h * f0[i]
    rhs(t + d * h, y1, shared, run, f1)
    der2 = 0.0
    for i in range(n):
        sk = atol[i] + rtol[i] * abs(y[i])
        if sk > 0.0:
            der2 += ((f1[i] - f0[i]) / sk) ** 2
    der12 = max(math.sqrt(der2) / h, math.sqrt(dnf))
    if der12 <= 1e-15:
        h1 = max(1e-6, h * 1e-3)
    else:
        h1 = (0.01 / der12) ** (1.0 / order)
    if not (h1 > 0.0 and math.isfinite(h1)):  # non-finite f(t + h): step control shrinks h
        h1 = h * 1e-3
    return d * min(100.0 * h, h1, hmax)


@nb.njit(cache=_CACHE, error_model="numpy", inline=_COLD)
def _insert_fired(fired_j, fired_s, fired_t, nf, j, s, tr, d, terminal):
    """Put event j (sign s, time tr) among the first nf fired events, sorted by
    (time, terminal last, index): an insertion sort, one event at a time."""
    pos = nf
    while pos > 0 and ((fired_t[pos - 1] - tr) * d > 0.0 or (
            fired_t[pos - 1] == tr and terminal[fired_j[pos - 1]]
            and not terminal[j])):
        fired_j[pos] = fired_j[pos - 1]
        fired_s[pos] = fired_s[pos - 1]
        fired_t[pos] = fired_t[pos - 1]
        pos -= 1
    fired_j[pos] = j
    fired_s[pos] = s
    fired_t[pos] = tr


def _make_fire_events(dense, locate):
    """``fire_events`` of :func:`make_accept_step` for a dense output and its root finder."""

    @nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
    def fire_events(rhs, events, t, t_new, h, d, y, ynew, k, rc, shared, run, ytmp, g_old, g_new, gtmp,
                    fired_j, fired_s, fired_t, terminal, event_tol):
        """Locate every event whose sign changes over the step, sorted into
        fired_*: returns (how many, extra rhs evaluations, dense output made)."""
        nfev = 0
        dense_done = False
        events(t_new, ynew, shared, run, g_new)
        nf = 0
        for j in range(terminal.size):
            go = g_old[j]
            gn = g_new[j]
            if go < 0.0 and gn >= 0.0:
                s = 1
            elif go > 0.0 and gn <= 0.0:
                s = -1
            else:
                continue
            if not dense_done:
                nfev += dense(rhs, t, y, ynew, h, k, shared, run, ytmp, rc)
                dense_done = True
            tr = locate(events, j, float(s), t, h, t, t_new, s * go, s * gn, rc,
                         shared, run, ytmp, gtmp, event_tol)
            _insert_fired(fired_j, fired_s, fired_t, nf, j, s, tr, d, terminal)
            nf += 1
        return nf, nfev, dense_done

    return fire_events


def _make_log_fired(interp):
    """``log_fired`` of :func:`make_accept_step` for a dense output's interpolant."""

    @nb.njit(cache=_CACHE, error_model="numpy", inline=_COLD)
    @kernels.named(_method(interp))
    def log_fired(nf, t, t_new, h, ynew, rc, fired_j, fired_s, fired_t, terminal, ev_index, ev_dir, ev_time,
                  ev_state, n_logged):
        """Log the nf fired events in order, up to the first terminal one:
        returns (stop, t_stop, n_logged, ev_index, ev_dir, ev_time, ev_state)."""
        stop = False
        t_stop = t_new
        for m in range(nf):
            tr = fired_t[m]
            if n_logged == ev_time.size:
                ev_index, ev_dir, ev_time, ev_state = _resize(
                    ev_index, ev_dir, ev_time, ev_state, n_logged, 2 * n_logged)
            ev_index[n_logged] = fired_j[m]
            ev_dir[n_logged] = fired_s[m]
            ev_time[n_logged] = tr
            if tr == t_new:
                _copy(ev_state[n_logged], ynew)
            else:
                interp(rc, (tr - t) / h, ev_state[n_logged])
            n_logged += 1
            if terminal[fired_j[m]]:
                stop = True
                t_stop = tr
                break
        return stop, t_stop, n_logged, ev_index, ev_dir, ev_time, ev_state

    return log_fired


def _make_fill_samples(dense, interp):
    """``fill_samples`` of :func:`make_accept_step` for a dense output and its interpolant."""

    @nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
    def fill_samples(rhs, t, t_new, t_stop, h, d, y, ynew, k, rc, shared, run, ytmp, sample_times, samples,
                     isamp, dense_done):
        """The samples of the step up to t_stop: returns (isamp, extra rhs evaluations)."""
        nfev = 0
        while isamp < sample_times.size and (sample_times[isamp] - t_stop) * d <= 0.0:
            ts = sample_times[isamp]
            if ts == t_new:
                _copy(samples[isamp], ynew)
            else:
                if not dense_done:
                    nfev += dense(rhs, t, y, ynew, h, k, shared, run, ytmp, rc)
                    dense_done = True
                interp(rc, (ts - t) / h, samples[isamp])
            isamp += 1
        return isamp, nfev

    return fill_samples


def make_accept_step(dense, interp):
    """Bookkeeping after an accepted step, for an integrator with the given dense output.

    Shared by the integrators (dopri5, DOP853), built around their ``dense``
    and ``interp`` (compile-time constants of the returned function).
    """
    fire_events = _make_fire_events(dense, make_locate(interp))
    log_fired = _make_log_fired(interp)
    fill_samples = _make_fill_samples(dense, interp)

    @nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
    def accept_step(rhs, events, t, t_new, h, d, y, ynew, k, fsal, rc, shared, run, ytmp, g_old,
                        g_new, gtmp, fired_j, fired_s, fired_t, terminal, event_tol, sample_times,
                        samples, isamp, ev_index, ev_dir, ev_time, ev_state, n_logged):
        """Events, samples and advance after the accepted step (t, y) -> (t_new, ynew) of size h.

        ``dense(rhs, t, y, ynew, h, k, shared, run,
        ytmp, rc)`` fills the dense-output coefficients rc (made only when needed)
        and returns its number of extra rhs evaluations, ``interp(rc, theta, out)``
        evaluates them; ``k[fsal]`` = f(t_new, ynew). Logs the events of the step
        (time order, terminal last at equal times), fills the samples up to the
        stop, then advances y (and, without a stop, k[0] and g_old) to the end.
        Returns (stop, t, isamp, n_logged, n_extra_rhs_evals, ev_index, ev_dir,
        ev_time, ev_state) with t the new time (t_new or the terminal event's).
        """
        nfev = 0
        dense_done = False
        stop = False
        t_stop = t_new
        if terminal.size > 0:
            nf, nfev, dense_done = fire_events(rhs, events, t, t_new, h, d, y, ynew, k, rc, shared, run, ytmp,
                                               g_old, g_new, gtmp, fired_j, fired_s, fired_t, terminal,
                                               event_tol)
            if nf > 0:  # (log_fired is called, not inlined: only where an event fired)
                stop, t_stop, n_logged, ev_index, ev_dir, ev_time, ev_state = log_fired(
                    nf, t, t_new, h, ynew, rc, fired_j, fired_s, fired_t, terminal, ev_index, ev_dir, ev_time,
                    ev_state, n_logged)
        isamp, nd = fill_samples(rhs, t, t_new, t_stop, h, d, y, ynew, k, rc, shared, run, ytmp, sample_times,
                                 samples, isamp, dense_done)
        nfev += nd
        if stop:
            if t_stop == t_new:
                _copy(y, ynew)
            else:
                interp(rc, (t_stop - t) / h, ytmp)
                _copy(y, ytmp)
        else:
            _copy(y, ynew)
            _copy(k[0], k[fsal])
            _copy(g_old, g_new)
        return stop, t_stop, isamp, n_logged, nfev, ev_index, ev_dir, ev_time, ev_state

    return accept_step


_accept_step = make_accept_step(_dense_step, _interp)


@nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
def _scratch(n, ne):
    """One run's work arrays: y_new, y_tmp (n,), the stages k (7, n), the dense
    output's coefficients (5, n), the event values g_old, g_new, g_tmp (ne,)
    and the fired events' index, sign and time (ne,)."""
    return (np.empty(n), np.empty(n), np.empty((7, n)), np.empty((5, n)), np.empty(ne), np.empty(ne),
            np.empty(ne), np.empty(ne, np.int64), np.empty(ne, np.int64), np.empty(ne))


@nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
def initial_samples(y, t0, d, sample_times, samples):
    """Copy y into the samples at or before t0; returns the next sample's index."""
    isamp = 0
    while isamp < sample_times.size and (sample_times[isamp] - t0) * d <= 0.0:
        _copy(samples[isamp], y)
        isamp += 1
    return isamp


@nb.njit(cache=_CACHE, error_model="numpy", inline=_COLD)
def start_run(rhs, events, t, y, d, hmax, given_step, atol_v, rtol_v, shared, run, k, ynew, g_old, order):
    """The start of a run: f(t, y) into k[0], the events into g_old and the
    first step (``given_step`` if > 0, else :func:`_hinit` for ``order``).
    Returns (ok, h, rhs evaluations); ok is False if y or f(t, y) is not finite."""
    rhs(t, y, shared, run, k[0])
    nfev = 1
    finite = True
    for i in range(y.size):
        finite = finite and math.isfinite(y[i]) and math.isfinite(k[0, i])
    if not finite:
        return False, 0.0, nfev
    if g_old.size > 0:
        events(t, y, shared, run, g_old)
    if given_step > 0.0:
        h = d * min(given_step, hmax)
    else:
        h = _hinit(rhs, t, y, d, k[0], hmax, atol_v, rtol_v, shared, run, ynew, k[1], order)
        nfev += 1
    return True, h, nfev


@nb.njit(cache=True, error_model="numpy", inline="always")
def before_trial(t, h, t_end, d, n_trials, max_steps):
    """(status, h, last) before a trial step from t: status -1 (max_steps
    trials made) or -2 (h too small or not finite) to stop, else 0, with h cut
    to end at t_end (``last``) where t + 1.01 h would pass it."""
    if n_trials >= max_steps:
        return -1, h, False
    if 0.1 * abs(h) <= abs(t) * EPS or not math.isfinite(h):
        return -2, h, False
    if (t + 1.01 * h - t_end) * d > 0.0:
        return 0, t_end - t, True
    return 0, h, False


def make_after_trial(safe, fac_min, fac_max, beta, expo1):
    """``after_trial(err, h, facold) -> (accepted, h, h_new)`` for an
    integrator's step control (safety, factor limits, PI exponents): a
    rejected trial gives the h of the next one (a non-finite one the smallest
    factor), an accepted one the proposed next step h_new (before
    :func:`next_step`'s limits); facold is the last accepted step's norm."""

    @nb.njit(cache=True, error_model="numpy", inline="always")
    def after_trial(err, h, facold):
        if not math.isfinite(err):  # non-finite trial state: shrink hard
            return False, h * fac_min, h
        fac11 = err ** expo1
        if err > 1.0:
            return False, h / min(1.0 / fac_min, fac11 / safe), h
        fac = max(1.0 / fac_max, min(1.0 / fac_min, fac11 / facold ** beta / safe))
        return True, h, h / fac

    return after_trial


_after_trial = make_after_trial(SAFE, FAC_MIN, FAC_MAX, BETA, EXPO1)


@nb.njit(cache=True, error_model="numpy", inline="always")
def next_step(h, h_new, reject, d, hmax):
    """The step after an accepted one: h_new, no larger than h right after a
    rejection, and at most hmax (d = +-1: the direction)."""
    if reject:
        h_new = d * min(abs(h_new), abs(h))
    return d * min(abs(h_new), hmax)


@nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
def _error_norm(y, ynew, k, h, atol_v, rtol_v):
    """The RMS norm of the embedded error estimate of the trial (t, y) ->
    ynew; infinite where ynew or the last stage is not finite."""
    n = y.size
    err = 0.0
    for i in range(n):
        sk = atol_v[i] + rtol_v[i] * max(abs(y[i]), abs(ynew[i]))
        ei = h * (E1 * k[0, i] + E3 * k[2, i] + E4 * k[3, i] + E5 * k[4, i]
                  + E6 * k[5, i] + E7 * k[6, i])
        if ei != 0.0:  # (atol = 0 and a component identically 0: 0/0)
            err += (ei / sk) ** 2
        if not (math.isfinite(ynew[i]) and math.isfinite(k[6, i])):
            err = np.inf
    return math.sqrt(err / n)


@nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
def _trial_error(rhs, t, y, ynew, k, h, atol_v, rtol_v, shared, run):
    """DOPRI5's error norm of a trial and its extra rhs evaluations (none:
    its last stage, f(t + h, ynew), is one of the stages)."""
    return _error_norm(y, ynew, k, h, atol_v, rtol_v), 0


def make_integrate(scratch, stages, trial_error, after_trial, accept_step, fsal, n_stage_evals, order):
    """The adaptive integrator of an embedded Runge-Kutta pair (DOPRI5 here,
    DOP853 in engine.dop853), from its pieces: ``scratch(n, ne)`` its work
    arrays, ``stages`` a trial step (``n_stage_evals`` rhs evaluations),
    ``trial_error(rhs, t, y, ynew, k, h, atol_v, rtol_v, shared, run) ->
    (err, extra rhs evaluations)``, its step control ``after_trial``, its
    ``accept_step`` (:func:`make_accept_step`) with ``k[fsal]`` = f(t + h,
    ynew), and its ``order`` for the first step's estimate."""

    @nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
    def integrate(rhs, events, y0, t0, t_end, shared, run, sample_times, rtol, atol, terminal,
                  max_steps, event_tol, first_step):
        """Adaptive integration from (t0, y0) to t_end (module docstring):
        rtol, atol scalars or arrays of length n; first_step <= 0: automatic."""
        n = y0.size
        ne = terminal.size
        atol_v = _as_vector(atol, n)
        rtol_v = _as_vector(rtol, n)
        samples = np.full((sample_times.size, n), np.nan)
        y = y0.copy()
        ynew, ytmp, k, rc, g_old, g_new, gtmp, fired_j, fired_s, fired_t = scratch(n, ne)
        n_logged = ne - ne  # (not a literal 0: literals would specialise _resize once more)
        ev_index, ev_dir, ev_time, ev_state = _resize(np.empty(0, np.int64), np.empty(0, np.int64),
                                                      np.empty(0), np.empty((0, n)), n_logged, 16 + n_logged)
        n_steps = 0
        n_rej = 0
        nfev = 0
        status = 0
        d = 1.0 if t_end >= t0 else -1.0
        hmax = abs(t_end - t0)
        t = t0
        isamp = initial_samples(y, t0, d, sample_times, samples)
        if hmax > 0.0:
            ok, h, nfev = start_run(rhs, events, t, y, d, hmax, first_step, atol_v, rtol_v, shared, run, k,
                                    ynew, g_old, order)
            status = 0 if ok else -2
            facold = 1e-4
            reject = False
            while ok:
                status, h, last = before_trial(t, h, t_end, d, n_steps + n_rej, max_steps)
                if status != 0:
                    break
                stages(rhs, t, y, h, k, shared, run, ytmp, ynew)
                err, extra = trial_error(rhs, t, y, ynew, k, h, atol_v, rtol_v, shared, run)
                nfev += n_stage_evals + extra
                accepted, h, hnew = after_trial(err, h, facold)
                if not accepted:
                    n_rej += 1
                    reject = True
                    continue
                # accepted: events, samples, then advance
                facold = max(err, 1e-4)
                n_steps += 1
                t_new = t_end if last else t + h
                stop, t, isamp, n_logged, nd, ev_index, ev_dir, ev_time, ev_state = accept_step(
                    rhs, events, t, t_new, h, d, y, ynew, k, fsal, rc, shared,
                    run, ytmp, g_old, g_new, gtmp, fired_j, fired_s, fired_t, terminal, event_tol,
                    sample_times, samples, isamp, ev_index, ev_dir, ev_time, ev_state, n_logged)
                nfev += nd
                if stop or last:
                    status = 1 if stop else 0
                    break
                h = next_step(h, hnew, reject, d, hmax)
                reject = False
        ev_index, ev_dir, ev_time, ev_state = _resize(ev_index, ev_dir, ev_time, ev_state, n_logged,
                                                      n_logged)
        return (samples, isamp, status, t, y, ev_index, ev_dir, ev_time, ev_state, n_logged, n_steps,
                n_rej, nfev)

    return integrate


integrate_inlined = make_integrate(_scratch, _stages, _trial_error, _after_trial, _accept_step, FSAL, FSAL, 5.0)
"""Adaptive dopri5 from (t0, y0) to t_end (module docstring), inlined into
its caller: for a cached caller that names its rhs (engine.builtin,
spacetime.cached)."""


def called(inlined):
    """The function of an ``inline="always"`` dispatcher compiled to be called:
    a compiled caller (a batch's share) then calls one copy of it, compiled
    once per (rhs, events, argument types), instead of numba copying its whole
    IR into the caller (that made a user kernel's batch compile some 40 s)."""
    return nb.njit(cache=_CACHE, error_model="numpy")(inlined.py_func)  # (numba copies its name and doc)


integrate = called(integrate_inlined)
"""Adaptive dopri5 from (t0, y0) to t_end (module docstring)."""


@nb.njit(cache=_CACHE, error_model="numpy", inline=_INLINE)
def integrate_fixed(rhs, y0, t0, h, n_steps, shared, run, theta):
    """n_steps fixed dopri5 steps of size h (for order tests).

    Returns (ys (n_steps + 1, n) at t0 + i h, ys_dense (n_steps, n) at
    t0 + (i + theta) h from the dense output of step i).
    """
    n = y0.size
    ys = np.empty((n_steps + 1, n))
    yd = np.empty((n_steps, n))
    k = np.empty((7, n))
    rc = np.empty((5, n))
    ytmp = np.empty(n)
    ynew = np.empty(n)
    y = y0.copy()
    _copy(ys[0], y)
    rhs(t0, y, shared, run, k[0])
    for m in range(n_steps):
        _stages(rhs, t0 + m * h, y, h, k, shared, run, ytmp, ynew)
        _dense(rc, y, ynew, k, h)
        _interp(rc, theta, yd[m])
        _copy(ys[m + 1], ynew)
        _copy(y, ynew)
        _copy(k[0], k[6])
    return ys, yd


@nb.njit(cache=True, error_model="numpy")
def _store(i, r, samples, scal_i, t_final, y_final):
    """Copy the fixed-size results of run i (tuple r from integrate) into the batch arrays."""
    ns, n = r[0].shape
    for a in range(ns):
        for b in range(n):
            samples[i, a, b] = r[0][a, b]
    for b in range(n):
        y_final[i, b] = r[4][b]
    t_final[i] = r[3]
    scal_i[i, 0] = r[1]
    scal_i[i, 1] = r[2]
    scal_i[i, 2] = r[9]
    scal_i[i, 3] = r[10]
    scal_i[i, 4] = r[11]
    scal_i[i, 5] = r[12]


@nb.njit(cache=True, error_model="numpy")
def _batch_out(M, ns, n):
    """Batch result arrays, and one list per event-log field holding each run's log."""
    samples = np.empty((M, ns, n))
    samples.fill(np.nan)
    ix = [np.empty(0, np.int64) for _ in range(M)]
    dr = [np.empty(0, np.int64) for _ in range(M)]
    tm = [np.empty(0) for _ in range(M)]
    st = [np.empty((0, n)) for _ in range(M)]
    # scal_i columns: n_filled, status, n_logged, n_steps, n_rejected, n_rhs_evals
    return samples, np.zeros((M, 6), np.int64), np.empty(M), np.empty((M, n)), ix, dr, tm, st


@nb.njit(cache=True, error_model="numpy")
def _batch_result(samples, scal_i, t_final, y_final, ix, dr, tm, st):
    """Stack the per-run logs into arrays padded to the largest count."""
    M, n = y_final.shape
    L = np.int64(0)
    for i in range(M):
        L = max(L, scal_i[i, 2])
    ev_index = np.empty((M, L), np.int64)
    ev_index.fill(-1)
    ev_dir = np.zeros((M, L), np.int64)
    ev_time = np.empty((M, L))
    ev_time.fill(np.nan)
    ev_state = np.empty((M, L, n))
    ev_state.fill(np.nan)
    for i in range(M):
        for a in range(ix[i].size):
            ev_index[i, a] = ix[i][a]
            ev_dir[i, a] = dr[i][a]
            ev_time[i, a] = tm[i][a]
            for b in range(n):
                ev_state[i, a, b] = st[i][a, b]
    s = scal_i.T.copy()
    return (samples, s[0], s[1], t_final, y_final, ev_index, ev_dir, ev_time, ev_state, s[2], s[3],
            s[4], s[5])


@nb.njit(error_model="numpy", inline="always")
def _store_run(i, r, samples, scal_i, t_final, y_final, ix, dr, tm, st):
    """Run i's results r (the tuple of integrate) into the batch's arrays and
    its slot of the event-log lists."""
    _store(i, r, samples, scal_i, t_final, y_final)
    ix[i] = r[5]
    dr[i] = r[6]
    tm[i] = r[7]
    st[i] = r[8]


@nb.njit(error_model="numpy", inline=_INLINE)
def batch_loop(integrate, rhs, events, y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal,
               max_steps, event_tol, first_step):
    """The body of a share of ``integrate_batch`` for an integrator
    ``integrate``: its runs one after another (engine.threads)."""
    M, n = y0s.shape
    samples, scal_i, t_final, y_final, ix, dr, tm, st = _batch_out(M, sample_times.size, n)
    for i in range(M):
        r = integrate(rhs, events, y0s[i], t0, t_end, shared, runs[i], sample_times, rtol, atol,
                      terminal, max_steps, event_tol, first_step)
        _store_run(np.int64(i), r, samples, scal_i, t_final, y_final, ix, dr, tm, st)
    return _batch_result(samples, scal_i, t_final, y_final, ix, dr, tm, st)


@nb.njit(error_model="numpy", inline="always")
def runs_loop(one_run, y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps, event_tol,
              first_step):
    """:func:`batch_loop` for a compiled one-run entry point ``one_run(y0, t0,
    t_end, shared, run, sample_times, rtol, atol, terminal, max_steps,
    event_tol, first_step)`` (engine.builtin): the share calls its code, so
    it compiles nothing of the integrator again."""
    M, n = y0s.shape
    samples, scal_i, t_final, y_final, ix, dr, tm, st = _batch_out(M, sample_times.size, n)
    for i in range(M):
        r = one_run(y0s[i], t0, t_end, shared, runs[i], sample_times, rtol, atol, terminal, max_steps,
                    event_tol, first_step)
        _store_run(np.int64(i), r, samples, scal_i, t_final, y_final, ix, dr, tm, st)
    return _batch_result(samples, scal_i, t_final, y_final, ix, dr, tm, st)


def make_batch(integrate):
    """The ``integrate_batch`` of an integrator with the signature and results of :func:`integrate`."""

    @nb.njit(cache=_CACHE, error_model="numpy", nogil=True)
    def integrate_share(rhs, events, y0s, t0, t_end, shared, runs, sample_times, rtol, atol,
                        terminal, max_steps, event_tol, first_step):
        """:func:`integrate` for each row of y0s (M, n) and runs (M, k), over threads (engine.threads).

        Returns the tuple of :func:`integrate` with a leading run axis on every
        entry: samples (M, n_samples, n), n_filled (M,), status (M,), t_final (M,),
        y_final (M, n), ev_index/ev_dir/ev_time (M, L), ev_state (M, L, n),
        n_logged (M,), n_steps, n_rejected, n_rhs_evals (M,), with
        L = max(n_logged): run i's log is ``[i, :n_logged[i]]``, the padding is
        -1 / 0 / NaN / NaN.
        """
        return batch_loop(integrate, rhs, events, y0s, t0, t_end, shared, runs, sample_times, rtol, atol,
                          terminal, max_steps, event_tol, first_step)

    batch = threads.Batch(integrate_share, "integrate_batch", n_lead=2)

    def integrate_batch(rhs, events, y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps,
                        event_tol, first_step=0.0):
        return batch(rhs, events, y0s, t0, t_end, shared, runs, sample_times, rtol, atol, terminal, max_steps,
                     event_tol, first_step)

    integrate_batch.__doc__ = integrate_share.__doc__
    integrate_batch.share = integrate_share
    return integrate_batch


integrate_batch = make_batch(integrate)


# ---------------------------------------------------------------- Python API


@dataclass(frozen=True)
class Solution:
    """Result of :func:`solve` (arrays as returned by :func:`integrate`).

    ``y_samples[:n_filled]`` are the states at ``t_samples[:n_filled]``; the
    rest are NaN. ``events`` hold one row per logged event, in time order.
    """

    t_samples: np.ndarray
    y_samples: np.ndarray
    n_filled: int
    status: int
    t: float
    y: np.ndarray
    event_index: np.ndarray
    event_direction: np.ndarray
    event_time: np.ndarray
    event_state: np.ndarray
    n_steps: int
    n_rejected: int
    n_rhs_evals: int

    @property
    def success(self) -> bool:
        """True when t_end or a terminal event was reached."""
        return self.status >= 0

    @property
    def message(self) -> str:
        return STATUS[self.status]


def make_solve(integrate):
    """The ``solve`` front end of an integrator with the signature and results of :func:`integrate`."""

    def solve(rhs, y0, t_span, *, shared=(), run=None, events=None, terminal=None, sample_times=None,
              rtol=1e-8, atol=1e-10, max_steps=1_000_000, event_tol=1e-12, first_step=0.0) -> Solution:
        """Validated front end of :func:`integrate` (see the module docstring).

        ``y0`` (n,), ``t_span = (t0, t_end)``; ``run`` per-run parameter array
        (default empty); ``events`` an event function, then ``terminal`` (one flag
        per event, which also gives the number of events) is required.
        """
        y0 = np.ascontiguousarray(y0, dtype=np.float64)
        if y0.ndim != 1 or y0.size == 0 or not np.all(np.isfinite(y0)):
            raise ValueError("y0 must be a non-empty finite 1-D array")
        t0, t_end = (float(v) for v in t_span)
        if not (math.isfinite(t0) and math.isfinite(t_end)):
            raise ValueError("t_span must be finite")
        run = np.zeros(0) if run is None else np.ascontiguousarray(run, dtype=np.float64).ravel()
        rtol_a = np.asarray(rtol, dtype=np.float64)
        atol_a = np.asarray(atol, dtype=np.float64)
        for name, v in (("rtol", rtol_a), ("atol", atol_a)):
            if v.ndim > 1 or (v.ndim == 1 and v.size != y0.size):
                raise ValueError(f"{name} must be a scalar or have the length of y0")
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(f"{name} must be finite and >= 0")
        if np.any(rtol_a <= 0):
            raise ValueError("rtol must be > 0")
        rtol_c = float(rtol_a) if rtol_a.ndim == 0 else np.ascontiguousarray(rtol_a)
        atol_c = float(atol_a) if atol_a.ndim == 0 else np.ascontiguousarray(atol_a)
        if events is None:
            if terminal is not None and len(terminal) != 0:
                raise ValueError("terminal given without events")
            events = no_events
            terminal = np.zeros(0, dtype=np.bool_)
        else:
            if terminal is None:
                raise ValueError("terminal (one flag per event) is required with events")
            terminal = np.ascontiguousarray(terminal, dtype=np.bool_).ravel()
        direction = 1.0 if t_end >= t0 else -1.0
        ts = np.zeros(0) if sample_times is None else np.ascontiguousarray(sample_times, dtype=np.float64).ravel()
        if ts.size:
            if not np.all(np.isfinite(ts)) or np.any(np.diff(ts) * direction < 0):
                raise ValueError("sample_times must be finite and sorted in the direction of integration")
            if (ts[0] - t0) * direction < 0 or (ts[-1] - t_end) * direction > 0:
                raise ValueError("sample_times must lie within t_span")
        if int(max_steps) < 1 or not event_tol > 0 or not math.isfinite(first_step):
            raise ValueError("need max_steps >= 1, event_tol > 0 and a finite first_step")
        r = integrate(rhs, events, y0, t0, t_end, shared, run, ts, rtol_c, atol_c, terminal,
                      int(max_steps), float(event_tol), float(first_step))
        return Solution(ts, r[0], int(r[1]), int(r[2]), float(r[3]), r[4], r[5], r[6], r[7], r[8],
                        int(r[10]), int(r[11]), int(r[12]))

    solve.__qualname__ = "solve"
    solve.__module__ = integrate.py_func.__module__
    return solve


solve = make_solve(integrate)
