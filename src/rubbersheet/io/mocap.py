"""Recorded trajectories: OptiTrack Motive CSV exports, plain CSV and NetCDF.

Every reader returns the trajectory layout of :mod:`rubbersheet.io.trajectory`
(dims ``time`` x ``vehicle``; ``x``, ``y``, ``z`` in metres with ``z`` up,
``heading``, ``speed``, ``tilt`` in rad and m/s), so that the analysis reads a
recording like a simulation. ``heading`` and ``speed`` are NaN until
:func:`rubbersheet.analysis.prepare.prepare` differentiates the positions; a
frame in which a body was not tracked is NaN throughout. The coordinate
``frame`` holds the export's frame numbers.

Lab frames: Motive exports are Y-up by default (``up="y"``); they are turned
to z-up by ``(x, y, z) = (X, -Z, Y)``, a proper rotation, so that an orbit that
is counter-clockwise seen from above stays counter-clockwise. With ``up="z"``
the axes are kept. Attribute ``coordinates`` is ``"lab"`` (centre of the sheet
unknown) or ``"sheet"`` (a rubbersheet simulation: centred, z up).

Bad input raises :class:`RecordingError` (a ``ValueError``) whose message
starts with ``file:line:``. Large files are read in chunks, only the columns
needed, so that memory follows the output, not the width of the export
(docs/motive-csv.md gives the format and the measured speed).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import functools
import math
import re
import tempfile
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
import xarray as xr

from .. import __version__
from .trajectory import CITATION, UNITS

FORMATS = ("auto", "netcdf", "motive", "csv")
LENGTH_UNITS = {"meters": 1.0, "m": 1.0, "centimeters": 0.01, "cm": 0.01, "millimeters": 0.001,
                "mm": 0.001, "inches": 0.0254, "in": 0.0254, "feet": 0.3048, "ft": 0.3048}
EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
CHUNK_ROWS = 200_000
SCAN_BYTES = 1 << 22
HEADER_LINES_MAX = 32


class RecordingError(ValueError):
    """A recording that cannot be read: the message names the file and line."""


MESSAGE_MAX = 300  # characters of an error message after the file name: no screenfuls of raw bytes
UTF16_BOMS = (b"\xff\xfe", b"\xfe\xff")


def _fail(path, line, message):
    where = f"{path}:{line}" if line is not None else f"{path}"
    message = "".join(c if c.isprintable() and c != "\ufffd" else "?" for c in message)
    if len(message) > MESSAGE_MAX:
        message = message[:MESSAGE_MAX - 3] + "..."
    raise RecordingError(f"{where}: {message}")


@contextlib.contextmanager
def _as_text(path: Path):
    """``path`` itself when it is UTF-8 text with LF or CRLF line ends; else
    a temporary copy of the same name in UTF-8 with LF line ends (a UTF-16
    export re-encoded, bare CR line ends made LF; the copy is read whole).
    A binary file (NUL bytes, no UTF-16 mark) is refused in one line."""
    try:
        with open(path, "rb") as f:
            head = f.read(SCAN_BYTES)
    except OSError as exc:
        _fail(path, None, f"cannot read the recording: {exc.strerror}")
    utf16 = head.startswith(UTF16_BOMS)
    if not utf16 and (b"\x00" in head or _mostly_not_text(head)):
        _fail(path, None, "a binary file, not a CSV text file: give a Motive CSV export, a plain CSV "
                          "(t,x,y[,z]) or a NetCDF trajectory (.nc)")
    if not utf16 and re.search(rb"\r(?!\n)", head) is None:
        yield path
        return
    data = path.read_bytes()
    if utf16:
        try:
            data = data.decode("utf-16").encode("utf-8")
        except UnicodeError:
            _fail(path, None, "starts with a UTF-16 byte-order mark but is not valid UTF-16 text")
    with tempfile.TemporaryDirectory(prefix="rubbersheet-") as folder:
        copy = Path(folder) / path.name
        copy.write_bytes(data.replace(b"\r\n", b"\n").replace(b"\r", b"\n"))
        yield copy


def _mostly_not_text(head: bytes) -> bool:
    """More than 1 % (and 8) of the characters invalid UTF-8 or control characters."""
    text = head.decode("utf-8", errors="replace")
    bad = text.count("\ufffd") + sum(1 for c in text if c < " " and c not in "\t\r\n")
    return bad > max(8, len(text) // 100)


def _reads_text(read):
    """Let reader ``read(path, ...)`` take bare-CR and UTF-16 files (via
    :func:`_as_text`); messages and ``attrs["source"]`` name the user's file."""

    @functools.wraps(read)
    def wrapper(path, *args, **kwargs):
        path = Path(path)
        with _as_text(path) as readable:
            if readable == path:
                return read(path, *args, **kwargs)
            try:
                result = read(readable, *args, **kwargs)
            except RecordingError as exc:
                raise RecordingError(str(exc).replace(str(readable), str(path))) from None
        if isinstance(result, xr.Dataset):
            result.attrs["source"] = str(path)
        return result

    return wrapper


