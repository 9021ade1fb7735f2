"""``rubbersheet spacetime``: what the effective spacetime predicts for each
vehicle of a scenario (docs/spacetime.md, "The command line"). Registered on
the app by :mod:`rubbersheet.cli`."""

from __future__ import annotations

import math
import re
from pathlib import Path

import typer
from rich.table import Table

from .common import Commands, cell, check_output_dir, err, number, out, print_json, reports_bad_input

command = Commands()

FIGURE_LIMIT = 12          # vehicles whose figures are drawn (all get the numbers)
SAMPLE_RATE = 20.0         # Hz, samples of the paths in the figure
PATH_RTOL, PATH_ATOL = 1e-10, 1e-12


def speed_unit_for(law, speed: float) -> float:
    """The metric's c (m/s): the paper's 1 m/s where the metric exists with
    it (v / c < 1 and alpha^2 > 0 on the domain), else twice the smallest
    c that works, to two significant figures. None of the command's numbers
    depend on c (ell is in m^2/s; turning points, circular orbits and
    precession are c-free); only V(r; ell) in the figure does."""
    import numpy as np

    from ..spacetime.axisymmetric import SCAN_POINTS

    r = np.linspace(law.r_min, law.r_max, SCAN_POINTS)
    worst = max(0.0, float(np.max(-law.integral(r))) / speed**2)     # max of -K / v^2
    if worst > 1400:
        raise ValueError(f"speed = {speed!r} is not allowed: K/v^2 reaches {-worst:.4g} on the sheet, "
                         "beyond what the metric can hold in floating point (the vehicle is too slow)")
    need = speed * math.exp(0.5 * worst)
    if need < 0.99:
        return 1.0
    digits = 10 ** math.floor(math.log10(2 * need))
    return math.ceil(2 * need / digits * 10) * digits / 10


def vehicle_spacetime(membrane, setup):
    """The :class:`~rubbersheet.spacetime.AxisymmetricSpacetime` of one
    scenario vehicle alone on the scenario's sheet, at its nominal speed."""
    from ..physics.speed import constant_speed
    from ..spacetime import AxisymmetricSpacetime, TurningLaw
    from ..spacetime.design import effective_turning

    law = TurningLaw.membrane(membrane, setup.vehicle)
    v = setup.speed.nominal_speed
    if setup.speed.kernel is not constant_speed:    # a tilt law: its paths are a constant-speed car's with k_eff
        law = effective_turning(membrane, setup.vehicle, setup.speed)
    return AxisymmetricSpacetime(law, v, speed_unit=speed_unit_for(law, v))


def _deg(value):
    return None if value is None or not math.isfinite(value) else math.degrees(value)


def predict(membrane, setup):
    """``(spacetime, prediction, JSON record)`` of one vehicle."""
    import numpy as np

    st = vehicle_spacetime(membrane, setup)
    with np.errstate(divide="ignore"):          # log(0) at r = 0 of a sheet without a cap is -inf, as meant
        p = st.predict_orbit(setup.r0, setup.heading0)
        circular = st.circular_orbits()
    record = {
        "name": setup.name,
        "ell": float(p.ell),
        "r_turning": [float(p.r_minus), float(p.r_plus)] if p.bound else None,
        "r_circular": [float(o.radius) for o in circular],
        "precession_deg_quadrature": _deg(p.precession_quadrature),
        "precession_deg_perturbative": _deg(p.precession_perturbative),
        "notes": _caveats(setup),
    }
    return st, p, record


def vehicle_paths(scenario, setup, st):
    """(engine positions, geodesic positions, spatial-geodesic positions),
    each (n, 2) (m) over the scenario's duration: the vehicle alone on the
    sheet (its own mechanics and speed law), the geodesic of its metric and
    the sheet's spatial geodesic from the same start."""
    import numpy as np

    import dataclasses

    from ..engine.noise import Noise
    from ..engine.spec import RunOptions, RunSpec, run as run_spec

    alone = RunOptions(duration=scenario.duration, sample_rate=SAMPLE_RATE, rtol=PATH_RTOL, atol=PATH_ATOL)
    run = run_spec(RunSpec(scenario.membrane, (dataclasses.replace(setup, noise=Noise()),), alone))
    times = run.times
    geo = st.vehicle_geodesic(setup.r0, setup.phi0, setup.heading0, scenario.duration, sample_times=times)
    sheet = st.spatial_geodesic(setup.r0, setup.phi0, setup.heading0, scenario.duration, sample_times=times)
    return np.asarray(run.states[:, 0, :2]), geo.plane_positions, sheet.plane_positions


def _file_stem(name: str, used: set) -> str:
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "vehicle"
    base, k = stem, 1
    while stem in used:
        stem, k = f"{base}_{k}", k + 1
    used.add(stem)
    return stem


