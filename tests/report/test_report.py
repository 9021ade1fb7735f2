"""The report builds (quick mode) and renders in a real browser."""

import os
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rubbersheet.cli import app
from rubbersheet.report.html import data_uri

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARTIFACTS = Path(os.environ.get("RUBBERSHEET_ARTIFACTS", "test-artifacts"))

# reproduce --quick computes every section of the report (ensembles, the analog, a movie): the slow set
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "site"
    result = CliRunner().invoke(app, ["reproduce", "--quick", "-o", str(out)])
    assert result.exit_code == 0, result.output
    return out / "index.html"


def test_report_is_self_contained(report):
    html = report.read_text()
    assert "http://" not in html and "https://" not in html  # no network needed
    images = sorted(p.name for p in report.parent.glob("*.png"))
    assert len(images) >= 7
    for name in images:   # each figure beside the page is also inside it, as a data URI
        assert f'title="{name}"' in html and data_uri(report.parent / name) in html
    assert "differs" in html and "agrees" in html
    assert not list(report.parent.parent.glob(".*part"))


def test_report_opens_with_the_scorecard(report):
    html = report.read_text()
    start = html.index('<section id="')
    assert html.startswith('<section id="scorecard">', start)
    table = html[start:html.index("</section>", start)]
    assert "claims agree; held out:" in table
    assert table.count("<tr>") >= 26  # the header and one row per claim
    assert "controller-A4-escapes" in table and "not computed in a quick build" in table
    # the held-out claims judged with the shipped calibration: its summary, and its verdict where it differs
    assert "with the calibration shipped with the package, model default+calibrated:" in table
    cohesion = table[table.index("cohesion-time-m21-1.30: "):]  # its row (other rows' reasons name it too)
    assert "Calibrated (validate --calibrated): 25.0 s, agrees" in cohesion[:cohesion.index("</tr>")]


def test_report_follows_the_scorecard_with_the_predictions(report):
    html = report.read_text()
    second = html.index('<section id="', html.index("</section>"))
    assert html.startswith('<section id="predictions">', second)
    table = html[second:html.index("</section>", second)]
    assert "incline-speed-drop-5deg" in table and "parked-imu-tilt" in table
    assert "rubbersheet predict --only heavy-precession-at-rc-D9.6 --calibrated" in table


def test_report_compares_the_three_slope_models_with_the_experiments(report):
    html = report.read_text()
    start = html.index('<section id="models">')
    table = html[start:html.index("</section>", start)]
    assert "<th>height-profile (exact annulus)</th>" in table and "<th>tilt (default)</th>" in table
    assert "<th>the paper&#x27;s procedure (flat disc&#x27;s images, height-profile)</th>" in table
    first_row = table[table.index("<tbody>"):]
    first_row = first_row[:first_row.index("</tr>")]
    assert first_row.count("<td") == 9  # quantity, paper, a value and its agreement per model, the note
    assert "0.478 m" in first_row  # the paper's procedure's r_c on D = 13.9 cm (issue 21: about 0.479 m)
    for number in ("about 0.6 m", "+22 +- 16 deg", "+51 deg", "about 10 deg", "about 25 s and 12 s",
                   "A &gt;= 4 avoids contact", "D = 5.3 cm", "D = 9.6 cm"):
        assert number in table, number
    assert table.count("<tr>") >= 12  # the header and one row per experimental number


@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("CI"), reason="needs Debian's chromium")
def test_report_in_headless_chromium(report):
    from playwright.sync_api import sync_playwright

    assert CHROMIUM, "CI must install chromium (.ci/run)"
    errors = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=[
            "--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run"])
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(report.as_uri(), wait_until="load")
        sizes = page.evaluate("Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.naturalHeight])")
        cells = page.evaluate("Array.from(document.querySelectorAll('tbody tr')).map("
                              "r => [r.closest('table').tHead.rows[0].cells.length, "
                              "Array.from(r.cells).map(c => c.innerText.trim())])")
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        shot = ARTIFACTS / "report.png"
        page.screenshot(path=str(shot), full_page=True)
        browser.close()
    print(f"\nreport screenshot: {shot.resolve()}")
    assert errors == []
    assert sizes and all(ok and w > 0 and h > 0 for ok, w, h in sizes)
    assert cells and all(len(row) == n and all(row) for n, row in cells)
