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

The samples are seeded (``seed``); the same call gives the same certificate. The result types
are in ``isocert.jobs.certify_results``, the state sampler in ``isocert.jobs.certify_sampler``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError
from isocert.jobs.certify_brake import Criterion, HumanBound, human_bound
from isocert.jobs.certify_closed import closed_loop
from isocert.jobs.certify_results import (
    EDGES,
    Certificate,
    CertifySettings,
    Configurations,
    CoveringCheck,
    PairResult,
    StateSamples,
    WorstCase,
)
from isocert.jobs.certify_sampler import FAR_M, _Sampler
from isocert.model.build import Cell
from isocert.safety.covering import (
    CoveringCache,
    Key,
    Shape,
    coverage,
    make_covering,
    outside_points,
)
from isocert.safety.safeset import SafeSetParams
from isocert.sim.loop import SETTLE_S, HumanTrack, RunLog, run
from isocert.sim.plan import RunPlan

__all__ = [
    "EDGES",
    "FAR_M",
    "Certificate",
    "CertifySettings",
    "Configurations",
    "CoveringCheck",
    "PairResult",
    "StateSamples",
    "WorstCase",
    "certify",
    "configurations_from_log",
    "nominal_configurations",
]

FloatArray = NDArray[np.float64]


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
