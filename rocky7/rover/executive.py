"""The executive (paper sections 4.1-4.2): runs the command queue on the rover, one command at a time.

Section 4.2: the ground station keeps a queue of commands and sends each one
only when the previous one has completed.  The executive does exactly that:
it takes the compiled :class:`~rocky7.commands.CommandQueue`, makes one
*behaviour* per command from the handler registry, ticks it until it ends,
applies the command's fault policy (``or abort`` / ``or skip`` /
``or retry N``) and the mission's ``budget time`` / ``budget energy``, and
goes on with the next (the built-in motion commands' handlers are in
:mod:`rocky7.rover.motion_handlers`, the science commands' in
:mod:`rocky7.rover.science_ops`).  Section 4.1's explicit state machines are objects
here (:class:`StateMachine`): **executive**, **navigation**, **vision** and
**manipulation**; every transition of every machine is an :class:`Event`
(simulated time, machine, from, to, command id and its source line) sent to
every observer (the run's event log, metrics, a progress bar).  Observers
attach with :meth:`Executive.add_observer`; they never edit the executive.

Behaviours (STYLE.md "Actions with a fixed outline", py_trees' ``behaviour.py``)
--------------------------------------------------------------------------------
Every long-running command is a :class:`Behaviour` with three hooks under one
:meth:`Behaviour.tick` that subclasses never override (a subclass that tries
gets a ``TypeError`` at class creation)::

    tick():  first tick -> start(); then update() -> Status;
             when update() returns SUCCESS or FAILURE -> finish(status)

:class:`Status` (the documented return of ``tick`` and ``update``):

- ``RUNNING``: not finished; the executive checks the budgets and ticks again;
- ``SUCCESS``: the command completed;
- ``FAILURE``: the command faulted; ``behaviour.fault`` says why (one line,
  it becomes the run's failure reason);
- ``INTERRUPTED``: set only by the executive (a budget ran out while the
  command was running); ``finish(INTERRUPTED)`` is still called.

One ``update()`` is one *control decision*: a bounded piece of work (one
motion, one stereo look, one instrument step) that advances the simulated
clock through the world's API.  An update that never advances the clock is
a defect: after ``MAX_IDLE_TICKS`` of them the command faults.

The handler protocol (for ``rocky7/rover/science_ops.py`` and any other op)
---------------------------------------------------------------------------
Command handling is a registry ``op -> handler class``.  A handler class is a
subclass of :class:`CommandBehaviour` (itself a :class:`Behaviour`)::

    from rocky7 import failures
    from rocky7.rover.executive import CommandBehaviour, Status, register_handler

    @register_handler("dig")
    class Dig(CommandBehaviour):
        def start(self) -> None:                 # optional
            self.x, self.y = self.ctx.resolve(self.params.target)
        def update(self) -> Status:              # required
            ...                                  # one bounded step, advancing the clock
            return Status.RUNNING / Status.SUCCESS / self.fail("scoop met rock at 4 cm", failures.DIG_ROCK)
        def finish(self, status: Status) -> None:  # optional: stow the arm, close files ...
            ...

- The executive constructs ``Handler(command, ctx)`` afresh for every attempt
  (a retry gets a new object); ``self.command`` is the :class:`~rocky7.commands.Command`
  (``.id``, ``.op``, ``.src``), ``self.params`` its parameters dataclass
  (e.g. :class:`~rocky7.commands.Dig`), ``self.ctx`` the :class:`HandlerContext`.
- Return ``self.fail(reason, category)`` from ``start`` or ``update`` to fault;
  ``category`` is a :mod:`rocky7.failures` code (every ``fail`` names one; a
  test scans the sources for calls without).  The policy of the command
  decides what happens next.  The executive adds its own categories: a budget
  or the run's time limit running out (``budget.time`` / ``budget.energy``), a
  handler that never advances the clock (``sim.error``).  The category of the
  fault that ended the run is ``ExecutiveResult.failure_category``; the faults
  of skipped commands are ``ExecutiveResult.skipped`` and the ``category`` of
  the ``command-fault`` and ``skip`` events.  ``start`` may also return
  ``Status.SUCCESS`` for an instantaneous command.
- ``register_handler(op, cls=None, *, replace=False)`` is usable as a
  decorator or a call; registering an op twice without ``replace=True`` is a
  ``ValueError``.  The executive imports the built-in handlers' module
  (:data:`BUILTIN_HANDLER_MODULES`: ``rocky7.rover.motion_handlers``, the
  ``goto``, ``turn``, ``localize``, ``panel`` and ``wait`` handlers) and every
  module named in :data:`HANDLER_MODULES` (``rocky7.rover.science_ops``) that
  exists before it runs, so a module registers its handlers simply by existing.
- An op with no registered handler faults with the reason
  ``"not yet supported: <op> (the science issue)"``.

What a handler may use: :class:`HandlerContext` (``self.ctx``)
------------------------------------------------------------
- ``ctx.world`` - the simulator's actuator and sensor API
  (:class:`rocky7.world.sim.World`): ``drive(motion)``, ``idle(duration, what,
  motors_on=False)`` (time passes, energy is counted), ``gyro_still(duration)``,
  ``accelerometers()``, ``sun_sensor()``, ``lander_fix()``, ``beacon()``,
  ``stereo_capture(end)``, ``instruments`` (the science actuators: joint angles,
  dig depth, release in; what the rover could measure or see out, the true pose used
  inside), ``time``, ``local_solar_time``.  Its ground truth (``terrain``, ``truth()``,
  ``science``) is the judge's (``rocky7/harness/judge.py``): no handler reads it.
- ``ctx.estimate`` - the onboard :class:`~rocky7.rover.estimation.StateEstimator`
  (``.pose``, ``.pitch``, ``.roll``, ``.sigma_xy``): where the rover thinks it is.
- ``ctx.move(motion, cameras="front")`` - drive one motion and dead-reckon it:
  returns a :class:`MoveOutcome` (estimated pose after, completed, reason, fault);
  use it to bring a target into the arm's reach.
- ``ctx.perceive(end)`` - one obstacle classification from the run's perception
  (stereo pipeline, or ORACLE ground truth when the run says so).
- ``ctx.resolve(target)`` - site (x, y) [m] of a ``PointTarget``, or of the rock a
  ``RockTarget`` designates (``None`` when no rock is there); ``ctx.designation(target)``
  - the operators' :class:`~rocky7.world.readings.Designation` (or ``None``);
  ``ctx.designate(target)`` - a rock's designated (x, y, diameter) [m] or ``None``.
- ``ctx.localize()`` - a global fix (``None``, or why there is none);
  ``ctx.sensor_fault`` - the onboard fault the last ``perceive`` found, or ``None``.
- ``ctx.emit(machine, event, detail="", **data)`` - record an event (an
  instrument reading, a product written); ``ctx.navigation``, ``ctx.vision``,
  ``ctx.manipulation`` - the explicit state machines (``.go(state, reason)``).
- ``ctx.rng`` - the run's one ``numpy.random.Generator`` (the world's: every
  random draw of a run comes from it, in order, so a seed reproduces a run).
- ``ctx.now`` - the simulated clock [s since the mission started].
- ``ctx.metrics`` - :class:`RunMetrics`: counters the run summary reports
  (``spectrometer_readings``, ``digs_ok``, ``digs_failed``, ``extra``; the
  judge fills those of ground truth: ``spectrometer_matched``, ``burial_ok``,
  ``seismometer_cover_m``, path efficiency).
- ``ctx.memory`` - a dict kept for the run: a handler module's onboard state
  (the science ops keep their calibration and scoop belief there).
- ``ctx.settings`` (the mission's :class:`~rocky7.commands.Settings`),
  ``ctx.run_dir`` (a ``Path`` to write products into, or ``None``),
  ``ctx.products`` (append the paths you write), ``ctx.pictures`` (``ctx.pictures.draw(fn, *args)``
  draws a product's figure, maybe in a background process: the arguments must be picklable),
  ``ctx.nav_params``.

The harness attaches its judge with :meth:`Executive.add_annotator` (ground truth added to an event
before it is stored and published) and :meth:`Executive.add_recorder` (the true pose beside the
estimate after each decision, ``trajectory.csv``).  This module imports no matplotlib and reads no
ground truth.
"""

