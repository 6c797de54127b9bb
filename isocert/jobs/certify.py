"""Sampled ZCBF-feasibility certificate of a cell (docs/method.md section 8, items 1 and 3), and
the closed-loop certificate that decides (``isocert.jobs.certify_brake``, ``certify_closed``).

Item 3: for configurations (q, qdot) the robot visits on its nominal task, and for human
states near the boundary of each pair's covering, does some admissible qddot satisfy the
ZCBF row  phi qddot >= -beta - gamma h  within the filter's boxes lb <= qddot <= ub?

- Configurations: the nominal kinematic loop with nobody in the cell (``nominal_configurations``),
  or any run's log (``configurations_from_log``), sampled evenly in time.
- States, per configuration and pair: a direction u_s uniform on the sphere fixes the bounds
  v_max, a_max (eqs. 12, 13, as the filter computes them) and so the scaled covering; a
  distance d is drawn uniformly in (0, min(d_max, max_distance_m)] and the union's lowest
  (approaching) or highest point at that d, which lies on some ellipse's boundary, is shrunk
  toward that ellipse's centre by a factor in ``scales`` (so inside the covering). It is
  realised by the human point at x_e - (d + r) u_s, moving with the relative velocity
  v u_s + a random tangential part (its centripetal term enters beta); the human's own
  acceleration is ``human_acceleration_m_s2`` along u_s, with the sign that hurts the row.
- One row: the best achievable value over the box is closed-form,
  max phi qddot = sum_j max(phi_j lb_j, phi_j ub_j); margin = that - (-beta - gamma h) [1/s].
- Several rows (other control points near the same region, as the filter would enforce them
  at that state): the LP  max t  s.t.  phi_k qddot - t >= lower_k,  lb <= qddot <= ub
  (SciPy HiGHS); its optimum is the margin. A state where another pair of the region is a
  hazard (outside its covering while approaching, or touching) is a fallback state: the
  filter brakes there and solves no QP; it is counted apart.
- Exactly the rows the filter enforces are checked: a state separating faster than its safe
  set's artificial edge v_up (where the covering overhangs S) gets no row in the filter, so it
  is counted apart (``not_enforced``) and is left out of the infeasible count and fraction.
- Item 1: every distinct normalised covering used is checked against the real edges of its
  (rounded) shape, and the SI covering of the first state that used it against its own S.

The samples are seeded (``seed``); the same call gives the same certificate.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog

from isocert.errors import ModelError
from isocert.jobs.certify_brake import Criterion, HumanBound, human_bound
from isocert.jobs.certify_closed import ClosedLoop, closed_loop
from isocert.model.build import Cell
from isocert.safety.covering import (
    Covering,
    CoveringCache,
    Key,
    Shape,
    coverage,
    make_covering,
    outside_points,
    params_key,
)
from isocert.safety.filter import SafetyFilter
from isocert.safety.safeset import SafeSetParams, braking_bound
from isocert.safety.zcbf import PairGeometry, barrier_terms, cbf_rows
from isocert.sim.loop import SETTLE_S, HumanTrack, RunLog, run
from isocert.sim.plan import RunPlan

FloatArray = NDArray[np.float64]

#: Where the regions not under test are put [m]: beyond every d_max, so their pairs are idle.
FAR_M = 1.0e3
#: Draws of a boundary point per state before the state is skipped.
DRAWS = 16
#: Edges of S a state can be nearest to: the real ones (contact wall d = 0, braking curve
#: v = -B(d)) and the artificial ones (v = v_up, d = d_max).
EDGES = ("contact", "braking", "v_up", "d_max")


@dataclass(frozen=True)
class Configurations:
    """Robot states to certify: times t_s (C,) s, q (C, n) rad, qdot (C, n) rad/s."""

    t_s: FloatArray
    q: FloatArray
    qdot: FloatArray
    source: str

    def __post_init__(self) -> None:
        C = self.t_s.shape[0]
        if C == 0 or self.q.shape[0] != C or self.qdot.shape != self.q.shape:
            raise ModelError(
                f"configurations: need C >= 1 states with t (C,), q and qdot (C, n); got "
                f"{self.t_s.shape}, {self.q.shape}, {self.qdot.shape}"
            )
        for name in ("t_s", "q", "qdot"):
            arr = np.array(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(arr)):
                raise ModelError(f"configurations: {name} contains NaN or inf")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


def configurations_from_log(log: RunLog, count: int, source: str) -> Configurations:
    """``count`` states of a run's log, evenly spaced in time (all if it has fewer)."""
    if count < 1:
        raise ModelError(f"configurations: count = {count}; pass count >= 1")
    if log.steps < 1:
        raise ModelError(f"configurations: the run {source!r} logged no step")
    idx = np.unique(np.linspace(0, log.steps - 1, min(count, log.steps)).round().astype(int))
    return Configurations(log.t[idx], log.q[idx], log.qdot[idx], source)


