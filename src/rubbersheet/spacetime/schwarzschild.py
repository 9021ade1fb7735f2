"""The Schwarzschild metric (3+1) and its exact perihelion advance: the
reference problem for the geodesic integrator (units G = c = 1, lengths in
units of the mass M if M = 1).

    ds^2 = -(1 - 2M/r) dt^2 + dr^2 / (1 - 2M/r) + r^2 (dtheta^2 + sin^2 theta dphi^2)

A bound orbit with energy E and angular momentum L obeys, with u = 1/r,
``(du/dphi)^2 = 2M u^3 - u^2 + 2M u / L^2 + (E^2 - 1) / L^2 = 2M (u - u1)(u - u2)(u - u3)``
(u1 < u2 < u3), so one radial period sweeps

    Delta phi = 2 int_{u1}^{u2} du / sqrt(2M (u - u1)(u2 - u)(u3 - u)) = 4 K(k) / sqrt(2M (u3 - u1)),

k^2 = (u2 - u1)/(u3 - u1), K the complete elliptic integral of the first kind;
for M / p -> 0 the advance tends to 6 pi M / p, p = a (1 - e^2).
"""

from __future__ import annotations

import dataclasses
import math

import numba as nb
import numpy as np
from scipy.special import ellipk

from ..physics.membrane import _finite, _require
from .geodesic import Metric


@nb.njit(cache=True)
def schwarzschild_kernel(x, params, data, g, dg):
    """Schwarzschild in (t, r, theta, phi), params = (M,), exact derivatives."""
    M = params[0]
    r, th = x[1], x[2]
    f = 1.0 - 2.0 * M / r
    df = 2.0 * M / (r * r)
    s, c = math.sin(th), math.cos(th)
    for a in range(4):
        for b in range(4):
            g[a, b] = 0.0
            for l in range(4):
                dg[l, a, b] = 0.0
    g[0, 0] = -f
    g[1, 1] = 1.0 / f
    g[2, 2] = r * r
    g[3, 3] = r * r * s * s
    dg[1, 0, 0] = -df
    dg[1, 1, 1] = -df / (f * f)
    dg[1, 2, 2] = 2.0 * r
    dg[1, 3, 3] = 2.0 * r * s * s
    dg[2, 3, 3] = 2.0 * r * r * s * c


def schwarzschild(mass: float = 1.0) -> Metric:
    """The Schwarzschild metric of mass M (G = c = 1), chart (t, r, theta, phi)."""
    mass = _finite("mass", mass)
    _require("mass", mass, mass > 0, "must be > 0")
    return Metric(schwarzschild_kernel, 4, np.array([mass]), (np.zeros(1),), chart="spherical",
                  stationary=True, axisymmetric=True, speed_unit=1.0, name=f"Schwarzschild, M = {mass}")


@dataclasses.dataclass(frozen=True)
class SchwarzschildOrbit:
    """A bound Schwarzschild orbit: energy E, angular momentum L (units of M),
    periapsis and apoapsis radii, and the exact precession per radial period
    (rad), with the weak-field value 6 pi M / p for comparison."""

    energy: float
    angular_momentum: float
    r_periapsis: float
    r_apoapsis: float
    precession: float
    weak_field_precession: float


def schwarzschild_precession(mass: float, r_apoapsis: float, angular_momentum: float) -> SchwarzschildOrbit:
    """Exact perihelion advance of the bound orbit with apoapsis r_apoapsis and
    angular momentum L (G = c = 1): E^2 = (1 - 2M/r_a)(1 + L^2/r_a^2), the
    other roots of the cubic from their sum 1/(2M) and product, then the
    elliptic integral of the module docstring."""
    M, ra, L = (_finite(n, v) for n, v in (("mass", mass), ("r_apoapsis", r_apoapsis),
                                           ("angular_momentum", angular_momentum)))
    _require("mass", M, M > 0, "must be > 0")
    _require("r_apoapsis", ra, ra > 6 * M, "must exceed 6 M")
    e2 = (1 - 2 * M / ra) * (1 + L * L / (ra * ra))
    u1 = 1.0 / ra
    s = 1.0 / (2 * M) - u1                   # u2 + u3
    p = (1.0 - e2) / (2 * M * L * L * u1)    # u2 u3
    disc = s * s - 4 * p
    _require("angular_momentum", L, disc > 0 and e2 < 1, "gives no bound orbit with this apoapsis")
    u3 = 0.5 * (s + math.sqrt(disc))
    u2 = p / u3                               # the smaller root without cancellation
    _require("angular_momentum", L, u1 < u2 < u3,
             "makes r_apoapsis a periapsis (the orbit lies outside it) or gives no bound orbit")
    k2 = (u2 - u1) / (u3 - u1)
    sweep = 4.0 * ellipk(k2) / math.sqrt(2 * M * (u3 - u1))
    semi_latus = 2.0 / (u1 + u2)              # p = a (1 - e^2) = 2 r_a r_p / (r_a + r_p)
    return SchwarzschildOrbit(math.sqrt(e2), L, 1.0 / u2, ra, sweep - 2 * math.pi,
                              6 * math.pi * M / semi_latus)
