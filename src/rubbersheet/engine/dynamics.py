"""Equations of motion on any height field (paper eqs. eomGen1/2, S1, S2).

State per vehicle: position ``(x, y)`` (m) and heading ``psi`` (rad, direction
of motion in the lab frame). With the unit velocity ``u = (cos psi, sin psi)``,

    dx/dt = v cos psi,   dy/dt = v sin psi,
    dpsi/dt = (C g / v) [ (grad z x u) + epsilon (grad z . u) ],

where ``grad z x u = z_x sin psi - z_y cos psi``. The first bracket is eomGen1/2
(``d = -grad z``) written for the heading, so ``|velocity| = v`` holds exactly;
the second is the centre-of-mass imbalance of S1/S2 (``|a| = k (sin theta +
epsilon cos theta)``) for a slope of any direction. docs/dynamics.md derives it.
"""

from __future__ import annotations

import math

import numba as nb

from ..physics.speed import MIN_SPEED_FRACTION
from ..physics.vehicle import GRAVITY
from .layout import APSIS, BIAS, CAP, EVENTS_PER_VEHICLE, FRAME, NP, RADIUS, SPEED, TURNING


@nb.njit(cache=True, inline="always")
def _speed_params(run, b):
    """The speed law's parameters as a tuple (no array view in the hot loop)."""
    return (run[b + SPEED], run[b + SPEED + 1], run[b + SPEED + 2], run[b + SPEED + 3])


def make_rhs(slope_kernel, speed_kernel):
    """Compile the right-hand side ``rhs(t, y, shared, run, dydt)`` for a
    field's slope kernel and a speed law; ``shared = (field data, bounds)``."""

    @nb.njit
    def rhs(t, y, shared, run, dydt):
        data = shared[0]
        for i in range(y.shape[0] // 3):
            zx, zy = slope_kernel(t, i, y, run, data)
            b = NP * i
            v = speed_kernel(t, math.atan(math.hypot(zx, zy)), _speed_params(run, b))
            v = max(v, MIN_SPEED_FRACTION * run[b + SPEED])
            c, s = math.cos(y[3 * i + 2]), math.sin(y[3 * i + 2])
            dydt[3 * i] = v * c
            dydt[3 * i + 1] = v * s
            dydt[3 * i + 2] = run[b + TURNING] * GRAVITY / v * (
                (zx * s - zy * c) + run[b + BIAS] * (zx * c + zy * s))

    return rhs


def make_observer(height_kernel, speed_kernel):
    """Compile ``observe(t, y, shared, run, out)``: height, speed and tilt of
    every vehicle (``out`` shape (N, 3)), for the trajectory's outputs."""

    @nb.njit
    def observe(t, y, shared, run, out):
        data = shared[0]
        for i in range(y.shape[0] // 3):
            z, zx, zy = height_kernel(t, i, y, run, data)
            tilt = math.atan(math.hypot(zx, zy))
            b = NP * i
            v = speed_kernel(t, tilt, _speed_params(run, b))
            out[i, 0] = z
            out[i, 1] = max(v, MIN_SPEED_FRACTION * run[b + SPEED])
            out[i, 2] = tilt

    return observe


@nb.njit(cache=True)
def vehicle_events(t, y, shared, run, out):
    """Event functions; each fires where it changes sign.

    Per vehicle: ``CAP`` r - (R0 + R_v) (only with a cap), ``FRAME``
    (R - R_v) - r, ``APSIS`` r . u (the sign of dr/dt: - to + at a periapsis,
    + to - at an apoapsis). Then one per pair: distance - (R_vi + R_vj).
    """
    bounds = shared[1]
    frame, cap = bounds[0], bounds[1]
    n = y.shape[0] // 3
    for i in range(n):
        x0, y0, psi = y[3 * i], y[3 * i + 1], y[3 * i + 2]
        r = math.hypot(x0, y0)
        a = run[NP * i + RADIUS]
        e = EVENTS_PER_VEHICLE * i
        out[e + CAP] = r - (cap + a) if cap > 0.0 else 1.0
        out[e + FRAME] = (frame - a) - r if frame < math.inf else 1.0
        out[e + APSIS] = x0 * math.cos(psi) + y0 * math.sin(psi)
    k = EVENTS_PER_VEHICLE * n
    for i in range(n):
        for j in range(i + 1, n):
            d = math.hypot(y[3 * i] - y[3 * j], y[3 * i + 1] - y[3 * j + 1])
            out[k] = d - (run[NP * i + RADIUS] + run[NP * j + RADIUS])
            k += 1
