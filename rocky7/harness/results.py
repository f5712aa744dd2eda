"""The results table of a batch: one row per run, written as each run ends, read back with pandas.

A batch folder holds

    results.jsonl   append-only, one JSON object (a RunSummary row) per line, flushed and
                    fsync'ed as each run ends: an interrupted batch loses nothing.  A line cut
                    short by a kill is recognised and dropped (that run is simply run again).
    results.csv     the final table, sorted by mission, terrain, seed, perception
                    (written at the end of each batch command, from results.jsonl).
    runs/NAME/      one folder per run (queue.json, events.jsonl, trajectory.csv, summary.json,
                    trajectory.png, error.log, images...).

:func:`read_results` reads a batch folder, a ``results.csv`` or a ``results.jsonl`` and checks
it (columns, statuses, duplicate runs); any problem is a :class:`~rocky7.errors.UserError`
that names the file and what is wrong.
"""

from __future__ import annotations

import io
import json
import math
import os
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rocky7.errors import UserError
from rocky7.harness.summary import PERCEPTION_MODES, ROW_COLUMNS, STATUSES

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

JSONL_NAME = "results.jsonl"
CSV_NAME = "results.csv"
RUNS_DIR = "runs"

RUN_KEY = ("mission", "terrain", "seed", "perception")  # one run of a batch; a batch holds each at most once
SORT_COLUMNS = RUN_KEY
WALL_TIME_COLUMNS = ("wall_time_s",)  # differ from run to run; left out when tables are compared
REQUIRED_COLUMNS = ("mission", "terrain", "seed", "perception", "status")

INT_COLUMNS = ("seed", "commands_done", "commands_total", "collisions", "stereo_frames",
               "spectrometer_readings", "spectrometer_matched", "digs_ok", "digs_failed")
FLOAT_COLUMNS = ("sim_time_s", "distance_m", "path_efficiency", "max_tilt_rad", "final_localization_error_m",
                 "max_localization_error_m", "energy_Wh", "seismometer_cover_m", "wall_time_s")
TEXT_COLUMNS = ("mission", "terrain", "perception", "status", "failure_reason", "failure_category", "failed_op",
                "failed_source", "plan_issues", "options_key", "run_dir", "machine_cpu", "numpy_version",
                "opencv_version")
BOOL_COLUMNS = ("burial_ok", "plan_feasible")  # a batch written before a column existed reads it as missing


def run_key(row: Mapping[str, Any]) -> tuple[str, str, int, str]:
    return (str(row["mission"]), str(row["terrain"]), int(row["seed"]), str(row["perception"]))


def _clean(value: Any) -> Any:
    """JSON has no NaN: a float NaN (pandas' missing value) is written as null."""
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


# --------------------------------------------------------------------------------------------- JSON lines


