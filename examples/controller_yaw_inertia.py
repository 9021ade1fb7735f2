"""The tilt controller of Fig. 8 in plain SciPy: the paper's first-order
heading law against a yaw equation with S1's pivot (docs/dynamics.md, "Where
the first-order law stops: a slow car").

Two cars on ``paper-flat``: the controlled one (180 g, v = v0 (1 + A (gamma -
gamma0) / gamma0), v0 = 0.15 m/s, gamma0 = 15 deg, within 0.05 v0 and
0.32 m/s) at r = 0.6 m, azimuth 45 deg; the passive one (165 g, 0.11 m/s)
at r = 0.4 m; both heading 90 deg (the preset ``controller-A*``). The sheet's
tilt gradients come from ``Membrane.vehicle_tilt_gradients``, the integration
from ``scipy.integrate.solve_ivp``: nothing of the engine. The sensor reads
the sheet's tilt plus a fixed nose-up pitch (0 deg: the engine's default),
or, with ``--floor``, the sheet's tilt with a reading floor in quadrature,
gamma = sqrt(tilt^2 + floor^2): an IMU whose arccos(a_z / |a|) of a driving
car's raw accelerations is lifted by the vibration, whatever the heading
(docs/validation.md, the controller).

* first order (the paper's eomGen1/2): psi' = C g (grad z x u) / v;
* yaw equation: psi'' = (L_c / (R_v^2/2 + L_c^2)) (g (grad z x u) - v psi' / C),
  whose steady state is the first-order law and which relaxes to it in L_c / v.

With the first-order law this reproduces the engine's outcomes
(tests/experiments/test_controller_reference.py). The yaw equation changes
none of the controller's outcomes at A = 2, 4, 8: the yaw inertia is not
what the model's controller lacks (docs/validation.md).

Run: python examples/controller_yaw_inertia.py [PITCH_DEG ...]   (default: 0 13)
     python examples/controller_yaw_inertia.py --floor FLOOR_DEG ...   (the first-order law)
"""

import math
import sys

import numpy as np
from scipy.integrate import solve_ivp

import rubbersheet as rs

GRAVITY = 9.81
COM_OFFSET, RADIUS = 0.00992148, 0.05      # m: the calibrated L_c (docs/validation.md), R_v
TURNING = COM_OFFSET**2 / (COM_OFFSET**2 + RADIUS**2 / 2)
MASSES, RADII = np.array([0.18, 0.165]), np.array([RADIUS, RADIUS])
V0, GAMMA0, V_PASSIVE, V_MAX = 0.15, math.radians(15.0), 0.11, 0.32
CONTACT, FRAME = 2 * RADIUS, 1.10              # m: the cars' contact distance; where a run is stopped as left


def _field_points(s):
    """The two cars' positions, a trial stage just past contact or the frame moved back onto it."""
    pos = np.array([[s[0], s[1]], [s[3], s[4]]])
    sep = pos[1] - pos[0]
    gap = math.hypot(*sep)
    if gap < CONTACT * 1.001:
        pos[1] = pos[0] + sep * (CONTACT * 1.001 / max(gap, 1e-12))
    for k in range(2):
        r = math.hypot(*pos[k])
        if r > FRAME + 0.04:
            pos[k] *= (FRAME + 0.04) / r
    return pos


def _drive(s, sheet, gain, pitch, floor=0.0):
    """(speeds, grad z x u of each car, the controlled car's sensed tilt)."""
    grad = sheet.vehicle_tilt_gradients(_field_points(s), MASSES, RADII)
    cross, along = [], []
    for i, psi in enumerate((s[2], s[5])):
        cross.append(grad[i, 0] * math.sin(psi) - grad[i, 1] * math.cos(psi))
        along.append(grad[i, 0] * math.cos(psi) + grad[i, 1] * math.sin(psi))
    tilt = math.atan(math.hypot(along[0] + math.tan(pitch), cross[0]))
    if floor > 0.0:
        tilt = math.hypot(tilt, floor)
    v = min(max(V0 * (1 + gain * (tilt - GAMMA0) / GAMMA0), 0.05 * V0), V_MAX)
    return (v, V_PASSIVE), cross, tilt