# -- public entry point --------------------------------------------------------

def detect_format(path) -> str:
    """``netcdf`` for ``.nc`` files (or an HDF5/NetCDF signature), ``motive``
    for a first line starting ``Format Version``, else ``csv``."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            head = f.read(256)
    except OSError as exc:
        _fail(path, None, f"cannot read the recording: {exc.strerror}")
    if path.suffix.lower() in (".nc", ".nc4", ".cdf") or head[:4] in (b"CDF\x01", b"CDF\x02", b"\x89HDF"):
        return "netcdf"
    if head.lstrip(b"\xef\xbb\xbf").startswith(b"Format Version"):
        return "motive"
    return "csv"


def read_recording(path, format: str = "auto", *, bodies: Optional[Sequence[str]] = None,
                   up: Optional[str] = None, length_unit: Optional[str] = None,
                   euler: str = "intrinsic") -> xr.Dataset:
    """Read a trajectory file into the simulator's Dataset layout.

    Parameters
    ----------
    path : str or Path
    format : ``auto``, ``netcdf``, ``motive`` or ``csv``
    bodies : list of str, optional
        Motive rigid-body names to keep (default: all).
    up : ``"y"`` or ``"z"``, optional
        Vertical axis of the file's lab frame. Default ``"y"`` for Motive
        (its default), ``"z"`` for plain CSV; NetCDF is always z-up.
    length_unit : str, optional
        Plain CSV only: ``m`` (default), ``cm``, ``mm``, ``in``, ``ft``.
        Motive files state theirs in the metadata row.
    euler : ``"intrinsic"`` or ``"extrinsic"``
        How Motive's Euler rotation orders are read (docs/motive-csv.md).
    """
    if format not in FORMATS:
        raise RecordingError(f"format = {format!r} is not allowed: choose one of {', '.join(FORMATS)}")
    path = Path(path)
    if not path.is_file():
        _fail(path, None, "no such file")
    if format == "auto":
        format = detect_format(path)
    if format == "netcdf":
        ds = read_trajectory_netcdf(path)
    elif format == "motive":
        ds = read_motive_csv(path, bodies=bodies, up=up or "y", euler=euler)
    else:
        ds = read_plain_csv(path, up=up or "z", length_unit=length_unit or "m")
    _check_positions(path, ds)
    return ds


MAX_LAB_COORDINATE = 1000.0  # m: a tracked position farther from the lab's origin is not a measurement


def _check_positions(path, ds):
    """Refuse finite but absurd positions (|x|, |y| or |z| above MAX_LAB_COORDINATE)."""
    for name in ("x", "y", "z"):
        values = np.asarray(ds[name].values, dtype=float)
        far = np.abs(np.where(np.isfinite(values), values, 0.0)) > MAX_LAB_COORDINATE
        if far.any():
            k, i = np.argwhere(far)[0]
            _fail(path, None, f"{name} = {values[k, i]:.6g} m of {ds.vehicle.values[i]} at t = "
                              f"{float(ds.time.values[k]):.6g} s is not allowed: positions must lie within "
                              f"{MAX_LAB_COORDINATE:g} m of the lab's origin (check the length unit)")


# -- NetCDF ----------------------------------------------------------------------

def read_trajectory_netcdf(path) -> xr.Dataset:
    """A trajectory NetCDF (as ``rubbersheet simulate`` writes it), checked."""
    from .trajectory import read_netcdf

    try:
        ds = read_netcdf(path)
    except (OSError, ValueError) as exc:
        _fail(path, None, f"not a readable NetCDF trajectory: {exc}")
    missing = [v for v in ("x", "y") if v not in ds]
    if missing or "time" not in ds.dims:
        _fail(path, None, f"not a trajectory: needs dimension 'time' and variables x, y "
                          f"(missing: {', '.join(missing) or 'time'})")
    if "vehicle" not in ds.dims:
        ds = ds.expand_dims(vehicle=[path.stem])
    ds = ds.transpose("time", "vehicle", ...)
    for name in ("z", "heading", "speed", "tilt"):
        if name not in ds:
            ds[name] = (("time", "vehicle"), np.full((ds.sizes["time"], ds.sizes["vehicle"]), np.nan),
                        {"units": UNITS[name]})
    times = ds["time"].values.astype(float)
    if times.size < 2 or not np.all(np.diff(times) > 0):
        _fail(path, None, "time must have two or more strictly increasing values")
    ds.attrs.setdefault("coordinates", "sheet" if "scenario" in ds.attrs or
                        "rubbersheet_version" in ds.attrs else "lab")
    ds.attrs.update(source=str(path), format="netcdf")
    ds.attrs.setdefault("frame_rate", float(1.0 / np.median(np.diff(times))))
    return ds


# -- Motive CSV header -------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class RigidBody:
    """Where one rigid body's columns are (0-based column indices)."""

    name: str
    id: str
    position: tuple[int, int, int]
    rotation: tuple[int, ...]  # X, Y, Z, W (quaternion) or X, Y, Z (Euler, degrees); () if absent
    line: int  # the Name row, for messages


