"""The top-level layout the project promises (README, DESIGN.md): rocky7/ dsl/ missions/ terrains/ reports/
tests/ pyproject.toml, with reports/ present in a fresh clone through its README (issue 12)."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_top_level_folders_exist() -> None:
    for name in ("rocky7", "dsl", "missions", "terrains", "reports", "tests", "bench"):
        assert (ROOT / name).is_dir(), name
    assert (ROOT / "pyproject.toml").is_file()


def test_reports_readme_is_tracked_and_says_what_goes_there() -> None:
    readme = ROOT / "reports" / "README.md"
    text = readme.read_text(encoding="utf-8")
    for what in ("rocky7 run", "rocky7 batch", "rocky7 compare", "results.csv", "summary.json"):
        assert what in text, what
    if (ROOT / ".git").exists():
        tracked = subprocess.run(["git", "ls-files", "--error-unmatch", "reports/README.md"], cwd=ROOT,
                                 capture_output=True)
        assert tracked.returncode == 0, "reports/README.md must be committed (a fresh clone needs reports/)"
    ignore = (ROOT / ".gitignore").read_text(encoding="utf-8").splitlines()
    assert "/reports/*" in ignore and "!/reports/README.md" in ignore
