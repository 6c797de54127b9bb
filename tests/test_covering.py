"""The ellipse covering (docs/method.md section 5): inner approximation, coverage, barrier, scaling,
cache keys. Builds are shared through module-level caches to keep the run short."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from isocert.errors import ModelError
from isocert.safety import covering as covmod
from isocert.safety import covering_fit
from isocert.safety.covering import (
    Covering,
    CoveringCache,
    Shape,
    barrier,
    build_covering,
    coverage,
    make_covering,
    outside_points,
    params_key,
)
from isocert.safety.safeset import SafeSetParams, braking_bound, in_safe_set, make_safe_set

V_MAX, A_MAX = 1.5, 30.0
CACHES = {20: CoveringCache(20), 100: CoveringCache(100)}


def params(q: float, braking: str = "paper", frac: float = 1.0, **kw: object) -> SafeSetParams:
    v_pfl = q * V_MAX
    v_star = frac * v_pfl if braking == "kinematic" else 0.0
    return make_safe_set(v_pfl, V_MAX, A_MAX, braking=braking, v_star=v_star, **kw)  # type: ignore[arg-type]


def min_margin(cov: Covering, p: SafeSetParams, samples: int = 8192) -> float:
    """Smallest margin, in m/s, of dense boundary samples to the real edges (d = 0 in m)."""
    th = np.linspace(0.0, 2 * math.pi, samples, endpoint=False)
    d = cov.D[:, None] + cov.a[:, None] * np.cos(th)
    v = cov.V[:, None] + cov.b[:, None] * np.sin(th)
    return float(min(d.min(), (v + braking_bound(d, p)).min()))


SWEEP = [0.0, 0.05, 0.1, 0.2, 0.35, 0.5, 0.7, 1.0]


@pytest.mark.parametrize(
    ("braking", "frac"), [("paper", 0.0), ("kinematic", 1.0), ("kinematic", 0.5)]
)
def test_inner_approximation_sweep(braking: str, frac: float) -> None:
    for q in SWEEP:
        p = params(q, braking, frac)
        cov = CACHES[20].scaled(p)
        assert outside_points(cov, p, samples=8192) == 0, (braking, q)
        assert min_margin(cov, p) > 0.0, (braking, q)


def test_max_scale_is_tight() -> None:
    """The fitted scale is exact: 0.1 % larger leaves the real edges, 1e-6 smaller does not."""
    rng = np.random.default_rng(3)
    for braking, q, s in (("paper", 0.2, 0.0), ("kinematic", 0.3, 0.3), ("paper", 0.0, 0.0)):
        shape = Shape(q, s, 1.0, 1.5, 1.0, braking)  # type: ignore[arg-type]
        g = covering_fit._geom(shape)
        D = rng.uniform(0.0, 1.6, 400)
        V = rng.uniform(-1.0, 1.5, 400)
        rho = np.exp(rng.uniform(-3.0, 2.0, 400))
        b = covering_fit._max_scale(g, D, V, rho)
        ok = b > 0
        assert ok.sum() > 200
        D, V, rho, b = D[ok], V[ok], rho[ok], b[ok]
        region = g.params  # real edges plus the outer box
        for scale, want_out in ((1.0 - 1e-6, False), (1.001, True)):
            d, v = covmod._boundary_points(D, V, rho * b * scale, b * scale, 6000)
            out = covmod._outside_real_edges(d, v, region) | (d > g.d_out) | (v > g.v_out)
            assert np.all(out.any(axis=1) == want_out), (braking, scale)


@pytest.mark.parametrize("q", [0.05, 0.3, 1.0])
@pytest.mark.parametrize(("braking", "frac"), [("paper", 0.0), ("kinematic", 1.0)])
def test_coverage_targets(q: float, braking: str, frac: float) -> None:
    p = params(q, braking, frac)
    assert coverage(CACHES[20].scaled(p), p) >= 0.96
    cov = CACHES[100].scaled(p)
    assert coverage(cov, p) >= 0.99
    assert outside_points(cov, p) == 0


def test_coverage_measure_matches_monte_carlo() -> None:
    p = params(0.2)
    cov = CACHES[20].scaled(p)
    rng = np.random.default_rng(7)
    m = 200_000
    d = rng.uniform(0.0, p.d_max, m)
    v = rng.uniform(-V_MAX, p.v_up, m)
    inside = in_safe_set(d, v, p)
    hit = barrier(cov, d, v) > 0.0
    mc = (hit & inside).sum() / inside.sum()
    assert coverage(cov, p) == pytest.approx(mc, abs=2e-3)
    # A covering of one small ellipse covers its own share: area(E) / area(S).
    from isocert.safety.safeset import safe_set_area

    one = make_covering([0.03], [0.0], [0.01], [0.5])
    assert coverage(one, p) == pytest.approx(math.pi * 0.01 * 0.5 / safe_set_area(p), rel=1e-3)


def test_barrier_values() -> None:
    cov = make_covering([1.0, 3.0], [0.0, 0.0], [1.0, 0.5], [2.0, 1.0])
    assert float(barrier(cov, 1.0, 0.0)) == pytest.approx(1.0)  # centre
    assert float(barrier(cov, 1.5, 1.0)) == pytest.approx(1 - 0.25 - 0.25)
    assert float(barrier(cov, 2.0, 0.0)) == 0.0  # on both boundaries
    assert float(barrier(cov, 2.75, 0.0)) == pytest.approx(1 - 0.25)
    assert float(barrier(cov, 10.0, 0.0)) == 0.0
    assert barrier(cov, np.zeros((3, 4)), 0.0).shape == (3, 4)
    with pytest.raises(ModelError):
        barrier(cov, np.nan, 0.0)


def test_barrier_positive_inside_union_zero_outside() -> None:
    p = params(0.2, "kinematic", 1.0)
    cov = CACHES[20].scaled(p)
    rng = np.random.default_rng(11)
    d = rng.uniform(-0.1 * p.d_max, 1.6 * p.d_max, 100_000)
    v = rng.uniform(-1.3 * V_MAX, 2.2 * p.v_up, 100_000)
    h = barrier(cov, d, v)
    q = ((d[:, None] - cov.D) / cov.a) ** 2 + ((v[:, None] - cov.V) / cov.b) ** 2
    inside_union = (q < 1.0).any(axis=1)
    assert np.all((h > 0.0) == inside_union)
    real_outside = (d < 0.0) | (v < -braking_bound(d, p))
    assert real_outside.sum() > 1000 and np.all(h[real_outside] == 0.0)


def test_scaling_equals_building_for_the_scaled_set() -> None:
    base = params(0.2)
    k, m = 1.7, 0.6  # speeds x k, accelerations x m: the same normalised shape
    other = make_safe_set(base.v_pfl * k, V_MAX * k, A_MAX * m)
    assert params_key(base, 20) == params_key(other, 20)
    cache = CoveringCache(20, directory=None)
    a, b = cache.scaled(base), cache.scaled(other)
    assert cache.builds == 1
    fresh = build_covering(other, 20)
    for x, y in ((b.D, fresh.D), (b.V, fresh.V), (b.a, fresh.a), (b.b, fresh.b)):
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(b.D, a.D * k * k / m, rtol=1e-12)
    np.testing.assert_allclose(b.b, a.b * k, rtol=1e-12)
    assert outside_points(b, other) == 0
    assert coverage(b, other) == pytest.approx(cache.normalised(other).coverage, abs=1e-4)


def test_cache_builds_each_shape_once() -> None:
    cache = CoveringCache(10, directory=None)
    v_pfl = 0.2324
    q_mid = (1.0 + covmod.STEP) ** (
        math.floor(math.log(v_pfl / V_MAX) / math.log1p(covmod.STEP)) + 0.5
    )
    # q within 0.2 % of the middle of one 1 % cell, and any a_max: one shape.
    for dq, am in ((0.0, 30.0), (0.002, 25.0), (-0.002, 41.0), (0.0, 30.0)):
        cache.scaled(make_safe_set(v_pfl, v_pfl / (q_mid * (1 + dq)), am))
    assert cache.builds == 1 and len(cache) == 1
    cache.scaled(make_safe_set(v_pfl, v_pfl / (q_mid * 0.97), 30.0))  # q 3 % smaller
    cache.scaled(make_safe_set(v_pfl, V_MAX, 30.0, braking="kinematic", v_star=v_pfl))
    assert cache.builds == 3
    assert cache.build_seconds > 0.0


def test_key_rounds_the_set_down() -> None:
    rng = np.random.default_rng(5)
    d = np.linspace(0.0, 1.5, 301)
    for _ in range(200):
        v_max, v_pfl = rng.uniform(0.5, 2.0), rng.uniform(0.0, 2.2)
        braking = "kinematic" if rng.random() < 0.5 else "paper"
        v_star = rng.uniform(0.0, v_pfl) if braking == "kinematic" else 0.0
        p = make_safe_set(v_pfl, v_max, rng.uniform(5.0, 50.0), braking=braking, v_star=v_star)  # type: ignore[arg-type]
        shape = Shape.from_key(params_key(p, 20))
        w, db = p.v_norm, p.d_brake
        true_b = braking_bound(d * db, p) / w
        rounded_b = braking_bound(d, shape.params())
        assert np.all(rounded_b <= true_b + 1e-12)
        # ... by at most one step (or to 0 below RATIO_MIN)
        assert np.all(rounded_b >= true_b / (1 + covmod.STEP) - covmod.RATIO_MIN)
        assert shape.d_max * db >= p.d_max * (1 - 1e-12)
        assert shape.v_up * w >= p.v_up * (1 - 1e-12)


def test_degenerate_bounds_give_finite_inner_coverings() -> None:
    cases = [
        make_safe_set(0.2324, V_MAX, -4.0),  # cannot brake: a_max clipped
        make_safe_set(0.0, V_MAX, 0.0),
        make_safe_set(0.2324, 0.0, A_MAX),  # robot cannot move along u_s
        make_safe_set(0.0, 1e-12, A_MAX),
        make_safe_set(0.2324, V_MAX, A_MAX, kind="extended", v_h_max=1.6),
    ]
    for p in cases:
        cov = CACHES[20].scaled(p)
        arrays = np.concatenate([cov.D, cov.V, cov.a, cov.b])
        assert np.all(np.isfinite(arrays)) and np.all(cov.a > 0) and np.all(cov.b > 0)
        assert outside_points(cov, p) == 0
        assert np.all(np.isfinite(barrier(cov, [0.0, p.d_max], [0.0, -p.v_pfl])))


def test_hot_path_arrays_and_json() -> None:
    p = params(0.15)
    cov = CACHES[20].scaled(p)
    for x in (cov.D, cov.V, cov.a, cov.b):
        assert x.shape == (20,) and x.dtype == np.float64 and not x.flags.writeable
    rows = json.loads(json.dumps(cov.to_json()))
    assert len(rows) == 20 and set(rows[0]) == {"D", "V", "a", "b"}
    assert rows[3]["b"] == float(cov.b[3])
    # The ellipses overhang the artificial edges, not the real ones.
    assert np.max(cov.D + cov.a) > p.d_max and np.max(cov.V + cov.b) > p.v_up


def test_make_covering_validates() -> None:
    with pytest.raises(ModelError, match="half-widths"):
        make_covering([0.0], [0.0], [0.0], [1.0])
    with pytest.raises(ModelError, match="NaN"):
        make_covering([np.nan], [0.0], [1.0], [1.0])
    with pytest.raises(ModelError, match="1-D"):
        make_covering([0.0, 1.0], [0.0], [1.0], [1.0])
    with pytest.raises(ModelError):
        CoveringCache(0)


def test_figures_are_written(tmp_path: Path) -> None:
    from isocert.report.figures_safeset import write_safeset_figures

    p = params(0.15)
    paths = write_safeset_figures(p, CACHES[20].scaled(p), tmp_path)
    assert set(paths) == {"fig1", "fig3", "fig4"}
    for png, svg in paths.values():
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
        assert b"<svg" in svg.read_bytes()[:2000]


def test_disk_store_round_trips_and_never_trusts_a_bad_file(tmp_path: Path) -> None:
    p = params(0.3)
    first = CoveringCache(10, directory=tmp_path)
    built = first.scaled(p)
    assert (first.builds, first.loaded) == (1, 0)
    second = CoveringCache(10, directory=tmp_path)
    loaded = second.scaled(p)
    assert (second.builds, second.loaded) == (0, 1)
    np.testing.assert_array_equal(loaded.D, built.D)
    np.testing.assert_array_equal(loaded.b, built.b)
    (stored,) = tmp_path.rglob("*.npz")
    with np.load(stored) as z:
        data = {k: np.array(z[k]) for k in z.files}
    data["b"] = data["b"] * 3.0  # ellipses now poke through the braking curve
    np.savez(stored, **data)
    third = CoveringCache(10, directory=tmp_path)
    again = third.scaled(p)
    assert (third.builds, third.loaded) == (1, 0)  # rejected on load, rebuilt
    np.testing.assert_array_equal(again.b, built.b)
    stored.write_bytes(b"not a numpy file")
    fourth = CoveringCache(10, directory=tmp_path)
    fourth.scaled(p)
    assert (fourth.builds, fourth.loaded) == (1, 0)


def test_outside_points_catches_an_ellipse_that_leaves_s() -> None:
    """The check must be able to say no: an ellipse centred on the braking curve, or
    reaching below d = 0, has boundary samples outside S; one well inside has none."""
    p = params(0.2)
    d0 = 0.5 * p.d_max
    v_edge = -float(braking_bound(np.array([d0]), p)[0])  # the lower edge of S at d0
    on_edge = make_covering([d0], [v_edge], [0.1 * p.d_max], [0.1 * p.v_max])
    across_wall = make_covering([0.01 * p.d_max], [0.0], [0.05 * p.d_max], [0.01 * p.v_max])
    inside = make_covering([d0], [0.5 * p.v_max], [0.01 * p.d_max], [0.01 * p.v_max])
    assert outside_points(on_edge, p, samples=64) > 0
    assert outside_points(across_wall, p, samples=64) > 0
    assert outside_points(inside, p, samples=64) == 0


# Edges found by mutation testing (docs/mutation.md, "covering.py's checks").


def test_real_edges_are_inside_and_a_hair_past_them_is_outside() -> None:
    from isocert.safety.covering import _outside_real_edges

    p = make_safe_set(0.25, 0.5, 1.0)  # B(0.125) = min(0.5, sqrt(2 * 1 * 0.125)) = 0.5
    d = np.array([0.0, -1e-12, 0.125, 0.125])
    v = np.array([0.0, 0.0, -0.5, -0.5 - 1e-12])
    assert _outside_real_edges(d, v, p).tolist() == [False, True, False, True]


def test_barrier_refuses_non_finite_states_word_for_word() -> None:
    cov = make_covering([0.5], [0.0], [0.25], [0.5])
    with pytest.raises(ModelError) as err:
        barrier(cov, np.array([0.1, np.nan]), 0.0)
    assert str(err.value) == "barrier: the states (d, v) contain NaN or inf"


@pytest.mark.parametrize("n", [20, 100])
def test_the_construction_reaches_its_measured_coverage(n: int) -> None:
    """The refined construction (greedy + local search) covers at least 99.90 % of S with 20
    ellipses and 99.97 % with 100 on the paper's and the kinematic curve (measured on
    2026-12-16: 99.928-99.933 % and 99.976-99.987 %); the greedy stage alone reaches only
    99.80-99.87 % and 99.86-99.93 %, so a construction that skips or spoils the local
    search fails here (the coverage measure is checked by Monte Carlo above)."""
    floor = {20: 0.9990, 100: 0.9997}[n]
    for q in (0.05, 0.3, 1.0):
        for braking, frac in (("paper", 0.0), ("kinematic", 1.0)):
            p = params(q, braking, frac)
            assert coverage(CACHES[n].scaled(p), p) >= floor, (n, q, braking)
