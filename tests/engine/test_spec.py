"""The run specification (engine.spec): one declaration per run key, and
every key reaching the engine the same way from every road: a scenario run
(``rubbersheet simulate``), a sweep axis, an ensemble and the Python API.

The roads are recorded where they meet the engine (engine.simulate.simulate,
engine.noise.simulate_ensemble); the recorder stops the run there, so the
property tests compile nothing. The last tests run the engine for real and
compare results bit for bit.
"""

import dataclasses
import inspect
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import rubbersheet as rs
from rubbersheet.analysis.orbits import final_outcomes
from rubbersheet.engine import noise as noise_mod
from rubbersheet.engine import simulate as simulate_mod
from rubbersheet.engine import spec
from rubbersheet.experiments.runner import ensemble_trajectory, simulate_scenario
from rubbersheet.io import scenario as scenario_mod
from rubbersheet.sweep.run import compute_chunk, is_ensemble
from rubbersheet.sweep.spec import RUN_AXIS_KEYS, SweepError, parse_sweep, toml_text
from support.scenarios import two_cars

DOCS = Path(__file__).resolve().parents[2] / "docs"

BASE = two_cars(2.0)
NOISE = {"heading_diffusion": 1e-3}

# A value other than the default for every key a run can be given (TOML units).
# The tests below fail for a key of the spec that is missing here.
RUN_VALUES = dict(duration=3.0, sample_rate=7.0, rtol=1e-7, atol=1e-11, coupled=False, stop_on=["cap", "frame"],
                  contact="cohere", coupling="direct", integrator="dop853", seed=5, trials=3, noise_step=2e-3,
                  max_steps=123456)
VEHICLE_VALUES = dict(mass=0.2, radius=0.04, com_offset=0.012, lateral_offset=0.001, C=0.05, epsilon=0.01,
                      drive_compliance=0.05, chassis="paper", speed=0.15, r0=0.5, phi0=30.0, heading0=70.0)
CONTROLLER_VALUES = dict(kind="constant", gain=4.0, gamma0=12.0, v0=0.18, max_speed=0.3, min_speed=0.01)
CONTROLLER_BASE = dict(gain=2.0, gamma0=10.0)
# keys that a noise-free run does not use (the noisy scheme's; a correlation time without a jitter)
NOISE_ONLY = ("run.seed", "run.noise_step", "vehicle.0.noise.speed_correlation_time")
NOISE_VALUES = dict(heading_diffusion=2e-3, speed_jitter=0.02, speed_correlation_time=0.5, bias_std=0.01)
NOT_SET_ALONE = {"controller": ("file", "tilts", "relative_speeds", "slopes")}  # the table law: its own test


BASE_VALUE = object()   # _document: the key as the base has it


class Reached(Exception):
    """Raised by the recorder: the road reached the engine."""


@pytest.fixture
def recorder(monkeypatch):
    """The engine's arguments of every call (the run stops there)."""
    calls = []

    real_ensemble = noise_mod.simulate_ensemble
    signatures = {"simulate": inspect.signature(simulate_mod.simulate),
                  "simulate_ensemble": inspect.signature(real_ensemble)}

    def record(engine):
        def called(*args, **kwargs):
            calls.append((engine, dict(signatures[engine].bind(*args, **kwargs).arguments)))
            if engine == "simulate_ensemble" and all(q.is_zero for q in kwargs["noises"]):
                real_ensemble(*args, **kwargs)   # noise-free trials: on to the deterministic engine
            raise Reached
        return called

    monkeypatch.setattr(simulate_mod, "simulate", record("simulate"))
    monkeypatch.setattr(noise_mod, "simulate", record("simulate"))
    monkeypatch.setattr(noise_mod, "simulate_ensemble", record("simulate_ensemble"))
    return calls


def _document(noisy: bool, path: tuple = (), value=BASE_VALUE) -> dict:
    """The base (the heavy and the light car, coupled, 2 s), noisy or not, with ``path`` set
    to ``value`` (if given); for a controller key the first car has a tilt controller."""
    doc = tomllib.loads(BASE)
    if noisy:
        for table in doc["vehicle"]:
            table["noise"] = dict(NOISE)
    if "controller" in path:
        doc["vehicle"][0]["controller"] = dict(CONTROLLER_BASE)
    if value is not BASE_VALUE:
        node = doc
        for part in path[:-1]:
            node = node[int(part)] if isinstance(node, list) else node.setdefault(part, {})
        node[path[-1]] = value
    return doc


