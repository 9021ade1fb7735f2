"""Vehicle mechanics (paper: "Minimal model for vehicle dynamics", S1, S2)."""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

from .membrane import _finite, _require

GRAVITY = 9.80665  # m/s^2
RPM = 2 * math.pi / 60  # rad/s per revolution per minute
OUNCE_INCH = 0.0070615518  # N m per ounce-force inch

# The cars' drives (docs/dynamics.md, "A motor that slows under load").
# Heavy car (paper, Materials and Methods): a Pololu 120:1 mini plastic
# gearmotor (4.5 V, 120 RPM, 80 mA) drives both rear wheels through a
# differential, from a 3.7 V lithium polymer battery; top speed 0.32 m/s.
# Pololu's table for this gearmotor (low-power motor, at 4.5 V): 120 RPM
# without load, stall torque 20 oz-in (800 mA).
PAPER_HEAVY_RATED_VOLTAGE = 4.5           # V: the gearmotor's table
PAPER_HEAVY_NO_LOAD = 120 * RPM           # rad/s, gearbox output, 4.5 V
PAPER_HEAVY_STALL = 20 * OUNCE_INCH       # N m, gearbox output, 4.5 V
PAPER_HEAVY_BATTERY = 3.7                 # V: the battery (paper), the supply at the top speed
PAPER_TOP_SPEED = 0.32                    # m/s: the heavy car's top speed (paper), on the battery
# Light car (paper, Materials and Methods): a Pololu micro metal gearmotor,
# "6 V, low-power, 0.36 A" (the LP 6V motor; the gear ratio is not given),
# behind a 5 V regulator. Pololu's datasheet, LP 6V at 6 V, 100:1: 130 RPM
# without load, stall torque 7.4 kg mm; the product of the two, which is what
# the compliance needs, is 0.92-1.34 W over the ratios 30:1-298:1 (1.0 W at 100:1).
PAPER_LIGHT_RATED_VOLTAGE = 6.0           # V
PAPER_LIGHT_NO_LOAD = 130 * RPM           # rad/s, gearbox output, 6 V (100:1)
PAPER_LIGHT_STALL = 7.4e-3 * GRAVITY    # N m: 7.4 kg mm, 6 V (100:1)
PAPER_LIGHT_SUPPLY = 5.0                  # V: the regulator
PAPER_LIGHT_SPEED = 0.11                  # m/s: the light car's speed (paper), taken as its top speed at 5 V

VEHICLE_PRESETS: dict[str, dict[str, float]] = {
    # The heavy car: 165 g, R_v = 5 cm, L_c = 1 cm, so C = 0.074 (paper S1).
    "paper-heavy": dict(mass=0.165, radius=0.05, com_offset=0.01, lateral_offset=0.0),
    # The light car: 45 g, R_v = 4 cm (paper Fig. prograde). The paper does not
    # give its L_c; 5 mm (C = 0.030) puts its circular orbit on the D = 17 cm
    # sheet at r = 0.2 m, where the paper started it (docs/dynamics.md).
    "paper-light": dict(mass=0.045, radius=0.04, com_offset=0.005, lateral_offset=0.0),
}


def gearmotor_compliance(top_speed: float, no_load_speed: float, stall_torque: float,
                         voltage_ratio: float = 1.0) -> float:
    """dv/dF (m/(s N)): the speed a car loses per newton of traction.

    A brushed DC gearmotor's speed falls linearly with its torque, from the
    no-load speed ``no_load_speed`` (rad/s) to zero at the stall torque
    ``stall_torque`` (N m), both given at the motor's rated voltage:
    ``omega = (V - R I) / k``, ``tau = k I``, so the line's slope
    ``omega_nl / tau_stall = R / k^2`` is the same at every voltage, which
    only shifts the line. The drive (gear ratio, wheel radius, the
    differential that shares the torque between the wheels) turns the
    output's omega into the car's speed ``v = k_v omega`` and its torque into
    the traction ``F = tau / k_v``, with ``k_v = top_speed / (voltage_ratio
    omega_nl)`` for a car whose top speed (no load) is ``top_speed`` (m/s) at
    ``voltage_ratio`` times the rated voltage. Then
    ``dv/dF = k_v^2 omega_nl / tau_stall = top_speed^2 / (voltage_ratio^2
    omega_nl tau_stall)``, whatever the gear ratio and wheels.
    """
    return top_speed**2 / (voltage_ratio**2 * no_load_speed * stall_torque)


PAPER_HEAVY_COMPLIANCE = gearmotor_compliance(PAPER_TOP_SPEED, PAPER_HEAVY_NO_LOAD, PAPER_HEAVY_STALL,
                                              PAPER_HEAVY_BATTERY / PAPER_HEAVY_RATED_VOLTAGE)
PAPER_LIGHT_COMPLIANCE = gearmotor_compliance(PAPER_LIGHT_SPEED, PAPER_LIGHT_NO_LOAD, PAPER_LIGHT_STALL,
                                              PAPER_LIGHT_SUPPLY / PAPER_LIGHT_RATED_VOLTAGE)
#: dv/dF (m/(s N)) of each vehicle preset's drive, from the hardware above
#: (Vehicle.drive_compliance; docs/dynamics.md). Not part of the presets:
#: the default car's motor holds its speed.
PAPER_COMPLIANCE = {"paper-heavy": PAPER_HEAVY_COMPLIANCE, "paper-light": PAPER_LIGHT_COMPLIANCE}


