"""Helpers of the run tests (tests/test_run_*.py): write a small mission, run it, read the run folder."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from rocky7.harness.run import run_mission
from rocky7.harness.summary import RunSpec

ROOT = Path(__file__).resolve().parents[1]
TERRAINS = ROOT / "tests" / "data" / "terrains"
RUN_FILES = ("queue.json", "events.jsonl", "trajectory.csv", "energy.csv", "summary.json", "trajectory.png")


def level_site_toml(name: str, description: str, rocks: list[dict]) -> str:
    """A terrain file: a level 4 x 4 m soil site at 2 cm, no random rocks, the given explicit rocks
    (each a dict of x, y, diameter, height, material)."""
    text = (f'\n[terrain]\nname = "{name}"\ndescription = "{description}"\n\n[site]\nwidth = 4.0\nlength = 4.0\n'
            'resolution = 0.02\n\n[rocks]\nmodel = "none"\n\n[soil]\nmaterial = "soil"\nalbedo = 0.25\n'
            'albedo_texture = 0.15\nalbedo_texture_wavelength = 0.04\ndust_coating = 0.0\n')
    for r in rocks:
        text += (f'\n[[rock]]\nx = {r["x"]}\ny = {r["y"]}\ndiameter = {r["diameter"]}\nheight = {r["height"]}\n'
                 f'material = "{r["material"]}"\n')
    return text


def write_mission(folder: Path, body: str, *, start: str = "(2 m, 2 m) heading 0 deg",
                  lander: str = "(0.5 m, 0.5 m)", extra: str = "", name: str = "m.r7") -> Path:
    """A mission file on the flat default terrain (the tests override the terrain with a file)."""
    text = (f'mission "test"\nterrain flat seed 0\nlander at {lander}\nstart at {start}\n{extra}\n'
            + body.strip() + "\n")
    p = folder / name
    p.write_text(text, encoding="utf-8")
    return p


def run(folder: Path, mission: Path, terrain: str, *, perception: str = "oracle", seed: int = 0, out: str = "run",
        **kw):
    """Run; returns (summary, events as dicts, run folder)."""
    t = str(TERRAINS / f"{terrain}.toml") if not terrain.endswith(".toml") and (TERRAINS / f"{terrain}.toml").exists() \
        else terrain
    d = folder / out
    s = run_mission(RunSpec(str(mission), terrain=t, seed=seed, perception=perception), d, **kw)
    return s, read_events(d), d


def read_events(d: Path) -> list[dict]:
    return [json.loads(line) for line in (d / "events.jsonl").read_text(encoding="utf-8").splitlines()]


def nav_states(events: list[dict], command: int | None = None) -> list[str]:
    """The navigation machine's states in order (the "to" of each transition)."""
    return [e["to"] for e in events if e["machine"] == "navigation" and e["event"] == "transition"
            and (command is None or e["command"] == command)]


def compress(xs: list[str]) -> list[str]:
    out: list[str] = []
    for x in xs:
        if not out or out[-1] != x:
            out.append(x)
    return out


def trajectory(d: Path) -> np.ndarray:
    """(n, 10) trajectory.csv (the command column as NaN when empty)."""
    rows = (d / "trajectory.csv").read_text(encoding="utf-8").splitlines()[1:]
    return np.array([[float(v) if v != "" else math.nan for v in r.split(",")] for r in rows])


def moves(events: list[dict]) -> list[str]:
    """The navigation transitions' reasons (what the navigator did and why)."""
    return [e["detail"] for e in events if e["machine"] == "navigation" and e["event"] == "transition"]


def rover_of_session_12(monkeypatch) -> None:
    """The rover as it was when the scenario tests that call this were found and fixed (sessions 5-12): the gyro's
    bias from the start's calibration only, no stereo height allowance, every pixel triangulated (no horizon cut)
    and no look at a dig's hole.  Session 13's tracking of the bias at every look and the 2 cm allowance, and
    session 14's horizon cut and dig-site look (one more stereo capture: the world's random stream moves on) move
    every run a little, so that the place a scenario is about is no longer reached the same way (a different
    stance, another goal's way); the behaviour each test is about depends on none of them (their own tests:
    tests/test_run_faults.py, tests/test_hazard_allowance.py, tests/test_stereo_horizon.py,
    tests/test_dig_site.py).  Session 20's hazard memory that moves with a global fix is off too (its own tests:
    tests/test_hazard_reframe.py).  So is session 23's growth of a hazard over its rock's rim (its own tests:
    tests/test_stereo_stages.py)."""
    import functools

    from rocky7.rover import science_ops
    from rocky7.rover.estimation import StateEstimator
    from rocky7.rover.motion_check import HazardMemory
    from rocky7.rover.vision import pipeline

    monkeypatch.setattr(HazardMemory, "reframe", lambda self, old, new: None)

    monkeypatch.setattr(StateEstimator, "track_gyro_bias", lambda self, rates: None)
    monkeypatch.setattr(pipeline, "PipelineConfig", functools.partial(pipeline.PipelineConfig, height_allowance=0.0,
                                                                      horizon_cut=None))
    stereo_without_rims(monkeypatch)
    monkeypatch.setattr(science_ops, "MAX_SITE_LOOKS", 0)


def stereo_without_rims(monkeypatch) -> None:
    """The stereo hazard map as it was before session 23: no hazard grown over its rock's rim
    (``rocky7/rover/vision/hazards.py``, "Rim"; its own tests: tests/test_stereo_stages.py).  The rims move the
    runs a little, so that a scenario found before them no longer reaches its place (another stance, no refusal
    there); the behaviour those tests are about does not depend on them."""
    import functools

    from rocky7.rover.vision import pipeline

    monkeypatch.setattr(pipeline, "PipelineConfig", functools.partial(pipeline.PipelineConfig, rim_reach=0))
