"""The embedded engine behind the :class:`runner.backends.base.PlcBackend` interface.

Scan semantics are matiec's runtime's (docs/architecture.md): the input image
is written, the program runs once at the current PLC time (0 on the first
scan), then PLC time advances by the task interval.  Time is kept as a whole
number of nanosecond ticks so that it never drifts.
"""

from __future__ import annotations

import ctypes
import os
import struct
import time as _time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from codegen.errors import PickarmError
from codegen.files import MAX_SOURCE_BYTES, read_input_text
from runner.backends.base import PlcBackend, Value
from runner.backends.engine import module_cache
from runner.backends.engine.image import InputWriter, coerce, output_reader
from runner.backends.engine.module import (
    CompiledProgram,
    IoPoint,
    ModuleRecord,
    instantiate,
)
from runner.backends.engine.native import IMAGE_CODES, EngineNativeScan, native_scan
from runner.backends.engine.runtime import ScanFault
from runner.backends.engine.values import time_from_ns

if TYPE_CHECKING:
    from runner.backends.engine.native_lib import NativeProgram


def read_texts(sources: list[Path]) -> list[tuple[str, str]]:
    """``(path, text)`` of every source, as given."""
    return [(str(path), read_input_text(Path(path), MAX_SOURCE_BYTES)) for path in sources]


def split_sources(texts: list[tuple[str, str]]) -> tuple[list, list[tuple[str, str]]]:
    """Generated tables (:mod:`codegen.st.read`) as tables, the rest as
    ``(path, text)`` for blark."""
    # start-up: the tables' reader (and blark, which tables.py imports with the
    # compiler) only where the module cache misses
    from codegen.st.read import read_tables
    from runner.backends.engine.tables import is_generated_table_file

    tables, hand_written = [], []
    for path, text in texts:
        if is_generated_table_file(Path(path), text):
            tables.append((path, read_tables(text, path)))
        else:
            hand_written.append((path, text))
    return tables, hand_written


def read_sources(sources: list[Path]) -> tuple[list, list[tuple[str, str]]]:
    """Read every source: generated tables as tables, the rest as ``(path, text)``."""
    return split_sources(read_texts(sources))


def load_sources(sources: list[Path]) -> tuple[list, list, dict[str, bool]]:
    """Parse every source: blark (cached; what the cache misses is parsed in
    one go, see :mod:`runner.backends.engine.parse`) for hand-written ST,
    :mod:`codegen.st.read` for generated tables.  Returns the units, the
    tables and, per file, whether the parse came from the cache."""
    return _parse(read_texts(sources))


def _parse(texts: list[tuple[str, str]]) -> tuple[list, list, dict[str, bool]]:
    # start-up: blark and the compiler only where the module cache misses
    from runner.backends.engine.declarations import SourceUnit
    from runner.backends.engine.parse import parse_files

    tables, hand_written = split_sources(texts)
    units, cached = [], {}
    for (name, _), (source, hit) in zip(hand_written, parse_files(hand_written)):
        cached[name] = hit
        units.append(SourceUnit(name, list(source.items)))
    return units, tables, cached


def compiled_module(sources: list[Path]) -> tuple[ModuleRecord, bool, dict[str, bool]]:
    """The compiled module of ``sources``: from the module cache
    (:mod:`runner.backends.engine.module_cache`), else parsed, compiled and
    stored.  Returns it, whether it came from the module cache and, per
    hand-written file, whether its parse came from a cache (every file does
    when the module did)."""
    texts = read_texts(sources)
    key = module_cache.module_key(texts)
    record = module_cache.load(key)
    if record is not None:
        return record, True, dict.fromkeys(record.hand_written, True)
    # start-up: the compiler (and blark) only where the module cache misses
    from runner.backends.engine.program import compile_module

    units, tables, cached = _parse(texts)
    record = compile_module(units, tables)
    module_cache.store(key, record)
    return record, False, cached


#: The environment variable that chooses the engine's program: ``native``
#: (the C program, an error where it cannot be built), ``python`` (the Python
#: program) or ``auto`` (the default: native where the emitter accepts the
#: program and a C compiler is present, else Python).
PROGRAM_ENV = "PICKARM_ENGINE_PROGRAM"
PROGRAMS = ("auto", "native", "python")


def program_choice(choice: str | None = None) -> str:
    """The program choice: ``choice`` when given, else :data:`PROGRAM_ENV`, else auto."""
    value = choice if choice is not None else os.environ.get(PROGRAM_ENV) or "auto"
    if value not in PROGRAMS:
        raise PickarmError(
            f"engine program {value!r}: choose from {', '.join(PROGRAMS)} ({PROGRAM_ENV})"
        )
    return value


