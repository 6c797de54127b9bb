"""The ZCBF safety filter (paper eq. 30, docs/method.md section 6): one step, from state to qddot.

Each control step, for P pairs (control point x body region):

1. geometry d, v, u_s (eqs. 7-9) and the bounds along u_s: v_max = |u_s^T J| . qdot_max (12),
   a_max = u_s^T Jdot qdot + |u_s^T J| . qddot_avail (13); ``braking_accel = "paper"`` uses
   qddot_avail = qddot_max as printed, ``"velocity_box"`` credits each joint only with the
   acceleration the velocity box leaves it in the braking direction this step;
2. the safe set of each pair and its covering, scaled from the cache (never re-fitted);
3. one ZCBF row per active pair (d <= d_max, and v <= v_up unless in contact), solved with the
   boxes as a QP;
4. the fallback — maximum braking along u_s of the most critical pair within the boxes —
   when an approaching pair is outside the covering, at contact (d <= 0) or with coincident
   centres, and on the step after an infeasible one. An infeasible QP is re-solved relaxed
   (penalised slack on the rows) and flagged.

These are the named stages of ``isocert.safety.stages`` (bounds, sets, rows, classify, solve,
guard); ``step_reference`` runs them in order, the compiled hot path replaces them kernel by
kernel, and both build their ``FilterResult`` in ``make_result`` only. Pairs beyond their
covering's extent skip its ellipses (the broad phase of ``stages``: identical results).

Outside the covering while separating (v >= 0, e.g. faster than v_up) is not a hazard: the
row is dropped and the step is counted, not braked. A pair not in contact separating faster
than its artificial edge v_up gets no row at all, even where the covering overhangs that edge,
since nothing beyond v_up is unsafe (docs/method.md section 4). The filter never raises inside
the loop and never returns NaN: a failed solve falls back too.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError
from isocert.model.robot import PointKinematics
from isocert.safety.bounds import PairBounds, bounds_along, safe_set_for
from isocert.safety.brake import brake_acceleration
from isocert.safety.covering import Covering, CoveringCache
from isocert.safety.qp import INACTIVE, QpBackend, QpProblem, QpSolution
from isocert.safety.safeset import Braking, Kind, SafeSetParams
from isocert.safety.stages import (
    StepArrays,
    barrier_near,
    classify,
    hazard_reason,
    predicted_exit,
)
from isocert.safety.zcbf import (
    BarrierTerms,
    PairGeometry,
    cbf_rows,
    pair_geometry,
    relative_acceleration,
    release_speed,
)

if TYPE_CHECKING:
    from isocert.safety.fastpath import FastFilter

FloatArray = NDArray[np.float64]
BrakingAccel = Literal["paper", "velocity_box"]
HotPath = Literal["fast", "numpy"]
HOT_PATHS: tuple[HotPath, ...] = ("fast", "numpy")
#: Environment variable that selects the hot path where FilterSettings.hot_path is None.
HOT_PATH_ENV = "ISOCERT_HOT_PATH"


def default_hot_path() -> HotPath:
    """The hot path of ``ISOCERT_HOT_PATH`` ("fast" when unset): "fast" is the compiled
    step of ``isocert.safety.fastpath``, "numpy" this module's reference implementation."""
    value = os.environ.get(HOT_PATH_ENV, "fast").strip().lower() or "fast"
    if value == "fast":
        return "fast"
    if value == "numpy":
        return "numpy"
    raise ModelError(f"{HOT_PATH_ENV}={value!r}: expected one of {', '.join(HOT_PATHS)}")


