"""Every cache under corruption: an entry truncated, garbled, replaced by a
directory (or a file), or swapped with another key's entry is never used; it
is rebuilt, the run gives the same result as with a sound cache, and nothing
is left behind (no build directory, no library copy).  The matiec runs go
through a subprocess: a library loaded blind could crash the process."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import run_json

from codegen import cache as caches
from codegen.config import config_with, load_config

REPO = Path(__file__).resolve().parent.parent
WALL = ("wall_s", "real_time_factor", "process_wall_s", "process_real_time_factor")


def truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def garble(path: Path) -> None:
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 16] = bytes(b ^ 0x5A for b in data[middle : middle + 16])
    path.write_bytes(bytes(data))


def to_directory(path: Path) -> None:
    path.unlink()
    path.mkdir()
    (path / "junk").write_text("x")


FILE_DAMAGE = {"truncated": truncate, "garbled": garble, "a directory": to_directory}


def pickarm_json(env: dict, *argv: str) -> dict:
    d = run_json([sys.executable, "-m", "runner.cli.main", *argv, "--json"], cwd=REPO, env=env)
    return {k: v for k, v in d.items() if k not in WALL}


@pytest.fixture
def home(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    return tmp_path / "xdg" / "pickarm"


def leftovers(root: Path) -> list[str]:
    return sorted(p.name for p in root.iterdir() if p.name.startswith("."))


# ---------------------------------------------------------------- file entries


@pytest.mark.parametrize("damage", FILE_DAMAGE)
def test_a_damaged_plan_entry_is_planned_anew(home, damage):
    from runner.sim.sim_plan import sim_plan_for

    config = load_config(None)
    good = sim_plan_for(config)
    (entry,) = (home / "plans").iterdir()
    FILE_DAMAGE[damage](entry)
    assert sim_plan_for(config) == good
    assert entry.is_file() and sim_plan_for(config) == good


def test_plan_entries_swapped_between_keys_are_both_misses(home):
    from runner.sim.sim_plan import cache_key, sim_plan_for

    a, b = load_config(None), config_with(load_config(None), sections=12)
    good_a, good_b = sim_plan_for(a), sim_plan_for(b)
    ea, eb = (home / "plans" / f"{cache_key(c)}.json" for c in (a, b))
    data_a, data_b = ea.read_bytes(), eb.read_bytes()
    ea.write_bytes(data_b)
    eb.write_bytes(data_a)
    assert sim_plan_for(a) == good_a and sim_plan_for(b) == good_b
    assert ea.read_bytes() == data_a and eb.read_bytes() == data_b


@pytest.mark.parametrize("damage", list(FILE_DAMAGE) + ["swapped"])
@pytest.mark.slow
def test_a_damaged_motor_entry_is_recomputed(home, damage):
    from codegen.motor import motor_check
    from codegen.motor.stepper import axis_params

    p = axis_params(load_config(None), "x")
    first, second = motor_check.pull_out(p, 1000.0), motor_check.pull_out(p, 2000.0)
    entries = sorted((home / "motor").iterdir())
    assert len(entries) == 2
    if damage == "swapped":
        a, b = (e.read_bytes() for e in entries)
        entries[0].write_bytes(b)
        entries[1].write_bytes(a)
    else:
        for e in entries:
            FILE_DAMAGE[damage](e)
    assert motor_check.pull_out(p, 1000.0) == first and motor_check.pull_out(p, 2000.0) == second


@pytest.fixture(scope="module")
def warm_engine(tmp_path_factory):
    """A cache home with the engine's parse entries, and the run they give."""
    xdg = tmp_path_factory.mktemp("engine-xdg")
    env = dict(os.environ, XDG_CACHE_HOME=str(xdg))
    argv = (
        "simulate",
        "--backend",
        "engine",
        "--rows",
        "1",
        "--build",
        str(tmp_path_factory.mktemp("engine-build")),
    )
    return xdg, argv, pickarm_json(env, *argv)


@pytest.mark.parametrize("damage", list(FILE_DAMAGE) + ["swapped"])
@pytest.mark.slow
def test_damaged_parse_entries_are_parsed_anew(warm_engine, tmp_path, damage):
    """Every whole-file entry and the smallest per-POU entry damaged: the file
    results are rebuilt (that one POU parsed again) and the run is the same."""
    source, argv, good = warm_engine
    xdg = tmp_path / "xdg"
    shutil.copytree(source, xdg)
    shutil.rmtree(xdg / "pickarm" / "engine")  # else the compiled module serves the run
    files = sorted((xdg / "pickarm" / "blark").iterdir())
    pous = sorted((xdg / "pickarm" / "blark-pou").iterdir(), key=lambda p: p.stat().st_size)
    assert files and pous
    victims = files + pous[:2]
    if damage == "swapped":
        blobs = [e.read_bytes() for e in victims]
        for e, blob in zip(victims, blobs[1:] + blobs[:1]):
            e.write_bytes(blob)
    else:
        for e in victims:
            FILE_DAMAGE[damage](e)
    env = dict(os.environ, XDG_CACHE_HOME=str(xdg))
    assert pickarm_json(env, *argv) == good
    assert pickarm_json(env, *argv) == good


