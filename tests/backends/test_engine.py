"""The embedded ST engine: IEC/matiec semantics, refusals, the parse cache and
the real plc/ program.  Expected values come from independent oracles (numpy
float32 arithmetic, C rules written out) or from matiec's library sources."""

from __future__ import annotations

import re
import statistics
import time
from pathlib import Path

import numpy as np
import pytest

from codegen.errors import PickarmError
from runner.backends.engine import EngineBackend
from runner.backends.engine.runtime import ScanFault

HEADER = "(* engine test *)\n"


def load(tmp_path: Path, text: str, name: str = "t.st", scan_s: float = 0.001) -> EngineBackend:
    path = tmp_path / name
    path.write_text(HEADER + text, encoding="utf-8")
    backend = EngineBackend()
    backend.load([path], scan_s)
    return backend


ARITH = """
PROGRAM P
VAR
  R, S, Acc, AccLit, Three, Dbl, Flt : REAL;
  Tenth : REAL := 0.1;
  I, J, Q1, Q2, M1, M2, M0 : INT;
  U : UDINT;
  D : DINT;
  K : INT := 32767;
  R2I_a, R2I_b, R2I_c, R2I_d : INT;
  R2U : UDINT;
  TS : UDINT;
  W : WORD := 16#00F0;
  N : INT;
END_VAR
S := 0.1;
FOR N := 1 TO 1000 DO
  Acc := Acc + S;
  AccLit := AccLit + 0.1;
END_FOR;
Three := 3.0;
Dbl := Three * 0.1 * 3.0;
Flt := Three * Tenth * Three;
K := K + 1;
U := U - 1;
I := 30000; J := 30000;
Q1 := (I + J) / 2;
Q2 := -7 / 2;
M1 := -7 MOD 2;
M2 := 7 MOD -2;
M0 := 7 MOD 0;
D := 2147483647;
D := D + 1;
R2I_a := REAL_TO_INT(2.5);
R2I_b := REAL_TO_INT(3.5);
R2I_c := REAL_TO_INT(-2.5);
R2I_d := REAL_TO_INT(-2.6);
R2U := REAL_TO_UDINT(-1.0);
TS := TIME_TO_UDINT(T#1500ms);
W := NOT W;
END_PROGRAM
"""


def test_real_is_float32_and_untyped_literals_are_double(tmp_path):
    b = load(tmp_path, ARITH)
    b.scan()
    s = np.float32(0.1)
    acc = np.float32(0.0)
    acc_lit = np.float32(0.0)
    for _ in range(1000):
        acc = np.float32(acc + s)  # float + float in float
        acc_lit = np.float32(np.float64(acc_lit) + 0.1)  # float + double literal, rounded on store
    assert b.read("Acc") == float(acc)
    assert b.read("AccLit") == float(acc_lit)
    f = np.float32
    # REAL * double literal * double literal: one rounding, at the store
    assert b.read("Dbl") == float(f(np.float64(f(3.0)) * 0.1 * 3.0))
    # REAL * REAL * REAL: rounded after every operation
    assert b.read("Flt") == float(f(f(f(3.0) * f(0.1)) * f(3.0)))
    assert b.read("Dbl") != b.read("Flt")  # the two C evaluations really differ here


def test_integers_wrap_and_divide_as_c(tmp_path):
    b = load(tmp_path, ARITH)
    b.scan()
    assert b.read("K") == -32768
    assert b.read("U") == 2**32 - 1
    assert b.read("D") == -(2**31)
    assert b.read("Q1") == 30000  # INT promoted to C int: no wrap inside
    assert b.read("Q2") == -3  # truncation toward zero
    assert (b.read("M1"), b.read("M2"), b.read("M0")) == (-1, 1, 0)
    assert b.read("W") == 0xFF0F


