"""The engine's parse (runner/backends/engine/parse.py): per-POU trees, by the
dialect's grammar (runner/backends/engine/dialect.py) or else by blark's in
parallel, joined into blark's whole-file result, through verified caches.

The reference everywhere is blark's own whole-file parse,
``blark.parse_source_code(text).transform()``, after the pickle round trip
every cached result goes through; results are compared attribute by
attribute (line numbers, columns, offsets and comments included), not only
with the dataclasses' ``==``, which skips positions.
"""

from __future__ import annotations

import os
import pickle
import re
import shutil
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import lark
import pytest

from codegen.errors import PickarmError
from runner.backends.engine import parse
from runner.backends.engine.tables import is_generated_table_file

REPO = Path(__file__).resolve().parents[2]


def every_st_file() -> list[tuple[str, str]]:
    """(path, text) of every hand-written .st of plc/ and tests/fixtures/; not
    plc/openplc/, the OpenPLC resource the Modbus map generates for matiec (its
    CONFIGURATION is not for the engine, which runs plc/softplc/)."""
    plc = REPO / "plc"
    paths = sorted(
        p for p in plc.rglob("*.st") if p.relative_to(plc).parts[0] != "openplc"
    ) + sorted((REPO / "tests" / "fixtures").rglob("*.st"))
    out = []
    for path in paths:
        text = path.read_text(encoding="utf-8")
        if not is_generated_table_file(path, text):
            out.append((str(path.relative_to(REPO)), text))
    return out


def _whole_file(item: tuple[str, str]) -> bytes:
    import blark

    name, text = item
    return pickle.dumps(blark.parse_source_code(text, fn=name).transform())


def whole_file_reference(items) -> list:
    """blark's whole-file results, computed in processes (it takes a while)."""
    with ProcessPoolExecutor(max_workers=2) as pool:
        return [pickle.loads(b) for b in pool.map(_whole_file, items)]


def differences(a, b, path: str = "", out: list | None = None) -> list[str]:
    """Where ``a`` and ``b`` differ, walking every attribute (dataclass
    fields that ``==`` skips, lark tokens' positions, dict order)."""
    out = [] if out is None else out
    if len(out) >= 5:
        return out
    if type(a) is not type(b):
        out.append(f"{path}: {type(a).__name__} != {type(b).__name__}")
    elif isinstance(a, lark.Token):
        for slot in lark.Token.__slots__:
            if getattr(a, slot, None) != getattr(b, slot, None):
                out.append(
                    f"{path}.{slot}: {getattr(a, slot, None)!r} != {getattr(b, slot, None)!r}"
                )
    elif isinstance(a, (str, int, float, bool, type(None), bytes, Path)):
        if a != b:
            out.append(f"{path}: {a!r} != {b!r}")
    elif isinstance(a, (list, tuple)):
        if len(a) != len(b):
            out.append(f"{path}: {len(a)} items != {len(b)}")
        for i, (x, y) in enumerate(zip(a, b)):
            differences(x, y, f"{path}[{i}]", out)
    elif isinstance(a, dict):
        if list(a) != list(b):
            out.append(f"{path}: keys {list(a)} != {list(b)}")
        else:
            for k in a:
                differences(a[k], b[k], f"{path}.{k}", out)
    elif hasattr(a, "__dict__"):
        differences(vars(a), vars(b), f"{path}<{type(a).__name__}>", out)
    elif a != b:
        out.append(f"{path}: {a!r} != {b!r}")
    return out


def assert_same(ours, reference, name=""):
    diff = differences(reference, pickle.loads(pickle.dumps(ours)))
    assert not diff, f"{name}: " + "; ".join(diff)


