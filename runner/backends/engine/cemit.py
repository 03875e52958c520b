"""Compiling the loaded ST to C: the engine's native program.

The C written here has the semantics of the Python the engine compiles from
the same typed trees (:mod:`.expressions`, :mod:`.statements`, whose checks
have already passed when this runs): integers are computed in ``int64_t``
(the Python engine's integers are unbounded, and no expression of plc/ leaves
64 bits) and stored with a cast into their C type (a wrap, gcc's conversion
being modular; the library is built with ``-fwrapv``), the 32- and 64-bit
types wrapping after every operation as C computes in them; a REAL is a C
``float`` and an operation between two of them rounds at once, while one
with an untyped real literal (a C ``double``) is computed in double and
rounded when stored, as :mod:`.values` explains; the library is built
without contraction or fast math (:data:`.native_lib.CFLAGS`).  Integer division by zero
and an array index out of range are run-time faults: the scan stops
(``longjmp``) with a fault code, the site's ST file:line and the index, and
the backend raises the ScanFault the Python engine raises
(:mod:`.native_lib`).

What the emitter does not support is refused with a reason
(:class:`Refused`): 64-bit unsigned integers, arrays passed by value or
returned, and whatever plc/ does not use.  The engine then runs the Python
program: that is the explicit fallback.  TIME is matiec's IEC_TIMESPEC
(``pk_time``) with the helpers of :mod:`.values`, and the timers read the
engine's PLC time (``pk_now``, set before each scan).

:func:`emit` returns the C source, the fault sites and the layout of the
program's structures (what :mod:`.native_lib` mirrors with ctypes to read
the instance).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from typing import Any, ClassVar

from blark import transform as tf

from codegen.errors import PickarmError
from codegen.st.format import GeneratedTables
from runner.backends.engine import native
from runner.backends.engine.declarations import Declarations, upper_key
from runner.backends.engine.expressions import ExpressionCompiler
from runner.backends.engine.module import IoPoint
from runner.backends.engine.runtime import FAULT_DIVISION, FAULT_INDEX, FAULT_TIME_DIVISION
from runner.backends.engine.tables import _fit, _target, table_functions
from runner.backends.engine.types import (
    ArrayType,
    EnumType,
    PouType,
    StructType,
    Type,
    VarDecl,
)
from runner.backends.engine.values import (
    ELEMENTARY,
    INT_LITERAL,
    REAL_LITERAL,
    Elementary,
    duration_literal,
    magnitude,
    promoted_fits,
    wraps_each_operation,
)
from runner.backends.engine.values import f32 as _f32_const

BOOL = ELEMENTARY["BOOL"]
TIME = ELEMENTARY["TIME"]

#: The C type of each elementary type the emitter supports.
C_TYPES = {
    "BOOL": "uint8_t",
    "SINT": "int8_t",
    "INT": "int16_t",
    "DINT": "int32_t",
    "LINT": "int64_t",
    "USINT": "uint8_t",
    "UINT": "uint16_t",
    "UDINT": "uint32_t",
    "BYTE": "uint8_t",
    "WORD": "uint16_t",
    "DWORD": "uint32_t",
    "REAL": "float",
    "LREAL": "double",
    "TIME": "pk_time",
}

#: struct codes of the located variables the C program's images hold: the
#: engine's images (runner.backends.engine.native) but the 64-bit unsigned
#: types, which the emitter does not write
IMAGE_CODES = {t: c for t, c in native.IMAGE_CODES.items() if t not in ("ULINT", "LWORD")}

#: The native FBs the emitter writes out, as C statements on ``{s}`` (a pointer);
#: the same statements as stdlib.py's Python bodies.
NATIVE_BODIES: dict[str, tuple[str, ...]] = {
    "R_TRIG": ("{s}->m_Q = {s}->m_CLK && !{s}->m_M;", "{s}->m_M = {s}->m_CLK;"),
    "F_TRIG": ("{s}->m_Q = !{s}->m_CLK && !{s}->m_M;", "{s}->m_M = !{s}->m_CLK;"),
    "SR": ("{s}->m_Q1 = {s}->m_S1 || (!{s}->m_R && {s}->m_Q1);",),
    "RS": ("{s}->m_Q1 = !{s}->m_R1 && ({s}->m_S || {s}->m_Q1);",),
    "CTU": (
        "{{ int pk_edge = {s}->m_CU && !{s}->m_M; {s}->m_M = {s}->m_CU;",
        "  if ({s}->m_R) {s}->m_CV = 0;",
        "  else if (pk_edge && {s}->m_CV < {s}->m_PV) {s}->m_CV = (int16_t)({s}->m_CV + 1); }}",
        "{s}->m_Q = {s}->m_CV >= {s}->m_PV;",
    ),
    "CTD": (
        "{{ int pk_edge = {s}->m_CD && !{s}->m_M; {s}->m_M = {s}->m_CD;",
        "  if ({s}->m_LD) {s}->m_CV = {s}->m_PV;",
        "  else if (pk_edge && {s}->m_CV > 0) {s}->m_CV = (int16_t)({s}->m_CV - 1); }}",
        "{s}->m_Q = {s}->m_CV <= 0;",
    ),
}


_TIMER_BODIES = {
    # stdlib._timers: TON, TOF and TP at the runtime's current time (pk_now)
    "TON": (
        "if ({s}->m_STATE == 0 && !{s}->m_PREV_IN && {s}->m_IN) {{",
        "    {s}->m_STATE = 1; {s}->m_Q = 0; {s}->m_START_TIME = pk_now;",
        "}} else if (!{s}->m_IN) {{",
        "    {s}->m_ET = PK_TIME_ZERO; {s}->m_Q = 0; {s}->m_STATE = 0;",
        "}} else if ({s}->m_STATE == 1) {{",
        "    if (pk_tcmp(pk_tadd({s}->m_START_TIME, {s}->m_PT), pk_now) <= 0) {{",
        "        {s}->m_STATE = 2; {s}->m_Q = 1; {s}->m_ET = {s}->m_PT;",
        "    }} else {s}->m_ET = pk_tsub(pk_now, {s}->m_START_TIME);",
        "}}",
        "{s}->m_PREV_IN = {s}->m_IN;",
    ),
    "TOF": (
        "if ({s}->m_STATE == 0 && {s}->m_PREV_IN && !{s}->m_IN) {{",
        "    {s}->m_STATE = 1; {s}->m_START_TIME = pk_now;",
        "}} else if ({s}->m_IN) {{",
        "    {s}->m_ET = PK_TIME_ZERO; {s}->m_STATE = 0;",
        "}} else if ({s}->m_STATE == 1) {{",
        "    if (pk_tcmp(pk_tadd({s}->m_START_TIME, {s}->m_PT), pk_now) <= 0) {{",
        "        {s}->m_STATE = 2; {s}->m_ET = {s}->m_PT;",
        "    }} else {s}->m_ET = pk_tsub(pk_now, {s}->m_START_TIME);",
        "}}",
        "{s}->m_Q = {s}->m_IN || {s}->m_STATE == 1;",
        "{s}->m_PREV_IN = {s}->m_IN;",
    ),
    "TP": (
        "if ({s}->m_STATE == 0 && !{s}->m_PREV_IN && {s}->m_IN) {{",
        "    {s}->m_STATE = 1; {s}->m_Q = 1; {s}->m_START_TIME = pk_now;",
        "}} else if ({s}->m_STATE == 1) {{",
        "    if (pk_tcmp(pk_tadd({s}->m_START_TIME, {s}->m_PT), pk_now) <= 0) {{",
        "        {s}->m_STATE = 2; {s}->m_Q = 0; {s}->m_ET = {s}->m_PT;",
        "    }} else {s}->m_ET = pk_tsub(pk_now, {s}->m_START_TIME);",
        "}}",
        "if ({s}->m_STATE == 2 && !{s}->m_IN) {{ {s}->m_ET = PK_TIME_ZERO; {s}->m_STATE = 0; }}",
        "{s}->m_PREV_IN = {s}->m_IN;",
    ),
}
NATIVE_BODIES.update({k: ("{{", *v, "}}") for k, v in _TIMER_BODIES.items()})


class Refused(PickarmError):
    """A construct the C emitter does not support: the engine runs the Python program."""


@dataclass
class CProgram:
    """What :func:`emit` gives: the C source and what the loader needs of it."""

    source: str
    #: per fault site, the message with ``{index}`` for an index out of range
    sites: tuple[str, ...]
    #: per struct name, its fields ``(KEY, spec)`` in C order; a spec is an
    #: elementary type name, ``E`` (an enumeration, int32), ``*NAME`` (a
    #: pointer to a struct), a struct name, or ``[n]spec`` for an array
    layout: tuple[tuple[str, tuple[tuple[str, str], ...]], ...]
    program_struct: str


@dataclass
class CExpr:
    """A compiled expression: C text and its IEC type; ``clean`` as in pytext.Expr
    (a REAL that is a float already, an integer already in its type's range)."""

    code: str
    type: Any
    clean: bool = True


def _real_literal(value: float) -> str:
    if math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "(-INFINITY)"
    return repr(value)


def _int_literal(value: int) -> str:
    if value == -(1 << 63):
        return "INT64_MIN"
    return f"INT64_C({value})"


def c_type(t: Type) -> str:
    if isinstance(t, Elementary):
        name = C_TYPES.get(t.name)
        if name is None:
            raise Refused(f"unsupported type {t.name} in the C program")
        return name
    if isinstance(t, EnumType):
        return "int32_t"
    if isinstance(t, StructType):
        return f"S_{t.name.upper()}"
    if isinstance(t, PouType):
        return f"C_{t.key}"
    raise Refused(f"unsupported type {t} in the C program")


def c_decl(t: Type, name: str) -> str:
    """A C declarator of ``name`` with type ``t`` (arrays nest)."""
    dims = ""
    while isinstance(t, ArrayType):
        dims += f"[{t.length}]"
        t = t.elem
    return f"{c_type(t)} {name}{dims}"


def layout_spec(t: Type) -> str:
    if isinstance(t, ArrayType):
        return f"[{t.length}]{layout_spec(t.elem)}"
    if isinstance(t, Elementary):
        c_type(t)  # refuses what C does not hold
        return t.name
    if isinstance(t, EnumType):
        return "E"
    return c_type(t)


def is_scalar(t: Type) -> bool:
    return isinstance(t, (Elementary, EnumType))


def _is_int(t) -> bool:
    return isinstance(t, Elementary) and t.kind in ("int", "bits")


class CCompiler:
    """Compiles one POU's body (or a structure's initialiser) to C."""

    _COMPARE: ClassVar[dict[str, str]] = {
        "=": "==",
        "<>": "!=",
        "<": "<",
        ">": ">",
        "<=": "<=",
        ">=": ">=",
    }

    def __init__(self, module: ModuleEmitter, pou: PouType | None, path: str) -> None:
        self.module = module
        self.decls = module.decls
        self.pou = pou
        self.path = path
        self.py = ExpressionCompiler(module.decls, pou, path)
        self.tmp = 0
        self.statement_where = path
        self.lines: list[str] = []
        self.depth = 1

    # -- helpers ---------------------------------------------------------------

    def where(self, node) -> str:
        return self.py.where(node)

    def refuse(self, node, what: str) -> Refused:
        return Refused(f"{self.where(node)}: the C program does not support {what}")

    def line(self, text: str) -> None:
        self.lines.append("    " * self.depth + text)

    def temp(self) -> str:
        self.tmp += 1
        return f"pk_t{self.tmp}"

    @property
    def in_function(self) -> bool:
        return self.pou is not None and self.pou.kind == "FUNCTION"

    def var_code(self, var: VarDecl) -> str:
        by_ref = var.section == "in_out" and not is_scalar(var.type)
        if self.in_function or var.section == "temp":
            return f"(*v_{var.key})" if by_ref else f"v_{var.key}"
        return f"(*s->m_{var.key})" if by_ref else f"s->m_{var.key}"

    # -- conversion on store ---------------------------------------------------

    def convert(self, expr: CExpr, target: Type) -> str:
        """C text of ``expr`` as a store into ``target`` leaves it."""
        if isinstance(target, EnumType):
            return expr.code
        if not isinstance(target, Elementary):
            return expr.code
        if target.kind == "bool":
            return expr.code
        if target.kind == "time":
            return expr.code  # TIME from TIME only (the Python compiler checked it)
        return f"(({c_type(target)})({expr.code}))"

    # -- expressions -------------------------------------------------------------

    def expr(self, node) -> CExpr:
        method = getattr(self, f"_e_{type(node).__name__}", None)
        if method is None:
            raise self.refuse(node, f"expression {type(node).__name__}")
        return method(node)

    def _e_Integer(self, node) -> CExpr:
        value = int(str(node.value).replace("_", ""), node.base)
        if node.type_name is not None:
            t = ELEMENTARY.get(upper_key(node.type_name))
            if t is None or t.kind not in ("int", "bits", "real"):
                raise self.refuse(node, f"typed literal {node.type_name}#")
            if t.kind == "real":
                if t.bits == 64:
                    return CExpr(_real_literal(float(value)), t)
                return CExpr(f"((float){_real_literal(_f32_const(float(value)))})", t)
            return CExpr(_int_literal(value), t, clean=False)
        return CExpr(_int_literal(value), INT_LITERAL)

    _e_BinaryInteger = _e_OctalInteger = _e_HexInteger = _e_Integer

    def _e_BitString(self, node) -> CExpr:
        value = int(str(node.value).replace("_", ""), node.base)
        tname = upper_key(node.type_name) if node.type_name is not None else None
        if tname is None:
            return CExpr(_int_literal(value), INT_LITERAL)
        t = ELEMENTARY.get(tname)
        if t is None or t.kind not in ("int", "bits"):
            raise self.refuse(node, f"typed literal {tname}#")
        return CExpr(_int_literal(value), t, clean=False)

    _e_BinaryBitString = _e_OctalBitString = _e_HexBitString = _e_BitString

    def _e_Real(self, node) -> CExpr:
        value = float(str(node.value).replace("_", ""))
        if node.type_name is not None:
            t = ELEMENTARY.get(upper_key(node.type_name))
            if t is None or t.kind != "real":
                raise self.refuse(node, f"typed literal {node.type_name}#")
            if t.bits == 32:
                return CExpr(f"((float){_real_literal(_f32_const(value))})", t)
            return CExpr(_real_literal(value), t)
        return CExpr(_real_literal(value), REAL_LITERAL)

    def _e_Boolean(self, node) -> CExpr:
        text = str(node.value).upper()
        return CExpr("1" if text in ("TRUE", "1") else "0", BOOL)

    def _e_Duration(self, node) -> CExpr:
        sec, nsec = duration_literal(
            node.negative, node.days, node.hours, node.minutes, node.seconds, node.milliseconds
        )
        return CExpr(f"((pk_time){{{_int_literal(sec)}, {_int_literal(nsec)}}})", TIME)

    def _e_ParenthesizedExpression(self, node) -> CExpr:
        inner = self.expr(node.expr)
        return CExpr(f"({inner.code})", inner.type, inner.clean)

    def _e_SimpleVariable(self, node) -> CExpr:
        if node.dereferenced:
            raise self.refuse(node, "dereference ^")
        key = upper_key(node.name)
        pou = self.pou
        if pou is not None:
            if pou.kind == "FUNCTION" and key == pou.key:
                return CExpr("r_", pou.return_type)
            var = pou.vars.get(key)
            if var is not None:
                return CExpr(self.var_code(var), var.type)
        if key in self.decls.enum_values:
            _, ordinal = self.decls.enum_values[key]
            return CExpr(str(ordinal), self.decls.enum_values[key][0])
        raise self.refuse(node, f"variable {node.name}")

    def _e_EnumeratedValue(self, node) -> CExpr:
        if node.value is not None:
            raise self.refuse(node, "enumeration value with a number")
        key = upper_key(node.name)
        if node.type_name is not None:
            enum = self.decls.named_type(str(node.type_name), self.where(node))
            if not isinstance(enum, EnumType) or key not in enum.values:
                raise self.refuse(node, f"{node.type_name}#{node.name}")
            return CExpr(str(enum.values[key]), enum)
        return self._e_SimpleVariable(tf.SimpleVariable(node.name, False, meta=node.meta))

    def _e_MultiElementVariable(self, node) -> CExpr:
        if node.dereferenced:
            raise self.refuse(node, "dereference ^")
        base = self.expr(node.name)
        code, t = base.code, base.type
        for element in node.elements:
            if isinstance(element, tf.FieldSelector):
                fkey = upper_key(element.field.name)
                if isinstance(t, StructType) and fkey in t.fields:
                    code, t = f"{code}.m_{fkey}", t.fields[fkey].type
                elif isinstance(t, PouType) and fkey in t.vars:
                    member = t.vars[fkey]
                    if member.section == "in_out" and not is_scalar(member.type):
                        code = f"(*{code}.m_{fkey})"
                    else:
                        code = f"{code}.m_{fkey}"
                    t = member.type
                else:
                    raise self.refuse(node, f"member {element.field.name} of {t}")
            elif isinstance(element, tf.SubscriptList):
                for sub in element.subscripts:
                    if not isinstance(t, ArrayType):
                        raise self.refuse(node, f"subscript of {t}")
                    index = self.index(sub, t, node)
                    if has_effects(code) and has_effects(index):
                        # the element before the index, as Python evaluates them
                        p = self.temp()
                        code = f"(*({{ __auto_type {p} = &({code}); &(*{p})[{index}]; }}))"
                    else:
                        code = f"{code}[{index}]"
                    t = t.elem
            else:
                raise self.refuse(node, type(element).__name__)
        return CExpr(code, t)

    def index(self, sub, arr: ArrayType, node) -> str:
        idx = self.expr(sub)
        if not _is_int(idx.type):
            raise self.refuse(node, f"array index of {idx.type}")
        if idx.type is INT_LITERAL and idx.code.startswith("INT64_C("):
            value = int(idx.code[len("INT64_C(") : -1])
            return str(value - arr.lo)
        where = self.where(node)
        site = self.module.site(f"{where}: array index {{index}} outside [{arr.lo}..{arr.hi}]")
        return f"pk_ix((int64_t)({idx.code}), {arr.lo}, {arr.hi}, {site})"

    def _e_UnaryOperation(self, node) -> CExpr:
        op = str(node.op).upper()
        inner = self.expr(node.expr)
        t = inner.type
        if op == "NOT":
            if t is BOOL:
                return CExpr(f"(!{inner.code})", BOOL)
            if isinstance(t, Elementary) and t.kind == "bits":
                return CExpr(f"(~(int64_t)({inner.code}) & {(1 << t.bits) - 1})", t)
            raise self.refuse(node, f"NOT of {t}")
        if op == "+":
            return inner
        if op == "-":
            if not isinstance(t, Elementary):
                raise self.refuse(node, f"- of {t}")
            if t.kind == "time":
                return CExpr(f"pk_tneg({inner.code})", TIME)
            if t.kind == "real":
                return CExpr(f"(-{inner.code})", t, inner.clean)
            if t.kind == "int":
                text = f"(-(int64_t)({inner.code}))"
                if t is INT_LITERAL:
                    return CExpr(text, t)
                if wraps_each_operation(t):
                    return CExpr(f"(({c_type(t)}){text})", t)
                return CExpr(text, t, clean=False)
            raise self.refuse(node, f"- of {t}")
        raise self.refuse(node, f"unary operator {op}")

    def _e_BinaryOperation(self, node) -> CExpr:
        op = str(node.op).upper()
        left, right = self.expr(node.left), self.expr(node.right)
        short_circuit = op in ("AND", "OR", "&") and left.type is BOOL and right.type is BOOL
        if not short_circuit and has_effects(left.code) and has_effects(right.code):
            # C leaves the operands' order open: the left one first, as Python
            n = self.temp()
            result = self._binary(
                node,
                op,
                CExpr(f"{n}_l", left.type, left.clean),
                CExpr(f"{n}_r", right.type, right.clean),
            )
            code = (
                f"({{ __auto_type {n}_l = {left.code}; __auto_type {n}_r = {right.code}; "
                f"{result.code}; }})"
            )
            return CExpr(code, result.type, result.clean)
        return self._binary(node, op, left, right)

    def _binary(self, node, op: str, left: CExpr, right: CExpr) -> CExpr:
        if op in ("AND", "OR", "XOR", "&"):
            return self._logical(node, "AND" if op == "&" else op, left, right)
        if op in self._COMPARE:
            return self._compare(node, op, left, right)
        if op in ("+", "-", "*", "/", "MOD"):
            return self._arith(node, op, left, right)
        raise self.refuse(node, f"operator {op}")

    def _common(self, node, lt, rt, op):
        return self.py._common(node, lt, rt, op)

    def _logical(self, node, op, left: CExpr, right: CExpr) -> CExpr:
        if left.type is BOOL and right.type is BOOL:
            c = {"AND": "&&", "OR": "||", "XOR": "!="}[op]
            return CExpr(f"({left.code} {c} {right.code})", BOOL)
        t = self._common(node, left.type, right.type, op)
        c = {"AND": "&", "OR": "|", "XOR": "^"}[op]
        # as the Python compiler: an operand outside the type's range leaves it
        clean = t is INT_LITERAL or all(
            x.clean and (x.type is not INT_LITERAL or _literal_in(x, t)) for x in (left, right)
        )
        return CExpr(f"((int64_t)({left.code}) {c} (int64_t)({right.code}))", t, clean)

    def _compare(self, node, op, left: CExpr, right: CExpr) -> CExpr:
        t = self._common(node, left.type, right.type, op)
        c = self._COMPARE[op]
        if isinstance(t, Elementary) and t.kind == "time":
            return CExpr(f"(pk_tcmp({left.code}, {right.code}) {c} 0)", BOOL)
        if isinstance(t, Elementary) and t.kind == "real":
            return CExpr(f"((double)({left.code}) {c} (double)({right.code}))", BOOL)
        if isinstance(t, Elementary) and t.kind in ("int", "bits"):
            return CExpr(f"((int64_t)({left.code}) {c} (int64_t)({right.code}))", BOOL)
        return CExpr(f"({left.code} {c} {right.code})", BOOL)

    def _arith(self, node, op, left: CExpr, right: CExpr) -> CExpr:
        lt, rt = left.type, right.type
        numeric = ("int", "real")
        if lt is TIME and op in ("*", "/") and isinstance(rt, Elementary) and rt.kind in numeric:
            if op == "*":
                return CExpr(f"pk_tmul({left.code}, (double)({right.code}))", TIME)
            site = self.module.site(f"{self.statement_where}: run-time fault: TIME divided by zero")
            return CExpr(f"pk_tdiv({left.code}, (double)({right.code}), {site})", TIME)
        if rt is TIME and op == "*" and isinstance(lt, Elementary) and lt.kind in numeric:
            return CExpr(f"pk_tmul({right.code}, (double)({left.code}))", TIME)
        t = self._common(node, left.type, right.type, op)
        if t.kind == "time":
            if op in ("+", "-") and lt is TIME and rt is TIME:
                helper = "pk_tadd" if op == "+" else "pk_tsub"
                return CExpr(f"{helper}({left.code}, {right.code})", TIME)
            raise self.refuse(node, f"TIME {op}")
        a, b = left.code, right.code
        if t.kind == "real":
            if op == "MOD":
                raise self.refuse(node, "MOD of reals")
            cop = "/" if op == "/" else op
            text = f"((double)({a}) {cop} (double)({b}))"
            if t.bits == 64:
                return CExpr(text, t)
            in_float = all(x.clean and x.type is not REAL_LITERAL for x in (left, right))
            if in_float:
                return CExpr(f"((float){text})", t)
            return CExpr(text, t, clean=False)
        if op == "/":
            where = self.where(node)
            site = self.module.site(f"{where}: integer division by zero")
            text = f"pk_div((int64_t)({a}), (int64_t)({b}), {site})"
        elif op == "MOD":
            text = f"pk_mod((int64_t)({a}), (int64_t)({b}))"
        else:
            text = f"((int64_t)({a}) {op} (int64_t)({b}))"
        if t is INT_LITERAL:
            return CExpr(text, t)
        if wraps_each_operation(t):
            return CExpr(f"(({c_type(t)}){text})", t)
        if op in ("+", "-", "*") and not promoted_fits(
            op, _magnitude(left, t), _magnitude(right, t)
        ):
            text = f"((int64_t)(int32_t){text})"  # computed in C's int: wraps at 32 bits
        unsigned = t.kind == "bits" or not t.signed
        positive = right.type is INT_LITERAL and op in ("/", "MOD")
        return CExpr(text, t, clean=bool(unsigned and positive and left.clean))

    # -- calls -------------------------------------------------------------------

    def _e_FunctionCall(self, node) -> CExpr:
        name = self.py._callee(node)
        key = name.upper()
        fn = self.decls.function(key)
        if fn is not None:
            self.module.need_pou(fn)
            if function_outputs(fn):
                raise self.refuse(node, f"a call of {fn.name} with outputs in an expression")
            return CExpr(self.call_text(f"F_{key}", self.function_args(node, fn)), fn.return_type)
        return self._standard_function(node, key)

    def call_text(self, function: str, args: list[str]) -> str:
        """A call; arguments with effects evaluated first to last, as Python
        evaluates them (C leaves their order open)."""
        if sum(has_effects(a) for a in args) < 2:
            return f"{function}({', '.join(args)})"
        n = self.temp()
        names = [f"{n}_{i}" for i in range(len(args))]
        bound = " ".join(f"__auto_type {a} = {v};" for a, v in zip(names, args))
        return f"({{ {bound} {function}({', '.join(names)}); }})"

    def function_args(self, node, fn: PouType) -> list[str]:
        params = fn.params
        given: dict[str, Any] = {}
        positional = 0
        for p in node.parameters:
            if isinstance(p, tf.OutputParameterAssignment):
                continue
            if p.name is None:
                given[params[positional].key] = p.value
                positional += 1
            else:
                given[upper_key(p.name.name)] = p.value
        args = []
        for param in params:
            if param.key not in given:
                if not is_scalar(param.type):
                    raise self.refuse(node, f"a default for {fn.name}.{param.name}")
                args.append(self.init_code(param.type, param.init))
                continue
            value = self.expr(given[param.key])
            if not is_scalar(param.type):
                if isinstance(param.type, ArrayType) and param.section != "in_out":
                    raise self.refuse(node, "an array passed by value")
                args.append(f"&({value.code})" if param.section == "in_out" else value.code)
            else:
                args.append(self.convert(value, param.type))
        return args

    def _standard_function(self, node, key: str) -> CExpr:
        args = []
        for p in node.parameters:
            if not isinstance(p, tf.InputParameterAssignment) or p.name is not None:
                raise self.refuse(node, f"named or output arguments to {key}")
            args.append(self.expr(p.value))
        if "_TO_" in key:
            return self._conversion(node, key, args)
        from runner.backends.engine.standard import numeric_common

        if key in ("MAX", "MIN"):
            t = numeric_common(self.py, node, args, key)  # type: ignore[arg-type]
            conv = (
                [self.convert(a, t) for a in args]
                if t is not REAL_LITERAL
                else [a.code for a in args]
            )
            ct = "double" if t is REAL_LITERAL else c_type(t) if t is not INT_LITERAL else "int64_t"
            body = [f"{ct} pk_r = {conv[0]};"]
            for c in conv[1:]:
                cmp = "<" if key == "MAX" else ">"
                test = f"pk_tcmp(pk_r, pk_n) {cmp} 0" if t is TIME else f"pk_r {cmp} pk_n"
                body.append(f"{{ {ct} pk_n = {c}; pk_r = {test} ? pk_n : pk_r; }}")
            return CExpr(f"({{ {' '.join(body)} pk_r; }})", t)
        if key == "LIMIT":
            t = numeric_common(self.py, node, args, key)  # type: ignore[arg-type]
            ct = "double" if t is REAL_LITERAL else c_type(t) if t is not INT_LITERAL else "int64_t"
            mn, x, mx = (self.convert(a, t) if t is not REAL_LITERAL else a.code for a in args)
            if t is TIME:
                return CExpr(
                    f"({{ {ct} pk_mn = {mn}; {ct} pk_x = {x}; {ct} pk_mx = {mx}; "
                    "pk_tcmp(pk_x, pk_mn) > 0 ? (pk_tcmp(pk_x, pk_mx) < 0 ? pk_x : pk_mx) "
                    ": pk_mn; })",
                    t,
                )
            return CExpr(
                f"({{ {ct} pk_mn = {mn}; {ct} pk_x = {x}; {ct} pk_mx = {mx}; "
                "pk_x > pk_mn ? (pk_x < pk_mx ? pk_x : pk_mx) : pk_mn; })",
                t,
            )
        if key == "ABS":
            t = numeric_common(self.py, node, args, key)  # type: ignore[arg-type]
            self._no_time(node, t)
            a = self.convert(args[0], t) if t not in (INT_LITERAL, REAL_LITERAL) else args[0].code
            if t.kind == "real":
                text = f"fabs((double)({a}))"
                return CExpr(f"((float){text})" if t.bits == 32 else text, t)
            if not t.signed:
                return CExpr(a, t)
            text = f"pk_abs((int64_t)({a}))"
            return CExpr(text if t is INT_LITERAL else f"(({c_type(t)}){text})", t)
        if key == "SEL":
            g = self.convert(args[0], BOOL)
            t = (
                numeric_common(self.py, node, args[1:], "SEL")  # type: ignore[arg-type]
                if args[1].type is not BOOL
                else BOOL
            )
            self._no_time(node, t)
            a, b = (
                self.convert(x, t) if t not in (INT_LITERAL, REAL_LITERAL) else x.code
                for x in args[1:]
            )
            return CExpr(f"(({g}) ? ({b}) : ({a}))", t)
        if key == "SQRT":
            t = numeric_common(self.py, node, args, key)  # type: ignore[arg-type]
            a = self.convert(args[0], t) if t is not REAL_LITERAL else args[0].code
            text = f"sqrt((double)({a}))"
            return CExpr(f"((float){text})" if t.bits == 32 else text, t)
        if key == "MOVE":
            return args[0]
        raise self.refuse(node, f"function {key}")

    def _no_time(self, node, t) -> None:
        if isinstance(t, Elementary) and t.kind == "time":
            raise self.refuse(node, "TIME")

    def _conversion(self, node, key: str, args: list[CExpr]) -> CExpr:
        src_name, dst_name = key.split("_TO_", 1)
        src, dst = ELEMENTARY.get(src_name), ELEMENTARY.get(dst_name)
        if src is None or dst is None or len(args) != 1:
            raise self.refuse(node, f"conversion {key}")
        c_type(src), c_type(dst)  # refuses what C does not hold
        a = self.convert(args[0], src)
        sk, dk = src.kind, dst.kind
        ints = ("int", "bits")
        if sk == "time" and dk in ints:
            return CExpr(f"(({c_type(dst)})({a}).s)", dst)  # matiec: tv_sec
        if sk == "time" and dk == "real":
            text = f"pk_t2r({a})"
            return CExpr(f"((float){text})" if dst.bits == 32 else text, dst)
        if sk in ints and dk == "time":
            return CExpr(f"((pk_time){{(int64_t)({a}), 0}})", TIME)  # matiec: whole seconds
        if sk == "real" and dk == "time":
            return CExpr(f"pk_r2t((double)({a}))", TIME)
        if "time" in (sk, dk):
            raise self.refuse(node, f"conversion {key}")
        if (sk in ints and dk in ints) or (sk == "bool" and dk in ints):
            return CExpr(f"(({c_type(dst)})({a}))", dst)  # a wrap where dst is narrower
        if sk in ints and dk == "bool":
            return CExpr(f"(({a}) != 0)", BOOL)
        if sk in ints + ("bool",) and dk == "real":
            # Python: float(x) (exact within 2**53), then rounded to float32
            text = f"((double)({a}))"
            return CExpr(f"((float){text})" if dst.bits == 32 else text, dst)
        if sk == "real" and dk in ints:
            signed = dst.signed and dst.kind == "int"
            fn = f"pk_r2i_{'s' if signed else 'u'}{dst.bits}"
            self.module.r2i.add((dst.bits, signed))
            return CExpr(f"(({c_type(dst)}){fn}((double)({a})))", dst)
        if sk == "real" and dk == "real":
            return CExpr(f"((float)({a}))" if dst.bits == 32 else f"((double)({a}))", dst)
        if sk == "real" and dk == "bool":
            self.module.r2i.add((8, False))
            return CExpr(f"(pk_r2i_u8((double)({a})) != 0)", BOOL)
        raise self.refuse(node, f"conversion {key}")

    # -- initial values -------------------------------------------------------

    def init_code(self, t: Type, init) -> str:
        """C expression of a scalar's initial value."""
        if init is None:
            return "PK_TIME_ZERO" if t is TIME else "0"
        return self.convert(self.expr(init), t)

    def init_into(self, target: str, t: Type, init) -> None:
        """Statements giving ``target`` (zeroed) its initial value."""
        if isinstance(t, StructType):
            self.line(f"I_S_{t.name.upper()}(&({target}));")
            if init is None:
                return
            if not isinstance(init, tf.StructureInitialization):
                raise self.refuse(init, "structure initialiser")
            for element in init.elements:
                fkey = upper_key(element.name)
                self.init_into(f"{target}.m_{fkey}", t.fields[fkey].type, element.value)
            return
        if isinstance(t, PouType):
            if init is not None:
                raise self.refuse(init, "FB instance initialiser")
            self.line(f"I_C_{t.key}(&({target}));")
            return
        if isinstance(t, ArrayType):
            if init is None:
                if _needs_init(t.elem):
                    self.line(f"for (int pk_i = 0; pk_i < {t.length}; pk_i++) {{")
                    self.depth += 1
                    self.init_into(f"{target}[pk_i]", t.elem, None)
                    self.depth -= 1
                    self.line("}")
                return
            if not isinstance(init, tf.ArrayInitialization):
                raise self.refuse(init, "array initialiser")
            items = []
            for element in ExpressionCompiler._flat_elements(init):
                count = 1
                if element.count is not None:
                    count = self.decls.const_int(element.count, self.where(init))
                items.extend([element.element] * count)
            for i in range(t.length):
                self.init_into(f"{target}[{i}]", t.elem, items[i] if i < len(items) else None)
            return
        if init is not None:
            self.line(f"{target} = {self.init_code(t, init)};")

    # -- statements ------------------------------------------------------------

    def statements(self, stmts) -> None:
        for stmt in stmts.statements if stmts is not None else []:
            method = getattr(self, f"_s_{type(stmt).__name__}", None)
            if method is None:
                raise self.refuse(stmt, type(stmt).__name__)
            # a Python error of the statement is reported at its line (EngineBackend.raise_fault)
            self.statement_where = self.where(stmt)
            method(stmt)

    def block(self, stmts) -> None:
        self.depth += 1
        self.statements(stmts)
        self.depth -= 1

    def target(self, node) -> CExpr:
        if not isinstance(node, (tf.SimpleVariable, tf.MultiElementVariable)):
            raise self.refuse(node, "assignment target")
        return self.expr(node)

    def store(self, target: CExpr, value: CExpr) -> None:
        if is_scalar(target.type):
            text = self.convert(value, target.type)
            if has_effects(target.code) and has_effects(text):
                # the value before the target's indices, as Python evaluates them
                v = self.temp()
                self.line(f"{{ __auto_type {v} = {text}; {target.code} = {v}; }}")
            else:
                self.line(f"{target.code} = {text};")
        else:
            self.copy(target.code, value.code, target.type)

    def copy(self, dst: str, src: str, t: Type) -> None:
        """An array or structure copied (C struct assignment, memmove for arrays)."""
        if has_effects(dst) and has_effects(src):
            # the target's indices before the value, as Python's copy_into
            # evaluates them (the opposite of a scalar's store)
            d = self.temp()
            self.line(f"{{ __auto_type {d} = &({dst});")
            if isinstance(t, ArrayType):
                self.line(f"  memmove({d}, &({src}), sizeof *{d}); }}")
            else:
                self.line(f"  *{d} = {src}; }}")
            return
        if isinstance(t, ArrayType):
            self.line(f"memmove(&({dst}), &({src}), sizeof({dst}));")
        else:
            self.line(f"{dst} = {src};")

    def _s_AssignmentStatement(self, stmt) -> None:
        if len(stmt.variables) != 1:
            raise self.refuse(stmt, "chained assignment")
        if isinstance(stmt.expression, tf.FunctionCall):
            fn = self.decls.function(self.py._callee(stmt.expression))
            if fn is not None and function_outputs(fn):
                self.line("{")
                self.depth += 1
                result = self.call_with_outputs(stmt.expression, fn)
                self.store(self.target(stmt.variables[0]), result)
                self.depth -= 1
                self.line("}")
                return
        target = self.target(stmt.variables[0])
        self.store(target, self.expr(stmt.expression))

    def call_with_outputs(self, call, fn: PouType) -> CExpr:
        """A call of a FUNCTION with outputs (or scalar in-outs) as statements;
        its result in a temporary."""
        self.module.need_pou(fn)
        args = self.function_args(call, fn)
        outs = function_outputs(fn)
        result = self.temp()
        temps = [f"{result}_{v.key}" for v in outs]
        for v, name in zip(outs, temps):
            self.line(f"{c_decl(v.type, name)};")
        assert fn.return_type is not None  # a FUNCTION returns a value
        self.line(
            f"{c_decl(fn.return_type, result)} = "
            + self.call_text(f"F_{fn.key}", args + [f"&{t}" for t in temps])
            + ";"
        )
        bound = {}
        for p in call.parameters:
            if isinstance(p, tf.OutputParameterAssignment):
                if p.inverted:
                    raise self.refuse(call, "inverted output =>")
                if p.value is not None:
                    bound[upper_key(p.name.name)] = p.value
        for v, name in zip(outs, temps):
            if v.key in bound:
                self.store(self.target(bound[v.key]), CExpr(name, v.type))
        for p in call.parameters:  # scalar in-outs are copied back
            if isinstance(p, tf.InputParameterAssignment) and p.name is not None:
                inout = fn.vars.get(upper_key(p.name.name))
                if inout is not None and inout.section == "in_out" and is_scalar(inout.type):
                    name = temps[outs.index(inout)]
                    self.store(self.target(p.value), CExpr(name, inout.type))
        return CExpr(result, fn.return_type)

    def _s_FunctionCallStatement(self, stmt) -> None:
        name = self.py._callee(stmt)
        key = name.upper()
        var = self.pou.vars.get(key) if self.pou is not None else None
        if var is not None and isinstance(var.type, PouType):
            self.call_block(stmt, var)
            return
        fn = self.decls.function(key)
        if fn is None:
            raise self.refuse(stmt, f"call of {name}")
        self.module.need_pou(fn)
        if function_outputs(fn):
            self.line("{")
            self.depth += 1
            self.call_with_outputs(stmt, fn)
            self.depth -= 1
            self.line("}")
        else:
            self.line(f"{self.call_text(f'F_{key}', self.function_args(stmt, fn))};")

    def call_block(self, stmt, var: VarDecl) -> None:
        fb = var.type
        assert isinstance(fb, PouType)  # an FB instance
        inst = self.var_code(var)
        copy_back = []
        positional = 0
        params = fb.params
        for p in stmt.parameters:
            if isinstance(p, tf.OutputParameterAssignment):
                continue
            if p.name is None:
                param = params[positional]
                positional += 1
            else:
                param = fb.vars[upper_key(p.name.name)]
            if p.value is None:
                continue
            value = self.expr(p.value)
            if param.section == "in_out" and not is_scalar(param.type):
                self.line(f"{inst}.m_{param.key} = &({value.code});")
            elif not is_scalar(param.type):
                self.copy(f"{inst}.m_{param.key}", value.code, param.type)
            else:
                self.line(f"{inst}.m_{param.key} = {self.convert(value, param.type)};")
                if param.section == "in_out":
                    copy_back.append((param, p.value))
        if fb.native:
            body = NATIVE_BODIES.get(fb.key)
            if body is None:
                raise self.refuse(stmt, f"the standard block {fb.name}")
            for text in body:
                self.line(text.format(s=f"(&({inst}))"))
        else:
            self.line(f"B_{fb.key}(&({inst}));")
        for param, target_node in copy_back:
            self.store(self.target(target_node), CExpr(f"{inst}.m_{param.key}", param.type))
        for p in stmt.parameters:
            if isinstance(p, tf.OutputParameterAssignment):
                if p.inverted:
                    raise self.refuse(stmt, "inverted output =>")
                if p.value is not None:
                    okey = upper_key(p.name.name)
                    src = CExpr(f"{inst}.m_{okey}", fb.vars[okey].type)
                    self.store(self.target(p.value), src)

    def condition(self, node) -> str:
        return self.expr(node).code

    def _s_IfStatement(self, stmt) -> None:
        self.line(f"if ({self.condition(stmt.if_expression)}) {{")
        self.block(stmt.statements)
        for clause in stmt.else_ifs:
            self.line(f"}} else if ({self.condition(clause.if_expression)}) {{")
            self.block(clause.statements)
        if stmt.else_clause is not None:
            self.line("} else {")
            self.block(stmt.else_clause.statements)
        self.line("}")

    def _s_CaseStatement(self, stmt) -> None:
        sel = self.expr(stmt.expression)
        var = self.temp()
        self.line("{")
        self.depth += 1
        self.line(f"int64_t {var} = (int64_t)({sel.code});")
        keyword = "if"
        for case in stmt.cases:
            tests = []
            for match in case.matches:
                if isinstance(match, tf.PartialSubrange):
                    lo, hi = self.expr(match.start).code, self.expr(match.stop).code
                    tests.append(f"({lo} <= {var} && {var} <= {hi})")
                else:
                    tests.append(f"{var} == {self.expr(match).code}")
            self.line(f"{keyword} ({' || '.join(tests)}) {{")
            self.block(case.statements)
            self.line("}")
            keyword = "else if"
        if stmt.else_clause is not None:
            if keyword == "if":
                self.statements(stmt.else_clause.statements)
            else:
                self.line("else {")
                self.block(stmt.else_clause.statements)
                self.line("}")
        self.depth -= 1
        self.line("}")

    def _s_ForStatement(self, stmt) -> None:
        ctrl = self.target(stmt.control)
        ctype = ctrl.type
        self.line(f"{ctrl.code} = {self.convert(self.expr(stmt.from_), ctype)};")
        to = self.expr(stmt.to)
        step = self.expr(stmt.step) if stmt.step is not None else CExpr("INT64_C(1)", INT_LITERAL)
        c, t = f"(int64_t)({ctrl.code})", f"(int64_t)({to.code})"
        if step.type is INT_LITERAL and step.code.startswith("INT64_C("):
            value = int(step.code[len("INT64_C(") : -1])
            test = f"{c} {'<=' if value > 0 else '>='} {t}"
        else:
            test = f"((int64_t)({step.code}) > 0 ? {c} <= {t} : {c} >= {t})"
        self.line(f"while ({test}) {{")
        self.block(stmt.statements)
        incr = CExpr(f"((int64_t)({ctrl.code}) + (int64_t)({step.code}))", ctype, clean=False)
        self.depth += 1
        self.line(f"{ctrl.code} = {self.convert(incr, ctype)};")
        self.depth -= 1
        self.line("}")

    def _s_WhileStatement(self, stmt) -> None:
        self.line(f"while ({self.condition(stmt.expression)}) {{")
        self.block(stmt.statements)
        self.line("}")

    def _s_RepeatStatement(self, stmt) -> None:
        self.line("for (;;) {")
        self.block(stmt.statements)
        self.line(f"    if ({self.condition(stmt.expression)}) break;")
        self.line("}")

    def _s_ExitStatement(self, stmt) -> None:
        self.line("break;")

    def _s_ReturnStatement(self, stmt) -> None:
        self.line("goto pk_return;" if self.in_function else "return;")


def _magnitude(x: CExpr, t: Elementary) -> int | None:
    """A bound of the magnitude of an integer operand of ``t`` (None: unknown)."""
    if x.type is INT_LITERAL:
        if x.code.startswith("INT64_C("):
            return abs(int(x.code[len("INT64_C(") : -1]))
        return None
    return magnitude(t) if x.clean else None


def _literal_in(x: CExpr, t: Elementary) -> bool:
    """Whether an untyped literal is a value of ``t`` (a negative one is not written INT64_C)."""
    m = _magnitude(x, t)
    return m is not None and m <= magnitude(t)


def has_effects(code: str) -> bool:
    """Whether C text may fault or call a FUNCTION (whose VAR_IN_OUT may write):
    where C leaves an order open, such operands are sequenced as Python evaluates them."""
    return "pk_" in code or "F_" in code


def function_outputs(fn: PouType) -> list[VarDecl]:
    """What a FUNCTION gives back beside its value (as statements.PouCompiler)."""
    return [
        v
        for v in fn.vars.values()
        if v.section == "output" or (v.section == "in_out" and is_scalar(v.type))
    ]


def _needs_init(t: Type) -> bool:
    return isinstance(t, (StructType, PouType)) or (
        isinstance(t, ArrayType) and _needs_init(t.elem)
    )


def _members(pou: PouType) -> list[VarDecl]:
    return [v for v in pou.vars.values() if v.section != "temp"]


@dataclass
class ModuleEmitter:
    """The whole C program: types in dependency order, then functions."""

    decls: Declarations
    types: list[str] = field(default_factory=list)
    inits: list[str] = field(default_factory=list)
    protos: list[str] = field(default_factory=list)
    bodies: list[str] = field(default_factory=list)
    layout: dict[str, tuple[tuple[str, str], ...]] = field(default_factory=dict)
    sites: list[str] = field(default_factory=list)
    done: set[str] = field(default_factory=set)
    r2i: set[tuple[int, bool]] = field(default_factory=set)
    #: the FB or PROGRAM of each C_<NAME> struct (its initial values may name its constants)
    _owner: dict[str, PouType] = field(default_factory=dict)

    def site(self, message: str) -> int:
        self.sites.append(message)
        return len(self.sites) - 1

    # -- types ---------------------------------------------------------------

    def need_type(self, t: Type) -> None:
        if isinstance(t, ArrayType):
            self.need_type(t.elem)
        elif isinstance(t, StructType):
            name = f"S_{t.name.upper()}"
            if name in self.done:
                return
            self.done.add(name)
            for m in t.fields.values():
                self.need_type(m.type)
            self._struct(name, list(t.fields.values()), t.name)
        elif isinstance(t, PouType):
            self.need_pou(t)
        elif isinstance(t, Elementary):
            c_type(t)

    def _struct(self, name: str, members: list[VarDecl], path: str) -> None:
        """The C struct of a STRUCT, FB or PROGRAM (``name``), its layout and its initialiser."""
        fields, layout = [], []
        own = []
        for m in members:
            if m.section == "in_out" and not is_scalar(m.type):
                fields.append(f"    {c_decl(m.type, f'(*m_{m.key})')};")
                layout.append((m.key, f"*{layout_spec(m.type)}"))
                own.append(m)
            else:
                fields.append(f"    {c_decl(m.type, 'm_' + m.key)};")
                layout.append((m.key, layout_spec(m.type)))
        for m in own:  # what an in-out refers to until a call binds it
            fields.append(f"    {c_decl(m.type, 'pk_own_' + m.key)};")
            layout.append((f"pk_own_{m.key}", layout_spec(m.type)))
        if not fields:
            fields.append("    uint8_t pk_empty;")
            layout.append(("pk_empty", "USINT"))
        self.types.append(f"struct {name} {{\n" + "\n".join(fields) + "\n};")
        self.layout[name] = tuple(layout)
        comp = CCompiler(self, None, path)
        comp.lines.append(f"static void I_{name}({name} *s) {{")
        for m in members:
            if m.section == "in_out" and not is_scalar(m.type):
                comp.init_into(f"s->pk_own_{m.key}", m.type, m.init)
                comp.line(f"s->m_{m.key} = &s->pk_own_{m.key};")
            else:
                comp.pou = self._owner.get(name)
                comp.py = ExpressionCompiler(self.decls, comp.pou, path)
                comp.init_into(f"s->m_{m.key}", m.type, m.init)
        comp.lines.append("}")
        self.protos.append(f"static void I_{name}({name} *s);")
        self.inits.append("\n".join(comp.lines))

    def need_pou(self, pou: PouType) -> None:
        key = f"P_{pou.key}"
        if key in self.done:
            return
        self.done.add(key)
        if pou.native and pou.kind == "FUNCTION_BLOCK":
            if pou.key not in NATIVE_BODIES:
                raise Refused(f"the C program does not support the standard block {pou.name}")
            self._struct(f"C_{pou.key}", list(pou.vars.values()), pou.file)
            return
        for var in pou.vars.values():
            self.need_type(var.type)
        if pou.return_type is not None:
            self.need_type(pou.return_type)
        if pou.kind == "FUNCTION":
            if pou.native:
                return  # a generated table's function: written by emit()
            self._function(pou)
        else:
            self._owner[f"C_{pou.key}"] = pou
            self._struct(f"C_{pou.key}", _members(pou), pou.file)
            self._body(pou)

    def _body(self, pou: PouType) -> None:
        comp = CCompiler(self, pou, pou.file)
        for var in pou.vars.values():
            if var.section == "temp":
                comp.line(
                    f"{c_decl(var.type, 'v_' + var.key)} = {comp.init_code(var.type, var.init)};"
                )
        comp.statements(pou.node.body)
        self.protos.append(f"static void B_{pou.key}(C_{pou.key} *s);")
        self.bodies.append(
            f"static void B_{pou.key}(C_{pou.key} *s) {{\n" + "\n".join(comp.lines) + "\n}"
        )

    def signature(self, pou: PouType) -> str:
        params = []
        for p in pou.params:
            if p.section == "in_out" and not is_scalar(p.type):
                params.append(c_decl(p.type, f"(*v_{p.key})"))
            elif isinstance(p.type, ArrayType):
                raise Refused(
                    f"{pou.file}: the C program does not support an array passed by value"
                )
            else:
                params.append(c_decl(p.type, f"v_{p.key}"))
        for v in function_outputs(pou):
            params.append(f"{c_decl(v.type, '*o_' + v.key)}")
        assert pou.return_type is not None  # a FUNCTION returns a value
        if isinstance(pou.return_type, ArrayType):
            raise Refused(f"{pou.file}: the C program does not support an array result")
        return f"static {c_type(pou.return_type)} F_{pou.key}({', '.join(params) or 'void'})"

    def _function(self, pou: PouType) -> None:
        comp = CCompiler(self, pou, pou.file)
        assert pou.return_type is not None
        comp.line(f"{c_decl(pou.return_type, 'r_')};")
        comp.line("memset(&r_, 0, sizeof r_);")
        if not is_scalar(pou.return_type):  # a structure's declared initial values
            comp.init_into("r_", pou.return_type, None)
        for var in pou.vars.values():
            if var.section in ("input", "in_out"):
                continue
            comp.line(f"{c_decl(var.type, 'v_' + var.key)};")
            if is_scalar(var.type):
                comp.line(f"v_{var.key} = {comp.init_code(var.type, var.init)};")
            else:
                comp.line(f"memset(&v_{var.key}, 0, sizeof v_{var.key});")
                comp.init_into(f"v_{var.key}", var.type, var.init)
        comp.statements(pou.node.body)
        comp.lines.append("  pk_return:")
        for v in function_outputs(pou):
            comp.line(
                f"*o_{v.key} = v_{v.key};"
                if is_scalar(v.type)
                else f"memmove(o_{v.key}, &v_{v.key}, sizeof v_{v.key});"
            )
        comp.line("return r_;")
        self.protos.append(self.signature(pou) + ";")
        self.bodies.append(self.signature(pou) + " {\n" + "\n".join(comp.lines) + "\n}")


def _table_function(module: ModuleEmitter, decls: Declarations, fn, path: str) -> None:
    """A generated table's FUNCTION: its stores, as tables.native_function writes them."""
    pou = decls.pous[fn.name.upper()]
    lines = []
    where = f"{path}: {fn.name}"
    for store in fn.stores:
        swhere = f"{where}: {store}"
        key, index0, t = _target(pou, store, swhere)
        value = _fit(store.value, t, swhere)
        if t.kind == "bool":
            text = "1" if value else "0"
        elif t.kind == "real":
            text = _real_literal(float(value))
            text = f"(float){text}" if t.bits == 32 else text
        else:
            text = _int_literal(int(value))
        index = "" if index0 is None else f"[{index0}]"
        lines.append(f"    v_{store.root.upper()}->m_{key}{index} = {text};")
    lines.append("    return 1;")
    module.protos.append(module.signature(pou) + ";")
    module.bodies.append(module.signature(pou) + " {\n" + "\n".join(lines) + "\n}")


RUNTIME = r"""
#include <stdint.h>
#include <string.h>
#include <stdlib.h>
#include <math.h>
#include <setjmp.h>
#define PK_API __attribute__((visibility("default")))

typedef struct pk_state pk_state;
static pk_state *pk_cur;
static jmp_buf pk_jmp;
static int pk_fault_code;
static int pk_fault_site;
static int64_t pk_fault_index;

__attribute__((noreturn, noinline)) static void pk_fault(int code, int site, int64_t index) {
    pk_fault_code = code;
    pk_fault_site = site;
    pk_fault_index = index;
    longjmp(pk_jmp, 1);
}

static inline int64_t pk_ix(int64_t i, int64_t lo, int64_t hi, int site) {
    if (__builtin_expect(i < lo || i > hi, 0)) pk_fault(PK_FAULT_INDEX, site, i);
    return i - lo;
}

static inline int64_t pk_div(int64_t a, int64_t b, int site) {
    if (__builtin_expect(b == 0, 0)) pk_fault(PK_FAULT_DIVISION, site, 0);
    if (b == -1) return (int64_t)(0 - (uint64_t)a);  /* INT64_MIN / -1 wraps */
    return a / b;  /* C truncates toward zero, as values.c_div */
}

static inline int64_t pk_mod(int64_t a, int64_t b) {
    if (b == 0 || b == -1) return 0;  /* matiec's MOD: 0 for a zero divisor */
    return a % b;  /* the sign of a, as values.c_mod */
}

/* TIME as matiec's IEC_TIMESPEC, with values.py's helpers */
typedef struct { int64_t s; int64_t ns; } pk_time;
#define PK_NS INT64_C(1000000000)
#define PK_TIME_ZERO ((pk_time){0, 0})
static pk_time pk_now;

static inline pk_time pk_tnorm(int64_t s, int64_t ns) {
    if (ns < -PK_NS || (s > 0 && ns < 0)) { s -= 1; ns += PK_NS; }
    if (ns > PK_NS || (s < 0 && ns > 0)) { s += 1; ns -= PK_NS; }
    return (pk_time){s, ns};
}
static inline pk_time pk_tadd(pk_time a, pk_time b) { return pk_tnorm(a.s + b.s, a.ns + b.ns); }
static inline pk_time pk_tsub(pk_time a, pk_time b) { return pk_tnorm(a.s - b.s, a.ns - b.ns); }
static inline int64_t pk_tcmp(pk_time a, pk_time b) { return a.s == b.s ? a.ns - b.ns : a.s - b.s; }
static inline pk_time pk_tneg(pk_time a) { return (pk_time){-a.s, -a.ns}; }
"""


RUNTIME_AFTER = r"""
/* values.c_trunc to 32 bits */
static inline int64_t pk_trunc32(double x) {
    if (x != x || !(x >= -2147483648.0 && x < 2147483648.0)) return INT32_MIN;
    return (int64_t)x;
}
static pk_time pk_tmul(pk_time a, double k) {
    double s_f = (double)a.s * k;
    int64_t s = pk_trunc(s_f);
    int64_t n = pk_trunc32((double)a.ns * k);
    int64_t quot = n / PK_NS;
    int64_t rem = n - quot * PK_NS;
    return pk_tnorm(s + quot, pk_trunc((double)rem + (s_f - (double)s) * 1e9));
}
static pk_time pk_tdiv(pk_time a, double k, int site) {
    if (k == 0.0) pk_fault(PK_FAULT_TIME_DIVISION, site, 0);
    double s_f = (double)a.s / k;
    int64_t s = pk_trunc(s_f);
    return pk_tnorm(s, pk_trunc((double)a.ns / k + (s_f - (double)s) * 1e9));
}
static inline double pk_t2r(pk_time t) { return (double)t.s + (double)t.ns / 1e9; }
static inline pk_time pk_r2t(double x) {
    int64_t sec = pk_trunc(x);
    return (pk_time){sec, pk_trunc((x - (double)pk_trunc(x)) * 1e9)};
}
"""

RUNTIME_REST = r"""
static inline int64_t pk_abs(int64_t a) { return a < 0 ? (int64_t)(0 - (uint64_t)a) : a; }

/* values.c_trunc: truncation toward zero; NaN and values beyond int64 give INT64_MIN */
static inline int64_t pk_trunc(double x) {
    if (x != x || !(x >= -9223372036854775808.0 && x < 9223372036854775808.0)) return INT64_MIN;
    return (int64_t)x;
}

static inline int64_t pk_cdiv2(int64_t n) { return n / 2 * 2; }

/* values.real_to_int: REAL_TO_<int> as matiec's __real_to_sint/__real_to_uint */
static int64_t pk_real_to_int(double x, int is_signed) {
    double y;
    if (x >= 0) y = x + 0.5;
    else if (is_signed) y = x - 0.5;
    else return 0;
    if (isfinite(y) && fmod(y, 1.0) == 0.0) return pk_cdiv2(pk_trunc(y));
    return pk_trunc(y);
}

/* values.real_to_int_of: the common case inline, the rest as real_to_int */
static inline int64_t pk_r2i(double x, int is_signed, double lo, double hi) {
    double y;
    if (x >= 0) y = x + 0.5;
    else if (is_signed) y = x - 0.5;
    else return 0;
    if (lo < y && y < hi) {
        int64_t n = (int64_t)y;
        return (double)n == y ? pk_cdiv2(n) : n;
    }
    return pk_real_to_int(x, is_signed);
}
"""


def _r2i_helpers(pairs: set[tuple[int, bool]]) -> list[str]:
    out = []
    for bits, signed in sorted(pairs):
        lo = float(-(1 << (bits - 1))) - 1.0 if signed else -1.0
        hi = min(float(1 << (bits - 1)) if signed else float(1 << bits), 2.0**63)
        name = f"pk_r2i_{'s' if signed else 'u'}{bits}"
        out.append(
            f"static inline int64_t {name}(double x) "
            f"{{ return pk_r2i(x, {int(signed)}, {lo!r}, {hi!r}); }}"
        )
    return out


def _image_copies(io: tuple[IoPoint, ...]) -> tuple[list[str], list[str], int, int]:
    """The C statements copying the input image into the instance and the
    outputs into the output image, and the images' sizes (struct ``=`` layout)."""
    ins, outs = [], []
    offsets = {"input": 0, "output": 0}
    for p in io:
        if p.direction not in offsets:
            continue
        if p.type not in IMAGE_CODES:
            raise Refused(f"the C program has no image of a located {p.type}")
        offset = offsets[p.direction]
        size = struct.calcsize("=" + IMAGE_CODES[p.type])
        key = p.name.upper()
        if p.direction == "input":
            if p.type == "BOOL":
                ins.append(f"    st->inst.m_{key} = st->in[{offset}] != 0;")
            else:
                ins.append(f"    memcpy(&st->inst.m_{key}, st->in + {offset}, {size});")
        else:
            if p.type == "BOOL":
                outs.append(f"    st->out[{offset}] = st->inst.m_{key} != 0;")
            else:
                outs.append(f"    memcpy(st->out + {offset}, &st->inst.m_{key}, {size});")
        offsets[p.direction] = offset + size
    return ins, outs, offsets["input"], offsets["output"]


def emit(
    decls: Declarations,
    program: PouType,
    tables: list[tuple[str, GeneratedTables]],
    io: tuple[IoPoint, ...],
) -> CProgram:
    """The C program of ``program`` (and every POU and type it reaches), or
    :class:`Refused` with the reason it cannot be written."""
    module = ModuleEmitter(decls)
    for path, generated in tables:
        for fn in table_functions(generated):
            for _, tname in fn.in_out:
                module.need_type(decls.named_type(tname, path))
    module.need_pou(program)
    for path, generated in tables:
        for fn in table_functions(generated):
            _table_function(module, decls, fn, path)
    ins, outs, n_in, n_out = _image_copies(io)
    name = f"C_{program.key}"
    head = [
        f"#define PK_FAULT_INDEX {FAULT_INDEX}\n#define PK_FAULT_DIVISION {FAULT_DIVISION}\n"
        f"#define PK_FAULT_TIME_DIVISION {FAULT_TIME_DIVISION}",
        RUNTIME,
        RUNTIME_REST,
        RUNTIME_AFTER,
    ]
    head += [f"typedef struct {n} {n};" for n in module.layout]
    head += module.types
    head += _r2i_helpers(module.r2i)
    head += module.protos
    state = f"""
struct pk_state {{
    {name} inst;
    uint8_t in[{max(1, n_in)}];
    uint8_t out[{max(1, n_out)}];
    int64_t scans;
    int64_t tick_ns;
    int fault, site;
    int64_t index;
}};

PK_API void pk_read_inputs(pk_state *st) {{
{chr(10).join(ins)}
}}

PK_API void pk_write_outputs(pk_state *st) {{
{chr(10).join(outs)}
}}

PK_API pk_state *pk_new(void) {{
    pk_state *st = calloc(1, sizeof *st);
    if (st == NULL) return NULL;
    I_{name}(&st->inst);
    pk_write_outputs(st);
{chr(10).join(_initial_inputs(io))}
    return st;
}}

PK_API void pk_delete(pk_state *st) {{ if (pk_cur == st) pk_cur = NULL; free(st); }}
PK_API void pk_select(pk_state *st) {{ pk_cur = st; }}
PK_API void *pk_instance(pk_state *st) {{ return &st->inst; }}
PK_API void *pk_inputs(pk_state *st) {{ return st->in; }}
PK_API void *pk_outputs(pk_state *st) {{ return st->out; }}
PK_API int64_t pk_scans(pk_state *st) {{ return st->scans; }}
PK_API void pk_set_tick(pk_state *st, int64_t tick_ns) {{ st->tick_ns = tick_ns; }}
PK_API void pk_set_scans(pk_state *st, int64_t n) {{ st->scans = n; }}
PK_API int pk_faulted(pk_state *st) {{ return st->fault; }}
PK_API int pk_fault_of(pk_state *st, int64_t *index) {{
    int code = st->fault;
    *index = st->index;
    st->fault = 0;
    return code == 0 ? -1 : st->site;
}}
PK_API int pk_fault_kind(pk_state *st) {{ return st->fault; }}
PK_API size_t pk_sizeof_instance(void) {{ return sizeof({name}); }}

/* One scan of the selected state: inputs in, the body, outputs out; a fault
   stops the scan where it happened and every later scan does nothing until
   the fault is read (pk_fault_of). */
PK_API void scan(void) {{
    pk_state *st = pk_cur;
    if (st == NULL || st->fault) return;
    if (setjmp(pk_jmp)) {{
        st->fault = pk_fault_code;
        st->site = pk_fault_site;
        st->index = pk_fault_index;
        return;
    }}
    pk_read_inputs(st);
    int64_t ns = st->scans * st->tick_ns;  /* values.time_from_ns */
    pk_now = (pk_time){{ns / PK_NS, ns % PK_NS}};
    B_{program.key}(&st->inst);
    pk_write_outputs(st);
    st->scans++;
}}
"""
    source = "\n".join(head + module.inits + module.bodies + [state]) + "\n"
    layout = tuple(module.layout.items())
    return CProgram(source, tuple(module.sites), layout, name)


def _initial_inputs(io: tuple[IoPoint, ...]) -> list[str]:
    """The input image starts as the instance's inputs (native.native_scan packs them)."""
    out, offset = [], 0
    for p in io:
        if p.direction != "input":
            continue
        size = struct.calcsize("=" + IMAGE_CODES[p.type])
        key = p.name.upper()
        if p.type == "BOOL":
            out.append(f"    st->in[{offset}] = st->inst.m_{key} != 0;")
        else:
            out.append(f"    memcpy(st->in + {offset}, &st->inst.m_{key}, {size});")
        offset += size
    return out


def refusal(exc: BaseException) -> str:
    """The one-line reason of a refusal."""
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__
