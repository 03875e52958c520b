"""The plant's Modbus register map: one declarative source.

Everything that crosses the bus is here, and everything about the bus is
derived from here: the codec both ends use (:func:`encode`, :func:`decode`,
:func:`check`), ``docs/modbus-map.md`` (:func:`map_markdown`), and the OpenPLC
resource under ``plc/openplc/`` (:func:`openplc_resource`, :func:`mbconfig`).
``tests/io/test_modbus_map.py`` regenerates those files and compares them, and
checks every ST variable named here against ``plc/softplc/softplc.st``, so the
map, its documents and the soft PLC's I/O map cannot drift.

The map uses only what OpenPLC v3's Modbus master carries: 16-bit registers.
There are no coils and no discrete inputs: bits travel packed into a word of
the same block (``kind="bits"``).  32-bit values are low/high word pairs (low
word first); a frequency is millihertz in fixed point, an unsigned 32-bit
count of mHz and a 32-bit binary fraction of one (four words).  Every REAL
the PLC writes from 2**-12 Hz to 4.29 MHz is a whole number of 2**-32 mHz
(its 24-bit mantissa times 1000), so it arrives as the same REAL: the
network run plays the very pulses of the in-process one, ramps included.

Two blocks, one transaction each per poll, so that nothing a record needs
arrives torn (the note's breaks 2 and 3):

* :data:`COMMAND`, holding registers from 0, written by the PLC with one
  Write Multiple Registers (FC 16) of the whole block: the pulse-output
  section records of both axes, the gripper and the tray, and the PLC's
  status for an HMI.
* :data:`STATUS`, input registers from 0, read by the PLC with one Read Input
  Registers (FC 4) of the whole block: the switches, the pulse outputs'
  counts and running bits, the encoders, the operator panel.

Edges travel as sequence numbers (the note's break 1): the PLC's adapter
counts every rising edge of ``XEnable`` in ``XStartSeq``; the plant takes a
new number as Enable's rising edge (Count restarts at 0) and echoes the number
whose Count it reports.  Until the echo matches, the adapter shows the PLC
``Count = 0`` and ``Running = FALSE``: the new command has not begun.
``Exchange`` numbers the PLC's records; the plant acts once per new number
(a retried write is not acted on twice) and echoes it.

Module API (for the server, the master, and the OpenPLC commissioning)::

    COMMAND, STATUS            # the two Block records
    encode(block, values)      # {field or bit name: value} -> [register, ...]
    decode(block, registers)   # [register, ...] -> {field or bit name: value}
    check(block, registers)    # None, or why the record is out of range
    map_markdown()             # docs/modbus-map.md
    openplc_resource(softplc_text, poll_ms)  # plc/openplc/openplc.st
    mbconfig(host, port, poll_ms)            # OpenPLC's mbconfig.cfg
    generated_files(root)      # {path: text} of every generated file
"""

from __future__ import annotations

import functools
import struct
from dataclasses import dataclass
from pathlib import Path

#: The Modbus unit (slave) id the plant answers to.
UNIT_ID = 1

#: OpenPLC's Modbus master maps a slave's input registers from %IW100 and its
#: write-holding registers from %QW100 (core/modbus_master.cpp).
OPENPLC_IW = 100
OPENPLC_QW = 100

#: The status block is also readable as holding registers from here, so that
#: one FC 23 (write the command block, read the status) is a whole exchange.
STATUS_MIRROR = 1000

#: The default poll period of a wall-paced master, ms, and how many polls
#: without a fresh echo latch the link fault in the OpenPLC adapter (ten: a
#: master cycle of OpenPLC at a 10 ms Polling_Period takes 13-15 ms on
#: loopback, ../shared/notes/virtual-commissioning.md, and jitters on a
#: shared machine).
POLL_MS = 10
LOST_POLLS = 10
#: pickarm's wall-paced master: no reply within this, the link is lost (on a
#: loaded machine a loopback reply may take tens of ms: measured p95 13 ms
#: at a load average of 13 on 2 cores); the plant's watchdog turns its pulse
#: outputs off after twice that without a record.
WALL_TIMEOUT_S = 0.25
WATCHDOG_S = 2 * WALL_TIMEOUT_S

_F32 = struct.Struct("<f")


def f32(x: float) -> float:
    """``x`` rounded to a REAL (IEEE single), as the PLC holds it."""
    return _F32.unpack(_F32.pack(x))[0]


@dataclass(frozen=True)
class Field:
    """One value of a block.

    ``kind``: ``u16``, ``s16``, ``bits`` (a word of BOOLs, ``bits`` bit 0
    first), ``u32``, ``s32`` (two words, low first) or ``mhz`` (an ST REAL in
    Hz carried as a ``u32`` of mHz and a ``u32`` binary fraction of a mHz).  ``st``: the soft PLC's variable it
    carries ("" for the adapter's own words).  ``lo``/``hi``: the range a
    write may hold (COMMAND only; the plant refuses a record outside it)."""

    name: str
    kind: str
    units: str
    st: str
    doc: str
    lo: int = 0
    hi: int = 0xFFFF
    bits: tuple[tuple[str, str], ...] = ()  # (ST BOOL variable, meaning), bit 0 first

    @property
    def words(self) -> int:
        return {"u32": 2, "s32": 2, "mhz": 4}.get(self.kind, 1)