@pytest.fixture
def xdg(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    return tmp_path / "xdg"


# ---------------------------------------------------------------- every file


@pytest.fixture(scope="module")
def every_file(tmp_path_factory):
    """Every file, blark's whole-file results, and one cold parallel parse of
    all of them into a cache of their own: (items, reference, cache home,
    results, stats)."""
    items = every_st_file()
    assert len(items) >= 10 and any(n.startswith("plc/") for n, _ in items)
    reference = whole_file_reference(items)
    home = tmp_path_factory.mktemp("xdg")
    stats = parse.ParseStats()
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_CACHE_HOME", str(home))
        results = parse.parse_files(items, jobs=2, stats=stats)
    return items, reference, home, results, stats


@pytest.mark.slow
def test_the_per_pou_parse_equals_blark_on_every_file(every_file, monkeypatch):
    items, reference, home, results, stats = every_file
    # every declaration of the project is in the dialect: none left for blark
    assert stats.parsed > len(items) and stats.dialect == stats.parsed
    assert stats.processes == 1 and not stats.fallback
    for (name, _), (ours, hit), ref in zip(items, results, reference):
        assert not hit
        assert_same(ours, ref, name)
    # and warm: every file from its entry, the same again
    monkeypatch.setenv("XDG_CACHE_HOME", str(home))
    for (name, _), (ours, hit), ref in zip(items, parse.parse_files(items), reference):
        assert hit
        assert_same(ours, ref, name)


@pytest.mark.slow
def test_from_the_pou_cache_alone_the_result_is_the_same(every_file, tmp_path, monkeypatch):
    items, reference, home, _, _ = every_file
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    shutil.copytree(home / "pickarm" / parse.POU_CACHE, parse.pou_cache_dir())  # no file entries
    stats = parse.ParseStats()
    results = parse.parse_files(items, stats=stats)
    assert stats.parsed == 0
    for (name, _), (ours, hit), ref in zip(items, results, reference):
        assert not hit
        assert_same(ours, ref, name)


@pytest.mark.slow
def test_the_serial_per_pou_parse_equals_blark(every_file, xdg):
    items, reference = every_file[:2]
    name, text = next((n, t) for n, t in items if n == "plc/pa_types.st")
    stats = parse.ParseStats()
    ((ours, _),) = parse.parse_files([(name, text)], jobs=1, stats=stats)
    blocks = len(re.findall(r"^TYPE\b", text, re.M))
    assert (
        stats.processes == 1 and stats.parsed == 1 + blocks
    )  # its header comment and each TYPE block
    assert_same(ours, reference[[n for n, _ in items].index(name)], name)


# ---------------------------------------------------------------- the cut


def test_declarations_join_back_into_the_text():
    for _, text in every_st_file():
        from blark import util

        processed = util.find_and_clean_comments(text)[1]
        pieces = parse.split_declarations(processed)
        assert "".join(p.text for p in pieces) == processed
        for p in pieces:
            assert processed[p.offset :].startswith(p.text)
            assert p.lines_before == processed[: p.offset].count("\n")
            assert p.offset == 0 or processed[p.offset - 1] == "\n"


TRICKY = {
    "keywords in comments, strings and pragmas": (
        "(* FUNCTION_BLOCK Old\nEND_FUNCTION_BLOCK *)\n"
        "FUNCTION F : INT\nVAR_INPUT s : STRING; END_VAR\n"
        "s := 'x\nPROGRAM in a string';\n{attribute 'a'\nTYPE}\n F := 1;\nEND_FUNCTION\n"
        "// PROGRAM P\nfunction g : INT\n  g := 2;\nEND_FUNCTION\n"
    ),
    "CRLF line ends and no final line end": (
        "TYPE T1 : INT; END_TYPE\r\n\r\nTYPE T2 : ARRAY[1..3] OF REAL; END_TYPE"
    ),
    "only comments": "(* nothing here *)\n\n// nor here\n",
    "nothing at all": "",
    "semicolons between declarations": (
        "TYPE A : INT; END_TYPE;\n;\nFUNCTION_BLOCK B\nVAR x : A; END_VAR\nx := x + 1;\n"
        "END_FUNCTION_BLOCK;\n  PROGRAM C\nVAR b : B; END_VAR\nb();\nEND_PROGRAM\n"
    ),
    "nested comments": "(* a (* b *) c *)\nFUNCTION F : INT\n(* (* *) *)F := 1;\nEND_FUNCTION\n",
}


@pytest.mark.parametrize("name", TRICKY)
@pytest.mark.slow
def test_tricky_texts_parse_as_blark_parses_them(xdg, name):
    import blark

    text = TRICKY[name]
    reference = pickle.loads(pickle.dumps(blark.parse_source_code(text, fn="t.st").transform()))
    ((ours, _),) = parse.parse_files([("t.st", text)], jobs=2)
    assert_same(ours, reference, name)


def test_a_syntax_error_reads_as_a_whole_file_parse_reports_it(xdg):
    text = "FUNCTION F : INT\nF := 1;\nEND_FUNCTION\n\nFUNCTION G : INT\nG := ;\nEND_FUNCTION\n"
    with pytest.raises(PickarmError) as whole:
        parse.parse_text(text, "bad.st")
    with pytest.raises(PickarmError) as ours:
        parse.parse_files([("bad.st", text)])
    assert str(ours.value) == str(whole.value)
    assert str(ours.value).startswith("bad.st:6: ST syntax error")
    assert not list(parse.cache_dir().glob("*.pickle"))  # nothing stored for the file


@pytest.mark.slow
def test_editing_one_pou_reparses_only_that_pou(xdg):
    import blark

    text = (REPO / "plc" / "pa_types.st").read_text(encoding="utf-8")
    parse.parse_files([("pa_types.st", text)], jobs=1)
    edited = text.replace("HomeHz    : REAL;", "HomeHz    : LREAL;")
    assert edited != text
    stats = parse.ParseStats()
    ((ours, hit),) = parse.parse_files([("pa_types.st", edited)], stats=stats)
    assert not hit and stats.parsed == 1
    reference = pickle.loads(
        pickle.dumps(blark.parse_source_code(edited, fn="pa_types.st").transform())
    )
    assert_same(ours, reference)


def test_a_pou_entry_is_keyed_by_its_own_text_and_blarks_version(monkeypatch):
    key = parse.pou_key("TYPE T : INT; END_TYPE\n")
    assert key != parse.pou_key("TYPE T : DINT; END_TYPE\n")
    monkeypatch.setattr(parse, "_versions", lambda: "blark-9.9\0lark-1.2.2")
    assert parse.pou_key("TYPE T : INT; END_TYPE\n") != key


# ---------------------------------------------------------------- the pool

#: Enough text for a pool (parse.PARALLEL_MIN_CHARS), little to parse, and
#: outside the dialect (a simple type declaration), so blark's grammar parses it.
SOME = [f"TYPE T{k} : DINT := {k}; END_TYPE\n" + "(* pad *)\n" * 60 for k in range(4)]


def _serial(texts):
    return [parse._parse_to_bytes(t) for t in texts]


@pytest.mark.slow
def test_the_pool_returns_what_a_serial_parse_returns():
    stats = parse.ParseStats()
    got = parse.parse_declarations(SOME, jobs=2, stats=stats)
    assert stats.processes == 2 and not stats.fallback
    assert [pickle.loads(b) for b in got] == [pickle.loads(b) for b in _serial(SOME)]


@pytest.mark.slow
def test_a_forbidden_fork_falls_back_to_this_process(monkeypatch):
    def no_fork():
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "fork", no_fork)
    stats = parse.ParseStats()
    got = parse.parse_declarations(SOME, jobs=2, stats=stats)
    assert stats.processes == 1 and "PermissionError" in stats.fallback
    assert [pickle.loads(b) for b in got] == [pickle.loads(b) for b in _serial(SOME)]


