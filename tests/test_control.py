"""Reference trajectories and the nominal PD: endpoints, derivatives, limits, cycles, errors."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from isocert.errors import ModelError
from isocert.sim.control import (
    KD_TABLE_I,
    KP_TABLE_I,
    CartesianTrajectory,
    Profile,
    Reference,
    RefState,
    cartesian_reference_from_joint,
    cartesian_trajectory,
    joint_trajectory,
    nominal_acceleration,
)

PROFILES: tuple[Profile, ...] = ("minimum_jerk", "trapezoidal")
# Open path (a return segment is added) with a long, a short and a diagonal segment.
W = np.array([[0.4, 0.0, 0.3], [0.4, 0.5, 0.3], [0.38, 0.52, 0.31], [0.0, 0.2, 0.6]])
V_MAX, A_MAX = 0.5, 2.0


def _traj(profile: Profile, **kw: Any) -> CartesianTrajectory:
    args: dict[str, Any] = {"speed": V_MAX, "acceleration": A_MAX, "profile": profile}
    args.update(kw)
    return cartesian_trajectory(W, **args)


def _switch_times(tr: CartesianTrajectory) -> np.ndarray:
    """Every instant where the trapezoid's acceleration may jump [s]."""
    sched = tr._schedule
    starts, T, ta = tr.segment_start_times, sched.move_time, sched.t_acc
    j = np.arange(starts.size) % T.size
    return np.concatenate([starts, starts + ta[j], starts + T[j] - ta[j], starts + T[j]])


def _away_from(t: np.ndarray, switches: np.ndarray, margin: float) -> np.ndarray:
    keep: np.ndarray = np.min(np.abs(t[:, None] - switches[None, :]), axis=1) > margin
    return keep


@pytest.mark.parametrize("profile", PROFILES)
def test_endpoints_and_rest_to_rest(profile: Profile) -> None:
    tr = _traj(profile, dwell_s=0.1)
    assert tr.closed_by_return
    path = np.vstack([W, W[:1]])
    for i, t_end in enumerate(tr.segment_end_times):
        ref = tr.sample(float(t_end))
        np.testing.assert_allclose(ref.position, path[i + 1], atol=1e-12)
        np.testing.assert_allclose(ref.velocity, 0.0, atol=1e-12)
        start = tr.sample(float(tr.segment_start_times[i]))
        np.testing.assert_allclose(start.position, path[i], atol=1e-12)
        np.testing.assert_allclose(start.velocity, 0.0, atol=1e-12)
        if profile == "minimum_jerk":
            np.testing.assert_allclose(ref.acceleration, 0.0, atol=1e-9)
            just_after = tr.sample(float(tr.segment_start_times[i]) + 1e-9)
            np.testing.assert_allclose(just_after.acceleration, 0.0, atol=1e-6)


@pytest.mark.parametrize("profile", PROFILES)
def test_derivatives_match_finite_differences(profile: Profile) -> None:
    tr = _traj(profile, cycles=2, dwell_s=0.05)
    h = 1e-5
    t = np.random.default_rng(1).uniform(-0.2, tr.duration_s + 0.2, 600)
    if profile == "trapezoidal":  # acceleration is piecewise constant: skip its jumps
        t = t[_away_from(t, _switch_times(tr), 3 * h)]
    p_plus, v_plus, _ = tr.sample_many(t + h)
    p_minus, v_minus, _ = tr.sample_many(t - h)
    _, v, a = tr.sample_many(t)
    np.testing.assert_allclose((p_plus - p_minus) / (2 * h), v, atol=1e-6)
    np.testing.assert_allclose((v_plus - v_minus) / (2 * h), a, atol=1e-5)


@pytest.mark.parametrize("profile", PROFILES)
def test_sample_many_equals_sample(profile: Profile) -> None:
    tr = _traj(profile, cycles=2, dwell_s=0.1)
    t = np.concatenate([np.linspace(-1.0, tr.duration_s + 1.0, 777), tr.segment_end_times])
    p, v, a = tr.sample_many(t)
    for k, tk in enumerate(t):
        ref = tr.sample(float(tk))
        np.testing.assert_allclose(ref.position, p[k], atol=1e-14)
        np.testing.assert_allclose(ref.velocity, v[k], atol=1e-14)
        np.testing.assert_allclose(ref.acceleration, a[k], atol=1e-14)
    assert not p.flags.writeable and not ref.position.flags.writeable


