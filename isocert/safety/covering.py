"""Inner ellipse covering of the safe set S, built once in normalised coordinates, scaled online.

Ellipse i: (d - D_i)^2 / a_i^2 + (v - V_i)^2 / b_i^2 <= 1 (paper eq. 21, sign corrected;
docs/method.md section 5). Barrier h = sum_i max(0, 1 - ...) (eq. 22).

Normalised coordinates. With w = ``SafeSetParams.v_norm`` (= v_cap unless v_PFL > v_cap or
v_cap ~ 0) and d_b = w^2 / (2 a_max):  d~ = d / d_b,  v~ = v / w.  Then
B~(d~) = max(q, min(r, c~(d~))), c~ = s + sqrt(d~) (paper) or sqrt(s^2 + d~) (kinematic),
with q = v_PFL / w, s = v* / w, r = v_cap / w (r = 1 except in degenerate cases). For kind
"extended" w = v_max + v_h_max, so the extended set is the same family of shapes as the
paper's and needs no extra parameter. Axis scaling maps ellipses to ellipses, so a covering
of the normalised shape becomes a covering in SI by D, a *= d_b and V, b *= w (O(n)).

Cache keys and conservative rounding. The key is (n, braking, q, s, r, d~_max, v~_up) on
a geometric grid of ``step`` (1 %) steps. q, s and r are rounded DOWN (ratios below 1e-3
become 0): S shrinks monotonically in each, so the covering built for the rounded shape is
inside the true S. d~_max and v~_up are rounded UP: they are artificial edges, so a larger
domain only makes the covering reach further past them, never outside the real edges.

Construction (``build_normalised``), deterministic:

1. Every ellipse is the largest one with its centre (D, V) and aspect rho = a / b that fits
   the region R = {d >= 0, v >= -B~(d), d <= d_out, v <= v_out}: the real edges plus an outer box
   OVERHANG = 50 % beyond the artificial edges. Because an ellipse is star-shaped about its
   centre, it fits iff its scale b <= the minimum, over the boundary of R, of the ellipse
   norm sqrt(((d-D)/rho)^2 + (v-V)^2) from the centre. The boundary pieces are the wall
   d = 0, the flats v = -q and v = -r, the box, and the braking curve d = p(v) with p
   quadratic, whose closest point is a root of a depressed cubic (solved in closed form,
   polished by Newton): the fit is exact, not sampled.
2. Greedy maximum coverage of area-weighted sample points in S (a grid uniform in sqrt(d),
   which resolves the thin band next to the person), over a pool of candidates (grid of
   centres x aspects), with lazy re-evaluation of upper bounds.
3. Local search: pattern moves of each ellipse's centre and aspect (always at maximal
   scale) that increase the union's sampled area, with shrinking steps.
4. Safety margin: every scale is multiplied by (1 - MARGIN) and each ellipse is verified
   on dense boundary samples against the real edges; a failure raises ModelError.

The sample points reach 10 % beyond the artificial edges, so the covering does not end on
them (docs/method.md section 4: hugging d_max or v_up makes the filter hold back a separating
person). Coverage is measured separately and exactly in v (union of intervals per column,
midpoint rule over 2000 columns in d), over the domain [0, d_max] x [-B, v_up] only.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from isocert.errors import ModelError
from isocert.files import atomic_open
from isocert.safety.safeset import W_FLOOR, Braking, SafeSetParams, braking_bound

FloatArray = NDArray[np.float64]
F32Array = NDArray[np.float32]

#: Geometric step of the cache-key grid (1 %).
STEP = 0.01
_LOG_STEP = math.log1p(STEP)
#: Ratios q, s, r below this are rounded down to 0.
RATIO_MIN = 1e-3
_ZERO = -(1 << 30)
#: Outer box past the artificial edges, as a fraction of the domain's extent.
OVERHANG = 0.5
#: Sample points (the objective) reach this fraction past the artificial edges.
OBJECTIVE_OVERHANG = 0.1
#: Relative shrink of every fitted ellipse.
MARGIN = 1e-4

Key = tuple[int, str, int, int, int, int, int]


_INV_LOG_STEP = 1.0 / _LOG_STEP
# Grid values (1 + STEP)^k for k = 0, -1, ..., down to below RATIO_MIN: _GRID_DOWN[-k].
_GRID_DOWN = [
    (1.0 + STEP) ** k for k in range(0, math.floor(math.log(RATIO_MIN) / _LOG_STEP) - 2, -1)
]
_UP_MEMO: dict[float, int] = {}


def _down(x: float) -> int:
    """Index k of the largest grid value (1 + STEP)^k <= x, for x in [0, 1]; _ZERO below
    RATIO_MIN."""
    if x < RATIO_MIN:
        return _ZERO
    k = math.floor(math.log(x) * _INV_LOG_STEP)
    if k > 0:
        k = 0
    if _GRID_DOWN[-k] > x:
        k -= 1
    return k


def _up(x: float) -> int:
    """Index k of the smallest grid value (1 + STEP)^k >= x, for x > 0 (memoised: with the
    default edges x takes only a few values)."""
    k = _UP_MEMO.get(x)
    if k is None:
        k = math.ceil(math.log(x) * _INV_LOG_STEP)
        if (1.0 + STEP) ** k < x:
            k += 1
        if len(_UP_MEMO) > 4096:
            _UP_MEMO.clear()
        _UP_MEMO[x] = k
    return k


def _value(k: int) -> float:
    return 0.0 if k == _ZERO else (1.0 + STEP) ** k


def _key_scales(p: SafeSetParams, n: int) -> tuple[Key, float, float]:
    """(key, d_b [m], w [m/s]) of ``p``: the hot path, so the properties are inlined."""
    cap = p.v_max + p.v_h_max if p.kind == "extended" else p.v_max
    vp = p.v_pfl
    w = cap if cap >= vp else vp
    if w < W_FLOOR:
        w = W_FLOOR
    db = w * w / (2.0 * p.a_max)
    iq = _down(vp / w)
    ir = 0 if cap == w else _down(cap / w)
    if ir <= iq:
        ir = iq  # B~ = max(q, min(r, c)) = q whenever r <= q
    vs = p.v_star
    i_s = _ZERO if vs == 0.0 else iq if vs == vp else _down(vs / w)
    key = (n, p.braking, iq, i_s, ir, _up(p.d_max / db), _up(p.v_up / w))
    return key, db, w


def params_key(p: SafeSetParams, n: int) -> Key:
    """Cache key of the normalised shape of ``p`` for ``n`` ellipses, rounded conservatively:
    (n, braking, q, s, r rounded down, d_max / d_b and v_up / w rounded up), as grid indices."""
    return _key_scales(p, n)[0]


@dataclass(frozen=True, slots=True)
class Shape:
    """Normalised safe-set shape (dimensionless): S~ with d_b = 1 and w = 1."""

    q: float
    s: float
    r: float
    d_max: float
    v_up: float
    braking: Braking

    @staticmethod
    def from_key(key: Key) -> Shape:
        """The (rounded) shape a key stands for."""
        _, name, iq, is_, ir, il, iu = key
        braking: Braking
        if name == "paper":
            braking = "paper"
        elif name == "kinematic":
            braking = "kinematic"
        else:
            raise ModelError(f"covering key: braking {name!r} is not 'paper' or 'kinematic'")
        q, s, r = _value(iq), _value(is_), _value(ir)
        r = max(r, q)
        d_cap = 0.0 if r <= q else (r - s) ** 2 if braking == "paper" else r * r - s * s
        # Rounding s down can move the cap point past a d_max given exactly at it.
        return Shape(q, s, r, max(_value(il), d_cap), _value(iu), braking)

    def params(self) -> SafeSetParams:
        """The shape as SI-like parameters with a_max = 1/2 and v_max = r (so d_b = 1)."""
        return SafeSetParams(
            v_pfl=self.q,
            v_max=self.r,
            a_max=0.5,
            v_star=self.s,
            v_up=self.v_up,
            d_max=self.d_max,
            braking=self.braking,
            kind="paper",
            v_h_max=0.0,
            a_max_clipped=False,
        )


def _readonly(x: ArrayLike) -> FloatArray:
    arr = np.array(x, dtype=np.float64)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True)
class NormalisedCovering:
    """A covering of a normalised shape. D, V, a, b: (n,) dimensionless, read-only.

    Attributes:
        key: the cache key it was built for.
        coverage: area(union ∩ domain) / area(S~), measured on the rounded shape.
        build_seconds: wall time of the build [s].
    """

    D: FloatArray
    V: FloatArray
    a: FloatArray
    b: FloatArray
    key: Key
    coverage: float
    build_seconds: float
    da: FloatArray = field(init=False, repr=False)  # (2, n): D, a (scale by d_b)
    vb: FloatArray = field(init=False, repr=False)  # (2, n): V, b (scale by w)

    def __post_init__(self) -> None:
        object.__setattr__(self, "da", _readonly(np.stack([self.D, self.a])))
        object.__setattr__(self, "vb", _readonly(np.stack([self.V, self.b])))


@dataclass(frozen=True, slots=True)
class Covering:
    """An ellipse covering in SI: centres D [m], V [m/s], half-widths a [m], b [m/s], (n,).

    Built by ``CoveringCache.scaled`` (hot path, trusted) or ``make_covering`` (validated).
    ``key`` names the normalised covering it was scaled from (None if made by hand).
    """

    D: FloatArray
    V: FloatArray
    a: FloatArray
    b: FloatArray
    key: Key | None = None

    @property
    def n(self) -> int:
        return int(self.D.shape[0])

    def to_json(self) -> list[dict[str, float]]:
        """The ellipses as ``[{"D": m, "V": m/s, "a": m, "b": m/s}, ...]``."""
        return [
            {"D": float(D), "V": float(V), "a": float(a), "b": float(b)}
            for D, V, a, b in zip(self.D, self.V, self.a, self.b, strict=True)
        ]


def make_covering(D: ArrayLike, V: ArrayLike, a: ArrayLike, b: ArrayLike) -> Covering:
    """Validate four (n,) arrays (finite; a, b > 0) and freeze them into a Covering."""
    arrs = [_readonly(x) for x in (D, V, a, b)]
    shape = arrs[0].shape
    if len(shape) != 1 or shape[0] == 0 or any(x.shape != shape for x in arrs):
        raise ModelError(
            "covering: D, V, a, b must be non-empty 1-D arrays of one length, got shapes "
            f"{[x.shape for x in arrs]}"
        )
    if not all(np.all(np.isfinite(x)) for x in arrs):
        raise ModelError("covering: D, V, a, b contain NaN or inf")
    if np.any(arrs[2] <= 0.0) or np.any(arrs[3] <= 0.0):
        raise ModelError(
            f"covering: half-widths must be > 0, got min a = {arrs[2].min()!r}, "
            f"min b = {arrs[3].min()!r}"
        )
    return Covering(arrs[0], arrs[1], arrs[2], arrs[3])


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


def _boundary_points(
    D: FloatArray, V: FloatArray, a: FloatArray, b: FloatArray, samples: int
) -> tuple[FloatArray, FloatArray]:
    """Points on each ellipse boundary: two (n, samples) arrays d, v."""
    th = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    return (
        D[:, None] + a[:, None] * np.cos(th)[None, :],
        V[:, None] + b[:, None] * np.sin(th)[None, :],
    )


def _outside_real_edges(d: FloatArray, v: FloatArray, p: SafeSetParams) -> NDArray[np.bool_]:
    out: NDArray[np.bool_] = (d < 0.0) | (v < -braking_bound(d, p))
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


def _interval_union_area(
    D: FloatArray, V: FloatArray, a: FloatArray, b: FloatArray, p: SafeSetParams, columns: int
) -> tuple[float, float]:
    """(covered, total) area of the union of ellipses within S ∩ domain, exact in v, midpoint
    rule over ``columns`` columns in d. Units of the inputs (SI or normalised)."""
    h = p.d_max / columns
    d = (np.arange(columns) + 0.5) * h
    lo_s = -braking_bound(d, p)  # (c,)
    x = (d[:, None] - D[None, :]) / a[None, :]
    half = b[None, :] * np.sqrt(np.maximum(0.0, 1.0 - x * x))
    inside = np.abs(x) < 1.0
    lo = np.where(inside, np.maximum(V[None, :] - half, lo_s[:, None]), np.inf)
    hi = np.where(inside, np.minimum(V[None, :] + half, p.v_up), -np.inf)
    order = np.argsort(lo, axis=1)
    lo = np.take_along_axis(lo, order, axis=1)
    hi = np.take_along_axis(hi, order, axis=1)
    reach = np.maximum.accumulate(hi, axis=1)
    prev = np.concatenate([np.full((columns, 1), -np.inf), reach[:, :-1]], axis=1)
    seg = np.where(np.isfinite(lo), np.maximum(0.0, hi - np.maximum(lo, prev)), 0.0)
    covered = float(seg.sum()) * h
    total = float(np.sum(p.v_up - lo_s)) * h
    return covered, total


def _exact_outside(g: _Geom, D: FloatArray, V: FloatArray, a: FloatArray, b: FloatArray) -> int:
    """Dense-sample check of the real edges (4096 points per ellipse)."""
    d, v = _boundary_points(D, V, a, b, 4096)
    return int(np.count_nonzero(_outside_real_edges(d, v, g.params)))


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


def _scale(nc: NormalisedCovering, db: float, w: float, key: Key) -> Covering:
    da = nc.da * db  # (2, n): D, a [m]
    vb = nc.vb * w  # (2, n): V, b [m/s]
    da.setflags(write=False)
    vb.setflags(write=False)
    return Covering(da[0], vb[0], da[1], vb[1], key)


def build_covering(p: SafeSetParams, n: int = 100) -> Covering:
    """Build (uncached) the normalised covering for ``p``'s rounded shape and scale it to SI."""
    key, db, w = _key_scales(p, n)
    return _scale(build_normalised(key), db, w, key)


