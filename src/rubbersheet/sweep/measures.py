"""The per-run variables of a sweep, from an engine Run.

Per vehicle: outcome, t_end, r_min, r_max, n_periapsides, precession_deg
(as in the run summary, :mod:`rubbersheet.analysis.summary`), the eccentricity
half-life and the engine's step count. Per pair of vehicles (two or more
vehicles): the separation at chosen times, the minimum separation and the
margin (minimum separation minus the two radii); per run: the time of first
contact.

The half-life and the contact measures are computed simply here, from the
apsides and the samples, until the analysis issue's fits exist:
``half_life`` is ln 2 over the decay rate of the apsis eccentricity
``e = |r_k+1 - r_k| / (r_k+1 + r_k)`` of consecutive apsides, fitted as
``log e`` linear in time (least squares); negative when the eccentricity grows
(then its magnitude is the doubling time).
"""

from __future__ import annotations

import math

import numpy as np

from ..analysis.orbits import clean_apsides, final_outcomes, precession_per_period
from ..engine.simulate import OUTCOMES as ENGINE_OUTCOMES

#: Codes of the ``outcome`` variable; ``invalid``: the point's scenario was
#: not allowed (the combination of axis values), nothing was run; ``stopped``:
#: the run ended because another vehicle met an event (docs/scenario.md).
OUTCOMES = (*ENGINE_OUTCOMES, "invalid", "stopped")  # the engine's, then a sweep's own
INVALID = OUTCOMES.index("invalid")

# name: (dtype, per what, units, long name); "vehicle", "pair", "pair-time", "run"
VARIABLES = {
    "outcome": ("i1", "vehicle", "", "how the run ended: " + ", ".join(OUTCOMES)),
    "t_end": ("f8", "vehicle", "s", "time the run ended"),
    "r_min": ("f8", "vehicle", "m", "smallest distance from the centre"),
    "r_max": ("f8", "vehicle", "m", "largest distance from the centre"),
    "n_periapsides": ("i8", "vehicle", "", "number of periapsides"),
    "precession_deg": ("f8", "vehicle", "degree",
                       "mean periapsis advance per radial period minus 360, positive prograde"),
    "half_life": ("f8", "vehicle", "s",
                  "eccentricity half-life (negative: the eccentricity grows, doubling time)"),
    "n_steps": ("i8", "vehicle", "", "accepted integrator steps"),
    "first_contact_time": ("f8", "run", "s", "time of the first contact of two vehicles (NaN: none)"),
    "separation": ("f8", "pair-time", "m", "distance between the pair's centres at separation_time"),
    "min_separation": ("f8", "pair", "m", "smallest distance between the pair's centres"),
    "margin": ("f8", "pair", "m", "smallest distance between the pair's edges "
               "(min_separation minus the two radii; <= 0: they touched)"),
}
PER_VEHICLE = [k for k, v in VARIABLES.items() if v[1] == "vehicle"]
# noisy scenarios (engine.noise): the per-vehicle measures above are means over the trials; these add
ENSEMBLE_VARIABLES = {
    "precession_deg_std": ("f8", "vehicle", "degree", "spread (sample standard deviation) of the precession "
                           "over the trials"),
    "half_life_std": ("f8", "vehicle", "s", "spread of the eccentricity half-life over the trials"),
    "n_precessing": ("i8", "vehicle", "", "trials with a precession (two or more periapsides)"),
    "n_running": ("i8", "vehicle", "", "trials that ran to the end (neither cap, frame nor contact)"),
}
VARIABLES.update(ENSEMBLE_VARIABLES)


def variable_names(n_vehicles: int, n_times: int, ensemble: bool = False) -> list[str]:
    """The variables a sweep of ``n_vehicles`` vehicles stores (``ensemble``:
    a noisy scenario's trials, which add ``ENSEMBLE_VARIABLES``)."""
    names = list(PER_VEHICLE) + (list(ENSEMBLE_VARIABLES) if ensemble else [])
    if n_vehicles >= 2:
        names += ["first_contact_time", "min_separation", "margin"]
        if n_times:
            names.append("separation")
    return names


def trailing_shape(name: str, n_vehicles: int, n_times: int) -> tuple:
    per = VARIABLES[name][1]
    n_pairs = n_vehicles * (n_vehicles - 1) // 2
    return {"vehicle": (n_vehicles,), "run": (), "pair": (n_pairs,), "pair-time": (n_pairs, n_times)}[per]


def empty_results(n_points: int, n_vehicles: int, n_times: int, ensemble: bool = False) -> dict:
    """Arrays for n_points points, filled as for invalid points (NaN, -1)."""
    out = {}
    for name in variable_names(n_vehicles, n_times, ensemble):
        dtype = np.dtype(VARIABLES[name][0])
        fill = INVALID if name == "outcome" else (-1 if dtype.kind == "i" else np.nan)
        out[name] = np.full((n_points, *trailing_shape(name, n_vehicles, n_times)), fill, dtype=dtype)
    return out


