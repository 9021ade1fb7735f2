"""``rubbersheet analyze``, ``rubbersheet fit`` and ``rubbersheet fit-membrane``:
orbit analysis of recorded or simulated trajectories and fits of the model
(docs/analysis.md). Registered on the app by :mod:`rubbersheet.cli`; thin:
parse, call the analysis layer, draw (:mod:`rubbersheet.plot.analysis`), write files.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer
from rich.markup import escape
from rich.table import Table

from ..io.files import save_figure
from ..io.text import with_se
from .common import Commands, check_output_dir, err, out, print_json, reports_bad_input

command = Commands()

FORMAT_HELP = "file format: auto, netcdf, motive or csv"
MAX_COORDINATE = 1000.0  # m: a sheet centre farther from the lab's origin is a typing error


def _parse_pair(text: Optional[str], what: str):
    if text is None:
        return None
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{what} = {text!r} is not allowed: give two numbers x,y in m "
                         "(for example 0.35,0.25)") from None
    if not (abs(a) <= MAX_COORDINATE and abs(b) <= MAX_COORDINATE):
        raise ValueError(f"{what} = {text!r} is not allowed: both must be finite, at most {MAX_COORDINATE:g} m "
                         "from the origin of the lab frame")
    return a, b


CENTRE_HELP = ("sheet centre x,y in m, or how to find it: dynamics (the default for a recording: the centre "
               "about which the turning law is axisymmetric) or circle (a circle fitted to the path)")


def _parse_centre(text: Optional[str]):
    """--centre: None (the default), 'dynamics', 'circle' or a pair x,y (m)."""
    if text is not None and text.strip().lower() in ("dynamics", "circle"):
        return text.strip().lower()
    return _parse_pair(text, "--centre")


def _membrane(preset: Optional[str], ds):
    """The membrane: --membrane if given, else a simulation's own, else paper-D13.9."""
    from ..physics import Membrane

    if preset:
        return Membrane.preset(preset), None
    scenario = _scenario_of(ds)
    if scenario is not None:
        return scenario.membrane, scenario
    return Membrane.preset("paper-D13.9"), None


def _scenario_of(ds):
    from ..io.scenario import ScenarioError, parse

    text = ds.attrs.get("scenario", "")
    if not text:
        return None
    try:
        return parse(text, f"{ds.attrs.get('source', '')} (embedded scenario)")
    except ScenarioError:
        return None


def _vehicle_for(name, scenario, preset):
    from ..physics.vehicle import Vehicle

    if preset:
        return Vehicle.preset(preset)
    if scenario is not None:
        for v in scenario.vehicles:
            if v.name == name:
                return v.vehicle
    return None


def _load(path, file_format, body, up, length_unit, centre, plane, max_gap, window, split_gap):
    from ..analysis.prepare import prepare
    from ..io.mocap import read_recording

    ds = read_recording(path, file_format, bodies=body or None, up=up, length_unit=length_unit)
    return ds, prepare(ds, centre=_parse_centre(centre), plane=plane, max_gap=max_gap, window=window,
                       split_gap=split_gap)


def _num(v):
    return None if v is None or not math.isfinite(v) else float(v)


def two_digits(value) -> str:
    """A spread or an error to two significant digits, trailing zeros kept (1.0, 0.39, 12); "-" for None."""
    if value is None or not math.isfinite(value):
        return "-"
    if value == 0:
        return "0"
    return f"{value:.{max(0, 1 - math.floor(math.log10(abs(value))))}f}"


def rounded(value, digits=3) -> str:
    """A number to ``digits`` significant digits, no float noise (0.1, not 0.09999999999999992)."""
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


# -- what the analysis reports ------------------------------------------------------------

STILL_REPORT = dict(precession_deg=None, precession_se_deg=None, precession_spread_deg=None, precession_n=0,
                    precession_reason="still: not analysed", n_periapsides=0, r_c=None, r_c_se=None,
                    half_life_rev=None, half_life_se_rev=None, half_life_reason="still: not analysed",
                    eccentricity=None, doubling_rev=None, fit=None, fit_reason="still: not analysed", k_of_r=None,
                    figure=None)


