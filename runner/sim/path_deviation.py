"""Path deviation: the simulated staircase path against the planned one.

The vertices are the pulses of both axes (:mod:`runner.sim.pulse_accounting`);
an arc is measured against its planned circle, a blended move against its
planned path and corridor, and trajectory 1 at the paper's Table 8 check
points.

Path deviation, defined once.  The pure-Python :func:`path_deviation` is the
reference; ``runner/csim/pathdev.c`` (wrapped by :mod:`runner.sim.path_kernel`)
follows it operation for operation and must give the same doubles:

1. The vertices of a move are every pulse of X in the move's X range and every
   pulse of Y in its Y range, in time order, duplicates kept.  Both ranges are
   the pulses of one time window, so every pulse before a range is earlier than
   every vertex and every pulse after it later.
2. At a vertex of time ``t`` each axis stands where all of its pulses with time
   ``<= t`` have left it.  Every vertex at one instant therefore has the same
   position and the same distance; both implementations take the earliest
   pulse, X first on a tie, then every other pulse of X and then of Y at that
   same instant, and count that distance once per pulse taken.
3. ``x_m = x_steps / steps_per_m`` (likewise ``y_m``), ``dx = x_m - cx``,
   ``dy = y_m - cy``, ``d = |sqrt(dx*dx + dy*dy) - r|``: the square root of the
   sum, not ``hypot``, whose rounding differs between C libraries and Python.
4. ``max`` is the largest ``d`` (0.0 to start with; ``d >= 0``); ``sum`` adds
   ``d*d`` once per vertex, one addition at a time in vertex order; the RMS is
   ``sqrt(sum / vertices)``.

A blended move's planned path and corridor, defined once.  Its reference is
implemented twice too: :func:`blended_deviation` here and
``pa_blended_deviation`` in ``runner/csim/pathdev.c``, equal doubles.

5. The planned path (:func:`planned_path`) is the out table's path: from the
   pick point, each section moves each axis along the position law the PLC
   plays, ``n(u) = P u (2 Fs + (Fe - Fs) u) / (Fs + Fe)`` at ``u = t / D``
   (``P`` pulses, ``D`` the duration, ``n(1) = P`` exactly, so it passes every
   whole-pulse boundary of the table), sampled every :data:`PATH_SAMPLE_S` of
   each section, in metres (steps / steps_per_m), joined by straight lines.
   A run of samples of one X (the pick column, where X waits while Y lifts)
   is one vertical segment from its lowest to its highest Y.  The return
   plays the same table reversed, so its planned path is the same set.  The
   segments are in the order of X, which never falls along an out move: each
   segment's ``lo``/``hi`` (its least and largest X) are non-decreasing.
6. ``d`` of a vertex (rules 1-2 above) is its distance from the nearest
   segment: for segment ``a -> b``, ``t = ((p - a) . (b - a)) / |b - a|^2``
   (0 for a point segment) clamped to 0..1, ``d = sqrt(ex*ex + ey*ey)`` of
   ``e = p - (a + t (b - a))``, written out per coordinate.  The nearest
   segment is searched from the first segment with ``hi >= x`` upwards while
   ``lo <= x + best``, then downwards while ``hi >= x - best`` (any other
   segment lies further than ``best`` in X alone); ``max``, ``sum`` and the
   RMS as in rule 4.
7. The corridor clearance of a vertex, in whole steps from the pick point
   (the tray mouth is home's height ``m``, the apex ``a = m +`` the arc
   rise): ``a - y`` in the pick column (``x = 0``: below the mouth is where
   the seedling rises out of its cell), ``min(y - m, a - y)`` off it.  A
   negative clearance is a violation, by that many steps into the forbidden
   region: X off the pick column while Y is below the mouth (X moving below
   the mouth puts it off the column at its first or last pulse), or Y above
   the apex.  A move's clearance is its least vertex's.  Whole steps, so the
   resolution is one step (1 / steps_per_m: 0.05 mm at full step); a drop
   point lies at the mouth height, so a blended move's clearance is 0 at
   best.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from operator import gt

from codegen.table import MoveTable
from runner.sim.pulse_accounting import AxisPulses, Span

#: Sampling of a blended move's planned path (rule 5), seconds.
PATH_SAMPLE_S = 0.001

#: The paper's Table 8 check points: X along trajectory 1, metres from the pick
#: point (codegen.paper.numbers.TABLE8_X as printed; a run does not load the
#: paper's numbers, a test holds the two equal).
TABLE8_X_M = (0.023, 0.046, 0.0575, 0.069, 0.092)


@dataclass(frozen=True)
class Corridor:
    """A blended move's corridor in whole steps from the pick point (rule 7)."""

    mouth_steps: int  # the tray mouth: home's height
    apex_steps: int  # the mouth plus the arc rise
    column_steps: int = 0  # the pick column's X


