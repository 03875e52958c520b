"""pickarm's own C: the gantry's C twin, the C scan loop and the path kernel.

This module is the one place that knows the C side as a whole: the list of
sources (:data:`SOURCE_FILES`, and the stepper's from
:mod:`codegen.motor.csim`), how they are built into one library and cached
(:func:`get_lib`, through :func:`codegen.cc.build_library`), and every ctypes
declaration (the mirrors of the structs in ``plant.h``, ``loop.h`` and
``pathdev.h``, the functions' argument and result types, the constants and
packed record layouts of the headers).  The Python objects that own C state
through opaque handles and ask C for it live beside their concepts and ask
this module for the library:

* :class:`runner.plant.c_gantry.CGantry`, the C twin of
  :class:`runner.plant.gantry.Gantry` (``plant.c``);
* :class:`runner.sim.c_loop_handle.CLoop`, the C scan loop (``loop.c``) over
  a program's native scan and a CGantry (driven by :mod:`runner.sim.c_loop`);
* :func:`runner.sim.path_kernel.path_kernel` and
  :func:`runner.sim.path_kernel.blended_kernel`, the per-vertex path
  deviation (``pathdev.c``).

The library is its own: the PLC program library the matiec backend builds
holds only matiec's output and its glue, and the loop calls the program's
scan through the address the backend gives, so an edit here changes no
program build.  The library is built with gcc (``$CC``) and kept in the
``csim`` cache (:mod:`codegen.cache`) under a key of the sources' contents,
the compiler's identity and the flags; an entry's checksum is verified
before it is loaded, and a build runs in a temporary directory renamed into
place.  At load the C side's enumerations (signal order, registers, fault
kinds, recorder keys) and struct sizes are compared with their Python
definitions (:mod:`runner.signals`, :mod:`runner.plant.faults`, the mirrors
below); a disagreement is a bug and raises RuntimeError.  Without a C
compiler :func:`get_lib` raises one-line PickarmError, the C scan loop
cannot run and the metrics use the Python path deviation.
"""

from __future__ import annotations

import ctypes
import struct
from array import array
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from codegen.cc import CLibrary, ToolMemo, load_once, open_library
from codegen.cc import build_library as cc_build_library
from codegen.errors import PickarmError
from codegen.motor import csim as motor_csim
from codegen.motor.csim import StepperParams
from runner import notice
from runner.plant.faults import FAULT_KINDS
from runner.plant.records import ROTOR_COLUMNS
from runner.signals import (
    LOOP_INPUTS,
    LOOP_OUTPUTS,
    PLANT_INPUTS,
    RECORDER_KEYS,
    REGISTERS,
    names,
)

CSIM_DIR = Path(__file__).resolve().parent
#: The C sources of the library, and the headers they include (both in the key).
SOURCE_FILES = ("plant.c", "loop.c", "pathdev.c")
HEADER_FILES = ("plant.h", "loop.h", "pathdev.h")
#: The motor model's C twin (the stepper), which plant.c drives: compiled into
#: this library from where the model lives, its folder on the include path.
MOTOR_CSIM_DIR = Path(motor_csim.__file__).resolve().parent
MOTOR_SOURCE_FILES = ("stepper.c", "cancel.c")
MOTOR_HEADER_FILES = ("stepper.h", "cancel.h")


def source_paths() -> list[Path]:
    """Every C source compiled into the library."""
    return [MOTOR_CSIM_DIR / n for n in MOTOR_SOURCE_FILES] + [CSIM_DIR / n for n in SOURCE_FILES]


def keyed_paths() -> list[Path]:
    """Every C file the library is built from: its sources and their headers."""
    return (
        source_paths()
        + [MOTOR_CSIM_DIR / n for n in MOTOR_HEADER_FILES]
        + [CSIM_DIR / n for n in HEADER_FILES]
    )


