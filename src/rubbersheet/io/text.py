"""Numbers as text for people, shared by the command's tables and the figures' labels."""

from __future__ import annotations

import math


def with_se(value, se, spec=".4g", sign=False) -> str:
    """``value +- se`` rounded to the standard error's second significant
    digit (both in the same decimal places); ``value`` alone, by ``spec``,
    without a finite error; "-" for None."""
    if value is None or not math.isfinite(value):
        return "-"
    plus = "+" if sign else ""
    if se is None or not math.isfinite(se) or se <= 0:
        return format(value, plus + spec)
    digits = max(0, 1 - math.floor(math.log10(se)))
    return f"{value:{plus}.{digits}f} +- {se:.{digits}f}"