def test_real_to_integer_conversions_follow_matiec(tmp_path):
    b = load(tmp_path, ARITH)
    b.scan()
    # matiec __real_round: half to even; unsigned targets clamp negatives to 0
    assert [b.read(n) for n in ("R2I_a", "R2I_b", "R2I_c", "R2I_d")] == [2, 4, -2, -3]
    assert b.read("R2U") == 0
    assert b.read("TS") == 1  # matiec's TIME_TO_* gives whole seconds (tv_sec)


CONTROL = """
TYPE PA_R3 : ARRAY[1..3] OF REAL; END_TYPE
TYPE REC :
STRUCT
    Count : INT;
    Vals  : PA_R3;
END_STRUCT;
END_TYPE
FUNCTION_BLOCK FB_Count
VAR_INPUT Go : BOOL; END_VAR
VAR_OUTPUT N : INT; END_VAR
VAR_IN_OUT R : REC; Z : INT; END_VAR
VAR E : R_TRIG; END_VAR
E(CLK := Go);
IF E.Q THEN
  N := N + 1;
  R.Count := R.Count + 1;
  R.Vals[R.Count] := INT_TO_REAL(N) * 1.5;
END_IF;
Z := Z * 2;
END_FUNCTION_BLOCK
FUNCTION F_Sum : REAL
VAR_INPUT V : PA_R3; END_VAR
VAR i : INT; END_VAR
FOR i := 1 TO 3 DO
  F_Sum := F_Sum + V[i];
END_FOR;
END_FUNCTION
PROGRAM P
VAR
  Go : BOOL;
  C : FB_Count;
  Rec : REC;
  Z : INT := 1;
  Got : INT;
  Sum : REAL;
  OneLoop, DownLoop, ExitAt, WhileN, RepeatN, CaseOut, i : INT;
  Idx : INT := 1;
  Arr : ARRAY[1..3] OF DINT := [7, 2(9)];
END_VAR
C(Go := Go, R := Rec, Z := Z, N => Got);
Sum := F_Sum(Rec.Vals);
OneLoop := 0;
FOR i := 1 TO 1 DO OneLoop := OneLoop + 1; END_FOR;
DownLoop := 0;
FOR i := 10 TO 1 BY -3 DO DownLoop := DownLoop * 10 + i; END_FOR;
FOR i := 1 TO 100 DO
  IF i = 7 THEN ExitAt := i; EXIT; END_IF;
END_FOR;
WhileN := 0;
WHILE WhileN < 5 DO WhileN := WhileN + 2; END_WHILE;
RepeatN := 10;
REPEAT RepeatN := RepeatN - 4; UNTIL RepeatN < 0 END_REPEAT;
CASE Got OF
  0: CaseOut := 100;
  1, 2: CaseOut := 200;
  3..5: CaseOut := 300;
ELSE
  CaseOut := -1;
END_CASE;
Arr[Idx] := Arr[Idx] + 1;
END_PROGRAM
"""


FUNCTION_IN_OUT = """
FUNCTION F_Mix : INT
VAR_INPUT A : INT; END_VAR
VAR_IN_OUT Acc : INT; END_VAR
VAR_OUTPUT Twice : INT; END_VAR
Acc := Acc + A;
Twice := 2 * A;
F_Mix := A + 1;
END_FUNCTION
PROGRAM P
VAR
  A : INT := 3;
  Acc : INT := 10;
  Twice, Ret, Ret2 : INT;
  Acc2 : INT := 100;
END_VAR
Ret := F_Mix(A := A, Acc := Acc, Twice => Twice);
Ret2 := F_Mix(A := A, Acc := Acc2);
END_PROGRAM
"""


def test_function_in_out_named_after_an_input(tmp_path):
    """A scalar in-out copied back once, whichever named inputs come before or after it."""
    b = load(tmp_path, FUNCTION_IN_OUT)
    b.scan()
    assert (b.read("Acc"), b.read("Twice"), b.read("Ret")) == (13, 6, 4)
    assert (b.read("Acc2"), b.read("Ret2")) == (103, 4)  # no output bound, an input first
    b.scan()
    assert (b.read("Acc"), b.read("Twice"), b.read("Ret"), b.read("Acc2")) == (16, 6, 4, 106)


