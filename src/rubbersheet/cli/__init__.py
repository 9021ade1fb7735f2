"""The ``rubbersheet`` command line. Thin: parse, call the library, write files.

The app is built here from one module per command group; each module lists
its commands in a :class:`~rubbersheet.cli.common.Commands` and imports only
:mod:`rubbersheet.cli.common`, never this package's ``__init__``. Bad input
ends with one line on stderr naming what is wrong and exit code 2.
"""

from __future__ import annotations

import gc
import sys

import typer

from . import analysis, design, experiments, info, movie, report, simulate, spacetime, sweep, validate
from .common import Command, Group, err, out

app = typer.Typer(add_completion=False, no_args_is_help=True, cls=Group,
                  context_settings={"help_option_names": ["-h", "--help"]},
                  help="Self-propelled vehicles on elastic membranes, and their spacetime.")

COMMAND_MODULES = (info, simulate, report, validate, analysis, spacetime, sweep, experiments, movie, design)


def _print_version(value: bool):
    if value:
        from .. import __version__

        out.print(f"rubbersheet {__version__}", highlight=False)
        raise typer.Exit()


@app.callback()
def main_callback(
    version: bool = typer.Option(False, "--version", help="print the version and exit", is_eager=True,
                                 callback=_print_version, expose_value=False),
):
    """Self-propelled vehicles on elastic membranes, and their spacetime."""


for _module in COMMAND_MODULES:
    for _name, _function in _module.command:
        app.command(name=_name, cls=Command)(_function)


def main():  # pragma: no cover - console entry point
    from . import figures

    figures.prestart(sys.argv[1:])  # simulate, demo: their figure's worker starts while typer parses
    try:
        sys.exit(app())
    finally:
        figures.stop_prestarted()
        # The interpreter's last garbage collection, at exit, walks every object
        # numba and matplotlib created: 0.2-0.3 s of a command's wall time.
        # Frozen objects are left to the process's end (and to reference
        # counting, as at every exit); atexit handlers still run.
        gc.freeze()


__all__ = ["app", "err", "main", "out"]
