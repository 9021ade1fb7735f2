"""The effective potential and the precession it predicts (paper Fig. 4a, b).

The heavy car at 0.2 m/s on the D = 9.6 cm sheet: V(r; ell) (paper eq.
effPot) for a family of ell with the circular orbit (V = 1/2 at its minimum,
ell = ell_max) and the minima of the other curves marked; and the precession
per radial period (quadrature of eq. du2) against 1/ell for starts at 90 deg.
The drawing is :mod:`rubbersheet.plot.spacetime` (as ``rubbersheet
spacetime`` draws it). Run: python examples/effective_potential.py [output.png]
"""

import sys

import numpy as np

from rubbersheet import Membrane
from rubbersheet.io.files import save_figure
from rubbersheet.physics.vehicle import Vehicle
from rubbersheet.plot import spacetime as figures
from rubbersheet.plot.spacetime import potential_family, precession_against_inverse_ell
from rubbersheet.spacetime import AxisymmetricSpacetime, TurningLaw

__all__ = ["spacetime", "potential_family", "precession_against_inverse_ell", "main"]
SPEED = 0.2  # m/s


def spacetime(preset="paper-D9.6", car="paper-heavy", speed=SPEED):
    return AxisymmetricSpacetime(TurningLaw.membrane(Membrane.preset(preset), Vehicle.preset(car)), speed)


def main(path="effective_potential.png"):
    st = spacetime()
    fig = figures.new_figure((9, 3.6))
    a, b = fig.subplots(1, 2)
    figures.draw_potential(a, st, r=np.linspace(0.25, 1.1, 600))
    figures.draw_precession(b, st, radii=np.linspace(0.35, 1.0, 27))
    return str(save_figure(fig, path, dpi=120))


if __name__ == "__main__":
    print(main(*sys.argv[1:]))
