"""What a run of the dynamic motor model reports, measured on its trace.

Phase 2 calls these per move of a soft-PLC run; here they work on any
:class:`codegen.motor.stepper.Trace` (positions in full steps, lag = command -
position) and the span of the move.  Pure Python, like the model.

* :func:`peak_lag_full_steps`: the largest |command - position| in a span;
  :func:`peak_field_lag_full_steps` the same behind the field the drive
  applies (the slip criteria's measure).
* :func:`steps_lost`: the settled position error at the end of a move, raw
  and rounded to whole electrical cycles.  A rotor that slips falls back by
  whole cycles of the magnetic field: the restoring torque vanishes two full
  steps (pi electrical) from equilibrium and the next stable point is four
  full steps away (Newport's motion tutorial; D. W. Jones, *Stepping motor
  physics*), so a real loss is a multiple of 4 full steps and what is left over
  is the static lag under the load.
* :func:`overshoot_full_steps`: how far the rotor runs past the last
  commanded position after the pulses stop (the paper's "overstep").
* :func:`start_settle_s`: the time after a start until the rotor's speed stays
  within 5 % of the command (the paper: 0.02 s), both speeds averaged over
  one command step period, since at full step the instantaneous speed swings
  through zero at every step.
* :func:`torque_margin_n_m`: the smallest (available - needed) torque along a
  move.
* :func:`slip_threshold_full_steps`: the lag beyond which the load can no
  longer be held, pi - asin(T_load / T_max) electrical; a lag can pass it
  briefly (braking) and recover, so it warns, while :func:`steps_lost`
  judges.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

#: Full steps per electrical cycle: the unit of a real step loss.
CYCLE_FULL_STEPS = 4

#: The start settle criterion: speed within this fraction of the command.
SETTLE_FRACTION = 0.05


def _span(t: Sequence[float], t0: float | None, t1: float | None) -> range:
    lo = 0 if t0 is None else bisect.bisect_left(t, t0)
    hi = len(t) if t1 is None else bisect.bisect_right(t, t1)
    return range(lo, hi)


def peak_lag_full_steps(trace, t0: float | None = None, t1: float | None = None) -> float:
    """The largest |command - position| over ``[t0, t1]`` (the whole trace by default)."""
    cmd, pos = trace.cmd, trace.pos
    return max((abs(cmd[i] - pos[i]) for i in _span(trace.t, t0, t1)), default=0.0)


def peak_field_lag_full_steps(trace, t0: float | None = None, t1: float | None = None) -> float:
    """The largest |field - position| over ``[t0, t1]``: the lag behind the
    field the drive applies (``trace.field_cmd``, the filtered command on an
    interpolating drive), which decides synchronism; the lag behind the pulse
    count adds the drive's filter delay, which no torque can take back."""
    fld, pos = trace.field_cmd, trace.pos
    return max((abs(fld[i] - pos[i]) for i in _span(trace.t, t0, t1)), default=0.0)


@dataclass(frozen=True)
class StepLoss:
    """The settled error at the end of a move, in full steps (command -
    position, so positive = the rotor is behind a forward command): ``raw`` as
    measured, ``cycles_full_steps`` rounded to whole electrical cycles."""

    raw: float
    cycles_full_steps: int

    @property
    def lost(self) -> bool:
        return self.cycles_full_steps != 0


def steps_lost(trace, t_settled: float | None = None, window_s: float = 0.005) -> StepLoss:
    """The error averaged over the last ``window_s`` up to ``t_settled`` (the
    trace's end by default), rounded to a multiple of 4 full steps."""
    t = trace.t
    end = t[-1] if t_settled is None else t_settled
    idx = _span(t, end - window_s, end)
    if not idx:
        raise ValueError("steps_lost: no samples in the settling window")
    raw = sum(trace.cmd[i] - trace.pos[i] for i in idx) / len(idx)
    return StepLoss(raw, whole_cycles(raw))


def overshoot_full_steps(trace, t_stop: float, direction: int) -> float:
    """After ``t_stop`` (the last pulse), the furthest the rotor ran beyond the
    final command in the move's ``direction`` (+1 / -1); 0 if it never did."""
    idx = _span(trace.t, t_stop, None)
    if not idx:
        return 0.0
    target = trace.cmd[-1]
    return max(0.0, max((trace.pos[i] - target) * direction for i in idx))


def _windowed_speed(
    t: Sequence[float], x: Sequence[float], i: int, window_s: float
) -> float | None:
    j = bisect.bisect_left(t, t[i] - window_s)
    if t[i] - t[j] < 0.5 * window_s:
        return None
    return (x[i] - x[j]) / (t[i] - t[j])


def start_settle_s(trace, t_start: float, t_end: float, window_s: float) -> float | None:
    """Time after ``t_start`` until the rotor's speed, averaged over
    ``window_s`` (one step period of the command), stays within 5 % of the
    command's speed averaged the same way, up to ``t_end``; None if it never
    settles in that span."""
    t = trace.t
    idx = _span(t, t_start + window_s, t_end)
    settled_at = None
    for i in idx:
        vc = _windowed_speed(t, trace.cmd, i, window_s)
        vr = _windowed_speed(t, trace.pos, i, window_s)
        if vc is None or vr is None:
            continue
        ok = abs(vr - vc) <= SETTLE_FRACTION * abs(vc) if vc != 0.0 else abs(vr) < 1e-9
        if ok:
            if settled_at is None:
                settled_at = t[i]
        else:
            settled_at = None
    return None if settled_at is None else settled_at - window_s - t_start


