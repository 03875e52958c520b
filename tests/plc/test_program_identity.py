"""The PLC program's behaviour is pinned scan by scan: the per-scan trace of a
full tray, a blended full tray, an E-stop with its recovery and a following
error (encoders, lost pulses, Reset and a second fault) must be byte-identical
to what the program produced before its function blocks were split (issue 20
item 4: PA_AxisPto into PA_SectionChain, PA_AxisFollow and PA_PtoRegs;
PA_PickSequence into PA_StepMove and its step functions).

Provenance of the pinned hashes: commit 69fb75c (the last one with the
unsplit PA_AxisPto and PA_PickSequence) ran
``pickarm simulate --method exact --sections 10 --shape constant
--motor-check off --plc <that commit's plc/> --trace FILE`` with the options
of each case below, on matiec (Python loop) and on the embedded engine; both
backends wrote the same bytes, and the sha256 of the trace is pinned here.
The tables are pinned too (the generated pa_tables.st of each case without
its first line, which carries the configuration's hash and so changes with any
new configuration key, whatever the tables hold), so that a failure says
whether the program or its input changed: a deliberate change
of the planner or the plant re-pins with the same command; a change of the
PLC program's behaviour must not happen without saying so.

The kinematic plant only: the dynamic plant's result depends on the motor
figures, which are not the program's."""

from __future__ import annotations

import hashlib
import random
from pathlib import Path
from typing import Any

import pytest

from codegen.config import config_with, load_config
from runner.plant.faults import parse_fault
from runner.signals import RAMP_OUTPUTS, names
from runner.sim.run import SimOptions, simulate

PINNED = {"method": "exact", "sections": 10, "shape": "constant", "motor_check": "off"}
ENCODERS = {"load.x.encoder_counts_per_rev": 4000, "load.y.encoder_counts_per_rev": 4000}

#: case: (config overrides, planning overrides, options, tables sha256, trace sha256)
CASES: dict[str, tuple[dict[str, Any], dict[str, Any], dict[str, Any], str, str]] = {
    "full-tray": (
        {},
        {},
        {"rows": 16},
        "9d215835640695dbe2a94629edda65f1261894341ddd0d1f9a96e3e3a5b997ce",
        "b07f1d1ac6f4d96c44d982073060b20f91170d1ec1bacd40fe5e0cd8bf0efaf6",
    ),
    "blended-full-tray": (
        {},
        {"method": "blended"},
        {"rows": 16},
        "9b07bbba265c2854c10fd6d3cfc334dfaea5c08f6149d79ff51efb7224d33dd3",
        "fbc50fe3e83ed248a5fa4fd7d50c9d5d630a94c5d69c3484fb24883613c3fe62",
    ),
    "estop-reset": (
        {},
        {},
        {"rows": 2, "faults": ("estop@3.0-3.1",), "reset_after_fault_s": 0.2},
        "9d215835640695dbe2a94629edda65f1261894341ddd0d1f9a96e3e3a5b997ce",
        "9e449c28ccd073ed74b479ad39d2050fe67005de31554893977398a9868581ac",
    ),
    "following-error": (
        ENCODERS,
        {},
        {"rows": 2, "faults": ("lost_pulses:x:200@3.0",), "reset_after_fault_s": 0.3},
        "2724565d7df974367f4ddf94445c7c93f1bee2379f19849d73c99fb2a7b07c08",
        "21e006f1d4f3e07f5f48646b760eafb360bf80159e1c1ed09238211ae0bbe130",
    ),
}
#: the engine is run on the cases that are quick on it
ENGINE_CASES = ("full-tray", "estop-reset", "following-error")


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def pinned_trace_sha256(path: Path) -> str:
    """The sha256 of the trace's pinned signals: every column but the sections'
    ramp outputs (runner.signals.RAMP_OUTPUTS), added after the pin for the
    network plant's pulse module, which the in-process plant does not read."""
    rows = Path(path).read_bytes().split(b"\n")
    head = rows[0].split(b",")
    ramp = {n.encode() for n in names(RAMP_OUTPUTS)}
    keep = [k for k, name in enumerate(head) if name not in ramp]
    assert len(keep) == len(head) - len(ramp), "the trace lacks a ramp column"
    out = [
        b",".join(cells[k] for k in keep) if row else row
        for row in rows
        for cells in [row.split(b",")]
    ]
    return hashlib.sha256(b"\n".join(out)).hexdigest()


def run_case(name: str, backend: str, tmp_path: Path):
    overrides, planning, options, _, _ = CASES[name]
    config = config_with(load_config(None), overrides, **{**PINNED, **planning})
    options = dict(options)
    faults = tuple(parse_fault(s, random.Random(0), 1e9) for s in options.pop("faults", ()))
    trace = tmp_path / f"{name}.csv"
    build = tmp_path / "build"
    loop: dict[str, Any] = {"loop": "python"} if backend == "matiec" else {}
    result = simulate(
        config,
        SimOptions(backend=backend, faults=faults, trace=trace, build_dir=build, **loop, **options),
    )
    tables = (build / "generated" / "pa_tables.st").read_bytes()
    return result, hashlib.sha256(tables.split(b"\n", 1)[1]).hexdigest(), pinned_trace_sha256(trace)


def check(name: str, tables: str, trace: str) -> None:
    want_tables, want_trace = CASES[name][3:]
    assert tables == want_tables, (
        f"{name}: the generated tables changed (the program's input, not the program): re-pin "
        "the case from the unchanged program, see this module's docstring"
    )
    assert trace == want_trace, f"{name}: the PLC program's scan-by-scan behaviour changed"


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CASES))
def test_matiec_trace_is_the_pinned_one(matiec, name, tmp_path):
    result, tables, trace = run_case(name, "matiec", tmp_path)
    assert result.record.loop == "python"
    if name.endswith("full-tray"):
        assert result.record.stop_reason == "done" and result.gantry.rows_advanced == 16
    else:
        assert result.plc_faults, "the fault case latched no fault"
    check(name, tables, trace)


@pytest.mark.slow
@pytest.mark.parametrize("name", ENGINE_CASES)
def test_engine_trace_is_the_pinned_one(name, tmp_path):
    _, tables, trace = run_case(name, "engine", tmp_path)
    check(name, tables, trace)
