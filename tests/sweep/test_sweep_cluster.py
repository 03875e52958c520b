"""``pickarm sweep`` on Dask: a LocalCluster and a separately started
``dask scheduler`` with two ``dask worker`` processes give the same rows; a
worker killed mid-sweep loses no point and doubles none; a resumed sweep
computes nothing and a grown grid only its new points; Ctrl-C keeps what
finished and leaves no process; each row agrees with ``pickarm simulate``.

Every server binds 127.0.0.1 on a free port and is stopped by its pid.  The
points run on the embedded engine (no compiler) for one or two rows, so
each takes a few seconds.
"""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from conftest import run_json

from codegen.config import load_config

BIN = Path(sys.executable).parent
PICKARM = (sys.executable, "-m", "runner.cli.main")
SWEEP = (*PICKARM, "sweep")

#: A build a worker announces on the sweep's stderr (runner/notice.py): a
#: point's tables are a program of their own, which matiec or the engine's
#: native program builds past a second; a line of progress, not a traceback.
BUILD_NOTICE = re.compile(
    r"pickarm: (building|compiling) .+( \(once for .+\) \.\.\.|: done in \S+ s)"
)
ENGINE_JSON = ("--backend", "engine", "--json")
KINEMATIC_SPEC = """
[sweep]
rows = 1
plant = "kinematic"
backend = "engine"

[grid]
"planning.sections" = [8, 12, 16]
"""


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def _sweep(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*SWEEP, *args], capture_output=True, text=True, timeout=timeout)


def _totals(*args: str) -> dict:
    """The totals ``pickarm sweep ... --json`` prints, the run a success."""
    return run_json([*SWEEP, *args], timeout=300)


def _rows(out: Path) -> list[dict]:
    with open(out / "results.csv", encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=20)


