"""Batch harness benchmark: the 60-run batch of two source trees side by side (issue 17), and the harness's
own figures (speed-up of 2 workers over 1, cost per run, runs per minute of the default missions).

    .venv/bin/python bench/bench_batch.py --ab OLD_TREE [--new NEW_TREE] [--repeat 2] [--out bench/RESULTS-batch-ab.md]
    .venv/bin/python bench/bench_batch.py            # the harness's figures (about 6 minutes on 2 cores)
    .venv/bin/python bench/bench_batch.py --quick    # fewer repeats, no default-missions batch

A/B (``--ab``): OLD_TREE is a checkout of the commit to compare with (``git worktree add --detach
/tmp/old 2cfbc73``); NEW_TREE defaults to this repository.  Each side runs the exact command
``rocky7 batch missions/*.r7 --terrains mars_nominal,vl1,vl2 --seeds 0-3 --jobs 2`` (stereo; its report
included) with this interpreter and ``PYTHONPATH=TREE`` in that tree, the sides alternating (old, new, old,
new, ...) on warm caches (every terrain and seed generated and the kernels compiled by an untimed pass of
each side first); runs per minute and the real-time factor per core (simulated seconds of all runs / (wall x
2)), medians, new / old.  Then one run (``run_mission`` of missions/dig.r7, mars_nominal seed 7, in a warm
process: a second run after a first, as in a batch worker; its figures as a batch makes them) of each side
under cProfile, its own time grouped by area: render, match, draw, physics, executive, io, other.

Report A/B (``--report-ab OLD_TREE``): the 60-run batch run once by NEW_TREE without its report, then
``rocky7 report`` of it by each tree in turn (its pictures drawn anew each time: a fresh report folder),
alternating; medians of the wall time and the report folders compared file by file (a report of the same
runs must be the same bytes).

1. overhead: a trivial run function (returns a RunSummary at once) through ``run_batch`` on one
   worker process, against calling it directly in a loop; (batch - direct) / runs, pool start-up
   included, and the steady state (first row to last row) apart.
2. speed-up: the same real batch (tests/data/missions/batch_short.r7, oracle perception, 3
   terrains x 8 seeds) on 1 and on 2 workers, alternated (1, 2, 1, 2, ...) so that both see the
   same machine load; medians and the ratio of medians.
3. throughput: missions/*.r7 (stereo perception) on mars_nominal, vl1, vl2, seed 0, all cores:
   runs per minute.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rocky7.harness.batch import BatchPlan, default_jobs, run_batch  # noqa: E402
from rocky7.harness.summary import RunSpec, RunSummary  # noqa: E402


def trivial(spec: RunSpec, out_dir: Path | None) -> RunSummary:
    """No simulation at all: what is left is the harness."""
    return RunSummary(mission=spec.mission, terrain=str(spec.terrain), seed=int(spec.seed or 0),
                      perception=spec.perception, status="success")


def sleeper(spec: RunSpec, out_dir: Path | None) -> RunSummary:
    """0.25 s of waiting, no CPU: a speed-up limited only by the harness's scheduling."""
    time.sleep(0.25)
    return trivial(spec, out_dir)


def _batch_time(plan: BatchPlan, jobs: int, run_fn=None) -> tuple[float, object]:
    with tempfile.TemporaryDirectory(prefix="bench-batch-") as d:
        t0 = time.perf_counter()
        o = run_batch(plan, Path(d) / "b", jobs=jobs, run_fn=run_fn, progress=False, report=False,
                      log=lambda m: None)
        return time.perf_counter() - t0, o


def overhead(n: int, repeats: int) -> dict:
    plan = BatchPlan(missions=("m.r7",), terrains=("vl1",), seeds=tuple(range(n)), perception="oracle")
    specs = plan.specs()
    direct, batch = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            for sp in specs:
                run_dir = Path(d) / f"r{sp.seed}"
                trivial(sp, run_dir)
            direct.append(time.perf_counter() - t0)
        batch.append(_batch_time(plan, 1, trivial)[0])
    # steady state: a batch of 2n minus a batch of n removes pool start-up and the final table
    plan2 = BatchPlan(missions=("m.r7",), terrains=("vl1",), seeds=tuple(range(2 * n)), perception="oracle")
    big = [_batch_time(plan2, 1, trivial)[0] for _ in range(repeats)]
    d_med, b_med, big_med = statistics.median(direct), statistics.median(batch), statistics.median(big)
    return {"runs": n, "direct_s": d_med, "batch_s": b_med, "per_run_ms": 1000 * (b_med - d_med) / n,
            "steady_per_run_ms": 1000 * (big_med - b_med) / n}


