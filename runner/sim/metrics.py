"""What happened against what was planned: the numbers ``pickarm simulate`` prints.

Everything is computed after the run from three compact records: the windows
in which the PLC's ``MoveId`` output named a move, the pulse-train logs of the
two pulse outputs (bursts of equally spaced pulses with exact sub-scan times,
:class:`runner.plant.records.PulseTrainLog`) and the plan.

* Move duration: from the moment the first pulse output of the move started to
  the move's last pulse, against the table's planned total.
* Drift at section boundaries: the time of a section's last pulse against the
  planned boundary (move start + planned durations so far).
* Gap at a section change: the time between the last pulse of a section and the
  first of the next, times the next section's start frequency (1.0 = seamless).
* Start-stops: how often an axis left standstill, against the runs of non-zero
  sections the table predicts.
* Endpoint error: the carriage's step count at the end of a move against the
  nominal position the tables lead to, accumulated over the run.
* Path deviation: distance of the simulated staircase path (every pulse of
  either axis is a vertex) from the planned circle of the arc, and the Y
  deviation at the paper's Table 8 check points along trajectory 1; for a
  blended move, from its planned path (below).
* Blended moves also: the corridor clearance (below), the motor starts of
  each one-way trip, and for the run the tray's clearance (how far above the
  tray mouth the arm stayed while the tray moved), the waits at the drop for
  a late tray and the cycle of a row against the plan's.

The pulses are counted through their bursts (:mod:`runner.sim.pulse_accounting`),
the paths measured by :mod:`runner.sim.path_deviation`; this module holds the
records (what is compared with, what a move and the run give) and puts them
together, and turns them into JSON.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, fields
from typing import Any, cast

from codegen.table import MoveTable
from runner.plant.records import PulseTrainLog
from runner.sim.path_deviation import (
    BlendedKernel,
    Corridor,
    PathKernel,
    PlannedPath,
    blended_deviation,
    path_deviation,
    table8_deviation,
)
from runner.sim.pulse_accounting import AxisPlan, AxisPulses, section_timing

#: The PLC's MoveId values (docs/architecture.md, Soft-PLC I/O map).
MOVE_NAMES = {1: "lift", 2: "arc1", 3: "arc1_return", 4: "arc2", 5: "arc2_return", 6: "descent"}
#: ... and what they play with ``planning.method = "blended"`` (the plan's names).
BLENDED_MOVE_NAMES = {
    1: "lift",
    2: "blend1",
    3: "blend1_return",
    4: "blend2",
    5: "blend2_return",
    6: "descent",
}
#: The MoveIds of a blended run's one-way trips: out and back to each drop position.
BLENDED_TRIPS = (2, 3, 4, 5)
#: The PLC's recovery to home after a fault (plc/README.md): no table to compare with.
RECOVER_MOVE = 7

#: Seconds per hour, for rows per hour.
HOUR_S = 3600.0


@dataclass(frozen=True)
class BlendedReference:
    """What a blended run is also compared with: each trip's planned path, the
    corridor, and the planned cycle of a row to drop 1 and 2 (section 5.3's
    comparison, motor start times charged); the dwells for the waits at the drop."""

    paths: dict[int, PlannedPath]  # MoveId -> planned path (2-5)
    corridor: Corridor
    cycle_s: tuple[float, float]
    release_s: float


@dataclass(frozen=True)
class Reference:
    """What the metrics compare against: the tables the PLC plays, by MoveId,
    and the planned circle of each arc (world frame); for a blended run the
    planned paths instead (``blended``)."""

    moves: dict[int, MoveTable]
    circles: dict[int, Any]  # MoveId -> circle: .center (x, y) and .radius, metres
    steps_per_m: float
    home_steps: tuple[int, int]
    scan_time_s: float
    #: the plan's section 5.3 count per cycle (one row): start events, and starts per motor
    plan_start_events: int | None = None
    plan_motor_starts: dict[str, int] | None = None
    #: MoveId -> where the move should leave the carriage, in steps from the
    #: pick point: the geometry's target, which a table that loses pulses
    #: (method "paper") misses even when the PLC plays it perfectly
    targets: dict[int, tuple[int, int]] | None = None
    #: what the blended sequence plays once per run besides its rows (the
    #: first descent and the last lift): added to the plan's starts
    plan_extra_starts: dict[str, int] | None = None
    plan_extra_events: int = 0
    names: dict[int, str] = field(default_factory=lambda: dict(MOVE_NAMES))
    blended: BlendedReference | None = None

    @classmethod
    def from_tables(
        cls,
        tables,
        circle1,
        circle2,
        steps_per_m: float,
        home_steps: tuple[int, int],
        scan_time_s: float,
        plan_start_events: int | None = None,
        plan_motor_starts: dict[str, int] | None = None,
        targets: dict[int, tuple[int, int]] | None = None,
    ) -> Reference:
        """MoveIds 1-6 from the four tables of a cycle, the returns reversed."""
        moves = {
            1: tables.lift,
            2: tables.arc1,
            3: tables.arc1.reversed(),
            4: tables.arc2,
            5: tables.arc2.reversed(),
            6: tables.descent,
        }
        circles = {2: circle1, 3: circle1, 4: circle2, 5: circle2} if circle1 is not None else {}
        return cls(
            moves,
            circles,
            steps_per_m,
            home_steps,
            scan_time_s,
            plan_start_events,
            plan_motor_starts,
            targets,
        )


def move_targets(
    home_steps: tuple[int, int], drop1_steps: int, drop2_steps: int, blended: bool = False
) -> dict[int, tuple[int, int]]:
    """Where each MoveId should end, in steps: home is above the pick point at
    the tray mouth, the drops at tray-mouth height, the pick point the origin;
    a blended return ends down in the next row's cell, at the pick point."""
    hx, hy = home_steps
    back = (hx, 0) if blended else (hx, hy)
    return {1: (hx, hy), 2: (drop1_steps, hy), 3: back, 4: (drop2_steps, hy), 5: back, 6: (hx, 0)}


