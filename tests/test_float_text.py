"""``float_text.float_reprs`` against Python's ``repr``, value for value: values rounded
to 9 decimals at every scale (the fast path), the edges of its range exhaustively, values
never rounded, and the special ones (zeros, NaN, inf, subnormal, huge)."""

from __future__ import annotations

import numpy as np
import pytest

from isocert.jobs.float_text import csv_table, float_reprs, written_from_integers


def _check(values: np.ndarray) -> None:
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    got = float_reprs(x)
    want = [repr(v) for v in x.tolist()]
    bad = [(g, w) for g, w in zip(got, want, strict=True) if g != w]
    assert not bad, f"{len(bad)} of {len(x)} differ, e.g. {bad[:5]}"


@pytest.mark.parametrize("scale", [1e-7, 1e-5, 1e-3, 0.1, 1.0, 30.0, 2e3, 9e3, 1e5, 1e8])
def test_rounded_to_9_decimals_at_every_scale(scale: float) -> None:
    rng = np.random.default_rng(int(np.log10(scale) * 10) + 100)
    x = rng.normal(0.0, scale, 20000)
    _check(np.round(x, 9))
    fast = written_from_integers(np.round(x, 9))[0]
    inside = (np.abs(x) >= 1.0001e-4) & (np.abs(x) < 9999.0)
    assert fast[inside].all()  # the integers wrote them
    assert inside.mean() > 0.5 or not 1e-3 <= scale <= 2e3
    _check(np.round(x, 6))  # fewer decimals: trailing zeros dropped
    _check(np.round(x))  # whole numbers: 'N.0'


def test_every_integer_numerator_near_the_edges_of_the_fast_range() -> None:
    """x = N / 1e9 for N around 1e5 (|x| = 1e-4: scientific below) and 1e13 (|x| = 1e4),
    around whole numbers and at the largest decimals, both signs."""
    edges = [10**5, 10**13, 10**9, 10**12, 999_999_999, 10**13 - 10**9]
    n = np.concatenate([np.arange(e - 2000, e + 2000) for e in edges])
    x = n.astype(np.float64) / 1e9
    _check(x)
    _check(-x)


def test_random_numerators_over_the_whole_fast_range() -> None:
    rng = np.random.default_rng(5)
    n = rng.integers(10**5, 10**13, 200000)
    x = n.astype(np.float64) / 1e9
    _check(x)
    _check(-x)
    assert written_from_integers(x)[0].all()
    off = np.nextafter(x, np.inf)  # one ulp off: not a 9-decimal value, repr's own way
    assert not written_from_integers(off)[0].any()
    _check(off)


def test_unrounded_and_special_values() -> None:
    rng = np.random.default_rng(6)
    special = [
        0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, -5e-324, 2.2250738585072014e-308,
        1.7976931348623157e308, 1e16, 1e15, 9999.999999999, -9999.999999999, 1e4, 1e-4,
        0.000099999, 0.1, 0.2, 0.30000000000000004, 1.0, -1.0, 123.456, 0.000123,
    ]  # fmt: skip
    _check(np.array(special))
    _check(rng.normal(0.0, 1.0, 5000))
    _check(rng.standard_cauchy(5000))
    _check(np.array([], dtype=np.float64))


def test_a_mixed_table_is_what_the_csv_writer_writes() -> None:
    """Rows of 9-decimal values, zeros of both signs, NaN, inf, huge, tiny and unrounded
    values side by side, as ``csv.writer`` writes them (repr, ',' and CR LF)."""
    import csv
    import io

    rng = np.random.default_rng(8)
    table = np.round(rng.normal(0.0, 3.0, (400, 7)), 9)
    table[:, 1] = rng.normal(0.0, 1.0, 400)  # never rounded
    table[::3, 2] = 0.0
    table[1::3, 2] = -0.0
    table[::7, 3] = np.nan
    table[::11, 4] = -np.inf
    table[::5, 5] = 1.5e300
    table[1::5, 5] = -2.5e-7
    table[:, 6] = 1.0  # a column that holds still
    buffer = io.StringIO(newline="")
    csv.writer(buffer).writerows(table.tolist())
    assert csv_table(table) == buffer.getvalue()
    assert csv_table(table[:, :1]) == "".join(f"{v!r}\r\n" for v in table[:, 0].tolist())
