"""The compiled dense-sample check (isocert.safety.covering_verify) against its NumPy reference
``covering.outside_points``: the same count on built, inflated, random and edge-touching
coverings, both braking curves and both kinds, and the reference's refusal of samples that
overflow."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from isocert.errors import ModelError
from isocert.safety.covering import CoveringCache, make_covering, outside_points
from isocert.safety.covering_verify import count_outside
from isocert.safety.safeset import SafeSetParams, braking_bound, make_safe_set

CACHE = CoveringCache(20)
SETS = [
    make_safe_set(0.2324, 1.5, 30.0),
    make_safe_set(0.05, 1.5, 8.0),
    make_safe_set(0.3, 1.0, 12.0, braking="kinematic", v_star=0.3),
    make_safe_set(0.3, 1.0, 12.0, braking="kinematic", v_star=0.1),
    make_safe_set(0.2324, 1.5, 30.0, kind="extended", v_h_max=1.6),
    make_safe_set(0.0, 1.5, 30.0),
]


def both(D: np.ndarray, V: np.ndarray, a: np.ndarray, b: np.ndarray, p: SafeSetParams,
         samples: int = 4096) -> tuple[int, int]:  # fmt: skip
    fast = count_outside(D, V, a, b, p, samples)
    ref = outside_points(make_covering(D, V, a, b), p, samples)
    return fast, ref


@pytest.mark.parametrize("p", SETS, ids=lambda p: f"{p.braking}-{p.kind}-{p.v_pfl}")
def test_built_and_inflated_coverings_give_the_reference_count(p: SafeSetParams) -> None:
    cov = CACHE.scaled(p)
    fast, ref = both(cov.D, cov.V, cov.a, cov.b, p)
    assert fast == ref == 0
    counts = []
    for grow in (1.02, 1.1, 1.5, 3.0):  # bigger ellipses cross the edges: counts > 0
        fast, ref = both(cov.D, cov.V, cov.a * grow, cov.b * grow, p)
        assert fast == ref
        counts.append(ref)
    assert counts[-1] > 0 and counts == sorted(counts)


def test_random_ellipses_across_the_edges() -> None:
    rng = np.random.default_rng(20261217)
    hits = 0
    for p in SETS:
        for _ in range(30):
            n = int(rng.integers(1, 40))
            D = rng.uniform(-0.1, p.d_max, n)
            V = rng.uniform(-1.2 * p.v_cap - 0.1, p.v_up, n)
            a = rng.uniform(1e-4, 0.3, n)
            b = rng.uniform(1e-4, 0.8, n)
            samples = int(rng.choice([7, 64, 1000, 4096]))
            fast, ref = both(D, V, a, b, p, samples)
            assert fast == ref, (p, n, samples)
            hits += ref > 0
    assert hits > 50  # the sample crossed the edges often, not only stayed inside


def test_ellipses_touching_the_edges() -> None:
    """Samples exactly on d = 0 and on v = -B(d): on the edge is inside; an ulp past is out."""
    p = make_safe_set(0.25, 0.5, 1.0)
    D, V = np.array([0.1, 0.3]), np.array([0.4, 0.0])
    a, b = np.array([0.1, 0.05]), np.array([0.05, 0.2])
    # the leftmost sample (angle pi) is d = D - a = 0 exactly for the first ellipse
    fast, ref = both(D, V, a, b, p, samples=4)
    assert fast == ref == 0
    fast, ref = both(D, V, np.nextafter(a, 1.0), b, p, samples=4)
    assert fast == ref == 1
    # d = 0 exactly on an ellipse that reaches below -v_PFL (no shortcut can pass it whole)
    fast, ref = both(np.array([0.1]), np.array([-0.2]), np.array([0.1]), np.array([0.1]), p, 4)
    assert fast == ref == 0
    # just below -v_PFL near d = 0, where B(d) is v_PFL: outside
    fast, ref = both(np.array([0.002]), np.array([-0.2]), np.array([0.001]), np.array([0.0501]),
                     p, 4)  # fmt: skip
    assert fast == ref == 1
    # the lowest sample (angle 3 pi / 2, sin = -1) on the braking curve
    d0 = 0.2
    edge = -float(braking_bound(np.array([d0]), p)[0])
    four = np.array([d0]), np.array([edge + 0.05]), np.array([0.01]), np.array([0.05])
    fast, ref = both(*four, p, samples=4)
    assert fast == ref
    below = four[0], np.nextafter(four[1], -1.0), four[2], four[3]
    assert both(*below, p, samples=4)[0] == both(*below, p, samples=4)[1]


def test_a_covering_whose_samples_overflow_is_refused_as_by_the_reference() -> None:
    p = SETS[0]
    D, V, a, b = np.array([1e308]), np.array([0.0]), np.array([1e308]), np.array([0.1])
    with pytest.raises(ModelError, match="d"):
        count_outside(D, V, a, b, p, 16)
    with pytest.raises(ModelError), np.errstate(over="ignore"):
        outside_points(make_covering(D, V, a, b), p, 16)


def test_read_only_and_strided_inputs() -> None:
    cov = CACHE.scaled(SETS[0])
    grow = cov.a * 1.5
    grow.setflags(write=False)
    wide = np.repeat(cov.V, 2)[::2]  # not contiguous
    assert count_outside(cov.D, wide, grow, cov.b, SETS[0], 512) == outside_points(
        make_covering(cov.D, cov.V, grow, cov.b), SETS[0], 512
    )


def test_a_stored_covering_with_overflowing_samples_is_rebuilt(tmp_path: Path) -> None:
    p = SETS[1]
    built = CoveringCache(10, directory=tmp_path).scaled(p)
    (stored,) = tmp_path.rglob("*.npz")
    with np.load(stored) as z:
        data = {k: np.array(z[k]) for k in z.files}
    data["D"][0], data["a"][0] = 1e308, 1e308
    np.savez(stored, **data)
    again = CoveringCache(10, directory=tmp_path)
    np.testing.assert_array_equal(again.scaled(p).D, built.D)
    assert (again.builds, again.loaded) == (1, 0)  # refused on load, never an error
