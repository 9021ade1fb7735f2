"""Motive CSV exports written by hand, row by row, following the export format
(docs/motive-csv.md), shared by io/test_mocap.py and package/test_fuzz.py. A helper
module, not a test module: none of this comes from the reader's own code."""

import math

META = ("Format Version,1.23,Take Name,orbit 1,Take Notes,,Capture Frame Rate,120.000000,"
        "Export Frame Rate,120.000000,Capture Start Time,2021-03-04 02.15.59.123 PM,"
        "Total Frames in Take,{n},Total Exported Frames,{n},Rotation Type,{rotation},"
        "Length Units,{units},Coordinate Space,Global")


def header(rotation="Quaternion", units="Millimeters", n=6, bodies=("car", "light")):
    """The six header rows of a rigid-body export with, per body, its
    rotation, position and mean marker error, one rigid-body marker, and one
    unlabeled marker at the end."""
    rot = ["X", "Y", "Z", "W"] if rotation == "Quaternion" else ["X", "Y", "Z"]
    types, names, ids, comps, axes = [",Type"], [",Name"], [",ID"], [","], ["Frame,Time (Seconds)"]
    for k, body in enumerate(bodies, start=1):
        cols = [("Rotation", a) for a in rot] + [("Position", a) for a in "XYZ"] + [("Mean Marker Error", "")]
        for comp, axis in cols:
            types.append("Rigid Body")
            names.append(body)
            ids.append(str(k))
            comps.append(comp)
            axes.append(axis)
        for comp, axis in [("Position", a) for a in "XYZ"] + [("Marker Quality", "")]:
            types.append("Rigid Body Marker")
            names.append(f"{body}:Marker1")
            ids.append(f"{k}:1")
            comps.append(comp)
            axes.append(axis)
    for axis in "XYZ":
        types.append("Marker")
        names.append("Unlabeled 1000")
        ids.append("1000")
        comps.append("Position")
        axes.append(axis)
    return [META.format(n=n, rotation=rotation, units=units), ""] + [",".join(r) for r in
                                                                      (types, names, ids, comps, axes)]


def body_cells(rotation, position, tracked=True):
    """Cells of one body in one frame: rotation, position, error, marker."""
    if not tracked:
        return [""] * (len(rotation) + 4 + 4)
    marker = [f"{v + 10:.6f}" for v in position] + ["1.000000"]
    return [f"{v:.6f}" for v in rotation] + [f"{v:.6f}" for v in position] + ["0.000120"] + marker


def quaternion_about_x(angle_deg):
    h = math.radians(angle_deg) / 2
    return (math.sin(h), 0.0, 0.0, math.cos(h))
