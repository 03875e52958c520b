"""``pickarm simulate`` and ``pickarm run``.

``simulate`` builds what it needs (plan, generated ST, the program on the chosen
backend), runs the pick-and-drop sequence against the gantry (``--plant``:
the kinematic one, or the dynamic one with a stepper model per axis) and
prints, per move and in total, how the run compares with the plan
(:mod:`runner.sim.report`, which writes the text and the ``--json`` object;
on the dynamic plant also what the motors did).  Exit status
0 for a clean run, 1 when a fault occurred (injected, latched by the PLC, or
the run not finishing) or a move lost steps, 2 on bad input.

``run`` is what ``make run`` calls: plan, ST into ``plc/generated/``, the
default simulation with a trace, and the figures (Figures 5-13 and the planned
against the simulated path) into ``build/figures``.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from codegen.config import PLANTS
from codegen.errors import PickarmError
from runner.backends import BACKEND_NAMES
from runner.cli.command import Command
from runner.cli.configure import (
    add_config_options,
    add_motor_check_option,
    checked_config,
    config_from_args,
    say_notes,
    seconds,
    whole_number,
)
from runner.plant.faults import FAULT_SYNTAX, parse_fault

if TYPE_CHECKING:  # typing only: the plant loads with the run
    from runner.plant.faults import Fault


def _backend_option(sub: argparse.ArgumentParser) -> None:
    sub.add_argument(
        "--backend",
        choices=BACKEND_NAMES,
        default="auto",
        help="soft-PLC backend (default: auto = matiec when iec2c is found)",
    )
    sub.add_argument(
        "--engine-program",
        choices=("auto", "native", "python"),
        default=None,
        help="the embedded engine's program: native = compiled to C with gcc, python = "
        "the Python program (default: auto = native where gcc is found and the program "
        "compiles, else python; or $PICKARM_ENGINE_PROGRAM)",
    )


def _simulate_arguments(sub: argparse.ArgumentParser) -> None:
    add_config_options(sub)
    add_motor_check_option(sub)
    _backend_option(sub)
    sub.add_argument(
        "--plant",
        choices=PLANTS,
        help="the simulated plant: kinematic (a step per pulse) or dynamic (a stepper "
        "model per axis) (default: simulation.plant)",
    )
    sub.add_argument(
        "--rows",
        type=whole_number,
        metavar="N",
        help="rows to run (default: 2, one to each drop position)",
    )
    sub.add_argument("--trace", metavar="FILE", help="write every scan as CSV to FILE")
    sub.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help=f"inject a fault: {FAULT_SYNTAX}; may repeat",
    )
    sub.add_argument(
        "--reset-after",
        type=seconds,
        metavar="S",
        help="after a latched fault, press Reset S seconds later and Start again",
    )
    sub.add_argument(
        "--stop-at",
        type=seconds,
        metavar="S",
        help="press Stop at S seconds (the current step finishes, then the sequence halts)",
    )
    sub.add_argument(
        "--resume-after",
        type=seconds,
        metavar="S",
        help="with --stop-at: press Start S seconds after the halt to resume",
    )
    sub.add_argument(
        "--plc", metavar="DIR", help="PLC program directory (default: the repo's plc/)"
    )
    sub.add_argument("--build", metavar="DIR", help="build directory (default: build/sim)")
    sub.add_argument(
        "--loop",
        choices=("auto", "python", "c"),
        default="auto",
        help="scan loop: c = the C scan loop (matiec or engine backend, no --trace), "
        "python = the reference loop; auto (default) takes c where it can",
    )
    sub.add_argument("--json", action="store_true", help="print the results as one JSON object")
    _can_arguments(sub)
    _io_arguments(sub)


def _io_arguments(sub: argparse.ArgumentParser) -> None:
    group = sub.add_argument_group("network I/O (docs/modbus-map.md)")
    group.add_argument(
        "--io",
        metavar="TRANSPORT",
        help="where the plant is: plant (in process, the default) or modbus://HOST:PORT "
        "(a pickarm plant serve)",
    )
    group.add_argument(
        "--pace",
        choices=("lockstep", "wall"),
        default="lockstep",
        help="lockstep: one exchange per scan, the in-process run (default); wall: real time",
    )
    group.add_argument(
        "--poll", type=seconds, metavar="S", help="wall pace: poll period (default 0.01 s)"
    )
    group.add_argument(
        "--io-timeout",
        type=seconds,
        metavar="S",
        help="no reply within S: the link is lost (default: 1 s lockstep, 3 polls wall)",
    )
    group.add_argument(
        "--plant-record",
        metavar="F",
        help="measure on the plant server's own record (its --record F, same machine)",
    )


def _io_options(args):
    if args.io is None:
        if args.pace != "lockstep" or args.poll is not None or args.plant_record:
            raise PickarmError("--pace, --poll and --plant-record need --io modbus://HOST:PORT")
        return None
    from runner.io.transports import parse_io

    extra = {}
    if args.poll is not None:
        if not args.poll > 0:
            raise PickarmError(f"--poll must be > 0, got {args.poll}")
        extra["poll_s"] = args.poll
    if args.io_timeout is not None:
        if not args.io_timeout > 0:
            raise PickarmError(f"--io-timeout must be > 0, got {args.io_timeout}")
        extra["timeout_s"] = args.io_timeout
    if args.plant_record:
        extra["record"] = args.plant_record
    elif args.pace == "wall":
        raise PickarmError(
            "--pace wall is measured on the plant's own record: give --plant-record F "
            "(the server's --record F)"
        )
    return parse_io(args.io, args.pace, **extra)


def _can_arguments(sub: argparse.ArgumentParser) -> None:
    group = sub.add_argument_group("CAN (plc/can/pickarm.dbc; docs/can.md)")
    group.add_argument(
        "--can",
        nargs="?",
        const="",
        metavar="IFACE[:CHANNEL]",
        help="put the PLC on a CAN bus: any python-can interface (virtual, the default "
        "and [can]'s; socketcan:can0, pcan, kvaser, ...)",
    )
    group.add_argument(
        "--can-host",
        choices=("script", "bus"),
        help="who commands the PLC: script = the operator's script as a host's command "
        "frames (the default on virtual), bus = a host on the bus (a tool, an HMI; "
        "the default on any other interface); the loop then keeps to wall time",
    )
    group.add_argument(
        "--can-log",
        metavar="FILE",
        help="write every frame to FILE, by its suffix: .asc .blf .log .csv .trc .db .mf4",
    )
    group.add_argument(
        "--can-replay",
        metavar="FILE",
        help="play the command frames of a recorded trace at their times",
    )
    group.add_argument(
        "--can-fault",
        action="append",
        default=[],
        metavar="SPEC",
        help="inject a bus fault: KIND[:ARG]@T[-T2] (drop, delay:D, duplicate, dlc:N, "
        "unknown, silent, remote_stop, passive, busoff, drive_hb:AXIS); may repeat",
    )
    group.add_argument(
        "--drive",
        choices=("pto", "cia402"),
        default="pto",
        help="how the axes are driven: pto = the PLC's pulse trains (default), cia402 = "
        "CiA 402 drives on a CANopen bus in cyclic synchronous position mode "
        "([can] sync_period_s)",
    )
    group.add_argument(
        "--duration",
        type=seconds,
        metavar="S",
        help="run at most S seconds (simulated; wall-clock with a host on the bus)",
    )


def _can_wanted(args) -> bool:
    return bool(
        args.can is not None
        or args.can_log
        or args.can_replay
        or args.can_fault
        or args.can_host is not None
    )


def _can_options(args, config):
    """The run's CAN link from the options (None: no bus)."""
    if not _can_wanted(args):
        return None
    # start-up: python-can, cantools and canopen load only for a run with CAN
    from runner.can.faults import parse_bus_fault
    from runner.can.interfaces import parse_spec
    from runner.can.link import CanOptions

    c = config.can
    spec = parse_spec(args.can, c.interface, c.channel, c.bitrate)
    host = args.can_host or ("script" if spec.virtual else "bus")
    if args.can_replay:
        if args.can_host is not None:
            raise PickarmError("--can-replay is the host: it takes no --can-host")
        host = "replay"
    faults = tuple(parse_bus_fault(f) for f in args.can_fault)
    if any(f.kind == "drive_hb" for f in faults) and args.drive != "cia402":
        raise PickarmError("--can-fault drive_hb needs --drive cia402")
    return CanOptions(
        spec,
        host=host,
        replay=Path(args.can_replay) if args.can_replay else None,
        log=Path(args.can_log) if args.can_log else None,
        faults=faults,
    )


