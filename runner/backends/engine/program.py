"""Assembling one Python module from every loaded POU: the compiled program's record.

The module holds, per STRUCT ``S_<NAME>``, per FUNCTION_BLOCK and PROGRAM a
class ``C_<NAME>`` and a body ``B_<NAME>(s)``, per FUNCTION ``F_<NAME>(...)``,
the generated tables' functions (``tables.py``) among them; native FBs
(``stdlib.py``) are injected under the same names when it runs
(:func:`runner.backends.engine.module.instantiate`).  It is compiled once with
``compile``; the record is what the module cache keeps.
"""

from __future__ import annotations

from codegen.errors import PickarmError
from codegen.st.format import GeneratedTables
from runner.backends.engine import inits
from runner.backends.engine.declarations import Declarations, SourceUnit
from runner.backends.engine.module import MODULE_NAME, IoPoint, ModuleRecord
from runner.backends.engine.names import called_names
from runner.backends.engine.pytext import Emitter, default_code, is_scalar
from runner.backends.engine.statements import PouCompiler
from runner.backends.engine.tables import native_function, table_functions
from runner.backends.engine.types import ArrayType, PouType, StructType, VarDecl
from runner.backends.engine.values import Elementary


def _io_points(program: PouType) -> tuple[IoPoint, ...]:
    points = []
    direction = {"I": "input", "Q": "output", "M": "memory"}
    for var in program.vars.values():
        if var.section == "located":
            if not isinstance(var.type, Elementary):
                raise PickarmError(
                    f"{program.file}:{var.line}: located variable {var.name} "
                    "must have an elementary type"
                )
            assert var.location is not None  # a located variable has its address
            points.append(
                IoPoint(var.name, var.location, var.type.name, direction[var.location[1]])
            )
    return tuple(points)


class ModuleBuilder:
    def __init__(self, decls: Declarations) -> None:
        self.decls = decls
        self.out = Emitter()
        self.done: set[str] = set()
        self.native: dict[str, object] = {}

    # -- classes -----------------------------------------------------------------

    def need_type(self, t) -> None:
        """Emit the classes a type's default value refers to, dependencies first."""
        if isinstance(t, ArrayType):
            self.need_type(t.elem)
        elif isinstance(t, StructType):
            name = f"S_{t.name.upper()}"
            if name in self.done:
                return
            self.done.add(name)
            for member in t.fields.values():
                self.need_type(member.type)
            self._class(name, list(t.fields.values()), PouCompiler(self.decls, None, "<type>"))
        elif isinstance(t, PouType):
            self.need_pou(t)

    def _class(self, name: str, members: list[VarDecl], comp: PouCompiler) -> None:
        out = self.out
        out.origin = None
        slots = "".join(f"{m.key!r}, " for m in members)
        out.line(f"class {name}:")
        out.line(f"    __slots__ = ({slots})")
        out.line("    def __init__(s):")
        out.depth += 2
        if not members:
            out.line("pass")
        for m in members:
            out.origin = f"{comp.path}:{m.line}" if m.line else None
            out.line(f"s.{m.key} = {comp.init_code(m.type, m.init)}")
        out.depth -= 2
        out.line("")

    def need_pou(self, pou: PouType) -> None:
        key = f"P_{pou.key}"
        if key in self.done:
            return
        self.done.add(key)
        if pou.native:
            return
        for var in pou.vars.values():
            self.need_type(var.type)
        if pou.return_type is not None:
            self.need_type(pou.return_type)
        comp = PouCompiler(self.decls, pou, pou.file)
        self._scan_calls(pou)
        if pou.kind == "FUNCTION":
            self._function(pou, comp)
        else:
            # a VAR_TEMP is a local of the body, not a member of the instance
            members = [v for v in pou.vars.values() if v.section != "temp"]
            self._class(f"C_{pou.key}", members, comp)
            self._body(pou, comp)

    def _body(self, pou: PouType, comp: PouCompiler) -> None:
        """``B_<NAME>(s)``: the body of an FB or PROGRAM (``PouCompiler.emit_body``)."""
        out = self.out
        out.origin = None
        out.line(f"def B_{pou.key}(s):")
        out.depth += 1
        comp.emit_body(out)
        out.depth -= 1
        out.line("")

    def _scan_calls(self, pou: PouType) -> None:
        """Emit the FUNCTIONs a body calls before it (they are module globals anyway)."""
        for key in called_names(pou.node.body):
            fn = self.decls.function(key)
            if fn is not None:
                self.need_pou(fn)

    def _function(self, pou: PouType, comp: PouCompiler) -> None:
        out = self.out
        params = pou.params
        out.origin = f"{pou.file}:{getattr(pou.node.meta, 'line', '')}"
        out.line(f"def F_{pou.key}({', '.join(f'v_{p.key}' for p in params)}):")
        out.depth += 1
        for p in params:
            if p.section == "input" and not is_scalar(p.type):
                out.line(f"v_{p.key} = _copy(v_{p.key})")  # C passes arrays/structs by value
        assert pou.return_type is not None  # a FUNCTION returns a value
        body = Emitter()
        body.depth = out.depth
        body.origin = out.origin
        comp.statements(body, pou.node.body)
        body.line(comp.return_text())
        local = [v for v in pou.vars.values() if v.section not in ("input", "in_out")]
        read = inits.needed(body.lines, ["r_", *(f"v_{v.key}" for v in local)])
        if "r_" in read:
            out.line(f"r_ = {default_code(pou.return_type)}")
        for var in local:
            out.origin = f"{pou.file}:{var.line}" if var.line else out.origin
            if f"v_{var.key}" in read:
                out.line(f"v_{var.key} = {comp.init_code(var.type, var.init)}")
        out.lines += body.lines
        out.origins += body.origins
        out.depth -= 1
        out.line("")


