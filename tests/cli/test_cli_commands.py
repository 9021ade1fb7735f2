"""Every command of ``rubbersheet --help``, run small: its --json lists every
file it wrote (and nothing else is left in its output folder), Ctrl-C inside
it gives one line and exit code 130 with no half-written file, and its
human output shows numbers rounded to their meaning.

Cheap: short runs of the one-car engine (compiled once for the suite), and
stand-ins for what takes minutes (the report's sections, the cohesion
experiment's runs, calibration's scan). ``design`` runs its simulations:
tests/spacetime/test_design.py::test_cli_design_writes_its_outputs checks its list.
"""

import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from rubbersheet.cli import app
from rubbersheet.cli.common import INTERRUPTED

runner = CliRunner()
COMMANDS = set(typer.main.get_command(app).commands)

ORBIT = """\
[membrane]
preset = "paper-D13.9"

[[vehicle]]
name = "heavy"
preset = "paper-heavy"
speed = 0.2
r0 = 0.6
phi0 = 0.0
heading0 = 80.0

[run]
duration = {duration}
sample_rate = 20.0
"""
SWEEP = ORBIT.replace("[membrane]", "[base.membrane]").replace("[[vehicle]]", "[[base.vehicle]]") \
    .replace("[run]", "[base.run]") + '\n[axes]\n"vehicle.0.r0" = [0.5, 0.6]\n'
MOVIE = ["--frames", "3", "--size", "160", "--resolution", "21"]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """The commands' input files, in a folder of their own: a scenario, a
    sweep, a simulated 6 s take (NetCDF) and a point cloud of a bare sheet."""
    from rubbersheet.experiments.runner import simulate_scenario
    from rubbersheet.io.scenario import parse
    from rubbersheet.io.trajectory import write_netcdf
    from rubbersheet.physics import Membrane

    folder = tmp_path_factory.mktemp("inputs")
    (folder / "orbit.toml").write_text(ORBIT.format(duration=2.0))
    (folder / "sweep.toml").write_text(SWEEP.format(duration=1.0))
    _, trajectory, _ = simulate_scenario(parse(ORBIT.format(duration=6.0), "<take>"))
    write_netcdf(trajectory, folder / "take.nc")
    sheet, rng = Membrane.preset("paper-D9.6"), np.random.default_rng(4)
    r, phi = rng.uniform(0.08, 1.15, 300), rng.uniform(0, 2 * math.pi, 300)
    z = sheet.bare_height(r * np.cos(phi), r * np.sin(phi)) + rng.normal(0, 0.0005, r.size)
    (folder / "sheet.csv").write_text("x,y,z\n" + "\n".join(
        f"{a:.5f},{b:.5f},{c:.5f}" for a, b, c in zip(r * np.cos(phi), r * np.sin(phi), z)) + "\n")
    return folder


# -- stand-ins for the parts that take minutes ------------------------------------

def one_section(ctx):
    from rubbersheet import plot
    from rubbersheet.report.html import Row, Section

    fig, ax = plot.plt.subplots(figsize=(3, 2))
    ax.plot([0, 1], [0, 1])
    return Section("one", "One figure", "nowhere", "a line", [ctx.figure(fig, "one.png")],
                   [Row("a number", "1", "1", "agrees")])


def cohesion_result(duration=30.0, **_):
    """What cohesion_experiment returns, for two mass ratios, made by hand."""
    t = np.linspace(0, 30, 31)

    def one(s):
        return dict(times=t, separation=s - 0.001 * t, time_to_contact=None, separation_at=s - 0.03, at=30.0,
                    min_separation=s - 0.03)

    return dict(ratios=[1.0, 1.37], coupled=[one(0.45), one(0.44)], uncoupled=[one(0.47), one(0.47)],
                contact_distance=0.1, duration=duration, slope="tilt", sheet="paper-flat")


def stand_ins(monkeypatch):
    import rubbersheet.experiments as experiments
    import rubbersheet.report as report
    from rubbersheet.io import scenario
    from rubbersheet.validation import calibration

    monkeypatch.setattr(report, "SECTIONS", [one_section])
    monkeypatch.setattr(experiments, "cohesion_experiment", cohesion_result)
    # calibration's scan: a model value that crosses each training claim's paper value mid-range
    monkeypatch.setattr(calibration, "_value_of", lambda model, claim, key, x: claim.paper * (
        0.5 + next(x - p.lower for p in calibration.PARAMETERS if p.key == key)
        / next(p.upper - p.lower for p in calibration.PARAMETERS if p.key == key)))
    monkeypatch.setattr(scenario, "DEMO", ORBIT.format(duration=2.0))  # demo: its code, a shorter run