@dataclasses.dataclass(frozen=True)
class MotiveHeader:
    """What the header of a Motive export says (paper: "Trajectory collecting")."""

    metadata: dict
    frame_rate: float
    rotation_type: str
    length_scale: float  # metres per file unit
    frame_column: int
    time_column: int
    bodies: tuple[RigidBody, ...]
    markers: tuple[tuple[str, tuple[int, int, int]], ...]  # (name, position columns) of Type "Marker"
    asset_types: tuple[str, ...]  # what the Type row lists
    type_line: int
    n_fields: int  # fields of the widest header row
    data_line: int  # 1-based line number of the first data row
    data_offset: int  # byte offset of the first data row


def _csv_fields(raw: bytes) -> list[str]:
    text = raw.decode("utf-8-sig", errors="replace").rstrip("\r\n")
    try:
        return next(csv.reader([text])) if text else []
    except csv.Error:  # a stray CR or NUL inside the row: not a real CSV row, split it plainly
        return text.split(",")


def read_motive_header(path) -> MotiveHeader:
    """Parse the metadata row, the Type / Name / ID (/ Parent) rows, the
    component row (Rotation, Position, ...) and the axis row (Frame, Time,
    X, Y, Z, W, ...) of a Motive CSV export; raises RecordingError naming the
    line of any problem."""
    path = Path(path)
    rows, offset = _header_rows(path)
    metadata, frame_rate, rotation_type, unit = _metadata(path, rows[0][1])
    axis_line, axis_row = rows[-1]
    component_line, component_row, (type_line, type_row), (name_line, name_row), (_, id_row) = \
        _asset_rows(path, rows)
    n_fields = max(len(r) for _, r in rows[1:])
    axis_names = [_cell(axis_row, j) for j in range(len(axis_row))]
    if "Time (Seconds)" not in axis_names:
        _fail(path, axis_line, "the axis row has no 'Time (Seconds)' column")
    time_column = axis_names.index("Time (Seconds)")
    found, marker_columns = _asset_columns(n_fields, type_row, name_row, id_row, component_row, axis_row)
    markers = tuple((name, tuple(entry[("Position", a)] for a in "XYZ")) for (name, _), entry in
                    marker_columns.items() if all(("Position", a) in entry for a in "XYZ"))
    asset_types = tuple(sorted({_cell(type_row, j) for j in range(2, n_fields)} - {""}))
    bodies = _rigid_bodies(path, found, rotation_type, component_line, name_line)
    return MotiveHeader(metadata, frame_rate, rotation_type, LENGTH_UNITS[unit.lower()], 0, time_column,
                        tuple(bodies), markers, asset_types, type_line, n_fields, axis_line + 1, offset)


def _cell(row, j):
    """Field j of a header row, stripped; "" beyond its end."""
    return row[j].strip() if j < len(row) else ""


def _header_rows(path):
    """``(rows, offset)``: (line number, fields) of every header row up to
    and including the axis row (``Frame,...``) and the byte offset after it."""
    rows: list[tuple[int, list[str]]] = []
    offset = 0
    with open(path, "rb") as f:
        for number in range(1, HEADER_LINES_MAX + 1):
            raw = f.readline()
            if not raw:
                _fail(path, number, "the file ends inside the header: expected the row "
                                    "'Frame,Time (Seconds),X,Y,Z,...' before the data")
            offset += len(raw)
            fields = _csv_fields(raw)
            rows.append((number, fields))
            if fields and fields[0].strip() == "Frame":
                break
        else:
            _fail(path, HEADER_LINES_MAX, "no 'Frame,Time (Seconds),...' row in the first "
                                          f"{HEADER_LINES_MAX} lines: not a Motive CSV export")
    return rows, offset


def _metadata(path, first):
    """``(metadata, frame rate (Hz), rotation type, length unit)`` of the
    first row (``Format Version,...``), each checked."""
    if not first or first[0].strip() != "Format Version":
        _fail(path, 1, "not a Motive CSV export: the first row must start with 'Format Version'")
    metadata = {first[k].strip(): first[k + 1].strip() for k in range(0, len(first) - 1, 2) if first[k].strip()}
    rate_text = metadata.get("Export Frame Rate") or metadata.get("Capture Frame Rate")
    try:
        frame_rate = float(rate_text)
    except (TypeError, ValueError):
        frame_rate = math.nan
    if not (math.isfinite(frame_rate) and frame_rate > 0):
        _fail(path, 1, f"frame rate = {rate_text!r} is not allowed: the metadata row needs "
                       "'Export Frame Rate' or 'Capture Frame Rate' > 0")
    rotation_type = metadata.get("Rotation Type", "Quaternion")
    if rotation_type not in ("Quaternion",) + EULER_ORDERS:
        _fail(path, 1, f"Rotation Type = {rotation_type!r} is not allowed: Quaternion or one of "
                       f"{', '.join(EULER_ORDERS)}")
    unit = metadata.get("Length Units", "Meters")
    if unit.lower() not in LENGTH_UNITS:
        _fail(path, 1, f"Length Units = {unit!r} is not allowed: Meters, Centimeters, Millimeters, "
                       "Inches or Feet")
    return metadata, frame_rate, rotation_type, unit