def _run_arguments(sub: argparse.ArgumentParser) -> None:
    add_config_options(sub)
    add_motor_check_option(sub)
    _backend_option(sub)
    sub.add_argument(
        "--out", metavar="DIR", default="build", help="output directory (default: build)"
    )
    sub.add_argument(
        "--st-out",
        metavar="DIR",
        default="plc/generated",
        help="where the generated tables go (default: plc/generated)",
    )


# ---------------------------------------------------------------- simulate


def _options(args, sim_plan, trace: Path | None):
    # start-up: the simulation loads after the command line is read (--help, a usage error)
    from runner.sim.run import DEFAULT_ROWS, SimOptions, cycle_time_estimate_s

    faults: tuple[Fault, ...] = ()
    if args.fault:
        rng = random.Random(sim_plan.config.simulation.seed)
        rows = args.rows if args.rows is not None else DEFAULT_ROWS
        horizon = cycle_time_estimate_s(sim_plan, rows)
        faults = tuple(parse_fault(spec, rng, horizon) for spec in args.fault)
    extra: dict[str, Any] = {}
    if args.plc:
        extra["plc_dir"] = Path(args.plc)
    if args.build:
        extra["build_dir"] = Path(args.build)
    for name in ("reset_after", "stop_at", "resume_after"):
        value = getattr(args, name)
        if value is not None and not value >= 0:
            raise PickarmError(f"--{name.replace('_', '-')} must be >= 0, got {value}")
    if args.resume_after is not None and args.stop_at is None:
        raise PickarmError("--resume-after needs --stop-at")
    if args.duration is not None:
        extra["cap_s"] = args.duration
    return SimOptions(
        rows=args.rows,
        backend=args.backend,
        engine_program=args.engine_program,
        faults=faults,
        trace=trace,
        reset_after_fault_s=args.reset_after,
        stop_s=args.stop_at,
        resume_after_s=args.resume_after,
        progress=not args.json,
        loop=args.loop,
        can=_can_options(args, sim_plan.config),
        drive=args.drive,
        io=_io_options(args),
        **extra,
    )


