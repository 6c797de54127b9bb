"""Reference trajectories of the robot task and the nominal Cartesian PD (docs/method.md section 6).

A task is a list of waypoints joined by straight segments (Cartesian, m) or by
straight lines in joint space (rad). Each segment is rest-to-rest: the point
moves as ``p(t) = start + s(t) * (end - start)`` with a time scaling ``s`` that
goes from 0 to 1 with zero speed at both ends (and, for ``minimum_jerk``, zero
acceleration too).

Cycle rule (closed cycles): one cycle is ``w[0] -> w[1] -> ... -> w[-1] -> w[0]``.
If ``w[-1]`` already equals ``w[0]`` (within 1 nm or 1 nrad) no return segment is
added. Every cycle therefore starts and ends at ``w[0]`` and all cycles are
identical; the trajectory ends at rest at ``w[0]`` and holds it afterwards.
Dwell: before leaving each waypoint the reference rests there for ``dwell_s``,
once per visit, so a cycle is ``dwell at w[0], move, dwell at w[1], move, ...``
and ends the instant it arrives back at ``w[0]``.

At a switching instant ``sample`` returns the left limit: at the end of a move
the final value of that move, at the start of a move the rest state before it.
The trapezoidal profile has a piecewise-constant acceleration that jumps at
those instants; the minimum-jerk profile is continuous up to acceleration.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from isocert.errors import ModelError
from isocert.sim.timing import (
    Profile,
    _build_schedule,
    _frozen,
    _Schedule,
)

FloatArray = NDArray[np.float64]

KP_TABLE_I = 60.0
"""Position gain K_P of the nominal PD in the paper's Table I [1/s^2]."""
KD_TABLE_I = 20.0
"""Velocity gain K_D of the nominal PD in the paper's Table I [1/s]."""


@dataclass(frozen=True, slots=True)
class RefState:
    """Reference of the control point at one instant; each array is (3,) and read-only.

    Attributes:
        position: x_ref [m].
        velocity: xd_ref [m/s].
        acceleration: xdd_ref [m/s^2].
    """

    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray


class Reference(Protocol):
    """What the control loop needs from a Cartesian reference of one control point."""

    @property
    def duration_s(self) -> float:
        """Time at which the reference comes to rest for good [s]."""
        ...

    @property
    def cycle_duration_s(self) -> float:
        """Duration of one cycle [s]."""
        ...

    @property
    def final_position(self) -> FloatArray:
        """Where the reference rests after ``duration_s`` [m], (3,)."""
        ...

    @property
    def segment_end_times(self) -> FloatArray:
        """Arrival time of every segment of every cycle [s], (cycles * segments,)."""
        ...

    def sample(self, t: float) -> RefState:
        """Reference at time t [s]."""
        ...

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Reference at times t (T,) [s]: positions, velocities, accelerations, each (T, 3)."""
        ...


class _Timed:
    """The timing of a scheduled trajectory (Cartesian or joint), shared by both kinds."""

    _schedule: _Schedule

    @property
    def duration_s(self) -> float:
        """Total duration of all cycles [s]; the reference rests at its final point after."""
        return self._schedule.duration_s

    @property
    def cycle_duration_s(self) -> float:
        """Duration of one cycle, dwells included [s]."""
        return self._schedule.cycle_duration_s

    @property
    def segment_end_times(self) -> FloatArray:
        """Arrival time at the end of every segment of every cycle [s], (cycles * m,)."""
        return self._schedule.move_end_arr

    @property
    def segment_start_times(self) -> FloatArray:
        """Departure time (after the dwell) of every segment of every cycle [s], (cycles * m,)."""
        return self._schedule.move_start_arr

    @property
    def segment_durations_s(self) -> FloatArray:
        """Motion time of each segment of one cycle [s], (m,)."""
        return self._schedule.move_time

    def progress(self, t: float) -> float:
        """Fraction of the total path length (all cycles; Euclidean in q for a joint
        trajectory) covered by the reference at t [s]."""
        return self._schedule.progress(t)


# --- Cartesian trajectory --------------------------------------------------------------------


@dataclass(frozen=True)
class CartesianTrajectory(_Timed):
    """Straight-line Cartesian task of one control point; build it with ``cartesian_trajectory``.

    Attributes:
        waypoints_world: the waypoints as given [m], (k, 3).
        closed_by_return: True if each cycle ends with an added return segment to waypoints[0].
        profile: the time scaling of every segment.
        cycles: number of repetitions.
        dwell_s: rest at each waypoint before leaving it [s].
    """

    waypoints_world: FloatArray
    closed_by_return: bool
    profile: Profile
    cycles: int
    dwell_s: float
    _schedule: _Schedule = field(repr=False)

    @property
    def final_position(self) -> FloatArray:
        """Where the trajectory ends and rests [m], (3,): waypoints[0] (cycles are closed)."""
        return self._schedule.final

    @property
    def path_length_m(self) -> float:
        """Length of the whole path, all cycles [m]."""
        return self._schedule.cycle_length * self.cycles

    def sample(self, t: float) -> RefState:
        """Reference at time t [s]; before 0 it rests at the start, after the end at the end."""
        rows = self._schedule.rows(t)
        return RefState(rows[0], rows[1], rows[2])

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Reference at times t (T,) [s]: positions [m], velocities [m/s], accelerations [m/s^2],
        each (T, 3) and read-only."""
        return self._schedule.rows_many(t)


