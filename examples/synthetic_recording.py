"""A synthetic motion-capture recording of a simulated car, in Motive's CSV layout.

The heavy car orbits the D = 13.9 cm sheet; its path is placed in a Y-up lab
frame with the sheet's centre off the origin, 0.5 mm of position noise is
added, frames are dropped, and the whole is written as an OptiTrack Motive
rigid-body export (docs/motive-csv.md): the metadata row, the Type / Name / ID
rows, the component and axis rows, quaternion or Euler rotations, blank cells
where the body was not tracked, millimetres or metres. The writer here is
written from the format description, independently of the reader in
:mod:`rubbersheet.io.mocap`, so the tests that read these files test the
reader. Run: python examples/synthetic_recording.py [OUT.csv]
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np
from scipy.spatial.transform import Rotation

from rubbersheet import Membrane
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.simulate import initial_state, simulate
from rubbersheet.io.trajectory import to_dataset
from rubbersheet.physics.speed import constant
from rubbersheet.physics.vehicle import Vehicle

CENTRE_LAB = (0.35, 0.80, -0.25)  # m: the sheet's centre (frame height) in the Y-up lab frame (X, Y, Z)
UNIT_SCALE = {"Meters": 1.0, "Millimeters": 1000.0, "Centimeters": 100.0}


@dataclasses.dataclass
class Orbit:
    """A noise-free simulated orbit and what made it."""

    membrane: Membrane
    vehicle: Vehicle
    speed: float
    start: tuple  # r0 (m), phi0 (rad), heading0 (rad)
    run: object
    ds: object  # trajectory Dataset (sheet frame)


def simulate_orbit(vehicle=None, membrane=None, r0=0.65, phi0=0.0, heading0=math.radians(80), duration=120.0,
                   speed=0.2, sample_rate=120.0) -> Orbit:
    membrane = membrane or Membrane.preset("paper-D13.9")
    vehicle = vehicle or Vehicle.preset("paper-heavy", epsilon=0.05)
    run = simulate(MembraneField(membrane), [vehicle], [initial_state(r0, phi0, heading0)], duration,
                   speeds=[constant(speed)], sample_rate=sample_rate, rtol=1e-10, atol=1e-13)
    return Orbit(membrane, vehicle, speed, (r0, phi0, heading0), run, to_dataset(run, ["car"]))


def lab_pose(ds, vehicle="car", centre_lab=CENTRE_LAB):
    """Positions (n, 3) and rotations of the body in the Y-up lab frame.

    Sheet (x, y, z up) -> lab (X, Y up, Z) = (x, z, -y) + centre. The body is
    yawed to its heading and tilted by the simulated tilt about the horizontal
    axis normal to the slope (the radial direction on an axisymmetric sheet).
    """
    v = ds.sel(vehicle=vehicle)
    x, y, z = v.x.values, v.y.values, v.z.values
    position = np.column_stack([x, z, -y]) + np.asarray(centre_lab)
    heading, tilt = v.heading.values, v.tilt.values
    phi = np.arctan2(y, x)
    ok = np.isfinite(x)
    yaw = np.zeros(len(x))
    yaw[ok] = heading[ok]
    # sheet-frame rotations: yaw about z, then tilt about the tangential axis (down the slope is inward)
    tangential = np.column_stack([-np.sin(phi), np.cos(phi), 0 * phi])
    rot_sheet = (Rotation.from_rotvec(-np.where(ok, tilt, 0)[:, None] * np.nan_to_num(tangential))
                 * Rotation.from_euler("z", yaw[:, None]))
    to_lab = Rotation.from_matrix([[1, 0, 0], [0, 0, 1], [0, -1, 0]])  # (x, y, z) -> (x, z, -y)
    rot_lab = to_lab * rot_sheet * to_lab.inv()
    return position, rot_lab, ok


def write_motive_csv(path, times, bodies, *, rotation="Quaternion", units="Millimeters", frame_rate=120.0,
                     first_frame=0, frames=None, markers=True, euler_seq="XYZ", line_end="\n"):
    """Write a Motive 1.23-style rigid-body export by hand.

    ``bodies``: list of (name, id, position (n, 3) in metres, Rotation or
    None, tracked mask (n,)). ``frames``: frame numbers of the rows (default
    consecutive from ``first_frame``; omit rows to drop frames entirely).
    """
    n = len(times)
    frames = np.arange(first_frame, first_frame + n) if frames is None else np.asarray(frames)
    scale = UNIT_SCALE[units]
    meta = ["Format Version", "1.23", "Take Name", "synthetic orbit", "Take Notes", "",
            "Capture Frame Rate", f"{frame_rate:.6f}", "Export Frame Rate", f"{frame_rate:.6f}",
            "Capture Start Time", "2021-03-04 02.15.59.123 PM", "Total Frames in Take", str(n),
            "Total Exported Frames", str(n), "Rotation Type", rotation, "Length Units", units,
            "Coordinate Space", "Global"]
    type_row, name_row, id_row, comp_row, axis_row = [""], ["", "Name"], ["", "ID"], ["", ""], ["Frame",
                                                                                                   "Time (Seconds)"]
    type_row = ["", "Type"]
    rot_axes = ["X", "Y", "Z", "W"] if rotation == "Quaternion" else ["X", "Y", "Z"]
    for name, ident, *_ in bodies:
        cols = [("Rotation", a) for a in rot_axes] + [("Position", a) for a in "XYZ"] + [("Mean Marker Error", "")]
        for comp, axis in cols:
            type_row.append("Rigid Body")
            name_row.append(name)
            id_row.append(str(ident))
            comp_row.append(comp)
            axis_row.append(axis)
        if markers:
            for m in (1, 2, 3):
                for comp, axis in [("Position", a) for a in "XYZ"] + [("Marker Quality", "")]:
                    type_row.append("Rigid Body Marker")
                    name_row.append(f"{name}:Marker{m}")
                    id_row.append(f"{ident}:{m}")
                    comp_row.append(comp)
                    axis_row.append(axis)
    if markers:  # one unlabeled marker, as Motive adds with 'Unlabeled Markers' on
        for axis in "XYZ":
            type_row.append("Marker")
            name_row.append("Unlabeled 1000")
            id_row.append("1000")
            comp_row.append("Position")
            axis_row.append(axis)

    def quoted(row):
        return ",".join(f'"{c}"' if "," in c else c for c in row)

    lines = [quoted(meta), "", quoted(type_row), quoted(name_row), quoted(id_row), quoted(comp_row),
             quoted(axis_row)]
    body_cells = []
    for name, ident, position, rot, tracked in bodies:
        if rot is None:
            r = np.full((n, len(rot_axes)), np.nan)
        elif rotation == "Quaternion":
            r = rot.as_quat()  # x, y, z, w
        else:
            seq = euler_seq
            angles = rot.as_euler(seq, degrees=True)  # intrinsic, in the order of seq
            r = angles[:, [seq.index(a) for a in "XYZ"]]  # columns X, Y, Z
        p = position * scale
        body_cells.append((p, r, tracked))
    rng = np.random.default_rng(7)
    for k in range(n):
        cells = [str(int(frames[k])), f"{times[k]:.6f}"]
        for p, r, tracked in body_cells:
            if tracked[k] and np.all(np.isfinite(p[k])):
                cells += [f"{v:.6f}" for v in r[k]] + [f"{v:.6f}" for v in p[k]] + [f"{0.0002 * scale:.6f}"]
                if markers:
                    for m in range(3):
                        offset = np.array([0.03 * math.cos(2 * m), 0.05, 0.03 * math.sin(2 * m)]) * scale
                        cells += [f"{v:.6f}" for v in p[k] + offset] + ["1.0"]
            else:
                cells += [""] * (len(rot_axes) + 4 + (12 if markers else 0))
        if markers:
            cells += [f"{v:.6f}" for v in rng.normal(0, 0.5, 3) * scale] if k % 3 else ["", "", ""]
        lines.append(",".join(cells))
    with open(path, "w", newline="") as f:
        f.write(line_end.join(lines) + line_end)
    return path


def dropped_frames(n, *, seed=1, fraction=0.01, short_gap=(2000, 5), long_gap=None):
    """Tracked mask: ``fraction`` of frames lost singly or in runs of 2-3,
    one run of ``short_gap[1]`` frames at ``short_gap[0]``, optionally a long
    gap (start, length)."""
    rng = np.random.default_rng(seed)
    tracked = np.ones(n, bool)
    starts = rng.choice(np.arange(50, n - 50), size=int(fraction * n / 2), replace=False)
    for s in starts:
        tracked[s:s + rng.integers(1, 4)] = False
    if short_gap:
        tracked[short_gap[0]:short_gap[0] + short_gap[1]] = False
    if long_gap:
        tracked[long_gap[0]:long_gap[0] + long_gap[1]] = False
    tracked[:5] = tracked[-5:] = True
    return tracked


def synthetic_recording(path, orbit: Orbit, *, noise=0.0005, seed=3, rotation="Quaternion",
                        units="Millimeters", tracked=None, missing_rows=(), centre_lab=CENTRE_LAB,
                        name="car", frame_tilt=None, **writer):
    """Write ``orbit`` as a noisy Motive export; returns the path.

    ``frame_tilt``: a scipy Rotation of the whole set-up about the sheet's
    centre (a frame that is not level in the lab)."""
    position, rot, ok = lab_pose(orbit.ds, centre_lab=centre_lab)
    if frame_tilt is not None:
        position = frame_tilt.apply(position - np.asarray(centre_lab)) + np.asarray(centre_lab)
        rot = frame_tilt * rot
    rng = np.random.default_rng(seed)
    position = position + rng.normal(0.0, noise, position.shape)
    times = orbit.ds.time.values
    n = len(times)
    tracked = (np.ones(n, bool) if tracked is None else tracked) & ok
    keep = np.ones(n, bool)
    keep[list(missing_rows)] = False
    frames = np.arange(n)[keep] + writer.pop("first_frame", 0)
    return write_motive_csv(path, times[keep], [(name, 1, position[keep], rot[keep], tracked[keep])],
                            rotation=rotation, units=units, frames=frames, **writer)


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "synthetic-orbit.csv"
    orbit = simulate_orbit()
    synthetic_recording(out, orbit, tracked=dropped_frames(orbit.ds.sizes["time"]))
    print(f"wrote {out}: {orbit.ds.sizes['time']} frames at 120 Hz")
