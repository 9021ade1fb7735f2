"""The Python API: what ``import rubbersheet as rs`` offers.

Thin wrappers over the layers (docs/architecture.md), for a caller who wants
one import: :func:`simulate` (engine.simulate.simulate with starts in
degrees, one car broadcast over many starts, or a scenario), :class:`Run`
(the engine's run with its Dataset, summary and apsides table),
:func:`sweep` (sweep.run.run_sweep), :func:`validate` and :func:`predict`
(the paper's claims and the predictions, validation), :func:`analyze` (io.mocap,
analysis.prepare and analysis.apsides.measure_orbit on recordings or runs)
and :func:`load_scenario` (io.scenario, io.presets). SI units and radians in
what they return; degrees at the boundary (``*_deg`` parameters), as in
scenario files.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import NamedTuple, Optional, Sequence

import numpy as np

from ..engine.simulate import Run as EngineRun
from ..engine.simulate import polar_starts

__all__ = ["Run", "TrackAnalysis", "analyze", "load_scenario", "polar_starts", "predict", "run_spec", "simulate",
           "sweep", "validate"]

DEFAULT_SPEED = 0.2  # m/s: the engine's constant speed when none is given


@dataclasses.dataclass
class Run(EngineRun):
    """An engine run (:class:`rubbersheet.engine.simulate.Run`: ``times`` (s),
    ``states`` (x, y (m), heading (rad)), ``observed`` (z (m), speed (m/s),
    tilt (rad)), ``apsides``, ...) that knows what :func:`simulate` was
    asked: the vehicles' ``names``, the ``duration`` (s), their speed laws
    ``speeds`` and the scenario's TOML text (``""`` without a scenario).
    """

    names: list = dataclasses.field(default_factory=list)
    duration: float = math.nan
    speeds: Optional[list] = None
    scenario_text: str = ""

    @classmethod
    def of(cls, run: EngineRun, names, duration: float, speeds=None, scenario_text: str = "") -> "Run":
        """The engine's ``run`` with what it was asked."""
        fields = {f.name: getattr(run, f.name) for f in dataclasses.fields(EngineRun)}
        return cls(**fields, names=[str(n) for n in names], duration=float(duration),
                   speeds=None if speeds is None else list(speeds), scenario_text=scenario_text)

    def trajectory(self):
        """The run as an :class:`rubbersheet.io.trajectory.Trajectory` (no xarray)."""
        from ..io.trajectory import Trajectory

        return Trajectory.from_run(self, self.names, self.scenario_text)

    def to_dataset(self):
        """The xarray Dataset of the run: the one ``rubbersheet simulate``
        writes as NetCDF (coordinates ``time`` (s), ``vehicle``; ``x``, ``y``,
        ``z`` (m), ``heading`` (rad), ``speed`` (m/s), ``tilt`` (rad))."""
        return self.trajectory().to_dataset()

    def to_netcdf(self, path) -> Path:
        """Write the run to NetCDF (atomically), as ``rubbersheet simulate`` does; returns the path."""
        from ..io.trajectory import write_netcdf

        return Path(write_netcdf(self.trajectory(), path))

    def summary(self) -> dict:
        """The JSON summary of ``rubbersheet simulate --json`` for this run
        (analysis.summary.summarize, with the citation): per vehicle
        ``outcome``, ``t_end`` (s), ``r_final``, ``r_min``, ``r_max`` (m),
        ``n_periapsides``, ``precession_deg`` (degrees per radial period) and
        the speed law's entries; ``output`` is ``""`` (no file written; the
        command's ``figure`` and ``files`` are not in it)."""
        from ..analysis.summary import summarize
        from ..io.citation import with_citation

        return with_citation(summarize(self, self.names, self.duration, speeds=self.speeds))


