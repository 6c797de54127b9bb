"""Speed and separation monitoring, ISO/TS 15066:2016 clause 5.5.4, with the robot's own numbers.

The protective separation distance of one robot point / body region pair (eq. 1 of 5.5.4.2):

    S_p = S_h + S_r + S_s + C + Z_d + Z_r
    S_h = v_h (T_r + T_s)    the person's travel while the robot reacts and stops
    S_r = v_r T_r            the robot's travel during its reaction time
    S_s = v_r T_s / 2        the robot's travel while braking (constant deceleration)

with (SI units; each with its source, also written to results.json):

- v_h: ``ssm.human_speed: iso`` uses the constant ``ssm.v_h`` (default 1.6 m/s, the ISO 13855
  approach speed for whole-body approach; 2.0 m/s applies to reaching within 0.5 m);
  ``tracked`` uses the tracked speed of the region toward the robot point, max(u_s . v_h, 0)
  from the camera + Kalman estimate (5.5.4.2.3 allows a monitored speed).
- v_r: the robot point's speed toward the person, max(-u_s . v_e, 0) (the directed speed).
- T_r = ``ssm.sensor_time`` + ``ssm.reaction_time``: the sensor's detection time (default one
  camera period 1/``human.sensing.rate_hz`` plus ``human.sensing.latency``) and the robot
  system's reaction time (default 0.1 s, an isocert default: use the controller's datasheet).
- T_s: ``ssm.stopping_time`` if given (e.g. measured per ISO 10218-1 Annex B); by default the
  robot's own stopping time at the current state, max_j |qdot_j| / qddot_max_j: every joint
  brakes proportionally (qddot = -qdot / T_s), the slowest one at its acceleration limit, so
  the task point keeps its direction and decelerates uniformly (the distance S_s = v_r T_s / 2
  holds for a Jacobian constant over the stop, a few tens of ms).
- C, Z_d, Z_r: ``ssm.intrusion`` (0.2 m), ``ssm.human_uncertainty`` (0.1 m),
  ``ssm.robot_uncertainty`` (0.05 m): isocert defaults to be replaced by the sensor's and the
  robot's data.

Two methods:

- ``ssm`` (:class:`Ssm`, speed scaling, as commercial SSM does): each step the reference plays
  at the largest rate s in [0, 1] for which S_p of every pair, computed at s times the task's
  full-speed joint velocity (qdot_full = J_task^+ xd_ref, T_s and v_r scale with s), stays
  within the separation d: a s^2 + b s + c <= 0 with a = v_1 T_s1 / 2, b = v_h T_s1 + v_1 T_r,
  c = v_h T_r + C + Z_d + Z_r - d (linear in s for a constant T_s).
- ``ssm_stop`` (:class:`Ssm` with ``scaling=False``, stop and go): full speed, or a stop.

Both monitor the actual state too: while some pair's separation is below S_p at the robot's
actual speed, the step is a protective stop (proportional braking, reference clock held).
Sensing uses the controller's *estimate* of the person, as a real SSM system must.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from isocert.methods.base import (
    FloatArray,
    MethodRun,
    Outcome,
    Sampler,
    StepState,
    contact_clause,
    cycle_clause,
    param,
)
from isocert.model.build import Cell
from isocert.sim.control import Reference, RefState

HumanSpeed = Literal["iso", "tracked"]


@dataclass(frozen=True)
class SsmParameters:
    """The numbers of S_p (SI units) and where each comes from."""

    human_speed: HumanSpeed
    v_h_m_s: float  # used when human_speed is "iso"
    sensor_time_s: float
    reaction_time_s: float
    stopping_time_s: float | None  # None: from the joint limits at the current state
    intrusion_m: float
    human_uncertainty_m: float
    robot_uncertainty_m: float
    qddot_max: FloatArray = field(repr=False)  # (n,) rad/s^2
    sources: Mapping[str, str] = field(default_factory=dict)

    @property
    def t_r(self) -> float:
        """T_r = sensor time + reaction time [s]."""
        return self.sensor_time_s + self.reaction_time_s

    @property
    def constant_m(self) -> float:
        """C + Z_d + Z_r [m]."""
        return self.intrusion_m + self.human_uncertainty_m + self.robot_uncertainty_m

    def stopping_time(self, qdot: FloatArray) -> float:
        """T_s [s] from joint velocities ``qdot`` (n,) rad/s (or the configured constant)."""
        if self.stopping_time_s is not None:
            return self.stopping_time_s
        return stopping_time(qdot, self.qddot_max)

    def protective_distance(self, v_h: FloatArray, v_r: FloatArray, t_s: float) -> FloatArray:
        """S_p [m] per pair for human speeds v_h (P,) and robot speeds v_r (P,) m/s, T_s s."""
        return protective_distance(v_h, v_r, self.t_r, t_s, self.constant_m)

    @classmethod
    def for_cell(cls, cell: Cell) -> SsmParameters:
        s, sensing = cell.spec.safety.ssm, cell.spec.human.sensing
        sources = {
            "v_h": "ISO 13855 approach speed (safety.ssm.v_h)"
            if s.human_speed == "iso"
            else "tracked speed toward the robot (camera + Kalman estimate)",
            "sensor_time": "safety.ssm.sensor_time"
            if s.sensor_time is not None
            else "one camera period 1/human.sensing.rate_hz + human.sensing.latency",
            "reaction_time": "safety.ssm.reaction_time (isocert default 0.1 s)",
            "stopping_time": "safety.ssm.stopping_time (constant)"
            if s.stopping_time is not None
            else "max_j |qdot_j| / qddot_max_j at the current state (robot joint limits)",
            "intrusion": "safety.ssm.intrusion, C (ISO 13855; isocert default 0.2 m)",
            "human_uncertainty": "safety.ssm.human_uncertainty, Z_d (isocert default 0.1 m)",
            "robot_uncertainty": "safety.ssm.robot_uncertainty, Z_r (isocert default 0.05 m)",
        }
        sensor = (
            s.sensor_time if s.sensor_time is not None else 1.0 / sensing.rate_hz + sensing.latency
        )
        return cls(
            human_speed=s.human_speed,
            v_h_m_s=s.v_h,
            sensor_time_s=float(sensor),
            reaction_time_s=s.reaction_time,
            stopping_time_s=s.stopping_time,
            intrusion_m=s.intrusion,
            human_uncertainty_m=s.human_uncertainty,
            robot_uncertainty_m=s.robot_uncertainty,
            qddot_max=np.asarray(cell.qddot_max, dtype=float),
            sources=sources,
        )


def stopping_time(qdot: FloatArray, qddot_max: FloatArray) -> float:
    """max_j |qdot_j| / qddot_max_j [s]: proportional braking with the slowest joint at its
    limit. ``qdot`` (n,) rad/s, ``qddot_max`` (n,) rad/s^2 (> 0). In Python floats: abs,
    one division and max are exact, so this is NumPy's number, at a third of the cost."""
    if qdot.shape != qddot_max.shape:
        raise ValueError(f"qdot {qdot.shape} and qddot_max {qddot_max.shape} differ in shape")
    if not qdot.size:
        return 0.0
    t: list[float] = [abs(v) / a for v, a in zip(qdot.tolist(), qddot_max.tolist(), strict=True)]
    if any(x != x for x in t):  # NaN: np.max returns it
        return math.nan
    return max(t)


