"""1000 independent 120 s runs of the heavy car on the D = 13.9 cm sheet.

Compares the compiled batch engine against a plain SciPy ``solve_ivp``
implementation of the same model (pure Python right-hand side, RK45, the same
tolerances) run in the same process on a subset, and checks the engine's end
points against a tight reference. Also prints the cost of one right-hand-side
evaluation. Run: python benchmarks/bench_engine.py [n_runs]
"""

import math
import sys
import time

import numba as nb
import numpy as np
from scipy.integrate import solve_ivp

from rubbersheet import Membrane
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.simulate import compiled, initial_state, pack_vehicles, simulate
from rubbersheet.physics.speed import constant_speed
from rubbersheet.physics.vehicle import GRAVITY, Vehicle

SHEET = Membrane.preset("paper-D13.9")
CAR = Vehicle.preset("paper-heavy")
V, DURATION, RTOL, ATOL = 0.2, 120.0, 1e-9, 1e-12


def starts(n, seed=0):
    rng = np.random.default_rng(seed)
    return np.array([initial_state(r, 0.0, h) for r, h in
                     zip(rng.uniform(0.3, 1.0, n), np.radians(rng.uniform(60, 120, n)))])


def python_lone_slope(r):
    """dz/dr of the lone car, pure Python (the same closed form, no numba)."""
    R, lam, sigma, R0 = SHEET.radius, SHEET.lam, SHEET.areal_density, SHEET.cap_radius
    q = R0 / R
    c1 = (SHEET.depression - (R**2 - R0**2) / (4 * lam)) / math.log(R / R0)
    rho = r / R
    t = rho * rho
    dlog = -1 / (1 - t)
    for n in range(1, 8):
        q2n = q ** (2 * n)
        dlog += -q2n / (1 - q2n * t) + q2n / (t * t * (1 - q2n / t))
    dh = -2 * rho * dlog - 2 * math.log(rho) / (rho * math.log(q))
    return r / (2 * lam) + c1 / r + CAR.mass / (2 * math.pi * sigma * lam) * dh / R


def scipy_run(y0):
    cg = CAR.turning * GRAVITY
    inner, outer = SHEET.cap_radius + CAR.radius, SHEET.radius - CAR.radius

    def rhs(t, s):
        x, y, psi = s
        r = math.hypot(x, y)
        slope = python_lone_slope(r)
        zx, zy = slope * x / r, slope * y / r
        c, sn = math.cos(psi), math.sin(psi)
        return [V * c, V * sn, cg / V * (zx * sn - zy * c)]

    cap = lambda t, s: math.hypot(s[0], s[1]) - inner
    frame = lambda t, s: outer - math.hypot(s[0], s[1])
    cap.terminal = frame.terminal = True
    sol = solve_ivp(rhs, (0, DURATION), y0, method="RK45", rtol=RTOL, atol=ATOL, events=[cap, frame])
    return sol.y[:, -1]


@nb.njit
def rhs_loop(rhs, y, shared, run, n):
    dydt = np.empty(3)
    acc = 0.0
    for k in range(n):
        y[2] += 1e-9
        rhs(0.0, y, shared, run, dydt)
        acc += dydt[2]
    return acc


def main(n_runs=1000, n_scipy=10):
    field = MembraneField(SHEET)
    y0s = starts(n_runs)
    simulate(field, [CAR] * 2, y0s[:2], 1.0, sample_rate=0, coupled=False)  # compile
    t = time.perf_counter()
    run = simulate(field, [CAR] * n_runs, y0s, DURATION, sample_rate=0, rtol=RTOL, atol=ATOL, coupled=False)
    engine = (time.perf_counter() - t) / n_runs
    outcomes = {k: run.outcome.count(k) for k in set(run.outcome)}
    simulate(field, [CAR] * 2, y0s[:2], 1.0, sample_rate=0, coupled=False, integrator="dop853")  # compile
    t = time.perf_counter()
    run853 = simulate(field, [CAR] * n_runs, y0s, DURATION, sample_rate=0, rtol=RTOL, atol=ATOL,
                      coupled=False, integrator="dop853")
    engine853 = (time.perf_counter() - t) / n_runs
    t = time.perf_counter()
    ref_scipy = np.array([scipy_run(y0) for y0 in y0s[:n_scipy]])
    scipy_time = (time.perf_counter() - t) / n_scipy
    tight = simulate(field, [CAR] * 50, y0s[:50], DURATION, sample_rate=0, rtol=1e-13, atol=1e-15,
                     coupled=False)
    end_error = np.max(np.hypot(*(run.final[:50, :2] - tight.final[:, :2]).T))
    end_error853 = np.max(np.hypot(*(run853.final[:50, :2] - tight.final[:, :2]).T))
    scipy_gap = np.max(np.hypot(*(run.final[:n_scipy, :2] - ref_scipy[:, :2]).T))

    rhs, _ = compiled(field, constant_speed)
    table = pack_vehicles([CAR], [(V,)]).ravel()
    y = np.array([0.6, 0.0, 1.5])
    shared = (field.data, field.bounds)
    rhs_loop(rhs, y, shared, table, 10)
    n_eval = 2_000_000
    t = time.perf_counter()
    rhs_loop(rhs, y, shared, table, n_eval)
    rhs_ns = (time.perf_counter() - t) / n_eval * 1e9

    print(f"runs: {n_runs} x {DURATION:.0f} s, heavy car on paper-D13.9, rtol {RTOL:g}; outcomes {outcomes}")
    print(f"engine (batch, {nb.get_num_threads()} threads): {engine * 1e3:.3f} ms per run, "
          f"{run.n_steps.mean():.0f} steps per run")
    print(f"SciPy solve_ivp RK45 (pure Python rhs): {scipy_time * 1e3:.1f} ms per run ({n_scipy} runs)")
    print(f"speed-up: {scipy_time / engine:.0f}x")
    print(f"engine with DOP853: {engine853 * 1e3:.3f} ms per run, {run853.n_steps.mean():.0f} steps per run, "
          f"speed-up {scipy_time / engine853:.0f}x, end points within {end_error853:.2e} m of the reference")
    print(f"end points vs a tight reference (rtol 1e-13), 50 runs: max {end_error:.2e} m")
    print(f"end points engine vs SciPy, {n_scipy} runs: max {scipy_gap:.2e} m")
    print(f"one rhs evaluation: {rhs_ns:.0f} ns (lone car on the annulus: ~110 flops, 1 log, "
          "1 sqrt, 1 atan, 1 hypot, 2 trig, 16 divisions)")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))