class ResultsLog:
    """The append-only ``results.jsonl`` of one batch folder, held open with an exclusive lock.

    ``append(row)`` writes one line, flushes and fsyncs it before returning, so a row that was
    reported done is on disk.  Two batch commands cannot write to one folder at once.
    """

    def __init__(self, path: Path) -> None:
        import fcntl

        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        if (path.exists() or path.is_symlink()) and not path.is_file():  # a FIFO would block the read forever
            what = "a folder" if path.is_dir() else "not a regular file (a named pipe, a device or a broken link)"
            raise UserError(f"{path}: is {what}, not a results file",
                            hint="remove it, or give the batch another --out folder")
        self._fh = open(path, "a+b")  # noqa: SIM115 - held for the batch's lifetime
        try:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._fh.close()
            raise UserError(f"{path}: another batch is writing to this folder",
                            hint="wait for it to finish, or use another --out folder") from None
        try:
            data = self._read_all()
            self.rows, cut = _parse_jsonl(path, data)
            # a row edited by hand or written by another version: one message naming it, before any run (the
            # resume's run keys and the table read every row)
            check_rows(self.rows, path)
        except BaseException:
            self._fh.close()
            raise
        if cut is not None:  # a line cut short by a kill: drop it, its run is run again
            self._fh.truncate(cut)
            self._fh.flush()
            os.fsync(self._fh.fileno())
        elif data and not data.endswith(b"\n"):  # a whole last row without its newline: the newline, so the
            self._fh.seek(0, os.SEEK_END)         # next row starts a line of its own
            self._fh.write(b"\n")
            self._fh.flush()
            os.fsync(self._fh.fileno())

    def _read_all(self) -> bytes:
        self._fh.seek(0)
        return self._fh.read()

    def append(self, row: Mapping[str, Any]) -> None:
        line = json.dumps({k: _clean(v) for k, v in row.items()}, sort_keys=False) + "\n"
        self._fh.seek(0, os.SEEK_END)
        self._fh.write(line.encode("utf-8"))
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self.rows.append(dict(row))

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> "ResultsLog":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _parse_jsonl(path: Path, data: bytes) -> tuple[list[dict[str, Any]], int | None]:
    """Rows of a results.jsonl, and the byte offset where a cut-short last line starts (or None).

    Each row is written with its newline in one write, so only a last piece WITHOUT a newline can be
    incomplete (the batch was killed while writing it): it is dropped, its run is run again.  A
    complete line that is not a JSON object means the file is damaged, and is an error.
    """
    rows: list[dict[str, Any]] = []
    cut: int | None = None
    body = data
    if data and not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        if _whole_row(data[cut:]):  # a complete row without its newline (an editor dropped it): kept
            body, cut = data + b"\n", None
        else:
            body = data[:cut]
    for i, raw in enumerate(body.split(b"\n")):
        if not raw.strip():
            continue
        try:
            obj = json.loads(raw.decode("utf-8"))
            if not isinstance(obj, dict):
                raise ValueError("not a JSON object")
        except (ValueError, UnicodeDecodeError, RecursionError) as err:  # RecursionError: absurdly deep nesting
            raise UserError(f"{path}:{i + 1}: not a results row ({str(err)[:200]})",
                            hint="the file is damaged; remove that line to run that run again") from None
        rows.append(obj)
    return rows, cut


def _whole_row(piece: bytes) -> bool:
    """Whether the last piece of a results.jsonl, without a newline, is a whole row (a JSON object): a write cut
    short by a kill never is one, since an object closes only at its end."""
    try:
        return isinstance(json.loads(piece.decode("utf-8")), dict)
    except (ValueError, UnicodeDecodeError, RecursionError):
        return False


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    """Rows of a results.jsonl (a cut-short last line is ignored)."""
    try:
        data = path.read_bytes()
    except OSError as err:
        raise UserError(f"{path}: cannot read results file ({err.strerror or err})") from None
    return _parse_jsonl(path, data)[0]


# --------------------------------------------------------------------------------------------- tables


def rows_to_frame(rows: Iterable[Mapping[str, Any]]) -> "pd.DataFrame":
    """The batch table: ROW_COLUMNS first (then any others), sorted by mission, terrain, seed, perception."""
    import pandas as pd

    df = pd.DataFrame(list(rows))
    for c in ROW_COLUMNS:
        if c not in df.columns:
            df[c] = None
    extra = [c for c in df.columns if c not in ROW_COLUMNS]
    df = df[list(ROW_COLUMNS) + sorted(extra)]
    df = _typed(df)
    return df.sort_values(list(SORT_COLUMNS), kind="mergesort").reset_index(drop=True)


