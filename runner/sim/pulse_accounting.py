"""Pulse accounting: the pulses of an axis numbered through their bursts,
and what a table predicts of them (sections, start-stops, first periods).

Pulses are never expanded: a full tray holds ~144k of them in under a
thousand bursts (constant shape) or ~87k (ramp: about one burst per scan).
:class:`AxisPulses` numbers the pulses of an axis through its bursts
(cumulative counts + bisection).  Pulse ``i`` of a burst ``[t_first, period,
n, step]`` is at ``t_first + i * period``, the same IEEE operations as
:meth:`runner.plant.records.PulseTrainLog.pulse_times`, so every time is bit-identical
to the expanded array.  The logs are in time order (the pulse output appends
them as it emits), which the bisections rely on.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Iterator
from dataclasses import dataclass, field
from itertools import accumulate
from operator import itemgetter, mul

from codegen.table import moving_runs
from runner.plant.records import PulseTrainLog


@dataclass(frozen=True)
class Span:
    """Consecutive pulses of one axis, located in its burst log."""

    burst: int  # burst holding the first pulse (len(bursts) when the span is empty at the end)
    offset: int  # index of the first pulse within that burst
    count: int  # pulses in the span
    position: int  # carriage position (steps) before the first pulse


class AxisPulses:
    """The pulses of one axis, numbered ``0 .. total - 1`` in log (= time) order,
    indexed through the bursts without expanding them.

    ``cum[b]`` pulses precede burst ``b`` and the carriage stands at ``pos[b]``
    before it; both lists have one entry more than there are bursts.
    ``firsts`` and ``steps`` are the bursts' first times and steps.  (For
    the C gantry's packed log ``cum`` and ``pos`` are int64 arrays, summed in
    C, :meth:`runner.csim.PackedBursts.sums`: indexed and bisected alike.)
    ``scratch`` is room for a kernel to keep what it derived from the bursts
    (runner.sim.path_kernel keeps their packed C copy there), so it is built once per
    run, not once per move.
    """

    __slots__ = ("bursts", "cum", "firsts", "pos", "scratch", "starts", "steps")

    def __init__(self, bursts: list[list], starts: list[float], start_position: int) -> None:
        self.bursts = bursts
        self.starts = starts
        sums = getattr(bursts, "sums", None)
        if sums is not None:  # runner.csim.PackedBursts: columns, and the sums in C
            column = bursts.column  # type: ignore[attr-defined]  # PackedBursts has it
            self.firsts, self.steps = column(0), column(3)
            self.cum, self.pos = sums(start_position)
        else:
            self.firsts = list(map(itemgetter(0), bursts))
            counts = list(map(itemgetter(2), bursts))
            self.steps = list(map(itemgetter(3), bursts))
            self.cum = list(accumulate(counts, initial=0))
            self.pos = list(accumulate(map(mul, counts, self.steps), initial=start_position))
        self.scratch: dict = {}

    @classmethod
    def from_log(cls, log: PulseTrainLog, start_position: int) -> AxisPulses:
        """The index of ``log``; that of a finished log (the C plant's, its
        bursts C's packed records, :class:`runner.csim.PackedBursts`) is built
        once and kept with the log, for the move metrics, the blended totals
        and the motor metrics alike."""
        if getattr(log.bursts, "packed", None) is None:  # a list that may still grow
            return cls(log.bursts, log.starts, start_position)
        key = ("AxisPulses", start_position)
        index = log.derived.get(key)
        if index is None:
            index = log.derived[key] = cls(log.bursts, log.starts, start_position)
        return index

    @property
    def total(self) -> int:
        return self.cum[-1]

    def count_through(self, t: float) -> int:
        """Pulses with time <= t (numpy's ``searchsorted(times, t, "right")``)."""
        b = bisect_right(self.firsts, t) - 1
        if b < 0:
            return 0
        t_first, period, n, _ = self.bursts[b]
        # estimate by division, then settle on the exact products the times are made of
        j = min(n, int((t - t_first) / period) + 1)
        while j > 0 and t_first + (j - 1) * period > t:
            j -= 1
        while j < n and t_first + j * period <= t:
            j += 1
        return self.cum[b] + j

    def index_range(self, t0: float, t1: float) -> tuple[int, int]:
        """Pulses with t0 < t <= t1, as [first, end) pulse numbers."""
        return self.count_through(t0), self.count_through(t1)

    def time(self, i: int) -> float:
        """Time of pulse ``i`` (0 <= i < total)."""
        b = bisect_right(self.cum, i) - 1
        burst = self.bursts[b]
        return burst[0] + (i - self.cum[b]) * burst[1]

    def position(self, k: int) -> int:
        """Carriage position after the first ``k`` pulses (0 <= k <= total)."""
        b = bisect_right(self.cum, k) - 1
        if b >= len(self.bursts):
            return self.pos[-1]
        return self.pos[b] + (k - self.cum[b]) * self.steps[b]

    def position_at(self, t: float) -> int:
        """Carriage position after every pulse with time <= t."""
        return self.position(self.count_through(t))

    def span(self, i0: int, i1: int) -> Span:
        """Pulses ``i0 .. i1 - 1`` located in the bursts."""
        b = bisect_right(self.cum, i0) - 1
        return Span(b, i0 - self.cum[b], i1 - i0, self.position(i0))

    def starts_between(self, t0: float, t1: float) -> list[float]:
        """The standstill -> running times with t0 <= t < t1."""
        return self.starts[bisect_left(self.starts, t0) : bisect_left(self.starts, t1)]

    def starts_in(self, t0: float, t1: float) -> tuple[int, float | None]:
        """(number, first) of the standstill -> running times with t0 <= t < t1."""
        lo, hi = bisect_left(self.starts, t0), bisect_left(self.starts, t1)
        return (hi - lo, self.starts[lo]) if hi > lo else (0, None)

    def lowest(self, t0: float, t1: float) -> int:
        """The lowest position the carriage held from ``t0`` to ``t1``: where
        it stood at ``t0`` and after each pulse up to ``t1``."""
        i0, i1 = self.count_through(t0), self.count_through(t1)
        low = self.position(i0)
        k = i0
        while k < i1:
            b = bisect_right(self.cum, k) - 1
            take = min(self.cum[b + 1], i1) - k
            if take <= 0:
                break
            step = self.steps[b]
            before = self.pos[b] + (k - self.cum[b]) * step
            low = min(low, before + step, before + take * step)  # a burst moves one way
            k += take
        return low

    def pulses(self, span: Span) -> Iterator[tuple[float, int]]:
        """(time, step) of every pulse of ``span``, in order."""
        b, j, left = span.burst, span.offset, span.count
        while left > 0:
            t_first, period, n, step = self.bursts[b]
            take = min(n - j, left)
            for i in range(j, j + take):
                yield t_first + i * period, step
            left -= take
            b, j = b + 1, 0


# ---------------------------------------------------------------- what a table predicts


def table_start_stops(segments) -> int:
    """Start-stops a table predicts for one axis: runs of non-zero sections."""
    return len(moving_runs(segments))


@dataclass(frozen=True)
class AxisPlan:
    """What one axis of one table predicts, derived once per run (a tray
    plays the same six tables over and over)."""

    segments: tuple
    durations: tuple[float, ...]
    boundaries: tuple[float, ...]  # planned section ends from the move start
    planned_pulses: int
    start_stops: int
    signed_total: int
    #: section -> first-pulse period of the section after it, filled on first
    #: use (as before: a section no run reaches is never evaluated)
    periods: dict = field(default_factory=dict, compare=False)

    @classmethod
    def of(cls, axis_table, durations) -> AxisPlan:
        segs = tuple(axis_table.segments)
        return cls(
            segs,
            tuple(durations),
            tuple(accumulate(durations)),
            sum(s.pulses for s in segs),
            table_start_stops(segs),
            axis_table.signed_total,
        )

    def next_period(self, k: int) -> float:
        period = self.periods.get(k)
        if period is None:
            nxt = self.segments[k + 1]
            period = self.periods[k] = first_pulse_period_s(
                nxt.start_hz, nxt.end_hz, self.durations[k + 1]
            )
        return period


def section_timing(
    axis: AxisPulses, i0: int, n_done: int, plan: AxisPlan, t_start: float
) -> tuple[float, float]:
    """Largest |drift| at section ends and largest gap ratio at section changes."""
    time = axis.time
    segments, last_section = plan.segments, len(plan.segments) - 1
    max_drift, max_gap = 0.0, 0.0
    count = 0
    for k, boundary in enumerate(plan.boundaries):
        pulses = segments[k].pulses
        if pulses == 0:
            continue
        count += pulses
        if count > n_done:
            break
        last = time(i0 + count - 1)
        drift = abs(last - (t_start + boundary))
        if drift > max_drift:
            max_drift = drift
        if k < last_section and segments[k + 1].pulses > 0 and count < n_done:
            gap = (time(i0 + count) - last) / plan.next_period(k)
            if gap > max_gap:
                max_gap = gap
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
    if disc <= 0.0:  # the ramp slows to a stop before a whole pulse
        return duration_s
    # the smaller positive root, written to avoid cancellation when slope is small
    return 2.0 / (start_hz + math.sqrt(disc))
