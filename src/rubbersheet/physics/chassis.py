"""A rigid car on three contacts: the body's pose on the loaded sheet.

The engine's car is a disc that tilts with the sheet under its centre
(physics.greens, the "tilt" slope model). The paper's car (Materials and
Methods, S1) is a rigid body on two rear wheels and a front ball caster, its
centre of mass L_c ahead of the axle and h above the contacts. Its IMU reads
the body's tilt, ``gamma = arccos(a_z / |a|)``, and the body's tilt is what
the gravity component in the body's plane (S1) turns with.

Here the sheet is loaded by the car's weight on its three contacts instead
of on a disc, each contact a small uniformly loaded disc of radius a
(:func:`contact_radius`). The loads follow from statics with the centre of
mass displaced downhill by ``h`` times the body's gradient, the heights from
the membrane's exact Green's function (rim means, physics.greens), and the
body's plane passes through the three heights. All of it is linear in the
small-slope theory of the sheet, so the pose is one 2 x 2 solve:

    g = P (z0 + K F0) - m h P K S' g

``P`` (2 x 3) fits the plane to three heights, ``K`` (3 x 3) is the heights'
response to unit loads, ``S'`` (3 x 2) the loads' response to a shift of the
centre of mass and ``z0`` the sheet's heights without the car. The
eigenvalues of ``-m h P K S'`` are the tipping gains: a gain of 1 or more
means the car falls over on the soft support. docs/dynamics.md ("A rigid car
on three contacts") derives it and gives the numbers.

Nothing here is compiled into the engine: this module computes poses for
given positions and headings (a trajectory's samples, a parked car), and
its FEM check lives in tests/physics/test_chassis.py.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import greens
from .membrane import Membrane, _finite, _require
from .vehicle import GRAVITY, Vehicle

# The tension the engine's gains were derived for must be the sheet's.
_SAME_TENSION = 1e-9

INCH = 0.0254  # m


def contact_radius(load: float, curvature_radius: float, tension: float) -> float:
    """Radius (m) of the patch where the sheet wraps a wheel or a ball.

    Around a point load F (N) the sheet's slope at distance rho is
    ``F / (2 pi T rho)``; the rolling surface of radius ``curvature_radius``
    (m) rises as ``rho / curvature_radius``. The sheet leaves the surface
    where the two slopes meet: ``a = sqrt(F R_c / (2 pi T))``, capped at the
    surface's radius. ``tension`` T = sigma g lam (N/m).
    """
    return min(math.sqrt(load * curvature_radius / (2 * math.pi * tension)), curvature_radius)


def level_loads(weight: float, com_offset: float, wheelbase: float) -> tuple:
    """(caster, each wheel) loads (N) of a car of weight ``weight`` (N) on the
    level, its centre of mass ``com_offset`` (m) ahead of the axle and the
    caster ``wheelbase`` (m) ahead of it: moments about the axle."""
    caster = weight * com_offset / wheelbase
    return caster, (weight - caster) / 2


def membrane_tension(membrane: Membrane) -> float:
    """T = sigma g lam (N/m): ``Laplacian Z = sigma g / T = 1 / lam`` (paper S8.1)."""
    return membrane.areal_density * GRAVITY * membrane.lam


@dataclasses.dataclass(frozen=True)
class Chassis:
    """The rigid body of a car: where its three contacts and centre of mass are.

    Parameters
    ----------
    track : float
        L_w (m): distance between the two rear wheels' contacts.
    wheelbase : float
        L_f (m): distance from the rear axle to the caster, ahead of it.
    com_height : float
        h (m): height of the centre of mass above the plane of the contacts.
    wheel_contact, caster_contact : float
        a (m): radius of the sheet's contact patch under each wheel and under
        the caster (:func:`contact_radius`).
    tension : float
        T (N/m) of the sheet the car stands on, ``sigma g lam``
        (:func:`membrane_tension`): the patches above and the engine's
        tipping gains (:meth:`sensor_gains`) hold on that sheet only.
    """

    track: float
    wheelbase: float
    com_height: float
    wheel_contact: float
    caster_contact: float
    tension: float

    def __post_init__(self):
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _finite(f.name, getattr(self, f.name)))
        for name in ("track", "wheelbase", "wheel_contact", "caster_contact", "tension"):
            _require(name, getattr(self, name), getattr(self, name) > 0, "must be > 0 (m)")
        _require("com_height", self.com_height, self.com_height >= 0, "must be >= 0 (m)")
        _require("wheel_contact", self.wheel_contact, 2 * self.wheel_contact < self.track,
                 f"the two wheels' patches must not overlap: < track / 2 = {self.track / 2} m")
        _require("caster_contact", self.caster_contact, self.caster_contact + self.wheel_contact
                 < math.hypot(self.wheelbase, self.track / 2), "the caster's patch must not touch a wheel's")

    def contacts(self, com_offset: float):
        """Contact points (3, 2) in the body frame (m), origin at the centre of
        mass's foot, x ahead: left wheel, right wheel, caster."""
        half = self.track / 2
        return np.array([[-com_offset, half], [-com_offset, -half], [self.wheelbase - com_offset, 0.0]])

    def sensor_gains(self, vehicle: Vehicle):
        """``(roll_gain, pitch_gain, level_slope)`` of the body on a sheet of
        this tension, in closed form (docs/dynamics.md, "A rigid car on three
        contacts"): the tipping gains G of the loop lean -> load shift ->
        sinking, and the nose-up slope of three unequally loaded patches
        before that loop amplifies it. The engine's sensed tilt
        (engine.dynamics.sensed_tilt) is ``atan |((s_u + level) / (1 -
        G_pitch), s_n / (1 - G_roll))|`` of the sheet's slope along (s_u)
        and across (s_n) the heading. Raises ValueError if a gain is 1 or
        more (the car cannot stand) or the caster would carry no load."""
        weight = vehicle.mass * GRAVITY
        lw, lf, h = self.track, self.wheelbase, self.com_height
        aw, ac = self.wheel_contact, self.caster_contact
        _require("com_offset", vehicle.com_offset, 0 < vehicle.com_offset < lf,
                 f"the centre of mass must lie between the axle and the caster: 0 < com_offset < {lf} m")
        diagonal = math.hypot(lf, lw / 2)
        roll_gain = weight * h * math.log(lw / aw) / (math.pi * self.tension * lw**2)
        pitch_gain = weight * h * math.log(diagonal**2 / (ac * math.sqrt(aw * lw))) / (
            2 * math.pi * self.tension * lf**2)
        if max(roll_gain, pitch_gain) >= 1:
            raise ValueError(f"com_height = {h!r} is not allowed for this car: it tips over on the soft sheet "
                             f"(tipping gains {roll_gain:.3g}, {pitch_gain:.3g}; each must be < 1)")
        caster, wheel = level_loads(weight, vehicle.com_offset, lf)
        level = (caster * math.log(ac / diagonal) + wheel * math.log(diagonal**2 / (aw * lw))) / (
            2 * math.pi * self.tension * lf)
        return roll_gain, pitch_gain, level


