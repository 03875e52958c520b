"""The signals the runner exchanges with PROGRAM ``SoftPlc``, by role.

``plc/softplc/softplc.st`` gives every signal its address and type
(:mod:`runner.backends.iomap` reads them); this module says which signals the
runner itself needs, on which side, and with the IEC type its C code stores
them as.  Every list the runner keeps of them is derived from here: the
gantry's register getters, the recorder's keys, the operator's push buttons,
the order in which the C scan loop is given the signals' places (compared at
load with the names ``runner/csim`` exports), and :func:`check_required`.
The names are those of docs/architecture.md, "Soft-PLC I/O map".
"""

from __future__ import annotations

from typing import NamedTuple

from codegen.errors import PickarmError


class Sig(NamedTuple):
    """A signal name and the IEC type the runner's C code stores it as."""

    name: str
    iec_type: str


#: The axes, by the names the plant and the fault specifications use.
AXES = ("x", "y")

#: The PTO registers of one axis (docs/architecture.md, "Pulse-output (PTO)
#: hardware interface"), in the order PulseOutput.apply takes them.
REGISTERS = (
    Sig("Enable", "BOOL"),
    Sig("Freq", "REAL"),
    Sig("Dir", "BOOL"),
    Sig("Preset", "UDINT"),
    Sig("NextFreq", "REAL"),
    Sig("NextDir", "BOOL"),
    Sig("NextCount", "UDINT"),
    Sig("NextValid", "BOOL"),
)


#: One axis's sections as planned (PA_PTO_REGS's ramp members): what a pulse
#: module that ramps by itself needs, the network plant's at wall pace
#: (runner.io.ramp).  The in-process pulse output plays ``Freq`` and takes
#: none of them, so they are not plant outputs of the scan loop.
RAMP_REGISTERS = (
    Sig("FromHz", "REAL"),
    Sig("ToHz", "REAL"),
    Sig("SectionUs", "UDINT"),
    Sig("SectionPulses", "UDINT"),
    Sig("NextFromHz", "REAL"),
    Sig("NextToHz", "REAL"),
    Sig("NextUs", "UDINT"),
)


def axis_signals(axis: str, members: tuple[Sig, ...]) -> tuple[Sig, ...]:
    """The signals of ``axis`` ("x" or "y") for one axis's ``members``
    (:data:`REGISTERS` or :data:`RAMP_REGISTERS`), in their order: each name
    with the axis letter before it (``XEnable``, ``XFromHz``, ...)."""
    return tuple(Sig(axis.upper() + m.name, m.iec_type) for m in members)


#: Both axes' ramp signals, which the network master carries in its records.
RAMP_OUTPUTS = axis_signals("x", RAMP_REGISTERS) + axis_signals("y", RAMP_REGISTERS)

#: The PLC outputs that drive the plant besides the axes: the gripper (TRUE =
#: closed) and the tray drive, in the order Gantry.apply takes them.
PLANT_AUX_OUTPUTS = (Sig("Gripper", "BOOL"), Sig("TrayAdvance", "BOOL"))
#: Every PLC output that drives the plant.
PLANT_OUTPUTS = axis_signals("x", REGISTERS) + axis_signals("y", REGISTERS) + PLANT_AUX_OUTPUTS

#: The PLC inputs the plant provides, in the order the plant returns them:
#: the safety chain, the tray, the pulse outputs' feedback and the encoders
#: (counts since power-up, signed; 0 on an axis without one).
PLANT_INPUTS = (
    Sig("EStopOk", "BOOL"),
    Sig("XLimitOk", "BOOL"),
    Sig("YLimitOk", "BOOL"),
    Sig("TrayDone", "BOOL"),
    Sig("XRunning", "BOOL"),
    Sig("YRunning", "BOOL"),
    Sig("XCount", "UDINT"),
    Sig("YCount", "UDINT"),
    Sig("XEncoder", "DINT"),
    Sig("YEncoder", "DINT"),
)

#: The push buttons of the operator script, then the rows it requests.
BUTTONS = (Sig("Start", "BOOL"), Sig("Stop", "BOOL"), Sig("Reset", "BOOL"))
ROWS_REQUEST = Sig("RowsRequest", "INT")
OPERATOR_INPUTS = BUTTONS + (ROWS_REQUEST,)

#: The sequence outputs the recorder notes at every change, in its tuple's order.
RECORDER_KEYS = (
    Sig("MoveId", "INT"),
    Sig("SectionNo", "INT"),
    Sig("RowNo", "INT"),
    Sig("Fault", "BOOL"),
    Sig("ErrorID", "WORD"),
    Sig("SeqBusy", "BOOL"),
    Sig("SeqDone", "BOOL"),
    Sig("Gripper", "BOOL"),
    Sig("TrayAdvance", "BOOL"),
)

#: Everything the scan loop writes, and everything it reads, each signal once:
#: the order of the places the C scan loop is given (runner/csim/loop.h).
LOOP_INPUTS = OPERATOR_INPUTS + PLANT_INPUTS
LOOP_OUTPUTS = PLANT_OUTPUTS + tuple(s for s in RECORDER_KEYS if s not in PLANT_OUTPUTS)


def names(signals) -> tuple[str, ...]:
    return tuple(s.name for s in signals)


def check_required(iomap) -> None:
    """Raise PickarmError naming the first signal the runner needs but the
    I/O map (:class:`runner.backends.iomap.IoMap`) lacks or has on the wrong
    side (input vs output)."""
    for signals, want_input in ((LOOP_INPUTS, True), (LOOP_OUTPUTS, False)):
        for name in names(signals):
            if name not in iomap:
                raise PickarmError(f"{iomap.source}: signal {name} missing from PROGRAM SoftPlc")
            if iomap[name].is_input != want_input:
                side = "an input (%I)" if want_input else "an output (%Q)"
                raise PickarmError(f"{iomap.source}:{iomap[name].line}: {name} must be {side}")