@dataclass(frozen=True)
class FilterSettings:
    """Settings of the safety filter (SI units)."""

    gamma: float = 15.0  # 1/s, alpha(h) = gamma h
    dt: float = 0.002  # s, control period
    lam: float = 1e-3  # regulariser weight on |qddot|^2
    braking: Braking = "paper"
    v_star: float = 0.0  # m/s
    kind: Kind = "paper"
    v_h_max: float = 1.6  # m/s, used by kind "extended"
    v_up: float | None = None  # m/s, None = the safe set's default
    d_max: float | None = None  # m, None = the safe set's default
    ellipses: int = 100
    braking_accel: BrakingAccel = "paper"
    discrete_guard: bool = True  # brake when the QP's step is predicted to leave S
    enabled: bool = True  # False: the nominal QP only (no rows, no fallback)
    hot_path: HotPath | None = None  # "fast" (compiled) or "numpy" (reference); None: env


@dataclass(frozen=True)
class PairSpec:
    """Static description of the P pairs: which point and region, radii, limits (all (P,))."""

    point_index: NDArray[np.intp]  # index into the control points
    region_index: NDArray[np.intp]  # index into the human regions
    radius: FloatArray  # r_e + r_h (+ the sensing margin) as the controller uses it [m]
    v_pfl: FloatArray  # [m/s]
    true_radius: FloatArray  # r_e + r_h as the checks use it [m]


@dataclass(frozen=True)
class FilterResult:
    """One filter step. Per-pair arrays are (P,); ``qddot`` is (n,) rad/s^2.

    Flags: ``fallback`` (maximum braking was used, see ``fallback_pair``), ``infeasible``
    (the hard QP had no solution), ``outside_covering`` (an active pair had h = 0),
    ``status`` (the QP back end's status, or "skipped" on a fallback-only step).
    """

    qddot: FloatArray
    d: FloatArray
    v_rel: FloatArray
    h: FloatArray
    v_max: FloatArray
    a_max: FloatArray
    active: NDArray[np.bool_]
    inside: NDArray[np.bool_]
    slack: FloatArray
    fallback: bool
    fallback_pair: int
    fallback_reason: str
    infeasible: bool
    outside_covering: bool
    a_max_clipped: bool
    status: str


