"""The closed-loop part of ``isocert certify``: sample, classify, bisect the envelope.

See ``isocert.jobs.certify_brake`` for the classes, the forward run of the brake and the proof of
the worst-case person. This module draws the states at the configurations of the nominal
task, classifies them at the human bound and finds the certified envelope per region.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError
from isocert.jobs.certify_brake import (
    CLASSES,
    BrakeState,
    Criterion,
    HumanBound,
    StateVerdict,
    certified_speed,
    classify,
    draw_states,
    qp_feasible,
    rollout_check,
    verdict_json,
)
from isocert.model.build import Cell
from isocert.safety.filter import SafetyFilter

FloatArray = NDArray[np.float64]

#: Top of the envelope search [m/s] unless the bound is higher: ISO 13855's hand/arm speed.
SEARCH_TOP_M_S = 2.0


@dataclass(frozen=True)
class RegionEnvelope:
    """Per body region: counts at the bound and the certified human speed [m/s]."""

    region: str
    samples: int
    counts: tuple[int, int, int]  # qp_feasible, brake_certified, uncertified
    certified_speed_m_s: float
    certified_at_top: bool
    certified_at_zero: bool


@dataclass(frozen=True)
class ClosedLoop:
    """The closed-loop certificate (``closed_loop``)."""

    bound: HumanBound
    criterion: Criterion
    horizon_s: float
    dt_s: float
    search_top_m_s: float
    drawn: int
    inadmissible_at_bound: int  # drawn with a closing speed above the bound (envelope only)
    above_v_up: int  # redrawn
    outside_s: int  # redrawn: closing faster than the cap of B at every distance
    given_up: int
    verdicts: tuple[StateVerdict, ...]  # the states admissible at the bound
    config_t_s: tuple[float, ...]
    pair_names: tuple[str, ...]
    regions: tuple[RegionEnvelope, ...]
    worst: int
    per_configuration_and_pair: int = 0

    def count(self, klass: str) -> int:
        return sum(v.klass == klass for v in self.verdicts)

    @property
    def uncertified(self) -> int:
        return self.count("uncertified")

    @property
    def left_safe_set(self) -> int:
        return sum(bool(v.rollout and v.rollout.left_safe_set) for v in self.verdicts)

    @property
    def certified_speed_m_s(self) -> float:
        return min((r.certified_speed_m_s for r in self.regions), default=0.0)

    @property
    def passed(self) -> bool:
        """Every sampled state admissible at the bound is certified (and there are some)."""
        return bool(self.verdicts) and self.uncertified == 0

    def worst_cases(self) -> list[StateVerdict]:
        bad = [v for v in self.verdicts if v.klass == "uncertified"]
        if bad:

            def severity(v: StateVerdict) -> float:
                roll = v.rollout
                speed = roll.contact_speed_m_s if roll is not None else None
                return -(speed if speed is not None else np.inf)

            return sorted(bad, key=severity)[: self.worst]
        braked = [v for v in self.verdicts if v.rollout is not None]
        return sorted(braked, key=lambda v: v.rollout.min_margin_m_s if v.rollout else 0.0)[
            : self.worst
        ]

    def to_json(self) -> dict[str, Any]:
        b = self.bound
        by_edge: dict[str, dict[str, int]] = {}
        for v in self.verdicts:
            row = by_edge.setdefault(v.state.edge, {k: 0 for k in CLASSES})
            row[v.klass] += 1
        return {
            "criterion": self.criterion,
            "samples_per_configuration_and_pair": self.per_configuration_and_pair,
            "human_bound": {
                "max_speed_m_s": b.max_speed_m_s,
                "max_acceleration_m_s2": b.max_acceleration_m_s2,
                "source": b.source,
            },
            "samples": len(self.verdicts),
            "qp_feasible": self.count("qp_feasible"),
            "brake_certified": self.count("brake_certified"),
            "uncertified": self.uncertified,
            "left_safe_set": self.left_safe_set,
            "human_speed_bound_m_s": b.max_speed_m_s,
            "human_acceleration_bound_m_s2": b.max_acceleration_m_s2,
            "certified_human_speed_m_s": self.certified_speed_m_s,
            "envelope_search_top_m_s": self.search_top_m_s,
            "passed": self.passed,
            "regions": [
                {
                    "region": r.region,
                    "samples": r.samples,
                    "qp_feasible": r.counts[0],
                    "brake_certified": r.counts[1],
                    "uncertified": r.counts[2],
                    "certified_human_speed_m_s": r.certified_speed_m_s,
                    "certified_at_search_top": r.certified_at_top,
                    "certified_at_zero_speed": r.certified_at_zero,
                }
                for r in self.regions
            ],
            "by_drawn_edge": by_edge,
            "draws": {
                "drawn": self.drawn,
                "inadmissible_at_bound": self.inadmissible_at_bound,
                "redrawn_above_v_up": self.above_v_up,
                "redrawn_outside_s": self.outside_s,
                "given_up": self.given_up,
            },
            "rollout": {"dt_s": self.dt_s, "horizon_s": self.horizon_s, "delay_periods": 1},
            "worst": [
                verdict_json(v, self.config_t_s[v.state.config])
                | {"pair": self.pair_names[v.state.pair]}
                for v in self.worst_cases()
            ],
        }


def closed_loop(
    cell: Cell,
    safety: SafetyFilter,
    t_s: FloatArray,
    q: FloatArray,
    qdot: FloatArray,
    *,
    bound: HumanBound,
    samples: int,
    gammas: tuple[float, ...],
    seed: int,
    horizon_s: float = 1.0,
    criterion: Criterion = "contact",
    search_top_m_s: float | None = None,
    tol_m_s: float = 0.01,
    worst: int = 5,
) -> ClosedLoop:
    """Closed-loop certificate at configurations (t_s (C,), q, qdot (C, n)); ``samples``
    states per configuration and pair (module docstring of ``isocert.jobs.certify_brake``)."""
    if samples < 1:
        raise ModelError(f"certify: closed-loop samples = {samples}; pass >= 1")
    if not (np.isfinite(horizon_s) and horizon_s > 0.0):
        raise ModelError(f"certify: horizon {horizon_s} s; pass a positive time")
    if criterion not in ("contact", "safe_set"):
        raise ModelError(f"certify: criterion {criterion!r}; expected 'contact' or 'safe_set'")
    top = max(bound.max_speed_m_s, SEARCH_TOP_M_S if search_top_m_s is None else search_top_m_s)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 13]))
    drawn = draw_states(cell, safety, q, qdot, samples, bound.max_speed_m_s, top, rng)
    accel = bound.max_acceleration_m_s2
    # qp feasibility does not depend on the speed bound: classify every drawn state once.
    at_bound = [s for s in drawn.states if s.closing_speed <= bound.max_speed_m_s]
    verdicts = classify(cell, safety, at_bound, gammas, bound, horizon_s, criterion)
    extra = [s for s in drawn.states if s.closing_speed > bound.max_speed_m_s]
    extra_needing = [s for s in extra if not qp_feasible(cell, safety, s, gammas, accel)]
    check = rollout_check(cell, safety, accel, horizon_s, criterion)
    regions = []
    region_of = safety.pairs.region_index
    for ri, region in enumerate(cell.regions):
        mine = [v for v in verdicts if int(region_of[v.state.pair]) == ri]
        needing: list[BrakeState] = [v.state for v in mine if v.klass != "qp_feasible"]
        needing += [s for s in extra_needing if int(region_of[s.pair]) == ri]
        speed, at_top, at_zero = certified_speed(check, needing, top, tol_m_s)
        counts = tuple(sum(v.klass == k for v in mine) for k in CLASSES)
        regions.append(
            RegionEnvelope(
                region.id, len(mine), (counts[0], counts[1], counts[2]), speed, at_top, at_zero
            )
        )
    return ClosedLoop(
        bound=bound,
        criterion=criterion,
        horizon_s=float(horizon_s),
        dt_s=float(safety.settings.dt),
        search_top_m_s=float(top),
        drawn=len(drawn.states),
        inadmissible_at_bound=len(extra),
        above_v_up=drawn.above_v_up,
        outside_s=drawn.outside_s,
        given_up=drawn.given_up,
        verdicts=verdicts,
        config_t_s=tuple(float(t) for t in t_s),
        pair_names=cell.pair_names,
        regions=tuple(regions),
        worst=worst,
        per_configuration_and_pair=samples,
    )
