"""The embedded engine's fast paths give what the general forms give.

Each shortcut the compiler or the process image takes (inline R_TRIG/F_TRIG,
range-tested signed wrapping, inline MAX/MIN/LIMIT, integer-to-REAL without a
rounding call, float32 rounding through the runtime's cell, REAL division and
SQRT inline, REAL_TO_<int> per type, widening conversions without a wrap, the
generated input writer and output reader, aggregates bound to locals, flat
structures copied member by member, initial stores no read can see left out,
FB bodies written out in their callers) is checked against the general form it
replaces, on boundary values and on seeded random ones."""

from __future__ import annotations

import itertools
import math
import random
import struct
from pathlib import Path

import pytest

from codegen.errors import PickarmError
from runner.backends.engine import EngineBackend, inits, statements, stdlib
from runner.backends.engine.pytext import f32_operand, f32_text
from runner.backends.engine.runtime import NAMESPACE, ScanFault, _limit, _max, _min
from runner.backends.engine.values import (
    ELEMENTARY,
    f32,
    holds_every_value,
    real_to_int,
    real_to_int_helper,
    value_range,
    wrap,
    wrapper_source,
)

HEADER = "(* engine fast-path test *)\n"


def load(tmp_path: Path, text: str, name: str = "t.st") -> EngineBackend:
    path = tmp_path / name
    path.write_text(HEADER + text, encoding="utf-8")
    backend = EngineBackend("python")  # the Python program is what these forms are of
    backend.load([path], 0.001)
    return backend


def c_float(x: float) -> float:
    """float32 rounding by an independent route (struct, C's (float) cast)."""
    try:
        return struct.unpack("f", struct.pack("f", x))[0]
    except OverflowError:
        return math.copysign(math.inf, x)


# ---------------------------------------------------------------- inline bodies


@pytest.mark.parametrize("name", sorted(stdlib.INLINE_BODIES))
def test_inline_trigger_bodies_match_the_native_ones(name):
    cls, body = stdlib.native_blocks(stdlib.Clock())[name]
    for clk, m, q in itertools.product((False, True), repeat=3):
        native, inline = cls(), cls()
        for inst in (native, inline):
            inst.CLK, inst.M, inst.Q = clk, m, q
        body(native)
        for line in stdlib.INLINE_BODIES[name]:
            exec(line.format(s="i"), {"i": inline})
        assert (inline.Q, inline.M) == (native.Q, native.M), (clk, m, q)
        assert type(inline.Q) is bool and type(inline.M) is bool


def test_trigger_is_expanded_in_place_of_a_call(tmp_path):
    b = load(
        tmp_path,
        """
PROGRAM P
VAR
  Clk, Rise, Fall : BOOL;
  Up : R_TRIG;
  Down : F_TRIG;
END_VAR
Up(CLK := Clk);
Down(CLK := Clk);
Rise := Up.Q;
Fall := Down.Q;
END_PROGRAM
""",
    )
    assert "B_R_TRIG(" not in b._program.source and "B_F_TRIG(" not in b._program.source
    seen = []
    for clk in (False, True, True, False, False, True):
        b.write("Clk", clk)
        b.scan()
        seen.append((b.read("Rise"), b.read("Fall")))
    # matiec's F_TRIG (M starts FALSE) sees a falling edge on a first scan with CLK FALSE
    assert seen == [
        (False, True),
        (True, False),
        (False, False),
        (False, True),
        (False, False),
        (True, False),
    ]


# ---------------------------------------------------------------- signed wrap


@pytest.mark.parametrize("tname", ["SINT", "INT", "DINT", "LINT"])
def test_range_tested_wrap_equals_modular_wrap(tname):
    t = ELEMENTARY[tname]
    template = wrapper_source(t)
    half = 1 << (t.bits - 1)
    rng = random.Random(7)
    values = [
        0,
        1,
        -1,
        half - 1,
        half,
        -half,
        -half - 1,
        2 * half,
        -2 * half,
        3 * half + 5,
        -(3 * half) - 5,
    ] + [rng.randint(-8 * half, 8 * half) for _ in range(300)]
    for v in values:
        got = eval(template.format(repr(v)), {"_wrap": wrap})
        assert got == wrap(v, t.bits, True), (tname, v)


