"""The notice of slow first-run steps (runner/notice.py) and where it is used:
the engine's parse (cold: said; warm: silent), ``simulate --json`` (stdout
stays one JSON document, stderr carries only the notice's lines) and
``pickarm prepare``."""

from __future__ import annotations

import io
import json
import re
import shutil
from pathlib import Path

import pytest

from codegen.config import load_config
from runner import PLC_DIR, notice
from runner.backends.engine import parse
from runner.backends.engine.backend import load_sources
from runner.cli.main import main
from runner.cli.prepare import hand_written_sources
from runner.sim import sim_plan

START = re.compile(
    r"^pickarm: parsing the PLC program for the embedded engine \(once for this "
    r"program; later runs reuse (.+)\) \.\.\.$"
)
DONE = re.compile(
    r"^pickarm: parsing the PLC program for the embedded engine: done in "
    r"\d+\.\d s \((\d+) POUs?, (\d+) process(?:es)?\)$"
)
#: The planner's note on every run of the shipped configuration (planning.method
#: auto), said once the run is done: the method it chose.
AUTO_NOTE = (
    "pickarm: note: planning.method auto -> blended, the fastest whose tables pass the motor check"
)


def _without_auto_note(err: str) -> list[str]:
    """stderr's lines before the planner's closing note, which must be there."""
    lines = err.splitlines()
    assert lines and lines[-1] == AUTO_NOTE, err
    return lines[:-1]


#: gcc's builds a fresh cache home makes, announced past a second each (the
#: C plant and scan loop; the engine's program compiled to C)
BUILDS = (
    "building the C plant and scan loop with gcc",
    "compiling the PLC program to machine code with gcc",
)


def _without_builds(lines: list[str]) -> list[str]:
    """``lines`` without the announced builds (a start and a done line each)."""
    kept = list(lines)
    for what in BUILDS:
        starts = [i for i, ln in enumerate(kept) if ln.startswith(f"pickarm: {what} (")]
        if starts:
            i = starts[0]
            assert kept[i + 1].startswith(f"pickarm: {what}: done in "), lines
            del kept[i : i + 2]
    return kept


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_step_says_what_it_does_and_when_it_is_done(tmp_path):
    out = io.StringIO()
    with notice.step("doing a thing", tmp_path / "cache", total=10, stream=out) as step:
        step.advance(4)
        step.detail = "4 parts"
    lines = out.getvalue().splitlines()
    assert lines == [
        f"pickarm: doing a thing (once for this program; later runs reuse "
        f"{tmp_path / 'cache'}) ...",
        lines[1],
    ]
    assert re.fullmatch(r"pickarm: doing a thing: done in \d+\.\d s \(4 parts\)", lines[1])


