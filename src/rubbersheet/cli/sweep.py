"""``rubbersheet sweep``: parameter sweeps (docs/sweeps.md). Registered on the
app by :mod:`rubbersheet.cli`."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .common import Commands, check_output_file, err, exit_interrupted, out, print_json, reports_bad_input

command = Commands()


@command()
@reports_bad_input
def sweep(
    sweep_file: Optional[Path] = typer.Argument(None, metavar="SWEEP.toml",
                                                help="sweep file (TOML): a base scenario and axes"),
    output: Optional[Path] = typer.Option(None, "-o", "--output",
                                          help="NetCDF file (default rubbersheet-out/NAME.nc)"),
    scheduler: Optional[str] = typer.Option(None, "--scheduler",
                                            help="run on Dask: tcp://HOST:PORT, or local:N for a "
                                                 "LocalCluster of N worker processes"),
    resume: bool = typer.Option(False, "--resume", help="finish the sweep of the journal beside the output"),
    yes: bool = typer.Option(False, "--yes", "-y", help="run a sweep larger than the limit (100,000 runs)"),
    preset: Optional[str] = typer.Option(None, "--preset", help="a built-in sweep of the paper's figures "
                                                                "(see --list-presets); writes its figure"),
    list_presets: bool = typer.Option(False, "--list-presets", help="list the built-in sweeps and exit"),
    chunk_size: Optional[int] = typer.Option(None, "--chunk-size", min=1,
                                             help="runs per chunk (default: a few seconds of work); "
                                                  "never changes the results"),
    as_json: bool = typer.Option(False, "--json", help="print a JSON summary on stdout, nothing else"),
):
    """Run every combination of the axes of a sweep file; one NetCDF file, the axes as dimensions."""
    from ..sweep import load_sweep, run_sweep
    from ..sweep.run import format_rate
    from ..sweep.journal import journal_path
    from ..sweep.presets import PRESETS, preset as find_preset
    from ..sweep.spec import SweepError

    if list_presets:
        if as_json:
            print_json(dict(presets={p.name: p.description for p in PRESETS.values()}), [])
            return
        for p in PRESETS.values():
            out.print(f"{p.name:8s} {p.description}", highlight=False)
        return
    if (sweep_file is None) == (preset is None):
        raise SweepError("give a sweep file or --preset NAME (one of them; --list-presets lists the presets)")
    chosen = find_preset(preset) if preset else None
    spec = chosen.sweep() if chosen else load_sweep(sweep_file)
    stem = chosen.name if chosen else sweep_file.stem
    output = check_output_file(output or Path("rubbersheet-out") / f"{stem}.nc")
    try:
        result = run_sweep(spec, output, scheduler=scheduler, resume=resume, yes=yes, chunk_size=chunk_size,
                           progress=not as_json and err)
    except KeyboardInterrupt:
        exit_interrupted(f"interrupted: finished chunks are in {journal_path(output)}; run again with --resume "
                         "to finish the sweep")
    figure = None
    if chosen:
        from ..io.files import save_figure

        figure = save_figure(chosen.figure(result.dataset), Path(output).with_suffix(".png"), dpi=130)
    summary = dict(output=str(result.path), figure=None if figure is None else str(figure),
                   n_points=result.n_points, n_computed=result.n_computed, n_resumed=result.n_resumed,
                   seconds=result.seconds, runs_per_second=result.runs_per_second,
                   n_invalid=result.n_invalid)
    if chosen:  # the paper's claims on the figure it is named after, where the model contradicts them
        from ..validation import preset_notes

        summary["notes"] = preset_notes(chosen.name)
    if as_json:
        print_json(summary, [result.path] + ([] if figure is None else [figure]))
        return
    if result.n_invalid:
        point, message = result.invalid[0]
        err.print(f"[yellow]warning:[/] {result.n_invalid} point(s) were not run because their scenario is "
                  f"not allowed (outcome 'invalid'); the first: {message}", highlight=False, soft_wrap=True)
    rate = "" if not result.n_computed else (f" in {result.seconds:.1f} s "
                                             f"({format_rate(result.runs_per_second)} runs/s)")
    out.print(f"sweep: {result.n_points:,} runs, {result.n_computed:,} computed{rate}, "
              f"{result.n_resumed:,} from the journal", highlight=False)
    out.print(f"output: {result.path}" + ("" if figure is None else f"\nfigure: {figure}"), highlight=False)
    for line in summary.get("notes", []):
        out.print(line, highlight=False, soft_wrap=True)
