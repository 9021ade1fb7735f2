"""Tests of the compiled DOP853 integrator (rubbersheet.engine.dop853).

Same API as rubbersheet.engine.dopri (see test_integrator.py); here the
tableau (order conditions), the orders 8 / 7 of the step and of the dense
output, and the semantics shared with dopri on the same problems. Few distinct
right-hand sides, so few numba specialisations (~2 s each).
"""

import functools
import itertools
import math

import numba as nb
import numpy as np
import pytest
from scipy.integrate import DOP853, solve_ivp

from rubbersheet.engine import dop853 as P
from rubbersheet.engine import dopri

EMPTY = np.zeros(0)
INF = np.array([np.inf])  # riccati without NaN cutoff


@nb.njit
def osc(t, y, shared, run, dydt):
    """x'' = -run[0] x."""
    dydt[0] = y[1]
    dydt[1] = -run[0] * y[0]


@nb.njit
def osc_events(t, y, shared, run, out):
    out[0] = y[0]  # x = 0
    out[1] = y[0] - run[1]  # x = threshold (per-run parameter)
    out[2] = y[0] + y[1]  # state-dependent: x = -v
    out[3] = y[1]  # v = 0: exactly 0 at t0, must not fire there


@nb.njit
def riccati(t, y, shared, run, dydt):
    """y' = -t y^2: y = 1 / (t^2/2 + 1/y0) from t = 0; NaN from t = run[0] on."""
    dydt[0] = -t * y[0] * y[0] if t < run[0] else np.nan


def riccati_exact(t, t0, y0):
    return 1.0 / ((t * t - t0 * t0) / 2.0 + 1.0 / y0)


@nb.njit
def kepler(t, y, shared, run, dydt):
    """q'' = -q / |q|^3 (y = q, q')."""
    r3 = (y[0] * y[0] + y[1] * y[1]) ** 1.5
    dydt[0] = y[2]
    dydt[1] = y[3]
    dydt[2] = -y[0] / r3
    dydt[3] = -y[1] / r3


@nb.njit
def lotka(t, y, shared, run, dydt):
    """Lotka–Volterra; shared = (coefficients,), run unused."""
    a, b, c, d = shared[0]
    dydt[0] = a * y[0] - b * y[0] * y[1]
    dydt[1] = -c * y[1] + d * y[0] * y[1]


def run_osc(t_end, *, omega2=1.0, threshold=0.5, y0=(1.0, 0.0), terminal=(0, 0, 0, 0),
            sample_times=EMPTY, rtol=1e-12, atol=1e-14, max_steps=100_000, first_step=0.0):
    return P.integrate(osc, osc_events, np.array(y0, float), 0.0, t_end, (),
                       np.array([omega2, threshold]), sample_times, rtol, atol,
                       np.array(terminal, np.bool_), max_steps, 1e-12, first_step)


def log_slope(x, y):
    return np.polyfit(np.log(x), np.log(y), 1)[0]


# ---------------------------------------------------------------- tableau


@functools.lru_cache(None)
def rooted_trees(order):
    """All rooted trees with `order` vertices, each a sorted tuple of its subtrees."""
    if order == 1:
        return ((),)

    def partitions(m, largest):
        if m == 0:
            yield ()
        for p in range(min(m, largest), 0, -1):
            for rest in partitions(m - p, p):
                yield (p,) + rest

    out = set()
    for parts in partitions(order - 1, order - 1):
        for children in itertools.product(*(rooted_trees(p) for p in parts)):
            out.add(tuple(sorted(children)))
    return tuple(sorted(out))


def _order(t):
    return 1 + sum(_order(c) for c in t)


def _gamma(t):
    return _order(t) * math.prod(_gamma(c) for c in t)


def _weights(t, A):
    """Stage vector of the elementary weight of tree t: b @ _weights(t, A) = Phi(t)."""
    return functools.reduce(np.multiply, (A @ _weights(c, A) for c in t), np.ones(A.shape[0]))


