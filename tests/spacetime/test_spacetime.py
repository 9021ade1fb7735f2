"""The effective spacetime (paper: spacetime mapping, S3-S7): the mapping
checked against the vehicle engine, limits, conservation laws, closed forms."""

import math
from types import SimpleNamespace

import numba as nb
import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from rubbersheet import Membrane
from rubbersheet.analysis.orbits import precession_per_period
from rubbersheet.engine.fields import MembraneField
from rubbersheet.engine.simulate import initial_state, simulate
from rubbersheet.physics.vehicle import GRAVITY, Vehicle
from rubbersheet.spacetime import (AxisymmetricSpacetime, FieldSpacetime, TurningLaw, geodesic,
                                   metric_from_function, schwarzschild, schwarzschild_precession,
                                   timelike_velocity)

SHEET = Membrane.preset("paper-D13.9")
HEAVY = Vehicle.preset("paper-heavy")
V = 0.2
LAW = TurningLaw.membrane(SHEET, HEAVY)
ST = AxisymmetricSpacetime(LAW, V)
START = (0.7, 0.3, math.radians(75))  # r0, phi0, heading0: an eccentric bound orbit


@pytest.fixture(scope="module")
def five_orbits():
    """The engine's path (epsilon = 0) over five orbits, tight tolerances."""
    r0, phi0, heading0 = START
    duration = 5 * 2 * math.pi * 0.58 / V
    return simulate(MembraneField(SHEET), [HEAVY], [initial_state(r0, phi0, heading0)], duration,
                    sample_rate=20.0, rtol=1e-11, atol=1e-13)


# -- the mapping ---------------------------------------------------------------

def test_geodesic_reproduces_the_engine_over_five_orbits(five_orbits):
    run = five_orbits
    geo = ST.vehicle_geodesic(*START, run.times[-1], sample_times=run.times)
    assert geo.status == 0 and run.outcome == ["running"]
    gap = np.hypot(*(geo.plane_positions - run.states[:, 0, :2]).T)
    assert gap.max() < 1e-6                     # measured: 4e-11 m
    assert len(run.apsides[0]) >= 10
    np.testing.assert_allclose(geo.apsides[:, :2], run.apsides[0][:, :2], atol=1e-7)


def test_the_s7_metric_reproduces_the_engine_and_equals_the_axisymmetric_one(five_orbits):
    s7 = FieldSpacetime.membrane(SHEET, HEAVY, V)
    r = np.array([0.15, 0.4, 0.8, 1.1])
    phi = np.array([0.0, 1.0, 2.5, -2.0])
    x, y = r * np.cos(phi), r * np.sin(phi)
    np.testing.assert_allclose(s7.lapse_squared(x, y), ST.lapse_squared(r), rtol=1e-14)
    np.testing.assert_allclose(s7.conformal_factor_squared(x, y), ST.conformal_factor_squared(r), rtol=1e-14)
    run = five_orbits
    geo = s7.vehicle_geodesic(run.states[0, 0], run.times[-1], sample_times=run.times)
    assert np.max(np.hypot(*(geo.plane_positions - run.states[:, 0, :2]).T)) < 1e-6   # measured 5e-11 m
    drift = geo.drift()
    assert drift["energy"] < 1e-10 and drift["normalisation"] < 1e-10
    ell = geo.angular_momentum   # the field is axisymmetric, so L is conserved in the Cartesian chart too
    assert np.max(np.abs(ell / ell[0] - 1)) < 1e-10


def test_quadrature_precession_matches_simulation_over_a_grid_of_starts():
    starts, predicted = [], []
    for r0 in (0.45, 0.55, 0.65, 0.75):
        for heading in (65.0, 90.0, 115.0):
            p = ST.predict_orbit(r0, math.radians(heading))
            if p.bound:
                starts.append(initial_state(r0, 0.0, math.radians(heading)))
                predicted.append(p.precession_quadrature)
    assert len(starts) >= 10                    # all 12 with the paper's heavy car
    run = simulate(MembraneField(SHEET), [HEAVY] * len(starts), starts, 60.0, sample_rate=0.0,
                   coupled=False, rtol=1e-10, atol=1e-12)
    simulated = np.array([precession_per_period(a) for a in run.apsides])
    error = np.degrees(np.abs(simulated - np.array(predicted)))
    assert error.max() < 0.1                    # measured: 9e-9 deg
    assert np.all(np.array(predicted) < 0)      # heavy car: retrograde (k'_c > 0)


