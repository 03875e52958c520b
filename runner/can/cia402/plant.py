"""``--drive cia402``: each axis a CiA 402 drive on the drives' CANopen bus.

:class:`Cia402Plant` is a :class:`runner.plant.base.Plant` wrapped around the
plant that runs (the kinematic gantry, or any other behind the interface):

- The PLC's pulse outputs play as positions.  Its registers drive a
  pulse-output model (:class:`runner.plant.pto.PulseOutput`, the master's
  position generator: the table played as positions); at every SYNC the
  master sends the generator's position as the drive's target (RPDO2), then
  the SYNC.
- Each drive steps its motor along its demand, a straight line to the target
  over the SYNC period, through the wrapped plant's step output: the motor,
  its limits and its faults are the wrapped plant's.  Its position actual
  value (TPDO2) is the wrapped plant's position (``Plant.position_m``), so a
  motor that loses steps shows as a following error, and beyond the window
  as EMCY 0x8611 and a drive in FAULT.
- The PLC's pulse-output feedback is what the drives have done: the drive
  reaches each target one SYNC period after it is sent, and ``Count`` is the
  generator's count along the drive's way there (exact at the period's end),
  so a move is Done when the drive is there and every move ends on the pulse
  it ends on with a pulse train; ``Running`` while the generator or a
  drive's step output still moves.  When the PLC cuts an output with pulses
  it has not counted yet (a fault), the master halts the drive (controlword
  bit 8) where its step output is, so the PLC's count is where the axis
  stands, and the next move goes on from there.
- The PLC's CAN inputs of the drives: ``Drives402``, each drive's
  statusword, position actual, following error and heartbeat (lost after
  three producer periods).  ``XDriveReset``/``YDriveReset`` make the master
  reset a drive's fault; it then goes on from where the motor is.
"""

from __future__ import annotations

import functools
from typing import Any

from codegen.errors import PickarmError
from runner.can.cia402.drive import EmulatedDrive
from runner.can.cia402.master import DriveMaster
from runner.can.cia402.network import DriveBus
from runner.can.interfaces import BusSpec
from runner.plant.base import Plant, Value
from runner.plant.pto import UDINT_MOD, PulseOutput
from runner.signals import AXES, REGISTERS, axis_signals, names

_REGISTERS = {axis: names(axis_signals(axis, REGISTERS)) for axis in AXES}


def check_sync_period(sync_s: float, tables, dt: float) -> None:
    """Refuse a SYNC period the PLC's section supervision cannot follow: a
    drive's position counts reach the PLC up to one SYNC period after the
    pulses were due (the target is taken at a SYNC and played over the next
    period), and a section may overrun its planned time by half of it plus
    two scans (plc/README.md, LimitUs) before the PLC latches ERR_TIMEOUT.
    So the period is at most half the shortest planned section plus two scans
    (measured: the default plan's 100.5 ms sections run at 50 ms and fault
    at 70 ms)."""
    durations = [d for move in tables.moves() for d in move.durations_s if d > 0]
    if not durations:
        return
    shortest = min(durations)
    limit = 0.5 * shortest + 2 * dt
    if sync_s > limit + 1e-12:
        raise PickarmError(
            f"can.sync_period_s {sync_s:g} s is too long for --drive cia402: the drives' "
            f"positions lag up to a SYNC period, and the PLC's section supervision allows "
            f"half the shortest planned section ({shortest * 1e3:.4g} ms) plus two scans: "
            f"at most {limit:.4g} s"
        )


