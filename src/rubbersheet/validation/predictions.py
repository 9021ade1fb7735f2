"""What the model predicts that the paper did not measure (``rubbersheet
predict``; docs/validation.md "Predictions").

Each prediction is computed with a model (the calibrated one, from
``rubbersheet calibrate``, where given) and carries its uncertainty: the
spread of the noisy trials where the paper's runs are noisy, and the range
over each calibrated parameter's interval (the values for which its training
claim agrees) where a calibrated parameter enters.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Optional

import numpy as np

from .measures import NOISE_SEED, NOISE_STEP
from .models import Model

HEAVY_SPEED = 0.2                # m/s: the heavy car's speed in the paper's orbits (Fig. precession)
COHESION_RATIOS = (1.0, 1.37, 2.0, 3.0, 4.0)
COHESION_DURATION = 60.0         # s: twice the paper's 30 s, so that later contacts show
COHESION_TRIALS = 8
COHESION_DIFFUSION = 1e-3        # rad^2/s: docs/noise.md's level (the light car's 16 deg spread)
CONTROLLER_GAINS = (0.0, 4.0, 8.0, 16.0, 32.0)
CONTROLLER_DURATION = 60.0
INCLINE_DEG = 5.0                # deg: the incline that settles the drive (docs/dynamics.md, the motor's validation)
PARKED_SHEET = "paper-flat"      # the car parked at its centre, where the sheet is level
INCLINE_ID = f"incline-speed-drop-{INCLINE_DEG:g}deg"


def cohesion_id(m21: float) -> str:
    """The id of the prediction of the time to contact at mass ratio m21."""
    return f"cohesion-time-m21-{m21:.2f}"


@dataclasses.dataclass(frozen=True)
class Interval:
    """A calibrated parameter: its key, its value and the interval where its training claim agrees."""

    key: str
    value: float
    lower: float
    upper: float


def _models(model: Model, interval: Optional[Interval]) -> list[Model]:
    """The model at the calibrated value and at both ends of its interval (the model alone without one)."""
    if interval is None:
        return [model]
    return [model.with_parameters({interval.key: x}) for x in (interval.value, interval.lower, interval.upper)]


def _spread(values) -> tuple:
    """(value, low, high) of the values at the calibrated value and the ends
    of its interval; low and high are None for one value or where one is missing."""
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if len(finite) < len(values) or not finite:
        return (values[0], None, None)
    return (finite[0], None, None) if len(finite) == 1 else (finite[0], min(finite), max(finite))


def heavy_precession_at_rc(model: Model, sheet: str, interval: Optional[Interval] = None) -> dict:
    """The heavy car's precession per radial period (deg) of a near-circular
    orbit at r_c on ``sheet`` (the perturbative value 2 pi / omega - 2 pi,
    omega^2 = 1 + r_c k'(r_c) / k(r_c), paper's spacetime section), at 0.2 m/s,
    with its range over a calibrated parameter's interval (the heavy car's L_c)."""
    from ..spacetime import AxisymmetricSpacetime

    radii, precessions = [], []
    for m in _models(model, interval):
        st = AxisymmetricSpacetime.membrane(m.sheet(sheet), m.car("paper-heavy"), HEAVY_SPEED)
        stable = [o for o in st.circular_orbits() if o.stable]
        radii.append(stable[0].radius if stable else None)
        precessions.append(math.degrees(st.precession_perturbative(stable[0].radius)) if stable else None)
    value, lo, hi = _spread(precessions)
    return dict(id=f"heavy-precession-at-rc-{sheet.removeprefix('paper-')}", unit="deg", value=value,
                low=lo, high=hi, r_c=radii[0],
                quantity=f"heavy car at 0.2 m/s, precession per radial period of a near-circular orbit at r_c, "
                         f"{sheet}",
                command=f"rubbersheet predict --only heavy-precession-at-rc-{sheet.removeprefix('paper-')}")


def cohesion_scenario(model: Model, m21: float, trials: int) -> str:
    """The TOML of Fig. 7's two-car run at mass ratio m21 for ``model``, noisy
    (both cars' heading diffusion ``COHESION_DIFFUSION``), ``trials`` trials,
    each stopping at the first contact (cohesion is not available with noise)."""
    from ..io import presets

    text = model.scenario_text(presets.cohesion_text(m21, True, COHESION_DURATION))
    text = text.replace("heading0 = 90.0\n", f"heading0 = 90.0\n[vehicle.noise]\nheading_diffusion = "
                                               f"{COHESION_DIFFUSION!r}\n")
    text = text.replace("sample_rate = 120.0", "sample_rate = 1.0")
    return text.replace('contact = "cohere"', f'contact = "stop"\ntrials = {trials}\nseed = {NOISE_SEED}\n'
                                              f"noise_step = {NOISE_STEP!r}")


def _contact_times(model: Model, m21: float, trials: int) -> list:
    """Time to contact (s; None without contact) of each noisy trial of
    :func:`cohesion_scenario`."""
    from ..experiments.runner import ensemble_trajectory
    from ..io.scenario import parse

    scenario = parse(cohesion_scenario(model, m21, trials), f"<prediction: m21 = {m21:g}>")
    e, _, _ = ensemble_trajectory(scenario)
    first = [c for c in range(len(e.trial)) if e.vehicle[c] == 0]  # the trailing car of each trial
    return [float(e.run.t_end[c]) if e.run.outcome[c] == "contact" else None for c in first]


def cohesion_time(model: Model, m21: float, trials: int = COHESION_TRIALS) -> dict:
    """Time to contact (s) of two cars at mass ratio m21 (Fig. 7's set-up,
    60 s, heading diffusion 1e-3 rad^2/s on both): the median over the trials
    and the range of the trials that touched."""
    times = _contact_times(model, m21, trials)
    touched = sorted(t for t in times if t is not None)
    return dict(id=cohesion_id(m21), unit="s", m21=m21, trials=trials,
                touched=len(touched), value=float(np.median(touched)) if touched else None,
                low=touched[0] if touched else None, high=touched[-1] if touched else None,
                quantity=f"time to contact of two cars, m21 = {m21:g}, flat sheet, {trials} noisy trials "
                         f"of {COHESION_DURATION:g} s",
                command=f"rubbersheet predict --only {cohesion_id(m21)}")


def _escapes(model: Model, gain: float) -> bool:
    from ..experiments.runner import run_scenario
    from ..io import presets
    from ..io.scenario import parse

    text = model.scenario_text(presets.controller_text(gain, None, CONTROLLER_DURATION))
    run, _, _ = run_scenario(parse(text, f"<prediction: controller A = {gain:g}>"))
    return not run.contacts


def escape_gain(model: Model, interval: Optional[Interval] = None, gains=CONTROLLER_GAINS) -> dict:
    """The smallest controller gain A (of ``gains``) from which on every larger
    gain keeps the controlled car (Fig. 8's set-up, the paper's gamma0 = 15 deg)
    clear of the passive 165 g car for 60 s, with its range over a calibrated
    parameter's interval; None where the largest gain does not (``escapes``:
    whether each gain does, at the calibrated value)."""
    thresholds, escapes = [], None
    for m in _models(model, interval):
        clear = [_escapes(m, g) for g in gains]
        escapes = clear if escapes is None else escapes
        first = next((k for k in range(len(gains)) if all(clear[k:])), None)
        thresholds.append(None if first is None else gains[first])
    value, lo, hi = _spread(thresholds)
    return dict(id="controller-escape-gain", unit="", value=value, low=lo, high=hi, gains=list(gains),
                escapes=escapes,
                quantity="the controller gain A from which on the controlled car avoids contact with a passive "
                         f"165 g car for 60 s (A = {', '.join(f'{g:g}' for g in gains)}; gamma0 = 15 deg)",
                command="rubbersheet predict --only controller-escape-gain")


def incline_speed_drop(model: Model, interval: Optional[Interval] = None) -> dict:
    """The heavy car's speed drop (% of its level speed) climbing a uniform
    incline of :data:`INCLINE_DEG` straight up at its 0.2 m/s setting: the
    engine's motor law, v = v0 - kappa tan(incline)
    (:func:`rubbersheet.physics.speed.loaded_speed`, kappa =
    :attr:`~rubbersheet.physics.vehicle.Vehicle.motor_droop`; docs/dynamics.md
    "A motor that slows under load"), with its range over the drive's
    calibrated interval. Measured, it settles speed-drops-when-close and the
    drive: drive_compliance = drop v0 / (m g tan(incline))."""
    from ..physics.speed import loaded_speed

    uphill = math.tan(math.radians(INCLINE_DEG))
    drops = [100.0 * (1.0 - loaded_speed(HEAVY_SPEED, uphill, m.car("paper-heavy").motor_droop) / HEAVY_SPEED)
             for m in _models(model, interval)]
    value, lo, hi = _spread(drops)
    return dict(id=INCLINE_ID, unit="%", value=value, low=lo, high=hi,
                quantity=f"the heavy car's speed drop climbing a uniform {INCLINE_DEG:g} deg incline at its "
                         f"{HEAVY_SPEED:g} m/s setting, against the level (settles speed-drops-when-close and the "
                         "drive's calibration)",
                command=f"rubbersheet predict --only {INCLINE_ID}")


def parked_imu_tilt(model: Model, interval: Optional[Interval] = None) -> dict:
    """The tilt (deg) the heavy car's IMU reads parked at the centre of the
    flat sheet (:data:`PARKED_SHEET`), where the sheet under it is level
    (:func:`rubbersheet.validation.measures.imu_tilt`): with the model's
    rigid chassis the level pitch of its unequally loaded contacts
    (docs/dynamics.md, "The level pitch"; its centre of mass's height and
    contact patches are derived from the hardware, not measured), without
    one the sheet's tilt, 0. The range is over the heavy car's calibrated
    L_c, which sets the caster's load. Measured, it settles typical-tilt and
    the controller's claims: what the IMU reads before the car moves."""
    from .measures import imu_tilt

    tilts = [math.degrees(imu_tilt(m, PARKED_SHEET, "paper-heavy", (0.0, 0.0), 0.0)[0])
             for m in _models(model, interval)]
    value, lo, hi = _spread(tilts)
    return dict(id="parked-imu-tilt", unit="deg", value=value, low=lo, high=hi,
                quantity=f"the tilt the heavy car's IMU reads parked at the centre of the flat sheet "
                         f"({PARKED_SHEET}; settles typical-tilt and the controller's claims)",
                command="rubbersheet predict --only parked-imu-tilt")


