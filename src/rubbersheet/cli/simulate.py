"""``rubbersheet membrane``, ``rubbersheet simulate`` and ``rubbersheet demo``:
the sheet, scenarios and the embedded demo. Registered on the app by
:mod:`rubbersheet.cli`; thin: parse, call the library, write files."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from .common import (Commands, InputError, cell, check_output_dir, err, measure_unit, number, out, print_json,
                     reports_bad_input, run_progress)

command = Commands()

PROGRESS_LABEL = "simulating"  # short: at 80 columns the bar keeps most of the line


def parse_vehicle(text: str) -> tuple[float, float, float, float]:
    """``x,y,mass,radius`` in m, m, kg, m."""
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 4:
        raise ValueError(f"--vehicle = {text!r} is not allowed: give x,y,mass,radius in m,m,kg,m "
                         "(for example 0.6,0,0.165,0.05)")
    for name, value in zip(("x", "y", "mass", "radius"), values):
        if not math.isfinite(value):
            raise ValueError(f"--vehicle = {text!r} is not allowed: its {name} is {value!r}; "
                             "every value must be a finite number")
    return values


@command()
@reports_bad_input
def membrane(
    preset: str = typer.Option("paper-D13.9", help="membrane preset (paper-D5.3, paper-D9.6, "
                               "paper-D13.9, paper-D17, paper-flat)"),
    vehicle: list[str] = typer.Option([], "--vehicle", "-v",
                                      help="a vehicle x,y,mass,radius (m,m,kg,m); repeat for more"),
    radius: Optional[float] = typer.Option(None, help="override: frame radius R (m)"),
    lam: Optional[float] = typer.Option(None, help="override: membrane constant lambda (m)"),
    areal_density: Optional[float] = typer.Option(None, help="override: sigma (kg/m^2)"),
    cap_radius: Optional[float] = typer.Option(None, help="override: cap radius R0 (m)"),
    depression: Optional[float] = typer.Option(None, help="override: cap depth D (m)"),
    slope: str = typer.Option("tilt", help="the slope that turns a vehicle: 'tilt' (of the sheet under "
                              "it) or 'height-profile' (the gradient of its height z_i(x_i), the paper's)"),
    output: Path = typer.Option(Path("rubbersheet-out"), "-o", "--output", help="output directory"),
    three_d: bool = typer.Option(False, "--3d", help="also draw membrane-3d.png: the loaded sheet in 3-D "
                                 "with the cars on it"),
    exaggeration: float = typer.Option(4.0, help="--3d: how much the z axis is stretched"),
    as_json: bool = typer.Option(False, "--json", help="print the JSON summary on stdout, nothing else"),
):
    """Draw the sheet and print each vehicle's height and slope (the tilt under it by default; --3d: also a
    3-D view)."""
    check_output_dir(output, writes=["membrane.png"] + (["membrane-3d.png"] if three_d else []))
    from .. import plot
    from ..io.files import save_figure
    from ..io.scenario import membrane_from_table

    overrides = {k: v for k, v in dict(radius=radius, lam=lam, areal_density=areal_density,
                                       cap_radius=cap_radius, depression=depression, slope=slope).items()
                 if v is not None}
    sheet = membrane_from_table(dict(preset=preset, **overrides), "rubbersheet membrane")
    vehicles = [parse_vehicle(v) for v in vehicle]
    positions = [(x, y) for x, y, _, _ in vehicles]
    masses = [m for _, _, m, _ in vehicles]
    radii = [a for _, _, _, a in vehicles]
    rows = []
    if vehicles:
        z = sheet.vehicle_heights(positions, masses, radii)
        grad = sheet.vehicle_tilt_gradients(positions, masses, radii)
        rows = [dict(x=x, y=y, mass=m, radius=a, z=float(zk), slope_x=float(g[0]), slope_y=float(g[1]),
                     tilt_deg=math.degrees(math.atan(math.hypot(*g))))
                for (x, y, m, a), zk, g in zip(vehicles, z, grad)]
    files = [save_figure(plot.membrane_figure(sheet, positions, masses, radii), output / "membrane.png", dpi=130)]
    if three_d:
        from ..plot.surface import membrane_3d_figure

        figure = membrane_3d_figure(sheet, positions, masses, radii, exaggeration=exaggeration)
        files.append(save_figure(figure, output / "membrane-3d.png", dpi=130))
    if as_json:
        print_json(dict(membrane=dict(preset=preset, radius=sheet.radius, lam=sheet.lam, cap_radius=sheet.cap_radius,
                                      depression=sheet.depression, slope=sheet.slope),
                        vehicles=rows, figure=str(files[0])), files)
        return
    out.print(_membrane_table(preset, sheet, rows))
    for path in files:
        out.print(f"figure: {path}", highlight=False)


def _membrane_table(preset, sheet, rows) -> Table:
    table = Table(title=f"{preset}: R = {number(sheet.radius, 'm')}, lambda = {number(sheet.lam, 'm')}, "
                        f"R0 = {number(sheet.cap_radius, 'm')}, D = {number(sheet.depression, 'm')}; "
                        f"slope = {sheet.slope}")
    for column in ("vehicle", "x (m)", "y (m)", "mass (kg)", "radius (m)", "z (m)",
                   "slope x", "slope y", "tilt (deg)"):
        table.add_column(column, justify="right")
    for k, row in enumerate(rows):
        table.add_row(str(k), *(cell(row[key], "m") for key in ("x", "y")), cell(row["mass"], "kg"),
                      cell(row["radius"], "m"), f"{row['z']:.6f}", f"{row['slope_x']:.6f}",
                      f"{row['slope_y']:.6f}", cell(row["tilt_deg"], "deg"))
    return table


SWARM_FIGURE_FROM = 21  # vehicles: from here the figure shows the crowd (plot.swarm_figure), not each path
FIGURE_DPI = 120


def _simulate(load, output: Path, stem: str, as_json: bool, extra=None, formats=(), notes=None):
    """Simulate the scenario ``load()`` returns and write ``STEM.nc``,
    ``STEM.png`` (drawn by a worker process, :mod:`rubbersheet.cli.figures`,
    started before the scenario and the engine load) and the ``formats``.
    ``extra(scenario, run, ds)``: a built-in experiment's measures, from the
    run and its Dataset. ``notes()``: one line for each claim of the paper
    that the run's preset contradicts (:func:`rubbersheet.validation.preset_notes`)."""
    from .figures import FigureError, FigureWorker

    figures, observer = FigureWorker.start(), None
    try:
        scenario = load()
        observer = _observer_meanwhile(scenario)
        if figures is not None:
            figures.sheet(scenario.membrane, FIGURE_DPI)
        summary = _run_and_write(scenario, figures, output, stem, as_json, extra, formats, notes)
    except FigureError as exc:
        err.print(f"[bold red]error:[/] the figure {escape(str(output / f'{stem}.png'))} was not written: "
                  f"{escape(str(exc))}", highlight=False, soft_wrap=True)
        raise typer.Exit(1) from None
    except BaseException:
        if observer is not None:
            observer.terminate()
        raise
    finally:
        if figures is not None:
            figures.stop()
    if observer is not None:
        observer.join()  # its work is in numba's cache already when the run used it
    return summary


