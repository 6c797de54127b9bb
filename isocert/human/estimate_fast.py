"""The Kalman filter's frame loop without a Python step per frame, bit for bit the reference.

``isocert.human.estimate_loop.frame_loop`` steps the covariance, the gain and the state of
every column frame by frame in NumPy (~20 small calls per frame: 0.3-0.7 s for a 500 Hz
camera over a 20 s run). Two facts make it cheap:

1. The covariance and the gain do not depend on the measurements, only on a column's
   start covariance, its valid/skipped pattern and the frame intervals. Columns with the
   same start and pattern (the 3 axes of a point; every point of a take without gaps) have
   the same P and K, bit for bit: they are computed once per distinct pattern
   (``pattern_gains``), with the reference's own NumPy operations on a (1, 3, 3) stack.
2. That recursion is a deterministic map of (covariance, interval, valid): once a
   (covariance bytes, interval, valid) triple repeats, the gains repeat with it for as long
   as the inputs repeat with the same period. A settled filter reaches such a cycle within
   tens to a few hundred frames (period 1 at 500 Hz with noise, 6-11 without, 3-48 at
   60 Hz, whose frame intervals alternate 8 and 9 steps); from there the gains are copied,
   not computed. The copy is exact by construction, not a convergence test. At most
   ``SEEN_MAX`` frames are remembered (a longer cycle is stepped, not copied).

The state update (coast, innovation, gain) is then a compiled loop (``_states``) with the
reference's floating-point operations in the same order, elementwise (no reductions, no
BLAS), so it is bit-identical too. The one reduction, the 3-D norm of a point's offset when
it is seen again after a hold, is computed afterwards with the reference's own
``point_norm`` on the same arrays. tests/test_estimate_fast.py holds the two paths equal
bit for bit; ``ISOCERT_ESTIMATE_PATH=numpy`` runs the reference.

Compiled on first use, cached on disk (numba ``cache=True``). Pure arithmetic, no file IO.
Shapes: M frames, P points, C = 3 P columns, G distinct patterns.
"""

from __future__ import annotations

from typing import Any, TypeVar

import numba
import numpy as np
from numpy.typing import NDArray

from isocert.human.estimate_loop import FrameLoop, point_norm, process_noise, transition
from isocert.human.motion import BoolArray, FloatArray

IntArray = NDArray[np.int64]
_S = TypeVar("_S", bound=np.generic)

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


SEEN_MAX = 4096
"""Frames remembered while looking for a cycle (~1 MB); a longer transient is stepped on."""


def _repeats(code: IntArray, e: int, period: int) -> int:
    """How many frames from ``e`` on have the input of the frame ``period`` before them
    (at least 1: frame e's own input matched), searched in growing chunks so that a copy
    costs its own length, not the rest of the run."""
    M, length, chunk = int(code.shape[0]), 1, 256
    while e + length < M:
        hi = min(M, e + length + chunk)
        lo = e + length
        differ = np.flatnonzero(code[lo:hi] != code[lo - period : hi - period])
        if differ.size:
            return length + int(differ[0])
        length, chunk = hi - e, 2 * chunk
    return M - e


def pattern_gains(
    cov0: FloatArray,
    use: BoolArray,
    interval_steps: IntArray,
    *,
    dt: float,
    jerk_std: float,
    noise_var: float,
) -> FloatArray:
    """The gains (M, 3) of one column pattern: start covariance ``cov0`` (3, 3), ``use``
    (M,) valid frames, ``interval_steps`` (M,) control steps of ``dt`` s per frame interval,
    ``noise_var`` m^2. The reference's operations on a (1, 3, 3) stack, frame by frame until
    the (covariance, input) pair repeats; then the cycle is copied while the inputs repeat."""
    M = use.shape[0]
    gains = np.zeros((M, 3))
    code = interval_steps.astype(np.int64) * 2 + use.astype(np.int64)  # the frame's input
    seen: dict[tuple[bytes, int], int] = {}  # (prior bytes, input) -> frame, since a clear
    kept: dict[int, FloatArray] = {}  # the posterior of each frame in `seen`
    models: dict[int, tuple[FloatArray, FloatArray]] = {}
    cov = np.ascontiguousarray(cov0, dtype=np.float64).reshape(1, 3, 3).copy()
    r = noise_var
    e = 0
    while e < M:
        key = (cov.tobytes(), int(code[e]))
        start = seen.get(key)
        if start is not None:  # frame e starts as frame `start` did: copy the cycle
            period = e - start
            length = _repeats(code, e, period)
            gains[e : e + length] = gains[start + np.arange(length) % period]
            cov = kept[start + (length - 1) % period].copy()
            e += length
            seen.clear()  # the inputs changed (or ended): a new transient
            kept.clear()
            continue
        if len(seen) >= SEEN_MAX:  # memory stays bounded; only a copy is missed
            seen.clear()
            kept.clear()
        seen[key] = e
        n = int(interval_steps[e])
        if n not in models:
            models[n] = (transition(n * dt), process_noise(n * dt, jerk_std))
        F, Q = models[n]
        flag = use[e : e + 1]
        cov = F @ cov @ F.T + Q
        s = np.maximum(cov[:, 0, 0] + r, 1e-18)  # as the reference: > 0, guards r = 0
        gain = np.where(flag[:, None], cov[:, :, 0] / s[:, None], 0.0)
        cov = cov - gain[:, :, None] * cov[:, None, 0, :]
        cov = 0.5 * (cov + cov.transpose(0, 2, 1))
        gains[e] = gain[0]
        kept[e] = cov
        e += 1
    return gains


