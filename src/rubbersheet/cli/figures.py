"""The figure of a run, drawn beside the run by a worker process.

``rubbersheet simulate`` and ``demo`` start :mod:`rubbersheet.plot.worker`
first thing, so that its import of matplotlib and the drawing of the bare
sheet run on the second core while this process imports numba and
integrates; then they send it the paths and write the NetCDF file while it
draws and saves the PNG. This module is the parent's side: it imports
neither matplotlib nor numba. Messages go through a writer thread, so that
the parent never waits for the worker to read them.
"""

from __future__ import annotations

import pickle
import queue
import signal
import subprocess
import sys
import threading
from pathlib import Path

import rubbersheet

# the worker runs this tree's rubbersheet, whatever the parent's sys.path came from
ROOT = str(Path(rubbersheet.__file__).resolve().parent.parent)
# After main() the worker ends at once (os._exit): it has answered and
# flushed, and the interpreter's finalization would wait on the stdin that
# its reader thread may still hold (a fatal error at shutdown).
BOOT = f"""\
import os, sys
if {ROOT!r} not in sys.path:
    sys.path.insert(0, {ROOT!r})
try:
    from rubbersheet.plot.worker import main
except KeyboardInterrupt:
    sys.exit(130)
except BaseException as exc:
    print("error: cannot start the figure worker: " + " ".join(str(exc).split()), flush=True)
    sys.exit(1)
code = main()
sys.stdout.flush()
sys.stderr.flush()
os._exit(code)
"""
STOP_TIMEOUT = 10.0  # s: an interrupted worker's clean-up


class FigureError(RuntimeError):
    """The worker could not draw or save the figure; the message is one line."""


class FigureWorker:
    """One figure drawn by a :mod:`rubbersheet.plot.worker` process.

    :meth:`start` (None where no worker can start: draw in this process
    instead), :meth:`sheet` (the bare sheet, as soon as the scenario is
    known), :meth:`draw` (the paths), :meth:`result` (wait; raises
    :class:`FigureError`), and :meth:`stop` in a ``finally`` (ends a worker
    that was not waited for: it writes nothing, or removes its partial file).
    """

    def __init__(self, process: subprocess.Popen):
        self._process = process
        self._queue: queue.Queue = queue.Queue()
        self._writer = threading.Thread(target=self._write, name="figure-worker-input", daemon=True)
        self._writer.start()
        self._done = False
        self._path = None

    @classmethod
    def start(cls) -> "FigureWorker | None":
        """A running worker (the one :func:`prestart` started, if any); None
        if matplotlib is already loaded in this process (drawing here then
        costs less than starting a worker) or if no worker can be started
        (:meth:`spawn`)."""
        global _prestarted
        if _prestarted is not None:
            worker, _prestarted = _prestarted, None
            return worker
        if "matplotlib.pyplot" in sys.modules:
            return None
        return cls.spawn()

    @classmethod
    def spawn(cls) -> "FigureWorker | None":
        """A new worker process; None if it cannot be started."""
        try:
            process = subprocess.Popen([sys.executable, "-P", "-c", BOOT], stdin=subprocess.PIPE,
                                       stdout=subprocess.PIPE)
        except OSError:
            return None
        return cls(process)

    def _write(self):
        if hasattr(signal, "pthread_sigmask"):
            # a worker that ended early must give this thread EPIPE, not kill the
            # process: Python ignores SIGPIPE, but a library may have restored
            # its default (gmsh does)
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGPIPE})
        stdin = self._process.stdin
        try:
            while (data := self._queue.get()) is not None:
                stdin.write(data)
                stdin.flush()
        except (OSError, ValueError):  # the worker ended (or was stopped): result() says why
            pass
        finally:
            try:
                stdin.close()
            except OSError:
                pass

    def _send(self, *message):
        self._queue.put(pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL))

    def sheet(self, membrane, dpi: int) -> None:
        """The bare sheet of a :class:`~rubbersheet.physics.membrane.Membrane`,
        for a figure of ``dpi``: the worker draws it while this process goes on."""
        grid, z = membrane.bare_height_grid()
        self._send("sheet", membrane.radius, membrane.cap_radius, grid, z, dpi)

    def draw(self, kind: str, path: Path, title: str, dpi: int, data: dict) -> None:
        """Ask for the figure (``kind`` ``"paths"`` or ``"swarm"``) of
        ``data`` (``time``, ``vehicle``, ``x``, ``y``: arrays) at ``path``."""
        self._path = Path(path)
        self._send("draw", kind, str(path), title, dpi, data)

    def result(self) -> Path:
        """Wait for the worker; the figure's path, or :class:`FigureError`."""
        self._queue.put(None)
        self._writer.join()
        answer = self._process.stdout.read().decode(errors="replace").strip()
        code = self._process.wait()
        self._process.stdout.close()
        self._done = True
        if code == 0 and answer.startswith("ok "):
            return self._path
        why = answer.removeprefix("error: ") if answer.startswith("error: ") else \
            f"the figure worker stopped with exit status {code}"
        raise FigureError(why)

    def stop(self) -> None:
        """End a worker that :meth:`result` did not wait for (the command
        failed or was interrupted): an interrupted worker removes its partial
        file. Harmless after :meth:`result`."""
        if self._done:
            return
        self._done = True
        process = self._process
        if process.poll() is None:
            process.terminate()
        try:
            process.wait(STOP_TIMEOUT)
        except subprocess.TimeoutExpired:  # pragma: no cover - a worker stuck in the kernel
            process.kill()
            process.wait()
        self._queue.put(None)
        self._writer.join(STOP_TIMEOUT)
        process.stdout.close()


_prestarted: FigureWorker | None = None
PRESTART_COMMANDS = ("demo", "simulate")
NO_FIGURE_OPTIONS = {"-h", "--help", "--list-presets"}


def prestart(args) -> None:
    """Start the worker before the command line is parsed, when ``args``
    (``sys.argv[1:]``) name a command that draws a run's figure: the parsing
    (typer's, 0.1-0.2 s) then overlaps with the worker's start, which is the
    longer of the two processes' paths on an idle machine. The command takes
    it with :meth:`FigureWorker.start`; :func:`stop_prestarted` ends one
    that no command took (bad input, ``--help``)."""
    global _prestarted
    if args[:1] and args[0] in PRESTART_COMMANDS and not NO_FIGURE_OPTIONS & set(args) \
            and "matplotlib.pyplot" not in sys.modules:
        _prestarted = FigureWorker.spawn()


def stop_prestarted() -> None:
    """Stop a worker :func:`prestart` started that no command took."""
    global _prestarted
    if _prestarted is not None:
        worker, _prestarted = _prestarted, None
        worker.stop()
