"""Planning benchmark: not a test.

Measures, in one invocation on one machine state,

(a) ``pickarm plan`` on the default configuration as a whole process
    (interpreter start, imports, planning, printing), median of repeated runs;
(b) planning alone, in-process (``codegen.plan.plan``), at 10, 100 and 1000
    sections per move, for both methods, median of repeated calls after one
    warm-up call.

Planning should grow linearly with the number of sections.  A fixed cost (the
fits and the limit checks, which do not depend on the section count) makes
the plain ratios t(100)/t(10) and t(1000)/t(100) smaller than 10, so the table
also gives the ratio of the increments, (t(1000) - t(100)) / (t(100) - t(10)),
which is 10 for a linear cost, and the least-squares line t = a + b N.

Prints a Markdown section and writes it into docs/benchmarks.md between the
markers below, leaving the rest of that file alone.

Usage: ``.venv/bin/python bench/plan_bench.py [--runs 10] [--no-write]``
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchdoc import bench_main, cpu_model, pickarm_command, timed_runs  # noqa: E402

from codegen.config import config_with, load_config  # noqa: E402
from codegen.plan.planner import plan  # noqa: E402

START = "<!-- plan-bench:start -->"
END = "<!-- plan-bench:end -->"
SECTION_COUNTS = (10, 100, 1000)


def time_process(cmd: list[str], runs: int) -> list[float]:
    """Wall times of ``runs`` complete runs of ``cmd`` (output discarded)."""
    return [r.wall_s for r in timed_runs(cmd, runs, warm_up=False, cwd=REPO)]


def time_planning(config, sections: int, method: str, repeats: int) -> list[float]:
    """Wall times of ``repeats`` calls of plan() after one warm-up call."""
    config = config_with(config, method=method, sections=sections)
    plan(config)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        plan(config)
        times.append(time.perf_counter() - t0)
    return times


def linear_fit(ns: tuple[int, ...], ts: list[float]) -> tuple[float, float]:
    """Least-squares intercept a and slope b of t = a + b N."""
    mean_n, mean_t = statistics.fmean(ns), statistics.fmean(ts)
    b = sum((n - mean_n) * (t - mean_t) for n, t in zip(ns, ts)) / sum(
        (n - mean_n) ** 2 for n in ns
    )
    return mean_t - b * mean_n, b


def _ms(seconds: float) -> str:
    return f"{seconds * 1e3:.2f}"


def run(runs: int) -> str:
    """Measure everything and return the Markdown section (markers included)."""
    config = load_config(None)
    process = time_process(pickarm_command() + ["plan"], runs)
    rows, fits = [], {}
    for method in ("exact", "paper"):
        medians = []
        for n in SECTION_COUNTS:
            repeats = 15 if n <= 100 else 7
            medians.append(statistics.median(time_planning(config, n, method, repeats)))
        fits[method] = (medians, linear_fit(SECTION_COUNTS, medians))
    lines = [
        START,
        "## Planning (`bench/plan_bench.py`)",
        "",
        f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()} "
        f"({platform.system()} {platform.machine()}). Medians of runs measured in one invocation.",
        "",
        f"`pickarm plan` on the default configuration as a whole process: median "
        f"{_ms(statistics.median(process))} ms over {runs} runs "
        f"(min {_ms(min(process))}, max {_ms(max(process))}).",
        "",
        "Planning alone (`codegen.plan.plan`, both trajectories and the cycle's tables), "
        "in-process, milliseconds:",
        "",
        "| method | 10 sections | 100 sections | 1000 sections | t(100)/t(10) | t(1000)/t(100) "
        "| increment ratio | fixed a (ms) | per section b (us) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for method, (m, (a, b)) in fits.items():
        increments = (m[2] - m[1]) / (m[1] - m[0]) if m[1] > m[0] else float("nan")
        lines.append(
            f"| {method} | {_ms(m[0])} | {_ms(m[1])} | {_ms(m[2])} | {m[1] / m[0]:.2f} "
            f"| {m[2] / m[1]:.2f} | {increments:.1f} | {_ms(a)} | {b * 1e6:.1f} |"
        )
        rows.append((method, m))
    lines += [
        "",
        "The increment ratio (t(1000) - t(100)) / (t(100) - t(10)) is 10 for a cost linear in "
        "the number of sections; the plain ratios are below 10 because of the fixed cost a "
        "(the fits and the limit checks, which do not depend on the section count).",
        END,
    ]
    return "\n".join(lines) + "\n"


def options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=10, help="whole-process runs (default 10)")


def main(argv: list[str] | None = None) -> int:
    return bench_main(__doc__, START, END, lambda args: run(max(1, args.runs)), options, argv)


if __name__ == "__main__":
    sys.exit(main())
