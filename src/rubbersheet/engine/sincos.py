"""sin and cos of one angle in one call, for the right-hand sides (numba).

A heading's sine and cosine cost a lone car's right-hand side 20 of its
34 ns through the C library's ``sin`` and ``cos``; :func:`sincos` computes
both from one argument reduction in about 10 ns, and, free of calls and
branches, it vectorises where the engine integrates several runs side by side.

Method (fdlibm, Sun Microsystems, as in most C libraries): x = n pi/2 + (a + b)
with n the nearest integer to 2x/pi and pi/2 split in a 33-bit head and its
tail (n pi/2 exact in the head for |n| < 2^20; a + b good to about 85 bits);
then fdlibm's minimax polynomials ``__kernel_sin`` and ``__kernel_cos`` on
|a| <= pi/4, and the quadrant n mod 4. Within 1 ulp of the C library's
correctly rounded value on random arguments up to ``REDUCTION_LIMIT`` in
magnitude, where the result exceeds 1e-3 (it differs by 1 ulp in about 3 % of
them; tests/engine/test_sincos.py); smaller results, near a multiple of pi/2, carry
the reduction's absolute error, about |n| 1.5e-27 (below 1e-23 for
|x| < 650). sin(-0) is +0. Beyond ``REDUCTION_LIMIT`` (rad) the C library is
called.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

REDUCTION_LIMIT = 1.0e6  # |x| (rad) up to which n pi/2 is exact in the 33-bit head (2^20 pi/2 = 1.6e6)

_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2_HEAD = 1.57079632673412561417e+00  # first 33 bits of pi/2
_PIO2_TAIL = 6.07710050650619224932e-11  # pi/2 - _PIO2_HEAD
# fdlibm's __kernel_sin and __kernel_cos coefficients
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@nb.njit(cache=True, error_model="numpy", inline="always")
def reduced_sincos(x):
    """(sin x, cos x) for |x| <= REDUCTION_LIMIT, without a branch or a call."""
    fn = np.round(x * _TWO_OVER_PI)
    r = x - fn * _PIO2_HEAD
    w = fn * _PIO2_TAIL
    a = r - w  # x - n pi/2 = a + b
    b = (r - a) - w
    z = a * a
    v = z * a
    s = a - ((z * (0.5 * b - v * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6))))) - b) - v * _S1)
    hz = 0.5 * z
    one_hz = 1.0 - hz
    c = one_hz + (((1.0 - one_hz) - hz)
                  + (z * (z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))) - a * b))
    q = np.int64(fn) & 3
    odd = (q & 1) == 1
    sin_x = c if odd else s
    cos_x = s if odd else c
    return (-sin_x if q & 2 else sin_x), (-cos_x if (q + 1) & 2 else cos_x)


@nb.njit(cache=True, error_model="numpy", inline="always")
def sincos(x):
    """(sin x, cos x) of an angle x (rad): :func:`reduced_sincos`, or the C
    library beyond ``REDUCTION_LIMIT`` (and for inf and NaN: NaN)."""
    if abs(x) <= REDUCTION_LIMIT:
        return reduced_sincos(x)
    return math.sin(x), math.cos(x)
