"""What happened against what was planned: the numbers ``pickarm simulate`` prints.

Everything is computed after the run from three compact records: the windows
in which the PLC's ``MoveId`` output named a move, the pulse-train logs of the
two pulse outputs (bursts of equally spaced pulses with exact sub-scan times,
:class:`runner.pto.PulseTrainLog`) and the plan.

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
  deviation at the paper's Table 8 check points along trajectory 1.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from codegen.table import MoveTable

from .pto import PulseTrainLog

#: The PLC's MoveId values (docs/architecture.md, Soft-PLC I/O map).
MOVE_NAMES = {1: "lift", 2: "arc1", 3: "arc1_return", 4: "arc2", 5: "arc2_return", 6: "descent"}
ARC_MOVES = (2, 3, 4, 5)
#: The PLC's recovery to home after a fault (plc/README.md): no table to compare with.
RECOVER_MOVE = 7

#: The paper's Table 8 check points: X along trajectory 1, metres from the pick point.
TABLE8_X_M = (0.023, 0.046, 0.0575, 0.069, 0.092)


@dataclass(frozen=True)
class Reference:
    """What the metrics compare against: the tables the PLC plays, by MoveId,
    and the planned circle of each arc (world frame)."""

    moves: dict[int, MoveTable]
    circles: dict[int, object]            # MoveId -> codegen.arc.Circle (center, radius)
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

    @classmethod
    def from_tables(cls, tables, circle1, circle2, steps_per_m: float,
                    home_steps: tuple[int, int], scan_time_s: float,
                    plan_start_events: int | None = None,
                    plan_motor_starts: dict[str, int] | None = None,
                    targets: dict[int, tuple[int, int]] | None = None) -> "Reference":
        """MoveIds 1-6 from the four tables of a cycle, the returns reversed."""
        moves = {1: tables.lift, 2: tables.arc1, 3: tables.arc1.reversed(),
                 4: tables.arc2, 5: tables.arc2.reversed(), 6: tables.descent}
        circles = {2: circle1, 3: circle1, 4: circle2, 5: circle2}
        return cls(moves, circles, steps_per_m, home_steps, scan_time_s, plan_start_events,
                   plan_motor_starts, targets)


def move_targets(home_steps: tuple[int, int], drop1_steps: int, drop2_steps: int) -> dict[int, tuple[int, int]]:
    """Where each MoveId should end, in steps: home is above the pick point at
    the tray mouth, the drops at tray-mouth height, the pick point the origin."""
    hx, hy = home_steps
    return {1: (hx, hy), 2: (drop1_steps, hy), 3: (hx, hy), 4: (drop2_steps, hy),
            5: (hx, hy), 6: (hx, 0)}


@dataclass(frozen=True)
class MoveWindow:
    """A stretch of scans in which the PLC's MoveId output held one move."""

    move_id: int
    t_start_s: float
    t_end_s: float
    row: int = 0


@dataclass
class AxisMetrics:
    pulses: int                 # pulses the output emitted in the move
    planned_pulses: int
    endpoint_error: int         # steps, carriage against where the table leaves it
    target_error: int | None    # steps, carriage against the geometry's target
    starts: int                 # standstill -> running
    planned_starts: int
    max_drift_s: float          # largest |section end - planned boundary|
    max_gap_ratio: float        # largest section-change gap / local pulse period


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
    table8: list[tuple[float, float]] | None = None   # (X m, Y deviation m)

    @property
    def duration_error_s(self) -> float:
        return self.duration_s - self.planned_s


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
    start_events: int                       # moves that started an axis from standstill
    rows: int                               # rows the moves belong to
    plan_start_events: int | None           # section 5.3's count for that many rows
    plan_motor_starts: dict[str, int] | None


@dataclass
class AxisPulses:
    """The pulses of one axis as arrays: times, steps (+1, -1, 0 for a lost
    pulse) and the carriage position after each pulse."""

    times: np.ndarray
    steps: np.ndarray
    positions: np.ndarray      # positions[i] = after pulse i; length n + 1 with the start first
    starts: np.ndarray

    @classmethod
    def from_log(cls, log: PulseTrainLog, start_position: int) -> "AxisPulses":
        times, steps = log.pulse_times()
        positions = start_position + np.concatenate(([0], np.cumsum(steps)))
        return cls(times, steps, positions, np.asarray(log.starts, dtype=float))

    def index_range(self, t0: float, t1: float) -> tuple[int, int]:
        """Pulses with t0 < t <= t1."""
        return (int(np.searchsorted(self.times, t0, side="right")),
                int(np.searchsorted(self.times, t1, side="right")))

    def position_at(self, t) -> np.ndarray:
        return self.positions[np.searchsorted(self.times, t, side="right")]


