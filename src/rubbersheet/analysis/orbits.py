"""Apsides and precession of orbits (paper Fig. precession; S2)."""

from __future__ import annotations

import math

import numpy as np

APSIS_TOLERANCE = 1e-7  # m: apsides closer than this in radius are numerical noise


def clean_apsides(apsides: np.ndarray, tolerance: float = APSIS_TOLERANCE) -> np.ndarray:
    """Drop pairs of neighbouring apsides whose radii differ by less than
    ``tolerance`` (m): on a near-circular orbit dr/dt = 0 is crossed by noise.

    ``apsides`` columns: t, r, phi, kind (+1 periapsis, -1 apoapsis), sense.
    What is left alternates between periapsides and apoapsides.
    """
    kept: list = []
    for row in apsides:
        if kept and kept[-1][3] == row[3]:
            # same kind twice (its partner was dropped): keep the more extreme
            if (row[1] - kept[-1][1]) * row[3] < 0:
                kept[-1] = row
            continue
        if kept and abs(row[1] - kept[-1][1]) < tolerance:
            kept.pop()
            continue
        kept.append(row)
    return np.array(kept).reshape(-1, apsides.shape[1] if apsides.ndim == 2 else 5)


def periapsis_advances(apsides: np.ndarray) -> np.ndarray:
    """Azimuth advance (rad) between consecutive periapsides, in the sense of
    motion, chained through the apoapsis between them (each half-period
    advances by an angle in (0, 2 pi))."""
    apsides = clean_apsides(apsides)
    if len(apsides) < 3:
        return np.zeros(0)
    sense = apsides[:, 4]
    half = np.mod(sense[1:] * np.diff(apsides[:, 2]), 2 * math.pi)
    cumulative = np.concatenate([[0.0], np.cumsum(half)])
    peri = np.flatnonzero(apsides[:, 3] > 0)
    return np.diff(cumulative[peri])


def precession_per_period(apsides: np.ndarray) -> float | None:
    """Mean periapsis advance per radial period minus 2 pi (rad), positive in
    the sense of motion (prograde); None with fewer than two periapsides."""
    advances = periapsis_advances(apsides)
    if advances.size == 0:
        return None
    return float(advances.mean() - 2 * math.pi)


def count_periapsides(apsides: np.ndarray) -> int:
    apsides = clean_apsides(apsides)
    return int(np.sum(apsides[:, 3] > 0)) if len(apsides) else 0


def stoppers(outcomes, t_end) -> list:
    """For each vehicle, ``(j, event)`` when it was still going but its run
    ended because vehicle ``j`` (the first such) met ``event`` (``cap``,
    ``frame`` or ``contact``) at the same instant, as a coupled run ends for
    all; else None.

    Its outcome is then ``stopped`` (docs/scenario.md): it did not reach the
    end. Independent runs end one by one, so a vehicle that ran to the end
    has a later ``t_end`` than one stopped by an event. One pass over the
    vehicles (asking vehicle by vehicle was quadratic: 0.2 s for 1000
    independent runs).
    """
    first = {}  # t_end -> the first vehicle (and event) that ended there
    for j, event in enumerate(outcomes):
        if event != "running":
            first.setdefault(float(t_end[j]), (j, event))
    return [first.get(float(t_end[i])) if event == "running" else None for i, event in enumerate(outcomes)]


def final_outcomes(outcomes, t_end) -> list[str]:
    """The outcome of each vehicle as reported: the engine's, or ``stopped``
    (see :func:`stoppers`)."""
    return ["stopped" if stop else event for event, stop in zip(outcomes, stoppers(outcomes, t_end))]
