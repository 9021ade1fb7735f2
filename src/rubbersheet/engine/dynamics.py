"""Equations of motion on any height field (paper eqs. eomGen1/2, S1, S2).

State per vehicle: position ``(x, y)`` (m) and heading ``psi`` (rad, direction
of motion in the lab frame). With the unit velocity ``u = (cos psi, sin psi)``,

    dx/dt = v cos psi,   dy/dt = v sin psi,
    dpsi/dt = (C g / v) [ (grad z x u) + epsilon (grad z . u) ],
    v = max(v_law - kappa (grad z . u), 0.05 v_law),

where ``grad z x u = z_x sin psi - z_y cos psi``. The first bracket is eomGen1/2
(``d = -grad z``) written for the heading, so ``|velocity| = v`` holds exactly;
the second is the centre-of-mass imbalance of S1/S2 (``|a| = k (sin theta +
epsilon cos theta)``) for a slope of any direction. ``v_law`` is the speed
law's value and ``kappa`` the motor's droop (0: the speed the law sets).
docs/dynamics.md derives it.

:func:`make_rhs` asks the field for one vehicle's slope at a time;
:func:`make_group_rhs` takes all slopes from one call (a direct sum or the
FMM, engine.coupling) and can move rigid groups of touching vehicles
together; :func:`system_events` has one contact event for all pairs
(docs/many-vehicles.md).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..physics.speed import loaded_speed
from ..physics.vehicle import GRAVITY
from .contact import min_gap, rigid_groups
from .layout import (APSIS, BIAS, CAP, EVENTS_PER_VEHICLE, FRAME, LEVEL_PITCH, MOTOR, NP, PITCH_AMP, RADIUS,
                     ROLL_AMP, SENSOR, SPEED, TURNING)
from .sincos import REDUCTION_LIMIT, reduced_sincos, sincos


@nb.njit(cache=True, inline="always")
def _speed_params(run, b):
    """The speed law's SPEED_PARAMS parameters as a tuple (no array view in the
    hot loop: a view costs about 15 % of a batch run); the kernel applies the
    motor limits stored in the last two slots (physics.speed). Written out:
    tests/spacetime/test_design.py checks its length against SPEED_PARAMS."""
    return (run[b + SPEED + 0], run[b + SPEED + 1], run[b + SPEED + 2], run[b + SPEED + 3], run[b + SPEED + 4],
            run[b + SPEED + 5], run[b + SPEED + 6], run[b + SPEED + 7], run[b + SPEED + 8], run[b + SPEED + 9],
            run[b + SPEED + 10], run[b + SPEED + 11], run[b + SPEED + 12], run[b + SPEED + 13], run[b + SPEED + 14],
            run[b + SPEED + 15], run[b + SPEED + 16], run[b + SPEED + 17], run[b + SPEED + 18], run[b + SPEED + 19],
            run[b + SPEED + 20], run[b + SPEED + 21], run[b + SPEED + 22], run[b + SPEED + 23], run[b + SPEED + 24],
            run[b + SPEED + 25], run[b + SPEED + 26], run[b + SPEED + 27], run[b + SPEED + 28], run[b + SPEED + 29],
            run[b + SPEED + 30], run[b + SPEED + 31], run[b + SPEED + 32], run[b + SPEED + 33], run[b + SPEED + 34],
            run[b + SPEED + 35], run[b + SPEED + 36], run[b + SPEED + 37], run[b + SPEED + 38], run[b + SPEED + 39],
            run[b + SPEED + 40], run[b + SPEED + 41], run[b + SPEED + 42], run[b + SPEED + 43], run[b + SPEED + 44],
            run[b + SPEED + 45], run[b + SPEED + 46], run[b + SPEED + 47], run[b + SPEED + 48], run[b + SPEED + 49],
            run[b + SPEED + 50], run[b + SPEED + 51])


@nb.njit(inline="always")
def sensed_tilt(zx, zy, heading, run, b):
    """The tilt (rad) the car at ``run[b:]`` senses and reports on the slope
    (zx, zy) heading ``heading`` (rad): the sheet's, ``atan |grad z|``,
    without a chassis; with one (``run[b + SENSOR]`` 1), its rigid body's,
    the slope along the heading plus the level pitch and the slope across
    it, each amplified by its tipping gain (physics.chassis,
    ``Chassis.sensor_gains``; docs/dynamics.md)."""
    if run[b + SENSOR] == 0.0:
        return math.atan(math.hypot(zx, zy))
    s, c = sincos(heading)
    pitch = (zx * c + zy * s + run[b + LEVEL_PITCH]) * run[b + PITCH_AMP]
    roll = (zy * c - zx * s) * run[b + ROLL_AMP]
    return math.atan(math.hypot(pitch, roll))


@nb.njit(inline="always")
def vehicle_rates(t, i, zx, zy, y, run, dydt, speed_kernel):
    """dx/dt, dy/dt, dpsi/dt of vehicle i given grad z_i = (zx, zy): the
    equations of the module docstring (eomGen1/2 with the S1 imbalance)."""
    b = NP * i
    v = speed_kernel(t, sensed_tilt(zx, zy, y[3 * i + 2], run, b), _speed_params(run, b))
    rates_at_speed(i, v, zx, zy, y, run, dydt)


@nb.njit(inline="always")
def rates_at_speed(i, v, zx, zy, y, run, dydt):
    """:func:`vehicle_rates` for the speed law's value v (m/s; the law's
    kernel has applied the motor limits, physics.speed)."""
    b = NP * i
    s, c = sincos(y[3 * i + 2])
    dydt[3 * i], dydt[3 * i + 1], dydt[3 * i + 2] = heading_rates(v, zx, zy, s, c, run[b + TURNING],
                                                                 run[b + BIAS], run[b + MOTOR])


@nb.njit(inline="always")
def heading_rates(v, zx, zy, s, c, turning, bias, droop):
    """(dx/dt, dy/dt, dpsi/dt) for the speed law's value v (m/s) with heading
    sine s and cosine c on the slope (zx, zy): eqs. eomGen1/2 with the S1
    imbalance ``bias``, at the speed the motor reaches under the load
    (:func:`driven_speed`; the one place where the motor's ``droop`` acts, for
    the one-run code, the lanes and the noisy runs alike)."""
    uphill = zx * c + zy * s
    v = loaded_speed(v, uphill, droop)
    return v * c, v * s, turning * GRAVITY / v * ((zx * s - zy * c) + bias * uphill)


@nb.njit(inline="always")
def driven_speed(v, zx, zy, heading, droop):
    """The speed (m/s) :func:`heading_rates` drives at, for the observers:
    the law's v slowed by the motor's droop (m/s per unit slope) on the
    uphill slope along the heading (rad)."""
    s, c = sincos(heading)
    return loaded_speed(v, zx * c + zy * s, droop)


def make_rhs(slope_kernel, speed_kernel):
    """Compile the right-hand side ``rhs(t, y, shared, run, dydt)`` for a
    field's slope kernel and a speed law; ``shared = (field data, bounds)``."""

    @nb.njit
    def rhs(t, y, shared, run, dydt):
        data = shared[0]
        for i in range(y.shape[0] // 3):
            zx, zy = slope_kernel(t, i, y, run, data)
            vehicle_rates(t, i, zx, zy, y, run, dydt, speed_kernel)

    return rhs


def make_observer(height_kernel, speed_kernel):
    """Compile ``observe(t, y, shared, run, out)``: height, speed and tilt of
    every vehicle (``out`` shape (N, 3)), for the trajectory's outputs."""

    @nb.njit
    def observe(t, y, shared, run, out):
        data = shared[0]
        for i in range(y.shape[0] // 3):
            z, zx, zy = height_kernel(t, i, y, run, data)
            b = NP * i
            tilt = sensed_tilt(zx, zy, y[3 * i + 2], run, b)
            v = speed_kernel(t, tilt, _speed_params(run, b))
            out[i, 0] = z
            out[i, 1] = driven_speed(v, zx, zy, y[3 * i + 2], run[b + MOTOR])
            out[i, 2] = tilt

    return observe


# -- many vehicles: all slopes at once, rigid groups, one contact event ----------

def per_vehicle_slopes(slope_kernel):
    """``slopes(t, y, run, data, out)`` filling ``out[i] = grad z_i`` (N, 2) from a
    field's per-vehicle slope kernel (any field)."""

    @nb.njit
    def slopes(t, y, run, data, out):
        for i in range(y.shape[0] // 3):
            out[i, 0], out[i, 1] = slope_kernel(t, i, y, run, data)

    return slopes


def per_vehicle_heights(height_kernel):
    """``heights(t, y, run, data, z, grad)`` from a field's per-vehicle height kernel."""

    @nb.njit
    def heights(t, y, run, data, z, grad):
        for i in range(y.shape[0] // 3):
            z[i], grad[i, 0], grad[i, 1] = height_kernel(t, i, y, run, data)

    return heights


def make_group_rhs(slopes_kernel, speed_kernel, cohere):
    """The right-hand side of :func:`make_rhs` with all slopes computed in one
    call (``slopes_kernel``: direct sum or FMM, engine.coupling) and, if
    ``cohere``, the members of rigid groups moved rigidly
    (:func:`rubbersheet.engine.contact.rigid_groups`; ``shared[2]`` holds the
    group labels, ``shared[3]`` their number)."""

    @nb.njit
    def rhs(t, y, shared, run, dydt):
        data = shared[0]
        n = y.shape[0] // 3
        grad = np.empty((n, 2))
        slopes_kernel(t, y, run, data, grad)
        for i in range(n):
            zx, zy = grad[i, 0], grad[i, 1]
            vehicle_rates(t, i, zx, zy, y, run, dydt, speed_kernel)
        if cohere:
            rigid_groups(y, dydt, shared[2], shared[3])

    return rhs


def make_group_observer(heights_kernel, speed_kernel):
    """:func:`make_observer` with all heights computed in one call."""

    @nb.njit
    def observe(t, y, shared, run, out):
        n = y.shape[0] // 3
        z = np.empty(n)
        grad = np.empty((n, 2))
        heights_kernel(t, y, run, shared[0], z, grad)
        for i in range(n):
            b = NP * i
            tilt = sensed_tilt(grad[i, 0], grad[i, 1], y[3 * i + 2], run, b)
            v = speed_kernel(t, tilt, _speed_params(run, b))
            out[i, 0] = z[i]
            out[i, 1] = driven_speed(v, grad[i, 0], grad[i, 1], y[3 * i + 2], run[b + MOTOR])
            out[i, 2] = tilt

    return observe


# bounds passed to system_events (shared[1]): frame and cap radii as in
# field.bounds, then whether apsides are tracked
BOUND_FRAME, BOUND_CAP, BOUND_APSIDES = 0, 1, 2


@nb.njit(cache=True, inline="always")
def system_events(t, y, shared, run, out):
    """Event functions for any number of vehicles.

    Per vehicle: ``CAP`` r - (R0 + R_v) (only with a cap), ``FRAME``
    (R - R_v) - r, ``APSIS`` r . u (the sign of dr/dt: - to + at a
    periapsis, + to - at an apoapsis; only where
    ``shared[1][BOUND_APSIDES]`` is set; else a constant 1). Then, where
    ``out`` has room for it, one contact event for all pairs: the smallest gap
    between vehicles not in one rigid group (``shared[2]``), found on a grid
    (:func:`rubbersheet.engine.contact.min_gap`).
    """
    n = y.shape[0] // 3
    for i in range(n):
        _events_of_vehicle(i, y, shared[1], run, out)
    if out.shape[0] > EVENTS_PER_VEHICLE * n:
        out[EVENTS_PER_VEHICLE * n] = min_gap(y, run, shared[2])


@nb.njit(cache=True, inline="always")
def lone_system_events(t, y, shared, run, out):
    """:func:`system_events` of one vehicle (no contact event: the lone
    vehicle's entry points, which so compile none of the pair search)."""
    _events_of_vehicle(0, y, shared[1], run, out)


@nb.njit(inline="always")
def _events_of_vehicle(i, y, bounds, run, out):
    """Vehicle i's (CAP, FRAME, APSIS) event values into ``out`` (:func:`system_events`)."""
    frame, cap = bounds[BOUND_FRAME], bounds[BOUND_CAP]
    apsides = bounds[BOUND_APSIDES] > 0.0
    e = EVENTS_PER_VEHICLE * i
    sin_psi, cos_psi = sincos(y[3 * i + 2]) if apsides else (0.0, 1.0)
    out[e + CAP], out[e + FRAME], out[e + APSIS] = vehicle_events(
        y[3 * i], y[3 * i + 1], sin_psi, cos_psi, run[NP * i + RADIUS], frame, cap, apsides)


@nb.njit(inline="always")
def vehicle_events(x, y, sin_psi, cos_psi, radius, frame, cap, apsides):
    """A vehicle's (CAP, FRAME, APSIS) event values (:func:`system_events`)
    from its position and the sine and cosine of its heading."""
    r = math.sqrt(x * x + y * y)
    g_cap = r - (cap + radius) if cap > 0.0 else 1.0
    g_frame = (frame - radius) - r if frame < math.inf else 1.0
    return g_cap, g_frame, (x * cos_psi + y * sin_psi if apsides else 1.0)


@nb.njit(inline="always")
def lane_system_events(y, shared, columns, out):
    """:func:`system_events` of lone vehicles, one per lane (engine.lanes):
    y (3, nl), ``columns`` the lanes' parameters (NP, nl), out (3, nl). The
    heading's sine and cosine go through out's first two rows first, so that
    both loops vectorise."""
    bounds = shared[1]
    frame, cap = bounds[BOUND_FRAME], bounds[BOUND_CAP]
    apsides = bounds[BOUND_APSIDES] > 0.0
    nl = y.shape[1]
    for l in range(nl if apsides else 0):
        out[0, l], out[1, l] = reduced_sincos(y[2, l])
    for l in range(nl if apsides else 0):
        if abs(y[2, l]) > REDUCTION_LIMIT:  # as sincos does
            out[0, l], out[1, l] = math.sin(y[2, l]), math.cos(y[2, l])
    for l in range(nl):
        out[CAP, l], out[FRAME, l], out[APSIS, l] = vehicle_events(
            y[0, l], y[1, l], out[0, l], out[1, l], columns[RADIUS, l], frame, cap, apsides)
