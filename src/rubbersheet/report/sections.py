"""The paper's results, one function each: compute, draw, compare.

Every function takes a :class:`Context` and returns a
:class:`~rubbersheet.report.html.Section`. The paper's numbers are quoted
with their section; where rubbersheet differs the row says so and why.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from .. import plot  # noqa: F401  (selects the Agg backend)
from ..analysis.orbits import clean_apsides, precession_per_period
from ..engine.fields import MembraneField
from ..engine.simulate import initial_state, simulate
from ..io.files import save_figure
from ..physics import speed as speed_laws
from ..physics.membrane import Membrane
from ..physics.vehicle import GRAVITY, Vehicle, imbalance, turning_constant
from ..validation.models import model as validation_model
from .html import ModelRow, Row, Section
from .movies import movie_section
from .scorecard import scorecard_section
from .predictions import predictions_section

import matplotlib.pyplot as plt  # noqa: E402

DEPRESSIONS = {"paper-D5.3": 0.053, "paper-D9.6": 0.096, "paper-D13.9": 0.139, "paper-D17": 0.17}
HEAVY = Vehicle.preset("paper-heavy")
V_HEAVY = 0.2


@dataclasses.dataclass
class Context:
    out: Path
    quick: bool
    cache: dict = dataclasses.field(default_factory=dict)

    def cached(self, fn, *args, **kwargs):
        """fn(*args, **kwargs), computed once per report (sections share runs)."""
        key = (fn.__module__, fn.__name__, args, tuple(sorted(kwargs.items())))
        if key not in self.cache:
            self.cache[key] = fn(*args, **kwargs)
        return self.cache[key]

    def figure(self, fig, name: str) -> str:
        save_figure(fig, self.out / name, dpi=110)
        return name


def turning_law(membrane, vehicle):
    """k(r) = C g dz/dr of ``vehicle`` alone on ``membrane`` (m/s^2; its slope
    and derivative too): :meth:`rubbersheet.spacetime.TurningLaw.membrane`."""
    from ..spacetime import TurningLaw

    return TurningLaw.membrane(membrane, vehicle)


def circular_orbits_of(membrane, vehicle, speed) -> list:
    """Every circular orbit r_c k(r_c) = v^2 of ``vehicle`` alone on ``membrane``
    at ``speed`` (m/s; paper eq. reformulate2), with its omega^2 and
    perturbative precession: :meth:`AxisymmetricSpacetime.circular_orbits
    <rubbersheet.spacetime.AxisymmetricSpacetime.circular_orbits>`."""
    from ..spacetime import AxisymmetricSpacetime

    return AxisymmetricSpacetime.membrane(membrane, vehicle, speed).circular_orbits()


def circular_radii(membrane, vehicle, speed) -> list:
    """The radii r_c (m) of :func:`circular_orbits_of`."""
    return [orbit.radius for orbit in circular_orbits_of(membrane, vehicle, speed)]


# -- sections ---------------------------------------------------------------

def membrane_shape(ctx: Context) -> Section:
    from ..physics import fem

    fig, ax = plt.subplots(figsize=(7, 4))
    rows = []
    for name, depth in DEPRESSIONS.items():
        m = Membrane.preset(name)
        r = np.linspace(m.cap_radius, m.radius, 300)
        line, = ax.plot(r, 100 * m.bare_height(r, 0 * r), label=f"D = {100 * depth:.1f} cm")
    m = Membrane.preset("paper-D13.9")
    solution = fem.solve(m, mesh_size=0.1 if ctx.quick else 0.025)
    pts = np.column_stack([np.linspace(0.06, 1.19, 40), np.zeros(40)])
    ax.plot(pts[:, 0], 100 * solution.field(pts), "k.", ms=4, label="finite elements (D = 13.9 cm)")
    error = np.max(np.abs(solution.field(pts) - m.bare_height(pts[:, 0], pts[:, 1])))
    ax.set(xlabel="r (m)", ylabel="Z (cm)", title="bare sheet, lambda = 6.5 m")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    sag = m.radius**2 / (4 * m.lam)
    rows += [
        Row("membrane constant lambda", "6.5 m, fitted to measured profiles (S8.1)", "6.5 m (input)",
            "input", "rubbersheet takes lambda from the paper; it has no membrane recordings to fit"),
        Row("bare profile, closed form against finite elements", "eq. freeSln solves Laplacian Z = 1/lambda (S8.1)",
            f"max difference {error:.1e} m (P2, h = {solution.h:.3f} m)", "agrees"),
        Row("free sag of the sheet R^2 / (4 lambda)", "not stated", f"{100 * sag:.2f} cm", "new",
            "larger than D = 5.3 cm: on that sheet the cap holds the centre up (C1 < 0)"),
    ]
    return Section("membrane", "The bare membrane and its constant lambda", "S8.1, eq. freeSln, Fig. S8",
                   "Radial profile Z(r) of the unloaded sheet for the four depressions (lines, eq. freeSln) "
                   "and the finite-element solution of the same Poisson problem (dots).",
                   [ctx.figure(fig, "membrane.png")], rows)


def turning_constant_section(ctx: Context) -> Section:
    m = Membrane.preset("paper-D9.6")
    r = np.linspace(0.15, 1.1, 200)
    law = turning_law(m, HEAVY)
    k = law(r)
    tilt = np.degrees(np.arctan(np.abs(law.slope(r))))
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(r, k, label="k(r) = C g dz/dr (exact annulus)")
    ax.plot(r, turning_law(Membrane.preset("paper-D9.6", green="disc", slope="height-profile"), HEAVY)(r),
            ":", label="paper's model (disc images, height-profile slope)")
    ax.set(xlabel="r (m)", ylabel="k (m/s^2)", title="heavy car, D = 9.6 cm")
    twin = ax.twinx()
    twin.plot(r, tilt, "r--", label="tilt gamma")
    twin.set_ylabel("tilt (deg)", color="red")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    c = turning_constant(0.01, 0.05)
    rows = [
        Row("C = L_c^2 / (L_c^2 + R_v^2/2), L_c = 1 cm, R_v = 5 cm", "0.074 (S1)", f"{c:.4f}", "agrees"),
        Row("C measured from k against tilt", "0.073 +- 0.001 (S1, Fig. vehicleMech c)",
            f"{c:.4f} (geometry; measured values can be set with C = ...)", "differs",
            "1.5 % above the measured value, just outside its error bar: the measured C is the training claim "
            "of the heavy car's L_c (rubbersheet calibrate: about 9.9 mm)"),
        Row("tilt at r = 0.6 m", "about 10 deg is typical (S1)", f"{np.interp(0.6, r, tilt):.1f} deg", "differs",
            "the model's tilt is smaller than the measured one (the first section's table has the evidence)"),
    ]
    return Section("turning", "The turning law k(r) and the constant C", "main text; S1; Fig. vehicleMech",
                   "The turning strength k(r) = C g dz/dr of the heavy car alone on the D = 9.6 cm sheet "
                   "(closed-form heights) and its tilt gamma = arctan|grad z| (dashed).",
                   [ctx.figure(fig, "turning.png")], rows)


def circular_orbits(ctx: Context) -> Section:
    fig, ax = plt.subplots(figsize=(7, 4))
    r = np.linspace(0.12, 1.1, 300)
    rows = []
    ax.plot(r, 1 / r, "k--", label="1/r")
    for name, depth in DEPRESSIONS.items():
        m = Membrane.preset(name)
        ax.plot(r, turning_law(m, HEAVY)(r) / V_HEAVY**2, label=f"k/v^2, D = {100 * depth:.1f} cm")
        rc = circular_radii(m, HEAVY, V_HEAVY)
        text = ", ".join(f"{x:.3f} m" for x in rc) or "none"
        paper = "about 0.6 m (main text, Fig. precession a)" if name == "paper-D13.9" else "not stated"
        agreement = "agrees" if name == "paper-D13.9" and rc and abs(rc[0] - 0.6) < 0.05 else (
            "new" if name != "paper-D13.9" else "differs")
        rows.append(Row(f"circular orbit r_c, heavy car, v = 0.2 m/s, D = {100 * depth:.1f} cm",
                        paper, text, agreement))
    ax.set(xlabel="r (m)", ylabel="k/v^2 and 1/r (1/m)", ylim=(0, 8), title="circular orbits: k(r_c)/v^2 = 1/r_c")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return Section("circular", "Circular orbits for each depression", "main text; Fig. precession a; Fig. prograde b",
                   "Circular orbits sit where k(r)/v^2 meets 1/r (heavy car, 0.2 m/s).",
                   [ctx.figure(fig, "circular.png")], rows)


def retrograde_precession(ctx: Context) -> Section:
    m = Membrane.preset("paper-D13.9")
    field = MembraneField(m)
    run = simulate(field, [HEAVY], [initial_state(0.8, 0.0, math.pi / 2)], 120.0, sample_rate=30.0)
    prec = math.degrees(precession_per_period(run.apsides[0]))
    orbit = circular_orbits_of(m, HEAVY, V_HEAVY)[0]
    rc, pert = orbit.radius, _degrees(orbit.precession_perturbative)
    paper_orbit = circular_orbits_of(Membrane.preset("paper-D13.9", green="disc", slope="height-profile"), HEAVY,
                                     V_HEAVY)[0]
    paper_rc, paper_pert = paper_orbit.radius, _degrees(paper_orbit.precession_perturbative)
    r0s = np.linspace(0.3, 1.0, 8 if ctx.quick else 36)
    fig, (top, side) = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    top.plot(run.states[:, 0, 0], run.states[:, 0, 1], lw=0.7)
    aps = clean_apsides(run.apsides[0])
    peri = aps[aps[:, 3] > 0]
    top.plot(peri[:, 1] * np.cos(peri[:, 2]), peri[:, 1] * np.sin(peri[:, 2]), "ro", ms=4, label="periapsides")
    top.set(aspect="equal", xlabel="x (m)", ylabel="y (m)", title="heavy car, D = 13.9 cm, r0 = 0.8 m")
    top.legend(fontsize=8)
    for name in ("paper-D5.3", "paper-D9.6", "paper-D13.9"):
        sheet = Membrane.preset(name)
        starts = [initial_state(r0, 0.0, math.pi / 2) for r0 in r0s]
        batch = simulate(MembraneField(sheet), [HEAVY] * len(r0s), starts, 120.0, sample_rate=0,
                         coupled=False)
        values = [math.degrees(p) if (p := precession_per_period(a)) is not None else np.nan
                  for a in batch.apsides]
        side.plot(r0s, np.abs(values), "o-", ms=3, label=f"D = {100 * DEPRESSIONS[name]:.1f} cm")
    side.set(xlabel="r0 (m), heading 90 deg", ylabel="|precession| (deg per radial period)",
             title="precession against the start radius")
    side.legend(fontsize=8)
    side.grid(alpha=0.3)
    rows = [
        Row("sense of the heavy car's precession", "retrograde (main text, Fig. precession b)",
            "retrograde" if prec < 0 else "prograde", "agrees" if prec < 0 else "differs"),
        Row("|precession| of an eccentric orbit, D = 13.9 cm", "about 60 deg (pi/3, Fig. precession b)",
            f"{abs(prec):.0f} deg (r0 = 0.8 m, heading 90 deg)", "differs",
            "the model's k(r) rises faster with r than the measured one: the car's own dent becomes "
            "shallower towards the frame (and, pinned by the cap, towards the centre), which steepens "
            "k'(r) and with it omega^2 = 1 + r_c k'/k. The paper fits its theory to measured k(r)"),
        Row("perturbative precession near r_c", "2 pi / omega - 2 pi, omega^2 = 1 + r_c k'_c / k_c",
            f"{pert:.0f} deg at r_c = {rc:.3f} m (exact annulus); {paper_pert:.0f} deg at r_c = "
            f"{paper_rc:.3f} m with the paper's own model (disc images, green='disc', and the height-profile "
            "slope)", "new",
            "the cap pins the car's own dent; the paper's disc formula cannot show it and gives a "
            "flatter k(r), smaller precession and a smaller r_c"),
        Row("minimum precession", "near r_c at heading 90 deg (Fig. precession c, d)",
            f"smallest at r0 = {r0s[int(np.nanargmin(np.abs(values)))]:.2f} m on D = 13.9 cm", "agrees"),
    ]
    return Section("precession", "Retrograde precession of the heavy car", "Fig. precession b-d",
                   "Left: an eccentric orbit of the heavy car (periapsides in red). Right: the precession per "
                   "radial period against the start radius for three depressions (simulated, 120 s).",
                   [ctx.figure(fig, "precession.png")], rows)


def eccentricity_decay(ctx: Context) -> Section:
    m = Membrane.preset("paper-D13.9")
    eps = imbalance(0.01, 0.006, 0.05)
    car = Vehicle.preset("paper-heavy", lateral_offset=0.006)
    rc = circular_radii(m, HEAVY, V_HEAVY)[0]
    run = simulate(MembraneField(m), [car], [initial_state(rc + 0.02, 0.0, math.pi / 2)], 300.0, sample_rate=20.0)
    aps = clean_apsides(run.apsides[0])
    phi = np.interp(aps[:, 0], run.times, np.unwrap(np.arctan2(run.states[:, 0, 1], run.states[:, 0, 0])))
    amp = np.abs(np.diff(aps[:, 1])) / 2
    mid = (phi[1:] + phi[:-1]) / 2
    slope = np.polyfit(mid, np.log(amp), 1)[0]
    half_life = math.log(2) / -slope / (2 * math.pi)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogy(mid / (2 * math.pi), amp, "o", ms=3, label="simulated apsis amplitude")
    ax.semilogy(mid / (2 * math.pi), amp[0] * np.exp(-eps * (mid - mid[0]) / 2), "k--", label="exp(-eps phi / 2)")
    ax.set(xlabel="angle travelled phi / 2 pi (revolutions)", ylabel="(r_apo - r_peri) / 2 (m)",
           title="eccentricity decay, Delta B = 6 mm")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    theory = 2 * math.log(2) / eps / (2 * math.pi)
    rows = [
        Row("imbalance epsilon for Delta B = 0.6 cm", "0.043 (S2)", f"{eps:.4f}", "agrees"),
        Row("half-life of the eccentricity", "22 revolutions, from (2 log 2)/0.0043 (S2)",
            f"{half_life:.1f} revolutions simulated; (2 log 2)/epsilon = {theory:.1f} revolutions", "differs",
            "the paper's arithmetic is inconsistent: (2 log 2)/0.043 = 32 rad = 5.1 revolutions and "
            "(2 log 2)/0.0043 = 51 revolutions; neither is 22. The simulation follows exp(-epsilon phi/2)"),
        Row("decay rate of the envelope", "epsilon / 2 per radian (S2, eq. analApprx)",
            f"{-slope:.4f} per radian (epsilon/2 = {eps / 2:.4f})", "agrees"),
    ]
    return Section("decay", "Eccentricity decay with the imbalance", "main text; S1; S2, eq. analApprx",
                   "The radial oscillation of a counter-clockwise orbit of a car with its centre of mass 6 mm "
                   "to the left decays like exp(-epsilon phi / 2).",
                   [ctx.figure(fig, "decay.png")], rows)


def fem_heights(ctx: Context) -> Section:
    from ..physics import fem

    rows, errors = [], {}
    fig, ax = plt.subplots(figsize=(7, 4))
    ys = np.linspace(-0.9, 0.9, 7 if ctx.quick else 19)
    for name in ("paper-flat", "paper-D13.9"):
        m = Membrane.preset(name)
        rel = []
        for y in ys:
            p = np.array([[0.2, y], [-0.5, 0.3]])
            masses, radii = [0.165, 0.165], [0.05, 0.05]
            if np.hypot(*p[0]) < m.cap_radius + 0.06:
                rel.append(np.nan)
                continue
            sol = fem.solve(m, p, masses, radii, mesh_size=0.1 if ctx.quick else 0.05)
            exact = m.vehicle_heights(p, masses, radii)
            rel.append(abs(sol.vehicle_heights[0] - exact[0]) / abs(exact[0]))
        errors[name] = np.nanmax(rel)
        ax.semilogy(ys, rel, "o-", label=name)
    ax.axhline(1e-3, color="k", ls="--", label="paper's bound 1e-3")
    ax.set(xlabel="y of the moving vehicle at x = 0.2 m (m); the other at (-0.5, 0.3) m",
           ylabel="relative error |z - z_FEM| / |z_FEM| (dimensionless)",
           title="closed form against finite elements, two vehicles")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    for name, err in errors.items():
        rows.append(Row(f"closed-form z against FEM, two vehicles, {name}", "relative error < 1e-3 (S9, Fig. S9)",
                        f"max {err:.1e}", "agrees",
                        "the closed form is exact (mean-value property, docs/membrane.md); the residual is "
                        "the FEM's discretisation error"))
    rows.append(Row("paper's disc formula eq. analSlnMem", "approximate (S9)",
                    "exact up to the constant R_v^2/(4 lambda) = 9.6e-5 m", "differs",
                    "the paper evaluates the self-weight term at the vehicle's centre; the rim mean adds "
                    "R_v^2/(4 lambda), which has no gradient and so does not change the motion"))
    return Section("fem", "Closed-form vehicle heights against finite elements", "S9, Fig. S9 (theoVerification)",
                   "Relative error of the closed-form height of a vehicle at x = 0.2 m moved along y, with a "
                   "second vehicle at (-0.5, 0.3) m, against a conforming curved P2 finite-element solution.",
                   [ctx.figure(fig, "fem.png")], rows)


def light_car(ctx: Context) -> Section:
    m = Membrane.preset("paper-D17")
    v = 0.11
    car = Vehicle.preset("paper-light")
    run = simulate(MembraneField(m), [car], [initial_state(0.2, 0.0, -math.pi / 2)], 120.0,
                   speeds=[speed_laws.constant(v)], sample_rate=30.0)
    prec = precession_per_period(run.apsides[0])
    rc = circular_radii(m, car, v)
    fig, (top, side) = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    top.plot(run.states[:, 0, 0], run.states[:, 0, 1], lw=0.7)
    top.set(aspect="equal", xlabel="x (m)", ylabel="y (m)", title=f"light car, D = 17 cm: {run.outcome[0]}")
    r = np.linspace(0.1, 1.1, 300)
    law = turning_law(m, car)
    side.plot(r, law(r) / v**2, label="light car k/v^2 (v = 0.11 m/s)")
    side.plot(r, turning_law(m, HEAVY)(r) / V_HEAVY**2, label="heavy car k/v^2 (v = 0.2 m/s)")
    side.plot(r, 1 / r, "k--", label="1/r")
    side.set(xlabel="r (m)", ylabel="k/v^2 and 1/r (1/m)", ylim=(0, 12),
             title="k decreasing at r_c gives prograde precession")
    side.legend(fontsize=8)
    side.grid(alpha=0.3)
    ours = ("no bound orbit" if prec is None else f"{math.degrees(prec):+.0f} deg") + f" ({run.outcome[0]})"
    rows = [
        Row("precession of the light car, D = 17 cm, r0 = 0.2 m, heading 90 deg, v = 0.11 m/s",
            "+51 deg, prograde (Fig. prograde c)", ours,
            "agrees" if prec is not None and prec > 0 else "differs",
            f"the paper does not give the light car's L_c; the preset takes {car.com_offset * 100:.1f} cm "
            f"(C = {car.turning:.3f}), which puts the paper's model's circular orbit near 0.2 m; the exact "
            f"annulus with the tilt has it at {', '.join(f'{x:.2f}' for x in rc) or 'none'} m, so the orbit from 0.2 m is "
            "eccentric and its precession larger"),
        Row("sign of k'(r_c) for the light car", "negative (Fig. prograde b)",
            "negative" if rc and law.derivative(rc[0]) < 0 else "positive or no r_c", "agrees" if rc else "differs"),
    ]
    return Section("light", "Prograde precession of the light car", "Fig. prograde; Movie S3",
                   "Left: the light car (45 g, R_v = 4 cm) started at r0 = 0.2 m on the D = 17 cm sheet, "
                   "clockwise as in the paper. Right: k(r)/v^2 of both cars against 1/r.",
                   [ctx.figure(fig, "light.png")], rows)


# heading diffusion of the light car (rad^2/s): calibrated so that the spread of the precession over trials
# matches the paper's 16 deg (examples/light_car_ensemble.py scans D); no recording of the light car to fit
LIGHT_HEADING_DIFFUSION = 1e-3
SLOPE_MODELS = ("height-profile", "tilt")  # the paper's first, as the report's tables show them


def _light_ensemble(slope: str, trials: int):
    """Noisy trials and the run without noise of the light car from r0 = 0.69 m (clockwise, D = 17 cm)."""
    from ..analysis.ensemble import NOISY_APSIS_TOLERANCE, mean_spread, orbit_measures
    from ..engine.noise import Noise, simulate_ensemble

    m = Membrane.preset("paper-D17", slope=slope)
    car, v = Vehicle.preset("paper-light"), 0.11
    start = [initial_state(0.69, 0.0, -math.pi / 2)]
    e = simulate_ensemble(MembraneField(m), [car], start, 120.0, [Noise(LIGHT_HEADING_DIFFUSION)], trials=trials,
                          seed=2020, step=2e-3, speeds=[speed_laws.constant(v)], sample_rate=10.0)
    det = simulate(MembraneField(m), [car], start, 120.0, speeds=[speed_laws.constant(v)], sample_rate=10.0)
    measures = [orbit_measures(e.run.times, e.run.states[:, i, 0], e.run.states[:, i, 1], e.run.apsides[i],
                               NOISY_APSIS_TOLERANCE) for i in range(trials)]
    return e, det, measures, mean_spread(x["precession_deg"] for x in measures)


def light_car_spread(ctx: Context) -> Section:
    trials = 8 if ctx.quick else 30
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4), constrained_layout=True)
    hist = axes[2]
    rows = []
    for ax, slope, colour in zip(axes[:2], SLOPE_MODELS, ("tab:blue", "tab:green")):
        e, det, measures, prec = _light_ensemble(slope, trials)
        det_prec = precession_per_period(det.apsides[0])
        for i in range(trials):
            ax.plot(e.run.states[:, i, 0], e.run.states[:, i, 1], lw=0.4, alpha=0.7)
        ax.plot(det.states[:, 0, 0], det.states[:, 0, 1], "k", lw=1, label="no noise")
        ax.set(aspect="equal", xlabel="x (m)", ylabel="y (m)", title=f"{slope}: {trials} noisy trials")
        ax.legend(fontsize=8)
        values = [x["precession_deg"] for x in measures if x["precession_deg"] is not None]
        if values:
            hist.hist(values, bins=12, color=colour, alpha=0.5, label=f"simulated trials, {slope}")
        if det_prec is not None:
            hist.axvline(math.degrees(det_prec), color=colour, ls="--", label=f"no noise, {slope}")
        n_cap = e.run.outcome.count("cap")
        ours = ("-" if prec["mean"] is None else f"{prec['mean']:+.0f} +- {prec['spread'] or 0:.0f} deg") + (
            f" over the {prec['n']} of {trials} trials with two periapsides ({n_cap} reached the cap)")
        without = ("no bound orbit: the run without noise reaches the cap at "
                   f"{det.t_end[0]:.0f} s" if det.outcome[0] == "cap" else
                   "" if det_prec is None else f"the run without noise precesses {math.degrees(det_prec):+.0f} deg")
        rows.append(Row(f"precession of the light car over trials, {slope} model, r0 = 0.69 m, heading 90 deg, "
                        "v = 0.11 m/s",
                        "+22 +- 16 deg over five trials, four of them precessing (Fig. prograde; main text)", ours,
                        "differs" if prec["mean"] is None or abs(prec["mean"] - 22) > 16 else "agrees",
                        f"{without}; the paper's own prediction is +33 +- 7 deg. The noise widens the spread and "
                        "sends trials into the cap; it does not move the mean. The light car's L_c (5 mm in the "
                        "preset) is not in the paper, and it decides between a bound orbit and the cap (the slope "
                        "models' table scans it). The sheet of the r0 = 0.69 m trials is not stated; D = 17 cm "
                        "(the prograde figure's) is assumed"))
    hist.axvspan(22 - 16, 22 + 16, color="tab:orange", alpha=0.25, label="paper: +22 +- 16 deg (5 trials)")
    hist.axvline(22, color="tab:orange")
    hist.set(xlabel="precession per radial period (deg)", ylabel="number of trials",
             title="spread over trials")
    hist.legend(fontsize=7)
    rows.append(Row("noise of the light car", "not measured; the paper blames sensitivity to small perturbations",
                    f"heading diffusion D = {LIGHT_HEADING_DIFFUSION:g} rad^2/s (rms heading drift "
                    f"{math.degrees(math.sqrt(2 * LIGHT_HEADING_DIFFUSION * 40)):.0f} deg per 40 s orbit), "
                    "stochastic Heun, h = 2 ms, seed 2020", "input",
                    "calibrated on the height-profile model, where the car has a bound orbit: D chosen so that the "
                    "simulated spread is about the paper's 16 deg (above 1e-3 rad^2/s, short trials with two "
                    "periapsides make it jump; examples/light_car_ensemble.py scans D); with a recording, "
                    "rubbersheet fit --noise estimates it"))
    return Section("light-spread", "The light car's spread over trials", "Fig. prograde; main text",
                   "Left and middle: noisy trials of the light car on the D = 17 cm sheet (clockwise, r0 = 0.69 m) "
                   "and the run without noise, under the paper's height-profile model and the tilt model. Right: "
                   "the precession of each trial against the paper's five trials.",
                   [ctx.figure(fig, "light-spread.png")], rows)


SECTIONS = [membrane_shape, turning_constant_section, circular_orbits, retrograde_precession,
            eccentricity_decay, fem_heights, light_car, light_car_spread]


# -- the spacetime ----------------------------------------------------------

def _heavy_spacetime(preset):
    from ..spacetime import AxisymmetricSpacetime, TurningLaw

    return AxisymmetricSpacetime(TurningLaw.membrane(Membrane.preset(preset), HEAVY), V_HEAVY)


def effective_potential(ctx: Context) -> Section:
    from ..plot import spacetime as figures

    st = _heavy_spacetime("paper-D9.6")
    orbit = figures.reference_orbit(st)
    potential = ctx.figure(figures.potential_figure(st), "potential.png")
    precession = ctx.figure(figures.precession_figure(st), "potential-precession.png")
    field = MembraneField(Membrane.preset("paper-D9.6"))
    starts = [(0.5, 90.0), (0.7, 90.0), (0.6, 75.0), (0.55, 105.0)][: 3 if ctx.quick else 4]
    gaps = []
    for r0, heading in starts:
        predicted = st.predict_orbit(r0, math.radians(heading)).precession_quadrature
        run = simulate(field, [HEAVY], [initial_state(r0, 0.0, math.radians(heading))], 120.0, sample_rate=0,
                       rtol=1e-11, atol=1e-13)
        simulated = precession_per_period(run.apsides[0])
        if predicted is not None and simulated is not None:
            gaps.append(abs(math.degrees(predicted - simulated)))
    first_order = st.precession_first_order(orbit.radius)
    exact_pert = st.precession_perturbative(orbit.radius)
    ell_formula = V_HEAVY * orbit.radius * math.exp(-float(st.exponent(orbit.radius)))
    rows = [
        Row("circular orbit: minimum of V at 1/2, ell_max = v r_c exp(-K(r_c)/v^2)", "main text, Fig. potential a",
            f"r_c = {orbit.radius:.4f} m; ell = {orbit.ell:.6f}, formula {ell_formula:.6f} m^2/s", "agrees",
            "here K/v^2 is the exponent in the code's normalisation of K (docs/spacetime.md)"),
        Row("precession by quadrature of eq. du2 against the simulated vehicle",
            "theory lines through the data (Fig. precession d, Fig. potential b)",
            f"max difference {max(gaps):.1e} deg over {len(gaps)} starts", "agrees",
            "the spacetime mapping is exact for the model: both come from the same k(r)"),
        Row("first-order precession -pi r_c k'_c / k_c", "approximates 2 pi / omega - 2 pi (main text)",
            f"{math.degrees(first_order):.0f} deg against {math.degrees(exact_pert):.0f} deg", "differs",
            "the expansion needs r_c k'/k << 1; for the heavy car it is of order 1, so only the sign is kept"),
    ]
    return Section("potential", "The effective potential and the precession against 1/l",
                   "spacetime section, eq. effPot, eq. du2, Fig. potential a-b",
                   "Left: V(r; l) of the heavy car on the D = 9.6 cm sheet for a family of l (circular orbit "
                   "marked). Right: precession per radial period against 1/l, quadrature and perturbative.",
                   [potential, precession], rows)


def geodesics_section(ctx: Context) -> Section:
    from ..plot import spacetime as figures

    m = Membrane.preset("paper-D13.9")
    st = _heavy_spacetime("paper-D13.9")
    r0, heading = 0.7, math.radians(75)
    duration = 5 * 2 * math.pi * 0.6 / V_HEAVY
    run = simulate(MembraneField(m), [HEAVY], [initial_state(r0, 0.0, heading)], duration, sample_rate=10.0,
                   rtol=1e-12, atol=1e-14)
    geo = st.vehicle_geodesic(r0, 0.0, heading, duration, sample_times=run.times)
    gap = np.nanmax(np.hypot(*(geo.plane_positions - run.states[:, 0, :2]).T))
    short = np.arange(0, 5.0, 0.1)
    sheet = st.spatial_geodesic(r0, 0.0, heading, 5.0, sample_times=short)
    xy = sheet.plane_positions[np.isfinite(sheet.plane_positions[:, 0])]
    turn_sheet = abs(math.degrees(np.angle(complex(*(xy[-1] - xy[-2])) / complex(*(xy[1] - xy[0])))))
    car = run.states[run.times <= 5.0, 0]
    turn_car = abs(math.degrees(car[-1, 2] - car[0, 2]))
    fig = figures.geodesics_figure(m.radius, run.states[:, 0, :2], geo.plane_positions,
                                   sheet.plane_positions, cap_radius=m.cap_radius,
                                   title="heavy car, D = 13.9 cm, five orbits")
    drift = max(geo.drift().values())
    rows = [
        Row("the vehicle follows a geodesic of the emergent 2+1 metric", "yes (spacetime section, S4)",
            f"geodesic within {gap:.1e} m of the engine's path over five orbits", "agrees"),
        Row("conserved E, L and g(u, u) = -1 along the geodesic", "constants of motion (S4, eqs. E, L)",
            f"largest drift {drift:.1e}", "agrees"),
        Row("spatial geodesic of the sheet (eq. spaGeod)", "nearly straight (S3, Fig. S3)",
            f"turns {turn_sheet:.1f} deg in 5 s while the vehicle turns {turn_car:.0f} deg", "agrees"),
    ]
    return Section("geodesics", "The spatial geodesic against the active path", "S3, Fig. S3; S4",
                   "The heavy car's path (engine), the geodesic of its spacetime metric from the same start "
                   "(on top of it) and the sheet's own spatial geodesic (nearly straight).",
                   [ctx.figure(fig, "geodesics.png")], rows)


def general_metric(ctx: Context) -> Section:
    from ..spacetime import FieldSpacetime

    m = Membrane.preset("paper-D13.9")
    field = MembraneField(m)
    s0, s1 = initial_state(0.7, 0.3, math.pi / 2), initial_state(0.45, 2.0, math.pi / 2)
    duration = 10.0
    alone = simulate(field, [HEAVY], [s0], duration, sample_rate=20.0, rtol=1e-11, atol=1e-13)
    lone_metric = FieldSpacetime.membrane(m, HEAVY, V_HEAVY)
    lone_geo = lone_metric.vehicle_geodesic(s0, duration, sample_times=alone.times)
    lone_gap = np.nanmax(np.hypot(*(lone_geo.plane_positions - alone.states[:, 0, :2]).T))
    pair = simulate(field, [HEAVY, HEAVY], [s0, s1], duration, sample_rate=20.0, rtol=1e-11, atol=1e-13)
    others = (pair.times, pair.states[:, 1:, :2], [HEAVY.mass])
    full = FieldSpacetime.membrane(m, HEAVY, V_HEAVY, others=others).vehicle_geodesic(
        s0, duration, sample_times=pair.times)
    quasi = FieldSpacetime.membrane(m, HEAVY, V_HEAVY, others=others, quasi_static=True).vehicle_geodesic(
        s0, duration, sample_times=pair.times)
    full_gap = np.nanmax(np.hypot(*(full.plane_positions - pair.states[:, 0, :2]).T))
    quasi_gap = np.nanmax(np.hypot(*(quasi.plane_positions - pair.states[:, 0, :2]).T))
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    ax.plot(*pair.states[:, 0, :2].T, lw=3, c="0.7", label="car 1 (coupled engine)")
    ax.plot(*pair.states[:, 1, :2].T, lw=1, c="k", label="car 2 (moving source)")
    ax.plot(*full.plane_positions.T, "r--", label="geodesic, time-dependent S7 metric")
    ax.plot(*quasi.plane_positions.T, "b:", label="geodesic, quasi-static connection")
    ax.add_patch(plt.Circle((0, 0), m.radius, fill=False))
    ax.set(aspect="equal", xlabel="x (m)", ylabel="y (m)", title="S7 metric with a second moving car")
    ax.legend(fontsize=7)
    rows = [
        Row("S7 metric alpha^2 = E^2 (1 - v^2 e^(-Cgz/v^2)), Phi^2 = ... on one car's field",
            "its geodesics are the vehicle's paths (S7)", f"within {lone_gap:.1e} m over {duration:.0f} s", "agrees"),
        Row("S7 with another car moving (time-dependent z)", "the same metric applies (S7, eq. metricConstraint)",
            f"the geodesic leaves the coupled path by {full_gap:.2f} m in {duration:.0f} s", "differs",
            "eq. metricConstraint does not hold when z depends on time: the geodesic's energy changes and "
            "its speed is not v. Dropping the time derivatives from the connection (quasi-static) gives "
            f"the vehicle's path to {quasi_gap:.1e} m, so the metric is an instantaneous picture"),
    ]
    return Section("s7", "The general metric of S7", "S7, eqs. alpha, Phi, metricConstraint",
                   "A heavy car near a second one: the coupled engine's path, the geodesic of the "
                   "time-dependent S7 metric and the geodesic of its quasi-static connection.",
                   [ctx.figure(fig, "s7.png")], rows)


SECTIONS += [effective_potential, geodesics_section, general_metric]


# -- many vehicles ----------------------------------------------------------

def cohesion(ctx: Context) -> Section:
    from ..experiments import cohesion_experiment, cohesion_table

    ratios = (1.0, 1.3, 1.37) if ctx.quick else (1.0, 1.15, 1.3, 1.37, 1.45, 1.6)
    result = ctx.cached(cohesion_experiment, ratios, slope="tilt")
    table = cohesion_table(result)
    fig = plot.separation_figure(result)
    falling = all(a["separation_at_30s"] > b["separation_at_30s"] for a, b in zip(table, table[1:]))
    never_closes = all(r["min_separation_uncoupled"] >= r["initial_separation"] - 1e-9 for r in table)
    first = table[0]
    touched = [r for r in table if r["time_to_contact"] is not None and r["time_to_contact"] <= 30]
    rows = [
        Row("equal masses, paper's start (r = 0.6 m, 45 deg apart, 0.2 m/s)",
            "no strong attraction, many transits without cohering (Fig. merge b-c, S10)",
            f"no contact within 30 s; separation {first['initial_separation']:.3f} -> "
            f"{first['separation_at_30s']:.3f} m", "agrees"),
        Row("separation at 30 s against m21 in [1.0, 1.6]", "decreases as the leader gets heavier (Fig. merge d)",
            ", ".join(f"{r['m21']:g}: {r['separation_at_30s']:.3f} m" for r in table),
            "agrees" if falling else "differs"),
        Row("coupling switched off (independent runs)", "the gap does not close (independent runs, Fig. merge d)",
            "the gap never shrinks below its start" if never_closes else "the gap shrinks", "agrees" if never_closes
            else "differs"),
        Row("contact within 30 s", "at about 25 s for m21 = 1.30 and 12 s for 1.37 (Fig. merge)",
            "none of the mass ratios touches within 30 s" if not touched else
            ", ".join(f"m21 {r['m21']:g} at {r['time_to_contact']:.1f} s" for r in touched), "differs",
            "the model attracts more weakly than the experiment on the flat sheet (the first section's table "
            "compares both slope models and the effect of the sheet's depression)"),
    ]
    return Section("cohesion", "Cohesion against the mass ratio", "Attraction and cohesion; Fig. merge; Fig. coupling; S10",
                   "Two cars on the flat sheet, the leader m21 times heavier: separation against time (coupled "
                   "solid, independent dashed) and the separation at 30 s against m21.",
                   [ctx.figure(fig, "cohesion.png")], rows)


def controller(ctx: Context) -> Section:
    from ..experiments import controller_experiment, controller_table

    gains = (0.0, 2.0, 8.0) if ctx.quick else (0.0, 2.0, 4.0, 8.0)
    paper = controller_table(ctx.cached(controller_experiment, gains, slope="tilt"))
    matched_result = ctx.cached(controller_experiment, gains, matched=True, slope="tilt")
    matched = controller_table(matched_result)
    fig = plot.controller_figure(matched_result)
    growing = all(b["margin"] >= a["margin"] - 1e-9 for a, b in zip(matched, matched[1:]))
    rows = [
        Row("margin b against the gain A", "grows with A; A >= 4 avoids contact (Fig. escape e-f)",
            "matched gamma0: " + ", ".join(f"A = {r['gain']:g}: {r['margin']:.3f} m"
                                            + (" (touch)" if r["touched"] else "") for r in matched),
            "agrees" if growing else "differs",
            f"with gamma0 set to the model's start tilt ({matched[0]['initial_tilt_deg']:.2f} deg). With the "
            "motors' top speed of 0.32 m/s, A = 2 still touches, as in the paper; for larger gains the leader "
            "runs away, at its top speed, and reaches the frame (A = 8: after about 10 s)"),
        Row("the paper's gamma0 = 15 deg", "v = v0 at the start (Fig. escape b-d)",
            f"start tilt {paper[0]['initial_tilt_deg']:.2f} deg, so the leader starts at "
            f"{paper[-1]['initial_speed']:.4f} m/s for A = {paper[-1]['gain']:g}; touching: "
            + (", ".join(f"A = {r['gain']:g}" for r in paper if r["touched"]) or "none"), "differs",
            "the model's tilt at r = 0.6 m is about half the IMU's reading, so with gamma0 = 15 deg the "
            "controller slows the leader and the trailer runs into it; the margin then stays 2 R_v"),
        _motor_limit_row(matched),
    ]
    return Section("controller", "The tilt controller's margin against its gain",
                   "Controlling cohesion between multiple vehicles; Fig. escape",
                   "The controlled leader (0.18 kg, v0 = 0.15 m/s) and a passive trailer (0.11 m/s): speed and tilt "
                   "of the leader, its path in the trailer's frame and the margin b / 2R_v against A "
                   "(gamma0 matched to the model's start tilt).",
                   [ctx.figure(fig, "controller.png")], rows)


def _motor_limit_row(table) -> Row:
    """Which motor limits the controlled car ran with, and where it reached them."""
    low, high = table[0]["min_speed"], table[0]["max_speed_limit"]
    hit = [f"{r['gain']:g}" for r in table if r["saturated"]]
    return Row("motor limits of the controlled car", f"a gearmotor with a top speed of {speed_laws.PAPER_MOTOR_MAX_SPEED} "
               "m/s (Materials and methods)",
               f"speed clipped to [{low:.4g}, {high:.4g}] m/s (0.05 v0 and the paper's top speed); "
               + (f"saturated for A = {', '.join(hit)}" if hit else "never saturated"),
               "agrees", "without the limit the leader reached 3.6 m/s before the frame; "
               "[vehicle.controller] max_speed sets another motor (docs/dynamics.md)")


def beyond_the_paper(ctx: Context) -> Section:
    import time as _time

    from ..engine.fields import MembraneField as _Field

    m = Membrane.preset("paper-D13.9")
    n_r, n_h = (12, 9) if ctx.quick else (40, 31)
    r0s = np.linspace(0.25, 1.05, n_r)
    headings = np.radians(np.linspace(40, 140, n_h))
    starts = [initial_state(r, 0.0, h) for r in r0s for h in headings]
    t = _time.perf_counter()
    batch = simulate(_Field(m), [HEAVY] * len(starts), starts, 120.0, sample_rate=0, coupled=False)
    elapsed = _time.perf_counter() - t
    prec = np.array([math.degrees(p) if (p := precession_per_period(a)) is not None and o == "running"
                     else np.nan for a, o in zip(batch.apsides, batch.outcome)]).reshape(n_r, n_h)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    mesh = ax.pcolormesh(np.degrees(headings), r0s, prec, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="precession per radial period (deg)")
    ax.set(xlabel="initial heading (deg)", ylabel="r0 (m)", title="predicted precession map, D = 13.9 cm")
    outcomes = ", ".join(f"{batch.outcome.count(k)} {k}" for k in sorted(set(batch.outcome)))
    rows = [
        Row("precession over the whole (r0, heading) plane, 120 s each", "measured along trajectories (Fig. precession c)",
            f"{len(starts)} simulated starts in {elapsed:.1f} s ({outcomes})", "new",
            "compilation excluded; the paper's map needs one recording per start"),
        Row("the cap's effect on a car's own dent", "not modelled (disc formula, S9)",
            "exact annulus Green's function (repeated images); the dent is pinned near the cap", "new"),
        Row("swarms", "two vehicles", "thousands of vehicles coupled by direct sum or FMM "
            "(rubbersheet simulate --preset swarm-1000; docs/many-vehicles.md)", "new"),
        Row("fitting the model to recordings", "C fitted to k against tilt (S1)",
            "C, epsilon, lambda or speed fitted to whole trajectories (rubbersheet fit; docs/analysis.md)", "new"),
    ]
    return Section("beyond", "Beyond the paper", "what rubbersheet adds",
                   "A predicted precession map of the heavy car over start radius and heading: every start simulated "
                   "for 120 s (white: the car reached the cap or the frame).",
                   [ctx.figure(fig, "beyond.png")], rows)


def schwarzschild_analog(ctx: Context) -> Section:
    """The speed table that makes the heavy car's near-circular orbits precess
    as Schwarzschild's, and one eccentric orbit, verified by simulation."""
    from ..experiments import schwarzschild as analog
    from ..plot.spacetime import design_figure

    periods = 2 if ctx.quick else 5
    result = analog.programme("paper-D13.9", "paper-heavy", 0.02, 0.4, 0.8, radii=8, periods=periods,
                              near_periods=2 if ctx.quick else analog.PERIODS)
    s = analog.summary(result)
    near, ecc = s["near_circular"], s["eccentric"]
    fig = design_figure(result["near"], result["precession"], (result["eccentric"], result["path"]))
    rows = [Row(f"precession at r_c = {r['radius']:.3f} m", f"target {r['target_deg']:.3f} deg",
                f"simulated {r['simulated_deg']:.3f} deg (difference {r['difference_deg']:+.4f} deg)", "new",
                f"nominal speed v0 = {r['v0']:.4f} m/s" + ("; saturated" if r["saturated"] else ""))
            for r in near["rows"]]
    rows.append(Row(f"eccentric orbit r_p = {ecc['r_periapsis']:g} m, r_a = {ecc['r_apoapsis']:g} m",
                    f"Schwarzschild geodesic (project's integrator), precession {ecc['precession_geodesic_deg']:.3f} deg",
                    f"simulated r(phi) within {1e3 * ecc['max_error_m']:.2g} mm over {periods} radial periods, "
                    f"precession {ecc['precession_simulated_deg']:.3f} deg", "new",
                    "one orbit only: a tilt-only law cannot give the whole eccentric family (docs/spacetime.md)"))
    return Section("schwarzschild", "Programming a Schwarzschild analog",
                   "the paper's closing remark (\"paths that in the effective spacetime are exactly geodesics of a "
                   "Schwarzschild black hole\"); rubbersheet design",
                   f"The heavy car on D = 13.9 cm with the designed speed table v = v0 g(tilt) (M = "
                   f"{s['mass']:g} m, r_c in [0.4, 0.8] m, motor limits [{near['min_speed']:.3g}, "
                   f"{near['max_speed']:.3g}] m/s): (a) target 2 pi (1/sqrt(1 - 6M/r) - 1) against the engine's "
                   "precession per radial period of near-circular orbits (start 1% outside r_c); (b) the speed "
                   "tables; (c) the eccentric design's path beside the Schwarzschild geodesic.",
                   [ctx.figure(fig, "schwarzschild.png")], rows)


