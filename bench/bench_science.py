"""Benchmark of the spectrometer + matcher: identification accuracy per material, per terrain and
against the signal-to-noise ratio, confidence calibration, and throughput.

    .venv/bin/python bench/bench_science.py [--n 1000] [--seed 0] [--out /tmp/rocky7-bench-science]

Prints Markdown tables (paste into bench/RESULTS-science.md) and writes confusion-matrix PNGs to --out.
Every reading goes through the full instrument model: its own dark and white reference with shot and
read noise, the target's dust coating mixed in, calibration (signal - dark) / (white - dark).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
import tomllib
from pathlib import Path

from machine import cpu_model  # bench/machine.py (the script's folder is on sys.path)

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rocky7.draw.science import draw_confusion  # noqa: E402
from rocky7.science.library import load_library  # noqa: E402
from rocky7.science.matching import Matcher, accuracy_by_material, confusion_table  # noqa: E402
from rocky7.science.spectrometer import Spectrometer, SpectrometerConfig  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def trial(lib, snr: float, dust: float, n: int, rng: np.random.Generator, method: str = "sam+dust"):
    sp = Spectrometer(lib, SpectrometerConfig(snr=snr))
    m = Matcher(lib, method)
    true, got, conf = [], [], []
    for name in lib.names:
        truth = (1 - dust) * lib.spectrum(name) + dust * lib.spectrum("soil")
        sc, _ = m.scores(sp.simulate_readings(truth, n, rng))
        best = sc.argmin(axis=1)
        true += [name] * n
        got += [m.names[i] for i in best]
        conf.append(m.confidences(sc)[np.arange(n), best])
    return confusion_table(true, got, lib.names), float(np.concatenate(conf).mean())


def _markdown(df: pd.DataFrame) -> str:
    """A DataFrame of fractions as a Markdown table (no tabulate dependency)."""
    head = "| material | " + " | ".join(map(str, df.columns)) + " |"
    sep = "| --- " * (len(df.columns) + 1) + "|"
    rows = [f"| {i} | " + " | ".join(f"{v:.3f}" for v in r) + " |" for i, r in zip(df.index, df.to_numpy())]
    return "\n".join([head, sep, *rows])


def machine() -> str:
    return (f"{cpu_model()}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}, NumPy {np.__version__}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=1000, help="noisy readings per material and setting")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("/tmp/rocky7-bench-science"))
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    lib = load_library()
    snr0 = SpectrometerConfig().snr
    print(f"machine: {machine()}\nn = {args.n} readings per material and setting, seed {args.seed}\n")

    # 1. per material at the default noise, clean and with the terrains' dust coating
    cols = {}
    for dust in (0.0, 0.2, 0.5):
        table, conf = trial(lib, snr0, dust, args.n, rng)
        cols[f"dust {dust:.0%}"] = accuracy_by_material(table)
        draw_confusion(table, args.out / f"confusion_snr{snr0:.0f}_dust{int(dust * 100)}.png",
                       title=f"SNR {snr0:.0f}, dust {dust:.0%}: accuracy {np.trace(table.to_numpy()) / table.to_numpy().sum():.1%}")
    per_mat = pd.DataFrame(cols)
    print(f"## Accuracy per material, default noise (SNR {snr0:.0f}, 1 scan), method sam+dust\n")
    print(_markdown(per_mat))
    print()
    # hard case: low SNR confusion, which pairs get confused
    table, _ = trial(lib, 50.0, 0.2, args.n, rng)
    draw_confusion(table, args.out / "confusion_snr50_dust20.png", title="SNR 50, dust 20 %")
    off = table.to_numpy().copy()
    np.fill_diagonal(off, 0)
    pairs = sorted(((off[i, j], lib.names[i], lib.names[j]) for i in range(off.shape[0])
                    for j in range(off.shape[1]) if off[i, j]), reverse=True)[:6]
    print("## Most frequent confusions at SNR 50, dust 20 %\n")
    print("| true | identified as | fraction |\n| --- | --- | --- |")
    for c, t, g in pairs:
        print(f"| {t} | {g} | {c / args.n:.3f} |")
    print()

    # 2. per terrain (material mix and dust coating from terrains/*.toml)
    print(f"## Per terrain at the default noise (SNR {snr0:.0f}) and at SNR 50\n")
    print("| terrain | SNR | dust coating | rock-weighted accuracy | worst material (accuracy) |\n"
          "| --- | --- | --- | --- | --- |")
    for path in sorted((ROOT / "terrains").glob("*.toml")):
        doc = tomllib.loads(path.read_text())
        mats = doc.get("rocks", {}).get("materials")
        dust = float(doc.get("soil", {}).get("dust_coating", 0.0))
        if not mats:
            print(f"| {path.stem} | | {dust:.2f} | (no rock materials in the file) | |")
            continue
        for snr in (snr0, 50.0):
            table, _ = trial(lib, snr, dust, args.n, rng)
            acc = accuracy_by_material(table)
            w = pd.Series(mats, dtype=float)
            weighted = float((acc[w.index] * w).sum() / w.sum())
            worst = acc[w.index].idxmin()
            print(f"| {path.stem} | {snr:.0f} | {dust:.2f} | {weighted:.4f} | {worst} ({acc[worst]:.3f}) |")
    print()

    # 3. accuracy against SNR
    print("## Mean accuracy over the 10 materials against SNR (and mean confidence of the choice)\n")
    print("| SNR | sam+dust, clean | sam+dust, dust 20 % | sam, clean | sam, dust 20 % | "
          "confidence (sam+dust, dust 20 %) |\n| --- | --- | --- | --- | --- | --- |")
    for snr in (1000, 500, 250, 100, 50, 25, 10, 5):
        row = []
        for method, dust in (("sam+dust", 0.0), ("sam+dust", 0.2), ("sam", 0.0), ("sam", 0.2)):
            table, conf = trial(lib, snr, dust, args.n // 2, rng, method)
            row.append(np.trace(table.to_numpy()) / table.to_numpy().sum())
            if (method, dust) == ("sam+dust", 0.2):
                c = conf
        print(f"| {snr} | " + " | ".join(f"{v:.3f}" for v in row) + f" | {c:.3f} |")
    print()

    # 4. throughput
    sp, m = Spectrometer(lib), Matcher(lib)
    spectra = sp.simulate_readings(lib.spectrum("basalt"), 10000, rng)
    t_sim, t_match, t_one = [], [], []
    for _ in range(5):
        t0 = time.perf_counter()
        sp.simulate_readings(lib.spectrum("basalt"), 10000, rng)
        t_sim.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        m.identify(spectra)
        t_match.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        for k in range(200):
            m.match(spectra[k])
        t_one.append((time.perf_counter() - t0) / 200)
    print("## Throughput (median of 5)\n")
    print("| what | time |\n| --- | --- |")
    print(f"| simulate 10 000 calibrated readings (vectorised) | {np.median(t_sim) * 1e3:.1f} ms |")
    print(f"| identify 10 000 readings (vectorised, sam+dust) | {np.median(t_match) * 1e3:.1f} ms |")
    print(f"| one `Matcher.match` (ranked list, confidence) | {np.median(t_one) * 1e6:.0f} us |")
    print(f"\nconfusion PNGs in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
