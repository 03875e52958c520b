"""Simulation benchmark: a full tray (16 rows) at 1 ms scans on each backend.

Measured three ways, in one invocation:

* as a whole process: ``pickarm simulate --rows 16 --backend B --loop L --json``
  (interpreter start, the plan from its cache, the tables written, program
  load with warm build caches, the scan loop, the metrics), median wall time
  of a few runs, and the real-time factor simulated time / wall time; for
  matiec with the C scan loop (``--loop c``, what ``auto`` takes) and with the
  Python reference loop; and for the C scan loop once more with the plan cache
  emptied before every run (planning and ST generation included);
* the same process split into its stages (``sim_bench.py --stages`` runs one
  process that times each stage of what ``pickarm simulate`` does);
* in-process, per scan: for the C scan loop the program's scans and the plant's
  intervals timed in C (:func:`runner.sim.c_loop.try_run` ``profile``);
  for the Python loop the backend's and the plant's calls timed separately,
  so the cost of one scan splits into backend, plant and the loop around them.

The whole-process runs get the environment without ``PYTHONDONTWRITEBYTECODE``,
so Python's bytecode cache is used as on an ordinary installation.

Results go into docs/benchmarks.md between ``<!-- sim-bench:start -->`` and
``<!-- sim-bench:end -->``; the rest of the file is left alone.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

T_START = time.perf_counter()  # --stages: imports are timed from here

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from benchdoc import (  # noqa: E402
    bench_main,
    cpu_model,
    pickarm_command,
    process_env,
    timed_runs,
)

START = "<!-- sim-bench:start -->"
END = "<!-- sim-bench:end -->"
ROWS = 16
RUNS = 5
TARGETS = {"matiec": 500.0, "engine": 20.0}
#: (backend, scan loop) measured as whole processes
CASES = (("matiec", "c"), ("matiec", "python"), ("engine", "python"))


def whole_process(
    backend: str, loop: str, build: Path, cold_plan: bool = False
) -> tuple[list[float], dict]:
    """Wall times of RUNS whole-process runs (after one warm-up) and the last
    JSON; with ``cold_plan`` the plan cache's entry is removed before each run."""
    cmd = pickarm_command() + [
        "simulate",
        "--rows",
        str(ROWS),
        "--backend",
        backend,
        "--loop",
        loop,
        "--json",
        "--build",
        str(build),
    ]
    runs = timed_runs(cmd, RUNS, before=_forget_plan if cold_plan else None, env=process_env())
    return [r.wall_s for r in runs], runs[-1].json()


def _forget_plan() -> None:
    from codegen.config import load_config
    from runner.sim.sim_plan import cache_dir, cache_key

    (cache_dir() / f"{cache_key(load_config(None))}.json").unlink(missing_ok=True)


# ---------------------------------------------------------------- stages of one process


def stages(build: Path) -> dict[str, float]:
    """Seconds of each stage of ``pickarm simulate --rows 16 --backend matiec
    --json`` done step by step in this process (run with ``--stages``)."""
    marks: list[tuple[str, float]] = [("", T_START)]

    def mark(name: str) -> None:
        marks.append((name, time.perf_counter()))

    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as runner.cli.main does
    from runner.cli.main import build_parser

    build_parser()
    # what the simulate path imports lazily, so that later stages time work only
    import importlib

    for module in (
        "runner.sim.sim_plan",
        "runner.sim.c_loop",
        "runner.backends.matiec.backend",
        "runner.sim.run",
        "runner.csim",
        "runner.sim.path_kernel",
    ):
        importlib.import_module(module)
    mark("imports")
    from codegen.config import load_config

    config = load_config(None)
    mark("configuration")
    from runner.sim.sim_plan import sim_plan_for

    planned = sim_plan_for(config)
    mark("plan (from its cache)")
    from runner import PLC_DIR
    from runner.backends import select_backend
    from runner.backends.iomap import read_iomap
    from runner.plant.gantry import Gantry
    from runner.plant.records import GantryParams
    from runner.signals import check_required
    from runner.sim import path_kernel
    from runner.sim.loop import Operator
    from runner.sim.run import (
        cycle_time_estimate_s,
        measure,
        metrics_reference,
        prepare_program,
        scan_loop,
    )

    check_required(read_iomap(PLC_DIR / "softplc" / "softplc.st"))
    sources = prepare_program(planned, PLC_DIR, build)
    mark("tables and I/O map check")
    backend = select_backend("matiec")
    dt = float(config.plc.scan_time_s)
    backend.load(sources, dt)
    mark("build-cache check and load")
    plant = Gantry(GantryParams.from_config(config))
    record = scan_loop(
        "auto", backend, plant, Operator(ROWS), dt, 1.5 * cycle_time_estimate_s(planned, ROWS) + 2.0
    )
    mark("scan loop")
    result = measure(
        backend.name,
        ROWS,
        dt,
        record,
        metrics_reference(planned),
        path_kernel=path_kernel.path_kernel(),
    )
    mark("metrics")
    from runner.sim.report import result_json

    json.dumps(result_json(result), indent=2, allow_nan=False)
    mark("JSON output")
    assert record.loop == "c" and record.stop_reason == "done", (record.loop, record.stop_reason)
    return {name: t - marks[i][1] for i, (name, t) in enumerate(marks[1:])}


