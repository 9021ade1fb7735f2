"""Noisy vehicles (engine.noise): orders of the scheme, statistics, zero noise, reproducibility."""

import math

import numba as nb
import numpy as np
import pytest

from rubbersheet.engine.fields import MembraneField, function_field
from rubbersheet.engine.noise import Noise, simulate_ensemble, stepper
from rubbersheet.engine.simulate import compiled, initial_state, pack_vehicles, simulate, terminal_flags
from rubbersheet.physics import speed as speed_laws
from rubbersheet.physics.membrane import Membrane
from rubbersheet.physics.vehicle import GRAVITY, Vehicle

CAR = Vehicle(0.1, 0.05, C=0.1, epsilon=0.0)
V = 0.2
A = 0.2 / (CAR.turning * GRAVITY)  # paraboloid curvature: circular orbit of radius v / sqrt(C g A) ~ 0.45 m


@nb.njit
def _level(x, y, t):
    return 0.0


@nb.njit
def _level_gradient(x, y, t):
    return 0.0, 0.0


@nb.njit
def _bowl(x, y, t):
    return 0.5 * A * (x * x + y * y)


@nb.njit
def _bowl_gradient(x, y, t):
    return A * x, A * y


LEVEL = function_field(_level, gradient=_level_gradient)
BOWL = function_field(_bowl, gradient=_bowl_gradient)


