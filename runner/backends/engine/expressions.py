"""Compiling ST expressions to Python text, typed at compile time.

Expressions are typed so that the generated text applies C's arithmetic exactly
where matiec's C would (see ``values.py``): float32 rounding after REAL
operations, wrapping of 32/64-bit integers after every operation and of every
integer on store, C division and MOD, matiec's TIME pairs.  Nothing is looked up
by name at scan time.  Where a call of a runtime helper costs more than its work
(the scan is dominated by interpreter overhead per call), the same operation is
written out inline: float32 rounding (a store into a C float read back),
REAL division (Python's ``/`` unless the divisor is zero), an integer to REAL
within +-2**24 (exact there), REAL to an integer through a helper per type
with its common case first, a widening integer conversion without a wrap, OR
of equalities with constants as one ``in`` (enumerations too), and the
standard functions' forms of :mod:`runner.backends.engine.standard`.  tests/backends/test_engine_fastpath.py
checks each form against the helper it replaces.
"""

from __future__ import annotations

import ast
from typing import Any, ClassVar

from blark import transform as tf

from codegen.errors import PickarmError
from runner.backends.engine.declarations import (
    Declarations,
    Unsupported,
    node_line,
    upper_key,
)
from runner.backends.engine.pytext import (
    BOOL,
    SIMPLE_NAME,
    TIME,
    Expr,
    default_code,
    f32_text,
    fold_constant,
    is_int_literal,
    is_literal,
    is_scalar,
    once,
    simple,
    wrapped,
)
from runner.backends.engine.standard import STANDARD
from runner.backends.engine.types import (
    ArrayType,
    EnumType,
    PouType,
    StructType,
    Type,
    VarDecl,
    same_type,
)
from runner.backends.engine.values import (
    C_INT,
    ELEMENTARY,
    INT_LITERAL,
    REAL_LITERAL,
    Elementary,
    duration_literal,
    holds_every_value,
    magnitude,
    promoted_fits,
    real_to_int_helper,
    wrapper_source,
    wraps_each_operation,
)
from runner.backends.engine.values import f32 as _f32_const


