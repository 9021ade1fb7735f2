"""numba's on-disk cache for the package's compiled functions, kept fresh.

numba caches a ``cache=True`` function on disk keyed by its own source file's
timestamp only: a change in a function it calls, in another file, would go
unnoticed. Here the package's compiled functions get a source stamp that also
holds a fingerprint of the source files of the compiled layers it may use
(physics; physics and engine; physics, engine and spacetime), so an edit
there recompiles them once. The cache lives
where numba puts it by default (``__pycache__`` beside the sources, else the
user's cache directory, or ``NUMBA_CACHE_DIR``).

Imported first by :mod:`rubbersheet.physics`, before any function is compiled.

This module alone reads numba beyond its public API: the list of cache
locators (``CacheImpl._locator_classes``) and a dispatcher's index file
(:func:`cache_index`, :func:`is_cached`). numba is pinned below the next minor version in
pyproject.toml, and tests/engine/test_cache.py names what moved if a new
numba changes either.
"""

from __future__ import annotations

import functools
import hashlib
import pickle
from pathlib import Path

from numba.core import caching

PACKAGE = Path(__file__).resolve().parent.parent
COMPILED_LAYERS = ("physics", "engine", "spacetime")
# Modules of those layers that no compiled function reads (pure front doors,
# the threads a batch runs on, the rigid car's pose, plain NumPy on the
# compiled Green's functions, and this cache's own bookkeeping): an edit there
# must not recompile the engine.
NOT_COMPILED = ("engine/spec.py", "engine/threads.py", "physics/chassis.py", "physics/jitcache.py")


@functools.lru_cache(maxsize=None)
def fingerprint(upto: str = COMPILED_LAYERS[-1]) -> str:
    """SHA-1 of the sources (names and contents) of the compiled layers up to
    and including ``upto`` (a layer imports only those above it)."""
    h = hashlib.sha1()
    for layer in COMPILED_LAYERS[:COMPILED_LAYERS.index(upto) + 1]:
        for path in sorted((PACKAGE / layer).glob("*.py")):
            if f"{layer}/{path.name}" in NOT_COMPILED:
                continue
            h.update(path.name.encode())
            h.update(path.read_bytes())
    return h.hexdigest()


@functools.lru_cache(maxsize=None)
def _in_package(py_file) -> tuple | None:
    """The parts of a source file's path inside the package; None outside
    (resolved once per file: the package's modules define some 100 cached
    functions, and each asks at import)."""
    try:
        path = Path(py_file).resolve()
    except OSError:
        return None
    return path.relative_to(PACKAGE).parts if path.is_relative_to(PACKAGE) else None


def layer_of(py_file) -> str:
    """The compiled layer a source file belongs to (the last one if none)."""
    parts = _in_package(py_file)
    if parts is None:
        raise ValueError(f"{py_file} is not a source file of the package ({PACKAGE})")
    return parts[0] if parts[0] in COMPILED_LAYERS else COMPILED_LAYERS[-1]


class _Fresh:
    """Locator mixin: only the package's files; the stamp adds :func:`fingerprint`."""

    @classmethod
    def from_function(cls, py_func, py_file):
        return super().from_function(py_func, py_file) if _in_package(py_file) is not None else None

    def get_source_stamp(self):
        return (super().get_source_stamp(), fingerprint(layer_of(self._py_file)))


class _UserProvided(_Fresh, caching.UserProvidedCacheLocator):
    pass


class _InTree(_Fresh, caching.InTreeCacheLocator):
    pass


class _UserWide(_Fresh, caching.UserWideCacheLocator):
    pass


def cache_index(dispatcher) -> Path | None:
    """numba's cache index file of a ``cache=True`` dispatcher (None where
    numba does not say): whether the file exists tells whether the first
    call will compile."""
    try:
        return Path(dispatcher._cache._cache_file._index_path)
    except AttributeError:
        return None


def is_cached(dispatcher) -> bool:
    """Whether numba's cache holds a fresh entry of a ``cache=True``
    dispatcher, so that its first call here loads instead of compiling.

    An index file alone does not say so: one written under another source
    stamp (an edit, another release installed over this one) stays on disk,
    and numba ignores it.
    """
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except (AttributeError, OSError, EOFError, ValueError, pickle.UnpicklingError):
        return False  # no disk cache, or an index numba could not read either


def install() -> None:
    """Put the package's locators first in numba's list (idempotent)."""
    classes = caching.CacheImpl._locator_classes
    if _InTree not in classes:
        classes[:0] = [_UserProvided, _InTree, _UserWide]


install()