def _speed_laws(speed, n: int) -> list:
    """One SpeedLaw per run from None (DEFAULT_SPEED), a number (m/s), a
    SpeedLaw, or a sequence of those of length n."""
    from ..physics import speed as speed_laws

    def law(value, where):
        if isinstance(value, speed_laws.SpeedLaw):
            return value
        if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0:
            return speed_laws.constant(float(value))
        raise ValueError(f"{where} = {value!r} is not allowed: give a speed (m/s, > 0) or a SpeedLaw "
                         "(rubbersheet.physics.speed)")

    if speed is None:
        return [speed_laws.constant(DEFAULT_SPEED)] * n
    if isinstance(speed, (list, tuple, np.ndarray)):
        if len(speed) != n:
            raise ValueError(f"speed has {len(speed)} entries: give one speed, or one per run ({n})")
        return [law(v, f"speed[{k}]") for k, v in enumerate(speed)]
    return [law(speed, "speed")] * n


def _no_radians(options: dict) -> None:
    """A ValueError for start angles given without their unit (``heading0``,
    ``phi0``: radians or degrees?), naming the parameter that takes degrees."""
    for name in ("heading0", "phi0", "heading", "phi"):
        if name in options:
            value = options[name]
            hint = (f" ({value!r} rad is {abs(value) / (2 * math.pi):.1f} turns: degrees meant?)"
                    if isinstance(value, (int, float)) and abs(value) > 2 * math.pi else "")
            raise ValueError(f"{name} = {value!r} is not allowed{hint}: rubbersheet.simulate takes start "
                             f"angles in degrees, {name.rstrip('0')}0_deg=...; for lab-frame states in "
                             "radians pass initial=[(x, y, psi), ...]")


def simulate(sheet, cars=None, *, r0=None, phi0_deg=None, heading0_deg=None, duration: Optional[float] = None,
             speed=None, coupled: Optional[bool] = None, names: Optional[Sequence[str]] = None,
             initial=None, **options) -> Run:
    """Drive cars on a membrane, or run a scenario.

    Parameters
    ----------
    sheet : Membrane, a field of rubbersheet.engine.fields, or Scenario
        The sheet (wrapped in engine.fields.MembraneField), or a scenario
        (:func:`load_scenario`): then nothing else is given and the run is
        the one ``rubbersheet simulate`` makes of it.
    cars : Vehicle or sequence of Vehicle
        One Vehicle: the same car at every start, each run alone on the
        sheet (``coupled=False``: N independent runs in one batch; one
        start runs as one system, as ``rubbersheet simulate`` does). A
        sequence: one car per start, loading the sheet together
        (``coupled=True``).
    r0 : float or array (N,)
        Start radius (m).
    phi0_deg, heading0_deg : float or array (N,), optional
        Start azimuth (degrees, default 0) and heading from the outward
        radial direction (degrees, counter-clockwise positive; default 90:
        moving counter-clockwise), broadcast against ``r0``
        (:func:`~rubbersheet.engine.simulate.polar_starts`).
    duration : float
        Simulated time (s).
    speed : float (m/s), SpeedLaw or sequence of them, optional
        The speed law of every run, or one per run; default a constant 0.2 m/s.
    coupled : bool, optional
        Override the default above.
    names : sequence of str, optional
        The vehicles' names in the Dataset and summary (default ``vehicle0``, ...).
    initial : array (N, 3), optional
        Lab-frame states x (m), y (m), psi (rad) instead of the polar starts.
    options
        The run keys of a scenario's ``[run]`` table (engine.spec.RunOptions,
        docs/scenario.md), with their defaults: ``sample_rate`` (samples per
        second, Hz; 120), ``rtol`` (1e-9), ``atol`` (rtol x 1e-3), ``stop_on``
        (the events that end a run), ``contact``, ``coupling``,
        ``integrator``, ``max_steps``; and ``progress(fraction)``.

    Returns a :class:`Run`. Raises ValueError for bad input, naming the
    parameter (start angles given as ``heading0``/``phi0`` included: they
    take degrees, as ``heading0_deg``).

    >>> import rubbersheet as rs
    >>> sheet, car = rs.Membrane.preset("paper-D13.9"), rs.Vehicle.preset("paper-heavy")
    >>> runs = rs.simulate(sheet, car, r0=[0.6, 0.8], heading0_deg=90, duration=5.0, sample_rate=10)
    >>> runs.names, runs.states.shape, runs.outcome
    (['vehicle0', 'vehicle1'], (51, 2, 3), ['running', 'running'])
    """
    from ..engine.spec import run
    from ..io.scenario import Scenario

    _no_radians(options)
    if isinstance(sheet, Scenario):
        given = dict(cars=cars, r0=r0, phi0_deg=phi0_deg, heading0_deg=heading0_deg, duration=duration,
                     speed=speed, coupled=coupled, names=names, initial=initial)
        return _simulate_scenario(sheet, [k for k, v in given.items() if v is not None] + sorted(options))
    progress = options.pop("progress", None)
    spec = run_spec(sheet, cars, r0=r0, phi0_deg=phi0_deg, heading0_deg=heading0_deg, duration=duration,
                    speed=speed, coupled=coupled, names=names, initial=initial, **options)
    return Run.of(run(spec, progress), [v.name for v in spec.vehicles], duration, [v.speed for v in spec.vehicles])


