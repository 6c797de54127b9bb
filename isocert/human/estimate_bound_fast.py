"""The sensing bound's frame loop compiled (numba): ``bound_series`` of
``isocert.human.estimate_bound`` step for step, without NumPy's per-call overhead (a
frame at every 2 ms control step made the reference the slowest part of an estimate).
tests/test_estimate_bound.py holds the two equal; ISOCERT_BOUND_PATH=numpy runs the
reference. The tail's growth per step (two 3 x 3 products and an eigvalsh) depends on the
step alone, so it is computed once per distinct (gain, interval, fresh) step (``_growths``,
at the kernel's start; a settled filter has a handful), with the same operations as in the
loop. Compiled on first
use, cached on disk. Pure arithmetic, no file IO. Shapes: M frames, P points, W kept
intervals, T steps."""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from isocert.human.estimate_bound import BOUND_Z

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


@_jit
def _segment_l1(alpha: float, beta: float, length: float) -> float:
    f1 = alpha * length + beta
    if beta * f1 >= 0.0:
        return 0.5 * length * abs(beta + f1)
    return 0.5 * (beta * beta + f1 * f1) / abs(alpha)


@_jit
def _bound(
    c0: float,
    c1: float,
    A: float,
    src: FloatArray,
    length: FloatArray,
    gen: FloatArray,
    cov: FloatArray,
    tail: FloatArray,
    lyap_inv: FloatArray,
    out: FloatArray,
) -> None:
    """out (P,) = the bound of readout c = (c0, c1, 0) (see ErrorBound.bound)."""
    P, W = src.shape[0], length.shape[0]
    dual = np.sqrt(
        max(c0 * c0 * lyap_inv[0, 0] + 2 * c0 * c1 * lyap_inv[0, 1] + c1 * c1 * lyap_inv[1, 1], 0.0)
    )
    for p in range(P):
        motion = 0.0
        for w in range(W):
            if length[w] > 0.0:
                alpha = c0 * src[p, 0, w] + c1 * src[p, 1, w]
                beta = c0 * src[p, 0, W + w] + c1 * src[p, 1, W + w]
                motion += _segment_l1(alpha, beta, length[w])
        start = 0.0
        for g in range(gen.shape[2]):
            start += abs(c0 * gen[p, 0, g] + c1 * gen[p, 1, g])
        var = c0 * c0 * cov[p, 0, 0] + 2.0 * c0 * c1 * cov[p, 0, 1] + c1 * c1 * cov[p, 1, 1]
        out[p] = A * motion + dual * tail[p] + start + BOUND_Z * np.sqrt(max(var, 0.0))


@_jit
def _step(gain: FloatArray, L: float, fresh: bool, step: FloatArray) -> None:
    """step (3, 3) = (I - K H) F(L), or (I - K H) alone for a fresh point (K = ``gain``)."""
    F = np.zeros((3, 3))
    F[0, 0] = F[1, 1] = F[2, 2] = 1.0
    F[0, 1] = F[1, 2] = L
    F[0, 2] = 0.5 * L * L
    for i in range(3):
        for j in range(3):
            fij = (1.0 if i == j else 0.0) if fresh else F[i, j]
            f0j = (1.0 if j == 0 else 0.0) if fresh else F[0, j]
            step[i, j] = fij - gain[i] * f0j


@_jit
def _growths(
    gain: FloatArray,
    interval_steps: NDArray[np.int64],
    fresh: BoolArray,
    dt: float,
    lyap_chol_t: FloatArray,
    lyap_chol_inv_t: FloatArray,
    out: FloatArray,
) -> None:
    """out (U,) = |L^T step L^-T|_2, the growth of the tail in one step, for U distinct
    (``gain`` (U, 3), ``interval_steps`` (U,), ``fresh`` (U,)) steps."""
    step = np.zeros((3, 3))
    for u in range(gain.shape[0]):
        _step(gain[u], interval_steps[u] * dt, fresh[u], step)
        m = lyap_chol_t @ step @ lyap_chol_inv_t
        out[u] = np.sqrt(np.linalg.eigvalsh(np.ascontiguousarray(m.T) @ m)[-1])


