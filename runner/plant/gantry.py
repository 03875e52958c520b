"""The kinematic two-axis ball-screw gantry: the plant of the soft PLC.

Each axis is a stepper motor on a ball screw driven by one pulse output
(:mod:`runner.plant.pto`): one pulse is one step, ``steps_per_rev x microstepping``
steps per ``lead_m`` of travel.  The model is kinematic: the carriage follows
every pulse the motor takes, instantly (the dynamic plant,
:mod:`runner.plant.dynamic`, puts a motor model behind the same pulse
outputs).  Around the axes: normally closed travel limit switches, the
gripper, the tray drive, the E-stop chain, fault injection, and per axis an
optional encoder (``load.<axis>.encoder_counts_per_rev``), here an ideal one
counting from the carriage's steps since power-up.

World frame: X from the pick point towards the drop positions, Y up from the
tray bottom.  Power-up position: home, above the pick point at tray-mouth
height, where the PLC's pick-and-drop sequence starts.

The E-stop here only opens the ``EStopOk`` input: cutting the pulse outputs is
the PLC's job, and the fault tests check that it does.

This is the reference model; ``runner/csim/plant.c`` is its C twin
(:class:`runner.plant.c_gantry.CGantry`), and both report their state as
:class:`runner.plant.records.GantryState`.
"""

from __future__ import annotations

from operator import itemgetter
from typing import TYPE_CHECKING

from runner.plant.base import Plant, Value
from runner.plant.faults import (
    DriveBlocked,
    EStop,
    Fault,
    LimitTrip,
    LostPulses,
    fault_label,
    unfired,
)
from runner.plant.pto import PulseOutput
from runner.plant.records import GantryLog, GantryParams, GantryState
from runner.signals import PLANT_AUX_OUTPUTS, REGISTERS, axis_signals, names

if TYPE_CHECKING:  # typing only: the kinematic gantry needs no motor model
    from codegen.motor.stepper import AxisParams

_X_REGISTERS = itemgetter(*names(axis_signals("x", REGISTERS)))
_Y_REGISTERS = itemgetter(*names(axis_signals("y", REGISTERS)))
_AUX = itemgetter(*names(PLANT_AUX_OUTPUTS))


