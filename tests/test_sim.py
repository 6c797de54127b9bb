"""The PyBullet world: joint mapping, geometric distances, plants, logging, isolation."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as pb
import pybullet_data
import pytest
import yaml

from isocert.errors import ModelError
from isocert.methods.zcbf import Zcbf
from isocert.model.build import Cell, load_cell
from isocert.model.robot import RobotModel
from isocert.safety.covering import CoveringCache
from isocert.sim.loop import HumanTrack, KinematicPlant, RunSpec, run
from isocert.sim.scenario import (
    build_reference,
    human_motion,
    human_track,
    make_filter,
    task_frame_index,
)
from isocert.sim.world import DEFAULT_MOTOR_FORCE, DynamicPlant, PyBulletWorld, make_plant
from isocert.sim.world_log import geometric_extra, open_session, run_in_pybullet, world_logger

REPO = Path(__file__).resolve().parents[1]
UR5 = REPO / "cells" / "robots" / "ur5.urdf"
PANDA = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"
PANDA_ARM = [f"panda_joint{i}" for i in range(1, 8)]
PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
UR5_Q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])  # the paper cell's start, rad
UR5_BASE_RADIUS = 0.075  # m, base_link collision cylinder, z in [0, 0.085] m
DT = 0.002


def _link_positions(world: PyBulletWorld) -> dict[str, np.ndarray]:
    """World position of every non-base link frame, from PyBullet's forward kinematics."""
    out = {}
    for j, name in enumerate(world.link_names[1:]):
        state = pb.getLinkState(
            world.body_id, j, computeForwardKinematics=True, physicsClientId=world.client_id
        )
        out[name] = np.array(state[4])
    return out


# -- a toy arm whose every distance is sphere-sphere, hence known exactly -----------------

TOY_L1, TOY_R1 = 0.5, 0.1  # m: elbow at 0.5 m from the base axis; a link-1 sphere there
TOY_L2, TOY_R2 = 0.4, 0.05  # m: tip sphere 0.4 m past the elbow


def _toy_urdf(tmp_path: Path, effort1: float = 10.0, effort2: float = 0.0) -> Path:
    def link(name: str, x: float, r: float) -> str:
        return (
            f'<link name="{name}"><inertial><origin xyz="{x} 0 0"/><mass value="1"/>'
            f'<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
            f'<collision><origin xyz="{x} 0 0"/><geometry><sphere radius="{r}"/></geometry>'
            f"</collision></link>"
        )

    def joint(name: str, parent: str, child: str, x: float, effort: float) -> str:
        return (
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{x} 0 0"/><axis xyz="0 0 1"/>'
            f'<limit lower="-3" upper="3" effort="{effort}" velocity="2"/></joint>'
        )

    text = (
        '<robot name="toy"><link name="base"/>'
        + joint("j1", "base", "l1", 0.0, effort1)
        + link("l1", TOY_L1, TOY_R1)
        + joint("j2", "l1", "l2", TOY_L1, effort2)
        + link("l2", TOY_L2, TOY_R2)
        + "</robot>"
    )
    path = tmp_path / "toy.urdf"
    path.write_text(text)
    return path


def _toy_spheres(q1: float, q2: float, base: np.ndarray) -> list[tuple[np.ndarray, float]]:
    elbow = base + TOY_L1 * np.array([np.cos(q1), np.sin(q1), 0.0])
    tip = elbow + TOY_L2 * np.array([np.cos(q1 + q2), np.sin(q1 + q2), 0.0])
    return [(elbow, TOY_R1), (tip, TOY_R2)]


def test_toy_arm_distances_are_the_analytic_sphere_distances(tmp_path: Path) -> None:
    base = np.array([0.3, -0.2, 0.1])
    # joints listed in reverse URDF order: the world must map them by name
    robot = RobotModel.from_urdf(_toy_urdf(tmp_path), joints=["j2", "j1"], base_position=base)
    r_h = np.array([0.05, 0.08])
    rng = np.random.default_rng(7)
    with PyBulletWorld(robot, r_h, dt=DT) as world:
        for _ in range(20):
            q2, q1 = rng.uniform(-2.5, 2.5, 2)
            world.set_configuration([q2, q1])
            centres = base + rng.uniform(-1.0, 1.0, (2, 3))
            world.move_human(centres)
            got = world.distances(max_distance=5.0)
            links = _toy_spheres(q1, q2, base)
            want = [
                min(np.linalg.norm(c - p) - r - rh for p, r in links)
                for c, rh in zip(centres, r_h, strict=True)
            ]
            np.testing.assert_allclose(got, want, atol=1e-6)
        # penetration: a human sphere centred 0.02 m from the tip sphere's centre
        world.set_configuration([0.4, -0.3])
        tip, r_tip = _toy_spheres(-0.3, 0.4, base)[1]
        world.move_human(
            np.stack([tip + np.array([0.02, 0.0, 0.0]), base + np.array([0.0, 0.0, 3.0])])
        )
        d = world.distances(max_distance=0.5)
        assert d[0] == pytest.approx(0.02 - r_tip - r_h[0], abs=1e-6)
        assert d[0] < 0.0
        assert d[1] == 0.5  # nothing within max_distance


