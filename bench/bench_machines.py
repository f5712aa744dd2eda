"""How far two machines' run summaries of the same runs differ (issue 12).

    .venv/bin/python bench/bench_machines.py record    # run the cases here, write bench/machines/<cpu>.json
    .venv/bin/python bench/bench_machines.py compare   # every pair of recorded machines -> a table (markdown)

The same code and seed give byte-identical runs on one machine; another CPU picks other SIMD paths in
NumPy's float64 transcendental functions, other OpenBLAS kernels and other OpenCV code paths, about 1 ulp
apart, and a long run can grow such a difference.  ``record`` runs the cases below in one process and
stores each summary's fields at full precision with the machine (CPU model, NumPy, OpenCV, Python);
``compare`` prints, for each pair of machines and each float field, the largest absolute and relative
difference over the runs both recorded, the runs whose discrete fields differ, and whether each
difference is within the tolerance that tests/golden comparisons use
(``rocky7.harness.summary.SUMMARY_TOLERANCES``).

Cases: the five shipped missions on their own terrain and seed with stereo perception (the product's
main job), and the run-summary goldens' cases (the five missions on `flat` and `mars_nominal`, oracle
perception, plus seismometer seed 1 and sample_return seed 5).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import re
import sys
from dataclasses import asdict
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the rocky7 command sets it (rocky7/cli.py)
os.environ.setdefault("ROCKY7_TERRAIN_CACHE", "off")

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "bench" / "machines"
MISSIONS = ("dig", "sample_return", "seismometer", "spectro_survey", "marsyard_tour")


def cases() -> list[tuple[str, dict]]:
    """(name, RunSpec keyword arguments) of every case, in a fixed order."""
    out: list[tuple[str, dict]] = []
    for m in MISSIONS:
        out.append((f"{m}-own-stereo", {"mission": f"missions/{m}.r7"}))
    for t in ("flat", "mars_nominal"):
        for m in MISSIONS:
            out.append((f"{m}-{t}-oracle", {"mission": f"missions/{m}.r7", "terrain": t, "perception": "oracle"}))
    out.append(("seismometer-mars_nominal-seed1-oracle",
                {"mission": "missions/seismometer.r7", "terrain": "mars_nominal", "seed": 1, "perception": "oracle"}))
    out.append(("sample_return-mars_nominal-seed5-oracle",
                {"mission": "missions/sample_return.r7", "terrain": "mars_nominal", "seed": 5, "perception": "oracle"}))
    return out


def record(only: list[str] | None) -> Path:
    sys.path.insert(0, str(ROOT))
    os.chdir(ROOT)
    from tqdm import tqdm

    from rocky7.harness.run import run_mission
    from rocky7.harness.summary import RunSpec
    from rocky7.provenance import machine_info

    info = machine_info()
    runs: dict[str, dict] = {}
    todo = [c for c in cases() if not only or c[0] in only]
    for name, kw in tqdm(todo, desc="runs", unit="run"):
        s = run_mission(RunSpec(**kw), None)
        d = asdict(s)
        for k in ("wall_time_s", "run_dir"):
            d.pop(k, None)
        runs[name] = d
    slug = re.sub(r"[^a-z0-9]+", "-", info["cpu"].lower()).strip("-") or "unknown-cpu"
    path = OUT / f"{slug}.json"
    OUT.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"machine": info, "runs": runs}, indent=1, sort_keys=True) + "\n")
    print(f"wrote {path.relative_to(ROOT)} ({len(runs)} runs)")
    return path


def compare() -> str:
    sys.path.insert(0, str(ROOT))
    from rocky7.harness.summary import flatten_summary, tolerance_for, within_tolerance

    recs = {p.stem: json.loads(p.read_text()) for p in sorted(OUT.glob("*.json"))}
    lines = []
    for a, b in itertools.combinations(sorted(recs), 2):
        ma, mb = recs[a]["machine"], recs[b]["machine"]
        common = sorted(set(recs[a]["runs"]) & set(recs[b]["runs"]))
        lines.append(f"### {ma['cpu']} (NumPy {ma.get('numpy', '?')}, OpenCV {ma.get('opencv', '?')}) "
                     f"against {mb['cpu']} (NumPy {mb.get('numpy', '?')}, OpenCV {mb.get('opencv', '?')})")
        lines.append("")
        lines.append(f"{len(common)} runs recorded on both: {', '.join(common)}.")
        lines.append("")
        worst: dict[str, tuple[float, float, str]] = {}
        discrete: list[str] = []
        for run in common:
            fa, fb = flatten_summary(recs[a]["runs"][run]), flatten_summary(recs[b]["runs"][run])
            for k in sorted(set(fa) | set(fb)):
                va, vb = fa.get(k), fb.get(k)
                if isinstance(va, float) and isinstance(vb, float) and not isinstance(va, bool):
                    d = abs(va - vb)
                    r = d / max(abs(va), abs(vb), 1e-300)
                    if k not in worst or d > worst[k][0]:
                        worst[k] = (d, r, run)
                elif va != vb:
                    discrete.append(f"{run}: {k} {va!r} / {vb!r}")
        lines.append("| field | largest difference | relative | in run | tolerance | within |")
        lines.append("|---|---|---|---|---|---|")
        for k, (d, r, run) in sorted(worst.items()):
            tol = tolerance_for(k)
            ok = "n/a" if tol is None else ("yes" if within_tolerance(k, 0.0, d) else "**no**")
            lines.append(f"| `{k}` | {d:.3g} | {r:.2g} | {run} | {tol.describe() if tol else '-'} | {ok} |")
        lines.append("")
        lines.append("Discrete fields that differ: " + ("none." if not discrete else "; ".join(discrete)))
        lines.append("")
    text = "\n".join(lines)
    print(text)
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=("record", "compare"))
    ap.add_argument("--only", nargs="*", help="record only these cases (names as in cases())")
    a = ap.parse_args()
    if a.what == "record":
        record(a.only)
    else:
        compare()


if __name__ == "__main__":
    main()
