"""isocert.evidence.nearest: the compiled sweep against cKDTree and a brute force."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from isocert.errors import ModelError
from isocert.evidence.checks import path_deviation
from isocert.evidence.nearest import nearest_distances, nearest_distances_reference


def _cases() -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1.0, 900)
    path = np.column_stack([0.3 * np.cos(4 * t), 0.2 * np.sin(3 * t), 0.1 * t])
    near = path[rng.integers(0, len(path), 2000)] + rng.normal(0.0, 0.01, (2000, 3))
    far = rng.uniform(-2.0, 2.0, (500, 3))
    flat = np.column_stack([np.zeros(300), np.linspace(-1, 1, 300), np.zeros(300)])  # one x
    dup = np.repeat(path[::50], 3, axis=0)  # repeated points, equal distances
    return [
        (near, path),
        (far, path),
        (near, flat),
        (rng.normal(0.0, 0.5, (400, 3)), dup),
        (path, path),  # every query on a point: 0 exactly
        (far[:5], path[:1]),  # one point
    ]


@pytest.mark.parametrize("case", range(6))
def test_sweep_is_ckdtree_bit_for_bit(case: int) -> None:
    query, points = _cases()[case]
    got = nearest_distances(query, points)
    want, _ = cKDTree(points).query(query)
    assert np.array_equal(got, want)
    assert np.array_equal(got, nearest_distances_reference(query, points))


def test_on_the_path_is_zero_and_shapes_are_checked() -> None:
    query, points = _cases()[4]
    assert not np.any(nearest_distances(query, points))
    with pytest.raises(ModelError, match="points expected"):
        nearest_distances(np.zeros((3, 2)), points)
    with pytest.raises(ModelError, match="points expected"):
        nearest_distances(np.zeros((3, 3)), np.zeros((0, 3)))
    bad = query.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ModelError, match="finite"):
        nearest_distances(bad, points)


def test_path_deviation_max_and_rms_by_hand() -> None:
    path = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    executed = np.array([[0.0, 0.3, 0.0], [1.0, 0.0, 0.4], [0.5, 0.0, 0.0]])
    dev_max, dev_rms = path_deviation(executed, path)
    assert dev_max == 0.5  # (0.5, 0, 0) is 0.5 m from both samples
    assert dev_rms == pytest.approx(np.sqrt((0.09 + 0.16 + 0.25) / 3), abs=1e-15)
    assert path_deviation(np.zeros((0, 3)), path) == (0.0, 0.0)


def _trajectory() -> tuple[np.ndarray, np.ndarray]:
    """Queries in the order a run visits them: along the path with noise, then held at rest
    (repeated rows, a -0.0 among them), then a jump far away and back."""
    rng = np.random.default_rng(11)
    t = np.linspace(0.0, 1.0, 1500)
    path = np.column_stack([0.3 * np.cos(6 * t), 0.2 * np.sin(5 * t), 0.1 * t])
    walk = path[::2] + rng.normal(0.0, 0.02, (750, 3))
    rest = np.repeat(walk[-1:], 400, axis=0)
    signed = np.repeat(np.array([[0.0, 0.1, 0.0], [-0.0, 0.1, 0.0]]), 5, axis=0)
    jump = np.array([[3.0, -2.0, 1.0], path[700] + 0.001, [3.0, -2.0, 1.0]])
    return np.vstack([walk, rest, signed, jump, walk[::-1]]), path


def test_warm_start_and_repeats_change_no_distance() -> None:
    """The sweep's warm start (previous nearest point) and repeated queries give the
    distances of a brute force and of cKDTree bit for bit, also row by row alone."""
    query, points = _trajectory()
    got = nearest_distances(query, points)
    want, _ = cKDTree(points).query(query)
    assert np.array_equal(got, want)
    assert np.array_equal(got, nearest_distances_reference(query, points))
    alone = np.array([nearest_distances(q[None, :], points)[0] for q in query[::37]])
    assert np.array_equal(alone, got[::37])


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_paths_along_each_axis(axis: int) -> None:
    """A path along one axis alone (the sweep sorts along it; the paper cell's runs along
    y) and one spread over all three, permuted so each axis is the widest in turn."""
    query, points = _trajectory()
    order = np.roll([0, 1, 2], axis)
    line = np.zeros_like(points)
    line[:, axis] = np.linspace(-0.2, 0.3, len(points))
    for pts, q in ((line, query), (points[:, order], query[:, order])):
        got = nearest_distances(q, pts)
        assert np.array_equal(got, cKDTree(pts).query(q)[0])
        assert np.array_equal(got, nearest_distances_reference(q, pts))