#: gcc flags: -O3 without -ffast-math keeps IEEE semantics; -ffp-contract=off
#: keeps one IEEE operation per C operator (no fused multiply-add), so the C
#: twins give the Python references' doubles; hidden visibility exports only
#: the ``PA_API`` functions.  Our C is warning-free under -Wall -Wextra
#: (tests/sim/test_c_loop.py compiles it with -Werror).
CFLAGS = (
    "-O3",
    "-fPIC",
    "-shared",
    "-ffp-contract=off",
    "-fvisibility=hidden",
    "-fno-strict-aliasing",
    "-Wall",
    "-Wextra",
)
LDFLAGS = ("-Wl,--no-undefined", "-Wl,-Bsymbolic", "-lm")
#: Bump when the build steps change meaning.
BUILD_VERSION = 1

LIBRARY_FILE = "libpacsim.so"

#: plant.h PA_MAX_FAULTS: the C plant's fixed capacity.
MAX_FAULTS = 32
#: loop.h: why pa_loop_run returned.
RUN_CHUNK, RUN_DONE, RUN_FAULT, RUN_STOPPED, RUN_ERROR = 0, 1, 2, 3, -1


# ---------------------------------------------------------------- struct mirrors


class Burst(ctypes.Structure):
    """plant.h pa_burst: one PulseTrainLog burst."""

    _fields_ = [
        ("t_first", ctypes.c_double),
        ("period", ctypes.c_double),
        ("n", ctypes.c_int64),
        ("step", ctypes.c_int64),
    ]


class Event(ctypes.Structure):
    """plant.h pa_event."""

    _fields_ = [("t", ctypes.c_double), ("value", ctypes.c_int64)]


class Registers(ctypes.Structure):
    """plant.h pa_registers: one axis's PTO registers, in REGISTERS order."""

    _fields_ = [
        ("enable", ctypes.c_int),
        ("freq", ctypes.c_double),
        ("forward", ctypes.c_int),
        ("preset", ctypes.c_int64),
        ("next_freq", ctypes.c_double),
        ("next_forward", ctypes.c_int),
        ("next_count", ctypes.c_int64),
        ("next_valid", ctypes.c_int),
    ]


class CFault(ctypes.Structure):
    """plant.h pa_fault."""

    _fields_ = [
        ("kind", ctypes.c_int32),
        ("axis", ctypes.c_int32),
        ("pulses", ctypes.c_int64),
        ("at_s", ctypes.c_double),
        ("release_s", ctypes.c_double),
        ("has_release", ctypes.c_int32),
        ("label", ctypes.c_int32),
    ]


class CGantryParams(ctypes.Structure):
    """plant.h pa_gantry_params."""

    _fields_ = [
        ("x_limits", ctypes.c_double * 2),
        ("y_limits", ctypes.c_double * 2),
        ("tray_advance_time_s", ctypes.c_double),
        ("max_pulse_hz", ctypes.c_double),
        ("home", ctypes.c_int64 * 2),
        ("pulses_per_rev", ctypes.c_int64),
        ("encoder_counts", ctypes.c_int64 * 2),
        ("dynamic", ctypes.c_int32),
        ("reserved", ctypes.c_int32),
        ("motor", StepperParams * 2),
    ]


class PlantInputs(ctypes.Structure):
    """plant.h pa_plant_inputs, in PLANT_INPUTS order."""

    _fields_ = [
        ("estop_ok", ctypes.c_int),
        ("x_limit_ok", ctypes.c_int),
        ("y_limit_ok", ctypes.c_int),
        ("tray_done", ctypes.c_int),
        ("x_running", ctypes.c_int),
        ("y_running", ctypes.c_int),
        ("x_count", ctypes.c_int64),
        ("y_count", ctypes.c_int64),
        ("x_encoder", ctypes.c_int64),
        ("y_encoder", ctypes.c_int64),
    ]