class ExpressionCompiler:
    """Compiles the expressions and initial values of one POU (or of a structure's
    initialiser) to Python; statements.PouCompiler adds the statements."""

    _COMPARE: ClassVar[dict[str, str]] = {
        "=": "==",
        "<>": "!=",
        "<": "<",
        ">": ">",
        "<=": "<=",
        ">=": ">=",
    }

    def __init__(
        self,
        decls: Declarations,
        pou: PouType | None,
        path: str,
        instance: str = "s",
        prefix: str = "",
    ) -> None:
        self.decls = decls
        self.pou = pou
        self.path = path
        self.tmp = 0
        self.loop_depth = 0
        # In an FB or PROGRAM body: the variables bound to Python locals ``v_<KEY>``
        # (names.local_variables) and those of them the body used.
        self.locals: frozenset[str] = frozenset()
        self.used: set[str] = set()
        # The Python name of the instance whose body this is (``s``, the body's
        # parameter, or the caller's local of it where the body is written out
        # in its caller), and the prefix that keeps such a body's locals and
        # temporaries apart from the caller's.
        self.instance = instance
        self.prefix = prefix

    # -- helpers ---------------------------------------------------------------

    def where(self, node) -> str:
        line = node_line(node)
        return f"{self.path}:{line}" if line else self.path

    def fail(self, node, message: str) -> PickarmError:
        return PickarmError(f"{self.where(node)}: {message}")

    def unsupported(self, node, what: str) -> Unsupported:
        return Unsupported(f"{self.where(node)}: unsupported {what}")

    def temp(self) -> str:
        self.tmp += 1
        return f"_t{self.prefix}{self.tmp}"

    @property
    def in_function(self) -> bool:
        return self.pou is not None and self.pou.kind == "FUNCTION"

    def local_name(self, var: VarDecl) -> str:
        return f"v_{self.prefix}{var.key}"

    def var_code(self, var: VarDecl) -> str:
        if self.in_function or var.section == "temp":
            return self.local_name(var)  # a VAR_TEMP lives for one call: a Python local
        if var.key in self.locals:
            self.used.add(var.key)
            return self.local_name(var)
        return f"{self.instance}.{var.key}"

    # -- conversion on store ---------------------------------------------------

    def convert(self, expr: Expr, target: Type, node, what: str = "assign") -> str:
        """Text of ``expr`` converted to ``target`` as a C store would."""
        src = expr.type
        if isinstance(target, EnumType):
            if src is target:
                return expr.code
            raise self.fail(node, f"type mismatch: cannot {what} {src} to {target}")
        if not isinstance(target, Elementary):
            if same_type(src, target):
                return f"_copy({expr.code})"
            raise self.fail(node, f"type mismatch: cannot {what} {src} to {target}")
        if not isinstance(src, Elementary):
            raise self.fail(node, f"type mismatch: cannot {what} {src} to {target.name}")
        ok = (
            src.name == target.name
            or (src is INT_LITERAL and target.kind in ("int", "bits"))
            or (src is REAL_LITERAL and target.kind == "real")
        )
        if not ok:
            raise self.fail(
                node,
                f"type mismatch: cannot {what} {src.name} to {target.name}"
                " (write an explicit conversion)",
            )
        if expr.clean and src.name == target.name:
            return expr.code
        folded = fold_constant(expr.code, target)
        if folded is not None:
            return folded
        template = wrapper_source(target)
        if template is None or target.kind == "bool":  # LREAL, TIME, BOOL: nothing to do
            return expr.code
        return template.format(expr.code)

    # -- expressions -------------------------------------------------------------

    def expr(self, node) -> Expr:
        method = getattr(self, f"_e_{type(node).__name__}", None)
        if method is None:
            raise self.unsupported(node, f"expression {type(node).__name__}")
        return method(node)

    def _e_Integer(self, node) -> Expr:
        value = int(str(node.value).replace("_", ""), node.base)
        if node.type_name is not None:
            t = ELEMENTARY.get(upper_key(node.type_name))
            if t is None or t.kind not in ("int", "bits", "real"):
                raise self.unsupported(node, f"typed literal {node.type_name}#")
            if t.kind == "real":
                return (
                    Expr(repr(float(value)), t)
                    if t.bits == 64
                    else Expr(repr(_f32_const(float(value))), t)
                )
            return Expr(repr(value), t, clean=False)
        return Expr(repr(value), INT_LITERAL)

    _e_BinaryInteger = _e_OctalInteger = _e_HexInteger = _e_Integer

    def _e_BitString(self, node) -> Expr:
        value = int(str(node.value).replace("_", ""), node.base)
        tname = upper_key(node.type_name) if node.type_name is not None else None
        if tname is None:
            return Expr(repr(value), INT_LITERAL)
        t = ELEMENTARY.get(tname)
        if t is None:
            raise self.unsupported(node, f"typed literal {tname}#")
        return Expr(repr(value), t, clean=False)

    _e_BinaryBitString = _e_OctalBitString = _e_HexBitString = _e_BitString

    def _e_Real(self, node) -> Expr:
        value = float(str(node.value).replace("_", ""))
        if node.type_name is not None:
            t = ELEMENTARY.get(upper_key(node.type_name))
            if t is None or t.kind != "real":
                raise self.unsupported(node, f"typed literal {node.type_name}#")
            # REAL#x is C ((REAL)x): a float
            return Expr(repr(_f32_const(value)) if t.bits == 32 else repr(value), t)
        return Expr(repr(value), REAL_LITERAL)  # a C double, as matiec prints it

    def _e_Boolean(self, node) -> Expr:
        text = str(node.value).upper()
        return Expr("True" if text in ("TRUE", "1") else "False", BOOL)

    def _e_Duration(self, node) -> Expr:
        value = duration_literal(
            node.negative, node.days, node.hours, node.minutes, node.seconds, node.milliseconds
        )
        return Expr(repr(value), TIME)

    def _e_String(self, node) -> Expr:
        raise self.unsupported(node, "STRING")

    def _e_ParenthesizedExpression(self, node) -> Expr:
        inner = self.expr(node.expr)
        return Expr(f"({inner.code})", inner.type, inner.clean, inner.members_of)

    def _e_SimpleVariable(self, node) -> Expr:
        if node.dereferenced:
            raise self.unsupported(node, "dereference ^")
        key = upper_key(node.name)
        pou = self.pou
        if pou is not None:
            if pou.kind == "FUNCTION" and key == pou.key:
                return Expr("r_", pou.return_type)
            var = pou.vars.get(key)
            if var is not None:
                if var.section == "constant" and is_scalar(var.type) and var.init is not None:
                    folded = self.init_code(var.type, var.init)
                    if is_literal(folded):
                        return Expr(folded, var.type)  # a VAR CONSTANT is its value
                return Expr(self.var_code(var), var.type)
        if key in self.decls.enum_values:
            enum, ordinal = self.decls.enum_values[key]
            return Expr(repr(ordinal), enum)
        raise self.fail(node, f"unknown variable {node.name}")

    def _e_EnumeratedValue(self, node) -> Expr:
        """``E#A`` or a bare name in a CASE label (a constant or an enumeration value)."""
        if node.value is not None:
            raise self.unsupported(node, "enumeration value with a number")
        key = upper_key(node.name)
        if node.type_name is not None:
            enum = self.decls.named_type(str(node.type_name), self.where(node))
            if not isinstance(enum, EnumType) or key not in enum.values:
                raise self.fail(node, f"{node.type_name} has no value {node.name}")
            return Expr(repr(enum.values[key]), enum)
        return self._e_SimpleVariable(tf.SimpleVariable(node.name, False, meta=node.meta))

    def _e_MultiElementVariable(self, node) -> Expr:
        if node.dereferenced:
            raise self.unsupported(node, "dereference ^")
        base = self.expr(node.name)
        code, t = base.code, base.type
        for element in node.elements:
            if isinstance(element, tf.FieldSelector):
                if element.dereferenced:
                    raise self.unsupported(node, "dereference ^")
                fkey = upper_key(element.field.name)
                if isinstance(t, StructType) and fkey in t.fields:
                    code, t = f"{code}.{fkey}", t.fields[fkey].type
                elif (
                    isinstance(t, PouType)
                    and t.kind == "FUNCTION_BLOCK"
                    and fkey in t.vars
                    and t.vars[fkey].section in ("input", "output", "in_out")
                ):
                    code, t = f"{code}.{fkey}", t.vars[fkey].type
                elif isinstance(t, EnumType) and fkey in t.values:
                    raise self.unsupported(node, "enumeration value as E.A (write E#A)")
                else:
                    raise self.fail(node, f"{t} has no member {element.field.name}")
            elif isinstance(element, tf.SubscriptList):
                if element.dereferenced:
                    raise self.unsupported(node, "dereference ^")
                for sub in element.subscripts:
                    if not isinstance(t, ArrayType):
                        raise self.fail(node, f"{t} is not an array")
                    code = f"{code}[{self.index(sub, t, node)}]"
                    t = t.elem
            else:
                raise self.unsupported(node, type(element).__name__)
        return Expr(code, t)

    def index(self, sub, arr: ArrayType, node) -> str:
        """Bounds-checked zero-based index text; out of range faults with file:line."""
        idx = self.expr(sub)
        if not isinstance(idx.type, Elementary) or idx.type.kind not in ("int", "bits"):
            raise self.fail(node, f"array index must be an integer, got {idx.type}")
        if idx.type is INT_LITERAL and is_int_literal(idx.code):
            value = ast.literal_eval(idx.code)  # a negative one is ``(-1)``
            if not arr.lo <= value <= arr.hi:
                raise self.fail(node, f"index {value} outside [{arr.lo}..{arr.hi}]")
            return repr(value - arr.lo)
        t = self.temp()
        shifted = t if arr.lo == 0 else f"{t} - {arr.lo}"
        return (
            f"{shifted} if {arr.lo} <= ({t} := {idx.code}) <= {arr.hi} "
            f"else _oob({t}, {arr.lo}, {arr.hi}, {self.where(node)!r})"
        )

    def _e_UnaryOperation(self, node) -> Expr:
        op = str(node.op).upper()
        inner = self.expr(node.expr)
        t = inner.type
        if op == "NOT":
            if t is BOOL:
                return Expr(f"(not {inner.code})", BOOL)
            if isinstance(t, Elementary) and t.kind == "bits":
                return Expr(f"(~{inner.code} & {(1 << t.bits) - 1})", t)
            raise self.fail(node, f"NOT needs BOOL or a bit string, got {t}")
        if op == "+":
            return inner
        if op == "-":
            if not isinstance(t, Elementary):
                raise self.fail(node, f"cannot negate {t}")
            if t.kind == "time":
                return Expr(f"_tneg({inner.code})", TIME)
            if t.kind == "real":
                return Expr(f"(-{inner.code})", t, inner.clean)
            if t.kind == "int":
                if t is INT_LITERAL:
                    return Expr(f"(-{inner.code})", t)
                if wraps_each_operation(t):
                    return Expr(wrapped(t, f"-{inner.code}"), t)
                return Expr(f"(-{inner.code})", t, clean=False)
            raise self.fail(node, f"cannot negate {t}")
        raise self.unsupported(node, f"unary operator {op}")

    def _e_BinaryOperation(self, node) -> Expr:
        op = str(node.op).upper()
        left, right = self.expr(node.left), self.expr(node.right)
        if op in ("AND", "OR", "XOR", "&"):
            return self._logical(node, "AND" if op == "&" else op, left, right)
        if op in self._COMPARE:
            return self._compare(node, op, left, right)
        if op in ("+", "-", "*", "/", "MOD"):
            return self._arith(node, op, left, right)
        raise self.unsupported(node, f"operator {op}")

    def _logical(self, node, op, left: Expr, right: Expr) -> Expr:
        lt, rt = left.type, right.type
        if lt is BOOL and rt is BOOL:
            a, b = left.members_of, right.members_of
            if op == "OR" and a is not None and b is not None and a[0] == b[0]:
                labels = a[1] + b[1]
                return Expr(f"({a[0]} in ({', '.join(labels)}))", BOOL, members_of=(a[0], labels))
            py = {"AND": "and", "OR": "or", "XOR": "!="}[op]
            return Expr(f"({left.code} {py} {right.code})", BOOL)
        t = self._common(node, lt, rt, op)
        assert isinstance(t, Elementary)  # an enumeration only compares
        if t.kind != "bits" and t is not INT_LITERAL:
            raise self.fail(node, f"{op} needs BOOL or bit strings, got {lt} and {rt}")
        py = {"AND": "&", "OR": "|", "XOR": "^"}[op]
        # an operand outside the type's range (an untyped literal such as the
        # -1 of WORD OR -1, or an unclean result) can leave it: wrapped when
        # stored, as C's conversion does
        mask = (1 << t.bits) - 1
        clean = all(
            x.clean and (x.type is not INT_LITERAL or (x.code.isdigit() and int(x.code) <= mask))
            for x in (left, right)
        )
        return Expr(f"({left.code} {py} {right.code})", t, clean)

    def _common(self, node, lt, rt, op) -> Elementary | EnumType:
        """The operation type of two operands, refusing mixes matiec refuses."""
        if not (isinstance(lt, Elementary) and isinstance(rt, Elementary)):
            if isinstance(lt, EnumType) and lt is rt and op in ("=", "<>"):
                return lt
            raise self.fail(node, f"operator {op} cannot take {lt} and {rt}")
        if lt.name == rt.name:
            return lt
        if lt is INT_LITERAL and rt.kind in ("int", "bits", "real"):
            return rt
        if rt is INT_LITERAL and lt.kind in ("int", "bits", "real"):
            return lt
        # A REAL with an untyped real literal is a REAL to IEC (matiec types the
        # literal so), computed in double by C: _arith marks it not clean.
        if lt is REAL_LITERAL and rt.kind == "real":
            return rt
        if rt is REAL_LITERAL and lt.kind == "real":
            return lt
        if lt.kind == "real" and rt.kind == "real":
            return ELEMENTARY["LREAL"]
        raise self.fail(
            node, f"type mismatch: {lt.name} {op} {rt.name} (write an explicit conversion)"
        )

    def _compare(self, node, op, left: Expr, right: Expr) -> Expr:
        t = self._common(node, left.type, right.type, op)
        py = self._COMPARE[op]
        if isinstance(t, Elementary) and t.kind == "time":
            return Expr(f"(_tcmp({left.code}, {right.code}) {py} 0)", BOOL)
        members_of = None
        integral = isinstance(t, EnumType) or (
            isinstance(t, Elementary) and t.kind in ("int", "bits")
        )
        if (
            op == "="
            and integral
            and SIMPLE_NAME.fullmatch(left.code)
            and is_int_literal(right.code)
        ):
            members_of = (left.code, (right.code,))
        return Expr(f"({left.code} {py} {right.code})", BOOL, members_of=members_of)

    def _arith(self, node, op, left: Expr, right: Expr) -> Expr:
        lt, rt = left.type, right.type
        if (
            lt is TIME
            and op in ("*", "/")
            and isinstance(rt, Elementary)
            and rt.kind in ("int", "real")
        ):
            helper = "_tmul" if op == "*" else "_tdiv"  # matiec MUL_TIME / DIV_TIME
            return Expr(f"{helper}({left.code}, {right.code})", TIME)
        if rt is TIME and op == "*" and isinstance(lt, Elementary) and lt.kind in ("int", "real"):
            return Expr(f"_tmul({right.code}, {left.code})", TIME)
        t = self._common(node, left.type, right.type, op)
        a, b = left.code, right.code
        if isinstance(t, EnumType) or t.kind == "bool":
            raise self.fail(node, f"operator {op} cannot take {left.type}")
        if t.kind == "time":
            if op == "+" and left.type is TIME and right.type is TIME:
                return Expr(f"_tadd({a}, {b})", TIME)
            if op == "-" and left.type is TIME and right.type is TIME:
                return Expr(f"_tsub({a}, {b})", TIME)
            raise self.unsupported(node, f"TIME {op} other than TIME + TIME and TIME - TIME")
        if t.kind == "real":
            if op == "MOD":
                raise self.fail(node, "MOD needs integers")
            text = self._real_division(a, b) if op == "/" else f"({a} {op} {b})"
            if t.bits == 64:
                return Expr(text, t)
            # float op float is float in C, rounded at once; as soon as a double
            # (an untyped literal, or a result that involved one) takes part, C
            # computes in double and rounds only on the store.
            in_float = all(x.clean and x.type is not REAL_LITERAL for x in (left, right))
            if in_float:
                return Expr(f32_text(text), t)
            return Expr(text, t, clean=False)
        # integers and bit strings
        unsigned = t.kind == "bits" or (t.kind == "int" and not t.signed)
        positive_literal = (
            right.type is INT_LITERAL and right.code.isdigit() and int(right.code) > 0
        )
        if op in ("/", "MOD") and unsigned and positive_literal and left.clean:
            # floor division is C's only for a dividend in the type's range (not
            # negative); an unclean one, such as USINT 3 - 5, is C's int -2
            return Expr(f"({a} {'//' if op == '/' else '%'} {b})", t, left.clean)
        if op == "/":
            text = f"_idiv({a}, {b}, {self.where(node)!r})"
        elif op == "MOD" and positive_literal:  # values.c_mod inline: the sign of a
            first, again = once(self, a)
            text = f"({again} % {b} if {first} >= 0 else -(-{again} % {b}))"
        elif op == "MOD":
            text = f"_imod({a}, {b})"
        else:
            text = f"({a} {op} {b})"
        if t is INT_LITERAL:
            return Expr(text, t)
        if wraps_each_operation(t):
            return Expr(wrapped(t, text), t)
        if op in ("+", "-", "*") and not promoted_fits(
            op, self._magnitude(left, t), self._magnitude(right, t)
        ):
            text = wrapped(C_INT, text)  # computed in C's int: wraps at 32 bits
        return Expr(text, t, clean=False)

    @staticmethod
    def _magnitude(x: Expr, t: Elementary) -> int | None:
        """A bound of the magnitude of an operand of ``t`` (None: unknown)."""
        if x.type is INT_LITERAL:
            return abs(ast.literal_eval(x.code)) if is_int_literal(x.code) else None
        return magnitude(t) if x.clean else None

    def _real_division(self, a: str, b: str) -> str:
        """``runtime._fdiv(a, b)`` inline: Python's ``/`` for a divisor other
        than zero (NaN and infinities divide as in C), the helper for a zero.
        ``a`` is evaluated before ``b``, as the call evaluates them; a plain
        variable or literal ``a`` is read after ``b`` only when ``b`` calls no
        FUNCTION (which could change it through a VAR_IN_OUT)."""
        tb = self.temp()
        if simple(a) and "F_" not in b:
            return f"({a} / {tb} if ({tb} := {b}) else _fdiv({a}, {tb}))"
        ta = self.temp()
        return f"({ta} / {tb} if (({ta} := {a}) or 1) and ({tb} := {b}) else _fdiv({ta}, {tb}))"

    def _e_FunctionCall(self, node) -> Expr:
        name = self._callee(node)
        key = name.upper()
        fn = self.decls.function(key)
        if fn is not None:
            outs = [
                v
                for v in fn.vars.values()
                if v.section == "output" or (v.section == "in_out" and is_scalar(v.type))
            ]
            if outs:
                raise self.unsupported(
                    node,
                    f"call of {fn.name} (it has outputs) inside an "
                    "expression; call it as a statement",
                )
            args = self._function_args(node, fn)
            return Expr(f"F_{key}({', '.join(args)})", fn.return_type)
        return self._standard_function(node, key)

    def _callee(self, node) -> str:
        if not isinstance(node.name, tf.SimpleVariable) or node.dereferenced:
            raise self.unsupported(node, "call of a non-simple name")
        return str(node.name.name)

    def _function_args(self, node, fn: PouType) -> list[str]:
        params = fn.params
        given: dict[str, Any] = {}
        positional = 0
        for p in node.parameters:
            if isinstance(p, tf.OutputParameterAssignment):
                continue
            if p.name is None:
                if positional >= len(params):
                    raise self.fail(node, f"too many arguments to {fn.name}")
                given[params[positional].key] = p.value
                positional += 1
            else:
                pkey = upper_key(p.name.name)
                if pkey in ("EN", "ENO"):
                    raise self.unsupported(node, "EN/ENO")
                if pkey not in fn.vars or fn.vars[pkey].section not in ("input", "in_out"):
                    raise self.fail(node, f"{fn.name} has no input {p.name.name}")
                given[pkey] = p.value
        args = []
        for param in params:
            if param.key not in given:
                if param.section == "in_out":
                    raise self.fail(node, f"{fn.name}: VAR_IN_OUT {param.name} not given")
                args.append(self.init_code(param.type, param.init))
                continue
            value = given[param.key]
            if param.section == "in_out" and not is_scalar(param.type):
                target = self.expr(value)
                if not same_type(target.type, param.type):
                    raise self.fail(
                        node, f"{fn.name}: {param.name} needs {param.type}, got {target.type}"
                    )
                args.append(target.code)  # by reference
            else:
                args.append(self.convert(self.expr(value), param.type, node, "pass"))
        return args

    # -- standard functions ---------------------------------------------------

    def _standard_function(self, node, key: str) -> Expr:
        args = []
        for p in node.parameters:
            if not isinstance(p, tf.InputParameterAssignment) or p.name is not None:
                raise self.unsupported(node, f"named or output arguments to {key}")
            args.append(self.expr(p.value))
        if "_TO_" in key:
            return self._conversion(node, key, args)
        handler = STANDARD.get(key)
        if handler is None:
            raise self.fail(node, f"unknown function {key}")
        return handler(self, node, args)

    def _conversion(self, node, key: str, args: list[Expr]) -> Expr:
        src_name, dst_name = key.split("_TO_", 1)
        src, dst = ELEMENTARY.get(src_name), ELEMENTARY.get(dst_name)
        if src is None or dst is None or len(args) != 1:
            raise self.unsupported(node, f"conversion {key}")
        a = self.convert(args[0], src, node, "pass")
        sk, dk = src.kind, dst.kind
        ints = ("int", "bits")
        if (sk in ints and dk in ints) or (sk == "bool" and dk in ints):
            value = f"int({a})" if sk == "bool" else a
            if holds_every_value(dst, src):
                return Expr(value, dst)
            return Expr(wrapped(dst, value), dst)
        if sk in ints and dk == "bool":
            return Expr(f"({a} != 0)", BOOL)
        if sk in ints and dk == "real" and dst.bits == 32:
            # within +-2**24 every integer is a float32: only beyond it round
            first, again = once(self, a)
            return Expr(
                f"({again} + 0.0 if -16777216 <= {first} <= 16777216 "
                f"else {f32_text(f'float({again})')})",
                dst,
            )
        if sk in ints + ("bool",) and dk == "real":
            return Expr(f32_text(f"float({a})") if dst.bits == 32 else f"float({a})", dst)
        if sk == "real" and dk in ints:
            return Expr(f"{real_to_int_helper(dst)}({a})", dst)
        if sk == "real" and dk == "real":
            return Expr(f32_text(a) if dst.bits == 32 else a, dst)
        if sk == "real" and dk == "bool":
            return Expr(f"({real_to_int_helper(ELEMENTARY['USINT'])}({a}) != 0)", BOOL)
        if sk == "time" and dk in ints:
            return Expr(wrapped(dst, f"({a})[0]"), dst)  # matiec: tv_sec
        if sk == "time" and dk == "real":
            return Expr(f"_t2r({a})" if dst.bits == 64 else f32_text(f"_t2r({a})"), dst)
        if sk in ints and dk == "time":
            return Expr(f"({a}, 0)", TIME)  # matiec: whole seconds
        if sk == "real" and dk == "time":
            return Expr(f"_r2t({a})", TIME)
        raise self.unsupported(node, f"conversion {key}")

    # -- initial values -------------------------------------------------------

    def init_code(self, t: Type, init) -> str:
        """Python text of a variable's initial value."""
        if init is None:
            return default_code(t)
        if isinstance(t, ArrayType):
            if not isinstance(init, tf.ArrayInitialization):
                raise self.unsupported(init, "array initialiser")
            return self._array_init(t, init)
        if isinstance(t, StructType):
            if not isinstance(init, tf.StructureInitialization):
                raise self.unsupported(init, "structure initialiser")
            parts = []
            for element in init.elements:
                fkey = upper_key(element.name) if element.name is not None else None
                if fkey is None or fkey not in t.fields:
                    raise self.fail(init, f"{t.name} has no member {element.name}")
                parts.append(f"{fkey}={self.init_code(t.fields[fkey].type, element.value)}")
            return f"_init(S_{t.name.upper()}(), {', '.join(parts)})"
        if isinstance(t, PouType):
            raise self.unsupported(init, "FB instance initialiser")
        return self.convert(self.expr(init), t, init, "initialise")

    @staticmethod
    def _flat_elements(init) -> list:
        # blark nests the tail of a list as an unbracketed ArrayInitialization
        flat = []
        for element in init.elements:
            inner = element.element
            if (
                isinstance(inner, tf.ArrayInitialization)
                and not inner.brackets
                and element.count is None
            ):
                flat.extend(ExpressionCompiler._flat_elements(inner))
            else:
                flat.append(element)
        return flat

    def _array_init(self, t: ArrayType, init) -> str:
        items = []
        for element in self._flat_elements(init):
            count = 1
            if element.count is not None:
                count = self.decls.const_int(element.count, self.where(init))
            value = self.init_code(t.elem, element.element)
            items.extend([value] * count)
        if len(items) > t.length:
            raise self.fail(init, f"{len(items)} initial values for {t.length} elements")
        items.extend([default_code(t.elem)] * (t.length - len(items)))
        return "[" + ", ".join(items) + "]"

    # -- statements ------------------------------------------------------------
