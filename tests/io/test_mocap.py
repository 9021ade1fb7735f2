"""Readers of recorded trajectories: Motive CSV (docs/motive-csv.md), plain CSV, NetCDF.

The Motive fixtures are written by hand (here and in support/motive.py), row by row,
following the export format; none of them comes from the reader's own code.
"""

import math
import time

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from rubbersheet.cli import app
from rubbersheet.io.mocap import RecordingError, read_point_cloud, read_recording

from support.motive import META, body_cells, header, quaternion_about_x

# frame, car position (mm, Y-up), car tilt (deg about X), light tracked?
ROWS = [(0, (600.0, -139.0, 0.0), 10.0, True),
        (1, (601.0, -139.1, -100.0), 10.0, False),
        (2, (602.0, -139.2, -200.0), 5.0, True),
        # frame 3 is missing from the file altogether
        (4, (604.0, -139.4, -400.0), 0.0, True),
        (5, (605.0, -139.5, -500.0), 0.0, True)]


def quaternion_file(tmp_path, name="take.csv", units="Millimeters", rows=ROWS, line_end="\n"):
    scale = 1.0 if units == "Millimeters" else 0.001
    lines = header(units=units)
    for frame, pos, tilt, light in rows:
        pos = [v * scale for v in pos]
        cells = [str(frame), f"{frame / 120:.6f}"] + body_cells(quaternion_about_x(tilt), pos)
        cells += body_cells((0, 0, 0, 1), [v / 2 for v in pos], tracked=light)
        cells += ["1.0", "2.0", "3.0"] if frame % 2 else ["", "", ""]
        lines.append(",".join(cells))
    path = tmp_path / name
    path.write_text(line_end.join(lines) + line_end)
    return path


def test_quaternion_export_in_millimetres(tmp_path):
    ds = read_recording(quaternion_file(tmp_path))
    assert list(ds.vehicle.values) == ["car", "light"]
    assert ds.sizes["time"] == 6 and list(ds.frame.values) == [0, 1, 2, 3, 4, 5]
    np.testing.assert_allclose(ds.time.values, np.arange(6) / 120, atol=1e-9)
    car = ds.sel(vehicle="car")
    # Y-up (X, Y, Z) -> z-up (X, -Z, Y), millimetres -> metres
    np.testing.assert_allclose(car.x.values[[0, 2]], [0.600, 0.602])
    np.testing.assert_allclose(car.y.values[[0, 2, 5]], [0.0, 0.2, 0.5])
    np.testing.assert_allclose(car.z.values[[0, 5]], [-0.139, -0.1395])
    np.testing.assert_allclose(np.degrees(car.tilt.values[[0, 2, 4]]), [10.0, 5.0, 0.0], atol=1e-4)
    assert np.isnan(car.x.values[3]) and np.isnan(car.tilt.values[3])  # the missing row
    light = ds.sel(vehicle="light")
    assert np.isnan(light.x.values[1]) and np.isfinite(light.x.values[0])  # blank cells: not tracked
    assert np.all(np.isnan(ds.heading.values)) and np.all(np.isnan(ds.speed.values))
    assert ds.attrs["format"] == "motive" and ds.attrs["coordinates"] == "lab"
    assert ds.attrs["frame_rate"] == 120.0 and ds.attrs["length_unit"] == "Millimeters"


def test_metres_windows_line_ends_and_z_up(tmp_path):
    mm = read_recording(quaternion_file(tmp_path))
    m = read_recording(quaternion_file(tmp_path, "m.csv", units="Meters", line_end="\r\n"))
    xr.testing.assert_allclose(mm[["x", "y", "z", "tilt"]], m[["x", "y", "z", "tilt"]])
    z_up = read_recording(tmp_path / "m.csv", up="z")
    np.testing.assert_allclose(z_up.sel(vehicle="car").y.values[0], -0.139)  # axes kept
    np.testing.assert_allclose(np.degrees(z_up.sel(vehicle="car").tilt.values[0]), 10.0, atol=1e-4)
    only = read_recording(tmp_path / "m.csv", bodies=["light"])
    assert list(only.vehicle.values) == ["light"]


