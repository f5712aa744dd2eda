"""The HTML report of a batch: ``index.html`` plus one page per run under ``runs/``.

Self-contained: CSS inline, plots as inline SVG, each run's pictures (every PNG its run folder
holds: trajectory, stereo, science images) embedded as base64 data URIs; no script, no external
asset.  Pages are rendered with Jinja2 from ``rocky7/harness/templates/*.html.j2`` with autoescape,
and every table goes through :func:`_table`: each value written into a page is escaped, never
markup (issue 14).  A row's run folder must lie inside the batch folder
(:func:`run_folders`), and its page shows only that folder's own regular files, under caps.  The report
is written into a temporary folder and moved into place, so a failure leaves the previous one whole.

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
import concurrent.futures
import dataclasses
import functools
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
    from markupsafe import Markup

MAX_EVENTS = 2000  # rows of a run's events table shown on its page
MAX_IMAGE_BYTES = 8 * 1024 * 1024  # a larger PNG is linked by name, not embedded
TEMPLATES = Path(__file__).with_name("templates")


@functools.lru_cache(maxsize=1)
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


def _table(df: "pd.DataFrame", *, index: bool = False, classes: str = "data",
           links: dict[str, list[str]] | None = None, cell_classes: dict[str, list[str]] | None = None) -> "Markup":
    """Every table of every page, through one path: the cells are text, each escaped here with
    ``markupsafe.escape`` (the escaping of Jinja2's autoescape), never markup; numbers right-aligned.
    ``links``: column -> the href of each row's cell (relative page names); ``cell_classes``: column ->
    the CSS class of each row's cell.

    The HTML is built as text, column by column, rather than through a Jinja2 macro: a run page's
    events table has up to 20,000 cells, and the macro's attribute lookups made the tables most of a
    report's own time (4.6 s of a 60-run report's; now about a tenth).  The bytes are the macro's
    (tests/test_report_table.py renders the same tables with it)."""
    from markupsafe import Markup, escape

    if df is None or df.empty:
        return Markup("")
    links, cell_classes = links or {}, cell_classes or {}
    header = ([str(df.index.name or df.columns.name or "")] if index else []) + [str(c) for c in df.columns]
    number = _NUMBER.fullmatch
    columns: list[list[str]] = []
    if index:
        columns.append([f"<th>{escape(_fmt(label))}</th>" for label in df.index])
    for j, col in enumerate(df.columns):
        texts = [_cell_text(v) for v in df.iloc[:, j].tolist()]
        classes_of = cell_classes.get(col)
        hrefs = links.get(col)
        cells = []
        for n, text in enumerate(texts):
            cls = classes_of[n] if classes_of is not None else ("num" if number(text) else "")
            body = escape(text) if hrefs is None or not hrefs[n] else f'<a href="{escape(hrefs[n])}">{escape(text)}</a>'
            cells.append(f'<td class="{escape(cls)}">{body}</td>' if cls else f"<td>{body}</td>")
        columns.append(cells)
    head = "".join(f"<th>{escape(h)}</th>" for h in header)
    body = "".join(f"<tr>{''.join(row)}</tr>\n" for row in zip(*columns))
    return Markup(f'<table class="{escape(classes)}">\n<thead><tr>{head}</tr></thead>\n<tbody>\n{body}</tbody>\n</table>')


def _cell_text(v: Any) -> str:
    """A table cell's text: empty for a missing value (None, NA, NaN), else :func:`_fmt`."""
    return "" if _na(v) else _fmt(v)


_NUMBER = re.compile(r"-?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?")


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("rocky7")
    except Exception:  # noqa: BLE001 - not installed: the report still renders
        return ""


# ------------------------------------------------------------------------------- run folders and pages
# A run page shows only files of its own run folder, which must lie inside the batch folder (issue 14):
# regular files only (no symlink, device or FIFO is followed), read under caps.
MAX_IMAGES = 200  # PNGs embedded in one run page
MAX_PAGE_IMAGE_BYTES = 64 * 1024 * 1024  # their total
MAX_WALK = 5000  # entries of a run folder looked at for pictures
MAX_SIDE_FILE_BYTES = 32 * 1024 * 1024  # events.jsonl read up to this; spectra.csv, summary.json skipped beyond it
MAX_LOG_CHARS = 20000  # the tail of error.log shown