def order_residuals(b, A, max_order, theta=1.0):
    """Per order p <= max_order: max over trees of |Phi(t) - theta^p / gamma(t)|."""
    return np.array([max(abs(b @ _weights(t, A) - theta ** p / _gamma(t)) for t in rooted_trees(p))
                     for p in range(1, max_order + 1)])


def _dense_weights(theta):
    """Stage weights w(theta) (16 stages) of the dense output, u = y + h w . k,
    from the module's own interpolant applied to the rows of weight vectors."""
    b, e0, e12 = np.zeros(16), np.eye(16)[0], np.eye(16)[P.N_STAGES]
    b[:12] = P.B
    rc = np.zeros((8, 16))  # rows as in _dense, with y -> 0 and k_j -> unit vectors
    rc[1] = b
    rc[2] = e0 - b
    rc[3] = b - e12 - rc[2]
    rc[4:] = P.D
    w = np.empty(16)
    P._interp(rc, theta, w)
    return w


def test_coefficients_equal_scipy():
    from scipy.integrate._ivp import dop853_coefficients as S

    for mine, ref in ((P.A, S.A), (P.C, S.C), (P.B, S.B), (P.D, S.D), (P.E5, S.E5[:12]),
                      (P.E3, S.E3[:12])):
        assert np.array_equal(mine, ref)
    assert S.E5[12] == S.E3[12] == 0.0


def test_order_conditions():
    assert [len(rooted_trees(p)) for p in range(1, 10)] == [1, 1, 2, 4, 9, 20, 48, 115, 286]
    assert np.abs(P.A.sum(1) - P.C).max() < 2e-15  # row sums, all 16 stages
    assert np.array_equal(P.A[P.N_STAGES, :P.N_STAGES], P.B)  # stage 13 = f(t + h, y_new)
    A = P.A[:12, :12]
    r8 = order_residuals(P.B, A, 9)  # the 200 conditions up to order 8
    assert r8[:8].max() < 2e-15 and r8[8] > 1e-6
    r5 = order_residuals(P.B - P.E5, A, 6)  # embedded 5th-order solution
    assert r5[:5].max() < 2e-15 and r5[5] > 1e-5
    r3 = order_residuals(P.BHH, A, 4)  # embedded 3rd-order solution
    assert r3[:3].max() < 3e-15 and r3[3] > 1e-3
    for theta in np.linspace(0.05, 1.0, 20):  # dense output: order 7 for every theta
        r = order_residuals(_dense_weights(theta), P.A, 8, theta)
        assert r[:7].max() < 3e-15, (theta, r)
    w1 = _dense_weights(1.0)
    assert np.abs(w1[:12] - P.B).max() < 1e-15 and np.abs(w1[12:]).max() < 1e-13


# ------------------------------------------------------------------ order


def test_fixed_step_convergence_order_8():
    # Kepler, circular orbit over one period (back to y0), with step sizes
    # giving global errors of 1.5e-7 .. 2.5e-12, above the round-off floor.
    y0, T = np.array([1.0, 0.0, 0.0, 1.0]), 2.0 * math.pi
    Ns = np.array([12, 17, 24, 34, 48])
    errs = []
    for N in Ns:
        ys, _ = P.integrate_fixed(kepler, y0, 0.0, T / N, int(N), (), EMPTY, 0.5)
        errs.append(np.abs(ys[-1] - y0).max())
    assert 1e-12 < min(errs) and max(errs) < 1e-5, errs
    order = log_slope(T / Ns, errs)
    assert abs(order - 8.0) < 0.5, order