def run_spec(sheet, cars, *, r0=None, phi0_deg=None, heading0_deg=None, duration: Optional[float] = None,
             speed=None, coupled: Optional[bool] = None, names: Optional[Sequence[str]] = None,
             initial=None, **options):
    """The :class:`~rubbersheet.engine.spec.RunSpec` :func:`simulate` runs
    for these parameters (the same; a Membrane or field, not a scenario):
    what goes to the engine's front door, :func:`rubbersheet.engine.spec.run`."""
    from ..engine.spec import RunOptions, RunSpec, VehicleSetup

    if duration is None:
        raise ValueError("duration is missing: give the simulated time in seconds, duration=...")
    starts = _starts(r0, phi0_deg, heading0_deg, initial)
    n = len(starts)
    vehicles, together = _cars(cars, n)
    coupled = (together or n == 1) if coupled is None else bool(coupled)
    names = [f"vehicle{k}" for k in range(n)] if names is None else [str(x) for x in names]
    if len(names) != n:
        raise ValueError(f"names has {len(names)} entries: need one per run ({n})")
    setups = tuple(VehicleSetup(name, car, law, math.hypot(x, y), math.atan2(y, x), psi - math.atan2(y, x),
                                state=(x, y, psi))
                   for name, car, law, (x, y, psi) in zip(names, vehicles, _speed_laws(speed, n), starts.tolist()))
    return RunSpec(sheet, setups, RunOptions(duration=duration, coupled=coupled, **_run_options(options)))


def _run_options(options: dict) -> dict:
    """``options`` of :func:`simulate` checked against the run keys it may set."""
    from ..engine.spec import run_keys
    from ..io.scenario import did_you_mean

    allowed = [k for k in run_keys() if k not in ("duration", "coupled", "seed", "trials", "noise_step")]
    for key in options:
        if key not in allowed:
            raise ValueError(f"{key} = {options[key]!r} is not allowed: simulate takes the run options "
                             f"{', '.join(allowed)} and progress" + did_you_mean(key, allowed))
    return options


def _starts(r0, phi0_deg, heading0_deg, initial) -> np.ndarray:
    """The lab-frame starts (N, 3): x (m), y (m), psi (rad)."""
    if initial is not None and (r0, phi0_deg, heading0_deg) != (None, None, None):
        raise ValueError("initial and r0/phi0_deg/heading0_deg are both given: give polar starts "
                         "(r0, phi0_deg, heading0_deg) or lab-frame states (initial), not both")
    if initial is None and r0 is None:
        raise ValueError("r0 is missing: give the start radius (m), or an array of them")
    if initial is not None:
        starts = np.array(initial, dtype=float, ndmin=2)
        if starts.ndim != 2 or starts.shape[1] != 3:
            raise ValueError(f"initial has shape {starts.shape}: must be (N, 3), x (m), y (m), psi (rad)")
        return starts
    return polar_starts(r0, 0.0 if phi0_deg is None else phi0_deg, 90.0 if heading0_deg is None else heading0_deg)


