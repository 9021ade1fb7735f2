"""Run a scenario end to end: engine, trajectory, summary.

:func:`simulate_scenario` gives the trajectory as an
:class:`~rubbersheet.io.trajectory.Trajectory` (no xarray: what ``rubbersheet
simulate`` and ``demo`` write), :func:`run_scenario` as an xarray Dataset.
"""

from __future__ import annotations

import math

import numpy as np

from ..analysis.summary import summarize
from ..engine.simulate import IntegrationError
from ..engine.spec import run as run_spec, run_ensemble as run_spec_ensemble
from ..io.citation import with_citation
from ..io.trajectory import Trajectory


def simulate_scenario(scenario, progress=None):
    """Simulate a validated :class:`~rubbersheet.io.scenario.Scenario`.

    Returns ``(run, trajectory, summary)``: the engine's run (an ensemble for
    a noisy scenario, :func:`ensemble_trajectory`), its
    :class:`~rubbersheet.io.trajectory.Trajectory` and the JSON summary, whose
    ``output`` is empty until the caller writes the files and whose
    ``citation`` is the paper's (:mod:`rubbersheet.io.citation`).
    ``progress(fraction)``: see :func:`~rubbersheet.engine.simulate.simulate`.
    """
    if scenario.noisy:
        return ensemble_trajectory(scenario, progress)
    setups = scenario.vehicles
    try:
        run = run_spec(scenario.spec, progress)
    except IntegrationError as exc:
        raise ValueError(integration_failure(scenario, exc)) from None
    names = [v.name for v in setups]
    return (run, Trajectory.from_run(run, names, scenario.text),
            with_citation(summarize(run, names, scenario.duration, speeds=[v.speed for v in setups])))


def run_scenario(scenario, progress=None):
    """:func:`simulate_scenario` with the trajectory as an xarray Dataset
    (:mod:`rubbersheet.io.trajectory`): ``(run, dataset, summary)``."""
    run, trajectory, summary = simulate_scenario(scenario, progress)
    return run, trajectory.to_dataset(), summary


def ensemble_trajectory(scenario, progress=None, first_trial: int = 0, trials=None):
    """The trials of a noisy scenario (engine.noise.simulate_ensemble): one
    column per (trial, vehicle) named ``NAME.tK``; the trajectory adds the
    coordinates ``trial`` and ``template`` (the vehicle's name) and the
    variable ``epsilon`` (the imbalance each trial drew); the summary adds
    ``ensemble`` (analysis.ensemble). Returns ``(ensemble, trajectory, summary)``."""
    from ..analysis.ensemble import summarize_ensemble, trial_name

    setups = scenario.vehicles
    e = run_spec_ensemble(scenario.spec, progress, first_trial, trials)
    names = [trial_name(setups[i].name, k) for k, i in zip(e.trial, e.vehicle)]
    trajectory = Trajectory.from_run(e.run, names, scenario.text)
    trajectory.coords.update(trial=(("vehicle",), np.asarray(e.trial), {}),
                             template=(("vehicle",), np.array([setups[i].name for i in e.vehicle]), {}))
    trajectory.variables["epsilon"] = (("vehicle",), np.asarray(e.bias, dtype=float),
                                       {"units": "1", "long_name": "imbalance epsilon of the trial"})
    return e, trajectory, summarize_ensemble(e.run, names, scenario.duration, e.trial)


def run_ensemble(scenario, progress=None, first_trial: int = 0, trials=None):
    """:func:`ensemble_trajectory` with the trajectory as an xarray Dataset:
    ``(ensemble, dataset, summary)``."""
    e, trajectory, summary = ensemble_trajectory(scenario, progress, first_trial, trials)
    return e, trajectory.to_dataset(), summary


def integration_failure(scenario, exc) -> str:
    """One line: which vehicle of ``scenario``, when and why its integration failed."""
    if exc.vehicle is not None:
        who = f"vehicle {scenario.vehicles[exc.vehicle].name!r} (vehicle.{exc.vehicle})"
    elif len(scenario.vehicles) == 1:
        who = f"vehicle {scenario.vehicles[0].name!r}"
    else:
        who = f"the coupled system of {len(scenario.vehicles)} vehicles"
    return (f"{scenario.source}: the integration of {who} failed at t = {exc.t:.6g} s of "
            f"{scenario.duration:g} s: {exc.reason} (the scenario's numbers may be extreme; "
            "a looser run.rtol or a shorter run.duration may help)")


def describe(summary, max_vehicles: int = 20) -> str:
    """A few human lines about a run (for many vehicles: the first few and a count)."""
    lines = []
    everyone = summary["vehicles"]
    if len(everyone) > max_vehicles:
        outcomes = {}
        for v in everyone:
            outcomes[v["outcome"]] = outcomes.get(v["outcome"], 0) + 1
        lines.append(f"{len(everyone)} vehicles: " + ", ".join(f"{k} {n}" for k, n in sorted(outcomes.items()))
                     + f"; the first {max_vehicles // 2}:")
        everyone = everyone[:max_vehicles // 2]
    for v in everyone:
        prec = v["precession_deg"]
        by = v.get("stopped_by")
        cause = "" if not by else f" (by {by['vehicle']}: {by['event']})"
        lines.append(f"{v['name']}: {v['outcome']}{cause} at t = {v['t_end']:.2f} s, r in "
                     f"[{v['r_min']:.3f}, {v['r_max']:.3f}] m, {v['n_periapsides']} periapsides"
                     + ("" if prec is None or math.isnan(prec) else f", precession {prec:+.1f} deg/period")
                     + (f", speed at its motor limit in {100 * v['saturated_fraction']:.0f}% of samples "
                        f"(limits {v['min_speed']:.3g} to {v['max_speed']:.3g} m/s)" if v.get("saturated") else ""))
    lines += [describe_ensemble(e) for e in summary.get("ensemble", [])]
    return "\n".join(lines)


def describe_ensemble(e: dict) -> str:
    """One line: a vehicle's trials, outcomes and the mean +- spread of each measure."""
    def stat(key, unit, spec):
        m = e[key]
        if m["mean"] is None:
            return f"{key} -"
        if m["spread"] is None:
            return f"{key} {format(m['mean'], spec)}{unit} (n = {m['n']})"
        return f"{key} {format(m['mean'], spec)} +- {format(m['spread'], spec.lstrip('+'))}{unit} (spread, n = {m['n']})"

    outcomes = ", ".join(f"{k} {n}" for k, n in sorted(e["outcomes"].items()))
    return (f"{e['vehicle']}: {e['trials']} trials ({outcomes}): " + stat("precession_deg", " deg", "+.1f")
            + ", " + stat("r_c", " m", ".3f") + ", " + stat("half_life_rev", " rev", ".2f"))
