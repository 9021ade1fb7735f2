"""Many vehicles: the pair interaction, FMM against direct sums, contact, and bad
input (issue 6). The paper's two-vehicle experiments: experiments/test_two_vehicle.py."""

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from rubbersheet import Membrane
from rubbersheet.cli import app
from rubbersheet.engine import contact, coupling, swarm
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.layout import MASS, NP, RADIUS
from rubbersheet.engine.simulate import simulate
from rubbersheet.physics import greens
from rubbersheet.physics.vehicle import Vehicle

DISC = Membrane.preset("paper-flat")
ANNULUS = Membrane.preset("paper-D13.9")
runner = CliRunner()
needs_fmm = pytest.mark.skipif(not coupling.fmm_available(),
                               reason="pyfmmlib is not installed (a dependency: pip install pyfmmlib)")


def scaled(p, sheet):
    return (p[:, 0] + 1j * p[:, 1]) / sheet.radius


def cloud(sheet, n, radius, seed):
    """n vehicles at random, some at the frame, some at the cap (or the centre)."""
    pos = swarm.swarm_positions(n, radius, sheet.cap_radius + radius if sheet.has_cap else 0.0,
                                sheet.radius - radius, "random", seed)
    pos[0] = (sheet.radius - radius, 0.0)                              # touching the frame
    pos[1] = (0.0, sheet.cap_radius + radius + 1e-9) if sheet.has_cap else (0.0, 0.0)
    keep = np.ones(n, bool)
    for k in (0, 1):
        d = np.hypot(*(pos[2:] - pos[k]).T)
        keep[2:] &= d > 2 * radius
    pos = pos[keep]
    rng = np.random.default_rng(seed)
    return pos, rng.uniform(0.5e-3, 2e-3, len(pos))


def coupling_of(sheet, pos, masses, radius):
    """U_i and grad U_i from the checked API (greens.coupled_heights minus the lone terms)."""
    z, g = sheet.vehicle_heights(pos, masses, radius), sheet.vehicle_tilt_gradients(pos, masses, radius)
    lone = [greens.lone_height(x, y, m, radius, sheet.sheet) for (x, y), m in zip(pos, masses)]
    k = 1 / (2 * math.pi * sheet.areal_density * sheet.lam)
    u = (z - np.array([v[0] for v in lone])) / k
    grad = (g - np.array([v[1:] for v in lone])) / k * sheet.radius
    return u, grad


# -- the pair interaction -----------------------------------------------------

@pytest.mark.parametrize("sheet", [DISC, ANNULUS], ids=["disc", "annulus"])
def test_pair_interaction_is_reciprocal_and_derives_from_one_energy(sheet):
    """U_i / m_j = U_j / m_i (G is symmetric), and m_i grad_i U_i is the gradient
    of the pair energy W = sum_{i<j} m_i m_j 2 pi G with respect to r_i."""
    pos = np.array([[0.5, 0.1], [-0.2, 0.7], [0.3, -0.6]])
    m = np.array([0.165, 0.226, 0.1])
    u, grad = coupling.direct_coupling(scaled(pos, sheet), m, sheet.sheet, True)
    pair = lambda i, j: greens.pair_green(complex(*pos[i]) / sheet.radius, complex(*pos[j]) / sheet.radius,
                                          sheet.sheet)[0]
    for i in range(3):
        for j in range(3):
            if i != j:
                assert pair(i, j) == pytest.approx(pair(j, i), rel=1e-13)

    def energy(p):
        return 0.5 * np.sum(m * coupling.direct_coupling(scaled(p, sheet), m, sheet.sheet, True)[0])

    h = 1e-5  # m: central differences, truncation and roundoff both ~1e-10 here
    scale = np.abs(m[:, None] * grad).max()
    for i in range(3):
        for axis in range(2):
            plus, minus = pos.copy(), pos.copy()
            plus[i, axis] += h
            minus[i, axis] -= h
            dW = (energy(plus) - energy(minus)) / (2 * h) * sheet.radius
            assert m[i] * grad[i, axis] == pytest.approx(dW, abs=1e-7 * scale)