@pytest.mark.parametrize("profile", PROFILES)
def test_limits_respected_and_reached(profile: Profile) -> None:
    tr = _traj(profile)
    t = np.linspace(0.0, tr.duration_s, 200_001)
    _, v, a = tr.sample_many(t)
    speed, acc = np.linalg.norm(v, axis=1), np.linalg.norm(a, axis=1)
    assert speed.max() <= V_MAX * (1 + 1e-12)
    assert acc.max() <= A_MAX * (1 + 1e-12)
    # Time-optimal within the profile: on every segment one of the two limits is active.
    for i, (t0, t1) in enumerate(zip(tr.segment_start_times, tr.segment_end_times, strict=True)):
        inside = (t > t0) & (t <= t1)
        ratio = max(speed[inside].max() / V_MAX, acc[inside].max() / A_MAX)
        assert ratio == pytest.approx(1.0, abs=2e-3), f"segment {i}"


def test_segment_durations_follow_the_formulas() -> None:
    lengths = np.linalg.norm(np.diff(np.vstack([W, W[:1]]), axis=0), axis=1)
    mj = _traj("minimum_jerk").segment_durations_s
    expected = np.maximum(
        15 * lengths / (8 * V_MAX), np.sqrt(10 * lengths / (math.sqrt(3) * A_MAX))
    )
    np.testing.assert_allclose(mj, expected, rtol=1e-12)
    tz = _traj("trapezoidal").segment_durations_s
    long_ = lengths >= V_MAX**2 / A_MAX
    assert long_.any() and (~long_).any()  # both a trapezoid and a triangle are exercised
    expected = np.where(long_, lengths / V_MAX + V_MAX / A_MAX, 2 * np.sqrt(lengths / A_MAX))
    np.testing.assert_allclose(tz, expected, rtol=1e-12)


def test_given_durations_and_the_trapezoid_thirds() -> None:
    durations = [1.0, 0.5, 2.0, 1.5]
    tr = cartesian_trajectory(W, durations=durations, profile="trapezoidal", dwell_s=0.25)
    np.testing.assert_allclose(tr.segment_durations_s, durations)
    assert tr.cycle_duration_s == pytest.approx(sum(durations) + 4 * 0.25)
    L = np.linalg.norm(W[1] - W[0])
    t = np.linspace(tr.segment_start_times[0], tr.segment_end_times[0], 30_001)
    _, v, a = tr.sample_many(t)
    assert np.linalg.norm(v, axis=1).max() == pytest.approx(1.5 * L / 1.0, rel=1e-9)
    assert np.linalg.norm(a, axis=1).max() == pytest.approx(4.5 * L / 1.0**2, rel=1e-9)


def test_closed_waypoints_get_no_return_segment() -> None:
    closed = np.vstack([W, W[:1]])
    tr = cartesian_trajectory(closed, durations=[1.0, 1.0, 1.0, 1.0])
    assert not tr.closed_by_return
    assert tr.segment_end_times.size == 4
    with pytest.raises(ModelError, match="4 segments"):
        cartesian_trajectory(W, durations=[1.0, 1.0, 1.0])


@pytest.mark.parametrize("profile", PROFILES)
def test_cycles_repeat_and_hold_after_end(profile: Profile) -> None:
    tr = _traj(profile, cycles=3, dwell_s=0.2)
    as_reference: Reference = tr  # mypy checks that it satisfies the protocol
    assert as_reference.duration_s == tr.duration_s
    assert tr.duration_s == pytest.approx(3 * tr.cycle_duration_s, rel=1e-12)
    assert tr.segment_end_times.size == 3 * 4
    t = np.random.default_rng(2).uniform(0.0, tr.cycle_duration_s, 200)
    for shift in (1, 2):
        p0, v0, _ = tr.sample_many(t)
        p1, v1, _ = tr.sample_many(t + shift * tr.cycle_duration_s)
        np.testing.assert_allclose(p1, p0, atol=1e-9)
        np.testing.assert_allclose(v1, v0, atol=1e-8)
    np.testing.assert_allclose(tr.final_position, W[0])
    for t_after in (tr.duration_s + 1e-6, tr.duration_s + 100.0, math.inf):
        ref = tr.sample(t_after)
        np.testing.assert_allclose(ref.position, W[0], atol=1e-12)
        assert not ref.velocity.any() and not ref.acceleration.any()
    before = tr.sample(-3.0)
    np.testing.assert_allclose(before.position, W[0])
    assert not before.velocity.any()


