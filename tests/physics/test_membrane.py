"""Closed forms of the membrane against independent methods (quadrature,
Fourier series, finite differences) and their symmetries and limits.

The finite-element comparison lives in test_fem.py.
"""

import math

import numpy as np
import pytest
from scipy import integrate

from rubbersheet import Membrane
from rubbersheet.physics import greens

HEAVY = dict(masses=0.165, radii=0.05)
ANNULUS = Membrane.preset("paper-D13.9")
DISC = Membrane.preset("paper-flat")
SHEETS = [pytest.param(DISC, id="disc"), pytest.param(ANNULUS, id="annulus")]


def polar(r, phi):
    return np.array([r * math.cos(phi), r * math.sin(phi)])


# -- bare shape -------------------------------------------------------------

@pytest.mark.parametrize("membrane", SHEETS)
def test_bare_shape_solves_poisson_with_its_boundary_values(membrane):
    r = np.linspace(max(membrane.cap_radius, 0.05), membrane.radius, 7)
    z = membrane.bare_height(r, 0 * r)
    assert z[-1] == pytest.approx(0.0, abs=1e-15)
    if membrane.has_cap:
        assert z[0] == pytest.approx(-membrane.depression, abs=1e-15)
    # radial Laplacian Z'' + Z'/r by differentiating the analytic slope
    h = 1e-5
    inner = r[1:-1]
    curvature = (membrane.bare_slope(inner + h) - membrane.bare_slope(inner - h)) / (2 * h)
    laplacian = curvature + membrane.bare_slope(inner) / inner
    np.testing.assert_allclose(laplacian, 1 / membrane.lam, rtol=1e-8)


def test_bare_shape_is_the_papers_free_solution():
    """paper S8.1, eq. freeSln, with the paper's constants C1 and C2."""
    m = ANNULUS
    R, R0, D, lam = m.radius, m.cap_radius, m.depression, m.lam
    c1 = (D - (R**2 - R0**2) / (4 * lam)) / math.log(R / R0)
    c2 = ((R**2 * math.log(R0) - R0**2 * math.log(R)) / (4 * lam) - D * math.log(R)) / math.log(R / R0)
    r = np.linspace(R0, R, 9)
    np.testing.assert_allclose(m.bare_height(r, 0 * r), r**2 / (4 * lam) + c1 * np.log(r) + c2,
                               atol=1e-14)


# -- the annulus Green's function -------------------------------------------

def fourier_green(r, s, angle, R0, R, terms=200):
    """Dirichlet Green's function of the annulus by its Fourier series in the
    angle, built from the radial solutions of each mode (independent check)."""
    lo, hi = min(r, s), max(r, s)
    g = math.log(lo / R0) * math.log(hi / R) / math.log(R / R0) / (2 * math.pi)
    for n in range(1, terms):
        # u1 vanishes on the cap, u2 on the frame; scaled to avoid overflow
        u1 = lambda x: (x / R0) ** n - (R0 / x) ** n
        u2 = lambda x: (x / R) ** n - (R / x) ** n
        du1 = lambda x: n / x * ((x / R0) ** n + (R0 / x) ** n)
        du2 = lambda x: n / x * ((x / R) ** n + (R / x) ** n)
        wronskian = u1(s) * du2(s) - du1(s) * u2(s)
        term = u1(lo) * u2(hi) / (s * wronskian) * 2 / (2 * math.pi) * math.cos(n * angle)
        g += term
        if abs(term) < 1e-18 and n > 5:
            break
    return g


@pytest.mark.parametrize("r, s, angle", [(0.3, 0.8, 0.7), (0.1, 0.5, 2.5), (0.7, 1.15, 0.3),
                                         (0.06, 0.2, 3.0)])
def test_annulus_green_matches_fourier_series(r, s, angle):
    sheet = ANNULUS.sheet
    R = ANNULUS.radius
    zi = complex(r / R, 0.0)
    zj = complex(s / R * math.cos(angle), s / R * math.sin(angle))
    g = greens.pair_green(zi, zj, sheet)[0] / (2 * math.pi)
    assert g == pytest.approx(fourier_green(r, s, angle, ANNULUS.cap_radius, R), abs=1e-13)


