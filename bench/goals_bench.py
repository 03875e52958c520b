"""Issue 19's full-tray speed goals, each as a whole process, optionally paired.

``python bench/goals_bench.py [--vs DIR] [--pairs N] [--no-write]``

Every figure is ``python -m runner.cli.main simulate --rows 16 --json`` run
from a checkout's directory with this interpreter, bytecode caching on:

* matiec, kinematic plant (``--backend matiec``; needs ``IEC2C``): goal 1000x;
* the embedded engine, kinematic plant (``--backend engine``): goal 100x;
* matiec, the dynamic plant in the shipped configuration (``--plant dynamic``):
  goal 100x, and the run must end done with no step lost;

and of each run the wall time, the CPU time (user + system of the finished
process, ``os.wait4``) and the peak resident memory (goal: 64 MiB).  A is
this checkout, B (``--vs``) another one, such as the commit before in a clone
of its own; they run in turn, A B A B ..., after one uncounted run of each,
and the ratio A/B is the median of the pairs' ratios, which holds while the
machine's speed drifts.  A goal is met when A's median wall time is within
it: the real-time factor is simulated time over the whole process's wall
time, start-up included.

``make run`` from nothing and the first ``pickarm simulate`` after install
are ``bench/first_run_bench.py --fresh-clone``'s figures.

Results go into docs/benchmarks.md between ``<!-- goals-bench:start -->``
and ``<!-- goals-bench:end -->``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchdoc import Run, bench_main, cpu_model, process_env, run_process  # noqa: E402

START = "<!-- goals-bench:start -->"
END = "<!-- goals-bench:end -->"
PAIRS = 5
MEMORY_GOAL_MIB = 64.0
SIMULATE = ("-m", "runner.cli.main", "simulate", "--rows", "16", "--json")


@dataclass(frozen=True)
class Figure:
    label: str
    args: tuple[str, ...]
    goal_x: float  # real-time factor by wall time, whole process
    needs_matiec: bool
    must_end_done: bool = False


FIGURES = (
    Figure("full tray, matiec, kinematic", ("--backend", "matiec"), 1000.0, True),
    Figure("full tray, embedded engine, kinematic", ("--backend", "engine"), 100.0, False),
    Figure(
        "full tray, matiec, dynamic plant, shipped configuration",
        ("--backend", "matiec", "--plant", "dynamic"),
        100.0,
        True,
        must_end_done=True,
    ),
)


def run_once(checkout: Path, args: tuple[str, ...]) -> Run:
    """One whole process in ``checkout``; exit status 1 (a fault, steps lost)
    is a result here, not a failure."""
    return run_process(
        [sys.executable, *SIMULATE, *args], env=process_env(), cwd=checkout, ok=(0, 1)
    )


def paired(figure: Figure, a: Path, b: Path | None, pairs: int) -> tuple[list[Run], list[Run]]:
    order = [a] + ([b] if b is not None else [])
    for checkout in order:  # warm-up: build caches, plan cache, bytecode
        run_once(checkout, figure.args)
    runs: tuple[list[Run], list[Run]] = ([], [])
    for _ in range(pairs):
        for side, checkout in zip(runs, order):
            side.append(run_once(checkout, figure.args))
    return runs


def steps_lost(out: dict) -> int | None:
    """Steps the dynamic plant's motors lost, summed over every move and axis
    (a move's own figure, not the tray's net count), or None on a plant
    that does not count them."""
    counts = [
        n
        for move in out.get("moves", [])
        for axis in ("x", "y")
        if isinstance(n := (move.get(axis) or {}).get("steps_lost"), int)
    ]
    return sum(counts) if counts else None


def _m(values: list[float]) -> float:
    return statistics.median(values)


def _spread(values: list[float], fmt: str) -> str:
    return f"{format(_m(values), fmt)} ({format(min(values), fmt)}-{format(max(values), fmt)})"


def _ratio(a: list[float], b: list[float]) -> str:
    ratios = [x / y for x, y in zip(a, b, strict=True)]
    return f"{_m(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f})"


def figure_rows(figure: Figure, a: list[Run], b: list[Run]) -> list[str]:
    sim_s = a[0].json()["simulated_s"]
    goal_s = sim_s / figure.goal_x
    ended = sorted({r.json()["stop_reason"] for r in a})
    lost = sorted({n for r in a if (n := steps_lost(r.json())) is not None})
    done = ended == ["done"] and (not lost or lost == [0])
    met = _m([r.wall_s for r in a]) <= goal_s and (done or not figure.must_end_done)
    peak_met = max(r.peak_mib for r in a) <= MEMORY_GOAL_MIB

    def row(what: str, fa, fmt: str, goal: str = "", status: str = "") -> str:
        va = [fa(r) for r in a]
        cells = [f"{figure.label}: {what}", _spread(va, fmt)]
        if b:
            vb = [fa(r) for r in b]
            cells += [_spread(vb, fmt), _ratio(va, vb)]
        return "| " + " | ".join(cells + [goal, status]) + " |"

    ending = ", ".join(ended) + (f", {', '.join(str(n) for n in lost)} steps lost" if lost else "")
    return [
        row("wall s", lambda r: r.wall_s, ".3f", f"{goal_s:.3f}", "met" if met else "not met"),
        row("CPU s", lambda r: r.cpu_s, ".3f"),
        row("real-time factor, wall", lambda r: sim_s / r.wall_s, ".1f", f"{figure.goal_x:g}x"),
        row("real-time factor, CPU", lambda r: sim_s / r.cpu_s, ".1f"),
        row(
            "peak memory MiB",
            lambda r: r.peak_mib,
            ".1f",
            f"{MEMORY_GOAL_MIB:g}",
            "met" if peak_met else "not met",
        ),
        "| "
        + " | ".join(
            [f"{figure.label}: ended", ending]
            + (["", ""] if b else [])
            + (["done", "met" if done else "not met"] if figure.must_end_done else ["", ""])
        )
        + " |",
    ]


def describe(checkout: Path) -> str:
    try:
        head = subprocess.run(
            ["git", "-C", str(checkout), "describe", "--always", "--dirty"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "a checkout"
    return f"`{head}`" if head else "a checkout"


def report(results, skipped: list[str], vs: Path | None, load: tuple[float, float], pairs: int):
    header = (
        "| figure | A | B | A/B (pairs) | goal | status |"
        if vs
        else "| figure | A | goal | status |"
    )
    align = "|---|---:|---:|---:|---:|---|" if vs else "|---|---:|---:|---|"
    lines = [
        START,
        "## Issue 19's full-tray goals (`bench/goals_bench.py`)",
        "",
        f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()} "
        f"({platform.system()} {platform.machine()}); load average {load[0]:.2f} at the start "
        f"of this invocation and {load[1]:.2f} at its end. Whole processes "
        f"(`python -m runner.cli.main simulate --rows 16 --json ...` in each checkout), "
        f"{pairs} runs of each after one uncounted run, "
        + ("A and B in turn; " if vs else "")
        + "medians (min-max); a goal is met when A's median wall time is within it. "
        f"A: this checkout, {describe(REPO)}"
        + (f"; B: `{vs}`, {describe(vs)}, its own caches warm." if vs else "."),
        "",
        header,
        align,
    ]
    for figure, (a, b) in results:
        lines += figure_rows(figure, a, b)
    lines.append("")
    for reason in skipped:
        lines += [f"Not measured: {reason}", ""]
    lines += [
        "`make run` from nothing and the first `pickarm simulate` after install: "
        "`bench/first_run_bench.py --fresh-clone`.",
        "",
        END,
        "",
    ]
    return "\n".join(lines)


def measure(args: argparse.Namespace) -> str:
    load0 = os.getloadavg()[0]
    results, skipped = [], []
    for figure in FIGURES:
        if figure.needs_matiec and not os.environ.get("IEC2C"):
            skipped.append(f"{figure.label} (IEC2C not set).")
            continue
        results.append((figure, paired(figure, REPO, args.vs, args.pairs)))
    return report(results, skipped, args.vs, (load0, os.getloadavg()[0]), args.pairs)


def options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vs", type=Path, help="another checkout to pair against (B)")
    parser.add_argument("--pairs", type=int, default=PAIRS)


def main(argv: list[str] | None = None) -> int:
    return bench_main(__doc__, START, END, measure, options, argv)


if __name__ == "__main__":
    sys.exit(main())