def test_dense_output_order_7():
    # Local error of the interpolant inside one step from the exact state:
    # O(h^8), i.e. order 7 (the step's own local error is O(h^9)). Riccati is
    # non-autonomous: checks the times t + c_i h of all 16 stages too.
    t0 = 0.7
    y0 = np.array([riccati_exact(t0, 0.0, 1.0)])
    hs = 0.4 * 2.0 ** (-np.arange(4) / 2)
    for theta in (0.5, 0.3, 0.85):
        e_in, e_end = [], []
        for h in hs:
            ys, yd = P.integrate_fixed(riccati, y0, t0, h, 1, (), INF, theta)
            e_in.append(abs(yd[0, 0] - riccati_exact(t0 + theta * h, 0.0, 1.0)))
            e_end.append(abs(ys[1, 0] - riccati_exact(t0 + h, 0.0, 1.0)))
        assert min(e_in) > 1e-12, e_in
        dense_order = log_slope(hs, e_in) - 1.0
        assert abs(dense_order - 7.0) < 0.5, (theta, dense_order)
    assert log_slope(hs[:3], e_end[:3]) - 1.0 > 7.5  # the step itself: order 8


def test_one_step_and_dense_output_equal_scipy():
    # One step of the same size from the same state (Kepler, e = 0.5), SciPy's
    # DOP853 forced to accept it (huge tolerances): the same step and the same
    # interpolant up to rounding.
    def f(t, y):
        r3 = (y[0] ** 2 + y[1] ** 2) ** 1.5
        return np.array([y[2], y[3], -y[0] / r3, -y[1] / r3])

    y0, h = np.array([0.5, 0.0, 0.0, math.sqrt(3.0)]), 0.125
    s = DOP853(f, 0.0, y0, h, first_step=h, rtol=1e3, atol=1e3)
    s.step()
    assert s.t == h
    interp = s.dense_output()
    for theta in (0.3, 0.5, 0.8):
        ys, yd = P.integrate_fixed(kepler, y0, 0.0, h, 1, (), EMPTY, theta)
        assert np.allclose(ys[1], s.y, rtol=1e-14, atol=1e-15)
        assert np.allclose(yd[0], interp(theta * h), rtol=1e-14, atol=1e-15)
    assert np.abs(ys[1] - y0).min() > 1e-3  # a real step


# --------------------------------------------------------------- adaptive


def _lv(ts, rtol):
    coef = (1.5, 1.0, 3.0, 1.0)
    f = lambda t, y: [coef[0] * y[0] - coef[1] * y[0] * y[1], -coef[2] * y[1] + coef[3] * y[0] * y[1]]
    ref = solve_ivp(f, (0.0, ts[-1]), [10.0, 5.0], method="DOP853", rtol=rtol, atol=rtol, t_eval=ts)
    return (np.array(coef),), ref


def test_adaptive_matches_scipy_dop853_and_error_scales_with_rtol():
    ts = np.linspace(0.0, 15.0, 151)
    shared, tight = _lv(ts, 3e-14)
    ref = tight.y.T
    tols = np.array([1e-6, 1e-8, 1e-10, 1e-12])
    errs = []
    for rtol in tols:
        sol = P.solve(lotka, [10.0, 5.0], (0.0, 15.0), shared=shared, sample_times=ts,
                      rtol=rtol, atol=rtol)
        assert sol.status == 0 and sol.n_filled == ts.size and sol.t == 15.0
        assert np.array_equal(sol.y, sol.y_samples[-1])
        err = np.max(np.abs(sol.y_samples - ref) / (1.0 + np.abs(ref)))
        _, sp = _lv(ts, rtol)  # SciPy's DOP853 at the same tolerance
        err_sp = np.max(np.abs(sp.y.T - ref) / (1.0 + np.abs(ref)))
        assert err < 10 * err_sp + 1e-13, (rtol, err, err_sp)
        assert 0.7 < sol.n_rhs_evals / sp.nfev < 1.3, (sol.n_rhs_evals, sp.nfev)
        errs.append(err)
    errs = np.array(errs)
    assert np.all(errs < 100 * tols), errs
    assert errs[-1] < 1e-10
    slope = log_slope(tols, errs)  # tolerance proportionality
    assert 0.75 < slope < 1.25, slope


