"""Sweep files (TOML): a base scenario and the axes that vary it.

::

    title = "precession over the initial radius and heading"   # optional
    base = "orbit.toml"          # a scenario file relative to this file, or an inline [base] table
    [axes]                       # each key a dotted scenario key; every combination is run
    "vehicle.0.r0" = {start = 0.25, stop = 1.0, num = 76}
    "vehicle.0.heading0" = [60.0, 90.0, 120.0]
    "membrane.depression" = [0.053, 0.096, 0.139]
    [measure]                    # optional
    separation_times = [30.0]    # s, separation of every pair at these times (two or more vehicles)

The axes are applied to the base's TOML document before it is validated
(:func:`rubbersheet.io.scenario.from_document`), so a key may set a value the
base leaves to a preset (``vehicle.1.mass`` over ``preset = "paper-heavy"``)
and angles stay in degrees, as in scenario files. Points are numbered in C
order over the axes in the order the file gives them. See docs/sweeps.md.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import re
from decimal import Decimal
from pathlib import Path

from ..engine.spec import run_keys
from ..io.files import read_text
from ..io.scenario import (CONTROLLER_KEYS, MEMBRANE_KEYS, NOISE_KEYS, RUN_KEYS, VEHICLE_KEYS, Scenario,
                           ScenarioError, check_start, did_you_mean, from_document, read_toml,
                           resolve_files)

#: Sweeps with more runs than this need ``--yes`` (``yes=True``).
MAX_RUNS = 100_000
#: Vehicles per scenario a sweep measures (per-pair variables grow as N^2).
MAX_VEHICLES = 16

FORMAT = 1  # of the canonical content hashed into Sweep.digest

TOP_KEYS = ("title", "base", "axes", "measure")
MEASURE_KEYS = ("separation_times",)
# A vehicle's start, converted from the TOML value as io.scenario converts it
# (degrees to radians); tests check that both give the same scenario.
START_KEYS = {"r0": float, "phi0": math.radians, "heading0": math.radians}

UNITS = {"radius": "m", "lam": "m", "areal_density": "kg/m^2", "cap_radius": "m", "depression": "m",
         "mass": "kg", "com_offset": "m", "lateral_offset": "m", "speed": "m/s", "r0": "m",
         "phi0": "degree", "heading0": "degree", "C": "1", "epsilon": "1", "drive_compliance": "m/(s N)", "gain": "1", "v0": "m/s",
         "gamma0": "degree"}
UNITS.update({name: key.unit for name, key in run_keys().items() if key.unit})  # declared in engine.spec
# the run keys a sweep axis may take (engine.spec.Key.sweepable)
RUN_AXIS_KEYS = tuple(name for name, key in run_keys().items() if key.sweepable)


class SweepError(ValueError):
    """A sweep file, option or journal that is not allowed; the message names
    the file, the key and the value."""


@dataclasses.dataclass(frozen=True)
class Axis:
    """One axis: a dotted scenario key and its values (TOML units: degrees for angles)."""

    key: str
    path: tuple
    values: tuple

    @property
    def size(self) -> int:
        return len(self.values)

    @property
    def units(self) -> str:
        return UNITS.get(self.path[-1], "")

    @property
    def is_start(self) -> bool:
        """A vehicle's start value (``vehicle.K.r0``, ``phi0``, ``heading0``)."""
        return self.path[0] == "vehicle" and len(self.path) == 3 and self.path[2] in START_KEYS


