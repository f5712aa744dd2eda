"""Fixtures of the fuzz suite; the machinery is in fuzzkit.py (``from fuzzkit import ...``).

Importing this conftest puts tests/fuzz on ``sys.path`` (pytest's default import mode), so every fuzz
test can ``from fuzzkit import run_cli, run_cli_many, assert_clean, ...``.  See README.md here.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import fuzzkit  # noqa: E402


@pytest.fixture
def rng(request: pytest.FixtureRequest):
    """A numpy Generator seeded from ROCKY7_FUZZ_SEED and the test's node id."""
    return fuzzkit.fuzz_rng(request.node.nodeid)


@pytest.fixture
def cli():
    """``cli(args, **kw)``: :func:`fuzzkit.run_cli` then :func:`fuzzkit.assert_clean`; returns the result."""

    def run(args, *, codes=fuzzkit.OK_CODES, peak_rss_mb=fuzzkit.PEAK_RSS_MB, **kw):
        return fuzzkit.assert_clean(fuzzkit.run_cli(args, **kw), codes=codes, peak_rss_mb=peak_rss_mb)

    return run


@pytest.fixture
def cli_many():
    """``cli_many(cases, **kw)``: :func:`fuzzkit.run_cli_many` then :func:`fuzzkit.assert_all_clean`."""

    def run(cases, *, codes=fuzzkit.OK_CODES, peak_rss_mb=fuzzkit.PEAK_RSS_MB, note="", **kw):
        results = fuzzkit.run_cli_many(cases, **kw)
        fuzzkit.assert_all_clean(results, codes=codes, peak_rss_mb=peak_rss_mb, note=note)
        return results

    return run


@pytest.fixture
def special_files(tmp_path: Path):
    """``special_files(suffix=".r7")``: :func:`fuzzkit.special_files` in a fresh folder of tmp_path."""
    made = {"n": 0}

    def make(suffix: str = ".r7") -> dict[str, Path]:
        made["n"] += 1
        return fuzzkit.special_files(tmp_path / f"special{made['n']}", suffix)

    return make