def _asset_rows(path, rows):
    """The rows between the metadata and the axis row: ``(component line,
    component row, (line, Type row), (line, Name row), (line, ID row))``,
    the component row being the last unlabelled one (an absent ID row is
    ``(0, [])``)."""
    axis_line = rows[-1][0]
    labelled: dict[str, tuple[int, list[str]]] = {}
    unlabelled: list[tuple[int, list[str]]] = []
    for number, fields in rows[1:-1]:
        if not any(c.strip() for c in fields):
            continue
        label = fields[1].strip() if len(fields) > 1 else ""
        if fields[0].strip() == "" and label in ("Type", "Name", "ID", "Parent"):
            labelled[label] = (number, fields)
        else:
            unlabelled.append((number, fields))
    if not unlabelled:
        _fail(path, axis_line, "no component row (',,Rotation,...,Position,...') above the axis row")
    component_line, component_row = unlabelled[-1]
    for needed in ("Type", "Name"):
        if needed not in labelled:
            _fail(path, component_line, f"no '{needed}' row in the header")
    return component_line, component_row, labelled["Type"], labelled["Name"], labelled.get("ID", (0, []))


def _asset_columns(n_fields, type_row, name_row, id_row, component_row, axis_row):
    """Per rigid body and per marker ((name, id)), the column of each
    (component, axis)."""
    found: dict[tuple[str, str], dict] = {}
    marker_columns: dict[tuple[str, str], dict] = {}
    for j in range(n_fields):
        kind = _cell(type_row, j)
        if kind not in ("Rigid Body", "Marker"):
            continue
        key = (_cell(name_row, j), _cell(id_row, j))
        entry = (found if kind == "Rigid Body" else marker_columns).setdefault(key, {})
        entry[(_cell(component_row, j), _cell(axis_row, j))] = j
    return found, marker_columns


def _rigid_bodies(path, found, rotation_type, component_line, name_line) -> list:
    """A :class:`RigidBody` per rigid body found (named ``NAME#ID`` where
    names repeat); its rotation columns () unless all are there."""
    bodies = []
    names = [name for name, _ in found]
    for (name, ident), entry in found.items():
        try:
            position = tuple(entry[("Position", a)] for a in "XYZ")
        except KeyError:
            _fail(path, component_line, f"rigid body {name!r} has no Position X, Y, Z columns")
        axes = "XYZW" if rotation_type == "Quaternion" else "XYZ"
        rotation = tuple(entry[("Rotation", a)] for a in axes if ("Rotation", a) in entry)
        if len(rotation) != len(axes):
            rotation = ()
        label = name if names.count(name) == 1 else f"{name}#{ident}"
        bodies.append(RigidBody(label, ident, position, rotation, name_line))
    return bodies


def _no_rigid_body(path, header):
    kinds = ", ".join(header.asset_types) or "nothing"
    _fail(path, header.type_line, f"no rigid body in the export: the Type row lists {kinds} "
                                  "(export with 'Rigid Bodies' on)")


# -- fast numeric table with exact line numbers for errors -----------------------

def scan_field_counts(path, offset: int, first_line: int, min_fields: int, max_fields: int) -> int:
    """Check, in bounded memory, that every non-blank line from byte ``offset``
    has between ``min_fields`` and ``max_fields`` comma-separated fields, and
    that the file does not end inside a row. Returns the number of data rows;
    raises RecordingError naming the first bad line."""
    rows = 0
    line = first_line
    carry = b""
    with open(path, "rb") as f:
        f.seek(offset)
        while True:
            block = f.read(SCAN_BYTES)
            data = carry + block
            if not block:
                break
            buf = np.frombuffer(data, dtype=np.uint8)
            ends = np.flatnonzero(buf == 10)
            if ends.size == 0:
                carry = data
                continue
            commas = np.flatnonzero(buf[:ends[-1]] == 44)
            fields = np.bincount(np.searchsorted(ends, commas), minlength=ends.size) + 1
            starts = np.concatenate([[0], ends[:-1] + 1])
            length = ends - starts - (buf[np.maximum(ends - 1, 0)] == 13)
            blank = length <= 0
            bad = ~blank & ((fields < min_fields) | (fields > max_fields))
            if bad.any():
                k = int(np.argmax(bad))
                _fail(path, line + k, f"row has {int(fields[k])} fields: the header has {max_fields}"
                      + (f" and the columns read need at least {min_fields}" if fields[k] < min_fields else ""))
            rows += int(np.count_nonzero(~blank))
            line += ends.size
            carry = data[ends[-1] + 1:]
    tail = carry.rstrip(b"\r")
    if tail.strip():
        n = tail.count(b",") + 1
        if n < max_fields:
            _fail(path, line, f"truncated: the file ends inside a row ({n} of {max_fields} fields)")
        rows += 1
    return rows


