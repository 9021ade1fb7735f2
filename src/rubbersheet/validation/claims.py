"""The paper's claims (claims.toml beside this file) and their agreement rules.

A claim holds the paper's value or relation, where it stands, the measure that
computes it and the rule that judges agreement; :func:`score` computes one
with a model. The rules are the same for every claim of a kind
(docs/validation.md):

- ``error-bar``: the paper gives ``paper +- error``; agreement is
  ``|model - paper| <= error``.
- ``approximate``: a value without an error bar ("about", "around"):
  ``|model - paper| <= APPROXIMATE * |paper|``.
- ``relation``: a sign, outcome, ordering or yes/no: the model's equals the paper's.
- ``bound``: ``lower <= model <= upper``.
"""

from __future__ import annotations

import dataclasses
import tomllib
from importlib import resources
from typing import Any, Optional

from .measures import MEASURES, Context

APPROXIMATE = 0.25   # the tolerance of a value the paper gives without an error bar
RULES = ("error-bar", "approximate", "relation", "bound")


@dataclasses.dataclass(frozen=True)
class Claim:
    """One result of the paper that a model can be held to (claims.toml)."""

    id: str
    where: str
    quote: str
    quantity: str
    measure: str
    rule: str
    args: dict = dataclasses.field(default_factory=dict)
    paper: Any = None
    error: Optional[float] = None
    lower: Optional[float] = None
    upper: Optional[float] = None
    unit: str = ""
    training: bool = False
    assumed: str = ""
    readings: tuple = ()
    presets: tuple = ()
    reason: str = ""

    def __post_init__(self):
        where = f"claim {self.id!r}"
        if self.rule not in RULES:
            raise ValueError(f"{where}: rule = {self.rule!r} is not allowed: choose one of {', '.join(RULES)}")
        if self.measure not in MEASURES:
            raise ValueError(f"{where}: measure = {self.measure!r} is not allowed: choose one of "
                             f"{', '.join(sorted(MEASURES))}")
        needs = {"error-bar": ("paper", "error"), "approximate": ("paper",), "relation": ("paper",),
                 "bound": ()}[self.rule]
        missing = [name for name in needs if getattr(self, name) is None]
        if self.rule == "bound" and self.lower is None and self.upper is None:
            missing.append("lower or upper")
        if missing:
            raise ValueError(f"{where}: rule {self.rule!r} needs {', '.join(missing)}")

    @property
    def held_out(self) -> bool:
        """Not in the calibration's training set."""
        return not self.training

    def paper_text(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        if self.rule == "error-bar":
            return f"{self.paper:g} +- {self.error:g}{unit}"
        if self.rule == "approximate":
            return f"about {self.paper:g}{unit} (within {APPROXIMATE:.0%})"
        if self.rule == "bound":
            parts = ([f">= {self.lower:g}"] if self.lower is not None else []) + (
                [f"<= {self.upper:g}"] if self.upper is not None else [])
            return " and ".join(parts) + unit
        return str(self.paper)

    @property
    def tolerance(self) -> Optional[float]:
        """The largest |model - paper| that agrees (None for relations and bounds)."""
        if self.rule == "error-bar":
            return self.error
        return APPROXIMATE * abs(self.paper) if self.rule == "approximate" else None

    def deviation(self, value) -> Optional[float]:
        """(model - paper) / tolerance: within [-1, 1] agrees (None where no tolerance or value)."""
        if self.tolerance is None or value is None:
            return None
        return (value - self.paper) / self.tolerance

    def agrees(self, value) -> bool:
        """Whether a model's value agrees with the paper by this claim's rule
        (a model that gives no value does not)."""
        if value is None:
            return False
        if self.rule == "relation":
            return value == self.paper
        if self.tolerance is not None:
            return abs(value - self.paper) <= self.tolerance
        return (self.lower is None or value >= self.lower) and (self.upper is None or value <= self.upper)


def load_claims(text: str | None = None) -> list[Claim]:
    """The claims of claims.toml (or of ``text``, the same layout), checked."""
    if text is None:
        text = resources.files(__package__).joinpath("claims.toml").read_text()
    data = tomllib.loads(text)
    fields = {f.name for f in dataclasses.fields(Claim)}
    claims = []
    for entry in data.get("claim", []):
        unknown = sorted(set(entry) - fields)
        if unknown:
            raise ValueError(f"claim {entry.get('id')!r}: key {unknown[0]!r} is not allowed: choose from "
                             f"{', '.join(sorted(fields))}")
        entry = {**entry, "readings": tuple(entry.get("readings", ())), "presets": tuple(entry.get("presets", ()))}
        claims.append(Claim(**entry))
    ids = [c.id for c in claims]
    duplicated = sorted({i for i in ids if ids.count(i) > 1})
    if duplicated:
        raise ValueError(f"claim id {duplicated[0]!r} is not allowed twice")
    return claims


def select(claims: list[Claim], ids) -> list[Claim]:
    """The claims named in ``ids`` (all of them for None), in the table's order."""
    if ids is None:
        return claims
    known = {c.id for c in claims}
    for i in ids:
        if i not in known:
            import difflib

            near = difflib.get_close_matches(i, known, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise ValueError(f"claim = {i!r} is not allowed: not in the claims table{hint}")
    wanted = set(ids)
    return [c for c in claims if c.id in wanted]


def score(claim: Claim, ctx: Context) -> dict:
    """One row of the scorecard: the claim computed with ``ctx.model``.

    A model that cannot run the claim's scenario (a ValueError: a car that
    would tip over on its chassis, an integration that gives up, a parameter
    outside what a scenario allows) gives no value: the row says why under
    ``error``, does not agree, and the other claims are still computed."""
    try:
        result = MEASURES[claim.measure](ctx, **claim.args)
        value = result.value if result.value is None or isinstance(result.value, str) else float(result.value)
        text, error = result.text, None
    except ValueError as exc:
        value, error = None, f"{type(exc).__name__}: {exc}"
        text = f"not computed ({error})"
    agrees = bool(claim.agrees(value))
    paper = claim.paper if claim.paper is not None else claim.paper_text()
    row = dict(id=claim.id, where=claim.where, quantity=claim.quantity, paper=paper,
               paper_text=claim.paper_text(), model=value, model_text=text, agrees=agrees,
               held_out=claim.held_out, rule=claim.rule, unit=claim.unit,
               deviation=claim.deviation(value))
    if error is not None:
        row["error"] = error
    if not agrees and claim.reason:
        row["reason"] = claim.reason
    return row
