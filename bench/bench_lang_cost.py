"""Cost bounds of the mission language (issue 14): time and peak memory of `rocky7 check` and
`rocky7 compile` as the input grows.

    .venv/bin/python bench/bench_lang_cost.py            # median of 3 runs per size
    .venv/bin/python bench/bench_lang_cost.py --runs 1 --sizes 1000,10000

Each measurement is one whole `rocky7` process (interpreter start-up included) on a generated
mission; peak memory is the child's ru_maxrss.  Inputs:

* N statements: N/2 `let`s then N/2 actions using them (the shape that grew with the square of N);
* a chain of N/10 procedures, each calling the one before;
* a path of N/2 way-points;
* a 1 MB title;
* 300 nested `repeat` blocks through `compile --dump ast`.

The slope between sizes is log(time ratio) / log(size ratio): 1.0 is linear.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def statements(n: int) -> str:
    half = n // 2
    lets = [f"let d{i} = {1 + i % 9} cm" for i in range(half)]
    acts = []
    for i in range(n - half):
        k = i % 4
        if k == 0:
            acts.append(f"goto ({1 + i % 13} m, {1 + i % 23} m) within d{i % half}")
        elif k == 1:
            acts.append(f"turn to {i % 360} deg")
        elif k == 2:
            acts.append(f"dig (5 m, 5 m) depth d{i % half}\ndump sample")
        else:
            acts.append("localize or retry 2")
    return 'mission "cost"\n' + "\n".join(lets + acts) + "\n"


def chain(n: int) -> str:
    procs = ["define p0() {\n  localize\n}"] + [f"define p{i}() {{\n  p{i - 1}()\n}}" for i in range(1, n)]
    return 'mission "chain"\n' + "\n".join(procs) + f"\np{n - 1}()\n"


def path(n: int) -> str:
    pts = " -> ".join(f"({1 + i % 13} m, {1 + (i // 13) % 23} m)" for i in range(n))
    return f'mission "path"\npath {pts}\n'


def title(n_bytes: int) -> str:
    return 'mission "' + "t" * n_bytes + '"\nlocalize\n'


def nested(depth: int) -> str:
    return 'mission "nest"\n' + "repeat 1 {\n" * depth + "localize\n" + "}\n" * depth


def measure(args: list[str]) -> tuple[float, float, int]:
    """(seconds, peak RSS MB, exit code) of one `rocky7 ARGS` process."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t0 = time.perf_counter()
    p = subprocess.Popen([sys.executable, "-m", "rocky7.cli", *args], cwd=ROOT, env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    return time.perf_counter() - t0, usage.ru_maxrss / 1024.0, p.returncode


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--sizes", default="1000,10000,100000")
    a = ap.parse_args()
    sizes = [int(s) for s in a.sizes.split(",")]
    cases: list[tuple[str, int, str, list[str]]] = []
    for n in sizes:
        cases.append(("statements", n, statements(n), ["check"]))
        cases.append(("statements", n, statements(n), ["compile", "-o", os.devnull]))
        cases.append(("procedure chain", n // 10, chain(max(n // 10, 2)), ["check"]))
        cases.append(("path points", n // 2, path(n // 2), ["check"]))
    cases.append(("title bytes", 1_000_000, title(1_000_000), ["check"]))
    cases.append(("title bytes", 1_000_000, title(1_000_000), ["compile", "-o", os.devnull]))
    cases.append(("nested repeats", 300, nested(300), ["compile", "--dump", "ast"]))
    with tempfile.TemporaryDirectory() as tmp:
        measure(["check", "missions/dig.r7"])  # warm lark's table cache
        rows = []
        for what, n, text, cmd in cases:
            f = Path(tmp) / "m.r7"
            f.write_text(text, encoding="utf-8")
            runs = [measure([*cmd[:1], str(f), *cmd[1:]]) for _ in range(a.runs)]
            t = statistics.median(r[0] for r in runs)
            m = statistics.median(r[1] for r in runs)
            codes = sorted({r[2] for r in runs})
            rows.append((what, n, cmd[0] + (" --dump ast" if "--dump" in cmd else ""), len(text), t, m, codes))
            print(f"{what:16s} {n:>9,} {rows[-1][2]:18s} {len(text) / 1e6:7.2f} MB  {t:7.2f} s  {m:7.0f} MB  exit {codes}",
                  flush=True)
    print("\nslopes (log time ratio / log size ratio, 1.0 = linear):")
    for key in sorted({(r[0], r[2]) for r in rows}):
        pts = [(r[1], r[4], r[5]) for r in rows if (r[0], r[2]) == key]
        for (n0, t0, m0), (n1, t1, m1) in zip(pts, pts[1:]):
            print(f"  {key[0]} {key[1]}: {n0:,} -> {n1:,}: time slope {math.log(t1 / t0) / math.log(n1 / n0):.2f}, "
                  f"memory {m0:.0f} -> {m1:.0f} MB")


if __name__ == "__main__":
    main()
