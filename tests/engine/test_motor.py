"""A motor that slows under load (Vehicle.drive_compliance; docs/dynamics.md,
"A motor that slows under load"): v = v0 - kappa s = v0 (1 - alpha s) on the
uphill slope s along the heading, kappa = (dv/dF) m g."""

import dataclasses
import math

import numpy as np
import pytest

import rubbersheet as rs
from rubbersheet.engine.dynamics import heading_rates
from rubbersheet.engine.fields import MembraneField, grid_field
from rubbersheet.engine.noise import Noise, simulate_ensemble
from rubbersheet.engine.simulate import initial_state, simulate
from rubbersheet.io.scenario import ScenarioError, parse
from rubbersheet.physics.speed import MIN_SPEED_FRACTION, loaded_speed
from rubbersheet.physics.vehicle import (GRAVITY, OUNCE_INCH, PAPER_COMPLIANCE, PAPER_HEAVY_COMPLIANCE, RPM,
                                         Vehicle, gearmotor_compliance)
from rubbersheet.sweep import parse_sweep

HEAVY = Vehicle.preset("paper-heavy")
MOTOR = Vehicle.preset("paper-heavy", drive_compliance=PAPER_HEAVY_COMPLIANCE)


def test_compliance_from_the_torque_speed_line():
    """dv/dF = k_v^2 omega_nl / tau_stall with k_v = v_top / (omega_nl V/V_rated):
    the heavy car's gearmotor (120 RPM, 20 oz-in at 4.5 V) at 0.32 m/s on 3.7 V."""
    omega, tau, ratio = 120 * RPM, 20 * OUNCE_INCH, 3.7 / 4.5
    k_v = 0.32 / (omega * ratio)                  # m: the car's speed per rad/s of the gearbox output
    assert PAPER_HEAVY_COMPLIANCE == pytest.approx(k_v**2 * omega / tau, rel=1e-14)
    assert gearmotor_compliance(0.32, omega, tau, ratio) == PAPER_HEAVY_COMPLIANCE
    # a faster drive (k_v doubled) loses four times the speed per newton
    assert gearmotor_compliance(0.64, omega, tau, ratio) == pytest.approx(4 * PAPER_HEAVY_COMPLIANCE)
    assert MOTOR.motor_droop == pytest.approx(PAPER_HEAVY_COMPLIANCE * 0.165 * GRAVITY, rel=1e-15)
    assert MOTOR.motor_load_factor(0.2) == pytest.approx(MOTOR.motor_droop / 0.2)
    assert 0.3 < MOTOR.motor_load_factor(0.2) < 1.0
    assert set(PAPER_COMPLIANCE) == {"paper-heavy", "paper-light"}
    assert HEAVY.drive_compliance == 0 and HEAVY.motor_droop == 0


@pytest.mark.parametrize("value, words", [(-0.01, "drive_compliance = -0.01 is not allowed: must lie in [0, 100]"),
                                          (math.nan, "drive_compliance = nan is not allowed: must be finite"),
                                          ("fast", "drive_compliance = 'fast' is not allowed: must be a real")])
def test_bad_compliance_is_refused_by_name(value, words):
    with pytest.raises(ValueError, match=words.replace("[", r"\[").replace("]", r"\]")):
        Vehicle.preset("paper-heavy", drive_compliance=value)


SCENARIO = """
[membrane]
preset = "paper-D13.9"

[[vehicle]]
preset = "paper-heavy"
speed = 0.2
r0 = 0.8
drive_compliance = VALUE

[run]
duration = 2.0
"""


def test_scenario_key_and_its_range():
    scenario = parse(SCENARIO.replace("VALUE", repr(PAPER_HEAVY_COMPLIANCE)))
    assert scenario.vehicles[0].vehicle == MOTOR
    for bad in ("-0.5", "nan", "1000.0"):
        with pytest.raises(ScenarioError, match=rf"vehicle\.0\.drive_compliance = {bad} is not allowed: "
                                                r"must be a number in \[0, 100\] \(m/\(s N\)"):
            parse(SCENARIO.replace("VALUE", bad))


def test_sweep_key():
    base = SCENARIO.replace("VALUE", "0.0").replace("[membrane]", "[base.membrane]") \
        .replace("[[vehicle]]", "[[base.vehicle]]").replace("[run]", "[base.run]")
    sweep = parse_sweep(base + '\n[axes]\n"vehicle.0.drive_compliance" = [0.0, 0.05]\n')
    assert [s.vehicles[0].vehicle.drive_compliance for s in (sweep.scenario(0), sweep.scenario(1))] == [0.0, 0.05]
    assert sweep.axes[0].units == "m/(s N)"


def test_no_droop_is_the_old_arithmetic_bit_for_bit():
    """droop = 0: the compiled kernels give the speed law's value and the
    rates of the equations of motion without a motor (the code before the
    option), bit for bit, on any slope."""
    rng = np.random.default_rng(5)
    for v, zx, zy, psi, turning, bias in rng.uniform(-1, 1, (200, 6)) * [0.3, 0.5, 0.5, 7, 0.1, 0.05] + \
            [0.31, 0, 0, 0, 0, 0]:
        s, c = math.sin(psi), math.cos(psi)
        assert loaded_speed(v, zx * c + zy * s, 0.0) == v
        old = (v * c, v * s, turning * GRAVITY / v * ((zx * s - zy * c) + bias * (zx * c + zy * s)))
        assert heading_rates(v, zx, zy, s, c, turning, bias, 0.0) == old


