"""The vehicle engine: invariants, limits and independent SciPy implementations."""

import math

import numba as nb
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from rubbersheet import Membrane
from rubbersheet.engine.fields import MembraneField, function_field, grid_field
from rubbersheet.engine.simulate import initial_state, pack_vehicles, simulate
from rubbersheet.physics import speed as speed_laws
from rubbersheet.physics.vehicle import GRAVITY, Vehicle
from rubbersheet.analysis.orbits import clean_apsides

SHEET = Membrane.preset("paper-D13.9")
FIELD = MembraneField(SHEET)
HEAVY = Vehicle.preset("paper-heavy")
V = 0.2


def lone_slope(membrane, vehicle, r):
    _, grad = membrane.lone_vehicle_heights([[r, 0.0]], vehicle.mass, vehicle.radius)
    return grad[0, 0]


def circular_radius(membrane, vehicle, v=V):
    """r_c with k(r_c) = v^2 / r_c, k = C g dz/dr (paper eq. reformulate2)."""
    return brentq(lambda r: vehicle.turning * GRAVITY * lone_slope(membrane, vehicle, r) - v**2 / r,
                  0.3, 0.9, xtol=1e-14)


def test_speed_is_kept_exactly_over_120_s():
    from rubbersheet.engine.simulate import compiled

    run = simulate(FIELD, [HEAVY], [initial_state(0.8, 0.0, math.radians(70))], 120.0)
    assert run.outcome == ["running"]
    rhs, _ = compiled(FIELD, speed_laws.constant_speed)
    table = pack_vehicles([HEAVY], [(V,)]).ravel()
    dydt = np.empty(3)
    worst = 0.0
    for y in run.states[::60, 0]:
        rhs(0.0, y.copy(), (FIELD.data, FIELD.bounds), table, dydt)
        worst = max(worst, abs(math.hypot(dydt[0], dydt[1]) / V - 1))
    assert worst < 1e-10
    np.testing.assert_allclose(run.observed[:, 0, 1], V, rtol=1e-12)
    # and the sampled path itself: chord lengths at 120 Hz match v dt to O(dt^2 curvature)
    chords = np.hypot(*np.diff(run.states[:, 0, :2], axis=0).T)
    assert np.max(np.abs(chords * 120 / V - 1)) < 1e-5


def test_circular_orbit_stays_circular_for_ten_orbits():
    rc = circular_radius(SHEET, HEAVY)
    period = 2 * math.pi * rc / V
    run = simulate(FIELD, [HEAVY], [initial_state(rc, 0.0, math.pi / 2)], 10 * period,
                   rtol=1e-11, atol=1e-13)
    r = np.hypot(run.states[:, 0, 0], run.states[:, 0, 1])
    assert np.max(np.abs(r - rc)) < 1e-6
    assert run.outcome == ["running"]


@pytest.mark.slow
def test_no_slope_means_a_straight_line():
    @nb.njit
    def level(x, y, t):
        return -0.05

    field = function_field(level, frame_radius=5.0)
    run = simulate(field, [HEAVY], [(0.1, -0.2, 0.3)], 10.0)
    expected = np.array([0.1, -0.2]) + V * run.times[:, None] * np.array([math.cos(0.3), math.sin(0.3)])
    np.testing.assert_allclose(run.states[:, 0, :2], expected, atol=1e-12)
    np.testing.assert_allclose(run.states[:, 0, 2], 0.3, atol=1e-15)


# -- independent SciPy implementation of eqs. eomGen1/2 with S9 heights -------