def test_nested_wraps_share_their_temporary(tmp_path):
    b = load(
        tmp_path,
        """
PROGRAM P
VAR
  A, B, C : DINT;
  U : UDINT;
END_VAR
C := A + UDINT_TO_DINT(U) - (B + UDINT_TO_DINT(U));
END_PROGRAM
""",
    )
    rng = random.Random(3)
    cases = [(2147483647, 0, 1), (-2147483648, 5, 4294967295), (7, -9, 2147483648)]
    cases += [
        (
            rng.randint(-(2**31), 2**31 - 1),
            rng.randint(-(2**31), 2**31 - 1),
            rng.randint(0, 2**32 - 1),
        )
        for _ in range(200)
    ]
    for a, bb, u in cases:
        b.write("A", a)
        b.write("B", bb)
        b.write("U", u)
        b.scan()
        du = wrap(u, 32, True)
        expect = wrap(wrap(wrap(a + du, 32, True) - wrap(bb + du, 32, True), 32, True), 32, True)
        assert b.read("C") == expect, (a, bb, u)


# ---------------------------------------------------------------- MAX, MIN, LIMIT

EXTREMES = """
PROGRAM P
VAR
  A, B, X, Hi, Lo, Lim, LimExpr : REAL;
  I, J, IMax, IMin : DINT;
END_VAR
Hi := MAX(A, B);
Lo := MIN(A, B * 2.0);
Lim := LIMIT(0.0, X, 1.0);
LimExpr := LIMIT(-1.0, X * A, 1.0);
IMax := MAX(I, J + 1);
IMin := MIN(I - 1, J);
END_PROGRAM
"""


def test_inline_extremes_match_the_runtime_helpers(tmp_path):
    b = load(tmp_path, EXTREMES)
    assert "_max(" not in b._program.source and "_limit(" not in b._program.source
    nan, inf = math.nan, math.inf
    specials = [0.0, -0.0, 1.0, -1.0, 0.5, 2.5, nan, inf, -inf, 1e-45, 3.4e38]
    rng = random.Random(11)
    reals = [(a, bb, x) for a in specials for bb in specials[:6] for x in specials[:8]]
    reals += [tuple(c_float(rng.uniform(-4, 4)) for _ in range(3)) for _ in range(100)]
    for a, bb, x in reals:
        for name, value in (("A", a), ("B", bb), ("X", x)):
            b.write(name, c_float(value))
        b.scan()
        a32, b32, x32 = c_float(a), c_float(bb), c_float(x)
        expect = {
            "Hi": _max(a32, b32),
            "Lo": _min(a32, c_float(b32 * 2.0)),
            "Lim": _limit(0.0, x32, 1.0),
            "LimExpr": _limit(-1.0, c_float(x32 * a32), 1.0),
        }
        for name, value in expect.items():
            got = b.read(name)
            assert (got == value and math.copysign(1, got) == math.copysign(1, value)) or (
                math.isnan(got) and math.isnan(value)
            ), (name, a, bb, x, got, value)
    for i, j in [(0, 0), (5, 4), (4, 5), (2**31 - 1, 2**31 - 1), (-(2**31), 2**31 - 1)]:
        b.write("I", i)
        b.write("J", j)
        b.scan()
        assert b.read("IMax") == _max(i, wrap(j + 1, 32, True))
        assert b.read("IMin") == _min(wrap(i - 1, 32, True), j)


def test_inline_mod_by_a_constant_keeps_the_sign_of_the_dividend(tmp_path):
    b = load(
        tmp_path,
        """
PROGRAM P
VAR
  I, M3, M2 : INT;
  D, MD : DINT;
END_VAR
M3 := I MOD 3;
M2 := (I + 1) MOD 2;
MD := D MOD 7;
END_PROGRAM
""",
    )
    assert "_imod(" not in b._program.source
    from runner.backends.engine.values import c_mod

    for i in (0, 1, -1, 2, -2, 3, -3, 7, -7, 32767, -32768, 12345, -12345):
        b.write("I", i)
        b.write("D", i * 65535)
        b.scan()
        assert b.read("M3") == c_mod(i, 3) and b.read("M2") == c_mod(i + 1, 2), i
        assert b.read("MD") == c_mod(i * 65535, 7), i


