"""The engine's scan for C code: the C scan loop (:mod:`runner.sim.c_loop`)
runs the pulse outputs, the plant and the recorder, and calls the program in
Python once a scan.

What :meth:`runner.backends.engine.EngineBackend.native_scan` gives has the
shape of the matiec backend's :class:`runner.backends.matiec.backend.NativeScan`:
the address of ``void scan(void)`` (a ctypes callback), the addresses of an
input and an output image, and where each located variable of the PROGRAM sits
in them.  The images are packed C values, one after the other (``struct``'s
``=`` layout, the C types the C loop reads and writes: BOOL one byte, INT two,
DINT, UDINT and REAL four).  One scan of the callback is generated Python,
compiled once: the whole input image unpacked into the instance in one step,
PLC time set as :meth:`~runner.backends.engine.EngineBackend.scan` sets it,
the body, the outputs packed in one step.  A fault cannot cross the C frames:
it is kept, the callback does nothing from then on, and the backend raises it
when C hands the images back (``image_written``), as its own scan would.
"""

from __future__ import annotations

import ctypes
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from codegen.errors import PickarmError
from runner.backends.engine.module import IoPoint
from runner.backends.engine.values import NS

#: struct codes of the IEC types a located variable may have in an image.
IMAGE_CODES = {
    "BOOL": "?",
    "SINT": "b",
    "USINT": "B",
    "BYTE": "B",
    "INT": "h",
    "UINT": "H",
    "WORD": "H",
    "DINT": "i",
    "UDINT": "I",
    "DWORD": "I",
    "LINT": "q",
    "ULINT": "Q",
    "LWORD": "Q",
    "REAL": "f",
    "LREAL": "d",
}

_SCAN = ctypes.CFUNCTYPE(None)


@dataclass
class EngineNativeScan:
    """What C code needs to run the engine's scans (the attributes the C scan
    loop reads of :class:`runner.backends.matiec.backend.NativeScan`)."""

    scan: int  # address of the ctypes callback ``void scan(void)``
    inputs: int  # address of the input image
    outputs: int  # address of the output image
    #: signal name -> (in the input image?, byte offset in its image, IEC type)
    signals: dict[str, tuple[bool, int, str]]
    image_written: Callable[[], None]
    library: Any  # what keeps the callback and the images alive
    #: True once a scan raised (the error is kept until ``image_written``)
    faulted: Callable[[], bool] = lambda: False


class _Images:
    """The two images, their layouts and the compiled callback."""

    def __init__(self, io: dict[str, IoPoint]) -> None:
        self.inputs = [p for p in io.values() if p.direction == "input"]
        self.outputs = [p for p in io.values() if p.direction == "output"]
        for p in self.inputs + self.outputs:
            if p.type not in IMAGE_CODES:
                raise PickarmError(
                    f"the C scan loop takes no located {p.type} ({p.name} {p.address})"
                )
        self.in_struct = struct.Struct("=" + "".join(IMAGE_CODES[p.type] for p in self.inputs))
        self.out_struct = struct.Struct("=" + "".join(IMAGE_CODES[p.type] for p in self.outputs))
        # at least one byte each: C is given a valid address either way
        self.in_image = (ctypes.c_uint8 * max(1, self.in_struct.size))()
        self.out_image = (ctypes.c_uint8 * max(1, self.out_struct.size))()
        self.signals: dict[str, tuple[bool, int, str]] = {}
        for points, is_input in ((self.inputs, True), (self.outputs, False)):
            offset = 0
            for p in points:
                self.signals[p.name] = (is_input, offset, p.type)
                offset += struct.calcsize("=" + IMAGE_CODES[p.type])


def _targets(points: list[IoPoint]) -> str:
    return "".join(f"s.{p.name.upper()}, " for p in points)


def scan_source(images: _Images) -> str:
    """The Python of one scan called from C (see the module's docstring)."""
    lines = ["def scan():", "    if fault:", "        return", "    try:"]
    if images.inputs:
        lines.append(f"        {_targets(images.inputs)}= unpack_in(in_image)")
    lines += [
        "        k = ticks[0]",
        "        clock.now = divmod(k * tick_ns, NS)",  # values.time_from_ns, inline
        "        body(s)",
    ]
    if images.outputs:
        lines.append(f"        pack_out(out_image, 0, {_targets(images.outputs)})")
    lines += [
        "        ticks[0] = k + 1",
        "    except BaseException as exc:  # nothing may cross the C frames: kept",
        "        fault.append(exc)",
    ]
    return "\n".join(lines) + "\n"


def native_scan(backend, program) -> EngineNativeScan:
    """The loaded ``program``'s scan for C, the images holding the instance's
    inputs and outputs as they are now, PLC time going on from the backend's
    (``scans``, ``tick_ns``).  When C is done, the backend is told how many
    scans ran (``resume_at``) and a kept fault becomes the error its own scan
    raises (``raise_fault``)."""
    images = _Images(program.io)
    s = program.instance
    in_values = [getattr(s, p.name.upper()) for p in images.inputs]
    out_values = [getattr(s, p.name.upper()) for p in images.outputs]
    if images.inputs:
        images.in_struct.pack_into(images.in_image, 0, *in_values)
    if images.outputs:
        images.out_struct.pack_into(images.out_image, 0, *out_values)
    fault: list[BaseException] = []
    ticks = [backend.scans]
    namespace: dict[str, Any] = {
        "fault": fault,
        "unpack_in": images.in_struct.unpack_from,
        "pack_out": images.out_struct.pack_into,
        "in_image": images.in_image,
        "out_image": images.out_image,
        "s": s,
        "body": program.body,
        "clock": program.clock,
        "ticks": ticks,
        "tick_ns": backend.tick_ns,
        "NS": NS,
    }
    exec(compile(scan_source(images), "<pickarm-engine native scan>", "exec"), namespace)
    callback = _SCAN(namespace["scan"])

    def image_written() -> None:
        """C is done with the images: the scans it ran counted, its last inputs
        into the instance, and a fault kept during its scans raised."""
        backend.resume_at(ticks[0])
        if images.inputs:
            for p, value in zip(
                images.inputs, images.in_struct.unpack_from(images.in_image), strict=True
            ):
                setattr(s, p.name.upper(), value)
        if fault:
            exc = fault.pop()
            fault.clear()
            backend.raise_fault(exc)

    address = ctypes.cast(callback, ctypes.c_void_p).value
    assert address is not None  # a ctypes callback has its address
    return EngineNativeScan(
        address,
        ctypes.addressof(images.in_image),
        ctypes.addressof(images.out_image),
        images.signals,
        image_written,
        (callback, images, namespace),
        lambda: bool(fault),
    )
