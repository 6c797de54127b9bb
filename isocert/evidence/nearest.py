"""Exact nearest-point distances from one point set to another, compiled (numba).

``path_deviation`` needs, for every executed task point, its distance to the nearest sample of
the nominal path. scipy's cKDTree answers that in a few ms but importing ``scipy.spatial``
costs ~0.25 s of every command's start; this sweep gives the same numbers bit for bit: the
squared distance is summed in cKDTree's order, ((dx dx + dy dy) + dz dz), and its square root
taken once (tests/test_nearest.py checks both against cKDTree and a brute force).

The points are sorted by x once; a query walks outwards from its x in both directions and
stops on a side once dx^2 alone reaches the best squared distance so far (every later point
on that side is at least that far). Worst case, all points at one x: a brute force.
Pure arithmetic, no file IO. Shapes: T queries, M points.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError

FloatArray = NDArray[np.float64]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _sweep(query: FloatArray, xs: FloatArray, pts: FloatArray, out: FloatArray) -> None:
    M = xs.shape[0]
    for k in range(query.shape[0]):
        qx, qy, qz = query[k, 0], query[k, 1], query[k, 2]
        lo, hi = 0, M
        while lo < hi:  # first index with xs >= qx
            mid = (lo + hi) // 2
            if xs[mid] < qx:
                lo = mid + 1
            else:
                hi = mid
        best = np.inf
        up, down = lo, lo - 1
        while up < M or down >= 0:
            if up < M:
                dx = pts[up, 0] - qx
                if dx * dx >= best:
                    up = M
                else:
                    dy, dz = pts[up, 1] - qy, pts[up, 2] - qz
                    d2 = (dx * dx + dy * dy) + dz * dz
                    if d2 < best:
                        best = d2
                    up += 1
            if down >= 0:
                dx = pts[down, 0] - qx
                if dx * dx >= best:
                    down = -1
                else:
                    dy, dz = pts[down, 1] - qy, pts[down, 2] - qz
                    d2 = (dx * dx + dy * dy) + dz * dz
                    if d2 < best:
                        best = d2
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
    order = np.argsort(p[:, 0], kind="stable")
    pts = np.ascontiguousarray(p[order])
    out = np.empty(len(q))
    _sweep(q, np.ascontiguousarray(pts[:, 0]), pts, out)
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
