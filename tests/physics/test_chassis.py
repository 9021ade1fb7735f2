"""The rigid car on three contacts (rubbersheet.physics.chassis): its pose against
the finite elements, its tipping gains and static pitch against closed forms,
statics, and bad input."""

import math

import numpy as np
import pytest

from rubbersheet import Membrane
from rubbersheet.physics import chassis as ch
from rubbersheet.physics.fem import solve
from rubbersheet.physics.vehicle import GRAVITY, Vehicle

HEAVY = Vehicle.preset("paper-heavy")


def fem_pose(membrane, vehicle, chassis, foot, heading, mesh_size=0.025, rim_size=0.001):
    """The pose by another road: the FEM's rim means (P2) under the contacts'
    loads, and a fixed-point iteration of ``loads -> heights -> plane -> loads``
    with statics and the plane written out here (least squares, moments)."""
    c, s = math.cos(heading), math.sin(heading)
    ahead, left = np.array([c, s]), np.array([-s, c])
    axle = np.asarray(foot) - vehicle.com_offset * ahead
    contacts = np.array([axle + chassis.track / 2 * left, axle - chassis.track / 2 * left,
                         axle + chassis.wheelbase * ahead])
    radii = [chassis.wheel_contact, chassis.wheel_contact, chassis.caster_contact]
    weight = vehicle.mass * GRAVITY

    def heights(loads):
        return solve(membrane, contacts, np.asarray(loads) / GRAVITY, radii, mesh_size=mesh_size,
                     rim_size=rim_size).vehicle_heights

    # the FEM is linear in the loads: four solves give every load's heights
    base = np.full(3, weight / 3)
    z_base = heights(base)
    columns = np.column_stack([heights(base + weight * np.eye(3)[j]) - z_base for j in range(3)]) / weight

    def loads_holding(com):
        # force and moment balance about the centre of mass's foot
        rows = np.vstack([np.ones(3), (contacts - com).T])
        return np.linalg.solve(rows, [weight, 0.0, 0.0])

    gradient = np.zeros(2)
    for _ in range(200):
        loads = loads_holding(np.asarray(foot) - chassis.com_height * gradient)
        z = z_base + columns @ (loads - base)
        plane, *_ = np.linalg.lstsq(np.column_stack([np.ones(3), contacts]), z, rcond=None)
        if np.max(np.abs(plane[1:] - gradient)) < 1e-14:
            break
        gradient = plane[1:]
    return gradient, loads


@pytest.mark.parametrize("preset, foot, heading_deg", [
    ("paper-D13.9", (0.6, 0.0), 90.0),      # on the heavy car's circular orbit
    ("paper-D9.6", (-0.2, 0.3), 200.0),     # near the cap, heading obliquely inward
])
def test_the_body_pose_agrees_with_the_fem(preset, foot, heading_deg):
    membrane = Membrane.preset(preset)
    chassis = ch.paper_chassis("paper-heavy", membrane)
    pose = ch.body_pose(membrane, HEAVY, chassis, foot, math.radians(heading_deg))
    gradient, loads = fem_pose(membrane, HEAVY, chassis, foot, math.radians(heading_deg))
    # the bound: the body's plane to 1e-3 rad. The FEM's heights are 2e-5 m
    # off under the 5 mm caster at this mesh, which the tipping loop amplifies (up to
    # 2.8 times): 7.5e-4 rad on the circular orbit; finer meshes converge (below)
    assert np.max(np.abs(np.arctan(pose.gradient) - np.arctan(gradient))) < 1e-3
    assert abs(pose.tilt - math.atan(np.hypot(*gradient))) < 1e-3
    np.testing.assert_allclose(pose.loads, loads, atol=2e-3 * HEAVY.mass * GRAVITY)


@pytest.mark.slow
def test_the_fem_pose_converges_to_the_closed_form():
    membrane = Membrane.preset("paper-D13.9")
    chassis = ch.paper_chassis("paper-heavy", membrane)
    pose = ch.body_pose(membrane, HEAVY, chassis, (0.6, 0.0), math.pi / 2)
    errors = [np.max(np.abs(np.arctan(pose.gradient) - np.arctan(fem_pose(
        membrane, HEAVY, chassis, (0.6, 0.0), math.pi / 2, mesh_size, 0.001)[0])))
        for mesh_size in (0.025, 0.0125)]
    assert errors[1] < 3e-4 and errors[1] < errors[0] / 3   # 7.5e-4 -> 1.7e-4 rad


