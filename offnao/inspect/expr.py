"""Break expressions for the stepper, e.g. ``state == "defend" and ball.distance_mm < 1000``.

A small, safe evaluator over Python's expression syntax: comparisons, and/or/not,
arithmetic, constants, names and attribute access on the tick's namespace, and the
functions abs/min/max/round. Nothing else: no calls of other functions, no subscripts
of arbitrary objects, no dunder attributes. (The expression is the user's, never the log's.)
"""

from __future__ import annotations

import ast
import math
import operator
from types import SimpleNamespace
from typing import Any, Optional

from offnao.errors import printable
from replay.core.outputs import TickResult

_BIN = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
        ast.Mod: operator.mod, ast.Pow: operator.pow, ast.FloorDiv: operator.floordiv}
_CMP = {ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt, ast.LtE: operator.le,
        ast.Gt: operator.gt, ast.GtE: operator.ge, ast.In: lambda a, b: a in b,
        ast.NotIn: lambda a, b: a not in b, ast.Is: operator.is_, ast.IsNot: operator.is_not}
_FUNCS = {"abs": abs, "min": min, "max": max, "round": round, "hypot": math.hypot}


class ExprError(ValueError):
    pass


MAX_EXPR = 10_000   # characters: a break expression is a line a person types


class Expr:
    def __init__(self, text: str) -> None:
        self.text = text
        if len(text) > MAX_EXPR:
            raise ExprError(f"expression of {len(text)} characters (at most {MAX_EXPR})")
        try:
            self.tree = ast.parse(text, mode="eval").body
            self._check(self.tree)
        except SyntaxError as e:
            raise ExprError(f"cannot parse {printable(text, 80)}: {e.msg}") from None
        except (ValueError, MemoryError, RecursionError) as e:   # NUL bytes, surrogates, nesting
            if isinstance(e, ExprError):
                raise
            raise ExprError(f"cannot parse {printable(text, 80)}: {type(e).__name__}") from None

    def _check(self, node: ast.AST) -> None:
        ok = (ast.BoolOp, ast.And, ast.Or, ast.UnaryOp, ast.Not, ast.USub, ast.UAdd, ast.BinOp,
              ast.Compare, ast.Name, ast.Load, ast.Attribute, ast.Constant, ast.Call, ast.Tuple,
              ast.List) + tuple(_BIN) + tuple(_CMP)
        for n in ast.walk(node):
            if not isinstance(n, ok):
                raise ExprError(f"{type(n).__name__} is not allowed in a break expression")
            if isinstance(n, ast.Attribute) and n.attr.startswith("_"):
                raise ExprError(f"attribute {n.attr!r} is not allowed")
            if isinstance(n, ast.Call) and not (isinstance(n.func, ast.Name) and n.func.id in _FUNCS):
                raise ExprError("only abs, min, max, round and hypot may be called")

    def __call__(self, ns: dict[str, Any]) -> bool:
        try:
            return bool(self._eval(self.tree, ns))
        except (TypeError, AttributeError, KeyError, ArithmeticError, ValueError, MemoryError, RecursionError) as e:
            raise ExprError(f"{self.text!r}: {type(e).__name__}: {e}") from None

    def _eval(self, n: ast.AST, ns: dict[str, Any]) -> Any:
        if isinstance(n, ast.Constant):
            return n.value
        if isinstance(n, ast.Name):
            if n.id in ns:
                return ns[n.id]
            raise ExprError(f"unknown name {n.id!r} (known: {', '.join(sorted(ns))})")
        if isinstance(n, ast.Attribute):
            base = self._eval(n.value, ns)
            if base is None:
                return None
            return getattr(base, n.attr)
        if isinstance(n, ast.BoolOp):
            vals = (self._eval(v, ns) for v in n.values)
            return all(vals) if isinstance(n.op, ast.And) else any(vals)
        if isinstance(n, ast.UnaryOp):
            v = self._eval(n.operand, ns)
            return (not v) if isinstance(n.op, ast.Not) else (-v if isinstance(n.op, ast.USub) else +v)
        if isinstance(n, ast.BinOp):
            left, right = self._eval(n.left, ns), self._eval(n.right, ns)
            if left is None or right is None:   # a missing value (no prev at the first tick):
                return None                     # missing; any comparison with it is false
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (left, right)):
                if not (isinstance(n.op, ast.Add) and isinstance(left, str) and isinstance(right, str)):
                    raise ExprError(f"arithmetic needs numbers, not {type(left).__name__} and "
                                    f"{type(right).__name__}")
            if isinstance(n.op, ast.Pow):  # floats: an overflow raises instead of a huge int
                left, right = float(left), float(right)
            return _BIN[type(n.op)](left, right)
        if isinstance(n, ast.Compare):
            left = self._eval(n.left, ns)
            for op, c in zip(n.ops, n.comparators):
                right = self._eval(c, ns)
                if left is None or right is None:
                    if not isinstance(op, (ast.Eq, ast.NotEq, ast.Is, ast.IsNot)):
                        return False
                if not _CMP[type(op)](left, right):
                    return False
                left = right
            return True
        if isinstance(n, ast.Call):
            return _FUNCS[n.func.id](*(self._eval(a, ns) for a in n.args))
        if isinstance(n, (ast.Tuple, ast.List)):
            return tuple(self._eval(e, ns) for e in n.elts)
        raise ExprError(f"{type(n).__name__} is not allowed")


def namespace(res: TickResult, prev: Optional[TickResult] = None) -> dict[str, Any]:
    """The names a break expression sees for one tick (``prev``: the robot's previous tick)."""
    b = res.outputs.ball
    d = res.outputs.decision
    ball = SimpleNamespace(**{k: getattr(b, k) for k in b.__struct_fields__},
                           distance_mm=math.hypot(b.x_mm, b.y_mm),
                           speed_mm_s=math.hypot(b.vx_mm_s, b.vy_mm_s))
    ns = {
        "frame": res.frame, "time": res.time_ns / 1e9, "robot": res.robot,
        "ball": ball, "mode": b.mode, "weight": b.weight, "w": b.weight,
        "vision": res.tick.vision, "seen": res.tick.vision.seen,
        "team": res.outputs.team_ball, "pose": res.tick.pose,
        "stance": res.tick.motion.stance if res.tick.motion else None,
        "game": res.tick.game, "decision": d,
        "state": d.state if d else None, "action": d.action if d else None,
        "reason": d.reason if d else None, "region": d.region if d else None,
        "why_not": d.why_not if d else None,
        "truth": res.truth_ball,
    }
    ns["prev"] = SimpleNamespace(**{k: v for k, v in namespace(prev).items() if k != "prev"}) if prev else None
    return ns