def import_cost(module: str, preload: str = "", runs: int = RUNS) -> float:
    """Median seconds a fresh interpreter needs to import ``module`` after
    ``preload`` (comma-separated modules), start-up and preload excluded."""
    first = f"import {preload}; " if preload else ""
    code = (
        "import os, time; os.environ.setdefault('OPENBLAS_NUM_THREADS', '1'); "
        + first
        + f"t = time.perf_counter(); import {module}; print(time.perf_counter() - t)"
    )
    measured = timed_runs(
        [sys.executable, "-c", code], runs, warm_up=False, env=process_env(), timeout=600
    )
    return statistics.median(float(r.stdout) for r in measured)


def stage_breakdown(build: Path) -> tuple[float, dict[str, float]]:
    """(median interpreter start-up, median seconds per stage) over RUNS processes."""
    start = timed_runs([sys.executable, "-c", "pass"], RUNS, env=process_env())
    per_stage: dict[str, list[float]] = {}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--stages", str(build)]
    for run in timed_runs(cmd, RUNS, env=process_env()):
        for name, seconds in run.json().items():
            per_stage.setdefault(name, []).append(seconds)
    return (
        statistics.median(r.wall_s for r in start),
        {k: statistics.median(v) for k, v in per_stage.items()},
    )


# ---------------------------------------------------------------- per scan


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


def per_scan_python_loop(backend: str, build: Path) -> dict[str, float]:
    """Microseconds per scan of backend, plant and loop, from one in-process
    tray on the Python loop."""
    import runner.sim.run as sim
    from codegen.config import load_config
    from runner.backends import select_backend
    from runner.sim.sim_plan import sim_plan_for

    config = load_config(None)
    planned = sim_plan_for(config)
    inner = select_backend(backend)
    timed_backend = _Timed(inner, ("write_inputs", "scan", "read_outputs"))
    timed_backend.name = inner.name
    timed_backend.load = inner.load
    original = sim.make_plant
    plants: list[_Timed] = []

    def timed_plant(*args, **kwargs):
        g = original(*args, **kwargs)
        t = _Timed(g, ("apply",))
        plants.append(t)
        return t

    sim.make_plant = timed_plant
    try:
        result = sim.simulate(
            config,
            sim.SimOptions(rows=ROWS, build_dir=build, loop="python"),
            backend=timed_backend,
            sim_plan=planned,
        )
    finally:
        sim.make_plant = original
    scans = result.record.scans
    loop = result.record.wall_s
    b, p = timed_backend.seconds, plants[0].seconds
    return {
        "scans": scans,
        "backend_us": b / scans * 1e6,
        "plant_us": p / scans * 1e6,
        "loop_us": max(loop - b - p, 0.0) / scans * 1e6,
        "total_us": loop / scans * 1e6,
    }


