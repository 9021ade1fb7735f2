"""A self-contained HTML report: one index.html with every figure inside it
(``data:`` URIs), so that the page alone shows everything; the figures are
also left beside it as PNG files, for reuse."""

from __future__ import annotations

import base64
import dataclasses
import html
import mimetypes
import os
import shutil
import tempfile
from pathlib import Path

from ..io.citation import CITATION
from ..io.files import _umask

AGREEMENT = ("agrees", "differs", "input", "new")

STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em;
       color: #222; line-height: 1.45; }
h1 { font-size: 1.7em; } h2 { margin-top: 2.2em; border-bottom: 1px solid #ccc; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.92em; color: #444; }
table { border-collapse: collapse; width: 100%; font-size: 0.92em; margin: 0.8em 0; }
th, td { border: 1px solid #ccc; padding: 0.35em 0.5em; text-align: left; vertical-align: top; }
th { background: #f3f3f3; }
td.agrees { background: #e6f4e6; } td.differs { background: #fbe9e7; }
td.input { background: #eef2fb; } td.new { background: #fff8e1; }
.note { font-size: 0.92em; background: #fafafa; border-left: 3px solid #999; padding: 0.5em 0.8em; }
nav ol { columns: 2; font-size: 0.95em; }
"""


@dataclasses.dataclass
class Row:
    """One comparison: what the paper reports and what rubbersheet gives."""

    quantity: str
    paper: str
    ours: str
    agreement: str
    comment: str = ""

    def __post_init__(self):
        if self.agreement not in AGREEMENT:
            raise ValueError(f"agreement = {self.agreement!r} is not allowed: one of {AGREEMENT}")
        for name in ("quantity", "paper", "ours"):
            if not str(getattr(self, name)).strip():
                raise ValueError(f"Row.{name} is empty for {self.quantity!r}: every cell needs a value")

    def cells(self):
        """(css class, html) of each cell."""
        comment = f"<br><small>{html.escape(self.comment)}</small>" if self.comment else ""
        return ([("", html.escape(c)) for c in (self.quantity, self.paper, self.ours)]
                + [(self.agreement, self.agreement + comment)])


ROW_HEADERS = ("quantity", "the paper reports", "rubbersheet gives", "agreement")


@dataclasses.dataclass
class ModelRow:
    """One experimental number of the paper against several models side by
    side (``models``: a (value, agreement) pair per model, in the table's
    column order), and what would have to change."""

    quantity: str
    paper: str
    models: tuple
    comment: str = ""

    def __post_init__(self):
        self.models = tuple((str(value), agreement) for value, agreement in self.models)
        for k, (value, agreement) in enumerate(self.models):
            if agreement not in AGREEMENT:
                raise ValueError(f"the agreement of model {k} = {agreement!r} is not allowed: one of {AGREEMENT}")
            if not value.strip():
                raise ValueError(f"model {k}'s value is empty for {self.quantity!r}: every cell needs a value")
        for name in ("quantity", "paper"):
            if not str(getattr(self, name)).strip():
                raise ValueError(f"ModelRow.{name} is empty for {self.quantity!r}: every cell needs a value")

    def cells(self):
        cells = [("", html.escape(self.quantity)), ("", html.escape(self.paper))]
        for value, agreement in self.models:
            cells += [("", html.escape(value)), (agreement, agreement)]
        return cells + [("", f"<small>{html.escape(self.comment)}</small>")]


@dataclasses.dataclass
class Section:
    key: str
    title: str
    reference: str
    caption: str
    figures: list
    rows: list
    notes: str = ""
    seconds: float = 0.0
    headers: tuple = ROW_HEADERS


def _row_html(row) -> str:
    return "<tr>" + "".join(f'<td class="{c}">{text}</td>' if c else f"<td>{text}</td>"
                            for c, text in row.cells()) + "</tr>"


def data_uri(path) -> str:
    """The file at ``path`` as a ``data:`` URI (its type from the suffix), for
    an ``<img>`` of a self-contained page."""
    mime = mimetypes.guess_type(str(path))[0] or "application/octet-stream"
    return f"data:{mime};base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")


def _image_source(figure: str, figures_dir) -> str:
    """A figure's ``src``: a data URI as it is; a file name (relative to
    ``figures_dir``) read and embedded."""
    if figure.startswith("data:"):
        return figure
    if figures_dir is None:
        raise ValueError(f"the figure {figure!r} is a file: render(..., figures_dir=...) embeds it")
    return data_uri(Path(figures_dir) / figure)


def _section_html(section: Section, figures_dir=None) -> str:
    figures = "".join(
        f'<figure><img src="{_image_source(f, figures_dir)}" alt="{html.escape(section.title)}"'
        + ("" if f.startswith("data:") else f' title="{html.escape(f)}"') + "></figure>"
        for f in section.figures)
    rows = "".join(_row_html(r) for r in section.rows)
    notes = f'<p class="note">{html.escape(section.notes)}</p>' if section.notes else ""
    return (f'<section id="{section.key}"><h2>{html.escape(section.title)}</h2>'
            f"<p><em>Paper: {html.escape(section.reference)}</em></p>{figures}"
            f"<figcaption>{html.escape(section.caption)}</figcaption>"
            "<table><thead><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in section.headers)
            + f"</tr></thead><tbody>{rows}</tbody></table>{notes}</section>")


def render(sections, title: str, preamble: str, footer: str, figures_dir=None) -> str:
    """The page. Each section's figures are data URIs or names of files in
    ``figures_dir``, which are embedded: the page links to no other file."""
    cite = (f'<p class="note">Cite: {html.escape(CITATION)} (<code>rubbersheet cite</code> prints the '
            "BibTeX entry).</p>")  # no link: the page needs no network
    toc = "".join(f'<li><a href="#{s.key}">{html.escape(s.title)}</a></li>' for s in sections)
    body = "".join(_section_html(s, figures_dir) for s in sections)
    return (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
            f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>"
            f"<h1>{html.escape(title)}</h1><p>{preamble}</p>{cite}<nav><ol>{toc}</ol></nav>{body}"
            f"<footer><p><small>{footer}</small></p></footer></body></html>")


class ReportDir:
    """Build the report in a temporary directory and put its files into
    ``target`` only when complete.

    Nothing else in ``target`` is touched: a new target appears whole (the
    temporary directory is renamed onto it); into an existing directory the
    report's own files are moved one by one, replacing files of the same
    names and keeping everything else. Directories get the user's usual mode
    (umask), not the 0700 of a temporary directory.
    """

    def __init__(self, target):
        self.target = Path(os.path.abspath(target))
        if self.target.exists() and not self.target.is_dir():
            raise ValueError(f"--output {target} is not allowed: it is a file, not a directory")
        home = self.target if self.target.is_dir() else self.target.parent
        home.mkdir(parents=True, exist_ok=True)
        self.path = Path(tempfile.mkdtemp(prefix=f".{self.target.name or 'report'}.", suffix=".part", dir=home))

    def commit(self) -> list:
        """Put the report's files into the target; returns their paths there."""
        files = [self.target / p.relative_to(self.path) for p in sorted(self.path.rglob("*")) if not p.is_dir()]
        if not self.target.exists():
            os.chmod(self.path, 0o777 & ~_umask())
            os.replace(self.path, self.target)
            return files
        for source in sorted(self.path.rglob("*")):
            if source.is_dir():
                continue
            destination = self.target / source.relative_to(self.path)
            if destination.is_dir():
                raise ValueError(f"{destination} is a directory where the report writes a file: "
                                 "move it away or choose another --output")
            destination.parent.mkdir(parents=True, exist_ok=True)
            os.replace(source, destination)
        self.discard()
        return files

    def discard(self):
        shutil.rmtree(self.path, ignore_errors=True)