def _observer_meanwhile(scenario):
    """For a run with samples, the samples' observer compiled in another
    process while this one compiles the integrator, where neither is compiled
    yet (:func:`rubbersheet.api.precompile.observer_in_background`): the
    process, or None."""
    if scenario.sample_rate <= 0 or scenario.noisy:
        return None
    from ..api.precompile import observer_in_background

    return observer_in_background()


def _run_and_write(scenario, figures, output: Path, stem: str, as_json: bool, extra, formats, notes=None):
    from ..experiments.runner import describe, simulate_scenario
    from ..io.trajectory import write_netcdf

    with run_progress(PROGRESS_LABEL) as advance:
        run, trajectory, summary = simulate_scenario(scenario, progress=advance)
    ensemble = "template" in trajectory  # a noisy scenario's trials: drawn as mean +- spread (plot.draw_ensemble)
    columns = len(set(trajectory["template"])) if ensemble else trajectory.sizes["vehicle"]
    kind = "swarm" if columns >= SWARM_FIGURE_FROM else "paths"
    png = output / f"{stem}.png"
    if figures is not None:  # drawn there while this process writes the rest
        figures.draw(kind, png, stem, FIGURE_DPI,
                     {k: trajectory[k] for k in ("time", "vehicle", "x", "y") + (("template",) if ensemble else ())})
    nc = write_netcdf(trajectory, output / f"{stem}.nc")
    ds = trajectory.to_dataset() if formats or extra is not None else None  # xarray only for these
    summary["output"] = str(nc)
    if formats:  # the lab's formats (io/export.py, docs/motive-csv.md)
        from ..io.export import write_exports

        summary["exports"] = [str(p) for p in write_exports(ds, output, stem, formats)]
    measures = extra(scenario, run, ds) if extra is not None else None  # of a built-in experiment
    if measures:
        summary["experiment"] = measures
    if notes is not None:
        summary["notes"] = notes()
    if figures is not None:
        png = figures.result()
    else:
        from .. import plot
        from ..io.files import save_figure

        paths = plot.swarm_figure if kind == "swarm" else plot.paths_figure
        png = save_figure(paths(scenario.membrane, trajectory, stem), png, dpi=FIGURE_DPI)
    summary["figure"] = str(png)
    files = [nc, *summary.get("exports", []), *([measures["figure"]] if measures and measures.get("figure") else []),
             png]
    if as_json:
        print_json(summary, files)
    else:
        out.print(describe(summary), highlight=False)
        out.print(f"trajectory: {nc}\nfigure: {png}", highlight=False)
        for path in summary.get("exports", []):
            out.print(f"export: {path}", highlight=False)
        if measures:
            out.print("\n".join(f"{k}: {number(v, measure_unit(k))}" for k, v in measures.items()),
                      highlight=False)
        for line in summary.get("notes", []):
            out.print(line, highlight=False, soft_wrap=True)
    return summary


