"""What the controller sees: camera tracking with noise and a constant-acceleration Kalman filter.

Camera frames are taken at ``rate_hz`` on the control grid (each frame on the nearest
control step, so the frame times jitter by at most dt/2) and carry white Gaussian noise
of ``noise_std_m`` per axis; a frame captured at step j reaches the controller
``latency_s`` later (rounded to whole control steps).

The filter has the state [p, v, a] per point and axis, driven by continuous white jerk of
spectral density q = jerk_std^2 (m^2/s^5):

    F(tau) = [[1, tau, tau^2/2], [0, 1, tau], [0, 0, 1]]
    Q(tau) = q [[tau^5/20, tau^4/8, tau^3/6], [tau^4/8, tau^3/3, tau^2/2], [tau^3/6, tau^2/2, tau]]
    H = [1, 0, 0],  R = noise_std_m^2.

It predicts from frame to frame and updates at each valid frame (frames of points inside
flagged gaps are skipped: predict only). Between frames, and by the latency after a frame,
the estimate at a control step is the last posterior predicted forward with F, which is
exactly what predicting every control step would give. All P * 3 coordinates are filtered
at once as columns (the loop runs over camera frames, not control steps). The frame loop is
``isocert.human.estimate_fast.frame_loop`` (the covariance and gains once per distinct
valid/gap pattern, the state update compiled: bit for bit the NumPy reference
``isocert.human.estimate_loop.frame_loop``, which ``ISOCERT_ESTIMATE_PATH=numpy`` selects).

Predicting a constant acceleration through a gap of seconds would throw the estimate
metres away, so prediction without a valid frame stops after ``max_coast_s``: the
position is then held at rest and ``HumanEstimate.valid`` is False until the point is
seen again. By default the filter starts warm (as if tracking had run before t = 0).

Latency compensation. The estimate at control step k is the posterior of the last frame to
have *arrived* (captured ``tau`` = latency + the frame's age before k) predicted forward to k,
so the controller sees where the person is now, not where the camera saw them. The forward
prediction is constant-velocity, p^ + v^ tau: the filter's acceleration estimate is far too
noisy to extrapolate with (at 60 Hz and 2 mm noise its steady-state std is 4.8 m/s^2, and
over 0.1 s of latency it would add 0.5 m/s of velocity error and 2.4 cm of position error,
measured on the paper's arm: position error max 0.097 m with it, 0.043 m without). The
estimated acceleration is still handed to the ZCBF row (a_h in beta), as the paper does.
``latency_compensation=False`` treats each frame as current when it arrives (the prediction
then covers only the age since arrival): kept to show what the compensation buys.

The prediction bound (``HumanEstimate.position_bound``, m, per control step and point) is
worst-case over every motion with |p''| <= A (``human.max_acceleration``) plus the 99.9 %
quantile of the camera noise, derived and stepped with the filter in
``isocert.human.estimate_bound``:

    |p - p^| <= Z sqrt(c^T Sigma c) + A (||kernel_c||_1 + tau^2 / 2),    c = (1, tau, 0),

Sigma the noise-only covariance (the filter's gains and R, no process noise: the model's
Q is how the filter is tuned, not what the truth does), kernel_c the filter's response to
the person's acceleration over its past frames. Past the coasting limit (the point is
lost) the bound is the last valid frame's bound plus ``max_speed`` x the time since plus
the distance from that frame's estimate to the held one. The controller adds the bound to
the region's radius in every pair's row, the one-step guard and the fallback
(``SafetyFilter.set_sensing_bound``): it protects against every position the person may be
at, not only the estimate. The checks keep the true radii and the true motion; the
verdict counts the steps at which the true position left the widened sphere (the sensing
bound check, ``isocert.evidence.checks.sensing_bound_check``), ``isocert sensitivity``
per sensing setting.

What the bound does not cover: a person faster than V or accelerating harder than A (the
bound is only as good as the cell's A: the recorded takes' smoothed hands reach 18-33
m/s^2, above the default 10), the velocity error in the ZCBF row (the row uses the
estimated relative velocity; only the distance is widened), the 0.1 % Gaussian tail, and
camera errors that are not white Gaussian noise of the stated std (tracker bias).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError
from isocert.human.estimate_bound import BOUND_Z as BOUND_Z
from isocert.human.estimate_bound import lyapunov_weight, window_frames
from isocert.human.estimate_loop import FrameLoop, coast, point_norm
from isocert.human.estimate_loop import frame_loop as frame_loop_reference
from isocert.human.estimate_loop import process_noise as process_noise
from isocert.human.estimate_loop import transition as transition
from isocert.human.motion import BoolArray, FloatArray, HumanEstimate, HumanSamples, frozen

IntArray = NDArray[np.int64]

DEFAULT_JERK_STD = 20.0
"""sqrt of the white-jerk spectral density, m/s^2.5. Tuned at 60 Hz, 5 mm noise (3-D
velocity RMS error, m/s, for jerk_std 5 / 10 / 20 / 30): random reaching at 2 m/s,
10 m/s^2: 0.30 / 0.25 / 0.27 / 0.31; at 20 m/s^2: 0.48 / 0.38 / 0.34 / 0.35; the recorded
Handover and Lifting hands: 0.13 / 0.17 / 0.24 / 0.30; frame differences: 0.73. The
smoother settings lag on fast reaches (99th percentile error 1.4 m/s at 5, 0.8 at 20),
which matters more near a person than the noise on slow motion."""
MANOEUVRE_TIME_S = 0.25
"""Time over which a person's acceleration may swing across its bound A, s: the process
noise is the white jerk whose acceleration random walk over this time has std A
(``jerk_std_for``)."""


def jerk_std_for(max_acceleration: float) -> float:
    """The filter's white-jerk std for a person bounded by ``max_acceleration`` A, m/s^2:
    A / sqrt(MANOEUVRE_TIME_S) = 2 A (m/s^2.5; at least 0.01). The filter's model then
    describes the person the cell states, as the bound does: at the default A = 10 m/s^2
    it is DEFAULT_JERK_STD. It is also close to the jerk std that minimises the sensing
    bound (``isocert.human.estimate_bound``): at 60 Hz, 2 mm, 50 ms and A = 10 m/s^2 the
    worst bound is 0.075 / 0.071 / 0.072 m for jerk std A / 2A / 4A."""
    return max(max_acceleration / math.sqrt(MANOEUVRE_TIME_S), 0.01)


DEFAULT_MAX_COAST_S = 0.25
"""Longest prediction without a valid frame, s; then the estimate is held (see below)."""
INITIAL_SPEED_STD = 2.0
"""Prior std of the velocity at the first frame, m/s (the ISO 13855 reaching speed)."""
INITIAL_ACCELERATION_STD = 10.0
"""Prior std of the acceleration at the first frame, m/s^2."""
DEFAULT_MAX_ACCELERATION = 10.0
"""Bound on a person's acceleration for the prediction bound, m/s^2: a moderate reach (a
minimum-jerk movement of D m in T s peaks at 5.77 D / T^2, 9.2 m/s^2 for 0.4 m in 0.5 s:
Flash & Hogan 1985). No standard gives one; fast tasks exceed it (the recorded takes'
hands reach 18-33 m/s^2), and a cell must then declare its own ``human.max_acceleration``."""
ROUNDING_M = 1e-12
"""A bound below this (1 pm) is the rounding of an exact zero (a noise-free frame of age 0,
ideal sensing) and is set to 0: the controller then sees the truth, as the loop's ideal path
assumes (the filter's 1e-18 m^2 noise floor leaves ~1e-17 m otherwise)."""
DEFAULT_MAX_SPEED = 2.0
"""Bound on a person's speed for a lost point, m/s (ISO 13855 hand/arm approach speed)."""


@dataclass(frozen=True)
class CameraTrack:
    """Camera measurements of the true motion.

    Attributes:
        step: (M,) control step at which each frame is captured.
        t: (M,) capture times, s.
        position: (M, P, 3) measured positions, m (truth + noise).
        valid: (M, P) False where the truth is inside a flagged gap (frame to be skipped).
        latency_steps: control steps between capture and use.
        rate_hz, noise_std_m, latency_s, seed: the settings, for the record
            (``latency_s`` as applied: a whole number of control steps).
    """

    step: IntArray
    t: FloatArray
    position: FloatArray
    valid: BoolArray
    latency_steps: int
    rate_hz: float
    noise_std_m: float
    latency_s: float
    seed: int


def track(
    samples: HumanSamples,
    *,
    rate_hz: float = 60.0,
    noise_std_m: float = 0.005,
    latency_s: float = 0.0,
    seed: int = 0,
) -> CameraTrack:
    """Camera frames of ``samples`` at ``rate_hz`` (<= the control rate), noise seeded."""
    dt = samples.dt
    T = len(samples.t)
    if T < 2:
        raise ModelError(f"tracking needs at least 2 control steps, got {T}")
    if not (np.isfinite(rate_hz) and 0.0 < rate_hz <= 1.0 / dt + 1e-9):
        raise ModelError(
            f"camera rate must be in (0, {1.0 / dt:g}] Hz (the control rate), got {rate_hz!r}"
        )
    if not (np.isfinite(noise_std_m) and noise_std_m >= 0.0):
        raise ModelError(f"noise_std_m must be a non-negative length in m, got {noise_std_m!r}")
    if not (np.isfinite(latency_s) and latency_s >= 0.0):
        raise ModelError(f"latency_s must be a non-negative time in s, got {latency_s!r}")
    n_frames = int(np.ceil(T * dt * rate_hz)) + 1
    step = np.rint(np.arange(n_frames) / (rate_hz * dt)).astype(np.int64)
    step = step[step < T]
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, noise_std_m, size=(len(step), len(samples.names), 3))
    latency_steps = round(latency_s / dt)
    return CameraTrack(
        step=frozen(step, np.int64),
        t=frozen(samples.t[step]),
        position=frozen(samples.position[step] + noise),
        valid=frozen(samples.valid[step], bool),
        latency_steps=latency_steps,
        rate_hz=float(rate_hz),
        noise_std_m=float(noise_std_m),
        latency_s=latency_steps * dt,
        seed=seed,
    )