def _typed(df: "pd.DataFrame") -> "pd.DataFrame":
    """The same dtypes whether the table came from JSON lines or from CSV."""
    import pandas as pd

    df = df.copy()
    for c in INT_COLUMNS:
        if c in df.columns:
            df[c] = pd.to_numeric(df[c], errors="raise").astype("Int64")
    for c in FLOAT_COLUMNS:
        if c in df.columns:
            df[c] = pd.to_numeric(df[c], errors="raise").astype("float64")
    if "failed_command" in df.columns:
        df["failed_command"] = pd.to_numeric(df["failed_command"], errors="raise").astype("Int64")
    for c in BOOL_COLUMNS:
        if c in df.columns:
            df[c] = df[c].map(lambda v, c=c: _bool_or_na(v, c)).astype("boolean")
    for c in TEXT_COLUMNS:
        if c in df.columns:
            # "" and missing are one thing (CSV cannot tell them apart)
            df[c] = df[c].map(lambda v: None if _missing(v) or v == "" else str(v)).astype("string")
    return df


def _missing(v: Any) -> bool:
    import pandas as pd

    return v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v))


def _bool_or_na(v: Any, column: str = "burial_ok") -> Any:
    import pandas as pd

    if _missing(v):
        return pd.NA
    if isinstance(v, str):
        low = v.strip().lower()
        if low in ("true", "1"):
            return True
        if low in ("false", "0"):
            return False
        raise ValueError(f"{column}: not a boolean: {v!r}")
    return bool(v)


def write_table(df: "pd.DataFrame", path: Path) -> Path:
    """Write the sorted table as CSV (atomically: a reader never sees half a file)."""
    tmp = path.with_name(path.name + ".tmp")
    df.to_csv(tmp, index=False, lineterminator="\n")
    os.replace(tmp, path)
    return path


def comparable(df: "pd.DataFrame") -> "pd.DataFrame":
    """The table without its wall-time columns: what must be identical whatever the worker count."""
    return df.drop(columns=[c for c in WALL_TIME_COLUMNS if c in df.columns]).reset_index(drop=True)


def resolve_results(path: str | os.PathLike) -> Path:
    """A batch folder -> its results.csv (or results.jsonl when the batch never finished); a file as is."""
    p = Path(path)
    if p.is_dir():
        for name in (CSV_NAME, JSONL_NAME):
            if (p / name).is_file():
                return p / name
        raise UserError(f"{p}: no {CSV_NAME} or {JSONL_NAME} in this folder",
                        hint="give a batch folder written by `rocky7 batch`, or a results file")
    if not p.exists():
        raise UserError(f"{p}: no such results file or batch folder")
    return p


def read_results(path: str | os.PathLike) -> "pd.DataFrame":
    """Read and check a batch's results (folder, CSV or JSON lines).  Raises UserError naming the problem."""
    import pandas as pd

    p = resolve_results(path)
    data = _read_capped(p)
    if p.suffix == ".jsonl":
        rows = _parse_jsonl(p, data)[0]
        if not rows:
            raise UserError(f"{p}: no results rows in this file", hint=NO_ROWS_HINT)
        raw = pd.DataFrame(rows)
    else:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", pd.errors.ParserWarning)  # a ragged row is an error, not dropped
                raw = pd.read_csv(io.BytesIO(data), dtype=str, keep_default_na=False, na_values=[""], index_col=False)
        except UnicodeDecodeError:
            raise UserError(f"{p}: not a text CSV file (cannot decode it as UTF-8)") from None
        except pd.errors.EmptyDataError:
            raise UserError(f"{p}: the results file is empty") from None
        except (pd.errors.ParserError, pd.errors.ParserWarning) as err:
            raise UserError(f"{p}: not a valid CSV table ({str(err).strip()})") from None
        _check_field_counts(p, data)
    return check_table(raw, p)


NO_ROWS_HINT = ("a batch writes one row per run as it ends (the file may be cut short); run the same `rocky7 batch` "
                "command again: it runs only the runs that are missing")
MAX_RESULTS_BYTES = 256 * 2**20  # a results file larger than this is refused (100,000 runs take ~60 MB)


