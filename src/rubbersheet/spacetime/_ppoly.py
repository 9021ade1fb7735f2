"""Compiled evaluation of piecewise polynomials (SciPy's ``PPoly`` layout).

A piecewise polynomial is a pair ``(breaks, coef)``: ``breaks`` (n + 1,)
increasing, ``coef`` (order + 1, n) with the highest power first, so that on
``[breaks[i], breaks[i + 1]]``

    p(x) = sum_m coef[m, i] (x - breaks[i])^(order - m).

Outside the breaks the end pieces are continued (SciPy's ``extrapolate=True``).
Unit-free, no validation: :func:`pack` converts a SciPy object once.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from scipy.interpolate import PPoly


def pack(poly: PPoly) -> tuple[np.ndarray, np.ndarray]:
    """``(breaks, coef)`` as C-contiguous float64 arrays for the compiled core."""
    return (np.ascontiguousarray(poly.x, dtype=np.float64),
            np.ascontiguousarray(poly.c, dtype=np.float64))


def placeholder() -> tuple[np.ndarray, np.ndarray]:
    """A zero polynomial on [0, 1], for kernels that carry an unused slot."""
    return np.array([0.0, 1.0]), np.zeros((1, 1))


@nb.njit(cache=True)
def interval(x, breaks):
    """Index i of the piece holding x (end pieces continued)."""
    n = breaks.size - 1
    lo, hi = 0, n
    # bisection for the last break <= x
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if breaks[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@nb.njit(cache=True)
def value(x, breaks, coef):
    """p(x)."""
    i = interval(x, breaks)
    dx = x - breaks[i]
    v = 0.0
    for m in range(coef.shape[0]):
        v = v * dx + coef[m, i]
    return v


@nb.njit(cache=True)
def value_and_derivative(x, breaks, coef):
    """p(x) and p'(x) (Horner on both)."""
    i = interval(x, breaks)
    dx = x - breaks[i]
    v = 0.0
    d = 0.0
    for m in range(coef.shape[0]):
        d = d * dx + v
        v = v * dx + coef[m, i]
    return v, d


@nb.njit(cache=True)
def column_value_and_derivative(x, breaks, coef, j):
    """Value and derivative of column j of a vector-valued piecewise
    polynomial, ``coef`` (order + 1, n, m)."""
    i = interval(x, breaks)
    dx = x - breaks[i]
    v = 0.0
    d = 0.0
    for m in range(coef.shape[0]):
        d = d * dx + v
        v = v * dx + coef[m, i, j]
    return v, d
