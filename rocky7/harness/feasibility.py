"""Plan feasibility: does the plan ask for the impossible on this terrain and seed?  (issue 13)

The harness runs :func:`check_plan` on the terrain's GROUND TRUTH before a run.  It is the judge:
the rover never sees the result.  An infeasible run is still run; its summary keeps the rover's
outcome and adds ``plan_feasible = False``, ``plan_issues`` (what was wrong, with source lines)
and, when the run did not succeed, the category ``plan.infeasible`` (the rover's own category is
kept in ``extra["rover_failure_category"]``).  The report gives the success rate over feasible
runs beside the raw one.

What is infeasible (the rules of :mod:`rocky7.obstacles`):

* a ``goto`` whose goal has no place within its tolerance that the vehicle can reach from its
  start: the goal inside a rock it cannot cross, or closed off by such rocks.  Reachability is a
  grid search on the terrain's raster (its cells, 2 cm by default): the cells of the rocks taller
  than :func:`~rocky7.obstacles.crossable_height`, inflated by half the vehicle's width (Table 1:
  the centre of a vehicle 49 cm wide comes no nearer to such a rock in any heading), and the
  connected free region around the start (any free cell under the vehicle's footprint at the
  start).  A rock goal is reachable when that region comes within the tolerance of the stand-off
  point's distance from the rock (its radius + half the vehicle's length + the executive's
  ``ROCK_STANDOFF``);
* a ``dig`` or ``bury seismometer`` point on a rock: a rock that the scoop cannot take
  (:func:`~rocky7.obstacles.scoop_takes`) inside the hole's disc (``HOLE_RADIUS``), or a point
  where the vehicle cannot stand to dig it (:meth:`ReachGrid.can_dig`): no heading and no place
  of the shoulder within the arm's reach of the hole's bottom (33 cm from the shoulder, Table 1:
  a 10 cm hole lies right under it) puts the vehicle's 61 x 49 cm outline clear of the rocks it
  cannot cross, with its centre where it can get from the start;
* a ``rock near P within R`` with no measurable rock (:func:`~rocky7.obstacles.measurable_rock`)
  whose edge is within R of P (said once, at the first command that uses the target);
* a ``localize`` planned beyond the fix range: the planned position (the last goal, or the start)
  is farther from the lander than the range of the run's localization (the lander camera's
  ``LANDER_FIX_RANGE``, or the radio beacon's range) by more than the slack of that goal (its
  tolerance, and for a rock its stand-off distance);
* a ``panel tilt`` beyond the panel's ``PANEL_TILT_LIMIT``.

An issue at a command whose fault policy is ``or skip`` does not make the plan infeasible: the planner
asked for the command to be tried and dropped if it cannot be done (``survey(rock_a) or skip`` on a
terrain where no rock lies near the designated point), so skipping it is the plan's own outcome.  Such an
issue is still listed in ``plan_issues``, marked "(or skip: the plan allows it)", and the run counts among
the feasible ones: the rover must then do the rest of the plan.

One vectorised pass builds the grid (OpenCV's exact Euclidean distance transform and its
connected-component labelling, 4-connected); each goal is then one window of the label image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rocky7.commands import CommandQueue, PointTarget, RockTarget, Target
from rocky7.constants import ARM_REACH, POSITION_ERROR_MEDIUM, POSITION_ERROR_SMALL, VEHICLE_LENGTH, VEHICLE_WIDTH
from rocky7.obstacles import MEASURABLE_MIN_DIAMETER, MEASURABLE_MIN_HEIGHT, crossable_height, measurable_rock, scoop_takes

CLEARANCE = VEHICLE_WIDTH / 2.0  # [m] nearest approach of the vehicle's centre to an uncrossable rock
STANCE_STEP = 10.0  # [deg] headings tried for a dig's stance (ReachGrid.can_dig; project choice: the 61 cm
# vehicle's corner moves 3.4 cm between two)


@dataclass(frozen=True)
class PlanIssue:
    """One infeasible thing the plan asks for."""

    command: int
    op: str
    src: str  # "FILE:LINE:COL" of the statement
    what: str
    skippable: bool = False  # the command's fault policy is ``or skip``: the plan allows it (module docstring)

    def text(self) -> str:
        return f"{self.src}: {self.op}: {self.what}" + (" (or skip: the plan allows it)" if self.skippable else "")


@dataclass(frozen=True)
class Feasibility:
    issues: tuple[PlanIssue, ...] = ()

    @property
    def feasible(self) -> bool:
        """No issue, except at commands the plan itself lets skip (module docstring)."""
        return not any(not i.skippable for i in self.issues)

    def text(self) -> str | None:
        """The issues, "; "-separated (None when the plan is feasible)."""
        return "; ".join(i.text() for i in self.issues) if self.issues else None


class ReachGrid:
    """Where the vehicle's centre can get from the start, on ground truth (module docstring)."""

    def __init__(self, terrain: Any, start: tuple[float, float], clearance: float = CLEARANCE) -> None:
        import cv2  # OpenCV: already loaded by every run (the cameras), unlike scipy.ndimage

        self.res = float(terrain.resolution)
        rid = np.asarray(terrain.rock_id)
        heights = np.asarray(terrain.rock_height, dtype=float)
        tall = np.flatnonzero(heights > crossable_height())
        blocked = np.isin(rid, tall) if tall.size else np.zeros(rid.shape, bool)
        if blocked.any():  # exact Euclidean distance of every cell centre to the nearest blocked one [m]
            dist = cv2.distanceTransform((~blocked).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * self.res
        else:
            dist = np.full(rid.shape, np.inf)
        self.free = dist > clearance
        _n, self.labels = cv2.connectedComponents(self.free.astype(np.uint8), connectivity=4)
        self.blocked = blocked
        near = self._window(start, VEHICLE_LENGTH / 2.0)
        ids = self.labels[near] if near is not None else np.empty(0, int)
        self.start_labels = np.unique(ids[ids > 0])

    def _window(self, p: tuple[float, float], radius: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Indices (j, i) of the cells whose centres lie within ``radius`` of ``p`` (None: none)."""
        ny, nx = self.labels.shape
        r = self.res
        i0, i1 = max(int(math.floor((p[0] - radius) / r)), 0), min(int(math.ceil((p[0] + radius) / r)), nx - 1)
        j0, j1 = max(int(math.floor((p[1] - radius) / r)), 0), min(int(math.ceil((p[1] + radius) / r)), ny - 1)
        if i1 < i0 or j1 < j0:
            return None
        jj, ii = np.mgrid[j0:j1 + 1, i0:i1 + 1]
        inside = np.hypot((ii + 0.5) * r - p[0], (jj + 0.5) * r - p[1]) <= radius
        if not inside.any():
            return None
        return jj[inside], ii[inside]

    def can_dig(self, p: tuple[float, float], depth: float) -> bool:
        """True when some stance digs (or buries at) ``p`` to ``depth`` [m] (module docstring): the vehicle's
        outline (61 x 49 cm, Table 1) clear of every blocked cell and its centre reachable, with the scoop hub
        at the hole's bottom within the arm's 33 cm of the shoulder (``ArmGeometry``: the shoulder 23 cm up, so
        the hub reaches sqrt(0.33^2 - (0.23 + depth)^2) about the shoulder's foot, none at 10 cm).  Headings
        every ``STANCE_STEP``; the shoulder's foot at the hole, or on two rings about it (the reach, and half
        of it) in eight directions.  Exact on the grid, no margin: a plan it rejects no rover can carry out."""
        from rocky7.hardware.arm import ArmGeometry

        if self.start_labels.size == 0:
            return True  # the start itself is boxed in on the grid: the grid cannot judge (no false alarm)
        arm = ArmGeometry()
        r = math.sqrt(max(arm.length ** 2 - (arm.shoulder[2] + max(depth, 0.0)) ** 2, 0.0))
        ring = np.arange(8) * (math.pi / 4.0)
        off = [(0.0, 0.0)] + [(f * r * math.cos(a), f * r * math.sin(a)) for f in (0.5, 1.0) for a in ring] \
            if r > 0.0 else [(0.0, 0.0)]
        head = np.radians(np.arange(0.0, 360.0, STANCE_STEP))
        c, s_ = np.cos(head)[:, None], np.sin(head)[:, None]
        # (headings, offsets): the centre, with the shoulder's foot plus the offset (vehicle frame) at p
        su = arm.shoulder[0] + np.array([o[0] for o in off])[None, :]
        sv = arm.shoulder[1] + np.array([o[1] for o in off])[None, :]
        cx, cy = (p[0] - (c * su - s_ * sv)).ravel(), (p[1] - (s_ * su + c * sv)).ravel()
        hd = np.repeat(head, len(off))
        ny, nx = self.labels.shape
        res = self.res
        ic = np.clip(np.floor(cx / res).astype(int), 0, nx - 1)
        jc = np.clip(np.floor(cy / res).astype(int), 0, ny - 1)
        inside = (cx >= 0) & (cy >= 0) & (cx < nx * res) & (cy < ny * res)
        ok = inside & np.isin(self.labels[jc, ic], self.start_labels)
        if not ok.any():
            return False
        cx, cy, hd = cx[ok], cy[ok], hd[ok]
        hl, hw = VEHICLE_LENGTH / 2.0, VEHICLE_WIDTH / 2.0
        u, v = np.meshgrid(np.arange(-hl, hl + 1e-9, res / 2.0), np.arange(-hw, hw + 1e-9, res / 2.0))
        u, v = u.ravel()[None, :], v.ravel()[None, :]
        ch, sh = np.cos(hd)[:, None], np.sin(hd)[:, None]
        x, y = cx[:, None] + ch * u - sh * v, cy[:, None] + sh * u + ch * v
        i = np.floor(x / res).astype(int)
        j = np.floor(y / res).astype(int)
        on = (i >= 0) & (j >= 0) & (i < nx) & (j < ny)
        hit = np.zeros(x.shape, bool)
        hit[on] = self.blocked[j[on], i[on]]
        return bool((~hit.any(axis=1)).any())

    def reachable(self, p: tuple[float, float], radius: float) -> bool:
        """True when a cell the vehicle's centre can reach from the start lies within ``radius`` of ``p``."""
        if self.start_labels.size == 0:
            return True  # the start itself is boxed in on the grid: the grid cannot judge (no false alarm)
        w = self._window(p, max(radius, self.res))
        return w is not None and bool(np.isin(self.labels[w], self.start_labels).any())


def _tolerance(tol: float) -> float:
    """The goto's arrival tolerance as the executive applies it (rocky7/rover/executive.py ``Goto``)."""
    return tol if 0.0 < tol < POSITION_ERROR_MEDIUM else POSITION_ERROR_SMALL


def _rock_issue(terrain: Any, t: RockTarget) -> str | None:
    """Why the rock target designates no measurable rock (None: it does)."""
    if not len(terrain.rocks):
        return f"rock {t.name!r}: no rock on this terrain"
    edge = np.maximum(np.hypot(terrain.rock_x - t.near_x, terrain.rock_y - t.near_y) - 0.5 * terrain.rock_diameter, 0)
    ok = (edge <= t.within) & measurable_rock(terrain.rock_diameter, terrain.rock_height)
    if ok.any():
        return None
    return (f"no measurable rock (at least {MEASURABLE_MIN_DIAMETER * 100:g} cm across and "
            f"{MEASURABLE_MIN_HEIGHT * 100:g} cm high) within {t.within:g} m of "
            f"({t.near_x:g}, {t.near_y:g}) m for rock {t.name!r}")


def _dig_issue(terrain: Any, x: float, y: float) -> str | None:
    """A rock the scoop cannot take inside the hole's disc at (x, y)."""
    from rocky7.world.science import HOLE_RADIUS
    from rocky7.world.terrain import hull_volume

    if not len(terrain.rocks):
        return None
    edge = np.hypot(terrain.rock_x - x, terrain.rock_y - y) - 0.5 * terrain.rock_diameter
    for k in np.flatnonzero(edge <= HOLE_RADIUS):
        rock = terrain.rocks[int(k)]
        if scoop_takes(rock.diameter, hull_volume(rock.vertices, rock.faces)):
            continue
        ys, xs = terrain.y_coords, terrain.x_coords
        j0, j1 = np.searchsorted(ys, [y - HOLE_RADIUS, y + HOLE_RADIUS])
        i0, i1 = np.searchsorted(xs, [x - HOLE_RADIUS, x + HOLE_RADIUS])
        sub = np.asarray(terrain.rock_id)[j0:j1, i0:i1]
        jj, ii = np.mgrid[j0:j1, i0:i1]
        disc = np.hypot(xs[ii] - x, ys[jj] - y) <= HOLE_RADIUS
        if np.any(sub[disc] == rock.id):
            return (f"({x:g}, {y:g}) m is on rock {rock.id} ({rock.diameter * 100:.0f} cm across, "
                    f"{rock.height * 100:.0f} cm high), too big for the scoop")
    return None


def _off_site(terrain: Any, p: tuple[float, float]) -> bool:
    """Whether ``p`` lies outside the terrain's site (a mission checked against a larger site than the terrain's:
    ``--terrain`` names a smaller one)."""
    return not (0.0 <= p[0] <= float(terrain.width) and 0.0 <= p[1] <= float(terrain.length))


def _site(terrain: Any) -> str:
    return f"{float(terrain.width):g} x {float(terrain.length):g} m"


def check_plan(queue: CommandQueue, terrain: Any, *, localization: str = "lander") -> Feasibility:
    """The issues of ``queue`` on ``terrain`` (ground truth; module docstring)."""
    from rocky7.rover.motion_handlers import ROCK_STANDOFF
    from rocky7.hardware.power import PANEL_TILT_LIMIT
    from rocky7.world.sensors import LanderCamera, RadioBeacon

    s = queue.settings
    fix_range = (LanderCamera(tuple(s.lander)).max_range if localization == "lander"
                 else RadioBeacon(tuple(s.lander)).max_range)
    issues: list[PlanIssue] = []
    grid: ReachGrid | None = None
    pos, slack = (float(s.start[0]), float(s.start[1])), 0.0
    judged: dict[RockTarget, bool] = {}  # rock target -> judged at a command that may not skip

    def reach() -> ReachGrid:
        nonlocal grid
        if grid is None:
            grid = ReachGrid(terrain, (float(s.start[0]), float(s.start[1])))
        return grid

    def rock_of(t: RockTarget) -> Any:
        return terrain.nearest_rock(float(t.near_x), float(t.near_y), within=float(t.within))

    for c in queue.commands:
        def issue(what: str, c: Any = c) -> None:
            issues.append(PlanIssue(c.id, c.op, str(c.src), what, skippable=c.on_fault.action == "skip"))

        p = c.params
        targets: list[Target] = [t for t in (getattr(p, "target", None), getattr(p, "at", None),
                                             getattr(p, "face", None)) if t is not None]
        for t in targets:
            # each rock target once, at its first use; again at its first use that may not skip
            firm = c.on_fault.action != "skip"
            if isinstance(t, RockTarget) and (t not in judged or (firm and not judged[t])):
                judged[t] = judged.get(t, False) or firm
                why = _rock_issue(terrain, t)
                if why is not None:
                    issue(why)
        if c.op == "goto":
            t = p.target
            tol = _tolerance(float(p.tolerance))
            if isinstance(t, PointTarget):
                goal, radius = (float(t.x), float(t.y)), tol
            else:
                rock = rock_of(t)
                if rock is None:
                    continue
                goal = (float(rock.x), float(rock.y))
                radius = rock.diameter / 2.0 + VEHICLE_LENGTH / 2.0 + ROCK_STANDOFF + tol
            if not reach().reachable(goal, radius):
                inside = terrain.rock_at(*goal) if isinstance(t, PointTarget) else None
                if _off_site(terrain, goal):
                    issue(f"the goal ({goal[0]:g}, {goal[1]:g}) m lies outside the terrain's {_site(terrain)} site")
                elif inside is not None and inside.height > crossable_height():
                    issue(f"the goal ({goal[0]:g}, {goal[1]:g}) m is inside rock {inside.id} "
                          f"({inside.diameter * 100:.0f} cm across, {inside.height * 100:.0f} cm high) with no "
                          f"place within {tol * 100:g} cm of it that the vehicle can reach")
                else:
                    issue(f"no way to ({goal[0]:g}, {goal[1]:g}) m within {radius * 100:.0f} cm on the ground truth: "
                          f"rocks taller than {crossable_height() * 100:g} cm close it off")
            pos, slack = goal, radius
        elif c.op in ("dig", "bury_seismometer"):
            t = p.target if c.op == "dig" else p.at
            where = (float(t.x), float(t.y))
            why = _dig_issue(terrain, *where)
            if _off_site(terrain, where):
                issue(f"({where[0]:g}, {where[1]:g}) m lies outside the terrain's {_site(terrain)} site")
            elif why is not None:
                issue(why)
            elif not reach().can_dig(where, float(p.depth)):
                issue(f"no place the vehicle can reach and stand at, clear of the rocks taller than "
                      f"{crossable_height() * 100:g} cm, brings the arm over ({where[0]:g}, {where[1]:g}) m "
                      f"({float(p.depth) * 100:g} cm deep: the arm's {ARM_REACH * 100:g} cm from the shoulder)")
            pos, slack = where, VEHICLE_LENGTH / 2.0 + ARM_REACH
        elif c.op in ("spectrometer", "laser", "image") and targets:
            t = targets[0]
            rock = rock_of(t) if isinstance(t, RockTarget) else None
            if isinstance(t, PointTarget) or rock is not None:
                where = (float(t.x), float(t.y)) if rock is None else (float(rock.x), float(rock.y))
                pos, slack = where, VEHICLE_LENGTH / 2.0 + ARM_REACH + (rock.diameter / 2.0 if rock else 0.0)
        elif c.op == "localize":
            d = math.hypot(pos[0] - s.lander[0], pos[1] - s.lander[1])
            if d - slack > fix_range:
                issue(f"planned at ({pos[0]:g}, {pos[1]:g}) m, {d:.1f} m from the lander, beyond the {fix_range:g} m "
                      f"range of the {localization} fix")
        elif c.op == "panel" and p.mode == "tilt" and p.tilt is not None and abs(p.tilt) > PANEL_TILT_LIMIT + 1e-9:
            issue(f"panel tilt {math.degrees(p.tilt):.0f} deg beyond its +-{math.degrees(PANEL_TILT_LIMIT):.0f} deg range")
    return Feasibility(tuple(issues))
