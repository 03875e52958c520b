"""The host C compiler, the identities of the tools that build pickarm's C,
and the one builder of pickarm's own C libraries.

Three things compile C: the matiec backend (:mod:`runner.backends.matiec.build`,
the PLC program), :mod:`runner.csim` (the C plant, the C scan loop and the
path kernel) and :mod:`codegen.motor.csim` (the stepper alone, for the
planner's motor check).  All name the compiler by ``$CC`` or ``gcc`` and put
its identity into their cache keys; hashing a tool's files or running
``gcc --version`` costs more than a warm simulation's scan loop, so the
identities are remembered across processes in ``tools.json``
(:class:`ToolMemo`), keyed by the files' stamps (path, size, modification
time).

The two libraries of pickarm's own C are built the one way of
:class:`CLibrary`: a key of the sources' and headers' contents, the
compiler's identity and the flags (:meth:`CLibrary.key`); an entry of the
cache verified against its manifest before it is used, and rebuilt when it
is not sound (:func:`build_library`, over :func:`codegen.cache.build_entry`);
loaded once per process, a failure remembered (:func:`load_once`).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import json
import os
import shutil
import tempfile
import threading
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path

from codegen import cache as caches
from codegen.errors import PickarmError

#: held while a library is built and loaded (a re-entrant lock: a build may load another)
_LOADING = threading.RLock()


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes, remembered in this process by its stamp."""
    stat = path.stat()
    return _cached_digest(str(path.resolve()), stat.st_size, stat.st_mtime_ns)


@functools.lru_cache(maxsize=64)
def _cached_digest(path: str, size: int, mtime_ns: int) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def file_stamp(path: Path) -> str:
    """What identifies a file's version without reading it: the file (its
    device and inode, through any link), size and modification time.  The
    path is kept as given: resolving it took more system calls than the
    stamp itself, and the device and inode already name the file it reaches."""
    stat = os.stat(path)
    return f"{path}|{stat.st_dev}|{stat.st_ino}|{stat.st_size}|{stat.st_mtime_ns}"


class ToolMemo:
    """The tools' identities remembered across processes, in ``tools.json``
    in pickarm's cache home (:func:`codegen.cache.home`; they describe the
    machine, not one cache), keyed by the files' stamps (:func:`file_stamp`).
    An unreadable or unwritable memo is ignored (the identities are then
    computed as without it)."""

    FILE = "tools.json"

    def __init__(self, root: Path) -> None:
        self.path = Path(root) / self.FILE
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            data = {}
        self._data: dict[str, str] = data if isinstance(data, dict) else {}
        self._dirty = False

    def get(self, key: str, compute) -> str:
        value = self._data.get(key)
        if not isinstance(value, str):
            value = compute()
            self._data[key] = value
            self._dirty = True
        return value

    def keys(self) -> list[str]:
        """The keys remembered."""
        return list(self._data)

    def save(self) -> None:
        if not self._dirty:
            return
        # start-up: the metrics and the C bindings load without the configuration and
        # the file helpers (tests/sim/test_metrics_kernel.py pins what they import)
        from codegen.files import write_atomic

        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(self.path, json.dumps(self._data, sort_keys=True, indent=0) + "\n")
            self._dirty = False
        except (OSError, PickarmError):
            pass


def find_cc(needed_by: str) -> str:
    """The C compiler, ``$CC`` or gcc on PATH; ``needed_by`` names what needs
    it in the one-line error when there is none."""
    cc = os.environ.get("CC") or "gcc"
    found = shutil.which(cc)
    if found is None:
        raise PickarmError(f"C compiler {cc} not found ({needed_by} needs gcc; set CC)")
    return found


def cc_identity(cc: str, memo: ToolMemo | None = None) -> str:
    """The compiler's version banner, part of the cache keys."""
    if memo is None:
        return _cc_banner(cc)
    return memo.get(f"cc {file_stamp(Path(cc))}", lambda: _cc_banner(cc))


@functools.lru_cache(maxsize=8)
def _cc_banner(cc: str) -> str:
    # start-up: subprocess (~3 ms) only where a tool runs
    import subprocess

    try:
        done = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
    except OSError as exc:
        raise PickarmError(f"cannot run {cc}: {exc.strerror or exc}") from None
    return done.stdout.splitlines()[0] if done.stdout else cc


# ---------------------------------------------------------------- pickarm's C libraries


