"""The Kalman filter's frame loop, NumPy reference: predict, coast, update, frame by frame.

``isocert.human.estimate.kalman_filter`` runs it once over the camera frames (its module doc
gives the model). ``isocert.human.estimate_fast`` computes the same arrays bit for bit
without a Python step per frame (the gains once per distinct valid/gap pattern, the state
update compiled); ``ISOCERT_ESTIMATE_PATH=numpy`` selects this reference.

Pure NumPy, no file IO. Shapes: M frames, P points, C = 3 P filter columns (point x axis).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from isocert.human.motion import BoolArray, FloatArray

IntArray = NDArray[np.int64]


def transition(tau: float) -> FloatArray:
    """F(tau), (3, 3), of the constant-acceleration model."""
    return np.array([[1.0, tau, 0.5 * tau * tau], [0.0, 1.0, tau], [0.0, 0.0, 1.0]])


def process_noise(tau: float, jerk_std: float) -> FloatArray:
    """Q(tau), (3, 3), of continuous white jerk with density jerk_std^2 over tau seconds."""
    t2, t3 = tau * tau, tau**3
    return jerk_std**2 * np.array(
        [
            [t3 * t2 / 20.0, t2 * t2 / 8.0, t3 / 6.0],
            [t2 * t2 / 8.0, t3 / 3.0, t2 / 2.0],
            [t3 / 6.0, t2 / 2.0, tau],
        ]
    )


@dataclass(frozen=True)
class FrameLoop:
    """What the frame loop hands to the readout and the bound.

    Attributes:
        states: (M + 1, C, 3) state [p m, v m/s, a m/s^2] per column: event 0 is the prior
            at step 0, event m + 1 the posterior after frame m.
        unseen: (M + 1, C) s since the last valid update, at each event.
        gains: (M, P, 3) Kalman gain per point (its 3 axes share it; zeros where skipped).
        fresh: (M, P) the point is seen again after the coasting limit held it.
        held: (M, P) m, |held estimate - last valid posterior| at the frames where any point
            was seen again (else 0).
    """

    states: FloatArray
    unseen: FloatArray
    gains: FloatArray
    fresh: BoolArray
    held: FloatArray


def coast(
    state: FloatArray,
    since: FloatArray,
    tau: FloatArray,
    max_coast_s: float,
    *,
    with_acceleration: bool = True,
) -> tuple[FloatArray, BoolArray]:
    """Predict ``state`` (..., 3) by ``tau`` (...), but never beyond ``max_coast_s`` after
    the last valid update (``since`` s ago): past that the position is held, at rest.
    ``with_acceleration`` False: constant velocity (the estimated acceleration is kept in
    the state but not integrated)."""
    tc = np.clip(max_coast_s - since, 0.0, tau)
    w = 1.0 if with_acceleration else 0.0
    p = state[..., 0] + state[..., 1] * tc + 0.5 * w * state[..., 2] * tc * tc
    v = state[..., 1] + w * state[..., 2] * tc
    a = state[..., 2].copy()
    lost = since + tau > max_coast_s
    v[lost] = 0.0
    a[lost] = 0.0
    return np.stack([p, v, a], axis=-1), lost


def point_norm(values: FloatArray, points: int) -> FloatArray:
    """The 3-D norm of each point of (..., 3 P) per-axis columns, repeated on its 3 columns."""
    shaped = values.reshape(*values.shape[:-1], points, 3)
    norm = np.linalg.norm(shaped, axis=-1)
    return np.repeat(norm, 3, axis=-1)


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
    """The filter over M frames: ``x0`` (C, 3) the prior at step 0, ``cov0`` (C, 3, 3) its
    covariance, ``z`` (M, C) m the frames, ``use`` (M, C) a valid frame (False: predict
    only), ``interval_steps`` (M,) control steps of ``dt`` s since the previous event,
    ``noise_var`` m^2 the frames' variance (R). A column is predicted at most
    ``max_coast_s`` past its last valid frame, then held at rest (see ``coast``)."""
    M, C = z.shape
    P = C // 3
    x, cov = x0.copy(), cov0.copy()
    r = noise_var
    states = np.empty((M + 1, C, 3))
    unseen = np.zeros((M + 1, C))  # s since the last valid update, at each event
    gains = np.zeros((M, P, 3))  # per point: its 3 axes share the gains and the bound
    fresh = np.zeros((M, P), bool)  # seen again after the coasting limit held it
    held = np.zeros((M, P))  # then: |held estimate - last valid posterior|, m
    last_pos = x[:, 0].copy()  # last valid posterior position, per column
    states[0] = x
    broken = np.zeros(C, bool)  # held at rest by the coasting limit: the bound restarts
    models: dict[int, tuple[FloatArray, FloatArray]] = {}
    for e in range(1, M + 1):
        n = int(interval_steps[e - 1])
        if n not in models:
            models[n] = (transition(n * dt), process_noise(n * dt, jerk_std))
        F, Q = models[n]
        x, lost_now = coast(x, unseen[e - 1], np.full(C, n * dt), max_coast_s)
        broken |= lost_now
        cov = F @ cov @ F.T + Q
        s = np.maximum(cov[:, 0, 0] + r, 1e-18)  # > 0 as Q[0, 0] > 0; guards r = 0
        gain = np.where(
            use[e - 1][:, None], cov[:, :, 0] / s[:, None], 0.0
        )  # skipped: predict only
        again = broken & use[e - 1]
        if np.any(again):
            held[e - 1] = point_norm(x[:, 0] - last_pos, P)[::3]
            fresh[e - 1] = again[::3]
            broken &= ~again
        gains[e - 1] = gain[::3]
        x = x + gain * (z[e - 1] - x[:, 0])[:, None]
        cov = cov - gain[:, :, None] * cov[:, None, 0, :]
        cov = 0.5 * (cov + cov.transpose(0, 2, 1))
        states[e] = x
        unseen[e] = np.where(use[e - 1], 0.0, unseen[e - 1] + n * dt)
        last_pos = np.where(use[e - 1], x[:, 0], last_pos)
    return FrameLoop(states, unseen, gains, fresh, held)