def paper_chassis(name: str, membrane: Membrane) -> Chassis:
    """The chassis of a vehicle preset (``paper-heavy`` or ``paper-light``)
    on ``membrane``, from the paper's hardware (docs/dynamics.md):

    * track: L_w = 6 cm of S1 for the heavy car (its Materials and Methods
      say "separated by 3.6 cm"; both readings are in docs/validation.md);
      for the light car the same proportion of its diameter, 7.5/10 x 6 cm.
    * wheelbase: not given; the caster sits inside the 10 cm (7.5 cm) body,
      its 3/8" ball's centre a ball radius in from the rim, the body centred
      on the centre of mass, so L_f = L_c + R_v - 3/16".
    * com height: not given; the motor, battery and differential sit around
      the wheel axle, so h = the wheel radius (d_w = 4 cm; 3 cm).
    * contact patches: :func:`contact_radius` for each contact's level load,
      on the wheel's radius and on the ball's.
    """
    vehicle = Vehicle.preset(name)
    wheel_radius = {"paper-heavy": 0.02, "paper-light": 0.015}[name]
    track = 0.06 * (1.0 if name == "paper-heavy" else 0.75)
    ball = 3 / 16 * INCH
    wheelbase = vehicle.com_offset + vehicle.radius - ball
    caster_load, wheel_load = level_loads(vehicle.mass * GRAVITY, vehicle.com_offset, wheelbase)
    tension = membrane_tension(membrane)
    return Chassis(track=track, wheelbase=wheelbase, com_height=wheel_radius,
                   wheel_contact=contact_radius(wheel_load, wheel_radius, tension),
                   caster_contact=contact_radius(caster_load, ball, tension), tension=tension)


