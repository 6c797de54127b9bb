"""The pure kinematic loop (no PyBullet) with the ZCBF filter against two obstacles.

Issue "ZCBF safety filter", done-when: a static obstacle on the path and an obstacle moving
across it at 0.4 m/s, for gamma = 1 and 15: no step leaves the true safe set S (checked
against S itself, not the covering's h), every contact happens at |v_rel| <= v_PFL, and the
loop returns its counts of steps outside the covering, infeasible and fallback steps.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from isocert.evidence.checks import safe_set_violations
from isocert.jobs.simulate import SimulationResult, simulate_cell
from isocert.model.build import load_cell
from isocert.sim.loop import KinematicPlant
from isocert.sim.scenario import make_filter

REPO = Path(__file__).resolve().parents[1]
PATH_MIDDLE = [0.49, -0.12, 0.43]  # m, halfway along the paper cell's tool path


def _cell_with(motion: dict[str, Any], tmp: Path) -> Path:
    data = yaml.safe_load((REPO / "cells" / "ur5_paper.yaml").read_text())
    data["robot"]["urdf"] = str(REPO / "cells" / "robots" / "ur5.urdf")
    data["human"]["motion"] = motion
    data["task"]["cycles"] = 1
    data["sim"]["methods"] = ["zcbf"]
    path = tmp / "cell.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _kinematic(cell_path: Path, duration: float) -> SimulationResult:
    cell = load_cell(cell_path)
    return simulate_cell(
        cell,
        gammas=[1.0, 15.0],
        duration_s=duration,
        plant_factory=lambda c: KinematicPlant(c.spec.controller.dt),
    )


@pytest.fixture(scope="module")
def static_obstacle(tmp_path_factory: pytest.TempPathFactory) -> SimulationResult:
    tmp = tmp_path_factory.mktemp("static")
    return _kinematic(_cell_with({"type": "static", "position": PATH_MIDDLE}, tmp), 4.0)


@pytest.fixture(scope="module")
def moving_obstacle(tmp_path_factory: pytest.TempPathFactory) -> SimulationResult:
    tmp = tmp_path_factory.mktemp("moving")
    motion = {
        "type": "periodic",
        "center": PATH_MIDDLE,
        "amplitude": [0.25, 0.0, 0.0],
        "period": 2 * np.pi * 0.25 / 0.4,  # peak speed 0.4 m/s across the path
    }
    return _kinematic(_cell_with(motion, tmp), 5.0)


@pytest.mark.parametrize("scenario", ["static_obstacle", "moving_obstacle"])
def test_zcbf_keeps_the_true_state_in_s_and_touches_slowly(
    scenario: str, request: pytest.FixtureRequest
) -> None:
    result: SimulationResult = request.getfixturevalue(scenario)
    assert [r.gamma for r in result.runs] == [1.0, 15.0]
    for run in result.runs:
        # Recompute the S check from the log, independently of the run's own summary.
        safety = make_filter(result.cell, run.gamma or 1.0, enabled=True, solver="daqp", cache=None)
        outside, _, active = safe_set_violations(run.log, safety)
        assert active.any(), f"{run.name}: the pair never became active: the test tests nothing"
        assert not outside.any(), f"{run.name}: {int(outside.sum())} steps outside S"
        assert run.invariance.steps_outside_safe_set == 0
        v_pfl = result.cell.regions[0].limits.v_pfl_m_s
        for contact in run.contacts:
            assert contact.speed_m_s <= v_pfl, f"{run.name}: contact at {contact.speed_m_s} m/s"
        assert np.all(np.isfinite(run.log.q)) and np.all(np.isfinite(run.log.qdot))
        inv = run.invariance.to_json()
        # every fallback step says why, and the step after an infeasible QP always brakes
        assert (
            inv["fallback_steps"]
            == sum(inv["fallback_reasons"].values())
            == int(run.log.fallback.sum())
        )
        after = np.flatnonzero(run.log.infeasible) + 1
        assert bool(np.all(run.log.fallback[after[after < len(run.log.t)]]))
        if scenario == "moving_obstacle":  # slow, ideally tracked: the QP is always solvable
            counts = ("steps_outside_covering", "infeasible_steps", "fallback_steps")
            assert [inv[k] for k in counts] == [0, 0, 0]
        else:  # the obstacle sits on the path: the tool reaches it and the contact brake acts
            assert inv["fallback_reasons"]["contact"] > 0
            assert inv["infeasible_steps"] > 0
            assert inv["fallback_reasons"]["after an infeasible step"] > 0


def test_static_obstacle_on_the_path_is_touched(static_obstacle: SimulationResult) -> None:
    # The obstacle sits on the nominal path: a filtered robot reaches it (contact at <= v_PFL
    # is what the set allows) or goes around it; either way the pair is active for a while.
    for run in static_obstacle.runs:
        assert run.invariance.active_steps > 100
        assert run.min_distance_m < 0.05


def test_no_human_leaves_the_nominal_motion_unchanged(tmp_path: Path) -> None:
    far = {"type": "static", "position": [50.0, 50.0, 50.0]}
    cell = load_cell(_cell_with(far, tmp_path))
    plant = lambda c: KinematicPlant(c.spec.controller.dt)  # noqa: E731
    data = yaml.safe_load(cell.path.read_text())
    data["sim"]["methods"] = ["nominal", "zcbf"]
    cell.path.write_text(yaml.safe_dump(data))
    cell = load_cell(cell.path)
    result = simulate_cell(cell, gammas=[15.0], duration_s=3.0, plant_factory=plant)
    nominal, zcbf = result.runs
    assert nominal.method == "nominal" and zcbf.method == "zcbf"
    np.testing.assert_array_equal(nominal.log.q, zcbf.log.q)
    assert zcbf.invariance.fallback_steps == 0 and zcbf.invariance.active_steps == 0


def test_an_unfiltered_run_into_a_static_obstacle_leaves_s(tmp_path: Path) -> None:
    """The check that finds 0 steps outside S in the zcbf runs finds them in a run that
    must leave S: the nominal task driven through a static obstacle on its path."""
    data = yaml.safe_load(
        _cell_with({"type": "static", "position": PATH_MIDDLE}, tmp_path).read_text()
    )
    data["sim"]["methods"] = ["nominal"]
    path = tmp_path / "nominal.yaml"
    path.write_text(yaml.safe_dump(data))
    cell = load_cell(path)
    plant = lambda c: KinematicPlant(c.spec.controller.dt)  # noqa: E731
    (run,) = simulate_cell(cell, duration_s=4.0, plant_factory=plant).runs
    safety = make_filter(cell, 1.0, enabled=True, solver="daqp", cache=None)
    outside, margin, active = safe_set_violations(run.log, safety)
    n_out = int(outside.any(axis=1).sum())
    assert n_out > 0 and run.invariance.steps_outside_safe_set == n_out
    assert run.invariance.worst_safe_set_margin_m_s == float(margin[active].min()) < 0.0
    e_max = cell.regions[0].limits.e_max_J
    assert max(c.energy_J for c in run.contacts) > e_max  # and it hits the person too hard


class _FrozenPlant:
    """A robot that never moves, whatever it is commanded."""

    def step(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> tuple[Any, Any]:
        return q, np.zeros_like(qdot)


def test_the_loop_does_not_stop_early_while_a_waypoint_is_unreached(tmp_path: Path) -> None:
    """A closed task ends where it starts, so a robot that never moves is "at the final
    waypoint, slow" once the reference clock has run out. The loop must not stop the run
    there: the task-progress check counts 0 waypoints reached, and a cut run is judged
    incomplete for the wrong reason (it was cut, not slow). It runs the whole horizon."""
    cell = load_cell(_cell_with({"type": "static", "position": [2.0, 2.0, 2.0]}, tmp_path))
    from isocert.sim.plan import RunPlan

    plan = RunPlan.from_cell(cell)
    assert np.linalg.norm(plan.targets[-1] - plan.nominal_path[0]) < 1e-9  # a closed task
    duration = plan.reference.duration_s + 1.0
    result = simulate_cell(
        cell, duration_s=duration, methods=["nominal"], plant_factory=lambda c: _FrozenPlant()
    )
    (run,) = result.runs
    assert run.progress.reached == 0
    assert run.log.steps == round(duration / cell.spec.controller.dt)
    assert run.log.cycle_time_s is None
