"""How fast a long Motive export reads: an hour at 120 Hz, several rigid bodies.

Writes a Motive 1.23 rigid-body export (rotation, position, mean marker
error, three rigid-body markers with their quality per body, and one
unlabeled marker) of ``--bodies`` cars circling for ``--minutes``, then reads
it with :func:`rubbersheet.io.mocap.read_recording` and prints the time and
the peak memory. Run: python examples/large_recording.py [--minutes 60] [--bodies 3]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def write_export(path, minutes=60.0, bodies=3, rate=120.0):
    """Write the export in blocks (vectorised formatting); returns (path, rows)."""
    n = int(minutes * 60 * rate)
    head = ["Format Version,1.23,Take Name,long,Take Notes,,Capture Frame Rate,120.000000,Export Frame Rate,"
            f"120.000000,Total Frames in Take,{n},Total Exported Frames,{n},Rotation Type,Quaternion,"
            "Length Units,Millimeters,Coordinate Space,Global", ""]
    types, names, ids, comps, axes = [",Type"], [",Name"], [",ID"], [","], ["Frame,Time (Seconds)"]
    for b in range(bodies):
        cols = [("Rotation", a) for a in "XYZW"] + [("Position", a) for a in "XYZ"] + [("Mean Marker Error", "")]
        for comp, axis in cols:
            types.append("Rigid Body"), names.append(f"car{b}"), ids.append(str(b + 1))
            comps.append(comp), axes.append(axis)
        for m in range(3):
            for comp, axis in [("Position", a) for a in "XYZ"] + [("Marker Quality", "")]:
                types.append("Rigid Body Marker"), names.append(f"car{b}:Marker{m + 1}")
                ids.append(f"{b + 1}:{m + 1}"), comps.append(comp), axes.append(axis)
    for axis in "XYZ":
        types.append("Marker"), names.append("Unlabeled 1000"), ids.append("1000")
        comps.append("Position"), axes.append(axis)
    head += [",".join(r) for r in (types, names, ids, comps, axes)]
    block = 20_000
    with open(path, "w") as f:
        f.write("\n".join(head) + "\n")
        for start in range(0, n, block):
            frame = np.arange(start, min(n, start + block))
            t = frame / rate
            cells = [frame.astype(str), np.char.mod("%.6f", t)]
            for b in range(bodies):
                angle = 0.33 * t + b
                x, y, z = 600 * np.cos(angle), -139 + 5 * np.sin(3 * angle), -600 * np.sin(angle)
                values = [0 * t, np.sin(angle / 2), 0 * t, np.cos(angle / 2), x, y, z, 0.1 + 0 * t]
                for m in range(3):
                    values += [x + 30 * m, y + 50, z - 20 * m, 1 + 0 * t]
                cells += [np.char.mod("%.6f", v) for v in values]
            cells += [np.full(len(t), "")] * 3
            rows = np.column_stack(cells)
            f.write("\n".join(",".join(r) for r in rows) + "\n")
    return Path(path), n


READ = """
import sys, time
from rubbersheet.io.mocap import read_recording

def peak_mb():  # VmHWM: this process's peak resident memory (Linux)
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")

before = peak_mb()
start = time.perf_counter()
ds = read_recording(sys.argv[1])
elapsed = time.perf_counter() - start
print(elapsed, before, peak_mb(), ds.nbytes / 1e6)
"""


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--bodies", type=int, default=3)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        path, n = write_export(Path(folder) / "long.csv", args.minutes, args.bodies)
        size = path.stat().st_size / 1e6
        # read in a fresh process, so that its peak memory is the reader's alone
        reply = subprocess.run([sys.executable, "-c", READ, str(path)], capture_output=True, text=True, check=True)
        elapsed, before, peak, result = (float(v) for v in reply.stdout.split())
    print(f"{n} frames x {args.bodies} bodies, {size:.0f} MB: read in {elapsed:.2f} s; peak memory "
          f"{peak:.0f} MB, of which {before:.0f} MB the imports; the Dataset {result:.0f} MB")
    return elapsed


if __name__ == "__main__":
    main()
