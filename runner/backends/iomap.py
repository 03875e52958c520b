"""The soft PLC's process image: the located variables of PROGRAM ``SoftPlc``.

``plc/softplc/softplc.st`` is the single source of the I/O map (signal name,
IEC address, IEC type); both backends and the plant read it here instead of
keeping a copy.  Which signals the runner needs is :mod:`runner.signals`'s
business (:func:`runner.signals.check_required`).  The reader understands exactly the declaration form the
program uses, one per line::

    XCount AT %ID1 : UDINT;   (* comment *)
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from pathlib import Path

from codegen.errors import PickarmError
from codegen.files import MAX_SOURCE_BYTES, read_input_text
from codegen.st.comments import blank_comments

#: IEC types allowed per address size letter (X bit, B byte, W word, D double word).
_TYPES_BY_SIZE = {
    "X": {"BOOL"},
    "B": {"BYTE", "SINT", "USINT"},
    "W": {"INT", "UINT", "WORD"},
    "D": {"DINT", "UDINT", "DWORD", "REAL"},
    "L": {"LINT", "ULINT", "LWORD", "LREAL"},
}


def _program_re(program: str) -> re.Pattern:
    return re.compile(rf"\bPROGRAM\s+{re.escape(program)}\b(.*?)\bEND_PROGRAM\b", re.S | re.I)


_LOCATED = re.compile(
    r"\b([A-Za-z][A-Za-z0-9_]*)\s+AT\s+%([IQM])([XBWDL]?)(\d+(?:\.\d+)*)\s*:\s*([A-Za-z]+)\s*(?::=[^;]*)?;",
    re.I,
)


@dataclass(frozen=True)
class Signal:
    """One located variable of the process image."""

    name: str
    area: str  # "I" input, "Q" output, "M" memory
    size: str  # "X", "B", "W", "D" or "L"
    index: tuple[int, ...]
    iec_type: str  # upper case, e.g. "BOOL", "UDINT", "REAL"
    line: int  # line number in the source, for messages

    @property
    def address(self) -> str:
        return f"%{self.area}{self.size}{'.'.join(map(str, self.index))}"

    @property
    def is_input(self) -> bool:
        return self.area == "I"

    @property
    def is_output(self) -> bool:
        return self.area == "Q"


@dataclass(frozen=True)
class IoMap:
    """The process image of PROGRAM SoftPlc, in declaration order."""

    signals: tuple[Signal, ...]
    source: str

    def __getitem__(self, name: str) -> Signal:
        for s in self.signals:
            if s.name == name:
                return s
        raise KeyError(name)

    def __contains__(self, name: str) -> bool:
        return any(s.name == name for s in self.signals)

    @property
    def inputs(self) -> tuple[Signal, ...]:
        return tuple(s for s in self.signals if s.is_input)

    @property
    def outputs(self) -> tuple[Signal, ...]:
        return tuple(s for s in self.signals if s.is_output)

    def names(self) -> list[str]:
        return [s.name for s in self.signals]


def parse_iomap(text: str, source: str = "softplc.st", program: str = "SoftPlc") -> IoMap:
    """Read the located variables of PROGRAM ``program`` (SoftPlc; the OpenPLC
    resource's OpenPlcNet, run on pickarm's backends by the tests of its
    timing) from ST ``text``.

    Raises PickarmError (naming ``source`` and the line) when there is no
    PROGRAM SoftPlc, no located variable, an address size that does not fit the
    type, or a name or address declared twice.
    """
    try:
        return IoMap(_signals(text, program), source)
    except _Refused as exc:
        raise PickarmError(f"{source}{exc}") from None


class _Refused(Exception):
    """What :func:`_signals` refuses, the message after the source's name."""


@functools.lru_cache(maxsize=16)
def _signals(text: str, program: str) -> tuple[Signal, ...]:
    """The signals of :func:`parse_iomap`, memoised by the text (the records
    are frozen): a simulation reads the map before it builds the program, and
    the backend reads it again from its sources, the same text."""
    clean = blank_comments(text)  # line numbers kept
    name = program
    found = _program_re(name).search(clean)
    if found is None:
        raise _Refused(f": no PROGRAM {name}")
    offset = clean.count("\n", 0, found.start(1))
    signals: list[Signal] = []
    names: set[str] = set()
    addresses: set[str] = set()
    for m in _LOCATED.finditer(found.group(1)):
        name, area, size, index, iec_type = m.groups()
        line = offset + found.group(1).count("\n", 0, m.start()) + 1
        size = (size or "X").upper()
        iec_type = iec_type.upper()
        if iec_type not in _TYPES_BY_SIZE[size]:
            raise _Refused(f":{line}: {name} AT %{area}{size}{index} cannot hold {iec_type}")
        signal = Signal(
            name, area.upper(), size, tuple(int(i) for i in index.split(".")), iec_type, line
        )
        if name.lower() in names:
            raise _Refused(f":{line}: signal {name} declared twice")
        if signal.address in addresses:
            raise _Refused(f":{line}: address {signal.address} used twice")
        names.add(name.lower())
        addresses.add(signal.address)
        signals.append(signal)
    if not signals:
        raise _Refused(f": PROGRAM {name} declares no located variables")
    return tuple(signals)


def read_iomap(path: str | Path) -> IoMap:
    """The I/O map of the soft-PLC program at ``path`` (plc/softplc/softplc.st)."""

    path = Path(path)
    return parse_iomap(read_input_text(path, MAX_SOURCE_BYTES), str(path))
