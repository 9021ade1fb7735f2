"""Sweep results that must not mislead (issue 12): linspace axes are the
decimals a user types, a journal of a changed sweep file is refused, a file
that is not a sweep is never replaced, and the progress rate counts runs over
the whole time."""

from typer.testing import CliRunner

from rubbersheet.cli import app
from support.scenarios import one_car

runner = CliRunner()

ORBIT = one_car(1.0, 10.0, name="car")


def _sweep_files(tmp_path, axes):
    (tmp_path / "orbit.toml").write_text(ORBIT)
    path = tmp_path / "s.toml"
    path.write_text(f'base = "orbit.toml"\n\n[axes]\n{axes}\n')
    return path


def test_linspace_axes_are_the_decimals_a_user_types_and_sel_finds_them(tmp_path):
    from rubbersheet.sweep.run import read_dataset

    path = _sweep_files(tmp_path, '"vehicle.0.r0" = {start = 0.3, stop = 0.9, num = 7}')
    result = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "s.nc"), "--json"])
    assert result.exit_code == 0, result.output
    ds = read_dataset(tmp_path / "s.nc")
    assert list(ds["vehicle.0.r0"].values) == [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
    point = ds.sel({"vehicle.0.r0": 0.6})
    assert float(point.r_max.sel(vehicle="car")) >= 0.6 - 1e-9


def test_decimal_linspace_against_numpy():
    import numpy as np

    from rubbersheet.sweep.spec import decimal_linspace

    for start, stop, num in [(0.3, 0.9, 7), (0.0, 1.0, 4), (60.0, 120.0, 101), (1.1, 0.2, 13), (0.25, 1.0, 76)]:
        ours = np.array(decimal_linspace(start, stop, num))
        np.testing.assert_allclose(ours, np.linspace(start, stop, num), rtol=4e-16, atol=1e-15)
        assert ours[0] == start and ours[-1] == stop
    assert decimal_linspace(0.25, 1.0, 76)[1] == 0.26 and decimal_linspace(0.0, 1.0, 11)[3] == 0.3


def test_resume_with_a_changed_sweep_file_refuses(tmp_path):
    path = _sweep_files(tmp_path, '"vehicle.0.r0" = [0.5, 0.6]')
    out = tmp_path / "s.nc"
    assert runner.invoke(app, ["sweep", str(path), "-o", str(out)]).exit_code == 0
    before = out.read_bytes()
    again = runner.invoke(app, ["sweep", str(path), "-o", str(out), "--resume"])
    assert again.exit_code == 0 and "0 computed" in again.stdout and "2 from" in again.stdout
    path.write_text(path.read_text().replace("[0.5, 0.6]", "[0.5, 0.7]"))
    result = runner.invoke(app, ["sweep", str(path), "-o", str(out), "--resume"])
    assert result.exit_code == 2
    message = " ".join(result.stderr.split())
    assert "does not match" in message and "without --resume" in message
    assert out.read_bytes() == before
    assert runner.invoke(app, ["sweep", str(path), "-o", str(out)]).exit_code == 0  # asked: afresh
    assert out.read_bytes() != before


def test_sweep_never_replaces_a_file_that_is_not_a_sweep(tmp_path):
    path = _sweep_files(tmp_path, '"vehicle.0.r0" = [0.5, 0.6]')
    out = tmp_path / "mine.nc"
    out.write_text("the user's")
    result = runner.invoke(app, ["sweep", str(path), "-o", str(out)])
    assert result.exit_code == 2 and "not the output of a rubbersheet sweep" in " ".join(result.stderr.split())
    assert out.read_text() == "the user's"
    assert not list(tmp_path.glob("*.journal"))


def test_progress_rate_counts_runs_over_the_whole_time():
    import io
    import time

    from rich.console import Console

    from rubbersheet.sweep.run import _Progress, format_rate

    console = Console(file=io.StringIO(), force_terminal=True, width=120)
    bar = _Progress(console, 10, 0, "t")
    time.sleep(0.5)
    bar.advance(5)
    bar.advance(5)  # two chunks that finish together
    task = bar.bar.tasks[0]
    shown = [str(column.render(task)) for column in bar.bar.columns if type(column).__name__ == "RateColumn"]
    bar.close()
    rate = float(shown[0].split(" runs/s")[0].replace(",", ""))
    assert task.speed is None or task.speed > 50  # rich's own estimate: hundreds of runs/s
    assert 5 < rate <= 20          # 10 runs in 0.5 s or a little more, not hundreds
    assert format_rate(0.885) == "0.885" and format_rate(1234.4) == "1,234" and format_rate(56.71) == "56.7"
