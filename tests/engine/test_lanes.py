"""The lock-step batch (engine.lanes, the membrane's batch entry points)
against the one-run integrator (builtin.dop853_membrane_lone, dopri_membrane_lone):
identical results, bit for bit, for every field of the result, in every way
a run can go. In the slow set: the lanes compile in 1-2 minutes, and a
batch uses them only once they are compiled (engine.builtin.batch_for), so
the default set runs the batches one by one (tests/engine/test_entry_points.py)."""

import dataclasses

import numpy as np
import pytest

from rubbersheet import Membrane
from rubbersheet.engine import builtin
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.lanes import LANES, n_chunks
from rubbersheet.engine.layout import MOTOR, SENSOR
from rubbersheet.engine.simulate import STOP_REASONS, initial_state, pack_vehicles, terminal_flags
from rubbersheet.physics import speed
from rubbersheet.physics.vehicle import Vehicle

HEAVY, LIGHT = Vehicle.preset("paper-heavy"), Vehicle.preset("paper-light")
ENTRY_POINTS = {"dop853": (builtin.dop853_membrane_batch, builtin.dop853_membrane_lone),
                "dopri5": (builtin.dopri_membrane_batch, builtin.dopri_membrane_lone)}
pytestmark = pytest.mark.slow
BOTH = pytest.mark.parametrize("integrator", ["dop853", "dopri5"])


def _inputs(sheet, n, law, seed=0, apsides=True, stop_on=STOP_REASONS, vehicle=HEAVY):
    rng = np.random.default_rng(seed)
    field = MembraneField(Membrane.preset(sheet))
    lo = field.bounds[1] + 0.05 if field.bounds[1] > 0 else 0.1
    y0s = np.array([initial_state(r, phi, h) for r, phi, h in zip(
        rng.uniform(lo, field.bounds[0] - 0.1, n), rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 2 * np.pi, n))])
    bias = rng.uniform(-0.05, 0.05, n)
    vehicles = [dataclasses.replace(vehicle, epsilon=b) for b in bias]
    table = pack_vehicles(vehicles, [law.packed] * n)
    shared = (field.data, np.array([field.bounds[0], field.bounds[1], 1.0 if apsides else 0.0]),
              np.full(1, -1, np.int64), 0, speed.builtin_kind(law.kernel))
    return y0s, shared, table, terminal_flags(1, False, stop_on)


def _compare(y0s, shared, table, terminal, t_end, sample_times, rtol=1e-9, atol=1e-12, max_steps=10**6,
             first_step=0.0, integrator="dop853"):
    in_lanes, alone = ENTRY_POINTS[integrator]
    batch = in_lanes(y0s, 0.0, t_end, shared, table, sample_times, rtol, atol, terminal, max_steps, 1e-12,
                     first_step)
    statuses = []
    for i in range(len(y0s)):
        one = alone(y0s[i].copy(), 0.0, t_end, shared, table[i].copy(), sample_times, rtol, atol, terminal,
                    max_steps, 1e-12, first_step)
        m = one[9]
        for name, got, want in (
                ("samples", batch[0][i], one[0]), ("n_filled", batch[1][i], one[1]),
                ("status", batch[2][i], one[2]), ("t_final", batch[3][i], one[3]),
                ("y_final", batch[4][i], one[4]), ("ev_index", batch[5][i, :m], one[5]),
                ("ev_dir", batch[6][i, :m], one[6]), ("ev_time", batch[7][i, :m], one[7]),
                ("ev_state", batch[8][i, :m], one[8]), ("n_logged", batch[9][i], m),
                ("n_steps", batch[10][i], one[10]), ("n_rejected", batch[11][i], one[11]),
                ("n_rhs_evals", batch[12][i], one[12])):
            assert np.array_equal(got, want, equal_nan=True), f"run {i}: {name} {got} != {want}"
        assert np.all(batch[5][i, m:] == -1) and np.isnan(batch[7][i, m:]).all()
        statuses.append(int(one[2]))
    return statuses, batch


@BOTH
def test_paper_sheets_every_outcome_with_samples_and_apsides(integrator):
    """Cars that crash into the cap, escape over the frame and keep orbiting,
    on the loaded annulus (image factors: the lane-by-lane slope); a batch
    that is not a multiple of LANES, with samples in most steps."""
    y0s, shared, table, terminal = _inputs("paper-D9.6", 3 * LANES + 5, speed.constant(0.25))
    statuses, batch = _compare(y0s, shared, table, terminal, 40.0, np.linspace(0.0, 40.0, 161),
                               integrator=integrator)
    kinds = {(s, int(batch[5][i, batch[9][i] - 1]) % 3 if s == 1 else -1) for i, s in enumerate(statuses)}
    assert {(1, 0), (1, 1), (0, -1)} <= kinds  # cap, frame, still running at the end
    assert (batch[9] > 1).any()  # apsides logged


@pytest.mark.parametrize("law", [speed.tilt_controller(0.2, 2.0, 0.1, max_speed=0.3),
                                 speed.table([0.0, 0.1, 0.3], [1.2, 1.0, 0.5], 0.2)])
@BOTH
def test_speed_laws_that_read_the_tilt_on_the_disc(law, integrator):
    y0s, shared, table, terminal = _inputs("paper-flat", LANES + 3, law, seed=1, vehicle=LIGHT)
    _compare(y0s, shared, table, terminal, 30.0, np.zeros(0), integrator=integrator)


