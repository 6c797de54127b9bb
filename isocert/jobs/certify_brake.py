"""Closed-loop certificate: the QP where it is feasible, the fallback brake where it is not.

The robot runs the ZCBF QP where it is feasible and the maximum-braking fallback of
``isocert.safety.filter`` where it is not (docs/method.md section 10, "closed-loop certificate"; the
"backup set" idea of Gurriet, Ames et al.). Each sampled state is classified:

- ``qp_feasible``: inside the pair's covering, no fallback hazard, and at every gamma some
  qddot within the filter's boxes satisfies the ZCBF row against the worst human acceleration
  (sign that lowers beta, magnitude ``a_H``). The ZCBF then keeps h >= 0; the filter's
  one-step guard brakes where a step would still leave S, and such states are near the
  boundary of S, where the next class is sampled densely.
- ``brake_certified``: the fallback, run forward from the state on the full robot model,
  keeps every admissible person (below) from a contact faster than v_PFL (E > E_max), until
  the pair separates beyond d_max or the robot is at rest and separating; contact at
  |v_rel| <= v_PFL is allowed (S itself allows it), and the run goes on through it.
  Criterion ``safe_set`` (stricter, the literal reading of "stays in S") also refuses a
  state that crosses the braking curve v = -B(d) on the way, with B recomputed at every step
  from the configuration's v_max and a_max. It is not the default because S's braking curve knows
  neither the person's acceleration nor how a_max changes as the robot moves: from a state on
  that curve any a_h > 0 takes the state just outside it (measured: about 1 % of states at
  the paper cell's own motion bound), while the contact that follows stays far below v_PFL.
  The count of such exits is always reported (``left_safe_set``).
- ``uncertified``: neither; ``reason`` says why (the person closes faster than the robot can
  retreat, a joint position limit, a near-singular direction, the braking curve crossed by the
  person's acceleration, the horizon reached with the person still closing).

The forward run (``brake_rollout``, ``isocert.jobs.certify_rollout``): control period dt of the
cell; the brake command qddot_j = ub_j where (u_s^T J)_j > 0 else lb_j (the filter's
``_brake``) with the filter's merged boxes (acceleration, next-step velocity, braking room
before the position limits) is held for one period (exact zero-order-hold integration of q,
qdot); the Jacobian, drift and u_s are re-evaluated every period. **One control period of
delay**: the brake direction of period k is computed from the person's position measured at
period k - 1 (at k = 0 from the sampled state). The state is checked at every period boundary;
a contact inside a period is found from the two ends (d a parabola, v_rel linear within the
period: a graze where v_rel turns from closing to separating counts as contact), and its
closing speed is taken at the faster end of the period (conservative by up to a_rel dt).

Worst-case human motion (the proof, in the 1-D (d, v_rel) plane of the pair). Write
w(t) = u_s . v_h for the person's closing speed toward the robot point (u_s points from the
person to the robot) and r(t) = u_s . v_e for the robot point's speed away from the person.
Then v_rel = d(rho)/dt = r - w and d(t) = d_0 + int_0^t (r - w). Admissible persons have
|v_h| <= V_H and |a_h| <= A_H, so on the line w <= V_H and dw/dt <= A_H; by comparison,
w(t) <= w*(t) = min(V_H, w_0 + A_H t) for all t >= 0. For a given robot motion r(t) this gives
v_rel(t) >= r(t) - w*(t) = v*(t) and d(t) >= d*(t). The lower edge of S is -B(d) with B
non-decreasing in d, so v* >= -B(d*) implies v_rel >= -B(d); and a first contact of the real
person comes no earlier than d* = 0 and no faster than the worst person's, since at any d the
closing speed -v_rel <= -v*. So if the worst person neither touches faster than v_PFL nor
(criterion ``safe_set``) crosses the curve, no admissible person does. A tangential relative
velocity only adds the non-negative centripetal term (|dv|^2 - v^2)/rho to dv_rel/dt (eq.
20), so the worst person has none and heads straight at the robot point (velocity w* u_s).
Not covered by the proof, in 3-D: the line turns as the robot moves sideways (the turning of
u_s can add to w beyond A_H, and the robot's r(t) depends on the person through the brake
direction u_s). The rollout's person pursues the robot point at w*(t) (which may need more
lateral acceleration than A_H: conservative in speed); the tests run random other admissible
persons against it. The artificial edges v_up and d_max bound no hazard and are not checked.

Human states are drawn below v_up and inside S: per configuration of the nominal task and
pair, a direction u_s uniform on the sphere, a closing speed w_0 (a quarter exactly V_H, a
quarter uniform in [-V_H, V_H], half uniform in [-V_top, V_top], V_top the top of the
envelope search; only states with w_0 <= V_H count at the bound), so v_rel = r_0 - w_0; the
distance is the braking-curve (or contact-wall) distance d_e of that v_rel plus a gap: a
quarter on the edge (gap 0), the rest log-uniform in [1e-4, 1] x the set's normalising
distance d_b. Draws with v_rel above v_up, or
closing faster than the cap of B (outside S at every distance: the person outruns the robot's
own v_max, docs/method.md section 4) are redrawn and counted.

The certified envelope: the largest human speed bound V for which every sample admissible at
V (w_0 <= V) is certified, per region, found by bisection. It is monotone: the worst person
of a lower bound is pointwise slower (w* decreases with V), and fewer states are admissible.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from isocert.errors import CellError, ModelError
from isocert.jobs.certify_rollout import (
    FAR_M,
    BrakeState,
    Criterion,
    Rollout,
    brake_rollout,
)
from isocert.model.build import Cell
from isocert.safety.filter import SafetyFilter
from isocert.safety.safeset import SafeSetParams
from isocert.safety.zcbf import barrier_terms, cbf_rows, pair_geometry

__all__ = [
    "CLASSES",
    "FAR_M",
    "BrakeState",
    "Criterion",
    "HumanBound",
    "Rollout",
    "Sampled",
    "StateVerdict",
    "brake_rollout",
    "certified_speed",
    "classify",
    "draw_states",
    "human_bound",
    "qp_feasible",
    "rollout_check",
    "verdict_json",
]

FloatArray = NDArray[np.float64]
HumanBoundMode = Literal["cell", "motion"]

#: Classes of a sampled state.
CLASSES = ("qp_feasible", "brake_certified", "uncertified")
#: Redraws per state before it is given up (counted).
REDRAWS = 32


@dataclass(frozen=True)
class HumanBound:
    """Admissible human motion: |v_h| <= max_speed_m_s, |a_h| <= max_acceleration_m_s2."""

    max_speed_m_s: float
    max_acceleration_m_s2: float
    source: str

    def __post_init__(self) -> None:
        ok = all(
            math.isfinite(x) and x >= 0.0 for x in (self.max_speed_m_s, self.max_acceleration_m_s2)
        )
        if not ok:
            raise ModelError(
                f"human bound: speed {self.max_speed_m_s} m/s and acceleration "
                f"{self.max_acceleration_m_s2} m/s^2 must be finite and >= 0"
            )


def human_bound(cell: Cell, mode: HumanBoundMode = "cell") -> HumanBound:
    """The cell's ``human.max_speed`` / ``human.max_acceleration`` (mode ``cell``), or the
    largest speed and acceleration of any region in the cell's own motion over its horizon
    (mode ``motion``)."""
    h = cell.spec.human
    if mode == "cell":
        given = h.model_fields_set
        speed_src = (
            "human.max_speed of the cell"
            if "max_speed" in given
            else "ISO 13855 hand/arm approach speed (default)"
        )
        accel_src = (
            "human.max_acceleration of the cell"
            if "max_acceleration" in given
            else "a fast minimum-jerk reach, Flash & Hogan 1985 (default)"
        )
        source = f"{speed_src}; {accel_src}"
        return HumanBound(float(h.max_speed), float(h.max_acceleration), source)
    if mode != "motion":
        raise CellError("--human-bound", "", f"{mode!r}; expected 'cell' or 'motion'")
    if h.motion is None:
        raise CellError(str(cell.path), "human.motion", "a motion, for --human-bound motion")
    from isocert.sim.plan import RunPlan
    from isocert.sim.scenario import human_motion

    duration = cell.spec.sim.duration or RunPlan.from_cell(cell).default_horizon_s
    truth, _ = human_motion(cell, duration, cell.spec.sim.seed)
    speed = float(np.max(np.linalg.norm(truth.velocity, axis=2)))
    accel = float(np.max(np.linalg.norm(truth.acceleration, axis=2)))
    return HumanBound(speed, accel, f"maximum of the cell's own motion over {duration:g} s")


def _edge_distance(p: SafeSetParams, closing: float) -> float:
    """Smallest d [m] with -B(d) <= -closing, for closing <= max B (0 if <= v_PFL)."""
    if closing <= p.v_pfl:
        return 0.0
    if p.braking == "paper":
        return (closing - p.v_star) ** 2 / (2.0 * p.a_max)
    return (closing * closing - p.v_star * p.v_star) / (2.0 * p.a_max)


@dataclass(frozen=True)
class Sampled:
    """States drawn for the closed-loop certificate, and the draws refused."""

    states: tuple[BrakeState, ...]
    above_v_up: int
    outside_s: int
    given_up: int


def draw_states(
    cell: Cell,
    safety: SafetyFilter,
    q: FloatArray,
    qdot: FloatArray,
    count: int,
    speed: float,
    top: float,
    rng: np.random.Generator,
) -> Sampled:
    """``count`` states per configuration (q, qdot: (C, n)) and pair (module docstring).

    Closing speeds: a quarter exactly ``speed`` (the bound), a quarter uniform in [-speed,
    speed], half uniform in [-top, top] (``top`` >= speed: the envelope search range)."""
    pr = safety.pairs
    frame_ids = tuple(c.frame_id for c in cell.control_points)
    R = len(cell.regions)
    out: list[BrakeState] = []
    above = outside = given_up = 0
    for c in range(q.shape[0]):
        kin = cell.robot.point_kinematics(q[c], qdot[c], frame_ids)
        for p in range(len(pr.radius)):
            ci, r = int(pr.point_index[p]), int(pr.region_index[p])
            x_e, v_e = kin.position[ci], kin.velocity[ci]
            for _ in range(count):
                for _attempt in range(REDRAWS):
                    u = rng.normal(size=3)
                    u /= max(float(np.linalg.norm(u)), 1e-12)
                    pick = float(rng.random())
                    if pick < 0.25:
                        w0 = speed
                    elif pick < 0.5:
                        w0 = float(rng.uniform(-speed, speed))
                    else:
                        w0 = float(rng.uniform(-top, top))
                    on_edge = bool(rng.random() < 0.25)
                    gap_unit = float(10.0 ** rng.uniform(-4.0, 0.0))
                    pos, vel = np.full((R, 3), FAR_M), np.zeros((R, 3))
                    pos[r] = x_e - u
                    _, _, _, v_max, a_max = safety.pair_bounds(kin, qdot[c], pos, vel)
                    params = safety.safe_set(p, float(v_max[p]), float(a_max[p]))
                    v = float(u @ v_e) - w0
                    if v > params.v_up:
                        above += 1
                        continue
                    if -v > max(params.v_pfl, params.v_cap):
                        outside += 1
                        continue
                    d_e = _edge_distance(params, -v)
                    gap = 0.0 if on_edge else gap_unit * params.d_brake
                    d = min(d_e + gap, params.d_max)
                    if d <= 0.0:  # on the contact wall: start a hair off it
                        d = 1e-6 * params.d_brake
                    x_h = x_e - (d + float(pr.true_radius[p])) * u
                    edge = "braking" if d_e > 0.0 else "contact"
                    out.append(BrakeState(c, p, q[c], qdot[c], x_h, w0, d, v, edge, d - d_e))
                    break
                else:
                    given_up += 1
    return Sampled(tuple(out), above, outside, given_up)


def qp_feasible(
    cell: Cell,
    safety: SafetyFilter,
    state: BrakeState,
    gammas: Sequence[float],
    accel: float,
) -> bool:
    """The pair's ZCBF row admits a qddot within the boxes at every gamma (inside the
    covering, no fallback hazard), against the human acceleration ``accel`` along u_s with
    the sign that lowers beta (module docstring)."""
    pr = safety.pairs
    p, ci, r = state.pair, int(pr.point_index[state.pair]), int(pr.region_index[state.pair])
    frame_ids = tuple(c.frame_id for c in cell.control_points)
    kin = cell.robot.point_kinematics(state.q, state.qdot, frame_ids)
    R = len(cell.regions)
    pos, vel = np.full((R, 3), FAR_M), np.zeros((R, 3))
    x_e = kin.position[ci]
    u = x_e - state.human_position
    u /= float(np.linalg.norm(u))
    pos[r], vel[r] = state.human_position, state.closing_speed * u
    _, uJ, u_drift, v_max, a_max = safety.pair_bounds(kin, state.qdot, pos, vel)
    params = safety.safe_set(p, float(v_max[p]), float(a_max[p]))
    cov = safety.cache.scaled(params)
    sub = pair_geometry(
        kin.position[ci][None],
        kin.velocity[ci][None],
        pos[r][None],
        vel[r][None],
        np.array([float(pr.radius[p])]),
    )
    terms = barrier_terms(sub.d, sub.v, cov.D[None], cov.V[None], cov.a[None], cov.b[None])
    if not bool(terms.inside[0]) or bool(sub.d[0] <= 0.0) or bool(sub.degenerate[0]):
        return False
    u_a_h = np.array([float(np.sign(terms.w_v[0])) * accel])
    rows = cbf_rows(sub, terms, uJ[p : p + 1], u_drift[p : p + 1], u_a_h, 0.0)
    lb, ub = safety.boxes(state.q, state.qdot)
    achievable = float(np.maximum(rows.phi[0] * lb, rows.phi[0] * ub).sum())
    return all(achievable >= float(rows.lower[0]) - g * float(rows.h[0]) for g in gammas)


@dataclass(frozen=True)
class StateVerdict:
    """Class of one state at the human bound, with its rollout (None if qp_feasible)."""

    state: BrakeState
    klass: str
    rollout: Rollout | None


def classify(
    cell: Cell,
    safety: SafetyFilter,
    states: Sequence[BrakeState],
    gammas: Sequence[float],
    bound: HumanBound,
    horizon_s: float,
    criterion: Criterion = "contact",
) -> tuple[StateVerdict, ...]:
    """Every state's class at the human bound (module docstring)."""
    out = []
    for s in states:
        if qp_feasible(cell, safety, s, gammas, bound.max_acceleration_m_s2):
            out.append(StateVerdict(s, "qp_feasible", None))
            continue
        roll = brake_rollout(
            safety,
            cell,
            s.pair,
            s.q,
            s.qdot,
            s.human_position,
            s.closing_speed,
            bound.max_speed_m_s,
            bound.max_acceleration_m_s2,
            horizon_s=horizon_s,
            criterion=criterion,
        )
        out.append(StateVerdict(s, "brake_certified" if roll.certified else "uncertified", roll))
    return tuple(out)


