"""The CLI on bad input: exit code 2 and one short message on stderr, never a traceback.

The malformed files are the cases of ``tests/data/cells/malformed.yaml`` (see test_cell.py).
Also the good side: ``validate``, ``schema``, ``regions`` and ``--help`` on the bundled cell,
and that importing the CLI stays free of the heavy modules.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml
from test_cell import (
    BUNDLED,
    CASES,
    REPO,
    UR5_URDF,
    bundled,
    ids,
    set_path,
    write_case,
    write_cell,
)
from typer.testing import CliRunner, Result

from isocert.cli import app

HEAVY = ("pinocchio", "pybullet", "matplotlib", "cvxpy")
LIMIT_KEYS = {
    "id",
    "force_N",
    "stiffness_N_per_m",
    "human_mass_kg",
    "robot_mass_kg",
    "reduced_mass_kg",
    "v_pfl_m_s",
    "e_max_J",
}


def run(*args: str) -> Result:
    return CliRunner().invoke(app, list(args))


def stderr_of(result: Result) -> str:
    """stderr alone where the runner keeps it apart, else the mixed output."""
    try:
        return result.stderr
    except ValueError:  # older click: stderr mixed into output
        return result.output


def assert_bad_input(result: Result, *fragments: str) -> str:
    """Exit 2, no traceback, one short `error:` message on stderr holding every fragment."""
    err = stderr_of(result)
    assert result.exit_code == 2, (result.exit_code, result.output, result.exception)
    assert isinstance(result.exception, SystemExit | None)
    assert "Traceback" not in result.output
    assert "Traceback" not in err
    assert err.startswith("error: ")
    assert len(err.strip().splitlines()) == 1
    for fragment in fragments:
        assert fragment.lower() in err.lower(), (fragment, err)
    return err


@pytest.mark.parametrize("case", CASES, ids=ids(CASES))
def test_validate_refuses_malformed_file(case: dict[str, Any], tmp_path: Path) -> None:
    path = write_case(case, tmp_path)
    result = run("validate", str(path))
    assert_bad_input(result, str(path), case["key_path"], *case["expected"])
    assert result.stdout == ""


@pytest.mark.parametrize(
    "case_id", ["yaml_syntax_error", "missing_file", "unknown_control_point_key", "unknown_frame"]
)
def test_regions_of_a_malformed_cell_is_bad_input(case_id: str, tmp_path: Path) -> None:
    case = next(c for c in CASES if c["id"] == case_id)
    path = write_case(case, tmp_path)
    result = run("regions", "--cell", str(path), "--json")
    assert_bad_input(result, str(path), case["key_path"], *case["expected"])


def test_validate_in_a_real_process_writes_the_error_to_stderr(tmp_path: Path) -> None:
    case = next(c for c in CASES if c["id"] == "initial_q_five_values")
    path = write_case(case, tmp_path)
    proc = subprocess.run(
        [sys.executable, "-m", "isocert.cli", "validate", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert "Traceback" not in proc.stderr
    assert f"{path}: robot.initial_q: 6 values" in proc.stderr


def test_validate_without_a_file_is_a_usage_error() -> None:
    result = run("validate")
    assert result.exit_code == 2
    assert "Traceback" not in result.output
    assert "Missing argument" in stderr_of(result)


# -- defects found by these tests, now fixed ---------------------------------------------------


@pytest.mark.parametrize("value", ["[/]", "[bold]slow"])
def test_error_text_is_printed_verbatim(value: str, tmp_path: Path) -> None:
    data = bundled()
    set_path(data, "human.regions[0].contact", value)
    path = write_cell(tmp_path, data)
    assert_bad_input(run("validate", str(path)), "human.regions[0].contact", repr(value))


def test_unhashable_yaml_key_is_bad_input(tmp_path: Path) -> None:
    path = tmp_path / "key.yaml"
    path.write_text("schema_version: 1\n[a, b]: 1\n", encoding="utf-8")
    assert_bad_input(run("validate", str(path)), str(path), "YAML")


# -- the good side -------------------------------------------------------------------------


def test_validate_bundled_cell() -> None:
    result = run("validate", str(BUNDLED))
    assert result.exit_code == 0, result.output
    assert "valid" in result.stdout
    assert "6 joints" in result.stdout
    assert stderr_of(result) == ""


def test_validate_accepts_a_moved_cell(tmp_path: Path) -> None:
    path = write_cell(tmp_path, bundled())
    result = run("validate", str(path))
    assert result.exit_code == 0, result.output


def test_schema_is_json_with_the_sections() -> None:
    result = run("schema")
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    assert {"robot", "human", "task", "safety"} <= set(schema["properties"])
    assert schema["additionalProperties"] is False


def test_regions_lists_the_twelve_annex_a_regions() -> None:
    result = run("regions", "--json")
    assert result.exit_code == 0
    rows = json.loads(result.stdout)
    assert len(rows) == 12
    assert len({r["key"] for r in rows}) == 12
    assert "lower_arms_and_wrist_joints" in {r["key"] for r in rows}


def test_regions_of_the_bundled_cell() -> None:
    result = run("regions", "--cell", str(BUNDLED), "--json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    rows = data["exposed"]
    # Every body region of the table, transient and quasi-static, at the cell's m_r.
    assert len(data["body_regions"]) == 24
    assert {r["robot_mass_kg"] for r in data["body_regions"]} == {10.0}
    written = yaml.safe_load(BUNDLED.read_text())["human"]["regions"]
    assert [r["id"] for r in rows] == [r["id"] for r in written]
    arm = next(r for r in rows if r["id"] == "arm")
    assert set(arm) >= LIMIT_KEYS
    assert arm["v_pfl_m_s"] == pytest.approx(0.2324, abs=1e-4)
    assert arm["robot_mass_kg"] == 10.0
    assert arm["force_N"] == 60.0


def test_regions_table_of_the_bundled_cell() -> None:
    result = run("regions", "--cell", str(BUNDLED))
    assert result.exit_code == 0, result.output
    assert "arm" in result.stdout
    assert "0.2324" in result.stdout


def test_help_lists_the_commands() -> None:
    result = run("--help")
    assert result.exit_code == 0
    for command in ("schema", "regions", "validate", "analyze"):
        assert command in result.stdout


def test_importing_the_cli_leaves_heavy_modules_unloaded() -> None:
    code = f"import isocert.cli, sys; print([m for m in {HEAVY!r} if m in sys.modules])"
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=REPO
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_help_in_a_real_process() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "isocert.cli", "--help"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )
    assert proc.returncode == 0, proc.stderr
    assert "validate" in proc.stdout


# -- issue 10 (items 8, 9, 10): options, budgets, names and error text ----------------------


@pytest.mark.parametrize(
    "args",
    [
        pytest.param(["--gamma", "nan"], id="gamma_nan"),
        pytest.param(["--gamma", "inf"], id="gamma_inf"),
        pytest.param(["--gamma", "-inf"], id="gamma_minus_inf"),
        pytest.param(["--gamma", "0"], id="gamma_zero"),
        pytest.param(["--gamma", "1", "nan"], id="gamma_second_nan"),
        pytest.param(["--gamma", "1e308"], id="gamma_huge"),
    ],
)
def test_simulate_refuses_bad_gamma(args: list[str], tmp_path: Path) -> None:
    err = assert_bad_input(run("simulate", str(BUNDLED), *args, "--out", str(tmp_path)), "--gamma")
    assert "1/s" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("args", "option"),
    [
        pytest.param(["--seed", "-1"], "--seed", id="seed_negative"),
        pytest.param(["--seed", str(2**32)], "--seed", id="seed_too_large"),
        pytest.param(["--duration", "0"], "--duration", id="duration_zero"),
        pytest.param(["--duration", "-1"], "--duration", id="duration_negative"),
        pytest.param(["--duration", "1e308"], "--duration", id="duration_huge"),
        pytest.param(["--duration", "nan"], "--duration", id="duration_nan"),
        pytest.param(["--solver", "[bold]x"], "--solver", id="solver_unknown"),
    ],
)
def test_simulate_refuses_bad_options(args: list[str], option: str, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert_bad_input(run("simulate", str(BUNDLED), *args, "--out", str(out)), option)
    assert not out.exists()


def test_stress_and_certify_refuse_a_negative_seed(tmp_path: Path) -> None:
    out = str(tmp_path / "o")
    assert_bad_input(run("stress", str(BUNDLED), "--seed", "-1", "--out", out), "--seed")
    assert_bad_input(run("certify", str(BUNDLED), "--seed", "-1", "--out", out), "--seed")
    assert_bad_input(run("stress", str(BUNDLED), "--duration", "0", "--out", out), "--duration")


@pytest.mark.parametrize(
    ("changes", "key", "fragment"),
    [
        pytest.param({"sim.duration": 1e5}, "sim.duration", "2000000", id="sim_duration"),
        pytest.param(
            {"controller.dt": 1e-5, "task.cycles": 10_000}, "task", "2000000", id="many_cycles"
        ),
        pytest.param(
            {"task.speed": 1e-4, "task.acceleration": 1e-4}, "task", "2000000", id="slow_task"
        ),
    ],
)
def test_a_horizon_beyond_the_step_budget_is_bad_input(
    changes: dict[str, Any], key: str, fragment: str, tmp_path: Path
) -> None:
    """Refused before any array is allocated (a 47 GiB _ArrayMemoryError before)."""
    data = bundled()
    for k, v in changes.items():
        set_path(data, k, v)
    path = write_cell(tmp_path, data)
    assert_bad_input(run("validate", str(path)), str(path), key, fragment)
    out = tmp_path / "out"
    assert_bad_input(run("simulate", str(path), "--out", str(out)), str(path), key, fragment)
    assert not out.exists()


def test_duration_option_beyond_the_step_budget(tmp_path: Path) -> None:
    data = bundled()
    data["controller"]["dt"] = 1e-5
    path = write_cell(tmp_path, data)
    result = run("simulate", str(path), "--duration", "100", "--out", str(tmp_path / "o"))
    assert_bad_input(result, "--duration", "1e+07 steps", "controller.dt")


def test_out_that_is_an_existing_file(tmp_path: Path) -> None:
    target = tmp_path / "results"
    target.write_text("keep me", encoding="utf-8")
    for command in ("simulate", "analyze", "certify", "stress"):
        result = run(command, str(BUNDLED), "--out", str(target))
        assert_bad_input(result, "--out", str(target), "existing file")
    assert target.read_text(encoding="utf-8") == "keep me"


def test_out_below_a_file(tmp_path: Path) -> None:
    (tmp_path / "f").write_text("", encoding="utf-8")
    result = run("simulate", str(BUNDLED), "--out", str(tmp_path / "f" / "sub"))
    assert_bad_input(result, "--out", "is a file, not a folder")


def test_out_on_a_read_only_file_system() -> None:
    if not Path("/proc/self").is_dir():
        pytest.skip("needs Linux /proc (a read-only file system for every user)")
    result = run("simulate", str(BUNDLED), "--out", "/proc/isocert-test/out")
    assert_bad_input(result, "--out", "cannot write in /proc")


@pytest.mark.parametrize("option", ["--junit", "--json"])
def test_junit_or_json_that_is_a_folder(option: str, tmp_path: Path) -> None:
    folder = tmp_path / "a_folder"
    folder.mkdir()
    out = ["--out", str(tmp_path / "o")]
    for args in (
        ["simulate", str(BUNDLED), *out],
        ["analyze", str(BUNDLED), *out],
        ["report", str(tmp_path)],
    ):
        result = run(*args, option, str(folder))
        assert_bad_input(result, option, "is a folder")


@pytest.mark.parametrize(
    ("path", "value", "key", "fragment"),
    [
        pytest.param("task.cycles", True, "task.cycles", "valid integer", id="cycles_true"),
        pytest.param("task.cycles", "2", "task.cycles", "valid integer", id="cycles_string"),
        pytest.param("task.cycles", 2.0, "task.cycles", "valid integer", id="cycles_float"),
        pytest.param("controller.dt", "0.002", "controller.dt", "valid number", id="dt_string"),
        pytest.param("sim.seed", -1, "sim.seed", "greater than or equal to 0", id="seed_negative"),
        pytest.param("safety.discrete_guard", "yes", "safety.discrete_guard", "boolean", id="bool"),
        pytest.param(
            "robot.control_points[0].radius",
            0,
            "robot.control_points[0].radius",
            "0.001 m",
            id="radius_zero",
        ),
        pytest.param(
            "human.regions[0].radius",
            1e308,
            "human.regions[0].radius",
            "at most 2 m",
            id="radius_huge",
        ),
        pytest.param(
            "human.sensing.rate_hz", 1e-300, "human.sensing.rate_hz", "0.1 Hz", id="rate_tiny"
        ),
        pytest.param(
            "human.sensing.rate_hz", 1e308, "human.sensing.rate_hz", "10000 Hz", id="rate_huge"
        ),
        pytest.param("task.speed", 1e-300, "task.speed", "m/s", id="speed_tiny"),
        pytest.param("task.speed", 1e308, "task.speed", "m/s", id="speed_huge"),
        pytest.param("task.acceleration", 1e308, "task.acceleration", "m/s^2", id="accel_huge"),
        pytest.param(
            "robot.joint_acceleration_limit",
            1e-300,
            "robot.joint_acceleration_limit",
            "rad/s^2",
            id="joint_accel_tiny",
        ),
        pytest.param("robot.effective_mass", 1e-300, "robot.effective_mass", "kg", id="m_r_tiny"),
        pytest.param("robot.effective_mass", 1e308, "robot.effective_mass", "kg", id="m_r_huge"),
        pytest.param("robot.payload", 1e308, "robot.payload", "kg", id="payload_huge"),
        pytest.param(
            "human.regions[0].limits.mass",
            1e308,
            "human.regions[0].limits.mass",
            "kg",
            id="m_h_huge",
        ),
        pytest.param("safety.gamma", [1e308], "safety.gamma[0]", "1/s", id="gamma_huge"),
        pytest.param("sim.duration", 1e308, "sim.duration", "s", id="duration_huge"),
    ],
)
def test_cell_values_out_of_range_or_of_the_wrong_type(
    path: str, value: Any, key: str, fragment: str, tmp_path: Path
) -> None:
    data = bundled()
    set_path(data, path, value)
    cell = write_cell(tmp_path, data)
    assert_bad_input(run("validate", str(cell)), str(cell), key, fragment)


def test_yaml_merge_keys_are_accepted(tmp_path: Path) -> None:
    text = BUNDLED.read_text(encoding="utf-8").replace("robots/ur5.urdf", str(UR5_URDF))
    text = text.replace(
        "      limits: {force: 60, stiffness: 40000, mass: 2}   # paper Table I: N, N/m, kg\n",
        "      limits:\n        <<: {force: 60, stiffness: 40000, mass: 3}\n        mass: 2\n",
    )
    path = tmp_path / "merge.yaml"
    path.write_text(text, encoding="utf-8")
    result = run("validate", str(path))
    assert result.exit_code == 0, result.output
    limits = json.loads(run("regions", "--cell", str(path), "--json").stdout)["exposed"][0]
    assert limits["human_mass_kg"] == 2.0  # the explicit key overrides the merged one


def test_alias_bomb_fails_fast_with_a_short_message(tmp_path: Path) -> None:
    lines = ["schema_version: 1", 'l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]" for i in range(1, 10)]
    lines += ["name: *l9"]
    path = tmp_path / "bomb.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    err = assert_bad_input(run("validate", str(path)), str(path), "alias")
    assert len(err) < 500


@pytest.mark.parametrize(
    ("path", "value", "key"),
    [
        pytest.param("human.regions[0].id", "../../../tmp/x", "human.regions[0].id", id="id_path"),
        pytest.param("human.regions[0].id", ".hidden", "human.regions[0].id", id="id_dot"),
        pytest.param("human.regions[0].id", "a b", "human.regions[0].id", id="id_space"),
        pytest.param("human.regions[0].id", "x" * 65, "human.regions[0].id", id="id_long"),
        pytest.param(
            "robot.control_points[0].name",
            "/etc/x",
            "robot.control_points[0].name",
            id="point_absolute",
        ),
        pytest.param(
            "robot.control_points[0].name",
            "a\nb",
            "robot.control_points[0].name",
            id="point_newline",
        ),
        pytest.param("name", "ur5/../../x", "name", id="cell_name_path"),
        pytest.param("name", "x" * 200_000, "name", id="cell_name_200k"),
    ],
)
def test_names_are_restricted_to_a_safe_character_set(
    path: str, value: str, key: str, tmp_path: Path
) -> None:
    data = bundled()
    set_path(data, path, value)
    cell = write_cell(tmp_path, data)
    err = assert_bad_input(run("validate", str(cell)), str(cell), key, "A-Z a-z 0-9 _ . -")
    assert len(err) < 2100


@pytest.mark.parametrize(
    ("path", "value", "key"),
    [
        pytest.param("description", "bell\x07", "description", id="description_bell"),
        pytest.param("description", "\x1b[2J\x1b[31mred", "description", id="description_ansi"),
        pytest.param("description", "x\u202eevil", "description", id="description_bidi"),
        pytest.param("description", "x" * 5000, "description", id="description_long"),
        pytest.param(
            "robot.control_points[0].frame",
            "tool0\x1b[31m",
            "robot.control_points[0].frame",
            id="frame_ansi",
        ),
        pytest.param("human.regions[0].region", "hands\x00", "human.regions[0].region", id="nul"),
    ],
)
def test_control_characters_and_long_text_are_refused(
    path: str, value: str, key: str, tmp_path: Path
) -> None:
    data = bundled()
    set_path(data, path, value)
    cell = write_cell(tmp_path, data)
    err = assert_bad_input(run("validate", str(cell)), str(cell), key)
    assert not any(ch in err for ch in "\x00\x07\x1b\u202e")


def test_description_may_hold_newlines(tmp_path: Path) -> None:
    data = bundled()
    data["description"] = "line one\n\tline two\n"
    result = run("validate", str(write_cell(tmp_path, data)))
    assert result.exit_code == 0, result.output


def test_error_text_is_never_markup_or_emoji(tmp_path: Path) -> None:
    folder = tmp_path / ":x: [bold]red :warning: [link=x]"
    folder.mkdir()
    data = bundled()
    data["robot"]["paylaod"] = 1
    cell = write_cell(folder, data)
    err = assert_bad_input(run("validate", str(cell)), "robot.paylaod")
    assert f"{cell}: robot.paylaod" in err
    assert "❌" not in err and "⚠" not in err


def test_a_valid_path_with_emoji_codes_is_printed_verbatim(tmp_path: Path) -> None:
    folder = tmp_path / ":x:[red]"
    folder.mkdir()
    cell = write_cell(folder, bundled())
    result = run("validate", str(cell))
    assert result.exit_code == 0, result.output
    assert f"{cell} —" in result.stdout


def test_error_messages_are_capped() -> None:
    from isocert.commands.cli_args import MAX_MESSAGE_CHARS, printable

    text = printable("e" * 10_000 + "\x1b")
    assert text.startswith("e" * MAX_MESSAGE_CHARS + "…")
    assert text.endswith("(8004 more characters)")
    assert printable("a\x1b[31mb\nc") == "a\\x1b[31mb\\nc"


# -- validate checks what simulate checks (item 8) ----------------------------------------


@pytest.mark.parametrize(
    ("changes", "key", "fragment"),
    [
        pytest.param({"task.frame": "tool9"}, "task.frame", "tool0", id="task_frame"),
        pytest.param(
            {"human.regions[0].region": "skull_and_forehead", "human.regions[0].limits": {}},
            "sim.methods",
            "remove pfl_conservative",
            id="pfl_with_v_pfl_zero",
        ),
        pytest.param(
            {
                "human.motion": {
                    "type": "static",
                    "position": [0, 0, 0],
                    "offsets": {"leg": [0, 0, 0]},
                }
            },
            "human.motion.offsets",
            "leg",
            id="motion_offsets_unknown_region",
        ),
        pytest.param(
            {"robot.control_points[0].offset": [0, 0, 0.1]},
            "robot.control_points[0].name",
            "a name",
            id="offset_without_name",
        ),
    ],
)
def test_validate_checks_what_simulate_checks(
    changes: dict[str, Any], key: str, fragment: str, tmp_path: Path
) -> None:
    data = bundled()
    for k, v in changes.items():
        set_path(data, k, v)
    cell = write_cell(tmp_path, data)
    assert_bad_input(run("validate", str(cell)), str(cell), key, fragment)


def test_validate_reads_the_motion_file(tmp_path: Path) -> None:
    """The recorded take is read with the loader of a run (its own checks apply)."""
    data = bundled()
    data["human"]["motion"] = {"type": "vicon_csv", "file": "nope.csv", "segments": {"arm": "x"}}
    cell = write_cell(tmp_path, data)
    # the error names the cell and its key as well as the motion file
    err = assert_bad_input(run("validate", str(cell)), str(tmp_path / "nope.csv"))
    assert err.startswith(f"error: {cell}: human.motion.file: "), err
    (tmp_path / "nope.csv").mkdir()
    err = assert_bad_input(run("validate", str(cell)), str(tmp_path / "nope.csv"))
    assert err.startswith(f"error: {cell}: human.motion.file: "), err
    # not a Vicon export (e.g. /etc/passwd): refused by name and line, never quoted
    (tmp_path / "passwd.csv").write_text("root:x:0:0:root:/root:/bin/bash\n")
    data["human"]["motion"]["file"] = "passwd.csv"
    cell = write_cell(tmp_path, data)
    err = assert_bad_input(run("validate", str(cell)), "line 1", "'Objects'")
    assert err.startswith(f"error: {cell}: human.motion.file: "), err
    assert "root:x" not in err


def test_validate_reports_the_runs_it_checked() -> None:
    result = run("validate", str(BUNDLED))
    assert result.exit_code == 0, result.output
    # 3 baselines + zcbf at gamma 1 and 15; horizon 2 x the 2-cycle reference + 2 s.
    assert "5 run(s) of" in result.stdout


def test_paths_with_markup_are_printed_verbatim(tmp_path: Path) -> None:
    """A cell path or --out holding rich markup ("[/]" made rich raise MarkupError)."""
    folder = tmp_path / "a["
    folder.mkdir()
    cell = write_cell(folder, bundled(), name="]b.yaml")  # the path holds "[/]"
    assert "[/]" in str(cell)
    result = run("regions", "--cell", str(cell))
    assert result.exit_code == 0, result.output
    assert f"{cell.name}" in result.stdout and "a[/]b" in result.stdout  # verbatim, no markup


def test_an_unknown_segment_names_its_region_key(tmp_path: Path) -> None:
    data = bundled()
    take = Path(__file__).parent / "data" / "human_motion" / "hammering_frames_381_700.csv"
    data["human"]["motion"] = {
        "type": "vicon_csv",
        "file": str(take),
        "segments": {g["id"]: "right_hand" for g in data["human"]["regions"]},
    }
    data["human"]["motion"]["segments"][data["human"]["regions"][-1]["id"]] = "right_hnd"
    cell = write_cell(tmp_path, data)
    key = f"human.motion.segments.{data['human']['regions'][-1]['id']}"
    err = assert_bad_input(run("validate", str(cell)), "['right_hnd']", "right_hand")
    assert err.startswith(f"error: {cell}: {key}: "), err
    err = assert_bad_input(run("simulate", str(cell), "--out", str(tmp_path / "o")), "right_hnd")
    assert err.startswith(f"error: {cell}: {key}: "), err
    assert not (tmp_path / "o").exists()