def test_perturbative_error_shrinks_like_eccentricity_squared():
    rc = ST.circular_orbits()[0].radius
    ecc, err = [], []
    for dr in (0.001, 0.002, 0.004, 0.008, 0.016, 0.032, 0.064):
        p = ST.predict_orbit(rc + dr, math.pi / 2)
        ecc.append(p.eccentricity)
        err.append(abs(p.precession_quadrature - p.precession_perturbative))
    slope = np.polyfit(np.log(ecc), np.log(err), 1)[0]
    assert slope == pytest.approx(2.0, abs=0.1)  # measured: 2.01
    # and the circular orbit's own precession is the perturbative one: -pi r_c k'/k to first order
    orbit = ST.circular_orbits()[0]
    assert orbit.precession_perturbative == pytest.approx(2 * math.pi / math.sqrt(orbit.omega_squared) - 2 * math.pi)


def test_first_order_precession_is_minus_pi_r_k_prime_over_k():
    """-pi r_c k'_c / k_c (paper, after eq. ddu) against k' taken independently:
    a power law k = a r^p has r k'/k = p exactly; the membrane's k(r) by a
    central difference of the physics layer's slope (not the turning law's
    five-point formula)."""
    for p in (-0.4, 0.05, 1.5):
        law = TurningLaw.function(lambda r: 0.05 * r**p, 0.1, 1.1)
        st = AxisymmetricSpacetime(law, V)
        (orbit,) = st.circular_orbits()
        assert orbit.radius == pytest.approx((V**2 / 0.05) ** (1 / (p + 1)), rel=1e-9)
        assert st.precession_first_order(orbit.radius) == pytest.approx(-math.pi * p, rel=1e-7)
    rc, h = ST.circular_orbits()[0].radius, 1e-5

    def k(r):
        _, grad = SHEET.lone_vehicle_heights([[r, 0.0]], HEAVY.mass, HEAVY.radius)
        return HEAVY.turning * GRAVITY * grad[0, 0]

    by_difference = -math.pi * rc * (k(rc + h) - k(rc - h)) / (2 * h) / k(rc)
    assert ST.precession_first_order(rc) == pytest.approx(by_difference, rel=1e-7)
    # first order in omega^2 - 1: close to 2 pi / omega - 2 pi only where r_c k'/k is small
    gentle = AxisymmetricSpacetime(TurningLaw.function(lambda r: 0.05 * r**0.05, 0.1, 1.1), V)
    (orbit,) = gentle.circular_orbits()
    assert gentle.precession_first_order(orbit.radius) == pytest.approx(orbit.precession_perturbative, rel=0.05)
    with pytest.raises(ValueError, match="r_circular"):
        ST.precession_first_order(2.0)


def test_heavy_car_precesses_retrograde_and_light_car_prograde():
    """paper Fig. prograde: the sign of the precession is minus that of k'(r_c).
    The light car's k falls off the cap (k' < 0 near r = 0.3 m); at the speed
    that puts its circular orbit there it precesses prograde."""
    light_law = TurningLaw.membrane(Membrane.preset("paper-D17"), Vehicle.preset("paper-light"))
    assert light_law.derivative(0.3) < 0 < LAW.derivative(ST.circular_orbits()[0].radius)
    light = AxisymmetricSpacetime(light_law, math.sqrt(0.3 * light_law(0.3)))
    for st, sign in ((ST, -1), (light, +1)):
        (orbit,) = [o for o in st.circular_orbits() if o.stable and abs(o.radius - 0.3) < 0.3]
        assert np.sign(orbit.precession_perturbative) == sign == -np.sign(st.turning.derivative(orbit.radius))
        p = st.predict_orbit(orbit.radius * 1.05, math.pi / 2)
        assert np.sign(p.precession_quadrature) == sign