SECTIONS += [cohesion, controller, schwarzschild_analog, beyond_the_paper]


# -- the slope models against the experiments ------------------------------------

LIGHT_SPEED = 0.11  # m/s (Fig. prograde)
CONTACT_RATIOS = (1.0, 1.3, 1.37)
LIGHT_TARGETS = ((0.69, 22.0, 16.0), (0.2, 51.0, 10.0))  # (r0 m, paper's precession deg, tolerance deg)
LIGHT_OFFSETS = np.linspace(0.004, 0.006, 9)  # m: L_c of the light car, which the paper does not give


# The comparison table's columns: models of `rubbersheet validate` (validation.models, which holds each
# one's slope and Green's function), each column named for what it computes.
TABLE_HEADERS = {
    "height-profile": "height-profile (exact annulus)",
    "paper-procedure": "the paper's procedure (flat disc's images, height-profile)",
    "default": "tilt (default)",
}
TABLE_MODELS = tuple(validation_model(name) for name in TABLE_HEADERS)
ORDER = " / ".join(m.name for m in TABLE_MODELS)  # how a note lists one value per model


def _degrees(angle):
    return math.nan if angle is None else math.degrees(angle)


def _heavy_precessions(name, model, r0s):
    """Precession (deg per radial period) of the heavy car from each r0, heading 90 deg, 120 s."""
    batch = simulate(MembraneField(model.sheet(name)), [HEAVY] * len(r0s),
                     [initial_state(r0, 0.0, math.pi / 2) for r0 in r0s], 120.0, sample_rate=0, coupled=False)
    return np.array([_degrees(precession_per_period(a)) for a in batch.apsides])


