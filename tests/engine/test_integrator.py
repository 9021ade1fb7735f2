"""Tests of the compiled Dormand–Prince 5(4) integrator (rubbersheet.engine.dopri).

The tests of the semantics shared with rubbersheet.engine.dop853 (events,
samples, batch, wrapper) run on both modules (parameter ``M``); the DOP853
specific ones are in test_dop853.py; both take their shared right-hand sides
from support/odes.py.
Few distinct right-hand sides, so few numba specialisations: each (rhs,
events, argument types) combination compiles ``integrate`` once (7-10 s);
the file runs in one test process (``--dist loadfile``), so once in all.
"""

import math

import numba as nb
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rubbersheet.engine import dop853 as P
from rubbersheet.engine import dopri as D

from support.odes import INF, log_slope, lotka, riccati, riccati_exact

NONE = np.zeros(0, dtype=np.bool_)
EMPTY = np.zeros(0)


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


# The integrator modules sharing the API (and the tests marked with this parameter).
MODULES = pytest.mark.parametrize("M", [pytest.param(D, id="dopri5"), pytest.param(P, id="dop853")])


def run_osc(t_end, *, omega2=1.0, threshold=0.5, y0=(1.0, 0.0), terminal=(0, 0, 0, 0),
            sample_times=EMPTY, rtol=1e-12, atol=1e-14, max_steps=100_000, first_step=0.0, M=D):
    return M.integrate(osc, osc_events, np.array(y0, float), 0.0, t_end, (),
                       np.array([omega2, threshold]), sample_times, rtol, atol,
                       np.array(terminal, np.bool_), max_steps, 1e-12, first_step)


# ------------------------------------------------------------------ order


def _continuous_weights(theta):
    """Stage weights b_i(theta) of the dense output, u = y + h sum b_i k_i."""
    b5 = np.array([D.A71, 0, D.A73, D.A74, D.A75, D.A76, 0.0])
    d = np.array([D.D1, 0, D.D3, D.D4, D.D5, D.D6, D.D7])
    e1, e7 = np.eye(7)[0], np.eye(7)[6]
    t1 = 1.0 - theta
    return theta * b5 + theta * t1 * (e1 - b5) + theta**2 * t1 * (2 * b5 - e1 - e7) + theta**2 * t1**2 * d


def test_tableau_and_dense_order_conditions():
    c = np.array([0, D.C2, D.C3, D.C4, D.C5, 1, 1])
    A = np.zeros((7, 7))
    A[1, 0] = D.A21
    A[2, :2] = D.A31, D.A32
    A[3, :3] = D.A41, D.A42, D.A43
    A[4, :4] = D.A51, D.A52, D.A53, D.A54
    A[5, :5] = D.A61, D.A62, D.A63, D.A64, D.A65
    A[6, :6] = D.A71, 0, D.A73, D.A74, D.A75, D.A76
    assert np.allclose(A.sum(1), c, atol=1e-15, rtol=0)
    Ac = A @ c

    def conds(b):  # the 8 order conditions up to order 4, then 2 of order 5
        return np.array([b.sum(), b @ c, b @ c**2, b @ Ac, b @ c**3, b @ (c * Ac), b @ (A @ c**2),
                         b @ (A @ Ac), b @ c**4, b @ (A @ (A @ Ac))])

    def ref(t):
        return np.array([t, t**2 / 2, t**3 / 3, t**3 / 6, t**4 / 4, t**4 / 8, t**4 / 12, t**4 / 24,
                         t**5 / 5, t**5 / 120])

    b5 = A[6].copy()
    e = np.array([D.E1, 0, D.E3, D.E4, D.E5, D.E6, D.E7])
    assert np.abs(conds(b5) - ref(1.0)).max() < 1e-15  # 5th-order solution
    r4 = np.abs(conds(b5 - e) - ref(1.0))  # embedded 4th-order solution
    assert r4[:8].max() < 1e-15 and r4[8:].max() > 1e-4
    for theta in np.linspace(0.05, 1.0, 20):  # dense output: order 4 for every theta
        assert np.abs(conds(_continuous_weights(theta)) - ref(theta))[:8].max() < 1e-15
    assert np.allclose(_continuous_weights(1.0), b5, atol=1e-15, rtol=0)


@pytest.mark.slow
def test_fixed_step_convergence_order_5():
    T = 3.0
    Ns = np.array([60, 85, 120, 170, 240])
    errs = []
    for N in Ns:
        ys, _ = D.integrate_fixed(riccati, np.array([1.0]), 0.0, T / N, int(N), (), INF, 0.5)
        errs.append(abs(ys[-1, 0] - riccati_exact(T, 0.0, 1.0)))
    order = log_slope(T / Ns, errs)
    assert abs(order - 5.0) < 0.3, order