def test_motor_force_is_the_urdf_effort_or_the_default(tmp_path: Path) -> None:
    robot = RobotModel.from_urdf(_toy_urdf(tmp_path, effort1=7.5, effort2=0.0))
    with PyBulletWorld(robot, [0.05], dt=DT) as world:
        np.testing.assert_array_equal(world.motor_force, [7.5, DEFAULT_MOTOR_FORCE])
        assert not world.motor_force.flags.writeable


# -- UR5 and Panda: joint mapping by name, forward kinematics as Pinocchio's ---------------


def test_ur5_world_maps_joints_by_name_and_agrees_with_pinocchio() -> None:
    base = np.array([0.2, -0.1, 0.7])
    names = ["wrist_3_joint", "shoulder_pan_joint", "elbow_joint"]
    names += ["wrist_1_joint", "shoulder_lift_joint", "wrist_2_joint"]
    robot = RobotModel.from_urdf(UR5, joints=names, base_position=base)
    with PyBulletWorld(robot, [0.05], dt=DT) as world:
        for i, j in enumerate(world.joint_indices):
            info = pb.getJointInfo(world.body_id, j, physicsClientId=world.client_id)
            assert info[1].decode() == names[i]
        q = np.random.default_rng(3).uniform(-2.0, 2.0, 6)
        world.set_configuration(q, np.arange(6.0))
        state = world.state()
        np.testing.assert_allclose(state.q, q, atol=1e-12)
        np.testing.assert_allclose(state.qdot, np.arange(6.0), atol=1e-12)
        positions = _link_positions(world)
        assert {"tool0", "wrist_3_link", "forearm_link"} <= positions.keys()
        for name, p in positions.items():
            want = robot.forward_position(q, robot.frame_id(name))
            np.testing.assert_allclose(p, want, atol=1e-6, err_msg=name)


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    locked = dict.fromkeys(PANDA_FINGERS, 0.02)  # m, half open
    return RobotModel.from_urdf(PANDA, joints=PANDA_ARM[::-1], locked=locked)


def test_panda_world_locks_the_fingers_and_maps_the_arm(panda: RobotModel) -> None:
    with PyBulletWorld(panda, [0.05], dt=DT) as world:
        assert world.n == 7
        cid = world.client_id
        for i, j in enumerate(world.joint_indices):
            assert (
                pb.getJointInfo(world.body_id, j, physicsClientId=cid)[1].decode()
                == (PANDA_ARM[::-1][i])
            )
        q = np.array([0.3, -0.5, 0.2, -1.8, 0.1, 1.2, 0.4])  # within the Panda's limits
        world.set_configuration(q)
        for name, p in _link_positions(world).items():
            want = panda.forward_position(q, panda.frame_id(name))
            np.testing.assert_allclose(p, want, atol=1e-5, err_msg=name)
        fingers = [i for i, name in enumerate(world.link_names[1:]) if "finger" in name]
        assert len(fingers) == 2
        # the brakes hold the locked fingers and the velocity motors hold the arm (gravity on)
        for _ in range(50):
            after = world.drive(np.zeros(7))
        finger_q = [s[0] for s in pb.getJointStates(world.body_id, fingers, physicsClientId=cid)]
        np.testing.assert_allclose(finger_q, [0.02, 0.02], atol=1e-3)
        np.testing.assert_allclose(after.q, q, atol=1e-5)
        np.testing.assert_allclose(after.qdot, 0.0, atol=1e-4)