def test_fb_state_in_out_and_functions(tmp_path):
    b = load(tmp_path, CONTROL)
    b.scan()
    assert (b.read("Got"), b.read("Z"), b.read("CaseOut")) == (0, 2, 100)
    for n in range(1, 4):  # three rising edges
        b.write("Go", True)
        b.scan()
        b.write("Go", False)
        b.scan()
        assert b.read("Got") == n  # FB output kept between calls, assigned through =>
    assert b.read("Rec.Count") == 3  # the struct was updated through VAR_IN_OUT
    assert b.read("Rec.Vals")[:3] == [1.5, 3.0, 4.5]
    assert b.read("Z") == 2**7  # scalar in-out copied back every call
    assert b.read("Sum") == 9.0  # FUNCTION return value, array passed by value
    assert b.read("CaseOut") == 300


def test_loops_follow_iec(tmp_path):
    b = load(tmp_path, CONTROL)
    b.scan()
    assert b.read("OneLoop") == 1  # IEC: one iteration (matiec 6bb2c33 runs none)
    assert b.read("DownLoop") == ((10 * 10 + 7) * 10 + 4) * 10 + 1  # 10, 7, 4, 1
    assert b.read("ExitAt") == 7
    assert b.read("WhileN") == 6
    assert b.read("RepeatN") == -2
    assert b.read("Arr") == [8, 9, 9]


def test_array_index_out_of_range_faults_with_file_and_line(tmp_path):
    b = load(tmp_path, CONTROL)
    b.write("Idx", 4)
    with pytest.raises(ScanFault, match=r"t\.st:\d+: array index 4 outside \[1\.\.3\]"):
        b.scan()


TIMERS = """
PROGRAM P
VAR
  In1 : BOOL;
  Ton1 : TON; Tof1 : TOF; Tp1 : TP; Rt : R_TRIG; Ft : F_TRIG; Cu : CTU;
  TonQ, TofQ, TpQ, RtQ, FtQ, CuQ : BOOL;
  TonEt : TIME;
  CuCv : INT;
  Lit : TIME := T#1s_500ms;
END_VAR
Ton1(IN := In1, PT := T#10ms, Q => TonQ, ET => TonEt);
Tof1(IN := In1, PT := T#5ms, Q => TofQ);
Tp1(IN := In1, PT := T#3ms, Q => TpQ);
Rt(CLK := In1, Q => RtQ);
Ft(CLK := In1, Q => FtQ);
Cu(CU := In1, R := FALSE, PV := 2, Q => CuQ, CV => CuCv);
END_PROGRAM
"""


def test_timers_and_edges_as_matiec_library(tmp_path):
    b = load(tmp_path, TIMERS)
    assert b.read("Lit") == (1, 500_000_000)
    trace = []
    for k in range(40):
        b.write("In1", 0 <= k - 2 < 20)  # IN high for scans 2..21
        b.scan()
        trace.append((b.read("TonQ"), b.read("TofQ"), b.read("TpQ"), b.read("RtQ"), b.read("FtQ")))
    ton = [t[0] for t in trace]
    # the edge is seen at scan 2 (t = 2 ms); Q when START + PT <= now: scan 12
    assert ton.index(True) == 12 and ton[21] and not ton[22]
    tof = [t[1] for t in trace]
    assert tof[2] and tof[22 + 4] and not tof[22 + 5]  # off-delay of 5 ms after IN falls at 22
    tp = [t[2] for t in trace]
    assert [k for k, q in enumerate(tp) if q] == [2, 3, 4]
    assert [k for k, t in enumerate(trace) if t[3]] == [2]
    # F_TRIG (Q := NOT CLK AND NOT M, M starting FALSE) fires on the very first
    # call with CLK low, as in matiec's library and the standard's definition
    assert [k for k, t in enumerate(trace) if t[4]] == [0, 22]
    assert b.read("CuCv") == 1 and not b.read("CuQ")


