"""The finite-element reference (rubbersheet.physics.fem) against the closed forms of
Membrane (paper S9, S8.1), its convergence order, caps and bad input."""

import functools

import numpy as np
import pytest
import skfem

from rubbersheet import Membrane
from rubbersheet.physics.fem import Cap, solve

FINE = 0.025  # m, the finest bulk mesh size the tests use (rim size FINE / 4)
COARSE = 0.05


@functools.lru_cache(maxsize=None)
def bare(preset, mesh_size, order=2):
    return solve(Membrane.preset(preset), mesh_size=mesh_size, order=order)


def exact_bare(membrane, x, y):
    """paper eq. freeSln, without the frame check (points may be 1e-16 outside)."""
    r = np.hypot(x, y)
    R = membrane.radius
    return (r**2 - R**2) / (4 * membrane.lam) + membrane.log_coefficient * np.log(r / R)


def sheet_points(membrane, n=4000, seed=0):
    pts = np.random.default_rng(seed).uniform(-membrane.radius, membrane.radius, (n, 2))
    r = np.hypot(*pts.T)
    return pts[(r < membrane.radius) & (r > membrane.cap_radius)]


def on_circle(center, radius, n=512):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.asarray(center) + radius * np.c_[np.cos(t), np.sin(t)]


# -- 1. bare profile ----------------------------------------------------------------
@pytest.mark.parametrize("preset", ["paper-flat", "paper-D13.9"])
def test_bare_profile_matches_closed_form(preset):
    membrane = Membrane.preset(preset)
    sol = bare(preset, FINE)
    x = sol.basis.doflocs
    x = x * np.minimum(1.0, membrane.radius / np.hypot(*x))  # round-off past the frame
    assert np.max(np.abs(sol.values - membrane.bare_height(*x))) <= 1e-5
    pts = sheet_points(membrane)
    assert np.max(np.abs(sol.field(pts) - membrane.bare_height(*pts.T))) <= 1e-5


def test_bare_mesh_and_boundary_values():
    sol = bare("paper-D13.9", COARSE)
    frame = on_circle((0, 0), 1.2 * (1 - 1e-12))
    assert np.max(np.abs(sol.field(frame))) <= 1e-6
    assert np.max(np.abs(sol.field(on_circle((0, 0), 0.05 * (1 + 1e-12))) + 0.139)) <= 1e-6
    assert np.all(sol.field(on_circle((0, 0), 0.03)) == -0.139)  # on the cap
    assert COARSE <= sol.h <= 2 * COARSE
    assert sol.n_dofs == sol.values.size == sol.basis.N


# -- 2. convergence -----------------------------------------------------------------
def l2_error(sol):
    basis = skfem.Basis(sol.mesh, sol.basis.elem, intorder=8)
    squared = skfem.Functional(lambda w: (w.u - exact_bare(sol.membrane, *w.x)) ** 2)
    return np.sqrt(squared.assemble(basis, u=basis.interpolate(sol.values)))


def nodal_error(sol):
    return np.max(np.abs(sol.values - exact_bare(sol.membrane, *sol.basis.doflocs)))


def slope(sols, error):
    return np.polyfit(np.log([s.h for s in sols]), np.log([error(s) for s in sols]), 1)[0]


@pytest.mark.slow
def test_p2_converges_at_third_order():
    """Bare annulus, isoparametric P2: L2 and nodal max error ~ h^3."""
    sols = [bare("paper-D13.9", size) for size in (0.1, COARSE, FINE)]
    assert slope(sols, l2_error) == pytest.approx(3.0, abs=0.2)
    assert slope(sols, nodal_error) == pytest.approx(3.0, abs=0.2)


@pytest.mark.slow
def test_p1_converges_at_second_order():
    """Bare annulus, straight P1: L2 error ~ h^2."""
    sols = [bare("paper-D13.9", size, order=1) for size in (COARSE, FINE, FINE / 2)]
    assert slope(sols, l2_error) == pytest.approx(2.0, abs=0.2)
    pts = sheet_points(sols[-1].membrane)
    assert np.max(np.abs(sols[-1].field(pts) - exact_bare(sols[-1].membrane, *pts.T))) <= 1e-4


