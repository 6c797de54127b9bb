"""The state sampler of the ZCBF-feasibility certificate (``isocert.jobs.certify``, items 1
and 3 of docs/method.md section 8; the sampling rule is in that module's docstring).

``_Sampler`` draws, per configuration and pair, a direction u_s, a point near the boundary of
the pair's scaled covering, realises it as a human point and evaluates the ZCBF rows the
filter would enforce there (one row in closed form, several by an LP, SciPy HiGHS). Seeded.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog

from isocert.errors import ModelError
from isocert.jobs.certify_results import CertifySettings, StateSamples
from isocert.model.build import Cell
from isocert.safety.covering import Covering, Key, params_key
from isocert.safety.filter import SafetyFilter
from isocert.safety.safeset import SafeSetParams, braking_bound
from isocert.safety.zcbf import PairGeometry, barrier_terms, cbf_rows

FloatArray = NDArray[np.float64]

#: Where the regions not under test are put [m]: beyond every d_max, so their pairs are idle.
FAR_M = 1.0e3
#: Draws of a boundary point per state before the state is skipped.
DRAWS = 16


class _Sampler:
    """Draws and evaluates the states of one certificate (accumulates rows of StateSamples)."""

    def __init__(
        self,
        cell: Cell,
        safety: SafetyFilter,
        settings: CertifySettings,
        rng: np.random.Generator,
    ) -> None:
        self.cell, self.safety, self.s, self.rng = cell, safety, settings, rng
        self.frame_ids = tuple(c.frame_id for c in cell.control_points)
        self.R = len(cell.regions)
        self.gammas = np.array(settings.gammas)
        self.keys: dict[Key, tuple[int, SafeSetParams]] = {}
        self.skipped = np.zeros(len(safety.pairs.radius), dtype=int)
        self.rows: dict[str, list[Any]] = {k: [] for k in StateSamples.__dataclass_fields__}

    def configuration(self, c: int, q: FloatArray, qdot: FloatArray) -> None:
        kin = self.cell.robot.point_kinematics(q, qdot, self.frame_ids)
        lb, ub = self.safety.boxes(q, qdot)
        pr = self.safety.pairs
        for p in range(len(pr.radius)):
            for _ in range(self.s.samples):
                self._state(c, p, kin, qdot, lb, ub)

    def _humans(self, r: int, x_h: FloatArray, v_h: FloatArray) -> tuple[FloatArray, FloatArray]:
        pos = np.full((self.R, 3), FAR_M)
        vel = np.zeros((self.R, 3))
        pos[r], vel[r] = x_h, v_h
        return pos, vel

    def _covering(
        self, p: int, v_max: float, a_max: float, *, record: bool = True
    ) -> tuple[SafeSetParams, Covering]:
        """The pair's safe set and scaled covering; ``record`` counts it among those used."""
        params = self.safety.safe_set(p, v_max, a_max)
        if record:
            key = params_key(params, self.safety.cache.n)
            count, first = self.keys.get(key, (0, params))
            self.keys[key] = (count + 1, first)
        return params, self.safety.cache.scaled(params)

    def _state(
        self, c: int, p: int, kin: Any, qdot: FloatArray, lb: FloatArray, ub: FloatArray
    ) -> None:
        rng, pr = self.rng, self.safety.pairs
        ci, r = int(pr.point_index[p]), int(pr.region_index[p])
        x_e, v_e = kin.position[ci], kin.velocity[ci]
        u = rng.normal(size=3)
        u /= max(float(np.linalg.norm(u)), 1e-12)
        # The bounds depend on u_s and qdot only: place the point 1 m away to read them.
        pos, vel = self._humans(r, x_e - u, v_e)
        _, _, _, v_max, a_max = self.safety.pair_bounds(kin, qdot, pos, vel)
        params, cov = self._covering(p, float(v_max[p]), float(a_max[p]), record=False)
        d_top = min(params.d_max, self.s.max_distance_m)
        picked = _boundary_state(cov, d_top, params.v_up, self.s.scales, rng)
        if picked is None:  # no arc of the union's boundary inside 0 < d <= d_top
            self.skipped[p] += 1
            return
        d, v, scale = picked
        tangent = np.cross(u, rng.normal(size=3))
        tangent *= rng.uniform(0.0, self.s.tangential_speed_m_s) / max(
            float(np.linalg.norm(tangent)), 1e-12
        )
        x_h = x_e - (d + float(pr.radius[p])) * u
        v_h = v_e - (v * u + tangent)
        pos, vel = self._humans(r, x_h, v_h)
        geo, uJ, u_drift, v_max, a_max = self.safety.pair_bounds(kin, qdot, pos, vel)
        mine = np.flatnonzero(pr.region_index == r)  # the pairs of this region, p among them
        D, V, A, B = (np.empty((mine.size, cov.n)) for _ in range(4))
        d_max, v_up = np.empty(mine.size), np.empty(mine.size)
        for k, pk in enumerate(mine):
            pk_params, pk_cov = self._covering(int(pk), float(v_max[pk]), float(a_max[pk]))
            D[k], V[k], A[k], B[k] = pk_cov.D, pk_cov.V, pk_cov.a, pk_cov.b
            d_max[k], v_up[k] = pk_params.d_max, pk_params.v_up
        terms = barrier_terms(geo.d[mine], geo.v[mine], D, V, A, B)
        own = int(np.flatnonzero(mine == p)[0])
        sub = _subset(geo, mine)
        # One acceleration of the region, along the own pair's u_s with the sign of its w_v
        # (that lowers its beta: the worst case for its row); the other rows see its component.
        a_h = float(np.sign(terms.w_v[own])) * self.s.human_acceleration_m_s2 * sub.u_s[own]
        u_a_h = sub.u_s @ a_h
        rows = cbf_rows(sub, terms, uJ[mine], u_drift[mine], u_a_h, 0.0)
        required = rows.lower[:, None] - self.gammas[None, :] * rows.h[:, None]  # (k, G)
        achievable = np.maximum(rows.phi * lb, rows.phi * ub).sum(axis=1)  # (k,)
        margin = achievable[own] - required[own]
        # As the filter: no row for a pair separating faster than its v_up (not in contact).
        beyond = (sub.v > v_up) & (sub.d > 0.0) & ~sub.degenerate
        active = (sub.d <= d_max) & ~beyond
        touching = active & (sub.d <= 0.0) & ~sub.degenerate
        hazard = active & (sub.degenerate | touching | (~terms.inside & (sub.v < 0.0)))
        used = active & terms.inside & ~hazard & ~touching
        enforced = not bool(beyond[own])
        used[own] = enforced
        fallback = bool(np.any(hazard))
        if fallback:
            joint = np.zeros_like(margin)
        elif not enforced:
            joint = margin
        elif used.sum() > 1:
            joint = np.array(
                [
                    _lp_margin(rows.phi[used], required[used, g], lb, ub)
                    for g in range(self.gammas.shape[0])
                ]
            )
        else:
            joint = margin
        out = self.rows
        for name, value in (
            ("config", c), ("pair", p), ("d", sub.d[own]), ("v_rel", sub.v[own]),
            ("h", terms.h[own]), ("scale", scale), ("v_max", v_max[p]), ("a_max", a_max[p]),
            ("human_position", x_h), ("human_velocity", v_h), ("u_a_h", u_a_h[own]),
            ("achievable", achievable[own]), ("required", required[own]), ("margin", margin),
            ("rows", int(used.sum())), ("joint_margin", joint), ("fallback", fallback),
            ("enforced", enforced),
            ("edge", _nearest_edge(float(sub.d[own]), float(sub.v[own]), params)),
        ):  # fmt: skip
            out[name].append(value)

    def states(self) -> StateSamples:
        G_ = len(self.gammas)
        empty_shapes: dict[str, tuple[int, ...]] = {
            "human_position": (0, 3),
            "human_velocity": (0, 3),
            "required": (0, G_),
            "margin": (0, G_),
            "joint_margin": (0, G_),
        }
        kinds = {
            "config": np.intp,
            "pair": np.intp,
            "rows": np.intp,
            "edge": np.intp,
            "fallback": np.bool_,
            "enforced": np.bool_,
        }
        arrays: dict[str, NDArray[Any]] = {}
        for name, values in self.rows.items():
            dtype = kinds.get(name, np.float64)
            if values:
                arrays[name] = np.array(values, dtype=dtype)
            else:
                arrays[name] = np.zeros(empty_shapes.get(name, (0,)), dtype=dtype)
        return StateSamples(**arrays)