def test_dwell_holds_each_waypoint() -> None:
    tr = _traj("minimum_jerk", dwell_s=0.3)
    path = np.vstack([W, W[:1]])
    for i, t_start in enumerate(tr.segment_start_times):
        t = np.linspace(t_start - 0.3 + 1e-9, t_start, 17)
        p, v, a = tr.sample_many(t)
        np.testing.assert_allclose(p, np.broadcast_to(path[i], p.shape), atol=1e-12)
        assert not v.any() and not a.any()


def test_progress_is_monotone_from_zero_to_one() -> None:
    tr = _traj("minimum_jerk", cycles=2, dwell_s=0.1)
    t = np.linspace(-0.5, tr.duration_s + 0.5, 2001)
    prog = np.array([tr.progress(float(tk)) for tk in t])
    assert prog[0] == 0.0 and prog[-1] == 1.0
    assert np.all(np.diff(prog) >= -1e-15)
    assert tr.progress(tr.cycle_duration_s) == pytest.approx(0.5)
    # Arc length along one segment: progress * total length = distance from its start.
    t_mid = 0.37 * tr.segment_start_times[1] + 0.63 * tr.segment_end_times[1]
    arc = tr.progress(t_mid) * tr.path_length_m
    expected = np.linalg.norm(W[1] - W[0]) + np.linalg.norm(tr.sample(t_mid).position - W[1])
    assert arc == pytest.approx(expected, rel=1e-12)


# --- joint space -----------------------------------------------------------------------------

Q = np.array([[0.0, 0.5, -0.3], [1.2, 0.1, -0.3], [0.4, -0.6, 0.9]])
QD_MAX = np.array([1.0, 0.4, 2.0])
QDD_MAX = np.array([3.0, 5.0, 0.8])


@pytest.mark.parametrize("profile", PROFILES)
def test_joint_trajectory_synchronised_within_limits(profile: Profile) -> None:
    jt = joint_trajectory(Q, speed=QD_MAX, acceleration=QDD_MAX, profile=profile, cycles=2)
    path = np.vstack([Q, Q[:1]])
    t = np.linspace(0.0, jt.duration_s, 100_001)
    q, qd, qdd = jt.sample_many(t)
    assert (np.abs(qd) <= QD_MAX * (1 + 1e-12)).all()
    assert (np.abs(qdd) <= QDD_MAX * (1 + 1e-12)).all()
    for i, (t0, t1) in enumerate(zip(jt.segment_start_times, jt.segment_end_times, strict=True)):
        j = i % 3
        inside = (t >= t0) & (t <= t1)
        delta = path[j + 1] - path[j]
        # One scaling for all joints: q - q_start is parallel to delta at every instant.
        s = (q[inside] - path[j]) @ delta / (delta @ delta)
        np.testing.assert_allclose(q[inside], path[j] + s[:, None] * delta, atol=1e-12)
        np.testing.assert_allclose(jt.sample(float(t1))[0], path[j + 1], atol=1e-12)
        np.testing.assert_allclose(jt.sample(float(t1))[1], 0.0, atol=1e-12)
    span = np.abs(np.diff(path, axis=0))
    if profile == "minimum_jerk":  # the slowest joint alone sets the duration
        per_joint = np.maximum(
            15 * span / (8 * QD_MAX), np.sqrt(10 * span / (math.sqrt(3) * QDD_MAX))
        )
        np.testing.assert_allclose(jt.segment_durations_s, per_joint.max(axis=1), rtol=1e-12)
    else:
        per_joint = np.where(
            span >= QD_MAX**2 / QDD_MAX,
            span / QD_MAX + QD_MAX / QDD_MAX,
            2 * np.sqrt(span / QDD_MAX),
        )
        assert (jt.segment_durations_s >= per_joint.max(axis=1) * (1 - 1e-12)).all()


