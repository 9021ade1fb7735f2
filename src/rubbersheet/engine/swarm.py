"""Many vehicles: which coupling method runs, what memory a run needs, swarm starts.

``coupling = "auto"`` (the default of :func:`rubbersheet.engine.simulate.simulate`)
picks, by the number N of coupled vehicles on the membrane:

* ``per-vehicle`` for N <= ``PER_VEHICLE_MAX``: the field's own compiled slope
  kernel, one vehicle at a time (each a direct sum over the others);
* ``direct`` up to the crossover: one compiled direct sum for all vehicles,
  parallel over them (:func:`rubbersheet.engine.coupling.direct_slopes`);
* ``fmm`` above it: the fast multipole method (pyfmmlib,
  :func:`rubbersheet.engine.coupling.fmm_slopes`).

The crossover comes from ``benchmarks/bench_swarm.py`` (docs/many-vehicles.md;
2 cores): the direct sum costs ~2 ns per pair on the disc and on the annulus
(whose far images are expanded, not summed pair by pair), FMMLIB2D ~18 us per
vehicle, so the FMM pays from about 8000 vehicles (1e5 vehicles: 2.1 s
against 20 s per right-hand side).
"""

from __future__ import annotations

import math
import os
import warnings

import numba as nb
import numpy as np

from ..physics import greens
from ..physics.vehicle import GRAVITY
from . import coupling as coupling_mod
from .layout import MASS, NP, RADIUS

METHODS = ("auto", "direct", "fmm")
PER_VEHICLE_MAX = 16
FMM_MIN_DISC = 8000      # vehicles: FMM from this many on a sheet without cap
FMM_MIN_ANNULUS = 8000   # and with a cap (same crossover: the images are expanded)
APSIDES_MAX = 64         # apsis events (which store the whole state) up to this many vehicles
MEMORY_FRACTION = 0.8    # refuse runs estimated to need more of the available memory


def fmm_threshold(sheet) -> int:
    """Smallest N for which ``auto`` uses the FMM on this sheet (packed array)."""
    return FMM_MIN_ANNULUS if sheet[greens.N_TERMS] > 0 else FMM_MIN_DISC


def coupling_method(field, n_vehicles: int, coupled: bool, requested: str = "auto") -> str:
    """``per-vehicle``, ``direct`` or ``fmm`` for a run (see the module docstring)."""
    if requested not in METHODS:
        raise ValueError(f"coupling = {requested!r} is not allowed: choose one of {list(METHODS)}")
    on_membrane = hasattr(field, "membrane")
    if not coupled or not on_membrane or n_vehicles <= 1:
        if requested == "fmm" and not on_membrane:
            raise ValueError("coupling = 'fmm' is not allowed: the vehicles do not load this field "
                             "(only the membrane couples them)")
        return "per-vehicle"
    if requested == "fmm":
        if not coupling_mod.fmm_available():
            raise ValueError("coupling = 'fmm' is not allowed: pyfmmlib is not installed "
                             "(pip install pyfmmlib)")
        return "fmm"
    if requested == "direct":
        return "per-vehicle" if n_vehicles <= PER_VEHICLE_MAX else "direct"
    if n_vehicles <= PER_VEHICLE_MAX:
        return "per-vehicle"
    if n_vehicles >= fmm_threshold(field.data):
        if coupling_mod.fmm_available():
            return "fmm"
        warnings.warn(f"{n_vehicles} coupled vehicles without pyfmmlib: using the O(N^2) direct sum",
                      stacklevel=3)
    return "direct"


# ------------------------------------------------------------------- memory

