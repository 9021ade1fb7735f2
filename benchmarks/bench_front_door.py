"""The engine's speed through the front doors a user takes (issue 23, item 2).

The same 1000 independent 120 s runs as ``bench_engine.py`` (the heavy car on
``paper-flat``, rtol 1e-9, random starts), timed four ways in one run:

1. the engine alone: ``engine.simulate.simulate``, no samples;
2. the Python API: ``rs.simulate(sheet, car, r0=..., heading0_deg=...)``
   with samples at 1 and at 10 Hz (one ``coupled=False`` batch);
3. the command line: ``rubbersheet simulate scenario.toml`` (1000
   ``[[vehicle]]`` tables, ``coupled = false``) at 1 and 10 Hz, the whole
   process (start-up, reading, the NetCDF file and the figure included),
   best of ``--repeat`` after one untimed run;
4. a sweep: ``rubbersheet sweep`` of 1000 points (r0 x heading0 of one car on
   paper-D13.9, ``benchmarks/bench_sweep.py``'s grid) against the engine's
   batch of the same 1000 starts.

The membrane's lanes are compiled first if they are not in numba's cache
(a batch uses them only once they are compiled, ``engine.builtin.batch_for``),
so every front door here runs its batches in lanes, the commands included.

The commands are also timed with 10 runs (100 sweep points), so that the
start-up (the same for any number of runs) and the cost of each further run
are told apart.

and the naive SciPy of ``bench_engine.py`` (a pure-Python right-hand side in
``solve_ivp``) on a few runs. It prints each front door's time per run and
its ratio to SciPy (the goal: at least 1000x) and to the engine (the goal for
a sweep: within 2x).

Run: python benchmarks/bench_front_door.py [n_runs [n_scipy [repeat]]]
The last line is a JSON object with the figures.
"""

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import rubbersheet as rs
from rubbersheet.engine import builtin
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.simulate import initial_state, simulate
from rubbersheet.physics.membrane import Membrane

sys.path.insert(0, str(Path(__file__).parent))
from bench_engine import CAR, DURATION, RTOL, SHEET, V, scipy_run, starts  # noqa: E402

RATES = (1.0, 10.0)


def engine_per_run(field, y0s, sample_rate=0.0):
    began = time.perf_counter()
    simulate(field, [CAR] * len(y0s), y0s, DURATION, sample_rate=sample_rate, rtol=RTOL, atol=RTOL * 1e-3,
             coupled=False)
    return (time.perf_counter() - began) / len(y0s)


def polar(y0s):
    """r0 (m), phi0 and heading0 (degrees from the outward radial) of states (x, y, psi)."""
    phi = np.arctan2(y0s[:, 1], y0s[:, 0])
    return np.hypot(y0s[:, 0], y0s[:, 1]), np.degrees(phi), np.degrees(y0s[:, 2] - phi)


def api_per_run(y0s, sample_rate):
    r0, phi0, heading0 = polar(y0s)
    began = time.perf_counter()
    rs.simulate(SHEET, CAR, r0=r0, phi0_deg=phi0, heading0_deg=heading0, speed=V, duration=DURATION,
                sample_rate=sample_rate, rtol=RTOL)
    return (time.perf_counter() - began) / len(y0s)


def scenario_text(y0s, sample_rate):
    cars = "".join(f'[[vehicle]]\nname = "car{i}"\npreset = "paper-heavy"\nspeed = {V}\n'
                   f"r0 = {float(r)!r}\nphi0 = {float(phi)!r}\nheading0 = {float(heading)!r}\n\n"
                   for i, (r, phi, heading) in enumerate(zip(*polar(y0s))))
    return (f'[membrane]\npreset = "paper-flat"\n\n{cars}[run]\nduration = {DURATION}\n'
            f"sample_rate = {sample_rate}\nrtol = {RTOL}\ncoupled = false\n")


def command_seconds(args, out, repeat):
    """Best wall time (s) of a whole command writing to ``out(k)`` (a new path
    each time: a command never overwrites), after one untimed run."""
    best = math.inf
    for k in range(repeat + 1):
        began = time.perf_counter()
        subprocess.run([*args, "-o", str(out(k))], check=True, capture_output=True)
        if k:
            best = min(best, time.perf_counter() - began)
    return best