def planned_runs(segments) -> int:
    """Start-stops a table predicts for one axis: runs of non-zero sections."""
    runs, moving = 0, False
    for s in segments:
        if s.pulses > 0 and not moving:
            runs += 1
        moving = s.pulses > 0
    return runs


def _section_timing(axis: AxisPulses, i0: int, n_done: int, segments, durations,
                    t_start: float) -> tuple[float, float]:
    """Largest |drift| at section ends and largest gap ratio at section changes."""
    boundaries = np.cumsum(durations)
    max_drift, max_gap = 0.0, 0.0
    count = 0
    for k, seg in enumerate(segments):
        if seg.pulses == 0:
            continue
        count += seg.pulses
        if count > n_done:
            break
        last = axis.times[i0 + count - 1]
        max_drift = max(max_drift, abs(last - (t_start + boundaries[k])))
        nxt = segments[k + 1] if k + 1 < len(segments) else None
        if nxt is not None and nxt.pulses > 0 and count < n_done:
            period = first_pulse_period_s(nxt.start_hz, nxt.end_hz, durations[k + 1])
            max_gap = max(max_gap, (axis.times[i0 + count] - last) / period)
    return max_drift, max_gap


def first_pulse_period_s(start_hz: float, end_hz: float, duration_s: float) -> float:
    """The local pulse period at the start of a section: the time its own
    frequency law takes to emit the first pulse.

    For a constant section that is ``1 / start_hz``.  For a linear ramp,
    ``start_hz * t + (end_hz - start_hz) * t**2 / (2 * duration_s) = 1``; a ramp
    from 0 Hz (an axis reversing at the apex) has no period at its start, and
    its first pulse is legitimately ``sqrt(2 * duration_s / end_hz)`` away.
    """
    slope = (end_hz - start_hz) / duration_s
    if abs(slope) < 1e-12 * max(start_hz, end_hz, 1.0):
        return 1.0 / start_hz
    disc = start_hz * start_hz + 2.0 * slope
    if disc <= 0.0:              # the ramp slows to a stop before a whole pulse
        return duration_s
    # the smaller positive root, written to avoid cancellation when slope is small
    return 2.0 / (start_hz + math.sqrt(disc))


def path_deviation(x: AxisPulses, y: AxisPulses, ranges, circle, steps_per_m: float):
    """Distances (m) of every vertex of the simulated staircase path from the circle."""
    (i0, i1), (j0, j1) = ranges
    t = np.concatenate((x.times[i0:i1], y.times[j0:j1]))
    if t.size == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    t.sort()
    xm = x.position_at(t) / steps_per_m
    ym = y.position_at(t) / steps_per_m
    cx, cy = circle.center
    d = np.abs(np.hypot(xm - cx, ym - cy) - circle.radius)
    return d, xm, ym


def table8_deviation(x: AxisPulses, y: AxisPulses, i0: int, i1: int, circle,
                     steps_per_m: float) -> list[tuple[float, float]]:
    """Y deviation (simulated - planned, m) where the path first reaches each
    Table 8 X; the planned Y is the circle at the simulated X."""
    out = []
    xs = x.positions[i0 + 1:i1 + 1] / steps_per_m
    for X in TABLE8_X_M:
        hit = np.nonzero(xs >= X - 0.5 / steps_per_m)[0]
        if hit.size == 0:
            continue
        k = i0 + int(hit[0])
        tk = x.times[k]
        x_sim = x.positions[k + 1] / steps_per_m
        y_sim = float(y.position_at(tk)) / steps_per_m
        cx, cy = circle.center
        y_plan = cy + math.sqrt(max(circle.radius ** 2 - (x_sim - cx) ** 2, 0.0))
        out.append((X, y_sim - y_plan))
    return out


