"""Run functions injected into batches by the batch tests (module-level, so worker processes and
Dask workers can unpickle them by name).  No tests here.

``synthetic_run`` is a deterministic stand-in for the simulator used where a test is about the
harness only (time limits, dead workers): its outcome is a pure function of the RunSpec.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

from rocky7.harness.summary import RunSpec, RunSummary

CRASH_TERRAIN = "vl1"
CRASH_SEED = 1


def _u(spec: RunSpec, salt: str) -> float:
    h = hashlib.sha256(f"{spec.mission}|{spec.terrain}|{spec.seed}|{spec.perception}|{salt}".encode()).digest()
    return int.from_bytes(h[:8], "big") / 2**64


def synthetic_run(spec: RunSpec, out_dir: Path | None) -> RunSummary:
    ok = _u(spec, "status") < 0.6
    s = RunSummary(mission=spec.mission, terrain=str(spec.terrain), seed=int(spec.seed or 0),
                   perception=spec.perception, status="success" if ok else "failed",
                   failure_reason=None if ok else "no path found after 24 turns",
                   failed_command=None if ok else 3, failed_op=None if ok else "goto",
                   failed_source=None if ok else f"{spec.mission}:12:1",
                   commands_done=5 if ok else 3, commands_total=5,
                   sim_time_s=100 + 50 * _u(spec, "t"), distance_m=5 + 3 * _u(spec, "d"),
                   energy_Wh=1 + _u(spec, "e"), options_key=spec.key(), run_dir=str(out_dir or ""))
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "summary.json").write_text(s.to_json(), encoding="utf-8")
        (out_dir / "events.jsonl").write_text(
            "".join(json.dumps({"t_s": float(i), "event": "command_done", "id": i}) + "\n" for i in range(3)))
    return s


def crash_one(spec: RunSpec, out_dir: Path | None) -> RunSummary:
    """The real simulator, except one run (terrain vl1, seed 1) that crashes."""
    if spec.terrain == CRASH_TERRAIN and spec.seed == CRASH_SEED:
        raise RuntimeError("injected crash for the batch test")
    from rocky7.harness.run import run_mission

    return run_mission(spec, out_dir)


def synthetic_crash_one(spec: RunSpec, out_dir: Path | None) -> RunSummary:
    if spec.terrain == CRASH_TERRAIN and spec.seed == CRASH_SEED:
        raise RuntimeError("injected crash for the batch test")
    return synthetic_run(spec, out_dir)


def hang_seed0(spec: RunSpec, out_dir: Path | None) -> RunSummary:
    """Seed 0 never ends (a Python loop, as a stuck simulation would be); others are synthetic."""
    if spec.seed == 0:
        while True:
            time.sleep(0.01)
    return synthetic_run(spec, out_dir)


def die_seed0(spec: RunSpec, out_dir: Path | None) -> RunSummary:
    """Seed 0 kills its worker process (as a segfault in native code would)."""
    if spec.seed == 0:
        os._exit(3)
    return synthetic_run(spec, out_dir)


def slow_synthetic(spec: RunSpec, out_dir: Path | None) -> RunSummary:
    """Synthetic, 0.3 s a run: for the interruption test."""
    time.sleep(0.3)
    return synthetic_run(spec, out_dir)


def trivial(spec: RunSpec, out_dir: Path | None) -> RunSummary:
    """Does nothing: measures the harness's own cost."""
    return RunSummary(mission=spec.mission, terrain=str(spec.terrain), seed=int(spec.seed or 0),
                      perception=spec.perception, status="success")


def order_noting(spec: RunSpec, out_dir: Path | None) -> RunSummary:
    """``synthetic_run`` that first appends ``terrain seed mission`` to ``started.txt`` in the batch folder (the
    run folder's grandparent): the order the runs started in, which the log's order need not be (two runs that
    end together are recorded in either order)."""
    if out_dir is not None:
        with open(Path(out_dir).parent.parent / "started.txt", "a", encoding="utf-8") as fh:
            fh.write(f"{spec.terrain} {spec.seed} {spec.mission}\n")
    return synthetic_run(spec, out_dir)