def available_memory() -> int:
    """Bytes of memory available now (MemAvailable, else free physical pages)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return 2**63 - 1


def memory_estimate(n_vehicles: int, n_samples: int, method: str = "fmm") -> dict:
    """Estimated peak memory of a run (bytes), by part.

    ``trajectory``: the integrator's samples (3 floats per vehicle and sample),
    the observed heights, speeds and tilts (3 more) and the trajectory Dataset
    built from them (about 9 more); ``integrator``: stages, dense output and
    event arrays (~50 floats per vehicle); ``coupling``: FMM sources (the
    vehicles and up to two images each; FMMLIB2D needs ~420 bytes per source)
    and the image tables (~30 per vehicle on the paper's annulus).
    """
    n, s = int(n_vehicles), int(n_samples)
    parts = dict(trajectory=8 * 15 * n * s, integrator=8 * 50 * n,
                 coupling=(3 * 420 + 32 * 30) * n if method == "fmm" else 8 * 4 * n,
                 vehicles=2000 * n)
    parts["total"] = sum(parts.values())
    return parts


def _gib(b):
    return f"{b / 2**30:.3g} GiB"


def check_memory(n_vehicles: int, n_samples: int, method: str = "fmm", available=None) -> dict:
    """Raise ValueError, with the estimate, when a run would not fit in memory."""
    est = memory_estimate(n_vehicles, n_samples, method)
    available = available_memory() if available is None else available
    if est["total"] > MEMORY_FRACTION * available:
        raise ValueError(
            f"N = {n_vehicles} vehicles with {n_samples} samples are not allowed: the run would need "
            f"about {_gib(est['total'])} (trajectory {_gib(est['trajectory'])}, integrator "
            f"{_gib(est['integrator'])}, coupling {_gib(est['coupling'])}, vehicle tables "
            f"{_gib(est['vehicles'])}) but {_gib(available)} are available; use fewer vehicles, a "
            "lower sample_rate or a shorter duration")
    return est


# ------------------------------------------------------------ swarm starts

ARRANGEMENTS = ("random", "rings")


@nb.njit(cache=True)
def _random_sequential(count, radius, r_min, r_max, seed, max_tries):
    """Random sequential placement of equal discs in the ring r_min..r_max
    (uniform in area), rejecting overlaps on a grid. Returns (count, 2) or
    fewer rows if the ring filled up."""
    np.random.seed(seed)
    cell = 2.0 * radius
    nside = int(2.0 * r_max / cell) + 1
    head = np.full(nside * nside, -1, np.int64)
    nxt = np.empty(count, np.int64)
    out = np.empty((count, 2))
    placed = 0
    tries = 0
    while placed < count and tries < max_tries:
        tries += 1
        r = math.sqrt(r_min * r_min + (r_max * r_max - r_min * r_min) * np.random.random())
        phi = 2.0 * math.pi * np.random.random()
        x, y = r * math.cos(phi), r * math.sin(phi)
        ix, iy = int((x + r_max) / cell), int((y + r_max) / cell)
        ok = True
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                jx, jy = ix + dx, iy + dy
                if jx < 0 or jy < 0 or jx >= nside or jy >= nside:
                    continue
                k = head[jx * nside + jy]
                while k >= 0 and ok:
                    if (out[k, 0] - x) ** 2 + (out[k, 1] - y) ** 2 < cell * cell:
                        ok = False
                    k = nxt[k]
        if ok:
            out[placed, 0], out[placed, 1] = x, y
            key = ix * nside + iy
            nxt[placed] = head[key]
            head[key] = placed
            placed += 1
    return out[:placed]


def ring_positions(count: int, radius: float, r_min: float, r_max: float) -> np.ndarray:
    """Vehicles on concentric rings between r_min and r_max (m), spaced alike
    along and across the rings, the spacing as large as ``count`` allows."""
    area = math.pi * (r_max**2 - r_min**2)
    spacing = math.sqrt(area / count)
    for _ in range(200):
        rings = np.arange(r_min, r_max + 1e-12, spacing)
        per_ring = np.floor(2 * math.pi * rings / spacing).astype(int)
        if per_ring.sum() >= count:
            break
        spacing *= 0.99
    if spacing < 2 * radius:
        raise ValueError(f"swarm count = {count} is not allowed: {count} vehicles of radius {radius} m "
                         f"do not fit on rings between r = {r_min} and {r_max} m")
    points = []
    left = count
    for k, (r, m) in enumerate(zip(rings, per_ring)):
        m = min(m, left)
        if m <= 0:
            break
        phi = 2 * math.pi * (np.arange(m) + 0.5 * (k % 2)) / max(m, 1)
        points.append(np.column_stack([r * np.cos(phi), r * np.sin(phi)]))
        left -= m
    return np.concatenate(points)[:count]


def swarm_positions(count: int, radius: float, r_min: float, r_max: float,
                    arrangement: str = "random", seed: int = 0) -> np.ndarray:
    """Start positions (count, 2) of a swarm of equal vehicles in the ring
    ``r_min <= r <= r_max`` (centres), without overlaps."""
    if arrangement not in ARRANGEMENTS:
        raise ValueError(f"arrangement = {arrangement!r} is not allowed: choose one of {list(ARRANGEMENTS)}")
    if arrangement == "rings":
        return ring_positions(count, radius, r_min, r_max)
    fraction = count * radius**2 / (r_max**2 - r_min**2)
    if fraction > 0.45:
        raise ValueError(f"swarm count = {count} is not allowed: vehicles of radius {radius} m would "
                         f"cover {fraction:.0%} of the ring {r_min} <= r <= {r_max} m; random placement "
                         "reaches at most about 45%")
    pts = _random_sequential(count, radius, r_min, r_max, seed, 200 * count + 1000)
    if len(pts) < count:
        raise ValueError(f"swarm count = {count} is not allowed: only {len(pts)} vehicles of radius "
                         f"{radius} m could be placed at random without overlap")
    return pts


def circular_speeds(membrane, positions, masses, radii, turning, method: str = "auto") -> np.ndarray:
    """The speed (m/s) at which each vehicle, started tangentially, is on a
    circular orbit of the sheet loaded by all of them: ``v^2 / r = C g dz/dr``
    (paper eq. reformulate2, with the coupled slope). Raises ValueError where
    the slope does not point outwards-up (no circular orbit)."""
    positions = np.asarray(positions, dtype=float).reshape(-1, 2)
    n = len(positions)
    y = np.zeros(3 * n)
    y[0::3], y[1::3] = positions[:, 0], positions[:, 1]
    run = np.zeros(NP * n)
    run[MASS::NP] = np.broadcast_to(masses, (n,))
    run[RADIUS::NP] = np.broadcast_to(radii, (n,))
    grad = np.empty((n, 2))
    sheet = membrane.sheet
    use_fmm = (method == "fmm" or (method == "auto" and n >= fmm_threshold(sheet))) and coupling_mod.fmm_available()
    (coupling_mod.fmm_slopes if use_fmm else coupling_mod.direct_slopes)(0.0, y, run, sheet, grad)
    r = np.hypot(positions[:, 0], positions[:, 1])
    radial = (grad[:, 0] * positions[:, 0] + grad[:, 1] * positions[:, 1]) / np.where(r > 0, r, 1.0)
    bad = np.flatnonzero(~(radial > 0))
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"speed = 'circular' is not allowed: vehicle {k} at r = {r[k]:.4g} m has no "
                         f"circular orbit (radial slope {radial[k]:.3g} <= 0)")
    return np.sqrt(np.asarray(turning, dtype=float) * GRAVITY * r * radial)
