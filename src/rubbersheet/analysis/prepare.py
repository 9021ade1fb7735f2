"""From positions to orbit coordinates: plane, centre, gaps, smooth derivatives.

:func:`prepare` takes a trajectory Dataset (a recording read by
:mod:`rubbersheet.io.mocap` or a simulation) and returns it in the sheet's
frame (centred, z up) with the quantities the paper measures: velocity and
acceleration by Savitzky-Golay differentiation, the radius ``r``, azimuth
``phi``, heading angle ``theta`` (paper Fig. precession b: from the outward
radial direction to the velocity, counter-clockwise positive, so a
counter-clockwise orbit has theta in (0, pi)), the normal acceleration
``accel_normal`` (positive turning left) and the tilt.

The centre is by default the one the dynamics fix (:mod:`.centre`), the
circle fit's where they do not. Gaps (frames where a body was not tracked)
are reported; gaps of at most ``max_gap`` frames are filled by a cubic
spline through the tracked frames, gaps of at most ``split_gap`` seconds
bridged by a cubic in time fitted to both sides, both flagged
``interpolated``; longer gaps split the trajectory into ``segment`` s,
which are differentiated separately. :func:`tracks` hands out
each segment as a one-dimensional Dataset, the unit the orbit measures work on.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
import xarray as xr
from scipy.interpolate import CubicSpline
from scipy.optimize import least_squares
from scipy.signal import savgol_filter

from .centre import CentreSamples, dynamics_centre

DEFAULT_MAX_GAP = 5  # frames: filled by a spline through the tracked samples
DEFAULT_SPLIT_GAP = 2.0  # s: longer untracked stretches split a track; shorter ones are bridged
MAX_SPLIT_GAP = 60.0  # s: a bridge longer than a minute is no longer a guess worth making
BRIDGE_DEGREE = 3  # the polynomial in time that bridges a gap
DEFAULT_WINDOW = 1.0  # s: Savitzky-Golay window
DEFAULT_POLYORDER = 4
MAX_WINDOW = 600.0  # s: a smoothing window longer than ten minutes smooths every orbit away
STILL_EXTENT = 0.02  # m: a body never farther than this from its median position sat still

DERIVED_UNITS = dict(vx="m/s", vy="m/s", ax="m/s^2", ay="m/s^2", r="m", phi="rad", theta="rad",
                     radial_velocity="m/s", accel_normal="m/s^2", accel_tangential="m/s^2")


def interior_gaps(tracked: np.ndarray) -> list[tuple[int, int]]:
    """(first index, length) of every run of untracked samples that has
    tracked samples on both sides (leading and trailing runs are not gaps)."""
    tracked = np.asarray(tracked, bool)
    idx = np.flatnonzero(tracked)
    if idx.size == 0:
        return []
    inner = ~tracked[idx[0]:idx[-1] + 1]
    edges = np.diff(np.concatenate([[0], inner.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(int(s + idx[0]), int(e - s)) for s, e in zip(starts, ends)]


def fit_plane(points: np.ndarray) -> np.ndarray:
    """Unit normal (pointing up, n_z > 0) of the least-squares plane through
    points (N, 3): on an axisymmetric sheet, an orbit seen all round the
    centre has its heights symmetric about this plane's normal."""
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) < 3:
        raise ValueError("plane: fewer than 3 tracked points to fit a plane to")
    _, _, vt = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)
    normal = vt[-1]
    return normal if normal[2] > 0 else -normal