@dataclasses.dataclass(frozen=True)
class BodyPose:
    """The pose of a rigid car on the sheet (:func:`body_pose`).

    ``gradient`` (2,): the body plane's gradient in the lab frame; ``tilt``
    (rad): atan |gradient|, the IMU's gamma; ``pitch``, ``roll`` (rad): the
    plane's slope along the heading (nose up positive) and across it (left
    side up positive); ``loads`` (3,) the contacts' loads (N), ``heights``
    (3,) their heights (m), ``contacts`` (3, 2) their lab positions (m);
    ``tipping_gains`` (2,): eigenvalues of the loop ``load shift -> sinking
    -> tilt``, the tilt's amplification being about ``1 / (1 - gain)``.
    """

    gradient: np.ndarray
    tilt: float
    pitch: float
    roll: float
    loads: np.ndarray
    heights: np.ndarray
    contacts: np.ndarray
    tipping_gains: np.ndarray


def _plane_fit(points):
    """P (2, 3): the gradient of the plane through three points' heights."""
    a = np.column_stack([np.ones(3), points])
    return np.linalg.inv(a)[1:]


def _statics(points):
    """S (3, 3): the loads (in units of the weight) that hold a centre of mass
    at the foot (cx, cy), ``F = S [1, cx, cy]``."""
    return np.linalg.inv(np.vstack([np.ones(3), points.T]))


def contact_heights(membrane: Membrane, contacts, loads, chassis: Chassis, others=()):
    """Heights (m) of the three contacts under the given loads (N): rim means
    of each contact's patch (physics.greens, exact), the sheet loaded by the
    contacts and by ``others``, a sequence of (position (2,), mass, radius)."""
    radii = [chassis.wheel_contact, chassis.wheel_contact, chassis.caster_contact]
    positions = [*contacts, *(o[0] for o in others)]
    masses = [*(np.asarray(loads) / GRAVITY), *(o[1] for o in others)]
    p, m, a = membrane.check_vehicles(positions, masses, [*radii, *(o[2] for o in others)])
    return greens.coupled_heights(p, m, a, membrane.sheet)[0][:3]


def pose_system(membrane: Membrane, vehicle: Vehicle, chassis: Chassis, position, heading, others=()):
    """The linear pieces of the pose (module docstring), as a dict: the
    contacts' lab positions, the level loads ``F0`` (N), the heights'
    response ``K`` (m/N) and unloaded heights ``z0`` (m), the loads' response
    ``dF/dg`` (N) to the body's gradient, and ``A``, ``b`` with ``A g = b``."""
    c, s = math.cos(heading), math.sin(heading)
    foot = np.asarray(position, dtype=float)
    contacts = foot + chassis.contacts(vehicle.com_offset) @ np.array([[c, s], [-s, c]])
    weight = vehicle.mass * GRAVITY
    statics = _statics(contacts)
    loads0 = weight * statics @ np.array([1.0, *foot])
    # heights are affine in the loads (the rim means are exact and linear in
    # the masses), so unit-size loads give K without cancellation
    base = contact_heights(membrane, contacts, np.full(3, weight), chassis, others)
    response = np.column_stack([contact_heights(membrane, contacts, weight * (1 + np.eye(3)[j]),
                                                chassis, others) - base for j in range(3)]) / weight
    z0 = base - response @ np.full(3, weight)
    fit = _plane_fit(contacts)
    load_shift = -weight * chassis.com_height * statics[:, 1:]   # the foot moves by -h g
    return dict(contacts=contacts, loads0=loads0, response=response, z0=z0, load_shift=load_shift,
                A=np.eye(2) - fit @ response @ load_shift, b=fit @ (z0 + response @ loads0))


