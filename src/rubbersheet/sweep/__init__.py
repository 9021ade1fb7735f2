"""Parameter sweeps: every combination of some scenario keys, run on all local
cores or on a Dask cluster, journaled so that a killed sweep resumes, and
gathered into one NetCDF file whose dimensions are the axes (docs/sweeps.md).

>>> from rubbersheet.sweep import load_sweep, run_sweep
>>> sweep = load_sweep("examples/sweep_precession.toml")      # doctest: +SKIP
>>> result = run_sweep(sweep, "out/precession.nc")             # doctest: +SKIP
>>> result.dataset.precession_deg.sel(vehicle="heavy")         # doctest: +SKIP
"""

from .spec import Axis, Sweep, SweepError, load_sweep, parse_sweep
from .run import SweepResult, compute_chunk, run_sweep

__all__ = ["Axis", "Sweep", "SweepError", "SweepResult", "compute_chunk", "load_sweep",
           "parse_sweep", "run_sweep"]
