"""Trajectories without xarray (io.trajectory.Trajectory): the Dataset they
build and the NetCDF file the netCDF4 writer makes are those xarray made
before (issue 13: the CLI's start-up without xarray, pandas and dask)."""

import types

import netCDF4
import numpy as np
import pytest
import xarray as xr

from rubbersheet import __version__
from rubbersheet.io.citation import CITATION
from rubbersheet.io.trajectory import UNITS, Trajectory, read_netcdf, to_dataset, write_netcdf


def fake_run(n_time=40, n=3, stop=(None, 25, 7)):
    """An engine Run's arrays: n vehicles, vehicle k's samples NaN from ``stop[k]``."""
    rng = np.random.default_rng(1)
    states = rng.normal(size=(n_time, n, 3))
    states[:, :, 2] *= 5  # headings beyond (-pi, pi]: the trajectory wraps them
    observed = rng.normal(size=(n_time, n, 3))
    for k, end in enumerate(stop[:n]):
        if end is not None:
            states[end:, k] = observed[end:, k] = np.nan
    return types.SimpleNamespace(times=np.arange(n_time) / 30.0, states=states, observed=observed)


def xarray_dataset(run, names, text=""):
    """The Dataset as io.trajectory built it with xarray (before the Trajectory)."""
    heading = np.angle(np.exp(1j * run.states[:, :, 2]))
    data = dict(x=run.states[:, :, 0], y=run.states[:, :, 1], heading=heading,
                z=run.observed[:, :, 0], speed=run.observed[:, :, 1], tilt=run.observed[:, :, 2])
    ds = xr.Dataset({k: (("time", "vehicle"), v, {"units": UNITS[k]}) for k, v in data.items()},
                    coords=dict(time=("time", run.times, {"units": "s"}), vehicle=list(names)))
    ds.attrs.update(scenario=text, rubbersheet_version=__version__, citation=CITATION)
    return ds


def with_trials(ds):
    """The noisy ensemble's extra coordinates and variable, as experiments.runner added them."""
    ds = ds.assign_coords(trial=("vehicle", np.arange(ds.sizes["vehicle"])),
                          template=("vehicle", ["car"] * ds.sizes["vehicle"]))
    ds["epsilon"] = ("vehicle", np.linspace(-0.01, 0.01, ds.sizes["vehicle"]),
                     {"units": "1", "long_name": "imbalance epsilon of the trial"})
    return ds


def trajectory_with_trials(traj):
    n = traj.sizes["vehicle"]
    traj.coords.update(trial=(("vehicle",), np.arange(n), {}), template=(("vehicle",), np.array(["car"] * n), {}))
    traj.variables["epsilon"] = (("vehicle",), np.linspace(-0.01, 0.01, n),
                                 {"units": "1", "long_name": "imbalance epsilon of the trial"})
    return traj


def structure(path):
    """Everything netCDF4 says about a file: dimensions, variables in order
    with their types, attributes, storage and filters, global attributes."""
    with netCDF4.Dataset(path) as nc:
        return dict(model=nc.data_model, dims=[(k, len(v)) for k, v in nc.dimensions.items()],
                    attrs=[(a, nc.getncattr(a)) for a in nc.ncattrs()],
                    variables=[(v.name, str(v.dtype), v.dimensions, [(a, str(v.getncattr(a))) for a in v.ncattrs()],
                                v.chunking(), v.endian(), v.filters()) for v in nc.variables.values()])


def encoding(variable):
    """A variable's encoding as read back (NaN as a string, so that it compares)."""
    return {k: repr(v) for k, v in variable.encoding.items() if k != "source"}


NAMES = ["heavy", "light", "a much longer name"]
TEXT = "[membrane]\npreset = 'paper-D13.9'\n"