_PARENT = os.getpid()
_REAL_PARSE = parse._parse_to_bytes


def _dying_parse(text):
    """A worker's job that ends its worker (here, in pytest, it parses)."""
    if os.getpid() != _PARENT:
        os._exit(3)
    return _REAL_PARSE(text)


@pytest.mark.slow
def test_a_worker_that_dies_leaves_the_rest_to_this_process(monkeypatch):
    monkeypatch.setattr(parse, "_parse_to_bytes", _dying_parse)
    stats = parse.ParseStats()
    got = parse.parse_declarations(SOME, jobs=2, stats=stats)
    assert "BrokenProcessPool" in stats.fallback
    assert [pickle.loads(b) for b in got] == [pickle.loads(b) for b in _serial(SOME)]


def test_an_interrupt_ends_the_workers_and_goes_on(monkeypatch):
    import concurrent.futures
    import multiprocessing

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(concurrent.futures, "wait", interrupted)
    before = set(multiprocessing.active_children())
    with pytest.raises(KeyboardInterrupt):
        parse.parse_declarations(SOME, jobs=2)
    assert set(multiprocessing.active_children()) <= before  # its workers ended and reaped


@pytest.mark.parametrize("at", [1, 2, 3])
def test_the_pools_end_reaps_every_worker_wherever_the_interrupt_comes(monkeypatch, at):
    """Issue 22, class 9: the workers are joined (bounded) before the
    interrupt goes on, at the first wait or after some results came in, so
    no assertion after it can see one alive: no patience needed."""
    import concurrent.futures
    import multiprocessing

    real = concurrent.futures.wait
    calls = []

    def interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) >= at:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(concurrent.futures, "wait", interrupted)
    before = set(multiprocessing.active_children())
    try:
        parse.parse_declarations(SOME * 3, jobs=2)
    except KeyboardInterrupt:
        pass
    else:  # the pool finished in fewer waits than ``at``: nothing was interrupted
        assert len(calls) < at
    assert calls  # the pool ran
    assert set(multiprocessing.active_children()) <= before


