"""Layout of the engine's arrays (shared by right-hand sides, events, tests).

State ``y``: per vehicle ``x`` (m), ``y`` (m), ``heading`` (rad, direction of
motion in the lab frame), stride 3.

Per-run parameters ``run``: per vehicle, stride ``NP``: mass, radius, C,
epsilon, the speed law's ``SPEED_PARAMS`` floats, then the motor's droop
``kappa = Vehicle.motor_droop`` (m/s lost per unit uphill slope along the
heading; 0 for a motor that holds its speed, docs/dynamics.md "A motor that
slows under load"), then what the car senses as its tilt
(``Vehicle.sensor``): a flag (0: the sheet's tilt under its centre; 1: its
rigid body's), the pitch and roll amplifications ``1 / (1 - G)`` and the
level pitch's slope (docs/dynamics.md, "A rigid car on three contacts").
"""

from ..physics.speed import SPEED_PARAMS

MASS, RADIUS, TURNING, BIAS = 0, 1, 2, 3   # kg, m, C, epsilon
SPEED = 4                                   # first of the speed law's parameters (nominal speed)
MOTOR = SPEED + SPEED_PARAMS                # the motor's droop kappa (m/s per unit uphill slope), after them
SENSOR, PITCH_AMP, ROLL_AMP, LEVEL_PITCH = MOTOR + 1, MOTOR + 2, MOTOR + 3, MOTOR + 4
NP = LEVEL_PITCH + 1

# events per vehicle, then one per pair
CAP, FRAME, APSIS = 0, 1, 2
EVENTS_PER_VEHICLE = 3
