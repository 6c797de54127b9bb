"""``zcbf``: the task through the ZCBF filter of :mod:`isocert.safety.filter`, a run per gamma."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from isocert.methods.base import MethodRun, Outcome, PlainRun, contact_clause, cycle_clause
from isocert.sim.control import Reference


@dataclass(frozen=True)
class Zcbf:
    """The task as planned; the filter (enabled by ``filtered``) shapes every step."""

    name: str = "zcbf"
    filtered: bool = True

    def planned_duration_s(self, reference: Reference) -> float:
        return reference.duration_s

    def start(self, reference: Reference, steps: int) -> MethodRun:
        return PlainRun(reference)

    def settings(self) -> Mapping[str, Any]:
        return {}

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
