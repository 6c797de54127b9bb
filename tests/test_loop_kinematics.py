"""What the loop logs of its own kinematics, and the files that read it instead of computing
it again: ``RunLog.point_position`` / ``point_velocity`` are ``point_kinematics`` at every
logged (q, qdot), including the steps of a robot held at rest (whose kinematics the loop
keeps), and ``approach_components`` from them is the per-step computation bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from isocert.jobs.simulate import SimulationResult, simulate_cell
from isocert.jobs.simulate_files import _approach_by_step, approach_components
from isocert.model.build import Cell, load_cell
from isocert.sim.loop import KinematicPlant
from isocert.sim.scenario import task_frame_index

REPO = Path(__file__).resolve().parents[1]


def _run(cell: Cell, methods: list[str]) -> SimulationResult:
    return simulate_cell(
        cell, gammas=[15.0], duration_s=4.0, methods=methods,
        plant_factory=lambda c: KinematicPlant(c.spec.controller.dt),
    )  # fmt: skip


@pytest.fixture(scope="module")
def paper() -> Cell:
    return load_cell(REPO / "cells" / "ur5_paper.yaml")


@pytest.fixture(scope="module")
def runs(paper: Cell) -> SimulationResult:
    return _run(paper, ["ssm", "zcbf"])


def test_the_logged_kinematics_are_those_of_every_logged_state(
    paper: Cell, runs: SimulationResult
) -> None:
    ids, _ = task_frame_index(paper)
    for r in runs.runs:
        log = r.log
        assert log.frame_ids == ids
        assert log.point_position.shape == log.point_velocity.shape == (log.steps, len(ids), 3)
        for k in range(log.steps):
            kin = paper.robot.point_kinematics(log.q[k], log.qdot[k], ids)
            assert kin.position.tobytes() == log.point_position[k].tobytes(), (r.name, k)
            assert kin.velocity.tobytes() == log.point_velocity[k].tobytes(), (r.name, k)
        assert np.array_equal(log.x_task, log.point_position[:, 0])
    ssm = runs.runs[0].log
    # SSM holds the robot: most steps repeat the last state (their kinematics kept)
    held = np.all(ssm.q[1:] == ssm.q[:-1], axis=1) & np.all(ssm.qdot[1:] == ssm.qdot[:-1], axis=1)
    assert held.mean() > 0.5


def test_approach_components_from_the_log_are_the_per_step_numbers(
    paper: Cell, runs: SimulationResult
) -> None:
    ids = tuple(c.frame_id for c in paper.control_points)
    h_idx = [runs.human.names.index(g.id) for g in paper.regions]
    moved = []
    for r in runs.runs:
        fast = approach_components(paper, r.log, runs.human)
        slow = _approach_by_step(paper, r.log, runs.human, ids, h_idx, logged=False)
        for a, b in zip(fast, slow, strict=True):
            assert a.tobytes() == b.tobytes(), r.name
        assert np.any(fast[1] != 0.0)  # the person moves
        moved.append(bool(np.any(fast[0] != 0.0)))
    assert moved == [False, True]  # SSM held the robot for these 4 s; the ZCBF run moved it


def test_a_task_frame_apart_from_the_control_points_recomputes(tmp_path: Path) -> None:
    data = yaml.safe_load((REPO / "cells" / "ur5_paper.yaml").read_text())
    data["robot"]["urdf"] = str(REPO / "cells" / "robots" / "ur5.urdf")
    data["task"]["frame"] = "wrist_3_link"
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(data))
    cell = load_cell(path)
    result = _run(cell, ["nominal"])
    log = result.runs[0].log
    ids = tuple(c.frame_id for c in cell.control_points)
    assert len(log.frame_ids) == len(ids) + 1  # the loop's frames: control points + task
    h_idx = [result.human.names.index(g.id) for g in cell.regions]
    got = approach_components(cell, log, result.human)
    want = _approach_by_step(cell, log, result.human, ids, h_idx, logged=False)
    assert all(a.tobytes() == b.tobytes() for a, b in zip(got, want, strict=True))
