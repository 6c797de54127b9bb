"""``repr`` of many floats at once, for the CSV files: the text Python writes, faster.

``timeseries.csv`` holds its values rounded to 9 decimals (``np.round(table, 9)``), and
``repr`` of a float (the shortest string that reads back as the same double) costs ~0.3 us
a value in the interpreter: most of the time of formatting a run's file. ``float_reprs``
writes those values from integers instead, and gives every other value to ``repr``;
``csv_table`` writes a whole table so (``simulate_files.csv_rows``), in one compiled pass.

Why the integers give the same text. Let x be a double with 1e-4 <= |x| < 1e4 and N the
integer with N / 1e9 == x in floating point (the division is correctly rounded, so x is the
double nearest to the decimal D = N 10^-9). D's digits, trailing zeros dropped, read back
as x. No other decimal of as many digits or fewer does: it would be a multiple of 10^-9 too
(its last digit can sit no lower than D's), so at least 1e-9 away from D, while both would
lie within one ulp(x) <= 2^-39 of each other. So they are the digits ``repr`` chooses, and
``repr`` writes them positionally in this range ('0.0001', '12.5', '3.0'). Zeros, values
outside the range, values that are no such x (never rounded to 9 decimals), NaN and inf
take ``repr`` itself. ``tests/test_float_text.py`` checks the two agree value for value.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

_SCALE = 1e9  # the 9 decimals of timeseries.csv
_LOW, _HIGH = 10**5, 10**13  # |N| in [1e5, 1e13): |x| in [1e-4, 1e4), written positionally
_WIDTH = 15  # sign, 4 integer digits, '.', 9 decimals: 15 characters at most


def float_reprs(values: FloatArray) -> list[str]:
    """``[repr(v) for v in values.tolist()]`` for a (n,) float64 array (module doc)."""
    x = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
    text = csv_table(x.reshape(-1, 1), sep="\n", end="\n")
    return text.split("\n")[:-1] if len(x) else []


def csv_table(table: FloatArray, sep: str = ",", end: str = "\r\n") -> str:
    """The rows of a (T, C) float64 table: each value as ``repr`` writes it, joined by
    ``sep``, each row followed by ``end`` (ASCII, one character or two)."""
    if len(sep) != 1 or len(end) not in (1, 2):
        raise ValueError(f"one separator character and a row end of 1 or 2, got {sep!r} {end!r}")
    x = np.ascontiguousarray(table, dtype=np.float64)
    T, C = x.shape
    if T == 0:
        return ""
    fast, digits = written_from_integers(x)
    # every other value by repr, each distinct one (by its bits) once, into a pool of text;
    # +0.0 (the flags, the zeros of a still series), the most frequent, is the pool's first
    bits = x.reshape(-1).view(np.int64)
    slot = np.full(T * C, -1, dtype=np.int64)
    slot[bits == 0] = 0
    slow = np.flatnonzero(~fast.reshape(-1) & (bits != 0))
    distinct, where = np.unique(bits[slow], return_inverse=True)
    slot[slow] = where.reshape(-1) + 1
    texts = [b"0.0"] + [repr(v).encode("ascii") for v in distinct.view(np.float64).tolist()]
    starts = np.zeros(len(texts) + 1, dtype=np.int64)
    starts[1:] = np.cumsum([len(t) for t in texts])
    pool = np.frombuffer(b"".join(texts), dtype=np.uint8)
    widest = max(_WIDTH, *(len(t) for t in texts))
    marks = np.frombuffer((sep + end).encode("ascii"), dtype=np.uint8)
    out = np.empty(T * (C * (widest + 1) + 2), dtype=np.uint8)
    n = _write_table(digits.reshape(T, C), x < 0.0, slot.reshape(T, C), pool, starts, marks, out)
    return out[:n].tobytes().decode("ascii")


def written_from_integers(x: FloatArray) -> tuple[NDArray[np.bool_], NDArray[np.uint64]]:
    """Each of x's shape: True where x is a value of the fast path (module doc), and its
    |N| (0 elsewhere)."""
    with np.errstate(invalid="ignore", over="ignore"):
        scaled = np.rint(x * _SCALE)
        magnitude = np.abs(scaled)
        fast = np.isfinite(scaled) & (magnitude >= _LOW) & (magnitude < _HIGH)
        fast &= (scaled / _SCALE) == x
    return fast, np.where(fast, magnitude, 0.0).astype(np.uint64)


_U = np.uint64  # unsigned: a division by a constant compiles to a multiplication


@numba.njit(cache=True, nogil=True, inline="always")
def _put(a: np.uint64, negative: bool, out: NDArray[np.uint8], pos: int) -> int:
    """Write |N| = a as [-]I.F at ``out[pos:]`` (I = a // 1e9 without leading zeros, F its 9
    decimals without trailing zeros, one at least); returns the position after it."""
    whole, frac = a // _U(1000000000), a % _U(1000000000)
    if negative:
        out[pos] = 45  # '-'
        pos += 1
    width, power = 1, _U(10)
    while power <= whole:
        width += 1
        power *= _U(10)
    for j in range(width - 1, -1, -1):
        out[pos + j] = _U(48) + whole % _U(10)
        whole //= _U(10)
    pos += width
    out[pos] = 46  # '.'
    pos += 1
    last = 0
    for j in range(8, -1, -1):  # the decimals from the last: the first nonzero one ends F
        digit = frac % _U(10)
        frac //= _U(10)
        if last == 0 and digit != _U(0):
            last = j
        out[pos + j] = _U(48) + digit
    return pos + last + 1


@numba.njit(cache=True, nogil=True)
def _write_table(
    digits: NDArray[np.uint64], negative: NDArray[np.bool_], slot: NDArray[np.int64],
    pool: NDArray[np.uint8], starts: NDArray[np.int64], marks: NDArray[np.uint8],
    out: NDArray[np.uint8],
) -> int:  # fmt: skip
    """Write the (T, C) table row by row into ``out``: a value with ``slot`` -1 from its
    digits (``_put``), any other as the pool's text ``slot``; ``marks`` = separator, then
    the row end. Returns the bytes written."""
    T, C = digits.shape
    pos = 0
    for k in range(T):
        for c in range(C):
            if c:
                out[pos] = marks[0]
                pos += 1
            s = slot[k, c]
            if s < 0:
                pos = _put(digits[k, c], negative[k, c], out, pos)
            else:
                for b in range(starts[s], starts[s + 1]):
                    out[pos] = pool[b]
                    pos += 1
        for m in range(1, marks.shape[0]):
            out[pos] = marks[m]
            pos += 1
    return pos
