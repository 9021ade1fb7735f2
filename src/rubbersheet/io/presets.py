"""Built-in scenarios: the paper's two-vehicle experiments and a swarm.

Each preset is a TOML scenario text (so it is validated like a file and stored
in the trajectory's ``scenario`` attribute); :func:`preset_text` builds it,
:func:`load_preset` parses it. ``rubbersheet simulate --list-presets`` lists
them. Parameters and their sources are in docs/many-vehicles.md.

Families
--------
``cohesion-m21-<ratio>`` (``-uncoupled``)
    Paper "Attraction and cohesion dynamics in a two vehicle system" (Fig. 7):
    both cars at r = 0.6 m, azimuths 0 and 45 degrees, heading 90 degrees
    (counter-clockwise), 0.2 m/s, 30 s; the trailing car 0.165 kg (the heavy
    car), the leading car ``ratio`` times heavier (weights on top: same
    geometry, same C). Touching cars go on as one rigid pair
    (``contact = "cohere"``). ``-uncoupled``: each car alone on the sheet (the
    paper's independent runs).
``controller-A<gain>``
    Paper "Controlling cohesion between multiple vehicles" (Fig. 8): the
    controlled leading car (0.18 kg, v0 = 0.15 m/s, gamma0 = 15 degrees) at
    r = 0.6 m, azimuth 45 degrees, and the passive trailing heavy car
    (0.11 m/s) at r = 0.4 m, azimuth 0, both heading 90 degrees; 60 s; the run
    stops at contact.
``controller-matched-A<gain>``
    The same with gamma0 set to the model's tilt of the controlled car at the
    start (8.2 degrees), so that v(0) = v0 = 0.15 m/s as the paper reports;
    with the paper's 15 degrees the model's car starts far below gamma0 and
    its speed is clipped to the minimum (docs/many-vehicles.md).
``swarm-<count>``, ``swarm-heavy-<count>``
    ``count`` micro-robots (50 mg; heavy: 1 g; R_v = 2 mm, L_c = 0.4 mm, so
    C = 0.074 like the heavy car) on concentric rings of the sheet without
    cap, each at the speed of a circular orbit in the sheet they load
    together, 60 s; contacts are not resolved (the vehicles pass over each
    other).

Every sheet is the paper's disc without a cap (``paper-flat``), on which the
paper writes its multi-vehicle heights (eq. analSlnMem, S9); the paper does
not state the depression of these experiments. The two-vehicle presets write
the slope model (``slope = "tilt"``, the default; :func:`cohesion_text` and
:func:`controller_text` take ``slope="height-profile"`` for the paper's).
"""

from __future__ import annotations

import math
import re

COHESION_RATIOS = (1.0, 1.1, 1.2, 1.3, 1.37, 1.4, 1.5, 1.6)
CONTROLLER_GAINS = (0.0, 2.0, 4.0, 8.0)
SWARM_COUNTS = (1000, 10000)

TRAILING_MASS = 0.165       # kg, the heavy car (paper S1)
CONTROLLED_MASS = 0.18      # kg ("m ~ 180 g", Fig. 8a)
COHESION_AZIMUTH = 45.0     # degrees between the cars (paper)
CONTROLLER_AZIMUTH = 45.0   # degrees the controlled car leads by (our choice; not in the paper)
PAPER_GAMMA0 = 15.0         # degrees
SHEET = "paper-flat"


def _number(text: str) -> float:
    return float(text)


def _fmt(x: float) -> str:
    return f"{x:.12g}"


def vehicle_table(name: str, speed, r0, phi0=None, mass=None, *, preset: str = "paper-heavy",
                  table: str = "vehicle", heading0=90.0) -> str:
    """One ``[[vehicle]]`` table (``table`` names it: ``base.vehicle`` in a
    sweep file); the values go in as written (``str``), ``phi0`` and ``mass``
    are left out where None."""
    lines = [f"[[{table}]]", f'name = "{name}"', f'preset = "{preset}"']
    if mass is not None:
        lines.append(f"mass = {mass}")
    lines += [f"speed = {speed}", f"r0 = {r0}"]
    if phi0 is not None:
        lines.append(f"phi0 = {phi0}")
    lines.append(f"heading0 = {heading0}")
    return "\n".join(lines) + "\n"


def cohesion_vehicles(ratio: float, table: str = "vehicle", number=_fmt) -> str:
    """The two cars of the cohesion experiment (paper Fig. 7), the leading one
    ``ratio`` times the trailing car's mass; ``number`` writes the masses and
    the azimuth."""
    return (vehicle_table("trailing", 0.2, 0.6, 0.0, number(TRAILING_MASS), table=table) + "\n"
            + vehicle_table("leading", 0.2, 0.6, number(COHESION_AZIMUTH), number(TRAILING_MASS * ratio),
                            table=table))


