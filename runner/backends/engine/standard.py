"""The type-generic standard functions (MAX, MIN, LIMIT, ABS, SEL, SQRT, MOVE)
as Python text: ``handler(compiler, node, args) -> Expr``.

MAX/MIN of two and LIMIT with simple bounds are written out inline (a call of
the runtime's helper costs more than its work); the rest call the helpers of
:mod:`runner.backends.engine.runtime`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from runner.backends.engine.pytext import (
    BOOL,
    Expr,
    f32_text,
    once,
    simple,
    wrapped,
)
from runner.backends.engine.values import (
    INT_LITERAL,
    REAL_LITERAL,
    Elementary,
)

if TYPE_CHECKING:
    from runner.backends.engine.expressions import ExpressionCompiler as PouCompiler


def numeric_common(c: PouCompiler, node, args: list[Expr], name: str) -> Elementary:
    """The parameter type of a generic standard function: that of its typed
    arguments (matiec picks e.g. MAX__REAL__REAL and casts the literals)."""
    if not args:
        raise c.fail(node, f"{name} needs arguments")
    typed = [a.type for a in args if a.type not in (INT_LITERAL, REAL_LITERAL)]
    if not typed:
        if any(a.type is REAL_LITERAL for a in args):
            return REAL_LITERAL  # stays an untyped double until stored
        raise c.fail(node, f"{name} of literals only: give one a type")
    t = typed[0]
    for other in typed[1:]:
        if (
            not (isinstance(other, Elementary) and isinstance(t, Elementary))
            or other.name != t.name
        ):
            raise c.fail(node, f"type mismatch in {name}: {t} and {other}")
    if not isinstance(t, Elementary):
        raise c.fail(node, f"{name} cannot take {t}")
    return t


def _extreme(name: str, helper: str) -> Callable:
    def handler(c: PouCompiler, node, args: list[Expr]) -> Expr:
        if len(args) < 2:
            raise c.fail(node, f"{name} needs at least two arguments")
        t = numeric_common(c, node, args, name)
        conv = [c.convert(a, t, node, "pass") for a in args]
        if t.kind != "time" and len(conv) == 2:
            # runtime._max/_min of two, inline: op1 = tmp if op1 < tmp else op1
            (a, a2), (b, b2) = once(c, conv[0]), once(c, conv[1])
            return Expr(f"({b2} if {a} {'<' if helper == 'max' else '>'} {b} else {a2})", t)
        prefix = "_t" if t.kind == "time" else "_"
        return Expr(f"{prefix}{helper}({', '.join(conv)})", t)

    return handler


def _limit(c: PouCompiler, node, args: list[Expr]) -> Expr:
    if len(args) != 3:
        raise c.fail(node, "LIMIT needs (MN, IN, MX)")
    t = numeric_common(c, node, args, "LIMIT")
    conv = [c.convert(a, t, node, "pass") for a in args]
    mn, x, mx = conv
    if t.kind != "time" and simple(mn) and simple(mx):
        # runtime._limit inline; IN is evaluated before MN, which has no effects
        first, again = once(c, x)
        return Expr(f"(({again} if {again} < {mx} else {mx}) if {first} > {mn} else {mn})", t)
    prefix = "_t" if t.kind == "time" else "_"
    return Expr(f"{prefix}limit({', '.join(conv)})", t)


def _abs(c: PouCompiler, node, args: list[Expr]) -> Expr:
    if len(args) != 1:
        raise c.fail(node, "ABS needs one argument")
    t = numeric_common(c, node, args, "ABS")
    a = c.convert(args[0], t, node, "pass")
    if t.kind == "real" or not t.signed:
        return Expr(f"abs({a})" if t.kind == "real" else a, t)
    return Expr(wrapped(t, f"abs({a})"), t)


def _sel(c: PouCompiler, node, args: list[Expr]) -> Expr:
    if len(args) != 3:
        raise c.fail(node, "SEL needs (G, IN0, IN1)")
    g = c.convert(args[0], BOOL, node, "pass")
    t = numeric_common(c, node, args[1:], "SEL") if args[1].type is not BOOL else BOOL
    a, b = (c.convert(x, t, node, "pass") for x in args[1:])
    return Expr(f"({b} if {g} else {a})", t)


def _sqrt(c: PouCompiler, node, args: list[Expr]) -> Expr:
    if len(args) != 1:
        raise c.fail(node, "SQRT needs one argument")
    t = numeric_common(c, node, args, "SQRT")
    if t.kind != "real":
        raise c.fail(node, "SQRT needs REAL or LREAL")
    a = c.convert(args[0], t, node, "pass")
    # runtime._sqrt inline: NaN below zero (and for NaN), math.sqrt otherwise
    tmp = c.temp()
    root = f"(_msqrt({tmp}) if ({tmp} := {a}) >= 0.0 else _nan)"
    return Expr(f32_text(root) if t.bits == 32 else root, t)


def _move(c: PouCompiler, node, args: list[Expr]) -> Expr:
    if len(args) != 1:
        raise c.fail(node, "MOVE needs one argument")
    return args[0]


STANDARD: dict[str, Callable] = {
    "MAX": _extreme("MAX", "max"),
    "MIN": _extreme("MIN", "min"),
    "LIMIT": _limit,
    "ABS": _abs,
    "SEL": _sel,
    "SQRT": _sqrt,
    "MOVE": _move,
}
