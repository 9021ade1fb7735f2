"""``rubbersheet reproduce``: a self-contained HTML report of the paper's results."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from .. import __version__
from .html import ReportDir, render
from .sections import SECTIONS, Context

TITLE = "rubbersheet reproduces \u201cField-mediated locomotor dynamics on highly deformable surfaces\u201d"


@dataclasses.dataclass
class Report:
    """A built report: ``index`` (the page), ``files`` (every file the build
    put into the output directory, the page first) and its ``sections``
    (:class:`~rubbersheet.report.html.Section`)."""

    index: Path
    files: list
    sections: list


def build(output, quick: bool = False, progress=None) -> Path:
    """Compute every section, draw its figure, write ``output/index.html``
    (:func:`build_report`); returns its path."""
    return build_report(output, quick, progress).index


def build_report(output, quick: bool = False, progress=None) -> Report:
    """Compute every section, draw its figure, write ``output/index.html``
    with every figure embedded and the figures' PNG files beside it.

    ``progress(done, total, title)`` is called after each section. The
    directory appears only when the whole report is complete; an interrupt
    or an error leaves nothing of it.
    """
    target = ReportDir(output)
    try:
        ctx = Context(target.path, quick)
        sections = []
        for k, make in enumerate(SECTIONS):
            start = time.perf_counter()
            section = make(ctx)
            section.seconds = time.perf_counter() - start
            sections.append(section)
            if progress:
                progress(k + 1, len(SECTIONS), section.title)
        mode = "quick (lower resolution)" if quick else "full"
        preamble = (f"Each section shows what rubbersheet {__version__} computes for one result of the paper, "
                    "with a table: what the paper reports (quoted with its section), what rubbersheet gives, "
                    f"and whether they agree. Build: {mode}. The figures are inside this page; their PNG "
                    "files are also written beside it.")
        footer = "; ".join(f"{s.title}: {s.seconds:.1f} s" for s in sections)
        page = render(sections, TITLE, preamble, "Build times: " + footer, figures_dir=target.path)
        (target.path / "index.html").write_text(page)
        files = target.commit()
    except BaseException:
        target.discard()
        raise
    index = Path(output) / "index.html"
    others = [Path(output) / p.relative_to(target.target) for p in files if p.name != "index.html"]
    return Report(index, [index] + others, sections)