from __future__ import annotations

import importlib
import importlib.util
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from rocky7.commands import Command, CommandQueue, PointTarget, RockTarget, Settings, Target
from rocky7 import failures as F
from rocky7.rover import navigation as nav
from rocky7.rover.estimation import StateEstimator
from rocky7.rover.motion_check import HazardMemory
from rocky7.world.readings import ObstacleClassification
from rocky7.hardware.vehicle import Motion, Pose, Vehicle, describe, scaled

BUILTIN_HANDLER_MODULES: tuple[str, ...] = ("rocky7.rover.motion_handlers",)  # goto, turn, localize, panel, wait
HANDLER_MODULES: tuple[str, ...] = ("rocky7.rover.science_ops",)

# --- timing and detection settings (project choices; the paper gives none of them) -------------------
GYRO_CALIBRATION_TIME = 5.0  # [s] standing still at the start to estimate the gyro bias
LOCALIZE_TIME = 10.0  # [s] the lander finds the cylinder, ranges it and radios the fix (section 4.3 step 1)
STEREO_FRAME_TIME = 2.0  # [s] one stereo look on the 1997 CPU: capture, rectify, correlate, classify
GYRO_CHECK_TIME = 1.0  # [s] of gyro samples read while standing still for a stereo look
GYRO_BIAS_JUMP_LIMIT = math.radians(0.25)  # [rad/s] standing-still rate beyond the calibrated bias = a fault
# (5x the 0.05 deg/s turn-on bias sigma; the 30-min bias random walk is 0.085 deg/s)
BLIND_FRAMES = 3  # consecutive unusable (black or saturated) images from one pair = a blind camera fault
MAX_IDLE_TICKS = 1000  # updates in a row that do not advance the clock before the command faults
MAX_MISSION_TIME = 24 * 3600.0  # [s] without a time budget, a mission that runs longer is aborted


