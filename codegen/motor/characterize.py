"""Characterising the configured motor, drive and load on the dynamic model,
and what the planned tables ask of it.

* :func:`pull_out_point` / :func:`pull_out_curve`: the pull-out torque
  against speed, found by simulation (Acarnley, *Stepping Motors*, ch. 4; the
  procedure of MathWorks' stepper pull-out example): bring the unloaded axis to
  the step rate (a start below the pull-in rate, then a ramp), hold it, raise a
  brake torque slowly until the rotor slips.  The torque reported is the total
  the motor delivered at the slip: the brake plus the axis's own damping,
  friction and (lifting) gravity at that speed, so that it compares with
  :func:`section_torques` directly.
* :func:`start_stop` / :func:`pull_in`: a jump start from standstill at a
  pulse rate, a short run, an abrupt stop; the pull-in (maximum start-stop)
  rate is the highest rate above the low-frequency resonance at which no step
  is lost, found by bisection, and compared with the textbook estimate
  ``f_s / sqrt(1 + J_L / J_0)`` (Oriental Motor's glossary), ``f_s`` being the
  simulated pull-in of the rotor alone.
* :func:`start_scan`: start-stop tests on a grid below the pull-in rate, to
  find the resonance bands where a start loses steps.
* :func:`natural_frequency_hz`: the small-signal f0 = sqrt(Nr T_max / J) / 2 pi.
* :func:`section_torques`: the torque each section of a
  :class:`codegen.table.MoveTable` needs; :func:`run_torque_margin_n_m`: the
  smallest margin along a model run's command.
* :func:`table_events` / :func:`play_table`: a table as an ideal pulse
  output plays it, on the model.

Everything here runs the scalar reference model.  numpy would pay only for
sweeps over many parallel loads with the same step events: a numpy RK4 step
costs some 100 us of fixed overhead (about 40 array operations) against 5-10 us
for the scalar step, so vectorising wins only beyond ~20 parallel runs, and
the slow brake ramp finds each pull-out point in one run.
"""

from __future__ import annotations

import bisect
import dataclasses
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

from codegen.errors import PickarmError
from codegen.motor.motor_metrics import (
    CurvePoint,
    StepLoss,
    overshoot_full_steps,
    peak_field_lag_full_steps,
    start_settle_s,
    steps_lost,
)
from codegen.motor.stepper import FRICTION_WIDTH_RAD_S, AxisParams, StepperAxis, Trace
from codegen.table import AxisTable, MoveTable

#: The unloaded axis is started at this multiple of f0 (above the low-frequency
#: resonance, well below the pull-in rate) and ramped from there to a higher
#: speed of the pull-out curve.
START_F0_MULTIPLE = 2.5
#: Ramp to the test speed, full steps/s^2 (J alpha ~ 0.06 N m here: no load).
RAMP_FULL_STEPS_S2 = 20_000.0
#: Held at speed before the brake is applied, s.
SETTLE_S = 0.05
#: The brake rises from 0 to this multiple of the holding torque over
#: BRAKE_RAMP_S: slow against f0 (about 30 oscillation periods), fast enough
#: for a sweep.
BRAKE_TOP = 1.2
BRAKE_RAMP_S = 0.25
#: Slip: the lag has passed the unstable point (2 full steps) and reached a
#: whole cycle.
SLIP_FULL_STEPS = 4.0
UNSTABLE_FULL_STEPS = 2.0
#: How often the characterisation loops look at the lag, s.
CHECK_S = 5e-4
#: A start-stop test: run this long (at least START_MIN_PULSES pulses), then
#: let it settle this long.
START_RUN_S = 0.05
START_MIN_PULSES = 20
START_SETTLE_S = 0.05
#: The most pulses one start-stop trial plays: the bound on its work and
#: memory (its events and its per-substep trace grow with its pulses; 200,000
#: pulses are at most a few hundred MB here).  A physical motor never comes near
#: it (the default's highest trial is about 1,100 pulses); a rotor inertia far
#: below any real stepper's (a NEMA 8's is about 2e-7 kg m^2) does, and is
#: refused before the trial instead of filling the memory.
MAX_TRIAL_PULSES = 200_000


def full_step_rate(p: AxisParams, pulse_hz: float) -> float:
    return pulse_hz / p.microstepping


def rad_s(p: AxisParams, full_steps_per_s: float) -> float:
    return full_steps_per_s * p.rad_per_full_step


def rpm(p: AxisParams, full_steps_per_s: float) -> float:
    return 60.0 * full_steps_per_s / p.full_steps_per_rev


