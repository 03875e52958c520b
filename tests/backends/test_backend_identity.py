"""Cross-backend identity: matiec-compiled C and the embedded engine must give
the same outputs, scan by scan, for the same inputs.

To compare scan by scan, the inputs are recorded once from a closed-loop run
(matiec backend + gantry plant + a scripted operator) and then fed unchanged to
a fresh instance of each backend.  Every output of every scan must agree;
REALs bit for bit as float32.  A difference is a bug in one of the backends:
the assertion names the scan, the signal and both values.

Besides the scripted plant scenarios, seeded random inputs drive paths no
plant would take (counters jumping, safety inputs dropping at random).

The engine runs its native program (its ST compiled to C) unless told
otherwise; the fixture programs run on both of its programs.

Needs matiec (the ``matiec`` fixture) and the engine (runner.backends.engine); skips
with the reason otherwise.
"""

from __future__ import annotations

import importlib
import random
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from runner.backends.matiec.backend import MatiecBackend

REPO = Path(__file__).resolve().parents[2]
FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
FIXTURE_SOURCES = [FIXTURES / n for n in ("matiec_types.st", "matiec_fb.st", "matiec_prog.st")]
SCAN_S = 0.001

Inputs = dict[str, Any]
Outputs = dict[str, Any]


@pytest.fixture(scope="module")
def engine_class():
    try:
        module = importlib.import_module("runner.backends.engine")
    except ImportError as exc:
        pytest.skip(f"embedded engine not available: {exc}")
    cls = getattr(module, "EngineBackend", None)
    if cls is None:
        pytest.skip("runner.backends.engine has no EngineBackend yet")
    return cls


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("identity-cache")


# ---------------------------------------------------------------------------
# Recording, replaying, comparing


def bits(value: Any, iec_type: str) -> object:
    """A value in a form where equality means bit identity for its IEC type."""
    if iec_type == "REAL":
        as_float = float(value)
        packed = struct.pack("<f", as_float)
        if struct.unpack("<f", packed)[0] != as_float and as_float == as_float:
            return ("not a float32", as_float)
        return packed.hex()
    if iec_type == "BOOL":
        return bool(value)
    return int(value)


def first_difference(scan: int, a: Outputs, b: Outputs, types: dict[str, str]) -> str | None:
    if set(a) != set(b):
        return f"scan {scan}: different signals {sorted(set(a) ^ set(b))}"
    for name in a:
        if bits(a[name], types[name]) != bits(b[name], types[name]):
            return f"scan {scan}: {name} matiec={a[name]!r} engine={b[name]!r}"
    return None


def replay(backend, inputs: list[Inputs]) -> list[Outputs]:
    outputs = []
    for values in inputs:
        backend.write_inputs(values)
        backend.scan()
        outputs.append(dict(backend.read_outputs()))
    return outputs


def assert_identical(
    reference: list[Outputs], other: list[Outputs], inputs: list[Inputs], types: dict[str, str]
) -> None:
    for scan, (a, b) in enumerate(zip(reference, other)):
        diff = first_difference(scan, a, b, types)
        if diff:
            pytest.fail(f"{diff}\n  inputs of that scan: {inputs[scan]}")
    assert len(reference) == len(other)


def output_types(backend: MatiecBackend) -> dict[str, str]:
    assert backend.iomap is not None  # loaded
    return {s.name: s.iec_type for s in backend.iomap.signals}


def test_comparison_is_bit_exact():
    types = {"F": "REAL", "B": "BOOL", "N": "UDINT"}
    base = {"F": 1.0, "B": True, "N": 7}
    assert first_difference(0, base, dict(base), types) is None
    next_float = struct.unpack(
        "<f", struct.pack("<I", struct.unpack("<I", struct.pack("<f", 1.0))[0] + 1)
    )[0]
    assert "F" in first_difference(3, base, {**base, "F": next_float}, types)
    assert first_difference(0, {**base, "F": 0.0}, {**base, "F": -0.0}, types) is not None
    assert first_difference(0, base, {**base, "F": 1.0 + 1e-12}, types) is not None  # not a float32
    assert "N" in first_difference(0, base, {**base, "N": 8}, types)
    assert "different signals" in first_difference(0, base, {"F": 1.0, "B": True}, types)