def centre_report(prepared) -> dict:
    """The JSON of the centre prepare used: x, y and standard errors (m, in
    the file's levelled frame), how it was found and from which bodies."""
    a = prepared.attrs
    return dict(x=float(a["centre_x"]), y=float(a["centre_y"]), x_se=_num(a.get("centre_x_se", math.nan)),
                y_se=_num(a.get("centre_y_se", math.nan)), method=a.get("centre_method", "given"),
                bodies=a.get("centre_from", ""), note=a.get("centre_note") or None)


def gap_report(prepared, track) -> tuple[int, dict]:
    """The gaps inside one track (count; per kind: filled by a spline,
    bridged, with their durations) and the vehicle's gaps that split it."""
    import numpy as np

    vehicle = prepared["gap_vehicle"].values == track.attrs["vehicle"]
    t0, t1 = float(track["time"].values[0]), float(track["time"].values[-1])
    start, action = prepared["gap_start"].values, prepared["gap_action"].values
    inside = vehicle & (start > t0) & (start < t1) & (action != "split")

    def listed(mask):
        return [dict(start_s=round(float(t), 4), duration_s=round(float(d), 4), frames=int(n)) for t, d, n in
                zip(start[mask], prepared["gap_duration"].values[mask], prepared["gap_frames"].values[mask])]

    durations = prepared["gap_duration"].values[inside]
    return int(inside.sum()), dict(interpolated=int(np.count_nonzero(inside & (action == "interpolated"))),
                                   bridged=listed(inside & (action == "bridged")),
                                   split=listed(vehicle & (action == "split")),
                                   longest_s=round(float(durations.max()), 4) if durations.size else None,
                                   max_gap_frames=int(prepared.attrs["max_gap"]),
                                   split_gap_s=float(prepared.attrs["split_gap"]))


def orbit_report(m, law) -> dict:
    """The measures of one moving track, null with a ``*_reason`` where the data do not support them."""
    f = m.fit
    degrees = (lambda v: None if v is None else math.degrees(v))
    fit_says = f.precession_reason if f is not None else m.fit_reason
    return dict(
        outcome=m.outcome, precession_deg=degrees(m.precession), precession_se_deg=degrees(m.precession_se),
        precession_spread_deg=degrees(m.precession_spread), precession_n=m.n_periods,
        precession_reason=m.precession_reason or None, n_periapsides=m.n_periapsides,
        r_c=_num(f.r_c) if f is not None and f.converged else None,
        r_c_se=_num(f.r_c_se) if f is not None and f.converged else None,
        half_life_rev=_num(f.half_life_rev) if f else None, half_life_se_rev=_num(f.half_life_se_rev) if f else None,
        half_life_reason=(f.half_life_reason if f else fit_says) or None,
        eccentricity=(f.eccentricity or None) if f else None, doubling_rev=_num(f.doubling_rev) if f else None,
        fit=f.as_dict() if f else None, fit_reason=None if f else m.fit_reason, k_of_r=law.as_dict())


def _notes(rep) -> list:
    """Lines that keep one trajectory's numbers from misleading (docs/analysis.md, "When a number is null")."""
    from ..analysis.prepare import STILL_EXTENT

    notes, name = [], rep["source"]
    if rep["outcome"] == "still":
        return [f"{name}: still (it never moved {100 * STILL_EXTENT:g} cm from where it sat): "
                "not analysed, and left out of the fit of the centre"]
    if rep["infinite_cells"]:
        notes.append(f"{name}: {rep['infinite_cells']} frame(s) hold inf: counted as untracked (gaps)")
    detail = rep["gap_detail"]
    for g in detail["bridged"]:
        notes.append(f"{name}: untracked for {g['duration_s']:.3g} s ({g['frames']} frames) from "
                     f"t = {g['start_s']:.2f} s: bridged within the track (at most {detail['split_gap_s']:g} s, "
                     "--split-gap); those frames are left out of k(r) and the fits")
    if rep["segment"] == 0:
        for g in detail["split"]:
            notes.append(f"{name}: untracked for {g['duration_s']:.3g} s from t = {g['start_s']:.2f} s: longer "
                         f"than {detail['split_gap_s']:g} s (--split-gap), so the track is split there")
    fit = rep["fit"] or {}
    reasons: dict = {}  # one line per reason, naming every measure it nulls
    for what, reason in (("precession", rep.get("precession_reason")), ("orbit fit", rep.get("fit_reason")),
                         ("fit precession", fit.get("precession_reason")),
                         ("half-life", rep.get("half_life_reason"))):
        if reason:
            reasons.setdefault(reason, []).append(what)
    for reason, what in reasons.items():
        notes.append(f"{name}: {' and '.join(what)}: {reason}")
    note = (rep["k_of_r"] or {}).get("epsilon_note")
    if note:
        notes.append(f"{name}: epsilon {note}")
    return notes