@pytest.mark.slow
def test_dense_output_order_4():
    # Local error of the interpolant at mid-step, from the exact state: O(h^5),
    # i.e. order 4 (the step's own local error is O(h^6)).
    t0 = 0.7
    y0 = riccati_exact(t0, 0.0, 1.0)
    hs = 0.05 * 2.0 ** (-np.arange(5) / 2)
    e_mid, e_end = [], []
    for h in hs:
        ys, yd = D.integrate_fixed(riccati, np.array([y0]), t0, h, 1, (), INF, 0.5)
        e_mid.append(abs(yd[0, 0] - riccati_exact(t0 + 0.5 * h, 0.0, 1.0)))
        e_end.append(abs(ys[1, 0] - riccati_exact(t0 + h, 0.0, 1.0)))
    dense_order = log_slope(hs, e_mid) - 1.0
    assert abs(dense_order - 4.0) < 0.3, dense_order
    assert log_slope(hs[:3], e_end[:3]) - 1.0 > 4.7  # the step itself: order 5
    # Same on a rotation, at mid-step and off-centre, over n steps (osc: run = [1]).
    hs = 0.8 * 2.0 ** (-np.arange(2, 7) / 2)
    for theta in (0.5, 0.3):
        e = []
        for h in hs:
            _, yd = D.integrate_fixed(osc, np.array([1.0, 0.0]), 0.0, h, 1, (), np.ones(1), theta)
            e.append(math.hypot(yd[0, 0] - math.cos(theta * h), yd[0, 1] + math.sin(theta * h)))
        assert abs(log_slope(hs, e) - 5.0) < 0.3


# --------------------------------------------------------------- adaptive


def _lv_reference(ts):
    coef = (1.5, 1.0, 3.0, 1.0)
    f = lambda t, y: [coef[0] * y[0] - coef[1] * y[0] * y[1], -coef[2] * y[1] + coef[3] * y[0] * y[1]]
    ref = solve_ivp(f, (0.0, ts[-1]), [10.0, 5.0], method="DOP853", rtol=1e-12, atol=1e-14, t_eval=ts)
    return (np.array(coef),), ref.y.T


def test_adaptive_matches_dop853_and_error_scales_with_rtol():
    ts = np.linspace(0.0, 15.0, 151)
    shared, ref = _lv_reference(ts)
    tols = np.array([1e-6, 1e-8, 1e-10, 1e-12])
    errs = []
    for rtol in tols:
        sol = D.solve(lotka, [10.0, 5.0], (0.0, 15.0), shared=shared, sample_times=ts,
                      rtol=rtol, atol=rtol)
        assert sol.status == 0 and sol.n_filled == ts.size and sol.t == 15.0
        assert np.array_equal(sol.y, sol.y_samples[-1])
        errs.append(np.max(np.abs(sol.y_samples - ref) / (1.0 + np.abs(ref))))
    errs = np.array(errs)
    assert np.all(errs < 100 * tols), errs  # global error: ~20-50 x rtol on this problem
    assert errs[-1] < 2e-10
    slope = log_slope(tols, errs)  # tolerance proportionality
    assert 0.75 < slope < 1.25, slope


