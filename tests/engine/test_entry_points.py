"""Every compiled entry point of engine.builtin (``ENTRY_POINTS``) runs here.

The batches give each run what the one-run entry point gives it alone, bit
for bit (states, observations, outcome, end, apsides), on the membrane and on
a grid, with both integrators; the one-run DOPRI5 and DOP853 agree on a grid
to their tolerance. The membrane's DOP853 pair is also in the default run
(test_dynamics.py, test_lanes.py); the rest compile only here, so these are
in the slow set (``pytest -m slow``).
"""

import math

import numpy as np
import pytest

from rubbersheet.engine import builtin
from rubbersheet.engine.fields import grid_field, membrane_slope
from rubbersheet.engine.simulate import initial_state, simulate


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


@pytest.mark.slow
@pytest.mark.parametrize("integrator, kind", [("dopri5", "membrane"), ("dopri5", "grid"), ("dop853", "grid")])
def test_a_batch_gives_each_run_what_it_gives_alone(integrator, kind, annulus_field, grid, heavy, called):
    """``*_batch`` (independent runs) against the one-run entry point (a lone car)."""
    field, starts = (annulus_field, ORBITS + [INTO_THE_CAP]) if kind == "membrane" else (grid, ORBITS)
    system, batch_entry = builtin.ENTRY_POINTS[integrator, field.slope]
    kw = dict(sample_rate=2.0, rtol=1e-8 if integrator == "dopri5" else 1e-9, integrator=integrator)
    batch = simulate(field, [heavy] * len(starts), starts, 20.0, coupled=False, **kw)
    assert set(called) == {batch_entry.__name__, "observe_samples"}
    called.clear()
    assert "running" in batch.outcome and "frame" in batch.outcome, batch.outcome
    assert kind == "grid" or batch.outcome[-1] == "cap"
    for i, start in enumerate(starts):
        lone = simulate(field, [heavy], [start], 20.0, **kw)
        np.testing.assert_array_equal(batch.states[:, i], lone.states[:, 0])
        np.testing.assert_array_equal(batch.observed[:, i], lone.observed[:, 0])
        assert batch.outcome[i] == lone.outcome[0]
        assert batch.t_end[i] == lone.t_end[0]
        np.testing.assert_array_equal(batch.apsides[i], lone.apsides[0])
    assert set(called) == {system.__name__, "observe_samples"}
    assert sum(len(a) for a in batch.apsides) >= 2  # apsides were logged, and compared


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
    """The entry points are the eight this file and the default run cover (a
    new one needs its test here)."""
    names = {f.__name__ for pair in builtin.ENTRY_POINTS.values() for f in pair}
    assert names == {"dopri_membrane", "dopri_membrane_batch", "dopri_grid", "dopri_grid_batch",
                     "dop853_membrane", "dop853_membrane_batch", "dop853_grid", "dop853_grid_batch"}
    assert builtin.ENTRY_POINTS["dopri5", membrane_slope] == (builtin.dopri_membrane, builtin.dopri_membrane_batch)