@pytest.mark.parametrize("membrane", SHEETS)
def test_green_is_reciprocal_and_vanishes_on_the_boundary(membrane):
    sheet, R = membrane.sheet, membrane.radius
    rng = np.random.default_rng(1)
    q = membrane.cap_radius / R
    for _ in range(20):
        a, b = (complex(*polar(rng.uniform(q + 0.05, 0.95), rng.uniform(0, 2 * np.pi)))
                for _ in range(2))
        assert greens.pair_green(a, b, sheet)[0] == pytest.approx(
            greens.pair_green(b, a, sheet)[0], rel=1e-13, abs=1e-14)
        for rim in (1.0, q) if q else (1.0,):
            edge = complex(*polar(rim, rng.uniform(0, 2 * np.pi)))
            assert greens.pair_green(edge, a, sheet)[0] == pytest.approx(0.0, abs=1e-12)


def test_annulus_tends_to_the_disc_as_the_cap_shrinks():
    """The cap's influence decays like 1 / log(R0 / R) (a capacity effect):
    (G_annulus - G_disc) log q tends to -log|a| log|b| and its gradient."""
    a, b = complex(0.3, 0.2), complex(-0.5, 0.1)
    g_disc = np.array(greens.pair_green(a, b, DISC.sheet))
    limit = -math.log(abs(b)) * np.array([math.log(abs(a)), a.real / abs(a) ** 2,
                                          a.imag / abs(a) ** 2])
    for q in (1e-3, 1e-6, 1e-12):
        sheet = Membrane(1.0, 6.5, 0.137, cap_radius=q, depression=0.0).sheet
        scaled = (np.array(greens.pair_green(a, b, sheet)) - g_disc) * math.log(q)
        np.testing.assert_allclose(scaled, limit, atol=10 * q / abs(a))


# -- vehicle heights --------------------------------------------------------

def rim_mean_by_quadrature(membrane, i, positions, masses, radii):
    """Mean of the loaded sheet over vehicle i's rim, by adaptive quadrature."""
    centre, a = positions[i], radii[i]

    def height(t):
        point = centre + a * np.array([math.cos(t), math.sin(t)])
        return membrane.height(point[None, :], positions, masses, radii)[0]

    value, _ = integrate.quad(height, 0, 2 * math.pi, epsabs=1e-13, epsrel=1e-13, limit=200)
    return value / (2 * math.pi)


@pytest.mark.parametrize("membrane", SHEETS)
@pytest.mark.parametrize("r", [0.11, 0.4, 0.8, 1.14])
def test_vehicle_height_is_the_rim_mean_of_the_loaded_sheet(membrane, r):
    positions = np.array([polar(r, 0.3), polar(0.6, 2.0), polar(0.5, -1.5)])
    masses = np.array([0.165, 0.045, 0.3])
    radii = np.array([0.05, 0.04, 0.06])
    z = membrane.vehicle_heights(positions, masses, radii)
    for i in range(3):
        assert z[i] == pytest.approx(rim_mean_by_quadrature(membrane, i, positions, masses, radii),
                                     abs=1e-12)


def test_disc_heights_are_the_papers_formula_plus_the_rim_offset():
    """paper eq. analSlnMem; the exact rim mean adds R_v^2 / (4 lam)."""
    m = DISC
    positions = np.array([polar(0.6, 0.0), polar(0.6, math.pi / 4)])
    masses, radii = np.array([0.165, 0.165 * 1.37]), np.array([0.05, 0.05])
    R, lam, sigma = m.radius, m.lam, m.areal_density
    paper = []
    for i in range(2):
        ri = positions[i]
        value = math.pi / 2 * (ri @ ri - R**2) + masses[i] / sigma * math.log(
            radii[i] * R / (R**2 - ri @ ri))
        for j in range(2):
            if j != i:
                rj = positions[j]
                image = (R / np.linalg.norm(rj)) ** 2 * rj
                value += masses[j] / sigma * (
                    math.log(np.linalg.norm(ri - rj) / np.linalg.norm(ri - image))
                    - math.log(np.linalg.norm(rj) / R))
        paper.append(value / (2 * math.pi * lam))
    z = m.vehicle_heights(positions, masses, radii)
    np.testing.assert_allclose(z, np.array(paper) + radii**2 / (4 * lam), rtol=0, atol=1e-14)


