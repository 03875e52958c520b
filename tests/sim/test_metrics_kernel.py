"""The run's metrics without numpy (runner/sim/metrics.py) and the C
path-deviation kernel (runner/csim/pathdev.c, declared by runner/csim/__init__.py, wrapped by
runner/sim/path_kernel.py).

The reference is a numpy implementation that expands every pulse; it is kept
below, in this file, and both the pure-Python metrics and the C kernel are
compared with it: every number
identical, except the path deviation's max and RMS, which may differ by
rounding (hypot against sqrt of the sum, numpy's pairwise mean against a
sequential sum) within 1e-12 m.  The C kernel and the pure-Python kernel must
agree bit for bit (==).
"""

from __future__ import annotations

import math
import random
import subprocess
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from codegen.table import AxisTable, MoveTable, Segment
from runner.csim import BURST, PackedBursts
from runner.plant.records import PulseTrainLog
from runner.sim import path_kernel
from runner.sim.metrics import (
    MOVE_NAMES,
    RECOVER_MOVE,
    AxisMetrics,
    MoveMetrics,
    MoveWindow,
    Reference,
    move_metrics,
    to_jsonable,
    totals,
)
from runner.sim.path_deviation import (
    TABLE8_X_M,
    Corridor,
    PlannedPath,
    _section_law,
    blended_deviation,
    first_reaching,
    path_deviation,
    path_distance,
    planned_path,
    segment_distance,
)
from runner.sim.pulse_accounting import AxisPulses, Span, first_pulse_period_s, table_start_stops

REPO = Path(__file__).resolve().parents[2]
PATH_TOLERANCE_M = 1e-12


# ---------------------------------------------------------------- the numpy reference (the former algorithm)


@dataclass
class RefAxis:
    times: np.ndarray
    steps: np.ndarray
    positions: np.ndarray  # positions[i] = after pulse i; length n + 1 with the start first
    starts: np.ndarray

    @classmethod
    def from_log(cls, log: PulseTrainLog, start_position: int) -> RefAxis:
        times, steps = log.pulse_times()
        positions = start_position + np.concatenate(([0], np.cumsum(steps)))
        return cls(times, steps, positions, np.asarray(log.starts, dtype=float))

    def index_range(self, t0, t1):
        return (
            int(np.searchsorted(self.times, t0, side="right")),
            int(np.searchsorted(self.times, t1, side="right")),
        )

    def position_at(self, t):
        return self.positions[np.searchsorted(self.times, t, side="right")]


def ref_section_timing(axis, i0, n_done, segments, durations, t_start):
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


def ref_path_deviation(x, y, ranges, circle, steps_per_m):
    (i0, i1), (j0, j1) = ranges
    t = np.concatenate((x.times[i0:i1], y.times[j0:j1]))
    if t.size == 0:
        return np.zeros(0)
    t.sort()
    xm = x.position_at(t) / steps_per_m
    ym = y.position_at(t) / steps_per_m
    cx, cy = circle.center
    return np.abs(np.hypot(xm - cx, ym - cy) - circle.radius)


def ref_table8(x, y, i0, i1, circle, steps_per_m):
    out = []
    xs = x.positions[i0 + 1 : i1 + 1] / steps_per_m
    for X in TABLE8_X_M:
        hit = np.nonzero(xs >= X - 0.5 / steps_per_m)[0]
        if hit.size == 0:
            continue
        k = i0 + int(hit[0])
        tk = x.times[k]
        x_sim = x.positions[k + 1] / steps_per_m
        y_sim = float(y.position_at(tk)) / steps_per_m
        cx, cy = circle.center
        y_plan = cy + math.sqrt(max(circle.radius**2 - (x_sim - cx) ** 2, 0.0))
        out.append((X, y_sim - y_plan))
    return out