# ---------------------------------------------------------------------------


def compile_module(
    units: list[SourceUnit],
    tables: list[tuple[str, GeneratedTables]],
    program_name: str | None = None,
) -> ModuleRecord:
    """Compile every unit, and the generated tables' functions, into one module.

    ``tables`` are the generated files as :mod:`codegen.st.read` read them,
    by path; their functions become Python stores of the values read (:mod:`.tables`).
    """
    decls = Declarations(units)
    table_lines: list[str] = []
    for path, generated in tables:
        for fn in table_functions(generated):
            key = fn.name.upper()
            if key in decls.pou_nodes or key in decls.pous:
                raise PickarmError(f"{path}: {fn.name} is declared twice")
            pou, lines = native_function(decls, fn, path)
            decls.pous[key] = pou
            table_lines += [*lines, ""]
    programs = [k for k, (node, _) in decls.pou_nodes.items() if type(node).__name__ == "Program"]
    if program_name is not None:
        key = program_name.upper()
        if key not in programs:
            raise PickarmError(f"no PROGRAM {program_name} in the sources")
    else:
        if len(programs) != 1:
            raise PickarmError(
                f"expected exactly one PROGRAM in the sources, found "
                f"{len(programs)}{': ' + ', '.join(programs) if programs else ''}"
            )
        key = programs[0]
    program = decls.pou(key)
    # Every POU is compiled, even those the program does not use: an unsupported
    # construct anywhere in plc/ is reported at load, not when first reached.
    builder = ModuleBuilder(decls)
    builder.out.lines += table_lines
    builder.out.origins += [None] * len(table_lines)
    for name in list(decls.type_nodes):
        builder.need_type(decls.named_type(name, "<types>"))
    for name in list(decls.pou_nodes):
        builder.need_pou(decls.pou(name))
    source = "\n".join(builder.out.lines) + "\n"
    native = _native(decls, program, tables, _io_points(program))
    return ModuleRecord(
        program.name,
        key,
        program.file,
        tuple(unit.path for unit in units),
        _io_points(program),
        source,
        tuple(builder.out.origins),
        compile(source, MODULE_NAME, "exec"),
        *native,
    )


def _native(decls: Declarations, program: PouType, tables, io) -> tuple:
    """The record's native part: the C program, or the emitter's refusal."""
    from runner.backends.engine import cemit

    try:
        c = cemit.emit(decls, program, tables, io)
    except PickarmError as exc:
        return ("", cemit.refusal(exc), (), (), "")
    return (c.source, "", c.sites, c.layout, c.program_struct)
