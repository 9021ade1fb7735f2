"""The paper's two-vehicle experiments (experiments.two_vehicle, docs/many-vehicles.md):
cohesion of two cars with and without the coupling, in the paper's slope model and
with the tilt, and the controller experiment's margin against its gain."""

import math

import numpy as np
import pytest

from rubbersheet.experiments import cohesion_experiment, controller_experiment
from rubbersheet.io import presets


COHESION_RATIOS = (1.0, 1.15, 1.3, 1.45, 1.6)


@pytest.fixture(scope="module")
def cohesion():
    """The paper's model (height-profile slopes), which its Fig. merge d simulates."""
    return cohesion_experiment(ratios=COHESION_RATIOS, duration=30.0, slope="height-profile")


@pytest.fixture(scope="module")
def cohesion_tilt():
    return cohesion_experiment(ratios=COHESION_RATIOS, duration=30.0)


@pytest.mark.parametrize("model", ["cohesion", "cohesion_tilt"])
def test_equal_cars_do_not_touch_and_the_gap_at_30s_shrinks_with_the_leading_mass(model, request):
    on = request.getfixturevalue(model)["coupled"]
    assert on[0]["time_to_contact"] is None and on[0]["min_separation"] > 2 * 0.05
    gaps = [m["separation_at"] for m in on]
    assert all(np.isfinite(gaps))
    assert np.all(np.diff(gaps) < 0), gaps


def test_coupling_off_does_not_close_the_gap_but_on_it_does(cohesion):
    for on, off in zip(cohesion["coupled"], cohesion["uncoupled"]):
        start = off["separation"][0]
        assert off["min_separation"] >= start - 1e-12       # never closer than at the start
        assert off["separation_at"] > start
        assert on["separation_at"] < start - 0.05


def test_with_the_tilt_the_pull_is_weaker_but_coupling_still_closes_the_gap(cohesion, cohesion_tilt):
    """The tilt counts the car's own image term half: on the flat sheet that
    term steepens each car's slope towards the frame less, and the gap at 30 s
    is larger for every mass ratio than in the paper's model, yet the coupled
    cars still end closer than the independent ones and than at the start."""
    for paper, tilt in zip(cohesion["coupled"], cohesion_tilt["coupled"]):
        assert tilt["separation_at"] > paper["separation_at"]
    for on, off in zip(cohesion_tilt["coupled"], cohesion_tilt["uncoupled"]):
        start = off["separation"][0]
        assert off["min_separation"] >= start - 1e-12
        assert on["separation_at"] < start < off["separation_at"]


@pytest.mark.parametrize("slope", ["height-profile", "tilt"])
def test_margin_grows_with_the_gain_when_gamma0_matches_the_start(slope):
    """In both models the margin grows with A. With the motors' top speed
    (0.32 m/s), in the paper's model A = 0 and 2 collide and A >= 4 escapes, as
    in the paper; the tilt model's weaker pull lets every gain pass (b = 1.11
    2R_v uncontrolled)."""
    result = controller_experiment(gains=(0.0, 2.0, 4.0, 8.0), matched=True, slope=slope)
    margins = [m["margin"] for m in result["runs"]]
    assert np.all(np.diff(margins) >= -1e-9) and margins[3] > margins[2] > margins[0] + 0.05, margins
    touched = {"height-profile": [True, True, False, False], "tilt": [False, False, False, False]}[slope]
    assert [m["touched"] for m in result["runs"]] == touched
    assert max(float(np.nanmax(m["speed"])) for m in result["runs"]) == pytest.approx(0.32, rel=1e-12)
    np.testing.assert_allclose([m["speed"][0] for m in result["runs"]], 0.15, rtol=1e-9)


def test_with_the_papers_gamma0_the_controller_starts_at_its_minimum_speed():
    """The model's tilt at the start (8.2 deg) is far below gamma0 = 15 deg, so
    for A >= 2 the law asks for a negative speed and the car crawls at the
    clip (docs/many-vehicles.md): a finding, not the paper's result."""
    result = controller_experiment(gains=(0.0, 4.0), matched=False, duration=20.0)
    slow = result["runs"][1]
    assert math.degrees(slow["tilt"][0]) == pytest.approx(presets.matched_gamma0(), rel=1e-12)
    assert slow["speed"][0] == pytest.approx(0.05 * 0.15)
    assert slow["touched"]


def test_the_presets_name_the_green_function_only_where_it_is_not_the_default():
    from rubbersheet.io.scenario import parse

    assert "green" not in presets.cohesion_text(1.37) and "green" not in presets.controller_text(4.0)
    disc = parse(presets.controller_text(4.0, slope="height-profile", green="disc", duration=1.0), "<disc>")
    assert disc.membrane.green == "disc" and disc.membrane.slope == "height-profile"
    exact = parse(presets.cohesion_text(1.37, slope="height-profile", sheet="paper-D13.9"), "<exact>")
    assert exact.membrane.green == "exact"
    # the two-car sheet (paper-flat) has no cap: there the flat disc's images are the exact Green's function
    assert presets.matched_gamma0("height-profile", "disc") == presets.matched_gamma0("height-profile")