def page_names(rows: list[dict[str, Any]]) -> list[str]:
    """The file name of each row's run page: its run folder's name (or mission-terrain-seedN), safe as a
    file name and unique in the report."""
    from rocky7.world.terrain_file import safe_name

    names, seen = [], set()
    for row in rows:
        rd = row.get("run_dir")
        base = Path(str(rd)).name if not _na(rd) and str(rd) else f"{row['mission']}-{row['terrain']}-seed{row['seed']}"
        name, n = safe_name(base), 1
        while name in seen:
            n += 1
            name = f"{safe_name(base)}-{n}"
        seen.add(name)
        names.append(name + ".html")
    return names


def run_folders(table: "pd.DataFrame", batch_dir: Path | None, source: Any = None) -> list[Path | None]:
    """Each row's run folder, resolved: inside the batch folder (not the folder itself), or None when the
    row records none or no batch folder is known.  A row whose run_dir resolves elsewhere is refused:
    one UserError naming the file and every such row."""
    if batch_dir is None:
        return [None] * len(table)
    base = Path(batch_dir).resolve()
    out: list[Path | None] = []
    bad: list[str] = []
    for n, rd in enumerate(table["run_dir"].tolist() if "run_dir" in table.columns else [None] * len(table)):
        if _na(rd) or str(rd) == "":
            out.append(None)
            continue
        p = Path(str(rd))
        try:
            real = (p if p.is_absolute() else base / p).resolve()
        except (OSError, RuntimeError, ValueError):  # a symlink loop, a NUL byte
            real = None
        if real is None or real == base or base not in real.parents:
            bad.append(f"row {n + 1}: run_dir {str(rd)[:200]!r} does not resolve inside the batch folder {base}")
            out.append(None)
        else:
            out.append(real)
    if bad:
        more = f"\n  ... and {len(bad) - 20} more" if len(bad) > 20 else ""
        raise UserError(f"{source or base}: " + ("\n  ".join(bad[:20]) if len(bad) == 1 else
                                                 f"{len(bad)} rows with a run folder outside the batch:\n  "
                                                 + "\n  ".join(bad[:20])) + more,
                        hint="a row's run_dir is its run folder, relative to the batch folder (runs/NAME)")
    return out


def _own_file(folder: Path, name: str, cap: int | None = None) -> Path | None:
    """``folder/name`` when it is a regular file itself (not a symlink, device or FIFO) of at most ``cap`` bytes."""
    import stat

    p = folder / name
    try:
        st = os.lstat(p)
    except OSError:
        return None
    if not stat.S_ISREG(st.st_mode) or (cap is not None and st.st_size > cap):
        return None
    return p


def _own_pictures(folder: Path) -> list[Path]:
    """The PNGs of a run folder and its sub-folders: regular files only, symlinks never followed (to
    files or folders), at most MAX_WALK entries looked at; trajectory.png first."""
    import stat

    found: list[Path] = []
    seen = 0
    for root, dirs, files in os.walk(folder, followlinks=False):
        dirs.sort()
        for f in sorted(files):
            seen += 1
            if seen > MAX_WALK:
                break
            if f.lower().endswith(".png"):
                try:
                    if stat.S_ISREG(os.lstat(os.path.join(root, f)).st_mode):
                        found.append(Path(root) / f)
                except OSError:
                    continue
        if seen > MAX_WALK:
            break
    return sorted(found, key=lambda p: (p.name != "trajectory.png", str(p)))


