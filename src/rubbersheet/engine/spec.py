"""One run specification: the only road from a scenario, a sweep point, an
ensemble or the Python API to the engine.

A run is a :class:`RunSpec`: the sheet, the vehicles (:class:`VehicleSetup`:
mechanics, speed law, start, noise) and the :class:`RunOptions`. Each run key
is declared once, as a field of :class:`RunOptions` with its :class:`Key`
(types, allowed values, unit, docs line). The scenario schema
(``io.scenario.RUN_KEYS``), the sweep's ``run.*`` axes with their units and the
table in docs/scenario.md are derived from these declarations (tests check the
docs). :func:`run` is the front door: :func:`engine_arguments` turns a spec
into the engine's arguments, then the deterministic engine
(:func:`rubbersheet.engine.simulate.simulate`) or the noisy one
(:func:`rubbersheet.engine.noise.simulate_ensemble`) runs them.

Adding a run key: one field here (its default and :class:`Key`), then its use
in :func:`engine_arguments` and the engine (docs/architecture.md).
"""

from __future__ import annotations

import dataclasses
import json
from typing import Callable, Optional

from ..physics.speed import SpeedLaw
from ..physics.vehicle import Vehicle
from .noise import Noise
from .simulate import (AUTO_DOP853_RTOL, CONTACT_MODES, INTEGRATORS, STOP_REASONS, initial_state)
from .swarm import METHODS as COUPLING_METHODS


class OneOf:
    """The check of a key whose value is one of a few names: callable as the
    other checks are, and it knows the names (for a "did you mean")."""

    def __init__(self, choices):
        self.choices = tuple(choices)

    def __call__(self, value) -> bool:
        return value in self.choices


def within(lo: float, hi: float, unit: str, open_low: bool = False):
    """``(check, what is allowed)`` of a number in [lo, hi] (or (lo, hi])."""
    check = (lambda v: lo < v <= hi) if open_low else (lambda v: lo <= v <= hi)
    return check, f"a number in {'(' if open_low else '['}{lo:g}, {hi:g}] ({unit})"


NUMBER = (int, float)


@dataclasses.dataclass(frozen=True)
class Key:
    """A run key's declaration: the TOML types it takes, its check, what is
    allowed (the words of an error), its unit (SI; ``""`` for none) and a
    docs line."""

    types: object
    check: Callable
    allowed: str
    unit: str = ""
    doc: str = ""
    sweepable: bool = True

    @property
    def rule(self) -> tuple:
        """``(types, check, allowed)``: the form io.scenario checks tables with."""
        return self.types, self.check, self.allowed


def _key(default, types, check, allowed, unit="", doc="", sweepable=True):
    return dataclasses.field(default=default,
                             metadata={"key": Key(types, check, allowed, unit, doc, sweepable)})


_DURATION = within(0.0, 86400.0, "s", open_low=True)
_SAMPLE_RATE = within(1e-3, 1e4, "Hz")
_AUTO_RTOL = f"{AUTO_DOP853_RTOL:g}".replace("e-0", "e-")  # 1e-7, as the docs write it
_NOISE_STEP = within(1e-6, 0.1, "s, the noisy scheme's fixed step")


@dataclasses.dataclass(frozen=True)
class RunOptions:
    """How a run is integrated: the ``[run]`` table of a scenario (SI units).

    The defaults are the scenario file's. ``atol`` None means ``rtol`` x 1e-3
    (:attr:`absolute_tolerance`), on every road."""

    duration: float = dataclasses.field(metadata={"key": Key(NUMBER, *_DURATION, "s", "simulated time")})
    sample_rate: float = _key(120.0, NUMBER, *_SAMPLE_RATE, "Hz", "output samples per second")
    rtol: float = _key(1e-9, NUMBER, lambda v: 1e-14 <= v < 1, "a number in [1e-14, 1)", "1",
                       "relative tolerance of the adaptive step")
    atol: Optional[float] = _key(None, NUMBER, lambda v: 1e-20 <= v < 1,
                                 "a number in [1e-20, 1) (default rtol x 1e-3)", "m, rad",
                                 "absolute tolerance (default rtol x 1e-3)")
    coupled: bool = _key(True, bool, lambda v: True, "true or false", "",
                         "one system (every vehicle loads the sheet the others feel), or each alone")
    stop_on: tuple = _key(STOP_REASONS, list, lambda v: all(s in STOP_REASONS for s in v),
                          "a list of " + ", ".join(f"'{s}'" for s in STOP_REASONS), "",
                          "the events that end a run", sweepable=False)
    contact: str = _key("stop", str, OneOf(CONTACT_MODES),
                        "'stop' (contact is an event; it ends the run if in stop_on) or 'cohere' "
                        "(touching vehicles go on as one rigid group)", "", "what a contact does")
    coupling: str = _key("auto", str, OneOf(COUPLING_METHODS), "'auto', 'direct' or 'fmm'", "",
                         "how coupled vehicles' slopes are summed")
    integrator: str = _key("auto", str, OneOf(("auto", *INTEGRATORS)),
                           f"'auto' (the cheaper at rtol: DOP853 for rtol <= {_AUTO_RTOL}), 'dopri5' or 'dop853'",
                           "", "the adaptive integrator of noise-free runs")
    seed: int = _key(0, int, lambda v: v >= 0, "an integer >= 0 (the noise's random seed)", "",
                     "the noise's random seed")
    trials: int = _key(1, int, lambda v: 1 <= v <= 100_000, "an integer in [1, 100000]", "",
                       "trials of the ensemble")
    noise_step: float = _key(1e-3, NUMBER, *_NOISE_STEP, "s", "the noisy scheme's fixed step")
    max_steps: int = _key(10_000_000, int, lambda v: 1 <= v <= 10**10, "an integer in [1, 1e10]", "",
                          "the most steps one run may take")

    def __post_init__(self):
        object.__setattr__(self, "stop_on", tuple(self.stop_on))

    @property
    def absolute_tolerance(self) -> float:
        """``atol``, or ``rtol`` x 1e-3 when it is not given (m and rad)."""
        return self.rtol * 1e-3 if self.atol is None else float(self.atol)