@pytest.mark.parametrize("damage", list(FILE_DAMAGE))
@pytest.mark.slow
def test_a_damaged_compiled_module_is_compiled_anew(warm_engine, tmp_path, damage):
    """The engine's compiled module (runner/backends/engine/module_cache.py)
    damaged: compiled again from the parse entries, the same run, then served."""
    source, argv, good = warm_engine
    xdg = tmp_path / "xdg"
    shutil.copytree(source, xdg)
    (entry,) = (xdg / "pickarm" / "engine").iterdir()
    FILE_DAMAGE[damage](entry)
    env = dict(os.environ, XDG_CACHE_HOME=str(xdg))
    assert pickarm_json(env, *argv) == good
    assert entry.is_file()  # replaced by a sound entry
    assert pickarm_json(env, *argv) == good


# ---------------------------------------------------------------- build entries


def _library_damage(entry: Path, how: str) -> None:
    library = next(p for p in entry.iterdir() if p.suffix == ".so")
    if how == "truncated library":
        truncate(library)
    elif how == "garbled library":
        garble(library)
    elif how == "empty located variables":
        (entry / "LOCATED_VARIABLES.h").write_text("")
    elif how == "no manifest":
        (entry / caches.MANIFEST).unlink()
    elif how == "entry is a file":
        shutil.rmtree(entry)
        entry.write_text("not a build")


@pytest.fixture(scope="module")
def warm_matiec(matiec, tmp_path_factory):
    """A cache home with two matiec builds, the runs that made them and their results."""
    xdg = tmp_path_factory.mktemp("matiec-xdg")
    env = dict(os.environ, XDG_CACHE_HOME=str(xdg))
    build = tmp_path_factory.mktemp("matiec-build")
    runs = [
        ("simulate", "--backend", "matiec", "--rows", "1", "--build", str(build / "b")),
        (
            "simulate",
            "--backend",
            "matiec",
            "--rows",
            "1",
            "--sections",
            "12",
            "--build",
            str(build / "c"),
        ),
    ]
    return xdg, runs, [pickarm_json(env, *argv) for argv in runs]


@pytest.mark.parametrize(
    "how",
    [
        "truncated library",
        "garbled library",
        "empty located variables",
        "no manifest",
        "entry is a file",
        "swapped",
    ],
)
@pytest.mark.slow
def test_a_damaged_matiec_build_is_rebuilt_never_loaded(warm_matiec, tmp_path, how):
    source, runs, goods = warm_matiec
    xdg = tmp_path / "xdg"
    shutil.copytree(source, xdg)
    env = dict(os.environ, XDG_CACHE_HOME=str(xdg))
    root = xdg / "pickarm" / "matiec"
    entries = sorted(
        (p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")),
        key=lambda p: p.stat().st_mtime_ns,
    )
    assert len(entries) == 2
    if how == "swapped":
        tmp = root / "swap"
        entries[0].rename(tmp)
        entries[1].rename(entries[0])
        tmp.rename(entries[1])
    else:
        _library_damage(entries[0], how)
    assert [pickarm_json(env, *argv) for argv in runs] == goods
    assert leftovers(root) == []


@pytest.mark.parametrize(
    "how", ["truncated library", "garbled library", "no manifest", "entry is a file"]
)
@pytest.mark.slow
def test_a_damaged_c_library_is_rebuilt(home, how):
    from runner import csim

    try:
        first = csim.build_library()
    except Exception as exc:  # no C compiler here
        pytest.skip(f"runner/csim cannot be built here: {exc}")
    good = first.read_bytes()
    _library_damage(first.parent, how)
    again = csim.build_library()
    assert again == first and again.read_bytes() == good
    assert caches.sealed(again.parent, csim.ENTRY_MAGIC, again.parent.name, csim.ENTRY_FILES)
    assert leftovers(first.parent.parent) == []


@pytest.mark.slow
def test_builds_and_copies_of_killed_runs_are_pruned(home):
    from runner import csim

    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    root = home / "csim"
    root.mkdir(parents=True)
    (root / f".build-{dead}-abc").mkdir()
    (root / f".build-{dead}-abc" / "partial.o").write_text("x")
    (root / f".instance-{dead}-xyz.so").write_text("x")
    (root / f".build-{os.getppid()}-live").mkdir()  # a live process's build: kept
    try:
        csim.build_library()
    except Exception as exc:
        pytest.skip(f"runner/csim cannot be built here: {exc}")
    assert leftovers(root) == [f".build-{os.getppid()}-live"]