def certified_speed(
    check: Callable[[BrakeState, float], bool],
    states: Sequence[BrakeState],
    hi: float,
    tol: float = 0.01,
) -> tuple[float, bool, bool]:
    """Largest V in [0, hi] with check(s, V) for every state with closing speed <= V, by
    bisection to ``tol`` m/s: (V, hi certified, 0 certified); V = 0 when even 0 fails. A
    state certified at V is taken as certified below V (monotone, module docstring), which
    prunes the work."""
    passed_at = [-math.inf] * len(states)  # largest V known certified per state
    failed_at = math.inf  # smallest V at which some state failed

    def all_ok(v_test: float) -> bool:
        nonlocal failed_at
        if v_test >= failed_at:
            return False
        order = sorted(range(len(states)), key=lambda i: passed_at[i])
        for i in order:
            s = states[i]
            if s.closing_speed > v_test or passed_at[i] >= v_test:
                continue
            if check(s, v_test):
                passed_at[i] = v_test
            else:
                failed_at = v_test
                return False
        return True

    if all_ok(hi):
        return hi, True, True
    lo, top = 0.0, hi
    if not all_ok(lo):
        return 0.0, False, False
    while top - lo > tol:
        mid = 0.5 * (lo + top)
        if all_ok(mid):
            lo = mid
        else:
            top = mid
    return lo, False, True