def move_metrics(windows: list[MoveWindow], x_log: PulseTrainLog, y_log: PulseTrainLog,
                 ref: Reference, t_run_end: float) -> list[MoveMetrics]:
    """Per-move metrics for every MoveId window of the run."""
    x = AxisPulses.from_log(x_log, ref.home_steps[0])
    y = AxisPulses.from_log(y_log, ref.home_steps[1])
    nominal = list(ref.home_steps)
    out: list[MoveMetrics] = []
    table8_done = False
    for n, w in enumerate(windows):
        table = ref.moves.get(w.move_id)
        if table is None:
            if w.move_id == RECOVER_MOVE:
                nominal = list(ref.home_steps)     # a recovery brings the carriage home
            continue
        t_end = windows[n + 1].t_start_s if n + 1 < len(windows) else t_run_end
        t_end = max(t_end, w.t_end_s)
        axes = []
        ranges = []
        first_start = math.inf
        last_pulse = -math.inf
        for a, name in ((x, "x"), (y, "y")):
            i0, i1 = a.index_range(w.t_start_s - 1e-12, t_end + 1e-12)
            ranges.append((i0, i1))
            s = a.starts[(a.starts >= w.t_start_s - 1e-9) & (a.starts < t_end)]
            if s.size:
                first_start = min(first_start, float(s[0]))
            if i1 > i0:
                last_pulse = max(last_pulse, float(a.times[i1 - 1]))
        t0 = first_start if math.isfinite(first_start) else w.t_start_s
        complete = True
        for k, (a, axis_table) in enumerate(((x, table.x), (y, table.y))):
            i0, i1 = ranges[k]
            segs = axis_table.segments
            planned = sum(s.pulses for s in segs)
            nominal[k] += axis_table.signed_total
            complete &= (i1 - i0) == planned
            drift, gap = _section_timing(a, i0, i1 - i0, segs, table.durations_s, t0)
            starts = int(np.count_nonzero((a.starts >= w.t_start_s - 1e-9) & (a.starts < t_end)))
            axes.append(AxisMetrics(pulses=i1 - i0, planned_pulses=planned,
                                    endpoint_error=int(a.positions[i1]) - nominal[k],
                                    target_error=(int(a.positions[i1]) - ref.targets[w.move_id][k]
                                                  if ref.targets and w.move_id in ref.targets
                                                  else None),
                                    starts=starts, planned_starts=planned_runs(segs),
                                    max_drift_s=drift, max_gap_ratio=gap))
        duration = (last_pulse - t0) if math.isfinite(last_pulse) else 0.0
        m = MoveMetrics(index=len(out), move_id=w.move_id, name=MOVE_NAMES[w.move_id], row=w.row,
                        t_start_s=t0, duration_s=duration, planned_s=table.total_s,
                        complete=complete, x=axes[0], y=axes[1])
        circle = ref.circles.get(w.move_id)
        if circle is not None:
            d, _, _ = path_deviation(x, y, ranges, circle, ref.steps_per_m)
            if d.size:
                m.path_max_m = float(d.max())
                m.path_rms_m = float(np.sqrt(np.mean(d * d)))
            if w.move_id == 2 and not table8_done:
                m.table8 = table8_deviation(x, y, *ranges[0], circle, ref.steps_per_m)
                table8_done = True
        out.append(m)
    return out


def totals(moves: list[MoveMetrics], ref: Reference) -> Totals:
    """The run in one line per quantity (worst case over the moves)."""
    rows = len({m.row for m in moves})
    def worst(values, default=0.0):
        values = list(values)
        return max(values) if values else default

    arcs = [m for m in moves if m.path_max_m is not None]
    rms = None
    if arcs:
        rms = math.sqrt(sum(m.path_rms_m ** 2 for m in arcs) / len(arcs))
    table8 = next((m.table8 for m in moves if m.table8), None)
    return Totals(
        moves=len(moves),
        complete_moves=sum(m.complete for m in moves),
        max_duration_error_s=worst(abs(m.duration_error_s) for m in moves if m.complete),
        max_drift_s=worst(max(m.x.max_drift_s, m.y.max_drift_s) for m in moves),
        max_gap_ratio=worst(max(m.x.max_gap_ratio, m.y.max_gap_ratio) for m in moves),
        starts={"x": sum(m.x.starts for m in moves), "y": sum(m.y.starts for m in moves)},
        planned_starts={"x": sum(m.x.planned_starts for m in moves),
                        "y": sum(m.y.planned_starts for m in moves)},
        endpoint_error={"x": moves[-1].x.endpoint_error if moves else 0,
                        "y": moves[-1].y.endpoint_error if moves else 0},
        max_endpoint_error={"x": worst((abs(m.x.endpoint_error) for m in moves), 0),
                            "y": worst((abs(m.y.endpoint_error) for m in moves), 0)},
        max_target_error={a: worst((abs(getattr(m, a).target_error) for m in moves
                                    if getattr(m, a).target_error is not None), None)
                          for a in ("x", "y")},
        path_max_m=worst((m.path_max_m for m in arcs), None) if arcs else None,
        path_rms_m=rms,
        table8=table8,
        start_events=sum(1 for m in moves if m.x.starts or m.y.starts),
        rows=rows,
        plan_start_events=ref.plan_start_events * rows if ref.plan_start_events is not None else None,
        plan_motor_starts=({a: n * rows for a, n in ref.plan_motor_starts.items()}
                           if ref.plan_motor_starts is not None else None),
    )


def to_jsonable(obj):
    """Dataclasses, tuples and numpy scalars as plain JSON types."""
    if hasattr(obj, "__dataclass_fields__"):
        obj = asdict(obj)
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
