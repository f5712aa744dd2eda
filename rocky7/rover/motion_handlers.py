"""The built-in motion commands' handlers: ``goto``, ``turn``, ``localize``, ``panel``, ``wait``.

Registered into the executive's registry the way :mod:`rocky7.rover.science_ops` registers the science
commands (``@register_handler(op)``; the executive imports this module before it runs,
:data:`rocky7.rover.executive.BUILTIN_HANDLER_MODULES`).  Each handler is a
:class:`~rocky7.rover.executive.CommandBehaviour` and uses only its :class:`~rocky7.rover.executive.HandlerContext`
(``ctx.move``, ``ctx.perceive``, ``ctx.localize``, ``ctx.estimate``, ...); the executive keeps the queue, the
state machines, the fault policies and the budgets.
"""

from __future__ import annotations

import math

from rocky7 import failures as F
from rocky7.commands import RockTarget
from rocky7.constants import VEHICLE_LENGTH
from rocky7.failures import NAV_COLLISION, NAV_HIGH_CENTRE, NAV_NO_PATH, SCIENCE_NO_TARGET, SENSOR_FAULT
from rocky7.rover import navigation as nav
from rocky7.rover.final_approach import FinalApproach, facing_heading, turn_plan
from rocky7.rover.executive import CommandBehaviour, Status, register_handler
from rocky7.hardware.vehicle import Motion, Pose, Straight, Turn, wrap_angle

# --- timing and tolerances (project choices; the paper gives none of them) ------------------------------
PANEL_MOVE_TIME = 5.0  # [s] pointing the one-axis solar panel (motors on)
TURN_TOLERANCE = math.radians(3.0)  # [rad] `turn` re-turns until the sun-corrected heading is this close
TURN_MAX_STEPS = 8  # motions a `turn` command may use (the turn, corrections, and a way round a hazard of up to four
# motions: final_approach.turn_plan)
WAIT_CHUNK = 60.0  # [s] a `wait` advances the clock this much per decision (budgets are checked between)
ROCK_STANDOFF = 0.05  # [m] gap left between the vehicle's end and a rock that a `goto` targets

class Episode:
    """One Rocky 3 navigation episode (Fig. 6) to ``goal`` driven through a handler's context: the goto's
    loop, also used by the science handlers to reach a stance the hazard map gives no straight way to.

    ``tolerance`` [m] becomes the navigator's ``position_error_small`` when it is below the medium distance.
    Each :meth:`step` is one update: Localize -> a fix (none: dead reckoning, with an event); DetectObstacles ->
    one look of the pair at the end facing the travel; Move -> one motion through ``ctx.move`` (checked against
    the hazard map).  It returns None while the episode runs, then its :class:`~rocky7.rover.navigation.Arrived`
    or :class:`~rocky7.rover.navigation.Failed` (a sensor fault is a ``Failed`` of category ``sensor.fault``).
    The navigator's own machine drives the executive's navigation machine, event for event."""

    def __init__(self, ctx, goal: tuple[float, float], tolerance: float = 0.0) -> None:
        self.ctx = ctx
        params = ctx.nav_params
        if 0 < tolerance < params.position_error_medium:
            params = params.with_overrides({"position_error_small": tolerance})
        self.nav = nav.Rocky3Navigator(goal=goal, params=params, approach=FinalApproach(ctx.hazard_memory),
                                       trail=lambda: ctx.hazard_memory.track)
        self._sent = 0
        if ctx.navigation.state != "idle":
            ctx.navigation.go("idle", "reset")
        self.req: nav.Request = self.nav.start()
        self._forward()

    def _forward(self) -> None:
        """Forward all of ``nav.events`` (including the ones it records without calling handlers)."""
        m = self.ctx.navigation
        for ev in self.nav.events[self._sent:]:
            m.go(ev.target.value, ev.reason)
        self._sent = len(self.nav.events)

    def step(self) -> nav.Arrived | nav.Failed | None:
        ctx = self.ctx
        req = self.req
        if isinstance(req, (nav.Arrived, nav.Failed)):
            return req
        if isinstance(req, nav.Localize):
            why = ctx.localize()
            if why is not None:
                ctx.emit("navigation", "no-fix", f"no global fix ({why}): dead reckoning")
            self.req = self.nav.feed(nav.Localized(ctx.estimate.pose))
        elif isinstance(req, nav.DetectObstacles):
            c = ctx.perceive(req.cameras.value, req.depth)
            if ctx.sensor_fault is not None:
                return nav.Failed(ctx.sensor_fault, SENSOR_FAULT)
            self.req = self.nav.feed(nav.Classified(c))
        elif isinstance(req, nav.Move):
            out = ctx.move(req.motion, req.cameras.value, req.margin)
            if out.fault is not None:
                return nav.Failed(out.fault, SENSOR_FAULT)
            self.req = self.nav.feed(nav.Moved(out.pose, out.completed, out.reason, out.refused))
        self._forward()
        return self.req if isinstance(self.req, (nav.Arrived, nav.Failed)) else None

    def close(self, arrived: bool, why: str, done: str) -> None:
        """Bring the navigation machine back to idle (through arrived or fault) once the episode is over."""
        m = self.ctx.navigation
        if m.state != "idle":
            if m.state not in ("arrived", "fault"):
                m.go("arrived" if arrived else "fault", why)
            m.go("idle", done)


