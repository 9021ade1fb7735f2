"""Every compiled entry point of engine.builtin (``ENTRY_POINTS``, and the
membrane's batches run by run, ``ONE_BY_ONE``) runs here.

The batches give each run what the one-run entry point gives it alone, bit
for bit (states, observations, outcome, end, apsides), on the membrane (in
lanes and run by run) and on a grid, with both integrators; the one-run
DOPRI5 and DOP853 agree on a grid to their tolerance. The membrane's
one-run entry points and DOP853's batch run by run are also in the default
run (here, test_dynamics.py); the rest (and the lanes, test_lanes.py)
compile only in the slow set (``pytest -m slow``).
"""

import contextlib
import math

import numpy as np
import pytest

from rubbersheet.engine import builtin
from rubbersheet.engine.fields import MembraneField, grid_field, grid_slope, membrane_slope
from rubbersheet.engine.simulate import initial_state, simulate
from rubbersheet.physics.membrane import Membrane
from rubbersheet.physics.vehicle import Vehicle


@pytest.fixture(scope="module")
def grid(annulus, heavy):
    """A gridded sheet sampled from the lone heavy car's heights on paper-D13.9
    (121 x 121 points, 2 cm apart; the frame at 1.14 m, no cap)."""
    axis = np.linspace(-1.2, 1.2, 121)
    gx, gy = np.meshgrid(axis, axis, indexing="ij")
    r = np.hypot(gx, gy)
    ok = (r > 0.11) & (r < 1.14)
    z = np.zeros_like(gx)
    z[ok] = annulus.lone_vehicle_heights(np.column_stack([gx[ok], gy[ok]]), heavy.mass, heavy.radius)[0]
    return grid_field(axis, axis, z, frame_radius=1.14)


# starts that keep orbiting, one out over the frame and, on the membrane, one into the cap
ORBITS = [initial_state(0.6, 0.0, math.pi / 2), initial_state(0.5, 1.0, math.radians(120)),
          initial_state(1.0, 2.0, 0.0)]
INTO_THE_CAP = initial_state(0.5, 0.0, math.radians(170))


@pytest.fixture
def called(monkeypatch):
    """The names of the entry points engine.builtin.call runs, in order."""
    seen = []
    real = builtin.call

    def call(dispatcher, *args):
        seen.append(dispatcher.__name__)
        return real(dispatcher, *args)

    monkeypatch.setattr(builtin, "call", call)
    return seen


def _batch_against_alone(integrator, field, starts, heavy, called, lanes=None):
    """A batch through simulate against each run alone: the same bits; the
    entry points it called (the lanes' choice ``lanes`` where given)."""
    system, batch_entry = builtin.ENTRY_POINTS[integrator, field.slope]
    expected = builtin.ONE_BY_ONE[batch_entry] if lanes is False else batch_entry
    kw = dict(sample_rate=2.0, rtol=1e-8 if integrator == "dopri5" else 1e-9, integrator=integrator)
    with contextlib.nullcontext() if lanes is None else builtin.lanes_chosen(lanes):
        batch = simulate(field, [heavy] * len(starts), starts, 20.0, coupled=False, **kw)
    assert set(called) == {expected.__name__, "observe_samples"}
    called.clear()
    assert "running" in batch.outcome and "frame" in batch.outcome, batch.outcome
    for i, start in enumerate(starts):
        lone = simulate(field, [heavy], [start], 20.0, **kw)
        np.testing.assert_array_equal(batch.states[:, i], lone.states[:, 0])
        np.testing.assert_array_equal(batch.observed[:, i], lone.observed[:, 0])
        assert batch.outcome[i] == lone.outcome[0]
        assert batch.t_end[i] == lone.t_end[0]
        np.testing.assert_array_equal(batch.apsides[i], lone.apsides[0])
    assert set(called) == {builtin.system_for(system, 1).__name__, "observe_samples"}
    assert sum(len(a) for a in batch.apsides) >= 2  # apsides were logged, and compared
    return batch


@pytest.mark.slow
@pytest.mark.parametrize("integrator, kind, lanes", [("dopri5", "membrane", True), ("dopri5", "membrane", False),
                                                     ("dopri5", "grid", None), ("dop853", "grid", None)])