def test_joint_trajectory_derivatives_and_scalar_limits() -> None:
    jt = joint_trajectory(Q, speed=1.0, acceleration=2.0, dwell_s=0.1)
    h = 1e-5
    t = np.random.default_rng(3).uniform(0.0, jt.duration_s, 300)
    qp, qdp, _ = jt.sample_many(t + h)
    qm, qdm, _ = jt.sample_many(t - h)
    _, qd, qdd = jt.sample_many(t)
    np.testing.assert_allclose((qp - qm) / (2 * h), qd, atol=1e-6)
    np.testing.assert_allclose((qdp - qdm) / (2 * h), qdd, atol=1e-5)
    np.testing.assert_allclose(jt.final_q, Q[0])
    assert jt.n_joints == 3


L1, L2 = 0.45, 0.35


def _fk(q: np.ndarray) -> np.ndarray:
    return np.array(
        [
            L1 * math.cos(q[0]) + L2 * math.cos(q[0] + q[1]),
            L1 * math.sin(q[0]) + L2 * math.sin(q[0] + q[1]),
            0.1,
        ]
    )


def _jac(q: np.ndarray) -> np.ndarray:
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    return np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12], [0.0, 0.0]])


def _drift(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    w1, w12 = qd[0], qd[0] + qd[1]
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c12, s12 = math.cos(q[0] + q[1]), math.sin(q[0] + q[1])
    return np.array(
        [-L1 * c1 * w1**2 - L2 * c12 * w12**2, -L1 * s1 * w1**2 - L2 * s12 * w12**2, 0.0]
    )


def test_cartesian_reference_from_joint_matches_finite_differences() -> None:
    q_way = np.array([[0.2, 0.4], [1.1, -0.3], [0.6, 1.2]])
    jt = joint_trajectory(q_way, speed=1.5, acceleration=4.0, profile="minimum_jerk")
    ref: Reference = cartesian_reference_from_joint(jt, _fk, _jac, _drift)
    h = 1e-5
    t = np.random.default_rng(4).uniform(0.0, ref.duration_s, 200)
    xp, vp, _ = ref.sample_many(t + h)
    xm, vm, _ = ref.sample_many(t - h)
    _, v, a = ref.sample_many(t)
    np.testing.assert_allclose((xp - xm) / (2 * h), v, atol=1e-6)
    np.testing.assert_allclose((vp - vm) / (2 * h), a, atol=1e-5)
    np.testing.assert_allclose(ref.final_position, _fk(q_way[0]))
    np.testing.assert_allclose(ref.sample(ref.duration_s + 1.0).position, _fk(q_way[0]))
    np.testing.assert_allclose(ref.segment_end_times, jt.segment_end_times)
    # The drift term matters here: J qdd alone misses the measured acceleration.
    q, _, qdd = jt.sample_many(t)
    j_qdd = np.einsum("tij,tj->ti", np.array([_jac(qk) for qk in q]), qdd)
    assert np.abs(a - j_qdd).max() > 0.1


def test_cartesian_reference_from_joint_rejects_bad_callables() -> None:
    jt = joint_trajectory([[0.0, 0.0], [1.0, 1.0]], durations=[1.0, 1.0])
    with pytest.raises(ModelError, match="jac"):
        cartesian_reference_from_joint(jt, _fk, lambda q: np.zeros((3, 3)), _drift)
    with pytest.raises(ModelError, match="fk"):
        cartesian_reference_from_joint(jt, lambda q: np.full(3, np.nan), _jac, _drift)
    # Finite at the waypoints (q0 = 0 and 1), NaN in between.
    nan_inside = cartesian_reference_from_joint(
        jt, lambda q: np.array([np.nan if 0.4 < q[0] < 0.6 else 0.0, 0.0, 0.0]), _jac, _drift
    )
    with pytest.raises(ModelError, match="NaN or inf"):
        nan_inside.sample(0.5)


# --- nominal PD ------------------------------------------------------------------------------


def test_pd_returns_feedforward_on_the_reference() -> None:
    tr = _traj("minimum_jerk")
    ref = tr.sample(1.1)
    out = nominal_acceleration(ref.position.copy(), ref.velocity.copy(), ref, 60.0, 20.0)
    np.testing.assert_array_equal(out, ref.acceleration)


def test_pd_formula_per_axis_gains() -> None:
    rng = np.random.default_rng(5)
    ref = RefState(rng.normal(size=3), rng.normal(size=3), rng.normal(size=3))
    e, ed = rng.normal(size=3), rng.normal(size=3)
    kp, kd = np.array([60.0, 30.0, 10.0]), np.array([20.0, 5.0, 1.0])
    out = nominal_acceleration(ref.position - e, ref.velocity - ed, ref, kp, kd)
    np.testing.assert_allclose(out, ref.acceleration + kd * ed + kp * e, rtol=1e-14)
    default = nominal_acceleration(ref.position - e, ref.velocity - ed, ref)
    np.testing.assert_allclose(default, ref.acceleration + KD_TABLE_I * ed + KP_TABLE_I * e)


@pytest.mark.parametrize("profile", PROFILES)
def test_closed_loop_double_integrator_tracks(profile: Profile) -> None:
    tr = _traj(profile)
    dt = 0.002
    x = W[0] + np.array([0.03, -0.02, 0.01])  # start off the path
    xd = np.zeros(3)
    errors = []
    for k in range(int((tr.duration_s + 2.0) / dt)):
        ref = tr.sample(k * dt)
        errors.append(float(np.linalg.norm(ref.position - x)))
        xdd = nominal_acceleration(x, xd, ref, 60.0, 20.0)
        x = x + dt * xd + 0.5 * dt * dt * xdd  # exact double integrator under a 500 Hz hold
        xd = xd + dt * xdd
    err = np.array(errors)
    assert err[0] == pytest.approx(math.sqrt(0.03**2 + 0.02**2 + 0.01**2))
    # The offset decays like exp(-3.7 t) (poles -10 +- sqrt(40)); what stays is the
    # sample-and-hold lag, about 0.1 mm at these speeds.
    assert err[int(2.0 / dt) :].max() < 3e-4
    assert err[-1] < 1e-6
    np.testing.assert_allclose(x, tr.final_position, atol=1e-6)
    np.testing.assert_allclose(xd, 0.0, atol=1e-5)


# --- validation ------------------------------------------------------------------------------

BAD_CARTESIAN: list[tuple[dict[str, Any], str]] = [
    ({"waypoints": [[0.0, 0.0, 0.0]], "durations": [1.0]}, "k >= 2"),
    ({"waypoints": [[0.0, 0.0], [1.0, 0.0]], "durations": [1.0, 1.0]}, "shape"),
    ({"waypoints": [0.0, 1.0, 2.0], "durations": [1.0]}, "shape"),
    ({"waypoints": [[0, 0, 0], [1, 0, math.nan]], "durations": [1.0, 1.0]}, "NaN"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": [1.0, 0.0]}, "> 0"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": [1.0, -2.0]}, "> 0"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": [1.0, math.nan]}, "> 0"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": [1.0]}, "2 segments"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]]}, "neither"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": [1, 1], "speed": 1.0}, "both"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "speed": 0.0, "acceleration": 1.0}, "speed"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "speed": -1.0, "acceleration": 1.0}, "speed"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "speed": math.nan, "acceleration": 1.0}, "speed"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "speed": 1.0, "acceleration": 0.0}, "acceleration"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "speed": 1.0}, "acceleration limit"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": [1, 1], "acceleration": 1.0}, "drop"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": [1, 1], "profile": "cubic"}, "profile"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": [1, 1], "cycles": 0}, "cycles"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": [1, 1], "cycles": 1.5}, "cycles"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": [1, 1], "cycles": True}, "cycles"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": [1, 1], "dwell_s": -0.1}, "dwell_s"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": [1, 1], "dwell_s": "x"}, "dwell_s"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "durations": ["a", 1]}, "durations"),
    ({"waypoints": [[0, 0, 0], [1, 0]], "durations": [1, 1]}, "numeric"),
    ({"waypoints": [[0, 0, 0], [1, 0, 0]], "speed": [1.0, 2.0], "acceleration": 1.0}, "single"),
    ({"waypoints": [[0, 0, 0], [0, 0, 0]], "durations": [1.0]}, "coincide"),
    (
        {"waypoints": [[0, 0, 0], [1, 0, 0], [1, 0, 0]], "speed": 1.0, "acceleration": 1.0},
        "zero length",
    ),
]