def _centre_line(path, centre) -> str:
    how = {"dynamics-fit": "the centre of the turning law", "circle-fit": "a circle fitted to the path",
           "given": "given", "sheet-coordinates": "the simulation's own origin"}.get(centre["method"],
                                                                                    centre["method"])
    x = with_se(centre["x"], centre["x_se"], ".4f")
    y = with_se(centre["y"], centre["y_se"], ".4f")
    return f"centre of {path}: x = {x} m, y = {y} m ({how})"


# -- commands ---------------------------------------------------------------------------

@command()
@reports_bad_input
def analyze(
    files: list[Path] = typer.Argument(..., help="recordings: Motive CSV, plain CSV (t,x,y[,z]) or NetCDF"),
    file_format: str = typer.Option("auto", "--format", help=FORMAT_HELP),
    membrane: Optional[str] = typer.Option(None, help="membrane preset (default: the simulation's own, "
                                           "else paper-D13.9)"),
    vehicle: Optional[str] = typer.Option(None, help="vehicle preset for the model's k(r) "
                                          "(paper-heavy, paper-light)"),
    body: list[str] = typer.Option([], "--body", help="Motive rigid body to analyse; repeat (default all)"),
    up: Optional[str] = typer.Option(None, help="vertical axis of the file: y (Motive default) or z"),
    centre: Optional[str] = typer.Option(None, help=CENTRE_HELP),
    plane: str = typer.Option("level", help="level (the file's vertical) or fit"),
    max_gap: int = typer.Option(5, help="longest gap (frames) filled by a spline through the tracked frames"),
    split_gap: float = typer.Option(2.0, help="longest untracked stretch (s) bridged within one track; "
                                    "longer ones split it"),
    window: float = typer.Option(1.0, help="Savitzky-Golay smoothing window (s)"),
    length_unit: Optional[str] = typer.Option(None, help="plain CSV length unit: m, cm, mm"),
    output: Path = typer.Option(Path("rubbersheet-out") / "analysis", "-o", "--output", help="output directory"),
    as_json: bool = typer.Option(False, "--json", help="print the JSON report on stdout, nothing else"),
):
    """Orbit analysis: apsides, precession, the paper's orbit fit, k(r); figures."""
    check_output_dir(output)
    from ..analysis.apsides import measure_orbit
    from ..analysis.maps import precession_map
    from ..analysis.prepare import tracks as split_tracks
    from ..analysis.turning import model_turning, turning_law
    from ..plot.analysis import map_figure, track_figure

    reports, all_tracks, precessions, figures, centres = [], [], [], [], []
    for path in files:
        ds, prepared = _load(path, file_format, body, up, length_unit, centre, plane, max_gap, window, split_gap)
        sheet, scenario = _membrane(membrane, ds)
        parts = split_tracks(prepared)
        if not parts:
            raise ValueError(f"{path}: no segment of at least {2 * window:g} s to analyse")
        infinite = dict(zip((str(v) for v in prepared["vehicle"].values), ds.attrs.get("infinite_cells", [])))
        centres.append((path, centre_report(prepared)))
        for tr in parts:
            name = tr.attrs["vehicle"]
            count, detail = gap_report(prepared, tr)
            common = dict(source=f"{path}[{name}]", vehicle=str(name), segment=int(tr.attrs["segment"]),
                          n_frames=int(tr.sizes["time"]), gaps=count, gap_detail=detail,
                          infinite_cells=int(infinite.get(str(name), 0)), centre=centres[-1][1],
                          position_noise=_num(float(tr.attrs.get("position_noise", math.nan))))
            if tr.attrs["still"]:
                reports.append(dict(common, outcome="still", **STILL_REPORT))
                continue
            car = _vehicle_for(name, scenario, vehicle)
            m = measure_orbit(tr, sheet, car.radius if car else 0.05)
            law = turning_law([tr])
            model_k = (lambda r, car=car: model_turning(sheet, car, r)) if car else None
            label = f"{path.stem}-{name}" + (f"-s{tr.attrs['segment']}" if len(parts) > len(set(
                p.attrs["vehicle"] for p in parts)) else "")
            figures.append(save_figure(track_figure(tr, m, law, sheet, model_k, f"{path.name} [{name}]"),
                                       output / f"{label}.png", dpi=110))
            all_tracks.append(tr)
            precessions.append(m.precession)
            reports.append(dict(common, **orbit_report(m, law), figure=str(figures[-1])))
    if sum(p is not None for p in precessions) >= 2:
        samples = precession_map(all_tracks, precessions)
        figures.append(save_figure(map_figure(samples), output / "precession-map.png", dpi=110))
    from ..analysis.ensemble import ensemble_statistics
    from ..experiments.runner import describe_ensemble

    # repeated trials: recordings of one body, or a simulated ensemble's NAME.tK; the
    # segments of one recording (split by a long gap) are pieces of one trial
    ensemble = ensemble_statistics(reports, name_key="vehicle", trial_key="source")
    if as_json:
        print_json(dict(trajectories=reports, figures=[str(f) for f in figures], ensemble=ensemble), figures)
        return
    _print_analysis(reports, centres, ensemble, figures, describe_ensemble)


