"""Sweep benchmark: what a design-space sweep costs per point on Dask (runner/sweep).

The point is the 1-row dynamic point: the default configuration on the
dynamic plant, one row, on the embedded engine (no compiler), each point a
distinct configuration (``planning.sections`` varied) so that nothing is
cached but the parsed program and the motor characterisation.  Measured:

* a point in-process (:func:`runner.sweep.point.evaluate`), the median of a few;
* the same kind of points swept on a LocalCluster of 1 and of 2 workers,
  after one warm-up point per worker: points per second, per worker, and the
  scaling from 1 to 2 workers (ideal: 2); the cluster's start is timed apart;
* the scheduling overhead per point: the workers' time not spent computing a
  point (from Dask's task stream: wall time x workers - the tasks' compute
  time), per point, against a point's compute time;
* on matiec (when ``iec2c`` is found), one cold point: a new configuration
  means new tables, hence a new build of the program.

Results go into docs/benchmarks.md between ``<!-- sweep-bench:start -->``
and ``<!-- sweep-bench:end -->``.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchdoc import bench_main, cpu_model  # noqa: E402

START = "<!-- sweep-bench:start -->"
END = "<!-- sweep-bench:end -->"
POINTS = 4  # per cluster run
DIRECT = 2  # in-process points


def _spec(tmp: Path, sections: list[int], backend: str = "engine"):
    from runner.sweep.spec import load_spec

    path = tmp / f"spec-{sections[0]}.toml"
    path.write_text(
        f'[sweep]\nrows = 1\nplant = "dynamic"\nbackend = "{backend}"\n'
        f'[grid]\n"planning.sections" = {sections}\n',
        encoding="utf-8",
    )
    return load_spec(path)


def direct(tmp: Path) -> list[float]:
    from runner.sweep.point import evaluate

    spec = _spec(tmp, list(range(30, 30 + DIRECT + 1)))
    points = spec.points()
    evaluate(points[0].config, 1, "engine")  # warm: imports, the program's parse
    out = []
    for p in points[1:]:
        t = time.perf_counter()
        evaluate(p.config, 1, "engine")
        out.append(time.perf_counter() - t)
    return out


def on_cluster(tmp: Path, workers: int, first: int) -> dict:
    from distributed import get_task_stream, wait

    from runner.sweep.cluster import Cluster, Tally, run_grid
    from runner.sweep.point import evaluate
    from runner.sweep.store import PointStore

    warm = _spec(tmp, list(range(first, first + workers))).points()
    spec = _spec(tmp, list(range(first + workers, first + workers + POINTS)))
    points = spec.points()
    with Cluster(None, workers) as cluster:
        t = time.perf_counter()
        client = cluster.client
        started = time.perf_counter() - t
        wait([client.submit(evaluate, p.config, 1, "engine", pure=False) for p in warm])
        with get_task_stream(client) as stream:
            t = time.perf_counter()
            run_grid(spec, points, cluster, PointStore(tmp / f"out-{workers}"), Tally())
            wall = time.perf_counter() - t
        compute = [
            ss["stop"] - ss["start"]
            for task in stream.data
            for ss in task["startstops"]
            if ss["action"] == "compute"
        ]
    return {
        "workers": workers,
        "start_s": started,
        "wall_s": wall,
        "compute_s": compute,
        "rate": POINTS / wall,
        "overhead_s": (wall * workers - sum(compute)) / POINTS,
    }


def matiec_cold(tmp: Path) -> float | None:
    from runner.backends.matiec.toolchain import matiec_absent_reason
    from runner.sweep.point import evaluate

    if matiec_absent_reason():
        return None
    (point,) = _spec(tmp, [int(time.time()) % 200 + 50], "matiec").points()
    t = time.perf_counter()
    evaluate(point.config, 1, "matiec")
    return time.perf_counter() - t


def section(direct_s: list[float], one: dict, two: dict, cold: float | None) -> str:
    point = statistics.median(direct_s)
    task = statistics.median(one["compute_s"] + two["compute_s"])
    scaling = two["rate"] / one["rate"]
    overhead = max(one["overhead_s"], 0.0)
    grid_s = 1000 / two["rate"] + two["start_s"]
    lines = [
        START,
        "## Sweeps on Dask (`bench/sweep_bench.py`)",
        "",
        f"Machine: {cpu_model()}, {_cores()} cores, Python {platform.python_version()} "
        f"({platform.system()} {platform.machine()}); the machine is shared by other work, "
        "so the figures of one invocation are comparable only with each other. The point: "
        "the default configuration on the dynamic plant, one row, on the embedded engine, "
        "a distinct configuration each (`planning.sections` varied, nothing cached but the "
        "parsed program and the motor characterisation); one warm-up point per worker "
        "first.",
        "",
        "| | value |",
        "|---|---:|",
        f"| a point in-process (median of {len(direct_s)}) | {point:.2f} s |",
        f"| a point's compute time on a worker (median of the tasks) | {task:.2f} s |",
        f"| LocalCluster start, 1 / 2 workers | {one['start_s']:.1f} / {two['start_s']:.1f} s |",
        f"| {POINTS} points on 1 worker | {one['wall_s']:.1f} s: {one['rate']:.3f} points/s |",
        f"| {POINTS} points on 2 workers | {two['wall_s']:.1f} s: {two['rate']:.3f} points/s, "
        f"{two['rate'] / 2:.3f} per worker |",
        f"| scaling 1 -> 2 workers (ideal 2) | {scaling:.2f} |",
        f"| scheduling overhead per point, 1 worker (wall - compute) | {overhead * 1e3:.0f} ms: "
        f"{overhead / task:.1%} of a point |",
        f"| a 1000-point grid on 2 workers here | about {grid_s / 60:.0f} min |",
    ]
    if cold is not None:
        lines.append(
            f"| a point on matiec, cold (a new configuration is a new build) | {cold:.1f} s |"
        )
    lines += [
        "",
        "- The overhead is what a worker spends on a point outside its computation: "
        "the scheduler's round trip, sending the configuration and the row, and the "
        "client keeping the record; it is measured from Dask's task stream as "
        "(wall time x workers - the tasks' compute time) / points.",
        "- The 2 cores of this machine are shared by both workers and by the client, the "
        "scheduler and the other engineers' work: the scaling is bounded by the cores "
        "free at the time, not by the sweep.",
        "- On matiec every new configuration builds its program anew (its tables are "
        "compiled in), so a sweep of distinct points is build-bound there; the engine "
        "parses only the generated tables file, which is why these figures (and the "
        'tests) use `backend = "engine"`.',
        END,
    ]
    return "\n".join(lines) + "\n"


def _cores() -> int:
    import os

    return os.cpu_count() or 1


def measured(args: argparse.Namespace) -> str:
    with tempfile.TemporaryDirectory(prefix="pickarm-sweep-bench-") as tmp:
        tmp = Path(tmp)
        d = direct(tmp)
        one = on_cluster(tmp, 1, 40)
        two = on_cluster(tmp, 2, 60)
        cold = matiec_cold(tmp)
    return section(d, one, two, cold)


def main() -> int:
    return bench_main(__doc__, START, END, measured)


if __name__ == "__main__":
    sys.exit(main())