def paper_heights(positions, masses, radius, membrane):
    """paper eq. analSlnMem on the disc (written here independently), for
    positions (..., n, 2): the heights (..., n) of many configurations at once."""
    R, lam, sigma = membrane.radius, membrane.lam, membrane.areal_density
    p, m = np.asarray(positions, float), np.asarray(masses, float)
    r2 = np.sum(p * p, axis=-1)                                   # |r_i|^2
    value = math.pi / 2 * (r2 - R**2) + m / sigma * np.log(radius * R / (R**2 - r2))
    image = (R**2 / r2)[..., None] * p                            # (R / |r_j|)^2 r_j
    d_car, d_image = p[..., :, None, :] - p[..., None, :, :], p[..., :, None, :] - image[..., None, :, :]
    to_car = np.hypot(d_car[..., 0], d_car[..., 1])               # [i, j] = |r_i - r_j|
    to_image = np.hypot(d_image[..., 0], d_image[..., 1])         # |r_i - image_j|
    other = ~np.eye(p.shape[-2], dtype=bool)                      # j != i
    with np.errstate(divide="ignore"):
        pair = m / sigma * (np.log(to_car / to_image) - np.log(np.sqrt(r2) / R)[..., None, :])
    value += np.sum(np.where(other, pair, 0.0), axis=-1)
    return value / (2 * math.pi * lam)


def paper_rhs(membrane, masses, radius, C):
    h = 1e-6

    def rhs(t, s):
        n = len(s) // 4
        state = s.reshape(n, 4)
        # every car moved by +-h along x and y, the others in place: configurations [i, axis, sign]
        moved = np.broadcast_to(state[:, :2], (n, 2, 2, n, 2)).copy()
        for i in range(n):
            for axis in range(2):
                moved[i, axis, 0, i, axis] += h
                moved[i, axis, 1, i, axis] -= h
        z = paper_heights(moved, masses, radius, membrane)         # (n, 2, 2, n)
        car = np.arange(n)
        grad = (z[car, :, 0, car] - z[car, :, 1, car]) / (2 * h)  # central differences of z_i, (n, 2)
        dx, dy = -grad[:, 0], -grad[:, 1]
        vx, vy = state[:, 2], state[:, 3]
        cross = (dx * vy - dy * vx) / (vx**2 + vy**2)
        return np.column_stack([vx, vy, C * GRAVITY * vy * cross, -C * GRAVITY * vx * cross]).ravel()

    return rhs


@pytest.mark.parametrize("starts", [
    pytest.param([(0.6, 0.0, 90.0)], id="one"),
    pytest.param([(0.6, 0.0, 90.0), (0.6, 45.0, 90.0)], id="two-coupled"),
])
def test_agrees_with_an_independent_scipy_implementation(starts):
    """The paper's own model (slope = gradient of the height profile, eq.
    analSlnMem) against eqs. eomGen1/2 written independently."""
    disc = Membrane.preset("paper-flat", slope="height-profile")
    masses = [0.165, 0.165 * 1.37][:len(starts)]
    cars = [Vehicle(mass=m, radius=0.05, com_offset=0.01) for m in masses]
    initial = [initial_state(r, math.radians(p), math.radians(h)) for r, p, h in starts]
    run = simulate(MembraneField(disc), cars, initial, 30.0, sample_rate=1.0, rtol=1e-12, atol=1e-14)
    s0 = np.concatenate([[x, y, V * math.cos(psi), V * math.sin(psi)] for x, y, psi in initial])
    ref = solve_ivp(paper_rhs(disc, masses, 0.05, cars[0].turning), (0, 30.0), s0, method="DOP853",
                    rtol=1e-12, atol=1e-14)
    end = ref.y[:, -1].reshape(len(starts), 4)[:, :2]
    np.testing.assert_allclose(run.final[:, :2], end, atol=1e-7)