def test_or_of_equalities_and_case_label_lists_test_membership(tmp_path):
    b = load(
        tmp_path,
        """
PROGRAM P
VAR
  S, T, Hit, Mixed : INT;
  Any, Two : BOOL;
END_VAR
Any := S = 10 OR S = 30 OR (S = -2) OR S = 16#FF;
Two := S = 10 OR T = 30;
CASE S OF
  1, 3, 5: Hit := 1;
  7..9, 11: Hit := 2;
ELSE
  Hit := 0;
END_CASE;
Mixed := 0;
IF S = 10 OR S = 30 AND T = 1 THEN Mixed := 1; END_IF;
END_PROGRAM
""",
    )
    assert "s.ANY = (s.S in (10, 30, (-2), 255))" in b._program.source
    for s_, t in itertools.product((-2, 0, 1, 3, 5, 7, 9, 10, 11, 30, 255, 256), (0, 1, 30)):
        b.write("S", s_)
        b.write("T", t)
        b.scan()
        assert b.read("Any") is (s_ in (10, 30, -2, 255))
        assert b.read("Two") is (s_ == 10 or t == 30)
        assert b.read("Hit") == (1 if s_ in (1, 3, 5) else 2 if s_ in (7, 8, 9, 11) else 0)
        assert b.read("Mixed") == (1 if s_ == 10 or (s_ == 30 and t == 1) else 0), (s_, t)


# ---------------------------------------------------------------- integers to REAL


def test_integer_to_real_rounds_only_beyond_float32_precision(tmp_path):
    b = load(
        tmp_path,
        """
PROGRAM P
VAR
  D : DINT;
  U : UDINT;
  RD, RU, Sum : REAL;
END_VAR
RD := DINT_TO_REAL(D);
RU := UDINT_TO_REAL(U);
Sum := DINT_TO_REAL(D) + UDINT_TO_REAL(U);
END_PROGRAM
""",
    )
    edge = 1 << 24
    rng = random.Random(5)
    ds = [
        0,
        1,
        -1,
        edge - 1,
        edge,
        edge + 1,
        edge + 3,
        -edge,
        -edge - 1,
        -edge - 3,
        2**31 - 1,
        -(2**31),
    ] + [rng.randint(-(2**31), 2**31 - 1) for _ in range(200)]
    us = [0, 1, edge, edge + 1, edge + 3, 2**32 - 1] + [
        rng.randint(0, 2**32 - 1) for _ in range(200)
    ]
    for d, u in zip(ds, itertools.cycle(us)):
        b.write("D", d)
        b.write("U", u)
        b.scan()
        assert b.read("RD") == c_float(float(d)), d
        assert b.read("RU") == c_float(float(u)), u
        assert b.read("Sum") == c_float(c_float(float(d)) + c_float(float(u))), (d, u)
        assert type(b.read("RD")) is float


def test_float32_rounding_through_the_cell_matches_f32():
    cell = NAMESPACE["_F32"]
    rng = random.Random(9)
    values = [0.1, -0.1, 1 + 2**-24, 1 + 3 * 2**-24, 3.5e38, -3.5e38, 1e-46, math.inf, 16777217.0]
    values += [rng.uniform(-1e6, 1e6) for _ in range(300)]
    for x in values:
        cell[0] = x
        assert cell[0] == f32(x) == c_float(x), x


@pytest.mark.parametrize(
    "code, inner",
    [
        (f32_text("a * b"), "a * b"),
        (f32_text("(a + b)"), "a + b"),
        (f"({f32_text('a + b')})", "a + b"),
        (f"{f32_text('a')} + {f32_text('b')}", None),
        (f"{f32_text('a')}[0]", None),
        ("_f32(a)", None),
        ("f32(a)", None),
        ("(_si(_G, 0, a) or _F32[0])", None),
        ("(_si(_F32, 1, a) or _F32[0])", None),
        ("(_si(_F32, 0, a) or _F32[1])", None),
        ("(_si(_F32, 0, a) and _F32[0])", None),
        (f32_text(f"{f32_text('a * b')} - c"), f"{f32_text('a * b')} - c"),
        (f32_text("g('(')") + " + h(')')", None),
        (f32_text("x[_oob(i, 1, 3, 'a(b.st:2')]"), "x[_oob(i, 1, 3, 'a(b.st:2')]"),
    ],
)
def test_only_a_whole_final_rounding_becomes_a_cell_store(code, inner):
    assert f32_operand(code) == inner