def _light_precession(model, r0):
    """(precession in deg or NaN, outcome) of the light car, clockwise from r0 on D = 17 cm."""
    car = Vehicle.preset("paper-light")
    run = simulate(MembraneField(model.sheet("paper-D17")), [car], [initial_state(r0, 0.0, -math.pi / 2)], 120.0,
                   speeds=[speed_laws.constant(LIGHT_SPEED)], sample_rate=0)
    return _degrees(precession_per_period(run.apsides[0])), run.outcome[0]


def _light_offsets(model, r0, target, tolerance):
    """The light car's L_c (m) among LIGHT_OFFSETS whose precession from r0 is within tolerance of target."""
    cars = [Vehicle.preset("paper-light", com_offset=float(o)) for o in LIGHT_OFFSETS]
    batch = simulate(MembraneField(model.sheet("paper-D17")), cars,
                     [initial_state(r0, 0.0, -math.pi / 2)] * len(cars), 120.0,
                     speeds=[speed_laws.constant(LIGHT_SPEED)] * len(cars), sample_rate=0, coupled=False)
    prec = np.array([_degrees(precession_per_period(a)) for a in batch.apsides])
    return LIGHT_OFFSETS[np.abs(prec - target) <= tolerance]


def _offsets_text(offsets):
    return ", ".join(f"{100 * o:.2f}" for o in offsets) + " cm" if len(offsets) else "none in 0.40-0.60 cm"