class CAxisState(ctypes.Structure):
    """plant.h pa_axis_state."""

    _fields_ = [
        ("position", ctypes.c_int64),
        ("count", ctypes.c_int64),
        ("pulses_total", ctypes.c_int64),
        ("clamped_intervals", ctypes.c_int64),
        ("running", ctypes.c_int32),
        ("blocked", ctypes.c_int32),
        ("n_bursts", ctypes.c_int64),
        ("n_starts", ctypes.c_int64),
        ("n_switches", ctypes.c_int64),
    ]


class CGantryState(ctypes.Structure):
    """plant.h pa_gantry_state."""

    _fields_ = [
        ("rows_advanced", ctypes.c_int64),
        ("gripper_closed", ctypes.c_int32),
        ("oom", ctypes.c_int32),
        ("n_gripper", ctypes.c_int64),
        ("n_tray_advances", ctypes.c_int64),
        ("n_limit_open", ctypes.c_int64),
    ]


class LoopParams(ctypes.Structure):
    """loop.h pa_loop_params."""

    _fields_ = [("scan_time_s", ctypes.c_double), ("settle_after_fault_s", ctypes.c_double)]


class Change(ctypes.Structure):
    """loop.h pa_change: the recorder's tuple (RECORDER_KEYS order) at a change."""

    _fields_ = [("t", ctypes.c_double), ("v", ctypes.c_int32 * len(RECORDER_KEYS))]


class Span(ctypes.Structure):
    """pathdev.h pa_span; ``bursts`` points at packed pa_burst records."""

    _fields_ = [
        ("bursts", ctypes.c_char_p),
        ("n_bursts", ctypes.c_int64),
        ("burst", ctypes.c_int64),
        ("offset", ctypes.c_int64),
        ("count", ctypes.c_int64),
        ("position", ctypes.c_int64),
    ]


DOUBLES = ctypes.POINTER(ctypes.c_double)


class Polyline(ctypes.Structure):
    """pathdev.h pa_polyline: a blended move's planned path."""

    _fields_ = [
        ("ax", DOUBLES),
        ("ay", DOUBLES),
        ("bx", DOUBLES),
        ("by", DOUBLES),
        ("lo", DOUBLES),
        ("hi", DOUBLES),
        ("n", ctypes.c_int64),
    ]


#: struct module layouts of the records read in bulk (native order, no padding
#: but the trailing one of pa_change).
#: plant.h PA_SAMPLE_COLUMNS: the motor record's time and each axis's RotorTrace columns.
SAMPLE_COLUMNS = 1 + 2 * len(ROTOR_COLUMNS)

BURST = struct.Struct("=ddqq")
EVENT = struct.Struct("=dq")
TIME = struct.Struct("=d")
CHANGE = struct.Struct(f"=d{len(RECORDER_KEYS)}i4x")

MIRRORS = {
    **motor_csim.MIRRORS,
    "pa_burst": Burst,
    "pa_event": Event,
    "pa_registers": Registers,
    "pa_fault": CFault,
    "pa_gantry_params": CGantryParams,
    "pa_plant_inputs": PlantInputs,
    "pa_axis_state": CAxisState,
    "pa_gantry_state": CGantryState,
    "pa_loop_params": LoopParams,
    "pa_change": Change,
    "pa_span": Span,
    "pa_polyline": Polyline,
}

#: The C enumerations' names (NULL-terminated string arrays in the library)
#: and the Python definitions they must equal.
NAME_TABLES = {
    "pa_register_names": names(REGISTERS),
    "pa_plant_input_names": names(PLANT_INPUTS),
    "pa_fault_kind_names": tuple(kind.name for kind in FAULT_KINDS),
    "pa_loop_input_names": names(LOOP_INPUTS),
    "pa_loop_output_names": names(LOOP_OUTPUTS),
    "pa_recorder_key_names": names(RECORDER_KEYS),
}