def test_time_runs_from_zero_by_the_scan_interval(tmp_path):
    b = load(tmp_path, TIMERS, scan_s=0.004)
    b.write("In1", True)
    b.scan()  # t = 0: edge
    b.scan()  # t = 4 ms
    assert b.read("TonEt") == (0, 4_000_000)
    assert b.time_s == pytest.approx(0.008)


@pytest.mark.parametrize(
    "snippet,what",
    [
        ("x S= TRUE;", "S="),
        ("CONTINUE;", "CONTINUE"),
        ("JMP lbl;", "JMP"),
    ],
)
def test_unsupported_statements_are_refused_with_file_and_line(tmp_path, snippet, what):
    text = f"PROGRAM P\nVAR x : BOOL; END_VAR\nx := TRUE;\n{snippet}\nEND_PROGRAM\n"
    with pytest.raises(PickarmError, match=rf"t\.st:5: unsupported {what}"):
        load(tmp_path, text)


def test_type_mismatch_is_refused(tmp_path):
    text = "PROGRAM P\nVAR i : INT; d : DINT; END_VAR\nd := i;\nEND_PROGRAM\n"
    with pytest.raises(PickarmError, match=r"t\.st:4: type mismatch: cannot assign INT to DINT"):
        load(tmp_path, text)


def test_io_by_signal_name(tmp_path):
    text = """
PROGRAM SoftPlc
VAR
    Start AT %IX0.0 : BOOL;
    Count AT %ID1 : UDINT;
    Freq AT %QD1 : REAL;
    Seen AT %QX0.0 : BOOL;
END_VAR
Seen := Start;
Freq := UDINT_TO_REAL(Count) / 3.0;
END_PROGRAM
"""
    b = load(tmp_path, text)
    assert {n: (p.address, p.type, p.direction) for n, p in b.io_map.items()} == {
        "Start": ("%IX0.0", "BOOL", "input"),
        "Count": ("%ID1", "UDINT", "input"),
        "Freq": ("%QD1", "REAL", "output"),
        "Seen": ("%QX0.0", "BOOL", "output"),
    }
    b.write_inputs({"Start": True, "Count": 2**32 + 10})  # wraps as a C store does
    b.scan()
    assert b.read_outputs() == {"Freq": float(np.float32(np.float64(10) / 3.0)), "Seen": True}
    with pytest.raises(PickarmError, match="Freq: an output"):
        b.write_inputs({"Freq": 1.0})
    with pytest.raises(PickarmError, match="Nope: not a signal"):
        b.write_inputs({"Nope": 1})


@pytest.mark.slow
def test_parse_cache_warm_and_corrupt(tmp_path, monkeypatch):
    from runner.backends.engine import module_cache, parse

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    text = "PROGRAM P\nVAR i : INT; END_VAR\ni := i + 1;\nEND_PROGRAM\n"
    first = load(tmp_path, text)
    assert first.cache_hits == {str(tmp_path / "t.st"): False}
    entries = list(parse.cache_dir().glob("*.pickle"))
    assert len(entries) == 1
    second = load(tmp_path, text)
    assert second.cache_hits == {str(tmp_path / "t.st"): True}
    entries[0].write_bytes(b"not a pickle")
    for entry in module_cache.cache_dir().glob("*"):  # else the compiled module serves it
        entry.unlink()
    third = load(tmp_path, text)
    assert third.cache_hits == {str(tmp_path / "t.st"): False}  # rebuilt
    third.scan()
    assert third.read("i") == 1
    assert load(tmp_path, text).cache_hits == {str(tmp_path / "t.st"): True}


# ---------------------------------------------------------------------------
# The real program of plc/


