"""The vehicle's path, its spacetime geodesic and the sheet's spatial geodesic
(paper: "Minimal model", S3 and Fig. S3).

The heavy car starts at r = 0.7 m, heading 75 deg, on the D = 13.9 cm sheet:
the engine's path and the geodesic of the vehicle metric coincide (to 1e-10 m);
the spatial geodesic of the sheet (eq. spaGeod, a car with locked wheels) runs
nearly straight. Run: python examples/geodesic_vs_vehicle.py [output.png]
"""

import math
import sys


from rubbersheet import Membrane
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.simulate import initial_state, simulate
from rubbersheet.physics.vehicle import Vehicle
from rubbersheet.spacetime import AxisymmetricSpacetime, TurningLaw

SHEET, CAR, SPEED = Membrane.preset("paper-D13.9"), Vehicle.preset("paper-heavy"), 0.2
R0, HEADING = 0.7, math.radians(75)


def paths(duration=40.0):
    """(engine Run, vehicle geodesic, spatial geodesic) over ``duration`` s."""
    st = AxisymmetricSpacetime(TurningLaw.membrane(SHEET, CAR), SPEED)
    run = simulate(MembraneField(SHEET), [CAR], [initial_state(R0, 0.0, HEADING)], duration,
                   rtol=1e-11, atol=1e-13)
    geo = st.vehicle_geodesic(R0, 0.0, HEADING, duration, sample_times=run.times)
    sheet_geo = st.spatial_geodesic(R0, 0.0, HEADING, duration, sample_times=run.times)
    return run, geo, sheet_geo


def main(path="geodesic_vs_vehicle.png"):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run, geo, sheet_geo = paths()
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    ax.plot(*run.states[:, 0, :2].T, lw=3, c="0.7", label="vehicle (engine)")
    ax.plot(*geo.plane_positions.T, "r--", lw=1, label="geodesic of the vehicle metric")
    ax.plot(*sheet_geo.plane_positions.T, "b-", lw=1, label="spatial geodesic of the sheet")
    ax.add_patch(plt.Circle((0, 0), SHEET.radius, fill=False))
    ax.set(aspect="equal", xlabel="x (m)", ylabel="y (m)")
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


if __name__ == "__main__":
    print(main(*sys.argv[1:]))
