"""Terrain generation benchmark: time and peak memory, and how they grow with area and with k.

Run:  .venv/bin/python bench/bench_terrain.py [--repeats N] [--out bench/RESULTS-terrain.md]

Every measurement runs in a fresh subprocess (so memory peaks do not mix and
imports are not counted): the child imports rocky7 and its libraries, warms
nothing else, times ``load_terrain`` with ``time.perf_counter`` and reports
``resource.getrusage(RUSAGE_SELF).ru_maxrss`` (the whole process's peak
resident memory, interpreter and libraries included) and, in a separate run,
the ``tracemalloc`` peak of the generation alone (NumPy reports its buffers to
tracemalloc).  Medians over the repeats.  Targets (issue 3): VL2, 15 x 25 m at
1 cm in under 3 s and under 1 GB.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import cpu_model  # bench/machine.py (the script's folder is on sys.path)

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, os, resource, sys, time, tracemalloc
from rocky7.world.terrain import load_terrain
name, seed, res, w, l, trace = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5]), sys.argv[6] == "1"
import numpy, scipy.spatial, scipy.special, scipy.stats, cv2, trimesh  # imports are not timed
from rocky7.cache_files import load_kernels
load_kernels()  # nor the compiled kernels' loading from numba's cache (or compiling, the first time)

os.environ["ROCKY7_TERRAIN_CACHE"] = "off"  # these figures time the generation itself, not a read from the disk cache
base_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
if trace:
    tracemalloc.start()
t0 = time.perf_counter()
c0 = time.process_time()
t = load_terrain(name, seed, resolution=res, site=(w, l), lander=(w / 2, min(1.5, l / 4)), start=(w / 2, min(2.5, l / 2)))
dt = time.perf_counter() - t0
cpu = time.process_time() - c0
peak = tracemalloc.get_traced_memory()[1] if trace else 0
print(json.dumps({"time_s": dt, "cpu_s": cpu, "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "base_rss_mb": base_rss / 1024, "traced_peak_mb": peak / 2**20, "rocks": len(t.rocks),
                  "cells": int(t.nx * t.ny)}))
"""


