"""The runs of ``simulate`` in forked workers: the same results as in one process, bit for bit;
progress per run; a worker's error is the same error; Ctrl-C ends the workers too."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from isocert.cli import app
from isocert.errors import CellError, ModelError, UsageError
from isocert.evidence.verdict import decide
from isocert.jobs.analysis import analyze_cell
from isocert.jobs.simulate import SimulationResult, simulate_cell, write_results
from isocert.jobs.simulate_pool import resolve_workers
from isocert.model.build import Cell, load_cell
from isocert.safety.covering import CoveringCache
from isocert.sim.loop import KinematicPlant, RunLog

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "cells" / "ur5_paper.yaml"
runner = CliRunner()


def _volatile_free(data: Any) -> Any:
    if isinstance(data, dict):
        return {
            k: _volatile_free(v)
            for k, v in data.items()
            if k not in ("wall_time_s", "build_time_s")
        }
    if isinstance(data, list):
        return [_volatile_free(v) for v in data]
    return data


def _logs_equal(a: RunLog, b: RunLog) -> None:
    for name in a.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, name
            if x.dtype == object:
                assert x.tolist() == y.tolist(), name
            else:  # bit for bit, NaN included
                assert x.tobytes() == y.tobytes(), name
        elif isinstance(x, dict):
            assert x.keys() == y.keys(), name
            for k in x:
                assert np.asarray(x[k]).tobytes() == np.asarray(y[k]).tobytes(), (name, k)
        else:
            assert x == y, name


@pytest.fixture(scope="module")
def paper() -> Cell:
    return load_cell(PAPER)


@pytest.fixture(scope="module")
def both(
    paper: Cell, tmp_path_factory: pytest.TempPathFactory
) -> dict[int, tuple[SimulationResult, CoveringCache]]:
    """The paper cell's five runs (PyBullet, 4 s: the person meets the unfiltered robot at
    3.7 s) serially and in two workers, each from an EMPTY covering store of its own (every
    covering built); the workers also format the time series (``prepare_files``)."""
    out = {}
    for workers in (1, 2):
        store = tmp_path_factory.mktemp(f"store{workers}")
        cache = CoveringCache(paper.spec.safety.ellipses, store)
        result = simulate_cell(
            paper, gammas=[1.0, 15.0], duration_s=4.0, cache=cache, workers=workers,
            prepare_files=workers == 2,
        )  # fmt: skip
        out[workers] = (result, cache)
    return out


def test_two_workers_give_the_serial_results_bit_for_bit(
    paper: Cell, both: dict[int, tuple[SimulationResult, CoveringCache]]
) -> None:
    serial, pooled = both[1][0], both[2][0]
    assert [r.name for r in pooled.runs] == [
        "nominal", "pfl_conservative", "ssm", "zcbf_gamma1", "zcbf_gamma15",
    ]  # fmt: skip
    a, b = _volatile_free(serial.to_json()), _volatile_free(pooled.to_json())
    assert json.dumps(a, allow_nan=False) == json.dumps(b, allow_nan=False)
    for x, y in zip(serial.runs, pooled.runs, strict=True):
        _logs_equal(x.log, y.log)
        assert x.contacts == y.contacts
    # the person touches the unfiltered runs in these 4 s: the comparison is not of empties
    assert sum(len(r.contacts) for r in serial.runs) > 0
    analysis = analyze_cell(paper, nominal=False).to_json()
    meta = {"command": "test", "created": "t"}
    v1 = decide(serial.to_json() | meta, analysis)
    v2 = decide(pooled.to_json() | meta, analysis)
    assert (v1.status, v1.exit_code, v1.reasons) == (v2.status, v2.exit_code, v2.reasons)


def test_the_files_formatted_in_workers_are_those_formatted_here(
    both: dict[int, tuple[SimulationResult, CoveringCache]], tmp_path: Path
) -> None:
    serial, pooled = both[1][0], both[2][0]
    assert all(r.timeseries is None for r in serial.runs)
    assert all(r.timeseries for r in pooled.runs)
    write_results(serial, tmp_path / "serial")
    write_results(pooled, tmp_path / "pooled")
    for r in serial.runs:
        a = (tmp_path / "serial" / r.name / "timeseries.csv").read_bytes()
        b = (tmp_path / "pooled" / r.name / "timeseries.csv").read_bytes()
        assert a == b and a.count(b"\n") == r.log.steps + 1, r.name
    a, b = (json.loads((tmp_path / x / "results.json").read_text()) for x in ("serial", "pooled"))
    assert _volatile_free(a) == _volatile_free(b)


def test_coverings_built_in_workers_are_counted_once_and_kept_here(
    both: dict[int, tuple[SimulationResult, CoveringCache]],
) -> None:
    (serial, serial_cache), (pooled, pooled_cache) = both[1], both[2]
    assert serial.covering_builds == serial_cache.builds > 0  # the stores were empty
    assert pooled.covering_builds == serial.covering_builds
    # the workers built them; this process holds them all, without reading one from disk
    assert pooled_cache.builds == 0 and pooled_cache.loaded == 0
    assert set(pooled_cache.held_keys()) == set(serial_cache.held_keys())
    for key in serial_cache.held_keys():
        x, y = serial_cache.normalised_of(key), pooled_cache.normalised_of(key)
        assert all(np.array_equal(getattr(x, f), getattr(y, f)) for f in "DVab")


def test_progress_reports_every_run_from_start_to_end(paper: Cell) -> None:
    seen: list[tuple[int, int, int]] = []
    plant = lambda c: KinematicPlant(c.spec.controller.dt)  # noqa: E731
    result = simulate_cell(
        paper, gammas=[1.0, 15.0], duration_s=1.0, plant_factory=plant, workers=2,
        on_progress=lambda i, k, total: seen.append((i, k, total)),
    )  # fmt: skip
    total = 500  # 1.0 s at dt 2 ms
    for i in range(len(result.runs)):
        mine = [(k, t) for j, k, t in seen if j == i]
        assert mine[0] == (0, total) and mine[-1] == (total, total), (i, mine)
        ks = [k for k, _ in mine]
        assert ks == sorted(ks)


def _factory_failing_in_a_worker(parent: int, *, die: bool) -> Any:
    def factory(cell: Cell) -> KinematicPlant:
        if os.getpid() != parent:
            if die:
                os._exit(3)  # a worker killed mid-run (e.g. out of memory)
            raise CellError(str(cell.path), "sim.mode", "a mode this test refuses")
        return KinematicPlant(cell.spec.controller.dt)

    return factory


def test_an_error_in_a_worker_is_the_same_error(paper: Cell) -> None:
    factory = _factory_failing_in_a_worker(os.getpid(), die=False)
    with pytest.raises(CellError) as caught:
        simulate_cell(paper, gammas=[15.0], duration_s=0.2, plant_factory=factory, workers=2)
    assert (caught.value.file, caught.value.key_path) == (str(paper.path), "sim.mode")
    assert str(caught.value) == f"{paper.path}: sim.mode: a mode this test refuses"


def test_a_worker_that_dies_is_a_model_error_not_a_traceback(paper: Cell) -> None:
    factory = _factory_failing_in_a_worker(os.getpid(), die=True)
    with pytest.raises(ModelError, match=r"ended without a result.*--workers 1"):
        simulate_cell(paper, gammas=[15.0], duration_s=0.2, plant_factory=factory, workers=2)


def test_workers_below_one_are_refused() -> None:
    with pytest.raises(UsageError, match="--workers: a whole number >= 1"):
        resolve_workers(0, 5)
    assert resolve_workers(8, 3) == 3 and resolve_workers(1, 5) == 1
    result = runner.invoke(app, ["simulate", str(PAPER), "--workers", "0"])
    assert result.exit_code == 2, result.output
    assert "--workers: a whole number >= 1" in result.output


def _alive_with(marker: str) -> list[int]:
    """Pids of the processes whose command line names ``marker`` (the forked workers carry
    their parent's command line)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes()
            state = (entry / "stat").read_text().split(") ", 1)[1][0]
        except OSError:
            continue
        if marker.encode() in cmd and state != "Z":
            found.append(int(entry.name))
    return found


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads /proc to find the workers")
@pytest.mark.parametrize("to", ["group", "parent"])
def test_sigint_ends_the_workers_and_leaves_no_output(tmp_path: Path, to: str) -> None:
    """Ctrl-C in a terminal reaches the whole group (the workers end themselves); a SIGINT
    to the parent alone must end the workers too (the parent terminates them)."""
    data = yaml.safe_load(PAPER.read_text())
    data["robot"]["urdf"] = str(REPO / "cells" / "robots" / "ur5.urdf")
    data["sim"]["methods"] = ["zcbf"]
    cell = tmp_path / "pool_sigint_cell.yaml"
    cell.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    cache = tmp_path / "cache"
    env = os.environ | {"ISOCERT_CACHE_DIR": str(cache), "COLUMNS": "200"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "isocert.cli", "simulate", str(cell), "--gamma", "1", "15",
         "--workers", "2", "--out", str(out)],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 240  # both workers forked and running
        while len(_alive_with(str(cell))) < 3 and proc.poll() is None:
            assert time.monotonic() < deadline, "the workers never started"
            time.sleep(0.1)
        assert proc.poll() is None, proc.communicate()
        time.sleep(1.0)
        if to == "group":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            os.kill(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, (stdout, stderr)
    assert "Traceback" not in stderr and "verdict:" not in stdout, (stdout, stderr)
    assert not out.exists()
    deadline = time.monotonic() + 10
    while _alive_with(str(cell)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _alive_with(str(cell)) == []


def test_stop_pool_ends_running_workers() -> None:
    """shutdown() drops the executor's process table: it is read first (before, a running
    worker went on to the end of its run after a failure elsewhere)."""
    import multiprocessing
    import time
    from concurrent.futures import ProcessPoolExecutor

    from isocert.jobs.simulate_pool import stop_pool

    pool = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("fork"))
    for _ in range(3):
        pool.submit(time.sleep, 60)
    deadline = time.monotonic() + 10.0
    while len(pool._processes or {}) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    workers = list((pool._processes or {}).values())
    assert len(workers) == 2
    stop_pool(pool)
    assert not any(p.is_alive() for p in workers)