@dataclass(frozen=True)
class MoveWindow:
    """A stretch of scans in which the PLC's MoveId output held one move."""

    move_id: int
    t_start_s: float
    t_end_s: float
    row: int = 0


@dataclass
class AxisMetrics:
    pulses: int  # pulses the output emitted in the move
    planned_pulses: int
    endpoint_error: int  # steps, carriage against where the table leaves it
    target_error: int | None  # steps, carriage against the geometry's target
    starts: int  # standstill -> running
    planned_starts: int
    max_drift_s: float  # largest |section end - planned boundary|
    max_gap_ratio: float  # largest section-change gap / local pulse period


@dataclass
class MoveMetrics:
    index: int
    move_id: int
    name: str
    row: int
    t_start_s: float
    duration_s: float
    planned_s: float
    complete: bool
    x: AxisMetrics
    y: AxisMetrics
    path_max_m: float | None = None
    path_rms_m: float | None = None
    table8: list[tuple[float, float]] | None = None  # (X m, Y deviation m)
    #: blended runs only (:data:`BLENDED_KEYS`): the corridor clearance
    #: (:mod:`runner.sim.path_deviation`, rule 7) of a trip, and the instants
    #: at which a motor left standstill (both together once: the out move
    #: starts X after Y)
    corridor_m: float | None = None
    start_instants: int | None = None

    @property
    def duration_error_s(self) -> float:
        return self.duration_s - self.planned_s


#: The keys only a blended run has (MoveMetrics and Totals): left out of the
#: JSON of the other methods, whose output stays as it was.
BLENDED_KEYS = ("corridor_m", "start_instants", "blended")


@dataclass
class TrayWindow:
    """A stretch in which the PLC held TrayAdvance (the tray drive ran)."""

    t_start_s: float
    t_end_s: float


@dataclass
class BlendedTotals:
    """What a blended run adds to :class:`Totals`."""

    trips: int  # one-way trips measured (out and back moves)
    trip_starts: dict[str, tuple[int, int]]  # per axis: (fewest, most) motor starts of a trip
    corridor_m: float | None  # the least corridor clearance of a trip (path_deviation rule 7)
    corridor_violations: int  # trips whose clearance is negative
    tray_advances: int  # stretches with TrayAdvance held
    tray_clearance_m: float | None  # least Y above the tray mouth while the tray moved
    longest_wait_s: float  # longest wait at the drop beyond the release time
    waits: int  # back moves that waited more than two scans for the tray
    cycle_s: float | None  # a row, grip to next grip, mean over the run
    planned_cycle_s: float | None  # the plan's for the same rows (motor start times charged)
    rows_per_hour: float | None
    planned_rows_per_hour: float | None
    run_rows_per_hour: float | None  # the whole run: rows / time to the last pulse