def steady_state_covariance(period_s: float, jerk_std: float, noise_std_m: float) -> FloatArray:
    """Prior covariance (3, 3) just before an update, once the filter has settled."""
    F, Q = transition(period_s), process_noise(period_s, jerk_std)
    r = max(noise_std_m**2, 1e-18)
    prior = Q.copy()
    for _ in range(2000):
        gain = prior[:, 0] / (prior[0, 0] + r)
        posterior = prior - np.outer(gain, prior[0, :])
        updated = F @ posterior @ F.T + Q
        if np.allclose(updated, prior, rtol=1e-12, atol=0.0):
            return updated
        prior = updated
    raise ModelError(
        f"the Kalman covariance did not settle for a {period_s:g} s frame period, jerk std "
        f"{jerk_std:g}, noise {noise_std_m:g} m; check that these are in SI units"
    )


def kalman_filter(
    samples: HumanSamples,
    camera: CameraTrack,
    *,
    jerk_std: float | None = None,
    max_coast_s: float = DEFAULT_MAX_COAST_S,
    warm_start: bool = True,
    max_acceleration: float = DEFAULT_MAX_ACCELERATION,
    max_speed: float = DEFAULT_MAX_SPEED,
    latency_compensation: bool = True,
) -> HumanEstimate:
    """Constant-acceleration Kalman estimate at every control step of ``samples``, with
    the prediction bound of the module doc (``max_acceleration`` m/s^2, ``max_speed`` m/s).

    Args:
        jerk_std: sqrt of the white-jerk spectral density, m/s^2.5; None:
            ``jerk_std_for(max_acceleration)``.
        max_coast_s: longest prediction without a valid frame, s (counted from the last
            valid frame's capture, so it must exceed latency + one frame period); after
            it the estimate holds its position at rest and is marked invalid.
        latency_compensation: predict each frame forward by its latency and age (module
            doc). False: predict only by the age since the frame arrived, as if captured
            then (no compensation; the bound then ignores the latency too, and fails).
        warm_start: start as if the camera had tracked the person long before t = 0: the
            state is the truth at t = 0 plus an error drawn (seed ``camera.seed + 1``) from
            the settled covariance. False: start from the first frame at rest, with prior
            std 1 m, INITIAL_SPEED_STD and INITIAL_ACCELERATION_STD.
    """
    if jerk_std is None:
        jerk_std = jerk_std_for(max_acceleration)
    if not (np.isfinite(jerk_std) and jerk_std > 0.0):
        raise ModelError(f"jerk_std must be positive (m/s^2.5), got {jerk_std!r}")
    if not (np.isfinite(max_acceleration) and max_acceleration >= 0.0):
        raise ModelError(f"max_acceleration must be >= 0 m/s^2, got {max_acceleration!r}")
    if not (np.isfinite(max_speed) and max_speed >= 0.0):
        raise ModelError(f"max_speed must be >= 0 m/s, got {max_speed!r}")
    dt, T, P = samples.dt, len(samples.t), len(samples.names)
    period = 1.0 / camera.rate_hz
    if not (np.isfinite(max_coast_s) and max_coast_s >= camera.latency_s + 1.5 * period):
        raise ModelError(
            f"max_coast_s = {max_coast_s!r} s must be at least latency + 1.5 frame periods "
            f"= {camera.latency_s + 1.5 * period:.4f} s, or every normal prediction would be cut"
        )
    C, M = 3 * P, len(camera.step)
    z = camera.position.reshape(M, C)
    use = np.repeat(camera.valid, 3, axis=1)  # (M, C)
    r = camera.noise_std_m**2
    settled = steady_state_covariance(period, jerk_std, camera.noise_std_m)
    start_gen = np.zeros((P, 3, 2))
    if warm_start:
        truth = np.stack(
            [samples.position[0], samples.velocity[0], samples.acceleration[0]], axis=-1
        )
        rng = np.random.default_rng(camera.seed + 1)
        x = truth.reshape(C, 3) + rng.standard_normal((C, 3)) @ np.linalg.cholesky(settled).T
        cov = np.broadcast_to(settled, (C, 3, 3)).copy()
        start_gen[:, 2, 0] = max_acceleration  # the error state's acceleration is -a_0
        start_cov = cov[::3].copy()
    else:
        x = np.zeros((C, 3))
        x[:, 0] = z[0]
        cov = np.broadcast_to(
            np.diag([1.0, INITIAL_SPEED_STD**2, INITIAL_ACCELERATION_STD**2]), (C, 3, 3)
        ).copy()
        start_gen[:, 1, 1] = max_speed  # at rest: the velocity error is the true velocity
        start_cov = np.zeros((P, 3, 3))
    # event 0 is the prior at step 0; event m + 1 the posterior after frame m
    event_step = np.concatenate([[0], camera.step])
    loop = frame_loop_for_path()(
        x, cov, z, use, np.diff(event_step).astype(np.int64),
        dt=dt, jerk_std=jerk_std, noise_var=r, max_coast_s=max_coast_s,
    )  # fmt: skip
    states, unseen, gains = loop.states, loop.unseen, loop.gains
    k = np.arange(T)
    arrived = np.searchsorted(camera.step + camera.latency_steps, k, side="right")  # event index
    origin = event_step[arrived] + (0 if latency_compensation else camera.latency_steps)
    origin[arrived == 0] = 0  # the warm prior at t = 0 is not a frame
    tau_k = (k - origin) * dt
    n_period = max(round(period / dt), 1)
    settled_gain = settled[:, 0] / max(settled[0, 0] + r, 1e-18)
    settled_step = (np.eye(3) - np.outer(settled_gain, np.eye(3)[0])) @ transition(n_period * dt)
    tracked, at_frame = bound_series_for_hot_path()(
        max_acceleration=max_acceleration,
        max_speed=max_speed,
        noise_var=r,
        lyapunov=lyapunov_weight(settled_step, n_period * dt),
        window=window_frames(settled_step),
        dt=dt,
        interval_steps=np.diff(event_step).astype(np.int64),
        gain=gains,
        update=camera.valid,
        fresh=loop.fresh,
        held=loop.held,
        event_time=event_step * dt,
        cov0=start_cov,
        gen0=start_gen,
        cold=not warm_start,
        first=np.searchsorted(arrived, np.arange(M + 2)).astype(np.int64),
        tau=tau_k,
    )
    # the last valid posterior of each event (event 0 counts as one), for a lost point
    valid_event = np.vstack([np.ones((1, C), bool), use])
    ref = np.maximum.accumulate(np.where(valid_event, np.arange(M + 1)[:, None], 0), axis=0)
    cols = np.arange(C)
    ref_pos = states[ref, cols, 0]  # (M + 1, C)
    ref_time = (event_step * dt)[ref]  # (M + 1, C)
    ref_bound = np.repeat(at_frame, 3, axis=1)[ref, cols]
    tau = tau_k[:, None] * np.ones((1, C))
    out, lost = coast(states[arrived], unseen[arrived], tau, max_coast_s, with_acceleration=False)
    gone = (
        ref_bound[arrived]
        + max_speed * ((k * dt)[:, None] - ref_time[arrived])
        + point_norm(out[:, :, 0] - ref_pos[arrived], P)
    )
    bound = np.where(lost, gone, np.repeat(tracked, 3, axis=1)).reshape(T, P, 3).max(axis=2)
    bound[bound < ROUNDING_M] = 0.0  # an exact frame (no noise, no age): zero, not rounding
    text = (
        f"camera {camera.rate_hz:g} Hz, noise {camera.noise_std_m * 1000:g} mm, latency "
        f"{camera.latency_s * 1000:g} ms, seed {camera.seed}; constant-acceleration Kalman filter, "
        f"jerk std {jerk_std:g} m/s^2.5, coasting <= {max_coast_s:g} s, "
        f"{'warm' if warm_start else 'cold'} start"
    )
    return HumanEstimate(
        t=samples.t,
        names=samples.names,
        position=out[:, :, 0].reshape(T, P, 3),
        velocity=out[:, :, 1].reshape(T, P, 3),
        acceleration=out[:, :, 2].reshape(T, P, 3),
        valid=np.logical_not(lost.reshape(T, P, 3).any(axis=2)),
        description=text,
        position_bound=bound,
    )


