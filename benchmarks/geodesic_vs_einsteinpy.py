"""rubbersheet's compiled geodesic integrator against EinsteinPy's ``Timelike``
geodesic, in the same process, on a bound Schwarzschild orbit (issue 5).

The orbit: apoapsis r = 40 M, angular momentum L = 6.2 M (G = c = M = 1),
started at the apoapsis (phi = 0) in the equatorial plane and followed for two
radial periods of proper time (plus 1 %, so that the apoapsis that closes the
second period lies inside the span). Each library's precession per radial
period is measured the same way from its own output, from the azimuths of the
apsides: with the start apoapsis as the first of n apsides (alternately
periapsis and apoapsis), ``2 (phi_last - phi_first) / (n - 1) - 2 pi``. The
exact value is the elliptic integral of
:func:`rubbersheet.spacetime.schwarzschild_precession`.

- rubbersheet: :func:`rubbersheet.spacetime.geodesic` on
  :func:`rubbersheet.spacetime.schwarzschild` (adaptive Dormand-Prince 5(4),
  exact Christoffel symbols, apsides located as events on the dense output),
  rtol = 1e-12, atol = 1e-12. The first call compiles (numba); it is timed
  separately and excluded; the reported time is the median of repeated
  calls, each the whole user-facing call (checks, integration, event
  location, conserved-quantity monitors) plus reading off the apsides.
- EinsteinPy: ``einsteinpy.geodesic.Timelike("Schwarzschild", ...)`` with
  its defaults (FANTASY symplectic integrator, order 2, step 0.5 M, omega
  1) and the number of steps that covers the span; apsides from the sign
  changes of its p_r, located by degree-5 local polynomials through the
  fixed-step samples (their interpolation error, about 1e-12, is far below
  the integrator's). One call, timed whole (it has no compile step).

Options: --order, --delta, --omega for EinsteinPy (orders 2 to 6 overflow
on this orbit with a step of 2 M), --repeats for rubbersheet,
--skip-einsteinpy. Without EinsteinPy installed the script says so and still
prints the rubbersheet side (EinsteinPy's fields are then null).

The last line printed is one JSON object: exact_rad, rubbersheet_rad,
rubbersheet_s, einsteinpy_rad, einsteinpy_s, ratio = einsteinpy_s /
rubbersheet_s (rubbersheet's numba compile time excluded).

Run: python benchmarks/geodesic_vs_einsteinpy.py [--delta 0.5] [--order 2] [--omega 1.0]
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import statistics
import sys
import time

import numpy as np
from scipy.integrate import quad
from scipy.optimize import brentq

from rubbersheet.spacetime import geodesic, schwarzschild, schwarzschild_precession

MASS, R_APOAPSIS, ANGULAR_MOMENTUM = 1.0, 40.0, 6.2
PERIODS = 2
SPAN_MARGIN = 1.01            # the span covers PERIODS radial periods and 1 % more
RTOL, ATOL = 1e-12, 1e-12     # rubbersheet's tolerances


@functools.lru_cache(maxsize=None)
def exact():
    """The exact orbit (E, L, r_p, r_a, precession per radial period)."""
    return schwarzschild_precession(MASS, R_APOAPSIS, ANGULAR_MOMENTUM)


@functools.lru_cache(maxsize=None)
def radial_period(orbit) -> float:
    """Proper time of one radial period (M): 2 int_{r_p}^{r_a} dr / sqrt(E^2 -
    (1 - 2M/r)(1 + L^2/r^2)), with r = m - d cos(chi) to remove the inverse
    square roots at the turning points."""
    e2, L = orbit.energy**2, orbit.angular_momentum
    m, d = 0.5 * (orbit.r_apoapsis + orbit.r_periapsis), 0.5 * (orbit.r_apoapsis - orbit.r_periapsis)

    def integrand(chi):
        r = m - d * math.cos(chi)
        return d * math.sin(chi) / math.sqrt(e2 - (1 - 2 * MASS / r) * (1 + L * L / (r * r)))

    return 2 * quad(integrand, 0.0, math.pi, epsabs=1e-10, epsrel=1e-12, limit=200)[0]


def precession_from_apsides(phis) -> float:
    """Precession per radial period (rad) from the azimuths of consecutive
    apsides (alternately apoapsis and periapsis), the first the start."""
    phis = np.asarray(phis, dtype=float)
    if phis.size < 3:
        raise RuntimeError(f"need at least one full radial period of apsides, got {phis.size}")
    return float(2 * (phis[-1] - phis[0]) / (phis.size - 1) - 2 * math.pi)


def rubbersheet_precession(periods: float = PERIODS, rtol: float = RTOL, atol: float = ATOL):
    """(precession per radial period (rad), the Geodesic) from rubbersheet,
    over ``periods`` radial periods from the apoapsis (the orbit and its
    period are computed once, before any timing)."""
    orbit = exact()
    span = periods * radial_period(orbit) * SPAN_MARGIN
    metric = schwarzschild(MASS)
    x0 = np.array([0.0, R_APOAPSIS, math.pi / 2, 0.0])
    u0 = np.array([orbit.energy / (1 - 2 * MASS / R_APOAPSIS), 0.0, 0.0, ANGULAR_MOMENTUM / R_APOAPSIS**2])
    geo = geodesic(metric, x0, u0, (0.0, span), rtol=rtol, atol=atol)
    expected = int(math.floor(2 * periods))       # apsides after the start
    phis = np.concatenate([[x0[3]], geo.apsides[:, 2]])
    if geo.status != 0 or len(geo.apsides) < expected:
        raise RuntimeError(f"rubbersheet: status {geo.message!r}, {len(geo.apsides)} apsides")
    return precession_from_apsides(phis), geo


def timed_rubbersheet(repeats: int, rtol: float = RTOL, atol: float = ATOL):
    """(precession, median seconds, min seconds, compile seconds)."""
    t = time.perf_counter()
    rubbersheet_precession(rtol=rtol, atol=atol)        # compiles the right-hand side (numba)
    compile_s = time.perf_counter() - t
    times, value = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        value, _ = rubbersheet_precession(rtol=rtol, atol=atol)
        times.append(time.perf_counter() - t)
    return value, statistics.median(times), min(times), compile_s


def local_root_azimuths(p_r, phi, points: int = 6):
    """Azimuths where the fixed-step samples of p_r change sign: p_r and phi
    are fitted by degree points-1 polynomials in the step index through the
    ``points`` samples around each change, the root of the first is found and
    the second evaluated there."""
    s = np.arange(p_r.size, dtype=float)
    out = []
    for j in np.flatnonzero(np.sign(p_r[1:]) * np.sign(p_r[:-1]) < 0):
        lo = max(0, min(j - points // 2 + 1, p_r.size - points))
        window = slice(lo, lo + points)
        cp = np.polyfit(s[window] - j, p_r[window], points - 1)
        cf = np.polyfit(s[window] - j, phi[window], points - 1)
        x = brentq(lambda u: np.polyval(cp, u), 0.0, 1.0, xtol=1e-15)
        out.append(float(np.polyval(cf, x)))
    return out


def einsteinpy_precession(order: int = 2, delta: float = 0.5, omega: float = 1.0, periods: float = PERIODS):
    """(precession per radial period (rad), seconds, steps) from EinsteinPy's Timelike."""
    from einsteinpy.geodesic import Timelike

    orbit = exact()
    steps = int(math.ceil(periods * radial_period(orbit) * SPAN_MARGIN / delta))
    t = time.perf_counter()
    geo = Timelike(metric="Schwarzschild", metric_params=(), position=[R_APOAPSIS, math.pi / 2, 0.0],
                   momentum=[0.0, 0.0, ANGULAR_MOMENTUM], steps=steps, delta=delta, return_cartesian=False,
                   order=order, omega=omega, suppress_warnings=True)
    seconds = time.perf_counter() - t
    states = geo.trajectory[1]                  # (t, r, theta, phi, p_t, p_r, p_theta, p_phi) after each step
    p_r = np.concatenate([[0.0], states[:, 5]])
    phi = np.concatenate([[0.0], states[:, 3]])
    found = local_root_azimuths(p_r[1:], phi[1:])    # the start (p_r = 0 exactly) is the first apsis
    value = precession_from_apsides([0.0] + found)
    return value, seconds, steps


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--order", type=int, default=2, help="EinsteinPy's integrator order (default 2)")
    parser.add_argument("--delta", type=float, default=0.5, help="EinsteinPy's step in M (default 0.5)")
    parser.add_argument("--omega", type=float, default=1.0, help="EinsteinPy's flow coupling (default 1)")
    parser.add_argument("--repeats", type=int, default=20, help="timed rubbersheet calls (median reported)")
    parser.add_argument("--skip-einsteinpy", action="store_true", help="only the rubbersheet side")
    args = parser.parse_args(argv)

    orbit = exact()
    ref = orbit.precession
    print(f"orbit: r_a = {R_APOAPSIS} M, L = {ANGULAR_MOMENTUM} M, E = {orbit.energy:.15f}, "
          f"r_p = {orbit.r_periapsis:.12f} M, radial period {radial_period(orbit):.6f} M (proper time)")
    print(f"exact precession per radial period: {ref:.15f} rad (weak field 6 pi M / p: "
          f"{orbit.weak_field_precession:.6f} rad)")

    rs_value, rs_s, rs_min, compile_s = timed_rubbersheet(args.repeats)
    _, geo = rubbersheet_precession()
    print(f"rubbersheet (rtol = atol = {RTOL:g}): {rs_value:.15f} rad, relative error "
          f"{abs(rs_value / ref - 1):.2e}; {rs_s * 1e3:.3f} ms median of {args.repeats} calls "
          f"(min {rs_min * 1e3:.3f} ms), {geo.n_steps} steps; numba compile {compile_s:.2f} s (excluded); "
          f"drift {', '.join(f'{k} {v:.1e}' for k, v in geo.drift().items())}")
    for rtol in (1e-6, 1e-8, 1e-10):
        v, s, _, _ = timed_rubbersheet(max(3, args.repeats // 4), rtol=rtol, atol=rtol)
        print(f"  rubbersheet at rtol = atol = {rtol:g}: relative error {abs(v / ref - 1):.2e}, {s * 1e3:.3f} ms")

    ep_value = ep_s = ratio = None
    if args.skip_einsteinpy:
        print("EinsteinPy: skipped (--skip-einsteinpy)")
    else:
        try:
            import einsteinpy
        except Exception as exc:     # not installed, or fails to import with this NumPy / SciPy
            print(f"EinsteinPy: NOT AVAILABLE ({type(exc).__name__}: {exc}); install it with "
                  "`pip install einsteinpy` for the comparison. Only the rubbersheet side was run.")
        else:
            try:
                ep_value, ep_s, steps = einsteinpy_precession(args.order, args.delta, args.omega)
            except Exception as exc:
                print(f"EinsteinPy {einsteinpy.__version__}: FAILED with order = {args.order}, delta = "
                      f"{args.delta}, omega = {args.omega}: {type(exc).__name__}: {exc}")
            else:
                ratio = ep_s / rs_s
                print(f"EinsteinPy {einsteinpy.__version__} Timelike (order {args.order}, delta {args.delta} M, "
                      f"omega {args.omega}, {steps} steps): {ep_value:.15f} rad, relative error "
                      f"{abs(ep_value / ref - 1):.2e}; {ep_s:.2f} s")
                print(f"ratio einsteinpy_s / rubbersheet_s = {ratio:.0f} (rubbersheet's compile excluded), "
                      f"rubbersheet's error {abs(rs_value / ref - 1) / abs(ep_value / ref - 1):.1e} of EinsteinPy's")
    print(json.dumps({"exact_rad": float(ref), "rubbersheet_rad": rs_value, "rubbersheet_s": rs_s,
                      "einsteinpy_rad": ep_value, "einsteinpy_s": ep_s, "ratio": ratio}))


if __name__ == "__main__":
    sys.exit(main())
