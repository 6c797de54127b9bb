"""The fallback brake over every pair at risk, and the release from contact (issue 11)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from isocert.model.build import Cell, load_cell
from isocert.safety.brake import BRAKE_D0_M, brake_acceleration
from isocert.safety.covering import CoveringCache
from isocert.safety.zcbf import (
    CONTACT_RELEASE_MAX_M_S,
    CONTACT_RELEASE_MIN_M_S,
    pair_geometry,
    relative_acceleration,
    release_speed,
)
from isocert.sim.scenario import make_filter

CELLS = Path(__file__).resolve().parents[1] / "cells"
DT = 0.002


def test_one_pair_is_the_papers_maximum_braking() -> None:
    uJ = np.array([[0.3, -0.2, 0.5, -0.1]])
    lb, ub = -np.full(4, 40.0), np.full(4, 40.0)
    qdot = np.array([0.5, -0.5, 0.1, 0.0])
    q = brake_acceleration(uJ, np.array([0.01]), np.array([True]), qdot, lb, ub, DT)
    np.testing.assert_array_equal(q, [40.0, -40.0, 40.0, -40.0])


@pytest.mark.parametrize("seed", range(10))
def test_several_pairs_maximise_the_weighted_relative_acceleration(seed: int) -> None:
    """Brute force over every corner of the box: the brake is the corner with the largest
    weighted sum of the at-risk pairs' relative accelerations w_p (u_s^T J)_p qddot."""
    rng = np.random.default_rng(seed)
    n, P = 5, 4
    uJ = rng.standard_normal((P, n))
    d = rng.uniform(-0.005, 0.2, P)
    at_risk = np.array([True, True, False, True])
    lb, ub = -rng.uniform(5, 40, n), rng.uniform(5, 40, n)
    q = brake_acceleration(uJ, d, at_risk, np.zeros(n), lb, ub, DT)
    w = np.where(at_risk, 1.0 / (np.maximum(d, 0.0) + BRAKE_D0_M), 0.0)
    best = max(
        (np.array(c) for c in itertools.product(*zip(lb, ub, strict=True))),
        key=lambda c: float(w @ (uJ @ c)),
    )
    np.testing.assert_array_equal(q, best)
    # and it differs from braking for the first pair alone whenever the pairs disagree
    alone = np.where(uJ[0] > 0.0, ub, lb)
    assert float(w @ (uJ @ q)) >= float(w @ (uJ @ alone))


def test_joints_no_pair_depends_on_are_braked_to_rest() -> None:
    """A sphere on a joint's axis has |u_s^T J_j| ~ 0: the old brake drove that joint to a
    box corner by the sign of rounding noise; now it is brought to rest."""
    uJ = np.array([[0.4, 1e-12, -0.3]])
    lb, ub = -np.full(3, 40.0), np.full(3, 40.0)
    qdot = np.array([0.1, 0.05, -0.02])
    q = brake_acceleration(uJ, np.array([0.0]), np.array([True]), qdot, lb, ub, DT)
    assert q[0] == 40.0 and q[2] == -40.0
    assert q[1] == pytest.approx(-0.05 / DT)  # -qdot / dt = -25 rad/s^2: at rest next step
    nothing = brake_acceleration(np.zeros((1, 3)), np.ones(1), np.ones(1, bool), qdot, lb, ub, DT)
    np.testing.assert_allclose(nothing, np.clip(-qdot / DT, lb, ub))


def test_release_speed() -> None:
    d = np.array([0.0, -0.001, -0.005, -0.1])
    np.testing.assert_allclose(release_speed(d), [CONTACT_RELEASE_MIN_M_S, 0.05, 0.1, 0.5])
    assert CONTACT_RELEASE_MAX_M_S == 0.5


@pytest.fixture(scope="module")
def cell() -> Cell:
    return load_cell(CELLS / "ur5_paper.yaml")


@pytest.mark.parametrize("hot_path", ["numpy", "fast"])
def test_in_contact_and_separating_the_robot_leaves_the_contact(
    cell: Cell, hot_path: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Contact (d = -3 mm) with the tool already moving away at 0.02 m/s and the nominal
    task pulling back into the person: the next step's relative velocity is at least
    v_sep = release_speed(d) = 0.06 m/s (it was only >= 0: the robot could ride along)."""
    monkeypatch.setenv("ISOCERT_HOT_PATH", hot_path)
    safety = make_filter(cell, 15.0, enabled=True, solver="daqp", cache=CoveringCache(100))
    q = cell.initial_q
    fid = cell.control_points[0].frame_id
    J = cell.robot.point_kinematics(q, np.zeros(6), [fid]).jacobian[0]
    qdot = np.linalg.lstsq(J, np.array([0.0, 0.02, 0.0]), rcond=None)[0]
    kin = cell.robot.point_kinematics(q, qdot, [fid])
    human = (kin.position[0] + np.array([0.0, -(0.1 - 0.003), 0.0]))[None]
    zeros = np.zeros((1, 3))
    xdd_des = np.array([0.0, -8.0, 0.0])  # the task pulls toward the person
    result = safety.step(kin, q, qdot, 0, xdd_des, human, zeros, zeros)
    assert not result.fallback
    geo = pair_geometry(kin.position, kin.velocity, human, zeros, np.array([0.1]))
    assert geo.d[0] == pytest.approx(-0.003, abs=1e-9) and geo.v[0] > 0.0
    u_a_e = geo.u_s[0] @ (kin.jacobian[0] @ result.qddot + kin.drift[0])
    v_next = geo.v[0] + DT * relative_acceleration(geo, np.array([u_a_e]), np.zeros(1))[0]
    assert v_next >= 0.06 - 1e-6