def test_the_pose_balances_the_car():
    membrane = Membrane.preset("paper-D13.9")
    chassis = ch.paper_chassis("paper-heavy", membrane)
    pose = ch.body_pose(membrane, HEAVY, chassis, (0.45, 0.1), 1.2)
    weight = HEAVY.mass * GRAVITY
    assert pose.loads.sum() == pytest.approx(weight, rel=1e-12)
    # the loads' moment sits under the centre of mass, shifted downhill by h grad
    com = np.array([0.45, 0.1]) - chassis.com_height * pose.gradient
    np.testing.assert_allclose(pose.loads @ pose.contacts / weight, com, atol=1e-12)
    # the plane passes through the three contact heights
    plane = np.column_stack([np.ones(3), pose.contacts])
    fit = np.linalg.solve(plane, pose.heights)
    np.testing.assert_allclose(fit[1:], pose.gradient, atol=1e-12)
    assert pose.heights == pytest.approx(ch.contact_heights(membrane, pose.contacts, pose.loads, chassis))
    # pitch and roll are the gradient's components along and across the heading
    assert math.tan(pose.pitch) ** 2 + math.tan(pose.roll) ** 2 == pytest.approx(math.tan(pose.tilt) ** 2)


def _weightless_sheet(tension):
    """A flat sheet whose self-weight does not curve it (lam huge), of tension T (N/m)."""
    lam = 1e7
    return Membrane(radius=1.2, lam=lam, areal_density=tension / (GRAVITY * lam))


def test_tipping_gains_and_static_pitch_follow_the_closed_forms():
    # docs/dynamics.md, "A rigid car on three contacts": point-like patches on an
    # unbounded sheet; the frame's images change them by under 1 %
    tension = 8.7
    membrane = _weightless_sheet(tension)
    chassis = ch.Chassis(track=0.06, wheelbase=0.055, com_height=0.02, wheel_contact=0.015,
                         caster_contact=0.005, tension=ch.membrane_tension(membrane))
    pose = ch.body_pose(membrane, HEAVY, chassis, (0.0, 0.0), 0.3)
    weight = HEAVY.mass * GRAVITY
    lw, lf, h = chassis.track, chassis.wheelbase, chassis.com_height
    aw, ac = chassis.wheel_contact, chassis.caster_contact
    diagonal = math.hypot(lf, lw / 2)
    roll_gain = weight * h * math.log(lw / aw) / (math.pi * tension * lw**2)
    pitch_gain = weight * h * math.log(diagonal**2 / (ac * math.sqrt(aw * lw))) / (2 * math.pi * tension * lf**2)
    np.testing.assert_allclose(pose.tipping_gains, [roll_gain, pitch_gain], rtol=1e-2)
    caster = weight * HEAVY.com_offset / lf
    wheel = (weight - caster) / 2
    level_pitch = (caster * math.log(ac / diagonal) + wheel * math.log(diagonal**2 / (aw * lw))) / (
        2 * math.pi * tension * lf)
    assert math.tan(pose.pitch) == pytest.approx(level_pitch / (1 - pitch_gain), rel=1e-2)
    # the engine's sensed tilt takes the same closed forms
    np.testing.assert_allclose(chassis.sensor_gains(HEAVY), [roll_gain, pitch_gain, level_pitch], rtol=1e-9)
    assert abs(pose.roll) < 1e-12                  # the car is symmetric about its centre line
    assert pose.pitch > 0                          # the lightly loaded caster rides high: nose up


def test_the_body_rolls_more_than_the_sheet_by_the_roll_gain():
    membrane = Membrane.preset("paper-D13.9")
    chassis = ch.paper_chassis("paper-heavy", membrane)
    foot = (0.6, 0.0)
    pose = ch.body_pose(membrane, HEAVY, chassis, foot, math.pi / 2)
    sheet = membrane.vehicle_tilt_gradients([foot], HEAVY.mass, HEAVY.radius)[0]
    # heading +y, the sheet falls towards the cap (-x), on the car's left
    assert pose.roll < 0
    assert -math.tan(pose.roll) == pytest.approx(np.hypot(*sheet) / (1 - pose.tipping_gains[0]), rel=0.03)


