"""A deterministic emulation of a polled exchange, in process: the network
plant's service at wall pace (:class:`runner.io.service.PlantService`,
ticked once a scan), one command record taken and one status returned every
``n`` scans, through the map's codec, with pickarm's master's adapter
(:class:`runner.io.remote.ModbusPlant`: StartSeq at Enable's rising edge,
Count and Running hidden until the plant echoes it).  No network, no wall
clock: the same run every time, so the wall-pace behaviour of a section can
be measured without a loaded machine's jitter (docs/benchmarks.md)."""

from __future__ import annotations

from runner.io import modbus_map as mm
from runner.io.service import PlantService
from runner.plant.base import Plant
from runner.signals import PLANT_INPUTS, PLANT_OUTPUTS, RAMP_OUTPUTS, names

_INPUTS = names(PLANT_INPUTS)
_RECORD = names(PLANT_OUTPUTS) + names(RAMP_OUTPUTS)


class PolledPlant(Plant):
    """The plant behind a bus polled every ``n`` scans (module docstring)."""

    def __init__(self, plant: Plant, scan_time_s: float, n: int) -> None:
        self.n = n
        self.service = PlantService(plant, scan_time_s, "wall")
        self._start = {"X": 0, "Y": 0}
        self._was = {"X": False, "Y": False}
        self._scans = 0
        self._exchange = 0
        self._status = mm.decode(mm.STATUS, self.service.status)
        self.records = 0

    def initial_inputs(self) -> dict:
        return self._inputs()

    def apply(self, outputs: dict, t_s: float, dt_s: float) -> dict:
        for a in ("X", "Y"):
            enable = bool(outputs[f"{a}Enable"])
            if enable and not self._was[a]:
                self._start[a] = (self._start[a] + 1) & 0xFFFF
            self._was[a] = enable
        if self._scans % self.n == 0:
            self._exchange = (self._exchange + 1) & 0xFFFF
            record = {k: outputs[k] for k in _RECORD}
            record.update(
                Exchange=self._exchange, XStartSeq=self._start["X"], YStartSeq=self._start["Y"]
            )
            assert self.service.take(mm.encode(mm.COMMAND, record)) is None
            self._status = mm.decode(mm.STATUS, self.service.status)
            self.records += 1
        self.service.tick(t_s)
        self._scans += 1
        return self._inputs()

    def _inputs(self) -> dict:
        inputs = {k: self._status[k] for k in _INPUTS}
        for a in ("X", "Y"):
            if self._status[f"{a}StartSeq"] != self._start[a]:
                inputs[f"{a}Count"] = 0
                inputs[f"{a}Running"] = False
        inputs["CanBusState"] = 0
        return inputs

    def position_m(self) -> tuple[float, float]:
        return self.service.plant.position_m()

    def state(self):
        return self.service.plant.state()

    def summary(self):
        return None


def polled_run(config, n: int, tmp_path, monkeypatch, backend: str = "matiec", rows: int = 2):
    """``simulate`` of ``config`` with the plant behind a bus polled every ``n`` scans."""
    from runner.io.transports import IoSpec
    from runner.plant.gantry import Gantry
    from runner.sim import run
    from runner.sim.run import SimOptions, simulate

    made: list[PolledPlant] = []

    def io_plant(options, cfg):
        made.append(PolledPlant(Gantry.from_config(cfg), float(cfg.plc.scan_time_s), n))
        return made[0]

    monkeypatch.setattr(run, "io_plant", io_plant)
    spec = IoSpec("modbus", "emulated", 1, "wall")
    result = simulate(
        config, SimOptions(rows=rows, backend=backend, io=spec, build_dir=tmp_path / "build")
    )
    return result, made[0]