def test_spatial_geodesic_of_the_sheet_is_nearly_straight_unlike_the_vehicle():
    """paper eq. spaGeod and Fig. S3, with Clairaut's integral as the reference."""
    r0, heading = 0.6, math.pi / 2
    sheet_path = ST.spatial_geodesic(r0, 0.0, heading, 30.0, sample_times=np.linspace(0, 30, 3001))
    assert sheet_path.stopped_by == "outer"
    ok = np.isfinite(sheet_path.coordinates[:, 0])
    t_exit = sheet_path.time[ok][-1]

    def heading_change(xy):
        step = np.diff(xy, axis=0)
        angle = np.unwrap(np.arctan2(step[:, 1], step[:, 0]))
        return abs(angle[-1] - angle[0])

    xy = sheet_path.plane_positions[ok]
    chord = (xy[-1] - xy[0]) / np.linalg.norm(xy[-1] - xy[0])
    bend = np.max(np.abs(chord[0] * (xy[:, 1] - xy[0, 1]) - chord[1] * (xy[:, 0] - xy[0, 0])))
    vehicle = ST.vehicle_geodesic(r0, 0.0, heading, 30.0, sample_times=np.linspace(0, 30, 3001))
    assert vehicle.status == 0
    # to the frame (1 m of path, 5 s): the sheet's geodesic turns by 5.7 deg (1.2 deg inside r < 1 m,
    # the rest on the steep rim) and bows by 5 mm; the vehicle turns by 95 deg in the same time
    assert math.degrees(heading_change(xy)) < 8.0 and bend < 0.01
    assert math.degrees(heading_change(vehicle.plane_positions[vehicle.time <= t_exit])) > 80.0
    # Clairaut: r^2 dphi/ds = r0, so phi(r1) = int_0^w1 r0 Psi dw / (r0^2 + w^2) with r = sqrt(r0^2 + w^2);
    # stop at r1 = 1 m with a terminal crossing event of the generic integrator
    metric, r1 = ST.sheet_metric(), 1.0
    x0 = np.array([0.0, r0, 0.0])
    u0 = timelike_velocity(metric, x0, [0.0, V / r0])
    to_r1 = geodesic(metric, x0, u0, (0.0, 100.0), parameter="coordinate_time", crossings=[(1, r1, True)])
    assert to_r1.stopped_by == "crossing[0]" and to_r1.final_state[1] == pytest.approx(r1, abs=1e-12)
    psi = lambda r: float(LAW.psi(r, True))
    w1 = math.sqrt(r1**2 - r0**2)
    phi1, _ = quad(lambda w: r0 * psi(math.hypot(r0, w)) / (r0**2 + w**2), 0, w1, epsabs=1e-13, epsrel=1e-13)
    assert to_r1.final_state[2] == pytest.approx(phi1, abs=1e-11)
    assert phi1 == pytest.approx(math.acos(r0 / r1), abs=0.01)   # nearly the straight line's azimuth


# -- limits ----------------------------------------------------------------------

def test_flat_limit_k_zero_gives_alpha_equal_phi_and_straight_lines():
    flat = AxisymmetricSpacetime(TurningLaw.function(lambda r: 0.0 * r, 0.0, 3.0), V)
    r = np.linspace(0.01, 3.0, 50)
    np.testing.assert_array_equal(flat.lapse_squared(r), flat.conformal_factor_squared(r))
    np.testing.assert_allclose(flat.lapse_squared(r), 1 - V**2, rtol=1e-15)
    assert flat.circular_orbits() == [] and flat.predict_orbit(0.5, math.pi / 2).r_plus is None
    t = np.linspace(0, 10, 101)
    geo = flat.vehicle_geodesic(0.5, 0.0, math.pi / 2, 10.0, sample_times=t)
    np.testing.assert_allclose(geo.plane_positions, np.column_stack([0.5 + 0 * t, V * t]), atol=1e-12)


