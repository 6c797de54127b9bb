"""RunPlan: one recipe per cell, its agreements checked; eqs. 12-13 against brute force;
the method registry as the one list of names."""

from __future__ import annotations

import dataclasses
import itertools
import typing
from pathlib import Path

import numpy as np
import pytest

from isocert.errors import CellError, ModelError
from isocert.model.build import Cell, load_cell
from isocert.safety.bounds import PairBounds, bounds_along
from isocert.safety.covering import CoveringCache
from isocert.sim.loop import KinematicPlant
from isocert.sim.plan import FilterPlan, RunPlan
from isocert.sim.scenario import build_reference, make_filter, run_spec, task_frame_index

CELLS = Path(__file__).resolve().parents[1] / "cells"


@pytest.fixture(scope="module")
def cell() -> Cell:
    return load_cell(CELLS / "ur5_paper.yaml")


@pytest.fixture(scope="module")
def plan(cell: Cell) -> RunPlan:
    return RunPlan.from_cell(cell, cache=CoveringCache(cell.spec.safety.ellipses))


def test_plan_holds_the_recipe_the_helpers_build(cell: Cell, plan: RunPlan) -> None:
    frame_ids, task_point = task_frame_index(cell)
    assert (plan.frame_ids, plan.task_point) == (frame_ids, task_point)
    assert plan.dt == cell.spec.controller.dt == plan.settings.dt == 0.002
    assert plan.cache.n == plan.settings.ellipses == 100
    assert len(plan.pairs.radius) == len(cell.pair_names) == 1
    # the nominal path: the reference sampled at every control step, computed independently
    ref = build_reference(cell, frame_ids, task_point)
    t = np.arange(0.0, ref.duration_s + 0.002, 0.002)
    np.testing.assert_array_equal(plan.nominal_path, ref.sample_many(t)[0])
    np.testing.assert_array_equal(plan.targets, ref.sample_many(ref.segment_end_times)[0])
    assert not plan.nominal_path.flags.writeable
    assert plan.default_horizon_s == 2.0 * ref.duration_s + 2.0
    # a filter and a run spec as the old helpers made them
    mine = plan.make_filter(15.0, enabled=False, solver="daqp")
    old = make_filter(cell, 15.0, enabled=False, solver="daqp", cache=plan.cache)
    assert mine.settings == old.settings and mine.settings.gamma == 15.0
    assert not mine.settings.enabled and mine.cache is plan.cache
    spec, old_spec = plan.run_spec("nominal", 10), run_spec(cell, "nominal", 10, reference=ref)
    assert (spec.dt, spec.frame_ids, spec.task_point, spec.kp, spec.kd) == (
        old_spec.dt, old_spec.frame_ids, old_spec.task_point, old_spec.kp, old_spec.kd,
    )  # fmt: skip
    assert spec.reference is plan.reference


def test_plan_refuses_what_does_not_agree(cell: Cell, plan: RunPlan) -> None:
    with pytest.raises(ModelError, match=r"ellipses asks for 100"):
        RunPlan.from_cell(cell, cache=CoveringCache(50))
    with pytest.raises(ModelError, match=r"FilterSettings\.dt"):
        dataclasses.replace(plan, settings=dataclasses.replace(plan.settings, dt=0.001))
    with pytest.raises(ModelError, match="the plan's dt"):
        dataclasses.replace(plan, dt=0.004)
    with pytest.raises(ModelError, match="KinematicPlant"):
        plan.check_plant(KinematicPlant(0.001))
    assert isinstance(plan.check_plant(KinematicPlant(0.002)), KinematicPlant)
    with pytest.raises(ModelError, match=r"\(T, 3\)"):
        dataclasses.replace(plan, nominal_path=np.full((4, 3), np.nan))
    with pytest.raises(CellError, match="--solver"):
        plan.make_filter(1.0, enabled=True, solver="no-such-solver")