_P = ctypes.c_void_p
_DECLARATIONS = {
    **motor_csim.DECLARATIONS,  # stepper.h
    # plant.h
    "pa_gantry_new": (_P, [ctypes.POINTER(CGantryParams), ctypes.POINTER(CFault), ctypes.c_int]),
    "pa_gantry_delete": (None, [_P]),
    "pa_gantry_inputs": (None, [_P, ctypes.c_double, ctypes.POINTER(PlantInputs)]),
    "pa_gantry_apply": (
        None,
        [
            _P,
            ctypes.POINTER(Registers),
            ctypes.POINTER(Registers),
            ctypes.c_int,
            ctypes.c_int,
            ctypes.c_double,
            ctypes.c_double,
            ctypes.POINTER(PlantInputs),
        ],
    ),
    "pa_gantry_axis": (None, [_P, ctypes.c_int, ctypes.POINTER(CAxisState)]),
    "pa_gantry_bursts": (_P, [_P, ctypes.c_int]),
    "pa_gantry_starts": (_P, [_P, ctypes.c_int]),
    "pa_gantry_switches": (_P, [_P, ctypes.c_int]),
    "pa_gantry_state_of": (None, [_P, ctypes.POINTER(CGantryState)]),
    "pa_gantry_gripper": (_P, [_P]),
    "pa_gantry_tray_advances": (_P, [_P]),
    "pa_gantry_limit_open": (_P, [_P]),
    "pa_gantry_fault_time": (ctypes.c_int, [_P, ctypes.c_int, ctypes.POINTER(ctypes.c_double)]),
    "pa_gantry_motor_column": (_P, [_P, ctypes.c_int, ctypes.POINTER(ctypes.c_size_t)]),
    "pa_gantry_motor_drop": (None, [_P, ctypes.c_int]),
    "pa_gantry_motor_columns": (ctypes.c_int, []),
    "pa_gantry_rotor_pulses": (ctypes.c_double, [_P, ctypes.c_int]),
    "pa_gantry_at_steps": (_P, [_P, ctypes.c_int, ctypes.POINTER(ctypes.c_size_t)]),
    # loop.h
    "pa_loop_new": (
        _P,
        [
            ctypes.POINTER(LoopParams),
            _P,
            _P,
            _P,
            _P,
            ctypes.POINTER(ctypes.c_long),
            ctypes.POINTER(ctypes.c_long),
        ],
    ),
    "pa_loop_delete": (None, [_P]),
    "pa_loop_operator": (None, [_P, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int]),
    "pa_loop_run": (ctypes.c_int, [_P, ctypes.c_long, ctypes.c_int, ctypes.c_int]),
    "pa_loop_scans": (ctypes.c_longlong, [_P]),
    "pa_loop_fault": (ctypes.c_int, [_P]),
    "pa_loop_busy": (ctypes.c_int, [_P]),
    "pa_loop_oom": (ctypes.c_int, [_P]),
    "pa_loop_changes": (_P, [_P, ctypes.POINTER(ctypes.c_size_t)]),
    "pa_loop_profile": (None, [_P, ctypes.c_int]),
    "pa_loop_profile_ns": (ctypes.c_longlong, [_P, ctypes.c_int]),
    "pa_sizeof": (ctypes.c_size_t, [ctypes.c_char_p]),
    # pathdev.h
    "pa_burst_sums": (
        None,
        [ctypes.c_char_p, ctypes.c_int64, ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p],
    ),
    "pa_path_deviation": (
        ctypes.c_int,
        [
            ctypes.POINTER(Span),
            ctypes.POINTER(Span),
            ctypes.c_double,
            ctypes.c_double,
            ctypes.c_double,
            ctypes.c_double,
            ctypes.POINTER(ctypes.c_double * 2),
        ],
    ),
    "pa_blended_deviation": (
        ctypes.c_int,
        [
            ctypes.POINTER(Span),
            ctypes.POINTER(Span),
            ctypes.POINTER(Polyline),
            ctypes.c_int64,
            ctypes.c_int64,
            ctypes.c_int64,
            ctypes.c_double,
            ctypes.POINTER(ctypes.c_double * 2),
            ctypes.POINTER(ctypes.c_int64),
        ],
    ),
}