# ---------------------------------------------------------------------------
# The small fixture program: random inputs


def random_inputs(seed: int, scans: int) -> list[Inputs]:
    """Seeded input sequence for the fixture program: Go toggles, Rst pulses,
    counts drift, so every branch of its state machine runs."""
    rng = random.Random(seed)
    sequence, go, count = [], False, 0
    for _k in range(scans):
        if rng.random() < 0.03:
            go = not go
        count = max(0, count + rng.randint(-40, 60))
        sequence.append(
            {
                "Go": go,
                "Rst": rng.random() < 0.02,
                "InCount": count,
                "Request": rng.randint(-32768, 32767),
            }
        )
    return sequence


#: The engine's two programs (runner/backends/engine: native = compiled to C, the default)
PROGRAMS = ["native", "python"]


def _engine(engine_class, program: str):
    engine = engine_class(program)
    assert engine.program_choice == program
    return engine


def _loaded_pair(matiec, cache, engine_class, program, sources):
    """matiec and the engine (its ``program``: native or Python) loaded with
    ``sources`` at SCAN_S; the engine runs the program asked for."""
    compiled = MatiecBackend(matiec, cache=cache)
    compiled.load(sources, SCAN_S)
    engine = _engine(engine_class, program)
    engine.load(sources, SCAN_S)
    assert engine.program_kind == program
    return compiled, engine


@pytest.mark.parametrize("program", PROGRAMS)
@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.slow
def test_fixture_program_identical(matiec, engine_class, cache, seed, program):
    inputs = random_inputs(seed, 3000)
    compiled, engine = _loaded_pair(matiec, cache, engine_class, program, FIXTURE_SOURCES)
    assert (
        first_difference(-1, compiled.read_outputs(), engine.read_outputs(), output_types(compiled))
        is None
    )
    reference = replay(compiled, inputs)
    assert len({o["State"] for o in reference}) == 3  # the scenario reaches every state
    assert_identical(reference, replay(engine, inputs), inputs, output_types(compiled))


@pytest.mark.parametrize("program", PROGRAMS)
@pytest.mark.slow
def test_semantics_program_identical(matiec, engine_class, cache, program):
    rng = random.Random(5)
    inputs, go = [], False
    for _ in range(400):
        go = not go if rng.random() < 0.1 else go
        inputs.append(
            {
                "A": rng.randrange(2**32),
                "B": rng.randrange(2**32),
                "I": rng.randint(-32768, 32767),
                "Go": go,
            }
        )
    sources = [FIXTURES / "matiec_semantics.st"]
    compiled, engine = _loaded_pair(matiec, cache, engine_class, program, sources)
    reference = replay(compiled, inputs)
    assert {o["Fe"] for o in reference} == {False, True}
    assert len({o["Tms"] for o in reference}) > 1  # TP's elapsed time moved
    assert_identical(reference, replay(engine, inputs), inputs, output_types(compiled))


@pytest.mark.parametrize("program", PROGRAMS)
@pytest.mark.slow
def test_structures_enumerations_and_var_temp_identical(matiec, engine_class, cache, program):
    """The constructs of plc/'s state machines and interfaces
    (tests/fixtures/matiec_structs.st): the counter creeps, resets and jumps past
    the fault threshold, so every state and both directions run."""
    rng = random.Random(11)
    inputs, go, rev, count = [], False, False, 0
    for _ in range(3000):
        go = not go if rng.random() < 0.04 else go
        rev = not rev if rng.random() < 0.02 else rev
        draw = rng.random()
        count = 0 if draw < 0.02 else 70000 if draw < 0.025 else count + rng.randint(0, 4)
        inputs.append({"Go": go, "Rev": rev, "FbBusy": rng.random() < 0.5, "Count": count})
    sources = [FIXTURES / "matiec_structs.st"]
    compiled, engine = _loaded_pair(matiec, cache, engine_class, program, sources)
    reference = replay(compiled, inputs)
    assert {o["Code"] for o in reference} == {0, 10, 20, 90}  # every state
    # what a call left in its VAR_TEMP is gone at the next, in the FBs and the PROGRAM
    assert {o["TempWas"] for o in reference} == {o["Temp2"] for o in reference} == {0}
    assert {o["ProgTmp"] for o in reference} == {0}
    assert len({o["Remain"] for o in reference}) > 3  # though the calls did set them
    assert_identical(reference, replay(engine, inputs), inputs, output_types(compiled))


