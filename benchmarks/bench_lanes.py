"""The membrane's batch in lanes against the same batch one run after another.

A batch of lone cars runs in lanes (``builtin.dop853_membrane_batch``,
``dopri_membrane_batch``) once they are compiled, and one run after another
(``builtin.dop853_membrane_runs``, ``dopri_membrane_runs``) until then
(``engine.builtin.batch_for``). This calls both entry points directly, with
the same 4000 runs of 120 s of the heavy car (random starts, r0 in [0.3,
1.0] m, heading in [60, 120] deg), checks that they give the same results
bit for bit, and times them alternately (medians of 7).

Run: python benchmarks/bench_lanes.py INTEGRATOR SHEET SAMPLE_RATE THREADS
(for example ``dop853 paper-flat 0 1``; rtol 1e-9 for DOP853, 1e-6 for
DOPRI5). The first call compiles what is not in numba's cache.
"""

import os
import sys
import time

import numba
import numpy as np

from rubbersheet.engine import builtin
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.simulate import STOP_REASONS, initial_state, pack_vehicles, terminal_flags
from rubbersheet.physics import speed
from rubbersheet.physics.membrane import Membrane
from rubbersheet.physics.vehicle import Vehicle

N_RUNS, DURATION, REPEAT = 4000, 120.0, 7


def batch_arguments(sheet_name: str, sample_rate: float, rtol: float):
    rng = np.random.default_rng(0)
    field = MembraneField(Membrane.preset(sheet_name))
    law = speed.constant(0.2)
    y0s = np.array([initial_state(r, 0.0, h) for r, h in zip(rng.uniform(0.3, 1.0, N_RUNS),
                                                               rng.uniform(1.05, 2.1, N_RUNS))])
    table = pack_vehicles([Vehicle.preset("paper-heavy")] * N_RUNS, [law.packed] * N_RUNS)
    shared = (field.data, np.array([field.bounds[0], field.bounds[1], 1.0]), np.full(1, -1, np.int64), 0,
              speed.builtin_kind(law.kernel))
    times = np.arange(0.0, DURATION + 1e-9, 1.0 / sample_rate) if sample_rate > 0 else np.zeros(0)
    terminal = terminal_flags(1, False, STOP_REASONS)
    return lambda: (y0s.copy(), 0.0, DURATION, shared, table.copy(), times, rtol, 1e-12, terminal, 10**7, 1e-12,
                    0.0)


def main(integrator="dop853", sheet_name="paper-flat", sample_rate="0", threads="1"):
    sample_rate, rtol = float(sample_rate), 1e-9 if integrator == "dop853" else 1e-6
    numba.set_num_threads(int(threads))
    arguments = batch_arguments(sheet_name, sample_rate, rtol)
    lanes = builtin.ENTRY_POINTS[integrator, builtin.membrane_slope][1]
    one_by_one = builtin.ONE_BY_ONE[lanes]
    a, b = lanes(*arguments()), one_by_one(*arguments())
    assert all(np.array_equal(p, q, equal_nan=True) for p, q in zip(a, b)), "the two batches differ"
    seconds = {lanes: [], one_by_one: []}
    for _ in range(REPEAT):
        for entry in seconds:
            start = time.perf_counter()
            entry(*arguments())
            seconds[entry].append(time.perf_counter() - start)
    in_lanes, alone = (np.median(seconds[e]) / N_RUNS * 1e3 for e in (lanes, one_by_one))
    print(f"{integrator}, {sheet_name}, {sample_rate:g} Hz samples, {threads} threads, rtol {rtol:g}, "
          f"{a[10].mean():.0f} steps a run, load average {os.getloadavg()[0]:.2f}: lanes {in_lanes:.4f} ms a run, "
          f"one by one {alone:.4f} ms a run ({alone / in_lanes:.2f}x the lanes); the same results bit for bit")


if __name__ == "__main__":
    main(*sys.argv[1:])
