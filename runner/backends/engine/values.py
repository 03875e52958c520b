"""IEC 61131-3 elementary values with the arithmetic of matiec's generated C.

The engine must give the same result as matiec's C, scan by scan, so the
value model follows C on x86-64 rather than an idealised IEC machine:

* ``REAL`` is a C ``float``: a Python float holding a float32 value, rounded
  after every operation between two floats (gcc, SSE, ``FLT_EVAL_METHOD`` 0).
  Rounding the exact double result of ``+ - * /`` or ``sqrt`` to float32 gives
  the correctly rounded float result, because 53 >= 2 * 24 + 2.
* An untyped real literal (``1.5``) is a C ``double``: matiec prints the token
  as it is, so ``R * 1.5`` is computed in double and rounded only when stored.
* Integers narrower than C ``int`` are promoted and wrap only when stored,
  their intermediate results at 32 bits where they may leave ``int``
  (:func:`promoted_fits`); 32- and 64-bit integers wrap after every operation.
* ``TIME`` is matiec's ``IEC_TIMESPEC``: a ``(tv_sec, tv_nsec)`` pair with its
  own (incomplete) normalisation and comparison, kept here as a tuple so that
  even its corner cases match.
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass

# ---------------------------------------------------------------------------
# Elementary types


@dataclass(frozen=True)
class Elementary:
    """An IEC elementary type: ``kind`` is bool, int, bits, real or time."""

    name: str
    kind: str
    bits: int = 0
    signed: bool = False


def _int(name: str, bits: int, signed: bool) -> Elementary:
    return Elementary(name, "int", bits, signed)


ELEMENTARY: dict[str, Elementary] = {
    "BOOL": Elementary("BOOL", "bool", 1),
    "SINT": _int("SINT", 8, True),
    "INT": _int("INT", 16, True),
    "DINT": _int("DINT", 32, True),
    "LINT": _int("LINT", 64, True),
    "USINT": _int("USINT", 8, False),
    "UINT": _int("UINT", 16, False),
    "UDINT": _int("UDINT", 32, False),
    "ULINT": _int("ULINT", 64, False),
    "BYTE": Elementary("BYTE", "bits", 8),
    "WORD": Elementary("WORD", "bits", 16),
    "DWORD": Elementary("DWORD", "bits", 32),
    "LWORD": Elementary("LWORD", "bits", 64),
    "REAL": Elementary("REAL", "real", 32),
    "LREAL": Elementary("LREAL", "real", 64),
    "TIME": Elementary("TIME", "time", 128),
}

#: Pseudo-types of untyped literals: C ``int`` and C ``double``.
INT_LITERAL = Elementary("ANY_INT", "int", 0, True)
REAL_LITERAL = Elementary("ANY_REAL", "real", 64)


def wraps_each_operation(t: Elementary) -> bool:
    """True when C computes in the type itself (32/64 bits), so every
    intermediate result wraps; narrower integers are promoted to ``int``."""
    return t.kind in ("int", "bits") and t.bits >= 32


#: C's ``int``: the type an integer narrower than it is promoted to, so that
#: an operation of two INTs is computed (and wraps) in 32 bits.
C_INT = Elementary("DINT", "int", 32, True)

_INT_MAX = (1 << 31) - 1


def promoted_fits(op: str, a: int | None, b: int | None) -> bool:
    """Whether ``a op b`` (``+ - *``) of two operands of a narrow type, promoted
    to C's int, surely stays in it, given a bound of each operand's magnitude
    (None: unknown, such as a product already computed).  Where not, the result
    wraps at 32 bits as C's does (``UINT 65535 * 65535`` is negative in C)."""
    if a is None or b is None:
        return False
    return (a * b if op == "*" else a + b) <= _INT_MAX


def magnitude(t: Elementary) -> int:
    """The greatest magnitude of a value of ``t``."""
    lo, hi = value_range(t)
    return max(-lo, hi)


# ---------------------------------------------------------------------------
# Rounding and wrapping

_F32_CELL = array("f", [0.0])  # the fastest float32 rounding CPython offers


def f32(x: float, _cell=_F32_CELL) -> float:
    """Round a double to the nearest float32 (C ``(float)x``; overflow gives +-inf)."""
    _cell[0] = x
    return _cell[0]


