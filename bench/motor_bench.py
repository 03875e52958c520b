"""Motor-model benchmark: what the Python reference of the dynamic stepper model
(codegen/motor/stepper.py) costs per simulated second: the cost its C twin
(codegen/motor/csim/stepper.c) is measured against.

Measured in-process on one axis of the default configuration:

* the X axis playing the second arc's table (2.9 s, up to 2 kHz full steps,
  the cycle's longest X move) as an ideal pulse output plays it, at
  microstepping 1 and 8 (8 x the step events), with the averaged chopper,
  and at microstepping 1 with the hysteresis chopper (on the generic chopper
  drive: the shipped drive interpolates, which that bridge cannot model);
* an axis holding still (no step events): what an idle axis costs, since a
  plant integrates both axes all the time.

Each case: median wall time of RUNS runs; the cost per simulated second, the
integration steps per simulated second and the cost per step.  Then what that
means for the default 2-row soft-PLC run (its simulated time from the plan)
with both axes on the dynamic plant.

Results go into docs/benchmarks.md between ``<!-- motor-bench:start -->`` and
``<!-- motor-bench:end -->``.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchdoc import bench_main, cpu_model  # noqa: E402

START = "<!-- motor-bench:start -->"
END = "<!-- motor-bench:end -->"
RUNS = 5
#: The default 2-row run on the soft PLC, simulated seconds (pickarm simulate
#: --json's simulated_s, default configuration): the goal is 10 x real time
#: for it as a whole process, and a full tray (16 rows) in under a minute.
TARGET_FACTOR = 10.0


def _config(microstepping: int, chopper: str):
    from codegen.config import config_with, load_config

    shipped = load_config(None)
    overrides: dict[str, object] = {"drive.microstepping": microstepping, "drive.chopper": chopper}
    if chopper == "hysteresis":
        # the shipped drive interpolates, which the switching bridge cannot model
        # (codegen.config): the bare chopper of the same motor, its anti-resonance
        # damping moved to the load, as tests/plant/test_stepper_twin.py does
        damping = shipped.drive.anti_resonance_n_m_s
        overrides.update(
            {
                "drive.profile": "generic_chopper",
                "drive.anti_resonance_n_m_s": 0.0,
                "load.x.oscillation_damping_n_m_s": damping,
                "load.y.oscillation_damping_n_m_s": damping,
            }
        )
    return config_with(shipped, overrides)


def case_table(microstepping: int, chopper: str) -> dict:
    from codegen.motor.characterize import table_events
    from codegen.motor.stepper import StepperAxis, axis_params
    from codegen.plan.planner import plan

    config = _config(microstepping, chopper)
    move = plan(config).tables.arc2
    events = table_events(move.x, move.durations_s)
    span = events[-1][0] + 0.05
    p = axis_params(config, "x")
    walls, steps = [], 0
    for _ in range(RUNS):
        axis = StepperAxis(p)
        t0 = time.perf_counter()
        axis.advance(span, events)
        walls.append(time.perf_counter() - t0)
        steps = axis.substeps
    wall = statistics.median(walls)
    return {
        "case": f"X plays arc2, microstepping {microstepping}, {chopper}",
        "simulated_s": span,
        "events": len(events),
        "wall_s": wall,
        "s_per_simulated_s": wall / span,
        "steps_per_simulated_s": steps / span,
        "us_per_step": wall / steps * 1e6,
    }


def case_idle() -> dict:
    from codegen.motor.stepper import StepperAxis, axis_params

    config = _config(1, "averaged")
    p = axis_params(config, "y")
    span = 1.0
    walls, steps = [], 0
    for _ in range(RUNS):
        axis = StepperAxis(p)
        t0 = time.perf_counter()
        for k in range(1000):  # in 1 ms scans, as a plant is called
            axis.advance((k + 1) * 1e-3)
        walls.append(time.perf_counter() - t0)
        steps = axis.substeps
    wall = statistics.median(walls)
    return {
        "case": "Y held still (no events), 1 ms calls",
        "simulated_s": span,
        "events": 0,
        "wall_s": wall,
        "s_per_simulated_s": wall / span,
        "steps_per_simulated_s": steps / span,
        "us_per_step": wall / steps * 1e6,
    }


def two_row_simulated_s() -> float:
    """The default 2-row run's simulated time, from the plan (the sequence's
    moves, dwells and tray advance as pickarm simulate runs them)."""
    from codegen.config import load_config
    from runner.sim.run import cycle_time_estimate_s
    from runner.sim.sim_plan import sim_plan_for

    config = load_config(None)
    return cycle_time_estimate_s(sim_plan_for(config), 2)


def section(results: list[dict], two_row_s: float) -> str:
    machine = (
        f"{cpu_model()}, {_cores()} cores, Python {platform.python_version()} "
        f"({platform.system()} {platform.machine()})"
    )
    rows = [
        f"| {r['case']} | {r['simulated_s']:.3f} | {r['events']} | {r['wall_s']:.3f} | "
        f"{r['s_per_simulated_s']:.3f} | {r['steps_per_simulated_s']:.0f} | "
        f"{r['us_per_step']:.2f} |"
        for r in results
    ]
    ms1, ms8 = results[0], results[1]
    budget = 1.0 / TARGET_FACTOR / 2.0  # wall s per simulated s per axis
    lines = [
        START,
        "## Dynamic motor model, Python reference (`bench/motor_bench.py`)",
        "",
        f"Machine: {machine}. One axis of the default configuration (RK4 at "
        "`simulation.motor_time_step_s` = 10 us, step events and chopper switches on step "
        f"boundaries); median of {RUNS} in-process runs. The machine is shared: compare "
        "figures within one invocation.",
        "",
        "| case | simulated s | step events | wall s | wall s per simulated s | RK4 steps per "
        "simulated s | us per RK4 step |",
        "|---|---:|---:|---:|---:|---:|---:|",
        *rows,
        "",
        f"- The default 2-row run simulates {two_row_s:.2f} s. Both axes on this reference "
        f"would take about {2 * ms1['s_per_simulated_s'] * two_row_s:.1f} s of plant time "
        f"at microstepping 1 and {2 * ms8['s_per_simulated_s'] * two_row_s:.1f} s at 8, "
        f"{1 / (2 * ms1['s_per_simulated_s']):.2f}x and {1 / (2 * ms8['s_per_simulated_s']):.2f}x "
        "real time before the PLC's own cost.",
        f"- For {TARGET_FACTOR:g}x real time as a whole process the plant may spend at most "
        f"{budget * 1e3:.0f} ms per simulated second per axis, less the PLC's scans and start-up: "
        f"the C twin must be at least {ms1['s_per_simulated_s'] / budget:.0f}x (microstepping 1) "
        f"and {ms8['s_per_simulated_s'] / budget:.0f}x (8) faster than this reference; a full "
        f"tray (16 rows, about {8 * two_row_s:.0f} s simulated) in under a minute asks for "
        f"{ms1['s_per_simulated_s'] * 2 * 8 * two_row_s / 60:.1f}x at microstepping 1.",
        "- The cost is set by the integration step (10 us: 100 000 RK4 steps per simulated "
        "second, each four evaluations of the right-hand side) far more than by the step "
        "events, which add one shortened step each.",
        END,
    ]
    return "\n".join(lines) + "\n"


def _cores() -> int:
    import os

    return os.cpu_count() or 1


def measured(args: argparse.Namespace) -> str:
    results = [
        case_table(1, "averaged"),
        case_table(8, "averaged"),
        case_table(1, "hysteresis"),
        case_idle(),
    ]
    return section(results, two_row_simulated_s())


def main() -> int:
    return bench_main(__doc__, START, END, measured)


if __name__ == "__main__":
    sys.exit(main())