@pytest.fixture(scope="module")
def real_sources(tmp_path_factory):
    from runner.backends.base import program_sources

    repo = Path(__file__).resolve().parents[2]
    if not (repo / "plc" / "softplc" / "softplc.st").is_file():
        pytest.skip("plc/softplc/softplc.st not written yet")
    from runner.cli.main import main

    out = tmp_path_factory.mktemp("gen") / "generated"
    assert main(["st", "--out", str(out)]) == 0
    return program_sources(repo / "plc", out)


@pytest.mark.slow
def test_real_program_runs_a_row_against_the_gantry(real_sources):
    from codegen.config import load_config
    from runner.backends.iomap import read_iomap
    from runner.plant.gantry import Gantry
    from runner.plant.records import GantryParams

    b = EngineBackend()
    b.load(real_sources, 0.001)
    iomap = read_iomap(next(p for p in real_sources if p.name == "softplc.st"))
    assert {s.name: (s.address, s.iec_type) for s in iomap.signals} == {
        n: (p.address, p.type) for n, p in b.io_map.items()
    }
    plant = Gantry(GantryParams.from_config(load_config(None)), log_pulses=False)
    inputs = dict(plant.initial_inputs(), RowsRequest=1)
    costs = []
    outputs = {}
    for k in range(20000):
        if k == 2:
            inputs["Start"] = True
        b.write_inputs(inputs)
        t0 = time.perf_counter()
        b.scan()
        costs.append(time.perf_counter() - t0)
        outputs = b.read_outputs()
        inputs = plant.apply(outputs, k * 0.001, 0.001)
        if outputs["SeqDone"] or outputs["Fault"]:
            break
    assert not outputs["Fault"], outputs
    assert outputs["SeqDone"]
    assert plant.rows_advanced == 1
    median_us = statistics.median(costs) * 1e6
    print(f"engine: median {median_us:.1f} us per scan over {len(costs)} scans")


@pytest.mark.slow
def test_real_program_warm_start_uses_the_cache(real_sources):
    EngineBackend().load(real_sources, 0.001)  # warm the cache
    b = EngineBackend()
    b.load(real_sources, 0.001)
    assert b.cache_hits and all(b.cache_hits.values())
    print(f"engine: warm load {b.load_seconds:.2f} s")


ENUM = """
TYPE E_Mode : (Idle, Running, Done); END_TYPE
PROGRAM P
VAR
  Mode : E_Mode;
  Steps, Zero, Q : INT;
END_VAR
CASE Mode OF
  Idle: Mode := Running;
  Running: Steps := Steps + 1;
    IF Steps >= 3 THEN Mode := Done; END_IF;
END_CASE;
IF Mode = Done THEN
  Q := Steps / Zero;
END_IF;
END_PROGRAM
"""


def test_enumerations_and_a_division_by_zero_fault(tmp_path):
    b = load(tmp_path, ENUM)
    for _ in range(3):
        b.scan()
    assert b.read("Steps") == 2 and b.read("Mode") == 1  # ordinals, as matiec's C enum
    with pytest.raises(ScanFault, match=r"t\.st:15: integer division by zero"):
        b.scan()
    assert b.read("Steps") == 3 and b.read("Mode") == 2


TEMPS = """
TYPE Mode : (M_IDLE, M_BUSY); END_TYPE
FUNCTION_BLOCK Counter
VAR_INPUT
  Bump : INT;
END_VAR
VAR_OUTPUT
  SeenTemp, SeenKept, SeenFlag, SeenMode : INT;
END_VAR
VAR
  Kept : INT;
END_VAR
VAR_TEMP
  Scratch : INT;
  Flag : BOOL;
  Now : Mode;
END_VAR
SeenTemp := Scratch;
SeenKept := Kept;
SeenFlag := BOOL_TO_INT(Flag);
IF Now = M_BUSY THEN SeenMode := 1; ELSE SeenMode := 0; END_IF;
Scratch := Scratch + Bump;
Kept := Kept + Bump;
Flag := TRUE;
Now := M_BUSY;
END_FUNCTION_BLOCK
PROGRAM P
VAR
  C : Counter;
  Temp, Kept, Flag, NowMode, ProgTemp : INT;
END_VAR
VAR_TEMP
  Mine : INT;
END_VAR
C(Bump := 5);
C(Bump := 5);
Temp := C.SeenTemp;
Kept := C.SeenKept;
Flag := C.SeenFlag;
NowMode := C.SeenMode;
ProgTemp := Mine;
Mine := 42;
END_PROGRAM
"""


