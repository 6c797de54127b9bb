"""Spheres around every moving link (``control_points: auto``): containment, fewest, fallback."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet_data
import pytest

from isocert.errors import CellError, ModelError
from isocert.model.build import load_cell
from isocert.model.spheres import (
    PRISM_SIDES,
    build_sphere_model,
    chain_spheres,
    moving_links,
    read_link_shapes,
    sample_surface,
)

ROOT = Path(__file__).resolve().parents[1]
UR5 = ROOT / "cells" / "robots" / "ur5.urdf"
DATA = Path(pybullet_data.getDataPath())
ROBOTS = {
    "ur5": UR5,
    "panda": DATA / "franka_panda" / "panda.urdf",
    "iiwa": DATA / "kuka_iiwa" / "model.urdf",
    "xarm6": DATA / "xarm" / "xarm6_robot.urdf",
}


def _movable(urdf: Path) -> list[str]:
    joints = ET.parse(urdf).getroot().findall("joint")
    return [str(j.get("name")) for j in joints if j.get("type") != "fixed"]


def _outside(points: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> int:
    gap = np.linalg.norm(points[:, None, :] - centres[None], axis=2) - radii[None]
    return int(np.sum(np.min(gap, axis=1) > 1e-9))


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_fresh_surface_samples_lie_inside_the_spheres(name: str) -> None:
    """Independent of the build-time check: other seed, 5x the points, per link."""
    urdf = ROBOTS[name]
    if not urdf.is_file():
        pytest.skip(f"{urdf} not shipped by this pybullet_data")
    model = build_sphere_model(urdf, _movable(urdf), 0.02)
    links = moving_links(urdf, _movable(urdf))
    shapes = read_link_shapes(urdf, links)
    rng = np.random.default_rng(7)
    covered = {link.link: link for link in model.links}
    for link, (_, items) in shapes.items():
        if not items:
            assert link in model.links_without_geometry
            continue
        spheres = covered[link].spheres
        centres = np.array([s.center for s in spheres])
        radii = np.array([s.radius_m for s in spheres])
        for shape in items:
            pts = sample_surface(shape, 10_000, rng)
            assert _outside(pts, centres, radii) == 0, shape.label
        assert covered[link].max_overshoot_m <= 0.02 + 1e-9
    assert all(s.radius_m > 0 for s in model.spheres)


def test_shifted_spheres_miss_the_surface() -> None:
    """The containment check can fail: spheres moved 2 cm off the link lose surface points."""
    model = build_sphere_model(UR5, _movable(UR5), 0.02)
    forearm = next(link for link in model.links if link.link == "forearm_link")
    shape = read_link_shapes(UR5, ["forearm_link"])["forearm_link"][1][0]
    pts = sample_surface(shape, 5000, np.random.default_rng(1))
    centres = np.array([s.center for s in forearm.spheres])
    radii = np.array([s.radius_m for s in forearm.spheres])
    assert _outside(pts, centres, radii) == 0
    assert _outside(pts, centres + np.array([0.02, 0.0, 0.0]), radii) > 0


def test_ur5_links_and_counts() -> None:
    model = build_sphere_model(UR5, _movable(UR5), 0.02)
    assert [link.link for link in model.links] == [
        "shoulder_link",
        "upper_arm_link",
        "forearm_link",
        "wrist_1_link",
        "wrist_2_link",
        "wrist_3_link",
    ]
    assert model.links_without_geometry == ("ee_link", "tool0")
    assert model.visual_fallback_links == ()
    assert all(link.source == "collision" for link in model.links)
    assert model.mesh_reader.startswith("trimesh ")


def test_cylinder_count_matches_the_closed_form() -> None:
    """Greedy slabs on a cylinder (radius r, length L): a slab of length l has R =
    sqrt(rc^2 + l^2/4) with rc = r / cos(pi/k) (the circumscribed prism), so
    R - rc <= eps gives l <= 2 sqrt((rc + eps)^2 - rc^2) and N = ceil(L / l)."""
    r, L = 0.045, 0.39225
    rc = r / math.cos(math.pi / PRISM_SIDES)
    a = 2 * math.pi * np.arange(PRISM_SIDES) / PRISM_SIDES
    ring = np.column_stack([rc * np.cos(a), rc * np.sin(a)])
    prism = np.vstack([np.column_stack([ring, np.full(PRISM_SIDES, z)]) for z in (0.0, L)])
    for eps in (0.005, 0.01, 0.02, 0.04):
        made = chain_spheres(prism, np.array([0.0, 0.0, 1.0]), eps)
        slab = 2 * math.sqrt((rc + eps) ** 2 - rc**2)
        assert len(made) == math.ceil(L / slab - 1e-6), eps
        for centre, radius, over in made:
            assert over <= eps + 1e-9
            assert abs(centre[0]) < 1e-9 and abs(centre[1]) < 1e-9
            assert radius >= rc


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_fewest_spheres_never_grow_with_the_overshoot(name: str) -> None:
    urdf = ROBOTS[name]
    counts = [
        len(build_sphere_model(urdf, _movable(urdf), eps).spheres)
        for eps in (0.005, 0.01, 0.02, 0.04, 0.08)
    ]
    assert counts == sorted(counts, reverse=True)
    assert counts[0] > counts[-1]


def _urdf(tmp_path: Path, link_body: str) -> Path:
    text = f"""<robot name="t">
  <link name="base"/>
  <link name="arm">{link_body}</link>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="10"/></joint>