def speedup(repeats: int) -> dict:
    plan = BatchPlan(missions=("tests/data/missions/batch_short.r7",), terrains=("mars_nominal", "vl1", "vl2"),
                     seeds=tuple(range(8)), perception="oracle")
    one, two, occ, loads = [], [], [], []
    for _ in range(repeats):
        for jobs, into in ((1, one), (2, two)):
            loads.append(os.getloadavg()[0])
            t, o = _batch_time(plan, jobs)
            into.append(t)
            if jobs == 2:  # busy workers: the runs' own wall times over the batch's (2.0 = both always busy)
                occ.append(float(o.table["wall_time_s"].sum()) / t)
    sleepy = BatchPlan(missions=("m.r7",), terrains=("vl1",), seeds=tuple(range(16)), perception="oracle")
    s1 = [_batch_time(sleepy, 1, sleeper)[0] for _ in range(repeats)]
    s2 = [_batch_time(sleepy, 2, sleeper)[0] for _ in range(repeats)]
    return {"runs": len(plan.specs()), "one_s": one, "two_s": two,
            "speedup": statistics.median(one) / statistics.median(two), "speedup_min": min(one) / min(two),
            "occupancy": occ, "loads": loads,
            "sleep_speedup": statistics.median(s1) / statistics.median(s2), "sleep_one_s": s1, "sleep_two_s": s2}


def throughput() -> dict:
    missions = tuple(sorted(str(p.relative_to(ROOT)) for p in (ROOT / "missions").glob("*.r7")))
    plan = BatchPlan(missions=missions, terrains=("mars_nominal", "vl1", "vl2"), seeds=(0,), perception="stereo")
    t, o = _batch_time(plan, default_jobs())
    return {"runs": len(plan.specs()), "seconds": t, "runs_per_min": 60 * len(plan.specs()) / t,
            "jobs": default_jobs(), "counts": o.counts, "missions": missions}


# ----------------------------------------------------------------------------------------------- A/B

AB_TERRAINS = "mars_nominal,vl1,vl2"
AB_SEEDS = "0-3"
AB_JOBS = 2

_WARM = """
import glob, sys
from dsl.compiler import compile_file
from rocky7.world.terrain import load_terrain
from rocky7.cache_files import load_kernels
list(load_kernels())
seen = set()
for m in sorted(glob.glob("missions/*.r7")):
    s = compile_file(m).queue.settings
    for t in "%s".split(","):
        for seed in range(4):
            key = (t, seed, tuple(s.lander), tuple(s.start))
            if key not in seen:
                seen.add(key)
                load_terrain(t, seed, lander=s.lander, start=s.start)
print(len(seen))
""" % AB_TERRAINS