def test_rhs_evaluation_count():
    shared, _ = _lv(np.array([0.0, 1.0]), 1e-6)
    a = P.solve(lotka, [10.0, 5.0], (0.0, 15.0), shared=shared, rtol=1e-9, atol=1e-9)
    assert a.n_rejected > 0
    assert a.n_rhs_evals == 2 + 12 * a.n_steps + 11 * a.n_rejected
    # dense output (3 evaluations) only on the steps holding a sample time
    b = P.solve(lotka, [10.0, 5.0], (0.0, 15.0), shared=shared, rtol=1e-9, atol=1e-9,
                sample_times=[1.0, 1.0 + 1e-9, 7.0, 15.0])
    assert np.array_equal(a.y, b.y) and b.n_rhs_evals == a.n_rhs_evals + 2 * 3


def test_array_tolerances_equal_scalar():
    shared, _ = _lv(np.array([0.0, 1.0]), 1e-6)
    a = P.solve(lotka, [10.0, 5.0], (0.0, 5.0), shared=shared, rtol=1e-8, atol=1e-10)
    b = P.solve(lotka, [10.0, 5.0], (0.0, 5.0), shared=shared, rtol=np.full(2, 1e-8),
                atol=np.full(2, 1e-10))
    assert np.array_equal(a.y, b.y) and a.n_steps == b.n_steps


# ----------------------------------------------------------------- events


def _expected_osc_events(t_end):
    """(index, direction, time) of the four osc_events for x = cos t."""
    ev = []
    for k in range(20):
        ev.append((0, -1 if k % 2 == 0 else 1, math.pi / 2 + k * math.pi))
        ev.append((2, -1 if k % 2 == 0 else 1, math.pi / 4 + k * math.pi))
        ev.append((3, 1 if k % 2 == 0 else -1, (k + 1) * math.pi))
        ev.append((1, -1, math.pi / 3 + 2 * k * math.pi))
        ev.append((1, 1, 5 * math.pi / 3 + 2 * k * math.pi))
    return sorted((e for e in ev if e[2] < t_end), key=lambda e: e[2])


def test_events_located_within_1e9():
    r = run_osc(20.0)
    samples, n_filled, status, t_f, y_f, ix, dr, tm, st, n_log, n_steps, n_rej, nfev = r
    assert status == 0 and t_f == 20.0
    exp = _expected_osc_events(20.0)
    assert n_log == len(exp) == ix.size > 16  # log growth exercised
    assert list(ix) == [e[0] for e in exp] and list(dr) == [e[1] for e in exp]
    assert np.max(np.abs(tm - [e[2] for e in exp])) < 1e-9
    assert np.all(np.diff(tm) >= 0)
    assert np.allclose(st[:, 0], np.cos(tm), atol=1e-10) and np.allclose(st[:, 1], -np.sin(tm), atol=1e-10)


def test_root_finder_on_interpolant_and_time_order():
    # Loose tolerance: long steps (h ~ 1.7) holding several events each (more
    # events than steps); each root is still located on the interpolant to
    # 1e-12. (At 1e-3, h ~ 2 and some pairs of sign changes cancel within a step.)
    r = run_osc(20.0, rtol=1e-4, atol=1e-4)
    ix, dr, tm, st, n_log, n_steps = r[5], r[6], r[7], r[8], r[9], r[10]
    assert n_log > n_steps
    assert np.all(np.diff(tm) >= 0)
    assert [e[:2] for e in _expected_osc_events(20.0)] == list(zip(ix, dr))
    g = np.choose(ix, [st[:, 0], st[:, 0] - 0.5, st[:, 0] + st[:, 1], st[:, 1]])
    assert np.all(np.abs(g) < 1e-11)
    assert np.all(dr * g >= 0)  # reported on the "after" side of the bracket


