"""The report's opening section: the scorecard of ``rubbersheet validate``
(docs/validation.md), every claim of the paper with its rule and verdict."""

from __future__ import annotations

from ..validation import calibrated as with_calibration, load_claims, model, summary_line, validate
from .html import Row, Section

# measures left out of a quick build (noisy ensembles and the FEM; about a minute together), listed as such
QUICK_SKIPS = ("light_trials_precession", "light_trials_bound_fraction", "variability_ratio", "fem_relative_error")


def _verdict(row) -> str:
    return "agrees" if row["agrees"] else "differs"


def scorecard_section(ctx) -> Section:
    """Every claim computed with the default model, and where it differs,
    with the calibration shipped with the package (``validate --calibrated``;
    a quick build skips the measures of :data:`QUICK_SKIPS` and says so in
    their rows)."""
    from ..plot.scorecard import scorecard_figure

    claims = load_claims()
    skipped = [c for c in claims if ctx.quick and c.measure in QUICK_SKIPS]
    ids = [c.id for c in claims if c not in skipped]
    card = validate(model("default"), ids, claims=claims)
    calibrated = validate(with_calibration(model("default")), ids, claims=claims)
    by_id = {row["id"]: row for row in calibrated["claims"]}
    rows = []
    for row in card["claims"]:
        note = f"{row['where']}; rule: {row['rule']}" + ("" if row["held_out"] else "; training claim")
        cal = by_id[row["id"]]
        if (cal["model_text"], cal["agrees"]) != (row["model_text"], row["agrees"]):
            note += f". Calibrated (validate --calibrated): {cal['model_text'] or 'no value'}, {_verdict(cal)}"
        if not row["agrees"] and row.get("reason"):
            note += f". Why: {row['reason']}"
        rows.append(Row(f"{row['id']}: {row['quantity']}", row["paper_text"], row["model_text"] or "no value",
                        _verdict(row), note))
    rows += [Row(f"{c.id}: {c.quantity}", c.paper_text(), "not computed in a quick build", "input",
                 "rubbersheet validate --claims " + c.id) for c in skipped]
    caption = (f"{summary_line(card)}; with the calibration shipped with the package, {summary_line(calibrated)}. "
               "Each claim of the paper (claims.toml), computed with rubbersheet's default "
               "model and judged by one rule per kind: within the paper's error bar; within 25 % where it gives "
               "none; the same sign, outcome or ordering; or inside the stated bound. "
               "rubbersheet validate --json gives the same table; docs/validation.md explains the rules, "
               "the training claims and the calibration.")
    return Section("scorecard", "Scorecard: the paper's claims against the default model", "every section",
                   caption, [ctx.figure(scorecard_figure(card), "scorecard.png")], rows)