def protective_distance(
    v_h: FloatArray, v_r: FloatArray, t_r: float, t_s: float, constant_m: float
) -> FloatArray:
    """S_p = v_h (T_r + T_s) + v_r T_r + v_r T_s / 2 + (C + Z_d + Z_r) [m], elementwise."""
    return v_h * (t_r + t_s) + v_r * (t_r + 0.5 * t_s) + constant_m


#: Up to this many pairs ``separation_check`` runs in Python floats (faster than NumPy's
#: per-call overhead for a few elements; the same roundings, so the same numbers).
SMALL_P = 8


def separation_check(
    d: FloatArray, v_h: FloatArray, v_r: FloatArray, t_r: float, t_s: float, constant_m: float
) -> tuple[int, bool, float, float]:
    """The protective stop's test over the pairs (P,): (the pair with the least margin
    d - S_p, True if some pair has d < S_p, that pair's d [m] and S_p [m]); separations d,
    human and robot speeds v_h, v_r (P,) m/s, times T_r, T_s s, C + Z_d + Z_r m. NumPy's
    ``argmin`` answer, ties and NaN included."""
    if d.shape[0] <= SMALL_P:
        a, b = t_r + t_s, t_r + 0.5 * t_s  # as ``protective_distance`` groups them
        dl = d.tolist()
        s_p = [h * a + r * b + constant_m for h, r in zip(v_h.tolist(), v_r.tolist(), strict=True)]
        margin = [x - y for x, y in zip(dl, s_p, strict=True)]
        if margin and all(m == m for m in margin):  # no NaN: argmin is the first smallest
            worst, low = 0, margin[0]
            for i in range(1, len(margin)):
                if margin[i] < low:
                    worst, low = i, margin[i]
            stop = any(x < y for x, y in zip(dl, s_p, strict=True))
            return worst, stop, dl[worst], s_p[worst]
    return separation_check_numpy(d, v_h, v_r, t_r, t_s, constant_m)