UNSIGNED_DIVISION = """
PROGRAM SoftPlc
VAR U AT %IW0 : INT; END_VAR
VAR
    Quo AT %QW0 : UINT;
    Rem AT %QW1 : UINT;
    Quo8 AT %QB4 : USINT;
    Rem8 AT %QB5 : USINT;
    Wide AT %QD2 : UDINT;
    Cube AT %QW6 : INT;
    Sum AT %QW8 : INT;
END_VAR
VAR X : USINT; END_VAR
X := INT_TO_USINT(U);
Quo := (INT_TO_UINT(U) - 5) / 3;
Rem := (INT_TO_UINT(U) - 5) MOD 3;
Quo8 := (X - 7) / 2;
Rem8 := (X - 9) MOD 4;
Wide := (INT_TO_UDINT(U) - 5) / 3;
Cube := (U * U * U) / 1000;
Sum := (U * U + U * U) / 4;
END_PROGRAM
"""


@pytest.mark.parametrize("program", PROGRAMS)
def test_integers_promoted_to_c_int_identical(matiec, engine_class, cache, program, tmp_path):
    """An operand narrower than C's int is promoted to it: USINT 4 - 7 is -3
    and its division by a literal truncates toward zero (-1, stored 255; the
    Python program once floor-divided it, -2, stored 254), and INT 2000 ** 3
    wraps at 32 bits before it is divided (both programs once computed it in
    64 bits).  C leaves a signed overflow undefined: the engine wraps it (as
    -fwrapv would); matiec's C, built with -O3, gives the same here, though
    not for every expression (UINT 65535 * 65535 / 2 is optimised as unsigned),
    so only such cases are compared."""
    source = tmp_path / "udiv.st"
    source.write_text(UNSIGNED_DIVISION, encoding="utf-8")
    values = (0, 1, 3, 4, 5, 6, 7, 8, 9, 10, 300, 2000, -2000, -1, 32767, -32768, 20000)
    inputs = [{"U": u} for u in values]
    compiled, engine = _loaded_pair(matiec, cache, engine_class, program, [source])
    reference = replay(compiled, inputs)
    assert reference[3]["Quo8"] == 255 and reference[2]["Rem"] == 65534  # C's truncation
    assert reference[11]["Cube"] == -110  # (8e9 wrapped at 32 bits) / 1000, wrapped to INT
    assert_identical(reference, replay(engine, inputs), inputs, output_types(compiled))


STRUCTURE_RESULT = """
TYPE POINT : STRUCT a : INT := -3; b : INT := 9; END_STRUCT; END_TYPE
TYPE PAIR : STRUCT p : POINT; n : DINT := 70000; END_STRUCT; END_TYPE
FUNCTION MakePair : PAIR
VAR_INPUT x : INT; END_VAR
VAR local : POINT; END_VAR
MakePair.p.a := MakePair.p.a + x;
MakePair.n := MakePair.n + INT_TO_DINT(local.b);
END_FUNCTION
PROGRAM SoftPlc
VAR K AT %IW0 : INT; QA AT %QW0 : INT; QB AT %QW1 : INT; QN AT %QD1 : DINT; END_VAR
VAR res : PAIR; END_VAR
res := MakePair(K);
QA := res.p.a;
QB := res.p.b;
QN := res.n;
END_PROGRAM
"""


