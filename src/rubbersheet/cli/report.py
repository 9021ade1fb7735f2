"""``rubbersheet reproduce``: build the report of the paper's results."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from .common import Commands, check_output_dir, err, out, print_json, reports_bad_input

command = Commands()

FULL_MINUTES = 2
QUICK_MINUTES = 1


@command()
@reports_bad_input
def reproduce(
    output: Path = typer.Option(Path("rubbersheet-report"), "-o", "--output", help="output directory"),
    quick: bool = typer.Option(False, "--quick", help="lower resolution, a few minutes"),
    as_json: bool = typer.Option(False, "--json", help="print the JSON summary on stdout, nothing else"),
):
    """Build a self-contained HTML report of every figure and number of the paper (the figures inside the
    page, their PNG files beside it)."""
    from ..report import SECTIONS, build_report

    check_output_dir(output, writes=["index.html"])
    minutes = QUICK_MINUTES if quick else FULL_MINUTES
    err.print(f"building {len(SECTIONS)} sections; this takes about {minutes} minute{'s' if minutes > 1 else ''} "
              "on 2 cores (measured: quick 30 s, full 35 s warm; compiling adds about 30 s)", highlight=False,
              soft_wrap=True)
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TimeElapsedColumn(), console=err, disable=not err.is_terminal) as bar:
        task = bar.add_task("report", total=len(SECTIONS))
        report = build_report(output, quick, lambda done, total, title: bar.update(task, completed=done,
                                                                                   description=title[:40]))
    if as_json:
        print_json(dict(report=str(report.index), quick=quick, sections=[_section_summary(s) for s in report.sections]),
                   report.files)
        return
    out.print(f"report: {report.index}", highlight=False)


def _section_summary(section) -> dict:
    """A section's key, title, build time (s) and how many of its rows agree, differ, ..."""
    counts = {}
    for row in section.rows:
        for agreement in ([row.agreement] if hasattr(row, "agreement") else
                          [row.first_agreement, row.second_agreement]):
            counts[agreement] = counts.get(agreement, 0) + 1
    return dict(key=section.key, title=section.title, seconds=round(section.seconds, 2), agreement=counts)