def test_panda_hand_distance_is_negative_inside_and_grows_outward(panda: RobotModel) -> None:
    with PyBulletWorld(panda, [0.03], dt=DT) as world:
        # the ready pose (reversed joint order): the hand is the robot's foremost part in +x
        q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])[::-1]
        world.set_configuration(q)
        hand = panda.forward_position(q, panda.frame_id("panda_hand"))
        step = 0.05  # m
        d = []
        for s in np.arange(13) * step:
            world.move_human([hand + np.array([s, 0.0, 0.0])])
            d.append(world.distances(max_distance=0.3)[0])
        assert d[0] < 0.0  # centred in the hand
        rise = np.diff(d)
        assert np.all(rise > 0.0) or d[-1] == 0.3
        # a distance is 1-Lipschitz in the probe's position; near the hand it is ~1
        assert np.all(rise <= step + 1e-6)
        outside = np.array(d[:-1]) > 0.0
        assert np.all(rise[outside & (np.array(d[1:]) < 0.3)] > 0.95 * step)
        assert d[-1] == 0.3


def test_ur5_base_cylinder_distance_is_analytic_through_contact() -> None:
    robot = RobotModel.from_urdf(UR5)
    r_h = 0.05
    with PyBulletWorld(robot, [r_h], dt=DT) as world:
        world.set_configuration(UR5_Q0)  # the arm points to +x +y, away from the probe
        for direction in ([-1.0, 0.0], [-np.sqrt(0.5), -np.sqrt(0.5)]):
            got, want = [], []
            for rho in np.linspace(0.09, 0.5, 42):  # m from the base axis; contact at 0.125
                world.move_human([[rho * direction[0], rho * direction[1], 0.03]])
                got.append(world.distances()[0])
                want.append(rho - UR5_BASE_RADIUS - r_h)
            # 1e-4 m: Bullet's GJK/EPA on a cylinder; a default 1 mm margin would fail this
            np.testing.assert_allclose(got, want, atol=1e-4)
            assert min(got) < 0.0 < max(got)
        world.move_human([[-5.0, 0.0, 0.0]])
        assert world.distances(max_distance=0.5)[0] == 0.5


# -- isolation and validation -------------------------------------------------------------


def test_two_worlds_are_independent() -> None:
    robot = RobotModel.from_urdf(UR5)
    probe = np.array([[-0.2, 0.0, 0.03], [0.5, 0.1, 0.4]])
    with PyBulletWorld(robot, [0.05, 0.05], dt=DT) as a:
        a.set_configuration(UR5_Q0)
        a.move_human(probe)
        d_a = a.distances()
        with PyBulletWorld(robot, [0.05, 0.05], dt=DT) as b:
            assert b.client_id != a.client_id
            b.set_configuration(np.zeros(6))
            b.move_human(probe[::-1])
            b.drive(np.ones(6))
            assert not np.allclose(b.distances(), d_a)
            np.testing.assert_array_equal(a.distances(), d_a)
            np.testing.assert_array_equal(a.state().q, UR5_Q0)
        np.testing.assert_array_equal(a.distances(), d_a)  # b closed, a still works
    with pytest.raises(ModelError, match="closed"):
        a.distances()


@pytest.mark.parametrize(
    ("call", "fragment"),
    [
        (lambda w: w.set_configuration(np.zeros(5)), "6 finite values"),
        (lambda w: w.set_configuration([0.0, 0.0, np.nan, 0.0, 0.0, 0.0]), "finite"),
        (lambda w: w.move_human(np.zeros((2, 3))), "(1, 3)"),
        (lambda w: w.distances(max_distance=0.0), "max_distance"),
        (lambda w: make_plant(w, "dynamc"), "kinematic"),
        (lambda w: world_logger(w, np.zeros((10, 2, 3))), "(T, 1, 3)"),
    ],
    ids=["q_length", "q_nan", "positions_shape", "max_distance", "mode", "logger_shape"],
)
def test_bad_inputs_raise_model_errors(call: Any, fragment: str) -> None:
    with (
        PyBulletWorld(RobotModel.from_urdf(UR5), [0.05], dt=DT) as world,
        pytest.raises(ModelError) as info,
    ):
        call(world)
    assert fragment in str(info.value)


@pytest.mark.parametrize(
    ("radii", "dt"), [([0.0], DT), ([np.inf], DT), ([0.05], 0.0), ([0.05], np.nan)]
)
def test_bad_world_settings_raise_model_errors(radii: list[float], dt: float) -> None:
    with pytest.raises(ModelError):
        PyBulletWorld(RobotModel.from_urdf(UR5), radii, dt=dt)


# -- plants -------------------------------------------------------------------------------


