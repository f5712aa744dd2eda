"""Science faults through the executive, each handled by the command's policy (issue 6): a dig into rock, a
target out of reach, a spectrometer reading without calibration, a second burial.  Small level sites with
explicit rocks; ORACLE perception (ground-truth hazards) keeps them fast - no science decision uses it."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rocky7.commands import CommandQueue, FaultPolicy
from rocky7.harness.run import RunArtifacts, run_mission
from rocky7.harness.summary import RunSpec
from run_util import level_site_toml

TERRAIN = level_site_toml("science_faults", "Level 4 x 4 m soil with one low, wide rock (science fault tests)",
                          [dict(x=2.4, y=2.0, diameter=0.6, height=0.03, material="basalt")])

HEAD = """mission "science fault test"
site 4 m x 4 m
lander at (0.5 m, 0.5 m)
start at (1.4 m, 2.0 m) heading 0 deg
time 10:00
"""


@pytest.fixture
def site(tmp_path: Path) -> Path:
    p = tmp_path / "science_faults.toml"
    p.write_text(TERRAIN, encoding="utf-8")
    return p


def _run(tmp_path: Path, site: Path, body: str, out: bool = False):
    m = tmp_path / "m.r7"
    m.write_text(HEAD + body, encoding="utf-8")
    art = RunArtifacts()
    s = run_mission(RunSpec(str(m), terrain=str(site), seed=1, perception="oracle"),
                    tmp_path / "run" if out else None, artifacts=art)
    assert s.status != "error", s.failure_reason
    return s, art


def _faults(art) -> list:
    return [e for e in art.executive.events if e.machine == "executive" and e.event == "command-fault"]


def test_dig_into_rock_faults_and_the_policy_skips_it(tmp_path: Path, site: Path):
    s, art = _run(tmp_path, site, "dig (2.4 m, 2.0 m) depth 5 cm or skip\n")
    f = _faults(art)
    assert len(f) == 1 and f[0].op == "dig" and "the scoop met rock" in f[0].detail
    assert f[0].src.endswith(":6:1")  # the dig statement's line in the mission
    assert s.status == "success" and s.extra["commands_skipped"] == 1
    assert (s.digs_ok, s.digs_failed) == (0, 1)


def test_dig_into_rock_aborts_by_default(tmp_path: Path, site: Path):
    s, art = _run(tmp_path, site, "dig (2.4 m, 2.0 m) depth 5 cm\n")
    assert s.status == "failed" and s.failed_op == "dig" and "the scoop met rock" in s.failure_reason
    assert s.digs_failed == 1
    sw = art.world.science
    assert not sw.record.digs[-1].ok and sw.record.digs[-1].rock_material == "basalt"


def test_dig_in_soil_succeeds_with_the_sample_held(tmp_path: Path, site: Path):
    s, art = _run(tmp_path, site, "dig (1.6 m, 3.0 m) depth 6 cm\n", out=True)
    assert s.status == "success" and (s.digs_ok, s.digs_failed) == (1, 0)
    sw = art.world.science
    rec = sw.record.digs[-1]
    # where the scoop really dug: within the localization error of the commanded point, 6 cm deep
    assert math.hypot(rec.x - 1.6, rec.y - 3.0) < 0.05
    assert float(art.terrain.height_at(rec.x, rec.y)) == pytest.approx(rec.surface_z - 0.06, abs=1e-3)
    assert sw.scoops.sample_volume > 0
    assert (tmp_path / "run" / "hole-1.png").stat().st_size > 0
    assert (tmp_path / "run" / "arm-1.png").stat().st_size > 0


def test_target_out_of_reach_is_a_fault_skipped_by_policy(tmp_path: Path, site: Path):
    s, art = _run(tmp_path, site, "calibrate spectrometer\nspectrometer (3.6 m, 3.6 m) approach down or skip\n")
    f = _faults(art)
    assert len(f) == 1 and f[0].op == "spectrometer"
    assert "out of reach" in f[0].detail and "goto it first" in f[0].detail
    assert s.status == "success" and s.spectrometer_readings == 0


def test_spectrometer_reading_without_calibration_faults(tmp_path: Path, site: Path):
    """No calibration yet and a sample in the clamshell: the white target cannot be deployed, so the reading
    would be uncalibrated - a fault (retried, then aborting the mission)."""
    s, art = _run(tmp_path, site, "dig (1.6 m, 3.0 m) depth 4 cm\nspectrometer (1.7 m, 3.2 m) or retry 1\n")
    f = _faults(art)
    assert len(f) == 2 and all("spectrometer not calibrated" in e.detail for e in f)
    assert s.status == "failed" and s.failed_op == "spectrometer" and "after 1 retries" in s.failure_reason
    assert s.spectrometer_readings == 0


def test_calibrated_reading_records_true_material_and_match(tmp_path: Path, site: Path):
    s, art = _run(tmp_path, site, "calibrate spectrometer\nspectrometer (1.9 m, 2.9 m) approach down\n", out=True)
    assert s.status == "success" and s.spectrometer_readings == 1
    rows = (tmp_path / "run" / "spectra.csv").read_text().splitlines()
    assert len(rows) == 2
    head, row = rows[0].split(","), rows[1].split(",")
    r = dict(zip(head, row))
    assert r["true_material"] == "soil"  # a point target on level soil
    assert int(r["matched"]) == int(r["best_match"] == r["true_material"]) == s.spectrometer_matched
    assert float(r["spot_z_m"]) == pytest.approx(0.0, abs=2e-3)
    assert (tmp_path / "run" / "spectrum-2.png").stat().st_size > 0
    assert (tmp_path / "run" / "laser-2.png").stat().st_size > 0


def test_second_burial_faults(tmp_path: Path, site: Path):
    """The language rejects a second `bury seismometer` statically; the executive must still refuse one
    (a hand-edited queue): the rover carries one seismometer."""
    from dsl.compiler import compile_file
    from rocky7.rover.executive import Executive
    from rocky7.world.sim import World
    from rocky7.world.terrain import load_terrain

    m = tmp_path / "bury.r7"
    m.write_text(HEAD + "bury seismometer at (1.9 m, 3.0 m) depth 10 cm\n", encoding="utf-8")
    res = compile_file(str(m))
    assert res.ok
    q = res.queue
    first = q.commands[0]
    second = replace(first, id=2, on_fault=FaultPolicy("skip"),
                     params=replace(first.params, at=replace(first.params.at, x=1.9, y=1.4)))
    q = CommandQueue.from_json(replace(q, commands=(first, second)).to_json())
    terrain = load_terrain(site, 1, lander=q.settings.lander, start=q.settings.start)
    world = World(terrain, q.settings, np.random.default_rng([1, 0x5EED]))
    ex = Executive(q, world, perception="oracle")
    from rocky7.harness.judge import RunJudge

    RunJudge.attach(ex)  # the judge's burial check (ground truth) fills the burial metrics
    result = ex.run()
    f = [e for e in ex.events if e.event == "command-fault"]
    assert len(f) == 1 and f[0].command == 2 and "no seismometer aboard" in f[0].detail
    assert result.status == "success" and result.commands_skipped == 1
    assert ex.metrics.burial_ok is True and ex.metrics.seismometer_cover_m >= 0.02
    b = world.science.record.burial
    assert math.hypot(b.x - 1.9, b.y - 3.0) < 0.05  # the first burial's place stands
    json.dumps(ex.metrics.extra)  # the extras are plain data for the summary
