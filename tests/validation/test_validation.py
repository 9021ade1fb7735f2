"""The claims table, its agreement rules, the scorecard, calibration and the
``validate`` / ``calibrate`` commands (docs/validation.md).

Only claims that cost no integration are computed here; the full scorecard is
``rubbersheet validate`` (about a minute warm) and its figures are in
docs/validation.md.
"""

import json
import math
import re

import pytest
from typer.testing import CliRunner

from rubbersheet import validation
from rubbersheet.cli import app
from rubbersheet.validation import calibration as calib
from rubbersheet.validation.claims import APPROXIMATE, Claim, load_claims, score, select
from rubbersheet.validation.measures import MEASURES, Context, Value
from rubbersheet.validation.scorecard import contradiction_notes, summary_line

runner = CliRunner()
CHEAP = ["turning-constant-theory", "imbalance-epsilon", "bias-acceleration"]


def test_the_table_holds_every_kind_of_claim_once():
    claims = load_claims()
    assert len(claims) >= 25
    assert len({c.id for c in claims}) == len(claims)
    assert {c.rule for c in claims} == set(validation.claims.RULES)
    assert all(c.where and c.quote and c.quantity for c in claims)
    training = [c.id for c in claims if c.training]
    assert 1 <= len(training) and sum(c.held_out for c in claims) >= 5
    # every calibrated parameter is fitted to a declared training claim
    assert {p.claim for p in calib.PARAMETERS} <= set(training)
    # where the paper contradicts itself, the table keeps both readings and says which it uses
    assert all("Used:" in r for c in claims for r in c.readings)
    assert len([c for c in claims if c.readings]) >= 5


def test_a_bad_entry_is_named_with_what_is_allowed():
    entry = '[[claim]]\nid = "x"\nwhere = "w"\nquote = "q"\nquantity = "v"\nmeasure = "turning_constant"\n'
    with pytest.raises(ValueError, match="rule = 'close' is not allowed: choose one of error-bar"):
        load_claims(entry + 'rule = "close"\npaper = 1.0\n')
    with pytest.raises(ValueError, match="rule 'error-bar' needs error"):
        load_claims(entry + 'rule = "error-bar"\npaper = 1.0\n')
    with pytest.raises(ValueError, match="key 'papr' is not allowed"):
        load_claims(entry + 'rule = "approximate"\npapr = 1.0\n')
    with pytest.raises(ValueError, match="'x' is not allowed twice"):
        load_claims(2 * (entry + 'rule = "approximate"\npaper = 1.0\n'))
    with pytest.raises(ValueError, match="measure = 'nope' is not allowed"):
        load_claims(entry.replace("turning_constant", "nope") + 'rule = "approximate"\npaper = 1.0\n')
    with pytest.raises(ValueError, match="did you mean 'rc-D13.9'"):
        select(load_claims(), ["rc-D13.8"])


def _claim(rule, **fields):
    return Claim(id="c", where="w", quote="q", quantity="v", measure="turning_constant", rule=rule, **fields)


def test_each_rule_agrees_on_its_edge_and_not_beyond():
    bar = _claim("error-bar", paper=22.0, error=16.0)
    assert bar.agrees(38.0) and bar.agrees(6.0) and not bar.agrees(38.01) and not bar.agrees(None)
    about = _claim("approximate", paper=-60.0)
    assert about.tolerance == pytest.approx(APPROXIMATE * 60.0)
    assert about.agrees(-75.0) and not about.agrees(-75.1) and not about.agrees(60.0)
    assert about.deviation(-75.0) == pytest.approx(-1.0)
    relation = _claim("relation", paper="escapes")
    assert relation.agrees("escapes") and not relation.agrees("collides")
    bound = _claim("bound", lower=0.5)
    assert bound.agrees(0.5) and not bound.agrees(0.49) and bound.tolerance is None
    with pytest.raises(ValueError, match="needs lower or upper"):
        _claim("bound")