@pytest.mark.parametrize("membrane", SHEETS)
def test_gradients_match_central_differences(membrane):
    positions = np.array([polar(0.35, 0.4), polar(0.7, 1.9), polar(1.0, -2.2), polar(0.2, 3.0)])
    masses = np.array([0.165, 0.045, 0.2, 0.1])
    radii = np.array([0.05, 0.04, 0.05, 0.03])
    grad = membrane.vehicle_height_gradients(positions, masses, radii)
    h = 1e-6
    for i in range(len(positions)):
        for axis in range(2):
            plus, minus = positions.copy(), positions.copy()
            plus[i, axis] += h
            minus[i, axis] -= h
            fd = (membrane.vehicle_heights(plus, masses, radii)[i]
                  - membrane.vehicle_heights(minus, masses, radii)[i]) / (2 * h)
            assert grad[i, axis] == pytest.approx(fd, rel=1e-7, abs=1e-10)


TILT_SHEETS = SHEETS + [pytest.param(Membrane.preset("paper-D13.9", green="disc"), id="paper-disc-images")]
SWARM = (np.array([polar(0.35, 0.4), polar(0.7, 1.9), polar(1.0, -2.2), polar(0.2, 3.0)]),
         np.array([0.165, 0.045, 0.2, 0.1]), np.array([0.05, 0.04, 0.05, 0.03]))


def surface_gradient(membrane, point, positions, masses, radii, h=1e-6):
    """Central difference of the loaded sheet Z at ``point`` (inside a car's
    disc its own load is radially symmetric, so this is the tilt there)."""
    g = []
    for axis in range(2):
        step = np.zeros(2)
        step[axis] = h
        z = membrane.height(np.array([point + step, point - step]), positions, masses, radii)
        g.append((z[0] - z[1]) / (2 * h))
    return np.array(g)


@pytest.mark.parametrize("membrane", TILT_SHEETS)
def test_vehicle_tilt_gradients_are_the_gradient_of_the_sheet_under_each_car(membrane):
    """The tilt model's slope is the gradient of the loaded surface Z at the
    car's centre (finite differences of Membrane.height, an independent
    evaluation through field_height)."""
    positions, masses, radii = SWARM
    tilt = membrane.vehicle_tilt_gradients(positions, masses, radii)
    for i, point in enumerate(positions):
        fd = surface_gradient(membrane, point, positions, masses, radii)
        np.testing.assert_allclose(tilt[i], fd, rtol=1e-7, atol=1e-9)


def test_vehicle_slopes_is_a_deprecated_alias_of_vehicle_tilt_gradients():
    """The old name still answers for one release, with a DeprecationWarning
    that names the new one, and returns the same arrays."""
    positions, masses, radii = SWARM
    sheet = Membrane.preset("paper-D13.9")
    with pytest.warns(DeprecationWarning, match="vehicle_tilt_gradients"):
        old = sheet.vehicle_slopes(positions, masses, radii)
    np.testing.assert_array_equal(old, sheet.vehicle_tilt_gradients(positions, masses, radii))