def _cars(cars, n: int) -> tuple[list, bool]:
    """``(one Vehicle per start, whether they were given as a list)``."""
    from ..physics.vehicle import Vehicle

    if isinstance(cars, Vehicle):
        return [cars] * n, False
    if isinstance(cars, (list, tuple)) and cars and all(isinstance(c, Vehicle) for c in cars):
        if len(cars) != n:
            raise ValueError(f"cars has {len(cars)} vehicles and there are {n} starts: give one car per start, "
                             "or one car (then one independent run per start)")
        return list(cars), True
    raise ValueError(f"cars = {cars!r} is not allowed: give a Vehicle or a list of Vehicles "
                     "(rubbersheet.Vehicle.preset('paper-heavy'))")


def _simulate_scenario(scenario, given: list) -> Run:
    """The run of a scenario, as ``rubbersheet simulate`` makes it
    (experiments.runner); ``given``: the names of other parameters passed (refused)."""
    from ..experiments.runner import simulate_scenario

    if given:
        raise ValueError(f"{', '.join(given)}: not allowed with a scenario, which says them itself "
                         "(change the scenario, or pass a Membrane and cars)")
    if scenario.noisy:
        raise ValueError(f"{scenario.source}: a noisy scenario (noise or run.trials > 1) runs as an ensemble: "
                         "use rubbersheet.experiments.runner.run_ensemble, or rubbersheet simulate")
    run, _, _ = simulate_scenario(scenario)
    return Run.of(run, [v.name for v in scenario.vehicles], scenario.duration,
                  [v.speed for v in scenario.vehicles], scenario.text)


def load_scenario(source=None, *, text: Optional[str] = None):
    """A validated scenario (:class:`rubbersheet.io.scenario.Scenario`, SI
    units and radians) from a TOML file (a path, or a name ending in
    ``.toml``), a built-in preset's name (``rubbersheet simulate
    --list-presets``; :mod:`rubbersheet.io.presets`), or TOML ``text``.
    Raises ValueError naming the key, the value and what is allowed (a
    misspelled name: the nearest valid one).

    >>> import rubbersheet as rs
    >>> s = rs.load_scenario("cohesion-m21-1.37")
    >>> [v.name for v in s.vehicles], s.duration, round(s.vehicles[0].heading0, 6)
    (['trailing', 'leading'], 30.0, 1.570796)
    """
    from ..io import presets, scenario

    if (source is None) == (text is None):
        raise ValueError("give a scenario file or preset name, or text=..., one of them")
    if text is not None:
        return scenario.parse(text)
    path = Path(source)
    if isinstance(source, Path) or path.suffix == ".toml" or path.exists():
        return scenario.load(path)
    return presets.load_preset(str(source))


