"""CAN benchmark: the soft PLC on the bus, beside the same runs without it.

Whole processes (``pickarm simulate ... --json``, matiec, warm caches), median
of a few runs after a warm-up, in one invocation:

* a full tray (16 rows): without CAN, with the status and command bridge on
  the virtual bus (``--can``: the operator's script as a host's command
  frames, the PLC's cyclic frames; the C scan loop), and the same writing a
  ``.blf`` trace (the Python loop's side of the writer included);
* the default run (2 rows): without CAN (C loop, and the Python loop the
  CiA 402 run takes), and with CiA 402 drives at a 2 ms SYNC
  (``--drive cia402``).

Targets: 100x real time for the full tray with the bridge, 10x for the
CiA 402 run.  It also checks that a run without CAN imports none of
python-can, cantools and canopen.

Results go into docs/benchmarks.md between ``<!-- can-bench:start -->`` and
``<!-- can-bench:end -->``.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchdoc import (  # noqa: E402
    bench_main,
    cpu_model,
    pickarm_command,
    process_env,
    run_process,
    timed_runs,
)

START = "<!-- can-bench:start -->"
END = "<!-- can-bench:end -->"
RUNS = 5

#: (label, extra arguments, rows, target real-time factor or None)
CASES = (
    ("full tray, no CAN", ["--loop", "c"], 16, 500.0),
    ("full tray, status and command bridge on the virtual bus", ["--can"], 16, 100.0),
    ("full tray, bridge and a .blf trace", ["--can", "--can-log", "{tmp}/tray.blf"], 16, None),
    ("2 rows, no CAN, C loop", ["--loop", "c"], 2, None),
    ("2 rows, no CAN, Python loop", ["--loop", "python"], 2, None),
    ("2 rows, CiA 402 drives, 2 ms SYNC", ["--drive", "cia402"], 2, 10.0),
    (
        "2 rows, CiA 402 drives and the bridge, .blf trace",
        ["--drive", "cia402", "--can-log", "{tmp}/cia.blf"],
        2,
        None,
    ),
)


def run_case(args: list[str], rows: int, tmp: str) -> tuple[list[float], dict]:
    cmd = (
        pickarm_command()
        + [
            "simulate",
            "--backend",
            "matiec",
            "--rows",
            str(rows),
            "--json",
            "--build",
            f"{tmp}/build",
        ]
        + [a.format(tmp=tmp) for a in args]
    )
    runs = [r.json() for r in timed_runs(cmd, RUNS, env=process_env())]
    return [r["process_wall_s"] for r in runs], runs[-1]


def imports_without_can(tmp: str) -> list[str]:
    """The CAN packages a run without CAN imports (none, as it should be)."""
    code = (
        "import sys, io, contextlib\n"
        "from runner.cli.main import main\n"
        f"with contextlib.redirect_stdout(io.StringIO()): main(['simulate', '--backend', 'matiec', "
        f"'--rows', '1', '--json', '--build', '{tmp}/build'])\n"
        "print(' '.join(m for m in ('can', 'cantools', 'canopen') if m in sys.modules))\n"
    )
    done = run_process(
        [sys.executable, "-c", code], env=process_env(), cwd=REPO, timeout=600, ok=None
    )
    return done.stdout.split()


def run() -> str:
    with tempfile.TemporaryDirectory(prefix="can-bench-") as tmp:
        load0 = os.getloadavg()[0]
        rows = []
        for label, args, n, target in CASES:
            walls, last = run_case(args, n, tmp)
            wall = statistics.median(walls)
            rows.append(
                (
                    label,
                    n,
                    last["simulated_s"],
                    last["loop"],
                    wall,
                    last["simulated_s"] / wall,
                    target,
                    last.get("can", {}).get("drives", {}).get("frames"),
                )
            )
        leaked = imports_without_can(tmp)
        load1 = os.getloadavg()[0]
    lines = [
        START,
        "## CAN (`bench/can_bench.py`)",
        "",
        f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()} "
        f"({platform.system()} {platform.machine()}). Whole `pickarm simulate --backend matiec --json` "
        f"processes, median of {RUNS} after a warm-up, in one invocation (load average {load0:.2f} at "
        f"the start, {load1:.2f} at the end; the machine is shared, so compare figures within one "
        "invocation).",
        "",
        "| run | rows | simulated s | scan loop | process wall s (median) | real-time factor | target |",
        "|---|---:|---:|---|---:|---:|---:|",
    ]
    for label, n, sim_s, loop, wall, rtf, target, _ in rows:
        lines.append(
            f"| {label} | {n} | {sim_s:.3f} | {loop} | {wall:.3f} | {rtf:.1f} | "
            f"{'-' if target is None else f'{target:g}'} |"
        )
    lines.append("")
    for label, _n, _sim_s, _loop, _wall, rtf, target, _ in rows:
        if target is not None:
            verdict = "meets" if rtf >= target else "misses"
            lines.append(f"- {label}: {verdict} its {target:g}x target ({rtf:.0f}x).")
    frames = next(f for *_, f in rows if f)
    lines += [
        f"- The CiA 402 run exchanges {frames} frames on the drives' bus (targets, SYNCs, PDOs, "
        "heartbeats, delivered synchronously in simulated time) and takes the Python scan loop, "
        "whose pulse-output model and drive plant run in Python every scan.",
        "- A run without CAN imports "
        + (", ".join(leaked) if leaked else "none of python-can, cantools and canopen")
        + ".",
        END,
    ]
    return "\n".join(lines) + "\n"


def main() -> int:
    return bench_main(__doc__, START, END, lambda args: run())


if __name__ == "__main__":
    sys.exit(main())
