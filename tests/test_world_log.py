"""The PyBullet logging hook's broad phase: conservative (never changes a row, never misses a
contact) and its Lipschitz bound checked against PyBullet's own distances."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from isocert.model.robot import RobotModel
from isocert.sim.world import PyBulletWorld
from isocert.sim.world_log import lever_arms, world_logger

REPO = Path(__file__).resolve().parents[1]
UR5 = REPO / "cells" / "robots" / "ur5.urdf"
UR5_Q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
DT = 0.002


@pytest.fixture(scope="module")
def world() -> PyBulletWorld:
    w = PyBulletWorld(RobotModel.from_urdf(UR5), [0.05, 0.08], dt=DT, gravity=False)
    yield w  # type: ignore[misc]
    w.close()


def test_lever_arms_bound_the_change_of_every_distance(world: PyBulletWorld) -> None:
    """|d(q1) - d(q0)| <= lever_arms @ |q1 - q0| for PyBullet's distances of a fixed sphere
    to every link, on random configuration pairs near and far apart."""
    lever = lever_arms(world)
    assert lever is not None and lever.shape == (6,)
    # the shoulder pan moves the whole arm: about its reach (0.82 m of links + the wrist)
    assert 0.8 < lever[0] < 1.3 and np.all(np.diff(lever) <= 1e-12)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(150):
        q0 = UR5_Q0 + rng.uniform(-2.0, 2.0, 6)
        q1 = q0 + rng.uniform(-1.0, 1.0, 6) * rng.choice([0.01, 0.1, 1.0])
        centre = rng.uniform([-0.8, -0.8, -0.3], [0.8, 0.8, 0.9], (1, 3))
        world.move_human(np.vstack([centre, [[0.0, 0.0, 1e3]]]))
        world.set_configuration(q0)
        d0 = world.link_distances(5.0)[0]
        world.set_configuration(q1)
        d1 = world.link_distances(5.0)[0]
        bound = float(np.abs(q1 - q0) @ lever)
        change = float(abs(d1.min() - d0.min()))
        assert change <= bound + 1e-9
        worst = max(worst, change / bound)
    assert worst > 0.2  # the bound is not vacuous


def _walk(steps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A robot random walk at up to 1.8 rad/s and two spheres that come from 1.5 m away, pass
    through the arm and leave again: (q (T, 6) rad, centres (T, 2, 3) m)."""
    rng = np.random.default_rng(seed)
    qdot = np.cumsum(rng.normal(0.0, 0.2, (steps, 6)), axis=0).clip(-1.8, 1.8)
    q = UR5_Q0 + np.cumsum(qdot * DT * 5, axis=0)
    s = np.linspace(-1.0, 1.0, steps)[:, None]
    target = np.array([[0.6, 0.1, 0.1], [0.3, 0.1, 0.05]])
    away = np.array([[1.5, 0.0, 0.0], [0.0, -1.5, 0.3]])
    centres = target[None] + np.abs(s)[:, :, None] * away[None]  # far -> through -> far
    return q, centres


def test_broad_phase_rows_are_those_of_querying_every_step(world: PyBulletWorld) -> None:
    q, centres = _walk(600, seed=3)
    T = q.shape[0]
    rows, normals, counts = [], [], []
    for broad in (True, False):
        n = np.zeros((T, 2, len(world.link_names), 3))
        on_step, series = world_logger(world, centres, normals=n, broad_phase=broad)
        for k in range(T):
            on_step(k, q[k])
        rows.append(series)
        normals.append(n)
        counts.append((on_step.queries, on_step.skipped))  # type: ignore[attr-defined]
    np.testing.assert_array_equal(rows[0], rows[1])
    np.testing.assert_array_equal(normals[0], normals[1])
    assert counts[1] == (2 * T, 0)
    queries, skipped = counts[0]
    assert queries + skipped == 2 * T and skipped > 0.3 * T  # far half the time
    contact = rows[0].min(axis=2) <= 0.0
    assert contact.any()  # both spheres go through the arm: the contacts are in the rows


def test_a_fast_approach_from_far_is_not_missed(world: PyBulletWorld) -> None:
    """A sphere 0.9 m away jumps to contact in one step: the bound of the previous query
    (0.9 m minus a 1.5 m jump) cannot skip it."""
    centres = np.array([[[0.0, 0.0, 1.5], [0.0, 0.0, 1e3]]] * 3)
    centres[2, 0] = [0.8, 0.1, 0.0]  # on the forearm at UR5_Q0 (zero roll): contact
    on_step, series = world_logger(world, centres)
    world.set_configuration(np.zeros(6))
    for k in range(3):
        on_step(k, np.zeros(6))
    assert on_step.skipped >= 3  # type: ignore[attr-defined]
    assert series[2, 0].min() < 0.0
