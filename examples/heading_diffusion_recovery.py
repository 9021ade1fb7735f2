"""Recovering a known heading diffusion from synthetic noisy recordings.

Sixteen trials of the heavy car (D13.9 sheet, epsilon 0.02, heading
diffusion D = 2e-3 rad^2/s, 200 s at 120 Hz) get 0.2 mm of position noise
each; analysis.noise_estimate estimates D from every one. Prints the mean
relative error of the estimates, their spread, and the spread of
(estimate - D) / standard error, which is about 1 when the estimator's
errors are right.

Run: python examples/heading_diffusion_recovery.py
"""

from __future__ import annotations

import math

import numpy as np

from rubbersheet import Membrane
from rubbersheet.analysis.noise_estimate import heading_diffusion
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.noise import Noise, simulate_ensemble
from rubbersheet.engine.simulate import initial_state
from rubbersheet.physics.vehicle import Vehicle

D = 2e-3
SIGMA_P = 2e-4


def estimates(trials: int = 16, seed: int = 11):
    sheet, car = Membrane.preset("paper-D13.9"), Vehicle.preset("paper-heavy", epsilon=0.02)
    e = simulate_ensemble(MembraneField(sheet), [car], [initial_state(0.6, 0.0, math.radians(80))], 200.0,
                          [Noise(D)], trials=trials, seed=seed, step=1e-3, sample_rate=120.0)
    out = []
    for i in range(trials):
        if e.run.outcome[i] == "running":
            p = e.run.states[:, i, :2] + np.random.default_rng(i).normal(0.0, SIGMA_P, (e.run.times.size, 2))
            out.append(heading_diffusion([(e.run.times, p)], sheet, car, stride=6))
    return out


if __name__ == "__main__":
    est = estimates()
    d = np.array([h.D for h in est])
    z = np.array([(h.D - D) / h.D_se for h in est])
    print(f"{d.size} recordings: mean estimate D (1 {d.mean() / D - 1:+.3f}), spread {d.std(ddof=1) / D:.3f} D; "
          f"(estimate - D) / error: mean {z.mean():+.2f}, spread {z.std(ddof=1):.2f}")
