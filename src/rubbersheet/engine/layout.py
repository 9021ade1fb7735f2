"""Layout of the engine's arrays (shared by right-hand sides, events, tests).

State ``y``: per vehicle ``x`` (m), ``y`` (m), ``heading`` (rad, direction of
motion in the lab frame), stride 3.

Per-run parameters ``run``: per vehicle, stride ``NP``: mass, radius, C,
epsilon, the speed law's ``SPEED_PARAMS`` floats, then the motor's droop
``kappa = Vehicle.motor_droop`` (m/s lost per unit uphill slope along the
heading; 0 for a motor that holds its speed, docs/dynamics.md "A motor that
slows under load").
"""

from ..physics.speed import SPEED_PARAMS

MASS, RADIUS, TURNING, BIAS = 0, 1, 2, 3   # kg, m, C, epsilon
SPEED = 4                                   # first of the speed law's parameters (nominal speed)
MOTOR = SPEED + SPEED_PARAMS                # the motor's droop kappa (m/s per unit uphill slope), after them
NP = MOTOR + 1

# events per vehicle, then one per pair
CAP, FRAME, APSIS = 0, 1, 2
EVENTS_PER_VEHICLE = 3