def _locate_bad_number(path, offset, first_line, columns, labels):
    """Slow path, only after the fast parser failed: the first cell in
    ``columns`` that is neither blank nor a number."""
    with open(path, "rb") as f:
        f.seek(offset)
        for k, raw in enumerate(f):
            fields = raw.decode("utf-8", errors="replace").rstrip("\r\n").split(",")
            if len(fields) == 1 and not fields[0].strip():
                continue
            for c, label in zip(columns, labels):
                text = fields[c].strip() if c < len(fields) else ""
                if text:
                    try:
                        float(text)
                    except ValueError:
                        _fail(path, first_line + k, f"column {c + 1} ({label}) = {text!r} is not a number")
    _fail(path, None, "the data rows could not be parsed as numbers")


def read_numeric_columns(path, offset: int, first_line: int, columns: Sequence[int], labels: Sequence[str],
                         n_fields: int) -> np.ndarray:
    """Columns of a comma-separated numeric table from byte ``offset`` on, as
    float64 (n_rows, len(columns)); blank cells are NaN. Chunked: memory is
    that of the result. Errors name the file and line."""
    import pandas as pd

    columns = list(columns)
    n_rows = scan_field_counts(path, offset, first_line, max(columns) + 1, n_fields)
    order = np.argsort(columns)
    table = np.empty((n_rows, len(columns)))
    at = 0
    try:
        with open(path, "rb") as f:
            f.seek(offset)
            reader = pd.read_csv(f, header=None, names=list(range(n_fields)), usecols=columns,
                                 dtype=np.float64, chunksize=CHUNK_ROWS, skip_blank_lines=True,
                                 engine="c", index_col=False)
            for chunk in reader:
                values = chunk[columns].to_numpy(dtype=np.float64)
                if at + len(values) > n_rows:  # pragma: no cover - scan and parser disagree on rows
                    break
                table[at:at + len(values)] = values
                at += len(values)
    except (ValueError, pd.errors.ParserError):
        _locate_bad_number(path, offset, first_line, [columns[k] for k in order], [labels[k] for k in order])
    if at != n_rows:  # pragma: no cover - the scan and the parser disagree on what a row is
        _fail(path, None, f"read {at} data rows where the scan counted {n_rows}")
    return table


def _line_of_row(path, offset, first_line, row: int) -> int:
    """File line number of data row ``row`` (0-based, blank lines skipped);
    only used to word error messages."""
    k = 0
    with open(path, "rb") as f:
        f.seek(offset)
        for n, raw in enumerate(f):
            if raw.strip():
                if k == row:
                    return first_line + n
                k += 1
    return first_line + row


# -- frames and times ----------------------------------------------------------------

def _check_frames(path, offset, first_line, frames, times, frame_rate):
    """Frame numbers strictly increasing integers; times t0 + (frame - f0) / rate
    to half a frame. Returns the integer frames."""
    with np.errstate(invalid="ignore"):  # a damaged frame of inf: refused below, one line, no warning
        bad_frame = ~np.isfinite(frames) | (np.abs(frames - np.round(frames)) > 1e-6)
    bad_time = ~np.isfinite(times)
    if bad_frame.any() or bad_time.any():
        k = int(np.argmax(bad_frame | bad_time))
        _fail(path, _line_of_row(path, offset, first_line, k),
              "the frame number is missing or not a whole number" if bad_frame[k] else "the time is missing")
    frames = np.round(frames).astype(np.int64)
    steps = np.diff(frames)
    if (steps <= 0).any():
        k = int(np.argmax(steps <= 0)) + 1
        _fail(path, _line_of_row(path, offset, first_line, k),
              f"frame {frames[k]} follows frame {frames[k - 1]}: frames must increase")
    expected = times[0] + (frames - frames[0]) / frame_rate
    off = np.abs(times - expected) > 0.5 / frame_rate
    if off.any():
        k = int(np.argmax(off))
        _fail(path, _line_of_row(path, offset, first_line, k),
              f"frame {frames[k]} at time {times[k]:.6f} s is inconsistent with the frame rate {frame_rate:g} Hz "
              f"(expected {expected[k]:.6f} s from frame {frames[0]} at {times[0]:.6f} s)")
    return frames