@register_handler("goto")
class Goto(CommandBehaviour):
    """``goto``: one Rocky 3 navigation episode (Fig. 6) to the target, within the command's tolerance.

    The navigator's ``position_error_small`` becomes the command's tolerance (when below the medium
    distance).  A rock target is approached to a stand-off point on the line from the rover to the
    rock, the rock's radius + half the vehicle length + ``ROCK_STANDOFF`` short of its centre (the
    vehicle's end 5 cm from the rock).  Rocky 3 navigation treats the rock as an obstacle when it
    stands in the 50 cm the hazard detection checks (section 4.3), so the rover arrives only when the
    tolerance covers that: with ``within`` >= about 50 cm (the missions use 60 cm) it stops one look
    before the rock enters the view; with a small tolerance it searches and gives up with a fault.
    The last approach that brings an instrument into reach is the science handlers' work.
    Each navigator request is one update: Localize -> a fix (none: dead reckoning, with an event);
    DetectObstacles -> one look of the pair at the end facing the travel; Move -> one motion.
    """

    def start(self) -> Status | None:
        ctx = self.ctx
        goal = ctx.resolve(self.params.target)
        if goal is None:
            t = self.params.target
            return self.fail(f"no rock {getattr(t, 'name', '')!r} within {getattr(t, 'within', 0):g} m "
                             f"of ({t.x:g}, {t.y:g})", SCIENCE_NO_TARGET)
        if isinstance(self.params.target, RockTarget):
            rock = ctx.designate(self.params.target)
            p = ctx.estimate.pose
            d = math.hypot(goal[0] - p.x, goal[1] - p.y)
            off = rock[2] / 2.0 + VEHICLE_LENGTH / 2.0 + ROCK_STANDOFF
            if d > off:
                goal = (goal[0] - (goal[0] - p.x) / d * off, goal[1] - (goal[1] - p.y) / d * off)
        self.goal = goal
        self.episode = Episode(ctx, goal, float(self.params.tolerance))
        return None

    def update(self) -> Status:
        r = self.episode.step()
        if isinstance(r, nav.Arrived):
            return Status.SUCCESS
        if isinstance(r, nav.Failed):
            return self.fail(r.reason, r.category)
        return Status.RUNNING

    def finish(self, status: Status) -> None:
        if hasattr(self, "episode"):
            self.episode.close(status is Status.SUCCESS, self.fault or "done", f"goto {status.value}")