def test_fast_vehicle_limit_flattens_the_spacetime():
    """paper: as the turning response vanishes (K / v^2 -> 0, here v -> infinity at
    fixed v / c), alpha^2 = Phi^2 = E^2 (1 - (v/c)^2) and the geodesics straighten."""
    beta, r = 0.5, np.linspace(LAW.r_min, LAW.r_max, 400)
    mismatch, turning = [], []
    for v in (2.0, 4.0, 8.0):
        st = AxisymmetricSpacetime(LAW, v, speed_unit=v / beta)
        mismatch.append(np.max(np.abs(st.lapse_squared(r) / st.conformal_factor_squared(r) - 1)))
        assert np.max(np.abs(st.lapse_squared(r) - (1 - beta**2))) < 2 * mismatch[-1]
        geo = st.vehicle_geodesic(0.6, 0.0, math.pi / 2, 0.5 / v, sample_times=[0.0, 0.5 / v])
        _, r1, phi1 = geo.coordinates[-1]
        _, ur, uphi = geo.velocities[-1]
        heading1 = phi1 + math.atan2(r1 * uphi, ur)   # lab-frame direction of motion at the end
        turning.append(heading1 - math.pi / 2)
    for seq in (mismatch, turning):
        assert seq[0] / seq[1] == pytest.approx(4, rel=0.05) and seq[1] / seq[2] == pytest.approx(4, rel=0.05)
    # the heading turns by int k sin(theta) / v^2 ds ~ k(0.6) * 0.5 m / v^2 for this short, nearly straight path
    assert turning[-1] == pytest.approx(float(LAW(0.6)) * 0.5 / 8.0**2, rel=0.05)


def test_paths_do_not_depend_on_the_speed_unit_or_the_energy_scale():
    t = np.linspace(0, 20, 41)
    ref = ST.vehicle_geodesic(*START, 20.0, sample_times=t).plane_positions
    for kw in (dict(speed_unit=7.0), dict(energy=3.0)):
        other = AxisymmetricSpacetime(LAW, V, **kw).vehicle_geodesic(*START, 20.0, sample_times=t)
        np.testing.assert_allclose(other.plane_positions, ref, atol=1e-9)


# -- conservation, potential and constants of motion ---------------------------------

def test_e_l_and_normalisation_are_conserved_along_geodesics():
    metric = ST.metric()
    r0, phi0, heading = START
    x0 = np.array([0.0, r0, phi0])
    u0 = timelike_velocity(metric, x0, [V * math.cos(heading), V * math.sin(heading) / r0])
    tau = np.linspace(0, 100.0, 2001)
    geo = geodesic(metric, x0, u0, (0, 100.0), samples=tau)
    drift = geo.drift()
    assert max(drift.values()) < 1e-10          # measured: 2e-13 normalisation, 3e-12 L
    c = ST.constants_of_motion(r0, heading)
    assert geo.energy[0] == pytest.approx(c.energy, rel=1e-13)
    assert geo.angular_momentum[0] == pytest.approx(c.angular_momentum, rel=1e-13)
    assert ST.speed_unit * geo.angular_momentum[-1] / geo.energy[-1] == pytest.approx(c.ell, rel=1e-10)


def test_effective_potential_turning_points_and_energy_equation():
    """eq. effPot: V(r_pm) = 1/2 at r_pm = ell e^{K_pm / v^2} / v; script-E = m rdot^2/2 + V = 1/2."""
    r0, phi0, heading = START
    p = ST.predict_orbit(r0, heading)
    for rt in (p.r_minus, p.r_plus):
        assert ST.effective_potential(rt, p.ell) == pytest.approx(0.5, abs=1e-13)
        assert rt == pytest.approx(p.ell * math.exp(ST.exponent(rt)) / V, rel=1e-12)
    orbit = ST.circular_orbits()[0]
    assert ST.effective_potential(orbit.radius, orbit.ell) == pytest.approx(0.5, abs=1e-14)
    assert ST.potential_minima(orbit.ell) == pytest.approx([orbit.radius], abs=1e-6)
    assert ST.potential_minima(0.9 * orbit.ell)[0] < orbit.radius - 0.01   # other minima are not at r_c
    geo = ST.vehicle_geodesic(r0, phi0, heading, 30.0, sample_times=np.linspace(0, 30, 301))
    r, u = geo.coordinates[:, 1], geo.velocities
    rdot = u[:, 1] / u[:, 0]                       # dr / d(ct), c = 1 m/s
    total = 0.5 * ST.effective_mass(r) * rdot**2 + ST.effective_potential(r, p.ell)
    np.testing.assert_allclose(total, 0.5, atol=1e-12)