def ref_move_metrics(windows, x_log, y_log, ref, t_run_end):
    x = RefAxis.from_log(x_log, ref.home_steps[0])
    y = RefAxis.from_log(y_log, ref.home_steps[1])
    nominal = list(ref.home_steps)
    out = []
    table8_done = False
    for n, w in enumerate(windows):
        table = ref.moves.get(w.move_id)
        if table is None:
            if w.move_id == RECOVER_MOVE:
                nominal = list(ref.home_steps)
            continue
        t_end = windows[n + 1].t_start_s if n + 1 < len(windows) else t_run_end
        t_end = max(t_end, w.t_end_s)
        axes, ranges = [], []
        first_start, last_pulse = math.inf, -math.inf
        for a in (x, y):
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
            drift, gap = ref_section_timing(a, i0, i1 - i0, segs, table.durations_s, t0)
            starts = int(np.count_nonzero((a.starts >= w.t_start_s - 1e-9) & (a.starts < t_end)))
            axes.append(
                AxisMetrics(
                    pulses=i1 - i0,
                    planned_pulses=planned,
                    endpoint_error=int(a.positions[i1]) - nominal[k],
                    target_error=(
                        int(a.positions[i1]) - ref.targets[w.move_id][k]
                        if ref.targets and w.move_id in ref.targets
                        else None
                    ),
                    starts=starts,
                    planned_starts=table_start_stops(segs),
                    max_drift_s=drift,
                    max_gap_ratio=gap,
                )
            )
        duration = (last_pulse - t0) if math.isfinite(last_pulse) else 0.0
        m = MoveMetrics(
            index=len(out),
            move_id=w.move_id,
            name=MOVE_NAMES[w.move_id],
            row=w.row,
            t_start_s=t0,
            duration_s=duration,
            planned_s=table.total_s,
            complete=complete,
            x=axes[0],
            y=axes[1],
        )
        circle = ref.circles.get(w.move_id)
        if circle is not None:
            d = ref_path_deviation(x, y, ranges, circle, ref.steps_per_m)
            if d.size:
                m.path_max_m = float(d.max())
                m.path_rms_m = float(np.sqrt(np.mean(d * d)))
            if w.move_id == 2 and not table8_done:
                m.table8 = ref_table8(x, y, *ranges[0], circle, ref.steps_per_m)
                table8_done = True
        out.append(m)
    return out


