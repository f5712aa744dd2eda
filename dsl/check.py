"""Stage 3 of the compiler: every static check of LANGUAGE.md.

Input: the parsed mission and the libraries it brings in with ``use``
(already resolved by :mod:`dsl.includes`).  Output: a :class:`Checked`
program (settings resolved to SI, the global names) and diagnostics on the
shared :class:`Reporter` — *all* semantic errors of the files, not just the
first.

What is checked:

* names: unknown (with "did you mean"), used before declared, duplicates,
  a procedure used as a value, wrong argument count, recursion;
* quantities: bare numbers where a unit is required, the wrong kind of
  quantity (``depth 3 deg``), values out of range (dig depth over 10 cm or
  not positive, tolerance not positive, counts not whole);
* points outside the site;
* the sample and the seismometer, tracked through ``repeat``, calls and
  fault policies: ``dump sample`` with nothing held, ``dig`` while a sample
  is held, a second ``bury seismometer``.  A command with ``or skip`` may not
  happen, so what follows it is only "maybe": a maybe is a warning, a
  certainty is an error;
* warnings: unused names (in the mission file itself); a ``localize`` whose
  planned position - the last goal of the mission's own sequence before it
  (``goto``, ``path``, ``return to lander``), or the start - is beyond the
  lander's fix range even at the far edge of that goal's tolerance (the
  harness's feasibility check judges the rest on the terrain itself).

Budget warnings need the lowered queue and live in :mod:`dsl.estimate`.
"""

from __future__ import annotations

import math
import os
from decimal import Decimal, InvalidOperation
from dataclasses import dataclass, field
from pathlib import Path
from typing import Union

from dsl import ast
from dsl.diagnostics import Reporter, did_you_mean
from dsl.parser import STATEMENT_KEYWORDS
from rocky7.errors import UserError
from rocky7.constants import LANDER_FIX_RANGE

# ---- facts the checks rely on (SI) -------------------------------------------
MAX_DIG_DEPTH = 0.10  # [m] paper section 2/5: the arm digs down to 10 cm
SEISMOMETER_DIAMETER = 0.05  # [m] paper section 5: 5 cm cylindrical vessel
DEFAULT_TOLERANCE = 0.25  # [m] Table 5, small position error
DEFAULT_ROCK_RADIUS = 1.0  # [m] LANGUAGE.md: `rock near P` searches within 1 m by default
DEFAULT_BURY_DEPTH = 0.10  # [m] LANGUAGE.md default
MAX_PANEL_TILT = math.pi / 2  # [rad] project choice: the one-axis panel tilts at most 90 deg either way
LANDER_APPROACH_DISTANCE = 1.0  # [m] project choice: `return to lander` goes 1 m from the lander, toward the start
MAX_REPEAT = 1_000_000
ROCK_GOAL_SLACK = 1.0  # [m] project choice: a rock goal's stand-off (half the vehicle + 5 cm) and the rock's radius
MAX_RETRIES = 100
MAX_SEED = 2**63 - 1  # seeds are exact whole numbers 0 … 2^63 - 1 (numpy's generators take any; the queue's JSON too)
MAX_CALL_DEPTH = 100  # procedure calls nested in one another (dsl/REFERENCE.md, "Limits")
MAX_PATH_POINTS = 10_000  # way-points in one `path` (dsl/REFERENCE.md, "Limits")

# The range of every quantity, by kind, in SI (dsl/REFERENCE.md, "Limits"; all project choices): far
# beyond any mission on a site, small enough that no sum or product the compiler or the estimate
# forms can overflow.  A value outside (1e999, 1e309 …) is an error at its span.
QUANTITY_LIMITS = {
    "length": (1_000.0, "1000 m"),  # the largest site a terrain file may describe (rocky7/world/terrain_file.py)
    "angle": (2 * math.pi * 10, "3600 deg (10 turns)"),
    "duration": (1_000_000.0, "1,000,000 s (about 11.6 days)"),
    "energy": (100_000.0, "100,000 Wh"),
}

UNIT_KINDS = {
    "mm": ("length", 1e-3), "cm": ("length", 1e-2), "m": ("length", 1.0),
    "deg": ("angle", math.pi / 180.0), "rad": ("angle", 1.0),
    "s": ("duration", 1.0), "min": ("duration", 60.0), "h": ("duration", 3600.0),
    "Wh": ("energy", 1.0),
}
KIND_UNITS = {"length": "mm, cm or m", "angle": "deg or rad", "duration": "s, min or h", "energy": "Wh"}
KIND_PLURAL = {"length": "lengths", "angle": "angles", "duration": "durations", "energy": "energies"}
KIND_EXAMPLE = {"length": "cm", "angle": "deg", "duration": "s", "energy": "Wh"}


def to_si(value: float, unit: str) -> float:
    """Convert without binary noise: 60 cm -> 0.6 exactly (division by the exact power of ten)."""
    kind, factor = UNIT_KINDS[unit]
    if unit == "mm":
        return value / 1000.0
    if unit == "cm":
        return value / 100.0
    return value * factor


def exact_number(text: str) -> Decimal | None:
    """A NUMBER token's exact value (never through a float: `9007199254740993` stays itself)."""
    try:
        d = Decimal(text)
    except InvalidOperation:
        return None
    return d if d.is_finite() else None


def exact_whole(text: str) -> int | None:
    """The whole number a NUMBER token writes (`3`, `3.0`, `1e3`), or None when it is not one."""
    d = exact_number(text)
    if d is None or d != d.to_integral_value() or d.adjusted() > 30:
        return None
    return int(d)


# ---- values -------------------------------------------------------------------------


@dataclass(frozen=True)
class QVal:
    kind: str  # length | angle | duration | energy
    si: float


@dataclass(frozen=True)
class PVal:
    x: float
    y: float
    name: str | None = None


