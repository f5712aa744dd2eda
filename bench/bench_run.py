"""Benchmark of `rocky7 run`: real-time factor (simulated s per wall s) and where the time goes.

    .venv/bin/python bench/bench_run.py [--repeat 3] [--out bench/RESULTS-run.md]

1. The exact command ``rocky7 run missions/dig.r7 --no-progress`` (mars_nominal, seed 7, stereo perception),
   each repeat in a fresh process (imports, terrain generation, the run, the run folder and its drawings
   all count): median wall time, real-time factor = simulated time / wall time.
2. The same with ``--perception oracle`` (no rendering, no stereo): what perception costs.
3. One in-process run under cProfile: the executive's loop alone (Executive.run) and the top entries,
   grouped into rendering, stereo pipeline, terrain generation, physics, drawing and the rest.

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

ROOT = Path(__file__).resolve().parents[1]
BIN = ROOT / ".venv" / "bin" / "rocky7"
MISSION = "missions/dig.r7"


def one(args: list[str]) -> tuple[float, dict]:
    with tempfile.TemporaryDirectory() as d:
        cmd = [str(BIN), "run", MISSION, "--no-progress", "--out", d, *args]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if p.returncode not in (0, 1):
            raise SystemExit(f"{' '.join(cmd)} exited {p.returncode}:\n{p.stderr}")
        summ = json.loads((Path(d) / "summary.json").read_text())
    return wall, summ


def groups(stats: pstats.Stats) -> dict[str, float]:
    """Cumulative seconds of the main parts (top-level entry points; they do not nest in one another)."""
    want = {
        "rendering (world/camera.py render)": ("camera.py", "capture_stereo"),
        "stereo pipeline (rover/vision process)": ("pipeline.py", "process"),
        "terrain generation (load_terrain)": ("terrain.py", "load_terrain"),
        "physics: chassis + pymunk (World.drive)": ("sim.py", "drive"),
        "science world (rocky7/world/science.py)": ("science_ops.py", "update"),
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
    a = ap.parse_args()
    os.chdir(ROOT)
    res = {}
    for mode, extra in (("stereo", []), ("oracle", ["--perception", "oracle"])):
        runs = [one(extra) for _ in range(a.repeat)]
        walls = [w for w, _ in runs]
        sim = runs[0][1]["sim_time_s"]
        inner = [s["wall_time_s"] for _, s in runs]
        res[mode] = dict(wall=statistics.median(walls), inner=statistics.median(inner), sim=sim,
                         status=runs[0][1]["status"], frames=runs[0][1]["stereo_frames"], walls=walls)
        print(mode, res[mode], flush=True)

    sys.path.insert(0, str(ROOT))
    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec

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

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    st_, orc = res["stereo"], res["oracle"]
    rtf = st_["sim"] / st_["wall"]
    lines = [
        "# `rocky7 run` benchmark (issue 5)",
        "",
        f"Machine: {cpu}, {os.cpu_count()} cores (shared with other jobs), Python {platform.python_version()}.",
        f"Command: `.venv/bin/python bench/bench_run.py --repeat {a.repeat}` "
        f"(times `rocky7 run {MISSION} --no-progress --out TMP`, each in a fresh process).",
        "",
        "| perception | simulated time [s] | wall, whole command [s] (median) | real-time factor | "
        "wall inside run_mission [s] | RTF inside run_mission | stereo frames |",
        "|---|---|---|---|---|---|---|",
        f"| stereo | {st_['sim']:.1f} | {st_['wall']:.2f} | **{rtf:.0f}x** | {st_['inner']:.2f} | "
        f"{st_['sim'] / st_['inner']:.0f}x | {st_['frames']} |",
        f"| oracle | {orc['sim']:.1f} | {orc['wall']:.2f} | {orc['sim'] / orc['wall']:.0f}x | {orc['inner']:.2f} | "
        f"{orc['sim'] / orc['inner']:.0f}x | {orc['frames']} |",
        "",
        f"Run status: {st_['status']} (stereo), {orc['status']} (oracle). Every wall time of the stereo runs: "
        + ", ".join(f"{w:.2f}" for w in st_["walls"]) + " s.",
        "",
        f"The executive's loop alone (Executive.run, profiled run): {loop:.2f} s for {s.sim_time_s:.1f} s simulated "
        f"= {s.sim_time_s / loop:.0f}x (under cProfile, which slows Python-heavy code).",
        "",
        "## Where the time goes (one profiled in-process run, cumulative seconds)",
        "",
        "| part | s |",
        "|---|---|",
    ]
    for k, v in g.items():
        lines.append(f"| {k} | {v:.2f} |")
    lines += ["", "Top entries by own time:", "", "```", top, "```", ""]
    target = 100.0
    verdict = (f"Target 100x: {'met' if rtf >= target else 'MISSED'} - {rtf:.0f}x for the whole command"
               + ("" if rtf >= target else f", {target / rtf:.1f}x short."))
    from rocky7.rover import executive as X

    n_cap = sum(v[1] for (f, _, fn), v in st.stats.items()  # type: ignore[attr-defined]
                if f.endswith("sim.py") and fn == "stereo_capture")
    n_render = sum(v[1] for (f, _, fn), v in st.stats.items()  # type: ignore[attr-defined]
                   if f.endswith("camera.py") and fn == "render")
    t_render = g["rendering (world/camera.py render)"]
    n_proc = sum(v[1] for (f, _, fn), v in st.stats.items()  # type: ignore[attr-defined]
                 if f.endswith("pipeline.py") and fn == "process")
    per_look = 2 * t_render / max(n_render, 1) + g["stereo pipeline (rover/vision process)"] / max(n_proc, 1)
    sim_look = X.STEREO_FRAME_TIME + 0.25 / 0.30
    lines += [
        "## Why", "",
        f"- Fixed costs of one command, whatever the mission's length: Python imports (numpy, scipy, cv2, pymunk, "
        f"matplotlib: about 1-2 s), terrain generation ({g['terrain generation (load_terrain)']:.1f} s for the "
        f"15 x 25 m site at 2 cm with its rocks) and the run folder's drawings "
        f"({g['run folder + drawings (_write_folder)']:.1f} s). For this 4-minute mission they are about half "
        "of the wall time; the oracle row (no rendering at all) shows them: it reaches only "
        f"{orc['sim'] / orc['wall']:.0f}x.",
        f"- Per navigation decision: one stereo look renders two 320 x 240 cameras over the whole site and runs "
        f"the pipeline: {per_look * 1000:.0f} ms of wall time per look here ({n_cap} looks, {n_render} renders "
        f"including the science images), against {sim_look:.1f} s simulated per look-and-move cycle "
        f"(STEREO_FRAME_TIME = {X.STEREO_FRAME_TIME:g} s for a look on the 33 MHz CPU of Table 2, plus a "
        "0.83 s nominal 25 cm move at 30 cm/s). That caps the navigation loop at about "
        f"{sim_look / per_look:.0f}x; 100x needs a look under {sim_look / 100 * 1000:.0f} ms of wall time. "
        "(The mission as a whole does better than its navigation loop because the fix, the arm and the dig take "
        "simulated minutes that cost little wall time.)",
        "- The machine is shared with other jobs: the repeats above spread widely; the medians are what is reported.",
        "- Physics is not the limit: chassis settling and pymunk at 10 ms steps (about 80 steps per move) take "
        f"{g['physics: chassis + pymunk (World.drive)']:.2f} s for the whole run.",
        "- The renderer and the terrain generator belong to the stereo and terrain parts (rocky7/world/camera.py, "
        "rocky7/world/terrain.py, rocks.py): the remaining speed-up is there (e.g. rendering only the ~10 m the "
        "cameras resolve instead of the site diagonal, caching the per-pixel rays per pose, or generating the "
        "rock hulls vectorised).",
        "",
    ]
    lines += ["## Verdict", "", verdict, ""]
    Path(a.out).write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