def cartesian_trajectory(
    waypoints: ArrayLike,
    *,
    durations: Sequence[float] | None = None,
    speed: float | None = None,
    acceleration: float | None = None,
    profile: Profile = "minimum_jerk",
    cycles: int = 1,
    dwell_s: float = 0.0,
) -> CartesianTrajectory:
    """Validated Cartesian task through ``waypoints`` (k, 3) [m] (closed cycles, module doc).

    Args:
        durations: motion time of each segment of a cycle [s] (k - 1 if the waypoints end at
            waypoints[0], else k: the last is the return segment). Excludes ``speed``.
        speed: Cartesian speed limit [m/s]; needs ``acceleration`` [m/s^2]. Each segment then
            takes the shortest time of its profile: the textbook trapezoid (a triangle when the
            segment is too short to reach ``speed``), or minimum jerk with
            T = max(15 L / (8 v), sqrt(10 L / (sqrt(3) a))). With durations, the trapezoid
            accelerates for T/3, cruises T/3 and brakes T/3.
        profile: "trapezoidal" or "minimum_jerk".
        cycles: repetitions (>= 1).
        dwell_s: rest at each waypoint before leaving it [s].

    Raises:
        ModelError: on any malformed or inconsistent input, saying which and how to fix it.
    """
    w, closed_by_return, sched = _build_schedule(
        "Cartesian", waypoints, 3, "m", durations, speed, acceleration, profile, cycles,
        dwell_s, per_coordinate_limits=False,
    )  # fmt: skip
    return CartesianTrajectory(w, closed_by_return, profile, int(cycles), float(dwell_s), sched)


# --- joint-space trajectory ------------------------------------------------------------------