@pytest.mark.parametrize(("kwargs", "message"), BAD_CARTESIAN)
def test_cartesian_trajectory_rejects(kwargs: dict[str, Any], message: str) -> None:
    kw = dict(kwargs)
    waypoints = kw.pop("waypoints")
    with pytest.raises(ModelError, match=message):
        cartesian_trajectory(waypoints, **kw)


def test_joint_trajectory_rejects_bad_limits() -> None:
    with pytest.raises(ModelError, match=r"shape \(3,\)"):
        joint_trajectory(Q, speed=[1.0, 1.0], acceleration=1.0)
    with pytest.raises(ModelError, match="entries \\[2\\]"):
        joint_trajectory(Q, speed=[1.0, 1.0, -1.0], acceleration=1.0)
    with pytest.raises(ModelError, match="k >= 2"):
        joint_trajectory(Q[:1], durations=[1.0])


def test_sampling_rejects_nan_time() -> None:
    tr = _traj("minimum_jerk")
    with pytest.raises(ModelError, match="NaN"):
        tr.sample(math.nan)
    with pytest.raises(ModelError, match="NaN"):
        tr.sample_many(np.array([0.0, math.nan]))
    with pytest.raises(ModelError, match="1-D"):
        tr.sample_many(np.zeros((2, 2)))
    with pytest.raises(ModelError, match="NaN"):
        tr.progress(math.nan)


