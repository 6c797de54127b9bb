"""Exact nearest-point distances from one point set to another, compiled (numba).

``path_deviation`` needs, for every executed task point, its distance to the nearest sample of
the nominal path. scipy's cKDTree answers that in a few ms but importing ``scipy.spatial``
costs ~0.25 s of every command's start; this sweep gives the same numbers bit for bit: the
squared distance is summed in cKDTree's order, ((dx dx + dy dy) + dz dz), and its square root
taken once (tests/test_nearest.py checks both against cKDTree and a brute force).

The points are sorted once along the axis a (x, y or z) where they spread the most; a query
walks outwards from its own coordinate a in both directions and stops on a side once da^2
alone reaches the best squared distance so far (every later point on that side is at least
that far: rounding is monotone, so da^2 <= the rounded sum). Worst case, all points at one
a: a brute force (sorted by x, the paper cell's nominal path, which runs along y, was one).

Consecutive queries of a run are close: a query starts with the best squared distance set
to that of the previous query's nearest point (an upper bound, so the walk stops sooner),
and a query bit for bit equal to the previous one takes its answer (a robot held at rest).
Neither changes a number: every candidate's squared distance is the same expression, and
the answer is the smallest of them whichever point is tried first.
Pure arithmetic, no file IO. Shapes: T queries, M points.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError

FloatArray = NDArray[np.float64]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _sweep(
    query: FloatArray, keys: FloatArray, axis: int, pts: FloatArray, out: FloatArray
) -> None:
    M = keys.shape[0]
    near = -1  # index (sorted) of the previous query's nearest point
    for k in range(query.shape[0]):
        qx, qy, qz = query[k, 0], query[k, 1], query[k, 2]
        # the same values (+0 and -0 included: a difference is squared) give the same sums
        if k > 0 and qx == query[k - 1, 0] and qy == query[k - 1, 1] and qz == query[k - 1, 2]:
            out[k] = out[k - 1]
            continue
        qa = query[k, axis]
        lo, hi = 0, M
        while lo < hi:  # first index with keys >= qa
            mid = (lo + hi) // 2
            if keys[mid] < qa:
                lo = mid + 1
            else:
                hi = mid
        best = np.inf
        if near >= 0:  # an upper bound: the previous query's nearest point
            dx, dy, dz = pts[near, 0] - qx, pts[near, 1] - qy, pts[near, 2] - qz
            best = (dx * dx + dy * dy) + dz * dz
        up, down = lo, lo - 1
        while up < M or down >= 0:
            if up < M:
                da = keys[up] - qa
                if da * da >= best:
                    up = M
                else:
                    dx, dy, dz = pts[up, 0] - qx, pts[up, 1] - qy, pts[up, 2] - qz
                    d2 = (dx * dx + dy * dy) + dz * dz
                    if d2 < best:
                        best = d2
                        near = up
                    up += 1
            if down >= 0:
                da = keys[down] - qa
                if da * da >= best:
                    down = -1
                else:
                    dx, dy, dz = pts[down, 0] - qx, pts[down, 1] - qy, pts[down, 2] - qz
                    d2 = (dx * dx + dy * dy) + dz * dz
                    if d2 < best:
                        best = d2
                        near = down
                    down -= 1
        out[k] = np.sqrt(best)


def nearest_distances(query: FloatArray, points: FloatArray) -> FloatArray:
    """Distance [m] (T,) from each query point (T, 3) to the nearest of ``points`` (M, 3),
    M >= 1; finite inputs only (else a ModelError)."""
    q = np.ascontiguousarray(query, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 3 or p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise ModelError(
            f"nearest_distances: (T, 3) and (M >= 1, 3) points expected, got {q.shape}, {p.shape}"
        )
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(p))):
        raise ModelError("nearest_distances: the points must be finite (m)")
    axis = int(np.argmax(np.ptp(p, axis=0)))  # the widest spread prunes the most
    order = np.argsort(p[:, axis], kind="stable")
    pts = np.ascontiguousarray(p[order])
    out = np.empty(len(q))
    _sweep(q, np.ascontiguousarray(pts[:, axis]), axis, pts, out)
    return out


def nearest_distances_reference(query: FloatArray, points: FloatArray) -> FloatArray:
    """The same by brute force in NumPy (tests), in chunks of 256 queries."""
    q, p = np.asarray(query, dtype=np.float64), np.asarray(points, dtype=np.float64)
    out = np.empty(len(q))
    for s in range(0, len(q), 256):
        diff = q[s : s + 256, None, :] - p[None, :, :]
        d2 = diff[..., 0] * diff[..., 0] + diff[..., 1] * diff[..., 1] + diff[..., 2] * diff[..., 2]
        out[s : s + 256] = np.sqrt(d2.min(axis=1))
    return out
