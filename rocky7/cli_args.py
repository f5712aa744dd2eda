"""Command-line values several sub-commands share, checked one way: a seed, an output folder, ``--jobs``.

A seed is a whole number from 0 to 2^63 - 1, as in the mission language (dsl/check.py, ``MAX_SEED``) and
the results table (its ``seed`` column is int64: rocky7/harness/results.py); a larger one ran and then could
not be written to the batch table, or read back by ``rocky7 report``.  Pure standard library.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from rocky7.errors import UserError

MAX_SEED = 2**63 - 1
JOBS_PER_CPU = 4  # local worker processes a processor, at most: more only share the processors, ~350 MB each


def usable_cpus() -> int:
    """The processors this process may run on (its affinity set; the CPU count where there is none)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def max_jobs() -> int:
    """The most local worker processes ``--jobs`` may ask for on this machine."""
    return JOBS_PER_CPU * usable_cpus()


def jobs_type(text: str) -> int:
    """An ``argparse`` ``type=`` for ``--jobs``: from 1 to :func:`max_jobs` (``--jobs 1000`` started a
    thousand processes of about 350 MB each)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of worker processes, got {text[:40]!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {v}")
    cap = max_jobs()
    if v > cap:
        raise argparse.ArgumentTypeError(
            f"{str(v)[:40]} local worker processes: at most {cap} here ({JOBS_PER_CPU} for each of the "
            f"{usable_cpus()} processors rocky7 may use; more only share them, and each takes about 350 MB); "
            "for more workers run a Dask cluster and give --scheduler tcp://HOST:PORT")
    return v


def seed_problem(text: str) -> str | None:
    """Why ``text`` is not a seed (None when it is one)."""
    try:
        v = int(text)
    except ValueError:
        return f"expected a non-negative integer, got '{text[:40]}'"
    if v < 0:
        return f"expected a non-negative integer, got {v}"
    if v > MAX_SEED:
        return f"a seed is a whole number from 0 to {MAX_SEED:,} (2^63 - 1), got {str(v)[:40]}"
    return None


def parse_seed(text: str, flag: str = "--seed") -> int:
    """``text`` as a seed; a :class:`UserError` naming ``flag`` otherwise (exit status 1)."""
    why = seed_problem(text)
    if why:
        raise UserError(f"{flag}: {why}")
    return int(text)


def seed_type(text: str) -> int:
    """An ``argparse`` ``type=``: a seed, else a usage error (exit status 2)."""
    why = seed_problem(text)
    if why:
        raise argparse.ArgumentTypeError(why)
    return int(text)


def check_output_folder(out: Path, flag: str) -> None:
    """An output folder the user named (``--out``, ``-o``): a :class:`UserError` when it is a file, or a symbolic
    link to nothing (``mkdir`` said only "File exists")."""
    if out.is_symlink() and not out.exists():
        raise UserError(f"{out}: is a symbolic link to {os.readlink(out)}, which does not exist",
                        hint=f"create the folder it points to, or give another {flag}")
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: exists and is not a folder", hint=f"give another {flag}")