def child(name: str, seed: int, res: float, w: float, l: float, trace: bool = False) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run([sys.executable, "-c", CHILD, str(name), str(seed), str(res), str(w), str(l),
                          "1" if trace else "0"], capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def measure(name: str, res: float, w: float, l: float, repeats: int, seed0: int = 0) -> dict:
    runs = [child(name, seed0 + i, res, w, l) for i in range(repeats)]
    traced = child(name, seed0, res, w, l, trace=True)
    return {
        "time_s": statistics.median(r["time_s"] for r in runs),
        "time_min_s": min(r["time_s"] for r in runs),
        "time_max_s": max(r["time_s"] for r in runs),
        "cpu_s": statistics.median(r["cpu_s"] for r in runs),
        "maxrss_mb": statistics.median(r["maxrss_mb"] for r in runs),
        "base_rss_mb": statistics.median(r["base_rss_mb"] for r in runs),
        "traced_peak_mb": traced["traced_peak_mb"],
        "rocks": statistics.median(r["rocks"] for r in runs),
        "cells": runs[0]["cells"],
    }


def fit(x: list[float], y: list[float]) -> tuple[float, float, float]:
    """Least-squares line y = a + b x: (a, b, largest absolute residual)."""
    import numpy as np

    b, a = np.polyfit(np.asarray(x, float), np.asarray(y, float), 1)
    return float(a), float(b), float(np.max(np.abs(np.asarray(y) - (a + b * np.asarray(x)))))


def k_file(tmp: Path, k: float) -> Path:
    """vl2.toml with another k (everything else equal)."""
    text = (ROOT / "terrains" / "vl2.toml").read_text()
    lines = [f"k = {k}" if ln.startswith("k = ") else ln for ln in text.splitlines()]
    p = tmp / f"vl2_k{k}.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=str(ROOT / "bench" / "RESULTS-terrain.md"))
    args = ap.parse_args()
    rep = args.repeats
    t_start = time.time()
    load_start = os.getloadavg()[0]
    lines: list[str] = []

    def row(*cells: object) -> None:
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")

    print("VL2 15 x 25 m at 1 cm ...", flush=True)
    main_run = measure("vl2", 0.01, 15.0, 25.0, rep)
    print(main_run, flush=True)

    print("default resolution (2 cm), the three types ...", flush=True)
    types = {n: measure(n, 0.02, 15.0, 25.0, rep) for n in ("flat", "mars_nominal", "vl1", "vl2")}

    print("area scaling (VL2, 1 cm) ...", flush=True)
    areas = [(5.0, 5.0), (7.5, 12.5), (15.0, 25.0), (30.0, 25.0)]
    area_runs = {a: (main_run if a == (15.0, 25.0) else measure("vl2", 0.01, a[0], a[1], rep)) for a in areas}

    print("k scaling (15 x 25 m, 1 cm) ...", flush=True)
    with tempfile.TemporaryDirectory() as td:
        ks = [0.02, 0.05, 0.07, 0.16, 0.25]
        k_runs = {k: measure(str(k_file(Path(td), k)), 0.01, 15.0, 25.0, rep) for k in ks}

    model = cpu_model()
    load_end = os.getloadavg()[0]
    lines += [
        "# Terrain generation benchmark (issue 3)",
        "",
        f"Command: `.venv/bin/python bench/bench_terrain.py --repeats {rep}` "
        f"({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime(t_start))}, {time.time() - t_start:.0f} s in all).",
        f"Machine: {os.cpu_count()} cores, {model}, Python {platform.python_version()}, "
        f"load average {load_start:.2f} at the start and {load_end:.2f} at the end (the machine is shared with "
        "other engineers' jobs).",
        "",
        "Each figure: median over the repeats, each run in a fresh process (different seeds), timing",
        "`load_terrain` alone (imports excluded). Peak memory: the process's `ru_maxrss` (interpreter and",
        "libraries included; their share before generation is the 'base' column) and the `tracemalloc` peak",
        "of the generation alone.",
        "",
        "## Target: VL2, 15 x 25 m at 1 cm (< 3 s, < 1 GB)",
        "",
        "| yard | cells | rocks | time median [s] | min-max [s] | CPU time median [s] | peak RSS [MB] | base RSS [MB] | traced peak [MB] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    m = main_run
    row("vl2 15 x 25 m, 1 cm", f"{m['cells']:,}", int(m["rocks"]), f"{m['time_s']:.2f}",
        f"{m['time_min_s']:.2f}-{m['time_max_s']:.2f}", f"{m['cpu_s']:.2f}", f"{m['maxrss_mb']:.0f}", f"{m['base_rss_mb']:.0f}",
        f"{m['traced_peak_mb']:.0f}")
    verdict_t = "meets" if m["time_s"] < 3.0 else "MISSES"
    verdict_c = "meets" if m["cpu_s"] < 3.0 else "misses"
    verdict_m = "meets" if m["maxrss_mb"] < 1024 else "MISSES"
    lines += ["", f"Median wall time {verdict_t} the 3 s target (CPU time {verdict_c} it); peak memory {verdict_m} "
              "the 1 GB target. CPU time (`time.process_time`, the generation's own work, all threads) is the "
              "figure least disturbed by the other jobs on this shared 2-core machine; wall time grows with the "
              "load average.", ""]
    lines += ["## The terrain types at the default 2 cm grid", "",
              "| type | rocks | time median [s] | CPU time median [s] | peak RSS [MB] | traced peak [MB] |",
              "| --- | --- | --- | --- | --- | --- |"]
    for n, r in types.items():
        row(n, int(r["rocks"]), f"{r['time_s']:.2f}", f"{r['cpu_s']:.2f}", f"{r['maxrss_mb']:.0f}",
            f"{r['traced_peak_mb']:.0f}")
    lines += ["", "## Growth with the yard's area (VL2, k = 0.16, 1 cm)", "",
              "| site [m] | area [m^2] | cells | rocks | time median [s] | CPU time median [s] | CPU / area [ms/m^2] "
              "| traced peak [MB] |",
              "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (w, l), r in area_runs.items():
        row(f"{w:g} x {l:g}", f"{w * l:g}", f"{r['cells']:,}", int(r["rocks"]), f"{r['time_s']:.2f}",
            f"{r['cpu_s']:.2f}", f"{r['cpu_s'] / (w * l) * 1000:.2f}", f"{r['traced_peak_mb']:.0f}")
    a0, a1 = area_runs[(5.0, 5.0)], area_runs[(30.0, 25.0)]
    fa = fit([w * l for w, l in areas], [area_runs[a]["cpu_s"] for a in areas])
    lines += ["", f"From 25 to 750 m^2 (x30) the CPU time grows x{a1['cpu_s'] / a0['cpu_s']:.1f}. Least-squares line: "
              f"CPU time = {fa[0]:.2f} s + {fa[1] * 1000:.2f} ms/m^2 x area (residuals up to {fa[2]:.2f} s): rocks and "
              "cells both grow in proportion to the area, and so does the work.", ""]
    lines += ["## Growth with k (15 x 25 m, 1 cm, d = 4 cm to 1 m as in vl2.toml)", "",
              "| k | rocks | time median [s] | CPU time median [s] | traced peak [MB] |", "| --- | --- | --- | --- | --- |"]
    for k, r in k_runs.items():
        row(f"{k:g}", int(r["rocks"]), f"{r['time_s']:.2f}", f"{r['cpu_s']:.2f}", f"{r['traced_peak_mb']:.0f}")
    kk0, kk1 = k_runs[ks[0]], k_runs[ks[-1]]
    fk = fit([k_runs[k]["rocks"] for k in ks], [k_runs[k]["cpu_s"] for k in ks])
    lines += ["", f"k {ks[0]:g} -> {ks[-1]:g}: rocks x{kk1['rocks'] / max(kk0['rocks'], 1):.1f}, CPU time "
              f"x{kk1['cpu_s'] / kk0['cpu_s']:.2f}. Least-squares line over the rows: CPU time = {fk[0]:.2f} s "
              f"+ {fk[1] * 1e6:.0f} us x rocks (residuals up to {fk[2]:.2f} s): a fixed part for the grid (soil "
              "relief, albedo texture, arrays) and a part per rock (its placement, its convex hull and its cells, "
              "by the compiled kernels of rocky7/world/overlap.py and raster.py; the hulls are Qhull's). At fixed d_min the model's rock count grows about in "
              "proportion to k, so the time grows linearly with k above the fixed part.", "",
              "The machine is shared with other engineers' jobs: single runs vary by tens of per cent (see the "
              "min-max column); the medians are what to compare.", ""]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