# cProfile of one warm run_mission, its own time grouped by the file each function is in
_PROFILE = """
import cProfile, json, pstats, sys, tempfile
from pathlib import Path
import rocky7.harness.run as H
from rocky7.harness.summary import RunSpec
fn = getattr(H, "run_mission_recorded", H.run_mission)  # the figures as a batch makes them
spec = RunSpec("missions/dig.r7", terrain="mars_nominal", seed=7)
with tempfile.TemporaryDirectory() as d:
    fn(spec, Path(d) / "first")
    prof = cProfile.Profile()
    prof.enable()
    s = fn(spec, Path(d) / "second")
    prof.disable()
areas = {"render": ("rocky7/world/camera", "rocky7/world/raster", "rocky7/world/render"),
         "match": ("rocky7/rover/vision/",),
         "draw": ("matplotlib/", "rocky7/draw/", "PIL/", "kiwisolver", "fontTools"),
         "physics": ("pymunk", "rocky7/world/sim", "rocky7/world/chassis", "rocky7/rover/chassis",
                     "rocky7/rover/vehicle", "rocky7/hardware/"),
         "executive": ("rocky7/rover/", "dsl/"),
         "io": ("json/", "csv", "numpy/lib/_npyio", "zipfile", "rocky7/harness/run.py", "{built-in method io.open}",
                "{method 'write' of", "{method 'flush' of", "{built-in method posix."),
         }
out = {k: 0.0 for k in (*areas, "other")}
for (f, _, name), (cc, nc, tt, ct, callers) in pstats.Stats(prof).stats.items():
    where = f + ":" + name if f != "~" else name
    for k, pats in areas.items():
        if any(p in where for p in pats):
            out[k] += tt
            break
    else:
        out["other"] += tt
out["total"] = sum(out.values())
out["sim_time_s"] = s.sim_time_s
out["wall_time_s"] = s.wall_time_s
print(json.dumps(out))
"""


def _side_env(tree: Path, cache: str) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(tree), "ROCKY7_CACHE_DIR": cache, "ROCKY7_TERRAIN_CACHE": "on",
            "OPENBLAS_NUM_THREADS": "1"}


def _batch_cmd(tree: Path, out: Path, *extra: str) -> list[str]:
    """The A/B's 60-run batch (every mission of ``tree``) as a command writing to ``out``."""
    import glob

    missions = sorted(glob.glob("missions/*.r7", root_dir=tree))
    return [sys.executable, "-m", "rocky7.cli", "batch", *missions, "--terrains", AB_TERRAINS, "--seeds", AB_SEEDS,
            "--jobs", str(AB_JOBS), "--quiet", *extra, "--out", str(out)]


def _ab_batch(tree: Path, cache: str) -> dict:
    import subprocess

    import pandas as pd

    with tempfile.TemporaryDirectory(prefix="bench-ab-") as d:
        cmd = _batch_cmd(tree, Path(d) / "b")
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, cwd=tree, env=_side_env(tree, cache), capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if p.returncode not in (0, 1) or not (Path(d) / "b" / "results.csv").is_file():
            raise SystemExit(f"{tree}: {' '.join(cmd)} exited {p.returncode}:\n{p.stderr[-3000:]}")
        table = pd.read_csv(Path(d) / "b" / "results.csv")
    return {"wall": wall, "runs": len(table), "sim": float(table["sim_time_s"].sum()), "load": load,
            "status": table["status"].value_counts().to_dict()}


