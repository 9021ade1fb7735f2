"""Geodesics of the built-in metrics, compiled once per machine.

As :mod:`rubbersheet.engine.builtin` does for the vehicles: numba caches a
function on disk that passes a right-hand side named at module level as a
:class:`rubbersheet.engine.kernels.Ref`, so
each built-in metric kernel (Schwarzschild, the axisymmetric vehicle metric
in both of its forms) gets a module-level right-hand side, an integrator
entry point and a monitor here, registered in
:data:`rubbersheet.spacetime.geodesic.CACHED` (which :func:`geodesic` uses).
Metrics from other kernels (``metric_from_function``, the S7 metric of a
height field) compile in each process as before. A new built-in metric: its
three functions below and one entry in ``CACHED``.
"""

from __future__ import annotations

import numba as nb

from ..engine import builtin, dopri
from ..engine.kernels import Ref
from .axisymmetric import axisymmetric_kernel
from .geodesic import CACHED, geodesic_christoffel, geodesic_monitor, geodesic_rates, spec_events
from .schwarzschild import schwarzschild_kernel


@nb.njit(cache=True)
def schwarzschild_rhs(s, y, shared, run, dydt):
    geodesic_rates(schwarzschild_kernel, s, y, shared, run, dydt)


SCHWARZSCHILD_RHS, SPEC_EVENTS = Ref(schwarzschild_rhs), Ref(spec_events)


@nb.njit(cache=True, error_model="numpy")
def schwarzschild_integrate(y0, s0, s1, shared, run, ts, rtol, atol, terminal, max_steps, event_tol,
                            first_step):
    return dopri.integrate_inlined(SCHWARZSCHILD_RHS, SPEC_EVENTS, y0, s0, s1, shared, run, ts, rtol, atol,
                           terminal, max_steps, event_tol, first_step)


@nb.njit(cache=True)
def schwarzschild_monitor(states, params, data):
    return geodesic_monitor(schwarzschild_kernel, 4, states, params, data)


@nb.njit(cache=True)
def axisymmetric_rhs(s, y, shared, run, dydt):
    geodesic_rates(axisymmetric_kernel, s, y, shared, run, dydt)


AXISYMMETRIC_RHS = Ref(axisymmetric_rhs)


@nb.njit(cache=True, error_model="numpy")
def axisymmetric_integrate(y0, s0, s1, shared, run, ts, rtol, atol, terminal, max_steps, event_tol,
                           first_step):
    return dopri.integrate_inlined(AXISYMMETRIC_RHS, SPEC_EVENTS, y0, s0, s1, shared, run, ts, rtol, atol,
                           terminal, max_steps, event_tol, first_step)


@nb.njit(cache=True)
def axisymmetric_monitor(states, params, data):
    return geodesic_monitor(axisymmetric_kernel, 3, states, params, data)


@nb.njit(cache=True)
def schwarzschild_christoffel(x, params, data):
    return geodesic_christoffel(schwarzschild_kernel, 4, x, params, data)


@nb.njit(cache=True)
def axisymmetric_christoffel(x, params, data):
    return geodesic_christoffel(axisymmetric_kernel, 3, x, params, data)


def _announced(dispatcher):
    return lambda *args: builtin.call(dispatcher, *args)


CACHED[schwarzschild_kernel] = tuple(_announced(f) for f in (
    schwarzschild_integrate, schwarzschild_monitor, schwarzschild_christoffel))
CACHED[axisymmetric_kernel] = tuple(_announced(f) for f in (
    axisymmetric_integrate, axisymmetric_monitor, axisymmetric_christoffel))