def separation_check_numpy(
    d: FloatArray, v_h: FloatArray, v_r: FloatArray, t_r: float, t_s: float, constant_m: float
) -> tuple[int, bool, float, float]:
    """``separation_check`` in NumPy (the reference; more than ``SMALL_P`` pairs)."""
    s_p = protective_distance(v_h, v_r, t_r, t_s, constant_m)
    worst = int((d - s_p).argmin())
    return worst, bool((d < s_p).any()), float(d[worst]), float(s_p[worst])


def speed_fraction(
    d: FloatArray,
    v_h: FloatArray,
    v_1: FloatArray,
    t_r: float,
    t_s1: float,
    constant_m: float,
    *,
    stopping_scales: bool,
) -> float:
    """Largest s in [0, 1] with S_p(s) <= d for every pair (P,).

    S_p(s) is S_p at s times the full-speed motion: robot speed s v_1 (m/s) and stopping time
    s T_s1 if ``stopping_scales`` (braking at constant deceleration), else the constant T_s1.
    """
    if d.size == 0:
        return 1.0
    if stopping_scales:
        a = 0.5 * v_1 * t_s1
        b = v_h * t_s1 + v_1 * t_r
        c = v_h * t_r + constant_m - d
    else:
        a = np.zeros_like(d)
        b = v_1 * (t_r + 0.5 * t_s1)
        c = v_h * (t_r + t_s1) + constant_m - d
    s = np.ones_like(d)
    s[c > 0.0] = 0.0
    over = (c <= 0.0) & (a + b + c > 0.0)  # full speed too fast, rest allowed: a root in (0, 1)
    if np.any(over):
        ao, bo, co = a[over], b[over], c[over]
        quad = ao > 1e-12
        root = np.where(
            quad,
            (-bo + np.sqrt(np.maximum(bo * bo - 4.0 * ao * co, 0.0))) / np.where(quad, 2 * ao, 1),
            -co / np.where(bo > 1e-12, bo, 1e-12),
        )
        s[over] = np.clip(root, 0.0, 1.0)
    return float(s.min())


