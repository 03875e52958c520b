"""runner/csim's library: our C warning-free, its enumerations and structs
checked against their Python definitions at load, its cache (key, checksum,
rebuild, bound), and the fall-back without a C compiler.  Needs gcc only."""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import run_json

from codegen import cache as caches
from codegen.cc import find_cc
from codegen.errors import PickarmError
from runner import csim
from runner.plant.faults import FAULT_KINDS
from runner.signals import LOOP_INPUTS, LOOP_OUTPUTS, RECORDER_KEYS, names

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def cc():
    try:
        return find_cc("the tests")
    except PickarmError as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def built(cc, tmp_path_factory) -> Path:
    return csim.build_library(tmp_path_factory.mktemp("csim"))


@pytest.mark.parametrize("source", csim.source_paths(), ids=lambda p: p.name)
def test_our_c_compiles_without_warnings(cc, source):
    done = subprocess.run(
        [
            cc,
            "-Wall",
            "-Wextra",
            "-Werror",
            "-fsyntax-only",
            "-I",
            str(csim.MOTOR_CSIM_DIR),
            str(source),
        ],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr


def test_every_c_file_is_listed():
    found = {p.name for p in csim.CSIM_DIR.iterdir() if p.suffix in (".c", ".h")}
    assert found == set(csim.SOURCE_FILES + csim.HEADER_FILES)
    found = {p.name for p in csim.MOTOR_CSIM_DIR.iterdir() if p.suffix in (".c", ".h")}
    assert found == set(csim.MOTOR_SOURCE_FILES + csim.MOTOR_HEADER_FILES)


@pytest.mark.slow
def test_the_c_enumerations_are_the_python_definitions(built):
    lib = csim.load_library(built)
    assert csim.read_names(lib, "pa_loop_input_names") == names(LOOP_INPUTS)
    assert csim.read_names(lib, "pa_loop_output_names") == names(LOOP_OUTPUTS)
    assert csim.read_names(lib, "pa_recorder_key_names") == names(RECORDER_KEYS)
    assert csim.read_names(lib, "pa_fault_kind_names") == (
        "estop",
        "drive_blocked",
        "lost_pulses",
        "limit",
    )
    assert tuple(k.name for k in FAULT_KINDS) == csim.read_names(lib, "pa_fault_kind_names")
    for c_name, mirror in csim.MIRRORS.items():
        assert lib.pa_sizeof(c_name.encode()) == ctypes.sizeof(mirror) > 0, c_name
    assert lib.pa_sizeof(b"no such struct") == 0


@pytest.mark.slow
def test_a_definition_that_drifts_from_c_is_refused_at_load(built, monkeypatch):
    swapped = ("drive_blocked", "estop", "lost_pulses", "limit")
    monkeypatch.setitem(csim.NAME_TABLES, "pa_fault_kind_names", swapped)
    with pytest.raises(RuntimeError, match="pa_fault_kind_names"):
        csim.load_library(built)


def test_a_mirror_of_another_size_is_refused_at_load(built, monkeypatch):
    class Short(ctypes.Structure):
        _fields_ = [("t", ctypes.c_double)]

    monkeypatch.setitem(csim.MIRRORS, "pa_event", Short)
    with pytest.raises(RuntimeError, match="pa_event"):
        csim.load_library(built)


def test_the_library_exports_only_the_api(built, cc):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm not found")
    done = subprocess.run([nm, "-D", "--defined-only", str(built)], capture_output=True, text=True)
    exported = {line.split()[-1] for line in done.stdout.splitlines() if line.strip()}
    assert exported and all(name.startswith("pa_") for name in exported), exported
    assert {"pa_gantry_new", "pa_loop_run", "pa_path_deviation"} <= exported


# ---------------------------------------------------------------- the cache


def copy_sources(tmp_path: Path) -> Path:
    folder = tmp_path / "csim-src"
    folder.mkdir()
    for path in csim.keyed_paths():
        shutil.copy2(path, folder / path.name)
    return folder


@pytest.mark.parametrize("name", [p.name for p in csim.keyed_paths()])
def test_the_key_covers_every_source_and_header(cc, tmp_path, monkeypatch, name):
    folder = copy_sources(tmp_path)
    monkeypatch.setattr(csim, "CSIM_DIR", folder)
    monkeypatch.setattr(csim, "MOTOR_CSIM_DIR", folder)
    before = csim.source_key(cc)
    with open(folder / name, "a", encoding="utf-8") as fh:
        fh.write("\n/* edited */\n")
    assert csim.source_key(cc) != before


def test_the_key_covers_the_flags(cc, monkeypatch):
    before = csim.source_key(cc)
    monkeypatch.setattr(csim, "CFLAGS", csim.CFLAGS[1:])
    assert csim.source_key(cc) != before


def sound(entry) -> bool:
    return caches.sealed(entry, csim.ENTRY_MAGIC, entry.name, csim.ENTRY_FILES)


@pytest.mark.slow
def test_an_entry_is_reused_and_a_damaged_one_rebuilt(cc, tmp_path):
    root = tmp_path / "cache"
    first = csim.build_library(root)
    stamp = first.stat().st_mtime_ns
    assert csim.build_library(root) == first and first.stat().st_mtime_ns == stamp
    good = first.read_bytes()
    first.write_bytes(good[:-100] + b"\0" * 100)  # a corrupt library: never loaded
    assert not sound(first.parent)
    again = csim.build_library(root)
    assert again == first and sound(again.parent)
    assert again.read_bytes() != good[:-100] + b"\0" * 100
    (again.parent / caches.MANIFEST).unlink()  # no manifest: rebuilt too
    assert sound(csim.build_library(root).parent)
    assert [p.name for p in root.iterdir()] == [first.parent.name]  # no build left behind


@pytest.mark.slow
def test_the_cache_keeps_its_bound(cc, tmp_path):
    root = tmp_path / "cache"
    root.mkdir()
    for i in range(caches.LIMITS["csim"] + 5):
        stale = root / f"old{i:02d}"
        stale.mkdir()
        os.utime(stale, (1_000_000 + i, 1_000_000 + i))
    built = csim.build_library(root)
    kept = sorted(p.name for p in root.iterdir())
    assert len(kept) == caches.LIMITS["csim"] and built.parent.name in kept
    assert "old00" not in kept and f"old{caches.LIMITS['csim'] + 4:02d}" in kept


@pytest.mark.slow
def test_a_cache_that_cannot_be_written_still_gives_a_library(cc, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory", encoding="utf-8")
    path = csim.build_library(blocker / "cache")  # mkdir fails even for root
    assert not path.is_relative_to(tmp_path) and path.is_file()
    assert csim.load_library(path).pa_sizeof(b"pa_burst") == 32
    shutil.rmtree(path.parent)


@pytest.mark.slow
def test_the_program_build_does_not_depend_on_runner_csim(matiec, cc, tmp_path, monkeypatch):
    """Editing the C plant or loop leaves every PLC build key as it is, and a
    program library holds none of runner/csim's code."""
    from runner.backends.matiec import build as cbuild

    fixtures = REPO / "tests" / "fixtures"
    sources = [fixtures / n for n in ("matiec_prog.st", "matiec_fb.st", "matiec_types.st")]
    text, _, _ = cbuild.prepare(sources, 0.001)
    before = cbuild.build_key(text, matiec, cc)
    folder = copy_sources(tmp_path)
    with open(folder / "plant.c", "a", encoding="utf-8") as fh:
        fh.write("\n/* edited */\n")
    monkeypatch.setattr(csim, "CSIM_DIR", folder)
    assert cbuild.build_key(text, matiec, cc) == before
    program = ctypes.CDLL(str(cbuild.build(sources, 0.001, matiec, cache=tmp_path / "m").library))
    assert hasattr(program, "pa_scan")
    for symbol in ("pa_gantry_new", "pa_loop_run", "pa_path_deviation"):
        assert not hasattr(program, symbol), symbol


# ---------------------------------------------------------------- without a C compiler

NO_CC = """
import json, sys
from codegen.errors import PickarmError
from runner import csim
from runner.sim import c_loop, path_kernel
from runner.sim.loop import Operator
from runner.plant.gantry import Gantry
from runner.plant.records import GantryParams
from codegen.config import load_config
out = {"kernel": path_kernel.path_kernel() is None}
try:
    csim.get_lib()
except PickarmError as exc:
    out["error"] = str(exc)
class Native:
    name = "native"
    def native_scan(self):
        raise AssertionError("not reached")
plant = Gantry(GantryParams.from_config(load_config(None)))
out["auto"] = c_loop.try_run(Native(), plant, Operator(1), 1e-3, 1.0) is None
try:
    c_loop.try_run(Native(), plant, Operator(1), 1e-3, 1.0, required=True)
except PickarmError as exc:
    out["required"] = str(exc)
print(json.dumps(out))
"""


def test_without_a_c_compiler_everything_falls_back_in_one_line(tmp_path):
    env = {
        **os.environ,
        "CC": str(tmp_path / "no-such-cc"),
        "XDG_CACHE_HOME": str(tmp_path / "xdg"),
    }
    out = run_json([sys.executable, "-c", NO_CC], cwd=REPO, env=env, timeout=120)
    message = f"C compiler {tmp_path / 'no-such-cc'} not found (the C scan loop needs gcc; set CC)"
    assert out == {
        "kernel": True,
        "error": message,
        "auto": True,
        "required": f"scan loop c: {message}",
    }


@pytest.mark.slow
def test_without_a_c_compiler_the_engine_measures_with_the_python_kernel(tmp_path, capsys):
    """The metrics' numbers do not depend on which kernel computed them."""
    from runner.cli.main import main

    args = ["simulate", "--backend", "engine", "--rows", "1", "--json"]
    env = {**os.environ, "CC": str(tmp_path / "no-such-cc")}
    python = run_json(
        [sys.executable, "-m", "runner.cli.main", *args, "--build", str(tmp_path / "a")],
        cwd=REPO,
        env=env,
        timeout=300,
    )
    assert main([*args, "--build", str(tmp_path / "b")]) == 0
    c = json.loads(capsys.readouterr().out)
    assert any(m["path_max_m"] for m in c["moves"])
    # without gcc the engine's scans run on the Python loop too; with it, on the C loop
    assert (python["loop"], c["loop"]) == ("python", "c")
    for key in ("moves", "totals", "faults", "scans", "stop_reason"):
        assert python[key] == c[key], key