BOUND_PATH_ENV = "ISOCERT_BOUND_PATH"


def bound_series_for_hot_path() -> Callable[..., tuple[FloatArray, FloatArray]]:
    """``estimate_bound_fast.bound_series`` (compiled), or the NumPy reference
    ``estimate_bound.bound_series`` when ``BOUND_PATH_ENV`` is "numpy" (a variable of its own:
    the filter's ISOCERT_HOT_PATH compares the filter's two paths on the same estimate)."""
    if os.environ.get(BOUND_PATH_ENV, "fast") == "numpy":
        from isocert.human.estimate_bound import bound_series

        return bound_series
    from isocert.human.estimate_bound_fast import bound_series as compiled

    return compiled


ESTIMATE_PATH_ENV = "ISOCERT_ESTIMATE_PATH"


def frame_loop_for_path() -> Callable[..., FrameLoop]:
    """The filter's frame loop: ``estimate_fast.frame_loop`` (the gains once per valid/gap
    pattern, the state update compiled; bit for bit the reference's arrays), or the NumPy
    reference ``estimate_loop.frame_loop`` when ``ESTIMATE_PATH_ENV`` is "numpy"."""
    if os.environ.get(ESTIMATE_PATH_ENV, "fast") == "numpy":
        return frame_loop_reference
    from isocert.human.estimate_fast import frame_loop

    return frame_loop


def estimate(
    samples: HumanSamples,
    *,
    rate_hz: float = 60.0,
    noise_std_m: float = 0.005,
    latency_s: float = 0.0,
    jerk_std: float | None = None,
    max_coast_s: float = DEFAULT_MAX_COAST_S,
    warm_start: bool = True,
    seed: int = 0,
    max_acceleration: float = DEFAULT_MAX_ACCELERATION,
    max_speed: float = DEFAULT_MAX_SPEED,
    latency_compensation: bool = True,
) -> HumanEstimate:
    """Track ``samples`` with a camera (see :func:`track`) and Kalman-filter the frames
    (see :func:`kalman_filter`, which also bounds the prediction error)."""
    camera = track(
        samples, rate_hz=rate_hz, noise_std_m=noise_std_m, latency_s=latency_s, seed=seed
    )
    return kalman_filter(
        samples,
        camera,
        jerk_std=jerk_std,
        max_coast_s=max_coast_s,
        warm_start=warm_start,
        max_acceleration=max_acceleration,
        max_speed=max_speed,
        latency_compensation=latency_compensation,
    )
