"""The planner's page in a real browser (issue 16): Debian's Chromium driven by Playwright (the Python
package's driver, never `playwright install`: the browser is /usr/bin/chromium, installed by .ci/run).

Open the page, click two way-points and a soil target on the panorama, see them in the text and on the
top view, introduce an error and see its diagnostic at its line, save, run, and see the trajectory and
the summary; no console errors.  Screenshots go to reports/test-screenshots/.
"""

from __future__ import annotations

import re
import shutil
import socket
import threading
import time
from pathlib import Path
from urllib.parse import urljoin

import pytest

from gctl_util import good_clicks, small_site

ROOT = Path(__file__).resolve().parents[1]
SHOTS = ROOT / "reports" / "test-screenshots"
CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
# the flags that work on this kind of machine (closed network: no background connections)
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync"]
RUN_TIMEOUT_MS = 300_000  # a short mission's run on a loaded 2-core machine

try:
    from playwright.sync_api import sync_playwright
except ImportError:  # pragma: no cover - the test extra installs it
    sync_playwright = None

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (Debian package `chromium`; .ci/run "
                                                "installs it where it can)"),
    pytest.mark.skipif(sync_playwright is None, reason="the Python package playwright is not installed "
                                                       "(pip install -e '.[test]')"),
]


@pytest.fixture
def server(tmp_path, monkeypatch):
    """The planner's app served by uvicorn on 127.0.0.1 in this process, started in ``tmp_path``."""
    import uvicorn

    from rocky7.gctl.server import Planner, make_app

    monkeypatch.chdir(tmp_path)
    site = small_site()
    planner = Planner(site, tmp_path, mission=None, terrain=None, seed=None)
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.bind(("127.0.0.1", 0))
    srv = uvicorn.Server(uvicorn.Config(make_app(planner), log_level="warning", access_log=False))
    th = threading.Thread(target=srv.run, kwargs={"sockets": [sock]}, daemon=True)
    th.start()
    t0 = time.monotonic()
    while not srv.started:
        assert time.monotonic() - t0 < 30, "the planner's server did not start"
        time.sleep(0.05)
    port = sock.getsockname()[1]
    yield planner, site, f"http://127.0.0.1:{port}/?token={planner.token}"
    planner.runs.stop_all()
    srv.should_exit = True
    th.join(15)
    sock.close()


def _pixel(page, x: float, y: float) -> list[int]:
    """RGBA of the top view's canvas at site point (x, y) [m]."""
    return page.evaluate("""([x, y]) => {
        const [px, py] = siteToTop(x, y);
        return Array.from(document.getElementById('top-canvas').getContext('2d')
                          .getImageData(Math.round(px), Math.round(py), 1, 1).data);
    }""", [x, y])


def _click_frame(page, frame: int, u: float, v: float, width: int, height: int) -> None:
    loc = page.locator(f"#frame-{frame}")
    loc.scroll_into_view_if_needed()
    box = loc.bounding_box()
    loc.click(position={"x": (u + 0.5) * box["width"] / width, "y": (v + 0.5) * box["height"] / height})


