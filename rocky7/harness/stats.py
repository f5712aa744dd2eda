"""Summaries of a batch table: success rates with Wilson intervals, metric distributions,
failures ranked by category, the spectrometer confusion table.

Success rate
    ``successes / (successes + failures)`` per mission x terrain x perception.  Runs with status
    ``error`` (the simulation crashed or ran over its wall-time limit: a defect of the software,
    not an outcome of the mission) are counted in their own column and left out of the rate.

95 % interval
    The Wilson score interval (Wilson 1927; Brown, Cai & DasGupta 2001, eq. 4)::

        centre = (p + z^2 / 2n) / (1 + z^2 / n)
        half   = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / 4n^2)

    with p = k / n and z = 1.959964 (the 97.5 % normal quantile).  Unlike the normal
    approximation it stays inside [0, 1] and is sensible at 0/n and n/n.

Feasible runs
    ``feasible_rate`` is the same rate over the runs whose plan the harness judged feasible on
    their terrain and seed (``plan_feasible`` not false; a batch written before the column existed
    counts every run as feasible), with its own Wilson interval.

Failures by category
    :func:`failure_categories` groups the runs that did not succeed by ``failure_category`` (a
    :mod:`rocky7.failures` code; "uncategorised" when a run has none), then by the source line of
    the command that ended them; the free-text reasons are examples (most frequent first), so
    reasons that differ only by a rock's number stay in one row.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from rocky7.harness.summary import STATUS_ERROR, STATUS_FAILED, STATUS_SUCCESS

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

Z95 = 1.959963984540054  # 97.5 % quantile of the standard normal: two-sided 95 %

GROUP = ["mission", "terrain", "perception"]

METRICS: tuple[tuple[str, str], ...] = (  # column, what it is (for tables and plot titles)
    ("sim_time_s", "simulated time [s]"),
    ("distance_m", "distance driven [m]"),
    ("path_efficiency", "path efficiency (straight line / driven)"),
    ("collisions", "collisions"),
    ("max_tilt_rad", "maximum tilt [rad]"),
    ("final_localization_error_m", "final localization error [m]"),
    ("max_localization_error_m", "maximum localization error [m]"),
    ("energy_Wh", "energy used [Wh]"),
    ("stereo_frames", "stereo frames processed"),
    ("spectrometer_readings", "spectrometer readings"),
    ("spectrometer_matched", "readings matching the true material"),
    ("commands_done", "commands done"),
    ("digs_ok", "digs that succeeded"),
    ("digs_failed", "digs that failed"),
    ("seismometer_cover_m", "soil above the seismometer [m]"),
    ("wall_time_s", "wall time [s]"),
)


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion k/n; (nan, nan) when n == 0."""
    if n < 0 or k < 0 or k > n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    lo = 0.0 if k == 0 else max(0.0, centre - half)  # exact ends: rounding would leave 1 - 1e-16
    hi = 1.0 if k == n else min(1.0, centre + half)
    return (lo, hi)


FEASIBLE_COLUMNS = ["feasible", "feasible_rate", "feasible_ci_low", "feasible_ci_high"]


def _feasible_mask(g: "pd.DataFrame") -> "pd.Series":
    """Runs whose plan was not judged infeasible (module docstring)."""
    if "plan_feasible" not in g.columns:
        return g["status"].notna()
    return g["plan_feasible"].astype("object").map(_not_infeasible).astype(bool)


def _not_infeasible(v: object) -> bool:
    if isinstance(v, str):
        return v.strip().lower() not in ("false", "0")
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return True
    try:
        return bool(v)
    except TypeError:  # pandas' NA: not judged
        return True


def _rates(g: "pd.DataFrame") -> dict[str, float | int]:
    """success, failed, error, the success rate and its interval, over all runs and over feasible runs."""
    s = int((g["status"] == STATUS_SUCCESS).sum())
    f = int((g["status"] == STATUS_FAILED).sum())
    e = int((g["status"] == STATUS_ERROR).sum())
    lo, hi = wilson_interval(s, s + f)
    fg = g[_feasible_mask(g)]
    fs = int((fg["status"] == STATUS_SUCCESS).sum())
    ff = int((fg["status"] == STATUS_FAILED).sum())
    flo, fhi = wilson_interval(fs, fs + ff)
    return {"runs": len(g), "success": s, "failed": f, "error": e,
            "success_rate": s / (s + f) if s + f else math.nan, "ci_low": lo, "ci_high": hi,
            "feasible": fs + ff, "feasible_rate": fs / (fs + ff) if fs + ff else math.nan,
            "feasible_ci_low": flo, "feasible_ci_high": fhi}


