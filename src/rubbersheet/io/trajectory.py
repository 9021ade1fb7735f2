"""Trajectories: a light container, xarray Datasets and NetCDF files.

Layout (docs/architecture.md): coordinates ``time`` (s) and ``vehicle``
(names); variables ``x``, ``y``, ``z`` (m), ``heading`` (rad, direction of
motion in the lab frame, wrapped to (-pi, pi]), ``speed`` (m/s), ``tilt``
(rad); NaN after a vehicle's run ended. Attributes: ``scenario`` (TOML text),
``rubbersheet_version``, ``citation``. A noisy ensemble adds the coordinates
``trial`` and ``template`` and the variable ``epsilon`` on ``vehicle``
(experiments/runner.py).

:class:`Trajectory` holds the same without xarray, so that ``rubbersheet
simulate`` and ``demo`` neither import xarray (with pandas and, on writing,
dask) nor build a Dataset: :func:`write_netcdf` writes it with the netCDF4
library, and ``xarray.open_dataset`` of the file gives the Dataset that
:meth:`Trajectory.to_dataset` builds (the file is the one xarray's
``to_netcdf(engine="netcdf4")`` would write: the same variables in the same
order, float64 with a NaN ``_FillValue``, the names as variable-length
strings, contiguous, uncompressed).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import __version__
from .citation import CITATION
from .files import atomic_path

UNITS = dict(x="m", y="m", z="m", heading="rad", speed="m/s", tilt="rad")
DIMS = ("time", "vehicle")


@dataclasses.dataclass
class Trajectory:
    """A trajectory without xarray: what :func:`write_netcdf` writes.

    ``times`` (s, shape (T,)) and ``names`` (N vehicle names) are the index
    coordinates; ``variables`` and ``coords`` (the other coordinates) map a
    name to ``(dims, values, attrs)`` with dims from ``("time", "vehicle")``,
    in the file's order; ``attrs`` are the global attributes. ``traj[name]``
    is the array of any of them (``"time"``, ``"vehicle"`` included), as
    ``ds[name].values`` of the Dataset; ``time_attrs``: the attributes of
    ``time``. The variables that span both dimensions come first in the
    file and the Dataset, the per-vehicle ones (a noisy ensemble's
    ``epsilon``) after the coordinates, as xarray ordered them.
    """

    times: np.ndarray
    names: list
    variables: dict
    coords: dict = dataclasses.field(default_factory=dict)
    attrs: dict = dataclasses.field(default_factory=dict)
    time_attrs: dict = dataclasses.field(default_factory=lambda: {"units": "s"})

    @classmethod
    def from_run(cls, run, names, scenario_text: str = "") -> "Trajectory":
        """The trajectory of an engine :class:`~rubbersheet.engine.simulate.Run`."""
        heading = np.angle(np.exp(1j * run.states[:, :, 2]))
        data = dict(x=run.states[:, :, 0], y=run.states[:, :, 1], heading=heading,
                    z=run.observed[:, :, 0], speed=run.observed[:, :, 1], tilt=run.observed[:, :, 2])
        return cls(np.asarray(run.times, dtype=float), [str(n) for n in names],
                   {k: (DIMS, np.asarray(v, dtype=float), {"units": UNITS[k]}) for k, v in data.items()},
                   attrs=dict(scenario=scenario_text, rubbersheet_version=__version__, citation=CITATION))

    @classmethod
    def from_dataset(cls, ds) -> "Trajectory":
        """A Dataset with the coordinates ``time`` and ``vehicle`` as a
        Trajectory; ValueError naming what does not fit."""
        bad = [d for d in ds.dims if d not in DIMS]
        if bad:
            raise ValueError(f"dimensions {bad} are not allowed in a trajectory: only {list(DIMS)}")
        missing = [d for d in DIMS if d not in ds.coords]
        if missing:
            raise ValueError(f"a trajectory needs the coordinates {list(DIMS)}: {missing} missing")

        def entry(name, v, kinds="fiuUO"):
            values = np.asarray(v.values)
            if values.dtype.kind not in kinds:
                raise ValueError(f"variable {name!r} has dtype {values.dtype}: a trajectory holds "
                                 + ("numbers and strings" if kinds == "fiuUO" else "times in seconds (numbers)"))
            return tuple(v.dims), values, dict(v.attrs)

        return cls(entry("time", ds["time"], "fiu")[1], [str(n) for n in ds["vehicle"].values],
                   {k: entry(k, v) for k, v in ds.data_vars.items()},
                   {k: entry(k, v) for k, v in ds.coords.items() if k not in DIMS}, dict(ds.attrs),
                   dict(ds["time"].attrs))

    # -- access ---------------------------------------------------------------
    @property
    def sizes(self) -> dict:
        """``{"time": T, "vehicle": N}``."""
        return {"time": len(self.times), "vehicle": len(self.names)}

    def __contains__(self, name) -> bool:
        return name in DIMS or name in self.variables or name in self.coords

    def __getitem__(self, name) -> np.ndarray:
        if name == "time":
            return self.times
        if name == "vehicle":
            return np.array(self.names, dtype=object)
        if name in self.variables:
            return self.variables[name][1]
        if name in self.coords:
            return self.coords[name][1]
        raise KeyError(f"{name!r} is not in the trajectory: it has {list(self.variables)}, "
                       f"coordinates {['time', 'vehicle', *self.coords]}")

    def _index_coords(self):
        """(name, dims, values, attrs) of the index coordinates, in the file's order."""
        return [("time", ("time",), self.times, self.time_attrs), ("vehicle", ("vehicle",), self["vehicle"], {})]

    # -- xarray ---------------------------------------------------------------
    def to_dataset(self):
        """The xarray Dataset (imports xarray)."""
        import xarray as xr

        def copy(entry):
            dims, values, attrs = entry
            return dims, values, dict(attrs)

        coords = dict(time=("time", self.times, dict(self.time_attrs)), vehicle=list(self.names))
        ds = xr.Dataset({k: copy(v) for k, v in self.variables.items() if not _per_vehicle(v)}, coords=coords)
        if self.coords:
            ds = ds.assign_coords({k: copy(v) for k, v in self.coords.items()})
        for k, v in self.variables.items():
            if _per_vehicle(v):
                ds[k] = copy(v)
        ds.attrs.update(self.attrs)
        return ds