def test_a_batch_gives_each_run_what_it_gives_alone(integrator, kind, lanes, annulus_field, grid, heavy, called):
    """``*_batch`` and ``*_runs`` (independent runs) against the one-run entry point (a lone car)."""
    field, starts = (annulus_field, ORBITS + [INTO_THE_CAP]) if kind == "membrane" else (grid, ORBITS)
    batch = _batch_against_alone(integrator, field, starts, heavy, called, lanes)
    assert kind == "grid" or batch.outcome[-1] == "cap"


def test_dop853s_membrane_runs_one_by_one_give_each_run_what_it_gives_alone(annulus_field, heavy, called):
    """``dop853_membrane_runs``, the default batch until its lanes are compiled (its lanes: test_lanes.py)."""
    batch = _batch_against_alone("dop853", annulus_field, ORBITS + [INTO_THE_CAP], heavy, called, lanes=False)
    assert batch.outcome[-1] == "cap"


@pytest.mark.parametrize("integrator", ["dop853", "dopri5"])
def test_one_car_takes_its_lone_entry_point_with_the_same_results_bit_for_bit(integrator, annulus_field, heavy,
                                                                               called):
    """``*_membrane_lone`` (no pair sums, no contact search) against
    ``*_membrane`` on one car, every field of the result; two coupled cars
    take ``*_membrane``."""
    from rubbersheet.engine.simulate import STOP_REASONS, pack_vehicles, terminal_flags
    from rubbersheet.physics import speed

    system = builtin.ENTRY_POINTS[integrator, membrane_slope][0]
    law = speed.tilt_controller(0.2, 2.0, 0.1)
    table = pack_vehicles([heavy], [law.packed]).ravel().copy()
    shared = (annulus_field.data, np.array([*annulus_field.bounds, 1.0]), np.full(1, -1, np.int64), 0,
              speed.builtin_kind(law.kernel))
    for start in ORBITS + [INTO_THE_CAP]:
        args = (np.array(start), 0.0, 30.0, shared, table, np.linspace(0.0, 30.0, 7), 1e-9, 1e-12,
                terminal_flags(1, True, STOP_REASONS), 10**6, 1e-12, 0.0)
        for got, want in zip(builtin.LONE[system](*args), system(*args)):
            assert np.array_equal(got, want, equal_nan=True)
    simulate(annulus_field, [heavy], ORBITS[:1], 1.0, integrator=integrator)
    simulate(annulus_field, [heavy] * 2, ORBITS[:2], 1.0, integrator=integrator)
    assert called == [f"{system.__name__}_lone", "observe_samples", system.__name__, "observe_samples"]


def test_the_lanes_are_chosen_once_compiled_or_for_a_large_batch(monkeypatch, tmp_path):
    """engine.builtin.batch_for: the runs one by one while the lanes are in
    neither this process nor numba's cache, unless the batch is large."""
    class Lanes:
        signatures = []

    lanes, runs, in_cache = Lanes(), object(), []
    monkeypatch.setitem(builtin.ONE_BY_ONE, lanes, runs)
    monkeypatch.setattr(builtin.jitcache, "is_cached", lambda dispatcher: bool(in_cache))
    assert builtin.batch_for(lanes, 1000) is runs
    assert builtin.batch_for(lanes, builtin.LANES_FROM_RUNS) is lanes
    with builtin.lanes_chosen(True):
        assert builtin.batch_for(lanes, 2) is lanes
    in_cache.append(True)
    assert builtin.batch_for(lanes, 2) is lanes
    with builtin.lanes_chosen(False):
        assert builtin.batch_for(lanes, 2) is runs
    in_cache.clear()
    Lanes.signatures = ["compiled in this process"]
    assert builtin.batch_for(lanes, 2) is lanes
    grid_batch = builtin.ENTRY_POINTS["dop853", grid_slope][1]
    assert builtin.batch_for(grid_batch, 2) is grid_batch  # no lanes on a grid