def _read_capped(p: Path) -> bytes:
    """The bytes of a results file: a regular file (not a device, FIFO or socket), at most
    MAX_RESULTS_BYTES, the cap enforced while reading."""
    import stat

    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK)  # a FIFO opens without waiting for a writer
    except OSError as err:
        raise UserError(f"{p}: cannot read results file ({err.strerror or err})") from None
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
            raise UserError(f"{p}: not a regular file", hint="give a batch folder, results.csv or results.jsonl")
        try:
            data = fh.read(MAX_RESULTS_BYTES + 1)
        except OSError as err:
            raise UserError(f"{p}: cannot read results file ({err.strerror or err})") from None
    if len(data) > MAX_RESULTS_BYTES:
        raise UserError(f"{p}: larger than {MAX_RESULTS_BYTES // 2**20} MB: not a results file of rocky7 batch")
    return data


def _check_field_counts(p: Path, data: bytes) -> None:
    """A CSV row with fewer fields than the header (a cut-short row) is an error naming the row
    (pandas fills the missing fields silently; one with more is already its ParserError)."""
    import csv

    reader = csv.reader(io.StringIO(data.decode("utf-8", "replace"), newline=""))
    header = next(reader, [])
    n = 0
    for fields_ in reader:
        if not fields_:
            continue  # a blank line, as pandas skips it
        n += 1
        if len(fields_) != len(header):
            raise UserError(f"{p}: row {n}: {len(fields_)} fields, the header has {len(header)} (a cut-short row?)",
                            hint="the results file is damaged; remove that row to run that run again")


def check_table(raw: "pd.DataFrame", source: Path) -> "pd.DataFrame":
    missing = [c for c in REQUIRED_COLUMNS if c not in raw.columns]
    if missing:
        raise UserError(f"{source}: not a rocky7 results table: missing column(s) {', '.join(missing)}",
                        hint=f"a results table has the columns {', '.join(ROW_COLUMNS)}")
    if raw.empty:
        raise UserError(f"{source}: the results table has no rows", hint=NO_ROWS_HINT)
    check_rows(raw.to_dict("records"), source)
    try:
        df = rows_to_frame(raw.to_dict("records"))
    except (ValueError, TypeError) as err:
        raise UserError(f"{source}: a column has a value of the wrong type ({err})") from None
    dup = df.duplicated(list(RUN_KEY), keep=False)
    if dup.any():
        r = df.loc[dup].iloc[0]
        raise UserError(f"{source}: run {r['mission']} / {r['terrain']} / seed {r['seed']} / {r['perception']} "
                        f"appears {int(dup.sum())} times; a batch holds each run once")
    return df


# --------------------------------------------------------------------------------------------- row checks

MAX_SEED = 2**63 - 1  # seeds are exact integers (numpy's generators take any; the table holds int64)
MAX_COUNT = 10**12  # any count of a run (commands, frames, readings, digs) is below this
NONNEGATIVE_COLUMNS = ("sim_time_s", "distance_m", "path_efficiency", "final_localization_error_m",
                       "max_localization_error_m", "energy_Wh", "wall_time_s")  # [0, inf)
ANGLE_COLUMNS = ("max_tilt_rad",)  # [0, pi]
MAX_BAD_ROWS_SHOWN = 20


def _int_value(v: Any, lo: int, hi: int) -> tuple[int | None, str | None]:
    """(value, None), (None, None) for a missing value, or (None, why) when ``v`` is not an exact integer in [lo, hi]."""
    if _missing(v) or v == "":
        return None, None
    if isinstance(v, bool):
        return None, f"{v!r} is of the wrong type"
    if isinstance(v, str):
        t = v.strip()
        if not t.lstrip("+-").isdigit() or len(t) > 40:
            return None, f"{v[:40]!r} is of the wrong type"
        n = int(t)
    elif isinstance(v, int):
        n = v
    elif isinstance(v, float) and math.isfinite(v) and v.is_integer() and abs(v) <= 2**53:
        n = int(v)
    else:
        return None, f"{str(v)[:40]} is of the wrong type"
    if not lo <= n <= hi:
        return None, f"{n} is out of range"
    return n, None


