"""The soft-PLC simulation: plan -> ST -> program -> scan loop against the plant.

:func:`simulate` writes the plan's tables, loads the program on a backend,
runs the operator script through the scan loop (:mod:`runner.sim.loop`, or its
C twin where it can run) against the plant ``simulation.plant`` names
(:mod:`runner.plant.plants`) and measures the run against the plan
(:mod:`runner.sim.metrics`, and on the dynamic plant its motors,
:mod:`runner.sim.motor_run`).
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from codegen.errors import PickarmError
from codegen.files import MAX_SOURCE_BYTES, read_input_text, write_atomic
from runner import PLC_DIR, ROOT
from runner.backends import select_backend
from runner.backends.base import PlcBackend, program_sources
from runner.backends.iomap import read_iomap
from runner.plant.base import Plant
from runner.plant.faults import Fault
from runner.plant.plants import make_plant
from runner.plant.records import GantryParams, GantryState
from runner.signals import RAMP_OUTPUTS, RECORDER_KEYS, check_required, names
from runner.sim import c_loop, path_kernel
from runner.sim.loop import START_AT_S, BusOperator, Operator, Recorder, RunRecord, run_loop
from runner.sim.metrics import (
    BLENDED_MOVE_NAMES,
    BlendedReference,
    MoveMetrics,
    Reference,
    Totals,
    axis_pulses,
    blended_totals,
    move_metrics,
    move_targets,
    totals,
)
from runner.sim.path_deviation import Corridor, planned_path
from runner.sim.sim_plan import SimPlan, sim_plan_for

if TYPE_CHECKING:  # the CSV writer and the CAN link load only for a run with a trace, a bus
    from runner.can.link import CanOptions
    from runner.io.transports import IoSpec
    from runner.sim.motor_run import MotorRun
    from runner.sim.trace import TraceWriter

BUILD_DIR = ROOT / "build"

#: Rows of the default run: one to each drop position.
DEFAULT_ROWS = 2

#: ``--drive``: how each axis is driven.  ``pto``: the PLC's pulse outputs
#: drive the plant's steppers; ``cia402``: a CiA 402 drive on the drives'
#: CANopen bus plays them as positions (module, class of the plant wrapper).
DRIVES = {"pto": None, "cia402": ("runner.can.cia402.plant", "Cia402Plant")}


#: ``--loop``: ``python`` the reference loop (:func:`runner.sim.loop.run_loop`),
#: ``c`` the C scan loop (:mod:`runner.sim.c_loop`), ``auto`` the C scan loop
#: where it can run, else the Python loop.
LOOPS = ("auto", "python", "c")


def check_loop(loop: str, backend: PlcBackend, traced: bool) -> None:
    """Refuse a scan loop that cannot run, before anything is built."""
    if loop not in LOOPS:
        raise PickarmError(f"unknown scan loop {loop!r} (choose from {', '.join(LOOPS)})")
    if loop == "c":
        reason = c_loop.backend_unavailable(backend)
        if reason is not None:
            raise PickarmError(f"scan loop c: {reason}")
        if traced:
            raise PickarmError(
                "scan loop c: a trace is written by the Python loop "
                "(drop --trace or use --loop python)"
            )


def scan_loop(
    loop: str,
    backend: PlcBackend,
    plant: Plant,
    operator: Operator,
    scan_time_s: float,
    cap_s: float,
    trace: TraceWriter | None = None,
    progress=None,
    link=None,
) -> RunRecord:
    """Run the scans with the loop asked for (:data:`LOOPS`); both loops give
    the same record.  A trace is written by the Python loop only.  ``link``:
    the PLC's CAN link (:class:`runner.can.link.CanLink`), run by either loop.
    Where the Python loop runs the dynamic plant under ``auto``, it drives the
    plant's C twin (the Python model runs at about real time); ``python`` runs
    the references of both."""
    check_loop(loop, backend, trace is not None)
    record = None
    if loop != "python" and trace is None:
        record = c_loop.try_run(
            backend, plant, operator, scan_time_s, cap_s, progress, required=loop == "c", link=link
        )
    if record is None:
        twin = c_loop.dynamic_twin(plant) if loop == "auto" else None
        try:
            record = run_loop(
                backend, twin or plant, operator, scan_time_s, cap_s, trace, progress, link
            )
        finally:
            if twin is not None:
                twin.close()
    return record


# ---------------------------------------------------------------- building


def on_plant_clock(recorder: Recorder, plc: list[float], plant: list[float]) -> Recorder:
    """``recorder`` (the scan loop's, on the PLC's clock) with each change at
    the plant's time of the first record that carried it (``plc`` and
    ``plant``: the two clocks' times of every record sent).

    The moves are measured on the plant's pulse trains, so their windows must
    be on the plant's clock too, or a stall of the PLC moves a window's edge
    over the next move's first pulses (a move measured 100 ms long and its
    successor's start counted in it).  The plant acts on a change when a
    record brings it, so that is where the change is."""
    from bisect import bisect_left

    def at(t: float) -> float:
        i = bisect_left(plc, t - 1e-9)  # the first record sent at or after t
        return plant[i] if i < len(plc) else plant[-1] + (t - plc[-1])

    return Recorder([(at(t), state) for t, state in recorder.changes])


def write_tables(sim_plan: SimPlan, out_dir: Path) -> list[Path]:
    """The generated tables of ``sim_plan`` into ``out_dir`` (atomically); a file
    that already holds its text is not rewritten, so a warm start touches nothing."""

    paths = []
    for name, text in sorted(sim_plan.generated.items()):
        path = Path(out_dir) / name
        try:
            unchanged = path.read_text(encoding="utf-8") == text
        except (OSError, UnicodeDecodeError):
            unchanged = False
        paths.append(path if unchanged else write_atomic(path, text))
    return paths


def metrics_reference(sim_plan: SimPlan) -> Reference:
    """The metrics' reference: the tables the PLC plays and the planned
    circles, the machine's home and the geometry's targets; for a blended
    plan the planned paths of its trips, its corridor and its cycle."""
    config = sim_plan.config
    params = GantryParams.from_config(config)
    spm = params.steps_per_m
    targets = move_targets(
        params.home_steps(),
        round(config.geometry.drop1_x_m * spm),
        round(config.geometry.drop2_x_m * spm),
        sim_plan.blended,
    )
    ref = Reference.from_tables(
        sim_plan.tables,
        sim_plan.circle1,
        sim_plan.circle2,
        spm,
        params.home_steps(),
        float(config.plc.scan_time_s),
        sim_plan.start_events,
        dict(sim_plan.motor_starts),
        targets,
    )
    if not sim_plan.blended:
        return ref
    g, t = config.geometry, sim_plan.tables
    hx, hy = params.home_steps()
    pick = (hx, 0)
    paths = {}
    for out, back, table in ((2, 3, t.arc1), (4, 5, t.arc2)):
        paths[out] = paths[back] = planned_path(table, pick, spm)
    # the apex as the planner rounds it (codegen.plan.blended: half away from zero)
    apex = math.floor((g.tray_mouth_height_m + g.arc_rise_m) * spm + 0.5)
    assert sim_plan.cycle_s is not None  # a blended plan's
    c1, c2 = sim_plan.cycle_s
    blended = BlendedReference(
        paths, Corridor(hy, apex, hx), (c1, c2), float(config.plc.release_time_s)
    )
    # the first descent from home and the last lift home: Y starts the rows do not have
    return dataclasses.replace(
        ref,
        names=dict(BLENDED_MOVE_NAMES),
        blended=blended,
        plan_extra_starts={"x": 0, "y": 2},
        plan_extra_events=2,
    )


def cycle_time_estimate_s(sim_plan: SimPlan, rows: int) -> float:
    """Planned time of ``rows`` rows: moves, dwells and tray advances (for a
    blended run, which overlaps the tray advance with the out move, as if it
    did not: an upper bound, which is what the run's time cap needs)."""
    c, t = sim_plan.config, sim_plan.tables
    per_arc = {1: t.arc1.total_s, 0: t.arc2.total_s}
    if sim_plan.blended:
        total = t.descent.total_s + t.lift.total_s
        for row in range(1, rows + 1):
            total += (
                2 * per_arc[row % 2]
                + c.plc.grip_time_s
                + c.plc.release_time_s
                + c.simulation.tray_advance_time_s
            )
        return total
    total = 0.0
    for row in range(1, rows + 1):
        total += (
            t.descent.total_s
            + t.lift.total_s
            + 2 * per_arc[row % 2]
            + c.plc.grip_time_s
            + c.plc.release_time_s
            + c.simulation.tray_advance_time_s
        )
    return total


# ---------------------------------------------------------------- the whole run


@dataclass
class SimOptions:
    rows: int | None = None  # None: one row to each drop position
    backend: str = "auto"
    faults: tuple[Fault, ...] = ()
    trace: Path | None = None
    reset_after_fault_s: float | None = None
    stop_s: float | None = None  # press Stop at this time
    resume_after_s: float | None = None  # ... and Start again this long after the halt
    cap_s: float | None = None
    progress: bool = False
    plc_dir: Path = PLC_DIR
    build_dir: Path = BUILD_DIR / "sim"
    loop: str = "auto"  # one of LOOPS
    can: CanOptions | None = None  # the PLC on a CAN bus
    drive: str = "pto"  # one of DRIVES
    io: IoSpec | None = None  # runner.io.transports.IoSpec: the plant across a network
    #: the engine's program (runner.backends.engine.backend.PROGRAMS); None: its default
    engine_program: str | None = None


@dataclass
class SimResult:
    backend: str
    rows: int
    scan_time_s: float
    record: RunRecord
    moves: list[MoveMetrics]
    totals: Totals
    plc_faults: list[tuple[float, int]]
    injected: dict[str, float]
    gantry: GantryState  # the plant at the end of the run
    trace: Path | None = None
    can: dict | None = None  # what the CAN link did (runner.can.link.CanLink.summary)
    motor: MotorRun | None = None  # the dynamic plant's motors, per move (motor_run)
    io: dict | None = None  # the network transport's exchanges (runner.io.remote)
    #: which program of the engine ran the scans: "native" (C) or "python"; None for matiec
    program: str | None = None

    @property
    def faulted(self) -> bool:
        """A fault occurred, the run did not finish, or a move lost steps."""
        return (
            bool(self.plc_faults)
            or self.record.stop_reason not in ("done", "stopped", "replayed")
            or (self.motor is not None and self.motor.lost_steps)
        )

    @property
    def real_time_factor(self) -> float:
        return self.record.sim_time_s / self.record.wall_s if self.record.wall_s > 0 else math.inf


def check_drive(drive: str) -> None:
    if drive not in DRIVES:
        raise PickarmError(f"unknown drive {drive!r} (choose from {', '.join(DRIVES)})")


def drive_plant(plant: Plant, config, options: SimOptions, dt: float, link=None) -> Plant:
    """``plant`` with its axes behind the drives ``options.drive`` names
    (:data:`DRIVES`): itself for pulse trains, else wrapped.  A wrapped dynamic
    plant runs in the Python loop, so under ``--loop auto`` the wrapper gets
    its C twin."""

    check_drive(options.drive)
    wrapper = DRIVES[options.drive]
    if wrapper is None:
        return plant
    if options.loop == "auto":
        plant = c_loop.dynamic_twin(plant) or plant
    cls = getattr(importlib.import_module(wrapper[0]), wrapper[1])
    return cls(
        plant,
        GantryParams.from_config(config),
        config,
        dt,
        injector=link.injector if link is not None else None,
        log=link.log if link is not None else None,
    )


def prepare_program(sim_plan: SimPlan, plc_dir: Path, build_dir: Path) -> list[Path]:
    """Write the tables of ``sim_plan`` into ``build_dir/generated`` and list the
    sources every backend gets."""
    generated = Path(build_dir) / "generated"
    write_tables(sim_plan, generated)
    return program_sources(Path(plc_dir), generated)


#: The most scans one run may take: 10 million, 2.8 h simulated at 1 ms scans
#: (a full tray is 115,000); about a minute in the C scan loop and a few
#: minutes in the embedded engine.
MAX_SCANS = 10_000_000


def run_horizon_s(estimate_s: float, options: SimOptions) -> float:
    """How long a run may last, simulated: the planned time of its rows with
    room for a late finish, plus what a scripted reset or resume adds.  The
    run ends at this cap if nothing ended it before."""
    cap = options.cap_s if options.cap_s is not None else 1.5 * estimate_s + 2.0
    if options.reset_after_fault_s is not None:
        cap += estimate_s + options.reset_after_fault_s
    if options.resume_after_s is not None:
        cap += options.resume_after_s
    return cap


def check_scripted_times(options: SimOptions, cap_s: float, scan_time_s: float) -> None:
    """Refuse, before anything is built, a script the run cannot carry out:
    times that are not finite and non-negative, a Stop or a fault after the
    run's last possible moment, and a run of more than :data:`MAX_SCANS` scans."""
    times = [
        ("--stop-at", options.stop_s),
        ("--reset-after", options.reset_after_fault_s),
        ("--resume-after", options.resume_after_s),
    ]
    times += [(f"fault {f.name} at", f.at_s) for f in options.faults]
    times += [
        (f"fault {f.name} release at", release)
        for f in options.faults
        if (release := getattr(f, "release_s", None)) is not None
    ]
    for what, value in times:
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise PickarmError(f"{what} {value} s: times must be finite and >= 0")
    # Stop acts only on a running sequence (plc/README.md): pressed before the
    # Start it would do nothing, and the run would end as if never stopped
    if options.stop_s is not None and options.stop_s < START_AT_S:
        raise PickarmError(
            f"--stop-at {options.stop_s:g} s is before the Start at {START_AT_S:g} s; "
            "Stop acts only on a running sequence"
        )
    for what, value in times[:1] + [(w, v) for w, v in times[3:] if "release" not in w]:
        if value is not None and value > cap_s:
            raise PickarmError(
                f"{what} {value:g} s is after the end of the run (at most {cap_s:.3f} s simulated)"
            )
    scans = math.ceil(cap_s / scan_time_s)
    if scans > MAX_SCANS:
        raise PickarmError(
            f"the run may take {scans} scans ({cap_s:.1f} s at plc.scan_time_s = "
            f"{scan_time_s:g} s), above the bound of {MAX_SCANS}; run fewer --rows "
            "or raise plc.scan_time_s"
        )


def simulate(
    config,
    options: SimOptions,
    *,
    sim_plan: SimPlan | None = None,
    backend: PlcBackend | None = None,
) -> SimResult:
    """Run and measure the pick-and-drop sequence for ``config``.

    ``sim_plan`` is the plan of ``config`` as a simulation takes it (from the
    cache, :func:`runner.sim.sim_plan.sim_plan_for`, when not given); with
    ``planning.method = "auto"`` the plan of the method it chose.  A
    ``backend`` may be given, else ``options.backend`` selects one."""
    if sim_plan is None:
        sim_plan = sim_plan_for(config)
    if config.planning.method == "auto":
        # auto names no tables of its own: the run is the chosen method's
        from codegen.config import config_with

        config = config_with(config, method=sim_plan.config.planning.method)
    if sim_plan.config != config:
        raise ValueError("simulate: config is not the configuration of the plan given")
    rows = options.rows if options.rows is not None else DEFAULT_ROWS
    if not 1 <= rows <= config.geometry.rows_per_tray:
        raise PickarmError(
            f"--rows must be 1..{config.geometry.rows_per_tray} "
            f"(geometry.rows_per_tray), got {rows}"
        )
    dt = float(config.plc.scan_time_s)
    estimate = cycle_time_estimate_s(sim_plan, rows)
    cap = run_horizon_s(estimate, options)
    check_scripted_times(options, cap, dt)
    plc_dir = Path(options.plc_dir)
    iomap = read_iomap(plc_dir / "softplc" / "softplc.st")
    check_required(iomap)
    check_drive(options.drive)
    check_io(options, iomap)
    if options.drive == "cia402":
        from runner.can.cia402.plant import check_sync_period

        check_sync_period(float(config.can.sync_period_s), sim_plan.tables, dt)
    power_up = make_plant(config, options.faults)  # a motor that cannot be modelled fails here
    if backend is None:
        backend = select_backend(options.backend)
    if options.engine_program is not None and hasattr(backend, "choose_program"):
        backend.choose_program(options.engine_program)
    link = None
    if options.can is not None:  # opened first: a bad interface or trace fails before the build
        # start-up: python-can, cantools and canopen load only for a run with CAN
        from runner.can.link import CanLink

        encoders = (
            config.load.x.encoder_counts_per_rev > 0 or config.load.y.encoder_counts_per_rev > 0
        )
        link = CanLink(options.can, iomap, dt, diagnostics=options.drive == "cia402" or encoders)
        if link.replay_last_scan is not None and options.cap_s is None:
            cap = (link.replay_last_scan + 1) * dt  # the recording's last scan
            if link.replay_last_scan + 1 > MAX_SCANS:
                link.close(discard=True)
                raise PickarmError(
                    f"--can-replay {options.can.replay}: its last frame is "
                    f"{link.replay_last_scan * dt:.6g} s after its first, "
                    f"{link.replay_last_scan + 1} scans of {dt:g} s, above the bound of "
                    f"{MAX_SCANS}; give --duration to replay a part of it"
                )
    trace = None
    bar = None
    plant = None
    try:
        if options.trace is not None:
            # start-up: the CSV trace only for a run with a trace
            from runner.sim.trace import TraceWriter

            trace = TraceWriter(
                options.trace, [s.name for s in iomap.inputs], [s.name for s in iomap.outputs]
            )
        check_loop(options.loop, backend, trace is not None)
        backend.load(prepare_program(sim_plan, plc_dir, options.build_dir), dt)
        plant = io_plant(options, config) or drive_plant(power_up, config, options, dt, link)
        operator: Operator
        if link is not None and options.can is not None and options.can.host != "script":
            operator = BusOperator(rows, start_s=None)
        else:
            operator = Operator(
                rows,
                reset_after_s=options.reset_after_fault_s,
                stop_s=options.stop_s,
                resume_after_s=options.resume_after_s,
            )
        bar = _progress_bar(estimate, dt, options.progress)
        record = scan_loop(options.loop, backend, plant, operator, dt, cap, trace, bar, link)
        clock = plant.plant_clock() if hasattr(plant, "plant_clock") else None
        if clock is not None:  # a network plant at wall pace keeps a clock of its own
            record.recorder = on_plant_clock(record.recorder, *clock)
    except BaseException:
        if trace is not None:
            trace.discard()
        if link is not None:
            link.close(discard=True)
        raise
    finally:
        if bar is not None:
            bar.close()
        if plant is not None:
            plant.close()
    trace_path = trace.close() if trace is not None else None
    if (
        link is not None
        and link.replay_last_scan is not None
        and record.stop_reason == "time cap"
        and record.scans > link.replay_last_scan
    ):
        record.stop_reason = "replayed"  # the recording's end, where a replay ends
    drives = plant.summary()
    can = link.summary() if link is not None else ({} if drives is not None else None)
    if drives is not None:
        assert can is not None  # {} or the link's summary
        can["drives"] = drives
    if link is not None:
        assert can is not None  # the link's summary
        can["trace"] = link.close()
    result = measure(
        backend.name,
        rows,
        dt,
        record,
        metrics_reference(sim_plan),
        trace_path,
        path_kernel.path_kernel(),
        path_kernel.blended_kernel(),
        config=config,
    )
    result.can = can
    result.program = getattr(backend, "program_kind", None) or None
    if hasattr(plant, "io_summary"):
        result.io = plant.io_summary()
    return result


def check_io(options: SimOptions, iomap=None) -> None:
    """Refuse what a plant across the network cannot take, before anything is built:
    also a program without the sections' ramp outputs its records carry
    (:data:`runner.signals.RAMP_OUTPUTS`)."""
    spec = options.io
    if spec is None or spec.scheme == "plant":
        return
    for name in names(RAMP_OUTPUTS) if iomap is not None else ():
        if name not in iomap or iomap[name].is_input:
            raise PickarmError(
                f"{iomap.source}: --io needs output {name} in PROGRAM SoftPlc (the section's ramp)"
            )
    if options.faults:
        raise PickarmError(
            "--fault with --io: the faults are the plant's, give them to pickarm plant serve"
        )
    if options.can is not None or options.drive != "pto":
        raise PickarmError("--io: the plant across the network takes pulse trains, without CAN")
    if options.loop == "c":
        raise PickarmError("scan loop c: a plant across the network runs in the Python loop")


def io_plant(options: SimOptions, config) -> Plant | None:
    """The plant across the network ``options.io`` names, None for the in-process plant."""
    if options.io is None:
        return None
    from runner.io.transports import transport_plant

    return transport_plant(options.io, config)


def measure(
    backend_name: str,
    rows: int,
    dt: float,
    record: RunRecord,
    ref: Reference,
    trace_path: Path | None = None,
    path_kernel=None,
    blended_kernel=None,
    *,
    config=None,
) -> SimResult:
    """Metrics of a finished run from its record and the plant's state in it
    (``path_kernel``, ``blended_kernel``: see :func:`runner.sim.metrics.move_metrics`;
    the C kernels of :func:`runner.sim.path_kernel.path_kernel` and
    :func:`runner.sim.path_kernel.blended_kernel` give the references' doubles in a few
    milliseconds for a full tray, where the references take tens or hundreds).
    A run of the dynamic plant also gets its motors measured, with the motor
    models of ``config``."""
    plant = record.plant
    assert plant is not None  # a finished run's record holds the plant's state
    assert plant.x.log is not None and plant.y.log is not None  # every plant logs its pulses
    windows = record.recorder.windows(record.sim_time_s)
    pulses = axis_pulses(plant.x.log, plant.y.log, ref)
    moves = move_metrics(
        windows,
        plant.x.log,
        plant.y.log,
        ref,
        record.sim_time_s,
        path_kernel,
        blended_kernel,
        pulses=pulses,
    )
    result_totals = totals(moves, ref)
    if ref.blended is not None:
        result_totals.blended = blended_totals(
            moves, record.recorder.changes, pulses[1], ref, record.sim_time_s, names(RECORDER_KEYS)
        )
    motor = None
    if plant.motor is not None:
        # start-up: the stepper model only for the dynamic plant and the motor checks
        from runner.plant.dynamic import motor_params
        from runner.sim import motor_run

        if config is None:
            raise ValueError(
                "measure: a run of the dynamic plant needs its config for the motor models"
            )
        params = motor_params(config)
        motor = motor_run.measure(
            windows, plant, ref, motor_run.margin_functions(config, ref, params), record.sim_time_s
        )
    return SimResult(
        backend_name,
        rows,
        dt,
        record,
        moves,
        result_totals,
        record.recorder.faults(),
        dict(plant.log.fault_times),
        plant,
        trace_path,
        motor=motor,
    )


def _progress_bar(estimate_s: float, dt: float, wanted: bool):
    """A tqdm bar over simulated seconds, on stderr, only for long runs on a TTY."""
    if not wanted or not sys.stderr.isatty():
        return None
    # the slower backend runs ~20x real time: a bar is worth it beyond ~3 s of wall time
    if estimate_s < 60.0:
        return None
    # start-up: tqdm only when a bar is drawn
    from tqdm import tqdm

    return tqdm(total=math.ceil(estimate_s), unit="sim s", file=sys.stderr, leave=False)


# ---------------------------------------------------------------- fault names

_ERROR_CONSTANT = re.compile(r"\b(ERR_[A-Z0-9_]+)\s*:\s*WORD\s*:=\s*16#([0-9A-Fa-f]+)\s*;")
_AXIS_CONSTANT = re.compile(r"\bAXIS_([A-Z])\s*:\s*WORD\s*:=\s*16#([0-9A-Fa-f]+)\s*;")


def error_names(plc_dir: Path = PLC_DIR) -> dict[int, str]:
    """ErrorID values by constant name, read from the ``ERR_*`` WORD constants of
    the PLC program (plc/README.md lists them); a code two blocks share gets
    both names."""
    names: dict[int, list[str]] = {}
    axes: dict[int, str] = {}

    for path in sorted(Path(plc_dir).glob("*.st")):
        text = read_input_text(path, MAX_SOURCE_BYTES)
        for name, code in _ERROR_CONSTANT.findall(text):
            bucket = names.setdefault(int(code, 16), [])
            if name not in bucket:
                bucket.append(name)
        for axis, code in _AXIS_CONSTANT.findall(text):
            axes[int(code, 16)] = axis
    # an axis block's code ORed with the axis marker (e.g. 16#0104: X, ERR_TIMEOUT)
    for marker, axis in axes.items():
        for code, n in list(names.items()):
            if code < 0x100 and (marker | code) not in names:
                names[marker | code] = [f"{axis} {'/'.join(n)}"]
    return {code: "/".join(n) for code, n in names.items()}


def fault_label(code: int, names: dict[int, str]) -> str:
    """``16#1002 ERR_XLIMIT``, or just the code when the program does not name it."""
    name = names.get(code)
    return f"16#{code:04X} {name}" if name else f"16#{code:04X}"