def nominal_configurations(
    cell: Cell,
    count: int = 40,
    *,
    solver: str = "daqp",
    cache: CoveringCache | None = None,
    plan: RunPlan | None = None,
) -> Configurations:
    """``count`` states of the nominal task, run in the kinematic loop with nobody in the cell
    (every region far away, the filter disabled): the configurations the task visits.
    ``plan``: the cell's run plan (else built here, with ``cache``)."""
    rp = plan if plan is not None else RunPlan.from_cell(cell, cache=cache)
    steps = int(np.ceil((rp.reference.duration_s + SETTLE_S + 1.0) / rp.dt))
    R = len(cell.regions)
    far = np.full((steps, R, 3), FAR_M)
    zeros = np.zeros((steps, R, 3))
    track = HumanTrack(far, zeros, far, zeros, zeros)
    safety = rp.make_filter(1.0, enabled=False, solver=solver)
    log = run(rp.run_spec("nominal", steps), safety, track, rp.kinematic_plant())
    return configurations_from_log(log, count, "nominal task, nobody in the cell")


@dataclass(frozen=True)
class StateSamples:
    """Every sampled state (M of them; G gammas), read-only arrays.

    Attributes:
        config: index into the configurations (M,).
        pair: the pair whose covering boundary the state was drawn near (M,).
        d, v_rel: the state (M,) in m and m/s; h: its barrier (M,).
        scale: the ellipse-boundary shrink factor it was drawn with (M,).
        v_max, a_max: the pair's bounds along u_s (M,) m/s, m/s^2 (a_max before clipping).
        human_position, human_velocity: the realised region point (M, 3) m, m/s.
        u_a_h: the human's acceleration along u_s (M,) m/s^2.
        achievable: max over the box of phi qddot of the pair's own row (M,) 1/s.
        required: -beta - gamma h (M, G) 1/s.
        margin: achievable - required (M, G) 1/s; < 0 is infeasible.
        rows: rows the filter enforces at the state (M,) (the pair's own plus others).
        joint_margin: LP margin with all those rows (M, G) 1/s (= margin for one row;
            0 for fallback states, which solve no QP).
        fallback: another pair of the region is a hazard: the filter brakes (M,) bool.
        enforced: the filter enforces the pair's own row, i.e. v_rel <= v_up (M,) bool.
        edge: index into ``EDGES`` of the edge of S nearest the state (M,), in the
            normalised plane (d / d_b, v / w) of ``isocert.safety.covering``.
    """

    config: NDArray[np.intp]
    pair: NDArray[np.intp]
    d: FloatArray
    v_rel: FloatArray
    h: FloatArray
    scale: FloatArray
    v_max: FloatArray
    a_max: FloatArray
    human_position: FloatArray
    human_velocity: FloatArray
    u_a_h: FloatArray
    achievable: FloatArray
    required: FloatArray
    margin: FloatArray
    rows: NDArray[np.intp]
    joint_margin: FloatArray
    fallback: NDArray[np.bool_]
    enforced: NDArray[np.bool_]
    edge: NDArray[np.intp]

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            arr = np.array(getattr(self, name))
            if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
                raise ModelError(f"certificate: {name} contains NaN or inf (a bug)")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


@dataclass(frozen=True)
class WorstCase:
    """One of the least feasible states of a pair at one gamma (SI units)."""

    margin_per_s: float
    achievable_per_s: float
    required_per_s: float
    t_s: float
    q: tuple[float, ...]
    qdot: tuple[float, ...]
    d_m: float
    v_rel_m_s: float
    h: float
    nearest_edge: str
    v_max_m_s: float
    a_max_m_s2: float
    human_position_m: tuple[float, float, float]
    human_velocity_m_s: tuple[float, float, float]
    rows: int

    def to_json(self) -> dict[str, Any]:
        return dict(vars(self))


