"""The bounds along u_s (paper eqs. 12, 13) and the safe set of a pair with a run's settings.

``bounds_along`` is the one implementation of eqs. 12-13 in NumPy, for P directions at once:

    v_max = |u_s^T J| . qdot_max                    (12)  [m/s]
    a_max = u_s^T Jdot qdot + |u_s^T J| . qddot_avail (13)  [m/s^2]

``qddot_avail`` is qddot_max as printed (``braking_accel = "paper"``), or per pair what the
velocity box leaves each joint in the braking direction (``"velocity_box"``,
``SafetyFilter._braking_room``). ``PairBounds`` is what ``SafetyFilter.pair_bounds`` returns;
a NamedTuple, so ``geo, uJ, u_drift, v_max, a_max = ...`` keeps working.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from isocert.safety.safeset import SafeSetParams, make_safe_set
from isocert.safety.zcbf import PairGeometry

if TYPE_CHECKING:
    from isocert.safety.filter import FilterSettings

FloatArray = NDArray[np.float64]


class PairBounds(NamedTuple):
    """Geometry and bounds of P pairs: ``geometry`` (eqs. 7-9), ``uJ`` = u_s^T J (P, n),
    ``u_drift`` = u_s . Jdot qdot (P,) m/s^2, ``v_max`` (P,) m/s, ``a_max`` (P,) m/s^2."""

    geometry: PairGeometry
    uJ: FloatArray
    u_drift: FloatArray
    v_max: FloatArray
    a_max: FloatArray


def bounds_along(
    u_s: FloatArray,
    jacobian: FloatArray,
    drift: FloatArray,
    qdot_max: FloatArray,
    qddot_avail: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(uJ (P, n), u_drift (P,), v_max (P,), a_max (P,)) of eqs. 12-13.

    Args:
        u_s: unit directions (P, 3) from the person to the robot point.
        jacobian: the robot points' translational Jacobians (P, 3, n) [m/rad].
        drift: Jdot qdot of the robot points (P, 3) [m/s^2].
        qdot_max: joint speed limits (n,) [rad/s].
        qddot_avail: joint accelerations credited to braking, (n,) for every pair or
            (P, n) per pair [rad/s^2].
    """
    uJ = np.einsum("pi,pij->pj", u_s, jacobian)  # (P, n)
    u_drift = np.einsum("pi,pi->p", u_s, drift)
    abs_uJ = np.abs(uJ)
    v_max = abs_uJ @ qdot_max
    if qddot_avail.ndim == 1:
        a_max = u_drift + abs_uJ @ qddot_avail
    else:
        a_max = u_drift + (abs_uJ * qddot_avail).sum(axis=1)
    return uJ, u_drift, v_max, a_max


def safe_set_for(
    settings: FilterSettings, v_pfl: float, v_max: float, a_max: float
) -> SafeSetParams:
    """The safe set S of one pair (eqs. 14-20) for v_PFL, v_max [m/s] and a_max [m/s^2] with
    the braking curve, kind, v*, v_h_max, v_up and d_max of ``settings``."""
    s = settings
    return make_safe_set(
        v_pfl,
        v_max,
        a_max,
        braking=s.braking,
        v_star=s.v_star,
        kind=s.kind,
        v_h_max=s.v_h_max,
        v_up=s.v_up,
        d_max=s.d_max,
    )