def test_a_motor_that_slows_under_load():
    """The motor's droop (the table's MOTOR column) reaches every lane: on the
    capped sheet, where lone cars climb and descend, lanes and one run agree
    bit for bit, and the end states differ from those without the motor."""
    motor = Vehicle.preset("paper-heavy", drive_compliance=0.0853)
    y0s, shared, table, terminal = _inputs("paper-D9.6", LANES + 3, speed.constant(0.2), seed=4, vehicle=motor)
    assert np.all(table[:, MOTOR] == motor.motor_droop)
    _, batch = _compare(y0s, shared, table, terminal, 20.0, np.linspace(0.0, 20.0, 41))
    plain = table.copy()
    plain[:, MOTOR] = 0.0
    _, without = _compare(y0s, shared, plain, terminal, 20.0, np.linspace(0.0, 20.0, 41))
    assert not np.array_equal(batch[4], without[4])


def test_a_car_that_senses_its_rigid_body():
    """The chassis's sensed tilt (the table's SENSOR columns, engine.dynamics.sensed_tilt)
    reaches every lane of a tilt controller on the capped sheet: lanes and one
    run agree bit for bit, and the end states differ from the sheet's own tilt."""
    from rubbersheet.physics.chassis import paper_chassis

    car = Vehicle.preset("paper-heavy", chassis=paper_chassis("paper-heavy", Membrane.preset("paper-D9.6")))
    law = speed.tilt_controller(0.2, 2.0, 0.2, max_speed=0.3)
    y0s, shared, table, terminal = _inputs("paper-D9.6", LANES + 3, law, seed=5, vehicle=car)
    assert np.all(table[:, SENSOR] == 1.0)
    _, batch = _compare(y0s, shared, table, terminal, 20.0, np.linspace(0.0, 20.0, 41))
    plain = table.copy()
    plain[:, SENSOR] = 0.0
    _, without = _compare(y0s, shared, plain, terminal, 20.0, np.linspace(0.0, 20.0, 41))
    assert not np.array_equal(batch[4], without[4])


@BOTH
def test_no_events_loose_tolerance_given_first_step_and_max_steps(integrator):
    y0s, shared, table, terminal = _inputs("paper-flat", 2 * LANES, speed.constant(0.2), seed=2,
                                           apsides=False, stop_on=())
    _compare(y0s, shared, table, terminal[:0], 60.0, np.array([0.0, 10.0, 60.0]), rtol=1e-6, atol=1e-9,
             first_step=0.01, integrator=integrator)
    statuses, _ = _compare(y0s, shared, table, terminal, 60.0, np.zeros(0), max_steps=40, integrator=integrator)
    assert set(statuses) == {-1}


@BOTH
def test_runs_that_fail_or_take_no_time_and_tiny_batches(integrator):
    y0s, shared, table, terminal = _inputs("paper-flat", 5, speed.constant(0.2), seed=3)
    y0s[1, 0] = np.nan  # not finite at the start
    y0s[3, 2] = 3e6  # a heading beyond sincos's reduction
    statuses, _ = _compare(y0s, shared, table, terminal, 20.0, np.linspace(0, 20, 5), integrator=integrator)
    assert statuses[1] == -2 and statuses[3] in (0, 1)
    _compare(y0s[:1], shared, table[:1], terminal, 0.0, np.zeros(1), integrator=integrator)  # t_end = t0
    empty = ENTRY_POINTS[integrator][0](y0s[:0], 0.0, 1.0, shared, table[:0], np.zeros(0), 1e-9, 1e-12, terminal,
                                        100, 1e-12, 0.0)
    assert empty[4].shape == (0, 3) and empty[2].size == 0


def test_shares_of_a_batch():
    assert n_chunks(0) == 1 and n_chunks(LANES - 1) == 1
    assert n_chunks(1000) == 8 and n_chunks(100_000) == 100_000 // 128
    assert all(n_chunks(m) * LANES <= max(m, LANES) for m in range(1, 3000, 37))


@BOTH
def test_lone_vehicles_only(integrator):
    y0s, shared, table, terminal = _inputs("paper-flat", 2, speed.constant(0.2))
    with pytest.raises(ValueError, match="lone vehicles"):
        ENTRY_POINTS[integrator][0](np.zeros((1, 6)), 0.0, 1.0, shared, np.zeros((1, 2 * table.shape[1])),
                                    np.zeros(0), 1e-9, 1e-12, terminal_flags(2, True, ()), 100, 1e-12, 0.0)


def test_parameter_table_of_repeated_and_mixed_vehicles_and_laws():
    """pack_vehicles and common_speed_kernel build one row per distinct pair
    and repeat it: the table is the row-by-row one, in order."""
    from rubbersheet.engine.simulate import common_speed_kernel
    from rubbersheet.engine.layout import BIAS, MASS, NP, RADIUS, SPEED, TURNING
    tilt, still = speed.tilt_controller(0.2, 1.5, 0.1), speed.constant(0.3)
    vehicles = [HEAVY, LIGHT, HEAVY, dataclasses.replace(HEAVY, epsilon=0.02), LIGHT]
    laws = [tilt, still, still, tilt, speed.constant(0.3)]
    kernel, params = common_speed_kernel(laws)
    assert kernel is speed.tilt_controlled_speed
    table = pack_vehicles(vehicles, params)
    for row, vehicle, law in zip(table, vehicles, laws):
        want = law.packed.copy()
        if law.kernel is speed.constant_speed:
            want[1], want[2] = 0.0, 1.0  # gain 0
        assert list(row[[MASS, RADIUS, TURNING, BIAS]]) == [vehicle.mass, vehicle.radius, vehicle.turning,
                                                             vehicle.bias]
        assert np.array_equal(row[SPEED:MOTOR], want) and row[MOTOR] == vehicle.motor_droop
    assert pack_vehicles([], []).shape == (0, NP)