@dataclass(frozen=True)
class Ssm:
    """``ssm`` (speed scaling) or ``ssm_stop`` (stop and go), ISO/TS 15066 5.5.4."""

    params: SsmParameters
    scaling: bool = True
    filtered: bool = False

    @property
    def name(self) -> str:
        return "ssm" if self.scaling else "ssm_stop"

    @classmethod
    def for_cell(cls, cell: Cell, *, scaling: bool = True) -> Ssm:
        return cls(SsmParameters.for_cell(cell), scaling=scaling)

    def planned_duration_s(self, reference: Reference) -> float:
        return reference.duration_s

    def start(self, reference: Reference, steps: int) -> MethodRun:
        return _SsmRun(self, reference, steps)

    def settings(self) -> Mapping[str, Any]:
        p, src = self.params, self.params.sources
        t_s: Any = p.stopping_time_s if p.stopping_time_s is not None else "state-dependent"
        return {
            "mode": param(
                "speed scaling" if self.scaling else "stop and go", "", "ISO/TS 15066 5.5.4"
            ),
            "human_speed": param(p.human_speed, "", "safety.ssm.human_speed"),
            "v_h": param(p.v_h_m_s if p.human_speed == "iso" else "tracked", "m/s", src["v_h"]),
            "sensor_time": param(p.sensor_time_s, "s", src["sensor_time"]),
            "reaction_time": param(p.reaction_time_s, "s", src["reaction_time"]),
            "T_r": param(p.t_r, "s", "sensor_time + reaction_time"),
            "stopping_time": param(t_s, "s", src["stopping_time"]),
            "intrusion_C": param(p.intrusion_m, "m", src["intrusion"]),
            "Z_d": param(p.human_uncertainty_m, "m", src["human_uncertainty"]),
            "Z_r": param(p.robot_uncertainty_m, "m", src["robot_uncertainty"]),
        }

    def at_rest_m(self) -> float:
        """S_p with the robot at rest and v_h at the ISO constant [m] (tracked: v_h = 0)."""
        p = self.params
        v_h = p.v_h_m_s if p.human_speed == "iso" else 0.0
        t_s = p.stopping_time_s or 0.0
        return float(v_h * (p.t_r + t_s) + p.constant_m)

    def explain(self, outcome: Outcome) -> str:
        log = outcome.log
        steps = max(int(log.steps), 1)
        stopped = 100.0 * float(log.ssm_stop.sum()) / steps
        rate = log.extra.get("ssm.rate")
        slowed = 0.0
        if rate is not None and rate.size:
            slowed = 100.0 * float(((rate < 1.0) & ~log.ssm_stop[: rate.size]).sum()) / steps
        p = self.params
        speed = f"v_h {p.v_h_m_s:g} m/s (ISO 13855)" if p.human_speed == "iso" else "tracked v_h"
        label = "SSM, speed scaling" if self.scaling else "SSM, stop and go"
        head = f"{label} ({speed}, T_r {p.t_r:.3f} s, robot's own T_s)"
        if p.stopping_time_s is not None:
            head = f"{label} ({speed}, T_r {p.t_r:.3f} s, T_s {p.stopping_time_s:g} s)"
        if outcome.cycle_time_s is None and stopped >= 50.0:
            return (
                f"{head}: {cycle_clause(outcome)}: the person was inside the protective "
                f"separation distance on {stopped:.0f} % of steps (S_p >= {self.at_rest_m():.2f} m "
                "even with the robot at rest), so SSM held the robot."
            )
        return (
            f"{head}: {cycle_clause(outcome)}; protective stop on {stopped:.1f} % of steps, "
            f"slowed on {slowed:.1f} %; {contact_clause(outcome)}."
        )


