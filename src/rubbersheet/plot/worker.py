"""The figure of ``rubbersheet simulate`` / ``demo``, drawn in a process of its own.

The command starts this worker (:mod:`rubbersheet.cli.figures`) before it
loads the engine, so that importing matplotlib here overlaps with importing
numba and integrating there (the machine's second core). The worker reads
pickled messages on stdin, from its parent only:

- ``("sheet", radius, cap_radius, grid, z, dpi)``: the bare sheet (m; see
  :func:`~rubbersheet.plot.paths_background`), drawn at once at the figure's
  resolution;
- ``("draw", kind, path, title, dpi, data)``: ``kind`` ``"paths"`` or
  ``"swarm"``, ``data`` a mapping with ``time``, ``vehicle``, ``x``, ``y``;
  the figure is saved atomically at ``path`` (:func:`~rubbersheet.io.files.save_figure`)
  and the worker ends.

It answers one line on stdout, ``ok PATH`` or ``error: WHY``, and exits 0 or 1.
At the end of its input before a ``draw`` (the parent failed or stopped) it
exits 0 having written nothing; an interrupt (SIGINT, or SIGTERM from the
parent) leaves no half-written file and exits 130. Only plain numbers and
arrays arrive, so it imports neither numba nor the compiled physics.
"""

from __future__ import annotations

import gc
import pickle
import signal
import sys


def _interrupt(signum, frame):
    # the first interrupt (SIGINT from the terminal, SIGTERM from the parent,
    # often both) unwinds; later ones must not cut short the removal of a
    # partial file (io.files.atomic_path)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise KeyboardInterrupt


def main(stdin=None, stdout=None) -> int:
    """Serve one figure (see the module's docstring); returns the exit status."""
    stdin = sys.stdin.buffer if stdin is None else stdin
    stdout = sys.stdout if stdout is None else stdout
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # ignored, as the parent ignores it
        signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        return _serve(stdin, stdout)
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # one line for the parent to report; never a traceback
        stdout.write(f"error: {_one_line(exc)}\n")
        stdout.flush()
        return 1
    finally:
        gc.freeze()  # no last collection of matplotlib's objects at exit (as rubbersheet.cli.main)


def _one_line(exc: Exception) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        text = exc.strerror + (f": {exc.filename}" if exc.filename else "")
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def _serve(stdin, stdout) -> int:
    from ..io.files import save_figure
    from . import draw_paths, draw_swarm, paths_background

    background = sheet = None
    while True:
        try:
            message = pickle.load(stdin)
        except (EOFError, pickle.UnpicklingError):  # the parent is gone or gave up: write nothing
            return 0
        if message[0] == "sheet":
            _, radius, cap_radius, grid, z, dpi = message
            background = paths_background(radius, cap_radius, grid, z)
            # lays out and renders the static part once while the parent is
            # still integrating (text layouts are cached by resolution)
            background.set_dpi(dpi)
            background.canvas.draw()
            sheet = (radius, cap_radius)
        elif message[0] == "draw":
            _, kind, path, title, dpi, data = message
            if sheet is None:
                raise ValueError("a figure was asked for before the sheet it is drawn on")
            if kind == "paths":
                figure = draw_paths(background, data, title)
            else:
                if background is not None:
                    import matplotlib.pyplot as plt

                    plt.close(background)
                figure = draw_swarm(*sheet, data, title)
            save_figure(figure, path, dpi=dpi)
            stdout.write(f"ok {path}\n")
            stdout.flush()
            return 0
        else:
            raise ValueError(f"unknown message {message[0]!r}")
