"""DAQP's C entry point from numba (isocert.safety.daqp_native) and the fused compiled step
(isocert.safety.faststep) against ``daqp.solve`` and the three-kernel step: bit for bit."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from collections import Counter
from importlib import metadata
from pathlib import Path

import daqp
import numpy as np
import pytest

from isocert.jobs.simulate import simulate_cell
from isocert.model.build import Cell, load_cell
from isocert.safety import daqp_native as dn
from isocert.safety.covering import CoveringCache
from isocert.safety.filter import FilterResult, FilterSettings, PairSpec, SafetyFilter
from isocert.safety.qp import make_backend
from isocert.sim.loop import KinematicPlant

CELLS = Path(__file__).resolve().parents[1] / "cells"
UR5_POINTS = ["tool0", "wrist_3_link", "wrist_2_link", "wrist_1_link", "forearm_link"]
Q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])

# Where the structs are known (this release of daqp, 64 bits) the native call must be on: a
# failed self-test there is a failure here, not a skip.
pytestmark = pytest.mark.skipif(
    metadata.version("daqp") not in dn.ABI_VERSIONS, reason="another daqp release"
)


def test_the_native_call_is_enabled_here() -> None:
    assert dn.load() is not None


@pytest.fixture(scope="module")
def cell() -> Cell:
    return load_cell(CELLS / "ur5_paper.yaml")


@pytest.fixture(scope="module")
def cache() -> CoveringCache:
    return CoveringCache(100)


def test_native_solve_is_daqp_solve_bit_for_bit() -> None:
    """x, the exit flag and the multipliers of ``native_solve`` equal ``daqp.solve``'s in
    every bit, cold and warm-started, with 0-4 rows, feasible and infeasible; a failed
    solve leaves no warm start."""
    settings = dn.load()
    assert settings is not None
    rng = np.random.default_rng(5)
    n, R = 6, 4
    prob, res = np.zeros(dn.PROB_WORDS, np.int64), np.zeros(dn.RES_WORDS, np.int64)
    sense, dual, dual_len = np.zeros(n + R, np.int32), np.zeros(n + R), np.zeros(1, np.int64)
    flags: Counter[int] = Counter()
    for trial in range(3000):
        J = rng.normal(size=(3, n))
        H = 2.0 * (J.T @ J) + 2e-3 * np.eye(n)
        f = -2.0 * (J.T @ rng.normal(size=3)) * rng.uniform(0.1, 50.0)
        k = int(rng.integers(0, R + 1))
        C = np.ascontiguousarray(rng.normal(size=(R, n)) * rng.uniform(0.01, 10.0))
        box = rng.uniform(0.1, 40.0, n)
        upper = np.concatenate([box, np.full(R, 1e30)])[: n + k]
        lower = np.concatenate([-box, rng.normal(size=R) * rng.uniform(0.1, 300.0)])[: n + k]
        start = rng.normal(size=n + k) * (rng.uniform(size=n + k) < 0.4)
        warm = trial % 2 == 0
        x_ref, _, flag_ref, info = daqp.solve(
            H, f, C[:k], upper, lower, np.zeros(n + k, np.int32),
            dual_start=start if warm else None,
        )  # fmt: skip
        dual[: n + k] = start
        dual_len[0] = n + k if warm else -1
        x = np.empty(n)
        flag = dn.native_solve(
            prob, res, settings, H, f, C, upper, lower, sense, x, dual, dual_len, k
        )
        flags[int(flag)] += 1
        assert flag == flag_ref, trial
        if flag >= 1:
            assert x.tobytes() == x_ref.tobytes(), trial
            assert dual[: n + k].tobytes() == info["lam"].tobytes(), trial
            assert dual_len[0] == n + k
        else:
            assert dual_len[0] == -1
    assert flags[1] > 1000 and flags[-1] > 100, flags  # solved and infeasible problems met


def test_other_daqp_releases_and_the_switch_use_daqp_solve(monkeypatch: pytest.MonkeyPatch) -> None:
    """The structs are DAQP 0.11.0's: a release whose self-test fails or another release
    is not called natively, nor with ISOCERT_DAQP_NATIVE=0 (a fresh process: the choice is
    made once)."""
    assert dn._enable() is not None
    monkeypatch.setattr(dn, "_self_test", lambda settings: False)  # answers not daqp.solve's
    assert dn._enable() is None
    monkeypatch.setattr(dn.metadata, "version", lambda name: "0.7.2")
    assert dn._enable() is None
    code = "from isocert.safety import daqp_native as dn; print(dn.load() is None)"
    env = dict(os.environ, ISOCERT_DAQP_NATIVE="0")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == "True", out.stderr
    env[dn.NATIVE_ENV] = "1"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == "False", out.stderr


def _pair_filters(
    cell: Cell, points: int, regions: int, settings: FilterSettings, cache: CoveringCache
) -> tuple[SafetyFilter, SafetyFilter]:
    P = points * regions
    pairs = PairSpec(
        point_index=np.repeat(np.arange(points), regions),
        region_index=np.tile(np.arange(regions), points),
        radius=np.full(P, 0.1),
        v_pfl=np.linspace(0.15, 0.35, P),
        true_radius=np.full(P, 0.09),
    )
    r = cell.robot
    s = dataclasses.replace(settings, hot_path="fast")
    fused, split = (
        SafetyFilter(
            pairs,
            cell.qdot_max,
            cell.qddot_max,
            r.q_lower,
            r.q_upper,
            make_backend("daqp"),
            s,
            cache,
        )
        for _ in range(2)
    )
    assert fused._fast is not None and split._fast is not None
    assert fused._fast.native is not None
    split._fast.native = None  # the three-kernel step with daqp.solve
    return fused, split


def _same_bits(a: FilterResult, b: FilterResult, where: str) -> None:
    for field in dataclasses.fields(FilterResult):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if isinstance(y, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, (where, field.name)
            assert x.tobytes() == y.tobytes(), (where, field.name, x, y)
        else:
            assert x == y, (where, field.name, x, y)


SETTINGS = {
    "paper": FilterSettings(gamma=15.0),
    "gamma1": FilterSettings(gamma=1.0),
    "kinematic_vstar": FilterSettings(gamma=5.0, braking="kinematic", v_star=0.1),
    "no_guard": FilterSettings(gamma=15.0, discrete_guard=False),
    "monitor_only": FilterSettings(gamma=15.0, enabled=False),
}


@pytest.mark.parametrize("name,points,regions", [(k, 1, 1) for k in SETTINGS] + [("paper", 5, 2)])
def test_fused_step_is_the_three_kernel_step_bit_for_bit(
    cell: Cell, cache: CoveringCache, name: str, points: int, regions: int
) -> None:
    """A sequence of states (so that the warm start carries over) near and away from the
    person, in contact too: every field of every result and the warm start identical."""
    fused, split = _pair_filters(cell, points, regions, SETTINGS[name], cache)
    ids = tuple(cell.robot.frame_id(f) for f in UR5_POINTS[:points])
    rng = np.random.default_rng(3)
    kinds: Counter[str] = Counter()
    for i in range(400):
        q, qdot = Q0 + rng.uniform(-0.3, 0.3, 6), rng.uniform(-1.5, 1.5, 6)
        kin = cell.robot.point_kinematics(q, qdot, ids)
        reach = (0.02, 0.15, 0.6)[i % 3]
        hp = kin.position[0] + rng.uniform(-reach, reach, (regions, 3))
        hv, ha = rng.normal(size=(regions, 3)) * 0.3, rng.normal(size=(regions, 3))
        xdd = rng.normal(size=3) * 3.0
        a = fused.step(kin, q, qdot, 0, xdd, hp, hv, ha)
        b = split.step(kin, q, qdot, 0, xdd, hp, hv, ha)
        _same_bits(a, b, f"{name} step {i}")
        assert fused._previous_infeasible == split._previous_infeasible
        fb, sb = fused.backend, split.backend
        assert fb.dual_len[0] == sb.dual_len[0]  # type: ignore[attr-defined]
        L = int(fb.dual_len[0])  # type: ignore[attr-defined]
        assert fb.dual[:L].tobytes() == sb.dual[:L].tobytes()  # type: ignore[attr-defined]
        kinds["active"] += bool(a.active.any())
        kinds["fallback"] += a.fallback
        kinds["nominal"] += not a.active.any()
    assert kinds["nominal"] > 50, kinds
    if name != "monitor_only":
        assert kinds["active"] > 50 and kinds["fallback"] > 5, kinds


def test_whole_runs_fused_equal_the_three_kernel_step(
    monkeypatch: pytest.MonkeyPatch, cell: Cell, cache: CoveringCache
) -> None:
    """The paper cell's five runs (kinematic loop, 4 s): every logged array identical with
    the fused step and without it; the gamma-1 run met infeasible and fallback steps."""
    runs = {}
    for native in (True, False):
        if not native:
            monkeypatch.setattr(dn, "load", lambda: None)
        monkeypatch.setenv("ISOCERT_HOT_PATH", "fast")
        runs[native] = simulate_cell(
            cell, gammas=[1.0, 15.0], cache=cache, duration_s=4.0,
            plant_factory=lambda c: KinematicPlant(c.spec.controller.dt),
        )  # fmt: skip
    for ra, rb in zip(runs[True].runs, runs[False].runs, strict=True):
        assert ra.name == rb.name and ra.log.steps == rb.log.steps
        for field in dataclasses.fields(ra.log):
            x, y = getattr(ra.log, field.name), getattr(rb.log, field.name)
            if isinstance(y, np.ndarray):
                same = list(x) == list(y) if y.dtype == object else x.tobytes() == y.tobytes()
                assert same, (ra.name, field.name)
        assert ra.log.cycle_time_s == rb.log.cycle_time_s
        assert ra.log.extra.keys() == rb.log.extra.keys()
        for key, series in rb.log.extra.items():
            assert ra.log.extra[key].tobytes() == series.tobytes(), (ra.name, key)
    z1 = next(r for r in runs[True].runs if r.name == "zcbf_gamma1")
    assert z1.log.fallback.any() and z1.log.infeasible.any()
