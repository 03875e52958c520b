"""The plant's plain records: the machine it models and its state after a run.

:class:`GantryParams` is what the gantry is built from; :class:`PulseTrainLog`
records every pulse of an axis.  :class:`AxisState` and :class:`GantryState`
are the one shape in which the rest of the runner (the metrics,
:class:`runner.sim.run.SimResult`, the command line, the tests) reads a
gantry after a run, whichever model ran: the Python reference
(:meth:`runner.plant.gantry.Gantry.state`) and its C twin
(:meth:`runner.plant.c_gantry.CGantry.state`) give equal records for equal runs.
The dynamic plant (:mod:`runner.plant.dynamic`) adds a :class:`MotorRecord`.
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass, field

from runner.plant.faults import Fault, unfired


@dataclass
class PulseTrainLog:
    """Compact record of every pulse: bursts of equally spaced pulses.

    Each burst is ``[t_first_s, period_s, n, step]`` with ``step`` +1 or -1 (the
    carriage moved one step that way) or 0 (a pulse the motor lost).  Pulse
    ``i`` (0-based) of a burst is at ``t_first + i * period``.
    """

    bursts: list[list] = field(default_factory=list)
    starts: list[float] = field(default_factory=list)  # times the axis left standstill
    switches: list[float] = field(default_factory=list)  # times a queued segment was taken
    # What the metrics derive from a finished log (the C plant's, its bursts
    # C's packed records, runner.csim.PackedBursts), kept with it so that each
    # stage of the metrics indexes it once (runner.sim.pulse_accounting).
    derived: dict = field(default_factory=dict, compare=False, repr=False)

    def __getstate__(self) -> dict:
        # what was derived is a cache (its columns are views of C's bytes, which
        # do not pickle): a pickled or copied log derives it again
        return {**self.__dict__, "derived": {}}

    def pulse_times(self):
        """All pulse times and their steps as two numpy arrays, in time order."""
        # start-up: numpy (~75 ms) only where arrays are made
        import numpy as np

        if not self.bursts:
            return np.zeros(0), np.zeros(0, dtype=np.int64)
        b = np.array(self.bursts, dtype=float)
        counts = b[:, 2].astype(np.int64)
        first = np.repeat(b[:, 0], counts)
        period = np.repeat(b[:, 1], counts)
        offsets = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        return first + offsets * period, np.repeat(b[:, 3].astype(np.int64), counts)


#: Travel beyond the working envelope before a limit switch opens.
LIMIT_MARGIN_M = 0.005


@dataclass(frozen=True)
class GantryParams:
    """What the plant needs to know about the machine (all SI units)."""

    steps_per_m: float
    max_pulse_hz: float
    home_m: tuple[float, float]
    x_travel_m: tuple[float, float]
    y_travel_m: tuple[float, float]
    tray_advance_time_s: float
    pulses_per_rev: int = 200  # steps per revolution x microstepping
    encoder_counts: tuple[int, int] = (0, 0)  # per revolution, X and Y; 0 = no encoder

    @classmethod
    def from_config(cls, config) -> GantryParams:
        """Derived from the configuration: the envelope spans the pick point, the
        arc apex and the farther drop position, plus :data:`LIMIT_MARGIN_M`."""
        g, d = config.geometry, config.drive
        steps_per_m = d.steps_per_rev * d.microstepping / d.lead_m
        x_hi = max(g.drop1_x_m, g.drop2_x_m)
        y_hi = g.tray_mouth_height_m + g.arc_rise_m
        return cls(
            steps_per_m=float(steps_per_m),
            max_pulse_hz=float(config.plc.max_pulse_hz),
            home_m=(0.0, float(g.tray_mouth_height_m)),
            x_travel_m=(-LIMIT_MARGIN_M, x_hi + LIMIT_MARGIN_M),
            y_travel_m=(-LIMIT_MARGIN_M, y_hi + LIMIT_MARGIN_M),
            tray_advance_time_s=float(config.simulation.tray_advance_time_s),
            pulses_per_rev=d.steps_per_rev * d.microstepping,
            encoder_counts=(
                config.load.x.encoder_counts_per_rev,
                config.load.y.encoder_counts_per_rev,
            ),
        )

    def encoder_count(self, axis: int, pulses: int) -> int:
        """The ideal encoder of ``axis`` (0 = X, 1 = Y) after ``pulses`` steps
        from power-up: ``pulses x counts / pulses_per_rev`` rounded half up (the
        power-up position sits mid-count, so the count changes half a count
        either side of it), in integers; 0 without an encoder."""
        cpr = self.encoder_counts[axis]
        if not cpr:
            return 0
        return (2 * pulses * cpr + self.pulses_per_rev) // (2 * self.pulses_per_rev)

    def home_steps(self) -> tuple[int, int]:
        return (round(self.home_m[0] * self.steps_per_m), round(self.home_m[1] * self.steps_per_m))

    def limit_steps(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """((lo, hi) of X, (lo, hi) of Y) in steps, not rounded: a limit switch
        is closed while the carriage's step count lies within its axis's range."""
        s = self.steps_per_m
        (lo_x, hi_x), (lo_y, hi_y) = self.x_travel_m, self.y_travel_m
        return (lo_x * s, hi_x * s), (lo_y * s, hi_y * s)


@dataclass
class GantryLog:
    """Discrete events of the run, for metrics and reports."""

    fault_times: dict[str, float] = field(default_factory=dict)  # fault name -> when injected
    gripper: list[tuple[float, bool]] = field(default_factory=list)
    tray_advances: list[float] = field(default_factory=list)  # completion times
    limit_open: list[tuple[float, str]] = field(default_factory=list)


@dataclass
class AxisState:
    """One axis after a run: its pulse output's PLC-facing state, the carriage
    and the pulse log."""

    position: int  # steps the carriage made, signed, from the origin
    count: int  # the UDINT Count register
    running: bool
    blocked: bool  # a DriveBlocked fault struck
    pulses_total: int  # pulses emitted, lost ones included
    clamped_intervals: int  # intervals whose frequency was clamped to the maximum
    log: PulseTrainLog | None  # None when the plant was built without pulse logs


#: The columns of a :class:`RotorTrace`, in the order the C plant stores them.
ROTOR_COLUMNS = ("pos", "cmd", "lag_mean", "lag_peak", "pos_max", "pos_min")


@dataclass
class RotorTrace:
    """One axis of the dynamic plant, one sample per plant interval (scan), in
    full steps: at the interval's end the rotor's position (``pos``) and the
    drive's command (``cmd``); over the interval's integration steps the mean
    lag (command - position), the largest |lag| and the position's extremes.
    A few numbers per scan instead of a sample per integration step (100 per
    scan at the default 10 us): the metrics still see every step's extremes,
    and a mean that is a time average.  ``at_steps`` is not per scan: the
    rotor's position at each step event the drive took (the pulse log's
    pulses but the lost ones, in order), for speeds over one step period."""

    pos: array = field(default_factory=lambda: array("d"))
    cmd: array = field(default_factory=lambda: array("d"))
    lag_mean: array = field(default_factory=lambda: array("d"))
    lag_peak: array = field(default_factory=lambda: array("d"))
    pos_max: array = field(default_factory=lambda: array("d"))
    pos_min: array = field(default_factory=lambda: array("d"))
    at_steps: array = field(default_factory=lambda: array("d"))

    def sample(self, pos: float, cmd: float, stats) -> None:
        """Append one interval: the rotor at ``pos`` and the drive at ``cmd``
        at its end, and ``stats`` (:class:`codegen.motor.stepper.ScanStats`)
        over its integration steps; an interval without a step (nothing to
        integrate) takes its end's values."""
        self.pos.append(pos)
        self.cmd.append(cmd)
        steps = stats.steps
        self.lag_mean.append(stats.lag_sum / steps if steps else cmd - pos)
        self.lag_peak.append(stats.lag_peak if steps else abs(cmd - pos))
        self.pos_max.append(stats.pos_max if steps else pos)
        self.pos_min.append(stats.pos_min if steps else pos)


@dataclass
class MotorRecord:
    """What the dynamic plant's motors did: ``t`` the end of each plant
    interval, and per axis a :class:`RotorTrace` with one sample per interval.
    ``microstepping`` converts full steps to pulses."""

    microstepping: int
    t: array = field(default_factory=lambda: array("d"))
    x: RotorTrace = field(default_factory=RotorTrace)
    y: RotorTrace = field(default_factory=RotorTrace)


@dataclass
class GantryState:
    """The gantry after a run; ``motor`` only from the dynamic plant."""

    params: GantryParams
    faults: tuple[Fault, ...]  # injected, in the order given
    x: AxisState
    y: AxisState
    log: GantryLog
    gripper_closed: bool
    rows_advanced: int
    motor: MotorRecord | None = None

    @property
    def unfired_faults(self) -> list[Fault]:
        """The injected faults whose time the run never reached."""
        return unfired(self.faults, self.log.fault_times)

    def position_m(self) -> tuple[float, float]:
        """Where the tool is, world frame (X from the pick point, Y up)."""
        s = self.params.steps_per_m
        return self.x.position / s, self.y.position / s