def _acts(signum, frame) -> None:
    """A handler like pickarm's (runner.signals), which a worker must not run."""
    raise SystemExit(128 + signum)


def _dispositions(queue, ignore_sigint: bool) -> None:
    import signal

    # the parent's dispositions as pickarm leaves them, whatever this test
    # process inherited (a background job's SIGINT is ignored, nohup's SIGHUP)
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, _acts)
    if ignore_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    parse._quiet_worker()
    queue.put([signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)])


@pytest.mark.parametrize("ignored", (False, True))
def test_a_worker_dies_on_the_signals_the_parent_would_act_on(ignored):
    import multiprocessing
    import signal

    queue = multiprocessing.Queue()
    child = multiprocessing.Process(target=_dispositions, args=(queue, ignored))
    child.start()
    got = queue.get(timeout=30)
    child.join()
    assert got == [signal.SIG_IGN if ignored else signal.SIG_DFL, signal.SIG_DFL, signal.SIG_DFL]


def test_one_core_parses_here_without_a_pool(monkeypatch):
    monkeypatch.setattr(parse, "available_cores", lambda: 1)
    monkeypatch.setattr(parse, "_pool", lambda workers: pytest.fail("a pool on one core"))
    stats = parse.ParseStats()
    got = parse.parse_declarations(SOME, stats=stats)
    assert stats.processes == 1 and not stats.fallback and all(got)


def test_a_small_parse_starts_no_pool(monkeypatch):
    monkeypatch.setattr(parse, "_pool", lambda workers: pytest.fail("a pool for a few characters"))
    assert all(
        parse.parse_declarations(["TYPE A : INT; END_TYPE\n", "TYPE B : INT; END_TYPE\n"], jobs=2)
    )


def test_a_declaration_that_does_not_parse_alone_is_none():
    got = parse.parse_declarations(
        ["TYPE A : INT; END_TYPE\n", "FUNCTION F : INT\nF := ;\n"], jobs=1
    )
    assert got[0] is not None and got[1] is None


# ---------------------------------------------------------------- verified entries


def _entries(xdg_root: Path) -> tuple[list[Path], list[Path]]:
    return (
        sorted(parse.cache_dir().glob("*.pickle")),
        sorted(parse.pou_cache_dir().glob("*.pickle")),
    )


