"""Fuzz the readers and the scenario parser (issue 12): damaged recordings,
point clouds and scenarios end in exit 0 or 2, never a traceback.

Deterministic (fixed seeds); the damage: truncation, byte flips, deleted
header rows, NaN / inf / huge numbers, UTF-16, bare CR line ends, ragged rows.
"""

import math
import random

import numpy as np
import pytest
from typer.testing import CliRunner

from rubbersheet.cli import app
from rubbersheet.io.scenario import parse
from rubbersheet.sweep import parse_sweep

from support.motive import body_cells, header, quaternion_about_x

runner = CliRunner()
NUMBERS = ["nan", "inf", "-inf", "1e308", "-1e308", "1e999", "1e-320", "0", "-0", "9" * 400]


def plain_take() -> bytes:
    rows = [f"{k / 30:.5f},{0.6 * math.cos(k / 60):.5f},{0.6 * math.sin(k / 60):.5f}" for k in range(120)]
    return ("t,x,y\n" + "\n".join(rows) + "\n").encode()


def motive_take() -> bytes:
    lines = header(units="Meters", n=300, bodies=("car",))
    for frame in range(300):
        phi = frame / 120 / 3
        cells = [str(frame), f"{frame / 120:.6f}"] + body_cells(
            quaternion_about_x(3.0), (0.6 * math.cos(phi), -0.1, -0.6 * math.sin(phi)))
        lines.append(",".join(cells + ["", "", ""]))
    return ("\n".join(lines) + "\n").encode()


def point_cloud() -> bytes:
    rng = np.random.default_rng(0)
    r, phi = rng.uniform(0.1, 1.1, 40), rng.uniform(0, 2 * np.pi, 40)
    z = -0.139 * np.log(r / 1.2) / np.log(0.05 / 1.2)
    return ("x,y,z\n" + "".join(f"{a:.5f},{b:.5f},{c:.5f}\n" for a, b, c in
                               zip(r * np.cos(phi), r * np.sin(phi), z))).encode()


SCENARIO = b"""[membrane]
preset = "paper-D13.9"
lam = 6.5

[[vehicle]]
name = "car"
preset = "paper-heavy"
speed = 0.2
r0 = 0.6
phi0 = 10.0
heading0 = 90.0
mass = 0.165

[[vehicle]]
name = "other"
mass = 0.045
radius = 0.04
speed = 0.15
r0 = 0.9
[vehicle.controller]
kind = "tilt"
gain = 4.0
gamma0 = 15.0

[run]
duration = 2.0
sample_rate = 20.0
rtol = 1e-8
"""


def damaged(seed_bytes: bytes, rng: random.Random, numeric_lines_from: int):
    """(label, bytes) for each kind of damage, a few of each."""
    text = seed_bytes.decode()
    lines = text.split("\n")
    out = []
    for k in range(4):
        cut = rng.randrange(1, len(seed_bytes))
        out.append((f"truncated at {cut}", seed_bytes[:cut]))
    for k in range(4):
        data = bytearray(seed_bytes)
        for _ in range(1 + k * 3):
            data[rng.randrange(len(data))] = rng.randrange(256)
        out.append((f"{1 + k * 3} bytes flipped", bytes(data)))
    for k in range(min(numeric_lines_from + 1, 7)):
        out.append((f"line {k + 1} deleted", "\n".join(lines[:k] + lines[k + 1:]).encode()))
    for number in NUMBERS:
        row = rng.randrange(numeric_lines_from, len(lines) - 1)
        cells = lines[row].split(",")
        cells[rng.randrange(len(cells))] = number
        out.append((f"{number[:10]} in line {row + 1}", "\n".join(lines[:row] + [",".join(cells)]
                                                                  + lines[row + 1:]).encode()))
    out.append(("UTF-16", text.encode("utf-16")))
    out.append(("UTF-16 big-endian without a mark", text.encode("utf-16-be")))
    out.append(("bare CR", text.replace("\n", "\r").encode()))
    out.append(("CRLF", text.replace("\n", "\r\n").encode()))
    for k in range(3):
        row = rng.randrange(numeric_lines_from, len(lines) - 1)
        cells = lines[row].split(",")
        cells = cells[:rng.randrange(len(cells))] if k % 2 == 0 else cells + ["1.0"] * (k + 1)
        out.append((f"ragged line {row + 1}", "\n".join(lines[:row] + [",".join(cells)] + lines[row + 1:]).encode()))
    out.append(("empty", b""))
    return out


