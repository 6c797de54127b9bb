"""``repr`` of many floats at once, for the CSV files: the text Python writes, faster.

``timeseries.csv`` holds its values rounded to 9 decimals (``np.round(table, 9)``), and
``repr`` of a float (the shortest string that reads back as the same double) costs ~0.3 us
a value in the interpreter: most of the time of formatting a run's file. ``float_reprs``
writes those values from integers instead, and gives every other value to ``repr``.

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
    fast, digits = written_from_integers(x)
    buffer = np.empty(len(x) * (_WIDTH + 1), dtype=np.uint8)
    end = _write(digits, x < 0.0, fast, buffer)
    texts = buffer[:end].tobytes().decode("ascii").split("\n")[:-1]
    for i in np.flatnonzero(~fast).tolist():
        texts[i] = repr(float(x[i]))
    return texts


def written_from_integers(x: FloatArray) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
    """(n,) each: True where x is a value of the fast path (module doc), and its |N|
    (0 elsewhere)."""
    with np.errstate(invalid="ignore", over="ignore"):
        scaled = np.rint(x * _SCALE)
        magnitude = np.abs(scaled)
        fast = np.isfinite(scaled) & (magnitude >= _LOW) & (magnitude < _HIGH)
        fast &= (scaled / _SCALE) == x
    return fast, np.where(fast, magnitude, 0.0).astype(np.int64)


@numba.njit(cache=True, nogil=True)
def _write(
    digits: NDArray[np.int64], negative: NDArray[np.bool_], fast: NDArray[np.bool_],
    out: NDArray[np.uint8],
) -> int:  # fmt: skip
    """Write each fast value as [-]I.F (I = |N| // 1e9 without leading zeros, F = the 9
    decimals without trailing zeros, one at least) and a newline into ``out``; an empty
    line for every other value. Returns the bytes written."""
    pos = 0
    decimals = np.empty(9, dtype=np.uint8)
    for i in range(digits.shape[0]):
        if fast[i]:
            whole, frac = digits[i] // 1000000000, digits[i] % 1000000000
            if negative[i]:
                out[pos] = 45  # '-'
                pos += 1
            width, power = 1, 10
            while power <= whole:
                width += 1
                power *= 10
            for j in range(width - 1, -1, -1):
                out[pos + j] = 48 + whole % 10
                whole //= 10
            pos += width
            out[pos] = 46  # '.'
            pos += 1
            last = 0
            for j in range(8, -1, -1):
                decimals[j] = frac % 10
                frac //= 10
                if last == 0 and decimals[j] != 0:
                    last = j
            for j in range(last + 1):
                out[pos + j] = 48 + decimals[j]
            pos += last + 1
        out[pos] = 10  # newline
        pos += 1
    return pos