@dataclass(frozen=True)
class PlannedPath:
    """A blended move's planned path (rule 5): line segments ``a -> b`` in
    world metres, in X order (``lo``, ``hi``: each one's least and largest X,
    both non-decreasing)."""

    ax: tuple[float, ...]
    ay: tuple[float, ...]
    bx: tuple[float, ...]
    by: tuple[float, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]

    @property
    def segments(self) -> int:
        return len(self.ax)


# ---------------------------------------------------------------- path deviation

#: ``kernel(x, x_span, y, y_span, (cx, cy, r), steps_per_m) -> (max_m, sum_sq_m2)``
#: over the vertices of the two spans (module docstring, "Path deviation").
PathKernel = Callable[
    [AxisPulses, Span, AxisPulses, Span, tuple[float, float, float], float], tuple[float, float]
]


def staircase_vertices(
    x: AxisPulses, xs: Span, y: AxisPulses, ys: Span
) -> Iterator[tuple[int, int, int]]:
    """The vertices of the staircase path of two spans (module docstring,
    "Path deviation", rule 2): the earliest pulse (X first on a tie), then
    every further pulse of X and then of Y at that same instant; each vertex
    as (X, Y, pulses it took), in steps.  pathdev.c's next_vertex mirrors it."""
    px, py = x.pulses(xs), y.pulses(ys)
    x_left, y_left = xs.count, ys.count
    x_pos, y_pos = xs.position, ys.position
    tx, sx = next(px) if x_left else (0.0, 0)
    ty, sy = next(py) if y_left else (0.0, 0)
    while x_left or y_left:
        take_x = not y_left or (x_left and tx <= ty)
        t = tx if take_x else ty
        # the earliest pulse, then every pulse of either axis at the same instant
        if take_x:
            x_pos += sx
            x_left -= 1
            if x_left:
                tx, sx = next(px)
        else:
            y_pos += sy
            y_left -= 1
            if y_left:
                ty, sy = next(py)
        taken = 1
        while x_left and tx <= t:
            x_pos += sx
            x_left -= 1
            taken += 1
            if x_left:
                tx, sx = next(px)
        while y_left and ty <= t:
            y_pos += sy
            y_left -= 1
            taken += 1
            if y_left:
                ty, sy = next(py)
        yield x_pos, y_pos, taken


def path_deviation(
    x: AxisPulses,
    xs: Span,
    y: AxisPulses,
    ys: Span,
    circle: tuple[float, float, float],
    steps_per_m: float,
) -> tuple[float, float]:
    """(largest distance, sum of squared distances) of the staircase path's
    vertices from the circle ``(cx, cy, r)``: the reference implementation of
    the definition in the module docstring; pathdev.c mirrors it line by line."""
    cx, cy, r = circle
    largest = total = 0.0
    for x_pos, y_pos, taken in staircase_vertices(x, xs, y, ys):
        dx = x_pos / steps_per_m - cx
        dy = y_pos / steps_per_m - cy
        d = abs(math.sqrt(dx * dx + dy * dy) - r)
        if d > largest:
            largest = d
        dd = d * d
        for _ in range(taken):
            total += dd
    return largest, total


# ---------------------------------------------------------------- the blended path