class ExternalCluster:
    """``dask scheduler`` and ``dask worker`` processes, started here, on
    127.0.0.1, stopped by pid."""

    def __init__(self, tmp: Path, workers: int = 2) -> None:
        self.file = tmp / "scheduler.json"
        self.procs: list[subprocess.Popen] = []
        self.logs = tmp
        self.scheduler = self._start(
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--dashboard-address",
            "127.0.0.1:0",
            "--scheduler-file",
            str(self.file),
        )
        deadline = time.monotonic() + 60
        while not self.file.exists():
            assert time.monotonic() < deadline, "the scheduler did not start"
            assert self.scheduler.poll() is None, "the scheduler died"
            time.sleep(0.2)
        self.workers = [
            self._start(
                "worker",
                "--scheduler-file",
                str(self.file),
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--dashboard-address",
                "127.0.0.1:0",
                "--host",
                "127.0.0.1",
                name=f"worker{i}",
            )
            for i in range(workers)
        ]
        self.wait_for_workers(workers)

    def _start(self, kind: str, *args: str, name: str | None = None) -> subprocess.Popen:
        log = open(self.logs / f"{name or kind}.log", "wb")  # noqa: SIM115 - closed with the process
        proc = subprocess.Popen(
            [str(BIN / "dask"), kind, *args], stdout=log, stderr=subprocess.STDOUT
        )
        log.close()
        self.procs.append(proc)
        return proc

    def client(self):
        from distributed import Client

        return Client(scheduler_file=str(self.file), timeout=30)

    def wait_for_workers(self, n: int) -> None:
        with self.client() as client:
            client.wait_for_workers(n, timeout=90)

    def stop(self) -> None:
        _stop(self.procs[::-1])


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The kinematic spec swept on a LocalCluster of two workers."""
    tmp = tmp_path_factory.mktemp("local")
    spec = _write(tmp / "spec.toml", KINEMATIC_SPEC)
    totals = _totals(str(spec), "--out", str(tmp / "out"), "--workers", "2", "--json")
    return spec, tmp / "out", totals


@pytest.fixture(scope="module")
def external(tmp_path_factory):
    cluster = ExternalCluster(tmp_path_factory.mktemp("external"))
    yield cluster
    cluster.stop()


def test_a_local_cluster_sweeps_the_grid_in_its_order(local_run):
    _, out, totals = local_run
    assert totals == {**totals, "points": 3, "computed": 3, "cached": 0, "refused": 0, "failed": 0}
    rows = _rows(out)
    assert [r["planning.sections"] for r in rows] == ["8", "12", "16"]
    assert all(r["ok"] == "true" and float(r["rows_per_hour"]) > 0 for r in rows)
    assert all(r["steps_lost_x"] == "" for r in rows)  # the kinematic plant has no motor model
    import pyarrow.parquet as pq

    table = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["config_sha256"] for r in table] == [r["config_sha256"] for r in rows]
    assert table[0]["planning.sections"] == 8 and table[0]["ok"] is True
    assert table[0]["steps_lost_x"] is None
    assert (out / "pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_separately_started_cluster_gives_the_same_rows(local_run, external, tmp_path):
    spec, out, _ = local_run
    remote = _totals(
        str(spec),
        "--out",
        str(tmp_path / "remote"),
        "--scheduler",
        str(external.file),
        "--json",
    )
    assert remote == {**remote, "points": 3, "computed": 3, "failed": 0}
    assert (tmp_path / "remote" / "results.csv").read_bytes() == (out / "results.csv").read_bytes()
    # a scheduler address (not a file) reaches the same cluster
    address = json.loads(external.file.read_text())["address"]
    assert address.startswith("tcp://127.0.0.1:")
    again = _totals(str(spec), "--out", str(tmp_path / "remote2"), "--scheduler", address, "--json")
    assert again["computed"] == 3
    assert (tmp_path / "remote2" / "results.csv").read_bytes() == (out / "results.csv").read_bytes()


def test_a_resumed_sweep_computes_nothing_and_a_grown_grid_only_its_new_points(local_run, tmp_path):
    import shutil

    spec, done, _ = local_run
    out = tmp_path / "out"
    shutil.copytree(done, out)
    again = _totals(str(spec), "--out", str(out), "--json")
    assert again == {**again, "points": 3, "computed": 0, "cached": 3, "failed": 0}
    assert (out / "results.csv").read_bytes() == (done / "results.csv").read_bytes()
    # a damaged record is in doubt: computed again, the others kept
    records = sorted((out / "points").glob("*.json"))
    assert len(records) == 3
    records[0].write_bytes(records[0].read_bytes()[:-5] + b"00000")
    grown = _write(
        tmp_path / "grown.toml", KINEMATIC_SPEC.replace("[8, 12, 16]", "[8, 12, 16, 20]")
    )
    more = _totals(str(grown), "--out", str(out), "--workers", "1", "--json")
    assert more == {**more, "points": 4, "computed": 2, "cached": 2, "failed": 0}
    assert len(list((out / "points").glob("*.json"))) == 4
    assert _rows(out)[:3] == _rows(done)


def test_a_worker_killed_mid_sweep_loses_no_point_and_doubles_none(local_run, external, tmp_path):
    spec, done, _ = local_run
    out = tmp_path / "out"
    sweep = subprocess.Popen(
        [*SWEEP, str(spec), "--out", str(out), "--scheduler", str(external.file), "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        victim = external.workers[0]
        with external.client() as client:
            deadline = time.monotonic() + 180
            running = False
            # wait until the victim holds a point of the sweep
            address = next(a for a, pid in client.run(os.getpid).items() if pid == victim.pid)
            while not running:
                assert time.monotonic() < deadline, "no task reached the worker"
                assert sweep.poll() is None, sweep.communicate()
                running = any(
                    str(key).startswith("pickarm-")
                    for key in client.processing([address]).get(address, ())
                )
                time.sleep(0.05)
            time.sleep(0.5)  # inside the point (a point runs for seconds)
            victim.send_signal(signal.SIGKILL)
            victim.wait(timeout=20)
        stdout, stderr = sweep.communicate(timeout=300)
    finally:
        if sweep.poll() is None:
            sweep.kill()
            sweep.wait()
    assert sweep.returncode == 0, stderr
    totals = json.loads(stdout)
    assert totals == {**totals, "points": 3, "computed": 3, "cached": 0, "failed": 0}
    rows = _rows(out)
    assert len({r["config_sha256"] for r in rows}) == len(rows) == 3
    assert len(list((out / "points").glob("*.json"))) == 3
    # the same rows as on the unharmed local cluster
    assert (out / "results.csv").read_bytes() == (done / "results.csv").read_bytes()


def test_ctrl_c_keeps_what_finished_and_leaves_no_process(tmp_path):
    spec = _write(
        tmp_path / "spec.toml",
        KINEMATIC_SPEC.replace("[8, 12, 16]", "[6, 8, 10, 12]"),
    )
    out = tmp_path / "out"
    # a process group of its own, as a terminal's foreground job: Ctrl-C reaches all of it
    sweep = subprocess.Popen(
        [*SWEEP, str(spec), "--out", str(out), "--workers", "2", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 240
        while not list((out / "points").glob("*.json")) if (out / "points").exists() else True:
            assert time.monotonic() < deadline, "no point finished"
            assert sweep.poll() is None, sweep.communicate()
            time.sleep(0.1)
        children = psutil.Process(sweep.pid).children(recursive=True)
        assert children, "the LocalCluster has worker processes"
        os.killpg(sweep.pid, signal.SIGINT)
        stdout, stderr = sweep.communicate(timeout=120)
    finally:
        if sweep.poll() is None:
            sweep.kill()
            sweep.wait()
    assert sweep.returncode == 130, stderr
    said = [ln for ln in stderr.splitlines() if not BUILD_NOTICE.fullmatch(ln)]
    assert said == ["pickarm: interrupted"]  # no worker's traceback
    assert stdout == ""
    assert not (out / "results.csv").exists()
    kept = len(list((out / "points").glob("*.json")))
    assert 1 <= kept < 4
    deadline = time.monotonic() + 30
    alive = children
    while alive and time.monotonic() < deadline:
        alive = [c for c in alive if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]
        time.sleep(0.2)
    assert not alive, f"processes left behind: {alive}"
    # what finished is kept: the rerun computes only the rest
    rest = _totals(str(spec), "--out", str(out), "--workers", "2", "--json")
    assert rest == {**rest, "points": 4, "cached": kept, "computed": 4 - kept, "failed": 0}


def _toml(values: dict) -> str:
    sections: dict[str, dict] = {}
    for dotted, value in values.items():
        section, _, key = dotted.rpartition(".")
        sections.setdefault(section, {})[key] = value
    return "".join(
        f"[{s}]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in keys.items())
        for s, keys in sections.items()
    )


def _span_cycle(moves: list[dict], rows: int) -> float:
    if rows >= 2:
        first: dict[int, float] = {}
        for m in moves:
            first.setdefault(m["row"], m["t_start_s"])
        starts = [first[r] for r in sorted(first)]
        return (starts[-1] - starts[0]) / (len(starts) - 1)
    return max(m["t_start_s"] + m["duration_s"] for m in moves) - min(m["t_start_s"] for m in moves)


def test_each_row_agrees_with_a_direct_simulate_and_a_search_reuses_them(tmp_path):
    spec = _write(
        tmp_path / "spec.toml",
        """
