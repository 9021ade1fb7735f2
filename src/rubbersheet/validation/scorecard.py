"""The scorecard: every claim computed with one model (``rubbersheet validate``)."""

from __future__ import annotations

from typing import Callable, Optional

from .claims import Claim, load_claims, score, select
from .measures import Context
from .models import Model, model


def validate(model: Model, ids=None, progress: Optional[Callable[[float], None]] = None,
             claims: list[Claim] | None = None) -> dict:
    """Score the claims (all, or those named in ``ids``) with ``model``.

    Returns the scorecard: ``{"model", "description", "parameters", "claims":
    [row, ...], "n_claims", "n_agree", "n_held_out", "n_held_out_agree"}``,
    each row as :func:`rubbersheet.validation.claims.score` makes it.
    """
    chosen = select(claims if claims is not None else load_claims(), ids)
    ctx = Context(model)
    rows = []
    for k, claim in enumerate(chosen):
        rows.append(score(claim, ctx))
        if progress is not None:
            progress((k + 1) / len(chosen))
    held = [r for r in rows if r["held_out"]]
    return dict(model=model.name, description=model.description,
                parameters={key: value for key, value in model.parameters},
                claims=rows, n_claims=len(rows), n_agree=sum(r["agrees"] for r in rows),
                n_held_out=len(held), n_held_out_agree=sum(r["agrees"] for r in held))


def summary_line(card: dict) -> str:
    """One line: how many claims agree, overall and held out (and how many
    the model could not compute, if any)."""
    failed = sum("error" in row for row in card["claims"])
    return (f"model {card['model']}: {card['n_agree']} of {card['n_claims']} claims agree; "
            f"held out: {card['n_held_out_agree']} of {card['n_held_out']}"
            + (f"; {failed} not computed (see their error)" if failed else ""))


def contradiction_notes(card: dict, preset: str, claims: list[Claim] | None = None) -> list[str]:
    """One line for each claim tied to ``preset`` (a preset or sweep named
    after a paper figure) that the model contradicts."""
    tied = {c.id: c for c in (claims or load_claims()) if preset in c.presets}
    return [f"note: the model contradicts the paper's claim {row['id']} ({tied[row['id']].where}): paper "
            f"{row['paper_text']}, model {row['model_text']}" for row in card["claims"]
            if row["id"] in tied and not row["agrees"]]


def preset_notes(preset: str, model_name: str = "default") -> list[str]:
    """The :func:`contradiction_notes` of a preset scenario or sweep: the claims
    tied to it (their ``presets``), computed with the named model by their own
    measures (the same scenario as the preset's under the default model)."""
    claims = load_claims()
    ids = [c.id for c in claims if preset in c.presets]
    if not ids:
        return []
    return contradiction_notes(validate(model(model_name), ids, claims=claims), preset, claims)
