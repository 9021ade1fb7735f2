"""The membrane coupling of N vehicles: compiled direct sums and a fast multipole method.

Every vehicle ``i`` feels every other vehicle ``j`` through the Green's function
of the sheet (paper S9, eq. analSlnMem; docs/membrane.md)::

    U_i = sum_{j != i} m_j 2 pi G(zeta_i, zeta_j),
    z_i = lone height of i + U_i / (2 pi sigma lam),

with ``zeta = (x + i y) / R``. The engine needs ``grad_i z_i`` (the right-hand
side) and sometimes ``z_i`` (the outputs) for all vehicles at once.

The Green's function as free-space logarithms (docs/many-vehicles.md)::

    2 pi G(zeta, w) = log|zeta - w| + sum_{n=1..N} (log|zeta - q^{2n} w| + log|zeta - q^{-2n} w|)
                      - sum_{n=-N..N} log|zeta - q^{2n} / conj(w)|
                      - (log|w| / log q) log|zeta| - (2N + 1) log|w|,

``q = R0 / R`` and ``N`` the number of image factors of
:func:`rubbersheet.physics.greens.image_terms` (``N = 0`` on the disc: the one
image ``1 / conj(w)`` of paper S9; it is the product formula of
:func:`greens.pair_green` written out factor by factor). Images far outside
the frame (``|s| >= 1 / THETA``) or deep inside the cap (``|s| <= THETA q``)
act on every vehicle through one local or one multipole expansion about the
centre (``EXPANSION_TERMS`` terms, each image's series cut below 1e-18); the
rest, the vehicles and their near images, are point sources. A vehicle's own
images (its self term, in the lone-vehicle closed form already) are
subtracted exactly afterwards. The sum over the point sources is done

``direct``  (:func:`direct_coupling`, :func:`direct_slopes`)
    by a compiled double loop, parallel over the vehicles: O(N^2) (on the
    disc the slopes use the pair formula with one division per pair);
``fmm``  (:func:`fmm_coupling`, :func:`fmm_slopes`)
    by the Laplace fast multipole method of FMMLIB2D (``pyfmmlib``, Greengard
    and Gimbutas; ``lfmm2dparttarg`` on the sources, FMM_PRECISION = 3,
    requested accuracy 0.5e-9, measured ~1e-12): O(N).

Both are tested against :func:`greens.pair_green` (tests/engine/test_many.py): the
direct sum agrees to ~1e-14 relative, the FMM to ~1e-12. Both return the full slope (lone
vehicle plus coupling), so a right-hand side does not care which one ran.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..physics import greens
from .layout import MASS, NP, RADIUS

THETA = 0.25            # images beyond 1/THETA or inside THETA*q go to expansions
EXPANSION_TERMS = 30    # THETA**30 = 8.7e-19
FMM_PRECISION = 3       # FMMLIB2D iprec: 3 requests 0.5e-9 (measured: ~1e-12 relative); 4: 0.5e-12

try:  # pragma: no cover - exercised where pyfmmlib is installed
    import pyfmmlib as _pyfmmlib
except ImportError:  # pragma: no cover
    _pyfmmlib = None


def fmm_available() -> bool:
    """True when the FMM library (``pyfmmlib``) can be imported."""
    return _pyfmmlib is not None


# ------------------------------------------------------------ multipole method

@nb.njit(cache=True)
def _images(zeta, masses, q, n_terms):
    """Every image of every vehicle: positions s and signed weights, the
    ``4 N + 1`` images of vehicle j at ``j (4 N + 1) ...``.

    Per vehicle w (weight m): +m at q^{2n} w (n = +-1..+-N) and -m at
    q^{2n} / conj(w) (n = -N..N); see the module docstring.
    """
    n = zeta.size
    per = 2 * n_terms + (2 * n_terms + 1)
    pos = np.empty(n * per, np.complex128)
    weight = np.empty(n * per)
    q2 = q * q
    k = 0
    for j in range(n):
        w = zeta[j]
        m = masses[j]
        if w == 0.0:  # only on the disc (no cap): the image is at infinity
            inv = complex(1e30, 0.0)
            m = 0.0
        else:
            inv = 1.0 / w.conjugate()
        pos[k], weight[k] = inv, -m
        k += 1
        f = 1.0
        for _ in range(n_terms):
            f *= q2
            pos[k], weight[k] = w * f, m
            pos[k + 1], weight[k + 1] = w / f, m
            pos[k + 2], weight[k + 2] = inv * f, -m
            pos[k + 3], weight[k + 3] = inv / f, -m
            k += 4
    return pos, weight


@nb.njit(cache=True)
def _split(pos, weight, inner_radius, outer_radius, p):
    """Expansion coefficients of the images that are far from every vehicle,
    and the mask of those the FMM must take.

    inner (|s| <= inner_radius): U = a0 log|zeta| - Re sum_k a_k / (k zeta^k)
    outer (|s| >= outer_radius): U = b0 - Re sum_k b_k zeta^k / k
    """
    a = np.zeros(p + 1, np.complex128)
    b = np.zeros(p + 1, np.complex128)
    to_fmm = np.zeros(pos.size, np.bool_)
    for k in range(pos.size):
        s = pos[k]
        r = abs(s)
        m = weight[k]
        if r <= inner_radius:
            # terms fall like (|s| / |zeta|)^k <= (|s| / q)^k: stop below 1e-18
            a[0] += m
            sk = 1.0 + 0.0j
            ratio = r / inner_radius * THETA
            bound = 1.0
            for e in range(1, p + 1):
                sk *= s
                a[e] += m * sk
                bound *= ratio
                if bound < 1e-18:
                    break
        elif r >= outer_radius:
            # terms fall like (|zeta| / |s|)^k <= |s|^-k
            b[0] += m * math.log(r)
            inv = 1.0 / s
            sk = 1.0 + 0.0j
            bound = 1.0
            for e in range(1, p + 1):
                sk *= inv
                b[e] += m * sk
                bound /= r
                if bound < 1e-18:
                    break
        else:
            to_fmm[k] = True
    return a, b, to_fmm


@nb.njit(cache=True)
def _finish(zeta, masses, pot, fld, a, b, img_pos, img_weight, n_terms, inv_log_q, want_potential,
            u, grad):
    """Add the expansions, the centre charge and the constants to the FMM's
    sums; subtract each vehicle's own images. Fills u (N,) and grad (N, 2)."""
    n = zeta.size
    p = a.size - 1
    per = 4 * n_terms + 1
    logr = np.empty(n)
    for j in range(n):
        # a vehicle at the centre of a disc: its image is at infinity and its
        # constant -log|w| cancels the image's (both left out, _images)
        logr[j] = math.log(abs(zeta[j])) if zeta[j] != 0.0 else 0.0
    origin_total = a[0].real
    const_total = b[0].real
    for j in range(n):
        if n_terms > 0:
            origin_total += -masses[j] * logr[j] * inv_log_q
        const_total += -(2 * n_terms + 1) * masses[j] * logr[j]
    for i in range(n):
        zi = zeta[i]
        # analytic derivative F of the expansions (grad = (Re F, -Im F));
        # a vehicle at the centre of a disc (no cap) has no inner terms
        f = 0.0j
        val = 0.0
        inv = 1.0 / zi if zi != 0.0 else 0.0j
        pw = inv  # zeta^-1, then zeta^-(k+1)
        for e in range(1, p + 1):
            pw *= inv
            f += a[e] * pw
            if want_potential:
                val -= (a[e] * pw * zi).real / e
        pw = 1.0 + 0.0j  # zeta^(k-1)
        for e in range(1, p + 1):
            f -= b[e] * pw
            if want_potential:
                val -= (b[e] * pw * zi).real / e
            pw *= zi
        # centre charge: images inside the cap and the annulus' log term, less i's own
        own_origin = -masses[i] * logr[i] * inv_log_q if n_terms > 0 else 0.0
        c0 = origin_total - own_origin
        f += c0 * inv
        if want_potential:
            val += c0 * logr[i] + const_total + (2 * n_terms + 1) * masses[i] * logr[i]
        # own images, exactly (the FMM and the expansions included them)
        own_f = 0.0j
        own_v = 0.0
        for k in range(i * per, (i + 1) * per):
            d = zi - img_pos[k]
            own_f += img_weight[k] / d
            if want_potential:
                own_v += img_weight[k] * math.log(abs(d))
        f -= own_f
        val -= own_v
        grad[i, 0] = fld[i, 0] + f.real
        grad[i, 1] = fld[i, 1] - f.imag
        if want_potential:
            u[i] = pot[i] + val