def _spoil(entry: Path, how: str, other: Path) -> None:
    if how == "truncated":
        entry.write_bytes(entry.read_bytes()[:-100])
    elif how == "garbled":
        raw = bytearray(entry.read_bytes())
        raw[-50] ^= 0xFF
        entry.write_bytes(bytes(raw))
    elif how == "garbled header":
        data = entry.read_bytes()
        entry.write_bytes(data.replace(b" ", b"  ", 1))
    elif how == "swapped":
        entry.write_bytes(other.read_bytes())
    elif how == "a directory":
        entry.unlink()
        (entry / "inside").mkdir(parents=True)
    elif how == "an old plain pickle":
        entry.write_bytes(entry.read_bytes().partition(b"\n")[2])
    else:
        raise AssertionError(how)


SPOILS = ("truncated", "garbled", "garbled header", "swapped", "a directory", "an old plain pickle")
TWO_FILES = [
    ("a.st", "TYPE TA : INT; END_TYPE\nFUNCTION FA : INT\nFA := 1;\nEND_FUNCTION\n"),
    ("b.st", "TYPE TB : DINT; END_TYPE\nFUNCTION FB : INT\nFB := 2;\nEND_FUNCTION\n"),
]


@pytest.mark.parametrize("how", SPOILS)
@pytest.mark.parametrize("kind", ("file", "pou"))
@pytest.mark.slow
def test_a_spoiled_entry_is_a_miss_rebuilt_and_replaced(xdg, how, kind):
    import blark

    first = parse.parse_files(TWO_FILES)
    files, pous = _entries(xdg)
    assert len(files) == 2 and len(pous) == 4
    victims = files if kind == "file" else pous
    a_key = (
        parse.cache_key(TWO_FILES[0][1])
        if kind == "file"
        else parse.split_declarations(TWO_FILES[0][1])[0].key
    )
    victim = next(p for p in victims if p.stem == a_key)
    other = next(p for p in victims if p != victim)
    _spoil(victim, how, other)
    if kind == "pou":
        for entry in files:
            entry.unlink()  # so that the POU entries are read
    stats = parse.ParseStats()
    again = parse.parse_files(TWO_FILES, stats=stats)
    assert [hit for _, hit in again] == ([False, True] if kind == "file" else [False, False])
    assert stats.parsed == (0 if kind == "file" else 1)
    for (name, text), (ours, _) in zip(TWO_FILES, again):
        assert_same(
            ours, pickle.loads(pickle.dumps(blark.parse_source_code(text, fn=name).transform()))
        )
    assert victim.is_file()  # replaced by a good entry
    assert [hit for _, hit in parse.parse_files(TWO_FILES)] == [True, True]
    assert differences(first[0][0], parse.parse_files(TWO_FILES)[0][0]) == []


def test_an_entry_is_checked_before_it_is_unpickled(xdg, monkeypatch):
    parse.parse_files(TWO_FILES[:1])
    (entry,) = parse.cache_dir().glob("*.pickle")
    raw = entry.read_bytes()
    head, _, _payload = raw.partition(b"\n")
    # a pickle that would run code, behind the right header's words but not its hash
    evil = pickle.dumps(
        type("Evil", (), {"__reduce__": lambda self: (pytest.fail, ("unpickled",))})()
    )
    entry.write_bytes(head + b"\n" + evil)
    loads, real_loads = [], pickle.loads
    monkeypatch.setattr(parse.pickle, "loads", lambda b: loads.append(b) or real_loads(b))
    ((_, hit),) = parse.parse_files(TWO_FILES[:1])
    assert not hit and evil not in loads


# ---------------------------------------------------------------- the dialect's grammar


def _declarations(text: str) -> list[str]:
    from blark import util

    return [d.text for d in parse.split_declarations(util.find_and_clean_comments(text)[1])]


def _blark_tree(text: str):
    return pickle.loads(pickle.dumps(parse.parse_tree(text)))


def _named(tree):
    """``tree`` with each rule name as what it is to a transformer (its kind
    and text): lark's rule-name tokens carry their place in the grammar file,
    which is not blark's."""
    for subtree in tree.iter_subtrees():
        subtree.data = (
            type(subtree.data).__name__,
            getattr(subtree.data, "type", None),
            str(subtree.data),
        )
    return tree


