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


def _regen(request: pytest.FixtureRequest) -> bool:
    return bool(request.config.getoption("--regen-golden") or os.environ.get("ROCKY7_REGEN_GOLDEN") == "1")


def _expected_or_write(name: str, actual: str, regen: bool) -> str | None:
    """The golden file's text; or, when regenerating, ``actual`` written there and None."""
    path = GOLDEN / name
    if regen:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(actual, encoding="utf-8")
        return None
    if not path.exists():
        pytest.fail(f"golden file {path.relative_to(ROOT)} is missing; create it with --regen-golden and review it")
    return path.read_text(encoding="utf-8")


def _diff(name: str, expected: str, actual: str) -> str:
    return "".join(difflib.unified_diff(expected.splitlines(True), actual.splitlines(True),
                                        fromfile=f"golden/{name}", tofile="actual"))


@pytest.fixture
def golden(request: pytest.FixtureRequest):
    regen = _regen(request)

    def check(name: str, actual: str) -> None:
        expected = _expected_or_write(name, actual, regen)
        if expected is not None and expected != actual:
            pytest.fail(f"output differs from golden/{name} (regenerate with --regen-golden if intended):\n"
                        f"{_diff(name, expected, actual)}", pytrace=False)

    return check


@pytest.fixture
def golden_summary(request: pytest.FixtureRequest):
    """``check(name, summary)``: the run summary against tests/golden/NAME within the declared tolerances."""
    from rocky7.harness.summary import compare_summaries, golden_text

    regen = _regen(request)

    def check(name: str, summary) -> None:
        actual = golden_text(summary)
        expected = _expected_or_write(name, actual, regen)
        if expected is None:
            return
        diffs = compare_summaries(json.loads(expected), json.loads(actual))
        if diffs:
            pytest.fail(f"run summary differs from golden/{name} beyond the declared tolerances "
                        f"(regenerate with --regen-golden if intended):\n  " + "\n  ".join(diffs) + "\n"
                        + _diff(name, expected, actual), pytrace=False)

    return check


@pytest.fixture
def repo_root() -> Path:
    return ROOT


@pytest.fixture(autouse=True)
def _cwd_repo(monkeypatch: pytest.MonkeyPatch) -> None:
    """Tests see paths as a user in the repository does."""
    monkeypatch.chdir(ROOT)
