"""Sweep throughput: independent 120 s runs of the heavy car on paper-D13.9.

1. The local path (one process, the batch engine on all cores): runs per
   second for N runs (default 10^5; ``python benchmarks/bench_sweep.py N``).
2. Scaling from 1 to 2 workers: the same sub-sweep with numba on 1 and on 2
   threads (local path), and on a Dask LocalCluster of 1 and of 2 one-thread
   worker processes.
3. The Dask path against the local path for the same sweep: a LocalCluster of
   two one-thread worker processes on loopback, cold (worker start and
   compilation included: what ``--scheduler local:2`` costs) and warm (a
   second sweep on the same cluster).

Every sweep goes through :func:`rubbersheet.sweep.run_sweep` (journal,
fsync per chunk, NetCDF file), so the figures include the sweep machinery.
The first sweep compiles the membrane's lanes if they are not in numba's
cache, so that every sweep after it, the Dask workers' included, runs in
lanes (``engine.builtin.batch_for``).
The last line printed is a JSON object with the figures.
"""

import json
import logging
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numba

from rubbersheet.engine import builtin
from rubbersheet.sweep import parse_sweep, run_sweep
from rubbersheet.sweep.presets import single_car_base, sweep_text

AXES = """\
"vehicle.0.r0" = {{start = {lo!r}, stop = 0.85, num = {n_r}}}
"vehicle.0.heading0" = {{start = 60.0, stop = 120.0, num = 100}}
"""


def sweep_of(n_runs, lo=0.35):
    """A sweep of about n_runs points (a multiple of 100); ``lo`` varies the
    grid so that sweeps are distinct."""
    axes = AXES.format(n_r=max(1, math.ceil(n_runs / 100)), lo=lo)
    return parse_sweep(sweep_text("bench", single_car_base("paper-D13.9"), axes), f"<bench {n_runs}>")


CPU = {}


def timed(sweep, folder, name, **kwargs):
    """Wall seconds of one sweep; CPU[name]: this process's CPU seconds per run
    (all its threads; meaningful for the local path only)."""
    began, cpu = time.perf_counter(), time.process_time()
    result = run_sweep(sweep, Path(folder) / f"{name}.nc", yes=True, **kwargs)
    wall = time.perf_counter() - began
    CPU[name] = (time.process_time() - cpu) / sweep.size
    running = float((result.dataset.outcome == "running").mean())
    print(f"  {name}: {sweep.size:,} runs in {wall:.2f} s wall = {sweep.size / wall:,.0f} runs/s, "
          f"{1e3 * CPU[name]:.3f} ms CPU per run in this process ({running:.0%} ran the full 120 s)",
          flush=True)
    return wall


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    m = max(200, min(n // 5, 20_000))  # the sub-sweep for scaling and Dask
    threads = numba.config.NUMBA_NUM_THREADS
    print(f"machine: {os.cpu_count()} CPUs, numba {numba.__version__} ({threads} threads), "
          f"N = {n:,}, sub-sweep {m:,}; load average before: {os.getloadavg()[0]:.2f}", flush=True)
    figures = dict(n_runs=n, sub_runs=m, cpus=os.cpu_count())
    with tempfile.TemporaryDirectory() as folder:
        began = time.perf_counter()
        with builtin.lanes_chosen(True):
            run_sweep(sweep_of(100, lo=0.3), Path(folder) / "warm.nc")
        figures["compile_s"] = time.perf_counter() - began
        print(f"compilation (first 100 runs in this process): {figures['compile_s']:.1f} s", flush=True)

        print("1. local path, all threads")
        big = sweep_of(n)
        figures["n_runs"] = big.size
        wall = timed(big, folder, "local-all")
        figures["local_runs_per_s"] = big.size / wall
        figures["local_cpu_ms_per_run"] = 1e3 * CPU["local-all"]

        print("2. scaling, local path")
        sub = sweep_of(m, lo=0.36)
        walls = {}
        for k in (1, 2):
            numba.set_num_threads(min(k, threads))
            walls[k] = timed(sub, folder, f"local-{k}-thread")
        numba.set_num_threads(threads)
        figures["local_1_thread_runs_per_s"] = sub.size / walls[1]
        figures["local_2_threads_runs_per_s"] = sub.size / walls[2]
        figures["local_speedup_1_to_2"] = walls[1] / walls[2]
        figures["local_1_thread_cpu_ms_per_run"] = 1e3 * CPU["local-1-thread"]
        print(f"  speed-up 1 -> 2 threads: {walls[1] / walls[2]:.2f}x")

        from distributed import Client, LocalCluster

        print("3. Dask path (LocalCluster on loopback, one-thread worker processes)")
        dask_walls = {}
        for workers in (1, 2):
            began = time.perf_counter()
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                              dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR) as cluster, \
                    Client(cluster) as client:
                start_s = time.perf_counter() - began
                cold = timed(sweep_of(m, lo=0.37 + workers * 0.001), folder, f"dask-{workers}-cold",
                             scheduler=client)
                warm = timed(sub, folder, f"dask-{workers}-warm", scheduler=client)
            dask_walls[workers] = warm
            figures[f"dask_{workers}_cluster_start_s"] = start_s
            figures[f"dask_{workers}_cold_s"] = cold
            figures[f"dask_{workers}_warm_runs_per_s"] = sub.size / warm
            print(f"  {workers} worker(s): cluster start {start_s:.1f} s, first sweep {cold:.1f} s "
                  f"(compiles in each worker), warm {sub.size / warm:,.0f} runs/s")
        figures["dask_speedup_1_to_2"] = dask_walls[1] / dask_walls[2]
        figures["dask_warm_over_local"] = dask_walls[2] / walls[2]
        print(f"  Dask speed-up 1 -> 2 workers: {dask_walls[1] / dask_walls[2]:.2f}x; warm Dask (2 workers) "
              f"against local (2 threads): {dask_walls[2] / walls[2]:.2f}x the time")

        began = time.perf_counter()
        import subprocess

        command = [sys.executable, "-c", "from rubbersheet.cli import app; app()", "sweep", "--preset",
                   "fig2d", "-o", str(Path(folder) / "cli.nc"), "--scheduler", "local:2", "--json"]
        summary = json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
        figures["cli_local2_fig2d_s"] = time.perf_counter() - began
        command[-3:-1] = []  # without --scheduler
        command[command.index(str(Path(folder) / "cli.nc"))] = str(Path(folder) / "cli-local.nc")
        began = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True, text=True)
        figures["cli_local_fig2d_s"] = time.perf_counter() - began
        print(f"  rubbersheet sweep --preset fig2d ({summary['n_points']} runs), whole command: "
              f"--scheduler local:2 {figures['cli_local2_fig2d_s']:.1f} s, "
              f"local {figures['cli_local_fig2d_s']:.1f} s")
    figures["load_average_after"] = os.getloadavg()[0]
    print(f"load average after: {figures['load_average_after']:.2f} (other processes on the machine "
          "distort the figures)")
    print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in figures.items()}))


if __name__ == "__main__":
    main()
