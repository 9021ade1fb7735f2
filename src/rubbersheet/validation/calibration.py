"""Calibration: the parameters the paper did not measure (or gives
inconsistently), each fitted to its declared training claim, with the
interval over which that claim agrees as its uncertainty
(``rubbersheet calibrate``; docs/validation.md).

Each :class:`Parameter` is fitted alone, in the order of :data:`PARAMETERS`
(later ones see the earlier fits), by a scan over its physical range and a
root search of ``model - paper`` between the scan points. The uncertainty is
the profile of the claim's own rule: the parameter values for which the claim
agrees (``|model - paper| <= tolerance``, the paper's error bar or 25 %),
found the same way. A best value at the edge of the physical range is
refused: the physics of the model cannot reach the claim there.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Callable, Optional

import numpy as np
from scipy.optimize import brentq

from ..physics.vehicle import (PAPER_HEAVY_BATTERY, PAPER_HEAVY_NO_LOAD, PAPER_HEAVY_RATED_VOLTAGE,
                               PAPER_HEAVY_STALL, PAPER_TOP_SPEED, gearmotor_compliance)
from .claims import Claim, load_claims, score, select
from .measures import Context
from .models import Model

SCAN_POINTS = 25
SHIPPED = Path(__file__).with_name("calibration-default.json")
"""``rubbersheet calibrate``'s file for the default model, shipped with the
package (``validate --calibrated``); a test in the slow set fits it again."""
# dv/dF of the heavy car's drive: from a drive that holds its speed under load
# (0: the paper's motor "provides constant speed (adjusted by potentiometer)")
# to the bare gearmotor's torque-speed line with the top speed on the
# battery's 3.7 V, the softest the hardware allows (docs/dynamics.md)
HEAVY_COMPLIANCE_RANGE = (0.0, gearmotor_compliance(PAPER_TOP_SPEED, PAPER_HEAVY_NO_LOAD, PAPER_HEAVY_STALL,
                                                    PAPER_HEAVY_BATTERY / PAPER_HEAVY_RATED_VOLTAGE))


@dataclasses.dataclass(frozen=True)
class Parameter:
    """A parameter the paper does not give, its physical range and its training claim."""

    key: str        # "CAR.FIELD", as Model.parameters
    claim: str      # the training claim's id
    lower: float    # the physical range (SI)
    upper: float
    unit: str
    why: str        # where the range comes from
    points: int = SCAN_POINTS  # of the scan over the range


PARAMETERS = (
    Parameter("paper-heavy.com_offset", "turning-constant-measured", 0.005, 0.02, "m",
              "L_c of the heavy car: 'L_c \\approx 1 cm' (main text); between the axle and the body's centre "
              "(R_v = 5 cm), and at least half the stated value"),
    Parameter("paper-light.com_offset", "light-r0.20", 0.002, 0.012, "m",
              "L_c of the light car, not in the paper: between 2 mm and 12 mm ahead of the axle, inside its "
              "4 cm radius and no further forward than 1.2 times the heavy car's", points=49),
    Parameter("paper-heavy.drive_compliance", "cohesion-time-m21-1.30", HEAVY_COMPLIANCE_RANGE[0],
              HEAVY_COMPLIANCE_RANGE[1], "m/(s N)",
              "dv/dF of the heavy car's drive (docs/dynamics.md, a motor that slows under load): from a drive "
              "that holds its speed (0; the paper: the motor 'provides constant speed') to its bare gearmotor's "
              "torque-speed line with the car's 0.32 m/s top speed on the battery's 3.7 V (the most)", points=25),
)


def _value_of(model: Model, claim: Claim, key: str, x: float) -> Optional[float]:
    row = score(claim, Context(model.with_parameters({key: float(x)})))
    return row["model"]


def _roots(xs, fs, f: Callable[[float], float]) -> list:
    """Roots of f between neighbouring scan points where it changes sign (NaN gaps skipped)."""
    roots = []
    for a, b, fa, fb in zip(xs, xs[1:], fs, fs[1:]):
        if math.isfinite(fa) and math.isfinite(fb) and fa * fb <= 0:
            roots.append(a if fa == 0 else brentq(f, a, b, xtol=1e-9 * max(abs(a), 1e-12)))
    return roots


def fit_parameter(model: Model, parameter: Parameter, claim: Claim, points: Optional[int] = None) -> dict:
    """The value of ``parameter`` that meets ``claim`` (a value claim) best,
    and the interval over which the claim agrees; see the module docstring."""
    cache: dict = {}

    def residual(x):
        if x not in cache:
            v = _value_of(model, claim, parameter.key, x)
            cache[x] = math.nan if v is None else v - claim.paper
        return cache[x]

    xs = list(np.linspace(parameter.lower, parameter.upper, points or parameter.points))
    fs = [residual(x) for x in xs]
    tol = claim.tolerance
    roots = _roots(xs, fs, residual)
    finite = [(abs(f), x) for f, x in zip(fs, xs) if math.isfinite(f)]
    if roots:
        nearest = min(finite)[1] if finite else roots[0]
        best = min(roots, key=lambda r: abs(r - nearest))
    elif finite:
        best = min(finite)[1]
    else:
        best = None
    band = [x for x in xs if math.isfinite(residual(x)) and abs(residual(x)) <= tol]
    # where |model - paper| = tolerance: between scan points, and between each root and its neighbours
    # (a band narrower than the scan's spacing holds no scan point)
    grid = sorted(set(xs) | set(roots))
    edges = _roots(grid, [abs(residual(x)) - tol if math.isfinite(residual(x)) else math.nan for x in grid],
                   lambda x: abs(residual(x)) - tol)
    inside = sorted(band + edges + ([best] if best is not None else []))
    at_edge = best is not None and (best <= parameter.lower + 1e-12 or best >= parameter.upper - 1e-12)
    met = best is not None and math.isfinite(residual(best)) and abs(residual(best)) <= tol
    status = "fitted" if met and not at_edge else "refused"
    reason = "" if status == "fitted" else (
        "no value in the physical range gives a model value" if best is None else
        "the best value lies at the edge of the physical range" if at_edge else
        f"no value in the physical range meets the claim (closest: {residual(best) + claim.paper:.3g} "
        f"{claim.unit} at {best:.4g} {parameter.unit})")
    return dict(key=parameter.key, claim=claim.id, value=best if status == "fitted" else None,
                best=best, interval=[min(inside), max(inside)] if met and inside else None,
                range=[parameter.lower, parameter.upper], unit=parameter.unit, status=status, reason=reason,
                why=parameter.why, scan=[[x, None if not math.isfinite(f) else f + claim.paper]
                                         for x, f in zip(xs, fs)])


def calibrate(model: Model, progress: Optional[Callable[[float], None]] = None,
              parameters=PARAMETERS, points: Optional[int] = None) -> dict:
    """Fit every parameter to its training claim, in order; returns
    ``{"model", "parameters": [fit...], "calibrated": {key: value}}``."""
    claims = {c.id: c for c in select(load_claims(), [p.claim for p in parameters])}
    fits, current = [], model
    for k, p in enumerate(parameters):
        fit = fit_parameter(current, p, claims[p.claim], points)
        fits.append(fit)
        if fit["status"] == "fitted":
            current = current.with_parameters({p.key: fit["value"]})
        if progress is not None:
            progress((k + 1) / len(parameters))
    return dict(model=model.name, parameters=fits,
                calibrated={f["key"]: f["value"] for f in fits if f["status"] == "fitted"})


def read_parameters(path) -> dict:
    """The calibrated parameters ``{key: value}`` of a ``rubbersheet calibrate``
    file, each checked against its physical range."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        values = data["calibrated"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"--parameters {path} is not allowed: not a calibration file of rubbersheet calibrate "
                         f"({exc.__class__.__name__})") from None
    ranges = {p.key: p for p in PARAMETERS}
    for key, value in values.items():
        p = ranges.get(key)
        if p is None:
            raise ValueError(f"--parameters: {key} is not allowed: choose from {', '.join(ranges)}")
        if not (isinstance(value, (int, float)) and p.lower <= value <= p.upper):
            raise ValueError(f"--parameters: {key} = {value!r} is not allowed: must lie in [{p.lower}, {p.upper}] "
                             f"{p.unit} ({p.why})")
    return dict(values)


