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
- The PLC's pulse-output feedback is what the drives have done: ``Count`` is
  the generator's count one SYNC period late (the drive reaches each target
  one period after it is sent), so a move is Done when the drive is there
  and every move ends on the pulse it ends on with a pulse train;
  ``Running`` while the generator or a drive's step output still moves.
- The PLC's CAN inputs of the drives: ``Drives402``, each drive's
  statusword, position actual, following error and heartbeat (lost after
  three producer periods).  ``XDriveReset``/``YDriveReset`` make the master
  reset a drive's fault; it then goes on from where the motor is.
"""

from __future__ import annotations

from codegen.errors import PickarmError
from runner.can.cia402.drive import EmulatedDrive
from runner.can.cia402.master import DriveMaster
from runner.can.cia402.network import DriveBus
from runner.can.interfaces import BusSpec
from runner.plant.base import Plant, Value
from runner.plant.pto import UDINT_MOD, PulseOutput
from runner.signals import AXES, axis_registers, names

_REGISTERS = {axis: names(axis_registers(axis)) for axis in AXES}


class Cia402Plant(Plant):
    def __init__(self, inner: Plant, params, config, dt: float, injector=None, log=None) -> None:
        can_config = config.can
        spec = BusSpec(can_config.drive_interface, can_config.drive_channel, can_config.drive_bitrate)
        if not spec.virtual:
            raise PickarmError(f"--drive cia402: the emulated drives run on the virtual bus, not {spec}")
        sync_s = float(can_config.sync_period_s)
        scans = sync_s / dt
        if abs(scans - round(scans)) > 1e-6 or round(scans) < 1:
            raise PickarmError(f"can.sync_period_s {sync_s:g} s must be a whole number of "
                               f"plc.scan_time_s ({dt:g} s)")
        self.inner = inner
        self.dt = dt
        self.sync_scans = round(scans)
        self.sync_s = sync_s
        self._spm = params.steps_per_m
        self._home = params.home_steps()
        window = max(1, round(config.plc.following_window_full_steps * config.drive.microstepping))
        self.bus = DriveBus(spec, log)
        try:
            self.generator = {a: PulseOutput(params.max_pulse_hz, 0, log=False) for a in AXES}
            self.drives = {a: EmulatedDrive(i + 1, self.bus.drives, lambda i=i: self._actual(i))
                           for i, a in enumerate(AXES)}
            # the master reads the same EDS: its dictionary, resolved for the node, is the drive's
            self.masters = {a: DriveMaster(i + 1, self.bus.master, self.drives[a].node.object_dictionary)
                            for i, a in enumerate(AXES)}
            for axis in AXES:
                self.drives[axis].boot()
            for axis in AXES:
                self.masters[axis].bring_up(window, sync_s)
            if injector is not None:
                for axis in AXES:
                    task = self.drives[axis].node.nmt._send_task
                    task.paused = lambda ts, axis=axis: injector.drive_heartbeat_lost(axis, ts)
        except BaseException:
            self.bus.close()
            raise
        self._offset = {a: 0 for a in AXES}           # target = generator + offset (a reset re-bases it)
        self._feed = {a: 0 for a in AXES}             # the PLC's Count: the generator's, a SYNC late
        self._sampled = {a: 0 for a in AXES}
        self._enabled = {a: False for a in AXES}
        self._registers = {a: (False, 0.0, True, 0, 0.0, True, 0, False) for a in AXES}
        self._inner_inputs = dict(inner.initial_inputs())
        self._reset_was = {a: False for a in AXES}
        self._k = 0

    # -- the drives' side ---------------------------------------------------------------
    def _actual(self, i: int) -> int:
        return round(self.inner.position_m()[i] * self._spm) - self._home[i]

    def _sync(self) -> None:
        for axis in AXES:
            gen = self.generator[axis]
            self._feed[axis] = self._sampled[axis]
            self._sampled[axis] = gen.count
            self.masters[axis].send_target(gen.position + self._offset[axis])
        self.bus.master.sync.transmit()
        for axis in AXES:
            delta = self.drives[axis].segment()
            # the step output's Count, which restarts at 0 when its Enable rises
            count = int(self._inner_inputs[axis.upper() + "Count"]) if self._registers[axis][0] else 0
            if not delta:
                # standing still (or off): the output off, so that the queued rate is dropped
                self._registers[axis] = (False, 0.0, True, 0, 0.0, True, 0, False)
            else:
                # the segment's pulses evenly over the period, the last at its end; the same
                # rate queued behind it, so that the next period's segment follows on
                # without a stop and a start (it replaces the queue at the period's start)
                f, forward = abs(delta) / self.sync_s, delta > 0
                self._registers[axis] = (True, f, forward, (count + abs(delta)) % UDINT_MOD, f, forward, 1, True)

    def _resets(self, outputs: dict) -> None:
        for axis in AXES:
            want = bool(outputs.get(axis.upper() + "DriveReset", False))
            if want and not self._reset_was[axis] and self.masters[axis].node.is_faulted():
                self.masters[axis].reset_fault()
                # enabled again where the motor stands: the targets go on from there
                self._offset[axis] = self.drives[axis].demand - self.generator[axis].position
            self._reset_was[axis] = want

    # -- Plant --------------------------------------------------------------------------
    def initial_inputs(self) -> dict[str, Value]:
        return self._inputs(self._inner_inputs)

    def apply(self, outputs: dict[str, Value], t_s: float, dt_s: float) -> dict[str, Value]:
        self.bus.t = t_s
        self._resets(outputs)
        if self._k % self.sync_scans == 0:
            self._sync()
        self._k += 1
        for axis in AXES:                             # a rising Enable restarts the PLC's Count at 0
            enable = bool(outputs[_REGISTERS[axis][0]])
            if enable and not self._enabled[axis]:
                self._feed[axis] = self._sampled[axis] = 0
            self._enabled[axis] = enable
        self.bus.run_periodic(t_s)
        drive_out = dict(outputs)
        for axis in AXES:
            drive_out.update(zip(_REGISTERS[axis], self._registers[axis]))
        self._inner_inputs = self.inner.apply(drive_out, t_s, dt_s)
        for axis in AXES:
            self.generator[axis].apply(t_s, dt_s, *(outputs[name] for name in _REGISTERS[axis]))
        return self._inputs(self._inner_inputs, t_s + dt_s)

    def _inputs(self, inner: dict, t: float = 0.0) -> dict[str, Value]:
        out = dict(inner)
        for axis in AXES:
            a = axis.upper()
            master = self.masters[axis]
            out[a + "Count"] = self._feed[axis]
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
        return {"sync_period_s": self.sync_s, "frames": self.bus.frames,
                "emcy": {a: [f"0x{code:04X} at {t:.3f} s" for t, code in self.masters[a].emcys] for a in AXES},
                "drive_states": {a: self.masters[a].node.state for a in AXES}}

    def close(self) -> None:
        self.bus.close()