@_jit
def _kernel(
    A: float,
    V: float,
    r: float,
    lyap: FloatArray,
    distinct_gain: FloatArray,
    distinct_steps: NDArray[np.int64],
    distinct_fresh: BoolArray,
    which: NDArray[np.int64],
    lyap_chol_t: FloatArray,
    lyap_chol_inv_t: FloatArray,
    lyap_inv: FloatArray,
    W: int,
    dt: float,
    interval_steps: NDArray[np.int64],
    gain: FloatArray,
    update: BoolArray,
    fresh: BoolArray,
    held: FloatArray,
    event_time: FloatArray,
    cov0: FloatArray,
    gen0: FloatArray,
    cold: bool,
    first: NDArray[np.int64],
    tau: FloatArray,
    tracked: FloatArray,
    at_frame: FloatArray,
) -> None:
    M, P = gain.shape[0], gain.shape[1]
    growth = np.empty(distinct_gain.shape[0])  # per distinct step; which: (M P,) -> its row
    _growths(
        distinct_gain, distinct_steps, distinct_fresh, dt, lyap_chol_t, lyap_chol_inv_t, growth
    )
    src = np.zeros((P, 3, 2 * W))
    length = np.zeros(W)
    slot = 0
    gen = gen0.copy()
    cov = cov0.copy()
    tail = np.zeros(P)
    last_bound = np.zeros(P)
    last_time = np.zeros(P)
    out = np.zeros(P)
    step = np.zeros((3, 3))
    tmp = np.zeros((3, 2 * W))
    for e in range(M + 1):
        if e > 0:
            n = interval_steps[e - 1]
            L = n * dt
            old = slot
            for p in range(P):
                if fresh[e - 1, p]:  # seen again: restart from the held error
                    src[p, :, :] = 0.0
                    cov[p, :, :] = 0.0
                    tail[p] = 0.0
                    gen[p, :, :] = 0.0
                    gen[p, 0, 0] = last_bound[p] + V * (event_time[e] - last_time[p])
                    gen[p, 0, 0] += held[e - 1, p]
                    gen[p, 1, 1] = V
                if length[old] > 0.0:  # fold the oldest interval into the tail
                    Lo = length[old]
                    widest = 0.0
                    for end in range(2):
                        x0 = src[p, 0, W + old] + end * Lo * src[p, 0, old]
                        x1 = src[p, 1, W + old] + end * Lo * src[p, 1, old]
                        x2 = src[p, 2, W + old] + end * Lo * src[p, 2, old]
                        q = 0.0
                        xs = (x0, x1, x2)
                        for i in range(3):
                            for j in range(3):
                                q += xs[i] * lyap[i, j] * xs[j]
                        widest = max(widest, np.sqrt(max(q, 0.0)))
                    tail[p] += A * Lo * widest
                _step(gain[e - 1, p], L, fresh[e - 1, p], step)
                tail[p] *= growth[which[(e - 1) * P + p]]  # the step's induced norm
                np.dot(step, src[p], tmp)  # step @ src[p], into tmp (the same gemm)
                src[p, :, :] = tmp
                for i in range(3):
                    u0 = (1.0 if i == 0 else 0.0) - gain[e - 1, p, i]
                    u1 = 1.0 if i == 1 else 0.0
                    src[p, i, old] = 0.0 if fresh[e - 1, p] else u0
                    src[p, i, W + old] = 0.0 if fresh[e - 1, p] else u1
                gen[p] = step @ gen[p]
                c = step @ cov[p] @ np.ascontiguousarray(step.T)
                for i in range(3):
                    for j in range(3):
                        cov[p, i, j] = (
                            0.5 * (c[i, j] + c[j, i]) + r * gain[e - 1, p, i] * (gain[e - 1, p, j])
                        )
                if e == 1 and cold:
                    cov[p, :, :] = 0.0
                    cov[p, 0, 0] = r
            length[old] = L
            slot = (old + 1) % W
        _bound(1.0, 0.0, A, src, length, gen, cov, tail, lyap_inv, out)
        for p in range(P):
            at_frame[e, p] = out[p]
            if e == 0 or update[e - 1, p]:
                last_bound[p] = out[p]
                last_time[p] = event_time[e]
        for k in range(first[e], first[e + 1]):
            _bound(1.0, tau[k], A, src, length, gen, cov, tail, lyap_inv, out)
            for p in range(P):
                tracked[k, p] = out[p] + 0.5 * A * tau[k] * tau[k]


def bound_series(
    *,
    max_acceleration: float,
    max_speed: float,
    noise_var: float,
    lyapunov: FloatArray,
    window: int,
    dt: float,
    interval_steps: NDArray[np.int64],
    gain: FloatArray,
    update: BoolArray,
    fresh: BoolArray,
    held: FloatArray,
    event_time: FloatArray,
    cov0: FloatArray,
    gen0: FloatArray,
    cold: bool,
    first: NDArray[np.int64],
    tau: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """``isocert.human.estimate_bound.bound_series``, compiled (same arguments, same
    results up to rounding)."""
    M, P = gain.shape[:2]
    tracked = np.empty((tau.shape[0], P))
    at_frame = np.empty((M + 1, P))
    chol = np.linalg.cholesky(lyapunov)
    steps = np.ascontiguousarray(interval_steps, dtype=np.int64)
    gain_c = np.ascontiguousarray(gain, dtype=np.float64)
    fresh_c = np.ascontiguousarray(fresh, dtype=np.bool_)
    # the tail's growth depends on the step alone: once per distinct (gain, interval, fresh)
    keys = np.empty((M * P, 5))
    keys[:, :3] = gain_c.reshape(M * P, 3)
    keys[:, 3] = np.repeat(steps, P)
    keys[:, 4] = fresh_c.reshape(M * P)
    _, pick, inverse = np.unique(
        keys.view(np.dtype((np.void, 40))).ravel(), return_index=True, return_inverse=True
    )  # by bytes: steps that differ only in a zero's sign stay apart, bit for bit
    _kernel(
        float(max_acceleration), float(max_speed), float(noise_var),
        np.ascontiguousarray(lyapunov), np.ascontiguousarray(keys[pick, :3]),
        np.ascontiguousarray(np.repeat(steps, P)[pick]),
        np.ascontiguousarray(fresh_c.reshape(M * P)[pick]),
        np.ascontiguousarray(inverse.reshape(M * P), dtype=np.int64),
        np.ascontiguousarray(chol.T), np.ascontiguousarray(np.linalg.inv(chol.T)),
        np.ascontiguousarray(np.linalg.inv(lyapunov)), int(window), float(dt), steps,
        gain_c, np.ascontiguousarray(update, dtype=np.bool_), fresh_c,
        np.ascontiguousarray(held, dtype=np.float64),
        np.ascontiguousarray(event_time, dtype=np.float64),
        np.ascontiguousarray(cov0, dtype=np.float64), np.ascontiguousarray(gen0, dtype=np.float64),
        bool(cold), np.ascontiguousarray(first, dtype=np.int64),
        np.ascontiguousarray(tau, dtype=np.float64), tracked, at_frame,
    )  # fmt: skip
    return tracked, at_frame
