"""preflight(): what simulate needs, checked before anything runs; the step budget."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_cell import BUNDLED, bundled, write_cell

from isocert.errors import CellError
from isocert.human.motion import control_times
from isocert.jobs.preflight import MAX_STEPS_PER_RUN, estimated_log_bytes, preflight
from isocert.jobs.simulate import simulate_cell
from isocert.model.build import load_cell
from isocert.sim.loop import KinematicPlant
from isocert.sim.scenario import build_reference, task_frame_index


def test_preflight_of_the_bundled_cell() -> None:
    cell = load_cell(BUNDLED)
    checked = preflight(cell)
    reference = build_reference(cell, *task_frame_index(cell))
    assert [m for m, _ in checked.runs] == ["nominal", "pfl_conservative", "ssm", "zcbf", "zcbf"]
    assert [g for _, g in checked.runs] == [None, None, None, 1.0, 15.0]
    expected = 2.0 * reference.duration_s * checked.pfl_time_scale + 2.0
    assert checked.horizon_s == pytest.approx(expected, rel=1e-12)
    # what the runs take at most: the motion's control grid, round(horizon / dt) steps
    assert checked.steps_per_run == len(control_times(checked.horizon_s, 0.002))
    assert checked.motion.startswith("periodic")
    assert checked.log_bytes == estimated_log_bytes(cell, checked.steps_per_run, 5)


def test_preflight_duration_and_gammas_override_the_cell() -> None:
    checked = preflight(load_cell(BUNDLED), gammas=[2.0], duration_s=1.0)
    assert checked.horizon_s == 1.0
    assert checked.steps_per_run == 500  # t = 0, 2 ms, ..., 998 ms
    assert checked.runs[-1] == ("zcbf", 2.0)


@pytest.mark.parametrize("duration", [0.0, -1.0, float("nan"), float("inf"), 1e308])
def test_simulate_cell_refuses_a_horizon_it_cannot_run(duration: float) -> None:
    """Before: `duration_s or ...` ignored 0; 1e308 allocated until _ArrayMemoryError."""
    with pytest.raises(CellError) as info:
        simulate_cell(load_cell(BUNDLED), duration_s=duration)
    assert info.value.file == "--duration"


def test_budget_boundary(tmp_path: Path) -> None:
    data = bundled()
    data["sim"]["duration"] = MAX_STEPS_PER_RUN * 0.002  # exactly the budget
    data["sim"]["methods"] = ["nominal"]
    assert preflight(load_cell(write_cell(tmp_path, data))).steps_per_run == MAX_STEPS_PER_RUN
    data["sim"]["duration"] = MAX_STEPS_PER_RUN * 0.002 * 1.001
    with pytest.raises(CellError) as info:
        preflight(load_cell(write_cell(tmp_path, data)))
    assert info.value.key_path == "sim.duration"


def test_memory_budget_counts_runs_and_pairs(tmp_path: Path) -> None:
    data = bundled()
    data["sim"]["duration"] = 3900.0  # 1.95e6 steps: within the per-run budget
    data["safety"]["gamma"] = [float(g) for g in range(1, 41)]  # 43 runs
    with pytest.raises(CellError) as info:
        preflight(load_cell(write_cell(tmp_path, data)))
    assert info.value.key_path == "sim.duration"
    assert "GiB" in info.value.expected


@pytest.mark.parametrize("name", ["ur5_paper.yaml", "ur5_paper_whole_body.yaml"])
def test_the_log_estimate_covers_a_real_runs_arrays(name: str) -> None:
    """The budget's per-run bytes are at least what a RunLog's arrays hold (and not far
    above): a new logged field must be counted."""
    cell = load_cell(BUNDLED.parent / name)
    r = simulate_cell(
        cell, duration_s=0.2, methods=["nominal"], workers=1,
        plant_factory=lambda c: KinematicPlant(c.spec.controller.dt),
    )  # fmt: skip
    log = r.runs[0].log
    arrays = [v for v in vars(log).values() if isinstance(v, np.ndarray) and v.dtype != object]
    held = sum(a.nbytes for a in arrays)
    per_run = estimated_log_bytes(cell, log.steps, 1) - estimated_log_bytes(cell, log.steps, 0)
    assert held <= per_run <= 1.2 * held
