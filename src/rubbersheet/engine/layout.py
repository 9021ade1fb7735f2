"""Layout of the engine's arrays (shared by right-hand sides, events, tests).

State ``y``: per vehicle ``x`` (m), ``y`` (m), ``heading`` (rad, direction of
motion in the lab frame), stride 3.

Per-run parameters ``run``: per vehicle, stride ``NP``.
"""

from ..physics.speed import SPEED_PARAMS

MASS, RADIUS, TURNING, BIAS = 0, 1, 2, 3   # kg, m, C, epsilon
SPEED = 4                                   # first of the speed law's parameters (nominal speed)
NP = SPEED + SPEED_PARAMS

# events per vehicle, then one per pair
CAP, FRAME, APSIS = 0, 1, 2
EVENTS_PER_VEHICLE = 3
