"""The quantities the paper's claims compare (claims.toml names them by
``measure``), each computed with a :class:`~rubbersheet.validation.models.Model`.

Every measure is ``measure(ctx, **args) -> Value``: SI inside, degrees in the
values of the claims that quote degrees. Runs that several claims share are
computed once per :class:`Context`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

import numpy as np

from ..physics import chassis
from .models import Model

MEASURES: dict[str, Callable] = {}

DURATION = 120.0          # s: the paper's recordings are 2 minutes
NOISE_SEED = 2020
LIGHT_HEADING_DIFFUSION = 1e-3   # rad^2/s: docs/noise.md (the report's light-car ensemble)
NOISE_STEP = 2e-3         # s: the stochastic scheme's step
COHESION_DURATION = 30.0  # s: the paper's two-car runs (Fig. merge)
CONTROLLER_DURATION = 60.0


@dataclasses.dataclass(frozen=True)
class Value:
    """A measure's result: ``value`` (float, str or None when the model
    cannot give one) and ``text``, how the scorecard shows it."""

    value: Any
    text: str


@dataclasses.dataclass
class Context:
    """The model, and the runs its measures share."""

    model: Model
    cache: dict = dataclasses.field(default_factory=dict)

    def cached(self, fn, *args):
        key = (fn.__name__, args)
        if key not in self.cache:
            self.cache[key] = fn(self, *args)
        return self.cache[key]


def measure(fn):
    MEASURES[fn.__name__] = fn
    return fn


def _number(value, unit: str, digits: int = 3) -> Value:
    if value is None or not math.isfinite(value):
        return Value(None, "none")
    return Value(float(value), f"{value:.{digits}g} {unit}".strip())


def _yes_no(flag: bool, detail: str = "") -> Value:
    word = "yes" if flag else "no"
    return Value(word, f"{word} ({detail})" if detail else word)


# -- the heavy and light car alone on a capped sheet ----------------------------------------------

def _spacetime(ctx, sheet, car, speed):
    from ..spacetime import AxisymmetricSpacetime

    return AxisymmetricSpacetime.membrane(ctx.model.sheet(sheet), ctx.model.car(car), speed)


def _circular(ctx, sheet, car, speed):
    """The innermost stable circular orbit (spacetime.CircularOrbit) or None."""
    orbits = [o for o in ctx.cached(_spacetime, sheet, car, speed).circular_orbits() if o.stable]
    return orbits[0] if orbits else None


def _engine(ctx, sheet, vehicle, starts, speed, noise=None, **options):
    """The run of ``vehicle`` (an ensemble with ``noise``) from each polar
    start ((r0 m, heading0 rad), ...) at constant ``speed`` (m/s) on the
    model's ``sheet``, through the engine's front door (engine.spec.run);
    ``options``: RunOptions."""
    from ..engine.spec import polar_runs, run
    from ..physics import speed as speed_laws

    return run(polar_runs(ctx.model.sheet(sheet), vehicle, speed_laws.constant(speed),
                          [(r0, 0.0, heading0) for r0, heading0 in starts], noise, **options))


def _batch(ctx, sheet, car, speed, starts, duration=DURATION, lateral_offset=None):
    """A batch of lone runs from ``starts`` ((r0 m, heading0 deg), ...), no samples."""
    fields = {} if lateral_offset is None else {"lateral_offset": lateral_offset}
    return _engine(ctx, sheet, ctx.model.car(car, **fields), [(r0, math.radians(h)) for r0, h in starts], speed,
                   duration=duration, sample_rate=0.0, coupled=False)


def _precessions(ctx, sheet, car, speed, starts) -> np.ndarray:
    """Precession per radial period (deg, > 0 prograde; NaN without two periapsides) of each start."""
    from ..analysis.orbits import precession_per_period

    batch = ctx.cached(_batch, sheet, car, speed, tuple(starts))
    values = [precession_per_period(a) for a in batch.apsides]
    return np.array([math.degrees(p) if p is not None else math.nan for p in values])


@measure
def circular_radius(ctx, sheet, car, speed):
    orbit = _circular(ctx, sheet, car, speed)
    return _number(None if orbit is None else orbit.radius, "m")


@measure
def precession_magnitude(ctx, sheet, car, speed, r0, heading0_deg):
    prec = _precessions(ctx, sheet, car, speed, [(r0, heading0_deg)])[0]
    return _number(abs(prec), "deg", 2)


@measure
def signed_precession(ctx, sheet, car, speed, r0, heading0_deg):
    prec = _precessions(ctx, sheet, car, speed, [(r0, heading0_deg)])[0]
    value = _number(prec, "deg", 2)
    return value if value.value is None else Value(value.value, f"{prec:+.0f} deg")


@measure
def precession_sense(ctx, sheet, car, speed, r0, heading0_deg):
    prec = _precessions(ctx, sheet, car, speed, [(r0, heading0_deg)])[0]
    if not math.isfinite(prec):
        return Value(None, "no precessing orbit")
    sense = "retrograde" if prec < 0 else "prograde"
    return Value(sense, f"{sense} ({prec:+.0f} deg)")


@measure
def outcome(ctx, sheet, car, speed, r0, heading0_deg):
    batch = ctx.cached(_batch, sheet, car, speed, ((r0, heading0_deg),))
    result = batch.outcome[0]
    word = "bound" if result == "running" else result
    return Value(word, f"{word} (after {batch.t_end[0]:.0f} s)" if word != "bound" else "bound for 120 s")


def _fraction(precessions, sign):
    finite = precessions[np.isfinite(precessions)]
    if finite.size == 0:
        return Value(None, "no precessing orbit")
    share = float(np.mean(np.sign(finite) == sign))
    return Value(share, f"{share:.2f} of {finite.size} precessing orbits")


@measure
def retrograde_fraction(ctx, sheet, car, speed):
    starts = [(r0, h) for r0 in np.linspace(0.3, 1.0, 8) for h in (60.0, 75.0, 90.0, 105.0, 120.0)]
    return _fraction(_precessions(ctx, sheet, car, speed, starts), -1)


@measure
def prograde_fraction_light(ctx, sheet, car, speed):
    starts = [(r0, -h) for r0 in np.linspace(0.2, 0.8, 7) for h in (70.0, 90.0, 110.0)]
    return _fraction(_precessions(ctx, sheet, car, speed, starts), 1)


@measure
def minimum_precession_radius(ctx, sheet, car, speed):
    r0s = np.round(np.linspace(0.3, 1.0, 36), 6)
    prec = np.abs(_precessions(ctx, sheet, car, speed, [(r0, 90.0) for r0 in r0s]))
    if not np.isfinite(prec).any():
        return Value(None, "no precessing orbit")
    k = int(np.nanargmin(prec))
    return Value(float(r0s[k]), f"{r0s[k]:.2f} m ({prec[k]:.0f} deg there)")


@measure
def turning_constant(ctx, car):
    return _number(ctx.model.car(car).turning, "", 3)


@measure
def imbalance(ctx, car, lateral_offset):
    return _number(ctx.model.car(car, lateral_offset=lateral_offset).bias, "", 3)


@measure
def bias_acceleration(ctx, car, lateral_offset, tilt_deg):
    from ..physics.vehicle import GRAVITY

    eps = ctx.model.car(car, lateral_offset=lateral_offset).bias
    return _number(GRAVITY * math.sin(math.radians(tilt_deg)) * eps, "m/s^2", 3)


def _decay(ctx, sheet, car, speed, lateral_offset):
    """Decay rate (per radian of azimuth) of the radial oscillation's envelope
    of a counter-clockwise orbit started 2 cm outside r_c (paper S2, eq. analApprx)."""
    from ..analysis.orbits import clean_apsides

    orbit = _circular(ctx, sheet, car, speed)
    if orbit is None:
        return None
    vehicle = ctx.model.car(car, lateral_offset=lateral_offset)
    run = _engine(ctx, sheet, vehicle, [(orbit.radius + 0.02, math.pi / 2)], speed, duration=300.0,
                  sample_rate=20.0)
    aps = clean_apsides(run.apsides[0])
    if len(aps) < 4:
        return None
    phi = np.interp(aps[:, 0], run.times, np.unwrap(np.arctan2(run.states[:, 0, 1], run.states[:, 0, 0])))
    amplitude = np.abs(np.diff(aps[:, 1])) / 2
    return -float(np.polyfit((phi[1:] + phi[:-1]) / 2, np.log(amplitude), 1)[0])


@measure
def eccentricity_half_life(ctx, sheet, car, speed, lateral_offset):
    rate = ctx.cached(_decay, sheet, car, speed, lateral_offset)
    if rate is None or rate <= 0:
        return Value(None, "the oscillation does not decay" if rate is not None else "no orbit")
    return _number(math.log(2) / rate / (2 * math.pi), "revolutions", 3)


@measure
def eccentricity_trend(ctx, sheet, car, speed, lateral_offset):
    rate = ctx.cached(_decay, sheet, car, speed, lateral_offset)
    if rate is None:
        return Value(None, "no orbit")
    word = "decays" if rate > 0 else "grows"
    return Value(word, f"{word} ({rate:+.4f} per radian)")


def imu_tilt(model: Model, sheet: str, car: str, position, heading: float):
    """``(tilt, pose)``: the tilt (rad) the car's IMU reads standing at
    ``position`` (m) with ``heading`` (rad) on the model's ``sheet``, and its
    rigid body's pose (:class:`rubbersheet.physics.chassis.BodyPose`) where
    the model has a chassis, else None: then the tilt is the sheet's under
    the car's centre, its own dent counted once (the tilt model)."""
    vehicle, membrane = model.car(car), model.sheet(sheet)
    if model.chassis:
        pose = chassis.body_pose(membrane, vehicle, chassis.paper_chassis(car, membrane), position, heading)
        return pose.tilt, pose
    _, grad = membrane.lone_vehicle_heights([list(position)], vehicle.mass, vehicle.radius)
    return math.atan(math.hypot(*grad[0])), None