def sweep_figures(folder, repeat):
    """``rubbersheet sweep`` of 1000 points (10 r0 x 100 headings,
    bench_sweep.py's grid): seconds per point, per further point (against 100
    points), for 100 points, and the engine's seconds per run of the same starts."""
    from bench_sweep import AXES

    from rubbersheet.sweep.presets import single_car_base, sweep_text

    walls = {}
    for n_r in (1, 10):  # 100 and 1000 points: the difference is the per-run cost
        path = Path(folder) / f"sweep-{n_r}.toml"
        path.write_text(sweep_text("bench", single_car_base("paper-D13.9"), AXES.format(n_r=n_r, lo=0.35)))
        walls[n_r] = command_seconds([sys.executable, "-m", "rubbersheet", "sweep", str(path)],
                                     lambda k: Path(folder) / f"sweep-{n_r}-{k}.nc", repeat)
    r0 = np.linspace(0.35, 0.85, 10)
    heading = np.linspace(60.0, 120.0, 100)
    y0s = np.array([initial_state(r, 0.0, math.radians(h)) for r in r0 for h in heading])
    field = MembraneField(Membrane.preset("paper-D13.9"))
    engine_per_run(field, y0s[:2])
    engine = min(engine_per_run(field, y0s) for _ in range(repeat))
    return walls[10] / 1000, (walls[10] - walls[1]) / 900, walls[1], engine


def main(n_runs=1000, n_scipy=10, repeat=3):
    y0s = starts(n_runs)
    field = MembraneField(SHEET)
    with builtin.lanes_chosen(True):  # load (or compile) the cached entry points, the lanes included
        engine_per_run(field, y0s[:2], 1.0)
    engine = min(engine_per_run(field, y0s) for _ in range(repeat))
    began = time.perf_counter()
    for y0 in y0s[:n_scipy]:
        scipy_run(y0)
    scipy = (time.perf_counter() - began) / n_scipy
    figures = dict(n_runs=n_runs, engine_ms=engine * 1e3, scipy_ms=scipy * 1e3)
    print(f"{n_runs} runs x {DURATION:.0f} s, heavy car on paper-flat, rtol {RTOL:g}; load average "
          f"{os.getloadavg()[0]:.2f}")
    print(f"naive SciPy: {scipy * 1e3:.1f} ms per run ({n_scipy} runs)")
    print(f"engine (no samples): {engine * 1e3:.4f} ms per run, {scipy / engine:.0f}x SciPy")
    with tempfile.TemporaryDirectory() as folder:
        for rate in RATES:
            api = min(api_per_run(y0s, rate) for _ in range(repeat))
            scenario = Path(folder) / f"runs-{rate:g}hz.toml"
            scenario.write_text(scenario_text(y0s, rate))
            few = Path(folder) / f"runs-{rate:g}hz-10.toml"
            few.write_text(scenario_text(y0s[:10], rate))
            walls = [command_seconds([sys.executable, "-m", "rubbersheet", "simulate", str(path)],
                                     lambda k: Path(folder) / f"out-{path.stem}-{k}", repeat)
                     for path in (few, scenario)]
            cli, marginal = walls[1] / n_runs, (walls[1] - walls[0]) / (n_runs - 10)
            figures.update({f"api_{rate:g}hz_ms": api * 1e3, f"cli_{rate:g}hz_ms": cli * 1e3,
                            f"cli_{rate:g}hz_marginal_ms": marginal * 1e3, f"cli_{rate:g}hz_10_runs_s": walls[0]})
            print(f"{rate:g} Hz samples: API {api * 1e3:.4f} ms per run ({scipy / api:.0f}x SciPy, "
                  f"{api / engine:.1f}x the engine); rubbersheet simulate {cli * 1e3:.4f} ms per run "
                  f"({scipy / cli:.0f}x SciPy, {cli / engine:.1f}x the engine), of which "
                  f"{walls[0]:.2f} s for 10 runs and {marginal * 1e3:.4f} ms for each further run "
                  f"({scipy / marginal:.0f}x SciPy, {marginal / engine:.1f}x the engine)")
        sweep, marginal, hundred, sweep_engine = sweep_figures(folder, repeat)
    figures.update(sweep_ms=sweep * 1e3, sweep_marginal_ms=marginal * 1e3, sweep_100_points_s=hundred,
                   sweep_engine_ms=sweep_engine * 1e3)
    print(f"rubbersheet sweep (1000 points on paper-D13.9): {sweep * 1e3:.4f} ms per run against the "
          f"engine's {sweep_engine * 1e3:.4f} ms for the same starts: {sweep / sweep_engine:.1f}x; "
          f"{hundred:.2f} s for 100 points and {marginal * 1e3:.4f} ms for each further point "
          f"({marginal / sweep_engine:.1f}x the engine)")
    print(json.dumps(figures))


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:]))