@dataclass(frozen=True)
class Block:
    """A block of registers travelling in one transaction."""

    name: str
    table: str  # "holding" (written by the PLC) or "input" (read by the PLC)
    base: int
    fields: tuple[Field, ...]

    @functools.cached_property
    def size(self) -> int:
        return sum(f.words for f in self.fields)

    def offsets(self) -> dict[str, int]:
        return dict(self._offsets)

    @functools.cached_property
    def _offsets(self) -> dict[str, int]:
        out, at = {}, 0
        for f in self.fields:
            out[f.name] = at
            at += f.words
        return out

    def field(self, name: str) -> Field:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(name)


_U32 = 0xFFFFFFFF
_U32_F = float(_U32)
#: A frequency register's range: up to 1 MHz, far above any stepper drive.
MAX_MHZ = 1_000_000_000


def _axis_ramp(a: str) -> tuple[Field, ...]:
    """The sections of axis ``a`` as planned (PA_PTO_REGS's ramp members): the
    network plant's pulse module plays a ramp from them on its own clock at
    wall pace (runner.io.ramp); in lockstep it plays ``Freq``, as the
    in-process pulse output does."""
    return (
        Field(f"{a}FromHz", "mhz", "mHz", f"{a}FromHz", f"{a} section now: frequency where it begins", 0, MAX_MHZ),
        Field(f"{a}ToHz", "mhz", "mHz", f"{a}ToHz", f"{a} section now: frequency where it ends", 0, MAX_MHZ),
        Field(f"{a}SectionUs", "u32", "us", f"{a}SectionUs", f"{a} section now: planned duration", 0, _U32),
        Field(f"{a}SectionPulses", "u32", "pulses", f"{a}SectionPulses", f"{a} section now: pulses (0 none)", 0, _U32),
        Field(f"{a}NextFromHz", "mhz", "mHz", f"{a}NextFromHz", f"{a} queued section: frequency where it begins", 0, MAX_MHZ),
        Field(f"{a}NextToHz", "mhz", "mHz", f"{a}NextToHz", f"{a} queued section: frequency where it ends", 0, MAX_MHZ),
        Field(f"{a}NextUs", "u32", "us", f"{a}NextUs", f"{a} queued section: planned duration", 0, _U32),
    )  # fmt: skip


def _axis_command(a: str) -> tuple[Field, ...]:
    return (
        Field(f"{a}Freq", "mhz", "mHz", f"{a}Freq", f"{a} pulse frequency now", 0, MAX_MHZ),
        Field(f"{a}Preset", "u32", "pulses", f"{a}Preset", f"{a} stop count", 0, _U32),
        Field(
            f"{a}NextFreq",
            "mhz",
            "mHz",
            f"{a}NextFreq",
            f"{a} queued section's frequency",
            0,
            MAX_MHZ,
        ),
        Field(
            f"{a}NextCount",
            "u32",
            "pulses",
            f"{a}NextCount",
            f"{a} queued section's pulses",
            0,
            _U32,
        ),
    )


#: Holding registers 0..: what the PLC writes, one FC 16 of the whole block.
COMMAND = Block(
    "command",
    "holding",
    0,
    (
        Field("Exchange", "u16", "count", "", "record number, +1 every poll (the plant echoes it)"),
        Field(
            "Command",
            "bits",
            "bits",
            "",
            "the command bits",
            0,
            0x3FFF,
            (
                ("XEnable", "X pulse output enabled"),
                ("XDir", "X direction now, TRUE = +X"),
                ("XNextDir", "X queued direction"),
                ("XNextValid", "X queued section valid"),
                ("YEnable", "Y pulse output enabled"),
                ("YDir", "Y direction now, TRUE = +Y"),
                ("YNextDir", "Y queued direction"),
                ("YNextValid", "Y queued section valid"),
                ("Gripper", "gripper closed"),
                ("TrayAdvance", "tray drive advancing, held until TrayDone"),
                ("Fault", "a latched PLC fault"),
                ("SeqBusy", "the sequence is running"),
                ("SeqDone", "the sequence is done"),
                ("HostOk", "no host timeout"),
            ),
        ),
        Field("XStartSeq", "u16", "count", "", "+1 at every rising edge of XEnable"),
        Field("YStartSeq", "u16", "count", "", "+1 at every rising edge of YEnable"),
        *_axis_command("X"),
        *_axis_command("Y"),
        Field(
            "MoveId",
            "s16",
            "-",
            "MoveId",
            "0 idle, 1 lift, 2 arc1, 3 arc1 return, 4 arc2, 5 arc2 return, 6 descent, 7 recover",
            0,
            7,
        ),
        Field("SectionNo", "s16", "-", "SectionNo", "section now playing, 0 idle", 0, 255),
        Field("ErrorID", "u16", "code", "ErrorID", "latched fault code (plc/README.md)"),
        Field("RowNo", "s16", "row", "RowNo", "row now being handled", 0, 0x7FFF),
        Field(
            "StatusState",
            "s16",
            "-",
            "StatusState",
            "0 idle, 1 running, 2 done, 3 halted, 4 fault",
            0,
            4,
        ),
        Field(
            "StatusRowsDone",
            "s16",
            "rows",
            "StatusRowsDone",
            "rows finished in this run",
            0,
            0x7FFF,
        ),
        Field("StatusXPos", "s32", "pulses", "StatusXPos", "X pulses from home (PLC)", 0, _U32),
        Field("StatusYPos", "s32", "pulses", "StatusYPos", "Y pulses from home (PLC)", 0, _U32),
        Field(
            "DiagXStepsLost",
            "s32",
            "pulses",
            "DiagXStepsLost",
            "X played less where it stands",
            0,
            _U32,
        ),
        Field(
            "DiagYStepsLost",
            "s32",
            "pulses",
            "DiagYStepsLost",
            "Y played less where it stands",
            0,
            _U32,
        ),
        *_axis_ramp("X"),
        *_axis_ramp("Y"),
    ),
)

