"""``rubbersheet cite``: the paper behind the models. Registered on the app by
:mod:`rubbersheet.cli`."""

from __future__ import annotations

import typer

from .common import Commands, print_json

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
