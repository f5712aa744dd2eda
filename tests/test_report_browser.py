"""Issue 14: a batch whose mission file and terrain path are named with markup, its report opened in a
real browser (Chromium, headless): no script of the names runs, no element of them is injected.

The markup, if it ran, would set an attribute on <body> (``data-pwned``); a control page holding the
same markup raw shows that the browser runs it and that the check sees it.  The DOM the browser built
(``--dump-dom``, after the page's scripts ran) is then searched for the attribute and for any script
element, image other than an embedded PNG, or event-handler attribute.
"""

from __future__ import annotations

import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest

from rocky7.cli import main
from rocky7.harness.batch import BatchPlan, run_batch
from test_batch_runners import synthetic_run

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--no-first-run", "--virtual-time-budget=3000"]

SCRIPT = "<script>document.body.setAttribute('data-pwned','script')</script>"
IMG = "\"><img src=x onerror=\"document.body.setAttribute('data-pwned','img')\">"
SVG = "<svg onload=\"document.body.setAttribute('data-pwned','svg')\">"


class Dom(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.bad: list[str] = []
        self.body: dict[str, str | None] = {}

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "body":
            self.body = a
        if tag in ("script", "iframe", "object", "embed"):
            self.bad.append(f"<{tag}>")
        if tag == "img" and not str(a.get("src", "")).startswith("data:image/png;base64,"):
            self.bad.append(f"<img src={a.get('src')!r}>")
        self.bad += [f"<{tag} {k}>" for k in a if k.startswith("on")]


def dom(page: Path, profile: Path) -> Dom:
    res = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--dump-dom", page.as_uri()],
                         capture_output=True, timeout=180)
    assert res.returncode == 0, res.stderr.decode("utf-8", "replace")[-2000:]
    d = Dom()
    d.feed(res.stdout.decode("utf-8", "replace"))
    return d


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (Debian package `chromium`): "
                    "the report is not opened in a real browser")
def _by_seed(spec, out_dir):
    """The synthetic runner with its outcome fixed by the seed (odd seeds fail): ``synthetic_run`` draws it from a
    hash of the mission's path, here under pytest's numbered tmp_path, so all 8 runs came out alike about once in
    60 suites."""
    import dataclasses

    s = synthetic_run(spec, out_dir)
    if (int(spec.seed or 0) % 2 == 1) == (s.status == "success"):
        ok = s.status != "success"
        s = dataclasses.replace(s, status="success" if ok else "failed",
                                failure_reason=None if ok else "no path found after 24 turns",
                                failed_command=None if ok else 3, failed_op=None if ok else "goto",
                                failed_source=None if ok else f"{spec.mission}:12:1")
        if out_dir is not None:
            (out_dir / "summary.json").write_text(s.to_json(), encoding="utf-8")
    return s


def test_markup_in_mission_and_terrain_names_never_runs_in_the_browser(tmp_path):
    # control: the same markup written raw into a page runs, and the check sees it
    control = tmp_path / "control.html"
    control.write_text(f'<!DOCTYPE html><html><head><link rel="icon" href="data:,"></head><body>{SCRIPT}</body></html>')
    c = dom(control, tmp_path / "prof-control")
    assert c.body.get("data-pwned") == "script" and "<script>" in c.bad

    # a real batch (the synthetic runner) of a mission file and a terrain file named with markup
    missions = tmp_path / "missions"
    missions.mkdir()
    mission = missions / f"{IMG}.r7"
    shutil.copy(ROOT / "tests" / "data" / "missions" / "batch_short.r7", mission)
    tdir = tmp_path / "terrains" / SCRIPT.split("/")[0]  # "<script>...<" a folder, "script>" the file's name
    tdir.mkdir(parents=True)
    terrain = tdir / (SCRIPT.split("/", 1)[1] + SVG + ".toml")
    shutil.copy(ROOT / "terrains" / "flat.toml", terrain)
    assert SCRIPT in str(terrain)
    out = tmp_path / "batch"
    plan = BatchPlan(missions=(str(mission),), terrains=(str(terrain), "flat"), seeds=(0, 1, 2, 3), perception="oracle")
    outcome = run_batch(plan, out, jobs=1, run_fn=_by_seed, progress=False, report=False)
    assert len(outcome.table) == 8 and set(outcome.table["status"]) == {"success", "failed"}
    run_dir = out / outcome.table.iloc[0]["run_dir"]
    (run_dir / "error.log").write_text(f"crash in {SCRIPT} {IMG}\n")
    assert main(["report", str(out)]) == 0
    report = out / "report"
    index_text = (report / "index.html").read_text()
    shown = IMG.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&#34;").replace("'", "&#39;")
    assert shown in index_text  # the name is there, as text

    pages = [report / "index.html", *sorted((report / "runs").glob("*.html"))[:3]]
    for n, page in enumerate(pages):
        d = dom(page, tmp_path / f"prof-{n}")
        assert "data-pwned" not in d.body, f"{page.name}: the markup ran ({d.body})"
        assert d.bad == [], f"{page.name}: injected {d.bad}"
