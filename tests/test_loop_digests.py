"""Whole runs of the paper cell, bit for bit: every RunLog array, every run's results.json
entry and its timeseries.csv against SHA-256 digests pinned from main (before the loop's
per-step work was cut, 2026-12-16), with the kinematic plant and with PyBullet.

A speed-up of the loop, the methods, the world's logging hook or the per-run files must
leave these digests as they are (the numbers policy of issue 15: the same floating-point
operations in the same order). A change that moves a logged number ON PURPOSE rewrites them
with ``ISOCERT_WRITE_LOG_DIGESTS=1 .venv/bin/pytest tests/test_loop_digests.py`` and says in
its commit how much which numbers moved. The digests are of the platform the project runs on
(Linux x86_64, NumPy and OpenBLAS in pyproject.toml's ranges; OpenBLAS picks its kernels by
CPU, and a 3-vector dot product with or without FMA differs in the last bit).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from isocert.jobs.simulate import SimulationResult, simulate_cell
from isocert.model.build import Cell, load_cell
from isocert.sim.loop import KinematicPlant, RunLog

REPO = Path(__file__).resolve().parents[1]
PINNED = REPO / "tests" / "data" / "loop" / "paper_run_digests.json"
WRITE = os.environ.get("ISOCERT_WRITE_LOG_DIGESTS") == "1"
#: RunLog fields main did not log: checked by their own tests (test_loop_kinematics.py).
NEW_FIELDS = ("point_position", "point_velocity", "frame_ids")
#: Steps of each run of `isocert simulate cells/ur5_paper.yaml --gamma 1 15` (either plant).
STEPS = {
    "nominal": 2257, "pfl_conservative": 4498, "ssm": 9795, "zcbf_gamma1": 2652,
    "zcbf_gamma15": 2624,
}  # fmt: skip


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _array(a: Any) -> str:
    x = np.asarray(a)
    body = json.dumps(x.tolist()).encode() if x.dtype == object else x.tobytes()
    return _sha(f"{x.dtype.str}{x.shape}".encode() + body)


def log_digests(log: RunLog) -> dict[str, str]:
    """SHA-256 of every field of ``log`` (arrays with dtype and shape) and of every extra
    series, keyed ``field`` and ``extra.<key>``."""
    out: dict[str, str] = {}
    for name in log.__dataclass_fields__:
        if name in NEW_FIELDS:
            continue
        value = getattr(log, name)
        if isinstance(value, np.ndarray):
            out[name] = _array(value)
        elif isinstance(value, dict):
            for key in sorted(value):
                out[f"extra.{key}"] = _array(value[key])
        else:
            out[name] = _sha(json.dumps(value).encode())
    return out


def _volatile_free(data: Any) -> Any:
    if isinstance(data, dict):
        return {k: _volatile_free(v) for k, v in data.items() if k != "wall_time_s"}
    if isinstance(data, list):
        return [_volatile_free(v) for v in data]
    return data


def run_digests(result: SimulationResult) -> dict[str, dict[str, str]]:
    out = {}
    for r in result.runs:
        assert r.timeseries is not None
        d = log_digests(r.log)
        d["results.json"] = _sha(json.dumps(_volatile_free(r.to_json()), allow_nan=False).encode())
        d["timeseries.csv"] = _sha(r.timeseries.encode())
        out[r.name] = d
    return out


@pytest.fixture(scope="module")
def paper() -> Cell:
    return load_cell(REPO / "cells" / "ur5_paper.yaml")


@pytest.mark.parametrize("mode", ["kinematic_loop", "pybullet"])
def test_whole_runs_of_the_paper_cell_are_those_of_main_bit_for_bit(paper: Cell, mode: str) -> None:
    plant = (lambda c: KinematicPlant(c.spec.controller.dt)) if mode == "kinematic_loop" else None
    result = simulate_cell(
        paper, gammas=[1.0, 15.0], plant_factory=plant, workers=2, prepare_files=True
    )
    got = run_digests(result)
    pinned = json.loads(PINNED.read_text()) if PINNED.exists() else {}
    if WRITE:
        pinned[mode] = got
        PINNED.parent.mkdir(parents=True, exist_ok=True)
        PINNED.write_text(json.dumps(pinned, indent=1, sort_keys=True) + "\n")
    want = pinned[mode]
    assert sorted(got) == sorted(want)
    # whole runs, the SSM one held for the whole horizon, and the person is met
    assert {r.name: r.log.steps for r in result.runs} == STEPS
    assert sum(len(r.contacts) for r in result.runs) > 0
    for name in want:
        differ = sorted(k for k in want[name] if got[name].get(k) != want[name][k])
        assert not differ, f"{mode} {name}: {differ} differ from main's"
        assert sorted(got[name]) == sorted(want[name]), f"{mode} {name}: fields differ"