def turning_constant(com_offset: float, radius: float) -> float:
    """C = L_c^2 / (L_c^2 + R_v^2 / 2) (paper S1): k = C g |grad z|."""
    return com_offset**2 / (com_offset**2 + radius**2 / 2)


def imbalance(com_offset: float, lateral_offset: float, radius: float) -> float:
    """epsilon = L_c dB / (R_v^2/2 + L_c^2 + dB^2) (paper S1, S2).

    Positive when the centre of mass is biased to the left wheel: then a
    counter-clockwise orbit circularises, a clockwise one grows eccentric.
    """
    return com_offset * lateral_offset / (radius**2 / 2 + com_offset**2 + lateral_offset**2)


@dataclasses.dataclass(frozen=True)
class Vehicle:
    """A differential-drive car that turns in response to the local slope.

    Parameters
    ----------
    mass : float
        m (kg): loads the sheet.
    radius : float
        R_v (m): the rim whose mean height is the vehicle's height.
    com_offset : float
        L_c (m), distance of the centre of mass ahead of the wheel axle.
    lateral_offset : float
        Delta B (m), sideways offset of the centre of mass (left positive).
    C, epsilon : float, optional
        Measured values that override the ones derived from the geometry
        (paper: C = 0.073 +- 0.001 measured, 0.074 derived).
    drive_compliance : float
        dv/dF (m/(s N), >= 0): the speed the motor loses per newton of
        traction (:func:`gearmotor_compliance`). On a slope ``s`` uphill along
        its heading the car drives at ``v - kappa s``, ``kappa =
        drive_compliance m g`` (:attr:`motor_droop`). 0 (the default): a
        motor that holds the speed its law sets (docs/dynamics.md, "A motor
        that slows under load").
    chassis : physics.chassis.Chassis, optional
        The car's rigid body on three contacts (:func:`rubbersheet.physics.chassis.paper_chassis`).
        Given, the tilt the car senses (its speed law's, an IMU's) and
        reports is its body's: the sheet's slope along and across the heading
        amplified by the tipping gains, plus the level pitch of its three
        contacts (``Chassis.sensor_gains``). The turning law keeps the
        sheet's slope (docs/dynamics.md, "A rigid car on three contacts").
        None (the default): the tilt of the sheet under its centre.
    """

    mass: float
    radius: float
    com_offset: float = 0.01
    lateral_offset: float = 0.0
    C: Optional[float] = None
    epsilon: Optional[float] = None
    drive_compliance: float = 0.0
    chassis: Optional[object] = None

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is not None and f.name != "chassis":
                object.__setattr__(self, f.name, _finite(f.name, value))
        _require("mass", self.mass, self.mass > 0, "must be > 0 (kg)")
        _require("radius", self.radius, self.radius > 0, "must be > 0 (m)")
        _require("com_offset", self.com_offset, self.com_offset >= 0, "must be >= 0 (m)")
        if self.C is not None:
            _require("C", self.C, 0 <= self.C <= 1, "must lie in [0, 1]")
        _require("drive_compliance", self.drive_compliance, 0 <= self.drive_compliance <= 100,
                 "must lie in [0, 100] (m/(s N))")
        if self.chassis is not None:  # a physics.chassis.Chassis (that module builds on this one)
            _require("chassis", self.chassis, callable(getattr(self.chassis, "sensor_gains", None)),
                     "a physics.chassis.Chassis or None")
            self.chassis.sensor_gains(self)  # refuses a car that cannot stand

    @classmethod
    def preset(cls, name: str, **overrides) -> "Vehicle":
        """``paper-heavy`` or ``paper-light``, with any field overridden."""
        if name not in VEHICLE_PRESETS:
            raise ValueError(f"preset = {name!r} is not allowed: choose one of "
                             f"{', '.join(VEHICLE_PRESETS)}")
        return cls(**{**VEHICLE_PRESETS[name], **overrides})

    @property
    def turning(self) -> float:
        """C, measured if given, else from the geometry."""
        return self.C if self.C is not None else turning_constant(self.com_offset, self.radius)

    @property
    def bias(self) -> float:
        """epsilon, measured if given, else from the geometry."""
        if self.epsilon is not None:
            return self.epsilon
        return imbalance(self.com_offset, self.lateral_offset, self.radius)

    @property
    def motor_droop(self) -> float:
        """kappa = drive_compliance m g (m/s): the speed lost per unit uphill
        slope along the heading, ``v = v_law - kappa s``."""
        return self.drive_compliance * self.mass * GRAVITY

    @property
    def sensor(self) -> tuple:
        """``(flag, pitch amplification, roll amplification, level slope)``,
        what the engine's sensed tilt reads (engine.layout): flag 0 without
        a chassis (the sheet's own tilt)."""
        if self.chassis is None:
            return 0.0, 1.0, 1.0, 0.0
        roll_gain, pitch_gain, level = self.chassis.sensor_gains(self)
        return 1.0, 1.0 / (1.0 - pitch_gain), 1.0 / (1.0 - roll_gain), level

    def motor_load_factor(self, speed: float) -> float:
        """alpha = kappa / v (dimensionless): ``v (1 - alpha s)`` at the law's
        speed ``speed`` (m/s)."""
        return self.motor_droop / speed

    @property
    def half_life_revolutions(self) -> float:
        """Eccentricity half-life (2 log 2) / epsilon in radians of azimuth,
        expressed in revolutions (paper S2); inf for a balanced car."""
        eps = self.bias
        return math.inf if eps == 0 else 2 * math.log(2) / abs(eps) / (2 * math.pi)