class _SsmRun:
    """One SSM run. Work not repeated while the robot holds still (each the same numbers as
    computing it again): the reference at a held clock, T_s at the last step's qdot bits,
    the proportional stop at the last step's (q, qdot) bits, the constant v_h."""

    def __init__(self, method: Ssm, reference: Reference, steps: int) -> None:
        self._m, self._p, self._reference = method, method.params, reference
        self._sample = Sampler(reference)
        # the per-run constants, computed once (the same sums as the properties)
        self._t_r, self._c = method.params.t_r, method.params.constant_m
        self._qddot_max = method.params.qddot_max
        self._rate = np.ones(steps)
        self._sep = np.zeros(steps)
        self._s_p = np.zeros(steps)
        self._t_s_log = np.zeros(steps)
        self._stop = False
        self._v_h: FloatArray | None = None  # the ISO constant per pair, read-only
        self._identity: bool | None = None  # pair p is control point p
        self._t_s_bits, self._t_s_now = b"", 0.0  # T_s at the last qdot seen
        self._held: tuple[RefState, RefState] | None = None  # (r, r paused) of the last stop
        self._stop_bits, self._stop_qddot = b"", np.zeros(0)  # the last proportional stop

    def _t_s(self, qdot: FloatArray) -> float:
        """``SsmParameters.stopping_time`` [s] with this run's constants."""
        t_s = self._p.stopping_time_s
        return t_s if t_s is not None else stopping_time(qdot, self._qddot_max)

    def _t_s_state(self, qdot: FloatArray) -> float:
        """``_t_s`` of the robot's own qdot, kept for the next step at the same bits."""
        if self._p.stopping_time_s is not None:
            return self._p.stopping_time_s
        bits = qdot.tobytes()
        if bits != self._t_s_bits:
            self._t_s_bits, self._t_s_now = bits, stopping_time(qdot, self._qddot_max)
        return self._t_s_now

    def _points_are_pairs(self, pi: NDArray[np.intp]) -> bool:
        """True when pair p is control point p (one region), checked once per run."""
        if self._identity is None:
            self._identity = bool(np.array_equal(pi, np.arange(pi.shape[0])))
        return self._identity

    def _iso_v_h(self, d: FloatArray) -> FloatArray:
        v_h = self._v_h
        if v_h is None or v_h.shape != d.shape:
            v_h = np.full(d.shape, self._p.v_h_m_s)
            v_h.setflags(write=False)
            self._v_h = v_h
        return v_h

    def reference(self, step: StepState) -> tuple[RefState, float]:
        p, safety, k = self._p, step.safety, step.k
        r = self._sample(step.clock)
        self._stop = False
        if safety.pairs.radius.size == 0:
            return r, 1.0
        geo = safety.pair_bounds(
            step.kin, step.qdot, step.human.seen_position[k], step.human.seen_velocity[k]
        )[0]
        u, d = geo.u_s, geo.d  # (P, 3) human -> robot, (P,) m
        pi, ri = safety.pairs.point_index, safety.pairs.region_index
        velocity = step.kin.velocity
        if not (velocity.shape[0] == pi.shape[0] and self._points_are_pairs(pi)):
            velocity = velocity[pi]  # (P, 3); else already: pair p is point p
        v_r = np.maximum(-np.einsum("pi,pi->p", u, velocity), 0.0)
        if p.human_speed == "iso":
            v_h = self._iso_v_h(d)
        else:
            seen = step.human.seen_velocity[k][ri]
            v_h = np.maximum(np.einsum("pi,pi->p", u, seen), 0.0)
        t_s = self._t_s_state(step.qdot)
        _, stop, sep, s_p = separation_check(d, v_h, v_r, self._t_r, t_s, self._c)
        rate = 0.0 if stop else 1.0
        if self._m.scaling and not stop:
            jac = step.kin.jacobian[step.task_point]  # (3, n)
            qdot_full = np.linalg.pinv(jac) @ r.velocity
            v_1 = np.maximum(-np.einsum("pi,pij,j->p", u, step.kin.jacobian[pi], qdot_full), 0.0)
            t_s1 = self._t_s(qdot_full)
            rate = speed_fraction(
                d, v_h, v_1, self._t_r, t_s1, self._c,
                stopping_scales=p.stopping_time_s is None,
            )  # fmt: skip
        if k < self._rate.shape[0]:
            self._rate[k], self._sep[k], self._s_p[k], self._t_s_log[k] = rate, sep, s_p, t_s
        self._stop = stop
        if rate == 1.0:
            return r, 1.0
        if not stop:
            return RefState(r.position, r.velocity * rate, r.acceleration * rate * rate), rate
        held = self._held
        if held is not None and held[0] is r:
            return held[1], rate  # the same reference, paused again
        played = RefState(r.position, r.velocity * rate, r.acceleration * rate * rate)
        self._held = (r, played)
        return played, rate

    def command(self, step: StepState, qddot: FloatArray) -> tuple[FloatArray, bool]:
        if not self._stop:
            return qddot, False
        bits = step.q.tobytes() + step.qdot.tobytes()
        if bits == self._stop_bits:
            return self._stop_qddot, True
        t_s = max(self._t_s_state(step.qdot), step.dt)
        lb, ub = step.safety.boxes(step.q, step.qdot)
        out = np.minimum(np.maximum(-step.qdot / t_s, lb), ub)
        out.setflags(write=False)
        self._stop_bits, self._stop_qddot = bits, out
        return out, True

    def series(self, steps: int) -> dict[str, FloatArray]:
        return {
            "ssm.rate": self._rate[:steps].copy(),
            "ssm.separation_m": self._sep[:steps].copy(),
            "ssm.s_p_m": self._s_p[:steps].copy(),
            "ssm.stopping_time_s": self._t_s_log[:steps].copy(),
        }