def draw(scenario, setup, st, p, output: Path, stem: str) -> list:
    """Write the three figures of one vehicle; returns their paths."""
    from ..io.files import save_figure
    from ..plot import spacetime as figures

    r_turning = [x for x in (p.r_minus, p.r_plus) if x is not None]
    prec = _deg(p.precession_quadrature)
    paths = []
    fig = figures.potential_figure(st, ell=p.ell, r_turning=r_turning, r_circular=p.r_circular, label=setup.name)
    paths.append(save_figure(fig, output / f"{stem}-potential.png", dpi=120))
    fig = figures.precession_figure(st, mark=(p.ell, prec), label=setup.name)
    paths.append(save_figure(fig, output / f"{stem}-precession.png", dpi=120))
    vehicle_xy, geodesic_xy, spatial_xy = vehicle_paths(scenario, setup, st)
    fig = figures.geodesics_figure(scenario.membrane.radius, vehicle_xy, geodesic_xy, spatial_xy,
                                   cap_radius=scenario.membrane.cap_radius if scenario.membrane.has_cap else 0.0,
                                   title=f"{setup.name}: v = {st.speed:g} m/s, {scenario.duration:g} s")
    paths.append(save_figure(fig, output / f"{stem}-geodesics.png", dpi=120))
    return paths


def _caveats(setup) -> list:
    from ..physics import speed as speed_laws

    notes = []
    if setup.speed.kernel is not speed_laws.constant_speed:
        notes.append(f"its speed law is not constant: the spacetime uses its nominal speed "
                     f"{setup.speed.nominal_speed:g} m/s")
    if setup.vehicle.bias != 0:
        notes.append(f"epsilon = {setup.vehicle.bias:.3g}: the mapping onto geodesics holds for epsilon = 0 "
                     "(the path in the figure drifts from the geodesic)")
    droop = setup.vehicle.motor_droop
    if droop != 0:
        notes.append(f"its motor slows under load (kappa = {droop:.3g} m/s per unit slope, alpha = "
                     f"{droop / setup.speed.nominal_speed:.3g}): its speed depends on its heading, not only on "
                     "its position, and the spacetime (S7: a speed that depends on the position only) uses "
                     f"the level-ground speed {setup.speed.nominal_speed:g} m/s; exact on circular orbits, "
                     "approximate on the others (docs/spacetime.md)")
    kind = speed_laws.builtin_kind(setup.speed.kernel)  # -1: a user's law, which may read the tilt
    if setup.vehicle.chassis is not None and (kind < 0 or speed_laws.READS_TILT[kind]):
        notes.append("its speed law reads its rigid body's tilt (chassis), which depends on its heading, not "
                     "only on its position: the spacetime (S7) uses its nominal speed (docs/dynamics.md, "
                     "\"A rigid car on three contacts\")")
    return notes


@command()
@reports_bad_input
def spacetime(
    scenario_file: Path = typer.Argument(..., metavar="SCENARIO.toml", help="scenario file (TOML)"),
    output: Path = typer.Option(Path("rubbersheet-out"), "-o", "--output", help="output directory"),
    as_json: bool = typer.Option(False, "--json", help="print the JSON summary on stdout, nothing else"),
):
    """Effective spacetime of each vehicle (alone on the sheet): ell, turning points, circular orbits,
    precession; figures of V(r; ell), precession against 1/ell and the geodesics."""
    from ..io.scenario import load

    check_output_dir(output)
    scenario = load(scenario_file)
    records, figure_paths, used = [], [], set()
    n = len(scenario.vehicles)
    if n > FIGURE_LIMIT:
        err.print(f"figures for the first {FIGURE_LIMIT} of {n} vehicles (the numbers for all)", highlight=False)
    for k, setup in enumerate(scenario.vehicles):
        st, p, record = predict(scenario.membrane, setup)
        records.append(record)
        for note in record["notes"]:
            err.print(f"[yellow]note:[/] {setup.name}: {note}", highlight=False, soft_wrap=True)
        if k < FIGURE_LIMIT:
            stem = f"{scenario_file.stem}-{_file_stem(setup.name, used)}"
            with err.status(f"{setup.name}: figures (the first geodesic in a process compiles for a few seconds)"):
                figure_paths.append((setup.name, draw(scenario, setup, st, p, output, stem)))
    if as_json:
        for k, record in enumerate(records):  # its three figures; [] beyond the first FIGURE_LIMIT vehicles
            record["figures"] = [str(p) for p in figure_paths[k][1]] if k < len(figure_paths) else []
        print_json({"vehicles": records}, [p for _, paths in figure_paths for p in paths])
        return
    table = Table(title=f"{scenario_file.name}: the effective spacetime of each vehicle alone on the sheet")
    for column in ("vehicle", "v (m/s)", "ell (m^2/s)", "r_- (m)", "r_+ (m)", "circular r_c (m)",
                   "precession, quadrature (deg)", "perturbative (deg)"):
        table.add_column(column, justify="right")
    for setup, rec in zip(scenario.vehicles, records):
        rt = rec["r_turning"] or [None, None]
        table.add_row(rec["name"], cell(setup.speed.nominal_speed, "m/s"), number(rec["ell"]),
                      cell(rt[0], "m"), cell(rt[1], "m"), cell(rec["r_circular"], "m") or "-",
                      cell(rec["precession_deg_quadrature"], "deg"),
                      cell(rec["precession_deg_perturbative"], "deg"))
    out.print(table)
    for name, paths in figure_paths:
        out.print(f"figures ({name}): " + ", ".join(str(p) for p in paths), highlight=False, soft_wrap=True)
