"""``rubbersheet cite``: the paper behind the models; ``rubbersheet compile``:
the built-in engines compiled now. Registered on the app by :mod:`rubbersheet.cli`."""

from __future__ import annotations

import typer

from .common import Commands, err, number, out, print_json, reports_bad_input, run_progress

command = Commands()


@command()
def cite(
    bibtex: bool = typer.Option(False, "--bibtex", help="print only the BibTeX entry"),
    as_json: bool = typer.Option(False, "--json", help="print the reference, BibTeX entry and arXiv id as "
                                 "JSON on stdout, nothing else"),
):
    """Print the paper behind rubbersheet's models (arXiv:2004.03549) and its BibTeX entry."""
    from ..io.citation import ARXIV_ID, BIBTEX, REFERENCE, URL

    if as_json:  # writes no file
        print_json(dict(reference=" ".join(REFERENCE.split()), bibtex=BIBTEX, arxiv=ARXIV_ID, url=URL), [])
        return

    if not bibtex:
        typer.echo("If you use rubbersheet, please cite the paper whose model it implements:\n\n"
                   f"{REFERENCE}\n\nBibTeX:\n")
    typer.echo(BIBTEX)  # unwrapped, to paste into a .bib file


@command(name="compile")
@reports_bad_input
def compile_engines(
    targets: list[str] = typer.Argument(None, help="targets to compile (default: all of them; a wrong name lists them)",
                                        show_default=False),
    jobs: int = typer.Option(None, "--jobs", "-j", help="processes compiling at once (default: one per core; "
                             "1: in this process)", show_default=False),
    as_json: bool = typer.Option(False, "--json", help="print the targets, their seconds and whether they "
                                 "compiled as JSON on stdout"),
):
    """Compile the built-in engines now, once per machine, rather than on first use.

    For a cluster, a container image, or the one wait a lab chooses: later
    processes (and sweep workers) load them from numba's cache in under a
    second. Writes nothing but that cache. numba compiles on one core, so the
    targets compile in one process per core at once (--jobs).
    """
    import time

    from ..api.precompile import compile_engines as compile_all

    start = time.perf_counter()
    with run_progress("compiling") as advance:
        def progress(done, total, name):
            advance(done / total, f"compiling {name}" if name else "compiled")
            if name and not err.is_terminal:
                err.print(f"rubbersheet: compiling {name}; {done} of {total} done ...", highlight=False)

        done = compile_all(targets or None, progress, jobs)
    wall = time.perf_counter() - start
    total = sum(entry.seconds for entry in done)  # the targets' own times: more than the wall time with jobs
    if as_json:
        print_json(dict(targets=[dict(name=e.name, seconds=e.seconds, compiled=e.compiled) for e in done],
                        seconds=total, wall_seconds=wall), [])
        return
    for entry in done:
        how = "compiled" if entry.compiled else "loaded from the cache"
        out.print(f"{entry.name:<26} {number(entry.seconds, 's'):>10}  {how}", highlight=False)
    out.print(f"{'all':<26} {number(total, 's'):>10}  ({number(wall, 's')} wall)", highlight=False)
