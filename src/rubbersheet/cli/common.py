"""What every command module shares: the consoles, the bad-input decorator,
progress on stderr, the list a module registers its commands in, the JSON
summary (:func:`print_json`), numbers for people (:func:`number`) and
Ctrl-C (:class:`Command`: one line, exit code 130).

Imported by the command modules; it imports none of them, so the package
:mod:`rubbersheet.cli` builds the app without an import circle.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import numbers
import os
import signal
import sys
import tempfile
import threading
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from typer.core import TyperCommand, TyperGroup

try:  # typer >= 0.24 carries its own copy of click
    from typer._click import exceptions as click
except ImportError:  # pragma: no cover - older typer runs on click itself
    from click import exceptions as click

err = Console(stderr=True)
out = Console(width=None if sys.stdout.isatty() else 160)


class Commands(list):
    """A command module's commands, in order: ``@command()`` or ``@command(name="fit-membrane")``.

    Each entry is ``(name, function)``; :mod:`rubbersheet.cli` registers them on its app.
    """

    def __call__(self, name: str | None = None):
        def register(function):
            self.append((name, function))
            return function

        return register


class InputError(ValueError):
    """Bad input from the user: reported in one line, exit code 2."""


def reports_bad_input(command):
    """Turn ValueError (the library's bad-input signal) into exit code 2."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except ValueError as exc:
            if _caused_by_interrupt(exc):  # an error of the clean-up after Ctrl-C: Command reports it
                raise
            err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
            raise typer.Exit(2) from None

    return wrapper


@contextlib.contextmanager
def run_progress(description: str):
    """A progress bar on stderr; yields ``advance(fraction, description=None)``
    (a new description replaces the first). Only on a terminal: elsewhere (a
    log, a pipe) a bar that erases itself leaves a blank line and nothing else."""
    from rich.progress import (BarColumn, Progress, SpinnerColumn, TaskProgressColumn, TextColumn,
                               TimeElapsedColumn)

    with Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(),
                  TimeElapsedColumn(), console=err, transient=True, disable=not err.is_terminal) as bar:
        task = bar.add_task(description, total=1.0)

        def advance(fraction, description=None):
            bar.update(task, completed=fraction, **({} if description is None else {"description": description}))
        yield advance


# -- what a command prints ---------------------------------------------------------

def print_json(summary: dict, files) -> None:
    """Print a command's ``--json`` summary: one JSON object on stdout, with
    ``files``, every path the command wrote (in the order written), as the
    list ``"files"``, and the paper's ``citation``. Named keys (``output``,
    ``figure``, ...) stay beside it for the files with a role."""
    from ..io.citation import with_citation

    print(json.dumps(with_citation({**summary, "files": [str(path) for path in files]})))


DECIMALS = {"m": 4, "cm": 2, "mm": 1, "s": 2, "m/s": 4, "kg": 4, "deg": 2, "rad": 4, "rev": 2}
"""Decimals of a quantity in human output, by unit: what a lab measures
(0.1 mm, 0.01 s, 0.1 mm/s, 0.1 g, 0.01 deg). Other units: 4 significant figures."""
SIGNIFICANT = 4


def number(value, unit: str = "", bare: bool = False) -> str:
    """``value`` as a person reads it: rounded to what its unit means
    (:data:`DECIMALS`, else :data:`SIGNIFICANT` significant figures), with
    ``unit`` after it (not with ``bare``: in a table whose header names the
    unit); no float noise (0.09999999999999992 m is ``0.1000 m``).
    None is ``-``; bools, ints, strings (anything not a real number) are
    shown as they are, a list as its items."""
    suffix = f" {unit}" if unit and not bare else ""
    if value is None:
        return "-"
    if isinstance(value, (list, tuple)):
        return ", ".join(number(v, unit, bare) for v in value)
    if isinstance(value, (bool, str)) or not isinstance(value, numbers.Real):
        return str(value)
    if isinstance(value, numbers.Integral):
        return f"{value}{suffix}"
    value = float(value)
    if not math.isfinite(value):
        return f"{value}{suffix}"
    if unit in DECIMALS:
        text = f"{value:.{DECIMALS[unit]}f}"
        if float(text) == 0 and value != 0:  # too small for the unit's decimals: keep its digits
            text = f"{value:.{SIGNIFICANT}g}"
    else:
        text = f"{value:.{SIGNIFICANT}g}"
    return text + suffix


def cell(value, unit: str = "") -> str:
    """:func:`number` for a table cell under a header that names the unit."""
    return number(value, unit, bare=True)


MEASURE_UNITS = {"time_to_contact": "s", "t_end": "s", "gain": "", "m21": "", "margin_over_2rv": ""}
"""Units of a built-in experiment's measures (cli/simulate.py) not named by
their suffix (see :func:`measure_unit`)."""


def measure_unit(key: str) -> str:
    """The unit of a measure named ``key`` (m/s for speeds, deg for ``*_deg``,
    m for separations and margins, s for times): for :func:`number`."""
    if key in MEASURE_UNITS:
        return MEASURE_UNITS[key]
    if key.endswith("_deg"):
        return "deg"
    if "speed" in key:
        return "m/s"
    if "separation" in key or key.startswith("margin"):
        return "m"
    return ""


