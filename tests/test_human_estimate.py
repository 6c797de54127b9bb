"""Camera tracking and the constant-acceleration Kalman filter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad_vec

from isocert.errors import ModelError
from isocert.human.estimate import (
    estimate,
    kalman_filter,
    process_noise,
    steady_state_covariance,
    track,
    transition,
)
from isocert.human.motion import GapReport, HumanSamples, samples
from isocert.human.recorded import map_segments, read_vicon_csv
from isocert.human.synthetic import periodic, random_reaching


def polynomial_samples(duration_s: float, dt: float, p0, v0, a0) -> HumanSamples:
    """One point on p0 + v0 t + a0 t^2 / 2 (constant acceleration)."""
    t = np.arange(round(duration_s / dt)) * dt
    p0, v0, a0 = (np.asarray(x, dtype=float) for x in (p0, v0, a0))
    pos = p0 + v0 * t[:, None] + 0.5 * a0 * t[:, None] ** 2
    vel = v0 + a0 * t[:, None]
    acc = np.broadcast_to(a0, pos.shape)
    return HumanSamples(
        t=t,
        names=("hand",),
        position=pos[:, None],
        velocity=vel[:, None],
        acceleration=acc[:, None],
        valid=np.ones((len(t), 1), dtype=bool),
        gaps=(GapReport("hand"),),
        source="constant acceleration",
    )


def test_process_noise_is_the_integral_of_white_jerk() -> None:
    tau, q = 0.0167, 20.0
    G = np.array([0.0, 0.0, 1.0])
    integral, _ = quad_vec(lambda s: transition(s) @ np.outer(G, G) @ transition(s).T, 0.0, tau)
    np.testing.assert_allclose(process_noise(tau, q), q**2 * integral, rtol=1e-10)
    # two half steps give one full step: F Q F^T + Q
    F, Q = transition(tau / 2), process_noise(tau / 2, q)
    np.testing.assert_allclose(F @ Q @ F.T + Q, process_noise(tau, q), rtol=1e-10)
    np.testing.assert_allclose(transition(0.3) @ transition(0.2), transition(0.5), rtol=1e-14)


def test_steady_state_covariance_is_a_fixed_point() -> None:
    period, q, r = 1 / 60, 20.0, 0.005
    prior = steady_state_covariance(period, q, r)
    gain = prior[:, 0] / (prior[0, 0] + r**2)
    posterior = prior - np.outer(gain, prior[0])
    F = transition(period)
    np.testing.assert_allclose(F @ posterior @ F.T + process_noise(period, q), prior, rtol=1e-9)
    assert np.all(np.linalg.eigvalsh(prior) > 0.0)


def test_track_frames_rate_and_noise() -> None:
    s = polynomial_samples(10.0, 0.002, (0, 0, 0), (0, 0, 0), (0, 0, 0))
    cam = track(s, rate_hz=60.0, noise_std_m=0.005, seed=1)
    assert len(cam.step) == 600
    np.testing.assert_allclose(cam.t, cam.step * 0.002)
    assert np.abs(cam.t - np.arange(600) / 60.0).max() <= 0.001 + 1e-12  # on the nearest step
    assert np.std(cam.position) == pytest.approx(0.005, rel=0.05)
    again = track(s, rate_hz=60.0, noise_std_m=0.005, seed=1)
    np.testing.assert_array_equal(cam.position, again.position)
    assert np.abs(track(s, seed=2).position - cam.position).max() > 0.001
    with pytest.raises(ModelError, match="camera rate"):
        track(s, rate_hz=1000.0)


def test_noiseless_constant_acceleration_converges_to_truth() -> None:
    s = polynomial_samples(4.0, 0.002, (0.5, -0.2, 1.0), (0.3, 0.0, -0.1), (0.5, -1.0, 0.2))
    est = estimate(s, rate_hz=60.0, noise_std_m=0.0, warm_start=False, seed=0)
    late = s.t > 2.0
    # Between frames the estimate is the last posterior at constant velocity (latency
    # compensation, isocert.human.estimate): exactly 1/2 a tau^2 and a tau short of the truth
    # at the frame's age tau, and exact on the frame steps themselves.
    frames = track(s, rate_hz=60.0, noise_std_m=0.0).step
    k = np.arange(len(s.t))
    tau = (k - frames[np.searchsorted(frames, k, side="right") - 1]) * 0.002
    a0 = np.array([0.5, -1.0, 0.2])
    expected_p = s.position[:, 0] - 0.5 * a0 * tau[:, None] ** 2
    expected_v = s.velocity[:, 0] - a0 * tau[:, None]
    np.testing.assert_allclose(est.position[late, 0], expected_p[late], atol=1e-6)
    np.testing.assert_allclose(est.velocity[late, 0], expected_v[late], atol=1e-4)
    np.testing.assert_allclose(est.acceleration[late], s.acceleration[late], atol=1e-2)
    on_frame = np.isin(k, frames) & late
    assert on_frame.sum() > 100 and tau[late].max() > 0.015
    np.testing.assert_allclose(est.position[on_frame], s.position[on_frame], atol=1e-6)
    np.testing.assert_array_equal(
        est.velocity[0], 0.0
    )  # started cold, at rest: convergence is real


def test_latency_is_compensated_by_prediction() -> None:
    s = polynomial_samples(4.0, 0.002, (0, 0, 0), (1.0, 0.5, 0.0), (0, 0, 0))
    est = estimate(s, noise_std_m=0.0, latency_s=0.1, warm_start=False, seed=0)
    late = s.t > 3.0
    np.testing.assert_allclose(est.position[late], s.position[late], atol=1e-6)
    np.testing.assert_allclose(est.velocity[late], s.velocity[late], atol=1e-5)
    assert "latency 100 ms" in est.description


def fd_and_kalman_velocity_rms(s: HumanSamples, seed: int) -> tuple[float, float]:
    cam = track(s, rate_hz=60.0, noise_std_m=0.005, seed=seed)
    est = kalman_filter(s, cam)
    naive = np.diff(cam.position, axis=0) * 60.0  # frame-to-frame differences
    naive_err = naive - s.velocity[cam.step[1:]]
    kalman_err = est.velocity - s.velocity
    return float(np.sqrt(np.mean(naive_err**2))), float(np.sqrt(np.mean(kalman_err**2)))


@pytest.mark.parametrize(
    "source",
    [
        random_reaching((0, 0, 0), (0.6, 0.6, 0.4), seed=1),
        periodic((0.4, 0, 1), (0.2, 0, 0), 3.4),
    ],
    ids=["reaching", "periodic"],
)
def test_noisy_velocity_much_better_than_finite_differences(source) -> None:
    s = samples(source, 10.0)
    naive, kalman = fd_and_kalman_velocity_rms(s, seed=5)
    assert naive == pytest.approx(np.sqrt(2) * 0.005 * 60, rel=0.1)  # sqrt(2) sigma rate
    assert kalman < 0.4 * naive


@pytest.mark.suite
def test_gaps_predict_only_and_never_nan(shared_dir: Path) -> None:
    take = read_vicon_csv(
        shared_dir / "data" / "human_motion" / "vicon" / "CollaborativeHammering" / "0.csv"
    )
    s = samples(map_segments(take, {"hand": "left_hand", "arm": "right_elbow"}), 17.0)
    est = estimate(s, seed=3)
    for arr in (est.position, est.velocity, est.acceleration):
        assert np.isfinite(arr).all()
    assert est.valid[:, 1].all()
    gap = ~s.valid[:, 0]
    lost = ~est.valid[:, 0]
    # lost only inside flagged gaps, or until the first frame after one (1/60 s)
    frame = round(1 / 60 / 0.002) + 1
    near_gap = np.convolve(gap, np.ones(frame, dtype=bool))[: len(gap)] > 0
    assert lost.sum() > 0 and np.all(near_gap[lost])
    first = np.flatnonzero(gap)[0]
    k = first + round(0.4 / 0.002)  # past the 0.25 s coasting limit: held, at rest
    assert not est.valid[k, 0]
    np.testing.assert_allclose(est.position[k, 0], est.position[k + 100, 0])
    assert np.all(est.velocity[k, 0] == 0.0)
    after = np.flatnonzero(gap)[-1] + round(0.5 / 0.002)  # tracked again: recovered
    assert est.valid[after, 0]
    assert np.linalg.norm(est.position[after, 0] - s.position[after, 0]) < 0.02


def test_estimate_is_seeded() -> None:
    s = samples(periodic((0, 0, 1), (0.2, 0, 0), 2.0), 3.0)
    a, b, c = estimate(s, seed=4), estimate(s, seed=4), estimate(s, seed=5)
    np.testing.assert_array_equal(a.velocity, b.velocity)
    assert np.abs(a.velocity - c.velocity).max() > 1e-3
    with pytest.raises(ValueError):
        a.position[0, 0, 0] = 0.0


def test_invalid_filter_settings() -> None:
    s = samples(periodic((0, 0, 1), (0.2, 0, 0), 2.0), 1.0)
    cam = track(s, latency_s=0.2)
    with pytest.raises(ModelError, match="max_coast_s"):
        kalman_filter(s, cam, max_coast_s=0.1)
    with pytest.raises(ModelError, match="jerk_std"):
        kalman_filter(s, cam, jerk_std=0.0)
