"""The planner's motor check: what it adds to ``pickarm plan`` (not a test).

One invocation, on one machine state: ``pickarm plan --json`` as a whole
process on a configuration the check passes (blended, microstepping 8: the
check's outcome is printed, not assumed), with ``--motor-check off`` and with
``enforce`` cold (an empty motor cache; the stepper's C library already
built, its one-off build timed apart) and warm.  Medians of ``--runs`` runs;
each cold run gets a fresh cache home.  Writes its section of
docs/benchmarks.md (benchdoc.write_section).

Usage: ``.venv/bin/python bench/motor_check_bench.py [--runs 3] [--no-write]``
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchdoc import bench_main, cpu_model, pickarm_command, run_process  # noqa: E402

START = "<!-- motor-check-bench:start -->"
END = "<!-- motor-check-bench:end -->"
CONFIG = '[drive]\nmicrostepping = 8\n[planning]\nmethod = "blended"\n'


def timed(args: list[str], home: Path) -> tuple[float, int]:
    done = run_process(
        pickarm_command() + args, env=dict(os.environ, XDG_CACHE_HOME=str(home)), ok=None
    )
    return done.wall_s, done.returncode


IN_PROCESS = """
import json, statistics, sys, time
from codegen.config import config_with, load_config
from codegen.plan.motor_gate import checked_plan
from codegen.plan.planner import plan
config = load_config(sys.argv[1])
off = config_with(config, {"planning.motor_check": "off"})
t0 = time.perf_counter(); checked_plan(config); cold = time.perf_counter() - t0
def best(f):
    times = []
    for _ in range(15):
        t0 = time.perf_counter(); f(); times.append(time.perf_counter() - t0)
    return statistics.median(times)
print(json.dumps({"cold": cold, "plan": best(lambda: plan(off)), "warm": best(lambda: checked_plan(config))}))
"""


def in_process(config: Path, home: Path) -> dict:
    """The planner and the check timed inside one process (no interpreter
    start or imports: the check's own cost on a loaded machine)."""
    env = dict(os.environ, XDG_CACHE_HOME=str(home))
    return run_process([sys.executable, "-c", IN_PROCESS, str(config)], env=env, cwd=REPO).json()


def section(a: argparse.Namespace) -> str:
    work = Path(tempfile.mkdtemp(prefix="pickarm-motor-bench-"))
    try:
        config = work / "c.toml"
        config.write_text(CONFIG, encoding="utf-8")
        plan = ["plan", "--json", "--config", str(config)]
        base = work / "base"
        build_s, status = timed([*plan, "--motor-check", "enforce"], base)  # builds the library
        lib = base / "pickarm" / "motor-csim"
        off = [timed([*plan, "--motor-check", "off"], base)[0] for _ in range(a.runs)]
        cold = []
        for k in range(a.runs):
            home = work / f"cold{k}"
            (home / "pickarm").mkdir(parents=True)
            shutil.copytree(lib, home / "pickarm" / "motor-csim")
            cold.append(timed([*plan, "--motor-check", "enforce"], home)[0])
        warm = [timed([*plan, "--motor-check", "enforce"], base)[0] for _ in range(a.runs)]
        home = work / "inproc"
        (home / "pickarm").mkdir(parents=True)
        shutil.copytree(lib, home / "pickarm" / "motor-csim")
        inner = in_process(config, home)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    m_off, m_cold, m_warm = (statistics.median(v) for v in (off, cold, warm))
    return "\n".join(
        [
            START,
            "## The planner's motor check (`bench/motor_check_bench.py`)",
            "",
            f"{cpu_model()}, shared with other work; medians of {a.runs} runs of "
            "`pickarm plan --json` on blended at microstepping 8 "
            f"(the check {'passes' if status == 0 else f'exits {status}'} there).",
            "",
            "| run | s | added by the check, s |",
            "|---|---|---|",
            f"| `--motor-check off` | {m_off:.3f} | |",
            f"| enforce, cold (empty motor cache) | {m_cold:.3f} | {m_cold - m_off:+.3f} |",
            f"| enforce, warm | {m_warm:.3f} | {m_warm - m_off:+.3f} |",
            f"| first run, the stepper's C library built too | {build_s:.3f} | |",
            "",
            "Inside one process (no interpreter start or imports, which dominate the "
            "noise above): planning alone "
            f"{inner['plan'] * 1e3:.1f} ms, planning and the warm check "
            f"{inner['warm'] * 1e3:.1f} ms (the check {(inner['warm'] - inner['plan']) * 1e3:+.1f} ms), "
            f"planning and the cold check {inner['cold']:.3f} s.",
            "",
            "Targets: at most +0.5 s cold, +0.02 s warm: the cold check "
            f"{'meets' if m_cold - m_off <= 0.5 else 'misses'} its target, the warm one "
            f"{'meets' if m_warm - m_off <= 0.02 else 'misses'} it here (the model's "
            "exponential integrator, docs/motor-model.md; the replays on two threads).",
            END,
            "",
        ]
    )


def options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=3)


def main() -> int:
    return bench_main(__doc__, START, END, section, options)


if __name__ == "__main__":
    raise SystemExit(main())
