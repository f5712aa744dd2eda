"""Two batches side by side (stereo against oracle perception, or two versions of the code).

Runs are matched by mission (its file name, so two checkouts of the code compare) and terrain.

The rule that marks a difference (written into the report too):

* success rate: the two 95 % Wilson score intervals do not overlap
  (``ci_high_a < ci_low_b`` or ``ci_high_b < ci_low_a``);
* a metric: the two 95 % Student-t intervals of the mean do not overlap (runs with status
  ``error`` left out).

Non-overlap of two 95 % intervals is a conservative test: it marks only differences that a
two-sample test would find at roughly the 0.5 % level, so an unmarked difference is not proof
of equality.

Failures are ranked by category, then by source line (the file's name, so two checkouts
compare), with the free-text reasons of both sides as examples (:func:`compare_failures`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rocky7.errors import UserError
from rocky7.harness import results as R
from rocky7.harness import stats as S
from rocky7.harness.summary import STATUS_ERROR, STATUS_FAILED, STATUS_SUCCESS

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

RULE = ("A difference is marked (*) when the two 95 % intervals do not overlap: Wilson score intervals for "
        "success rates (success / (success + failed); runs with status error left out), Student-t intervals "
        "of the mean for metrics. Non-overlap is conservative (about the 0.5 % level of a two-sample test): "
        "an unmarked difference may still be real.")

KEY = ["mission", "terrain"]


def _keyed(df: "pd.DataFrame") -> "pd.DataFrame":
    d = df.copy()
    d["mission"] = d["mission"].astype(str).map(S._stem)
    d["terrain"] = d["terrain"].astype(str)
    return d


def _overlap_free(lo_a: float, hi_a: float, lo_b: float, hi_b: float) -> bool:
    if any(math.isnan(v) for v in (lo_a, hi_a, lo_b, hi_b)):
        return False
    return hi_a < lo_b or hi_b < lo_a


def compare_success(a: "pd.DataFrame", b: "pd.DataFrame") -> "pd.DataFrame":
    """Per mission x terrain in either batch: n, rate and Wilson interval of each side, and ``significant``."""
    import pandas as pd

    a, b = _keyed(a), _keyed(b)
    keys = sorted(set(map(tuple, a[KEY].values.tolist())) | set(map(tuple, b[KEY].values.tolist())))
    rows = []
    for m, t in keys:
        row: dict[str, Any] = {"mission": m, "terrain": t}
        for side, df in (("a", a), ("b", b)):
            g = df[(df["mission"] == m) & (df["terrain"] == t)]
            s = int((g["status"] == STATUS_SUCCESS).sum())
            f = int((g["status"] == STATUS_FAILED).sum())
            lo, hi = S.wilson_interval(s, s + f)
            row.update({f"n_{side}": s + f, f"error_{side}": int((g["status"] == STATUS_ERROR).sum()),
                        f"rate_{side}": s / (s + f) if s + f else math.nan, f"ci_low_{side}": lo, f"ci_high_{side}": hi})
        row["difference"] = row["rate_b"] - row["rate_a"]
        row["significant"] = _overlap_free(row["ci_low_a"], row["ci_high_a"], row["ci_low_b"], row["ci_high_b"])
        rows.append(row)
    return pd.DataFrame(rows)


def compare_metrics(a: "pd.DataFrame", b: "pd.DataFrame") -> "pd.DataFrame":
    """Per mission x terrain x metric: mean and t interval of each side, and ``significant``."""
    import pandas as pd

    a, b = _keyed(a), _keyed(b)
    a, b = a[a["status"] != STATUS_ERROR], b[b["status"] != STATUS_ERROR]
    keys = sorted(set(map(tuple, a[KEY].values.tolist())) | set(map(tuple, b[KEY].values.tolist())))
    rows = []
    for m, t in keys:
        ga = a[(a["mission"] == m) & (a["terrain"] == t)]
        gb = b[(b["mission"] == m) & (b["terrain"] == t)]
        for metric, _label in S.METRICS:
            if metric not in ga.columns or metric not in gb.columns:
                continue
            ma, loa, hia, na = S.mean_interval(pd.to_numeric(ga[metric], errors="coerce"))
            mb, lob, hib, nb = S.mean_interval(pd.to_numeric(gb[metric], errors="coerce"))
            if na == 0 and nb == 0:
                continue
            rows.append({"mission": m, "terrain": t, "metric": metric, "n_a": na, "mean_a": ma, "ci_low_a": loa,
                         "ci_high_a": hia, "n_b": nb, "mean_b": mb, "ci_low_b": lob, "ci_high_b": hib,
                         "difference": mb - ma, "significant": _overlap_free(loa, hia, lob, hib)})
    return pd.DataFrame(rows)


def _failure_keyed(df: "pd.DataFrame") -> "pd.DataFrame":
    d = df.copy()
    if "failed_source" in d.columns:  # "missions/dig.r7:17:1" -> "dig.r7:17:1"
        d["failed_source"] = S._text(d, "failed_source").map(lambda v: v.replace("\\", "/").rsplit("/", 1)[-1])
    return d


def compare_failures(a: "pd.DataFrame", b: "pd.DataFrame") -> "pd.DataFrame":
    """Per failure category and source line in either batch: runs and share of each side, the reasons of
    both as examples; ranked by category (most runs of both sides first), then by source line."""
    import pandas as pd

    fa, fb = S.failure_categories(_failure_keyed(a)), S.failure_categories(_failure_keyed(b))
    cols = ["failure_category", "failed_source", "failed_op", "runs_a", "share_a", "runs_b", "share_b",
            "difference", "reasons"]
    if fa.empty and fb.empty:
        return pd.DataFrame(columns=cols)
    key = ["failure_category", "failed_source"]
    m = pd.merge(fa, fb, on=key, how="outer", suffixes=("_a", "_b"))
    for side in ("a", "b"):
        m[f"runs_{side}"] = m[f"runs_{side}"].fillna(0).astype(int)
        m[f"share_{side}"] = m[f"share_{side}"].astype("float64").fillna(0.0)
    m["failed_op"] = [x if isinstance(x, str) and x else (y if isinstance(y, str) else "")
                      for x, y in zip(m["failed_op_a"], m["failed_op_b"])]
    m["difference"] = m["share_b"] - m["share_a"]
    m["reasons"] = [" || ".join(f"{side}: {r}" for side, r in (("A", ra), ("B", rb)) if isinstance(r, str) and r)
                    for ra, rb in zip(m["reasons_a"], m["reasons_b"])]
    total = m.groupby("failure_category")[["runs_a", "runs_b"]].transform("sum").sum(axis=1)
    m["_cat"] = total
    m["_runs"] = m["runs_a"] + m["runs_b"]
    m = m.sort_values(["_cat", "failure_category", "_runs", "failed_source"], ascending=[False, True, False, True],
                      kind="mergesort")
    return m[cols].reset_index(drop=True)


def write_compare(a_path: str | os.PathLike, b_path: str | os.PathLike, out_dir: str | os.PathLike, *,
                  label_a: str | None = None, label_b: str | None = None) -> tuple[Path, "pd.DataFrame", "pd.DataFrame"]:
    """Read two batches, write ``out_dir/compare.html``; return its path and the two comparison tables."""
    from rocky7.draw import report_plots as P
    from rocky7.harness.report import _env, _table, _version

    pa, pb = R.resolve_results(a_path), R.resolve_results(b_path)
    a, b = R.read_results(pa), R.read_results(pb)
    la = label_a or _label(pa, a)
    lb = label_b or _label(pb, b)
    succ = compare_success(a, b)
    mets = compare_metrics(a, b)
    fails = compare_failures(a, b)
    out = Path(out_dir)
    from rocky7.cli_args import check_output_folder

    check_output_folder(out, "-o")
    page = _env().get_template("compare.html.j2").render(
        label_a=la, label_b=lb, source_a=str(pa), source_b=str(pb), rule=RULE,
        bars_svg=P.compare_bars(succ, f"A: {la}", f"B: {lb}") if len(succ) else "",
        success_html=_marked(succ, _table), metrics_html=_marked(mets, _table),
        failures_html=_table(fails) if not fails.empty else "", version=_version())
    path = out / "compare.html"
    tmp = out / ".compare.html.tmp"
    try:  # written beside, then renamed: a failure leaves the previous page whole
        out.mkdir(parents=True, exist_ok=True)
        tmp.write_text(page, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as err:
        raise UserError(f"{out}: cannot write compare.html ({err.strerror or err})") from None
    return path, succ, mets


def _marked(df: "pd.DataFrame", table: Any) -> str:
    if df.empty:
        return "<p>Nothing to compare.</p>"
    d = df.copy()
    sig = [bool(s) for s in d["significant"]]
    d["significant"] = ["*" if s else "" for s in sig]
    return table(d, cell_classes={"significant": ["sig" if s else "" for s in sig]})


def _label(path: Path, df: "pd.DataFrame") -> str:
    name = path.parent.name if path.name in (R.CSV_NAME, R.JSONL_NAME) else path.stem
    perc = ",".join(sorted(df["perception"].astype(str).unique()))
    return f"{name} ({perc})"


def format_compare(succ: "pd.DataFrame", label_a: str = "A", label_b: str = "B") -> str:
    """The success comparison as aligned text for the terminal."""
    lines = [f"{'mission':<20} {'terrain':<14} {label_a[:22]:>22} {label_b[:22]:>22}  diff"]
    for r in succ.itertuples(index=False):
        def cell(side: str) -> str:
            rate, lo, hi, n = (getattr(r, f"rate_{side}"), getattr(r, f"ci_low_{side}"),
                               getattr(r, f"ci_high_{side}"), getattr(r, f"n_{side}"))
            if not n:
                return "-"
            return f"{rate:.2f} [{lo:.2f},{hi:.2f}] n={n}"
        diff = "" if math.isnan(r.difference) else f"{r.difference:+.2f}"
        lines.append(f"{r.mission:<20} {r.terrain:<14} {cell('a'):>22} {cell('b'):>22}  {diff}{' *' if r.significant else ''}")
    return "\n".join(lines) + "\n"