@dataclass(frozen=True)
class PairResult:
    """Feasibility of one pair's row at one gamma over its sampled states."""

    pair: str
    gamma: float
    states: int
    skipped: int  # draws with no boundary arc within 0 < d <= min(d_max, max_distance_m)
    infeasible: int
    min_margin_per_s: float
    multi_row_states: int
    joint_infeasible: int
    fallback_states: int
    not_enforced: int  # states with v_rel > v_up: the filter enforces no row there
    by_edge: tuple[tuple[str, int, int], ...]  # (edge, states, infeasible) per EDGES entry
    worst: tuple[WorstCase, ...]

    @property
    def enforced_states(self) -> int:
        return self.states - self.not_enforced

    @property
    def fraction_infeasible(self) -> float:
        """Infeasible share of the states whose row the filter enforces."""
        n = self.enforced_states
        return self.infeasible / n if n else 0.0

    def to_json(self) -> dict[str, Any]:
        return {
            "pair": self.pair,
            "gamma": self.gamma,
            "states": self.states,
            "not_enforced": self.not_enforced,
            "skipped_draws": self.skipped,
            "infeasible": self.infeasible,
            "fraction_infeasible": self.fraction_infeasible,
            "min_margin_per_s": self.min_margin_per_s,
            "joint": {
                "multi_row_states": self.multi_row_states,
                "infeasible": self.joint_infeasible,
                "fallback_states": self.fallback_states,
            },
            "by_nearest_edge": {e: {"states": n, "infeasible": k} for e, n, k in self.by_edge},
            "worst": [w.to_json() for w in self.worst],
        }


@dataclass(frozen=True)
class CoveringCheck:
    """Inner-approximation check of one normalised covering (cache key) used by the states.

    ``outside_normalised`` counts boundary samples outside the real edges of the key's
    rounded shape (which contains every S the key serves); ``outside_si`` and
    ``coverage_si`` are those of the SI covering of the first state that used it."""

    key: Key
    uses: int  # (state, pair) evaluations that used it
    outside_normalised: int
    coverage: float
    outside_si: int
    coverage_si: float

    def to_json(self) -> dict[str, Any]:
        return {
            "key": list(self.key),
            "uses": self.uses,
            "outside_points_normalised": self.outside_normalised,
            "coverage": self.coverage,
            "outside_points_si": self.outside_si,
            "coverage_si": self.coverage_si,
        }


@dataclass(frozen=True)
class CertifySettings:
    """How the states were sampled (SI units)."""

    samples: int  # states per configuration and pair
    seed: int
    scales: tuple[float, float]  # ellipse-boundary shrink factors, sampled uniformly
    tangential_speed_m_s: float  # upper end of the tangential relative speed, sampled uniformly
    max_distance_m: float  # states farther from the robot point are not drawn
    human_acceleration_m_s2: float  # along u_s, with the sign that hurts the row
    gammas: tuple[float, ...]
    boundary_samples: int  # per ellipse, for outside_points
    coverage_columns: int
    worst: int  # worst cases kept per pair and gamma