def test_kinematic_plant_is_the_loops_plant() -> None:
    with PyBulletWorld(RobotModel.from_urdf(UR5), [0.05], dt=DT) as world:
        plant = make_plant(world, "kinematic")
        rng = np.random.default_rng(0)
        q, qd, qdd = rng.normal(size=(3, 6))
        got = plant.step(q, qd, qdd)
        want = KinematicPlant(DT).step(q, qd, qdd)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
        np.testing.assert_allclose(got[1], qd + qdd * DT)
        np.testing.assert_allclose(got[0], q + (qd + qdd * DT) * DT)


def test_dynamic_plant_tracks_a_constant_joint_velocity() -> None:
    v = np.array([0.3, -0.2, 0.4, 0.5, -0.5, 0.6])  # rad/s
    with PyBulletWorld(RobotModel.from_urdf(UR5), [0.05], dt=DT, gravity=True) as world:
        plant = DynamicPlant(world)
        q, qd = UR5_Q0.copy(), np.zeros(6)
        for k in range(60):
            qdd = np.clip((v - qd) / DT, -40.0, 40.0)  # the cell's acceleration limit
            q_next, qd_next = plant.step(q, qd, qdd)
            # PyBullet integrates semi-implicitly, like the kinematic plant
            np.testing.assert_allclose(q_next, q + qd_next * DT, atol=1e-9)
            q, qd = q_next, qd_next
            if k >= 20:  # 0.6 rad/s at 40 rad/s^2 takes 8 steps
                np.testing.assert_allclose(qd, v, atol=1e-4)
        assert not any(plant.saturated)
        assert max(plant.tracking_error[20:]) < 1e-4  # PyBullet's default solver: ~1e-3


def test_dynamic_plant_reports_an_effort_limit_it_cannot_beat(tmp_path: Path) -> None:
    robot = RobotModel.from_urdf(_toy_urdf(tmp_path, effort1=0.01, effort2=0.01))
    with PyBulletWorld(robot, [0.05], dt=DT, gravity=False) as world:
        plant = DynamicPlant(world)
        q, qd = np.zeros(2), np.zeros(2)
        for _ in range(10):  # 10 rad/s^2 on ~0.5 kg m^2 needs ~5 N m, not 0.01 N m
            q, qd = plant.step(q, qd, np.full(2, 10.0))
        assert all(plant.saturated)
        assert qd[0] < 0.1 * 10.0 * 10 * DT
        assert min(plant.tracking_error) > 0.01


def test_dynamic_robot_passes_through_a_person_and_the_contact_is_measured(
    tmp_path: Path,
) -> None:
    robot = RobotModel.from_urdf(_toy_urdf(tmp_path, effort1=50.0, effort2=50.0))
    with PyBulletWorld(robot, [0.08], dt=DT, gravity=False) as world:
        plant = DynamicPlant(world)
        on_step, series = world_logger(world, np.tile([[[0.0, 0.9, 0.0]]], (400, 1, 1)))
        q, qd = np.zeros(2), np.array([2.0, 0.0])  # the tip sweeps through the sphere at y
        for k in range(400):
            on_step(k, q)
            q, qd = plant.step(q, qd, np.zeros(2))
        assert np.nanmin(series) < -0.1  # deep inside: the sphere did not push back
        np.testing.assert_allclose(qd, [2.0, 0.0], atol=1e-3)
        assert q[0] > 1.5  # past pi/2, where the tip crossed the sphere


def test_dynamic_plant_resets_to_a_state_it_did_not_produce() -> None:
    with PyBulletWorld(RobotModel.from_urdf(UR5), [0.05], dt=DT, gravity=False) as world:
        plant = DynamicPlant(world)
        plant.step(UR5_Q0, np.zeros(6), np.zeros(6))
        q, qd = plant.step(UR5_Q0 + 0.1, np.full(6, 0.2), np.zeros(6))
        np.testing.assert_allclose(qd, 0.2, atol=1e-3)  # not ~0: the step started at 0.2
        np.testing.assert_allclose(q, UR5_Q0 + 0.1 + qd * DT, atol=1e-9)


# -- logging hook and a full loop run on the paper cell ----------------------------------


