"""Malformed URDFs and URDF paths are bad input: exit 2 naming the URDF, the link and the value.

Pinocchio (urdfdom) only prints an error for ``<mass value="8,393"/>`` and drops the link's
inertial (m_r 4.30 kg instead of 8.50 kg); these cases are written afresh from the bundled UR5
with one mutation each.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pybullet_data
import pytest
from test_cell import UR5_URDF, bundled, write_cell
from test_cli_input import assert_bad_input, run

import isocert.model.robot_urdf as robot_module
from isocert.errors import CellError, ModelError, UrdfError
from isocert.model.build import load_cell
from isocert.model.robot import RobotModel, resolve_urdf_path

UPPER_ARM_MASS = '<mass value="8.393"/>'


def ur5_with(tmp_path: Path, old: str, new: str, name: str = "ur5.urdf") -> Path:
    text = UR5_URDF.read_text(encoding="utf-8")
    assert text.count(old) >= 1, old
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def cell_for(tmp_path: Path, urdf: str) -> Path:
    data = bundled()
    data["robot"]["urdf"] = urdf
    data["robot"].pop("effective_mass")  # m_r from the URDF masses: M/2 + m_l
    return write_cell(tmp_path, data)


@pytest.mark.parametrize(
    ("value", "fragment"),
    [
        pytest.param("8,393", "'8,393'", id="decimal_comma"),
        pytest.param("nan", "'nan'", id="nan"),
        pytest.param("inf", "'inf'", id="inf"),
        pytest.param("1_0", "'1_0'", id="underscore"),
        pytest.param("", "''", id="empty"),
        pytest.param("8.393 kg", "'8.393 kg'", id="unit_text"),
        pytest.param("-8.393", "'-8.393'>: a link mass from 0 to 10000 kg", id="negative"),
        pytest.param("1e308", "'1e+308'>: a link mass from 0 to 10000 kg", id="huge"),
        pytest.param("1e999", "not finite", id="overflow"),
    ],
)
def test_malformed_link_mass_is_bad_input(value: str, fragment: str, tmp_path: Path) -> None:
    urdf = ur5_with(tmp_path, UPPER_ARM_MASS, f'<mass value="{value}"/>')
    cell = cell_for(tmp_path, str(urdf))
    with pytest.raises(CellError) as info:
        load_cell(cell)
    assert info.value.key_path == "robot.urdf"
    assert str(urdf) in info.value.expected
    assert "link 'upper_arm_link'" in info.value.expected
    assert fragment in info.value.expected
    err = assert_bad_input(run("validate", str(cell)), str(cell), "robot.urdf", "upper_arm_link")
    assert fragment in err


def test_bad_mass_is_refused_even_with_joints_listed(tmp_path: Path) -> None:
    """The URDF, not robot.joints, is at fault (the key must say so)."""
    urdf = ur5_with(tmp_path, UPPER_ARM_MASS, '<mass value="8,393"/>')
    data = bundled()
    data["robot"]["urdf"] = str(urdf)
    data["robot"]["joints"] = [
        "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
        "wrist_1_joint", "wrist_2_joint", "wrist_3_joint",
    ]  # fmt: skip
    with pytest.raises(CellError) as info:
        load_cell(write_cell(tmp_path, data))
    assert info.value.key_path == "robot.urdf"


def test_the_mass_pinocchio_reads_is_the_one_checked(tmp_path: Path) -> None:
    """'+8.393e0' is a valid number: the model has the same 16.9939 kg as the original."""
    urdf = ur5_with(tmp_path, UPPER_ARM_MASS, '<mass value=" +8.393e0 "/>')
    assert RobotModel.from_urdf(urdf).moving_mass_kg == pytest.approx(16.9939, abs=1e-12)
    assert load_cell(cell_for(tmp_path, str(urdf))).robot_mass_kg == pytest.approx(16.9939 / 2)


@pytest.mark.parametrize(
    ("old", "new", "fragment"),
    [
        pytest.param(
            'iyy="0.132451"', 'iyy="0,132451"', "<inertia iyy='0,132451'>", id="inertia_comma"
        ),
        pytest.param('iyy="0.132451"', 'iyy="-0.1"', "must be >= 0", id="inertia_negative"),
        pytest.param(
            '<origin xyz="0 0 0.2125" rpy="0 0 0"/>\n      <mass',
            '<origin xyz="0 0.2125" rpy="0 0 0"/>\n      <mass',
            "3 numbers",
            id="origin_two_values",
        ),
        pytest.param(
            '<cylinder radius="0.054" length="0.425"/>',
            '<cylinder radius="nan" length="0.425"/>',
            "<cylinder radius='nan'>",
            id="collision_radius_nan",
        ),
    ],
)
def test_malformed_link_numbers_are_bad_input(
    old: str, new: str, fragment: str, tmp_path: Path
) -> None:
    urdf = ur5_with(tmp_path, old, new)
    with pytest.raises(UrdfError) as info:
        RobotModel.from_urdf(urdf)
    assert "link 'upper_arm_link'" in str(info.value)
    assert fragment in str(info.value)


def test_joint_origin_with_commas_names_the_joint(tmp_path: Path) -> None:
    urdf = ur5_with(tmp_path, 'xyz="0 0 0.089159"', 'xyz="0, 0, 0.089159"')
    with pytest.raises(UrdfError, match=r"joint 'shoulder_pan_joint' has <origin xyz="):
        RobotModel.from_urdf(urdf)


def test_inertial_without_mass_is_bad_input(tmp_path: Path) -> None:
    urdf = ur5_with(tmp_path, UPPER_ARM_MASS, "")
    with pytest.raises(UrdfError, match=r"link 'upper_arm_link' has an <inertial> without <mass"):
        RobotModel.from_urdf(urdf)


def test_a_link_pinocchio_drops_is_caught_by_the_mass_total(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Defence in depth: were a malformed mass to slip past the check, urdfdom would drop the
    link's inertial; the total-mass cross-check refuses the model instead of a robot 8.4 kg
    lighter. (The check is replaced by one that only sums the masses it can read.)"""
    urdf = ur5_with(tmp_path, UPPER_ARM_MASS, '<mass value="8,393"/>')
    monkeypatch.setattr(robot_module, "check_urdf", lambda root, path: 4.0 + 16.9939)
    with pytest.raises(UrdfError, match=r"Pinocchio built 12\.6009 kg .* lists 20\.9939 kg"):
        RobotModel.from_urdf(urdf)


