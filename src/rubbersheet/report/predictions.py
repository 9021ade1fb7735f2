"""The report's predictions: what the calibrated model says that the paper
did not measure (``rubbersheet predict --calibrated``; docs/validation.md,
"Predictions"), each with its uncertainty and the command that gives it."""

from __future__ import annotations

from ..validation import choose
from ..validation.predictions import COHESION_TRIALS, NOISY, PREDICTIONS, describe, predict
from .html import Row, Section

# predictions whose value hangs on the car's rigid body: shown for the model rigid-imu too
BODY = ("parked-imu-tilt",)


def _note(row, spread: str) -> str:
    over = f" over {row['varies']}'s calibrated interval" if row["varies"] else ""
    return (f"uncertainty: {spread}{over}; " if spread else "") + row["command"]


def predictions_section(ctx) -> Section:
    """Every prediction of ``rubbersheet predict --calibrated`` (a quick
    build leaves out the noisy ensembles, :data:`NOISY`, and says so in their
    rows); where the car's rigid body decides a value (:data:`BODY`), the
    model rigid-imu's beside it."""
    from ..plot.scorecard import cohesion_prediction_figure

    shipped, rigid = choose("default", shipped=True), choose("rigid-imu", shipped=True)
    skipped = [name for name in PREDICTIONS if ctx.quick and name in NOISY]
    rows = predict(shipped.model, shipped.intervals, [n for n in PREDICTIONS if n not in skipped],
                   flags=shipped.flags)
    body = {r["id"]: r for r in predict(rigid.model, rigid.intervals, BODY)}
    table = []
    for row in rows:
        value, spread = describe(row)
        note = _note(row, spread)
        if row["id"] in body:
            rigid_value, rigid_spread = describe(body[row["id"]])
            note += (f". With the rigid body (--model rigid-imu): {rigid_value}"
                     + (f" ({rigid_spread})" if rigid_spread else ""))
        table.append(Row(f"{row['id']}: {row['quantity']}", "not measured", value, "new", note))
    table += [Row(f"{name}: time to contact of two cars, {COHESION_TRIALS} noisy trials", "not measured",
                  "not computed in a quick build", "input", f"rubbersheet predict --only {name}{shipped.flags}")
              for name in skipped]
    cohesion = [r for r in rows if r["id"] in NOISY]
    figures = [ctx.figure(cohesion_prediction_figure(cohesion), "predictions-cohesion.png")] if cohesion else []
    caption = ("What the calibrated model (the calibration shipped with the package) predicts that the paper did "
               "not measure, each with its uncertainty: the range over the calibrated parameter it depends on most, "
               "or the spread of seeded noisy trials. The last rows are the measurements that would settle the "
               "claims the model misses (docs/validation.md). rubbersheet predict --calibrated --json gives the same "
               "table.")
    return Section("predictions", "Predictions: what the paper did not measure", "beyond the paper's data",
                   caption, figures, table)