#: Input registers 0..: what the PLC reads, one FC 4 of the whole block.
STATUS = Block(
    "status",
    "input",
    0,
    (
        Field("Exchange", "u16", "count", "", "echo of the last record acted on"),
        Field(
            "Status",
            "bits",
            "bits",
            "",
            "the plant's bits",
            bits=(
                ("EStopOk", "E-stop released (normally closed)"),
                ("XLimitOk", "X travel limit closed"),
                ("YLimitOk", "Y travel limit closed"),
                ("TrayDone", "tray drive finished a row"),
                ("XRunning", "X pulse output emitting"),
                ("YRunning", "Y pulse output emitting"),
                ("Start", "panel: Start push button"),
                ("Stop", "panel: Stop push button"),
                ("Reset", "panel: Reset push button"),
            ),
        ),
        Field("XStartSeq", "u16", "count", "", "the XStartSeq whose Count XCount is"),
        Field("YStartSeq", "u16", "count", "", "the YStartSeq whose Count YCount is"),
        Field("XCount", "u32", "pulses", "XCount", "X pulses since the start XStartSeq numbers"),
        Field("YCount", "u32", "pulses", "YCount", "Y pulses since the start YStartSeq numbers"),
        Field("XEncoder", "s32", "counts", "XEncoder", "X encoder counts since power-up"),
        Field("YEncoder", "s32", "counts", "YEncoder", "Y encoder counts since power-up"),
        Field("RowsRequest", "s16", "rows", "RowsRequest", "panel: rows to run, 0 = a full tray"),
        Field("PlantScans", "u32", "intervals", "", "scan intervals the plant has run"),
    ),
)

BLOCKS = (COMMAND, STATUS)

#: The PLC's own status words that the command record carries, as the plant
#: side keeps them for an HMI (runner.io.service, runner.io.remote).
PLC_STATUS_WORDS = (
    "MoveId",
    "SectionNo",
    "ErrorID",
    "RowNo",
    "StatusState",
    "StatusRowsDone",
    "StatusXPos",
    "StatusYPos",
    "DiagXStepsLost",
    "DiagYStepsLost",
    "Fault",
    "SeqBusy",
    "SeqDone",
)

#: Command bits that only the adapter or the PLC's status use, not the plant.
_RESERVED_MASK = 0xFFFF ^ ((1 << len(COMMAND.field("Command").bits)) - 1)


# ---------------------------------------------------------------- the codec


def _mhz(hz: float) -> tuple[int, int]:
    """Hz (a REAL) -> (whole mHz, fraction in 2**-32 mHz).  The product is
    exact in a double (24 + 10 bits), and so are its parts."""
    x = float(hz) * 1000.0
    if not x > 0.0:  # also NaN
        return 0, 0
    if x >= _U32_F:
        return _U32, 0
    q = int(x)  # floor: x > 0
    return q, min(round((x - q) * 4294967296.0), _U32)


def encode_reference(block: Block, values: dict) -> list[int]:
    """The registers of ``block`` holding ``values`` (field names; a bits
    field by its bits' names; a name not given is 0).  The reading of the map
    field by field; :func:`encode` is its compiled twin."""
    out: list[int] = []
    for f in block.fields:
        if f.kind == "bits":
            word = 0
            for k, (bit, _) in enumerate(f.bits):
                if values.get(bit):
                    word |= 1 << k
            out.append(word)
            continue
        v = values.get(f.name, 0)
        if f.kind == "mhz":
            q, frac = _mhz(v)
            out += [q & 0xFFFF, q >> 16, frac & 0xFFFF, frac >> 16]
            continue
        v = int(v)
        if f.words == 2:
            v &= _U32
            out += [v & 0xFFFF, v >> 16]
        else:
            out.append(v & 0xFFFF)
    return out


def decode_reference(block: Block, registers) -> dict:
    """``block``'s values from its registers: BOOLs by bit name, REAL frequencies
    in Hz (the REAL nearest the mHz count), the rest as integers.  The
    reference of :func:`decode`."""
    if len(registers) != block.size:
        raise ValueError(f"{block.name}: {len(registers)} registers, expected {block.size}")
    out: dict = {}
    at = 0
    for f in block.fields:
        if f.kind == "bits":
            word = registers[at]
            for k, (bit, _) in enumerate(f.bits):
                out[bit] = bool(word >> k & 1)
            at += 1
            continue
        if f.kind == "mhz":
            q = registers[at] | registers[at + 1] << 16
            frac = registers[at + 2] | registers[at + 3] << 16
            at += 4
            v = f32((q + frac / 4294967296.0) / 1000.0)
        elif f.words == 2:
            v = registers[at] | registers[at + 1] << 16
            at += 2
            if f.kind == "s32" and v >= 1 << 31:
                v -= 1 << 32
        else:
            v = registers[at]
            at += 1
            if f.kind == "s16" and v >= 1 << 15:
                v -= 1 << 16
        out[f.name] = v
    return out


