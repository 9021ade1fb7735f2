"""The paper's two-vehicle experiments, run through the presets, and their measures.

* Cohesion (paper "Attraction and cohesion dynamics in a two vehicle system",
  Fig. 7): separation |r_1 - r_2| against time, time to contact, separation
  at 30 s against the mass ratio m21, with the coupling on and off.
* Controller (paper "Controlling cohesion between multiple vehicles", Fig. 8):
  speed and tilt of the controlled car against time, its path in the passive
  car's frame, the margin b (closest approach of the centres) and whether the
  cars touch.

Each measure is a plain function of a trajectory Dataset (``x``, ``y``,
``speed``, ``tilt`` per vehicle), so it applies to recorded trajectories too.
"""

from __future__ import annotations

import math

import numpy as np

from ..io import presets
from .runner import run_scenario


# ------------------------------------------------------------------ measures

def separation(ds, a=0, b=1) -> np.ndarray:
    """|r_a - r_b| (m) at every sample (NaN after a run ended)."""
    x, y = ds.x.values, ds.y.values
    return np.hypot(x[:, a] - x[:, b], y[:, a] - y[:, b])


def value_at(ds, values, t: float) -> float:
    """The value at the sample nearest to time t (s); NaN outside the samples."""
    times = ds.time.values
    if len(times) == 0 or not times[0] - 1e-9 <= t <= times[-1] + 1e-9:
        return math.nan
    return float(values[int(np.argmin(np.abs(times - t)))])


def cohesion_measures(run, ds, at: float = 30.0) -> dict:
    """Separation (m) against time, the first contact time (s, None without
    contact) and the separation at ``at`` seconds (the contact distance once
    the cars cohere)."""
    d = separation(ds)
    contact = min((c[0] for c in run.contacts), default=None) if run.contacts else None
    return dict(times=ds.time.values, separation=d, time_to_contact=contact,
                separation_at=value_at(ds, d, at), at=at, min_separation=float(np.nanmin(d)),
                outcome=list(run.outcome))


def controller_measures(run, ds, controlled=0, passive=1) -> dict:
    """Speed (m/s) and tilt (rad) of the controlled car against time; its path
    relative to the passive car, ``r_c - r_p`` in the lab's orientation (as the
    paper draws it) and turned into the passive car's heading frame (x along its
    heading); the margin b = the closest approach of the centres (m) before the
    run ended; whether they touched, and when."""
    x, y, heading = ds.x.values, ds.y.values, ds.heading.values
    dx, dy = x[:, controlled] - x[:, passive], y[:, controlled] - y[:, passive]
    c, s = np.cos(heading[:, passive]), np.sin(heading[:, passive])
    d = np.hypot(dx, dy)
    b = float(np.nanmin(d))
    if run.contacts:  # the located contact is closer than any sample
        b = min(b, float(np.hypot(*(run.final[controlled, :2] - run.final[passive, :2]))))
    contact = min((cc[0] for cc in run.contacts), default=None) if run.contacts else None
    return dict(times=ds.time.values, speed=ds.speed.values[:, controlled],
                tilt=ds.tilt.values[:, controlled], relative=np.column_stack([dx, dy]),
                relative_heading_frame=np.column_stack([c * dx + s * dy, -s * dx + c * dy]),
                margin=b, touched=contact is not None, time_to_contact=contact,
                outcome=list(run.outcome), t_end=float(run.t_end[0]))


# ---------------------------------------------------------------- experiments

def run_preset(name: str):
    """(scenario, run, dataset, summary) of a preset."""
    scenario = presets.load_preset(name)
    run, ds, summary = run_scenario(scenario)
    return scenario, run, ds, summary


def cohesion_experiment(ratios=presets.COHESION_RATIOS, duration: float = 30.0, slope: str = "tilt",
                        sheet: str = presets.SHEET, green: str = "exact") -> dict:
    """The cohesion experiment for each mass ratio, coupled and uncoupled,
    under the membrane's ``slope`` model ("tilt" or "height-profile") and
    Green's function ``green`` ("exact" or "disc"), on the membrane preset
    ``sheet`` (the paper does not state the two-car sheet's depression;
    paper-flat by default).

    Returns ``{"ratios": [...], "coupled": [measures...], "uncoupled": [...],
    "contact_distance": 2 R_v}``.
    """
    from ..io.scenario import parse

    out = dict(ratios=[float(r) for r in ratios], coupled=[], uncoupled=[], duration=duration, slope=slope,
               sheet=sheet, green=green)
    for ratio in ratios:
        for coupled, key in ((True, "coupled"), (False, "uncoupled")):
            scenario = parse(presets.cohesion_text(ratio, coupled, duration, slope, sheet, green),
                             f"<cohesion m21 = {ratio:g}{'' if coupled else ' uncoupled'}>")
            run, ds, _ = run_scenario(scenario)
            out[key].append(cohesion_measures(run, ds, min(30.0, duration)))
            out["contact_distance"] = 2 * scenario.vehicles[0].vehicle.radius
    return out


def controller_experiment(gains=presets.CONTROLLER_GAINS, matched: bool = False,
                          duration: float = 60.0, slope: str = "tilt", green: str = "exact") -> dict:
    """The controller experiment for each gain A, with the paper's gamma0
    (15 degrees) or the matched one (the model's tilt at the start), under
    the membrane's ``slope`` model and Green's function ``green``.

    Returns ``{"gains": [...], "gamma0_deg": float, "runs": [measures...],
    "contact_distance": 2 R_v}``.
    """
    from ..io.scenario import parse

    gamma0 = presets.matched_gamma0(slope, green) if matched else presets.PAPER_GAMMA0
    out = dict(gains=[float(g) for g in gains], gamma0_deg=gamma0, matched=matched, runs=[],
               duration=duration, slope=slope, green=green)
    for gain in gains:
        scenario = parse(presets.controller_text(gain, gamma0 if matched else None, duration, slope, green),
                         f"<controller A = {gain:g}>")
        run, ds, _ = run_scenario(scenario)
        m = controller_measures(run, ds)
        m["gain"] = float(gain)
        m["speed_limits"] = scenario.vehicles[0].speed.limits
        out["runs"].append(m)
        out["contact_distance"] = 2 * scenario.vehicles[0].vehicle.radius
    return out