# ---------------------------------------------------------------- the library


def source_key(cc: str, memo: ToolMemo | None = None) -> str:
    """The cache key of the library: the sources' and headers' contents, the
    compiler's identity and the flags (:meth:`codegen.cc.CLibrary.key`)."""
    return library().key(cc, memo)


#: What a library entry holds, sealed by its manifest (codegen.cache.seal).
ENTRY_FILES = (LIBRARY_FILE,)
ENTRY_MAGIC = f"pickarm-csim-{BUILD_VERSION}"


def library() -> CLibrary:
    """What the library is built from and how (read at each call: the tests
    point the folders and flags elsewhere)."""
    return CLibrary(
        cache="csim",
        label="runner/csim",
        version=BUILD_VERSION,
        sources=tuple(source_paths()),
        headers=tuple(keyed_paths()[len(source_paths()) :]),
        cflags=CFLAGS,
        ldflags=LDFLAGS,
        library_file=LIBRARY_FILE,
        include_dirs=(MOTOR_CSIM_DIR,),
    )


def _announce(root: Path):
    """A notice past a second while gcc builds the library (it takes seconds)."""
    return notice.step(
        "building the C plant and scan loop with gcc", root, delay=1.0, once_for="version of it"
    )


def build_library(root: Path | None = None) -> Path:
    """The path of the built library, from the cache ``root`` (default: the
    ``csim`` cache) when an entry of the current key passes its manifest
    (:func:`codegen.cache.build_entry`), else built anew.  Where the cache
    cannot be written the library is built in a temporary directory.  Raises
    PickarmError when there is no C compiler or the build fails."""
    return cc_build_library(library(), "the C scan loop", root, _announce)


def read_names(lib: ctypes.CDLL, symbol: str) -> tuple[str, ...]:
    """A NULL-terminated ``const char *const[]`` of the library."""
    array = ctypes.cast(
        ctypes.addressof(ctypes.c_char_p.in_dll(lib, symbol)), ctypes.POINTER(ctypes.c_char_p)
    )
    found: list[str] = []
    while array[len(found)] is not None:
        found.append(array[len(found)].decode("ascii"))
    return tuple(found)


def load_library(path: Path) -> ctypes.CDLL:
    """Load the library at ``path``, declare its functions and check that it
    agrees with this module and the Python definitions (RuntimeError if not)."""
    lib = open_library(path)
    for name, (restype, argtypes) in _DECLARATIONS.items():
        function = getattr(lib, name)
        function.restype = restype
        function.argtypes = argtypes
    for c_name, mirror in MIRRORS.items():
        if lib.pa_sizeof(c_name.encode()) != ctypes.sizeof(mirror):
            raise RuntimeError(
                f"runner/csim: {c_name} and its mirror {mirror.__name__} differ in size"
            )
    if lib.pa_gantry_motor_columns() != SAMPLE_COLUMNS:
        raise RuntimeError("runner/csim: PA_SAMPLE_COLUMNS is not records.MotorRecord's columns")
    for fmt, mirror in ((BURST, Burst), (EVENT, Event), (CHANGE, Change)):
        if fmt.size != ctypes.sizeof(mirror):
            raise RuntimeError(f"runner/csim: struct layout {fmt.format} is not {mirror.__name__}")
    for symbol, want in NAME_TABLES.items():
        if read_names(lib, symbol) != want:
            raise RuntimeError(
                f"runner/csim: {symbol} {read_names(lib, symbol)} differs from its "
                f"Python definition {want}"
            )
    return lib


def _load_armed(path: Path) -> ctypes.CDLL:
    lib = load_library(path)
    lib.pa_cancel_arm()  # SIGINT and SIGTERM end the C loops too (cancel.h)
    return lib