def test_a_path_below_the_working_directory_is_shown_relative(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert notice.shown_path(tmp_path / ".cache" / "x") == ".cache/x"
    assert notice.shown_path(Path("/elsewhere/x")) == "/elsewhere/x"


def test_a_failed_step_prints_no_completion_and_a_quiet_one_nothing(tmp_path):
    out = io.StringIO()
    with pytest.raises(RuntimeError), notice.step("failing", tmp_path, stream=out):
        raise RuntimeError("boom")
    assert out.getvalue().splitlines() == [
        f"pickarm: failing (once for this program; later runs reuse {tmp_path}) ..."
    ]
    quiet = io.StringIO()
    with notice.step("short", tmp_path, total=3, stream=quiet, show=False) as step:
        step.advance(3)
    assert quiet.getvalue() == ""


def test_a_step_that_could_not_store_says_later_runs_repeat_it(tmp_path):
    out = io.StringIO()
    with notice.step("doing", tmp_path, stream=out) as step:
        step.not_cached = True
    assert (
        out.getvalue()
        .splitlines()[1]
        .endswith(f"; could not be stored in {tmp_path}, so later runs repeat it")
    )


def test_on_a_terminal_a_bar_runs_between_the_two_lines(tmp_path):
    out = Terminal()
    with notice.step("doing", tmp_path, total=100, stream=out) as step:
        step.advance(50)
        step.advance(50)
    text = out.getvalue()
    assert "pickarm:" in text and "|" in text and "\r" in text  # tqdm drew and cleared
    assert text.splitlines()[0].startswith("pickarm: doing (once")
    # the bar's line is blanked, then the completion line is written over it
    assert text.rstrip("\n").rsplit("\r", 1)[-1].startswith("pickarm: doing: done in ")


def test_a_non_terminal_gets_the_two_lines_only(tmp_path):
    out = io.StringIO()
    with notice.step("doing", tmp_path, total=100, stream=out) as step:
        step.advance(100)
    assert "\r" not in out.getvalue() and len(out.getvalue().splitlines()) == 2


# ---------------------------------------------------------------- the engine's parse


@pytest.fixture
def xdg(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    return tmp_path / "xdg"


@pytest.mark.slow
def test_a_cold_parse_is_announced_and_a_warm_one_is_silent(xdg, capsys):
    sources = [PLC_DIR / "pa_types.st", PLC_DIR / "pa_move2.st"]  # above ANNOUNCE_MIN_CHARS
    assert sum(len(p.read_text(encoding="utf-8")) for p in sources) >= parse.ANNOUNCE_MIN_CHARS
    load_sources(sources)
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert out == "" and len(lines) == 2, err
    assert START.match(lines[0]).group(1) == str(xdg / "pickarm" / "blark")
    assert DONE.match(lines[1]), lines[1]
    _, _, hits = load_sources(sources)
    assert all(hits.values())
    assert capsys.readouterr() == ("", "")


@pytest.fixture(scope="module")
def warm_pou_entries():
    """The default cache's entries for the PLC program's declarations (parsed
    there first if they are not, which later runs then reuse)."""
    parse.parse_files(
        [(str(p), p.read_text(encoding="utf-8")) for p in hand_written_sources(PLC_DIR)]
    )
    return parse.pou_cache_dir()


def _seed_all_but_move2(warm_pou_entries, xdg) -> None:
    """A cache holding every declaration of the program but PA_Move2's: the
    next engine run parses that one (about a second) and nothing else."""
    target = xdg / "pickarm" / parse.POU_CACHE
    shutil.copytree(warm_pou_entries, target)
    from blark import util

    text = (PLC_DIR / "pa_move2.st").read_text(encoding="utf-8")
    (move2,) = [
        d
        for d in parse.split_declarations(util.find_and_clean_comments(text)[1])
        if "FUNCTION_BLOCK PA_Move2" in d.text
    ]
    assert len(move2.text) >= parse.ANNOUNCE_MIN_CHARS
    (target / f"{move2.key}.pickle").unlink()


@pytest.mark.slow
def test_simulate_json_keeps_stdout_pure_json_while_the_notice_goes_to_stderr(
    warm_pou_entries, xdg, tmp_path, monkeypatch, capsys
):
    _seed_all_but_move2(warm_pou_entries, xdg)
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--backend", "engine", "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["backend"] == "engine"
    said = _without_auto_note(err)
    lines, rest = said[:2], said[2:]
    assert len(lines) == 2 and START.match(lines[0]) and DONE.match(lines[1]), err
    assert DONE.match(lines[1]).group(1) == "1"  # only PA_Move2 was parsed
    # a fresh cache home builds the C plant and scan loop and the engine's
    # program too, announced the same way
    assert _without_builds(rest) == [], err
    # warm: nothing on stderr but the planner's note
    assert main(["simulate", "--backend", "engine", "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["backend"] == "engine" and _without_auto_note(err) == []


@pytest.mark.slow
def test_simulate_prints_the_same_notice_lines_without_json(
    warm_pou_entries, xdg, tmp_path, monkeypatch, capsys
):
    _seed_all_but_move2(warm_pou_entries, xdg)
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--backend", "engine"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("backend engine:")
    lines = _without_builds(_without_auto_note(err))
    assert len(lines) == 2 and START.match(lines[0]) and DONE.match(lines[1]), err


@pytest.mark.slow
def test_prepare_fills_the_parse_cache_and_then_only_checks_it(warm_pou_entries, xdg, capsys):
    _seed_all_but_move2(warm_pou_entries, xdg)
    files = len(hand_written_sources(PLC_DIR))
    assert files >= 5  # the library, the cycle, the I/O map
    assert main(["prepare"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith(
        f"parse cache: {files} files, 0 already parsed, {files} parsed now ({xdg}/pickarm/blark)\n"
    )
    plans = f"plan: the shipped configuration checked ({xdg}/pickarm/plans)\n"
    plans += f"engine program: native, built ({xdg}/pickarm/engine-c)\n"
    # built, planned and compiled for the first run
    assert out.endswith(f"C library: ready ({xdg}/pickarm/csim)\n{plans}")
    assert START.match(err.splitlines()[0]) and DONE.match(err.splitlines()[1])
    verdict = sim_plan.cache_dir() / f"{sim_plan.gate_key(load_config(None))}.gate.json"
    assert verdict.is_file()  # what the first simulation reads instead of planning
    assert main(["prepare", "--jobs", "1"]) == 0
    out, err = capsys.readouterr()
    assert out == (
        f"parse cache: {files} files, {files} already parsed, 0 parsed now ({xdg}/pickarm/blark)\n"
        f"C library: ready ({xdg}/pickarm/csim)\n{plans}"
    )
    assert err == ""
    # the first default simulation on the engine finds its compiled module and
    # its native program there
    built = {d: sorted((xdg / "pickarm" / d).iterdir()) for d in ("engine", "engine-c")}
    assert [len(entries) for entries in built.values()] == [1, 1]
    assert main(["simulate", "--backend", "engine", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["program"] == "native"
    assert {d: sorted((xdg / "pickarm" / d).iterdir()) for d in built} == built


def test_a_delayed_step_that_ends_first_says_nothing(tmp_path):
    import time

    out = io.StringIO()
    with notice.step("quick", tmp_path, stream=out, delay=5.0):
        pass
    assert out.getvalue() == ""
    with (
        pytest.raises(RuntimeError),
        notice.step("failing quickly", tmp_path, stream=out, delay=5.0),
    ):
        raise RuntimeError("boom")
    assert out.getvalue() == ""
    with notice.step("slow", tmp_path, stream=out, delay=0.05):
        time.sleep(0.3)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2 and lines[0].startswith("pickarm: slow (once") and "done in" in lines[1]


@pytest.mark.slow
def test_a_matiec_build_is_said_and_a_cached_one_is_not(matiec, tmp_path, capsys):
    from runner.backends.matiec import build as cbuild

    fixtures = Path(__file__).resolve().parent / "fixtures"
    sources = [fixtures / n for n in ("matiec_types.st", "matiec_fb.st", "matiec_prog.st")]
    cbuild.build(sources, 0.001, matiec, cache=tmp_path / "cache")
    err = capsys.readouterr().err
    lines = err.splitlines()
    # gcc -O3 takes seconds; should a fast machine build within the delay, it says nothing
    assert lines == [] or (
        len(lines) == 2
        and lines[0].startswith(
            "pickarm: building the PLC program with matiec and gcc (once for this program; "
            "later runs reuse "
        )
        and "done in" in lines[1]
    ), err
    cbuild.build(sources, 0.001, matiec, cache=tmp_path / "cache")
    assert capsys.readouterr().err == ""
