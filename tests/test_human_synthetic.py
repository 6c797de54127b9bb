"""Synthetic human motion: minimum-jerk profile, limits, analytic derivatives, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from isocert.errors import ModelError
from isocert.human.motion import combine, samples
from isocert.human.synthetic import (
    MIN_JERK_PEAK_ACCELERATION,
    MIN_JERK_PEAK_SPEED,
    REACHING_SPEED_MPS,
    linear_approach_retreat,
    minimum_jerk,
    minimum_jerk_duration,
    periodic,
    random_reaching,
    static,
)


def central_difference(y: np.ndarray, dt: float) -> np.ndarray:
    """d/dt of y (T, ...) at the interior samples 1..T-2."""
    return (y[2:] - y[:-2]) / (2.0 * dt)


def integrated(y: np.ndarray, dt: float) -> np.ndarray:
    """Cumulative trapezoid integral of y (T, ...) from the first sample."""
    steps = 0.5 * (y[1:] + y[:-1]) * dt
    return np.concatenate([np.zeros_like(y[:1]), np.cumsum(steps, axis=0)])


def assert_derivatives_consistent(s, dt: float, tol: float) -> None:
    """Position and velocity are the integrals of velocity and acceleration (integration,
    unlike differencing, is not upset by the jerk steps where moves start and stop)."""
    np.testing.assert_allclose(s.position - s.position[0], integrated(s.velocity, dt), atol=tol)
    np.testing.assert_allclose(s.velocity - s.velocity[0], integrated(s.acceleration, dt), atol=tol)


def test_minimum_jerk_endpoints_and_peaks() -> None:
    s, ds, dds = minimum_jerk(np.array([0.0, 1.0]))
    np.testing.assert_allclose(s, [0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(ds, [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(dds, [0.0, 0.0], atol=1e-15)
    u = np.linspace(0.0, 1.0, 200_001)
    s, ds, dds = minimum_jerk(u)
    assert ds.max() == pytest.approx(MIN_JERK_PEAK_SPEED, rel=1e-9)
    assert np.abs(dds).max() == pytest.approx(MIN_JERK_PEAK_ACCELERATION, rel=1e-8)
    h = u[1] - u[0]
    np.testing.assert_allclose(central_difference(s, h), ds[1:-1], atol=1e-8)
    np.testing.assert_allclose(central_difference(ds, h), dds[1:-1], atol=1e-7)


def test_minimum_jerk_duration_respects_both_limits() -> None:
    # long move: speed binds; short move: acceleration binds
    assert minimum_jerk_duration(2.0, 2.0, 10.0) == pytest.approx(1.875 * 2.0 / 2.0)
    assert minimum_jerk_duration(0.2, 2.0, 10.0) == pytest.approx(
        np.sqrt(10 / np.sqrt(3) * 0.2 / 10.0)
    )
    with pytest.raises(ModelError, match="positive"):
        minimum_jerk_duration(1.0, 0.0, 10.0)


def test_approach_retreat_profile() -> None:
    start, end = np.array([0.0, 0.0, 1.0]), np.array([0.5, 0.2, 1.0])
    src = linear_approach_retreat(start, end, t_start=0.5, t_move=0.8, t_hold=0.4)
    dt = 0.001
    s = samples(src, 3.0, dt)

    def at(t: float) -> int:
        return round(t / dt)

    for k, where in ((at(0.5), start), (at(1.3), end), (at(1.7), end), (at(2.5), start)):
        np.testing.assert_allclose(s.position[k, 0], where, atol=1e-12)
        np.testing.assert_allclose(s.velocity[k, 0], 0.0, atol=1e-12)
        np.testing.assert_allclose(s.acceleration[k, 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(
        s.position[at(1.3) : at(1.7), 0], np.broadcast_to(end, (400, 3)), atol=1e-12
    )
    speed = np.linalg.norm(s.velocity[:, 0], axis=1)
    assert speed.max() == pytest.approx(1.875 * np.linalg.norm(end - start) / 0.8, rel=1e-5)
    assert_derivatives_consistent(s, dt, tol=2e-5)


def test_approach_retreat_repeats_with_period() -> None:
    src = linear_approach_retreat(
        (0, 0, 0), (0.3, 0, 0), t_start=0.2, t_move=0.5, t_hold=0.3, repeat=True, t_pause=0.1
    )
    period = 2 * 0.5 + 0.3 + 0.1
    t = np.linspace(0.2, 3.0, 500)
    a, b = src.sample(t), src.sample(t + period)
    np.testing.assert_allclose(a.position, b.position, atol=1e-12)
    np.testing.assert_allclose(a.velocity, b.velocity, atol=1e-12)
    once = linear_approach_retreat((0, 0, 0), (0.3, 0, 0), t_start=0.2, t_move=0.5, t_hold=0.3)
    late = once.sample(np.array([0.2 + period + 0.3]))
    np.testing.assert_allclose(late.position[0, 0], 0.0, atol=1e-15)  # no repeat: stays home


def test_periodic_matches_closed_form() -> None:
    src = periodic((0.4, 0.0, 0.9), (0.2, 0.05, 0.0), period_s=3.4, phase=0.3)
    dt = 0.001
    s = samples(src, 4.0, dt)
    w = 2 * np.pi / 3.4
    t = s.t
    np.testing.assert_allclose(s.position[:, 0, 0], 0.4 + 0.2 * np.sin(w * t + 0.3), atol=1e-14)
    np.testing.assert_allclose(s.velocity[:, 0, 1], 0.05 * w * np.cos(w * t + 0.3), atol=1e-14)
    assert_derivatives_consistent(s, dt, tol=1e-6)
    assert "peak speed 0.381 m/s" in src.description


def test_random_reaching_respects_speed_and_acceleration_limits() -> None:
    src = random_reaching(
        (0.0, -0.5, 0.5), (1.5, 0.5, 1.5), v_max=REACHING_SPEED_MPS, a_max=10.0, seed=7
    )
    dt = 0.001
    s = samples(src, 30.0, dt)
    speed = np.linalg.norm(s.velocity[:, 0], axis=1)
    accel = np.linalg.norm(s.acceleration[:, 0], axis=1)
    assert speed.max() <= 2.0 * (1 + 1e-9)
    assert accel.max() <= 10.0 * (1 + 1e-9)
    # the limits are reached, not just respected: long moves hit v_max, short ones a_max
    assert speed.max() > 0.95 * 2.0
    assert accel.max() > 0.95 * 10.0
    assert np.all(s.position >= np.array([0.0, -0.5, 0.5]) - 1e-12)
    assert np.all(s.position <= np.array([1.5, 0.5, 1.5]) + 1e-12)
    assert_derivatives_consistent(s, dt, tol=1e-4)


def test_random_reaching_is_seeded_and_prefix_stable() -> None:
    box = ((0, 0, 0), (1, 1, 1))
    a = samples(random_reaching(*box, seed=3), 10.0)
    b = samples(random_reaching(*box, seed=3), 20.0)
    c = samples(random_reaching(*box, seed=4), 10.0)
    np.testing.assert_array_equal(a.position, b.position[: len(a.t)])
    assert np.abs(a.position - c.position).max() > 0.1
    assert "seed 3" in a.source


def test_points_move_rigidly_together() -> None:
    offsets = {"hand": (0.0, 0.0, 0.0), "lower_arm": (-0.25, 0.0, -0.05)}
    s = samples(periodic((0, 0, 1), (0.3, 0, 0), 2.0, points=offsets), 2.0)
    assert s.names == ("hand", "lower_arm")
    np.testing.assert_allclose(
        s.position[:, 1] - s.position[:, 0], np.broadcast_to((-0.25, 0, -0.05), (1000, 3))
    )
    np.testing.assert_array_equal(s.velocity[:, 0], s.velocity[:, 1])
    np.testing.assert_array_equal(s.acceleration[:, 0], s.acceleration[:, 1])


def test_samples_grid_and_read_only_results() -> None:
    s = samples(static((0.1, 0.2, 0.3)), 1.0, 0.002)
    assert len(s.t) == 500
    np.testing.assert_allclose(s.t, np.arange(500) * 0.002)
    assert s.valid.all() and s.gaps[0].flagged_s == () and s.gaps[0].gaps == 0
    with pytest.raises(ValueError):
        s.position[0, 0, 0] = 1.0
    with pytest.raises(ModelError, match="at least one step"):
        samples(static((0, 0, 0)), 0.0)


def test_combine_concatenates_points_and_refuses_repeats() -> None:
    both = combine(
        [
            static((0, 0, 0), points={"head": (0, 0, 0)}),
            periodic((0, 0, 0), (0.1, 0, 0), 1.0, points={"hand": (0, 0, 0)}),
        ]
    )
    s = samples(both, 0.5)
    assert s.names == ("head", "hand") and s.position.shape == (250, 2, 3)
    with pytest.raises(ModelError, match="repeat point names"):
        combine([static((0, 0, 0)), static((1, 0, 0))])


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: static((0, np.nan, 0)), "finite"),
        (lambda: linear_approach_retreat((0, 0, 0), (1, 0, 0), t_move=-1.0), "t_move"),
        (lambda: random_reaching((0, 0, 0), (1, -1, 1)), "box_max"),
        (lambda: periodic((0, 0, 0), (1, 0, 0), period_s=0.0), "period_s"),
        (lambda: static((0, 0, 0), points={}), "at least one point"),
    ],
)
def test_invalid_parameters_raise_model_error(build, message: str) -> None:
    with pytest.raises(ModelError, match=message):
        build()