_LOADED: dict[str, ctypes.CDLL | PickarmError] = {}


def get_lib() -> ctypes.CDLL:
    """The library, built or found in the cache and loaded once per process.
    Raises PickarmError (one line) when it cannot be built here; the failure
    is remembered, so a process tries once."""
    return load_once(_LOADED, "csim", build_library, _load_armed)


class PackedBursts:
    """A pulse output's bursts as C lays them out (``count`` packed pa_burst
    records, :data:`BURST`), read in one copy: a sequence of ``[t_first_s,
    period_s, n, step]`` lists, the shape :class:`runner.plant.records.PulseTrainLog`
    holds, equal to the list the Python gantry gives.

    A full tray's ramps log some 80 000 bursts; making a Python list of each
    took longer than the run's scans, while what reads them needs two
    columns and two running sums (:class:`runner.sim.pulse_accounting.AxisPulses`,
    through :meth:`column` and :meth:`sums`) and the path kernels the packed
    bytes themselves (:attr:`packed`)."""

    __slots__ = ("packed",)

    def __init__(self, packed: bytes = b"") -> None:
        if len(packed) % BURST.size:
            raise ValueError(f"PackedBursts: {len(packed)} bytes is no whole number of bursts")
        self.packed = packed

    def __len__(self) -> int:
        return len(self.packed) // BURST.size

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        n = len(self)
        if index < 0:
            index += n
        if not 0 <= index < n:
            raise IndexError("PackedBursts index out of range")
        return list(BURST.unpack_from(self.packed, index * BURST.size))

    def __iter__(self):
        return map(list, BURST.iter_unpack(self.packed))

    def __eq__(self, other) -> bool:
        if isinstance(other, PackedBursts):
            return self.packed == other.packed
        if isinstance(other, list):
            return list(self) == other
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]  # equal to a list, so unhashable like one

    def __add__(self, other) -> list:
        return list(self) + list(other)

    def __radd__(self, other) -> list:
        return list(other) + list(self)

    def __repr__(self) -> str:  # as the list it stands for: states compare by repr too
        return repr(list(self))

    def sums(self, start: int) -> tuple[array, array]:
        """The pulses before each burst and the carriage position before it,
        from ``start``: :class:`runner.sim.pulse_accounting.AxisPulses`'s
        ``cum`` and ``pos``, one more than there are bursts, as int64 arrays
        summed in C (``pa_burst_sums``; the same integers as the Python sums
        of the list form, which tests/sim/test_packed_bursts.py compares)."""
        n = len(self)
        cum, pos = array("q", [0]) * (n + 1), array("q", [0]) * (n + 1)
        get_lib().pa_burst_sums(self.packed, n, start, cum.buffer_info()[0], pos.buffer_info()[0])
        return cum, pos

    def column(self, k: int) -> Sequence[Any]:
        """Field ``k`` (0 t_first, 1 period, 2 n, 3 step) of every burst, a
        read-only view of the bytes (indexed and bisected like a list of
        floats or ints, without making one)."""
        # four 8-byte fields a record ("=ddqq"): two doubles, then two int64
        view = memoryview(self.packed).cast("d" if k < 2 else "q")
        return view[k::4]


def read_bursts(address: int | None, count: int) -> PackedBursts:
    """``count`` pa_burst records at ``address`` in C's memory, copied once."""
    if not count:
        return PackedBursts()
    assert address is not None  # C gives an address with a count
    return PackedBursts(ctypes.string_at(address, count * BURST.size))


def read_array(address: int | None, count: int, layout: struct.Struct) -> list[tuple]:
    """``count`` packed records of ``layout`` (:data:`BURST`, :data:`EVENT`,
    :data:`TIME`, :data:`CHANGE`) at ``address`` in C's memory."""
    if not count:
        return []
    assert address is not None  # C gives an address with a count
    return list(layout.iter_unpack(ctypes.string_at(address, count * layout.size)))
