"""Parameter sweeps: every combination of some scenario keys, run on all local
cores or on a Dask cluster, journaled so that a killed sweep resumes, and
gathered into one NetCDF file whose dimensions are the axes (docs/sweeps.md).

>>> from rubbersheet.sweep import load_sweep, run_sweep
>>> sweep = load_sweep("examples/sweep_precession.toml")      # doctest: +SKIP
>>> result = run_sweep(sweep, "out/precession.nc")             # doctest: +SKIP
>>> result.dataset.precession_deg.sel(vehicle="heavy")         # doctest: +SKIP

The package is also callable: ``rubbersheet.sweep(spec, output, ...)`` is
:func:`rubbersheet.api.sweep` (a Sweep, a file, TOML text or a preset's
name), so that ``import rubbersheet as rs; rs.sweep(...)`` works whether or
not this package has been imported (importing it sets ``rubbersheet.sweep``
to the package).
"""

import sys
import types

from .spec import Axis, Sweep, SweepError, load_sweep, parse_sweep
from .run import SweepResult, compute_chunk, run_sweep

__all__ = ["Axis", "Sweep", "SweepError", "SweepResult", "compute_chunk", "load_sweep",
           "parse_sweep", "run_sweep"]


class _CallablePackage(types.ModuleType):
    """This package, callable as :func:`rubbersheet.api.sweep`."""

    def __call__(self, spec, output, **options):
        from ..api import sweep

        return sweep(spec, output, **options)


sys.modules[__name__].__class__ = _CallablePackage
