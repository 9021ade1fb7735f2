"""The vehicle's path, its spacetime geodesic and the sheet's spatial geodesic
(paper: "Minimal model", S3 and Fig. S3).

The heavy car starts at r = 0.7 m, heading 75 deg, on the D = 13.9 cm sheet:
the engine's path and the geodesic of the vehicle metric coincide (to 1e-10 m);
the spatial geodesic of the sheet (eq. spaGeod, a car with locked wheels) runs
nearly straight. The drawing is :func:`rubbersheet.plot.spacetime.geodesics_figure`.
Run: python examples/geodesic_vs_vehicle.py [output.png]
"""

import math
import sys

from rubbersheet import Membrane
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.simulate import initial_state, simulate
from rubbersheet.io.files import save_figure
from rubbersheet.physics.vehicle import Vehicle
from rubbersheet.spacetime import AxisymmetricSpacetime, TurningLaw
from rubbersheet.plot.spacetime import geodesics_figure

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
    run, geo, sheet_geo = paths()
    fig = geodesics_figure(SHEET.radius, run.states[:, 0, :2], geo.plane_positions, sheet_geo.plane_positions,
                           cap_radius=SHEET.cap_radius)
    return str(save_figure(fig, path, dpi=120))


if __name__ == "__main__":
    print(main(*sys.argv[1:]))