@pytest.mark.parametrize("sheet", [DISC, ANNULUS], ids=["disc", "annulus"])
def test_pair_interaction_is_symmetric_under_rotation_and_reflection(sheet):
    pos = np.array([[0.45, 0.2], [-0.3, 0.55], [0.1, -0.8], [0.7, -0.1]])
    m = np.array([0.165, 0.2, 0.1, 0.3])
    _, grad = coupling.direct_coupling(scaled(pos, sheet), m, sheet.sheet, False)
    angle = 0.7
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    _, turned = coupling.direct_coupling(scaled(pos @ rot.T, sheet), m, sheet.sheet, False)
    np.testing.assert_allclose(turned, grad @ rot.T, atol=1e-12 * np.abs(grad).max())
    mirror = pos * [1, -1]
    _, flipped = coupling.direct_coupling(scaled(mirror, sheet), m, sheet.sheet, False)
    np.testing.assert_allclose(flipped, grad * [1, -1], atol=1e-12 * np.abs(grad).max())
    # two equal cars placed symmetrically about the x axis feel mirrored pulls
    pair = np.array([[0.6, 0.25], [0.6, -0.25]])
    _, g2 = coupling.direct_coupling(scaled(pair, sheet), np.array([0.165, 0.165]), sheet.sheet, False)
    np.testing.assert_allclose(g2[1], g2[0] * [1, -1], rtol=1e-12)
    assert g2[1, 1] < 0 < g2[0, 1]  # downhill, -grad z, points from each car to the other


# -- FMM against the direct sum -----------------------------------------------

@needs_fmm
@pytest.mark.parametrize("sheet", [DISC, ANNULUS, Membrane.preset("paper-D5.3"),
                                   Membrane.preset("paper-D13.9", green="disc")],
                         ids=["disc", "annulus-D13.9", "annulus-D5.3", "cap-with-disc-images"])
def test_fmm_and_direct_sum_agree_with_the_product_formula(sheet):
    pos, m = cloud(sheet, 700, 0.002, 7)
    u_ref, g_ref = coupling_of(sheet, pos, m, 0.002)  # greens.pair_green, independent
    zeta = scaled(pos, sheet)
    u_d, g_d = coupling.direct_coupling(zeta, m, sheet.sheet, True)
    u_f, g_f = coupling.fmm_coupling(zeta, m, sheet.sheet, True)
    for g in (g_d, g_f):
        assert np.abs(g - g_ref).max() / np.abs(g_ref).max() < 1e-8
        assert np.median(np.hypot(*(g - g_ref).T) / np.hypot(*g_ref.T)) < 1e-10
    for u in (u_d, u_f):
        assert np.abs(u - u_ref).max() / np.abs(u_ref).max() < 1e-8
    assert np.abs(g_f - g_d).max() / np.abs(g_d).max() < 1e-10


@needs_fmm
def test_engine_kernels_agree_and_the_method_switches_by_n():
    sheet = ANNULUS
    pos, m = cloud(sheet, 400, 0.002, 3)
    n = len(pos)
    y = np.zeros(3 * n)
    y[0::3], y[1::3] = pos.T
    run = np.zeros(NP * n)
    run[MASS::NP], run[RADIUS::NP] = m, 0.002
    a, b = np.empty((n, 2)), np.empty((n, 2))
    coupling.direct_slopes(0.0, y, run, sheet.sheet, a)
    coupling.fmm_slopes(0.0, y, run, sheet.sheet, b)
    ref = sheet.vehicle_tilt_gradients(pos, m, 0.002)  # the engine drives by the membrane's slope model
    assert np.abs(a - ref).max() / np.abs(ref).max() < 1e-12
    assert np.abs(b - ref).max() / np.abs(ref).max() < 1e-8
    z, g = np.empty(n), np.empty((n, 2))
    coupling.fmm_heights(0.0, y, run, sheet.sheet, z, g)
    np.testing.assert_allclose(z, sheet.vehicle_heights(pos, m, 0.002), rtol=1e-9)
    field = MembraneField(sheet)
    assert swarm.coupling_method(field, 2, True) == "per-vehicle"
    assert swarm.coupling_method(field, 200, True) == "direct"
    assert swarm.coupling_method(field, swarm.fmm_threshold(sheet.sheet), True) == "fmm"
    assert swarm.coupling_method(field, 10**5, False) == "per-vehicle"


