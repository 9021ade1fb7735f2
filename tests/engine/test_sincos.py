"""engine.sincos against the C library (NumPy's sin and cos, correctly rounded
on these arguments to within the 1 ulp asserted)."""


import numba as nb
import numpy as np
import pytest

from rubbersheet.engine.sincos import REDUCTION_LIMIT, sincos


@nb.njit
def _both(xs):
    s, c = np.empty_like(xs), np.empty_like(xs)
    for i in range(xs.size):
        s[i], c[i] = sincos(xs[i])
    return s, c


def _ulps(got, want):
    """Error in units of the last place of max(|want|, 1e-3): below 1e-3 the
    reduction's absolute error (|n| 1e-27) may exceed the result's own ulp."""
    return np.abs(got - want) / np.spacing(np.maximum(np.abs(want), 1e-3))


@pytest.mark.parametrize("bound", [1.0, 50.0, 1e5, REDUCTION_LIMIT])
def test_within_one_ulp_on_random_angles(bound):
    xs = np.random.default_rng(7).uniform(-bound, bound, 400_000)
    s, c = _both(xs)
    assert _ulps(s, np.sin(xs)).max() <= 1.0
    assert _ulps(c, np.cos(xs)).max() <= 1.0
    big = np.abs(np.sin(xs)) > 1e-3
    assert np.abs(s - np.sin(xs))[big].max() <= np.spacing(np.abs(np.sin(xs[big]))).max()


def test_quadrants_and_multiples_of_half_pi():
    """Every quadrant, both signs; near k pi/2 the absolute error stays tiny
    (the results there are themselves ~1e-16; the bound is |n| times the
    error of the two-part pi/2, 1.5e-27, with room for rounding)."""
    ks = np.arange(-400, 401)
    xs = ks * (np.pi / 2)
    s, c = _both(xs)
    assert np.abs(s - np.sin(xs)).max() < 1e-23
    assert np.abs(c - np.cos(xs)).max() < 1e-23
    near = np.concatenate([xs + 1e-9, xs - 0.7, xs + 0.785])
    s, c = _both(near)
    assert np.abs(s - np.sin(near)).max() <= 1.2e-16
    assert np.abs(c - np.cos(near)).max() <= 1.2e-16


def test_exact_values_signs_and_the_c_library_beyond_the_limit():
    s, c = _both(np.array([0.0, -0.0, 1e-300, -1e-300]))
    assert list(s) == [0.0, 0.0, 1e-300, -1e-300] and list(c) == [1.0] * 4  # (sin(-0) is +0 here)
    big = np.array([REDUCTION_LIMIT * 1.5, -3e10, 1e300])
    s, c = _both(big)
    assert np.array_equal(s, np.sin(big)) and np.array_equal(c, np.cos(big))
    s, c = _both(np.array([np.inf, -np.inf, np.nan]))
    assert np.isnan(s).all() and np.isnan(c).all()