def controller_vehicles(gain: float, gamma0: float = PAPER_GAMMA0, table: str = "vehicle", number=_fmt,
                        passive_mass: float | None = TRAILING_MASS) -> str:
    """The controlled leading car (tilt controller, gain A, ``gamma0`` in
    degrees) and the passive trailing car of the controller experiment
    (paper Fig. 8); ``number`` writes the masses, azimuth, gain and gamma0;
    ``passive_mass`` None leaves the passive car at its preset's mass."""
    return (vehicle_table("controlled", 0.15, 0.6, number(CONTROLLER_AZIMUTH), number(CONTROLLED_MASS),
                          table=table)
            + f"""
[{table}.controller]
kind = "tilt"
gain = {number(gain)}
v0 = 0.15
gamma0 = {number(gamma0)}

"""
            + vehicle_table("passive", 0.11, 0.4, 0.0, None if passive_mass is None else number(passive_mass),
                            table=table))


def membrane_table(slope: str = "tilt", sheet: str = SHEET, green: str = "exact") -> str:
    """The ``[membrane]`` table of the two-vehicle presets: the sheet preset,
    the slope model ("tilt" or "height-profile") and the Green's function
    ("exact", or "disc" for the flat disc's images; docs/membrane.md)."""
    return f'[membrane]\npreset = "{sheet}"\nslope = "{slope}"\n' + ("" if green == "exact" else f'green = "{green}"\n')


def cohesion_text(ratio: float, coupled: bool = True, duration: float = 30.0, slope: str = "tilt",
                  sheet: str = SHEET, green: str = "exact") -> str:
    """The TOML of the two-vehicle cohesion experiment for mass ratio m21
    (``slope``, ``green``: the membrane's slope model and Green's function;
    ``sheet``: its preset, the paper's flat sheet unless given)."""
    name = f"cohesion-m21-{ratio:.2f}" + ("" if coupled else "-uncoupled")
    return f"""\
# rubbersheet preset {name}
# Two-vehicle cohesion (paper: "Attraction and cohesion dynamics in a two vehicle
# system", Fig. 7): both cars at r = 0.6 m, {COHESION_AZIMUTH:g} degrees apart, heading 90 degrees,
# 0.2 m/s; the leading car m21 = {ratio:g} times the trailing car's {TRAILING_MASS} kg.
# {"Coupled through the sheet; touching cars go on as one rigid pair." if coupled else
   "Coupling off: each car alone on the sheet (the paper's independent runs)."}
{membrane_table(slope, sheet, green)}
{cohesion_vehicles(ratio)}
[run]
duration = {_fmt(duration)}
sample_rate = 120.0
rtol = 1e-9
coupled = {"true" if coupled else "false"}
contact = "cohere"
"""


def matched_gamma0(slope: str = "tilt", green: str = "exact") -> float:
    """The model's tilt (degrees) of the controlled car at the controller
    experiment's start: the gamma0 that gives v(0) = v0 (``slope``,
    ``green``: the membrane's slope model and Green's function)."""
    from ..physics.membrane import Membrane
    from ..physics.vehicle import Vehicle

    sheet = Membrane.preset(SHEET, slope=slope, green=green)
    lead = Vehicle.preset("paper-heavy", mass=CONTROLLED_MASS)
    trail = Vehicle.preset("paper-heavy", mass=TRAILING_MASS)
    phi = math.radians(CONTROLLER_AZIMUTH)
    grad = sheet.vehicle_tilt_gradients([(0.6 * math.cos(phi), 0.6 * math.sin(phi)), (0.4, 0.0)],
                                        [lead.mass, trail.mass], [lead.radius, trail.radius])
    return math.degrees(math.atan(math.hypot(*grad[0])))


def controller_text(gain: float, gamma0: float | None = None, duration: float = 60.0,
                    slope: str = "tilt", green: str = "exact") -> str:
    """The TOML of the controller experiment for gain A; ``gamma0`` in degrees
    (None: the paper's 15 degrees); ``slope``, ``green``: the membrane's
    slope model and Green's function."""
    matched = gamma0 is not None
    gamma0 = PAPER_GAMMA0 if gamma0 is None else gamma0
    name = f"controller-{'matched-' if matched else ''}A{gain:g}"
    return f"""\
# rubbersheet preset {name}
# Tilt controller (paper: "Controlling cohesion between multiple vehicles", Fig. 8):
# the controlled leading car, v = v0 (1 + A (gamma - gamma0) / gamma0), A = {gain:g},
# v0 = 0.15 m/s, gamma0 = {gamma0:.6g} degrees{" (the model's tilt at the start)" if matched else " (the paper's)"},
# at r = 0.6 m and azimuth {CONTROLLER_AZIMUTH:g} degrees; the passive trailing car at
# r = 0.4 m, 0.11 m/s; both heading 90 degrees. The run stops at contact.
{membrane_table(slope, green=green)}
{controller_vehicles(gain, gamma0)}
[run]
duration = {_fmt(duration)}
sample_rate = 120.0
rtol = 1e-9
coupled = true
contact = "stop"
"""