def test_logger_sets_the_state_moves_the_spheres_and_fills_rows() -> None:
    robot = RobotModel.from_urdf(UR5)
    T = 5
    positions = np.stack([[[-0.2 - 0.01 * k, 0.0, 0.03]] for k in range(T)])  # (T, 1, 3)
    with PyBulletWorld(robot, [0.05], dt=DT) as world:
        on_step, series = world_logger(world, positions)
        assert series.shape == (T, 1, len(world.link_names)) and np.isnan(series).all()
        for k in range(3):
            q = UR5_Q0 + 0.01 * k
            on_step(k, q)
            np.testing.assert_array_equal(world.state().q, q)
        nearest = series[:3, 0].min(axis=1)
        np.testing.assert_allclose(nearest, 0.2 + 0.01 * np.arange(3) - 0.125, atol=1e-4)
        extra = geometric_extra(series, ["arm"], 3, world.link_names)
        assert extra["geom_d.arm"].shape == (3,)
        np.testing.assert_array_equal(extra["geom_d.arm"], nearest)
        # one series per link that came within the query distance, named by the link
        links = {k for k in extra if k.startswith("geom_link_d.arm@")}
        assert links and all(k.split("@", 1)[1] in world.link_names for k in links)
        per_link = np.min([extra[k] for k in links], axis=0)
        np.testing.assert_array_equal(per_link, nearest)
        with pytest.raises(ModelError, match="not logged at 2 of 5"):
            geometric_extra(series, ["arm"], 5)
        with pytest.raises(ModelError, match="outside"):
            on_step(T, UR5_Q0)


@pytest.fixture(scope="module")
def small_cell(tmp_path_factory: pytest.TempPathFactory) -> Cell:
    """The paper cell with 4 ellipses per covering (fast to build), URDF by absolute path."""
    data = yaml.safe_load((REPO / "cells" / "ur5_paper.yaml").read_text())
    data["robot"]["urdf"] = str(UR5)
    data["safety"]["ellipses"] = 4
    path = tmp_path_factory.mktemp("cell") / "ur5_small.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_cell(path)


@pytest.fixture(scope="module")
def paper_run(small_cell: Cell) -> tuple[RunSpec, HumanTrack, CoveringCache]:
    cell = small_cell
    frame_ids, task_point = task_frame_index(cell)
    truth, seen = human_motion(cell, 1.0, 0)
    track = human_track(truth, seen, [r.id for r in cell.regions])
    # the controller sees the person 3 cm off: the geometry must use the true positions
    shift = np.array([0.03, 0.0, 0.0])
    track = dataclasses.replace(track, seen_position=track.true_position + shift)
    c = cell.spec.controller
    spec = RunSpec(
        method=Zcbf(), robot=cell.robot, frame_ids=frame_ids, task_point=task_point,
        reference=build_reference(cell, frame_ids, task_point), q0=cell.initial_q, dt=c.dt,
        kp=c.kp, kd=c.kd, horizon_steps=250, gamma=15.0,
    )  # fmt: skip
    return spec, track, CoveringCache(cell.spec.safety.ellipses)


def test_kinematic_run_in_pybullet_is_the_plain_run_plus_true_geometry(
    small_cell: Cell, paper_run: tuple[RunSpec, HumanTrack, CoveringCache]
) -> None:
    spec, track, cache = paper_run
    safety = make_filter(small_cell, 15.0, enabled=True, solver="daqp", cache=cache)
    log = run_in_pybullet(spec, safety, track, small_cell, mode="kinematic")
    safety = make_filter(small_cell, 15.0, enabled=True, solver="daqp", cache=cache)
    plain = run(spec, safety, track, KinematicPlant(spec.dt))
    np.testing.assert_array_equal(log.q, plain.q)
    geom = log.extra["geom_d.arm"]
    assert {k for k in log.extra if not k.startswith(("geom_link_d.", "geom_link_n."))} == {
        "geom_d.arm"
    }
    assert geom.shape == (log.steps,)
    assert np.all(np.isfinite(geom))
    # recomputed in a fresh world at the TRUE positions; the seen ones give other values
    with PyBulletWorld.from_cell(small_cell) as world:
        at_true, at_seen = [], []
        for k in range(0, log.steps, 25):
            world.set_configuration(log.q[k])
            world.move_human(track.true_position[k])
            at_true.append(world.distances()[0])
            world.move_human(track.seen_position[k])
            at_seen.append(world.distances()[0])
    np.testing.assert_allclose(geom[::25], at_true, atol=1e-12)
    assert np.min(np.abs(geom[::25] - np.array(at_seen))) > 1e-3


