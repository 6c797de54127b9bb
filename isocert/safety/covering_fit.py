"""Construction of the normalised inner covering (``isocert.safety.covering``, steps 1-4).

Split from ``covering.py``, which keeps the types, the cache keys, the checks and the cache:
this module holds the exact fit of one ellipse into the region R (closed-form closest point on
the braking curve), the greedy maximum coverage over a candidate pool, the local search and the
final check against the real edges (``build_normalised``). Deterministic; no IO.
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError
from isocert.safety.covering import (
    MARGIN,
    OBJECTIVE_OVERHANG,
    OVERHANG,
    F32Array,
    FloatArray,
    Key,
    NormalisedCovering,
    Shape,
    _interval_union_area,
    _readonly,
)
from isocert.safety.covering_verify import count_outside
from isocert.safety.safeset import SafeSetParams, braking_bound

# --------------------------------------------------------------------------- geometry


class _Geom(NamedTuple):
    """Boundary of the fitting region R in normalised coordinates."""

    q: float
    r: float
    alpha: float  # curve d = (v + alpha)^2 - beta for v in [-r, -q]
    beta: float
    dq: float  # d where the curve leaves the flat v = -q (inf: no curve)
    dr: float  # d where the curve meets the flat v = -r
    d_out: float
    v_out: float
    curve: bool
    params: SafeSetParams


def _geom(shape: Shape, overhang: float = OVERHANG) -> _Geom:
    q, s, r = shape.q, shape.s, max(shape.r, shape.q)
    alpha, beta = (s, 0.0) if shape.braking == "paper" else (0.0, s * s)
    curve = r > q
    dq = (alpha - q) ** 2 - beta if curve else math.inf
    dr = (alpha - r) ** 2 - beta if curve else math.inf
    d_out = shape.d_max * (1.0 + overhang)
    v_out = shape.v_up + overhang * (shape.v_up + r)
    return _Geom(q, r, alpha, beta, dq, dr, d_out, v_out, curve, shape.params())


def _cubic_roots(P: FloatArray, Q: FloatArray) -> FloatArray:
    """Real roots of u^3 + P u + Q = 0, elementwise: (3, N), NaN where fewer than three."""
    disc = (Q / 2.0) ** 2 + (P / 3.0) ** 3
    out = np.full((3, P.shape[0]), np.nan)
    one = disc >= 0.0
    sq = np.sqrt(np.where(one, disc, 0.0))
    out[0] = np.where(one, np.cbrt(-Q / 2.0 + sq) + np.cbrt(-Q / 2.0 - sq), np.nan)
    three = ~one  # implies P < 0
    Pn = np.where(three, P, -1.0)
    m = 2.0 * np.sqrt(-Pn / 3.0)
    arg = np.clip(3.0 * Q / (Pn * m), -1.0, 1.0)
    theta = np.arccos(arg) / 3.0
    for k in range(3):
        root = m * np.cos(theta - 2.0 * math.pi * k / 3.0)
        out[k] = np.where(three, root, out[k])
    for _ in range(2):  # Newton polish
        g = out**3 + P * out + Q
        dg = 3.0 * out**2 + P
        ok = np.abs(dg) > 1e-300
        out = np.where(ok, out - g / np.where(ok, dg, 1.0), out)
    return out


def _max_scale(g: _Geom, D: FloatArray, V: FloatArray, rho: FloatArray) -> FloatArray:
    """Largest b such that the ellipse (D, V, a = rho b, b) lies in R; 0 if the centre is not
    strictly inside R. Arrays (N,), normalised coordinates."""
    ir2 = 1.0 / (rho * rho)
    best = D * D * ir2 + np.maximum(0.0, -g.q - V) ** 2  # wall d = 0, v >= -q
    best = np.minimum(best, (g.d_out - D) ** 2 * ir2)
    best = np.minimum(best, (g.v_out - V) ** 2)
    dd = np.clip(D, 0.0, g.dq) - D  # flat v = -q, 0 <= d <= dq
    best = np.minimum(best, dd * dd * ir2 + (V + g.q) ** 2)
    if g.curve:
        dd = np.maximum(D, g.dr) - D  # flat v = -r, d >= dr
        best = np.minimum(best, dd * dd * ir2 + (V + g.r) ** 2)
        # Curve d = u^2 - beta, v = u - alpha, u in [alpha - r, alpha - q]; stationary
        # points of the ellipse norm solve u^3 + P u + Q = 0.
        half = 0.5 / ir2
        P = half - (g.beta + D)
        Q = -(g.alpha + V) * half
        roots = _cubic_roots(P, Q)
        lo, hi = g.alpha - g.r, g.alpha - g.q
        for u in (*roots, np.full_like(D, lo), np.full_like(D, hi)):
            uc = np.clip(np.where(np.isnan(u), lo, u), lo, hi)
            f = (uc * uc - g.beta - D) ** 2 * ir2 + (uc - g.alpha - V) ** 2
            best = np.minimum(best, f)
    bound = braking_bound(np.clip(D, 0.0, None), g.params)
    inside = (D > 0.0) & (g.d_out - D > 0.0) & (g.v_out - V > 0.0) & (V + bound > 0.0)
    out: FloatArray = np.where(inside, np.sqrt(best), 0.0)
    return out


# --------------------------------------------------------------------------- construction


class _Samples(NamedTuple):
    d: F32Array
    v: F32Array
    w: F32Array  # area weights (sum = sampled area)


def _samples(g: _Geom, shape: Shape, n_t: int = 130, n_v: int = 110) -> _Samples:
    """Area-weighted points of S~ up to OBJECTIVE_OVERHANG past the artificial edges. Per
    column, d is uniform in sqrt(d) and v - (-B(d)) uniform in its square root, so the thin
    slivers along the real edges d = 0 and v = -B(d), where the covering loses area, are
    resolved; the weights are the Jacobian of that map."""
    L = shape.d_max * (1.0 + OBJECTIVE_OVERHANG)
    v_hi = shape.v_up + OBJECTIVE_OVERHANG * (shape.v_up + g.r)
    t = (np.arange(n_t) + 0.5) / n_t
    tau = (np.arange(n_v) + 0.5) / n_v
    d = L * t * t
    lo = -braking_bound(d, g.params)
    H = v_hi - lo
    d2 = np.broadcast_to(d[:, None], (n_t, n_v))
    v2 = lo[:, None] + H[:, None] * (tau * tau)[None, :]
    w2 = (2.0 * L * t / n_t)[:, None] * (2.0 * H[:, None] * tau[None, :] / n_v)
    f32 = np.float32
    return _Samples(d2.ravel().astype(f32), v2.ravel().astype(f32), w2.ravel().astype(f32))


def _members(
    D: FloatArray, V: FloatArray, a: FloatArray, b: FloatArray, d: F32Array, v: F32Array
) -> NDArray[np.bool_]:
    """(k, m) membership of m sample points in k ellipses. float32 and in place: it is the
    optimiser's inner loop, and only steers the search (every fit is exact in float64)."""
    ia = (1.0 / a).astype(np.float32)
    ib = (1.0 / b).astype(np.float32)
    x = d[None, :] * ia[:, None]
    x -= (D * ia).astype(np.float32)[:, None]
    x *= x
    y = v[None, :] * ib[:, None]
    y -= (V * ib).astype(np.float32)[:, None]
    y *= y
    x += y
    out: NDArray[np.bool_] = x < 1.0
    return out


