"""Python text of ST values: what the compilers of expressions and statements share.

An :class:`Expr` is a compiled expression (Python text and its C-level type);
the helpers here build the text of zero values, of C's wrapping on store, of
literals folded at compile time, and the :class:`Emitter` that collects the
indented lines of the generated module with the ST file:line of each.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from runner.backends.engine.types import (
    ArrayType,
    EnumType,
    PouType,
    StructType,
    Type,
)
from runner.backends.engine.values import (
    ELEMENTARY,
    F32_TEMPLATE,
    Elementary,
    wrap,
    wrapper_source,
)
from runner.backends.engine.values import f32 as _f32_const

if TYPE_CHECKING:
    from runner.backends.engine.expressions import ExpressionCompiler

BOOL = ELEMENTARY["BOOL"]
TIME = ELEMENTARY["TIME"]


@dataclass
class Expr:
    """A compiled expression: Python text, its C-level type, and whether the
    value is already representable in that type (no wrap/round needed on store)."""

    code: str
    type: Any
    clean: bool = True
    # For ``x = c1 OR x = c2 ...`` (x a variable, c integer literals): (x, labels),
    # so that the OR becomes one ``x in (c1, c2)``.
    members_of: tuple[str, tuple[str, ...]] | None = None


# ---------------------------------------------------------------------------
# Code generation


def wrapped(t: Elementary, text: str) -> str:
    """``text`` stored into ``t``, a type whose every operation wraps."""
    source = wrapper_source(t)
    assert source is not None  # wraps_each_operation(t)
    return source.format(text)


def default_code(t: Type) -> str:
    """Python text building the zero value of ``t``."""
    if isinstance(t, Elementary):
        return {"bool": "False", "real": "0.0", "time": "(0, 0)"}.get(t.kind, "0")
    if isinstance(t, EnumType):
        return "0"
    if isinstance(t, ArrayType):
        elem = default_code(t.elem)
        if isinstance(t.elem, (Elementary, EnumType)):
            return f"[{elem}] * {t.length}"
        return f"[{elem} for _ in range({t.length})]"
    if isinstance(t, StructType):
        return f"S_{t.name.upper()}()"
    if isinstance(t, PouType):
        return f"C_{t.key}()"
    raise AssertionError(t)


def is_scalar(t: Type) -> bool:
    return isinstance(t, (Elementary, EnumType))


def flat_members(t: Type) -> list[str] | None:
    """The member keys of a structure whose members are all elementary or
    enumerations, in declaration order; None for any other type."""
    if isinstance(t, StructType) and all(is_scalar(m.type) for m in t.fields.values()):
        return list(t.fields)
    return None


class Emitter:
    """Indented Python lines."""

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.origins: list[str | None] = []  # the ST file:line each Python line came from
        self.depth = 0
        self.origin: str | None = None

    def line(self, text: str) -> None:
        self.lines.append("    " * self.depth + text)
        self.origins.append(self.origin)


def f32_text(code: str) -> str:
    """``code`` rounded to float32 (values.F32_TEMPLATE)."""
    return F32_TEMPLATE.format(code)


def _is_cell(node: ast.expr) -> bool:
    return isinstance(node, ast.Name) and node.id == "_F32"


def _is_zero(node: ast.expr) -> bool:
    return isinstance(node, ast.Constant) and type(node.value) is int and node.value == 0


def f32_operand(code: str) -> str | None:
    """``X`` when ``code`` is exactly one rounding ``f32_text(X)``, else None."""
    if not code.startswith("(_si(_F32, 0, ") and not code.startswith("((_si(_F32, 0, "):
        return None
    expr = ast.parse(code, mode="eval").body
    if not (isinstance(expr, ast.BoolOp) and isinstance(expr.op, ast.Or) and len(expr.values) == 2):
        return None
    call, read = expr.values
    if (
        isinstance(call, ast.Call)
        and isinstance(call.func, ast.Name)
        and call.func.id == "_si"
        and len(call.args) == 3
        and not call.keywords
        and _is_cell(call.args[0])
        and _is_zero(call.args[1])
        and isinstance(read, ast.Subscript)
        and _is_cell(read.value)
        and _is_zero(read.slice)
    ):
        return ast.get_source_segment(code, call.args[2])
    return None


def is_int_literal(code: str) -> bool:
    try:
        value = ast.literal_eval(code)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return False
    return type(value) is int


def is_literal(code: str) -> bool:
    try:
        ast.literal_eval(code)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return False
    return True


def fold_constant(code: str, target: Elementary) -> str | None:
    """The stored value of a literal, computed now rather than at every scan."""
    try:
        value = ast.literal_eval(code)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    if target.kind in ("int", "bits") and isinstance(value, int):
        return repr(wrap(value, target.bits, target.signed and target.kind == "int"))
    if target.kind == "real":
        return repr(_f32_const(float(value)) if target.bits == 32 else float(value))
    return None


SIMPLE_NAME = re.compile(r"[A-Za-z_][A-Za-z_0-9]*(\.[A-Za-z_][A-Za-z_0-9]*)*")


def simple(code: str) -> bool:
    """A variable, a member or a literal: free of effects, cheap to evaluate twice."""
    return SIMPLE_NAME.fullmatch(code) is not None or is_literal(code)


def once(c: ExpressionCompiler, code: str) -> tuple[str, str]:
    """(first use, later uses) of an operand: a walrus-bound temporary unless simple."""
    if simple(code):
        return code, code
    tmp = c.temp()
    return f"({tmp} := {code})", tmp