@dataclass
class Totals:
    moves: int
    complete_moves: int
    max_duration_error_s: float
    max_drift_s: float
    max_gap_ratio: float
    starts: dict[str, int]
    planned_starts: dict[str, int]
    endpoint_error: dict[str, int]
    max_endpoint_error: dict[str, int]
    max_target_error: dict[str, int | None]
    path_max_m: float | None
    path_rms_m: float | None
    table8: list[tuple[float, float]] | None
    start_events: int  # moves that started an axis from standstill
    rows: int  # rows the moves belong to
    plan_start_events: int | None  # section 5.3's count for that many rows
    plan_motor_starts: dict[str, int] | None
    blended: BlendedTotals | None = None  # blended runs only


# ---------------------------------------------------------------- per move


def axis_pulses(
    x_log: PulseTrainLog, y_log: PulseTrainLog, ref: Reference
) -> tuple[AxisPulses, AxisPulses]:
    """The X and Y pulses of a run numbered from the home position."""
    return (
        AxisPulses.from_log(x_log, ref.home_steps[0]),
        AxisPulses.from_log(y_log, ref.home_steps[1]),
    )


def move_metrics(
    windows: list[MoveWindow],
    x_log: PulseTrainLog,
    y_log: PulseTrainLog,
    ref: Reference,
    t_run_end: float,
    path_kernel: PathKernel | None = None,
    blended_kernel: BlendedKernel | None = None,
    pulses: tuple[AxisPulses, AxisPulses] | None = None,
) -> list[MoveMetrics]:
    """Per-move metrics for every MoveId window of the run.  ``path_kernel``
    computes the path deviation (:data:`PathKernel`; :func:`runner.sim.path_kernel.path_kernel`
    gives the C one); None takes the pure-Python :func:`path_deviation`.
    ``blended_kernel`` likewise for a blended run's trips
    (:data:`BlendedKernel`, :func:`runner.sim.path_kernel.blended_kernel`,
    :func:`blended_deviation`).  ``pulses``: the two logs' :class:`AxisPulses`
    when the caller has them (numbered from the home steps), else made here."""
    kernel = path_kernel if path_kernel is not None else path_deviation
    bkernel = blended_kernel if blended_kernel is not None else blended_deviation
    if pulses is None:
        pulses = axis_pulses(x_log, y_log, ref)
    x, y = pulses
    spm = float(ref.steps_per_m)
    plans: dict[int, tuple[AxisPlan, AxisPlan]] = {}
    nominal = list(ref.home_steps)
    out: list[MoveMetrics] = []
    table8_done = False
    for n, w in enumerate(windows):
        table = ref.moves.get(w.move_id)
        if table is None:
            if w.move_id == RECOVER_MOVE:
                nominal = list(ref.home_steps)  # a recovery brings the carriage home
            continue
        axis_plans = plans.get(w.move_id)
        if axis_plans is None:
            axis_plans = plans[w.move_id] = (
                AxisPlan.of(table.x, table.durations_s),
                AxisPlan.of(table.y, table.durations_s),
            )
        t_end = windows[n + 1].t_start_s if n + 1 < len(windows) else t_run_end
        t_end = max(t_end, w.t_end_s)
        ranges = [a.index_range(w.t_start_s - 1e-12, t_end + 1e-12) for a in (x, y)]
        starts = [a.starts_in(w.t_start_s - 1e-9, t_end) for a in (x, y)]
        first_start = min(
            (first for count, first in starts if count and first is not None), default=math.inf
        )
        last_pulse = max(
            (a.time(i1 - 1) for a, (i0, i1) in zip((x, y), ranges) if i1 > i0), default=-math.inf
        )
        t0 = first_start if math.isfinite(first_start) else w.t_start_s
        target = ref.targets.get(w.move_id) if ref.targets else None
        axes = []
        for k, a in enumerate((x, y)):
            nominal[k] += axis_plans[k].signed_total
            axes.append(
                _axis_metrics(
                    a,
                    ranges[k],
                    starts[k][0],
                    axis_plans[k],
                    t0,
                    nominal[k],
                    target[k] if target is not None else None,
                )
            )
        duration = (last_pulse - t0) if math.isfinite(last_pulse) else 0.0
        m = MoveMetrics(
            index=len(out),
            move_id=w.move_id,
            name=ref.names[w.move_id],
            row=w.row,
            t_start_s=t0,
            duration_s=duration,
            planned_s=table.total_s,
            complete=all(ax.pulses == ax.planned_pulses for ax in axes),
            x=axes[0],
            y=axes[1],
        )
        if ref.blended is not None:
            m.start_instants = len(
                set(
                    x.starts_between(w.t_start_s - 1e-9, t_end)
                    + y.starts_between(w.t_start_s - 1e-9, t_end)
                )
            )
            path = ref.blended.paths.get(w.move_id)
            if path is not None:
                xs, ys = x.span(*ranges[0]), y.span(*ranges[1])
                vertices = xs.count + ys.count
                if vertices:
                    largest, total, least = bkernel(x, xs, y, ys, path, ref.blended.corridor, spm)
                    m.path_max_m = largest
                    m.path_rms_m = math.sqrt(total / vertices)
                    m.corridor_m = least / spm
        circle = ref.circles.get(w.move_id)
        if circle is not None:
            xs, ys = x.span(*ranges[0]), y.span(*ranges[1])
            vertices = xs.count + ys.count
            if vertices:
                cx, cy = circle.center
                largest, total = kernel(
                    x, xs, y, ys, (float(cx), float(cy), float(circle.radius)), spm
                )
                m.path_max_m = largest
                m.path_rms_m = math.sqrt(total / vertices)
            if w.move_id == 2 and not table8_done:
                m.table8 = table8_deviation(x, y, *ranges[0], circle, ref.steps_per_m)
                table8_done = True
        out.append(m)
    return out


