"""Parsing ST into blark's trees, cached per file and per POU: the project's
own dialect by a fast grammar, anything else by blark's, in parallel.

blark's Earley parser costs about a quarter of a millisecond per character of
ST here (``docs/benchmarks.md``: some 23 CPU s for ``plc/``), and no faster
configuration of lark gives the same trees on blark's grammar.  So:

- A file's transformed result (blark's ``SourceCode``, with line numbers) is
  kept under the key of its text (:func:`cache_key`) in
  ``$XDG_CACHE_HOME/pickarm/blark/`` or ``<repo>/.cache/pickarm/blark/``.  A warm
  run only unpickles it.
- On a miss the file is cut into its top-level declarations (POUs and TYPE
  blocks; :func:`split_declarations`), and each one's lark tree is kept under
  the key of its own text in ``.../pickarm/blark-pou/``.  Only the
  declarations that are not there are parsed: editing one function block
  reparses that function block.
- Each declaration to parse is first given to the grammar of the project's
  own dialect (:mod:`runner.backends.engine.dialect`: blark's grammar
  narrowed, LALR, some 50 times faster), which makes blark's tree of what it
  accepts and refuses the rest.  What it refuses goes to blark's full grammar
  in a pool of processes, one per core, largest first
  (:func:`parse_declarations`); where no pool can start (one core, a
  forbidden fork) it is parsed here, one after another.
- Their trees are moved to their place in the file and joined into the tree
  blark makes of the whole file, which blark's own transformer turns into the
  ``SourceCode``: the result equals ``blark.parse_source_code(text).transform()``,
  line numbers and columns included (``tests/backends/test_engine_parse.py``
  checks it on every ``.st`` of ``plc/`` and ``tests/fixtures/``).  A
  declaration that does not parse on its own makes the whole file parse as
  blark parses it, so a syntax error reads as before.

Every entry is written with a header that names what it is, its key and the
SHA-256 of its pickle, and all of it is checked before anything is unpickled
(:func:`codegen.cache.load_verified`); anything else is a miss, parsed anew
and replaced.  A parse that the caches cannot serve is announced on stderr
(:mod:`runner.notice`).
"""

from __future__ import annotations

import functools
import hashlib
import os
import pickle
import re
import signal
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from codegen import cache
from codegen.errors import PickarmError
from codegen.st.comments import blank_comments
from runner import notice

#: Bumped when what is stored changes shape or where it comes from (3: the
#: trees of the dialect's grammar; the keys also hold that grammar's digest).
_FORMAT = "3"
FILE_MAGIC = "pickarm-blark-file"
POU_MAGIC = "pickarm-blark-pou"
#: The cache of :mod:`codegen.cache` holding the declarations' trees.
POU_CACHE = "blark-pou"

#: Below this many characters for blark's grammar, starting processes costs
#: more than it saves (a pool starts in ~30 ms; blark parses ~4,000 characters
#: a second).
PARALLEL_MIN_CHARS = 2000
#: From this many characters to parse the parse is announced on stderr
#: (:mod:`runner.notice`): about a second of blark's grammar on one core here,
#: some 30 ms of the dialect's, which the announcement does not tell apart.
ANNOUNCE_MIN_CHARS = 4000

#: A line where a top-level declaration of blark's grammar starts
#: (``_library_element_declaration``).  Every keyword here is one that blark's
#: IDENTIFIER refuses, so inside a declaration no line can start with one
#: outside a comment, a string or a pragma.
_DECLARATION = re.compile(
    r"^[ \t]*(?:FUNCTION_BLOCK|FUNCTIONBLOCK|FUNCTION|PROGRAM|TYPE|INTERFACE|VAR_GLOBAL"
    r"|ACTION|METHOD|PROPERTY)\b",
    re.M | re.I,
)


def cache_dir() -> Path:
    """Where the files' parse results are kept (:func:`codegen.cache.cache_dir`)."""
    return cache.cache_dir("blark")


def pou_cache_dir() -> Path:
    """Where the declarations' trees are kept."""
    return cache.cache_dir(POU_CACHE)


@functools.cache
def _versions() -> str:
    # start-up: importlib.metadata only where the version is asked
    from importlib.metadata import PackageNotFoundError, version

    found = []
    for name in ("blark", "lark"):
        try:
            found.append(f"{name}-{version(name)}")
        except PackageNotFoundError:
            found.append(f"{name}-?")
    return "\0".join(found)


