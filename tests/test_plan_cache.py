"""The plan cache of the simulate path (runner/plan_cache.py)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import codegen.plan
from codegen.config import config_with, load_config
from codegen.st import generate
from runner import plan_cache
from runner.plan_cache import PlannedRun, cache_dir, cache_key, planned_run

from conftest import REPO


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    return tmp_path / "xdg" / "pickarm" / "plans"


def _refuse_planning(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("planned although the cache holds the entry")
    monkeypatch.setattr(codegen.plan, "plan", refuse)


def test_a_warm_run_reads_what_a_cold_run_planned(cache, monkeypatch):
    config = load_config(None)
    cold = planned_run(config)
    assert cache_dir() == cache
    assert [p.name for p in cache.iterdir()] == [f"{cache_key(config)}.json"]
    _refuse_planning(monkeypatch)
    warm = planned_run(config)
    assert warm == cold
    assert warm.generated == cold.generated and warm.tables == cold.tables


def test_the_cached_tables_are_what_pickarm_st_writes(cache):
    for config in (load_config(None), config_with(load_config(None), shape="ramp", sections=40)):
        run = planned_run(config)
        assert run.generated == generate(config)


def test_from_plan_equals_the_cached_record(cache):
    config = config_with(load_config(None), method="paper")
    plan = codegen.plan.plan(config)
    run = planned_run(config)
    assert PlannedRun.from_plan(plan) == run
    assert run.tables == plan.tables
    for mine, theirs in ((run.circle1, plan.trajectory1.circle), (run.circle2, plan.trajectory2.circle)):
        assert mine.center == (float(theirs.center[0]), float(theirs.center[1]))
        assert mine.radius == float(theirs.radius)
    assert run.start_events == plan.trajectory1.timing.start_stops_planned
    assert run.motor_starts == dict(plan.trajectory1.timing.motor_starts_planned)


def test_the_key_follows_the_configuration_and_the_code(cache, monkeypatch, tmp_path):
    config = load_config(None)
    key = cache_key(config)
    assert cache_key(config_with(config, sections=12)) != key
    assert cache_key(config_with(config, {"drive.lead_m": 0.005})) != key
    source = tmp_path / "planner.py"
    source.write_text("A = 1\n", encoding="utf-8")
    monkeypatch.setattr(plan_cache, "_code_files", lambda: [source])
    before = cache_key(config)
    source.write_text("A = 2\n", encoding="utf-8")
    assert cache_key(config) != before


def test_a_broken_entry_is_planned_anew_and_replaced(cache):
    config = load_config(None)
    good = planned_run(config)
    entry = cache / f"{cache_key(config)}.json"
    for broken in ("{not json", json.dumps({"format": plan_cache.FORMAT}), "[]",
                   json.dumps({"format": plan_cache.FORMAT + 1})):
        entry.write_text(broken, encoding="utf-8")
        assert planned_run(config) == good
        assert json.loads(entry.read_text(encoding="utf-8"))["format"] == plan_cache.FORMAT


def test_a_cache_that_cannot_be_written_only_costs_time(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory", encoding="utf-8")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    config = load_config(None)
    assert planned_run(config) == planned_run(config, use_cache=False)


def test_planning_errors_are_not_cached(cache):
    bad = config_with(load_config(None), {"plc.scan_time_s": 0.5})   # sections shorter than 2 scans
    with pytest.raises(Exception) as first:
        planned_run(bad)
    assert "scan" in str(first.value)
    assert not cache.exists() or not list(cache.iterdir())


def test_the_simulate_path_does_not_import_the_planner_when_warm(tmp_path):
    """The simulate path's modules and a warm plan-cache read leave numpy and
    the planner unloaded: they cost more than half of a 500x budget."""
    env = {"XDG_CACHE_HOME": str(tmp_path / "xdg"), "PATH": "/usr/bin:/bin"}
    heavy = ("numpy", "codegen.plan", "codegen.st", "codegen.pulses", "codegen.arc")
    warm = (
        "import sys\n"
        "from codegen.config import load_config\n"
        "import runner.cli, runner.simulate_cli, runner.simulate, runner.metrics, runner.fastloop\n"
        "import runner.matiec_backend\n"
        "from runner.plan_cache import planned_run\n"
        "runner.cli.build_parser()\n"
        "planned_run(load_config(None))\n"
        f"print(','.join(sorted(m for m in sys.modules if m in {heavy!r})))\n")
    outputs = []
    for _ in range(2):                       # cold (plans and stores), then warm
        done = subprocess.run([sys.executable, "-c", warm], cwd=REPO, capture_output=True,
                              text=True, env=env, timeout=120)
        assert done.returncode == 0, done.stderr
        outputs.append(done.stdout.strip())
    assert "codegen.plan" in outputs[0]      # the check can see a planner import
    assert outputs[1] == ""