class CoveringCache:
    """Normalised coverings built lazily, at most once per key; scaled to SI on each call.

    Args:
        n: ellipses per covering (paper Table I: 100).
    """

    def __init__(
        self, n: int = 100, directory: Path | Literal["default"] | None = "default"
    ) -> None:
        if n < 1:
            raise ModelError(f"covering cache: n = {n} ellipses; pass n >= 1")
        self.n = n
        self._store: dict[Key, NormalisedCovering] = {}
        self.directory = default_cache_dir() if directory == "default" else directory
        self.builds = 0  #: normalised coverings built so far
        self.build_seconds = 0.0  #: total build time [s]
        self.loaded = 0  #: normalised coverings read (and re-verified) from ``directory``

    def __len__(self) -> int:
        return len(self._store)

    def normalised(self, p: SafeSetParams) -> NormalisedCovering:
        """The normalised covering for ``p`` (built now if not cached)."""
        return self._get(_key_scales(p, self.n)[0])

    def _get(self, key: Key) -> NormalisedCovering:
        nc = self._store.get(key)
        if nc is None:
            nc = _load(self.directory, key) if self.directory is not None else None
            if nc is not None:
                self.loaded += 1
            else:
                nc = build_normalised(key)
                self.builds += 1
                self.build_seconds += nc.build_seconds
                if self.directory is not None:
                    _save(self.directory, nc)
            self._store[key] = nc
        return nc

    def scaled(self, p: SafeSetParams) -> Covering:
        """The SI covering for ``p``: key, lookup (build on a miss), O(n) scaling.

        D, a [m] are the normalised ones times d_b = w^2 / (2 a_max); V, b [m/s] times w.
        Every ellipse is inside the real edges of S(p) because the key rounds S down.
        """
        key, db, w = _key_scales(p, self.n)
        nc = self._store.get(key)
        if nc is None:
            nc = self._get(key)
        # _scale inlined: one function call is ~3 % of the budget.
        da = nc.da * db  # (2, n): D, a [m]
        vb = nc.vb * w  # (2, n): V, b [m/s]
        da.setflags(write=False)
        vb.setflags(write=False)
        return Covering(da[0], vb[0], da[1], vb[1], key)