def _print_analysis(reports, centres, ensemble, figures, describe_ensemble):
    """The human output of analyze: the table, the centres, notes on stderr, trials, figures."""
    table = Table(title="orbit analysis (+- one standard error)")
    for column in ("trajectory", "frames", "gaps", "outcome", "precession (deg)", "spread (deg)", "fit (deg)",
                   "r_c (m)", "half-life (rev)", "epsilon (k(r))"):
        table.add_column(column, justify="right")
    notes = []
    for rep in reports:
        f = rep["fit"] or {}
        notes += _notes(rep)
        law = rep["k_of_r"] or {}
        bridged = len(rep["gap_detail"]["bridged"])
        gaps = str(rep["gaps"]) + (f" ({bridged} bridged)" if bridged else "")
        spread = "-" if rep["precession_spread_deg"] is None else \
            f"{two_digits(rep['precession_spread_deg'])} (n = {rep['precession_n']})"
        half_life = with_se(rep["half_life_rev"], rep["half_life_se_rev"]) if rep["half_life_rev"] is not None \
            else ("- (growing)" if rep["eccentricity"] == "growing" else "-")
        table.add_row(escape(rep["source"]), str(rep["n_frames"]), gaps, rep["outcome"],
                      with_se(rep["precession_deg"], rep["precession_se_deg"], ".1f", sign=True), spread,
                      with_se(f.get("precession_deg"), f.get("precession_se_deg"), ".2f", sign=True),
                      with_se(rep["r_c"], rep["r_c_se"], ".3f"), half_life,
                      with_se(law.get("epsilon"), law.get("epsilon_se"), ".3f", sign=True))
    out.print(table)
    for path, centre in centres:
        out.print(escape(_centre_line(path, centre)), highlight=False)
        if centre["note"]:
            notes.append(f"{path}: {centre['note']}")
    for note in notes:
        err.print(f"[yellow]note:[/] {escape(note)}", highlight=False, soft_wrap=True)
    for e in ensemble:
        if e["trials"] > 1:
            out.print(describe_ensemble(e), highlight=False)
    out.print("figures: " + ", ".join(str(f) for f in figures), highlight=False)


