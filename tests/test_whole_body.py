"""End to end, issue 11's acceptance runs (ZCBF at gamma 15, whole horizon, PyBullet):

- the crossing scenario (an arm crossing the tool path at 0.35 m/s at the wrist links'
  height): with `tool0` only the links hit the arm above E_max and the run FAILs naming them;
  with `control_points: auto` it PASSes: every contact (geometric included) within E_max,
  none sustained, no pair outside its safe set, cycle completed;
- a static hand beside the forearm's sweep with `auto`: no link enters the hand faster than
  its v_PFL (the robot may stop: INCOMPLETE is acceptable, a contact above E_max is not);
- the bundled whole-body paper cell PASSes (it FAILed on a sustained contact: the filter
  held v_rel = 0 against a person pushing into the tool, riding along in contact).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml
from typer.testing import CliRunner

from isocert.cli import app

REPO = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _run(tmp_path: Path, cell_file: Path, gamma: str = "15") -> tuple[int, str, dict[str, Any]]:
    data = yaml.safe_load(cell_file.read_text())
    data["robot"]["urdf"] = str(REPO / "cells" / "robots" / "ur5.urdf")
    data.setdefault("sim", {})["methods"] = ["zcbf"]
    cell = tmp_path / cell_file.name
    cell.write_text(yaml.safe_dump(data))
    out = tmp_path / cell_file.stem
    result = runner.invoke(app, ["simulate", str(cell), "--gamma", gamma, "--out", str(out)])
    (run,) = json.loads((out / "results.json").read_text())["runs"]
    return result.exit_code, result.output, run


def test_crossing_tool_only_fails_naming_the_links(tmp_path: Path) -> None:
    code, output, run = _run(tmp_path, REPO / "cells" / "scenarios" / "crossing_wrist.yaml")
    assert code == 1, output
    (region,) = run["regions"]
    assert region["energy_ratio"] > 2.0  # 2.56 E_max: 0.372 m/s against v_PFL 0.232 m/s
    links = {e["robot_part"] for e in run["contact_events"] if e["kind"] == "link"}
    assert links == {"wrist_1_link", "forearm_link"}
    assert "link wrist_1_link" in output


def test_crossing_whole_body_passes(tmp_path: Path) -> None:
    cell = REPO / "cells" / "scenarios" / "crossing_wrist_whole_body.yaml"
    code, output, run = _run(tmp_path, cell)
    assert code == 0, output
    assert run["completed"]
    (region,) = run["regions"]
    assert region["energy_ratio"] <= 1.0
    assert all(float(e["speed_m_s"]) <= 0.2324 for e in run["contact_events"])
    assert not any(e["sustained"] for e in run["contact_events"])
    assert run["min_distance_links_m"] > 0.0  # the links themselves never touch
    assert run["invariance"]["steps_outside_safe_set"] == 0


def test_static_hand_whole_body_never_enters_faster_than_v_pfl(tmp_path: Path) -> None:
    cell = REPO / "cells" / "scenarios" / "static_hand_forearm_whole_body.yaml"
    code, output, run = _run(tmp_path, cell)
    # The forearm waits at the hand and the task does not complete: INCOMPLETE, the honest
    # outcome the issue allows (a contact above E_max is not).
    assert code == 3, output
    assert not run["completed"]
    (region,) = run["regions"]
    assert region["energy_ratio"] <= 1.0
    v_pfl = 1.359  # hands_and_fingers at m_r 10 kg (isocert regions --cell)
    assert all(float(e["speed_m_s"]) <= v_pfl for e in run["contact_events"])
    assert not any(e["sustained"] for e in run["contact_events"])
    assert run["invariance"]["steps_outside_safe_set"] == 0


def test_bundled_whole_body_paper_cell_passes(tmp_path: Path) -> None:
    code, output, run = _run(tmp_path, REPO / "cells" / "ur5_paper_whole_body.yaml")
    assert code == 0, output
    assert not any(e["sustained"] for e in run["contact_events"])
    assert run["invariance"]["steps_outside_safe_set"] == 0


def test_recorded_upper_body_placed_across_the_path_passes(tmp_path: Path) -> None:
    """The handover take with `body: upper_body` (16 regions, 336 pairs with `auto`), placed
    by `isocert place --segment right_hand` across the tool path: PASS, and the folder holds
    the safe-set figures of the nearest pairs only (43 files, not 6 per pair)."""
    cell = REPO / "tests" / "data" / "cells" / "vicon_handover_body.yaml"
    out = tmp_path / "out"
    result = runner.invoke(app, ["simulate", str(cell), "--gamma", "15", "--out", str(out)])
    assert result.exit_code == 0, result.output
    data = json.loads((out / "results.json").read_text())
    assert len(data["pairs"]) == 336
    (run,) = [r for r in data["runs"] if r["method"] == "zcbf"]
    assert run["completed"] and run["invariance"]["steps_outside_safe_set"] == 0
    # None would be a contact where none is permitted (head: E_max = 0)
    assert all(g["energy_ratio"] is not None and g["energy_ratio"] <= 1.0 for g in run["regions"])
    assert len(list((out / "pairs").iterdir())) == 5  # the first pair's figures are at the top
