"""Class 8 of issue 22: messages that do not mislead.

- every SYNC period in [can] sync_period_s's range is either refused before
  a CiA 402 run, in one line, or short enough for the PLC's supervision;
- the libraries' own log records never reach stderr;
- an unknown key or section with an invisible character shows it quoted;
- a .trc trace's header names the trace, not its staging file;
- a temporary sibling whose writer is gone (its PID dead, or reused by a
  process started after the file was last written) is pruned, a live
  writer's is kept.
"""

from __future__ import annotations

import logging
import os
import subprocess
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from codegen.config import load_config
from codegen.errors import ConfigError, PickarmError
from codegen.files import prune_stale_temporaries, write_atomic
from runner.can import QUIET_LOGGERS, quiet_libraries
from runner.cli.main import main

BASE = load_config(None)


@settings(max_examples=80, deadline=None)
@given(st.floats(2.5e-4, 0.1))
def test_every_sync_period_is_refused_or_followed(sync_s):
    from runner.can.cia402.plant import check_sync_period
    from runner.sim.sim_plan import sim_plan_for

    tables = sim_plan_for(BASE).tables
    dt = BASE.plc.scan_time_s
    shortest = min(d for m in tables.moves() for d in m.durations_s if d > 0)
    try:
        check_sync_period(sync_s, tables, dt)
    except PickarmError as exc:
        assert "\n" not in str(exc) and sync_s > 0.5 * shortest + 2 * dt
    else:
        assert sync_s <= 0.5 * shortest + 2 * dt + 1e-12


def test_a_sync_period_the_plc_cannot_follow_is_refused_before_the_run(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text("[can]\nsync_period_s = 0.07\n")
    assert main(["simulate", "--config", "c.toml", "--drive", "cia402"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "sync_period_s 0.07 s is too long" in err[0]
    assert os.listdir(tmp_path) == ["c.toml"]


@pytest.mark.parametrize("name", [*QUIET_LOGGERS, "can.io.trc", "canopen.pdo.base"])
def test_library_log_records_never_reach_stderr(name, capsys):
    quiet_libraries()
    logging.getLogger(name).warning("a library's own line")
    logging.getLogger(name).error("and another")
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("where", ["key", "section"])
@pytest.mark.parametrize("invisible", [" ", "\t", "\u00a0", "\u200b", "\x7f"])
def test_an_invisible_character_in_an_unknown_name_is_shown(where, invisible):
    doc = (
        {"geometry": {f"rows_per_tray{invisible}": 3}}
        if where == "key"
        else {f"geometry{invisible}": {"rows_per_tray": 3}}
    )
    from codegen.config import config_from_dict

    with pytest.raises(ConfigError) as err:
        config_from_dict(doc)
    assert repr(f"rows_per_tray{invisible}" if where == "key" else f"geometry{invisible}") in str(
        err.value
    )


def test_a_trc_header_names_the_trace(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    main(["simulate", "--backend", "engine", "--can-log", "t.trc", "--duration", "0.05",
          "--build", "b"])  # fmt: skip
    head = (tmp_path / "t.trc").read_text().splitlines()[:8]
    named = [line for line in head if line.startswith(";   /")]
    assert named and named[0].endswith(os.sep + "t.trc") and ".tmp" not in named[0]


def test_a_gone_writers_temporary_is_pruned_a_live_ones_kept(tmp_path):
    out = tmp_path / "t.csv"
    now = time.time()
    # a dead PID: a process that has ended
    dead = subprocess.Popen(["true"])
    dead.wait()
    # a reused PID: a live process started after the file was last written
    reused = subprocess.Popen(["sleep", "30"])
    try:
        files = {
            "dead": (tmp_path / f".t.csv.{dead.pid}.aaaa.tmp", now),
            "reused": (tmp_path / f".t.csv.{reused.pid}.bbbb.tmp", now - 3600),
            "live": (tmp_path / ".t.csv.1.cccc.tmp", now),  # init: started before, running
        }
        for path, mtime in files.values():
            path.write_text("partial")
            os.utime(path, (mtime, mtime))
        prune_stale_temporaries(out)
        assert not files["dead"][0].exists()
        assert not files["reused"][0].exists()
        assert files["live"][0].exists()
        write_atomic(out, "whole\n")
        assert out.read_text() == "whole\n"
    finally:
        reused.kill()
        reused.wait()
