"""``rubbersheet experiment``: the paper's two-vehicle experiments as sweeps, with figures.

Registered on the app by :mod:`rubbersheet.cli`.
Thin: the experiments and their measures are in :mod:`rubbersheet.experiments`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .common import Commands, InputError, check_output_dir, err, out, print_json, reports_bad_input

command = Commands()

EXPERIMENTS = ("cohesion", "controller")


@command()
@reports_bad_input
def experiment(
    name: str = typer.Argument(..., help="cohesion (separation against m21, paper Fig. 7) or controller "
                                         "(margin against the gain A, paper Fig. 8)"),
    output: Path = typer.Option(Path("rubbersheet-out"), "-o", "--output", help="output directory"),
    as_json: bool = typer.Option(False, "--json", help="print the table as JSON on stdout, nothing else"),
    matched: bool = typer.Option(False, "--matched", help="controller: gamma0 = the model's tilt at the "
                                                          "start instead of the paper's 15 degrees"),
    duration: Optional[float] = typer.Option(None, help="seconds (default 30 for cohesion, 60 for controller)"),
):
    """Run a two-vehicle experiment over its parameter and draw its figure."""
    from .. import experiments, plot
    from ..io.files import save_figure
    from ..io.scenario import RUN_KEYS

    if name not in EXPERIMENTS:
        raise InputError(f"experiment = {name!r} is not allowed: choose one of {', '.join(EXPERIMENTS)}")
    _, in_range, allowed = RUN_KEYS["duration"]
    if duration is not None and not in_range(duration):
        raise InputError(f"--duration = {duration!r} is not allowed: must be {allowed}")
    check_output_dir(output)
    with err.status(f"running the {name} experiment"):
        if name == "cohesion":
            result = experiments.cohesion_experiment(duration=duration or 30.0)
            table = experiments.cohesion_table(result)
            figure, text = plot.separation_figure(result), experiments.describe_cohesion(result)
            stem = "cohesion"
        else:
            result = experiments.controller_experiment(matched=matched, duration=duration or 60.0)
            table = experiments.controller_table(result)
            figure, text = plot.controller_figure(result), experiments.describe_controller(result)
            stem = "controller-matched" if matched else "controller"
    png = save_figure(figure, output / f"{stem}.png", dpi=120)
    rows = [experiments.jsonable_row(row) for row in table]
    if as_json:
        print_json(dict(experiment=name, figure=str(png), rows=rows), [png])
    else:
        out.print(text, highlight=False)
        out.print(f"figure: {png}", highlight=False)