def check_reference(block: Block, registers) -> str | None:
    """Why ``registers`` are not a valid record of ``block`` (None when they are).
    The reference of :func:`check`."""
    if len(registers) != block.size:
        return f"{len(registers)} registers, a {block.name} record is {block.size}"
    at = 0
    for f in block.fields:
        if f.words >= 2:
            raw = registers[at] | registers[at + 1] << 16
        else:
            raw = registers[at]
            if f.kind == "s16" and raw >= 1 << 15:
                raw -= 1 << 16
        if f.kind == "bits":
            if raw & ~f.hi & 0xFFFF:
                return f"{f.name} sets reserved bits 16#{raw & ~f.hi & 0xFFFF:04X}"
        elif f.kind != "s32" and not f.lo <= raw <= f.hi:
            return f"{f.name} = {raw} outside {f.lo}..{f.hi}"
        at += f.words
    return None


# ---------------------------------------------------------------- the compiled codec
#
# The codec runs twice a scan in lockstep (the master's encode, the plant's
# check and decode of every record), so each block's three functions are
# compiled once from the map into straight-line Python: one expression per
# register, no per-field dispatch.  tests/io/test_modbus_map.py holds them
# equal to the references above on random records.


def _s16(v: int) -> int:
    return v - 0x10000 if v >= 0x8000 else v


def _s32(v: int) -> int:
    return v - 0x100000000 if v >= 0x80000000 else v


def _encode_source(block: Block) -> str:
    pre: list[str] = []
    words: list[str] = []
    for i, f in enumerate(block.fields):
        if f.kind == "bits":
            terms = [f"({1 << k} if g({bit!r}) else 0)" for k, (bit, _) in enumerate(f.bits)]
            words.append(" | ".join(terms))
        elif f.kind == "mhz":
            pre.append(f"q{i}, r{i} = _mhz(g({f.name!r}, 0))")
            words += [f"q{i} & 0xFFFF", f"q{i} >> 16", f"r{i} & 0xFFFF", f"r{i} >> 16"]
        elif f.words == 2:
            pre.append(f"v{i} = int(g({f.name!r}, 0)) & 0xFFFFFFFF")
            words += [f"v{i} & 0xFFFF", f"v{i} >> 16"]
        else:
            words.append(f"int(g({f.name!r}, 0)) & 0xFFFF")
    body = ["def encode(values):", "    g = values.get"]
    body += [f"    {line}" for line in pre]
    body.append("    return [" + ", ".join(words) + "]")
    return "\n".join(body) + "\n"


def _decode_source(block: Block) -> str:
    items: list[str] = []
    at = 0
    for f in block.fields:
        if f.kind == "bits":
            items += [f"{bit!r}: bool(r[{at}] >> {k} & 1)" for k, (bit, _) in enumerate(f.bits)]
        elif f.kind == "mhz":
            whole = f"(r[{at}] | r[{at + 1}] << 16)"
            frac = f"(r[{at + 2}] | r[{at + 3}] << 16)"
            items.append(f"{f.name!r}: _f32(({whole} + {frac} / 4294967296.0) / 1000.0)")
        elif f.words == 2:
            v = f"r[{at}] | r[{at + 1}] << 16"
            items.append(f"{f.name!r}: " + (f"_s32({v})" if f.kind == "s32" else v))
        else:
            items.append(f"{f.name!r}: " + (f"_s16(r[{at}])" if f.kind == "s16" else f"r[{at}]"))
        at += f.words
    return (
        "def decode(r):\n"
        f"    if len(r) != {block.size}:\n"
        f"        raise ValueError(f'{block.name}: {{len(r)}} registers, expected {block.size}')\n"
        "    return {" + ", ".join(items) + "}\n"
    )


def _check_source(block: Block) -> str:
    body = [
        "def check(r):",
        f"    if len(r) != {block.size}:",
        f"        return f'{{len(r)}} registers, a {block.name} record is {block.size}'",
    ]
    at = 0
    for f in block.fields:
        raw = f"r[{at}] | r[{at + 1}] << 16" if f.words >= 2 else f"r[{at}]"
        if f.kind == "s16":
            raw = f"_s16({raw})"
        if f.kind == "bits":
            body += [
                f"    x = r[{at}] & {~f.hi & 0xFFFF}",
                "    if x:",
                f"        return f'{f.name} sets reserved bits 16#{{x:04X}}'",
            ]
        elif f.kind != "s32":
            body += [
                f"    x = {raw}",
                f"    if not {f.lo} <= x <= {f.hi}:",
                f"        return f'{f.name} = {{x}} outside {f.lo}..{f.hi}'",
            ]
        at += f.words
    body.append("    return None")
    return "\n".join(body) + "\n"


