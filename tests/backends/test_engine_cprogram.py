"""The engine's native program (the ST compiled to C, runner/backends/engine/cemit.py)
against its Python program, scan by scan.

The proof that the native program may be the engine's default: in a closed
loop (the Python program driving the kinematic plant, the native program
given the same inputs every scan), every output of every scan is the same
value, and the whole instance (every FB, table and local) is the same at
regular scans and at the end, for a full blended tray, an E-stop with its
recovery and a following error.  Then per construct (integer wrap, float32
rounding, division, CASE, FOR, arrays of structures), the run-time faults,
the fallbacks (a construct the emitter refuses, no C compiler) and a corrupt
cached library.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

from codegen.errors import PickarmError
from runner.backends.engine import EngineBackend
from runner.backends.engine.native_lib import snapshot as native_snapshot
from runner.backends.engine.runtime import ScanFault

REPO = Path(__file__).resolve().parents[2]


def _python_snapshot():
    spec = importlib.util.spec_from_file_location(
        "engine_replay", REPO / "bench" / "engine_replay.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.snapshot


python_snapshot = _python_snapshot()


def pair(sources: list[Path], scan_s: float = 0.001) -> tuple[EngineBackend, EngineBackend]:
    native, python = EngineBackend("native"), EngineBackend("python")
    native.load(sources, scan_s)
    python.load(sources, scan_s)
    assert native.program_kind == "native" and python.program_kind == "python"
    return native, python


def same_instance(native: EngineBackend, python: EngineBackend) -> bool:
    return repr(native_snapshot(native.instance)) == repr(python_snapshot(python.instance))


def first_instance_difference(native: EngineBackend, python: EngineBackend) -> str:
    a, b = native_snapshot(native.instance), python_snapshot(python.instance)
    names = list(vars(type(python.instance)).get("__slots__", ()))
    for name, x, y in zip(names, a, b):
        if repr(x) != repr(y):
            return f"{name}: native {str(x)[:300]} python {str(y)[:300]}"
    return "same"


# ---------------------------------------------------------------------------
# The real program, closed loop


def _sources(tmp_path: Path, config) -> list[Path]:
    from conftest import tables_for  # noqa: PLC0415

    from codegen.st.format import TABLES_FILE  # noqa: PLC0415
    from runner.backends.base import program_sources  # noqa: PLC0415

    generated = tmp_path / "generated"
    generated.mkdir()
    (generated / TABLES_FILE).write_text(tables_for(config), encoding="utf-8")
    return program_sources(REPO / "plc", generated)


def closed_loop(config, sources, rows, presses, faults=(), max_scans=200_000, every=2000):
    """The Python program drives the plant; the native program is given the
    same inputs.  Returns the scans run and the outputs of the last one."""
    from runner.plant.gantry import Gantry  # noqa: PLC0415
    from runner.plant.records import GantryParams  # noqa: PLC0415

    native, python = pair(sources, config.plc.scan_time_s)
    assert same_instance(native, python), first_instance_difference(native, python)
    assert native.read_outputs() == python.read_outputs()
    plant = Gantry(GantryParams.from_config(config), faults=faults, log_pulses=False)
    operator = {"Start": False, "Stop": False, "Reset": False, "RowsRequest": rows}
    plant_inputs = plant.initial_inputs()
    dt = config.plc.scan_time_s
    done_at = None
    out: dict = {}
    errors: set[int] = set()  # the ErrorIDs the run latched
    for k in range(max_scans):
        operator.update(presses.get(k, {}))
        values = {**plant_inputs, **operator}
        python.write_inputs(values)
        native.write_inputs(values)
        python.scan()
        native.scan()
        out = python.read_outputs()
        got = native.read_outputs()
        if repr(got) != repr(out):
            diff = {n: (got[n], out[n]) for n in out if repr(got[n]) != repr(out[n])}
            pytest.fail(f"scan {k}: native != python (native, python): {diff}")
        if k % every == 0 and not same_instance(native, python):
            pytest.fail(f"scan {k}: instances differ: {first_instance_difference(native, python)}")
        if out["Fault"]:
            errors.add(out["ErrorID"])
        if out["SeqDone"] and k > max(presses) and done_at is None:
            done_at = k
        if done_at is not None and k >= done_at + 20:
            break
        plant_inputs = plant.apply(out, k * dt, dt)
    assert same_instance(native, python), first_instance_difference(native, python)
    assert native.scans == python.scans
    return k + 1, out, plant, errors


START = {2: {"Start": True}, 4: {"Start": False}}


@pytest.mark.slow
def test_native_equals_python_over_a_full_blended_tray(tmp_path):
    from codegen.config import config_with, load_config  # noqa: PLC0415

    config = config_with(load_config(None), {"planning.method": "blended"})
    scans, out, plant, errors = closed_loop(config, _sources(tmp_path, config), 16, START)
    assert 100_000 < scans < 200_000  # ended by SeqDone, not by the cap
    assert plant.rows_advanced == 16 and not errors and not out["Fault"]


@pytest.mark.slow
def test_native_equals_python_through_an_estop_and_its_recovery(tmp_path):
    from codegen.config import load_config  # noqa: PLC0415
    from runner.plant.faults import EStop  # noqa: PLC0415

    config = load_config(None)
    presses = {
        **START,
        5000: {"Reset": True},
        5002: {"Reset": False},
        5200: {"Start": True},
        5202: {"Start": False},
    }
    _, out, _, errors = closed_loop(
        config,
        _sources(tmp_path, config),
        2,
        presses,
        faults=(EStop(3.0, release_s=3.1),),
        max_scans=40_000,
        every=500,
    )
    assert errors == {0x1001} and not out["Fault"]  # ERR_ESTOP latched, cleared by the Reset


@pytest.mark.slow
def test_native_equals_python_through_a_following_error(tmp_path):
    from codegen.config import config_with, load_config  # noqa: PLC0415
    from runner.plant.faults import LostPulses  # noqa: PLC0415

    encoders = {"load.x.encoder_counts_per_rev": 4000, "load.y.encoder_counts_per_rev": 1000}
    config = config_with(load_config(None), encoders)
    presses = {**START, 3200: {"Reset": True}, 3202: {"Reset": False}}
    presses.update({3400: {"Start": True}, 3402: {"Start": False}})
    _, _, _, errors = closed_loop(
        config,
        _sources(tmp_path, config),
        1,
        presses,
        faults=(LostPulses("x", 7, 2.5),),
        max_scans=12_000,
        every=500,
    )
    assert 0x0106 in errors  # X's following error


# ---------------------------------------------------------------------------
# Per construct: a small program run by both, every scan compared


CONSTRUCTS = """
TYPE PT : STRUCT a : INT; b : REAL; f : BOOL; END_STRUCT; END_TYPE
TYPE MODE : (M_IDLE, M_RUN, M_STOP); END_TYPE
FUNCTION Twice : DINT
VAR_INPUT x : DINT; END_VAR
VAR_OUTPUT carry : BOOL; END_VAR
Twice := x * 2;
carry := x > 1073741823;
END_FUNCTION
FUNCTION SumPts : REAL
VAR_IN_OUT pts : ARRAY[1..4] OF PT; END_VAR
VAR i : INT; END_VAR
FOR i := 1 TO 4 DO
  SumPts := SumPts + pts[i].b;
  IF pts[i].b > 100.0 THEN RETURN; END_IF;
