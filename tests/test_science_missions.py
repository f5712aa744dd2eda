"""The five science missions end to end on `flat` and `mars_nominal` (issue 6), their run summaries as golden
files (tests/golden/runs/; regenerate with ROCKY7_REGEN_GOLDEN=1 and review the diff; compared within the
declared tolerances, so they hold on any machine: issue 12), determinism from the seed (byte-identical on
one machine), and the science products in the run folder.

ORACLE perception (ground-truth hazards for the navigator) keeps these runs to a few seconds each: the stereo
pipeline is exercised by the rover's own tests, and the science operations use no oracle (the rock
re-acquisition before pointing is always the stereo pipeline).  Every mission completes on its own seed of
`mars_nominal` and on `flat`.  On `flat` there are no rocks: the missions with rock targets survey them with
`or skip`, so each of the three surveys (goto, close-up, laser, spectrometer: 4 commands) is skipped and the
mission goes on; the golden files pin that too.
"""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import pytest

from rocky7.harness.run import RunArtifacts, run_mission
from rocky7.harness.summary import RunSpec, RunSummary

MISSIONS = ("dig", "sample_return", "seismometer", "spectro_survey", "marsyard_tour")
TERRAINS = ("flat", "mars_nominal")


def _same_machine_text(s: RunSummary) -> str:
    """The summary at full precision without what differs between runs (wall time, the run folder): two runs
    of one spec on one machine give this byte for byte."""
    return replace(s, wall_time_s=0.0, run_dir="").to_json()


@pytest.mark.slow
@pytest.mark.parametrize("terrain", TERRAINS)
@pytest.mark.parametrize("mission", MISSIONS)
def test_mission_run_summary_is_golden(mission: str, terrain: str, golden_summary) -> None:
    art = RunArtifacts()
    s = run_mission(RunSpec(f"missions/{mission}.r7", terrain=terrain, perception="oracle"), None, artifacts=art)
    assert s.status in ("success", "failed"), s.failure_reason  # never a simulation error
    assert s.perception == "oracle" and s.extra["perception_label"] == "oracle (ground truth)"
    # the science counters agree with the ground-truth record of the world
    if art.world.has_science:
        rec = art.world.science.record
        assert s.digs_ok == sum(1 for d in rec.digs if d.ok and d.purpose == "sample")
        assert s.digs_failed == sum(1 for d in rec.digs if not d.ok)
        if rec.burial is not None:
            assert s.burial_ok == rec.burial.ok and s.seismometer_cover_m == pytest.approx(rec.burial.cover)
        for d in rec.dumps:
            if d.at_lander:  # a returned sample: the soil really arrived inside the lander's footprint
                assert d.lander_soil_gain == pytest.approx(d.volume, rel=1e-3)
    assert s.status == "success", s.failure_reason  # the missions are planned for their terrain (and flat)
    if mission in ("spectro_survey", "marsyard_tour"):
        if terrain == "flat":  # no rock: 3 surveys x 4 commands skipped, no reading
            assert s.extra["commands_skipped"] == 3 * 4 and s.spectrometer_readings == 0
        else:  # three real rocks, each measured
            assert s.extra.get("commands_skipped", 0) == 0 and s.spectrometer_readings == 3
    if s.status == "success" and mission in ("dig", "sample_return"):
        assert s.digs_ok == 1 and s.extra.get("sample_returned") is True
    if s.status == "success" and mission == "seismometer":
        assert s.burial_ok is True and s.seismometer_cover_m >= 0.02
    golden_summary(f"runs/{mission}-{terrain}.json", s)


@pytest.mark.slow
def test_science_run_is_deterministic_and_leaves_its_products(tmp_path: Path) -> None:
    spec = RunSpec("missions/spectro_survey.r7", terrain="mars_nominal", perception="oracle")
    a = run_mission(spec, tmp_path / "a")
    b = run_mission(spec, tmp_path / "b")
    assert _same_machine_text(a) == _same_machine_text(b)
    for name in ("events.jsonl", "spectra.csv", "trajectory.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    out = tmp_path / "a"
    with (out / "spectra.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == a.spectrometer_readings
    assert sum(int(r["matched"]) for r in rows) == a.spectrometer_matched
    assert all(r["matched"] == str(int(r["best_match"] == r["true_material"])) for r in rows)
    for r in rows:
        cmd = int(r["command"])
        for prod in (f"spectrum-{cmd}.png", f"laser-{cmd}.png", f"arm-{cmd}.png"):
            assert (out / prod).stat().st_size > 0, prod
    assert any(p.name.startswith("closeup-") for p in out.iterdir())
    assert any(p.name.startswith("stereo-") for p in out.iterdir())
    ev = [json.loads(x) for x in (out / "events.jsonl").read_text().splitlines()]
    spectra = [e for e in ev if e["event"] == "spectrum"]
    assert len(spectra) == a.spectrometer_readings and all(e["src"] for e in spectra)


# The burial and the sample return end to end on mars_nominal, with the end state checked in the terrain:
# `seismometer.r7` on seed 1 (another seed than its own 11: its quiet spot and lane are clear there too) and
# `sample_return.r7` on seed 5 (its own seed; its way-points are planned for seed 5 of vl1 and mars_nominal).
SCIENCE_SEEDS = (("seismometer", 1), ("sample_return", 5))


@pytest.mark.slow
@pytest.mark.parametrize("mission,seed", SCIENCE_SEEDS)
def test_science_end_to_end_on_mars_nominal(mission: str, seed: int, golden_summary) -> None:
    art = RunArtifacts()
    s = run_mission(RunSpec(f"missions/{mission}.r7", terrain="mars_nominal", seed=seed, perception="oracle"), None,
                    artifacts=art)
    assert s.status == "success", s.failure_reason
    rec = art.world.science.record
    if mission == "seismometer":
        b = rec.burial
        assert s.burial_ok is True and b.ok
        # the end state in the terrain: the seismometer under b.cover of soil, the surface where it says
        assert float(art.terrain.height_at(b.x, b.y)) == pytest.approx(b.surface_z, abs=1e-6)
        assert b.cover == pytest.approx(b.surface_z - b.top_z) and b.cover >= 0.02
        assert abs(b.x - 9.3) < 0.2 and abs(b.y - 4.0) < 0.2  # the quiet spot, within the localization error
    else:
        d = rec.dumps[-1]
        assert d.at_lander and d.distance_to_lander <= art.terrain.lander_radius
        assert d.lander_soil_gain == pytest.approx(d.volume, rel=1e-3) and d.volume > 0
        assert s.digs_ok == 1 and s.extra["sample_returned"] is True
    golden_summary(f"runs/{mission}-mars_nominal-seed{seed}.json", s)
