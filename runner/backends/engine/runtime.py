"""Helpers the generated Python calls at scan time (names start with ``_``).

Each mirrors one C construct of matiec's output; ``values.py`` explains why.
"""

from __future__ import annotations

import math
import operator
from array import array
from typing import Any

from codegen.errors import PickarmError
from runner.backends.engine.values import (
    ELEMENTARY,
    c_div,
    c_mod,
    c_trunc,
    f32,
    real_to_int,
    real_to_int_helper,
    real_to_int_of,
    time_add,
    time_cmp,
    time_div,
    time_mul,
    time_neg,
    time_sub,
    wrap,
)


class ScanFault(PickarmError):
    """A run-time fault of the PLC program (the soft PLC stops), with its ST file:line."""


#: The native program's fault codes (runner.backends.engine.cemit's ``pk_fault``).
FAULT_INDEX, FAULT_DIVISION, FAULT_TIME_DIVISION = 1, 2, 3


def _oob(index: int, lo: int, hi: int, where: str):
    raise ScanFault(f"{where}: array index {index} outside [{lo}..{hi}]")


def _idiv(a: int, b: int, where: str) -> int:
    if b == 0:
        raise ScanFault(f"{where}: integer division by zero")
    return c_div(a, b)


def _fdiv(a: float, b: float) -> float:
    """IEEE division: x/0 is +-inf, 0/0 is NaN, as in C."""
    if b == 0.0:
        if a == 0.0 or math.isnan(a):
            return math.nan
        return math.copysign(math.inf, a) * math.copysign(1.0, b)
    return a / b


def _sqrt(x: float) -> float:
    return math.sqrt(x) if x >= 0.0 else math.nan


def _max(op1, *rest):
    for tmp in rest:  # matiec: op1 = op1 < tmp ? tmp : op1
        op1 = tmp if op1 < tmp else op1
    return op1


def _min(op1, *rest):
    for tmp in rest:
        op1 = tmp if op1 > tmp else op1
    return op1


def _limit(mn, x, mx):
    return (x if x < mx else mx) if x > mn else mn


def _tmax(op1, *rest):
    for tmp in rest:
        op1 = tmp if time_cmp(op1, tmp) < 0 else op1
    return op1


def _tmin(op1, *rest):
    for tmp in rest:
        op1 = tmp if time_cmp(op1, tmp) > 0 else op1
    return op1


def _tlimit(mn, x, mx):
    return (x if time_cmp(x, mx) < 0 else mx) if time_cmp(x, mn) > 0 else mn


_INT_TYPES = {(e.bits, e.signed): e for e in ELEMENTARY.values() if e.kind == "int"}


def _r2i(x: float, bits: int, signed: bool) -> int:
    return real_to_int(x, _INT_TYPES[bits, signed])


def _t2r(t: tuple[int, int]) -> float:
    return float(t[0]) + t[1] / 1e9


def _r2t(x: float) -> tuple[int, int]:
    sec = c_trunc(x)  # matiec (TIME){IN, (IN - (LINT)IN) * 1e9}
    return (sec, c_trunc((x - c_trunc(x)) * 1e9))


def _copy(value):
    """A deep copy of an array or structure (C struct assignment)."""
    if isinstance(value, list):
        return (
            [_copy(v) for v in value]
            if (value and hasattr(value[0], "__slots__")) or (value and isinstance(value[0], list))
            else list(value)
        )
    if hasattr(value, "__slots__"):
        cls: Any = type(value)
        new = cls.__new__(cls)
        for name in value.__slots__:
            setattr(new, name, _copy(getattr(value, name)))
        return new
    return value


def _assign(dst, src) -> None:
    """Copy ``src`` into ``dst`` in place, so references held to ``dst``
    (VAR_IN_OUT bindings) see the new contents."""
    if isinstance(dst, list):
        # arrays are homogeneous: the first element tells scalars from aggregates
        if src and (isinstance(src[0], list) or hasattr(src[0], "__slots__")):
            for into, value in zip(dst, src):
                _assign(into, value)
        else:
            dst[:] = src  # same bounds (checked at compile time): the length is kept
        return
    for name in dst.__slots__:
        value = getattr(src, name)
        if isinstance(value, list) or hasattr(value, "__slots__"):
            _assign(getattr(dst, name), value)
        else:
            setattr(dst, name, value)


def _init(obj, **members):
    for name, value in members.items():
        setattr(obj, name, value)
    return obj


#: What the generated module sees.  ``_F32`` is the cell of the inline float32
#: rounding (values.F32_TEMPLATE, and ``statements.store``'s two statements; a
#: store into an array of C floats rounds as f32 does): each instantiated module
#: is given a cell of its own (``module.instantiate``), so that programs run by
#: two threads never share one between its store and its read.
NAMESPACE = {
    "_f32": f32,
    "_F32": array("f", [0.0]),
    "_si": operator.setitem,
    "_msqrt": math.sqrt,
    "_nan": math.nan,
    **{
        real_to_int_helper(t): real_to_int_of(t)
        for t in ELEMENTARY.values()
        if t.kind in ("int", "bits")
    },
    "_oob": _oob,
    "_idiv": _idiv,
    "_imod": c_mod,
    "_fdiv": _fdiv,
    "_sqrt": _sqrt,
    "_max": _max,
    "_min": _min,
    "_limit": _limit,
    "_tmax": _tmax,
    "_tmin": _tmin,
    "_tlimit": _tlimit,
    "_tmul": time_mul,
    "_tdiv": time_div,
    "_tadd": time_add,
    "_tsub": time_sub,
    "_tcmp": time_cmp,
    "_tneg": time_neg,
    "_r2i": _r2i,
    "_t2r": _t2r,
    "_r2t": _r2t,
    "_copy": _copy,
    "_assign": _assign,
    "_init": _init,
    "_wrap": wrap,
}