def wrap(value: int, bits: int, signed: bool) -> int:
    """Reduce an integer modulo 2**bits, as a C conversion to that width does."""
    value &= (1 << bits) - 1
    if signed and value >> (bits - 1):
        value -= 1 << bits
    return value


#: float32 rounding as an expression (``{}`` for the operand): the value stored
#: into the generated module's one-element array of C floats (a store into a C
#: float rounds as :func:`f32` does) and read back; ``operator.setitem`` returns
#: None, so ``or`` gives the read.  Measured, about two thirds of a call of f32.
F32_TEMPLATE = "(_si(_F32, 0, {}) or _F32[0])"


def wrapper_source(t: Elementary) -> str | None:
    """A Python expression template (``{}`` for the operand) storing into ``t``.

    A signed value is tested against its range and wrapped (``_wrap``) only
    outside it: two comparisons are cheaper than the three operations of the
    modular form, and the value is nearly always in range.  Every such test
    binds the one name ``_w``, which is safe when nested: an inner test is done
    with ``_w`` before the outer binds it, and the outer reads it at once."""
    if t.kind == "int" and t.bits:
        mask = (1 << t.bits) - 1
        if t.signed:
            half = 1 << (t.bits - 1)
            return f"(_w if {-half} <= (_w := ({{}})) <= {half - 1} else _wrap(_w, {t.bits}, True))"
        return f"(({{}}) & {mask})"
    if t.kind == "bits":
        return f"(({{}}) & {(1 << t.bits) - 1})"
    if t.kind == "real" and t.bits == 32:
        return F32_TEMPLATE
    if t.kind == "bool":
        return "bool({})"
    return None


def value_range(t: Elementary) -> tuple[int, int]:
    """The least and the greatest value an integer or bit-string type holds
    (every store wraps into them)."""
    if t.kind == "int" and t.signed:
        return -(1 << (t.bits - 1)), (1 << (t.bits - 1)) - 1
    return 0, (1 << t.bits) - 1


def holds_every_value(wide: Elementary, narrow: Elementary) -> bool:
    """True when every value of ``narrow`` is one of ``wide`` (no wrap needed)."""
    (lo, hi), (nlo, nhi) = value_range(wide), value_range(narrow)
    return lo <= nlo and nhi <= hi


def c_div(a: int, b: int) -> int:
    """C integer division: truncates toward zero."""
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b >= 0) else -q


def c_mod(a: int, b: int) -> int:
    """matiec's MOD: ``b == 0 ? 0 : a % b`` with C's sign (that of ``a``)."""
    if b == 0:
        return 0
    r = abs(a) % abs(b)
    return r if a >= 0 else -r


def _real_round(x: float) -> int:
    # matiec __real_round: an exact .5 (fmod(x + 0.5, 1) == 0) goes to even.
    if math.isfinite(x) and math.fmod(x, 1.0) == 0.0:
        return c_div(c_trunc(x), 2) * 2
    return c_trunc(x)  # C (LINT) cast


def real_to_int(x: float, t: Elementary) -> int:
    """``REAL_TO_<ANY_INT>`` as matiec's ``__real_to_sint``/``__real_to_uint``:
    round half to even, negative values to 0 for unsigned targets, then wrap;
    NaN and values beyond LINT give what x86-64 gives (INT64_MIN, wrapped)."""
    if x >= 0:
        n = _real_round(x + 0.5)
    elif t.signed:
        n = _real_round(x - 0.5)
    else:
        n = 0
    return wrap(n, t.bits, t.signed)


def real_to_int_helper(t: Elementary) -> str:
    """The runtime's name of ``REAL_TO_<t>`` (see :func:`real_to_int_of`)."""
    return f"_r2i_{'s' if t.signed and t.kind == 'int' else 'u'}{t.bits}"


def real_to_int_of(t: Elementary):
    """:func:`real_to_int` for one target type, with its common case inline: a
    finite ``x +- 0.5`` whose truncation lies in the type's range (and in LINT's) is truncated
    by ``int`` (C's cast there), an exact .5 going to even; every other value
    (NaN, infinities, beyond the range) takes real_to_int itself."""
    signed = t.signed and t.kind == "int"
    lo = float(-(1 << (t.bits - 1))) - 1.0 if signed else -1.0
    # and within C's conversion to LINT (c_trunc), which real_to_int goes through
    hi = min(float(1 << (t.bits - 1)) if signed else float(1 << t.bits), 2.0**63)

    def convert(x: float) -> int:
        if x >= 0:
            y = x + 0.5
        elif signed:
            y = x - 0.5
        else:
            return 0
        if lo < y < hi:
            n = int(y)
            return c_div(n, 2) * 2 if n == y else n
        return real_to_int(x, t)

    convert.__name__ = real_to_int_helper(t)
    return convert