@functools.cache
def _grammar_digest() -> str:
    """SHA-256 of the dialect's grammar and renames: its trees are what the
    entries hold."""
    from runner.backends.engine import dialect

    return hashlib.sha256(
        f"{dialect.GRAMMAR}\0{sorted(dialect.RENAMED.items())}".encode()
    ).hexdigest()


def cache_key(text: str) -> str:
    """The key of a file's result: SHA-256 over the format, blark's and lark's
    versions, the dialect grammar's digest and the source text."""
    h = hashlib.sha256(f"pickarm-engine-{_FORMAT}\0{_versions()}\0{_grammar_digest()}\0".encode())
    h.update(text.encode("utf-8"))
    return h.hexdigest()


def pou_key(text: str) -> str:
    """The key of one declaration's tree: as :func:`cache_key`, over the
    declaration's own text (as blark's comment pass leaves it)."""
    h = hashlib.sha256(
        f"pickarm-engine-pou-{_FORMAT}\0{_versions()}\0{_grammar_digest()}\0".encode()
    )
    h.update(text.encode("utf-8"))
    return h.hexdigest()


# ---------------------------------------------------------------- blark itself


def _syntax_error(exc: Exception, filename: str) -> PickarmError:
    line = getattr(exc, "line", None)
    where = f"{filename}:{line}" if line else filename
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return PickarmError(f"{where}: ST syntax error: {first}")


def parse_text(text: str, filename: str):
    """Parse ST text as one piece into blark's ``SourceCode``; raise
    PickarmError on a syntax error."""
    # start-up: blark only where the engine parses or reads its trees
    import blark

    result = blark.parse_source_code(text, fn=filename)
    if result.exception is not None:
        raise _syntax_error(result.exception, filename)
    return result.transform()


def _parser():
    # start-up: blark only where the engine parses or reads its trees
    from blark.parse import get_parser

    return get_parser()


def parse_tree(text: str):
    """blark's lark tree of ``text`` (already through blark's comment pass),
    from the rule blark starts a file with; raises lark's error."""
    return _parser().parse(text, start="iec_source")


def _dialect_to_bytes(text: str) -> bytes | None:
    """The pickled tree of one declaration by the dialect's grammar, or None
    where that grammar refuses it."""
    from runner.backends.engine import dialect

    try:
        tree = dialect.parse_tree(text)
    except Exception:  # lark's errors: refused, blark's grammar decides
        return None
    return pickle.dumps(tree, protocol=pickle.HIGHEST_PROTOCOL)


def _parse_to_bytes(text: str) -> bytes | None:
    """A pool worker's job: the pickled tree of one declaration by blark's
    grammar, or None if it does not parse on its own."""
    try:
        tree = parse_tree(text)
    except Exception:  # lark's errors; the whole file is parsed for the message
        return None
    return pickle.dumps(tree, protocol=pickle.HIGHEST_PROTOCOL)


# ---------------------------------------------------------------- declarations


@dataclass(frozen=True)
class Declaration:
    """One top-level piece of a file: its text, where it starts (character
    offset and lines before it) and its key."""

    text: str
    offset: int
    lines_before: int

    @functools.cached_property
    def key(self) -> str:
        return pou_key(self.text)


def split_declarations(processed: str) -> list[Declaration]:
    """``processed`` (a file after blark's comment pass) cut at the start of
    each line where a top-level declaration begins; what comes before the
    first (a header comment) is a piece of its own.  The pieces, joined,
    are ``processed``."""

    blank = blank_comments(processed, strings=True)
    starts = sorted({0} | {m.start() for m in _DECLARATION.finditer(blank)})
    starts = sorted({blank.rfind("\n", 0, s) + 1 for s in starts})
    pieces, lines = [], 0
    for start, end in zip(starts, starts[1:] + [len(processed)]):
        text = processed[start:end]
        if text:
            pieces.append(Declaration(text, start, lines))
        lines += text.count("\n")
    return pieces


_LINES = ("line", "end_line", "container_line", "container_end_line")
_OFFSETS = ("start_pos", "end_pos", "container_start_pos", "container_end_pos")
_COLUMNS = ("column", "end_column", "container_column", "container_end_column")
_META = frozenset(("empty",) + _LINES + _OFFSETS + _COLUMNS)
_STARTS = (
    "line",
    "column",
    "start_pos",
    "container_line",
    "container_column",
    "container_start_pos",
)
_ENDS = (
    "end_line",
    "end_column",
    "end_pos",
    "container_end_line",
    "container_end_column",
    "container_end_pos",
)