def test_axisymmetric_form_agrees():
    """paper eqs. reformulate1/2 in polar coordinates, k(r) = C g dz/dr."""
    k = lambda r: HEAVY.turning * GRAVITY * lone_slope(SHEET, HEAVY, r)

    def polar_rhs(t, s):
        r, phi, rdot, phidot = s
        vr, vphi = rdot, r * phidot
        v = math.hypot(vr, vphi)
        sin_theta = vphi / v
        a = k(r) * sin_theta
        return [rdot, phidot, r * phidot**2 - a * sin_theta, (a / r) * (vr / v) - 2 * rdot * phidot / r]

    heading = math.radians(75)
    ref = solve_ivp(polar_rhs, (0, 20.0), [0.7, 0.0, V * math.cos(heading), V * math.sin(heading) / 0.7],
                    method="DOP853", rtol=1e-12, atol=1e-14)
    run = simulate(FIELD, [HEAVY], [initial_state(0.7, 0.0, heading)], 20.0, sample_rate=1.0,
                   rtol=1e-12, atol=1e-14)
    r_end, phi_end = ref.y[0, -1], ref.y[1, -1]
    np.testing.assert_allclose(run.final[0, :2], [r_end * math.cos(phi_end), r_end * math.sin(phi_end)],
                               atol=1e-7)


def test_imbalance_changes_eccentricity_as_exp_minus_epsilon_phi_over_2():
    """paper S2, eq. analApprx: the radial oscillation's envelope decays
    like exp(-epsilon phi / 2) for a counter-clockwise orbit."""
    rc = circular_radius(SHEET, HEAVY)
    for epsilon in (0.03, -0.03):
        car = Vehicle.preset("paper-heavy", epsilon=epsilon)
        run = simulate(FIELD, [car], [initial_state(rc + 0.01, 0.0, math.pi / 2)], 150.0)
        aps = clean_apsides(run.apsides[0])
        t, r, kind = aps[:, 0], aps[:, 1], aps[:, 3]
        # azimuth travelled at each apsis, from the sampled unwrapped angle
        phi = np.interp(t, run.times, np.unwrap(np.arctan2(run.states[:, 0, 1], run.states[:, 0, 0])))
        amplitude = np.abs(np.diff(r)) / 2
        mid = (phi[1:] + phi[:-1]) / 2
        slope = np.polyfit(mid, np.log(amplitude), 1)[0]
        assert slope == pytest.approx(-epsilon / 2, rel=0.05)


def test_independent_batch_equals_lone_runs():
    """A batch's Run (assembled for all runs at once) holds what each run gives alone:
    states, observations, outcome (one run ends at the cap), end and apsides."""
    starts = [initial_state(0.6, 0.0, math.pi / 2), initial_state(0.5, 1.0, math.radians(120)),
              initial_state(0.5, 0.0, math.radians(170))]
    batch = simulate(FIELD, [HEAVY] * 3, starts, 20.0, coupled=False)
    assert batch.outcome == ["running", "running", "cap"]
    for i, start in enumerate(starts):
        lone = simulate(FIELD, [HEAVY], [start], 20.0)
        np.testing.assert_array_equal(batch.states[:, i], lone.states[:, 0])
        np.testing.assert_array_equal(batch.observed[:, i], lone.observed[:, 0])
        assert batch.outcome[i] == lone.outcome[0]
        assert batch.t_end[i] == lone.t_end[0]
        np.testing.assert_array_equal(batch.apsides[i], lone.apsides[0])
    assert len(batch.apsides[0]) > 2 and len(batch.apsides[2]) < len(batch.apsides[0])


def test_cap_event_is_located_on_the_rim():
    run = simulate(FIELD, [HEAVY], [initial_state(0.5, 0.0, math.radians(170))], 30.0)
    assert run.outcome == ["cap"]
    r_end = math.hypot(*run.final[0, :2])
    # 1e-9 s at 0.2 m/s is 2e-10 m
    assert abs(r_end - (SHEET.cap_radius + HEAVY.radius)) < 2e-10


@pytest.mark.slow
def test_a_moved_depression_steers_a_car():
    """paper movie S4: a dent pushed across a flat sheet guides the car."""
    from examples.moving_depression import run_example

    run, lead = run_example(duration=20.0)
    assert run.outcome == ["running"]  # alone it would have reached the frame after ~9 s
    gap = np.hypot(run.states[:, 0, 0] - lead[:, 0], run.states[:, 0, 1] - lead[:, 1])
    assert gap.max() < 0.35                                         # it stays with the dent
    assert run.states[-1, 0, 0] == pytest.approx(lead[-1, 0], abs=0.2)  # and is carried along