def cases():
    rng = random.Random(12)
    plain = damaged(plain_take(), rng, 1)
    motive = damaged(motive_take(), rng, 7)
    cloud = damaged(point_cloud(), rng, 1)
    return ([("analyze", label, data) for label, data in plain]
            + [("analyze", label, data) for label, data in motive]
            + [("fit-membrane", label, data) for label, data in cloud[::2]])


def _exit_0_or_2(result, what):
    assert result.exit_code in (0, 2), (what, result.exit_code, result.output, result.exception)
    assert result.exception is None or isinstance(result.exception, SystemExit), (what, result.exception)
    assert "Traceback" not in result.output, what
    if result.exit_code == 2:
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("error:") and len(lines[0]) < 600, (what, result.stderr)


@pytest.mark.slow  # some 18 s of damaged files through every reader
def test_damaged_recordings_and_point_clouds(tmp_path):
    exits = {0: 0, 2: 0}
    for n, (command, label, data) in enumerate(cases()):
        path = tmp_path / f"case{n}.csv"
        path.write_bytes(data)
        args = [command, str(path), "-o", str(tmp_path / "out"), "--json"]
        if command == "fit-membrane":
            args += ["--depression", "0.139"]
        result = runner.invoke(app, args)
        _exit_0_or_2(result, f"{command} {label}")
        exits[result.exit_code] += 1
    assert exits[0] >= 10 and exits[2] >= 20   # both kinds of ending are exercised


def scenario_cases():
    rng = random.Random(7)
    out = damaged(SCENARIO, rng, 0)
    text = SCENARIO.decode()
    numbers = [line for line in text.split("\n") if " = " in line and line.split(" = ")[1][:1] in "0123456789-"]
    for line in numbers:
        for value in ("nan", "inf", "-inf", "1e308", "-1e308", "1e-300", "-1e-300", "0", "9223372036854775807",
                      "true", '"x"', "[]", "{}"):
            key = line.split(" = ")[0]
            out.append((f"{key} = {value}", text.replace(line, f"{key} = {value}", 1).encode()))
    return out


def test_damaged_scenarios_are_valid_or_refused_in_one_line():
    """What the CLI wraps (``reports_bad_input``): a scenario or a ValueError,
    nothing else; and the sweep parser on the same damage."""
    allowed, refused = 0, 0
    for label, data in scenario_cases():
        text = data.decode("utf-8", errors="replace")
        try:
            parse(text, "fuzz.toml")
            allowed += 1
        except ValueError as exc:
            message = str(exc)
            assert "\n" not in message.strip() or "not valid TOML" in message, (label, message)
            assert message.startswith("fuzz.toml"), (label, message)
            refused += 1
        try:
            parse_sweep(text.replace("[membrane]", "[base.membrane]").replace("[[vehicle]]", "[[base.vehicle]]")
                        .replace("[vehicle.controller]", "[base.vehicle.controller]").replace("[run]", "[base.run]")
                        + '\n[axes]\n"vehicle.0.r0" = {start = 0.5, stop = 0.7, num = 3}\n', "fuzz-sweep.toml")
        except ValueError:
            pass
    assert allowed >= 5 and refused >= 60


@pytest.mark.parametrize("value", ["nan", "inf", "1e308", "1e-300"])
def test_damaged_scenario_from_the_command_line(tmp_path, value):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.decode().replace("speed = 0.2", f"speed = {value}"))
    result = runner.invoke(app, ["simulate", str(path), "-o", str(tmp_path / "out")])
    _exit_0_or_2(result, value)
    assert result.exit_code == 2 and "vehicle.0.speed" in result.stderr