def body_pose(membrane: Membrane, vehicle: Vehicle, chassis: Chassis, position, heading: float,
              others=()) -> BodyPose:
    """The rigid car's pose at ``position`` (m, the centre of mass's foot)
    heading ``heading`` (rad), on ``membrane`` loaded by the car's three
    contacts and by ``others`` ((position, mass, radius) of other vehicles).

    Raises ValueError when the car tips over: a tipping gain of 1 or more (the
    soft support cannot hold the raised centre of mass) or a contact that
    would pull (a negative load); and when the chassis was derived for a
    sheet of another tension.
    """
    tension = membrane_tension(membrane)
    if abs(chassis.tension - tension) > _SAME_TENSION * tension:
        raise ValueError(f"chassis.tension = {chassis.tension!r} is not allowed on this membrane: its tension "
                         f"is {tension!r} N/m (sigma g lam); derive the chassis for it (paper_chassis)")
    system = pose_system(membrane, vehicle, chassis, position, float(heading), others)
    gains = np.sort(np.linalg.eigvals(np.eye(2) - system["A"]).real)
    if gains[-1] >= 1:
        raise ValueError(f"com_height = {chassis.com_height!r} is not allowed here: the car tips over on "
                         f"the soft sheet (tipping gain {gains[-1]:.3g} >= 1); lower the centre of mass "
                         "or widen the track")
    gradient = np.linalg.solve(system["A"], system["b"])
    loads = system["loads0"] + system["load_shift"] @ gradient
    if np.any(loads < 0):
        raise ValueError(f"position = {list(map(float, position))!r} is not allowed: the car tips over "
                         f"(contact loads {np.round(loads, 4).tolist()} N; a contact would pull)")
    c, s = math.cos(heading), math.sin(heading)
    return BodyPose(gradient=gradient, tilt=math.atan(math.hypot(*gradient)),
                    pitch=math.atan(gradient @ [c, s]), roll=math.atan(gradient @ [-s, c]),
                    loads=loads, heights=system["z0"] + system["response"] @ loads,
                    contacts=system["contacts"], tipping_gains=gains)


def poses_along(membrane: Membrane, vehicle: Vehicle, chassis: Chassis, x, y, heading, others=()):
    """The body's ``(tilt, pitch, roll)`` (rad, arrays) at each sample of a
    path: ``x``, ``y`` (m), ``heading`` (rad) arrays of one shape, and
    ``others`` a sequence of ``(x, y, mass, radius)`` of other vehicles
    (arrays of the same shape for the positions; kg, m). Samples where the
    car would tip over, or where a contact leaves the sheet, are NaN."""
    x, y, heading = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, heading)))
    out = np.full((3, *x.shape), np.nan)
    others = [(np.broadcast_to(ox, x.shape), np.broadcast_to(oy, x.shape), m, r) for ox, oy, m, r in others]
    for k in np.ndindex(x.shape):
        near = [((ox[k], oy[k]), m, r) for ox, oy, m, r in others]
        try:
            pose = body_pose(membrane, vehicle, chassis, (x[k], y[k]), heading[k], near)
        except ValueError:
            continue
        out[:, *k] = pose.tilt, pose.pitch, pose.roll
    return out[0], out[1], out[2]
