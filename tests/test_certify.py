"""The sampled ZCBF-feasibility certificate: reproduced by an independent LP, finds the states
where a robot cannot brake, checks its coverings, and is deterministic."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from scipy.optimize import linprog

from isocert.build import Cell, load_cell
from isocert.certify import (
    Certificate,
    Configurations,
    certify,
    nominal_configurations,
)
from isocert.covering import CoveringCache
from isocert.errors import ModelError
from isocert.safeset import make_safe_set
from isocert.scenario import make_filter

CELLS = Path(__file__).resolve().parents[1] / "cells"
FAST: dict[str, Any] = {"boundary_samples": 256, "coverage_columns": 200}


@pytest.fixture(scope="module")
def paper() -> Cell:
    return load_cell(CELLS / "ur5_paper.yaml")


@pytest.fixture(scope="module")
def configurations(paper: Cell) -> Configurations:
    return nominal_configurations(paper, 5)


@pytest.fixture(scope="module")
def certificate(paper: Cell, configurations: Configurations) -> Certificate:
    return certify(paper, configurations=configurations, samples=40, seed=3, **FAST)


def _lp_max(phi: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> float:
    """max phi . x over the box, by HiGHS (not the closed form the module uses)."""
    sol = linprog(-phi, bounds=list(zip(lb, ub, strict=True)), method="highs")
    assert sol.status == 0
    return float(-sol.fun)


def _independent_row(
    cell: Cell, q: np.ndarray, qdot: np.ndarray, x_h: np.ndarray, v_h: np.ndarray, u_a_h: float
) -> tuple[np.ndarray, float, float, float, float, float]:
    """phi (n,), beta, h, d, v, v_up of the single pair of the paper cell, from math.md sections
    2-5 written out here (eqs. 7-13, 22-25), with the filter's covering for that state."""
    cp, region = cell.control_points[0], cell.regions[0]
    kin = cell.robot.point_kinematics(q, qdot, [cp.frame_id])
    x_e, v_e, J, drift = kin.position[0], kin.velocity[0], kin.jacobian[0], kin.drift[0]
    dx = x_e - x_h
    rho = float(np.linalg.norm(dx))
    u = dx / rho
    d = rho - cp.radius_m - region.radius_m - cell.spec.human.sensing.margin
    dv = v_e - v_h
    v = float(u @ dv)
    uJ = u @ J
    v_max = float(np.abs(uJ) @ cell.qdot_max)
    a_max = float(u @ drift + np.abs(uJ) @ cell.qddot_max)
    params = make_safe_set(region.limits.v_pfl_m_s, v_max, a_max)
    cov = CoveringCache(cell.spec.safety.ellipses).scaled(params)
    h = w_d = w_v = 0.0
    for D, V, a, b in zip(cov.D, cov.V, cov.a, cov.b, strict=True):
        hi = 1.0 - ((d - D) / a) ** 2 - ((v - V) / b) ** 2
        if hi > 0.0:
            h += hi
            w_d += -2.0 * (d - D) / a**2
            w_v += -2.0 * (v - V) / b**2
    beta = w_d * v + w_v * (float(u @ drift) - u_a_h + (float(dv @ dv) - v * v) / rho)
    return w_v * uJ, beta, h, d, v, params.v_up


def test_fraction_reproduced_by_an_independent_lp(
    paper: Cell, configurations: Configurations, certificate: Certificate
) -> None:
    st = certificate.states
    safety = make_filter(paper, 1.0, enabled=True, solver="daqp", cache=CoveringCache(100))
    gammas = np.array(certificate.settings.gammas)
    infeasible = np.zeros(len(gammas), dtype=int)
    enforced = 0
    for k in range(st.d.shape[0]):
        c = int(st.config[k])
        q, qdot = configurations.q[c], configurations.qdot[c]
        phi, beta, h, d, v, v_up = _independent_row(
            paper, q, qdot, st.human_position[k], st.human_velocity[k], float(st.u_a_h[k])
        )
        assert d == pytest.approx(st.d[k], abs=1e-9)
        assert v == pytest.approx(st.v_rel[k], abs=1e-9)
        assert h == pytest.approx(st.h[k], rel=1e-9, abs=1e-12)
        lb, ub = safety.boxes(q, qdot)
        best = _lp_max(phi, lb, ub)
        required = -beta - gammas * h
        margin = best - required
        scale = 1.0 + abs(best) + np.abs(required)
        np.testing.assert_allclose(st.margin[k], margin, atol=1e-7 * scale.max())
        # The filter enforces no row separating faster than v_up: neither does the check.
        assert bool(st.enforced[k]) == (v <= v_up)
        if v <= v_up:
            enforced += 1
            infeasible += margin < 0.0
    reported = [r.infeasible for r in certificate.results]
    assert reported == infeasible.tolist()
    assert certificate.not_enforced == st.d.shape[0] - enforced > 0
    assert all(r.not_enforced == certificate.not_enforced for r in certificate.results)
    fraction = infeasible.sum() / (enforced * len(gammas))
    assert certificate.fraction_infeasible == pytest.approx(fraction, abs=0.0)
    # Not a degenerate check: the paper cell has both kinds of states near its boundary.
    assert 0.0 < certificate.fraction_infeasible < 1.0


