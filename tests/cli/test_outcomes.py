"""Results that must not mislead (issue 12), on the command line: who stopped
a run and how (outcomes of coupled and independent runs), and the progress bar
of ``simulate``. The same for sweeps: sweep/test_sweep_outcomes.py; for
``analyze`` and ``fit``: analysis/test_analysis_outcomes.py."""

import json

from typer.testing import CliRunner

from rubbersheet.cli import app

runner = CliRunner()

TWO = """
[membrane]
preset = "paper-D13.9"

[[vehicle]]
name = "leaver"
preset = "paper-heavy"
speed = 0.2
r0 = 1.05
heading0 = 0.0

[[vehicle]]
name = "orbiter"
preset = "paper-heavy"
speed = 0.2
r0 = 0.6
phi0 = 180.0
heading0 = 90.0

[run]
duration = 6.0
sample_rate = 20.0
"""


def _simulate(tmp_path, text):
    path = tmp_path / "two.toml"
    path.write_text(text)
    result = runner.invoke(app, ["simulate", str(path), "-o", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    return {v["name"]: v for v in json.loads(result.stdout)["vehicles"]}


def test_survivor_of_a_coupled_run_is_stopped_by_the_other_vehicle(tmp_path):
    v = _simulate(tmp_path, TWO)
    assert v["leaver"]["outcome"] == "frame" and v["leaver"]["stopped_by"] is None
    assert v["orbiter"]["outcome"] == "stopped"
    assert v["orbiter"]["stopped_by"] == {"vehicle": "leaver", "event": "frame"}
    assert v["orbiter"]["t_end"] == v["leaver"]["t_end"] < 6.0


def test_independent_runs_reach_the_end_alone(tmp_path):
    v = _simulate(tmp_path, TWO + "coupled = false\n")
    assert v["leaver"]["outcome"] == "frame"
    assert v["orbiter"]["outcome"] == "running" and v["orbiter"]["t_end"] == 6.0
    assert v["orbiter"]["stopped_by"] is None


def test_human_summary_says_who_stopped_the_run(tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(TWO)
    result = runner.invoke(app, ["simulate", str(path), "-o", str(tmp_path / "out")])
    assert result.exit_code == 0
    assert "orbiter: stopped (by leaver: frame) at t = " in result.stdout



# -- progress -------------------------------------------------------------------------------

def test_simulate_progress_bar_keeps_its_width_at_80_columns(monkeypatch):
    import io

    from rich.console import Console

    from rubbersheet.cli import common, simulate

    console = Console(file=io.StringIO(), force_terminal=True, width=80)
    monkeypatch.setattr(common, "err", console)
    with common.run_progress(simulate.PROGRESS_LABEL) as advance:
        advance(0.5)
    lines = [line for line in console.file.getvalue().splitlines() if simulate.PROGRESS_LABEL in line]
    assert lines and max(line.count("━") + line.count("╸") + line.count("╺") for line in lines) >= 30