def per_scan_c_loop(build: Path, runs: int = RUNS) -> dict[str, float]:
    """Microseconds per scan of the program, the C plant (with the recorder)
    and the rest of the loop (Python between chunks), for the C scan loop;
    medians of ``runs`` in-process trays, and the unprofiled loop time."""
    from codegen.config import load_config
    from runner import PLC_DIR
    from runner.backends import select_backend
    from runner.plant.gantry import Gantry
    from runner.plant.records import GantryParams
    from runner.sim.c_loop import try_run
    from runner.sim.loop import Operator
    from runner.sim.run import cycle_time_estimate_s, prepare_program
    from runner.sim.sim_plan import sim_plan_for

    config = load_config(None)
    planned = sim_plan_for(config)
    dt = float(config.plc.scan_time_s)
    sources = prepare_program(planned, PLC_DIR, build)
    cap = 1.5 * cycle_time_estimate_s(planned, ROWS) + 2.0
    rows: list[dict[str, float]] = []
    for _ in range(runs):
        backend = select_backend("matiec")
        backend.load(sources, dt)
        plain = try_run(
            backend,
            Gantry(GantryParams.from_config(config)),
            Operator(ROWS),
            dt,
            cap,
            required=True,
        )
        backend = select_backend("matiec")
        backend.load(sources, dt)
        profile: dict[str, float] = {}
        record = try_run(
            backend,
            Gantry(GantryParams.from_config(config)),
            Operator(ROWS),
            dt,
            cap,
            required=True,
            profile=profile,
        )
        n = record.scans
        rows.append(
            {
                "scans": n,
                "backend_us": profile["program_s"] / n * 1e6,
                "plant_us": profile["plant_s"] / n * 1e6,
                "loop_us": max(record.wall_s - profile["program_s"] - profile["plant_s"], 0.0)
                / n
                * 1e6,
                "total_us": plain.wall_s / n * 1e6,
                "clock_us": max(record.wall_s - plain.wall_s, 0.0) / n * 1e6,
            }
        )
    return {k: statistics.median(r[k] for r in rows) for k in rows[0]}


def library_load_cost(runs: int = RUNS) -> float:
    """Median seconds a fresh interpreter needs for :func:`runner.csim.get_lib`
    with the library in its cache: the key (the sources hashed), the
    checksum, dlopen and the checks against the Python definitions."""
    code = (
        "import time, runner.csim as c; t = time.perf_counter(); c.get_lib(); "
        "print(time.perf_counter() - t)"
    )
    measured = timed_runs([sys.executable, "-c", code], runs, env=process_env(), cwd=REPO)
    return statistics.median(float(r.stdout) for r in measured)