@command()
@reports_bad_input
def fit(
    files: list[Path] = typer.Argument(..., help="measured trajectories (as for analyze)"),
    vehicle: str = typer.Option("paper-heavy", help="vehicle preset: mass and radius, and the start of C, epsilon"),
    mass: Optional[float] = typer.Option(None, help="override the vehicle's mass (kg)"),
    radius: Optional[float] = typer.Option(None, help="override the vehicle's radius (m)"),
    membrane: Optional[str] = typer.Option(None, help="membrane preset (default as for analyze)"),
    params: str = typer.Option("C,epsilon", "--params", help="what to fit: C, epsilon, lam, speed"),
    duration: Optional[float] = typer.Option(30.0, help="seconds of each trajectory to fit (0: all)"),
    file_format: str = typer.Option("auto", "--format", help=FORMAT_HELP),
    body: list[str] = typer.Option([], "--body", help="Motive rigid body; repeat (default all)"),
    up: Optional[str] = typer.Option(None, help="vertical axis of the file: y or z"),
    centre: Optional[str] = typer.Option(None, help=CENTRE_HELP + "; refined by the fit unless given as x,y"),
    max_gap: int = typer.Option(5, help="longest gap (frames) filled by a spline through the tracked frames"),
    split_gap: float = typer.Option(2.0, help="longest untracked stretch (s) bridged within one track; "
                                    "longer ones split it"),
    length_unit: Optional[str] = typer.Option(None, help="plain CSV length unit: m, cm, mm"),
    output: Path = typer.Option(Path("rubbersheet-out") / "fit", "-o", "--output", help="output directory"),
    as_json: bool = typer.Option(False, "--json", help="print the JSON result on stdout, nothing else"),
    noise: bool = typer.Option(False, "--noise", help="also estimate the heading diffusion D (rad^2/s) from "
                               "the residual of the fitted model's heading increments"),
    noise_stride: int = typer.Option(6, help="with --noise: frames per chord of the heading estimate"),
):
    """Fit the car's C and epsilon (optionally lambda, speed) to measured paths."""
    check_output_dir(output, writes=["fit.png"])
    from ..analysis.fit import fit_vehicle
    from ..analysis.prepare import tracks as split_tracks
    from ..physics.vehicle import Vehicle
    from ..plot.analysis import fit_figure

    from ..io.scenario import VEHICLE_KEYS

    wanted = tuple(p.strip() for p in params.split(",") if p.strip())
    for name, value in (("mass", mass), ("radius", radius)):
        _, in_range, allowed = VEHICLE_KEYS[name]
        if value is not None and not in_range(value):
            raise ValueError(f"--{name} = {value!r} is not allowed: must be {allowed}")
    car = Vehicle.preset(vehicle, **{k: v for k, v in dict(mass=mass, radius=radius).items() if v is not None})
    all_tracks, sheet = [], None
    for path in files:
        ds, prepared = _load(path, file_format, body, up, length_unit, centre, "level", max_gap, 1.0, split_gap)
        this, _ = _membrane(membrane, ds)
        if sheet is not None and this != sheet:
            raise ValueError(f"{path}: its membrane differs from the first file's: fit one membrane at a time")
        sheet = this
        all_tracks += [tr for tr in split_tracks(prepared) if not tr.attrs["still"]]  # still bodies: no path
    if not all_tracks:
        raise ValueError("fit: no segment long enough to fit")
    with err.status("fitting (each step simulates every trajectory)"):
        result = fit_vehicle(all_tracks, sheet, car, fit=wanted, duration=duration or None,
                             centre=not isinstance(_parse_centre(centre), tuple))
    png = save_figure(fit_figure(result), output / "fit.png", dpi=110)
    report = dict(result.as_dict(), figure=str(png), vehicle=vehicle, membrane_lam=result.membrane.lam)
    if noise:
        report["noise"] = _noise_of(result, noise_stride).as_dict()
    if as_json:
        print_json(report, [png])
        return
    _print_fit(result, wanted, report if noise else None)
    out.print(f"figure: {png}", highlight=False)