def test_pd_rejects_bad_input() -> None:
    ref = _traj("minimum_jerk").sample(0.5)
    x = np.zeros(3)
    with pytest.raises(ModelError, match="kp"):
        nominal_acceleration(x, x, ref, 0.0, 20.0)
    with pytest.raises(ModelError, match="kd"):
        nominal_acceleration(x, x, ref, 60.0, -1.0)
    with pytest.raises(ModelError, match="kp"):
        nominal_acceleration(x, x, ref, np.array([60.0, 60.0]), 20.0)
    with pytest.raises(ModelError, match="kd"):
        nominal_acceleration(x, x, ref, 60.0, np.array([20.0, math.nan, 20.0]))
    with pytest.raises(ModelError, match="shape"):
        nominal_acceleration(np.zeros(2), x, ref)
    with pytest.raises(ModelError, match="not finite"):
        nominal_acceleration(np.array([0.0, math.nan, 0.0]), x, ref)


@pytest.mark.parametrize("profile", ["minimum_jerk", "trapezoidal"])
def test_a_repeated_time_gives_the_rows_of_a_fresh_trajectory(profile: Profile) -> None:
    """The schedule's memo of its last sample: repeats, interleaved times and -0.0 answer what a
    trajectory that never sampled before answers, bit for bit."""
    used, fresh = _traj(profile), _traj(profile)
    rng = np.random.default_rng(5)
    times = rng.uniform(-0.5, used.duration_s + 0.5, 200)
    order = np.repeat(times, 2)  # each time twice in a row, then a jump back
    order = np.concatenate([order, times[::-1], [0.0, -0.0, -0.0, 0.0]])
    for t in order:
        got = used.sample(float(t))
        want = _traj(profile).sample(float(t))
        for a, b in ((got.position, want.position), (got.velocity, want.velocity),
                     (got.acceleration, want.acceleration)):  # fmt: skip
            assert a.tobytes() == b.tobytes()
    assert fresh.sample(1.0).position.tobytes() == used.sample(1.0).position.tobytes()
    # the repeat was answered from the memo (the same rows), not computed again
    assert np.shares_memory(used.sample(1.0).position, used.sample(1.0).position)
    with pytest.raises(ModelError, match="NaN"):
        used.sample(math.nan)
