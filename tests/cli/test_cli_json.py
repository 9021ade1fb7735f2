"""Every command's --json (one object on stdout, the files it wrote under
"files") and Ctrl-C (one line on stderr, exit code 130, no partial file).
Cheap: no command here integrates; reproduce runs hand-made sections."""

import json
import re

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

import rubbersheet.report as report_pkg
from rubbersheet.cli import app
from rubbersheet.cli.common import INTERRUPTED, Command, cell, measure_unit, number
from rubbersheet.io.citation import BIBTEX, CITATION
from rubbersheet.io.scenario import DEMO
from rubbersheet.io.trajectory import Trajectory, write_netcdf
from rubbersheet.report.html import Row, Section

runner = CliRunner()
COMMANDS = typer.main.get_command(app).commands


def stderr_lines(result):
    return [line for line in result.stderr.splitlines() if line.strip()]


def test_every_command_has_json_and_the_shared_interrupt_handling():
    assert {"cite", "membrane", "simulate", "demo", "animate", "reproduce", "design", "spacetime", "sweep",
            "experiment"} <= set(COMMANDS)
    for name, command in COMMANDS.items():
        assert isinstance(command, Command), name
        assert any("--json" in p.opts for p in command.params), f"{name} has no --json"


def test_cite_json():
    result = runner.invoke(app, ["cite", "--json"])
    assert result.exit_code == 0, result.output
    cited = json.loads(result.stdout)
    assert cited["bibtex"] == BIBTEX and cited["arxiv"] == "2004.03549" and cited["citation"] == CITATION
    assert cited["files"] == [] and "\n" not in cited["reference"]


