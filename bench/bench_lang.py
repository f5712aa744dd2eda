"""Benchmarks of the mission language (issue 2).

    .venv/bin/python bench/bench_lang.py

1. Compile a 10,000-action mission (a realistic mix of statements: literal
   way-points, named targets, images, spectrometer readings, digs and dumps,
   procedure calls) in-process: median of 7 runs, stages split out.
2. `rocky7 check missions/*.r7` as a whole process (interpreter start-up
   included): median of 15 runs, after one warm-up run that builds lark's
   table cache.
"""

from __future__ import annotations

import glob
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dsl.compiler import compile_text  # noqa: E402
from dsl.parser import parse_text  # noqa: E402


def mission_10k() -> str:
    head = ['mission "ten thousand actions"', "terrain mars_nominal seed 1",
            "target r = rock near (6 m, 9 m) within 1.5 m", "target soil = (9 m, 12 m)",
            "define look(p) {", "  image closeup at p", "  spectrometer p or skip", "}"]
    body = []
    i = 0
    while len(body) < 10_000:
        x, y = 1 + i % 13, 1 + (i // 13) % 23
        body += [f"goto ({x} m, {y}.5 m) within 30 cm", "look(r)", "dig soil depth 5 cm", "dump sample",
                 "localize or retry 2", f"turn to {i % 360} deg", "path (3 m, 3 m) -> (4 m, 5 m)", "image panorama"]
        i += 1
    return "\n".join(head + body[:10_000]) + "\n"


def main() -> None:
    text = mission_10k()
    r = compile_text(text, "bench.r7", known_terrains=None)
    assert r.ok, r.diagnostics[:3]
    n_cmds = len(r.queue.commands)
    compile_t, parse_t, json_t = [], [], []
    for _ in range(7):
        t0 = time.perf_counter()
        parse_text(text, "bench.r7")
        t1 = time.perf_counter()
        q = compile_text(text, "bench.r7", known_terrains=None).queue
        t2 = time.perf_counter()
        q.to_json()
        t3 = time.perf_counter()
        parse_t.append(t1 - t0)
        compile_t.append(t2 - t1)
        json_t.append(t3 - t2)
    print(f"10,000-action mission ({len(text.splitlines())} lines, {n_cmds} commands after expansion)")
    print(f"  compile (read text -> checked queue), median of 7: {statistics.median(compile_t) * 1000:.0f} ms")
    print(f"    of which parse to AST:                          {statistics.median(parse_t) * 1000:.0f} ms")
    print(f"  queue to JSON, median of 7:                       {statistics.median(json_t) * 1000:.0f} ms")

    exe = str(Path(sys.executable).with_name("rocky7"))
    files = sorted(glob.glob(str(ROOT / "missions" / "*.r7")))
    cmd = [exe, "check", *files]
    subprocess.run(cmd, cwd=ROOT, capture_output=True, check=True)  # warm-up: lark table cache
    runs = []
    for _ in range(15):
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=ROOT, capture_output=True, check=True)
        runs.append(time.perf_counter() - t0)
    print(f"`rocky7 check missions/*.r7` ({len(files)} files) whole process, median of 15: "
          f"{statistics.median(runs) * 1000:.0f} ms (min {min(runs) * 1000:.0f}, max {max(runs) * 1000:.0f})")


if __name__ == "__main__":
    main()
