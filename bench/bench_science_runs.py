"""Spectrometer identification in real mission runs: true material under the spot vs the best library match.

Runs the rock-survey missions (spectro_survey, marsyard_tour) on the Viking terrain types over seeds,
with ORACLE perception for the navigator (the science chain -- designation, stereo re-acquisition,
positioning by eqs. 1-9 from the estimated pose, the spot the world computes from the true pose, the
instrument model, the matcher -- is the same as with stereo navigation), collects every row of each run's
spectra.csv and prints Markdown tables: accuracy per true material and per terrain, how often the spot
landed on the designated rock at all, and the confusion counts.

    .venv/bin/python bench/bench_science_runs.py --terrains mars_nominal,vl1,vl2 --seeds 0-4
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import sys
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rocky7.harness.run import run_mission  # noqa: E402
from rocky7.harness.summary import RunSpec  # noqa: E402

os.environ["ROCKY7_TERRAIN_CACHE"] = "off"  # runs generate their terrains, as the figures recorded before the cache did


def seeds(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b or a) + 1))


def grouped(rows: list[dict], key: str):
    """(value, its rows, how many, how many matched) for each value of ``key``, in order."""
    groups = defaultdict(list)
    for r in rows:
        groups[r[key]].append(r)
    for value, rr in sorted(groups.items()):
        yield value, rr, len(rr), sum(int(r["matched"]) for r in rr)


SURVEY_ROCKS = 3  # rocks per generated survey mission
SURVEY_DIAMETER = (0.12, 0.40)  # [m] rocks the operators would pick: measurable, one arm's length or less
SURVEY_HEIGHT = (0.03, 0.15)  # [m] lower than the 16 cm ground clearance
SURVEY_CLEAR = 0.8  # [m] no rock taller than SURVEY_CLEAR_HEIGHT within this of the target's edge
SURVEY_CLEAR_HEIGHT = 0.10  # [m]
SURVEY_RANGE = (2.0, 7.0)  # [m] from the lander (inside the fix range)


def survey_mission(terrain: str, seed: int, folder: Path) -> Path | None:
    """A spectrometer survey written for this terrain and seed, as the operators would plan it from the
    lander's images (here from the ground truth, on the judge's side): up to ``SURVEY_ROCKS`` measurable
    rocks standing alone, each visited with `goto ... within 60 cm` and read with `spectrometer`; the
    rocks are taken in order of distance from the lander.  None when the seed has no such rock."""
    import numpy as np

    from rocky7.world.terrain import DEFAULT_LANDER, load_terrain

    t = load_terrain(terrain, seed)
    lx, ly = DEFAULT_LANDER
    picked = []
    order = np.argsort(np.hypot(t.rock_x - lx, t.rock_y - ly))
    for i in order:
        r = t.rocks[int(i)]
        dist = float(np.hypot(r.x - lx, r.y - ly))
        if not (SURVEY_RANGE[0] <= dist <= SURVEY_RANGE[1]):
            continue
        if not (SURVEY_DIAMETER[0] <= r.diameter <= SURVEY_DIAMETER[1] and SURVEY_HEIGHT[0] <= r.height <= SURVEY_HEIGHT[1]):
            continue
        edge = np.hypot(t.rock_x - r.x, t.rock_y - r.y) - 0.5 * (t.rock_diameter + r.diameter)
        near = (edge < SURVEY_CLEAR) & (t.rock_height > SURVEY_CLEAR_HEIGHT)
        near[int(i)] = False
        if near.any() or any(np.hypot(r.x - q.x, r.y - q.y) < 2.0 for q in picked):
            continue
        picked.append(r)
        if len(picked) == SURVEY_ROCKS:
            break
    if not picked:
        return None
    lines = [f'mission "spectrometer survey, {terrain} seed {seed}"', f"terrain {terrain} seed {seed}", "time 10:30",
             ""]
    for k, r in enumerate(picked):
        lines.append(f"target r{k} = rock near ({r.x:.2f} m, {r.y:.2f} m) within 10 cm   # {r.diameter * 100:.0f} cm")
    lines += ["", "calibrate spectrometer"]
    for k, _ in enumerate(picked):  # the side approach (the default) and the down approach in turn
        how = " approach down" if k % 2 else ""
        lines += ["localize or skip", f"goto r{k} within 60 cm or skip", f"spectrometer r{k}{how} or skip"]
    p = folder / f"survey-{terrain}-{seed}.r7"
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--missions", default="spectro_survey,marsyard_tour",
                    help="shipped missions (names in missions/), or 'survey': a survey written for each terrain and "
                         "seed (survey_mission)")
    ap.add_argument("--terrains", default="mars_nominal,vl1,vl2")
    ap.add_argument("--seeds", default="0-4")
    a = ap.parse_args(argv)
    rows: list[dict] = []
    runs = Counter()
    asked: Counter = Counter()  # spectrometer commands per terrain
    faults: Counter = Counter()  # (terrain, category) of the spectrometer faults
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for terrain in a.terrains.split(","):
            for m in a.missions.split(","):
                for s in seeds(a.seeds):
                    out = Path(tmp) / f"{m}-{terrain}-{s}"
                    path = survey_mission(terrain, s, Path(tmp)) if m == "survey" else Path(f"missions/{m}.r7")
                    if path is None:
                        runs[(terrain, "no survey rock")] += 1
                        continue
                    summ = run_mission(RunSpec(str(path), terrain=terrain, seed=s, perception="oracle"), out)
                    runs[(terrain, summ.status)] += 1
                    for line in (out / "events.jsonl").read_text(encoding="utf-8").splitlines():
                        e = json.loads(line)
                        if e.get("op") == "spectrometer" and e["event"] == "command-start" and "(attempt 1)" in e["detail"]:
                            asked[terrain] += 1
                        elif e.get("op") == "spectrometer" and e["event"] == "fault":
                            faults[(terrain, e.get("data", {}).get("category", "?"))] += 1
                    f = out / "spectra.csv"
                    if f.exists():
                        with f.open() as fh:
                            for r in csv.DictReader(fh):
                                r["terrain"] = terrain
                                rows.append(r)
    wall = time.perf_counter() - t0
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}; "
          f"{sum(runs.values())} runs in {wall:.0f} s; run status: "
          + ", ".join(f"{t} {st} {n}" for (t, st), n in sorted(runs.items())))
    print(f"\n{len(rows)} readings\n")
    print("| terrain | readings | matched | accuracy | spot on the target rock (mean fraction) | mean confidence |")
    print("| --- | --- | --- | --- | --- | --- |")
    for t, rr, n, k in grouped(rows, "terrain"):
        on = [float(r["on_target"]) for r in rr if r["on_target"] != ""]
        conf = sum(float(r["confidence"]) for r in rr) / n
        mean_on = f"{sum(on) / len(on):.3f}" if on else "-"
        print(f"| {t} | {n} | {k} | {k / n:.3f} | {mean_on} | {conf:.3f} |")
    print("\n| true material | readings | matched | accuracy | most common best match |")
    print("| --- | --- | --- | --- | --- |")
    for mat, rr, n, k in grouped(rows, "true_material"):
        common = Counter(r["best_match"] for r in rr).most_common(2)
        print(f"| {mat} | {n} | {k} | {k / n:.3f} | {', '.join(f'{b} ({c})' for b, c in common)} |")
    hit = [r for r in rows if r["on_target"] != "" and float(r["on_target"]) >= 0.5]
    if hit:
        k = sum(int(r["matched"]) for r in hit)
        print(f"\nreadings with at least half the spot on the target rock: {len(hit)}, matched {k} ({k / len(hit):.3f})")
    print("\n| terrain | spectrometer commands | readings | readings on target (>= half the spot on the rock) "
          "| faults by category |")
    print("| --- | --- | --- | --- | --- |")
    for t in a.terrains.split(","):
        rr = [r for r in rows if r["terrain"] == t]
        on = sum(1 for r in rr if r["on_target"] != "" and float(r["on_target"]) >= 0.5)
        fl = ", ".join(f"{c} {n}" for (tt, c), n in sorted(faults.items()) if tt == t) or "-"
        frac = f"{on} ({on / len(rr):.3f})" if rr else "-"
        print(f"| {t} | {asked[t]} | {len(rr)} | {frac} | {fl} |")
    mism = Counter((r["true_material"], r["best_match"]) for r in rows if r["matched"] != "1")
    if mism:
        print("\nmismatches (true -> best): " + ", ".join(f"{t} -> {b}: {c}" for (t, b), c in mism.most_common()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