# -- 3. vehicle heights -----------------------------------------------------------
def _polar(r, angle):
    return [r * np.cos(angle), r * np.sin(angle)]


ONE_VEHICLE = [  # (position, mass kg, radius m): from near the cap to near the frame
    ([_polar(0.12, 0.3)], 0.165, 0.05),
    ([_polar(0.10, 1.0)], 0.045, 0.04),
    ([_polar(0.4, 2.0)], 0.045, 0.04),
    ([_polar(0.8, -1.0)], 0.165, 0.05),
    ([_polar(1.1, 4.0)], 0.165, 0.05),
]
TWO_VEHICLES = [
    ([[0.12, 0.0], [-0.3, 0.2]], [0.165, 0.045], [0.05, 0.04]),
    ([[0.5, 0.0], [0.62, 0.0]], [0.165, 0.165], [0.05, 0.05]),
    ([[1.1, 0.0], [0.0, -1.1]], [0.165, 0.045], [0.05, 0.04]),
    ([[0.0, 0.13], [0.8, 0.7]], [0.045, 0.165], [0.04, 0.05]),
]
CASES = [pytest.param(p, v, id=f"{p}-{'one' if len(v[0]) == 1 else 'two'}{k}")
         for p in ("paper-flat", "paper-D13.9")
         for k, v in enumerate(ONE_VEHICLE + TWO_VEHICLES)]


def height_error(preset, vehicles, mesh_size):
    membrane = Membrane.preset(preset)
    sol = solve(membrane, *vehicles, mesh_size=mesh_size)
    closed = membrane.vehicle_heights(*vehicles)
    return sol, np.abs(sol.vehicle_heights - closed) / np.abs(closed)


@pytest.mark.parametrize("preset, vehicles", CASES)
def test_vehicle_heights_coarse(preset, vehicles):
    sol, rel = height_error(preset, vehicles, COARSE)
    assert np.all(rel <= 1e-3)
    rims = [sol.field(on_circle(p, a)).mean() for p, a in zip(sol.positions, sol.radii)]
    assert sol.vehicle_heights == pytest.approx(rims, rel=1e-5)  # line integral vs 512 samples


@pytest.mark.slow
@pytest.mark.parametrize("preset, vehicles", CASES)
def test_vehicle_heights_fine(preset, vehicles):
    _, rel = height_error(preset, vehicles, FINE)
    assert np.all(rel <= 1e-4)


# -- 3b. the tilt under a vehicle ----------------------------------------------------
TILT_CASES = [  # one car and two cars, disc and annulus, several positions
    ("paper-D13.9", [[0.4, 0.0]]),
    ("paper-D13.9", [_polar(0.9, 1.0)]),
    ("paper-flat", [[0.6, 0.0]]),
    ("paper-flat", [[0.0, 0.2]]),
    ("paper-D13.9", [[0.6, 0.0], [0.3, 0.35]]),
    ("paper-flat", [[0.5, 0.0], [0.5, 0.2]]),
]
FIT_RADIUS = 0.055  # m: a circle just outside the rim (R_v = 5 cm), where the mesh is finest


def plane_fit(sol, centre, rho=FIT_RADIUS, n=256):
    """Gradient of the least-squares plane through the FEM surface on a circle
    of radius rho around ``centre``: the tilt of the sheet under the car (the
    regular part of Z is harmonic there, and a harmonic function's first
    Fourier mode on a circle is exactly its gradient at the centre)."""
    pts = on_circle(centre, rho, n)
    design = np.c_[np.ones(n), pts - np.asarray(centre)]
    return np.linalg.lstsq(design, sol.field(pts), rcond=None)[0][1:]


