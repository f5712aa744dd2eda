"""Batches: every mission x terrain type x seed, run in worker processes or on a Dask cluster.

    plan      missions, terrains, seeds -> sorted RunSpecs      BatchPlan.specs()
    check     every mission compiles, every terrain is known   check_missions, check_terrains
    run       the missing runs, in parallel, those of one      run_batch, run_order
              terrain and seed one after another
              (local ProcessPoolExecutor, forkserver context; or dask.distributed.Client(address))
    record    each row appended + fsync'ed to results.jsonl as its run ends (rocky7.harness.results)
    table     results.csv sorted by mission, terrain, seed, perception
    report    HTML report (rocky7.harness.report)

One run is one call of ``run_fn(spec, run_dir) -> RunSummary`` (default
:func:`rocky7.harness.run.run_mission`) inside :func:`execute_run`, which never raises: a run
that crashes, or that is still going ``GRACE_S`` after its wall-time limit, becomes a row with
status ``error`` whose traceback is in the run folder's ``error.log``.  A worker process that
dies (a crash in native code, the OOM killer) is detected; its runs are re-run one at a time
to find the culprit, which is recorded as ``error``.

Every row depends only on its RunSpec (the simulation draws all randomness from the seed), so
the table is byte-identical on one machine, row for row, whatever the number of workers; only
``wall_time_s`` differs.  Across machines (a Dask cluster of mixed CPUs) rows are equal within the
tolerances stated in :data:`rocky7.harness.summary.SUMMARY_TOLERANCES`, and each row records the machine
that produced it (``machine_cpu``, ``numpy_version``, ``opencv_version``).  ``run_dir`` is stored
relative to the batch folder.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import shutil
import signal
import sys
import threading
import time
import traceback
from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import TYPE_CHECKING, Any

from rocky7.cli_args import MAX_SEED
from rocky7.errors import UserError
from rocky7.harness import results as R
from rocky7.harness.summary import PERCEPTION_MODES, STATUS_ERROR, STATUS_FAILED, RunSpec, RunSummary

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

RunFn = Callable[[RunSpec, Path | None], RunSummary]

DEFAULT_TERRAINS = ("mars_nominal", "vl1", "vl2")  # the paper's three terrain types (section 6)
DEFAULT_SEEDS = "0-9"
GRACE_S = 2.0  # [s] project choice: the simulator stops itself at its limit; the harness only after this grace
MAX_SEEDS = 1_000_000


# ------------------------------------------------------------------------------------------- parsing


def parse_seeds(text: str) -> list[int]:
    """``"0-49"``, ``"7"``, ``"0,3,10-12"`` -> sorted distinct non-negative seeds.  ValueError if malformed."""
    seeds: set[int] = set()
    parts = [p.strip() for p in str(text).split(",")]
    if not any(parts):
        raise ValueError("no seeds given")
    for part in parts:
        if not part:
            raise ValueError(f"empty item in seed list {text!r}")
        lo_s, sep, hi_s = part.partition("-")
        try:
            lo = int(lo_s)
            hi = int(hi_s) if sep else lo
        except ValueError:
            raise ValueError(f"{part!r} is not a seed (N) or a range of seeds (A-B)") from None
        if not lo_s.strip().isdigit() or (sep and not hi_s.strip().isdigit()):
            raise ValueError(f"{part!r}: seeds are non-negative integers")
        if hi < lo:
            raise ValueError(f"range {part!r} runs backwards (write {hi}-{lo})")
        if hi > MAX_SEED:  # the table's seed column is int64: a larger seed ran, then the table could not be written
            raise ValueError(f"{part!r}: a seed is a whole number from 0 to {MAX_SEED:,} (2^63 - 1)")
        if hi - lo + 1 + len(seeds) > MAX_SEEDS:
            raise ValueError(f"more than {MAX_SEEDS} seeds")
        seeds.update(range(lo, hi + 1))
    return sorted(seeds)


def check_terrains(names: Iterable[str]) -> list[str]:
    """Terrain names of terrains/ (or paths of terrain files); an unknown one is a UserError listing the known."""
    from rocky7.world.terrain_file import known_terrains

    known = known_terrains()
    out: list[str] = []
    for name in names:
        name = name.strip()
        if not name:
            continue
        if name in known or (name.endswith(".toml") and Path(name).is_file()):
            if name not in out:
                out.append(name)
            continue
        raise UserError(f"unknown terrain '{name}'; known terrains: {', '.join(known) or '(none)'}",
                        hint="or give the path of a terrain .toml file")
    if not out:
        raise UserError("no terrain given", hint=f"for example --terrains {','.join(DEFAULT_TERRAINS)}")
    return out


def check_missions(paths: Iterable[str]) -> list[str]:
    """Compile every mission; the first that does not compile is a UserError showing its diagnostics."""
    from dsl.compiler import compile_file

    out: list[str] = []
    for p in paths:
        p = os.path.normpath(p) if p else p  # normpath("") is ".", a folder
        if p in out:
            continue
        res = compile_file(p)
        if not res.ok:
            diags = "\n".join(d.format() for d in res.errors)
            raise UserError(f"{p or res.file}: the mission does not compile, so the batch did not start:\n{diags}",
                            hint="fix it and check it with `rocky7 check`")
        out.append(p)
    if not out:
        raise UserError("no mission given")
    return out


# ---------------------------------------------------------------------------------------------- plan


@dataclass(frozen=True)
class BatchPlan:
    """What a batch command asks for: every mission x terrain x seed, with one perception mode."""

    missions: tuple[str, ...]
    terrains: tuple[str, ...]
    seeds: tuple[int, ...]
    perception: str = "stereo"
    time_limit: float | None = None  # [s] per run

    def __post_init__(self) -> None:
        if self.perception not in PERCEPTION_MODES:
            raise ValueError(f"perception must be one of {PERCEPTION_MODES}")
        if self.time_limit is not None and not self.time_limit > 0:
            raise ValueError("time_limit must be positive")

    def specs(self) -> list[RunSpec]:
        specs = [RunSpec(mission=m, terrain=t, seed=s, perception=self.perception, wall_time_limit=self.time_limit)
                 for m in self.missions for t in self.terrains for s in self.seeds]
        return sorted(specs, key=lambda sp: (sp.mission, sp.terrain, sp.seed, sp.perception))

    def folder_names(self, taken: Mapping[str, tuple] | None = None) -> dict[RunSpec, str]:
        """A run folder name per spec: ``STEM-TERRAIN-seedN-PERCEPTION`` (a path hash where two missions share a stem).

        No two runs share a folder (one would overwrite the other's files): a name that two specs of the plan
        come to (two terrain files of one stem, ``flat`` and ``other/flat.toml``), or that ``taken`` (the
        folder names the batch folder's recorded rows hold, each with its run's key) gives to another run
        (an earlier batch command of ``a/dig.r7`` into the folder, now ``b/dig.r7``), gets a hash of the
        run's key."""
        stems = Counter(_stem(m) for m in self.missions)
        names = {}
        for sp in self.specs():
            stem = _stem(sp.mission)
            if stems[stem] > 1:
                stem += "-" + hashlib.sha256(sp.mission.encode()).hexdigest()[:6]
            names[sp] = f"{stem}-{_stem(str(sp.terrain))}-seed{sp.seed}-{sp.perception}"
        counts = Counter(names.values())
        taken = taken or {}
        for sp, name in names.items():
            key = spec_key(sp)
            if counts[name] > 1 or taken.get(name, key) != key:
                names[sp] = f"{name}-{hashlib.sha256(repr(key).encode()).hexdigest()[:8]}"
        return names


def _stem(path: str) -> str:
    name = Path(path).name
    for suffix in (".r7", ".toml"):
        if name.endswith(suffix):
            name = name[: -len(suffix)]
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name) or "run"


