"""The fuzz frame's memory figure is the child's own, whatever the memory of the test process around it.

Linux counts in a child's ``wait4`` ``ru_maxrss`` the resident memory its parent had at the fork.  The suite
measured that until session 18: run serially the fuzz tests come first, in a small pytest process, and passed;
under pytest-xdist they ran after memory-heavy tests in the same worker and every case "peaked" at 1,243 MB.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np

import fuzzkit

BALLAST_MB = 800  # the test process's own extra memory while it runs the children


def _with_ballast(job):
    ballast = np.ones(BALLAST_MB * 2**20 // 8)  # written, so resident
    try:
        return job()
    finally:
        del ballast


def test_a_cli_child_reports_its_own_peak_not_its_parents():
    r = _with_ballast(lambda: fuzzkit.run_cli(["check", "missions/dig.r7"]))
    assert r.returncode == 0, r.describe()
    # the CLI's imports take 150-300 MB (fuzzkit.PEAK_RSS_MB's note); the parent held 800 MB more than that
    assert 20 < r.peak_rss_mb < BALLAST_MB - 200, r.describe()


def test_a_shared_child_reports_its_own_peak_per_case():
    rs = _with_ballast(lambda: fuzzkit.run_cli_many([["check", "missions/dig.r7"], ["check", "missions/seismometer.r7"]]))
    assert [r.returncode for r in rs] == [0, 0]
    assert all(20 < r.peak_rss_mb < BALLAST_MB - 200 for r in rs), [r.peak_rss_mb for r in rs]


def test_the_own_peak_counts_what_the_child_itself_holds():
    """400 MB written by the child itself shows in its figure: the bound still catches a real blow-up."""
    code = fuzzkit._OWN_PEAK + "import numpy\na = numpy.ones(50 * 2**20 // 8 * 8)\nprint(_own_peak_mb())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert float(out) > 400.0
