"""The Modbus master's side: a :class:`runner.plant.base.Plant` whose machine
is a plant server across Modbus TCP (``pickarm simulate --io modbus://``).

Each :meth:`ModbusPlant.apply` is one scan's output image.  In ``lockstep``
pace every scan is one exchange: one FC 23 that writes the whole command
record (:data:`runner.io.modbus_map.COMMAND`) and reads the whole status
block's mirror, and the server runs one interval per record, so the run is
the in-process run.  In ``wall`` pace the scans keep to real time and an
exchange is made once per poll period; between polls the PLC sees the last
status, as on a real polled bus.

The adapter between the program's pulse-output interface and the map's
sequence-numbered records lives here (for OpenPLC it is the ST POU
``PA_NetAdapter`` of plc/openplc/openplc.st, which does the same): a rising
edge of an Enable adds 1 to its StartSeq, and until the plant echoes it the
PLC sees that axis's ``Count = 0`` and ``Running = FALSE``.

A lost server, a timeout, an exception reply or a reply that does not answer
the record (a wrong echo in lockstep, a wrong size) is a link failure: after
``retries`` resends of the same record (harmless: the plant acts once per
Exchange) the link is down for the rest of the run and the PLC's
``CanBusState`` is 2 from the next scan on, so the sequence latches
``ERR_BUS_OFF`` and its pulse outputs go off (bound: one scan after the
failed exchange, which itself ends within the timeout).

What the run is measured on: the plant server's own record (its
``--record`` file, ``--plant-record``), read after the session ends; or,
without it, the pulse trains the records command, played by a local
kinematic model fed the same decoded records and checked against the
plant's counts at every exchange (``count_mismatches``).
"""

from __future__ import annotations

import logging
import os
import pickle
import statistics
import struct
import time
from typing import Any

from codegen.errors import PickarmError
from runner.io import modbus_map as mm
from runner.plant.base import Plant
from runner.plant.records import GantryParams
from runner.signals import PLANT_INPUTS, PLANT_OUTPUTS, RAMP_OUTPUTS, names

logging.getLogger("pymodbus").addHandler(logging.NullHandler())
logging.getLogger("pymodbus").propagate = False

_INPUTS = names(PLANT_INPUTS)
_OUTPUTS = names(PLANT_OUTPUTS)
_RAMP = names(RAMP_OUTPUTS)  # the sections as planned, for the plant's pulse module
_AXES = ("X", "Y")


class LinkError(Exception):
    """One exchange failed (the reason is the message)."""


