"""A reader of the one fixed format of the generated tables (``pickarm st``).

``plc/generated/pa_tables.st`` holds FUNCTIONs whose bodies only assign
literals to members of their VAR_IN_OUT records (docs/architecture.md,
"Generated ST").  At 100+ sections that is thousands of statements, far too
many for blark in reasonable time, so this reader takes exactly that format
and nothing else; any other line is refused with its file and line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from codegen.errors import PickarmError

_IDENT = r"[A-Za-z][A-Za-z0-9_]*"
_HEAD = re.compile(rf"^FUNCTION\s+({_IDENT})\s*:\s*({_IDENT})\s*$", re.I)
_DECL = re.compile(rf"^({_IDENT})\s*:\s*({_IDENT})\s*;$")
_ASSIGN = re.compile(rf"^({_IDENT})((?:\.{_IDENT})*)\s*(?:\[\s*(-?\d+)\s*\])?\s*:=\s*(.+?)$")
_LITERAL = re.compile(r"^(TRUE|FALSE|[+-]?\d+(?:_\d+)*(?:\.\d+(?:_\d+)*)?(?:[eE][+-]?\d+)?)$", re.I)


@dataclass(frozen=True)
class TableAssignment:
    """``Root.Member[index] := literal`` at ``line``."""

    line: int
    root: str
    members: tuple[str, ...]
    index: int | None
    literal: str


@dataclass
class TableFunction:
    name: str
    return_type: str
    line: int
    in_out: list[tuple[str, str]] = field(default_factory=list)  # (name, type name)
    assignments: list[TableAssignment] = field(default_factory=list)


def _strip_comments(text: str, path: str) -> str:
    """Blank out ``(* *)`` comments, keeping line numbers."""
    out, i = [], 0
    while True:
        start = text.find("(*", i)
        if start < 0:
            out.append(text[i:])
            return "".join(out)
        end = text.find("*)", start + 2)
        if end < 0:
            line = text.count("\n", 0, start) + 1
            raise PickarmError(f"{path}:{line}: unterminated comment")
        out.append(text[i:start])
        out.append(re.sub(r"[^\n]", " ", text[start:end + 2]))
        i = end + 2


def read_tables(text: str, path: str) -> list[TableFunction]:
    """The functions of a generated table file; PickarmError names a bad line."""
    functions: list[TableFunction] = []
    current: TableFunction | None = None
    state = "outside"
    for lineno, raw in enumerate(_strip_comments(text, path).splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue

        def bad(what: str) -> PickarmError:
            return PickarmError(f"{path}:{lineno}: unsupported {what} in a generated table file")

        if state == "outside":
            m = _HEAD.match(line)
            if not m:
                raise bad(f"line {line[:40]!r} (expected FUNCTION)")
            current = TableFunction(m.group(1), m.group(2), lineno)
            state = "header"
        elif state == "header":
            if line.upper() != "VAR_IN_OUT":
                raise bad(f"line {line[:40]!r} (expected VAR_IN_OUT)")
            state = "decls"
        elif state == "decls":
            if line.upper() == "END_VAR":
                state = "body"
                continue
            m = _DECL.match(line)
            if not m:
                raise bad(f"declaration {line[:40]!r}")
            current.in_out.append((m.group(1), m.group(2)))
        else:
            if line.upper() in ("END_FUNCTION", "END_FUNCTION;"):
                functions.append(current)
                current, state = None, "outside"
                continue
            for stmt in line.split(";"):
                stmt = stmt.strip()
                if not stmt:
                    continue
                m = _ASSIGN.match(stmt)
                if not m or not _LITERAL.match(m.group(4).strip()):
                    raise bad(f"statement {stmt[:40]!r}")
                members = tuple(p for p in m.group(2).split(".") if p)
                index = int(m.group(3)) if m.group(3) is not None else None
                current.assignments.append(TableAssignment(
                    lineno, m.group(1), members, index, m.group(4).strip()))
            if not line.endswith(";"):
                raise bad("statement without ';'")
    if state != "outside":
        raise PickarmError(f"{path}: FUNCTION {current.name} has no END_FUNCTION")
    return functions


#: The first line `pickarm st` writes (codegen/st.py).
_GENERATED_HEADER = re.compile(r"\(\* pickarm \S+ \| config sha256 [0-9a-f]{64} \|")


def is_generated_table_file(path: Path, text: str) -> bool:
    """A file under a ``generated`` directory, or one that starts with the
    generator's header, is read by this reader, not by blark."""
    return Path(path).parent.name == "generated" or bool(_GENERATED_HEADER.match(text))