def _float_value(v: Any, lo: float, hi: float) -> tuple[float | None, str | None]:
    """Like :func:`_int_value` for a finite number in [lo, hi]."""
    if _missing(v) or v == "":
        return None, None
    if isinstance(v, bool) or not isinstance(v, (int, float, str)):
        return None, f"{str(v)[:40]!r} is of the wrong type"
    try:
        x = float(v)
    except (ValueError, OverflowError):
        return None, f"{str(v)[:40]!r} is of the wrong type"
    if not math.isfinite(x):
        return None, f"{str(v)[:40]} is not finite"
    if not lo <= x <= hi:
        return None, f"{x:g} is out of range"
    return x, None


def _row_problems(row: Mapping[str, Any]) -> list[str]:
    """What is wrong with one results row (empty: nothing): each column against its kind."""
    bad: list[str] = []
    for c in REQUIRED_COLUMNS:
        if _missing(row.get(c)) or row.get(c) == "":
            bad.append(f"{c} is missing (a cut-short row?)")
    status = row.get("status")
    if not _missing(status) and status != "" and status not in STATUSES:
        bad.append(f"status {str(status)[:40]!r} is not one of {', '.join(STATUSES)}")
    perception = row.get("perception")
    if isinstance(perception, str) and perception and perception not in PERCEPTION_MODES:
        bad.append(f"perception {perception[:40]!r} is not one of {', '.join(PERCEPTION_MODES)}")
    ints: dict[str, int | None] = {}
    for c in (*INT_COLUMNS, "failed_command"):
        if c in row:
            hi = MAX_SEED if c == "seed" else MAX_COUNT
            ints[c], why = _int_value(row[c], 0, hi)
            if why:
                bad.append(f"{c} {why}: an integer from 0 to {hi:,}")
    for c in FLOAT_COLUMNS:
        if c in row:
            lo, hi, what = (0.0, math.pi, "0 to pi") if c in ANGLE_COLUMNS else \
                (0.0, math.inf, "0 or more") if c in NONNEGATIVE_COLUMNS else (-math.inf, math.inf, "any")
            _, why = _float_value(row[c], lo, hi)
            if why:
                bad.append(f"{c} {why}: a finite number, {what}")
    done, total = ints.get("commands_done"), ints.get("commands_total")
    if done is not None and total is not None and done > total:
        bad.append(f"commands_done {done} is more than commands_total {total}")
    for c in TEXT_COLUMNS:
        v = row.get(c)
        if c in row and not _missing(v) and not isinstance(v, (str, int, float)):
            bad.append(f"{c} is of the wrong type ({type(v).__name__}, not text)")
    return bad


def check_rows(rows: list[Mapping[str, Any]], source: Path) -> None:
    """Every row checked against the kinds of its columns; one UserError naming the file and, one line
    each, every bad row (up to MAX_BAD_ROWS_SHOWN) and what is wrong with it."""
    bad = [(i, why) for i, row in enumerate(rows) if (why := _row_problems(row))]
    if not bad:
        return
    lines = [f"row {i + 1}: {'; '.join(why)}" for i, why in bad[:MAX_BAD_ROWS_SHOWN]]
    more = f"\n  ... and {len(bad) - MAX_BAD_ROWS_SHOWN} more bad rows" if len(bad) > MAX_BAD_ROWS_SHOWN else ""
    head = f"{source}: {lines[0]}" if len(bad) == 1 else f"{source}: {len(bad)} bad rows:\n  " + "\n  ".join(lines)
    raise UserError(head + more, hint="the results file is damaged or not written by rocky7 batch; "
                    "fix or remove those rows (a removed row's run is run again by rocky7 batch)")