@measure
def tilt_on_circular_orbit(ctx, sheet, car, speed):
    orbit = _circular(ctx, sheet, car, speed)
    if orbit is None:
        return Value(None, "no circular orbit")
    tilt, pose = imu_tilt(ctx.model, sheet, car, (orbit.radius, 0.0), math.pi / 2)
    tilt = math.degrees(tilt)
    body = "" if pose is None else (f" (body: pitch {math.degrees(pose.pitch):.1f}, roll "
                                    f"{math.degrees(pose.roll):.1f} deg)")
    return Value(tilt, f"{tilt:.1f} deg{body} at r_c = {orbit.radius:.3f} m")


@measure
def sin_theta_departure(ctx, sheet, car, speed, r):
    """a / sin(theta) over headings from the engine's own turning rate at the
    start (a = v dpsi/dt), for a balanced car (paper Fig. vehicleMech b)."""
    headings = np.radians(np.linspace(30.0, 150.0, 7))
    vehicle = ctx.model.car(car, lateral_offset=0.0)
    step = 1e-3
    run = _engine(ctx, sheet, vehicle, [(r, h) for h in headings], speed, duration=step, sample_rate=1 / step,
                  coupled=False)
    turn = (run.final[:, 2] - headings) / step
    accel = np.abs(turn) * run.observed[0, :, 1]
    k = accel / np.sin(headings)
    departure = float(np.max(np.abs(k / k.mean() - 1)))
    return Value(departure, f"{departure:.1e} (k = {k.mean():.3f} m/s^2)")