def _run_simulate(args: argparse.Namespace) -> int:
    # start-up: the simulation loads after the command line is read (--help, a usage error)
    from codegen.channels import check_config, check_rows
    from runner.cli.plan import warn
    from runner.sim.report import faulted, format_result, result_json
    from runner.sim.run import simulate
    from runner.sim.sim_plan import checked_sim_plan

    config = config_from_args(args)
    can = _can_wanted(args)
    # every value that crosses the bus or the drives' objects fits them
    check_config(config, can=can, cia402=args.drive == "cia402")
    if args.rows is not None and not 1 <= args.rows <= config.geometry.rows_per_tray:
        raise PickarmError(
            f"--rows must be 1..{config.geometry.rows_per_tray} "
            f"(geometry.rows_per_tray), got {args.rows}"
        )
    if args.rows is not None:
        check_rows(args.rows, can=can)
    trace = Path(args.trace) if args.trace else None
    _check_paths(args)
    # the plan the motor check lets out; its configuration (re-planned or not) runs
    config, sim_plan, changes, warnings = checked_sim_plan(config)
    warn(list(warnings))
    result = simulate(config, _options(args, sim_plan, trace), sim_plan=sim_plan)
    say_notes(changes)
    if args.json:
        sys.stdout.write(json.dumps(result_json(result), indent=2, allow_nan=False) + "\n")
    else:
        sys.stdout.write(format_result(result))
    return 1 if faulted(result) else 0