#: Declarations in the dialect that the project's files do not all show:
#: every statement, operator, literal and block kind the grammar takes.
IN_DIALECT = {
    "a function: in-out, every operator, literal and loop": """FUNCTION F_Mix : REAL
VAR_INPUT
    a, b : INT := 16#7F;
    r : REAL := 1.5e-3;
END_VAR
VAR_IN_OUT
    acc : DINT;
END_VAR
VAR
    t : TIME := T#1s_500ms;
    u : TIME := T#-5s;
    k : UDINT;
END_VAR
acc := acc + INT_TO_DINT(a MOD b) * 2 - (3 / 1);
IF NOT (a > b) AND (a <= 10) OR (b >= -1) XOR (a <> b) THEN
    F_Mix := -2.5 + r;
ELSIF a = b THEN
    F_Mix := 1_000.5;
ELSIF a < b THEN
    F_Mix := 0.0;
ELSE
    F_Mix := -r;
END_IF;
WHILE k < 10 DO
    k := k + 1;
    IF k = 5 THEN EXIT; END_IF;
END_WHILE;
FOR k := 1 TO 10 BY 2 DO
    acc := acc - 1;
END_FOR;
FOR k := 10 TO 1 DO
    acc := acc * -1;
END_FOR
REPEAT
    k := k - 1;
UNTIL k = 0
END_REPEAT;
IF acc > 0 THEN RETURN; END_IF;
F_Mix := 2 * -1.5;
END_FUNCTION
""",
    "a function block: every block kind, calls, fields, cases": """FUNCTION_BLOCK FB_Mix
VAR_INPUT
    Execute : BOOL;
    Target : DINT := -100;
END_VAR
VAR_OUTPUT
    Done : BOOL;
END_VAR
VAR_IN_OUT
    Axis : T_Axis;
END_VAR
VAR CONSTANT
    LIMIT : DINT := 1000;
END_VAR
VAR
    State : E_State := S_IDLE;
    Timer : TON;
    Rows : T_Rows;
END_VAR
VAR_TEMP
    i : INT;
END_VAR
Timer(IN := Execute, PT := T#5ms);
CASE State OF
    S_IDLE, S_WAIT:
        IF Execute THEN State := S_BUSY; END_IF;
    S_BUSY:
        Axis.Pos := Axis.Pos + 1;
        Rows.Cell[i, 2].Done := TRUE;
        F_Log(Axis.Pos);
    1, 2:
        Done := FALSE;
    3:
    ELSE
        Done := FALSE;
END_CASE;
Done := Timer.Q;
END_FUNCTION_BLOCK
""",
    "a program with located variables": """PROGRAM P_Io
VAR
    Start AT %IX0.0 : BOOL;
    Speed AT %QD100 : DINT := 0;
    W1 AT %IW2 : WORD;
END_VAR
VAR
    Fb : FB_Mix;
END_VAR
Fb(Execute := Start);
Speed := Fb.Target;
END_PROGRAM
""",
    "a structure": """TYPE
    T_Axis : STRUCT
        Pos, Vel : DINT;
        Hz : REAL := 0.5;
        Ok : BOOL;
    END_STRUCT;
END_TYPE
""",
    "an enumeration": "TYPE E_State : (S_IDLE, S_WAIT, S_BUSY); END_TYPE\n",
    "an array type of two dimensions": "TYPE T_Grid : ARRAY[0..3, 1..16] OF REAL; END_TYPE\n",
    "comments everywhere": (
        "(* head (* nested *) *)\nFUNCTION F (* a *) : INT\nVAR_INPUT x (* b *) : INT; END_VAR\n"
        "F := x (* c *) + 1;\nEND_FUNCTION\n"
    ),
    "CRLF line ends": "FUNCTION F : INT\r\nVAR_INPUT x : INT; END_VAR\r\nF := x + 1;\r\nEND_FUNCTION\r\n",
    # texts with more than one reading in blark's grammar, where the dialect's
    # reading must be the one blark chooses
    "readings blark chooses among": """FUNCTION F : INT
VAR_INPUT
    x : INT; b : BOOL; w : WORD;
    q : BOOL := 1; r : BOOL := TRUE; s : BYTE := 0;
    d1 : TIME := T#1.5s; d2 : TIME := TIME#5ms; d3 : TIME := t#2m; d4 : TIME := T#1h2m3s4ms;
END_VAR
VAR_OUTPUT o : INT; END_VAR
CASE w OF 16#FF: x := 1; 16#0, 1: x := 2; END_CASE;
IF b THEN ELSE x := 1; END_IF;
IF b THEN x := 1; ELSIF b THEN ELSE END_IF
fb.m(x); x := fb.g(1) + a.b[2].c;
b := NOT (NOT b) AND NOT x = 1 OR (x MOD 2 = 0);
x := +1 + -x; x := 00; x := 1_0;
if b then x := 1; elsif not b then x := 2; end_if;
END_FUNCTION
""",
    "names as types, with and without a value": """TYPE T_S : STRUCT
    s : E_State := S_IDLE;
    a : T_Alias := 5;
    b : T_Axis;
END_STRUCT;
END_TYPE
FUNCTION_BLOCK B
VAR RETAIN
    a : T_Alias := 5;
    s : E_State := S_IDLE;
    c : T_Axis;
END_VAR
VAR_INPUT CONSTANT k : INT; END_VAR
a := 1;
END_FUNCTION_BLOCK
""",
}