@pytest.mark.parametrize("program", PROGRAMS)
def test_a_function_result_of_a_structure_starts_at_its_initial_values_identical(
    matiec, engine_class, cache, program, tmp_path
):
    """The result variable of a FUNCTION returning a structure starts at the
    structure's declared initial values at every call (the native program once
    started it at zero)."""
    source = tmp_path / "result.st"
    source.write_text(STRUCTURE_RESULT, encoding="utf-8")
    inputs = [{"K": k} for k in (1, 5, -7, 32767)]
    compiled, engine = _loaded_pair(matiec, cache, engine_class, program, [source])
    reference = replay(compiled, inputs)
    assert reference[0] == {"QA": -2, "QB": 9, "QN": 70009}
    assert_identical(reference, replay(engine, inputs), inputs, output_types(compiled))


# ---------------------------------------------------------------------------
# The real program on the gantry: scripted scenarios


@dataclass
class Scenario:
    """An operator script and plant faults; ``presses`` maps a scan number to
    the operator inputs that change at that scan."""

    name: str
    rows: int
    presses: dict[int, Inputs]
    faults: tuple = ()
    max_scans: int = 20000
    stop_after_done: int = 20
    expect: Callable[[list[Outputs]], None] | None = field(default=None, repr=False)


def _faulted_reset_restarted(outputs: list[Outputs]) -> None:
    """A fault latched, the Reset cleared it, and Start ran the sequence again."""
    first = next((k for k, o in enumerate(outputs) if o["Fault"]), None)
    assert first is not None, "the scenario never raised a fault"
    cleared = next((k for k in range(first, len(outputs)) if not outputs[k]["Fault"]), None)
    assert cleared is not None, "Reset did not clear the fault"
    assert any(o["SeqBusy"] and o["MoveId"] for o in outputs[cleared:]), "no run after the Reset"


def _recovered_home(outputs: list[Outputs]) -> None:
    """After the Reset, Start drove the arm home (MoveId 7) and then went on
    with the interrupted row from its descent (MoveId 6), in the same row."""
    _faulted_reset_restarted(outputs)
    ids = [o["MoveId"] for o in outputs]
    assert 7 in ids, "no recovery move"
    first = ids.index(7)
    assert 6 in ids[first:], "the row did not go on after the recovery"
    assert {o["RowNo"] for o in outputs[first:] if o["MoveId"]} == {1}


def _following_error(code: int):
    """The encoder's following-error supervision latched ``code``, the Reset
    cleared it and Start recovered home and went on."""

    def check(outputs: list[Outputs]) -> None:
        codes = {o["ErrorID"] for o in outputs if o["Fault"]}
        assert codes == {code}, f"expected only 16#{code:04X}, got {sorted(codes)}"
        _recovered_home(outputs)

    return check


def _faulted(outputs: list[Outputs]) -> None:
    assert any(o["Fault"] for o in outputs), "the scenario never raised a fault"


def _stopped(outputs: list[Outputs]) -> None:
    assert not outputs[-1]["SeqBusy"] and not any(o["Fault"] for o in outputs), (
        "Stop did not halt cleanly"
    )


def _done_clean(outputs: list[Outputs]) -> None:
    assert any(o["SeqDone"] for o in outputs) and not any(o["Fault"] for o in outputs)
    assert {o["MoveId"] for o in outputs} == set(range(7))  # every move, both drop positions


def _done_clean_ramped(outputs: list[Outputs]) -> None:
    assert any(o["SeqDone"] for o in outputs) and not any(o["Fault"] for o in outputs)
    assert {o["MoveId"] for o in outputs} == {0, 1, 2, 3, 6}  # one row: drop position 1
    # a ramp rewrites the frequency every scan, so far more distinct values
    # than sections: the ramp code path really ran on both backends
    assert len({o["XFreq"] for o in outputs}) > 200


def _blended_done_clean(outputs: list[Outputs]) -> None:
    """Both drop positions out and back, the first descent and the last lift,
    and the tray advanced beside each out move."""
    assert any(o["SeqDone"] for o in outputs) and not any(o["Fault"] for o in outputs)
    assert {o["MoveId"] for o in outputs} == set(range(7))
    moving = [o["MoveId"] in (2, 4) for o in outputs]
    assert any(o["TrayAdvance"] and m for o, m in zip(outputs, moving)), (
        "the tray never advanced beside an out move"
    )