# --------------------------------------------------------------------------- disk store

#: Bump when the construction changes: older files are then ignored.
STORE_VERSION = 1
#: A stored covering of 1000 ellipses is ~40 kB; anything far larger is not one of ours.
_MAX_STORE_BYTES = 1 << 20


def default_cache_dir() -> Path | None:
    """Where built coverings are kept between runs: $ISOCERT_CACHE_DIR, else
    $XDG_CACHE_HOME/isocert/coverings (~/.cache/...). ISOCERT_CACHE_DIR=off disables it."""
    env = os.environ.get("ISOCERT_CACHE_DIR")
    if env is not None:
        return None if env.lower() in ("", "off", "none", "0") else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "isocert" / "coverings"


def _file(directory: Path, key: Key) -> Path:
    name = "-".join(str(k) for k in key)
    return directory / f"v{STORE_VERSION}" / f"{name}.npz"


def _load(directory: Path, key: Key) -> NormalisedCovering | None:
    """A stored covering, re-verified against the real edges of its shape; None if absent,
    unreadable or failing the check (then it is rebuilt: a cache is never trusted blindly)."""
    path = _file(directory, key)
    try:
        if not path.is_file() or path.stat().st_size > _MAX_STORE_BYTES:
            return None
        with np.load(path, allow_pickle=False) as z:
            D, V, a, b = (np.array(z[k], dtype=np.float64) for k in ("D", "V", "a", "b"))
            coverage_ = float(z["coverage"])
    except Exception:  # empty, truncated or foreign file: rebuild, never fail
        # (np.load raises EOFError on an empty file, zipfile.BadZipFile on a truncated one,
        # zlib.error, OSError, KeyError, ValueError...; EOFError would reach click as "Aborted!")
        return None
    if not math.isfinite(coverage_):
        return None
    if not (D.shape == V.shape == a.shape == b.shape == (key[0],)):
        return None
    if not all(np.all(np.isfinite(x)) for x in (D, V, a, b)) or np.any(a <= 0) or np.any(b <= 0):
        return None
    if _exact_outside(_geom(Shape.from_key(key)), D, V, a, b):
        return None
    return NormalisedCovering(
        D=_readonly(D), V=_readonly(V), a=_readonly(a), b=_readonly(b),
        key=key, coverage=coverage_, build_seconds=0.0,
    )  # fmt: skip


