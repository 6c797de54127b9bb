"""What ``isocert certify`` returns: the sampled states, per-pair results, covering checks.

Frozen dataclasses with read-only arrays (NaN or inf in a state array is a bug and raises);
``Certificate.to_json`` is the ``certificate.json`` layout. Made by ``isocert.jobs.certify``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError
from isocert.jobs.certify_closed import ClosedLoop
from isocert.safety.covering import Key

FloatArray = NDArray[np.float64]

#: Edges of S a state can be nearest to: the real ones (contact wall d = 0, braking curve
#: v = -B(d)) and the artificial ones (v = v_up, d = d_max).
EDGES = ("contact", "braking", "v_up", "d_max")


@dataclass(frozen=True)
class Configurations:
    """Robot states to certify: times t_s (C,) s, q (C, n) rad, qdot (C, n) rad/s."""

    t_s: FloatArray
    q: FloatArray
    qdot: FloatArray
    source: str

    def __post_init__(self) -> None:
        C = self.t_s.shape[0]
        if C == 0 or self.q.shape[0] != C or self.qdot.shape != self.q.shape:
            raise ModelError(
                f"configurations: need C >= 1 states with t (C,), q and qdot (C, n); got "
                f"{self.t_s.shape}, {self.q.shape}, {self.qdot.shape}"
            )
        for name in ("t_s", "q", "qdot"):
            arr = np.array(getattr(self, name), dtype=float)
            if not np.all(np.isfinite(arr)):
                raise ModelError(f"configurations: {name} contains NaN or inf")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


@dataclass(frozen=True)
class StateSamples:
    """Every sampled state (M of them; G gammas), read-only arrays.

    Attributes:
        config: index into the configurations (M,).
        pair: the pair whose covering boundary the state was drawn near (M,).
        d, v_rel: the state (M,) in m and m/s; h: its barrier (M,).
        scale: the ellipse-boundary shrink factor it was drawn with (M,).
        v_max, a_max: the pair's bounds along u_s (M,) m/s, m/s^2 (a_max before clipping).
        human_position, human_velocity: the realised region point (M, 3) m, m/s.
        u_a_h: the human's acceleration along u_s (M,) m/s^2.
        achievable: max over the box of phi qddot of the pair's own row (M,) 1/s.
        required: -beta - gamma h (M, G) 1/s.
        margin: achievable - required (M, G) 1/s; < 0 is infeasible.
        rows: rows the filter enforces at the state (M,) (the pair's own plus others).
        joint_margin: LP margin with all those rows (M, G) 1/s (= margin for one row;
            0 for fallback states, which solve no QP).
        fallback: another pair of the region is a hazard: the filter brakes (M,) bool.
        enforced: the filter enforces the pair's own row, i.e. v_rel <= v_up (M,) bool.
        edge: index into ``EDGES`` of the edge of S nearest the state (M,), in the
            normalised plane (d / d_b, v / w) of ``isocert.safety.covering``.
    """

    config: NDArray[np.intp]
    pair: NDArray[np.intp]
    d: FloatArray
    v_rel: FloatArray
    h: FloatArray
    scale: FloatArray
    v_max: FloatArray
    a_max: FloatArray
    human_position: FloatArray
    human_velocity: FloatArray
    u_a_h: FloatArray
    achievable: FloatArray
    required: FloatArray
    margin: FloatArray
    rows: NDArray[np.intp]
    joint_margin: FloatArray
    fallback: NDArray[np.bool_]
    enforced: NDArray[np.bool_]
    edge: NDArray[np.intp]

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            arr = np.array(getattr(self, name))
            if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
                raise ModelError(f"certificate: {name} contains NaN or inf (a bug)")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


@dataclass(frozen=True)
class WorstCase:
    """One of the least feasible states of a pair at one gamma (SI units)."""

    margin_per_s: float
    achievable_per_s: float
    required_per_s: float
    t_s: float
    q: tuple[float, ...]
    qdot: tuple[float, ...]
    d_m: float
    v_rel_m_s: float
    h: float
    nearest_edge: str
    v_max_m_s: float
    a_max_m_s2: float
    human_position_m: tuple[float, float, float]
    human_velocity_m_s: tuple[float, float, float]
    rows: int

    def to_json(self) -> dict[str, Any]:
        return dict(vars(self))


@dataclass(frozen=True)
class PairResult:
    """Feasibility of one pair's row at one gamma over its sampled states."""

    pair: str
    gamma: float
    states: int
    skipped: int  # draws with no boundary arc within 0 < d <= min(d_max, max_distance_m)
    infeasible: int
    min_margin_per_s: float
    multi_row_states: int
    joint_infeasible: int
    fallback_states: int
    not_enforced: int  # states with v_rel > v_up: the filter enforces no row there
    by_edge: tuple[tuple[str, int, int], ...]  # (edge, states, infeasible) per EDGES entry
    worst: tuple[WorstCase, ...]

    @property
    def enforced_states(self) -> int:
        return self.states - self.not_enforced

    @property
    def fraction_infeasible(self) -> float:
        """Infeasible share of the states whose row the filter enforces."""
        n = self.enforced_states
        return self.infeasible / n if n else 0.0

    def to_json(self) -> dict[str, Any]:
        return {
            "pair": self.pair,
            "gamma": self.gamma,
            "states": self.states,
            "not_enforced": self.not_enforced,
            "skipped_draws": self.skipped,
            "infeasible": self.infeasible,
            "fraction_infeasible": self.fraction_infeasible,
            "min_margin_per_s": self.min_margin_per_s,
            "joint": {
                "multi_row_states": self.multi_row_states,
                "infeasible": self.joint_infeasible,
                "fallback_states": self.fallback_states,
            },
            "by_nearest_edge": {e: {"states": n, "infeasible": k} for e, n, k in self.by_edge},
            "worst": [w.to_json() for w in self.worst],
        }


@dataclass(frozen=True)
class CoveringCheck:
    """Inner-approximation check of one normalised covering (cache key) used by the states.

    ``outside_normalised`` counts boundary samples outside the real edges of the key's
    rounded shape (which contains every S the key serves); ``outside_si`` and
    ``coverage_si`` are those of the SI covering of the first state that used it."""

    key: Key
    uses: int  # (state, pair) evaluations that used it
    outside_normalised: int
    coverage: float
    outside_si: int
    coverage_si: float

    def to_json(self) -> dict[str, Any]:
        return {
            "key": list(self.key),
            "uses": self.uses,
            "outside_points_normalised": self.outside_normalised,
            "coverage": self.coverage,
            "outside_points_si": self.outside_si,
            "coverage_si": self.coverage_si,
        }


@dataclass(frozen=True)
class CertifySettings:
    """How the states were sampled (SI units)."""

    samples: int  # states per configuration and pair
    seed: int
    scales: tuple[float, float]  # ellipse-boundary shrink factors, sampled uniformly
    tangential_speed_m_s: float  # upper end of the tangential relative speed, sampled uniformly
    max_distance_m: float  # states farther from the robot point are not drawn
    human_acceleration_m_s2: float  # along u_s, with the sign that hurts the row
    gammas: tuple[float, ...]
    boundary_samples: int  # per ellipse, for outside_points
    coverage_columns: int
    worst: int  # worst cases kept per pair and gamma


@dataclass(frozen=True)
class Certificate:
    """The sampled feasibility certificate of a cell (``certify``)."""

    cell: str
    path: str
    pairs: tuple[str, ...]
    settings: CertifySettings
    configurations: Configurations
    states: StateSamples
    results: tuple[PairResult, ...]
    coverings: tuple[CoveringCheck, ...]
    closed_loop: ClosedLoop | None = None

    @property
    def infeasible(self) -> int:
        return sum(r.infeasible for r in self.results)

    @property
    def not_enforced(self) -> int:
        """Sampled states (not per gamma) separating faster than v_up: no row enforced."""
        return int(np.count_nonzero(~self.states.enforced))

    @property
    def fraction_infeasible(self) -> float:
        """Infeasible share of the (state, gamma) checks whose row the filter enforces."""
        total = sum(r.enforced_states for r in self.results)
        return self.infeasible / total if total else 0.0

    @property
    def outside_points(self) -> int:
        return sum(c.outside_normalised + c.outside_si for c in self.coverings)

    @property
    def zcbf_passed(self) -> bool:
        """ZCBF-only: no sampled state without an admissible qddot."""
        joint = sum(r.joint_infeasible for r in self.results)
        return self.infeasible == 0 and joint == 0

    @property
    def passed(self) -> bool:
        """No covering outside S, and the closed loop (QP or brake) certifies every sampled
        state at the human bound; without a closed-loop part, the ZCBF-only rule."""
        if self.outside_points:
            return False
        if self.closed_loop is not None:
            return self.closed_loop.passed
        return self.zcbf_passed

    def to_json(self) -> dict[str, Any]:
        s = self.settings
        cov = [c.coverage for c in self.coverings]
        return {
            "cell": self.cell,
            "path": self.path,
            "passed": self.passed,
            "pairs": list(self.pairs),
            "settings": {
                "samples_per_configuration_and_pair": s.samples,
                "seed": s.seed,
                "ellipse_scales": list(s.scales),
                "tangential_speed_max_m_s": s.tangential_speed_m_s,
                "max_distance_m": s.max_distance_m,
                "human_acceleration_m_s2": s.human_acceleration_m_s2,
                "gammas": list(s.gammas),
                "boundary_samples_per_ellipse": s.boundary_samples,
                "coverage_columns": s.coverage_columns,
            },
            "configurations": {
                "source": self.configurations.source,
                "count": int(self.configurations.t_s.shape[0]),
                "t_s": self.configurations.t_s.tolist(),
            },
            "closed_loop": None if self.closed_loop is None else self.closed_loop.to_json(),
            "zcbf_feasibility": {
                "what": "ZCBF-only: the QP row alone, without the fallback brake",
                "passed": self.zcbf_passed,
                "states": int(self.states.d.shape[0]),
                "not_enforced": self.not_enforced,
                "infeasible": self.infeasible,
                "fraction_infeasible": self.fraction_infeasible,
            },
            "states": int(self.states.d.shape[0]),
            "not_enforced": self.not_enforced,
            "infeasible": self.infeasible,
            "fraction_infeasible": self.fraction_infeasible,
            "results": [r.to_json() for r in self.results],
            "coverings": {
                "checked": len(self.coverings),
                "outside_points": self.outside_points,
                "min_coverage": min(cov) if cov else None,
                "checks": [c.to_json() for c in self.coverings],
            },
        }
