"""``rocky7 run``: run one mission on the simulated MarsYard and write its run folder.

Nothing heavy is imported at module level (``rocky7 check`` must start fast).
Exit status: 0 the mission succeeded; 1 it failed (the reason is printed), the
mission does not compile, the input is wrong, or the simulation crashed; 2 usage.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from rocky7.errors import UserError

EXAMPLES = """\
examples:
  rocky7 run missions/dig.r7                          the mission's own terrain and seed, stereo perception
  rocky7 run missions/dig.r7 --terrain vl2 --seed 3   another terrain type and seed
  rocky7 run missions/dig.r7 --perception oracle      hazards from ground truth (to separate perception
                                                      failures from navigation failures)
  rocky7 run missions/dig.r7 --localization beacon    radio beacon + sun sensor instead of the lander's fix
  rocky7 run missions/dig.r7 --fault stalled_wheel=1,after=20   inject a fault (see below)

writes reports/runs/MISSION-TERRAIN-SEED[-oracle][-beacon][-faults]/ (or --out DIR): queue.json, events.jsonl,
trajectory.csv, energy.csv, summary.json, trajectory.png (and error.log if the simulation crashed).
faults: stalled_wheel=0..5, gyro_bias_jump=RAD_PER_S, lander_fix_lost, beacon_lost,
blind_camera=front|rear, after=SECONDS (when they start).
exit status: 0 mission succeeded, 1 mission failed / input wrong, 2 usage
"""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run",
        help="run a mission on the simulated MarsYard: summary and a run folder",
        description="Compile a mission, run it on the simulated MarsYard with Rocky 7's executive, "
        "Rocky 3 navigation and stereo hazard detection, and write a run folder.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("mission", metavar="MISSION", help="mission file (.r7)")
    p.add_argument("--terrain", default=None, metavar="NAME|PATH",
                   help="terrain name or file (default: the mission's `terrain` setting)")
    p.add_argument("--seed", default=None, metavar="N", help="seed (default: the mission's `seed` setting)")
    p.add_argument("--out", "-o", default=None, metavar="DIR",
                   help="run folder (default reports/runs/MISSION-TERRAIN-SEED, with -oracle, -beacon, -faults for those options)")
    p.add_argument("--perception", default="stereo", choices=("stereo", "oracle"),
                   help="hazard detection: the stereo pipeline (default) or ORACLE ground truth")
    p.add_argument("--localization", default="lander", choices=("lander", "beacon"),
                   help="global fixes from the lander's camera (default) or the radio beacon")
    p.add_argument("--fault", default=None, metavar="SPEC", help="inject faults, e.g. stalled_wheel=1,after=20")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-worker", action="store_true",
                   help="do everything in this process (by default a second process draws the figures "
                        "while the run goes on)")
    p.set_defaults(func=run)


def _fmt_time(t: float) -> str:
    from dsl.compiler import format_duration

    return format_duration(t, second_digits=1)


_NOTED: set[str] = set()


def _kernel_notes() -> None:
    """Say which compiled kernels this process had to compile (the first run after installing, or
    after a kernel's source, numba or the CPU changed: numba's cache statistics say it), once each:
    it explains a slow run."""
    from rocky7.cache_files import compile_note, kernels_compiled_here

    for k in kernels_compiled_here():
        if k.title not in _NOTED:
            _NOTED.add(k.title)
            print(compile_note(k), file=sys.stderr)


def _check_not_batch(out: Path) -> None:
    """A run folder of a batch (or the batch folder) is the batch's: a run into it replaced that run's files and
    deleted its recorded pictures, and its results row then described another run."""
    from rocky7.harness import results as R

    if any((out / name).is_file() for name in (R.JSONL_NAME, R.CSV_NAME)):
        raise UserError(f"{out}: is a batch folder (it holds its results)",
                        hint="give another --out; rocky7 run writes a run folder of its own")
    if not out.is_dir():
        return
    where = out.resolve()
    batch = where.parent.parent
    if where.parent.name == R.RUNS_DIR and (batch / R.JSONL_NAME).is_file():
        raise UserError(f"{out}: is a run folder of the batch {batch}; a run into it would replace that run's files",
                        hint="give another --out, or run the batch again with `rocky7 batch ... --out "
                             f"{batch}` (it runs only what is missing)")


def run(args: argparse.Namespace) -> int:
    from dsl.compiler import compile_file

    mission = Path(args.mission)
    res = compile_file(args.mission)  # the text as given: Path("") is "."
    for d in res.diagnostics:
        print(d.format(), file=sys.stderr)
    if not res.ok or res.queue is None:
        print(f"rocky7: {mission if args.mission else res.file}: {len(res.errors)} error(s); not run", file=sys.stderr)
        return 1
    seed = None
    if args.seed is not None:
        from rocky7.cli_args import parse_seed

        seed = parse_seed(args.seed, "--seed")
    terrain = args.terrain or res.queue.settings.terrain
    from rocky7.world.terrain import check_terrain
    from rocky7.world.terrain_file import resolve_terrain

    # UserError for an unknown name, a missing file or a bad key or value in it, before anything runs
    from rocky7.safe_io import MAX_TERRAIN_FILE_BYTES, read_input

    terrain_path = resolve_terrain(terrain)
    read_input(terrain_path, MAX_TERRAIN_FILE_BYTES, "terrain")  # no device, FIFO or giant file
    s = res.queue.settings
    check_terrain(terrain_path, seed if seed is not None else s.seed, lander=s.lander, start=s.start)
    faults = None
    if args.fault:
        from rocky7.world.sim import FaultInjection

        try:
            faults = FaultInjection.parse(args.fault)
        except (ValueError, TypeError) as err:
            raise UserError(f"--fault: {err}", hint="e.g. --fault stalled_wheel=1,after=20") from None

    from rocky7.harness.run import default_run_dir, run_mission
    from rocky7.harness.summary import STATUS_ERROR, STATUS_SUCCESS, RunSpec

    spec = RunSpec(mission=str(args.mission), terrain=args.terrain, seed=seed, perception=args.perception,
                   localization=args.localization)
    s = res.queue.settings
    out = Path(args.out) if args.out else default_run_dir(spec, terrain, seed if seed is not None else s.seed,
                                                         faults=faults is not None)
    from rocky7.cli_args import check_output_folder

    check_output_folder(out, "--out")  # else a bare "File exists" once the mission has been compiled and loaded
    _check_not_batch(out)
    bar = None
    progress = None
    if not args.no_progress and sys.stderr.isatty():
        from tqdm import tqdm

        total = s.budget_time
        bar = tqdm(total=total, unit="sim s", file=sys.stderr, leave=False, dynamic_ncols=True,
                   bar_format="{l_bar}{bar}| {n:.0f}/{total_fmt} sim s [{elapsed}<{remaining}] {postfix}"
                   if total else "{desc} {n:.0f} sim s [{elapsed}] {postfix}")

        def progress(t: float, done: int, n: int) -> None:  # noqa: F811
            bar.n = min(t, total) if total else t
            bar.set_postfix_str(f"commands {done}/{n}", refresh=False)
            bar.refresh()

    # One run per process: what is loaded before the run (numba's typing registries alone are hundreds
    # of thousands of objects) stays for the process's life.  The collector is off while it loads (each
    # of its collections would walk all of it: about 0.15 s of numba's import and kernel load, measured)
    # and is then frozen out of the collector's walks, in the run's collections and at exit (0.3 s of a
    # 3 s `rocky7 run`); the run itself collects as usual.
    import gc

    gc.disable()
    worker = None
    if not args.no_worker:  # started first, so that matplotlib's import there overlaps the matcher's warm-up
        from rocky7.draw.pictures import warm_up
        from rocky7.worker import start_worker

        worker = start_worker(warm_up)
    if args.perception == "stereo":
        from rocky7.harness.run import warm_up_matcher

        warm_up_matcher()
        _kernel_notes()
    gc.freeze()
    gc.enable()
    try:
        summ = run_mission(spec, out, faults=faults, progress=progress, background=not args.no_worker,
                           worker=worker)
    finally:
        if bar is not None:
            bar.close()
    _kernel_notes()
    mode = "oracle (ground truth)" if summ.perception == "oracle" else "stereo"
    loc = f"{summ.final_localization_error_m * 100:.1f} cm final, {summ.max_localization_error_m * 100:.1f} cm max"
    eff = "n/a" if summ.path_efficiency is None else f"{summ.path_efficiency:.2f}"
    print(f"mission     {summ.mission} on {summ.terrain}, seed {summ.seed}")
    print(f"status      {summ.status}" + (f": {summ.failure_reason}" if summ.failure_reason else "")
          + (f" [{summ.failure_category}]" if summ.failure_category else ""))
    if summ.plan_feasible is False:
        print(f"plan        infeasible on this terrain and seed: {summ.plan_issues}")
    elif summ.plan_issues:
        print(f"plan        feasible; skippable on this terrain and seed: {summ.plan_issues}")
    if summ.failed_command is not None:
        print(f"failed at   command {summ.failed_command} ({summ.failed_op}) from {summ.failed_source}")
    print(f"commands    {summ.commands_done}/{summ.commands_total} done")
    print(f"distance    {summ.distance_m:.2f} m (path efficiency {eff})")
    print(f"time        {_fmt_time(summ.sim_time_s)} simulated, {summ.wall_time_s:.1f} s wall")
    print(f"collisions  {summ.collisions}")
    print(f"localization error {loc}")
    print(f"energy      {summ.energy_Wh:.2f} Wh")
    print(f"max tilt    {math.degrees(summ.max_tilt_rad):.1f} deg")
    print(f"perception  {mode} ({summ.stereo_frames} stereo frames)")
    print(f"run folder  {out}/")
    if summ.status == STATUS_ERROR:
        print(f"rocky7: the simulation crashed; traceback in {out / 'error.log'}", file=sys.stderr)
        return 1
    return 0 if summ.status == STATUS_SUCCESS else 1