class Gantry(Plant):
    """Two pulse outputs on ball screws, limit switches, gripper, tray drive."""

    #: The motor models of X and Y for the C twin (runner.plant.c_gantry.CGantry): none,
    #: a step per pulse; the dynamic gantry has its two.
    motor_params: tuple[AxisParams, ...] | None = None

    def __init__(
        self, params: GantryParams, faults: tuple[Fault, ...] = (), log_pulses: bool = True
    ):
        self.params = params
        hx, hy = params.home_steps()
        self.x = PulseOutput(params.max_pulse_hz, hx, log=log_pulses)
        self.y = PulseOutput(params.max_pulse_hz, hy, log=log_pulses)
        self.faults = tuple(faults)
        # in time order (a stable sort): with several E-stops pressed, the
        # earliest is the one the log names, as in the C twin
        self._pending = sorted(self.faults, key=lambda f: f.at_s)
        self._estops = tuple(f for f in self._pending if isinstance(f, EStop))
        self._trips = tuple(f for f in self._pending if isinstance(f, LimitTrip))
        self.log = GantryLog()
        self.gripper_closed = False
        self.rows_advanced = 0
        self._tray_since: float | None = None
        self._tray_done = False
        # the switch opens at the first whole step beyond the travel end
        self._x_limits, self._y_limits = params.limit_steps()
        self._limit_ok = {"x": True, "y": True}
        self._has_run = False
        self._home = (hx, hy)
        self._encoders = any(params.encoder_counts)

    @classmethod
    def from_config(cls, config, faults: tuple[Fault, ...] = ()) -> Gantry:
        """The kinematic plant of ``config``."""
        return cls(GantryParams.from_config(config), faults)

    # -- Plant ------------------------------------------------------------
    def initial_inputs(self) -> dict[str, Value]:
        return self._inputs(0.0)

    def position_m(self) -> tuple[float, float]:
        s = self.params.steps_per_m
        return self.x.position / s, self.y.position / s

    def apply(self, outputs: dict[str, Value], t_s: float, dt_s: float) -> dict[str, Value]:
        return self._inputs(self._machine(outputs, t_s, dt_s))

    def _machine(self, outputs: dict[str, Value], t_s: float, dt_s: float) -> float:
        """Faults, pulse outputs, gripper and tray over the interval; its end."""
        self._has_run = True
        if self._pending and self._pending[0].at_s <= t_s:
            self._activate(t_s)
        self.x.apply(t_s, dt_s, *_X_REGISTERS(outputs))
        self.y.apply(t_s, dt_s, *_Y_REGISTERS(outputs))
        t_end = t_s + dt_s
        gripper, advance = _AUX(outputs)
        if gripper != self.gripper_closed:
            self.gripper_closed = bool(gripper)
            self.log.gripper.append((t_s, bool(gripper)))
        if advance or self._tray_since is not None:
            self._tray(bool(advance), t_s, t_end)
        return t_end

    def state(self) -> GantryState:
        """The gantry now, as a record that shares nothing with the model."""
        log = self.log
        return GantryState(
            self.params,
            self.faults,
            self.x.state(),
            self.y.state(),
            GantryLog(
                dict(log.fault_times),
                list(log.gripper),
                list(log.tray_advances),
                list(log.limit_open),
            ),
            self.gripper_closed,
            self.rows_advanced,
        )

    @property
    def has_run(self) -> bool:
        """Whether :meth:`apply` was called: the gantry is no longer at power-up."""
        return self._has_run

    @property
    def unfired_faults(self) -> list[Fault]:
        """The injected faults whose time has not come yet."""
        return unfired(self.faults, self.log.fault_times)

    # -- pieces -------------------------------------------------------------
    def _activate(self, t_s: float) -> None:
        """Start every fault whose time has come (at the interval boundary)."""
        while self._pending and self._pending[0].at_s <= t_s:
            fault = self._pending.pop(0)
            self.log.fault_times.setdefault(fault_label(fault), t_s)
            if isinstance(fault, DriveBlocked):
                getattr(self, fault.axis).blocked = True
            elif isinstance(fault, LostPulses):
                getattr(self, fault.axis).lose_pulses(fault.pulses)

    def _tray(self, advance: bool, t_s: float, t_end: float) -> None:
        """TrayAdvance held TRUE runs the drive; TrayDone after the advance time,
        held until TrayAdvance falls (a level handshake)."""
        if advance:
            if self._tray_since is None:
                self._tray_since = t_s
            if (
                not self._tray_done
                and t_end - self._tray_since >= self.params.tray_advance_time_s - 1e-12
            ):
                self._tray_done = True
                self.rows_advanced += 1
                self.log.tray_advances.append(t_end)
        else:
            self._tray_since = None
            self._tray_done = False

    def _estop_ok(self, t: float) -> bool:
        for f in self._estops:
            if f.at_s <= t and (f.release_s is None or t < f.release_s):
                self.log.fault_times.setdefault("estop", f.at_s)
                return False
        return True

    def _limit_ok_at(self, axis: str, pos: float, t: float) -> bool:
        lo, hi = self._x_limits if axis == "x" else self._y_limits
        ok = lo <= pos <= hi
        for f in self._trips:
            if f.axis == axis and f.at_s <= t and (f.release_s is None or t < f.release_s):
                ok = False
        if not ok and self._limit_ok[axis]:
            self.log.limit_open.append((t, axis))
        self._limit_ok[axis] = ok
        return ok

    def _positions(self) -> tuple[float, float]:
        """Where the carriage stands, pulses from the origin: a step per pulse."""
        return self.x.position, self.y.position

    def _inputs(self, t: float) -> dict[str, Value]:
        x, y = self.x, self.y
        xp, yp = self._positions()
        xl, yl = self._x_limits, self._y_limits
        if (
            self._trips
            or not (xl[0] <= xp <= xl[1] and yl[0] <= yp <= yl[1])
            or not (self._limit_ok["x"] and self._limit_ok["y"])
        ):
            x_ok, y_ok = self._limit_ok_at("x", xp, t), self._limit_ok_at("y", yp, t)
        else:
            x_ok = y_ok = True  # the common case: inside the travel, no trips
        return {
            "EStopOk": self._estop_ok(t) if self._estops else True,
            "XLimitOk": x_ok,
            "YLimitOk": y_ok,
            "TrayDone": self._tray_done,
            "XRunning": x.running,
            "YRunning": y.running,
            "XCount": x.count,
            "YCount": y.count,
            "XEncoder": self._encoder_count(0, xp),
            "YEncoder": self._encoder_count(1, yp),
        }

    def _encoder_count(self, axis: int, position: float) -> int:
        """The ideal encoder: counts from the carriage's steps since power-up
        (0 without an encoder)."""
        if not self._encoders:
            return 0
        return self.params.encoder_count(axis, int(position) - self._home[axis])  # whole steps here