@command()
@reports_bad_input
def simulate(
    scenario: Optional[Path] = typer.Argument(None, help="scenario file (TOML); or give --preset"),
    output: Path = typer.Option(Path("rubbersheet-out"), "-o", "--output", help="output directory"),
    as_json: bool = typer.Option(False, "--json", help="print the JSON summary on stdout, nothing else"),
    preset: Optional[str] = typer.Option(None, "--preset", help="a built-in scenario, e.g. "
                                         "cohesion-m21-1.37 or controller-A4 (see --list-presets)"),
    list_presets: bool = typer.Option(False, "--list-presets", help="list the built-in scenarios and exit"),
    csv: bool = typer.Option(False, "--csv", help="also write plain CSV: STEM.csv (STEM-NAME.csv per "
                             "vehicle when several), SI units"),
    motive: bool = typer.Option(False, "--motive", help="also write STEM-motive.csv in the Motive CSV "
                                "layout (docs/motive-csv.md) that analyze reads"),
):
    """Simulate a scenario: writes the trajectory (NetCDF), a figure of the paths and, on request,
    plain CSV and Motive CSV."""
    formats = [name for name, wanted in (("csv", csv), ("motive", motive)) if wanted]
    if list_presets:
        from ..io.presets import FAMILIES, preset_names

        if as_json:
            print_json(dict(families=FAMILIES, presets=preset_names()), [])
            return
        out.print("\n".join([f"{k}: {v}" for k, v in FAMILIES.items()] + [""] + preset_names()),
                  highlight=False)
        return
    if (scenario is None) == (preset is None):
        raise InputError("simulate needs a scenario file or --preset NAME (one of them, not both); "
                         "rubbersheet simulate --list-presets lists the presets")
    stem = preset if preset is not None else scenario.stem
    check_output_dir(output, writes=[f"{stem}.nc", f"{stem}.png"] + ([f"{stem}.csv"] if csv else [])
                     + ([f"{stem}-motive.csv"] if motive else []))
    # the scenario loads (with numba) in _simulate, after it has started the figure's worker
    if preset is not None:
        def chosen_preset():
            from ..io.presets import load_preset

            return load_preset(preset)

        def measures(chosen, run, ds):
            from ..experiments import preset_outputs

            return preset_outputs(preset, chosen, run, ds, output, preset)

        def notes():
            from ..validation import preset_notes

            return preset_notes(preset)

        _simulate(chosen_preset, output, preset, as_json, extra=measures, formats=formats, notes=notes)
        return

    def scenario_file():
        from ..io.scenario import load

        return load(scenario)

    _simulate(scenario_file, output, scenario.stem, as_json, formats=formats)


@command()
@reports_bad_input
def demo(
    output: Path = typer.Option(Path("rubbersheet-out") / "demo", "-o", "--output", help="output directory"),
    as_json: bool = typer.Option(False, "--json", help="print the JSON summary on stdout, nothing else"),
):
    """Run the embedded demo: the heavy car on the D = 13.9 cm sheet for 120 s."""
    check_output_dir(output, writes=["demo.nc", "demo.png"])

    def demo_scenario():
        from ..io.scenario import DEMO, parse

        return parse(DEMO, "<demo>")

    _simulate(demo_scenario, output, "demo", as_json)