class _Unexpected(Exception):
    """A tree holds something the join does not know how to move."""


def _shift(tree, lines: int, offset: int) -> None:
    """Move every position in ``tree`` down by ``lines`` lines and ``offset``
    characters (a declaration starts at the start of a line, so columns stay)."""
    # start-up: blark only where the engine parses or reads its trees
    from lark import Token, Tree

    seen: set[int] = set()
    stack = [tree]
    while stack:
        node = stack.pop()
        if node is None or id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, Token):
            for name in ("line", "end_line"):
                if getattr(node, name) is not None:
                    setattr(node, name, getattr(node, name) + lines)
            for name in ("start_pos", "end_pos"):
                if getattr(node, name) is not None:
                    setattr(node, name, getattr(node, name) + offset)
        elif isinstance(node, Tree):
            meta = node._meta
            if meta is not None:
                attributes = vars(meta)
                if not attributes.keys() <= _META:
                    raise _Unexpected(sorted(attributes.keys() - _META))
                for name in _LINES:
                    if attributes.get(name) is not None:
                        attributes[name] += lines
                for name in _OFFSETS:
                    if attributes.get(name) is not None:
                        attributes[name] += offset
            stack.extend(node.children)
        else:
            raise _Unexpected(type(node).__name__)


def join_trees(trees: list):
    """The ``iec_source`` tree of the whole file from its declarations' trees,
    already moved into place: their children in order, and the positions
    lark gives a root (from its first child that has any to its last)."""
    # start-up: blark only where the engine parses or reads its trees
    from lark import Tree

    root = Tree("iec_source", [child for tree in trees for child in tree.children])
    meta = root.meta
    placed = [tree.meta for tree in trees if not tree.meta.empty]
    if placed:
        vars(meta).update(
            {k: v for k, v in vars(placed[0]).items() if k in _STARTS or k == "empty"}
        )
        vars(meta).update({k: v for k, v in vars(placed[-1]).items() if k in _ENDS or k == "empty"})
    return root


# ---------------------------------------------------------------- the caches


def _load_file_entry(key: str):
    payload = cache.load_verified(cache_dir() / f"{key}.pickle", FILE_MAGIC, key)
    if payload is None:
        return None
    try:
        # start-up: blark only where the engine parses or reads its trees
        from blark.transform import SourceCode

        source = pickle.loads(payload)
    except Exception:  # an entry from an incompatible blark: rebuilt
        return None
    return source if isinstance(source, SourceCode) else None


def _load_pou_entry(key: str) -> bytes | None:
    """The pickled tree of a declaration, if its entry verifies and holds one."""
    payload = cache.load_verified(pou_cache_dir() / f"{key}.pickle", POU_MAGIC, key)
    if payload is None or _tree_of(payload) is None:
        return None
    return payload


def _tree_of(payload: bytes):
    """The ``iec_source`` tree a payload holds, or None."""
    try:
        # start-up: blark only where the engine parses or reads its trees
        from lark import Tree

        tree = pickle.loads(payload)
    except Exception:  # an entry from an incompatible lark: rebuilt
        return None
    return tree if isinstance(tree, Tree) and tree.data == "iec_source" else None


def _store(directory: Path, magic: str, key: str, payload: bytes, limit: int) -> bool:
    entry = directory / f"{key}.pickle"
    stored = cache.store_verified(entry, magic, key, payload)
    if stored:
        cache.prune(directory, limit)
    return stored


# ---------------------------------------------------------------- parsing many


def available_cores() -> int:
    """The processors this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _quiet_worker() -> None:
    """A pool worker dies at once on the signals that end pickarm (the
    parent reports them), instead of running pickarm's handlers; one the
    parent ignores (a background job's SIGINT) it ignores too."""

    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(s) is not signal.SIG_IGN:
            signal.signal(s, signal.SIG_DFL)


def _pool(workers: int):
    """A process pool of ``workers``; raises OSError (or the like) where
    processes cannot be started."""
    # start-up: a process pool only for a parse in parallel
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context(), initializer=_quiet_worker
    )