def _section_law(seg, u: float) -> float:
    """Pulses a section has played at ``u`` of its duration (rule 5)."""
    if seg.pulses == 0:
        return 0.0
    if u >= 1.0:
        return float(seg.pulses)
    fs, fe = seg.start_hz, seg.end_hz
    return seg.pulses * u * (2.0 * fs + (fe - fs) * u) / (fs + fe)


def _sampled(seg, start: float, us: list[float], steps_per_m: float) -> list[float]:
    """The axis's planned position in metres at each fraction ``us`` of the
    section (the last is 1.0): ``(start + direction * _section_law(seg, u)) /
    steps_per_m``, the same operations with the section's constants taken once."""
    k = 1.0 if seg.forward else -1.0
    if seg.pulses == 0:
        return [(start + k * 0.0) / steps_per_m] * len(us)
    p, fs, fe = seg.pulses, seg.start_hz, seg.end_hz
    twice, slope, total = 2.0 * fs, fe - fs, fs + fe
    out = [(start + k * (p * u * (twice + slope * u) / total)) / steps_per_m for u in us[:-1]]
    out.append((start + k * float(p)) / steps_per_m)
    return out


def planned_path(
    table: MoveTable,
    start_steps: tuple[int, int],
    steps_per_m: float,
    sample_s: float = PATH_SAMPLE_S,
) -> PlannedPath:
    """A blended out move's planned path (rule 5 of the module docstring);
    ValueError when its X falls somewhere (no out move does)."""
    px, py = float(start_steps[0]), float(start_steps[1])
    xs, ys = [px / steps_per_m], [py / steps_per_m]
    for dur, sx, sy in zip(table.durations_s, table.x.segments, table.y.segments):
        m = max(1, math.ceil(dur / sample_s - 1e-9))
        us = [j / m for j in range(1, m + 1)]
        xs += _sampled(sx, px, us, steps_per_m)
        ys += _sampled(sy, py, us, steps_per_m)
        px += sx.signed_pulses
        py += sy.signed_pulses
    # the segments between consecutive points, a run of points at one X as one
    # vertical segment over its Y range
    ax: list[float] = []
    ay: list[float] = []
    bx: list[float] = []
    by: list[float] = []
    i, last = 0, len(xs) - 1
    while i < last:
        x0 = xs[i]
        if xs[i + 1] == x0:
            j = i + 1
            while j < last and xs[j + 1] == x0:
                j += 1
            run = ys[i : j + 1]
            ax.append(x0)
            ay.append(min(run))
            bx.append(x0)
            by.append(max(run))
            i = j
        else:
            ax.append(x0)
            ay.append(ys[i])
            bx.append(xs[i + 1])
            by.append(ys[i + 1])
            i += 1
    if not ax:
        raise ValueError(f"move {table.name}: no section, so no path")
    lo, hi = tuple(map(min, ax, bx)), tuple(map(max, ax, bx))
    if any(map(gt, lo, lo[1:])) or any(map(gt, hi, hi[1:])):
        raise ValueError(
            f"move {table.name}: its X goes back, so its path is not searched in X order"
        )
    return PlannedPath(tuple(ax), tuple(ay), tuple(bx), tuple(by), lo, hi)


def segment_distance(path: PlannedPath, i: int, x: float, y: float) -> float:
    """Rule 6: the distance of (x, y) from segment ``i``."""
    ax, ay = path.ax[i], path.ay[i]
    dx, dy = path.bx[i] - ax, path.by[i] - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0.0 else ((x - ax) * dx + (y - ay) * dy) / length2
    if t < 0.0:
        t = 0.0
    elif t > 1.0:
        t = 1.0
    ex = x - (ax + t * dx)
    ey = y - (ay + t * dy)
    return math.sqrt(ex * ex + ey * ey)


def path_distance(path: PlannedPath, x: float, y: float) -> float:
    """Rule 6: the distance of (x, y) from the planned path."""
    n = path.segments
    j = bisect_left(path.hi, x)
    best = math.inf
    i = j
    while i < n and path.lo[i] <= x + best:
        d = segment_distance(path, i, x, y)
        if d < best:
            best = d
        i += 1
    i = j - 1
    while i >= 0 and path.hi[i] >= x - best:
        d = segment_distance(path, i, x, y)
        if d < best:
            best = d
        i -= 1
    return best


