"""Fuzz: corrupted results files through the real `rocky7 report` and `rocky7 compare` (issue 14).

Every case: exit 0, 1 or 2, no traceback, no hang, peak memory under the frame's bound; and when a page
is written, it holds no element or attribute the input smuggled in (no script, no image but the run's
own embedded pictures, no event handler) and nothing of the files outside the batch folder (a canary
folder beside it, which hostile run_dir values point at).  Three families: random text edits of a good
results.csv, one cell of a good table set to a hostile value (markup, path tricks, extreme numbers),
and results.jsonl rows with hostile JSON values.
"""

from __future__ import annotations

import base64
import csv
import io
import json
import shutil
from html.parser import HTMLParser
from pathlib import Path

import pytest
from fuzzkit import (EXTREME_NUMBERS, MARKUP, PATH_TRICKS, assert_all_clean, assert_clean, fuzz_cases, fuzz_rng,
                     mutate_text, run_cli_many)

PNG = base64.b64decode("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNk+M9QDwADhgGAWjR9awAAAABJRU5ErkJggg==")
CANARY = "CANARY-7f3a"
COLUMNS = ["mission", "terrain", "seed", "perception", "status", "failure_reason", "failed_command", "failed_op",
           "failed_source", "commands_done", "commands_total", "sim_time_s", "distance_m", "path_efficiency",
           "collisions", "max_tilt_rad", "energy_Wh", "stereo_frames", "burial_ok", "seismometer_cover_m",
           "wall_time_s", "run_dir"]


def _good_rows() -> list[dict]:
    rows = []
    for seed, (status, reason) in enumerate([("success", ""), ("failed", "energy budget exceeded"), ("success", ""),
                                            ("error", "crash: ValueError: x")]):
        rows.append({"mission": "missions/dig.r7", "terrain": ["vl1", "vl2"][seed % 2], "seed": seed,
                     "perception": "oracle", "status": status, "failure_reason": reason,
                     "failed_command": 3 if status == "failed" else "", "failed_op": "dig" if reason else "",
                     "failed_source": "missions/dig.r7:9:1" if reason else "", "commands_done": 2 + seed % 2,
                     "commands_total": 4, "sim_time_s": 10.5 + seed, "distance_m": 1.25 * seed,
                     "path_efficiency": 0.8, "collisions": 0, "max_tilt_rad": 0.05, "energy_Wh": 0.5 + seed,
                     "stereo_frames": seed, "burial_ok": "", "seismometer_cover_m": "", "wall_time_s": 1.0,
                     "run_dir": f"runs/dig-seed{seed}"})
    return rows


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def _world(tmp_path: Path) -> tuple[Path, Path, list[str]]:
    """A good batch folder (results.csv, run folders with a picture, log and events), a canary folder
    beside it, and the hostile run_dir values that point at the canary."""
    outside = tmp_path / "outside"
    (outside / "runs" / "x").mkdir(parents=True)
    for d in (outside, outside / "runs" / "x"):
        (d / "error.log").write_text(f"{CANARY} log\n")
        (d / "events.jsonl").write_text(json.dumps({"event": CANARY}) + "\n")
        (d / "secret.png").write_bytes(PNG + CANARY.encode())
    good = tmp_path / "good"
    for r in _good_rows():
        rd = good / r["run_dir"]
        rd.mkdir(parents=True)
        (rd / "trajectory.png").write_bytes(PNG)
        (rd / "events.jsonl").write_text(json.dumps({"t": 1.0, "event": "start"}) + "\n")
    (good / "runs" / "dig-seed3" / "error.log").write_text("Traceback-free crash log\n")
    (good / "runs" / "dig-seed0" / "leak.png").symlink_to(outside / "secret.png")
    (good / "runs" / "dig-seed1" / "leak").symlink_to(outside / "runs")
    (good / "results.csv").write_text(_csv(_good_rows()))
    tricks = [str(outside), str(outside / "runs" / "x"), "../outside", "runs/../../outside/runs/x",
              "runs/dig-seed1/leak/x", *PATH_TRICKS]
    return good, outside, tricks


class _Tags(HTMLParser):
    """Start tags a page must not hold: active or loading elements (the pages have none of their own
    but the icon link ``data:,``), images other than embedded PNGs, event handlers, links out."""

    ACTIVE = ("script", "iframe", "object", "embed", "base", "form", "frame", "applet")

    def __init__(self) -> None:
        super().__init__()
        self.bad: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag in self.ACTIVE or (tag == "link" and a.get("href") != "data:,"):
            self.bad.append(f"<{tag}>")
        if tag == "img" and not str(a.get("src", "")).startswith("data:image/png;base64,"):
            self.bad.append(f"<img src={a.get('src')!r}>")
        for k, v in a.items():
            if k.startswith("on"):
                self.bad.append(f"<{tag} {k}=...>")
            if tag == "a" and k == "href" and v and not v.startswith(("runs/", "#", "../index.html")):
                self.bad.append(f"<a href={v!r}>")


def _page_problems(out: Path) -> list[str]:
    bad = []
    canary_b64 = base64.b64encode(PNG + CANARY.encode()).decode()[:-12]
    for page in out.rglob("*.html"):
        text = page.read_text(encoding="utf-8", errors="replace")
        p = _Tags()
        p.feed(text)
        bad += [f"{page.name}: {b}" for b in p.bad]
        if CANARY in text or canary_b64 in text:
            bad.append(f"{page.name}: holds a file from outside the batch folder")
        if text.count("<head") != 1 or text.count("<body") != 1:
            bad.append(f"{page.name}: an element was injected into the page structure")
    return bad