def _print_fit(result, wanted, report):
    """The human output of fit: the parameters with standard errors, the centres, notes."""
    table = Table(title=f"fit of {', '.join(wanted)} ({result.evaluations} evaluations, rms "
                        f"{1000 * result.rms:.2f} mm)")
    table.add_column("parameter")
    table.add_column("value +- standard error", justify="right")
    rows = [(name, value, result.se.get(name)) for name, value in result.values.items()]
    rows += [(f"speed of {t['name']} (m/s)", t["speed"], t["speed_se"]) for t in result.trajectories
             if t["speed_fitted"]]
    for c in result.centres:
        if c["fitted"]:
            rows += [(f"centre x of {c['source']} (m)", c["x"], c["x_se"]),
                     (f"centre y of {c['source']} (m)", c["y"], c["y_se"])]
    for name, value, se in rows:
        bare = name.split(" (")[0]
        if bare in result.at_bound:
            table.add_row(escape(name), f"{value:.6g} (at the search bound)")
        else:
            table.add_row(escape(name), with_se(value, se, ".6g"))
    out.print(table)
    if report is not None:
        n = report["noise"]
        out.print(f"heading diffusion D = {with_se(n['heading_diffusion'], n['heading_diffusion_se'], '.3g')} "
                  f"rad^2/s (chords of {rounded(n['chord_interval'])} s, heading sampling variance "
                  f"{rounded(n['heading_sampling_variance'], 2)} rad^2)", highlight=False)
    for name in result.at_bound:
        err.print(f"[yellow]note:[/] {escape(name)} stopped at a bound of the search: not an estimate (the paths "
                  "ask for a value outside it; check the membrane and vehicle given)", highlight=False,
                  soft_wrap=True)


def _noise_of(result, stride):
    """The heading diffusion of the fitted car (analysis.noise_estimate), on
    the measured paths moved into the fitted sheet frame."""
    import numpy as np

    from ..analysis.noise_estimate import heading_diffusion

    shifts = {c["source"]: np.array([c["shift_x"], c["shift_y"]]) for c in result.centres}
    paths = [(m.time, m.position - shifts[m.source]) for m in result.measured]
    return heading_diffusion(paths, result.membrane, result.vehicle, stride=stride)


@command(name="fit-membrane")
@reports_bad_input
def fit_membrane_command(
    file: Path = typer.Argument(..., help="points of the bare sheet: Motive CSV (markers) or CSV x,y,z"),
    radius: float = typer.Option(1.2, help="frame radius R (m)"),
    cap_radius: float = typer.Option(0.05, help="cap radius R0 (m)"),
    depression: float = typer.Option(..., help="cap depth D (m)"),
    lam: float = typer.Option(6.5, help="start of the fit of lambda (m)"),
    centre: Optional[str] = typer.Option(None, help="sheet centre x,y in m (default: fitted)"),
    up: Optional[str] = typer.Option(None, help="vertical axis of the file: y (Motive) or z (CSV)"),
    length_unit: Optional[str] = typer.Option(None, help="plain CSV length unit: m, cm, mm"),
    output: Path = typer.Option(Path("rubbersheet-out") / "membrane-fit", "-o", "--output"),
    as_json: bool = typer.Option(False, "--json", help="print the JSON result on stdout, nothing else"),
):
    """Fit lambda and the centre to a point cloud of the bare sheet (paper S8)."""
    check_output_dir(output, writes=["membrane-fit.png"])
    from ..analysis.fit import fit_membrane
    from ..io.mocap import read_point_cloud
    from ..plot.analysis import membrane_fit_figure

    points = read_point_cloud(file, up=up, length_unit=length_unit)
    result = fit_membrane(points, radius, cap_radius, depression, centre=_parse_pair(centre, "--centre"), lam=lam)
    png = save_figure(membrane_fit_figure(result), output / "membrane-fit.png", dpi=110)
    report = dict(result.as_dict(), figure=str(png), source=str(file))
    if as_json:
        print_json(report, [png])
        return
    out.print(f"lambda = {with_se(result.lam, result.lam_se)} m, centre = ({result.centre[0]:.4f}, "
              f"{result.centre[1]:.4f}) m, rms {1000 * result.rms:.2f} mm, largest azimuthal spread "
              f"{100 * result.max_spread_fraction:.1f} % of D", highlight=False)
    out.print(f"figure: {png}", highlight=False)
