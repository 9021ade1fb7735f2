"""``rubbersheet design``: program a speed table that makes a car orbit like
a test mass around a black hole (docs/spacetime.md, "Programming a
Schwarzschild analog"). Registered on the app by :mod:`rubbersheet.cli`."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.table import Table

from ..io.citation import with_citation
from .common import Commands, cell, check_output_dir, number, out, print_json, reports_bad_input

command = Commands()

DESIGN_FILES = ["speed-table.csv", "speed-table-eccentric.csv", "design.toml", "design-eccentric.toml",
                "design.png", "design.json"]

EXPRESSION_NAMES = ("pi", "sqrt", "exp", "log", "sin", "cos", "tan", "arctan", "tanh")


def target_function(text: str, mass: float):
    """``schwarzschild`` (the built-in near-circular law with M = ``mass``) or
    an expression in r (m) giving the precession per radial period in
    degrees, with numpy's ``pi, sqrt, exp, log, sin, cos, tan, arctan, tanh``."""
    import numpy as np

    from ..spacetime.design import schwarzschild_target

    if text == "schwarzschild":
        return schwarzschild_target(mass)
    names = {name: getattr(np, name) for name in EXPRESSION_NAMES}
    try:
        code = compile(text, "<target>", "eval")
    except SyntaxError as exc:
        raise ValueError(f"target = {text!r} is not allowed: not an expression in r ({exc.msg})") from None
    unknown = set(code.co_names) - set(names) - {"r"}
    if unknown:
        raise ValueError(f"target = {text!r} is not allowed: unknown names {sorted(unknown)}; use r and "
                         f"{', '.join(EXPRESSION_NAMES)}")

    def target(r):
        return np.radians(np.broadcast_to(eval(code, {"__builtins__": {}}, {**names, "r": np.asarray(r)}),
                                          np.shape(r)))

    return target


@command()
@reports_bad_input
def design(
    output: Path = typer.Option(Path("design"), "-o", "--output", help="folder for the table, scenario, figure"),
    sheet: str = typer.Option("paper-D13.9", "--sheet", help="membrane preset"),
    car: str = typer.Option("paper-heavy", "--car", help="vehicle preset"),
    mass: float = typer.Option(0.02, "--mass", "-M", help="analog mass M (m)"),
    r_min: float = typer.Option(0.4, "--r-min", help="smallest circular orbit of the range (m)"),
    r_max: float = typer.Option(0.8, "--r-max", help="largest circular orbit of the range (m)"),
    radii: int = typer.Option(8, "--radii", help="radii at which the design is verified by simulation"),
    target: str = typer.Option("schwarzschild", "--target",
                               help="'schwarzschild' or an expression in r (m) giving the precession (deg)"),
    periapsis: float = typer.Option(None, "--periapsis", help="eccentric orbit's periapsis (m)"),
    apoapsis: float = typer.Option(None, "--apoapsis", help="eccentric orbit's apoapsis (m)"),
    periods: int = typer.Option(5, "--periods", help="radial periods of the eccentric check"),
    max_speed: float = typer.Option(None, "--max-speed", help="motor top speed (m/s; default 0.32)"),
    min_speed: float = typer.Option(None, "--min-speed", help="motor lowest speed (m/s; default 0.05 v0)"),
    as_json: bool = typer.Option(False, "--json", help="print the summary as JSON"),
):
    """Design the speed table v = v0 g(tilt) whose orbits precess as the target
    (near-circular) and whose path from one apoapsis is a Schwarzschild
    geodesic; verify both by simulation. Writes speed-table.csv,
    speed-table-eccentric.csv, design.toml, design-eccentric.toml,
    design.png and design.json in the output folder."""
    from ..experiments import schwarzschild as analog
    from ..io.files import atomic_path, save_figure
    from ..io.speedtable import write_table
    from ..plot.spacetime import design_figure

    check_output_dir(output, writes=DESIGN_FILES)
    result = analog.programme(sheet, car, mass, r_min, r_max, radii=radii, r_periapsis=periapsis,
                              r_apoapsis=apoapsis, target=target_function(target, mass), periods=periods,
                              max_speed=max_speed, min_speed=min_speed)
    summary = analog.summary(result)
    summary["target"] = target
    output.mkdir(parents=True, exist_ok=True)
    files = []
    for which, stem, design_ in (("near-circular", "", result["near"]), ("eccentric", "-eccentric",
                                                                          result["eccentric"])):
        csv = write_table(output / f"speed-table{stem}.csv", design_.law,
                          [f"designed by rubbersheet design ({which}) for {car} on {sheet}, M = {mass:g} m"])
        toml = output / f"design{stem}.toml"
        with atomic_path(toml) as tmp:
            tmp.write_text(analog.scenario_text(result, csv.name, which))
        files += [csv, toml]
    fig = design_figure(result["near"], result["precession"], (result["eccentric"], result["path"]))
    files.append(save_figure(fig, output / "design.png", dpi=110))
    files.append(output / "design.json")  # written last, listing itself: the same list as --json prints
    summary["figure"] = str(files[-2])
    summary["files"] = [str(path) for path in files]
    summary = with_citation(summary)
    with atomic_path(output / "design.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=2))
    if as_json:
        print_json(summary, files)
        return
    _show(summary)


def _show(summary):
    near, ecc = summary["near_circular"], summary["eccentric"]
    table = Table(title=f"near-circular precession per radial period, M = {summary['mass']:g} m "
                        f"({summary['vehicle']} on {summary['membrane']})")
    for col in ("r_c (m)", "target (deg)", "simulated (deg)", "difference (deg)", "v0 (m/s)"):
        table.add_column(col, justify="right")
    for row in near["rows"]:
        table.add_row(cell(row["radius"], "m"), cell(row["target_deg"], "deg"),
                      cell(row["simulated_deg"], "deg"), f"{row['difference_deg']:+.4f}", cell(row["v0"], "m/s"))
    out.print(table)
    out.print(f"motor limits [{number(near['min_speed'])}, {number(near['max_speed'])}] m/s; table error "
              f"{near['table_error']:.2g}; eccentric orbit r_p = {number(ecc['r_periapsis'], 'm')}, r_a = "
              f"{number(ecc['r_apoapsis'], 'm')}: simulated path within {number(1e3 * ecc['max_error_m'], 'mm')} "
              f"of the geodesic over {ecc['periods']} radial periods (precession "
              f"{number(ecc['precession_simulated_deg'], 'deg')} against "
              f"{number(ecc['precession_geodesic_deg'], 'deg')})",
              highlight=False, soft_wrap=True)
    out.print("files: " + ", ".join(summary["files"]), highlight=False, soft_wrap=True)