def spec_key(spec: RunSpec) -> tuple[str, str, int, str]:
    return (spec.mission, str(spec.terrain), int(spec.seed or 0), spec.perception)


# ------------------------------------------------------------------------------------- one run (worker)


class RunTimeout(BaseException):
    """Raised inside a run that is over its wall-time limit (BaseException: `except Exception` won't hide it)."""


@contextlib.contextmanager
def _deadline(seconds: float | None) -> Iterator[None]:
    """Raise RunTimeout in the running code after ``seconds``.

    In a process's main thread (local workers) with SIGALRM, which also interrupts blocking
    system calls; in another thread (a Dask worker's task thread) with an asynchronous exception,
    delivered at the next Python bytecode (a long native call finishes first).
    """
    if seconds is None:
        yield
        return
    if threading.current_thread() is threading.main_thread() and hasattr(signal, "setitimer"):
        def on_alarm(signum: int, frame: object) -> None:
            raise RunTimeout()

        old = signal.signal(signal.SIGALRM, on_alarm)
        signal.setitimer(signal.ITIMER_REAL, seconds)
        try:
            yield
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
        return
    tid = threading.get_ident()
    lock = threading.Lock()
    finished = [False]

    def fire() -> None:
        with lock:
            if not finished[0]:
                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(tid), ctypes.py_object(RunTimeout))

    timer = threading.Timer(seconds, fire)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        with lock:
            finished[0] = True
        timer.cancel()


