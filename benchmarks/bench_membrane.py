"""Cost of one compiled vehicle-height-and-gradient evaluation.

Compares the annulus with its cap (seven image factors) against the paper's
flat-disc formula, in the same run. Run: python benchmarks/bench_membrane.py
"""

import time

import numba as nb
import numpy as np

from rubbersheet import Membrane
from rubbersheet.physics import greens


@nb.njit
def lone_loop(points, mass, radius, sheet):
    acc = 0.0
    for k in range(points.shape[0]):
        z, gx, gy = greens.lone_height(points[k, 0], points[k, 1], mass, radius, sheet)
        acc += z + gx + gy
    return acc


@nb.njit
def pair_loop(a, b, sheet):
    acc = 0.0
    for k in range(a.shape[0]):
        g, gx, gy = greens.pair_green(a[k], b[k], sheet)
        acc += g + gx + gy
    return acc


def best_of(fn, *args, repeat=7):
    fn(*args)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn(*args)
        times.append(time.perf_counter() - t)
    return min(times)


def main(n=1_000_000):
    rng = np.random.default_rng(0)
    r = rng.uniform(0.15, 1.1, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    points = np.column_stack([r * np.cos(phi), r * np.sin(phi)])
    zeta = (points[:, 0] + 1j * points[:, 1]) / 1.2
    other = np.roll(zeta, 1)
    print(f"{'sheet':12s} {'lone vehicle (ns)':>18s} {'pair term (ns)':>15s}")
    results = {}
    for name in ("paper-flat", "paper-D13.9"):
        sheet = Membrane.preset(name).sheet
        lone = best_of(lone_loop, points, 0.165, 0.05, sheet) / n * 1e9
        pair = best_of(pair_loop, zeta, other, sheet) / n * 1e9
        results[name] = (lone, pair)
        print(f"{name:12s} {lone:18.1f} {pair:15.1f}")
    ratio = results["paper-D13.9"][0] / results["paper-flat"][0]
    print(f"annulus / disc, lone vehicle: {ratio:.2f}x")


if __name__ == "__main__":
    main()