def passive_torque_n_m(p: AxisParams, omega: float) -> float:
    """Damping, friction and gravity at speed ``omega`` (rad/s), as the model
    applies them (positive opposes + motion)."""
    return passive_torque(p)(omega)


def passive_torque(p: AxisParams) -> Callable[[float], float]:
    """:func:`passive_torque_n_m` of ``p`` as a function of the speed, its
    constants taken once (a run's torque margin asks it at every window)."""
    wf = FRICTION_WIDTH_RAD_S
    eta = p.efficiency
    mid, half = 0.5 * (1 / eta + eta), 0.5 * (1 / eta - eta)
    gravity_n_m, viscous, coulomb = p.gravity_n_m, p.viscous_n_m_s, p.coulomb_n_m

    def torque(omega: float) -> float:
        sat = max(-1.0, min(1.0, omega / wf))
        return viscous * omega + coulomb * sat + gravity_n_m * (mid + half * sat)

    return torque


def natural_frequency_hz(p: AxisParams, detent: bool = False) -> float:
    """Small-signal f0 = sqrt(Nr T_max / J) / (2 pi), T_max the holding torque
    at the set current; with ``detent`` the full-step position's detent slope
    (-4 Nr Td) is included (:meth:`AxisParams.equilibrium_stiffness_n_m_per_rad`)."""
    k = p.equilibrium_stiffness_n_m_per_rad() if detent else p.rotor_teeth * p.holding_torque_n_m
    return math.sqrt(k / p.inertia_kg_m2) / (2.0 * math.pi)


# -- pull-out -------------------------------------------------------------------


@dataclass(frozen=True)
class PullOutPoint:
    """The pull-out torque at one speed.  ``reached`` is False when the
    unloaded axis could not be brought to and held at that speed (then the
    torque is only what the axis itself needed there)."""

    full_steps_per_s: float
    pulse_hz: float
    rpm: float
    torque_n_m: float
    reached: bool


def _rate_schedule(p: AxisParams, target_fs: float):
    """Pulse times of a start at min(target, START_F0_MULTIPLE f0) and a linear
    ramp to the target, then the target rate on: a generator of (t, +1)."""
    m = p.microstepping
    f_start = min(target_fs, START_F0_MULTIPLE * natural_frequency_hz(p))
    t_ramp = (target_fs - f_start) / RAMP_FULL_STEPS_S2
    # full steps done by time t: f_start t + a t^2 / 2 during the ramp
    ramp_steps = f_start * t_ramp + 0.5 * RAMP_FULL_STEPS_S2 * t_ramp * t_ramp
    k = 0
    while True:
        k += 1
        x = k / m  # full steps at pulse k
        if x <= ramp_steps and t_ramp > 0:
            a = RAMP_FULL_STEPS_S2
            t = (-f_start + math.sqrt(f_start * f_start + 2.0 * a * x)) / a
        else:
            t = t_ramp + (x - ramp_steps) / target_fs
        yield t, 1


class _Feed:
    """Pulses from an endless generator of ``(t, step)``, handed out by time."""

    def __init__(self, pulses) -> None:
        self._pulses = pulses
        self._next = next(pulses)

    def until(self, t1: float) -> list[tuple[float, int]]:
        out = []
        while self._next[0] <= t1:
            out.append(self._next)
            self._next = next(self._pulses)
        return out


def _run_until(axis: StepperAxis, feed: _Feed, t_end: float, on_check=None) -> bool:
    """Advance ``axis`` to ``t_end`` in CHECK_S chunks with the pulses of
    ``feed``; ``on_check(t)`` after each chunk may return True to stop early.
    Returns True if stopped early."""
    t = axis.state.t
    while t < t_end - 1e-15:
        t1 = min(t_end, t + CHECK_S)
        axis.advance(t1, feed.until(t1))
        t = t1
        if on_check is not None and on_check(t):
            return True
    return False


