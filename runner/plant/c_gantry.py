"""The gantry's C twin (``runner/csim/plant.c``) as a :class:`runner.plant.base.Plant`.

:class:`CGantry` owns a ``pa_gantry *`` of the library :mod:`runner.csim`
builds and declares, and asks C for every state it reports, in the shapes of
:mod:`runner.plant.records`: for the same run its :meth:`CGantry.state`
equals the state :class:`runner.plant.gantry.Gantry` gives (and, with
motors, :class:`runner.plant.dynamic.DynamicGantry`'s).
"""

from __future__ import annotations

import ctypes
import weakref
from array import array
from operator import itemgetter

from codegen.motor.csim import stepper_params
from runner.csim import (
    EVENT,
    MAX_FAULTS,
    SAMPLE_COLUMNS,
    TIME,
    CAxisState,
    CFault,
    CGantryParams,
    CGantryState,
    PlantInputs,
    Registers,
    get_lib,
    read_array,
    read_bursts,
)
from runner.plant.base import Plant, Value
from runner.plant.faults import FAULT_KINDS, Fault, fault_label
from runner.plant.records import (
    ROTOR_COLUMNS,
    AxisState,
    GantryLog,
    GantryParams,
    GantryState,
    MotorRecord,
    PulseTrainLog,
    RotorTrace,
)
from runner.signals import (
    AXES,
    PLANT_AUX_OUTPUTS,
    PLANT_INPUTS,
    REGISTERS,
    axis_signals,
    names,
)

_X_REGISTERS = itemgetter(*names(axis_signals("x", REGISTERS)))
_Y_REGISTERS = itemgetter(*names(axis_signals("y", REGISTERS)))
_AUX = itemgetter(*names(PLANT_AUX_OUTPUTS))
_INPUT_NAMES = names(PLANT_INPUTS)


def _set_registers(r: Registers, values: tuple) -> None:
    (
        r.enable,
        r.freq,
        r.forward,
        r.preset,
        r.next_freq,
        r.next_forward,
        r.next_count,
        r.next_valid,
    ) = (
        bool(values[0]),
        values[1],
        bool(values[2]),
        values[3],
        values[4],
        bool(values[5]),
        values[6],
        bool(values[7]),
    )


def _doubles(address: int | None, count: int) -> array:
    """``count`` doubles at ``address`` in C's memory, copied into an array."""
    out = array("d")
    if count:
        assert address is not None  # C gives an address with a count
        out.frombytes(memoryview((ctypes.c_double * count).from_address(address)).cast("B"))
    return out