@register_handler("turn")
class TurnCommand(CommandBehaviour):
    """``turn``: rotate about the nominal axis to an absolute heading or to face a point (the heading at which
    the vehicle centre faces it once the turn about the axis is made: the bearing from the axis point); the
    heading is checked with the sun sensor after each motion and corrected until within ``TURN_TOLERANCE``.  A turn
    the hazard check refuses (or a rock stops) is made the other way round, or after a short straight back or on,
    or a longer way round (a part turn, a straight, the rest), whichever the hazard map allows
    (``final_approach.turn_plan``)."""

    def start(self) -> Status | None:
        self.steps = 0
        self.detour: list[Motion] = []  # the motions of a way round a refused turn still to make
        self.last_refusal: str | None = None
        self.collided = False  # a motion of this command was stopped by a rock (else its refusals only)
        if self.params.face is not None:
            p = self.ctx.resolve(self.params.face)
            if p is None:
                return self.fail("no rock to face at the designated place", SCIENCE_NO_TARGET)
            self.face = p
        self.ctx.navigation.go("turning", "turn command")
        return None

    def _target(self, pose: Pose | None = None) -> float:
        """The heading to turn to, from the estimated pose (or ``pose``)."""
        if self.params.heading is not None:
            return float(self.params.heading)
        # The bearing of the face point from the nominal rotation axis, not from the vehicle centre (a turn in
        # place rotates about that axis, 0.165 m behind the centre): ``final_approach.facing_heading``.  Aimed from
        # the centre, the command failed on missions/seismometer.r7, mars_nominal seed 2, `face quiet_spot`.
        return facing_heading(self.ctx.vehicle, self.ctx.estimate.pose if pose is None else pose, self.face)

    def update(self) -> Status:
        e = float(wrap_angle(self._target() - self.ctx.estimate.pose.heading))
        if abs(e) <= TURN_TOLERANCE and not self.detour:
            return Status.SUCCESS
        if self.steps >= TURN_MAX_STEPS:
            if self.last_refusal is not None:
                return self.fail(f"turn not made: {self.last_refusal}", self._category())
            return self.fail(f"heading still {math.degrees(e):.1f} deg off after {self.steps} turns", NAV_NO_PATH)
        self.steps += 1
        m: Motion = self.detour.pop(0) if self.detour else Turn(e)
        out = self.ctx.move(m, "rear" if isinstance(m, Straight) and m.distance < 0 else "front")
        if out.fault:
            return self.fail(out.fault, SENSOR_FAULT)
        if out.refused or not out.completed:
            r = out.reason or ""
            if not out.refused and "collision" not in r:
                return self.fail(f"turn stopped: {out.reason}", NAV_HIGH_CENTRE)
            # A turn in place sweeps the front corners 0.53 m about the nominal axis: beside a rock (where a `goto
            # ... within L` may end) it can be refused or stopped where the turn the other way round, or the turn
            # after a few centimetres back or on, is free (missions/seismometer.r7 on vl1 seed 15: `face
            # quiet_spot` after the goto beside a rock).  Project choice: the quickest such way round that the
            # hazard map (with what the refusal or the stop added) allows, each motion checked again when made.
            self.last_refusal = r
            self.collided |= not out.refused
            self.detour = turn_plan(self.ctx.hazard_memory, self.ctx.estimate.pose, self._target) or []
            if not self.detour:
                return self.fail(f"turn not made: {out.reason}" if out.refused else f"turn stopped: {out.reason}",
                                 self._category())
        return Status.RUNNING

    def _category(self) -> str:
        """A turn not made: nav.collision when a rock stopped one of its motions, else nav.no_path (the hazard
        map refused every way to the heading; nothing was touched)."""
        return NAV_COLLISION if self.collided else NAV_NO_PATH

    def finish(self, status: Status) -> None:
        if self.ctx.navigation.state == "turning":
            self.ctx.navigation.go("idle", f"turn {status.value}")


@register_handler("localize")
class LocalizeCommand(CommandBehaviour):
    """``localize``: a global fix (lander, or beacon + sun heading); no fix is a fault."""

    def start(self) -> Status | None:
        self.ctx.navigation.go("localizing", "localize command")
        return None

    def update(self) -> Status:
        why = self.ctx.localize()
        if why is not None:
            return self.fail(f"no position fix: {why}", F.LOC_NO_FIX)
        return Status.SUCCESS

    def finish(self, status: Status) -> None:
        if self.ctx.navigation.state == "localizing":
            self.ctx.navigation.go("idle", f"localize {status.value}")


@register_handler("panel")
class PanelCommand(CommandBehaviour):
    """``panel track`` (point the one-axis panel at the sun for every later command) or ``panel tilt A``."""

    def update(self) -> Status:
        w = self.ctx.world
        if self.params.mode == "track":
            w.set_panel(track=True)
        else:
            lim = w.power.panel.tilt_limit if w.power.panel is not None else math.pi / 2
            tilt = float(self.params.tilt or 0.0)
            if abs(tilt) > lim + 1e-9:
                return self.fail(f"panel tilt {math.degrees(tilt):.0f} deg beyond its "
                                 f"+-{math.degrees(lim):.0f} deg range", F.PLAN_INFEASIBLE)
            w.set_panel(track=False, tilt=tilt)
        w.idle(PANEL_MOVE_TIME, "panel", motors_on=True)
        self.ctx.emit("power", "panel", f"panel {self.params.mode}", tilt=w.power.tilt)
        return Status.SUCCESS


@register_handler("wait")
class WaitCommand(CommandBehaviour):
    """``wait D``: stand still (computer and sensors on) for D seconds, in chunks of ``WAIT_CHUNK``."""

    def start(self) -> Status | None:
        self.left = float(self.params.duration)
        return None

    def update(self) -> Status:
        if self.left <= 0:
            return Status.SUCCESS
        dt = min(self.left, WAIT_CHUNK)
        self.ctx.world.idle(dt, "wait")
        self.left -= dt
        return Status.SUCCESS if self.left <= 1e-9 else Status.RUNNING