def test_the_rounding_expression_matches_f32():
    namespace = dict(NAMESPACE)
    rounding = eval(f"lambda x: {f32_text('x')}", namespace)
    rng = random.Random(11)
    values = [0.1, -0.1, 0.0, -0.0, 1 + 2**-24, 1 + 3 * 2**-24, 3.5e38, -3.5e38, 1e-46]
    values += [math.inf, -math.inf, 16777217.0] + [rng.uniform(-1e9, 1e9) for _ in range(300)]
    for x in values:
        assert rounding(x) == f32(x) == c_float(x), x
        assert math.copysign(1.0, rounding(x)) == math.copysign(1.0, f32(x)), x
    assert math.isnan(rounding(math.nan))


SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.5, 3.0, -2.5, 1e-45, 3.4e38, math.inf, -math.inf, math.nan]


def same_float(x: float, y: float) -> bool:
    return (math.isnan(x) and math.isnan(y)) or (
        x == y and math.copysign(1, x) == math.copysign(1, y)
    )


def test_inline_real_division_matches_fdiv(tmp_path):
    """REAL and LREAL division, a plain dividend and a computed one, on every
    pair of special values (zeros of both signs, infinities, NaN)."""
    b = load(
        tmp_path,
        """
PROGRAM P
VAR
  A, B, Q, Q2 : REAL;
  LA, LB, LQ : LREAL;
END_VAR
Q := A / B;
Q2 := (A * 2.0) / (B + 0.0);
LQ := LA / LB;
END_PROGRAM
""",
    )
    fdiv = NAMESPACE["_fdiv"]
    assert "_fdiv(" in b._program.source and " / " in b._program.source
    for x, y in itertools.product(SPECIAL, repeat=2):
        fx, fy = c_float(x), c_float(y)
        b.write("A", fx)
        b.write("B", fy)
        b.write("LA", x)
        b.write("LB", y)
        b.scan()
        assert same_float(b.read("Q"), c_float(fdiv(fx, fy))), (x, y)
        assert same_float(b.read("Q2"), c_float(fdiv(fx * 2.0, fy + 0.0))), (x, y)
        assert same_float(b.read("LQ"), fdiv(x, y)), (x, y)


def test_division_keeps_the_dividend_first(tmp_path):
    """A dividend that calls a FUNCTION is evaluated before the divisor."""
    b = load(
        tmp_path,
        """
FUNCTION Bump : REAL
VAR_IN_OUT T : ARRAY[1..2] OF REAL; END_VAR
T[1] := T[1] + 1.0;
Bump := T[1];
END_FUNCTION
PROGRAM P
VAR
  T : ARRAY[1..2] OF REAL;
  Q : REAL;
END_VAR
Q := Bump(T) / T[1];
END_PROGRAM
""",
    )
    b.scan()
    assert b.read("Q") == 1.0  # 1.0 / 1.0: T[1] read after Bump stored it


def test_inline_square_root_matches_the_helper(tmp_path):
    b = load(
        tmp_path,
        """
PROGRAM P
VAR
  R, S : REAL;
  L, M : LREAL;
END_VAR
S := SQRT(R);
M := SQRT(L);
END_PROGRAM
""",
    )
    helper = NAMESPACE["_sqrt"]
    for x in SPECIAL + [2.0, 1e30, -4.0]:
        b.write("R", c_float(x))
        b.write("L", x)
        b.scan()
        assert same_float(b.read("S"), c_float(helper(c_float(x)))), x
        assert same_float(b.read("M"), helper(x)), x


@pytest.mark.parametrize("name", [t for t, e in ELEMENTARY.items() if e.kind in ("int", "bits")])
def test_real_to_int_of_each_type_matches_real_to_int(name):
    t = ELEMENTARY[name]
    convert = NAMESPACE[real_to_int_helper(t)]
    lo, hi = value_range(t)
    rng = random.Random(name)
    values = SPECIAL + [-0.5, 0.49999997, 1.5, 2.5, -1.5, -2.5, 1e19, -1e19, 2.0**63, -(2.0**63)]
    for edge in (lo, hi, hi + 1, lo - 1):
        values += [float(edge) + d for d in (-1.5, -1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0, 1.5)]
    values += [rng.uniform(-2.0 * hi - 2, 2.0 * hi + 2) for _ in range(300)]
    values += [float(rng.randint(lo, hi)) + 0.5 for _ in range(100)]
    for x in values:
        assert convert(x) == real_to_int(x, t), (name, x)