def _axis_metrics(
    a: AxisPulses,
    pulse_range: tuple[int, int],
    starts: int,
    plan: AxisPlan,
    t0: float,
    nominal: int,
    target: int | None,
) -> AxisMetrics:
    """One axis of one move: its pulses in ``pulse_range`` against its table."""
    i0, i1 = pulse_range
    drift, gap = section_timing(a, i0, i1 - i0, plan, t0)
    end = int(a.position(i1))
    return AxisMetrics(
        pulses=i1 - i0,
        planned_pulses=plan.planned_pulses,
        endpoint_error=end - nominal,
        target_error=end - target if target is not None else None,
        starts=starts,
        planned_starts=plan.start_stops,
        max_drift_s=drift,
        max_gap_ratio=gap,
    )


def totals(moves: list[MoveMetrics], ref: Reference) -> Totals:
    """The run in one line per quantity (worst case over the moves)."""
    rows = len({m.row for m in moves})

    def worst(values, default=0.0):
        values = list(values)
        return max(values) if values else default

    arcs = [m for m in moves if m.path_max_m is not None]
    rms = None
    if arcs:
        rms = math.sqrt(sum(cast(float, m.path_rms_m) ** 2 for m in arcs) / len(arcs))
    table8 = next((m.table8 for m in moves if m.table8), None)
    start_events = sum(1 for m in moves if m.x.starts or m.y.starts)
    plan_events = ref.plan_start_events * rows if ref.plan_start_events is not None else None
    plan_starts = (
        {a: n * rows for a, n in ref.plan_motor_starts.items()}
        if ref.plan_motor_starts is not None
        else None
    )
    if ref.blended is not None:
        # the out move starts X after Y: count instants, not moves
        start_events = sum(m.start_instants or 0 for m in moves)
        if moves:
            if plan_events is not None:
                plan_events += ref.plan_extra_events
            if plan_starts is not None and ref.plan_extra_starts:
                plan_starts = {
                    a: n + ref.plan_extra_starts.get(a, 0) for a, n in plan_starts.items()
                }
    return Totals(
        moves=len(moves),
        complete_moves=sum(m.complete for m in moves),
        max_duration_error_s=worst(abs(m.duration_error_s) for m in moves if m.complete),
        max_drift_s=worst(max(m.x.max_drift_s, m.y.max_drift_s) for m in moves),
        max_gap_ratio=worst(max(m.x.max_gap_ratio, m.y.max_gap_ratio) for m in moves),
        starts={"x": sum(m.x.starts for m in moves), "y": sum(m.y.starts for m in moves)},
        planned_starts={
            "x": sum(m.x.planned_starts for m in moves),
            "y": sum(m.y.planned_starts for m in moves),
        },
        endpoint_error={
            "x": moves[-1].x.endpoint_error if moves else 0,
            "y": moves[-1].y.endpoint_error if moves else 0,
        },
        max_endpoint_error={
            "x": worst((abs(m.x.endpoint_error) for m in moves), 0),
            "y": worst((abs(m.y.endpoint_error) for m in moves), 0),
        },
        max_target_error={
            a: worst(
                (
                    abs(getattr(m, a).target_error)
                    for m in moves
                    if getattr(m, a).target_error is not None
                ),
                None,
            )
            for a in ("x", "y")
        },
        path_max_m=worst((m.path_max_m for m in arcs), None) if arcs else None,
        path_rms_m=rms,
        table8=table8,
        start_events=start_events,
        rows=rows,
        plan_start_events=plan_events,
        plan_motor_starts=plan_starts,
    )


