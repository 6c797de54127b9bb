"""The named stages of one filter step (``SafetyFilter.step``), as pure functions on arrays.

``SafetyFilter.step_reference`` runs them in order; the compiled hot path
(``isocert.safety.fastpath``) replaces them kernel by kernel:

=========  ==========================================================  ==================
stage      what (docs/method.md, paper eqs.)                           compiled in
=========  ==========================================================  ==================
bounds     boxes; d, v, u_s (7-9); v_max, a_max along u_s (12, 13)     ``pairs_kernel``
sets       each pair's safe set S (section 4) and d_max, v_up          ``pairs_kernel``
rows       covering scaled to SI, barrier h (22), ZCBF rows (28, 29)   ``rows_kernel``
classify   active / beyond v_up / contact / hazard; the row bounds     ``rows_kernel``
solve      the QP (30), relaxed on infeasibility                       DAQP
guard      the box clip and the one-step look-ahead out of S           ``finish_kernel``
=========  ==========================================================  ==================

With DAQP, the compiled kernels and the solve run in one call (``faststep.step_kernel``).

Broad phase of the rows stage: a pair whose state (d, v) lies beyond the extent of its
covering (d past every D_i + a_i, or v outside every [V_i - b_i, V_i + b_i]) is inside no
ellipse, so its h and the weights are 0 whatever the ellipses: the m ellipses are not
evaluated. The result is identical to evaluating them (tests/test_fastpath.py checks it on
random states); the cost grows with the pairs near the person.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from isocert.safety.safeset import SafeSetParams
from isocert.safety.zcbf import BarrierTerms, PairGeometry, barrier_terms, relative_acceleration

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Relative slack of the broad phase's extent test (far beyond any rounding of D + a).
EXTENT_SLACK = 1e-9


class Classes(NamedTuple):
    """Stage "classify" per pair (P,) bool: within d_max, separating faster than v_up (no
    row), enforced, in contact, in contact and separating, a hazard (brake)."""

    active: BoolArray
    beyond: BoolArray
    enforced: BoolArray
    touching: BoolArray
    separating: BoolArray
    hazard: BoolArray


def barrier_near(
    d: FloatArray, v: FloatArray, D: FloatArray, V: FloatArray, a: FloatArray, b: FloatArray
) -> BarrierTerms:
    """``zcbf.barrier_terms`` (d, v (P,); ellipses (P, m) SI) with the broad phase of the
    module doc: rows whose state is beyond their covering's extent get h = 0 and zero
    weights without touching their m ellipses."""
    slack_v = EXTENT_SLACK * (1.0 + np.abs(V).max(axis=1) + b.max(axis=1))
    near = (
        (d <= (D + a).max(axis=1) * (1.0 + EXTENT_SLACK))
        & (v >= (V - b).min(axis=1) - slack_v)
        & (v <= (V + b).max(axis=1) + slack_v)
    )
    if near.all():
        return barrier_terms(d, v, D, V, a, b)
    P = d.shape[0]
    h, w_d, w_v = np.zeros(P), np.zeros(P), np.zeros(P)
    if near.any():
        sub = barrier_terms(d[near], v[near], D[near], V[near], a[near], b[near])
        h[near], w_d[near], w_v[near] = sub.h, sub.w_d, sub.w_v
    return BarrierTerms(h, w_d, w_v, h > 0.0)


def classify(geo: PairGeometry, d_max: FloatArray, v_up: FloatArray, inside: BoolArray) -> Classes:
    """Stage "classify" (module ``isocert.safety.filter`` doc): a pair is active within
    d_max; separating faster than its artificial edge v_up (not in contact) it gets no row;
    in contact and separating it gets the "never push again" row; approaching in contact,
    with coincident centres, or outside the covering while approaching, it is a hazard."""
    active = geo.d <= d_max
    beyond = active & (geo.v > v_up) & (geo.d > 0.0) & ~geo.degenerate
    enforced = active & ~beyond
    touching = active & (geo.d <= 0.0) & ~geo.degenerate
    separating = touching & (geo.v >= 0.0)
    hazard = enforced & (
        (touching & ~separating) | geo.degenerate | (~inside & (geo.v < 0.0) & ~touching)
    )
    return Classes(active, beyond, enforced, touching, separating, hazard)


def hazard_reason(geo: PairGeometry, p: int) -> str:
    """Why pair p is braked for (the ``FilterResult.fallback_reason`` of a hazard)."""
    if geo.degenerate[p]:
        return "coincident centres"
    if geo.d[p] <= 0.0:
        return "contact"
    return "outside the covering while approaching"


def predicted_exit(
    geo: PairGeometry,
    uJ: FloatArray,
    u_drift: FloatArray,
    u_a_h: FloatArray,
    qddot: FloatArray,
    sets: list[SafeSetParams],
    active: BoolArray,
    dt: float,
) -> int:
    """Stage "guard": the first active pair whose state one step ahead under ``qddot``
    leaves the true S (v < -B(d), or contact faster than v_PFL), or -1.

    The ZCBF guarantee is continuous-time; at 2 ms steps next to the person (braking
    distances of 2-4 cm) one step can cross the braking curve. This look-ahead turns that
    step into maximum braking instead (semi-implicit Euler, as the plant)."""
    accel = relative_acceleration(geo, uJ @ qddot + u_drift, u_a_h)
    v_next = geo.v + accel * dt
    d_next = geo.d + v_next * dt
    for p in np.flatnonzero(active):
        if v_next[p] < -braking_bound_at(sets[p], float(d_next[p])):
            return int(p)
    return -1


def braking_bound_at(p: SafeSetParams, d: float) -> float:
    """B(d) of ``isocert.safety.safeset.braking_bound`` for one distance, in plain floats."""
    d = max(d, 0.0)
    if p.braking == "paper":
        c = p.v_star + math.sqrt(2.0 * p.a_max * d)
    else:
        c = math.sqrt(p.v_star * p.v_star + 2.0 * p.a_max * d)
    return max(p.v_pfl, min(p.v_cap, c))


class StepArrays(NamedTuple):
    """What every ``FilterResult`` of a step with pairs shares (per pair (P,)). A NamedTuple:
    built every step (0.4 us against a frozen dataclass's 2-3 us)."""

    d: FloatArray
    v_rel: FloatArray
    h: FloatArray
    v_max: FloatArray
    a_max: FloatArray
    active: BoolArray
    inside: BoolArray
    outside_covering: bool
    a_max_clipped: bool
