"""Speed laws: how fast a vehicle drives, given the time and its tilt.

A speed law is a small object with a compiled ``kernel(t, tilt, p) -> v``
(numba ``@njit``; ``t`` in s, ``tilt`` in rad, ``v`` in m/s) and the parameter
values ``p`` it reads. The engine passes ``p`` as the vehicle's
``SPEED_PARAMS`` floats (engine/layout.py): the law's own parameters first
(``p[0]`` the nominal speed), zeros, then the motor limits in the last two
slots, ``p[LOW]`` and ``p[HIGH]`` (m/s). Pass your own:

>>> import numba
>>> @numba.njit
... def slow_start(t, tilt, p):
...     return p[0] * min(1.0, t / p[1])
>>> law = SpeedLaw(slow_start, (0.2, 5.0))   # 0.2 m/s reached after 5 s

Motor limits (docs/dynamics.md, "Motor limits"): every law's speed is
clipped to ``[min_speed, max_speed]`` inside its kernel (the built-in kernels
clip themselves; a user kernel is wrapped by :func:`limited`). The defaults:

* ``max_speed = max(0.32 m/s, v0)``: 0.32 m/s is the top speed of the
  paper's gearmotor (Pololu 120:1, 120 RPM on 4 cm wheels; paper, Materials
  and methods); a car set faster than that is taken to have a motor that
  reaches its own setting.
* ``min_speed = 0.05 v0`` (``MIN_SPEED_FRACTION``): the motors do not
  reverse, and the turning rate ``C g |grad z| / v`` has no limit as
  ``v -> 0``.

The tabulated law :func:`table` (v = v0 g(gamma), cubic Hermite between knots
with monotone Fritsch-Carlson slopes) is what ``rubbersheet design``
programs (docs/spacetime.md, "Programming a Schwarzschild analog").
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Optional

import numba as nb
import numpy as np
from numba.extending import overload

from .membrane import _finite, _require

MAX_KNOTS = 16                      # knots of a tabulated speed law
SPEED_PARAMS = 3 * MAX_KNOTS + 4    # v0, n, tilts, g, slopes, then the two limits
LOW, HIGH = SPEED_PARAMS - 2, SPEED_PARAMS - 1
TABLE_TILT, TABLE_VALUE, TABLE_SLOPE = 2, 2 + MAX_KNOTS, 2 + 2 * MAX_KNOTS
MIN_SPEED_FRACTION = 0.05
PAPER_MOTOR_MAX_SPEED = 0.32        # m/s (paper, Materials and methods)


@nb.njit(cache=True, inline="always")
def clip_speed(v, p):
    """v clipped to the motor limits [p[LOW], p[HIGH]] (m/s)."""
    return min(max(v, p[LOW]), p[HIGH])


@nb.njit(cache=True)
def constant_speed(t, tilt, p):
    """v = p[0], within the motor limits."""
    return clip_speed(p[0], p)


@nb.njit(cache=True)
def tilt_controlled_speed(t, tilt, p):
    """v = v0 (1 + A (gamma - gamma0) / gamma0), p = (v0, A, gamma0): the
    paper's IMU controller ("Controlling cohesion between multiple vehicles"),
    within the motor limits."""
    return clip_speed(p[0] * (1.0 + p[1] * (tilt - p[2]) / p[2]), p)


@nb.njit(cache=True)
def hermite(x, p):
    """g(x) of the table in ``p`` (knots ``p[TABLE_TILT:]``, values
    ``p[TABLE_VALUE:]``, slopes ``p[TABLE_SLOPE:]``, ``n = p[1]``): the cubic
    Hermite interpolant between knots, the tangent line beyond the ends."""
    n = int(p[1])
    first, last = p[TABLE_TILT], p[TABLE_TILT + n - 1]
    if x <= first:
        return p[TABLE_VALUE] + p[TABLE_SLOPE] * (x - first)
    if x >= last:
        return p[TABLE_VALUE + n - 1] + p[TABLE_SLOPE + n - 1] * (x - last)
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if p[TABLE_TILT + mid] <= x:
            lo = mid
        else:
            hi = mid
    h = p[TABLE_TILT + hi] - p[TABLE_TILT + lo]
    s = (x - p[TABLE_TILT + lo]) / h
    a, b = 1.0 - s, s
    return ((1.0 + 2.0 * s) * a * a * p[TABLE_VALUE + lo] + s * a * a * h * p[TABLE_SLOPE + lo]
            + b * b * (3.0 - 2.0 * s) * p[TABLE_VALUE + hi] - b * b * a * h * p[TABLE_SLOPE + hi])


@nb.njit(cache=True)
def table_speed(t, tilt, p):
    """v = v0 g(gamma), g the cubic Hermite table of :func:`hermite`, within
    the motor limits."""
    return clip_speed(p[0] * hermite(tilt, p), p)


@nb.njit(cache=True, inline="always")
def loaded_speed(v, uphill, droop):
    """The speed (m/s) a car's motor reaches when its law asks for v (m/s) and
    the sheet rises by ``uphill`` (dz/ds along the heading, dimensionless)
    under it: ``v - droop * uphill`` (a DC gearmotor's linear torque-speed
    line, docs/dynamics.md "A motor that slows under load"; ``droop`` in m/s
    per unit slope, :attr:`rubbersheet.physics.vehicle.Vehicle.motor_droop`),
    at least ``MIN_SPEED_FRACTION * v`` (the motors do not reverse). With
    ``droop = 0`` it is v, bit for bit."""
    return max(v - droop * uphill, MIN_SPEED_FRACTION * v)


def default_limits(v0: float) -> tuple:
    """The default motor limits (m/s) for nominal speed v0: (0.05 v0,
    max(0.32 m/s, v0)), justified in the module docstring."""
    return MIN_SPEED_FRACTION * v0, max(PAPER_MOTOR_MAX_SPEED, v0)


def pack(params, min_speed: Optional[float] = None, max_speed: Optional[float] = None) -> np.ndarray:
    """The SPEED_PARAMS floats of a law's parameters: ``params``, zeros, then
    the motor limits (the defaults of :func:`default_limits` where not given)."""
    p = np.zeros(SPEED_PARAMS)
    p[:len(params)] = params
    low, high = default_limits(float(params[0]))
    p[LOW] = low if min_speed is None else min_speed
    p[HIGH] = high if max_speed is None else max_speed
    return p


# The built-in speed laws, in ONE place: (name, kernel, whether it reads the
# tilt). The engine compiles every built-in law into its cached kernels once
# per machine (engine.builtin) and picks one by its index here, the law's
# *kind*; the name is the scenario's controller.kind and the summaries' speed_law.
# A new built-in law is its @njit kernel above, one entry here and its
# constructor below (for scenario files, its keys in io.scenario; docs/architecture.md).
BUILTIN_LAWS = (
    ("constant", constant_speed, False),
    ("tilt", tilt_controlled_speed, True),
    ("table", table_speed, True),
)
LAW_NAMES = tuple(name for name, _, _ in BUILTIN_LAWS)
BUILT_IN = tuple(kernel for _, kernel, _ in BUILTIN_LAWS)
READS_TILT = tuple(reads for _, _, reads in BUILTIN_LAWS)
_LIMITED: dict = {}


def limited(kernel: Callable) -> Callable:
    """A user kernel clipped to the motor limits (compiled once per kernel)."""
    if kernel in BUILT_IN or kernel in _LIMITED.values():
        return kernel
    if kernel not in _LIMITED:
        @nb.njit
        def clipped(t, tilt, p):
            return clip_speed(kernel(t, tilt, p), p)
        _LIMITED[kernel] = clipped
    return _LIMITED[kernel]




def builtin_kind(kernel) -> int:
    """The kind (index in ``BUILTIN_LAWS``) of a built-in kernel; -1 for any other."""
    for kind, builtin in enumerate(BUILT_IN):
        if kernel is builtin:
            return kind
    return -1


def _dispatch(k):
    """Compiled ``speed(kind, t, tilt, p)``: the chain of built-in laws from kind k on."""
    kernel = BUILT_IN[k]
    if k == len(BUILT_IN) - 1:
        def impl(kind, t, tilt, p):
            return kernel(t, tilt, p)
    else:
        rest = nb.njit(inline="always")(_dispatch(k + 1))

        def impl(kind, t, tilt, p):
            if kind == k:
                return kernel(t, tilt, p)
            return rest(kind, t, tilt, p)
    return impl


def builtin_speed(kind, t, tilt, p):
    """v of the built-in law of the given kind (compiled: a branch per law)."""
    return BUILT_IN[kind](t, tilt, p)


@overload(builtin_speed, inline="always")
def _builtin_speed(kind, t, tilt, p):
    return _dispatch(0)


@dataclasses.dataclass(frozen=True)
class SpeedLaw:
    """A compiled speed law, its parameters (``p[0]`` is the nominal speed
    v0, m/s) and the motor limits ``min_speed``, ``max_speed`` (m/s; defaults
    in the module docstring). ``kernel`` is the limited kernel the engine runs
    (:func:`limited`)."""

    kernel: Callable
    params: tuple
    min_speed: Optional[float] = None
    max_speed: Optional[float] = None

    def __post_init__(self):
        params = tuple(_finite(f"params[{k}]", v) for k, v in enumerate(self.params))
        _require("params", list(params), 1 <= len(params) <= LOW,
                 f"give 1 to {LOW} numbers, the first the nominal speed (m/s)")
        _require("speed", params[0], params[0] > 0, "must be > 0 (m/s)")
        low, high = default_limits(params[0])
        low = low if self.min_speed is None else _finite("min_speed", self.min_speed)
        high = high if self.max_speed is None else _finite("max_speed", self.max_speed)
        _require("min_speed", low, low > 0, "must be > 0 (m/s): the motors do not reverse")
        _require("max_speed", high, high > low, f"must be > min_speed = {low:g} (m/s)")
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "min_speed", low)
        object.__setattr__(self, "max_speed", high)
        object.__setattr__(self, "kernel", limited(self.kernel))

    @property
    def packed(self) -> np.ndarray:
        """The SPEED_PARAMS floats the engine passes to the kernel: the
        parameters, zeros, then min_speed and max_speed."""
        return pack(self.params, self.min_speed, self.max_speed)

    @property
    def padded(self) -> tuple:
        """:attr:`packed` as a tuple of floats."""
        return tuple(float(x) for x in self.packed)

    @property
    def nominal_speed(self) -> float:
        return self.params[0]

    @property
    def limits(self) -> tuple:
        """(min_speed, max_speed) in m/s."""
        return self.min_speed, self.max_speed

    def __call__(self, t, tilt):
        """Evaluate in Python (for checks and plots), limits applied."""
        return float(self.kernel(float(t), float(tilt), self.packed))

    def speeds(self, tilt, t=0.0) -> np.ndarray:
        """v at each tilt (rad) of an array (m/s)."""
        p = self.packed
        return np.array([self.kernel(float(t), float(x), p) for x in np.ravel(tilt)]).reshape(np.shape(tilt))


def _limits(min_speed, max_speed) -> dict:
    return dict(min_speed=min_speed, max_speed=max_speed)


def constant(speed: float, *, min_speed: Optional[float] = None, max_speed: Optional[float] = None) -> SpeedLaw:
    """Constant speed (m/s), within the motor limits."""
    return SpeedLaw(constant_speed, (speed,), **_limits(min_speed, max_speed))


def tilt_controller(v0: float, gain: float, gamma0: float, *, min_speed: Optional[float] = None,
                    max_speed: Optional[float] = None) -> SpeedLaw:
    """The paper's tilt controller: v0 (m/s), gain A (>= 0), gamma0 (rad, > 0)."""
    gain, gamma0 = _finite("gain", gain), _finite("gamma0", gamma0)
    _require("gain", gain, 0 <= gain <= 100, "must lie in [0, 100]")
    _require("gamma0", gamma0, 0 < gamma0 < math.pi / 2, "must lie in (0, pi/2) rad, i.e. (0, 90) degrees")
    return SpeedLaw(tilt_controlled_speed, (v0, gain, gamma0), **_limits(min_speed, max_speed))