def test_christoffel_symbols_are_those_of_paper_s4():
    """Gamma from the compiled kernel against eqs. geo1-geo3 with derivatives of
    alpha^2, Phi^2, Psi by central differences; on the surface metric too."""
    for st in (ST, AxisymmetricSpacetime(LAW, V, surface=True)):
        for r in (0.3, 0.62, 1.0):
            gamma = st.metric().christoffel([0.0, r, 0.4])
            d = lambda f: (f(r + 1e-5) - f(r - 1e-5)) / 2e-5
            A, B, P = st.lapse_squared, st.conformal_factor_squared, lambda s: st.radial_factor(s) ** 2
            BP = lambda s: B(s) * P(s)
            Br2 = lambda s: B(s) * s**2
            expected = {(0, 0, 1): d(A) / (2 * A(r)), (1, 0, 0): d(A) / (2 * BP(r)),
                        (1, 1, 1): d(BP) / (2 * BP(r)), (1, 2, 2): -d(Br2) / (2 * BP(r)),
                        (2, 1, 2): d(Br2) / (2 * Br2(r))}
            for (a, b, c), value in expected.items():
                assert gamma[a, b, c] == pytest.approx(float(value), rel=1e-7, abs=1e-12)
                assert gamma[a, c, b] == gamma[a, b, c]


# -- the surface model (Psi != 1): the paper's eqs. ref1/ref2 ------------------------

def test_surface_metric_reproduces_the_papers_surface_equations_and_its_precession():
    st = AxisymmetricSpacetime(LAW, V, surface=True)
    cg = HEAVY.turning * GRAVITY
    psi = lambda r: math.sqrt(1 + float(LAW.slope(r)) ** 2)
    dpsi = lambda r: float(LAW.slope(r)) * float(LAW.derivative(r)) / cg / psi(r)

    def ref(t, s):   # eqs. ref1, ref2 with k from the closed form
        r, phi, rd, phid = s
        k, P = float(LAW(r)), psi(r)
        rdd = r * phid**2 / P**2 - dpsi(r) / P * rd**2 + k * P / V**2 * rd**2 - k / P
        phidd = -2 * rd * phid / r + k * P / V**2 * rd * phid
        return [rd, phid, rdd, phidd]

    r0, phi0, heading = START
    t = np.linspace(0, 20, 21)
    sol = solve_ivp(ref, (0, 20), [r0, phi0, V * math.cos(heading) / psi(r0), V * math.sin(heading) / r0],
                    method="DOP853", rtol=1e-12, atol=1e-14, t_eval=t)
    geo = st.vehicle_geodesic(r0, phi0, heading, 20.0, sample_times=t)
    np.testing.assert_allclose(geo.coordinates[:, 1:], sol.y[:2].T, atol=1e-10)   # measured 1.3e-12
    long = st.vehicle_geodesic(r0, phi0, heading, 80.0, sample_times=[0.0])
    assert precession_per_period(long.apsides) == pytest.approx(st.precession_quadrature(r0, heading), abs=1e-7)
    assert st.precession_quadrature(r0, heading) != pytest.approx(ST.precession_quadrature(r0, heading), abs=1e-3)


# -- sources of k(r) ---------------------------------------------------------------

