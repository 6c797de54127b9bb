"""End to end, through the CLI, on cells written here: the verdict fails closed.

Cells start from cells/ur5_paper.yaml with one zcbf run (gamma 15) and a short task (one
cycle of 2 x 0.6 s, not a horizon cut below the cycle). The FAIL cell puts a static hand
where the UR5 forearm sweeps, 0.26 m from tool0, the only control point: the filter cannot
see it, the forearm hits it (a link contact). The PASS cell is the paper's (one cycle).
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner, Result

from isocert.cli import app

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "cells" / "ur5_paper.yaml"
runner = CliRunner()

#: Where the forearm sweeps at mid-cycle (60 % from elbow to wrist_1), ~0.2 m from the
#: forearm at t = 0 and ~0.26 m from tool0 at its closest.
FOREARM_SWEEP = [0.27, -0.19, 0.49]


def _cell(
    tmp: Path,
    name: str,
    *,
    regions: list[dict[str, Any]] | None = None,
    motion: dict[str, Any] | None = None,
    short_task: bool = True,
    **robot: Any,
) -> Path:
    data = yaml.safe_load(PAPER.read_text())
    data["name"] = name
    data["robot"]["urdf"] = str(REPO / "cells" / "robots" / "ur5.urdf")
    data["robot"].update(robot)
    if regions is not None:
        data["human"]["regions"] = regions
    if motion is not None:
        data["human"]["motion"] = motion
    data["task"]["cycles"] = 1
    if short_task:
        del data["task"]["speed"], data["task"]["acceleration"]
        data["task"]["durations"] = [0.6, 0.6]
    data["sim"]["methods"] = ["zcbf"]
    data["safety"]["gamma"] = [15]
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


HAND = {"id": "hand", "region": "hands_and_fingers", "contact": "transient", "radius": 0.05}
FACE = {"id": "face", "region": "face", "contact": "transient", "radius": 0.05}


def _fail_cell(tmp: Path) -> Path:
    return _cell(
        tmp,
        "forearm-hits-hand",
        regions=[HAND],
        motion={"type": "static", "position": FOREARM_SWEEP},
    )


def _pass_cell(tmp: Path) -> Path:
    return _cell(tmp, "paper-one-cycle", short_task=False)


def _simulate(cell: Path, out: Path, *extra: str) -> Result:
    return runner.invoke(app, ["simulate", str(cell), "--out", str(out), *extra])


def _strict_load(path: Path) -> Any:
    def refuse(name: str) -> float:
        raise ValueError(f"{path}: non-standard JSON constant {name}")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


def _snapshot(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def fail_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Result, Path, Path]:
    tmp = tmp_path_factory.mktemp("fail")
    out = tmp / "out"
    result = _simulate(_fail_cell(tmp), out, "--json", str(tmp / "verdict.json"))
    return result, out, tmp / "verdict.json"


# ---------------------------------------------------------------------------------------------
# (a) a link contact fails the verdict and is named


def test_a_static_hand_hit_by_the_forearm_fails_naming_the_link(
    fail_run: tuple[Result, Path, Path],
) -> None:
    result, out, verdict_json = fail_run
    assert result.exit_code == 1, result.output
    verdict = _strict_load(verdict_json)
    assert verdict["status"] == "FAIL"
    failed = [c for c in verdict["checks"] if c["checked"] and c["decisive"] and not c["passed"]]
    assert failed, verdict["reasons"]
    assert any("link forearm_link" in c["message"] and "hand" in c["message"] for c in failed)
    assert "forearm_link" in result.output
    run = _strict_load(out / "results.json")["runs"][0]
    links = [e for e in run["contact_events"] if e["kind"] == "link"]
    assert {e["robot_part"] for e in links} >= {"forearm_link"}
    assert all(e["region"] == "hand" for e in links)
    # tool0 never touched the hand: only the geometry saw the contact
    assert [e for e in run["contact_events"] if e["kind"] == "control_point"] == []
    assert run["min_distance_control_points_m"] > 0.1
    assert run["min_distance_links_m"] < 0.0
    assert run["min_distance_m"] == run["min_distance_links_m"]
    (region,) = run["regions"]
    assert region["geometric_contacts"] == len(links) and region["control_point_contacts"] == 0
    assert region["worst_contact_part"] == max(links, key=lambda e: e["energy_J"])["robot_part"]
    assert run["completed"] is True  # the short task ran to its end


# ---------------------------------------------------------------------------------------------
# (b) a region where no contact is permitted


def test_a_link_touching_a_region_with_v_pfl_0_fails_and_every_json_is_strict(
    tmp_path: Path,
) -> None:
    cell = _cell(
        tmp_path,
        "forearm-hits-face",
        regions=[FACE],
        motion={"type": "static", "position": FOREARM_SWEEP},
    )
    out = tmp_path / "out"
    result = _simulate(cell, out, "--json", str(tmp_path / "verdict.json"))
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    files = [*sorted(out.rglob("*.json")), tmp_path / "verdict.json"]
    assert {p.name for p in files} >= {"results.json", "analysis.json", "manifest.json"}
    for path in files:
        _strict_load(path)
    verdict = _strict_load(tmp_path / "verdict.json")
    (face,) = [c for c in verdict["checks"] if c["name"] == "zcbf_gamma15/face"]
    assert face["passed"] is False
    assert "where no contact is permitted (E_max 0 J, v_PFL 0 m/s)" in face["message"]
    assert "link forearm_link" in face["message"]
    region = _strict_load(out / "results.json")["runs"][0]["regions"][0]
    assert region["contact_not_permitted"] is True and region["e_max_J"] == 0.0


# ---------------------------------------------------------------------------------------------
# (c) the exit code is this run's, and a modified folder is refused


def test_the_exit_code_comes_from_memory_not_from_the_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import isocert.commands.simulate_cmd as cli

    out = tmp_path / "out"
    fail, ok = _fail_cell(tmp_path), _pass_cell(tmp_path)
    real_print_runs: Callable[[dict[str, Any]], None] = cli._print_runs
    second: list[Result] = []
    started: list[bool] = []

    def meanwhile(data: dict[str, Any]) -> None:
        # after the FAIL set is in place and before its verdict is printed, another command
        # replaces the folder with a PASS set
        if not started:
            started.append(True)  # once: the second command prints its runs as well
            second.append(_simulate(ok, out))
        real_print_runs(data)

    monkeypatch.setattr(cli, "_print_runs", meanwhile)
    first = _simulate(fail, out)
    assert second and second[0].exit_code == 0, second[0].output if second else ""
    assert first.exit_code == 1, first.output
    assert "verdict: FAIL (exit code 1)" in first.output
    # the folder now holds the PASS set, and says so
    monkeypatch.undo()
    again = runner.invoke(app, ["report", str(out), "--no-pdf"])
    assert again.exit_code == 0, again.output


def test_report_refuses_a_folder_modified_after_it_was_written(
    fail_run: tuple[Result, Path, Path], tmp_path: Path
) -> None:
    _, written, _ = fail_run
    out = tmp_path / "copy"
    shutil.copytree(written, out)
    same = runner.invoke(app, ["report", str(out), "--no-pdf"])
    assert same.exit_code == 1, same.output  # the folder's own verdict: FAIL
    csv = out / "zcbf_gamma15" / "timeseries.csv"
    csv.write_bytes(csv.read_bytes().replace(b"\n", b"\n\n", 1))
    refused = runner.invoke(app, ["report", str(out)])
    assert refused.exit_code == 2, refused.output
    assert "zcbf_gamma15/timeseries.csv was changed" in refused.output.replace("\n", "")
    # an added file is refused as well
    shutil.copytree(written, out, dirs_exist_ok=True)
    (out / "results_old.json").write_text("{}")
    added = runner.invoke(app, ["report", str(out)])
    assert added.exit_code == 2, added.output
    assert "results_old.json is not part of the set" in added.output.replace("\n", "")


# ---------------------------------------------------------------------------------------------
# (d) a run owns its folder: nothing of an earlier run stays


def test_a_fail_run_without_pdf_leaves_no_earlier_pdf(tmp_path: Path) -> None:
    out = tmp_path / "out"
    first = _simulate(_pass_cell(tmp_path), out, "--report")
    assert first.exit_code == 0, first.output
    assert (out / "report.pdf").read_bytes()[:5] == b"%PDF-"
    second = _simulate(_fail_cell(tmp_path), out, "--report", "--no-pdf")
    assert second.exit_code == 1, second.output
    assert not (out / "report.pdf").exists()
    assert (out / "report.html").is_file()
    manifest = _strict_load(out / "manifest.json")
    assert "report.pdf" not in manifest["files"]
    assert set(manifest["files"]) == set(_snapshot(out)) - {"manifest.json"}
    assert _strict_load(out / "results.json")["cell"]["name"] == "forearm-hits-hand"


# ---------------------------------------------------------------------------------------------
# (e) the user's own folder is never replaced


def test_out_on_a_folder_of_the_users_files_is_refused_and_left_alone(tmp_path: Path) -> None:
    out = tmp_path / "thesis"
    (out / "chapter").mkdir(parents=True)
    (out / "notes.txt").write_text("my notes\n")
    (out / "chapter" / "draft.tex").write_text("\\section{x}\n")
    before = _snapshot(out)
    result = _simulate(_fail_cell(tmp_path), out)
    assert result.exit_code == 2, result.output
    assert "no manifest.json" in result.output.replace("\n", "")
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["forearm-hits-hand.yaml", "thesis"]


# ---------------------------------------------------------------------------------------------
# (f) a robot that cannot move did not do its task


def test_a_robot_that_cannot_move_is_incomplete(tmp_path: Path) -> None:
    cell = _cell(tmp_path, "frozen", joint_velocity_limit=1e-6)
    result = _simulate(cell, tmp_path / "out", "--json", str(tmp_path / "v.json"))
    assert result.exit_code == 3, result.output
    verdict = _strict_load(tmp_path / "v.json")
    assert verdict["status"] == "INCOMPLETE"
    (task,) = [c for c in verdict["checks"] if c["family"] == "task"]
    assert task["checked"] is False and task["numbers"]["targets_reached"] == 0
    assert "did not complete its task cycle" in task["message"]


# ---------------------------------------------------------------------------------------------
# An interrupted write leaves the old set whole


def test_an_interrupted_staged_write_leaves_the_old_folder_byte_identical(tmp_path: Path) -> None:
    from isocert.evidence.outputs import staged, write_manifest

    out = tmp_path / "out"
    with staged(out) as stage:
        (stage / "results.json").write_text('{"old": true}\n')
        (stage / "sub").mkdir()
        (stage / "sub" / "timeseries.csv").write_text("t\n0\n")
        write_manifest(stage, command="old", inputs={})
    before = _snapshot(out)

    with pytest.raises(KeyboardInterrupt), staged(out) as stage:
        (stage / "results.json").write_text('{"new": true}\n')
        (stage / "other.json").write_text("{}\n")
        raise KeyboardInterrupt  # mid-way: before the manifest and the swap

    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging folder left


def test_an_interrupted_simulate_leaves_the_old_folder_byte_identical(
    fail_run: tuple[Result, Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import isocert.jobs.simulate as simulate_module

    _, written, _ = fail_run
    out = tmp_path / "out"
    shutil.copytree(written, out)
    before = _snapshot(out)
    real = simulate_module.write_results

    def interrupted(result: Any, folder: Path, meta: Any = None) -> list[Path]:
        real(result, folder, meta)  # results.json written into the staging folder
        raise KeyboardInterrupt

    monkeypatch.setattr(simulate_module, "write_results", interrupted)
    result = _simulate(_pass_cell(tmp_path), out)
    assert result.exit_code != 0, result.output
    assert _snapshot(out) == before
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".out.")]
    assert leftovers == []