def _default_run_fn(figures: str = "runs") -> RunFn:
    try:
        from rocky7.harness.run import run_mission, run_mission_recorded
    except ImportError as err:
        raise UserError(f"the simulator (rocky7.harness.run) cannot be imported: {err}") from None
    return run_mission_recorded if figures == "report" else run_mission


def error_summary(spec: RunSpec, reason: str, run_dir: str, wall: float = 0.0) -> RunSummary:
    """The row of a run that crashed outside ``run_mission`` (its worker died, it ran over its time): sim.error."""
    from rocky7.failures import SIM_ERROR
    from rocky7.provenance import machine_info

    m = machine_info()
    return RunSummary(mission=spec.mission, terrain=str(spec.terrain), seed=int(spec.seed or 0),
                      perception=spec.perception, status=STATUS_ERROR, failure_reason=reason,
                      failure_category=SIM_ERROR, wall_time_s=wall, options_key=spec.key(), run_dir=run_dir,
                      machine_cpu=m["cpu"], numpy_version=m["numpy"], opencv_version=m["opencv"])


def _write_error(run_path: Path, text: str) -> None:
    with contextlib.suppress(OSError):
        run_path.mkdir(parents=True, exist_ok=True)
        with open(run_path / "error.log", "a", encoding="utf-8") as fh:
            fh.write(text if text.endswith("\n") else text + "\n")


def execute_run(spec: RunSpec, run_path: str, rel_dir: str, run_fn: RunFn | None = None) -> dict[str, Any]:
    """Run one spec into ``run_path`` (emptied first) and return its table row.  Never raises
    (a KeyboardInterrupt aside): a crash or a run over its limit is a row with status ``error``,
    its traceback in ``run_path/error.log``."""
    path = Path(run_path)
    if path.exists():
        shutil.rmtree(path, ignore_errors=True)  # what an interrupted earlier attempt left
    path.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    limit = spec.wall_time_limit + GRACE_S if spec.wall_time_limit is not None else None
    try:
        fn = run_fn if run_fn is not None else _default_run_fn()
        with _deadline(limit):
            summary = fn(spec, path)
        if not isinstance(summary, RunSummary):
            raise TypeError(f"the run function returned {type(summary).__name__}, not a RunSummary")
    except RunTimeout:
        wall = time.perf_counter() - t0
        reason = f"wall-time limit of {spec.wall_time_limit:g} s exceeded"
        _write_error(path, f"{reason} (stopped by the batch harness after {wall:.1f} s)\n{traceback.format_exc()}")
        summary = error_summary(spec, reason, rel_dir, wall)
        _write_summary(path, summary)
    except Exception as err:  # noqa: BLE001 - any crash of a run is recorded, the batch goes on
        wall = time.perf_counter() - t0
        reason = f"crash: {type(err).__name__}: {err}".splitlines()[0][:300]
        _write_error(path, traceback.format_exc())
        summary = error_summary(spec, reason, rel_dir, wall)
        _write_summary(path, summary)
    wall = time.perf_counter() - t0
    row = summary.to_row()
    # The row's identity is the spec's (resume keys), whatever form the simulator echoes it in.
    row.update(mission=spec.mission, terrain=str(spec.terrain), seed=int(spec.seed or 0),
               perception=spec.perception, run_dir=rel_dir, options_key=row.get("options_key") or spec.key())
    if not row.get("wall_time_s"):
        row["wall_time_s"] = wall
    return row


def _write_summary(path: Path, summary: RunSummary) -> None:
    with contextlib.suppress(OSError):
        (path / "summary.json").write_text(summary.to_json(), encoding="utf-8")