@dataclass(frozen=True)
class Certificate:
    """The sampled feasibility certificate of a cell (``certify``)."""

    cell: str
    path: str
    pairs: tuple[str, ...]
    settings: CertifySettings
    configurations: Configurations
    states: StateSamples
    results: tuple[PairResult, ...]
    coverings: tuple[CoveringCheck, ...]
    closed_loop: ClosedLoop | None = None

    @property
    def infeasible(self) -> int:
        return sum(r.infeasible for r in self.results)

    @property
    def not_enforced(self) -> int:
        """Sampled states (not per gamma) separating faster than v_up: no row enforced."""
        return int(np.count_nonzero(~self.states.enforced))

    @property
    def fraction_infeasible(self) -> float:
        """Infeasible share of the (state, gamma) checks whose row the filter enforces."""
        total = sum(r.enforced_states for r in self.results)
        return self.infeasible / total if total else 0.0

    @property
    def outside_points(self) -> int:
        return sum(c.outside_normalised + c.outside_si for c in self.coverings)

    @property
    def zcbf_passed(self) -> bool:
        """ZCBF-only: no sampled state without an admissible qddot."""
        joint = sum(r.joint_infeasible for r in self.results)
        return self.infeasible == 0 and joint == 0

    @property
    def passed(self) -> bool:
        """No covering outside S, and the closed loop (QP or brake) certifies every sampled
        state at the human bound; without a closed-loop part, the ZCBF-only rule."""
        if self.outside_points:
            return False
        if self.closed_loop is not None:
            return self.closed_loop.passed
        return self.zcbf_passed

    def to_json(self) -> dict[str, Any]:
        s = self.settings
        cov = [c.coverage for c in self.coverings]
        return {
            "cell": self.cell,
            "path": self.path,
            "passed": self.passed,
            "pairs": list(self.pairs),
            "settings": {
                "samples_per_configuration_and_pair": s.samples,
                "seed": s.seed,
                "ellipse_scales": list(s.scales),
                "tangential_speed_max_m_s": s.tangential_speed_m_s,
                "max_distance_m": s.max_distance_m,
                "human_acceleration_m_s2": s.human_acceleration_m_s2,
                "gammas": list(s.gammas),
                "boundary_samples_per_ellipse": s.boundary_samples,
                "coverage_columns": s.coverage_columns,
            },
            "configurations": {
                "source": self.configurations.source,
                "count": int(self.configurations.t_s.shape[0]),
                "t_s": self.configurations.t_s.tolist(),
            },
            "closed_loop": None if self.closed_loop is None else self.closed_loop.to_json(),
            "zcbf_feasibility": {
                "what": "ZCBF-only: the QP row alone, without the fallback brake",
                "passed": self.zcbf_passed,
                "states": int(self.states.d.shape[0]),
                "not_enforced": self.not_enforced,
                "infeasible": self.infeasible,
                "fraction_infeasible": self.fraction_infeasible,
            },
            "states": int(self.states.d.shape[0]),
            "not_enforced": self.not_enforced,
            "infeasible": self.infeasible,
            "fraction_infeasible": self.fraction_infeasible,
            "results": [r.to_json() for r in self.results],
            "coverings": {
                "checked": len(self.coverings),
                "outside_points": self.outside_points,
                "min_coverage": min(cov) if cov else None,
                "checks": [c.to_json() for c in self.coverings],
            },
        }