def _to_z_up(x, y, z, up):
    if up == "z":
        return x, y, z
    return x, -z, y  # Y-up (X, Y, Z) -> z-up (X, -Z, Y), a proper rotation


def _lab_axes(up):
    if up not in ("y", "z"):
        raise RecordingError(f"up = {up!r} is not allowed: 'y' (Motive's default) or 'z'")


def tilt_from_quaternion(q: np.ndarray, up: str) -> np.ndarray:
    """Angle (rad) between a body's up axis and the lab's vertical, from unit
    quaternions (..., 4) ordered X, Y, Z, W; the body's up axis is the lab's
    (``up``) axis of the body frame, as Motive defines rigid bodies."""
    x, y, z, w = (q[..., k] for k in range(4))
    with np.errstate(over="ignore", invalid="ignore"):  # a damaged, huge quaternion: NaN, a missing tilt
        norm = x * x + y * y + z * z + w * w
        if up == "y":
            cos = 1 - 2 * (x * x + z * z) / norm
        else:
            cos = 1 - 2 * (x * x + y * y) / norm
    return np.arccos(np.clip(cos, -1.0, 1.0))


def tilt_from_euler(angles_deg: np.ndarray, order: str, up: str, euler: str = "intrinsic") -> np.ndarray:
    """Tilt (rad) from Motive Euler angles (..., 3) in degrees, columns X, Y, Z,
    applied in ``order`` (for example ``"XYZ"``); ``euler`` says whether the
    axes are the body's (intrinsic) or the lab's (extrinsic)."""
    from scipy.spatial.transform import Rotation

    if euler not in ("intrinsic", "extrinsic"):
        raise RecordingError(f"euler = {euler!r} is not allowed: 'intrinsic' or 'extrinsic'")
    out = np.full(angles_deg.shape[:-1], np.nan)
    ok = np.all(np.isfinite(angles_deg), axis=-1)
    if ok.any():
        index = {"X": 0, "Y": 1, "Z": 2}
        ordered = angles_deg[ok][:, [index[a] for a in order]]
        seq = order if euler == "intrinsic" else order.lower()
        matrix = Rotation.from_euler(seq, ordered, degrees=True).as_matrix()
        a = index[up.upper()]
        out[ok] = np.arccos(np.clip(matrix[:, a, a], -1.0, 1.0))
    return out


@_reads_text
def read_motive_csv(path, *, bodies: Optional[Sequence[str]] = None, up: str = "y",
                    euler: str = "intrinsic") -> xr.Dataset:
    """Read the rigid bodies of an OptiTrack Motive CSV export (docs/motive-csv.md).

    Positions in the export's length unit become metres; the rotation
    (quaternion X, Y, Z, W or Euler angles in degrees) becomes the tilt.
    Frames missing from the file and blank cells (body not tracked) are NaN.
    """
    path = Path(path)
    _lab_axes(up)
    header = read_motive_header(path)
    if not header.bodies:
        _no_rigid_body(path, header)
    chosen = list(header.bodies)
    if bodies:
        known = [b.name for b in header.bodies]
        unknown = [b for b in bodies if b not in known]
        if unknown:
            _fail(path, chosen[0].line, f"rigid body {unknown[0]!r} is not in the export: it has "
                                        f"{', '.join(known)}")
        chosen = [b for b in header.bodies if b.name in bodies]
    columns = [header.frame_column, header.time_column]
    labels = ["Frame", "Time (Seconds)"]
    for b in chosen:
        columns += list(b.position) + list(b.rotation)
        labels += [f"{b.name} Position {a}" for a in "XYZ"]
        labels += [f"{b.name} Rotation {a}" for a in "XYZW"[:len(b.rotation)]]
    table = read_numeric_columns(path, header.data_offset, header.data_line, columns, labels, header.n_fields)
    if table.shape[0] == 0:
        _fail(path, header.data_line, "no data rows after the header")
    frames = _check_frames(path, header.data_offset, header.data_line, table[:, 0], table[:, 1],
                           header.frame_rate)
    n_time = int(frames[-1] - frames[0]) + 1
    slot = frames - frames[0]
    shape = (n_time, len(chosen))
    arrays = {k: np.full(shape, np.nan) for k in ("x", "y", "z", "tilt")}
    col = 2
    infinite = []  # rows whose position holds inf: counted as untracked
    for i, b in enumerate(chosen):
        pos = table[:, col:col + 3] * header.length_scale
        col += 3
        rot = table[:, col:col + len(b.rotation)]
        col += len(b.rotation)
        tracked = np.all(np.isfinite(pos), axis=1)
        infinite.append(int(np.count_nonzero(np.isinf(pos).any(axis=1))))
        if not tracked.any():
            _fail(path, b.line, f"rigid body {b.name!r} is never tracked: its position cells are blank in all "
                                f"{table.shape[0]} data rows (lines {header.data_line}-"
                                f"{header.data_line + table.shape[0] - 1})")
        pos[~tracked] = np.nan
        x, y, z = _to_z_up(pos[:, 0], pos[:, 1], pos[:, 2], up)
        arrays["x"][slot, i], arrays["y"][slot, i], arrays["z"][slot, i] = x, y, z
        if b.rotation:
            tilt = (tilt_from_quaternion(rot, up) if header.rotation_type == "Quaternion"
                    else tilt_from_euler(rot, header.rotation_type, up, euler))
            tilt[~tracked] = np.nan
            arrays["tilt"][slot, i] = tilt
    times = table[0, 1] + np.arange(n_time) / header.frame_rate
    ds = _dataset(arrays, times, [b.name for b in chosen], frames[0] + np.arange(n_time))
    ds.attrs.update(source=str(path), format="motive", coordinates="lab", up=up,
                    frame_rate=header.frame_rate, rotation_type=header.rotation_type,
                    length_unit=header.metadata.get("Length Units", "Meters"),
                    take_name=header.metadata.get("Take Name", ""),
                    motive_format_version=header.metadata.get("Format Version", ""),
                    rigid_body_ids=",".join(b.id for b in chosen), infinite_cells=infinite)
    return ds