END_FOR;
END_FUNCTION
FUNCTION_BLOCK Acc
VAR_INPUT step : INT; END_VAR
VAR_OUTPUT total : INT; edge : BOOL; END_VAR
VAR trig : R_TRIG; END_VAR
total := total + step;
trig(CLK := total > 0);
edge := trig.Q;
END_FUNCTION_BLOCK
PROGRAM P
VAR
  k AT %IW0 : INT;
  r AT %ID1 : REAL;
  d AT %ID2 : DINT;
  w8 AT %QW0 : INT;
  q AT %QW1 : INT;
  m AT %QW2 : INT;
  rr AT %QD3 : REAL;
  iv AT %QD4 : DINT;
  cs AT %QW5 : INT;
  carry AT %QX0.0 : BOOL;
END_VAR
VAR
  s8 : SINT;
  u16 : UINT;
  ud : UDINT;
  big : DINT;
  lint_v : LINT;
  f : REAL;
  lr : LREAL;
  mode : MODE;
  pts : ARRAY[1..4] OF PT;
  grid : ARRAY[0..2, 1..3] OF INT;
  acc : Acc;
  n : INT;
  sum : REAL;
  wd : WORD := 16#F0F0;
END_VAR
s8 := INT_TO_SINT(k * 3);
u16 := INT_TO_UINT(k) - 7;
ud := DINT_TO_UDINT(d) * 3 + 4000000000;
big := d * 65536;
lint_v := DINT_TO_LINT(d) * DINT_TO_LINT(d) * 1000000;
f := r * r / 3.0 + r;
lr := REAL_TO_LREAL(r) * 1.1;
rr := f * 0.1 + REAL#1.0E-7;
iv := REAL_TO_DINT(r * 10.0);
w8 := SINT_TO_INT(s8) + UINT_TO_INT(u16 MOD 1000);
q := k / 7;
m := k MOD -5;
wd := NOT wd XOR 16#00FF;
big := Twice(x := big, carry => carry);
CASE k MOD 4 OF
  0: mode := M_IDLE;
  1, 2: mode := M_RUN;
