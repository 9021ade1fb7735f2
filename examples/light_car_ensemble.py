"""The light car's spread over trials against its heading diffusion.

The paper's light car (45 g, v = 0.11 m/s, D = 17 cm sheet, r0 = 69 cm,
heading 90 degrees) gave +22 +- 16 deg over five trials. This scans the
heading diffusion D (rad^2/s) of engine.noise, runs an ensemble of trials at
each and prints the mean and spread of the precession and how many trials
reached the cap: the D whose spread matches 16 deg is the one the report uses
(report/sections.py, LIGHT_HEADING_DIFFUSION).

The scan runs on the paper's height-profile slope model: under the default
tilt model the light car of the preset (L_c = 5 mm, which the paper does not
give) falls into the cap from r0 = 69 cm within about 12 s, so there is no
spread of precessions to calibrate against (docs/membrane.md; the report's
table of the two slope models). Pass ``slope="tilt"`` to see it.

Run: python examples/light_car_ensemble.py [TRIALS] [D ...]
"""

from __future__ import annotations

import math
import sys

from rubbersheet import Membrane
from rubbersheet.analysis.ensemble import mean_spread, orbit_measures
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.noise import Noise, simulate_ensemble
from rubbersheet.engine.simulate import initial_state
from rubbersheet.physics.speed import constant
from rubbersheet.physics.vehicle import Vehicle


def spread(d: float, trials: int = 30, seed: int = 2020, slope: str = "height-profile") -> dict:
    """Mean and spread of the precession (deg) over ``trials`` trials at heading diffusion ``d``."""
    e = simulate_ensemble(MembraneField(Membrane.preset("paper-D17", slope=slope)), [Vehicle.preset("paper-light")],
                          [initial_state(0.69, 0.0, -math.pi / 2)], 120.0, [Noise(d)], trials=trials, seed=seed,
                          step=2e-3, speeds=[constant(0.11)], sample_rate=10.0)
    measures = [orbit_measures(e.run.times, e.run.states[:, i, 0], e.run.states[:, i, 1], e.run.apsides[i])
                for i in range(trials)]
    return dict(mean_spread(m["precession_deg"] for m in measures), cap=e.run.outcome.count("cap"))


if __name__ == "__main__":
    trials = int(sys.argv[1]) if len(sys.argv) > 1 else 30
    for d in [float(x) for x in sys.argv[2:]] or [1e-4, 3e-4, 7e-4, 1e-3]:
        s = spread(d, trials)
        print(f"D = {d:.1e} rad^2/s: precession {s['mean']:+.1f} +- {s['spread']:.1f} deg over {s['n']} of {trials} "
              f"trials ({s['cap']} reached the cap)")