@pytest.mark.slow  # each integrator compiled again for array tolerances (about 28 s)
@MODULES
def test_array_tolerances_equal_scalar(M):
    shared = (np.array([1.5, 1.0, 3.0, 1.0]),)
    a = M.solve(lotka, [10.0, 5.0], (0.0, 5.0), shared=shared, rtol=1e-8, atol=1e-10)
    b = M.solve(lotka, [10.0, 5.0], (0.0, 5.0), shared=shared, rtol=np.full(2, 1e-8),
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


@MODULES
def test_events_located_within_1e9(M):
    r = run_osc(20.0, M=M)
    samples, n_filled, status, t_f, y_f, ix, dr, tm, st, n_log, n_steps, n_rej, nfev = r
    assert status == 0 and t_f == 20.0
    exp = _expected_osc_events(20.0)
    assert n_log == len(exp) == ix.size > 16  # log growth exercised
    assert list(ix) == [e[0] for e in exp] and list(dr) == [e[1] for e in exp]
    assert np.max(np.abs(tm - [e[2] for e in exp])) < 1e-9
    assert np.all(np.diff(tm) >= 0)
    assert np.allclose(st[:, 0], np.cos(tm), atol=1e-10) and np.allclose(st[:, 1], -np.sin(tm), atol=1e-10)


@MODULES
def test_root_finder_on_interpolant_and_time_order(M):
    # Loose tolerance: long steps holding several events each (more events
    # than steps); each root is still located on the interpolant to 1e-12.
    # (DOP853: 1e-4, h ~ 1.7; at 1e-3, h ~ 2 and some pairs of sign changes
    # cancel within a step.)
    tol = 1e-3 if M is D else 1e-4
    r = run_osc(20.0, rtol=tol, atol=tol, M=M)
    ix, dr, tm, st, n_log, n_steps = r[5], r[6], r[7], r[8], r[9], r[10]
    assert n_log > n_steps
    assert np.all(np.diff(tm) >= 0)
    assert [e[:2] for e in _expected_osc_events(20.0)] == list(zip(ix, dr))
    g = np.choose(ix, [st[:, 0], st[:, 0] - 0.5, st[:, 0] + st[:, 1], st[:, 1]])
    assert np.all(np.abs(g) < 1e-11)
    assert np.all(dr * g >= 0)  # reported on the "after" side of the bracket


@MODULES
def test_terminal_event_stops_at_root(M):
    ts = np.linspace(0.0, 10.0, 1001)
    r = run_osc(10.0, terminal=(0, 1, 0, 0), sample_times=ts, M=M)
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
        r = run_osc(10.0, threshold=0.0, terminal=term, M=M)
        assert r[2] == 1 and list(r[5]) == order and r[7][1] == r[7][2] == r[3]
    # A threshold above the amplitude never fires: integration runs to the end.
    r = run_osc(10.0, threshold=1.5, terminal=(0, 1, 0, 0), M=M)
    assert r[2] == 0 and 1 not in r[5]


# ---------------------------------------------------------------- samples


@MODULES
def test_samples_match_exact_solution(M):
    ts = np.linspace(0.0, 20.0, 2001)  # 100 Hz, including t0 and t_end
    r = run_osc(20.0, omega2=4.0, sample_times=ts, rtol=1e-10, atol=1e-12, M=M)
    samples, n_filled = r[0], r[1]
    assert n_filled == ts.size
    assert np.array_equal(samples[0], [1.0, 0.0]) and np.array_equal(samples[-1], r[4])
    assert np.max(np.abs(samples[:, 0] - np.cos(2 * ts))) < 1e-8
    assert np.max(np.abs(samples[:, 1] + 2 * np.sin(2 * ts))) < 2e-8


@MODULES
def test_backward_integration_and_first_step(M):
    ts = np.linspace(0.0, -7.0, 71)
    r = run_osc(-7.0, sample_times=ts, rtol=1e-10, atol=1e-12, first_step=0.05, M=M)
    assert r[2] == 0 and r[3] == -7.0 and r[1] == ts.size
    assert np.max(np.abs(r[0][:, 0] - np.cos(ts))) < 1e-8
    # roots at -pi/2 (x: + to -), -pi (v: + to -): directions in backward time
    i0 = np.flatnonzero(r[5] == 0)
    assert np.allclose(r[7][i0], -(math.pi / 2 + math.pi * np.arange(i0.size)), atol=1e-8)
    assert list(r[6][i0[:2]]) == [-1, 1]


@MODULES
def test_pure_relative_tolerance_with_zero_component(M):
    r = run_osc(5.0, y0=(0.0, 0.0), atol=0.0, rtol=1e-8, M=M)
    assert r[2] == 0 and np.array_equal(r[4], [0.0, 0.0])


@MODULES
def test_max_steps(M):
    r = run_osc(20.0, max_steps=7, M=M)
    assert r[2] == -1 and r[10] + r[11] == 7 and np.all(np.isfinite(r[4]))


# ------------------------------------------------------------ non-finite


@pytest.mark.slow  # a kernel of its own, compiled for this test alone
def test_non_finite_rhs_stops_with_status_minus_2():
    ts = np.linspace(0.0, 1.0, 11)
    sol = D.solve(riccati, [1.0], (0.0, 1.0), run=[0.5], sample_times=ts)  # NaN from t = 0.5
    assert sol.status == -2 and not sol.success
    assert 0.5 - 1e-6 < sol.t < 0.5
    assert np.all(np.isfinite(sol.y)) and abs(sol.y[0] - riccati_exact(sol.t, 0.0, 1.0)) < 1e-8
    assert sol.n_filled == 5 and np.all(np.isfinite(sol.y_samples[:5]))
    assert np.all(np.isnan(sol.y_samples[5:]))  # not reached (n_filled says so)


def test_finite_time_blowup_stops_with_status_minus_2():
    # the types of the solve call above: one compilation for both
    r = D.integrate(riccati, D.no_events, np.array([-1.0]), 0.0, 2.0, (), INF, EMPTY, 1e-8,
                    1e-10, NONE, 100_000, 1e-12, 0.0)  # y = 1/(t^2/2 - 1): pole at sqrt 2
    assert r[2] == -2 and np.all(np.isfinite(r[4]))
    assert abs(r[3] - math.sqrt(2.0)) < 1e-6


# ------------------------------------------------------------------ batch


def _batch_inputs():
    omega2 = np.array([0.5, 1.0, 2.0, 4.0, 9.0, 16.0])
    runs = np.column_stack([omega2, [0.5, 0.2, 1.5, -0.3, 0.9, 0.1]])
    y0s = np.column_stack([np.linspace(1.0, 0.5, 6), np.linspace(0.0, 0.3, 6)])
    return y0s, runs, np.linspace(0.0, 20.0, 201)


@MODULES
@pytest.mark.parametrize("terminal", [(0, 0, 0, 0), (0, 1, 0, 0)])
def test_batch_equals_sequential_bitwise(M, terminal):
    y0s, runs, ts = _batch_inputs()
    term = np.array(terminal, np.bool_)
    b = M.integrate_batch(osc, osc_events, y0s, 0.0, 20.0, (), runs, ts, 1e-9, 1e-11, term,
                          100_000, 1e-12)
    assert b[5].shape[1] == b[9].max()
    if not any(terminal):
        assert b[9].max() > 16 and b[9].min() < b[9].max()  # log growth and padding exercised
    else:
        assert set(b[2]) == {0, 1}
    for i in range(len(runs)):
        r = M.integrate(osc, osc_events, y0s[i], 0.0, 20.0, (), runs[i], ts, 1e-9, 1e-11, term,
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
    # different per-run parameters give different results
    assert not np.array_equal(b[4][0], b[4][1])


@MODULES
def test_batch_independent_of_thread_count(M):
    y0s, runs, ts = _batch_inputs()
    args = (osc, osc_events, y0s, 0.0, 20.0, (), runs, ts, 1e-9, 1e-11, np.zeros(4, np.bool_),
            100_000, 1e-12)
    a = M.integrate_batch(*args)
    n = nb.get_num_threads()
    nb.set_num_threads(1)
    try:
        b = M.integrate_batch(*args)
    finally:
        nb.set_num_threads(n)
    assert all(np.array_equal(x, y, equal_nan=True) for x, y in zip(a, b))


@MODULES
def test_batch_without_samples(M):
    y0s, runs, _ = _batch_inputs()
    b = M.integrate_batch(osc, osc_events, y0s, 0.0, 20.0, (), runs, EMPTY, 1e-9, 1e-11,
                          np.zeros(4, np.bool_), 100_000, 1e-12)
    assert b[0].shape == (6, 0, 2) and np.all(b[2] == 0) and np.all(b[3] == 20.0)


# ---------------------------------------------------------------- wrapper


@MODULES
def test_solve_wrapper_and_validation(M):
    sol = M.solve(osc, [1.0, 0.0], (0.0, 10.0), run=[1.0, 0.5], events=osc_events,
                  terminal=[False, True, False, False], sample_times=[0.0, 1.0, 2.0],
                  rtol=1e-12, atol=1e-14)
    assert isinstance(sol, D.Solution) and M.Solution is D.Solution
    assert sol.success and sol.status == 1 and sol.message == "terminal event"
    assert abs(sol.t - math.pi / 3) < 1e-9 and sol.n_filled == 2
    assert list(sol.event_index) == [2, 1]
    r = run_osc(10.0, terminal=(0, 1, 0, 0), sample_times=np.array([0.0, 1.0, 2.0]), M=M)
    assert sol.t == r[3] and np.array_equal(sol.y, r[4]) and sol.n_rhs_evals == r[12]
    bad = [dict(rtol=0.0), dict(atol=-1.0), dict(sample_times=[1.0, 0.5]),
           dict(sample_times=[11.0]), dict(event_tol=0.0), dict(max_steps=0),
           dict(events=osc_events), dict(atol=np.ones(3))]
    for kw in bad:
        with pytest.raises(ValueError):
            M.solve(osc, [1.0, 0.0], (0.0, 10.0), run=[1.0, 0.5], **kw)
    with pytest.raises(ValueError):
        M.solve(osc, [1.0, np.nan], (0.0, 10.0), run=[1.0, 0.5])
