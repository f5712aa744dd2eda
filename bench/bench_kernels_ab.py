"""A/B of two checkouts of rocky7 on this machine: the 30-run batch of issue 15 (the five shipped missions
x mars_nominal, vl1, vl2 x seeds 0-1, stereo, 2 workers, report included), alternating (A B B A A B ...)
so that both see the same load; and optionally ``rocky7 run missions/dig.r7`` the same way.

    .venv/bin/python bench/bench_kernels_ab.py OLD_TREE NEW_TREE [--rounds 2] [--runs 0]

Both trees run with this interpreter (PYTHONPATH = the tree) and one cache root of their own
(``--cache``; the terrain cache keys differ between the trees' sources, the kernel caches are apart:
the old tree's in ``kernels/``, numba's in ``numba/``).  One untimed warm-up batch per tree
(tests/data/missions/batch_short.r7 on the same terrains and seeds) fills the terrain and kernel
caches first, so every timed batch is a later one on a warm machine.  Prints each batch's wall time
and the 1-minute load before it, the medians and their ratio, and whether both trees' results tables
agree (every column but the wall times).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BATCH = ["batch", "missions/dig.r7", "missions/marsyard_tour.r7", "missions/sample_return.r7",
         "missions/seismometer.r7", "missions/spectro_survey.r7", "--terrains", "mars_nominal,vl1,vl2",
         "--seeds", "0-1", "--jobs", "2", "--quiet"]
WARM = ["batch", "tests/data/missions/batch_short.r7", "--terrains", "mars_nominal,vl1,vl2", "--seeds", "0-1",
        "--jobs", "2", "--quiet", "--no-report"]
RUN = ["run", "missions/dig.r7", "--no-progress"]
MAIN = "import sys; from rocky7.cli import main; sys.exit(main())"


def _cmd(tree: Path, args: list[str], out: Path, cache: Path) -> float:
    env = dict(os.environ, PYTHONPATH=str(tree), ROCKY7_CACHE_DIR=str(cache))
    env.pop("NUMBA_CACHE_DIR", None)
    env.pop("ROCKY7_TERRAIN_CACHE", None)
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", MAIN, *args, "--out", str(out)], cwd=tree, env=env,
                       capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if p.returncode not in (0, 1):
        raise SystemExit(f"{tree}: {' '.join(args)} failed ({p.returncode}):\n{p.stderr[-3000:]}")
    if p.stderr.strip():
        print(f"  [{tree.name}] {p.stderr.strip().splitlines()[-1][:200]}", flush=True)
    return dt


def _table(out: Path):
    import pandas as pd

    t = pd.read_csv(out / "results.csv")
    drop = [c for c in t.columns if "wall" in c or c in ("run_dir",)]
    return t.drop(columns=drop).sort_values(["mission", "terrain", "seed"]).reset_index(drop=True)


def compare_tables(old: Path, new: Path) -> bool:
    """Whether two batch folders' results tables agree in every column but the wall times (printed)."""
    a, b = _table(old), _table(new)
    same = a.equals(b)
    print(f"results tables (all columns but wall times) identical: {same}", flush=True)
    if not same and a.shape == b.shape:
        diff = (a != b) & ~(a.isna() & b.isna())
        print("differing columns:", sorted(a.columns[diff.any(axis=0)].tolist()), flush=True)
    return same


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--runs", type=int, default=0, help="rounds of `rocky7 run missions/dig.r7` after the batches")
    ap.add_argument("--no-warm-up", action="store_true", help="the caches are warm already")
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "rocky7-bench-ab-cache")
    args = ap.parse_args()
    trees = {"old": args.old.resolve(), "new": args.new.resolve()}
    work = Path(tempfile.mkdtemp(prefix="bench-ab-"))
    print(f"machine: {os.cpu_count()} CPUs; load at start {os.getloadavg()}; work in {work}", flush=True)
    for name, tree in trees.items() if not args.no_warm_up else ():
        dt = _cmd(tree, WARM, work / f"warm-{name}", args.cache)
        print(f"warm-up {name}: {dt:.1f} s", flush=True)
    times: dict[str, list[float]] = {"old": [], "new": []}
    loads: dict[str, list[float]] = {"old": [], "new": []}
    last: dict[str, Path] = {}
    for r in range(args.rounds):
        order = ("old", "new") if r % 2 == 0 else ("new", "old")
        for name in order:
            out = work / f"{name}-{r}"
            loads[name].append(os.getloadavg()[0])
            dt = _cmd(trees[name], BATCH, out, args.cache)
            times[name].append(dt)
            last[name] = out
            print(f"round {r} {name}: {dt:.1f} s (load before {loads[name][-1]:.1f})", flush=True)
    if args.rounds:
        mo, mn = statistics.median(times["old"]), statistics.median(times["new"])
        print(f"batch: old {[round(t, 1) for t in times['old']]} s, new {[round(t, 1) for t in times['new']]} s; "
              f"medians {mo:.1f} / {mn:.1f} s -> new/old {mn / mo:.3f}", flush=True)
        compare_tables(last["old"], last["new"])
    if args.runs:
        rt: dict[str, list[float]] = {"old": [], "new": []}
        for r in range(args.runs):
            for name in (("old", "new") if r % 2 == 0 else ("new", "old")):
                rt[name].append(_cmd(trees[name], RUN, work / f"run-{name}-{r}", args.cache))
        print(f"rocky7 run missions/dig.r7: old {[round(t, 2) for t in rt['old']]} s, new "
              f"{[round(t, 2) for t in rt['new']]} s; medians {statistics.median(rt['old']):.2f} / "
              f"{statistics.median(rt['new']):.2f} s", flush=True)
    print(f"load at end {os.getloadavg()}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