def test_var_temp_starts_at_zero_in_every_call(tmp_path):
    """IEC 61131-3 and matiec (its C sets every VAR_TEMP to 0 at the top of
    the body): nothing written to a VAR_TEMP survives the call, in a function
    block (called twice a scan here) and in the PROGRAM; a VAR keeps its value."""
    b = load(tmp_path, TEMPS)
    for scan in range(1, 4):
        b.scan()
        assert (b.read("Temp"), b.read("Flag"), b.read("NowMode"), b.read("ProgTemp")) == (
            0,
            0,
            0,
            0,
        )
        assert b.read("Kept") == 10 * scan - 5
    block = type(b.read("C"))  # the Python program's class, or the native program's mirror
    members = getattr(block, "__slots__", None) or [name for name, _ in block._fields_]
    assert "KEPT" in members and "SCRATCH" not in members  # a local of the body, not instance state
    with pytest.raises(AttributeError):
        b.read("C.Scratch")


@pytest.mark.parametrize(
    "decl,what",
    [
        ("t : INT := 7;", "initial value in VAR_TEMP"),
        ("t : ARRAY[1..3] OF INT;", "VAR_TEMP of type ARRAY"),
        ("t : TON;", "VAR_TEMP of type TON"),
    ],
)
def test_var_temp_that_matiec_cannot_build_is_refused(tmp_path, decl, what):
    """matiec refuses an initial value or an FB instance in VAR_TEMP, and
    writes C that gcc refuses for a structure or array there (an empty
    re-initialisation)."""
    text = f"PROGRAM P\nVAR x : INT; END_VAR\nVAR_TEMP\n  {decl}\nEND_VAR\nx := 1;\nEND_PROGRAM\n"
    with pytest.raises(PickarmError, match=rf"t\.st:5: unsupported {what}"):
        load(tmp_path, text)


@pytest.mark.parametrize(
    "decl,what",
    [
        ("p : POINTER TO INT;", "POINTER"),
        ("s : STRING;", "STRING"),
    ],
)
def test_unsupported_declarations_are_refused(tmp_path, decl, what):
    text = f"PROGRAM P\nVAR\n  {decl}\nEND_VAR\nEND_PROGRAM\n"
    with pytest.raises(PickarmError, match=rf"t\.st:\d+: unsupported.*{what}"):
        load(tmp_path, text)


@pytest.mark.slow
def test_syntax_error_names_file_and_line(tmp_path):
    text = "PROGRAM P\nVAR i : INT; END_VAR\ni := := 2;\nEND_PROGRAM\n"
    with pytest.raises(PickarmError, match=r"t\.st:4: ST syntax error"):
        load(tmp_path, text)


# ---------------------------------------------------------------------------
# Generated tables: read by codegen/st/read.py, played as native functions


