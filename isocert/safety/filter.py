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

Outside the covering while separating (v >= 0, e.g. faster than v_up) is not a hazard: the
row is dropped and the step is counted, not braked. A pair not in contact separating faster
than its artificial edge v_up gets no row at all, even where the covering overhangs that edge,
since nothing beyond v_up is unsafe (docs/method.md section 4). The filter never raises inside
the loop and never returns NaN: a failed solve falls back too.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError
from isocert.model.robot import PointKinematics
from isocert.safety.bounds import PairBounds, bounds_along, safe_set_for
from isocert.safety.brake import brake_acceleration
from isocert.safety.covering import Covering, CoveringCache
from isocert.safety.qp import INACTIVE, QpBackend, QpProblem, QpSolution
from isocert.safety.safeset import Braking, Kind, SafeSetParams, safe_set_state
from isocert.safety.zcbf import (
    PairGeometry,
    barrier_terms,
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
        self.control_radius[:] = self._base_radius + b[self.pairs.region_index]
        if self._fast is not None:
            self._fast.radius[:] = self.control_radius

    def boxes(self, q: FloatArray, qdot: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Merged bounds lb <= qddot <= ub [rad/s^2] (n,): acceleration box first, then the
        velocity box for the next step, then braking room before the position limits.
        A lower-priority bound never pushes past a higher-priority one, so lb <= ub."""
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
        """``step`` in NumPy: the reference implementation (hot path "numpy")."""
        s, pr = self.settings, self.pairs
        self._last_qdot = qdot
        lb, ub = self.boxes(q, qdot)
        J_task = kin.jacobian[task_point]
        problem_base = (J_task, xdd_des - kin.drift[task_point])
        P = len(pr.radius)
        if P == 0:
            return self._solve_only(problem_base, lb, ub)

        geo, uJ, u_drift, v_max, a_max = self.pair_bounds_reference(
            kin, qdot, human_position, human_velocity
        )
        sets = [self.safe_set(p, float(v_max[p]), float(a_max[p])) for p in range(P)]
        d_max = np.array([params.d_max for params in sets])
        if not s.enabled or not (self._previous_infeasible or np.any(geo.d <= d_max)):
            # Monitor only (the baselines), or no pair within d_max: no row can act, so the
            # result is the nominal QP; the covering and the barrier are not evaluated (h is
            # reported as 0 for pairs beyond d_max).
            nominal = self._solve_only(problem_base, lb, ub)
            zeros = np.zeros(P)
            return replace(
                nominal, d=geo.d, v_rel=geo.v, h=zeros, v_max=v_max, a_max=a_max,
                active=geo.d <= d_max, inside=np.zeros(P, dtype=bool), slack=zeros,
                a_max_clipped=any(params.a_max_clipped for params in sets),
            )  # fmt: skip
        u_a_h = np.einsum("pi,pi->p", geo.u_s, human_acceleration[pr.region_index])

        covs = [self.cache.scaled(params) for params in sets]
        self.coverings[:] = covs
        clipped = any(params.a_max_clipped for params in sets)
        if P == 1:  # no copies: views of the one covering
            D, V, A, B = covs[0].D[None], covs[0].V[None], covs[0].a[None], covs[0].b[None]
        else:
            D = np.stack([c.D for c in covs])
            V, A, B = (np.stack([getattr(c, k) for c in covs]) for k in ("V", "a", "b"))
        terms = barrier_terms(geo.d, geo.v, D, V, A, B)
        rows = cbf_rows(geo, terms, uJ, u_drift, u_a_h, s.gamma)

        active = safe_set_state(geo.d, geo.v, sets).active  # the one "inside S" test
        # Separating faster than the artificial edge v_up: outside the region S describes but
        # not unsafe, so no row (the covering's overhang there would only hold the robot back).
        v_up = np.array([params.v_up for params in sets])
        beyond = active & (geo.v > v_up) & (geo.d > 0.0) & ~geo.degenerate
        enforced = active & ~beyond
        # In contact and already separating: keep the task going, but never push again and
        # leave the contact (the row v_rel(next step) >= v_sep > 0, zcbf.release_speed).
        # In contact and approaching: brake.
        touching = active & (geo.d <= 0.0) & ~geo.degenerate
        separating = touching & (geo.v >= 0.0)
        hazard = enforced & (
            (touching & ~separating) | geo.degenerate | (~terms.inside & (geo.v < 0.0) & ~touching)
        )
        outside = bool(np.any(active & ~terms.inside))
        use_row = enforced & terms.inside & ~hazard & ~touching
        lower = np.where(use_row, rows.lower, INACTIVE)
        phi = rows.phi
        if separating.any():
            phi = np.where(separating[:, None], uJ, rows.phi)
            drift_rel = relative_acceleration(geo, u_drift, u_a_h)
            v_sep = release_speed(geo.d)
            lower = np.where(separating, (v_sep - geo.v) / s.dt - drift_rel, lower)
        common = dict(
            d=geo.d,
            v_rel=geo.v,
            h=terms.h,
            v_max=v_max,
            a_max=a_max,
            active=active,
            inside=terms.inside,
            outside_covering=outside,
            a_max_clipped=clipped,
        )

        if hazard.any() or self._previous_infeasible:
            # Most critical: a hazardous pair first, else the smallest barrier among active.
            score = np.where(hazard, geo.d - 1e9, np.where(enforced, terms.h, np.inf))
            reason = (
                "after an infeasible step"
                if not hazard.any()
                else _hazard_reason(geo, terms.inside, int(np.argmin(score)))
            )
            self._previous_infeasible = False
            return self._brake(int(np.argmin(score)), uJ, lb, ub, False, reason, "skipped", common)

        problem = QpProblem(J_task, problem_base[1], s.lam, phi, lower, lb, ub)
        sol = self._solve(problem)
        infeasible = sol.status != "optimal"
        slack, qddot = sol.slack, sol.x
        status: str = sol.status
        if infeasible:
            relaxed = self._solve(problem, relaxed=True)
            self._previous_infeasible = True
            status = f"{sol.status}/relaxed {relaxed.status}"
            if relaxed.status != "optimal":
                worst = int(np.argmin(np.where(enforced, terms.h, np.inf)))
                return self._brake(worst, uJ, lb, ub, True, "relaxed QP failed", status, common)
            qddot, slack = relaxed.x, relaxed.slack
        qddot = np.clip(qddot, lb, ub)
        if s.discrete_guard:
            exit_pair = _predicted_exit(geo, uJ, u_drift, u_a_h, qddot, sets, enforced, s.dt)
            if exit_pair >= 0:
                return self._brake(
                    exit_pair, uJ, lb, ub, infeasible, "predicted to leave S", status, common
                )
        return FilterResult(
            qddot=qddot,
            slack=slack,
            fallback=False,
            fallback_pair=-1,
            fallback_reason="",
            infeasible=infeasible,
            status=status,
            **common,  # type: ignore[arg-type]
        )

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
        common: dict[str, object],
    ) -> FilterResult:
        """Maximum braking within the boxes along every pair at risk (``brake_acceleration``):
        ``pair`` (the one that triggered it) and every other active pair that is approaching
        or in contact (docs/method.md section 6)."""
        d = np.asarray(common["d"], dtype=np.float64)
        v = np.asarray(common["v_rel"], dtype=np.float64)
        active = np.asarray(common["active"], dtype=np.bool_)
        at_risk = active & ((v < 0.0) | (d <= 0.0))
        at_risk[pair] = True
        return FilterResult(
            qddot=brake_acceleration(uJ, d, at_risk, self._last_qdot, lb, ub, self.settings.dt),
            slack=np.zeros(uJ.shape[0]),
            fallback=True,
            fallback_pair=pair,
            fallback_reason=reason,
            infeasible=infeasible,
            status=status,
            **common,  # type: ignore[arg-type]
        )

    def pair_bounds(
        self,
        kin: PointKinematics,
        qdot: FloatArray,
        human_position: FloatArray,
        human_velocity: FloatArray,
        *,
        true_radius: bool = False,
    ) -> PairBounds:
        """Geometry and the bounds along u_s of every pair (eqs. 7-13).

        Returns ``PairBounds`` (geometry, u_s^T J (P, n), u_s . Jdot qdot (P,) m/s^2, v_max
        (P,) m/s, a_max (P,) m/s^2). Used for control (estimated human, radii with the sensing
        margin) and for checks (true human, ``true_radius``).
        """
        if self._fast is not None:
            return PairBounds(
                *self._fast.pair_bounds(kin, qdot, human_position, human_velocity, true_radius)
            )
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

    def _solve_only(
        self, base: tuple[FloatArray, FloatArray], lb: FloatArray, ub: FloatArray
    ) -> FilterResult:
        n = lb.shape[0]
        problem = QpProblem(
            base[0], base[1], self.settings.lam, np.zeros((0, n)), np.zeros(0), lb, ub
        )
        sol = self._solve(problem)
        qddot = np.clip(sol.x, lb, ub) if sol.status == "optimal" else np.clip(np.zeros(n), lb, ub)
        zeros = np.zeros(0)
        return FilterResult(
            qddot=qddot,
            d=zeros,
            v_rel=zeros,
            h=zeros,
            v_max=zeros,
            a_max=zeros,
            active=np.zeros(0, dtype=bool),
            inside=np.zeros(0, dtype=bool),
            slack=zeros,
            fallback=False,
            fallback_pair=-1,
            fallback_reason="",
            infeasible=sol.status != "optimal",
            outside_covering=False,
            a_max_clipped=False,
            status=sol.status,
        )


def _hazard_reason(geo: PairGeometry, inside: NDArray[np.bool_], p: int) -> str:
    if geo.degenerate[p]:
        return "coincident centres"
    if geo.d[p] <= 0.0:
        return "contact"
    return "outside the covering while approaching"


def _predicted_exit(
    geo: PairGeometry,
    uJ: FloatArray,
    u_drift: FloatArray,
    u_a_h: FloatArray,
    qddot: FloatArray,
    sets: list[SafeSetParams],
    active: NDArray[np.bool_],
    dt: float,
) -> int:
    """The first active pair whose state one step ahead under ``qddot`` leaves the true S
    (v < -B(d), or contact faster than v_PFL), or -1.

    The ZCBF guarantee is continuous-time; at 2 ms steps next to the person (braking
    distances of 2-4 cm) one step can cross the braking curve. This look-ahead turns that
    step into maximum braking instead (semi-implicit Euler, as the plant)."""
    accel = relative_acceleration(geo, uJ @ qddot + u_drift, u_a_h)
    v_next = geo.v + accel * dt
    d_next = geo.d + v_next * dt
    for p in np.flatnonzero(active):
        if v_next[p] < -_bound(sets[p], float(d_next[p])):
            return int(p)
    return -1


def _bound(p: SafeSetParams, d: float) -> float:
    """B(d) of ``isocert.safety.safeset.braking_bound`` for one distance, in plain floats."""
    d = max(d, 0.0)
    if p.braking == "paper":
        c = p.v_star + math.sqrt(2.0 * p.a_max * d)
    else:
        c = math.sqrt(p.v_star * p.v_star + 2.0 * p.a_max * d)
    return max(p.v_pfl, min(p.v_cap, c))
