"""The fallback's maximum braking over every pair at risk (docs/method.md section 6).

Pure NumPy, no state: ``isocert.safety.filter.SafetyFilter`` calls it on both hot paths
whenever it falls back (outside the covering while approaching, contact while approaching,
after an infeasible step, a step predicted to leave S). Units: rad, s, m.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Brake fallback: a pair at surface distance d gets the weight 1 / (max(d, 0) + BRAKE_D0_M)
#: in the combined braking direction (contact: 1 / BRAKE_D0_M), so the nearest pairs lead.
BRAKE_D0_M = 0.01
#: A joint whose combined braking gradient is below this fraction of the largest one does
#: not help any pair at risk: it is braked to rest instead of driven to a box corner.
BRAKE_DEADBAND = 1e-3


def brake_acceleration(
    uJ: FloatArray,
    d: FloatArray,
    at_risk: NDArray[np.bool_],
    qdot: FloatArray,
    lb: FloatArray,
    ub: FloatArray,
    dt: float,
) -> FloatArray:
    """The fallback's joint accelerations [rad/s^2] (n,): maximum braking within the boxes
    lb <= qddot <= ub along the combined direction g = sum_p w_p (u_s^T J)_p over the pairs
    at risk (``at_risk`` (P,)), w_p = 1 / (max(d_p, 0) + BRAKE_D0_M); ``uJ`` (P, n), ``d``
    (P,) m, ``qdot`` (n,) rad/s.

    Joint j goes to ub_j where g_j > 0 and to lb_j where g_j < 0: for one pair this is the
    paper's maximum braking along u_s (the largest relative acceleration away from the
    person); with several it maximises the weighted sum of their relative accelerations,
    instead of braking for one pair by driving another into the person. A joint with
    |g_j| <= BRAKE_DEADBAND max|g| (no pair at risk depends on it, e.g. a sphere near the
    joint's axis, |u_s^T J| ~ 0) is braked to rest, -qdot_j / dt within its box, not slammed
    to a corner by the sign of rounding noise."""
    w = np.where(at_risk, 1.0 / (np.maximum(d, 0.0) + BRAKE_D0_M), 0.0)
    g = w @ uJ
    scale = float(np.max(np.abs(g))) if g.size else 0.0
    rest = np.minimum(np.maximum(-qdot / dt, lb), ub)
    if not scale > 0.0:
        return rest
    corner = np.where(g > 0.0, ub, lb)
    return np.where(np.abs(g) > BRAKE_DEADBAND * scale, corner, rest)