@functools.cache
def _compiled(block: Block):
    """(encode, decode, check) of ``block``, compiled from the map."""
    env = {"_mhz": _mhz, "_f32": f32, "_s16": _s16, "_s32": _s32}
    for source in (_encode_source(block), _decode_source(block), _check_source(block)):
        exec(compile(source, f"<modbus map {block.name}>", "exec"), env)
    return env["encode"], env["decode"], env["check"]


def encode(block: Block, values: dict) -> list[int]:
    """The registers of ``block`` holding ``values`` (:func:`encode_reference`)."""
    return _compiled(block)[0](values)


def decode(block: Block, registers) -> dict:
    """``block``'s values from its registers (:func:`decode_reference`)."""
    return _compiled(block)[1](registers)


def check(block: Block, registers) -> str | None:
    """Why ``registers`` are not a valid record of ``block`` (:func:`check_reference`)."""
    return _compiled(block)[2](registers)


# ---------------------------------------------------------------- documents


def _address(block: Block, offset: int) -> str:
    return f"{'HR' if block.table == 'holding' else 'IR'} {block.base + offset}"


def _openplc_address(block: Block, offset: int) -> str:
    base = OPENPLC_QW if block.table == "holding" else OPENPLC_IW
    return f"%{'Q' if block.table == 'holding' else 'I'}W{base + offset}"


def _type_of(f: Field) -> str:
    return {
        "u16": "UINT",
        "s16": "INT",
        "bits": "WORD (bits)",
        "u32": "UDINT (lo, hi)",
        "s32": "DINT (lo, hi)",
        "mhz": "mHz: UDINT whole (lo, hi), UDINT 2^-32 fraction (lo, hi)",
    }[f.kind]


def map_markdown() -> str:
    """docs/modbus-map.md: every register of both blocks."""
    lines = [
        "# The plant's Modbus register map",
        "",
        "Generated by `runner/io/modbus_map.py` (`python -m runner.io.modbus_map`): do not edit.",
        "`tests/io/test_modbus_map.py` regenerates it and compares.",
        "",
        f"The plant (`pickarm plant serve --modbus HOST:PORT`) is Modbus TCP unit {UNIT_ID}. It has",
        "no coils and no discrete inputs: bits are packed into a word of the block they belong",
        "to, so that every record travels in one transaction. 32-bit values are two registers,",
        "the low word first. A frequency is millihertz in fixed point, four registers: a UDINT of",
        "whole mHz and a UDINT binary fraction of one mHz (units of 2^-32 mHz). Every REAL from",
        "2^-12 Hz to 4.29 MHz is a whole number of those units (its 24-bit mantissa times 1000),",
        "so the plant gets the very REAL the PLC wrote and a network run plays the in-process",
        "run's pulses, ramps included; a table's frequency (3 decimals) is also exact in the",
        "whole mHz alone.",
        "",
        "- **command**: holding registers, written by the PLC with **one FC 16 of the whole block**.",
        "  A write of part of the block, a single-register write, or a record with a value",
        "  outside its range is refused with exception 02 (illegal address) or 03 (illegal value)",
        "  and not acted on. The plant acts once per new `Exchange` (a retried write is harmless).",
        "- **status**: input registers, read by the PLC with **one FC 4 of the whole block**;",
        f"  also readable as holding registers from {STATUS_MIRROR}, so that one FC 23 (write the",
        "  command block, then read the status) makes a whole exchange in one round trip.",
        "",
        "Edges are sequence numbers: the PLC adds 1 to `XStartSeq` at every rising edge of",
        "`XEnable`, in the record that carries that Enable (both from one scan); the plant takes",
        "a new number with Enable high as Enable's rising edge (Count restarts at 0) and echoes",
        "the number whose Count it reports. Until the echo matches, the PLC's adapter gives the",
        "program `XCount = 0`, `XRunning = FALSE`. Enable high under a number whose start has",
        "ended (the plant saw Enable low since, or its watchdog cut the outputs) is no edge: the",
        "plant holds that output off until a new number comes, so that it never starts a",
        "section the PLC has not numbered (the plant server counts such records as",
        "`unnumbered_rises`).",
        "",
        "Ramps: a section whose frequency changes (`XFromHz` different from `XToHz`) travels",
        "as planned beside the frequency of the coming scan: its start and end frequency, its",
        "duration and its pulses, and the same of the queued section. In `lockstep` the plant",
        "plays `XFreq` and `XNextFreq`, the PLC's per-scan frequencies, as the in-process pulse",
        "output does. In `wall` pace it plays the ramp itself, open loop on its own clock, like",
        "a remote pulse-train module: each interval at the mean frequency of the section's",
        "position law over it, from the section's start (the start edge, the switch into it at",
        "the pulse that ends the one before, or a new `XPreset` after a dwell); at a switch it goes",
        "on into the queued section before the PLC's next record names it. The PLC's own",
        "frequency, closed on a `Count` up to a poll old, would be played for a whole poll",
        "(docs/benchmarks.md, wall pace and the blended default).",
        "",
        "Link supervision: a lost server, a timeout, an exception reply or a garbled one sets",
        "the program's `CanBusState` to 2 in the next scan: the sequence latches `ERR_BUS_OFF`",
        "(16#1012, the I/O bus is off) and its pulse outputs go off. The bound: pickarm's master",
        "(`pickarm simulate --io`) latches one scan after the failed exchange, which ends within",
        "its timeout (`--io-timeout`; 1 s in lockstep, where simulated time stands still while",
        f"it waits, {WALL_TIMEOUT_S:g} s in wall pace) and one resend. The OpenPLC adapter",
        f"(`PA_NetAdapter`) latches when the `Exchange` echo has not changed for {LOST_POLLS} poll",
        f"periods (default poll {POLL_MS} ms), OpenPLC's master giving the program no error of its",
        "own. The plant's watchdog in `wall` pace turns its pulse outputs off when no record has",
        f"come for {WATCHDOG_S:g} s (`--watchdog`). A second master is refused (its connection is",
        "closed at once).",
        "",
        "The panel bits (`Start`, `Stop`, `Reset`) and `RowsRequest` are the plant's operator",
        "panel, for a master without an operator script of its own (OpenPLC): idle unless",
        "`pickarm plant serve --rows N`, whose operator presses Start for N rows as the scan",
        "loop's does (at 5 ms, held 3 scans). pickarm's own master keeps its local operator",
        "and does not read them.",
        "",
        "OpenPLC maps the slave's input registers from `%IW100` and its write-holding",
        "registers from `%QW100`: the column OpenPLC gives those addresses",
        "(`plc/openplc/openplc.st`, generated from this map).",
        "",
    ]
    for block in BLOCKS:
        side = "PLC -> plant" if block.table == "holding" else "plant -> PLC"
        lines += [
            f"## {block.name}: {block.table} registers {block.base}..{block.base + block.size - 1} ({side})",
            "",
            "| address | OpenPLC | name | type | units | range | ST variable | meaning |",
            "|---|---|---|---|---|---|---|---|",
        ]
        offsets = block.offsets()
        for f in block.fields:
            at = offsets[f.name]
            addr = _address(block, at)
            if f.words > 1:
                addr += f"-{block.base + at + f.words - 1}"
            rng = "-"
            if block.table == "holding" and f.kind not in ("bits", "s32"):
                rng = f"{f.lo}..{f.hi}"
            lines.append(
                f"| {addr} | {_openplc_address(block, at)} | {f.name} | {_type_of(f)} | {f.units} "
                f"| {rng} | {f.st or '(adapter)'} | {f.doc} |"
            )
            for k, (bit, meaning) in enumerate(f.bits):
                lines.append(f"| {addr} bit {k} | | | BOOL | | | {bit} | {meaning} |")
        lines.append("")
    return "\n".join(lines)