def _nearest_edge(d: float, v: float, p: SafeSetParams) -> int:
    """Index into EDGES of the edge of S nearest (d, v), in normalised units."""
    db, w = p.d_brake, p.v_norm
    bound = float(braking_bound(np.array([max(d, 0.0)]), p)[0])
    gaps = (d / db, (v + bound) / w, (p.v_up - v) / w, (p.d_max - d) / db)
    return int(np.argmin(gaps))


def _subset(geo: PairGeometry, idx: NDArray[np.intp]) -> PairGeometry:
    return PairGeometry(
        geo.d[idx], geo.v[idx], geo.rho[idx], geo.u_s[idx], geo.dv[idx], geo.degenerate[idx]
    )


def _boundary_state(
    cov: Covering,
    d_top: float,
    v_up: float,
    scales: tuple[float, float],
    rng: np.random.Generator,
) -> tuple[float, float, float] | None:
    """(d, v, scale): a point near the union's boundary, with 0 < d <= d_top [m] and
    v <= v_up [m/s] (the filter enforces no row above v_up: such draws are redrawn).

    A distance is drawn uniformly over the covering's extent (up to d_top); on that column the
    union's lowest (approaching side) or highest point, with equal odds, lies on some ellipse
    i; the point is moved toward i's centre by a factor ``scale`` drawn from ``scales``. None
    when no draw lands inside 0 < d <= d_top."""
    lo = max(float(np.min(cov.D - cov.a)), 0.0)
    hi = min(float(np.max(cov.D + cov.a)), d_top)
    if not hi > lo:
        return None
    for _ in range(DRAWS):
        d = float(rng.uniform(lo, hi))
        x = (d - cov.D) / cov.a
        member = np.abs(x) < 1.0
        lower = bool(rng.random() < 0.5)
        scale = float(rng.uniform(scales[0], scales[1]))
        if not member.any():
            continue
        half = np.where(member, cov.b * np.sqrt(np.maximum(1.0 - x * x, 0.0)), 0.0)
        if lower:
            i = int(np.argmin(np.where(member, cov.V - half, np.inf)))
            v_edge = float(cov.V[i] - half[i])
        else:
            i = int(np.argmax(np.where(member, cov.V + half, -np.inf)))
            v_edge = float(cov.V[i] + half[i])
        d_s = float(cov.D[i] + scale * (d - cov.D[i]))
        v_s = float(cov.V[i] + scale * (v_edge - cov.V[i]))
        if 0.0 < d_s <= d_top and v_s <= v_up:
            return d_s, v_s, scale
    return None


def _lp_margin(phi: FloatArray, required: FloatArray, lb: FloatArray, ub: FloatArray) -> float:
    """max_{lb <= x <= ub} min_k (phi_k x - required_k) [1/s], by an LP (SciPy HiGHS)."""
    m, n = phi.shape
    cost = np.zeros(n + 1)
    cost[-1] = -1.0  # maximise t
    A = np.hstack([-phi, np.ones((m, 1))])  # t - phi_k x <= -required_k
    bounds = [(float(lo), float(up)) for lo, up in zip(lb, ub, strict=True)] + [(None, None)]
    sol = linprog(cost, A_ub=A, b_ub=-required, bounds=bounds, method="highs")
    if sol.status != 0 or not np.isfinite(sol.fun):
        raise ModelError(f"certify: the feasibility LP failed ({sol.message}); rows {m}, n {n}")
    return float(-sol.fun)