def overall_rates(df: "pd.DataFrame") -> dict[str, float | int]:
    """The success counts and rates of the whole table, raw and over the feasible runs (``success_table``'s
    columns for one group of every run)."""
    return _rates(df)


def category_counts(df: "pd.DataFrame") -> list[tuple[str, int]]:
    """(failure category, runs) of the runs that did not succeed, most frequent first (ties by name)."""
    f = failure_categories(df)
    return [(str(c), int(n)) for c, n in dict(zip(f["failure_category"], f["category_runs"])).items()]


def success_table(df: "pd.DataFrame") -> "pd.DataFrame":
    """Per mission x terrain x perception: runs, success, failed, error, success_rate, ci_low, ci_high,
    and the same rate over the feasible runs (feasible = their count without errors, feasible_rate, ...)."""
    import pandas as pd

    rows = [{**dict(zip(GROUP, key)), **_rates(g)} for key, g in df.groupby(GROUP, sort=True, dropna=False)]
    cols = GROUP + ["runs", "success", "failed", "error", "success_rate", "ci_low", "ci_high"] + FEASIBLE_COLUMNS
    return pd.DataFrame(rows, columns=cols)


def terrain_success(df: "pd.DataFrame") -> "pd.DataFrame":
    """Success per terrain type over every mission (the report's first chart), with Wilson intervals."""
    import pandas as pd

    rows = [{"terrain": terrain, **_rates(g)} for terrain, g in df.groupby("terrain", sort=True)]
    return pd.DataFrame(rows, columns=["terrain", "runs", "success", "failed", "error", "success_rate",
                                       "ci_low", "ci_high"] + FEASIBLE_COLUMNS)


def metric_distributions(df: "pd.DataFrame") -> "pd.DataFrame":
    """Long table: metric x mission x terrain x perception -> n, mean, std, min, median, max (runs that
    ended with status error are left out: their metrics describe a crash, not the mission)."""
    import pandas as pd

    ok = df[df["status"] != STATUS_ERROR]
    rows = []
    for metric, _label in METRICS:
        if metric not in ok.columns:
            continue
        for key, g in ok.groupby(GROUP, sort=True, dropna=False):
            v = pd.to_numeric(g[metric], errors="coerce").astype("float64").dropna()
            rows.append({"metric": metric, **dict(zip(GROUP, key)), "n": len(v),
                         "mean": v.mean() if len(v) else math.nan,
                         "std": v.std(ddof=1) if len(v) > 1 else math.nan,
                         "min": v.min() if len(v) else math.nan,
                         "median": v.median() if len(v) else math.nan,
                         "max": v.max() if len(v) else math.nan})
    return pd.DataFrame(rows, columns=["metric", *GROUP, "n", "mean", "std", "min", "median", "max"])


def failure_reasons(df: "pd.DataFrame") -> "pd.DataFrame":
    """Failed and errored runs grouped by (status, reason, command, source line), most frequent first."""
    import pandas as pd

    bad = df[df["status"] != STATUS_SUCCESS].copy()
    cols = ["status", "failure_reason", "failed_op", "failed_source", "runs", "share", "examples"]
    if bad.empty:
        return pd.DataFrame(columns=cols)
    for c in ("failure_reason", "failed_op", "failed_source"):
        bad[c] = bad[c].astype("object").where(bad[c].notna(), "")
    rows = []
    for key, g in bad.groupby(["status", "failure_reason", "failed_op", "failed_source"], sort=True):
        ex = [f"{_stem(m)} {t} seed {s}" for m, t, s in zip(g["mission"], g["terrain"], g["seed"])][:3]
        rows.append({**dict(zip(cols[:4], key)), "runs": len(g), "share": len(g) / len(df),
                     "examples": "; ".join(ex) + (" ..." if len(g) > 3 else "")})
    out = pd.DataFrame(rows, columns=cols)
    return out.sort_values(["runs", "status", "failure_reason"], ascending=[False, True, True],
                           kind="mergesort").reset_index(drop=True)


UNCATEGORISED = "uncategorised"
MAX_EXAMPLES = 3  # free-text reasons and runs shown per row
MAX_REASON_CHARS = 160


