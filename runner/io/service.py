"""The plant behind the register map, without the network: records in,
status out (:mod:`runner.io.modbus_map`).

:class:`PlantService` owns a :class:`runner.plant.base.Plant` and its pulse
outputs, like a remote pulse-train module: the PLC's command records set the
section registers, the plant runs them, and the status block reports counts,
switches and encoders.  Two paces:

* ``lockstep``: each new record (a new ``Exchange``) runs the plant one scan
  interval, ``t = n * scan_time``, so the run is the in-process run's.
* ``wall``: :meth:`PlantService.tick` runs the plant one interval on the
  latest record, called at real-time pace by the server; a record older than
  the watchdog time is replaced by all outputs off (the axes stop).  The
  pulse module plays each ramp section itself from the section the record
  carries (:mod:`runner.io.ramp`), not the PLC's per-scan frequency.

Edges are taken by sequence number only: a new ``XStartSeq`` with Enable high
is Enable's rising edge; when the plant never saw Enable low (a missed poll in
``wall`` pace), it is given a zero-length interval with Enable low first, so
that Count restarts at 0.  Enable high under the number of a start that has
ended (Enable was low in a record since, or the watchdog cut the outputs) is
not an edge: a record torn between two scans of the PLC (a new Enable beside
the old number) would otherwise start a section the PLC has not numbered, and
the PLC, waiting for its own number's echo, would start it again.  Such an
output is held off until a new number comes (``unnumbered_rises``).  A new
number with Enable low (a start that ended between two records) is not taken:
the plant never played it, and the Count it reports is still the old start's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from runner.io import modbus_map as mm
from runner.io.ramp import AxisRamp
from runner.plant.base import Plant
from runner.signals import PLANT_OUTPUTS, RAMP_OUTPUTS, names

PACES = ("lockstep", "wall")

_OUTPUT_NAMES = names(PLANT_OUTPUTS)
_RAMP_NAMES = names(RAMP_OUTPUTS)


def safe_outputs() -> dict:
    """Every plant output off: no pulses, gripper open, tray still."""
    out: dict = {}
    for s in PLANT_OUTPUTS + RAMP_OUTPUTS:
        out[s.name] = False if s.iec_type == "BOOL" else (0.0 if s.iec_type == "REAL" else 0)
    return out


@dataclass
class ServiceStats:
    records: int = 0  # records acted on
    repeats: int = 0  # records with an Exchange already acted on (retries)
    refused: int = 0  # records refused (out of range)
    ticks: int = 0  # plant intervals run
    watchdog_trips: int = 0
    edges_inserted: int = 0
    unnumbered_rises: int = 0  # records whose Enable was held off: no new number
    plc: dict = field(default_factory=dict)  # the PLC's status words, last record


class PlantService:
    """The plant of one session, fed by command records (module docstring)."""

    def __init__(
        self,
        plant: Plant,
        scan_time_s: float,
        pace: str = "lockstep",
        watchdog_s: float | None = None,
        operator=None,
    ) -> None:
        if pace not in PACES:
            raise ValueError(f"pace must be one of {PACES}")
        self.plant = plant
        self.dt = float(scan_time_s)
        self.pace = pace
        self.watchdog_s = watchdog_s
        self.stats = ServiceStats()
        self._exchange: int | None = None
        self._start = {"X": 0, "Y": 0}  # the StartSeq of the record taken
        self._echo = {"X": 0, "Y": 0}  # ... and of the one the plant has run
        self._enabled = {"X": False, "Y": False}  # Enable in the last interval run
        self._live = {"X": False, "Y": False}  # the start numbered _start still holds
        self._outputs = safe_outputs()
        # wall pace: the pulse module that plays each section's ramp itself
        self.ramps = {a: AxisRamp(a) for a in ("X", "Y")}
        self._record_at: float | None = None
        self.last_command = [0] * mm.COMMAND.size
        # the operator panel (runner.sim.loop.Operator) for a master without a
        # script of its own, such as OpenPLC: Start, Stop, Reset, RowsRequest
        self.operator = operator
        self.panel = operator.inputs(0.0, self.dt, False, False) if operator else {}
        self.inputs = dict(plant.initial_inputs())
        self.status = self._status()

    @property
    def t(self) -> float:
        return self.stats.ticks * self.dt

    # -- records ------------------------------------------------------------
    def take(self, registers, now: float = 0.0) -> str | None:
        """Take one command record; the reason it is refused (None: taken).
        ``now``: the server's clock, for the watchdog."""
        why = mm.check(mm.COMMAND, registers)
        if why is not None:
            self.stats.refused += 1
            return why
        values = mm.decode(mm.COMMAND, registers)
        self.last_command = list(registers)
        self._record_at = now
        if values["Exchange"] == self._exchange:
            self.stats.repeats += 1
            return None
        self._exchange = values["Exchange"]
        self.stats.records += 1
        self.stats.plc = {k: values[k] for k in mm.PLC_STATUS_WORDS}
        outputs = {n: values[n] for n in _OUTPUT_NAMES + _RAMP_NAMES}
        for a in ("X", "Y"):
            enable, seq = f"{a}Enable", values[f"{a}StartSeq"]
            if not outputs[enable]:
                self._live[a] = False
            elif seq != self._start[a]:
                if self._enabled[a]:
                    # the PLC's Enable fell and rose between two records: the
                    # edge the plant did not see, as a zero-length interval
                    # with it low
                    low = dict(self._outputs)
                    low[enable] = False
                    self.plant.apply(low, self.t, 0.0)
                    self.stats.edges_inserted += 1
                self._start[a] = seq
                self._live[a] = True
            elif not self._live[a]:
                outputs[enable] = False  # no new number: not an edge (module docstring)
                self.stats.unnumbered_rises += 1
        self._outputs = outputs
        if self.pace == "lockstep":
            self._step()
        else:
            self.status = self._status()
        return None

    def tick(self, now: float) -> None:
        """``wall`` pace: one interval on the latest record (or all off when
        it is older than the watchdog time)."""
        if (
            self.watchdog_s is not None
            and self._record_at is not None
            and now - self._record_at > self.watchdog_s
        ):
            if any(self._outputs[f"{a}Enable"] for a in ("X", "Y")):
                self.stats.watchdog_trips += 1
            self._outputs = safe_outputs()
            self._live = {"X": False, "Y": False}  # a cut start is not resumed
        self._step()

    def _step(self) -> None:
        outputs = self._outputs
        for a in ("X", "Y"):
            self._enabled[a] = bool(outputs[f"{a}Enable"])
        if self.pace == "wall":  # lockstep plays the PLC's frequencies, as in process
            for a, ramp in self.ramps.items():
                count = int(self.inputs[f"{a}Count"])
                outputs = ramp.registers(outputs, self._start[a], count, self.dt)
        self.inputs = self.plant.apply(outputs, self.t, self.dt)
        if self.pace == "wall":
            for a, ramp in self.ramps.items():
                ramp.after(int(self.inputs[f"{a}Count"]), bool(self.inputs[f"{a}Running"]), self.dt)
        # only now does the Count belong to the start the record numbered
        self._echo = dict(self._start)
        self.stats.ticks += 1
        if self.operator is not None:  # the panel for the next scan, as the scan loop's
            plc = self.stats.plc
            self.panel = self.operator.inputs(
                self.t, self.dt, bool(plc.get("Fault")), bool(plc.get("SeqBusy"))
            )
        self.status = self._status()

    def _status(self) -> list[int]:
        values = dict(self.inputs)
        values.update(self.panel)
        values["Exchange"] = self._exchange or 0
        values["XStartSeq"] = self._echo["X"]
        values["YStartSeq"] = self._echo["Y"]
        values["PlantScans"] = self.stats.ticks
        return mm.encode(mm.STATUS, values)