@measure
def spatial_geodesic_turning_ratio(ctx, sheet, car, speed, r0, duration):
    st = ctx.cached(_spacetime, sheet, car, speed)
    times = np.linspace(0.0, duration, 201)

    def turning(r, phi):
        ok = np.isfinite(r)
        x, y = r[ok] * np.cos(phi[ok]), r[ok] * np.sin(phi[ok])
        direction = np.unwrap(np.arctan2(np.diff(y), np.diff(x)))
        return abs(direction[-1] - direction[0])

    spatial = st.spatial_geodesic(r0, 0.0, math.pi / 2, duration, sample_times=times)
    active = st.vehicle_geodesic(r0, 0.0, math.pi / 2, duration, sample_times=times)
    ratio = turning(*spatial.coordinates[:, 1:3].T) / turning(*active.coordinates[:, 1:3].T)
    return Value(ratio, f"{ratio:.3f}")


@measure
def turning_slope_sign(ctx, sheet, car, speed):
    orbit = _circular(ctx, sheet, car, speed)
    if orbit is None:
        return Value(None, "no circular orbit")
    law = ctx.cached(_spacetime, sheet, car, speed).turning
    h = 1e-5
    slope = float(law(orbit.radius + h) - law(orbit.radius - h)) / (2 * h)
    sign = "positive" if slope > 0 else "negative"
    return Value(sign, f"{sign} (k' = {slope:+.3f} m/s^2 per m at r_c = {orbit.radius:.3f} m)")


