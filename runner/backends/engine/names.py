"""What a body's statements name: the ST trees walked for the compiler's choices.

Which variables an FB or PROGRAM body binds to Python locals, which FUNCTIONs a
body calls (emitted before it), and whether a body has a RETURN (a body with
one is called, never written out in its caller: ``return`` would leave the
caller).
"""

from __future__ import annotations

from runner.backends.engine.pytext import is_scalar
from runner.backends.engine.types import PouType

#: An aggregate used only inside nested statements is bound to a local when
#: named at least this often: a local costs one load on every call, taken or not.
NESTED_USES = 4


def local_variables(pou: PouType) -> frozenset[str]:
    """The variables of an FB or PROGRAM body bound to Python locals: the arrays,
    structures and FB instances that a top-level statement names, or that the
    body names NESTED_USES times or more.  The body never rebinds an aggregate
    (a store into one copies in place; only a caller binds a VAR_IN_OUT), so the
    local is the attribute's object for the whole call and needs no store back.
    Scalars stay attributes: measured, loading them on entry and storing them
    on exit costs more than their accesses save.  (A VAR_TEMP is a local anyway.)"""
    uses = _name_uses(pou.node.body)
    return frozenset(
        v.key
        for v in pou.vars.values()
        if not is_scalar(v.type)
        and v.section != "temp"
        and v.key in uses
        and (uses[v.key][1] or uses[v.key][0] >= NESTED_USES)
    )


def _name_uses(body) -> dict[str, tuple[int, bool]]:
    """Per simple name under a body (upper-cased): how often it occurs, and
    whether it occurs outside the statement lists nested in the top-level
    statements (in the part every call evaluates, such as an IF's condition)."""
    # start-up: blark only where the engine parses or reads its trees
    from blark import transform as tf

    uses: dict[str, tuple[int, bool]] = {}

    def walk(obj, top: bool, depth: int = 0) -> None:
        if depth > 200:
            return
        if isinstance(obj, tf.SimpleVariable):
            key = str(obj.name).upper()
            count, seen_top = uses.get(key, (0, False))
            uses[key] = (count + 1, seen_top or top)
        if isinstance(obj, tf.StatementList):
            top = False
        if isinstance(obj, list):
            for x in obj:
                walk(x, top, depth + 1)
        elif hasattr(obj, "__dataclass_fields__"):
            for name in obj.__dataclass_fields__:
                if name != "meta":
                    walk(getattr(obj, name), top, depth + 1)

    for stmt in body.statements if body is not None else []:
        walk(stmt, True)
    return uses


def called_names(node) -> set[str]:
    """Names of everything called anywhere under a blark node."""
    # start-up: blark only where the engine parses or reads its trees
    from blark import transform as tf

    found: set[str] = set()

    def walk(obj, depth=0):
        if depth > 200:
            return
        if isinstance(obj, tf.FunctionCall) and isinstance(obj.name, tf.SimpleVariable):
            found.add(str(obj.name.name).upper())
        if isinstance(obj, list):
            for x in obj:
                walk(x, depth + 1)
        elif hasattr(obj, "__dataclass_fields__"):
            for name in obj.__dataclass_fields__:
                if name != "meta":
                    walk(getattr(obj, name), depth + 1)

    walk(node)
    return found


def has_return(node) -> bool:
    """True when a RETURN statement occurs anywhere under a blark node."""
    # start-up: blark only where the engine parses or reads its trees
    from blark import transform as tf

    def walk(obj, depth=0) -> bool:
        if depth > 200:
            return True  # too deep to tell: as if it had one
        if isinstance(obj, tf.ReturnStatement):
            return True
        if isinstance(obj, list):
            return any(walk(x, depth + 1) for x in obj)
        if hasattr(obj, "__dataclass_fields__"):
            return any(
                walk(getattr(obj, name), depth + 1)
                for name in obj.__dataclass_fields__
                if name != "meta"
            )
        return False

    return walk(node)