def certify(
    cell: Cell,
    *,
    configurations: Configurations | int = 40,
    samples: int = 100,
    seed: int = 0,
    gammas: tuple[float, ...] | None = None,
    scales: tuple[float, float] = (0.95, 0.999),
    tangential_speed_m_s: float = 0.5,
    max_distance_m: float = 2.0,
    human_acceleration_m_s2: float = 0.0,
    boundary_samples: int = 4096,
    coverage_columns: int = 2000,
    worst: int = 5,
    solver: str = "daqp",
    cache: CoveringCache | None = None,
    bound: HumanBound | None = None,
    closed_loop_samples: int = 30,
    criterion: Criterion = "contact",
    horizon_s: float = 1.0,
    plan: RunPlan | None = None,
) -> Certificate:
    """Sample the ZCBF-feasibility check of ``cell`` (module docstring) and the closed-loop
    certificate (``isocert.jobs.certify_brake``).

    Args:
        configurations: the robot states, or how many to take from the nominal task.
        samples: human states per configuration and pair.
        gammas: 1/s; default the cell's ``safety.gamma``.
        scales: (low, high) shrink factors of the ellipse boundaries, 0 < low <= high < 1.
        tangential_speed_m_s: tangential relative speeds are uniform in [0, this].
        max_distance_m: states with d beyond this are not drawn [m] (a clipped a_max makes
            d_max huge: S then reaches far outside any cell).
        human_acceleration_m_s2: the human's acceleration along u_s (>= 0).
        boundary_samples, coverage_columns: resolution of the covering checks.
        worst: worst cases kept per pair and gamma.
        bound: the admissible human motion; default the cell's ``human.max_speed`` and
            ``human.max_acceleration``.
        closed_loop_samples: closed-loop states per configuration and pair (0: none).
        criterion: of the brake's forward run: ``contact`` (no contact faster than v_PFL)
            or ``safe_set`` (also never across the braking curve).
        horizon_s: longest forward run of the brake [s]; still active then: uncertified.
        plan: the cell's run plan (else built here, with ``cache``).
    """
    lo, hi = scales
    if not (0.0 < lo <= hi < 1.0):
        raise ModelError(f"certify: scales = {scales}; need 0 < low <= high < 1 (inside)")
    if closed_loop_samples < 0:
        raise ModelError(f"certify: closed_loop_samples = {closed_loop_samples}; pass >= 0")
    if samples < 1 or worst < 0:
        raise ModelError(f"certify: samples = {samples}, worst = {worst}; need >= 1 and >= 0")
    finite = all(
        np.isfinite(x) for x in (tangential_speed_m_s, human_acceleration_m_s2, max_distance_m)
    )
    if not (finite and tangential_speed_m_s >= 0.0 and human_acceleration_m_s2 >= 0.0):
        raise ModelError(
            f"certify: tangential speed {tangential_speed_m_s} m/s and human acceleration "
            f"{human_acceleration_m_s2} m/s^2 must be finite and >= 0"
        )
    if not (finite and max_distance_m > 0.0):
        raise ModelError(f"certify: max_distance_m = {max_distance_m} m; pass a distance > 0")
    gammas = tuple(float(g) for g in (gammas or cell.spec.safety.gamma))
    rp = plan if plan is not None else RunPlan.from_cell(cell, cache=cache)
    cache = rp.cache
    if isinstance(configurations, int):
        configurations = nominal_configurations(cell, configurations, solver=solver, plan=rp)
    if configurations.q.shape[1] != cell.robot.n:
        raise ModelError(
            f"certify: configurations have {configurations.q.shape[1]} joints, the robot "
            f"{cell.robot.n}"
        )
    settings = CertifySettings(
        samples=samples,
        seed=seed,
        scales=(float(lo), float(hi)),
        tangential_speed_m_s=float(tangential_speed_m_s),
        max_distance_m=float(max_distance_m),
        human_acceleration_m_s2=float(human_acceleration_m_s2),
        gammas=gammas,
        boundary_samples=boundary_samples,
        coverage_columns=coverage_columns,
        worst=worst,
    )
    safety = rp.make_filter(gammas[0], enabled=True, solver=solver)
    sampler = _Sampler(cell, safety, settings, np.random.default_rng(seed))
    for c in range(configurations.t_s.shape[0]):
        sampler.configuration(c, configurations.q[c], configurations.qdot[c])
    states = sampler.states()
    results = tuple(
        _pair_result(name, p, g, gi, states, int(sampler.skipped[p]), configurations, worst)
        for p, name in enumerate(cell.pair_names)
        for gi, g in enumerate(gammas)
    )
    checks = tuple(
        _check_covering(key, count, params, cache, boundary_samples, coverage_columns)
        for key, (count, params) in sorted(sampler.keys.items(), key=lambda kv: kv[0][2:])
    )
    loop = None
    if closed_loop_samples > 0:
        loop = closed_loop(
            cell,
            safety,
            configurations.t_s,
            configurations.q,
            configurations.qdot,
            bound=bound or human_bound(cell),
            samples=closed_loop_samples,
            gammas=gammas,
            seed=seed,
            horizon_s=horizon_s,
            criterion=criterion,
            worst=worst,
        )
    return Certificate(
        cell=cell.spec.name,
        path=str(cell.path),
        pairs=cell.pair_names,
        settings=settings,
        configurations=configurations,
        states=states,
        results=results,
        coverings=checks,
        closed_loop=loop,
    )