def _gains(
    D: FloatArray,
    V: FloatArray,
    a: FloatArray,
    b: FloatArray,
    d: F32Array,
    v: F32Array,
    w: F32Array,
) -> NDArray[np.float32]:
    """(k,) sampled area each of k ellipses covers. einsum, not a BLAS matmul: on a busy
    two-core machine a threaded BLAS makes this small product ~50x slower."""
    out: NDArray[np.float32] = np.einsum("ij,j->i", _members(D, V, a, b, d, v), w)
    return out


class _Ell(NamedTuple):
    D: FloatArray
    V: FloatArray
    rho: FloatArray
    b: FloatArray


def _fit(g: _Geom, D: FloatArray, V: FloatArray, rho: FloatArray) -> _Ell:
    return _Ell(D, V, rho, _max_scale(g, D, V, rho))


_POOL = (16, 18, 8)
_SWEEPS = 6


def _pool(g: _Geom, shape: Shape) -> _Ell:
    """Candidate centres (grid uniform in sqrt(d), plus the v_PFL corner) x aspects."""
    t = np.linspace(0.02, 0.98, _POOL[0])
    Ds = [g.d_out * t * t]
    Vs = [np.linspace(-g.r, g.v_out, _POOL[1])]
    if g.curve:  # small features next to the v_PFL corner
        Ds.append(max(g.dq, 1e-4) * np.array([0.3, 0.7, 1.5, 3.0]))
        Vs.append(-g.q + max(g.q, 1e-2) * np.array([0.1, 0.3, 0.6]))
    D1 = np.concatenate(Ds)
    V1 = np.concatenate(Vs)
    # Aspects a/b from 1/32 to 16 for the default domain (1.5 x 2); a domain of another
    # aspect (user d_max or v_up) widens the range so that its far region fits too.
    skew = math.log2(shape.d_max / (shape.v_up + g.r) / 0.75)
    lo, hi = min(-5.0, -5.0 + skew), max(4.0, 4.0 + skew)
    rhos = 2.0 ** np.linspace(lo, hi, _POOL[2] + math.ceil((hi - lo - 9.0) / 1.3))
    D3, V3, R3 = np.meshgrid(D1, V1, rhos, indexing="ij")
    ell = _fit(g, D3.ravel(), V3.ravel(), R3.ravel())
    keep = ell.b > 1e-6
    return _Ell(ell.D[keep], ell.V[keep], ell.rho[keep], ell.b[keep])


