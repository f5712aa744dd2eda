"""The planner's server (rocky7/gctl/server.py, issue 16): the token, the folder it may write in,
malformed requests, and the compile endpoint against `rocky7 check`."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from starlette.testclient import TestClient

from gctl_util import good_clicks, small_site
from rocky7.gctl.server import Planner, make_app

ROOT = Path(__file__).resolve().parents[1]
TOKEN = "t0ken-for-tests"
BAD = sorted((ROOT / "tests" / "bad").glob("*.r7"))


@pytest.fixture(scope="module")
def site():
    return small_site()


@pytest.fixture
def client(site, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    planner = Planner(site, tmp_path, mission=None, terrain=None, seed=None, token=TOKEN)
    with TestClient(make_app(planner), raise_server_exceptions=False) as c:
        c.headers["X-Rocky7-Token"] = TOKEN
        yield c


@pytest.fixture
def repo_client(site, monkeypatch):
    """A planner started in the repository's folder (as `rocky7 plan` would be there)."""
    monkeypatch.chdir(ROOT)
    planner = Planner(site, ROOT, mission=None, terrain=None, seed=None, token=TOKEN)
    with TestClient(make_app(planner), raise_server_exceptions=False) as c:
        c.headers["X-Rocky7-Token"] = TOKEN
        yield c


# ----------------------------------------------------------------------------- token


@pytest.mark.parametrize("path", ["/", "/api/state", "/api/frame/0.png", "/api/top.png", "/api/truth.png",
                                  "/static/app.js", "/runs/001-x/"])
def test_every_page_needs_the_token(site, tmp_path, path):
    planner = Planner(site, tmp_path, mission=None, terrain=None, seed=None, token=TOKEN)
    with TestClient(make_app(planner)) as c:
        assert c.get(path).status_code == 403
        assert c.get(path, params={"token": "wrong"}).status_code == 403
        assert c.get(path, headers={"X-Rocky7-Token": TOKEN[:-1]}).status_code == 403
        assert c.post("/api/designate", json={"frame": 0, "u": 1, "v": 1}).status_code == 403


def test_the_url_token_opens_the_page_and_sets_a_cookie(site, tmp_path):
    planner = Planner(site, tmp_path, mission=None, terrain=None, seed=None, token=TOKEN)
    with TestClient(make_app(planner)) as c:
        r = c.get("/", params={"token": TOKEN})
        assert r.status_code == 200 and "<script" in r.text
        assert c.get("/api/state").status_code == 200  # the cookie now carries the token
        assert c.get("/api/frame/1.png").headers["content-type"] == "image/png"


def test_a_random_token_per_server(site, tmp_path):
    a = Planner(site, tmp_path, mission=None, terrain=None, seed=None)
    b = Planner(site, tmp_path, mission=None, terrain=None, seed=None)
    assert a.token != b.token and len(a.token) >= 24


# ----------------------------------------------------------------------------- save


@pytest.mark.parametrize("rel", ["../outside.r7", "/tmp/outside.r7", "sub/../../outside.r7", "sub/../../../x.r7"])
def test_save_outside_the_start_folder_is_refused(client, tmp_path, rel):
    r = client.post("/api/save", json={"path": rel, "text": 'mission "x"\n'})
    assert r.status_code == 403
    assert "outside the folder" in r.json()["error"]
    assert not (tmp_path.parent / "outside.r7").exists()


def test_save_through_a_link_out_of_the_folder_is_refused(client, tmp_path):
    out = tmp_path.parent / f"{tmp_path.name}-elsewhere"
    out.mkdir()
    (tmp_path / "link").symlink_to(out)
    r = client.post("/api/save", json={"path": "link/m.r7", "text": 'mission "x"\n'})
    assert r.status_code == 403
    assert not (out / "m.r7").exists()