def _worker_init(threads: int = 1) -> None:
    # Ctrl-C goes to the whole process group: the parent decides what to do, the workers ignore it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # The workers fill the cores between them: each gets its share of threads (OpenCV's, which the
    # stereo matcher's stripes and the renderer's second camera follow; results do not depend on it)
    import cv2

    cv2.setNumThreads(max(1, threads))
    # What the worker has loaded by now (the harness, numba and the kernels from the fork server: _pool)
    # stays for its life: out of the garbage collector's walks, as `rocky7 run` does (rocky7/run_cli.py)
    import gc

    gc.freeze()


# ---------------------------------------------------------------------------------------------- batch


@dataclass
class BatchOutcome:
    out_dir: Path
    table: "pd.DataFrame"
    results_csv: Path
    report_index: Path | None
    ran: int  # runs executed by this command
    skipped: int  # already in results.jsonl (resumed)
    counts: dict[str, int] = field(default_factory=dict)  # status -> rows, over the whole table


def default_jobs() -> int:
    """One worker a processor this process may use."""
    from rocky7.cli_args import usable_cpus

    return usable_cpus()


def run_batch(plan: BatchPlan, out_dir: str | os.PathLike, *, jobs: int | None = None, scheduler: str | None = None,
              run_fn: RunFn | None = None, progress: bool = True, report: bool = True,
              retry_errors: bool = False, log: Callable[[str], None] | None = None,
              figures: str = "report") -> BatchOutcome:
    """Run every run of ``plan`` that ``out_dir/results.jsonl`` does not hold yet; write the table and report.

    ``run_fn`` (default :func:`rocky7.harness.run.run_mission`) must be picklable (a module-level
    function).  ``retry_errors`` runs again the runs recorded with status ``error``.  The table and
    the report hold every run recorded in the folder (a folder can grow: more seeds, more terrains).
    ``figures``: ``"report"`` - the simulator's runs record what their pictures need and the report draws
    them (rocky7/draw/recorded.py); ``"runs"`` - each run draws its own.
    """
    if figures not in ("report", "runs"):
        raise ValueError(f"figures must be 'report' or 'runs', not {figures!r}")
    say = log or (lambda msg: print(msg, file=sys.stderr))
    out = Path(out_dir)
    fn = run_fn if run_fn is not None else _default_run_fn(figures)
    specs = plan.specs()
    with R.ResultsLog(out / R.JSONL_NAME) as rlog:
        _check_table_kept(out / R.CSV_NAME, rlog)
        if retry_errors:
            kept = [r for r in rlog.rows if r.get("status") != STATUS_ERROR]
            if len(kept) != len(rlog.rows):
                _rewrite_log(rlog, kept)
        done = {R.run_key(r) for r in rlog.rows}
        names = plan.folder_names(_taken_folders(rlog.rows))
        # run the runs of one terrain and seed one after another, every mission on it: the first generates the
        # terrain and the rest read it back from the terrain cache, however many terrains and seeds the batch
        # has (in the table's order, mission by mission, a batch of more terrains and seeds than the cache
        # holds, 62 MarsYards at its default 1000 MB, generated every run's terrain again)
        todo = sorted((sp for sp in specs if spec_key(sp) not in done), key=run_order)
        skipped = len(specs) - len(todo)
        code = code_version()
        before, earlier = manifest_code(out)
        if skipped and before is not None and before != code:
            say(f"batch: the {skipped} runs of it already in {out} were made by {describe_code(before)}; this is "
                f"{describe_code(code)}: the table will hold runs of both (use a new --out to keep them apart)")
            earlier = [c for c in earlier if c != code] + ([before] if before not in earlier else [])
        _write_manifest(out, plan, code, earlier)
        workers = 0 if scheduler else min(jobs or default_jobs(), max(1, len(todo)))
        where = f"Dask scheduler {scheduler}" if scheduler else f"{workers} worker process{'es' * (workers != 1)}"
        say(f"batch: {len(specs)} runs ({skipped} already done, {len(todo)} to run) on {where} -> {out}")
        wanted = {spec_key(s) for s in specs}
        tally = Counter(r.get("status") for r in rlog.rows if R.run_key(r) in wanted)
        bar = _progress_bar(len(todo), progress)

        def record(row: dict[str, Any]) -> None:
            rlog.append(row)
            tally[row["status"]] += 1
            bar.update(1)
            bar.set_postfix_str(f"failed {tally[STATUS_FAILED]}, error {tally[STATUS_ERROR]}", refresh=False)

        if todo and not scheduler and run_fn is None:
            # the compiled kernels, here and now: a machine's first batch compiles them once, says so, and
            # the workers (forked from a server that loads them: _pool) find them in numba's cache
            from rocky7.cache_files import compile_note, load_kernels

            for k in load_kernels():
                say(compile_note(k))
        runs_root = out.resolve() / R.RUNS_DIR  # absolute: a Dask worker may have another working folder
        jobs_list = [(sp, str(runs_root / names[sp]), f"{R.RUNS_DIR}/{names[sp]}") for sp in todo]
        try:
            if not todo:
                pass
            elif scheduler:
                _run_dask(scheduler, jobs_list, fn, record)
            else:
                _run_local(workers, jobs_list, fn, record)
        except KeyboardInterrupt:
            bar.close()
            say(f"batch: interrupted; {len(rlog.rows)} runs are recorded in {rlog.path}; "
                "run the same command again to run the rest")
            raise
        finally:
            bar.close()
        table = R.rows_to_frame(rlog.rows)
    csv = R.write_table(table, out / R.CSV_NAME)
    counts = {k: int(v) for k, v in table["status"].value_counts().sort_index().items()}
    index = None
    if report:
        from rocky7.harness.report import write_report

        index = write_report(table, out / "report", batch_dir=out, source=csv,
                             jobs=workers if workers else default_jobs())
    return BatchOutcome(out_dir=out, table=table, results_csv=csv, report_index=index, ran=len(todo),
                        skipped=skipped, counts=counts)