class ModbusPlant(Plant):
    """The plant across Modbus TCP (module docstring)."""

    def __init__(self, spec, config) -> None:
        from pymodbus.client import ModbusTcpClient

        self.spec = spec
        self.pace = spec.pace
        self.dt = float(config.plc.scan_time_s)
        self.poll_s = spec.poll_s if spec.pace == "wall" else self.dt
        timeout = spec.timeout_s
        if timeout is None:
            timeout = 1.0 if spec.pace == "lockstep" else mm.WALL_TIMEOUT_S
        self.timeout_s = timeout
        self.retries = 1
        self.address = f"{spec.host}:{spec.port}"
        self._client = ModbusTcpClient(
            spec.host, port=spec.port, timeout=timeout, retries=0, reconnect_delay=0
        )
        try:
            connected = self._client.connect()
        except OSError as exc:  # an address that does not resolve
            raise PickarmError(f"--io modbus://{self.address}: {exc.strerror or exc}") from None
        if not connected:
            raise PickarmError(f"--io modbus://{self.address}: no plant server answers")
        from runner.plant.gantry import Gantry

        self._observer = Gantry(GantryParams.from_config(config))
        self._exchange = 0
        self._start = dict.fromkeys(_AXES, 0)
        self._was = dict.fromkeys(_AXES, False)
        self._echo_start = dict.fromkeys(_AXES, 0)
        self._latency: list[float] = []
        self._tid = 0  # the FC 23 exchanges' transaction ids
        # wall pace: (PLC time of a record, the plant's time when it took it)
        self._clock: tuple[list[float], list[float]] = ([], [])
        self._retries = 0
        self._mismatches = 0
        self._lost_at: float | None = None
        self._lost_why: str | None = None
        self._wall0: float | None = None
        self._linked = False  # a record has been answered
        self._next_poll = 0.0
        self._record_mtime = self._mtime(spec.record)
        self._state: Any = None
        try:
            status = self._read_status()
        except LinkError as exc:
            self.close()
            raise PickarmError(f"--io modbus://{self.address}: {exc}") from None
        self._status = status
        self._inputs = self._plc_inputs(status)
        if status["PlantScans"] != 0 and self.pace == "lockstep":
            self.close()
            raise PickarmError(
                f"--io modbus://{self.address}: the plant has run {status['PlantScans']} "
                "intervals already; lockstep needs a plant at power-up (restart the server)"
            )

    # -- Plant ------------------------------------------------------------
    def initial_inputs(self) -> dict:
        return dict(self._inputs)

    def apply(self, outputs: dict, t_s: float, dt_s: float) -> dict:
        for a in _AXES:
            enable = bool(outputs[f"{a}Enable"])
            if enable and not self._was[a]:
                self._start[a] = (self._start[a] + 1) & 0xFFFF
            self._was[a] = enable
        if self.pace == "wall":
            self._keep_pace(t_s + dt_s)
        due = self.pace == "lockstep" or time.perf_counter() >= self._next_poll
        if self._lost_at is None and due:
            self._exchange = (self._exchange + 1) & 0xFFFF
            record = {n: outputs[n] for n in _OUTPUTS + _RAMP}
            record.update(
                {k: outputs.get(k, 0) for k in _PLC_STATUS},
                Exchange=self._exchange,
                XStartSeq=self._start["X"],
                YStartSeq=self._start["Y"],
            )
            registers = mm.encode(mm.COMMAND, record)
            try:
                self._status = self._exchange_record(registers)
            except LinkError as exc:
                self._lost_at, self._lost_why = t_s, str(exc)
                self.close()
            else:
                if not self._linked and self.pace == "wall":
                    # the PLC's clock starts when the first record is answered,
                    # as the plant's starts when it takes it: a slow first
                    # exchange (cold paths at both ends) would otherwise leave
                    # the PLC that far behind the wall as its first move
                    # begins, and the catch-up counted into that move's
                    # section clock (16#0204, docs/benchmarks.md)
                    self._wall0 = time.perf_counter() - (t_s + dt_s)
                self._linked = True
                self._observe(registers, t_s, dt_s)
                self._clock[0].append(t_s)
                self._clock[1].append(self._status["PlantScans"] * self.dt)
            # the poll schedule, not the reply, sets the next poll: a slow
            # reply shortens the wait instead of stretching the period
            now = time.perf_counter()
            self._next_poll = max(self._next_poll + self.poll_s, now)
        self._inputs = self._plc_inputs(self._status)
        return dict(self._inputs)

    def position_m(self) -> tuple[float, float]:
        return self._observer.position_m()

    def state(self):
        if self._state is None:
            self.close()
            self._state = self._record() if self.spec.record else self._observer.state()
        return self._state

    def close(self) -> None:
        self._client.close()

    def plant_clock(self) -> tuple[list[float], list[float]] | None:
        """(the PLC's time, the plant's time) of every record sent, in
        ``wall`` pace, where the two clocks part (the PLC's is its scan count,
        which stands still while its process is descheduled and then catches
        up; the plant's is its own intervals, at real time); None in
        ``lockstep``, where they are one (:func:`runner.sim.run.on_plant_clock`
        puts the scan loop's changes on the plant's clock)."""
        plc, plant = self._clock
        if self.pace == "lockstep" or not plc:
            return None
        return plc, plant

    def io_summary(self) -> dict:
        lat = sorted(self._latency)

        def ms(q: float) -> float | None:
            if not lat:
                return None
            return lat[min(len(lat) - 1, int(q * (len(lat) - 1) + 0.5))] * 1e3

        return {
            "transport": "modbus",
            "address": self.address,
            "pace": self.pace,
            "poll_s": self.poll_s,
            "timeout_s": self.timeout_s,
            "round_trips": len(lat),
            "latency_ms": {
                "p50": ms(0.5),
                "p95": ms(0.95),
                "max": lat[-1] * 1e3 if lat else None,
                "mean": statistics.fmean(lat) * 1e3 if lat else None,
            },
            "retries": self._retries,
            "link_lost_at_s": self._lost_at,
            "link_lost": self._lost_why,
            "count_mismatches": self._mismatches if not self.spec.record else None,
            "measured_on": "the plant's record"
            if self.spec.record
            else "the commanded pulse trains",
        }

    # -- the exchange ---------------------------------------------------------
    def _exchange_record(self, registers: list[int]) -> dict:
        last = None
        for attempt in range(self.retries + 1):
            if attempt:
                self._retries += 1
            t0 = time.perf_counter()
            try:
                status = self._transact(registers)
            except LinkError as exc:
                last = exc
                if not self._client.connected and not self._client.connect():
                    break
                continue
            self._latency.append(time.perf_counter() - t0)
            return status
        raise last if last is not None else LinkError("no reply")

    def _transact(self, registers: list[int]) -> dict:
        """One FC 23 on the connection's socket: the command block written,
        the status mirror read.  Framed here rather than by pymodbus's client,
        which spends about 60 us more a scan on its PDU objects
        (docs/benchmarks.md); anything but the one well-formed answer is a
        link failure."""
        sock = self._client.socket
        if sock is None:
            raise LinkError("no reply: not connected")
        self._tid = (self._tid + 1) & 0xFFFF
        frame = _FC23_REQUEST.pack(
            self._tid, 0, _FC23_LEN, mm.UNIT_ID, 23, mm.STATUS_MIRROR, mm.STATUS.size,
            mm.COMMAND.base, mm.COMMAND.size, 2 * mm.COMMAND.size, *registers,
        )  # fmt: skip
        try:
            sock.settimeout(self.timeout_s)
            sock.sendall(frame)
            head = self._recv(sock, 9)
            tid, pid, length, unit, fc, count = _REPLY_HEAD.unpack(head)
            if fc == 23 | 0x80:
                raise LinkError(f"exception {count} from the plant")
            if (tid, pid, unit, fc) != (self._tid, 0, mm.UNIT_ID, 23) or length != 3 + count:
                raise LinkError("a garbled reply")
            if count != 2 * mm.STATUS.size:
                raise LinkError(f"a status of {count // 2} registers, not {mm.STATUS.size}")
            regs = _STATUS_REGS.unpack(self._recv(sock, count))
        except OSError as exc:
            self._client.close()  # a late reply would be read as the next one's
            raise LinkError(f"no reply: {exc}") from None
        except LinkError:
            self._client.close()  # a stream out of step is not read on
            raise
        status = mm.decode(mm.STATUS, regs)
        if self.pace == "lockstep" and status["Exchange"] != self._exchange:
            self._client.close()
            raise LinkError(f"the plant echoes record {status['Exchange']}, not {self._exchange}")
        return status

    @staticmethod
    def _recv(sock, n: int) -> bytes:
        got = b""
        while len(got) < n:
            part = sock.recv(n - len(got))
            if not part:
                raise LinkError("no reply: the plant closed the connection")
            got += part
        return got

    def _read_status(self) -> dict:
        from pymodbus.exceptions import ModbusException

        try:
            reply = self._client.read_input_registers(
                mm.STATUS.base, count=mm.STATUS.size, slave=mm.UNIT_ID
            )
        except (ModbusException, OSError) as exc:
            raise LinkError(f"no reply: {exc}") from None
        return self._checked(reply, echo=None)

    def _checked(self, reply, echo: int | None) -> dict:
        if reply.isError():
            raise LinkError(f"exception {getattr(reply, 'exception_code', '?')} from the plant")
        regs = list(reply.registers)
        if len(regs) != mm.STATUS.size:
            raise LinkError(f"a status of {len(regs)} registers, not {mm.STATUS.size}")
        status = mm.decode(mm.STATUS, regs)
        if echo is not None and self.pace == "lockstep" and status["Exchange"] != echo:
            raise LinkError(f"the plant echoes record {status['Exchange']}, not {echo}")
        return status

    # -- the adapter ------------------------------------------------------------
    def _plc_inputs(self, status: dict) -> dict:
        inputs = {n: status[n] for n in _INPUTS}
        for a in _AXES:
            if status[f"{a}StartSeq"] != self._start[a]:
                inputs[f"{a}Count"] = 0  # the plant has not taken the start yet
                inputs[f"{a}Running"] = False
        inputs["CanBusState"] = 2 if self._lost_at is not None else 0
        return inputs

    def _keep_pace(self, t_end: float) -> None:
        """Wall pace: this scan's interval ends at ``t_end`` on the wall clock."""
        now = time.perf_counter()
        if self._wall0 is None:
            self._wall0 = now - (t_end - self.dt)
        wait = self._wall0 + t_end - now
        if wait > 0:
            time.sleep(wait)

    def _observe(self, registers: list[int], t_s: float, dt_s: float) -> None:
        """The commanded pulse trains, from the record as the plant decodes it."""
        if self.pace != "lockstep" or self.spec.record:
            return
        values = mm.decode(mm.COMMAND, registers)
        got = self._observer.apply({n: values[n] for n in _OUTPUTS}, t_s, dt_s)
        s = self._status
        if got["XCount"] != s["XCount"] or got["YCount"] != s["YCount"]:
            self._mismatches += 1

    @staticmethod
    def _mtime(path) -> int | None:
        try:
            return os.stat(path).st_mtime_ns if path else None
        except OSError:
            return None

    def _record(self):
        """The plant server's record of this session (its --record file,
        rewritten when our session ended)."""
        path = self.spec.record
        deadline = time.monotonic() + 10.0
        while True:
            if self._mtime(path) not in (None, self._record_mtime):
                try:
                    with open(path, "rb") as fh:
                        return pickle.load(fh)
                except (OSError, pickle.UnpicklingError, EOFError) as exc:
                    raise PickarmError(f"--plant-record {path}: {exc}") from None
            if time.monotonic() > deadline:
                raise PickarmError(f"--plant-record {path}: the plant server wrote no record")
            time.sleep(0.02)


_FC23_LEN = 1 + 10 + 2 * mm.COMMAND.size  # MBAP length: unit, function, 4 words, count, data
_FC23_REQUEST = struct.Struct(f">HHHBBHHHHB{mm.COMMAND.size}H")
_REPLY_HEAD = struct.Struct(">HHHBBB")  # transaction, protocol, length, unit, function, count
_STATUS_REGS = struct.Struct(f">{mm.STATUS.size}H")

#: The PLC's own status words the command record carries (for an HMI).
_PLC_STATUS = (*mm.PLC_STATUS_WORDS, "HostOk")