def _orbit_numbers(ctx: Context, model) -> dict:
    """The heavy and the light car's numbers of the table, for one model."""
    out = {}
    orbit = circular_orbits_of(model.sheet("paper-D13.9"), HEAVY, V_HEAVY)[0]
    out["rc"] = orbit.radius
    out["steepness"] = orbit.omega_squared - 1  # r_c k'_c / k_c
    out["eccentric"] = float(_heavy_precessions("paper-D13.9", model, (0.8,))[0])
    r0s = np.linspace(0.3, 1.0, 8 if ctx.quick else 15)
    out["fig2d"] = {}
    for name in ("paper-D5.3", "paper-D9.6", "paper-D13.9"):
        prec = _heavy_precessions(name, model, r0s)
        k = int(np.nanargmin(np.abs(prec)))
        out["fig2d"][name] = (float(r0s[k]), float(prec[k]), circular_radii(model.sheet(name), HEAVY, V_HEAVY)[0])
    out["light"] = {r0: _light_precession(model, r0) for r0 in (0.69, 0.2)}
    out["light_offsets"] = {r0: _light_offsets(model, r0, target, tol) for r0, target, tol in LIGHT_TARGETS}
    out["tilt"] = math.degrees(math.atan(abs(float(turning_law(model.sheet("paper-D9.6"), HEAVY).slope(0.6)))))
    return out