def test_turning_law_from_a_function_and_from_samples_agree_with_the_membrane():
    r0, heading = 0.65, math.radians(80)
    exact = ST.predict_orbit(r0, heading)
    from_function = AxisymmetricSpacetime(TurningLaw.function(LAW, LAW.r_min, LAW.r_max), V)
    radii = np.linspace(LAW.r_min, LAW.r_max, 400)
    from_samples = AxisymmetricSpacetime(TurningLaw.samples(radii, LAW(radii)), V)
    for st, tol in ((from_function, 1e-9), (from_samples, 1e-5)):
        p = st.predict_orbit(r0, heading)
        assert p.precession_quadrature == pytest.approx(exact.precession_quadrature, abs=tol)
        assert p.r_minus == pytest.approx(exact.r_minus, abs=tol) and p.r_plus == pytest.approx(exact.r_plus, abs=tol)
    noisy = LAW(radii) * (1 + 1e-3 * np.random.default_rng(1).standard_normal(radii.size))
    smooth = AxisymmetricSpacetime(TurningLaw.samples(radii, noisy, smoothing=1e-7), V)
    assert smooth.precession_quadrature(r0, heading) == pytest.approx(exact.precession_quadrature, abs=0.02)
    # a binned measurement (the analysis layer's k(r): r, k, k_std, count), one bin empty; of the
    # height-profile model's k(r), whose steeper k' the binned noise (1e-3 m/s^2) disturbs less
    # (the tilt model's flatter k(r) turns the same noise into a 1.5 times larger precession error)
    law = TurningLaw.membrane(SHEET.replace(slope="height-profile"), HEAVY)
    centres = np.arange(law.r_min + 0.01, law.r_max, 0.02)
    k_std = 0.02 * np.ones_like(centres)
    count = np.full(centres.size, 400)
    binned_k = law(centres) + k_std / np.sqrt(count) * np.random.default_rng(2).standard_normal(centres.size)
    binned_k[10] = np.nan
    binned = SimpleNamespace(r=centres, k=binned_k, k_std=k_std, count=count)
    measured = AxisymmetricSpacetime(TurningLaw.measured(binned), V)
    exact = AxisymmetricSpacetime(law, V).predict_orbit(r0, heading)
    assert measured.precession_quadrature(r0, heading) == pytest.approx(exact.precession_quadrature, abs=0.05)  # 0.034
    with pytest.raises(ValueError, match="not smooth"):
        TurningLaw.function(lambda r: np.abs(r - 0.5), 0.1, 1.0)
    with pytest.raises(ValueError, match="not finite"):
        TurningLaw.function(lambda r: np.where(r < 0.8, r, np.nan), 0.1, 1.0)
    with pytest.raises(ValueError, match="increasing"):
        TurningLaw.samples([0.1, 0.3, 0.2, 0.4, 0.5], [1, 2, 3, 4, 5])


def test_speed_at_or_above_the_metrics_light_speed_is_rejected():
    with pytest.raises(ValueError, match="speed of light"):
        AxisymmetricSpacetime(LAW, 1.0)
    with pytest.raises(ValueError, match="speed of light"):
        FieldSpacetime.membrane(SHEET, HEAVY, 2.0, speed_unit=1.5)
    AxisymmetricSpacetime(LAW, 1.0, speed_unit=1.5)  # fine in other units
    metric = ST.metric()
    with pytest.raises(ValueError, match="not timelike"):
        timelike_velocity(metric, [0.0, 0.6, 0.0], [0.0, 2.0 / 0.6])
    with pytest.raises(ValueError, match="g\\(u, u\\) = -1"):
        geodesic(metric, [0.0, 0.6, 0.0], [1.0, 0.0, 0.0], (0.0, 1.0))
    with pytest.raises(ValueError, match="domain"):
        ST.predict_orbit(1.19, math.pi / 2)


# -- time-dependent field: other vehicles moving ---------------------------------------

def test_time_dependent_s7_metric_with_a_moving_vehicle():
    """Geodesics of the time-dependent S7 metric change energy by -1/2 int d_t g(u, u)
    dtau and leave the vehicle's path (S7's eq. metricConstraint fails); the
    quasi-static connection (d_t g dropped) is the vehicle's path exactly."""
    s0, s1 = initial_state(0.7, 0.3, math.pi / 2), initial_state(0.45, 2.0, math.pi / 2)
    run = simulate(MembraneField(SHEET), [HEAVY, HEAVY], [s0, s1], 10.0, rtol=1e-11, atol=1e-13)
    assert run.outcome == ["running", "running"]
    others = (run.times, run.states[:, 1:, :2], [HEAVY.mass])
    quasi = FieldSpacetime.membrane(SHEET, HEAVY, V, others=others, quasi_static=True)
    path = quasi.vehicle_geodesic(s0, 10.0, sample_times=run.times)
    assert np.max(np.hypot(*(path.plane_positions - run.states[:, 0, :2]).T)) < 1e-6   # measured 2.5e-12 m
    full = FieldSpacetime.membrane(SHEET, HEAVY, V, others=others)
    geo = full.vehicle_geodesic(s0, 10.0, sample_times=run.times)
    metric, c = full.metric(), full.speed_unit
    power = []
    for x, u in zip(geo.coordinates, geo.velocities):
        h = 1e-4
        dgdt = (metric.components(x + [h, 0, 0]) - metric.components(x - [h, 0, 0])) / (2 * h)
        power.append(-0.5 * (u @ dgdt @ u) / u[0])     # dE/d(ct) = -dp_0/d(ct)
    gained = np.concatenate([[0], np.cumsum(0.5 * (np.array(power[1:]) + power[:-1]) * np.diff(c * run.times))])
    np.testing.assert_allclose(geo.energy - geo.energy[0], gained, atol=1e-7)
    speed = np.hypot(*np.gradient(geo.plane_positions, run.times, axis=0).T)
    assert np.max(np.abs(speed / V - 1)) > 0.01       # not the constant-speed vehicle
    assert np.max(np.hypot(*(geo.plane_positions - run.states[:, 0, :2]).T)) > 0.01