def test_a_car_that_cannot_stand_is_refused():
    membrane = Membrane.preset("paper-D13.9")
    tension = ch.membrane_tension(membrane)
    tall = ch.Chassis(track=0.06, wheelbase=0.055, com_height=0.06, wheel_contact=0.015, caster_contact=0.005,
                      tension=tension)
    with pytest.raises(ValueError, match=r"com_height = 0\.06 .*tips over"):
        ch.body_pose(membrane, HEAVY, tall, (0.6, 0.0), 0.0)
    with pytest.raises(ValueError, match=r"com_height = 0\.06 .*tips over"):
        Vehicle.preset("paper-heavy", chassis=tall)
    with pytest.raises(ValueError, match="chassis"):
        Vehicle.preset("paper-heavy", chassis="paper")
    with pytest.raises(ValueError, match=r"chassis.tension = .* derive the chassis"):
        ch.body_pose(Membrane.preset("paper-D13.9", lam=3.0), HEAVY, ch.paper_chassis("paper-heavy", membrane),
                     (0.6, 0.0), 0.0)
    chassis = ch.paper_chassis("paper-heavy", membrane)
    with pytest.raises(ValueError, match=r"position = .*a contact would pull"):
        ch.body_pose(membrane, HEAVY, chassis, (0.8, 0.0), 0.0)   # straight uphill: the caster lifts
    with pytest.raises(ValueError, match="wheel_contact"):
        ch.Chassis(track=0.02, wheelbase=0.05, com_height=0.02, wheel_contact=0.015, caster_contact=0.005,
                   tension=tension)
    with pytest.raises(ValueError, match="com_height"):
        ch.Chassis(track=0.06, wheelbase=0.05, com_height=-0.01, wheel_contact=0.015, caster_contact=0.005,
                   tension=tension)
    with pytest.raises(ValueError, match="com_offset"):
        ch.paper_chassis("paper-heavy", membrane).sensor_gains(Vehicle.preset("paper-heavy", com_offset=0.0))


def test_the_contact_patch_is_where_the_sheet_leaves_the_wheel():
    load, wheel, tension = 0.8, 0.02, 8.7
    a = ch.contact_radius(load, wheel, tension)
    # the sheet's slope F / (2 pi T a) equals the wheel's a / R_w there
    assert load / (2 * math.pi * tension * a) == pytest.approx(a / wheel)
    assert ch.contact_radius(100.0, wheel, tension) == wheel   # at most the wheel itself


def test_poses_along_a_path_are_the_poses_with_nan_where_the_car_tips():
    import rubbersheet as rs

    assert rs.Chassis is ch.Chassis and rs.body_pose is ch.body_pose
    membrane = Membrane.preset("paper-D13.9")
    chassis = ch.paper_chassis("paper-heavy", membrane)
    x, y, heading = np.array([0.6, 0.8, 0.5]), np.array([0.0, 0.0, 0.2]), np.array([math.pi / 2, 0.0, 2.0])
    other = (np.array([0.3, 0.3, 0.3]), np.array([-0.4, -0.4, -0.4]), 0.165, 0.05)
    tilt, pitch, roll = ch.poses_along(membrane, HEAVY, chassis, x, y, heading, [other])
    for k in (0, 2):
        pose = ch.body_pose(membrane, HEAVY, chassis, (x[k], y[k]), heading[k], [((0.3, -0.4), 0.165, 0.05)])
        assert (tilt[k], pitch[k], roll[k]) == (pose.tilt, pose.pitch, pose.roll)
    assert np.isnan([tilt[1], pitch[1], roll[1]]).all()   # straight uphill at 0.8 m: the caster lifts


def test_the_rigid_imu_model_reads_the_bodys_tilt():
    from rubbersheet import validation

    imu = validation.model("rigid-imu")
    two_cars = ('[membrane]\npreset = "paper-flat"\n\n[[vehicle]]\npreset = "paper-heavy"\n\n'
                '[vehicle.controller]\nkind = "tilt"\n\n[[vehicle]]\npreset = "paper-heavy"\n')
    controlled, passive = imu.scenario_text(two_cars).split("[[vehicle]]")[1:]
    assert 'chassis = "paper"' in controlled and "chassis" not in passive   # only a tilt controller reads it
    row, = validation.validate(imu, ["typical-tilt"])["claims"]
    default, = validation.validate(validation.model("default"), ["typical-tilt"])["claims"]
    membrane = Membrane.preset("paper-D13.9")
    r_c = float(default["model_text"].split("r_c = ")[1].split(" m")[0])
    pose = ch.body_pose(membrane, HEAVY, ch.paper_chassis("paper-heavy", membrane), (r_c, 0.0), math.pi / 2)
    assert row["model"] == pytest.approx(math.degrees(pose.tilt), abs=0.2)
    assert row["model"] > default["model"] + 5   # the level pitch, about 10 deg, comes on top


def test_the_example_gives_the_tilts_docs_dynamics_shows():
    from examples import rigid_car_tilt as ex

    r_c = ex.circular_radius(Membrane.preset("paper-D13.9"), HEAVY)
    _, sheet, tilt, pitch, roll, tipped = ex.orbit_row("paper-D13.9", r_c, "circular orbit")
    assert (round(r_c, 3), round(sheet, 1), round(tilt, 1), round(pitch, 1), round(roll, 1), tipped) == (
        0.586, 5.4, 14.2, 10.6, 9.6, 0)
