"""Shared fixtures.

Golden files (tests/golden/) pin reviewed output.  Regenerate them after a
reviewed change with either

    ROCKY7_REGEN_GOLDEN=1 .venv/bin/pytest tests/test_lang_golden.py
    .venv/bin/pytest --regen-golden

and review the diff with ``git diff tests/golden``.

Run summaries (tests/golden/runs/) are compared field by field, not as text (issue 12): discrete fields
exactly, every float within the tolerance that ``rocky7.harness.summary.SUMMARY_TOLERANCES`` declares for
it, so the goldens hold on any machine (NumPy, OpenBLAS and OpenCV pick per-CPU code paths about 1 ulp
apart) and still catch a real change.  Their files store floats rounded to a readable precision.
"""

from __future__ import annotations

import difflib
import json
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden"

# Every test generates its terrains (the generator is what most terrain tests test) and leaves the
# user's cache alone; tests/test_terrain_cache.py turns the cache on in a temporary folder.
os.environ["ROCKY7_TERRAIN_CACHE"] = "off"
# one BLAS thread, as the rocky7 command has (rocky7/cli.py): the tests' runs are the command's runs
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--regen-golden", action="store_true", help="rewrite golden files instead of comparing")


@pytest.fixture
def golden(request: pytest.FixtureRequest):
    regen = request.config.getoption("--regen-golden") or os.environ.get("ROCKY7_REGEN_GOLDEN") == "1"

    def check(name: str, actual: str) -> None:
        path = GOLDEN / name
        if regen:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(actual, encoding="utf-8")
            return
        if not path.exists():
            pytest.fail(f"golden file {path.relative_to(ROOT)} is missing; create it with --regen-golden and review it")
        expected = path.read_text(encoding="utf-8")
        if expected != actual:
            diff = "".join(difflib.unified_diff(
                expected.splitlines(True), actual.splitlines(True),
                fromfile=f"golden/{name}", tofile="actual"))
            pytest.fail(f"output differs from golden/{name} (regenerate with --regen-golden if intended):\n{diff}",
                        pytrace=False)

    return check


@pytest.fixture
def golden_summary(request: pytest.FixtureRequest):
    """``check(name, summary)``: the run summary against tests/golden/NAME within the declared tolerances."""
    from rocky7.harness.summary import compare_summaries, golden_text

    regen = request.config.getoption("--regen-golden") or os.environ.get("ROCKY7_REGEN_GOLDEN") == "1"

    def check(name: str, summary) -> None:
        path = GOLDEN / name
        actual = golden_text(summary)
        if regen:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(actual, encoding="utf-8")
            return
        if not path.exists():
            pytest.fail(f"golden file {path.relative_to(ROOT)} is missing; create it with --regen-golden and review it")
        expected = path.read_text(encoding="utf-8")
        diffs = compare_summaries(json.loads(expected), json.loads(actual))
        if diffs:
            text = "".join(difflib.unified_diff(expected.splitlines(True), actual.splitlines(True),
                                                fromfile=f"golden/{name}", tofile="actual"))
            pytest.fail(f"run summary differs from golden/{name} beyond the declared tolerances "
                        f"(regenerate with --regen-golden if intended):\n  " + "\n  ".join(diffs) + "\n" + text,
                        pytrace=False)

    return check


@pytest.fixture
def repo_root() -> Path:
    return ROOT


@pytest.fixture(autouse=True)
def _cwd_repo(monkeypatch: pytest.MonkeyPatch) -> None:
    """Tests see paths as a user in the repository does."""
    monkeypatch.chdir(ROOT)
