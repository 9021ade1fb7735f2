"""The effective potential and the precession it predicts (paper Fig. 4a, b).

The heavy car at 0.2 m/s on the D = 9.6 cm sheet: V(r; ell) (paper eq.
effPot) for a family of ell with the circular orbit (V = 1/2 at its minimum,
ell = ell_max) and the minima of the other curves marked; and the precession
per radial period (quadrature of eq. du2) against 1/ell for starts at 90 deg.
Run: python examples/effective_potential.py [output.png]
"""

import math
import sys

import numpy as np

from rubbersheet import Membrane
from rubbersheet.physics.vehicle import Vehicle
from rubbersheet.spacetime import AxisymmetricSpacetime, TurningLaw

SPEED = 0.2  # m/s


def spacetime(preset="paper-D9.6", car="paper-heavy", speed=SPEED):
    return AxisymmetricSpacetime(TurningLaw.membrane(Membrane.preset(preset), Vehicle.preset(car)), speed)


def potential_family(st, fractions=(1.0, 0.97, 0.92, 0.85, 0.75)):
    """r (m), and for each ell = fraction * ell_max: (ell, V(r), minima radii)."""
    (orbit,) = [o for o in st.circular_orbits() if o.stable][:1]
    r = np.linspace(max(st.turning.r_min, 0.25), min(st.turning.r_max, 1.1), 600)
    curves = [(f * orbit.ell, st.effective_potential(r, f * orbit.ell), st.potential_minima(f * orbit.ell))
              for f in fractions]
    return orbit, r, curves


def precession_against_inverse_ell(st, radii):
    """(1/ell (s/m^2), precession (deg)) for starts at r0 with heading 90 deg."""
    rows = []
    for r0 in radii:
        p = st.predict_orbit(r0, math.pi / 2)
        if p.precession_quadrature is not None:
            rows.append((1 / p.ell, math.degrees(p.precession_quadrature)))
    return np.array(rows)


def main(path="effective_potential.png"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    st = spacetime()
    orbit, r, curves = potential_family(st)
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.6))
    for ell, V, minima in curves:
        a.plot(r, V, label=f"ell = {ell:.4f} m$^2$/s")
        for m in minima:
            a.plot(m, st.effective_potential(m, ell), "k.")
    a.axhline(0.5, ls="--", c="gray")
    a.plot(orbit.radius, 0.5, "ro", label=f"circular, r_c = {orbit.radius:.3f} m")
    a.set(xlabel="r (m)", ylabel="V(r; ell)", ylim=(0.47, 0.52))
    a.legend(fontsize=6)
    data = precession_against_inverse_ell(st, np.linspace(0.35, 1.0, 27))
    b.plot(data[:, 0], np.abs(data[:, 1]), ".-")
    b.set(xlabel="1/ell (s/m$^2$)", ylabel="|precession| per radial period (deg)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


if __name__ == "__main__":
    print(main(*sys.argv[1:]))