# -- output locations -------------------------------------------------------------

def check_output_dir(path, option: str = "--output", writes=()) -> Path:
    """Refuse, before any work, an output directory the command could not write.

    ``path`` must be a directory or not exist yet, with its nearest existing
    parent a directory this process can create files in (tried with a probe
    file that is removed at once). ``writes``: the names of the files the
    command will write there; none of them may be a directory. Nothing is
    created. Raises InputError (one line, exit 2) naming the option, the
    path and what is wrong; returns ``path`` as a Path.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} {path} is not allowed: it is a file, not a directory "
                         "(give a directory: the command writes its files into it)")
    for name in writes:
        if (path / name).is_dir():
            raise InputError(f"{option} {path} is not allowed: {path / name} is a directory, "
                             "where the command writes a file")
    _check_can_create_in(_nearest_existing(path), option, path)
    return path


def check_output_file(path, option: str = "--output") -> Path:
    """As :func:`check_output_dir`, for a command that writes one file at
    ``path`` (and files beside it): ``path`` must not be a directory."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{option} {path} is not allowed: it is a directory; give the path of the file "
                         f"to write (for example {path / 'sweep.nc'})")
    parent = path.parent
    if parent.exists() and not parent.is_dir():
        raise InputError(f"{option} {path} is not allowed: {parent} is a file, not a directory")
    _check_can_create_in(_nearest_existing(parent), option, path)
    return path


def _nearest_existing(path: Path) -> Path:
    probe = Path(os.path.abspath(path))
    while not probe.exists():
        probe = probe.parent
    return probe


def _check_can_create_in(directory: Path, option: str, path: Path) -> None:
    if not directory.is_dir():
        raise InputError(f"{option} {path} is not allowed: {directory} is a file, not a directory")
    try:
        fd, probe = tempfile.mkstemp(prefix=".rubbersheet-probe.", dir=directory)
    except OSError as exc:
        raise InputError(f"{option} {path} is not allowed: cannot create files in {directory} "
                         f"({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


# -- the app's click classes: plain flags in --help, usage errors in one line ----------

def _plain_flags(params) -> None:
    """No ``<bool>`` after a flag in ``--help``: a flag takes no value."""
    for param in params:
        if getattr(param, "is_flag", False) and param.metavar is None:
            param.metavar = ""


class _PlainFlags:
    """Flags (and the help option) shown without a value type in ``--help``."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        _plain_flags(self.params)

    def get_help_option(self, ctx):
        option = super().get_help_option(ctx)
        _plain_flags([option])
        return option


INTERRUPTED = ("interrupted: the files it had finished are kept, none is left half-written "
               "(each is written whole or not at all)")


class Command(_PlainFlags, TyperCommand):
    """A command whose flags show no value type in ``--help`` and whose
    Ctrl-C ends it with one line on stderr and exit code 130.

    While the command runs, the first SIGINT marks it interrupted and raises
    KeyboardInterrupt; later ones are ignored so that the unwinding (the
    removal of partial files by :func:`rubbersheet.io.files.atomic_path`,
    the figure worker's stop) is not cut short. Whatever the interrupt turns
    into on the way out (a movie's ffmpeg, which gets the terminal's SIGINT
    too, ends with an error of its own) is reported as the interrupt.
    """

    def invoke(self, ctx):
        if threading.current_thread() is not threading.main_thread():  # signals go to the main thread
            return super().invoke(ctx)
        interrupted = []

        def on_interrupt(signum, frame):
            interrupted.append(signum)
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            raise KeyboardInterrupt

        previous = signal.signal(signal.SIGINT, on_interrupt)
        try:
            return super().invoke(ctx)
        except typer.Exit as exc:  # a command that reported its interrupt itself exits 130 (sweep)
            if interrupted and exc.exit_code != 130:
                exit_interrupted()
            raise
        except BaseException as exc:
            if not (interrupted or _caused_by_interrupt(exc)):
                raise
            exit_interrupted()
        finally:
            signal.signal(signal.SIGINT, previous)


def exit_interrupted(message: str = INTERRUPTED):
    """End an interrupted command: ``message`` as one line on stderr, exit code 130."""
    err.print(message, highlight=False, soft_wrap=True)
    raise typer.Exit(130) from None


def _caused_by_interrupt(exc: BaseException) -> bool:
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


class Group(_PlainFlags, TyperGroup):
    """The app: its flags as :class:`Command`'s, and every usage error (unknown
    option, missing argument, bad option value) as one line on stderr, exit 2."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click.NoArgsIsHelpError as exc:
            print(exc.format_message())
            sys.exit(2)
        except click.UsageError as exc:
            hint = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
            err.print(f"[bold red]error:[/] {escape(exc.format_message() + hint)}", highlight=False,
                      soft_wrap=True)
            sys.exit(exc.exit_code)
        except click.ClickException as exc:
            err.print(f"[bold red]error:[/] {escape(exc.format_message())}", highlight=False, soft_wrap=True)
            sys.exit(exc.exit_code)
        except typer.Abort:
            err.print("aborted", highlight=False)
            sys.exit(1)
        sys.exit(code if isinstance(code, int) else 0)