def load_readings(table: "pd.DataFrame", batch_dir: Path | None) -> "pd.DataFrame":
    """Every spectrometer reading of every run: mission, terrain, seed, true_material, predicted_material."""
    import pandas as pd

    parts = []
    for row, p in zip(table.itertuples(index=False), run_folders(table, batch_dir)):
        if p is None or not p.is_dir():
            continue
        recs: list[dict[str, Any]] = []
        spectra = _own_file(p, "spectra.csv", MAX_SIDE_FILE_BYTES)
        summary = _own_file(p, "summary.json", MAX_SIDE_FILE_BYTES)
        if spectra is not None:
            try:
                sp = pd.read_csv(spectra)
                if "predicted_material" not in sp.columns and "best_match" in sp.columns:
                    sp = sp.rename(columns={"best_match": "predicted_material"})  # rocky7/rover/science_ops.py
                if {"true_material", "predicted_material"} <= set(sp.columns):
                    recs = sp[["true_material", "predicted_material"]].to_dict("records")
            except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, OSError):
                recs = []
        elif summary is not None:
            try:
                doc = json.loads(summary.read_text(encoding="utf-8"))
                extra = doc.get("extra") if isinstance(doc, dict) else None
                readings = extra.get("spectra") if isinstance(extra, dict) else None  # a damaged summary: none
                recs = [{"true_material": r.get("true_material", r.get("true")),
                         "predicted_material": r.get("predicted_material", r.get("predicted"))}
                        for r in (readings if isinstance(readings, list) else []) if isinstance(r, dict)]
            except (ValueError, OSError, RecursionError):
                recs = []
        for r in recs:
            if _na(r["true_material"]) or _na(r["predicted_material"]):
                continue
            parts.append({"mission": row.mission, "terrain": row.terrain, "seed": row.seed,
                          "true_material": str(r["true_material"]), "predicted_material": str(r["predicted_material"])})
    return pd.DataFrame(parts, columns=["mission", "terrain", "seed", "true_material", "predicted_material"])


def _report_folder(out: Path, batch_dir: Path | None) -> None:
    """Refuse a report folder that would hold the batch, or whose runs/ holds anything but run pages
    (the report replaces runs/ as a whole)."""
    import stat

    from rocky7.cli_args import check_output_folder

    check_output_folder(out, "-o")
    if batch_dir is not None:
        o, b = out.resolve(), Path(batch_dir).resolve()
        if o == b or o in b.parents:
            raise UserError(f"{out}: the report folder must not hold the batch folder {b}",
                            hint="give another -o (the default is BATCH/report)")
    runs = out / "runs"
    if os.path.lexists(runs):
        if not runs.is_dir() or runs.is_symlink():
            raise UserError(f"{runs}: exists and is not a folder of run pages", hint="give another -o")
        for entry in os.scandir(runs):
            if not (entry.name.endswith(".html") and stat.S_ISREG(entry.stat(follow_symlinks=False).st_mode)):
                raise UserError(f"{runs}: holds {entry.name!r}, not a run page: not a report folder",
                                hint="give another -o; a report replaces its runs/ folder")


def _publish(tmp: Path, out: Path) -> None:
    """Move a report written into ``tmp`` into ``out``: runs/ swapped, then index.html replaced (atomic)."""
    import shutil

    out.mkdir(parents=True, exist_ok=True)
    if (out / "runs").is_dir():
        os.rename(out / "runs", tmp / "runs.old")
    os.rename(tmp / "runs", out / "runs")
    os.replace(tmp / "index.html", out / "index.html")
    shutil.rmtree(tmp, ignore_errors=True)


