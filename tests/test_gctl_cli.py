"""`rocky7 plan` on the command line (issue 16): bad input is one clear message and exit 1; the server
prints its URL with a token, listens on 127.0.0.1 only and serves the mission's site."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _plan(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rocky7.cli", "plan", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("args, words", [
    (["--port", "http"], "--port: expected an integer 0..65535, got 'http'"),
    (["--port", "70000"], "--port: expected an integer 0..65535, got 70000"),
    (["--seed", "-2"], "--seed: expected an integer"),
    (["notes.txt"], "notes.txt: a mission file's name ends in .r7"),
    (["--terrain", "mars_nominl"], "mars_nominl"),
])
def test_bad_input_is_one_message(args, words):
    r = _plan(*args)
    assert r.returncode == 1
    assert words in r.stderr
    assert "Traceback" not in r.stderr + r.stdout


def test_a_port_in_use_is_refused():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = _plan("--port", str(port))
    assert r.returncode == 1
    assert f"cannot listen on 127.0.0.1:{port}" in r.stderr


@pytest.mark.slow
def test_plan_serves_the_mission_site_on_loopback():
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "rocky7.cli", "plan", "missions/seismometer.r7", "--port", "0"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        t0, url = time.monotonic(), None
        while url is None:
            assert time.monotonic() - t0 < 300, "no URL printed"
            line = proc.stdout.readline()
            assert line or proc.poll() is None, proc.stderr.read()
            if "open http://" in line:
                url = line.split("open ", 1)[1].strip()
        assert url.startswith("http://127.0.0.1:") and "/?token=" in url
        base, token = url.split("/?token=")
        with pytest.raises(urllib.error.HTTPError) as no:
            urllib.request.urlopen(base + "/api/state", timeout=30)
        assert no.value.code == 403
        state = json.loads(urllib.request.urlopen(f"{base}/api/state?token={token}", timeout=60).read())
        # the mission's settings: missions/seismometer.r7 is `terrain mars_nominal seed 11`
        assert state["path"] == "missions/seismometer.r7"
        assert (state["site"]["terrain"], state["site"]["seed"]) == ("mars_nominal", 11)
        assert len(state["frames"]) == 48
        assert "bury seismometer at quiet_spot" in state["text"]
        # 127.0.0.1 only: the port is not open on the machine's other addresses
        port = int(base.rsplit(":", 1)[1])
        try:
            others = {ai[4][0] for ai in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)}
        except socket.gaierror:  # a host name that does not resolve: no other address to try
            others = set()
        for addr in others:
            if addr.startswith("127."):
                continue
            with socket.socket() as s:
                s.settimeout(2)
                assert s.connect_ex((addr, port)) != 0
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