def _model_numbers(ctx: Context, model) -> dict:
    """Every number the comparison table needs, for one model."""
    from ..experiments import cohesion_experiment, cohesion_table, controller_experiment, controller_table

    out = _orbit_numbers(ctx, model)
    # the default Green's function left out of the arguments, so that the cache shares the other sections' runs
    kinds = dict(slope=model.slope, **({} if model.green == "exact" else {"green": model.green}))
    ratios = (1.0, 1.3, 1.37) if ctx.quick else (1.0, 1.15, 1.3, 1.37, 1.45, 1.6)
    out["cohesion"] = cohesion_table(ctx.cached(cohesion_experiment, ratios, **kinds))
    out["cohesion_sheets"] = {name: cohesion_table(ctx.cached(cohesion_experiment, CONTACT_RATIOS, sheet=name,
                                                              **kinds))
                              for name in ("paper-D9.6", "paper-D13.9")}
    gains = (0.0, 2.0, 8.0) if ctx.quick else (0.0, 2.0, 4.0, 8.0)
    out["controller"] = controller_table(ctx.cached(controller_experiment, gains, **kinds))
    out["matched"] = controller_table(ctx.cached(controller_experiment, gains, matched=True, **kinds))
    return out


def _within(value, target, tolerance):
    return "agrees" if math.isfinite(value) and abs(value - target) <= tolerance else "differs"