@pytest.mark.parametrize(
    "src, dst",
    [
        (s, d)
        for s, d in itertools.product(
            [t for t, e in ELEMENTARY.items() if e.kind in ("int", "bits")], repeat=2
        )
    ],
)
def test_a_widening_integer_conversion_needs_no_wrap(src, dst):
    s, d = ELEMENTARY[src], ELEMENTARY[dst]
    if not holds_every_value(d, s):
        return
    lo, hi = value_range(s)
    for v in (lo, hi, 0, lo + 1, hi - 1):
        assert wrap(v, d.bits, d.signed and d.kind == "int") == v, (src, dst, v)


def test_widening_conversions_are_written_without_a_wrap(tmp_path):
    b = load(
        tmp_path,
        """
PROGRAM P
VAR
  D : DINT; I : INT; U : UINT; W : DINT; L : LINT; N : DINT;
END_VAR
L := DINT_TO_LINT(D);
W := UINT_TO_DINT(U) + INT_TO_DINT(I);
N := LINT_TO_DINT(L);
END_PROGRAM
""",
    )
    source = b._program.source
    assert "v_L = s.D" in source or "s.L = s.D" in source
    assert "_wrap(_w, 32" in source  # the narrowing one and the DINT addition wrap
    for d, i, u in ((-(2**31), -(2**15), 0), (2**31 - 1, 2**15 - 1, 2**16 - 1), (5, -7, 9)):
        b.write("D", d)
        b.write("I", i)
        b.write("U", u)
        b.scan()
        assert b.read("L") == d
        assert b.read("W") == wrap(u + i, 32, True)
        assert b.read("N") == d


# ---------------------------------------------------------------- process image

IMAGE = """
PROGRAM P
VAR
  InB AT %IX0.0 : BOOL;
  InI AT %IW1 : INT;
  InU AT %ID2 : UDINT;
  InR AT %ID3 : REAL;
  OutB AT %QX0.0 : BOOL;
  OutU AT %QD1 : UDINT;
  OutR AT %QD2 : REAL;
  OutI AT %QW3 : INT;
END_VAR
OutB := NOT InB;
OutU := InU + 1;
OutR := InR * 2.0;
OutI := InI;
END_PROGRAM
"""


def test_input_writer_stores_like_a_c_store_in_any_key_order(tmp_path):
    b = load(tmp_path, IMAGE)
    b.write_inputs({"InB": True, "InI": 40000, "InU": -1, "InR": 0.1})
    assert (b.read("InI"), b.read("InU"), b.read("InR")) == (40000 - 65536, 2**32 - 1, c_float(0.1))
    b.scan()
    assert b.read_outputs() == {
        "OutB": False,
        "OutU": 0,
        "OutR": c_float(c_float(0.1) * 2.0),
        "OutI": 40000 - 65536,
    }
    b.write_inputs({"InR": 3, "InU": 7})  # another order, an int for a REAL
    b.write_inputs({})
    b.write_inputs({"InB": 0})  # an int for a BOOL goes through coerce
    b.scan()
    out = b.read_outputs()
    assert out["OutU"] == 8 and out["OutR"] == 6.0 and out["OutB"] is True
    assert type(b.read("InR")) is float and b.read("InB") is False


def test_input_writer_refuses_like_the_generic_store(tmp_path):
    b = load(tmp_path, IMAGE)
    with pytest.raises(PickarmError, match="cannot write OutB: an output of PROGRAM P"):
        b.write_inputs({"InI": 5, "OutB": True})
    assert b.read("InI") == 5  # stored before the refusal, as before
    with pytest.raises(PickarmError, match="cannot write Nope: not a signal of PROGRAM P"):
        b.write_inputs({"Nope": 1})
    with pytest.raises(PickarmError, match=r"signal InU is UDINT, got 1.5"):
        b.write_inputs({"InB": True, "InU": 1.5})
    with pytest.raises(PickarmError, match="signal InB is BOOL, got 'x'"):
        b.write_inputs({"InB": "x"})
    with pytest.raises(PickarmError, match="signal InI is INT, got True"):
        b.write_inputs({"InI": True})


def test_output_reader_returns_a_new_dict_each_scan(tmp_path):
    b = load(tmp_path, IMAGE)
    b.write_inputs({"InU": 1})
    b.scan()
    first = b.read_outputs()
    first["OutU"] = 99
    b.write_inputs({"InU": 2})
    b.scan()
    second = b.read_outputs()
    assert first is not second and second["OutU"] == 3 and first["OutU"] == 99
    assert list(second) == ["OutB", "OutU", "OutR", "OutI"]