@nb.njit(cache=True, parallel=True)
def _near_sum(zeta, src, weight, want_potential, pot, fld):
    """Direct sum over the sources that are not expanded: for each vehicle i,
    sum_k weight_k log|zeta_i - src_k| and its gradient, leaving out k = i
    (the first N sources are the vehicles themselves). Parallel over i."""
    n = zeta.size
    for i in nb.prange(n):
        zi = zeta[i]
        f = 0.0j
        v = 0.0
        for k in range(src.size):
            if k != i:
                d = zi - src[k]
                f += weight[k] * _recip(d)
                if want_potential:
                    v += weight[k] * 0.5 * math.log(d.real * d.real + d.imag * d.imag)
        fld[i, 0] = f.real
        fld[i, 1] = -f.imag
        pot[i] = v


@nb.njit(cache=True, inline="always")
def _recip(z):
    """1 / z by the conjugate (plain arithmetic; |z| is far from under- or overflow here)."""
    d = z.real * z.real + z.imag * z.imag
    return complex(z.real / d, -z.imag / d)


@nb.njit(cache=True, parallel=True)
def _disc_pair_sum(zeta, masses, grad):
    """The disc's pair gradients in one division per pair:
    ``grad 2 pi G = (1 - |zj|^2) / ((zi - zj)(1 - zi conj zj))`` (analytic
    form, paper S9), summed over j != i with weights m_j. Parallel over i."""
    n = zeta.size
    for i in nb.prange(n):
        zi = zeta[i]
        f = 0.0j
        for j in range(n):
            if j != i:
                zj = zeta[j]
                num = masses[j] * (1.0 - (zj.real * zj.real + zj.imag * zj.imag))
                f += num * _recip((zi - zj) * (1.0 - zi * zj.conjugate()))
        grad[i, 0] = f.real
        grad[i, 1] = -f.imag


