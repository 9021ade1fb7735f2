"""``rubbersheet reproduce``: a self-contained HTML report of the paper's results."""

from __future__ import annotations

import time
from pathlib import Path

from .. import __version__
from .html import ReportDir, render
from .sections import SECTIONS, Context

TITLE = "rubbersheet reproduces \u201cField-mediated locomotor dynamics on highly deformable surfaces\u201d"


def build(output, quick: bool = False, progress=None) -> Path:
    """Compute every section, draw its figure, write ``output/index.html``.

    ``progress(done, total, title)`` is called after each section. The
    directory appears only when the whole report is complete.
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
                    f"and whether they agree. Build: {mode}.")
        footer = "; ".join(f"{s.title}: {s.seconds:.1f} s" for s in sections)
        (target.path / "index.html").write_text(render(sections, TITLE, preamble, "Build times: " + footer))
        target.commit()
    except BaseException:
        target.discard()
        raise
    return Path(output) / "index.html"