def sweep(spec, output, *, scheduler=None, resume: bool = False, yes: bool = False,
          chunk_size: Optional[int] = None, progress=False):
    """Run a sweep (:func:`rubbersheet.sweep.run_sweep`) and write ``output`` (NetCDF).

    ``spec``: a :class:`rubbersheet.sweep.Sweep`, a sweep file's path, the
    TOML text of one (docs/sweeps.md), or a preset's name (``fig2c``, ...;
    ``rubbersheet sweep --list-presets``). The other parameters are
    ``run_sweep``'s (``scheduler``: None for this process, ``"local:N"``,
    ``"tcp://HOST:PORT"``). Returns its :class:`~rubbersheet.sweep.SweepResult`,
    whose ``dataset`` has one dimension per axis (angles in degrees, as in
    the sweep file; precession_deg in degrees per radial period).

    >>> import rubbersheet as rs, tempfile, pathlib
    >>> text = '''
    ... [base.membrane]
    ... preset = "paper-D13.9"
    ... [[base.vehicle]]
    ... name = "heavy"
    ... preset = "paper-heavy"
    ... speed = 0.2
    ... r0 = 0.6
    ... [base.run]
    ... duration = 5.0
    ... sample_rate = 10.0
    ... [axes]
    ... "vehicle.0.r0" = [0.6, 0.8]
    ... '''
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     result = rs.sweep(text, pathlib.Path(folder) / "map.nc")
    >>> result.n_points, result.dataset["outcome"].sel(vehicle="heavy").values.tolist()
    (2, ['running', 'running'])
    """
    from ..sweep.presets import PRESETS, preset
    from ..sweep.run import run_sweep
    from ..sweep.spec import Sweep, load_sweep, parse_sweep

    if isinstance(spec, Sweep):
        chosen = spec
    elif isinstance(spec, str) and "\n" in spec:
        chosen = parse_sweep(spec)
    elif isinstance(spec, str) and (spec in PRESETS or not (spec.endswith(".toml") or Path(spec).exists())):
        chosen = preset(spec).sweep()
    else:
        chosen = load_sweep(spec)
    return run_sweep(chosen, output, scheduler=scheduler, resume=resume, yes=yes, chunk_size=chunk_size,
                     progress=progress)


class TrackAnalysis(NamedTuple):
    """One track of a recording: the vehicle's name, the segment number (a
    long gap splits a track), the prepared track (xarray Dataset on
    ``time``: x, y, r (m), phi (rad), ... in the sheet's frame), and its
    :class:`~rubbersheet.analysis.apsides.OrbitMeasures` (apsides, precession
    (rad), outcome, r_min and r_max (m), the paper's orbit fit); ``measures``
    is None for a car that stood still (not analysed)."""

    vehicle: str
    segment: int
    track: object
    measures: object


def analyze(recording, *, membrane=None, vehicle_radius: float = 0.05, format: str = "auto", bodies=None,
            up: Optional[str] = None, length_unit: Optional[str] = None, centre=None, plane="level",
            max_gap: Optional[int] = None, split_gap: Optional[float] = None,
            window: Optional[float] = None) -> list:
    """The orbit analysis of a recording, track by track, as ``rubbersheet
    analyze`` measures it (io.mocap.read_recording, analysis.prepare.prepare,
    analysis.apsides.measure_orbit).

    Parameters
    ----------
    recording : path, xarray Dataset or Run
        A Motive CSV, plain CSV or NetCDF file; a trajectory Dataset; or a
        :class:`Run` (its :meth:`Run.to_dataset`).
    membrane : Membrane or preset name, optional
        The sheet, for the outcome (cap, frame or bound).
    vehicle_radius : float
        R_v (m), for the outcome.
    format, bodies, up, length_unit
        As :func:`rubbersheet.io.mocap.read_recording` (files only).
    centre, plane, max_gap, split_gap, window
        As :func:`rubbersheet.analysis.prepare.prepare`: the sheet's centre
        (x, y in m, ``"dynamics"`` or ``"circle"``; default: for a recording
        the centre about which the turning law is axisymmetric, the
        ``"dynamics"`` fit, (0, 0) for a simulation; each track's attributes
        ``centre_x``, ``centre_y``, ``centre_x_se``, ``centre_y_se`` (m) and
        ``centre_method`` say which), ``"level"`` or ``"fit"``, the longest
        gap filled by a spline (frames), the longest untracked stretch
        bridged within one track (s; longer ones split it), the smoothing
        window (s).

    Returns a list of :class:`TrackAnalysis`.

    >>> import math, rubbersheet as rs
    >>> sheet, car = rs.Membrane.preset("paper-D13.9"), rs.Vehicle.preset("paper-heavy")
    >>> run = rs.simulate(sheet, car, r0=0.8, heading0_deg=90, duration=40.0, sample_rate=30)
    >>> [track] = rs.analyze(run, membrane=sheet)
    >>> track.vehicle, track.measures.outcome, track.measures.n_periapsides >= 1
    ('vehicle0', 'bound', True)
    """
    from ..analysis import prepare as prep
    from ..analysis.apsides import measure_orbit
    from ..physics.membrane import Membrane

    if isinstance(recording, EngineRun):
        if not isinstance(recording, Run):
            raise ValueError("recording is an engine Run without names: give the Run of rubbersheet.simulate")
        ds = recording.to_dataset()
    elif hasattr(recording, "data_vars"):
        ds = recording
    else:
        from ..io.mocap import read_recording

        ds = read_recording(recording, format, bodies=bodies, up=up, length_unit=length_unit)
    sheet = Membrane.preset(membrane) if isinstance(membrane, str) else membrane
    prepared = prep.prepare(ds, centre=centre, plane=plane,
                            max_gap=prep.DEFAULT_MAX_GAP if max_gap is None else max_gap,
                            split_gap=prep.DEFAULT_SPLIT_GAP if split_gap is None else split_gap,
                            window=prep.DEFAULT_WINDOW if window is None else window)
    out = []
    for track in prep.tracks(prepared):
        measures = None if track.attrs["still"] else measure_orbit(track, sheet, vehicle_radius)
        out.append(TrackAnalysis(str(track.attrs["vehicle"]), int(track.attrs["segment"]), track, measures))
    return out