def describe(row: dict) -> tuple:
    """``(value, range)``: a prediction's value and its uncertainty as the
    CLI's table and the report show them."""
    unit = f" {row['unit']}" if row["unit"] else ""
    value = "none" if row["value"] is None else f"{row['value']:.3g}{unit}"
    if row["value"] is None and "gains" in row:
        value = "none of A " + ", ".join(f"{g:g}" for g in row["gains"])
    same = row["low"] is None or f"{row['low']:.4g}" == f"{row['high']:.4g}"
    spread = "" if same else f"{row['low']:.4g} to {row['high']:.4g}{unit}"
    if "touched" in row:
        spread += f" ({row['touched']} of {row['trials']} trials touch)"
    return value, spread


PREDICTIONS: dict[str, Callable] = {
    "heavy-precession-at-rc-D9.6": lambda m, i: heavy_precession_at_rc(m, "paper-D9.6", i),
    "heavy-precession-at-rc-D5.3": lambda m, i: heavy_precession_at_rc(m, "paper-D5.3", i),
    **{cohesion_id(r): (lambda r: lambda m, i: cohesion_time(m, r))(r) for r in COHESION_RATIOS},
    "controller-escape-gain": escape_gain,
    INCLINE_ID: incline_speed_drop,
    "parked-imu-tilt": parked_imu_tilt,
}
NOISY = tuple(cohesion_id(r) for r in COHESION_RATIOS)
"""The predictions from noisy ensembles (about half of the time of all)."""