def tray_windows(changes: list[tuple[float, tuple]], t_end: float, key: int) -> list[TrayWindow]:
    """The stretches in which the recorded changes (``runner.sim.loop.Recorder``)
    hold TrayAdvance (at index ``key`` of their tuples) TRUE."""
    out, since = [], None
    for t, state in changes:
        if state[key] and since is None:
            since = t
        elif not state[key] and since is not None:
            out.append(TrayWindow(since, t))
            since = None
    if since is not None:
        out.append(TrayWindow(since, t_end))
    return out


def edges(changes: list[tuple[float, tuple]], key: int, rising: bool) -> list[float]:
    """Times at which the recorded value at ``key`` rose (or fell)."""
    out, was = [], False
    for t, state in changes:
        now = bool(state[key])
        if now != was and now == rising:
            out.append(t)
        was = now
    return out


def blended_totals(
    moves: list[MoveMetrics],
    changes: list[tuple[float, tuple]],
    y: AxisPulses,
    ref: Reference,
    t_end: float,
    keys: tuple[str, ...],
) -> BlendedTotals:
    """The blended run's own totals (:class:`BlendedTotals`) from its moves,
    the recorded changes (tuples of ``keys``) and the Y pulses."""
    b = ref.blended
    assert b is not None  # called for a blended run
    trips = [m for m in moves if m.move_id in BLENDED_TRIPS]
    starts = {
        a: (
            min((getattr(m, a).starts for m in trips), default=0),
            max((getattr(m, a).starts for m in trips), default=0),
        )
        for a in ("x", "y")
    }
    clearances = [m.corridor_m for m in trips if m.corridor_m is not None]
    trays = tray_windows(changes, t_end, keys.index("TrayAdvance"))
    tray_low = [y.lowest(w.t_start_s, w.t_end_s) for w in trays]
    releases = edges(changes, keys.index("Gripper"), rising=False)
    grips = edges(changes, keys.index("Gripper"), rising=True)
    longest, waits = 0.0, 0
    for m in trips:
        if m.move_id not in (3, 5):
            continue
        before = [t for t in releases if t <= m.t_start_s]
        if not before:
            continue
        released = before[-1] + b.release_s
        longest = max(longest, m.t_start_s - released)
        waits += any(released < w.t_end_s <= m.t_start_s + ref.scan_time_s for w in trays)
    cycle = planned = None
    if len(grips) >= 2:
        cycle = (grips[-1] - grips[0]) / (len(grips) - 1)
        planned = sum(b.cycle_s[r % 2] for r in range(len(grips) - 1)) / (len(grips) - 1)
    rows = len({m.row for m in moves})
    run_s = moves[-1].t_start_s + moves[-1].duration_s - moves[0].t_start_s if moves else 0.0
    return BlendedTotals(
        trips=len(trips),
        trip_starts=starts,
        corridor_m=min(clearances) if clearances else None,
        corridor_violations=sum(c < 0 for c in clearances),
        tray_advances=len(trays),
        tray_clearance_m=(min(tray_low) - b.corridor.mouth_steps) / ref.steps_per_m
        if tray_low
        else None,
        longest_wait_s=longest,
        waits=waits,
        cycle_s=cycle,
        planned_cycle_s=planned,
        rows_per_hour=HOUR_S / cycle if cycle else None,
        planned_rows_per_hour=HOUR_S / planned if planned else None,
        run_rows_per_hour=rows * HOUR_S / run_s if run_s > 0 else None,
    )


# ---------------------------------------------------------------- JSON

_PLAIN = (int, str, bool, type(None))
_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


def _field_names(cls: type) -> tuple[str, ...]:
    names = _FIELD_NAMES.get(cls)
    if names is None:
        names = _FIELD_NAMES[cls] = tuple(f.name for f in fields(cls))
    return names


def to_jsonable(obj):
    """Dataclasses, tuples and numpy scalars as plain JSON types (non-finite
    floats as None).  Walks the fields itself: ``dataclasses.asdict`` would
    deep-copy every value first."""
    kind = type(obj)
    if kind is float:
        return obj if math.isfinite(obj) else None
    if kind in _PLAIN:
        return obj
    if hasattr(obj, "__dataclass_fields__") and not isinstance(obj, type):
        return {name: to_jsonable(getattr(obj, name)) for name in _field_names(kind)}
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    numpy = sys.modules.get("numpy")  # numpy values exist only once it is imported
    if numpy is not None and isinstance(obj, numpy.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
