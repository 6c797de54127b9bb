"""Timing of a task: rest-to-rest time scalings and the schedule of a closed cycle.

The time side of ``isocert.sim.control`` (its module docstring states the cycle, dwell and
switching rules): ``s(t)`` of one segment for the ``trapezoidal`` and ``minimum_jerk``
profiles, from durations or from speed / acceleration limits, and ``_build_schedule`` that
turns waypoints (K, d) into the segment timing of every cycle. Units: s, and m or rad.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from isocert.errors import ModelError

FloatArray = NDArray[np.float64]
Profile = Literal["trapezoidal", "minimum_jerk"]

SAME_POINT_TOL = 1e-9
"""Waypoints closer than this [m or rad] count as the same point."""
TRAPEZOID_ACCEL_FRACTION = 1.0 / 3.0
"""With given durations, the trapezoid accelerates for this fraction of T, and brakes as long."""

_PROFILES = ("trapezoidal", "minimum_jerk")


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
    # the last (t, sign of t, rows): a run samples the same t twice per step (its method's
    # reference clock and the loop's nominal position) while the clock runs as planned
    _last: list[Any] = field(
        default_factory=lambda: [math.nan, 1.0, None], compare=False, repr=False
    )

    def rows(self, t: float) -> FloatArray:
        """Rows (position, velocity, acceleration), (3, d), read-only, at time t [s]."""
        last = self._last
        # the same number and the same sign of zero (0.0 == -0.0): the same rows, bit for bit
        if t == last[0] and math.copysign(1.0, t) == last[1]:
            rows: FloatArray = last[2]
            return rows
        out = self._rows(t)
        last[0], last[1], last[2] = t, math.copysign(1.0, t), out
        return out

    def _rows(self, t: float) -> FloatArray:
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


#: A waypoint counts as reached when the task point comes within this fraction of the
#: shortest distance between consecutive targets, capped at ``WAYPOINT_TOLERANCE_MAX_M`` [m]:
#: the filter may deflect the path around a person (path deviation is reported on its own),
#: but a robot that never moves, or stops short, never reaches the next target.
WAYPOINT_TOLERANCE_FRACTION = 0.25
WAYPOINT_TOLERANCE_MAX_M = 0.1


def waypoint_tolerance(targets: FloatArray) -> float:
    """``WAYPOINT_TOLERANCE_FRACTION`` of the shortest step between consecutive targets
    (K, 3) m, at most ``WAYPOINT_TOLERANCE_MAX_M``."""
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    steps = np.linalg.norm(np.diff(targets, axis=0), axis=1)
    steps = steps[steps > 0.0]
    shortest = float(steps.min()) if steps.size else 0.0
    return min(WAYPOINT_TOLERANCE_FRACTION * shortest, WAYPOINT_TOLERANCE_MAX_M)