class SafetyFilter:
    """Stateful filter for one run (it remembers the previous step's infeasibility)."""

    def __init__(
        self,
        pairs: PairSpec,
        qdot_max: FloatArray,
        qddot_max: FloatArray,
        q_lower: FloatArray,
        q_upper: FloatArray,
        backend: QpBackend,
        settings: FilterSettings,
        cache: CoveringCache | None = None,
    ) -> None:
        self.pairs = pairs
        self.qdot_max = np.asarray(qdot_max, dtype=float)
        self.qddot_max = np.asarray(qddot_max, dtype=float)
        self.q_lower = np.asarray(q_lower, dtype=float)
        self.q_upper = np.asarray(q_upper, dtype=float)
        self._two_amax = 2.0 * self.qddot_max
        self.backend = backend
        self.settings = settings
        self.cache = cache if cache is not None else CoveringCache(settings.ellipses)
        self._previous_infeasible = False
        self._last_qdot = np.zeros(len(self.qdot_max))
        self.solver_errors: list[str] = []  # messages of solver exceptions (each step braked)
        # The coverings of the last active step (hot path "numpy" only).
        self.coverings: list[Covering | None] = [None] * len(pairs.radius)
        self.hot_path: HotPath = settings.hot_path or default_hot_path()
        if self.hot_path not in HOT_PATHS:
            raise ModelError(f"hot path {self.hot_path!r}: expected one of {', '.join(HOT_PATHS)}")
        # the controller's radii: r_e + r_h + margin, plus this step's sensing bound (own
        # copies: the spec's radii never change)
        self._base_radius = np.array(pairs.radius, dtype=np.float64)
        self.control_radius = self._base_radius.copy()
        self._fast: FastFilter | None = None
        # A braking curve or kind make_safe_set refuses stays on the reference, which raises.
        known = settings.braking in ("paper", "kinematic") and settings.kind in (
            "paper",
            "extended",
        )
        if self.hot_path == "fast" and len(pairs.radius) and known:
            from isocert.safety.fastpath import FastFilter  # numba is imported only when used

            self._fast = FastFilter(self)

    def set_sensing_bound(self, bound: FloatArray) -> None:
        """Widen every pair by this step's bound on the estimate's position error, per region
        (R,) m (``isocert.human.estimate``): the rows, the guard and the fallback then hold
        for every position the person may be at. The checks keep the true radii."""
        b = np.asarray(bound, dtype=np.float64)
        if b.ndim != 1 or b.shape[0] <= int(self.pairs.region_index.max(initial=-1)):
            raise ModelError(f"sensing bound must be (R,) m, one per region, got {b.shape}")
        if not np.all(np.isfinite(b)) or np.any(b < 0.0):
            raise ModelError("sensing bound must be finite and >= 0 m")
        self.set_sensing_bound_checked(b)

    def set_sensing_bound_checked(self, bound: FloatArray) -> None:
        """``set_sensing_bound`` for a bound (R,) m the caller has checked (the loop checks a
        run's whole (T, R) series once)."""
        np.add(self._base_radius, bound[self.pairs.region_index], out=self.control_radius)
        if self._fast is not None:
            self._fast.radius[:] = self.control_radius

    def boxes(self, q: FloatArray, qdot: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Merged bounds lb <= qddot <= ub [rad/s^2] (n,): acceleration box first, then the
        velocity box for the next step, then braking room before the position limits.
        A lower-priority bound never pushes past a higher-priority one, so lb <= ub."""
        if self._fast is not None:  # the same numbers, compiled (the methods' stops)
            return self._fast.boxes(q, qdot)
        return self.boxes_reference(q, qdot)

    def boxes_reference(self, q: FloatArray, qdot: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``boxes`` in NumPy: the reference implementation (hot path "numpy")."""
        dt, amax = self.settings.dt, self.qddot_max
        # np.minimum/np.maximum rather than np.clip: this runs every 2 ms (clip is 4x slower).
        lb = np.minimum(np.maximum((-self.qdot_max - qdot) / dt, -amax), amax)
        ub = np.minimum(np.maximum((self.qdot_max - qdot) / dt, -amax), amax)
        # Speed that can still be braked to zero before the limit: sqrt(2 a (q_u - q)).
        room_up = np.sqrt(self._two_amax * np.maximum(self.q_upper - q, 0.0))
        room_dn = np.sqrt(self._two_amax * np.maximum(q - self.q_lower, 0.0))
        ub = np.maximum(np.minimum(ub, (room_up - qdot) / dt), lb)
        lb = np.minimum(np.maximum(lb, (-room_dn - qdot) / dt), ub)
        return lb, ub

    def step(
        self,
        kin: PointKinematics,
        q: FloatArray,
        qdot: FloatArray,
        task_point: int,
        xdd_des: FloatArray,
        human_position: FloatArray,
        human_velocity: FloatArray,
        human_acceleration: FloatArray,
    ) -> FilterResult:
        """Filter the nominal Cartesian acceleration ``xdd_des`` (3,) m/s^2 of control point
        ``task_point``. ``kin`` holds the control points' kinematics at (q, qdot); the human
        arrays are (R, 3) per region (m, m/s, m/s^2) as the controller estimates them.
        Hot path "fast" runs the compiled step (``isocert.safety.fastpath``), which hands the rare
        cases it does not compile back to the reference below."""
        self._last_qdot = qdot  # the fallback brakes idle joints to rest (brake_acceleration)
        if self._fast is not None:
            result = self._fast.step(
                kin, q, qdot, task_point, xdd_des,
                human_position, human_velocity, human_acceleration,
            )  # fmt: skip
            if result is not None:
                return result
        return self.step_reference(
            kin, q, qdot, task_point, xdd_des, human_position, human_velocity, human_acceleration
        )

    def step_reference(
        self,
        kin: PointKinematics,
        q: FloatArray,
        qdot: FloatArray,
        task_point: int,
        xdd_des: FloatArray,
        human_position: FloatArray,
        human_velocity: FloatArray,
        human_acceleration: FloatArray,
    ) -> FilterResult:
        """``step`` in NumPy: the reference implementation (hot path "numpy"), in the named
        stages of ``isocert.safety.stages``: bounds, sets, rows, classify, solve, guard."""
        s, pr = self.settings, self.pairs
        self._last_qdot = qdot
        lb, ub = self.boxes_reference(q, qdot)
        J_task = kin.jacobian[task_point]
        target = xdd_des - kin.drift[task_point]
        P = len(pr.radius)
        if P == 0:
            return self._solve_only(J_task, target, lb, ub)
        # bounds
        bounds = self.pair_bounds_reference(kin, qdot, human_position, human_velocity)
        geo, uJ, u_drift, v_max, a_max = bounds
        # sets
        sets = [self.safe_set(p, float(v_max[p]), float(a_max[p])) for p in range(P)]
        d_max = np.array([params.d_max for params in sets])
        clipped = any(params.a_max_clipped for params in sets)
        if not s.enabled or not (self._previous_infeasible or np.any(geo.d <= d_max)):
            # Monitor only (the baselines), or no pair within d_max: no row can act, so the
            # result is the nominal QP; the covering and the barrier are not evaluated (h is
            # reported as 0 for pairs beyond d_max).
            zeros = np.zeros(P)
            common = StepArrays(
                geo.d, geo.v, zeros, v_max, a_max, geo.d <= d_max, np.zeros(P, dtype=bool),
                False, clipped,
            )  # fmt: skip
            return self._solve_nominal(J_task, target, lb, ub, common)
        # rows
        u_a_h = np.einsum("pi,pi->p", geo.u_s, human_acceleration[pr.region_index])
        terms = self._barrier(geo, sets)
        rows = cbf_rows(geo, terms, uJ, u_drift, u_a_h, s.gamma)
        # classify
        v_up = np.array([params.v_up for params in sets])
        cls = classify(geo, d_max, v_up, terms.inside)
        use_row = cls.enforced & terms.inside & ~cls.hazard & ~cls.touching & ~rows.saturated
        lower = np.where(use_row, rows.lower, INACTIVE)
        phi = rows.phi
        if cls.separating.any():
            # In contact and already separating: keep the task going, but never push again
            # (the row v_rel(next step) >= 0).
            phi = np.where(cls.separating[:, None], uJ, rows.phi)
            drift_rel = relative_acceleration(geo, u_drift, u_a_h)
            v_sep = release_speed(geo.d)
            lower = np.where(cls.separating, (v_sep - geo.v) / s.dt - drift_rel, lower)
        common = StepArrays(
            geo.d, geo.v, terms.h, v_max, a_max, cls.active, terms.inside,
            bool(np.any(cls.active & ~terms.inside)), clipped,
        )  # fmt: skip
        if cls.hazard.any() or self._previous_infeasible:
            # Most critical: a hazardous pair first, else the smallest barrier among active.
            score = np.where(cls.hazard, geo.d - 1e9, np.where(cls.enforced, terms.h, np.inf))
            pair = int(np.argmin(score))
            reason = hazard_reason(geo, pair) if cls.hazard.any() else "after an infeasible step"
            self._previous_infeasible = False
            return self._brake(pair, uJ, lb, ub, False, reason, "skipped", common)
        # solve
        problem = QpProblem(J_task, target, s.lam, phi, lower, lb, ub)
        sol = self._solve(problem)
        infeasible = sol.status != "optimal"
        slack, qddot = sol.slack, sol.x
        status: str = sol.status
        if infeasible:
            relaxed = self._solve(problem, relaxed=True)
            self._previous_infeasible = True
            status = f"{sol.status}/relaxed {relaxed.status}"
            if relaxed.status != "optimal":
                worst = int(np.argmin(np.where(cls.enforced, terms.h, np.inf)))
                return self._brake(worst, uJ, lb, ub, True, "relaxed QP failed", status, common)
            qddot, slack = relaxed.x, relaxed.slack
        # guard
        qddot = np.clip(qddot, lb, ub)
        if s.discrete_guard:
            exit_pair = predicted_exit(geo, uJ, u_drift, u_a_h, qddot, sets, cls.enforced, s.dt)
            if exit_pair >= 0:
                return self._brake(
                    exit_pair, uJ, lb, ub, infeasible, "predicted to leave S", status, common
                )
        return make_result(qddot, slack, common, infeasible=infeasible, status=status)

    def _barrier(self, geo: PairGeometry, sets: list[SafeSetParams]) -> BarrierTerms:
        """Stage "rows", first half: each pair's covering scaled from the cache, and the
        barrier with the broad phase of ``stages.barrier_near``."""
        covs = [self.cache.scaled(params) for params in sets]
        self.coverings[:] = covs
        if len(covs) == 1:  # no copies: views of the one covering
            c = covs[0]
            return barrier_near(geo.d, geo.v, c.D[None], c.V[None], c.a[None], c.b[None])
        D = np.stack([c.D for c in covs])
        V, A, B = (np.stack([getattr(c, k) for c in covs]) for k in ("V", "a", "b"))
        return barrier_near(geo.d, geo.v, D, V, A, B)

    def _solve(self, problem: QpProblem, *, relaxed: bool = False) -> QpSolution:
        """The back end's answer; an exception inside a solver becomes a failed solve, which
        the caller turns into maximum braking: nothing escapes the control loop."""
        try:
            return self.backend.solve(problem, relaxed=relaxed)
        except Exception as exc:  # any solver fault must end in braking
            n, m = problem.A.shape[1], problem.C.shape[0]
            self.solver_errors.append(f"{type(exc).__name__}: {exc}")
            return QpSolution(np.zeros(n), np.zeros(m), "failed", 0)

    def _brake(
        self,
        pair: int,
        uJ: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
        infeasible: bool,
        reason: str,
        status: str,
        common: StepArrays,
    ) -> FilterResult:
        """Maximum braking within the boxes along every pair at risk (``brake_acceleration``):
        ``pair`` (the one that triggered it) and every other active pair that is approaching
        or in contact (docs/method.md section 6)."""
        at_risk = common.active & ((common.v_rel < 0.0) | (common.d <= 0.0))
        at_risk[pair] = True
        qddot = brake_acceleration(uJ, common.d, at_risk, self._last_qdot, lb, ub, self.settings.dt)
        return make_result(
            qddot, np.zeros(uJ.shape[0]), common,
            fallback_pair=pair, fallback_reason=reason, infeasible=infeasible, status=status,
        )  # fmt: skip

    def pair_bounds(
        self,
        kin: PointKinematics,
        qdot: FloatArray,
        human_position: FloatArray,
        human_velocity: FloatArray,
        *,
        true_radius: bool = False,
    ) -> PairBounds:
        """Geometry and the bounds along u_s of every pair (eqs. 7-13), stage "bounds".

        Returns ``PairBounds`` (geometry, uJ (P, n), u_drift (P,) m/s^2, v_max (P,) m/s,
        a_max (P,) m/s^2; a NamedTuple, so unpacking by position still works). Used for
        control (estimated human, radii with the sensing margin) and for checks (true human,
        ``true_radius``).
        """
        if self._fast is not None:
            return self._fast.pair_bounds(kin, qdot, human_position, human_velocity, true_radius)
        return self.pair_bounds_reference(
            kin, qdot, human_position, human_velocity, true_radius=true_radius
        )

    def pair_bounds_reference(
        self,
        kin: PointKinematics,
        qdot: FloatArray,
        human_position: FloatArray,
        human_velocity: FloatArray,
        *,
        true_radius: bool = False,
    ) -> PairBounds:
        """``pair_bounds`` in NumPy: the reference implementation (hot path "numpy")."""
        pr = self.pairs
        ci, ri = pr.point_index, pr.region_index
        radius = pr.true_radius if true_radius else self.control_radius
        geo = pair_geometry(
            kin.position[ci], kin.velocity[ci], human_position[ri], human_velocity[ri], radius
        )
        J, drift = kin.jacobian[ci], kin.drift[ci]
        if self.settings.braking_accel == "paper":
            avail = self.qddot_max
        else:
            avail = self._braking_room(np.einsum("pi,pij->pj", geo.u_s, J), qdot)
        return PairBounds(geo, *bounds_along(geo.u_s, J, drift, self.qdot_max, avail))

    def safe_set(self, pair: int, v_max: float, a_max: float) -> SafeSetParams:
        """The safe set of one pair for the given bounds, with the run's settings."""
        return safe_set_for(self.settings, float(self.pairs.v_pfl[pair]), v_max, a_max)

    def _braking_room(self, uJ: FloatArray, qdot: FloatArray) -> FloatArray:
        """Per-pair, per-joint acceleration credited to braking along +u_s [rad/s^2] (P, n),
        for ``braking_accel = "velocity_box"``."""
        # Braking along +u_s drives joint j in the direction sign((u_s^T J)_j); a joint near its
        # velocity limit in that direction has only the room the velocity box leaves it.
        direction = np.sign(uJ)
        room = (self.qdot_max - direction * qdot) / self.settings.dt
        return np.clip(room, 0.0, self.qddot_max)

    def _solve_nominal(
        self, J_task: FloatArray, target: FloatArray, lb: FloatArray, ub: FloatArray,
        common: StepArrays,
    ) -> FilterResult:  # fmt: skip
        """The task QP without rows (stage "solve" alone), clipped to the boxes; zeros
        (clipped) if the solve fails."""
        n = lb.shape[0]
        problem = QpProblem(
            J_task, target, self.settings.lam, np.zeros((0, n)), np.zeros(0), lb, ub
        )
        sol = self._solve(problem)
        ok = sol.status == "optimal"
        qddot = np.clip(sol.x if ok else np.zeros(n), lb, ub)
        zeros = np.zeros(common.d.shape[0])
        return make_result(qddot, zeros, common, infeasible=not ok, status=sol.status)

    def _solve_only(
        self, J_task: FloatArray, target: FloatArray, lb: FloatArray, ub: FloatArray
    ) -> FilterResult:
        zeros, none = np.zeros(0), np.zeros(0, dtype=bool)
        empty = StepArrays(zeros, zeros, zeros, zeros, zeros, none, none, False, False)
        return self._solve_nominal(J_task, target, lb, ub, empty)


def make_result(
    qddot: FloatArray,
    slack: FloatArray,
    common: StepArrays,
    *,
    fallback_pair: int = -1,
    fallback_reason: str = "",
    infeasible: bool,
    status: str,
) -> FilterResult:
    """The one place a ``FilterResult`` is built (both hot paths; ``result_of`` is its
    positional form): ``fallback`` is ``fallback_pair >= 0``."""
    return result_of(
        qddot, slack, *common, fallback_pair, fallback_reason, infeasible, status
    )  # fmt: skip


def result_of(
    qddot: FloatArray,
    slack: FloatArray,
    d: FloatArray,
    v_rel: FloatArray,
    h: FloatArray,
    v_max: FloatArray,
    a_max: FloatArray,
    active: NDArray[np.bool_],
    inside: NDArray[np.bool_],
    outside_covering: bool,
    a_max_clipped: bool,
    fallback_pair: int,
    fallback_reason: str,
    infeasible: bool,
    status: str,
) -> FilterResult:
    """``make_result`` with the ``StepArrays`` fields spelled out (the compiled step's
    common case builds no StepArrays). Built without the frozen dataclass's per-field
    ``object.__setattr__`` (2-3 us a step): same class, same fields, still frozen."""
    r = object.__new__(FilterResult)
    r.__dict__.update(
        qddot=qddot, d=d, v_rel=v_rel, h=h, v_max=v_max, a_max=a_max, active=active,
        inside=inside, slack=slack, fallback=fallback_pair >= 0, fallback_pair=fallback_pair,
        fallback_reason=fallback_reason, infeasible=infeasible,
        outside_covering=outside_covering, a_max_clipped=a_max_clipped, status=status,
    )  # fmt: skip
    return r