class _Sampler:
    """Draws and evaluates the states of one certificate (accumulates rows of StateSamples)."""

    def __init__(
        self,
        cell: Cell,
        safety: SafetyFilter,
        settings: CertifySettings,
        rng: np.random.Generator,
    ) -> None:
        self.cell, self.safety, self.s, self.rng = cell, safety, settings, rng
        self.frame_ids = tuple(c.frame_id for c in cell.control_points)
        self.R = len(cell.regions)
        self.gammas = np.array(settings.gammas)
        self.keys: dict[Key, tuple[int, SafeSetParams]] = {}
        self.skipped = np.zeros(len(safety.pairs.radius), dtype=int)
        self.rows: dict[str, list[Any]] = {k: [] for k in StateSamples.__dataclass_fields__}

    def configuration(self, c: int, q: FloatArray, qdot: FloatArray) -> None:
        kin = self.cell.robot.point_kinematics(q, qdot, self.frame_ids)
        lb, ub = self.safety.boxes(q, qdot)
        pr = self.safety.pairs
        for p in range(len(pr.radius)):
            for _ in range(self.s.samples):
                self._state(c, p, kin, qdot, lb, ub)

    def _humans(self, r: int, x_h: FloatArray, v_h: FloatArray) -> tuple[FloatArray, FloatArray]:
        pos = np.full((self.R, 3), FAR_M)
        vel = np.zeros((self.R, 3))
        pos[r], vel[r] = x_h, v_h
        return pos, vel

    def _covering(
        self, p: int, v_max: float, a_max: float, *, record: bool = True
    ) -> tuple[SafeSetParams, Covering]:
        """The pair's safe set and scaled covering; ``record`` counts it among those used."""
        params = self.safety.safe_set(p, v_max, a_max)
        if record:
            key = params_key(params, self.safety.cache.n)
            count, first = self.keys.get(key, (0, params))
            self.keys[key] = (count + 1, first)
        return params, self.safety.cache.scaled(params)

    def _state(
        self, c: int, p: int, kin: Any, qdot: FloatArray, lb: FloatArray, ub: FloatArray
    ) -> None:
        rng, pr = self.rng, self.safety.pairs
        ci, r = int(pr.point_index[p]), int(pr.region_index[p])
        x_e, v_e = kin.position[ci], kin.velocity[ci]
        u = rng.normal(size=3)
        u /= max(float(np.linalg.norm(u)), 1e-12)
        # The bounds depend on u_s and qdot only: place the point 1 m away to read them.
        pos, vel = self._humans(r, x_e - u, v_e)
        _, _, _, v_max, a_max = self.safety.pair_bounds(kin, qdot, pos, vel)
        params, cov = self._covering(p, float(v_max[p]), float(a_max[p]), record=False)
        d_top = min(params.d_max, self.s.max_distance_m)
        picked = _boundary_state(cov, d_top, params.v_up, self.s.scales, rng)
        if picked is None:  # no arc of the union's boundary inside 0 < d <= d_top
            self.skipped[p] += 1
            return
        d, v, scale = picked
        tangent = np.cross(u, rng.normal(size=3))
        tangent *= rng.uniform(0.0, self.s.tangential_speed_m_s) / max(
            float(np.linalg.norm(tangent)), 1e-12
        )
        x_h = x_e - (d + float(pr.radius[p])) * u
        v_h = v_e - (v * u + tangent)
        pos, vel = self._humans(r, x_h, v_h)
        geo, uJ, u_drift, v_max, a_max = self.safety.pair_bounds(kin, qdot, pos, vel)
        mine = np.flatnonzero(pr.region_index == r)  # the pairs of this region, p among them
        D, V, A, B = (np.empty((mine.size, cov.n)) for _ in range(4))
        d_max, v_up = np.empty(mine.size), np.empty(mine.size)
        for k, pk in enumerate(mine):
            pk_params, pk_cov = self._covering(int(pk), float(v_max[pk]), float(a_max[pk]))
            D[k], V[k], A[k], B[k] = pk_cov.D, pk_cov.V, pk_cov.a, pk_cov.b
            d_max[k], v_up[k] = pk_params.d_max, pk_params.v_up
        terms = barrier_terms(geo.d[mine], geo.v[mine], D, V, A, B)
        own = int(np.flatnonzero(mine == p)[0])
        sub = _subset(geo, mine)
        # One acceleration of the region, along the own pair's u_s with the sign of its w_v
        # (that lowers its beta: the worst case for its row); the other rows see its component.
        a_h = float(np.sign(terms.w_v[own])) * self.s.human_acceleration_m_s2 * sub.u_s[own]
        u_a_h = sub.u_s @ a_h
        rows = cbf_rows(sub, terms, uJ[mine], u_drift[mine], u_a_h, 0.0)
        required = rows.lower[:, None] - self.gammas[None, :] * rows.h[:, None]  # (k, G)
        achievable = np.maximum(rows.phi * lb, rows.phi * ub).sum(axis=1)  # (k,)
        margin = achievable[own] - required[own]
        # As the filter: no row for a pair separating faster than its v_up (not in contact).
        beyond = (sub.v > v_up) & (sub.d > 0.0) & ~sub.degenerate
        active = (sub.d <= d_max) & ~beyond
        touching = active & (sub.d <= 0.0) & ~sub.degenerate
        hazard = active & (sub.degenerate | touching | (~terms.inside & (sub.v < 0.0)))
        used = active & terms.inside & ~hazard & ~touching
        enforced = not bool(beyond[own])
        used[own] = enforced
        fallback = bool(np.any(hazard))
        if fallback:
            joint = np.zeros_like(margin)
        elif not enforced:
            joint = margin
        elif used.sum() > 1:
            joint = np.array(
                [
                    _lp_margin(rows.phi[used], required[used, g], lb, ub)
                    for g in range(self.gammas.shape[0])
                ]
            )
        else:
            joint = margin
        out = self.rows
        for name, value in (
            ("config", c), ("pair", p), ("d", sub.d[own]), ("v_rel", sub.v[own]),
            ("h", terms.h[own]), ("scale", scale), ("v_max", v_max[p]), ("a_max", a_max[p]),
            ("human_position", x_h), ("human_velocity", v_h), ("u_a_h", u_a_h[own]),
            ("achievable", achievable[own]), ("required", required[own]), ("margin", margin),
            ("rows", int(used.sum())), ("joint_margin", joint), ("fallback", fallback),
            ("enforced", enforced),
            ("edge", _nearest_edge(float(sub.d[own]), float(sub.v[own]), params)),
        ):  # fmt: skip
            out[name].append(value)

    def states(self) -> StateSamples:
        G_ = len(self.gammas)
        empty_shapes: dict[str, tuple[int, ...]] = {
            "human_position": (0, 3),
            "human_velocity": (0, 3),
            "required": (0, G_),
            "margin": (0, G_),
            "joint_margin": (0, G_),
        }
        kinds = {
            "config": np.intp,
            "pair": np.intp,
            "rows": np.intp,
            "edge": np.intp,
            "fallback": np.bool_,
            "enforced": np.bool_,
        }
        arrays: dict[str, NDArray[Any]] = {}
        for name, values in self.rows.items():
            dtype = kinds.get(name, np.float64)
            if values:
                arrays[name] = np.array(values, dtype=dtype)
            else:
                arrays[name] = np.zeros(empty_shapes.get(name, (0,)), dtype=dtype)
        return StateSamples(**arrays)


