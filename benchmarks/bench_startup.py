"""Start-up: whole commands, wall time, median of repeated runs.

Times ``rubbersheet --help``, ``rubbersheet demo`` (the heavy car on the
D = 13.9 cm sheet for 120 s, NetCDF and figure written) and ``rubbersheet
simulate`` of a two-car scenario file on a built-in sheet, in fresh
processes, after one untimed run that fills numba's disk cache. With
``--before SRC`` (another checkout's ``src``, e.g. the code before a change)
the same commands of that tree are timed in the same run, alternating with
this one, and the last line gives the ratio. Optionally also the sweep and
report commands (``--commands``). The machine's load average is printed with
them. ``--bytecode``: let Python cache the sources' bytecode (in a temporary
``PYTHONPYCACHEPREFIX``), as for an installed package, where the environment
sets ``PYTHONDONTWRITEBYTECODE`` (then every run compiles the package's
sources, about 0.2 s of a command).

Run: python benchmarks/bench_startup.py [--repeat 5] [--before /path/to/src] [--commands] [--bytecode]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent / "src"
COMMANDS = {"help": ["--help"], "demo": ["demo", "-o", "{out}/demo"],
            "simulate": ["simulate", "{out}/two.toml", "-o", "{out}/two"]}
SCENARIO = """\
[membrane]
preset = "paper-D13.9"

[[vehicle]]
name = "heavy"
preset = "paper-heavy"
speed = 0.2
r0 = 0.6
heading0 = 90.0

[[vehicle]]
name = "light"
preset = "paper-light"
speed = 0.2
r0 = 0.9
phi0 = 180.0
heading0 = 80.0

[run]
duration = 60.0
"""
LONG = {"sweep fig2d": ["sweep", "--preset", "fig2d", "-o", "{out}/sweep"],
        "reproduce --quick": ["reproduce", "--quick", "-o", "{out}/report"]}


def wall(src: Path, args, out: str, bytecode: bool = False) -> float:
    """Seconds for ``python -m rubbersheet ARGS`` with ``src`` first on the path."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    if bytecode:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = f"{out}/pycache"
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "rubbersheet", *(a.format(out=out) for a in args)], env=env,
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--before", type=Path, help="src of another checkout, timed alongside")
    parser.add_argument("--commands", action="store_true", help="also sweep --preset fig2d, reproduce --quick")
    parser.add_argument("--bytecode", action="store_true", help="cache the sources' bytecode (as installed)")
    args = parser.parse_args()
    trees = {"this": HERE} | ({"before": args.before} if args.before else {})
    commands = COMMANDS | (LONG if args.commands else {})
    medians = {}
    with tempfile.TemporaryDirectory() as out:
        Path(out, "two.toml").write_text(SCENARIO)
        for name, cmd in commands.items():
            repeat = args.repeat if name in COMMANDS else 1
            for src in trees.values():
                wall(src, cmd, out, args.bytecode)  # fills the caches (numba's, the OS's)
            times = {tree: [] for tree in trees}
            for _ in range(repeat):
                for tree, src in trees.items():
                    times[tree].append(wall(src, cmd, out, args.bytecode))
            for tree in trees:
                medians[name, tree] = statistics.median(times[tree])
                print(f"{name:18s} {tree:6s}: median {medians[name, tree]:.2f} s of {repeat} "
                      f"({', '.join(f'{t:.2f}' for t in times[tree])}); load average {os.getloadavg()[0]:.2f}")
    if args.before:
        print("; ".join(f"{name}, whole command: {medians[name, 'before'] / medians[name, 'this']:.1f}x faster "
                        f"({medians[name, 'before']:.2f} s before, {medians[name, 'this']:.2f} s now)"
                        for name in ("demo", "simulate")))
    else:
        print(f"demo, whole command: median {medians['demo', 'this']:.2f} s; simulate: median "
              f"{medians['simulate', 'this']:.2f} s")


if __name__ == "__main__":
    main()