def test_cheap_claims_computed_with_the_default_model():
    card = validation.validate(validation.model("default"), CHEAP)
    rows = {r["id"]: r for r in card["claims"]}
    assert list(rows) == CHEAP and card["n_claims"] == 3
    # C = L_c^2 / (L_c^2 + R_v^2 / 2) with L_c 1 cm, R_v 5 cm (paper S1): 1 / 13.5
    assert rows["turning-constant-theory"]["model"] == pytest.approx(1 / 13.5, rel=1e-12)
    assert all(r["agrees"] and r["held_out"] for r in rows.values())
    assert card["n_agree"] == card["n_held_out_agree"] == 3
    assert summary_line(card) == "model default: 3 of 3 claims agree; held out: 3 of 3"
    json.dumps(card)  # every value is JSON (no numpy scalars)


def test_a_claim_the_model_cannot_compute_is_a_miss_with_its_error_and_the_rest_are_scored(monkeypatch):
    claims = select(load_claims(), CHEAP)

    def tips_over(ctx, **args):
        raise ValueError("the car would tip over on its chassis")

    monkeypatch.setitem(MEASURES, claims[1].measure, tips_over)
    card = validation.validate(validation.model("default"), CHEAP)
    rows = {r["id"]: r for r in card["claims"]}
    failed = rows[claims[1].id]
    assert failed["model"] is None and not failed["agrees"] and failed["deviation"] is None
    assert failed["error"] == "ValueError: the car would tip over on its chassis"
    assert failed["model_text"].startswith("not computed (ValueError: the car would tip over")
    assert card["n_claims"] == 3 and card["n_agree"] == 2 and all(rows[c.id]["agrees"] for c in (claims[0], claims[2]))
    assert summary_line(card).endswith("claims agree; held out: 2 of 3; 1 not computed (see their error)")
    json.dumps(card)


def test_a_calibrated_parameter_changes_what_the_measures_see():
    model = validation.model("default").with_parameters({"paper-heavy.com_offset": 0.012})
    row = score(select(load_claims(), ["turning-constant-theory"])[0], Context(model))
    assert row["model"] == pytest.approx(0.012**2 / (0.012**2 + 0.05**2 / 2), rel=1e-12)
    assert not row["agrees"]  # 0.110 against about 0.074
    with pytest.raises(ValueError, match="parameter = 'paper-heavy.mas' is not allowed"):
        validation.model("default").with_parameters({"paper-heavy.mas": 0.2})


def test_a_miss_is_named_on_the_preset_it_is_tied_to():
    claims = load_claims()
    card = {"claims": [dict(id="controller-A4-escapes", agrees=False, paper_text="no",
                            model_text="yes (after 2.5 s)"),
                       dict(id="controller-A8-escapes", agrees=True, paper_text="no", model_text="no")]}
    assert contradiction_notes(card, "controller-A4", claims) == [
        "note: the model contradicts the paper's claim controller-A4-escapes (Controlling cohesion; Fig. escape f): "
        "paper no, model yes (after 2.5 s)"]
    assert contradiction_notes(card, "controller-A8", claims) == []


def test_calibration_finds_the_root_and_the_agreeing_interval(monkeypatch):
    # a model value linear in the parameter: 10 + 1000 x, against paper 20 +- 2 -> x = 0.01, [0.008, 0.012]
    monkeypatch.setattr(calib, "_value_of", lambda model, claim, key, x: 10.0 + 1000.0 * x)
    claim = _claim("error-bar", paper=20.0, error=2.0)
    p = calib.Parameter("paper-heavy.com_offset", "c", 0.005, 0.02, "m", "test")
    fit = calib.fit_parameter(validation.model("default"), p, claim)
    assert fit["status"] == "fitted"
    assert fit["value"] == pytest.approx(0.01, abs=1e-8)
    assert fit["interval"] == pytest.approx([0.008, 0.012], abs=1e-8)
    # the best value at the edge of the physical range is refused, with the reason
    monkeypatch.setattr(calib, "_value_of", lambda model, claim, key, x: 1000.0 * x)
    fit = calib.fit_parameter(validation.model("default"), p, claim)
    assert fit["status"] == "refused" and fit["value"] is None and "edge of the physical range" in fit["reason"]
    # no model value anywhere
    monkeypatch.setattr(calib, "_value_of", lambda model, claim, key, x: None)
    fit = calib.fit_parameter(validation.model("default"), p, claim)
    assert fit["status"] == "refused" and "no value" in fit["reason"]


