"""The run check "outside S" (``safe_set_violations``, re-exported by ``checks``): each
pair over every step of a run, as arrays.

``checks.safe_set_violations`` asks, per step k and pair p, whether the true state
(d, v_rel) lies in the safe set built from that step's true bounds v_max, a_max
(``SafetyFilter.safe_set`` -> ``make_safe_set``, then ``safe_set_state``). Done step by step
that is one frozen dataclass and its validation per (k, p): ~4 us each, ~0.1 s for the five
runs of the paper cell. ``pair_states`` computes the same from the (T,) series at once: the
same floating-point operations in the same order, element by element (IEEE +, -, *, / and
sqrt are correctly rounded in NumPy as in Python; ``max``/``min`` are written as Python
evaluates them, first argument kept on ties, so even the sign of a zero agrees).

Fail closed: when any step's set would be refused by ``make_safe_set`` or
``SafeSetParams`` (a non-finite or out-of-range value), or a state is not finite, it returns
None and the caller runs the step-by-step reference, which raises the error that names the
value. Pure arithmetic, no file IO.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from isocert.safety.filter import FilterSettings, SafetyFilter
from isocert.safety.safeset import A_FLOOR, D_MAX_FACTOR, W_FLOOR, safe_set_state
from isocert.sim.loop import RunLog

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class PairStates(NamedTuple):
    """Per step (T,): within d_max (active), below the braking edge while active (outside),
    and the margin v_rel + B(max(d, 0)) [m/s] (every step, active or not)."""

    active: BoolArray
    outside: BoolArray
    margin_m_s: FloatArray


def _py_max(a: FloatArray, b: FloatArray | float) -> FloatArray:
    """Python's ``max(a, b)`` element by element: b only where b > a."""
    out: FloatArray = np.where(b > a, b, a)
    return out


def _py_min(a: FloatArray, b: FloatArray | float) -> FloatArray:
    """Python's ``min(a, b)`` element by element: b only where b < a."""
    out: FloatArray = np.where(b < a, b, a)
    return out


def _square(x: FloatArray) -> FloatArray:
    """``x ** 2`` with Python's float power, as ``safeset._cap_distance`` computes it."""
    return np.array([v**2 for v in x.tolist()], dtype=np.float64)


def _cap_distance(
    cap: FloatArray, v_pfl: float, v_star: float, a: FloatArray, paper: bool
) -> FloatArray:
    """``safeset._cap_distance`` per element (m)."""
    if paper:
        reach = _square(cap - v_star) / (2.0 * a)
    else:
        reach = (cap * cap - v_star * v_star) / (2.0 * a)
    out: FloatArray = np.where(cap <= v_pfl, 0.0, reach)
    return out


def pair_states(
    settings: FilterSettings,
    v_pfl: float,
    d: FloatArray,
    v_rel: FloatArray,
    v_max: FloatArray,
    a_max: FloatArray,
) -> PairStates | None:
    """``safe_set_state(d, v_rel, [safe_set_for(settings, v_pfl, v_max[k], a_max[k]) ...])``
    of one pair, all (T,) in m, m/s, m/s, m/s^2; None where the reference would raise
    (module doc), so that the caller runs it and reports the value it names."""
    d, v = np.asarray(d, dtype=np.float64), np.asarray(v_rel, dtype=np.float64)
    vm, am = np.asarray(v_max, dtype=np.float64), np.asarray(a_max, dtype=np.float64)
    T = d.shape[0]
    if d.shape != (T,) or v.shape != (T,) or vm.shape != (T,) or am.shape != (T,):
        return None
    s = settings
    v_pfl, v_star, v_h_max = float(v_pfl), float(s.v_star), float(s.v_h_max)
    paper = s.braking == "paper"
    if s.braking not in ("paper", "kinematic") or s.kind not in ("paper", "extended"):
        return None
    scalars = (v_pfl, v_star, v_h_max)
    if not all(np.isfinite(scalars)) or v_pfl < 0.0 or v_h_max < 0.0:
        return None
    if not 0.0 <= v_star <= v_pfl or (paper and v_star != 0.0):
        return None
    finite = np.isfinite
    if not (finite(d).all() and finite(v).all() and finite(vm).all() and finite(am).all()):
        return None
    if (vm < 0.0).any():
        return None
    # make_safe_set
    a = np.where(am < A_FLOOR, A_FLOOR, am)
    cap = vm + v_h_max if s.kind == "extended" else vm
    w = _py_max(_py_max(cap, v_pfl), W_FLOOR)
    if s.d_max is None:
        d_max = D_MAX_FACTOR * w * w / (2.0 * a)
    elif np.isfinite(s.d_max):
        d_cap = _cap_distance(cap, v_pfl, v_star, a, paper)
        d_max = np.where(s.d_max < d_cap, d_cap, float(s.d_max))
    else:
        return None
    v_up = w if s.v_up is None else np.full(T, float(s.v_up))
    # SafeSetParams.__post_init__ (every test it makes, each value alone)
    d_cap = _cap_distance(cap, v_pfl, v_star, a, paper)
    valid = finite(v_up) & finite(d_max) & (v_up > 0.0) & (d_max > 0.0) & (d_max >= d_cap)
    if not valid.all():
        return None
    # safe_set_state
    x = np.where(d > 0.0, d, 0.0)
    a2x = 2.0 * a * x
    c = v_star + np.sqrt(a2x) if paper else np.sqrt(v_star * v_star + a2x)
    b = _py_max(np.full(T, v_pfl), _py_min(cap, c))
    near = d <= d_max
    inside = near & (v >= -b)
    return PairStates(near, near & ~inside, v + b)


def safe_set_violations(
    log: RunLog, safety: SafetyFilter
) -> tuple[NDArray[np.bool_], FloatArray, NDArray[np.bool_]]:
    """Per (step, pair): outside S (bool), the margin v_rel + B(d) [m/s], active (bool).

    Each pair's steps at once (``safeset_runs.pair_states``: the numbers of
    ``safe_set_violations_by_step``, which runs instead when a value would be refused)."""
    T, P = log.d.shape
    outside = np.zeros((T, P), dtype=bool)
    margin = np.full((T, P), np.inf)
    active = np.zeros((T, P), dtype=bool)
    for p in range(P):
        state = pair_states(
            safety.settings, float(safety.pairs.v_pfl[p]), log.d[:, p], log.v_rel[:, p],
            log.v_max[:, p], log.a_max[:, p],
        )  # fmt: skip
        if state is None:  # fail closed: the reference raises the error that names the value
            return safe_set_violations_by_step(log, safety)
        active[:, p] = state.active
        outside[:, p] = state.outside
        margin[:, p] = np.where(state.active, state.margin_m_s, np.inf)
    return outside, margin, active


def safe_set_violations_by_step(
    log: RunLog, safety: SafetyFilter
) -> tuple[NDArray[np.bool_], FloatArray, NDArray[np.bool_]]:
    """``safe_set_violations`` one safe set per step and pair (the reference)."""
    T, P = log.d.shape
    outside = np.zeros((T, P), dtype=bool)
    margin = np.full((T, P), np.inf)
    active = np.zeros((T, P), dtype=bool)
    for p in range(P):  # one call per pair over every step: its sets differ step by step
        sets = [
            safety.safe_set(p, float(log.v_max[k, p]), float(log.a_max[k, p])) for k in range(T)
        ]
        state = safe_set_state(log.d[:, p], log.v_rel[:, p], sets)
        active[:, p] = state.active
        outside[:, p] = state.outside
        margin[:, p] = np.where(state.active, state.margin_m_s, np.inf)
    return outside, margin, active