def _cases(tmp_path: Path, good: Path, family: str, writers: list) -> list[tuple[str, list[str], Path]]:
    """Each writer fills a copy of the good batch folder; then it is reported and compared with the good one."""
    cases = []
    for n, write in enumerate(writers):
        b = tmp_path / "cases" / f"{family}{n}"
        shutil.copytree(good, b, symlinks=True)
        src = write(b)
        cases.append((family, ["report", str(src), "-o", str(b / "report")], b / "report"))
        cases.append((family, ["compare", str(src), str(good), "-o", str(b / "cmp")], b / "cmp"))
    return cases


def _text_edits(tmp_path: Path, good: Path, tricks: list[str], rng) -> list:
    text = (good / "results.csv").read_text()
    writers = []
    for _ in range(fuzz_cases(3)):
        mutated = mutate_text(text, rng, extra_tokens=tuple(tricks) + (",", "\n", '"', "\r\n", ",,,,"))

        def write(b: Path, t: str = mutated) -> Path:
            (b / "results.csv").write_text(t, encoding="utf-8")
            return b
        writers.append(write)
    return _cases(tmp_path, good, "text", writers)


def _hostile_cells(tmp_path: Path, good: Path, tricks: list[str], rng) -> list:
    writers = []
    for _ in range(fuzz_cases(5)):
        rows = _good_rows()
        for _ in range(int(rng.integers(1, 3))):
            r = rows[int(rng.integers(0, len(rows)))]
            col = COLUMNS[int(rng.integers(0, len(COLUMNS)))]
            pool = tricks if col == "run_dir" else (list(MARKUP) + tricks if col in (
                "mission", "terrain", "failure_reason", "failed_op", "failed_source", "perception", "status")
                else list(EXTREME_NUMBERS))
            r[col] = pool[int(rng.integers(0, len(pool)))]

        def write(b: Path, rows: list[dict] = rows) -> Path:
            (b / "results.csv").write_text(_csv(rows), encoding="utf-8")
            return b
        writers.append(write)
    return _cases(tmp_path, good, "cell", writers)


HOSTILE_JSON = [1e308, -1e308, 10**23, -(10**23), 2**63, -1, 0.5, True, None, "", [], [1, 2], {}, {"a": [1]},
                [[[[[[[[[[1]]]]]]]]]], *MARKUP, *PATH_TRICKS, "1e23", "nan", "Infinity"]


def _hostile_json(tmp_path: Path, good: Path, tricks: list[str], rng) -> list:
    writers = []
    for _ in range(fuzz_cases(3)):
        rows = [{k: v for k, v in r.items() if v != ""} for r in _good_rows()]
        for _ in range(int(rng.integers(1, 4))):
            r = rows[int(rng.integers(0, len(rows)))]
            col = COLUMNS[int(rng.integers(0, len(COLUMNS)))]
            pool = HOSTILE_JSON + tricks
            if rng.random() < 0.15:
                r.pop(col, None)
            else:
                r[col] = pool[int(rng.integers(0, len(pool)))]
        lines = [json.dumps(r) for r in rows]
        if rng.random() < 0.3:
            lines.append(lines[int(rng.integers(0, len(lines)))][: int(rng.integers(1, 40))])  # cut short
        body = "\n".join(lines) + ("\n" if rng.random() < 0.7 else "")

        def write(b: Path, body: str = body) -> Path:
            (b / "results.csv").unlink()
            (b / "results.jsonl").write_text(body, encoding="utf-8")
            return b / "results.jsonl"
        writers.append(write)
    return _cases(tmp_path, good, "json", writers)


@pytest.fixture(scope="module")
def outcome(tmp_path_factory):
    """Every family's cases run in one child (the imports paid once): (family, result, out folder)."""
    tmp_path = tmp_path_factory.mktemp("fuzz_results")
    good, _, tricks = _world(tmp_path)
    cases = [("control", ["report", str(good), "-o", str(tmp_path / "control")], tmp_path / "control")]
    for family in (_text_edits, _hostile_cells, _hostile_json):
        cases += family(tmp_path, good, tricks, fuzz_rng(f"test_fuzz_results.{family.__name__}"))
    results = run_cli_many([c[1] for c in cases], cwd=tmp_path)
    return [(fam, r, out) for (fam, _, out), r in zip(cases, results)]


def _check(outcome, family: str) -> None:
    mine = [(r, out) for fam, r, out in outcome if fam == family]
    assert mine
    assert_all_clean([r for r, _ in mine], note=family)
    bad = []
    for r, out in mine:
        if out.exists():
            bad += [f"rocky7 {' '.join(r.args)}: {b}" for b in _page_problems(out)]
        if r.returncode == 1:
            assert "rocky7: error:" in r.stderr, r.describe()
    assert bad == [], "\n".join(bad[:10])


def test_the_good_batch_reports_cleanly(outcome):
    """The control: the good batch's report embeds its own pictures and none of the canary's."""
    (_, r, out), = [c for c in outcome if c[0] == "control"]
    assert_clean(r, codes=(0,))
    assert _page_problems(out) == []
    page = (out / "runs" / "dig-seed0.html").read_text()
    assert page.count('src="data:image/png;base64,') == 1  # trajectory.png; leak.png is a symlink out


def test_text_edits_of_a_results_table(outcome):
    _check(outcome, "text")


def test_one_hostile_cell(outcome):
    _check(outcome, "cell")


def test_hostile_json_lines(outcome):
    _check(outcome, "json")
