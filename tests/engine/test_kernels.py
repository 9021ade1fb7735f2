"""engine.kernels: a compiled function passed as a Ref by a function numba caches.

The module leans on numba beyond its public extension API (a subclass of
``types.Dispatcher``, ``numba.core.imputils.lower_constant``); these tests
say so when a numba release changes what it relies on. (Passed as a plain
value, a compiled function leaves its process address in the caller's code
wherever LLVM keeps the call that receives it, and numba then refuses to
cache the caller: it did for the integrators' entry points once their cold
pieces were called, docs/performance.md. Whether a small example keeps the
call is LLVM's choice, so no test here shows it.)
"""

import doctest
import os
import subprocess
import sys

import numba
import pytest

from rubbersheet.engine import kernels

MODULE = '''
import numba
from rubbersheet.engine.kernels import Ref


@numba.njit(cache=True)
def double(x):
    return 2.0 * x


@numba.njit  # neither inlined nor cached: compiled into its caller's cache entry
def apply(f, x):
    return f(x) + 1.0


DOUBLE = Ref(double)


@numba.njit(cache=True)
def by_ref(x):
    return apply(DOUBLE, x)
'''

RELIES = (f"engine.kernels relies on numba {numba.__version__}'s Dispatcher type and constant lowering; "
          "see its docstring and the numba pin in pyproject.toml")


def _run(tmp_path, entry):
    """entry(1.5) and its cache hits, in a fresh process with warnings as errors."""
    script = ("import warnings; warnings.simplefilter('error'); import refmod; "
              f"print(refmod.{entry}(1.5), sum(refmod.{entry}.stats.cache_hits.values()))")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
           "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    return done.returncode, done.stdout.split(), done.stderr


@pytest.fixture
def module(tmp_path):
    (tmp_path / "refmod.py").write_text(MODULE)
    return tmp_path


def test_a_function_passing_a_ref_is_cached_and_loaded_by_another_process(module):
    for hits in ("0", "1"):
        code, out, err = _run(module, "by_ref")
        assert code == 0, f"{RELIES}:\n{err}"
        assert out == ["4.0", hits], f"{RELIES}: printed {out} (value, cache hits), expected ['4.0', '{hits}']"


def test_the_kernel_type_is_its_own_and_named_without_an_address():
    double = numba.njit(lambda x: 2.0 * x)
    kernel_type = numba.typeof(kernels.Ref(double))
    assert isinstance(kernel_type, kernels.KernelType)
    assert kernel_type != numba.typeof(double)
    assert kernel_type == numba.typeof(kernels.Ref(double))
    assert "0x" not in kernel_type.name and "test_kernels" in kernel_type.name


def test_docstring_example():
    results = doctest.testmod(kernels, raise_on_error=True)
    assert results.failed == 0 and results.attempted == 5  # the example's five lines


def test_the_cold_closures_of_each_integrator_are_named_apart():
    """Two closures of one factory, compiled in two processes into two cached
    entry points, must not share a symbol (kernels.named): the lanes of both
    integrators loaded in one process read each other's root finder."""
    from rubbersheet.engine import builtin, dop853, dopri

    names = {dopri.make_locate(m._interp).py_func.__qualname__ for m in (dopri, dop853)}
    assert names == {"make_locate.<locals>.locate_dopri", "make_locate.<locals>.locate_dop853"}
    for pair in ((builtin._START_LANE_853, builtin._START_LANE_5), (builtin._LANE_STEPS_853, builtin._LANE_STEPS_5),
                 (builtin._ACCEPT_LANES_853, builtin._ACCEPT_LANES_5)):
        assert len({closure.py_func.__qualname__ for closure in pair}) == 2
