"""``isocert compare``: the comparison data, its files and the command (kinematic, short)."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from isocert.cli import app
from isocert.errors import CellError
from isocert.jobs.compare import Comparison, compare
from isocert.report.comparison import comparison_junit, markdown_table, write_comparison

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "cells" / "scenarios"
runner = CliRunner()


def test_the_suite_has_at_least_six_described_cells() -> None:
    cells = sorted(SCENARIOS.glob("*.yaml"))
    assert len(cells) >= 7
    for path in cells:
        data = yaml.safe_load(path.read_text())
        assert len(data["description"]) > 60, path.name


@pytest.fixture(scope="module")
def small() -> Comparison:
    return compare(
        [SCENARIOS / "static_obstacle.yaml", SCENARIOS / "head_near_path.yaml"],
        methods=["nominal", "pfl_conservative", "zcbf"],
        gammas=[15.0],
        kinematic=True,
        duration_s=2.0,
    )


def test_every_cell_runs_with_every_method_or_says_why_not(small: Comparison) -> None:
    data = json.loads(json.dumps(small.to_json(), allow_nan=False))
    obstacle, head = data["scenarios"]
    assert obstacle["name"] == "static-obstacle" and head["name"] == "head-near-path"
    for s in data["scenarios"]:
        assert [r["method"] for r in s["runs"]] == ["nominal", "pfl_conservative", "zcbf"]
        assert s["horizon_s"] == 2.0
        for r in s["runs"]:
            assert {"method", "gamma", "cycle_time_s", "worst_energy_ratio", "completed"} <= set(r)
            assert r["verdict"] in ("PASS", "FAIL", "INCOMPLETE", "NOT APPLICABLE")
            assert r["outcome"]
    na = head["runs"][1]
    assert na["verdict"] == "NOT APPLICABLE" and "v_PFL = 0" in na["outcome"]
    assert na["cycle_time_s"] is None and na["completed"] is False
    # within 2 s the unfiltered robot runs into the resting arm on its path: a contact far
    # above E_max, so the baseline FAILs (without deciding anything)
    nominal = obstacle["runs"][0]
    assert nominal["verdict"] == "FAIL" and nominal["worst_energy_ratio"] > 5.0
    assert obstacle["runs"][2]["gamma"] == 15.0
    zcbf = [r for s in data["scenarios"] for r in s["runs"] if r["method"] == "zcbf"]
    assert small.failed == any(r["verdict"] == "FAIL" for r in zcbf)
    # 2 s is shorter than a task cycle: a zcbf run that did not FAIL cannot PASS either
    assert all(r["verdict"] in ("FAIL", "INCOMPLETE") for r in zcbf)
    assert small.incomplete == (not zcbf or any(r["verdict"] == "INCOMPLETE" for r in zcbf))


def test_comparison_files(small: Comparison, tmp_path: Path) -> None:
    written = write_comparison(small, tmp_path, pdf=False)
    assert {p.name for p in written} == {
        "comparison.json", "comparison.md", "comparison.html", "junit.xml",
    }  # fmt: skip
    page = (tmp_path / "comparison.html").read_text()
    assert "data:image/png;base64," in page and "static-obstacle" in page
    table = markdown_table(small)
    assert table.splitlines()[0] == "| scenario | nominal | pfl_conservative | zcbf_gamma15 |"
    assert "| head-near-path |" in table and "n/a" in table
    root = ET.fromstring(comparison_junit(small))
    cases = list(root.iter("testcase"))
    assert len(cases) == 6
    zcbf_fails = sum(
        r.verdict == "FAIL" for s in small.scenarios for r in s.runs if r.method == "zcbf"
    )
    assert sum(int(s.get("failures", "0")) for s in root.iter("testsuite")) == zcbf_fails
    assert len(list(root.iter("skipped"))) == 4  # 3 baselines run + 1 not applicable


def test_unknown_method_is_bad_input() -> None:
    with pytest.raises(CellError, match="unknown"):
        compare([SCENARIOS / "handover.yaml"], methods=["nope"])


def test_compare_command(tmp_path: Path) -> None:
    out = tmp_path / "cmp"
    args = [
        "compare", str(SCENARIOS / "handover.yaml"), "--out", str(out), "--kinematic",
        "--no-pdf", "--method", "nominal", "--method", "ssm", "--duration", "1.0",
    ]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 3, result.output  # no zcbf run: baselines alone judge nothing
    data = json.loads((out / "comparison.json").read_text())
    assert (out / "manifest.json").is_file()
    assert [r["method"] for r in data["scenarios"][0]["runs"]] == ["nominal", "ssm"]
    assert data["command"].startswith("isocert compare")
    assert "SSM, speed scaling" in result.output
    bad = runner.invoke(app, ["compare", str(SCENARIOS / "handover.yaml"), "--method", "x"])
    assert bad.exit_code == 2 and "unknown" in bad.output