def test_save_inside_writes_the_text(client, tmp_path):
    text = 'mission "saved"\n\ngoto (7.5 m, 4 m)\n'
    r = client.post("/api/save", json={"path": "plans/m.r7", "text": text})
    assert r.status_code == 200, r.text
    assert (tmp_path / "plans" / "m.r7").read_text(encoding="utf-8") == text
    assert r.json()["saved"] == "plans/m.r7"


def test_save_needs_an_r7_name(client):
    r = client.post("/api/save", json={"path": "notes.txt", "text": "x"})
    assert r.status_code == 400 and ".r7" in r.json()["error"]


# ----------------------------------------------------------------------------- malformed requests


@pytest.mark.parametrize("path, body", [
    ("/api/designate", b"{not json"),
    ("/api/designate", b"[1, 2]"),
    ("/api/designate", json.dumps({"frame": 0, "u": 3}).encode()),
    ("/api/designate", json.dumps({"frame": "x", "u": 3, "v": 4}).encode()),
    ("/api/designate", json.dumps({"frame": 99, "u": 3, "v": 4}).encode()),
    ("/api/designate", json.dumps({"frame": 0, "u": [1], "v": 4}).encode()),
    ("/api/compile", json.dumps({}).encode()),
    ("/api/compile", json.dumps({"text": 42}).encode()),
    ("/api/compile", json.dumps({"path": "nowhere.r7"}).encode()),
    ("/api/save", json.dumps({"path": "m.r7"}).encode()),
    ("/api/save", json.dumps({"path": "", "text": "x"}).encode()),
    ("/api/save", json.dumps({"path": 5, "text": "x"}).encode()),
    ("/api/run", json.dumps({"path": "missing.r7"}).encode()),
    ("/api/run", b"\xff\xfe"),
])
def test_malformed_requests_get_a_4xx_and_a_message(client, path, body):
    r = client.post(path, content=body, headers={"Content-Type": "application/json"})
    assert 400 <= r.status_code < 500, (r.status_code, r.text)
    msg = r.json()["error"]
    assert isinstance(msg, str) and msg
    assert "Traceback" not in r.text


@pytest.mark.parametrize("method, path", [("GET", "/api/nothing"), ("GET", "/api/frame/77.png"),
                                          ("GET", "/api/frame/x.png"), ("GET", "/api/run/none"),
                                          ("GET", "/api/designate"), ("GET", "/static/../server.py"),
                                          ("DELETE", "/api/save")])
def test_unknown_things_are_a_4xx(client, method, path):
    r = client.request(method, path)
    assert 400 <= r.status_code < 500
    assert "Traceback" not in r.text


def test_a_huge_body_is_refused(client):
    r = client.post("/api/compile", content=b'{"text": "' + b"x" * 1_100_000 + b'"}')
    assert r.status_code == 413


# ----------------------------------------------------------------------------- compile = rocky7 check


def _check(*args: str) -> tuple[str, str]:
    """`rocky7 check ARGS` run from the repository's folder (in this process: the same code as the command)."""
    import contextlib
    import io

    from rocky7.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        main(["check", *args])
    return out.getvalue(), err.getvalue()


def _check_json(rel: str) -> list[dict]:
    return [json.loads(line) for line in _check("--json", rel)[0].splitlines() if line.strip()]


def _check_text(rel: str) -> str:
    return _check(rel)[1]


@pytest.mark.parametrize("bad", BAD, ids=[p.name for p in BAD])
def test_compile_gives_the_diagnostics_of_rocky7_check(repo_client, bad):
    rel = str(bad.relative_to(ROOT))
    want = _check_json(rel)
    assert want, f"{rel} should have diagnostics"
    r = repo_client.post("/api/compile", json={"path": rel})
    assert r.status_code == 200
    got = r.json()["diagnostics"]
    assert [{k: v for k, v in d.items() if k != "text"} for d in got] == want
    # and the same text, caret lines and hints included
    text = _check_text(rel)
    for d in got:
        assert d["text"] in text
    # the text the page sends (the file's content) gives the same, where the file is text at all
    try:
        content = bad.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        return
    if "\x00" in content or not content:
        return
    r2 = repo_client.post("/api/compile", json={"path": rel, "text": content})
    assert [{k: v for k, v in d.items() if k != "text"} for d in r2.json()["diagnostics"]] == want


