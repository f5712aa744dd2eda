"""Stage 4 of the compiler: the checked mission -> the command queue.

``define``, ``repeat``, ``path``, ``return to lander`` and ``use`` do not
survive: procedures are expanded at each call (arguments substituted),
``repeat N`` copies its body N times, ``path`` becomes successive ``goto``
commands, ``return to lander`` a ``goto`` to the lander's approach point.
A fault policy written on a call or a ``repeat`` is the policy of every
command inside it that has none of its own.  Commands from a procedure
record the call sites they came through (``via``).

Runs only on a mission without errors; its input is trusted.
"""

from __future__ import annotations

import math

from dsl import ast
from dsl.check import (
    ANY, DEFAULT_BURY_DEPTH, DEFAULT_TOLERANCE, Binding, Checked, PVal, QVal, RVal, Scope, exact_whole, to_si,
)
from rocky7 import commands as cq

MAX_COMMANDS = 250_000  # a mission that expands to more is refused (see dsl/REFERENCE.md)
MAX_CALL_RECORDS = 1_000_000  # call sites recorded in the queue's `via` lists, all commands together


class TooManyCommands(Exception):
    def __init__(self, span: ast.Span, count: int, what: str = "commands") -> None:
        super().__init__(count)
        self.span, self.count, self.what = span, count, what


def count_commands(checked: Checked) -> None:
    """Raise :class:`TooManyCommands` before expanding a mission past :data:`MAX_COMMANDS` commands
    or :data:`MAX_CALL_RECORDS` call-site records (a command made inside N nested calls records N):
    the queue's size is known before any of it is built."""
    memo: dict[str, tuple[int, int]] = {}

    def block(actions: tuple[ast.Action, ...]) -> tuple[int, int]:
        n = v = 0
        for a in actions:
            dn, dv = one(a.stmt)
            n, v = n + dn, v + dv
        return n, v

    def one(st: ast.Simple) -> tuple[int, int]:
        """(commands, call-site records below this statement, counted from here)."""
        if isinstance(st, ast.Path):
            return len(st.points), 0
        if isinstance(st, ast.Repeat):
            k = exact_whole(st.count.text) or 1
            n, v = block(st.body)
            return k * n, k * v
        if isinstance(st, ast.Call):
            if st.name not in memo:
                memo[st.name] = (0, 0)  # (recursion was refused by the checker)
                n, v = block(checked.procedures[st.name].decl.body)
                memo[st.name] = (n, v + n)  # every command inside records this call too
            return memo[st.name]
        return 1, 0

    total = records = 0
    for a in checked.actions:
        n, v = one(a.stmt)
        total, records = total + n, records + v
        if total > MAX_COMMANDS:
            raise TooManyCommands(a.span, total)
        if records > MAX_CALL_RECORDS:
            raise TooManyCommands(a.span, records, "call-site records")