def controller_run(gain, pitch_deg=0.0, yaw=False, duration=60.0, floor_deg=0.0):
    """One run: ``("contact", t)``, ``("frame", t, b)`` or ``("clear", None, b)``,
    ``b`` the closest approach (m)."""
    sheet, pitch, floor = rs.Membrane.preset("paper-flat"), math.radians(pitch_deg), math.radians(floor_deg)

    def rhs(t, s):
        speeds, cross, _ = _drive(s, sheet, gain, pitch, floor)
        d = np.zeros_like(s)
        for i, (v, c) in enumerate(zip(speeds, cross)):
            d[3 * i], d[3 * i + 1] = v * math.cos(s[3 * i + 2]), v * math.sin(s[3 * i + 2])
            if yaw:
                d[3 * i + 2] = s[6 + i]
                d[6 + i] = COM_OFFSET / (RADIUS**2 / 2 + COM_OFFSET**2) * (GRAVITY * c - v * s[6 + i] / TURNING)
            else:
                d[3 * i + 2] = TURNING * GRAVITY * c / v
        return d

    def contact(t, s):
        return math.hypot(s[0] - s[3], s[1] - s[4]) - CONTACT
    contact.terminal = True

    def frame(t, s):
        return FRAME - max(math.hypot(s[0], s[1]), math.hypot(s[3], s[4]))
    frame.terminal = True

    phi = math.radians(45.0)
    s0 = [0.6 * math.cos(phi), 0.6 * math.sin(phi), phi + math.pi / 2, 0.4, 0.0, math.pi / 2]
    if yaw:  # start on the first-order law's heading rates
        speeds, cross, _ = _drive(np.array(s0), sheet, gain, pitch, floor)
        s0 += [TURNING * GRAVITY * c / v for v, c in zip(speeds, cross)]
    sol = solve_ivp(rhs, (0.0, duration), s0, rtol=1e-8, atol=1e-10, events=[contact, frame], max_step=0.05,
                    dense_output=True)
    ys = sol.sol(np.linspace(0.0, sol.t[-1], 2000))
    closest = float(np.min(np.hypot(ys[0] - ys[3], ys[1] - ys[4])))
    if sol.t_events[0].size:
        return ("contact", float(sol.t_events[0][0]))
    if sol.t_events[1].size:
        return ("frame", float(sol.t_events[1][0]), closest)
    return ("clear", None, closest)


def _words(outcome):
    if outcome[0] == "contact":
        return f"touches after {outcome[1]:.1f} s"
    where = f"leaves over the frame after {outcome[1]:.1f} s, " if outcome[0] == "frame" else "keeps clear, "
    return where + f"b = {outcome[2]:.3f} m"


def main(pitches):
    for pitch in pitches:
        for yaw in (False, True):
            law = "yaw equation" if yaw else "first order"
            for gain in (0.0, 2.0, 4.0, 8.0):
                print(f"pitch {pitch:4.1f} deg, {law:12s}, A = {gain:g}: {_words(controller_run(gain, pitch, yaw))}",
                      flush=True)


def main_floors(floors):
    for floor in floors:
        for gain in (0.0, 2.0, 4.0, 8.0):
            print(f"floor {floor:4.1f} deg, first order, A = {gain:g}: "
                  f"{_words(controller_run(gain, floor_deg=floor))}", flush=True)


if __name__ == "__main__":
    if sys.argv[1:2] == ["--floor"]:
        main_floors([float(a) for a in sys.argv[2:]] or [13.0])
    else:
        main([float(a) for a in sys.argv[1:]] or [0.0, 13.0])
