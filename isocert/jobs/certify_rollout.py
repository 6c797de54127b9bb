"""The forward run of the fallback brake from one sampled state (``brake_rollout``).

Part of the closed-loop certificate: ``isocert.jobs.certify_brake``'s docstring states the
rule of the forward run (control period dt of the cell, the filter's brake command held for
one period, one period of measurement delay, contact found within a period) and the proof
that the worst admissible person, w*(t) = min(V_H, w_0 + A_H t) straight at the robot point,
bounds every other. Units SI.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from isocert.model.build import Cell
from isocert.safety.filter import SafetyFilter
from isocert.safety.safeset import SafeSetParams

FloatArray = NDArray[np.float64]

#: Where the regions not under test are put [m]: beyond every d_max, so their pairs are idle.
FAR_M = 1.0e3
#: Robot at rest: every joint speed below this [rad/s].
REST_RAD_S = 1e-6
#: Numerical tolerance on the braking-curve check [m/s] (round-off of states drawn on it).
EDGE_TOL = 1e-9


@dataclass(frozen=True)
class BrakeState:
    """One sampled state (SI): configuration index, pair, q (n,), qdot (n,), the person's
    point (3,) m and closing speed w_0 m/s (heading straight at the robot point)."""

    config: int
    pair: int
    q: FloatArray
    qdot: FloatArray
    human_position: FloatArray
    closing_speed: float
    d: float
    v_rel: float
    edge: str  # "braking" or "contact": the real edge the state was drawn at
    gap_m: float  # distance to that edge along d


@dataclass(frozen=True)
class Rollout:
    """Result of one forward run of the brake (``brake_rollout``).

    ``certified`` follows the criterion of the run; ``left_safe_set`` says whether the state
    crossed the braking curve on the way (``first_exit``: that step's description)."""

    certified: bool
    reason: str
    steps: int
    min_margin_m_s: float  # min over the run of v_rel + B(d) (>= 0 inside S), m/s
    end_d_m: float
    end_v_rel_m_s: float
    left_safe_set: bool
    contact_speed_m_s: float | None  # closing speed at the first contact, if any


Criterion = Literal["contact", "safe_set"]


def brake_rollout(
    safety: SafetyFilter,
    cell: Cell,
    pair: int,
    q0: FloatArray,
    qdot0: FloatArray,
    x_h0: FloatArray,
    w0: float,
    speed: float,
    accel: float,
    *,
    horizon_s: float = 1.0,
    criterion: Criterion = "contact",
) -> Rollout:
    """Run the fallback brake forward from one state against the worst person (module
    docstring): closing speed w(t) = min(speed, w0 + accel t) along u_s. Units SI.

    criterion ``contact``: certified when no contact happens faster than v_PFL before the
    pair separates beyond d_max (or the robot rests, separating); ``safe_set``: in addition
    the state never crosses the braking curve v = -B(d)."""
    pr = safety.pairs
    ci, r = int(pr.point_index[pair]), int(pr.region_index[pair])
    frame_ids = tuple(c.frame_id for c in cell.control_points)
    dt = safety.settings.dt  # = controller.dt (RunPlan checks it)
    R = len(cell.regions)
    q, qdot = np.array(q0, dtype=float), np.array(qdot0, dtype=float)
    x_h = np.array(x_h0, dtype=float)
    x_seen = x_h.copy()  # the person as the controller measured it one period ago
    w = min(float(w0), speed)
    radius = float(pr.true_radius[pair])
    v_pfl = float(pr.v_pfl[pair])
    pos, vel = np.full((R, 3), FAR_M), np.zeros((R, 3))
    worst = math.inf
    exit_text = ""
    steps = math.ceil(horizon_s / dt)
    d = v = 0.0
    v_prev = d_prev = 0.0  # v_rel, d at the previous period boundary (k = 0: the state's)
    touched = -math.inf  # fastest closing speed while in contact so far [m/s]

    def done(ok: bool, reason: str, k: int, contact: float | None = None) -> Rollout:
        left = bool(exit_text)
        if criterion == "safe_set" and left and ok:
            ok, reason = False, exit_text
        elif left:
            reason += f" (left S on the way: {exit_text})"
        return Rollout(ok, reason, k, worst, d, v, left, contact)

    for k in range(steps + 1):
        kin = cell.robot.point_kinematics(q, qdot, frame_ids)
        x_e, v_e = kin.position[ci], kin.velocity[ci]
        dx = x_e - x_h
        rho = float(np.linalg.norm(dx))
        if rho < 1e-9:
            d, v = -radius, 0.0
            return done(False, "coincident centres", k)
        u = dx / rho
        d = rho - radius
        v = float(u @ v_e) - w
        pos[r], vel[r] = x_h, w * u
        _, uJ, _, v_max, a_max = safety.pair_bounds(kin, qdot, pos, vel, true_radius=True)
        params = safety.safe_set(pair, float(v_max[pair]), float(a_max[pair]))
        bound = _bound(params, d)
        worst = min(worst, v + bound)
        if k == 0:
            v_prev, d_prev = v, d
        if d > 0.0 and v_prev < 0.0 < v:
            # v_rel turned within the period: the pair may have grazed between the two ends
            # (d is a parabola there, v_rel nearly linear); its lowest point decides.
            a_rel = (v - v_prev) / dt
            d_low = d_prev - 0.5 * v_prev * v_prev / a_rel
            if d_low <= 0.0:
                d = d_low
        if d <= 0.0:
            # In contact during the last period, where v_rel is nearly linear in time: its
            # closing speed is at most the larger of the period's two ends. The run goes on
            # through the (worst person's) contact: a later contact of any admissible person
            # happens where this one's d <= 0, no faster than this one's closing speed then.
            closing = max(-v, -v_prev)
            touched = max(touched, closing)
            if closing > v_pfl:
                cause = _cause(safety, q, qdot, uJ[pair], float(u @ v_e), w, speed, v_pfl)
                text = f"contact at {closing:.3f} m/s > v_PFL {v_pfl:.3f} m/s{cause}"
                return done(False, text, k, touched)
        v_prev, d_prev = v, d
        if v < -bound - EDGE_TOL and not exit_text:
            exit_text = (
                f"crosses the braking curve at step {k}, d = {1000 * d:.2f} mm, v_rel = "
                f"{v:.3f} m/s < -B(d) = {-bound:.3f} m/s"
                + _cause(safety, q, qdot, uJ[pair], float(u @ v_e), w, speed, v_pfl)
            )
        contact = None if touched < 0.0 else touched
        note = "" if contact is None else f"touched at <= {max(touched, 0.0):.3f} m/s, then "
        if v >= 0.0 and d > params.d_max:
            return done(True, f"{note}separated beyond d_max", k, contact)
        if v >= 0.0 and d > 0.0 and float(np.max(np.abs(qdot))) < REST_RAD_S:
            return done(True, f"{note}robot at rest, separating", k, contact)
        if k == steps:
            break
        # The brake of the filter, on the direction measured one period ago.
        seen = x_e - x_seen
        n_seen = float(np.linalg.norm(seen))
        u_seen = seen / n_seen if n_seen > 1e-9 else u
        direction = u_seen @ kin.jacobian[ci]
        lb, ub = safety.boxes(q, qdot)
        qddot = np.where(direction > 0.0, ub, lb)
        x_seen = x_h.copy()
        q = q + qdot * dt + 0.5 * qddot * dt * dt
        qdot = qdot + qddot * dt
        w_next = min(speed, w + accel * dt)
        x_h = x_h + u * (0.5 * (w + w_next) * dt)
        w = w_next
    contact = None if touched < 0.0 else touched
    return done(
        False, f"horizon {horizon_s:g} s reached with the pair still active", steps, contact
    )


def _cause(
    safety: SafetyFilter,
    q: FloatArray,
    qdot: FloatArray,
    uJ: FloatArray,
    retreat: float,
    w: float,
    speed: float,
    v_pfl: float,
) -> str:
    """Why the brake lost: which limit holds the robot back (a readable suffix)."""
    v_max = float(np.abs(uJ) @ safety.qdot_max)
    at_limit = np.flatnonzero(
        ((uJ > 0.0) & (q >= safety.q_upper - 1e-6)) | ((uJ < 0.0) & (q <= safety.q_lower + 1e-6))
    )
    if at_limit.size:
        return f": joint position limit (joint {int(at_limit[0])})"
    if v_max < 0.05:
        return f": near-singular along u_s (v_max {v_max:.3f} m/s)"
    if speed > v_max + v_pfl:
        return (
            f": the person ({speed:.2f} m/s) is faster than the robot can retreat "
            f"(v_max {v_max:.2f} m/s + v_PFL)"
        )
    if w > retreat + v_pfl:
        return f": the robot retreats at {retreat:.2f} m/s, the person closes at {w:.2f} m/s"
    return ": the person's acceleration outruns the braking curve"


def _bound(p: SafeSetParams, d: float) -> float:
    """B(d) [m/s] for one distance (``isocert.safety.safeset.braking_bound``)."""
    d = max(d, 0.0)
    if p.braking == "paper":
        c = p.v_star + math.sqrt(2.0 * p.a_max * d)
    else:
        c = math.sqrt(p.v_star * p.v_star + 2.0 * p.a_max * d)
    return max(p.v_pfl, min(p.v_cap, c))
