"""``rubbersheet compile``'s library side (api.precompile): every built-in
entry point has a target, and a target compiled once is not compiled again."""

import pytest

from rubbersheet.api import precompile
from rubbersheet.engine import builtin
from rubbersheet.spacetime import cached


def test_every_entry_point_has_a_target():
    covered = {d.__name__ for target in precompile.TARGETS for d in target.dispatchers()}
    entry_points = {f.__name__ for pair in builtin.ENTRY_POINTS.values() for f in pair} | {"observe_samples"}
    integrators = {name for name, f in vars(cached).items() if name.endswith(("_integrate", "_monitor"))
                   and getattr(f, "__module__", None) == cached.__name__}
    assert covered == entry_points | integrators


def test_a_compiled_target_is_not_compiled_again():
    calls = []
    first = precompile.compile_engines(["dop853_membrane"], progress=lambda *a: calls.append(a))
    second = precompile.compile_engines(["dop853_membrane"])
    assert [entry.name for entry in first] == ["dop853_membrane"] and first[0].seconds > 0
    assert calls == [(0, 1, "dop853_membrane"), (1, 1, "")]
    assert second[0].compiled is False and second[0].seconds < 1.0


def test_an_unknown_target_is_named_with_the_allowed_ones():
    with pytest.raises(ValueError, match=r"unknown target 'dop853'; allowed: dop853_membrane, "):
        precompile.compile_engines(["dop853"])


def test_the_api_offers_it():
    import rubbersheet as rs

    assert rs.compile_engines is precompile.compile_engines


def test_a_batch_compiles_in_the_chain_of_the_entry_points_it_calls():
    chains = precompile._chains(precompile._chosen(None))
    assert [[target.name for target in chain] for chain in chains] == [
        ["dop853_membrane", "dop853_membrane_batch"], ["dopri_membrane", "dopri_membrane_batch"],
        ["dop853_grid", "dop853_grid_batch"], ["dopri_grid", "dopri_grid_batch"],
        ["schwarzschild_geodesic"], ["vehicle_geodesic"]]
    alone = precompile._chains(precompile._chosen(["dop853_membrane_batch", "vehicle_geodesic"]))
    assert [[target.name for target in chain] for chain in alone] == [["dop853_membrane_batch"], ["vehicle_geodesic"]]


def test_with_jobs_the_chains_compile_in_other_processes(monkeypatch):
    def not_here(*args, **kwargs):
        raise AssertionError("compiled in the calling process")

    monkeypatch.setattr(precompile, "_compile_here", not_here)  # the spawned processes import their own
    calls = []
    done = precompile.compile_engines(["vehicle_geodesic", "schwarzschild_geodesic"], jobs=2,
                                      progress=lambda *a: calls.append(a))
    assert [entry.name for entry in done] == ["schwarzschild_geodesic", "vehicle_geodesic"]
    assert all(entry.seconds > 0 for entry in done)
    assert calls[0] == (0, 2, "schwarzschild_geodesic") and calls[1] == (0, 2, "schwarzschild_geodesic, vehicle_geodesic")
    assert calls[-1] == (2, 2, "")


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True])
def test_jobs_must_be_a_whole_number_of_at_least_one(jobs):
    with pytest.raises(ValueError, match=rf"compile: jobs must be a whole number of at least 1, not {jobs!r}"):
        precompile.compile_engines(["dop853_membrane"], jobs=jobs)