def test_compile_gives_plan_and_estimate(repo_client):
    r = repo_client.post("/api/compile", json={"path": "missions/seismometer.r7"}).json()
    assert r["ok"] and r["diagnostics"] == []
    ops = [(p["op"], p["name"], p["x"], p["y"]) for p in r["plan"]]
    # goto quiet_spot + (0 m, -40 cm); bury seismometer at quiet_spot (9.3 m, 4 m) (missions/seismometer.r7)
    assert ("goto", None, 9.3, 3.6) in ops or ("goto", "quiet_spot", 9.3, 3.6) in ops
    assert ("bury_seismometer", "quiet_spot", 9.3, 4.0) in ops
    assert r["budget"]["time_s"] == 45 * 60
    assert 0 < r["estimate"]["time_s"]


# ----------------------------------------------------------------------------- designate


def test_designate_endpoint(client, site):
    (frame, u, v, d), = good_clicks(site, 1)
    r = client.post("/api/designate", json={"frame": frame, "u": u, "v": v}).json()
    assert r["ok"] and r["x"] == pytest.approx(d.x, abs=1e-3) and r["error_m"] > 0
    sky = client.post("/api/designate", json={"frame": 0, "u": -10, "v": 5}).json()
    assert sky["ok"] is False and "outside" in sky["reason"]


# ----------------------------------------------------------------------------- run


@pytest.mark.slow
def test_run_reports_a_failure_with_its_source_line(client, tmp_path):
    """A rock target with no rock there (the flat terrain has none): the spectrometer's command faults and the
    mission aborts; the run's status carries the summary, the failing source line and the trajectory."""
    text = ('mission "no rock"\n\nterrain flat seed 0\n\ntarget r = rock near (7.5 m, 6 m) within 5 cm\n\n'
            "goto (7.5 m, 4 m)\nspectrometer r approach side\nreturn to lander\n")
    assert client.post("/api/save", json={"path": "norock.r7", "text": text}).status_code == 200
    job = client.post("/api/run", json={"path": "norock.r7"}).json()
    t0 = time.monotonic()
    while True:
        st = client.get(f"/api/run/{job['id']}").json()
        if not st["running"]:
            break
        assert time.monotonic() - t0 < 240, st
        time.sleep(0.5)
    s = st["summary"]
    assert s["status"] == "failed"
    assert s["failed_source"] == "norock.r7:8:1"  # the spectrometer line
    # rocky7/failures.py: the harness judges the plan infeasible (no rock there on this terrain); the rover's
    # own code, where its command gave one, is shown beside it
    assert s["failure_category"] == "plan.infeasible"
    assert s["failure_category_text"] == "the plan asked for the impossible on this terrain and seed"
    assert "rover_failure_category" in s
    assert len(st["trajectory"]) >= 2
    folder = client.get(job["folder"])
    assert folder.status_code == 200 and "summary.json" in folder.text
    assert client.get(job["folder"] + "summary.json").json()["status"] == "failed"
    assert client.get(job["folder"] + "../../norock.r7").status_code == 404


def test_a_mission_outside_the_folder_is_offered_for_saving_inside(site, tmp_path):
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / "m.r7").write_text('mission "outside"\n', encoding="utf-8")
    root = tmp_path / "root"
    root.mkdir()
    planner = Planner(site, root, mission=other / "m.r7", terrain=None, seed=None, token=TOKEN)
    with TestClient(make_app(planner)) as c:
        st = c.get("/api/state", headers={"X-Rocky7-Token": TOKEN}).json()
    assert st["path"] == "m.r7" and st["text"] == 'mission "outside"\n'