def run_keys() -> dict:
    """``{name: Key}`` of every run key, in declaration order."""
    return {f.name: f.metadata["key"] for f in dataclasses.fields(RunOptions)}


def run_defaults() -> dict:
    """``{name: default}`` of the run keys that have one (duration has none)."""
    return {f.name: f.default for f in dataclasses.fields(RunOptions)
            if f.default is not dataclasses.MISSING}


def run_keys_table() -> str:
    """The Markdown table of the run keys (docs/scenario.md holds it verbatim)."""
    rows = ["| key | default | unit | allowed | what it is |", "|---|---|---|---|---|"]
    for name, key in run_keys().items():
        default = run_defaults().get(name, dataclasses.MISSING)
        shown = ("required" if default is dataclasses.MISSING else "rtol x 1e-3" if default is None
                 else json.dumps(list(default) if isinstance(default, tuple) else default))
        rows.append(f"| `{name}` | {shown} | {key.unit or '-'} | {key.allowed} | {key.doc} |")
    return "\n".join(rows)


@dataclasses.dataclass(frozen=True)
class VehicleSetup:
    """One vehicle of a run: mechanics, speed law, start (SI, radians), noise.

    The start is polar (``r0`` m, ``phi0`` rad, ``heading0`` rad from the
    outward radial direction); ``state``, when given, is the lab-frame start
    ``(x m, y m, psi rad)`` itself (the API's ``initial=``), used as given."""

    name: str
    vehicle: Vehicle
    speed: SpeedLaw
    r0: float
    phi0: float
    heading0: float
    noise: Noise = Noise()
    state: Optional[tuple] = None

    def initial_state(self) -> tuple:
        """``(x, y, psi)`` of the start (engine.simulate.initial_state)."""
        return self.state if self.state is not None else initial_state(self.r0, self.phi0, self.heading0)


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """A whole run: the sheet (a Membrane, or a field of engine.fields), the
    vehicles and the options."""

    sheet: object
    vehicles: tuple
    options: RunOptions

    @property
    def noisy(self) -> bool:
        """Whether the run is an ensemble: several trials or any noise."""
        return self.options.trials > 1 or any(not v.noise.is_zero for v in self.vehicles)


def polar_runs(sheet, vehicles, speeds, starts, noises=None, **options) -> RunSpec:
    """A spec from polar ``starts`` ((r0 m, phi0 rad, heading0 rad), ...),
    with one Vehicle, SpeedLaw and Noise for all (or a sequence, one per
    start); the vehicles are named ``run0``, ``run1``, ...; ``options``: RunOptions."""
    n = len(starts)
    each = lambda x: list(x) if isinstance(x, (list, tuple)) else [x] * n
    noises = each(Noise() if noises is None else noises)
    setups = tuple(VehicleSetup(f"run{k}", vehicle, law, r0, phi0, heading0, noise)
                   for k, (vehicle, law, noise, (r0, phi0, heading0))
                   in enumerate(zip(each(vehicles), each(speeds), noises, starts)))
    return RunSpec(sheet, setups, RunOptions(**options))


def _field(sheet):
    from ..physics.membrane import Membrane
    from .fields import MembraneField

    return MembraneField(sheet) if isinstance(sheet, Membrane) else sheet


def engine_arguments(spec: RunSpec, ensemble: Optional[bool] = None) -> dict:
    """The keyword arguments of the engine for ``spec``: those of
    engine.simulate.simulate, and for an ensemble (default: a noisy spec)
    those of engine.noise.simulate_ensemble (``noises``, ``trials``, ``seed``, ``step``)."""
    o, setups = spec.options, spec.vehicles
    arguments = dict(field=_field(spec.sheet), vehicles=[s.vehicle for s in setups],
                     initial=[s.initial_state() for s in setups], duration=o.duration,
                     speeds=[s.speed for s in setups], sample_rate=o.sample_rate, rtol=o.rtol,
                     atol=o.absolute_tolerance, coupled=o.coupled, stop_on=o.stop_on, max_steps=o.max_steps,
                     contact=o.contact, coupling=o.coupling, integrator=o.integrator)
    if spec.noisy if ensemble is None else ensemble:
        arguments.update(noises=[s.noise for s in setups], trials=o.trials, seed=o.seed, step=o.noise_step)
    return arguments


def run(spec: RunSpec, progress=None):
    """Run ``spec``: a :class:`~rubbersheet.engine.simulate.Run`, or for a
    noisy spec the :class:`~rubbersheet.engine.noise.Ensemble` of all its
    trials (:func:`run_ensemble`). ``progress(fraction)`` as the engine's."""
    if spec.noisy:
        return run_ensemble(spec, progress)
    from .simulate import simulate

    return simulate(**engine_arguments(spec, ensemble=False), progress=progress)


def run_ensemble(spec: RunSpec, progress=None, first_trial: int = 0, trials: Optional[int] = None):
    """The :class:`~rubbersheet.engine.noise.Ensemble` of trials
    ``first_trial, ..., first_trial + trials - 1`` of ``spec`` (default all of
    ``options.trials``); a spec without noise gives its deterministic run in
    every trial."""
    from .noise import simulate_ensemble

    arguments = engine_arguments(spec, ensemble=True)
    if trials is not None:
        arguments["trials"] = trials
    return simulate_ensemble(**arguments, first_trial=first_trial, progress=progress)
