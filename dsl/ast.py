"""Typed syntax tree of a mission file: frozen dataclasses, a span on every node.

Stage 2 of the compiler (see :mod:`dsl.compiler`).  Quantities keep the unit
as written; conversion to SI and every meaning check happen in
:mod:`dsl.check`.  Spans are 1-based lines and columns, ``end_column``
exclusive, so a caret line can be drawn under exactly the offending text.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union


@dataclass(frozen=True)
class Span:
    file: str
    line: int
    column: int
    end_line: int
    end_column: int


# ---- expressions ----------------------------------------------------------


@dataclass(frozen=True)
class Quantity:
    value: float
    unit: str | None  # None: a bare number
    text: str  # the number as written, for the formatter and messages
    span: Span


@dataclass(frozen=True)
class Ref:
    name: str
    span: Span


@dataclass(frozen=True)
class LanderRef:
    span: Span


@dataclass(frozen=True)
class PointLit:
    x: "Expr"
    y: "Expr"
    unit: str | None  # shared unit `(x, y) m`
    span: Span


@dataclass(frozen=True)
class Offset:
    base: Union[Ref, LanderRef]
    delta: PointLit
    span: Span


Expr = Union[Quantity, Ref, LanderRef, PointLit, Offset]


# ---- fault policy -----------------------------------------------------------


@dataclass(frozen=True)
class Policy:
    kind: str  # "skip" | "retry" | "abort"
    retries: Quantity | None
    span: Span


# ---- actions ------------------------------------------------------------------


@dataclass(frozen=True)
class Goto:
    point: Expr
    within: Expr | None
    span: Span


@dataclass(frozen=True)
class Path:
    points: tuple[Expr, ...]
    within: Expr | None
    span: Span


@dataclass(frozen=True)
class Face:
    point: Expr
    span: Span


@dataclass(frozen=True)
class TurnTo:
    heading: Expr
    span: Span


@dataclass(frozen=True)
class Localize:
    span: Span


@dataclass(frozen=True)
class Image:
    kind: str  # "closeup" | "panorama" | "stereo"
    at: Expr | None
    span: Span


@dataclass(frozen=True)
class CalibrateSpectrometer:
    span: Span


@dataclass(frozen=True)
class Spectrometer:
    target: Expr
    approach: str | None  # "down" | "side" | None (the default)
    span: Span


@dataclass(frozen=True)
class Laser:
    target: Expr
    span: Span


@dataclass(frozen=True)
class Dig:
    target: Expr
    depth: Expr
    span: Span


@dataclass(frozen=True)
class DumpSample:
    span: Span


@dataclass(frozen=True)
class BurySeismometer:
    at: Expr
    depth: Expr | None
    span: Span


@dataclass(frozen=True)
class ReturnToLander:
    within: Expr | None
    span: Span


@dataclass(frozen=True)
class PanelTrackSun:
    span: Span


@dataclass(frozen=True)
class PanelTilt:
    angle: Expr
    span: Span


@dataclass(frozen=True)
class Wait:
    duration: Expr
    span: Span


@dataclass(frozen=True)
class Repeat:
    count: Quantity
    body: tuple["Action", ...]
    span: Span


@dataclass(frozen=True)
class Call:
    name: str
    args: tuple[Expr, ...]
    name_span: Span
    span: Span


Simple = Union[
    Goto, Path, Face, TurnTo, Localize, Image, CalibrateSpectrometer, Spectrometer, Laser, Dig,
    DumpSample, BurySeismometer, ReturnToLander, PanelTrackSun, PanelTilt, Wait, Repeat, Call,
]


@dataclass(frozen=True)
class Action:
    stmt: Simple
    policy: Policy | None
    span: Span


# ---- settings -------------------------------------------------------------------


@dataclass(frozen=True)
class SiteMarsyard:
    span: Span


@dataclass(frozen=True)
class SiteSize:
    width: Expr
    sep: str  # must be "x"
    sep_span: Span
    length: Expr
    span: Span


@dataclass(frozen=True)
class TerrainSetting:
    name: str
    is_path: bool  # written as a string: a terrain file path
    seed: Quantity | None
    name_span: Span
    span: Span


@dataclass(frozen=True)
class LanderSetting:
    point: Expr
    span: Span


@dataclass(frozen=True)
class StartSetting:
    point: Expr
    heading: Expr
    span: Span


@dataclass(frozen=True)
class TimeSetting:
    text: str  # HH:MM
    span: Span


@dataclass(frozen=True)
class BudgetSetting:
    time: Expr | None
    energy: Expr | None
    span: Span


Setting = Union[SiteMarsyard, SiteSize, TerrainSetting, LanderSetting, StartSetting, TimeSetting, BudgetSetting]


# ---- declarations ------------------------------------------------------------------


@dataclass(frozen=True)
class Let:
    name: str
    value: Expr
    name_span: Span
    span: Span


@dataclass(frozen=True)
class TargetPoint:
    name: str
    point: Expr
    name_span: Span
    span: Span


@dataclass(frozen=True)
class TargetRock:
    name: str
    near: Expr
    within: Expr | None
    name_span: Span
    span: Span


@dataclass(frozen=True)
class Param:
    name: str
    span: Span


@dataclass(frozen=True)
class Define:
    name: str
    params: tuple[Param, ...]
    body: tuple[Action, ...]
    name_span: Span
    span: Span


@dataclass(frozen=True)
class Use:
    path: str
    path_span: Span
    span: Span


Decl = Union[Let, TargetPoint, TargetRock, Define, Use]
Item = Union[Setting, Decl, Action]


@dataclass(frozen=True)
class MissionFile:
    title: str
    items: tuple[Item, ...]
    file: str
    span: Span


@dataclass(frozen=True)
class LibraryFile:
    items: tuple[Decl, ...]
    file: str
    span: Span = field(default=Span("", 1, 1, 1, 1))