# ---------------------------------------------------------------------------
# TIME as matiec's IEC_TIMESPEC

NS = 1_000_000_000
TIME_ZERO = (0, 0)


def _normalise(sec: int, nsec: int) -> tuple[int, int]:
    # matiec __normalize_timespec, faithfully incomplete: tv_nsec == 1e9 stays.
    if nsec < -NS or (sec > 0 and nsec < 0):
        sec -= 1
        nsec += NS
    if nsec > NS or (sec < 0 and nsec > 0):
        sec += 1
        nsec -= NS
    return sec, nsec


def time_add(a: tuple[int, int], b: tuple[int, int]) -> tuple[int, int]:
    return _normalise(a[0] + b[0], a[1] + b[1])


def time_sub(a: tuple[int, int], b: tuple[int, int]) -> tuple[int, int]:
    return _normalise(a[0] - b[0], a[1] - b[1])


def c_trunc(x: float, bits: int = 64) -> int:
    """C conversion of a double to a signed integer of ``bits`` on x86-64:
    truncation toward zero; NaN and out-of-range values give the "integer
    indefinite" INT_MIN that ``cvttsd2si`` returns."""
    if x != x or not -(2.0 ** (bits - 1)) <= x < 2.0 ** (bits - 1):
        return -(1 << (bits - 1))
    return int(x)


def time_mul(a: tuple[int, int], k: float) -> tuple[int, int]:
    """matiec ``__time_mul``: seconds scaled in double, nanoseconds through
    ``div((int)(nsec * k), 1e9)``, the fractional seconds added back."""
    s_f = a[0] * float(k)
    s = c_trunc(s_f)
    n = c_trunc(a[1] * float(k), 32)  # (int): 32 bits
    quot = abs(n) // NS * (1 if n >= 0 else -1)
    rem = n - quot * NS
    return _normalise(s + quot, c_trunc(rem + (s_f - s) * 1e9))


def time_div(a: tuple[int, int], k: float) -> tuple[int, int]:
    """matiec ``__time_div``; a zero divisor gives C's inf/NaN conversion, refused here."""
    k = float(k)
    if k == 0.0:
        raise ZeroDivisionError("TIME divided by zero")
    s_f = a[0] / k
    s = c_trunc(s_f)
    return _normalise(s, c_trunc(a[1] / k + (s_f - s) * 1e9))


def time_cmp(a: tuple[int, int], b: tuple[int, int]) -> int:
    """matiec ``__time_cmp``: seconds first, nanoseconds only on equal seconds."""
    return a[1] - b[1] if a[0] == b[0] else a[0] - b[0]


def time_neg(a: tuple[int, int]) -> tuple[int, int]:
    return (-a[0], -a[1])


def time_from_ns(ns: int) -> tuple[int, int]:
    """A normalised time, as the runtime keeps ``__CURRENT_TIME``."""
    return divmod(ns, NS)


def duration_literal(
    negative: bool,
    days: str | None,
    hours: str | None,
    minutes: str | None,
    seconds: str | None,
    milliseconds: str | None,
) -> tuple[int, int]:
    """``T#...`` as matiec's ``__time_to_timespec`` macro, in x87 long double.

    Each field is the literal's C token (an ``int`` or a ``double``); the total
    in seconds is truncated toward zero for ``tv_sec`` and the remainder times
    1e9 truncated for ``tv_nsec``.
    """
    # start-up: numpy only where a TIME literal is compiled, not where the
    # compiled module runs from its cache
    import numpy as np

    ld = np.longdouble

    def field(token: str | None):
        if token is None:
            return ld(0)
        text = str(token).replace("_", "")
        return ld(float(text)) if any(c in text for c in ".eE") else ld(int(text))

    total = (
        ((field(days) * 24 + field(hours)) * 60 + field(minutes)) * 60
        + field(seconds)
        + field(milliseconds) / ld(1e3)
    )
    if negative:
        total = -total
    sec = int(np.trunc(total))
    nsec = int(np.trunc((total - ld(sec)) * ld(1e9)))
    return sec, nsec