@functools.lru_cache(maxsize=None)
def fem_tilts(preset, positions, mesh_size):
    sol = solve(Membrane.preset(preset), positions, 0.165, 0.05, mesh_size=mesh_size)
    return np.array([plane_fit(sol, p) for p in positions])


@pytest.mark.parametrize("preset, positions", TILT_CASES,
                         ids=[f"{p}-{len(v)}car-{k}" for k, (p, v) in enumerate(TILT_CASES)])
def test_plane_under_a_car_is_the_closed_form_tilt(preset, positions):
    """The default (tilt) model's slope is the plane the FEM sheet makes under
    each car, to the FEM's own discretisation error (estimated by halving the
    mesh: P2 converges at ~h^3, so the fine error is ~1/8 of the difference);
    the height-profile gradient is 100 times further off."""
    membrane = Membrane.preset(preset)
    key = tuple(map(tuple, positions))
    coarse, fine = fem_tilts(preset, key, 0.08), fem_tilts(preset, key, 0.04)
    discretisation = np.max(np.abs(coarse - fine))
    tilt = membrane.vehicle_tilt_gradients(positions, 0.165, 0.05)
    profile = membrane.vehicle_height_gradients(positions, 0.165, 0.05)
    assert np.max(np.abs(fine - tilt)) <= discretisation
    assert np.max(np.abs(fine - profile)) >= 100 * discretisation


# -- 4. caps ------------------------------------------------------------------------
TWO_CAPS = [Cap((0.4, 0.0), 0.06, 0.1), Cap((-0.5, 0.3), 0.05, 0.139)]


def test_explicit_central_cap_equals_membrane_cap():
    annulus, flat = Membrane.preset("paper-D13.9"), Membrane.preset("paper-flat")
    cap = [Cap((0, 0), 0.05, 0.139)]
    reference = bare("paper-D13.9", COARSE).values
    assert np.allclose(solve(annulus, caps=cap, mesh_size=COARSE).values, reference, atol=1e-12)
    assert np.allclose(solve(flat, caps=cap, mesh_size=COARSE).values, reference, atol=1e-12)
    vehicles = ([[0.3, 0.1], [-0.2, -0.6]], [0.165, 0.045], [0.05, 0.04])
    sol = solve(flat, *vehicles, caps=cap, mesh_size=COARSE)
    assert sol.vehicle_heights == pytest.approx(annulus.vehicle_heights(*vehicles), rel=1e-4)


def test_empty_caps_list_drops_membrane_cap():
    sol = solve(Membrane.preset("paper-D13.9"), caps=[], mesh_size=COARSE)
    assert np.allclose(sol.values, bare("paper-flat", COARSE).values, atol=1e-12)


@pytest.mark.parametrize("caps", [TWO_CAPS[:1], TWO_CAPS], ids=["off-centre", "two"])
def test_caps_hold_their_rims(caps):
    sol = solve(Membrane.preset("paper-flat"), [[0.0, -0.5]], 0.165, 0.05, caps=caps,
                mesh_size=COARSE)
    for cap in caps:
        rim = on_circle(cap.center, cap.radius * (1 + 1e-12), 256)
        assert np.max(np.abs(sol.field(rim) + cap.depth)) <= 1e-6
        near = np.linalg.norm(sol.basis.doflocs.T - cap.center, axis=1) < cap.radius * (1 + 1e-9)
        assert np.count_nonzero(near) > 20 and np.all(sol.values[near] == -cap.depth)
    assert np.max(np.abs(sol.field(on_circle((0, 0), 1.2 * (1 - 1e-12), 256)))) <= 1e-6


def test_off_centre_cap_is_mirror_symmetric():
    sol = solve(Membrane.preset("paper-flat"), caps=TWO_CAPS[:1], mesh_size=COARSE)
    pts = np.array([[0.1, 0.3], [0.7, 0.5], [-0.9, 0.2], [0.4, 0.07]])
    assert sol.field(pts) == pytest.approx(sol.field(pts * [1, -1]), abs=1e-5)


