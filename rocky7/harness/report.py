"""The HTML report of a batch: ``index.html`` plus one page per run under ``runs/``.

Self-contained: CSS inline, plots as inline SVG, each run's pictures (every PNG its run folder
holds: trajectory, stereo, science images) embedded as base64 data URIs; no script, no external
asset.  Pages are rendered with Jinja2 from ``rocky7/harness/templates/*.html.j2``; tables are
pandas ``to_html``.

    index.html      overview (success by terrain type, bars with Wilson whiskers), success rate
                    per mission x terrain (raw and over the runs whose plan is feasible), failures
                    ranked by category then source line (stats.failure_categories), metric distributions, the
                    spectrometer confusion table, every run with a link to its page
    runs/NAME.html  the run's summary, error log, images, events table

Spectrometer readings are read from each run folder: ``spectra.csv`` (columns
``true_material`` and ``predicted_material`` or, as the science handlers write it, ``best_match``) or else the ``spectra`` list (objects with those two
keys) in ``summary.json``'s ``extra``.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rocky7.errors import UserError
from rocky7.harness import results as R
from rocky7.harness import stats as S

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

MAX_EVENTS = 2000  # rows of a run's events table shown on its page
MAX_IMAGE_BYTES = 8 * 1024 * 1024  # a larger PNG is linked by name, not embedded
TEMPLATES = Path(__file__).with_name("templates")


def _env() -> Any:
    import jinja2

    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), autoescape=True,
                              undefined=jinja2.StrictUndefined, keep_trailing_newline=True)


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        if math.isnan(x):
            return ""
        return f"{x:.4g}"
    return str(x)


def _table(df: "pd.DataFrame", *, index: bool = False, classes: str = "data") -> str:
    if df is None or df.empty:
        return ""
    text = df.to_html(index=index, classes=classes, border=0, na_rep="", float_format=_fmt, escape=True)
    return _NUMBER_CELL.sub(r'<td class="num">\1</td>', text)  # numbers right-aligned, text left


_NUMBER_CELL = re.compile(r"<td>(-?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?)</td>")


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("rocky7")
    except Exception:  # noqa: BLE001 - not installed: the report still renders
        return ""


def run_page_name(run_dir: str) -> str:
    return Path(str(run_dir)).name + ".html"


def _run_path(batch_dir: Path | None, run_dir: Any) -> Path | None:
    if run_dir is None or (isinstance(run_dir, float) and math.isnan(run_dir)) or str(run_dir) in ("", "<NA>"):
        return None
    p = Path(str(run_dir))
    if not p.is_absolute() and batch_dir is not None:
        p = batch_dir / p
    return p


def load_readings(table: "pd.DataFrame", batch_dir: Path | None) -> "pd.DataFrame":
    """Every spectrometer reading of every run: mission, terrain, seed, true_material, predicted_material."""
    import pandas as pd

    parts = []
    for row in table.itertuples(index=False):
        p = _run_path(batch_dir, row.run_dir)
        if p is None or not p.is_dir():
            continue
        recs: list[dict[str, Any]] = []
        if (p / "spectra.csv").is_file():
            try:
                sp = pd.read_csv(p / "spectra.csv")
                if "predicted_material" not in sp.columns and "best_match" in sp.columns:
                    sp = sp.rename(columns={"best_match": "predicted_material"})  # rocky7/rover/science_ops.py
                if {"true_material", "predicted_material"} <= set(sp.columns):
                    recs = sp[["true_material", "predicted_material"]].to_dict("records")
            except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError):
                recs = []
        elif (p / "summary.json").is_file():
            try:
                extra = json.loads((p / "summary.json").read_text(encoding="utf-8")).get("extra") or {}
                recs = [{"true_material": r.get("true_material", r.get("true")),
                         "predicted_material": r.get("predicted_material", r.get("predicted"))}
                        for r in extra.get("spectra", []) if isinstance(r, dict)]
            except (ValueError, OSError, AttributeError):
                recs = []
        for r in recs:
            if r["true_material"] is None or r["predicted_material"] is None:
                continue
            parts.append({"mission": row.mission, "terrain": row.terrain, "seed": row.seed,
                          "true_material": str(r["true_material"]), "predicted_material": str(r["predicted_material"])})
    return pd.DataFrame(parts, columns=["mission", "terrain", "seed", "true_material", "predicted_material"])


def write_report(results: "pd.DataFrame | str | os.PathLike", out_dir: str | os.PathLike, *,
                 batch_dir: str | os.PathLike | None = None, source: str | os.PathLike | None = None) -> Path:
    """Write the report of a batch table (or of a results file / batch folder) into ``out_dir``;
    return the path of ``index.html``.  Run folders are found relative to ``batch_dir`` (default:
    the folder of the results file)."""
    import pandas as pd

    from rocky7.draw import report_plots as P

    if isinstance(results, pd.DataFrame):
        table = results
        src = Path(source) if source is not None else None
    else:
        src = R.resolve_results(results)
        table = R.read_results(src)
        if batch_dir is None:
            batch_dir = src.parent
    bdir = Path(batch_dir) if batch_dir is not None else None
    out = Path(out_dir)
    try:
        (out / "runs").mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"{out}: cannot create the report folder ({err.strerror or err})") from None
    env = _env()
    version = _version()

    # ---- overview
    terr = S.terrain_success(table)
    succ = S.success_table(table)
    fails = S.failure_categories(table)
    dist = S.metric_distributions(table)
    readings = load_readings(table, bdir)
    conf = S.confusion_table(readings)
    counts = table["status"].value_counts()
    cards = [("runs", len(table), ""), ("success", int(counts.get("success", 0)), "status-success"),
             ("failed", int(counts.get("failed", 0)), "status-failed"),
             ("error", int(counts.get("error", 0)), "status-error")]
    ok = table[table["status"] != "error"]
    metric_svgs, constant = [], []
    for metric, label in S.METRICS:
        if metric not in ok.columns or not ok[metric].notna().any():
            continue
        values = pd.to_numeric(ok[metric], errors="coerce").astype("float64").dropna()
        if values.nunique() == 1:  # a plot of one value says less than the value
            constant.append(f"{label}: {_fmt(float(values.iloc[0]))}")
        else:
            metric_svgs.append((label, P.metric_boxes(ok, metric, label)))

    succ_show = succ.copy()
    succ_show["mission"] = succ_show["mission"].map(S._stem)
    runs = table.copy()
    runs_view = pd.DataFrame({
        "run": [f'<a href="runs/{html.escape(run_page_name(d))}">{html.escape(Path(str(d)).name)}</a>'
                for d in runs["run_dir"].astype(str)],
        "mission": runs["mission"].astype(str), "terrain": runs["terrain"].astype(str),
        "seed": runs["seed"].astype(str), "perception": runs["perception"].astype(str),
        "status": [f'<span class="status-{html.escape(s)}">{html.escape(s)}</span>' for s in runs["status"].astype(str)],
        "reason": runs["failure_reason"].astype("object").where(runs["failure_reason"].notna(), "").map(
            lambda s: html.escape(str(s))),
        "category": S._text(runs, "failure_category").map(html.escape),
        "commands": [f"{d}/{t}" for d, t in zip(runs["commands_done"], runs["commands_total"])],
        "distance_m": runs["distance_m"].map(_fmt), "energy_Wh": runs["energy_Wh"].map(_fmt),
        "sim_time_s": runs["sim_time_s"].map(_fmt), "wall_time_s": runs["wall_time_s"].map(_fmt),
    })
    runs_html = runs_view.to_html(index=False, classes="data", border=0, escape=False)

    index_html = env.get_template("index.html.j2").render(
        name=bdir.name if bdir else out.name, source=str(src) if src else "(table)", n_runs=len(table),
        missions=sorted(table["mission"].astype(str).unique()), terrains=sorted(table["terrain"].astype(str).unique()),
        perceptions=sorted(table["perception"].astype(str).unique()), cards=cards,
        terrain_svg=P.success_bars(terr) if len(terr) else "",
        success_html=_table(succ_show), failures_html=_table(fails), metrics_html=_table(dist),
        metric_svgs=metric_svgs, constant_metrics=constant, confusion_html=_table(conf, index=True) if not conf.empty else "",
        n_readings=len(readings), runs_html=runs_html, version=version)
    index = out / "index.html"
    index.write_text(index_html, encoding="utf-8")

    # ---- one page per run
    tmpl = env.get_template("run.html.j2")
    for row in table.to_dict("records"):
        write_run_page(tmpl, row, _run_path(bdir, row.get("run_dir")), out / "runs", version)
    return index


def write_run_page(tmpl: Any, row: dict[str, Any], run_path: Path | None, out: Path, version: str) -> Path:
    import pandas as pd

    name = Path(str(row.get("run_dir") or f"{row['mission']}-{row['terrain']}-seed{row['seed']}")).name
    summary = pd.DataFrame({"field": list(row.keys()), "value": [_fmt(v) if not _na(v) else "" for v in row.values()]})
    images: list[tuple[str, str]] = []
    error_log = ""
    events_html, events_note, folder_note = "", "", ""
    if run_path is not None and run_path.is_dir():
        pngs = sorted(run_path.rglob("*.png"), key=lambda p: (p.name != "trajectory.png", str(p)))
        for p in pngs:
            rel = p.relative_to(run_path).as_posix()
            size = p.stat().st_size
            if size > MAX_IMAGE_BYTES:
                continue
            images.append((rel, "data:image/png;base64," + base64.b64encode(p.read_bytes()).decode("ascii")))
        if (run_path / "error.log").is_file():
            error_log = (run_path / "error.log").read_text(encoding="utf-8", errors="replace")[-20000:]
        events_html, events_note = _events(run_path / "events.jsonl")
    else:
        folder_note = f"run folder not found: {run_path}" if run_path is not None else "no run folder recorded"
    page = tmpl.render(name=name, mission=row["mission"], terrain=row["terrain"], seed=row["seed"],
                       perception=row["perception"], status=row["status"],
                       reason="" if _na(row.get("failure_reason")) else row["failure_reason"],
                       category="" if _na(row.get("failure_category")) else row["failure_category"],
                       plan_issues="" if _na(row.get("plan_issues")) else row["plan_issues"],
                       source_line=" ".join(str(row[k]) for k in ("failed_op", "failed_source")
                                            if not _na(row.get(k))),
                       summary_html=_table(summary), error_log=error_log, images=images,
                       events_html=events_html, events_note=events_note, folder_note=folder_note, version=version)
    path = out / run_page_name(name)
    path.write_text(page, encoding="utf-8")
    return path


def _na(v: Any) -> bool:
    import pandas as pd

    return v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v))


def _events(path: Path) -> tuple[str, str]:
    import pandas as pd

    if not path.is_file():
        return "", ""
    recs = []
    total = 0
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if not line.strip():
                continue
            total += 1
            if len(recs) >= MAX_EVENTS:
                continue
            try:
                obj = json.loads(line)
            except ValueError:
                obj = {"event": "(unreadable line)", "text": line.strip()[:200]}
            if not isinstance(obj, dict):
                obj = {"value": obj}
            recs.append({k: (json.dumps(v) if isinstance(v, (dict, list)) else v) for k, v in obj.items()})
    if not recs:
        return "", ""
    note = f"first {MAX_EVENTS} of {total} events" if total > MAX_EVENTS else ""
    return _table(pd.DataFrame(recs)), note
