"""``nominal``: the unfiltered task within the joint boxes (the fastest, unsafe near people)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from isocert.methods.base import MethodRun, Outcome, PlainRun, contact_clause, cycle_clause
from isocert.sim.control import Reference


@dataclass(frozen=True)
class Nominal:
    """The same QP as the filter without its rows: the task as planned."""

    name: str = "nominal"
    filtered: bool = False

    def planned_duration_s(self, reference: Reference) -> float:
        return reference.duration_s

    def start(self, reference: Reference, steps: int) -> MethodRun:
        return PlainRun(reference)

    def settings(self) -> Mapping[str, Any]:
        return {}

    def explain(self, outcome: Outcome) -> str:
        tail = (
            "; nothing protects the person"
            if outcome.worst_energy_ratio > 1.0
            else "; the person happened not to be hit harder than E_max"
            if outcome.worst_region is not None
            else "; the person never touched the robot"
        )
        return f"Unfiltered task: {cycle_clause(outcome)}, {contact_clause(outcome)}{tail}."
