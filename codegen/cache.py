"""pickarm's caches: where they live and how they stay bounded.

The caches, each a directory of entries named by a content hash, so an
entry is either right or absent and deleting any of them only costs time:

* ``plans``: ``<key>.json``, ~16 kB, written by :mod:`runner.sim.sim_plan`; 256 kept;
* ``matiec``: ``<key>/`` (program library and its C), ~0.5 MB, by
  :mod:`runner.backends.matiec.build`; 64 kept;
* ``matiec-inputs``: ``<key>`` (~0.1 kB), a link from the key of a build's
  source files' bytes to its ``matiec`` entry, by the same module; 256 kept;
* ``csim``: ``<key>/`` (the C plant and scan loop library and its checksum),
  ~0.1 MB, by :mod:`runner.csim`; 16 kept;
* ``blark``: ``<sha256>.pickle``, ~200 kB, by :mod:`runner.backends.engine.parse`; 256 kept;
* ``blark-pou``: ``<sha256>.pickle``, 1-500 kB, by :mod:`runner.backends.engine.parse`; 1024 kept;
* ``engine``: ``<sha256>.marshal`` (the engine's compiled module), ~0.4 MB, by
  :mod:`runner.backends.engine.module_cache`; 64 kept;
* ``engine-c``: ``<key>/`` (the engine's program compiled to C and built), ~0.1 MB, by
  :mod:`runner.backends.engine.native_lib`; 16 kept;
* ``motor``: ``<key>.json``, ~0.2 kB, by :mod:`codegen.motor.motor_check`; 4096 kept;
* ``toml``: ``<key>.json``, ~4 kB, a configuration file's parsed TOML, by
  :func:`codegen.config.parse_toml`; 64 kept;
* ``openplc``: ``<key>/`` (OpenPLC v3's core built for one program), ~2 MB, by
  :mod:`runner.openplc.build`; 8 kept.

All live under ``$XDG_CACHE_HOME/pickarm/`` when that is set, else under
``.cache/pickarm/`` beside the packages (in a checkout: the repository's
gitignored ``.cache``); that directory (:func:`home`) also holds the tools'
identities (:class:`codegen.cc.ToolMemo`).  A hit marks its entry used; after
storing an entry the least recently used ones beyond the cache's limit are
removed, so a parameter sweep does not grow the caches without bound.  Names
starting with a dot (a build in progress, a temporary file) are never touched.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
import stat
import tempfile
import time
from pathlib import Path

from codegen.errors import PickarmError

#: Entries kept per cache (see the module docstring).
LIMITS = {
    "plans": 256,
    "matiec": 64,
    "matiec-inputs": 256,
    "csim": 16,
    "blark": 256,
    "blark-pou": 1024,
    "engine": 64,
    "engine-c": 16,
    "motor": 4096,
    "motor-csim": 4,
    "toml": 64,
    "openplc": 8,
}


def home() -> Path:
    """The directory holding every cache of pickarm."""
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path(__file__).resolve().parent.parent / ".cache"
    return base / "pickarm"


def cache_dir(name: str) -> Path:
    """The directory of cache ``name`` (one of :data:`LIMITS`)."""
    return home() / name


def mark_used(entry: Path) -> None:
    """Note that ``entry`` was just used (its modification time); a cache that
    cannot be written is left as it is."""
    with contextlib.suppress(OSError):
        os.utime(entry)


def prune(directory: Path, keep: int) -> list[Path]:
    """Remove all but the ``keep`` most recently used entries of
    ``directory``; returns what was removed."""
    try:
        entries = []
        for path in directory.iterdir():
            if not path.name.startswith("."):
                entries.append((path.stat().st_mtime_ns, path.name, path))
    except OSError:  # absent, unreadable, or an entry vanished meanwhile
        return []
    return [path for _, _, path in sorted(entries, reverse=True)[keep:] if _remove(path)]


def _remove(path: Path) -> bool:
    """Remove a cache entry, a directory or a file; whether it went."""
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
    except OSError:
        return False
    return True


# ---------------------------------------------------------------------------
# Verified entries: a header that says what the payload is, checked in full
# before the payload is used (a pickle must never be loaded unchecked).

#: The largest entry :func:`load_verified` reads (a parse of the whole
#: program is about 0.2 MB, of its largest POU 0.5 MB).
MAX_ENTRY_BYTES = 64 << 20


def _header(magic: str, key: str, payload: bytes) -> bytes:

    digest = hashlib.sha256(payload).hexdigest()
    return f"{magic} {key} {digest} {len(payload)}\n".encode("ascii")


def store_verified(entry: Path, magic: str, key: str, payload: bytes) -> bool:
    """Write ``payload`` to ``entry`` (atomically) behind a header naming
    ``magic``, ``key``, the payload's SHA-256 and its length.  Whatever is in
    the entry's place and is not a regular file (a directory, a link) is
    removed first.  Returns whether it was stored: a cache that cannot be
    written only costs time."""
    # start-up: the metrics and the C bindings load without the configuration and
    # the file helpers (tests/sim/test_metrics_kernel.py pins what they import)
    from codegen.files import write_atomic

    if not magic or not key or any(c.isspace() for c in magic + key):
        raise ValueError("magic and key must be non-empty words")
    try:
        try:
            mode = os.lstat(entry).st_mode
        except FileNotFoundError:
            mode = None
        if mode is not None and stat.S_ISDIR(mode):
            shutil.rmtree(entry)
        elif mode is not None and not stat.S_ISREG(mode):
            entry.unlink()
        write_atomic(entry, _header(magic, key, payload) + payload)
    except (OSError, PickarmError):
        return False
    return True


def load_verified(entry: Path, magic: str, key: str) -> bytes | None:
    """The payload :func:`store_verified` wrote to ``entry`` under ``magic`` and
    ``key``, or None unless the entry is a regular file whose header names both
    and whose payload has the length and SHA-256 the header gives (absent,
    truncated, garbled, another key's, not a file: all a miss)."""

    try:
        if not stat.S_ISREG(os.lstat(entry).st_mode):
            return None
        with open(entry, "rb") as fh:
            raw = fh.read(MAX_ENTRY_BYTES + 1)
    except (OSError, ValueError):
        return None
    head, newline, payload = raw.partition(b"\n")
    if not newline or len(raw) > MAX_ENTRY_BYTES:
        return None
    try:
        got_magic, got_key, digest, length = head.decode("ascii").split(" ")
    except (UnicodeDecodeError, ValueError):
        return None
    if (got_magic, got_key, length) != (magic, key, str(len(payload))):
        return None
    if hashlib.sha256(payload).hexdigest() != digest:
        return None
    return payload


# ---------------------------------------------------------------------------
# Directory entries (a build: a library and what describes it), sealed by a
# manifest: the SHA-256 of each file, behind a verified header.  An entry is
# used only when the manifest names its key and every file matches; anything
# else is built anew in a temporary directory and renamed into place.

MANIFEST = "MANIFEST"

_STALE = re.compile(r"\.(?:build|instance)-(\d+)-")


def _file_sha256(path: Path) -> str:

    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def seal(workdir: Path, magic: str, key: str, files: tuple[str, ...]) -> None:
    """Record in ``workdir`` what it holds: the SHA-256 of each of ``files``."""

    manifest = {name: _file_sha256(workdir / name) for name in files}
    payload = json.dumps(manifest, sort_keys=True).encode("ascii")
    if not store_verified(workdir / MANIFEST, magic, key, payload):
        raise PickarmError(f"cannot write {workdir / MANIFEST}")


def sealed(entry: Path, magic: str, key: str, files: tuple[str, ...]) -> bool:
    """Whether ``entry`` is a directory whose manifest names ``magic`` and
    ``key`` and whose ``files`` are regular files with the recorded SHA-256.

    The SHA-256 of every file is taken when the entry is sealed and whenever
    its stamps (:func:`_stamps`) do not match; while they match, the files are
    the ones last hashed, and the check reads only the stamps: hashing a
    program library on every run was a tenth of a full tray's process."""
    if _stamped(entry, magic, key, files):
        return True
    if not _hashes_match(entry, magic, key, files):
        return False
    _store_stamps(entry, magic, key, files)
    return True


def _hashes_match(entry: Path, magic: str, key: str, files: tuple[str, ...]) -> bool:
    """The full check of :func:`sealed`: the manifest, then every file's SHA-256."""

    payload = load_verified(entry / MANIFEST, magic, key)
    if payload is None:
        return False
    try:
        manifest = json.loads(payload)
        if not isinstance(manifest, dict) or set(manifest) != set(files):
            return False
        return all(
            stat.S_ISREG(os.lstat(entry / name).st_mode)
            and _file_sha256(entry / name) == manifest[name]
            for name in files
        )
    except (OSError, ValueError):
        return False


#: Beside the manifest: the stamps of the files as they were when last hashed.
STAMPS = "STAMPS"


def _stamps(entry: Path, files: tuple[str, ...]) -> str | None:
    """One line per file of the entry and its manifest: size, modification
    and change times in nanoseconds, device and inode (None when one is
    missing or not a regular file).  Any write to a file, or putting another
    file in its place, changes its change time or its inode, and no call a
    user's program can make sets the change time back, so equal stamps mean
    the bytes last hashed."""

    lines = []
    for name in (*files, MANIFEST):
        try:
            st = os.lstat(entry / name)
        except OSError:
            return None
        if not stat.S_ISREG(st.st_mode):
            return None
        lines.append(
            f"{name} {st.st_size} {st.st_mtime_ns} {st.st_ctime_ns} {st.st_dev} {st.st_ino}"
        )
    return "\n".join(lines)


def _stamped(entry: Path, magic: str, key: str, files: tuple[str, ...]) -> bool:
    """Whether the entry's stamps, under ``magic`` and ``key``, are its files' now."""
    payload = load_verified(entry / STAMPS, magic, key)
    if payload is None:
        return False
    now = _stamps(entry, files)
    return now is not None and payload == now.encode("ascii", "replace")


#: Files changed less than this long ago get no stamps: the file system's
#: clock ticks coarsely (milliseconds), so a second write within the tick of
#: the first could leave the times as they were (git's "racy" entries).
RACY_NS = 2_000_000_000


def _store_stamps(entry: Path, magic: str, key: str, files: tuple[str, ...]) -> None:
    """Record the stamps of files just hashed, unless one changed too recently
    to tell a later change by its times (a cache that cannot be written, or a
    fresh build, is hashed again next time)."""

    now = _stamps(entry, files)
    if now is None:
        return
    newest = max(int(line.split(" ")[3]) for line in now.splitlines())
    if time.time_ns() - newest < RACY_NS:
        return
    store_verified(entry / STAMPS, magic, key, now.encode("ascii", "replace"))


def prune_stale(root: Path) -> None:
    """Remove the build directories and library copies (``.build-<pid>-*``,
    ``.instance-<pid>-*``) a killed process left in ``root``: their PID is no
    longer running.  Those of live processes are theirs."""
    # start-up: the metrics and the C bindings load without the configuration and
    # the file helpers (tests/sim/test_metrics_kernel.py pins what they import)
    from codegen.files import pid_alive

    try:
        names = [p for p in root.iterdir() if _STALE.match(p.name)]
    except OSError:
        return

    for path in names:
        m = _STALE.match(path.name)
        assert m is not None  # names holds its matches only
        pid = int(m[1])
        if pid != os.getpid() and not pid_alive(pid):
            _remove(path)


class CacheUnwritable(PickarmError):
    """:func:`build_entry` could not create or write the cache directory (as
    opposed to ``make`` failing): the caller may build elsewhere."""


def build_entry(root: Path, key: str, magic: str, files: tuple[str, ...], make, limit: int) -> Path:
    """The sealed directory ``root/key``: from the cache when it is sound,
    else made by ``make(workdir)`` in a temporary sibling, sealed, and renamed
    into place (an unsound entry is replaced; if another process stored the
    same key first, its sound entry is used).  Raises what ``make`` raises,
    and :class:`CacheUnwritable` when the cache cannot be written."""
    # start-up: the metrics and the C bindings load without the configuration and
    # the file helpers (tests/sim/test_metrics_kernel.py pins what they import)
    from codegen.files import os_error_reason

    root = Path(root)
    final = root / key
    if sealed(final, magic, key, files):
        mark_used(final)
        return final
    try:
        root.mkdir(parents=True, exist_ok=True)
        prune_stale(root)
        workdir = Path(tempfile.mkdtemp(prefix=f".build-{os.getpid()}-", dir=root))
    except OSError as exc:
        raise CacheUnwritable(
            f"cannot create the build cache {root}: {os_error_reason(root, exc)}"
        ) from None
    try:
        make(workdir)
        try:
            seal(workdir, magic, key, files)
            if os.path.lexists(final):  # unsound: replaced
                if final.is_dir() and not final.is_symlink():
                    shutil.rmtree(final)
                else:
                    final.unlink()
            os.rename(workdir, final)
        except (OSError, PickarmError) as exc:
            if not sealed(final, magic, key, files):  # else another process stored it first
                why = os_error_reason(final, exc) if isinstance(exc, OSError) else str(exc)
                raise CacheUnwritable(f"cannot store the build in {final}: {why}") from None
    finally:
        if workdir.exists():
            shutil.rmtree(workdir, ignore_errors=True)
    prune(root, limit)
    return final