def _greedy(pool: _Ell, smp: _Samples, n: int, chosen: list[int]) -> None:
    """Lazy greedy maximum weighted coverage: extends ``chosen`` (pool indices) up to n, and
    stops early when no candidate adds sampled area."""
    a = pool.rho * pool.b
    ub = math.pi * a * pool.b * 1.5 + 1e-12  # loose upper bound on the first gain
    ub[chosen] = -1.0
    d, v, wt = smp.d, smp.v, smp.w  # the points still uncovered
    if chosen:
        idx = np.array(chosen)
        hit = _members(pool.D[idx], pool.V[idx], a[idx], pool.b[idx], d, v).any(axis=0)
        d, v, wt = d[~hit], v[~hit], wt[~hit]
    batch = 256
    while len(chosen) < n and wt.shape[0] > 0:
        order = np.argsort(-ub)
        best, best_gain, pos = -1, 0.0, 0
        while pos < order.shape[0] and ub[order[pos]] > best_gain:
            idx = order[pos : pos + batch]
            gains = _gains(pool.D[idx], pool.V[idx], a[idx], pool.b[idx], d, v, wt)
            ub[idx] = gains
            j = int(np.argmax(gains))
            if gains[j] > best_gain:
                best, best_gain = int(idx[j]), float(gains[j])
            pos += batch
        if best < 0:
            return
        chosen.append(best)
        ub[best] = -1.0
        sl = slice(best, best + 1)
        keep = ~_members(pool.D[sl], pool.V[sl], a[sl], pool.b[sl], d, v)[0]
        d, v, wt = d[keep], v[keep], wt[keep]


class _State:
    """Mutable working set of the local search: ellipses and per-point cover counts."""

    def __init__(self, g: _Geom, smp: _Samples, ell: _Ell) -> None:
        self.g, self.smp = g, smp
        self.D, self.V = ell.D.copy(), ell.V.copy()
        self.rho, self.b = ell.rho.copy(), ell.b.copy()
        self.mem = _members(self.D, self.V, self.rho * self.b, self.b, smp.d, smp.v)
        self.count = self.mem.sum(axis=0)

    def area(self) -> float:
        return float(self.smp.w[self.count > 0].sum())

    def unique_gain(self, i: int) -> float:
        return float(self.smp.w[self.mem[i] & (self.count == 1)].sum())

    def replace(self, i: int, D: float, V: float, rho: float, b: float) -> None:
        self.count -= self.mem[i]
        self.D[i], self.V[i], self.rho[i], self.b[i] = D, V, rho, b
        self.mem[i] = _members(
            self.D[i : i + 1],
            self.V[i : i + 1],
            self.rho[i : i + 1] * b,
            self.b[i : i + 1],
            self.smp.d,
            self.smp.v,
        )[0]
        self.count += self.mem[i]

    def best_on_free(self, i: int, cand: _Ell) -> tuple[int, float, float]:
        """Best candidate for slot i on points no other ellipse covers: (index, gain, old)."""
        free = (self.count - self.mem[i]) == 0
        d, v, wt = self.smp.d[free], self.smp.v[free], self.smp.w[free]
        old = float(wt[self.mem[i][free]].sum())
        gains = _gains(cand.D, cand.V, cand.rho * cand.b, cand.b, d, v, wt)
        j = int(np.argmax(gains))
        return j, float(gains[j]), old