def _save(directory: Path, nc: NormalisedCovering) -> None:
    """Write atomically; a cache that cannot be written is skipped, never an error."""
    path = _file(directory, nc.key)
    try:
        with atomic_open(path, "wb") as fh:
            np.savez(fh, D=nc.D, V=nc.V, a=nc.a, b=nc.b, coverage=nc.coverage)
    except OSError:
        return


# --------------------------------------------------------------------------- quality measures


def coverage(cov: Covering, p: SafeSetParams, columns: int = 2000) -> float:
    """area(union of ellipses ∩ domain) / area(S), exact in v, midpoint rule in d."""
    covered, total = _interval_union_area(cov.D, cov.V, cov.a, cov.b, p, columns)
    return covered / total


def outside_points(cov: Covering, p: SafeSetParams, samples: int = 4096) -> int:
    """Count of ellipse boundary samples (``samples`` per ellipse) outside the REAL edges of
    S(p) (d < 0 or v < -B(d)). Overhanging d_max or v_up is allowed. Must be 0."""
    d, v = _boundary_points(cov.D, cov.V, cov.a, cov.b, samples)
    return int(np.count_nonzero(_outside_real_edges(d, v, p)))


def barrier(cov: Covering, d: ArrayLike, v: ArrayLike) -> FloatArray:
    """h = sum_i max(0, 1 - (d-D_i)^2/a_i^2 - (v-V_i)^2/b_i^2) (eq. 22), dimensionless.

    d [m] and v [m/s] broadcast to a common shape; h has that shape.

    Raises:
        ModelError: d or v contain NaN or inf.
    """
    dd, vv = np.broadcast_arrays(np.asarray(d, dtype=np.float64), np.asarray(v, dtype=np.float64))
    if not (np.all(np.isfinite(dd)) and np.all(np.isfinite(vv))):
        raise ModelError("barrier: the states (d, v) contain NaN or inf")
    flat_d, flat_v = dd.ravel(), vv.ravel()
    out = np.empty(flat_d.shape[0])
    ia, ib = 1.0 / cov.a, 1.0 / cov.b
    chunk = 8192
    for s in range(0, flat_d.shape[0], chunk):
        x = (flat_d[s : s + chunk, None] - cov.D[None, :]) * ia[None, :]
        y = (flat_v[s : s + chunk, None] - cov.V[None, :]) * ib[None, :]
        out[s : s + chunk] = np.maximum(0.0, 1.0 - x * x - y * y).sum(axis=1)
    return out.reshape(dd.shape)
