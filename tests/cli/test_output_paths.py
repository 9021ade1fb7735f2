"""Output locations (issue 12): every command checks where it writes before
any work (one line, exit 2) and never deletes or replaces what it did not write."""

import os
import stat
import sys

import pytest
from typer.testing import CliRunner

from rubbersheet import report as report_module
from rubbersheet.cli import app
from rubbersheet.report.html import Section
from support.scenarios import one_car

runner = CliRunner()

SCENARIO = one_car(2.0, 20.0)

SWEEP = """
base = "scenario.toml"

[axes]
"vehicle.0.r0" = [0.5, 0.6]
"""


def inputs(tmp_path):
    (tmp_path / "scenario.toml").write_text(SCENARIO)
    (tmp_path / "sweep.toml").write_text(SWEEP)
    (tmp_path / "take.csv").write_text("t,x,y\n0,0.6,0\n0.1,0.6,0.02\n")
    return {
        "membrane": ["membrane"],
        "simulate": ["simulate", str(tmp_path / "scenario.toml")],
        "demo": ["demo"],
        "analyze": ["analyze", str(tmp_path / "take.csv")],
        "fit": ["fit", str(tmp_path / "take.csv")],
        "fit-membrane": ["fit-membrane", str(tmp_path / "take.csv"), "--depression", "0.1"],
        "spacetime": ["spacetime", str(tmp_path / "scenario.toml")],
        "experiment": ["experiment", "cohesion"],
        "reproduce": ["reproduce", "--quick"],
        "design": ["design"],
    }


def one_line_exit_2(result, *words):
    assert result.exit_code == 2, result.output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.output
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


COMMANDS = ["membrane", "simulate", "demo", "analyze", "fit", "fit-membrane", "spacetime", "experiment",
            "reproduce", "design"]


@pytest.mark.parametrize("command", COMMANDS)
def test_output_that_is_a_file_is_refused_before_any_work(tmp_path, command):
    args = inputs(tmp_path)[command]
    existing = tmp_path / "results.txt"
    existing.write_text("the user's")
    before = sorted(p.name for p in tmp_path.iterdir())
    one_line_exit_2(runner.invoke(app, args + ["-o", str(existing)]), "results.txt", "not a directory")
    one_line_exit_2(runner.invoke(app, args + ["-o", str(existing / "sub")]), "is a file")
    assert existing.read_text() == "the user's"
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize("command", COMMANDS)
def test_unwritable_output_is_refused_before_any_work(tmp_path, command):
    args = inputs(tmp_path)[command]
    one_line_exit_2(runner.invoke(app, args + ["-o", "/proc/rubbersheet-out/x"]), "cannot create files in /proc")


@pytest.mark.skipif(sys.platform == "win32" or os.geteuid() == 0, reason="permissions do not bind root")
def test_read_only_directory_is_refused(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        one_line_exit_2(runner.invoke(app, ["membrane", "-o", str(locked)]), "cannot create files")
    finally:
        locked.chmod(0o755)


def test_sweep_output_checked_first_and_no_journal_left(tmp_path):
    args = ["sweep", str(inputs(tmp_path) and tmp_path / "sweep.toml")]
    folder = tmp_path / "existing"
    folder.mkdir()
    one_line_exit_2(runner.invoke(app, args + ["-o", str(folder)]), "is a directory")
    (tmp_path / "file").write_text("x")
    one_line_exit_2(runner.invoke(app, args + ["-o", str(tmp_path / "file" / "sweep.nc")]), "is a file")
    one_line_exit_2(runner.invoke(app, args + ["-o", "/proc/rubbersheet-out.nc"]), "cannot create files")
    assert list(folder.iterdir()) == []
    assert not list(tmp_path.rglob("*.journal"))


def _tiny_sections(monkeypatch):
    """The report machinery with one cheap section (the real ones take a minute)."""

    def section(ctx):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots()
        ax.plot([0, 1])
        return Section("tiny", "Tiny", "none", "a line", [ctx.figure(fig, "tiny.png")], [])

    monkeypatch.setattr(report_module, "SECTIONS", [section])


def test_reproduce_into_a_directory_keeps_everything_else(tmp_path, monkeypatch):
    _tiny_sections(monkeypatch)
    target = tmp_path / "d"
    (target / "results").mkdir(parents=True)
    (target / "results" / "run1.csv").write_text("1\n")
    (target / "notes.txt").write_text("mine")
    (target / "tiny.png").write_text("an old report figure")
    result = runner.invoke(app, ["reproduce", "--quick", "-o", str(target)])
    assert result.exit_code == 0, result.output
    assert (target / "results" / "run1.csv").read_text() == "1\n"
    assert (target / "notes.txt").read_text() == "mine"
    assert (target / "index.html").exists() and (target / "tiny.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in target.iterdir()) == ["index.html", "notes.txt", "results", "tiny.png"]


def test_reproduce_into_the_current_directory(tmp_path, monkeypatch):
    _tiny_sections(monkeypatch)
    (tmp_path / "keep.csv").write_text("x")
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["reproduce", "--quick", "-o", "."])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.html", "keep.csv", "tiny.png"]


def test_new_report_directory_keeps_the_umask(tmp_path, monkeypatch):
    _tiny_sections(monkeypatch)
    old = os.umask(0o022)
    try:
        result = runner.invoke(app, ["reproduce", "--quick", "-o", str(tmp_path / "new")])
    finally:
        os.umask(old)
    assert result.exit_code == 0, result.output
    assert stat.S_IMODE((tmp_path / "new").stat().st_mode) == 0o755
    assert stat.S_IMODE((tmp_path / "new" / "index.html").stat().st_mode) == 0o644


def test_a_directory_where_a_command_writes_its_file_is_refused(tmp_path):
    (tmp_path / "membrane.png").mkdir()
    one_line_exit_2(runner.invoke(app, ["membrane", "-o", str(tmp_path)]), "membrane.png", "is a directory")


def _listing(folder):
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None) for p in folder.rglob("*")}