@pytest.mark.parametrize("order", ["XYZ", "ZYX", "YXZ"])
def test_euler_variant(tmp_path, order):
    """Euler angles in degrees, columns X, Y, Z, applied in the order the
    metadata names; yaw about the vertical (Y) does not tilt."""
    lines = header(rotation=order, n=3, bodies=("car",))
    angles = [(10.0, 0.0, 0.0), (0.0, 0.0, -7.0), (0.0, 90.0, 0.0)]
    for frame, (ax, ay, az) in enumerate(angles):
        lines.append(",".join([str(frame), f"{frame / 120:.6f}"] + body_cells((ax, ay, az), (1.0, 2.0, 3.0))
                              + ["", "", ""]))
    path = tmp_path / "euler.csv"
    path.write_text("\n".join(lines) + "\n")
    ds = read_recording(path)
    np.testing.assert_allclose(np.degrees(ds.tilt.values[:, 0]), [10.0, 7.0, 0.0], atol=1e-9)
    assert ds.attrs["rotation_type"] == order


def test_plain_csv_with_and_without_header(tmp_path):
    rows = [(k / 100, 0.5 + 0.001 * k, 0.002 * k, -0.1) for k in range(20) if k != 7]
    text = "\n".join(f"{t:.4f},{x:.6f},{y:.6f},{z}" for t, x, y, z in rows) + "\n"
    (tmp_path / "bare.csv").write_text(text)
    (tmp_path / "named.csv").write_text("t,x,y,z\n" + text)
    (tmp_path / "mm.csv").write_text("time,x,y\n" + "\n".join(f"{t:.4f},{1000 * x:.3f},{1000 * y:.3f}"
                                                             for t, x, y, _ in rows) + "\n")
    a, b = read_recording(tmp_path / "bare.csv"), read_recording(tmp_path / "named.csv")
    c = read_recording(tmp_path / "mm.csv", length_unit="mm")
    for ds in (a, b, c):
        assert ds.sizes["time"] == 20 and ds.attrs["frame_rate"] == pytest.approx(100)
        assert np.isnan(ds.x.values[7, 0])
        np.testing.assert_allclose(ds.x.values[8, 0], 0.508, atol=1e-9)
    np.testing.assert_allclose(a.z.values[0, 0], -0.1)
    assert np.all(np.isnan(c.z.values))


def test_netcdf_from_the_simulator_layout(tmp_path):
    from rubbersheet.io.trajectory import write_netcdf

    t = np.arange(50) / 120
    ds = xr.Dataset({k: (("time", "vehicle"), np.random.default_rng(0).normal(size=(50, 1)))
                     for k in ("x", "y", "z", "heading", "speed", "tilt")},
                    coords=dict(time=t, vehicle=["car"]))
    ds.attrs.update(scenario="[membrane]\npreset = 'paper-D13.9'\n", rubbersheet_version="0.1.0")
    back = read_recording(write_netcdf(ds, tmp_path / "run.nc"))
    assert back.attrs["coordinates"] == "sheet" and back.attrs["frame_rate"] == pytest.approx(120)
    xr.testing.assert_allclose(back[["x", "y"]], ds[["x", "y"]])