@pytest.mark.parametrize("trials", [False, True], ids=["run", "ensemble"])
def test_the_dataset_and_the_file_are_those_xarray_made(tmp_path, trials):
    run = fake_run()
    reference = xarray_dataset(run, NAMES, TEXT)
    traj = Trajectory.from_run(run, NAMES, TEXT)
    if trials:
        reference, traj = with_trials(reference), trajectory_with_trials(traj)
    xr.testing.assert_identical(traj.to_dataset(), reference)
    reference.to_netcdf(tmp_path / "xarray.nc", engine="netcdf4")
    assert write_netcdf(traj, tmp_path / "new.nc") == tmp_path / "new.nc"
    assert structure(tmp_path / "new.nc") == structure(tmp_path / "xarray.nc")
    with xr.open_dataset(tmp_path / "xarray.nc") as a, xr.open_dataset(tmp_path / "new.nc") as b:
        xr.testing.assert_identical(a.load(), b.load())
        for name in a.variables:
            assert b[name].dtype == a[name].dtype
            assert encoding(b[name]) == encoding(a[name])
    back = read_netcdf(tmp_path / "new.nc")
    assert back.x.encoding["_FillValue"] != back.x.encoding["_FillValue"]  # NaN
    assert np.isnan(back.x.values[25:, 1]).all() and np.isfinite(back.x.values[:25, 1]).all()
    assert list(back.vehicle.values) == NAMES and back.time.attrs["units"] == "s"
    assert back.attrs == {"scenario": TEXT, "rubbersheet_version": __version__, "citation": CITATION}


def test_a_dataset_is_written_by_the_same_writer(tmp_path):
    run = fake_run(n=2)
    ds = with_trials(xarray_dataset(run, NAMES[:2]))
    write_netcdf(ds, tmp_path / "from-dataset.nc")
    write_netcdf(trajectory_with_trials(Trajectory.from_run(run, NAMES[:2])), tmp_path / "trajectory.nc")
    ds.to_netcdf(tmp_path / "xarray.nc", engine="netcdf4")
    assert structure(tmp_path / "from-dataset.nc") == structure(tmp_path / "trajectory.nc") \
        == structure(tmp_path / "xarray.nc")
    # a plain layout without units (as a recording or a test builds it)
    plain = xr.Dataset({"x": (("time", "vehicle"), np.ones((3, 1)))}, coords=dict(time=[0.0, 0.1, 0.2], vehicle=["c"]))
    write_netcdf(plain, tmp_path / "plain.nc")
    plain.to_netcdf(tmp_path / "plain-xarray.nc", engine="netcdf4")
    assert structure(tmp_path / "plain.nc") == structure(tmp_path / "plain-xarray.nc")


def test_to_dataset_is_the_trajectory_s():
    run = fake_run()
    xr.testing.assert_identical(to_dataset(run, NAMES, TEXT), xarray_dataset(run, NAMES, TEXT))


def test_indexing_reads_like_the_dataset():
    run = fake_run()
    traj, ds = Trajectory.from_run(run, NAMES), xarray_dataset(run, NAMES)
    assert traj.sizes == dict(ds.sizes)
    for name in ("time", "vehicle", "x", "y", "heading", "tilt"):
        np.testing.assert_array_equal(traj[name], ds[name].values)
        assert name in traj
    assert "epsilon" not in traj
    with pytest.raises(KeyError, match="'epsilon' is not in the trajectory"):
        traj["epsilon"]


@pytest.mark.parametrize("ds, words", [
    (xr.Dataset({"x": (("time", "frame"), np.ones((2, 2)))}, coords=dict(time=[0.0, 1.0])),
     ["dimensions ['frame']", "only ['time', 'vehicle']"]),
    (xr.Dataset({"x": (("time", "vehicle"), np.ones((2, 1)))}, coords=dict(time=[0.0, 1.0])),
     ["needs the coordinates", "['vehicle'] missing"]),
    (xr.Dataset({"ok": (("time", "vehicle"), np.ones((2, 1), dtype=bool))}, coords=dict(time=[0.0, 1.0], vehicle=["a"])),
     ["'ok'", "dtype bool"]),
    (xr.Dataset({"x": (("time", "vehicle"), np.ones((2, 1)))},
                coords=dict(time=np.array(["2020-01-01", "2020-01-02"], dtype="datetime64[ns]"), vehicle=["a"])),
     ["'time' has dtype datetime64[ns]", "times in seconds"]),
])
def test_what_the_writer_refuses_is_named_and_nothing_is_written(tmp_path, ds, words):
    with pytest.raises(ValueError) as info:
        write_netcdf(ds, tmp_path / "bad.nc")
    assert all(w in str(info.value) for w in words), str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_a_variable_of_the_wrong_shape_is_named(tmp_path):
    traj = Trajectory.from_run(fake_run(), NAMES)
    traj.variables["epsilon"] = (("vehicle",), np.zeros(2), {})
    with pytest.raises(ValueError, match=r"'epsilon' has shape \(2,\): its dimensions \('vehicle',\) are \(3,\) long"):
        write_netcdf(traj, tmp_path / "bad.nc")
    assert list(tmp_path.iterdir()) == []