def test_plan_a_mission_in_chromium(server, tmp_path):
    planner, site, url = server
    SHOTS.mkdir(parents=True, exist_ok=True)
    clicks = good_clicks(site, 3)
    assert len(clicks) == 3, "the small site should offer three designatable points"
    W, H = site.frames[0].left.shape[1], site.frames[0].left.shape[0]
    errors: list[str] = []
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(str(tmp_path / "profile"), executable_path=CHROMIUM,
                                                   headless=True, args=FLAGS, viewport={"width": 1500, "height": 1000})
        try:
            page = ctx.new_page()
            page.on("console", lambda m: errors.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(f"page error: {e}"))
            page.goto(url)
            page.wait_for_selector("body[data-ready='1']", timeout=30_000)
            page.wait_for_function("Array.from(document.querySelectorAll('img.frame'))"
                                   ".every(i => i.complete && i.naturalWidth > 0)", timeout=30_000)
            assert page.locator("img.frame").count() == len(site.frames)

            # two way-points and a soil target, by clicking the panorama
            names = []
            for (frame, u, v, d), kind in zip(clicks, ("waypoint", "waypoint", "soil")):
                _click_frame(page, frame, u, v, W, H)
                page.wait_for_selector("#des-actions:not([hidden])", timeout=20_000)
                shown = page.text_content("#des-result")
                # the browser's click lands within a fraction of a pixel of (u, v): the same point, to a few cm
                m = re.search(r"Designated \(([-\d.]+) m, ([-\d.]+) m\).*expected error ±([\d.]+) m", shown)
                assert m, shown
                assert abs(float(m[1]) - d.x) < 0.05 and abs(float(m[2]) - d.y) < 0.05
                assert float(m[3]) == pytest.approx(d.error_m, abs=0.02)
                page.click(f"#add-{kind}")
                page.wait_for_selector("#des-actions", state="hidden")
                names.append({"waypoint": "wp", "soil": "soil"}[kind])
            page.screenshot(path=str(SHOTS / "gctl-1-planned.png"))
            text = page.input_value("#text")
            for (frame, u, v, d), name in zip(clicks, ("wp1", "wp2", "soil1")):
                m = re.search(rf"^target {name} = \(([-\d.]+) m, ([-\d.]+) m\) .*# lander stereo: frame {frame} "
                              r".*expected error (\d+) cm$", text, re.M)
                assert m, text
                assert abs(float(m[1]) - d.x) < 0.05 and abs(float(m[2]) - d.y) < 0.05
                assert abs(int(m[3]) - d.error_m * 100) <= 2  # the expected error, written into the mission
            assert "goto wp1" in text and "goto wp2" in text and "spectrometer soil1 approach down" in text
            # ... compiled and drawn: on the top view (markers' colours at their site points) and the panorama
            page.wait_for_function("document.getElementById('top-canvas').dataset.marks >= 3", timeout=20_000)
            blue, green = [79, 195, 247], [129, 199, 132]
            for (frame, u, v, d), colour in zip(clicks, (blue, blue, green)):
                rgba = _pixel(page, d.x, d.y)
                assert all(abs(a - b) <= 8 for a, b in zip(rgba[:3], colour)), rgba
            for name in ("wp1", "wp2", "soil1"):
                assert page.locator(f".mark.plan[data-name='{name}']").count() >= 1

            # an error: its diagnostic at its line, with the compiler's message
            lines = text.rstrip("\n").split("\n")
            at = next(i for i, line in enumerate(lines) if line.startswith("return to lander"))
            bad = lines[:at] + ["dig wp1 depth 12 cm"] + lines[at:]
            page.fill("#text", "\n".join(bad) + "\n")
            line_no = at + 1
            page.wait_for_selector(f"#gutter #line-{line_no}.error", timeout=20_000)
            diag = page.locator(f"#diagnostics li.error[data-line='{line_no}']").first
            assert "dig depth 12 cm is deeper than the arm reaches (10 cm)" in diag.text_content()
            assert f":{line_no}:" in diag.text_content()
            page.screenshot(path=str(SHOTS / "gctl-2-diagnostic.png"))
            page.fill("#text", text)
            page.wait_for_function("document.getElementById('status').textContent === 'compiled'", timeout=20_000)
            assert page.locator("#diagnostics li.error").count() == 0

            # save, then run
            page.fill("#path", "planned.r7")
            page.click("#save")
            page.wait_for_function("document.getElementById('status').textContent.startsWith('saved')")
            assert (tmp_path / "planned.r7").read_text(encoding="utf-8") == page.input_value("#text")
            page.click("#run")
            page.wait_for_selector("#run-summary tr[data-key='status']", timeout=RUN_TIMEOUT_MS)
            status = page.text_content("#run-summary tr[data-key='status'] td:nth-child(2)")
            assert status in ("success", "failed"), status
            n_traj = page.evaluate("state.trajectory.length")
            assert n_traj >= 2
            red = page.evaluate("""() => {
                const c = document.getElementById('top-canvas');
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let n = 0;
                for (let i = 0; i < d.length; i += 4) if (d[i] > 240 && d[i + 1] < 100 && d[i + 2] < 100) n++;
                return n;
            }""")
            assert red > 20, "the trajectory is drawn over the top view"
            if status == "failed":  # the failure and its source line are shown
                assert page.locator("#run-summary tr[data-key='failure']").count() == 1
                assert page.locator("#gutter .failed").count() == 1
            href = page.get_attribute("#run-link", "href")
            folder = page.request.get(urljoin(url, href))
            assert folder.ok and "summary.json" in folder.text()
            page.screenshot(path=str(SHOTS / "gctl-3-run.png"))
        finally:
            ctx.close()
    assert errors == []
