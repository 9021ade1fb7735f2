"""The engine's tilt-controller runs (Fig. 8, two coupled cars) against an
independent reference: the same cars in plain SciPy, solve_ivp on the
membrane's tilt gradients (examples/controller_yaw_inertia.py)."""

import pytest

from examples.controller_yaw_inertia import COM_OFFSET, controller_run
from rubbersheet import validation
from rubbersheet.experiments.runner import run_scenario
from rubbersheet.experiments.two_vehicle import controller_measures
from rubbersheet.io import presets
from rubbersheet.io.scenario import parse

MODEL = validation.model("default").with_parameters({"paper-heavy.com_offset": COM_OFFSET})


def _engine(gain):
    text = MODEL.scenario_text(presets.controller_text(gain, None, 60.0))
    run, ds, _ = run_scenario(parse(text, f"<controller A = {gain:g}>"))
    return controller_measures(run, ds)


@pytest.mark.parametrize("gain", [2.0, 8.0])
def test_the_controlled_car_touches_when_the_reference_does(gain):
    engine, reference = _engine(gain), controller_run(gain)
    assert engine["touched"] and reference[0] == "contact"
    assert engine["time_to_contact"] == pytest.approx(reference[1], abs=1e-3)  # s (they agree to 3e-5 s)


def test_without_control_the_closest_approach_is_the_references():
    engine, reference = _engine(0.0), controller_run(0.0)
    assert not engine["touched"] and reference[0] == "clear"
    assert engine["margin"] == pytest.approx(reference[2], abs=5e-4)  # m (both from samples: 1.2e-4 m apart)


def test_a_reading_floor_adds_in_quadrature_whatever_the_heading():
    import math

    import numpy as np

    import rubbersheet as rs
    from examples.controller_yaw_inertia import _drive

    sheet, floor = rs.Membrane.preset("paper-flat"), math.radians(13.0)
    start = np.array([0.6 / math.sqrt(2), 0.6 / math.sqrt(2), math.radians(135.0), 0.4, 0.0, math.pi / 2])
    tilts, pitched = [], []
    for heading in (0.0, 1.0, 2.5):  # the controlled car turned on the spot: its tilt keeps its size
        state = start.copy()
        state[2] = heading
        bare, read = _drive(state, sheet, 4.0, 0.0)[2], _drive(state, sheet, 4.0, 0.0, floor)[2]
        assert read == pytest.approx(math.hypot(bare, floor), rel=1e-12)
        tilts.append(read)
        pitched.append(_drive(state, sheet, 4.0, math.radians(11.0))[2])
    assert max(tilts) - min(tilts) < 1e-12
    # unlike a fixed nose-up pitch, which adds along the heading (docs/validation.md: the car turned downhill)
    assert max(pitched) - min(pitched) > math.radians(1.0)
    assert math.degrees(tilts[0]) == pytest.approx(14.9, abs=0.05)  # docs/validation.md: 14.9 deg at the start