def test_point_cloud_from_markers_and_csv(tmp_path):
    """A still sheet with markers: one point per marker, its mean over the
    frames where it was tracked (paper S8)."""
    xyz = np.column_stack([np.linspace(0.1, 1.0, 12), np.linspace(-0.2, 0.2, 12), np.linspace(-0.1, 0, 12)])
    lab = np.column_stack([xyz[:, 0], xyz[:, 2], -xyz[:, 1]])  # Y-up
    names = [f"Sheet:M{k}" for k in range(12) for _ in "XYZ"]
    lines = [META.format(n=3, rotation="Quaternion", units="Meters"), "", ",Type," + ",".join(["Marker"] * 36),
             ",Name," + ",".join(names), ",ID," + ",".join(str(k) for k in range(12) for _ in "XYZ"),
             ",," + ",".join(["Position"] * 36), "Frame,Time (Seconds)," + ",".join("XYZ" * 12)]
    for frame, jitter in enumerate((-0.001, 0.0, 0.001)):
        cells = [f"{v + jitter:.6f}" for v in lab.ravel()]
        if frame == 1:
            cells[:3] = ["", "", ""]
        lines.append(",".join([str(frame), f"{frame / 120:.6f}"] + cells))
    (tmp_path / "cloud.csv").write_text("\n".join(lines) + "\n")
    np.testing.assert_allclose(read_point_cloud(tmp_path / "cloud.csv"), xyz, atol=1e-6)
    (tmp_path / "xyz.csv").write_text("x,y,z\n" + "\n".join(",".join(map(str, p)) for p in xyz) + "\n")
    np.testing.assert_allclose(read_point_cloud(tmp_path / "xyz.csv"), xyz)
    (tmp_path / "few.csv").write_text("x,y,z\n" + "\n".join(",".join(map(str, p)) for p in xyz[:5]) + "\n")
    with pytest.raises(RecordingError, match="at least 10"):
        read_point_cloud(tmp_path / "few.csv")


# -- bad input: a clear error naming the file and the line ---------------------------

def corrupt(tmp_path, how):
    path = quaternion_file(tmp_path)
    lines = path.read_text().split("\n")
    if how == "extra field":
        lines[9] += ",7"
        expect = ":10: row has"
    elif how == "not a number":
        lines[9] = lines[9].replace("602.000000", "6o2.0", 1)
        expect = ":10: column .* = '6o2.0' is not a number"
    elif how == "truncated":
        lines = lines[:-1]
        lines[-1] = lines[-1][:25]
        path.write_text("\n".join(lines))
        return path, ":12: truncated"
    elif how == "short row":
        lines[9] = lines[9][:20]
        expect = ":10: row has .* fields"
    elif how == "frames backwards":
        lines[10] = "0" + lines[10][1:]
        expect = ":11: frame 0 follows frame 2"
    elif how == "inconsistent times":
        lines[9] = lines[9].replace("0.016667", "0.030000", 1)
        expect = ":10: frame 2 at time 0.030000 s is inconsistent with the frame rate 120 Hz"
    elif how == "no frame row":
        lines = lines[:5]
        expect = ":6: the file ends inside the header"
    elif how == "unknown rotation":
        lines[0] = lines[0].replace("Rotation Type,Quaternion", "Rotation Type,Matrix")
        expect = ":1: Rotation Type = 'Matrix' is not allowed"
    elif how == "unknown unit":
        lines[0] = lines[0].replace("Millimeters", "Furlongs")
        expect = ":1: Length Units = 'Furlongs' is not allowed"
    elif how == "no frame rate":
        lines[0] = lines[0].replace("Capture Frame Rate,120.000000,Export Frame Rate,120.000000,", "")
        expect = ":1: frame rate = None is not allowed"
    else:
        raise AssertionError(how)
    path.write_text("\n".join(lines))
    return path, expect


BAD = ["extra field", "not a number", "truncated", "short row", "frames backwards", "inconsistent times",
       "no frame row", "unknown rotation", "unknown unit", "no frame rate"]


@pytest.mark.parametrize("how", BAD)
def test_bad_motive_files_name_file_and_line(tmp_path, how):
    path, expect = corrupt(tmp_path, how)
    with pytest.raises(RecordingError, match=expect) as info:
        read_recording(path)
    assert str(info.value).startswith(str(path))