@command()
@reports_bad_input
def pose(
    preset: str = typer.Option("paper-D13.9", help="membrane preset (paper-D5.3, paper-D9.6, paper-D13.9, "
                               "paper-D17, paper-flat)"),
    car: str = typer.Option("paper-heavy", help="the car, on its paper chassis: paper-heavy or paper-light"),
    r: float = typer.Option(0.6, help="where its centre of mass stands: radius (m)"),
    phi: float = typer.Option(0.0, help="... and azimuth (degrees)"),
    heading: float = typer.Option(90.0, help="its heading from the outward radial direction (degrees, "
                                  "counter-clockwise positive; 90: across the slope)"),
    other: list[str] = typer.Option([], "--other", help="another vehicle x,y,mass,radius (m,m,kg,m) loading "
                                    "the sheet; repeat for more"),
    as_json: bool = typer.Option(False, "--json", help="print the JSON summary on stdout, nothing else"),
):
    """The pose of a parked car on its rigid body's three contacts: the tilt its IMU reads, its pitch and
    roll, the contacts' loads, against the sheet's tilt under its centre (docs/dynamics.md). Writes no
    file."""
    from ..io.scenario import membrane_from_table
    from ..physics import chassis as ch
    from ..physics.vehicle import VEHICLE_PRESETS, Vehicle

    if car not in VEHICLE_PRESETS:
        raise InputError(f"--car = {car!r} is not allowed: choose one of {', '.join(VEHICLE_PRESETS)}")
    for name, value in (("--r", r), ("--phi", phi), ("--heading", heading)):
        if not math.isfinite(value):
            raise InputError(f"{name} = {value!r} is not allowed: must be finite")
    sheet = membrane_from_table(dict(preset=preset), "rubbersheet pose")
    body = ch.paper_chassis(car, sheet)
    vehicle = Vehicle.preset(car, chassis=body)
    _check_stand(sheet, vehicle, r)
    others = [((x, y), m, a) for x, y, m, a in map(parse_vehicle, other)]
    foot = (r * math.cos(math.radians(phi)), r * math.sin(math.radians(phi)))
    psi = math.radians(phi + heading)
    found = ch.body_pose(sheet, vehicle, body, foot, psi, others)
    row = dict(x=foot[0], y=foot[1], heading_deg=math.degrees(psi), tilt_deg=math.degrees(found.tilt),
               pitch_deg=math.degrees(found.pitch), roll_deg=math.degrees(found.roll),
               sheet_tilt_deg=math.degrees(_sheet_tilt(sheet, vehicle, foot, others)),
               loads=found.loads.tolist(), tipping_gains=found.tipping_gains.tolist())
    if as_json:
        print_json(dict(membrane=preset, car=car, chassis=dataclasses.asdict(body), pose=row), [])
        return
    out.print(_pose_table(preset, car, row))


def _check_stand(sheet, vehicle, r: float) -> None:
    """Refuse a radius where the car's body would overlap the cap or the frame (names ``--r``)."""
    lo = sheet.cap_radius + vehicle.radius if sheet.has_cap else 0.0
    hi = sheet.radius - vehicle.radius
    if not lo <= r <= hi:
        where = "off the cap and inside the frame" if sheet.has_cap else "inside the frame"
        raise InputError(f"--r = {r!r} is not allowed: the car (radius {vehicle.radius:g} m) must stand {where}: "
                         f"{lo:.6g} <= r <= {hi:.6g} m")


def _sheet_tilt(sheet, vehicle, foot, others) -> float:
    """The tilt (rad) of the sheet under the car's centre, the others loading it (the engine without a chassis)."""
    positions = [foot, *(o[0] for o in others)]
    grad = sheet.vehicle_tilt_gradients(positions, [vehicle.mass, *(o[1] for o in others)],
                                        [vehicle.radius, *(o[2] for o in others)])[0]
    return math.atan(math.hypot(*grad))


def _pose_table(preset, car, row) -> Table:
    table = Table(title=f"{car} on {preset} at ({number(row['x'], 'm')}, {number(row['y'], 'm')}), heading "
                        f"{number(row['heading_deg'], 'deg')}")
    for column in ("body tilt (deg)", "pitch (deg)", "roll (deg)", "sheet's tilt (deg)", "loads (N)",
                   "tipping gains"):
        table.add_column(column, justify="right")
    table.add_row(*(cell(row[key], "deg") for key in ("tilt_deg", "pitch_deg", "roll_deg", "sheet_tilt_deg")),
                  ", ".join(f"{v:.3f}" for v in row["loads"]), ", ".join(f"{v:.3f}" for v in row["tipping_gains"]))
    return table