def rollout_check(
    cell: Cell,
    safety: SafetyFilter,
    accel: float,
    horizon_s: float,
    criterion: Criterion = "contact",
) -> Callable[[BrakeState, float], bool]:
    """check(state, V): the brake holds the state against the worst person of bound V."""

    def check(s: BrakeState, speed: float) -> bool:
        roll = brake_rollout(
            safety,
            cell,
            s.pair,
            s.q,
            s.qdot,
            s.human_position,
            s.closing_speed,
            speed,
            accel,
            horizon_s=horizon_s,
            criterion=criterion,
        )
        return roll.certified

    return check


def verdict_json(v: StateVerdict, t_s: float) -> dict[str, Any]:
    s, roll = v.state, v.rollout
    out: dict[str, Any] = {
        "class": v.klass,
        "t_s": t_s,
        "pair_index": s.pair,
        "q": [float(x) for x in s.q],
        "qdot": [float(x) for x in s.qdot],
        "d_m": s.d,
        "v_rel_m_s": s.v_rel,
        "human_closing_speed_m_s": s.closing_speed,
        "human_position_m": [float(x) for x in s.human_position],
        "drawn_at_edge": s.edge,
        "gap_to_edge_m": s.gap_m,
    }
    if roll is not None:
        out |= {
            "reason": roll.reason,
            "brake_steps": roll.steps,
            "min_margin_m_s": _finite(roll.min_margin_m_s),
        }
    return out


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None
