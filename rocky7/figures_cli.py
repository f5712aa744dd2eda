"""``rocky7 figures RUN_DIR...``: draw the pictures a batch run recorded rather than drew (rocky7/draw/recorded.py)
into its run folder, where ``rocky7 run`` would have written them."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rocky7.errors import UserError

EXAMPLES = """\
examples:
  rocky7 figures reports/batch/runs/dig-vl1-seed3     the pictures of one batch run
  rocky7 figures reports/batch/runs/*                 of every run of a batch
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("figures", help="draw the pictures a batch run recorded into its run folder",
                       description="A batch's runs record what their pictures need (figures.json, figures.npz) "
                       "and leave the drawing to the report; this draws them into each run folder, the same "
                       "pictures `rocky7 run` draws.", epilog=EXAMPLES,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run folders (holding figures.json)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rocky7.draw.recorded import FIGURES_JSON, draw_recorded

    folders = [Path(d) for d in args.run_dirs]
    for d in folders:  # every folder checked before anything is drawn
        if not d.is_dir():
            raise UserError(f"{d}: not a run folder", hint="give the folder a run wrote (reports/batch/runs/NAME)")
        if not (d / FIGURES_JSON).is_file():
            raise UserError(f"{d}: holds no recorded pictures ({FIGURES_JSON})",
                            hint="only a batch's runs record their pictures; `rocky7 run` draws its own")
    for d in folders:
        for p in draw_recorded(d):
            print(f"wrote {p}")
    sys.stdout.flush()
    return 0