def pull_out_point(p: AxisParams, full_steps_per_s: float, axis=None) -> PullOutPoint:
    """The pull-out torque at ``full_steps_per_s`` (module docstring), on
    ``axis`` (a fresh model of ``p``; default the Python reference, or its C
    twin, which gives the same doubles)."""
    axis = axis if axis is not None else StepperAxis(p)
    pulses = _Feed(_rate_schedule(p, full_steps_per_s))
    f_start = min(full_steps_per_s, START_F0_MULTIPLE * natural_frequency_hz(p))
    t_speed = (full_steps_per_s - f_start) / RAMP_FULL_STEPS_S2
    omega = rad_s(p, full_steps_per_s)
    passive = passive_torque_n_m(p, omega)
    pulse_hz = full_steps_per_s * p.microstepping
    point = {
        "full_steps_per_s": full_steps_per_s,
        "pulse_hz": pulse_hz,
        "rpm": rpm(p, full_steps_per_s),
    }

    def slipped(_t):
        return axis.field_lag_full_steps() > SLIP_FULL_STEPS

    if _run_until(axis, pulses, t_speed + SETTLE_S, slipped):
        return PullOutPoint(torque_n_m=passive, reached=False, **point)
    t_brake = axis.state.t
    top = BRAKE_TOP * p.holding_torque_n_m
    crossed: dict[str, float | None] = {"brake": None}

    def brake(t):
        lag = axis.field_lag_full_steps()
        if lag > UNSTABLE_FULL_STEPS:
            if crossed["brake"] is None:
                crossed["brake"] = axis.load_torque_n_m
        else:
            crossed["brake"] = None
        if lag > SLIP_FULL_STEPS:
            return True
        axis.load_torque_n_m = top * min(1.0, (t - t_brake) / BRAKE_RAMP_S)
        return False

    if _run_until(axis, pulses, t_brake + BRAKE_RAMP_S + SETTLE_S, brake):
        at_slip = crossed["brake"] if crossed["brake"] is not None else axis.load_torque_n_m
        return PullOutPoint(torque_n_m=at_slip + passive, reached=True, **point)
    return PullOutPoint(torque_n_m=top + passive, reached=True, **point)


def pull_out_curve(p: AxisParams, speeds_full_steps_per_s) -> tuple[PullOutPoint, ...]:
    return tuple(pull_out_point(p, s) for s in speeds_full_steps_per_s)


def curve_points(points) -> list[CurvePoint]:
    """Pull-out points as the available-torque curve of :mod:`motor_metrics`."""
    return [CurvePoint(pt.full_steps_per_s, pt.torque_n_m) for pt in points]


# -- starts -----------------------------------------------------------------------


@dataclass(frozen=True)
class StartStop:
    """A jump start at ``pulse_hz``, ``pulses`` pulses, an abrupt stop."""

    pulse_hz: float
    direction: int
    pulses: int
    loss: StepLoss
    peak_lag_full_steps: float  # behind the field the drive applies
    overshoot_full_steps: float

    @property
    def ok(self) -> bool:
        return not self.loss.lost


#: A gap between steps after which the rotor is at rest again: twice the
#: trials' own settle time.  A slower train is a row of separate steps, each
#: from rest, and a rotor at rest answers a step the same however long it
#: waited: such a trial plays SETTLED_PULSES of them, SETTLED_GAP_S apart, so
#: that a creep of a pulse a second costs a third of a second simulated, not 20.
SETTLED_GAP_S = 2.0 * START_SETTLE_S
SETTLED_PULSES = 3
#: The longest a start-stop trial runs, simulated: START_MIN_PULSES at most
#: SETTLED_GAP_S apart, then the settle (a faster train plays START_RUN_S).
#: With MAX_TRIAL_PULSES and the time step (>= 1e-7 s), it bounds a trial's work.
MAX_TRIAL_S = START_MIN_PULSES * SETTLED_GAP_S + START_SETTLE_S


def trial_pulses(pulse_hz: float) -> int:
    """The pulses of a start-stop trial at ``pulse_hz`` (START_RUN_S worth,
    at least START_MIN_PULSES; SETTLED_PULSES for a train of separate steps)."""
    if pulse_hz * SETTLED_GAP_S < 1.0:
        return SETTLED_PULSES
    return max(START_MIN_PULSES, round(pulse_hz * START_RUN_S))


def trial_period_s(pulse_hz: float) -> float:
    """The time between a trial's pulses (SETTLED_GAP_S at most: see there)."""
    return min(1.0 / pulse_hz, SETTLED_GAP_S)


def rotor_frequency_hz(p: AxisParams) -> float:
    """f0 of the rotor alone (the load's inertia left out): pull_in's top."""
    return natural_frequency_hz(p) * math.sqrt(
        p.inertia_kg_m2 / (p.rotor_inertia_kg_m2 or p.inertia_kg_m2)
    )


