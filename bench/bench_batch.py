"""Batch harness benchmark: speed-up of 2 workers over 1, the harness's own cost per run, runs per
minute of the default missions.

    .venv/bin/python bench/bench_batch.py            # everything (about 6 minutes on 2 cores)
    .venv/bin/python bench/bench_batch.py --quick    # fewer repeats, no default-missions batch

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


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    os.chdir(ROOT)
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