@_jit
def _states(
    x0: FloatArray,
    z: FloatArray,
    use: BoolArray,
    interval_steps: IntArray,
    dt: float,
    max_coast_s: float,
    gain: FloatArray,
    group: IntArray,
    states: FloatArray,
    unseen: FloatArray,
    offset: FloatArray,
    again_at: BoolArray,
    fresh: BoolArray,
) -> None:
    """The reference's state update, column by column, in its order of operations:
    ``gain`` (G, M, 3) per pattern, ``group`` (C,) the pattern of each column; fills
    ``states``, ``unseen``, ``fresh`` and, at the frames ``again_at`` where a held column
    is seen again, ``offset`` (M, C) = prior position - last valid posterior position."""
    M, C = z.shape
    x = x0.copy()
    last_pos = x[:, 0].copy()
    broken = np.zeros(C, np.bool_)
    states[0] = x
    for e in range(1, M + 1):
        n = interval_steps[e - 1]
        tau = n * dt
        for c in range(C):  # coast (estimate_loop.coast, with acceleration)
            since = unseen[e - 1, c]
            tc = max_coast_s - since
            tc = tc if tc > 0.0 else 0.0
            tc = tc if tc < tau else tau
            p = x[c, 0] + x[c, 1] * tc + 0.5 * x[c, 2] * tc * tc
            v = x[c, 1] + x[c, 2] * tc
            a = x[c, 2]
            if since + tau > max_coast_s:
                v = 0.0
                a = 0.0
                broken[c] = True
            x[c, 0], x[c, 1], x[c, 2] = p, v, a
        again = False
        for c in range(C):
            again = again or (broken[c] and use[e - 1, c])
        if again:
            again_at[e - 1] = True
            for c in range(C):
                offset[e - 1, c] = x[c, 0] - last_pos[c]
            for p in range(C // 3):
                fresh[e - 1, p] = broken[3 * p] and use[e - 1, 3 * p]
            for c in range(C):
                if use[e - 1, c]:
                    broken[c] = False
        for c in range(C):
            g = group[c]
            innovation = z[e - 1, c] - x[c, 0]
            for i in range(3):
                x[c, i] = x[c, i] + gain[g, e - 1, i] * innovation
                states[e, c, i] = x[c, i]
            if use[e - 1, c]:
                unseen[e, c] = 0.0
                last_pos[c] = x[c, 0]
            else:
                unseen[e, c] = unseen[e - 1, c] + n * dt


def _own(values: NDArray[Any], dtype: type[_S]) -> NDArray[_S]:
    """A C-contiguous, writable array of ``dtype`` (copied only if needed): one compiled
    signature whatever the caller passes (a read-only view of a frozen CameraTrack would
    otherwise be typed apart, and compiled again)."""
    out: NDArray[_S] = np.require(values, dtype=dtype, requirements=["C", "W"])
    return out


def frame_loop(
    x0: FloatArray,
    cov0: FloatArray,
    z: FloatArray,
    use: BoolArray,
    interval_steps: IntArray,
    *,
    dt: float,
    jerk_std: float,
    noise_var: float,
    max_coast_s: float,
) -> FrameLoop:
    """``isocert.human.estimate_loop.frame_loop``, same arguments, same arrays bit for bit."""
    M, C = z.shape
    P = C // 3
    interval, use_c = _own(interval_steps, np.int64), _own(use, np.bool_)
    cov0_c = _own(cov0, np.float64)
    patterns: dict[bytes, int] = {}
    group = np.empty(C, np.int64)
    first_col: list[int] = []
    for c in range(C):  # columns with the same start covariance and valid pattern
        key = cov0_c[c].tobytes() + np.packbits(use_c[:, c]).tobytes()
        if key not in patterns:
            patterns[key] = len(first_col)
            first_col.append(c)
        group[c] = patterns[key]
    gain = np.stack(
        [
            pattern_gains(
                cov0_c[c], use_c[:, c], interval, dt=dt, jerk_std=jerk_std, noise_var=noise_var
            )
            for c in first_col
        ]
    ) if first_col else np.zeros((0, M, 3))  # fmt: skip
    states = np.empty((M + 1, C, 3))
    unseen = np.zeros((M + 1, C))
    offset = np.zeros((M, C))
    again_at = np.zeros(M, np.bool_)
    fresh = np.zeros((M, P), np.bool_)
    _states(
        _own(x0, np.float64), _own(z, np.float64), use_c, interval, float(dt),
        float(max_coast_s), gain, group, states, unseen, offset, again_at, fresh,
    )  # fmt: skip
    held = np.zeros((M, P))
    for row in np.flatnonzero(again_at):  # the reference's norm, on the same (C,) vector
        held[row] = point_norm(offset[row], P)[::3]
    gains = gain[group[::3]].transpose(1, 0, 2) if P else np.zeros((M, 0, 3))
    return FrameLoop(states, unseen, np.ascontiguousarray(gains), fresh, held)
