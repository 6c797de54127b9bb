"""What the command line says matches what it does (found by using it as a new user would,
on a cell of a robot not bundled with isocert: the KUKA iiwa of pybullet_data)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from isocert.cli import app

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "cells" / "ur5_paper.yaml"
runner = CliRunner()

#: A cell of the iiwa (pybullet_data), its start pose on the first waypoint.
IIWA = {
    "schema_version": 1,
    "name": "iiwa-handover",
    "robot": {
        "urdf": "pybullet_data://kuka_iiwa/model.urdf",
        "initial_q": [0.3354, 0.6577, 0.2259, -1.3497, 0.0348, 1.0322, 0.0],
        "joint_velocity_limit": 1.5,
        "joint_acceleration_limit": 15,
        "control_points": [
            {"frame": "lbr_iiwa_link_7", "radius": 0.06, "name": "flange"},
            {"frame": "lbr_iiwa_link_5", "radius": 0.08, "name": "wrist"},
        ],
    },
    "human": {
        "regions": [{"id": "hand", "region": "hands_and_fingers", "contact": "transient"}],
        "motion": {"type": "static", "position": [0.55, 0.0, 0.2]},
    },
    "task": {
        "frame": "lbr_iiwa_link_7",
        "waypoints": [[0.55, 0.30, 0.45], [0.55, -0.30, 0.45]],
        "speed": 0.5,
        "acceleration": 2.0,
        "cycles": 1,
    },
    "sim": {"methods": ["zcbf"]},
}


def test_a_cell_of_another_robot_is_valid_and_starts_on_its_path(tmp_path: Path) -> None:
    cell = tmp_path / "iiwa.yaml"
    cell.write_text(yaml.safe_dump(IIWA))
    result = runner.invoke(app, ["validate", str(cell)])
    assert result.exit_code == 0, result.output
    assert "robot model.urdf with 7 joints, 2 control point(s), 1 region(s)" in result.output
    assert "warning" not in result.output  # initial_q is on the first waypoint


def test_analyze_says_the_exit_code_it_exits_with(tmp_path: Path) -> None:
    """The analysis alone is at best INCOMPLETE (verdict exit code 3), and analyze exits 0
    for it: the verdict line must not say 'exit code 3'."""
    out = tmp_path / "a"
    result = runner.invoke(app, ["analyze", str(PAPER), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert (
        "verdict: INCOMPLETE (exit code 0: an analysis simulates nobody, so INCOMPLETE is its "
        "best verdict)"
    ) in result.output
    assert "exit code 3" not in result.output


def test_out_as_a_symbolic_link_is_refused_before_any_work(tmp_path: Path) -> None:
    target = tmp_path / "theirs"
    target.mkdir()
    (target / "notes.txt").write_text("not isocert's\n")
    link = tmp_path / "link"
    link.symlink_to(target)
    result = runner.invoke(app, ["analyze", str(PAPER), "--out", str(link)])
    assert result.exit_code == 2, result.output
    assert (
        f"error: --out: {link} is a symbolic link; give the folder itself (isocert swaps its "
        "output folder in whole and does not replace a link)"
    ) in result.output.replace("\n", "")
    assert sorted(p.name for p in target.iterdir()) == ["notes.txt"]
    assert link.is_symlink()


def test_the_console_entry_point_exits_with_the_commands_code_and_skips_the_exit_collections(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import gc
    import sys
    import tomllib

    from isocert import cli

    scripts = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"][
        "scripts"
    ]
    assert scripts["isocert"] == "isocert.cli:main"
    monkeypatch.setattr(sys, "argv", ["isocert", "--version"])
    before, threshold = gc.get_freeze_count(), gc.get_threshold()
    try:
        with pytest.raises(SystemExit) as exited:
            cli.main()
        assert exited.value.code in (0, None)
        assert gc.get_freeze_count() > before  # the heap the interpreter would collect at exit
        assert gc.get_threshold() == (cli.GC_YOUNG_THRESHOLD, *threshold[1:])
    finally:
        gc.unfreeze()  # this test process goes on
        gc.set_threshold(*threshold)
