"""The JSON summary of a run (issue: vehicle dynamics; docs/scenario.md)."""

from __future__ import annotations

import math

import numpy as np

from .. import __version__
from ..physics.speed import describe as describe_law
from .orbits import count_periapsides, precession_per_period, stoppers


SATURATION_TOLERANCE = 1e-9   # relative: a speed this close to a motor limit is at it


def saturation(run, laws) -> list:
    """Per vehicle, the fraction of output samples whose speed is at a motor
    limit of its law (``laws``: the SpeedLaws of the run). A constant law
    whose v0 is itself a limit (v0 above 0.32 m/s sets the top speed, docs/dynamics.md)
    is not saturated: it is saturated throughout only if the limits clip v0."""
    out = []
    for i, law in enumerate(laws):
        if describe_law(law)["kind"] == "constant":  # v = v0 throughout: clipped only if v0 lies outside
            out.append(0.0 if law.min_speed <= law.nominal_speed <= law.max_speed else 1.0)
            continue
        v = run.observed[:, i, 1]
        v = v[np.isfinite(v)]
        at = (v <= law.min_speed * (1 + SATURATION_TOLERANCE)) | (v >= law.max_speed * (1 - SATURATION_TOLERANCE))
        out.append(float(np.mean(at)) if v.size else 0.0)
    return out


def _speed_entry(law, fraction) -> dict:
    kind = describe_law(law)
    return dict(speed_law=kind["kind"], v0=kind["v0"], min_speed=kind["min_speed"], max_speed=kind["max_speed"],
                saturated=bool(fraction > 0), saturated_fraction=fraction)


def summarize(run, names, duration: float, output: str = "", speeds=None) -> dict:
    """Per vehicle: outcome (``stopped`` when another vehicle's event ended
    the run, with ``stopped_by`` naming that vehicle and event), t_end, r_final, r_min, r_max, n_periapsides and
    precession_deg (mean periapsis advance per radial period minus 360,
    positive prograde; None with fewer than two periapsides). With
    ``speeds`` (the SpeedLaws): speed_law, v0, min_speed, max_speed (the
    motor limits, m/s), saturated and saturated_fraction (of the samples at
    a limit)."""
    vehicles = []
    stops = stoppers(run.outcome, run.t_end)
    for i, name in enumerate(names):
        r = np.hypot(run.states[:, i, 0], run.states[:, i, 1])
        r = r[np.isfinite(r)]
        r_final = math.hypot(*run.final[i, :2])
        extremes = np.concatenate([r, [r_final], run.apsides[i][:, 1]])
        precession = precession_per_period(run.apsides[i])
        stop = stops[i]
        vehicles.append(dict(
            name=str(name), outcome="stopped" if stop else run.outcome[i],
            stopped_by=None if stop is None else dict(vehicle=str(names[stop[0]]), event=stop[1]),
            t_end=float(run.t_end[i]), r_final=r_final,
            r_min=float(extremes.min()), r_max=float(extremes.max()),
            n_periapsides=count_periapsides(run.apsides[i]),
            precession_deg=None if precession is None else math.degrees(precession)))
    if speeds is not None:
        for entry, law, fraction in zip(vehicles, speeds, saturation(run, speeds)):
            entry.update(_speed_entry(law, fraction))
    return dict(version=__version__, duration=float(duration), output=str(output), vehicles=vehicles)
