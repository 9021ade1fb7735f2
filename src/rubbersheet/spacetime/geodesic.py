"""Timelike geodesics of any metric, on the engine's compiled integrator.

A metric is a compiled *kernel* on plain floats (metric units: the time
coordinate is ``x^0 = c t`` in metres, so the speed of light of the metric is
1; lengths in metres)::

    kernel(x, params, data, g, dg) -> None

filling ``g[a, b] = g_ab(x)`` and ``dg[c, a, b] = d g_ab / d x^c``, exactly
(analytic derivatives, or :func:`metric_from_function`'s complex-step
derivatives, which are exact to rounding). ``x`` has D = 3 (2+1) or D = 4
(3+1) coordinates, time first; ``params`` is a float64 1-D array and ``data``
a tuple of arrays, both passed through untouched. From ``g`` and ``dg`` the
right-hand side forms the geodesic equation with the exact Christoffel symbols

    d^2 x^a / d tau^2 = -Gamma^a_bc u^b u^c,
    Gamma^a_bc u^b u^c = g^ad (d_b g_dc - (1/2) d_d g_bc) u^b u^c,

solving ``g a = -W`` instead of inverting g. The state is
``(x^0 .. x^(D-1), u^0 .. u^(D-1), tau)`` with ``u = dx/dtau`` the
four-velocity (``g(u, u) = -1``). The independent variable is the proper time
``tau`` or, on request, the coordinate time ``x^0`` (then every derivative is
divided by ``u^0``; ``u`` stays the four-velocity, ``tau`` is integrated
alongside). The integrator is :func:`rubbersheet.engine.dopri.integrate`
(adaptive Dormand-Prince 5(4), dense output, located events), as for the
vehicles.

Monitors along the path: the normalisation ``g(u, u)`` and the covariant
momenta ``p_a = g_ab u^b``; ``E = -p_0`` is conserved for a stationary metric
and ``L`` (``p_phi``, or ``x p_y - y p_x`` in Cartesian charts) for an
axisymmetric one.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import numba as nb
import numpy as np

from ..engine import dopri

PROPER_TIME, COORDINATE_TIME = 0.0, 1.0
PARAMETERS = {"proper_time": PROPER_TIME, "coordinate_time": COORDINATE_TIME}
CHARTS = ("polar", "cartesian", "spherical")

# event kinds of the built-in event function (rows of the spec array: kind, index, value)
CROSSING, RADIUS, RADIAL_VELOCITY = 0.0, 1.0, 2.0

NORMALISATION_TOLERANCE = 1e-8  # |g(u, u) + 1| accepted for an initial four-velocity
COMPLEX_STEP = 1e-100           # step of the complex-step derivative (exact to rounding)


@nb.njit(cache=True)
def solve_small(a, b, out):
    """Solve ``a out = b`` for a small dense matrix (Gaussian elimination with
    partial pivoting; ``a`` and ``b`` are overwritten)."""
    n = b.size
    for col in range(n):
        piv = col
        best = abs(a[col, col])
        for row in range(col + 1, n):
            if abs(a[row, col]) > best:
                best = abs(a[row, col])
                piv = row
        if piv != col:
            for j in range(n):
                a[col, j], a[piv, j] = a[piv, j], a[col, j]
            b[col], b[piv] = b[piv], b[col]
        for row in range(col + 1, n):
            f = a[row, col] / a[col, col]
            if f != 0.0:
                for j in range(col, n):
                    a[row, j] -= f * a[col, j]
                b[row] -= f * b[col]
    for row in range(n - 1, -1, -1):
        acc = b[row]
        for j in range(row + 1, n):
            acc -= a[row, j] * out[j]
        out[row] = acc / a[row, row]


@nb.njit(cache=True)
def spec_events(s, y, shared, run, out):
    """Built-in events, one per row ``(kind, index, value)`` of ``shared[1]``.

    kind 0: ``y[index] - value`` (a coordinate or velocity crossing a value;
    ``u^r`` for the apsides of a polar chart); kind 1: ``hypot(y[i], y[i+1])
    - value`` (a Cartesian radius); kind 2: ``x u^x + y u^y`` with x = y[i]
    (the sign of dr/dtau in a Cartesian chart).
    """
    spec = shared[1]
    d = (y.size - 1) // 2
    for k in range(spec.shape[0]):
        kind = spec[k, 0]
        i = int(spec[k, 1])
        if kind == 0.0:
            out[k] = y[i] - spec[k, 2]
        elif kind == 1.0:
            out[k] = math.hypot(y[i], y[i + 1]) - spec[k, 2]
        else:
            out[k] = y[i] * y[d + i] + y[i + 1] * y[d + i + 1]


@nb.njit(inline="always")
def geodesic_rates(kernel, s, y, shared, run, dydt):
    """The geodesic equations of the metric ``kernel`` (the right-hand side of
    :func:`geodesic`; D = (y.size - 1) / 2, from the state)."""
    D = (y.shape[0] - 1) // 2
    g = np.empty((D, D))
    dg = np.empty((D, D, D))
    kernel(y[:D], run[1:], shared[0], g, dg)
    w = np.empty(D)
    for d in range(D):
        acc = 0.0
        for b in range(D):
            ub = y[D + b]
            for c in range(D):
                acc += (dg[b, d, c] - 0.5 * dg[d, b, c]) * ub * y[D + c]
        w[d] = -acc
    a = np.empty(D)
    solve_small(g, w, a)
    f = 1.0 if run[0] == PROPER_TIME else 1.0 / y[D]
    for i in range(D):
        dydt[i] = y[D + i] * f
        dydt[D + i] = a[i] * f
    dydt[2 * D] = f


@nb.njit(inline="always")
def geodesic_monitor(kernel, D, states, params, data):
    """g(u, u) and the covariant momenta u_a of each state row (NaN rows skipped)."""
    n = states.shape[0]
    norm = np.full(n, np.nan)
    momenta = np.full((n, D), np.nan)
    g = np.empty((D, D))
    dg = np.empty((D, D, D))
    for k in range(n):
        if not math.isfinite(states[k, 0]):
            continue
        kernel(states[k, :D], params, data, g, dg)
        acc = 0.0
        for a in range(D):
            p = 0.0
            for b in range(D):
                p += g[a, b] * states[k, D + b]
            momenta[k, a] = p
            acc += p * states[k, D + a]
        norm[k] = acc
    return norm, momenta


@nb.njit(inline="always")
def geodesic_christoffel(kernel, D, x, params, data):
    """Christoffel symbols Gamma^a_bc and the metric g_ab at x."""
    g = np.empty((D, D))
    dg = np.empty((D, D, D))
    kernel(x, params, data, g, dg)
    ginv = np.empty((D, D))
    col = np.empty(D)
    e = np.empty(D)
    work = np.empty((D, D))
    for j in range(D):
        for i in range(D):
            e[i] = 1.0 if i == j else 0.0
            for m in range(D):
                work[i, m] = g[i, m]
        solve_small(work, e, col)
        for i in range(D):
            ginv[i, j] = col[i]
    gamma = np.zeros((D, D, D))
    for a in range(D):
        for b in range(D):
            for c in range(D):
                acc = 0.0
                for d in range(D):
                    acc += ginv[a, d] * (dg[b, d, c] + dg[c, d, b] - dg[d, b, c])
                gamma[a, b, c] = 0.5 * acc
    return gamma, g


# Metric kernels with entry points compiled once per machine (spacetime.cached
# fills it): kernel -> (integrate(y0, s0, s1, shared, run, ts, rtol, atol,
# terminal, max_steps, event_tol, first_step), monitor(states, params, data),
# christoffel(x, params, data)).
CACHED: dict = {}


def _build(kernel, dim):
    """Compile the right-hand side, monitor and Christoffel symbols of a kernel."""
    D = dim

    @nb.njit
    def rhs(s, y, shared, run, dydt):
        geodesic_rates(kernel, s, y, shared, run, dydt)

    @nb.njit
    def monitor(states, params, data):
        return geodesic_monitor(kernel, D, states, params, data)

    @nb.njit
    def christoffel(x, params, data):
        return geodesic_christoffel(kernel, D, x, params, data)

    return rhs, monitor, christoffel


_COMPILED: dict = {}


def compiled(kernel, dim: int):
    """``(rhs, monitor, christoffel)`` for a metric kernel, compiled once per process."""
    key = (kernel, dim)
    if key not in _COMPILED:
        _COMPILED[key] = _build(kernel, dim)
    return _COMPILED[key]


def _christoffel(kernel, dim: int):
    """``christoffel(x, params, data) -> (Gamma, g)`` of a kernel: cached for the built-in ones."""
    return CACHED[kernel][2] if kernel in CACHED else compiled(kernel, dim)[2]


@dataclasses.dataclass(frozen=True)
class Metric:
    """A metric for the geodesic integrator (see the module docstring).

    Parameters
    ----------
    kernel : compiled function
        ``kernel(x, params, data, g, dg)``: metric and its exact first
        derivatives at coordinates ``x`` (metric units, time first).
    dimension : int
        Number of coordinates D: 3 (2+1) or 4 (3+1).
    params : array
        Float parameters handed to the kernel.
    data : tuple of arrays
        Array data handed to the kernel.
    chart : {"polar", "cartesian", "spherical"} or None
        Meaning of the coordinates, for radii, apsides and angular momentum:
        ``(t, r, phi)``, ``(t, x, y)`` or ``(t, r, theta, phi)``.
    stationary, axisymmetric : bool
        Whether ``d_t`` and ``d_phi`` are Killing vectors (then E and L are
        conserved and monitored).
    speed_unit : float
        c (m/s): ``x^0 = c t``; reported times are ``x^0 / c`` (s).
    name : str
    """

    kernel: object
    dimension: int
    params: np.ndarray
    data: tuple
    chart: Optional[str] = None
    stationary: bool = False
    axisymmetric: bool = False
    speed_unit: float = 1.0
    name: str = "metric"

    def __post_init__(self):
        if self.dimension not in (3, 4):
            raise ValueError(f"dimension = {self.dimension!r} is not allowed: 3 (2+1) or 4 (3+1)")
        if self.chart is not None and self.chart not in CHARTS:
            raise ValueError(f"chart = {self.chart!r} is not allowed: choose one of {CHARTS} or None")
        if self.chart == "spherical" and self.dimension != 4:
            raise ValueError("chart = 'spherical' needs dimension 4")
        if self.chart in ("polar",) and self.dimension != 3:
            raise ValueError("chart = 'polar' needs dimension 3")
        params = np.ascontiguousarray(self.params, dtype=np.float64).ravel()
        object.__setattr__(self, "params", params)
        data = tuple(self.data) if len(self.data) else (np.zeros(1),)
        object.__setattr__(self, "data", data)

    def components(self, x) -> np.ndarray:
        """g_ab at coordinates x (metric units), shape (D, D)."""
        x = self._point(x)
        return _christoffel(self.kernel, self.dimension)(x, self.params, self.data)[1]

    def christoffel(self, x) -> np.ndarray:
        """Gamma^a_bc at coordinates x, shape (D, D, D) (first index raised)."""
        x = self._point(x)
        return _christoffel(self.kernel, self.dimension)(x, self.params, self.data)[0]

    def _point(self, x):
        x = np.ascontiguousarray(x, dtype=np.float64).ravel()
        if x.size != self.dimension or not np.all(np.isfinite(x)):
            raise ValueError(f"x = {x.tolist()!r} is not allowed: need {self.dimension} finite coordinates")
        return x


def metric_from_function(function, dimension: int, params=(), data=(), **metric_options) -> Metric:
    """A :class:`Metric` from a compiled function of the coordinates only.

    ``function(x, params, data, g)`` fills ``g`` (complex128, (D, D)) from
    ``x`` (complex128, (D,)). Its derivatives are taken by the complex step,
    ``d g / d x^c = Im g(x + i h e_c) / h`` with h = 1e-100: forward-mode
    differentiation that is exact to rounding (no difference is formed). The
    function must therefore be complex-analytic in x: write it with
    arithmetic and ``np.exp``, ``np.sqrt``, ``np.sin``, ... (not ``abs``,
    ``math.*``, comparisons or branches on x).
    """
    D = int(dimension)
    h = COMPLEX_STEP

    @nb.njit
    def kernel(x, params, data, g, dg):
        xc = np.empty(D, np.complex128)
        gc = np.empty((D, D), np.complex128)
        for lam in range(D):
            for i in range(D):
                xc[i] = x[i]
            xc[lam] += 1j * h
            function(xc, params, data, gc)
            for a in range(D):
                for b in range(D):
                    dg[lam, a, b] = gc[a, b].imag / h
                    if lam == 0:
                        g[a, b] = gc[a, b].real

    return Metric(kernel, D, np.asarray(params, dtype=float), tuple(data), **metric_options)


def timelike_velocity(metric: Metric, position, coordinate_velocity) -> np.ndarray:
    """The four-velocity ``u = u^0 (1, dx^i/dx^0)`` with ``g(u, u) = -1``.

    ``coordinate_velocity`` holds the D - 1 components dx^i/dx^0 (metric
    units: in polar coordinates dr/dx^0 and dphi/dx^0). Raises ValueError
    when this velocity is not timelike (it reaches the local speed of light).
    """
    x = metric._point(position)
    w = np.concatenate([[1.0], np.asarray(coordinate_velocity, dtype=float).ravel()])
    if w.size != metric.dimension or not np.all(np.isfinite(w)):
        raise ValueError(f"coordinate_velocity = {w[1:].tolist()!r} is not allowed: need "
                         f"{metric.dimension - 1} finite components")
    g = metric.components(x)
    q = float(w @ g @ w)
    if not q < 0:
        raise ValueError(f"coordinate_velocity = {w[1:].tolist()!r} is not allowed: it is not timelike "
                         f"(g(w, w) = {q:.6g} >= 0, at or beyond the local speed of light)")
    return w / math.sqrt(-q)


@dataclasses.dataclass
class Geodesic:
    """A geodesic computed by :func:`geodesic`.

    ``parameter`` holds the sample values of the independent variable
    (proper time tau or coordinate time x^0, metric units); ``coordinates``
    (n, D) and ``velocities`` (n, D, four-velocity) the states there (NaN past
    a terminal event), ``proper_time`` (n,). Events: ``event_index`` (into
    ``event_names``), ``event_direction`` (+1: - to +), ``event_parameter``,
    ``event_state`` (L, 2 D + 1). ``normalisation`` is g(u, u) (-1 exactly),
    ``momenta`` p_a = g_ab u^b at each sample; ``endpoint_normalisation`` and
    ``endpoint_momenta`` the same at ``initial_state`` and ``final_state``.
    """

    metric: Metric
    parameter_name: str
    parameter: np.ndarray
    coordinates: np.ndarray
    velocities: np.ndarray
    proper_time: np.ndarray
    normalisation: np.ndarray
    momenta: np.ndarray
    status: int
    final_parameter: float
    final_state: np.ndarray
    event_names: list
    event_index: np.ndarray
    event_direction: np.ndarray
    event_parameter: np.ndarray
    event_state: np.ndarray
    n_steps: int
    n_rejected: int
    initial_state: np.ndarray
    endpoint_normalisation: np.ndarray
    endpoint_momenta: np.ndarray

    @property
    def message(self) -> str:
        return dopri.STATUS[self.status]

    @property
    def stopped_by(self) -> Optional[str]:
        """Name of the terminal event that ended the integration, or None."""
        return self.event_names[int(self.event_index[-1])] if self.status == 1 else None

    @property
    def time(self) -> np.ndarray:
        """Coordinate time t = x^0 / c (s) at the samples."""
        return self.coordinates[:, 0] / self.metric.speed_unit

    @property
    def energy(self) -> np.ndarray:
        """E = -p_0 (conserved when the metric is stationary)."""
        return -self.momenta[:, 0]

    @property
    def angular_momentum(self) -> np.ndarray:
        """L = p_phi (polar, spherical: about the z axis) or x p_y - y p_x
        (Cartesian), metric units (m)."""
        if self.metric.chart is None:
            raise ValueError("angular_momentum needs a chart (polar, cartesian or spherical)")
        return _angular_momentum(self.metric.chart, self.coordinates, self.momenta)

    @property
    def plane_positions(self) -> np.ndarray:
        """(n, 2) positions x, y (m) in the plane of the chart (equatorial
        for a spherical chart)."""
        c = self.coordinates
        if self.metric.chart == "cartesian":
            return c[:, 1:3].copy()
        if self.metric.chart in ("polar", "spherical"):
            phi = c[:, 2] if self.metric.chart == "polar" else c[:, 3]
            rho = c[:, 1] if self.metric.chart == "polar" else c[:, 1] * np.sin(c[:, 2])
            return np.column_stack([rho * np.cos(phi), rho * np.sin(phi)])
        raise ValueError("plane_positions needs a chart")

    def drift(self) -> dict:
        """Largest deviations over the samples and the end points:
        ``normalisation`` |g(u,u) + 1|, and the relative changes of ``energy``
        (if stationary) and ``angular_momentum`` (if axisymmetric, with a chart)."""
        ok = np.isfinite(self.normalisation)
        norm = np.concatenate([self.endpoint_normalisation, self.normalisation[ok]])
        p = np.vstack([self.endpoint_momenta, self.momenta[ok]])
        out = {"normalisation": float(np.max(np.abs(norm + 1.0)))}
        if self.metric.stationary:
            out["energy"] = float(np.max(np.abs(p[:, 0] - p[0, 0])) / abs(p[0, 0]))
        if self.metric.axisymmetric and self.metric.chart is not None:
            states = np.vstack([[self.initial_state, self.final_state], self._sampled()[ok]])
            ell = _angular_momentum(self.metric.chart, states, p)
            out["angular_momentum"] = float(np.max(np.abs(ell - ell[0])) / max(abs(ell[0]), 1e-300))
        return out

    def _sampled(self):
        D = self.metric.dimension
        out = np.empty((self.coordinates.shape[0], 2 * D + 1))
        out[:, :D], out[:, D:2 * D], out[:, 2 * D] = self.coordinates, self.velocities, self.proper_time
        return out

    @property
    def apsides(self) -> np.ndarray:
        """Rows (t (s), r (m), phi (rad), kind (+1 periapsis, -1 apoapsis),
        sense (+1 counter-clockwise)) at the located turning points of r, the
        layout of :attr:`rubbersheet.engine.simulate.Run.apsides`."""
        if "apsis" not in self.event_names:
            return np.zeros((0, 5))
        j = self.event_names.index("apsis")
        D = self.metric.dimension
        rows = []
        for idx, d, y in zip(self.event_index, self.event_direction, self.event_state):
            if idx != j:
                continue
            t = y[0] / self.metric.speed_unit
            if self.metric.chart == "cartesian":
                r, phi = math.hypot(y[1], y[2]), math.atan2(y[2], y[1])
                sense = math.copysign(1.0, y[1] * y[D + 2] - y[2] * y[D + 1])
            else:
                iphi = 2 if self.metric.chart == "polar" else 3
                r, phi = y[1], y[iphi]
                sense = math.copysign(1.0, y[D + iphi])
            rows.append((t, r, phi, float(d), sense))
        return np.array(rows).reshape(-1, 5)


def _angular_momentum(chart, states, momenta):
    if chart == "polar":
        return momenta[:, 2].copy()
    if chart == "spherical":
        return momenta[:, 3].copy()
    return states[:, 1] * momenta[:, 2] - states[:, 2] * momenta[:, 1]


def geodesic(metric: Metric, position, velocity, span, *, parameter: str = "proper_time",
             samples=None, radius_bounds=None, record_apsides: bool = True,
             crossings: Sequence[tuple] = (), rtol: float = 1e-12, atol: float = 1e-14,
             max_steps: int = 5_000_000, event_tol: float = 1e-12, first_step: float = 0.0) -> Geodesic:
    """Integrate a timelike geodesic.

    Parameters
    ----------
    metric : Metric
    position : array (D,)
        Initial coordinates x^a (metric units: x^0 = c t, lengths in m).
    velocity : array (D,)
        Initial four-velocity u^a with g(u, u) = -1 (see :func:`timelike_velocity`).
    span : (float, float)
        Start and end of the independent variable (metric units, m).
    parameter : {"proper_time", "coordinate_time"}
        The independent variable: tau, or x^0 (then ``samples`` are coordinate
        times c t, convenient for comparing with simulated vehicles).
    samples : array, optional
        Values of the parameter at which to store the state (sorted, in span).
    radius_bounds : (float, float), optional
        Terminal events where the chart radius leaves [r_min, r_max] (m).
    record_apsides : bool
        Log the turning points of r (needs a chart).
    crossings : sequence of (index, value, terminal)
        Further events where state component ``index`` (0 .. 2 D; D + a is
        u^a, 2 D is tau) crosses ``value``.
    rtol, atol, max_steps, event_tol, first_step
        As in :func:`rubbersheet.engine.dopri.integrate`.

    Returns
    -------
    Geodesic
    """
    x0, u0 = _checked_start(metric, position, velocity, parameter)
    s0, s1 = _checked_span(span, rtol, atol, event_tol)
    spec, terminal, names = _event_spec(metric, x0, record_apsides, radius_bounds, crossings)
    ts = _checked_samples(samples, s0, s1)
    integrate, monitor = _entry_points(metric)
    y0 = np.concatenate([x0, u0, [0.0]])
    run = np.concatenate([[PARAMETERS[parameter]], metric.params])
    shared = (metric.data, spec)
    r = integrate(y0, s0, s1, shared, run, ts, float(rtol), float(atol), terminal, int(max_steps),
                  float(event_tol), float(first_step))
    return _geodesic_of(metric, parameter, ts, y0, names, r, monitor)


def _checked_start(metric, position, velocity, parameter):
    """``(x0, u0)`` as float arrays, after checking the metric, the parameter
    and that u0 is a timelike four-velocity (g(u, u) = -1; u^0 > 0 for
    coordinate time)."""
    if not isinstance(metric, Metric):
        raise ValueError(f"metric = {metric!r} is not allowed: must be a spacetime.Metric")
    if parameter not in PARAMETERS:
        raise ValueError(f"parameter = {parameter!r} is not allowed: choose one of {list(PARAMETERS)}")
    D = metric.dimension
    x0 = metric._point(position)
    u0 = np.ascontiguousarray(velocity, dtype=np.float64).ravel()
    if u0.size != D or not np.all(np.isfinite(u0)):
        raise ValueError(f"velocity = {u0.tolist()!r} is not allowed: need {D} finite components")
    norm = float(u0 @ metric.components(x0) @ u0)
    if not abs(norm + 1.0) < NORMALISATION_TOLERANCE:
        raise ValueError(f"velocity is not allowed: g(u, u) = {norm:.12g}, a timelike four-velocity has "
                         "g(u, u) = -1 (build one with timelike_velocity)")
    if parameter == "coordinate_time" and not u0[0] > 0:
        raise ValueError("velocity is not allowed: u^0 must be > 0 to use coordinate time")
    return x0, u0


def _checked_span(span, rtol, atol, event_tol):
    """``(s0, s1)`` of the span, after checking it and the tolerances."""
    s0, s1 = (float(v) for v in span)
    if not (math.isfinite(s0) and math.isfinite(s1) and s1 != s0):
        raise ValueError(f"span = {span!r} is not allowed: need two different finite values")
    for name, value, ok in (("rtol", rtol, 0 < rtol < 1), ("atol", atol, atol > 0),
                            ("event_tol", event_tol, event_tol > 0)):
        if not (math.isfinite(value) and ok):
            raise ValueError(f"{name} = {value!r} is not allowed")
    return s0, s1


def _event_spec(metric, x0, record_apsides, radius_bounds, crossings):
    """``(spec, terminal, names)`` of the events: the apsides (logged), the
    radius bounds (terminal) and the further crossings, in that order."""
    D = metric.dimension
    spec, terminal, names = [], [], []
    if record_apsides and metric.chart is not None:
        if metric.chart == "cartesian":
            spec.append((RADIAL_VELOCITY, 1, 0.0))
        else:
            spec.append((CROSSING, D + 1, 0.0))
        terminal.append(False)
        names.append("apsis")
    if radius_bounds is not None:
        if metric.chart is None:
            raise ValueError("radius_bounds needs a metric with a chart")
        lo, hi = (float(v) for v in radius_bounds)
        if not lo < hi:
            raise ValueError(f"radius_bounds = {radius_bounds!r} is not allowed: need r_min < r_max")
        r_start = math.hypot(x0[1], x0[2]) if metric.chart == "cartesian" else x0[1]
        if not lo <= r_start <= hi:
            raise ValueError(f"position is not allowed: r = {r_start:.6g} m lies outside radius_bounds {radius_bounds}")
        kind = RADIUS if metric.chart == "cartesian" else CROSSING
        spec += [(kind, 1, lo), (kind, 1, hi)]
        terminal += [True, True]
        names += ["inner", "outer"]
    for k, crossing in enumerate(crossings):
        index, value, stop = crossing
        if not 0 <= int(index) <= 2 * D:
            raise ValueError(f"crossings[{k}] = {crossing!r} is not allowed: index must be in [0, {2 * D}]")
        spec.append((CROSSING, int(index), float(value)))
        terminal.append(bool(stop))
        names.append(f"crossing[{k}]")
    return np.array(spec, dtype=np.float64).reshape(-1, 3), np.array(terminal, dtype=np.bool_), names


def _checked_samples(samples, s0, s1) -> np.ndarray:
    """The sample values as a float array (empty for None), checked to be
    finite, sorted in the direction of integration and within the span."""
    direction = 1.0 if s1 > s0 else -1.0
    ts = np.zeros(0) if samples is None else np.ascontiguousarray(samples, dtype=np.float64).ravel()
    if ts.size and (not np.all(np.isfinite(ts)) or np.any(np.diff(ts) * direction < 0)
                    or (ts[0] - s0) * direction < 0 or (ts[-1] - s1) * direction > 0):
        raise ValueError("samples must be finite, sorted and lie within span")
    return ts


def _entry_points(metric):
    """``(integrate, monitor)`` of the metric's kernel: the ones cached on
    disk for a built-in kernel, else compiled in this process."""
    if metric.kernel in CACHED:
        integrate, monitor, _ = CACHED[metric.kernel]
        return integrate, monitor
    rhs, monitor, _ = compiled(metric.kernel, metric.dimension)

    def integrate(*args):
        return dopri.integrate(rhs, spec_events, *args)

    return integrate, monitor


def _geodesic_of(metric, parameter, ts, y0, names, r, monitor) -> Geodesic:
    """The :class:`Geodesic` of the integrator's result ``r`` (RuntimeError
    if the integration failed), with the monitors at the samples and the
    end points."""
    D = metric.dimension
    samples_y, status = r[0], int(r[2])
    if status < 0:
        raise RuntimeError(f"geodesic integration failed: {dopri.STATUS[status]} at parameter {r[3]:.6g} "
                           "(the metric may have become degenerate there, e.g. alpha^2 <= 0)")
    norm_s, momenta = monitor(samples_y, metric.params, metric.data)
    end_norm, end_momenta = monitor(np.vstack([y0, r[4]]), metric.params, metric.data)
    return Geodesic(metric, parameter, ts, samples_y[:, :D].copy(), samples_y[:, D:2 * D].copy(),
                    samples_y[:, 2 * D].copy(), norm_s, momenta, status, float(r[3]), r[4].copy(), names,
                    r[5], r[6], r[7], r[8], int(r[10]), int(r[11]), y0, end_norm, end_momenta)
