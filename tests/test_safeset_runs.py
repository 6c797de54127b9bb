"""``checks.safe_set_violations`` (each pair's steps at once, ``evidence.safeset_runs``)
against its step-by-step reference ``safe_set_violations_by_step`` (one ``SafeSetParams``
per step and pair): bit for bit on the whole runs of the paper cell and on random states
under every setting of the safe set, and the same errors where a value is refused."""

from __future__ import annotations

import itertools
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from isocert.errors import ModelError
from isocert.evidence.checks import safe_set_violations, safe_set_violations_by_step
from isocert.evidence.safeset_runs import pair_states
from isocert.jobs.simulate import simulate_cell
from isocert.model.build import load_cell
from isocert.safety.bounds import safe_set_for
from isocert.safety.covering import CoveringCache
from isocert.safety.filter import FilterSettings
from isocert.sim.loop import KinematicPlant, RunLog, _empty_log
from isocert.sim.scenario import make_filter

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "cells" / "ur5_paper.yaml"


def _same(got: tuple[np.ndarray, ...], want: tuple[np.ndarray, ...]) -> None:
    """Equal arrays, bit for bit (the sign of a zero and inf included)."""
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert g.dtype == w.dtype and g.shape == w.shape
        assert g.tobytes() == w.tobytes()


def _filter(settings: FilterSettings, v_pfl: list[float]) -> Any:
    """What the checks use of a SafetyFilter: its settings, pairs' v_PFL and safe_set."""
    pairs = SimpleNamespace(v_pfl=np.array(v_pfl))
    return SimpleNamespace(
        settings=settings,
        pairs=pairs,
        safe_set=lambda p, vm, am: safe_set_for(settings, float(pairs.v_pfl[p]), vm, am),
    )


def test_whole_runs_of_the_paper_cell_bit_for_bit() -> None:
    cell = load_cell(PAPER)
    result = simulate_cell(
        cell, gammas=[1.0, 15.0], plant_factory=lambda c: KinematicPlant(c.spec.controller.dt)
    )
    safety = make_filter(
        cell, 15.0, enabled=True, solver="daqp", cache=CoveringCache(cell.spec.safety.ellipses)
    )
    outside_steps, active_runs = 0, 0
    for r in result.runs:
        got = safe_set_violations(r.log, safety)
        _same(got, safe_set_violations_by_step(r.log, safety))
        outside_steps += int(got[0].sum())
        active_runs += int(got[2].any())
    assert active_runs == 4  # all but SSM, which stops before d_max
    assert outside_steps > 0  # the unfiltered runs leave S: both branches are compared


def _random_log(rng: np.random.Generator, T: int, v_pfl: list[float]) -> RunLog:
    P = len(v_pfl)
    log = _empty_log(T, 1, P)
    log.t = np.arange(T) * 0.002
    log.steps = T
    log.d = rng.uniform(-0.05, 1.5, (T, P))
    log.d[::17] = 0.0
    log.d[5::17] = -0.0
    log.v_rel = rng.uniform(-3.0, 3.0, (T, P))
    log.v_max = rng.uniform(0.0, 2.0, (T, P))
    log.v_max[::13] = 0.0
    log.v_max[3::13] = -0.0
    log.v_max[7::13] = np.array(v_pfl) * 0.5  # a cap below v_PFL
    log.a_max = rng.uniform(-1.0, 5.0, (T, P))  # below the floor: clipped
    log.a_max[::11] = 0.0
    log.a_max[4::11] = 1e-9
    for p, vp in enumerate(v_pfl):  # states on the edge v_rel = -v_PFL at contact
        log.v_rel[::17, p] = -vp
        log.v_rel[5::17, p] = -0.0 if vp == 0.0 else -vp
    return log


SETTINGS = [
    replace(FilterSettings(), braking=b, kind=k, v_star=vs, d_max=dm, v_up=vu)
    for (b, vs), k, dm, vu in itertools.product(
        [("paper", 0.0), ("kinematic", 0.0), ("kinematic", 0.1)],
        ["paper", "extended"],
        [None, 0.05, 3.0],
        [None, 0.7],
    )
]


@pytest.mark.parametrize("k", range(len(SETTINGS)))
def test_random_states_under_every_setting_bit_for_bit(k: int) -> None:
    settings = SETTINGS[k]
    v_pfl = [0.2324, 1.5, 0.1]
    log = _random_log(np.random.default_rng(100 + k), 2000, v_pfl)
    safety = _filter(settings, v_pfl)
    for p in range(len(v_pfl)):  # states on the artificial edge d = d_max and just beyond it
        for i in range(9, 2000, 19):
            edge = safety.safe_set(p, float(log.v_max[i, p]), float(log.a_max[i, p])).d_max
            log.d[i, p] = edge if i % 2 else np.nextafter(edge, np.inf)
    got = safe_set_violations(log, safety)
    _same(got, safe_set_violations_by_step(log, safety))
    assert got[0].any() and got[2].any()
    for p in range(len(v_pfl)):  # the arrays were computed, not the reference's fallback
        assert pair_states(
            settings, v_pfl[p], log.d[:, p], log.v_rel[:, p], log.v_max[:, p], log.a_max[:, p]
        ) is not None  # fmt: skip


def _message(f: Any, *args: Any) -> str:
    with pytest.raises(ModelError) as err:
        f(*args)
    return str(err.value)


@pytest.mark.parametrize(
    "field, value", [("d", np.nan), ("v_rel", -np.inf), ("a_max", np.inf), ("v_max", -0.5)]
)
def test_a_refused_value_raises_the_reference_error(field: str, value: float) -> None:
    v_pfl = [0.2324, 1.5]
    log = _random_log(np.random.default_rng(3), 300, v_pfl)
    getattr(log, field)[120, 1] = value
    safety = _filter(FilterSettings(), v_pfl)
    assert pair_states(
        safety.settings, 1.5, log.d[:, 1], log.v_rel[:, 1], log.v_max[:, 1], log.a_max[:, 1]
    ) is None  # fmt: skip
    want = _message(safe_set_violations_by_step, log, safety)
    assert _message(safe_set_violations, log, safety) == want


def test_a_setting_refused_raises_the_reference_error() -> None:
    """v* = 0.1 m/s above a pair's v_PFL = 0 (skull): refused by make_safe_set's checks."""
    v_pfl = [0.0, 1.5]
    log = _random_log(np.random.default_rng(4), 200, v_pfl)
    safety = _filter(replace(FilterSettings(), braking="kinematic", v_star=0.1), v_pfl)
    want = _message(safe_set_violations_by_step, log, safety)
    assert "v_star" in want
    assert _message(safe_set_violations, log, safety) == want