def _blended_recovered(outputs: list[Outputs]) -> None:
    """After the Reset, the recovery (MoveId 7) and the run went on to its end."""
    _faulted_reset_restarted(outputs)
    ids = [o["MoveId"] for o in outputs]
    assert 7 in ids and any(o["SeqDone"] for o in outputs[ids.index(7) :])


def blended_scenarios() -> list[Scenario]:
    """The blended sequence (Params.Blended): rows, faults over the advancing
    tray and in the back move, a late tray."""
    from runner.plant.faults import EStop  # noqa: PLC0415

    start = {2: {"Start": True}, 4: {"Start": False}}

    def restart(at: int) -> dict[int, Inputs]:
        return {
            at: {"Reset": True},
            at + 2: {"Reset": False},
            at + 4: {"Start": True},
            at + 6: {"Start": False},
        }

    return [
        Scenario(
            "blended, fault-free, one row to each drop", 2, dict(start), expect=_blended_done_clean
        ),
        Scenario(
            "blended, E-stop over the advancing tray, delivered at the drop",
            1,
            {**start, **restart(3000)},
            faults=(EStop(2.6, release_s=2.8),),
            max_scans=20000,
            expect=_blended_recovered,
        ),
        Scenario(
            "blended, E-stop in the back move, home",
            2,
            {**start, **restart(5300)},
            faults=(EStop(5.0, release_s=5.2),),
            max_scans=25000,
            expect=_blended_recovered,
        ),
        Scenario(
            "blended, Stop over the advancing tray",
            1,
            {**start, 2500: {"Stop": True}, 2502: {"Stop": False}},
            max_scans=6000,
            expect=_stopped,
        ),
    ]


def scenarios() -> list[Scenario]:
    from runner.plant.faults import DriveBlocked, EStop, LimitTrip, LostPulses  # noqa: PLC0415 (import late: skip cleanly)

    start = {2: {"Start": True}, 4: {"Start": False}}

    def restart(at: int) -> dict[int, Inputs]:
        return {
            at: {"Reset": True},
            at + 2: {"Reset": False},
            at + 4: {"Start": True},
            at + 6: {"Start": False},
        }

    return [
        Scenario("fault-free, one row to each drop", 2, dict(start), expect=_done_clean),
        Scenario("fault-free, ramped sections, one row", 1, dict(start), expect=_done_clean_ramped),
        Scenario(
            "E-stop mid-move, Reset, run again",
            1,
            {**start, **restart(2600)},
            faults=(EStop(1.2, release_s=2.0),),
            max_scans=4000,
            expect=_faulted_reset_restarted,
        ),
        Scenario(
            "E-stop mid-arc, Reset, Start recovers home",
            1,
            {**start, **restart(3200)},
            faults=(EStop(2.8, release_s=3.0),),
            max_scans=9500,
            expect=_recovered_home,
        ),
        Scenario(
            "limit trip, Reset, run again",
            1,
            {**start, **restart(3200)},
            faults=(LimitTrip("x", 2.5, release_s=3.0),),
            max_scans=6000,
            expect=_faulted_reset_restarted,
        ),
        Scenario(
            "X drive blocked in arc1: section supervision",
            1,
            dict(start),
            faults=(DriveBlocked("x", 2.5),),
            max_scans=4000,
            expect=_faulted,
        ),
        Scenario(
            "Stop during arc1",
            2,
            {**start, 2500: {"Stop": True}, 2502: {"Stop": False}},
            max_scans=4000,
            expect=_stopped,
        ),
        Scenario(
            "X loses pulses in arc1: following error, Reset, Start recovers home",
            1,
            {**start, **restart(3200)},
            faults=(LostPulses("x", 7, 2.5),),
            max_scans=9500,
            expect=_following_error(0x0106),
        ),
        Scenario(
            "Y loses pulses in the descent: following error, Reset, Start recovers home",
            1,
            {**start, **restart(2400)},
            faults=(LostPulses("y", 5, 1.0),),
            max_scans=9000,
            expect=_following_error(0x0206),
        ),
    ]


