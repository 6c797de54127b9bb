"""isocert sensitivity: the grid, the frontier of passing sensing, the command's files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from isocert.cli import app
from isocert.errors import ModelError
from isocert.jobs.sensitivity import SensingPoint, SensingRun, SensitivityResult, grid

CELLS = Path(__file__).resolve().parents[1] / "cells"


def _run(point: SensingPoint, status: str, gamma: float = 15.0) -> SensingRun:
    return SensingRun(point, gamma, status, 0.1, 0, 0, 5.0, ())


def test_grid_is_every_combination_and_refuses_bad_values() -> None:
    points = grid([30.0, 60.0], [0.0], [0.0, 0.1])
    assert points == (
        SensingPoint(30.0, 0.0, 0.0),
        SensingPoint(30.0, 0.0, 0.1),
        SensingPoint(60.0, 0.0, 0.0),
        SensingPoint(60.0, 0.0, 0.1),
    )
    assert len(grid()) == 5 * 3 * 3
    with pytest.raises(ModelError, match="rates"):
        grid([0.0], [0.0], [0.0])
    with pytest.raises(ModelError, match="latencies"):
        grid([60.0], [0.0], [float("nan")])


def test_frontier_is_the_hardest_passing_sensing_at_every_gamma() -> None:
    fast, slow = SensingPoint(120.0, 0.0, 0.0), SensingPoint(30.0, 0.005, 0.15)
    mid = SensingPoint(60.0, 0.002, 0.1)
    other = SensingPoint(120.0, 0.005, 0.15)  # not comparable with mid
    runs = [_run(fast, "PASS"), _run(mid, "PASS"), _run(other, "PASS"), _run(slow, "FAIL")]
    runs += [_run(mid, "PASS", 1.0), _run(other, "INCOMPLETE", 1.0)]
    result = SensitivityResult("c", 0, tuple(runs))
    # other fails at gamma 1, slow fails: mid is the hardest point passing at both gammas
    assert result.passing_frontier() == (mid,)
    assert result.status == "FAIL"
    # Every run passing the point-model checks is still no PASS: the kinematic loop checked
    # no robot link geometry (the old status was PASS, a fail-open); the JSON says why.
    passing = SensitivityResult("c", 0, (_run(fast, "PASS"),))
    assert passing.status == "INCOMPLETE"
    assert passing.passing_frontier() == (fast,)
    assert passing.to_json()["not_checked"].startswith(
        "Every run's status is of the point-model checks; the contacts of the robot links "
        "(their collision geometry) were not checked"
    )
    assert SensitivityResult("c", 0, ()).status == "INCOMPLETE"


def test_command_writes_the_sweep_and_exits_by_its_status(tmp_path: Path) -> None:
    data = yaml.safe_load((CELLS / "ur5_paper.yaml").read_text())
    data["robot"]["urdf"] = str((CELLS / "robots" / "ur5.urdf").resolve())
    data["task"]["cycles"] = 1
    cell = tmp_path / "cell.yaml"
    cell.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    args = ["sensitivity", str(cell), "--out", str(out), "--rate", "60", "--noise", "0.002"]
    args += ["--latency", "0", "--latency", "0.05", "--gamma", "15", "--workers", "1"]
    result = CliRunner().invoke(app, args)
    written = json.loads((out / "sensitivity.json").read_text())
    assert result.exit_code == {"PASS": 0, "FAIL": 1, "INCOMPLETE": 3}[written["status"]]
    assert written["status"] != "PASS"  # the kinematic loop checks no robot link geometry
    assert [r["sensing"]["latency_s"] for r in written["runs"]] == [0.0, 0.05]
    assert all(r["gamma"] == 15.0 for r in written["runs"])
    assert (out / "sensitivity.png").is_file() and (out / "manifest.json").is_file()
    assert "hardest sensing" in result.output or "no sensing setting" in result.output
    from isocert.report.render import _sensitivity

    section = _sensitivity(out)
    assert section["run"] and section["figure"].startswith("data:image/png;base64,")
    assert section["sentence"].startswith(("Hardest sensing", "No sensing setting"))
    assert section["sentence"].endswith(written["not_checked"])  # the links were not checked
    assert _sensitivity(tmp_path) == {"run": False}


def _one_cycle_cell(tmp_path: Path) -> Path:
    data = yaml.safe_load((CELLS / "ur5_paper.yaml").read_text())
    data["robot"]["urdf"] = str((CELLS / "robots" / "ur5.urdf").resolve())
    data["task"]["cycles"] = 1
    cell = tmp_path / "cell.yaml"
    cell.write_text(yaml.safe_dump(data))
    return cell


def test_the_stress_pool_gives_the_in_process_numbers_in_grid_order(tmp_path: Path) -> None:
    """Runs go through ``isocert.jobs.stress.run_jobs`` (the stress executors): two workers
    return, in grid order, exactly what one process computes, and each point measures the
    prediction bound it ran with."""
    from isocert.jobs.sensitivity import sensitivity
    from isocert.model.build import load_cell

    cell = load_cell(_one_cycle_cell(tmp_path))
    points = grid([60.0], [0.002], [0.1, 0.0])
    alone = sensitivity(cell, points=points, gammas=[15.0], workers=1)
    pooled = sensitivity(cell, points=points, gammas=[15.0], workers=2)
    assert [r.point for r in pooled.runs] == list(points)
    assert pooled.to_json() == alone.to_json()
    for r in alone.runs:
        assert r.bound_steps > 1000 and r.bound_violations == 0
    late, now = alone.runs
    assert late.bound_max_m > now.bound_max_m > 0.0  # latency widens the bound
    with pytest.raises(ModelError, match="executor"):
        sensitivity(cell, points=points, executor="spark")  # type: ignore[arg-type]
    with pytest.raises(ModelError, match="plant"):
        sensitivity(cell, points=points, plant="mujoco")  # type: ignore[arg-type]
