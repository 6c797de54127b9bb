"""Body segments as chains of spheres (recorded and synthetic), the `body: upper_body` preset,
and KTH-style takes of one CSV file per segment (issue 11, human side)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from isocert.cli import app
from isocert.errors import CellError
from isocert.human.chains import count_for_length, fractions
from isocert.model.build import load_cell
from isocert.sim.scenario import motion_source

REPO = Path(__file__).resolve().parents[1]
UR5 = str(REPO / "cells" / "robots" / "ur5.urdf")
runner = CliRunner()


def _cell(human: dict[str, Any]) -> dict[str, Any]:
    return {
        "schema_version": 1,
        "name": "chains",
        "robot": {
            "urdf": UR5,
            "initial_q": [0, -1.57, 1.57, -1.57, -1.57, 0],
            "joint_velocity_limit": 1.8,
            "effective_mass": 10,
            "control_points": [{"frame": "tool0", "radius": 0.05}],
        },
        "human": human,
        "task": {
            "waypoints": [[0.49, 0.11, 0.43], [0.49, -0.35, 0.43]],
            "speed": 0.8,
            "acceleration": 4.0,
        },
        "sim": {"methods": ["nominal", "zcbf"]},
    }


def _write(tmp_path: Path, data: dict[str, Any], name: str = "cell.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def _vicon(shared_dir: Path) -> str:
    return str(shared_dir / "data" / "human_motion" / "vicon" / "HumanRobotHandover" / "0.csv")


# ------------------------------------------------------------------------- arithmetic


def test_fractions_and_counts() -> None:
    np.testing.assert_array_equal(fractions(3), [0.0, 0.5, 1.0])
    assert count_for_length(0.25, 0.04) == 8  # 7 gaps of 0.0357 m <= 0.04 m; 6 would be 0.0417
    assert count_for_length(0.2, 0.05) == 5  # exactly 4 gaps of 0.05 m
    assert count_for_length(0.01, 0.05) == 2  # both ends at least


# ------------------------------------------------------------------------- synthetic


def test_synthetic_segment_moves_rigidly(tmp_path: Path) -> None:
    human = {
        "regions": [
            {"id": "hand", "region": "hands_and_fingers", "radius": 0.05},
            {"id": "forearm", "region": "lower_arms_and_wrist_joints", "radius": 0.04},
        ],
        "motion": {
            "type": "periodic",
            "center": [0.49, -0.12, 0.39],
            "amplitude": [0.25, 0.0, 0.0],
            "period": 3.9,
            "offsets": {"hand": [-0.08, 0.0, 0.0]},
            "segments": {
                "forearm": {"along": [[0.0, 0.0, 0.0], [0.25, 0.0, 0.1]], "spacing": 0.04}
            },
        },
        "sensing": {"rate_hz": 500, "noise_std": 0.0},
    }
    cell = load_cell(_write(tmp_path, _cell(human)))
    # |(0.25, 0, 0.1)| = 0.269 m at <= 0.04 m: 8 spheres (7 gaps of 0.0385 m)
    ids = [r.id for r in cell.regions]
    assert ids == ["hand"] + [f"forearm.s{k}" for k in range(8)]
    forearm = cell.regions[1].limits
    assert all(r.limits.v_pfl_m_s == forearm.v_pfl_m_s for r in cell.regions[1:])
    assert all(r.radius_m == 0.04 for r in cell.regions[1:])
    src = motion_source(cell, 0)
    t = np.array([0.0, 0.4, 1.3])
    pos, vel = src.sample(t)[0], src.sample(t)[1]
    centre = np.array([0.49, -0.12, 0.39])[None] + np.outer(
        np.sin(2 * np.pi * t / 3.9), [0.25, 0, 0]
    )
    for k in range(8):
        expected = centre + (k / 7) * np.array([0.25, 0.0, 0.1])
        np.testing.assert_allclose(pos[:, 1 + k], expected, atol=1e-12)
        np.testing.assert_allclose(vel[:, 1 + k], vel[:, 0], atol=1e-12)  # rigid: one velocity
    np.testing.assert_allclose(pos[:, 0], centre + np.array([-0.08, 0.0, 0.0]), atol=1e-12)


def test_synthetic_segment_names_are_refused(tmp_path: Path) -> None:
    human = {
        "regions": [{"id": "forearm", "region": "lower_arms_and_wrist_joints"}],
        "motion": {
            "type": "static",
            "position": [0.5, 0.0, 0.4],
            "segments": {"forearm": {"along": ["right_elbow", "right_hand"]}},
        },
    }
    with pytest.raises(CellError) as err:
        load_cell(_write(tmp_path, _cell(human)))
    assert "human.motion" in str(err.value) and "two offsets" in str(err.value)


def test_synthetic_segment_of_an_unknown_region_is_refused(tmp_path: Path) -> None:
    human = {
        "regions": [{"id": "forearm", "region": "lower_arms_and_wrist_joints"}],
        "motion": {
            "type": "static",
            "position": [0.5, 0.0, 0.4],
            "segments": {"forarm": {"along": [[0, 0, 0], [0.2, 0, 0]]}},
        },
    }
    with pytest.raises(CellError) as err:
        load_cell(_write(tmp_path, _cell(human)))
    assert "human.motion.segments" in str(err.value) and "forarm" in str(err.value)


# ------------------------------------------------------------------------- recorded


@pytest.mark.suite  # the whole handover take of ../shared
def test_recorded_chain_interpolates_the_two_segments(tmp_path: Path, shared_dir: Path) -> None:
    base = {
        "type": "vicon_csv",
        "file": _vicon(shared_dir),
        "placement": {"offset": [0.944, 0.477, 0.184]},
    }
    plain = {
        "regions": [
            {"id": "elbow", "region": "lower_arms_and_wrist_joints"},
            {"id": "hand", "region": "hands_and_fingers"},
        ],
        "motion": {**base, "segments": {"elbow": "right_elbow", "hand": "right_hand"}},
    }
    chain = {
        "regions": [{"id": "r_forearm", "region": "lower_arms_and_wrist_joints", "radius": 0.045}],
        "motion": {
            **base,
            "segments": {"r_forearm": {"along": ["right_elbow", "right_hand"], "count": 5}},
        },
    }
    a = load_cell(_write(tmp_path, _cell(plain), "plain.yaml"))
    b = load_cell(_write(tmp_path, _cell(chain), "chain.yaml"))
    assert [r.id for r in b.regions] == [f"r_forearm.s{k}" for k in range(5)]
    t = np.linspace(0.0, 8.0, 41)
    pa, va = motion_source(a, 0).sample(t)[:2]
    pb, vb = motion_source(b, 0).sample(t)[:2]
    for k in range(5):
        w = k / 4
        np.testing.assert_allclose(pb[:, k], (1 - w) * pa[:, 0] + w * pa[:, 1], atol=1e-9)
        np.testing.assert_allclose(vb[:, k], (1 - w) * va[:, 0] + w * va[:, 1], atol=1e-9)
    # the shorthand [A, B] is the same chain with the default count (3)
    chain["motion"]["segments"] = {"r_forearm": ["right_elbow", "right_hand"]}
    c = load_cell(_write(tmp_path, _cell(chain), "short.yaml"))
    pc = motion_source(c, 0).sample(t)[0]
    assert pc.shape[1] == 3
    np.testing.assert_allclose(pc[:, 1], pb[:, 2], atol=1e-9)


@pytest.mark.suite  # the whole handover take of ../shared
def test_recorded_chain_errors_name_the_key(tmp_path: Path, shared_dir: Path) -> None:
    motion = {"type": "vicon_csv", "file": _vicon(shared_dir)}
    regions = [{"id": "arm", "region": "lower_arms_and_wrist_joints"}]
    cases = [
        ({"arm": {"along": ["right_elbow", "right_hand"], "spacing": 0.05}}, "give `count`"),
        (
            {"arm": {"along": ["right_elbow", "right_hand"], "count": 3, "spacing": 0.05}},
            "not both",
        ),
        (
            {"arm": {"along": ["right_elbow", "right_hand"], "count": 1}},
            "greater than or equal to 2",
        ),
        ({"arm": ["right_elbow", "rigth_hand"]}, "rigth_hand"),
    ]
    for i, (segments, expected) in enumerate(cases):
        data = _cell({"regions": regions, "motion": {**motion, "segments": segments}})
        path = _write(tmp_path, data, f"bad{i}.yaml")
        result = runner.invoke(app, ["validate", str(path)])
        assert result.exit_code == 2, (segments, result.output)
        assert "human.motion" in result.output and expected in result.output, result.output
        assert "Traceback" not in result.output


# ------------------------------------------------------------------------- body preset


@pytest.mark.suite  # the whole handover take of ../shared
def test_upper_body_preset_on_vicon_and_bvh(tmp_path: Path, shared_dir: Path) -> None:
    vicon = {"type": "vicon_csv", "file": _vicon(shared_dir)}
    cell = load_cell(_write(tmp_path, _cell({"body": "upper_body", "motion": vicon}), "v.yaml"))
    ids = [r.id for r in cell.regions]
    assert len(ids) == 16  # 2 hands, 4 arm segments x 3 spheres, chest, head
    assert ids[:3] == ["right_hand", "left_hand", "right_lower_arm.s0"]
    by_id = {r.id: r for r in cell.regions}
    assert by_id["right_lower_arm.s1"].limits.region == "lower_arms_and_wrist_joints"
    assert by_id["left_upper_arm.s2"].limits.region == "upper_arms_and_elbow_joints"
    assert by_id["head"].limits.v_pfl_m_s == 0.0  # skull: transient contact not permitted
    assert by_id["chest"].radius_m == 0.12
    pos = motion_source(cell, 0).sample(np.array([1.0]))[0]
    assert np.all(np.isfinite(pos))
    bvh_file = shared_dir / "data" / "human_motion" / "vicon" / "HumanRobotHandover" / "0.bvh"
    bvh = {
        "type": "bvh",
        "file": str(bvh_file),
        "unit": "mm",
        "euler": "extrinsic",
        "rotation_order": "ZXY",
    }
    cell = load_cell(_write(tmp_path, _cell({"body": "upper_body", "motion": bvh}), "b.yaml"))
    assert [r.id for r in cell.regions] == ids
    assert np.all(np.isfinite(motion_source(cell, 0).sample(np.array([1.0]))[0]))


@pytest.mark.suite  # the whole handover take of ../shared
def test_upper_body_preset_refusals(tmp_path: Path, shared_dir: Path) -> None:
    vicon = {"type": "vicon_csv", "file": _vicon(shared_dir)}
    regions = [{"id": "arm", "region": "lower_arms_and_wrist_joints"}]
    cases = [
        ({"body": "upper_body", "motion": vicon, "regions": regions}, "omit `regions`"),
        ({"body": "upper_body", "motion": {**vicon, "segments": {"a": "head"}}}, "omit `segments`"),
        (
            {"body": "upper_body", "motion": {"type": "static", "position": [0.5, 0, 0.4]}},
            "vicon_csv",
        ),
        ({"body": "whole_body", "motion": vicon}, "upper_body"),
    ]
    for i, (human, expected) in enumerate(cases):
        path = _write(tmp_path, _cell(human), f"bad{i}.yaml")
        result = runner.invoke(app, ["validate", str(path)])
        assert result.exit_code == 2, (human, result.output)
        assert "human" in result.output and expected in result.output, result.output


# ------------------------------------------------------------------------- KTH-style CSV


def _kth_file(path: Path, xyz: np.ndarray) -> None:
    rows = ["x,y,z,qx,qy,qz,qw"] + [f"{x:.6f},{y:.6f},{z:.6f},0,0,0,1" for x, y, z in xyz]
    path.write_text("\n".join(rows) + "\n")


def test_one_csv_file_per_segment(tmp_path: Path) -> None:
    t = np.arange(240) / 120.0  # 2 s at 120 Hz
    elbow = np.stack([0.6 + 0.1 * t, 0.0 * t, 0.4 + 0.0 * t], axis=1)
    wrist = elbow + np.array([0.25, 0.0, 0.0])
    _kth_file(tmp_path / "elbow.csv", elbow * 1000.0)  # mm
    _kth_file(tmp_path / "wrist.csv", wrist * 1000.0)
    human = {
        "regions": [
            {"id": "hand", "region": "hands_and_fingers"},
            {"id": "forearm", "region": "lower_arms_and_wrist_joints"},
        ],
        "motion": {
            "type": "csv",
            "files": {"r_elbow": "elbow.csv", "r_wrist": "wrist.csv"},
            "rate_hz": 120,
            "unit": "mm",
            "segments": {
                "hand": "r_wrist",
                "forearm": {"along": ["r_elbow", "r_wrist"], "count": 3},
            },
            "max_gap": 0.1,
        },
    }
    cell = load_cell(_write(tmp_path, _cell(human)))
    assert [r.id for r in cell.regions] == ["hand", "forearm.s0", "forearm.s1", "forearm.s2"]
    pos = motion_source(cell, 0).sample(np.array([0.5, 1.0]))[0]
    # the take is smoothed (8 Hz spline): a straight line at 0.1 m/s is kept to < 0.1 mm
    np.testing.assert_allclose(pos[:, 0], [[0.9, 0.0, 0.4], [0.95, 0.0, 0.4]], atol=1e-4)
    np.testing.assert_allclose(pos[:, 2], [[0.775, 0.0, 0.4], [0.825, 0.0, 0.4]], atol=1e-4)
    # files that do not hold the same frames are refused, naming the file
    _kth_file(tmp_path / "wrist.csv", wrist[:200] * 1000.0)
    with pytest.raises(CellError) as err:
        motion_source(load_cell(_write(tmp_path, _cell(human))), 0)
    assert "files.r_wrist" in str(err.value) and "same frames" in str(err.value)


def test_csv_files_layout_is_validated(tmp_path: Path) -> None:
    base = {"type": "csv", "rate_hz": 120}
    regions = [{"id": "hand", "region": "hands_and_fingers"}]
    cases = [
        ({**base, "files": {"a": "a.csv"}}, "needs `segments`"),
        ({**base, "files": {"a": "a.csv"}, "segments": {"hand": "b"}}, "unknown: b"),
        ({**base, "file": "a.csv", "files": {"a": "a.csv"}, "segments": {"hand": "a"}}, "not both"),
        ({**base, "file": "a.csv"}, "needs `columns`"),
    ]
    for i, (motion, expected) in enumerate(cases):
        path = _write(tmp_path, _cell({"regions": regions, "motion": motion}), f"bad{i}.yaml")
        result = runner.invoke(app, ["validate", str(path)])
        assert result.exit_code == 2, (motion, result.output)
        assert "human.motion" in result.output and expected in result.output, result.output