@pytest.fixture(scope="module")
def programs(tmp_path_factory):
    """The real sources with tables generated from the default configuration:
    the exact method's by section shape ("constant" staircase, "ramp", and with
    encoders), and the blended method's."""
    if not (REPO / "plc" / "softplc" / "softplc.st").is_file():
        pytest.skip("plc/softplc/softplc.st (the soft-PLC program) does not exist yet")
    from conftest import tables_for  # noqa: PLC0415

    from codegen.config import config_with, load_config  # noqa: PLC0415
    from codegen.st.format import TABLES_FILE  # noqa: PLC0415
    from runner.backends.base import program_sources  # noqa: PLC0415

    built = {}
    encoders = {"load.x.encoder_counts_per_rev": 4000, "load.y.encoder_counts_per_rev": 1000}
    for shape in ("constant", "ramp", "blended", "encoder"):
        config = (
            config_with(load_config(None), method="blended")
            if shape == "blended"
            else config_with(load_config(None), encoders, method="exact")
            if shape == "encoder"
            else config_with(load_config(None), method="exact", shape=shape)
        )
        generated = tmp_path_factory.mktemp(f"generated-{shape}")
        (generated / TABLES_FILE).write_text(tables_for(config), encoding="utf-8")
        built[shape] = (config, program_sources(REPO / "plc", generated))
    return built


def record(plc: MatiecBackend, config, scenario: Scenario) -> tuple[list[Inputs], list[Outputs]]:
    """Closed loop: operator + plant inputs in, one scan, outputs to the plant."""
    from runner.plant.gantry import Gantry  # noqa: PLC0415
    from runner.plant.records import GantryParams  # noqa: PLC0415

    plant = Gantry(GantryParams.from_config(config), faults=scenario.faults, log_pulses=False)
    operator: Inputs = {"Start": False, "Stop": False, "Reset": False, "RowsRequest": scenario.rows}
    inputs_seen, outputs_seen = [], []
    plant_inputs = plant.initial_inputs()
    dt = config.plc.scan_time_s
    last_press = max(scenario.presses)
    stop_at = scenario.max_scans
    for k in range(scenario.max_scans):
        operator.update(scenario.presses.get(k, {}))
        values = {**plant_inputs, **operator}
        plc.write_inputs(values)
        plc.scan()
        out = plc.read_outputs()
        inputs_seen.append(values)
        outputs_seen.append(out)
        if out["SeqDone"] and k > last_press and stop_at == scenario.max_scans:
            stop_at = (
                k + scenario.stop_after_done
            )  # SeqDone shows for one scan: run a little past it
        if k >= stop_at:
            break
        plant_inputs = plant.apply(out, k * dt, dt)
    return inputs_seen, outputs_seen


@pytest.mark.parametrize(
    "index, shape",
    [
        (0, "constant"),
        (1, "ramp"),
        (2, "constant"),
        (3, "ramp"),
        (4, "constant"),
        (5, "ramp"),
        (6, "constant"),
        (0, "encoder"),
        (7, "encoder"),
        (8, "encoder"),
    ],
    ids=[
        "fault-free",
        "fault-free-ramp",
        "estop-reset",
        "estop-mid-arc-recover-ramp",
        "limit-reset",
        "drive-blocked-ramp",
        "stop",
        "fault-free-encoders",
        "lost-pulses-x-following",
        "lost-pulses-y-following",
    ],
)
@pytest.mark.slow
def test_real_program_identical(matiec, engine_class, cache, programs, index, shape):
    config, sources = programs[shape]
    scenario = scenarios()[index]
    recorder = MatiecBackend(matiec, cache=cache)
    recorder.load(sources, config.plc.scan_time_s)
    inputs, reference = record(recorder, config, scenario)
    if scenario.expect:
        scenario.expect(reference)
    again = MatiecBackend(matiec, cache=cache)
    again.load(sources, config.plc.scan_time_s)
    engine = engine_class()
    engine.load(sources, config.plc.scan_time_s)
    types = output_types(recorder)
    before = first_difference(-1, again.read_outputs(), engine.read_outputs(), types)
    assert before is None, f"initial values differ: {before}"
    assert_identical(reference, replay(again, inputs), inputs, types)  # matiec is deterministic
    assert_identical(reference, replay(engine, inputs), inputs, types)


