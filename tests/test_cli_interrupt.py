"""Ctrl-C is not a verdict: an interrupted command exits 130 with one line, and its output
folder holds the previous complete set (or, after the swap, this run's), never a mix.

The first test is a real process sent SIGINT (to its process group, as a terminal's Ctrl-C
is) in the middle of a simulation; the others raise KeyboardInterrupt at the two moments
that matter (inside the staged writing, and after the swap) in process.
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner

from isocert.cli import app
from isocert.commands import interrupt
from isocert.evidence.outputs import write_manifest

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "cells" / "ur5_paper.yaml"
runner = CliRunner()


def _cell(tmp: Path, *, short: bool) -> Path:
    data = yaml.safe_load(PAPER.read_text())
    data["robot"]["urdf"] = str(REPO / "cells" / "robots" / "ur5.urdf")
    data["sim"]["methods"] = ["zcbf"]
    data["safety"]["gamma"] = [15]
    if short:  # one cycle of 2 x 0.6 s
        data["task"]["cycles"] = 1
        del data["task"]["speed"], data["task"]["acceleration"]
        data["task"]["durations"] = [0.6, 0.6]
    path = tmp / "cell.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _old_set(out: Path) -> dict[str, str]:
    """A complete earlier result set (an isocert manifest over its files), and its snapshot."""
    out.mkdir()
    (out / "results.json").write_text('{"earlier": true}\n')
    (out / "figures").mkdir()
    (out / "figures" / "a.svg").write_text("<svg/>\n")
    write_manifest(out, command="isocert simulate earlier", inputs={})
    return _snapshot(out)


def _snapshot(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(".out."))


@pytest.fixture(autouse=True)
def _fresh_registry() -> Any:
    """Each in-process command starts with no folder noted (as a new process would)."""
    interrupt._REPLACING.clear()
    yield
    interrupt._REPLACING.clear()


def test_sigint_to_a_real_simulate_exits_130_and_leaves_the_folder(tmp_path: Path) -> None:
    out = tmp_path / "out"
    before = _old_set(out)
    cache = tmp_path / "cache"
    cache.mkdir()
    env = os.environ | {"ISOCERT_CACHE_DIR": str(cache), "COLUMNS": "200"}
    cell = _cell(tmp_path, short=False)
    proc = subprocess.Popen(
        [sys.executable, "-m", "isocert.cli", "simulate", str(cell), "--out", str(out)],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        # The covering is built (and cached) before the simulation starts: once it is on
        # disk the command is running, and the five-second runs are ahead of it.
        deadline = time.monotonic() + 240
        while not any(p.is_file() for p in cache.rglob("*")) and proc.poll() is None:
            assert time.monotonic() < deadline, "the covering never appeared"
            time.sleep(0.1)
        assert proc.poll() is None, proc.communicate()
        time.sleep(1.0)
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, (stdout, stderr)
    lines = [line for line in stderr.splitlines() if line.startswith("interrupted:")]
    assert lines == [
        "interrupted: the command was stopped before it finished; no verdict (exit code 130); "
        "the output folder was left as it was (nothing was written)"
    ], stderr
    assert "Aborted" not in stderr and "Traceback" not in stderr, stderr
    assert "verdict:" not in stdout, stdout
    assert _snapshot(out) == before
    assert _leftovers(tmp_path) == []


def test_an_interrupt_while_writing_leaves_the_old_set_and_says_so(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import isocert.jobs.simulate as simulate_module

    out = tmp_path / "out"
    before = _old_set(out)
    real = simulate_module.write_results

    def interrupted(result: Any, folder: Path, meta: Any = None) -> list[Path]:
        real(result, folder, meta)  # results.json written into the staging folder
        raise KeyboardInterrupt

    monkeypatch.setattr(simulate_module, "write_results", interrupted)
    result = runner.invoke(app, ["simulate", str(_cell(tmp_path, short=True)), "--out", str(out)])
    assert result.exit_code == 130, result.output
    assert (
        f"interrupted: the command was stopped before it finished; no verdict (exit code 130); "
        f"{out} was left as it was"
    ) in result.output
    assert "verdict:" not in result.output
    assert _snapshot(out) == before
    assert _leftovers(tmp_path) == []


def test_an_interrupt_after_the_swap_says_the_folder_holds_the_new_set(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import isocert.commands.simulate_cmd as simulate_cmd

    out = tmp_path / "out"
    before = _old_set(out)

    def interrupted(data: dict[str, Any]) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(simulate_cmd, "_print_runs", interrupted)
    result = runner.invoke(app, ["simulate", str(_cell(tmp_path, short=True)), "--out", str(out)])
    assert result.exit_code == 130, result.output
    assert f"{out} holds this run's complete result set (written before the stop)" in (
        result.output
    )
    assert "verdict:" not in result.output
    after = _snapshot(out)
    assert after != before and "figures/a.svg" not in after  # a whole new set, not a mix
    assert any(name.endswith("timeseries.csv") for name in after), sorted(after)
    assert _leftovers(tmp_path) == []
    # and it is a complete set: its manifest verifies (exit 2 would be a refused folder)
    assert runner.invoke(app, ["report", str(out), "--no-pdf"]).exit_code in (0, 1, 3)


def test_an_interrupt_before_any_folder_existed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import isocert.jobs.simulate as simulate_module

    def interrupted(result: Any, folder: Path, meta: Any = None) -> list[Path]:
        raise KeyboardInterrupt

    monkeypatch.setattr(simulate_module, "write_results", interrupted)
    out = tmp_path / "out"
    result = runner.invoke(app, ["simulate", str(_cell(tmp_path, short=True)), "--out", str(out)])
    assert result.exit_code == 130, result.output
    assert f"{out} was not created" in result.output
    assert not out.exists() and _leftovers(tmp_path) == []


def test_a_sigint_a_library_swallowed_still_exits_130_not_the_verdict(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """numba's compiler runs in a ctypes callback, where Python prints and drops the
    KeyboardInterrupt: the command runs on to its verdict, and must still exit 130."""
    import isocert.commands.simulate_cmd as simulate_cmd

    real = simulate_cmd._print_runs

    def swallowing(data: dict[str, Any]) -> None:
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)  # the handler runs here
        except KeyboardInterrupt:
            pass  # as a ctypes callback does
        real(data)

    monkeypatch.setattr(simulate_cmd, "_print_runs", swallowing)
    out = tmp_path / "out"
    result = runner.invoke(app, ["simulate", str(_cell(tmp_path, short=True)), "--out", str(out)])
    assert result.exit_code == 130, result.output
    assert "verdict:" in result.output  # it did run on to its end
    assert (
        "interrupted: Ctrl-C arrived while the command ran (a library swallowed it, so it ran "
        "on to its end); the exit code is 130, not its verdict's; "
        f"{out} holds this run's complete result set (written before the stop)"
    ) in result.output
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handler restored