def validate(model: str = "default", claims: Optional[Sequence[str]] = None, *, calibrated: bool = False,
             parameters=None, progress=None) -> dict:
    """Score the paper's claims with a model, as ``rubbersheet validate``
    (docs/validation.md): the object ``validate --json`` prints, without its
    files: ``model``, ``claims`` (``id``, ``paper``, ``model``, ``agrees``,
    ``held_out``, ``reason``, ...), ``n_claims``, ``n_agree``,
    ``n_held_out``, ``n_held_out_agree``.

    ``model``: a name of :data:`rubbersheet.validation.MODELS`; ``claims``:
    claim ids (None: all 40, some minutes); ``calibrated``: with the
    calibration shipped with the package, or ``parameters``: a file of
    ``rubbersheet calibrate`` (not both); ``progress(fraction)``: called
    after each claim.

    >>> import rubbersheet as rs
    >>> card = rs.validate("default", ["turning-constant-theory", "imbalance-epsilon"])
    >>> card["n_agree"], card["n_claims"]
    (2, 2)
    """
    from .. import validation

    chosen = validation.choose(model, parameters, calibrated).model
    return validation.validate(chosen, None if claims is None else list(claims), progress=progress)


def predict(model: str = "default", only: Optional[Sequence[str]] = None, *, calibrated: bool = False,
            parameters=None, progress=None) -> list:
    """What a model predicts that the paper did not measure, as ``rubbersheet
    predict`` (docs/validation.md, "Predictions"): one dict per prediction,
    ``id``, ``quantity``, ``value``, ``low``, ``high`` (its uncertainty:
    the range over the calibrated parameter it depends on, or the noisy
    trials' spread), ``unit``, ``varies`` and ``command`` (the command line
    that gives the same value). The arguments as :func:`validate`; ``only``:
    prediction ids (None: all, about half a minute).

    >>> import rubbersheet as rs
    >>> (row,) = rs.predict(only=["incline-speed-drop-5deg"], calibrated=True)
    >>> round(row["value"], 2), row["unit"], row["command"]
    (3.15, '%', 'rubbersheet predict --only incline-speed-drop-5deg --calibrated')
    """
    from .. import validation
    from ..validation.predictions import predict as predictions

    choice = validation.choose(model, parameters, calibrated)
    return predictions(choice.model, choice.intervals, None if only is None else list(only), progress=progress,
                       flags=choice.flags)