def _check_table_kept(csv: Path, rlog: R.ResultsLog) -> None:
    """The batch writes results.csv again from results.jsonl: a table holding runs the log does not (the log
    deleted, or only the table copied into the folder) would lose them, so that is refused.  A table that
    cannot be read is written again (the log is the record), and so are its ``error`` rows (``--retry-errors``
    takes them out of the log before it runs them again: one interrupted leaves them in the table only)."""
    if not csv.is_file():
        return
    try:
        table = R.read_results(csv)
    except UserError:
        return
    logged = {R.run_key(r) for r in rlog.rows}
    lost = [r for r in table.to_dict("records") if r.get("status") != STATUS_ERROR
            and R.run_key({k: "" if R._missing(v) else v for k, v in r.items()}) not in logged]
    if lost:
        raise UserError(f"{csv}: holds {len(lost)} run{'s' * (len(lost) != 1)} that {rlog.path}, the batch's log, does "
                        "not; writing the table again from the log would lose them",
                        hint="restore results.jsonl, move results.csv out of the folder, or give another --out")


def _taken_folders(rows: Iterable[Mapping[str, Any]]) -> dict[str, tuple]:
    """The run folder names the recorded rows hold (``runs/NAME`` -> NAME), each with its run's key."""
    taken: dict[str, tuple] = {}
    for r in rows:
        rel = r.get("run_dir")
        if isinstance(rel, str) and rel:
            try:
                taken.setdefault(PurePosixPath(rel).name, R.run_key(r))
            except (KeyError, TypeError, ValueError):  # a row without its key: it claims no folder
                continue
    return taken


def run_order(spec: RunSpec) -> tuple:
    """The order in which a batch hands its runs out: terrain and seed first, so that the runs sharing a
    terrain are neighbours (``run_batch``); the table keeps ``BatchPlan.specs``' order."""
    return (spec.terrain is None, spec.terrain or "", spec.seed is None, spec.seed or 0, spec.perception,
            spec.mission)


def _rewrite_log(rlog: R.ResultsLog, rows: list[dict[str, Any]]) -> None:
    fh = rlog._fh  # noqa: SLF001 - the log's own handle, under its lock
    fh.seek(0)
    fh.truncate(0)
    fh.flush()
    rlog.rows = []
    for r in rows:
        rlog.append(r)


def _source_root() -> Path:
    """The folder this rocky7 package and its dsl are in (a checkout's root, or site-packages)."""
    return Path(__file__).resolve().parents[2]