def separate_vs_linked(build: Path, runs: int = 2 * RUNS + 1) -> dict[str, list[float]]:
    """Scan-loop seconds of full trays on the C scan loop with runner/csim as
    its own library (as shipped) and with the same sources linked into the
    program library (the program's glue and matiec's C compiled together with
    them, the same flags), interleaved in one process; the two runs of every
    pair must give the same record."""
    import ctypes
    import subprocess as sp

    from codegen.config import load_config
    from runner import PLC_DIR, csim
    from runner.backends import select_backend
    from runner.backends.matiec import build as cbuild
    from runner.backends.matiec.backend import NativeScan
    from runner.backends.matiec.toolchain import find_matiec
    from runner.plant.gantry import Gantry
    from runner.plant.records import GantryParams
    from runner.sim.c_loop import try_run
    from runner.sim.loop import Operator
    from runner.sim.run import cycle_time_estimate_s, prepare_program
    from runner.sim.sim_plan import sim_plan_for

    config = load_config(None)
    dt = float(config.plc.scan_time_s)
    planned = sim_plan_for(config)
    sources = prepare_program(planned, PLC_DIR, build)
    cap = 1.5 * cycle_time_estimate_s(planned, ROWS) + 2.0
    shipped = select_backend("matiec")
    shipped.load(sources, dt)
    program = shipped.built.directory
    linked_path = build / "libpaplc-linked.so"
    sp.run(
        [
            cbuild.find_cc(),
            *cbuild.CFLAGS,
            "-I",
            str(find_matiec().c_include),
            "-I",
            str(program),
            *(
                str(program / name)
                for name in (
                    cbuild.GLUE_FILE,
                    f"{cbuild.CONFIG_NAME}.c",
                    f"{cbuild.RESOURCE_NAME}.c",
                )
            ),
            "-I",
            str(csim.MOTOR_CSIM_DIR),
            *(str(path) for path in csim.source_paths()),
            "-o",
            str(linked_path),
            *cbuild.LDFLAGS,
        ],
        check=True,
        capture_output=True,
    )
    linked = csim.load_library(linked_path)
    signals = shipped.native_scan().signals

    class Linked:
        """The program of the linked library, its scan offered to C."""

        name = "matiec"

        def native_scan(self):
            return NativeScan(
                ctypes.cast(linked.pa_scan, ctypes.c_void_p).value,
                ctypes.addressof(ctypes.c_uint8.in_dll(linked, "pa_in")),
                ctypes.addressof(ctypes.c_uint8.in_dll(linked, "pa_out")),
                signals,
                lambda: None,
                linked,
            )

    def tray(kind: str):
        plant = Gantry(GantryParams.from_config(config))
        if kind == "linked":
            linked.pa_init()
            return try_run(Linked(), plant, Operator(ROWS), dt, cap, required=True, lib=linked)
        backend = select_backend("matiec")
        backend.load(sources, dt)
        return try_run(backend, plant, Operator(ROWS), dt, cap, required=True)

    seconds: dict[str, list[float]] = {"separate": [], "linked": []}
    for i in range(runs):
        records = {}
        for kind in ("separate", "linked") if i % 2 else ("linked", "separate"):
            records[kind] = tray(kind)
            seconds[kind].append(records[kind].wall_s)
        a, b = records["separate"], records["linked"]
        assert (a.scans, a.recorder.changes, repr(a.plant)) == (
            b.scans,
            b.recorder.changes,
            repr(b.plant),
        )
    return seconds


# ---------------------------------------------------------------- the report