</robot>"""
    path = tmp_path / "t.urdf"
    path.write_text(text)
    return path


def test_visual_fallback_is_used_and_said(tmp_path: Path) -> None:
    urdf = _urdf(
        tmp_path,
        '<visual><origin xyz="0 0 0.1"/><geometry><box size="0.05 0.05 0.2"/></geometry></visual>',
    )
    model = build_sphere_model(urdf, ["j"], 0.02)
    assert model.visual_fallback_links == ("arm",)
    (link,) = model.links
    assert link.source == "visual" and link.shapes == ("arm <visual>[0] box",)
    centres = np.array([s.center for s in link.spheres])
    assert np.all(centres[:, 2] > 0.0) and np.all(centres[:, 2] < 0.2)


def test_collision_wins_over_visual(tmp_path: Path) -> None:
    urdf = _urdf(
        tmp_path,
        '<visual><geometry><box size="1 1 1"/></geometry></visual>'
        '<collision><geometry><sphere radius="0.03"/></geometry></collision>',
    )
    (link,) = build_sphere_model(urdf, ["j"], 0.02).links
    assert link.source == "collision"
    assert len(link.spheres) == 1 and link.spheres[0].radius_m == pytest.approx(0.03)


def test_capsule_is_contained(tmp_path: Path) -> None:
    urdf = _urdf(
        tmp_path,
        '<collision><origin rpy="1.5707963 0 0"/><geometry><capsule radius="0.04" '
        'length="0.3"/></geometry></collision>',
    )
    (link,) = build_sphere_model(urdf, ["j"], 0.01).links
    assert len(link.spheres) >= 4
    centres = np.array([s.center for s in link.spheres])
    assert np.ptp(centres[:, 1]) > 0.2  # the chain runs along y (rpy turned z onto y)


def test_unknown_geometry_is_a_cell_error(tmp_path: Path) -> None:
    urdf = _urdf(tmp_path, '<collision><geometry><cone radius="0.1"/></geometry></collision>')
    with pytest.raises(ModelError, match=r"<collision>\[0\]: unknown geometry <cone>"):
        build_sphere_model(urdf, ["j"], 0.02)
    cell = tmp_path / "cell.yaml"
    cell.write_text(
        "schema_version: 1\nname: t\nrobot:\n  urdf: t.urdf\n  control_points: auto\n"
        "human:\n  regions: [{id: hand, region: hands_and_fingers}]\n"
        "  motion: {type: static, position: [0.5, 0, 0.5]}\n"
        "task:\n  frame: arm\n  joint_waypoints: [[0], [1]]\n  durations: [1, 1]\n"
    )
    with pytest.raises(CellError) as info:
        load_cell(cell)
    assert info.value.key_path == "robot.control_points[0]"
    assert "unknown geometry <cone>" in str(info.value) and str(cell) in str(info.value)


def test_bad_overshoot_and_missing_mesh(tmp_path: Path) -> None:
    urdf = _urdf(
        tmp_path, '<collision><geometry><mesh filename="nope.stl"/></geometry></collision>'
    )
    with pytest.raises(ModelError, match=r"mesh .nope\.stl. not found"):
        build_sphere_model(urdf, ["j"], 0.02)
    with pytest.raises(ModelError, match="overshoot"):
        build_sphere_model(UR5, _movable(UR5), 0.0)


def test_auto_control_points_follow_their_links() -> None:
    cell = load_cell(ROOT / "cells" / "ur5_paper_whole_body.yaml")
    names = [c.frame for c in cell.control_points]
    assert names[0] == "tool0"  # the explicit tool point stays first (the task frame)
    assert "forearm_link.s0" in names and "wrist_2_link.s0" in names
    assert cell.sphere_model is not None
    # the two spheres on the shoulder pan axis never move: no control points
    assert cell.sphere_model.fixed_spheres == ("shoulder_link.s0", "shoulder_link.s1")
    assert "shoulder_link.s0" not in names and "shoulder_link.s2" in names
    assert len(cell.control_points) == 1 + len(cell.sphere_model.spheres) - 2
    robot, q = cell.robot, cell.initial_q
    rng = np.random.default_rng(3)
    for _ in range(3):
        qs = q + rng.uniform(-0.5, 0.5, q.shape)
        for cp in cell.control_points[1:]:
            assert cp.auto and cp.link
            link_pos = robot.forward_position(qs, robot.frame_id(cp.link))
            pos = robot.forward_position(qs, cp.frame_id)
            # same orientation as the link: the offset's length is kept in the world
            assert np.linalg.norm(pos - link_pos) == pytest.approx(np.linalg.norm(cp.offset_m))


def test_bare_auto_needs_a_task_frame(tmp_path: Path) -> None:
    text = (ROOT / "cells" / "ur5_paper_whole_body.yaml").read_text()
    text = text.replace("robots/ur5.urdf", str(UR5))
    text = re.sub(r"  control_points:\n(    - .*\n)+", "  control_points: auto\n", text)
    assert "control_points: auto\n" in text
    path = tmp_path / "c.yaml"
    path.write_text(text)
    assert load_cell(path).control_points[0].frame == "shoulder_link.s2"  # task.frame: tool0
    path.write_text(text.replace("  frame: tool0\n", ""))
    with pytest.raises(CellError) as info:
        load_cell(path)
    assert info.value.key_path == "task.frame"


def test_sphere_figure_draws_the_auto_spheres(tmp_path: Path) -> None:
    from dataclasses import replace

    from isocert.report.figures_spheres import figure_spheres, sphere_images

    whole = load_cell(ROOT / "cells" / "ur5_paper_whole_body.yaml")
    tool_only = replace(whole, control_points=whole.control_points[:1], sphere_model=None)
    with_auto = sphere_images(whole, crop=False)
    without = sphere_images(tool_only, crop=False)
    assert len(with_auto) == 2
    for (_, a), (_, b) in zip(with_auto, without, strict=True):
        assert a.shape == b.shape  # the camera frames the robot, not the spheres
        changed = np.any(np.abs(a.astype(int) - b.astype(int)) > 30, axis=2)
        assert changed.mean() > 0.05  # the blue spheres cover much of the arm
    png = figure_spheres(whole, tmp_path)
    assert png.name == "robot_spheres.png" and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
