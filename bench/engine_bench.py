"""The embedded engine's full tray as a whole process, paired with another checkout.

``python bench/engine_bench.py [--vs DIR] [--pairs N]``

A is this checkout, B (with ``--vs``) another one, such as the commit before
in a clone of its own with its caches warm; both run with this interpreter
as ``python -m runner.cli.main simulate --rows 16 --json --backend engine``
in their own directory, in turn, A B A B ..., after one uncounted run of each
(caches and bytecode warm).  Of every run: the wall time, the CPU time (user
+ system, the operating system's accounting of the finished process, from
``os.wait4``) and the peak resident memory; the medians, and the median of
the pairs' ratios A/B, which holds when the machine's speed drifts.  The CPU
time is given beside the wall time because on a shared machine a process
waits for the processor: the wall time then measures the load, the CPU time
the work.

Then, in this process, the cost per scan of the engine on each scan loop
(``--loop c``: the C scan loop runs the pulse outputs, the plant and the
recorder and calls the program in Python; ``--loop python``: the reference
loop), as CPU microseconds per scan of the whole simulation.

Results go into docs/benchmarks.md between ``<!-- engine-bench:start -->``
and ``<!-- engine-bench:end -->``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchdoc import Run, bench_main, cpu_model, process_env, run_process  # noqa: E402

START = "<!-- engine-bench:start -->"
END = "<!-- engine-bench:end -->"
ROWS = 16
PAIRS = 5
GOAL = 100.0  # issue 19: a full tray at >= 100x real time
ARGS = ("-m", "runner.cli.main", "simulate", "--rows", str(ROWS), "--json", "--backend", "engine")


def run_once(checkout: Path) -> Run:
    """One whole process in ``checkout``, timed, and accounted by ``os.wait4``."""
    return run_process([sys.executable, *ARGS], cwd=checkout, env=process_env())


def paired(a: Path, b: Path | None, pairs: int) -> dict[str, list[Run]]:
    runs: dict[str, list[Run]] = {"A": [], "B": []}
    order = [("A", a)] + ([("B", b)] if b is not None else [])
    for _, checkout in order:  # warm-up: caches, bytecode
        run_once(checkout)
    for _ in range(pairs):
        for name, checkout in order:
            runs[name].append(run_once(checkout))
    return runs


def per_scan() -> dict[str, dict[str, float]]:
    """CPU microseconds per scan of one in-process full tray on each loop."""
    import runner.sim.run as sim
    from codegen.config import load_config
    from runner.backends import select_backend
    from runner.sim.sim_plan import sim_plan_for

    config = load_config(None)
    planned = sim_plan_for(config)
    found = {}
    for loop in ("c", "python"):
        backend = select_backend("engine")
        c0 = time.process_time()
        result = sim.simulate(
            config,
            sim.SimOptions(rows=ROWS, build_dir=REPO / "build" / "sim", loop=loop),
            backend=backend,
            sim_plan=planned,
        )
        cpu = time.process_time() - c0
        scans = result.record.scans
        assert result.record.loop == loop
        found[loop] = {
            "scans": scans,
            "cpu_us": cpu / scans * 1e6,
            "loop_wall_us": result.record.wall_s / scans * 1e6,
        }
    return found


def _median(values) -> float:
    return statistics.median(values)


def _row(label: str, a: list[float], b: list[float] | None, fmt: str) -> str:
    am = format(_median(a), fmt)
    if not b:
        return f"| {label} | {am} ({format(min(a), fmt)}-{format(max(a), fmt)}) | | |"
    ratios = [x / y for x, y in zip(a, b, strict=True)]
    return (
        f"| {label} | {am} ({format(min(a), fmt)}-{format(max(a), fmt)}) "
        f"| {format(_median(b), fmt)} ({format(min(b), fmt)}-{format(max(b), fmt)}) "
        f"| {_median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f}) |"
    )


def report(runs, vs: Path | None, scans: dict, load: tuple[float, float]) -> str:
    a, b = runs["A"], runs["B"] or None
    sim_s = a[0].json()["simulated_s"]
    goal_s = sim_s / GOAL
    lines = [
        START,
        "## The embedded engine's full tray (`bench/engine_bench.py`)",
        "",
        f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()} "
        f"({platform.system()} {platform.machine()}); load average {load[0]:.1f} at the start "
        f"of this invocation and {load[1]:.1f} at its end (the machine is shared; "
        "see the CPU time). `python -m runner.cli.main simulate --rows 16 --json --backend engine` as a "
        f"whole process: {sim_s:g} simulated seconds, {a[0].json()['scans']} scans, scan loop "
        f"`{a[0].json()['loop']}` (A)"
        + (f", against `{b[0].json()['loop']}` (B)" if b else "")
        + f"; {len(a)} runs of each"
        + (", in turn A B A B ..." if b else "")
        + ", after one uncounted run of each; medians (min-max).",
        "",
    ]
    if b:
        lines += [
            f"A: this checkout, {_describe(REPO)}. B: `{vs}`, "
            + _describe(vs)
            + ", its own caches warm, the same interpreter.",
            "",
        ]
    lines += [
        "| figure | A | B | A/B (pairs) |",
        "|---|---:|---:|---:|",
        _row("wall s", [r.wall_s for r in a], [r.wall_s for r in b] if b else None, ".3f"),
        _row(
            "CPU s (user + system)",
            [r.cpu_s for r in a],
            [r.cpu_s for r in b] if b else None,
            ".3f",
        ),
        _row(
            "real-time factor, wall",
            [sim_s / r.wall_s for r in a],
            [sim_s / r.wall_s for r in b] if b else None,
            ".1f",
        ),
        _row(
            "real-time factor, CPU",
            [sim_s / r.cpu_s for r in a],
            [sim_s / r.cpu_s for r in b] if b else None,
            ".1f",
        ),
        "",
        "Peak resident memory (ru_maxrss of each process), median: "
        f"A {_median([r.peak_mib for r in a]):.1f} MiB"
        + (f", B {_median([r.peak_mib for r in b]):.1f} MiB" if b else "")
        + " (goal: 64 MiB).",
        "",
        f"The goal ({GOAL:.0f}x) allows {goal_s:.3f} s for the whole process, "
        f"{goal_s / a[0].json()['scans'] * 1e6:.1f} us a scan start-up included.",
        "",
        "In one process, CPU per scan of the whole simulation (microseconds):",
        "",
        "| scan loop | scans | CPU us/scan | loop wall us/scan |",
        "|---|---:|---:|---:|",
    ]
    for loop, found in scans.items():
        lines.append(
            f"| {loop} | {found['scans']} | {found['cpu_us']:.2f} | {found['loop_wall_us']:.2f} |"
        )
    lines += ["", END, ""]
    return "\n".join(lines)


def _describe(checkout: Path | None) -> str:
    if checkout is None:
        return ""
    try:
        head = subprocess.run(
            ["git", "-C", str(checkout), "describe", "--always", "--dirty"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "a checkout"
    return f"commit `{head.split()[0]}`" if head else "a checkout"


def section(args: argparse.Namespace) -> str:
    load0 = os.getloadavg()[0]
    runs = paired(REPO, args.vs, args.pairs)
    scans = per_scan()
    return report(runs, args.vs, scans, (load0, os.getloadavg()[0]))


def options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vs", type=Path, help="another checkout to pair against (B)")
    parser.add_argument("--pairs", type=int, default=PAIRS)


def main(argv: list[str] | None = None) -> int:
    return bench_main(__doc__, START, END, section, options, argv)


if __name__ == "__main__":
    sys.exit(main())