def mbconfig(host: str = "127.0.0.1", port: int = 5020, poll_ms: int = POLL_MS) -> str:
    """OpenPLC's ``mbconfig.cfg`` for one slave device, the plant, on this map."""
    d = "device0."
    rows = [
        ("Num_Devices", 1),
        ("Polling_Period", poll_ms),
        ("Timeout", 1000),
        (d + "name", "pickarm_plant"),
        (d + "slave_id", UNIT_ID),
        (d + "protocol", "TCP"),
        (d + "address", host),
        (d + "IP_Port", port),
        (d + "RTU_Baud_Rate", 115200),
        (d + "RTU_Parity", "None"),
        (d + "RTU_Data_Bits", 8),
        (d + "RTU_Stop_Bits", 1),
        (d + "RTU_TX_Pause", 0),
        (d + "Discrete_Inputs_Start", 0),
        (d + "Discrete_Inputs_Size", 0),
        (d + "Coils_Start", 0),
        (d + "Coils_Size", 0),
        (d + "Input_Registers_Start", STATUS.base),
        (d + "Input_Registers_Size", STATUS.size),
        (d + "Holding_Registers_Read_Start", 0),
        (d + "Holding_Registers_Read_Size", 0),
        (d + "Holding_Registers_Start", COMMAND.base),
        (d + "Holding_Registers_Size", COMMAND.size),
    ]
    return "".join(f'{k} = "{v}"\n' for k, v in rows)


# ---------------------------------------------------------------- OpenPLC resource