def _incline(slope):
    x = np.linspace(-1.0, 1.0, 9)
    return grid_field(x, x, slope * np.repeat(x[:, None], x.size, axis=1))


@pytest.mark.parametrize("slope", [0.05, 0.12])
def test_uniform_incline_speed_is_the_closed_form(slope):
    """Straight up and straight down a plane z = s x: no turning (epsilon 0),
    speed v0 (1 - alpha s) and v0 (1 + alpha s) in the observer's output and
    in the distance driven; the motor's floor MIN_SPEED_FRACTION v0 where
    alpha s > 1 - MIN_SPEED_FRACTION."""
    v0, duration = 0.2, 2.0
    steep = Vehicle.preset("paper-heavy", drive_compliance=1.2)         # alpha 9.7 at 0.2 m/s
    field = _incline(slope)
    for car in (MOTOR, steep):
        alpha = car.motor_load_factor(v0)
        up = max(v0 * (1 - alpha * slope), MIN_SPEED_FRACTION * v0)
        down = v0 * (1 + alpha * slope)
        for heading, speed, end in ((0.0, up, up * duration), (math.pi, down, -down * duration)):
            run = simulate(field, [car], [initial_state(0.0, 0.0, heading)], duration, sample_rate=10.0)
            np.testing.assert_allclose(run.observed[:, 0, 1], speed, rtol=1e-13)
            np.testing.assert_allclose(run.final[0, 0], end, rtol=1e-9)
            np.testing.assert_allclose(run.final[0, 1], 0.0, atol=1e-12)
    assert steep.motor_load_factor(v0) * 0.12 > 1 - MIN_SPEED_FRACTION  # the floor is reached once


def test_the_motor_acts_in_the_one_run_batch_noisy_and_api_paths():
    """On the capped sheet an eccentric orbit climbs and descends: the motor
    changes the end state in every code path, the same way (one run, the
    lock-step batch and the API agree bit for bit; the noise-free scheme
    converges to the engine at order two with the motor as without)."""
    field = MembraneField(rs.Membrane.preset("paper-D13.9"))
    starts = np.array([initial_state(r, 0.3 * k, 1.3) for k, r in enumerate(np.linspace(0.45, 0.9, 18))])
    batch = simulate(field, [MOTOR] * 18, starts, 20.0, coupled=False, sample_rate=0)
    plain = simulate(field, [HEAVY] * 18, starts, 20.0, coupled=False, sample_rate=0)
    assert np.all(np.abs(batch.final[:, :2] - plain.final[:, :2]).max(axis=1) > 1e-3)
    for i in (0, 7, 17):
        one = simulate(field, [MOTOR], starts[i:i + 1], 20.0, sample_rate=0)
        assert np.array_equal(one.final[0], batch.final[i])
    api = rs.simulate(rs.Membrane.preset("paper-D13.9"), MOTOR, initial=starts, duration=20.0, sample_rate=0,
                      atol=1e-12)   # the engine's default (the API's is rtol x 1e-3, as in scenarios)
    assert np.array_equal(api.final, batch.final)

    start, det = starts[3:4], simulate(field, [MOTOR], starts[3:4], 10.0, sample_rate=1.0, rtol=1e-11, atol=1e-14)
    errors = []
    for h in (0.04, 0.02, 0.01):
        e = simulate_ensemble(field, [MOTOR], start, 10.0, [Noise()], step=h, sample_rate=1.0, force_scheme=True)
        errors.append(np.abs(e.run.states[:, 0, :2] - det.states[:, 0, :2]).max())
    assert 1.9 < math.log(errors[0] / errors[2]) / math.log(4) < 2.1, errors


def test_adaptive_engine_converges_with_the_motor():
    """The end states of eccentric orbits with the motor converge as the
    tolerance falls: the error against rtol 1e-13 shrinks with rtol (DOP853,
    the default integrator)."""
    field = MembraneField(rs.Membrane.preset("paper-D13.9"))
    starts = np.array([initial_state(0.8, 0.0, 1.2), initial_state(0.5, 1.0, 1.9)])

    def final(rtol):
        return simulate(field, [MOTOR] * 2, starts, 30.0, sample_rate=0, rtol=rtol, atol=rtol * 1e-3,
                        coupled=False, integrator="dop853").final[:, :2]

    ref = final(1e-13)
    errors = [np.abs(final(rtol) - ref).max() for rtol in (1e-5, 1e-7, 1e-9, 1e-11)]
    assert all(a > b for a, b in zip(errors, errors[1:])) and errors[-1] < 1e-7, errors


def test_the_light_car_s_droop_follows_its_mass():
    light = Vehicle.preset("paper-light", drive_compliance=PAPER_COMPLIANCE["paper-light"])
    assert dataclasses.replace(light, mass=0.09).motor_droop == pytest.approx(2 * light.motor_droop)
    assert 0.03 < light.motor_load_factor(0.11) < 0.15