def test_filter_plan_needs_no_task(cell: Cell) -> None:
    spec = cell.spec.model_copy(update={"task": None})
    no_task = dataclasses.replace(cell, spec=spec)
    with pytest.raises(CellError, match="task"):
        RunPlan.from_cell(no_task, cache=CoveringCache(100))
    fp = FilterPlan.from_cell(no_task, cache=CoveringCache(100))
    s = fp.safe_set(0, 1.0, 5.0)
    filt = fp.make_filter(1.0, enabled=True)
    assert s == filt.safe_set(0, 1.0, 5.0)


def test_bounds_along_is_the_maximum_over_the_boxes() -> None:
    """Eq. 12: max over |qdot_j| <= qdot_max_j of u.J qdot; eq. 13: max over the qddot box of
    u.(J qddot + drift). Both maxima of a linear function are at a vertex: check all 2^n."""
    rng = np.random.default_rng(3)
    P, n = 4, 5
    u = rng.normal(size=(P, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    J, drift = rng.normal(size=(P, 3, n)), rng.normal(size=(P, 3))
    qdot_max, qddot_max = rng.uniform(0.5, 2.0, n), rng.uniform(5.0, 40.0, n)
    uJ, u_drift, v_max, a_max = bounds_along(u, J, drift, qdot_max, qddot_max)
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))  # (2^n, n)
    for p in range(P):
        along = u[p] @ J[p]
        np.testing.assert_allclose(uJ[p], along, rtol=1e-12, atol=1e-12)
        assert u_drift[p] == pytest.approx(u[p] @ drift[p], abs=1e-12)
        assert v_max[p] == pytest.approx(np.max(signs * qdot_max @ along), abs=1e-12)
        best = np.max(signs * qddot_max @ along) + u[p] @ drift[p]
        assert a_max[p] == pytest.approx(best, abs=1e-12)
    # per-pair available accelerations (velocity box): row p uses its own row
    avail = rng.uniform(0.0, 10.0, (P, n))
    _, _, _, a_box = bounds_along(u, J, drift, qdot_max, avail)
    for p in range(P):
        best = np.max(signs * avail[p] @ (u[p] @ J[p])) + u[p] @ drift[p]
        assert a_box[p] == pytest.approx(best, abs=1e-12)


@pytest.mark.parametrize("hot_path", ["numpy", "fast"])
def test_pair_bounds_is_a_named_tuple(plan: RunPlan, hot_path: str) -> None:
    settings = dataclasses.replace(plan.settings, hot_path=hot_path)  # type: ignore[arg-type]
    safety = dataclasses.replace(plan, settings=settings).make_filter(1.0, enabled=True)
    cell = plan.cell
    q, qdot = cell.initial_q, np.full(cell.robot.n, 0.1)
    kin = cell.robot.point_kinematics(q, qdot, plan.frame_ids)
    human = kin.position[:1] - np.array([[0.0, 0.0, 0.3]])
    b = safety.pair_bounds(kin, qdot, human, np.zeros((1, 3)))
    assert isinstance(b, PairBounds)
    geo, uJ, _, v_max, a_max = b  # positional unpacking keeps working
    assert b.geometry is geo and b.v_max is v_max and b.a_max is a_max
    assert geo.d[0] == pytest.approx(0.3 - float(plan.pairs.radius[0]), abs=1e-12)
    J = kin.jacobian[0]
    np.testing.assert_allclose(uJ[0], geo.u_s[0] @ J, atol=1e-12)
    assert v_max[0] == pytest.approx(np.abs(geo.u_s[0] @ J) @ cell.qdot_max, abs=1e-12)


def test_one_list_of_method_names() -> None:
    """The registry is the list; the schema's Literal and the verdict's baselines must name
    the same methods (a method added to one list only fails here)."""
    from isocert.evidence import verdict
    from isocert.methods import BASELINES, METHODS, takes_gamma
    from isocert.model.cell import MethodName

    assert list(typing.get_args(MethodName)) == list(METHODS)
    assert tuple(verdict.BASELINES) == BASELINES
    assert [m for m in METHODS if takes_gamma(m)] == ["zcbf"]