def test_terminal_event_stops_at_root():
    ts = np.linspace(0.0, 10.0, 1001)
    r = run_osc(10.0, terminal=(0, 1, 0, 0), sample_times=ts)
    samples, n_filled, status, t_f, y_f, ix, dr, tm, st, n_log = r[:10]
    assert status == 1
    assert abs(t_f - math.pi / 3) < 1e-9
    assert list(ix) == [2, 1] and list(dr) == [-1, -1]  # x = -v at pi/4 logged first
    assert t_f == tm[-1] and np.array_equal(y_f, st[-1])
    assert np.allclose(y_f, [0.5, -math.sin(math.pi / 3)], atol=1e-11, rtol=0)
    assert n_filled == np.count_nonzero(ts <= t_f)
    assert np.all(np.isnan(samples[n_filled:]))
    assert np.allclose(samples[:n_filled, 0], np.cos(ts[:n_filled]), atol=1e-11, rtol=0)
    # Simultaneous events (threshold 0: events 0 and 1 coincide exactly): the
    # non-terminal one is logged first, the stopping one last.
    for term, order in (((0, 1, 0, 0), [2, 0, 1]), ((1, 0, 0, 0), [2, 1, 0])):
        r = run_osc(10.0, threshold=0.0, terminal=term)
        assert r[2] == 1 and list(r[5]) == order and r[7][1] == r[7][2] == r[3]
    # A threshold above the amplitude never fires: integration runs to the end.
    r = run_osc(10.0, threshold=1.5, terminal=(0, 1, 0, 0))
    assert r[2] == 0 and 1 not in r[5]


# ---------------------------------------------------------------- samples


def test_samples_match_exact_solution():
    ts = np.linspace(0.0, 20.0, 2001)  # 100 Hz, including t0 and t_end
    r = run_osc(20.0, omega2=4.0, sample_times=ts, rtol=1e-10, atol=1e-12)
    samples, n_filled = r[0], r[1]
    assert n_filled == ts.size
    assert np.array_equal(samples[0], [1.0, 0.0]) and np.array_equal(samples[-1], r[4])
    assert np.max(np.abs(samples[:, 0] - np.cos(2 * ts))) < 1e-8
    assert np.max(np.abs(samples[:, 1] + 2 * np.sin(2 * ts))) < 2e-8


def test_backward_integration_and_first_step():
    ts = np.linspace(0.0, -7.0, 71)
    r = run_osc(-7.0, sample_times=ts, rtol=1e-10, atol=1e-12, first_step=0.05)
    assert r[2] == 0 and r[3] == -7.0 and r[1] == ts.size
    assert np.max(np.abs(r[0][:, 0] - np.cos(ts))) < 1e-8
    i0 = np.flatnonzero(r[5] == 0)  # x: + to - at -pi/2, then - to + at -3 pi/2
    assert np.allclose(r[7][i0], -(math.pi / 2 + math.pi * np.arange(i0.size)), atol=1e-8)
    assert list(r[6][i0[:2]]) == [-1, 1]


def test_pure_relative_tolerance_with_zero_component():
    r = run_osc(5.0, y0=(0.0, 0.0), atol=0.0, rtol=1e-8)
    assert r[2] == 0 and np.array_equal(r[4], [0.0, 0.0])


def test_max_steps():
    r = run_osc(20.0, max_steps=7)
    assert r[2] == -1 and r[10] + r[11] == 7 and np.all(np.isfinite(r[4]))


# ------------------------------------------------------------ non-finite


def test_non_finite_rhs_stops_with_status_minus_2():
    ts = np.linspace(0.0, 1.0, 11)
    sol = P.solve(riccati, [1.0], (0.0, 1.0), run=[0.5], sample_times=ts)  # NaN from t = 0.5
    assert sol.status == -2 and not sol.success
    assert 0.5 - 1e-6 < sol.t < 0.5
    assert np.all(np.isfinite(sol.y)) and abs(sol.y[0] - riccati_exact(sol.t, 0.0, 1.0)) < 1e-8
    assert sol.n_filled == 5 and np.all(np.isfinite(sol.y_samples[:5]))
    assert np.all(np.isnan(sol.y_samples[5:]))  # not reached (n_filled says so)


def test_finite_time_blowup_stops_with_status_minus_2():
    sol = P.solve(riccati, [-1.0], (0.0, 2.0), run=INF)  # y = 1/(t^2/2 - 1): pole at sqrt 2
    assert sol.status == -2 and np.all(np.isfinite(sol.y))
    assert abs(sol.t - math.sqrt(2.0)) < 1e-6


# ------------------------------------------------------------------ batch


