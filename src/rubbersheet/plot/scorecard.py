"""The figure of ``rubbersheet validate``: every claim against the paper."""

from __future__ import annotations

import numpy as np

from . import plt

LIMIT = 3.0  # deviations beyond 3 tolerances are drawn at the edge


def scorecard_figure(card: dict):
    """One row per claim: (model - paper) / tolerance for the claims with a
    value (agreement inside the shaded band), and agrees / differs for
    relations and bounds; training claims marked with a hollow symbol."""
    rows = card["claims"]
    fig, ax = plt.subplots(figsize=(8.5, 0.26 * len(rows) + 1.6), constrained_layout=True)
    y = np.arange(len(rows))[::-1]
    ax.axvspan(-1, 1, color="tab:green", alpha=0.15, lw=0, label="agrees (within the paper's error bar or 25 %)")
    for yi, row in zip(y, rows):
        colour = "tab:green" if row["agrees"] else "tab:red"
        if row["deviation"] is not None:
            x, marker = float(np.clip(row["deviation"], -LIMIT, LIMIT)), "o"
        else:
            x, marker = (0.0, "s") if row["agrees"] else (LIMIT, "X")
        if row["model"] is None:
            x, marker = LIMIT, "X"
        ax.plot([x], [yi], marker=marker, ms=6, color=colour,
                mfc="none" if not row["held_out"] else colour, ls="none")
    ax.set_yticks(y, [r["id"] for r in rows], fontsize=8)
    ax.set_xlim(-LIMIT - 0.3, LIMIT + 0.3)
    ax.set_xlabel("(model - paper) / tolerance; squares: relation holds, crosses: it does not or no value")
    ax.set_title(f"{card['model']}: {card['n_agree']} of {card['n_claims']} claims agree "
                 f"(held out {card['n_held_out_agree']} of {card['n_held_out']}; hollow: training)", fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    return fig
