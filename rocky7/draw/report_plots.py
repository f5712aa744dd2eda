"""Plots of the batch report, returned as inline SVG text (no files, no external assets).

Drawing only (matplotlib, Agg backend).  ``svg.hashsalt`` is fixed and the SVG metadata date
left out, so the same table draws the same bytes.
"""

from __future__ import annotations

import io
import math
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    from matplotlib.figure import Figure

_RC = {"svg.hashsalt": "rocky7-report", "svg.fonttype": "none", "font.size": 9}
_OK = "#2e7d32"
_A, _B = "#1f77b4", "#ff7f0e"


def _svg(fig: "Figure") -> str:
    buf = io.StringIO()
    with plt.rc_context(_RC):
        fig.savefig(buf, format="svg", bbox_inches="tight", metadata={"Creator": None, "Date": None, "Format": None, "Type": None})
    plt.close(fig)
    text = buf.getvalue()
    return text[text.index("<svg"):]  # drop the XML prologue and DOCTYPE: the SVG goes inline in HTML


def success_bars(table: "pd.DataFrame", group: str = "terrain", title: str = "success rate by terrain type") -> str:
    """Bars of ``success_rate`` per ``group`` value with their Wilson 95 % intervals as whiskers.

    table: columns ``group``, success_rate, ci_low, ci_high, success, failed, error.
    """
    with plt.rc_context(_RC):
        n = len(table)
        fig, ax = plt.subplots(figsize=(max(3.0, 0.9 * n + 1.5), 2.8))
        x = range(n)
        rate = [0.0 if math.isnan(v) else v for v in table["success_rate"]]
        lo = [r - (0.0 if math.isnan(v) else v) for r, v in zip(rate, table["ci_low"])]
        hi = [(0.0 if math.isnan(v) else v) - r for r, v in zip(rate, table["ci_high"])]
        ax.bar(x, rate, color=_OK, width=0.6)
        ax.errorbar(x, rate, yerr=[lo, hi], fmt="none", ecolor="black", capsize=4, lw=1)
        for i, (s, f, e) in enumerate(zip(table["success"], table["failed"], table["error"])):
            ax.text(i, 1.04, f"{s}/{s + f}" + (f" (+{e} err)" if e else ""), ha="center", va="bottom", fontsize=8)
        ax.set_xticks(list(x), [str(v) for v in table[group]])
        ax.set_ylim(0, 1.18)
        ax.set_yticks([0, 0.25, 0.5, 0.75, 1.0])
        ax.set_ylabel("success rate")
        ax.set_title(title + " (whiskers: Wilson 95 %)")
        ax.spines[["top", "right"]].set_visible(False)
    return _svg(fig)


def metric_boxes(df: "pd.DataFrame", metric: str, label: str) -> str:
    """Box plot (with the runs as dots) of one metric per mission x terrain."""
    import numpy as np

    with plt.rc_context(_RC):
        groups, labels = [], []
        for (m, t), g in df.groupby(["mission", "terrain"], sort=True):
            v = g[metric].astype("float64").dropna().to_numpy()
            groups.append(v)
            labels.append(f"{_stem(m)}\n{t}")
        fig, ax = plt.subplots(figsize=(max(3.2, 0.8 * len(groups) + 1.5), 2.6))
        nonempty = [v if len(v) else np.array([np.nan]) for v in groups]
        ax.boxplot(nonempty, widths=0.5, showfliers=False)
        for i, v in enumerate(groups):
            if len(v):
                jitter = (np.arange(len(v)) % 7 - 3) * 0.03
                ax.plot(np.full(len(v), i + 1.0) + jitter, v, "o", ms=2.5, alpha=0.6, color=_A)
        ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=7)
        ax.set_title(label)
        ax.spines[["top", "right"]].set_visible(False)
    return _svg(fig)


def compare_bars(table: "pd.DataFrame", label_a: str, label_b: str) -> str:
    """Success rates of two batches side by side per mission x terrain, Wilson whiskers; '*' marks a
    difference whose intervals do not overlap."""
    with plt.rc_context(_RC):
        n = len(table)
        fig, ax = plt.subplots(figsize=(max(3.5, 1.1 * n + 1.5), 3.0))
        w = 0.38
        for j, (side, color, lab) in enumerate((("a", _A, label_a), ("b", _B, label_b))):
            r = [0.0 if math.isnan(v) else v for v in table[f"rate_{side}"]]
            lo = [ri - (ri if math.isnan(v) else v) for ri, v in zip(r, table[f"ci_low_{side}"])]
            hi = [(ri if math.isnan(v) else v) - ri for ri, v in zip(r, table[f"ci_high_{side}"])]
            xs = [i + (j - 0.5) * w for i in range(n)]
            ax.bar(xs, r, width=w, color=color, label=lab)
            ax.errorbar(xs, r, yerr=[lo, hi], fmt="none", ecolor="black", capsize=3, lw=1)
        for i, sig in enumerate(table["significant"]):
            if sig:
                ax.text(i, 1.05, "*", ha="center", fontsize=14)
        ax.set_xticks(range(n), [f"{_stem(m)}\n{t}" for m, t in zip(table["mission"], table["terrain"])], fontsize=7)
        ax.set_ylim(0, 1.2)
        ax.set_ylabel("success rate")
        ax.legend(fontsize=7, loc="upper right", ncols=2, frameon=False, bbox_to_anchor=(1, 1.22))
        ax.spines[["top", "right"]].set_visible(False)
    return _svg(fig)


def _stem(mission: str) -> str:
    name = str(mission).replace("\\", "/").rsplit("/", 1)[-1]
    return name[:-3] if name.endswith(".r7") else name
