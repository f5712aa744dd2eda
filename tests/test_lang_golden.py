"""Golden files: the compiled queue of every mission in missions/, and the
diagnostics of every broken mission in tests/bad/.  A new mission file is
tested the day it is added (globbed).  Regenerate after a reviewed change:
``ROCKY7_REGEN_GOLDEN=1 .venv/bin/pytest tests/test_lang_golden.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from dsl.compiler import compile_file
from rocky7.commands import CommandQueue

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "missions").glob("*.r7"))
BAD = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "tests" / "bad").rglob("*.r7")
             if "lib" not in p.relative_to(ROOT / "tests" / "bad").parts)


def test_the_issue_missions_exist():
    names = {Path(m).stem for m in MISSIONS}
    assert {"dig", "spectro_survey", "seismometer", "sample_return", "marsyard_tour"} <= names
    assert list((ROOT / "missions" / "lib").glob("*.r7"))


@pytest.mark.parametrize("mission", MISSIONS)
def test_mission_queue_matches_golden(mission, golden):
    r = compile_file(mission)
    assert r.ok and not r.warnings, "\n".join(d.format() for d in r.diagnostics)
    text = r.queue.to_json()
    golden(f"queues/{Path(mission).stem}.json", text)
    assert CommandQueue.from_json(text) == r.queue  # and the file reads back to the same queue


@pytest.mark.parametrize("mission", BAD)
def test_bad_mission_diagnostics_match_golden(mission, golden):
    r = compile_file(mission)
    assert r.diagnostics, f"{mission} should produce diagnostics"
    text = "\n".join(d.format() for d in r.diagnostics) + "\n"
    rel = Path(mission).relative_to("tests/bad")
    golden(f"bad/{rel.with_suffix('.txt').as_posix()}", text)


def test_marsyard_tour_is_the_papers_typical_test():
    """Section 6: five to ten way-points, spectrometer readings interspersed, a dig after the last
    reading, return to the lander, dump the soil."""
    q = compile_file("missions/marsyard_tour.r7").queue
    ops = [c.op for c in q.commands]
    waypoints = [c for c in q.commands if c.op == "goto" and c.params.target.kind == "point"
                 and c.params.target.name is None]
    assert 5 <= len(waypoints) <= 10
    assert ops.count("spectrometer") >= 3
    last_spectro = max(i for i, o in enumerate(ops) if o == "spectrometer")
    dig = ops.index("dig")
    assert dig > last_spectro
    assert ops[-2:] == ["goto", "dump"] and q.commands[-2].params.target.name == "lander"
