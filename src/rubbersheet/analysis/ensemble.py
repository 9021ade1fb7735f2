"""Ensemble statistics over trials (issue 15; the paper's "+22 +- 16 deg over five trials").

A noisy scenario's trials are stored as one "vehicle" per (trial, vehicle),
named ``NAME.tK`` (trial K of vehicle NAME; :func:`trial_name`). Recordings of
repeated trials are grouped by their vehicle (rigid body) name. For each group
:func:`ensemble_statistics` gives, for every measure, the mean and the spread
(sample standard deviation, ddof = 1) over the trials where it exists, the
standard error of the mean and their number, as the paper reports them.
"""

from __future__ import annotations

import math
import re
from typing import Iterable, Optional, Sequence

import numpy as np

from .apsides import fit_orbit
from .orbits import clean_apsides, periapsis_advances
from .summary import summarize

TRIAL_SUFFIX = re.compile(r"\.t(\d+)$")
MEASURES = ("precession_deg", "r_c", "half_life_rev")
# apsides of a noisy path closer in radius than this are the noise crossing dr/dt = 0
NOISY_APSIS_TOLERANCE = 1e-4  # m


def trial_name(name: str, trial: int) -> str:
    """The name of trial ``trial`` of vehicle ``name`` (``NAME.tK``)."""
    return f"{name}.t{int(trial)}"


def template_of(name: str) -> str:
    """The vehicle a trial belongs to: ``NAME`` for ``NAME.tK``, else the name itself."""
    return TRIAL_SUFFIX.sub("", str(name))


def mean_spread(values: Iterable) -> dict:
    """``mean``, ``spread`` (sample standard deviation over the values, ddof
    1; None with fewer than two), ``se`` (the standard error of the mean,
    spread / sqrt(n)) and ``n`` of the finite values."""
    v = np.array([x for x in values if x is not None and math.isfinite(x)], float)
    spread = float(v.std(ddof=1)) if v.size > 1 else None
    return dict(mean=float(v.mean()) if v.size else None, spread=spread,
                se=None if spread is None else spread / math.sqrt(v.size), n=int(v.size))


def ensemble_statistics(rows: Sequence[dict], name_key: str = "name", measures=MEASURES,
                        trial_key: Optional[str] = None) -> list[dict]:
    """Per vehicle template (:func:`template_of` of ``row[name_key]``), in
    first-seen order: ``trials``, ``outcomes`` (counts) and
    ``mean``/``spread``/``se``/``n`` of every measure over the trials.

    Each row is a trial; with ``trial_key`` the rows that share its value
    are pieces of one trial (the segments of one recording split by a long
    gap): they count once, ``segments`` counts them, and the trial's measure
    is the mean of its pieces' values."""
    groups: dict = {}
    for row in rows:
        groups.setdefault(template_of(row[name_key]), []).append(row)
    out = []
    for template, members in groups.items():
        trials: dict = {}
        for m in members:
            trials.setdefault(m[trial_key] if trial_key else len(trials), []).append(m)
        outcomes: dict = {}
        for pieces in trials.values():
            outcome = pieces[-1].get("outcome", "")  # how the trial ended
            outcomes[outcome] = outcomes.get(outcome, 0) + 1
        stats = {key: mean_spread(_mean_of(p.get(key) for p in pieces) for pieces in trials.values())
                 for key in measures}
        out.append(dict(vehicle=template, trials=len(trials), segments=len(members), outcomes=outcomes, **stats))
    return out


def _mean_of(values) -> Optional[float]:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(np.mean(v)) if v else None


def orbit_measures(t: np.ndarray, x: np.ndarray, y: np.ndarray, apsides: np.ndarray,
                   tolerance: float = NOISY_APSIS_TOLERANCE) -> dict:
    """Precession (mean periapsis advance minus 360 deg), and the paper's orbit
    fit's r_c (m) and half-life (revolutions) of one simulated trial.

    ``apsides`` as the engine logs them; pairs closer in radius than
    ``tolerance`` (m) are dropped first. The fit needs a revolution of data
    (else r_c and the half-life are None).
    """
    ok = np.isfinite(x) & np.isfinite(y)
    advances = periapsis_advances(clean_apsides(apsides, tolerance))
    precession = math.degrees(advances.mean() - 2 * math.pi) if advances.size else None
    r_c = half_life = None
    phi = np.unwrap(np.arctan2(y[ok], x[ok]))
    if phi.size:
        phi = (phi - phi[0]) * (1.0 if phi[-1] >= phi[0] else -1.0)
        try:
            fit = fit_orbit(phi, np.hypot(x[ok], y[ok]),
                            2 * math.pi / advances.mean() if advances.size else None)
            r_c, half_life = fit.r_c, fit.half_life_rev
        except (ValueError, np.linalg.LinAlgError):
            pass
    finite = lambda v: None if v is None or not math.isfinite(v) else float(v)
    return dict(precession_deg=finite(precession), r_c=finite(r_c), half_life_rev=finite(half_life))


def summarize_ensemble(run, names, duration: float, trial, output: str = "") -> dict:
    """The JSON summary (:func:`rubbersheet.analysis.summary.summarize`) of
    an ensemble run (one column per trial and vehicle, named by
    :func:`trial_name`), its apsides cleaned at ``NOISY_APSIS_TOLERANCE``;
    each row adds ``trial``, ``r_c`` and ``half_life_rev``
    (:func:`orbit_measures`), and ``ensemble`` holds
    :func:`ensemble_statistics` per vehicle."""
    run.apsides = [clean_apsides(a, NOISY_APSIS_TOLERANCE) for a in run.apsides]
    summary = summarize(run, names, duration, output)
    for i, row in enumerate(summary["vehicles"]):
        m = orbit_measures(run.times, run.states[:, i, 0], run.states[:, i, 1], run.apsides[i])
        row.update(trial=int(trial[i]), r_c=m["r_c"], half_life_rev=m["half_life_rev"])
    summary["ensemble"] = ensemble_statistics(summary["vehicles"])
    return summary