# -- the integrator on other metrics -------------------------------------------------

def test_schwarzschild_perihelion_advance_is_exact_and_has_the_weak_field_limit():
    orbit = schwarzschild_precession(1.0, 40.0, 6.2)
    metric = schwarzschild(1.0)
    x0 = np.array([0.0, 40.0, math.pi / 2, 0.0])
    u0 = np.array([orbit.energy / (1 - 2 / 40.0), 0.0, 0.0, 6.2 / 40.0**2])
    geo = geodesic(metric, x0, u0, (0.0, 3600.0), samples=np.linspace(0, 3600, 37), rtol=1e-12, atol=1e-12)
    assert np.sum(geo.apsides[:, 3] > 0) >= 2
    assert precession_per_period(geo.apsides) == pytest.approx(orbit.precession, rel=1e-9)
    assert max(geo.drift().values()) < 1e-10
    assert np.max(np.abs(geo.coordinates[:, 2] - math.pi / 2)) < 1e-12   # stays equatorial
    # weak field: exact / (6 pi M / p) - 1 = O(M / p)
    excess = []
    for ra in (1e3, 1e4, 1e5):
        rp = ra / 2
        L2 = 2 * (1 / ra - 1 / rp) / ((1 - 2 / ra) / ra**2 - (1 - 2 / rp) / rp**2)
        o = schwarzschild_precession(1.0, ra, math.sqrt(L2))
        assert o.r_periapsis == pytest.approx(rp, rel=1e-9)
        excess.append(o.precession / o.weak_field_precession - 1)
    assert excess[0] / excess[1] == pytest.approx(10, rel=0.05) and excess[1] / excess[2] == pytest.approx(10, rel=0.05)


def test_complex_step_metric_gives_the_exact_christoffel_symbols():
    @nb.njit
    def schwarzschild_by_hand(x, params, data, g):
        M = params[0]
        f = 1 - 2 * M / x[1]
        for a in range(4):
            for b in range(4):
                g[a, b] = 0
        g[0, 0] = -f
        g[1, 1] = 1 / f
        g[2, 2] = x[1] ** 2
        g[3, 3] = (x[1] * np.sin(x[2])) ** 2

    by_hand = metric_from_function(schwarzschild_by_hand, 4, params=[1.3], chart="spherical")
    exact = schwarzschild(1.3)
    for x in ([0.0, 7.0, 1.1, 0.3], [5.0, 3.1, 0.2, 2.0]):
        np.testing.assert_allclose(by_hand.christoffel(x), exact.christoffel(x), rtol=1e-13, atol=1e-15)


# -- examples are tests ---------------------------------------------------------------

def test_effective_potential_example_runs(tmp_path):
    from examples import effective_potential as ex

    st = ex.spacetime()
    orbit, r, curves = ex.potential_family(st)
    assert curves[0][2] == pytest.approx([orbit.radius], abs=1e-6)     # ell_max: the minimum is r_c
    assert all(V.min() < 0.5 for _, V, _ in curves[1:])
    data = ex.precession_against_inverse_ell(st, orbit.radius * np.array([0.85, 1.1, 1.25]))
    assert np.all(data[:, 1] < 0)      # heavy car: retrograde (about -140 deg per radial period)
    assert (tmp_path / "v.png").exists() is False
    ex.main(str(tmp_path / "v.png"))
    assert (tmp_path / "v.png").stat().st_size > 0


def test_geodesic_vs_vehicle_example_runs():
    from examples import geodesic_vs_vehicle as ex

    run, geo, sheet_geo = ex.paths(duration=10.0)
    assert np.max(np.hypot(*(geo.plane_positions - run.states[:, 0, :2]).T)) < 1e-9
    assert sheet_geo.stopped_by == "outer"
