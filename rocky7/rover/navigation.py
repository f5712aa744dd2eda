"""The Rocky 3 navigation algorithm (paper section 4.3, Fig. 6, Fig. 7, Table 5) as an explicit state machine.

The navigator never reads the terrain: it is driven by the estimated pose,
the goal and the stereo (or, for comparison, oracle) obstacle
classification, and it answers with requests.  One way-point is one
navigation episode::

    nav = Rocky3Navigator(goal=(x, y))
    req = nav.start()                       # -> Localize()
    while not isinstance(req, (Arrived, Failed)):
        if isinstance(req, Localize):        req = nav.feed(Localized(estimated_pose))
        elif isinstance(req, DetectObstacles): req = nav.feed(Classified(perceive(req.cameras)))
        elif isinstance(req, Move):          req = nav.feed(Moved(estimated_pose_after, completed))

Every state change is a :class:`NavEvent` (kept in ``nav.events`` and sent
to every handler in ``nav.handlers``).

The seven steps of Fig. 6 and how they are read here:

1. LOCALIZATION - ask for a global fix (``Localize``); the executive answers
   with the estimator's pose after the lander (or beacon) fix.
2. WAY-POINT - the reference position is this episode's goal.
3. TURN-TO-GOAL - position error small: the way-point is reached (Fig. 6's
   "goto 1" is the next way-point's localization: the episode ends
   ``Arrived``); else turn in place (about the nominal axis) to face the goal.
4. OBSTACLE-DETECT - ask for a classification from the cameras at the end
   that faces the direction of travel (front; rear when backing out).
5. TURN-IN-PLACE - centre, or left and right: turn the nominal rotation
   right, goto 4.  Left (right) only: if the previous obstacle was on the
   right (left), turn half the nominal rotation right (left) - Fig. 7a, "turn
   halfway back" - and thread the needle (6); else turn the nominal
   rotation right (left), goto 4.  Clear: loop to the goal (7).
6. THREAD-THE-NEEDLE - centre: a dead-end alley; retreat straight backward
   the whole remembered alley length (looking with the rear cameras), then
   resume the original turn-in-place search (4, 5) in the direction it was
   turning.  Left or right: move the nominal translation forward, add it to
   the alley length, detect again and stay in 6.  Clear: move the nominal
   translation forward, goto 4.
7. LOOP-TO-GOAL - orientation error small: straight; medium: an arc of the
   large radius toward the goal; large: if the position error is medium
   (within the medium distance) turn to face the goal (3) to stop orbiting,
   else an arc of the small radius; then goto 4.

Interpretations (the figure is terse; each is a documented choice):
- The position test of step 3 is also applied on entering step 7: Fig. 6
  never returns to step 3 while the orientation error is small, so without
  it the rover would drive straight past its goal.
- "Previous obstacle" is the side of the last one-sided obstacle seen in
  the current turn-in-place search; it is forgotten when the rover moves
  on (a clear view, or a thread/retreat).
- After a retreat, the alley's heading and mouth are remembered as a dead
  end: a view along it from near its mouth counts as blocked, so the rover
  does not thread the same alley again; the first step-5 decision after a
  retreat turns the nominal rotation in the direction the search was going.
- A centre obstacle seen right after the half turn (alley length 0) is a
  dead end of length 0: nothing to retreat, the search resumes.
- A motion the world stopped (collision, step, high-centring: ``Moved``
  with ``completed=False``) is not in Fig. 6.  The project adds a RECOVER
  state: look back with the rear cameras, back off the nominal translation
  (if the rear is clear), turn the nominal rotation away from the side the
  stopped motion was turning to (the search direction for a straight
  move), then step 4.  A stopped backward motion goes straight to step 4.
  (The cameras see only the regions ahead, so a rock beside the vehicle can
  be met by an arc or a turn; Rocky 7 knows only that its wheels stopped.)

Corrections (issue 13; each marked ``# CORRECTION Fig. 6`` in the code and
tested in tests/test_nav_corrections.py from the terrain and seed where the
literal rule failed); Fig. 6's seven steps and Table 5's values are unchanged:
- Step 5's centre obstacle turns the search's current direction, not always
  right (the literal rule oscillates between two rocks); a fresh search (the
  first turn since the rover last translated) turns toward the goal's side
  (``search_toward_goal``), right when the goal is straight ahead.
- When a search has found a clear heading, the rover moves the nominal
  translation along it before looping to the goal (``advance_after_search``;
  section 4.3: "after clearing an obstacle, the rover does not turn to face
  the goal"), as step 6 does when the needle is threaded.
- Step 3's position test is made after every motion (at step 5 and in step 6's alley, before a blocked
  view is acted on; a clear view goes to step 7, which makes it), not only on a clear view (``position_test_every_look``): a search or threading move that ends within the
  tolerance beside a rock that blocks the view is an arrival.
- Within 0.5 m plus the tolerance of the goal, the regions are judged only up to where the vehicle's end
  will be when its centre is within the tolerance (``judge_up_to_goal``): a rock or the site's edge just
  beyond the goal is not in the way.
- A forward straight (the nominal translation) whose line passes the goal within the tolerance ends at the
  line's point nearest the goal instead of overshooting it out of the tolerance (``stop_at_goal``).
- Obstacles left and right with the centre clear are Fig. 7a's needle seen in one look: the rover
  threads it (step 6) instead of turning away as from a centre obstacle
  (``thread_between_both_sides``).
- A turn the hazard check refused is not turned back into: when the view asks for a turn the refused
  way, the rover backs off the nominal translation and makes the turn from there; after both ways were
  refused, it backs off and makes the search's turn (``no_turn_back_to_refusal``).
- Within a vehicle length beyond the tolerance of the goal, when the view is blocked or a motion refused, the
  rover drives a short turn + straight (+ turn + straight) to a stance within the tolerance that its own hazard
  map allows - side-on to a rock beside the goal, where facing it the front would reach the rock first
  (``final_approach``; the candidates and the check: ``rocky7/rover/final_approach.py``).
- Every motion is checked against the latest hazard map before it is made
  (``rocky7/rover/motion_check.py``); a refused turn is made the other way
  (a turn in place sweeps the front corners 0.53 m about the nominal axis,
  outside the regions the cameras check); both ways refused: back off the
  nominal translation; a refused forward motion counts as a centre obstacle.
- A translation the hazard check refused does not forget the turn refused before it (the vehicle has not
  moved): a second turn refused the other way is "both ways refused" (``keep_refused_turn``).
- Where both turns were refused, the way in is remembered as a dead end (its mouth where the back-off ends):
  the search that turns on round the rocks beside it does not drive straight back in (``remember_turn_trap``).
- A side obstacle seen right after a turn away from a remembered dead end does not turn the vehicle back
  toward that dead end: the search turns on the way it turned from it (``no_turn_back_into_dead_end``).
- When the back-off before a turn back toward a refused turn is refused too (a hazard behind), the rover is
  boxed in on that side: the search turns on the other way, past the side obstacle, instead of looking again
  from the same pose and repeating the same requests (``turn_on_when_boxed``).
- When both of the search's turns and the back-off were refused (hazards beside and behind) and the view from
  that stance and heading shows the centre clear, the rover drives the nominal translation ahead (checked like
  every motion) instead of looking again and repeating the three refused requests (``advance_when_boxed``).
- A side obstacle (centre clear) whose turn away would bring the vehicle back to a heading its search has already
  seen blocked since the rover last translated, with a one-sided obstacle on the other side seen from there too,
  is threaded along (step 6), as Fig. 7a's "obstacles on both sides in turn": a search in a sector closed by
  one-sided obstacles at both ends swung from end to end over the same views until the give-up bound
  (``thread_before_search_repeats``).
- When ``max_refused_moves`` motions in a row were refused without progress (every way from a stance refused by
  the hazard map's points and the stopped motions' contact points), the rover backs along the way it came (its
  motions as made, undone newest first, up to ``retrace_distance``, each checked), remembers the stance it left
  as a dead end and searches on from there, at most ``max_retraces`` times without progress
  (``retrace_when_boxed``); likewise after ``max_interrupted_moves`` motions stopped by rocks without progress.

An option, measured and not the default (``back_off_along_track``, ``Rocky3Navigator._way_in``): the RECOVER
state's back-off after a stopped arc or turn follows the way the vehicle came instead of the nominal translation
straight back along the new heading, which often meets the rock beside the vehicle again.

Give-up bounds (a fault, never an endless loop), all settings:
``max_turn_without_progress`` (default 10 pi: five full searches around; started again after a retrace) of
turning made - turn-in-place and arc heading change alike; a turn the hazard check refused is not
counted (``turn_bound_counts_made_turns``) - without the distance
to the goal improving by ``progress_distance``; ``max_motions`` motions per
way-point; ``max_interrupted_moves`` stopped motions without progress and
``max_refused_moves`` motions the hazard check refused without progress (each after the retraces above); a dead-end
alley whose way back is blocked.  Each fault carries its category
(``rocky7/failures.py``): ``nav.no_path``, or ``nav.collision`` /
``nav.high_centre`` for stopped motions.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Union

from rocky7.constants import (
    VEHICLE_LENGTH,
    NOMINAL_ROTATION,
    OBSTACLE_CENTRE_RANGE,
    NOMINAL_TRANSLATION,
    ORIENTATION_ERROR_MEDIUM,
    ORIENTATION_ERROR_SMALL,
    POSITION_ERROR_MEDIUM,
    POSITION_ERROR_SMALL,
)
from rocky7.errors import UserError
from rocky7.rover.motion_check import MARGIN as MOTION_MARGIN, TRACK_MARGIN
from rocky7.failures import NAV_COLLISION, NAV_HIGH_CENTRE, NAV_NO_PATH
from rocky7.world.readings import ObstacleClassification
from rocky7.hardware.vehicle import Arc, Motion, Pose, Straight, Turn, describe, scaled, wrap_angle

# Table 5 gives "small" and "large" arc radii only by name (Fig. 7b).  Project choices:
ARC_RADIUS_SMALL = 1.0  # [m] project choice: about twice the 0.53 m turning envelope; 0.25 rad per nominal step
ARC_RADIUS_LARGE = 3.0  # [m] project choice: 0.083 rad per nominal step, gentle correction of a medium error


class NavState(str, Enum):
    IDLE = "idle"
    RECOVER = "recover"  # project addition: after a motion the world stopped (see the module docstring)
    LOCALIZATION = "localization"  # step 1
    WAY_POINT = "way-point"  # step 2
    TURN_TO_GOAL = "turn-to-goal"  # step 3
    OBSTACLE_DETECT = "obstacle-detect"  # step 4
    TURN_IN_PLACE = "turn-in-place"  # step 5
    THREAD_THE_NEEDLE = "thread-the-needle"  # step 6
    LOOP_TO_GOAL = "loop-to-goal"  # step 7
    RETRACE = "retrace"  # CORRECTION Fig. 6: refused all round, back along the way the vehicle came
    FINAL_APPROACH = "final-approach"  # CORRECTION Fig. 6: a stance within the tolerance beside a rock (final_approach.py)
    ARRIVED = "arrived"
    FAULT = "fault"


class CameraEnd(str, Enum):
    """Which stereo pair looks: Rocky 7 has one at each end (section 4.4)."""

    FRONT = "front"
    REAR = "rear"


@dataclass(frozen=True)
class NavigationParameters:
    """Table 5's parameters and the project's settings of the algorithm; override any by name."""

    nominal_translation: float = NOMINAL_TRANSLATION  # [m] Table 5
    nominal_rotation: float = NOMINAL_ROTATION  # [rad] Table 5
    orientation_error_small: float = ORIENTATION_ERROR_SMALL  # [rad] Table 5
    orientation_error_medium: float = ORIENTATION_ERROR_MEDIUM  # [rad] Table 5
    position_error_small: float = POSITION_ERROR_SMALL  # [m] Table 5
    position_error_medium: float = POSITION_ERROR_MEDIUM  # [m] Table 5
    arc_radius_small: float = ARC_RADIUS_SMALL  # [m] project choice (see above)
    arc_radius_large: float = ARC_RADIUS_LARGE  # [m] project choice (see above)
    obstacle_threshold: float = 0.5  # fuzzy membership at which a region is an obstacle (project choice)
    unknown_threshold: float = 0.5  # unseen fraction at which a region counts as blocked (project choice)
    max_turn_without_progress: float = 10.0 * math.pi  # [rad] give-up bound (project choice: five searches around;
    # 6 pi until session 10: on VL2 rock rows the rover orbits a while before a way opens - bench_nav tuning set, vl2
    # oracle, 95.3 -> 97.4 %, the runs that gave up at 6 pi arriving on 22-46 m paths, none colliding; stereo runs
    # that reach 6 pi end the same with either bound, bench/RESULTS-nav.md "Session 10")
    progress_distance: float = 0.10  # [m] improvement of the goal distance that counts as progress
    max_motions: int = 400  # give-up bound per way-point (project choice: 100 m of nominal moves)
    max_interrupted_moves: int = 4  # stopped motions without progress before giving up (project choice)
    max_refused_moves: int = 12  # motions refused by the hazard check without progress before giving up
    check_rear_before_retreat: bool = True  # look with the rear cameras before backing out of an alley
    dead_end_radius: float = POSITION_ERROR_SMALL  # [m] how near an alley mouth a remembered dead end applies
    advance_after_search: bool = True  # CORRECTION Fig. 6: a nominal translation along the heading a search cleared
    keep_search_direction: bool = True  # CORRECTION Fig. 6: a centre obstacle turns the search's way, not always right
    search_toward_goal: bool = True  # CORRECTION Fig. 6: a fresh search on a centre obstacle turns to the goal's side
    thread_between_both_sides: bool = True  # CORRECTION Fig. 6: left and right blocked, centre clear: thread the needle
    no_turn_back_to_refusal: bool = True  # CORRECTION Fig. 6: back off rather than turn back toward a refused turn
    position_test_every_look: bool = True  # CORRECTION Fig. 6: step 3's position test after every motion, not only on a clear view
    judge_up_to_goal: bool = True  # CORRECTION Fig. 6: near the goal, the regions are judged only up to it
    min_view_depth: float = NOMINAL_TRANSLATION + MOTION_MARGIN  # [m] the regions are never cut shorter than the
    # next nominal straight sweeps plus the motion check's margin (0.33 m): a view judged clear is a straight allowed
    stop_at_goal: bool = True  # CORRECTION Fig. 6: a straight passing the goal within the tolerance stops beside it
    turn_bound_counts_made_turns: bool = True  # CORRECTION Fig. 6: a refused turn does not count toward the give-up bound
    keep_refused_turn: bool = True  # CORRECTION Fig. 6: a refused translation does not forget the turn refused before it
    remember_turn_trap: bool = True  # CORRECTION Fig. 6: where both turns were refused is a dead end: not driven back into
    no_turn_back_into_dead_end: bool = True  # CORRECTION Fig. 6: a side obstacle after a dead-end turn keeps the turn on
    turn_on_when_boxed: bool = True  # CORRECTION Fig. 6: back-off before a turn back toward a refusal refused: turn on
    thread_before_search_repeats: bool = True  # CORRECTION Fig. 6: a turn away back over a heading searched from here: thread
    final_approach: bool = True  # CORRECTION Fig. 6: near the goal, blocked or refused: drive to a stance the map allows
    retrace_when_boxed: bool = True  # CORRECTION Fig. 6: refused all round: back along the way the vehicle came
    advance_when_boxed: bool = True  # CORRECTION Fig. 6: both turns and the back-off refused, centre clear: go ahead
    back_off_along_track: bool = False  # a stopped arc or turn backs off along the way it came (measured, not the
    # default: ``Rocky3Navigator._way_in``)
    retrace_distance: float = 4 * NOMINAL_TRANSLATION  # [m] how far a retrace goes back (project choice)
    max_retraces: int = 2  # retraces without progress before the refusals' or the stops' bound gives up (project choice)
    final_approach_reach: float = VEHICLE_LENGTH  # [m] beyond the tolerance, where the final approach is tried

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool):
                continue
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise UserError(f"navigation setting {f.name!r} must be a positive number, got {v!r}")
        if self.orientation_error_small >= self.orientation_error_medium:
            raise UserError("navigation setting 'orientation_error_small' must be below 'orientation_error_medium'")
        if self.position_error_small >= self.position_error_medium:
            raise UserError("navigation setting 'position_error_small' must be below 'position_error_medium'")

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def with_overrides(self, overrides: Mapping[str, Any]) -> "NavigationParameters":
        """A copy with settings changed by name; an unknown name is a :class:`UserError`."""
        import difflib

        for k in overrides:
            if k not in self.names():
                close = difflib.get_close_matches(k, self.names(), n=1)
                raise UserError(
                    f"unknown navigation setting {k!r}",
                    hint=f"did you mean {close[0]!r}?" if close else "known: " + ", ".join(self.names()),
                )
        return dataclasses.replace(self, **dict(overrides))


# --- requests (navigator -> executive) and responses (executive -> navigator) -----------------

@dataclass(frozen=True)
class Localize:
    """Step 1: get a global position fix and answer with :class:`Localized`."""


@dataclass(frozen=True)
class DetectObstacles:
    """Step 4: classify the terrain seen by the ``cameras`` pair; answer with :class:`Classified`.  ``depth``
    [m]: judge the regions only this far beyond the vehicle's end (None: Fig. 6's 50 cm)."""

    cameras: CameraEnd = CameraEnd.FRONT
    depth: float | None = None


@dataclass(frozen=True)
class Move:
    """Perform ``motion``; ``cameras`` is the pair that faces the direction of travel.  Answer :class:`Moved`."""

    motion: Motion
    cameras: CameraEnd = CameraEnd.FRONT
    margin: float | None = None  # [m] the hazard check's margin (None: motion_check.MARGIN)


@dataclass(frozen=True)
class ApproachPlan:
    """The final approach's planner's answer (``Rocky3Navigator.approach``): the motions to a stance within the
    tolerance (none: no stance found) and the hazard check's margin they were planned with (None: the standard)."""

    motions: tuple[Motion, ...]
    margin: float | None = None
    nearest: float | None = None  # [m] no stance: the nearest remembered hazard or contact point to the goal (None:
    # none near it)


