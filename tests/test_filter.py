"""The safety filter: QP back ends against each other, relaxation, fallback, no-human identity."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from isocert.model.build import Cell, load_cell
from isocert.safety.covering import CoveringCache
from isocert.safety.qp import INACTIVE, CvxpyBackend, DaqpBackend, QpProblem, make_backend
from isocert.sim.scenario import make_filter

CELLS = Path(__file__).resolve().parents[1] / "cells"


def _random_problem(rng: np.random.Generator, n: int = 6, m: int = 3) -> QpProblem:
    A = rng.standard_normal((3, n))
    t = rng.standard_normal(3) * 5
    lb, ub = -rng.uniform(5, 40, n), rng.uniform(5, 40, n)
    x0 = rng.uniform(lb * 0.5, ub * 0.5)  # an interior point makes the rows feasible
    C = rng.standard_normal((m, n))
    lower = C @ x0 - rng.uniform(0.0, 1.0, m)
    lower[rng.random(m) < 0.3] = INACTIVE
    return QpProblem(A, t, 1e-3, C, lower, lb, ub)


@pytest.mark.parametrize("seed", range(20))
def test_backends_agree_on_feasible_problems(seed: int) -> None:
    problem = _random_problem(np.random.default_rng(seed))
    fast = DaqpBackend().solve(problem)
    ref = CvxpyBackend().solve(problem)
    assert fast.status == ref.status == "optimal"
    scale = max(1.0, float(np.max(np.abs(ref.x))))
    assert np.max(np.abs(fast.x - ref.x)) <= 1e-5 * scale
    assert problem.max_violation(fast.x) <= 1e-6


@pytest.mark.parametrize("name", ["daqp", "cvxpy"])
def test_infeasible_problem_gives_flagged_relaxed_solution(name: str) -> None:
    n = 6
    A, t = np.eye(3, n), np.zeros(3)
    lb, ub = -np.ones(n), np.ones(n)
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    problem = QpProblem(A, t, 1e-3, C, np.array([5.0]), lb, ub)  # x0 >= 5 but x0 <= 1
    backend = make_backend(name)
    hard = backend.solve(problem)
    assert hard.status != "optimal"
    relaxed = backend.solve(problem, relaxed=True)
    assert relaxed.status == "optimal"
    assert relaxed.x[0] == pytest.approx(1.0, abs=1e-6)  # as close to the row as the box lets
    assert relaxed.slack[0] == pytest.approx(4.0, abs=1e-5)
    assert np.all(np.isfinite(relaxed.x))


def test_unknown_backend_names_the_choices() -> None:
    with pytest.raises(Exception, match="daqp, daqp-cold, cvxpy"):
        make_backend("gurobi")


@pytest.fixture(scope="module")
def cell() -> Cell:
    return load_cell(CELLS / "ur5_paper.yaml")


@pytest.fixture(scope="module")
def cache() -> CoveringCache:
    return CoveringCache(100)


def _step(cell: Cell, cache: CoveringCache, qdot, human, human_v, *, enabled=True, gamma=15.0):
    safety = make_filter(cell, gamma, enabled=enabled, solver="daqp", cache=cache)
    q = cell.initial_q
    fid = cell.control_points[0].frame_id
    kin = cell.robot.point_kinematics(q, qdot, [fid])
    xdd_des = np.array([0.0, -3.0, 0.0])  # toward -y at 3 m/s^2
    zeros = np.zeros((1, 3))
    return safety.step(kin, q, qdot, 0, xdd_des, human, human_v, zeros), kin


def test_no_human_gives_the_nominal_acceleration(cell: Cell, cache: CoveringCache) -> None:
    qdot = np.array([0.2, -0.3, 0.4, 0.1, 0.0, 0.1])
    far = np.full((1, 3), 100.0)
    zeros = np.zeros((1, 3))
    filtered, _ = _step(cell, cache, qdot, far, zeros, enabled=True)
    nominal, _ = _step(cell, cache, qdot, far, zeros, enabled=False)
    assert not filtered.active.any()
    assert not filtered.fallback and not filtered.infeasible
    np.testing.assert_array_equal(filtered.qddot, nominal.qddot)


def test_state_outside_the_covering_brakes_along_u_s(cell: Cell, cache: CoveringCache) -> None:
    q = cell.initial_q
    fid = cell.control_points[0].frame_id
    J = cell.robot.point_kinematics(q, np.zeros(6), [fid]).jacobian[0]
    # The tool moves at 1 m/s toward -y; the arm sits 2 cm (surface) ahead of it: the
    # approach is far faster than the braking curve allows there, so the state is outside S.
    qdot = np.linalg.lstsq(J, np.array([0.0, -1.0, 0.0]), rcond=None)[0]
    kin = cell.robot.point_kinematics(q, qdot, [fid])
    human = kin.position[0] + np.array([0.0, -(0.1 + 0.02), 0.0])
    result, kin = _step(cell, cache, qdot, human[None], np.zeros((1, 3)))
    assert result.active[0] and not result.inside[0]
    assert result.fallback and result.outside_covering
    safety = make_filter(cell, 15.0, enabled=True, solver="daqp", cache=cache)
    lb, ub = safety.boxes(q, qdot)
    u_s = (kin.position[0] - human) / np.linalg.norm(kin.position[0] - human)
    uJ = u_s @ kin.jacobian[0]
    # Joints that move the tool along u_s go to the box corner of braking; joints that
    # cannot (|u_s^T J_j| ~ 0: all but the two vertical axes, shoulder pan and wrist 2, move
    # the tool only in the x-z plane here) are braked to rest instead of slammed to a box
    # corner by the sign of rounding noise.
    helps = np.abs(uJ) > 1e-3 * np.abs(uJ).max()
    assert list(np.flatnonzero(helps)) == [0, 4]
    expected = np.where(helps, np.where(uJ > 0, ub, lb), np.clip(-qdot / 0.002, lb, ub))
    np.testing.assert_array_equal(result.qddot, expected)
    assert u_s @ (kin.jacobian[0] @ result.qddot) > 0  # accelerates away from the person


def test_filter_output_is_finite_for_coincident_points(cell: Cell, cache: CoveringCache) -> None:
    q = cell.initial_q
    fid = cell.control_points[0].frame_id
    x = cell.robot.point_kinematics(q, np.zeros(6), [fid]).position
    result, _ = _step(cell, cache, np.zeros(6), x.copy(), np.zeros((1, 3)))
    assert result.fallback
    assert np.all(np.isfinite(result.qddot))


class _BrokenBackend:
    name = "broken"

    def solve(self, problem: QpProblem, *, relaxed: bool = False):
        raise RuntimeError("solver crashed")


def test_a_crashing_solver_ends_in_braking_not_an_exception(
    cell: Cell, cache: CoveringCache
) -> None:
    safety = make_filter(cell, 15.0, enabled=True, solver="daqp", cache=cache)
    safety.backend = _BrokenBackend()
    q = cell.initial_q
    fid = cell.control_points[0].frame_id
    qdot = np.array([0.0, -0.3, 0.3, 0.0, 0.0, 0.0])
    kin = cell.robot.point_kinematics(q, qdot, [fid])
    u = np.array([0.0, 0.0, 1.0])
    human = kin.position[0] - (0.1 + 0.02) * u  # 2 cm surface gap, slow: inside the covering
    zeros = np.zeros((1, 3))
    result = safety.step(kin, q, qdot, 0, np.zeros(3), human[None], zeros, zeros)
    assert result.active[0]
    assert result.fallback and result.infeasible
    assert np.all(np.isfinite(result.qddot))
    assert safety.solver_errors and "solver crashed" in safety.solver_errors[0]


def test_no_row_beyond_the_artificial_edge_v_up(cell: Cell, cache: CoveringCache) -> None:
    """The person 2 cm away, moving off just faster than v_up, in the covering's overhang
    above v_up: nothing is unsafe there, so the tool's acceleration away (which drives v
    further up) is not held back: the filtered step is the nominal one."""
    safety = make_filter(cell, 15.0, enabled=True, solver="daqp", cache=cache)
    q, qdot = cell.initial_q, np.zeros(6)
    fid = cell.control_points[0].frame_id
    kin = cell.robot.point_kinematics(q, qdot, [fid])
    u = np.array([0.0, -1.0, 0.0])  # u_s (person to tool); xdd_des of _step is along it
    d = 0.02
    human = (kin.position[0] - (d + float(safety.pairs.radius[0])) * u)[None]
    _, _, _, v_max, a_max = safety.pair_bounds(kin, qdot, human, np.zeros((1, 3)))
    params = safety.safe_set(0, float(v_max[0]), float(a_max[0]))
    cov = cache.scaled(params)
    x = (d - cov.D) / cov.a
    top = float(
        np.max(
            np.where(np.abs(x) < 1.0, cov.V + cov.b * np.sqrt(np.maximum(1.0 - x * x, 0.0)), -1.0)
        )
    )
    assert top > params.v_up + 0.1  # the covering overhangs v_up at this distance
    v = 1.01 * params.v_up  # the row here (h ~ 3) would even pull the tool toward the person
    result, _ = _step(cell, cache, qdot, human, (-v * u)[None])
    assert result.v_rel[0] == pytest.approx(v, rel=1e-9)
    assert result.active[0] and result.inside[0] and result.h[0] > 0.0
    assert not result.fallback and not result.infeasible
    nominal, _ = _step(cell, cache, qdot, human, (-v * u)[None], enabled=False)
    np.testing.assert_allclose(result.qddot, nominal.qddot, atol=1e-9)
    # Just below v_up the same push is held back by the row.
    below, _ = _step(cell, cache, qdot, human, (-0.999 * params.v_up * u)[None])
    assert below.inside[0] and not below.fallback
    assert np.max(np.abs(below.qddot - nominal.qddot)) > 1e-3