@dataclasses.dataclass(frozen=True, eq=False)
class Sweep:
    """A validated sweep: the base scenario document, the axes and what to measure.

    ``base`` is the scenario's TOML document as :func:`tomllib.loads` gives it;
    ``base_text`` its TOML text (the file's, or written from an inline table).
    """

    base: dict
    base_text: str
    base_source: str
    axes: tuple
    separation_times: tuple = ()
    title: str = ""
    source: str = "<sweep>"
    text: str = ""

    # -- shape -------------------------------------------------------------
    @functools.cached_property
    def shape(self) -> tuple:
        return tuple(axis.size for axis in self.axes)

    @functools.cached_property
    def size(self) -> int:
        """Number of points (runs) of the sweep."""
        return math.prod(self.shape)

    @functools.cached_property
    def base_scenario(self) -> Scenario:
        return from_document(self.base, self.base_source, self.base_text)

    @property
    def vehicle_names(self) -> tuple:
        return tuple(v.name for v in self.base_scenario.vehicles)

    @property
    def pairs(self) -> tuple:
        """Vehicle index pairs (i, j), i < j."""
        n = len(self.vehicle_names)
        return tuple((i, j) for i in range(n) for j in range(i + 1, n))

    @property
    def pair_names(self) -> tuple:
        names = self.vehicle_names
        return tuple(f"{names[i]}-{names[j]}" for i, j in self.pairs)

    # -- identity ----------------------------------------------------------
    @functools.cached_property
    def canonical(self) -> str:
        """The content that decides the results, as canonical JSON."""
        return json.dumps(dict(format=FORMAT, base=self.base,
                               axes=[[axis.key, list(axis.values)] for axis in self.axes],
                               separation_times=list(self.separation_times)),
                          sort_keys=True, separators=(",", ":"), default=str)

    @functools.cached_property
    def digest(self) -> str:
        """SHA-256 of :attr:`canonical`: two sweeps with the same digest give the same results."""
        return hashlib.sha256(self.canonical.encode()).hexdigest()

    # -- points ------------------------------------------------------------
    def point_values(self, index: int) -> tuple:
        """The axis values of point ``index`` (C order over the axes)."""
        if not 0 <= index < self.size:
            raise IndexError(f"point {index} is outside the sweep (0 .. {self.size - 1})")
        values = []
        for axis in reversed(self.axes):
            index, k = divmod(index, axis.size)
            values.append(axis.values[k])
        return tuple(reversed(values))

    def describe_point(self, index: int) -> str:
        return ", ".join(f"{axis.key} = {v!r}" for axis, v in zip(self.axes, self.point_values(index)))

    def document(self, index: int) -> dict:
        """The scenario document of point ``index``: the base with the axis values set."""
        return with_values(self.base, [(axis.path, v) for axis, v in zip(self.axes, self.point_values(index))])

    def scenario(self, index: int, cache: dict | None = None) -> Scenario:
        """The validated scenario of point ``index`` (ScenarioError naming the point).

        With a ``cache`` (a dict kept across calls), points that differ from
        an earlier one only in start values (``vehicle.K.r0``, ``phi0``,
        ``heading0``) reuse its validated membrane and vehicles: only the
        starts are converted and checked (:func:`check_start`). The result is
        the same as without the cache.
        """
        values = self.point_values(index)
        source = f"{self.source} (point {index}: {self.describe_point(index)})"
        if cache is None:
            return from_document(self.document(index), source)
        structure = tuple(v for axis, v in zip(self.axes, values) if not axis.is_start)
        template = cache.get(structure)
        if template is None:
            cache[structure] = template = from_document(self.document(index), source)
            return template
        vehicles = list(template.vehicles)
        for axis, value in zip(self.axes, values):
            if axis.is_start:
                k, key = axis.path[1], axis.path[2]
                vehicles[k] = dataclasses.replace(vehicles[k], **{key: START_KEYS[key](value)})
        scenario = dataclasses.replace(template, vehicles=tuple(vehicles), source=source)
        check_start(scenario)
        return scenario


# ---------------------------------------------------------------- documents


def with_values(doc: dict, assignments) -> dict:
    """A copy of ``doc`` with each ``(path, value)`` set; only the tables on
    the paths are copied (the base is shared, never changed). A missing
    ``controller`` table is created."""
    doc = dict(doc)
    for path, value in assignments:
        node = doc
        for part in path[:-1]:
            child = node[part] if isinstance(node, list) else node.get(part, {})
            child = list(child) if isinstance(child, list) else dict(child)
            node[part] = child
            node = child
        node[path[-1]] = value
    return doc


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {value!r} as TOML")


def _is_table_array(value) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def toml_text(doc: dict) -> str:
    """TOML text of a document of tables, arrays of tables and plain values
    (what scenario files hold); ``tomllib.loads(toml_text(doc)) == doc``."""
    lines: list[str] = []

    def table(path, node):
        for key, value in node.items():
            if not isinstance(value, dict) and not _is_table_array(value):
                lines.append(f"{_toml_key(key)} = {_toml_value(value)}")
        for key, value in node.items():
            name = ".".join(_toml_key(p) for p in (*path, key))
            if isinstance(value, dict):
                lines.extend(["", f"[{name}]"])
                table((*path, key), value)
            elif _is_table_array(value):
                for item in value:
                    lines.extend(["", f"[[{name}]]"])
                    table((*path, key), item)

    table((), doc)
    return "\n".join(lines).lstrip("\n") + "\n"