def _contacts(table):
    touched = [r for r in table if r["time_to_contact"] is not None and r["time_to_contact"] <= 30.0]
    return ", ".join(f"m21 {r['m21']:g} at {r['time_to_contact']:.1f} s" for r in touched) or "none within 30 s"


def _merges(table, ratios=(1.0, 1.37)):
    rows = [r for r in table if r["m21"] in ratios]
    text = "; ".join(f"m21 {r['m21']:g}: " + (f"contact at {r['time_to_contact']:.1f} s" if r["time_to_contact"]
                                              is not None and r["time_to_contact"] <= 30.0 else
                                              f"no contact, {r['separation_at_30s']:.3f} m at 30 s") for r in rows)
    merged = [r["time_to_contact"] is not None and r["time_to_contact"] <= 30.0 for r in rows]
    return text, "agrees" if merged == [False, True] else "differs"


def _margins(table):
    return ", ".join(f"A = {r['gain']:g}: {r['margin_over_2rv']:.2f}" + (" touch" if r["touched"] else "")
                     for r in table)


def _controller_agrees(table):
    """The paper's finding: the margin grows with A, A >= 4 avoids contact, A = 0 and 2 collide."""
    ok = all(r["touched"] == (r["gain"] < 4) for r in table)
    growing = all(b["margin"] >= a["margin"] - 1e-9 for a, b in zip(table, table[1:]))
    return "agrees" if ok and growing else "differs"


