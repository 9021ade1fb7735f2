"""``rubbersheet validate``: the paper's claims computed with a model, scored.

Registered on the app by :mod:`rubbersheet.cli`. Thin: the claims, the
models and the scoring are in :mod:`rubbersheet.validation`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from ..io.citation import with_citation
from .common import Commands, check_output_dir, number, out, print_json, reports_bad_input, run_progress

command = Commands()


OPTIONS = ("--calibrated", "--parameters")  # how the commands name the calibration's two options


def _ids(listed: Optional[str], option: str):
    """The comma-separated ids of ``option`` (None: all); a list that names none is refused."""
    if listed is None:
        return None
    ids = [c.strip() for c in listed.split(",") if c.strip()]
    if not ids:
        raise ValueError(f"{option} = {listed!r} is not allowed: name at least one id, comma-separated "
                         "(leave the option out for all)")
    return ids


def _print_card(card: dict) -> None:
    from rich.table import Table

    table = Table(show_lines=False, highlight=False)
    for header in ("claim", "paper", "model", "agrees"):
        table.add_column(header, overflow="fold")
    for row in card["claims"]:
        mark = "[green]yes[/]" if row["agrees"] else "[red]no[/]"
        table.add_row(row["id"] + ("" if row["held_out"] else " (training)"), row["paper_text"],
                      row["model_text"], mark)
    out.print(table)


@command()
@reports_bad_input
def validate(
    model: str = typer.Option("default", "--model", help="the model to score (see --list-models)"),
    claims: Optional[str] = typer.Option(None, "--claims", help="comma-separated claim ids (default: all)"),
    parameters: Optional[Path] = typer.Option(None, "--parameters",
                                              help="a JSON file of calibrated parameters (rubbersheet calibrate)"),
    calibrated: bool = typer.Option(False, "--calibrated",
                                    help="use the calibration shipped with the package (rubbersheet calibrate "
                                         "of the default model)"),
    output: Path = typer.Option(Path("rubbersheet-out"), "-o", "--output", help="output directory"),
    as_json: bool = typer.Option(False, "--json", help="print the scorecard as JSON on stdout, nothing else"),
    list_models: bool = typer.Option(False, "--list-models", help="list the models and exit"),
):
    """Score the paper's claims (shipped as data) with a model: claim, paper, model, agrees."""
    from .. import validation

    if list_models:
        if as_json:
            print_json(dict(models={name: m.description for name, m in validation.MODELS.items()}), [])
            return
        for name, m in validation.MODELS.items():
            out.print(f"{name}: {m.description}", highlight=False)
        return
    chosen = validation.choose(model, parameters, calibrated, OPTIONS).model
    stem, ids = f"validation-{chosen.name}", _ids(claims, "--claims")
    check_output_dir(output, writes=(f"{stem}.png", f"{stem}.json"))
    with run_progress(f"scoring the claims with the {chosen.name} model") as advance:
        card = validation.validate(chosen, ids, progress=advance)
    from ..io.files import atomic_path, save_figure
    from ..plot.scorecard import scorecard_figure

    png = save_figure(scorecard_figure(card), output / f"{stem}.png", dpi=130)
    scorecard = output / f"{stem}.json"
    with atomic_path(scorecard) as tmp:
        Path(tmp).write_text(json.dumps(with_citation(card), indent=1))
    if as_json:
        print_json({**card, "figure": str(png), "scorecard": str(scorecard)}, [png, scorecard])
        return
    _print_card(card)
    out.print(validation.summary_line(card), highlight=False)
    out.print(f"figure: {png}\nscorecard: {scorecard}", highlight=False)


@command()
@reports_bad_input
def calibrate(
    model: str = typer.Option("default", "--model", help="the model whose parameters are fitted"),
    output: Path = typer.Option(Path("rubbersheet-out"), "-o", "--output", help="output directory"),
    as_json: bool = typer.Option(False, "--json", help="print the result as JSON on stdout, nothing else"),
):
    """Fit the parameters the paper does not give to the training claims, each with its interval."""
    from .. import validation
    from ..io.files import atomic_path

    chosen = validation.model(model)
    path = output / f"calibration-{chosen.name}.json"
    check_output_dir(output, writes=(path.name,))
    with run_progress(f"calibrating the {chosen.name} model") as advance:
        result = validation.calibrate(chosen, progress=advance)
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(with_citation(result), indent=1))
    if as_json:
        print_json({**result, "output": str(path)}, [path])
        return
    for fit in result["parameters"]:
        if fit["status"] == "fitted":
            lo, hi = fit["interval"]
            unit = fit["unit"]
            out.print(f"{fit['key']} = {number(fit['value'], unit)} (agrees with {fit['claim']} for "
                      f"{number(lo, unit, bare=True)}-{number(hi, unit)}; physical range "
                      f"{number(fit['range'][0], unit, bare=True)}-{number(fit['range'][1], unit)})", highlight=False)
        else:
            out.print(f"{fit['key']}: refused: {fit['reason']}", highlight=False)
    out.print(f"parameters: {path} (rubbersheet validate --parameters {path})", highlight=False)


def _print_predictions(rows) -> None:
    from rich.table import Table

    from ..validation.predictions import describe

    table = Table(highlight=False)
    for header in ("prediction", "value", "range", "command"):
        table.add_column(header, overflow="fold")
    for row in rows:
        table.add_row(f"{row['id']}: {row['quantity']}", *describe(row), row["command"])
    out.print(table)


@command()
@reports_bad_input
def predict(
    model: str = typer.Option("default", "--model", help="the model that predicts (see validate --list-models)"),
    parameters: Optional[Path] = typer.Option(None, "--parameters",
                                              help="a JSON file of calibrated parameters (rubbersheet calibrate): "
                                                   "the predictions use them and carry their intervals"),
    calibrated: bool = typer.Option(False, "--calibrated",
                                    help="use the calibration shipped with the package"),
    only: Optional[str] = typer.Option(None, "--only", help="comma-separated prediction ids (default: all)"),
    output: Path = typer.Option(Path("rubbersheet-out"), "-o", "--output", help="output directory"),
    as_json: bool = typer.Option(False, "--json", help="print the predictions as JSON on stdout, nothing else"),
):
    """What the model predicts that the paper did not measure, each with its uncertainty."""
    from .. import validation
    from ..io.files import atomic_path
    from ..validation.predictions import predict as make_predictions

    choice = validation.choose(model, parameters, calibrated, OPTIONS)
    chosen, intervals = choice.model, choice.intervals
    path, ids = output / f"predictions-{chosen.name}.json", _ids(only, "--only")
    check_output_dir(output, writes=(path.name,))
    with run_progress(f"predicting with the {chosen.name} model") as advance:
        rows = make_predictions(chosen, intervals, ids, progress=advance, flags=choice.flags)
    result = dict(model=chosen.name, parameters=dict(chosen.parameters),
                  intervals=[vars(i) for i in intervals], predictions=rows)
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(with_citation(result), indent=1))
    if as_json:
        print_json({**result, "output": str(path)}, [path])
        return
    _print_predictions(rows)
    out.print(f"predictions: {path}", highlight=False)
