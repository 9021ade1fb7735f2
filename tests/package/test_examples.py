"""Every example script runs to the end (the docs point users to them)."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted(p for p in (Path(__file__).resolve().parents[2] / "examples").glob("*.py")
                  if p.name != "__init__.py")

# 2-50 s each, some 2.5 minutes together: the slow set
pytestmark = pytest.mark.slow


def test_there_are_examples():
    assert len(EXAMPLES) >= 9


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_an_example_runs(script, tmp_path):
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Traceback" not in done.stderr


def test_the_example_sweep_runs(tmp_path):
    """docs/sweeps.md's first command."""
    sweep = Path(__file__).resolve().parents[2] / "examples" / "sweep_precession.toml"
    done = subprocess.run([sys.executable, "-m", "rubbersheet", "sweep", str(sweep), "-o", str(tmp_path / "p.nc")],
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "684 runs, 684 computed" in done.stdout + done.stderr and (tmp_path / "p.nc").is_file()