def _examples(values: "pd.Series") -> str:
    """The distinct values, most frequent first (ties by text), with their counts when more than one."""
    counts = values.value_counts(sort=False)
    order = sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))
    parts = [(v if len(v) <= MAX_REASON_CHARS else v[:MAX_REASON_CHARS - 1] + "…") + (f" (x{n})" if n > 1 else "")
             for v, n in order[:MAX_EXAMPLES]]
    return " | ".join(parts) + (f" | … {len(order) - MAX_EXAMPLES} more" if len(order) > MAX_EXAMPLES else "")


def _text(df: "pd.DataFrame", col: str, default: str = "") -> "pd.Series":
    import pandas as pd

    if col not in df.columns:
        return pd.Series([default] * len(df), index=df.index, dtype="object")
    return df[col].astype("object").map(lambda v: default if v is None or v is pd.NA or
                                        (isinstance(v, float) and math.isnan(v)) or v == "" else str(v))


def failure_categories(df: "pd.DataFrame") -> "pd.DataFrame":
    """The runs that did not succeed, by failure category, then by the source line of the command that
    ended them (module docstring): failure_category, category_runs (all rows of the category),
    failed_source, failed_op, runs, share (of all runs), reasons (examples), examples (runs)."""
    import pandas as pd

    cols = ["failure_category", "category_runs", "failed_source", "failed_op", "runs", "share", "reasons",
            "examples"]
    bad = df[df["status"] != STATUS_SUCCESS]
    if bad.empty:
        return pd.DataFrame(columns=cols)
    b = pd.DataFrame({"failure_category": _text(bad, "failure_category", UNCATEGORISED),
                      "failed_source": _text(bad, "failed_source"), "failed_op": _text(bad, "failed_op"),
                      "failure_reason": _text(bad, "failure_reason", "(no reason)"),
                      "run": [f"{_stem(m)} {t} seed {s}" for m, t, s in zip(bad["mission"], bad["terrain"], bad["seed"])]})
    per_cat = b["failure_category"].value_counts()
    rows = []
    for (cat, src), g in b.groupby(["failure_category", "failed_source"], sort=True):
        runs = list(g["run"])
        rows.append({"failure_category": cat, "category_runs": int(per_cat[cat]), "failed_source": src,
                     "failed_op": ", ".join(sorted(set(g["failed_op"]) - {""})), "runs": len(g),
                     "share": len(g) / len(df), "reasons": _examples(g["failure_reason"]),
                     "examples": "; ".join(runs[:MAX_EXAMPLES]) + (" ..." if len(runs) > MAX_EXAMPLES else "")})
    out = pd.DataFrame(rows, columns=cols)
    return out.sort_values(["category_runs", "failure_category", "runs", "failed_source"],
                           ascending=[False, True, False, True], kind="mergesort").reset_index(drop=True)


def confusion_table(readings: "pd.DataFrame") -> "pd.DataFrame":
    """Counts of spectrometer readings: true material (rows) x best library match (columns)."""
    import pandas as pd

    if readings is None or readings.empty:
        return pd.DataFrame()
    t = pd.crosstab(readings["true_material"], readings["predicted_material"], dropna=False)
    t.index.name = "true \\ predicted"
    t.columns.name = None
    return t


def mean_interval(values: "pd.Series", z: float = Z95) -> tuple[float, float, float, int]:
    """Mean of a metric and its 95 % interval (Student t, n - 1 degrees of freedom): (mean, lo, hi, n)."""
    from scipy import stats as st

    v = values.dropna().astype("float64")
    n = len(v)
    if n == 0:
        return (math.nan, math.nan, math.nan, 0)
    m = float(v.mean())
    if n == 1:
        return (m, math.nan, math.nan, 1)
    half = float(st.t.ppf(0.975, n - 1)) * float(v.std(ddof=1)) / math.sqrt(n)
    return (m, m - half, m + half, n)


def _stem(mission: str) -> str:
    name = str(mission).replace("\\", "/").rsplit("/", 1)[-1]
    return name[:-3] if name.endswith(".r7") else name


def format_summary(table: "pd.DataFrame", digits: int = 4) -> str:
    """A summary table as CSV text with floats rounded (golden files, terminal output)."""
    t = table.copy()
    for c in t.columns:
        if t[c].dtype.kind == "f":
            t[c] = t[c].map(lambda x: "" if math.isnan(x) else f"{x:.{digits}f}")
    return t.to_csv(index=False, lineterminator="\n")