def calibrated(model: Model, path=SHIPPED) -> Model:
    """``model`` with the parameters of a calibration file (by default the
    one shipped with the package, :data:`SHIPPED`), each checked against its
    physical range; named ``NAME+calibrated``."""
    return model.with_parameters(read_parameters(path), name=f"{model.name}+calibrated")



@dataclasses.dataclass(frozen=True)
class Choice:
    """A model chosen as ``validate`` and ``predict`` choose it: ``model``
    (with the calibration's parameters where one was chosen), ``intervals``
    (its fitted parameters' intervals, :func:`read_intervals`; empty without
    a calibration) and ``flags``, the command-line flags that choose the same
    model (``" --model motor --calibrated"``; ``""`` for the default alone)."""

    model: Model
    intervals: list
    flags: str


def choose(name: str = "default", parameters=None, shipped: bool = False,
           options=("calibrated", "parameters")) -> Choice:
    """The model ``name`` (:data:`rubbersheet.validation.MODELS`) with the
    parameters of a calibration file: ``parameters`` (a file of
    ``rubbersheet calibrate``) or, with ``shipped``, the one shipped with
    the package (:data:`SHIPPED`). ValueError for both at once, naming
    ``options`` (the CLI's ``--calibrated``, ``--parameters``)."""
    from .models import model as named

    if shipped and parameters is not None:
        raise ValueError(f"{options[0]} with {options[1]} {parameters} is not allowed: choose one")
    chosen, path = named(name), SHIPPED if shipped else parameters
    flags = "" if name == "default" else f" --model {name}"
    if path is None:
        return Choice(chosen, [], flags)
    flags += " --calibrated" if shipped else f" --parameters {path}"
    return Choice(calibrated(chosen, path), read_intervals(path), flags)


def read_intervals(path) -> list:
    """The fitted parameters of a ``rubbersheet calibrate`` file, each as a
    :class:`rubbersheet.validation.predictions.Interval` (value and the
    interval where its training claim agrees), checked as :func:`read_parameters`."""
    from .predictions import Interval

    values = read_parameters(path)
    fits = {f.get("key"): f for f in json.loads(Path(path).read_text()).get("parameters", [])}
    intervals = []
    for key, value in values.items():
        bounds = (fits.get(key) or {}).get("interval")
        if not (isinstance(bounds, list) and len(bounds) == 2 and bounds[0] <= value <= bounds[1]):
            raise ValueError(f"--parameters: {key} has interval = {bounds!r}, which is not allowed: need "
                             f"[lower, upper] around its value {value!r}")
        intervals.append(Interval(key, float(value), float(bounds[0]), float(bounds[1])))
    return intervals
