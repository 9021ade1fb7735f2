"""Vehicle mechanics (paper: "Minimal model for vehicle dynamics", S1, S2)."""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

from .membrane import _finite, _require

GRAVITY = 9.80665  # m/s^2

VEHICLE_PRESETS: dict[str, dict[str, float]] = {
    # The heavy car: 165 g, R_v = 5 cm, L_c = 1 cm, so C = 0.074 (paper S1).
    "paper-heavy": dict(mass=0.165, radius=0.05, com_offset=0.01, lateral_offset=0.0),
    # The light car: 45 g, R_v = 4 cm (paper Fig. prograde). The paper does not
    # give its L_c; 5 mm (C = 0.030) puts its circular orbit on the D = 17 cm
    # sheet at r = 0.2 m, where the paper started it (docs/dynamics.md).
    "paper-light": dict(mass=0.045, radius=0.04, com_offset=0.005, lateral_offset=0.0),
}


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
    """

    mass: float
    radius: float
    com_offset: float = 0.01
    lateral_offset: float = 0.0
    C: Optional[float] = None
    epsilon: Optional[float] = None

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if value is not None:
                object.__setattr__(self, f.name, _finite(f.name, value))
        _require("mass", self.mass, self.mass > 0, "must be > 0 (kg)")
        _require("radius", self.radius, self.radius > 0, "must be > 0 (m)")
        _require("com_offset", self.com_offset, self.com_offset >= 0, "must be >= 0 (m)")
        if self.C is not None:
            _require("C", self.C, 0 <= self.C <= 1, "must lie in [0, 1]")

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
    def half_life_revolutions(self) -> float:
        """Eccentricity half-life (2 log 2) / epsilon in radians of azimuth,
        expressed in revolutions (paper S2); inf for a balanced car."""
        eps = self.bias
        return math.inf if eps == 0 else 2 * math.log(2) / abs(eps) / (2 * math.pi)