@dataclass(frozen=True)
class RVal:
    name: str
    near_x: float
    near_y: float
    within: float


@dataclass(frozen=True)
class AnyVal:
    """A value not known here: a parameter of a procedure checked on its own, or one already in error."""


ANY = AnyVal()
Value = Union[QVal, PVal, RVal, AnyVal]


@dataclass
class Binding:
    name: str
    kind: str  # "let" | "target" | "define" | "param"
    value: Value | None
    span: ast.Span
    in_mission: bool
    decl: object = None
    used: bool = False
    order: int = -1  # a global's place in declaration order (-1: a parameter)


@dataclass
class Scope:
    """The names visible at one place: ``names`` (a procedure's parameters, or the globals) seen up to
    declaration ``upto`` (None: all of them), then ``parent``'s.  Every view of the globals shares the
    one dict, so a scope costs the same however many names exist (a copy per action or call made the
    checker's memory grow with the square of the mission, issue 14)."""

    names: dict[str, Binding]
    upto: int | None = None
    parent: "Scope | None" = None

    def lookup(self, name: str) -> Binding | None:
        b = self.names.get(name)
        if b is not None and (self.upto is None or b.order < self.upto):
            return b
        return self.parent.lookup(name) if self.parent is not None else None

    def visible(self) -> dict[str, Binding]:
        """Every visible name (for hints: linear in the names, so only on the error path)."""
        out = self.parent.visible() if self.parent is not None else {}
        out.update((n, b) for n, b in self.names.items() if self.upto is None or b.order < self.upto)
        return out

    def view(self) -> "Scope":
        """The names visible now, unchanged by later declarations."""
        return Scope(self.names, len(self.names), None)

    def inner(self, params: dict[str, Binding]) -> "Scope":
        return Scope(params, None, self)


@dataclass(frozen=True)
class Procedure:
    decl: ast.Define
    scope: Scope  # the names visible where it was declared


@dataclass
class Checked:
    """What lowering needs: the resolved settings and the names of the mission."""

    mission: ast.MissionFile
    settings: "ResolvedSettings"
    actions: list[ast.Action] = field(default_factory=list)
    scope_at: dict[int, Scope] = field(default_factory=dict)  # id(action) -> names visible there
    procedures: dict[str, Procedure] = field(default_factory=dict)


@dataclass
class ResolvedSettings:
    site_width: float = 15.0  # [m] section 6
    site_length: float = 25.0  # [m] section 6
    terrain: str = "mars_nominal"
    seed: int = 0
    lander: tuple[float, float] = (7.5, 1.5)
    start: tuple[float, float] = (7.5, 2.5)
    start_heading: float = math.pi / 2
    local_time: float = 10 * 3600.0
    budget_time: float | None = None
    budget_energy: float | None = None
    budget_span: ast.Span | None = None

    def lander_approach(self) -> tuple[float, float]:
        lx, ly = self.lander
        dx, dy = self.start[0] - lx, self.start[1] - ly
        d = math.hypot(dx, dy)
        if d < 1e-9:
            dx, dy, d = 0.0, 1.0, 1.0
        return (lx + LANDER_APPROACH_DISTANCE * dx / d, ly + LANDER_APPROACH_DISTANCE * dy / d)


# flow state of the one sample and the one seismometer
NO, YES, MAYBE = 0, 1, 2
DIG_NEAR_SEISMOMETER = 0.10  # [m] a dig this near the burial point warns (project choice: the 3.5 cm hole's rim
# over the 5 cm seismometer's, 6 cm between centres, plus the few centimetres a hole is placed off its point)


def _after(state: int, becomes: int, may_fail: bool) -> int:
    if not may_fail:
        return becomes
    return state if state == becomes else MAYBE


def _fmt_len(v: float) -> str:
    return f"{v:g} m"


