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
from bisect import bisect_left
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from isocert.errors import ModelError

FloatArray = NDArray[np.float64]
Profile = Literal["trapezoidal", "minimum_jerk"]

KP_TABLE_I = 60.0
"""Position gain K_P of the nominal PD in the paper's Table I [1/s^2]."""
KD_TABLE_I = 20.0
"""Velocity gain K_D of the nominal PD in the paper's Table I [1/s]."""

SAME_POINT_TOL = 1e-9
"""Waypoints closer than this [m or rad] count as the same point."""
TRAPEZOID_ACCEL_FRACTION = 1.0 / 3.0
"""With given durations, the trapezoid accelerates for this fraction of T, and brakes as long."""

_PROFILES = ("trapezoidal", "minimum_jerk")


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


def _frozen(a: ArrayLike) -> FloatArray:
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


# --- scalar rest-to-rest time scalings -------------------------------------------------------


def _min_jerk_duration(v_s: float, a_s: float) -> float:
    """Shortest minimum-jerk T with peak s-speed <= v_s [1/s] and peak s-acceleration <= a_s."""
    return max(15.0 / (8.0 * v_s), math.sqrt(10.0 / (math.sqrt(3.0) * a_s)))


def _trapezoid_timing(v_s: float, a_s: float) -> tuple[float, float]:
    """Shortest trapezoid (T, t_accel) [s] covering s in [0, 1] with s-speed v_s, s-accel a_s."""
    if v_s * v_s / a_s <= 1.0:
        t_acc = v_s / a_s
        return 1.0 / v_s + t_acc, t_acc
    t_acc = math.sqrt(1.0 / a_s)  # triangle: the speed limit is never reached
    return 2.0 * t_acc, t_acc


def _scaling_scalar(
    minimum_jerk: bool, T: float, t_acc: float, tl: float
) -> tuple[float, float, float]:
    """s, ds/dt [1/s], d2s/dt2 [1/s^2] at local time 0 < tl <= T [s]."""
    if minimum_jerk:
        tau = tl / T
        if tau > 1.0:
            tau = 1.0
        u = 1.0 - tau
        s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        return s, 30.0 * tau * tau * u * u / T, 60.0 * tau * u * (1.0 - 2.0 * tau) / (T * T)
    acc = 1.0 / (t_acc * (T - t_acc))
    if tl < t_acc:
        return 0.5 * acc * tl * tl, acc * tl, acc
    if tl <= T - t_acc:
        vel = acc * t_acc
        return 0.5 * acc * t_acc * t_acc + vel * (tl - t_acc), vel, 0.0
    r = max(T - tl, 0.0)
    return 1.0 - 0.5 * acc * r * r, acc * r, -acc


