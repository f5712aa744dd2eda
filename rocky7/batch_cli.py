"""``rocky7 batch``, ``rocky7 report``, ``rocky7 compare``: batch evaluation and its HTML reports.

Nothing heavy at module level (``rocky7 check`` must start fast): pandas, matplotlib, dask are
imported inside the ``run_*`` functions.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from rocky7.cli_args import jobs_type
from rocky7.errors import UserError

BATCH_EXAMPLES = """\
examples:
  rocky7 batch missions/dig.r7 --terrains mars_nominal,vl1,vl2 --seeds 0-49
  rocky7 batch missions/*.r7 --seeds 0-9 --perception oracle --out reports/oracle
  rocky7 batch missions/dig.r7 --seeds 0-99 --scheduler tcp://10.0.0.5:8786

Runs every mission x terrain x seed and writes into the --out folder:
  results.jsonl   one row per run, appended (and fsync'ed) as each run ends
  results.csv     the final table, sorted by mission, terrain, seed
  runs/NAME/      each run's folder (summary.json, events.jsonl, trajectory.png, error.log, ...)
  report/index.html   the HTML report (also: rocky7 report OUT)
  batch.json      the plan, the command and the code that ran it (version; git commit when a checkout's)
Interrupted (Ctrl-C, a kill, a crash)? Run the same command again: only the missing runs run
(if other code made the runs already there, the command says so: the table then holds both).
A run that crashes or exceeds --time-limit is recorded with status "error" (traceback in its
error.log) and the batch goes on.  With --scheduler the runs go to a Dask cluster: its workers
need rocky7 installed and must see the mission files (relative paths are taken from the worker's
working folder: start `dask worker` in the same folder) and the --out folder at the same paths,
e.g. on a shared file system; the rows come back to this command, which writes the table.

exit status: 0 every run ended (success or failed), 1 bad input or some run has status error,
2 usage error, 130 interrupted
"""

REPORT_EXAMPLES = """\
examples:
  rocky7 report reports/dig                  writes reports/dig/report/index.html
  rocky7 report reports/dig/results.csv -o /tmp/dig-report
"""

COMPARE_EXAMPLES = """\
examples:
  rocky7 compare reports/stereo reports/oracle
  rocky7 compare old/results.csv new/results.csv -o reports/old-vs-new

A difference is marked * when the two 95 % intervals do not overlap (Wilson score intervals for
success rates, Student-t intervals of the mean for metrics).
"""


def _seeds(text: str) -> list[int]:
    from rocky7.harness.batch import parse_seeds

    try:
        return parse_seeds(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(f"{err}; write seeds as N, A-B or a comma list such as 0-9,20,30-39") \
            from None


MAX_TIME_LIMIT_S = 1e9  # [s] about 31 years: the run's alarm (setitimer, a timer thread) takes no more than ~9.2e9 s


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    if not v <= MAX_TIME_LIMIT_S:  # inf, 1e300: the run's alarm cannot be set, so every run would end as error
        raise argparse.ArgumentTypeError(f"must be at most {MAX_TIME_LIMIT_S:.0e} seconds, got {text!r}; "
                                         "leave --time-limit out for no limit")
    return v


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("batch", help="run missions x terrain types x seeds in parallel, write a table and a report",
                       description="Run every combination of missions, terrain types and seeds, in local worker "
                       "processes or on a Dask cluster; one row per run, resumable, then an HTML report.",
                       epilog=BATCH_EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("missions", nargs="+", metavar="MISSION", help="mission files (.r7)")
    p.add_argument("--terrains", default="mars_nominal,vl1,vl2", metavar="A,B,...",
                   help="terrain names (from terrains/) or terrain files, comma separated (default mars_nominal,vl1,vl2)")
    p.add_argument("--seeds", type=_seeds, default="0-9", metavar="SEEDS",
                   help="seeds: N, A-B, or a comma list (default 0-9)")
    p.add_argument("--jobs", "-j", type=jobs_type, default=None, metavar="N",
                   help="local worker processes (default: all cores; at most 4 a core)")
    p.add_argument("--out", "-o", default=None, metavar="DIR",
                   help="batch folder (default reports/batch-MISSION for one mission, reports/batch otherwise)")
    p.add_argument("--perception", choices=("stereo", "oracle"), default="stereo",
                   help="stereo vision (default) or oracle: ground-truth hazards, for comparison only")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on this Dask distributed scheduler instead of local processes")
    p.add_argument("--time-limit", type=_positive, default=None, metavar="S",
                   help="wall-time limit of one run in seconds (a run over it is recorded as error)")
    p.add_argument("--retry-errors", action="store_true", help="run again the runs recorded with status error")
    p.add_argument("--no-report", action="store_true", help="write the table only")
    p.add_argument("--figures", choices=("report", "runs"), default="report",
                   help="report (default): each run records what its pictures need and the report draws them "
                   "(`rocky7 figures RUN_DIR` draws them into a run folder); runs: each run draws its own")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=run_batch_cmd)

    r = sub.add_parser("report", help="write the HTML report of a batch",
                       description="Write a self-contained HTML report (overview, failures, metrics, a page per run) "
                       "of a batch folder or results file.",
                       epilog=REPORT_EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    r.add_argument("results", metavar="RESULTS", help="batch folder, results.csv or results.jsonl")
    r.add_argument("-o", "--out", default=None, metavar="DIR", help="report folder (default: BATCH/report)")
    r.add_argument("--jobs", "-j", type=jobs_type, default=None, metavar="N",
                   help="processes drawing the runs' recorded pictures (default: all cores; at most 4 a core)")
    r.set_defaults(func=run_report_cmd)

    c = sub.add_parser("compare", help="two batches side by side, differences beyond their 95 %% intervals marked",
                       description="Compare two batches (e.g. stereo vs oracle perception, or two versions of the "
                       "code) per mission and terrain.",
                       epilog=COMPARE_EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("a", metavar="A", help="first batch folder or results file")
    c.add_argument("b", metavar="B", help="second batch folder or results file")
    c.add_argument("-o", "--out", default=None, metavar="DIR", help="folder of compare.html (default reports/compare)")
    c.add_argument("--label-a", default=None, help="name of A in the report")
    c.add_argument("--label-b", default=None, help="name of B in the report")
    c.set_defaults(func=run_compare_cmd)


def run_batch_cmd(args: argparse.Namespace) -> int:
    import signal

    from rocky7.harness.batch import BatchPlan, check_missions, check_terrains, parse_seeds, run_batch

    seeds = args.seeds if isinstance(args.seeds, list) else parse_seeds(args.seeds)
    terrains = check_terrains(args.terrains.split(","))
    from rocky7.safe_io import MAX_TERRAIN_FILE_BYTES, read_input
    from rocky7.world.terrain_file import read_terrain_file, resolve_terrain

    for t in terrains:  # every terrain file read safely and validated before any run starts
        path = resolve_terrain(t)
        read_input(path, MAX_TERRAIN_FILE_BYTES, "terrain")
        read_terrain_file(path)
    missions = check_missions(args.missions)
    if args.out:
        out = Path(args.out)
    elif len(missions) == 1:
        out = Path("reports") / f"batch-{Path(missions[0]).stem}"
    else:
        out = Path("reports") / "batch"
    from rocky7.cli_args import check_output_folder

    check_output_folder(out, "--out")
    plan = BatchPlan(missions=tuple(missions), terrains=tuple(terrains), seeds=tuple(seeds),
                     perception=args.perception, time_limit=args.time_limit)

    def on_term(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)  # a polite kill stops like Ctrl-C: recorded rows stay, workers end
    outcome = run_batch(plan, out, jobs=args.jobs, scheduler=args.scheduler, progress=not args.quiet,
                        report=not args.no_report, retry_errors=args.retry_errors, figures=args.figures)
    c = outcome.counts
    print(f"batch: {len(outcome.table)} runs: {c.get('success', 0)} success, {c.get('failed', 0)} failed, "
          f"{c.get('error', 0)} error ({outcome.ran} run now, {outcome.skipped} from before)")
    _print_failures(outcome.table)
    print(f"wrote {outcome.results_csv}")
    if outcome.report_index is not None:
        print(f"wrote {outcome.report_index}")
    if c.get("error", 0):
        print("rocky7: some runs ended with status error (see their error.log)", file=sys.stderr)
        return 1
    return 0


def _print_failures(table: Any) -> None:
    """The success rate over the runs whose plan is feasible beside the raw one, and the failure categories."""
    from rocky7.harness import stats as S

    if table is None or len(table) == 0:
        return
    r = S.overall_rates(table)
    if r["success"] + r["failed"]:
        print(f"success: {r['success']}/{r['success'] + r['failed']} runs, {r['success_rate']:.0%}; over the "
              f"{r['feasible']} whose plan is feasible on their seed: {r['feasible_rate']:.0%}"
              if r["feasible"] else f"success: {r['success']}/{r['success'] + r['failed']} runs; no plan was feasible")
    cats = S.category_counts(table)
    if cats:
        print("failures by category: " + ", ".join(f"{c} {n}" for c, n in cats))


def run_report_cmd(args: argparse.Namespace) -> int:
    from rocky7.harness import results as R
    from rocky7.harness.report import write_report

    from rocky7.harness.batch import default_jobs

    src = R.resolve_results(args.results)
    out = Path(args.out) if args.out else src.parent / "report"
    index = write_report(src, out, jobs=args.jobs or default_jobs())
    print(f"wrote {index}")
    return 0


def run_compare_cmd(args: argparse.Namespace) -> int:
    from rocky7.harness.compare import format_compare, write_compare

    out = Path(args.out) if args.out else Path("reports") / "compare"
    path, succ, _mets = write_compare(args.a, args.b, out, label_a=args.label_a, label_b=args.label_b)
    sys.stdout.write(format_compare(succ, args.label_a or "A", args.label_b or "B"))
    print("* : the 95 % Wilson intervals do not overlap")
    print(f"wrote {path}")
    return 0