@dataclass
class ParseStats:
    """What a :func:`parse_files` or :func:`parse_declarations` call did (for
    the notice, the tests and the benchmark)."""

    #: Declarations parsed (not found in the cache).
    parsed: int = 0
    #: Of them, those the dialect's grammar parsed (the rest went to blark's).
    dialect: int = 0
    #: Processes that parsed them: 1 when this process did.
    processes: int = 1
    #: Why the pool was given up, if it was (its error).
    fallback: str = ""
    #: Entries that could not be stored.
    uncached: int = 0


def parse_declarations(
    texts: list[str], jobs: int | None = None, progress=None, stats: ParseStats | None = None
) -> list[bytes | None]:
    """The pickled tree of each text (None where it does not parse), in
    order: by the dialect's grammar here, and what it refuses by blark's, in
    a pool of ``jobs`` processes (default: one per core) when there is enough
    of it, else here.  ``progress(n)`` is told each finished text's length."""
    stats = stats if stats is not None else ParseStats()
    jobs = available_cores() if jobs is None else max(1, jobs)
    results: list[bytes | None] = [None] * len(texts)
    refused = []
    for i, text in enumerate(texts):
        results[i] = _dialect_to_bytes(text)
        if results[i] is None:
            refused.append(i)
        else:
            stats.dialect += 1
            if progress is not None:
                progress(len(text))
    todo = sorted(refused, key=lambda i: -len(texts[i]))  # largest first
    workers = min(jobs, len(todo))
    if workers > 1 and sum(len(texts[i]) for i in todo) >= PARALLEL_MIN_CHARS:
        todo = _parse_in_pool(texts, todo, workers, results, progress, stats)
    for i in todo:
        results[i] = _parse_to_bytes(texts[i])
        if progress is not None:
            progress(len(texts[i]))
    stats.parsed = len(texts)
    return results


def _parse_in_pool(texts, todo, workers, results, progress, stats) -> list[int]:
    """Parse ``todo`` in a pool; returns what is left for this process when
    the pool cannot start or breaks."""
    # start-up: a process pool only for a parse in parallel
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    _parser()  # built once here: forked workers inherit it
    before = set(multiprocessing.active_children())
    done: set[int] = set()
    pool = None
    try:
        pool = _pool(workers)
        futures = {pool.submit(_parse_to_bytes, texts[i]): i for i in todo}
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                i = futures[future]
                results[i] = future.result()
                done.add(i)
                if progress is not None:
                    progress(len(texts[i]))
    except (OSError, NotImplementedError, BrokenProcessPool, pickle.PicklingError) as exc:
        stats.fallback = f"{type(exc).__name__}: {exc}"
        _end_pool(pool, before)
        return [i for i in todo if i not in done]
    except BaseException:
        _end_pool(pool, before)
        raise
    pool.shutdown(wait=True)
    stats.processes = workers
    return []


#: The longest the end of a pool may take, in seconds: its workers are
#: ended (SIGTERM, then SIGKILL) and reaped within it, before the exception
#: that ended the pool goes on, so no worker outlives the call.
END_POOL_BOUND_S = 10.0


def _end_pool(pool, before: set) -> None:
    """Stop a pool that will not finish: its workers are ended, not awaited,
    and reaped before this returns (bounded by :data:`END_POOL_BOUND_S`)."""
    # start-up: a process pool only for a parse in parallel
    import multiprocessing
    import time

    if pool is None:
        return
    deadline = time.monotonic() + END_POOL_BOUND_S

    def ours() -> set:
        # the pool's own table, and any child started since (the pool's manager
        # may start a worker meanwhile; one still starting runs the parent's
        # handlers until its initializer ran, so what outlives SIGTERM gets SIGKILL)
        table = set((getattr(pool, "_processes", None) or {}).values())
        return table | (set(multiprocessing.active_children()) - before)

    for process in ours():
        process.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    # the manager thread joins the workers too: let it finish first, so that
    # two threads never wait for the same child (one would miss its exit)
    manager = getattr(pool, "_executor_manager_thread", None)
    if manager is not None:
        manager.join(timeout=max(0.0, deadline - time.monotonic()) / 2)
    while True:
        left = [p for p in ours() if p.is_alive()]
        if not left or time.monotonic() >= deadline:
            break
        for process in left:
            process.terminate()
            process.join(timeout=min(1.0, max(0.0, deadline - time.monotonic())))
            if process.is_alive():
                process.kill()
                process.join(timeout=min(5.0, max(0.0, deadline - time.monotonic())))


# ---------------------------------------------------------------- files


@dataclass
class _Pending:
    """A file whose result was not in the cache."""

    index: int
    filename: str
    text: str
    key: str
    comments: list
    declarations: list[Declaration]


