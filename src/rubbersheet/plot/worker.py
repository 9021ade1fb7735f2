"""The figure of ``rubbersheet simulate`` / ``demo``, drawn in a process of its own.

The command starts this worker (:mod:`rubbersheet.cli.figures`) before it
loads the engine, so that importing matplotlib here overlaps with importing
numba and integrating there (the machine's second core). The worker reads
pickled messages on stdin, from its parent only:

- ``("sheet", radius, cap_radius, grid, z, dpi)``: the bare sheet (m; see
  :func:`~rubbersheet.plot.paths_background`), drawn at once (and rendered
  once at the figure's resolution if the paths have not arrived yet);
- ``("draw", kind, path, title, dpi, data)``: ``kind`` ``"paths"`` or
  ``"swarm"``, ``data`` a mapping with ``time``, ``vehicle``, ``x``, ``y``
  (and ``template`` for a noisy ensemble's trials: :func:`~rubbersheet.plot.draw_ensemble`);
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
import queue
import signal
import sys
import threading


_INTERRUPTED = [False]


def _interrupt(signum, frame):
    # the first interrupt (SIGINT from the terminal, SIGTERM from the parent,
    # often both) unwinds; later ones must not cut short the removal of a
    # partial file (io.files.atomic_path)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _INTERRUPTED[0] = True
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
        if _INTERRUPTED[0]:  # the interrupt, surfacing as another error (a library's callback cut short)
            return 130
        _answer(stdout, f"error: {_one_line(exc)}")
        return 1
    finally:
        gc.freeze()  # no last collection of matplotlib's objects at exit (as rubbersheet.cli.main)
        # (cli.figures.BOOT then ends the process without finalizing it)


def _answer(stdout, line: str) -> None:
    try:
        stdout.write(line + "\n")
        stdout.flush()
    except OSError:  # the parent is gone
        pass


def _one_line(exc: Exception) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        text = exc.strerror + (f": {exc.filename}" if exc.filename else "")
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def _read(stdin, messages: queue.Queue) -> None:
    """Put each message on the queue as it arrives; None at the end of the input."""
    try:
        while True:
            messages.put(pickle.load(stdin))
    except Exception:  # EOF, or a message cut short: the parent is gone or gave up
        messages.put(None)


def _serve(stdin, stdout) -> int:
    from ..io.files import save_figure
    from . import draw_paths, draw_swarm, paths_background

    # a thread reads the input, so that the paths arrive while the sheet is drawn
    messages: queue.Queue = queue.Queue()
    threading.Thread(target=_read, args=(stdin, messages), name="figure-input", daemon=True).start()
    background = sheet = None
    while True:
        message = messages.get()
        if message is None:  # the end of the input before a figure was asked for: write nothing
            return 0
        if message[0] == "sheet":
            _, radius, cap_radius, grid, z, dpi = message
            background = paths_background(radius, cap_radius, grid, z)
            sheet = (radius, cap_radius)
            if messages.empty():
                # while the parent is still integrating: lay out and render the
                # static part once (text layouts are cached by resolution)
                background.set_dpi(dpi)
                background.canvas.draw()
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
            _answer(stdout, f"ok {path}")
            return 0
        else:
            raise ValueError(f"unknown message {message[0]!r}")