def rotation_to_vertical(normal) -> np.ndarray:
    """The smallest rotation (3 x 3) taking the unit vector ``normal`` to z."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    axis = np.cross(n, [0.0, 0.0, 1.0])
    s, c = np.linalg.norm(axis), n[2]
    if s < 1e-15:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * K @ K


def still_bodies(xyz: np.ndarray, extent: float = STILL_EXTENT) -> np.ndarray:
    """Per vehicle (axis 1 of ``xyz``, (time, vehicle, 3) in m): True when
    every tracked position lies within ``extent`` (m) of its median, in the
    plane: the body sat still (a reference on the frame, a parked car)."""
    out = np.zeros(xyz.shape[1], bool)
    for i in range(xyz.shape[1]):
        p = xyz[:, i, :2]
        p = p[np.all(np.isfinite(p), axis=1)]
        if len(p):
            out[i] = float(np.max(np.hypot(*(p - np.median(p, axis=0)).T))) < extent
    return out


def fit_centre(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Centre (m) of the circle that best fits the points (geometric least
    squares, started from the algebraic Kasa fit). For orbits that precess
    round the centre this is the centre of the sheet; a residual offset shows
    up as the A1 term of the orbit fit (analysis.apsides.fit_orbit)."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = np.asarray(x)[ok], np.asarray(y)[ok]
    if x.size < 3:
        raise ValueError("centre: fewer than 3 tracked points to fit the centre to")
    A = np.column_stack([x, y, np.ones_like(x)])
    (a, b, c), *_ = np.linalg.lstsq(A, x * x + y * y, rcond=None)
    start = np.array([a / 2, b / 2])

    def residual(p):
        r = np.hypot(x - p[0], y - p[1])
        return r - r.mean()

    sol = least_squares(residual, start, x_scale=0.01, xtol=1e-12, ftol=1e-12)
    return float(sol.x[0]), float(sol.x[1])


def _window_samples(window: float, rate: float, polyorder: int, n: int) -> int:
    w = int(round(window * rate)) | 1
    w = min(w, n if n % 2 else n - 1)
    return w if w > polyorder + 1 else 0


def _smooth(values, window, polyorder, dt):
    return [savgol_filter(values, window, polyorder, deriv=d, delta=dt, mode="interp") for d in (0, 1, 2)]


def _bridge(times, p, tracked, start, length, span, degree=None):
    """Positions (length, 3) across the gap of ``length`` samples at
    ``start``: in each axis a polynomial of ``BRIDGE_DEGREE`` in time fitted
    by least squares to the tracked samples within ``span`` (s) on either
    side. A smooth continuation: a spline interpolating the noisy samples at
    the ends would swing by the noise divided by the frame interval, times
    the gap. None when either side has too few samples."""
    degree = BRIDGE_DEGREE if degree is None else degree
    t0, t1 = times[start - 1], times[start + length]
    near = tracked & (times >= t0 - span) & (times <= t1 + span)
    if np.count_nonzero(near & (times <= t0)) <= 2 * degree or np.count_nonzero(near & (times >= t1)) <= 2 * degree:
        return None
    mid, scale = 0.5 * (t0 + t1), 0.5 * (t1 - t0) + span
    u, gap_u = (times[near] - mid) / scale, (times[start:start + length] - mid) / scale
    out = np.full((length, 3), np.nan)
    for axis in range(3):
        good = np.isfinite(p[near, axis])
        if good.sum() > 2 * degree:
            coef = np.polynomial.polynomial.polyfit(u[good], p[near, axis][good], degree)
            out[:, axis] = np.polynomial.polynomial.polyval(gap_u, coef)
    return out


def _fill_gaps(name, times, p, tilt, tracked, max_gap, split_gap, window):
    """Fill the gaps of one vehicle in place (positions ``p`` (n, 3), ``tilt``
    (n,)): a cubic spline through the tracked samples across gaps of at most
    ``max_gap`` frames, :func:`_bridge` across those of at most ``split_gap``
    seconds. Returns the usable mask, the filled mask and the gap rows
    (vehicle, start time, end time, frames, action)."""
    dt = float(np.median(np.diff(times)))
    usable = tracked.copy()
    spline = np.zeros_like(tracked)
    rows = []
    for start, length in interior_gaps(tracked):
        action = "interpolated" if length <= max_gap else "bridged" if length * dt <= split_gap else "split"
        if action == "bridged":
            bridge = _bridge(times, p, tracked, start, length, max(window, length * dt))
            if bridge is None:
                action = "split"
            else:
                p[start:start + length] = bridge
        if action == "interpolated":
            spline[start:start + length] = True
        if action != "split":
            usable[start:start + length] = True
        rows.append((name, times[start], times[start + length - 1], length, action))
    if spline.any():
        for axis in range(3):
            good = tracked & np.isfinite(p[:, axis])
            if good.sum() >= 4:
                p[spline, axis] = CubicSpline(times[good], p[good, axis])(times[spline])
    fill = usable & ~tracked
    tilt_ok = tracked & np.isfinite(tilt)
    if fill.any() and tilt_ok.sum() >= 4:
        tilt[fill] = np.interp(times[fill], times[tilt_ok], tilt[tilt_ok])
    return usable, fill, rows


def _derive(times, xyz, tilt_in, names, source, *, max_gap, split_gap, window, polyorder, min_duration):
    """Gaps filled, segments cut and Savitzky-Golay derivatives of every
    vehicle, positions ``xyz`` (time, vehicle, 3) already centred; returns a
    dict of the per-sample arrays, the per-vehicle noise and the gap rows."""
    dt = float(np.median(np.diff(times)))
    nt, nv = xyz.shape[:2]
    out = {k: np.full((nt, nv), np.nan) for k in ("x", "y", "z", "heading", "speed", "tilt", *DERIVED_UNITS)}
    interpolated = np.zeros((nt, nv), bool)
    edge = np.zeros((nt, nv), bool)
    segment = np.full((nt, nv), -1, np.int32)
    noise = np.full(nv, np.nan)
    gap_rows = []
    tilt_all = tilt_in.copy()
    for i in range(nv):
        p = xyz[:, i, :].copy()
        tracked = np.isfinite(p[:, 0]) & np.isfinite(p[:, 1])
        if not tracked.any():
            raise ValueError(f"{source}: vehicle {names[i]!r} is never tracked")
        usable, fill, rows = _fill_gaps(names[i], times, p, tilt_all[:, i], tracked, max_gap, split_gap, window)
        gap_rows += rows
        interpolated[:, i] = fill
        out["x"][:, i], out["y"][:, i], out["z"][:, i] = np.where(usable[:, None], p, np.nan).T
        # segments: runs of usable samples
        edges = np.diff(np.concatenate([[0], usable.astype(np.int8), [0]]))
        residuals = []
        number = 0
        for s, e in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
            w = _window_samples(window, 1.0 / dt, polyorder, e - s)
            if (e - s) * dt < min_duration or w == 0:
                continue
            segment[s:e, i] = number
            number += 1
            residuals.append(_differentiate(out, i, slice(s, e), p, tilt_all[:, i], fill, w, polyorder, dt))
            edge[s:s + w // 2, i] = True
            edge[e - w // 2:e, i] = True
        if residuals:
            res = np.concatenate(residuals)
            noise[i] = float(np.sqrt(np.mean(res**2))) if res.size else np.nan
    return dict(out=out, interpolated=interpolated, edge=edge, segment=segment, noise=noise, gap_rows=gap_rows)


def _differentiate(out, i, sl, p, tilt, fill, w, polyorder, dt):
    """Smooth one segment ``sl`` of vehicle ``i`` into ``out``; returns its
    position residuals (data minus smooth) at the tracked samples."""
    (xs, vx, ax), (ys, vy, ay) = (_smooth(p[sl, k], w, polyorder, dt) for k in (0, 1))
    ok = ~fill[sl]
    ts = tilt[sl]
    if np.all(np.isfinite(ts)):
        ts = savgol_filter(ts, w, polyorder, mode="interp")
    r = np.hypot(xs, ys)
    phi = np.arctan2(ys, xs)
    speed = np.hypot(vx, vy)
    heading = np.arctan2(vy, vx)
    with np.errstate(invalid="ignore", divide="ignore"):
        out["radial_velocity"][sl, i] = (xs * vx + ys * vy) / r
        out["accel_normal"][sl, i] = (vx * ay - vy * ax) / speed
        out["accel_tangential"][sl, i] = (vx * ax + vy * ay) / speed
    out["vx"][sl, i], out["vy"][sl, i], out["ax"][sl, i], out["ay"][sl, i] = vx, vy, ax, ay
    out["r"][sl, i], out["phi"][sl, i] = r, phi
    out["theta"][sl, i] = np.angle(np.exp(1j * (heading - phi)))
    out["heading"][sl, i], out["speed"][sl, i] = heading, speed
    out["tilt"][sl, i] = ts
    return np.concatenate([(p[sl, 0] - xs)[ok], (p[sl, 1] - ys)[ok]])


def _centre_samples(derived, moving) -> list:
    """The dynamics fit's samples (analysis.centre): per moving vehicle, its
    tracked samples away from segment ends, moving."""
    out = derived["out"]
    samples = []
    for i in np.flatnonzero(moving):
        ok = (derived["segment"][:, i] >= 0) & ~derived["edge"][:, i] & ~derived["interpolated"][:, i]
        ok &= np.isfinite(out["accel_normal"][:, i]) & np.isfinite(out["r"][:, i])
        if ok.any():
            ok &= out["speed"][:, i] > 0.2 * np.median(out["speed"][ok, i])
        r, phi = out["r"][ok, i], out["phi"][ok, i]
        samples.append(CentreSamples(r * np.cos(phi), r * np.sin(phi), out["vx"][ok, i], out["vy"][ok, i],
                                     out["accel_normal"][ok, i], derived["times"][ok]))
    return samples


def _level(xyz, plane):
    """The plane's unit normal and the positions rotated to make it vertical."""
    if isinstance(plane, str) and plane == "level":
        normal = np.array([0.0, 0.0, 1.0])
    elif isinstance(plane, str) and plane == "fit":
        pts = xyz.reshape(-1, 3)
        pts = np.where(np.isfinite(pts[:, 2:3]), pts, np.column_stack([pts[:, :2], 0 * pts[:, 2]]))
        normal = fit_plane(pts)
    else:
        normal = np.asarray(plane, float)
        if normal.shape != (3,) or not np.all(np.isfinite(normal)) or np.linalg.norm(normal) == 0:
            raise ValueError(f"plane = {plane!r} is not allowed: 'level', 'fit' or a normal vector (3 numbers)")
        normal = normal / np.linalg.norm(normal) * (1 if normal[2] >= 0 else -1)
    rotation = rotation_to_vertical(normal)
    if not np.allclose(rotation, np.eye(3)):
        filled = np.nan_to_num(xyz)
        xyz = np.where(np.isfinite(xyz), filled @ rotation.T, np.nan)
    return normal, xyz


