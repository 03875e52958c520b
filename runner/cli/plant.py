"""``pickarm plant serve``: the simulated plant on the network.

Modbus TCP on the register map of docs/modbus-map.md
(:mod:`runner.io.modbus_map`), at ``lockstep`` pace (one scan interval per
record: a master's run equals the in-process run) or ``wall`` pace (real
time, the plant's own clock); optionally an OPC UA view of the plant's and
the PLC's status (docs/opcua.md).  It runs until SIGTERM or SIGINT and then
prints what it served as one JSON line.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
from pathlib import Path

from codegen.errors import PickarmError
from runner.cli.command import Command, require_extra
from runner.cli.configure import add_config_options, config_from_args, seconds, whole_number


def _arguments(sub: argparse.ArgumentParser) -> None:
    from codegen.config import PLANTS
    from runner.io.service import PACES
    from runner.plant.faults import FAULT_SYNTAX

    actions = sub.add_subparsers(dest="action", metavar="ACTION", parser_class=type(sub))
    actions.required = True
    serve = actions.add_parser("serve", help="serve the plant over Modbus TCP (and OPC UA)")
    add_config_options(serve, overrides=False)
    serve.add_argument(
        "--modbus",
        required=True,
        metavar="HOST:PORT",
        help="listen here (port 0: a free port, see --port-file); PORT alone listens on "
        "127.0.0.1, the loopback, which is what to use unless the plant must be reached "
        "from elsewhere",
    )
    serve.add_argument("--port-file", metavar="F", help="write HOST:PORT to F once listening")
    serve.add_argument(
        "--pace",
        choices=PACES,
        default="lockstep",
        help="lockstep: one scan interval per record (default); wall: real time",
    )
    serve.add_argument(
        "--plant", choices=PLANTS, help="kinematic or dynamic (default: simulation.plant)"
    )
    serve.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help=f"inject a fault into the plant: {FAULT_SYNTAX}; may repeat",
    )
    serve.add_argument(
        "--rows",
        type=whole_number,
        metavar="N",
        help="the operator panel (Start, Stop, Reset, RowsRequest in the status block) "
        "presses Start for N rows, for a master without a script of its own (OpenPLC); "
        "default: the panel is idle",
    )
    serve.add_argument(
        "--record",
        metavar="F",
        help="write the plant's state (pickled) to F after each master's session",
    )
    serve.add_argument(
        "--watchdog",
        type=seconds,
        metavar="S",
        help="wall pace: pulse outputs off after S s without a record "
        "(default: 0.5 s, docs/modbus-map.md)",
    )
    serve.add_argument(
        "--opcua", metavar="URL", help="also serve the status on OPC UA, opc.tcp://127.0.0.1:PORT"
    )
    serve.add_argument(
        "--opcua-port-file", metavar="F", help="write the OPC UA endpoint to F once listening"
    )
    serve.add_argument(
        "--opcua-writable",
        action="store_true",
        help="let OPC UA clients write the view's variables (they only change the view)",
    )


def _faults(config, specs: list[str]):
    if not specs:
        return ()
    from runner.plant.faults import parse_fault
    from runner.sim.run import DEFAULT_ROWS, cycle_time_estimate_s
    from runner.sim.sim_plan import sim_plan_for

    sim_plan = sim_plan_for(config)
    # the same draw as pickarm simulate's: one --fault gives the same fault
    rng = random.Random(config.simulation.seed)
    horizon = cycle_time_estimate_s(sim_plan, DEFAULT_ROWS)
    return tuple(parse_fault(spec, rng, horizon) for spec in specs)


def _run(args: argparse.Namespace) -> int:
    from runner.io import modbus_map as mm
    from runner.io.serve import ServeOptions, check_listen, parse_address, serve

    host, port = parse_address(args.modbus)
    check_listen(host, port)
    if args.opcua is not None and not args.opcua.startswith("opc.tcp://"):
        raise PickarmError(f"--opcua: {args.opcua!r} is not opc.tcp://HOST:PORT")
    if args.opcua is not None:
        require_extra("opcua", "pickarm plant serve --opcua")
    config = config_from_args(args)
    if args.rows is not None and not 1 <= args.rows <= config.geometry.rows_per_tray:
        raise PickarmError(
            f"--rows must be 1..{config.geometry.rows_per_tray} (geometry.rows_per_tray), "
            f"got {args.rows}"
        )
    faults = _faults(config, args.fault)
    watchdog = args.watchdog if args.watchdog is not None else mm.WATCHDOG_S
    options = ServeOptions(
        host,
        port,
        args.pace,
        Path(args.port_file) if args.port_file else None,
        Path(args.record) if args.record else None,
        watchdog,
        args.opcua,
        args.opcua_writable,
        Path(args.opcua_port_file) if args.opcua_port_file else None,
        args.rows,
    )

    def ready(address: str) -> None:
        print(
            f"pickarm plant: serving the {config.simulation.plant} plant on modbus://{address} "
            f"({args.pace} pace)",
            file=sys.stderr,
            flush=True,
        )

    summary = serve(config, options, faults, ready)
    sys.stdout.write(json.dumps(summary) + "\n")
    return 0


PLANT = Command(
    "plant",
    "serve the simulated plant on the network (Modbus TCP, OPC UA)",
    "The simulated gantry, tray, gripper, switches and encoders, with the pulse "
    "outputs as a remote pulse-train module, on the Modbus register map of "
    "docs/modbus-map.md; until SIGTERM or SIGINT.",
    _arguments,
    _run,
)