@nb.njit(cache=True)
def direct_coupling(zeta, masses, sheet, want_potential):
    """:func:`fmm_coupling` with the FMM's job, the sum over the vehicles and
    their near images, done by a direct (parallel) double loop: O(N^2)."""
    n = zeta.size
    q = sheet[greens.Q]
    n_terms = int(sheet[greens.N_TERMS])
    u = np.zeros(n)
    grad = np.empty((n, 2))
    if n_terms == 0 and not want_potential:
        _disc_pair_sum(zeta, masses, grad)
        return u, grad
    img_pos, img_weight = _images(zeta, masses, q, n_terms)
    a, b, near = _split(img_pos, img_weight, THETA * q, 1.0 / THETA, EXPANSION_TERMS)
    m = n + near.sum()
    src = np.empty(m, np.complex128)
    wts = np.empty(m)
    src[:n] = zeta
    wts[:n] = masses
    k = n
    for e in range(img_pos.size):
        if near[e]:
            src[k], wts[k] = img_pos[e], img_weight[e]
            k += 1
    pot = np.zeros(n)
    fld = np.empty((n, 2))
    _near_sum(zeta, src, wts, want_potential, pot, fld)
    _finish(zeta, masses, pot, fld, a, b, img_pos, img_weight, n_terms, sheet[greens.INV_LOG_Q],
            want_potential, u, grad)
    return u, grad


def fmm_coupling(zeta, masses, sheet, want_potential=False, precision=FMM_PRECISION):
    """U_i = sum_{j != i} m_j 2 pi G(zeta_i, zeta_j) and grad_{zeta_i} U_i by FMM.

    Parameters
    ----------
    zeta : complex array (N,)
        Scaled positions ``(x + i y) / R``.
    masses : float array (N,)
        Weights m_j (kg).
    sheet : the packed membrane (:func:`greens.sheet_array`)

    Returns ``(u, grad)``: ``u`` (N,) (zeros unless ``want_potential``) and
    ``grad`` (N, 2), derivatives in scaled units.
    """
    if _pyfmmlib is None:
        raise RuntimeError("the fast multipole method needs pyfmmlib (pip install pyfmmlib)")
    zeta = np.ascontiguousarray(zeta, dtype=np.complex128)
    masses = np.ascontiguousarray(masses, dtype=np.float64)
    n = zeta.size
    q = float(sheet[greens.Q])
    n_terms = int(sheet[greens.N_TERMS])
    img_pos, img_weight = _images(zeta, masses, q, n_terms)
    a, b, to_fmm = _split(img_pos, img_weight, THETA * q, 1.0 / THETA, EXPANSION_TERMS)
    src = np.concatenate([zeta, img_pos[to_fmm]])
    charge = np.concatenate([masses, img_weight[to_fmm]]).astype(np.complex128)
    ns = src.size
    source = np.asfortranarray(np.stack([src.real, src.imag]))
    # no separate targets (ntarget = 0; the wrapper wants arrays of length >= 1)
    ier, pot, fld, _, _, _, _ = _pyfmmlib.lfmm2dparttarg(
        precision, source, 1, charge, 0, np.zeros(ns, np.complex128), np.zeros((2, ns), order="F"),
        1 if want_potential else 0, 1, 0, 0, np.zeros((2, 1), order="F"), 0,
        np.zeros(1, np.complex128), 0, np.zeros((2, 1), np.complex128, order="F"), 0,
        np.zeros((3, 1), np.complex128, order="F"))
    if ier != 0:
        raise RuntimeError(f"pyfmmlib.lfmm2dparttarg failed with ier = {ier}")
    fld_v = np.ascontiguousarray(fld[:, :n].real.T)
    pot_v = np.ascontiguousarray(pot[:n].real) if want_potential else np.zeros(n)
    u = np.zeros(n)
    grad = np.empty((n, 2))
    inv_log_q = float(sheet[greens.INV_LOG_Q])
    _finish(zeta, masses, pot_v, fld_v, a, b, img_pos, img_weight, n_terms, inv_log_q,
            bool(want_potential), u, grad)
    return u, grad