@pytest.mark.parametrize("name", IN_DIALECT)
def test_the_dialect_makes_blarks_tree(name):
    from runner.backends.engine import dialect

    for text in _declarations(IN_DIALECT[name]):
        ours = pickle.loads(pickle.dumps(dialect.parse_tree(text)))
        diff = differences(_named(_blark_tree(text)), _named(ours))
        assert not diff, f"{name}: " + "; ".join(diff)


@pytest.mark.parametrize("name", IN_DIALECT)
def test_a_file_in_the_dialect_gets_blarks_result(xdg, name):
    import blark

    text = IN_DIALECT[name]
    stats = parse.ParseStats()
    ((ours, _),) = parse.parse_files([("t.st", text)], stats=stats)
    assert stats.dialect == stats.parsed == len(_declarations(text))
    reference = pickle.loads(pickle.dumps(blark.parse_source_code(text, fn="t.st").transform()))
    assert_same(ours, reference, name)


def _mutants(seeds: list[str], wanted: int, rng) -> list[str]:
    """Texts made from ``seeds`` by deleting, doubling or replacing one token,
    until ``wanted`` of them are in the dialect (the ones it refuses are
    dropped)."""
    from runner.backends.engine import dialect

    token = re.compile(r"\w+|:=|<>|<=|>=|\.\.|\S")
    found: list[str] = []
    for _ in range(100 * wanted):
        if len(found) == wanted:
            break
        seed = rng.choice(seeds)
        spans = [m.span() for m in token.finditer(seed)]
        (a, b), (c, d) = rng.choice(spans), rng.choice(spans)
        how = rng.randrange(3)
        middle = "" if how == 0 else f"{seed[a:b]} {seed[a:b]}" if how == 1 else seed[c:d]
        text = seed[:a] + middle + seed[b:]
        try:
            dialect.parse_tree(text)
        except Exception:
            continue
        found.append(text)
    return found


@pytest.mark.slow
def test_what_the_dialect_accepts_of_mutated_texts_is_blarks_tree():
    """Whatever the dialect's grammar accepts, blark's reads the same way:
    one-token edits of the texts above (most of which it refuses)."""
    import random

    from runner.backends.engine import dialect

    seeds = [d for text in IN_DIALECT.values() for d in _declarations(text) if "FUNCTION" in d]
    mutants = _mutants(seeds, 40, random.Random(19))
    assert len(mutants) == 40
    for text in mutants:
        ours = pickle.loads(pickle.dumps(dialect.parse_tree(text)))
        diff = differences(_named(_blark_tree(text)), _named(ours))
        assert not diff, f"{text!r}: " + "; ".join(diff)


