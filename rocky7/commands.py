"""The command queue: what the compiler produces and the rover's executive runs.

Paper section 4.2: the ground station keeps a queue of commands and sends
them one at a time, each only when the previous one completed.  Every
command carries its parameters in SI units (m, rad, s; energy in Wh), its
fault policy and the source span of the statement that made it, so every
event of a run traces back to a line of the mission.

JSON is the interchange format: :meth:`CommandQueue.to_json` writes it with
a stable key order and float format (a golden file can pin it) and
:meth:`CommandQueue.from_json` reads it back; the round trip is lossless.
This module is pure Python (no numpy) so ``rocky7 check`` stays fast.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, Union

SCHEMA = "rocky7.queue/1"


class QueueFormatError(ValueError):
    """A queue JSON document that is not one this version can read."""


def fmt_float(v: float) -> float:
    """The one float format of the queue: Python's shortest round-trip repr (so JSON is lossless),
    -0.0 written as 0.0.  The compiler converts units by exact division (60 cm -> 0.6), so values
    read as written."""
    v = float(v)
    if not math.isfinite(v):
        raise QueueFormatError(f"non-finite number {v!r} in a command queue")
    return 0.0 if v == 0 else v


@dataclass(frozen=True)
class SourceSpan:
    file: str
    line: int
    column: int

    def to_dict(self) -> dict:
        return {"file": self.file, "line": self.line, "column": self.column}

    @classmethod
    def from_dict(cls, d: dict) -> "SourceSpan":
        return cls(str(d["file"]), int(d["line"]), int(d["column"]))

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


@dataclass(frozen=True)
class PointTarget:
    """A fixed point on the ground (site frame, metres)."""

    x: float
    y: float
    name: str | None = None
    kind: ClassVar[str] = "point"

    def to_dict(self) -> dict:
        return {"kind": "point", "name": self.name, "x": fmt_float(self.x), "y": fmt_float(self.y)}


@dataclass(frozen=True)
class RockTarget:
    """The rock nearest ``(near_x, near_y)`` within ``within`` metres, found when the mission runs."""

    name: str
    near_x: float
    near_y: float
    within: float
    kind: ClassVar[str] = "rock"

    def to_dict(self) -> dict:
        return {"kind": "rock", "name": self.name, "near": [fmt_float(self.near_x), fmt_float(self.near_y)],
                "within": fmt_float(self.within)}

    @property
    def x(self) -> float:
        return self.near_x

    @property
    def y(self) -> float:
        return self.near_y


Target = Union[PointTarget, RockTarget]


def target_from_dict(d: dict) -> Target:
    kind = d.get("kind")
    if kind == "point":
        return PointTarget(float(d["x"]), float(d["y"]), d.get("name"))
    if kind == "rock":
        nx, ny = d["near"]
        return RockTarget(str(d["name"]), float(nx), float(ny), float(d["within"]))
    raise QueueFormatError(f"unknown target kind {kind!r}")


@dataclass(frozen=True)
class FaultPolicy:
    """What the executive does when a command faults: abort the mission, skip the command, or retry it."""

    action: str = "abort"  # "abort" | "skip" | "retry"
    retries: int = 0  # for "retry": how many more attempts before aborting

    def __post_init__(self) -> None:
        if self.action not in ("abort", "skip", "retry"):
            raise QueueFormatError(f"unknown fault policy {self.action!r}")

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"policy": self.action}
        if self.action == "retry":
            d["retries"] = self.retries
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "FaultPolicy":
        return cls(str(d["policy"]), int(d.get("retries", 0)))


# ---- command parameters, one class per op -------------------------------------------------


@dataclass(frozen=True)
class Goto:
    op: ClassVar[str] = "goto"
    target: Target
    tolerance: float  # [m]


@dataclass(frozen=True)
class Turn:
    """Turn to an absolute heading, or to face a point (exactly one is set)."""

    op: ClassVar[str] = "turn"
    heading: float | None = None  # [rad] from +x, counter-clockwise
    face: Target | None = None


@dataclass(frozen=True)
class Localize:
    op: ClassVar[str] = "localize"


@dataclass(frozen=True)
class Image:
    op: ClassVar[str] = "image"
    kind: str  # "closeup" | "panorama" | "stereo"
    at: Target | None = None


@dataclass(frozen=True)
class CalibrateSpectrometer:
    op: ClassVar[str] = "calibrate_spectrometer"


@dataclass(frozen=True)
class Spectrometer:
    op: ClassVar[str] = "spectrometer"
    target: Target
    approach: str  # "down" | "side"


@dataclass(frozen=True)
class Laser:
    op: ClassVar[str] = "laser"
    target: Target


@dataclass(frozen=True)
class Dig:
    op: ClassVar[str] = "dig"
    target: Target
    depth: float  # [m]


@dataclass(frozen=True)
class Dump:
    op: ClassVar[str] = "dump"


@dataclass(frozen=True)
class BurySeismometer:
    op: ClassVar[str] = "bury_seismometer"
    at: PointTarget
    depth: float  # [m]


@dataclass(frozen=True)
class Panel:
    op: ClassVar[str] = "panel"
    mode: str  # "track" | "tilt"
    tilt: float | None = None  # [rad] for "tilt"


@dataclass(frozen=True)
class Wait:
    op: ClassVar[str] = "wait"
    duration: float  # [s]


Params = Union[Goto, Turn, Localize, Image, CalibrateSpectrometer, Spectrometer, Laser, Dig, Dump,
               BurySeismometer, Panel, Wait]
PARAM_TYPES: dict[str, type] = {
    t.op: t for t in (Goto, Turn, Localize, Image, CalibrateSpectrometer, Spectrometer, Laser, Dig, Dump,
                      BurySeismometer, Panel, Wait)
}
OPS = tuple(PARAM_TYPES)


def _param_to_json(v: Any) -> Any:
    if v is None or isinstance(v, (str, bool, int)):
        return v
    if isinstance(v, float):
        return fmt_float(v)
    if isinstance(v, (PointTarget, RockTarget)):
        return v.to_dict()
    raise QueueFormatError(f"cannot write {v!r} in a command")


def _params_from_json(op: str, d: dict) -> Params:
    cls = PARAM_TYPES.get(op)
    if cls is None:
        raise QueueFormatError(f"unknown op {op!r} (known: {', '.join(OPS)})")
    kw: dict[str, Any] = {}
    for f in fields(cls):
        if f.name not in d:
            continue
        v = d[f.name]
        if isinstance(v, dict):
            v = target_from_dict(v)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            v = float(v)
        kw[f.name] = v
    try:
        return cls(**kw)
    except TypeError as err:
        raise QueueFormatError(f"bad parameters for {op!r}: {err}") from None


@dataclass(frozen=True)
class Command:
    id: int
    params: Params
    on_fault: FaultPolicy
    src: SourceSpan
    via: tuple[SourceSpan, ...] = ()  # call sites of the procedures it came through, outermost first

    @property
    def op(self) -> str:
        return self.params.op

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"id": self.id, "op": self.op}
        for f in fields(self.params):
            d[f.name] = _param_to_json(getattr(self.params, f.name))
        d["on_fault"] = self.on_fault.to_dict()
        d["src"] = self.src.to_dict()
        if self.via:
            d["via"] = [s.to_dict() for s in self.via]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Command":
        reserved = {"id", "op", "on_fault", "src", "via"}
        params = _params_from_json(str(d["op"]), {k: v for k, v in d.items() if k not in reserved})
        return cls(int(d["id"]), params, FaultPolicy.from_dict(d["on_fault"]), SourceSpan.from_dict(d["src"]),
                   tuple(SourceSpan.from_dict(s) for s in d.get("via", ())))


@dataclass(frozen=True)
class Settings:
    """The resolved mission settings (LANGUAGE.md, "Setting"), SI units."""

    site_width: float = 15.0  # [m] section 6: MarsYard 15 x 25 m
    site_length: float = 25.0  # [m]
    terrain: str = "mars_nominal"  # a terrain name, or a path to a terrain file
    seed: int = 0
    lander: tuple[float, float] = (7.5, 1.5)  # [m]
    start: tuple[float, float] = (7.5, 2.5)  # [m]
    start_heading: float = math.pi / 2  # [rad]
    local_time: float = 10 * 3600.0  # [s] local solar time after midnight
    budget_time: float | None = None  # [s]
    budget_energy: float | None = None  # [Wh]

    def to_dict(self) -> dict:
        f = fmt_float
        return {
            "site": {"width": f(self.site_width), "length": f(self.site_length)},
            "terrain": self.terrain, "seed": self.seed,
            "lander": [f(self.lander[0]), f(self.lander[1])],
            "start": {"x": f(self.start[0]), "y": f(self.start[1]), "heading": f(self.start_heading)},
            "local_time": f(self.local_time),
            "budget": {"time": None if self.budget_time is None else f(self.budget_time),
                       "energy": None if self.budget_energy is None else f(self.budget_energy)},
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Settings":
        b = d.get("budget") or {}
        return cls(
            site_width=float(d["site"]["width"]), site_length=float(d["site"]["length"]),
            terrain=str(d["terrain"]), seed=int(d["seed"]),
            lander=(float(d["lander"][0]), float(d["lander"][1])),
            start=(float(d["start"]["x"]), float(d["start"]["y"])), start_heading=float(d["start"]["heading"]),
            local_time=float(d["local_time"]),
            budget_time=None if b.get("time") is None else float(b["time"]),
            budget_energy=None if b.get("energy") is None else float(b["energy"]),
        )


@dataclass(frozen=True)
class CommandQueue:
    title: str
    source: str  # the mission file, as given to the compiler
    settings: Settings
    commands: tuple[Command, ...] = field(default_factory=tuple)
    schema: str = SCHEMA

    def to_dict(self) -> dict:
        return {
            "schema": self.schema, "title": self.title, "source": self.source,
            "settings": self.settings.to_dict(),
            "commands": [c.to_dict() for c in self.commands],
        }

    def to_json(self) -> str:
        """Deterministic JSON: fixed key order, shortest round-trip floats, one command per line."""
        head = {k: v for k, v in self.to_dict().items() if k != "commands"}
        lines = ["{"]
        for k, v in head.items():
            lines.append(f"  {json.dumps(k)}: {json.dumps(v, ensure_ascii=False)},")
        if self.commands:
            lines.append('  "commands": [')
            body = [f"    {json.dumps(c.to_dict(), ensure_ascii=False)}" for c in self.commands]
            lines.append(",\n".join(body))
            lines.append("  ]")
        else:
            lines.append('  "commands": []')
        lines.append("}")
        return "\n".join(lines) + "\n"

    @classmethod
    def from_dict(cls, d: dict) -> "CommandQueue":
        schema = d.get("schema")
        if schema != SCHEMA:
            raise QueueFormatError(f"unsupported queue schema {schema!r}; this version reads {SCHEMA!r}")
        try:
            return cls(str(d["title"]), str(d["source"]), Settings.from_dict(d["settings"]),
                       tuple(Command.from_dict(c) for c in d["commands"]), schema)
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, QueueFormatError):
                raise
            raise QueueFormatError(f"malformed command queue: {err!r}") from None

    @classmethod
    def from_json(cls, text: str) -> "CommandQueue":
        try:
            d = json.loads(text)
        except json.JSONDecodeError as err:
            raise QueueFormatError(f"not JSON: {err}") from None
        if not isinstance(d, dict):
            raise QueueFormatError("a command queue is a JSON object")
        return cls.from_dict(d)