def test_two_caps_green_reciprocity():
    """The dent one vehicle makes at another is m_j G(c_i, c_j) / (sigma lam),
    exactly (mean-value property), and G is symmetric, on any domain."""
    membrane = Membrane.preset("paper-flat")
    p, m, a = np.array([[0.0, -0.5], [0.55, 0.35]]), np.array([0.165, 0.045]), np.array([0.05, 0.04])
    both = solve(membrane, p, m, a, caps=TWO_CAPS, mesh_size=COARSE).vehicle_heights
    alone = [solve(membrane, p[k:k + 1], m[k], a[k], caps=TWO_CAPS, mesh_size=COARSE)
             .vehicle_heights[0] for k in range(2)]
    assert (both[0] - alone[0]) / m[1] == pytest.approx((both[1] - alone[1]) / m[0], rel=2e-4)


# -- 5. bad input -------------------------------------------------------------------
FLAT, ANNULUS = Membrane.preset("paper-flat"), Membrane.preset("paper-D13.9")


@pytest.mark.parametrize("membrane, kwargs, name", [
    (FLAT, dict(positions=[[0.42, 0.0]], masses=0.165, radii=0.05,
                caps=[Cap((0.4, 0.05), 0.05, 0.1)]), "positions[0]"),
    (ANNULUS, dict(positions=[[0.08, 0.0]], masses=0.165, radii=0.05), "positions[0]"),
    (ANNULUS, dict(positions=[[0.1, 0.0]], masses=0.165, radii=0.05), "positions[0]"),  # touches
    (FLAT, dict(positions=[[1.15, 0.0]], masses=0.165, radii=0.05, caps=[]), "positions[0]"),
    (FLAT, dict(positions=[[1.15, 0.0]], masses=0.165, radii=0.05), "positions[0]"),  # touches
    (FLAT, dict(positions=[[0.5, 0.0], [0.55, 0.0]], masses=0.165, radii=0.05, caps=[]),
     "positions[0] and positions[1]"),
    (FLAT, dict(positions=[[0.5, 0.0]], masses=-1.0, radii=0.05, caps=[]), "masses[0]"),
    (FLAT, dict(caps=[Cap((1.0, 0.0), 0.3, 0.1)]), "caps[0]"),
    (FLAT, dict(caps=[Cap((0.2, 0.0), 0.1, 0.1), Cap((0.35, 0.0), 0.1, 0.1)]), "caps[0] and caps[1]"),
    (FLAT, dict(caps=[(0.0, 0.0, 0.05)]), "caps[0]"),
    (FLAT, dict(mesh_size=0.0), "mesh_size"),
    (FLAT, dict(mesh_size=0.05, rim_size=0.1), "rim_size"),
    (FLAT, dict(order=3), "order"),
])
def test_bad_input_names_the_parameter(membrane, kwargs, name):
    with pytest.raises(ValueError, match=f"^{name.replace('[', '.').replace(']', '.')}"):
        solve(membrane, **kwargs)


def test_bad_input_clear_of_the_cap_is_fine():
    sol = solve(FLAT, [[0.5, 0.3]], 0.165, 0.05, caps=[Cap((0.4, 0.0), 0.05, 0.1)], mesh_size=0.2)
    assert sol.vehicle_heights.shape == (1,)


@pytest.mark.parametrize("kwargs, name", [
    (dict(center=(0.0,), radius=0.05, depth=0.1), "center"),
    (dict(center=(0.0, 0.0), radius=-0.05, depth=0.1), "radius"),
    (dict(center=(0.0, 0.0), radius=0.05, depth=float("nan")), "depth"),
])
def test_bad_cap(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name} ="):
        Cap(**kwargs)


def test_field_rejects_points_outside_the_frame():
    with pytest.raises(ValueError, match="^points ="):
        bare("paper-flat", COARSE).field([[1.3, 0.0]])
