"""Unit-free compiled core of the membrane: bare shape and Green's functions.

Everything here is a numba-compiled function on plain floats and arrays, with
no validation: the checked, user-facing API is :class:`rubbersheet.Membrane`.
The engine calls these functions from its right-hand sides.

The sheet is described by one float64 array ``sheet`` (see :func:`sheet_array`)
so that a compiled caller needs a single argument for it.

Mathematics (``docs/membrane.md`` has the derivation)
-----------------------------------------------------
Scale lengths by the frame radius ``R``: ``zeta = (x + i y) / R`` lies in the
annulus ``q < |zeta| < 1`` with ``q = R0 / R`` (``q = 0``: the disc). With

    P(x) = (1 - x) Q(x),   Q(x) = prod_{n>=1} (1 - q^(2n) x) (1 - q^(2n) / x),

the Dirichlet Green's function of the annulus (``Laplacian G = delta``, ``G = 0``
on both circles) is

    2 pi G(zeta, w) = log|zeta - w| + log|Q(zeta / w)| - log|P(zeta conj(w))|
                      - log|zeta| log|w| / log q.

Each factor of ``Q`` is a pair of image reflections, gaining ``q^2 = (R0/R)^2``;
``N`` factors leave a relative error below ``q^(2N-1)``. For ``q = 0`` it is
the disc's image-charge Green's function of paper S9.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# Layout of the ``sheet`` array.
RADIUS, LAM, AREAL_DENSITY, Q, C_LOG, N_TERMS, INV_LOG_Q, LOG_Q1, SELF_WEIGHT = range(9)
# Reciprocals for the right-hand sides' hot path (:func:`lone_slope`), so that
# it multiplies rather than divides: 1/R (1/m), 1/(2 lam) (1/m) and the dent's
# factor 1/(2 pi sigma lam) (m/kg).
INV_RADIUS, INV_TWO_LAM, DENT_PER_MASS = range(9, 12)
SHEET_SIZE = 12

# Weight of the gradient of a vehicle's own image term in its slope (``SELF_WEIGHT``):
# the tilt of the sheet under it counts the field-point gradient of its own
# dent's regular part, half of d/dx_i H(x_i, x_i) (G is symmetric); the
# gradient of the height profile z_i(x_i) (paper eq. analSlnMem) counts all of it.
# The slope models, declared here once (the scenario's membrane.slope): weight and docs line.
SLOPE_WEIGHTS = {"tilt": 0.5, "height-profile": 1.0}
SLOPE_DOCS = {"tilt": "the slope of the sheet under the vehicle", "height-profile": "the paper's model"}

_TRUNCATION = 1e-17  # bound on the first neglected image factor


def image_terms(q: float) -> int:
    """Number of image factors of ``Q`` needed for a truncation below 1e-17."""
    if q == 0.0:
        return 0
    return max(1, math.ceil((math.log(_TRUNCATION) / math.log(q) + 1.0) / 2.0))


def sheet_array(radius, lam, areal_density, cap_radius, depression, disc_images=False,
                slope="tilt") -> np.ndarray:
    """Pack validated membrane parameters (SI units) for the compiled core.

    ``C_LOG`` is the coefficient of ``log(r/R)`` in the bare shape (paper S8.1,
    eq. freeSln, constant C1); ``LOG_Q1`` is ``log Q(1)`` for the self term.
    ``disc_images``: load the sheet through the disc's Green's function even
    with a cap (the paper's model, eq. analSlnMem): no cap images.
    ``slope``: "tilt" (the slope of the sheet under a vehicle) or
    "height-profile" (the gradient of z_i(x_i), the paper's), stored as
    ``SELF_WEIGHT`` = 0.5 or 1.0 (see :data:`SLOPE_WEIGHTS`).
    """
    q = cap_radius / radius
    sheet = np.zeros(SHEET_SIZE)
    sheet[RADIUS], sheet[LAM], sheet[AREAL_DENSITY], sheet[Q] = radius, lam, areal_density, q
    if q > 0.0:
        sag = (radius**2 - cap_radius**2) / (4.0 * lam)
        sheet[C_LOG] = (depression - sag) / math.log(radius / cap_radius)
        sheet[INV_LOG_Q] = 0.0 if disc_images else 1.0 / math.log(q)
    n = 0 if disc_images else image_terms(q)
    sheet[N_TERMS] = n
    sheet[LOG_Q1] = 2.0 * sum(math.log1p(-(q ** (2 * k))) for k in range(1, n + 1))
    sheet[SELF_WEIGHT] = SLOPE_WEIGHTS[slope]
    sheet[INV_RADIUS], sheet[INV_TWO_LAM] = 1.0 / radius, 1.0 / (2.0 * lam)
    sheet[DENT_PER_MASS] = 1.0 / (2.0 * math.pi * areal_density * lam)
    return sheet


@nb.njit(cache=True, fastmath=False)
def bare_height_at(r, sheet):
    """Height Z (m) of the unloaded sheet at radius r (m): paper eq. freeSln."""
    R = sheet[RADIUS]
    z = (r * r - R * R) / (4.0 * sheet[LAM])
    if sheet[C_LOG] != 0.0:
        z += sheet[C_LOG] * math.log(r / R)
    return z


@nb.njit(cache=True)
def bare_slope_at(r, sheet):
    """dZ/dr of the unloaded sheet at radius r (dimensionless)."""
    s = r / (2.0 * sheet[LAM])
    if sheet[C_LOG] != 0.0:
        s += sheet[C_LOG] / r
    return s


@nb.njit(cache=True)
def _log_p_real(t, q, n):
    """log P(t) and d log P / dt for real t in (q^2, 1)."""
    prod = 1.0 - t
    dlog = -1.0 / (1.0 - t)
    q2 = q * q
    q2n = 1.0
    for _ in range(n):
        q2n *= q2
        a = 1.0 - q2n * t
        b = 1.0 - q2n / t
        prod *= a * b
        dlog += -q2n / a + q2n / (t * t * b)
    return math.log(prod), dlog


@nb.njit(cache=True)
def self_image(rho, sheet):
    """Regular part 2 pi H(zeta, zeta) of the Green's function and d/drho.

    ``rho = |zeta|``, scaled radius. ``H`` is what remains of ``G`` after the
    free-space logarithm; it depends on ``rho`` only (rotational symmetry):
    ``2 pi H = log Q(1) - log P(rho^2) - (log rho)^2 / log q``.
    """
    n = int(sheet[N_TERMS])
    lp, dlp = _log_p_real(rho * rho, sheet[Q], n)
    h = sheet[LOG_Q1] - lp
    dh = -2.0 * rho * dlp
    if n > 0:
        lr = math.log(rho)
        h -= lr * lr * sheet[INV_LOG_Q]
        dh -= 2.0 * lr / rho * sheet[INV_LOG_Q]
    return h, dh


@nb.njit(cache=True, error_model="numpy", inline="always")
def _dlog_p_real(t, q, n):
    """d log P / dt for real t in (q^2, 1), without P itself (the hot path)."""
    dlog = -1.0 / (1.0 - t)
    q2 = q * q
    q2n = 1.0
    t2 = t * t
    for _ in range(n):
        q2n *= q2
        a = 1.0 - q2n * t
        b = 1.0 - q2n / t
        dlog += q2n * (a - t2 * b) / (t2 * a * b)  # -q2n/a + q2n/(t^2 b)
    return dlog


@nb.njit(cache=True, error_model="numpy", inline="always")
def disc_slope(x, y, mass, inv_radius, inv_two_lam, c_log, self_weight, dent_per_mass):
    """:func:`lone_slope` on a disc (no image factors, ``N_TERMS = 0``), the
    sheet's entries passed as numbers: arithmetic and one select only, so a
    loop of it over several runs vectorises (engine.lanes)."""
    r = math.sqrt(x * x + y * y)
    inv_r = 1.0 / r
    rho = r * inv_radius
    dh = -2.0 * rho * (-1.0 / (1.0 - rho * rho))  # _dlog_p_real with no factors
    dzdr = r * inv_two_lam + c_log * inv_r
    dzdr += self_weight * mass * dent_per_mass * dh * inv_radius
    at_centre = r == 0.0
    return (0.0 if at_centre else dzdr * x * inv_r), (0.0 if at_centre else dzdr * y * inv_r)


@nb.njit(cache=True, error_model="numpy", inline="always")
def lone_slope(x, y, mass, radius, sheet):
    """Slope (dimensionless) that drives a vehicle alone at (x, y): the gradient
    of :func:`lone_height` without the height, for right-hand sides.

    ``bare slope + SELF_WEIGHT * k grad 2 pi H(zeta, zeta)``: the tilt of the
    sheet under the vehicle (weight 1/2) or the gradient of its height
    profile (weight 1, paper eq. analSlnMem); docs/membrane.md.
    Multiplies by the sheet's stored reciprocals (``INV_RADIUS``, ...): the
    hot path of every right-hand side on the membrane."""
    n = int(sheet[N_TERMS])
    if n == 0:
        return disc_slope(x, y, mass, sheet[INV_RADIUS], sheet[INV_TWO_LAM], sheet[C_LOG],
                          sheet[SELF_WEIGHT], sheet[DENT_PER_MASS])
    r = math.sqrt(x * x + y * y)
    if r == 0.0:
        return 0.0, 0.0
    inv_r = 1.0 / r
    rho = r * sheet[INV_RADIUS]
    dh = -2.0 * rho * _dlog_p_real(rho * rho, sheet[Q], n)
    if n > 0:
        dh -= 2.0 * math.log(rho) * inv_r * sheet[RADIUS] * sheet[INV_LOG_Q]
    dzdr = r * sheet[INV_TWO_LAM]  # bare_slope_at, multiplied out
    if sheet[C_LOG] != 0.0:
        dzdr += sheet[C_LOG] * inv_r
    dzdr += sheet[SELF_WEIGHT] * mass * sheet[DENT_PER_MASS] * dh * sheet[INV_RADIUS]
    return dzdr * x * inv_r, dzdr * y * inv_r


@nb.njit(cache=True)
def _dlog_q(x, q, n):
    """log|Q(x)| and Q'(x)/Q(x) for complex x."""
    prod = 1.0 + 0.0j
    d = 0.0j
    inv = 1.0 / x
    q2 = q * q
    q2n = 1.0
    for _ in range(n):
        q2n *= q2
        a = 1.0 - q2n * x
        b = 1.0 - q2n * inv
        ab = a * b
        prod *= ab
        d += q2n * (inv * inv * a - b) / ab  # -q2n/a + q2n/(x^2 b), one division
    return math.log(abs(prod)), d


@nb.njit(cache=True)
def pair_green(zi, zj, sheet):
    """2 pi G(zeta_i, zeta_j) and its gradient with respect to zeta_i.

    ``zi``, ``zj`` are complex scaled positions. Returns ``(g, gx, gy)`` with
    ``(gx, gy) = grad_{zeta_i} 2 pi G`` (derivative in scaled units).
    """
    q = sheet[Q]
    n = int(sheet[N_TERMS])
    diff = zi - zj
    x = zi * zj.conjugate()
    g = math.log(abs(diff)) - math.log(abs(1.0 - x))
    w = 1.0 / diff + zj.conjugate() / (1.0 - x)  # d/dzeta_i of the analytic logs
    gx = 0.0
    gy = 0.0
    if n > 0:
        lq, dq = _dlog_q(zi / zj, q, n)
        lp, dp = _dlog_q(x, q, n)
        g += lq - lp
        w += dq / zj - zj.conjugate() * dp
        ri2 = zi.real * zi.real + zi.imag * zi.imag
        c = -math.log(abs(zj)) * sheet[INV_LOG_Q]
        g += c * 0.5 * math.log(ri2)
        gx += c * zi.real / ri2
        gy += c * zi.imag / ri2
    # grad log|f| = (Re f'/f, -Im f'/f) for analytic f
    return g, gx + w.real, gy - w.imag


@nb.njit(cache=True)
def lone_height(x, y, mass, radius, sheet):
    """Height z (m) of a vehicle alone on the sheet, and its slope.

    The mean of the loaded sheet over the vehicle's rim (paper S9), exact:
    bare shape plus ``radius^2 / (4 lam)`` (the rim mean of ``r^2``), plus the
    vehicle's own dent ``m / (2 pi sigma lam) (log(radius/R) + 2 pi H)``.
    The slope is that of :func:`lone_slope`: dz/dx, dz/dy for the
    height-profile model, the tilt under the vehicle for the tilt model.
    """
    z, _, zx, zy = lone_height_and_potential(x, y, mass, radius, sheet)
    return z, zx, zy


@nb.njit(cache=True)
def lone_height_and_potential(x, y, mass, radius, sheet):
    """``(z, u, du/dx, du/dy)`` of a vehicle alone at (x, y): its height z (m)
    and the slope potential u (m) whose gradient is :func:`lone_slope`.

    ``u = z - (1 - SELF_WEIGHT) k 2 pi H(zeta, zeta)``: the height itself
    for the height-profile model; for the tilt model the vehicle's own image
    term counts half, ``grad_x H(x, x) = 2 grad_1 H(x, x)``.
    """
    R = sheet[RADIUS]
    r = math.sqrt(x * x + y * y)
    k = mass / (2.0 * math.pi * sheet[AREAL_DENSITY] * sheet[LAM])
    h, dh = self_image(r / R, sheet)
    z = bare_height_at(r, sheet) + radius * radius / (4.0 * sheet[LAM]) + k * (math.log(radius / R) + h)
    w = sheet[SELF_WEIGHT]
    u = z - (1.0 - w) * k * h
    if r == 0.0:
        return z, u, 0.0, 0.0
    dzdr = bare_slope_at(r, sheet) + w * k * dh / R
    return z, u, dzdr * x / r, dzdr * y / r


@nb.njit(cache=True)
def coupled_height(i, positions, masses, radii, sheet):
    """Height z_i (m) of vehicle i among all vehicles, and its slope.

    The slope is the gradient with respect to vehicle i's own position, the
    other vehicles held fixed, of z_i (height-profile model) or of the slope
    potential (tilt model, :func:`lone_height_and_potential`): the tilt of
    the sheet under vehicle i. Pair terms are exact for non-overlapping
    vehicles (mean-value property; docs/membrane.md).
    """
    R = sheet[RADIUS]
    z, zx, zy = lone_height(positions[i, 0], positions[i, 1], masses[i], radii[i], sheet)
    zi = complex(positions[i, 0] / R, positions[i, 1] / R)
    scale = 1.0 / (2.0 * math.pi * sheet[AREAL_DENSITY] * sheet[LAM])
    for j in range(positions.shape[0]):
        if j == i:
            continue
        zj = complex(positions[j, 0] / R, positions[j, 1] / R)
        g, gx, gy = pair_green(zi, zj, sheet)
        k = masses[j] * scale
        z += k * g
        zx += k * gx / R
        zy += k * gy / R
    return z, zx, zy


@nb.njit(cache=True)
def coupled_heights(positions, masses, radii, sheet):
    """Heights and slopes (:func:`coupled_height`) of every vehicle: shapes (N,), (N, 2)."""
    n = positions.shape[0]
    z = np.empty(n)
    grad = np.empty((n, 2))
    for i in range(n):
        z[i], grad[i, 0], grad[i, 1] = coupled_height(i, positions, masses, radii, sheet)
    return z, grad


@nb.njit(cache=True)
def lone_heights(points, mass, radius, sheet):
    """Lone-vehicle heights and slopes (:func:`lone_height`) at many query points (N, 2)."""
    n = points.shape[0]
    z = np.empty(n)
    grad = np.empty((n, 2))
    for k in range(n):
        z[k], grad[k, 0], grad[k, 1] = lone_height(points[k, 0], points[k, 1], mass, radius, sheet)
    return z, grad


@nb.njit(cache=True)
def lone_potentials(points, mass, radius, sheet):
    """Slope potential u (m) and slope (:func:`lone_height_and_potential`) of
    one vehicle at many query points (N, 2): the potential whose gradient
    turns it (its height for the height-profile model)."""
    n = points.shape[0]
    u = np.empty(n)
    grad = np.empty((n, 2))
    for k in range(n):
        _, u[k], grad[k, 0], grad[k, 1] = lone_height_and_potential(points[k, 0], points[k, 1], mass,
                                                                    radius, sheet)
    return u, grad


@nb.njit(cache=True)
def field_height(px, py, positions, masses, radii, sheet):
    """Height Z (m) of the loaded sheet at the point (px, py).

    Inside vehicle j's disc the free-space part is that of a uniform disc,
    ``(log a + (rho^2 - a^2) / (2 a^2)) / 2 pi``; outside, a point source.
    """
    R = sheet[RADIUS]
    lam = sheet[LAM]
    r = math.sqrt(px * px + py * py)
    z = bare_height_at(r, sheet)
    zp = complex(px / R, py / R)
    for j in range(positions.shape[0]):
        zj = complex(positions[j, 0] / R, positions[j, 1] / R)
        a = radii[j] / R
        k = masses[j] / (2.0 * math.pi * sheet[AREAL_DENSITY] * lam)
        d = abs(zp - zj)
        if d >= a:
            g, _, _ = pair_green(zp, zj, sheet)
        elif d == 0.0:
            h, _ = self_image(abs(zj), sheet)
            g = math.log(a) - 0.5 + h
        else:
            g, _, _ = pair_green(zp, zj, sheet)
            g += math.log(a / d) + (d * d - a * a) / (2.0 * a * a)
        z += k * g
    return z


@nb.njit(cache=True)
def field_heights(points, positions, masses, radii, sheet):
    """Vectorised :func:`field_height` over query points (M, 2)."""
    out = np.empty(points.shape[0])
    for k in range(points.shape[0]):
        out[k] = field_height(points[k, 0], points[k, 1], positions, masses, radii, sheet)
    return out