def _dataset(arrays, times, names, frames) -> xr.Dataset:
    shape = arrays["x"].shape
    data = dict(arrays)
    data.setdefault("heading", np.full(shape, np.nan))
    data.setdefault("speed", np.full(shape, np.nan))
    data.setdefault("tilt", np.full(shape, np.nan))
    ds = xr.Dataset({k: (("time", "vehicle"), data[k], {"units": UNITS[k]})
                     for k in ("x", "y", "z", "heading", "speed", "tilt")},
                    coords=dict(time=("time", np.asarray(times, float), {"units": "s"}),
                                vehicle=list(names), frame=("time", np.asarray(frames, np.int64))))
    ds.attrs.update(rubbersheet_version=__version__, citation=CITATION)
    return ds


# -- plain CSV ---------------------------------------------------------------------

def _unit_scale(length_unit: str) -> float:
    if length_unit.lower() not in LENGTH_UNITS:
        raise RecordingError(f"length_unit = {length_unit!r} is not allowed: one of m, cm, mm, in, ft")
    return LENGTH_UNITS[length_unit.lower()]


def _plain_header(path, default_names):
    """The first non-blank row of a plain CSV that is not a ``#`` comment:
    its column names (from the header, or ``default_names(n_columns)`` when
    the row is numeric), its fields, the byte offset and line of the first
    data row, and its line."""
    with open(path, "rb") as f:
        offset, line, first = 0, 1, b""
        for raw in f:
            if raw.strip() and not raw.lstrip(b"\xef\xbb\xbf \t").startswith(b"#"):
                first = raw
                break
            offset += len(raw)
            line += 1
    if not first:
        _fail(path, 1, "empty file: expected a row of comma-separated columns")
    fields = [c.strip().lower() for c in _csv_fields(first)]
    try:
        [float(c) for c in fields if c]
    except ValueError:
        return [PLAIN_NAMES.get(c, "") for c in fields], fields, offset + len(first), line + 1, line
    return default_names(len(fields)), fields, offset, line, line


PLAIN_NAMES = {"t": "t", "time": "t", "time (s)": "t", "time_s": "t", "x": "x", "y": "y", "z": "z",
               "x (m)": "x", "y (m)": "y", "z (m)": "z"}