def table_types(bound: int = 4, udint: str = "UDINT") -> str:
    """plc/pa_types.st's types with arrays of ``bound`` elements, and a
    PROGRAM that calls every generated function."""
    return f"""
TYPE PA_REALS : ARRAY[1..{bound}] OF REAL; END_TYPE
TYPE PA_UDINTS : ARRAY[1..{bound}] OF {udint}; END_TYPE
TYPE PA_BOOLS : ARRAY[1..{bound}] OF BOOL; END_TYPE
TYPE PA_AXIS_TABLE :
STRUCT
    Sections : INT;
    StartHz : PA_REALS;
    EndHz : PA_REALS;
    Pulses : PA_UDINTS;
    Forward : PA_BOOLS;
    DurationUs : PA_UDINTS;
END_STRUCT;
END_TYPE
TYPE PA_PARAMS :
STRUCT
    Rows : INT;
    GripUs : UDINT;
    ReleaseUs : UDINT;
    ScanUs : UDINT;
    HomeHz : REAL;
    Blended : BOOL;
    PulsesPerRev : UDINT;
    XEncoderCounts : UDINT;
    YEncoderCounts : UDINT;
    FollowWindow : UDINT;
END_STRUCT;
END_TYPE
PROGRAM P
VAR
  LiftX, LiftY, Arc1X, Arc1Y, Arc2X, Arc2Y, DescX, DescY : PA_AXIS_TABLE;
  Par : PA_PARAMS;
  Ok : BOOL;
END_VAR
Ok := PA_LoadLift(X := LiftX, Y := LiftY);
Ok := PA_LoadArc1(X := Arc1X, Y := Arc1Y) AND Ok;
Ok := PA_LoadArc2(X := Arc2X, Y := Arc2Y) AND Ok;
Ok := PA_LoadDescent(X := DescX, Y := DescY) AND Ok;
Ok := PA_LoadParams(P := Par) AND Ok;
END_PROGRAM
"""


@pytest.fixture(scope="module")
def tables_text() -> str:
    """The exact tables in 3 sections, as `pickarm st` writes them (every move
    the same count; the blended file's own counts are the next test's)."""
    from conftest import tables_for

    from codegen.config import config_with, load_config

    return tables_for(config_with(load_config(None), sections=3, method="exact"))


def _table_program(
    tmp_path: Path, text: str, types: str | None = None, name: str = "tables.st"
) -> EngineBackend:
    (tmp_path / "types.st").write_text(types or table_types(), encoding="utf-8")
    (tmp_path / name).write_text(text, encoding="utf-8")
    b = EngineBackend()
    b.load([tmp_path / "types.st", tmp_path / name], 0.001)
    return b


def _column(text: str, function: str, axis: str, column: str) -> list[str]:
    """The literals of one column of one function, straight from the text (the oracle)."""
    body = text.split(f"FUNCTION {function} ", 1)[1].split("END_FUNCTION", 1)[0]
    return re.findall(rf"\b{axis}\.{column}\[\s*\d+\] := *([^;]+);", body)


def test_generated_tables_are_read_natively_with_real_rounding(tmp_path, tables_text):
    # not under generated/: recognised by the generator's header line
    b = _table_program(tmp_path, tables_text)
    assert list(b.cache_hits) == [str(tmp_path / "types.st")]  # the table skipped blark
    b.scan()
    assert b.read("Ok") is True
    for var, function, axis in (
        ("Arc2X", "PA_LoadArc2", "X"),
        ("LiftY", "PA_LoadLift", "Y"),
        ("DescY", "PA_LoadDescent", "Y"),
    ):
        assert b.read(f"{var}.Sections") == 3
        for column in ("StartHz", "EndHz"):
            want = [
                float(np.float32(float(v))) for v in _column(tables_text, function, axis, column)
            ]
            assert b.read(f"{var}.{column}") == want + [0.0]
        for column in ("Pulses", "DurationUs"):
            want = [int(v) for v in _column(tables_text, function, axis, column)]
            assert b.read(f"{var}.{column}") == want + [0]
        want = [v.strip() == "TRUE" for v in _column(tables_text, function, axis, "Forward")]
        assert b.read(f"{var}.Forward") == want + [False]
    assert b.read("Arc2X.Pulses")[:3] != [0, 0, 0] and b.read("DescY.Forward")[0] is False
    home = re.search(r"P\.HomeHz *:= *([\d.]+);", tables_text)[1]
    assert (b.read("Par.Rows"), b.read("Par.ScanUs"), b.read("Par.HomeHz")) == (
        16,
        1000,
        float(np.float32(float(home))),
    )


