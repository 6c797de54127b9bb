"""analysis.json as typed, frozen objects: what ``isocert analyze`` (and ``simulate``) write
and what the verdict (covering checks) and the report (cell, coverings, nominal path) read.

One name per quantity, with its unit: the JSON keys stay as they are (the file is a public
interface), the attributes carry the unit (``v_pfl_m_s`` for the key ``v_pfl`` of a
covering's reference). ``from_json`` reads a value already validated against
``isocert.results.schemas.ANALYSIS_SCHEMA`` (``load_analysis``) and raises ``ReportError``
naming the key path if a key it needs is missing anyway; ``to_json`` gives back the same
keys in the same order (``Analysis.from_json(d).to_json() == d``), so writer and readers
share these classes. ``limits`` (shared with results.json) and ``robot_spheres`` are kept as
JSON values: the region limits are read by ``isocert.evidence.verdict_limits``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from isocert.results.io import ReportError

JsonObject = Mapping[str, Any]


def _at(obj: Any, key: str, where: str) -> Any:
    """``obj[key]``, or a ReportError naming the key path ``where/key``."""
    if not isinstance(obj, Mapping) or key not in obj:
        raise ReportError(
            f"analysis.json: {where}/{key}: missing; re-run `isocert analyze` with this isocert"
        )
    return obj[key]


@dataclass(frozen=True)
class SafeSetReference:
    """The safe set of a pair at the initial configuration (``covering.reference``), SI.

    Attributes (JSON key in brackets):
        v_pfl_m_s [v_pfl], v_max_m_s [v_max], v_cap_m_s [v_cap], v_star_m_s [v_star],
        v_up_m_s [v_up]: speeds along u_s [m/s]; a_max_m_s2 [a_max]: braking bound
        [m/s^2] (``a_max_clipped``: raised to the floor); d_max_m [d_max] [m];
        braking: "paper" | "kinematic"; set_kind [set]: "paper" | "extended".
    """

    v_pfl_m_s: float
    v_max_m_s: float
    v_cap_m_s: float
    a_max_m_s2: float
    a_max_clipped: bool
    v_star_m_s: float
    v_up_m_s: float
    d_max_m: float
    braking: str
    set_kind: str
    units: str = "m, m/s, m/s^2 (SI)"

    @classmethod
    def from_json(cls, d: JsonObject, where: str) -> SafeSetReference:
        return cls(
            v_pfl_m_s=float(_at(d, "v_pfl", where)),
            v_max_m_s=float(_at(d, "v_max", where)),
            v_cap_m_s=float(_at(d, "v_cap", where)),
            a_max_m_s2=float(_at(d, "a_max", where)),
            a_max_clipped=bool(_at(d, "a_max_clipped", where)),
            v_star_m_s=float(_at(d, "v_star", where)),
            v_up_m_s=float(_at(d, "v_up", where)),
            d_max_m=float(_at(d, "d_max", where)),
            braking=str(_at(d, "braking", where)),
            set_kind=str(_at(d, "set", where)),
            units=str(_at(d, "units", where)),
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "v_pfl": self.v_pfl_m_s,
            "v_max": self.v_max_m_s,
            "v_cap": self.v_cap_m_s,
            "a_max": self.a_max_m_s2,
            "a_max_clipped": self.a_max_clipped,
            "v_star": self.v_star_m_s,
            "v_up": self.v_up_m_s,
            "d_max": self.d_max_m,
            "braking": self.braking,
            "set": self.set_kind,
            "units": self.units,
        }


@dataclass(frozen=True)
class CoveringSummary:
    """A pair's ellipse covering: its safe set, the ellipses (normalised D, V, a, b as
    written by ``Covering.to_json``), the fraction of S covered and the boundary samples
    outside S (an inner approximation has none)."""

    reference: SafeSetReference
    ellipses: tuple[JsonObject, ...]
    coverage: float
    outside_points: int

    @classmethod
    def from_json(cls, d: JsonObject, where: str) -> CoveringSummary:
        return cls(
            reference=SafeSetReference.from_json(_at(d, "reference", where), f"{where}/reference"),
            ellipses=tuple(_at(d, "ellipses", where)),
            coverage=float(_at(d, "coverage", where)),
            outside_points=int(_at(d, "outside_points", where)),
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "reference": self.reference.to_json(),
            "ellipses": [dict(e) for e in self.ellipses],
            "coverage": self.coverage,
            "outside_points": self.outside_points,
        }


@dataclass(frozen=True)
class PairRecord:
    """One robot/person pair (``<control point>:<region>``) of analysis.json.

    ``configuration_effective_mass_kg``: the robot's effective mass m_u along u_s at the
    initial configuration [kg], None where the configuration is singular."""

    pair: str
    direction_source: str
    configuration_effective_mass_kg: float | None
    covering: CoveringSummary

    @classmethod
    def from_json(cls, d: JsonObject, where: str) -> PairRecord:
        m_u = _at(d, "configuration_effective_mass_kg", where)
        return cls(
            pair=str(_at(d, "pair", where)),
            direction_source=str(_at(d, "direction_source", where)),
            configuration_effective_mass_kg=None if m_u is None else float(m_u),
            covering=CoveringSummary.from_json(_at(d, "covering", where), f"{where}/covering"),
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "pair": self.pair,
            "direction_source": self.direction_source,
            "configuration_effective_mass_kg": self.configuration_effective_mass_kg,
            "covering": self.covering.to_json(),
        }


@dataclass(frozen=True)
class RobotRecord:
    """The robot as analysed: URDF path, actuated joints, moving mass M [kg], the robot
    mass m_r [kg] used for v_PFL and where m_r comes from."""

    urdf: str
    joints: tuple[str, ...]
    moving_mass_kg: float
    robot_mass_kg: float
    robot_mass_source: str

    @classmethod
    def from_json(cls, d: JsonObject, where: str) -> RobotRecord:
        return cls(
            urdf=str(_at(d, "urdf", where)),
            joints=tuple(str(j) for j in _at(d, "joints", where)),
            moving_mass_kg=_at(d, "moving_mass_kg", where),
            robot_mass_kg=_at(d, "robot_mass_kg", where),
            robot_mass_source=str(_at(d, "robot_mass_source", where)),
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "urdf": self.urdf,
            "joints": list(self.joints),
            "moving_mass_kg": self.moving_mass_kg,
            "robot_mass_kg": self.robot_mass_kg,
            "robot_mass_source": self.robot_mass_source,
        }


@dataclass(frozen=True)
class SpeedRange:
    """The smallest and largest value of a bound along the nominal path (unit: the key's)."""

    min: float
    max: float

    @classmethod
    def from_json(cls, d: JsonObject, where: str) -> SpeedRange:
        return cls(float(_at(d, "min", where)), float(_at(d, "max", where)))

    def to_json(self) -> dict[str, float]:
        return {"min": self.min, "max": self.max}


@dataclass(frozen=True)
class NominalPair:
    """One pair along the nominal trajectory, toward a person standing at their t = 0
    positions: v_max [m/s] and a_max [m/s^2] ranges, the closest distance [m], the fraction
    of the path within d_max, and every tenth step's series (kept as written)."""

    pair: str
    v_max_m_s: SpeedRange
    a_max_m_s2: SpeedRange
    min_distance_m: float
    would_be_active_fraction: float
    series: JsonObject

    @classmethod
    def from_json(cls, d: JsonObject, where: str) -> NominalPair:
        return cls(
            pair=str(_at(d, "pair", where)),
            v_max_m_s=SpeedRange.from_json(_at(d, "v_max_m_s", where), f"{where}/v_max_m_s"),
            a_max_m_s2=SpeedRange.from_json(_at(d, "a_max_m_s2", where), f"{where}/a_max_m_s2"),
            min_distance_m=float(_at(d, "min_distance_m", where)),
            would_be_active_fraction=float(_at(d, "would_be_active_fraction", where)),
            series=_at(d, "series", where),
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "pair": self.pair,
            "v_max_m_s": self.v_max_m_s.to_json(),
            "a_max_m_s2": self.a_max_m_s2.to_json(),
            "min_distance_m": self.min_distance_m,
            "would_be_active_fraction": self.would_be_active_fraction,
            "series": self.series,
        }


@dataclass(frozen=True)
class NominalTrajectory:
    """The bounds along the nominal path (``nominal_trajectory``): duration [s], per pair,
    and whether the filter leaves the path unchanged without a person."""

    duration_s: float
    pairs: tuple[NominalPair, ...]
    filter_without_human: JsonObject

    @classmethod
    def from_json(cls, d: JsonObject, where: str) -> NominalTrajectory:
        pairs = _at(d, "pairs", where)
        return cls(
            duration_s=float(_at(d, "duration_s", where)),
            pairs=tuple(
                NominalPair.from_json(p, f"{where}/pairs/{i}") for i, p in enumerate(pairs)
            ),
            filter_without_human=_at(d, "filter_without_human", where),
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "duration_s": self.duration_s,
            "pairs": [p.to_json() for p in self.pairs],
            "filter_without_human": self.filter_without_human,
        }


@dataclass(frozen=True)
class Analysis:
    """analysis.json: the cell (name, path), the robot, the region limits, every pair's
    safe set and covering, the nominal path's bounds (None when not computed), the covering
    build time [s] and the control points as spheres."""

    isocert_version: str
    cell_name: str
    cell_path: str
    robot: RobotRecord
    limits: tuple[JsonObject, ...]
    pairs: tuple[PairRecord, ...]
    nominal_trajectory: NominalTrajectory | None
    covering_build_time_s: float
    robot_spheres: JsonObject | None
    #: Pairs with their own Figs. 1, 3, 4; None (an older analysis.json): every pair.
    figure_pairs: tuple[str, ...] | None = None

    @classmethod
    def from_json(cls, d: JsonObject) -> Analysis:
        cell = _at(d, "cell", "")
        nominal = d.get("nominal_trajectory")
        pairs: Sequence[JsonObject] = _at(d, "pairs", "")
        return cls(
            isocert_version=str(_at(d, "isocert_version", "")),
            cell_name=str(_at(cell, "name", "/cell")),
            cell_path=str(_at(cell, "path", "/cell")),
            robot=RobotRecord.from_json(_at(d, "robot", ""), "/robot"),
            limits=tuple(_at(d, "limits", "")),
            pairs=tuple(PairRecord.from_json(p, f"/pairs/{i}") for i, p in enumerate(pairs)),
            nominal_trajectory=None
            if nominal is None
            else NominalTrajectory.from_json(nominal, "/nominal_trajectory"),
            covering_build_time_s=float(d.get("covering_build_time_s", 0.0)),
            robot_spheres=d.get("robot_spheres"),
            figure_pairs=None
            if d.get("figure_pairs") is None
            else tuple(str(x) for x in d["figure_pairs"]),
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "isocert_version": self.isocert_version,
            "cell": {"name": self.cell_name, "path": self.cell_path},
            "robot": self.robot.to_json(),
            "limits": [dict(x) for x in self.limits],
            "pairs": [p.to_json() for p in self.pairs],
            "nominal_trajectory": None
            if self.nominal_trajectory is None
            else self.nominal_trajectory.to_json(),
            "covering_build_time_s": self.covering_build_time_s,
            "robot_spheres": self.robot_spheres,
        } | ({} if self.figure_pairs is None else {"figure_pairs": list(self.figure_pairs)})