def test_a_large_batch_one_by_one_says_once_how_to_get_the_lanes(monkeypatch, capsys):
    class Lanes:
        signatures = []

    lanes, runs = Lanes(), object()
    monkeypatch.setitem(builtin.ONE_BY_ONE, lanes, runs)
    monkeypatch.setattr(builtin.jitcache, "is_cached", lambda dispatcher: False)
    monkeypatch.setattr(builtin, "_HINTED", [])
    assert builtin.batch_for(lanes, builtin.LANES_HINT_FROM - 1) is runs
    assert capsys.readouterr().err == ""
    for _ in range(2):
        assert builtin.batch_for(lanes, 20_000) is runs
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "20,000 runs one by one; `rubbersheet compile` builds the lanes" in err


@pytest.mark.slow
def test_dopri5_on_a_grid_agrees_with_dop853(grid, heavy, called):
    """The one-run DOPRI5 on a grid against DOP853 on it, both at rtol 1e-11:
    the same orbit to 1e-7 m over 30 s, the same apsides (r to 1e-7 m, t to 1e-5 s;
    the bicubic grid's curvature jumps at every cell, some 300 on the way)."""
    start = [initial_state(0.7, 0.0, math.radians(75))]
    a = simulate(grid, [heavy], start, 30.0, sample_rate=1.0, rtol=1e-11, atol=1e-13, integrator="dopri5")
    assert set(called) == {"dopri_grid", "observe_samples"}
    called.clear()
    b = simulate(grid, [heavy], start, 30.0, sample_rate=1.0, rtol=1e-11, atol=1e-13, integrator="dop853")
    assert set(called) == {"dop853_grid", "observe_samples"}
    assert a.outcome == b.outcome == ["running"]
    np.testing.assert_allclose(a.states[:, 0, :2], b.states[:, 0, :2], atol=1e-7)
    assert len(a.apsides[0]) == len(b.apsides[0]) >= 2
    np.testing.assert_array_equal(a.apsides[0][:, 3], b.apsides[0][:, 3])  # peri / apo in turn
    np.testing.assert_allclose(a.apsides[0][:, 1], b.apsides[0][:, 1], atol=1e-7)  # r (m)
    np.testing.assert_allclose(a.apsides[0][:, 0], b.apsides[0][:, 0], atol=1e-5)  # t (s)


def test_every_entry_point_is_tested():
    """The entry points are the twelve this file and the default run cover
    (a new one needs its test here)."""
    names = {f.__name__ for pair in builtin.ENTRY_POINTS.values() for f in pair}
    assert names == {"dopri_membrane", "dopri_membrane_batch", "dopri_grid", "dopri_grid_batch",
                     "dop853_membrane", "dop853_membrane_batch", "dop853_grid", "dop853_grid_batch"}
    assert {f.__name__ for f in builtin.ONE_BY_ONE.values()} == {"dopri_membrane_runs", "dop853_membrane_runs"}
    assert {f.__name__ for f in builtin.LONE.values()} == {"dopri_membrane_lone", "dop853_membrane_lone"}
    assert builtin.ENTRY_POINTS["dopri5", membrane_slope] == (builtin.dopri_membrane, builtin.dopri_membrane_batch)


def test_the_observer_alone_reports_what_a_runs_samples_do():
    from rubbersheet.engine.simulate import observe_states
    from rubbersheet.physics import speed as speed_laws

    field = MembraneField(Membrane.preset("paper-D13.9"))
    cars = [Vehicle.preset("paper-heavy"), Vehicle.preset("paper-light")]
    laws = [speed_laws.constant(0.2), speed_laws.tilt_controller(0.15, 4.0, math.radians(15.0))]
    run = simulate(field, cars, [initial_state(0.6, 0.0, math.pi / 2), initial_state(0.8, 2.0, 1.0)], 3.0,
                   speeds=laws, sample_rate=4.0)
    observed = observe_states(field, cars, run.states, run.times, laws)
    np.testing.assert_array_equal(observed, run.observed)
    lone = observe_states(field, cars[:1], run.states[:, 0], run.times)  # a lone car: its state rows alone
    assert lone.shape == (run.times.size, 1, 3) and np.all(np.isfinite(lone))
    with pytest.raises(ValueError, match=r"states has shape \(13, 2\): must be finite, \(S, 2, 3\)"):
        observe_states(field, cars, run.states[:, :, 0], run.times)