def cases(inputs, out):
    """Each command's arguments (without --json), writing under ``out``."""
    return {
        "cite": ["cite"],
        "compile": ["compile", "dop853_membrane"],  # compiled by the other tests in any case
        "membrane": ["membrane", "--vehicle", "0.6,0,0.165,0.05", "-o", str(out)],  # --3d: test_cli_json
        "pose": ["pose", "--other", "0.3,0.3,0.165,0.05"],
        "simulate": ["simulate", str(inputs / "orbit.toml"), "--csv", "--motive", "-o", str(out)],
        "demo": ["demo", "-o", str(out)],
        "reproduce": ["reproduce", "--quick", "-o", str(out)],
        "validate": ["validate", "--claims", "turning-constant-theory", "-o", str(out)],
        "calibrate": ["calibrate", "-o", str(out)],
        "predict": ["predict", "--only", "heavy-precession-at-rc-D9.6", "-o", str(out)],
        "analyze": ["analyze", str(inputs / "take.nc"), "-o", str(out)],
        "fit": ["fit", str(inputs / "take.nc"), "--params", "C", "--duration", "2", "-o", str(out)],
        "fit-membrane": ["fit-membrane", str(inputs / "sheet.csv"), "--depression", "0.096", "-o", str(out)],
        "spacetime": ["spacetime", str(inputs / "orbit.toml"), "-o", str(out)],
        "sweep": ["sweep", str(inputs / "sweep.toml"), "-o", str(out / "sweep.nc")],
        "experiment": ["experiment", "cohesion", "-o", str(out)],
        "animate": ["animate", str(inputs / "take.nc"), "-o", str(out / "take.gif"), *MOVIE],
    }


COVERED_ELSEWHERE = {"design"}  # its simulations take a while: spacetime/test_design.py runs it once, with --json
CHEAP = sorted(cases(Path("in"), Path("out")))


def test_every_command_has_a_case():
    assert set(CHEAP) | COVERED_ELSEWHERE == COMMANDS


def written(folder: Path) -> set:
    return {str(p) for p in folder.rglob("*") if p.is_file()} if folder.exists() else set()


UNIT = re.compile(r"[(\[][^()\[\]]+[)\]]")  # "(m)", "[m/s]", "(dimensionless)", ...
NUMBER = re.compile(r"[-\u2212+]?[\d.]+%?|\$.*\d.*\$")  # a tick of a scale: "-0.5", "10 %", "$10^{-3}$"


def unlabelled(fig) -> list:
    """The axes of ``fig`` that show a scale without a label naming its unit
    (a count, "number of ...", needs none; an axis of names, as the
    scorecard's claims, is no scale): (axes title, axis, label)."""
    fig.canvas.draw()
    bad = []
    for ax in fig.axes:
        for name in ("xaxis", "yaxis", "zaxis"):
            axis = getattr(ax, name, None)
            if axis is None or not axis.get_visible() or not any(t.get_visible() and t.get_text().strip()
                                                                 for t in axis.get_ticklabels()):
                continue
            if not any(NUMBER.fullmatch(t.get_text().strip()) for t in axis.get_ticklabels()):
                continue  # names, not a scale
            label = axis.get_label_text().strip()
            if not (UNIT.search(label) or label.startswith("number of")):
                bad.append((ax.get_title(), name, label))
    return bad


def check_figures(monkeypatch) -> dict:
    """Every figure the command saves in this process: {file name: its unlabelled axes}."""
    import sys

    import rubbersheet.report.sections  # noqa: F401 (imports save_figure by name)
    from rubbersheet.io import files

    checked, save = {}, files.save_figure

    def save_figure(figure, path, **kwargs):
        checked[Path(path).name] = unlabelled(figure)
        return save(figure, path, **kwargs)

    monkeypatch.setattr(files, "save_figure", save_figure)
    for name, module in list(sys.modules.items()):
        if name.startswith("rubbersheet.") and getattr(module, "save_figure", None) is save:
            monkeypatch.setattr(module, "save_figure", save_figure)
    return checked


@pytest.mark.parametrize("name", CHEAP)
def test_json_lists_every_file_written(name, inputs, tmp_path, monkeypatch):
    stand_ins(monkeypatch)
    figures = check_figures(monkeypatch)
    out = tmp_path / "out"
    result = runner.invoke(app, cases(inputs, out)[name] + ["--json"])
    assert result.exit_code == 0, result.output
    assert {k: v for k, v in figures.items() if v and k != "one.png"} == {}, "axes without units"
    summary = json.loads(result.stdout)  # stdout: one JSON object and nothing else
    files = summary["files"]
    assert isinstance(files, list) and len(files) == len(set(files))
    assert set(files) == written(out), "--json's files and the files in the output folder differ"
    assert all(Path(f).stat().st_size > 0 for f in files)
    for key in ("figure", "output", "report", "movie", "scorecard"):  # a file with a role
        if isinstance(summary.get(key), str):
            assert summary[key] in files, key
    if name in ("simulate", "demo"):  # the figure, drawn by a worker process: tests/plot/test_figures.py
        assert summary["figure"].endswith(".png") and summary["output"].endswith(".nc")
    else:  # every figure it wrote had its axes checked
        assert {Path(f).name for f in files if f.endswith(".png")} <= set(figures)
    if name not in ("cite", "compile", "pose"):  # these write no file (compile: numba's cache only)
        assert files, f"{name} wrote nothing"


@pytest.mark.parametrize("args, key", [(["simulate", "--list-presets"], "presets"),
                                       (["sweep", "--list-presets"], "presets"),
                                       (["validate", "--list-models"], "models")])
