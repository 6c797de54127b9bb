"""The Method protocol: what the control loop asks of a method, step by step.

A *method* is what a cell is compared against (docs/method.md section 9): the unfiltered task, the
ZCBF filter, and today's practice (PFL speed cap, SSM). The loop (``isocert.sim.loop.run``) knows
no method by name. Each step it asks the method's per-run controller (``MethodRun``):

1. ``reference(step)``: the reference state to track and the rate d tau/dt in [0, 1] at which
   the reference clock tau advances (1 = the task as planned, 0 = paused);
2. the nominal PD and the safety filter (enabled when ``Method.filtered``) compute qddot;
3. ``command(step, qddot)``: the method may replace qddot (a protective stop brakes) and says
   whether this step is a protective stop (logged as ``ssm_stop``).

``series(steps)`` returns the method's own per-step series (logged as extra time-series
columns, e.g. ``ssm.rate``). ``explain(outcome)`` gives one sentence on the outcome of a run,
citing its numbers, for the console, results.json and the report.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError
from isocert.model.robot import PointKinematics
from isocert.sim.control import Reference, RefState

if TYPE_CHECKING:  # the loop imports this module; these are only annotations
    from isocert.safety.filter import SafetyFilter
    from isocert.sim.loop import HumanTrack, RunLog

FloatArray = NDArray[np.float64]


class NotApplicableError(ModelError):
    """The method cannot run on this cell (e.g. a speed cap at v_PFL = 0); says why."""


class StepState(NamedTuple):
    """What a method sees at step k (SI units; n joints, P pairs). A NamedTuple, not a
    frozen dataclass: the loop builds one every step (0.4 against 1.1 us).

    Attributes:
        k: step index; ``dt`` control period [s]; ``clock`` the reference time tau [s].
        kin: kinematics of the control points (and the task frame) at (q, qdot).
        task_point: index of the task frame in ``kin``.
        q, qdot: (n,) rad, rad/s.
        human: the human track (the method uses the *seen* estimate, as a controller must).
        safety: the run's safety filter (pair geometry and joint boxes).
    """

    k: int
    dt: float
    clock: float
    kin: PointKinematics
    task_point: int
    q: FloatArray
    qdot: FloatArray
    human: HumanTrack
    safety: SafetyFilter


class MethodRun(Protocol):
    """The per-run state of a method (one per simulated run)."""

    def reference(self, step: StepState) -> tuple[RefState, float]:
        """(reference to track at this step, clock rate d tau/dt in [0, 1])."""
        ...

    def command(self, step: StepState, qddot: FloatArray) -> tuple[FloatArray, bool]:
        """(joint accelerations to execute (n,) rad/s^2, True on a protective stop)."""
        ...

    def series(self, steps: int) -> dict[str, FloatArray]:
        """The method's own per-step series, each (steps,)."""
        ...


@dataclass(frozen=True)
class Outcome:
    """What a run's sentence is made from (SI units).

    Attributes:
        cycle_time_s: None if the run did not complete.
        worst_energy_ratio: largest E/E_max over regions (0 without contact; inf for a
            contact with a region where E_max = 0).
        worst_region: the region of that contact (None without contact).
        contact_speed_m_s: approach speed |v_rel| of the worst contact.
        robot_toward_m_s, person_toward_m_s: the robot's and the person's speed toward each
            other at that contact (docs/method.md section 10, contact attribution); None if the
            worst contact was seen only by the geometric check.
        v_pfl_m_s: v_PFL of the worst region (or the strictest region without contact).
        log: the run's log (methods read their own series from it).
        longest_contact_s, sustained_contacts: the longest contact [s] and how many lasted
            longer than ``isocert.evidence.checks.SUSTAINED_CONTACT_S`` (quasi-static).
        geometric_only: the worst contact was seen only by the geometric check (robot geometry
            outside the control-point spheres, which no method monitors).
        robot_at_rest: every joint was at rest (< 1e-3 rad/s) when that contact began.
    """

    cycle_time_s: float | None
    worst_energy_ratio: float
    worst_region: str | None
    contact_speed_m_s: float
    robot_toward_m_s: float | None
    person_toward_m_s: float | None
    v_pfl_m_s: float
    log: RunLog
    longest_contact_s: float = 0.0
    sustained_contacts: int = 0
    geometric_only: bool = False
    robot_at_rest: bool = False