def test_dynamic_run_in_pybullet_follows_the_kinematic_one(
    small_cell: Cell, paper_run: tuple[RunSpec, HumanTrack, CoveringCache]
) -> None:
    spec, track, cache = paper_run
    spec = dataclasses.replace(spec, horizon_steps=150)
    safety = make_filter(small_cell, 15.0, enabled=True, solver="daqp", cache=cache)
    log = run_in_pybullet(spec, safety, track, small_cell, mode="dynamic")
    safety = make_filter(small_cell, 15.0, enabled=True, solver="daqp", cache=cache)
    plain = run(spec, safety, track, KinematicPlant(spec.dt))
    assert {k for k in log.extra if not k.startswith(("geom_link_d.", "geom_link_n."))} == {
        "geom_d.arm",
        "dyn.saturated",
        "dyn.tracking_error_rad_s",
    }
    assert log.extra["dyn.saturated"].sum() == 0
    assert log.extra["dyn.tracking_error_rad_s"].max() < 1e-4
    assert np.max(np.abs(log.x_task - plain.x_task)) < 1e-4  # m
    assert not np.array_equal(log.q, plain.q)  # really a different plant


def test_open_session_uses_the_cells_mode_and_closes(small_cell: Cell) -> None:
    positions = np.zeros((3, 1, 3))
    with open_session(small_cell, positions) as session:
        assert small_cell.spec.sim.mode == "kinematic"
        assert isinstance(session.plant, KinematicPlant)
        world = session.world
    with pytest.raises(ModelError, match="closed"):
        world.state()
    with pytest.raises(ModelError, match=r"sim\.mode"):
        open_session(small_cell, positions, mode="mujoco")


def test_a_bad_sensing_bound_is_refused_once_before_the_run(
    small_cell: Cell, paper_run: tuple[RunSpec, HumanTrack, CoveringCache]
) -> None:
    """The loop checks the whole (T, R) sensing bound before the first step (then sets it
    unchecked each step): a NaN or a negative bound anywhere, or a short series, is refused."""
    spec, track, cache = paper_run
    T, R = track.steps, track.true_position.shape[1]
    for bad, match in (
        (np.full((T, R), np.nan), "finite"),
        (np.full((T, R), -0.01), ">= 0"),
        (np.zeros((spec.horizon_steps - 1, R)), r"\(T, R\)"),
    ):
        safety = make_filter(small_cell, 15.0, enabled=True, solver="daqp", cache=cache)
        with pytest.raises(ModelError, match=match):
            run(spec, safety, dataclasses.replace(track, seen_bound=bad), KinematicPlant(DT))
    good = np.full((T, R), 0.01)  # 1 cm: the controller's radii grow by it, the checks' not
    safety = make_filter(small_cell, 15.0, enabled=True, solver="daqp", cache=cache)
    run(spec, safety, dataclasses.replace(track, seen_bound=good), KinematicPlant(DT))
    np.testing.assert_array_equal(
        safety.control_radius, safety.pairs.radius + 0.01 * np.ones_like(safety.pairs.radius)
    )


def test_the_methods_reference_sees_this_steps_sensing_bound(
    small_cell: Cell, paper_run: tuple[RunSpec, HumanTrack, CoveringCache]
) -> None:
    """SSM's separation uses the filter's radii in ``reference``: they must already hold
    step k's widening there (they held step k - 1's before)."""
    spec, track, cache = paper_run
    T, R = track.steps, track.true_position.shape[1]
    bound = np.tile((np.arange(T) % 7 * 0.002)[:, None], (1, R))  # changes every step
    seen: list[np.ndarray] = []

    class Recording:
        def __init__(self, inner: Any) -> None:
            self.inner = inner

        def __getattr__(self, name: str) -> Any:
            return getattr(self.inner, name)

        def reference(self, state: Any) -> Any:
            seen.append(state.safety.control_radius.copy())
            return self.inner.reference(state)

    class Method:
        def __init__(self, inner: Any) -> None:
            self.inner = inner

        def __getattr__(self, name: str) -> Any:
            return getattr(self.inner, name)

        def start(self, *args: Any) -> Recording:
            return Recording(self.inner.start(*args))

    safety = make_filter(small_cell, 15.0, enabled=True, solver="daqp", cache=cache)
    base = safety.pairs.radius.copy()
    traced = dataclasses.replace(spec, method=Method(spec.method))
    log = run(traced, safety, dataclasses.replace(track, seen_bound=bound), KinematicPlant(DT))
    assert len(seen) == log.steps > 10
    for k, radius in enumerate(seen):
        np.testing.assert_array_equal(radius, base + bound[k, safety.pairs.region_index])
