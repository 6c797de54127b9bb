"""`isocert place CELL --segment SEG`: a deterministic placement that simulate confirms."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from isocert.cli import app
from isocert.jobs.simulate import simulate_cell
from isocert.model.build import load_cell
from isocert.sim.loop import KinematicPlant

HERE = Path(__file__).resolve().parent
HANDOVER_CELL = HERE / "data" / "cells" / "vicon_handover.yaml"
PAPER = HERE.parent / "cells" / "ur5_paper.yaml"
runner = CliRunner()


def _absolute(data: dict) -> dict:
    data["robot"]["urdf"] = str((HANDOVER_CELL.parent / data["robot"]["urdf"]).resolve())
    data["human"]["motion"]["file"] = str(
        (HANDOVER_CELL.parent / data["human"]["motion"]["file"]).resolve()
    )
    data["sim"]["methods"] = ["nominal", "zcbf"]
    data["safety"] = {"gamma": [15]}
    return data


def _min_distances(path: Path) -> dict[str, float]:
    result = simulate_cell(
        load_cell(path),
        duration_s=3.0,
        plant_factory=lambda c: KinematicPlant(c.spec.controller.dt),
    )
    return {r.name: r.min_distance_m for r in result.runs}


@pytest.mark.suite
def test_place_yields_a_placement_that_simulate_confirms(tmp_path: Path) -> None:
    target = 0.05
    args = ["place", str(HANDOVER_CELL), "--segment", "hand", "--target-distance", str(target)]
    first = runner.invoke(app, args)
    assert first.exit_code == 0, first.output
    assert runner.invoke(app, args).stdout == first.stdout  # deterministic
    block = yaml.safe_load(first.stdout)  # the comment lines are YAML comments
    assert set(block) == {"placement"}
    data = _absolute(yaml.safe_load(HANDOVER_CELL.read_text()))
    before = tmp_path / "before.yaml"
    before.write_text(yaml.safe_dump(data))
    data["human"]["motion"]["placement"] = block["placement"]
    after = tmp_path / "after.yaml"
    after.write_text(yaml.safe_dump(data))
    placed, original = _min_distances(after), _min_distances(before)
    # as written the cell keeps the hand 0.26 m beside the path; placed, it meets the tool
    assert original["nominal"] > target
    assert placed["nominal"] < target
    assert min(placed.values()) < target
    json_out = runner.invoke(app, [*args, "--json"])
    assert json_out.exit_code == 0
    assert '"meets_target": true' in json_out.stdout


@pytest.mark.suite
def test_place_refuses_what_it_cannot_place(tmp_path: Path) -> None:
    bad = runner.invoke(app, ["place", str(HANDOVER_CELL), "--segment", "left_foot"])
    assert bad.exit_code == 2 and "--segment" in bad.output
    data = yaml.safe_load(PAPER.read_text())
    data["robot"]["urdf"] = str(PAPER.parent / "robots" / "ur5.urdf")
    synthetic = tmp_path / "paper.yaml"
    synthetic.write_text(yaml.safe_dump(data))
    result = runner.invoke(app, ["place", str(synthetic), "--segment", "arm"])
    assert result.exit_code == 2 and "a recorded take" in result.output
    nan = runner.invoke(
        app, ["place", str(HANDOVER_CELL), "--segment", "hand", "--target-distance", "nan"]
    )
    assert nan.exit_code == 2 and "Traceback" not in nan.output