def test_missing_mesh_is_bad_input(tmp_path: Path) -> None:
    urdf = ur5_with(
        tmp_path,
        '<geometry><cylinder radius="0.054" length="0.425"/></geometry>',
        '<geometry><mesh filename="package://meshes/upper_arm.stl"/></geometry>',
    )
    cell = cell_for(tmp_path, str(urdf))
    err = assert_bad_input(run("validate", str(cell)), str(cell), "robot.urdf", "upper_arm_link")
    assert "mesh file 'package://meshes/upper_arm.stl' not found" in err
    # The same URDF with the mesh in place (beside it, PyBullet's package:// lookup) loads.
    (tmp_path / "meshes").mkdir()
    shutil.copy(Path(pybullet_data.getDataPath()) / "cube.obj", tmp_path / "meshes/upper_arm.stl")
    assert load_cell(cell).robot.n == 6


def test_mesh_in_a_parent_folder_is_found(tmp_path: Path) -> None:
    (tmp_path / "meshes").mkdir()
    shutil.copy(Path(pybullet_data.getDataPath()) / "cube.obj", tmp_path / "meshes/arm.obj")
    (tmp_path / "urdf").mkdir()
    urdf = ur5_with(
        tmp_path / "urdf",
        '<geometry><cylinder radius="0.054" length="0.425"/></geometry>',
        '<geometry><mesh filename="meshes/arm.obj"/></geometry>',
    )
    assert RobotModel.from_urdf(urdf).n == 6


def test_panda_with_its_package_meshes_loads() -> None:
    path = resolve_urdf_path("pybullet_data://franka_panda/panda.urdf", Path("."))
    assert RobotModel.from_urdf(path).n == 9


def test_doctype_and_entities_are_refused(tmp_path: Path) -> None:
    """A billion-laughs URDF is refused before any expansion."""
    lol = "".join(
        f'<!ENTITY l{i} "{("&l" + str(i - 1) + ";") * 10 if i else "lol"}">' for i in range(10)
    )
    text = UR5_URDF.read_text(encoding="utf-8").replace(
        '<robot name="ur5">', f'<!DOCTYPE robot [{lol}]>\n<robot name="&l9;">', 1
    )
    text = text.replace('<?xml version="1.0"?>\n', "", 1)
    urdf = tmp_path / "lol.urdf"
    urdf.write_text('<?xml version="1.0"?>\n' + text, encoding="utf-8")
    with pytest.raises(UrdfError, match="DOCTYPE"):
        RobotModel.from_urdf(urdf)


def test_urdf_that_is_not_a_regular_file(tmp_path: Path) -> None:
    fifo = tmp_path / "robot.urdf"
    os.mkfifo(fifo)
    with pytest.raises(ModelError, match="not a regular file"):
        resolve_urdf_path(str(fifo), tmp_path)
    cell = cell_for(tmp_path, str(fifo))
    assert_bad_input(run("validate", str(cell)), str(cell), "robot.urdf", "not a regular file")


@pytest.mark.parametrize(
    "spec",
    [
        pytest.param("robots/ur5\x00.urdf", id="nul"),
        pytest.param("robots/ur5\x1b[2J.urdf", id="escape"),
        pytest.param("robots/ur5\u202e.urdf", id="bidi_override"),
    ],
)
def test_urdf_path_with_a_control_character(spec: str, tmp_path: Path) -> None:
    with pytest.raises(ModelError, match=r"control character U\+"):
        resolve_urdf_path(spec, tmp_path)
    cell = tmp_path / "cell.yaml"
    data = bundled()
    data["robot"]["urdf"] = spec
    write_cell(tmp_path, data)
    err = assert_bad_input(run("validate", str(cell)), str(cell), "robot.urdf", "control")
    assert "\x00" not in err and "\x1b" not in err and "\u202e" not in err


@pytest.mark.parametrize(
    "spec",
    [
        "pybullet_data://../../../../../../etc/passwd",
        "pybullet_data://franka_panda/../../isocert/cells/robots/ur5.urdf",
        "pybullet_data:///etc/passwd",
    ],
)
def test_pybullet_data_path_may_not_leave_the_package(spec: str, tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="leaves pybullet_data"):
        resolve_urdf_path(spec, tmp_path)
    data = bundled()
    data["robot"]["urdf"] = spec
    cell = write_cell(tmp_path, data)
    assert_bad_input(run("validate", str(cell)), str(cell), "robot.urdf", "leaves pybullet_data")


def test_pybullet_data_path_inside_the_package_with_dots_is_fine() -> None:
    path = resolve_urdf_path("pybullet_data://franka_panda/../kuka_iiwa/model.urdf", Path("."))
    assert path == (Path(pybullet_data.getDataPath()) / "kuka_iiwa/model.urdf").resolve()


def test_link_name_with_a_control_character(tmp_path: Path) -> None:
    urdf = ur5_with(tmp_path, 'name="upper_arm_link">', 'name="upper_arm_link&#x202E;">')
    with pytest.raises(UrdfError, match="without control or format characters"):
        RobotModel.from_urdf(urdf)