def _nearest_edge(d: float, v: float, p: SafeSetParams) -> int:
    """Index into EDGES of the edge of S nearest (d, v), in normalised units."""
    db, w = p.d_brake, p.v_norm
    bound = float(braking_bound(np.array([max(d, 0.0)]), p)[0])
    gaps = (d / db, (v + bound) / w, (p.v_up - v) / w, (p.d_max - d) / db)
    return int(np.argmin(gaps))


def _subset(geo: PairGeometry, idx: NDArray[np.intp]) -> PairGeometry:
    return PairGeometry(
        geo.d[idx], geo.v[idx], geo.rho[idx], geo.u_s[idx], geo.dv[idx], geo.degenerate[idx]
    )


def _boundary_state(
    cov: Covering,
    d_top: float,
    v_up: float,
    scales: tuple[float, float],
    rng: np.random.Generator,
) -> tuple[float, float, float] | None:
    """(d, v, scale): a point near the union's boundary, with 0 < d <= d_top [m] and
    v <= v_up [m/s] (the filter enforces no row above v_up: such draws are redrawn).

    A distance is drawn uniformly over the covering's extent (up to d_top); on that column the
    union's lowest (approaching side) or highest point, with equal odds, lies on some ellipse
    i; the point is moved toward i's centre by a factor ``scale`` drawn from ``scales``. None
    when no draw lands inside 0 < d <= d_top."""
    lo = max(float(np.min(cov.D - cov.a)), 0.0)
    hi = min(float(np.max(cov.D + cov.a)), d_top)
    if not hi > lo:
        return None
    for _ in range(DRAWS):
        d = float(rng.uniform(lo, hi))
        x = (d - cov.D) / cov.a
        member = np.abs(x) < 1.0
        lower = bool(rng.random() < 0.5)
        scale = float(rng.uniform(scales[0], scales[1]))
        if not member.any():
            continue
        half = np.where(member, cov.b * np.sqrt(np.maximum(1.0 - x * x, 0.0)), 0.0)
        if lower:
            i = int(np.argmin(np.where(member, cov.V - half, np.inf)))
            v_edge = float(cov.V[i] - half[i])
        else:
            i = int(np.argmax(np.where(member, cov.V + half, -np.inf)))
            v_edge = float(cov.V[i] + half[i])
        d_s = float(cov.D[i] + scale * (d - cov.D[i]))
        v_s = float(cov.V[i] + scale * (v_edge - cov.V[i]))
        if 0.0 < d_s <= d_top and v_s <= v_up:
            return d_s, v_s, scale
    return None