@pytest.mark.parametrize("separations, falls", [((0.44, 0.34, 0.26), "yes"), ((0.35, 0.10, 0.10), "yes"),
                                                 ((0.35, 0.36, 0.10), "no"), ((0.30, 0.30, 0.30), "no")])
def test_the_separation_at_30_s_falls_when_it_never_rises_and_ends_lower(separations, falls):
    """separation-falls-with-m21: pairs that have touched stay at contact, so
    two of them at 0.1 m still fall from an untouched pair (claims.toml readings)."""
    ctx = Context(validation.model("default"))
    for m21, separation in zip((1.0, 1.3, 1.6), separations):
        ctx.cache["_cohesion", (m21,)] = {"separation_at": separation}
    assert MEASURES["separation_falls"](ctx, ratios=[1.0, 1.3, 1.6]).value == falls


def test_the_drive_compliance_ranges_from_a_held_speed_to_the_bare_gearmotor():
    from rubbersheet.physics.vehicle import PAPER_HEAVY_COMPLIANCE

    (drive,) = [p for p in calib.PARAMETERS if p.key == "paper-heavy.drive_compliance"]
    assert (drive.lower, drive.upper) == (0.0, PAPER_HEAVY_COMPLIANCE)
    assert drive.claim == "cohesion-time-m21-1.30"


@pytest.mark.slow
def test_the_drive_compliance_is_fitted_inside_its_range_and_its_training_claim_then_agrees():
    """The two cars at m21 1.30 touch after about 25 s only with a drive
    stiffer than the bare gearmotor (docs/validation.md): the fit lies inside
    the range, below the gearmotor's line at its rated voltage."""
    from rubbersheet.physics.vehicle import PAPER_HEAVY_NO_LOAD, PAPER_HEAVY_STALL, PAPER_TOP_SPEED
    from rubbersheet.physics.vehicle import gearmotor_compliance

    (drive,) = [p for p in calib.PARAMETERS if p.key == "paper-heavy.drive_compliance"]
    (claim,) = select(load_claims(), [drive.claim])
    fit = calib.fit_parameter(validation.model("default"), drive, claim, points=9)
    assert fit["status"] == "fitted", fit["reason"]
    lo, hi = fit["interval"]
    assert drive.lower < lo <= fit["value"] <= hi < drive.upper
    assert fit["value"] < gearmotor_compliance(PAPER_TOP_SPEED, PAPER_HEAVY_NO_LOAD, PAPER_HEAVY_STALL, 1.0)
    row = score(claim, Context(validation.model("default").with_parameters({drive.key: fit["value"]})))
    assert row["agrees"] and row["model"] == pytest.approx(25.0, abs=0.5)


def test_calibration_files_are_checked_against_the_physical_range(tmp_path):
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"calibrated": {"paper-light.com_offset": 0.0044}}))
    assert calib.read_parameters(good) == {"paper-light.com_offset": 0.0044}
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"calibrated": {"paper-light.com_offset": 0.05}}))
    with pytest.raises(ValueError, match=r"paper-light.com_offset = 0.05 is not allowed: must lie in \[0.002"):
        calib.read_parameters(bad)
    bad.write_text("{}")
    with pytest.raises(ValueError, match="not a calibration file"):
        calib.read_parameters(bad)