@pytest.mark.parametrize("membrane", TILT_SHEETS)
def test_the_models_differ_by_half_the_self_image_term(membrane):
    """height-profile - tilt = half the self-image term k_i d/dx_i H(x_i, x_i),
    where the self-image term is what remains of the height profile's
    gradient after the bare slope and the other cars' dents (those measured
    as the FD gradient of Z loaded by the others only)."""
    positions, masses, radii = SWARM
    profile = membrane.vehicle_height_gradients(positions, masses, radii)
    tilt = membrane.vehicle_tilt_gradients(positions, masses, radii)
    paper = membrane.replace(slope="height-profile")
    np.testing.assert_array_equal(paper.vehicle_tilt_gradients(positions, masses, radii), profile)
    np.testing.assert_array_equal(paper.vehicle_heights(positions, masses, radii),
                                  membrane.vehicle_heights(positions, masses, radii))
    for i, point in enumerate(positions):
        others = np.arange(len(positions)) != i
        rest = surface_gradient(membrane, point, positions[others], masses[others], radii[others])
        self_image = profile[i] - rest
        assert np.max(np.abs(self_image)) > 1e-3  # the term is not negligible
        np.testing.assert_allclose(profile[i] - tilt[i], self_image / 2, rtol=1e-6, atol=1e-9)


def test_slope_model_is_checked():
    with pytest.raises(ValueError, match="slope = 'paper'.*'tilt' or 'height-profile'"):
        Membrane.preset("paper-flat", slope="paper")
    assert Membrane.preset("paper-flat").slope == "tilt"


@pytest.mark.parametrize("membrane", SHEETS)
def test_lone_vehicle_height_depends_only_on_radius(membrane):
    angles = np.linspace(0, 2 * np.pi, 7)
    for r in (0.15, 0.6, 1.1):
        points = np.array([polar(r, a) for a in angles])
        z, grad = membrane.lone_vehicle_heights(points, 0.165, 0.05)
        np.testing.assert_allclose(z, z[0], rtol=1e-14)
        radial = np.einsum("ij,ij->i", grad, points) / r
        np.testing.assert_allclose(np.hypot(*grad.T), np.abs(radial), rtol=1e-12)
        np.testing.assert_allclose(radial, radial[0], rtol=1e-12)
        single = [membrane.vehicle_heights(p[None], 0.165, 0.05)[0] for p in points]
        np.testing.assert_allclose(z, single, rtol=1e-15)


def test_cap_pins_the_vehicles_own_dent_near_the_centre():
    """The cap pins the sheet: the vehicle's dent near the centre is shallower
    than on the disc, which the disc formula cannot show."""
    own = {}
    for name, m in (("disc", DISC), ("annulus", ANNULUS)):
        p = np.array([[0.12, 0.0]])
        loaded = m.vehicle_heights(p, 0.165, 0.05)[0]
        own[name] = loaded - m.bare_height(0.12, 0.0) - 0.05**2 / (4 * m.lam)
    assert own["annulus"] > own["disc"] * 0.9  # shallower by more than 10 %
    assert own["annulus"] < 0


def test_pair_interaction_is_symmetric_in_equal_vehicles():
    """Two equal vehicles at mirror positions have equal heights."""
    for m in (DISC, ANNULUS):
        p = np.array([polar(0.6, 0.3), polar(0.6, -0.3)])
        z = m.vehicle_heights(p, 0.165, 0.05)
        assert z[0] == pytest.approx(z[1], rel=1e-14)
        g = m.vehicle_height_gradients(p, 0.165, 0.05)
        assert g[0, 0] == pytest.approx(g[1, 0], rel=1e-12)
        assert g[0, 1] == pytest.approx(-g[1, 1], rel=1e-12)


# -- bad input --------------------------------------------------------------

@pytest.mark.parametrize("kwargs, name", [
    (dict(radius=-1.0, lam=6.5, areal_density=0.137), "radius"),
    (dict(radius=1.2, lam=0.0, areal_density=0.137), "lam"),
    (dict(radius=1.2, lam=6.5, areal_density=-0.1), "areal_density"),
    (dict(radius=1.2, lam=6.5, areal_density=0.137, cap_radius=1.3, depression=0.1), "cap_radius"),
    (dict(radius=1.2, lam=6.5, areal_density=0.137, depression=0.1), "depression"),
    (dict(radius=float("nan"), lam=6.5, areal_density=0.137), "radius"),
])
def test_bad_membrane_parameters_are_named(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} = "):
        Membrane(**kwargs)