def code_version() -> dict[str, Any]:
    """The code a batch runs: the installed package's version and, when this rocky7 is a git checkout's, its commit
    and whether the checkout's rocky7/ or dsl/ differ from it (None where that cannot be told)."""
    import subprocess
    from importlib import metadata

    try:
        version: str | None = metadata.version("rocky7")
    except metadata.PackageNotFoundError:
        version = None
    here = _source_root()
    commit: str | None = None
    modified: bool | None = None
    try:
        top = subprocess.run(["git", "-C", str(here), "rev-parse", "--show-toplevel", "HEAD"], capture_output=True,
                             text=True, timeout=20)
        words = top.stdout.split()
        if top.returncode == 0 and len(words) == 2 and Path(words[0]).resolve() == here:
            commit = words[1]
            st = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no", "--",
                                 "rocky7", "dsl"], capture_output=True, text=True, timeout=20)
            modified = bool(st.stdout.strip()) if st.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        pass
    return {"version": version, "commit": commit, "modified": modified}


def describe_code(code: dict[str, Any]) -> str:
    """``code_version``'s answer in words: "rocky7 0.1.0 (commit 1a2b3c4d, with changes)"."""
    out = f"rocky7 {code.get('version') or '(version unknown)'}"
    if code.get("commit"):
        out += f" (commit {str(code['commit'])[:8]}{', with changes' if code.get('modified') else ''})"
    return out