class Lowerer:
    def __init__(self, checked: Checked) -> None:
        self.c = checked
        self.s = checked.settings
        self.out: list[tuple[cq.Params, cq.FaultPolicy, ast.Span, tuple[ast.Span, ...]]] = []

    def run(self, title: str, source: str) -> cq.CommandQueue:
        for a in self.c.actions:
            self._block((a,), self.c.scope_at[id(a)], None, ())
        s = self.s
        settings = cq.Settings(
            site_width=s.site_width, site_length=s.site_length, terrain=s.terrain, seed=s.seed,
            lander=s.lander, start=s.start, start_heading=s.start_heading, local_time=s.local_time,
            budget_time=s.budget_time, budget_energy=s.budget_energy,
        )
        cmds = tuple(
            cq.Command(i + 1, params, policy, _src(span), tuple(_src(v) for v in via))
            for i, (params, policy, span, via) in enumerate(self.out)
        )
        return cq.CommandQueue(title, source, settings, cmds)

    # ---- values (trusted: the checker accepted them) ----------------------------------------
    def _value(self, e: ast.Expr, scope: Scope):
        if isinstance(e, ast.Quantity):
            assert e.unit is not None
            return QVal("", to_si(e.value, e.unit))
        if isinstance(e, ast.Ref):
            b: Binding | None = scope.lookup(e.name)
            assert b is not None and b.value is not None and b.value is not ANY, e
            return b.value
        if isinstance(e, ast.LanderRef):
            return PVal(self.s.lander[0], self.s.lander[1], "lander")
        if isinstance(e, ast.PointLit):
            x, y = self._coords(e, scope)
            return PVal(x, y)
        assert isinstance(e, ast.Offset)
        base = self._value(e.base, scope)
        dx, dy = self._coords(e.delta, scope)
        return PVal(base.x + dx, base.y + dy)

    def _coords(self, p: ast.PointLit, scope: Scope) -> tuple[float, float]:
        if p.unit is not None:
            return (to_si(p.x.value, p.unit), to_si(p.y.value, p.unit))  # type: ignore[union-attr]
        return (self._value(p.x, scope).si, self._value(p.y, scope).si)

    def _si(self, e: ast.Expr | None, scope: Scope, default: float) -> float:
        return default if e is None else self._value(e, scope).si

    def _target(self, e: ast.Expr, scope: Scope) -> cq.Target:
        v = self._value(e, scope)
        if isinstance(v, RVal):
            return cq.RockTarget(v.name, v.near_x, v.near_y, v.within)
        return cq.PointTarget(v.x, v.y, v.name)

    # ---- actions --------------------------------------------------------------------------------
    def _emit(self, params: cq.Params, policy: cq.FaultPolicy, span: ast.Span, via: tuple[ast.Span, ...]) -> None:
        self.out.append((params, policy, span, via))

    def _block(self, actions: tuple[ast.Action, ...], scope: Scope, inherited: cq.FaultPolicy | None,
               via: tuple[ast.Span, ...]) -> None:
        for a in actions:
            policy = inherited
            if a.policy is not None:
                retries = (exact_whole(a.policy.retries.text) or 0) if a.policy.retries is not None else 0
                policy = cq.FaultPolicy(a.policy.kind, retries)
            self._action(a.stmt, scope, policy, via)

    def _action(self, st: ast.Simple, scope: Scope, inherited: cq.FaultPolicy | None,
                via: tuple[ast.Span, ...]) -> None:
        pol = inherited or cq.FaultPolicy()
        emit = lambda params: self._emit(params, pol, st.span, via)  # noqa: E731
        if isinstance(st, ast.Goto):
            emit(cq.Goto(self._target(st.point, scope), self._si(st.within, scope, DEFAULT_TOLERANCE)))
        elif isinstance(st, ast.Path):
            tol = self._si(st.within, scope, DEFAULT_TOLERANCE)
            for p in st.points:
                self._emit(cq.Goto(self._target(p, scope), tol), pol, _span_of(p, st.span), via)
        elif isinstance(st, ast.Face):
            emit(cq.Turn(face=self._target(st.point, scope)))
        elif isinstance(st, ast.TurnTo):
            h = self._value(st.heading, scope).si
            emit(cq.Turn(heading=math.remainder(h, 2 * math.pi)))
        elif isinstance(st, ast.Localize):
            emit(cq.Localize())
        elif isinstance(st, ast.Image):
            emit(cq.Image(st.kind, self._target(st.at, scope) if st.at is not None else None))
        elif isinstance(st, ast.CalibrateSpectrometer):
            emit(cq.CalibrateSpectrometer())
        elif isinstance(st, ast.Spectrometer):
            target = self._target(st.target, scope)
            approach = st.approach or ("side" if isinstance(target, cq.RockTarget) else "down")
            emit(cq.Spectrometer(target, approach))
        elif isinstance(st, ast.Laser):
            emit(cq.Laser(self._target(st.target, scope)))
        elif isinstance(st, ast.Dig):
            emit(cq.Dig(self._target(st.target, scope), self._value(st.depth, scope).si))
        elif isinstance(st, ast.DumpSample):
            emit(cq.Dump())
        elif isinstance(st, ast.BurySeismometer):
            at = self._target(st.at, scope)
            assert isinstance(at, cq.PointTarget)
            emit(cq.BurySeismometer(at, self._si(st.depth, scope, DEFAULT_BURY_DEPTH)))
        elif isinstance(st, ast.ReturnToLander):
            x, y = self.s.lander_approach()
            emit(cq.Goto(cq.PointTarget(x, y, "lander"), self._si(st.within, scope, DEFAULT_TOLERANCE)))
        elif isinstance(st, ast.PanelTrackSun):
            emit(cq.Panel("track"))
        elif isinstance(st, ast.PanelTilt):
            emit(cq.Panel("tilt", self._value(st.angle, scope).si))
        elif isinstance(st, ast.Wait):
            emit(cq.Wait(self._value(st.duration, scope).si))
        elif isinstance(st, ast.Repeat):
            start = len(self.out)
            self._block(st.body, scope, inherited, via)
            body = self.out[start:]
            self.out.extend(body * ((exact_whole(st.count.text) or 1) - 1))
        elif isinstance(st, ast.Call):
            proc = self.c.procedures[st.name]
            inner = proc.scope.inner({p.name: Binding(p.name, "param", self._value(a, scope), p.span, False)
                                      for p, a in zip(proc.decl.params, st.args)})
            self._block(proc.decl.body, inner, inherited, via + (st.span,))
        else:  # pragma: no cover - the grammar has no other statement
            raise AssertionError(st)


def _span_of(e: object, default: ast.Span) -> ast.Span:
    return getattr(e, "span", default)


def _src(span: ast.Span) -> cq.SourceSpan:
    return cq.SourceSpan(span.file, span.line, span.column)