@pytest.mark.slow
@needs_fmm
def test_coupled_run_is_the_same_with_direct_sum_and_fmm():
    sheet = DISC
    pos = swarm.swarm_positions(120, 0.01, 0.3, 0.9, "random", 5)
    car = Vehicle(mass=0.01, radius=0.01, com_offset=0.002)
    phi = np.arctan2(pos[:, 1], pos[:, 0])
    start = np.column_stack([pos, phi + math.pi / 2])
    runs = [simulate(MembraneField(sheet), [car] * len(pos), start, 1.0, sample_rate=2.0, rtol=1e-9,
                     atol=1e-12, coupling=method, stop_on=("cap", "frame")) for method in ("direct", "fmm")]
    assert [r.coupling for r in runs] == ["direct", "fmm"]
    np.testing.assert_allclose(runs[0].final, runs[1].final, atol=1e-8)
    np.testing.assert_allclose(runs[0].observed, runs[1].observed, atol=1e-9)


# -- contact among many ---------------------------------------------------------

def test_grid_finds_the_smallest_gap_and_the_touching_pairs():
    rng = np.random.default_rng(2)
    n = 600
    pos = rng.uniform(-0.5, 0.5, (n, 2))
    radii = rng.uniform(0.002, 0.01, n)
    groups = np.full(n, -1, np.int64)
    groups[:10] = 0                       # a rigid group: its pairs do not count
    d = np.hypot(*(pos[:, None] - pos[None]).transpose(2, 0, 1)) - radii[:, None] - radii[None]
    same = (groups[:, None] == groups[None]) & (groups[:, None] >= 0)
    d[same | np.eye(n, dtype=bool)] = np.inf
    y = np.zeros(3 * n)
    y[0::3], y[1::3] = pos.T
    run = np.zeros(NP * n)
    run[RADIUS::NP] = radii
    value = contact.min_gap(y, run, groups)
    assert (value <= 0) == (d.min() <= 0)
    if d.min() < 2 * radii.max():
        assert value == pytest.approx(d.min(), abs=1e-15)
    pi, pj = contact.touching_pairs(pos, radii, groups, 0.0)
    expected = {(i, j) for i, j in zip(*np.nonzero(np.triu(d <= 0)))}
    assert set(zip(pi.tolist(), pj.tolist())) == expected and expected


def test_rigid_groups_move_rigidly_and_a_pair_keeps_its_distance():
    rng = np.random.default_rng(4)
    n = 7
    y = rng.normal(size=3 * n)
    dydt = rng.normal(size=3 * n)
    free = dydt.copy()
    groups = np.array([0, 0, 1, 1, 1, -1, -1])
    contact.rigid_groups(y, dydt, groups, 2)
    p, v = y.reshape(n, 3)[:, :2], dydt.reshape(n, 3)[:, :2]
    for i, j in [(0, 1), (2, 3), (2, 4), (3, 4)]:
        assert np.dot(p[i] - p[j], v[i] - v[j]) == pytest.approx(0, abs=1e-12)  # distances fixed
    np.testing.assert_array_equal(dydt[15:], free[15:])           # vehicles alone: unchanged
    np.testing.assert_array_equal(dydt[2::3], free[2::3])         # headings: their own law
    w = free.reshape(n, 3)[:, :2]
    np.testing.assert_allclose(v[:2].mean(0), w[:2].mean(0))       # the centre moves with the mean drive
    e = (p[0] - p[1]) / np.linalg.norm(p[0] - p[1])
    np.testing.assert_allclose(v[0] - w[0], -e * np.dot(w[0] - w[1], e) / 2, atol=1e-12)


