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


# the paper's two timed pairs (Fig. merge c; claims cohesion-time-m21-1.30, the training claim, and -1.37)
PAPER_CONTACTS = ((1.30, 25.0), (1.37, 12.0))


def cohesion_prediction_figure(rows: list):
    """Predicted time to contact of two cars against the mass ratio m21
    (rows of ``rubbersheet predict``'s cohesion times: the median and the
    range of the noisy trials that touched), with the paper's two pairs."""
    fig, ax = plt.subplots(figsize=(6, 3.8), constrained_layout=True)
    touched = [r for r in rows if r["value"] is not None]
    m21 = np.array([r["m21"] for r in touched])
    median = np.array([r["value"] for r in touched])
    spread = np.array([[r["value"] - r["low"], r["high"] - r["value"]] for r in touched]).T.reshape(2, -1)
    ax.errorbar(m21, median, yerr=spread, fmt="o-", capsize=3, color="tab:blue",
                label="model, calibrated: median and range of the trials that touch")
    for r in rows:
        ax.annotate(f"{r['touched']}/{r['trials']}", (r["m21"], r["value"] if r["value"] is not None else 0.0),
                    textcoords="offset points", xytext=(6, 4), fontsize=7)
    ax.plot(*zip(*PAPER_CONTACTS), "k*", ms=9, label="the paper (one pair each; 1.30 trained on)")
    ax.set(xlabel="mass ratio m21 (leader / trailing car)", ylabel="time to contact (s)",
           title="two cars on the flat sheet: time to contact")
    ax.set_ylim(bottom=0)
    ax.margins(x=0.08)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig
