"""Run one mission: compile it, build the world and the executive, run, and write the run folder.

``run_mission(spec, out_dir) -> RunSummary`` (the contract of
:mod:`rocky7.harness.summary`).  Never raises for anything that happens inside
the run: a Python exception becomes status ``"error"`` with its traceback in
``error.log``, and the folder is still complete.

The run folder (``out_dir``; nothing is written when it is ``None``)::

    queue.json        the compiled command queue (CommandQueue.to_json)
    events.jsonl      written as the run goes (the EventLog observer), one JSON object per line:
                      {"t": simulated s, "machine", "event",
                      "from"/"to" (state transitions), "command": id, "op",
                      "src": "FILE:LINE:COL", "detail", "data"?}; no wall clock, so two
                      runs of the same spec give byte-identical files
    trajectory.csv    time_s, command, true_x_m, true_y_m, true_heading_rad, true_tilt_rad,
                      est_x_m, est_y_m, est_heading_rad, est_tilt_rad - one row per decision
    energy.csv        per command: command, duration_s, load_J, solar_J, state_of_charge
    summary.json      RunSummary.to_json() (wall time only here)
    trajectory.png    true and estimated paths over the rock map (rocky7/draw/run_figs.py)
    error.log         only for status "error": the traceback

Determinism: the terrain comes from (terrain, seed); the world's one
``numpy.random.Generator`` is ``default_rng([seed, WORLD_STREAM])`` - derived
from the run seed, a stream apart from the terrain's - and every draw of the
run comes from it in the order the executive asks.  A run is byte-identical on
one machine (any process, any number of batch workers); equal within the
tolerances of :data:`rocky7.harness.summary.SUMMARY_TOLERANCES` across machines,
whose CPUs pick other SIMD, BLAS and OpenCV code paths.  The summary records the
machine (``machine_cpu``, ``numpy_version``, ``opencv_version``).

Metrics:
- ``distance_m``: path length of the true vehicle centre;
- ``path_efficiency``: the sum over the completed ``goto`` commands of the straight
  line between the true positions where each started and ended (the successive
  goals as reached - so that a tolerance reached short of the goal is not a gain),
  divided by the true distance driven during those gotos; <= 1; None without a
  completed goto;
- localization error: |true - estimated| position at every decision; final and maximum;
- ``max_tilt_rad``: the largest angle of the body from vertical along every path.

Failure categories (:mod:`rocky7.failures`): ``failure_category`` is the category of the fault that
ended the run (the executive's ``ExecutiveResult.failure_category``); a crash or a run over its
wall-time limit is ``sim.error``, bad input (a mission that does not compile, a bad terrain file)
``input.error``.  Before the run, :func:`rocky7.harness.feasibility.check_plan` judges the plan on
the terrain's ground truth: ``plan_feasible`` and ``plan_issues``; a run of an infeasible plan that
does not succeed has the category ``plan.infeasible`` and keeps the rover's own in
``extra["rover_failure_category"]``.  The faults of skipped commands are ``extra["skipped"]``
(command, op, src, category, reason each) and ``extra["skipped_categories"]`` (category -> count).
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from rocky7 import failures as F
from rocky7.errors import UserError
from rocky7.harness.summary import STATUS_ERROR, STATUS_FAILED, STATUS_SUCCESS, RunSpec, RunSummary

WORLD_STREAM = 0x5EED  # the world's random stream next to the run seed (project choice)

TRAJECTORY_COLUMNS = ("time_s", "command", "true_x_m", "true_y_m", "true_heading_rad", "true_tilt_rad",
                      "est_x_m", "est_y_m", "est_heading_rad", "est_tilt_rad")


class WallTimeExceeded(RuntimeError):
    pass


class EventLog:
    """An executive observer that streams every event to ``events.jsonl`` as it happens (one JSON object a
    line, flushed per event), so a run that is killed or crashes keeps what happened up to that point."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fh = path.open("w", encoding="utf-8", newline="\n")
        self.count = 0

    def __call__(self, ev: Any) -> None:
        self._fh.write(json.dumps(ev.to_dict(), ensure_ascii=False) + "\n")
        self._fh.flush()
        self.count += 1

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()


@dataclass
class RunArtifacts:
    """What a run left in memory (for tests and the CLI): the executive, the world, the terrain."""

    executive: Any = None
    world: Any = None
    terrain: Any = None
    queue: Any = None
    event_log: Any = None  # the EventLog observer writing events.jsonl, when the run has a folder
    pictures: Any = None  # where the run folder's figures are drawn (rocky7.draw.pictures)
    feasibility: Any = None  # rocky7.harness.feasibility.Feasibility of the plan on this terrain
    judge: Any = None  # rocky7.harness.judge.RunJudge: the truth beside the run (trajectory, science)


def default_run_dir(spec: RunSpec, terrain: str, seed: int, root: Path = Path("reports/runs"),
                    faults: bool = False) -> Path:
    """``rocky7 run``'s folder: ``MISSION-TERRAIN-SEED``, with ``-oracle``, ``-beacon`` and ``-faults`` for the
    options that are not the defaults, so that a run with them does not replace the run without them (a stereo
    run of a mission, terrain and seed overwrote its oracle run's folder)."""
    name = Path(spec.mission).stem
    tname = Path(terrain).stem if ("/" in terrain or terrain.endswith(".toml")) else terrain
    tags = [t for t, on in (("oracle", spec.perception == "oracle"), ("beacon", spec.localization == "beacon"),
                            ("faults", faults)) if on]
    return root / "-".join([f"{name}-{tname}-{seed}", *tags])


def _f(v: float) -> str:
    return f"{v:.6f}"


def _trajectory_csv(rows: list[Any]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(TRAJECTORY_COLUMNS)
    for r in rows:
        w.writerow([_f(r.time), "" if r.command is None else r.command, _f(r.true_x), _f(r.true_y),
                    _f(r.true_heading), _f(r.true_tilt), _f(r.est_x), _f(r.est_y), _f(r.est_heading),
                    _f(r.est_tilt)])
    return buf.getvalue()


def _energy_csv(records: list[Any]) -> str:
    """Energy per command (records of consecutive world calls under one label are merged)."""
    merged: list[list[Any]] = []
    for r in records:
        if merged and merged[-1][0] == r.command:
            m = merged[-1]
            m[1] += r.duration
            m[2] += r.load
            m[3] += r.solar
            m[4] = r.state_of_charge
        else:
            merged.append([r.command, r.duration, r.load, r.solar, r.state_of_charge])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["command", "duration_s", "load_J", "solar_J", "state_of_charge"])
    for c, d, ld, so, soc in merged:
        w.writerow([c, _f(d), _f(ld), _f(so), _f(soc)])
    return buf.getvalue()


def run_mission(spec: RunSpec, out_dir: Path | None, *, faults: Any = None, nav_params: Any = None,
                progress: Callable[[float, int, int], None] | None = None,
                artifacts: RunArtifacts | None = None, background: bool = False,
                worker: Any = None, figures: str = "draw") -> RunSummary:
    """Run ``spec`` and write the run folder into ``out_dir`` (module docstring).

    ``faults``: a :class:`rocky7.world.sim.FaultInjection` (tests, fault studies); ``nav_params``: a
    :class:`rocky7.rover.navigation.NavigationParameters`; ``progress(sim_time, commands_done, total)`` is
    called after every decision; ``artifacts`` is filled with the executive, world and terrain;
    ``background``: a worker process (:mod:`rocky7.worker`) draws the run folder's figures while
    the run goes on (``rocky7 run`` does that; a batch, whose workers fill the cores already, does not);
    ``worker``: one already started for it (``rocky7 run`` starts it first thing, so that its
    imports are done by the first figure); the run closes it.
    ``figures``: ``"draw"`` (the run folder's pictures drawn, in this process or the worker) or ``"record"``
    (what each picture needs written to the run folder's figures.json / figures.npz, drawn later by
    ``rocky7 report`` or ``rocky7 figures``: rocky7/draw/recorded.py; a batch does that).
    """
    if figures not in ("draw", "record"):
        raise ValueError(f"figures must be 'draw' or 'record', not {figures!r}")
    wall0 = time.perf_counter()
    art = artifacts if artifacts is not None else RunArtifacts()
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        for stale in ("error.log", "figures.json", "figures.npz"):
            (out / stale).unlink(missing_ok=True)
    from rocky7.provenance import machine_info

    mach = machine_info()
    base = dict(mission=spec.mission, terrain=spec.terrain or "", seed=spec.seed if spec.seed is not None else 0,
                perception=spec.perception, options_key=spec.key(), run_dir=str(out) if out else "",
                machine_cpu=mach["cpu"], numpy_version=mach["numpy"], opencv_version=mach["opencv"])
    summary: RunSummary | None = None
    tb: str | None = None
    from rocky7.draw.pictures import InlinePictures, make_pictures
    from rocky7.worker import start_worker

    if worker is None and background:
        worker = start_worker()
    if figures == "record" and out is not None:
        from rocky7.draw.recorded import RecordedPictures

        art.pictures = RecordedPictures(out)
    else:
        art.pictures = make_pictures("background", worker) if worker is not None else InlinePictures()
    bad_input: str | None = None
    try:
        summary = _run(spec, out, faults, nav_params, progress, art, base, wall0)
    except Exception as err:  # noqa: BLE001 - the contract: nothing escapes a run
        tb = traceback.format_exc()
        if isinstance(err, UserError):  # a bad terrain file, say: its whole message, not a traceback's last line
            bad_input = " ".join(str(err).split())
    finally:
        if art.event_log is not None:
            art.event_log.close()

    if summary is None:
        ex = art.executive
        first = tb.strip().splitlines()[-1] if tb else "unknown error"
        reason = f"bad input: {bad_input}" if bad_input else f"simulation error: {first}"
        category = F.INPUT_ERROR if bad_input else F.SIM_ERROR
        summary = RunSummary(**base, status=STATUS_ERROR, failure_reason=reason, failure_category=category,
                             commands_total=len(art.queue.commands) if art.queue is not None else 0)
        if ex is not None:
            summary = _fill(summary, ex, art.judge, art.world, status=STATUS_ERROR, reason=summary.failure_reason,
                            failed=ex.current, done=_done_count(ex))
        summary = _judged(summary, art.feasibility, category, [])
        summary = replace(summary, wall_time_s=time.perf_counter() - wall0)
        if out is not None:
            (out / "error.log").write_text(tb or "", encoding="utf-8")
            try:
                _write_folder(out, art, summary, skip_summary=True)
                art.pictures.close()  # the run's pictures up to the error, and its trajectory
            except Exception:  # noqa: BLE001
                with (out / "error.log").open("a", encoding="utf-8") as fh:
                    fh.write("\nwhile writing the run folder after the error:\n" + traceback.format_exc())
            (out / "summary.json").write_text(summary.to_json(), encoding="utf-8")
    if worker is not None:
        worker.close()
    return summary


def run_mission_recorded(spec: RunSpec, out_dir: Path | None) -> RunSummary:
    """``run_mission`` with its figures recorded, not drawn (a batch's run function)."""
    return run_mission(spec, out_dir, figures="record")


_MATCHER_WARM = False


def warm_up_matcher() -> None:
    """Run the stereo matcher once on a small pair of the pipeline's types, so that its compiled
    kernel (numba's, from its cache: rocky7/cache_files.py) is loaded now rather than at the rover's first look.  Once per
    process (``rocky7 run`` calls it before ``run_mission``, which calls it again)."""
    global _MATCHER_WARM
    if _MATCHER_WARM:
        return
    import numpy as np

    from rocky7.rover.vision.match import match
    from rocky7.rover.vision.pipeline import PipelineConfig

    cfg = PipelineConfig()
    img = np.random.default_rng(0).random((2 * cfg.window, 2 * cfg.window + cfg.max_disp), dtype=np.float32)
    ok = np.ones(img.shape, dtype=bool)
    match(img, img, cfg.max_disp, cfg.window, ok, ok)
    _MATCHER_WARM = True


def _done_count(ex: Any) -> int:
    return sum(1 for e in ex.events if e.machine == "executive" and e.event == "command-done")


def _run(spec: RunSpec, out: Path | None, faults: Any, nav_params: Any,
         progress: Callable[[float, int, int], None] | None, art: RunArtifacts, base: dict, wall0: float
         ) -> RunSummary:
    from dsl.compiler import compile_file
    from rocky7.world.terrain import load_terrain

    res = compile_file(spec.mission)
    if not res.ok or res.queue is None:
        msgs = "; ".join(d.format().splitlines()[0] for d in res.errors) or "no queue"
        raise UserError(f"the mission does not compile: {msgs}")
    q = res.queue
    s = q.settings
    terrain_name = spec.terrain or s.terrain
    seed = int(spec.seed if spec.seed is not None else s.seed)
    q = replace(q, settings=replace(s, terrain=terrain_name, seed=seed))
    art.queue = q
    base.update(terrain=terrain_name, seed=seed)
    if out is not None:
        (out / "queue.json").write_text(q.to_json(), encoding="utf-8")
    import numpy as np

    from rocky7.rover.executive import Executive
    from rocky7.world.sim import World

    if spec.perception == "stereo":
        warm_up_matcher()  # its compiled kernel (from numba's cache) before the first look
    terrain = load_terrain(terrain_name, seed, lander=s.lander, start=s.start)
    art.terrain = terrain
    if out is not None and _shared_map(art.pictures):  # the worker draws the rock map while the run goes on
        from rocky7.draw.run_figs import prepare_map
        from rocky7.draw.terrain_maps import map_view

        art.pictures.draw(prepare_map, map_view(terrain))
    from rocky7.harness.feasibility import check_plan

    art.feasibility = check_plan(q, terrain, localization=spec.localization)  # the judge's, before the run
    rng = np.random.default_rng([seed, WORLD_STREAM])
    world = World(terrain, q.settings, rng, faults=faults)
    art.world = world
    ex = Executive(q, world, perception=spec.perception, localization=spec.localization, nav_params=nav_params,
                   run_dir=out, pictures=art.pictures)
    art.executive = ex
    from rocky7.harness.judge import RunJudge

    art.judge = RunJudge.attach(ex)
    if out is not None:
        art.event_log = EventLog(out / "events.jsonl")
        ex.add_observer(art.event_log)
    limit = spec.wall_time_limit
    n_total = len(q.commands)
    done = [0]

    def tick() -> None:
        if limit is not None and time.perf_counter() - wall0 > limit:
            raise WallTimeExceeded(f"run exceeded its wall-time limit of {limit:g} s")
        if progress is not None:
            progress(world.time, done[0], n_total)

    def count(ev: Any) -> None:
        if ev.machine == "executive" and ev.event == "command-done":
            done[0] += 1

    ex.add_observer(count)
    result = ex.run(progress=tick)
    status = STATUS_SUCCESS if result.status == "success" else STATUS_FAILED
    summary = RunSummary(**base, status=STATUS_SUCCESS)
    summary = _fill(summary, ex, art.judge, world, status=status, reason=result.failure_reason,
                    failed=result.failed_command,
                    done=result.commands_done)
    summary = replace(summary, extra={**summary.extra, "commands_skipped": result.commands_skipped})
    summary = _judged(summary, art.feasibility, result.failure_category, result.skipped)
    if out is not None:
        _write_folder(out, art, summary, skip_summary=True)
        art.pictures.close()  # every figure written (a drawing error is the run's error)
    summary = replace(summary, wall_time_s=time.perf_counter() - wall0)
    if out is not None:
        (out / "summary.json").write_text(summary.to_json(), encoding="utf-8")
    return summary


def _judged(summary: RunSummary, feasibility: Any, category: str | None, skipped: list[Any]) -> RunSummary:
    """The failure category, the plan's feasibility and the skipped commands' categories (module docstring)."""
    extra = dict(summary.extra)
    if skipped:
        extra["skipped"] = [k.to_dict() for k in skipped]
        counts: dict[str, int] = {}
        for k in skipped:
            c = k.category or "uncategorised"
            counts[c] = counts.get(c, 0) + 1
        extra["skipped_categories"] = dict(sorted(counts.items()))
    feasible = None if feasibility is None else feasibility.feasible
    issues = None if feasibility is None else feasibility.text()
    if feasible is False and summary.status == STATUS_FAILED:
        extra["rover_failure_category"] = category
        category = F.PLAN_INFEASIBLE
    if summary.status == STATUS_SUCCESS:
        category = None
    return replace(summary, failure_category=category, plan_feasible=feasible, plan_issues=issues, extra=extra)


def _fill(summary: RunSummary, ex: Any, judge: Any, world: Any, *, status: str, reason: str | None, failed: Any,
          done: int) -> RunSummary:
    errs = [math.hypot(r.true_x - r.est_x, r.true_y - r.est_y) for r in (judge.trajectory if judge else [])]
    m = ex.metrics
    eff = (m.goal_line_m / m.goto_driven_m) if m.goto_driven_m > 1e-9 else None
    extra = dict(m.extra)
    extra.update({
        "localization": ex.localization,
        "perception_label": "oracle (ground truth)" if ex.perception == "oracle" else "stereo",
        "faults": world.faults.to_dict() if world.faults.any else None,
        "battery_state_of_charge": round(world.power.battery.state_of_charge, 6),
        "solar_Wh": round(sum(r.solar for r in world.power.records) / 3600.0, 6),
        "events": len(ex.events),
    })
    return replace(
        summary, status=status, failure_reason=reason,
        failed_command=failed.id if failed is not None else None,
        failed_op=failed.op if failed is not None else None,
        failed_source=str(failed.src) if failed is not None else None,
        commands_done=done, commands_total=len(ex.queue.commands),
        sim_time_s=float(world.time), distance_m=float(world.distance), path_efficiency=eff,
        collisions=int(world.collisions), max_tilt_rad=float(world.max_tilt),
        final_localization_error_m=errs[-1] if errs else 0.0,
        max_localization_error_m=max(errs) if errs else 0.0,
        energy_Wh=float(world.energy_used_Wh), stereo_frames=m.stereo_frames,
        spectrometer_readings=m.spectrometer_readings, spectrometer_matched=m.spectrometer_matched,
        digs_ok=m.digs_ok, digs_failed=m.digs_failed, burial_ok=m.burial_ok,
        seismometer_cover_m=m.seismometer_cover_m, extra=extra)


def _write_folder(out: Path, art: RunArtifacts, summary: RunSummary, *, skip_summary: bool = False) -> None:
    ex, world, terrain = art.executive, art.world, art.terrain
    if art.queue is not None and not (out / "queue.json").exists():
        (out / "queue.json").write_text(art.queue.to_json(), encoding="utf-8")
    if art.event_log is not None:
        art.event_log.close()  # it has written every event as it happened
    else:
        with (out / "events.jsonl").open("w", encoding="utf-8", newline="\n") as fh:
            for e in (ex.events if ex is not None else []):
                fh.write(json.dumps(e.to_dict(), ensure_ascii=False) + "\n")
    rows = art.judge.trajectory if art.judge is not None else []
    (out / "trajectory.csv").write_text(_trajectory_csv(rows), encoding="utf-8")
    if world is not None:
        (out / "energy.csv").write_text(_energy_csv(world.power.records), encoding="utf-8")
    if not skip_summary:
        (out / "summary.json").write_text(summary.to_json(), encoding="utf-8")
    if terrain is not None:
        from rocky7.draw.run_figs import draw_trajectory, draw_trajectory_shared
        from rocky7.draw.terrain_maps import map_view

        goals = []
        if ex is not None:
            for c in ex.queue.commands:
                if c.op == "goto":
                    g = ex.resolve(c.params.target)
                    if g is not None:
                        goals.append(g)
        coll = [(e.x, e.y) for e in world.events if e.kind == "collision"] if world is not None else []
        mode = "oracle (ground truth)" if summary.perception == "oracle" else summary.perception
        title = (f"{Path(summary.mission).name} on {summary.terrain}, seed {summary.seed}: {summary.status}"
                 f" - {mode} perception")
        # with the worker: over the rock map it drew while the run went on (the same picture)
        draw = draw_trajectory_shared if _shared_map(art.pictures) else draw_trajectory
        art.pictures.draw(draw, map_view(terrain), rows, out / "trajectory.png", goals=goals,
                          collisions=coll, title=title)


def _shared_map(pictures: Any) -> bool:
    from rocky7.draw.pictures import BackgroundPictures

    return isinstance(pictures, BackgroundPictures)