@pytest.mark.slow
def test_cohering_cars_go_on_as_one_rigid_pair():
    """Head-on start: they touch after ~0.4 s, then move together at fixed distance."""
    car = Vehicle.preset("paper-heavy")
    start = [(-0.15, 0.3, 0.0), (0.15, 0.3, math.pi * 0.9)]
    stop = simulate(MembraneField(DISC), [car, car], start, 5.0, sample_rate=20.0)
    run = simulate(MembraneField(DISC), [car, car], start, 5.0, sample_rate=20.0, contact="cohere")
    assert stop.outcome == ["contact", "contact"] and run.outcome == ["running", "running"]
    (t, i, j), = run.contacts
    assert (i, j) == (0, 1) and t == pytest.approx(stop.t_end[0], abs=1e-9)
    after = run.times > t
    d = np.hypot(*(run.states[after, 0, :2] - run.states[after, 1, :2]).T)
    np.testing.assert_allclose(d, 2 * car.radius, atol=1e-8)
    assert np.all(run.groups == 0)
    centre = run.states[:, :, :2].mean(axis=1)
    assert np.hypot(*(centre[-1] - centre[np.argmax(after)])) > 0.1  # the pair keeps driving


# -- bad input ---------------------------------------------------------------------

def test_overlapping_start_and_too_many_vehicles_are_refused():
    car = Vehicle.preset("paper-heavy")
    with pytest.raises(ValueError, match="overlap at the start"):
        simulate(MembraneField(DISC), [car, car], [(0.5, 0.0, 0.0), (0.55, 0.02, 0.0)], 1.0)
    with pytest.raises(ValueError, match=r"would need about .* GiB"):
        swarm.check_memory(10**9, 7201)
    with pytest.raises(ValueError, match="contact"):
        simulate(MembraneField(DISC), [car], [(0.5, 0.0, 0.0)], 1.0, contact="bounce")


SWARM = """
[membrane]
preset = "paper-flat"
[swarm]
count = {count}
mass = 0.001
radius = 0.002
com_offset = 0.0004
speed = 0.2
[run]
duration = 60.0
"""

CONTROLLED = """
[membrane]
preset = "paper-flat"
[[vehicle]]
preset = "paper-heavy"
speed = 0.15
r0 = 0.6
[vehicle.controller]
kind = "tilt"
gain = {gain}
gamma0 = {gamma0}
"""


OVERLAP = """
[membrane]
preset = "paper-flat"
[[vehicle]]
name = "a"
preset = "paper-heavy"
speed = 0.2
r0 = 0.5
[swarm]
count = 50
mass = 0.01
radius = 0.03
speed = 0.2
r_min = 0.45
r_max = 0.55
seed = 1
[run]
duration = 1.0
"""


@pytest.mark.parametrize("text, words", [
    (SWARM.format(count=10**9), ["swarm.count", "would need about", "GiB"]),
    (OVERLAP, ["overlap", "'a'"]),
    (CONTROLLED.format(gain=-1, gamma0=15) + "[run]\nduration = 1.0\n", ["gain", "[0, 100]"]),
    (CONTROLLED.format(gain=4, gamma0=95) + "[run]\nduration = 1.0\n", ["gamma0", "(0, 90)"]),
    (CONTROLLED.format(gain=4, gamma0=15) + "[run]\nduration = 1.0\ncontact = 'bounce'\n", ["contact"]),
])
def test_cli_refuses_bad_input_with_exit_code_2(tmp_path, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    result = runner.invoke(app, ["simulate", str(path), "-o", str(tmp_path)])
    assert result.exit_code == 2, result.output
    for word in words:
        assert word in result.output
    assert not list(tmp_path.glob("*.nc"))


def test_cli_presets_list_run_and_refuse(tmp_path):
    listed = runner.invoke(app, ["simulate", "--list-presets"])
    assert listed.exit_code == 0 and "cohesion-m21-1.37" in listed.output and "controller-A4" in listed.output
    for bad in (["simulate", "--preset", "no-such"], ["simulate", "--preset", "controller-A200"],
                ["simulate"]):
        assert runner.invoke(app, bad + ["-o", str(tmp_path)]).exit_code == 2
    import json

    result = runner.invoke(app, ["simulate", "--preset", "controller-A4", "-o", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["experiment"]["touched"] is True and summary["experiment"]["initial_speed"] == 0.0075
    assert (tmp_path / "controller-A4-controller.png").stat().st_size > 10_000
    # the preset is named after Fig. 8, whose controlled car escapes: the output says the model contradicts it
    assert [n.split(" (")[0] for n in summary["notes"]] == [
        "note: the model contradicts the paper's claim controller-A4-escapes"]
