"""Compiling ST statements to Python lines: a POU's body.

Assignments (a structure of elementary members, such as a pulse output's
registers, copied member by member in place; the final float32 rounding of a
store through the runtime's cell), calls of FUNCTIONs and FB instances (R_TRIG
and F_TRIG bodies inline; the body of an FB of the loaded ST written out in its
caller's, on the same instance, unless it has a RETURN), IF, CASE, FOR, WHILE,
REPEAT, EXIT and RETURN.  A
construct outside the subset is refused with ``FILE:LINE: unsupported ...``.
"""

from __future__ import annotations

import re
from typing import Any

from blark import transform as tf

from runner.backends.engine import inits, stdlib
from runner.backends.engine.declarations import (
    upper_key,
)
from runner.backends.engine.expressions import ExpressionCompiler
from runner.backends.engine.names import has_return, local_variables
from runner.backends.engine.pytext import (
    BOOL,
    Emitter,
    Expr,
    f32_operand,
    flat_members,
    is_scalar,
)
from runner.backends.engine.types import (
    EnumType,
    PouType,
    Type,
    VarDecl,
    same_type,
)
from runner.backends.engine.values import (
    INT_LITERAL,
    Elementary,
)

#: A Python name (a local or the instance): a structure copied from or into it
#: needs no temporary of its own.
IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z_0-9]*")


#: How deep FB bodies are written out in their callers' bodies; a body deeper
#: than this is called.
INLINE_DEPTH = 8


