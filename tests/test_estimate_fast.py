"""The Kalman filter's fast frame loop (isocert.human.estimate_fast) equals its NumPy reference
(isocert.human.estimate_loop) bit for bit: on random states, on the paper cell, on a real
take with a long tracking gap (lost, held, seen again), cold start, no latency compensation,
several camera rates, latencies and noise. Every comparison is exact (array_equal), never a
tolerance: the fast path promises the reference's floating-point operations in their order."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from isocert.human import estimate_fast, estimate_loop
from isocert.human.estimate import (
    ESTIMATE_PATH_ENV,
    HumanEstimate,
    estimate,
    frame_loop_for_path,
    kalman_filter,
    steady_state_covariance,
    track,
)
from isocert.human.motion import GapReport, HumanSamples, samples
from isocert.human.recorded import map_segments, read_vicon_csv
from isocert.human.synthetic import random_reaching
from isocert.model.build import load_cell
from isocert.sim.scenario import human_motion

CELLS = Path(__file__).resolve().parents[1] / "cells"
FIELDS = ("position", "velocity", "acceleration", "valid", "position_bound")


def _both(monkeypatch: pytest.MonkeyPatch, run: object) -> tuple[HumanEstimate, HumanEstimate]:
    got = []
    for path in ("numpy", "fast"):
        monkeypatch.setenv(ESTIMATE_PATH_ENV, path)
        got.append(run())  # type: ignore[operator]
    return got[0], got[1]


def _assert_identical(ref: HumanEstimate, fast: HumanEstimate) -> None:
    for name in FIELDS:
        a, b = getattr(ref, name), getattr(fast, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert np.array_equal(a, b), f"{name}: max |diff| {np.max(np.abs(a - b)):.3g}"


def _assert_loops_identical(a: estimate_loop.FrameLoop, b: estimate_loop.FrameLoop) -> None:
    for name in ("states", "unseen", "gains", "fresh", "held"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y), name


def test_the_switch_selects_each_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ESTIMATE_PATH_ENV, "numpy")
    assert frame_loop_for_path() is estimate_loop.frame_loop
    monkeypatch.delenv(ESTIMATE_PATH_ENV)
    assert frame_loop_for_path() is estimate_fast.frame_loop


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_states_gaps_and_intervals(seed: int) -> None:
    """Random priors, frames, per-point gap patterns (short gaps that coast, long ones that
    lose the point and see it again) and frame intervals of 1-9 steps."""
    rng = np.random.default_rng(seed)
    P, M, dt = 4, 1500, 0.002
    C = 3 * P
    valid = np.ones((M, P), bool)
    for p in range(1, P):  # point 0 never has a gap; the others a random gap pattern
        for _ in range(rng.integers(1, 6)):
            lo = int(rng.integers(0, M - 10))
            valid[lo : lo + int(rng.integers(1, 300)), p] = False
    valid[:, 3] = valid[:, 2]  # two points share a pattern (one gain computation)
    use = np.repeat(valid, 3, axis=1)
    interval = rng.integers(1, 10, size=M).astype(np.int64)
    interval[: M // 2] = rng.choice([8, 9], size=M // 2)  # a 60 Hz-like stretch
    x0 = rng.normal(0.0, 1.0, (C, 3))
    cov0 = np.broadcast_to(steady_state_covariance(1 / 60, 20.0, 0.002), (C, 3, 3)).copy()
    z = rng.normal(0.0, 0.5, (M, C))
    kw = {"dt": dt, "jerk_std": 20.0, "noise_var": 0.002**2, "max_coast_s": 0.25}
    ref = estimate_loop.frame_loop(x0, cov0, z, use, interval, **kw)
    fast = estimate_fast.frame_loop(x0, cov0, z, use, interval, **kw)
    assert ref.fresh.any() and (ref.unseen > 0.25).any()  # lost, then seen again: exercised
    _assert_loops_identical(ref, fast)


def test_columns_with_their_own_start_or_axis_pattern() -> None:
    """The fast path groups columns by start covariance and pattern: a column that differs
    from its point's other axes in either keeps its own gains."""
    rng = np.random.default_rng(7)
    M, C = 400, 6
    use = np.ones((M, C), bool)
    use[100:180, 4] = False  # one axis of point 1 alone
    cov0 = np.broadcast_to(np.diag([1.0, 4.0, 100.0]), (C, 3, 3)).copy()
    cov0[1] *= 2.0
    interval = np.ones(M, np.int64)
    x0, z = rng.normal(size=(C, 3)), rng.normal(size=(M, C))
    kw = {"dt": 0.002, "jerk_std": 5.0, "noise_var": 1e-6, "max_coast_s": 0.1}
    _assert_loops_identical(
        estimate_loop.frame_loop(x0, cov0, z, use, interval, **kw),
        estimate_fast.frame_loop(x0, cov0, z, use, interval, **kw),
    )