@measure
def spacetime_precession(ctx, sheet, car, speed, r0, heading0_deg):
    prec = ctx.cached(_spacetime, sheet, car, speed).precession_quadrature(r0, math.radians(heading0_deg))
    if prec is None:
        return Value(None, "no bound orbit")
    return Value(math.degrees(prec), f"{math.degrees(prec):+.0f} deg")


@measure
def ell_maximum_offset(ctx, sheet, car, speed):
    from scipy.optimize import minimize_scalar

    st = ctx.cached(_spacetime, sheet, car, speed)
    orbit = _circular(ctx, sheet, car, speed)
    if orbit is None:
        return Value(None, "no circular orbit")
    lo, hi = orbit.radius - 0.2, orbit.radius + 0.2
    best = minimize_scalar(lambda r: -st.ell(r, math.pi / 2), bounds=(lo, hi), method="bounded",
                           options=dict(xatol=1e-7))
    offset = abs(best.x - orbit.radius)
    return Value(offset, f"{offset:.1e} m (largest ell at {best.x:.4f} m, r_c = {orbit.radius:.4f} m)")


@measure
def flatter_when_faster(ctx, sheet, car, r):
    logs = [abs(math.log(float(st.lapse_squared(r)) / float(st.conformal_factor_squared(r))))
            for st in (ctx.cached(_spacetime, sheet, car, v) for v in (0.15, 0.3))]
    return _yes_no(logs[1] < logs[0], f"|log alpha^2/Phi^2| {logs[0]:.3g} at 0.15 m/s, {logs[1]:.3g} at 0.3 m/s")


@measure
def fem_relative_error(ctx, sheet):
    from ..physics import fem

    m = ctx.model.sheet(sheet)
    errors = []
    for y in (-0.6, 0.0, 0.6):
        p = np.array([[0.2, y], [-0.5, 0.3]])
        sol = fem.solve(m, p, [0.165, 0.165], [0.05, 0.05], mesh_size=0.1)
        exact = m.vehicle_heights(p, [0.165, 0.165], [0.05, 0.05])
        errors.append(float(np.max(np.abs(sol.vehicle_heights - exact) / np.abs(exact))))
    worst = max(errors)
    return Value(worst, f"{worst:.1e} (P2, h = 0.1 m)")


# -- light car ensembles --------------------------------------------------------------------------

def _trials(ctx, sheet, car, speed, r0, heading0_deg, trials):
    """Precession (deg) of each noisy trial, None where it has fewer than two periapsides."""
    from ..analysis.ensemble import NOISY_APSIS_TOLERANCE, orbit_measures
    from ..engine.noise import Noise

    e = _engine(ctx, sheet, ctx.model.car(car), [(r0, math.radians(heading0_deg))], speed,
                Noise(LIGHT_HEADING_DIFFUSION), duration=DURATION, trials=trials, seed=NOISE_SEED,
                noise_step=NOISE_STEP, sample_rate=10.0)
    return [orbit_measures(e.run.times, e.run.states[:, i, 0], e.run.states[:, i, 1], e.run.apsides[i],
                           NOISY_APSIS_TOLERANCE)["precession_deg"] for i in range(trials)]


def _light_trials(ctx, sheet, car, speed, r0, trials):
    return ctx.cached(_trials, sheet, car, speed, r0, -90.0, trials)


@measure
def light_trials_precession(ctx, sheet, car, speed, r0, trials):
    from ..analysis.ensemble import mean_spread

    stats = mean_spread(_light_trials(ctx, sheet, car, speed, r0, trials))
    if stats["mean"] is None:
        return Value(None, f"no trial precesses (of {trials})")
    spread = f" +- {stats['spread']:.0f} (spread)" if stats["spread"] is not None else ""
    return Value(stats["mean"], f"{stats['mean']:+.0f}{spread} deg over {stats['n']} of {trials} trials")


@measure
def light_trials_bound_fraction(ctx, sheet, car, speed, r0, trials):
    values = _light_trials(ctx, sheet, car, speed, r0, trials)
    share = sum(v is not None for v in values) / trials
    return Value(share, f"{share:.2f} ({sum(v is not None for v in values)} of {trials} trials)")