@pytest.mark.parametrize(
    "index", range(4), ids=["fault-free", "estop-over-tray", "estop-back", "stop"]
)
@pytest.mark.slow
def test_real_program_identical_blended(matiec, engine_class, cache, programs, index):
    config, sources = programs["blended"]
    scenario = blended_scenarios()[index]
    recorder = MatiecBackend(matiec, cache=cache)
    recorder.load(sources, config.plc.scan_time_s)
    inputs, reference = record(recorder, config, scenario)
    scenario.expect(reference)
    engine = engine_class()
    engine.load(sources, config.plc.scan_time_s)
    assert_identical(reference, replay(engine, inputs), inputs, output_types(recorder))


@pytest.mark.slow
def test_real_program_identical_blended_with_a_late_tray(matiec, engine_class, cache, programs):
    """The tray 3 s long: the arm waits at the drop for TrayDone."""
    from codegen.config import config_with  # noqa: PLC0415

    config, sources = programs["blended"]
    late = config_with(config, {"simulation.tray_advance_time_s": 3.0})
    scenario = Scenario(
        "blended, late tray",
        2,
        {2: {"Start": True}, 4: {"Start": False}},
        max_scans=25000,
        expect=_blended_done_clean,
    )
    recorder = MatiecBackend(matiec, cache=cache)
    recorder.load(sources, config.plc.scan_time_s)
    inputs, reference = record(recorder, late, scenario)
    scenario.expect(reference)
    engine = engine_class()
    engine.load(sources, config.plc.scan_time_s)
    assert_identical(reference, replay(engine, inputs), inputs, output_types(recorder))


# ---------------------------------------------------------------------------
# The real program under random inputs: paths no plant would take


def fuzz_inputs(seed: int, scans: int, encoders: bool = False) -> list[Inputs]:
    """Seeded, physically implausible inputs: buttons and feedback toggling at
    random, safety inputs dropping, counters jumping (0, 2**32 - 1, anywhere)
    or creeping, odd RowsRequest values.  They drive the fault and edge paths.
    With ``encoders`` the encoder counts drift, jump and reach DINT's ends,
    where the following error's LINT arithmetic must hold on both backends."""
    rng = random.Random(seed)
    state: Inputs = {
        "Start": False,
        "Stop": False,
        "Reset": False,
        "EStopOk": True,
        "XLimitOk": True,
        "YLimitOk": True,
        "TrayDone": False,
        "XRunning": False,
        "YRunning": False,
        "XCount": 0,
        "YCount": 0,
        "RowsRequest": 1,
    }
    if encoders:
        state.update(XEncoder=0, YEncoder=0)
    sequence = []
    for _ in range(scans):
        for name in ("Start", "Stop", "Reset", "TrayDone", "XRunning", "YRunning"):
            if rng.random() < 0.05:
                state[name] = not state[name]
        for name in ("EStopOk", "XLimitOk", "YLimitOk"):
            if rng.random() < 0.005:
                state[name] = not state[name]
        for name in ("XCount", "YCount"):
            draw = rng.random()
            if draw < 0.01:
                state[name] = rng.choice([0, 2**32 - 1, rng.randrange(2**32)])
            elif draw < 0.6:
                state[name] = (state[name] + rng.randint(0, 40)) % 2**32
        if rng.random() < 0.01:
            state["RowsRequest"] = rng.randint(-5, 20)
        for name in ("XEncoder", "YEncoder") if encoders else ():
            draw = rng.random()
            if draw < 0.01:
                state[name] = rng.choice([0, -(2**31), 2**31 - 1, rng.randrange(-(2**31), 2**31)])
            elif draw < 0.6:
                state[name] = max(-(2**31), min(2**31 - 1, state[name] + rng.randint(-30, 30)))
        sequence.append(dict(state))
    return sequence


