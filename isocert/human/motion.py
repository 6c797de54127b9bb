"""Common types of human motion: sources, sampled true motion, estimates, placement.

Every source (synthetic or recorded) implements :class:`MotionSource`; :func:`samples`
turns one into :class:`HumanSamples` on the control grid ``t[k] = k * dt``. Units are SI
throughout: m, s, m/s, m/s^2; positions are in the world (cell) frame.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from isocert.errors import ModelError

if TYPE_CHECKING:
    from isocert.human.plausibility import Plausibility

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def frozen(array: ArrayLike, dtype: type = np.float64) -> NDArray:
    """A read-only copy of ``array`` as ``dtype`` (results are never mutated in place)."""
    out: NDArray = np.array(array, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


def vector3(value: ArrayLike, what: str) -> FloatArray:
    """``value`` as a finite (3,) float vector, or ModelError naming ``what``."""
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ModelError(f"{what} must be 3 finite numbers (x, y, z), got {np.asarray(value)!r}")
    return arr


class MotionArrays(NamedTuple):
    """What a source returns for T sample times and P points (unpacks as a 4-tuple)."""

    position: FloatArray  # (T, P, 3) m
    velocity: FloatArray  # (T, P, 3) m/s
    acceleration: FloatArray  # (T, P, 3) m/s^2
    valid: BoolArray  # (T, P): False where the position is a placeholder (long gap)


@dataclass(frozen=True)
class GapReport:
    """Tracking gaps of one point over a take and where they fall in the run.

    Attributes:
        name: the point (body region id).
        segment: the recorded segment it comes from ("" for synthetic motion).
        gaps: number of gaps (runs of consecutive missing frames) in the recording.
        missing_frames: frames missing in total.
        interpolated_frames: missing frames in gaps no longer than ``max_gap_s``: filled
            by interpolation and trusted (valid).
        longest_gap_s: longest gap, s (missing frames / frame rate).
        flagged_s: ``(start, end)`` run times, s, of every interval of control steps whose
            position is a placeholder inside a long gap (``valid`` is False there).
        max_raw_speed_mps: largest frame-to-frame speed in the raw recording, m/s (after
            placement scaling); far above the smoothed peak it points at marker jumps.
    """

    name: str
    segment: str = ""
    gaps: int = 0
    missing_frames: int = 0
    interpolated_frames: int = 0
    longest_gap_s: float = 0.0
    flagged_s: tuple[tuple[float, float], ...] = ()
    max_raw_speed_mps: float = 0.0


class MotionSource(Protocol):
    """Anything that gives positions, velocities and accelerations of named points."""

    @property
    def names(self) -> tuple[str, ...]:
        """The P point names (body region ids), in output order."""
        ...

    @property
    def description(self) -> str:
        """Human-readable origin: file, segment mapping, parameters, seed."""
        ...

    def sample(self, t: FloatArray) -> MotionArrays:
        """Motion at run times ``t`` (T,), s (any order, any spacing)."""
        ...

    def gap_reports(self, t: FloatArray, valid: BoolArray) -> tuple[GapReport, ...]:
        """One report per point, given the ``valid`` mask that ``sample(t)`` returned."""
        ...


def flagged_intervals(t: FloatArray, valid: BoolArray) -> tuple[tuple[float, float], ...]:
    """``(start, end)`` times of the runs of False in ``valid`` (T,) over increasing ``t``."""
    bad = ~np.asarray(valid, dtype=bool)
    if not bad.any():
        return ()
    edges = np.diff(bad.astype(np.int8), prepend=0, append=0)
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return tuple((float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True))


def untracked_reports(
    names: Sequence[str], t: FloatArray, valid: BoolArray
) -> tuple[GapReport, ...]:
    """Reports for motion that has no recording behind it (only flagged runs, if any)."""
    return tuple(
        GapReport(name=n, flagged_s=flagged_intervals(t, valid[:, i])) for i, n in enumerate(names)
    )


@dataclass(frozen=True)
class Placement:
    """Where and how a recording is played in the cell.

    World position ``p_w(t) = offset + scale * R @ p_take(tau)``. Time placement has two
    keys, neither of which can be read two ways:

    - ``start_at_s``: the take time (s after the take's first frame) shown at run time
      ``delay_s``; the beginning of the take up to it is skipped.
    - ``delay_s``: the run time (s) at which the take starts to play. Before it the person
      stands still at the ``start_at_s`` frame (velocity and acceleration 0).

    So ``tau(t) = tau_0 + start_at_s + time_scale * max(t - delay_s, 0)``, ``tau_0`` the
    time of the take's first frame. Velocities scale by ``scale * time_scale``,
    accelerations by ``scale * time_scale**2``.

    Attributes:
        offset: translation, m (applied after rotation and scaling).
        rotation_rpy_deg: roll, pitch, yaw in degrees about the fixed x, y, z axes
            (URDF convention: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``). ``(90, 0, 0)`` maps a
            Y-up recording (BVH) to Z-up: ``(x, y, z) -> (x, -z, y)``.
        start_at_s: take time shown at run time ``delay_s`` (0 at run time 0 by default),
            s, >= 0.
        delay_s: run time at which the take starts playing, s, >= 0.
        scale: spatial scale factor (> 0), e.g. to fit a smaller or larger person.
        time_scale: playback speed (> 0); 2.0 plays twice as fast.
    """

    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation_rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_at_s: float = 0.0
    delay_s: float = 0.0
    scale: float = 1.0
    time_scale: float = 1.0
    _rotation: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        offset = vector3(self.offset, "Placement.offset (m)")
        rpy = vector3(self.rotation_rpy_deg, "Placement.rotation_rpy_deg (deg)")
        for label, value in (("scale", self.scale), ("time_scale", self.time_scale)):
            if not (np.isfinite(value) and value > 0.0):
                raise ModelError(f"Placement.{label} must be a positive number, got {value!r}")
        for label, value in (("start_at_s", self.start_at_s), ("delay_s", self.delay_s)):
            if not (np.isfinite(value) and value >= 0.0):
                raise ModelError(
                    f"Placement.{label} must be a non-negative number of seconds, got {value!r}"
                )
        object.__setattr__(self, "offset", (float(offset[0]), float(offset[1]), float(offset[2])))
        object.__setattr__(self, "rotation_rpy_deg", (float(rpy[0]), float(rpy[1]), float(rpy[2])))
        from scipy.spatial.transform import Rotation  # scipy.spatial: ~0.25 s to import

        rotation = Rotation.from_euler("xyz", rpy, degrees=True).as_matrix()
        object.__setattr__(self, "_rotation", frozen(rotation))

    @property
    def rotation(self) -> FloatArray:
        """The (3, 3) rotation matrix R (take frame -> world frame)."""
        return self._rotation

    def take_time(self, t: FloatArray, take_start_s: float) -> FloatArray:
        """Take time tau (s) shown at run times ``t`` (s); the take's first frame is at
        ``take_start_s``."""
        run = np.maximum(np.asarray(t, dtype=np.float64) - self.delay_s, 0.0)
        return take_start_s + self.start_at_s + self.time_scale * run

    def playing(self, t: FloatArray) -> BoolArray:
        """True at run times ``t`` (s) at or after ``delay_s`` (the take moves)."""
        return np.asarray(t, dtype=np.float64) >= self.delay_s

    def position(self, p: FloatArray) -> FloatArray:
        """World positions (..., 3), m, of take positions ``p`` (..., 3), m."""
        return np.asarray(self.offset) + self.scale * (p @ self._rotation.T)

    def velocity(self, v: FloatArray) -> FloatArray:
        """World velocities (..., 3), m/s, of take velocities ``v`` (..., 3), m/s (take time)."""
        return (self.scale * self.time_scale) * (v @ self._rotation.T)

    def acceleration(self, a: FloatArray) -> FloatArray:
        """World accelerations (..., 3), m/s^2, of take accelerations ``a`` (take time)."""
        return (self.scale * self.time_scale**2) * (a @ self._rotation.T)

    def describe(self) -> str:
        return (
            f"offset {self.offset} m, rpy {self.rotation_rpy_deg} deg, take time "
            f"{self.start_at_s:g} s shown at run time {self.delay_s:g} s, scale {self.scale}, "
            f"playback x{self.time_scale}"
        )


@dataclass(frozen=True)
class HumanSamples:
    """The TRUE human motion, sampled at the control rate.

    Attributes:
        t: (T,) s, ``t[k] = k * dt``.
        names: (P,) region ids.
        position: (T, P, 3) m, world frame.
        velocity: (T, P, 3) m/s.
        acceleration: (T, P, 3) m/s^2.
        valid: (T, P) bool; False inside long tracking gaps (position held or interpolated
            there, finite but not trusted).
        gaps: one :class:`GapReport` per point.
        source: human-readable description (file, segment mapping, seed).
        plausibility: one :class:`~isocert.human.plausibility.Plausibility` per recorded
            take (its unit, marker spread, per-segment peak speeds and any ``warnings``:
            speeds above 5 m/s sustained); empty for synthetic motion.
    """

    t: FloatArray
    names: tuple[str, ...]
    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    valid: BoolArray
    gaps: tuple[GapReport, ...]
    source: str
    plausibility: tuple[Plausibility, ...] = ()

    def __post_init__(self) -> None:
        P = len(self.names)
        if len(set(self.names)) != P:
            raise ModelError(f"point names must be unique, got {self.names}")
        if len(self.gaps) != P:
            raise ModelError(
                f"HumanSamples needs one GapReport per point ({P}), got {len(self.gaps)}"
            )
        _freeze_motion(self)

    @property
    def dt(self) -> float:
        """Control period, s."""
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0


@dataclass(frozen=True)
class HumanEstimate:
    """What the controller sees: camera-tracked, Kalman-filtered, at the control rate.

    Attributes:
        t: (T,) s, the control grid of the samples it was built from.
        names: (P,) region ids.
        position: (T, P, 3) m.
        velocity: (T, P, 3) m/s.
        acceleration: (T, P, 3) m/s^2.
        valid: (T, P) bool; False once the point has gone unseen (no valid camera frame)
            for longer than the filter's coasting limit: the estimate is then held.
        description: camera rate, noise, latency, filter tuning and seed.
        position_bound: (T, P) m, a bound on |true - estimated position| (see
            ``isocert.human.estimate``); zeros where none was computed.
    """

    t: FloatArray
    names: tuple[str, ...]
    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    valid: BoolArray
    description: str
    position_bound: FloatArray | None = None

    def __post_init__(self) -> None:
        _freeze_motion(self)
        T, P = len(self.t), len(self.names)
        bound = (
            np.zeros((T, P))
            if self.position_bound is None
            else np.asarray(self.position_bound, dtype=np.float64)
        )
        if bound.shape != (T, P) or not np.all(np.isfinite(bound)) or np.any(bound < 0.0):
            raise ModelError(
                f"HumanEstimate.position_bound must be ({T}, {P}) finite values >= 0 m, "
                f"got shape {bound.shape}"
            )
        object.__setattr__(self, "position_bound", frozen(bound))


def _freeze_motion(obj: HumanSamples | HumanEstimate) -> None:
    """Check the shapes ((T, P, 3) motion, (T, P) valid) and finiteness of a frozen motion
    record and make its arrays read-only."""
    kind = type(obj).__name__
    T, P = len(obj.t), len(obj.names)
    for label in ("position", "velocity", "acceleration"):
        arr = np.asarray(getattr(obj, label), dtype=np.float64)
        if arr.shape != (T, P, 3):
            raise ModelError(f"{kind}.{label} must have shape {(T, P, 3)}, got {arr.shape}")
        _require_finite(arr, label, obj.t, obj.names)
        object.__setattr__(obj, label, frozen(arr))
    valid = np.asarray(obj.valid, dtype=bool)
    if valid.shape != (T, P):
        raise ModelError(f"{kind}.valid must have shape {(T, P)}, got {valid.shape}")
    object.__setattr__(obj, "valid", frozen(valid, bool))
    object.__setattr__(obj, "t", frozen(obj.t))


def _require_finite(arr: FloatArray, label: str, t: FloatArray, names: Sequence[str]) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        k, p, _ = np.argwhere(bad)[0]
        raise ModelError(
            f"{label} of point {names[p]!r} is not finite at t = {float(t[k]):.4f} s "
            f"(step {k}); the motion source produced NaN or inf there"
        )


def control_times(duration_s: float, dt: float) -> FloatArray:
    """The control grid ``t[k] = k * dt`` for ``T = round(duration_s / dt)`` steps, s."""
    if not (np.isfinite(dt) and dt > 0.0):
        raise ModelError(f"the control period dt must be a positive number of seconds, got {dt!r}")
    if not (np.isfinite(duration_s) and duration_s >= dt):
        raise ModelError(
            f"the run duration must be at least one step (dt = {dt} s), got {duration_s!r} s"
        )
    n_steps = round(duration_s / dt)
    return np.arange(n_steps, dtype=np.float64) * dt


def samples(source: MotionSource, duration_s: float, dt: float = 0.002) -> HumanSamples:
    """Sample ``source`` on the control grid: T = round(duration_s / dt) steps from t = 0."""
    t = control_times(duration_s, dt)
    arrays = source.sample(t)
    return HumanSamples(
        t=t,
        names=tuple(source.names),
        position=arrays.position,
        velocity=arrays.velocity,
        acceleration=arrays.acceleration,
        valid=arrays.valid,
        gaps=source.gap_reports(t, arrays.valid),
        source=source.description,
        plausibility=plausibility_records(source),
    )


def plausibility_records(source: MotionSource) -> tuple[Plausibility, ...]:
    """The load-time plausibility records of the recorded takes inside ``source``."""
    if isinstance(source, CombinedSource):
        return tuple(r for s in source.sources for r in plausibility_records(s))
    record = getattr(source, "plausibility", None)
    return () if record is None else (record,)


@dataclass(frozen=True)
class CombinedSource:
    """Several sources side by side (e.g. a recorded arm and a static head); names must differ."""

    sources: tuple[MotionSource, ...]

    def __post_init__(self) -> None:
        if not self.sources:
            raise ModelError("combine() needs at least one motion source")
        names = [n for s in self.sources for n in s.names]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ModelError(f"combined motion sources repeat point names {repeated}; rename them")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for s in self.sources for n in s.names)

    @property
    def description(self) -> str:
        return "; ".join(s.description for s in self.sources)

    def sample(self, t: FloatArray) -> MotionArrays:
        parts = [s.sample(t) for s in self.sources]
        return MotionArrays(
            *(np.concatenate([getattr(p, f) for p in parts], axis=1) for f in MotionArrays._fields)
        )

    def gap_reports(self, t: FloatArray, valid: BoolArray) -> tuple[GapReport, ...]:
        reports: list[GapReport] = []
        start = 0
        for s in self.sources:
            n = len(s.names)
            reports.extend(s.gap_reports(t, valid[:, start : start + n]))
            start += n
        return tuple(reports)


def combine(sources: Iterable[MotionSource]) -> CombinedSource:
    """One source whose points are those of ``sources``, in order."""
    return CombinedSource(tuple(sources))
