"""1000 independent 120 s runs of the heavy car on the flat disc (``paper-flat``).

Compares the compiled batch engine (the default integrator, ``"auto"``: DOP853
at rtol 1e-9, which for lone vehicles on the membrane integrates
``engine.lanes.LANES`` runs in lock-step) with a naive SciPy implementation
of the same model, the way a researcher would write it: eqs. eomGen1/2 as a
pure-Python right-hand side integrated by ``solve_ivp`` (RK45, the same
tolerances and terminal events), run in the same process on a subset. Checks the engine's end points against a
tight reference (the engine at rtol 1e-13) and against SciPy, and prints the
cost of one right-hand-side evaluation, alone and a lane in lock-step. Both
integrators are timed, in lanes (compiled first if they are not in numba's
cache) and, for the default integrator, also one run after another, as a
batch runs until the lanes are compiled (``engine.builtin.batch_for``).

Run: python benchmarks/bench_engine.py [n_runs [n_scipy]]
The last line is the ratio SciPy / engine (time per run, measured in this run).
"""

import math
import os
import sys
import time

import numba as nb
import numpy as np
from scipy.integrate import solve_ivp

from rubbersheet import Membrane
from rubbersheet.engine import builtin
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.lanes import LANES
from rubbersheet.engine.simulate import initial_state, pack_vehicles, simulate
from rubbersheet.physics.vehicle import GRAVITY, Vehicle

SHEET = Membrane.preset("paper-flat")
CAR = Vehicle.preset("paper-heavy")
V, DURATION, RTOL, ATOL = 0.2, 120.0, 1e-9, 1e-12


def starts(n, seed=0):
    rng = np.random.default_rng(seed)
    return np.array([initial_state(r, 0.0, h) for r, h in
                     zip(rng.uniform(0.3, 1.0, n), np.radians(rng.uniform(60, 120, n)))])


def scipy_run(y0):
    """The naive implementation: eomGen1/2 on the loaded disc (paper S9, one
    vehicle: bare paraboloid plus the car's own dent), Python floats. The
    dent's image term counts half under the tilt model (the default) and in
    full under the paper's height-profile model (docs/membrane.md)."""
    R, lam, sigma = SHEET.radius, SHEET.lam, SHEET.areal_density
    k = CAR.mass / (2 * math.pi * sigma * lam) * (0.5 if SHEET.slope == "tilt" else 1.0)
    cg = CAR.turning * GRAVITY
    outer = R - CAR.radius

    def rhs(t, s):
        x, y, psi = s
        r = math.hypot(x, y)
        rho = r / R
        dzdr = r / (2 * lam) + k * 2 * rho / (1 - rho * rho) / R
        zx, zy = dzdr * x / r, dzdr * y / r
        c, sn = math.cos(psi), math.sin(psi)
        return [V * c, V * sn, cg / V * (zx * sn - zy * c)]

    frame = lambda t, s: outer - math.hypot(s[0], s[1])
    frame.terminal = True
    sol = solve_ivp(rhs, (0, DURATION), y0, method="RK45", rtol=RTOL, atol=ATOL, events=[frame])
    return sol.y[:, -1]


@nb.njit
def rhs_loop(y, shared, run, n):
    dydt = np.empty(3)
    acc = 0.0
    for k in range(n):
        y[2] += 1e-9
        builtin.membrane_rhs(0.0, y, shared, run, dydt)
        acc += dydt[2]
    return acc


@nb.njit
def lane_rhs_loop(t, y, shared, params, columns, n):
    dydt = np.empty_like(y)
    scratch = np.empty_like(y)
    acc = 0.0
    for k in range(n):
        y[2, 0] += 1e-9
        builtin.membrane_lane_rhs(t, y, shared, params, columns, dydt, scratch)
        acc += dydt[2, 1]
    return acc


def batch(field, y0s, integrator, rtol=RTOL, atol=ATOL, lanes=True):
    """The batch, in lanes or one run after another, and its time per run (s)."""
    t = time.perf_counter()
    with builtin.lanes_chosen(lanes):
        run = simulate(field, [CAR] * len(y0s), y0s, DURATION, sample_rate=0, rtol=rtol, atol=atol,
                       coupled=False, integrator=integrator)
    return run, (time.perf_counter() - t) / len(y0s)