HEAVY_LEVER_ARM = "paper-heavy.com_offset"
HEAVY_DRIVE = "paper-heavy.drive_compliance"
VARIES = {"heavy-precession-at-rc-D9.6": HEAVY_LEVER_ARM, "heavy-precession-at-rc-D5.3": HEAVY_LEVER_ARM,
          "controller-escape-gain": HEAVY_DRIVE, INCLINE_ID: HEAVY_DRIVE,
          "parked-imu-tilt": HEAVY_LEVER_ARM}
"""The calibrated parameter whose interval each prediction carries: the one
it depends on most (a circular orbit's precession does not feel the drive,
theta = 90 deg; the controller's escape is decided by how the cars' drives
slow on each other's dents; the incline's drop is the drive's; a parked
car's pitch follows its caster's load, L_c). The cohesion times carry the
noisy trials' spread."""


def predict(model: Model, intervals=(), only=None,
            progress: Optional[Callable[[float], None]] = None, flags: str = "") -> list[dict]:
    """Every prediction (or those named in ``only``) with ``model``; each a
    dict with ``id``, ``quantity``, ``value``, ``low``, ``high``, ``unit``,
    ``command`` (ending in ``flags``, those that choose the model:
    :attr:`rubbersheet.validation.calibration.Choice.flags`) and ``varies``
    (the key of the calibrated parameter whose interval gives low and high,
    :data:`VARIES`, where ``intervals`` holds it; None otherwise)."""
    by_key = {i.key: i for i in intervals}
    names = list(PREDICTIONS) if only is None else list(only)
    for name in names:
        if name not in PREDICTIONS:
            import difflib

            near = difflib.get_close_matches(name, PREDICTIONS, n=1)
            raise ValueError(f"prediction = {name!r} is not allowed: choose from {', '.join(PREDICTIONS)}"
                             + (f" (did you mean {near[0]!r}?)" if near else ""))
    rows = []
    for k, name in enumerate(names):
        interval = by_key.get(VARIES.get(name))
        row = PREDICTIONS[name](model, interval)
        rows.append({**row, "command": row["command"] + flags, "varies": None if interval is None else interval.key})
        if progress is not None:
            progress((k + 1) / len(names))
    return rows