def test_a_list_is_json_too(args, key):
    result = runner.invoke(app, args + ["--json"])
    assert result.exit_code == 0, result.output
    listed = json.loads(result.stdout)
    assert listed[key] and listed["files"] == []


# -- Ctrl-C ---------------------------------------------------------------------------

OWN_LINES = {"sweep": "interrupted: finished chunks are in", "reproduce": "building 1 sections",
             "compile": "rubbersheet: compiling dop853_membrane; 0 of 1 done"}


def interrupt_at_the_first_rename(monkeypatch, under: Path):
    """KeyboardInterrupt where a command's first file under ``under`` would
    take its name (io.files.atomic_path): the worst moment, the file whole
    in its temporary name. Returns the list of the paths it stopped."""
    stopped, rename = [], os.replace

    def replace(src, dst, *args, **kwargs):
        if Path(dst).resolve().is_relative_to(under.resolve()):
            stopped.append(Path(dst))
            raise KeyboardInterrupt
        return rename(src, dst, *args, **kwargs)

    monkeypatch.setattr(os, "replace", replace)
    return stopped


def interrupt_in(monkeypatch, module, name):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(module, name, interrupted)


@pytest.mark.parametrize("name", CHEAP + sorted(COVERED_ELSEWHERE))
def test_ctrl_c_is_one_line_exit_130_and_no_half_written_file(name, inputs, tmp_path, monkeypatch):
    import rubbersheet.analysis.fit
    import rubbersheet.api.precompile
    import rubbersheet.cli.info
    import rubbersheet.experiments.schwarzschild
    import rubbersheet.physics.chassis

    stand_ins(monkeypatch)
    out = tmp_path / "out"
    args = cases(inputs, out).get(name, ["design", "-o", str(out)])
    stopped = []
    if name == "cite":  # writes no file: interrupted while it prints
        interrupt_in(monkeypatch, rubbersheet.cli.info.typer, "echo")
    elif name == "fit":  # interrupted in the fit (its first file comes after it)
        interrupt_in(monkeypatch, rubbersheet.analysis.fit, "fit_vehicle")
    elif name == "compile":  # writes no file: interrupted in its first run
        interrupt_in(monkeypatch, rubbersheet.api.precompile, "_vehicle_run")
    elif name == "pose":  # writes no file: interrupted in the pose
        interrupt_in(monkeypatch, rubbersheet.physics.chassis, "body_pose")
    elif name == "design":  # interrupted in its simulations
        interrupt_in(monkeypatch, rubbersheet.experiments.schwarzschild, "programme")
    else:
        stopped = interrupt_at_the_first_rename(monkeypatch, tmp_path)
    result = runner.invoke(app, args)
    assert result.exit_code == 130, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert "Traceback" not in result.output
    if name == "sweep":  # its own line alone; the others' lines come before the shared one
        assert len(lines) == 1 and lines[0].startswith(OWN_LINES[name]), lines
    else:
        assert lines[-1] == INTERRUPTED and lines[:-1] == ([lines[0]] if name in OWN_LINES else []), lines
        if name in OWN_LINES:
            assert lines[0].startswith(OWN_LINES[name])
    assert name in ("cite", "compile", "pose", "fit", "design") or len(stopped) == 1, "the interrupt was not reached"
    left = written(out) | {str(p) for p in tmp_path.iterdir() if p.name != "out"}
    assert not any(Path(p).name.startswith(".") for p in left), f"a temporary file is left: {left}"
    assert not any(Path(p) in stopped for p in map(Path, left))
    # what is left is what the command had finished: for simulate and demo, the figure its worker
    # process drew beside the interrupted trajectory; for sweep, its journal (for --resume)
    allowed = {"simulate": (".png",), "demo": (".png",), "sweep": (".journal", ".jsonl")}.get(name, ())
    assert all(p.endswith(allowed) for p in left) if allowed else not left, left


# -- numbers for people -----------------------------------------------------------------

NOISE = re.compile(r"\d\.\d*(?:9{6,}|0{6,}[1-9])\d*|\d\.\d{9,}")
"""A float printed as Python's repr: 0.09999999999999992, 0.30000000000000004, 0.123456789."""


def test_noise_is_recognised():
    assert all(NOISE.search(s) for s in ("0.09999999999999992", "0.30000000000000004", "r = 1.1234567891 m"))
    assert not any(NOISE.search(s) for s in ("0.1000 m", "-0.140362", "12.35 deg", "1e-06", "100000 runs"))


@pytest.mark.parametrize("name", ["membrane", "simulate", "spacetime", "sweep", "validate", "calibrate",
                                  "predict", "fit-membrane", "experiment"])
def test_human_output_shows_numbers_rounded(name, inputs, tmp_path, monkeypatch):
    stand_ins(monkeypatch)
    result = runner.invoke(app, cases(inputs, tmp_path / "out")[name])
    assert result.exit_code == 0, result.output
    assert re.search(r"\d\.\d", result.stdout), "no number to check"
    assert not NOISE.search(result.output), NOISE.search(result.output).group()