def write_report(results: "pd.DataFrame | str | os.PathLike", out_dir: str | os.PathLike, *,
                 batch_dir: str | os.PathLike | None = None, source: str | os.PathLike | None = None,
                 jobs: int = 1) -> Path:
    """Write the report of a batch table (or of a results file / batch folder) into ``out_dir``;
    return the path of ``index.html``.  Run folders are found relative to ``batch_dir`` (default:
    the folder of the results file).  The pictures a batch run recorded rather than drew
    (rocky7/draw/recorded.py) are drawn here, on ``jobs`` processes, into ``out_dir/cache/figures``
    (kept for the next report of the same runs)."""
    import pandas as pd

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
    folders = run_folders(table, bdir, src)  # every row's run folder checked before anything is written
    _report_folder(out, bdir)
    plan = _FigurePlan.of(table, folders, out)
    # the runs' pictures drawn by other processes while this one makes the overview (matplotlib too: the
    # drawing here only waits); drawn in this process, they come after it
    with concurrent.futures.ThreadPoolExecutor(1) as side:
        drawing = side.submit(plan.draw, jobs) if plan.in_processes(jobs) else None
        index_html, pages = _overview(table, src, bdir, out, folders)
        why_not = drawing.result() if drawing is not None else plan.draw(jobs)
    drawn, draw_notes = plan.finish(why_not)
    env = _env()
    version = _version()
    # ---- written into a temporary folder beside the report, then moved in: a report that fails half
    # way (a full disk) leaves the previous one as it was
    import shutil
    import tempfile

    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    except OSError as err:
        raise UserError(f"{out}: cannot create the report folder ({err.strerror or err})") from None
    try:
        (tmp / "runs").mkdir()
        (tmp / "index.html").write_text(index_html, encoding="utf-8")
        tmpl = env.get_template("run.html.j2")
        for row, folder, page, extra, note in zip(table.to_dict("records"), folders, pages, drawn, draw_notes):
            write_run_page(tmpl, row, folder, tmp / "runs", version, page=page, drawn=extra, drawn_note=note)
        _publish(tmp, out)
    except OSError as err:
        raise UserError(f"{out}: cannot write the report ({err.strerror or err})") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out / "index.html"


def _overview(table: "pd.DataFrame", src: Path | None, bdir: Path | None, out: Path,
              folders: list[Path | None]) -> tuple[str, list[str]]:
    """``index.html``'s text and each row's run page name."""
    import pandas as pd

    from rocky7.draw import report_plots as P

    env = _env()
    version = _version()
    from rocky7.harness.batch import describe_code, manifest_code

    code, earlier = manifest_code(bdir) if bdir is not None else (None, [])  # the code the batch ran (batch.json)
    made_by = describe_code(code) if code is not None else ""
    if made_by and earlier:
        made_by += "; earlier runs by " + ", ".join(describe_code(c) for c in earlier)

    # ---- overview
    terr = S.terrain_success(table)
    succ = S.success_table(table)
    fails = S.failure_categories(table)
    dist = S.metric_distributions(table)
    readings = load_readings(table, bdir if folders else None)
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
    pages = page_names(runs.to_dict("records"))
    runs_view = pd.DataFrame({
        "run": [p[: -len(".html")] for p in pages],
        "mission": runs["mission"].astype(str), "terrain": runs["terrain"].astype(str),
        "seed": runs["seed"].astype(str), "perception": runs["perception"].astype(str),
        "status": runs["status"].astype(str),
        "reason": runs["failure_reason"].astype("object").where(runs["failure_reason"].notna(), ""),
        "category": S._text(runs, "failure_category"),
        "commands": [f"{d}/{t}" for d, t in zip(runs["commands_done"], runs["commands_total"])],
        "distance_m": runs["distance_m"].map(_fmt), "energy_Wh": runs["energy_Wh"].map(_fmt),
        "sim_time_s": runs["sim_time_s"].map(_fmt), "wall_time_s": runs["wall_time_s"].map(_fmt),
    })
    runs_html = _table(runs_view, links={"run": [f"runs/{p}" for p in pages]},
                       cell_classes={"status": [f"status-{s}" for s in runs_view["status"]]})

    index_html = env.get_template("index.html.j2").render(
        name=bdir.name if bdir else out.name, source=str(src) if src else "(table)", n_runs=len(table),
        missions=sorted(table["mission"].astype(str).unique()), terrains=sorted(table["terrain"].astype(str).unique()),
        perceptions=sorted(table["perception"].astype(str).unique()), cards=cards,
        terrain_svg=P.success_bars(terr) if len(terr) else "",
        success_html=_table(succ_show), failures_html=_table(fails), metrics_html=_table(dist),
        metric_svgs=metric_svgs, constant_metrics=constant, confusion_html=_table(conf, index=True) if not conf.empty else "",
        n_readings=len(readings), runs_html=runs_html, version=version, made_by=made_by)
    return index_html, pages


FIGURE_CACHE = Path("cache") / "figures"  # in the report folder: the recorded pictures drawn, one folder a recording