def test_an_unloaded_backend_refuses_the_image():
    b = EngineBackend("python")
    for call in (lambda: b.write_inputs({}), b.read_outputs, b.scan):
        with pytest.raises(PickarmError, match="no program loaded"):
            call()


# ---------------------------------------------------------------- aggregates in locals


def test_a_rebound_in_out_table_is_seen_by_the_next_call(tmp_path):
    b = load(
        tmp_path,
        """
FUNCTION_BLOCK Pick
VAR_IN_OUT
  Tab : ARRAY[1..3] OF INT;
END_VAR
VAR_INPUT
  K : INT;
END_VAR
VAR_OUTPUT
  V : INT;
END_VAR
V := Tab[K];
Tab[K] := V + 100;
END_FUNCTION_BLOCK
PROGRAM P
VAR
  A : ARRAY[1..3] OF INT := [1, 2, 3];
  B : ARRAY[1..3] OF INT := [7, 8, 9];
  F : Pick;
  UseB : BOOL;
  Out : INT;
END_VAR
IF UseB THEN
  F(Tab := B, K := 2);
ELSE
  F(Tab := A, K := 3);
END_IF;
Out := F.V;
END_PROGRAM
""",
    )
    outs = []
    for use_b in (False, True, False, True):
        b.write("UseB", use_b)
        b.scan()
        outs.append(b.read("Out"))
    assert outs == [3, 8, 103, 108]
    assert b.read("A") == [1, 2, 203] and b.read("B") == [7, 208, 9]


def test_aggregate_assignment_copies_in_place_at_every_depth():
    from runner.backends.engine.runtime import _assign

    class S:
        __slots__ = ("A", "G", "N")

    def make(n, a, g):
        obj = S()
        obj.N, obj.A, obj.G = n, a, g
        return obj

    dst = [make(0, [0, 0], [[0, 0], [0, 0]]), make(0, [0, 0], [[0, 0], [0, 0]])]
    src = [make(1, [2, 3], [[4, 5], [6, 7]]), make(8, [9, 10], [[11, 12], [13, 14]])]
    inner = dst[1].A, dst[1].G[1], dst[0]
    _assign(dst, src)
    assert [(o.N, o.A, o.G) for o in dst] == [
        (1, [2, 3], [[4, 5], [6, 7]]),
        (8, [9, 10], [[11, 12], [13, 14]]),
    ]
    assert (dst[1].A, dst[1].G[1], dst[0]) == inner and dst[1].A is inner[0]
    assert dst[1].G[1] is inner[1] and dst[0] is inner[2] and dst[0].A is not src[0].A
    src[0].A[0] = 99
    assert dst[0].A[0] == 2  # a copy, not a shared list
    flat = [1.5, 2.5]
    alias = flat
    _assign(flat, [3.5, 4.5])
    assert alias == [3.5, 4.5] and alias is flat


FLAT = """
TYPE Regs :
STRUCT
  On : BOOL;
  Hz : REAL;
  N : UDINT;
END_STRUCT;
END_TYPE
TYPE Nested :
STRUCT
  R : Regs;
  K : INT;
END_STRUCT;
END_TYPE
FUNCTION_BLOCK Stage
VAR_INPUT
  Execute : BOOL;
  In : Regs;
END_VAR
VAR_OUTPUT
  Out : Regs;
  Calls : INT;
END_VAR
Out := In;
Out.N := Out.N + 1;
In.Hz := 0.0;
Calls := Calls + 1;
END_FUNCTION_BLOCK
PROGRAM P
VAR
  Src, Dst, Echo : Regs;
  Deep, DeepCopy : Nested;
  St : Stage;
  SrcN : UDINT;
END_VAR
Src.On := TRUE;
Src.Hz := 1.5;
Src.N := SrcN;
Dst := Src;
Src.N := 99;
St(In := Src);
Echo := St.Out;
Deep.R := Dst;
Deep.K := 3;
DeepCopy := Deep;
Deep.R.N := 1000;
END_PROGRAM
"""


