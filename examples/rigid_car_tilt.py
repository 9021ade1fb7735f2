"""The tilt a rigid car on three contacts reads, along the model's own paths.

The engine's car tilts with the sheet under its centre. The paper's car is a
rigid body on two wheels and a caster (physics.chassis): its body pitches
nose up on its own dent and rolls more than the sheet, because the soft
support lets the raised centre of mass lean. This example drives the
default model and reads the body's pose at every sample, for the paper's
"typical local slope of 10 degrees" (S1) and the controller's gamma0 of
15 degrees (Fig. 8). The path itself is the default model's (the body's
pose does not feed back into the turning law here): docs/dynamics.md, "A
rigid car on three contacts".

Run:  python examples/rigid_car_tilt.py   (about a minute once compiled)
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

import rubbersheet as rs
from rubbersheet.io.presets import load_preset
from rubbersheet.physics import chassis as ch
from rubbersheet.spacetime.turning import TurningLaw

SPEED = 0.2  # m/s, the heavy car's speed in the orbit presets


def circular_radius(membrane, car, speed=SPEED):
    """r_c (m): k(r_c) r_c = v^2 (paper, "mapping to a spacetime")."""
    law = TurningLaw.membrane(membrane, car)
    return brentq(lambda r: float(law(r)) * r - speed**2, law.r_min * 1.01, law.r_max * 0.99)


def degrees(values):
    return np.degrees(np.nanmedian(np.abs(values)))


def orbit_row(sheet, r0, label, duration=30.0):
    membrane = rs.Membrane.preset(sheet)
    car = rs.Vehicle.preset("paper-heavy")
    run = rs.simulate(membrane, car, r0=r0, heading0_deg=90.0, duration=duration, sample_rate=10.0)
    x, y, psi = (run.states[:, 0, k] for k in range(3))   # states: (time, vehicle, x/y/heading)
    tilt, pitch, roll = ch.poses_along(membrane, car, ch.paper_chassis("paper-heavy", membrane), x, y, psi)
    return (label, degrees(run.observed[:, 0, 2]), degrees(tilt), degrees(pitch), degrees(roll),
            int(np.isnan(tilt).sum()))


def controller_row(preset="controller-A4"):
    scenario = load_preset(preset)
    run = rs.simulate(scenario)
    membrane = scenario.membrane
    controlled, passive = (setup.vehicle for setup in scenario.vehicles)
    states = run.states
    keep = np.all(np.isfinite(states[:, :, 0]), axis=1)   # the samples before the contact
    x, y, psi = (states[keep, 0, k] for k in range(3))
    others = [(states[keep, 1, 0], states[keep, 1, 1], passive.mass, passive.radius)]
    tilt, pitch, roll = ch.poses_along(membrane, controlled, ch.paper_chassis("paper-heavy", membrane),
                                       x, y, psi, others)
    return (f"{preset}, the controlled car (180 g)", degrees(run.observed[keep, 0, 2]), degrees(tilt),
            degrees(pitch), degrees(roll), int(np.isnan(tilt).sum()))


def main():
    car = rs.Vehicle.preset("paper-heavy")
    rows = []
    for sheet in ("paper-D13.9", "paper-D9.6"):
        r_c = circular_radius(rs.Membrane.preset(sheet), car)
        rows.append(orbit_row(sheet, r_c, f"heavy car, {sheet[6:]}, circular orbit r0 {r_c:.3f} m"))
    rows.append(orbit_row("paper-D13.9", 0.8, "heavy car, D13.9, eccentric orbit r0 0.8 m"))
    rows.append(controller_row())
    print("| path | sheet tilt (model) | body tilt | body pitch | body roll | tipped samples |")
    print("|---|---|---|---|---|---|")
    for label, sheet_tilt, tilt, pitch, roll, tipped in rows:
        print(f"| {label} | {sheet_tilt:.1f} deg | {tilt:.1f} deg | {pitch:.1f} deg | {roll:.1f} deg | {tipped} |")
    print("medians over the samples; the paper: a typical tilt of about 10 deg (S1), gamma0 = 15 deg (Fig. 8)")


if __name__ == "__main__":
    main()