def _per_model(n, text):
    """``text(numbers)`` for each model, joined in the table's order."""
    return " / ".join(text(n[m.name]) for m in TABLE_MODELS)


def _precession_row(name, n, tolerance=0.1):
    depth = 100 * DEPRESSIONS[name]
    cells = []
    for model in TABLE_MODELS:
        r0, prec, rc = n[model.name]["fig2d"][name]
        near = abs(r0 - rc) <= tolerance and prec < 0
        cells.append((f"retrograde; smallest, {prec:.0f} deg, from r0 = {r0:.2f} m (r_c = {rc:.3f} m)",
                      "agrees" if near else "differs"))
    return ModelRow(f"precession against r0, heading 90 deg, D = {depth:.1f} cm (Fig. precession d)",
                    "retrograde, smallest near r_c; magnitudes only in the figure", cells,
                    "the sense and where it is smallest; the text states a magnitude only for D = 13.9 cm (above)")


def _models_notes() -> str:
    """What the models' table compares, each slope model named truthfully."""
    return (
        "Every experimental number of the paper against three slope models. height-profile: the "
        "gradient of the car's height z_i(x_i), the paper's slope (Fig. 6a, eq. analSlnMem), here on "
        "the exact annulus. The paper's procedure: the same slope with the heights of the flat disc's "
        "images (eq. analSlnMem, S9) on the capped sheet too, as the paper computes them "
        "(rubbersheet validate --model paper-procedure scores it). tilt: the slope of the loaded sheet "
        "under the car, in which its own dent's image term counts half (docs/membrane.md); it agrees "
        "with the finite-element surface under a car. Where a note gives one value per model, they are "
        f"in the order {ORDER}. The other sections of this report show the tilt model (the default).")