def _check_paths(args) -> None:
    """Every output of the run against every other output and every input
    (codegen.files.check_distinct_paths): refused before anything runs."""
    from codegen.files import check_distinct_paths
    from runner.sim.run import BUILD_DIR, PLC_DIR

    check_distinct_paths(
        outputs={"--trace": args.trace, "--can-log": args.can_log},
        inputs={"--config": args.config, "--can-replay": args.can_replay},
        output_dirs={"--build": args.build or BUILD_DIR / "sim"},
        input_dirs={"--plc": args.plc or PLC_DIR},
    )


# ---------------------------------------------------------------- run


def _run_run(args: argparse.Namespace) -> int:
    from codegen.channels import check_config
    from codegen.files import check_distinct_paths
    from codegen.st.write import tables_text
    from runner.cli.plan import format_plan, warn
    from runner.cli.st import write_tables_file
    from runner.sim.report import faulted, format_result
    from runner.sim.run import PLC_DIR, SimOptions, simulate
    from runner.sim.sim_plan import SimPlan

    config = config_from_args(args)
    check_config(config, can=True)  # the run below logs its CAN bus
    out = Path(args.out)
    check_distinct_paths(
        outputs={"--st-out": Path(args.st_out) / "pa_tables.st"},
        inputs={"--config": args.config},
        output_dirs={"--out": out},
        input_dirs={"the PLC program": PLC_DIR / "softplc"},
    )
    checked = checked_config(config)
    planned, config = checked.plan, checked.plan.config
    warn(list(checked.warnings))
    print("== plan")
    sys.stdout.write(format_plan(planned))
    print("== st")
    written = write_tables_file(Path(args.st_out), tables_text(planned.tables, config))
    print(f"wrote {written}")
    print("== simulate")
    trace = out / "trace.csv"
    can_trace = out / "can.asc"
    # start-up: python-can, cantools and canopen load only for a run with CAN
    from runner.can.interfaces import parse_spec
    from runner.can.link import CanOptions

    can = CanOptions(
        parse_spec("virtual", "virtual", config.can.channel, config.can.bitrate), log=can_trace
    )
    result = simulate(
        config,
        SimOptions(
            backend=args.backend,
            engine_program=args.engine_program,
            trace=trace,
            progress=True,
            # resolved: the engine's compiled module and native program are keyed by
            # their sources' paths, and `pickarm prepare` built the shipped ones at
            # the resolved build/sim
            build_dir=(out / "sim").resolve(),
            can=can,
        ),
        sim_plan=SimPlan.from_plan(planned),
    )
    sys.stdout.write(format_result(result))
    print("== figures")
    figures = _figures(planned, trace, out / "figures")
    for path in figures:
        print(f"wrote {path}")
    print("== where everything went")
    print(f"generated ST: {written}")
    print(f"simulation trace: {trace}")
    print(f"CAN trace: {can_trace} (pickarm can decode {can_trace})")
    print(f"figures: {out / 'figures'} ({len(figures)} files)")
    say_notes(checked.changes)
    return 1 if faulted(result) else 0


def _figures(planned, trace: Path, out_dir: Path) -> list[Path]:
    """Figures 5-13 and, from the trace, Figures 15-16; for a blended plan,
    which has no arc, its path figure with the trace."""
    from codegen.paper import figures  # imports matplotlib: only when figures are drawn

    if planned.blended:
        return [figures.plot_blended_path(planned, figures.read_trace_csv(trace), out_dir)]
    paths = list(figures.write_figures(planned, out_dir))
    paths.append(figures.plot_planned_vs_simulated(planned, figures.read_trace_csv(trace), out_dir))
    return paths


SIMULATE = Command(
    "simulate",
    "run the PLC program against the simulated gantry and measure it",
    "Plan, generate the ST tables, load the soft-PLC program and run the "
    "pick-and-drop sequence against the simulated gantry (kinematic, or dynamic: "
    "a stepper model per axis); print per move and in total how the run compares "
    "with the plan, and on the dynamic plant what the motors did.",
    _simulate_arguments,
    _run_simulate,
)

RUN = Command(
    "run",
    "plan, generate ST, simulate and draw the figures (make run)",
    "The whole job on one configuration: print the plan summary, write the ST "
    "tables, run the default simulation with a trace and draw the figures; "
    "print where everything went.",
    _run_arguments,
    _run_run,
)