def test_no_rigid_body_and_never_tracked(tmp_path):
    lines = header(bodies=("car",))
    markers_only = lines[:2] + [",".join(r.split(",")[:2] + r.split(",")[-3:]) for r in lines[2:]]
    (tmp_path / "markers.csv").write_text("\n".join(markers_only + ["0,0.000000,1,2,3"]) + "\n")
    with pytest.raises(RecordingError, match=r"markers.csv:3: no rigid body in the export: the Type row lists "
                                             r"Marker"):
        read_recording(tmp_path / "markers.csv")
    rows = [",".join(["0", "0.000000"] + body_cells((0, 0, 0, 1), (0, 0, 0), tracked=False) + ["1", "2", "3"]),
            ",".join(["1", "0.008333"] + body_cells((0, 0, 0, 1), (0, 0, 0), tracked=False) + ["", "", ""])]
    (tmp_path / "blank.csv").write_text("\n".join(lines + rows) + "\n")
    with pytest.raises(RecordingError, match=r"blank.csv:4: rigid body 'car' is never tracked"):
        read_recording(tmp_path / "blank.csv")
    with pytest.raises(RecordingError, match=r"not in the export"):
        read_recording(quaternion_file(tmp_path), bodies=["truck"])


def test_bad_plain_csv_and_missing_file(tmp_path):
    (tmp_path / "a.csv").write_text("t,x,y\n0,1,2\n0.01,1,2\n0.02,x,2\n")
    with pytest.raises(RecordingError, match=r"a.csv:4: column 2 \(x\) = 'x' is not a number"):
        read_recording(tmp_path / "a.csv")
    (tmp_path / "b.csv").write_text("t,x,y\n0,1,2\n0.01,1,2\n0.02,1,2\n0.033,1,2\n0.04,1,2\n")
    with pytest.raises(RecordingError, match=r"b.csv:5: time 0.033 s is off the sampling grid"):
        read_recording(tmp_path / "b.csv")
    (tmp_path / "c.csv").write_text("t,u,v\n0,1,2\n")
    with pytest.raises(RecordingError, match=r"c.csv:1: no column 'x'"):
        read_recording(tmp_path / "c.csv")
    with pytest.raises(RecordingError, match=r"nothere.csv: no such file"):
        read_recording(tmp_path / "nothere.csv")
    (tmp_path / "bad.nc").write_bytes(b"CDF\x01 this is not netcdf")
    with pytest.raises(RecordingError, match=r"bad.nc: not a readable NetCDF"):
        read_recording(tmp_path / "bad.nc")


@pytest.mark.parametrize("how", ["truncated", "inconsistent times"])
def test_cli_reports_bad_recordings_with_exit_code_2(tmp_path, how):
    path, expect = corrupt(tmp_path, how)
    result = CliRunner().invoke(app, ["analyze", str(path), "-o", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 2
    assert "Traceback" not in result.output and "error:" in result.output
    assert f"{path.name}{expect.split(' ')[0]}" in result.output.replace("\n", "")


def test_a_long_export_reads_fast(tmp_path):
    """Ten minutes at 120 Hz, three bodies, every column a Motive export has
    (examples/large_recording.py; an hour: docs/motive-csv.md)."""
    from examples.large_recording import write_export

    path, n = write_export(tmp_path / "long.csv", minutes=10, bodies=3)
    start = time.perf_counter()
    ds = read_recording(path)
    elapsed = time.perf_counter() - start
    assert ds.sizes == {"time": n, "vehicle": 3}
    t = ds.time.values[-1]
    np.testing.assert_allclose(ds.sel(vehicle="car1").x.values[-1], 0.6 * math.cos(0.33 * t + 1), atol=1e-6)
    np.testing.assert_allclose(ds.sel(vehicle="car1").z.values[-1], -0.139 + 0.005 * math.sin(3 * (0.33 * t + 1)),
                               atol=1e-6)
    assert elapsed < 5.0, f"{elapsed:.2f} s"