def slip_threshold_full_steps(load_n_m: float, max_torque_n_m: float) -> float:
    """The lag, in full steps, at which a load ``load_n_m`` can no longer be
    held by a static torque curve of amplitude ``max_torque_n_m``."""
    ratio = min(1.0, abs(load_n_m) / max_torque_n_m)
    return (math.pi - math.asin(ratio)) / (math.pi / 2.0)


@dataclass(frozen=True)
class CurvePoint:
    """Available torque ``torque_n_m`` at ``full_steps_per_s``."""

    full_steps_per_s: float
    torque_n_m: float


def available_torque_n_m(curve: Sequence[CurvePoint], full_steps_per_s: float) -> float:
    """The pull-out torque at a speed, linear between the curve's points; below
    the first point the first value holds, beyond the last the torque is 0
    (the curve says nothing there, so nothing is promised)."""
    return torque_at(curve)(full_steps_per_s)


def torque_at(curve: Sequence[CurvePoint]) -> Callable[[float], float]:
    """:func:`available_torque_n_m` of ``curve`` as a function of the speed,
    the curve sorted once: a run's torque margin asks it at every window."""
    pts = sorted(curve, key=lambda p: p.full_steps_per_s)
    speeds = [p.full_steps_per_s for p in pts]
    if not pts:
        return lambda full_steps_per_s: 0.0
    top = pts[-1].full_steps_per_s * (1 + 1e-9)

    def at(full_steps_per_s: float) -> float:
        s = abs(full_steps_per_s)
        if s > top:
            return 0.0
        if s <= speeds[0]:
            return pts[0].torque_n_m
        k = bisect.bisect_left(speeds, s)  # the first point at or above s
        if k == len(pts):
            return pts[-1].torque_n_m
        a, b = pts[k - 1], pts[k]
        u = (s - a.full_steps_per_s) / (b.full_steps_per_s - a.full_steps_per_s)
        return a.torque_n_m + u * (b.torque_n_m - a.torque_n_m)

    return at


def torque_margin_n_m(
    needs: Sequence[tuple[float, float]], curve: Sequence[CurvePoint], safety_factor: float = 1.0
) -> float:
    """min over ``needs`` of available / safety_factor - needed, for
    ``(full_steps_per_s, needed_torque_n_m)`` pairs."""
    return min(available_torque_n_m(curve, s) / safety_factor - abs(need) for s, need in needs)


# -- a move of a sampled run ----------------------------------------------------------
#
# The dynamic plant keeps one sample per scan and axis
# (:class:`runner.plant.records.RotorTrace`: position and command at the
# scan's end, the mean and peak lag and the position's extremes over its
# integration steps).  These measure one axis's move on such samples, with
# the definitions above: the peak lag and the overshoot from the per-scan
# extremes (so from every integration step), the settled error from the
# per-scan mean lags (a time average), the start settle from the rotor's
# position at each pulse of the first section (the record's ``at_steps``),
# so that the speeds are averaged over exactly one step period as in
# :func:`start_settle_s`.

#: After a move's last pulse the rotor is given this long to settle before
#: its error is read, unless the axis moves again sooner (s): the start-stop
#: test's settle time (characterize.START_SETTLE_S).
SETTLE_S = 0.05
#: The settled error is the mean lag over this window before the settle point (s).
SETTLED_WINDOW_S = 0.005


@dataclass(frozen=True)
class MoveSpan:
    """What one axis's pulses did in one move (times in s): the output left
    standstill at ``t_start``; its pulses ran from ``t_first`` to ``t_last``;
    ``t_next`` is the axis's next pulse after the move (inf: none);
    ``direction`` that of the last pulse (+1 / -1).  ``first_times`` and
    ``first_positions`` are the first section's pulses: their times and the
    rotor's position (full steps) at each, just before the drive stepped;
    ``step_full_steps`` is one pulse's step, signed."""

    t_start: float
    t_first: float
    t_last: float
    t_next: float
    direction: int
    first_times: tuple[float, ...]
    first_positions: tuple[float, ...]
    step_full_steps: float


def pulse_settle_s(
    times: Sequence[float], positions: Sequence[float], step: float, t_start: float, pulses: int = 1
) -> float | None:
    """:func:`start_settle_s` on the rotor's positions at the command's
    pulses: over ``pulses`` pulse periods the command moves ``pulses x step``,
    so the rotor's speed averaged over them is within 5 % of the command's
    when it moved within 5 % of that.  The time from ``t_start`` to the start
    of the first window from which on every window is within it; None if the
    last is not (or there is no whole window).

    The window is one full step (``pulses`` = microstepping): at full step
    that is one pulse period, the average over one command step period of
    :func:`start_settle_s`; with microsteps the rotor's advance per microstep
    is uneven with a period of one full step (the detent torque and the
    drive's current table), so a speed over one microstep never stays within
    5 %, while over a full step it does once the start has settled."""
    settled = None
    want = pulses * step
    for k in range(pulses, len(times)):
        if abs((positions[k] - positions[k - pulses]) - want) <= SETTLE_FRACTION * abs(want):
            if settled is None:
                settled = times[k - pulses]
        else:
            settled = None
    return None if settled is None else settled - t_start


