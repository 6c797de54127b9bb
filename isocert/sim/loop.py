"""The control loop: reference -> nominal PD -> safety filter -> plant, logged every step.

The plant is pluggable: :class:`KinematicPlant` integrates qdot += qddot dt, q += qdot dt
(the paper's ideal kinematic simulation, usable without PyBullet); ``isocert.sim.world`` wraps
PyBullet plants with the same interface. The controller sees the *estimated* human
(camera + Kalman filter); every check is made on the *true* motion.

Methods (what a cell is compared against, docs/method.md section 9) are objects of
``isocert.methods`` (the :class:`~isocert.methods.base.Method` protocol): each step the
method gives the reference and the rate of the reference clock, and may replace the
filter's qddot (a protective stop). The loop knows no method by name.

Cycle time, defined once for every method: the first time at which the run's reference has
finished AND the task point is within ``CYCLE_TOLERANCE_M`` of the final waypoint, moving
slower than ``CYCLE_SPEED_M_S``. A run that lags its reference is charged for the lag; a run
that never gets there within the horizon is reported as not completed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError
from isocert.methods.base import Method, StepState, norm3
from isocert.model.robot import PointKinematics, RobotModel
from isocert.safety.filter import SafetyFilter
from isocert.sim.control import Reference, RefState, nominal_acceleration

FloatArray = NDArray[np.float64]

CYCLE_TOLERANCE_M = 0.005
CYCLE_SPEED_M_S = 0.05
#: Extra time simulated after the cycle is complete (lets a contact or a stop show) [s].
SETTLE_S = 0.2


class Plant(Protocol):
    """What executes the filter's joint accelerations."""

    def step(
        self, q: FloatArray, qdot: FloatArray, qddot: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Advance one control period; returns the new (q, qdot) (rad, rad/s)."""
        ...


@dataclass
class KinematicPlant:
    """Ideal joint-velocity execution: qdot += qddot dt, q += qdot dt (semi-implicit Euler)."""

    dt: float

    def step(
        self, q: FloatArray, qdot: FloatArray, qddot: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        qdot_next = qdot + qddot * self.dt
        return q + qdot_next * self.dt, qdot_next


@dataclass(frozen=True)
class HumanTrack:
    """Human motion at the control rate, (T, R, 3) per array: true and as estimated;
    ``seen_bound`` (T, R) m bounds |true - seen position| (None: no bound, ideal sensing),
    and the controller widens every region by it (``SafetyFilter.set_sensing_bound``)."""

    true_position: FloatArray
    true_velocity: FloatArray
    seen_position: FloatArray
    seen_velocity: FloatArray
    seen_acceleration: FloatArray
    seen_bound: FloatArray | None = None

    @property
    def steps(self) -> int:
        return int(self.true_position.shape[0])


@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs besides the plant."""

    method: Method
    robot: RobotModel
    frame_ids: tuple[int, ...]  # control points' frames
    task_point: int  # index of the task frame among the control points
    reference: Reference
    q0: FloatArray
    dt: float
    kp: float
    kd: float
    horizon_steps: int
    gamma: float | None = None
    #: The reference at every segment end (K, 3) m and the tolerance within which one counts
    #: as reached (``timing.waypoint_tolerance``): the run stops early only once every one
    #: was reached in order, the rule the task-progress check judges the run by.
    targets: FloatArray | None = None
    waypoint_tolerance_m: float = 0.0


#: ``RunLog.extra`` keys of the PyBullet distance series (m): the minimum over every robot
#: link per region, and one series per (region, link) that came near
#: (``geom_link_d.<region id>@<link>``; region ids cannot hold '@').
GEOM_SERIES_PREFIX = "geom_d."
LINK_SERIES_PREFIX = "geom_link_d."
#: ``geom_link_n.<region id>@<link>.<x|y|z>``: the unit contact normal from the region's
#: sphere toward that link (world frame), logged beside its distance (not written to CSV).
LINK_NORMAL_PREFIX = "geom_link_n."


@dataclass
class RunLog:
    """Time series of one run (T steps, n joints, P pairs). Units: s, rad, m, m/s.

    ``extra`` holds series logged beside the controller's, each (T,): with PyBullet
    ``geom_d.<region id>`` and ``geom_link_d.<region id>@<link>`` (signed distances, m)."""

    t: FloatArray
    q: FloatArray  # (T, n)
    qdot: FloatArray  # (T, n)
    x_task: FloatArray  # (T, 3)
    x_ref: FloatArray  # (T, 3) the run's own reference (as the method played it)
    x_nominal: FloatArray  # (T, 3) the unscaled nominal reference at t
    d: FloatArray  # (T, P) true surface distance (point model)
    v_rel: FloatArray  # (T, P) true relative velocity
    v_max: FloatArray  # (T, P) along the true u_s
    a_max: FloatArray  # (T, P)
    h: FloatArray  # (T, P) the controller's barrier value
    active: NDArray[np.bool_]  # (T, P)
    fallback: NDArray[np.bool_]  # (T,)
    infeasible: NDArray[np.bool_]  # (T,)
    outside_covering: NDArray[np.bool_]  # (T,)
    a_max_clipped: NDArray[np.bool_]  # (T,)
    ssm_stop: NDArray[np.bool_]  # (T,)
    slack_max: FloatArray  # (T,)
    fallback_reason: NDArray[np.object_]  # (T,) str, "" when no fallback
    cycle_time_s: float | None = None
    steps: int = 0
    extra: dict[str, FloatArray] = field(default_factory=dict)
    #: The kinematics the controller used at each step, of the frames ``frame_ids`` (the
    #: control points, then the task frame if it is none of them): (T, K, 3) m and m/s, as
    #: ``RobotModel.point_kinematics(q[k], qdot[k], frame_ids)`` gave them (the checks and
    #: files read them instead of computing them again).
    point_position: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    point_velocity: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    frame_ids: tuple[int, ...] = ()

    def trim(self) -> None:
        """Cut every array to the steps actually run."""
        k, T = self.steps, self.t.shape[0]
        for name, value in list(vars(self).items()):
            if isinstance(value, np.ndarray) and value.shape[:1] == (T,):
                setattr(self, name, value[:k])
        self.extra = {key: v[:k] for key, v in self.extra.items()}


def _empty_log(T: int, n: int, P: int, frame_ids: tuple[int, ...] = ()) -> RunLog:
    f, K = np.zeros, len(frame_ids)
    return RunLog(
        t=f(T), q=f((T, n)), qdot=f((T, n)), x_task=f((T, 3)), x_ref=f((T, 3)),
        x_nominal=f((T, 3)), d=f((T, P)), v_rel=f((T, P)), v_max=f((T, P)), a_max=f((T, P)),
        h=f((T, P)), active=f((T, P), bool), fallback=f(T, bool), infeasible=f(T, bool),
        outside_covering=f(T, bool), a_max_clipped=f(T, bool), ssm_stop=f(T, bool),
        slack_max=f(T), fallback_reason=np.full(T, "", dtype=object),
        point_position=f((T, K, 3)), point_velocity=f((T, K, 3)), frame_ids=tuple(frame_ids),
    )  # fmt: skip


def run(
    spec: RunSpec,
    safety: SafetyFilter,
    human: HumanTrack,
    plant: Plant,
    *,
    on_step: Callable[[int, FloatArray], None] | None = None,
    progress: Callable[[int], None] | None = None,
) -> RunLog:
    """Run one method for at most ``spec.horizon_steps`` steps; stops early once the cycle
    is complete (plus ``SETTLE_S``). ``on_step(k, q)`` lets a PyBullet world log geometric
    distances at the executed configuration; ``progress(k)`` is called every 100 steps.

    Work not repeated (each the same numbers as computing it again): the kinematics of a
    step whose (q, qdot) are bit for bit the last step's (a robot held at rest), the PD's
    acceleration and the waypoint test for the same kinematics and reference, the sensing
    bound when its row is the last one, and the nominal reference after
    ``reference.duration_s``, where it rests for good."""
    robot, dt = spec.robot, spec.dt
    T = min(spec.horizon_steps, human.steps)
    n, P = robot.n, len(safety.pairs.radius)
    frame_ids, task_point = spec.frame_ids, spec.task_point
    log = _empty_log(T, n, P, frame_ids)
    q, qdot = np.array(spec.q0, dtype=float), np.zeros(n)
    ref_clock = 0.0
    ref_end = spec.reference.duration_s  # the clock runs in reference time
    method = spec.method.start(spec.reference, T)
    final = spec.reference.final_position
    done_at: int | None = None
    settle_steps = round(SETTLE_S / dt)
    targets = spec.targets
    reached = 0  # targets reached in order so far (as ``checks.task_progress`` counts them)
    K = 0 if targets is None else len(targets)
    # Ideal sensing and no guard band: the filter's own pair states are the true ones.
    ideal = (
        np.array_equal(human.seen_position, human.true_position)
        and np.array_equal(human.seen_velocity, human.true_velocity)
        and np.array_equal(safety.pairs.radius, safety.pairs.true_radius)
        and (human.seen_bound is None or not np.any(human.seen_bound))
    )
    bound = human.seen_bound
    if bound is not None:  # checked once here, set unchecked each step
        R = int(safety.pairs.region_index.max(initial=-1)) + 1
        if bound.ndim != 2 or bound.shape[0] < T or bound.shape[1] < R:
            raise ModelError(f"sensing bound must be (T, R) m, got {bound.shape}")
        if not np.all(np.isfinite(bound[:T])) or np.any(bound[:T] < 0.0):
            raise ModelError("sensing bound must be finite and >= 0 m")
    seen_p, seen_v, seen_a = human.seen_position, human.seen_velocity, human.seen_acceleration
    # the per-step scalars, kept in lists and written once at the end
    t_log: list[float] = []
    flags: list[tuple[bool, bool, bool, bool, bool]] = []
    slack_log: list[float] = []
    reasons: list[str] = []
    kin_q = kin_qdot = b""  # the (q, qdot) bits of ``kin``
    kin = None
    pd_kin: PointKinematics | None = None  # the inputs of ``xdd_des``
    pd_ref: RefState | None = None
    xdd_des = np.zeros(3)
    within_kin: PointKinematics | None = None  # the kinematics of the last target check
    bound_bits: bytes | None = None  # the sensing bound the filter was last given
    rest_position: FloatArray | None = None  # x_nominal once the reference rests for good
    for k in range(T):
        t = k * dt
        q_bits, qdot_bits = q.tobytes(), qdot.tobytes()
        if kin is None or q_bits != kin_q or qdot_bits != kin_qdot:
            kin = robot.point_kinematics(q, qdot, frame_ids)
            kin_q, kin_qdot = q_bits, qdot_bits
        x, xd = kin.position[task_point], kin.velocity[task_point]
        if bound is not None:  # before the method's reference: SSM's distances use it too
            row = bound[k]
            if row.tobytes() != bound_bits:  # else the filter holds this bound already
                safety.set_sensing_bound_checked(row)
                bound_bits = row.tobytes()
        state = StepState(k, dt, ref_clock, kin, task_point, q, qdot, human, safety)
        ref, rate = method.reference(state)
        if kin is not pd_kin or ref is not pd_ref:  # else the same (immutable) inputs
            xdd_des = nominal_acceleration(x, xd, ref, spec.kp, spec.kd)
            xdd_des.setflags(write=False)
            pd_kin, pd_ref = kin, ref
        result = safety.step(kin, q, qdot, task_point, xdd_des, seen_p[k], seen_v[k], seen_a[k])
        qddot, stop = method.command(state, result.qddot)
        if P and ideal and result.d.shape[0] == P:  # the controller saw the truth
            log.d[k], log.v_rel[k] = result.d, result.v_rel
            log.v_max[k], log.a_max[k] = result.v_max, result.a_max
            log.h[k], log.active[k] = result.h, result.active
        elif P:
            geo, _, _, v_max_t, a_max_t = safety.pair_bounds(
                kin, qdot, human.true_position[k], human.true_velocity[k], true_radius=True
            )
            log.d[k], log.v_rel[k], log.v_max[k], log.a_max[k] = geo.d, geo.v, v_max_t, a_max_t
            log.h[k], log.active[k] = result.h, result.active
        log.q[k], log.qdot[k], log.x_task[k] = q, qdot, x
        log.point_position[k], log.point_velocity[k] = kin.position, kin.velocity
        log.x_ref[k] = ref.position
        if t <= ref_end:
            log.x_nominal[k] = spec.reference.sample(t).position
        else:  # at rest for good after duration_s (the Reference protocol)
            if rest_position is None:
                rest_position = spec.reference.sample(t).position
            log.x_nominal[k] = rest_position
        t_log.append(t)
        flags.append(
            (
                result.fallback, result.infeasible, result.outside_covering,
                result.a_max_clipped, stop,
            )
        )  # fmt: skip
        reasons.append(result.fallback_reason)
        slack_log.append(_max(result.slack))
        if on_step is not None:
            on_step(k, q)
        if progress is not None and k % 100 == 0:
            progress(k)
        ref_clock += rate * dt
        if kin is not within_kin:  # else x is the one found short of target ``reached``
            while reached < K and _within(x, targets, reached, spec.waypoint_tolerance_m):
                reached += 1
            within_kin = kin
        if done_at is None and ref_clock >= ref_end and reached == K:
            near = norm3(x - final) <= CYCLE_TOLERANCE_M
            if near and norm3(xd) <= CYCLE_SPEED_M_S:
                done_at = k
                log.cycle_time_s = t
        log.steps = k + 1
        if done_at is not None and k - done_at >= settle_steps:
            break
        q, qdot = plant.step(q, qdot, qddot)
    steps = log.steps
    log.t[:steps] = t_log
    log.slack_max[:steps] = slack_log
    log.fallback_reason[:steps] = reasons
    if steps:
        columns = np.array(flags, dtype=bool)
        for i, out in enumerate(
            (log.fallback, log.infeasible, log.outside_covering, log.a_max_clipped, log.ssm_stop)
        ):
            out[:steps] = columns[:, i]
    log.extra.update(method.series(steps))
    log.trim()
    return log


def _max(values: FloatArray) -> float:
    """``float(values.max())``, 0.0 when empty; one element without NumPy's reduction."""
    if values.size == 1:
        return float(values.tolist()[0])
    return float(values.max()) if values.size else 0.0


def _within(x: FloatArray, targets: FloatArray | None, i: int, tolerance_m: float) -> bool:
    """The task point x (3,) m within ``tolerance_m`` of target i of (K, 3)."""
    return targets is not None and norm3(x - targets[i]) <= tolerance_m
