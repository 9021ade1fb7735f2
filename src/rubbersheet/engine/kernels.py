"""Compiled functions passed as arguments by a function that numba caches.

numba lowers a compiled function passed as a value (a ``types.Dispatcher``)
to the address of its Python object in this process. A function that passes
one to a call that LLVM keeps (does not inline) therefore cannot be cached on
disk ("uses dynamic globals"): that is why the integrators' functions that take the
right-hand side were all ``inline="always"``, and why numba copied, typed
and lowered the whole integrator again inside every entry point
(docs/performance.md, "Integrator pieces called, not inlined").

A :class:`Ref` to a compiled function is typed :class:`KernelType`: called
as the function itself is (numba resolves the call when it compiles, to a
direct call of the compiled function), but its value is a null pointer that
nothing reads. A cached entry point that names a :class:`Ref` at module level
can pass it to integrator pieces that are compiled once and called. Such a
piece, if it is a closure, takes a tag in its name (:func:`named`).

This leans on numba beyond its public extension API, in this module only:
``KernelType`` subclasses ``numba.core.types.Dispatcher`` (its typing and
call lowering) and registers its constant with
``numba.core.imputils.lower_constant``. numba is pinned below the next minor
release in pyproject.toml, and ``tests/engine/test_kernels.py`` fails,
saying so, if a later numba stops caching such a function or calls it
differently.
"""

from __future__ import annotations

from numba.core import types
from numba.core.imputils import lower_constant
from numba.extending import models, register_model, typeof_impl

__all__ = ["KernelType", "Ref", "named", "short_name"]


def _qualified(dispatcher) -> str:
    """module.qualname of a compiled function."""
    return f"{dispatcher.py_func.__module__}.{dispatcher.py_func.__qualname__}"


class KernelType(types.Dispatcher):
    """The numba type of a :class:`Ref`: a compiled function known when its
    caller compiles, with no value at run time."""

    def __init__(self, dispatcher):
        super().__init__(dispatcher)
        # the name mangles its callees' symbols: the function's, not its address in this process
        self.name = f"kernel({_qualified(dispatcher)})"


register_model(KernelType)(models.OpaqueModel)


@lower_constant(KernelType)
def _null(context, builder, kernel_type, value):
    return context.get_constant_null(kernel_type)


class Ref:
    """A compiled function ``dispatcher`` to pass, by a function numba caches,
    to a compiled function it calls (not inlined) and that calls it in turn.

    >>> import numba
    >>> from rubbersheet.engine.kernels import Ref
    >>> double = Ref(numba.njit(lambda x: 2.0 * x))
    >>> apply = numba.njit(lambda f, x: f(x))
    >>> numba.njit(lambda x: apply(double, x))(1.5)
    3.0
    """

    __slots__ = ("dispatcher",)

    def __init__(self, dispatcher):
        self.dispatcher = dispatcher

    def __repr__(self) -> str:
        return f"Ref({_qualified(self.dispatcher)})"


@typeof_impl.register(Ref)
def _typeof_ref(ref, context):
    return KernelType(ref.dispatcher)


def named(tag: str):
    """Decorator (below ``nb.njit``): a closure's name with ``_tag`` appended.

    numba names a compiled function's symbol by its qualified name, its
    argument types and a number counted in the compiling process. Two
    closures of one factory with the same argument types (DOP853's and
    DOPRI5's root finder, say), compiled in two processes into two cached
    entry points, can get the same symbol, and a process that loads both
    entry points then calls one closure for the other. A closure that is
    called, not inlined, and reached from a cached entry point takes a tag
    that tells its variants apart.
    """

    def rename(function):
        function.__qualname__ = f"{function.__qualname__}_{tag}"
        return function

    return rename


def short_name(function) -> str:
    """The bare name of a :class:`Ref`, compiled or Python function (for :func:`named`'s tags)."""
    function = getattr(function, "dispatcher", function)
    return getattr(function, "py_func", function).__name__