def test_validate_command_json_and_files(tmp_path):
    result = runner.invoke(app, ["validate", "--claims", ",".join(CHEAP), "-o", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    card = json.loads(result.stdout)
    for key in ("model", "claims", "n_claims", "n_agree", "n_held_out", "n_held_out_agree"):
        assert key in card
    assert [r["id"] for r in card["claims"]] == CHEAP
    for row in card["claims"]:
        assert {"id", "where", "quantity", "paper", "model", "agrees", "held_out"} <= set(row)
    assert card["files"] == [card["figure"], card["scorecard"]] == [str(tmp_path / "validation-default.png"),
                                                                   str(tmp_path / "validation-default.json")]
    assert all((tmp_path / path.rsplit("/", 1)[-1]).exists() for path in card["files"])
    assert json.loads((tmp_path / "validation-default.json").read_text())["n_claims"] == 3


def test_validate_calibrated_scores_with_the_shipped_calibration(tmp_path):
    values = calib.read_parameters(calib.SHIPPED)  # inside every physical range
    assert set(values) == {p.key for p in calib.PARAMETERS}
    result = runner.invoke(app, ["validate", "--calibrated", "--claims", "turning-constant-measured", "-o",
                                 str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    card = json.loads(result.stdout)
    assert card["model"] == "default+calibrated" and card["parameters"] == values
    assert card["claims"][0]["agrees"] and not card["claims"][0]["held_out"]  # C = 0.073, its training claim
    both = runner.invoke(app, ["validate", "--calibrated", "--parameters", str(calib.SHIPPED), "-o", str(tmp_path)])
    assert both.exit_code == 2 and "--calibrated with --parameters" in both.output


@pytest.mark.slow
def test_the_shipped_calibration_is_what_calibrate_fits_today():
    """validation/calibration-default.json is `rubbersheet calibrate` of the
    default model: a change of the model or the claims that moves a fit
    fails here until the file is made again (docs/validation.md)."""
    shipped = json.loads(calib.SHIPPED.read_text())
    fitted = validation.calibrate(validation.model("default"))
    assert [f["status"] for f in fitted["parameters"]] == [f["status"] for f in shipped["parameters"]]
    for key, value in shipped["calibrated"].items():
        assert fitted["calibrated"][key] == pytest.approx(value, rel=1e-6), key


def test_validate_command_bad_input_exits_2(tmp_path):
    result = runner.invoke(app, ["validate", "--claims", "rc-D13.8", "-o", str(tmp_path)])
    assert result.exit_code == 2 and "did you mean 'rc-D13.9'" in result.output
    result = runner.invoke(app, ["validate", "--model", "tilted", "-o", str(tmp_path)])
    assert result.exit_code == 2 and "model" in result.output
    bad = tmp_path / "calibration.json"
    bad.write_text(json.dumps({"calibrated": {"paper-heavy.com_offset": 0.5}}))
    result = runner.invoke(app, ["validate", "--parameters", str(bad), "--claims", CHEAP[0], "-o", str(tmp_path)])
    assert result.exit_code == 2 and "must lie in" in result.output
    assert not list(tmp_path.glob("validation-*"))  # nothing written on bad input


def test_every_measure_is_used_by_a_claim():
    assert set(MEASURES) == {c.measure for c in load_claims()}
    assert isinstance(MEASURES["turning_constant"](Context(validation.model("default")), car="paper-heavy"), Value)


# -- predictions ------------------------------------------------------------------------------------------------

def test_the_precession_at_r_c_agrees_with_a_simulated_near_circular_orbit():
    from rubbersheet.analysis.orbits import precession_per_period
    from rubbersheet.engine.fields import MembraneField
    from rubbersheet.engine.simulate import initial_state, simulate
    from rubbersheet.physics import speed as speed_laws
    from rubbersheet.validation.predictions import heavy_precession_at_rc

    m = validation.model("default")
    row = heavy_precession_at_rc(m, "paper-D9.6")
    assert row["low"] is None and row["high"] is None  # no calibrated interval: no range
    # independent: the engine's orbit started 5 mm outside r_c, heading along the circle (counter-clockwise)
    run = simulate(MembraneField(m.sheet("paper-D9.6")), [m.car("paper-heavy")],
                   [initial_state(row["r_c"] + 0.005, 0.0, math.pi / 2)], 120.0,
                   speeds=[speed_laws.constant(0.2)], sample_rate=0)
    simulated = math.degrees(precession_per_period(run.apsides[0]))
    assert row["value"] < 0 and abs(simulated - row["value"]) < 0.02 * abs(row["value"])


def test_a_calibrated_interval_gives_the_prediction_a_range(tmp_path):
    from rubbersheet.validation.predictions import Interval, heavy_precession_at_rc

    interval = Interval("paper-heavy.com_offset", 0.0099, 0.0098, 0.0100)
    row = heavy_precession_at_rc(validation.model("default"), "paper-D5.3", interval)
    assert row["low"] < row["high"] and row["low"] <= row["value"] <= row["high"]
    calibration = tmp_path / "calibration.json"
    calibration.write_text(json.dumps({"calibrated": {"paper-heavy.com_offset": 0.0099}, "parameters": [
        {"key": "paper-heavy.com_offset", "interval": [0.0098, 0.0100]}]}))
    assert calib.read_intervals(calibration) == [interval]
    calibration.write_text(json.dumps({"calibrated": {"paper-heavy.com_offset": 0.0099}, "parameters": []}))
    with pytest.raises(ValueError, match="has interval = None, which is not allowed"):
        calib.read_intervals(calibration)


def test_each_prediction_carries_the_interval_of_the_parameter_it_depends_on(monkeypatch):
    from rubbersheet.validation import predictions

    seen = {}

    def recorded(name, key):
        def prediction(model, interval):
            seen[key] = interval
            return dict(id=name, command=f"rubbersheet predict --only {name}")
        return prediction

    for name, key in (("controller-escape-gain", "controller"), ("cohesion-time-m21-1.37", "cohesion")):
        monkeypatch.setitem(predictions.PREDICTIONS, name, recorded(name, key))
    lever = predictions.Interval(predictions.HEAVY_LEVER_ARM, 0.0099, 0.0098, 0.0100)
    drive = predictions.Interval(predictions.HEAVY_DRIVE, 0.045, 0.036, 0.065)
    rows = predictions.predict(validation.model("default"), [lever, drive],
                               only=["controller-escape-gain", "cohesion-time-m21-1.37"])
    assert seen == {"controller": drive, "cohesion": None}
    assert [r["varies"] for r in rows] == [predictions.HEAVY_DRIVE, None]


def test_predict_calibrated_names_the_command_that_gives_each_value(tmp_path):
    result = runner.invoke(app, ["predict", "--calibrated", "--only", "heavy-precession-at-rc-D5.3", "-o",
                                 str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    (row,) = json.loads(result.stdout)["predictions"]
    assert row["command"] == "rubbersheet predict --only heavy-precession-at-rc-D5.3 --calibrated"
    assert row["varies"] == "paper-heavy.com_offset" and row["low"] < row["value"] < row["high"]


def test_the_incline_speed_drop_is_the_motor_line_of_the_calibrated_drive():
    from rubbersheet.physics.vehicle import GRAVITY, Vehicle
    from rubbersheet.validation.predictions import Interval, incline_speed_drop

    assert incline_speed_drop(validation.model("default"))["value"] == 0.0  # a drive that holds its speed
    drive = Interval("paper-heavy.drive_compliance", 0.0445, 0.0356, 0.0652)
    row = incline_speed_drop(validation.model("default").with_parameters({drive.key: drive.value}), drive)
    # independent: the drop is alpha tan(5 deg), alpha = dv/dF m g / v0 (docs/dynamics.md)
    alphas = [c * Vehicle.preset("paper-heavy").mass * GRAVITY / 0.2 for c in (0.0445, 0.0356, 0.0652)]
    expected = [100 * a * math.tan(math.radians(5.0)) for a in alphas]
    assert row["value"] == pytest.approx(expected[0], rel=1e-12)
    assert (row["low"], row["high"]) == pytest.approx((expected[1], expected[2]), rel=1e-12)
    assert 3.0 < row["value"] < 3.3  # the 3.2 % the calibration's notes quote


def test_the_parked_car_reads_its_level_pitch_only_on_its_rigid_body():
    from rubbersheet.physics import chassis
    from rubbersheet.validation.predictions import parked_imu_tilt

    assert parked_imu_tilt(validation.model("default"))["value"] == 0.0  # the sheet is level at its centre
    rigid = validation.model("rigid-imu")
    row = parked_imu_tilt(rigid)
    sheet, car = rigid.sheet("paper-flat"), rigid.car("paper-heavy")
    pose = chassis.body_pose(sheet, car, chassis.paper_chassis("paper-heavy", sheet), (0.0, 0.0), 1.0)
    # any heading: at the centre the body only pitches, nose up (the caster carries less than the wheels)
    assert abs(pose.roll) < 1e-9 and pose.pitch > 0
    assert row["value"] == pytest.approx(math.degrees(pose.pitch), rel=1e-9)
    assert 9.0 < row["value"] < 12.0  # docs/dynamics.md: about 10.5 deg of level pitch


def test_predictions_describe_a_gain_that_never_escapes_and_an_unmoved_range():
    from rubbersheet.validation.predictions import describe

    none = dict(value=None, low=None, high=None, unit="", gains=[0.0, 4.0, 8.0])
    assert describe(none) == ("none of A 0, 4, 8", "")
    flat = dict(value=0.0, low=0.0, high=0.0, unit="deg")
    assert describe(flat) == ("0 deg", "")
    assert describe({**flat, "high": 0.5}) == ("0 deg", "0 to 0.5 deg")


def test_predict_with_another_model_names_it_in_each_command(tmp_path):
    result = runner.invoke(app, ["predict", "--model", "motor", "--only", "incline-speed-drop-5deg", "-o",
                                 str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    (row,) = json.loads(result.stdout)["predictions"]
    assert row["command"] == "rubbersheet predict --only incline-speed-drop-5deg --model motor"
    car = validation.model("motor").car("paper-heavy")
    assert row["value"] == pytest.approx(100 * car.motor_load_factor(0.2) * math.tan(math.radians(5.0)))


def test_the_report_lists_the_predictions_and_what_a_quick_build_leaves_out(tmp_path):
    from rubbersheet.report.predictions import predictions_section
    from rubbersheet.report.sections import Context
    from rubbersheet.validation.predictions import NOISY, PREDICTIONS

    section = predictions_section(Context(tmp_path, quick=True))
    by_id = {row.quantity.split(":")[0]: row for row in section.rows}
    assert list(by_id) == [n for n in PREDICTIONS if n not in NOISY] + list(NOISY)
    assert all(by_id[n].agreement == "input" and "quick" in by_id[n].ours for n in NOISY)
    assert by_id["parked-imu-tilt"].ours == "0 deg" and "--model rigid-imu" in by_id["parked-imu-tilt"].comment
    assert all(re.search(r"rubbersheet predict --only \S+ --calibrated", row.comment) for row in section.rows)
    assert section.figures == []  # the cohesion figure needs the ensembles


def test_the_noisy_cohesion_scenario_and_bad_prediction_ids():
    from rubbersheet.io.scenario import parse
    from rubbersheet.validation import predictions

    scenario = parse(predictions.cohesion_scenario(validation.model("default"), 1.37, 3), "<test>")
    assert scenario.noisy and scenario.trials == 3 and scenario.contact == "stop"
    assert [v.noise.heading_diffusion for v in scenario.vehicles] == [predictions.COHESION_DIFFUSION] * 2
    assert scenario.vehicles[1].vehicle.mass == pytest.approx(1.37 * scenario.vehicles[0].vehicle.mass)
    with pytest.raises(ValueError, match="did you mean 'controller-escape-gain'"):
        predictions.predict(validation.model("default"), only=["controller-escape-gains"])


def test_the_papers_procedure_is_a_named_model():
    """The paper's heights are the flat disc's images (eq. analSlnMem, S9),
    differentiated along the height profile; applied on the capped D 13.9 cm
    sheet that puts the heavy car's circular orbit at 0.479 m with about -20
    deg of precession (an independent calculation, quoted in the issue on the
    car the paper built), where the exact annulus gives 0.574 m."""
    import math

    from rubbersheet.spacetime import AxisymmetricSpacetime

    paper = validation.model("paper-procedure")
    sheet = paper.sheet("paper-D13.9")
    assert (sheet.green, sheet.slope) == ("disc", "height-profile")
    orbit = [o for o in AxisymmetricSpacetime.membrane(sheet, paper.car("paper-heavy"), 0.2).circular_orbits()
             if o.stable][0]
    assert abs(orbit.radius - 0.479) < 0.002
    assert abs(math.degrees(orbit.precession_perturbative) + 20.0) < 1.0
    text = paper.scenario_text('[membrane]\npreset = "paper-flat"\nslope = "tilt"\n\n[[vehicle]]\n')
    assert text.startswith('[membrane]\nslope = "height-profile"\ngreen = "disc"\npreset = "paper-flat"\n')
