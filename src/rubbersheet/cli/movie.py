"""``rubbersheet animate``: a movie of a run (docs/movies.md). Registered on
the app by :mod:`rubbersheet.cli`; thin: parse, call the library, write files."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Optional

import typer

from .common import Commands, check_output_file, err, out, print_json, reports_bad_input, run_progress

command = Commands()


@command()
@reports_bad_input
def animate(
    run: Path = typer.Argument(..., help="trajectory NetCDF written by rubbersheet simulate"),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="the movie: .mp4 or .gif "
                                          "(default: RUN with .mp4)"),
    fps: float = typer.Option(20.0, help="frames per second"),
    speed: Optional[float] = typer.Option(None, help="simulated seconds per movie second "
                                          "(default: a movie of at most 20 s)"),
    frames: Optional[int] = typer.Option(None, help="number of frames (instead of --speed)"),
    size: int = typer.Option(640, help="width in pixels"),
    trail: float = typer.Option(5.0, help="length of the vehicles' trails (s)"),
    follow: Optional[str] = typer.Option(None, help="follow this vehicle (its name)"),
    follow_width: float = typer.Option(0.3, help="half-width of the follow view (m)"),
    resolution: int = typer.Option(161, help="grid points across the view for the height map"),
    as_json: bool = typer.Option(False, "--json", help="print the JSON summary on stdout, nothing else"),
):
    """A movie of a run: the loaded sheet as a shaded height map, the vehicles and their trails."""
    from ..io.mocap import read_trajectory_netcdf
    from ..plot.movie import animate as write_movie

    target = check_output_file(output or run.with_suffix(".mp4"))
    ds = read_trajectory_netcdf(run)
    drawn = []
    with warnings.catch_warnings(record=True) as caught, run_progress(f"drawing {target.name}") as advance:
        warnings.simplefilter("always")

        def progress(fraction):
            drawn.append(fraction)
            advance(fraction)

        path = write_movie(ds, target, fps=fps, speed=speed, frames=frames, size=size, trail=trail,
                           follow=follow, follow_width=follow_width, resolution=resolution,
                           title=run.name, progress=progress)
    for w in caught:
        err.print(f"[yellow]warning:[/] {w.message}", highlight=False)
    if as_json:
        print_json(dict(movie=str(path), run=str(run), frames=len(drawn), fps=fps, width_px=size,
                        warnings=[str(w.message) for w in caught]), [path])
        return
    out.print(f"movie: {path}", highlight=False)