def run() -> str:
    from runner.backends import available_backends

    build = REPO / "build" / "bench-sim"
    backends = available_backends()
    load_before = os.getloadavg()[0]
    lines = [
        START,
        "## Simulation (`bench/sim_bench.py`)",
        "",
        f"Machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()} "
        f"({platform.system()} {platform.machine()}). A full tray of {ROWS} rows at 1 ms scans, "
        f"default configuration; median of {RUNS} whole-process runs after a warm-up run "
        "(build caches, the plan cache and Python's bytecode cache warm). The machine is "
        "shared: figures vary by some 20 % between quiet invocations, and invocations under "
        "other load have measured up to twice these times, so compare figures within one invocation "
        "(LOAD_NOTE).",
        "",
        "| backend | scan loop | simulated s | scans | process wall s (median) | real-time factor "
        "| target | per scan: program us | plant us | loop us | total us |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    verdicts = []
    clock_us = None
    measured = 0
    for name, loop in CASES:
        if name not in backends:
            continue
        measured += 1
        times, result = whole_process(name, loop, build)
        wall = statistics.median(times)
        sim_s = result["simulated_s"]
        costs = per_scan_c_loop(build) if loop == "c" else per_scan_python_loop(name, build)
        if loop == "c":
            clock_us = costs["clock_us"]
        target = TARGETS.get(name, 0.0)
        lines.append(
            f"| {name} | {result.get('loop', loop)} | {sim_s:.3f} | {result['scans']} | {wall:.3f} "
            f"| {sim_s / wall:.1f} | {target:.0f} | {costs['backend_us']:.2f} | {costs['plant_us']:.2f} "
            f"| {costs['loop_us']:.2f} | {costs['total_us']:.2f} |"
        )
        if target and (name, loop) in (("matiec", "c"), ("engine", "python")):
            budget_us = sim_s / target / result["scans"] * 1e6
            met = "meets" if sim_s / wall >= target else "misses"
            verdicts.append(
                f"- {name} ({loop} loop) {met} its {target:.0f}x target "
                f"({sim_s / wall:.0f}x): at {target:.0f}x the whole process may spend "
                f"{budget_us:.1f} us per simulated scan, {sim_s / target * 1e3:.0f} ms in all, "
                "start-up included."
            )
    if not measured:
        lines.append("| (no backend available) | | | | | | | | | | |")
    if "matiec" in backends:
        cold, result = whole_process("matiec", "c", build, cold_plan=True)
        wall = statistics.median(cold)
        verdicts.append(
            f"- matiec (c loop) with the plan cache emptied before every run (each "
            f"process plans, with numpy, and generates the ST): median {wall:.3f} s, "
            f"{result['simulated_s'] / wall:.0f}x real time."
        )
    lines += ["", *verdicts]
    if "matiec" in backends:
        python_start, split = stage_breakdown(build)
        total = python_start + sum(split.values())
        numpy_ms = import_cost("numpy") * 1e3
        lines += [
            "",
            "Where a whole `pickarm simulate --rows 16 --backend matiec --json` process spends its "
            f"time, plan cache warm (medians of {RUNS} processes, stages timed inside one process):",
            "",
            "| stage | ms |",
            "|---|---:|",
            f"| interpreter start-up (`python -c pass`) | {python_start * 1e3:.1f} |",
            *(f"| {name} | {seconds * 1e3:.1f} |" for name, seconds in split.items()),
            f"| total | {total * 1e3:.1f} |",
            "",
            "The imports are the modules of `runner/` and the few of `codegen/` the simulate path "
            "needs (configuration, table records), mostly their dataclasses (about 1 ms each "
            "here), and the standard library (argparse, dataclasses with inspect, tomllib, "
            f"ctypes). numpy, which takes {numpy_ms:.0f} ms to import in a fresh interpreter, "
            "and the planner are not imported on a warm start: the plan comes from "
            "`runner/sim/planned.py`, and the metrics run in pure Python with the per-vertex "
            "path deviation in C (`runner/csim/pathdev.c`).",
        ]
    if "matiec" in backends:
        both = separate_vs_linked(build)
        sep, lin = (statistics.median(both[k]) * 1e3 for k in ("separate", "linked"))
        lines += [
            "",
            "The C plant and scan loop as their own library (`runner/csim`, as shipped) against the "
            "same sources linked into the program library: the C scan loop over a full tray, "
            f"in one process, {len(both['separate'])} interleaved pairs of identical runs: "
            f"median {sep:.2f} ms separate, {lin:.2f} ms linked (fastest {min(both['separate']) * 1e3:.2f} "
            f"and {min(both['linked']) * 1e3:.2f} ms). Loading the library of its own costs a warm "
            f"process {library_load_cost() * 1e3:.1f} ms (the key over the sources, the checksum, "
            "dlopen, the checks against the Python definitions). "
            + (
                "Linking into the program is not measurably faster (by more than 5 %), so runner/csim "
                "is built as a library of its own and editing it changes no program build."
                if lin > 0.95 * sep
                else f"Linking into the program is {100 * (1 - lin / sep):.0f} % faster: worth linking it in."
            ),
        ]
    lines += [
        "",
        "Per-scan costs. C scan loop (`runner/sim/c_loop.py`, `runner/csim/`): the program column is the "
        "matiec-compiled program's scans, the plant column the C gantry with its two pulse "
        "outputs and the change recorder, both timed inside C; the two include the clock reads "
        f"({clock_us if clock_us is not None else float('nan'):.2f} us a scan in all, the "
        "difference between a profiled and an unprofiled run); the loop column is the Python between chunks (the operator "
        "script and the call into C, once per operator action or Fault/SeqBusy change); the "
        "total is an unprofiled run. Python loop: the backend's and the plant's calls timed "
        "separately (the timers add about 0.1 us per call); the loop column is the scan loop "
        "itself, the operator script, the change recorder and the dictionary traffic.",
        END,
        "",
    ]
    note = f"load average {load_before:.2f} at the start of this one, {os.getloadavg()[0]:.2f} at its end"
    return "\n".join(lines).replace("LOAD_NOTE", note)


def section(args: argparse.Namespace) -> str | None:
    if args.stages is not None:
        print(json.dumps(stages(args.stages)))
        return None
    return run()


def options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--stages", type=Path, metavar="BUILD", help="time one process's stages")


def main() -> int:
    return bench_main(__doc__, START, END, section, options)


if __name__ == "__main__":
    sys.exit(main())