def _lp_margin(phi: FloatArray, required: FloatArray, lb: FloatArray, ub: FloatArray) -> float:
    """max_{lb <= x <= ub} min_k (phi_k x - required_k) [1/s], by an LP (SciPy HiGHS)."""
    m, n = phi.shape
    cost = np.zeros(n + 1)
    cost[-1] = -1.0  # maximise t
    A = np.hstack([-phi, np.ones((m, 1))])  # t - phi_k x <= -required_k
    bounds = [(float(lo), float(up)) for lo, up in zip(lb, ub, strict=True)] + [(None, None)]
    sol = linprog(cost, A_ub=A, b_ub=-required, bounds=bounds, method="highs")
    if sol.status != 0 or not np.isfinite(sol.fun):
        raise ModelError(f"certify: the feasibility LP failed ({sol.message}); rows {m}, n {n}")
    return float(-sol.fun)


def _pair_result(
    name: str,
    p: int,
    gamma: float,
    g: int,
    st: StateSamples,
    skipped: int,
    conf: Configurations,
    worst: int,
) -> PairResult:
    every = np.flatnonzero(st.pair == p)
    idx = every[st.enforced[every]]  # the states whose row the filter enforces
    margin = st.margin[idx, g]
    joint = st.joint_margin[idx, g]
    fallback = st.fallback[idx]
    multi = (st.rows[idx] > 1) & ~fallback
    order = idx[np.argsort(margin, kind="stable")[:worst]]
    cases = tuple(_worst_case(st, conf, int(k), g) for k in order)
    return PairResult(
        pair=name,
        gamma=gamma,
        states=int(every.size),
        skipped=skipped,
        infeasible=int(np.count_nonzero(margin < 0.0)),
        min_margin_per_s=float(margin.min()) if idx.size else 0.0,
        multi_row_states=int(np.count_nonzero(multi)),
        joint_infeasible=int(np.count_nonzero(multi & (joint < 0.0))),
        fallback_states=int(np.count_nonzero(fallback)),
        not_enforced=int(every.size - idx.size),
        by_edge=tuple(
            (
                e,
                int(np.count_nonzero(st.edge[every] == j)),
                int(np.count_nonzero((st.edge[idx] == j) & (margin < 0.0))),
            )
            for j, e in enumerate(EDGES)
        ),
        worst=cases,
    )


def _worst_case(st: StateSamples, conf: Configurations, k: int, g: int) -> WorstCase:
    c = int(st.config[k])
    hp, hv = st.human_position[k], st.human_velocity[k]
    return WorstCase(
        margin_per_s=float(st.margin[k, g]),
        achievable_per_s=float(st.achievable[k]),
        required_per_s=float(st.required[k, g]),
        t_s=float(conf.t_s[c]),
        q=tuple(float(x) for x in conf.q[c]),
        qdot=tuple(float(x) for x in conf.qdot[c]),
        d_m=float(st.d[k]),
        v_rel_m_s=float(st.v_rel[k]),
        h=float(st.h[k]),
        nearest_edge=EDGES[int(st.edge[k])],
        v_max_m_s=float(st.v_max[k]),
        a_max_m_s2=float(st.a_max[k]),
        human_position_m=(float(hp[0]), float(hp[1]), float(hp[2])),
        human_velocity_m_s=(float(hv[0]), float(hv[1]), float(hv[2])),
        rows=int(st.rows[k]),
    )


def _check_covering(
    key: Key,
    count: int,
    params: SafeSetParams,
    cache: CoveringCache,
    boundary_samples: int,
    columns: int,
) -> CoveringCheck:
    nc = cache.normalised(params)
    normalised = make_covering(nc.D, nc.V, nc.a, nc.b)
    shape = Shape.from_key(key).params()
    si = cache.scaled(params)
    return CoveringCheck(
        key=key,
        uses=count,
        outside_normalised=outside_points(normalised, shape, boundary_samples),
        coverage=coverage(normalised, shape, columns),
        outside_si=outside_points(si, params, boundary_samples),
        coverage_si=coverage(si, params, columns),
    )
