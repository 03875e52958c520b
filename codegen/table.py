"""The pulse table: the one record that crosses from planning to the PLC.

Like Klipper's split between kinematics and step generation, nothing here knows
geometry or time laws.  A move is a list of time sections; in each section each
axis emits a whole number of pulses in one direction, at a constant frequency
(``start_hz == end_hz``, the paper's staircase, Table 7) or along a linear ramp
from ``start_hz`` to ``end_hz``.  The PLC plays sections by pulse count, never by
timer; ``duration_s`` is only what the section is planned to take, used for
supervision and for measuring drift.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: Section shapes a table may hold.
SHAPES = ("constant", "ramp")

#: The moves the PLC plays in one pick-and-drop cycle.  The return arcs are the
#: arc tables played backwards (:meth:`MoveTable.reversed`).
MOVE_NAMES = ("lift", "arc1", "arc2", "descent")


@dataclass(frozen=True)
class Segment:
    """One section of one axis: whole pulses in one direction."""

    start_hz: float
    end_hz: float
    pulses: int
    forward: bool

    @property
    def signed_pulses(self) -> int:
        return self.pulses if self.forward else -self.pulses


def moving_runs(segments) -> list[tuple[int, int]]:
    """The runs of consecutive sections with pulses of one axis, as 1-based
    ``(first, last)`` section numbers: its motor starts once per run."""
    runs: list[tuple[int, int]] = []
    for k, s in enumerate(segments, 1):
        if s.pulses > 0:
            if runs and runs[-1][1] == k - 1:
                runs[-1] = (runs[-1][0], k)
            else:
                runs.append((k, k))
    return runs


@dataclass(frozen=True)
class AxisTable:
    """The sections of one axis of one move."""

    segments: tuple[Segment, ...]

    @property
    def signed_total(self) -> int:
        """Net displacement of the move, in pulses (positive = +axis)."""
        return sum(s.signed_pulses for s in self.segments)

    def reversed(self) -> "AxisTable":
        """The same path played backwards: sections in reverse order,
        direction inverted, each ramp run from its end to its start."""
        return AxisTable(tuple(
            Segment(s.end_hz, s.start_hz, s.pulses, not s.forward)
            for s in reversed(self.segments)))


@dataclass(frozen=True)
class MoveTable:
    """A coordinated two-axis move: both axes share the section boundaries."""

    name: str
    shape: str
    durations_s: tuple[float, ...]
    x: AxisTable
    y: AxisTable
    meta: dict = field(default_factory=dict, compare=False, hash=False)

    def __post_init__(self) -> None:
        n = len(self.durations_s)
        if self.shape not in SHAPES:
            raise ValueError(f"unknown section shape {self.shape!r}")
        if len(self.x.segments) != n or len(self.y.segments) != n:
            raise ValueError(f"move {self.name}: axes and durations disagree on the section count")

    @property
    def sections(self) -> int:
        return len(self.durations_s)

    @property
    def total_s(self) -> float:
        return sum(self.durations_s)

    def reversed(self, name: str | None = None) -> "MoveTable":
        return MoveTable(name or f"{self.name}_return", self.shape,
                         tuple(reversed(self.durations_s)),
                         self.x.reversed(), self.y.reversed(), dict(self.meta))


@dataclass(frozen=True)
class CycleTables:
    """Every table the PLC needs for the pick-and-drop sequence of Figures 3-4."""

    lift: MoveTable
    arc1: MoveTable
    arc2: MoveTable
    descent: MoveTable

    def moves(self) -> tuple[MoveTable, ...]:
        return (self.lift, self.arc1, self.arc2, self.descent)