_ADAPTER = """\
(* The network adapter: the soft PLC's pulse-output interface on the plant's
   sequence-numbered records (docs/modbus-map.md).  Called once a scan, after
   the program and before the command block is packed, on the Enables the
   program has just written: it counts each rising edge of an Enable in its
   StartSeq, so the record carries an Enable and the number of its edge from
   the same scan (called before the program, it would pack a new Enable with
   the old number, and the plant would take an edge it cannot number).  It
   supervises the link: no fresh Exchange echo for TimeoutUs, and LinkLost
   latches until Reset.  The resource hides the plant's Count and Running
   until the plant echoes StartSeq (the input stage, before the program). *)
FUNCTION_BLOCK PA_NetAdapter
VAR_INPUT
    XEnable   : BOOL;      (* this scan's, as the record carries it *)
    YEnable   : BOOL;
    EchoExchange : UINT;   (* the plant's echo of Exchange *)
    ScanUs    : UDINT;     (* task interval, microseconds *)
    TimeoutUs : UDINT;     (* no fresh echo for this long: the link is lost *)
    Reset     : BOOL;      (* rising edge: clear LinkLost once the link is back *)
END_VAR
VAR_OUTPUT
    Exchange  : UINT;      (* +1 every scan: the record number *)
    XStartSeq : UINT;      (* the number of X's last rising edge *)
    YStartSeq : UINT;
    LinkLost  : BOOL;      (* latched *)
END_VAR
VAR
    XWas      : BOOL;
    YWas      : BOOL;
    LastEcho  : UINT;
    StaleUs   : UDINT;
    ResetEdge : R_TRIG;
END_VAR
ResetEdge(CLK := Reset);
IF XEnable AND NOT XWas THEN
    XStartSeq := XStartSeq + 1;
END_IF;
IF YEnable AND NOT YWas THEN
    YStartSeq := YStartSeq + 1;
END_IF;
XWas := XEnable;
YWas := YEnable;
IF EchoExchange <> LastEcho THEN
    LastEcho := EchoExchange;
    StaleUs := 0;
ELSIF StaleUs < TimeoutUs THEN
    StaleUs := StaleUs + ScanUs;
END_IF;
IF StaleUs >= TimeoutUs THEN
    LinkLost := TRUE;
ELSIF ResetEdge.Q THEN
    LinkLost := FALSE;
END_IF;
Exchange := Exchange + 1;
END_FUNCTION_BLOCK
"""


def _body(softplc_text: str) -> tuple[str, list[tuple[str, str]], list[str]]:
    """SoftPlc's statements, its located variables as (name, type), and its
    other declarations (``Name : TYPE``)."""
    import re

    start = softplc_text.index("PROGRAM SoftPlc")
    end = softplc_text.index("END_PROGRAM", start)
    program = softplc_text[start:end]
    last_var = program.rindex("END_VAR") + len("END_VAR")
    body = program[last_var:].strip("\n") + "\n"
    located = re.findall(
        r"^\s*([A-Za-z][A-Za-z0-9_]*)\s+AT\s+%[IQM][XBWDL]?[\d.]+\s*:\s*([A-Za-z]+)\s*;",
        program,
        re.M,
    )
    plain = re.findall(r"^\s*(\w+\s*:\s*[A-Za-z_0-9]+);", program[:last_var], re.M)
    return body, located, plain


def _st_word(block: Block, f: Field) -> str:
    return f"{'Q' if block.table == 'holding' else 'I'}{f.name}"


def _word_suffix(f: Field, w: int) -> str:
    return ("Lo", "Hi", "FracLo", "FracHi")[w] if f.words > 1 else ""


def openplc_words(block: Block) -> list[str]:
    """The OpenPLC resource's located WORD variable of each register of
    ``block``, in register order (``IXCountLo`` is %IW104)."""
    return [
        f"{_st_word(block, f)}{_word_suffix(f, w)}" for f in block.fields for w in range(f.words)
    ]