class EngineBackend(PlcBackend):
    """A soft PLC of blark-parsed ST, compiled to C (the native program,
    :mod:`runner.backends.engine.cemit`) or to Python source (the fallback)."""

    name = "engine"

    def __init__(self, program: str | None = None) -> None:
        self.program_choice = program_choice(program)
        #: "native" or "python" once loaded: which program runs the scans
        self.program_kind = ""
        #: why the native program does not run ("" when it does)
        self.native_reason = ""
        self._native: NativeProgram | None = None
        self._program: CompiledProgram | None = None
        self._tick_ns = 0
        self._ticks = 0
        self.load_seconds = 0.0
        self.cache_hits: dict[str, bool] = {}
        self.module_cached = False  # the compiled module came from its cache
        # the process image, once loaded
        self._write: Callable[[dict[str, Value]], None] = _not_loaded
        self._read: Callable[[], dict[str, Value]] = _not_loaded

    def choose_program(self, choice: str) -> None:
        """Which program the next :meth:`load` runs (:data:`PROGRAMS`)."""
        self.program_choice = program_choice(choice)

    # -- PlcBackend ------------------------------------------------------------

    def load(self, sources: list[Path], scan_time_s: float) -> None:
        if not scan_time_s > 0:
            raise PickarmError(f"scan time must be > 0, got {scan_time_s}")
        tick_ns = round(scan_time_s * 1e9)
        if tick_ns <= 0:
            raise PickarmError(f"scan time {scan_time_s} s is below one nanosecond")
        start = _time.perf_counter()
        record, self.module_cached, self.cache_hits = compiled_module(sources)
        program = self._program = instantiate(record)
        io = program.io
        self._write = InputWriter(
            program.instance,
            {n: p for n, p in io.items() if p.direction == "input"},
            io,
            program.name,
        )
        self._read = output_reader(
            program.instance, {n: p for n, p in io.items() if p.direction == "output"}
        )
        self._tick_ns = tick_ns
        self._ticks = 0
        self._load_native(record)
        self.load_seconds = _time.perf_counter() - start

    def _load_native(self, record: ModuleRecord) -> None:
        """The native program of ``record`` when chosen and possible; the
        reason it is not otherwise (``native`` makes that an error)."""
        if self._native is not None:
            self._native.close()
        self._native = None
        self.program_kind = "python"
        if self.program_choice == "python":
            self.native_reason = f"{PROGRAM_ENV}=python"
            return
        reason = record.c_refusal
        if not reason:
            from runner.backends.engine import native_lib

            try:
                lib = native_lib.load(native_lib.build(record.c_source))
                self._native = native_lib.NativeProgram(lib, record, self._tick_ns)
            except PickarmError as exc:
                reason = str(exc)
        if self._native is None:
            if self.program_choice == "native":
                raise PickarmError(f"engine: no native program: {reason}")
            self.native_reason = reason
            return
        self.program_kind = "native"
        self.native_reason = ""
        io = self._loaded().io
        self._in_points = {n: p for n, p in io.items() if p.direction == "input"}
        self._signals = image_signals(io)
        self._in_buffer = (ctypes.c_uint8 * max(1, _image_size(io, "input"))).from_address(
            self._native.inputs
        )
        out_points = [p for p in io.values() if p.direction == "output"]
        self._out_names = [p.name for p in out_points]
        self._out_struct = struct.Struct("=" + "".join(IMAGE_CODES[p.type] for p in out_points))
        self._out_buffer = (ctypes.c_uint8 * max(1, self._out_struct.size)).from_address(
            self._native.outputs
        )
        self._in_structs = {
            name: struct.Struct("=" + IMAGE_CODES[p.type]) for name, p in self._in_points.items()
        }

    def write_inputs(self, values: dict[str, Value]) -> None:
        native = self._native
        if native is None:
            self._write(values)
            return
        points, signals, structs, buffer = (
            self._in_points,
            self._signals,
            self._in_structs,
            self._in_buffer,
        )
        for name, value in values.items():
            point = points.get(name)
            if point is None:
                self._write({name: value})  # the Python writer's error for a wrong name
                continue
            structs[name].pack_into(buffer, signals[name][1], coerce(point, value))

    def scan(self) -> None:
        native = self._native
        if native is not None:
            native.scan()
            return
        program = self._program
        if program is None:
            _not_loaded()
        program.clock.now = time_from_ns(self._ticks * self._tick_ns)
        try:
            program.body(program.instance)
        except BaseException as exc:
            self.raise_fault(exc)
        self._ticks += 1

    def read_outputs(self) -> dict[str, Value]:
        native = self._native
        if native is None:
            return self._read()
        # the instance's outputs as they are now (after a fault too), as the Python program's
        native.lib.pk_write_outputs(native.state)
        return dict(zip(self._out_names, self._out_struct.unpack_from(self._out_buffer)))

    # -- beyond the interface ---------------------------------------------------

    def raise_fault(self, exc: BaseException) -> NoReturn:
        """Raise what a scan that raised ``exc`` raises: a Python error of the
        program's arithmetic as the ScanFault of its ST line, anything else as it is."""
        if not isinstance(exc, ScanFault) and isinstance(
            exc, (ArithmeticError, RecursionError, ValueError, TypeError, IndexError)
        ):
            program = self._loaded()
            where = program.st_location(exc.__traceback__) or program.file
            raise ScanFault(f"{where}: run-time fault: {exc}") from None
        raise exc

    def resume_at(self, scans: int) -> None:
        """Go on from scan ``scans``: C code ran the scans before it (``native_scan``)."""
        self._ticks = scans
        if self._native is not None:
            self._native.scans = scans

    @property
    def tick_ns(self) -> int:
        """The task interval in nanoseconds."""
        return self._tick_ns

    def native_scan(self) -> EngineNativeScan:
        """The loaded program's scan for C code: the native program's own
        ``void scan(void)`` (its state selected), or the Python program's
        behind a ctypes callback (:mod:`runner.backends.engine.native`)."""
        program = self._loaded()
        native = self._native
        if native is None:
            return native_scan(self, program)
        native.select()

        def image_written() -> None:
            """C is done: its last inputs into the instance (as the Python
            program's callback leaves them), a kept fault raised."""
            native.lib.pk_read_inputs(native.state)
            native.raise_fault()

        assert native.scan_address is not None  # a loaded library has its scan
        return EngineNativeScan(
            native.scan_address,
            native.inputs,
            native.outputs,
            dict(self._signals),
            image_written,
            native,
            native.faulted,
        )

    @property
    def io_map(self) -> dict[str, IoPoint]:
        """Signal name -> (address, IEC type, direction) of the loaded PROGRAM."""
        return dict(self._loaded().io)

    @property
    def time_s(self) -> float:
        """PLC time of the next scan."""
        return self.scans * self._tick_ns / 1e9

    @property
    def scans(self) -> int:
        if self._native is not None:
            return self._native.scans
        return self._ticks

    def read(self, path: str):
        """Any variable of the program instance by dotted ST path (for tests and
        diagnostics), e.g. ``"Seq.State"``; ``[i]`` indexes from 0, not from the ST bound.
        Of the native program, an array is a list and a structure its ctypes mirror."""
        obj = self.instance
        for part in filter(None, path.split(".")):
            name, _, index = part.partition("[")
            obj = getattr(obj, name.upper())
            if isinstance(obj, ctypes._Pointer):
                obj = obj.contents
            if index:
                obj = obj[int(index.rstrip("]"))]
        return _plain(obj)

    @property
    def instance(self):
        """The program instance: the Python program's object, or the native
        program's ctypes mirror of its C struct."""
        if self._native is not None:
            return self._native.instance
        return self._loaded().instance

    def write(self, path: str, value) -> None:
        """Set any variable of the program instance by dotted ST path (tests and
        diagnostics); the value is stored as given, so give it the right type."""
        parts = path.split(".")
        obj = self.read(".".join(parts[:-1])) if len(parts) > 1 else self.instance
        setattr(obj, parts[-1].upper(), value)

    def _loaded(self) -> CompiledProgram:
        program = self._program
        if program is None:
            _not_loaded()
        return program


def _plain(value):
    """An array or a TIME of the native program's instance as the Python program holds it."""
    if isinstance(value, ctypes.Array):
        return [_plain(v) for v in value]
    if getattr(type(value), "_fields_", None) == [("s", ctypes.c_int64), ("ns", ctypes.c_int64)]:
        return (value.s, value.ns)  # a TIME, the Python program's pair
    return value


def image_signals(io: dict[str, IoPoint]) -> dict[str, tuple[bool, int, str]]:
    """Signal name -> (in the input image?, byte offset, IEC type): the images'
    packed layout (:mod:`runner.backends.engine.native`)."""
    signals = {}
    offsets = {"input": 0, "output": 0}
    for p in io.values():
        if p.direction in offsets:
            signals[p.name] = (p.direction == "input", offsets[p.direction], p.type)
            offsets[p.direction] += struct.calcsize("=" + IMAGE_CODES[p.type])
    return signals


def _image_size(io: dict[str, IoPoint], direction: str) -> int:
    return sum(
        struct.calcsize("=" + IMAGE_CODES[p.type]) for p in io.values() if p.direction == direction
    )


def _not_loaded(*_args) -> NoReturn:
    raise PickarmError("engine: no program loaded (call load first)")
