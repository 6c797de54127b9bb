"""The safe set S (docs/method.md section 4): bounds, validation, degenerate inputs, braking
physics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from isocert.errors import ModelError
from isocert.safety.safeset import (
    A_FLOOR,
    D_MAX_FACTOR,
    W_FLOOR,
    SafeSetParams,
    braking_bound,
    in_safe_set,
    make_safe_set,
    safe_set_area,
    safe_set_margin,
    safe_set_state,
)

V_PFL, V_MAX, A_MAX = 0.2324, 1.5, 30.0  # paper Table I region, UR5-like bounds


def test_defaults_and_caps() -> None:
    p = make_safe_set(V_PFL, V_MAX, A_MAX)
    assert p.v_cap == V_MAX and p.v_up == V_MAX
    assert p.d_max == pytest.approx(D_MAX_FACTOR * V_MAX**2 / (2 * A_MAX), rel=1e-15)
    assert p.d_cap == pytest.approx(V_MAX**2 / (2 * A_MAX), rel=1e-15)
    assert not p.a_max_clipped and not p.d_max_raised
    e = make_safe_set(V_PFL, V_MAX, A_MAX, kind="extended", v_h_max=1.6)
    assert e.v_cap == pytest.approx(3.1) and e.v_norm == pytest.approx(3.1)
    assert e.d_max == pytest.approx(D_MAX_FACTOR * 3.1**2 / (2 * A_MAX))  # grown to match
    assert float(braking_bound(10.0, e)) == pytest.approx(3.1)


def test_braking_bound_paper_values() -> None:
    p = make_safe_set(V_PFL, V_MAX, A_MAX)
    d_q = V_PFL**2 / (2 * A_MAX)
    d = np.array([0.0, 0.5 * d_q, d_q, 0.01, 1.0 / 60.0, p.d_cap, 2 * p.d_cap])
    expected = [V_PFL, V_PFL, V_PFL, math.sqrt(0.6), 1.0, V_MAX, V_MAX]
    np.testing.assert_allclose(braking_bound(d, p), expected, rtol=1e-12)
    assert braking_bound(np.zeros((2, 3)), p).shape == (2, 3)
    assert float(braking_bound(-1.0, p)) == pytest.approx(V_PFL)  # penetration: B(0)


def test_braking_bound_kinematic_values() -> None:
    vs = 0.1
    p = make_safe_set(V_PFL, V_MAX, A_MAX, braking="kinematic", v_star=vs)
    d = np.array([0.0, 0.002, 0.02, 1.0])
    c = np.sqrt(vs**2 + 2 * A_MAX * d)
    np.testing.assert_allclose(braking_bound(d, p), np.clip(c, V_PFL, V_MAX), rtol=1e-12)
    assert p.d_cap == pytest.approx((V_MAX**2 - vs**2) / (2 * A_MAX))
    assert float(braking_bound(p.d_cap, p)) == pytest.approx(V_MAX, rel=1e-12)
    top = make_safe_set(V_PFL, V_MAX, A_MAX, braking="kinematic", v_star=V_PFL)
    assert float(braking_bound(0.0, top)) == pytest.approx(V_PFL)


def test_paper_curve_with_v_star_is_refused() -> None:
    with pytest.raises(ModelError, match="kinematic"):
        make_safe_set(V_PFL, V_MAX, A_MAX, braking="paper", v_star=0.1)
    with pytest.raises(ModelError, match="exceeds v_PFL"):
        make_safe_set(V_PFL, V_MAX, A_MAX, braking="kinematic", v_star=0.3)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"v_pfl": -0.1}, "negative"),
        ({"v_max": float("nan")}, "finite"),
        ({"a_max": float("inf")}, "finite"),
        ({"v_h_max": -1.0}, "negative"),
        ({"v_up": 0.0}, "v_up"),
        ({"d_max": float("nan")}, "finite"),
        ({"braking": "linear"}, "braking"),
        ({"kind": "huge"}, "kind"),
        ({"a_min": 0.0}, "a_min"),
    ],
)
def test_invalid_inputs_raise(kwargs: dict[str, object], message: str) -> None:
    args: dict[str, object] = {"v_pfl": V_PFL, "v_max": V_MAX, "a_max": A_MAX} | kwargs
    with pytest.raises(ModelError, match=message):
        make_safe_set(**args)  # type: ignore[arg-type]


def test_short_d_max_is_raised_and_flagged() -> None:
    p = make_safe_set(V_PFL, V_MAX, A_MAX, d_max=0.01)
    assert p.d_max_raised and p.d_max == p.d_cap
    assert bool(in_safe_set(p.d_max, -V_MAX, p))  # full speed at d_max is inside S
    q = make_safe_set(V_PFL, V_MAX, A_MAX, d_max=0.2)
    assert not q.d_max_raised and q.d_max == 0.2


@pytest.mark.parametrize("a_max", [0.0, -12.0, 1e-9])
def test_nonpositive_a_max_is_clipped_safely(a_max: float) -> None:
    p = make_safe_set(V_PFL, V_MAX, a_max)
    assert p.a_max_clipped and p.a_max == A_FLOOR
    d = np.linspace(0.0, 0.5, 1001)
    B = braking_bound(d, p)
    assert np.all(np.isfinite(B))
    # With no braking capability the set is |v| <= v_PFL near the person (within 1 mm/s).
    assert float(B.max()) <= V_PFL + 1e-3
    assert math.isfinite(safe_set_area(p)) and math.isfinite(p.d_max)
    assert np.all(np.isfinite(safe_set_margin(d, -0.1, p)))
    assert not bool(in_safe_set(0.3, -V_PFL - 0.01, p))


def test_tiny_v_max_divides_by_nothing() -> None:
    p = make_safe_set(V_PFL, 0.0, A_MAX)
    assert p.v_norm == V_PFL  # the set is the band v >= -v_PFL
    np.testing.assert_allclose(braking_bound([0.0, 1e-3, 1.0], p), V_PFL)
    z = make_safe_set(0.0, 0.0, A_MAX)  # head region, robot cannot move along u_s
    assert z.v_norm == W_FLOOR and z.d_brake > 0.0
    assert np.all(braking_bound([0.0, 1.0], z) == 0.0)
    for q in (p, z):
        values = [q.d_brake, q.d_max, safe_set_area(q), float(safe_set_margin(0.0, 0.0, q))]
        assert all(math.isfinite(x) for x in values)
    assert not bool(in_safe_set(1e-15, -1e-3, z))


def test_in_safe_set_edges() -> None:
    p = make_safe_set(V_PFL, V_MAX, A_MAX)
    d = np.array([0.0, -1e-9, 0.01, 0.01, p.d_max, p.d_max * 1.01, 0.02, np.nan])
    v = np.array([-V_PFL, 0.0, -math.sqrt(0.6), -math.sqrt(0.6) - 1e-6, 0.0, 0.0, 1.6, 0.0])
    expected = [True, False, True, False, True, False, False, False]
    assert in_safe_set(d, v, p).tolist() == expected


def test_margin_sign_and_zero_on_real_edges() -> None:
    p = make_safe_set(V_PFL, V_MAX, A_MAX, braking="kinematic", v_star=0.1)
    d = np.linspace(0.0, p.d_max, 50)
    np.testing.assert_allclose(safe_set_margin(d, -braking_bound(d, p), p), 0.0, atol=1e-15)
    assert float(safe_set_margin(0.0, 0.5, p)) == 0.0  # on the wall d = 0
    assert float(safe_set_margin(0.01, 0.0, p)) > 0.0
    assert float(safe_set_margin(-0.001, 0.0, p)) < 0.0
    assert float(safe_set_margin(0.01, -1.4, p)) < 0.0
    with pytest.raises(ModelError):
        safe_set_margin(np.nan, 0.0, p)


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"braking": "kinematic", "v_star": 0.2324},
        {"braking": "kinematic", "v_star": 0.05},
        {"kind": "extended", "v_h_max": 1.6},
        {"v_pfl": 2.0},
        {"v_pfl": 0.0},
        {"d_max": 0.2, "v_up": 0.4},
    ],
)
def test_area_matches_quadrature(kwargs: dict[str, object]) -> None:
    args: dict[str, object] = {"v_pfl": V_PFL, "v_max": V_MAX, "a_max": A_MAX} | kwargs
    p = make_safe_set(**args)  # type: ignore[arg-type]
    points = [p.d_cap, p.v_pfl**2 / (2 * p.a_max)]
    inner = [x for x in points if 0 < x < p.d_max]
    ref, _ = quad(
        lambda x: p.v_up + float(braking_bound(x, p)), 0.0, p.d_max, points=inner, limit=200
    )
    assert safe_set_area(p) == pytest.approx(ref, rel=1e-9)


def _contact_speed(v0: float, d0: float, a: float) -> float:
    """Brake at +a from (d0, -v0) with d' = v, v' = a; speed |v| when d reaches 0 (0 if the
    robot stops first)."""

    def hit(_t: float, y: np.ndarray) -> float:
        return float(y[0])

    def stop(_t: float, y: np.ndarray) -> float:
        return float(y[1])

    hit.terminal = True  # type: ignore[attr-defined]
    stop.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(lambda _t, y: [y[1], a], (0.0, 10.0), [d0, -v0], events=(hit, stop),
                    rtol=1e-11, atol=1e-13, max_step=1e-3)  # fmt: skip
    if sol.t_events[0].size:
        return float(-sol.y_events[0][0][1])
    return 0.0


@pytest.mark.parametrize("frac", [0.0, 0.5, 1.0])
def test_kinematic_curve_brakes_to_at_most_v_pfl(frac: float) -> None:
    p = make_safe_set(V_PFL, V_MAX, A_MAX, braking="kinematic", v_star=frac * V_PFL)
    for d0 in np.linspace(0.0, p.d_max, 23)[1:]:
        v0 = float(braking_bound(d0, p))
        assert _contact_speed(v0, d0, p.a_max) <= V_PFL * (1 + 1e-6)
    # On the curve itself the contact speed is v* exactly: the bound is tight.
    d0 = 0.5 * p.d_cap
    expected = max(frac * V_PFL, 0.0)
    if float(braking_bound(d0, p)) > V_PFL:
        assert _contact_speed(float(braking_bound(d0, p)), d0, A_MAX) == pytest.approx(
            expected, abs=1e-6
        )


def test_printed_curve_with_v_star_reaches_contact_too_fast() -> None:
    """Why 'paper' with v* > 0 is refused: on c(d) = v* + sqrt(2 a d) contact is > v_PFL."""
    vs, d0 = 0.8 * V_PFL, 0.02
    v0 = vs + math.sqrt(2 * A_MAX * d0)
    assert _contact_speed(v0, d0, A_MAX) > 1.5 * V_PFL


# Edges found by mutation testing (docs/mutation.md, "safeset.py"). Numbers chosen so that
# every expectation is exact in binary floating point: 0.25^2 / (2 * 0.5) = 0.0625, etc.


def _params(**kw: object) -> SafeSetParams:
    """A SafeSetParams built directly (no make_safe_set clipping or raising)."""
    base: dict[str, object] = {
        "v_pfl": 0.25,
        "v_max": 1.0,
        "a_max": 0.5,
        "v_star": 0.0,
        "v_up": 1.0,
        "d_max": 1.0,  # = d_cap = 1^2 / (2 * 0.5)
        "braking": "paper",
        "kind": "paper",
        "v_h_max": 0.0,
        "a_max_clipped": False,
    }
    return SafeSetParams(**(base | kw))  # type: ignore[arg-type]


def test_validation_boundaries_are_where_the_docstring_puts_them() -> None:
    # Accepted exactly on each boundary: zero speeds, v_star = v_PFL (kinematic), d_max = d_cap.
    assert _params(v_pfl=0.0, v_max=0.0, d_max=0.5).d_cap == 0.0
    assert _params(braking="kinematic", v_star=0.25).d_cap == (1.0 - 0.0625) / 1.0
    assert _params().d_max == _params().d_cap == 1.0
    # Refused just past it, by SafeSetParams itself.
    with pytest.raises(ModelError, match=r"^safe set: a_max = 0\.0 m/s\^2 must be > 0"):
        _params(v_max=0.0, a_max=0.0, d_max=0.5)  # d_cap = 0 would divide by nothing
    with pytest.raises(ModelError, match=r"braking 'paper' with v_star = 0\.25 m/s > 0"):
        _params(v_pfl=0.25, v_star=0.25)  # the printed curve refuses any v_star > 0
    with pytest.raises(ModelError, match=r"braking 'paper' with v_star = 1\.0 m/s > 0"):
        _params(v_pfl=1.0, v_star=1.0, v_max=1.0)  # v_star = 1.0 exactly
    with pytest.raises(ModelError, match=r"^safe set: d_max = 0\.0 m must be > 0"):
        _params(v_max=0.0, d_max=0.0)  # d_cap = 0: only d_max > 0 refuses it


def test_errors_word_for_word() -> None:
    cases: list[tuple[dict[str, object], str]] = [
        (
            {"v_star": -0.5, "braking": "kinematic"},
            "safe set: v_star = -0.5 m/s is negative; speeds here are magnitudes along u_s, "
            "pass a value >= 0",
        ),
        (
            {"a_max": 0.0, "kind": "extended"},
            "safe set: a_max = 0.0 m/s^2 must be > 0; use make_safe_set, which clips "
            "a_max <= 0 to a small floor and flags it",
        ),
        (
            {"v_star": 0.125},
            "safe set: braking 'paper' with v_star = 0.125 m/s > 0 is refused: the printed "
            "curve c(d) = v* + sqrt(2 a_max d) is the constant-deceleration braking distance "
            "only for v* = 0; for v* > 0 a robot on it reaches contact faster than v_PFL. Use "
            "braking 'kinematic' (c(d) = sqrt(v*^2 + 2 a_max d), exact for 0 <= v* <= v_PFL) "
            "or set v_star = 0",
        ),
        (
            {"v_star": 0.5, "braking": "kinematic"},
            "safe set: v_star = 0.5 m/s exceeds v_PFL = 0.25 m/s; braking to a speed above "
            "v_PFL does not make contact permissible. Pass 0 <= v_star <= v_PFL",
        ),
        # a_max = 0.5 < 1 and v_star = v_PFL are valid: the first error is v_up's.
        (
            {"v_up": 0.0, "braking": "kinematic", "v_star": 0.25, "d_max": 1.0},
            "safe set: v_up = 0.0 m/s must be > 0 (it bounds separating motion)",
        ),
        # v_up = 0.5 < 1 is valid: the error is d_max's; cap 1.0 = max(v_cap, v_PFL).
        (
            {"v_up": 0.5, "d_max": 0.5},
            "safe set: d_max = 0.5 m must be > 0 and reach the distance 1.0 m at which the "
            "braking bound reaches its cap 1.0 m/s; otherwise a robot at full speed at d_max "
            "is outside S. Raise d_max or leave it to the default",
        ),
        (
            {"v_pfl": 2.0, "v_up": 0.5, "d_max": 0.0},
            "safe set: d_max = 0.0 m must be > 0 and reach the distance 0.0 m at which the "
            "braking bound reaches its cap 2.0 m/s; otherwise a robot at full speed at d_max "
            "is outside S. Raise d_max or leave it to the default",
        ),
    ]
    for kw, message in cases:
        with pytest.raises(ModelError) as err:
            _params(**kw)
        assert str(err.value) == message, kw


def test_valid_sets_whose_quick_check_overflows_are_accepted() -> None:
    # The sum in the quick finiteness test overflows to inf; the detailed check accepts.
    p = _params(v_pfl=1e308, v_max=0.0, v_up=1e308, d_max=0.5, kind="extended")
    assert p.d_max == 0.5 and p.d_cap == 0.0
    # d_max exactly d_cap = (1e154)^2 / (2 * 0.5), with v_up = 1e308: accepted.
    d_cap = _params(v_max=1e154, d_max=1e308, v_up=1.0).d_cap
    q = _params(v_max=1e154, d_max=d_cap, v_up=1e308, kind="extended")
    assert q.d_max == q.d_cap


def test_make_safe_set_edges() -> None:
    # kind extended with the default v_h_max = 0: the cap is v_max.
    assert make_safe_set(0.25, 1.0, 0.5, kind="extended").v_cap == 1.0
    # a_max exactly at the floor is not clipped.
    assert make_safe_set(0.25, 1.0, A_FLOOR).a_max_clipped is False
    # v_PFL above v_max: w = v_PFL sets v_up and d_max = 1.5 * 0.5^2 / (2 * 1).
    p = make_safe_set(0.5, 0.125, 1.0)
    assert p.v_up == 0.5 and p.d_max == 0.1875 and p.d_max_raised is False
    # cap <= v_PFL: a short d_max is kept (B is v_PFL everywhere, d_cap = 0).
    for v_max in (0.125, 0.25):
        q = make_safe_set(0.25, v_max, 0.5, d_max=0.015625)
        assert q.d_max == 0.015625 and q.d_max_raised is False and q.d_cap == 0.0
    # d_max given exactly d_cap = 1^2 / (2 * 0.5) = 1: kept, not flagged.
    r = make_safe_set(0.25, 1.0, 0.5, d_max=1.0)
    assert r.d_max == 1.0 and r.d_max_raised is False
    # kinematic with v* > 0: d_cap = (0.5^2 - 0.25^2) / (2 * 1) = 0.09375, not (0.5-0.25)^2/2.
    k = make_safe_set(0.25, 0.5, 1.0, braking="kinematic", v_star=0.25, d_max=0.01)
    assert k.d_max_raised is True and k.d_max == pytest.approx(0.09375, rel=1e-15)


def test_point_edges_margin_and_area_by_hand() -> None:
    p = make_safe_set(0.25, 0.5, 1.0)  # w = 0.5, d_b = 0.125, v_up = 0.5
    assert bool(in_safe_set(0.0625, 0.5, p))  # v = v_up is inside
    assert not bool(in_safe_set(0.0625, 0.5 + 1e-12, p))
    # d = 0.125: B = min(0.5, sqrt(2 * 1 * 0.125)) = 0.5; margin = min(1, (-0.4 + 0.5) / 0.5)
    assert float(safe_set_margin(0.125, -0.4, p)) == pytest.approx(0.2, rel=1e-12)
    # d = 0.025 < d_b: margin = min(0.025 / 0.125, (0 + B) / 0.5) = 0.2
    assert float(safe_set_margin(0.025, 0.0, p)) == pytest.approx(0.2, rel=1e-12)
    # v_max = v_PFL: B = v_PFL everywhere, area = (v_up + v_PFL) * d_max.
    q = make_safe_set(0.25, 0.25, 0.5)  # d_max = 1.5 * 0.0625 / 1 = 0.09375
    assert q.d_cap == 0.0 and q.d_max == 0.09375
    assert safe_set_area(q) == pytest.approx(0.5 * 0.09375, rel=1e-15)


def test_non_finite_inputs_are_named() -> None:
    p = make_safe_set(0.25, 0.5, 1.0)
    for fn in (braking_bound, lambda d, p: safe_set_margin(d, 0.0, p)):
        with pytest.raises(ModelError) as err:
            fn(np.array([0.1, np.nan]), p)
        assert str(err.value) == "safe set: d contains non-finite values (NaN or inf)"
    with pytest.raises(ModelError) as err:
        safe_set_margin(0.1, np.inf, p)
    assert str(err.value) == "safe set: v contains non-finite values (NaN or inf)"


def test_safe_set_state_is_the_scalar_edge_test_state_by_state() -> None:
    """``safe_set_state`` (the one "inside S" of filter, checks and figures) against a
    scalar re-derivation from the printed curves, each state with its own set (both
    braking curves, both kinds, a clipped a_max, penetration, the d_max edge)."""
    rng = np.random.default_rng(20261216)
    sets, ds, vs = [], [], []
    for k in range(400):
        braking = "paper" if k % 2 else "kinematic"
        v_pfl = float(rng.uniform(0.0, 0.6))
        p = make_safe_set(
            v_pfl,
            float(rng.uniform(0.0, 2.0)),
            float(rng.uniform(-1.0, 8.0)),  # <= 0: clipped to the floor
            braking=braking,
            v_star=0.0 if braking == "paper" else float(rng.uniform(0.0, v_pfl)),
            kind="extended" if k % 3 == 0 else "paper",
            v_h_max=1.6,
        )
        sets.append(p)
        ds.append(float(rng.uniform(-0.05, 1.2 * p.d_max)) if k % 7 else p.d_max)
        vs.append(float(rng.uniform(-3.0, 3.0)))
    state = safe_set_state(np.array(ds), np.array(vs), sets)
    for i, (p, d, v) in enumerate(zip(sets, ds, vs, strict=True)):
        x = max(d, 0.0)
        c = (
            p.v_star + math.sqrt(2 * p.a_max * x)
            if p.braking == "paper"
            else math.sqrt(p.v_star**2 + 2 * p.a_max * x)
        )
        cap = p.v_max + (p.v_h_max if p.kind == "extended" else 0.0)
        bound = max(p.v_pfl, min(cap, c))
        assert state.bound_m_s[i] == pytest.approx(bound, rel=1e-12, abs=1e-15)
        assert state.bound_m_s[i] == braking_bound(np.array([x]), p)[0]  # same arithmetic
        assert bool(state.active[i]) == (d <= p.d_max)
        assert bool(state.inside[i]) == (d <= p.d_max and v >= -bound)
        assert bool(state.outside[i]) == (d <= p.d_max and v < -bound)
        assert state.margin_m_s[i] == v + state.bound_m_s[i]
        if d >= 0.0 and v <= p.v_up:  # away from the artificial edge v_up: in_safe_set agrees
            assert bool(state.inside[i]) == bool(in_safe_set(d, v, p))
    # Every outcome occurs (else the comparison above proves little).
    assert state.inside.any() and state.outside.any() and (~state.active).any()
    assert (np.array(ds) == [p.d_max for p in sets]).sum() > 10  # the d_max edge: active


def test_safe_set_state_refuses_non_finite_and_mismatched_states() -> None:
    p = make_safe_set(0.2, 1.0, 2.0)
    with pytest.raises(ModelError, match="d contains non-finite"):
        safe_set_state([math.nan], [0.0], [p])  # a NaN distance is never "not active"
    with pytest.raises(ModelError, match="v contains non-finite"):
        safe_set_state([0.1], [math.inf], [p])
    with pytest.raises(ModelError, match=r"must both be \(2,\)"):
        safe_set_state([0.1], [0.0], [p, p])