# ------------------------------------------------- kernels for the engine

@nb.njit(cache=True)
def _lone(y, run, sheet, z, grad, want_height):
    n = y.shape[0] // 3
    for i in range(n):
        xi, yi = y[3 * i], y[3 * i + 1]
        m, a = run[NP * i + MASS], run[NP * i + RADIUS]
        if want_height:
            z[i], grad[i, 0], grad[i, 1] = greens.lone_height(xi, yi, m, a, sheet)
        else:
            grad[i, 0], grad[i, 1] = greens.lone_slope(xi, yi, m, a, sheet)


def _fmm_fields(y, run, sheet, z, grad, want_height):
    """Fill grad (N, 2) and, if want_height, z (N,) by FMM (called in objmode)."""
    R = sheet[greens.RADIUS]
    k = 1.0 / (2.0 * math.pi * sheet[greens.AREAL_DENSITY] * sheet[greens.LAM])
    zeta = (y[0::3] + 1j * y[1::3]) / R
    u, g = fmm_coupling(zeta, run[MASS::NP], sheet, want_height)
    _lone(y, run, sheet, z, grad, want_height)
    grad += (k / R) * g
    if want_height:
        z += k * u


@nb.njit
def fmm_slopes(t, y, run, sheet, out):
    """grad z_i of every vehicle (N, 2) by the fast multipole method: the same
    numbers as :func:`direct_slopes` to ~1e-12, in O(N)."""
    z = np.empty(0)
    with nb.objmode():
        _fmm_fields(y, run, sheet, z, out, False)


@nb.njit
def fmm_heights(t, y, run, sheet, z, grad):
    """Height z_i (m) and grad z_i of every vehicle by the fast multipole method."""
    with nb.objmode():
        _fmm_fields(y, run, sheet, z, grad, True)


@nb.njit(cache=True)
def _direct_fields(y, run, sheet, z, grad, want_height):
    n = y.shape[0] // 3
    R = sheet[greens.RADIUS]
    k = 1.0 / (2.0 * math.pi * sheet[greens.AREAL_DENSITY] * sheet[greens.LAM])
    zeta = np.empty(n, np.complex128)
    masses = np.empty(n)
    for i in range(n):
        zeta[i] = complex(y[3 * i] / R, y[3 * i + 1] / R)
        masses[i] = run[NP * i + MASS]
    u, g = direct_coupling(zeta, masses, sheet, want_height)
    _lone(y, run, sheet, z, grad, want_height)
    for i in range(n):
        grad[i, 0] += k / R * g[i, 0]
        grad[i, 1] += k / R * g[i, 1]
        if want_height:
            z[i] += k * u[i]


@nb.njit(cache=True)
def direct_slopes(t, y, run, sheet, out):
    """grad z_i (dimensionless) of every vehicle, shape (N, 2), by direct sum:
    lone-vehicle slope (:func:`greens.lone_slope`) plus the pair terms of every
    other vehicle (paper S9); O(N^2), parallel over the vehicles."""
    _direct_fields(y, run, sheet, np.empty(0), out, False)


@nb.njit(cache=True)
def direct_heights(t, y, run, sheet, z, grad):
    """Height z_i (m) and grad z_i of every vehicle by direct sum."""
    _direct_fields(y, run, sheet, z, grad, True)