def test_states_are_inside_the_covering_near_its_boundary(certificate: Certificate) -> None:
    st = certificate.states
    lo, hi = certificate.settings.scales
    assert st.d.shape[0] == 5 * 40
    assert np.all(st.h > 0.0)
    assert np.all(st.d > 0.0)
    assert np.all((st.scale >= lo) & (st.scale <= hi))
    # Shrinking a boundary point by s in [0.95, 0.999] leaves h_i = 1 - s^2 <= 0.0975 on
    # that ellipse; the union's boundary points are in no other ellipse, so h stays small.
    assert np.median(st.h) < 0.2
    assert {r.worst[0].margin_per_s for r in certificate.results} == {
        float(min(st.margin[st.enforced, g])) for g in range(len(certificate.settings.gammas))
    }


def test_coverings_used_are_inside_s(certificate: Certificate) -> None:
    checks = certificate.coverings
    assert len(checks) >= 2  # many directions, so many normalised shapes
    assert sum(c.uses for c in checks) == certificate.states.d.shape[0]  # one pair
    assert certificate.outside_points == 0
    assert all(0.99 < c.coverage <= 1.0 and 0.99 < c.coverage_si <= 1.0 for c in checks)


def _variant(paper: Cell, tmp_path: Path, **robot: float) -> Cell:
    data = paper.spec.model_dump(mode="json")
    data["robot"]["urdf"] = str(paper.urdf_path)
    data["robot"].update(robot)
    path = tmp_path / "variant.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return load_cell(path)


def test_finds_the_states_where_the_robot_cannot_brake(
    paper: Cell, configurations: Configurations, tmp_path: Path
) -> None:
    """A person's arm accelerating at 2 m/s^2 toward the tool: the paper's UR5 (40 rad/s^2)
    can out-brake it in most states, the same UR5 limited to 0.5 rad/s^2 in none."""
    weak = _variant(paper, tmp_path, joint_acceleration_limit=0.5)
    kw: dict[str, Any] = {"samples": 30, "seed": 1, "human_acceleration_m_s2": 2.0} | FAST
    strong_cert = certify(paper, configurations=configurations, **kw)
    weak_cert = certify(weak, configurations=configurations, **kw)
    for cert in (strong_cert, weak_cert):
        assert cert.outside_points == 0
    strong_st, weak_st = strong_cert.states, weak_cert.states
    for g in range(2):
        weak_appr = weak_st.margin[weak_st.v_rel < 0.0, g]
        strong_appr = strong_st.margin[strong_st.v_rel < 0.0, g]
        assert weak_appr.size >= 30 and strong_appr.size >= 30
        weak_frac = float(np.mean(weak_appr < 0.0))
        strong_frac = float(np.mean(strong_appr < 0.0))
        assert weak_frac >= 0.9
        assert weak_frac >= 2.0 * strong_frac
    assert not weak_cert.passed
    worst = weak_cert.results[0].worst[0]
    assert worst.margin_per_s < 0.0
    assert worst.margin_per_s == pytest.approx(worst.achievable_per_s - worst.required_per_s)


def test_joint_rows_never_beat_the_single_row() -> None:
    """With two control points, a state near one pair's boundary can activate the other pair's
    row too; the LP with both rows can only be harder than the pair's own row alone."""
    cell = load_cell(Path(__file__).parent / "data" / "cells" / "vicon_handover.yaml")
    cert = certify(cell, configurations=2, samples=12, seed=0, gammas=(15.0,), **FAST)
    st = cert.states
    multi = (st.rows > 1) & ~st.fallback
    single = (st.rows == 1) & ~st.fallback
    assert multi.any() and single.any()
    assert np.all(st.joint_margin[multi] <= st.margin[multi] + 1e-9)
    np.testing.assert_array_equal(st.joint_margin[single], st.margin[single])
    assert sum(r.multi_row_states for r in cert.results) == int(multi.sum())
    json.dumps(cert.to_json(), allow_nan=False)


def test_same_seed_same_certificate(paper: Cell, configurations: Configurations) -> None:
    one = certify(paper, configurations=configurations, samples=6, seed=7, **FAST)
    two = certify(paper, configurations=configurations, samples=6, seed=7, **FAST)
    other = certify(paper, configurations=configurations, samples=6, seed=8, **FAST)
    text = json.dumps(one.to_json(), allow_nan=False)
    assert text == json.dumps(two.to_json(), allow_nan=False)
    assert not np.array_equal(one.states.d, other.states.d)
    data = one.to_json()
    assert data["configurations"]["count"] == 5
    assert data["results"][0]["pair"] == "tool0:arm"
    assert set(data["results"][0]["by_nearest_edge"]) == {"contact", "braking", "v_up", "d_max"}


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"scales": (0.9, 1.0)}, "scales"),
        ({"scales": (0.99, 0.95)}, "scales"),
        ({"samples": 0}, "samples"),
        ({"tangential_speed_m_s": -1.0}, "tangential"),
        ({"max_distance_m": 0.0}, "max_distance_m"),
    ],
)
def test_bad_settings_are_refused(
    paper: Cell, configurations: Configurations, kwargs: dict[str, object], match: str
) -> None:
    with pytest.raises(ModelError, match=match):
        certify(paper, configurations=configurations, **kwargs)  # type: ignore[arg-type]


def test_configurations_are_validated() -> None:
    with pytest.raises(ModelError, match="NaN"):
        Configurations(np.zeros(1), np.full((1, 6), np.nan), np.zeros((1, 6)), "test")
    with pytest.raises(ModelError, match="C >= 1"):
        Configurations(np.zeros(0), np.zeros((0, 6)), np.zeros((0, 6)), "test")