def test_grid_field_reproduces_the_membrane():
    """A gridded sheet (bicubic Hermite, continuous gradient) drives like the
    closed form it was sampled from, to the interpolation error: a grid of
    the lone car's heights is the height-profile model (its gradient is the
    height profile's)."""
    axis = np.linspace(-1.2, 1.2, 241)
    gx, gy = np.meshgrid(axis, axis, indexing="ij")
    r = np.hypot(gx, gy)
    ok = (r > 0.11) & (r < 1.14)
    z = np.zeros_like(gx)
    pts = np.column_stack([gx[ok], gy[ok]])
    z[ok] = SHEET.lone_vehicle_heights(pts, HEAVY.mass, HEAVY.radius)[0]
    field = grid_field(axis, axis, z, frame_radius=1.14)
    start = [initial_state(0.6, 0.3, math.pi / 2)]
    gridded = simulate(field, [HEAVY], start, 20.0, sample_rate=1.0)
    exact = simulate(MembraneField(SHEET.replace(slope="height-profile")), [HEAVY], start, 20.0, sample_rate=1.0)
    assert np.max(np.abs(gridded.states[:, 0, :2] - exact.states[:, 0, :2])) < 2e-4


def test_tilt_controller_speeds_up_with_tilt():
    law = speed_laws.tilt_controller(0.15, 4.0, math.radians(15))
    assert law(0.0, math.radians(15)) == pytest.approx(0.15)
    assert law(0.0, math.radians(18)) == pytest.approx(0.15 * (1 + 4 * 3 / 15))
    assert law(0.0, math.radians(20)) == pytest.approx(speed_laws.PAPER_MOTOR_MAX_SPEED)  # 0.35 m/s saturates
    assert law(0.0, 0.0) == pytest.approx(0.15 * speed_laws.MIN_SPEED_FRACTION)
    fast = speed_laws.tilt_controller(0.15, 4.0, math.radians(15), max_speed=1.0)
    assert fast(0.0, math.radians(20)) == pytest.approx(0.15 * (1 + 4 * 5 / 15))
    with pytest.raises(ValueError, match="gamma0"):
        speed_laws.tilt_controller(0.15, 4.0, 0.0)


def test_progress_does_not_change_a_batch():
    starts = [initial_state(0.3 + 0.02 * k, 0.0, math.radians(60 + 3 * k)) for k in range(25)]
    seen = []
    shown = simulate(FIELD, [HEAVY] * 25, starts, 30.0, sample_rate=4.0, coupled=False, progress=seen.append)
    plain = simulate(FIELD, [HEAVY] * 25, starts, 30.0, sample_rate=4.0, coupled=False)
    assert seen[-1] == 1.0 and len(seen) > 5 and seen == sorted(seen)
    np.testing.assert_array_equal(shown.states, plain.states)
    for a, b in zip(shown.apsides, plain.apsides):
        np.testing.assert_array_equal(a, b)


def test_both_integrators_agree_on_an_orbit():
    start = [initial_state(0.7, 0.0, math.radians(75))]
    a = simulate(FIELD, [HEAVY], start, 60.0, sample_rate=1.0, rtol=1e-11, atol=1e-13, integrator="dopri5")
    b = simulate(FIELD, [HEAVY], start, 60.0, sample_rate=1.0, rtol=1e-11, atol=1e-13, integrator="dop853")
    np.testing.assert_allclose(a.states[:, 0, :2], b.states[:, 0, :2], atol=1e-8)
    assert len(a.apsides[0]) == len(b.apsides[0])
    with pytest.raises(ValueError, match="integrator"):
        simulate(FIELD, [HEAVY], start, 1.0, integrator="euler")
