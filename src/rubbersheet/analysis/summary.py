"""The JSON summary of a run (issue: vehicle dynamics; docs/scenario.md)."""

from __future__ import annotations

import math

import numpy as np

from .. import __version__
from .orbits import count_periapsides, precession_per_period


def summarize(run, names, duration: float, output: str = "") -> dict:
    """Per vehicle: outcome, t_end, r_final, r_min, r_max, n_periapsides and
    precession_deg (mean periapsis advance per radial period minus 360,
    positive prograde; None with fewer than two periapsides)."""
    vehicles = []
    for i, name in enumerate(names):
        r = np.hypot(run.states[:, i, 0], run.states[:, i, 1])
        r = r[np.isfinite(r)]
        r_final = math.hypot(*run.final[i, :2])
        extremes = np.concatenate([r, [r_final], run.apsides[i][:, 1]])
        precession = precession_per_period(run.apsides[i])
        vehicles.append(dict(
            name=str(name), outcome=run.outcome[i], t_end=float(run.t_end[i]), r_final=r_final,
            r_min=float(extremes.min()), r_max=float(extremes.max()),
            n_periapsides=count_periapsides(run.apsides[i]),
            precession_deg=None if precession is None else math.degrees(precession)))
    return dict(version=__version__, duration=float(duration), output=str(output), vehicles=vehicles)