class Checker:
    def __init__(self, reporter: Reporter, known_terrains: list[str] | None = None,
                 mission_dir: Path | None = None) -> None:
        self.r = reporter
        self.known_terrains = known_terrains
        self.mission_dir = mission_dir
        self.settings = ResolvedSettings()
        self.globals = Scope({})
        self.procedures: dict[str, Procedure] = {}
        self.recursive_calls: set[int] = set()  # id(ast.Call) that close a recursion cycle
        self._flow_memo: dict[tuple, tuple[tuple[int, int], object]] = {}
        # the planned position (x, y, slack [m]) along the mission's own sequence; None: not known here
        self._pos: tuple[float, float, float] | None = None
        self._active: set[str] = set()  # procedures whose bodies are being walked (the call chain)
        self._buried_at: tuple[float, float, int] | None = None  # the burial's point and line, when known

    # ---- entry point ----------------------------------------------------------------------
    def check(self, mission: ast.MissionFile, libraries: dict[int, list[ast.Decl]]) -> Checked:
        """``libraries`` maps id(use statement) -> the declarations it brings in (flattened, in order)."""
        self._settings(mission)
        checked = Checked(mission, self.settings)
        for item in mission.items:
            if isinstance(item, ast.Use):
                for decl in libraries.get(id(item), []):
                    self._declare(decl, in_mission=False)
            elif isinstance(item, (ast.Let, ast.TargetPoint, ast.TargetRock, ast.Define)):
                self._declare(item, in_mission=True)
            elif isinstance(item, ast.Action):
                checked.actions.append(item)
                checked.scope_at[id(item)] = self.globals.view()
        self._find_recursion()
        # procedures on their own (unknown names inside bodies that are never called)
        for proc in self.procedures.values():
            scope = proc.scope.inner({p.name: Binding(p.name, "param", ANY, p.span, False) for p in proc.decl.params})
            self._walk(proc.decl.body, scope, (MAYBE, MAYBE), flow=False, via=(), stack=(proc.decl.name,))
        # the mission's actions, in order, with the sample/seismometer flow and the planned position
        state = (NO, NO)
        self._pos = (self.settings.start[0], self.settings.start[1], 0.0)
        for action in checked.actions:
            state = self._walk((action,), checked.scope_at[id(action)], state, flow=True, via=(), stack=())
        self._unused()
        checked.procedures = dict(self.procedures)
        return checked

    # ---- settings ------------------------------------------------------------------------
    def _settings(self, mission: ast.MissionFile) -> None:
        seen: dict[str, ast.Span] = {}
        s = self.settings
        order = (ast.SiteMarsyard, ast.SiteSize, ast.TerrainSetting, ast.LanderSetting, ast.StartSetting,
                 ast.TimeSetting, ast.BudgetSetting)
        names = {ast.SiteMarsyard: "site", ast.SiteSize: "site", ast.TerrainSetting: "terrain",
                 ast.LanderSetting: "lander", ast.StartSetting: "start", ast.TimeSetting: "time",
                 ast.BudgetSetting: "budget"}
        items = [i for i in mission.items if isinstance(i, order)]
        for item in items:
            key = names[type(item)]
            if key in seen:
                first = seen[key]
                self.r.error_at(item.span, f"second `{key}` setting",
                                f"each setting appears at most once; the first is at line {first.line}")
            else:
                seen[key] = item.span
        empty = Scope({})
        # the site first: every point is checked against it
        for item in items:
            if isinstance(item, ast.SiteSize) and seen.get("site") is item.span:
                w = self._quantity(item.width, "length", empty, "the site's width")
                l = self._quantity(item.length, "length", empty, "the site's length")
                if item.sep != "x":
                    self.r.error_at(item.sep_span, f"expected `x` between the site's width and length, found `{item.sep}`",
                                    "write `site 15 m x 25 m`")
                for v, what, e in ((w, "width", item.width), (l, "length", item.length)):
                    if isinstance(v, QVal) and v.si <= 0:
                        self.r.error_at(_span(e), f"the site's {what} must be positive")
                if isinstance(w, QVal) and w.si > 0:
                    s.site_width = w.si
                if isinstance(l, QVal) and l.si > 0:
                    s.site_length = l.si
        for item in items:
            if seen.get(names[type(item)]) is not item.span:
                continue
            if isinstance(item, ast.TerrainSetting):
                self._terrain(item)
            elif isinstance(item, ast.LanderSetting):
                p = self._point(item.point, empty, "the lander position", allow_rock=False, allow_lander=False)
                if isinstance(p, PVal):
                    s.lander = (p.x, p.y)
            elif isinstance(item, ast.StartSetting):
                p = self._point(item.point, empty, "the start position", allow_rock=False, allow_lander=True)
                if isinstance(p, PVal):
                    s.start = (p.x, p.y)
                h = self._quantity(item.heading, "angle", empty, "the start heading")
                if isinstance(h, QVal):
                    s.start_heading = h.si
            elif isinstance(item, ast.TimeSetting):
                hh, mm = (int(x) for x in item.text.split(":"))
                if not (0 <= hh <= 23 and 0 <= mm <= 59):
                    self.r.error_at(item.span, f"`{item.text}` is not a time of day",
                                    "local solar time is HH:MM from 00:00 to 23:59")
                else:
                    s.local_time = hh * 3600.0 + mm * 60.0
            elif isinstance(item, ast.BudgetSetting):
                s.budget_span = item.span
                if item.time is not None:
                    t = self._quantity(item.time, "duration", empty, "the time budget")
                    if isinstance(t, QVal):
                        if t.si <= 0:
                            self.r.error_at(_span(item.time), "the time budget must be positive")
                        else:
                            s.budget_time = t.si
                if item.energy is not None:
                    e = self._quantity(item.energy, "energy", empty, "the energy budget")
                    if isinstance(e, QVal):
                        if e.si <= 0:
                            self.r.error_at(_span(item.energy), "the energy budget must be positive")
                        else:
                            s.budget_energy = e.si
        if "start" not in seen:  # LANGUAGE.md: the default start is 1 m north of the lander, heading 90 deg
            s.start = (s.lander[0], s.lander[1] + 1.0)
        # a smaller site than the MarsYard: the default lander and start must lie inside it too (issue 14)
        site = next((it for it in items if isinstance(it, ast.SiteSize) and seen.get("site") is it.span), None)
        if site is not None:
            w, l = s.site_width, s.site_length
            for key, what, (x, y) in (("lander", "lander", s.lander), ("start", "start", s.start)):
                if key not in seen and not (0.0 <= x <= w and 0.0 <= y <= l):
                    self.r.error_at(site.span, f"the default {what} position ({x:g} m, {y:g} m) is outside this "
                                    f"site ({w:g} m × {l:g} m)",
                                    f"give `{'lander at' if key == 'lander' else 'start at'}` a point inside the site")

    def _terrain(self, item: ast.TerrainSetting) -> None:
        s = self.settings
        if item.is_path:
            path = Path(item.name)
            if not path.is_absolute() and self.mission_dir is not None:
                path = self.mission_dir / path
            s.terrain = str(path)
            self._terrain_file(item, path)
        else:
            if self.known_terrains is not None and item.name not in self.known_terrains:
                hint = did_you_mean(item.name, self.known_terrains)
                known = ", ".join(sorted(self.known_terrains))
                self.r.error_at(item.name_span, f"unknown terrain `{item.name}`",
                                (hint + " " if hint else "") + f"known terrains: {known}")
            s.terrain = item.name
        if item.seed is not None:
            v = exact_whole(item.seed.text)
            d = exact_number(item.seed.text)
            if d is not None and d > MAX_SEED:
                self.r.error_at(item.seed.span, f"seed `{item.seed.text}` is too large",
                                f"a seed is a whole number from 0 to {MAX_SEED:,} (2^63 - 1)")
            elif v is None or v < 0:
                self.r.error_at(item.seed.span, f"seed `{item.seed.text}` is not a whole number ≥ 0",
                                f"a seed is a whole number from 0 to {MAX_SEED:,} (2^63 - 1)")
            elif v > MAX_SEED:
                self.r.error_at(item.seed.span, f"seed `{item.seed.text}` is too large",
                                f"a seed is a whole number from 0 to {MAX_SEED:,} (2^63 - 1)")
            else:
                s.seed = v

    def _terrain_file(self, item: ast.TerrainSetting, path: Path) -> None:
        """``terrain "FILE"``: inside the mission's folder or the terrains folder (as ``use``), a regular
        file within the size cap, and a valid terrain file — all known when the mission is checked."""
        from dsl.terrains import terrain_dir
        from rocky7.safe_io import MAX_TERRAIN_FILE_BYTES, UnsafeFile, check_regular, read_bytes_capped, resolve_inside
        from rocky7.world.terrain_file import read_terrain_file

        here = self.mission_dir if self.mission_dir is not None else Path(".")
        if not os.path.lexists(path):
            self.r.error_at(item.name_span, f"terrain file `{item.name}` not found",
                            "the path is relative to the mission file; or name a terrain type such as mars_nominal")
            return
        try:
            check_regular(path, "terrain")
        except UnsafeFile as err:
            self.r.error_at(item.name_span, f"terrain file `{item.name}`: {err.message}", err.hint)
            return
        if resolve_inside(path, [here, terrain_dir()]) is None:
            self.r.error_at(item.name_span, f"terrain file `{item.name}` is outside the mission's folder and the terrains folder",
                            "a terrain file must be in the mission's folder (or below it) or in terrains/")
            return
        try:
            read_bytes_capped(path, MAX_TERRAIN_FILE_BYTES, "terrain")
            read_terrain_file(path)
        except UnsafeFile as err:
            self.r.error_at(item.name_span, f"terrain file `{item.name}`: {err.message}", err.hint)
        except UserError as err:
            message = err.message.removeprefix(f"{path}: ")
            self.r.error_at(item.name_span, f"terrain file `{item.name}`: {message}",
                            err.hint or "see terrains/README.md for the format")

    # ---- declarations ----------------------------------------------------------------------
    def _declare(self, decl: ast.Decl, in_mission: bool) -> None:
        if isinstance(decl, ast.Use):  # nested uses are flattened by dsl.includes
            return
        name, name_span = decl.name, decl.name_span
        prev = self.globals.lookup(name)
        if prev is not None:
            where = f"{prev.span.file}:{prev.span.line}"
            self.r.error_at(name_span, f"`{name}` is already declared",
                            f"the first declaration is at {where}; choose another name")
            return
        value: Value | None
        if isinstance(decl, ast.Let):
            kind = "let"
            value = self._value(decl.value, self.globals, f"`{name}`")
        elif isinstance(decl, ast.TargetPoint):
            kind = "target"
            p = self._point(decl.point, self.globals, f"target `{name}`", allow_rock=False)
            value = PVal(p.x, p.y, name) if isinstance(p, PVal) else ANY
        elif isinstance(decl, ast.TargetRock):
            kind = "target"
            p = self._point(decl.near, self.globals, f"the search point of `{name}`", allow_rock=False)
            within = DEFAULT_ROCK_RADIUS
            if decl.within is not None:
                w = self._quantity(decl.within, "length", self.globals, "the search radius")
                if isinstance(w, QVal):
                    if w.si <= 0:
                        self.r.error_at(_span(decl.within), "the search radius must be positive",
                                        "`within` gives how far from the point a rock may be, e.g. `within 1.5 m`")
                    else:
                        within = w.si
            value = RVal(name, p.x, p.y, within) if isinstance(p, PVal) else ANY
        else:
            assert isinstance(decl, ast.Define)
            kind = "define"
            value = None
            seen: dict[str, ast.Param] = {}
            for p in decl.params:
                if p.name in seen:
                    self.r.error_at(p.span, f"parameter `{p.name}` appears twice in `{name}`")
                seen[p.name] = p
            self.procedures[name] = Procedure(decl, self.globals.view())
        self.globals.names[name] = Binding(name, kind, value, name_span, in_mission, decl,
                                            order=len(self.globals.names))

    def _find_recursion(self) -> None:
        """A call cycle between procedures is an error at the call that closes it."""
        graph: dict[str, list[ast.Call]] = {n: list(_calls_in(p.decl.body)) for n, p in self.procedures.items()}
        color: dict[str, int] = {}
        for root in graph:
            if color.get(root):
                continue
            # iterative DFS: (node, iterator over its calls)
            stack: list[tuple[str, int]] = [(root, 0)]
            path = [root]
            color[root] = 1
            while stack:
                node, i = stack[-1]
                calls = graph.get(node, [])
                if i >= len(calls):
                    color[node] = 2
                    stack.pop()
                    path.pop()
                    continue
                stack[-1] = (node, i + 1)
                call = calls[i]
                callee = call.name
                if callee not in graph:
                    continue
                if color.get(callee) == 1:
                    cycle = path[path.index(callee):] + [callee]
                    self.recursive_calls.add(id(call))
                    self.r.error_at(call.name_span, f"recursive call of `{callee}`: " + " → ".join(cycle),
                                    "procedures cannot call themselves, directly or through others; use `repeat N { … }`")
                elif not color.get(callee):
                    color[callee] = 1
                    path.append(callee)
                    stack.append((callee, 0))

    def _unused(self) -> None:
        for b in self.globals.names.values():
            if b.in_mission and not b.used:
                what = {"let": "name", "target": "target", "define": "procedure"}[b.kind]
                self.r.warning_at(b.span, f"{what} `{b.name}` is never used")
        for proc in self.procedures.values():
            if not self.globals.names[proc.decl.name].in_mission:
                continue
            used = {r.name for r in _refs_in(proc.decl.body)}
            for p in proc.decl.params:
                if p.name not in used:
                    self.r.warning_at(p.span, f"parameter `{p.name}` of `{proc.decl.name}` is never used")

    # ---- expressions -----------------------------------------------------------------------
    def _lookup(self, ref: ast.Ref, scope: Scope) -> Binding | None:
        b = scope.lookup(ref.name)
        if b is None:
            later = self.globals.lookup(ref.name)
            if later is not None and (later.span.file, later.span.line, later.span.column) > (
                    ref.span.file, ref.span.line, ref.span.column) and later.span.file == ref.span.file:
                self.r.error_at(ref.span, f"`{ref.name}` is used before it is declared",
                                f"move its declaration (line {later.span.line}) above this line")
                later.used = True
                return None
            hint = did_you_mean(ref.name, scope.visible()) if not self.r.full else None
            self.r.error_at(ref.span, f"unknown name `{ref.name}`",
                            hint or "declare it first with `let`, `target` or `define`")
            return None
        b.used = True
        # a name used through a parameter marks the global too (same object)
        return b

    def _value(self, e: ast.Expr, scope: Scope, what: str) -> Value:
        """Any value: a quantity, a point, a rock target."""
        if isinstance(e, ast.Quantity):
            return self._quantity(e, None, scope, what)
        if isinstance(e, ast.Ref):
            b = self._lookup(e, scope)
            if b is None:
                return ANY
            if b.kind == "define":
                self.r.error_at(e.span, f"`{e.name}` is a procedure, not a value", f"call it as `{e.name}(…)`")
                return ANY
            return b.value if b.value is not None else ANY
        return self._point(e, scope, what, allow_rock=True)

    def _quantity(self, e: ast.Expr, kind: str | None, scope: Scope, what: str) -> Value:
        if isinstance(e, ast.Quantity):
            if e.unit is None:
                if kind is None:
                    self.r.error_at(e.span, f"bare number `{e.text}`: a quantity needs a unit",
                                    "write the unit after the number, e.g. `8 cm`, `90 deg`, `30 s` or `5 Wh`")
                else:
                    self.r.error_at(e.span, f"bare number `{e.text}`: {what} needs a unit",
                                    f"write e.g. `{e.text} {KIND_EXAMPLE[kind]}`; {kind} takes {KIND_UNITS[kind]}")
                return ANY
            qkind, _ = UNIT_KINDS[e.unit]
            if kind is not None and qkind != kind:
                self.r.error_at(e.span, f"{what} is {_a(kind)}, but `{e.text} {e.unit}` is {_a(qkind)}",
                                f"{kind} takes {KIND_UNITS[kind]}")
                return ANY
            si = to_si(e.value, e.unit)
            if not self._in_range(e, e.unit, qkind, si):
                return ANY
            return QVal(qkind, si)
        if isinstance(e, ast.Ref):
            v = self._value(e, scope, what)
            if isinstance(v, AnyVal):
                return v
            if kind is not None and (not isinstance(v, QVal) or v.kind != kind):
                self.r.error_at(e.span, f"{what} is {_a(kind)}, but `{e.name}` is {_describe(v)}",
                                f"{kind} takes {KIND_UNITS[kind]}")
                return ANY
            return v
        self.r.error_at(_span(e), f"{what} is {_a(kind or 'quantity')}, not a point",
                        f"write a number with a unit ({KIND_UNITS[kind]})" if kind else None)
        return ANY

    def _in_range(self, q: ast.Quantity, unit: str, kind: str, si: float) -> bool:
        """A quantity within :data:`QUANTITY_LIMITS` for its kind; else an error at its span."""
        limit, shown = QUANTITY_LIMITS[kind]
        if math.isfinite(si) and abs(si) <= limit:
            return True
        self.r.error_at(q.span, f"`{q.text} {unit}` is out of range for {_a(kind)}",
                        f"{KIND_PLURAL[kind]} are at most {shown} either way (dsl/REFERENCE.md, \"Limits\")")
        return False

    def _point(self, e: ast.Expr, scope: Scope, what: str, *, allow_rock: bool,
               allow_lander: bool = True) -> Value:
        if isinstance(e, ast.LanderRef):
            if not allow_lander:
                self.r.error_at(e.span, f"{what} cannot refer to the lander itself")
                return ANY
            return PVal(self.settings.lander[0], self.settings.lander[1], "lander")
        if isinstance(e, ast.Ref):
            v = self._value(e, scope, what)
            if isinstance(v, AnyVal):
                return v
            if isinstance(v, RVal) and not allow_rock:
                self.r.error_at(e.span, f"{what} must be a fixed point, but `{e.name}` is a rock target",
                                "a rock target's position is known only when the mission runs")
                return ANY
            if not isinstance(v, (PVal, RVal)):
                self.r.error_at(e.span, f"{what} is a point, but `{e.name}` is {_describe(v)}",
                                "a point is written `(x, y) m` or `(x m, y m)`, or is a target's name")
                return ANY
            return v
        if isinstance(e, ast.PointLit):
            xy = self._coords(e, scope)
            if xy is None:
                return ANY
            return self._inside(PVal(xy[0], xy[1]), e.span)
        if isinstance(e, ast.Offset):
            base = self._point(e.base, scope, "the base of an offset", allow_rock=False) if isinstance(
                e.base, ast.Ref) else PVal(self.settings.lander[0], self.settings.lander[1], "lander")
            d = self._coords(e.delta, scope)
            if isinstance(base, AnyVal) or d is None:
                return ANY
            assert isinstance(base, PVal)
            return self._inside(PVal(base.x + d[0], base.y + d[1]), e.span)
        assert isinstance(e, ast.Quantity)
        self.r.error_at(e.span, f"{what} is a point, not a number",
                        "a point is written `(x, y) m` or `(x m, y m)`, or is a target's name")
        return ANY

    def _coords(self, p: ast.PointLit, scope: Scope) -> tuple[float, float] | None:
        if p.unit is None and all(isinstance(c, ast.Quantity) and c.unit is None for c in (p.x, p.y)):
            x, y = p.x.text, p.y.text  # type: ignore[union-attr]
            self.r.error_at(p.span, f"bare numbers in the point `({x}, {y})`: coordinates need a unit",
                            f"write `({x} m, {y} m)` or `({x}, {y}) m`")
            return None
        out = []
        ok = True
        for c in (p.x, p.y):
            if p.unit is not None:
                if isinstance(c, ast.Quantity) and c.unit is None:
                    kind, _ = UNIT_KINDS[p.unit]
                    if kind != "length":
                        self.r.error_at(p.span, f"a point's coordinates are lengths, but `{p.unit}` is {_a(kind)} unit",
                                        "write e.g. `(6, 9) m`")
                        return None
                    si = to_si(c.value, p.unit)
                    if not self._in_range(c, p.unit, "length", si):
                        ok = False
                        continue
                    out.append(si)
                    continue
                if isinstance(c, ast.Quantity):
                    self.r.error_at(c.span, f"`{c.text} {c.unit}` has its own unit inside `( … ) {p.unit}`",
                                    "give one shared unit after the parentheses, or a unit on each coordinate")
                else:
                    self.r.error_at(_span(c), "a shared unit applies to plain numbers only",
                                    "write `(x m, y m)` to mix names and numbers")
                ok = False
                continue
            v = self._quantity(c, "length", scope, "a coordinate")
            if isinstance(v, QVal):
                out.append(v.si)
            else:
                ok = False
        return (out[0], out[1]) if ok and len(out) == 2 else None

    def _inside(self, p: PVal, span: ast.Span) -> Value:
        w, l = self.settings.site_width, self.settings.site_length
        if not (0.0 <= p.x <= w and 0.0 <= p.y <= l):
            self.r.error_at(span, f"point ({p.x:g} m, {p.y:g} m) is outside the site ({w:g} m × {l:g} m)",
                            f"the origin is the site's south-west corner: x runs east 0–{w:g} m, y north 0–{l:g} m")
            return ANY
        return p

    def _positive_length(self, e: ast.Expr | None, scope: Scope, what: str, hint: str | None = None) -> float | None:
        """The length [m] when it is known and positive (None otherwise; an error when it is not positive)."""
        if e is None:
            return None
        v = self._quantity(e, "length", scope, what)
        if isinstance(v, QVal) and v.si <= 0:
            self.r.error_at(_span(e), f"{what} must be positive", hint)
        return v.si if isinstance(v, QVal) and v.si > 0 else None

    def _planned(self, flow: bool, goal: Value | tuple[float, float], tolerance: float | None) -> None:
        """The rover is planned to end near ``goal`` (in the mission's own sequence only)."""
        if not flow:
            return
        tol = DEFAULT_TOLERANCE if tolerance is None else tolerance
        if isinstance(goal, tuple):
            self._pos = (goal[0], goal[1], tol)
        elif isinstance(goal, PVal):
            self._pos = (goal.x, goal.y, tol)
        elif isinstance(goal, RVal):
            self._pos = (goal.near_x, goal.near_y, tol + goal.within + ROCK_GOAL_SLACK)
        else:
            self._pos = None

    def _localize(self, flow: bool, span: ast.Span) -> None:
        """A `localize` planned beyond the lander's fix range (the rover certainly out of range) is a warning."""
        if not flow or self._pos is None:
            return
        x, y, slack = self._pos
        lx, ly = self.settings.lander
        d = math.hypot(x - lx, y - ly)
        if d - slack > LANDER_FIX_RANGE:
            self.r.warning_at(span, f"`localize` planned at ({x:g} m, {y:g} m), {d:.1f} m from the lander: beyond the "
                              f"lander's {LANDER_FIX_RANGE:g} m fix range",
                              "localize before driving that far, or run with `--localization beacon`")

    def _count(self, q: ast.Quantity, what: str, upper: int) -> int | None:
        v = exact_whole(q.text)
        d = exact_number(q.text)
        if d is not None and d > upper:
            self.r.error_at(q.span, f"{what} `{q.text}` is more than {upper:,}", f"{what} is 1 to {upper:,}")
            return None
        if v is None or v < 1:
            self.r.error_at(q.span, f"{what} must be a whole number ≥ 1, not `{q.text}`", f"{what} is 1 to {upper:,}")
            return None
        return v

    # ---- actions and flow -----------------------------------------------------------------
    def _walk(self, actions: tuple[ast.Action, ...], scope: Scope, state: tuple[int, int], *, flow: bool,
              via: tuple[ast.Call, ...], stack: tuple[str, ...], may_fail: bool = False) -> tuple[int, int]:
        for a in actions:
            fails = may_fail
            if a.policy is not None:
                if a.policy.kind == "retry":
                    assert a.policy.retries is not None
                    self._count(a.policy.retries, "the number of retries", MAX_RETRIES)
                fails = a.policy.kind == "skip"  # its own policy wins over one inherited from a call or repeat
            state = self._action(a.stmt, scope, state, flow=flow, via=via, stack=stack, may_fail=fails)
        return state

    def _action(self, st: ast.Simple, scope: Scope, state: tuple[int, int], *, flow: bool,
                via: tuple[ast.Call, ...], stack: tuple[str, ...], may_fail: bool) -> tuple[int, int]:
        sample, buried = state
        if isinstance(st, ast.Goto):
            goal = self._point(st.point, scope, "the goal of `goto`", allow_rock=True)
            tol = self._positive_length(st.within, scope, "the tolerance", "`within` is how close is close enough, e.g. `within 30 cm`")
            self._planned(flow, goal, tol)
        elif isinstance(st, ast.Path):
            if len(st.points) > MAX_PATH_POINTS:
                self.r.error_at(st.span, f"a `path` of {len(st.points):,} way-points; at most {MAX_PATH_POINTS:,} are allowed",
                                "split it into several `path` statements (dsl/REFERENCE.md, \"Limits\")")
                return (sample, buried)
            goal = ANY
            for p in st.points:
                goal = self._point(p, scope, "a way-point of `path`", allow_rock=True)
            tol = self._positive_length(st.within, scope, "the tolerance", "`within` is how close is close enough, e.g. `within 30 cm`")
            self._planned(flow, goal, tol)
        elif isinstance(st, ast.Localize):
            self._localize(flow, st.span)
        elif isinstance(st, ast.Face):
            self._point(st.point, scope, "what to face", allow_rock=True)
        elif isinstance(st, ast.TurnTo):
            self._quantity(st.heading, "angle", scope, "the heading")
        elif isinstance(st, ast.Image):
            if st.at is not None:
                self._point(st.at, scope, "where to take the close-up", allow_rock=True)
        elif isinstance(st, ast.Spectrometer):
            self._point(st.target, scope, "the spectrometer's target", allow_rock=True)
        elif isinstance(st, ast.Laser):
            self._point(st.target, scope, "the laser's target", allow_rock=True)
        elif isinstance(st, ast.Dig):
            where = self._point(st.target, scope, "where to dig", allow_rock=False)
            self._dig_over_seismometer(flow, buried, where, st.span)
            d = self._quantity(st.depth, "length", scope, "the dig depth")
            if isinstance(d, QVal):
                if d.si <= 0:
                    self.r.error_at(_span(st.depth), "the dig depth must be positive", "e.g. `depth 5 cm`")
                elif d.si > MAX_DIG_DEPTH + 1e-12:
                    self.r.error_at(_span(st.depth), f"dig depth {d.si * 100:g} cm is deeper than the arm reaches (10 cm)",
                                    "Rocky 7's scoops dig at most 10 cm below the surface (paper, section 2)")
            self._flow(flow, sample, YES, st.span,
                       ("`dig` while a sample is already held",
                        "the clamshell holds one sample: `dump sample` before digging again"),
                       ("`dig` may run while a sample is still held",
                        "an earlier `dump sample` has `or skip`, or a `dig` before it may not have happened"))
            sample = _after(sample, YES, may_fail)
        elif isinstance(st, ast.DumpSample):
            self._flow(flow, sample, NO, st.span,
                       ("`dump sample` with no sample held", "`dig` a sample before dumping it"),
                       ("`dump sample` may run with no sample held",
                        "the `dig` before it has `or skip`, so it may not have happened"))
            sample = _after(sample, NO, may_fail)
        elif isinstance(st, ast.BurySeismometer):
            at = self._point(st.at, scope, "where to bury the seismometer", allow_rock=False)
            if flow and isinstance(at, PVal) and buried != YES:
                self._buried_at = (at.x, at.y, st.span.line)
            if st.depth is not None:
                d = self._quantity(st.depth, "length", scope, "the burial depth")
                if isinstance(d, QVal):
                    if d.si <= 0:
                        self.r.error_at(_span(st.depth), "the burial depth must be positive")
                    elif d.si > MAX_DIG_DEPTH + 1e-12:
                        self.r.error_at(_span(st.depth), f"burial depth {d.si * 100:g} cm is deeper than the arm digs (10 cm)",
                                        "Rocky 7's scoops dig at most 10 cm below the surface (paper, section 5)")
                    elif d.si < SEISMOMETER_DIAMETER - 1e-12:
                        self.r.error_at(_span(st.depth), f"burial depth {d.si * 100:g} cm is too shallow to cover the 5 cm seismometer",
                                        "the seismometer is a 5 cm cylinder (paper, section 5): bury it 5 to 10 cm deep")
            self._flow(flow, buried, YES, st.span,
                       ("a second `bury seismometer`", "the rover carries one seismometer and it is already buried"),
                       ("`bury seismometer` may run after the seismometer is already buried",
                        "an earlier `bury seismometer` has `or skip`"))
            buried = _after(buried, YES, may_fail)
        elif isinstance(st, ast.ReturnToLander):
            tol = self._positive_length(st.within, scope, "the tolerance", "`within` is how close is close enough, e.g. `within 30 cm`")
            self._planned(flow, self.settings.lander_approach(), tol)
        elif isinstance(st, ast.PanelTilt):
            v = self._quantity(st.angle, "angle", scope, "the panel tilt")
            if isinstance(v, QVal) and abs(v.si) > MAX_PANEL_TILT + 1e-12:
                self.r.error_at(_span(st.angle), f"panel tilt {math.degrees(v.si):g} deg is beyond ±90 deg",
                                "the one-axis solar panel tilts from -90 deg to 90 deg")
        elif isinstance(st, ast.Wait):
            v = self._quantity(st.duration, "duration", scope, "the wait")
            if isinstance(v, QVal) and v.si <= 0:
                self.r.error_at(_span(st.duration), "the wait must be positive")
        elif isinstance(st, ast.Repeat):
            n = self._count(st.count, "the repeat count", MAX_REPEAT) or 1
            states = [(sample, buried)]  # states[k]: the flow state after k iterations
            s = states[0]
            pos0 = self._pos
            for i in range(n):
                s = self._walk(st.body, scope, s, flow=flow, via=via, stack=stack, may_fail=may_fail)
                # the planned position is periodic after one iteration (every goal is absolute): a body that
                # moved the rover is walked a second time from where it left it
                again = i == 0 and n > 1 and self._pos != pos0
                if s in states and not again:  # periodic from here on: jump straight to the n-th state
                    j = states.index(s)
                    s = states[j + (n - j) % (i + 1 - j)]
                    break
                states.append(s)
            sample, buried = s
        elif isinstance(st, ast.Call):
            sample, buried = self._call(st, scope, (sample, buried), flow=flow, via=via, stack=stack, may_fail=may_fail)
        return (sample, buried)

    def _dig_over_seismometer(self, flow: bool, buried: int, where: Value, span: ast.Span) -> None:
        """A warning for a `dig` whose hole would lie over the buried seismometer: the scoop takes the soil that
        covers it (the judge then finds the burial not covered, rocky7/world/science.py)."""
        if not flow or buried == NO or self._buried_at is None or not isinstance(where, PVal):
            return
        bx, by, line = self._buried_at
        d = math.hypot(where.x - bx, where.y - by)
        if d <= DIG_NEAR_SEISMOMETER + 1e-9:
            self.r.warning_at(span, f"`dig` {d * 100:.0f} cm from where the seismometer is buried (line {line}): "
                              "the scoop would take away the soil that covers it",
                              f"dig at least {DIG_NEAR_SEISMOMETER * 100:.0f} cm from the burial point, or before the burial")

    def _flow(self, flow: bool, state: int, wrong: int, span: ast.Span, error: tuple[str, str],
              warning: tuple[str, str]) -> None:
        """The sample/seismometer check: certainly in the wrong state is an error, maybe is a warning."""
        if not flow:
            return
        if state == wrong:
            self.r.error_at(span, *error)
        elif state == MAYBE:
            self.r.warning_at(span, *warning)

    def _call(self, call: ast.Call, scope: Scope, state: tuple[int, int], *, flow: bool,
              via: tuple[ast.Call, ...], stack: tuple[str, ...], may_fail: bool) -> tuple[int, int]:
        if id(call) in self.recursive_calls:  # reported once, where the cycle closes
            return state
        b = scope.lookup(call.name)
        if b is None:
            if self.globals.lookup(call.name) is not None and self.globals.names[call.name].kind == "define":
                later = self.globals.names[call.name]
                self.r.error_at(call.name_span, f"`{call.name}` is called before it is declared",
                                f"move `define {call.name}` (line {later.span.line}) above this line")
                later.used = True
            else:
                procs = [n for n, x in scope.visible().items() if x.kind == "define"] if not self.r.full else []
                hint = did_you_mean(call.name, procs)
                keyword = did_you_mean(call.name, STATEMENT_KEYWORDS)
                if hint is None and keyword is not None:  # `spectromter (1 m, 1 m)` reads as a call
                    self.r.error_at(call.name_span, f"unknown keyword `{call.name}`", keyword)
                else:
                    self.r.error_at(call.name_span, f"unknown procedure `{call.name}`",
                                    hint or "declare it with `define NAME(…) { … }` before calling it")
            for a in call.args:
                self._value(a, scope, "an argument")
            return state
        b.used = True
        if b.kind != "define":
            self.r.error_at(call.name_span, f"`{call.name}` is a {b.kind}, not a procedure")
            return state
        proc = self.procedures[call.name]
        params = proc.decl.params
        args = [self._value(a, scope, f"argument {i + 1} of `{call.name}`") for i, a in enumerate(call.args)]
        if len(args) != len(params):
            names = ", ".join(p.name for p in params)
            self.r.error_at(call.span, f"`{call.name}` takes {len(params)} argument{'s' if len(params) != 1 else ''} "
                            f"({names}), given {len(args)}",
                            f"declared at {proc.decl.name_span.file}:{proc.decl.name_span.line}")
            return state
        if id(call) in self.recursive_calls or call.name in stack or call.name in self._active:
            return state
        if len(self._active) >= MAX_CALL_DEPTH:
            self.r.error_at(call.name_span, f"procedure calls nested more than {MAX_CALL_DEPTH:,} deep",
                            "call the procedures one after another instead of each from the next (dsl/REFERENCE.md, \"Limits\")")
            return state
        key = (call.name, tuple(args), state, flow, may_fail, self._pos if flow else None)
        memo = self._flow_memo.get(key)
        if memo is not None:
            self._pos = memo[1] if flow else self._pos  # type: ignore[assignment]
            return memo[0]
        inner = proc.scope.inner({p.name: Binding(p.name, "param", v, p.span, False) for p, v in zip(params, args)})
        # the procedures being walked: a set, not `stack + (name,)` (a copy per call was quadratic in a call chain)
        self._active.add(call.name)
        try:
            out = self._walk(proc.decl.body, inner, state, flow=flow, via=via, stack=stack, may_fail=may_fail)
        finally:
            self._active.discard(call.name)
        self._flow_memo[key] = (out, self._pos)
        return out