def check_trial(p: AxisParams, pulse_hz: float, pulses: int) -> None:
    """Refuse, before it starts, a trial above :data:`MAX_TRIAL_PULSES`."""
    if not (math.isfinite(pulse_hz) and pulse_hz > 0) or pulses > MAX_TRIAL_PULSES:
        raise PickarmError(
            f"motor: a start-stop trial at {pulse_hz:.4g} pulses/s needs {pulses} pulses, "
            f"above the bound of {MAX_TRIAL_PULSES}: the rotor's own natural frequency "
            f"{rotor_frequency_hz(p):.4g} Hz is beyond any real stepper's (check "
            "motor.rotor_inertia_kg_m2)"
        )


def start_stop(
    p: AxisParams,
    pulse_hz: float,
    direction: int = 1,
    pulses: int | None = None,
    settle_s: float = START_SETTLE_S,
) -> StartStop:
    """Start from standstill at ``pulse_hz`` (the first pulse one period in, as
    the pulse output starts), stop after ``pulses`` (default: START_RUN_S worth,
    at least START_MIN_PULSES), settle, and measure."""
    if pulses is None:
        pulses = trial_pulses(pulse_hz)
    check_trial(p, pulse_hz, pulses)
    axis = StepperAxis(p, record_every=1)
    period = trial_period_s(pulse_hz)
    events = [((k + 1) * period, direction) for k in range(pulses)]
    axis.advance(events[-1][0] + settle_s, events)
    tr = axis.trace
    return StartStop(
        pulse_hz,
        direction,
        pulses,
        steps_lost(tr),
        peak_field_lag_full_steps(tr),
        overshoot_full_steps(tr, events[-1][0], direction),
    )


@dataclass(frozen=True)
class PullIn:
    """The highest start-stop pulse rate without a lost step above the
    low-frequency resonance (``pulse_hz``), bracketed to ``resolution``;
    ``lower_bound`` is True when even the top of the search started (then
    ``pulse_hz`` is that top); ``directions`` those tested (both on a vertical
    axis: the lower of the two counts)."""

    pulse_hz: float
    full_steps_per_s: float
    lower_bound: bool
    directions: tuple[int, ...]


def pull_in(p: AxisParams, resolution: float = 0.01, top_f0_multiple: float = 12.0) -> PullIn:
    """Bisection on the start-stop rate, from START_F0_MULTIPLE f0 (which must
    start) to ``top_f0_multiple`` times the rotor's own f0, to ``resolution``
    of the rate.  (The top is the motor's, not the load's: with both ends
    proportional to the load's f0 a pull-in that scales as 1 / sqrt(J) would
    take the same bisection path for any inertia and come out exactly on the
    textbook estimate, to within the resolution.)"""
    f0 = natural_frequency_hz(p)
    f0_motor = rotor_frequency_hz(p)
    m = p.microstepping
    directions = (1, -1) if p.gravity_n_m else (1,)
    best = math.inf
    bounded = False
    for direction in directions:
        lo, hi = START_F0_MULTIPLE * f0 * m, top_f0_multiple * f0_motor * m
        check_trial(p, hi, trial_pulses(hi))  # the search's top, before any trial
        if not start_stop(p, lo, direction).ok:
            best = min(best, 0.0)
            continue
        if start_stop(p, hi, direction).ok:
            best = min(best, hi)
            bounded = True
            continue
        while hi - lo > resolution * lo:
            mid = 0.5 * (lo + hi)
            if start_stop(p, mid, direction).ok:
                lo = mid
            else:
                hi = mid
        best = min(best, lo)
    return PullIn(best, best / m, bounded, directions)


def rotor_alone(p: AxisParams) -> AxisParams:
    """The motor with no load: rotor inertia only, no friction, damping or
    gravity (the datasheet's no-load start)."""
    if not p.rotor_inertia_kg_m2:
        raise ValueError("rotor_alone: the parameters do not say the rotor's inertia")
    return dataclasses.replace(
        p, inertia_kg_m2=p.rotor_inertia_kg_m2, viscous_n_m_s=0.0, coulomb_n_m=0.0, gravity_n_m=0.0
    )


def pull_in_estimate_hz(f_s_hz: float, load_inertia: float, rotor_inertia: float) -> float:
    """The textbook pull-in with a load inertia: f_s / sqrt(1 + J_L / J_0)."""
    return f_s_hz / math.sqrt(1.0 + load_inertia / rotor_inertia)


@dataclass(frozen=True)
class Band:
    """Start-stop rates ``[lo_hz, hi_hz]`` (pulses/s) at which every start on
    the scan grid lost steps."""

    lo_hz: float
    hi_hz: float