def _ab_profile(tree: Path, cache: str) -> dict:
    import json
    import subprocess

    p = subprocess.run([sys.executable, "-c", _PROFILE], cwd=tree, env=_side_env(tree, cache), capture_output=True,
                       text=True)
    if p.returncode != 0:
        raise SystemExit(f"{tree}: the profile failed:\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def ab(old: Path, new: Path, repeats: int, cache: str | None = None) -> dict:
    import subprocess

    cache = cache or tempfile.mkdtemp(prefix="rocky7-bench-ab-cache-")
    for tree in (old, new):  # warm caches: terrains generated, kernels compiled (untimed)
        subprocess.run([sys.executable, "-c", _WARM], cwd=tree, env=_side_env(tree, cache), check=True,
                       capture_output=True)
    sides: dict[str, list[dict]] = {"old": [], "new": []}
    for _ in range(repeats):
        for name, tree in (("old", old), ("new", new)):
            r = _ab_batch(tree, cache)
            sides[name].append(r)
            print(f"{name}: {r['runs']} runs in {r['wall']:.1f} s (load {r['load']:.1f}) {r['status']}", flush=True)
    prof = {name: _ab_profile(tree, cache) for name, tree in (("old", old), ("new", new))}
    out = {"sides": sides, "profile": prof, "load_end": os.getloadavg()[0]}
    for name, rr in sides.items():
        wall = statistics.median(r["wall"] for r in rr)
        out[name] = {"wall": wall, "runs_per_min": 60 * rr[0]["runs"] / wall,
                     "rtf_per_core": statistics.median(r["sim"] / (r["wall"] * AB_JOBS) for r in rr)}
    out["ratio"] = out["new"]["runs_per_min"] / out["old"]["runs_per_min"]
    return out


def report_ab(old: Path, new: Path, repeats: int, cache: str | None = None) -> dict:
    """The report of one batch by each tree in turn (module docstring); walls, loads, and whether every
    pair of reports is the same bytes."""
    import filecmp
    import shutil
    import subprocess

    cache = cache or tempfile.mkdtemp(prefix="rocky7-bench-ab-cache-")
    work = Path(tempfile.mkdtemp(prefix="bench-report-ab-"))
    subprocess.run(_batch_cmd(new, work / "b", "--no-report"), cwd=new, env=_side_env(new, cache),
                   capture_output=True, text=True)
    if not (work / "b" / "results.csv").is_file():
        raise SystemExit(f"{new}: the batch for the report A/B wrote no results.csv")
    sides: dict[str, list[dict]] = {"old": [], "new": []}
    same = True
    try:
        for _ in range(repeats):
            for name, tree in (("old", old), ("new", new)):
                dest = work / f"report-{name}"
                shutil.rmtree(dest, ignore_errors=True)
                load = os.getloadavg()[0]
                t0 = time.perf_counter()
                p = subprocess.run([sys.executable, "-m", "rocky7.cli", "report", str(work / "b"), "--out", str(dest),
                                    "--jobs", str(AB_JOBS)], cwd=tree, env=_side_env(tree, cache), capture_output=True,
                                   text=True)
                wall = time.perf_counter() - t0
                if p.returncode != 0:
                    raise SystemExit(f"{tree}: rocky7 report exited {p.returncode}:\n{p.stderr[-3000:]}")
                sides[name].append({"wall": wall, "load": load})
                print(f"report {name}: {wall:.1f} s (load {load:.1f})", flush=True)
            cmp = filecmp.dircmp(work / "report-old", work / "report-new")
            same = same and _same_tree(cmp)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    out: dict = {"sides": sides, "same_bytes": same}
    for name, rr in sides.items():
        out[name] = statistics.median(r["wall"] for r in rr)
    out["ratio"] = out["old"] / out["new"]
    return out


def _same_tree(cmp) -> bool:
    """Whether two report folders hold the same files with the same bytes (filecmp, shallow=False)."""
    import filecmp

    if cmp.left_only or cmp.right_only or cmp.funny_files:
        return False
    _, mismatch, errors = filecmp.cmpfiles(cmp.left, cmp.right, cmp.common_files, shallow=False)
    return not mismatch and not errors and all(_same_tree(sub) for sub in cmp.subdirs.values())


def ab_markdown(res: dict, old: Path, new: Path, repeats: int) -> str:
    def commit(tree: Path) -> str:
        import subprocess

        p = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
        return p.stdout.strip() or "?"

    lines = [f"Command: `.venv/bin/python bench/bench_batch.py --ab {old} --repeat {repeats}` (OLD {commit(old)}, "
             f"NEW {commit(new)}), measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
             f"{os.cpu_count()} CPUs, Python {platform.python_version()}.", "",
             f"`rocky7 batch missions/*.r7 --terrains {AB_TERRAINS} --seeds {AB_SEEDS} --jobs {AB_JOBS}` "
             f"(stereo, report included), the sides alternating, warm caches:", "",
             "| side | runs | wall [s] (every batch) | 1-min load before each | median wall [s] | runs / min | "
             "real-time factor per core | outcomes |", "|---|---|---|---|---|---|---|---|"]
    for name in ("old", "new"):
        rr, m = res["sides"][name], res[name]
        lines.append(f"| {name} | {rr[0]['runs']} | " + ", ".join(f"{r['wall']:.1f}" for r in rr) + " | "
                     + ", ".join(f"{r['load']:.1f}" for r in rr) + f" | {m['wall']:.1f} | **{m['runs_per_min']:.1f}** | "
                     f"{m['rtf_per_core']:.0f}x | {rr[0]['status']} |")
    lines += ["", f"Throughput new / old: **{res['ratio']:.2f}x** (ratio of the medians); 1-min load at the end "
              f"{res['load_end']:.1f}.", "",
              "Where one run's time goes (cProfile of `run_mission` of missions/dig.r7 on mars_nominal, seed 7, the "
              "second run of a warm process, its figures as a batch makes them: own time [s] by area):", "",
              "| area | old | new |", "|---|---|---|"]
    po, pn = res["profile"]["old"], res["profile"]["new"]
    for k in ("render", "match", "draw", "physics", "executive", "io", "other", "total"):
        lines.append(f"| {k} | {po[k]:.2f} | {pn[k]:.2f} |")
    lines += ["", f"(Wall time of that run under cProfile: old {po['wall_time_s']:.2f} s, new {pn['wall_time_s']:.2f} s, "
              f"for {pn['sim_time_s']:.0f} s simulated.)"]
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--ab", metavar="OLD_TREE", default=None, help="the A/B of two source trees (module docstring)")
    ap.add_argument("--report-ab", metavar="OLD_TREE", default=None,
                    help="the report of one batch by two source trees (module docstring)")
    ap.add_argument("--new", metavar="NEW_TREE", default=str(ROOT))
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--out", default=None, help="write the A/B's markdown here too")
    ap.add_argument("--cache", default=None, help="the A/B's cache folder (ROCKY7_CACHE_DIR; default a new one)")
    args = ap.parse_args()
    os.chdir(ROOT)
    if args.report_ab:
        old, new = Path(args.report_ab).resolve(), Path(args.new).resolve()
        print(f"load average at start: {os.getloadavg()}", flush=True)
        res = report_ab(old, new, args.repeat, args.cache)
        walls = {k: ", ".join(f"{r['wall']:.1f}" for r in res["sides"][k]) for k in ("old", "new")}
        print(f"rocky7 report of the 60-run batch: old {walls['old']} s (median {res['old']:.1f}), new {walls['new']} s "
              f"(median {res['new']:.1f}); old / new {res['ratio']:.2f}x; the same bytes: {res['same_bytes']}")
        return 0
    if args.ab:
        old, new = Path(args.ab).resolve(), Path(args.new).resolve()
        print(f"load average at start: {os.getloadavg()}", flush=True)
        res = ab(old, new, args.repeat, args.cache)
        md = ab_markdown(res, old, new, args.repeat)
        print(md)
        if args.out:
            Path(args.out).write_text(md, encoding="utf-8")
        return 0
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs, python {platform.python_version()}")
    print(f"load average at start: {os.getloadavg()}")
    ov = overhead(200 if args.quick else 500, 3)
    print(f"overhead: {ov['runs']} trivial runs, direct {ov['direct_s']:.3f} s, batch (1 worker) {ov['batch_s']:.3f} s "
          f"-> {ov['per_run_ms']:.2f} ms/run with pool start-up, {ov['steady_per_run_ms']:.2f} ms/run steady state")
    sp = speedup(2 if args.quick else 4)
    print(f"speed-up: {sp['runs']} real runs; 1 worker {[round(x, 2) for x in sp['one_s']]} s, "
          f"2 workers {[round(x, 2) for x in sp['two_s']]} s -> {sp['speedup']:.2f}x (ratio of medians), "
          f"{sp['speedup_min']:.2f}x (ratio of minima); 2-worker occupancy {[round(x, 2) for x in sp['occupancy']]} "
          f"(sum of run wall times / batch wall time); 1-min load before each batch {[round(x, 1) for x in sp['loads']]}")
    print(f"speed-up, harness only: 16 runs of 0.25 s sleep; 1 worker {[round(x, 2) for x in sp['sleep_one_s']]} s, "
          f"2 workers {[round(x, 2) for x in sp['sleep_two_s']]} s -> {sp['sleep_speedup']:.2f}x")
    if not args.quick:
        tp = throughput()
        print(f"throughput: {tp['runs']} runs of {len(tp['missions'])} default missions x 3 terrains, stereo, "
              f"{tp['jobs']} workers: {tp['seconds']:.1f} s -> {tp['runs_per_min']:.1f} runs/min; {tp['counts']}")
    print(f"load average at end: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