class Method(Protocol):
    """A method, configured for one cell. ``name`` is what results.json calls it."""

    @property
    def name(self) -> str: ...

    @property
    def filtered(self) -> bool:
        """True if the ZCBF filter's rows are enabled (and the method runs once per gamma)."""
        ...

    def planned_duration_s(self, reference: Reference) -> float:
        """How long the reference plays under this method when nothing holds it up [s]."""
        ...

    def start(self, reference: Reference, steps: int) -> MethodRun:
        """A fresh controller for one run of at most ``steps`` steps."""
        ...

    def settings(self) -> Mapping[str, Any]:
        """The method's parameters, each ``{"value", "unit", "source"}`` (for results.json)."""
        ...

    def explain(self, outcome: Outcome) -> str:
        """One sentence on the outcome of a run, with its numbers and units."""
        ...


def norm3(v: FloatArray) -> float:
    """|v| of a real vector such as (3,), the number ``np.linalg.norm(v)`` gives (NumPy
    computes sqrt(v . v) for it), without its argument handling (~2 us a call)."""
    return math.sqrt(v.dot(v))


def param(value: Any, unit: str, source: str) -> dict[str, Any]:
    """One documented parameter of a method."""
    return {"value": value, "unit": unit, "source": source}


def contact_clause(o: Outcome) -> str:
    """'worst contact 2.9 E_max at 0.53 m/s on arm (v_PFL 0.232 m/s)' or 'no contact'."""
    if o.worst_region is None or o.worst_energy_ratio <= 0.0:
        return "no contact"
    if not math.isfinite(o.worst_energy_ratio):
        text = (
            f"contact with {o.worst_region} at |v_rel| {o.contact_speed_m_s:.3f} m/s where no "
            "transient contact is permitted (v_PFL = 0, E_max = 0)"
        )
        return text + _contact_context(o)
    text = (
        f"worst contact {o.worst_energy_ratio:.2f} E_max at |v_rel| {o.contact_speed_m_s:.3f} m/s "
        f"on {o.worst_region} (v_PFL {o.v_pfl_m_s:.3f} m/s)"
    )
    if o.robot_toward_m_s is not None and o.person_toward_m_s is not None:
        text += (
            f", robot {o.robot_toward_m_s:+.3f} m/s and person {o.person_toward_m_s:+.3f} m/s "
            "toward each other"
        )
    text += _contact_context(o)
    if o.sustained_contacts:
        text += (
            f"; {o.sustained_contacts} sustained contact(s), longest {o.longest_contact_s:.2f} s "
            "(quasi-static: its force cannot be judged kinematically)"
        )
    return text


def _contact_context(o: Outcome) -> str:
    text = ""
    if o.geometric_only:
        text += (
            ", seen only by the geometric check (robot geometry outside the control-point "
            "spheres, which no method monitors)"
        )
    if o.robot_at_rest:
        text += "; the robot was at rest: the person moved into it"
    return text


def cycle_clause(o: Outcome) -> str:
    if o.cycle_time_s is None:
        return "did not complete the task within the horizon"
    return f"cycle {o.cycle_time_s:.2f} s"


class Sampler:
    """``reference.sample(tau)`` that answers a repeated tau (bit for bit the last one: a
    reference clock held still) with the last sample instead of computing it again."""

    __slots__ = ("_reference", "_sign", "_state", "_tau")

    def __init__(self, reference: Reference) -> None:
        self._reference = reference
        self._tau = math.nan  # equal to no tau
        self._sign = 1.0
        self._state: RefState | None = None

    def __call__(self, tau: float) -> RefState:
        state = self._state
        # the same number and the same sign of zero (0.0 == -0.0)
        if tau == self._tau and math.copysign(1.0, tau) == self._sign and state is not None:
            return state
        state = self._reference.sample(tau)
        self._tau, self._sign, self._state = tau, math.copysign(1.0, tau), state
        return state


class PlainRun:
    """The task as planned (rate 1), qddot unchanged: nominal and ZCBF."""

    def __init__(self, reference: Reference) -> None:
        self._reference = reference

    def reference(self, step: StepState) -> tuple[RefState, float]:
        return self._reference.sample(step.clock), 1.0

    def command(self, step: StepState, qddot: FloatArray) -> tuple[FloatArray, bool]:
        return qddot, False

    def series(self, steps: int) -> dict[str, FloatArray]:
        return {}