# -- the tabulated law ------------------------------------------------------------

def monotone_slopes(x, y, slopes=None) -> np.ndarray:
    """Slopes dy/dx at the knots that make the cubic Hermite interpolant
    monotone wherever the data are (Fritsch & Carlson 1980, SIAM J. Numer.
    Anal. 17, 238): start from ``slopes`` (default: the mean of the
    neighbouring secants, one-sided at the ends), set them to zero at local
    extrema of the data and beside flat intervals, and scale each interval's
    pair into the circle alpha^2 + beta^2 <= 9."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    delta = np.diff(y) / np.diff(x)
    if slopes is None:
        d = np.concatenate([[delta[0]], 0.5 * (delta[:-1] + delta[1:]), [delta[-1]]])
    else:
        d = np.array(slopes, dtype=float)
    interior = np.concatenate([[False], delta[:-1] * delta[1:] <= 0, [False]])
    d[interior] = 0.0
    for k, dk in enumerate(delta):
        if dk == 0.0:
            d[k] = d[k + 1] = 0.0
            continue
        a, b = d[k] / dk, d[k + 1] / dk
        if a < 0:
            d[k], a = 0.0, 0.0
        if b < 0:
            d[k + 1], b = 0.0, 0.0
        if a * a + b * b > 9.0:
            tau = 3.0 / math.hypot(a, b)
            d[k], d[k + 1] = tau * a * dk, tau * b * dk
    return d


def table(tilts, relative_speeds, v0: float, *, slopes=None, min_speed: Optional[float] = None,
          max_speed: Optional[float] = None) -> SpeedLaw:
    """The tabulated law v = v0 g(gamma).

    Parameters
    ----------
    tilts : array
        gamma at the knots (rad), strictly increasing, in [0, pi/2); 2 to
        ``MAX_KNOTS`` of them.
    relative_speeds : array
        g at the knots (v / v0, dimensionless, > 0).
    v0 : float
        The nominal speed (m/s).
    slopes : array, optional
        dg/dgamma at the knots (1/rad); default from the data. Either way
        they pass :func:`monotone_slopes`, so the law is C1 and monotone
        between knots where the table is.
    min_speed, max_speed : float, optional
        The motor limits (m/s).
    """
    x = np.asarray(tilts, dtype=float).ravel()
    g = np.asarray(relative_speeds, dtype=float).ravel()
    _require("tilts", [float(v) for v in x], 2 <= x.size <= MAX_KNOTS, f"give 2 to {MAX_KNOTS} knots")
    _require("relative_speeds", [float(v) for v in g], g.size == x.size, f"give one per tilt ({x.size})")
    _require("tilts", [round(math.degrees(v), 9) for v in x], bool(np.all(np.isfinite(x))) and x[0] >= 0 and x[-1] < math.pi / 2
             and bool(np.all(np.diff(x) > 0)), "(degrees) must increase strictly within [0, 90)")
    _require("relative_speeds", [float(v) for v in g], bool(np.all(np.isfinite(g)) and np.all(g > 0)), "must be > 0")
    if slopes is not None:
        slopes = np.asarray(slopes, dtype=float).ravel()
        _require("slopes", [float(v) for v in slopes], slopes.size == x.size and bool(np.all(np.isfinite(slopes))),
                 f"give one finite number per tilt ({x.size})")
    d = monotone_slopes(x, g, slopes)
    n = x.size
    params = np.zeros(TABLE_SLOPE + MAX_KNOTS)
    params[0], params[1] = v0, n
    params[TABLE_TILT:TABLE_TILT + n] = x
    params[TABLE_VALUE:TABLE_VALUE + n] = g
    params[TABLE_SLOPE:TABLE_SLOPE + n] = d
    return SpeedLaw(table_speed, tuple(float(v) for v in params), **_limits(min_speed, max_speed))


def table_knots(law: SpeedLaw) -> tuple:
    """(tilts (rad), relative speeds, slopes (1/rad)) of a tabulated law."""
    if law.kernel is not table_speed:
        raise ValueError("law is not allowed: not a tabulated speed law (speed.table)")
    p = law.packed
    n = int(p[1])
    return (p[TABLE_TILT:TABLE_TILT + n].copy(), p[TABLE_VALUE:TABLE_VALUE + n].copy(),
            p[TABLE_SLOPE:TABLE_SLOPE + n].copy())


def describe(law: SpeedLaw) -> dict:
    """The law's kind, nominal speed and limits (m/s), for summaries."""
    kind = LAW_NAMES[BUILT_IN.index(law.kernel)] if law.kernel in BUILT_IN else "custom"
    return dict(kind=kind, v0=law.nominal_speed, min_speed=law.min_speed, max_speed=law.max_speed)