@_reads_text
def read_plain_csv(path, *, up: str = "z", length_unit: str = "m") -> xr.Dataset:
    """A CSV with columns ``t, x, y[, z]`` (a header row naming them is
    optional; without one the columns are taken in that order; ``#`` comment
    lines before it are skipped, as :func:`rubbersheet.io.export.write_plain_csv`
    writes them). Times in
    seconds, evenly spaced where tracked (rows may be missing; blank cells are
    untracked); lengths in ``length_unit``."""
    path = Path(path)
    _lab_axes(up)
    scale = _unit_scale(length_unit)
    names, fields, data_offset, data_line, line = _plain_header(path, lambda n: ["t", "x", "y", "z"][:n])
    n_fields = len(fields)
    for needed in ("t", "x", "y"):
        if needed not in names:
            _fail(path, line, f"no column {needed!r}: the header must name t, x, y[, z] "
                              f"(found {', '.join(fields)})")
    wanted = [k for k in ("t", "x", "y", "z") if k in names]
    columns = [names.index(k) for k in wanted]
    table = read_numeric_columns(path, data_offset, data_line, columns, wanted, n_fields)
    if table.shape[0] < 2:
        _fail(path, data_line, "fewer than two data rows")
    t = table[:, 0]
    if not np.all(np.isfinite(t)):
        k = int(np.argmax(~np.isfinite(t)))
        _fail(path, _line_of_row(path, data_offset, data_line, k), "the time is missing")
    steps = np.diff(t)
    if (steps <= 0).any():
        k = int(np.argmax(steps <= 0)) + 1
        _fail(path, _line_of_row(path, data_offset, data_line, k),
              f"time {t[k]:.6g} s does not increase (previous row {t[k - 1]:.6g} s)")
    rate = 1.0 / float(np.median(steps))  # rows may be missing: the typical step is the sampling
    frames_f = (t - t[0]) * rate
    off = np.abs(frames_f - np.round(frames_f)) > 0.25
    if off.any():
        k = int(np.argmax(off))
        _fail(path, _line_of_row(path, data_offset, data_line, k),
              f"time {t[k]:.6g} s is off the sampling grid t0 + n / {rate:.6g} Hz: the times must be "
              "evenly spaced (rows may be missing)")
    frames = np.round(frames_f).astype(np.int64)
    n_time = int(frames[-1]) + 1
    xyz = [table[:, wanted.index(k)] * scale if k in wanted else np.full(len(t), np.nan) for k in "xyz"]
    tracked = np.isfinite(xyz[0]) & np.isfinite(xyz[1])
    infinite = int(np.count_nonzero(np.isinf(xyz[0]) | np.isinf(xyz[1])))
    if not tracked.any():
        _fail(path, data_line, "x and y are blank in every row: nothing was tracked")
    if up == "y" and "z" not in wanted:
        _fail(path, line, "up = 'y' needs a z column (the in-plane coordinates are x and z)")
    x, y, z = _to_z_up(*xyz, up)
    arrays = {}
    for k, v in (("x", x), ("y", y), ("z", z)):
        full = np.full((n_time, 1), np.nan)
        full[frames, 0] = np.where(tracked, v, np.nan)
        arrays[k] = full
    ds = _dataset(arrays, t[0] + np.arange(n_time) / rate, [path.stem], np.arange(n_time))
    ds.attrs.update(source=str(path), format="csv", coordinates="lab", up=up, frame_rate=rate,
                    length_unit=length_unit, infinite_cells=[infinite])
    return ds



# -- point clouds of the bare sheet (paper S8) --------------------------------------

@_reads_text
def read_point_cloud(path, *, up: Optional[str] = None, length_unit: Optional[str] = None) -> np.ndarray:
    """Points (N, 3) in m, z up, of a measured bare sheet (paper S8.1).

    A Motive export gives one point per marker (``Type`` ``Marker``: its mean
    position over the frames where it was tracked, the sheet being still); if
    it has no markers, every tracked frame of every rigid body (a probe moved
    over the sheet). A plain CSV gives its rows' ``x, y, z`` (header
    optional; a ``t`` column is ignored).
    """
    path = Path(path)
    if not path.is_file():
        _fail(path, None, "no such file")
    kind = detect_format(path)
    if kind == "netcdf":
        _fail(path, None, "a point cloud is read from a Motive CSV or a CSV of x, y, z, not NetCDF")
    if kind == "motive":
        up = up or "y"
        _lab_axes(up)
        header = read_motive_header(path)
        if header.markers:
            columns = [c for _, cols in header.markers for c in cols]
            labels = [f"{name} Position {a}" for name, _ in header.markers for a in "XYZ"]
            table = read_numeric_columns(path, header.data_offset, header.data_line, columns, labels,
                                         header.n_fields) * header.length_scale
            xyz = table.reshape(table.shape[0], -1, 3)
            with np.errstate(invalid="ignore"):
                mean = np.nanmean(np.where(np.isfinite(xyz), xyz, np.nan), axis=0) if len(xyz) else np.zeros((0, 3))
            points = mean[np.all(np.isfinite(mean), axis=1)]
        elif header.bodies:
            ds = read_motive_csv(path, up=up)
            points = np.column_stack([ds[k].values.ravel() for k in ("x", "y", "z")])
            return points[np.all(np.isfinite(points), axis=1)]
        else:
            _no_rigid_body(path, header)
        x, y, z = _to_z_up(points[:, 0], points[:, 1], points[:, 2], up)
        points = np.column_stack([x, y, z])
    else:
        up = up or "z"
        _lab_axes(up)
        scale = _unit_scale(length_unit or "m")
        names, fields, data_offset, data_line, line = _plain_header(
            path, lambda n: ["x", "y", "z"] if n == 3 else ["t", "x", "y", "z"][:n])
        if any(k not in names for k in "xyz"):
            _fail(path, line, "a point cloud needs columns x, y, z (a header row naming them, or exactly three "
                              "columns)")
        table = read_numeric_columns(path, data_offset, data_line, [names.index(k) for k in "xyz"], list("xyz"),
                                     len(fields)) * scale
        table = table[np.all(np.isfinite(table), axis=1)]
        points = np.column_stack(_to_z_up(table[:, 0], table[:, 1], table[:, 2], up))
    if len(points) < 10:
        _fail(path, None, f"{len(points)} points: a point cloud needs at least 10")
    return points