def _a(noun: str) -> str:
    return ("an " if noun[0] in "aeiou" else "a ") + noun


def _describe(v: Value) -> str:
    if isinstance(v, QVal):
        return _a(v.kind)
    if isinstance(v, PVal):
        return "a point"
    if isinstance(v, RVal):
        return "a rock target"
    return "unknown"


def _span(e: object) -> ast.Span:
    return e.span  # type: ignore[attr-defined]


def _calls_in(actions: tuple[ast.Action, ...]):
    """Every call in a block, nested repeats included (iterative: blocks nest 1000 deep)."""
    todo = list(actions)
    while todo:
        a = todo.pop()
        if isinstance(a.stmt, ast.Call):
            yield a.stmt
        elif isinstance(a.stmt, ast.Repeat):
            todo.extend(a.stmt.body)


def _refs_in(actions: tuple[ast.Action, ...]):
    """Every name reference in a block (for unused-parameter warnings)."""
    todo: list[object] = list(actions)
    while todo:
        n = todo.pop()
        if isinstance(n, ast.Ref):
            yield n
            continue
        if isinstance(n, tuple):
            todo.extend(n)
            continue
        if hasattr(n, "__dataclass_fields__") and not isinstance(n, ast.Span):
            for f in n.__dataclass_fields__:  # type: ignore[attr-defined]
                todo.append(getattr(n, f))