def test_membrane_json_lists_its_figures(tmp_path):
    result = runner.invoke(app, ["membrane", "--vehicle", "0.6,0,0.165,0.05", "--3d", "-o", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["files"] == [str(tmp_path / "membrane.png"), str(tmp_path / "membrane-3d.png")]
    assert summary["figure"] == summary["files"][0]
    assert all((tmp_path / name).stat().st_size > 10_000 for name in ("membrane.png", "membrane-3d.png"))
    (car,) = summary["vehicles"]
    assert car["z"] == pytest.approx(-0.140362, abs=1e-6) and car["slope_x"] == pytest.approx(0.095395, abs=1e-6)
    assert summary["membrane"]["depression"] == 0.139 and summary["membrane"]["slope"] == "tilt"


def test_pose_json_is_the_body_pose():
    import math

    from rubbersheet import Membrane, Vehicle
    from rubbersheet.physics import chassis as ch

    result = runner.invoke(app, ["pose", "--preset", "paper-D9.6", "--r", "0.5", "--phi", "30", "--heading", "60",
                                 "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    sheet = Membrane.preset("paper-D9.6")
    car = Vehicle.preset("paper-heavy")
    foot = (0.5 * math.cos(math.radians(30)), 0.5 * math.sin(math.radians(30)))
    want = ch.body_pose(sheet, car, ch.paper_chassis("paper-heavy", sheet), foot, math.radians(90))
    assert summary["pose"]["tilt_deg"] == pytest.approx(math.degrees(want.tilt), rel=1e-12)
    assert summary["pose"]["loads"] == pytest.approx(want.loads.tolist(), rel=1e-12)
    assert summary["files"] == [] and summary["chassis"]["track"] == 0.06
    refused = runner.invoke(app, ["pose", "--r", "0.8", "--heading", "0"])   # straight uphill: the caster lifts
    assert refused.exit_code == 2 and "tips over" in refused.stderr and "Traceback" not in refused.output


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    """A hand-made trajectory file of the demo's sheet and car (no engine):
    the heavy car on a circle of 0.6 m for 4 s."""
    out = tmp_path_factory.mktemp("movie")
    t = np.linspace(0.0, 4.0, 41)
    x, y = 0.6 * np.cos(0.3 * t)[:, None], 0.6 * np.sin(0.3 * t)[:, None]
    zeros = np.zeros_like(x)
    variables = {k: (("time", "vehicle"), v, {}) for k, v in dict(x=x, y=y, z=zeros, heading=zeros,
                                                                     speed=zeros + 0.2, tilt=zeros).items()}
    trajectory = Trajectory(t, ["heavy"], variables, attrs=dict(scenario=DEMO))
    return write_netcdf(trajectory, out / "run.nc")


MOVIE = ["--frames", "3", "--size", "160", "--resolution", "21"]


def test_animate_json(run_file, tmp_path):
    movie = tmp_path / "run.gif"
    result = runner.invoke(app, ["animate", str(run_file), "-o", str(movie), *MOVIE, "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["files"] == [str(movie)] == [summary["movie"]] and summary["frames"] == 3
    assert movie.read_bytes()[:6] == b"GIF89a"


def test_ctrl_c_in_animate_is_one_line_and_leaves_no_partial_movie(run_file, tmp_path, monkeypatch):
    from rubbersheet.plot.movie import SheetMovie

    draw = SheetMovie.draw

    def interrupted_at_the_second_frame(self, k):
        if k == 1:
            raise KeyboardInterrupt
        draw(self, k)

    monkeypatch.setattr(SheetMovie, "draw", interrupted_at_the_second_frame)
    result = runner.invoke(app, ["animate", str(run_file), "-o", str(tmp_path / "run.gif"), *MOVIE])
    assert result.exit_code == 130
    assert stderr_lines(result) == [INTERRUPTED] and "Traceback" not in result.output
    assert list(tmp_path.iterdir()) == []


def test_an_error_after_ctrl_c_is_reported_as_the_interrupt(run_file, tmp_path, monkeypatch):
    """ffmpeg gets the terminal's SIGINT too and fails the movie's writer:
    what reaches the command is that error, raised while the interrupt unwinds."""
    from rubbersheet.plot.movie import SheetMovie

    def writer_fails_on_the_way_out(self, k):
        try:
            raise KeyboardInterrupt
        finally:
            raise OSError("ffmpeg exited with status 255")

    monkeypatch.setattr(SheetMovie, "draw", writer_fails_on_the_way_out)
    result = runner.invoke(app, ["animate", str(run_file), "-o", str(tmp_path / "run.gif"), *MOVIE])
    assert result.exit_code == 130 and stderr_lines(result) == [INTERRUPTED]
    assert list(tmp_path.iterdir()) == []


def _figure_section(ctx):
    from rubbersheet import plot

    fig, ax = plot.plt.subplots(figsize=(3, 2))
    ax.plot([0, 1], [0, 1])
    ax.set(xlabel="r (m)", ylabel="z (cm)")
    return Section("one", "One figure", "nowhere", "a line", [ctx.figure(fig, "one.png")],
                   [Row("a number", "1", "1", "agrees")])


def _interrupted_section(ctx):
    raise KeyboardInterrupt


def test_reproduce_json_embeds_the_figures(tmp_path, monkeypatch):
    monkeypatch.setattr(report_pkg, "SECTIONS", [_figure_section])
    out = tmp_path / "site"
    result = runner.invoke(app, ["reproduce", "--quick", "-o", str(out), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["files"] == [str(out / "index.html"), str(out / "one.png")]
    assert summary["report"] == summary["files"][0]
    (section,) = summary["sections"]
    assert section["key"] == "one" and section["agreement"] == {"agrees": 1}
    page = (out / "index.html").read_text()
    sources = re.findall(r'(?:src|href)="([^"#]*)"', page)
    assert sources and all(s.startswith("data:image/png;base64,") for s in sources), sources  # nothing to fetch


def test_ctrl_c_in_reproduce_is_one_line_and_leaves_no_report(tmp_path, monkeypatch):
    monkeypatch.setattr(report_pkg, "SECTIONS", [_figure_section, _interrupted_section])
    out = tmp_path / "site"
    result = runner.invoke(app, ["reproduce", "--quick", "-o", str(out)])
    assert result.exit_code == 130
    lines = stderr_lines(result)
    assert lines[-1] == INTERRUPTED and lines[:-1] == [lines[0]] and lines[0].startswith("building 2 sections")
    assert list(tmp_path.iterdir()) == []  # neither the report nor its temporary folder


def test_numbers_are_rounded_to_their_meaning():
    assert number(0.09999999999999992, "m") == "0.1000 m" and cell(0.09999999999999992, "m") == "0.1000"
    assert number(0.09999999999999992) == "0.1" and number(12.3456, "deg") == "12.35 deg"
    assert number(2e-6, "m") == "2e-06 m"  # below the unit's decimals: its own digits, not 0.0000
    assert number(None, "s") == "-" and number(True) == "True" and number(3, "s") == "3 s"
    assert number(["running"]) == "running" and number([0.1 + 0.2, 1.0], "m/s") == "0.3000 m/s, 1.0000 m/s"
    assert [measure_unit(k) for k in ("margin", "margin_over_2rv", "initial_speed", "initial_tilt_deg",
                                      "time_to_contact", "separation_at_30s", "gain")] == \
        ["m", "", "m/s", "deg", "s", "m", ""]