def _brute_gains(cov0, use, interval, dt, jerk_std, r):  # type: ignore[no-untyped-def]
    """Every frame stepped, no cycle copy: the independent check of ``pattern_gains``."""
    cov, out = cov0[None].copy(), []
    for valid, n in zip(use, interval, strict=True):
        F, Q = estimate_loop.transition(n * dt), estimate_loop.process_noise(n * dt, jerk_std)
        cov = F @ cov @ F.T + Q
        s = np.maximum(cov[:, 0, 0] + r, 1e-18)
        gain = np.where(np.array([[valid]]), cov[:, :, 0] / s[:, None], 0.0)
        cov = cov - gain[:, :, None] * cov[:, None, 0, :]
        cov = 0.5 * (cov + cov.transpose(0, 2, 1))
        out.append(gain[0])
    return np.array(out)


@pytest.mark.parametrize(
    ("rate", "noise", "gap"),
    [(500.0, 0.0, None), (60.0, 0.002, (900, 960)), (7.3, 0.005, None), (120.0, 0.0, (10, 11))],
)
def test_pattern_gains_copy_cycles_exactly(
    rate: float, noise: float, gap: tuple[int, int] | None
) -> None:
    dt, M = 0.002, 3000
    step = np.rint(np.arange(M + 1) / (rate * dt)).astype(np.int64)
    interval = np.diff(step)
    use = np.ones(M, bool)
    if gap is not None:
        use[gap[0] : gap[1]] = False
    cov0 = steady_state_covariance(1 / rate, 20.0, noise)
    got = estimate_fast.pattern_gains(cov0, use, interval, dt=dt, jerk_std=20.0, noise_var=noise**2)
    assert np.array_equal(got, _brute_gains(cov0, use, interval, dt, 20.0, noise**2))


@pytest.mark.parametrize("remembered", [3, 40])
def test_pattern_gains_with_a_short_memory(
    monkeypatch: pytest.MonkeyPatch, remembered: int
) -> None:
    """The memory of seen frames is bounded (SEEN_MAX): a cycle longer than it is never
    found and the frames are stepped on (3), a shorter one is still copied (40); both
    exact."""
    monkeypatch.setattr(estimate_fast, "SEEN_MAX", remembered)
    dt, M = 0.002, 2000
    interval = np.ones(M, np.int64)
    use = np.ones(M, bool)
    use[700:720] = False
    cov0 = np.diag([1.0, 4.0, 100.0])
    got = estimate_fast.pattern_gains(cov0, use, interval, dt=dt, jerk_std=1.3, noise_var=0.0)
    assert np.array_equal(got, _brute_gains(cov0, use, interval, dt, 1.3, 0.0))


def _circles(T: int, gap: tuple[int, int] | None, dt: float = 0.002) -> HumanSamples:
    t = np.arange(T) * dt
    pos, vel, acc = (np.zeros((T, 2, 3)) for _ in range(3))
    for i, phase in enumerate((0.0, 1.0)):
        w = 4.0 * t + phase
        pos[:, i, 0], pos[:, i, 1] = 0.2 * np.cos(w), 0.2 * np.sin(w)
        vel[:, i, 0], vel[:, i, 1] = -0.8 * np.sin(w), 0.8 * np.cos(w)
        acc[:, i, :2] = -16.0 * pos[:, i, :2]
    valid = np.ones((T, 2), bool)
    if gap is not None:
        valid[gap[0] : gap[1], 1] = False
    return HumanSamples(t, ("a", "b"), pos, vel, acc, valid, (GapReport("a"), GapReport("b")), "o")


