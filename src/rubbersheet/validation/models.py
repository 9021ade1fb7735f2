"""The models that `rubbersheet validate` scores: a slope model and the cars'
parameters, with any calibrated values on top (docs/validation.md).

A :class:`Model` builds the sheets and cars every measure uses, so one model
reaches every claim the same way: the single-car measures through
:meth:`Model.sheet` and :meth:`Model.car`, the two-car experiments through
:meth:`Model.scenario_text`, which adds the same overrides to the preset
scenarios' vehicle tables.
"""

from __future__ import annotations

import dataclasses
import re

from ..physics.membrane import SLOPE_MODELS, Membrane
from ..physics.speed import BUILTIN_LAWS
from ..physics.vehicle import PAPER_COMPLIANCE, VEHICLE_PRESETS, Vehicle


@dataclasses.dataclass(frozen=True)
class Model:
    """One model of the car and the sheet.

    Parameters
    ----------
    name : str
        What the scorecard calls it.
    slope : str
        The membrane's slope model (docs/membrane.md).
    green : str
        The membrane's Green's function: ``"exact"`` (the annulus, with the
        cap) or ``"disc"`` (the flat disc's images, as the paper writes its
        heights, eq. analSlnMem).
    parameters : tuple of (str, float)
        Overrides ``"CAR.FIELD"`` (a vehicle preset and one of its fields, SI
        units), e.g. ``("paper-light.com_offset", 0.005)``.
    description : str
    chassis : bool
        The cars sense and report the tilt of their rigid body on three
        contacts (physics.chassis, :func:`~rubbersheet.physics.chassis.paper_chassis`;
        a scenario's ``chassis = "paper"``) instead of the sheet's under their
        centre: the tilt measures read the body's exact pose, the tilt
        controllers the engine's sensed tilt. The turning law keeps the
        sheet's slope.
    """

    name: str
    slope: str = "tilt"
    parameters: tuple = ()
    description: str = ""
    green: str = "exact"
    chassis: bool = False

    def __post_init__(self):
        if self.slope not in SLOPE_MODELS:
            raise ValueError(f"slope = {self.slope!r} is not allowed: choose one of {', '.join(SLOPE_MODELS)}")
        for key, _ in self.parameters:
            car, _, field = key.partition(".")
            fields = {f.name for f in dataclasses.fields(Vehicle)}
            if car not in VEHICLE_PRESETS or field not in fields:
                raise ValueError(f"parameter = {key!r} is not allowed: write CAR.FIELD with CAR one of "
                                 f"{', '.join(VEHICLE_PRESETS)} and FIELD one of {', '.join(sorted(fields))}")

    def overrides(self, car: str) -> dict:
        """The fields this model sets on the vehicle preset ``car``."""
        return {key.partition(".")[2]: value for key, value in self.parameters if key.partition(".")[0] == car}

    def sheet(self, preset: str) -> Membrane:
        return Membrane.preset(preset, slope=self.slope, green=self.green)

    def car(self, preset: str, **fields) -> Vehicle:
        """The vehicle preset with this model's overrides, then ``fields``."""
        return Vehicle.preset(preset, **{**self.overrides(preset), **fields})

    def with_parameters(self, values: dict, name: str | None = None) -> "Model":
        merged = {**dict(self.parameters), **values}
        return dataclasses.replace(self, name=name or self.name, parameters=tuple(sorted(merged.items())))

    def scenario_text(self, text: str) -> str:
        """A scenario's TOML with this model's slope and overrides: each
        ``[[vehicle]]`` table naming a preset gets the fields it does not set
        itself, and the ``[membrane]`` table the slope model. With
        :attr:`chassis`, the cars whose controller reads the tilt get
        ``chassis = "paper"``; a constant-speed car's path does not depend on
        it, and the heavier cars of the cohesion runs would tip over on the
        paper's chassis (docs/dynamics.md)."""
        text = re.sub(r'(?m)^(slope|green) = "[^"]*"\n', "", text)
        text = re.sub(r'(?m)^(\[membrane\]\n)', f'\\1slope = "{self.slope}"\ngreen = "{self.green}"\n', text)
        tables = re.split(r"(?m)^(?=\[)", text)
        out = []
        for k, table in enumerate(tables):
            match = re.search(r'(?m)^preset = "([^"]+)"$', table)
            if table.startswith("[[") and match:
                present = set(re.findall(r"(?m)^(\w+) = ", table))
                reads_tilt = _reads_tilt(tables[k + 1] if k + 1 < len(tables) else "")
                fields = {**self.overrides(match.group(1)), **({"chassis": "paper"} if self.chassis and reads_tilt
                                                                 else {})}
                extra = "".join(f"{field} = {_toml(value)}\n" for field, value in fields.items()
                                if field not in present)
                table = table[:match.end() + 1] + extra + table[match.end() + 1:]
            out.append(table)
        return "".join(out)


MODELS = {
    "default": Model("default", "tilt", description="rubbersheet's default: the tilt of the loaded sheet under "
                     "the car (its own dent counted once), constant speed"),
    "height-profile": Model("height-profile", "height-profile",
                            description="the gradient of the car's height z_i(r_i) on the exact annulus"),
    "paper-procedure": Model("paper-procedure", "height-profile", green="disc",
                             description="the paper's own procedure: the flat disc's images for the heights "
                             "(eq. analSlnMem, S9) on the capped sheet too, and the gradient of the car's "
                             "height z_i(r_i)"),
    "motor": Model("motor", "tilt", tuple((f"{car}.drive_compliance", value) for car, value in
                                          sorted(PAPER_COMPLIANCE.items())),
                   description="the default with the cars' motors slowing under load, v = v0 - kappa s, "
                   "kappa = (dv/dF) m g from the gearmotors' torque-speed lines (docs/dynamics.md)"),
    "rigid-imu": Model("rigid-imu", "tilt", chassis=True,
                       description="the default, with the cars sensing the tilt of their rigid body on three "
                       "contacts (the body's plane through the wheels' and the caster's heights, the centre "
                       "of mass leaning on the soft sheet; docs/dynamics.md): the tilt measures and the tilt "
                       "controller read it, the turning law keeps the sheet's slope"),
}
MODELS["motor-rigid-imu"] = dataclasses.replace(
    MODELS["motor"], name="motor-rigid-imu", chassis=True,
    description="both options of the car the paper built: the motors slowing under load (motor) and the "
    "cars sensing their rigid body's tilt (rigid-imu)")


def _reads_tilt(table: str) -> bool:
    """Whether a scenario's table is a vehicle's controller whose built-in law
    reads the tilt (physics.speed.BUILTIN_LAWS)."""
    header = table.split("\n", 1)[0]
    kind = re.search(r'(?m)^kind = "([^"]+)"$', table)
    return header.endswith(".controller]") and kind is not None and _LAW_READS_TILT.get(kind.group(1), False)


_LAW_READS_TILT = {name: reads for name, _, reads in BUILTIN_LAWS}


def _toml(value) -> str:
    """A scenario value as TOML: a string quoted, a number as Python writes it."""
    return f'"{value}"' if isinstance(value, str) else repr(value)


def model(name: str) -> Model:
    """The named model (see :data:`MODELS`)."""
    if name not in MODELS:
        raise ValueError(f"model = {name!r} is not allowed: choose one of {', '.join(MODELS)}")
    return MODELS[name]
