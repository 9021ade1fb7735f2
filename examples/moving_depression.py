"""A depression moved by hand across a flat sheet steers a car (paper movie S4).

The hand pushes the sheet like a 0.5 kg point load sliding along y = 0.25 m
at 8 cm/s; the heavy car starts beside it driving along +x. The field the car
feels is its own dent on the flat sheet plus the hand's dent at the car's
position (Green's function of the disc). Run: python examples/moving_depression.py
"""

import math

import numba as nb
import numpy as np

from rubbersheet import Membrane
from rubbersheet.engine.fields import function_field
from rubbersheet.engine.simulate import simulate
from rubbersheet.physics import greens
from rubbersheet.physics.vehicle import Vehicle

SHEET = Membrane.preset("paper-flat").sheet
CAR = Vehicle.preset("paper-heavy")
HAND_MASS, HAND_SPEED, HAND_Y, HAND_X0 = 0.5, 0.08, 0.25, -0.7
HAND_RADIUS = 0.05  # m: the hand presses a disc, not a point
DENT = HAND_MASS / (2 * math.pi * SHEET[greens.AREAL_DENSITY] * SHEET[greens.LAM])
R = SHEET[greens.RADIUS]


@nb.njit
def hand(t):
    return HAND_X0 + HAND_SPEED * t, HAND_Y


@nb.njit
def hand_dent(x, y, t):
    """The hand's dent and its gradient at (x, y): the disc's Green's function
    of a point load, with a uniform disc's potential inside the hand."""
    hx, hy = hand(t)
    g, gx, gy = greens.pair_green(complex(x / R, y / R), complex(hx / R, hy / R), SHEET)
    dx, dy = x - hx, y - hy
    d = math.hypot(dx, dy)
    a = HAND_RADIUS
    if d < a:
        g += math.log(a / max(d, 1e-300)) + (d * d - a * a) / (2 * a * a)
        # replace the gradient of log d (1/d) by that of the disc's potential (d/a^2)
        c = (1.0 / (a * a) - 1.0 / max(d * d, 1e-300)) * R
        gx += c * dx
        gy += c * dy
    return DENT * g, DENT * gx / R, DENT * gy / R


@nb.njit
def height(x, y, t):
    z, _, _ = greens.lone_height(x, y, 0.165, 0.05, SHEET)
    return z + hand_dent(x, y, t)[0]


@nb.njit
def gradient(x, y, t):
    _, zx, zy = greens.lone_height(x, y, 0.165, 0.05, SHEET)
    _, hx, hy = hand_dent(x, y, t)
    return zx + hx, zy + hy


def run_example(duration=20.0):
    """Simulate; returns the run and the hand's path at the sample times."""
    field = function_field(height, frame_radius=R, gradient=gradient)
    run = simulate(field, [CAR], [(-0.7, 0.0, 0.0)], duration, sample_rate=30.0,
                   stop_on=("frame",))
    lead = np.column_stack([HAND_X0 + HAND_SPEED * run.times, np.full(run.times.size, HAND_Y)])
    return run, lead


if __name__ == "__main__":
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run, lead = run_example()
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot(run.states[:, 0, 0], run.states[:, 0, 1], label="car")
    ax.plot(lead[:, 0], lead[:, 1], "--", label="hand's depression")
    ax.add_patch(plt.Circle((0, 0), R, fill=False))
    ax.set(aspect="equal", xlabel="x (m)", ylabel="y (m)", title="a depression steers a car (movie S4)")
    ax.legend()
    fig.savefig("moving_depression.png", dpi=120)
    print("wrote moving_depression.png")