def ref_to_jsonable(obj):
    """The former to_jsonable, on dataclasses.asdict."""
    if hasattr(obj, "__dataclass_fields__"):
        obj = asdict(obj)
    if isinstance(obj, dict):
        return {str(k): ref_to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [ref_to_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


# ---------------------------------------------------------------- comparing


def assert_matches_reference(new: list[MoveMetrics], old: list[MoveMetrics]) -> None:
    """Every field identical, the path deviation within rounding."""
    assert len(new) == len(old)
    for a, b in zip(new, old):
        for name in vars(b):
            got, want = getattr(a, name), getattr(b, name)
            if name in ("path_max_m", "path_rms_m"):
                assert (got is None) == (want is None), (a.index, name)
                if want is not None:
                    assert abs(got - want) <= PATH_TOLERANCE_M, (a.index, name, got, want)
            else:
                assert got == want, (a.index, name, got, want)


@dataclass(frozen=True)
class Circle:
    """The duck type Reference.circles holds."""

    center: tuple[float, float]
    radius: float


# ---------------------------------------------------------------- synthetic runs

TICK = 1.0 / 4096  # a dyadic grid: pulse times on it are exact, so X and Y pulses tie


def synthetic_period(rng: random.Random, duration: float, pulses: int) -> float:
    """Mostly on the grid (ties between the axes), sometimes an arbitrary double."""
    nominal = duration / pulses
    if rng.random() < 0.6:
        return max(1, round(nominal / TICK)) * TICK
    return nominal * rng.uniform(0.9, 1.1)


def synthetic_table(rng: random.Random, name: str) -> MoveTable:
    sections = rng.randint(1, 5)
    shape = rng.choice(("constant", "ramp"))
    durations = tuple(rng.randint(8, 64) * TICK for _ in range(sections))
    axes = []
    for _ in "xy":
        segs = []
        for d in durations:
            pulses = rng.choice((0, 0, 1, 2, 3, 5, 8, 13))
            if pulses == 0:
                segs.append(Segment(0.0, 0.0, 0, True))
                continue
            hz = pulses / d
            start, end = (
                (hz, hz) if shape == "constant" else (rng.choice((0.0, hz * 0.5)), hz * 1.5)
            )
            segs.append(Segment(start, end, pulses, rng.random() < 0.7))
        axes.append(AxisTable(tuple(segs)))
    return MoveTable(name, shape, durations, axes[0], axes[1])


class AxisPlayer:
    """Plays sections of one axis into a burst log like an imperfect PLC:
    late starts, split bursts, lost pulses, moves cut short or overrun."""

    def __init__(self, rng: random.Random) -> None:
        self.rng = rng
        self.log = PulseTrainLog()
        self.last = -math.inf  # time of the latest pulse

    def burst(self, t_first: float, period: float, n: int, step: int) -> float:
        t_first = max(t_first, self.last if self.rng.random() < 0.1 else self.last + TICK)
        self.log.bursts.append([t_first, period, n, step])
        self.last = t_first + (n - 1) * period
        return self.last

    def play(self, t: float, table: MoveTable, segments) -> None:
        rng = self.rng
        if rng.random() < 0.9 and any(s.pulses for s in segments):
            self.log.starts.append(max(t, self.last))
        for d, seg in zip(table.durations_s, segments):
            n = seg.pulses + rng.choice((0, 0, 0, 0, -1, 1))
            if n > 0:
                period = synthetic_period(rng, d, max(seg.pulses, 1))
                step = 1 if seg.forward else -1
                first = t + rng.choice((0, 0, 1, 2)) * TICK + period
                lost = rng.randint(1, n) if rng.random() < 0.15 else 0
                split = rng.randint(1, n - 1) if n > 1 and rng.random() < 0.2 else 0
                if lost:
                    self.burst(first, period, lost, 0)
                    first, n = first + lost * period, n - lost
                if n and split and split < n:
                    end = self.burst(first, period, split, step)
                    first, n = end + period, n - split
                if n:
                    self.burst(first, period, n, step)
            t += d
            if rng.random() < 0.05:
                break  # the move was cut short


def _packed_log(log: PulseTrainLog) -> PulseTrainLog:
    packed = PackedBursts(b"".join(BURST.pack(*b) for b in log.bursts))
    return PulseTrainLog(packed, list(log.starts), list(log.switches))  # type: ignore[arg-type]


def synthetic_run(seed: int):
    """(windows, x_log, y_log, reference, t_end) of a made-up run with every
    kind of irregularity the metrics must handle."""
    rng = random.Random(seed)
    tables = {i: synthetic_table(rng, f"m{i}") for i in (1, 2, 3, 4, 5, 6)}
    spm = rng.choice((20000.0, 1000.0, 333.3))
    home = (rng.randint(-5, 50), rng.randint(-5, 50))
    circles = {
        i: Circle((rng.uniform(-0.01, 0.05), rng.uniform(-0.02, 0.02)), rng.uniform(0.0, 0.05))
        for i in (2, 3, 4, 5)
    }
    targets = (
        {i: (rng.randint(-5, 60), rng.randint(-5, 60)) for i in range(1, 7)}
        if rng.random() < 0.7
        else None
    )
    ref = Reference(
        tables,
        circles,
        spm,
        home,
        0.001,
        rng.choice((None, 3)),
        rng.choice((None, {"x": 2, "y": 1})),
        targets,
    )
    x, y = AxisPlayer(rng), AxisPlayer(rng)
    windows, t = [], rng.randint(0, 16) * TICK
    empty_axis = rng.choice((None, None, x, y))
    for row in range(rng.randint(0, 8)):
        move_id = rng.choice((1, 2, 2, 3, 4, 5, 6, RECOVER_MOVE, 9))
        table = tables.get(move_id)
        length = table.total_s + rng.randint(0, 40) * TICK if table else rng.randint(1, 40) * TICK
        windows.append(MoveWindow(move_id, t, t + length, row=row // 2))
        if table is not None:
            for player, axis_table in ((x, table.x), (y, table.y)):
                if player is not empty_axis and rng.random() < 0.9:
                    player.play(t, table, axis_table.segments)
        t += length + rng.randint(0, 8) * TICK
        if rng.random() < 0.3:
            t = max(t, x.last, y.last) + TICK
    t_end = max(t, x.last, y.last) + rng.choice((0.0, TICK, -TICK))
    return windows, x.log, y.log, ref, t_end


SEEDS = range(60)


@pytest.mark.parametrize("seed", SEEDS)
def test_synthetic_runs_match_the_numpy_reference(seed):
    windows, x_log, y_log, ref, t_end = synthetic_run(seed)
    new = move_metrics(windows, x_log, y_log, ref, t_end)
    old = ref_move_metrics(windows, x_log, y_log, ref, t_end)
    assert_matches_reference(new, old)
    assert to_jsonable(totals(new, ref)) == ref_to_jsonable(totals(new, ref))


@pytest.mark.parametrize("seed", SEEDS)
def test_metrics_of_packed_logs_equal_those_of_lists(seed):
    """The C gantry's logs hold its packed bursts (runner.csim.PackedBursts):
    every metric is the same as on the list the Python gantry gives."""
    windows, x_log, y_log, ref, t_end = synthetic_run(seed)
    kernels = (path_kernel.path_kernel(), path_kernel.blended_kernel())
    for kernel, blended in ((None, None), kernels):
        lists = move_metrics(windows, x_log, y_log, ref, t_end, kernel, blended)
        packs = move_metrics(
            windows, _packed_log(x_log), _packed_log(y_log), ref, t_end, kernel, blended
        )
        assert [asdict(m) for m in lists] == [asdict(m) for m in packs]
        assert asdict(totals(lists, ref)) == asdict(totals(packs, ref))


def test_synthetic_runs_cover_the_cases_they_are_meant_to():
    """The generator really produces ties, lost pulses, empty axes, one-axis
    arcs and incomplete moves (else the comparisons above prove little)."""
    seen = set()
    for seed in SEEDS:
        windows, x_log, y_log, ref, t_end = synthetic_run(seed)
        tx, _ = x_log.pulse_times()
        ty, _ = y_log.pulse_times()
        if np.intersect1d(tx, ty).size:
            seen.add("tie")
        if any(b[3] == 0 for b in x_log.bursts + y_log.bursts):
            seen.add("lost")
        if not x_log.bursts or not y_log.bursts:
            seen.add("empty axis")
        for m in move_metrics(windows, x_log, y_log, ref, t_end):
            if m.path_max_m is not None and (m.x.pulses == 0) != (m.y.pulses == 0):
                seen.add("one-axis arc")
            if not m.complete:
                seen.add("incomplete")
            if m.table8:
                seen.add("table8")
    assert seen == {"tie", "lost", "empty axis", "one-axis arc", "incomplete", "table8"}


def test_no_windows_and_empty_logs():
    _windows, _, _, ref, _ = synthetic_run(1)
    assert move_metrics([], PulseTrainLog(), PulseTrainLog(), ref, 1.0) == []
    arc = [MoveWindow(2, 0.0, 1.0)]
    new = move_metrics(arc, PulseTrainLog(), PulseTrainLog(), ref, 2.0)
    assert_matches_reference(new, ref_move_metrics(arc, PulseTrainLog(), PulseTrainLog(), ref, 2.0))
    assert new[0].path_max_m is None and new[0].table8 == []
    assert totals(new, ref).path_max_m is None


# ---------------------------------------------------------------- the burst index

TIMES = st.integers(1, 40)  # in ticks


@st.composite
def burst_logs(draw, max_bursts=12):
    """A burst log in time order; periods on the grid or arbitrary, ties within the log allowed."""
    log = PulseTrainLog()
    t = draw(st.integers(0, 20)) * TICK
    for _ in range(draw(st.integers(0, max_bursts))):
        grid = draw(st.booleans())
        period = draw(TIMES) * TICK if grid else draw(st.floats(1e-4, 0.02))
        n = draw(st.integers(0, 9))  # 0: an empty burst, which the pulse output never writes
        step = draw(st.sampled_from((1, -1, 0)))
        log.bursts.append([t, period, n, step])
        t = t + max(n - 1, 0) * period + draw(st.integers(0, 30)) * TICK  # 0: the next burst ties
    return log


@settings(max_examples=150, deadline=None)
@given(burst_logs(), st.integers(-50, 50), st.data())
@pytest.mark.slow
def test_index_equals_the_expanded_pulses(log, start, data):
    times, steps = log.pulse_times()
    positions = start + np.concatenate(([0], np.cumsum(steps)))
    a = AxisPulses.from_log(log, start)
    assert a.total == times.size
    assert [a.time(i) for i in range(a.total)] == times.tolist()  # bit-identical times
    assert [a.position(k) for k in range(a.total + 1)] == positions.tolist()
    probes = list(times) + [t + d for t in times[:5] for d in (-1e-12, 1e-12, -TICK / 2)]
    probes += [data.draw(st.floats(-1.0, 2.0)) for _ in range(5)]
    for t in probes:
        assert a.count_through(t) == int(np.searchsorted(times, t, side="right")), t


@settings(max_examples=150, deadline=None)
@given(burst_logs(), st.integers(-20, 20), st.data())
@pytest.mark.slow
def test_first_reaching_equals_a_scan_of_every_pulse(log, start, data):
    _, steps = log.pulse_times()
    positions = start + np.concatenate(([0], np.cumsum(steps)))
    a = AxisPulses.from_log(log, start)
    i0 = data.draw(st.integers(0, a.total))
    i1 = data.draw(st.integers(i0, a.total))
    spm = data.draw(st.sampled_from((1.0, 3.0, 0.7)))
    # half-steps around the reachable positions: hits, misses and exact equality
    thresholds = data.draw(
        st.lists(st.integers(-60, 60).map(lambda h: h / 2), min_size=1, max_size=6)
    )
    want = [
        next((k for k in range(i0, i1) if positions[k + 1] / spm >= thr), None)
        for thr in thresholds
    ]
    assert first_reaching(a, i0, i1, thresholds, spm) == want


# ---------------------------------------------------------------- the kernels


@pytest.fixture(scope="module")
def c_kernel(csim_lib):
    """The C kernel of runner/csim's library (gcc only, no matiec needed)."""
    return path_kernel.path_kernel()


@st.composite
def kernel_cases(draw):
    x_log, y_log = draw(burst_logs()), draw(burst_logs())
    x0, y0 = draw(st.integers(-40, 40)), draw(st.integers(-40, 40))
    x, y = AxisPulses.from_log(x_log, x0), AxisPulses.from_log(y_log, y0)
    # one time window, as move_metrics cuts it, so the spans overlap in time
    lo = draw(st.integers(-5, 400)) * TICK
    hi = lo + draw(st.integers(0, 400)) * TICK
    ranges = (x.index_range(lo, hi), y.index_range(lo, hi))
    circle = (
        draw(st.floats(-0.01, 0.05)),
        draw(st.floats(-0.01, 0.05)),
        draw(st.floats(0.0, 0.05)),
    )
    spm = draw(st.sampled_from((20000.0, 1000.0, 333.3)))
    return x_log, y_log, (x0, y0), x, y, ranges, circle, spm


@settings(max_examples=200, deadline=None)
@given(kernel_cases())
@pytest.mark.slow
def test_python_kernel_matches_numpy_reference(case):
    x_log, y_log, (x0, y0), x, y, ranges, circle, spm = case
    xs, ys = x.span(*ranges[0]), y.span(*ranges[1])
    d = ref_path_deviation(
        RefAxis.from_log(x_log, x0),
        RefAxis.from_log(y_log, y0),
        ranges,
        Circle(circle[:2], circle[2]),
        spm,
    )
    assert xs.count + ys.count == d.size
    largest, total = path_deviation(x, xs, y, ys, circle, spm)
    if d.size:
        assert abs(largest - float(d.max())) <= PATH_TOLERANCE_M
        assert abs(math.sqrt(total / d.size) - float(np.sqrt(np.mean(d * d)))) <= PATH_TOLERANCE_M
    else:
        assert (largest, total) == (0.0, 0.0)


@settings(max_examples=300, deadline=None)
@given(kernel_cases())
@pytest.mark.slow
def test_c_kernel_equals_python_kernel_bit_for_bit(c_kernel, case):
    _, _, _, x, y, ranges, circle, spm = case
    xs, ys = x.span(*ranges[0]), y.span(*ranges[1])
    assert c_kernel(x, xs, y, ys, circle, spm) == path_deviation(x, xs, y, ys, circle, spm)


def test_vertices_at_one_instant_all_see_every_pulse_of_it():
    """An X and a Y pulse at the same time are two vertices, both at the
    position after both pulses (the definition's rule 2), counted twice."""
    x = AxisPulses.from_log(PulseTrainLog([[1.0, 1.0, 1, 1]]), 0)
    y = AxisPulses.from_log(PulseTrainLog([[1.0, 1.0, 1, 1]]), 0)
    largest, total = path_deviation(x, x.span(0, 1), y, y.span(0, 1), (0.0, 0.0, 0.0), 1.0)
    assert largest == math.sqrt(2.0) and total == 2 * (math.sqrt(2.0) ** 2)


@pytest.mark.parametrize("seed", range(0, 60, 3))
def test_c_kernel_in_move_metrics_equals_python(c_kernel, seed):
    windows, x_log, y_log, ref, t_end = synthetic_run(seed)
    assert move_metrics(windows, x_log, y_log, ref, t_end, path_kernel=c_kernel) == move_metrics(
        windows, x_log, y_log, ref, t_end
    )


def test_c_kernel_refuses_a_span_outside_its_log(c_kernel):
    x = AxisPulses.from_log(PulseTrainLog([[1.0, 0.5, 3, 1]]), 0)
    bad = Span(0, 1, 3, 0)  # three pulses from the second: one too many
    with pytest.raises(RuntimeError, match="outside its burst log"):
        c_kernel(x, bad, x, x.span(3, 3), (0.0, 0.0, 1.0), 1.0)


# ---------------------------------------------------------------- the blended kernel


@pytest.fixture(scope="module")
def c_blended(csim_lib):
    return path_kernel.blended_kernel()


@st.composite
def out_tables(draw):
    """An out move's table shape: X waits (zero-pulse sections), then moves
    forwards; Y moves either way; ramps of any positive frequencies."""
    n = draw(st.integers(1, 7))
    wait = draw(st.integers(0, n - 1))
    durations, xs, ys = [], [], []
    for k in range(n):
        d = draw(st.floats(0.002, 0.5))
        px = 0 if k < wait else draw(st.integers(0, 60))
        py = draw(st.integers(0, 60))
        f = [draw(st.floats(1.0, 3000.0)) for _ in range(4)]
        durations.append(d)
        xs.append(Segment(f[0], f[1], px, True))
        ys.append(Segment(f[2], f[3], py, draw(st.booleans())))
    return MoveTable("arc1", "ramp", tuple(durations), AxisTable(tuple(xs)), AxisTable(tuple(ys)))


def brute_distance(path: PlannedPath, x: float, y: float) -> float:
    return min(segment_distance(path, i, x, y) for i in range(path.segments))


@st.composite
def blended_cases(draw):
    table = draw(out_tables())
    spm = draw(st.sampled_from((20000.0, 1000.0, 333.3)))
    path = planned_path(table, (0, 0), spm, draw(st.sampled_from((0.001, 0.01, 0.3))))
    x_log, y_log = draw(burst_logs()), draw(burst_logs())
    x0, y0 = draw(st.integers(-10, 10)), draw(st.integers(-10, 40))
    x, y = AxisPulses.from_log(x_log, x0), AxisPulses.from_log(y_log, y0)
    lo = draw(st.integers(-5, 400)) * TICK
    hi = lo + draw(st.integers(0, 400)) * TICK
    ranges = (x.index_range(lo, hi), y.index_range(lo, hi))
    mouth = draw(st.integers(-5, 30))
    corridor = Corridor(mouth, mouth + draw(st.integers(0, 20)), draw(st.integers(-2, 2)))
    return x_log, y_log, (x0, y0), x, y, ranges, path, corridor, spm


@settings(max_examples=200, deadline=None)
@given(out_tables(), st.sampled_from((20000.0, 1000.0)), st.data())
@pytest.mark.slow
def test_planned_path_passes_every_boundary_and_is_searched_exactly(table, spm, data):
    path = planned_path(table, (0, 0), spm)
    assert all(a <= b for a, b in zip(path.lo, path.lo[1:]))
    assert all(a <= b for a, b in zip(path.hi, path.hi[1:]))
    # every whole-pulse boundary of the table lies on the path
    px = py = 0
    for sx, sy in zip(table.x.segments, table.y.segments):
        px, py = px + sx.signed_pulses, py + sy.signed_pulses
        assert path_distance(path, px / spm, py / spm) <= 1e-15
    for _ in range(20):
        x = data.draw(st.floats(-0.01, 0.4))
        y = data.draw(st.floats(-0.3, 0.3))
        assert path_distance(path, x, y) == brute_distance(path, x, y)


def rule5_path(table: MoveTable, start, spm: float, sample_s: float) -> PlannedPath:
    """Rule 5 point by point (the planned path's plain form): every sample
    of every section through _section_law, then the segments between them,
    a run at one X as one vertical segment."""
    px, py = float(start[0]), float(start[1])
    points = [(px / spm, py / spm)]
    for dur, sx, sy in zip(table.durations_s, table.x.segments, table.y.segments):
        m = max(1, math.ceil(dur / sample_s - 1e-9))
        kx, ky = (1.0 if sx.forward else -1.0), (1.0 if sy.forward else -1.0)
        for j in range(1, m + 1):
            u = j / m
            points.append(
                ((px + kx * _section_law(sx, u)) / spm, (py + ky * _section_law(sy, u)) / spm)
            )
        px += sx.signed_pulses
        py += sy.signed_pulses
    segs = []
    i = 0
    while i < len(points) - 1:
        if points[i + 1][0] == points[i][0]:
            j = i + 1
            while j + 1 < len(points) and points[j + 1][0] == points[i][0]:
                j += 1
            run = [p[1] for p in points[i : j + 1]]
            segs.append((points[i][0], min(run), points[i][0], max(run)))
            i = j
        else:
            segs.append((*points[i], *points[i + 1]))
            i += 1
    ax, ay, bx, by = (tuple(v) for v in zip(*segs))
    lo = tuple(min(a, b) for a, b in zip(ax, bx))
    hi = tuple(max(a, b) for a, b in zip(ax, bx))
    return PlannedPath(ax, ay, bx, by, lo, hi)


@settings(max_examples=200, deadline=None)
@given(
    out_tables(),
    st.sampled_from((20000.0, 1000.0, 333.3)),
    st.tuples(st.integers(-50, 50), st.integers(-50, 50)),
    st.sampled_from((0.001, 0.01, 0.3)),
)
def test_planned_path_has_the_doubles_of_rule_5_point_by_point(table, spm, start, sample_s):
    assert planned_path(table, start, spm, sample_s) == rule5_path(table, start, spm, sample_s)


def test_planned_path_refuses_an_x_that_goes_back():
    back = MoveTable(
        "arc1_return",
        "ramp",
        (0.1, 0.1),
        AxisTable((Segment(100.0, 100.0, 10, True), Segment(100.0, 100.0, 5, False))),
        AxisTable((Segment(100.0, 100.0, 10, True), Segment(100.0, 100.0, 10, True))),
    )
    with pytest.raises(ValueError, match="goes back"):
        planned_path(back, (0, 0), 1000.0)


@settings(max_examples=200, deadline=None)
@given(blended_cases())
@pytest.mark.slow
def test_blended_kernel_matches_a_numpy_reference(case):
    x_log, y_log, (x0, y0), x, y, ranges, path, corridor, spm = case
    rx, ry = RefAxis.from_log(x_log, x0), RefAxis.from_log(y_log, y0)
    (i0, i1), (j0, j1) = ranges
    t = np.sort(np.concatenate((rx.times[i0:i1], ry.times[j0:j1])))
    xs, ys = x.span(*ranges[0]), y.span(*ranges[1])
    if t.size == 0:
        with pytest.raises(ValueError, match="without vertices"):
            blended_deviation(x, xs, y, ys, path, corridor, spm)
        return
    px, py = rx.position_at(t), ry.position_at(t)
    d = np.array([brute_distance(path, a / spm, b / spm) for a, b in zip(px, py)])
    clearance = np.where(
        px != corridor.column_steps,
        np.minimum(py - corridor.mouth_steps, corridor.apex_steps - py),
        corridor.apex_steps - py,
    )
    largest, total, least = blended_deviation(x, xs, y, ys, path, corridor, spm)
    assert largest == float(d.max()) and least == int(clearance.min())
    assert abs(math.sqrt(total / d.size) - float(np.sqrt(np.mean(d * d)))) <= PATH_TOLERANCE_M


@settings(max_examples=300, deadline=None)
@given(blended_cases())
@pytest.mark.slow
def test_blended_c_kernel_equals_python_bit_for_bit(c_blended, case):
    _, _, _, x, y, ranges, path, corridor, spm = case
    xs, ys = x.span(*ranges[0]), y.span(*ranges[1])
    if xs.count + ys.count == 0:
        with pytest.raises(RuntimeError, match="empty"):
            c_blended(x, xs, y, ys, path, corridor, spm)
        return
    assert c_blended(x, xs, y, ys, path, corridor, spm) == blended_deviation(
        x, xs, y, ys, path, corridor, spm
    )


@pytest.mark.slow
def test_blended_real_run_c_kernels_equal_python(tmp_path):
    """A blended run (engine): its trips measured by both kernels alike."""
    from codegen.config import config_with, load_config
    from runner.sim import run as sim

    config = config_with(load_config(None), method="blended")
    result = sim.simulate(
        config, sim.SimOptions(rows=2, backend="engine", build_dir=tmp_path / "b")
    )
    python = sim.measure(
        result.backend,
        result.rows,
        result.scan_time_s,
        result.record,
        sim.metrics_reference(sim.sim_plan_for(config)),
    )
    assert path_kernel.blended_kernel() is not None, "runner/csim cannot be built here"
    assert to_jsonable(python.moves) == to_jsonable(result.moves)
    assert to_jsonable(python.totals) == to_jsonable(result.totals)
    assert all(
        m.path_max_m > 0 and m.corridor_m == 0.0 for m in python.moves if m.move_id in (2, 3, 4, 5)
    )


# ---------------------------------------------------------------- imports and JSON


def test_metrics_import_neither_numpy_nor_the_planner():
    code = """
import sys
from runner.sim import metrics
from runner.sim import path_kernel
from runner.plant.records import PulseTrainLog
from codegen.table import AxisTable, MoveTable, Segment
seg = AxisTable((Segment(100.0, 100.0, 2, True),))
table = MoveTable("arc1", "constant", (0.02,), seg, seg)
class C:
    center, radius = (0.0, 0.0), 0.001
ref = metrics.Reference({2: table}, {2: C()}, 1000.0, (0, 0), 0.001)
log = PulseTrainLog([[0.01, 0.01, 2, 1]], [0.0])
moves = metrics.move_metrics([metrics.MoveWindow(2, 0.0, 0.03)], log, log, ref, 0.05)
metrics.to_jsonable([moves, metrics.totals(moves, ref)])
assert moves[0].path_max_m is not None
loaded = sorted(m for m in sys.modules if m == "numpy" or m.startswith(("numpy.", "codegen")))
print(" ".join(loaded))
"""
    done = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    # the C bindings bring the caches, the compiler helper and the stepper's C
    # mirrors (codegen/motor/csim) along; never numpy, the planner or the model
    assert done.stdout.split() == [
        "codegen",
        "codegen.cache",
        "codegen.cc",
        "codegen.errors",
        "codegen.motor",
        "codegen.motor.csim",
        "codegen.numbers",
        "codegen.table",
    ]


def test_to_jsonable_equals_the_asdict_walk():
    windows, x_log, y_log, ref, t_end = synthetic_run(7)
    moves = move_metrics(windows, x_log, y_log, ref, t_end)
    value = {
        "moves": moves,
        "totals": totals(moves, ref),
        "odd": (math.inf, np.float64(2.5), np.int64(3)),
        3: [math.nan, None, "s"],
    }
    assert to_jsonable(value) == ref_to_jsonable(value)
    assert type(to_jsonable(np.float64(2.5))) is float


# ---------------------------------------------------------------- real runs on the matiec backend


@pytest.fixture(scope="module", params=["constant", "ramp"])
def real_run(request, matiec, tmp_path_factory):
    """A 1-row run of the exact tables (the arcs' Table 8 points; the blended
    move's run is below) on the matiec backend, with the inputs move_metrics got."""
    from codegen.config import config_with, load_config
    from runner.backends import select_backend
    from runner.sim import run as sim

    config = config_with(load_config(None), method="exact")
    if request.param == "ramp":
        config = config_with(config, shape="ramp")
    seen = {}
    real = sim.move_metrics

    def spy(windows, x_log, y_log, ref, t_run_end, *args, **kwargs):
        seen.update(args=(windows, x_log, y_log, ref, t_run_end))
        return real(windows, x_log, y_log, ref, t_run_end, *args, **kwargs)

    backend = select_backend("matiec")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sim, "move_metrics", spy)
        result = sim.simulate(
            config,
            sim.SimOptions(rows=1, backend="matiec", build_dir=tmp_path_factory.mktemp("b")),
            backend=backend,
        )
    assert result.record.stop_reason == "done"
    return result, seen["args"], backend


def test_real_logs_are_in_time_order(real_run):
    """The index's bisections assume it (module docstring)."""
    result, _, _ = real_run
    for axis in (result.gantry.x, result.gantry.y):
        times, _ = axis.log.pulse_times()
        assert times.size > 1000 and bool(np.all(np.diff(times) >= 0))
        assert axis.log.starts == sorted(axis.log.starts)


def test_real_run_matches_the_numpy_reference(real_run):
    result, args, _ = real_run
    new = move_metrics(*args)
    assert_matches_reference(new, ref_move_metrics(*args))
    assert new == result.moves  # what simulate reported, whichever kernel it used
    arcs = [m for m in new if m.path_max_m is not None]
    arc1 = next(m for m in new if m.name == "arc1")
    assert len(arcs) == 2 and len(arc1.table8) == len(TABLE8_X_M)


def test_real_run_c_kernel_equals_python_kernel(real_run):
    _, args, _backend = real_run
    kernel = path_kernel.path_kernel()
    assert kernel is not None, "runner/csim cannot be built here"
    with_c = move_metrics(*args, path_kernel=kernel)
    assert with_c == move_metrics(*args)
    assert all(m.path_max_m > 0 for m in with_c if m.path_max_m is not None)