def _scaling_vector(
    minimum_jerk: bool, T: FloatArray, t_acc: FloatArray, tl: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Vectorised ``_scaling_scalar``; tl is clipped to [0, T] (all arrays (N,))."""
    tl = np.clip(tl, 0.0, T)
    if minimum_jerk:
        tau = tl / T
        u = 1.0 - tau
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        return s, 30.0 * tau * tau * u * u / T, 60.0 * tau * u * (1.0 - 2.0 * tau) / (T * T)
    acc = 1.0 / (t_acc * (T - t_acc))
    vel = acc * t_acc
    r = T - tl
    rising, falling = tl < t_acc, tl > T - t_acc
    s = np.where(
        rising,
        0.5 * acc * tl * tl,
        np.where(falling, 1.0 - 0.5 * acc * r * r, 0.5 * acc * t_acc * t_acc + vel * (tl - t_acc)),
    )
    sd = np.where(rising, acc * tl, np.where(falling, acc * r, vel))
    sdd = np.where(rising, acc, np.where(falling, -acc, 0.0))
    return s, sd, sdd


# --- the shared piecewise schedule -----------------------------------------------------------


@dataclass(frozen=True)
class _Schedule:
    """Rest-to-rest straight segments in R^d, unrolled over cycles; built by ``_build_schedule``.

    ``m`` segments per cycle, ``M = cycles * m`` in all. Per-cycle tables are indexed by j,
    unrolled timing tables by i, with j = i % m.
    """

    minimum_jerk: bool
    m: int
    starts: tuple[tuple[float, ...], ...]  # (m, d) segment start points
    deltas: tuple[tuple[float, ...], ...]  # (m, d) end - start
    starts_arr: FloatArray  # (m, d)
    deltas_arr: FloatArray  # (m, d)
    move_time: FloatArray  # (m,) motion time per segment [s]
    t_acc: FloatArray  # (m,) trapezoid acceleration time [s] (unused for minimum jerk)
    move_time_t: tuple[float, ...]
    t_acc_t: tuple[float, ...]
    move_start: tuple[float, ...]  # (M,) [s]
    move_end: tuple[float, ...]  # (M,) [s]
    move_start_arr: FloatArray
    move_end_arr: FloatArray
    lengths: FloatArray  # (m,) segment lengths [m or rad]
    length_before: FloatArray  # (m,) path length of a cycle before segment j
    cycle_length: float
    cycle_duration_s: float
    duration_s: float
    rest_start: tuple[FloatArray, ...]  # (m,) of (3, d): at rest at the start of segment j
    rest_final: FloatArray  # (3, d)
    final: FloatArray  # (d,) where the schedule ends and rests

    def rows(self, t: float) -> FloatArray:
        """Rows (position, velocity, acceleration), (3, d), read-only, at time t [s]."""
        if t != t:
            raise ModelError("reference sampled at t = NaN; pass a finite time in seconds")
        i = bisect_left(self.move_end, t)
        if i >= len(self.move_end):
            return self.rest_final
        j = i % self.m
        tl = t - self.move_start[i]
        if tl <= 0.0:
            return self.rest_start[j]
        s, sd, sdd = _scaling_scalar(self.minimum_jerk, self.move_time_t[j], self.t_acc_t[j], tl)
        st, de = self.starts[j], self.deltas[j]
        if len(de) == 3:  # the Cartesian hot path: unrolled, about half the cost of the loop
            a0, a1, a2 = st
            b0, b1, b2 = de
            out = np.array(
                (
                    (a0 + s * b0, a1 + s * b1, a2 + s * b2),
                    (sd * b0, sd * b1, sd * b2),
                    (sdd * b0, sdd * b1, sdd * b2),
                )
            )
            out.setflags(write=False)
            return out
        out = np.array(
            (
                [a + s * b for a, b in zip(st, de, strict=True)],
                [sd * b for b in de],
                [sdd * b for b in de],
            )
        )
        out.setflags(write=False)
        return out

    def rows_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Vectorised ``rows``: t (N,) [s] -> positions, velocities, accelerations, each (N, d)."""
        tt = np.asarray(t, dtype=np.float64)
        if tt.ndim != 1:
            raise ModelError(f"sample_many expects a 1-D array of times, got shape {tt.shape}")
        if np.isnan(tt).any():
            raise ModelError(
                f"sample_many got {int(np.isnan(tt).sum())} NaN time(s); pass finite times [s]"
            )
        i = np.searchsorted(self.move_end_arr, tt, side="left")
        after = i >= len(self.move_end)
        i = np.minimum(i, len(self.move_end) - 1)
        j = i % self.m
        tl = tt - self.move_start_arr[i]
        moving = (tl > 0.0) & ~after
        s, sd, sdd = _scaling_vector(self.minimum_jerk, self.move_time[j], self.t_acc[j], tl)
        s = np.where(after, 1.0, np.where(moving, s, 0.0))
        sd = np.where(moving, sd, 0.0)
        sdd = np.where(moving, sdd, 0.0)
        de = self.deltas_arr[j]
        return (
            _frozen(self.starts_arr[j] + s[:, None] * de),
            _frozen(sd[:, None] * de),
            _frozen(sdd[:, None] * de),
        )

    def progress(self, t: float) -> float:
        """Fraction of the whole path (all cycles) the reference has covered at t [s], in [0, 1]."""
        if t != t:
            raise ModelError("progress asked at t = NaN; pass a finite time in seconds")
        i = bisect_left(self.move_end, t)
        if i >= len(self.move_end):
            return 1.0
        j = i % self.m
        tl = t - self.move_start[i]
        s = 0.0
        if tl > 0.0:
            s = _scaling_scalar(self.minimum_jerk, self.move_time_t[j], self.t_acc_t[j], tl)[0]
        covered = (i // self.m) * self.cycle_length + self.length_before[j] + s * self.lengths[j]
        total = self.cycle_length * (len(self.move_end) // self.m)
        return float(min(max(covered / total, 0.0), 1.0))


def _positive_finite(name: str, value: float | ArrayLike) -> float:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{name} must be a number, got {value!r}") from exc
    if arr.ndim != 0:
        raise ModelError(f"{name} must be a single number, got shape {arr.shape}")
    v = float(arr)
    if not (math.isfinite(v) and v > 0.0):
        raise ModelError(f"{name} must be finite and > 0, got {v}; give a positive value")
    return v


def _limits(name: str, value: float | ArrayLike, d: int, unit: str) -> FloatArray:
    """A positive finite limit, scalar or one per coordinate, as (d,)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{name} must be a number or {d} numbers [{unit}], got {value!r}") from exc
    if arr.ndim == 0:
        arr = np.full(d, float(arr))
    if arr.shape != (d,):
        raise ModelError(f"{name} must be a scalar or have shape ({d},) [{unit}], got {arr.shape}")
    bad = ~(np.isfinite(arr) & (arr > 0.0))
    if bad.any():
        raise ModelError(
            f"{name} must be finite and > 0 [{unit}]; entries {np.flatnonzero(bad).tolist()} "
            f"are {arr[bad].tolist()}"
        )
    return arr


def _build_schedule(
    kind: str,
    waypoints: ArrayLike,
    d: int | None,
    unit: str,
    durations: Sequence[float] | ArrayLike | None,
    speed: float | ArrayLike | None,
    acceleration: float | ArrayLike | None,
    profile: str,
    cycles: int,
    dwell_s: float,
    per_coordinate_limits: bool,
) -> tuple[FloatArray, bool, _Schedule]:
    """Validate the task and build its schedule; returns (waypoints, closed_by_return, schedule).

    With limits, each segment gets the shortest duration of the chosen profile such that
    every coordinate (per_coordinate_limits, joint space) or the Euclidean norm (Cartesian)
    stays within the speed and acceleration limits.
    """
    try:
        w = np.array(waypoints, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"{kind} waypoints must be a numeric (k, d) array: {exc}") from exc
    shape = "(k, 3)" if d == 3 else "(k, n)"
    if w.ndim != 2 or w.shape[0] < 2 or w.shape[1] < 1 or (d is not None and w.shape[1] != d):
        raise ModelError(
            f"{kind} waypoints must have shape {shape} with k >= 2 [{unit}], got {w.shape}; "
            "give at least a start and an end point"
        )
    if not np.isfinite(w).all():
        rows = sorted({int(r) for r in np.argwhere(~np.isfinite(w))[:, 0]})
        raise ModelError(f"{kind} waypoints contain NaN or inf in rows {rows}")
    if profile not in _PROFILES:
        raise ModelError(f"profile must be one of {_PROFILES}, got {profile!r}")
    if isinstance(cycles, bool) or not isinstance(cycles, int | np.integer) or cycles < 1:
        raise ModelError(f"cycles must be an integer >= 1, got {cycles!r}")
    try:
        dwell = float(dwell_s)
    except (TypeError, ValueError) as exc:
        raise ModelError(f"dwell_s must be a number of seconds, got {dwell_s!r}") from exc
    if not (math.isfinite(dwell) and dwell >= 0.0):
        raise ModelError(f"dwell_s must be finite and >= 0 [s], got {dwell_s!r}")

    closed = bool(np.linalg.norm(w[-1] - w[0]) <= SAME_POINT_TOL)
    path = w if closed else np.vstack([w, w[:1]])
    deltas = np.diff(path, axis=0)  # (m, d)
    if closed:
        deltas[-1] = w[0] - w[-2]  # snap the nm-sized mismatch so cycles chain exactly
    m = deltas.shape[0]
    lengths = np.linalg.norm(deltas, axis=1)
    if lengths.sum() <= SAME_POINT_TOL:
        raise ModelError(
            f"all {kind} waypoints coincide at {w[0].tolist()}: the task does not move"
        )
    why_m = (
        "waypoints[-1] equals waypoints[0]"
        if closed
        else "waypoints[-1] differs from waypoints[0], so each cycle closes with a return "
        "segment to waypoints[0] (the last duration is for it)"
    )

    minimum_jerk = profile == "minimum_jerk"
    if (durations is None) == (speed is None):
        raise ModelError(
            f"give exactly one of durations or speed for the {kind} trajectory "
            f"(got {'both' if durations is not None else 'neither'})"
        )
    if durations is not None:
        if acceleration is not None:
            raise ModelError(
                "acceleration is a limit for speed-based timing; drop it with durations"
            )
        try:
            T = np.array(durations, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ModelError(f"durations must be numbers [s], got {durations!r}") from exc
        if T.shape != (m,):
            raise ModelError(
                f"durations has {T.size} entries but the cycle has {m} segments ({why_m}); "
                f"give {m} durations [s]"
            )
        bad = ~(np.isfinite(T) & (T > 0.0))
        if bad.any():
            raise ModelError(
                f"durations must be finite and > 0 [s]; segments {np.flatnonzero(bad).tolist()} "
                f"have {T[bad].tolist()}"
            )
        t_acc = TRAPEZOID_ACCEL_FRACTION * T
    else:
        if speed is None or acceleration is None:
            raise ModelError(f"speed needs an acceleration limit too [{unit}/s^2]")
        short = np.flatnonzero(lengths <= SAME_POINT_TOL)
        if short.size:
            raise ModelError(
                f"{kind} segments {short.tolist()} have zero length (repeated waypoints); "
                "remove the duplicates or use dwell_s for a pause"
            )
        if per_coordinate_limits:
            v_lim = _limits("speed", speed, w.shape[1], f"{unit}/s")
            a_lim = _limits("acceleration", acceleration, w.shape[1], f"{unit}/s^2")
            span = np.abs(deltas)
            with np.errstate(divide="ignore"):
                # s-space limits: the tightest coordinate of each segment decides.
                v_s = np.min(np.where(span > 0.0, v_lim / span, np.inf), axis=1)
                a_s = np.min(np.where(span > 0.0, a_lim / span, np.inf), axis=1)
        else:
            v_s = _positive_finite("speed", speed) / lengths
            a_s = _positive_finite("acceleration", acceleration) / lengths
        if minimum_jerk:
            T = np.array([_min_jerk_duration(v, a) for v, a in zip(v_s, a_s, strict=True)])
            t_acc = np.zeros(m)
        else:
            timing = np.array([_trapezoid_timing(v, a) for v, a in zip(v_s, a_s, strict=True)])
            T, t_acc = timing[:, 0], timing[:, 1]

    steps = np.tile(np.column_stack([np.full(m, dwell), T]).reshape(-1), cycles)
    edges = np.cumsum(steps)  # move_start, move_end alternating
    move_start, move_end = edges[0::2], edges[1::2]
    starts = path[:-1].copy()
    zero = np.zeros_like(starts[0])
    rest_start = tuple(_frozen(np.stack([p, zero, zero])) for p in starts)
    length_before = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    sched = _Schedule(
        minimum_jerk=minimum_jerk,
        m=m,
        starts=tuple(tuple(float(x) for x in p) for p in starts),
        deltas=tuple(tuple(float(x) for x in p) for p in deltas),
        starts_arr=_frozen(starts),
        deltas_arr=_frozen(deltas),
        move_time=_frozen(T),
        t_acc=_frozen(t_acc),
        move_time_t=tuple(float(x) for x in T),
        t_acc_t=tuple(float(x) for x in t_acc),
        move_start=tuple(float(x) for x in move_start),
        move_end=tuple(float(x) for x in move_end),
        move_start_arr=_frozen(move_start),
        move_end_arr=_frozen(move_end),
        lengths=_frozen(lengths),
        length_before=_frozen(length_before),
        cycle_length=float(lengths.sum()),
        cycle_duration_s=float(edges[2 * m - 1]),
        duration_s=float(edges[-1]),
        rest_start=rest_start,
        rest_final=rest_start[0],
        final=rest_start[0][0],
    )
    return _frozen(w), not closed, sched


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
    out: FloatArray = ref.acceleration + kd_ * (ref.velocity - xd) + kp_ * (ref.position - x)
    if not all(map(math.isfinite, out.tolist())):
        raise ModelError(
            f"nominal acceleration is not finite: x = {x.tolist()}, xd = {xd.tolist()}, "
            f"reference {ref.position.tolist()}, {ref.velocity.tolist()}, "
            f"{ref.acceleration.tolist()}; check the state and the reference"
        )
    return out
