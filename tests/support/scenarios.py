"""Small scenario files the tests share: the paper's D = 13.9 cm sheet with
the heavy car at r0 0.6 m heading 90 deg, and for two cars the light one at
r0 0.9 m, phi0 180 deg, heading 80 deg."""

HEAVY = """
[membrane]
preset = "paper-D13.9"

[[vehicle]]
name = "{name}"
preset = "paper-heavy"
speed = 0.2
r0 = 0.6
heading0 = 90.0
"""

LIGHT = """
[[vehicle]]
name = "b"
preset = "paper-light"
speed = 0.2
r0 = 0.9
phi0 = 180.0
heading0 = 80.0
"""


def _run(duration: float, sample_rate) -> str:
    rate = "" if sample_rate is None else f"sample_rate = {sample_rate!r}\n"
    return f"\n[run]\nduration = {duration!r}\n{rate}"


def one_car(duration: float, sample_rate=None, name: str = "a") -> str:
    """The heavy car alone, named ``name``, for ``duration`` s (``sample_rate`` Hz, default the scenario's)."""
    return HEAVY.format(name=name) + _run(duration, sample_rate)


def two_cars(duration: float, sample_rate=None) -> str:
    """The heavy and the light car, coupled, for ``duration`` s."""
    return HEAVY.format(name="a") + LIGHT + _run(duration, sample_rate)