def cohesion_table(result) -> list[dict]:
    """One row per mass ratio: separation at 30 s (coupled, uncoupled), time to contact."""
    rows = []
    for ratio, on, off in zip(result["ratios"], result["coupled"], result["uncoupled"]):
        rows.append(dict(m21=ratio, separation_at_30s=on["separation_at"],
                         separation_at_30s_uncoupled=off["separation_at"],
                         initial_separation=float(on["separation"][0]),
                         min_separation_uncoupled=off["min_separation"],
                         time_to_contact=on["time_to_contact"]))
    return rows


def controller_table(result) -> list[dict]:
    """One row per gain: margin b, b / 2R_v, touched, time to contact, end of the run."""
    two_rv = result["contact_distance"]
    return [dict(gain=m["gain"], margin=m["margin"], margin_over_2rv=m["margin"] / two_rv,
                 touched=m["touched"], time_to_contact=m["time_to_contact"], outcome=m["outcome"],
                 t_end=m["t_end"], initial_speed=float(m["speed"][0]),
                 initial_tilt_deg=math.degrees(float(m["tilt"][0])),
                 max_speed=float(np.nanmax(m["speed"])), **_limit_columns(m))
            for m in result["runs"]]


def _limit_columns(m) -> dict:
    """The motor limits of the controlled car (m/s) and whether it reached the top one."""
    if "speed_limits" not in m:
        return {}
    low, high = m["speed_limits"]
    return dict(min_speed=low, max_speed_limit=high,
                saturated=bool(np.nanmax(m["speed"]) >= high * (1 - 1e-9) or np.nanmin(m["speed"]) <= low * (1 + 1e-9)))


# ------------------------------------------------------------ preset outputs

def preset_outputs(name: str, scenario, run, ds, output, stem: str):
    """Extra figure and measures for a preset run of ``rubbersheet simulate``:
    the separation curve (cohesion; with the uncoupled twin dashed) or the
    controller's speed, tilt, relative path and margin. Returns the measures
    as JSON-ready numbers plus ``figure``: the path written (None for presets
    without extras)."""
    from .. import plot
    from ..io.files import save_figure
    from ..io.scenario import parse

    if name.startswith("cohesion-m21-"):
        ratio = float(name.split("-")[2])
        coupled = not name.endswith("-uncoupled")
        twin_scenario = parse(presets.cohesion_text(ratio, not coupled, scenario.duration), f"<{name} twin>")
        twin_run, twin_ds, _ = run_scenario(twin_scenario)
        on = cohesion_measures(run, ds, min(30.0, scenario.duration))
        off = cohesion_measures(twin_run, twin_ds, min(30.0, scenario.duration))
        if not coupled:
            on, off = off, on
        result = dict(ratios=[ratio], coupled=[on], uncoupled=[off], duration=scenario.duration,
                      contact_distance=2 * scenario.vehicles[0].vehicle.radius)
        path = save_figure(plot.separation_figure(result), output / f"{stem}-separation.png", dpi=120)
        row = cohesion_table(result)[0]
        return {**jsonable_row(row), "figure": str(path)}
    if name.startswith("controller-"):
        m = controller_measures(run, ds)
        m["gain"] = float(scenario.vehicles[0].speed.params[1])
        gamma0 = math.degrees(scenario.vehicles[0].speed.params[2])
        result = dict(gains=[m["gain"]], gamma0_deg=gamma0, runs=[m], duration=scenario.duration,
                      contact_distance=2 * scenario.vehicles[0].vehicle.radius)
        path = save_figure(plot.controller_figure(result), output / f"{stem}-controller.png", dpi=120)
        return {**jsonable_row(controller_table(result)[0]), "gamma0_deg": gamma0, "figure": str(path)}
    return None


def jsonable_row(row: dict) -> dict:
    out = {}
    for k, v in row.items():
        if isinstance(v, (np.floating, float)):
            v = None if not math.isfinite(float(v)) else float(v)
        elif isinstance(v, np.bool_):
            v = bool(v)
        out[k] = v
    return out


def describe_cohesion(result) -> str:
    lines = ["m21    sep(30 s) coupled  uncoupled  time to contact"]
    for row in cohesion_table(result):
        t = row["time_to_contact"]
        lines.append(f"{row['m21']:4.2f}   {row['separation_at_30s']:.4f} m          "
                     f"{row['separation_at_30s_uncoupled']:.4f} m   {'-' if t is None else f'{t:.2f} s'}")
    return "\n".join(lines)


def describe_controller(result) -> str:
    lines = [f"gamma0 = {result['gamma0_deg']:.3f} deg",
             "A      b (m)    b/2R_v  touched  v(0) (m/s)  tilt(0) (deg)  end"]
    for row in controller_table(result):
        lines.append(f"{row['gain']:4.1f}   {row['margin']:.4f}   {row['margin_over_2rv']:.3f}   "
                     f"{str(row['touched']):5}    {row['initial_speed']:.4f}      "
                     f"{row['initial_tilt_deg']:.3f}          {row['outcome'][0]} at {row['t_end']:.1f} s")
    return "\n".join(lines)