@dataclasses.dataclass
class _FigurePlan:
    """The pictures each run folder recorded (figures.json), to be drawn into the report's figure cache
    unless a report drew that very recording before, in two halves (:meth:`draw`, :meth:`finish`), so that
    the report's own pages are made while other processes draw (:func:`write_report`).  Runs of one
    terrain and seed are drawn one after the other by one process, so that their rock map is drawn once."""

    cache: Path
    folders: list[Path | None]
    dests: list[Path | None]
    notes: list[str]
    unique: list[tuple[Path, Path]]  # (run folder, cache folder) still to draw, by terrain and seed
    keys: list[tuple[str, str]]  # the terrain and seed of each

    @classmethod
    def of(cls, table: "pd.DataFrame", folders: list[Path | None], out: Path) -> "_FigurePlan":
        from rocky7.draw.recorded import DONE_MARK, has_recording, recording_digest

        cache = out / FIGURE_CACHE
        dests: list[Path | None] = [None] * len(folders)
        notes = [""] * len(folders)
        todo: list[tuple[tuple[str, str], Path, Path]] = []
        terrains = table["terrain"].astype(str).tolist() if "terrain" in table.columns else [""] * len(folders)
        seeds = table["seed"].astype(str).tolist() if "seed" in table.columns else [""] * len(folders)
        for n, folder in enumerate(folders):
            if folder is None or not folder.is_dir() or _own_file(folder, "figures.json") is None:
                continue
            try:
                dest = cache / recording_digest(folder)
            except UserError as err:
                notes[n] = f"the run's recorded pictures cannot be read: {' '.join(str(err).split())}"
                continue
            dests[n] = dest
            if not (dest / DONE_MARK).is_file() and has_recording(folder):
                todo.append(((terrains[n], seeds[n]), folder, dest))
        if todo:
            try:
                cache.mkdir(parents=True, exist_ok=True)
            except OSError as err:
                raise UserError(f"{cache}: cannot create the figure cache ({err.strerror or err})") from None
        todo.sort(key=lambda t: t[0])
        first = {(f, d): key for key, f, d in reversed(todo)}
        unique = list(dict.fromkeys((f, d) for _, f, d in todo))
        return cls(cache, folders, dests, notes, unique, [first[u] for u in unique])

    def in_processes(self, jobs: int) -> bool:
        from rocky7.draw.recorded import in_processes

        return in_processes(len(self.unique), jobs)

    def draw(self, jobs: int) -> list[str | None]:
        """Each recording of ``unique`` drawn (rocky7.draw.recorded.draw_many): None or why not."""
        from rocky7.draw.recorded import draw_many

        return draw_many(self.unique, jobs, self.keys) if self.unique else []

    def finish(self, why_not: list[str | None]) -> tuple[list[Path | None], list[str]]:
        """Each row's folder of drawn pictures (or None) and a note (why its pictures could not be drawn, or
        ""); the cache's folders that no row uses any more removed."""
        import shutil

        from rocky7.draw.recorded import DONE_MARK

        why = dict(zip(self.unique, why_not))
        notes = list(self.notes)
        for n, dest in enumerate(self.dests):
            if dest is not None and why.get((self.folders[n], dest)):
                notes[n] = f"the run's recorded pictures could not be drawn: {why[(self.folders[n], dest)]}"
        if self.cache.is_dir():  # what no row of this report uses any more
            used = {d.name for d in self.dests if d is not None}
            for entry in os.scandir(self.cache):
                if entry.name not in used and not entry.is_symlink():
                    shutil.rmtree(entry.path, ignore_errors=True)
        return [d if d is not None and (d / DONE_MARK).is_file() else None for d in self.dests], notes