def test_generated_tables_of_different_section_counts_are_read_natively(tmp_path):
    """A blended plan's file: the lift and descent in 3 sections, its out
    moves in 6; each function stores its own count."""
    from conftest import tables_for

    from codegen.config import config_with, load_config

    text = tables_for(config_with(load_config(None), sections=3, method="blended"))
    b = _table_program(tmp_path, text, table_types(bound=6))
    b.scan()
    assert b.read("Ok") is True
    assert [b.read(f"{v}.Sections") for v in ("LiftY", "Arc1X", "Arc2Y", "DescX")] == [3, 6, 6, 3]
    assert b.read("Arc1X.Pulses") == [int(v) for v in _column(text, "PA_LoadArc1", "X", "Pulses")]
    assert b.read("LiftY.Pulses")[3:] == [0, 0, 0] and b.read("Par.Blended") is True


def test_hand_edited_table_is_refused_by_the_engine_as_by_the_table_reader(tmp_path, tables_text):
    """A value the summary comment contradicts: the engine refuses the file with
    the one-line error codegen/st/read.py (and so `pickarm diff`) gives."""
    from codegen.errors import TableError
    from codegen.st.read import read_tables

    before, arc1 = tables_text.split("FUNCTION PA_LoadArc1", 1)
    row = re.search(r"X\.Pulses\[1\] := *(\d+);", arc1)
    edited = (
        before
        + "FUNCTION PA_LoadArc1"
        + arc1.replace(row[0], f"X.Pulses[1] := {int(row[1]) + 1};", 1)
    )
    path = tmp_path / "generated" / "pa_tables.st"
    path.parent.mkdir()
    path.write_text(edited, encoding="utf-8")
    with pytest.raises(TableError) as reader:
        read_tables(edited, str(path))
    b = EngineBackend()
    with pytest.raises(TableError) as engine:
        b.load([path], 0.001)
    assert str(engine.value) == str(reader.value)
    assert str(engine.value).startswith(f"not a pickarm table: {path} (line ")
    assert "summary says" in str(engine.value) and "\n" not in str(engine.value)


@pytest.mark.parametrize(
    "types,message",
    [
        (
            table_types(bound=2),
            r"tables\.st: PA_LoadLift: X\.StartHz\[3\]: index 3 outside \[1\.\.2\]",
        ),
        (
            table_types(udint="SINT"),
            r"tables\.st: PA_LoadLift: X\.DurationUs\[1\]: \d+ out of range for SINT",
        ),
        (
            table_types().replace("Forward : PA_BOOLS", "Forward : PA_REALS"),
            r"tables\.st: PA_LoadLift: X\.Forward\[1\]: True is not a REAL",
        ),
        (
            table_types().replace("HomeHz : REAL", "HomeHz : INT"),
            r"tables\.st: PA_LoadParams: P\.HomeHz: [\d.]+ is not an integer",
        ),
        (
            table_types().replace("    Sections : INT;\n", ""),
            r"tables\.st: PA_LoadLift: X\.Sections: PA_AXIS_TABLE has no member Sections",
        ),
    ],
)
def test_table_that_does_not_fit_the_declared_types_is_refused(
    tmp_path, tables_text, types, message
):
    with pytest.raises(PickarmError, match=message):
        _table_program(tmp_path, tables_text, types)


def test_a_table_function_declared_twice_is_refused(tmp_path, tables_text):
    (tmp_path / "types.st").write_text(table_types(), encoding="utf-8")
    for name in ("tables.st", "again.st"):
        (tmp_path / name).write_text(tables_text, encoding="utf-8")
    with pytest.raises(PickarmError, match=r"again\.st: PA_LoadLift is declared twice"):
        EngineBackend().load([tmp_path / n for n in ("types.st", "tables.st", "again.st")], 0.001)
