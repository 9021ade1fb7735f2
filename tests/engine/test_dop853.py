"""Tests of the compiled DOP853 integrator (rubbersheet.engine.dop853).

Same API as rubbersheet.engine.dopri: the tests of the shared semantics
(events, samples, batch, wrapper) run on both modules in test_integrator.py;
both take their right-hand sides from support/odes.py. Here the tableau (order
conditions), the orders 8 / 7 of the step and of the dense output (slow set),
the comparison with SciPy's DOP853 and the DOP853 specific counts and
non-finite handling. Few
distinct right-hand sides, so few numba specialisations (~2 s each).
"""

import functools
import itertools
import math

import numba as nb
import numpy as np
import pytest
from scipy.integrate import DOP853, solve_ivp

from rubbersheet.engine import dop853 as P

from support.odes import INF, log_slope, lotka, riccati, riccati_exact  # (shared with test_integrator.py)

EMPTY = np.zeros(0)


@nb.njit
def kepler(t, y, shared, run, dydt):
    """q'' = -q / |q|^3 (y = q, q')."""
    r3 = (y[0] * y[0] + y[1] * y[1]) ** 1.5
    dydt[0] = y[2]
    dydt[1] = y[3]
    dydt[2] = -y[0] / r3
    dydt[3] = -y[1] / r3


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


@pytest.mark.slow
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


@pytest.mark.slow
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


# ------------------------------------------------------------ non-finite


@pytest.mark.slow  # a kernel of its own, compiled for this test alone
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