def test_commands_add_only_their_own_files(tmp_path):
    """membrane, simulate, demo, analyze, fit, fit-membrane, spacetime and sweep
    run for real into a directory of the user's (reproduce and experiment: the
    tests below): everything that was there is still there, unchanged."""
    import numpy as np

    from rubbersheet.physics import Membrane

    inputs(tmp_path)
    sheet = Membrane.preset("paper-D13.9")
    rng = np.random.default_rng(1)
    r, phi = rng.uniform(0.1, 1.1, 60), rng.uniform(0, 2 * np.pi, 60)
    x, y = r * np.cos(phi), r * np.sin(phi)
    np.savetxt(tmp_path / "cloud.csv", np.column_stack([x, y, sheet.bare_height(x, y)]), delimiter=",",
               header="x,y,z", comments="")
    out = tmp_path / "out"
    (out / "sub").mkdir(parents=True)
    (out / "sub" / "run1.csv").write_text("1\n")
    (out / "notes.txt").write_text("mine")
    (out / ".hidden").write_text("mine too")
    mine = _listing(out)
    runs = [["membrane", "-v", "0.6,0,0.165,0.05"], ["simulate", str(tmp_path / "scenario.toml")],
            ["demo"], ["analyze", str(out / "demo.nc")], ["fit", str(out / "demo.nc"), "--duration", "2"],
            ["fit-membrane", str(tmp_path / "cloud.csv"), "--depression", "0.139"],
            ["spacetime", str(tmp_path / "scenario.toml")],
            ["sweep", str(tmp_path / "sweep.toml"), "-o", str(out / "sweep.nc")]]
    for args in runs:
        result = runner.invoke(app, args + ([] if args[0] == "sweep" else ["-o", str(out)]))
        assert result.exit_code == 0, (args, result.output)
        now = _listing(out)
        assert {k: now.get(k) for k in mine} == mine, args
    added = set(_listing(out)) - set(mine)
    assert {"membrane.png", "scenario.nc", "scenario.png", "demo.nc", "demo.png", "demo-heavy.png", "fit.png",
            "membrane-fit.png", "scenario-a-geodesics.png", "sweep.nc"} <= added
    assert not [name for name in added if name.endswith((".part", ".journal"))]


@pytest.mark.slow
def test_experiment_adds_only_its_figure(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "cohesion.csv").write_text("the user's own table")
    result = runner.invoke(app, ["experiment", "cohesion", "--duration", "0.5", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["cohesion.csv", "cohesion.png"]
    assert (out / "cohesion.csv").read_text() == "the user's own table"


def test_animate_checks_the_movie_path_before_reading_the_run(tmp_path):
    """animate -o names a file: a directory there, or a file as its parent, is
    refused in one line before the run is read (the run need not even exist)."""
    folder = tmp_path / "movies"
    folder.mkdir()
    one_line_exit_2(runner.invoke(app, ["animate", str(tmp_path / "run.nc"), "-o", str(folder)]), "is a directory")
    (tmp_path / "notes.txt").write_text("the user's")
    one_line_exit_2(runner.invoke(app, ["animate", str(tmp_path / "run.nc"), "-o",
                                        str(tmp_path / "notes.txt" / "run.mp4")]), "notes.txt")
    assert (tmp_path / "notes.txt").read_text() == "the user's"