@pytest.mark.parametrize(
    ("rate", "noise", "latency", "gap", "warm", "compensate"),
    [
        (500.0, 0.0, 0.0, None, True, True),  # the paper's ideal sensing
        (60.0, 0.002, 0.0, None, True, True),  # the scenario cells' camera
        (60.0, 0.002, 0.1, (500, 800), True, True),  # lost 0.6 s, then seen again
        (30.0, 0.005, 0.15, (400, 470), True, True),  # skipped frames, coasting, not lost
        (500.0, 0.0, 0.0, (600, 900), False, True),  # cold start, a frame every step
        (90.0, 0.003, 0.05, (200, 700), False, False),  # cold, no latency compensation
        (250.0, 0.001, 0.02, None, True, False),
        (7.3, 0.01, 0.0, (100, 400), True, True),
    ],
)
def test_kalman_filter_paths_identical(
    monkeypatch: pytest.MonkeyPatch,
    rate: float,
    noise: float,
    latency: float,
    gap: tuple[int, int] | None,
    warm: bool,
    compensate: bool,
) -> None:
    truth = _circles(1500, gap)
    camera = track(truth, rate_hz=rate, noise_std_m=noise, latency_s=latency, seed=11)
    ref, fast = _both(
        monkeypatch,
        lambda: kalman_filter(
            truth,
            camera,
            max_acceleration=3.2,
            max_speed=0.8,
            warm_start=warm,
            latency_compensation=compensate,
            max_coast_s=max(0.25, latency + 2.0 / rate),
        ),
    )
    if gap is not None and gap[1] - gap[0] > 200:
        assert not ref.valid[:, 1].all()  # the lost stretch is in the comparison
    _assert_identical(ref, fast)


@pytest.mark.parametrize(
    ("cell", "horizon"),
    [
        ("ur5_paper.yaml", 19.59),
        ("ur5_paper_whole_body.yaml", 24.0),
        ("scenarios/handover.yaml", 30.0),
    ],
)
def test_bundled_cells_estimate_identical(
    monkeypatch: pytest.MonkeyPatch, cell: str, horizon: float
) -> None:
    """The bundled cells' motion and sensing (the paper's 500 Hz without noise; the handover's
    60 Hz camera with 2 mm noise), through ``human_motion`` as ``simulate`` calls it, over
    the horizon ``simulate`` uses."""
    loaded = load_cell(CELLS / cell)
    ref, fast = _both(monkeypatch, lambda: human_motion(loaded, horizon, 0)[1])
    _assert_identical(ref, fast)


def test_real_take_with_a_long_gap_identical(
    monkeypatch: pytest.MonkeyPatch, motion_dir: Path
) -> None:
    """The hammering excerpt: the left hand missing for 2.58 s (lost, held, seen again), the
    right elbow tracked throughout (two gain patterns)."""
    take = read_vicon_csv(motion_dir / "hammering_frames_381_700.csv")
    s = samples(map_segments(take, {"hand": "left_hand", "arm": "right_elbow"}), 3.19)
    for kw in ({"seed": 3}, {"seed": 4, "rate_hz": 120.0, "latency_s": 0.03, "warm_start": False}):
        ref, fast = _both(monkeypatch, lambda kw=kw: estimate(s, **kw))  # type: ignore[misc]
        assert not ref.valid[:, 0].all() and ref.valid[-1, 0]  # lost, then seen again
        _assert_identical(ref, fast)


def test_random_reaching_identical(monkeypatch: pytest.MonkeyPatch) -> None:
    truth = samples(random_reaching([0.3, -0.4, 0.2], [0.7, 0.2, 0.6], seed=5), 6.0, 0.002)
    ref, fast = _both(monkeypatch, lambda: estimate(truth, rate_hz=60.0, noise_std_m=0.005, seed=9))
    _assert_identical(ref, fast)


@pytest.mark.suite
def test_recorded_take_cell_estimate_identical(monkeypatch: pytest.MonkeyPatch) -> None:
    """A recorded-take cell (the CollaborativeHammering Vicon take of ../shared, three points,
    60 Hz camera with 2 mm noise) over the 30 s horizon ``simulate`` uses."""
    loaded = load_cell(CELLS / "scenarios" / "recorded_hammering.yaml")
    ref, fast = _both(monkeypatch, lambda: human_motion(loaded, 30.0, 0)[1])
    assert len(ref.names) == 3
    _assert_identical(ref, fast)
