"""Dynamic-plant benchmark: the soft PLC on the stepper-motor model.

The goal (the issue's): the default 2-row run on the dynamic plant at 10x real
time or more as a whole process on matiec, a full tray in under a minute.
Measured, in one invocation:

* whole processes, ``pickarm simulate --plant dynamic --json`` (median of a
  few runs after a warm-up: build caches, the plan cache, the motor model's
  characterisation cache and Python's bytecode cache warm):
  the default configuration's 2-row run (which ends early: the arcs' Y loses
  steps on the model and the second row's descent trips the Y limit switch,
  so it is also timed per simulated second), and at microstepping 8, where
  every move plays cleanly, 2 rows and a full tray; matiec with the C scan
  loop, and the engine (the Python loop driving the plant's C twin);
* in-process, per scan of the C scan loop: the program and the plant (both
  motors, the pulse outputs, the recorder) timed in C;
* one axis of the model per simulated second: the C twin against the Python
  reference, the speed-up the C twin brings.

Results go into docs/benchmarks.md between ``<!-- dynamic-bench:start -->``
and ``<!-- dynamic-bench:end -->``.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchdoc import (  # noqa: E402
    bench_main,
    cpu_model,
    pickarm_command,
    process_env,
    timed_runs,
)

START = "<!-- dynamic-bench:start -->"
END = "<!-- dynamic-bench:end -->"
RUNS = 5
TARGET_RTF = 10.0
TRAY_BUDGET_S = 60.0

#: (label, configuration overrides as TOML, rows, backend)
CASES = (
    ("default configuration, 2 rows", "", 2, "matiec"),
    ("microstepping 8, 2 rows", "[drive]\nmicrostepping = 8\n", 2, "matiec"),
    ("microstepping 8, full tray", "[drive]\nmicrostepping = 8\n", 16, "matiec"),
    ("default configuration, 2 rows", "", 2, "engine"),
    ("microstepping 8, 2 rows", "[drive]\nmicrostepping = 8\n", 2, "engine"),
)


def whole_process(config: Path, rows: int, backend: str, build: Path) -> tuple[list[float], dict]:
    """Wall times of RUNS runs after a warm-up, and the last JSON; exit
    status 1 (a fault, or steps lost) is a result here, not a failure."""
    cmd = pickarm_command() + [
        "simulate",
        "--plant",
        "dynamic",
        "--config",
        str(config),
        "--rows",
        str(rows),
        "--backend",
        backend,
        "--json",
        "--build",
        str(build),
    ]
    runs = timed_runs(cmd, RUNS, env=process_env(), ok=(0, 1))
    return [r.wall_s for r in runs], runs[-1].json()


def per_scan(rows: int, overrides: dict, build: Path) -> dict[str, float]:
    """Microseconds per scan of the program and of the plant in the C scan
    loop (timed inside C), and of the whole loop unprofiled."""
    from codegen.config import config_with, load_config
    from runner import PLC_DIR
    from runner.backends import select_backend
    from runner.plant.dynamic import DynamicGantry
    from runner.sim.c_loop import try_run
    from runner.sim.loop import Operator
    from runner.sim.run import cycle_time_estimate_s, prepare_program
    from runner.sim.sim_plan import sim_plan_for

    config = config_with(load_config(None), {**overrides, "simulation.plant": "dynamic"})
    planned = sim_plan_for(config)
    dt = float(config.plc.scan_time_s)
    sources = prepare_program(planned, PLC_DIR, build)
    cap = 1.5 * cycle_time_estimate_s(planned, rows) + 2.0
    out = []
    for _ in range(3):
        backend = select_backend("matiec")
        backend.load(sources, dt)
        plain = try_run(
            backend, DynamicGantry.from_config(config), Operator(rows), dt, cap, required=True
        )
        backend = select_backend("matiec")
        backend.load(sources, dt)
        profile: dict[str, float] = {}
        record = try_run(
            backend,
            DynamicGantry.from_config(config),
            Operator(rows),
            dt,
            cap,
            required=True,
            profile=profile,
        )
        n = record.scans
        out.append(
            {
                "program_us": profile["program_s"] / n * 1e6,
                "plant_us": profile["plant_s"] / n * 1e6,
                "total_us": plain.wall_s / n * 1e6,
            }
        )
    return {k: statistics.median(r[k] for r in out) for k in out[0]}


def model_per_second(microstepping: int) -> tuple[float, float]:
    """Wall seconds per simulated second of one axis (X playing arc2 from
    rest, in 1 ms intervals with the plant's statistics): C twin, Python
    reference."""
    from codegen.config import config_with, load_config
    from codegen.motor.characterize import table_events
    from codegen.motor.stepper import StepperAxis, axis_params
    from codegen.plan.planner import plan
    from runner.sim import paper_runs

    config = config_with(load_config(None), {"drive.microstepping": microstepping})
    arc = plan(config).tables.arc2
    p = axis_params(config, "x")
    events = table_events(arc.x, arc.durations_s)
    t_end = events[-1][0] + 0.05

    def timed() -> float:
        t0 = time.perf_counter()
        paper_runs.play_sampled(p, events, t_end, 0.001)
        return (time.perf_counter() - t0) / t_end

    c = statistics.median(timed() for _ in range(RUNS))
    original = paper_runs.model_axis
    paper_runs.model_axis = lambda p, start=0, at_steps=None: StepperAxis(
        p, start, stats=True, at_steps=at_steps
    )
    try:
        python = timed()
    finally:
        paper_runs.model_axis = original
    return c, python


def run() -> str:
    from runner.backends import available_backends

    build = REPO / "build" / "bench-dynamic"
    backends = available_backends()
    load_before = os.getloadavg()[0]
    lines = [
        START,
        "## Dynamic plant (`bench/dynamic_bench.py`)",
        "",
        f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()} "
        f"({platform.system()} {platform.machine()}). `pickarm simulate --plant dynamic` as whole "
        f"processes, 1 ms scans, the model's RK4 at 10 us; median of {RUNS} runs after a warm-up run "
        "(build, plan, characterisation and bytecode caches warm). The machine is shared: compare "
        "figures within one invocation (LOAD_NOTE).",
        "",
        "| case | backend | scan loop | simulated s | ended | process wall s (median) | real-time factor "
        "| wall s per simulated s |",
        "|---|---|---|---:|---|---:|---:|---:|",
    ]
    verdicts = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, (label, toml, rows, backend) in enumerate(CASES):
            if backend not in backends:
                continue
            config = Path(tmp) / f"case{k}.toml"
            config.write_text(toml, encoding="utf-8")
            times, result = whole_process(config, rows, backend, build)
            wall = statistics.median(times)
            sim_s = result["simulated_s"]
            lines.append(
                f"| {label} | {backend} | {result['loop']} | {sim_s:.3f} | {result['stop_reason']} "
                f"| {wall:.3f} | {sim_s / wall:.1f} | {wall / sim_s:.4f} |"
            )
            if backend == "matiec" and rows == 2:
                met = "meets" if sim_s / wall >= TARGET_RTF else "misses"
                verdicts.append(
                    f"- {label} on matiec {met} the {TARGET_RTF:.0f}x goal: {sim_s / wall:.1f}x "
                    f"({wall:.2f} s for {sim_s:.2f} s simulated, start-up included)."
                )
            if backend == "matiec" and rows == 16:
                met = "meets" if wall < TRAY_BUDGET_S else "misses"
                verdicts.append(
                    f"- A full tray ({label}) {met} the under-a-minute goal: {wall:.2f} s."
                )
    if "matiec" in backends:
        costs = per_scan(2, {"drive.microstepping": 8}, build)
        lines += [
            "",
            *verdicts,
            "",
            "Per scan of the C scan loop, microstepping 8, 2 rows (medians of 3 in-process runs): "
            f"program {costs['program_us']:.2f} us, plant (both motors, the pulse outputs, the "
            f"recorder) {costs['plant_us']:.2f} us, timed inside C; {costs['total_us']:.2f} us a scan "
            "unprofiled, the loop's Python between chunks included.",
        ]
    lines += [
        "",
        "One axis of the model per simulated second (X playing arc2 from rest, 1 ms intervals "
        "with the plant's statistics): the C twin against the Python reference.",
        "",
        "| microstepping | C twin wall s per simulated s | Python wall s per simulated s | speed-up |",
        "|---:|---:|---:|---:|",
    ]
    for m in (1, 8):
        c, python = model_per_second(m)
        lines.append(f"| {m} | {c:.4f} | {python:.3f} | {python / c:.0f}x |")
    lines += ["", END, ""]
    note = f"load average {load_before:.2f} at the start, {os.getloadavg()[0]:.2f} at the end"
    return "\n".join(lines).replace("LOAD_NOTE", note)


def main() -> int:
    return bench_main(__doc__, START, END, lambda args: run())


if __name__ == "__main__":
    sys.exit(main())