@dataclass(frozen=True)
class CLibrary:
    """One shared library of pickarm's own C: what it is built from and how.

    ``cache`` names both its cache (one of :data:`codegen.cache.LIMITS`) and
    the first word of its key; ``label`` is the folder named in a failed
    build's message; ``version`` is bumped when the build steps change
    meaning."""

    cache: str
    label: str
    version: int
    sources: tuple[Path, ...]
    headers: tuple[Path, ...]
    cflags: tuple[str, ...]
    ldflags: tuple[str, ...]
    library_file: str
    include_dirs: tuple[Path, ...] = ()

    @property
    def magic(self) -> str:
        """The word that seals its cache entries (:func:`codegen.cache.seal`)."""
        return f"pickarm-{self.cache}-{self.version}"

    @property
    def entry_files(self) -> tuple[str, ...]:
        """What an entry holds, sealed by its manifest."""
        return (self.library_file,)

    def key(self, cc: str, memo: ToolMemo | None = None) -> str:
        """The cache key: the sources' and headers' contents, the compiler's
        identity and the flags."""
        parts = [f"{self.cache} {self.version}", cc_identity(cc, memo)]
        parts.append(" ".join(self.cflags + self.ldflags))
        parts += [f"{path.name}:{file_digest(path)}" for path in self.sources + self.headers]
        return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:32]

    def compile(self, cc: str, workdir: Path) -> None:
        """Build the library into ``workdir``; one-line PickarmError naming
        the first error gcc reports when the build fails."""
        # start-up: subprocess (~3 ms) only where a tool runs
        import subprocess

        cmd = [cc, *self.cflags]
        for folder in self.include_dirs:
            cmd += ["-I", str(folder)]
        cmd += [*(str(path) for path in self.sources), "-o", str(workdir / self.library_file)]
        cmd += self.ldflags
        try:
            done = subprocess.run(
                cmd, capture_output=True, text=True, errors="replace", timeout=600
            )
        except OSError as exc:
            raise PickarmError(f"cannot run {cc}: {exc.strerror or exc}") from None
        except subprocess.TimeoutExpired:
            raise PickarmError(f"{Path(cc).name} timed out building {self.label}") from None
        if done.returncode != 0 or not (workdir / self.library_file).is_file():
            lines = [ln.strip() for ln in (done.stderr + done.stdout).splitlines() if ln.strip()]
            first = next(
                (ln for ln in lines if "error" in ln), lines[-1] if lines else "no message"
            )
            raise PickarmError(f"building {self.label} failed: {first}")


def build_library(
    library: CLibrary,
    needed_by: str,
    root: Path | None = None,
    announce: Callable[[Path], AbstractContextManager] | None = None,
) -> Path:
    """The built library's path, from the cache ``root`` (default: the
    library's own cache) when an entry of the current key passes its
    manifest (:func:`codegen.cache.build_entry`: verified before use, rebuilt
    when unsound), else built anew.  Where the cache cannot be written the
    library is built in a temporary directory.  ``announce(root)`` wraps a
    build into the cache (a notice while gcc runs).  PickarmError when there
    is no C compiler (``needed_by`` names what needs it) or the build fails."""
    cc = find_cc(needed_by)
    memo = ToolMemo(caches.home())
    root = Path(root) if root is not None else caches.cache_dir(library.cache)
    key = library.key(cc, memo)
    memo.save()

    def make(workdir: Path) -> None:
        if announce is None:
            library.compile(cc, workdir)
        else:
            with announce(root):
                library.compile(cc, workdir)

    try:
        entry = caches.build_entry(
            root, key, library.magic, library.entry_files, make, caches.LIMITS[library.cache]
        )
        return entry / library.library_file
    except caches.CacheUnwritable:
        pass
    # a cache this process cannot write
    workdir = Path(tempfile.mkdtemp(prefix=f"pickarm-{library.cache}-"))
    library.compile(cc, workdir)
    return workdir / library.library_file


def open_library(path: Path) -> ctypes.CDLL:
    """The library at ``path`` loaded (its symbols local to it); a one-line
    PickarmError when it cannot be."""
    try:
        return ctypes.CDLL(str(path), mode=os.RTLD_LOCAL)
    except OSError as exc:
        raise PickarmError(f"cannot load {path}: {exc}") from None


def load_once(
    loaded: dict[str, ctypes.CDLL | PickarmError],
    cache: str,
    build: Callable[[], Path],
    load: Callable[[Path], ctypes.CDLL],
) -> ctypes.CDLL:
    """The library of ``build()`` loaded by ``load``, once per process
    (remembered in ``loaded``); a failure (one-line PickarmError) is
    remembered too, so a process tries once.  A library built outside the
    cache ``cache`` (one that cannot be written) is removed once loaded."""
    with _LOADING:  # threads (the motor check's replays) build and load it once
        found = _load_locked(loaded, cache, build, load)
    if isinstance(found, PickarmError):
        raise found
    return found


def _load_locked(
    loaded: dict[str, ctypes.CDLL | PickarmError],
    cache: str,
    build: Callable[[], Path],
    load: Callable[[Path], ctypes.CDLL],
) -> ctypes.CDLL | PickarmError:
    found = loaded.get("lib")
    if found is None:
        try:
            path = build()
            found = load(path)
            if not path.is_relative_to(caches.cache_dir(cache)):
                shutil.rmtree(path.parent, ignore_errors=True)  # loaded, not kept
        except PickarmError as exc:
            found = exc
        loaded["lib"] = found
    return found