class CGantry(Plant):
    """The C twin of :class:`runner.plant.gantry.Gantry` (``plant.c``), and
    with ``motors`` (X's and Y's :class:`codegen.motor.stepper.AxisParams`) of
    :class:`runner.plant.dynamic.DynamicGantry` (plant.c's dynamic mode).

    Holds an opaque ``pa_gantry *`` (:attr:`handle`), created here and freed
    by :meth:`close` or when the object goes; every state it reports is asked
    of C.  As a :class:`Plant` it takes and gives the process image by
    signal name like the Python gantry, one call into C per scan; the C scan
    loop (:class:`CLoop`) drives it without leaving C.  Built with the
    gantry's pulse logs, at most :data:`runner.csim.MAX_FAULTS` faults.  ``lib`` is the
    loaded library (:func:`runner.csim.load_library`), :func:`runner.csim.get_lib` by
    default."""

    def __init__(
        self,
        params: GantryParams,
        faults: tuple[Fault, ...] = (),
        lib: ctypes.CDLL | None = None,
        motors: tuple | None = None,
    ) -> None:
        self.params = params
        self.faults = tuple(faults)
        self.motor_params = tuple(motors) if motors is not None else None
        if len(self.faults) > MAX_FAULTS:
            raise ValueError(f"the C gantry takes at most {MAX_FAULTS} faults")
        lib = lib if lib is not None else get_lib()
        pending = sorted(self.faults, key=lambda f: f.at_s)  # as Gantry injects them
        self._labels: list[str] = []
        slots = (CFault * max(1, len(pending)))()
        for slot, fault in zip(slots, pending):
            label = fault_label(fault)
            if label not in self._labels:
                self._labels.append(label)
            release = getattr(fault, "release_s", None)
            slot.kind = FAULT_KINDS.index(type(fault))
            slot.axis = AXES.index(getattr(fault, "axis", "x"))
            slot.pulses = getattr(fault, "pulses", 0)
            slot.at_s = fault.at_s
            slot.release_s = release if release is not None else 0.0
            slot.has_release = release is not None
            slot.label = self._labels.index(label)
        c = CGantryParams()
        (c.x_limits[0], c.x_limits[1]), (c.y_limits[0], c.y_limits[1]) = params.limit_steps()
        c.tray_advance_time_s = params.tray_advance_time_s
        c.max_pulse_hz = float(params.max_pulse_hz)
        c.home[0], c.home[1] = params.home_steps()
        c.pulses_per_rev = params.pulses_per_rev
        c.encoder_counts[0], c.encoder_counts[1] = params.encoder_counts
        if motors is not None:
            c.dynamic = True
            c.motor[0], c.motor[1] = (stepper_params(p) for p in motors)
        handle = lib.pa_gantry_new(ctypes.byref(c), slots, len(pending))
        if not handle:
            raise MemoryError("pa_gantry_new refused the gantry (or its motors)")
        self._lib = lib
        self._handle: int | None = handle
        self._close = weakref.finalize(self, lib.pa_gantry_delete, handle)
        # the motor samples taken from C so far (state()), by column
        self._samples = [array("d") for _ in range(SAMPLE_COLUMNS)]
        self._in = PlantInputs()
        self._x, self._y = Registers(), Registers()

    def close(self) -> None:
        """Free the C state; the object is unusable afterwards."""
        self._close()
        self._handle = None

    @property
    def library(self) -> ctypes.CDLL:
        """The loaded library whose C state this is."""
        return self._lib

    @property
    def handle(self) -> int:
        """The ``pa_gantry *``, for C code that drives this gantry (:class:`CLoop`)."""
        if self._handle is None:
            raise ValueError("the C gantry was closed")
        return self._handle

    # -- Plant ------------------------------------------------------------
    def _inputs(self) -> dict[str, Value]:
        i = self._in
        return dict(
            zip(
                _INPUT_NAMES,
                (
                    bool(i.estop_ok),
                    bool(i.x_limit_ok),
                    bool(i.y_limit_ok),
                    bool(i.tray_done),
                    bool(i.x_running),
                    bool(i.y_running),
                    i.x_count,
                    i.y_count,
                    i.x_encoder,
                    i.y_encoder,
                ),
            )
        )

    def initial_inputs(self) -> dict[str, Value]:
        self._lib.pa_gantry_inputs(self.handle, 0.0, ctypes.byref(self._in))
        return self._inputs()

    def apply(self, outputs: dict[str, Value], t_s: float, dt_s: float) -> dict[str, Value]:
        _set_registers(self._x, _X_REGISTERS(outputs))
        _set_registers(self._y, _Y_REGISTERS(outputs))
        gripper, advance = _AUX(outputs)
        self._lib.pa_gantry_apply(
            self.handle,
            ctypes.byref(self._x),
            ctypes.byref(self._y),
            bool(gripper),
            bool(advance),
            t_s,
            dt_s,
            ctypes.byref(self._in),
        )
        return self._inputs()

    def position_m(self) -> tuple[float, float]:
        s = self.params.steps_per_m
        if self.motor_params is not None:
            return tuple(
                self._lib.pa_gantry_rotor_pulses(self.handle, i) / s for i in range(len(AXES))
            )
        x, y = (self._axis_record(i) for i in range(len(AXES)))
        return x.position / s, y.position / s

    def _motor_record(self) -> MotorRecord | None:
        """The dynamic plant's samples, taken from C column by column."""
        if self.motor_params is None:
            return None
        lib, h = self._lib, self.handle
        n = ctypes.c_size_t()
        fresh = []
        for k in range(SAMPLE_COLUMNS):
            # each column is copied whole and then freed in C before the next
            # is copied: C's block and its copy here never both hold a full
            # tray's samples (13 doubles a scan, some 11 MB), the run's peak
            fresh.append(_doubles(lib.pa_gantry_motor_column(h, k, ctypes.byref(n)), n.value))
            lib.pa_gantry_motor_drop(h, k)
        if len(self._samples[0]) and len(fresh[0]):
            # new arrays: a record given before keeps what it held
            self._samples = [old + new for old, new in zip(self._samples, fresh)]
        elif len(fresh[0]):
            self._samples = fresh
        t, *columns = self._samples
        traces = []
        for a in range(2):
            at = lib.pa_gantry_at_steps(h, a, ctypes.byref(n))
            traces.append(
                RotorTrace(
                    **{
                        name: columns[a * len(ROTOR_COLUMNS) + k]
                        for k, name in enumerate(ROTOR_COLUMNS)
                    },
                    at_steps=_doubles(at, n.value),
                )
            )
        return MotorRecord(self.motor_params[0].microstepping, t, *traces)

    # -- the state --------------------------------------------------------
    def _axis_record(self, axis: int) -> CAxisState:
        record = CAxisState()
        self._lib.pa_gantry_axis(self.handle, axis, ctypes.byref(record))
        return record

    def _axis_state(self, axis: int) -> AxisState:
        lib, h = self._lib, self.handle
        s = self._axis_record(axis)
        log = PulseTrainLog(
            # the sequence of [t_first, period, n, step] the Python gantry's list holds,
            # kept as C's packed records (runner.csim.PackedBursts)
            read_bursts(lib.pa_gantry_bursts(h, axis), s.n_bursts),  # type: ignore[arg-type]
            [t for (t,) in read_array(lib.pa_gantry_starts(h, axis), s.n_starts, TIME)],
            [t for (t,) in read_array(lib.pa_gantry_switches(h, axis), s.n_switches, TIME)],
        )
        return AxisState(
            s.position,
            s.count,
            bool(s.running),
            bool(s.blocked),
            s.pulses_total,
            s.clamped_intervals,
            log,
        )

    def state(self) -> GantryState:
        """The gantry now, asked of C, in the shape the Python gantry gives."""
        lib, h = self._lib, self.handle
        g = CGantryState()
        lib.pa_gantry_state_of(h, ctypes.byref(g))
        if g.oom:
            raise MemoryError("the C gantry ran out of memory for its logs")
        ranked = []
        t = ctypes.c_double()
        for index, label in enumerate(self._labels):
            rank = lib.pa_gantry_fault_time(h, index, ctypes.byref(t))
            if rank:
                ranked.append((rank, label, t.value))
        log = GantryLog(
            {label: when for _, label, when in sorted(ranked)},
            [(t, bool(v)) for t, v in read_array(lib.pa_gantry_gripper(h), g.n_gripper, EVENT)],
            [t for (t,) in read_array(lib.pa_gantry_tray_advances(h), g.n_tray_advances, TIME)],
            [
                (t, AXES[v])
                for t, v in read_array(lib.pa_gantry_limit_open(h), g.n_limit_open, EVENT)
            ],
        )
        return GantryState(
            self.params,
            self.faults,
            self._axis_state(0),
            self._axis_state(1),
            log,
            bool(g.gripper_closed),
            g.rows_advanced,
            self._motor_record(),
        )
