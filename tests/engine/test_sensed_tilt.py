"""The tilt a car senses and reports (engine.dynamics.sensed_tilt): the sheet's
without a chassis, its rigid body's with one (physics.chassis), in the
engine's one-run code, its observers and its speed laws."""

import math

import numpy as np
import pytest

import rubbersheet as rs
from rubbersheet.physics import chassis as ch
from rubbersheet.physics import speed

SHEET = rs.Membrane.preset("paper-D13.9")
PLAIN = rs.Vehicle.preset("paper-heavy")
RIGID = rs.Vehicle.preset("paper-heavy", chassis=ch.paper_chassis("paper-heavy", SHEET))


def _run(car, law=0.2, duration=6.0):
    return rs.simulate(SHEET, car, r0=0.586, heading0_deg=80.0, duration=duration, speed=law, sample_rate=5.0)


def test_the_chassis_changes_what_the_car_reads_not_where_it_goes():
    plain, rigid = _run(PLAIN), _run(RIGID)
    # the turning law keeps the sheet's slope: a constant-speed path is the same, bit for bit
    np.testing.assert_array_equal(rigid.states, plain.states)
    x, y, psi = (rigid.states[:, 0, k] for k in range(3))
    # the reported tilt is the body's: the sheet's slope along and across the heading,
    # amplified by the tipping gains, with the level pitch (Chassis.sensor_gains)
    slope = SHEET.vehicle_tilt_gradients(np.c_[x[:1], y[:1]], PLAIN.mass, PLAIN.radius)[0]
    roll_gain, pitch_gain, level = RIGID.chassis.sensor_gains(RIGID)
    c, s = math.cos(psi[0]), math.sin(psi[0])
    along, across = slope @ [c, s], slope @ [-s, c]
    want = math.atan(math.hypot((along + level) / (1 - pitch_gain), across / (1 - roll_gain)))
    assert rigid.observed[0, 0, 2] == pytest.approx(want, rel=1e-12)
    assert plain.observed[0, 0, 2] == pytest.approx(math.atan(np.hypot(*slope)), rel=1e-12)
    # and it is the exact pose's (physics.chassis.body_pose) to 0.25 deg on this orbit:
    # the sensed tilt takes the slope at the car's centre, the pose the plane through its contacts
    exact, _, _ = ch.poses_along(SHEET, RIGID, RIGID.chassis, x, y, psi)
    assert np.max(np.abs(rigid.observed[:, 0, 2] - exact)) < math.radians(0.25)
    assert np.all(rigid.observed[:, 0, 2] > plain.observed[:, 0, 2] + math.radians(7))   # the level pitch


def test_a_tilt_controller_reads_the_bodys_tilt():
    law = speed.tilt_controller(0.15, 4.0, math.radians(15.0))
    plain, rigid = _run(PLAIN, law, 2.0), _run(RIGID, law, 2.0)
    # far below gamma0 the sheet's 5.4 deg slows the car to its least speed (5 % of v0);
    # the body's 14 deg nearly does not
    assert plain.observed[0, 0, 1] == pytest.approx(0.05 * 0.15)
    assert rigid.observed[0, 0, 1] == pytest.approx(law(0.0, rigid.observed[0, 0, 2]), rel=1e-12)
    assert rigid.observed[0, 0, 1] > 0.12
    assert not np.array_equal(rigid.states, plain.states)