[sweep]
rows = 1
plant = "dynamic"
backend = "engine"

[grid]
"drive.microstepping" = [1, 8]
""",
    )
    out = tmp_path / "out"
    totals = _totals(str(spec), "--out", str(out), "--workers", "1", "--json")
    assert totals["computed"] == 2
    rows = _rows(out)
    for row in rows:
        values = {
            "drive.microstepping": int(row["drive.microstepping"]),
            "simulation.plant": "dynamic",
        }
        config = _write(tmp_path / "point.toml", _toml(values))
        sim = run_json(
            [*PICKARM, "simulate", "--config", str(config), "--rows", "1", *ENGINE_JSON],
            timeout=300,
            ok=(0, 1),  # 1: a move lost steps
        )
        t = sim["totals"]
        assert int(row["steps_lost_x"]) == t["steps_lost"]["x"]
        assert int(row["steps_lost_y"]) == t["steps_lost"]["y"]
        assert float(row["peak_lag_x"]) == t["peak_lag_full_steps"]["x"]
        assert float(row["peak_lag_y"]) == t["peak_lag_full_steps"]["y"]
        margins = [v for v in t["min_torque_margin_n_m"].values() if v is not None]
        assert float(row["min_torque_margin_n_m"]) == min(margins)
        assert float(row["path_max_m"]) == t["path_max_m"]
        assert (int(row["starts_x"]), int(row["starts_y"])) == (t["starts"]["x"], t["starts"]["y"])
        assert float(row["cycle_s"]) == pytest.approx(_span_cycle(sim["moves"], 1), abs=1e-12)
        assert float(row["rows_per_hour"]) == pytest.approx(3600.0 / float(row["cycle_s"]))
        assert row["ok"] == ("true" if sim["stop_reason"] == "done" else "false")
    # the calibrated default (docs/motor-model.md) loses none at full step or at 8 microsteps
    by_step = {int(r["drive.microstepping"]): r for r in rows}
    assert int(by_step[1]["steps_lost_y"]) == 0
    assert int(by_step[8]["steps_lost_y"]) == 0

    # a seeded search over the same grid: its points are the ones just computed
    search = _write(
        tmp_path / "search.toml",
        spec.read_text() + "\n[search]\ntrials = 4\nseed = 3\nmin_torque_margin_n_m = 0.0\n",
    )
    found = _totals(str(search), "--out", str(out), "--workers", "1", "--json")
    assert found["computed"] == 0 and found["failed"] == 0
    assert 1 <= found["points"] <= 2
    searched = _rows(out)
    assert len({r["config_sha256"] for r in searched}) == len(searched) == found["points"]
    # the same search into an empty directory computes its points: the same rows
    fresh = tmp_path / "fresh"
    computed = _totals(str(search), "--out", str(fresh), "--workers", "1", "--json")
    assert computed == {**computed, "computed": found["points"], "cached": 0, "failed": 0}
    assert _rows(fresh) == searched
    text = _sweep(str(search), "--out", str(out), "--workers", "1")
    assert text.returncode == 0, text.stderr
    if any(r["drive.microstepping"] == "8" for r in searched):
        assert "best:" in text.stdout and "drive.microstepping = 8" in text.stdout


def test_the_default_configuration_stays_the_shipped_one():
    # the catalogue and motor.model change no generated file: the default has no model
    assert "model" not in load_config().motor.__dataclass_fields__
    assert os.path.exists(
        Path(__file__).resolve().parents[2] / "plc" / "generated" / "pa_tables.st"
    )