def test_a_flat_structure_is_copied_member_by_member_by_value(tmp_path):
    """A structure of elementary members is assigned (and passed to an FB
    input) as written-out member stores into the target, in place; it is a
    copy, as C's struct assignment: changing the source later does not show."""
    b = load(tmp_path, FLAT)
    source = b._program.source
    assert "_assign(v_DST" not in source and "_copy(v_SRC" not in source
    assert "_assign(v_DEEPCOPY, v_DEEP)" in source  # a nested structure takes the general copy
    stage_in = b.read("St.In")
    for n in (7, 8):
        b.write("SrcN", n)
        b.scan()
        assert (b.read("Dst.On"), b.read("Dst.Hz"), b.read("Dst.N")) == (True, 1.5, n)
        assert (b.read("Echo.On"), b.read("Echo.Hz"), b.read("Echo.N")) == (True, 1.5, 100)
        assert b.read("Src.Hz") == 1.5 and b.read("St.In.Hz") == 0.0  # the FB's own copy
        assert b.read("St.In") is stage_in  # copied into, not rebound
        assert b.read("DeepCopy.R.N") == n and b.read("Deep.R.N") == 1000
        assert b.read("DeepCopy.K") == 3


def test_equalities_of_an_enumeration_test_membership(tmp_path):
    b = load(
        tmp_path,
        """
TYPE Mode : (M_IDLE, M_RUN, M_WAIT, M_FAULT); END_TYPE
PROGRAM P
VAR
  M : Mode;
  I : INT;
  Busy : BOOL;
END_VAR
CASE I OF
  1: M := M_RUN;
  2: M := M_WAIT;
  3: M := M_FAULT;
ELSE
  M := M_IDLE;
END_CASE;
Busy := M = M_RUN OR M = M_WAIT;
END_PROGRAM
""",
    )
    assert "s.BUSY = (s.M in (1, 2))" in b._program.source
    for i in range(5):
        b.write("I", i)
        b.scan()
        assert b.read("Busy") is (i in (1, 2))


def test_same_sources_give_the_same_module(tmp_path):
    path = tmp_path / "t.st"
    path.write_text(HEADER + EXTREMES, encoding="utf-8")
    first, second = EngineBackend("python"), EngineBackend("python")
    first.load([path], 0.001)
    second.load([path], 0.001)
    assert first._program.source == second._program.source


# ---------------------------------------------------------------- initial stores


def _needed(body: str, *names: str) -> set[str]:
    lines = ["    " + line for line in body.strip("\n").splitlines()]
    return inits.needed(lines, names)


@pytest.mark.parametrize(
    "body, kept",
    [
        ("x = 1\ny = x", set()),
        ("y = x\nx = 1", {"x"}),
        ("x = x + 1", {"x"}),
        ("if c:\n    x = 1\nelse:\n    x = 2\ny = x", set()),
        ("if c:\n    x = 1\ny = x", {"x"}),
        ("if c:\n    x = 1\nelif d:\n    x = 2\nreturn x", {"x"}),
        ("if c:\n    x = 1\nelif d:\n    x = 2\nelse:\n    x = 3\nreturn x", set()),
        ("if x > 0:\n    x = 1", {"x"}),
        ("while c:\n    x = 1\ny = x", {"x"}),
        ("while c:\n    y = x\n    x = 1", {"x"}),
        ("while x < 3:\n    x = 1", {"x"}),
        ("while c:\n    if d:\n        break\n    x = 1\ny = x", {"x"}),
        ("f(x)", {"x"}),
        ("s.A = x", {"x"}),
        ("x.A = 1", {"x"}),
        ("t[x] = 1", {"x"}),
        ("return x", {"x"}),
        ("if c:\n    return 0\nx = 1\nreturn x", set()),
        ("y = (x := 1)\nreturn x", {"x"}),
        ("x += 1", {"x"}),
        ("pass", set()),
        ("y = 1", set()),
    ],
)
def test_an_initial_store_is_left_out_only_where_no_read_can_see_it(body, kept):
    assert _needed(body, "x") == kept


def test_temporaries_keep_the_initial_store_a_path_reads(tmp_path):
    b = load(
        tmp_path,
        """
FUNCTION Pick : INT
VAR_INPUT C : BOOL; END_VAR
VAR K : INT := 7; J : INT; END_VAR
IF C THEN
  Pick := K;
END_IF;
J := 2;
K := J;
END_FUNCTION
FUNCTION_BLOCK Fb
VAR_INPUT C : BOOL; END_VAR
VAR_OUTPUT Q, R : INT; END_VAR
VAR_TEMP T, U : INT; END_VAR
IF C THEN
  T := 5;
END_IF;
U := 3;
Q := T;
R := U;
END_FUNCTION_BLOCK
PROGRAM P
VAR
  C : BOOL;
  A, B, X, Y : INT;
  F : Fb;
END_VAR
F(C := C);
X := F.Q;
Y := F.R;
A := Pick(C);
B := Pick(NOT C);
C := NOT C;
END_PROGRAM
""",
    )
    source = b._program.source
    assert "v_T = 0" in source and "v_U = 0" not in source
    assert "v_K = 7" in source and "v_J = 0" not in source and "r_ = 0" in source
    b.scan()
    assert (b.read("X"), b.read("Y"), b.read("A"), b.read("B")) == (0, 3, 0, 7)
    b.scan()
    assert (b.read("X"), b.read("Y"), b.read("A"), b.read("B")) == (5, 3, 7, 0)