def _per_vehicle(entry) -> bool:
    """Whether a variable does not span both dimensions (it comes after the
    coordinates, in the file as in the Dataset)."""
    return tuple(entry[0]) != DIMS


def to_dataset(run, names, scenario_text: str = ""):
    """The trajectory Dataset of an engine :class:`~rubbersheet.engine.simulate.Run`."""
    return Trajectory.from_run(run, names, scenario_text).to_dataset()


def write_netcdf(trajectory, path):
    """Write a :class:`Trajectory` (or a Dataset of its layout, see
    :meth:`Trajectory.from_dataset`) to NetCDF-4 atomically: the file appears
    only when complete. Returns ``path``."""
    import netCDF4

    if not isinstance(trajectory, Trajectory):
        trajectory = Trajectory.from_dataset(trajectory)
    t = trajectory
    index = t._index_coords()
    # the file's order, as xarray writes it: the (time, vehicle) variables, the
    # coordinates, then the per-vehicle variables
    entries = ([(k, *v) for k, v in t.variables.items() if not _per_vehicle(v)]
               + [(name, dims, values, attrs) for name, dims, values, attrs in index]
               + [(k, *v) for k, v in t.coords.items()]
               + [(k, *v) for k, v in t.variables.items() if _per_vehicle(v)])
    dims = {name: len(values) for name, _, values, _ in index}
    for name, var_dims, values, _ in entries:
        if np.shape(values) != tuple(dims.get(d, -1) for d in var_dims):
            raise ValueError(f"variable {name!r} has shape {np.shape(values)}: its dimensions {tuple(var_dims)} "
                             f"are {tuple(dims.get(d) for d in var_dims)} long")
    data_names = set(t.variables)
    attached = set()
    coordinates = {}
    for name, var_dims, _, _ in entries:  # CF: each variable names the coordinates on its dimensions
        if name in data_names:
            mine = sorted(c for c, (c_dims, _, _) in t.coords.items() if set(c_dims) <= set(var_dims))
            attached.update(mine)
            if mine:
                coordinates[name] = " ".join(mine)
    with atomic_path(path) as tmp:
        with netCDF4.Dataset(tmp, mode="w", format="NETCDF4") as nc:
            for name, size in dims.items():
                nc.createDimension(name, size)
            for name, var_dims, values, attrs in entries:
                values = np.asarray(values)
                text = values.dtype.kind in "UO"
                datatype = str if text else values.dtype
                var = nc.createVariable(name, datatype, tuple(var_dims), endian="native",
                                        fill_value=np.nan if values.dtype.kind == "f" else None)
                var.set_auto_maskandscale(False)
                extra = {"coordinates": coordinates[name]} if name in coordinates else {}
                var.setncatts({**{k: v for k, v in attrs.items() if k != "_FillValue"}, **extra})
                var[...] = np.array([str(s) for s in values.ravel()], dtype=object).reshape(values.shape) \
                    if text else values
            loose = sorted(set(t.coords) - attached)
            nc.setncatts({**t.attrs, **({"coordinates": " ".join(loose)} if loose else {})})
    return path


def read_netcdf(path):
    """Read a trajectory written by :func:`write_netcdf` as a Dataset (loaded
    into memory)."""
    import xarray as xr

    with xr.open_dataset(path, engine="netcdf4") as ds:
        return ds.load()
