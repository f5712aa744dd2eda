"""What machine a benchmark ran on, for the results pages (shared by the bench_*.py scripts)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rocky7.provenance import cpu_model  # noqa: E402,F401  (one definition, in the package)
