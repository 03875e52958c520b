"""The engine's native program: the C of :mod:`.cemit` built and loaded.

The C source a :class:`~runner.backends.engine.module.ModuleRecord` holds is
built with the system's C compiler (``$CC`` or gcc, :func:`codegen.cc.find_cc`)
into a shared library by :func:`codegen.cc.build_library`, the builder of
pickarm's own C: cached in the ``engine-c`` cache under a key of the source,
the compiler's identity and the flags, an entry verified against its
manifest before it is loaded and rebuilt when it does not verify.

A loaded library holds one program; each :class:`NativeProgram` owns one
state of it (the instance, the two images, the scan count and a fault),
allocated by C (``pk_new``).  ``void scan(void)`` runs the state selected
last (``pk_select``): the C scan loop is handed that function itself, and the
Python loop calls it through ctypes.  The instance is read through ctypes
mirrors of the C structs, built from the record's layout.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import tempfile
import threading
from pathlib import Path
from typing import Any

from codegen.cc import CLibrary, build_library, open_library
from codegen.errors import PickarmError
from runner import notice
from runner.backends.engine.runtime import (
    FAULT_DIVISION,
    FAULT_INDEX,
    FAULT_TIME_DIVISION,
    ScanFault,
)

#: gcc flags of the program library: IEEE semantics (no fast math, no fused
#: multiply-add), wrapping signed arithmetic, hidden symbols but the API.
CFLAGS = (
    "-O2",
    "-fPIC",
    "-shared",
    "-fwrapv",
    "-ffp-contract=off",
    "-fno-strict-aliasing",
    "-fvisibility=hidden",
    "-Werror=implicit-function-declaration",
    "-Wno-unused-label",
    "-Wno-unused-variable",
    "-Wno-unused-but-set-variable",
    "-Wno-unused-function",
)
LDFLAGS = ("-Wl,--no-undefined", "-lm")

CACHE = "engine-c"
#: Bump when the build steps change meaning.
BUILD_VERSION = 1
LIBRARY_FILE = "libpkengine.so"

_SCALARS = {
    "BOOL": ctypes.c_bool,
    "SINT": ctypes.c_int8,
    "INT": ctypes.c_int16,
    "DINT": ctypes.c_int32,
    "LINT": ctypes.c_int64,
    "USINT": ctypes.c_uint8,
    "UINT": ctypes.c_uint16,
    "UDINT": ctypes.c_uint32,
    "BYTE": ctypes.c_uint8,
    "WORD": ctypes.c_uint16,
    "DWORD": ctypes.c_uint32,
    "REAL": ctypes.c_float,
    "LREAL": ctypes.c_double,
    "E": ctypes.c_int32,
}


class PkTime(ctypes.Structure):
    """cemit's ``pk_time``: a TIME as matiec's IEC_TIMESPEC (the Python program's pair)."""

    _fields_ = [("s", ctypes.c_int64), ("ns", ctypes.c_int64)]


_SCALARS["TIME"] = PkTime

#: ``scan`` runs the state selected last: held from the selection to the scan's end.
_SCANNING = threading.Lock()

#: Libraries loaded in this process, by path: one per program.
_LOADED: dict[str, ctypes.CDLL] = {}


def cache_dir() -> Path:
    """The folder of the built programs (:mod:`codegen.cache`'s ``engine-c``)."""
    from codegen import cache

    return cache.cache_dir(CACHE)


def library(source_path: Path) -> CLibrary:
    return CLibrary(
        cache=CACHE,
        label="the engine's C program",
        version=BUILD_VERSION,
        sources=(source_path,),
        headers=(),
        cflags=CFLAGS,
        ldflags=LDFLAGS,
        library_file=LIBRARY_FILE,
    )


def _announce(root: Path):
    return notice.step(
        "compiling the PLC program to machine code with gcc",
        root,
        delay=1.0,
        once_for="program",
    )


def build(source: str, root: Path | None = None) -> Path:
    """The built library of ``source`` (from the cache when sound)."""
    digest = hashlib.sha256(source.encode()).hexdigest()[:24]
    with tempfile.TemporaryDirectory(prefix="pickarm-engine-c-") as tmp:
        path = Path(tmp) / f"program_{digest}.c"
        path.write_text(source, encoding="utf-8")
        built = build_library(library(path), "the engine's native program", root, _announce)
        if built.is_relative_to(Path(tmp)):  # pragma: no cover - build_library never builds here
            raise PickarmError("engine: the C program was built in a temporary folder")
        return built


def load(path: Path) -> ctypes.CDLL:
    key = str(path)
    lib = _LOADED.get(key)
    if lib is not None:
        return lib
    lib = open_library(path)
    p = ctypes.c_void_p
    for name, restype, argtypes in (
        ("pk_new", p, []),
        ("pk_delete", None, [p]),
        ("pk_select", None, [p]),
        ("pk_instance", p, [p]),
        ("pk_inputs", p, [p]),
        ("pk_outputs", p, [p]),
        ("pk_scans", ctypes.c_int64, [p]),
        ("pk_set_scans", None, [p, ctypes.c_int64]),
        ("pk_faulted", ctypes.c_int, [p]),
        ("pk_fault_kind", ctypes.c_int, [p]),
        ("pk_fault_of", ctypes.c_int, [p, ctypes.POINTER(ctypes.c_int64)]),
        ("pk_sizeof_instance", ctypes.c_size_t, []),
        ("pk_set_tick", None, [p, ctypes.c_int64]),
        ("pk_write_outputs", None, [p]),
        ("pk_read_inputs", None, [p]),
        ("scan", None, []),
    ):
        function = getattr(lib, name)
        function.restype = restype
        function.argtypes = argtypes
    _LOADED[key] = lib
    return lib


def mirrors(layout) -> dict[str, Any]:
    """ctypes Structures of the C structs, by name (fields in C order)."""
    built: dict[str, Any] = {}
    specs = dict(layout)

    def spec_type(spec: str):
        if spec.startswith("["):
            n, rest = spec[1:].split("]", 1)
            return spec_type(rest) * int(n)
        if spec.startswith("*"):
            return ctypes.POINTER(spec_type(spec[1:]))
        if spec in _SCALARS:
            return _SCALARS[spec]
        return struct_type(spec)

    def struct_type(name: str):
        if name not in built:
            cls: Any = type(name, (ctypes.Structure,), {})
            built[name] = cls
            cls._fields_ = [(key, spec_type(spec)) for key, spec in specs[name]]
        return built[name]

    for name in specs:
        struct_type(name)
    return built


def snapshot(obj) -> Any:
    """Every value under a mirrored instance, as nested tuples in the shape
    of bench/engine_replay.py's snapshot of the Python instance (an in-out
    reference followed, its own storage left out)."""
    if isinstance(obj, ctypes.Array):
        return tuple(snapshot(v) for v in obj)
    if isinstance(obj, PkTime):
        return (obj.s, obj.ns)
    if isinstance(obj, ctypes.Structure):
        values = []
        for name, _ in obj._fields_:  # type: ignore[misc]
            if name.startswith("pk_"):
                continue
            value = getattr(obj, name)
            if isinstance(value, ctypes._Pointer):
                value = value.contents
            values.append(snapshot(value))
        return tuple(values)
    return obj


class NativeProgram:
    """One state of the program's library: what the backend runs in native mode."""

    def __init__(self, lib: ctypes.CDLL, record, tick_ns: int) -> None:
        self.lib = lib
        self.sites: tuple[str, ...] = record.c_sites
        self.state = lib.pk_new()
        if not self.state:
            raise PickarmError("engine: out of memory for the native program")
        types = mirrors(record.c_layout)
        program = types[record.c_program]
        if ctypes.sizeof(program) != lib.pk_sizeof_instance():
            raise PickarmError("engine: the native program's layout disagrees with its mirror")
        self.instance = program.from_address(lib.pk_instance(self.state))
        lib.pk_set_tick(self.state, tick_ns)
        self.inputs = lib.pk_inputs(self.state)
        self.outputs = lib.pk_outputs(self.state)
        self.scan_address = ctypes.cast(lib.scan, ctypes.c_void_p).value

    def select(self) -> None:
        self.lib.pk_select(self.state)

    def scan(self) -> None:
        lib = self.lib
        with _SCANNING:  # ctypes lets go of the GIL: the selection and the scan together
            lib.pk_select(self.state)
            lib.scan()
        if lib.pk_faulted(self.state):
            self.raise_fault()

    @property
    def scans(self) -> int:
        return self.lib.pk_scans(self.state)

    @scans.setter
    def scans(self, n: int) -> None:
        self.lib.pk_set_scans(self.state, n)

    def faulted(self) -> bool:
        return bool(self.lib.pk_faulted(self.state))

    def raise_fault(self) -> None:
        """The kept fault (if any) as the ScanFault the Python engine raises; cleared."""
        kind = self.lib.pk_fault_kind(self.state)
        index = ctypes.c_int64()
        site = self.lib.pk_fault_of(self.state, ctypes.byref(index))
        if site < 0:
            return
        message = self.sites[site]
        if kind == FAULT_INDEX:
            raise ScanFault(message.format(index=index.value))
        if kind in (FAULT_DIVISION, FAULT_TIME_DIVISION):
            raise ScanFault(message)
        raise ScanFault(f"{message} (fault {kind})")  # pragma: no cover - no other kind

    def close(self) -> None:
        if self.state:
            self.lib.pk_delete(self.state)
            self.state = None

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at interpreter shutdown
            self.close()
