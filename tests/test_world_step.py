"""The world's per-step shortcuts: the query rows it remembers while the robot holds still,
the resets it skips, and the logging hook's checks of its arrays. Every remembered row must
be, bit for bit, what a fresh PyBullet query gives."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from isocert.errors import ModelError
from isocert.model.robot import RobotModel
from isocert.sim import world as world_module
from isocert.sim.world import PyBulletWorld
from isocert.sim.world_log import world_logger

REPO = Path(__file__).resolve().parents[1]
UR5 = REPO / "cells" / "robots" / "ur5.urdf"
Q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
DT = 0.002


@pytest.fixture
def world() -> Iterator[PyBulletWorld]:
    w = PyBulletWorld(RobotModel.from_urdf(UR5), [0.05, 0.08], dt=DT, gravity=False)
    yield w
    w.close()


class Calls:
    """Counts the calls of PyBullet functions the world makes (patched for one test)."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch, *names: str) -> None:
        self.n = dict.fromkeys(names, 0)
        pb = world_module.pb
        for name in names:
            monkeypatch.setattr(pb, name, self._counting(name, getattr(pb, name)))

    def _counting(self, name: str, f: Callable[..., Any]) -> Callable[..., Any]:
        def counted(*args: Any, **kwargs: Any) -> Any:
            self.n[name] += 1
            return f(*args, **kwargs)

        return counted


def _fresh(world: PyBulletWorld, r: int, centre: list[float], reach: float = 0.5) -> Any:
    world.forget()
    return world.closest_link_rows(r, list(centre), 0.5, reach)


