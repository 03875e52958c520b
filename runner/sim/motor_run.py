"""What the dynamic plant's motors did in a soft-PLC run, per move and axis.

``pickarm simulate --plant dynamic`` reports, beside :mod:`runner.sim.metrics`'
numbers, per move and axis (an axis without pulses in a move has none):

* ``peak_lag_full_steps``: the largest |command - rotor| from the move's first
  pulse until the rotor has settled;
* ``steps_lost``: the move's own loss in whole electrical cycles (multiples of
  4 full steps), and ``settled_error_full_steps``, the raw settled error after
  it (command - rotor, counted from power-up);
* ``overshoot_full_steps``: how far the rotor ran past the final command
  after the last pulse;
* ``start_settle_s``: from the start until the rotor's speed stays within 5 %
  of the command's (the paper: 0.02 s), within the first section;
* ``min_torque_margin_n_m``: the smallest margin of the pull-out torque /
  ``planning.torque_safety_factor`` over what the command needs, from the
  first pulse to the last.

The definitions are :func:`codegen.motor.motor_metrics.sampled_move`'s, on the
plant's :class:`runner.plant.records.MotorRecord` (one sample per scan); the
move windows and each axis's pulses are those of :mod:`runner.sim.metrics`
(the same windows, the same pulse ranges), so the lists line up with
``SimResult.moves``.  Also: the rotor's deviation from the planned circle at
the paper's Table 8 points along trajectory 1 (:func:`table8_rotor`).
"""

from __future__ import annotations

import math
from array import array
from bisect import bisect_left, bisect_right
from collections.abc import Callable
from dataclasses import dataclass
from itertools import accumulate
from operator import mul, sub
from typing import Any, cast

from codegen.motor.motor_metrics import MoveSpan, SampledMove, deviation_at_x, sampled_move
from runner.plant.records import MotorRecord
from runner.sim.metrics import MoveWindow, Reference
from runner.sim.path_deviation import TABLE8_X_M
from runner.sim.pulse_accounting import AxisPulses


@dataclass(frozen=True)
class MotorMove:
    """One move's motors: X and Y (None: the axis had no pulse in it)."""

    x: SampledMove | None
    y: SampledMove | None


@dataclass(frozen=True)
class MotorTotals:
    """The run's motors per axis: the largest peak lag, the steps lost in
    all (whole cycles): ``steps_lost`` the sum of what each move lost, its
    size whatever its sign, so that a loss out and one back never cancel, and
    ``net_steps_lost`` their signed sum (the loss left at the end); the
    settled error at the end, the largest overshoot, the slowest start
    settle (None: some start never settled within its first section), the
    smallest torque margin."""

    peak_lag_full_steps: dict[str, float]
    steps_lost: dict[str, int]
    settled_error_full_steps: dict[str, float | None]
    overshoot_full_steps: dict[str, float]
    start_settle_s: dict[str, float | None]
    min_torque_margin_n_m: dict[str, float | None]
    net_steps_lost: dict[str, int]


@dataclass(frozen=True)
class MotorRun:
    moves: list[MotorMove]
    totals: MotorTotals
    table8: list[tuple[float, float]] | None  # (X m, rotor Y - planned Y, m), trajectory 1

    @property
    def lost_steps(self) -> bool:
        return any(m is not None and m.lost for mv in self.moves for m in (mv.x, mv.y))


def _first_segment(axis_table):
    return next((s for s in axis_table.segments if s.pulses), None)


class _Steps:
    """An axis's pulses numbered as the drive's step events (the lost pulses,
    which the drive never saw, left out): the index into ``at_steps``."""

    def __init__(self, a: AxisPulses) -> None:
        self.a = a
        # from the index's columns (the bursts' counts are the steps of cum), not
        # the bursts themselves: C's packed log makes no list of each burst
        counts = map(sub, a.cum[1:], a.cum[:-1])
        self.cum = array("q", accumulate(map(mul, counts, map(bool, a.steps)), initial=0))

    def index(self, i: int) -> int:
        """The step event of pulse ``i`` (that of the next step event if ``i`` was lost)."""
        b = bisect_right(self.a.cum, i) - 1
        return self.cum[b] + ((i - self.a.cum[b]) if self.a.steps[b] else 0)