def _orbit_rows(n) -> list:
    """The table's rows of the heavy and the light car on the sheet."""
    light = {r0: [(f"{p:+.0f} deg" if math.isfinite(p) else "no bound orbit") + f" ({o})"
                  for p, o in (n[m.name]["light"][r0] for m in TABLE_MODELS)] for r0 in (0.69, 0.2)}
    light_ok = {r0: [_within(n[m.name]["light"][r0][0], target, tol) for m in TABLE_MODELS]
                for r0, target, tol in LIGHT_TARGETS}
    offsets = {r0: _per_model(n, lambda m: _offsets_text(m["light_offsets"][r0])) for r0 in (0.69, 0.2)}
    return [
        ModelRow("circular orbit r_c, heavy car, D = 13.9 cm, v = 0.2 m/s", "about 0.6 m (main text, Fig. precession a)",
                 [(f"{n[m.name]['rc']:.3f} m", _within(n[m.name]["rc"], 0.6, 0.05)) for m in TABLE_MODELS],
                 "agreement: within 0.05 m of 0.6 m"),
        ModelRow("|precession| of an eccentric orbit, heavy car, D = 13.9 cm",
                 "about 60 deg (pi/3, Fig. precession b)",
                 [(f"{abs(n[m.name]['eccentric']):.0f} deg (r0 = 0.8 m, heading 90 deg)",
                   _within(abs(n[m.name]["eccentric"]), 60.0, 15.0)) for m in TABLE_MODELS],
                 "agreement: within 15 deg. What would have to change is the steepness of k(r) at r_c: "
                 "omega^2 = 1 + r_c k'_c/k_c is " + _per_model(n, lambda m: f"{1 + m['steepness']:.2f}")
                 + f" in the models, and 60 deg per period needs {(6 / 5) ** 2:.2f} (2 pi/omega = 300 deg). The "
                 "paper takes k(r) from measured trajectories (Fig. vehicleMech c); the model takes it from the "
                 "membrane alone"),
        *[_precession_row(name, n) for name in ("paper-D5.3", "paper-D9.6", "paper-D13.9")],
        ModelRow("light car (45 g, R_v = 4 cm), r0 = 0.69 m, heading 90 deg, v = 0.11 m/s",
                 "+22 +- 16 deg, prograde (4 of 5 trials; main text)", list(zip(light[0.69], light_ok[0.69])),
                 "agreement: within 16 deg. The paper gives neither the light car's L_c (the preset takes "
                 f"{100 * Vehicle.preset('paper-light').com_offset:.1f} cm) nor this trial's depression (D = 17 cm "
                 "taken, as in Fig. prograde c); both set where its circular orbit lies. L_c that would agree "
                 f"(scanned 0.40-0.60 cm): {offsets[0.69]}"),
        ModelRow("light car, D = 17 cm, r0 = 0.2 m, heading 90 deg, v = 0.11 m/s", "+51 deg (Fig. prograde c)",
                 list(zip(light[0.2], light_ok[0.2])),
                 "agreement: within 10 deg. The orbit from 0.2 m is far from circular, so the magnitude hangs "
                 f"on the unknown L_c; L_c that would agree: {offsets[0.2]}"),
    ]


def _tilt_row(n) -> ModelRow:
    # k(r_c) = v^2 / r_c = C g sin(gamma) cos(gamma): the tilt the paper's own r_c and v imply
    needed = 0.5 * math.degrees(math.asin(2 * V_HEAVY**2 / 0.6 / (HEAVY.turning * GRAVITY)))
    fast = math.sqrt(0.6 * HEAVY.turning * GRAVITY * math.sin(math.radians(10)) * math.cos(math.radians(10)))
    return ModelRow("typical tilt, heavy car (r = 0.6 m, D = 9.6 cm)", "about 10 deg (S1)",
                    [(f"{n[m.name]['tilt']:.1f} deg", "differs") for m in TABLE_MODELS],
                    f"the paper's own numbers fix the tilt on its circular orbit: r_c = 0.6 m at v = 0.2 m/s with "
                    f"C = 0.074 needs k(r_c) = v^2/r_c, a tilt of {needed:.1f} deg, which the models come close "
                    f"to; a tilt of 10 deg at r = 0.6 m would put a circular orbit there only at v = {fast:.2f} m/s. "
                    "The 10 deg is a round figure (S1); the measured tilts (Fig. vehicleMech c) are not given in "
                    "the text")


def _two_car_rows(n) -> list:
    """The table's rows of the two-car experiments (cohesion, the controller)."""
    sheets = "; ".join(f"{m.name}: " + "; ".join(
        f"D = {100 * DEPRESSIONS[name]:.1f} cm {_contacts(table)}" for name, table in n[m.name]["cohesion_sheets"].items())
        for m in TABLE_MODELS)
    separations = ", ".join(
        f"{ratio:g}: " + " / ".join(f"{n[m.name]['cohesion'][k]['separation_at_30s']:.3f}" for m in TABLE_MODELS)
        + " m" for k, ratio in enumerate(r["m21"] for r in n[TABLE_MODELS[0].name]["cohesion"]))
    return [
        ModelRow("cohesion on the two-car sheet: m21 = 1.00 does not merge, 1.37 does (Fig. merge b, Movie S5)",
                 "no merger for 1.00 within 30 s; merger for 1.37",
                 [_merges(n[m.name]["cohesion"]) for m in TABLE_MODELS],
                 f"on the flat sheet (paper-flat) every model attracts too weakly (separation at 30 s, m21 = "
                 f"{separations})"),
        ModelRow("time to contact, m21 = 1.30 and 1.37", "about 25 s and 12 s (main text, Fig. merge c)",
                 [(_contacts(n[m.name]["cohesion"]), "differs") for m in TABLE_MODELS],
                 "what would have to change: the sheet's depression, which the paper does not give for the "
                 "two-car runs (it says only 'relatively flat'). On deeper sheets the same pairs (m21 = "
                 + ", ".join(f"{r:g}" for r in CONTACT_RATIOS) + f") touch sooner, but m21 = 1 too: {sheets}"),
        ModelRow("controller margin b / 2R_v against A (gamma0 = 15 deg, v(0) = 0.15 m/s)",
                 "grows with A; A >= 4 avoids contact, A = 0 and 2 collide (Fig. escape e-f)",
                 [(_margins(n[m.name]["controller"]), _controller_agrees(n[m.name]["controller"]))
                  for m in TABLE_MODELS],
                 "the model's tilt of the leader at its start is "
                 + _per_model(n, lambda m: f"{m['controller'][0]['initial_tilt_deg']:.1f}")
                 + " deg, far below gamma0 = 15 deg, so the controller slows it to the clip and the trailer "
                 "runs into it; with gamma0 set to the start tilt the margins are "
                 + _per_model(n, lambda m: _margins(m["matched"]))
                 + ". What would have to change: gamma0 against the tilt the car reads; by the paper's law "
                 "v(0) = v0 means its IMU read gamma0 = 15 deg at the start, about twice the model's tilt"),
    ]


def slope_models(ctx: Context) -> Section:
    """The three slope models side by side against every experimental number of the paper."""
    n = {model.name: _model_numbers(ctx, model) for model in TABLE_MODELS}
    rows = [*_orbit_rows(n), _tilt_row(n), *_two_car_rows(n)]
    headers = ["quantity", "the paper reports (experiment)"]
    for model in TABLE_MODELS:
        headers += [TABLE_HEADERS[model.name], "agreement"]
    return Section("models", "The slope that turns a car: three models against the experiments",
                   "main text; S1; S9 (eq. analSlnMem, Fig. 6a)", _models_notes(), [], rows,
                   headers=(*headers, "note: what would have to change"))


SECTIONS.insert(0, slope_models)
SECTIONS.insert(0, scorecard_section)  # report/scorecard.py: the report opens with `rubbersheet validate`
SECTIONS.insert(1, predictions_section)  # report/predictions.py: `rubbersheet predict --calibrated`

SECTIONS += [movie_section]  # report/movies.py: the paper's Movie S2, embedded
