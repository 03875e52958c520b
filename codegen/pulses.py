"""Pulse tables from time laws: the paper's arithmetic and the exact method.

``paper``: eq. 20-21 as printed.  Each section's frequency is the speed at its
midpoint times the pulses per metre, and its pulse count is that frequency
times the section duration (Table 7).  Midpoint sampling misjudges the mean
speed of a section that straddles a change of acceleration, so the counts do
not add up to the displacement (Table 7's X column sums to 2315.6 for 2300).

``exact``: whole pulses from the exact position law with cumulative rounding.
The pulse position at each boundary is P_k = round(p(t_k) * steps_per_m), with
P_0 = 0 and P_N the whole-pulse displacement, and a section gets
n_k = P_k - P_(k-1).  Each axis therefore sums exactly to its displacement and
no section is off by more than one pulse from the law.  Frequencies follow
from the whole pulses:

* ``constant`` (the paper's staircase): f = |n_k| / dt.
* ``ramp``: a linear ramp whose mean is |n_k| / dt and whose slope is the
  chord slope of the speed law over the section (so it demands no more than
  the law's acceleration).  It is shifted to the right mean, and if an end then
  leaves [0, cap] that end is pinned there and the other end absorbs the
  difference (which only flattens the ramp).  The first section starts, and
  the last ends, at the law's own speed (the start-stop speed), the other end
  absorbing the rounding.  A section in which the axis
  reverses (its speed changes sign, as Y does at the apex) cannot be one
  ramp of one direction, so it is played at the constant frequency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import PlanningError
from .table import AxisTable, MoveTable, Segment

Law = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class AxisLaw:
    """One axis of a move: displacement (m, from the move start) and speed (m/s)
    as functions of time, and the displacement at the end of the move."""

    position: Law
    velocity: Law
    distance: float


def _zero(t: np.ndarray) -> np.ndarray:
    return np.zeros_like(np.asarray(t, dtype=float))


#: The law of an axis that does not move.
STILL = AxisLaw(_zero, _zero, 0.0)


@dataclass(frozen=True)
class PaperSection:
    """One column of Table 7: signed frequencies (Hz) and signed pulse counts D."""

    t_start_s: float
    t_end_s: float
    x_freq_hz: float
    x_pulses: float
    y_freq_hz: float
    y_pulses: float


def pulse_frequency(speed_m_s: np.ndarray | float, steps_per_m: float) -> np.ndarray | float:
    """Eq. 20: f = v x 100 x 200, i.e. speed (m/s) times pulses per metre."""
    return np.asarray(speed_m_s, dtype=float) * steps_per_m


def paper_sections(x_speed_mid: np.ndarray, y_speed_mid: np.ndarray,
                   boundaries: np.ndarray, steps_per_m: float) -> list[PaperSection]:
    """Table 7 from Table 6: eq. 20 per axis, then D = f t (eq. 21), signed by
    the direction of the speed."""
    b = [float(t) for t in boundaries]
    fx = [float(f) for f in pulse_frequency(x_speed_mid, steps_per_m)]
    fy = [float(f) for f in pulse_frequency(y_speed_mid, steps_per_m)]
    return [PaperSection(b[k], b[k + 1], fx[k], fx[k] * (b[k + 1] - b[k]),  # eq. 21
                         fy[k], fy[k] * (b[k + 1] - b[k]))
            for k in range(len(b) - 1)]


def round_half_away(x: np.ndarray | float) -> np.ndarray:
    """Round to the nearest integer, halves away from zero (symmetric in sign,
    so a mirrored law gives mirrored pulses)."""
    x = np.asarray(x, dtype=float)
    return (np.sign(x) * np.floor(np.abs(x) + 0.5)).astype(np.int64)


def _paper_segment(freq_hz: float, pulses: float) -> Segment:
    return Segment(abs(freq_hz), abs(freq_hz), int(round_half_away(abs(pulses))), pulses >= 0)


def paper_move_table(name: str, rows: list[PaperSection]) -> MoveTable:
    """Table 7 as a PLC would take it: each D rounded to whole pulses on its
    own (so the rounding errors add up), at the printed frequency."""
    durations = tuple(r.t_end_s - r.t_start_s for r in rows)
    x = AxisTable(tuple(_paper_segment(r.x_freq_hz, r.x_pulses) for r in rows))
    y = AxisTable(tuple(_paper_segment(r.y_freq_hz, r.y_pulses) for r in rows))
    return MoveTable(name, "constant", durations, x, y, {"method": "paper"})


def whole_pulse_positions(law: AxisLaw, boundaries: np.ndarray, steps_per_m: float) -> np.ndarray:
    """P_k = round(p(t_k) * steps_per_m), P_0 = 0, P_N = the whole-pulse displacement."""
    p = round_half_away(np.asarray(law.position(boundaries), dtype=float) * steps_per_m)
    p[0] = 0
    p[-1] = int(round_half_away(law.distance * steps_per_m))
    return p


def ramp_frequencies(f_start: float, f_end: float, mean_hz: float, cap_hz: float,
                     pin: str | None = None) -> tuple[float, float]:
    """Start and end frequency of a linear ramp with the given mean, keeping the
    slope of (f_start, f_end) and both ends within [0, cap_hz] where possible.

    ``pin="start"`` (``"end"``) keeps that end at the law's frequency and lets
    the other absorb the mean: a move starts and stops at exactly the
    start-stop speed, at the price of a slope off by the rounding.
    """
    if mean_hz >= cap_hz:  # only rounding can push a mean above the cap: play it flat
        return mean_hz, mean_hz
    if pin == "start" and 0 <= 2 * mean_hz - f_start <= cap_hz:
        return f_start, 2 * mean_hz - f_start
    if pin == "end" and 0 <= 2 * mean_hz - f_end <= cap_hz:
        return 2 * mean_hz - f_end, f_end
    shift = mean_hz - 0.5 * (f_start + f_end)
    fs, fe = f_start + shift, f_end + shift
    if max(fs, fe) > cap_hz:
        if fs > fe:
            fs, fe = cap_hz, 2 * mean_hz - cap_hz
        else:
            fs, fe = 2 * mean_hz - cap_hz, cap_hz
    if min(fs, fe) < 0:
        if fs < fe:
            fs, fe = 0.0, 2 * mean_hz
        else:
            fs, fe = 2 * mean_hz, 0.0
    return fs, fe


def _exact_segment(n: int, dt: float, v_start: float, v_end: float,
                   steps_per_m: float, shape: str, cap_hz: float, pin: str | None) -> Segment:
    mean_hz = abs(n) / dt
    if n == 0:
        return Segment(0.0, 0.0, 0, True)
    reverses = v_start * v_end < 0 or (v_start + v_end) * n < 0
    if shape == "constant" or reverses:
        return Segment(mean_hz, mean_hz, abs(n), n > 0)
    fs, fe = ramp_frequencies(abs(v_start) * steps_per_m, abs(v_end) * steps_per_m, mean_hz,
                              cap_hz, pin)
    return Segment(fs, fe, abs(n), n > 0)


def exact_axis(law: AxisLaw, boundaries: np.ndarray, steps_per_m: float,
               shape: str, cap_hz: float = math.inf) -> AxisTable:
    """One axis of an exact table: cumulative whole pulses, frequencies from them."""
    pulses = np.diff(whole_pulse_positions(law, boundaries, steps_per_m)).tolist()
    speeds = np.asarray(law.velocity(boundaries), dtype=float).tolist()
    durations = np.diff(np.asarray(boundaries, dtype=float)).tolist()
    last = len(durations) - 1
    segments = []
    for k, (n, dt) in enumerate(zip(pulses, durations)):
        # the move's first and last ramp meet the law's start-stop speed exactly
        pin = None if last == 0 else "start" if k == 0 else "end" if k == last else None
        segments.append(_exact_segment(int(n), dt, speeds[k], speeds[k + 1],
                                       steps_per_m, shape, cap_hz, pin))
    return AxisTable(tuple(segments))


def exact_move_table(name: str, x: AxisLaw, y: AxisLaw, durations: tuple[float, ...],
                     steps_per_m: float, shape: str, cap_hz: float = math.inf) -> MoveTable:
    """An exact two-axis table over the given section durations.

    ``cap_hz`` is the frequency a ramp end may not exceed (the maximum speed in
    pulses per second); the whole-pulse means themselves are never altered.
    """
    if not durations or any(not (d > 0 and math.isfinite(d)) for d in durations):
        raise PlanningError(f"move {name}: section durations must be positive and finite")
    boundaries = np.concatenate(([0.0], np.cumsum(np.asarray(durations, dtype=float))))
    x_table = exact_axis(x, boundaries, steps_per_m, shape, cap_hz)
    y_table = exact_axis(y, boundaries, steps_per_m, shape, cap_hz)
    meta = {
        "method": "exact",
        "x_endpoint_error_m": x_table.signed_total / steps_per_m - x.distance,
        "y_endpoint_error_m": y_table.signed_total / steps_per_m - y.distance,
    }
    return MoveTable(name, shape, tuple(float(d) for d in durations), x_table, y_table, meta)


def check_frequencies(table: MoveTable, max_pulse_hz: float) -> None:
    """Refuse a table any of whose frequencies the pulse output cannot emit."""
    for axis_name, axis in (("X", table.x), ("Y", table.y)):
        for k, seg in enumerate(axis.segments, start=1):
            f = max(seg.start_hz, seg.end_hz)
            if not math.isfinite(f) or f > max_pulse_hz:
                raise PlanningError(
                    f"move {table.name}: {axis_name} section {k} needs {f:.6g} Hz, above "
                    f"plc.max_pulse_hz = {max_pulse_hz:g}")