def _per_vehicle(call) -> tuple:
    """A call's arguments as (options, [one tuple per vehicle]): batches of
    several points compare vehicle by vehicle."""
    engine, kwargs = call
    vehicle_keys = ("vehicles", "initial", "speeds", "noises")
    options = {k: v for k, v in kwargs.items() if k not in vehicle_keys and k not in ("progress", "first_trial")}
    options["field"] = options["field"].membrane
    n = len(kwargs["vehicles"])
    rows = [tuple(tuple(kwargs[k][i]) if k == "initial" else kwargs[k][i] for k in vehicle_keys if k in kwargs)
            for i in range(n)]
    return engine, options, rows


def _road(calls, run) -> tuple:
    """The engine's arguments where ``run`` reaches it (for noise-free
    trials of an ensemble: the deterministic engine's)."""
    return _calls(calls, run)[-1]


def _calls(calls, run) -> list:
    """Every engine call ``run`` makes on its way (an ensemble, then its
    deterministic trials), as :func:`_per_vehicle`."""
    del calls[:]
    with pytest.raises(Reached):
        run()
    assert 1 <= len(calls) <= 2
    return [_per_vehicle(call) for call in calls]


def _scenario_road(doc):
    scenario = scenario_mod.from_document(doc)
    return lambda: (ensemble_trajectory(scenario) if scenario.noisy else simulate_scenario(scenario))


def _sweep_road(noisy: bool, key: str, value):
    sweep = parse_sweep(toml_text({"base": _document(noisy, tuple(key.split("."))), "axes": {key: [value]}}))
    return lambda: compute_chunk(sweep, 0, 1)


def _sweep_form(road: tuple, ensemble: bool) -> tuple:
    """What a sweep changes on purpose: no samples for the trials of an
    ensemble sweep (their measures come from the apsides), and no contact
    among uncoupled vehicles."""
    engine, options, rows = road
    options = dict(options)
    if ensemble:
        options["sample_rate"] = None
    if not options["coupled"]:
        options["stop_on"] = tuple(s for s in options["stop_on"] if s != "contact")
    return engine, options, rows


def _keys():
    """Every (dotted key, TOML value) a run can be given, generated from the spec and the schema."""
    out = [(f"run.{k}", RUN_VALUES[k]) for k in spec.run_keys()]
    out += [(f"vehicle.0.{k}", VEHICLE_VALUES[k]) for k in scenario_mod.VEHICLE_KEYS
            if k not in ("name", "preset", "controller", "noise")]
    out += [(f"vehicle.0.controller.{k}", CONTROLLER_VALUES[k]) for k in scenario_mod.CONTROLLER_KEYS
            if k not in NOT_SET_ALONE["controller"]]
    out += [(f"vehicle.0.noise.{k}", NOISE_VALUES[k]) for k in scenario_mod.NOISE_KEYS]
    return out


@pytest.mark.parametrize("noisy", [False, True], ids=["deterministic", "noisy"])
@pytest.mark.parametrize("key,value", _keys(), ids=[k for k, _ in _keys()])
def test_every_key_reaches_the_engine_alike_from_scenario_and_sweep(recorder, key, value, noisy):
    path = tuple(key.split("."))
    doc = _document(noisy, path, value)
    try:
        scenario_mod.from_document(doc)
    except scenario_mod.ScenarioError as exc:
        # refused (cohesion with noise): a sweep axis refuses it alike, with the same words
        with pytest.raises(SweepError) as refused:
            _sweep_road(noisy, key, value)
        assert str(refused.value).endswith(str(exc).split(": ", 1)[1])
        return
    by_scenario = _road(recorder, _scenario_road(doc))
    assert _calls(recorder, _scenario_road(doc)) != _calls(recorder, _scenario_road(_document(noisy, path))) or \
        (not noisy and key in NOISE_ONLY)   # the value arrived
    if path[0] == "run" and path[1] not in RUN_AXIS_KEYS:
        assert path[1] == "stop_on"   # a list: a scenario key, not an axis
        return
    ensemble = is_ensemble(parse_sweep(toml_text({"base": _document(noisy, path), "axes": {key: [value]}})))
    by_sweep = _road(recorder, _sweep_road(noisy, key, value))
    assert _sweep_form(by_sweep, ensemble) == _sweep_form(by_scenario, ensemble)


