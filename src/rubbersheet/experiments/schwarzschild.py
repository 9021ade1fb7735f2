"""Programming a Schwarzschild analog, verified by simulation: the engine
drives the car with a designed speed table (spacetime.design) and its
precession and path are measured, not computed from the design formula
(docs/spacetime.md, "Programming a Schwarzschild analog").
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicSpline

from ..analysis.orbits import precession_per_period
from ..analysis.summary import saturation
from ..engine.spec import polar_runs, run as run_spec
from ..physics.membrane import _require
from ..spacetime.geodesic import geodesic
from ..spacetime.schwarzschild import schwarzschild

OFFSET = 0.01        # near-circular starts: r0 = r_c (1 + OFFSET), heading 90 deg (an apoapsis)
PERIODS = 4          # radial periods simulated at each radius
RTOL = 1e-10


def _radial_period(design, r_c):
    """About one radial period at r_c (s): (2 pi + Delta phi) r_c / v_c."""
    prec = design.target(r_c) if design.target is not None else 0.0
    return float((2 * math.pi + prec) * r_c / design.circular_speed(r_c))


def near_circular_precession(design, radii, *, offset: float = OFFSET, periods: int = PERIODS,
                             rtol: float = RTOL) -> dict:
    """Simulated precession per radial period (rad) of near-circular orbits.

    At each r_c of ``radii`` the car starts at r_c (1 + offset), heading 90
    deg, with the nominal speed whose circular orbit is r_c
    (``design.law_for``), alone on the sheet, and drives ``periods`` radial
    periods; the precession is the mean periapsis advance minus 2 pi
    (analysis.orbits). Returns arrays ``radius`` (m), ``target``,
    ``simulated``, ``difference`` (rad), ``saturated`` (fraction of samples at a
    motor limit) and the nominal speeds ``v0`` (m/s)."""
    radii = np.asarray(radii, dtype=float)
    _require("radii", list(radii), radii.size >= 1 and bool(np.all((radii >= design.r_min * (1 - 1e-9))
                                                                   & (radii <= design.r_max * (1 + 1e-9)))),
             f"must lie in the designed range [{design.r_min:.4g}, {design.r_max:.4g}] m")
    laws = [design.law_for(float(r)) for r in radii]
    starts = [(float(r) * (1 + offset), 0.0, math.pi / 2) for r in radii]
    duration = (periods + 0.7) * max(_radial_period(design, float(r)) for r in radii)
    sheet = design.sheet
    run = run_spec(polar_runs(sheet.membrane, sheet.vehicle, laws, starts, duration=duration, coupled=False,
                              sample_rate=10.0, rtol=rtol, stop_on=("cap", "frame")))
    simulated = np.array([np.nan if (p := precession_per_period(a)) is None else p for a in run.apsides])
    target = np.asarray(design.target(radii), dtype=float)
    return dict(radius=radii, target=target, simulated=simulated, difference=simulated - target,
                saturated=np.array(saturation(run, laws)), v0=np.array([law.nominal_speed for law in laws]))


def schwarzschild_geodesic(orbit: dict, periods: float, samples: int = 20001):
    """The equatorial Schwarzschild geodesic from the apoapsis (project's own
    integrator, spacetime.geodesic): (phi, r) arrays over ``periods`` radial
    periods, phi increasing from 0."""
    M, ra, E, L = orbit["mass"], orbit["r_apoapsis"], orbit["energy"], orbit["angular_momentum"]
    metric = schwarzschild(M)
    f = 1.0 - 2.0 * M / ra
    u = np.array([E / f, 0.0, 0.0, L / ra**2])
    # proper time for the azimuth: dphi/dtau = L / r^2 <= L / r_p^2
    span = periods * 2.5 * math.pi * ra**2 / L
    tau = np.linspace(0.0, span, samples)
    geo = geodesic(metric, np.array([0.0, ra, math.pi / 2, 0.0]), u, (0.0, span), samples=tau,
                   record_apsides=False, rtol=1e-13, atol=1e-15)
    return geo.coordinates[:, 3], geo.coordinates[:, 1]


def eccentric_path(design, *, periods: int = 5, rtol: float = 1e-11) -> dict:
    """The designed eccentric orbit simulated against the Schwarzschild
    geodesic: the car starts at the apoapsis, heading 90 deg, at the law's
    nominal speed, for ``periods`` radial periods; r(phi) of the car against
    the geodesic's at the car's azimuths. Returns ``phi`` (rad), ``r_car``,
    ``r_geodesic`` (m), ``max_error`` (m), ``precession`` (simulated and
    exact, rad) and ``saturated``."""
    orbit = design.orbit
    _require("design", design.kind, orbit is not None, "must be an eccentric design (design_eccentric)")
    ra, rp = orbit["r_apoapsis"], orbit["r_periapsis"]
    phi_geo, r_geo = schwarzschild_geodesic(orbit, periods + 0.5)
    exact_prec = float(_precession_from(phi_geo, r_geo))
    sweep = periods * (2 * math.pi + exact_prec)
    v_mean = design.law.nominal_speed * float(np.mean(design.exact(np.linspace(rp, ra, 50))[0]))
    duration = 1.3 * sweep * ra / v_mean
    law = design.law
    sheet = design.sheet
    run = run_spec(polar_runs(sheet.membrane, sheet.vehicle, law, [(ra, 0.0, math.pi / 2)], duration=duration,
                              sample_rate=20.0, rtol=rtol, stop_on=("cap", "frame")))
    xy = run.states[:, 0, :2]
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    phi = np.unwrap(np.arctan2(xy[:, 1], xy[:, 0]))
    keep = phi <= sweep
    phi, r_car = phi[keep], np.hypot(xy[keep, 0], xy[keep, 1])
    r_ref = CubicSpline(phi_geo, r_geo)(phi)
    precession = precession_per_period(run.apsides[0])
    return dict(phi=phi, r_car=r_car, r_geodesic=r_ref, max_error=float(np.max(np.abs(r_car - r_ref))),
                precession=dict(simulated=precession, geodesic=exact_prec),
                sweep=sweep, saturated=saturation(run, [law])[0])


def _precession_from(phi, r):
    """Azimuth between the first two periapsides of a sampled r(phi) minus 2 pi (rad)."""
    spline = CubicSpline(phi, r)
    roots = spline.derivative().roots(extrapolate=False)
    peri = [x for x in roots if spline(x, 2) > 0]
    _require("periods", len(peri), len(peri) >= 2, "too short a geodesic: fewer than two periapsides")
    return peri[1] - peri[0] - 2 * math.pi


def programme(membrane_preset: str = "paper-D13.9", vehicle_preset: str = "paper-heavy", mass: float = 0.02,
              r_min: float = 0.4, r_max: float = 0.8, *, radii: int = 8, r_periapsis=None, r_apoapsis=None,
              target=None, periods: int = 5, near_periods: int = PERIODS, max_speed=None,
              min_speed=None) -> dict:
    """The whole design: the near-circular table for ``target`` (default
    Schwarzschild with ``mass``, m) over [r_min, r_max] verified at ``radii``
    geometrically spaced radii, and the eccentric design for (mass,
    r_periapsis, r_apoapsis) (default: the middle half of the range) verified
    over ``periods`` radial periods (``near_periods`` for the near-circular
    orbits). Returns the designs and results."""
    from ..physics.membrane import Membrane
    from ..physics.vehicle import Vehicle
    from ..spacetime import design as spacetime_design

    _require("radii", radii, int(radii) >= 2, "must be >= 2")
    membrane, vehicle = Membrane.preset(membrane_preset), Vehicle.preset(vehicle_preset)
    target = spacetime_design.schwarzschild_target(mass) if target is None else target
    limits = dict(max_speed=max_speed, min_speed=min_speed)
    near = spacetime_design.design_near_circular(membrane, vehicle, target, r_min, r_max, **limits)
    precession = near_circular_precession(near, np.geomspace(r_min, r_max, int(radii)), periods=near_periods)
    span = r_max - r_min
    rp = r_min + 0.25 * span if r_periapsis is None else r_periapsis
    ra = r_max - 0.25 * span if r_apoapsis is None else r_apoapsis
    eccentric = spacetime_design.design_eccentric(membrane, vehicle, mass, rp, ra, **limits)
    path = eccentric_path(eccentric, periods=periods)
    return dict(membrane=membrane_preset, vehicle=vehicle_preset, mass=mass, near=near, precession=precession,
                eccentric=eccentric, path=path, periods=periods)


def summary(result: dict) -> dict:
    """The JSON-able summary of :func:`programme` (degrees, m, m/s)."""
    near, prec, ecc, path = result["near"], result["precession"], result["eccentric"], result["path"]
    rows = [dict(radius=float(r), target_deg=math.degrees(t), simulated_deg=math.degrees(s),
                 difference_deg=math.degrees(s - t), v0=float(v), saturated=bool(f > 0))
            for r, t, s, v, f in zip(prec["radius"], prec["target"], prec["simulated"], prec["v0"],
                                     prec["saturated"])]
    return dict(
        membrane=result["membrane"], vehicle=result["vehicle"], mass=result["mass"],
        near_circular=dict(r_min=near.r_min, r_max=near.r_max, r_ref=near.r_ref, v0=near.reference_speed,
                           min_speed=near.law.min_speed, max_speed=near.law.max_speed,
                           table_error=near.table_error, rows=rows,
                           max_abs_difference_deg=max(abs(r["difference_deg"]) for r in rows)),
        eccentric=dict(r_periapsis=ecc.orbit["r_periapsis"], r_apoapsis=ecc.orbit["r_apoapsis"],
                       energy=ecc.orbit["energy"], angular_momentum=ecc.orbit["angular_momentum"],
                       v0=ecc.reference_speed, min_speed=ecc.law.min_speed, max_speed=ecc.law.max_speed,
                       table_error=ecc.table_error, periods=result["periods"], max_error_m=path["max_error"],
                       precession_simulated_deg=None if path["precession"]["simulated"] is None
                       else math.degrees(path["precession"]["simulated"]),
                       precession_geodesic_deg=math.degrees(path["precession"]["geodesic"]),
                       saturated=bool(path["saturated"] > 0)))


def scenario_text(result: dict, table_file: str, which: str = "near-circular", duration: float = 120.0) -> str:
    """A scenario TOML that drives a designed table (``table_file``, the CSV
    beside it) on the design's sheet: ``which = "near-circular"`` starts
    near the circular orbit at the reference radius, ``"eccentric"`` at the
    designed orbit's apoapsis."""
    _require("which", which, which in ("near-circular", "eccentric"), "'near-circular' or 'eccentric'")
    if which == "near-circular":
        design = result["near"]
        v0, r0 = design.reference_speed, design.r_ref * (1 + OFFSET)
        what = (f"near-circular orbits precess by 2 pi (1/sqrt(1 - 6M/r) - 1) for r in [{design.r_min:g}, "
                f"{design.r_max:g}] m;\n# this v0 puts the circular orbit at r_c = {design.r_ref:.6g} m "
                "(another v0 moves it: SpeedDesign.nominal_speed)")
    else:
        design = result["eccentric"]
        v0, r0 = design.reference_speed, design.orbit["r_apoapsis"]
        what = (f"the path from the apoapsis is the geodesic with r_p = {design.orbit['r_periapsis']:g} m, "
                f"r_a = {design.orbit['r_apoapsis']:g} m")
    return f"""\
# rubbersheet design: a Schwarzschild analog (M = {result['mass']:g} m) on {result['membrane']}, {which}
# The speed table {table_file}: {what}
[membrane]
preset = "{result['membrane']}"

[[vehicle]]
name = "analog"
preset = "{result['vehicle']}"
speed = {v0:.12g}
r0 = {r0:.12g}
phi0 = 0.0
heading0 = 90.0

[vehicle.controller]
kind = "table"
file = "{table_file}"
min_speed = {design.law.min_speed:.12g}
max_speed = {design.law.max_speed:.12g}

[run]
duration = {duration:g}
sample_rate = 60.0
rtol = 1e-10
stop_on = ["cap", "frame"]
"""