_MOVES = np.array(
    [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (1, 1, 0), (1, -1, 0), (-1, 1, 0),
     (-1, -1, 0), (0, 0, 1), (0, 0, -1), (1, 0, 1), (-1, 0, -1), (0, 1, -1), (0, -1, 1)],
    dtype=np.float64,
)  # fmt: skip


def _local_search(st: _State, sweeps: int = 6, step0: float = 0.3) -> None:
    """Pattern search on each ellipse's centre and aspect, at maximal scale. The fits of all
    moves of a sweep are computed in one call: a fit depends on the ellipse alone."""
    step = step0
    n, m = st.D.shape[0], _MOVES.shape[0]
    for _ in range(sweeps):
        a = st.rho * st.b
        D = (st.D[:, None] + _MOVES[None, :, 0] * step * a[:, None]).ravel()
        V = (st.V[:, None] + _MOVES[None, :, 1] * step * st.b[:, None]).ravel()
        rho = (st.rho[:, None] * np.exp(_MOVES[None, :, 2] * step)).ravel()
        fits = _fit(st.g, D, V, rho)
        for i in range(n):
            sl = slice(i * m, (i + 1) * m)
            cand = _Ell(fits.D[sl], fits.V[sl], fits.rho[sl], fits.b[sl])
            j, gain, old = st.best_on_free(i, cand)
            if gain > old * (1.0 + 1e-5) + 1e-12:  # float32 sums: ignore noise
                st.replace(i, cand.D[j], cand.V[j], cand.rho[j], cand.b[j])
        step *= 0.6


def _exact_outside(g: _Geom, D: FloatArray, V: FloatArray, a: FloatArray, b: FloatArray) -> int:
    """Dense-sample check of the real edges (4096 points per ellipse): ``outside_points``,
    compiled (``isocert.safety.covering_verify``, the same count)."""
    return count_outside(D, V, a, b, g.params, 4096)


def build_normalised(key: Key, *, refine: bool = True) -> NormalisedCovering:
    """Build the inner covering of the normalised shape ``Shape.from_key(key)`` with
    n = key[0] ellipses (construction: module docstring). Deterministic.

    ``refine=False`` stops after the greedy stage (2): the crude baseline of the benchmark.

    Raises:
        ModelError: n < 1, or an ellipse fails the final check against the real edges.
    """
    n = key[0]
    if n < 1:
        raise ModelError(f"covering: n = {n} ellipses; pass n >= 1")
    t0 = time.perf_counter()
    shape = Shape.from_key(key)
    g = _geom(shape)
    smp = _samples(g, shape)
    pool = _pool(g, shape)
    chosen: list[int] = []
    _greedy(pool, _samples(g, shape, 60, 50), n, chosen)  # coarse first: cheap
    _greedy(pool, smp, n, chosen)
    if len(chosen) < n:  # nothing adds sampled area: fill with the largest unused ones
        rest = np.setdiff1d(np.argsort(-pool.rho * pool.b * pool.b), chosen, assume_unique=True)
        chosen.extend(int(i) for i in rest[: n - len(chosen)])
    idx = np.array(chosen)
    st = _State(g, smp, _Ell(pool.D[idx], pool.V[idx], pool.rho[idx], pool.b[idx]))
    if refine:
        _local_search(st, _SWEEPS)
    b = _max_scale(g, st.D, st.V, st.rho) * (1.0 - MARGIN)
    D, V, a = st.D.copy(), st.V.copy(), st.rho * b
    bad = _exact_outside(g, D, V, a, b)
    if bad or np.any(b <= 0.0):
        raise ModelError(
            f"covering: {bad} boundary samples of the built covering lie outside the real "
            f"edges of the normalised set {shape}; this is a bug in the construction"
        )
    covered, total = _interval_union_area(D, V, a, b, g.params, 2000)
    return NormalisedCovering(
        D=_readonly(D),
        V=_readonly(V),
        a=_readonly(a),
        b=_readonly(b),
        key=key,
        coverage=covered / total,
        build_seconds=time.perf_counter() - t0,
    )