class Status(str, Enum):
    """What :meth:`Behaviour.tick` returns (see the module docstring)."""

    RUNNING = "running"
    SUCCESS = "success"
    FAILURE = "failure"
    INTERRUPTED = "interrupted"


TERMINAL = (Status.SUCCESS, Status.FAILURE, Status.INTERRUPTED)


# --- events and state machines ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Event:
    """One transition (or a notable happening) of one state machine."""

    time: float  # [s] simulated, since the mission started
    machine: str  # "executive" | "navigation" | "vision" | "manipulation" | "world" | a handler's own
    event: str  # short name: "transition", "collision", "fault", ...
    source: str | None = None  # state before (transitions)
    target: str | None = None  # state after (transitions)
    command: int | None = None  # id of the command running
    op: str | None = None
    src: str | None = None  # "FILE:LINE:COL" of the command's statement
    detail: str = ""
    data: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, deterministic (time rounded to the microsecond, no wall clock)."""
        d: dict[str, Any] = {"t": round(float(self.time), 6), "machine": self.machine, "event": self.event}
        if self.source is not None or self.target is not None:
            d["from"] = self.source
            d["to"] = self.target
        d["command"] = self.command
        d["op"] = self.op
        d["src"] = self.src
        d["detail"] = self.detail
        if self.data:
            d["data"] = {k: _jsonable(v) for k, v in self.data.items()}
        return d


def _jsonable(v: Any) -> Any:
    if isinstance(v, (bool, int, str)) or v is None:
        return v
    if isinstance(v, (float, np.floating)):
        return round(float(v), 6) if math.isfinite(float(v)) else None
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_jsonable(x) for x in list(v)]
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    return str(v)


class IllegalTransition(RuntimeError):
    """A state machine was asked for a transition its table does not have (a defect)."""


class StateMachine:
    """An explicit finite state machine: states, an allowed-transition table, and events.

    ``transitions`` maps a state to the states it may go to; ``None`` allows any other state.
    ``go(target, reason)`` changes state and emits one ``transition`` event.
    """

    def __init__(self, name: str, states: Iterable[str], initial: str,
                 transitions: dict[str, tuple[str, ...]] | None, emit: Callable[..., None]) -> None:
        self.name = name
        self.states = tuple(states)
        if initial not in self.states:
            raise ValueError(f"{name}: initial state {initial!r} is not one of {self.states}")
        self.state = initial
        self.transitions = transitions
        self._emit = emit
        self.history: list[tuple[str, str, str]] = []

    def can_go(self, target: str) -> bool:
        if target not in self.states:
            return False
        if self.transitions is None:
            return True
        return target in self.transitions.get(self.state, ())

    def go(self, target: str, reason: str = "") -> None:
        if not self.can_go(target):
            raise IllegalTransition(f"{self.name}: no transition {self.state!r} -> {target!r}")
        src = self.state
        self.state = target
        self.history.append((src, target, reason))
        self._emit(self.name, "transition", reason, source=src, target=target)


EXECUTIVE_STATES = ("idle", "initializing", "running", "completed", "aborted")
EXECUTIVE_TRANSITIONS = {
    "idle": ("initializing",), "initializing": ("running", "aborted"),
    "running": ("running", "completed", "aborted"),
}
# Navigation: the states of the Rocky 3 navigator (Fig. 6) plus "idle" between goto commands.
NAVIGATION_STATES = tuple(s.value for s in nav.NavState) + ("turning", "localizing")
VISION_STATES = ("idle", "capturing", "processing", "blind")
VISION_TRANSITIONS = {
    "idle": ("capturing",), "capturing": ("processing", "idle"), "processing": ("idle", "blind"),
    "blind": ("capturing", "idle"),
}
# Manipulation (section 4.5): a permissive table - the science handlers choose the sequence of their
# operations (dig, dump, grasp, place, spectrometer, calibration); every transition is still an event.
MANIPULATION_STATES = ("stowed", "moving", "digging", "holding", "grasping", "placing", "dumping",
                       "calibrating", "measuring", "imaging", "fault")


# --- metrics ----------------------------------------------------------------------------------------------

@dataclass
class RunMetrics:
    """Counters that handlers update and the run summary reports."""

    stereo_frames: int = 0
    spectrometer_readings: int = 0
    spectrometer_matched: int = 0
    digs_ok: int = 0
    digs_failed: int = 0
    burial_ok: bool | None = None
    seismometer_cover_m: float | None = None
    goal_line_m: float = 0.0  # [m] straight lines between successive goals as reached (path efficiency; the judge's)
    goto_driven_m: float = 0.0  # [m] driven by the true vehicle during goto commands (the judge's)
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class MoveOutcome:
    pose: Pose  # estimated pose after the motion
    completed: bool
    reason: str | None = None  # why the world stopped it (collision, step, high-centring), or why it was refused
    fault: str | None = None  # an onboard fault found while moving (a stalled wheel)
    refused: bool = False  # not made at all: it would sweep the vehicle into a known hazard (motion_check.py)


# --- behaviours -------------------------------------------------------------------------------------------

class Behaviour:
    """start / update / finish under one :meth:`tick` that is never overridden (module docstring)."""

    def __init_subclass__(cls, **kw: Any) -> None:
        super().__init_subclass__(**kw)
        if "tick" in cls.__dict__:
            raise TypeError(f"{cls.__name__} overrides Behaviour.tick(); implement start/update/finish instead")

    def __init__(self) -> None:
        self.status: Status | None = None
        self.fault: str | None = None
        self.category: str | None = None  # rocky7.failures code of the fault
        self._started = False

    def tick(self) -> Status:
        if self.status in TERMINAL:
            return self.status  # type: ignore[return-value]
        if not self._started:
            self._started = True
            s = self.start()
            if s in (Status.SUCCESS, Status.FAILURE):
                return self._end(s)
        s = self.update()
        if not isinstance(s, Status):
            raise TypeError(f"{type(self).__name__}.update() returned {s!r}, not a Status")
        if s in (Status.SUCCESS, Status.FAILURE):
            return self._end(s)
        if s is Status.INTERRUPTED:
            raise ValueError("only the executive interrupts a behaviour")
        self.status = Status.RUNNING
        return s

    def interrupt(self, reason: str) -> None:
        """Stop a running behaviour from outside (the executive, when a budget runs out)."""
        if self.status in TERMINAL:
            return
        self.fault = reason
        self._end(Status.INTERRUPTED)

    def _end(self, s: Status) -> Status:
        if s is Status.FAILURE and not self.fault:
            self.fault = "failed"
        self.status = s
        self.finish(s)
        return s

    def fail(self, reason: str, category: str | None = None) -> Status:
        """Fault with ``reason`` (one line, in the planner's terms) and its :mod:`rocky7.failures` category."""
        from rocky7.failures import check_category

        self.fault = reason
        self.category = None if category is None else check_category(category)
        return Status.FAILURE

    # hooks
    def start(self) -> Status | None:
        return None

    def update(self) -> Status:
        raise NotImplementedError

    def finish(self, status: Status) -> None:
        return None


class CommandBehaviour(Behaviour):
    """Base of every command handler: ``Handler(command, ctx)``; see the module docstring."""

    def __init__(self, command: Command, ctx: "HandlerContext") -> None:
        super().__init__()
        self.command = command
        self.params = command.params
        self.ctx = ctx


_REGISTRY: dict[str, type[CommandBehaviour]] = {}


def register_handler(op: str, cls: type[CommandBehaviour] | None = None, *, replace: bool = False):
    """Register ``cls`` as the handler of ``op`` (usable as ``@register_handler("dig")``)."""

    def do(c: type[CommandBehaviour]) -> type[CommandBehaviour]:
        if not (isinstance(c, type) and issubclass(c, CommandBehaviour)):
            raise TypeError(f"a handler for {op!r} must be a CommandBehaviour subclass, got {c!r}")
        if op in _REGISTRY and _REGISTRY[op] is not c and not replace:
            raise ValueError(f"a handler for {op!r} is already registered ({_REGISTRY[op].__name__})")
        _REGISTRY[op] = c
        return c

    return do(cls) if cls is not None else do


def unregister_handler(op: str) -> None:
    _REGISTRY.pop(op, None)


def registered_handlers() -> dict[str, type[CommandBehaviour]]:
    """A copy of the registry (after importing :data:`HANDLER_MODULES`)."""
    load_handler_modules()
    return dict(_REGISTRY)


def load_handler_modules() -> None:
    """Import the built-in handler modules and those of :data:`HANDLER_MODULES` that exist (a module registers
    its handlers on import)."""
    for name in BUILTIN_HANDLER_MODULES:
        importlib.import_module(name)
    for name in HANDLER_MODULES:
        if importlib.util.find_spec(name) is not None:
            importlib.import_module(name)


def not_supported_reason(op: str) -> str:
    return f"not yet supported: {op} (the science issue)"


class NotSupported(CommandBehaviour):
    """An op no module has registered a handler for: faults at once, clearly."""

    def start(self) -> Status:
        return self.fail(not_supported_reason(self.command.op), F.SIM_ERROR)

    def update(self) -> Status:  # pragma: no cover - start() always ends it
        return self.fail(not_supported_reason(self.command.op), F.SIM_ERROR)


# --- the context handed to handlers ------------------------------------------------------------------------

class HandlerContext:
    """What a command handler may use (module docstring, "What a handler may use")."""

    def __init__(self, executive: "Executive") -> None:
        self._x = executive
        self.world = executive.world
        self.estimate: StateEstimator = executive.estimator
        self.rng: np.random.Generator = executive.world.rng
        self.settings: Settings = executive.queue.settings
        self.metrics: RunMetrics = executive.metrics
        self.navigation: StateMachine = executive.navigation
        self.vision: StateMachine = executive.vision
        self.manipulation: StateMachine = executive.manipulation
        self.run_dir: Path | None = executive.run_dir
        self.products: list[Path] = executive.products
        self.pictures = executive.pictures  # .draw(fn, *args, **kw): a product's figure (rocky7.draw.pictures)
        self.nav_params: nav.NavigationParameters = executive.nav_params
        self.memory: dict[str, Any] = {}  # per-run state of handler modules (the science ops' onboard state)
        self.vehicle: Vehicle = executive.vehicle
        self.perception: str = executive.perception
        self.localization: str = executive.localization

    @property
    def now(self) -> float:
        return float(self.world.time)

    def emit(self, machine: str, event: str, detail: str = "", **data: Any) -> None:
        self._x.emit(machine, event, detail, **data)

    def move(self, motion: Motion, cameras: str = "front", margin: float | None = None) -> MoveOutcome:
        return self._x.move(motion, cameras, margin)

    def check(self, motions: Sequence[Motion]) -> str | None:
        """Would this sequence of motions, planned from the current estimate, sweep the vehicle into a hazard
        of the latest hazard map?  None when not, else the refusal of the first motion that would (nothing is
        moved and nothing looked at: a plan's pre-check; :meth:`move` checks each motion again when it is made)."""
        pose = self._x.estimator.pose
        for m in motions:
            refusal = self._x.hazards.check(pose, m)
            if refusal is not None:
                return refusal.text(describe(m))
            pose = self.vehicle.apply(pose, m)
        return None

    def perceive(self, end: str = "front", depth: float | None = None) -> ObstacleClassification:
        return self._x.perceive(end, depth)

    @property
    def hazard_memory(self) -> HazardMemory:
        """The rover's hazard map (the latest looks and the contact points of stopped motions), read to plan
        motions that :meth:`move` then checks against it (the goto's final approach)."""
        return self._x.hazards

    def nearest_hazard(self, x: float, y: float) -> tuple[float, float, float] | None:
        """The hazard map's point nearest (x, y): its (x, y) and distance [m]; None when the map is empty."""
        return self._x.hazards.nearest(x, y)

    def resolve(self, target: Target) -> tuple[float, float] | None:
        return self._x.resolve(target)

    def designation(self, target: Target) -> Any:
        """The operators' designation of a target (:class:`~rocky7.world.readings.Designation`), or ``None``."""
        return self.world.designation(target)

    def designate(self, target: RockTarget) -> tuple[float, float, float] | None:
        """The operators' designation of a rock target: site (x, y) [m] and diameter [m], or ``None``."""
        return self.world.designate_rock(target)

    @property
    def sensor_fault(self) -> str | None:
        """An onboard fault the last :meth:`perceive` found (a gyro bias jump, blind cameras), else ``None``."""
        return self._x.fault

    def localize(self) -> str | None:
        """Take a global fix (lander or beacon, as the run says); returns None or why there is none."""
        return self._x.localize()


# --- the executive ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SkippedCommand:
    """A command that faulted under ``or skip``: the mission went on without it."""

    command: int
    op: str
    src: str  # "FILE:LINE:COL"
    category: str | None  # rocky7.failures code of its fault
    reason: str

    def to_dict(self) -> dict[str, Any]:
        return {"command": self.command, "op": self.op, "src": self.src, "category": self.category,
                "reason": self.reason}


@dataclass
class ExecutiveResult:
    status: str  # "success" | "failed"
    failure_reason: str | None
    failed_command: Command | None
    commands_done: int
    commands_skipped: int
    commands_total: int
    failure_category: str | None = None  # rocky7.failures code of the fault that ended the run
    skipped: list[SkippedCommand] = field(default_factory=list)


class Executive:
    """Runs a command queue on a world (see the module docstring)."""

    def __init__(self, queue: CommandQueue, world: Any, *, perception: str = "stereo",
                 localization: str = "lander", nav_params: nav.NavigationParameters | None = None,
                 run_dir: Path | None = None, pipelines: dict[str, Any] | None = None,
                 pictures: Any = None) -> None:
        if perception not in ("stereo", "oracle"):
            raise ValueError(f"perception must be 'stereo' or 'oracle', not {perception!r}")
        if localization not in ("lander", "beacon"):
            raise ValueError(f"localization must be 'lander' or 'beacon', not {localization!r}")
        self.queue = queue
        self.world = world
        self.perception = perception
        self.localization = localization
        self.nav_params = nav_params or nav.NavigationParameters()
        self.run_dir = run_dir
        self.products: list[Path] = []
        if pictures is None:
            from rocky7.draw.pictures import InlinePictures

            pictures = InlinePictures()
        self.pictures = pictures  # where the products' figures are drawn (rocky7.draw.pictures)
        self.vehicle: Vehicle = world.vehicle
        self.metrics = RunMetrics()
        self.observers: list[Callable[[Event], None]] = []
        self.events: list[Event] = []
        self.annotators: list[Callable[..., tuple[str, dict[str, Any]]]] = []
        self.recorders: list[Callable[..., None]] = []
        self.current: Command | None = None
        self.fault: str | None = None  # an onboard fault found by a sensor check during the current command
        self._blind = {"front": 0, "rear": 0}
        self._pipelines = pipelines
        self.hazards = HazardMemory(self.vehicle)  # the latest looks' hazards: every motion is checked against them
        s = queue.settings
        self.estimator = StateEstimator(Pose(s.start[0], s.start[1], s.start_heading), vehicle=self.vehicle,
                                        sun=world.sun)
        self.executive = StateMachine("executive", EXECUTIVE_STATES, "idle", EXECUTIVE_TRANSITIONS, self._emit_sm)
        self.navigation = StateMachine("navigation", NAVIGATION_STATES, "idle", None, self._emit_sm)
        self.vision = StateMachine("vision", VISION_STATES, "idle", VISION_TRANSITIONS, self._emit_sm)
        self.manipulation = StateMachine("manipulation", MANIPULATION_STATES, "stowed", None, self._emit_sm)
        load_handler_modules()
        self.ctx = HandlerContext(self)

    # -- events ------------------------------------------------------------------------------------------
    def add_observer(self, fn: Callable[[Event], None]) -> None:
        self.observers.append(fn)

    def add_annotator(self, fn: Callable[..., tuple[str, dict[str, Any]]]) -> None:
        """``fn(machine, event, command, detail, data) -> (detail, data)`` runs before an event is stored and
        published: the harness's judge adds what really happened (``rocky7/harness/judge.py``).  The onboard
        code never reads what it adds."""
        self.annotators.append(fn)

    def add_recorder(self, fn: Callable[..., None]) -> None:
        """``fn(time, command_id, est_x, est_y, est_heading, est_tilt)`` after every control decision (the
        judge puts the true pose beside the estimate: ``trajectory.csv``)."""
        self.recorders.append(fn)

    def _emit_sm(self, machine: str, event: str, detail: str = "", *, source: str | None = None,
                 target: str | None = None) -> None:
        self._publish(machine, event, detail, source, target, {})

    def emit(self, machine: str, event: str, detail: str = "", **data: Any) -> None:
        self._publish(machine, event, detail, None, None, data)

    def _publish(self, machine: str, event: str, detail: str, source: str | None, target: str | None,
                 data: dict[str, Any]) -> None:
        c = self.current
        for fn in self.annotators:
            detail, data = fn(machine, event, c, detail, data)
        ev = Event(float(self.world.time), machine, event, source, target, c.id if c else None,
                   c.op if c else None, str(c.src) if c else None, detail, data)
        self.events.append(ev)
        for fn in self.observers:
            fn(ev)

    # -- the rover's onboard services -----------------------------------------------------------------------
    def pipeline(self, end: str) -> Any:
        if self._pipelines is None:
            self._pipelines = {}
        if end not in self._pipelines:
            from rocky7.rover.vision.pipeline import StereoPipeline

            self._pipelines[end] = StereoPipeline(end)  # type: ignore[arg-type]
        return self._pipelines[end]

    def _record(self) -> None:
        e = self.estimator
        for fn in self.recorders:
            fn(float(self.world.time), self.current.id if self.current else None, e.pose.x, e.pose.y, e.pose.heading,
               _tilt(e.pitch, e.roll))

    def _level_attitude(self) -> None:
        self.estimator.update_tilt(self.world.accelerometers())

    def _sun_heading(self) -> None:
        s = self.world.sun_sensor()
        if isinstance(s, np.ndarray):
            self.estimator.update_sun(s, self.world.local_solar_time, self.world.time)

    def move(self, motion: Motion, cameras: str = "front", margin: float | None = None) -> MoveOutcome:
        """Make one motion, after checking it against the latest hazard map (``rocky7/rover/motion_check.py``):
        a motion that would sweep the vehicle into a known hazard is not made and comes back not completed,
        ``refused``, with the reason naming the hazard.  Every motion of every command comes here.  A motion
        into ground no recent look has seen is preceded by a look with the cameras facing it
        (``HazardMemory.look_first``).  ``margin`` [m]: the check's margin (None: ``motion_check.MARGIN``; the
        goto's final approach, right after a look, uses ``final_approach.NEAR_MARGIN`` when nothing else fits)."""
        end = self.hazards.look_first(self.estimator.pose, motion)
        if end is not None:
            self.emit("navigation", "look-first", f"{end} cameras: the {describe(motion)} enters ground not seen yet")
            self.perceive(end)
            if self.fault:
                return MoveOutcome(self.estimator.pose, False, self.fault, self.fault)
        refusal = self.hazards.check(self.estimator.pose, motion, margin)
        if refusal is not None:
            why = refusal.text(describe(motion))
            self.emit("navigation", "refused", why, x=refusal.x, y=refusal.y)
            return MoveOutcome(self.estimator.pose, False, why, None, refused=True)
        start = self.estimator.pose
        r = self.world.drive(motion)
        # the motor controllers know when they stopped: the wheels were commanded only that part of the motion
        full = self.vehicle.duration(motion)
        done = motion if r.completed or full <= 0 else scaled(motion, min(1.0, r.duration / full))
        self.hazards.add_drive(start, done)  # the ground the vehicle covered holds no obstacle (motion_check)
        fault = self.estimator.propagate(done, r.counts, r.gyro_rates, self.world.time)
        self._level_attitude()
        self._sun_heading()
        for ev in r.events:
            self.emit("world", ev.kind, ev.detail, x=ev.x, y=ev.y)
        if not r.completed:  # the wheels stopped short: remember where the vehicle met something (motion_check)
            self.hazards.add_stop(self.estimator.pose, motion, r.stalled)
        self._record()
        if fault:
            self.emit("navigation", "fault", fault)
        return MoveOutcome(self.estimator.pose, r.completed, r.reason, fault)

    def perceive(self, end: str = "front", depth: float | None = None) -> ObstacleClassification:
        """One look of the ``end`` pair: the vision machine idle -> capturing -> processing -> idle; the gyro
        is read while standing still (a bias jump is a fault, else the still rates' mean is the bias from now on:
        ``StateEstimator.track_gyro_bias``); ``BLIND_FRAMES`` unusable views in a row from
        one pair are a fault (the machine goes to ``blind``).  ``depth`` [m]: the regions are judged only
        this far beyond the vehicle's end (None: Fig. 6's 50 cm; the hazard map is the whole look's)."""
        self.fault = None
        v = self.vision
        if v.state == "blind":
            v.go("idle", "retry after blind")
        v.go("capturing", f"{end} cameras")
        rates = self.world.gyro_still(GYRO_CHECK_TIME)
        drift = float(np.mean(rates)) - self.estimator.gyro_bias if len(rates) else 0.0
        if abs(drift) > GYRO_BIAS_JUMP_LIMIT:
            self.fault = (f"gyro bias jump: {math.degrees(drift):+.2f} deg/s standing still beyond the calibrated "
                          f"bias (limit {math.degrees(GYRO_BIAS_JUMP_LIMIT):.2f} deg/s)")
            v.go("idle", "aborted: gyro fault")
            self.emit("navigation", "fault", self.fault)
            return ObstacleClassification.all_unknown(self.fault)
        self.estimator.track_gyro_bias(rates)  # standing still, no jump: the bias as it is now (estimation.py)
        if self.perception == "oracle":
            v.go("processing", "ORACLE ground-truth hazards")
            c = self.world.oracle_classification(end, depth)
            self.hazards.add_look(self.estimator.pose, end, c.hazards)
            self.world.idle(max(STEREO_FRAME_TIME - GYRO_CHECK_TIME, 0.0), "oracle perception")
        else:
            cap = self.world.stereo_capture(end)
            v.go("processing", "stereo pipeline")
            self.metrics.stereo_frames += 1
            if cap is None:
                c = ObstacleClassification.all_unknown("the cameras are outside the site")
            else:
                from rocky7.hardware.vehicle import body_to_site

                level = body_to_site(0.0, self.estimator.pitch, self.estimator.roll)
                res = self.pipeline(end).process(cap.left, cap.right, level_from_rover=level, depth=depth)
                c = res.classification
                if res.hazards is not None and res.elevation is not None:
                    g = res.elevation.grid
                    from rocky7.world.readings import LocalHazards

                    self.hazards.add_look(self.estimator.pose, end, LocalHazards(
                        g.x_min, g.y_half, g.cell, res.hazards.hazard, res.hazards.known))
            self.world.idle(max(STEREO_FRAME_TIME - GYRO_CHECK_TIME, 0.0), "stereo")
        bad = c.reason is not None and any(w in c.reason for w in ("black", "saturated", "not a"))
        self._blind[end] = self._blind[end] + 1 if bad else 0
        summary = ", ".join(f"{n} {r.obstacle:.2f}/{r.unknown:.2f}" for n, r in
                            (("left", c.left), ("centre", c.centre), ("right", c.right)))
        self.emit("vision", "classification", summary + (f" ({c.reason})" if c.reason else ""), end=end)
        if self._blind[end] >= BLIND_FRAMES:
            v.go("blind", c.reason or "unusable images")
            self.fault = f"{end} cameras blind: {c.reason} ({self._blind[end]} frames in a row)"
            self.emit("vision", "fault", self.fault)
        else:
            v.go("idle", "classified")
        self._record()
        return c

    def localize(self) -> str | None:
        """Lander fix (or beacon range and bearing with the sun heading); None on success, else why not.  The
        hazard memory moves with the estimate's jump (``HazardMemory.reframe``)."""
        before = self.estimator.pose
        self._level_attitude()
        self._sun_heading()
        if self.localization == "lander":
            f = self.world.lander_fix()
            self.world.idle(LOCALIZE_TIME, "localize")
            if not hasattr(f, "x"):
                self.emit("navigation", "fix", f"no lander fix: {f.reason}")
                self._record()
                return f.reason
            self.estimator.update_fix(f, self.world.time)
            self.emit("navigation", "fix", "lander fix", x=f.x, y=f.y, sigma=f.sigma)
        else:
            r = self.world.beacon()
            self.world.idle(LOCALIZE_TIME, "localize")
            if not hasattr(r, "range"):
                self.emit("navigation", "fix", f"no beacon fix: {r.reason}")
                self._record()
                return r.reason
            rs, bs = self.world.beacon_device.sigma(r.range)
            f = self.estimator.update_beacon(r, self.world.beacon_device.position, rs, bs, self.world.time)
            self.emit("navigation", "fix", "beacon fix", x=f.x, y=f.y, sigma=f.sigma)
        self.hazards.reframe(before, self.estimator.pose)
        self._record()
        return None

    def resolve(self, target: Target) -> tuple[float, float] | None:
        if isinstance(target, PointTarget):
            return (float(target.x), float(target.y))
        r = self.world.designate_rock(target)
        return None if r is None else (r[0], r[1])

    # -- running -------------------------------------------------------------------------------------------------
    def _handler(self, cmd: Command) -> CommandBehaviour:
        cls = _REGISTRY.get(cmd.op, NotSupported)
        return cls(cmd, self.ctx)

    def _budget_exceeded(self) -> tuple[str, str] | None:
        """(why, category) when a budget or a run limit has run out, else None."""
        s = self.queue.settings
        t = float(self.world.time)
        if s.budget_time is not None and t > s.budget_time:
            return f"time budget exceeded: {t:.0f} s > {s.budget_time:.0f} s", F.BUDGET_TIME
        e = self.world.energy_used_Wh
        if s.budget_energy is not None and e > s.budget_energy:
            return f"energy budget exceeded: {e:.2f} Wh > {s.budget_energy:.2f} Wh", F.BUDGET_ENERGY
        if s.budget_time is None and t > MAX_MISSION_TIME:
            return (f"mission ran {t:.0f} s, beyond the {MAX_MISSION_TIME:.0f} s limit of a run without a time "
                    f"budget", F.BUDGET_TIME)
        if self.world.power.exhausted():
            return "battery exhausted", F.BUDGET_ENERGY
        return None

    def _run_one(self, cmd: Command, progress: Callable[[], None] | None) -> tuple[Status, str | None, str | None]:
        """Tick one attempt of ``cmd`` to its end: (status, fault, category)."""
        beh = self._handler(cmd)
        idle = 0
        while True:
            t0 = self.world.time
            s = beh.tick()
            if progress is not None:
                progress()
            if s in TERMINAL:
                return s, beh.fault, beh.category if s is not Status.SUCCESS else None
            over = self._budget_exceeded()
            if over is not None:
                beh.interrupt(over[0])
                return Status.INTERRUPTED, over[0], over[1]
            idle = idle + 1 if self.world.time <= t0 else 0
            if idle >= MAX_IDLE_TICKS:  # a handler that never advances the clock is a defect
                reason = f"{cmd.op} made no progress in {MAX_IDLE_TICKS} decisions"
                beh.interrupt(reason)
                return Status.FAILURE, reason, F.SIM_ERROR

    def initialize(self) -> None:
        """Before the first command: gyro bias from a still period, encoder reference, tilt and sun heading."""
        self.executive.go("initializing", "calibrating the gyro and levelling")
        self.estimator.calibrate_gyro(self.world.gyro_still(GYRO_CALIBRATION_TIME))
        self.estimator.set_encoder_reference(self.world.encoder_counts(), self.world.metres_per_tick)
        self._level_attitude()
        self._sun_heading()
        self._record()

    def run(self, progress: Callable[[], None] | None = None) -> ExecutiveResult:
        cmds = self.queue.commands
        done = 0
        skipped: list[SkippedCommand] = []
        self.initialize()
        self.executive.go("running", f"{len(cmds)} commands")
        for cmd in cmds:
            self.current = cmd
            attempts = 0
            while True:
                over = self._budget_exceeded()
                if over is not None:
                    return self._abort(cmd, over[0], over[1], done, skipped)
                self.world.label = f"{cmd.id}:{cmd.op}"
                self.emit("executive", "command-start", f"{cmd.op} (attempt {attempts + 1})")
                status, reason, category = self._run_one(cmd, progress)
                if status is Status.SUCCESS:
                    self.emit("executive", "command-done", cmd.op)
                    done += 1
                    break
                if status is Status.INTERRUPTED:
                    return self._abort(cmd, reason or "interrupted", category, done, skipped)
                self.emit("executive", "command-fault", reason or "failed", policy=cmd.on_fault.action,
                          category=category)
                pol = cmd.on_fault
                if pol.action == "retry" and attempts < pol.retries:
                    attempts += 1
                    self.emit("executive", "retry", f"retry {attempts} of {pol.retries}")
                    continue
                if pol.action == "skip":
                    self.emit("executive", "skip", f"skipped: {reason}", category=category)
                    skipped.append(SkippedCommand(cmd.id, cmd.op, str(cmd.src), category, reason or "failed"))
                    break
                if pol.action == "retry":
                    reason = f"{reason} (after {pol.retries} retries)"
                return self._abort(cmd, reason or "failed", category, done, skipped)
            self.executive.go("running", f"command {cmd.id} ended")
        self.current = None
        self.executive.go("completed", f"{done} done, {len(skipped)} skipped")
        return ExecutiveResult("success", None, None, done, len(skipped), len(cmds), None, skipped)

    def _abort(self, cmd: Command, reason: str, category: str | None, done: int,
               skipped: list[SkippedCommand]) -> ExecutiveResult:
        self.executive.go("aborted", reason)
        self.current = None
        return ExecutiveResult("failed", reason, cmd, done, len(skipped), len(self.queue.commands), category,
                               list(skipped))


def _tilt(pitch: float, roll: float) -> float:
    """[rad] angle of the body's z axis from the vertical."""
    return math.acos(max(-1.0, min(1.0, math.cos(pitch) * math.cos(roll))))