def _batch_inputs():
    omega2 = np.array([0.5, 1.0, 2.0, 4.0, 9.0, 16.0])
    runs = np.column_stack([omega2, [0.5, 0.2, 1.5, -0.3, 0.9, 0.1]])
    y0s = np.column_stack([np.linspace(1.0, 0.5, 6), np.linspace(0.0, 0.3, 6)])
    return y0s, runs, np.linspace(0.0, 20.0, 201)


@pytest.mark.parametrize("terminal", [(0, 0, 0, 0), (0, 1, 0, 0)])
def test_batch_equals_sequential_bitwise(terminal):
    y0s, runs, ts = _batch_inputs()
    term = np.array(terminal, np.bool_)
    b = P.integrate_batch(osc, osc_events, y0s, 0.0, 20.0, (), runs, ts, 1e-9, 1e-11, term,
                          100_000, 1e-12)
    assert b[5].shape[1] == b[9].max()
    if not any(terminal):
        assert b[9].max() > 16 and b[9].min() < b[9].max()  # log growth and padding exercised
    else:
        assert set(b[2]) == {0, 1}
    for i in range(len(runs)):
        r = P.integrate(osc, osc_events, y0s[i], 0.0, 20.0, (), runs[i], ts, 1e-9, 1e-11, term,
                        100_000, 1e-12, 0.0)
        m = r[9]
        for j in (0, 4):
            assert np.array_equal(b[j][i], r[j], equal_nan=True)
        for j in (1, 2, 3, 9, 10, 11, 12):
            assert b[j][i] == r[j]
        for j in (5, 6, 7, 8):
            assert np.array_equal(b[j][i][:m], r[j])
        assert np.all(b[5][i][m:] == -1) and np.all(b[6][i][m:] == 0)
        assert np.all(np.isnan(b[7][i][m:])) and np.all(np.isnan(b[8][i][m:]))
    assert not np.array_equal(b[4][0], b[4][1])


def test_batch_independent_of_thread_count():
    y0s, runs, ts = _batch_inputs()
    args = (osc, osc_events, y0s, 0.0, 20.0, (), runs, ts, 1e-9, 1e-11, np.zeros(4, np.bool_),
            100_000, 1e-12)
    a = P.integrate_batch(*args)
    n = nb.get_num_threads()
    nb.set_num_threads(1)
    try:
        b = P.integrate_batch(*args)
    finally:
        nb.set_num_threads(n)
    assert all(np.array_equal(x, y, equal_nan=True) for x, y in zip(a, b))


# ---------------------------------------------------------------- wrapper


def test_solve_wrapper_and_validation():
    sol = P.solve(osc, [1.0, 0.0], (0.0, 10.0), run=[1.0, 0.5], events=osc_events,
                  terminal=[False, True, False, False], sample_times=[0.0, 1.0, 2.0],
                  rtol=1e-12, atol=1e-14)
    assert isinstance(sol, P.Solution) and P.Solution is dopri.Solution
    assert sol.success and sol.status == 1 and sol.message == "terminal event"
    assert abs(sol.t - math.pi / 3) < 1e-9 and sol.n_filled == 2
    assert list(sol.event_index) == [2, 1]
    r = run_osc(10.0, terminal=(0, 1, 0, 0), sample_times=np.array([0.0, 1.0, 2.0]))
    assert sol.t == r[3] and np.array_equal(sol.y, r[4]) and sol.n_rhs_evals == r[12]
    bad = [dict(rtol=0.0), dict(atol=-1.0), dict(sample_times=[1.0, 0.5]),
           dict(sample_times=[11.0]), dict(event_tol=0.0), dict(max_steps=0),
           dict(events=osc_events), dict(atol=np.ones(3))]
    for kw in bad:
        with pytest.raises(ValueError):
            P.solve(osc, [1.0, 0.0], (0.0, 10.0), run=[1.0, 0.5], **kw)
    with pytest.raises(ValueError):
        P.solve(osc, [1.0, np.nan], (0.0, 10.0), run=[1.0, 0.5])
