"""``pickarm prepare``: parse the PLC program for the embedded engine, build
the C plant and scan loop, plan and motor-check the shipped configuration,
and compile the program with its tables for the engine (its native program
built with gcc), now.

blark needs seconds to parse ``plc/`` (``docs/benchmarks.md``); a run of the
embedded engine pays that once per program text and reuses the parse cache
afterwards.  ``make venv`` runs this command after installing, where a user
already expects to wait, so the first ``pickarm simulate`` starts at once; it
builds runner/csim's library as well (gcc, a second or more), which every
simulation loads, and keeps the motor check's verdict on the shipped
configuration (codegen/motor's C twin and its replays, seconds cold), which
the first ``pickarm simulate`` and ``pickarm run`` then read.
On a warm cache it only checks the entries and says so.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from codegen.errors import PickarmError
from runner import PLC_DIR
from runner.cli.command import Command
from runner.cli.configure import whole_number
from runner.notice import shown_path


def hand_written_sources(plc_dir: Path) -> list[Path]:
    """The ST files of ``plc_dir`` the engine gives blark: ``*.st`` and
    ``softplc/*.st`` (the generated tables are read without blark)."""
    plc_dir = Path(plc_dir)
    if not plc_dir.is_dir():
        raise PickarmError(f"no such directory: {plc_dir}")
    paths = sorted(plc_dir.glob("*.st")) + sorted((plc_dir / "softplc").glob("*.st"))
    if not paths:
        raise PickarmError(f"no .st files in {plc_dir}")
    return paths


def _arguments(sub: argparse.ArgumentParser) -> None:
    sub.add_argument(
        "--plc", metavar="DIR", help="PLC program directory (default: the repo's plc/)"
    )
    sub.add_argument(
        "--jobs",
        type=whole_number,
        metavar="N",
        help="processes that parse (default: one per core)",
    )


def _run(args: argparse.Namespace) -> int:
    # start-up: the embedded engine (and blark) only where it runs
    from runner.backends.engine import parse
    from runner.backends.engine.backend import read_sources

    if args.jobs is not None and args.jobs < 1:
        raise PickarmError(f"--jobs must be >= 1, got {args.jobs}")
    _, hand_written = read_sources(hand_written_sources(Path(args.plc) if args.plc else PLC_DIR))
    results = parse.parse_files(hand_written, jobs=args.jobs)
    hits = sum(hit for _, hit in results)
    sys.stdout.write(
        f"parse cache: {len(results)} files, {hits} already parsed, "
        f"{len(results) - hits} parsed now ({shown_path(parse.cache_dir())})\n"
    )
    sys.stdout.write(_c_library_line())
    line, planned = _default_plan_line()
    sys.stdout.write(line)
    if planned is not None:
        sys.stdout.write(_native_program_line(planned, Path(args.plc) if args.plc else PLC_DIR))
    return 0


def _default_plan_line():
    """Plan the shipped configuration and run its motor check now (numpy, the
    stepper model's C twin built with gcc and its replays: seconds, once), as
    the first simulation would; one line saying where the verdict is kept,
    and the plan (None when it could not be made)."""
    # start-up: the configuration and the plan cache only for this command
    from codegen.config import load_config
    from runner.sim import sim_plan

    try:
        planned = sim_plan.checked_sim_plan(load_config(None))
    except PickarmError as exc:
        return f"plan: not made ({exc}); the first run plans\n", None
    line = f"plan: the shipped configuration checked ({shown_path(sim_plan.cache_dir())})\n"
    return line, planned


def _native_program_line(planned, plc_dir: Path) -> str:
    """Compile the program with the shipped configuration's tables for the
    embedded engine now, as the first ``pickarm simulate --backend engine``
    would (its tables where that run writes them, the Python module into the
    engine's cache, the C program built with gcc into the engine-c cache);
    one line saying which program the engine will run, and why not native."""
    # start-up: the engine and the simulation's paths only for this command
    from runner.backends.engine import EngineBackend
    from runner.sim.run import BUILD_DIR, prepare_program

    try:
        engine = EngineBackend()
        config, sim_plan = planned[:2]
        engine.load(
            prepare_program(sim_plan, plc_dir, BUILD_DIR / "sim"), float(config.plc.scan_time_s)
        )
    except PickarmError as exc:
        return f"engine program: not compiled ({exc}); the first run compiles it\n"
    if engine.program_kind == "native":
        from runner.backends.engine import native_lib

        return f"engine program: native, built ({shown_path(native_lib.cache_dir())})\n"
    return f"engine program: python ({engine.native_reason})\n"


def _c_library_line() -> str:
    """Build the C plant and scan loop (runner/csim) into its cache now, as the
    first run would (gcc, seconds); one line saying where it is, or why not."""
    # start-up: ctypes and the C bindings only for this command, not for `pickarm --help`
    from runner import csim

    try:
        library = csim.build_library()
    except PickarmError as exc:
        return f"C library: not built ({exc}); runs that need it build it\n"
    return f"C library: ready ({shown_path(library.parent.parent)})\n"


PREPARE = Command(
    "prepare",
    "parse the PLC program for the engine, build the C plant, plan the shipped configuration, "
    "compile the engine's program (make venv runs it)",
    "Parse the hand-written ST of the PLC program with blark and store the "
    "result in the parse cache, so that the first run of the embedded engine "
    "does not wait for it, build the C plant and scan loop (runner/csim), and "
    "plan and motor-check the shipped configuration into the plan cache, and "
    "compile the program with its tables for the embedded engine (its native "
    "program built with gcc); "
    "warm caches are only checked.",
    _arguments,
    _run,
)
