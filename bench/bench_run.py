"""Benchmark of `rocky7 run`: real-time factor (simulated s per wall s) and where the time goes.

    .venv/bin/python bench/bench_run.py [--repeat 5] [--out bench/RESULTS-run.md]

1. The exact command ``rocky7 run missions/dig.r7 --no-progress`` (mars_nominal, seed 7, stereo perception),
   each repeat in a fresh process (imports, the terrain, the run, the run folder and its drawings all
   count): median wall time, real-time factor = simulated time / wall time.  Four variants, interleaved
   (one of each per round, so that the shared machine's load falls on all alike):
   * cold: the terrain is generated (terrain cache off), as on the first run of a terrain and seed;
   * warm: the terrain is read from the disk cache (rocky7/world/terrain_cache.py), as on every later run;
   * cold, ``--no-worker``: everything in one process (what the worker process saves);
   * oracle perception, cold: no rendering, no stereo (what perception costs).
   The compiled kernels (the stereo matcher's, the rock placement's and the rasteriser's) are in numba's
   cache in every variant (one untimed run first compiles them; bench/bench_stereo.py reports that time).
2. One in-process run under cProfile (cold, no worker): the top entries, grouped into rendering,
   stereo pipeline, terrain generation, physics, drawing and the rest.

Target (issue 5): at least 100x with stereo perception on this machine.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import platform
import pstats
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import cpu_model  # bench/machine.py (the script's folder is on sys.path)

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the rocky7 command sets it (rocky7/cli.py), for the profile

ROOT = Path(__file__).resolve().parents[1]
BIN = ROOT / ".venv" / "bin" / "rocky7"
MISSION = "missions/dig.r7"


def one(args: list[str], env: dict[str, str] | None = None, tree: Path = ROOT) -> tuple[float, dict]:
    with tempfile.TemporaryDirectory() as d:
        cmd = [str(BIN), "run", MISSION, "--no-progress", "--out", d, *args]
        t0 = time.perf_counter()
        extra = {"PYTHONPATH": str(tree)} if tree != ROOT else {}  # the other tree's rocky7, this interpreter
        p = subprocess.run(cmd, cwd=tree, capture_output=True, text=True, env={**os.environ, **(env or {}), **extra})
        wall = time.perf_counter() - t0
        if p.returncode not in (0, 1):
            raise SystemExit(f"{' '.join(cmd)} exited {p.returncode}:\n{p.stderr}")
        summ = json.loads((Path(d) / "summary.json").read_text())
    return wall, summ


def groups(stats: pstats.Stats) -> dict[str, float]:
    """Cumulative seconds of the main parts (the executive loop holds rendering, the pipeline, physics
    and the science commands; the terrain and the run folder come before and after it)."""
    want = {
        "rendering (world/camera.py capture_stereo)": ("camera.py", "capture_stereo"),
        "stereo pipeline (rover/vision process)": ("pipeline.py", "process"),
        "terrain generation (load_terrain)": ("terrain.py", "load_terrain"),
        "physics: chassis + pymunk (World.drive)": ("sim.py", "drive"),
        "science commands, their pictures drawn inline here (rover/science_ops.py)": ("science_ops.py", "update"),
        "run folder + drawings (_write_folder)": ("run.py", "_write_folder"),
        "executive loop (Executive.run)": ("executive.py", "run"),
    }
    out = {}
    for label, (fname, func) in want.items():
        tot = 0.0
        for (f, _, fn), (_, _, _, ct, _) in stats.stats.items():  # type: ignore[attr-defined]
            if f.endswith(fname) and fn == func:
                tot = max(tot, ct)
        out[label] = tot
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "bench" / "RESULTS-run.md"))
    ap.add_argument("--old", default=None, metavar="TREE",
                    help="also time the warm variant of another source tree (a checkout of an earlier commit), "
                    "interleaved with this one's: the A/B of a change")
    a = ap.parse_args()
    if a.old:
        return ab_warm(Path(a.old).resolve(), a.repeat)
    os.chdir(ROOT)
    cache = tempfile.mkdtemp(prefix="rocky7-bench-cache-")
    # one cache folder for every variant: the kernels compiled once (by the first run below), the
    # terrain cache on only in the warm variant
    off = {"ROCKY7_TERRAIN_CACHE": "off", "ROCKY7_CACHE_DIR": cache}
    warm = {"ROCKY7_TERRAIN_CACHE": "on", "ROCKY7_CACHE_DIR": cache}
    variants = {
        "stereo, cold": ([], off),
        "stereo, warm": ([], warm),
        "stereo, cold, --no-worker": (["--no-worker"], off),
        "oracle, cold": (["--perception", "oracle"], off),
    }
    one([], warm)  # compiles the kernels into numba's cache, fills the terrain cache of the warm variant
    load0 = os.getloadavg()[0]
    runs: dict[str, list[tuple[float, dict]]] = {k: [] for k in variants}
    for _ in range(a.repeat):
        for name, (extra, env) in variants.items():
            runs[name].append(one(extra, env))
            print(name, f"{runs[name][-1][0]:.2f} s", flush=True)
    load1 = os.getloadavg()[0]
    res = {}
    for name, rr in runs.items():
        walls = [w for w, _ in rr]
        res[name] = dict(wall=statistics.median(walls), inner=statistics.median(s["wall_time_s"] for _, s in rr),
                         sim=rr[0][1]["sim_time_s"], status=rr[0][1]["status"], frames=rr[0][1]["stereo_frames"],
                         walls=walls)

    sys.path.insert(0, str(ROOT))
    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec

    os.environ["ROCKY7_TERRAIN_CACHE"] = "off"
    prof = cProfile.Profile()
    with tempfile.TemporaryDirectory() as d:
        prof.enable()
        s = run_mission(RunSpec(MISSION), Path(d))
        prof.disable()
    st = pstats.Stats(prof)
    g = groups(st)
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(18)
    top = "\n".join(line for line in buf.getvalue().splitlines() if line.strip())
    top = top[top.find("ncalls"):]
    loop = g["executive loop (Executive.run)"]

    cpu = cpu_model()
    st_ = res["stereo, cold"]
    rtf = st_["sim"] / st_["wall"]
    rtf_warm = res["stereo, warm"]["sim"] / res["stereo, warm"]["wall"]
    lines = [
        "# `rocky7 run` benchmark (issue 5)",
        "",
        f"Machine: {cpu}, {os.cpu_count()} cores (shared with other jobs; load average {load0:.1f} when the timed "
        f"runs started, {load1:.1f} when they ended), Python {platform.python_version()}, measured "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
        f"Command: `.venv/bin/python bench/bench_run.py --repeat {a.repeat}` "
        f"(times `rocky7 run {MISSION} --no-progress --out TMP`, each in a fresh process; the variants interleaved, "
        "one of each per round).",
        "",
        "| variant | simulated time [s] | wall, whole command [s] (median) | real-time factor | "
        "wall inside run_mission [s] | RTF inside run_mission | stereo frames | every wall time [s] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in res.items():
        f = r["sim"] / r["wall"]
        lines.append(f"| {name} | {r['sim']:.1f} | {r['wall']:.2f} | "
                     + (f"**{f:.0f}x**" if name.startswith("stereo, cold") or name == "stereo, warm" else f"{f:.0f}x")
                     + f" | {r['inner']:.2f} | {r['sim'] / r['inner']:.0f}x | {r['frames']} | "
                     + ", ".join(f"{w:.2f}" for w in r["walls"]) + " |")
    lines += [
        "",
        "Cold: the first run of a terrain and seed (the terrain generated); warm: every later one (read from "
        "the terrain cache). Run status: " + ", ".join(f"{r['status']} ({n})" for n, r in res.items()) + ".",
        "",
        f"The executive's loop alone (Executive.run, profiled run): {loop:.2f} s for {s.sim_time_s:.1f} s simulated "
        f"= {s.sim_time_s / loop:.0f}x (under cProfile, which slows Python-heavy code).",
        "",
        "## Where the time goes (one profiled in-process run, cold, no worker: cumulative seconds)",
        "",
        "| part | s |",
        "|---|---|",
    ]
    for k, v in g.items():
        lines.append(f"| {k} | {v:.2f} |")
    lines += ["", "Top entries by own time:", "", "```", top, "```", ""]
    target = 100.0
    verdict = (f"Target 100x: {'met' if rtf >= target else 'MISSED'} on a first (cold) run - {rtf:.0f}x for the "
               f"whole command; {rtf_warm:.0f}x on later (warm) runs of the same terrain and seed"
               + ("." if rtf >= target else f"; the cold run is {target / rtf:.2f}x short."))
    from rocky7.rover import executive as X

    n_cap = sum(v[1] for (f, _, fn), v in st.stats.items()  # type: ignore[attr-defined]
                if f.endswith("sim.py") and fn == "stereo_capture")
    # every camera image: two a stereo look (capture_stereo casts both itself), and the science images
    n_render = 2 * n_cap + sum(v[1] for (f, _, fn), v in st.stats.items()  # type: ignore[attr-defined]
                               if f.endswith("camera.py") and fn == "render")
    t_render = g["rendering (world/camera.py capture_stereo)"]
    n_proc = sum(v[1] for (f, _, fn), v in st.stats.items()  # type: ignore[attr-defined]
                 if f.endswith("pipeline.py") and fn == "process")
    per_look = t_render / max(n_cap, 1) + g["stereo pipeline (rover/vision process)"] / max(n_proc, 1)
    sim_look = X.STEREO_FRAME_TIME + 0.25 / 0.30
    cold, warm_, serial, orc = (res[k] for k in ("stereo, cold", "stereo, warm", "stereo, cold, --no-worker",
                                                 "oracle, cold"))
    gen = g["terrain generation (load_terrain)"]
    lines += [
        "## Why", "",
        "- What one command costs whatever the mission's length: Python's imports (numpy, cv2, pymunk, lark and "
        "the mission language, numba (about 0.5 s) and the compiled kernels (the stereo matcher, the rock "
        "placement's overlap test, the rasteriser) loaded from numba's cache; scipy.special and scipy.spatial "
        "(Qhull) for the terrain's rocks), the terrain "
        f"({gen:.2f} s to generate the 15 x 25 m site at 2 cm with its ~1,700 rocks, under cProfile; a few "
        "hundredths of a second to read back from the terrain cache) and the run folder's figures (matplotlib's "
        "import and four figures, about 1 s, in the worker process). The oracle row (no rendering) shows the "
        f"fixed part: {orc['sim'] / orc['wall']:.0f}x.",
        "- One BLAS thread (rocky7/cli.py sets OPENBLAS_NUM_THREADS=1 unless the user set it): OpenBLAS's "
        "threads spun on after each small product, taking the core the worker process needs (measured 2.15 -> "
        "1.65 s for a warm run when this was introduced).",
        "- The worker process (rocky7/worker.py): the machine has two cores and a run uses one, so `rocky7 run` "
        "starts a second process at once; it imports matplotlib while the run compiles the mission and loads "
        "the simulator, then draws the figures while the run goes on (the run waits for the last, the "
        f"trajectory, at its end). Here {serial['wall']:.2f} s without it against {cold['wall']:.2f} s with it "
        "(cold). Results are byte for byte the same (tests/test_run_worker.py). A batch does not use it: its "
        "workers keep both cores busy already.",
        f"- The terrain cache (rocky7/world/terrain_cache.py): {cold['wall']:.2f} s cold against "
        f"{warm_['wall']:.2f} s warm. Every run after the first of a terrain and seed is warm - in a batch, "
        "every mission after the first on each terrain and seed.",
        f"- Per navigation decision: one stereo look renders two 320 x 240 cameras over the whole site and runs "
        f"the pipeline: {per_look * 1000:.0f} ms of wall time per look here ({n_cap} looks, {n_render} renders "
        f"including the science images), against {sim_look:.1f} s simulated per look-and-move cycle "
        f"(STEREO_FRAME_TIME = {X.STEREO_FRAME_TIME:g} s for a look on the 33 MHz CPU of Table 2, plus a "
        "0.83 s nominal 25 cm move at 30 cm/s). That caps the navigation loop at about "
        f"{sim_look / per_look:.0f}x; the mission as a whole does better because the fix, the arm and the dig "
        "take simulated minutes that cost little wall time.",
        "- Physics is not the limit: chassis settling and pymunk at 10 ms steps (about 80 steps per move) take "
        f"{g['physics: chassis + pymunk (World.drive)']:.2f} s for the whole run.",
        "- The machine is shared with other jobs: the repeats spread; the medians are what is reported, and "
        "the variants ran interleaved so that they shared the load alike.",
        "",
    ]
    lines += ["## Verdict", "", verdict, ""]
    Path(a.out).write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    return 0


def ab_warm(old: Path, repeat: int) -> int:
    """``rocky7 run missions/dig.r7`` warm, this tree against ``old``, alternating; medians and RTFs."""
    cache = tempfile.mkdtemp(prefix="rocky7-bench-cache-")
    warm = {"ROCKY7_TERRAIN_CACHE": "on", "ROCKY7_CACHE_DIR": cache}
    sides = {"old": old, "new": ROOT}
    for tree in sides.values():
        one([], warm, tree)  # kernels compiled, terrain cached (untimed)
    load0 = os.getloadavg()[0]
    walls: dict[str, list[float]] = {k: [] for k in sides}
    sim = {}
    for _ in range(repeat):
        for name, tree in sides.items():
            w, summ = one([], warm, tree)
            walls[name].append(w)
            sim[name] = summ["sim_time_s"]
            print(f"{name}: {w:.2f} s", flush=True)
    load1 = os.getloadavg()[0]
    print(f"`rocky7 run {MISSION} --no-progress` warm, {repeat} alternating rounds, 1-min load {load0:.1f} -> {load1:.1f}")
    print("| tree | every wall [s] | median [s] | simulated [s] | real-time factor |")
    print("|---|---|---|---|---|")
    for name, tree in sides.items():
        med = statistics.median(walls[name])
        print(f"| {name} ({tree}) | " + ", ".join(f"{w:.2f}" for w in walls[name])
              + f" | {med:.2f} | {sim[name]:.1f} | {sim[name] / med:.0f}x |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