ELSE
  mode := M_STOP;
END_CASE;
CASE mode OF
  M_RUN: cs := 10;
  M_STOP: cs := LIMIT(-3, k, 3);
ELSE
  cs := MAX(k, 2);
END_CASE;
FOR n := 1 TO 4 DO
  pts[n].a := pts[n].a + n * k;
  pts[n].b := pts[n].b + INT_TO_REAL(n) * r;
  pts[n].f := NOT pts[n].f;
END_FOR;
FOR n := 2 TO 0 BY -1 DO
  grid[n, (n MOD 3) + 1] := grid[n, (n MOD 3) + 1] + k;
END_FOR;
sum := SumPts(pts);
acc(step := k);
END_PROGRAM
"""


def _inputs(k: int) -> dict:
    # k, r and d sweep signs and magnitudes so that every store wraps somewhere
    r = (k * 37 % 201 - 100) * 0.731 + (1e6 if k % 17 == 0 else 0.0)
    return {"k": (k * 7919) % 65536 - 32768, "r": r, "d": (k * 104729) % 4294967296 - 2147483648}


def _write_program(tmp_path: Path, text: str, name: str = "p.st") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _scan_both(native, python, values, k) -> None:
    """One scan of both programs on ``values``: the same outputs and the same
    instance after it (``k`` names the scan in a failure)."""
    native.write_inputs(values)
    python.write_inputs(values)
    native.scan()
    python.scan()
    assert repr(native.read_outputs()) == repr(python.read_outputs()), k
    assert same_instance(native, python), (k, first_instance_difference(native, python))


def test_constructs_agree_scan_by_scan(tmp_path):
    native, python = pair([_write_program(tmp_path, CONSTRUCTS)])
    for k in range(400):
        values = _inputs(k)
        _scan_both(native, python, values, k)
    # the program did wrap and round: the values are not trivial
    assert native.read("ud") != 0 and native.read("lint_v") != 0
    assert isinstance(native.read("f"), float) and native.read("f") != 0.0


TIMERS = """
PROGRAM P
VAR
  go AT %IX0.0 : BOOL;
  k AT %IW1 : INT;
  q1 AT %QX0.0 : BOOL;
  q2 AT %QX0.1 : BOOL;
  q3 AT %QX0.2 : BOOL;
  ms AT %QD1 : DINT;
  sec AT %QD2 : DINT;
END_VAR
VAR
  on : TON;
  off : TOF;
  pulse : TP;
  t1, t2, t3 : TIME;
  r : REAL;
  later : BOOL;