def _paths(field, noise, y0, duration, n_fine, factors, n_paths, seed=3):
    """End states of the scheme at steps duration / (n_fine / f) for each f in
    ``factors``, every step size driven by the same Brownian and OU paths
    (the fine normals summed into the coarse ones); (len(factors), n_paths, 3)."""
    rhs, _ = compiled(field, speed_laws.constant_speed)
    integrate = stepper(rhs)
    table = pack_vehicles([CAR], [(V,)])
    shared = (field.data, np.array([field.bounds[0], field.bounds[1], 1.0]), np.full(1, -1, np.int64), 0)
    terminal = terminal_flags(1, True, ())
    rng = np.random.default_rng(seed)
    out = np.empty((len(factors), n_paths, 3))
    tau, sigma = noise.speed_correlation_time, noise.speed_jitter
    for p in range(n_paths):
        fine = rng.standard_normal((n_fine, 2))
        xi0 = np.array([sigma * rng.standard_normal()])
        for k, f in enumerate(factors):
            h = duration / (n_fine // f)
            a_f = math.exp(-h / f / tau)
            kick_f, kick = sigma * math.sqrt(1 - a_f**2), sigma * math.sqrt(1 - a_f**(2 * f))
            blocks = fine.reshape(-1, f, 2)
            w = a_f ** np.arange(f - 1, -1, -1)        # the exact OU recursion over the block
            normals = np.column_stack([blocks[:, :, 0].sum(1) / math.sqrt(f),
                                       (blocks[:, :, 1] @ w) * kick_f / kick if sigma > 0
                                       else blocks[:, :, 1].sum(1)])
            r = integrate(np.array(y0, float), xi0, 0.0, h, np.array([math.sqrt(2 * noise.heading_diffusion * h)]),
                          np.array([a_f**f]), np.array([kick]), normals, shared, table.ravel().copy(),
                          np.zeros(0), terminal, 3)
            out[k, p] = r[4]
    return out


def _order(steps, errors):
    return np.polyfit(np.log(steps), np.log(errors), 1)[0]


@pytest.mark.slow
def test_strong_order_is_one_against_a_fine_path():
    """Stochastic Heun with additive heading noise: strong order 1 (Kloeden &
    Platen 1992, sec. 11.1), measured on the bowl with heading and speed noise
    against a 64x finer step driven by the same Brownian paths."""
    noise = Noise(heading_diffusion=0.05, speed_jitter=0.1, speed_correlation_time=0.5)
    factors = [64, 32, 16, 8, 1]
    ends = _paths(BOWL, noise, (0.5, 0.0, 1.8), 4.0, 1024, factors, 60)
    err = np.linalg.norm(ends[:-1] - ends[-1], axis=2).mean(axis=1)
    steps = 4.0 / (1024 // np.array(factors[:-1]))
    order = _order(steps, err)
    assert 0.8 < order < 1.3, (order, err)


@pytest.mark.slow
def test_weak_order_two_on_a_level_sheet():
    """Weak order of E[x(T)] on a level sheet with heading diffusion D:
    closed form v cos psi0 (1 - exp(-D T)) / D. The heading is exact at the
    steps (additive noise, no drift), so the scheme's expected x is the
    trapezoid rule of v cos psi0 exp(-D t): its weak error is that rule's,
    O(h^2). Common random numbers against the 32x finer step make the bias
    visible above the Monte Carlo spread."""
    d, psi0, duration, paths = 1.0, 0.3, 4.0, 4000
    factors = [32, 16, 8, 1]
    ends = _paths(LEVEL, Noise(heading_diffusion=d), (0.0, 0.0, psi0), duration, 128, factors, paths, seed=5)
    steps = duration / (128 // np.array(factors))

    def trapezoid(h):
        t = np.linspace(0.0, duration, int(round(duration / h)) + 1)
        f = V * math.cos(psi0) * np.exp(-d * t)
        return h * (f.sum() - (f[0] + f[-1]) / 2)

    exact = V * math.cos(psi0) * (1 - math.exp(-d * duration)) / d
    diff = ends[:-1, :, 0] - ends[-1, :, 0]
    bias, spread = diff.mean(axis=1), diff.std(axis=1) / math.sqrt(paths)
    predicted = np.array([trapezoid(h) - trapezoid(steps[-1]) for h in steps[:-1]])
    assert np.all(np.abs(bias - predicted) < 4 * spread), (bias, predicted, spread)
    assert np.all(bias > 3 * spread)
    # three points over two octaves at 13, 20 and 33 % relative spread: order 2 +- 0.5 (2 sigma)
    assert 1.5 < _order(steps[:-1], bias) < 2.5, bias
    # the fine path's mean against the closed form, and E[cos(psi - psi0)] = exp(-D T) at every step
    assert abs(ends[-1, :, 0].mean() - exact) < 4 * ends[-1, :, 0].std() / math.sqrt(paths)
    c = np.cos(ends[:, :, 2] - psi0)
    assert np.all(np.abs(c.mean(axis=1) - math.exp(-d * duration)) < 4 * c.std(axis=1) / math.sqrt(paths))


@pytest.mark.slow
def test_heading_variance_grows_as_2_d_t_on_a_level_sheet():
    d, trials = 0.02, 1500
    e = simulate_ensemble(LEVEL, [CAR], [(0.0, 0.0, 0.3)], 10.0, [Noise(heading_diffusion=d)], trials=trials,
                          seed=11, step=0.05, speeds=[speed_laws.constant(V)], sample_rate=1.0)
    psi = e.run.states[:, :, 2] - 0.3
    var = psi.var(axis=1, ddof=1)
    t = e.run.times
    # the sample variance of a normal has relative standard error sqrt(2 / (n - 1))
    tol = 4 * math.sqrt(2 / (trials - 1)) * 2 * d * t[1:]
    assert np.all(np.abs(var[1:] - 2 * d * t[1:]) < tol), (var, 2 * d * t)
    # E[cos(psi - psi0)] = exp(-D t) (closed form for Brownian heading)
    mean_cos = np.cos(psi[-1]).mean()
    assert abs(mean_cos - math.exp(-d * 10.0)) < 4 * np.cos(psi[-1]).std() / math.sqrt(trials)


@pytest.mark.slow
def test_speed_jitter_is_an_ou_process():
    """Straight line (no heading noise): x(T) - v T = v int xi dt, whose
    variance is 2 sigma^2 tau^2 (T / tau - 1 + exp(-T / tau))."""
    sigma, tau, T, trials = 0.1, 0.5, 3.0, 1500
    e = simulate_ensemble(LEVEL, [CAR], [(0.0, 0.0, 0.0)], T, [Noise(0.0, sigma, tau)], trials=trials, seed=2,
                          step=0.01, speeds=[speed_laws.constant(V)], sample_rate=0)
    travel = e.run.final[:, 0] / V - T
    expected = 2 * sigma**2 * tau**2 * (T / tau - 1 + math.exp(-T / tau))
    assert abs(travel.var(ddof=1) - expected) < 4 * math.sqrt(2 / (trials - 1)) * expected
    assert abs(travel.mean()) < 4 * math.sqrt(expected / trials)
    np.testing.assert_allclose(e.run.final[:, 1], 0.0, atol=1e-15)


SHEET = Membrane.preset("paper-D13.9")
HEAVY = Vehicle.preset("paper-heavy", lateral_offset=0.004)
START = [initial_state(0.6, 0.0, math.pi / 2)]


def test_zero_noise_is_the_deterministic_engine_exactly():
    det = simulate(MembraneField(SHEET), [HEAVY], START, 20.0, sample_rate=10.0)
    e = simulate_ensemble(MembraneField(SHEET), [HEAVY], START, 20.0, [Noise()], trials=3, sample_rate=10.0)
    for k in range(3):
        np.testing.assert_array_equal(e.run.states[:, k], det.states[:, 0])
        np.testing.assert_array_equal(e.run.apsides[k], det.apsides[0])
    assert list(e.trial) == [0, 1, 2]


@pytest.mark.slow
def test_the_scheme_without_noise_converges_at_order_two_to_the_engine():
    """Forced through the fixed-step scheme, zero noise leaves Heun's method,
    whose global error is O(h^2) against the adaptive engine (rtol 1e-11)."""
    field = MembraneField(SHEET)
    det = simulate(field, [HEAVY], START, 20.0, sample_rate=1.0, rtol=1e-11, atol=1e-14)
    errors = []
    steps = [0.04, 0.02, 0.01]
    for h in steps:
        e = simulate_ensemble(field, [HEAVY], START, 20.0, [Noise()], step=h, sample_rate=1.0, force_scheme=True)
        errors.append(np.abs(e.run.states[:, 0, :2] - det.states[:, 0, :2]).max())
    assert 1.9 < _order(steps, errors) < 2.1, errors


def test_trials_are_reproducible_bit_for_bit_across_chunks():
    noise = [Noise(heading_diffusion=2e-3, speed_jitter=0.05, speed_correlation_time=1.0, bias_std=0.01)]
    kw = dict(seed=7, step=0.01, sample_rate=5.0)
    field = MembraneField(SHEET)
    whole = simulate_ensemble(field, [HEAVY], START, 15.0, noise, trials=5, **kw)
    again = simulate_ensemble(field, [HEAVY], START, 15.0, noise, trials=5, **kw)
    parts = [simulate_ensemble(field, [HEAVY], START, 15.0, noise, trials=t, first_trial=f, **kw)
             for f, t in ((0, 2), (2, 1), (3, 2))]
    np.testing.assert_array_equal(whole.run.states, again.run.states)
    np.testing.assert_array_equal(whole.run.states, np.concatenate([p.run.states for p in parts], axis=1))
    np.testing.assert_array_equal(whole.bias, np.concatenate([p.bias for p in parts]))
    for k, (p, j) in enumerate(((0, 0), (0, 1), (1, 0), (2, 0), (2, 1))):
        np.testing.assert_array_equal(whole.run.apsides[k], parts[p].run.apsides[j])
    other = simulate_ensemble(field, [HEAVY], START, 15.0, noise, trials=5, **{**kw, "seed": 8})
    assert not np.array_equal(whole.run.states, other.run.states)
    assert np.unique(whole.bias).size == 5 and np.all(np.abs(whole.bias - HEAVY.bias) < 0.05)


def test_cap_and_frame_stop_a_trial():
    field = MembraneField(SHEET)
    inward = simulate_ensemble(field, [HEAVY], [initial_state(0.3, 0.0, math.pi)], 10.0, [Noise(1e-3)], step=1e-3,
                               sample_rate=0)
    outward = simulate_ensemble(field, [HEAVY], [initial_state(0.9, 0.0, 0.0)], 10.0, [Noise(1e-3)], step=1e-3,
                                sample_rate=0)
    assert inward.run.outcome == ["cap"] and outward.run.outcome == ["frame"]
    # located within the step: the rim touches the cap / the frame to O(v h)
    r_in, r_out = (math.hypot(*e.run.final[0, :2]) for e in (inward, outward))
    assert abs(r_in - (SHEET.cap_radius + HEAVY.radius)) < V * 1e-3
    assert abs(r_out - (SHEET.radius - HEAVY.radius)) < V * 1e-3


def test_a_contact_stops_a_trial_and_is_its_outcome():
    # two cars head-on on a level sheet, 0.6 m apart at 0.2 m/s: they touch after (0.6 - 2 R_v) / 0.4 = 1.25 s
    starts = [initial_state(0.3, math.pi, math.pi), initial_state(0.3, 0.0, math.pi)]  # both heading inward
    e = simulate_ensemble(LEVEL, [CAR, CAR], starts, 5.0, [Noise(1e-6)] * 2, trials=2, step=1e-3, sample_rate=0,
                          speeds=[speed_laws.constant(V)] * 2)
    assert e.run.outcome == ["contact"] * 4
    assert np.allclose(e.run.t_end, (0.6 - 2 * CAR.radius) / (2 * V), atol=2e-3)


@pytest.mark.parametrize("kw, message", [
    (dict(heading_diffusion=-1.0), "heading_diffusion = -1.0"),
    (dict(speed_jitter=1.5), "speed_jitter = 1.5"),
    (dict(speed_correlation_time=0.0), "speed_correlation_time = 0.0"),
    (dict(bias_std=float("nan")), "bias_std = nan"),
])
def test_bad_noise_is_named(kw, message):
    with pytest.raises(ValueError, match=message):
        Noise(**kw)


@pytest.mark.parametrize("kw, message", [(dict(trials=0), "trials = 0"), (dict(seed=-1), "seed = -1"),
                                         (dict(step=0.0), "step = 0.0")])
def test_bad_ensemble_arguments_are_named(kw, message):
    with pytest.raises(ValueError, match=message):
        simulate_ensemble(LEVEL, [CAR], [(0, 0, 0)], 1.0, [Noise(0.1)], **kw)


@pytest.mark.parametrize("d", [2e-3, 0.0])
def test_heading_diffusion_is_recovered_from_a_noisy_recording(d):
    """A synthetic recording with known noise: the heavy car with heading
    diffusion d and 2 % speed jitter, 200 s at 120 Hz, 0.2 mm of position
    noise. The estimate (analysis.noise_estimate) is within four of its
    standard errors (from the spread over blocks of the recording), which
    are at most a tenth of the true D; the sampling noise is the intercept:
    s^2 ~ 2 sigma_p^2 / (v dt)^2 for chords of dt = 0.05 s."""
    from rubbersheet.analysis.noise_estimate import heading_diffusion

    car = Vehicle.preset("paper-heavy", epsilon=0.02)
    e = simulate_ensemble(MembraneField(SHEET), [car], [initial_state(0.6, 0.0, math.radians(80))], 200.0,
                          [Noise(d, speed_jitter=0.02, speed_correlation_time=1.0)], seed=2, step=1e-3,
                          sample_rate=120.0, force_scheme=True)
    assert e.run.outcome == ["running"]
    sigma_p = 2e-4
    p = e.run.states[:, 0, :2] + np.random.default_rng(9).normal(0.0, sigma_p, (e.run.times.size, 2))
    est = heading_diffusion([(e.run.times, p)], SHEET, car, stride=6)
    assert abs(est.D - d) < 4 * est.D_se, est
    assert est.D_se < max(0.1 * d, 3e-5)
    s2 = 2 * sigma_p**2 / (V * est.dt) ** 2
    assert abs(est.s2 - s2) < 0.2 * s2, (est.s2, s2)


def test_heading_diffusion_needs_enough_data():
    from rubbersheet.analysis.noise_estimate import heading_diffusion

    t = np.arange(50) / 10
    with pytest.raises(ValueError, match="paths have 49 chords"):
        heading_diffusion([(t, np.column_stack([0.5 + 0.01 * t, 0.02 * t]))], SHEET, HEAVY)


NOISY_SCENARIO = """\
[membrane]
preset = "paper-D13.9"

[[vehicle]]
name = "heavy"
preset = "paper-heavy"
speed = 0.2
r0 = 0.6
heading0 = 80.0
[vehicle.noise]
heading_diffusion = 1e-3
speed_jitter = 0.02
speed_correlation_time = 1.0
bias_std = 0.005

[run]
duration = 40.0
sample_rate = 20.0
seed = 4
trials = 3
noise_step = 0.005
"""


def test_simulate_and_analyze_an_ensemble_from_the_command_line(tmp_path):
    import json

    import xarray as xr
    from typer.testing import CliRunner

    from rubbersheet.cli import app

    (tmp_path / "noisy.toml").write_text(NOISY_SCENARIO)
    cli = CliRunner()
    res = cli.invoke(app, ["simulate", str(tmp_path / "noisy.toml"), "-o", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert [v["name"] for v in summary["vehicles"]] == ["heavy.t0", "heavy.t1", "heavy.t2"]
    (stats,) = summary["ensemble"]
    values = [v["precession_deg"] for v in summary["vehicles"] if v["precession_deg"] is not None]
    assert stats["vehicle"] == "heavy" and stats["precession_deg"]["n"] == len(values) >= 2
    assert stats["precession_deg"]["mean"] == pytest.approx(np.mean(values), abs=1e-12)
    assert stats["precession_deg"]["spread"] == pytest.approx(np.std(values, ddof=1), abs=1e-12)
    with xr.open_dataset(tmp_path / "noisy.nc") as ds:
        assert list(ds.trial.values) == [0, 1, 2] and set(ds.template.values) == {"heavy"}
        assert np.unique(ds.epsilon.values).size == 3
    res = cli.invoke(app, ["analyze", str(tmp_path / "noisy.nc"), "-o", str(tmp_path / "an"), "--json"])
    assert res.exit_code == 0, res.output
    (stats,) = json.loads(res.stdout)["ensemble"]
    assert stats["vehicle"] == "heavy" and stats["trials"] == 3 and stats["r_c"]["n"] == 3


@pytest.mark.parametrize("edit, message", [
    (("heading_diffusion = 1e-3", "heading_diffusion = -1e-3"), "vehicle.0.noise.heading_diffusion = -0.001"),
    (("trials = 3", "trials = 0"), "run.trials = 0"),
    (("noise_step = 0.005", "noise_step = 1.0"), "run.noise_step = 1.0"),
    (("bias_std = 0.005", "bias = 0.005"), "unknown key vehicle.0.noise.bias"),
    (("seed = 4", "seed = 4\ncontact = 'cohere'"), "run.contact = 'cohere' is not allowed with noise"),
])
def test_bad_noise_keys_are_refused(edit, message):
    from rubbersheet.io.scenario import ScenarioError, parse

    with pytest.raises(ScenarioError, match=message):
        parse(NOISY_SCENARIO.replace(*edit), "noisy.toml")


def test_fit_estimates_the_heading_diffusion_of_a_recording(tmp_path):
    """rubbersheet fit --noise on a plain CSV of a noisy car (D = 2e-3
    rad^2/s, 0.2 mm position noise, 60 s): D within four standard errors."""
    import json

    from typer.testing import CliRunner

    from rubbersheet.cli import app

    car = Vehicle.preset("paper-heavy")
    d = 2e-3
    e = simulate_ensemble(MembraneField(SHEET), [car], [initial_state(0.6, 0.0, math.radians(80))], 60.0,
                          [Noise(d)], seed=5, step=1e-3, sample_rate=120.0)
    assert e.run.outcome == ["running"]
    p = e.run.states[:, 0, :2] + np.random.default_rng(1).normal(0.0, 2e-4, (e.run.times.size, 2))
    np.savetxt(tmp_path / "take.csv", np.column_stack([e.run.times, p]), delimiter=",", header="t,x,y",
               comments="")
    res = CliRunner().invoke(app, ["fit", str(tmp_path / "take.csv"), "--membrane", "paper-D13.9", "--noise",
                                   "--duration", "0", "--json", "-o", str(tmp_path)])
    assert res.exit_code == 0, res.output
    noise = json.loads(res.stdout)["noise"]
    assert abs(noise["heading_diffusion"] - d) < 4 * noise["heading_diffusion_se"], noise
    assert noise["heading_diffusion_se"] < 0.25 * d


def test_a_trial_too_large_for_memory_is_refused():
    with pytest.raises(ValueError, match=r"step = 1e-05 is not allowed here: .* GiB"):
        simulate_ensemble(LEVEL, [CAR], [(0, 0, 0)], 1e4, [Noise(0.1)], step=1e-5)


def test_the_light_car_example_uses_the_reports_noise_level():
    from pathlib import Path

    from examples.light_car_ensemble import spread
    from rubbersheet.io.scenario import load
    from rubbersheet.report.sections import LIGHT_HEADING_DIFFUSION

    scenario = load(Path(__file__).parents[2] / "examples" / "light_car_ensemble.toml")
    assert scenario.noisy and scenario.trials == 10 and scenario.seed == 2020
    assert scenario.vehicles[0].noise == Noise(heading_diffusion=LIGHT_HEADING_DIFFUSION)
    assert scenario.membrane.slope == "height-profile"
    s = spread(LIGHT_HEADING_DIFFUSION, trials=3)
    assert s["n"] >= 2 and s["mean"] > 0  # prograde, as the paper's light car
    # under the tilt model the same car falls into the cap (the example's docstring says so)
    tilt = spread(LIGHT_HEADING_DIFFUSION, trials=3, slope="tilt")
    assert tilt["cap"] >= 2
