"""The dense-sample check of a covering against the real edges of its set, compiled (numba).

``covering.outside_points`` counts the boundary samples of every ellipse (``samples`` per
ellipse, at angles ``linspace(0, 2 pi, samples, endpoint=False)``) that lie outside the real
edges of S: d < 0 or v < -B(d). It is the check a covering must pass when it is built and
every time it is read back from the store (a cache is never trusted blindly); the paper
cell's simulation reads ~90 coverings of 100 ellipses, 37 million samples, ~0.8 s of NumPy.
``count_outside`` gives the same count, sample for sample:

- the cosines and sines of the angles are NumPy's (computed once per ``samples`` and passed
  in), and each sample is ``D + a cos`` and ``V + b sin`` with the same two roundings as the
  NumPy expression (no fused multiply-add: numba compiles without fast-math);
- B(d) is evaluated in ``safeset.braking_bound``'s order of operations;
- what is skipped is provably inside, so the count cannot change: B(d) >= v_PFL, so a
  sample with v >= -v_PFL is never below the lower edge; an ellipse whose lowest possible
  sample, fl(D - a) and fl(V - b), already passes both tests has no sample outside (rounding
  is monotonic: fl(D + fl(a c)) >= fl(D - a) for every c >= -1).

``tests/test_covering_verify.py`` checks the count against ``outside_points`` on stored and
random coverings, with samples placed on the edges. Pure arithmetic, no file IO.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numba
import numpy as np
from numpy.typing import NDArray

from isocert.safety.covering import _boundary_points, _outside_real_edges
from isocert.safety.safeset import SafeSetParams

FloatArray = NDArray[np.float64]

#: Below it every sample D + a cos, V + b sin is finite.
_FINITE_REACH = 1e300


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _count(
    D: FloatArray,
    V: FloatArray,
    a: FloatArray,
    b: FloatArray,
    cos_t: FloatArray,
    sin_t: FloatArray,
    v_pfl: float,
    v_cap: float,
    v_star: float,
    a_max: float,
    paper: bool,
) -> int:
    two_a = 2.0 * a_max
    low = -v_pfl  # every sample at or above it is above the lower edge (B >= v_PFL)
    count = 0
    for i in range(D.shape[0]):
        Di, Vi, ai, bi = D[i], V[i], a[i], b[i]
        if Di - ai >= 0.0 and Vi - bi >= low:
            continue  # its lowest possible sample passes both tests
        for j in range(cos_t.shape[0]):
            d = Di + ai * cos_t[j]
            if d < 0.0:
                count += 1
                continue
            v = Vi + bi * sin_t[j]
            if v >= low:
                continue
            c = v_star + math.sqrt(two_a * d) if paper else math.sqrt(v_star * v_star + two_a * d)
            if v < -max(v_pfl, min(v_cap, c)):
                count += 1
    return count


@lru_cache(maxsize=4)
def _angles(samples: int) -> tuple[FloatArray, FloatArray]:
    th = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    return np.cos(th), np.sin(th)


def count_outside(
    D: FloatArray, V: FloatArray, a: FloatArray, b: FloatArray, p: SafeSetParams, samples: int
) -> int:
    """``covering.outside_points`` of the ellipses (D [m], V [m/s], a [m], b [m/s], each (n,),
    finite, a, b > 0; or the same in normalised units with normalised ``p``) against S(p):
    the boundary samples (``samples`` per ellipse) with d < 0 or v < -B(d). Ellipses so far
    out that a sample could overflow (|D| + a or |V| + b above 1e300) take the NumPy check,
    which refuses non-finite samples as it always did."""
    # copies: one compiled signature (a read-only array would be another type to compile)
    D, V, a, b = (np.array(x, dtype=np.float64) for x in (D, V, a, b))
    with np.errstate(over="ignore"):  # an overflow is what this looks for
        reach = max(float(np.max(np.abs(D) + np.abs(a), initial=0.0)),
                    float(np.max(np.abs(V) + np.abs(b), initial=0.0)))  # fmt: skip
    if not reach <= _FINITE_REACH:  # also NaN
        with np.errstate(over="ignore", invalid="ignore"):  # the check below refuses them
            d, v = _boundary_points(D, V, a, b, samples)
        return int(np.count_nonzero(_outside_real_edges(d, v, p)))
    cos_t, sin_t = _angles(int(samples))
    return int(
        _count(
            D, V, a, b, cos_t, sin_t,
            float(p.v_pfl), float(p.v_cap), float(p.v_star), float(p.a_max), p.braking == "paper",
        )
    )  # fmt: skip
