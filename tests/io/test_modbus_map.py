"""The register map: its generated files are current, it names only the soft
PLC's variables on their right side, its codec round-trips, and the OpenPLC
resource carries the soft PLC's statements unchanged and compiles."""

from __future__ import annotations

import random
import subprocess

import pytest

from runner.backends.iomap import read_iomap
from runner.io import modbus_map as mm
from runner.signals import PLANT_INPUTS, PLANT_OUTPUTS, names


def test_generated_files_are_current(repo):
    for path, text in mm.generated_files(repo).items():
        assert path.read_text(encoding="utf-8") == text, (
            f"{path} is stale: python -m runner.io.modbus_map"
        )


def test_every_st_variable_is_softplc_s_on_its_side(repo):
    iomap = read_iomap(repo / "plc" / "softplc" / "softplc.st")
    for block in mm.BLOCKS:
        want_output = block.table == "holding"
        for f in block.fields:
            carried = [b for b, _ in f.bits] + ([f.st] if f.st else [])
            for name in carried:
                assert name in iomap, f"{block.name}.{f.name}: {name} not in softplc.st"
                assert iomap[name].is_output == want_output, name


def test_the_plant_signals_all_travel():
    carried = set()
    for block in mm.BLOCKS:
        for f in block.fields:
            carried |= {b for b, _ in f.bits} | ({f.st} if f.st else set())
    assert set(names(PLANT_INPUTS)) <= carried
    assert set(names(PLANT_OUTPUTS)) <= carried


def test_codec_round_trips_and_frequencies_are_exact_for_tables():
    rng = random.Random(3)
    for _ in range(200):
        values = {
            "Exchange": rng.randrange(1 << 16),
            "XEnable": rng.random() < 0.5,
            "YNextValid": rng.random() < 0.5,
            "XPreset": rng.randrange(1 << 32),
            "StatusXPos": rng.randrange(-(1 << 31), 1 << 31),
            "MoveId": rng.randrange(8),
            # a table frequency: 3 decimals, held as the nearest REAL
            "XFreq": mm.f32(rng.randrange(0, 16_384_000) / 1000),
            # any REAL the ramp tracking computes, down to 2**-12 Hz
            "YNextFreq": mm.f32(2.0 ** rng.uniform(-12, 20)),
            # a section as planned
            "XFromHz": mm.f32(rng.randrange(0, 16_384_000) / 1000),
            "YNextToHz": mm.f32(2.0 ** rng.uniform(-12, 19.9)),
            "XSectionUs": rng.randrange(1 << 32),
            "YSectionPulses": rng.randrange(1 << 32),
        }
        regs = mm.encode(mm.COMMAND, values)
        assert len(regs) == mm.COMMAND.size and all(0 <= r <= 0xFFFF for r in regs)
        assert mm.check(mm.COMMAND, regs) is None
        back = mm.decode(mm.COMMAND, regs)
        for k, v in values.items():
            assert back[k] == v, k


@pytest.mark.parametrize("block", mm.BLOCKS, ids=lambda b: b.name)
def test_the_compiled_codec_is_its_reference(block):
    rng = random.Random(5)
    for _ in range(300):
        values = {}
        for f in block.fields:
            for bit, _ in f.bits:
                values[bit] = rng.random() < 0.5
            if f.kind == "mhz":
                values[f.name] = rng.choice(
                    [0.0, -1.0, mm.f32(2.0 ** rng.uniform(-14, 23)), 5e6, float("inf")]
                )
            elif f.kind != "bits":
                values[f.name] = rng.randrange(-(1 << 33), 1 << 33)
        if rng.random() < 0.3:  # a name not given is 0
            values.pop(rng.choice(list(values)))
        regs = mm.encode(block, values)
        assert regs == mm.encode_reference(block, values)
        # any registers, a valid record or not: the same values, the same verdict
        raw = [rng.randrange(1 << 16) for _ in range(block.size)]
        for r in (regs, raw):
            assert mm.check(block, r) == mm.check_reference(block, r)
            got, want = mm.decode(block, r), mm.decode_reference(block, r)
            assert list(got.items()) == list(want.items())
    assert mm.check(block, [0] * (block.size + 1)) == mm.check_reference(
        block, [0] * (block.size + 1)
    )
    with pytest.raises(ValueError):
        mm.decode(block, [0] * (block.size - 1))


def test_check_refuses_out_of_range_and_reserved_bits():
    regs = mm.encode(mm.COMMAND, {"MoveId": 3})
    assert mm.check(mm.COMMAND, regs) is None
    at = mm.COMMAND.offsets()
    bad = list(regs)
    bad[at["MoveId"]] = 8
    assert "MoveId" in mm.check(mm.COMMAND, bad)
    bad = list(regs)
    bad[at["Command"]] = 0x8000
    assert "reserved" in mm.check(mm.COMMAND, bad)
    bad = list(regs)
    lo = mm.MAX_MHZ + 1
    bad[at["XFreq"]], bad[at["XFreq"] + 1] = lo & 0xFFFF, lo >> 16
    assert "XFreq" in mm.check(mm.COMMAND, bad)
    assert mm.check(mm.COMMAND, regs[:-1]) is not None


def test_openplc_resource_keeps_softplc_statements(repo):
    softplc = (repo / "plc" / "softplc" / "softplc.st").read_text(encoding="utf-8")
    body = softplc[softplc.rindex("END_VAR") + len("END_VAR") : softplc.index("END_PROGRAM")]
    resource = (repo / "plc" / "openplc" / "openplc.st").read_text(encoding="utf-8")
    assert body.strip("\n") in resource
    assert "%IW100 " in resource and "%QW100 " in resource
    assert " AT %I" not in resource.replace("AT %IW", "")  # words only
    assert " AT %Q" not in resource.replace("AT %QW", "")


def test_openplc_resource_compiles_with_matiec(matiec, repo, tmp_path):
    plc = repo / "plc"
    sources = [plc / "pa_types.st", *sorted(p for p in plc.glob("*.st") if p.name != "pa_types.st")]
    sources += [plc / "generated" / "pa_tables.st", plc / "openplc" / "openplc.st"]
    program = tmp_path / "program.st"
    program.write_text("".join(p.read_text(encoding="utf-8") for p in sources), encoding="utf-8")
    cmd = [str(matiec.iec2c), "-I", str(matiec.lib), str(program)]
    done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    located = (tmp_path / "LOCATED_VARIABLES.h").read_text()
    assert "__IW100," in located and f"__QW{mm.OPENPLC_QW + mm.COMMAND.size - 1}," in located


@pytest.mark.parametrize("block", mm.BLOCKS, ids=lambda b: b.name)
def test_blocks_fit_one_transaction(block):
    # FC 16 writes at most 123 registers, FC 4 reads at most 125
    assert block.size <= (123 if block.table == "holding" else 125)
