"""Scenario files (TOML): the membrane, the vehicles and the run.

Angles are in degrees in the file, radians everywhere after :func:`load`.
Every error names the file, the key, the value and what is allowed.
See docs/scenario.md for the schema.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import tomllib
from pathlib import Path

import numpy as np

from ..engine.noise import Noise
from ..engine.spec import NUMBER, OneOf, RunOptions, RunSpec, VehicleSetup, run_defaults, run_keys, within
from ..physics import speed as speed_laws
from ..physics.chassis import paper_chassis
from ..physics.membrane import PRESETS as MEMBRANE_PRESETS, SLOPE_MODEL_DOCS, SLOPE_MODELS, Membrane
from ..physics.vehicle import VEHICLE_PRESETS, Vehicle
from . import speedtable

DEMO = """\
# rubbersheet demo: the heavy car orbiting the D = 13.9 cm depression
[membrane]
preset = "paper-D13.9"

[[vehicle]]
name = "heavy"
preset = "paper-heavy"
speed = 0.2
r0 = 0.6
phi0 = 0.0
heading0 = 90.0

[run]
duration = 120.0
sample_rate = 120.0
rtol = 1e-9
coupled = true
stop_on = ["cap", "frame", "contact"]
"""


def did_you_mean(name, choices, prefix: str = "") -> str:
    """`` (did you mean 'NEAR'?)`` for the valid name nearest to a misspelled
    ``name`` (difflib's ratio >= 0.6), ``prefix`` before it; ``""`` if none is near."""
    near = difflib.get_close_matches(str(name), [str(c) for c in choices], n=1)
    return f" (did you mean {prefix + near[0]!r}?)" if near else ""


class ScenarioError(ValueError):
    """A scenario value that is not allowed."""


def _any(v):
    return True


# Every number has a physically meaningful range (docs/scenario.md, "Ranges"):
# a tabletop sheet to a large tent, a milligram to a tonne, 0.1 mm/s to 100 m/s, at
# most a day of simulated time. Outside it the models are not meant to hold
# and the arithmetic can overflow or stall.
LENGTH = within(0.01, 100.0, "m")
ANGLE = within(-3600.0, 3600.0, "degrees")
SPEED = within(1e-4, 100.0, "m/s")
MASS = within(1e-6, 1e3, "kg")
# key: (types, check, what is allowed)
MEMBRANE_KEYS = {
    "preset": (str, OneOf(MEMBRANE_PRESETS), f"one of {list(MEMBRANE_PRESETS)}"),
    "radius": (NUMBER, *LENGTH),
    "lam": (NUMBER, *within(1e-3, 1e6, "m")),
    "areal_density": (NUMBER, *within(1e-4, 1e3, "kg/m^2")),
    "cap_radius": (NUMBER, *within(0.0, 100.0, "m")),
    "depression": (NUMBER, *within(0.0, 10.0, "m")),
    "green": (str, OneOf(("exact", "disc")), "'exact' or 'disc' (the paper's model)"),
    "slope": (str, OneOf(SLOPE_MODELS), " or ".join(f"{name!r} ({SLOPE_MODEL_DOCS[name]})" for name in SLOPE_MODELS)),
}
# What tilt a car senses and reports: the sheet's, or its rigid body's (physics.chassis).
CHASSIS_CHOICES = ("none", "paper")
VEHICLE_KEYS = {
    "name": (str, lambda v: v != "", "a non-empty string"),
    "preset": (str, OneOf(VEHICLE_PRESETS), f"one of {list(VEHICLE_PRESETS)}"),
    "mass": (NUMBER, *MASS),
    "radius": (NUMBER, *within(1e-4, 10.0, "m")),
    "com_offset": (NUMBER, *within(0.0, 10.0, "m")),
    "lateral_offset": (NUMBER, *within(-10.0, 10.0, "m")),
    "speed": (NUMBER, *SPEED),
    "r0": (NUMBER, *within(0.0, 100.0, "m")),
    "phi0": (NUMBER, *ANGLE),
    "heading0": (NUMBER, ANGLE[0], ANGLE[1][:-1] + " from the outward radial direction)"),
    "C": (NUMBER, lambda v: 0 <= v <= 1, "a number in [0, 1]"),
    "epsilon": (NUMBER, lambda v: abs(v) < 1, "a number in (-1, 1)"),
    "drive_compliance": (NUMBER, *within(0.0, 100.0, "m/(s N): the speed the motor loses per newton of "
                                                       "traction, 0 for a motor that holds its speed")),
    "chassis": (str, OneOf(CHASSIS_CHOICES), "'none' (the car senses the sheet's tilt under its centre) or "
                "'paper' (its rigid body on three contacts, from the paper's hardware: docs/dynamics.md)"),
    "controller": (dict, _any, "a table"),
    "noise": (dict, _any, "a table"),
}
# The keys of a vehicle (and a swarm) table that are physics.vehicle.Vehicle's fields.
MECHANICS = ("mass", "radius", "com_offset", "lateral_offset", "C", "epsilon", "drive_compliance")
NOISE_KEYS = {  # engine.noise.Noise; docs/scenario.md
    "heading_diffusion": (NUMBER, *within(0.0, 10.0, "rad^2/s")),
    "speed_jitter": (NUMBER, lambda v: 0 <= v < 1, "a number in [0, 1) (relative standard deviation)"),
    "speed_correlation_time": (NUMBER, *within(0.0, 86400.0, "s", open_low=True)),
    "bias_std": (NUMBER, lambda v: 0 <= v < 1, "a number in [0, 1)"),
}
NUMBERS = (list, lambda v: len(v) >= 2 and all(isinstance(x, NUMBER) and not isinstance(x, bool)
                                                and math.isfinite(x) for x in v), "a list of at least two numbers")
CONTROLLER_KEYS = {
    "kind": (str, OneOf(speed_laws.LAW_NAMES), " or ".join(repr(name) for name in speed_laws.LAW_NAMES)),
    "gain": (NUMBER, lambda v: 0 <= v <= 100, "a number in [0, 100]"),
    "v0": (NUMBER, *SPEED),
    "gamma0": (NUMBER, lambda v: 0 < v < 90, "a number in (0, 90) (degrees)"),
    "max_speed": (NUMBER, *within(1e-4, 100.0, "m/s: the motor's top speed")),
    "min_speed": (NUMBER, *within(1e-4, 100.0, "m/s: the motor's lowest speed")),
    "file": (str, lambda v: v != "", "a speed-table CSV file (relative to the scenario's folder)"),
    "tilts": (NUMBERS[0], NUMBERS[1], NUMBERS[2] + " (degrees, increasing)"),
    "relative_speeds": (NUMBERS[0], NUMBERS[1], NUMBERS[2] + " (v / v0, > 0)"),
    "slopes": (NUMBERS[0], NUMBERS[1], NUMBERS[2] + " (dg/dgamma per degree)"),
}
# The [run] table: declared once, in engine.spec.RunOptions
RUN_KEYS = {name: key.rule for name, key in run_keys().items()}
RUN_DEFAULTS = run_defaults()
SWARM_KEYS = {
    "count": (int, lambda v: v >= 1, "an integer >= 1"),
    "name": (str, lambda v: v != "", "a non-empty string (the prefix of the vehicles' names)"),
    "preset": VEHICLE_KEYS["preset"],
    "mass": VEHICLE_KEYS["mass"],
    "radius": VEHICLE_KEYS["radius"],
    "com_offset": VEHICLE_KEYS["com_offset"],
    "lateral_offset": VEHICLE_KEYS["lateral_offset"],
    "C": VEHICLE_KEYS["C"],
    "epsilon": VEHICLE_KEYS["epsilon"],
    "drive_compliance": VEHICLE_KEYS["drive_compliance"],
    "speed": ((int, float, str), lambda v: v == "circular" if isinstance(v, str) else SPEED[0](v),
              f"{SPEED[1]} or 'circular' (each vehicle at its circular-orbit speed)"),
    "r_min": VEHICLE_KEYS["r0"],
    "r_max": VEHICLE_KEYS["r0"],
    "arrangement": (str, OneOf(("random", "rings")), "'random' or 'rings'"),
    "seed": (int, lambda v: 0 <= v < 2**32, "an integer in [0, 2^32)"),
    "heading0": VEHICLE_KEYS["heading0"],
}


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A validated scenario: the run (:attr:`spec`, engine.spec.RunSpec) and
    where it came from (``text``, ``source``). The run's options read as
    attributes too (``scenario.duration`` is ``scenario.run.duration``)."""

    membrane: Membrane
    vehicles: tuple[VehicleSetup, ...]
    run: RunOptions
    text: str = ""
    source: str = "<scenario>"
    swarm_size: int = 0          # the last swarm_size vehicles come from the [swarm] table

    def __getattr__(self, name):
        if name in RUN_KEYS:
            return getattr(self.run, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def spec(self) -> RunSpec:
        """The run, as the engine's front door (engine.spec.run) takes it."""
        return RunSpec(self.membrane, self.vehicles, self.run)

    @property
    def noisy(self) -> bool:
        """Whether the run is an ensemble: several trials or any noise."""
        return self.spec.noisy


def angle_radians(degrees: float) -> float:
    """A file's angle (degrees, within ANGLE's +-3600) in radians, reduced
    into [-180, 180] degrees when it lies beyond one turn, so that it passes
    engine.simulate.initial_state (which refuses more than one turn, the mark
    of degrees given as radians); angles within one turn are kept as given."""
    return math.radians(degrees if abs(degrees) <= 360.0 else math.remainder(degrees, 360.0))


def _checked(table: dict, keys: dict, where: str, source: str) -> dict:
    if not isinstance(table, dict):
        raise ScenarioError(f"{source}: {where} = {table!r} is not allowed: must be a table")
    for key, value in table.items():
        if key not in keys:
            raise ScenarioError(f"{source}: unknown key {where}.{key} (= {value!r}): allowed keys are "
                                f"{', '.join(keys)}" + did_you_mean(key, keys, f"{where}."))
        types, check, allowed = keys[key]
        bad_type = not isinstance(value, types) or (types is not bool and isinstance(value, bool))
        if bad_type or (isinstance(value, float) and not math.isfinite(value)) or not check(value):
            hint = did_you_mean(value, check.choices) if isinstance(check, OneOf) and isinstance(value, str) else ""
            raise ScenarioError(f"{source}: {where}.{key} = {value!r} is not allowed: must be {allowed}{hint}")
    return table


def _required(table: dict, key: str, where: str, source: str):
    if key not in table:
        raise ScenarioError(f"{source}: {where}.{key} is missing: it is required")
    return table[key]


def membrane_from_table(table: dict, source: str = "<membrane>") -> Membrane:
    """A :class:`Membrane` from a ``[membrane]`` table (a preset and
    overrides, or all parameters), each value checked against its range."""
    return _membrane(table, source)


def _membrane(table: dict, source: str) -> Membrane:
    table = dict(_checked(table, MEMBRANE_KEYS, "membrane", source))
    try:
        if "preset" in table:
            return Membrane.preset(table.pop("preset"), **table)
        for key in ("radius", "lam", "areal_density"):
            _required(table, key, "membrane", source)
        return Membrane(**table)
    except ScenarioError:
        raise
    except ValueError as exc:
        raise ScenarioError(f"{source}: membrane: {exc}") from None


def _speed_law(table: dict, where: str, source: str) -> speed_laws.SpeedLaw:
    v = _required(table, "speed", where, source)
    ctrl = _checked(table.get("controller", {}), CONTROLLER_KEYS, f"{where}.controller", source)
    limits = {key: ctrl[key] for key in ("min_speed", "max_speed") if key in ctrl}
    kind = ctrl.get("kind", "constant" if not (set(ctrl) - set(limits)) else "tilt")
    here = f"{where}.controller"
    try:
        if kind == "constant":
            return speed_laws.constant(ctrl.get("v0", v), **limits)
        if kind == "table":
            tilts, g, slopes = _table_knots(ctrl, here, source)
            return speed_laws.table(tilts, g, ctrl.get("v0", v), slopes=slopes, **limits)
        return speed_laws.tilt_controller(ctrl.get("v0", v), _required(ctrl, "gain", here, source),
                                          math.radians(_required(ctrl, "gamma0", here, source)), **limits)
    except ScenarioError:
        raise
    except ValueError as exc:
        raise ScenarioError(f"{source}: {here}: {exc}") from None


def resolve_files(doc: dict, folder) -> dict:
    """``doc`` with each vehicle's ``controller.file`` made absolute against
    ``folder`` (the scenario's own folder), so that the document can be
    validated from anywhere (sweeps). Changes ``doc`` in place and returns it."""
    tables = doc.get("vehicle", [])
    for table in tables if isinstance(tables, list) else []:
        ctrl = table.get("controller") if isinstance(table, dict) else None
        if isinstance(ctrl, dict) and isinstance(ctrl.get("file"), str):
            ctrl["file"] = str((Path(folder) / ctrl["file"]).absolute())
    return doc


def _table_knots(ctrl: dict, where: str, source: str) -> tuple:
    """(tilts (rad), relative speeds, slopes (1/rad) or None) of a table controller:
    from ``file`` (a speed-table CSV, io.speedtable) or inline lists."""
    if "file" in ctrl:
        if {"tilts", "relative_speeds", "slopes"} & set(ctrl):
            raise ScenarioError(f"{source}: {where}: give file or tilts/relative_speeds, not both")
        path = Path(ctrl["file"])
        if not path.is_absolute() and source not in ("<scenario>", "") and Path(source).parent != Path(""):
            path = Path(source).parent / path
        return speedtable.read_table(path)
    tilts = _required(ctrl, "tilts", where, source)
    g = _required(ctrl, "relative_speeds", where, source)
    slopes = ctrl.get("slopes")
    return (np.radians(tilts), np.asarray(g, dtype=float),
            None if slopes is None else np.degrees(np.asarray(slopes, dtype=float)))


def _vehicle(table: dict, k: int, source: str, membrane: Membrane) -> VehicleSetup:
    where = f"vehicle.{k}"
    table = _checked(table, VEHICLE_KEYS, where, source)
    mech = {key: table[key] for key in MECHANICS if key in table}
    if "preset" in table:
        vehicle = Vehicle.preset(table["preset"], **mech)
    else:
        for key in ("mass", "radius"):
            _required(table, key, where, source)
        vehicle = Vehicle(**mech)
    if table.get("chassis", "none") == "paper":
        vehicle = _with_paper_chassis(vehicle, table, where, source, membrane)
    return VehicleSetup(name=table.get("name", f"vehicle{k}"), vehicle=vehicle,
                        speed=_speed_law(table, where, source), r0=float(_required(table, "r0", where, source)),
                        phi0=angle_radians(table.get("phi0", 0.0)),
                        heading0=angle_radians(table.get("heading0", 90.0)),
                        noise=Noise(**_checked(table.get("noise", {}), NOISE_KEYS, f"{where}.noise", source)))


def _with_paper_chassis(vehicle: Vehicle, table: dict, where: str, source: str, membrane: Membrane) -> Vehicle:
    """The vehicle on its preset's rigid body (physics.chassis.paper_chassis)
    on this membrane."""
    if "preset" not in table:
        raise ScenarioError(f"{source}: {where}.chassis = 'paper' is not allowed without a preset: the "
                            f"paper's chassis is that of {' or '.join(VEHICLE_PRESETS)}")
    try:
        return dataclasses.replace(vehicle, chassis=paper_chassis(table["preset"], membrane))
    except ValueError as exc:
        raise ScenarioError(f"{source}: {where}.chassis = 'paper' is not allowed here: {exc}") from None


def parse(text: str, source: str = "<scenario>") -> Scenario:
    """A validated :class:`Scenario` from TOML text."""
    return from_document(read_toml(text, source), source, text)


def read_toml(text: str, source: str = "<scenario>") -> dict:
    """The TOML document as a dict; errors name the source."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from None


def from_document(doc: dict, source: str = "<scenario>", text: str = "") -> Scenario:
    """A validated :class:`Scenario` from a parsed TOML document (a dict as
    :func:`tomllib.loads` returns it); ``text`` is kept for the outputs."""
    for key in doc:
        if key not in ("membrane", "vehicle", "run", "swarm"):
            raise ScenarioError(f"{source}: unknown key {key} (= {doc[key]!r}): allowed tables are "
                                "membrane, vehicle, swarm, run" + did_you_mean(key, ("membrane", "vehicle", "swarm", "run")))
    membrane = _membrane(_required(doc, "membrane", "scenario", source), source)
    tables = doc.get("vehicle", [])
    if "swarm" not in doc:
        tables = _required(doc, "vehicle", "scenario", source)
    if not isinstance(tables, list) or (not tables and "swarm" not in doc):
        raise ScenarioError(f"{source}: vehicle = {tables!r} is not allowed: give one or more [[vehicle]] tables")
    vehicles = tuple(_vehicle(t, k, source, membrane) for k, t in enumerate(tables))
    run = {**RUN_DEFAULTS, **_checked(doc.get("run", {}), RUN_KEYS, "run", source)}
    duration = float(_required(run, "duration", "run", source))
    options = _run_options(run)
    swarm_size = 0
    if "swarm" in doc:
        swarm_vehicles = _swarm(doc["swarm"], membrane, vehicles, duration, float(run["sample_rate"]),
                                bool(run["coupled"]), source)
        swarm_size = len(swarm_vehicles)
        vehicles = vehicles + swarm_vehicles
    names = [v.name for v in vehicles]
    if len(set(names)) != len(names):
        raise ScenarioError(f"{source}: vehicle names {names[:20]} are not allowed: names must be unique")
    scenario = Scenario(membrane, vehicles, options, text, source, swarm_size)
    if scenario.noisy and scenario.contact == "cohere":
        raise ScenarioError(f"{source}: run.contact = 'cohere' is not allowed with noise or trials > 1: "
                            "noisy trials stop at a contact (contact = 'stop')")
    check_start(scenario)
    return scenario


def _run_options(run: dict) -> RunOptions:
    """The checked ``[run]`` table (with its defaults) as RunOptions: numbers
    as floats, integers as ints (their TOML types were checked)."""
    keys = run_keys()
    return RunOptions(**{name: float(value) if value is not None and keys[name].types is NUMBER else value
                         for name, value in run.items()})


def _swarm(table: dict, membrane: Membrane, listed, duration: float, sample_rate: float, coupled: bool,
           source: str) -> tuple[VehicleSetup, ...]:
    """The vehicles of a [swarm] table: ``count`` equal vehicles placed at
    random (or on rings) between ``r_min`` and ``r_max`` without overlap,
    heading ``heading0`` (default 90 degrees: counter-clockwise), all at
    ``speed`` or each at its circular-orbit speed (``speed = "circular"``).
    The memory a run of that many vehicles needs is estimated first."""
    from ..engine import swarm

    table = _checked(table, SWARM_KEYS, "swarm", source)
    count = int(_required(table, "count", "swarm", source))
    n_samples = int(math.floor(duration * sample_rate + 1e-9)) + 1
    try:
        swarm.check_memory(count + len(listed), n_samples)
    except ValueError as exc:
        raise ScenarioError(f"{source}: swarm.count = {count} is not allowed: {exc}") from None
    mech = {key: table[key] for key in MECHANICS if key in table}
    try:
        if "preset" in table:
            vehicle = Vehicle.preset(table["preset"], **mech)
        else:
            for key in ("mass", "radius"):
                _required(table, key, "swarm", source)
            vehicle = Vehicle(**mech)
    except ScenarioError:
        raise
    except ValueError as exc:
        raise ScenarioError(f"{source}: swarm: {exc}") from None
    a = vehicle.radius
    lo = membrane.cap_radius + a if membrane.has_cap else 0.0
    hi = membrane.radius - a
    r_min = float(table.get("r_min", lo))
    r_max = float(table.get("r_max", hi))
    if not lo <= r_min < r_max <= hi:
        raise ScenarioError(f"{source}: swarm.r_min, swarm.r_max = {r_min!r}, {r_max!r} are not allowed: "
                            f"the ring must lie on the sheet, {lo:.6g} <= r_min < r_max <= {hi:.6g} m")
    try:
        positions = swarm.swarm_positions(count, a, r_min, r_max, table.get("arrangement", "random"),
                                          int(table.get("seed", 0)))
    except ValueError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    heading0 = angle_radians(table.get("heading0", 90.0))
    v = _required(table, "speed", "swarm", source)
    if v == "circular":
        if not coupled:
            raise ScenarioError(f"{source}: swarm.speed = 'circular' is not allowed with run.coupled = false")
        allp = [(s.r0 * math.cos(s.phi0), s.r0 * math.sin(s.phi0)) for s in listed] + positions.tolist()
        masses = [s.vehicle.mass for s in listed] + [vehicle.mass] * count
        radii = [s.vehicle.radius for s in listed] + [a] * count
        turning = [s.vehicle.turning for s in listed] + [vehicle.turning] * count
        try:
            speeds = swarm.circular_speeds(membrane, allp, masses, radii, turning)[len(listed):]
        except ValueError as exc:
            raise ScenarioError(f"{source}: swarm: {exc}") from None
        laws = [speed_laws.constant(float(x)) for x in speeds]
    else:
        laws = [speed_laws.constant(float(v))] * count
    prefix = table.get("name", "swarm")
    r = np.hypot(positions[:, 0], positions[:, 1])
    phi = np.arctan2(positions[:, 1], positions[:, 0])
    return tuple(VehicleSetup(f"{prefix}{k}", vehicle, law, float(rk), float(pk), heading0)
                 for k, (law, rk, pk) in enumerate(zip(laws, r, phi)))


def load(path) -> Scenario:
    """Read and validate a scenario file."""
    from .files import read_text

    return parse(read_text(path, "the scenario", ScenarioError), str(path))


def start_positions(scenario: Scenario) -> list[tuple[float, float]]:
    return [(v.r0 * math.cos(v.phi0), v.r0 * math.sin(v.phi0)) for v in scenario.vehicles]


def check_start(scenario: Scenario) -> None:
    """Each start on the sheet and off the cap; coupled vehicles must not overlap.

    Swarm vehicles lie on the sheet by construction; the overlap test runs on
    a grid (engine.contact), so it costs O(N)."""
    from ..engine.contact import check_no_overlap

    positions = start_positions(scenario)
    listed = scenario.vehicles[:len(positions) - scenario.swarm_size]
    try:  # all at once; vehicle by vehicle only to name the one refused
        scenario.membrane.check_vehicles(positions[:len(listed)], [s.vehicle.mass for s in listed],
                                         [s.vehicle.radius for s in listed], overlap=False)
    except ValueError:
        for k, (setup, p) in enumerate(zip(listed, positions)):
            try:
                scenario.membrane.check_vehicles([p], setup.vehicle.mass, setup.vehicle.radius)
            except ValueError as exc:
                raise ScenarioError(f"{scenario.source}: vehicle.{k}.r0 = {setup.r0!r} is not allowed: "
                                    f"{str(exc).split(': ', 1)[-1].split('is not allowed: ')[-1]}") from None
        raise
    if scenario.coupled and len(positions) > 1:
        radii = [v.vehicle.radius for v in scenario.vehicles]
        try:
            check_no_overlap(np.array(positions), np.array(radii))
        except ValueError as exc:
            names = re.findall(r"positions\[(\d+)\]", str(exc))[:2]
            who = " and ".join(f"{scenario.vehicles[int(k)].name!r}" for k in names)
            raise ScenarioError(f"{scenario.source}: vehicle starts ({who}): {exc}") from None