@measure
def variability_ratio(ctx, trials):
    from ..analysis.ensemble import mean_spread

    light = mean_spread(ctx.cached(_trials, "paper-D17", "paper-light", 0.11, 0.69, -90.0, trials))
    heavy = mean_spread(ctx.cached(_trials, "paper-D13.9", "paper-heavy", 0.2, 0.8, 90.0, trials))
    if not light["spread"] or not heavy["spread"]:
        return Value(None, "fewer than two precessing trials")
    ratio = light["spread"] / heavy["spread"]
    return Value(ratio, f"{ratio:.2f} (spreads {light['spread']:.1f} / {heavy['spread']:.1f} deg)")


# -- the two-car experiments ----------------------------------------------------------------------

def _scenario_run(ctx, text, label):
    from ..experiments.runner import run_scenario
    from ..io.scenario import parse

    return run_scenario(parse(ctx.model.scenario_text(text), label))


def _cohesion(ctx, m21, coupled=True):
    """cohesion_measures of the two-car run, with the largest relative speed drop before contact."""
    from ..experiments.two_vehicle import cohesion_measures
    from ..io import presets

    run, ds, _ = _scenario_run(ctx, presets.cohesion_text(m21, coupled, COHESION_DURATION),
                               f"<validation: cohesion m21 = {m21:g}>")
    m = cohesion_measures(run, ds, COHESION_DURATION)
    speed = ds.speed.values
    before = ds.time.values < (m["time_to_contact"] if m["time_to_contact"] is not None else np.inf)
    m["speed_drop"] = float(np.nanmax(1 - speed[before] / speed[0]))
    return m


def _contact_time(ctx, m21):
    t = ctx.cached(_cohesion, m21)["time_to_contact"]
    return None if t is None or t > COHESION_DURATION else t


@measure
def cohesion_touches(ctx, m21):
    t = _contact_time(ctx, m21)
    return _yes_no(t is not None, "no contact within 30 s" if t is None else f"contact at {t:.1f} s")


@measure
def cohesion_contact_time(ctx, m21):
    t = _contact_time(ctx, m21)
    if t is None:
        sep = ctx.cached(_cohesion, m21)["separation_at"]
        return Value(None, f"no contact within 30 s ({sep:.3f} m apart at 30 s)")
    return Value(t, f"{t:.1f} s")


@measure
def cohesion_sooner(ctx, lighter, heavier):
    a, b = (_contact_time(ctx, m) for m in (lighter, heavier))
    inf = lambda t: math.inf if t is None else t
    text = ", ".join(f"m21 {m:g}: " + ("none" if t is None else f"{t:.1f} s") for m, t in ((lighter, a),
                                                                                          (heavier, b)))
    return _yes_no(inf(b) < inf(a), text)


@measure
def uncoupled_separation_ratio(ctx, m21):
    m = ctx.cached(_cohesion, m21, False)
    ratio = m["separation_at"] / float(m["separation"][0])
    return Value(ratio, f"{ratio:.2f}")


@measure
def separation_falls(ctx, ratios):
    """Whether the separation at 30 s never rises with m21 and ends lower
    than it starts: a pair that has touched stays at contact (claims.toml,
    separation-falls-with-m21), as controller_margin_grows reads a margin."""
    seps = [ctx.cached(_cohesion, float(m))["separation_at"] for m in ratios]
    falls = all(b <= a + 1e-9 for a, b in zip(seps, seps[1:])) and seps[-1] < seps[0]
    return _yes_no(falls, ", ".join(f"{s:.3f}" for s in seps) + " m")


@measure
def cohesion_speed_drop(ctx, m21):
    drop = ctx.cached(_cohesion, m21)["speed_drop"]
    return Value(drop, f"{100 * drop:.1f} %")


def _controller(ctx, gain):
    from ..experiments.two_vehicle import controller_measures
    from ..io import presets

    run, ds, _ = _scenario_run(ctx, presets.controller_text(gain, None, CONTROLLER_DURATION),
                               f"<validation: controller A = {gain:g}>")
    return controller_measures(run, ds)


@measure
def controller_touches(ctx, gain):
    m = ctx.cached(_controller, float(gain))
    return _yes_no(m["touched"], f"contact at {m['time_to_contact']:.1f} s" if m["touched"] else
                   f"margin {m['margin']:.3f} m")


@measure
def controller_margin_grows(ctx, gains):
    margins = [ctx.cached(_controller, float(g))["margin"] for g in gains]
    grows = all(b >= a - 1e-9 for a, b in zip(margins, margins[1:])) and margins[-1] > margins[0]
    return _yes_no(grows, "b = " + ", ".join(f"{b:.3f}" for b in margins) + " m")