def parse_files(
    files: list[tuple[str, str]],
    *,
    use_cache: bool = True,
    jobs: int | None = None,
    stats: ParseStats | None = None,
) -> list[tuple[Any, bool]]:
    """blark's ``SourceCode`` of each ``(filename, text)``, through the caches,
    with whether it came from the file cache.  Raises PickarmError at the
    first file (in order) with a syntax error."""
    stats = stats if stats is not None else ParseStats()
    results: list = [None] * len(files)
    pending: list[_Pending] = []
    for index, (filename, text) in enumerate(files):
        key = cache_key(text)
        source = _load_file_entry(key) if use_cache else None
        if source is not None:
            cache.mark_used(cache_dir() / f"{key}.pickle")
            results[index] = (source, True)
        else:
            # start-up: blark only where the engine parses or reads its trees
            from blark import util

            comments, processed = util.find_and_clean_comments(text)
            pending.append(
                _Pending(index, filename, text, key, comments, split_declarations(processed))
            )
    if not pending:
        return results

    # declaration key -> its pickled tree (None: it does not parse on its own)
    trees: dict[str, bytes | None] = {}
    missing: dict[str, str] = {}
    for declaration in (d for p in pending for d in p.declarations):
        key = declaration.key
        if key in trees or key in missing:
            continue
        payload = _load_pou_entry(key) if use_cache else None
        if payload is not None:
            cache.mark_used(pou_cache_dir() / f"{key}.pickle")
            trees[key] = payload
        else:
            missing[key] = declaration.text
    if not missing:
        return _finish(pending, trees, results, use_cache, stats)

    texts = list(missing.values())
    size = sum(map(len, texts))
    with notice.step(
        "parsing the PLC program for the embedded engine",
        cache_dir(),
        total=size,
        show=size >= ANNOUNCE_MIN_CHARS,
    ) as step:
        for key, payload in zip(missing, parse_declarations(texts, jobs, step.advance, stats)):
            trees[key] = payload
            if (
                payload is not None
                and use_cache
                and not _store(pou_cache_dir(), POU_MAGIC, key, payload, cache.LIMITS[POU_CACHE])
            ):
                stats.uncached += 1
        results = _finish(pending, trees, results, use_cache, stats)
        step.not_cached = not use_cache or stats.uncached > 0
        step.detail = (
            f"{len(texts)} POU{'s' if len(texts) != 1 else ''}, "
            f"{stats.processes} process{'es' if stats.processes != 1 else ''}"
        )
    return results


def _finish(
    pending: list[_Pending], trees: dict, results: list, use_cache: bool, stats: ParseStats
) -> list:
    """Join each pending file's trees, transform and store the result; a
    file with a declaration that did not parse alone is parsed whole."""
    for p in pending:
        source = None
        if all(trees.get(d.key) is not None for d in p.declarations):
            source = _assemble(p, trees)
        if source is None:
            source = parse_text(p.text, p.filename)  # raises the syntax error
        payload = pickle.dumps(source, protocol=pickle.HIGHEST_PROTOCOL)
        if use_cache and not _store(cache_dir(), FILE_MAGIC, p.key, payload, cache.LIMITS["blark"]):
            stats.uncached += 1
        # What a warm run will read: pickling drops the end positions of lark's
        # tokens (lark's Token.__reduce__), so a cold run gets the same.
        results[p.index] = (pickle.loads(payload), False)
    return results


def _assemble(p: _Pending, trees: dict):
    """The file's ``SourceCode`` from its declarations' trees, or None when
    a tree holds what :func:`_shift` does not know how to move."""
    # start-up: blark only where the engine parses or reads its trees
    from blark import transform as tf

    placed = []
    for d in p.declarations:
        tree = _tree_of(trees[d.key])  # a fresh copy: the shift and the transformer change it
        if tree is None:
            return None
        try:
            _shift(tree, d.lines_before, d.offset)
        except _Unexpected:
            return None
        placed.append(tree)
    return tf.transform(
        source_code=p.text,
        tree=join_trees(placed),
        comments=p.comments,
        line_map=None,
        filename=Path(p.filename),
    )


def parse_text_cached(text: str, filename: str, *, use_cache: bool = True):
    """One file through the caches (:func:`parse_files`); returns
    ``(source_code, from_cache)``."""
    return parse_files([(filename, text)], use_cache=use_cache)[0]