# ---------------------------------------------------------------- FB bodies written out

NESTED = """
FUNCTION_BLOCK Inner
VAR_INPUT Go : BOOL; K : INT; END_VAR
VAR_IN_OUT T : ARRAY[1..3] OF INT; END_VAR
VAR_OUTPUT Q : BOOL; N : INT; END_VAR
VAR Edge : R_TRIG; Count : INT; END_VAR
VAR_TEMP Tmp : INT; END_VAR
Edge(CLK := Go);
IF Edge.Q THEN
  Count := Count + 1;
  Tmp := K;
END_IF;
T[1 + Count MOD 3] := T[1 + Count MOD 3] + Tmp;
Q := Edge.Q;
N := Count;
END_FUNCTION_BLOCK

FUNCTION_BLOCK Early
VAR_INPUT Go : BOOL; END_VAR
VAR_OUTPUT N : INT; END_VAR
IF NOT Go THEN
  RETURN;
END_IF;
N := N + 1;
END_FUNCTION_BLOCK

FUNCTION_BLOCK Outer
VAR_INPUT Go : BOOL; K : INT; END_VAR
VAR_OUTPUT Sum : INT; END_VAR
VAR A, B : Inner; E : Early; Table : ARRAY[1..3] OF INT; END_VAR
A(Go := Go, K := K, T := Table);
B(Go := NOT Go, K := K + 1, T := Table);
E(Go := Go);
Sum := A.N + B.N + E.N + Table[1] + Table[2] + Table[3];
END_FUNCTION_BLOCK

PROGRAM P
VAR Go : BOOL; K : INT; O : Outer; Sum : INT; END_VAR
O(Go := Go, K := K);
Sum := O.Sum;
END_PROGRAM
"""


def _state(obj):
    if isinstance(obj, list):
        return [_state(v) for v in obj]
    slots = getattr(type(obj), "__slots__", None)
    if slots is not None:
        return {n: _state(getattr(obj, n)) for n in slots}
    return obj


def test_fb_bodies_written_out_in_the_caller_behave_as_called(tmp_path, monkeypatch):
    inline = load(tmp_path, NESTED, "inline.st")
    body = inline._program.source.split("def B_P(s):")[1]
    assert "B_OUTER(" not in body and "B_INNER(" not in body
    assert "B_EARLY(" in body  # a body with a RETURN is called
    monkeypatch.setattr(statements, "INLINE_DEPTH", 0)
    called = load(tmp_path, NESTED, "called.st")
    assert "B_OUTER(" in called._program.source.split("def B_P(s):")[1]
    rng = random.Random(5)
    for _ in range(60):
        go, k = rng.random() < 0.5, rng.randint(-40, 40)
        for b in (inline, called):
            b.write("Go", go)
            b.write("K", k)
            b.scan()
        assert _state(inline._program.instance) == _state(called._program.instance)
    assert inline.read("O.A.N") > 0 and inline.read("O.E.N") > 0


def test_a_fault_in_a_written_out_body_names_its_own_line(tmp_path):
    b = load(
        tmp_path,
        """
FUNCTION_BLOCK Div
VAR_INPUT D : INT; END_VAR
VAR_OUTPUT Q : INT; T : TIME; END_VAR
T := T#1s / D;
Q := 10 / D;
END_FUNCTION_BLOCK
PROGRAM P
VAR F : Div; D : INT := 1; Q : INT; END_VAR
F(D := D);
Q := F.Q;
END_PROGRAM
""",
        "div.st",
    )
    assert "B_DIV(" not in b._program.source.split("def B_P(s):")[1]
    b.scan()
    b.write("D", 0)
    # the TIME division raises in Python: its line is found from the traceback
    with pytest.raises(ScanFault, match=r"div\.st:6: run-time fault"):
        b.scan()
