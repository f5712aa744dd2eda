"""The ``rocky7`` command line.

Exit codes: 0 success; 1 the input is wrong or the mission failed; 2 usage.

Sub-commands live in their own modules, each with ``register(subparsers)``
that only builds its argparse parser (nothing heavy is imported at that
point, so ``rocky7 check`` starts fast) and sets ``func`` to a function
``run(args) -> int`` that imports what it needs.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

# One BLAS thread, set before NumPy loads OpenBLAS (a value the user set wins).  rocky7's matrix
# products are small (the 3 x 3 rotation of a camera's 76,800 rays is the largest), and OpenBLAS's
# own threads spin on after each product, taking the core that a run's worker process or a batch's
# other run needs: one thread made `rocky7 run missions/dig.r7` 2.15 -> 1.65 s (bench/RESULTS-run.md).
# Results do not change: OpenBLAS splits a product's rows between threads, each computed alike.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from rocky7.errors import UserError

# Each module registers one or more sub-commands; the order is the order in --help.
SUBCOMMAND_MODULES: tuple[str, ...] = (
    "rocky7.cli_lang",
    "rocky7.vision_cli",
    "rocky7.terrain_cli",
    "rocky7.run_cli",
    "rocky7.batch_cli",
    "rocky7.figures_cli",
    "rocky7.plan_cli",
)

EPILOG = """\
examples:
  rocky7 check missions/*.r7           check missions, compiler-style diagnostics
  rocky7 compile missions/dig.r7 -o dig.json
  rocky7 <command> --help              details of one command

exit status: 0 success, 1 input wrong or mission failed, 2 usage error
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rocky7",
        description="Rocky 7 Mars rover: mission language, MarsYard simulator and batch evaluation.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def _check_environment() -> None:
    """The environment variables rocky7 reads, checked once before any work (a bad value was quietly ignored)."""
    from rocky7.cache_files import terrain_cache_limit_problem

    why = terrain_cache_limit_problem()
    if why is not None:
        raise UserError(why, hint="unset it, or give e.g. 1000")
    from dsl.terrains import terrain_dir_problem

    why = terrain_dir_problem()
    if why is not None:
        raise UserError(why, hint="unset it to use the repository's terrains/, or name a folder of terrain files")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(list(argv) if argv is not None else None)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        _check_environment()
        return int(args.func(args) or 0)
    except UserError as err:
        print(f"rocky7: error: {err}", file=sys.stderr)
        return 1
    except OSError as err:  # an output folder that cannot be made, a file that cannot be read or written
        where = f"{err.filename}: " if err.filename else ""
        print(f"rocky7: error: {where}{err.strerror or err}\n  hint: check the path and its permissions",
              file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("rocky7: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