def openplc_resource(softplc_text: str, scan_ms: int = 1, poll_ms: int = POLL_MS) -> str:
    """plc/openplc/openplc.st: the network resource for OpenPLC v3.

    PROGRAM ``OpenPlcNet`` is SoftPlc with its located variables unlocated
    and its statements copied unchanged, between the unpacking of the status
    block (%IW100..) and the packing of the command block (%QW100..); the
    adapter POU ``PA_NetAdapter`` numbers the edges and supervises the link.
    It is called after the statements, on the Enables they wrote, so that a
    record carries an Enable and the number of its edge from one scan
    (OpenPLC's master copies the output image after any scan, the one that
    raised an Enable included).  The program POUs (plc/*.st, the generated
    tables) are the soft PLC's, byte for byte: OpenPLC compiles them with
    this file."""
    body, located, plain = _body(softplc_text)
    L: list[str] = [
        "(* pickarm: the OpenPLC v3 resource on the plant's Modbus map.",
        "   Generated by runner/io/modbus_map.py from plc/softplc/softplc.st and the map",
        "   (docs/modbus-map.md): do not edit.  Compile with plc/*.st and the generated",
        "   tables, as the soft PLC is. *)",
        "",
        _ADAPTER,
        "PROGRAM OpenPlcNet",
        "VAR",
    ]
    for block in (STATUS, COMMAND):
        offsets = block.offsets()
        for f in block.fields:
            for w in range(f.words):
                addr = _openplc_address(block, offsets[f.name] + w)
                L.append(f"    {_st_word(block, f)}{_word_suffix(f, w)} AT {addr} : WORD;")
    L.append("END_VAR")
    L.append("VAR")
    for name, iec_type in located:
        L.append(f"    {name} : {iec_type};")
    for decl in plain:
        L.append(f"    {decl};")
    L += [
        "    Net : PA_NetAdapter;",
        "    NetD : DWORD;   (* a 32-bit value on its way into two words *)",
        "    NetL : LREAL;   (* a frequency in mHz, exact *)",
        "    NetQ : UDINT;   (* its whole mHz *)",
        "    NetScanUs : UDINT := " + str(scan_ms * 1000) + ";",
        "    NetTimeoutUs : UDINT := " + str(LOST_POLLS * poll_ms * 1000) + ";",
        "END_VAR",
        "",
        "(* the status block into the program's inputs *)",
    ]
    offsets = STATUS.offsets()
    for f in STATUS.fields:
        word = _st_word(STATUS, f)
        if f.kind == "bits":
            for k, (bit, _) in enumerate(f.bits):
                L.append(f"{bit} := ({word} AND 16#{1 << k:04X}) <> 0;")
        elif f.st and f.words == 2:
            conv = "DWORD_TO_DINT" if f.kind == "s32" else "DWORD_TO_UDINT"
            L.append(
                f"{f.st} := {conv}(SHL(WORD_TO_DWORD({word}Hi), 16) OR WORD_TO_DWORD({word}Lo));"
            )
        elif f.st:
            L.append(f"{f.st} := WORD_TO_INT({word});")
    L += [
        "(* Count and Running belong to the start the plant echoes: until that is the",
        "   number of the last record sent, the start has not begun *)",
        "IF WORD_TO_UINT(IXStartSeq) <> Net.XStartSeq THEN",
        "    XCount := 0;",
        "    XRunning := FALSE;",
        "END_IF;",
        "IF WORD_TO_UINT(IYStartSeq) <> Net.YStartSeq THEN",
        "    YCount := 0;",
        "    YRunning := FALSE;",
        "END_IF;",
        "IF Net.LinkLost THEN",
        "    CanBusState := 2;   (* the I/O bus is off: ERR_BUS_OFF latches *)",
        "ELSE",
        "    CanBusState := 0;",
        "END_IF;",
        "",
        "(* SoftPlc's statements, unchanged *)",
        body.rstrip("\n"),
        "",
        "(* the adapter on this scan's outputs, then the command block *)",
        "Net(XEnable := XEnable, YEnable := YEnable, EchoExchange := WORD_TO_UINT(IExchange),",
        "    ScanUs := NetScanUs, TimeoutUs := NetTimeoutUs, Reset := Reset);",
    ]
    for f in COMMAND.fields:
        word = _st_word(COMMAND, f)
        if f.kind == "bits":
            terms = [
                f"SEL({bit}, WORD#16#0000, WORD#16#{1 << k:04X})"
                for k, (bit, _) in enumerate(f.bits)
            ]
            L.append(f"{word} := " + "\n    OR ".join(terms) + ";")
        elif f.name == "Exchange":
            L.append(f"{word} := UINT_TO_WORD(Net.Exchange);")
        elif f.name in ("XStartSeq", "YStartSeq"):
            L.append(f"{word} := UINT_TO_WORD(Net.{f.name});")
        elif f.kind == "mhz":
            # whole mHz by floor (LREAL_TO_UDINT rounds), then the exact fraction
            L.append(f"NetL := REAL_TO_LREAL(MAX({f.st}, 0.0)) * 1000.0;")
            L.append("NetQ := LREAL_TO_UDINT(NetL);")
            L.append("IF UDINT_TO_LREAL(NetQ) > NetL THEN")
            L.append("    NetQ := NetQ - 1;")
            L.append("END_IF;")
            L.append("NetD := UDINT_TO_DWORD(NetQ);")
            L.append(f"{word}Lo := DWORD_TO_WORD(NetD);")
            L.append(f"{word}Hi := DWORD_TO_WORD(SHR(NetD, 16));")
            L.append(
                "NetD := UDINT_TO_DWORD(LREAL_TO_UDINT((NetL - UDINT_TO_LREAL(NetQ)) * 4294967296.0));"
            )
            L.append(f"{word}FracLo := DWORD_TO_WORD(NetD);")
            L.append(f"{word}FracHi := DWORD_TO_WORD(SHR(NetD, 16));")
        elif f.words == 2:
            src = f"DINT_TO_DWORD({f.st})" if f.kind == "s32" else f"UDINT_TO_DWORD({f.st})"
            L.append(f"NetD := {src};")
            L.append(f"{word}Lo := DWORD_TO_WORD(NetD);")
            L.append(f"{word}Hi := DWORD_TO_WORD(SHR(NetD, 16));")
        else:
            conv = "INT_TO_WORD" if f.kind == "s16" else ""
            L.append(f"{word} := {conv}({f.st});" if conv else f"{word} := {f.st};")
    L += [
        "END_PROGRAM",
        "",
        "CONFIGURATION OpenPlcConfig",
        "    RESOURCE OpenPlcResource ON PLC",
        f"        TASK MainTask(INTERVAL := T#{scan_ms}ms, PRIORITY := 0);",
        "        PROGRAM Inst0 WITH MainTask : OpenPlcNet;",
        "    END_RESOURCE",
        "END_CONFIGURATION",
        "",
    ]
    return "\n".join(L)


def generated_files(root: Path) -> dict[Path, str | bytes]:
    """Every file generated from the map, by path under ``root`` (the repo)."""
    from codegen.files import MAX_SOURCE_BYTES, read_input_text

    softplc = read_input_text(root / "plc" / "softplc" / "softplc.st", MAX_SOURCE_BYTES)
    return {
        root / "docs" / "modbus-map.md": map_markdown(),
        root / "plc" / "openplc" / "openplc.st": openplc_resource(softplc),
        root / "plc" / "openplc" / "mbconfig.cfg": mbconfig(),
    }


def main() -> None:
    """Write the generated files (``python -m runner.io.modbus_map``)."""
    from codegen.files import write_all_atomic
    from runner import ROOT

    for path in write_all_atomic(generated_files(ROOT)):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
