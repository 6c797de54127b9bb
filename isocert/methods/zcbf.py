"""``zcbf``: the task through the ZCBF filter of :mod:`isocert.safety.filter`, a run per gamma."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from isocert.methods.base import (
    MethodRun,
    Outcome,
    Sampler,
    StepState,
    contact_clause,
    cycle_clause,
    norm3,
    param,
)
from isocert.sim.control import Reference, RefState

FloatArray = NDArray[np.float64]

#: The reference clock waits for a robot the filter holds back: it runs at rate 1 while the
#: task point is within LAG_START_M of its reference, slows linearly beyond, and stops at
#: LAG_STOP_M [m]. Without it the reference runs on while the filter holds the robot back
#: beside a person, and the robot, released, cuts across to where the reference has gone,
#: skipping the waypoints in between (the task is then not done: cycle not completed).
LAG_START_M = 0.03
LAG_STOP_M = 0.08


@dataclass(frozen=True)
class Zcbf:
    """The task as planned; the filter (enabled by ``filtered``) shapes every step."""

    name: str = "zcbf"
    filtered: bool = True

    def planned_duration_s(self, reference: Reference) -> float:
        return reference.duration_s

    def start(self, reference: Reference, steps: int) -> MethodRun:
        return WaitingRun(reference, steps)

    def settings(self) -> Mapping[str, Any]:
        return {
            "lag_start": param(LAG_START_M, "m", "isocert default: the clock slows beyond"),
            "lag_stop": param(LAG_STOP_M, "m", "isocert default: the clock stops at"),
        }

    def explain(self, outcome: Outcome) -> str:
        log = outcome.log
        steps = max(int(log.steps), 1)
        fallback = 100.0 * float(log.fallback.sum()) / steps
        o = outcome
        within = "within" if o.worst_energy_ratio <= 1.0 else "ABOVE"
        text = (
            f"ZCBF filter: {cycle_clause(o)}, {contact_clause(o)} ({within} E_max); "
            f"maximum braking on {fallback:.1f} % of steps"
        )
        person, robot = o.person_toward_m_s, o.robot_toward_m_s
        if o.worst_energy_ratio > 1.0 and person is not None and robot is not None and robot < 0:
            text += (
                f"; the person ({person:.2f} m/s) outran the robot's retreat "
                f"({-robot:.2f} m/s), which no robot-side filter can prevent"
            )
        return text + "."


class WaitingRun:
    """The task as planned, its clock slowed while the robot lags its reference
    (``LAG_START_M``, ``LAG_STOP_M``); qddot unchanged."""

    def __init__(self, reference: Reference, steps: int) -> None:
        self._reference = reference
        self._sample = Sampler(reference)  # the clock stops while the robot lags far
        self._rate = np.ones(steps)

    def reference(self, step: StepState) -> tuple[RefState, float]:
        r = self._sample(step.clock)
        lag = norm3(step.kin.position[step.task_point] - r.position)
        s = min(1.0, max(0.0, (LAG_STOP_M - lag) / (LAG_STOP_M - LAG_START_M)))
        if step.k < self._rate.shape[0]:
            self._rate[step.k] = s
        if s >= 1.0:
            return r, 1.0
        return RefState(r.position, r.velocity * s, r.acceleration * (s * s)), s

    def command(self, step: StepState, qddot: FloatArray) -> tuple[FloatArray, bool]:
        return qddot, False

    def series(self, steps: int) -> dict[str, FloatArray]:
        return {}  # the rate is kept in ``rates`` (not a logged series: the CSV is unchanged)

    @property
    def rates(self) -> FloatArray:
        """The clock rate of every step so far (T,), 1 = as planned."""
        return self._rate.copy()