def start_scan(
    p: AxisParams, lo_hz: float, hi_hz: float, ratio: float = 1.05, direction: int = 1
) -> tuple[list[StartStop], list[Band]]:
    """Start-stop tests at rates ``lo_hz * ratio^k`` up to ``hi_hz``, and the
    bands of consecutive failures."""
    results, bands, f = [], [], lo_hz
    while f <= hi_hz * (1 + 1e-9):
        results.append(start_stop(p, f, direction))
        f *= ratio
    run = None
    for r in results:
        if not r.ok:
            run = [r.pulse_hz, r.pulse_hz] if run is None else [run[0], r.pulse_hz]
        elif run is not None:
            bands.append(Band(*run))
            run = None
    if run is not None:
        bands.append(Band(*run))
    return results, bands


# -- what the tables need -----------------------------------------------------------


@dataclass(frozen=True)
class SectionTorque:
    """The torque section ``section`` (1-based) of ``move`` needs on one axis:
    its highest speed, the acceleration of the law it plays, and J alpha plus
    damping, friction and gravity at that speed (N m, magnitude)."""

    move: str
    section: int
    full_steps_per_s: float
    accel_full_steps_s2: float
    torque_n_m: float


def _signed_hz(axis: AxisTable) -> list[tuple[float, float]]:
    return [
        (
            (s.start_hz if s.forward else -s.start_hz) if s.pulses else 0.0,
            (s.end_hz if s.forward else -s.end_hz) if s.pulses else 0.0,
        )
        for s in axis.segments
    ]


def section_torques(move: MoveTable, axis_name: str, p: AxisParams) -> list[SectionTorque]:
    """The needed torque of every section of ``move`` with pulses on
    ``axis_name``.  Acceleration: a ramp's own slope; for a staircase, the
    mean slope between the section's frequency and its neighbours' (midpoint to
    midpoint), the law the staircase stands for, without the start from and
    the stop to standstill, which the pull-in check covers."""
    axis = getattr(move, axis_name)
    hz = _signed_hz(axis)
    d = move.durations_s
    m = p.microstepping
    out = []
    for k, seg in enumerate(axis.segments):
        if seg.pulses == 0:
            continue
        f0, f1 = hz[k]
        if move.shape == "ramp":
            accel = (f1 - f0) / d[k]
        else:
            slopes = []
            if k > 0 and axis.segments[k - 1].pulses:
                slopes.append((f0 - hz[k - 1][1]) / (0.5 * (d[k - 1] + d[k])))
            if k + 1 < len(hz) and axis.segments[k + 1].pulses:
                slopes.append((hz[k + 1][0] - f1) / (0.5 * (d[k] + d[k + 1])))
            accel = sum(slopes) / len(slopes) if slopes else 0.0
        alpha = rad_s(p, accel / m)
        need = max(
            abs(p.inertia_kg_m2 * alpha + passive_torque_n_m(p, rad_s(p, f / m))) for f in (f0, f1)
        )
        out.append(SectionTorque(move.name, k + 1, max(abs(f0), abs(f1)) / m, accel / m, need))
    return out


def run_torque_margin_n_m(
    trace,
    p: AxisParams,
    curve,
    safety_factor: float,
    window_s: float,
    t0: float | None = None,
    t1: float | None = None,
) -> float | None:
    """The smallest torque margin of a model run over ``[t0, t1]``: at every
    ``window_s`` along the command, the pull-out torque ``curve``
    (:class:`motor_metrics.CurvePoint`) at the command's speed / safety factor,
    less what the motion needs there (J alpha and the load's torques, from the
    command's speed and acceleration averaged over the window).  None when the
    span is shorter than two windows."""
    from codegen.motor.motor_metrics import torque_at

    t, cmd = trace.t, trace.cmd
    lo = t[0] if t0 is None else t0
    hi = t[-1] if t1 is None else t1
    marks, k = [], 0
    while lo + k * window_s <= hi + 1e-12:
        marks.append(lo + k * window_s)
        k += 1
    if len(marks) < 3:
        return None

    at = [cmd[min(len(t) - 1, bisect.bisect_left(t, m))] for m in marks]
    speeds = [(b - a) / window_s for a, b in itertools.pairwise(at)]  # full steps/s
    available, passive = torque_at(curve), passive_torque(p)
    inertia, rad = p.inertia_kg_m2, p.rad_per_full_step  # rad_s(p, v) = v * rad
    margin = math.inf
    for v0, v1 in itertools.pairwise(speeds):
        v = 0.5 * (v0 + v1)
        need = inertia * (((v1 - v0) / window_s) * rad) + passive(v * rad)
        here = available(v) / safety_factor - abs(need)
        if here < margin:  # min(margin, here)
            margin = here
    return margin