CENTRE_METHODS = ("dynamics", "circle")


def prepare(ds: xr.Dataset, *, centre=None, plane="level", max_gap: int = DEFAULT_MAX_GAP,
            split_gap: float = DEFAULT_SPLIT_GAP, window: float = DEFAULT_WINDOW,
            polyorder: int = DEFAULT_POLYORDER, min_duration: Optional[float] = None) -> xr.Dataset:
    """The trajectory in the sheet's frame, with gaps handled and derivatives.

    Parameters
    ----------
    ds : trajectory Dataset (time x vehicle; x, y, z in m, z up)
    centre : (x, y) in m, ``"dynamics"``, ``"circle"`` or None
        The sheet's centre in the Dataset's frame (after levelling), or how
        to find it: ``dynamics`` (analysis.centre.dynamics_centre: the point
        about which the turning law is axisymmetric, started from the circle
        fit; the circle fit's centre, with the reason, where the dynamics do
        not fix it), ``circle`` (:func:`fit_centre`). Default (None): (0, 0)
        for a simulation (attribute ``coordinates = "sheet"``, or a
        ``scenario`` attribute without it), else ``dynamics``.
    plane : ``"level"``, ``"fit"`` or a normal vector (3,)
        ``level``: the file's vertical axis is the sheet's; ``fit``: the
        normal of the least-squares plane through all positions
        (:func:`fit_plane`); or the frame's normal as measured.
    max_gap : int
        Longest gap (frames) filled by a cubic spline through the tracked
        samples.
    split_gap : float
        Longest gap (s of untracked frames) bridged within one track (by a
        cubic in time fitted to the samples on both sides); longer ones
        split the track into segments.
    window : float
        Savitzky-Golay window (s); ``polyorder`` its polynomial degree.
    min_duration : float, optional
        Segments shorter than this (s) are dropped (default: 2 windows).

    Returns
    -------
    Dataset with ``x, y, z`` (centred, levelled, gaps filled or bridged),
    ``heading`` and ``speed`` (from the smoothed velocity), ``tilt``
    (smoothed), ``vx, vy, ax, ay, r, phi, theta, radial_velocity,
    accel_normal, accel_tangential``, flags ``interpolated`` (filled or
    bridged) and ``edge`` (within half a window of a segment's end),
    ``segment`` (-1 where none), per vehicle ``position_noise`` (m, rms of
    data minus smooth), the gaps on dimension ``gap`` and the centre in the
    attributes ``centre_x``, ``centre_y``, ``centre_x_se``, ``centre_y_se``
    (m; NaN where not known), ``centre_method`` (``dynamics-fit``,
    ``circle-fit``, ``given``, ``sheet-coordinates``), ``centre_from`` (the
    bodies fitted) and ``centre_note`` (why the dynamics fit was not used).
    """
    _check_prepare_options(centre, max_gap, split_gap, window, polyorder)
    times, names, xyz, tilt_in, source = _positions(ds)
    dt = float(np.median(np.diff(times)))
    normal, xyz = _level(xyz, plane)
    # still bodies (a reference on the frame, a parked car) say nothing of the centre
    still = still_bodies(xyz)
    moving = ~still if (~still).any() else np.ones(len(names), bool)
    method, centre, centre_from = _first_centre(ds, xyz, names, moving, centre)
    min_duration = 2 * window if min_duration is None else float(min_duration)
    options = dict(max_gap=max_gap, split_gap=float(split_gap), window=window, polyorder=polyorder,
                   min_duration=min_duration)

    def derive(c):
        return dict(_derive(times, xyz - np.array([c[0], c[1], 0.0]), tilt_in, names, source, **options),
                    times=times)

    derived = derive(centre)
    note, se = "", (math.nan, math.nan)
    if method == "dynamics":
        found = dynamics_centre(_centre_samples(derived, moving))
        if found.usable:
            centre, se = (centre[0] + found.shift[0], centre[1] + found.shift[1]), found.shift_se
            method, derived = "dynamics-fit", derive(centre)
        else:
            method, note = "circle-fit", f"the dynamics do not fix the centre: {found.reason}"
    elif method == "circle":
        method = "circle-fit"
    return _assemble(ds, derived, names, still, normal, centre, se, method, centre_from, note, options, 1.0 / dt)


