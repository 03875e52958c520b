"""OpenPLC v3 benchmark: the default job on OpenPLC's runtime against the
plant server (``pickarm commission --runtime openplc --json``).

One run, after a warm-up that builds the core into its cache: the job's wall
time beside its simulated time, the core's own scan statistics (what its
``quit()`` prints), the Modbus master's cycle as the plant saw it (the time
between two command records), and how the run ended.  Without ``OPENPLC`` it
says so and leaves docs/benchmarks.md as it is.

Results go into docs/benchmarks.md between ``<!-- openplc-bench:start -->``
and ``<!-- openplc-bench:end -->``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchdoc import bench_main, cpu_model, pickarm_command, run_process  # noqa: E402

START = "<!-- openplc-bench:start -->"
END = "<!-- openplc-bench:end -->"


def run(args: list[str]) -> dict:
    cmd = [*pickarm_command(), "commission", "--runtime", "openplc", "--json", *args]
    return run_process(cmd, cwd=REPO, timeout=900, ok=(0, 1)).json()


def held_note(got: dict) -> list[str]:
    """A line when this run missed what the test holds (done, 0 endpoint error,
    the planned motor starts), naming the moves that did."""
    totals = got["totals"]
    held = (
        got["stop_reason"] == "done"
        and totals["endpoint_error"] == {"x": 0, "y": 0}
        and totals["starts"] == totals["plan_motor_starts"]
    )
    if held:
        return []
    bad = [
        f"{m['name']} (row {m['row']}) {axis.upper()} {m[axis]['pulses']} pulses of "
        f"{m[axis]['planned_pulses']} in {m[axis]['starts']} starts"
        for m in got["moves"]
        for axis in ("x", "y")
        if m[axis] and m[axis].get("pulses") != m[axis].get("planned_pulses")
    ]
    return [
        f"- This run did not hold (ended {got['stop_reason']}; "
        f"{'; '.join(got['openplc'].get('off_plan') or []) or 'no off-plan finding'}; server "
        f"{got['openplc']['server']}): {'; '.join(bad) or 'see the JSON'}."
    ]


def section(got: dict, load: tuple[float, float]) -> str:
    rt = got["openplc"]
    scan, master, totals = rt["scan"], rt["master"], got["totals"]
    rows = [
        ("rows", got["rows"]),
        ("ended", got["stop_reason"]),
        ("simulated s (the plant's clock)", f"{got['simulated_s']:.3f}"),
        ("job wall s (core up to the end)", f"{rt['wall_time_s']:.3f}"),
        ("process wall s (plan, build from cache, namespace, run)", f"{got['process_wall_s']:.2f}"),
        (
            "endpoint error X/Y, pulses",
            f"{totals['endpoint_error']['x']}/{totals['endpoint_error']['y']}",
        ),
        (
            "motor starts X/Y (plan)",
            f"{totals['starts']['x']}/{totals['starts']['y']} "
            f"({totals['plan_motor_starts']['x']}/{totals['plan_motor_starts']['y']})",
        ),
        ("master poll period, ms", rt["poll_ms"]),
        (
            "master cycle ms: min / p50 / mean / p95 / max",
            " / ".join(
                f"{master[k]:.2f}"
                for k in (
                    "cycle_min_ms",
                    "cycle_p50_ms",
                    "cycle_mean_ms",
                    "cycle_p95_ms",
                    "cycle_max_ms",
                )
            ),
        ),
        ("command records", master["records"]),
        (
            "core scan us: min / avg / max",
            f"{scan['cycle_min_us']} / {scan['cycle_avg_us']} / {scan['cycle_max_us']}",
        ),
        (
            "core wake-up latency us: min / avg / max",
            f"{scan['latency_min_us']} / {scan['latency_avg_us']} / {scan['latency_max_us']}",
        ),
        ("power-up fault (reset by the panel)", rt["power_up"]["fault"] or "none"),
        ("network namespace", "yes" if rt["isolated"] else "no (host loopback)"),
    ]
    lines = [
        START,
        "## OpenPLC v3 (`bench/openplc_bench.py`)",
        "",
        f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()} "
        f"({platform.system()} {platform.machine()}). One `pickarm commission --runtime openplc "
        f"--json` after a warm-up (load average {load[0]:.2f} at the start, {load[1]:.2f} at "
        "the end; the machine is shared). The core runs the program at its 1 ms task; its "
        "Modbus master polls the plant server (wall pace) in a loopback-only network namespace.",
        "",
        "| measure | value |",
        "|---|---|",
        *[f"| {name} | {value} |" for name, value in rows],
        "",
        *held_note(got),
        "- The job's wall time follows the plant's clock: the plant runs in real time, "
        "so the two differ only by the start-up before the first interval.",
        "- A master cycle is the poll period's sleep plus its two transactions (FC 4 of the "
        "status block, FC 16 of the command block); its tail is the shared cores' "
        "scheduling, and it decides the poll period (README, virtual commissioning).",
        END,
        "",
    ]
    return "\n".join(lines)


def measured(args: argparse.Namespace) -> str | None:
    if not os.environ.get("OPENPLC"):
        print("openplc_bench: OPENPLC not set (an OpenPLC v3 checkout, README): skipped")
        return None
    run(["--rows", "1"])  # warm-up: the core's build into its cache
    before = os.getloadavg()[0]
    got = run([])
    after = os.getloadavg()[0]
    return section(got, (before, after))


def main() -> int:
    return bench_main(__doc__, START, END, measured)


if __name__ == "__main__":
    sys.exit(main())