def write_run_page(tmpl: Any, row: dict[str, Any], run_path: Path | None, out: Path, version: str, *,
                   page: str | None = None, drawn: Path | None = None, drawn_note: str = "") -> Path:
    """One run's page from its row and its run folder (``run_path``, already checked by run_folders);
    ``drawn``: the folder of the pictures the run recorded, drawn for the report (_FigurePlan)."""
    import pandas as pd

    page = page or page_names([row])[0]
    name = page[: -len(".html")]
    summary = pd.DataFrame({"field": list(row.keys()), "value": [_fmt(v) if not _na(v) else "" for v in row.values()]})
    images: list[tuple[str, str]] = []
    error_log = ""
    events_html, events_note, folder_note = "", "", ""
    if run_path is not None and run_path.is_dir():
        total = 0
        pics = {p.relative_to(run_path).as_posix(): p for p in _own_pictures(run_path)}
        if drawn is not None:  # the recorded ones, where the run folder does not hold them drawn already
            for p in _own_pictures(drawn):
                pics.setdefault(p.relative_to(drawn).as_posix(), p)
        for rel in sorted(pics, key=lambda r: (Path(r).name != "trajectory.png", r)):
            p = pics[rel]
            size = p.stat().st_size
            if size > MAX_IMAGE_BYTES or total + size > MAX_PAGE_IMAGE_BYTES or len(images) >= MAX_IMAGES:
                continue
            total += size
            images.append((rel, "data:image/png;base64," + base64.b64encode(p.read_bytes()).decode("ascii")))
        log = _own_file(run_path, "error.log")
        if log is not None:
            with open(log, "rb") as fh:
                fh.seek(max(0, os.fstat(fh.fileno()).st_size - 4 * MAX_LOG_CHARS))
                error_log = fh.read().decode("utf-8", errors="replace")[-MAX_LOG_CHARS:]
        events_html, events_note = _events(_own_file(run_path, "events.jsonl"))
        folder_note = drawn_note
    else:
        folder_note = f"run folder not found: {row.get('run_dir')}" if not _na(row.get("run_dir")) and \
            str(row.get("run_dir")) else "no run folder recorded"
    page_html = tmpl.render(name=name, mission=row["mission"], terrain=row["terrain"], seed=row["seed"],
                            perception=row["perception"], status=row["status"],
                            reason="" if _na(row.get("failure_reason")) else row["failure_reason"],
                            category="" if _na(row.get("failure_category")) else row["failure_category"],
                            plan_issues="" if _na(row.get("plan_issues")) else row["plan_issues"],
                            source_line=" ".join(str(row[k]) for k in ("failed_op", "failed_source")
                                                 if not _na(row.get(k))),
                            summary_html=_table(summary), error_log=error_log, images=images,
                            events_html=events_html, events_note=events_note, folder_note=folder_note,
                            version=version)
    path = out / page
    path.write_text(page_html, encoding="utf-8")
    return path


def _na(v: Any) -> bool:
    return v is None or v is _pd_na() or (isinstance(v, float) and math.isnan(v))


@functools.lru_cache(maxsize=1)
def _pd_na() -> Any:
    import pandas as pd

    return pd.NA


def _events(path: Path | None) -> tuple[str, str]:
    """The events table of a run page: the first MAX_EVENTS events of the first MAX_SIDE_FILE_BYTES."""
    import pandas as pd

    if path is None:
        return "", ""
    with open(path, "rb") as fh:
        data = fh.read(MAX_SIDE_FILE_BYTES + 1)
    cut = len(data) > MAX_SIDE_FILE_BYTES
    lines = [ln for ln in data[:MAX_SIDE_FILE_BYTES].split(b"\n") if ln.strip()]
    recs = []
    for raw in lines[:MAX_EVENTS]:
        line = raw.decode("utf-8", errors="replace")
        try:
            obj = json.loads(line)
        except (ValueError, RecursionError):
            obj = {"event": "(unreadable line)", "text": line.strip()[:200]}
        if not isinstance(obj, dict):
            obj = {"value": obj}
        recs.append({str(k)[:100]: (json.dumps(v)[:2000] if isinstance(v, (dict, list)) else v) for k, v in obj.items()})
    if not recs:
        return "", ""
    note = ""
    if len(lines) > MAX_EVENTS or cut:
        note = f"first {MAX_EVENTS} of {len(lines)}{'+' if cut else ''} events" if len(lines) > MAX_EVENTS else \
            f"the first {MAX_SIDE_FILE_BYTES // 2**20} MB of the events"
    return _table(pd.DataFrame(recs)), note