def _check_prepare_options(centre, max_gap, split_gap, window, polyorder):
    """ValueError naming the first of prepare's options out of its range."""
    if max_gap < 0:
        raise ValueError(f"max_gap = {max_gap!r} is not allowed: must be >= 0 frames")
    if not (isinstance(split_gap, (int, float)) and 0 <= split_gap <= MAX_SPLIT_GAP):
        raise ValueError(f"split_gap = {split_gap!r} is not allowed: must lie in [0, {MAX_SPLIT_GAP:g}] (s)")
    if not 0 < window <= MAX_WINDOW:
        raise ValueError(f"window = {window!r} is not allowed: must be > 0 and <= {MAX_WINDOW:g} (s)")
    if not 2 <= polyorder <= 6:
        raise ValueError(f"polyorder = {polyorder!r} is not allowed: must lie in [2, 6]")
    if isinstance(centre, str) and centre not in CENTRE_METHODS:
        raise ValueError(f"centre = {centre!r} is not allowed: (x, y) in m, {' or '.join(CENTRE_METHODS)}")


def _positions(ds):
    """``(times, names, xyz, tilt, source)`` of a trajectory Dataset: xyz
    (time, vehicle, 3) and tilt (time, vehicle), NaN where absent."""
    times = ds["time"].values.astype(float)
    if times.size < 3:
        raise ValueError(f"{ds.attrs.get('source', 'trajectory')}: fewer than 3 samples")
    names = list(ds["vehicle"].values)
    nt, nv = times.size, len(names)
    xyz = np.stack([ds[k].values.astype(float) if k in ds else np.full((nt, nv), np.nan)
                    for k in ("x", "y", "z")], axis=-1)  # (time, vehicle, 3)
    tilt_in = ds["tilt"].values.astype(float) if "tilt" in ds else np.full((nt, nv), np.nan)
    return times, names, xyz, tilt_in, ds.attrs.get("source", "trajectory")