def _step_of(a: AxisPulses, i: int) -> int:
    return a.steps[bisect_right(a.cum, i) - 1]


def _stepped(
    a: AxisPulses, steps: _Steps, at_steps, i0: int, i1: int
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The times of pulses ``i0 .. i1 - 1`` that the drive took (the lost ones
    left out) and the rotor's position at each: :meth:`AxisPulses.time` and
    ``at_steps[steps.index(i)]`` of each, walked burst by burst instead of
    a bisection a pulse."""
    times: list[float] = []
    positions: list[float] = []
    i = i0
    b = bisect_right(a.cum, i) - 1
    while i < i1:
        t_first, period, n, step = a.bursts[b]
        j = i - a.cum[b]
        take = min(n - j, i1 - i)
        if step and take == 1:  # most bursts of a ramp: one pulse each
            times.append(t_first + j * period)
            positions.append(at_steps[steps.cum[b] + j])
        elif step and take > 0:
            times.extend([t_first + k * period for k in range(j, j + take)])
            first = steps.cum[b] + j
            positions.extend(at_steps[first : first + take])
        i += max(take, 0)
        b += 1
    return tuple(times), tuple(positions)


def _span(
    a: AxisPulses,
    steps: _Steps,
    at_steps,
    i0: int,
    i1: int,
    t_window: float,
    table_axis,
    microstepping: int,
) -> MoveSpan:
    first = _first_segment(table_axis)
    t_first = a.time(i0)
    count, start = a.starts_in(t_window - 1e-9, t_first + 1e-12)
    if count:
        assert start is not None  # the first of the starts counted
        t_start = start
    elif first is not None:
        t_start = t_first - 1.0 / (first.start_hz if first.start_hz > 0 else first.end_hz)
    else:
        t_start = t_first
    # the first section's pulses the drive took, with the rotor at each (none
    # when the table gives the axis no section: no start settle to measure)
    end = min(i0 + first.pulses, i1) if first is not None else i0
    times, positions = _stepped(a, steps, at_steps, i0, end)
    return MoveSpan(
        t_start,
        t_first,
        a.time(i1 - 1),
        a.time(i1) if i1 < a.total else math.inf,
        1 if _step_of(a, i1 - 1) >= 0 else -1,
        times,
        positions,
        (1 if _step_of(a, i0) >= 0 else -1) / microstepping,
    )


def measure(
    windows: list[MoveWindow], plant, ref: Reference, margins, t_run_end: float
) -> MotorRun:
    """The motors of a finished run.  ``plant`` is the run's GantryState (with
    its ``motor`` record), ``margins`` per axis the torque-margin function of
    :func:`sampled_move` (or None)."""
    rec: MotorRecord = plant.motor
    pulses = (
        AxisPulses.from_log(plant.x.log, ref.home_steps[0]),
        AxisPulses.from_log(plant.y.log, ref.home_steps[1]),
    )
    traces = (rec.x, rec.y)
    steps = tuple(_Steps(a) for a in pulses)
    t = rec.t
    t_last = t[-1] if len(t) else 0.0
    moves: list[MotorMove] = []
    for n, w in enumerate(windows):
        table = ref.moves.get(w.move_id)
        if table is None:  # a recovery home: no table, no entry in the moves
            continue
        t_end = windows[n + 1].t_start_s if n + 1 < len(windows) else t_run_end
        t_end = max(t_end, w.t_end_s)
        axes: list[SampledMove | None] = []
        for k, a in enumerate(pulses):
            i0, i1 = a.index_range(w.t_start_s - 1e-12, t_end + 1e-12)
            if i1 <= i0:
                axes.append(None)
                continue
            span = _span(
                a,
                steps[k],
                traces[k].at_steps,
                i0,
                i1,
                w.t_start_s,
                (table.x, table.y)[k],
                rec.microstepping,
            )
            axes.append(sampled_move(t, traces[k], span, t_last, margins[k]))
        moves.append(MotorMove(*axes))
    return MotorRun(moves, totals(moves, rec), table8_rotor(windows, rec, ref))


def margin_functions(config, ref: Reference, params):
    """Per axis, the torque margin of a command (:func:`sampled_move`'s
    ``margin``): the pull-out torque of the cached coarse curve
    (:func:`codegen.motor.motor_check.pull_out`, up to the fastest section the
    tables play) / ``planning.torque_safety_factor``, less the command's
    need over 5 ms windows; None for an axis the tables never move."""
    # start-up: the characterisation only where the margins are computed
    from codegen.motor import characterize as ch
    from codegen.motor import motor_check as mc

    out: list[Callable | None] = []
    for axis, p in zip(("x", "y"), params):
        rates = [
            max(s.start_hz, s.end_hz) / p.microstepping
            for mv in ref.moves.values()
            for s in getattr(mv, axis).segments
            if s.pulses
        ]
        if not rates:
            out.append(None)
            continue
        curve = ch.curve_points([mc.pull_out(p, s) for s in mc.coarse_speeds(max(rates))])
        factor = config.planning.torque_safety_factor

        def margin(trace, t0, t1, p=p, curve=curve, factor=factor):
            return ch.run_torque_margin_n_m(trace, p, curve, factor, MARGIN_WINDOW_S, t0, t1)

        out.append(margin)
    return tuple(out)


#: The torque margin's window over the command (characterize.run_torque_margin_n_m).
MARGIN_WINDOW_S = 0.005


def totals(moves: list[MotorMove], rec: MotorRecord) -> MotorTotals:
    out: dict[str, dict[str, Any]] = {
        key: {} for key in ("peak", "lost", "net", "error", "over", "settle", "margin")
    }
    for k, axis in enumerate(("x", "y")):
        done = [m for mv in moves if (m := (mv.x, mv.y)[k]) is not None]
        trace = (rec.x, rec.y)[k]
        out["peak"][axis] = max((m.peak_lag_full_steps for m in done), default=0.0)
        out["lost"][axis] = sum(abs(m.steps_lost) for m in done)
        out["net"][axis] = sum(m.steps_lost for m in done)
        out["error"][axis] = trace.lag_mean[-1] if len(trace.lag_mean) else None
        out["over"][axis] = max((m.overshoot_full_steps for m in done), default=0.0)
        settles = [m.start_settle_s for m in done]
        out["settle"][axis] = (
            None if None in settles else max(cast(list[float], settles), default=None)
        )
        margins = [m.min_torque_margin_n_m for m in done if m.min_torque_margin_n_m is not None]
        out["margin"][axis] = min(margins, default=None)
    return MotorTotals(
        out["peak"],
        out["lost"],
        out["error"],
        out["over"],
        out["settle"],
        out["margin"],
        out["net"],
    )


def table8_rotor(
    windows: list[MoveWindow], rec: MotorRecord, ref: Reference
) -> list[tuple[float, float]] | None:
    """Where the rotors stood at the paper's Table 8 points along the first
    arc1 of the run: for each X, the scan at whose end the X rotor first
    reached it, both rotors' positions interpolated linearly to that instant
    within the scan, and the Y rotor against the planned circle at the rotor's
    X (m).  None without an arc1."""
    w = next((w for w in windows if w.move_id == 2), None)
    circle: Any = ref.circles.get(2)  # .center (x, y) and .radius
    if w is None or circle is None or not len(rec.t):
        return None
    m, spm = rec.microstepping, float(ref.steps_per_m)
    xs = [p * m / spm for p in rec.x.pos]
    ys = [p * m / spm for p in rec.y.pos]
    return deviation_at_x(
        xs,
        ys,
        (float(circle.center[0]), float(circle.center[1])),
        float(circle.radius),
        TABLE8_X_M,
        max(0, bisect_left(rec.t, w.t_start_s)),
    )