def test_remembered_rows_are_those_of_a_fresh_query(
    world: PyBulletWorld, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = np.random.default_rng(11)
    world.set_configuration(Q0)
    centres = rng.uniform([0.2, -0.5, 0.0], [0.8, 0.3, 0.7], (12, 3)).tolist()
    visits = [(i % 2, centres[i]) for i in rng.integers(0, 12, 60)]  # each seen ~5 times
    calls = Calls(monkeypatch, "getClosestPoints")
    got = [world.closest_link_rows(r, list(c), 0.5, 0.5) for r, c in visits]
    asked = calls.n["getClosestPoints"]
    assert asked == len({(r, tuple(c)) for r, c in visits}) < len(visits)
    want = [_fresh(world, r, c) for r, c in visits]
    assert got == want  # (nearest, distance bytes, normal bytes), bit for bit
    assert any(np.frombuffer(d).min() < 0.5 for _, d, _ in got)  # links within reach
    # another reach or another region is another query
    world.forget()
    world.closest_link_rows(0, centres[0], 0.5, 0.5)
    before = calls.n["getClosestPoints"]
    world.closest_link_rows(0, centres[0], 0.5, 0.75)
    world.closest_link_rows(1, centres[0], 0.5, 0.5)
    assert calls.n["getClosestPoints"] == before + 2


@pytest.mark.parametrize("change", ["set_configuration", "unchecked", "hold", "drive"])
def test_rows_are_forgotten_when_the_robot_changes(
    world: PyBulletWorld, monkeypatch: pytest.MonkeyPatch, change: str
) -> None:
    centre = [0.45, -0.1, 0.35]
    world.set_configuration(Q0)
    at_q0 = world.closest_link_rows(0, centre, 0.5, 0.5)
    q1 = Q0 + np.array([0.3, 0.2, -0.2, 0.1, 0.0, 0.0])
    if change == "set_configuration":
        world.set_configuration(q1)
    elif change == "unchecked":
        world.set_configuration_unchecked(q1)
    elif change == "hold":
        world.hold(q1.tolist())
    else:
        world.drive(np.full(6, 0.5))
    calls = Calls(monkeypatch, "getClosestPoints")
    after = world.closest_link_rows(0, centre, 0.5, 0.5)
    assert calls.n["getClosestPoints"] == 1
    assert after != at_q0
    assert after == _fresh(world, 0, centre)


def test_hold_resets_only_another_configuration(
    world: PyBulletWorld, monkeypatch: pytest.MonkeyPatch
) -> None:
    world.set_configuration(Q0)
    calls = Calls(monkeypatch, "resetJointStatesMultiDof")
    world.hold(Q0.tolist())
    assert calls.n["resetJointStatesMultiDof"] == 0
    q1 = (Q0 + 0.1).tolist()
    world.hold(q1)
    assert calls.n["resetJointStatesMultiDof"] == 1
    np.testing.assert_array_equal(world.state().q, q1)
    after = world.drive(np.full(6, 0.4))  # the motors leave the joints moving
    world.hold(after.q.tolist())  # held: no reset, which would zero the velocities
    assert calls.n["resetJointStatesMultiDof"] == 1
    np.testing.assert_array_equal(world.state().qdot, after.qdot)
    assert np.all(np.abs(after.qdot) > 0.1)


def test_a_sphere_is_not_reset_to_its_own_centre(
    world: PyBulletWorld, monkeypatch: pytest.MonkeyPatch
) -> None:
    world.set_configuration(Q0)
    world.move_human(np.array([[0.4, 0.0, 0.3], [0.0, 0.4, 0.3]]))
    calls = Calls(monkeypatch, "resetBasePositionAndOrientation")
    world.move_human(np.array([[0.4, 0.0, 0.3], [0.0, 0.4, 0.35]]))
    assert calls.n["resetBasePositionAndOrientation"] == 1
    world.closest_link_rows(0, [0.4, 0.0, 0.3], 0.5, 0.5)
    assert calls.n["resetBasePositionAndOrientation"] == 1
    world.closest_link_rows(0, [0.41, 0.0, 0.3], 0.5, 0.5)
    assert calls.n["resetBasePositionAndOrientation"] == 2
    # -0.0 is another centre's bits: asked again (PyBullet's answer may differ in a sign)
    world.closest_link_rows(1, [0.0, 0.4, 0.35], 0.5, 0.5)
    world.closest_link_rows(1, [-0.0, 0.4, 0.35], 0.5, 0.5)
    assert calls.n["resetBasePositionAndOrientation"] == 3
    # what PyBullet says of the sphere is what the world believes
    world.forget()
    d_before = world.link_distances().copy()
    pos = world_module.pb.getBasePositionAndOrientation(
        world.sphere_ids[0], physicsClientId=world.client_id
    )[0]
    np.testing.assert_array_equal(pos, [0.41, 0.0, 0.3])
    world.move_human(np.array([[0.41, 0.0, 0.3], [-0.0, 0.4, 0.35]]))
    np.testing.assert_array_equal(world.link_distances(), d_before)


def test_link_distances_match_the_rows_of_the_logger(world: PyBulletWorld) -> None:
    """``closest_links`` (arrays) and ``closest_link_rows`` (bytes) give the same numbers,
    also after ``forget`` (the sphere's centre read back from PyBullet)."""
    world.set_configuration(Q0)
    centres = np.array([[0.5, -0.1, 0.4], [0.3, 0.1, 0.05]])
    world.move_human(centres)
    d = world.link_distances(0.5)
    n = world.last_normals
    for r in range(2):
        nearest, rows, normals = _fresh(world, r, centres[r].tolist())
        np.testing.assert_array_equal(np.frombuffer(rows), d[r])
        np.testing.assert_array_equal(np.frombuffer(normals).reshape(-1, 3), n[r])
        assert nearest == min(0.5, float(d[r].min()))
    world.forget()
    np.testing.assert_array_equal(world.link_distances(0.5), d)


def _walk(steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The robot moves, then holds still while two spheres swing back and forth (their
    centres repeat, as a periodic human's do), then moves again: q (T, 6), centres (T, 2, 3)."""
    rng = np.random.default_rng(5)
    qdot = np.cumsum(rng.normal(0.0, 0.2, (steps, 6)), axis=0).clip(-1.8, 1.8)
    qdot[steps // 4 : 3 * steps // 4] = 0.0
    q = Q0 + np.cumsum(qdot * DT * 5, axis=0)
    phase = np.sin(np.linspace(0.0, 6 * np.pi, steps))[:, None]
    phase = np.round(phase, 1)  # 21 distinct centres
    centres = np.stack(
        [[0.5, -0.1, 0.35] + phase * [0.3, 0.0, 0.0], [0.3, 0.2, 0.1] + phase * [0.0, 0.9, 0.0]],
        axis=1,
    )
    return q, centres


def test_logged_rows_with_remembered_queries_are_those_of_fresh_ones(
    world: PyBulletWorld, monkeypatch: pytest.MonkeyPatch
) -> None:
    q, centres = _walk(400)
    T = q.shape[0]
    rows, normals, counts, asked = [], [], [], []
    calls = Calls(monkeypatch, "getClosestPoints")
    for fresh in (False, True):
        n = np.zeros((T, 2, len(world.link_names), 3))
        on_step, series = world_logger(world, centres, normals=n)
        before = calls.n["getClosestPoints"]
        for k in range(T):
            if fresh:
                world.forget()
            on_step(k, q[k])
        rows.append(series)
        normals.append(n)
        counts.append((on_step.queries, on_step.skipped))  # type: ignore[attr-defined]
        asked.append(calls.n["getClosestPoints"] - before)
    # while the robot holds still (200 steps x 2 regions), each sphere's 21 centres are asked
    # once: the rest is remembered (measured: 393 asked against 668)
    assert asked[1] == counts[1][0] and asked[0] < asked[1] - 200
    assert rows[0].tobytes() == rows[1].tobytes()
    assert normals[0].tobytes() == normals[1].tobytes()
    assert counts[0] == counts[1]
    assert (rows[0].min(axis=2) < 0.5).any() and counts[0][1] > 0  # near, far and skipped
    # and they are the world's plain query of every link at every 10th step
    for k in range(0, T, 10):
        world.set_configuration(q[k])
        world.move_human(centres[k])
        np.testing.assert_array_equal(rows[0][k], world.link_distances(0.5))
        np.testing.assert_array_equal(normals[0][k], world.last_normals)
    # a (unit) normal exactly where a link is within 0.5 m
    np.testing.assert_array_equal(np.abs(normals[0]).sum(axis=3) > 0.5, rows[0] < 0.5)


def test_the_hook_checks_its_arrays_and_joint_positions(world: PyBulletWorld) -> None:
    centres = np.tile([0.5, 0.0, 0.3], (3, 2, 1))
    L = len(world.link_names)
    for bad in (np.zeros((3, 2, L)), np.zeros((3, 2, L, 3), dtype=np.float32),
                np.zeros((3, 2, L, 3), order="F"), [[0.0]]):  # fmt: skip
        with pytest.raises(ModelError, match=rf"normals must be .*\(3, 2, {L}, 3\)"):
            world_logger(world, centres, normals=bad)  # type: ignore[arg-type]
    on_step, series = world_logger(world, centres)
    with pytest.raises(ModelError, match="6 finite joint positions"):
        on_step(0, np.zeros((2, 3)))
    with pytest.raises(ModelError, match="6 finite joint positions"):
        on_step(0, np.array([0.0, np.nan, 0, 0, 0, 0]))
    with pytest.raises(ModelError, match="outside the 3 steps"):
        on_step(3, Q0)
    on_step(0, Q0.tolist())  # type: ignore[arg-type]
    assert np.isfinite(series[0]).all() and np.isnan(series[1:]).all()