class PouCompiler(ExpressionCompiler):
    """Compiles the body of one POU (or a struct's initialiser) to Python."""

    def emit_body(self, out: Emitter) -> None:
        """The body of an FB or PROGRAM at ``out``'s depth: its VAR_TEMP locals
        initialised (where a read can see the initial value, :mod:`.inits`),
        the aggregates it uses bound to locals (:func:`names.local_variables`),
        then its statements."""
        pou = self.pou
        assert pou is not None and pou.node is not None  # a body of the loaded ST
        self.locals = local_variables(pou)
        body = Emitter()
        body.depth = out.depth
        self.statements(body, pou.node.body)
        temps = [v for v in pou.vars.values() if v.section == "temp"]
        read = inits.needed(body.lines, [self.local_name(v) for v in temps])
        for var in temps:  # matiec sets every VAR_TEMP to zero at every call
            if self.local_name(var) in read:
                out.origin = f"{pou.file}:{var.line}" if var.line else None
                out.line(f"{self.local_name(var)} = {self.init_code(var.type, var.init)}")
        out.origin = None
        for var in pou.vars.values():
            if var.section != "temp" and var.key in self.used:
                out.line(f"{self.local_name(var)} = {self.instance}.{var.key}")
        out.lines += body.lines
        out.origins += body.origins

    def inline_block(self, out: Emitter, fb: PouType, inst: str) -> bool:
        """Write the body of ``fb`` out in place of a call on the instance held
        by the local ``inst``: the same statements on the same instance, with
        locals and temporaries of their own; False (call it) for a body with a
        RETURN or nested too deep."""
        depth = self.prefix.count("_")
        if fb.node is None or depth >= INLINE_DEPTH or has_return(fb.node.body):
            return False
        self.tmp += 1
        sub = PouCompiler(self.decls, fb, fb.file, inst, f"{self.prefix}{self.tmp}_")
        sub.emit_body(out)
        return True

    def statements(self, out: Emitter, stmts) -> None:
        body = stmts.statements if stmts is not None else []
        start = len(out.lines)
        for stmt in body:
            method = getattr(self, f"_s_{type(stmt).__name__}", None)
            if method is None:
                name = {
                    "JumpStatement": "JMP",
                    "LabeledStatement": "label",
                    "SetStatement": "S=",
                    "ResetStatement": "R=",
                    "ReferenceAssignmentStatement": "REF=",
                    "ContinueStatement": "CONTINUE",
                    "NoOpStatement": "statement without effect",
                    "ChainedFunctionCallStatement": "chained call",
                }.get(type(stmt).__name__, type(stmt).__name__)
                raise self.unsupported(stmt, name)
            out.origin = self.where(stmt)
            method(out, stmt)
        if len(out.lines) == start:
            out.line("pass")

    def target(self, node) -> Expr:
        if not isinstance(node, (tf.SimpleVariable, tf.MultiElementVariable)):
            raise self.unsupported(node, "assignment target")
        root = node if isinstance(node, tf.SimpleVariable) else node.name
        var = self.pou.vars.get(upper_key(root.name)) if self.pou else None
        if (
            var is None
            and not (
                self.in_function and self.pou is not None and upper_key(root.name) == self.pou.key
            )
            and upper_key(root.name) in self.decls.enum_values
        ):
            raise self.fail(node, f"cannot assign to the enumeration value {root.name}")
        target = self.expr(node)
        if var is not None and var.section == "constant":
            raise self.fail(node, f"cannot assign to the constant {var.name}")
        if (
            isinstance(node, tf.MultiElementVariable)
            and var is not None
            and isinstance(var.type, PouType)
        ):
            member = node.elements[0]
            if isinstance(member, tf.FieldSelector) and len(node.elements) == 1:
                section = var.type.vars[upper_key(member.field.name)].section
                if section != "input":
                    raise self.fail(
                        node,
                        f"cannot assign to {var.name}.{member.field.name} "
                        f"(a {section.replace('_', '-')} of the block)",
                    )
        return target

    def _s_AssignmentStatement(self, out: Emitter, stmt) -> None:
        if len(stmt.variables) != 1:
            raise self.unsupported(stmt, "chained assignment a := b := c")
        target = self.target(stmt.variables[0])
        if isinstance(stmt.expression, tf.FunctionCall):
            fn = self.decls.function(self._callee(stmt.expression))
            if fn is not None and self._function_outputs(fn):
                result = self._call_function_with_outputs(out, stmt.expression, fn)
                self.assign(out, target, result, stmt)
                return
        value = self.expr(stmt.expression)
        if is_scalar(target.type):
            self.store(out, target.code, self.convert(value, target.type, stmt))
        else:
            if not same_type(value.type, target.type):
                raise self.fail(stmt, f"type mismatch: cannot assign {value.type} to {target.type}")
            self.copy_into(out, target.code, value.code, target.type)

    def copy_into(self, out: Emitter, dst: str, src: str, t: Type) -> None:
        """``dst := src`` for an array or structure, in place (C struct
        assignment).  A structure of elementary members only is copied member
        by member, written out: a call of ``_assign`` costs several times more."""
        members = flat_members(t)
        if members is None:
            out.line(f"_assign({dst}, {src})")
            return
        d, s = dst, src
        if not IDENTIFIER.fullmatch(d):  # evaluated once, the destination first
            d = self.temp()
            out.line(f"{d} = {dst}")
        if not IDENTIFIER.fullmatch(s):
            s = self.temp()
            out.line(f"{s} = {src}")
        for key in members:
            out.line(f"{d}.{key} = {s}.{key}")

    def assign(self, out: Emitter, dst: Expr, value: Expr, node) -> None:
        """``dst := value`` where the value is a call's result or output: an
        aggregate copied in place, since ``dst`` may be a local bound to the
        instance's object (names.local_variables), which rebinding would leave."""
        text = self.convert(value, dst.type, node)  # the type check
        if is_scalar(dst.type):
            out.line(f"{dst.code} = {text}")
        else:
            self.copy_into(out, dst.code, value.code, dst.type)

    @staticmethod
    def store(out: Emitter, target: str, value: str) -> None:
        """``target = value``; a value rounded to float32 last is rounded in the
        runtime's cell by two statements instead of a call of ``_f32``."""
        inner = f32_operand(value)
        if inner is None:
            out.line(f"{target} = {value}")
        else:
            out.line(f"_F32[0] = {inner}")
            out.line(f"{target} = _F32[0]")

    def _function_outputs(self, fn: PouType) -> list[VarDecl]:
        return [
            v
            for v in fn.vars.values()
            if v.section == "output" or (v.section == "in_out" and is_scalar(v.type))
        ]

    def _call_function_with_outputs(self, out: Emitter, call, fn: PouType) -> Expr:
        args = self._function_args(call, fn)
        result = self.temp()
        out.line(f"{result} = F_{fn.key}({', '.join(args)})")
        outs = self._function_outputs(fn)
        bound = self._output_bindings(call, fn)
        for i, var in enumerate(outs, start=1):
            if var.key in bound:
                dst = self.target(bound[var.key])
                self.assign(out, dst, Expr(f"{result}[{i}]", var.type), call)
        for p in call.parameters:  # scalar in-outs are copied back, as matiec does for FBs
            if isinstance(p, tf.InputParameterAssignment) and p.name is not None:
                inout = fn.vars.get(upper_key(p.name.name))
                if inout is not None and inout.section == "in_out" and is_scalar(inout.type):
                    dst = self.target(p.value)
                    i = outs.index(inout) + 1
                    value = Expr(f"{result}[{i}]", inout.type)
                    out.line(f"{dst.code} = {self.convert(value, dst.type, call)}")
        return Expr(f"{result}[0]", fn.return_type)

    def _output_bindings(self, call, pou: PouType) -> dict[str, Any]:
        bound = {}
        for p in call.parameters:
            if isinstance(p, tf.OutputParameterAssignment):
                if p.inverted:
                    raise self.unsupported(call, "inverted output =>")
                okey = upper_key(p.name.name)
                if okey not in pou.vars or pou.vars[okey].section != "output":
                    raise self.fail(call, f"{pou.name} has no output {p.name.name}")
                if p.value is not None:
                    bound[okey] = p.value
        return bound

    def _s_FunctionCallStatement(self, out: Emitter, stmt) -> None:
        name = self._callee(stmt)
        key = name.upper()
        pou = self.pou
        var = pou.vars.get(key) if pou is not None else None
        if var is not None and isinstance(var.type, PouType):
            self._call_block(out, stmt, var)
            return
        fn = self.decls.function(key)
        if fn is not None:
            if self._function_outputs(fn):
                self._call_function_with_outputs(out, stmt, fn)
            else:
                out.line(f"F_{key}({', '.join(self._function_args(stmt, fn))})")
            return
        if key in self.decls.pous and self.decls.pous[key].kind == "FUNCTION_BLOCK":
            raise self.fail(stmt, f"{name} is a function block type, not an instance")
        raise self.fail(stmt, f"{name} is not a function or function block instance")

    def _call_block(self, out: Emitter, stmt, var: VarDecl) -> None:
        fb = var.type
        assert isinstance(fb, PouType)  # called for a function block instance
        inst = self.var_code(var)
        if not IDENTIFIER.fullmatch(inst):
            inst = self.temp()
            out.line(f"{inst} = {self.var_code(var)}")
        copy_back = []
        positional = 0
        params = fb.params
        for p in stmt.parameters:
            if isinstance(p, tf.OutputParameterAssignment):
                continue
            if p.name is None:
                if positional >= len(params):
                    raise self.fail(stmt, f"too many arguments to {var.name}")
                param = params[positional]
                positional += 1
            else:
                pkey = upper_key(p.name.name)
                if pkey in ("EN", "ENO"):
                    raise self.unsupported(stmt, "EN/ENO")
                found = fb.vars.get(pkey)
                if found is None or found.section not in ("input", "in_out"):
                    raise self.fail(stmt, f"{fb.name} has no input {p.name.name}")
                param = found
            if p.value is None:
                continue
            if param.section == "in_out" and not is_scalar(param.type):
                ref = self.expr(p.value)
                if not same_type(ref.type, param.type):
                    raise self.fail(
                        stmt, f"{fb.name}.{param.name} needs {param.type}, got {ref.type}"
                    )
                out.line(f"{inst}.{param.key} = {ref.code}")
            elif flat_members(param.type) is not None:
                value = self.expr(p.value)
                if not same_type(value.type, param.type):
                    raise self.fail(
                        stmt, f"type mismatch: cannot pass {value.type} to {param.type}"
                    )
                self.copy_into(out, f"{inst}.{param.key}", value.code, param.type)
            else:
                value = self.expr(p.value)
                out.line(f"{inst}.{param.key} = {self.convert(value, param.type, stmt, 'pass')}")
                if param.section == "in_out":
                    copy_back.append((param, p.value))
        if fb.native and fb.key in stdlib.INLINE_BODIES:
            for line in stdlib.INLINE_BODIES[fb.key]:
                out.line(line.format(s=inst))
        elif fb.native or not self.inline_block(out, fb, inst):
            out.line(f"B_{fb.key}({inst})")
        out.origin = self.where(stmt)
        for param, target_node in copy_back:
            dst = self.target(target_node)
            value = Expr(f"{inst}.{param.key}", param.type)
            out.line(f"{dst.code} = {self.convert(value, dst.type, stmt)}")
        for okey, target_node in self._output_bindings(stmt, fb).items():
            dst = self.target(target_node)
            self.assign(out, dst, Expr(f"{inst}.{okey}", fb.vars[okey].type), stmt)

    def condition(self, node) -> str:
        cond = self.expr(node)
        if cond.type is not BOOL:
            raise self.fail(node, f"condition must be BOOL, got {cond.type}")
        return cond.code

    def _s_IfStatement(self, out: Emitter, stmt) -> None:
        out.line(f"if {self.condition(stmt.if_expression)}:")
        self._block(out, stmt.statements)
        for clause in stmt.else_ifs:
            out.line(f"elif {self.condition(clause.if_expression)}:")
            self._block(out, clause.statements)
        if stmt.else_clause is not None:
            out.line("else:")
            self._block(out, stmt.else_clause.statements)

    def _block(self, out: Emitter, stmts) -> None:
        out.depth += 1
        self.statements(out, stmts)
        out.depth -= 1

    def _s_CaseStatement(self, out: Emitter, stmt) -> None:
        sel = self.expr(stmt.expression)
        if not (
            isinstance(sel.type, EnumType)
            or (isinstance(sel.type, Elementary) and sel.type.kind in ("int", "bits"))
        ):
            raise self.fail(stmt, f"CASE needs an integer or enumeration, got {sel.type}")
        var = self.temp()
        out.line(f"{var} = {sel.code}")
        keyword = "if"
        for case in stmt.cases:
            tests, labels = [], []
            for match in case.matches:
                if isinstance(match, tf.PartialSubrange):
                    lo, hi = self._case_label(match.start, sel), self._case_label(match.stop, sel)
                    tests.append(f"{lo} <= {var} <= {hi}")
                else:
                    labels.append(self._case_label(match, sel))
                    tests.append(f"{var} == {labels[-1]}")
            if len(labels) > 1 and len(labels) == len(tests):  # one test of a constant tuple
                tests = [f"{var} in ({', '.join(labels)})"]
            out.line(f"{keyword} {' or '.join(tests)}:")
            self._block(out, case.statements)
            keyword = "elif"
        if stmt.else_clause is not None:
            if keyword == "if":
                self.statements(out, stmt.else_clause.statements)
                return
            out.line("else:")
            self._block(out, stmt.else_clause.statements)

    def _case_label(self, node, sel: Expr) -> str:
        label = self.expr(node)
        if isinstance(sel.type, EnumType):
            if label.type is not sel.type:
                raise self.fail(node, f"CASE label {label.type} does not match {sel.type}")
        elif not (isinstance(label.type, Elementary) and label.type.kind in ("int", "bits")):
            raise self.fail(node, f"CASE label must be an integer, got {label.type}")
        return label.code

    def _s_ForStatement(self, out: Emitter, stmt) -> None:
        # IEC semantics: the bound and the step are evaluated before every test,
        # the body runs for from..to inclusive (matiec 6bb2c33 skips a loop of one
        # iteration; see the engine's report), the variable is incremented after.
        ctrl = self.target(stmt.control)
        ctype = ctrl.type
        if not (isinstance(ctype, Elementary) and ctype.kind == "int"):
            raise self.fail(stmt, "FOR needs an integer control variable")
        out.line(f"{ctrl.code} = {self.convert(self.expr(stmt.from_), ctype, stmt)}")
        to = self.expr(stmt.to)
        self._common(stmt, ctype, to.type, "TO")
        step = self.expr(stmt.step) if stmt.step is not None else Expr("1", INT_LITERAL)
        self._common(stmt, ctype, step.type, "BY")
        if step.type is INT_LITERAL:
            if int(step.code.strip("()")) == 0:
                raise self.fail(stmt, "FOR with BY 0 never ends")
            test = f"{ctrl.code} {'<=' if int(step.code.strip('()')) > 0 else '>='} {to.code}"
        else:
            test = f"({ctrl.code} <= {to.code}) if {step.code} > 0 else ({ctrl.code} >= {to.code})"
        out.line(f"while {test}:")
        out.depth += 1
        self.loop_depth += 1
        self.statements(out, stmt.statements)
        self.loop_depth -= 1
        incr = Expr(f"{ctrl.code} + {step.code}", ctype, clean=False)
        out.line(f"{ctrl.code} = {self.convert(incr, ctype, stmt)}")
        out.depth -= 1

    def _s_WhileStatement(self, out: Emitter, stmt) -> None:
        out.line(f"while {self.condition(stmt.expression)}:")
        self.loop_depth += 1
        self._block(out, stmt.statements)
        self.loop_depth -= 1

    def _s_RepeatStatement(self, out: Emitter, stmt) -> None:
        out.line("while True:")
        self.loop_depth += 1
        self._block(out, stmt.statements)
        self.loop_depth -= 1
        out.depth += 1
        out.line(f"if {self.condition(stmt.expression)}:")
        out.line("    break")
        out.depth -= 1

    def _s_ExitStatement(self, out: Emitter, stmt) -> None:
        if self.loop_depth == 0:
            raise self.fail(stmt, "EXIT outside a loop")
        out.line("break")

    def _s_ReturnStatement(self, out: Emitter, stmt) -> None:
        out.line(self.return_text())

    def return_text(self) -> str:
        if not self.in_function:
            return "return"
        assert self.pou is not None  # a FUNCTION's body
        outs = self._function_outputs(self.pou)
        if outs:
            return "return (r_, " + "".join(f"v_{v.key}, " for v in outs) + ")"
        return "return r_"