def eccentricity_half_life(apsides: np.ndarray, cleaned: bool = False) -> float:
    """Half-life (s) of the apsis eccentricity, from a log-linear least-squares fit
    over consecutive apsides; negative when it grows; NaN with fewer than three
    eccentricities (inf if exactly constant). ``cleaned``: the apsides have
    been through :func:`~rubbersheet.analysis.orbits.clean_apsides` already."""
    a = apsides if cleaned else clean_apsides(apsides)
    if len(a) < 4:
        return math.nan
    t, r = a[:, 0], a[:, 1]
    e = np.abs(np.diff(r)) / (r[1:] + r[:-1])
    tm = 0.5 * (t[1:] + t[:-1])
    keep = e > 0
    if np.count_nonzero(keep) < 3:
        return math.nan
    x, y = tm[keep], np.log(e[keep])
    dx = x - x.mean()
    slope = float(np.sum(dx * (y - y.mean())) / np.sum(dx * dx))
    return math.inf if slope == 0 else -math.log(2.0) / slope


def fill_vehicle(out: dict, row: int, k: int, run, i: int, r0: float, outcomes) -> None:
    """Per-vehicle measures of vehicle ``i`` of ``run`` into ``out[name][row, k]``;
    ``outcomes``: the run's :func:`~rubbersheet.analysis.orbits.final_outcomes`."""
    aps = run.apsides[i]
    kept = clean_apsides(aps)
    r_final = math.hypot(run.final[i, 0], run.final[i, 1])
    extremes = np.concatenate([[r0, r_final], aps[:, 1]])
    precession = precession_per_period(aps)
    out["outcome"][row, k] = OUTCOMES.index(outcomes[i])
    out["t_end"][row, k] = run.t_end[i]
    out["r_min"][row, k] = extremes.min()
    out["r_max"][row, k] = extremes.max()
    out["n_periapsides"][row, k] = np.count_nonzero(kept[:, 3] > 0)   # count_periapsides(aps)
    out["precession_deg"][row, k] = math.nan if precession is None else math.degrees(precession)
    out["half_life"][row, k] = eccentricity_half_life(kept, cleaned=True)
    out["n_steps"][row, k] = run.n_steps[i]


def fill_pairs(out: dict, row: int, times: np.ndarray, sample_rate: float, positions: np.ndarray,
               finals: np.ndarray, t_end: np.ndarray, radii, pairs, separation_times,
               contact_time: float) -> None:
    """Pair measures from the samples of one point.

    ``positions`` (n_samples, N, 2) at ``times`` (every 1/``sample_rate`` s
    from 0), NaN after a vehicle's run ended;
    ``finals`` (N, 2) at ``t_end`` (N,); ``contact_time``: when a terminal
    contact event ended the run (NaN if none), else contact is looked for in
    the samples (first sample with the edges touching).
    """
    first = contact_time
    index = [int(round(t * sample_rate)) for t in separation_times]
    for p, (i, j) in enumerate(pairs):
        d = np.hypot(positions[:, i, 0] - positions[:, j, 0], positions[:, i, 1] - positions[:, j, 1])
        ds = d[np.isfinite(d)]
        if t_end[i] == t_end[j]:
            ds = np.append(ds, math.hypot(*(finals[i] - finals[j])))
        reach = radii[i] + radii[j]
        if ds.size:
            out["min_separation"][row, p] = ds.min()
            out["margin"][row, p] = ds.min() - reach
        if "separation" in out:
            for s, (t, k) in enumerate(zip(separation_times, index)):
                on_grid = k < len(d) and abs(times[k] - t) <= 1e-9 * max(1.0, t)
                out["separation"][row, p, s] = d[k] if on_grid else math.nan
        if math.isnan(contact_time):
            touching = np.flatnonzero(d <= reach)
            if touching.size:
                t_touch = float(times[touching[0]])
                first = t_touch if math.isnan(first) else min(first, t_touch)
    out["first_contact_time"][row] = first


def fill_ensemble(out: dict, row: int, k: int, run, columns, r0: float) -> None:
    """Per-vehicle measures of a noisy point from its trials (the ``columns``
    of ``run``, apsides already cleaned for the noise): the mean over the
    trials where a measure exists, its spread, the trial counts; the outcome
    is the most frequent one (ties: the first in ``OUTCOMES``)."""
    trials = empty_results(len(columns), 1, 0, ensemble=True)
    outcomes = final_outcomes(run.outcome, run.t_end)
    for m, i in enumerate(columns):
        fill_vehicle(trials, m, 0, run, i, r0, outcomes)
    for name in ("t_end", "r_min", "r_max", "n_periapsides", "precession_deg", "half_life"):
        v = trials[name][:, 0].astype(float)
        v = v[np.isfinite(v)]
        mean = v.mean() if v.size else math.nan
        out[name][row, k] = round(mean) if out[name].dtype.kind == "i" and v.size else mean
    for name in ("precession_deg", "half_life"):
        v = trials[name][:, 0]
        v = v[np.isfinite(v)]
        out[f"{name}_std"][row, k] = v.std(ddof=1) if v.size > 1 else math.nan
    codes = trials["outcome"][:, 0]
    out["outcome"][row, k] = int(np.argmax(np.bincount(codes, minlength=len(OUTCOMES))))
    out["n_steps"][row, k] = trials["n_steps"][:, 0].sum()
    out["n_precessing"][row, k] = np.count_nonzero(np.isfinite(trials["precession_deg"][:, 0]))
    out["n_running"][row, k] = np.count_nonzero(codes == OUTCOMES.index("running"))
