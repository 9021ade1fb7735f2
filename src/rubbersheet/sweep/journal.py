"""The journal of a sweep: finished chunks, appended and fsynced as they arrive.

A text file beside the output (``OUTPUT.journal``), one JSON object a line:

- line 1, the header: ``{"rubbersheet_sweep_journal": 1, "digest": ..., "version": ...,
  "source": ..., "n_points": N, "shape": [...], "variables": {name: [dtype, trailing shape]}}``.
  ``digest`` is :attr:`Sweep.digest`, the SHA-256 of the sweep's content: a
  journal whose digest or package version differs is refused.
- then one record per finished chunk: ``{"start": s, "stop": e, "crc32": c,
  "invalid": [[point, message], ...], "data": {name: base64}}``, points
  ``s <= p < e``; each array is the raw little-endian bytes of its dtype, shape
  ``(e - s, *trailing)``, so values come back bit for bit; ``crc32`` covers
  the range, the arrays and the invalid list.

Reading stops at the first line that is incomplete or fails its check (a
write cut short by a kill); :meth:`Journal.resume` cuts the file there before
appending. While a sweep runs it holds an exclusive ``flock`` on the journal,
so a second process cannot write to it; the lock goes with the process, even
on SIGKILL.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import zlib
from pathlib import Path

import numpy as np

from .. import __version__
from ..io.files import atomic_path
from .spec import SweepError

JOURNAL_FORMAT = 1


def journal_path(output) -> Path:
    output = Path(output)
    return output.with_name(output.name + ".journal")


def _crc(start: int, stop: int, arrays: dict, layout: dict, invalid) -> int:
    crc = zlib.crc32(f"{start}:{stop}".encode())
    for name in layout:
        crc = zlib.crc32(np.ascontiguousarray(arrays[name], dtype=layout[name][0]).tobytes(), crc)
    return zlib.crc32(json.dumps(invalid).encode(), crc)


def _fsync_dir(path: Path) -> None:
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def header_for(sweep, layout: dict) -> dict:
    return {"rubbersheet_sweep_journal": JOURNAL_FORMAT, "digest": sweep.digest, "version": __version__,
            "source": sweep.source, "n_points": sweep.size, "shape": list(sweep.shape),
            "variables": layout}


class Journal:
    """An open, locked journal; :meth:`append` one finished chunk at a time."""

    def __init__(self, path: Path, layout: dict, handle):
        self.path, self.layout, self._handle = path, layout, handle

    # -- opening -----------------------------------------------------------
    @classmethod
    def create(cls, path, sweep, layout: dict) -> "Journal":
        """A new journal holding only the header (written atomically)."""
        path = Path(path)
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(header_for(sweep, layout)) + "\n")
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
        _fsync_dir(path)
        return cls(path, layout, cls._locked(path))

    @classmethod
    def resume(cls, path, sweep, layout: dict):
        """The journal of this sweep, locked, cut after its last good record,
        and the records read from it: ``(journal, records)``."""
        path = Path(path)
        handle = cls._locked(path)
        try:
            header, records, good_length = read_journal(path, handle)
            check_header(header, path, sweep, layout)
            handle.truncate(good_length)
            handle.seek(good_length)
            os.fsync(handle.fileno())
        except BaseException:
            handle.close()
            raise
        return cls(path, layout, handle), records

    @staticmethod
    def _locked(path: Path):
        handle = open(path, "rb+")
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            raise SweepError(f"{path}: the journal is in use by another running sweep") from None
        handle.seek(0, os.SEEK_END)
        return handle

    # -- writing -----------------------------------------------------------
    def append(self, start: int, stop: int, arrays: dict, invalid=()) -> None:
        """Write one finished chunk and fsync it before returning."""
        invalid = [[int(p), str(m)] for p, m in invalid]
        record = {"start": int(start), "stop": int(stop),
                  "crc32": _crc(start, stop, arrays, self.layout, invalid), "invalid": invalid,
                  "data": {name: base64.b64encode(np.ascontiguousarray(arrays[name], dtype=dt).tobytes()).decode()
                           for name, (dt, _) in self.layout.items()}}
        self._handle.write((json.dumps(record, separators=(",", ":")) + "\n").encode())
        self._handle.flush()
        os.fsync(self._handle.fileno())

    def close(self) -> None:
        if not self._handle.closed:
            self._handle.close()

    def remove(self) -> None:
        """Delete the journal (the sweep's output is complete)."""
        self.close()
        self.path.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_journal(path, handle=None):
    """``(header, records, good_length)``: the header, each valid record as
    ``(start, stop, arrays, invalid)``, and the byte length up to the last
    valid record. SweepError if the file is not a sweep journal."""
    path = Path(path)
    own = handle is None
    handle = open(path, "rb") if own else handle
    try:
        handle.seek(0)
        first = handle.readline()
        try:
            header = json.loads(first) if first.endswith(b"\n") else None
        except ValueError:
            header = None
        if not isinstance(header, dict) or header.get("rubbersheet_sweep_journal") != JOURNAL_FORMAT:
            raise SweepError(f"{path}: not a rubbersheet sweep journal (format {JOURNAL_FORMAT}): "
                             "refusing to resume; delete it or choose another output")
        layout = header.get("variables", {})
        records, good = [], len(first)
        for line in handle:
            record = _record(line, layout)
            if record is None:
                break
            records.append(record)
            good += len(line)
        return header, records, good
    finally:
        if own:
            handle.close()


def _record(line: bytes, layout: dict):
    """One record line decoded and checked, or None (torn or corrupt)."""
    if not line.endswith(b"\n"):
        return None
    try:
        r = json.loads(line)
        start, stop, invalid = int(r["start"]), int(r["stop"]), r["invalid"]
        if stop <= start:
            return None
        arrays = {}
        for name, (dtype, trailing) in layout.items():
            raw = base64.b64decode(r["data"][name], validate=True)
            arrays[name] = np.frombuffer(raw, dtype=dtype).reshape(stop - start, *trailing).astype(
                np.dtype(dtype).newbyteorder("="))
        if _crc(start, stop, arrays, layout, invalid) != r["crc32"]:
            return None
    except (ValueError, KeyError, TypeError):
        return None
    return start, stop, arrays, [(int(p), str(m)) for p, m in invalid]


def check_header(header: dict, path, sweep, layout: dict) -> None:
    """Refuse a journal that belongs to another sweep or another version."""
    if header.get("digest") != sweep.digest:
        raise SweepError(f"{path}: the journal belongs to a different sweep (from "
                         f"{header.get('source')!r}, content hash {str(header.get('digest'))[:12]}; "
                         f"{sweep.source} has {sweep.digest[:12]}): refusing to resume; delete the "
                         "journal or choose another output")
    if header.get("version") != __version__:
        raise SweepError(f"{path}: the journal was written by rubbersheet {header.get('version')}, "
                         f"this is {__version__}: results could differ, refusing to resume; delete "
                         "the journal to start again")
    if header.get("n_points") != sweep.size or header.get("variables") != layout:
        raise SweepError(f"{path}: the journal's layout does not match the sweep: refusing to resume; "
                         "delete it to start again")