#: ``kernel(x, x_span, y, y_span, path, corridor, steps_per_m) -> (max_m, sum_sq_m2, least_steps)``
#: over the vertices of the two spans (module docstring, rules 1-2 and 5-7).
BlendedKernel = Callable[
    [AxisPulses, Span, AxisPulses, Span, PlannedPath, Corridor, float], tuple[float, float, int]
]


def blended_deviation(
    x: AxisPulses,
    xs: Span,
    y: AxisPulses,
    ys: Span,
    path: PlannedPath,
    corridor: Corridor,
    steps_per_m: float,
) -> tuple[float, float, int]:
    """(largest distance, sum of squared distances, least corridor clearance
    in steps) of the vertices of a blended move: the reference of rules 1-2
    and 5-7; pathdev.c's pa_blended_deviation mirrors it line by line.
    Needs at least one vertex."""
    mouth, apex, column = corridor.mouth_steps, corridor.apex_steps, corridor.column_steps
    largest = total = 0.0
    least = None
    for x_pos, y_pos, taken in staircase_vertices(x, xs, y, ys):
        d = path_distance(path, x_pos / steps_per_m, y_pos / steps_per_m)
        if d > largest:
            largest = d
        dd = d * d
        for _ in range(taken):
            total += dd
        clearance = apex - y_pos
        if x_pos != column and y_pos - mouth < clearance:
            clearance = y_pos - mouth
        if least is None or clearance < least:
            least = clearance
    if least is None:
        raise ValueError("blended_deviation: a move without vertices")
    return largest, total, least


def table8_deviation(
    x: AxisPulses, y: AxisPulses, i0: int, i1: int, circle, steps_per_m: float
) -> list[tuple[float, float]]:
    """Y deviation (simulated - planned, m) where the path first reaches each
    Table 8 X (the paper's check points along trajectory 1); the planned Y is
    the circle at the simulated X."""
    cx, cy = circle.center
    hits = first_reaching(x, i0, i1, [X - 0.5 / steps_per_m for X in TABLE8_X_M], steps_per_m)
    out = []
    for X, k in zip(TABLE8_X_M, hits):
        if k is None:
            continue
        x_sim = x.position(k + 1) / steps_per_m
        y_sim = y.position_at(x.time(k)) / steps_per_m
        y_plan = cy + math.sqrt(max(circle.radius**2 - (x_sim - cx) ** 2, 0.0))
        out.append((X, y_sim - y_plan))
    return out


def first_reaching(
    axis: AxisPulses, i0: int, i1: int, thresholds_m: list[float], steps_per_m: float
) -> list[int | None]:
    """For each threshold, the first pulse ``k`` in ``[i0, i1)`` after which
    the axis stands at or beyond it (``position / steps_per_m >= threshold``),
    or None.  One pass over the bursts: within a burst the position moves one
    way (or not at all, for lost pulses), so a burst reaches a threshold iff
    its highest position does, and the pulse is found by bisection."""
    found: list[int | None] = [None] * len(thresholds_m)
    pending = sorted(range(len(thresholds_m)), key=thresholds_m.__getitem__)
    cum, pos, steps = axis.cum, axis.pos, axis.steps
    k = i0
    b = bisect_right(cum, k) - 1
    while pending and k < i1:
        step = steps[b]
        before = pos[b] + (k - cum[b]) * step  # position before pulse k
        count = min(cum[b + 1], i1) - k
        if count <= 0:  # an empty burst
            b += 1
            continue

        def reached(j: int, threshold: float) -> bool:  # after pulse k + j
            return (before + (j + 1) * step) / steps_per_m >= threshold  # noqa: B023 (called in this iteration only)

        peak = count - 1 if step > 0 else 0
        while pending and reached(peak, thresholds_m[pending[0]]):
            t = thresholds_m[pending[0]]
            j = bisect_left(range(count), True, key=lambda j: reached(j, t)) if step > 0 else 0
            found[pending.pop(0)] = k + j
        k += count
        b += 1
    return found