def test_unknown_preset_lists_the_choices():
    with pytest.raises(ValueError, match="paper-D13.9"):
        Membrane.preset("paper-D99")
    assert Membrane.preset("paper-D9.6", lam=7.0).lam == 7.0
    with pytest.raises(ValueError, match="unknown membrane parameter"):
        Membrane.preset("paper-D9.6", stiffness=2.0)


@pytest.mark.parametrize("positions, masses, radii, match", [
    ([[1.19, 0.0]], 0.165, 0.05, r"positions\[0\]"),     # outside the frame
    ([[0.06, 0.0]], 0.165, 0.05, r"positions\[0\]"),     # on the cap
    ([[0.5, 0.0], [0.55, 0.0]], 0.165, 0.05, "overlap"),
    ([[0.5, 0.0]], -0.1, 0.05, r"masses\[0\]"),
    ([[0.5, 0.0]], 0.1, 0.0, r"radii\[0\]"),
    ([[np.nan, 0.0]], 0.1, 0.05, "positions"),
])
def test_bad_vehicles_are_named(positions, masses, radii, match):
    with pytest.raises(ValueError, match=match):
        ANNULUS.vehicle_heights(positions, masses, radii)


@pytest.mark.parametrize("membrane", SHEETS)
def test_hot_path_slope_equals_the_height_gradient(membrane):
    """greens.lone_slope (used by the engine) is lone_height's gradient."""
    sheet = membrane.sheet
    for r in (0.1, 0.35, 0.8, 1.15):
        x, y = polar(r, 0.7)
        _, gx, gy = greens.lone_height(x, y, 0.165, 0.05, sheet)
        sx, sy = greens.lone_slope(x, y, 0.165, 0.05, sheet)
        assert (sx, sy) == pytest.approx((gx, gy), rel=1e-13, abs=1e-16)


def test_disc_green_on_the_annulus_is_the_papers_model():
    """green="disc": bare annulus (eq. freeSln) plus the disc's image charges
    (eq. analSlnMem), the model the paper integrates."""
    paper = Membrane.preset("paper-D13.9", green="disc")
    positions = np.array([polar(0.6, 0.0), polar(0.4, 1.0)])
    z = paper.vehicle_heights(positions, 0.165, 0.05)
    disc_loads = DISC.vehicle_heights(positions, 0.165, 0.05) - DISC.bare_height(*positions.T)
    np.testing.assert_allclose(z, paper.bare_height(*positions.T) + disc_loads, atol=1e-15)
    with pytest.raises(ValueError, match="green"):
        Membrane.preset("paper-D13.9", green="annulus")


def test_vehicles_that_do_not_interact_may_overlap_but_not_leave_the_sheet():
    m = Membrane.preset("paper-D13.9")
    together = [[0.6, 0.0], [0.62, 0.0]]
    with pytest.raises(ValueError, match="the vehicles overlap"):
        m.check_vehicles(together, 0.165, 0.05)
    positions, _, _ = m.check_vehicles(together, 0.165, 0.05, overlap=False)
    assert positions.shape == (2, 2)
    with pytest.raises(ValueError, match=r"positions\[1\] .*off the cap and inside the frame"):
        m.check_vehicles([[0.6, 0.0], [1.19, 0.0]], 0.165, 0.05, overlap=False)


def test_a_scenario_names_its_first_start_off_the_sheet():
    from rubbersheet.io.scenario import ScenarioError, parse

    cars = "".join(f'[[vehicle]]\npreset = "paper-heavy"\nspeed = 0.2\nr0 = {r}\n\n' for r in (0.6, 0.62, 1.3, 0.07))
    text = f'[membrane]\npreset = "paper-D13.9"\n\n{cars}[run]\nduration = 1.0\ncoupled = false\n'
    with pytest.raises(ScenarioError, match=r"vehicle\.2\.r0 = 1\.3 is not allowed"):
        parse(text, "<test>")
    assert len(parse(text.replace("r0 = 1.3", "r0 = 0.9").replace("r0 = 0.07", "r0 = 0.3"), "<t>").vehicles) == 4
