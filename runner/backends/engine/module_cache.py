"""The engine's compiled module, cached under the hash of everything that decides it.

A warm start of the engine would otherwise import blark (about half a second),
unpickle the parse trees, compile every POU to Python and compile that Python;
with this cache it reads one entry and runs it (:func:`runner.backends.engine.
module.instantiate`).  The key is a SHA-256 over this cache's format, the
Python version (a code object is tied to it), blark's and lark's installed
versions, the source of the compiler itself (every module of the engine but
those that only run a module, and the tables' reader), and every source file's
path and text as loaded: any change
to the ST, the tables, the compiler or the toolchain is another key.  An entry
is the record marshalled behind :func:`codegen.cache.store_verified`'s header
(its SHA-256 checked in full before it is unmarshalled); an entry that does not
verify, does not unmarshal or does not hold a record of the right shape is a
miss, compiled anew and replaced.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import marshal
import os
import sys
from pathlib import Path
from types import CodeType

from codegen import cache
from runner.backends.engine.module import MODULE_NAME, IoPoint, ModuleRecord

CACHE = "engine"
MAGIC = "pickarm-engine-module"
_FORMAT = "2"

_ENGINE = Path(__file__).resolve().parent
_CODEGEN = _ENGINE.parent.parent.parent / "codegen"
#: Modules outside the engine whose code decides the compiled module: the
#: comments blanked before the parse, the generated tables' reader and the
#: records it reads them into.
_OUTSIDE = (
    _CODEGEN / "st" / "comments.py",
    _CODEGEN / "st" / "read.py",
    _CODEGEN / "st" / "format.py",
    _CODEGEN / "table.py",
)


#: Modules of the engine that run a module but play no part in compiling it
#: (backend.py is not one: it splits the sources into units and parses them).
_RUNNING = frozenset({"image.py", "native.py", "native_lib.py"})


def cache_dir() -> Path:
    return cache.cache_dir(CACHE)


def _distribution(name: str) -> str:
    """``name-version.dist-info`` of an installed package, found beside it
    (importlib.metadata would take longer to import than this whole lookup)."""
    try:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            return f"{name}-?"
        site = Path(spec.origin).parent.parent
        found = sorted(
            e for e in os.listdir(site) if e.startswith(f"{name}-") and e.endswith(".dist-info")
        )
    except (ImportError, OSError, ValueError):
        return f"{name}-?"
    return ",".join(found) or f"{name}-?"


@functools.cache
def _compiler_digest() -> str:
    """The SHA-256 of the compiler's own source files and the toolchain's versions."""
    h = hashlib.sha256(f"{MAGIC}-{_FORMAT}\0{sys.version}\0".encode())
    h.update(f"{sys.implementation.cache_tag}\0".encode())
    for name in ("blark", "lark"):
        h.update(f"{_distribution(name)}\0".encode())
    for path in sorted(p for p in _ENGINE.glob("*.py") if p.name not in _RUNNING) + list(_OUTSIDE):
        h.update(f"{path.name}\0".encode())
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def module_key(sources: list[tuple[str, str]]) -> str:
    """The key of the module compiled from ``sources`` (``(path, text)``, in
    load order: the paths are part of the module's run-time messages)."""
    h = hashlib.sha256(f"{_compiler_digest()}\0{len(sources)}\0".encode())
    for path, text in sources:
        data = text.encode("utf-8")
        h.update(f"{path}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


def _entry(key: str) -> Path:
    return cache_dir() / f"{key}.marshal"


def _to_payload(record: ModuleRecord) -> bytes:
    return marshal.dumps(
        (
            _FORMAT,
            record.program_name,
            record.program_key,
            record.program_file,
            record.hand_written,
            tuple((p.name, p.address, p.type, p.direction) for p in record.io),
            record.source,
            record.origins,
            record.code,
            record.c_source,
            record.c_refusal,
            record.c_sites,
            record.c_layout,
            record.c_program,
        )
    )


def _strings(values, none_ok: bool = False) -> bool:
    return isinstance(values, tuple) and all(
        isinstance(v, str) or (none_ok and v is None) for v in values
    )


def _from_payload(payload: bytes) -> ModuleRecord | None:
    """The record a payload holds, or None for anything not of its shape."""
    try:
        fields = marshal.loads(payload)
    except (ValueError, EOFError, TypeError):
        return None
    if not (isinstance(fields, tuple) and len(fields) == 14 and fields[0] == _FORMAT):
        return None
    _, name, key, file, hand_written, io, source, origins, code = fields[:9]
    c_source, c_refusal, c_sites, c_layout, c_program = fields[9:]
    if not (
        _strings((c_source, c_refusal, c_program))
        and _strings(c_sites)
        and _layout(c_layout)
        and bool(c_source) != bool(c_refusal)
    ):
        return None
    if not (
        _strings((name, key, file, source))
        and _strings(hand_written)
        and isinstance(io, tuple)
        and all(isinstance(p, tuple) and len(p) == 4 and _strings(p) for p in io)
        and _strings(origins, none_ok=True)
        and len(origins) == source.count("\n")
        and isinstance(code, CodeType)
        and code.co_filename == MODULE_NAME
    ):
        return None
    points = tuple(IoPoint(*p) for p in io)
    return ModuleRecord(
        name,
        key,
        file,
        hand_written,
        points,
        source,
        origins,
        code,
        c_source,
        c_refusal,
        c_sites,
        c_layout,
        c_program,
    )


def _layout(layout) -> bool:
    """The shape of cemit.CProgram.layout: (struct name, ((field, spec), ...)) pairs."""
    return isinstance(layout, tuple) and all(
        isinstance(entry, tuple)
        and len(entry) == 2
        and isinstance(entry[0], str)
        and isinstance(entry[1], tuple)
        and all(isinstance(f, tuple) and len(f) == 2 and _strings(f) for f in entry[1])
        for entry in layout
    )


def load(key: str) -> ModuleRecord | None:
    """The record stored under ``key``, or None (a miss: compile and :func:`store`)."""
    entry = _entry(key)
    payload = cache.load_verified(entry, MAGIC, key)
    if payload is None:
        return None
    record = _from_payload(payload)
    if record is not None:
        cache.mark_used(entry)
    return record


def store(key: str, record: ModuleRecord) -> bool:
    """Keep ``record`` under ``key``; False when the cache cannot be written
    (that only costs the next start its compile)."""
    stored = cache.store_verified(_entry(key), MAGIC, key, _to_payload(record))
    if stored:
        cache.prune(cache_dir(), cache.LIMITS[CACHE])
    return stored