@dataclass(frozen=True)
class JointTrajectory(_Timed):
    """Joint-space task, straight lines in q, all joints on one time scaling per segment.

    Build it with ``joint_trajectory``. Attributes as ``CartesianTrajectory``, with
    ``waypoints_q`` (k, n) [rad].
    """

    waypoints_q: FloatArray
    closed_by_return: bool
    profile: Profile
    cycles: int
    dwell_s: float
    _schedule: _Schedule = field(repr=False)

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return int(self.waypoints_q.shape[1])

    @property
    def final_q(self) -> FloatArray:
        """Configuration where the trajectory ends and rests [rad], (n,): waypoints_q[0]."""
        return self._schedule.final

    def sample(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """q [rad], qd [rad/s], qdd [rad/s^2] at time t [s], each (n,) and read-only."""
        rows = self._schedule.rows(t)
        return rows[0], rows[1], rows[2]

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """q, qd, qdd at times t (T,) [s], each (T, n)."""
        return self._schedule.rows_many(t)


def joint_trajectory(
    waypoints: ArrayLike,
    *,
    durations: Sequence[float] | None = None,
    speed: float | ArrayLike | None = None,
    acceleration: float | ArrayLike | None = None,
    profile: Profile = "minimum_jerk",
    cycles: int = 1,
    dwell_s: float = 0.0,
) -> JointTrajectory:
    """Validated joint-space task through ``waypoints`` (k, n) [rad] (closed cycles, module doc).

    ``speed`` [rad/s] and ``acceleration`` [rad/s^2] are per-joint limits, a scalar or (n,).
    All joints share one time scaling per segment, so they start and stop together; the
    duration is the shortest for which every joint is within its limits. For minimum jerk
    that is exactly the slowest joint's own duration; for the trapezoid it can be a little
    longer, because one trapezoid must honour the tightest speed ratio v_j/|dq_j| and the
    tightest acceleration ratio a_j/|dq_j|, which may belong to different joints.
    Other arguments as ``cartesian_trajectory``.
    """
    w, closed_by_return, sched = _build_schedule(
        "joint", waypoints, None, "rad", durations, speed, acceleration, profile, cycles,
        dwell_s, per_coordinate_limits=True,
    )  # fmt: skip
    return JointTrajectory(w, closed_by_return, profile, int(cycles), float(dwell_s), sched)


@dataclass(frozen=True)
class JointSpaceReference:
    """Cartesian reference of a control point driven by a joint trajectory.

    x = fk(q), xd = J qd, xdd = J qdd + Jdot qd. Build it with
    ``cartesian_reference_from_joint``.

    Attributes:
        joint_trajectory: the joint-space task.
        fk: q (n,) [rad] -> control-point position (3,) [m].
        jac: q -> translational Jacobian J (3, n) [m/rad].
        drift: (q, qd) -> Jdot qd (3,) [m/s^2].
        waypoints_world: fk of the joint waypoints [m], (k, 3).
        final_position: fk(final_q) [m], (3,).
    """

    joint_trajectory: JointTrajectory
    fk: Callable[[FloatArray], FloatArray] = field(repr=False)
    jac: Callable[[FloatArray], FloatArray] = field(repr=False)
    drift: Callable[[FloatArray, FloatArray], FloatArray] = field(repr=False)
    waypoints_world: FloatArray
    final_position: FloatArray

    @property
    def duration_s(self) -> float:
        """Total duration of all cycles [s]."""
        return self.joint_trajectory.duration_s

    @property
    def cycle_duration_s(self) -> float:
        """Duration of one cycle [s]."""
        return self.joint_trajectory.cycle_duration_s

    @property
    def segment_end_times(self) -> FloatArray:
        """Arrival time at the end of every joint segment of every cycle [s]."""
        return self.joint_trajectory.segment_end_times

    def sample(self, t: float) -> RefState:
        """Cartesian reference at time t [s]."""
        q, qd, qdd = self.joint_trajectory.sample(t)
        J = self.jac(q)
        rows = np.array((self.fk(q), J @ qd, J @ qdd + self.drift(q, qd)), dtype=np.float64)
        if not np.isfinite(rows).all():
            raise ModelError(
                f"fk/jac/drift returned NaN or inf at t = {t} s, q = {q.tolist()} rad; "
                "check the kinematics callables"
            )
        rows.setflags(write=False)
        return RefState(rows[0], rows[1], rows[2])

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Cartesian reference at times t (T,) [s], each (T, 3); loops over the callables."""
        tt = np.asarray(t, dtype=np.float64)
        if tt.ndim != 1:
            raise ModelError(f"sample_many expects a 1-D array of times, got shape {tt.shape}")
        out = np.empty((3, tt.size, 3))
        for k, tk in enumerate(tt):
            ref = self.sample(float(tk))
            out[0, k], out[1, k], out[2, k] = ref.position, ref.velocity, ref.acceleration
        out.setflags(write=False)
        return out[0], out[1], out[2]

    def progress(self, t: float) -> float:
        """Fraction of the joint-space path covered at t [s] (see ``JointTrajectory.progress``)."""
        return self.joint_trajectory.progress(t)


def cartesian_reference_from_joint(
    joint_traj: JointTrajectory,
    fk: Callable[[FloatArray], FloatArray],
    jac: Callable[[FloatArray], FloatArray],
    drift: Callable[[FloatArray, FloatArray], FloatArray],
) -> JointSpaceReference:
    """Cartesian reference of a control point whose joints follow ``joint_traj``.

    The callables are checked at every joint waypoint (shapes (3,), (3, n), (3,), finite).

    Raises:
        ModelError: if a callable returns the wrong shape or a non-finite value.
    """
    n = joint_traj.n_joints
    zero = np.zeros(n)
    world = []
    for r, q in enumerate(joint_traj.waypoints_q):
        checks = (("fk", fk(q), (3,)), ("jac", jac(q), (3, n)), ("drift", drift(q, zero), (3,)))
        for name, value, shape in checks:
            arr = np.asarray(value, dtype=np.float64)
            if arr.shape != shape or not np.isfinite(arr).all():
                raise ModelError(
                    f"{name} at joint waypoint {r} returned shape {arr.shape} (expected {shape}) "
                    f"with values {arr.tolist()}; it must be finite"
                )
        world.append(np.asarray(fk(q), dtype=np.float64))
    final = _frozen(np.asarray(fk(joint_traj.final_q), dtype=np.float64))
    return JointSpaceReference(joint_traj, fk, jac, drift, _frozen(np.array(world)), final)


# --- nominal controller ----------------------------------------------------------------------


def _gain(name: str, k: float | FloatArray) -> float | FloatArray:
    # Checks go through Python floats: numpy reductions on (3,) cost ~1 us each.
    if isinstance(k, float | int):
        if not (k > 0.0 and math.isfinite(k)):
            raise ModelError(f"{name} must be finite and > 0, got {k}; Table I uses kp 60, kd 20")
        return k
    arr = np.asarray(k, dtype=np.float64)
    if arr.shape != (3,) or not all(v > 0.0 and math.isfinite(v) for v in arr.tolist()):
        raise ModelError(
            f"{name} must be a positive scalar or a positive finite (3,) array, got "
            f"shape {arr.shape} values {arr.tolist()}; Table I uses kp 60, kd 20"
        )
    return arr


def nominal_acceleration(
    x: FloatArray,
    xd: FloatArray,
    ref: RefState,
    kp: float | FloatArray = KP_TABLE_I,
    kd: float | FloatArray = KD_TABLE_I,
) -> FloatArray:
    """Desired Cartesian acceleration of the control point [m/s^2], (3,).

    xdd_des = xdd_ref + kd (xd_ref - xd) + kp (x_ref - x)   (docs/method.md section 6, Table I)

    Args:
        x: control-point position [m], (3,).
        xd: control-point velocity [m/s], (3,).
        ref: reference at the same instant.
        kp: position gain [1/s^2], scalar or per axis (3,).
        kd: velocity gain [1/s], scalar or per axis (3,).

    Raises:
        ModelError: on wrong shapes, non-positive gains, or a non-finite result.
    """
    kp_ = _gain("kp", kp)
    kd_ = _gain("kd", kd)
    x = np.asarray(x, dtype=np.float64)
    xd = np.asarray(xd, dtype=np.float64)
    if x.shape != (3,) or xd.shape != (3,):
        raise ModelError(f"x and xd must have shape (3,), got {x.shape} and {xd.shape}")
    p, v, a = ref.position, ref.velocity, ref.acceleration
    if (
        isinstance(kp_, float | int)
        and isinstance(kd_, float | int)
        and p.shape == (3,)
        and (v.shape == (3,) and a.shape == (3,))
    ):
        # The same six roundings per axis as the array expression below, in Python floats
        # (a (3,) NumPy operation costs ~0.4 us; the result is the same to the bit).
        kpf, kdf = float(kp_), float(kd_)
        a0, a1, a2 = a.tolist()
        v0, v1, v2 = v.tolist()
        p0, p1, p2 = p.tolist()
        x0, x1, x2 = x.tolist()
        d0, d1, d2 = xd.tolist()
        out = np.array(
            (
                a0 + kdf * (v0 - d0) + kpf * (p0 - x0),
                a1 + kdf * (v1 - d1) + kpf * (p1 - x1),
                a2 + kdf * (v2 - d2) + kpf * (p2 - x2),
            )
        )
    else:
        out = a + kd_ * (v - xd) + kp_ * (p - x)
    if not all(map(math.isfinite, out.tolist())):
        raise ModelError(
            f"nominal acceleration is not finite: x = {x.tolist()}, xd = {xd.tolist()}, "
            f"reference {ref.position.tolist()}, {ref.velocity.tolist()}, "
            f"{ref.acceleration.tolist()}; check the state and the reference"
        )
    return out