# ---------------------------------------------------------------- parsing


def _axis_path(key: str, n_vehicles: int, source: str) -> tuple:
    """The document path of a dotted key, or SweepError naming what is allowed."""
    parts = key.split(".")
    allowed = ("membrane.<key> (" + ", ".join(MEMBRANE_KEYS) + "); vehicle.<k>.<key> (k < "
               f"{n_vehicles}; " + ", ".join(k for k in VEHICLE_KEYS if k not in ("name", "controller", "noise"))
               + "); vehicle.<k>.controller.<key> (" + ", ".join(CONTROLLER_KEYS)
               + "); vehicle.<k>.noise.<key> (" + ", ".join(NOISE_KEYS) + "); run.<key> ("
               + ", ".join(RUN_AXIS_KEYS) + ")")
    candidates = ([f"membrane.{k}" for k in MEMBRANE_KEYS]
                  + [f"run.{k}" for k in RUN_AXIS_KEYS]
                  + [f"vehicle.{i}.{k}" for i in range(n_vehicles) for k in VEHICLE_KEYS
                     if k not in ("name", "controller", "noise")]
                  + [f"vehicle.{i}.controller.{k}" for i in range(n_vehicles) for k in CONTROLLER_KEYS]
                  + [f"vehicle.{i}.noise.{k}" for i in range(n_vehicles) for k in NOISE_KEYS])
    unknown = SweepError(f"{source}: axes: unknown key {key!r}: allowed keys are {allowed}"
                         + did_you_mean(key, candidates))
    if parts[0] == "membrane" and len(parts) == 2 and parts[1] in MEMBRANE_KEYS:
        return ("membrane", parts[1])
    if parts[0] == "run" and len(parts) == 2 and parts[1] in RUN_AXIS_KEYS:
        return ("run", parts[1])
    if parts[0] == "vehicle" and len(parts) in (3, 4):
        if not parts[1].isdigit():
            raise unknown
        k = int(parts[1])
        if k >= n_vehicles:
            raise SweepError(f"{source}: axes: key {key!r} names vehicle {k}, but the base scenario has "
                             f"{n_vehicles} vehicle(s) (vehicle.0 .. vehicle.{n_vehicles - 1})")
        if len(parts) == 3 and parts[2] == "name":
            raise SweepError(f"{source}: axes: key {key!r} is not allowed: vehicle names label the "
                             "output and are the same at every point")
        if len(parts) == 3 and parts[2] in VEHICLE_KEYS and parts[2] not in ("controller", "noise"):
            return ("vehicle", k, parts[2])
        if len(parts) == 4 and parts[2] == "controller" and parts[3] in CONTROLLER_KEYS:
            return ("vehicle", k, "controller", parts[3])
        if len(parts) == 4 and parts[2] == "noise" and parts[3] in NOISE_KEYS:
            return ("vehicle", k, "noise", parts[3])
    raise unknown