@dataclass(frozen=True)
class Arrived:
    pose: Pose


@dataclass(frozen=True)
class Failed:
    reason: str
    category: str = NAV_NO_PATH  # rocky7.failures code


Request = Union[Localize, DetectObstacles, Move, Arrived, Failed]


@dataclass(frozen=True)
class Localized:
    pose: Pose


@dataclass(frozen=True)
class Classified:
    classification: ObstacleClassification


@dataclass(frozen=True)
class Moved:
    pose: Pose  # estimated pose after the motion
    completed: bool = True
    reason: str | None = None  # why the world stopped it (collision, step, high-centring), or why it was refused
    refused: bool = False  # not made: the hazard map says it would sweep the vehicle into a hazard


Response = Union[Localized, Classified, Moved]


@dataclass(frozen=True)
class NavEvent:
    index: int  # order within the episode
    source: NavState
    target: NavState
    reason: str
    machine: str = "navigation"


@dataclass
class _DeadEnd:
    x: float
    y: float
    heading: float
    trap: bool = False  # where both turns were refused (``remember_turn_trap``), not an alley step 6 found


# --- the navigator ------------------------------------------------------------------------------------

@dataclass
class Rocky3Navigator:
    """One way-point episode of the Rocky 3 algorithm (see the module docstring)."""

    goal: tuple[float, float]
    params: NavigationParameters = field(default_factory=NavigationParameters)
    handlers: list[Callable[[NavEvent], None]] = field(default_factory=list)
    # the final approach's planner (rocky7/rover/final_approach.py, on the rover's hazard map): (pose, goal,
    # tolerance) -> the plan to a stance within the tolerance (no motions when it found none), None when it did
    # not search (from the same place on the same map again); None here: no final approach
    approach: Callable[[Pose, tuple[float, float], float], ApproachPlan | None] | None = None
    # the way the vehicle came: its motions as made, oldest first (``motion_check.HazardMemory.track``); None:
    # no retrace (``retrace_when_boxed``)
    trail: Callable[[], Sequence[Motion]] | None = None

    def __post_init__(self) -> None:
        self.state = NavState.IDLE
        self.events: list[NavEvent] = []
        self.pose: Pose | None = None
        self.motions = 0
        self.alley_length = 0.0  # [m] remembered length of the alley being threaded
        self.previous_obstacle: str | None = None  # "left" / "right" within a turn-in-place search
        self.search_direction = -1.0  # -1 right (Fig. 6 turns right on a centre obstacle), +1 left
        self.turned_without_progress = 0.0  # [rad]
        self.best_distance = math.inf
        self.interrupted = 0
        self.refused = 0
        self._refused_turn: float = 0.0  # sign of the last refused turn (0: the last motion was not one)
        self.dead_ends: list[_DeadEnd] = []
        self._resume_after_retreat = False
        self._searched = False  # a turn-in-place search turned since the last clear view
        self._fresh_search = True  # no search turn since the rover last translated
        self._boxed_turn = 0.0  # the turn back toward a refused turn whose back-off is under way (0: none)
        self._dead_end_turn = 0.0  # direction of the last turn away from a remembered dead end (0: none since a translation)
        # the step-5 looks since the rover last translated: (heading [rad], "left" / "right" a one-sided obstacle
        # with the centre clear, "blocked" the centre or both sides, "clear")
        self._stance_looks: list[tuple[float, str]] = []
        self._boxed_advance: Motion | None = None  # the move ahead out of a box (``advance_when_boxed``)
        self._awaiting: str | None = None  # what the last request expects
        self._after_move: Callable[[], Request] | None = None
        self._cameras = CameraEnd.FRONT
        self._approach_plan: list[Motion] = []  # the final approach's motions still to make
        self._approach_margin: float | None = None  # and the check's margin they were planned with
        self._no_stance: tuple[int, float | None] = (0, None)  # the final approach's searches that found no stance,
        # and the nearest hazard to the goal the last one saw (said in a nav.no_path fault: ``_fail``)
        self._retrace: list[Motion] = []  # the retrace's motions still to make
        self._retraced = 0  # retraces since the last progress
        self._boxed_at: Pose | None = None  # where the retrace under way started
        self._boxed_why = ""  # and the fault it stands in for
        self._retrace_made = 0  # motions of the retrace under way made
        self._boxed_category = NAV_NO_PATH  # the category of that fault
        self._way_back: list[Motion] = []  # the back-off along the way in still to make (``back_off_along_track``)
        self._way_back_then: Callable[[], Request] | None = None  # what follows it (None: no such back-off under way)
        self._way_back_made = 0  # its motions made
        self._moved_from: Pose | None = None  # the estimate where the last motion started

    # -- public ---------------------------------------------------------------------------------
    @property
    def active_cameras(self) -> CameraEnd:
        return self._cameras

    @property
    def done(self) -> bool:
        return self.state in (NavState.ARRIVED, NavState.FAULT)

    def start(self) -> Request:
        self._cameras = CameraEnd.FRONT
        return self._go(NavState.LOCALIZATION, "way-point command started", self._do_localize)

    def feed(self, response: Response) -> Request:
        if self.done:
            raise RuntimeError(f"navigation episode already ended ({self.state.value})")
        if isinstance(response, Localized) and self._awaiting == "localize":
            self.pose = response.pose
            self.best_distance = self._distance()
            self._go(NavState.WAY_POINT, f"fix at ({self.pose.x:.2f}, {self.pose.y:.2f})", lambda: None)
            return self._go(NavState.TURN_TO_GOAL, f"goal ({self.goal[0]:.2f}, {self.goal[1]:.2f})",
                            self._do_turn_to_goal)
        if isinstance(response, Classified) and self._awaiting in ("detect", "thread", "rear", "recover", "approach"):
            which = self._awaiting
            self._awaiting = None
            c = response.classification
            if which == "approach":  # the look before a straight of the final approach: the check judges it
                return self._approach_moves(self._approach_plan, looked=True)
            if which == "detect":
                return self._go(NavState.TURN_IN_PLACE, _describe_view(c, self.params), lambda: self._do_turn_in_place(c))
            if which == "thread":
                return self._do_thread(c)
            if which == "recover":
                return self._do_back_off(c)
            return self._do_retreat(c)
        if isinstance(response, Moved) and self._awaiting == "move":
            self._awaiting = None
            self.pose = response.pose
            retracing = self.state == NavState.RETRACE
            if not retracing:
                self._count_turning(response.refused)
            self._account_progress()
            if retracing:
                nxt = self._retrace_moved(response)
                if nxt is not None:
                    return nxt
            if response.refused:
                self.refused += 1
                if self.refused >= self.params.max_refused_moves:
                    why = f"no way to the goal found: {self.refused} motions refused without progress ({response.reason})"
                    return self._start_retrace(why) or self._fail(why)
                self._after_move = None
                if self._way_back_then is not None:
                    return self._way_back_refused()
                boxed, self._boxed_turn = self._boxed_turn, 0.0
                return self._final_approach() or self._do_refused(response.reason or "refused", boxed)
            if not isinstance(self._last_motion, Turn):
                self._refused_turn = 0.0  # a translation moved the vehicle: the refused turns are history
                self._boxed_turn = 0.0
                self._fresh_search = True
                self._dead_end_turn = 0.0
                self._stance_looks = []
            if not response.completed:
                backing = self._way_back_then is not None  # the back-off along the way in stopped: as a back-off
                self._way_back, self._way_back_then = [], None
                self.interrupted += 1
                if self.interrupted >= self.params.max_interrupted_moves:
                    r = response.reason or ""
                    cat = NAV_COLLISION if "collision" in r else NAV_HIGH_CENTRE if r else NAV_NO_PATH
                    why = f"{self.interrupted} motions stopped without progress ({response.reason})"
                    back = self._start_retrace(why, cat) if cat == NAV_COLLISION else None  # rocks met: retrace
                    return back or self._fail(why, cat)
                self._after_move = None
                self.alley_length = 0.0
                self.previous_obstacle = None
                return self._go(NavState.RECOVER, f"motion stopped: {response.reason}", lambda: self._do_recover(backing))
            if self.motions >= self.params.max_motions:
                return self._fail(f"no way to the goal found within {self.params.max_motions} motions")
            if self.turned_without_progress > self.params.max_turn_without_progress:
                return self._fail(
                    f"no way to the goal found: turned {self.turned_without_progress:.2f} rad without progress "
                    f"(bound {self.params.max_turn_without_progress:.2f} rad)")
            nxt, self._after_move = self._after_move, None
            assert nxt is not None
            return nxt()
        raise RuntimeError(f"navigator in state {self.state.value} awaiting {self._awaiting} got {response!r}")

    # -- helpers ------------------------------------------------------------------------------------
    def _go(self, target: NavState, reason: str, action: Callable[[], Request | None]) -> Request:
        ev = NavEvent(len(self.events), self.state, target, reason)
        self.events.append(ev)
        self.state = target
        for h in self.handlers:
            h(ev)
        return action()  # type: ignore[return-value]

    def _fail(self, reason: str, category: str = NAV_NO_PATH) -> Failed:
        n, nearest = self._no_stance
        if n and category == NAV_NO_PATH:
            # what a planner can act on: the way-point itself has no room, as the rover saw it (a goal a few
            # centimetres from a rock: the give-up bound is then only how long the search went on)
            near = "" if nearest is None else f"; the nearest hazard it saw lies {nearest * 100:.0f} cm from the goal"
            reason += (f"; near the goal the final approach found no stance within the "
                       f"{self.params.position_error_small * 100:.0f} cm tolerance that the hazard map allows "
                       f"({n} search{'es' if n > 1 else ''}{near})")
        self._go(NavState.FAULT, reason, lambda: None)
        return Failed(reason, category)

    def _distance(self) -> float:
        assert self.pose is not None
        return math.hypot(self.goal[0] - self.pose.x, self.goal[1] - self.pose.y)

    def _heading_error(self) -> float:
        assert self.pose is not None
        bearing = math.atan2(self.goal[1] - self.pose.y, self.goal[0] - self.pose.x)
        return float(wrap_angle(bearing - self.pose.heading))

    def _move(self, motion: Motion, then: Callable[[], Request], cameras: CameraEnd = CameraEnd.FRONT,
              margin: float | None = None) -> Move:
        self._moved_from = self.pose
        self.motions += 1
        self._last_motion = motion
        self._cameras = cameras
        self._awaiting = "move"
        self._after_move = then
        return Move(motion, cameras, margin)

    def _count_turning(self, refused: bool) -> None:
        """Add the last motion's heading change to the give-up bound's account."""
        if refused and self.params.turn_bound_counts_made_turns:
            # CORRECTION Fig. 6 (the give-up bound, a project addition): a turn the hazard check refused was not
            # turned.  Counted, the refused face-the-goal turns of step 3 (often 1-2 rad each, next to the rock
            # that refuses them) spent half the 6 pi bound while the rover turned 11 rad, and it gave up 1.5 m
            # from its goal (bench/bench_nav.py, vl2 seed 227, oracle).  Refusals have their own bound.
            return
        m = self._last_motion
        if isinstance(m, Turn):
            self.turned_without_progress += abs(m.angle)
        elif isinstance(m, Arc):
            self.turned_without_progress += abs(m.distance / m.radius)

    def _account_progress(self) -> None:
        d = self._distance()
        if d < self.best_distance - self.params.progress_distance:
            self.best_distance = d
            self.turned_without_progress = 0.0
            self.interrupted = 0
            self.refused = 0
            self._retraced = 0

    # -- steps -------------------------------------------------------------------------------------
    def _do_localize(self) -> Request:
        self._awaiting = "localize"
        return Localize()

    def _do_turn_to_goal(self) -> Request:
        d = self._distance()
        if d <= self.params.position_error_small:
            assert self.pose is not None
            self._go(NavState.ARRIVED, f"position error {d:.3f} m is small", lambda: None)
            return Arrived(self.pose)
        e = self._heading_error()
        if abs(e) < 1e-6:
            return self._go(NavState.OBSTACLE_DETECT, "facing the goal", self._do_detect)
        return self._move(Turn(e), lambda: self._go(NavState.OBSTACLE_DETECT, "turned toward goal", self._do_detect))

    def _do_detect(self) -> Request:
        self._awaiting = "detect"
        self._cameras = CameraEnd.FRONT
        return DetectObstacles(CameraEnd.FRONT, self._view_depth())

    def _arrived_while_blocked(self, blocked: bool) -> Request | None:
        """Step 3's position test on a blocked view (``position_test_every_look``): the turn to the goal's
        heading when the vehicle is already within the tolerance, else None."""
        if not (blocked and self.params.position_test_every_look):
            return None
        d = self._distance()
        if d > self.params.position_error_small:
            return None
        return self._go(NavState.TURN_TO_GOAL, f"position error {d:.3f} m is small", self._do_turn_to_goal)

    def _final_approach(self) -> Request | None:
        """The motions to a stance within the tolerance that the hazard map allows (``final_approach``), when
        the goal is near; None: not near, no planner, or no such stance."""
        # CORRECTION Fig. 6: facing a goal a few tens of centimetres from a rock the vehicle cannot cross, the
        # front end (plus the motion check's margin) reaches the rock before the centre is within the tolerance
        # (the vehicle is 61 cm long, Table 1): the straight toward the goal is refused or its view blocked, and
        # steps 5-7 turn round the goal until "12 motions refused" or the turn bound, though a stance side-on to
        # the rock reaches it (missions/sample_return.r7's way-point (4.9, 7.2) m on vl1 seed 17, oracle perception:
        # tests/test_nav_final_approach.py).
        # The paper's intent is to reach the way-point within its tolerance: near it, when the view is blocked
        # or a motion refused, the rover drives a short turn + straight to a stance within the tolerance that
        # its own hazard map allows (rocky7/rover/final_approach.py), every motion checked as always.
        p = self.params
        near = self._distance() <= p.position_error_small + p.final_approach_reach
        if self.approach is None or not p.final_approach or not near:
            return None
        assert self.pose is not None
        plan = self.approach(self.pose, self.goal, p.position_error_small)
        if plan is None or not plan.motions:
            if plan is not None:  # searched: say so in the log (None: not searched again from here)
                self._no_stance = (self._no_stance[0] + 1, plan.nearest)
                self.events.append(NavEvent(len(self.events), self.state, self.state,
                                            "final approach: no stance within the tolerance that the hazard map allows"))
            return None
        self.previous_obstacle = None
        self.alley_length = 0.0
        self._approach_margin = plan.margin
        how = "" if plan.margin is None else f" (check margin {plan.margin * 100:.0f} cm)"
        return self._go(NavState.FINAL_APPROACH, f"final approach{how}: {'; '.join(describe(m) for m in plan.motions)}",
                        lambda: self._approach_moves(list(plan.motions)))

    def _approach_moves(self, plan: list[Motion], looked: bool = False) -> Request:
        """The final approach's next motion; before a straight, a look with the cameras facing it (the plan was
        made on the map of earlier looks; Fig. 6 looks before each of its moves), whose hazards the motion check
        then applies."""
        back = isinstance(plan[0], Straight) and plan[0].distance < 0
        cameras = CameraEnd.REAR if back else CameraEnd.FRONT
        if isinstance(plan[0], Straight) and not looked:
            self._approach_plan = plan
            self._awaiting = "approach"
            self._cameras = cameras
            return DetectObstacles(cameras)
        m = plan.pop(0)
        if plan:
            then = lambda: self._approach_moves(plan)  # noqa: E731
        else:
            then = lambda: self._go(NavState.TURN_TO_GOAL, "final approach made", self._do_turn_to_goal)  # noqa: E731
        return self._move(m, then, cameras=cameras, margin=self._approach_margin)

    def _view_depth(self) -> float | None:
        """How far beyond the vehicle's end the front view is judged (None: Fig. 6's 50 cm)."""
        if not self.params.judge_up_to_goal:
            return None
        # CORRECTION Fig. 6: the regions reach 50 cm beyond the vehicle's end whatever the goal's distance, so a
        # goal within the tolerance of a rock (or of the site's edge, beyond which the view is unknown) is never
        # approached: the rock beyond the goal blocks every view from 0.75 m and the rover searches round its
        # goal until the give-up bound (missions/sample_return.r7, vl1 seed 9: the first way-point 4 cm from a
        # 23 cm rock).  The rover only has to bring its centre within the tolerance: ground farther than the
        # vehicle's end will then be is not in its way, and the regions are judged up to there - but never shorter
        # than the next nominal straight sweeps, plus the motion check's margin (``min_view_depth``): else a view
        # judged clear asks for a straight that the hazard check refuses (tests/data/missions/batch_short.r7,
        # mars_nominal seed 0).  Every motion is still checked against the whole look's hazards.
        ahead = self._distance() - self.params.position_error_small
        if ahead >= OBSTACLE_CENTRE_RANGE:
            return None
        return max(ahead, self.params.min_view_depth)

    def _blocked(self, c: ObstacleClassification) -> tuple[bool, bool, bool]:
        p = self.params
        f = lambda r: r.blocked(p.obstacle_threshold, p.unknown_threshold)  # noqa: E731
        return f(c.left), f(c.centre), f(c.right)

    def _at_dead_end(self, reach: float = 1.0) -> bool:
        """Facing along a remembered dead end from within ``reach`` x ``dead_end_radius`` of its mouth."""
        return self._dead_end_ahead(reach) is not None

    def _dead_end_ahead(self, reach: float = 1.0) -> _DeadEnd | None:
        """The remembered dead end the vehicle faces along from within ``reach`` x ``dead_end_radius`` of its
        mouth, or None."""
        assert self.pose is not None
        for d in self.dead_ends:
            near = math.hypot(self.pose.x - d.x, self.pose.y - d.y) <= reach * self.params.dead_end_radius
            if near and abs(wrap_angle(self.pose.heading - d.heading)) < self.params.nominal_rotation / 2.0:
                return d
        return None

    def _sector_swept(self, angle: float, other: str, looks: list[tuple[float, str]]) -> bool:
        """Of ``looks`` (this stance's, ``_stance_looks``): a turn of ``angle`` [rad] ends within a quarter of the
        nominal rotation of a heading seen blocked, and a one-sided obstacle on the ``other`` side was seen."""
        assert self.pose is not None
        to = self.pose.heading + angle
        back = any(k == "blocked" and abs(float(wrap_angle(to - h))) < self.params.nominal_rotation / 4.0
                   for h, k in looks)
        return back and any(k == other for _, k in looks)

    def _forward(self, t: float) -> Straight:
        """A forward straight of ``t`` [m], or, when it would pass the goal within the tolerance and end outside
        it, of the distance to the point of the line nearest the goal."""
        if self.params.stop_at_goal:
            # CORRECTION Fig. 6: the figure moves the nominal translation (25 cm); with a tolerance below half of
            # it (`goto ... within 10 cm`) a straight can pass the goal within 11 cm, end 18 cm beyond it and never
            # stop there.  Near the site's edge (the view beyond unknown, so blocked) the overshoot turns into a
            # dead end and the rover searches round its goal until the give-up bound (tests/test_nav_corrections.py:
            # a goal 0.5 m inside two edges of a level 4 x 4 m site).  A straight whose line passes within the
            # tolerance stops at the line's point nearest the goal.
            assert self.pose is not None
            dx, dy = self.goal[0] - self.pose.x, self.goal[1] - self.pose.y
            c, s = math.cos(self.pose.heading), math.sin(self.pose.heading)
            along, across = c * dx + s * dy, -s * dx + c * dy
            tol = self.params.position_error_small
            if 0.0 < along < t and abs(across) <= tol and math.hypot(t - along, across) > tol:
                return Straight(along)
        return Straight(t)

    def _turn_then_detect(self, angle: float, reason: str) -> Request:
        if self.params.no_turn_back_to_refusal and self._refused_turn != 0.0 and math.copysign(1.0, angle) == self._refused_turn:
            # CORRECTION Fig. 6: a turn the hazard map refused was made the other way; when the view there asks
            # for a turn back the refused way (an obstacle on that side), the two rules alternate for ever
            # between two headings (bench/bench_nav.py, vl2 seed 110: a rock on the left, the site's edge on
            # the right).  Standing where the refused turn would sweep the vehicle into a hazard, the rover
            # backs off the nominal translation first (the back-off checked too), then looks again.
            self._refused_turn = 0.0
            self.previous_obstacle = None
            self._boxed_turn = angle
            return self._go(NavState.RECOVER, f"{reason}: back toward a refused turn",
                            lambda: self._back_off_straight(angle))
        self._searched = True
        self._fresh_search = False
        return self._move(Turn(angle), lambda: self._go(NavState.OBSTACLE_DETECT, reason, self._do_detect))

    def _do_turn_in_place(self, c: ObstacleClassification) -> Request:
        nom = self.params.nominal_rotation
        left, centre, right = self._blocked(c)
        blocked = left or centre or right
        # CORRECTION Fig. 6: the position test of step 3 is made only on the way to step 7 (a clear view), so
        # a motion of the search or of threading that ends within the goal's tolerance, with a rock beside the
        # goal blocking the view, goes unnoticed and the rover searches round its goal until the give-up bound
        # (tests/data/missions/batch_short.r7, mars_nominal seed 0 and vl2 seed 2).  The test is made after
        # every motion: at step 5, before a blocked view is acted on (a clear view goes to step 7, which tests).
        arrived = self._arrived_while_blocked(blocked) or (self._final_approach() if blocked else None)
        if arrived is not None:
            return arrived
        assert self.pose is not None
        searched_here = list(self._stance_looks)  # the looks from here before this one
        kind = "blocked" if centre or (left and right) else "left" if left else "right" if right else "clear"
        self._stance_looks.append((self.pose.heading, kind))
        if self._resume_after_retreat:
            self._resume_after_retreat = False
            self.previous_obstacle = None
            return self._turn_then_detect(self.search_direction * nom, "resuming the turn-in-place search")
        dead_end = self._dead_end_ahead()
        if dead_end is not None:
            if not dead_end.trap:
                self.previous_obstacle = None
            # (with ``remember_turn_trap``) the place that refused both turns lies between the headings the search
            # is turning over: the obstacle side seen before it is kept, so that an obstacle on the other side after
            # it is Fig. 7a's "obstacles on both sides in turn" - the half turn back and threading - instead of the
            # search turning away from each side in turn across the trap's heading for ever (vl2 seed 224, stereo)
            self._dead_end_turn = self.search_direction
            return self._turn_then_detect(self.search_direction * nom, "remembered dead-end alley ahead")
        if left and right and not centre and self.params.thread_between_both_sides and not self._at_dead_end(2.0):
            # CORRECTION Fig. 6: obstacles left and right with the centre clear is Fig. 7a's needle seen in one look
            # (two obstacles the vehicle can drive between, within its turning circle); the figure's step 5 turns
            # away from it as from a centre obstacle, and in a rock field whose gaps are narrower than the side
            # regions' reach (0.87 m each side) the rover turns round every gap until the give-up bound
            # (bench/bench_nav.py, vl2 seed 113).  It threads the needle (step 6), as after the half turn -
            # except along a remembered dead end from within twice its radius of the mouth (after the retreat
            # and the search's nominal translation, the view along the alley showed both sides again:
            # tests/test_run_navigation.py, run_dead_end.toml).
            self.previous_obstacle = None
            self.alley_length = 0.0
            self._searched = False
            return self._go(NavState.THREAD_THE_NEEDLE, "obstacles left and right, centre clear: thread the needle",
                            lambda: self._do_thread(c))
        if centre or (left and right):
            # CORRECTION Fig. 6: the figure turns right on every centre obstacle.  Read literally, "right
            # blocked -> turn left -> centre blocked -> turn right -> right blocked ..." oscillates between two
            # rocks for ever (missions/dig.r7, mars_nominal seed 0, oracle perception).  Step 5's intent is to
            # keep the turn direction of the search (the paper's "remember the previous obstacle side"), so a
            # centre obstacle turns the search's way; a fresh search still starts to the right.
            self.previous_obstacle = None
            if not self.params.keep_search_direction:
                self.search_direction = -1.0  # the literal rule
            if self._fresh_search and self.params.search_toward_goal:
                # CORRECTION Fig. 6: a fresh search (the first since the rover last moved on) turns toward the
                # side the goal lies on rather than always right: always right, the persistent search walks the
                # rover round the right of every rock cluster, away from a goal on its left (vl2 seed 9 of
                # bench/bench_nav.py).  Fig. 6's right turn stays when the goal is straight ahead.
                e = self._heading_error()
                self.search_direction = 1.0 if e > self.params.orientation_error_small else -1.0
            way = "right" if self.search_direction < 0 else "left"
            return self._turn_then_detect(self.search_direction * nom, f"turned nominal rotation {way}")
        if left or right:
            side = "left" if left else "right"
            other = "right" if left else "left"
            away = -1.0 if left else 1.0  # turn away from the obstacle
            if self.previous_obstacle == other:
                # Fig. 7a: obstacles on both sides in turn: turn halfway back and thread the needle
                self.previous_obstacle = None
                self.alley_length = 0.0
                self._searched = False  # step 6 moves on by itself
                half = away * nom / 2.0
                return self._move(Turn(half), lambda: self._go(
                    NavState.THREAD_THE_NEEDLE, f"obstacle {side} after obstacle {other}: half turn {other}",
                    self._do_thread_detect))
            if self.params.no_turn_back_into_dead_end and self._dead_end_turn == -away:
                # CORRECTION Fig. 6: turning away from a side obstacle would turn the vehicle back toward the
                # remembered dead end it has just turned from (step 5's "turn away" and the dead-end memory pull
                # opposite ways).  Read literally, the rover alternated over three headings beside the dead end -
                # side obstacle, turn back, dead end ahead, turn again - until the give-up bound, in a pocket between
                # the site's edge and rocks (bench/bench_nav.py, vl2 seed 427, oracle).  The search keeps turning
                # the way it turned from the dead end, past the side obstacle, as a circular search does.
                self.previous_obstacle = side
                way = "right" if self._dead_end_turn < 0 else "left"
                return self._turn_then_detect(self._dead_end_turn * nom,
                                              f"turned nominal rotation {way} on, away from the dead end behind")
            if self.params.thread_before_search_repeats and self._sector_swept(away * nom, other, searched_here):
                # CORRECTION Fig. 6: turning away from a side obstacle turns the vehicle back over the blocked
                # headings its search has already looked along from here, without a translation since, toward a
                # one-sided obstacle on the other side it has seen from here too.  Read literally, a search in a
                # sector closed at both ends by one-sided obstacles (centre clear) and blocked between them swings
                # from end to end - at each end "turn away", back over the same blocked headings - the same views
                # every time, until the give-up bound without moving (bench/bench_nav.py, vl2 seed 614, oracle: at
                # (7.2, 4.6) m, five sweeps between 150 and -71 deg).  The step-5 rule "previous obstacle on the
                # other side" holds across the blocked headings: Fig. 7a's "obstacles on both sides in turn", which
                # the figure meets by threading the needle; the centre here is clear, so the rover threads along
                # this heading (step 6; each move checked as always) instead of repeating the search.
                self.previous_obstacle = None
                self.alley_length = 0.0
                self._searched = False
                return self._go(NavState.THREAD_THE_NEEDLE,
                                f"obstacle {side}, centre clear, the turn away goes back over headings searched from "
                                f"here: thread the needle", lambda: self._do_thread(c))
            self.previous_obstacle = side
            self.search_direction = away
            return self._turn_then_detect(away * nom, f"turned nominal rotation {other}")
        self.previous_obstacle = None
        searched, self._searched = self._searched, False
        if searched and self.params.advance_after_search:
            # CORRECTION Fig. 6: after a turn-in-place search, step 7 with a large orientation error within the
            # medium distance turns straight back to face the goal (step 3) without moving, sees the same rock and
            # searches again, for ever (missions/dig.r7, mars_nominal seed 3, oracle perception).  The search has
            # just found a clear heading: move the nominal translation along it first, as step 6 does when the
            # needle is threaded, then loop to the goal.
            return self._move(self._forward(self.params.nominal_translation), lambda: self._go(
                NavState.OBSTACLE_DETECT, "moved along the heading the search found clear", self._do_detect))
        return self._go(NavState.LOOP_TO_GOAL, "clear", self._do_loop)

    def _do_thread_detect(self) -> Request:
        self._awaiting = "thread"
        self._cameras = CameraEnd.FRONT
        return DetectObstacles(CameraEnd.FRONT, self._view_depth())

    def _do_thread(self, c: ObstacleClassification) -> Request:
        left, centre, right = self._blocked(c)
        t = self.params.nominal_translation
        # CORRECTION Fig. 6 (``position_test_every_look``, in step 6 too): a threading move that ends within the
        # goal's tolerance is an arrival.  Step 6 loops on its own looks, so the test at step 5 never saw it:
        # a goal 0.5 m inside two edges of a level site (the view beyond the site unknown, so blocked left and
        # right) was threaded past, the site's edge ahead made it a dead end, and the rover searched round its
        # goal until the give-up bound (tests/test_nav_corrections.py, the corner of a 4 x 4 m level site).
        arrived = self._arrived_while_blocked(left or centre or right) or (
            self._final_approach() if left or centre or right else None)
        if arrived is not None:
            return arrived
        if centre:
            assert self.pose is not None
            back = self.alley_length
            # the alley's mouth: where threading began, the same heading (straight moves only)
            mx = self.pose.x - back * math.cos(self.pose.heading)
            my = self.pose.y - back * math.sin(self.pose.heading)
            self.dead_ends.append(_DeadEnd(mx, my, self.pose.heading))
            if back <= 0.0:
                self.alley_length = 0.0
                self._resume_after_retreat = True
                return self._go(NavState.OBSTACLE_DETECT, "dead end at the alley mouth", self._do_detect)
            if self.params.check_rear_before_retreat:
                self._awaiting = "rear"
                self._cameras = CameraEnd.REAR
                self.events.append(NavEvent(len(self.events), self.state, self.state,
                                            "dead-end alley: looking back with the rear cameras"))
                return DetectObstacles(CameraEnd.REAR)
            return self._retreat()
        if left or right:
            self.alley_length += t
            side = "left and right" if (left and right) else ("left" if left else "right")
            return self._move(self._forward(t), lambda: self._go(
                NavState.THREAD_THE_NEEDLE, f"in the alley (obstacle {side}), alley length {self.alley_length:.2f} m",
                self._do_thread_detect))
        self.alley_length = 0.0
        return self._move(self._forward(t), lambda: self._go(NavState.OBSTACLE_DETECT, "needle threaded", self._do_detect))

    def _do_retreat(self, rear: ObstacleClassification) -> Request:
        _, centre, _ = self._blocked(rear)
        if centre:
            return self._fail("dead-end alley and the way back is blocked (rear cameras)")
        return self._retreat()

    def _retreat(self) -> Request:
        back = self.alley_length

        def after() -> Request:
            self.alley_length = 0.0
            self._resume_after_retreat = True
            return self._go(NavState.OBSTACLE_DETECT, f"backed out of a dead-end alley ({back:.2f} m)", self._do_detect)

        return self._move(Straight(-back), after, cameras=CameraEnd.REAR)

    # -- recovery from a stopped motion (project addition) ----------------------------------------------
    def _away_from_stop(self) -> float:
        m = self._last_motion
        turn = 0.0
        if isinstance(m, Turn):
            turn = m.angle
        elif isinstance(m, Arc):
            turn = m.distance / m.radius
        return -math.copysign(1.0, turn) if turn != 0.0 else self.search_direction

    def _do_recover(self, backing: bool = False) -> Request:
        """After a stopped motion; ``backing``: it was one of the back-off along the way in (``_way_in``)."""
        m = self._last_motion
        if backing or (isinstance(m, Straight) and m.distance < 0):
            return self._go(NavState.OBSTACLE_DETECT, "a backward motion stopped: look again", self._do_detect)
        if self.params.check_rear_before_retreat:
            self._awaiting = "recover"
            self._cameras = CameraEnd.REAR
            return DetectObstacles(CameraEnd.REAR)
        return self._back_off()

    def _do_back_off(self, rear: ObstacleClassification) -> Request:
        _, centre, _ = self._blocked(rear)
        if centre:
            away = self._away_from_stop()
            return self._turn_then_detect(away * self.params.nominal_rotation, "stopped, rear blocked: turned away")
        return self._back_off()

    def _back_off(self) -> Request:
        away = self._away_from_stop()

        def then() -> Request:
            return self._turn_then_detect(away * self.params.nominal_rotation, "backed off and turned away from the stop")

        plan = self._way_in() if isinstance(self._last_motion, (Arc, Turn)) else []
        if plan:
            self._way_back, self._way_back_then, self._way_back_made = plan, then, 0
            return self._way_back_step()
        return self._move(Straight(-self.params.nominal_translation), then, cameras=CameraEnd.REAR)

    def _way_in(self) -> list[Motion]:
        """The back-off after a stopped arc or turn (``back_off_along_track``): the way the vehicle came.

        The RECOVER state's back-off (a project addition) is the nominal translation straight back.  After an arc
        or a turn, straight back is not the way the vehicle came: an arc that met a rock beside the vehicle (the
        cameras see only ahead) leaves the rock alongside, and straight back along the new heading swings the rear
        wheels into it; the contact model stops the back-off against the same rock (bench/unseen_missions, seeds
        40-43, stereo: 7 of the 22 arcs and turns stopped in those 60 runs; bench_nav vl2 seed 1806, oracle).
        With this option the way back is the stopped motion's made part undone, then the translations before it
        undone newest first (``HazardMemory.track``, a retrace that stops at the turn before them) up to the
        nominal translation, each checked with ``TRACK_MARGIN`` (the vehicle's outline swept that ground); short of
        the nominal translation, it goes on straight back.  Refused at its first motion, the rover backs off straight.

        Measured (bench/RESULTS-nav.md "Session 20"), on top of the hazard memory that moves with a fix: collisions
        337 -> 304 on the product batch's tuning runs (seeds 10-29) and 118 -> 115 on its report runs (seeds 0-9),
        21 -> 17 on bench_nav's fresh set 1900-1929; but successes 250 -> 248 of 275 and 124 -> 122 of 136 feasible
        plans (+1 on bench_nav).  Fewer touches for no gain in missions finished, within the noise of one batch:
        so not the default."""
        if not self.params.back_off_along_track or self.trail is None:
            return []
        trail = list(self.trail())
        stopped: list[Motion] = []
        if isinstance(self._last_motion, Turn):
            assert self.pose is not None and self._moved_from is not None
            made = float(wrap_angle(self.pose.heading - self._moved_from.heading))
            stopped = [Turn(-made)] if abs(made) > 1e-6 else []  # the stopped turn's made part, turned back
            if not (trail and isinstance(trail[-1], Turn) and abs(trail[-1].angle - made) < SAME_TURN):
                trail = []  # the track's turn holds turns made before it too: no way in beyond them
            trail = trail[:-1]
        k = len(trail)
        while k and not isinstance(trail[k - 1], Turn):
            k -= 1  # the translations since the last turn
        plan = stopped + retrace_plan(trail[k:], self.params.nominal_translation)
        left = self.params.nominal_translation - sum(abs(m.distance) for m in plan if not isinstance(m, Turn))
        if left > 1e-6:
            plan.append(Straight(-left))
        return [] if len(plan) == 1 and isinstance(plan[0], Straight) else plan

    def _way_back_step(self) -> Request:
        def made() -> Request:
            self._way_back_made += 1
            if self._way_back:
                return self._way_back_step()
            then, self._way_back_then = self._way_back_then, None
            assert then is not None
            return then()

        return self._track_move(self._way_back.pop(0), made)

    def _way_back_refused(self) -> Request:
        """A motion of the back-off along the way in refused: refused at its first, the straight back-off as before;
        later, what follows the back-off."""
        then, made = self._way_back_then, self._way_back_made
        self._way_back, self._way_back_then = [], None
        assert then is not None
        if not made:
            return self._move(Straight(-self.params.nominal_translation), then, cameras=CameraEnd.REAR)
        return then()

    # -- a motion the hazard check refused (motion_check.py) ----------------------------------------------
    def _do_refused(self, reason: str, boxed: float = 0.0) -> Request:
        """A motion the hazard check refused; ``boxed`` [rad]: the turn back toward a refused turn that this
        motion, a back-off (``no_turn_back_to_refusal``), was to be followed by (0: it was not such a back-off)."""
        m = self._last_motion
        nom = self.params.nominal_rotation
        if isinstance(m, Turn) and m.angle != 0.0:
            way = math.copysign(1.0, m.angle)
            if self._refused_turn == -way:
                # both ways refused: the vehicle stands too close to hazards to turn; back off (checked too)
                self._refused_turn = 0.0
                # CORRECTION Fig. 6 (with ``no_turn_back_to_refusal``): after backing off, the search's turn is made
                # from there; a clear view right after the back-off would move the search's nominal translation
                # straight back into the place that refused both turns
                turn = self.search_direction * nom if self.params.no_turn_back_to_refusal else None
                self._remember_turn_trap()
                return self._go(NavState.RECOVER, f"{reason}; the other way too",
                                lambda: self._back_off_straight(turn))
            # CORRECTION Fig. 6: a turn in place swings the front corners 0.53 m about the nominal axis, outside
            # the regions the cameras check (Fig. 6 assumes a turn in place is always safe).  A turn that the
            # hazard map refuses is made the other way, and the search goes on that way.
            self._refused_turn = way
            self.search_direction = -way
            self.previous_obstacle = None
            return self._go(NavState.TURN_IN_PLACE, reason, lambda: self._turn_then_detect(
                -way * nom, f"turn refused: turned nominal rotation {'left' if way < 0 else 'right'} instead"))
        if not self.params.keep_refused_turn:
            self._refused_turn = 0.0
        # CORRECTION Fig. 6 (with ``no_turn_back_to_refusal``): a refused translation did not move the vehicle, so
        # the turn refused before it still holds.  Forgotten here, the rover alternated between two headings, at
        # each the straight refused and the turn on the outer side refused, made the other way back (stereo,
        # bench/bench_nav.py vl2 seed 326: beside a rock it had touched, until 12 refusals); remembered, the second
        # refused turn is "the other way too" and the rover backs off.  A made translation still forgets it.
        if m is not None and m is self._boxed_advance:
            # the move ahead out of the box refused too (a hazard ahead as well): as before it, look again
            self._boxed_advance = None
            return self._go(NavState.OBSTACLE_DETECT, f"{reason}: look again", self._do_detect)
        if isinstance(m, Straight) and m.distance < 0:
            if boxed != 0.0 and self.params.turn_on_when_boxed:
                # CORRECTION Fig. 6 (with ``no_turn_back_to_refusal``): the view asked for a turn back toward a
                # turn the hazard map refused, and the back-off that was to come first is refused too (a hazard
                # behind).  "Look again" from the same pose gave the same view and the same requests: the rover
                # swung over one sector - the search's turns up to the refused one, the other way back to the
                # side obstacle, the refused back-off - until the give-up bound, without moving (bench/bench_nav.py,
                # vl2 seed 500, oracle: at (4.3, 7.2) m, a rock behind the left rear).  Boxed in on that side, the
                # search turns on the other way, past the side obstacle (the turn checked as always), as a
                # circular search does; the refused side stays refused, so a later call to turn back that way
                # backs off again (correction 8) rather than swinging back.
                way = math.copysign(1.0, boxed)
                self._refused_turn = way
                self.search_direction = -way
                self.previous_obstacle = None
                on = f"turned nominal rotation {'right' if way > 0 else 'left'}, away from the refused side"
                return self._go(NavState.TURN_IN_PLACE, f"{reason}: boxed in, the search turns on the other way",
                                lambda: self._turn_then_detect(-way * nom, on))
            looks = self._stance_looks
            if self.params.advance_when_boxed and looks and looks[-1][1] in ("left", "right", "clear") \
                    and abs(float(wrap_angle(looks[-1][0] - self.pose.heading))) < 1e-9:
                # CORRECTION Fig. 6: both of the search's turns and the back-off were refused (hazards beside and
                # behind), while the view from here, at this heading, shows the centre clear.  "Look again" gave the
                # same view and the same three refusals until the give-up bound, though the way ahead was open
                # (bench/unseen_missions/corner.r7, mars_nominal seed 42, stereo: a rock met beside the vehicle,
                # another behind it).  The rover drives on the nominal translation ahead, checked as every motion is;
                # refused too, it looks again as before (bench_nav vl2 seed 500, oracle: a step 5 turn there instead
                # swung the search until the turning bound).
                ahead = self._boxed_advance = self._forward(self.params.nominal_translation)
                return self._go(NavState.TURN_IN_PLACE, f"{reason}: boxed in beside and behind, the centre clear",
                                lambda: self._move(ahead, lambda: self._go(
                                    NavState.OBSTACLE_DETECT, "moved ahead, out of the box", self._do_detect)))
            return self._go(NavState.OBSTACLE_DETECT, f"{reason}: look again", self._do_detect)
        # a forward motion into a remembered hazard: as a centre obstacle (step 5), in the search's direction
        self.alley_length = 0.0
        self.previous_obstacle = None
        way = "right" if self.search_direction < 0 else "left"
        return self._go(NavState.TURN_IN_PLACE, reason, lambda: self._turn_then_detect(
            self.search_direction * nom, f"motion refused: turned nominal rotation {way}"))

    # -- boxed in: back along the way the vehicle came (``retrace_when_boxed``) --------------------------
    def _start_retrace(self, why: str, category: str = NAV_NO_PATH) -> Request | None:
        """Refused ``max_refused_moves`` times (or stopped ``max_interrupted_moves`` times) without progress: the
        retrace's first motion, or None (no retrace: give up with ``why``).

        CORRECTION Fig. 6 (the refusals' give-up bound, a project addition): among rocks the vehicle cannot cross
        that stereo reads a few cm low, the hazard map's points and the stopped motions' contact points can
        refuse every turn and translation from a stance - the search's turns both ways, the back-off, the turn
        to the goal - and the rover gave up there with "12 motions refused without progress" (issue 13: the
        commonest failure of the product's batch, 14 of its 28 feasible failures on seeds 0-9; spectro_survey.r7
        vl2 seed 11: a stance the spectrometer's positioning moves left between rocks 15-21 cm high).  The way
        the vehicle came is ground it drove over: the rover backs along it - the last motions it made (any
        command's, ``HazardMemory.track``), undone newest first up to ``retrace_distance`` of translation, each
        checked against the hazard map like any other motion - remembers the stance it left as a dead end (its
        mouth where the retrace ends, facing the stance) and searches on from there, with the turning bound's
        account started again (a search from another place).  The retrace's motions are checked with
        ``motion_check.TRACK_MARGIN``: the vehicle's own outline swept that ground.  When its first motion is refused
        too, or after ``max_retraces`` retraces without progress, the bound gives up as before.

        The same when ``max_interrupted_moves`` motions were stopped without progress by rocks (``category``
        nav.collision, which the fault keeps): the rocks stereo missed, met again and again round one stance, leave
        contact points there that the retrace backs away from (product batch, tuning seeds 10-19: dig.r7 vl2 seed 13
        and sample_return.r7 mars_nominal seed 11 arrive; nothing lost on seeds 10-29; every retrace after stops in
        those batches followed collisions).  Soil that stops the wheels (a step, the belly: nav.high_centre) is not
        retraced from: the fault says what stopped the rover."""
        if not self.params.retrace_when_boxed or self.trail is None or self._retraced >= self.params.max_retraces:
            return None
        plan = retrace_plan(self.trail(), self.params.retrace_distance)
        if not plan:
            return None
        self._retraced += 1
        self._retrace = plan
        self._boxed_at, self._boxed_why, self._retrace_made = self.pose, why, 0
        self._boxed_category = category
        self._refused_turn = 0.0
        self._boxed_turn = 0.0
        back = sum(abs(m.distance) for m in plan if not isinstance(m, Turn))
        return self._go(NavState.RETRACE, f"{why}: boxed in, back along the way in ({back:.2f} m)", self._retrace_step)

    def _retrace_step(self) -> Request:
        return self._track_move(self._retrace.pop(0), self._retrace_step)

    def _track_move(self, m: Motion, then: Callable[[], Request]) -> Move:
        """A motion back along the track: with the cameras that face it, checked with ``TRACK_MARGIN`` (the
        vehicle's outline swept that ground)."""
        back = not isinstance(m, Turn) and m.distance < 0
        return self._move(m, then, cameras=CameraEnd.REAR if back else CameraEnd.FRONT, margin=TRACK_MARGIN)

    def _retrace_moved(self, response: Moved) -> Request | None:
        """A retrace's motion answered: its next motion, the retrace's end (done, or refused after some of it was
        made), the fault (its first motion refused: boxed in indeed); None when it was stopped (recovered from as any
        stopped motion, the retrace given up)."""
        if response.refused:
            if not self._retrace_made:
                return self._fail(self._boxed_why, self._boxed_category)
            return self._end_retrace(response)
        self._retrace_made += 1
        if response.completed:
            return self._retrace_step() if self._retrace else self._end_retrace(response)
        self._retrace, self._boxed_at = [], None
        return None

    def _end_retrace(self, response: Moved) -> Request:
        """The retrace is done or its next motion was refused: remember the stance left as a dead end, search on."""
        assert self.pose is not None and self._boxed_at is not None
        box, self._boxed_at = self._boxed_at, None
        self._retrace = []
        self._stance_looks = []
        self._fresh_search = True
        self._dead_end_turn = 0.0
        self.previous_obstacle = None
        self.alley_length = 0.0
        self.refused = 0
        self.interrupted = 0
        self.turned_without_progress = 0.0  # a search from a new place (``max_retraces`` bounds the whole)
        gone = math.hypot(box.x - self.pose.x, box.y - self.pose.y)
        if gone > self.params.progress_distance:
            self.dead_ends.append(_DeadEnd(self.pose.x, self.pose.y,
                                           math.atan2(box.y - self.pose.y, box.x - self.pose.x), trap=True))
        what = f"retraced: {gone:.2f} m from where it was boxed in" + (f" ({response.reason})" if response.refused else "")
        return self._go(NavState.OBSTACLE_DETECT, what, self._do_detect)

    def _remember_turn_trap(self) -> None:
        """Both turns refused here: remember the way in as a dead end, its mouth where the back-off ends."""
        if not self.params.remember_turn_trap:
            return
        # CORRECTION Fig. 6: where both turns are refused the rover backs off and makes the search's turn, but
        # the search, turning on round the rocks beside it, comes back to the heading it backed out along, sees
        # that view clear and moves the nominal translation straight back into the place that refused both
        # turns - and the cycle repeats until 12 refusals (bench/bench_nav.py, vl2 seed 303, oracle: a pocket
        # between three rocks at the site's edge).  The way in is a dead-end alley as step 6 remembers one (its
        # mouth where the back-off ends, the same heading): a view along it from near the mouth counts as
        # blocked, and the search turns on.
        assert self.pose is not None
        t = self.params.nominal_translation
        self.dead_ends.append(_DeadEnd(self.pose.x - t * math.cos(self.pose.heading),
                                       self.pose.y - t * math.sin(self.pose.heading), self.pose.heading, trap=True))

    def _back_off_straight(self, turn: float | None = None) -> Request:
        """Back off the nominal translation; then look (``turn`` None) or turn ``turn`` [rad] first and look."""
        if turn is None:
            then = lambda: self._go(NavState.OBSTACLE_DETECT, "backed off", self._do_detect)  # noqa: E731
        else:
            then = lambda: self._turn_then_detect(turn, "backed off and made the turn")  # noqa: E731
        return self._move(Straight(-self.params.nominal_translation), then, cameras=CameraEnd.REAR)

    def _do_loop(self) -> Request:
        p = self.params
        d = self._distance()
        if d <= p.position_error_small:
            return self._go(NavState.TURN_TO_GOAL, f"position error {d:.3f} m is small", self._do_turn_to_goal)
        e = self._heading_error()
        back = lambda: self._go(NavState.OBSTACLE_DETECT, "loop move done", self._do_detect)  # noqa: E731
        if abs(e) <= p.orientation_error_small:
            return self._move(self._forward(p.nominal_translation), back)
        if abs(e) <= p.orientation_error_medium:
            return self._move(Arc(math.copysign(p.arc_radius_large, e), p.nominal_translation), back)
        if d <= p.position_error_medium:
            return self._go(NavState.TURN_TO_GOAL,
                            f"large orientation error {e:.2f} rad within medium distance {d:.2f} m: face the goal",
                            self._do_turn_to_goal)
        return self._move(Arc(math.copysign(p.arc_radius_small, e), p.nominal_translation), back)