def manifest_code(out: Path) -> tuple[dict[str, Any] | None, list[dict[str, Any]]]:
    """The ``code`` the last batch in ``out`` recorded in its batch.json (None when there is none: no earlier batch,
    one from before the record, or a file that is not a batch's, which is written anew), and the other code whose
    runs the folder holds (``earlier_code``: a batch resumed with other code)."""
    import json

    try:
        doc = json.loads((out / "batch.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None, []
    if not isinstance(doc, dict):
        return None, []
    code, earlier = doc.get("code"), doc.get("earlier_code")
    earlier = [c for c in earlier if isinstance(c, dict)] if isinstance(earlier, list) else []
    return (code if isinstance(code, dict) else None), earlier


def _write_manifest(out: Path, plan: BatchPlan, code: dict[str, Any], earlier: list[dict[str, Any]]) -> None:
    import json

    doc = {"schema": "rocky7.batch/1", "missions": list(plan.missions), "terrains": list(plan.terrains),
           "seeds": list(plan.seeds), "perception": plan.perception, "time_limit_s": plan.time_limit,
           "command": sys.argv[:], "code": code, "earlier_code": earlier}
    (out / "batch.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


def _progress_bar(total: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc="runs", unit="run", file=sys.stderr, disable=not enabled or total == 0,
                dynamic_ncols=True, smoothing=0.1)


Job = tuple[RunSpec, str, str]  # spec, absolute run folder, folder relative to the batch folder


def _shadowed_here() -> bool:
    """True when the working directory holds a ``rocky7`` or ``dsl`` package other than the one running (another
    checkout, say).  Python 3.11's fork server starts with the working directory first on its path and does not
    take the parent's (CPython gh-117378, fixed in later 3.12 and 3.13 releases): what it preloads would come from
    there, and every worker would run that code.  The pool then preloads nothing: a worker imports after it has
    the parent's path."""
    here = _source_root()
    cwd = Path.cwd().resolve()
    return cwd != here and any((cwd / name / "__init__.py").is_file() for name in ("rocky7", "dsl"))


def _pool(workers: int, fn: RunFn | None = None) -> Any:
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    ctx = mp.get_context(method)
    if method == "forkserver" and not _shadowed_here():
        # The fork server imports the harness and the run function's module once; every worker forked
        # from it starts with them loaded (a module that fails to import there is simply skipped).
        mods = ["rocky7.harness.batch"]
        mod = getattr(fn, "__module__", None)
        if mod and mod != "__main__":
            mods.append(mod)
        if mod == "rocky7.harness.run":  # the simulator: numba and its kernels, once for all workers
            from rocky7.cache_files import KERNEL_MODULES

            mods.extend(KERNEL_MODULES)
        ctx.set_forkserver_preload(mods)
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init,
                               initargs=(default_jobs() // max(1, workers),))


def _kill_pool(pool: Any) -> None:
    # Python 3.11 has no ProcessPoolExecutor.terminate_workers(): end the workers this pool started.
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(Exception):
            proc.terminate()
    pool.shutdown(wait=False, cancel_futures=True)


def _run_local(workers: int, jobs: Sequence[Job], fn: RunFn, record: Callable[[dict[str, Any]], None]) -> None:
    """Run ``jobs`` on a local process pool; a worker that dies breaks the pool: its runs are
    re-run one at a time in a fresh pool, and the one that kills its worker again is an ``error`` row."""
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    pending: deque[Job] = deque(jobs)
    isolate: deque[Job] = deque()  # suspects of a broken pool, each run alone
    inflight: dict[Any, tuple[Job, bool]] = {}
    pool = _pool(workers, fn)
    try:
        while pending or isolate or inflight:
            if isolate:
                if not inflight:
                    job = isolate.popleft()
                    inflight[pool.submit(execute_run, *job, fn)] = (job, True)
            else:
                while pending and len(inflight) < 2 * workers:
                    job = pending.popleft()
                    inflight[pool.submit(execute_run, *job, fn)] = (job, False)
            done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
            broken: list[tuple[Job, bool]] = []
            for fut in done:
                job, alone = inflight.pop(fut)
                try:
                    record(fut.result())
                except BrokenProcessPool:
                    broken.append((job, alone))
                except Exception as err:  # noqa: BLE001 - e.g. an unpicklable result
                    record(_parent_error(job, f"the harness could not collect the run: {type(err).__name__}: {err}"))
            if broken:
                broken += list(inflight.values())
                inflight.clear()
                _kill_pool(pool)
                pool = _pool(workers, fn)
                for job, alone in broken:
                    if alone:
                        record(_parent_error(job, "the worker process died during this run "
                                                  "(a crash in native code, or killed, e.g. out of memory)"))
                    else:
                        isolate.append(job)
    except BaseException:
        _kill_pool(pool)
        raise
    pool.shutdown(wait=True)


def _parent_error(job: Job, reason: str) -> dict[str, Any]:
    spec, run_path, rel = job
    _write_error(Path(run_path), reason)
    s = error_summary(spec, reason, rel)
    _write_summary(Path(run_path), s)
    return s.to_row()


def _probe(address: str) -> None:
    """Fail at once, clearly, when nothing listens at a tcp:// scheduler address (Client would wait its timeout)."""
    import socket
    from urllib.parse import urlsplit

    u = urlsplit(address if "://" in address else f"tcp://{address}")
    if u.scheme not in ("tcp", "tls"):
        return  # inproc:// and others: let dask judge
    try:
        host, port = u.hostname, u.port
    except ValueError:
        host, port = None, None
    if not host or not port:
        raise UserError(f"--scheduler {address}: expected tcp://HOST:PORT")
    try:
        socket.create_connection((host, port), timeout=5).close()
    except OSError as err:
        raise UserError(f"cannot reach the Dask scheduler at {address}: {err.strerror or err}",
                        hint="start one with `dask scheduler` and `dask worker ADDRESS`, or leave out --scheduler") \
            from None


def _run_dask(address: str, jobs: Sequence[Job], fn: RunFn, record: Callable[[dict[str, Any]], None]) -> None:
    """The same :func:`execute_run` on an existing Dask distributed cluster.  Its workers must see the
    mission files (relative to their working folder) and the batch folder (absolute) at the same
    paths as this process: a shared file system, or the same machine.  Rows come back here."""
    import uuid

    try:
        from dask.distributed import Client, as_completed
    except ImportError as err:  # pragma: no cover - a dependency
        raise UserError(f"--scheduler needs dask.distributed: {err}") from None
    _probe(address)
    try:
        client = Client(address, timeout="15s")
    except (OSError, TimeoutError, ValueError) as err:
        raise UserError(f"cannot reach the Dask scheduler at {address}: {err}",
                        hint="start one with `dask scheduler` and `dask worker ADDRESS`, or leave out --scheduler") \
            from None
    try:
        tag = uuid.uuid4().hex[:8]
        futs = {}
        for job in jobs:
            f = client.submit(execute_run, *job, fn, key=f"rocky7-run-{Path(job[1]).name}-{tag}", pure=False)
            futs[f] = job
        for fut in as_completed(list(futs)):
            try:
                record(fut.result())
            except Exception as err:  # noqa: BLE001 - e.g. KilledWorker: the worker died running it
                record(_parent_error(futs[fut], f"the Dask worker failed: {type(err).__name__}: {err}"[:300]))
    except BaseException:
        with contextlib.suppress(Exception):
            client.cancel(list(futs))
        raise
    finally:
        client.close()