@dataclass(frozen=True)
class SampledMove:
    """One axis of one move, measured on per-scan samples (full steps, s).
    ``steps_lost`` is the move's own loss in whole cycles: the settled error
    after it less the one before it, each rounded to a whole cycle (the error
    a loss leaves stays, so the next move does not count it again);
    ``settled_error_full_steps`` is the raw error after it, counted from
    power-up."""

    peak_lag_full_steps: float
    steps_lost: int
    settled_error_full_steps: float
    overshoot_full_steps: float
    start_settle_s: float | None
    min_torque_margin_n_m: float | None

    @property
    def lost(self) -> bool:
        return self.steps_lost != 0


def whole_cycles(error_full_steps: float) -> int:
    """An error rounded to whole electrical cycles (multiples of 4 full steps)."""
    return CYCLE_FULL_STEPS * round(error_full_steps / CYCLE_FULL_STEPS)


def _mean_lag(t: Sequence[float], lag_mean: Sequence[float], end: float) -> float:
    """The mean of the samples that end in (end - SETTLED_WINDOW_S, end]; the
    last sample at or before ``end`` when none does, the first when none is."""
    lo = bisect.bisect_right(t, end - SETTLED_WINDOW_S)
    hi = bisect.bisect_right(t, end)
    if hi > lo:
        return sum(lag_mean[lo:hi]) / (hi - lo)
    return lag_mean[max(0, min(hi, len(t)) - 1)]


class SampledTrace:
    """The scan-end samples of one axis as a :class:`codegen.motor.stepper.Trace`
    for the functions above (``t``, ``pos``, ``cmd``)."""

    def __init__(self, t: Sequence[float], trace) -> None:
        self.t, self.pos, self.cmd = t, trace.pos, trace.cmd


def deviation_at_x(
    xs: Sequence[float],
    ys: Sequence[float],
    center: tuple[float, float],
    radius: float,
    x_points: Sequence[float],
    start: int = 0,
) -> list[tuple[float, float]]:
    """Where a sampled path (positions in m, one sample per scan) first reaches
    each X of ``x_points`` from sample ``start`` on: both coordinates
    interpolated linearly to that instant within the sample interval, and the
    Y there less the circle's upper Y at that X (the paper's Table 8 check).
    Points the path never reaches are left out."""
    cx, cy = center
    out = []
    k = start
    for X in x_points:
        while k < len(xs) and xs[k] < X:
            k += 1
        if k >= len(xs):
            break
        if k > start and xs[k] != xs[k - 1]:
            u = (X - xs[k - 1]) / (xs[k] - xs[k - 1])
            x_at, y_at = xs[k - 1] + u * (xs[k] - xs[k - 1]), ys[k - 1] + u * (ys[k] - ys[k - 1])
        else:
            x_at, y_at = xs[k], ys[k]
        out.append((X, y_at - (cy + math.sqrt(max(radius * radius - (x_at - cx) ** 2, 0.0)))))
    return out


def sampled_move(
    t: Sequence[float], trace, span: MoveSpan, t_end: float, margin=None
) -> SampledMove:
    """Measure one axis of one move on the samples ``t`` (scan ends) and
    ``trace`` (a RotorTrace) up to ``t_end``, the samples' last time.
    ``margin(trace, t0, t1)``, when given, is the torque margin of the
    command over ``[t0, t1]`` (characterize.run_torque_margin_n_m), taken from
    the first pulse to the last: the jump start and the stop at the start-stop
    speed are the pull-in's question, not the pull-out curve's."""
    settle = min(span.t_last + SETTLE_S, span.t_next, t_end)
    before = _mean_lag(t, trace.lag_mean, span.t_first - 1e-12)
    after = _mean_lag(t, trace.lag_mean, settle)
    lo = bisect.bisect_left(t, span.t_first)
    hi = max(lo + 1, bisect.bisect_right(t, settle))
    peak = max(trace.lag_peak[lo:hi], default=0.0)
    target = trace.cmd[hi - 1]
    tail = range(bisect.bisect_left(t, span.t_last), hi)
    if span.direction > 0:
        over = max((trace.pos_max[i] - target for i in tail), default=0.0)
    else:
        over = max((target - trace.pos_min[i] for i in tail), default=0.0)
    settle_s = pulse_settle_s(
        span.first_times,
        span.first_positions,
        span.step_full_steps,
        span.t_start,
        max(1, round(1.0 / abs(span.step_full_steps))),
    )
    torque = (
        margin(SampledTrace(t, trace), span.t_first, span.t_last) if margin is not None else None
    )
    return SampledMove(
        peak, whole_cycles(after) - whole_cycles(before), after, max(0.0, over), settle_s, torque
    )
