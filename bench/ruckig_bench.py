"""Ruckig beside the blended move: not a test.

Ruckig (the ``ruckig`` package, community edition; optional bench dependency
``pip install -e '.[bench]'``) is a time-optimal, per-axis, jerk-limited
trajectory generator.  This benchmark plans the same out moves, pick point to
each drop position, with it under the same limits (per axis the maximum speed
and acceleration, and a high jerk limit, ``JERK_M_S3``), and sets its
durations and planning times beside pickarm's, all measured in one run:

* **Ruckig, point to point**: (0, 0) at rest to the drop point at rest in one
  call.  Ruckig has no corridor: X starts at once, with the seedling still in
  its cell (the benchmark samples the trajectory and reports how deep below
  the tray mouth X leaves the pick column).  Nor can it start or stop at the
  start-stop speed: its speed is continuous, so each axis ramps up from 0.
* **Ruckig, corridor by hand**: the move cut at the tray mouth into two calls,
  which is how pickarm's corridor has to be spelled out for Ruckig: Y alone
  from the start-stop speed at the tray bottom up to the mouth, then both
  axes to the drop point with Y kept between the mouth and the apex by
  Ruckig's position limits.  The start-stop speed is given as the boundary
  speeds of the calls (Y starts at v0, X starts at v0, both end at v0 and
  then stop), but a reversal through v0 at the apex is beyond it: Y must pass
  its apex at zero speed, so it may cross the mouth at no more than
  sqrt(2 a r), not pickarm's sqrt(v0^2 + 2 a r).
* **pickarm, blended**: ``codegen.plan.blended.calculate`` (the profile) and
  ``plan_move`` (profile, whole-pulse out and back tables, every check).

What Ruckig cannot express here: the start-stop speed's jump (a motor that
starts, stops or reverses at up to v0 without a ramp), the corridor (x = 0
while y is below the mouth: only per-axis position boxes), and whole pulses
(its trajectories are continuous; pulse tables, exact sums and the speed cap
in whole pulses are pickarm's).

Writes its section of docs/benchmarks.md between ``<!-- ruckig-bench:start -->``
and ``<!-- ruckig-bench:end -->``.

Usage: ``.venv/bin/python bench/ruckig_bench.py [--repeats 200] [--no-write]``
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchdoc import bench_main, cpu_model  # noqa: E402

from codegen.config import load_config  # noqa: E402
from codegen.plan.blended import BlendedInput, calculate, plan_move  # noqa: E402

START = "<!-- ruckig-bench:start -->"
END = "<!-- ruckig-bench:end -->"
#: A jerk limit high enough that Ruckig's jerk phases last 10 us at 0.1 m/s^2.
JERK_M_S3 = 1e4


def _ruckig():
    try:
        import ruckig
    except ImportError:
        return None
    return ruckig


def ruckig_call(rk, start, start_v, target, target_v, vmax, amax, low=None, high=None):
    """One Ruckig calculation for two axes (X, Y); the trajectory, or None
    when Ruckig finds none."""
    inp = rk.InputParameter(2)
    inp.current_position, inp.current_velocity, inp.current_acceleration = (
        list(start),
        list(start_v),
        [0.0, 0.0],
    )
    inp.target_position, inp.target_velocity, inp.target_acceleration = (
        list(target),
        list(target_v),
        [0.0, 0.0],
    )
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [vmax] * 2, [amax] * 2, [JERK_M_S3] * 2
    if low is not None:
        inp.min_position, inp.max_position = list(low), list(high)
    trajectory = rk.Trajectory(2)
    result = rk.Ruckig(2).calculate(inp, trajectory)
    if result not in (rk.Result.Working, rk.Result.Finished):
        return None
    return trajectory


def point_to_point(rk, inp: BlendedInput):
    return [
        ruckig_call(
            rk,
            (0.0, 0.0),
            (0.0, 0.0),
            (inp.drop_x_m, inp.mouth_height_m),
            (0.0, 0.0),
            inp.max_speed_m_s,
            inp.max_accel_m_s2,
        )
    ]


def corridor_by_hand(rk, inp: BlendedInput):
    """Y alone to the mouth, then both to the drop point within [mouth, apex]."""
    v0, a, h, r = inp.start_stop_m_s, inp.max_accel_m_s2, inp.mouth_height_m, inp.rise_m
    v_cross = min(math.sqrt(2 * a * r), math.sqrt(v0 * v0 + 2 * a * h), inp.max_speed_m_s)
    rise = ruckig_call(rk, (0.0, 0.0), (0.0, v0), (0.0, h), (0.0, v_cross), inp.max_speed_m_s, a)
    over = ruckig_call(
        rk,
        (0.0, h),
        (v0, v_cross),
        (inp.drop_x_m, h),
        (v0, -v0),
        inp.max_speed_m_s,
        a,
        low=(0.0, h),
        high=(inp.drop_x_m, h + r),
    )
    return [rise, over]


def depth_off_column_m(pieces, h: float) -> float:
    """How far below the tray mouth the arm is at worst while X is off the
    pick column (0 when the corridor holds)."""
    worst, t0 = 0.0, 0.0
    for tr in pieces:
        n = 4001
        for k in range(n):
            t = tr.duration * k / (n - 1)
            (x, y), _, _ = tr.at_time(t)
            if x > 1e-9:
                worst = max(worst, h - y)
        t0 += tr.duration
    return worst


def median_time(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run(repeats: int) -> str:
    rk = _ruckig()
    config = load_config(None)
    spm = config.steps_per_m
    cap, accel_hz = config.max_speed_m_s * spm, config.motion.max_accel_m_s2 * spm
    start_s = config.motion.motor_start_time_s
    lines = [
        START,
        "## Ruckig beside the blended move (`bench/ruckig_bench.py`)",
        "",
        f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()} "
        f"({platform.system()} {platform.machine()}). Medians of {repeats} calls after a warm-up, "
        "measured in one invocation. Default configuration, the out move to each drop "
        f"position; Ruckig {getattr(rk, '__version__', '') if rk else '(not installed)'} with the same "
        f"per-axis limits and a jerk limit of {JERK_M_S3:g} m/s^3. Move times are the "
        "trajectories' durations; one-way trips add the motor start time "
        f"({start_s:g} s) for each start event (pickarm's convention, section 5.3).",
        "",
    ]
    if rk is None:
        lines += ["Ruckig is not installed (`pip install -e '.[bench]'`): nothing measured.", END]
        return "\n".join(lines) + "\n"
    lines += [
        "| trajectory | planner | move s | one-way s | corridor: deepest below the mouth off the pick column, mm | planning us |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for name, drop in (
        ("trajectory 1", config.geometry.drop1_x_m),
        ("trajectory 2", config.geometry.drop2_x_m),
    ):
        inp = BlendedInput.from_config(config, drop)
        profile = calculate(inp)
        t_profile = median_time(lambda: calculate(inp), repeats)  # noqa: B023 (timed in this iteration)
        t_tables = median_time(
            lambda: plan_move(inp, name, "blend", spm, cap, accel_hz),  # noqa: B023 (timed in this iteration)
            max(10, repeats // 10),
        )
        lines.append(
            f"| {name} | pickarm blended, profile | {profile.total_s:.6f} | "
            f"{profile.total_s + start_s * profile.start_events():.6f} | 0.000 | {t_profile * 1e6:.1f} |"
        )
        lines.append(
            f"| {name} | pickarm blended, profile + whole-pulse tables + checks | "
            f"{profile.total_s:.6f} | {profile.total_s + start_s * profile.start_events():.6f} | 0.000 | "
            f"{t_tables * 1e6:.1f} |"
        )
        for label, plan_fn, events in (
            ("Ruckig point to point (no corridor, from rest)", point_to_point, 1),
            ("Ruckig, corridor by hand (two calls)", corridor_by_hand, 2),
        ):
            pieces = plan_fn(rk, inp)
            t_plan = median_time(lambda: plan_fn(rk, inp), repeats)  # noqa: B023 (timed in this iteration)
            if any(p is None for p in pieces):
                lines.append(f"| {name} | {label} | no trajectory | - | - | {t_plan * 1e6:.1f} |")
                continue
            total = sum(p.duration for p in pieces)
            depth = depth_off_column_m(pieces, inp.mouth_height_m)
            lines.append(
                f"| {name} | {label} | {total:.6f} | {total + start_s * events:.6f} | "
                f"{depth * 1e3:.3f} | {t_plan * 1e6:.1f} |"
            )
    lines += [
        "",
        "- Ruckig point to point is shorter because it breaks the corridor: X leaves the pick "
        "column at once, with the seedling still deep in its cell (the depth column), which the "
        "transplanter cannot do; and its axes start from 0 m/s rather than at the start-stop speed.",
        "- With the corridor spelled out by hand (two calls, Y's apex as a position limit, the "
        "start-stop speed as boundary speeds) Ruckig is slower than pickarm's blended move: its "
        "speed is continuous, so Y reverses at its apex through 0 m/s instead of at the start-stop "
        "speed, and must cross the mouth slower to stop in time.",
        "- What Ruckig cannot express here: the start-stop speed's jump inside a move (a start, stop "
        "or reversal at up to v0 without a ramp), the corridor (x = 0 below the tray mouth is a "
        "constraint between the axes, not a per-axis box), and whole pulses (pickarm's tables, "
        "their exact sums and the speed cap in whole pulses have no counterpart).",
        END,
    ]
    return "\n".join(lines) + "\n"


def options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=200, help="calls per median (default 200)")


def main(argv: list[str] | None = None) -> int:
    return bench_main(__doc__, START, END, lambda args: run(max(1, args.repeats)), options, argv)


if __name__ == "__main__":
    sys.exit(main())