@pytest.mark.parametrize(
    "shape, seed", [("constant", 1), ("ramp", 3), ("blended", 4), ("encoder", 5)]
)
@pytest.mark.slow
def test_real_program_identical_under_random_inputs(
    matiec, engine_class, cache, programs, shape, seed
):
    config, sources = programs[shape]
    inputs = fuzz_inputs(seed, 3000, encoders=shape == "encoder")
    compiled = MatiecBackend(matiec, cache=cache)
    compiled.load(sources, config.plc.scan_time_s)
    engine = engine_class()
    engine.load(sources, config.plc.scan_time_s)
    reference = replay(compiled, inputs)
    assert len({o["ErrorID"] for o in reference}) >= 3  # several fault paths ran
    assert_identical(reference, replay(engine, inputs), inputs, output_types(compiled))


# ---------------------------------------------------------------------------
# The host link (plc/pa_host.st) under random CAN inputs


def fuzz_can_inputs(seed: int, scans: int) -> list[Inputs]:
    """:func:`fuzz_inputs` with the CAN inputs moving too: command frames
    arriving (their counter stepping, repeating, jumping back), their bits
    toggling, the bus state changing, CiA 402 statuswords and heartbeats of
    drives, so every branch of PA_HostLink runs on both backends."""
    rng = random.Random(seed)
    plain = fuzz_inputs(seed + 100, scans)
    state: Inputs = {
        "HostStart": False,
        "HostStop": False,
        "HostReset": False,
        "HostRemoteStop": False,
        "Drives402": False,
        "XDriveLost": False,
        "YDriveLost": False,
        "HostRows": 1,
        "HostCounter": 0,
        "HostFrames": 0,
        "CanBusState": 0,
        "CanRxRejected": 0,
        "CanRxUnknown": 0,
        "XDriveStatus": 0x0627,
        "YDriveStatus": 0x0627,
        "XDriveActual": 0,
        "YDriveActual": 0,
        "XDriveFollowing": 0,
        "YDriveFollowing": 0,
    }
    sequence = []
    for k in range(scans):
        silent = 1000 <= k % 1500 < 1400  # the host goes quiet past its timeout
        if not silent and rng.random() < 0.08:  # a command frame arrives
            state["HostFrames"] = (state["HostFrames"] + 1) % 65536
            state["HostCounter"] = (state["HostCounter"] + rng.choice([1, 1, 1, 0, 2, 15, 9])) % 16
            for name in ("HostStart", "HostStop", "HostReset"):
                state[name] = rng.random() < 0.2
            state["HostRemoteStop"] = rng.random() < 0.05
            state["HostRows"] = rng.randint(-2, 20)
        state["CanBusState"] = (
            (1 + (k // 1500) % 2) if 200 <= k % 1500 < 300 else 0
        )  # passive, bus-off
        if rng.random() < 0.01:
            state["Drives402"] = not state["Drives402"]
        for axis in ("X", "Y"):
            if rng.random() < 0.005:
                state[f"{axis}DriveLost"] = not state[f"{axis}DriveLost"]
            if rng.random() < 0.01:
                state[f"{axis}DriveStatus"] = rng.choice([0x0627, 0x0608, 0x0640, 0x0621, 0xFFFF])
            state[f"{axis}DriveActual"] = (
                rng.randint(-(2**31), 2**31 - 1) if rng.random() < 0.01 else k
            )
            state[f"{axis}DriveFollowing"] = rng.randint(-50, 50)
        sequence.append({**plain[k], **state})
    return sequence


@pytest.mark.parametrize("seed", [7, 8])
@pytest.mark.slow
def test_real_program_identical_under_random_can_inputs(
    matiec, engine_class, cache, programs, seed
):
    config, sources = programs["constant"]
    inputs = fuzz_can_inputs(seed, 4000)
    compiled = MatiecBackend(matiec, cache=cache)
    compiled.load(sources, config.plc.scan_time_s)
    engine = engine_class()
    engine.load(sources, config.plc.scan_time_s)
    reference = replay(compiled, inputs)
    causes = {o["LinkCause"] for o in reference}
    assert {0x1010, 0x1011, 0x1012} <= causes and len(causes) >= 5  # the link's fault paths ran
    assert (
        len({o["LinkCmdLost"] for o in reference}) > 3
        and len({o["StatusRowsDone"] for o in reference}) >= 1
    )
    assert_identical(reference, replay(engine, inputs), inputs, output_types(compiled))
