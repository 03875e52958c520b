"""Simulation benchmark: a full tray (16 rows) at 1 ms scans on each backend.

Measured two ways, in one invocation:

* as a whole process: ``pickarm simulate --rows 16 --backend B --json`` (interpreter
  start, planning, ST generation, program load with warm build caches, the scan
  loop, the metrics), median wall time of a few runs, and the real-time factor
  simulated time / wall time;
* in-process, per scan: the same run with the backend's and the plant's calls
  timed separately, so the cost of one scan splits into backend (write inputs,
  scan, read outputs), plant (the gantry and its two pulse outputs) and the loop
  around them.

Results go into docs/benchmarks.md between ``<!-- sim-bench:start -->`` and
``<!-- sim-bench:end -->``; the rest of the file is left alone.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from codegen.atomic import write_atomic          # noqa: E402
from codegen.config import load_config           # noqa: E402
from codegen.plan import plan as make_plan       # noqa: E402
from runner.backend import available_backends, select_backend  # noqa: E402
from runner.simulate import SimOptions, simulate  # noqa: E402

START = "<!-- sim-bench:start -->"
END = "<!-- sim-bench:end -->"
ROWS = 16
RUNS = 3
TARGETS = {"matiec": 500.0, "engine": 20.0}


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def pickarm_command() -> list[str]:
    exe = Path(sys.executable).with_name("pickarm")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "runner.cli"]


def whole_process(backend: str, build: Path) -> tuple[list[float], dict]:
    """Wall times of RUNS whole-process runs (after one warm-up) and the last JSON."""
    cmd = pickarm_command() + ["simulate", "--rows", str(ROWS), "--backend", backend, "--json",
                               "--build", str(build)]
    subprocess.run(cmd, check=False, capture_output=True, timeout=1800)   # warm the build caches
    times, result = [], {}
    for _ in range(RUNS):
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=1800)
        times.append(time.perf_counter() - t0)
        if proc.returncode != 0:
            raise SystemExit(f"sim_bench: {' '.join(cmd)} failed: {proc.stderr.strip()}")
        result = json.loads(proc.stdout)
    return times, result


class _Timed:
    """Wraps an object's methods, adding their wall time to a shared counter."""

    def __init__(self, inner, methods: tuple[str, ...]):
        self._inner = inner
        self.seconds = 0.0
        for name in methods:
            setattr(self, name, self._wrap(getattr(inner, name)))

    def _wrap(self, fn):
        clock = time.perf_counter

        def timed(*args):
            t0 = clock()
            value = fn(*args)
            self.seconds += clock() - t0
            return value
        return timed

    def __getattr__(self, name):
        return getattr(self._inner, name)


def per_scan_costs(backend: str, build: Path) -> dict[str, float]:
    """Microseconds per scan of backend, plant and loop, from one in-process tray."""
    import runner.simulate as sim

    config = load_config(None)
    planned = make_plan(config)
    inner = select_backend(backend)
    timed_backend = _Timed(inner, ("write_inputs", "scan", "read_outputs"))
    timed_backend.name = inner.name
    timed_backend.load = inner.load
    original = sim.Gantry
    plants: list[_Timed] = []

    def timed_gantry(*args, **kwargs):
        g = original(*args, **kwargs)
        t = _Timed(g, ("apply",))
        plants.append(t)
        return t

    sim.Gantry = timed_gantry
    try:
        result = simulate(config, SimOptions(rows=ROWS, build_dir=build), backend=timed_backend,
                          plan=planned)
    finally:
        sim.Gantry = original
    scans = result.record.scans
    loop = result.record.wall_s
    b, p = timed_backend.seconds, plants[0].seconds
    return {"scans": scans, "backend_us": b / scans * 1e6, "plant_us": p / scans * 1e6,
            "loop_us": max(loop - b - p, 0.0) / scans * 1e6, "total_us": loop / scans * 1e6}


def run() -> str:
    build = REPO / "build" / "bench-sim"
    lines = [
        START,
        "## Simulation (`bench/sim_bench.py`)",
        "",
        f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()} "
        f"({platform.system()} {platform.machine()}). A full tray of {ROWS} rows at 1 ms scans, "
        f"default configuration; median of {RUNS} whole-process runs after a warm-up run "
        "(build caches warm).",
        "",
        "| backend | simulated s | scans | process wall s (median) | real-time factor | target "
        "| per scan: backend us | plant us | loop us | total us |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    backends = available_backends()
    verdicts = []
    for name in backends:
        times, result = whole_process(name, build)
        wall = statistics.median(times)
        sim_s = result["simulated_s"]
        costs = per_scan_costs(name, build)
        target = TARGETS.get(name, 0.0)
        lines.append(
            f"| {name} | {sim_s:.3f} | {result['scans']} | {wall:.3f} | {sim_s / wall:.1f} "
            f"| {target:.0f} | {costs['backend_us']:.1f} | {costs['plant_us']:.1f} "
            f"| {costs['loop_us']:.1f} | {costs['total_us']:.1f} |")
        if target:
            budget_us = sim_s / target / result["scans"] * 1e6
            met = "meets" if sim_s / wall >= target else "misses"
            verdicts.append(f"- {name} {met} its {target:.0f}x target: at {target:.0f}x the whole "
                            f"process may spend {budget_us:.1f} us per scan, start-up included.")
    if not backends:
        lines.append("| (no backend available) | | | | | | | | | |")
    lines += ["", *verdicts]
    lines += [
        "",
        "Per-scan costs come from one in-process tray with the backend's and the plant's calls "
        "timed separately (the timers add about 0.1 us per call). The loop column is the scan "
        "loop itself: the operator script, the change recorder and the dictionary traffic "
        "between backend and plant. The loop, the plant and the process image crossing the "
        "Python/C boundary each cost microseconds per scan in Python, so a 500x matiec run (about "
        "2 us per scan for everything) needs the scan loop and the pulse-output model in C, "
        "with one call from Python per many scans; that is not built (see the runner's notes).",
        END,
        "",
    ]
    return "\n".join(lines)


def replace_section(text: str, section: str) -> str:
    """``text`` with the part between the markers replaced (appended if absent)."""
    if START in text and END in text:
        head, rest = text.split(START, 1)
        _, tail = rest.split(END, 1)
        return head + section.rstrip("\n") + tail
    if not text:
        text = "# Benchmarks\n\nGenerated by the scripts in `bench/` (`make bench`).\n"
    return text.rstrip("\n") + "\n\n" + section


def main() -> int:
    section = run()
    print(section, end="")
    path = REPO / "docs" / "benchmarks.md"
    old = path.read_text(encoding="utf-8") if path.exists() else ""
    write_atomic(path, replace_section(old, section))
    return 0


if __name__ == "__main__":
    sys.exit(main())