class Cia402Plant(Plant):
    def __init__(self, inner: Plant, params, config, dt: float, injector=None, log=None) -> None:
        can_config = config.can
        spec = BusSpec(
            can_config.drive_interface, can_config.drive_channel, can_config.drive_bitrate
        )
        if not spec.virtual:
            raise PickarmError(
                f"--drive cia402: the emulated drives run on the virtual bus, not {spec}"
            )
        sync_s = float(can_config.sync_period_s)
        scans = sync_s / dt
        if abs(scans - round(scans)) > 1e-6 or round(scans) < 1:
            raise PickarmError(
                f"can.sync_period_s {sync_s:g} s must be a whole number of "
                f"plc.scan_time_s ({dt:g} s)"
            )
        self.inner = inner
        self.dt = dt
        self.sync_scans = round(scans)
        self.sync_s = sync_s
        self.bitrate = can_config.drive_bitrate
        self._spm = params.steps_per_m
        self._home = params.home_steps()
        window = max(1, round(config.plc.following_window_full_steps * config.drive.microstepping))
        self.bus = DriveBus(spec, log)
        try:
            self.generator = {a: PulseOutput(params.max_pulse_hz, 0, log=False) for a in AXES}
            self.drives = {
                a: EmulatedDrive(
                    i + 1,
                    self.bus.drives,
                    functools.partial(self._actual, i),
                    functools.partial(self._stepped, a),
                )
                for i, a in enumerate(AXES)
            }
            # the master reads the same EDS: its dictionary, resolved for the node, is the drive's
            self.masters = {
                a: DriveMaster(i + 1, self.bus.master, self.drives[a].node.object_dictionary)
                for i, a in enumerate(AXES)
            }
            for axis in AXES:
                self.drives[axis].boot()
            for axis in AXES:
                self.masters[axis].bring_up(window, sync_s)
            if injector is not None:
                for axis in AXES:
                    task: Any = self.drives[axis].node.nmt._send_task
                    task.paused = lambda ts, axis=axis: injector.drive_heartbeat_lost(axis, ts)
        except BaseException:
            self.bus.close()
            raise
        self._offset = dict.fromkeys(AXES, 0)  # target = generator + offset (re-based after a halt)
        self._c0 = dict.fromkeys(AXES, 0)  # the generator's Count where the drive's segment starts
        self._c1 = dict.fromkeys(AXES, 0)  # ... and where it ends
        self._seg = dict.fromkeys(
            AXES, (0, 0, 0)
        )  # the segment: (|pulses|, step Count at its start, start position)
        self._halted = dict.fromkeys(AXES, False)
        self._enabled = dict.fromkeys(AXES, False)
        self._rose = dict.fromkeys(AXES, False)
        self._registers = dict.fromkeys(AXES, (False, 0.0, True, 0, 0.0, True, 0, False))
        self._inner_inputs = dict(inner.initial_inputs())
        self._reset_was = dict.fromkeys(AXES, False)
        self._k = 0

    # -- the drives' side ---------------------------------------------------------------
    def _actual(self, i: int) -> int:
        return round(self.inner.position_m()[i] * self._spm) - self._home[i]

    def _done_in_segment(self, axis: str) -> int:
        """Pulses the step output has played of the drive's segment now."""
        pulses, count0, _ = self._seg[axis]
        if not pulses or not self._registers[axis][0]:
            return pulses if self._registers[axis][0] else 0
        return min(pulses, max(0, int(self._inner_inputs[axis.upper() + "Count"]) - count0))

    def _stepped(self, axis: str) -> int:
        """Where the step output has taken the motor: the segment's start and its pulses played."""
        pulses, _, start = self._seg[axis]
        done = self._done_in_segment(axis)
        return start + (done if self._registers[axis][2] else -done) if pulses else start

    def _feed(self, axis: str) -> int:
        """The PLC's Count: the generator's, along the drive's segment (its pulses
        played scaled to the generator's count), so a move is Done when the drive
        is there."""
        pulses = self._seg[axis][0]
        c0, c1 = self._c0[axis], self._c1[axis]
        if not pulses:
            return c0
        return c0 + (c1 - c0) * self._done_in_segment(axis) // pulses

    def _sync(self) -> None:
        for axis in AXES:
            if self._halted[axis]:
                continue
            gen = self.generator[axis]
            self._c0[axis] = self._feed(axis)
            # the generator restarts its Count in this interval when the PLC's Enable rose in it
            self._c1[axis] = 0 if self._rose[axis] else gen.count
            self.masters[axis].send_target(gen.position + self._offset[axis])
        self.bus.master.sync.transmit()
        for axis in AXES:
            delta = self.drives[axis].segment()
            start = self.drives[axis].demand
            # the step output's Count, which restarts at 0 when its Enable rises
            count = (
                int(self._inner_inputs[axis.upper() + "Count"]) if self._registers[axis][0] else 0
            )
            if not delta:
                # standing still (or off): the output off, so that the queued rate is dropped
                self._registers[axis] = (False, 0.0, True, 0, 0.0, True, 0, False)
                self._seg[axis] = (0, 0, start)
                if delta == 0:  # nothing to step: the drive is there already
                    self._c0[axis] = self._c1[axis]
                else:  # the drive's output is off: it stays short
                    self._c1[axis] = self._c0[axis]
            else:
                # the segment's pulses evenly over the period, the last at its end; the same
                # rate queued behind it, so that the next period's segment follows on
                # without a stop and a start (it replaces the queue at the period's start)
                f, forward = abs(delta) / self.sync_s, delta > 0
                self._registers[axis] = (
                    True,
                    f,
                    forward,
                    (count + abs(delta)) % UDINT_MOD,
                    f,
                    forward,
                    1,
                    True,
                )
                self._seg[axis] = (abs(delta), count, start)

    def _edges(self, outputs: dict) -> None:
        """The PLC's Enable of each axis: a fall with pulses it has not seen yet
        (an abort) halts the drive where its step output is, so that the PLC's
        count is where the motor stands; a rise restarts the Count at 0 and lets
        the drive go on from where it stands."""
        for axis in AXES:
            enable = bool(outputs[_REGISTERS[axis][0]])
            was, self._enabled[axis] = self._enabled[axis], enable
            self._rose[axis] = enable and not was
            if was and not enable and self._feed(axis) != self.generator[axis].count:
                feed = self._feed(axis)
                self.masters[axis].halt(True)
                self._halted[axis] = True
                self._registers[axis] = (False, 0.0, True, 0, 0.0, True, 0, False)
                self._seg[axis] = (0, 0, self.drives[axis].demand)
                self._c0[axis] = self._c1[axis] = feed
            elif enable and not was:
                if self._halted[axis]:
                    self.masters[axis].halt(False)
                    self._halted[axis] = False
                self._offset[axis] = self.drives[axis].demand - self.generator[axis].position
                self._c0[axis] = self._c1[axis] = 0
                if not self._seg[axis][0]:
                    self._seg[axis] = (0, 0, self.drives[axis].demand)

    def _resets(self, outputs: dict) -> None:
        for axis in AXES:
            want = bool(outputs.get(axis.upper() + "DriveReset", False))
            if want and not self._reset_was[axis] and self.masters[axis].node.is_faulted():
                self.masters[axis].reset_fault()
                self._halted[axis] = False
                # enabled again where the motor stands: the targets go on from there
                self._offset[axis] = self.drives[axis].demand - self.generator[axis].position
                self._seg[axis] = (0, 0, self.drives[axis].demand)
            self._reset_was[axis] = want

    # -- Plant --------------------------------------------------------------------------
    def initial_inputs(self) -> dict[str, Value]:
        return self._inputs(self._inner_inputs)

    def apply(self, outputs: dict[str, Value], t_s: float, dt_s: float) -> dict[str, Value]:
        self.bus.t = t_s
        self._resets(outputs)
        self._edges(outputs)
        if self._k % self.sync_scans == 0:
            self._sync()
        self._k += 1
        self.bus.run_periodic(t_s)
        drive_out = dict(outputs)
        for axis in AXES:
            drive_out.update(zip(_REGISTERS[axis], self._registers[axis]))
        self._inner_inputs = self.inner.apply(drive_out, t_s, dt_s)
        for axis in AXES:
            registers: list[Any] = [outputs[name] for name in _REGISTERS[axis]]
            self.generator[axis].apply(t_s, dt_s, *registers)
        return self._inputs(self._inner_inputs, t_s + dt_s)

    def _inputs(self, inner: dict, t: float = 0.0) -> dict[str, Value]:
        out = dict(inner)
        for axis in AXES:
            a = axis.upper()
            master = self.masters[axis]
            out[a + "Count"] = self._feed(axis)
            out[a + "Running"] = self.generator[axis].running or inner[a + "Running"]
            out[a + "DriveStatus"] = master.statusword
            out[a + "DriveActual"] = master.position_actual
            out[a + "DriveFollowing"] = master.following_error
            out[a + "DriveLost"] = master.heartbeat_lost(t)
        out["Drives402"] = True
        return out

    def position_m(self) -> tuple[float, float]:
        return self.inner.position_m()

    def state(self):
        return self.inner.state()

    def summary(self) -> dict:
        """What the drive bus did, for the run's report."""
        simulated = self._k * self.dt
        load = self.bus.bits / simulated if simulated > 0 else 0.0
        return {
            "sync_period_s": self.sync_s,
            "frames": self.bus.frames,
            "bitrate": self.bitrate,
            "bus_load_bit_s": round(load),
            "bus_load": round(load / self.bitrate, 4),
            "emcy": {
                a: [f"0x{code:04X} at {t:.3f} s" for t, code in self.masters[a].emcys] for a in AXES
            },
            "drive_states": {a: self.masters[a].node.state for a in AXES},
        }

    def close(self) -> None:
        self.bus.close()
        self.inner.close()