@pytest.mark.parametrize("key", [k for k in spec.run_keys() if k not in ("duration", "coupled")])
def test_every_run_key_reaches_the_engine_alike_from_the_api(recorder, key):
    doc = _document(False, ("run", key), RUN_VALUES[key])
    scenario = scenario_mod.from_document(doc)
    by_scenario = _road(recorder, _scenario_road(doc))
    value = getattr(scenario.run, key)
    starts = [v.initial_state() for v in scenario.vehicles]
    if key in ("seed", "trials", "noise_step"):
        with pytest.raises(ValueError, match=f"{key} = .* is not allowed: simulate takes the run options"):
            rs.simulate(scenario.membrane, [v.vehicle for v in scenario.vehicles], duration=scenario.duration,
                        initial=starts, **{key: value})
        return

    def api():
        return rs.simulate(scenario.membrane, [v.vehicle for v in scenario.vehicles], initial=starts,
                           duration=scenario.duration, speed=[v.speed for v in scenario.vehicles], **{key: value})

    assert _road(recorder, api) == by_scenario


# ---------------------------------------------------------------- real runs, bit for bit


def test_a_sweep_over_the_integrator_gives_what_simulate_gives():
    """The sweep gives each integrator's own result (it once ran every point
    with the default): coupled two cars, 2 s, rtol 1e-6."""
    from rubbersheet.sweep import measures

    base = _document(False, ("run", "rtol"), 1e-6)
    sweep = parse_sweep(toml_text({"base": base, "axes": {"run.integrator": ["dopri5", "dop853"]}}))
    result = compute_chunk(sweep, 0, 2)
    steps = []
    for row, integrator in enumerate(["dopri5", "dop853"]):
        doc = _document(False, ("run", "rtol"), 1e-6)
        doc["run"]["integrator"] = integrator
        scenario = scenario_mod.from_document(doc)
        run, _, _ = simulate_scenario(scenario)
        alone = measures.empty_results(1, 2, len(sweep.separation_times), False)
        outcomes = final_outcomes(run.outcome, run.t_end)
        for k, setup in enumerate(scenario.vehicles):
            measures.fill_vehicle(alone, 0, k, run, k, setup.r0, outcomes)
        for name in ("t_end", "r_min", "r_max", "n_periapsides", "precession_deg", "n_steps"):
            np.testing.assert_array_equal(result.arrays[name][row], alone[name][0], err_msg=name)
        steps.append(tuple(run.n_steps))
    assert steps[0] != steps[1]   # the two integrators differ: the axis arrived


def test_the_api_and_the_scenario_give_the_same_run():
    scenario = scenario_mod.from_document(_document(False, ("run", "integrator"), "dopri5"))
    run, _, _ = simulate_scenario(scenario)
    api = rs.simulate(scenario.membrane, [v.vehicle for v in scenario.vehicles], duration=scenario.duration,
                      initial=[v.initial_state() for v in scenario.vehicles], integrator="dopri5",
                      sample_rate=scenario.sample_rate)
    np.testing.assert_array_equal(api.states, run.states)
    np.testing.assert_array_equal(api.final, run.final)
    assert math.isclose(api.t_end[0], scenario.duration)


def test_speed_laws_slope_models_and_outcomes_are_declared_once():
    from rubbersheet.physics import greens, speed
    from rubbersheet.sweep import measures

    assert scenario_mod.CONTROLLER_KEYS["kind"][1].choices == speed.LAW_NAMES
    assert scenario_mod.MEMBRANE_KEYS["slope"][1].choices == tuple(greens.SLOPE_WEIGHTS) == tuple(greens.SLOPE_DOCS)
    laws = {"constant": speed.constant(0.2), "tilt": speed.tilt_controller(0.2, 4.0, 0.2),
            "table": speed.table([0.0, 0.2], [1.0, 1.5], 0.2)}
    assert set(laws) == set(speed.LAW_NAMES)
    for name, law in laws.items():
        assert speed.describe(law)["kind"] == name
        assert speed.LAW_NAMES[speed.builtin_kind(law.kernel)] == name
    assert measures.OUTCOMES[:len(simulate_mod.OUTCOMES)] == simulate_mod.OUTCOMES
    assert spec.run_keys()["integrator"].check.choices == ("auto", *simulate_mod.INTEGRATORS)


def test_the_api_offers_the_spec():
    spec_of = rs.run_spec(rs.Membrane.preset("paper-D13.9"), rs.Vehicle.preset("paper-heavy"), r0=[0.6, 0.8],
                          duration=3.0, integrator="dop853")
    assert isinstance(spec_of, rs.RunSpec) and isinstance(spec_of.options, rs.RunOptions)
    assert [v.name for v in spec_of.vehicles] == ["vehicle0", "vehicle1"]
    assert (spec_of.options.integrator, spec_of.options.coupled, spec_of.options.duration) == ("dop853", False, 3.0)
