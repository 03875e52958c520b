"""The compiled module of the engine and running it.

:func:`runner.backends.engine.program.compile_module` turns the parsed ST into
one :class:`ModuleRecord`: the Python source of every POU (a class ``C_<NAME>``
and a body ``B_<NAME>(s)`` per FUNCTION_BLOCK and PROGRAM, ``S_<NAME>`` per
STRUCT, ``F_<NAME>(...)`` per FUNCTION, the generated tables' functions among
them), the ST file:line of each line, and the PROGRAM's interface.  The record
holds plain values and a code object only, so that
:mod:`runner.backends.engine.module_cache` can keep it, and a warm start runs
it without blark, the compiler or numpy.  :func:`instantiate` executes it with
the runtime's helpers and the native FBs (``stdlib.py``) of a fresh clock.
"""

from __future__ import annotations

import traceback
from array import array
from collections.abc import Callable
from dataclasses import dataclass
from types import CodeType

from runner.backends.engine import runtime, stdlib

MODULE_NAME = "<pickarm-engine>"


@dataclass(frozen=True)
class IoPoint:
    """One located variable of the PROGRAM: the runner's signal."""

    name: str  # as declared, e.g. "XCount"
    address: str  # "%ID1"
    type: str  # "UDINT"
    direction: str  # "input" (%I), "output" (%Q) or "memory" (%M)


@dataclass(frozen=True)
class ModuleRecord:
    """The compiled program, as the module cache keeps it."""

    program_name: str  # as declared, e.g. "SoftPlc"
    program_key: str  # upper-cased: the module's C_<KEY> and B_<KEY>
    program_file: str  # where the PROGRAM is declared (for run-time faults)
    hand_written: tuple[str, ...]  # the files blark parsed, by path as given
    io: tuple[IoPoint, ...]
    source: str
    origins: tuple[str | None, ...]  # the ST file:line of each line of source
    code: CodeType  # compile(source, MODULE_NAME, "exec")
    #: the native program (runner.backends.engine.cemit): its C source, or
    #: "" with the reason the emitter refused it
    c_source: str = ""
    c_refusal: str = "not compiled to C"
    c_sites: tuple[str, ...] = ()
    c_layout: tuple = ()
    c_program: str = ""


@dataclass
class CompiledProgram:
    name: str  # the PROGRAM's name as declared
    file: str  # the file declaring it
    instance: object
    body: Callable[[object], None]  # B_<PROGRAM>, called with the instance once per scan
    clock: stdlib.Clock
    io: dict[str, IoPoint]
    source: str
    origins: tuple[str | None, ...]

    def st_location(self, tb) -> str | None:
        """The ST file:line of the innermost generated frame of a traceback."""
        where = None
        for frame, lineno in traceback.walk_tb(tb):
            if frame.f_code.co_filename == MODULE_NAME and 0 < lineno <= len(self.origins):
                where = self.origins[lineno - 1] or where
        return where


def instantiate(record: ModuleRecord) -> CompiledProgram:
    """Execute the record's module and return a fresh instance of its PROGRAM."""
    namespace: dict = dict(runtime.NAMESPACE)
    namespace["_F32"] = array("f", [0.0])  # this module's own rounding cell
    clock = stdlib.Clock()
    for name, (cls, body) in stdlib.native_blocks(clock).items():
        namespace[f"C_{name}"] = cls
        namespace[f"B_{name}"] = body
    exec(record.code, namespace)
    key = record.program_key
    return CompiledProgram(
        record.program_name,
        record.program_file,
        namespace[f"C_{key}"](),
        namespace[f"B_{key}"],
        clock,
        {p.name: p for p in record.io},
        record.source,
        record.origins,
    )