def _flatten(table: dict, prefix: str = ""):
    """Dotted keys of an [axes] table: quoted ("vehicle.0.r0") or nested (vehicle.0.r0)."""
    for key, value in table.items():
        if isinstance(value, dict) and not {"start", "stop", "num"} & set(value):
            yield from _flatten(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def decimal_linspace(start, stop, num: int) -> tuple:
    """``num`` evenly spaced values from ``start`` to ``stop`` as the decimals
    a user would type: 0.3, 0.4, ... 0.9 (each the double nearest to the exact
    decimal start + k step, computed in decimal arithmetic), not
    numpy.linspace's 0.6000000000000001, so that ``ds.sel`` finds them."""
    if num == 1:
        return (float(start),)
    a, b = Decimal(repr(float(start))), Decimal(repr(float(stop)))
    step = (b - a) / (num - 1)
    return tuple(float(a + k * step) for k in range(num - 1)) + (float(stop),)


def _axis_values(key: str, spec, source: str) -> tuple:
    where = f"{source}: axes.{key}"
    if isinstance(spec, dict):
        extra = set(spec) - {"start", "stop", "num"}
        missing = {"start", "stop", "num"} - set(spec)
        if extra or missing:
            raise SweepError(f"{where} = {spec!r} is not allowed: give a list of values or "
                             "{start, stop, num}" + (f" (unknown {sorted(extra)})" if extra else "")
                             + (f" (missing {sorted(missing)})" if missing else ""))
        start, stop, num = spec["start"], spec["stop"], spec["num"]
        if not (_number(start) and _number(stop) and math.isfinite(start) and math.isfinite(stop)):
            raise SweepError(f"{where} = {spec!r} is not allowed: start and stop must be finite numbers")
        if not isinstance(num, int) or isinstance(num, bool) or num < 0:
            raise SweepError(f"{where}.num = {num!r} is not allowed: must be a whole number >= 1")
        if num == 0:
            raise SweepError(f"{where} is empty (num = 0): an axis needs at least one value")
        values = decimal_linspace(start, stop, num)
    elif isinstance(spec, list):
        if not spec:
            raise SweepError(f"{where} = [] is empty: an axis needs at least one value")
        if all(_number(v) for v in spec):
            bad = [v for v in spec if not math.isfinite(v)]
            if bad:
                raise SweepError(f"{where} value {bad[0]!r} is not allowed: must be finite")
            values = tuple(float(v) for v in spec)
        elif all(isinstance(v, str) for v in spec) or all(isinstance(v, bool) for v in spec):
            values = tuple(spec)
        else:
            raise SweepError(f"{where} = {spec!r} is not allowed: values must be all numbers, all "
                             "strings or all booleans")
    else:
        raise SweepError(f"{where} = {spec!r} is not allowed: give a list of values or {{start, stop, num}}")
    seen = set()
    for v in values:
        if v in seen:
            raise SweepError(f"{where} repeats the value {v!r}: each value may appear once")
        seen.add(v)
    return values


def _as_declared(path: tuple, values: tuple, where: str) -> tuple:
    """An integer key's values (run.seed, run.trials, run.max_steps) as the
    integers the schema takes: axis numbers are read as floats; a value with a
    fraction is refused here."""
    tables = {"membrane": MEMBRANE_KEYS, "run": RUN_KEYS, "controller": CONTROLLER_KEYS, "noise": NOISE_KEYS}
    declared = tables.get(path[-2] if path[0] == "vehicle" and len(path) == 4 else path[0], VEHICLE_KEYS)
    if declared.get(path[-1], (None,))[0] is not int:
        return values
    for v in values:
        if not (isinstance(v, float) and v.is_integer()):
            raise SweepError(f"{where} value {v!r} is not allowed: must be an integer")
    return tuple(int(v) for v in values)


def _check_axis_values(base: dict, axes: tuple, source: str) -> None:
    """Every value of every axis, with the first value of each other axis, must make a valid scenario."""
    first = [(axis.path, axis.values[0]) for axis in axes]
    for a, axis in enumerate(axes):
        for value in axis.values:
            doc = with_values(base, [*first[:a], (axis.path, value), *first[a + 1:]])
            try:
                from_document(doc, f"{source}: axes.{axis.key} = {value!r}")
            except ScenarioError as exc:
                raise SweepError(str(exc)) from None


def _separation_times(table, base: dict, axes: tuple, n_vehicles: int, source: str) -> tuple:
    if not isinstance(table, dict):
        raise SweepError(f"{source}: measure = {table!r} is not allowed: must be a table")
    for key in table:
        if key not in MEASURE_KEYS:
            raise SweepError(f"{source}: unknown key measure.{key}: allowed keys are {', '.join(MEASURE_KEYS)}"
                             + did_you_mean(key, MEASURE_KEYS, "measure."))
    times = table.get("separation_times", [])
    where = f"{source}: measure.separation_times"
    if not isinstance(times, list) or not all(_number(t) and math.isfinite(t) and t >= 0 for t in times):
        raise SweepError(f"{where} = {times!r} is not allowed: must be a list of times >= 0 (s)")
    if len(set(times)) != len(times):
        raise SweepError(f"{where} = {times!r} is not allowed: times must not repeat")
    if times and n_vehicles < 2:
        raise SweepError(f"{where} = {times!r} is not allowed: the base scenario has one vehicle; "
                         "separations need two or more")
    run = base.get("run", {})
    rates = {float(run.get("sample_rate", 120.0))}
    durations = {float(run["duration"])}
    for axis in axes:
        if axis.path == ("run", "sample_rate"):
            rates = set(axis.values)
        if axis.path == ("run", "duration"):
            durations = set(axis.values)
    for t in times:
        for rate in rates:
            k = t * rate
            if abs(k - round(k)) > 1e-9 * max(1.0, k):
                raise SweepError(f"{where} value {t!r} is not allowed: must lie on the sample grid of "
                                 f"run.sample_rate = {rate!r} Hz (a multiple of 1/{rate!r} s)")
        if t > max(durations):
            raise SweepError(f"{where} value {t!r} is not allowed: must be <= run.duration = "
                             f"{max(durations)!r} s")
    return tuple(float(t) for t in times)


def parse_sweep(text: str, source: str = "<sweep>", base_dir=None) -> Sweep:
    """A validated :class:`Sweep` from TOML text; ``base = "file.toml"`` is
    read relative to ``base_dir`` (default: the current directory)."""
    try:
        doc = read_toml(text, source)
    except ScenarioError as exc:
        raise SweepError(str(exc)) from None
    for key in doc:
        if key not in TOP_KEYS:
            raise SweepError(f"{source}: unknown key {key} (= {doc[key]!r}): allowed keys are "
                             f"{', '.join(TOP_KEYS)}" + did_you_mean(key, TOP_KEYS))
    title = doc.get("title", "")
    if not isinstance(title, str):
        raise SweepError(f"{source}: title = {title!r} is not allowed: must be a string")
    if "base" not in doc:
        raise SweepError(f"{source}: base is missing: give a scenario file (base = \"orbit.toml\") "
                         "or an inline [base] table")
    base = doc["base"]
    if isinstance(base, str):
        path = Path(base_dir or ".") / base
        try:
            base_text = path.read_text()
        except OSError as exc:
            raise SweepError(f"{source}: base = {base!r}: cannot read {path}: {exc.strerror}") from None
        base_source = str(path)
        try:
            base = resolve_files(read_toml(base_text, base_source), path.parent)
        except ScenarioError as exc:
            raise SweepError(str(exc)) from None
    elif isinstance(base, dict):
        base_source = f"{source}: base"
        base_text = toml_text(base)
    else:
        raise SweepError(f"{source}: base = {base!r} is not allowed: give a scenario file name or a [base] table")
    try:
        scenario = from_document(base, base_source, base_text)
    except ScenarioError as exc:
        raise SweepError(str(exc)) from None
    if len(scenario.vehicles) > MAX_VEHICLES:
        raise SweepError(f"{base_source}: {len(scenario.vehicles)} vehicles are not allowed in a sweep: at "
                         f"most {MAX_VEHICLES} (the pair variables grow as the square); run swarms with "
                         "rubbersheet simulate")
    table = doc.get("axes")
    if not isinstance(table, dict) or not table:
        raise SweepError(f"{source}: axes is missing or empty: give an [axes] table with one or more "
                         "dotted scenario keys (for example \"vehicle.0.r0\" = [0.4, 0.6])")
    axes, paths = [], {}
    for key, spec in _flatten(table):
        path = _axis_path(key, len(scenario.vehicles), source)
        if path in paths:
            raise SweepError(f"{source}: axes: {key!r} and {paths[path]!r} name the same key")
        paths[path] = key
        axes.append(Axis(key, path, _as_declared(path, _axis_values(key, spec, source), f"{source}: axes.{key}")))
    axes = tuple(axes)
    _check_axis_values(base, axes, source)
    times = _separation_times(doc.get("measure", {}), base, axes, len(scenario.vehicles), source)
    return Sweep(base=base, base_text=base_text, base_source=base_source, axes=axes,
                 separation_times=times, title=title, source=source, text=text)


def load_sweep(path) -> Sweep:
    """Read and validate a sweep file (a relative ``base`` is read beside it)."""
    path = Path(path)
    return parse_sweep(read_text(path, "the sweep", SweepError), str(path), path.parent)


def check_size(sweep: Sweep, yes: bool, limit: int = MAX_RUNS) -> None:
    """Refuse a sweep of more than ``limit`` runs unless ``yes``."""
    if sweep.size > limit and not yes:
        dims = " x ".join(f"{axis.size} ({axis.key})" for axis in sweep.axes)
        raise SweepError(f"{sweep.source}: the sweep has {sweep.size:,} runs ({dims}), more than the "
                         f"limit of {limit:,}: pass --yes to run it")