# -- a table on the model ------------------------------------------------------------


def table_events(axis: AxisTable, durations_s, t0: float = 0.0) -> list[tuple[float, int]]:
    """The pulses of ``axis`` as an ideal pulse output plays the table: each
    section's pulses at its frequency (linear within a ramp), the first one
    period after the previous section's last pulse (a seamless switch, as
    :mod:`runner.plant.pto` makes it), an idle section lasting its duration."""
    events: list[tuple[float, int]] = []
    t, t_planned = t0, t0
    for seg, dur in zip(axis.segments, durations_s):
        step = 1 if seg.forward else -1
        if seg.pulses:
            f0, f1 = seg.start_hz, seg.end_hz
            a = (f1 - f0) / (2.0 * dur)  # f(t) = f0 + 2 a t
            for k in range(1, seg.pulses + 1):
                # f0 t + a t^2 = k
                tk = k / f0 if abs(a) < 1e-12 else 2.0 * k / (f0 + math.sqrt(f0 * f0 + 4.0 * a * k))
                events.append((t + tk, step))
            t = events[-1][0]
        else:
            t = max(t, t_planned + dur)
        t_planned += dur
    return events


@dataclass(frozen=True)
class MoveResult:
    """One axis of one move played on the model (full steps)."""

    move: str
    axis: str
    pulses: int
    duration_s: float
    peak_lag_full_steps: float  # behind the field the drive applies
    loss: StepLoss
    overshoot_full_steps: float
    start_settle_s: float | None  # within the first section; None: not within it


def play_table(
    p: AxisParams, move: MoveTable, axis_name: str, settle_s: float = 0.1
) -> MoveResult | None:
    """Play one axis of ``move`` on the model from standstill and measure it;
    None if the axis has no pulse in the move."""
    events = table_events(getattr(move, axis_name), move.durations_s)
    if not events:
        return None
    axis = StepperAxis(p, record_every=1)
    t_stop = events[-1][0]
    axis.advance(t_stop + settle_s, events)
    tr = axis.trace
    direction = events[-1][1]
    first = next(s for s in getattr(move, axis_name).segments if s.pulses)
    # the start settles within the first section, at its constant command
    t_first = events[first.pulses - 1][0]
    return MoveResult(
        move.name,
        axis_name,
        len(events),
        t_stop,
        peak_field_lag_full_steps(tr),
        steps_lost(tr),
        overshoot_full_steps(tr, t_stop, direction),
        start_settle_s(tr, 0.0, t_first, 1.0 / first.start_hz),
    )


# -- the oscillation's damping ------------------------------------------------


def single_step_ringdown(p: AxisParams, span_s: float = 0.04, record_every: int = 1) -> Trace:
    """One full step commanded at t = 0 from standstill (``microstepping``
    events at once), the rotor left to settle for ``span_s``: the transient
    whose decay the damping ratio describes."""
    axis = StepperAxis(p, record_every=record_every)
    axis.advance(span_s, [(0.0, 1)] * p.microstepping)
    assert axis.trace is not None  # record_every is given
    return axis.trace


def log_decrement_zeta(trace: Trace, t_from: float = 0.0, peaks: int = 3) -> float | None:
    """The damping ratio of a ring-down from the logarithmic decrement of
    successive half-cycle extrema of the error ``pos - cmd`` (the held
    step is the equilibrium when no load acts): with
    ``delta = ln(a_k / a_k+1)`` over half a period, ``zeta = delta /
    sqrt(pi^2 + delta^2)``.  The first ``peaks`` extrema after ``t_from`` are
    used (None when fewer than two are found)."""
    err = [p - c for p, c, t in zip(trace.pos, trace.cmd, trace.t, strict=True) if t >= t_from]
    extrema = []
    for k in range(1, len(err) - 1):
        peak = abs(err[k]) >= abs(err[k - 1]) and abs(err[k]) > abs(err[k + 1])
        if peak and err[k - 1] * err[k] > 0 and err[k + 1] * err[k] > 0:
            extrema.append(abs(err[k]))
            if len(extrema) == peaks:
                break
    if len(extrema) < 2:
        return None
    delta = math.log(extrema[0] / extrema[-1]) / (len(extrema) - 1)
    return delta / math.sqrt(math.pi**2 + delta**2)