def _first_centre(ds, xyz, names, moving, centre):
    """``(method, centre, centre_from)``: how the centre is found (``dynamics``,
    ``circle``, ``given``, ``sheet-coordinates``) and the centre (m) before
    any dynamics fit: the circle fit of the moving bodies for the two fits."""
    lab = ds.attrs.get("coordinates", "sheet" if "scenario" in ds.attrs else "lab") != "sheet"
    method = ("dynamics" if lab else "sheet-coordinates") if centre is None else \
        centre if isinstance(centre, str) else "given"
    centre_from = ""
    if method in CENTRE_METHODS:
        centre = fit_centre(xyz[:, moving, 0].ravel(), xyz[:, moving, 1].ravel())
        centre_from = "fitted to " + ", ".join(str(n) for n, m in zip(names, moving) if m)
    elif method == "sheet-coordinates":
        centre = (0.0, 0.0)
    try:
        centre = tuple(float(c) for c in centre)
    except (TypeError, ValueError):
        centre = ()
    if len(centre) != 2 or not all(math.isfinite(c) for c in centre):
        raise ValueError(f"centre = {centre!r} is not allowed: give two finite numbers (m)")
    return method, centre, centre_from


def _assemble(ds, derived, names, still, normal, centre, se, method, centre_from, note, options, rate):
    """The prepared Dataset from the derived arrays and the attributes."""
    units = {"x": "m", "y": "m", "z": "m", "heading": "rad", "speed": "m/s", "tilt": "rad", **DERIVED_UNITS}
    data = {k: (("time", "vehicle"), v, {"units": units[k]}) for k, v in derived["out"].items()}
    data.update(interpolated=(("time", "vehicle"), derived["interpolated"]),
                edge=(("time", "vehicle"), derived["edge"]), segment=(("time", "vehicle"), derived["segment"]),
                position_noise=(("vehicle",), derived["noise"], {"units": "m"}), still=(("vehicle",), still))
    gap_rows = sorted(derived["gap_rows"], key=lambda g: (names.index(g[0]), g[1]))
    frames = np.array([g[3] for g in gap_rows], np.int64)
    data.update(gap_vehicle=(("gap",), np.array([g[0] for g in gap_rows], dtype=object)),
                gap_start=(("gap",), np.array([g[1] for g in gap_rows], float), {"units": "s"}),
                gap_end=(("gap",), np.array([g[2] for g in gap_rows], float), {"units": "s"}),
                gap_frames=(("gap",), frames),
                gap_duration=(("gap",), frames / rate, {"units": "s"}),
                gap_action=(("gap",), np.array([g[4] for g in gap_rows], dtype=object)),
                gap_filled=(("gap",), np.array([g[4] != "split" for g in gap_rows], bool)))
    coords = {k: ds.coords[k] for k in ds.coords if ds.coords[k].dims in (("time",), ("vehicle",))}
    prepared = xr.Dataset(data, coords=coords)
    prepared.attrs.update(ds.attrs)
    prepared.attrs.update(coordinates="sheet", centre_x=centre[0], centre_y=centre[1], centre_x_se=float(se[0]),
                          centre_y_se=float(se[1]), centre_method=method, centre_from=centre_from or method,
                          centre_note=note, plane_normal=[float(c) for c in normal],
                          window=float(options["window"]), polyorder=int(options["polyorder"]),
                          max_gap=int(options["max_gap"]), split_gap=float(options["split_gap"]),
                          frame_rate=float(rate))
    return prepared


def gap_count(prepared: xr.Dataset, vehicle) -> int:
    """Number of gaps of one vehicle (filled or not)."""
    return int(np.count_nonzero(prepared["gap_vehicle"].values == vehicle))


def tracks(prepared: xr.Dataset) -> list[xr.Dataset]:
    """Each (vehicle, segment) of a prepared Dataset as a Dataset on ``time``
    alone, attributes ``vehicle``, ``segment`` and ``source`` added."""
    out = []
    seg = prepared["segment"].values
    for i, name in enumerate(prepared["vehicle"].values):
        for number in np.unique(seg[:, i][seg[:, i] >= 0]):
            rows = np.flatnonzero(seg[:, i] == number)
            one = prepared.isel(vehicle=i, time=slice(rows[0], rows[-1] + 1)).drop_dims("gap")
            one.attrs.update(vehicle=str(name), segment=int(number),
                             position_noise=float(prepared["position_noise"].values[i]),
                             still=bool(prepared["still"].values[i]))
            out.append(one)
    return out