SWARM_LIGHT_MASS = 5e-5     # kg: a 50 mg micro-robot
SWARM_HEAVY_MASS = 1e-3     # kg: the example, 1 g


def swarm_text(count: int, duration: float = 60.0, mass: float = SWARM_LIGHT_MASS) -> str:
    """The TOML of a swarm of micro-robots (the benchmark's 60 s runs)."""
    heavy = mass >= SWARM_HEAVY_MASS
    return f"""\
# rubbersheet preset swarm-{"heavy-" if heavy else ""}{count}
# {count} micro-robots ({mass * 1e3:g} g, R_v = 2 mm, L_c = 0.4 mm: C = 0.074 like the heavy car)
# on concentric rings, each at its circular-orbit speed in the sheet they load together.
# Contacts do not end the run and are not resolved (stop_on has no "contact": touching
# vehicles pass over each other); "cohere" restarts the integrator at every contact,
# which thousands of contacts make impractical (docs/many-vehicles.md).
[membrane]
preset = "{SHEET}"

[swarm]
count = {count}
mass = {_fmt(mass)}
radius = 0.002
com_offset = 0.0004
speed = "circular"
r_min = 0.05
r_max = 1.1
arrangement = "rings"
heading0 = 90.0

[run]
duration = {_fmt(duration)}
sample_rate = 1.0
rtol = 1e-6
coupled = true
stop_on = ["cap", "frame"]
"""


_PATTERNS = (
    (re.compile(r"cohesion-m21-(\d+(?:\.\d+)?)"), lambda m: cohesion_text(_number(m[1]))),
    (re.compile(r"cohesion-m21-(\d+(?:\.\d+)?)-uncoupled"),
     lambda m: cohesion_text(_number(m[1]), coupled=False)),
    (re.compile(r"controller-A(\d+(?:\.\d+)?)"), lambda m: controller_text(_number(m[1]))),
    (re.compile(r"controller-matched-A(\d+(?:\.\d+)?)"),
     lambda m: controller_text(_number(m[1]), matched_gamma0())),
    (re.compile(r"swarm-(\d+)"), lambda m: swarm_text(int(m[1]))),
    (re.compile(r"swarm-heavy-(\d+)"), lambda m: swarm_text(int(m[1]), mass=SWARM_HEAVY_MASS)),
)


def preset_names() -> list[str]:
    """The listed presets (the families accept other numbers too)."""
    names = [f"cohesion-m21-{r:.2f}" for r in COHESION_RATIOS]
    names += [f"cohesion-m21-{r:.2f}-uncoupled" for r in COHESION_RATIOS]
    names += [f"controller-A{g:g}" for g in CONTROLLER_GAINS]
    names += [f"controller-matched-A{g:g}" for g in CONTROLLER_GAINS]
    names += [f"swarm-{c}" for c in SWARM_COUNTS] + [f"swarm-heavy-{c}" for c in SWARM_COUNTS]
    return names


FAMILIES = {
    "cohesion-m21-<ratio>": "two cars, the leading one <ratio> times heavier, 30 s; touching cars cohere "
                            "(paper Fig. 7)",
    "cohesion-m21-<ratio>-uncoupled": "the same, each car alone on the sheet (the paper's independent runs)",
    "controller-A<gain>": "tilt-controlled leading car with gain A, the paper's gamma0 = 15 deg, 60 s "
                          "(paper Fig. 8)",
    "controller-matched-A<gain>": "the same with gamma0 = the model's tilt at the start (v(0) = v0)",
    "swarm-<count>": "<count> 50 mg micro-robots (R_v = 2 mm) on rings at circular-orbit speeds, 60 s "
                     "(contacts pass)",
    "swarm-heavy-<count>": "the same with 1 g robots (they load the sheet 16 times its own mass at 10^4)",
}


def preset_text(name: str) -> str:
    """The TOML text of a preset; ValueError naming the presets for an unknown name."""
    for pattern, build in _PATTERNS:
        m = pattern.fullmatch(name)
        if m:
            return build(m)
    from .scenario import did_you_mean

    raise ValueError(f"preset = {name!r} is not allowed: choose one of {', '.join(FAMILIES)} "
                     f"(for example {', '.join(preset_names()[::4])}); "
                     "rubbersheet simulate --list-presets lists them" + did_you_mean(name, preset_names()))


def load_preset(name: str):
    """The validated :class:`~rubbersheet.io.scenario.Scenario` of a preset."""
    from .scenario import parse

    return parse(preset_text(name), f"<preset {name}>")