def _in_a_function(body: str, inputs: str = "x : INT; b : BOOL; i : INT;") -> str:
    return f"FUNCTION F : INT\nVAR_INPUT {inputs} END_VAR\n{body}\nEND_FUNCTION\n"


#: ST that blark parses and the dialect's grammar must refuse: outside the
#: dialect, or read by blark in a way that the dialect's rules would not give.
OUTSIDE = {
    # blark reads the label as the boolean literal; a plain name here would be
    # an enumerated value, so TRUE is no name to the dialect
    "TRUE as a case label": _in_a_function("CASE b OF TRUE: x := 1; END_CASE;"),
    # blark has an empty statement and ";"+ after a statement: two readings
    "two semicolons after a statement": _in_a_function("x := 1;;"),
    "two semicolons after END_IF": _in_a_function("IF b THEN x := 1; END_IF;;"),
    "a typed case label": _in_a_function("CASE x OF E#A: x := 1; END_CASE;"),
    "a pointer": _in_a_function("x := 1;", "p : POINTER TO INT;"),
    "a string with a length": _in_a_function("x := 1;", "s : STRING(20);"),
    "a line comment": _in_a_function("x := 1; // one"),
    "a pragma": _in_a_function("{attribute 'hide'}\nx := 1;"),
    "an array declared inline": _in_a_function("x := 1;", "a : ARRAY[0..1] OF INT;"),
    "a chained assignment": _in_a_function("x := i := 1;"),
    "a variable named like a type": _in_a_function("int := 1;", "int : INT;"),
    "a dotted type name": _in_a_function("x := 1;", "y : Lib.T;"),
    "an empty VAR block": (
        "FUNCTION_BLOCK B\nVAR END_VAR\nVAR_INPUT x : INT; END_VAR\nx := 1;\nEND_FUNCTION_BLOCK\n"
    ),
}


@pytest.mark.parametrize("name", OUTSIDE)
def test_the_dialect_refuses_what_it_does_not_read_as_blark_does(xdg, name):
    import blark
    import lark

    from runner.backends.engine import dialect

    text = OUTSIDE[name]
    (declaration,) = _declarations(text)
    with pytest.raises(lark.exceptions.LarkError):
        dialect.parse_tree(declaration)
    stats = parse.ParseStats()
    ((ours, _),) = parse.parse_files([("t.st", text)], stats=stats)  # blark's grammar, alone
    assert stats.parsed == 1 and stats.dialect == 0
    reference = pickle.loads(pickle.dumps(blark.parse_source_code(text, fn="t.st").transform()))
    assert_same(ours, reference, name)


def test_the_true_case_label_is_blarks_boolean():
    """Why TRUE is refused as a name: blark's reading of it as a case label."""
    (declaration,) = _declarations(OUTSIDE["TRUE as a case label"])
    (label,) = _blark_tree(declaration).find_data("case_list")
    assert [c.data for c in label.children] == ["true"]


def test_a_file_of_both_kinds_parses_each_declaration_by_its_grammar(xdg):
    import blark

    text = IN_DIALECT["an enumeration"] + OUTSIDE["a pointer"] + IN_DIALECT["a structure"]
    stats = parse.ParseStats()
    ((ours, _),) = parse.parse_files([("t.st", text)], stats=stats)
    assert (stats.parsed, stats.dialect) == (3, 2)
    reference = pickle.loads(pickle.dumps(blark.parse_source_code(text, fn="t.st").transform()))
    assert_same(ours, reference)


def test_the_keys_hold_the_dialect_grammars_digest(monkeypatch):
    text = "TYPE E : (A, B); END_TYPE\n"
    keys = parse.pou_key(text), parse.cache_key(text)
    monkeypatch.setattr(parse, "_grammar_digest", lambda: "another grammar")
    assert parse.pou_key(text) != keys[0] and parse.cache_key(text) != keys[1]
