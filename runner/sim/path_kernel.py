"""The C path deviation (``runner/csim/pathdev.c``) as the metrics' kernels.

:func:`path_kernel` and :func:`blended_kernel` give
:data:`runner.sim.path_deviation.PathKernel` and :data:`runner.sim.path_deviation.BlendedKernel`
over the library :mod:`runner.csim` builds, or None where it cannot be built
(the metrics then use their Python references).
"""

from __future__ import annotations

import ctypes
from array import array
from operator import itemgetter

from codegen.errors import PickarmError
from runner.csim import BURST, DOUBLES, Polyline, Span, get_lib


def packed_bursts(axis) -> bytes:
    """The bursts of a :class:`runner.sim.pulse_accounting.AxisPulses` as an array of
    pa_burst: the C gantry's own bytes (:class:`runner.csim.PackedBursts`), or
    built once per index and kept in its scratch space.  Each field is
    written as one strided column of the record array (a C loop each): a
    single ``struct.pack`` of the whole log would compile a format of four
    codes a burst, which the struct module then keeps in its cache (some
    6 MB an axis for a full tray, for the rest of the process)."""
    packed = getattr(axis.bursts, "packed", None)  # runner.csim.PackedBursts: C's own bytes
    if packed is not None:
        return packed
    packed = axis.scratch.get("pa_burst")
    if packed is None:
        bursts = axis.bursts
        width = BURST.size // 8  # pa_burst: double, double, int64, int64
        out = bytearray(BURST.size * len(bursts))
        doubles, longs = memoryview(out).cast("d"), memoryview(out).cast("q")
        doubles[0::width] = array("d", map(itemgetter(0), bursts))  # t_first
        doubles[1::width] = array("d", map(itemgetter(1), bursts))  # period
        longs[2::width] = array("q", map(itemgetter(2), bursts))  # n
        longs[3::width] = array("q", map(itemgetter(3), bursts))  # step
        doubles.release()
        longs.release()
        packed = axis.scratch["pa_burst"] = bytes(out)
    return packed


def _span(axis, span) -> Span:
    packed = packed_bursts(axis)
    # the count of what was packed, not of the log now: C reads only the packed bytes
    return Span(
        packed, len(packed) // BURST.size, span.burst, span.offset, span.count, span.position
    )


def path_kernel():
    """The C path deviation (``pathdev.c``) as a
    :data:`runner.sim.path_deviation.PathKernel`: exactly the doubles of
    :func:`runner.sim.path_deviation.path_deviation`, about a millisecond for a full
    tray's ~117k arc vertices where the Python reference takes tens of
    milliseconds.  None when the library cannot be built here."""
    try:
        function = get_lib().pa_path_deviation
    except PickarmError:
        return None

    def kernel(
        x, xs, y, ys, circle: tuple[float, float, float], steps_per_m: float
    ) -> tuple[float, float]:
        out = (ctypes.c_double * 2)()
        cx, cy, r = circle
        # the packed arrays live on the AxisPulses objects, so the pointers stay valid
        if function(_span(x, xs), _span(y, ys), cx, cy, r, steps_per_m, out) != 0:
            raise RuntimeError("pa_path_deviation: a span lies outside its burst log")
        return out[0], out[1]

    return kernel


def _polyline(path) -> tuple[Polyline, tuple]:
    """A pa_polyline of a :class:`runner.sim.path_deviation.PlannedPath`, with the
    arrays it points into (keep them alive as long as it is used)."""
    # array('d') fills from a tuple in C; a ctypes array's constructor takes
    # each value as an argument, several times slower for thousands of them
    arrays = tuple(array("d", v) for v in (path.ax, path.ay, path.bx, path.by, path.lo, path.hi))
    views = (
        ctypes.cast((ctypes.c_double * len(a)).from_buffer(a), DOUBLES) if a else DOUBLES()
        for a in arrays
    )
    return Polyline(*views, len(path.ax)), arrays


def blended_kernel():
    """The C blended path deviation and corridor clearance (``pathdev.c``) as
    a :data:`runner.sim.path_deviation.BlendedKernel`: exactly the values of
    :func:`runner.sim.path_deviation.blended_deviation`.  None when the library
    cannot be built here."""
    try:
        function = get_lib().pa_blended_deviation
    except PickarmError:
        return None
    made: dict[int, tuple] = {}  # id(path) -> (path, pa_polyline, its arrays): built once a run

    def kernel(x, xs, y, ys, path, corridor, steps_per_m: float) -> tuple[float, float, int]:
        entry = made.get(id(path))
        if entry is None or entry[0] is not path:
            entry = made[id(path)] = (path, *_polyline(path))
        out = (ctypes.c_double * 2)()
        least = ctypes.c_int64()
        if (
            function(
                _span(x, xs),
                _span(y, ys),
                ctypes.byref(entry[1]),
                corridor.mouth_steps,
                corridor.apex_steps,
                corridor.column_steps,
                steps_per_m,
                out,
                ctypes.byref(least),
            )
            != 0
        ):
            raise RuntimeError(
                "pa_blended_deviation: a span lies outside its burst log or is empty"
            )
        return out[0], out[1], least.value

    return kernel
