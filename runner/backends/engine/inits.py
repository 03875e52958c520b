"""Which initial stores of a generated body's locals can be read.

matiec sets every VAR_TEMP (and a FUNCTION's locals and result) to its initial
value at every call; the generated Python does the same with one store a
local at the top of the body.  A store that no read can see does nothing, so
the compiler leaves out the store of a local that every path through the body
assigns before it reads it.  The test is made on the Python the body compiled
to, conservatively: a read anywhere in a statement that does not assign the
local on every path through it counts as a read before the assignment, and a
loop's body may run no time at all.
"""

from __future__ import annotations

import ast
import textwrap
from collections.abc import Iterable


def _reads(node: ast.AST, name: str) -> bool:
    return any(
        isinstance(n, ast.Name) and n.id == name and isinstance(n.ctx, ast.Load)
        for n in ast.walk(node)
    )


def _flow(stmts: list[ast.stmt], name: str, assigned: bool) -> tuple[bool, bool]:
    """(may read ``name`` unassigned, assigned on every path that goes on after)."""
    for stmt in stmts:
        if assigned:
            return False, True
        if isinstance(stmt, ast.Assign):
            if _reads(stmt, name):  # the value, or a target's subscript or base
                return True, False
            assigned = any(isinstance(t, ast.Name) and t.id == name for t in stmt.targets)
        elif isinstance(stmt, ast.If):
            if _reads(stmt.test, name):
                return True, False
            read_body, in_body = _flow(stmt.body, name, False)
            read_else, in_else = _flow(stmt.orelse, name, False)
            if read_body or read_else:
                return True, False
            assigned = in_body and in_else
        elif isinstance(stmt, ast.While):
            if _reads(stmt.test, name) or _flow(stmt.body, name, False)[0]:
                return True, False
            if stmt.orelse and _reads(ast.Module(stmt.orelse, []), name):
                return True, False
        elif isinstance(stmt, (ast.Break, ast.Continue)):
            return False, True  # this path goes on elsewhere: checked there
        elif isinstance(stmt, ast.Return):
            return (stmt.value is not None and _reads(stmt.value, name)), True
        elif isinstance(stmt, ast.Pass):
            continue
        elif _reads(stmt, name):  # anything else: an expression, a call
            return True, False
        elif any(isinstance(n, (ast.Name)) and n.id == name for n in ast.walk(stmt)):
            return True, False  # a store in a form not followed here: keep the init
    return False, assigned


def needed(body_lines: Iterable[str], names: Iterable[str]) -> set[str]:
    """Of ``names``, the locals whose initial store a read of ``body_lines``
    (the statements after the stores, at any one indentation) may see."""
    text = textwrap.indent(textwrap.dedent("\n".join(body_lines)), "    ")
    tree = ast.parse("def body():\n" + text + "\n    pass\n")
    fn = tree.body[0]
    assert isinstance(fn, ast.FunctionDef)  # the wrapper just written
    return {name for name in names if _flow(fn.body, name, False)[0]}