def main(n_runs=1000, n_scipy=10):
    field = MembraneField(SHEET)
    y0s = starts(n_runs)
    for integrator, lanes in (("auto", True), ("auto", False), ("dopri5", True)):  # load (or compile) first
        batch(field, y0s[:2], integrator, lanes=lanes)
    run5, engine5 = batch(field, y0s, "dopri5")
    run, engine = batch(field, y0s, "auto")
    alone, engine_alone = batch(field, y0s, "auto", lanes=False)
    assert all(np.array_equal(a, b) for a, b in zip(run.final, alone.final))
    t = time.perf_counter()
    ref_scipy = np.array([scipy_run(y0) for y0 in y0s[:n_scipy]])
    scipy_time = (time.perf_counter() - t) / n_scipy
    tight, _ = batch(field, y0s[:50], "dop853", 1e-13, 1e-15)
    end_error = np.max(np.hypot(*(run.final[:50, :2] - tight.final[:, :2]).T))
    end_error5 = np.max(np.hypot(*(run5.final[:50, :2] - tight.final[:, :2]).T))
    scipy_gap = np.max(np.hypot(*(run.final[:n_scipy, :2] - ref_scipy[:, :2]).T))

    table = pack_vehicles([CAR], [(V,)]).ravel()
    y = np.array([0.6, 0.0, 1.5])
    shared = (field.data, field.bounds, np.full(1, -1, np.int64), 0, 0)
    rhs_loop(y, shared, table, 10)
    n_eval = 2_000_000
    t = time.perf_counter()
    rhs_loop(y, shared, table, n_eval)
    rhs_ns = (time.perf_counter() - t) / n_eval * 1e9

    lanes_y = np.ascontiguousarray(y0s[:LANES].T)
    lanes_table = pack_vehicles([CAR] * LANES, [(V,)] * LANES)
    lane_args = (np.zeros(LANES), lanes_y, shared, lanes_table.ravel().copy(), np.ascontiguousarray(lanes_table.T))
    lane_rhs_loop(*lane_args, 10)
    t = time.perf_counter()
    lane_rhs_loop(*lane_args, n_eval // LANES)
    lane_rhs_ns = (time.perf_counter() - t) / n_eval * 1e9

    outcomes = {k: run.outcome.count(k) for k in set(run.outcome)}
    print(f"runs: {n_runs} x {DURATION:.0f} s, heavy car on paper-flat, rtol {RTOL:g}, atol {ATOL:g}; "
          f"outcomes {outcomes}; load average {os.getloadavg()[0]:.2f}")
    print(f"engine, default integrator (DOP853 at this rtol), batch on {nb.get_num_threads()} threads: "
          f"{engine * 1e3:.4f} ms per run, {run.n_steps.mean():.0f} steps per run; end points within "
          f"{end_error:.2e} m of the reference (50 runs)")
    print(f"the same, one run after another (until the lanes are compiled): {engine_alone * 1e3:.4f} ms per "
          f"run, {engine_alone / engine:.2f}x the lanes; {scipy_time / engine_alone:.0f}x SciPy; the same end "
          "points bit for bit")
    print(f"engine with DOPRI5: {engine5 * 1e3:.4f} ms per run, {run5.n_steps.mean():.0f} steps per run; "
          f"end points within {end_error5:.2e} m; {scipy_time / engine5:.0f}x SciPy")
    print(f"naive SciPy solve_ivp RK45 (pure-Python rhs): {scipy_time * 1e3:.1f} ms per run ({n_scipy} runs); "
          f"engine vs SciPy end points: max {scipy_gap:.2e} m")
    print(f"one rhs evaluation (lone car on the disc, constant speed): {rhs_ns:.1f} ns alone, "
          f"{lane_rhs_ns:.1f} ns a lane in lock-step ({LANES} lanes)")
    print(f"speed-up over naive SciPy, default integrator: {scipy_time / engine:.0f}x")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))