END_VAR
on(IN := go, PT := T#7ms);
off(IN := go, PT := T#4ms);
pulse(IN := go, PT := T#3ms + T#1ms);
q1 := on.Q;
q2 := off.Q;
q3 := pulse.Q;
t1 := on.ET * 3 - T#1ms;
t2 := t1 / 7 + DINT_TO_TIME(INT_TO_DINT(k) / 1000) + REAL_TO_TIME(INT_TO_REAL(k) * 0.0007);
t3 := -t2 * 0.5;
later := t2 > t1 OR t3 <= T#-1ms;
r := TIME_TO_REAL(t2) * 1000.0;
ms := REAL_TO_DINT(r) + TIME_TO_DINT(t3);
sec := TIME_TO_DINT(MAX(t1, t2, T#2ms)) + TIME_TO_DINT(LIMIT(T#0ms, t3, T#5s));
IF k = 99 THEN t3 := t1 / INT_TO_REAL(k - 99); END_IF;
END_PROGRAM
"""


def test_time_and_the_timers_agree_scan_by_scan(tmp_path):
    native, python = pair([_write_program(tmp_path, TIMERS)])
    for k in range(300):
        n = (k * 7919) % 20000 - 10000
        values = {"go": (k // 11) % 3 != 0, "k": n if n != 99 else 98}
        _scan_both(native, python, values, k)
    assert isinstance(native.read("t2"), tuple) and native.read("t2") == python.read("t2")
    errors = []
    for b in (native, python):  # TIME / 0: Python's ZeroDivisionError, at the statement's line
        b.write_inputs({"k": 99})
        with pytest.raises(
            ScanFault, match=r"p\.st:\d+: run-time fault: TIME divided by zero"
        ) as e:
            b.scan()
        errors.append(str(e.value))
    assert errors[0] == errors[1] and same_instance(native, python)


FAULTS = """
PROGRAM P
VAR
  i AT %IW0 : INT;
  div AT %IW1 : INT;
  out AT %QW0 : INT;
END_VAR
VAR
  arr : ARRAY[1..5] OF INT;
  n : INT;
END_VAR
n := n + 1;
arr[i] := n;
out := 100 / div;
END_PROGRAM
"""


@pytest.mark.parametrize(
    "values, message",
    [
        ({"i": 6, "div": 1}, r"p\.st:\d+: array index 6 outside \[1\.\.5\]"),
        ({"i": 1, "div": 0}, r"p\.st:\d+: integer division by zero"),
    ],
)
def test_a_run_time_fault_is_raised_as_the_python_program_raises_it(tmp_path, values, message):
    native, python = pair([_write_program(tmp_path, FAULTS)])
    for b in (native, python):
        b.write_inputs({"i": 2, "div": 5})
        b.scan()
        b.write_inputs(values)
    errors = []
    for b in (native, python):
        with pytest.raises(ScanFault, match=message) as caught:
            b.scan()
        errors.append(str(caught.value))
    assert errors[0] == errors[1]
    assert native.scans == python.scans == 1  # the faulted scan did not count
    assert same_instance(native, python)  # stopped at the same statement
    for b in (native, python):  # the cause gone, the program runs on
        b.write_inputs({"i": 3, "div": 4})
        b.scan()
    assert same_instance(native, python) and native.read("out") == 25


ORDER = """
FUNCTION Pick : INT
VAR_INPUT a, b : INT; END_VAR
Pick := a - b;
END_FUNCTION
PROGRAM P
VAR
  i AT %IW0 : INT;
  div AT %IW1 : INT;
  which AT %IW2 : INT;
  out AT %QW0 : INT;
END_VAR
VAR
  arr : ARRAY[1..5] OF INT;
  grid : ARRAY[1..3, 1..3] OF INT;
END_VAR
CASE which OF
  0: out := arr[i] + 100 / div;
  1: arr[i] := 100 / div;
  2: out := Pick(100 / div, arr[i]);
  3: out := grid[i, 10 / div];
END_CASE;
END_PROGRAM
"""


@pytest.mark.parametrize(
    "which, first",
    [(0, "array index"), (1, "division"), (2, "division"), (3, "array index")],
)
def test_of_two_faults_in_one_statement_the_first_python_evaluates_is_raised(
    tmp_path, which, first
):
    """C leaves the order of operands, arguments and the two sides of a store
    open; the native program sequences them as Python evaluates them."""
    native, python = pair([_write_program(tmp_path, ORDER)])
    errors = []
    for b in (native, python):
        b.write_inputs({"i": 9, "div": 0, "which": which})
        with pytest.raises(ScanFault, match=first) as caught:
            b.scan()
        errors.append(str(caught.value))
    assert errors[0] == errors[1]


EDGES = """
TYPE PT : STRUCT a : INT := 5; c : ARRAY[-1..1] OF DINT := [7, 8]; END_STRUCT; END_TYPE
PROGRAM P
VAR
  i AT %IW0 : INT;
  j AT %IW1 : INT;
  which AT %IW2 : INT;
  w AT %IW3 : WORD;
  q AT %QW0 : INT;
  wo AT %QW1 : WORD;
  dwo AT %QD2 : DWORD;
END_VAR
VAR
  ps : ARRAY[-2..0] OF PT;
  qs : ARRAY[1..2] OF PT;
  neg : ARRAY[-3..-1] OF INT := [3(4)];
  dw : DWORD;
END_VAR
dw := WORD_TO_DWORD(w);
wo := w OR -1;
dwo := (dw XOR -1) AND (dw OR 16#1_0000_0000);
CASE which OF
  0: q := neg[-2] + neg[i] + neg[1 - 3];
  1: ps[i] := qs[j];
  2: neg[-1] := DINT_TO_INT(ps[-1].c[-1] + qs[2].c[i]);
END_CASE;
END_PROGRAM
"""


@pytest.mark.parametrize(
    "values",
    [
        {"which": 0, "i": -2, "j": 1, "w": 0x1234},
        {"which": 2, "i": 1, "j": 1, "w": 0xFFFF},
        {"which": 1, "i": 9, "j": 7, "w": 0},  # both sides out of range
        {"which": 2, "i": 5, "j": 1, "w": 1},
    ],
)
def test_negative_indices_literals_beyond_a_bit_string_and_a_structure_copy_agree(tmp_path, values):
    """A negative literal index (the Python program once failed to load it);
    WORD OR -1 (refused by matiec) stored as C's conversion stores it, 65535;
    a structure copy with both sides out of range faults at the target, as
    Python's copy evaluates it (the native program once faulted at the source)."""
    native, python = pair([_write_program(tmp_path, EDGES)])
    results = []
    for b in (native, python):
        b.write_inputs(values)
        try:
            b.scan()
            results.append(repr(b.read_outputs()))
        except ScanFault as exc:
            results.append(str(exc))
    assert results[0] == results[1]
    assert same_instance(native, python), first_instance_difference(native, python)
    if values["which"] == 1:
        assert "array index 9 outside [-2..0]" in results[0]  # the target's
    else:
        out = native.read_outputs()
        assert out["wo"] == 0xFFFF and 0 <= out["dwo"] < 2**32
        if values["which"] == 0:
            assert out["q"] == 12


AGGREGATE_RESULTS = """
TYPE PT : STRUCT a : INT; b : REAL; END_STRUCT; END_TYPE
FUNCTION MakePt : PT
VAR_INPUT x : INT; END_VAR
VAR_OUTPUT big : BOOL; twice : PT; END_VAR
MakePt.a := x;
MakePt.b := INT_TO_REAL(x) * 0.5;
twice.a := x * 2;
big := x > 10;
END_FUNCTION
FUNCTION_BLOCK Gen
VAR_INPUT x : INT; END_VAR
VAR_OUTPUT o : PT; END_VAR
o.a := o.a + x;
END_FUNCTION_BLOCK
PROGRAM P
VAR k AT %IW0 : INT; q AT %QW0 : INT; q2 AT %QW1 : INT; q3 AT %QW2 : INT; f AT %QX0.0 : BOOL; END_VAR
VAR pt, pt2, pt3 : PT; g : Gen; END_VAR
q := pt.a;
q2 := pt2.a;
q3 := pt3.a;
pt := MakePt(x := k, big => f, twice => pt3);
g(x := k, o => pt2);
END_PROGRAM
"""


def test_a_structure_from_a_call_result_or_output_is_stored_in_the_instance(tmp_path):
    """pt := F(..., out => pt3) and fb(o => pt2): the Python program once
    rebound the body's local of the structure, so the instance kept zeros and
    the next scan read them; read before the store, the outputs show it."""
    native, python = pair([_write_program(tmp_path, AGGREGATE_RESULTS)])
    for k in range(1, 6):
        for b in (native, python):
            b.write_inputs({"k": k})
            b.scan()
        assert repr(native.read_outputs()) == repr(python.read_outputs()), k
        assert same_instance(native, python), (k, first_instance_difference(native, python))
    # the previous scan's values: MakePt(4), 2 * 4, and 1 + 2 + 3 + 4
    assert python.read_outputs() == {"q": 4, "q2": 10, "q3": 8, "f": False}


INITS_AND_LOOPS = """
TYPE MODE : (M_A, M_B, M_C); END_TYPE
TYPE PT : STRUCT a : INT := -3; m : MODE := M_C; t : TIME := T#1.5s; END_STRUCT; END_TYPE
FUNCTION_BLOCK Holder
VAR_INPUT go : BOOL; END_VAR
VAR_OUTPUT n : INT := 42; END_VAR
VAR p : PT := (a := 7); arr : ARRAY[0..3] OF PT; t : TON; w : WORD := 16#BEEF; tl : TIME := T#1d2h3m4s5ms; tn : TIME := T#-1.25ms; END_VAR
VAR_TEMP tmp : INT; END_VAR
tmp := tmp + 1;
n := n + tmp;
t(IN := go, PT := p.t);
IF t.Q THEN arr[n MOD 4].a := arr[n MOD 4].a + 1; END_IF;
END_FUNCTION_BLOCK
PROGRAM P
VAR go AT %IX0.0 : BOOL; k AT %IW1 : INT; stp AT %IW2 : INT; q AT %QW0 : INT; q2 AT %QW1 : INT; END_VAR
VAR h : Holder; hs : ARRAY[1..2] OF Holder; i : INT; m : MODE := M_B; wd : WORD; END_VAR
h(go := go);
q := 0;
IF stp <> 0 THEN
  FOR i := k TO k + 10 BY stp DO q := q + i; IF q > 40 THEN EXIT; END_IF; END_FOR;
END_IF;
WHILE i < 20 DO i := i + 3; IF i = 14 THEN EXIT; END_IF; END_WHILE;
REPEAT i := i - 1; UNTIL i < 5 END_REPEAT;
q2 := i;
wd := INT_TO_WORD(k);
CASE wd OF
  16#0..16#F: m := M_A;
  16#FFFF: m := M_C;
END_CASE;
CASE m OF M_A: q2 := q2 + 100; M_C: q2 := q2 + 200; END_CASE;
END_PROGRAM
"""


def test_initial_values_loops_and_a_timer_on_a_member_agree_scan_by_scan(tmp_path):
    """Declared initial values (a structure's defaults, an FB member's
    structure initialiser, enumerations, TIME with days and a negative one),
    VAR_TEMP zero at every call, a FOR whose BY is an input (negative too) left
    by EXIT, WHILE and REPEAT, CASE on a WORD with ranges, and a TON whose PT
    is a structure's member, firing after 1.5 s of scans."""
    native, python = pair([_write_program(tmp_path, INITS_AND_LOOPS)])
    assert same_instance(native, python), first_instance_difference(native, python)
    script = [(False, 0, 1), (True, 3, 2), (True, -1, -1), (True, 5, 0), (True, 15, 3)]
    script += [(True, 1, 1)] * 1600
    for k, (go, n, step) in enumerate(script):
        for b in (native, python):
            b.write_inputs({"go": go, "k": n, "stp": step})
            b.scan()
        assert repr(native.read_outputs()) == repr(python.read_outputs()), k
        if k % 100 == 0:
            assert same_instance(native, python), (k, first_instance_difference(native, python))
    assert same_instance(native, python), first_instance_difference(native, python)
    assert native.read("h.t.Q") is True  # the timer did fire


FAULT_IN_A_BLOCK = """
FUNCTION Fx : INT
VAR_INPUT i : INT; END_VAR
VAR_IN_OUT acc : INT; END_VAR
VAR_OUTPUT o : INT; END_VAR
VAR arr : ARRAY[1..3] OF INT; END_VAR
acc := acc + 1;
o := 7;
arr[i] := 1;
Fx := i;
END_FUNCTION
FUNCTION_BLOCK Fb
VAR_INPUT i : INT; END_VAR
VAR_IN_OUT c : INT; END_VAR
VAR_OUTPUT o : INT; END_VAR
VAR arr : ARRAY[1..3] OF INT; n : INT; END_VAR
n := n + 1;
c := c + 10;
o := n;
arr[i] := n;
n := n + 100;
END_FUNCTION_BLOCK
PROGRAM P
VAR i AT %IW0 : INT; r AT %ID1 : REAL; q AT %QW0 : INT; END_VAR
VAR f : Fb; cnt : INT; acc : INT; oo : INT; res : INT; oo2 : INT; j : INT; tt : TIME; d : DINT; END_VAR
tt := REAL_TO_TIME(r);
d := TIME_TO_DINT(tt);
cnt := cnt + 1;
FOR j := 1 TO 5 DO
  IF j = 3 THEN f(i := i, c := cnt, o => oo); END_IF;
END_FOR;
res := Fx(i := i, acc := acc, o => oo2);
q := res + oo;
END_PROGRAM
"""


def test_a_fault_inside_a_block_called_in_a_loop_leaves_the_same_instance(tmp_path):
    """An index out of range in an FB's body, called from a FOR loop with a
    scalar VAR_IN_OUT and an output binding: the member writes before the
    fault stay, the loop variable stays at 3, the in-out and the output are
    not copied back, on both programs; REAL_TO_TIME of NaN and 1e30 too."""
    native, python = pair([_write_program(tmp_path, FAULT_IN_A_BLOCK)])
    faults = 0
    for i, r in [(1, 1.5), (2, float("nan")), (4, 1e30), (2, -2.75), (0, 0.0), (3, 3.0)]:
        results = []
        for b in (native, python):
            b.write_inputs({"i": i, "r": r})
            try:
                b.scan()
                results.append(repr(b.read_outputs()))
            except ScanFault as exc:
                results.append(str(exc))
        assert results[0] == results[1], i
        assert same_instance(native, python), (i, first_instance_difference(native, python))
        faults += "array index" in results[0]
    assert (
        faults == 2 and native.read("j") == 6 and native.read("f.n") == 4 * 101 + 2
    )  # a faulted call: +1 only


def test_the_emitter_refuses_what_it_does_not_support_and_the_python_program_runs(tmp_path):
    wide = """
PROGRAM P
VAR n AT %IW0 : INT; q AT %QW0 : INT; END_VAR
VAR big : ULINT; END_VAR
big := big + INT_TO_ULINT(n);
q := ULINT_TO_INT(big);
END_PROGRAM
"""
    b = EngineBackend()
    b.load([_write_program(tmp_path, wide)], 0.001)
    assert b.program_kind == "python"
    assert "unsupported type ULINT in the C program" in b.native_reason
    for k in range(1, 4):
        b.write_inputs({"n": 5})
        b.scan()
        assert b.read_outputs()["q"] == 5 * k
    with pytest.raises(PickarmError, match="no native program"):
        EngineBackend("native").load([tmp_path / "p.st"], 0.001)


def test_without_a_c_compiler_the_python_program_runs(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-pickarm")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))  # nothing built before
    b = EngineBackend()
    b.load([_write_program(tmp_path, FAULTS)], 0.001)
    assert b.program_kind == "python"
    assert "no-such-compiler-pickarm" in b.native_reason
    b.write_inputs({"i": 1, "div": 2})
    b.scan()
    assert b.read_outputs()["out"] == 50


def test_the_environment_forces_the_python_program(tmp_path, monkeypatch):
    monkeypatch.setenv("PICKARM_ENGINE_PROGRAM", "python")
    b = EngineBackend()
    b.load([_write_program(tmp_path, FAULTS)], 0.001)
    assert b.program_kind == "python"
    monkeypatch.setenv("PICKARM_ENGINE_PROGRAM", "fast")
    with pytest.raises(PickarmError, match="choose from auto, native, python"):
        EngineBackend()


def test_a_corrupt_cached_library_is_rebuilt(tmp_path, monkeypatch):
    from runner.backends.engine import native_lib  # noqa: PLC0415

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    b = EngineBackend("native")
    b.load([_write_program(tmp_path, FAULTS)], 0.001)
    root = Path(os.environ["XDG_CACHE_HOME"]) / "pickarm" / native_lib.CACHE
    (built,) = root.glob(f"*/{native_lib.LIBRARY_FILE}")
    good = built.read_bytes()
    # a new file in its place (this process maps the old one)
    corrupt = built.with_name("corrupt")
    corrupt.write_bytes(good[: len(good) // 2] + b"\0" * (len(good) - len(good) // 2))
    os.replace(corrupt, built)
    monkeypatch.setattr(native_lib, "_LOADED", {})  # as a new process
    again = EngineBackend("native")
    again.load([tmp_path / "p.st"], 0.001)
    assert built.read_bytes() == good  # rebuilt: the same bytes as the first build
    again.write_inputs({"i": 1, "div": 4})
    again.scan()
    assert again.read_outputs()["out"] == 25


# ---------------------------------------------------------------------------
# The command line: the knob, the report, and both loops on both programs

_TIMINGS = {"wall_s", "real_time_factor", "process_wall_s", "process_real_time_factor"}


def _simulate_json(capsys, tmp_path, *extra) -> dict:
    import json  # noqa: PLC0415

    from runner.cli import main as cli  # noqa: PLC0415

    argv = ["simulate", "--backend", "engine", "--json", "--rows", "2", "--build"]
    status = cli.main([*argv, str(tmp_path / "b"), *extra])
    out, err = capsys.readouterr()
    assert status == 0, err
    return json.loads(out)


@pytest.mark.slow
def test_the_report_says_which_program_ran_and_both_loops_agree(capsys, tmp_path):
    native = _simulate_json(capsys, tmp_path)
    python = _simulate_json(capsys, tmp_path, "--engine-program", "python", "--loop", "python")
    assert (native["program"], native["loop"]) == ("native", "c")
    assert (python["program"], python["loop"]) == ("python", "python")
    same = {k: v for k, v in native.items() if k not in _TIMINGS | {"program", "loop"}}
    assert same == {k: python[k] for k in same}
    assert native["stop_reason"] == "done" and native["scans"] > 10_000
    native_python_loop = _simulate_json(capsys, tmp_path, "--loop", "python")
    assert native_python_loop["program"] == "native"
    assert {k: native_python_loop[k] for k in same} == same


# ---------------------------------------------------------------------------
# Seeded random expressions: every elementary numeric type, conversions
# between them, the standard functions, compared every scan

_INTS = ("SINT", "INT", "DINT", "LINT", "USINT", "UINT", "UDINT")
_BITS = ("BYTE", "WORD", "DWORD")
_REALS = ("REAL", "LREAL")
_TYPES = _INTS + _BITS + _REALS
_SIZE = {"SINT": "B", "USINT": "B", "BYTE": "B", "INT": "W", "UINT": "W", "WORD": "W"}
_SIZE.update({"DINT": "D", "UDINT": "D", "DWORD": "D", "REAL": "D", "LINT": "L", "LREAL": "L"})


def _random_expression(rng, t: str, depth: int) -> str:
    var = f"v{t}{rng.randrange(3)}"
    if depth <= 0 or rng.random() < 0.25:
        if rng.random() < 0.5:
            return var
        if t in _REALS:
            return rng.choice(["1.5", "0.1", "3.0", "1.0E-7", "-2.25", f"{t}#0.3"])
        if t in _BITS:
            return rng.choice(["16#FF", "1", "3", "16#0F"])
        return rng.choice(["1", "3", "7", "100", "-1", "-5", "127"])

    def sub() -> str:
        return _random_expression(rng, t, depth - 1)

    if rng.random() < 0.15:
        s = rng.choice([x for x in _TYPES if x != t])
        return f"{s}_TO_{t}({_random_expression(rng, s, depth - 1)})"
    if t in _BITS:
        if rng.random() < 0.2:
            return f"(NOT {var})"
        return f"({sub()} {rng.choice(['AND', 'OR', 'XOR'])} {sub()})"
    draw = rng.random()
    if t in _REALS:
        if draw < 0.1:
            return f"SQRT({sub()})"
        if draw < 0.2:
            return f"ABS({sub()})"
        if draw < 0.3:
            return f"MAX({var}, {sub()})"
        return f"({sub()} {rng.choice('+-*/')} {sub()})"
    if draw < 0.08:
        return f"LIMIT({var}, {sub()}, {sub()})"
    if draw < 0.13:
        return f"(-{sub()})"
    op = rng.choice(["+", "-", "*", "/", "MOD", "+", "-", "*"])
    if op in ("/", "MOD"):  # no division by zero: the faults are tested above
        return f"({sub()} {op} {rng.choice(['3', '7', '-1', '-5', '2', f'MAX({var}, 1)'])})"
    return f"({sub()} {op} {sub()})"


def _random_program(seed: int) -> str:
    import random  # noqa: PLC0415

    rng = random.Random(seed)
    located = "\n".join(f"  i{t} AT %I{_SIZE[t]}{n} : {t};" for n, t in enumerate(_TYPES))
    local = "\n".join(f"  v{t}{i} : {t};" for t in _TYPES for i in range(3))
    # every scan starts from the inputs (a REAL carried over would soon be inf or NaN)
    body = [f"v{t}{i} := i{t};" for t in _TYPES for i in range(3)]
    for _ in range(40):
        t = rng.choice(_TYPES)
        body.append(f"v{t}{rng.randrange(1, 3)} := {_random_expression(rng, t, 3)};")
        if rng.random() < 0.2:
            c = rng.choice(_INTS + _REALS)
            a, b = _random_expression(rng, c, 2), _random_expression(rng, c, 2)
            body.append(f"IF {a} > {b} THEN vINT2 := vINT2 + 1; END_IF;")
    return (
        f"PROGRAM P\nVAR\n{located}\nEND_VAR\nVAR\n{local}\nEND_VAR\n"
        + "\n".join(body)
        + "\nEND_PROGRAM\n"
    )


@pytest.mark.parametrize("seed", range(1, 7))
def test_random_expressions_agree_scan_by_scan(tmp_path, seed):
    """A breadth check (every type, conversion and standard function in random
    nesting), not a proof of the subtle cases: it catches a wrong operator at
    once, but not a missing float32 rounding of an intermediate nor the 32-bit
    wrap of a promoted product (the per-construct tests above pin those)."""
    import random  # noqa: PLC0415

    from runner.backends.engine.values import ELEMENTARY, value_range  # noqa: PLC0415

    native, python = pair([_write_program(tmp_path, _random_program(seed))])
    rng = random.Random(seed * 7)
    for k in range(40):
        values = {}
        for t in _TYPES:
            if t in _REALS:
                special = [0.0, 1.5, -3.25, 1e6, -1e-3, 65535.5]
                values[f"i{t}"] = rng.choice([*special, *(rng.uniform(-1e3, 1e3),) * 4])
            else:
                lo, hi = value_range(ELEMENTARY[t])
                small = rng.randint(max(lo, -3000), min(hi, 3000))
                values[f"i{t}"] = rng.choice([lo, hi, 0, 1, lo + 1, rng.randint(lo, hi), small])
        for b in (native, python):
            b.write_inputs(values)
            b.scan()
        assert same_instance(native, python), (k, first_instance_difference(native, python))
    assert native.scans == 40  # no scan faulted