SAME_TURN = 0.05  # [rad] the track's last turn is the stopped turn's made part when within this of the estimate's
# heading change over it (the commanded part against the gyro's; a merged search turn differs by 0.5 rad or more)


def retrace_plan(trail: Sequence[Motion], distance: float) -> list[Motion]:
    """The motions that undo the end of ``trail`` (motions as made, oldest first) up to ``distance`` [m] of
    translation: newest first, each reversed (a turn the other way, a straight or an arc driven back)."""
    plan: list[Motion] = []
    left = distance
    for m in reversed(trail):
        if left <= 1e-6:
            break
        if isinstance(m, Turn):
            plan.append(scaled(m, -1.0))
            continue
        part = min(1.0, left / abs(m.distance))
        plan.append(scaled(m, -part))
        left -= part * abs(m.distance)
    while plan and isinstance(plan[-1], Turn):
        plan.pop()  # the turn made before the first translation undone is not undone
    return plan


def _describe_view(c: ObstacleClassification, p: NavigationParameters) -> str:
    parts = []
    for name in ("left", "centre", "right"):
        r = getattr(c, name)
        parts.append(f"{name} {'blocked' if r.blocked(p.obstacle_threshold, p.unknown_threshold) else 'clear'}")
    return ", ".join(parts) + (f" ({c.reason})" if c.reason else "")


def request_text(r: Request) -> str:
    """One line for logs."""
    if isinstance(r, Move):
        return f"move: {describe(r.motion)} ({r.cameras.value} cameras)"
    if isinstance(r, DetectObstacles):
        return f"detect obstacles ({r.cameras.value} cameras)"
    if isinstance(r, Localize):
        return "localize"
    if isinstance(r, Arrived):
        return "arrived"
    return f"failed: {r.reason}"
