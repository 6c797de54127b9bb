"""``isocert analyze``: limits, safe sets and coverings of a cell, without simulating a person.

For every pair at the initial configuration: the bounds along u_s (eqs. 12, 13), the safe set
S, its covering, the coverage and the inner-approximation check. u_s points from the region's
position at t = 0 of ``human.motion`` to the control point (without a motion: straight down,
a person below the tool, said in the output).

With a task it also walks the nominal trajectory: v_max(t) and a_max(t) towards that static
person, how often the pair would be active, and a check that the filter with no person in
the cell leaves the nominal motion untouched (the two runs must be identical).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from isocert import __version__
from isocert.errors import CellError, ModelError
from isocert.files import atomic_write
from isocert.model.build import Cell
from isocert.safety.covering import Covering, CoveringCache, coverage, outside_points
from isocert.safety.safeset import SafeSetParams
from isocert.sim.scenario import make_filter, pair_spec, task_frame_index

DOWN = np.array([0.0, 0.0, -1.0])
SERIES_STRIDE = 10


@dataclass(frozen=True)
class PairAnalysis:
    pair: str
    params: SafeSetParams
    covering: Covering
    coverage: float
    outside_points: int
    direction_source: str
    effective_mass_kg: float | None  # configuration-dependent m_u along u_s (None: singular)

    def to_json(self) -> dict[str, Any]:
        p = self.params
        return {
            "pair": self.pair,
            "direction_source": self.direction_source,
            "configuration_effective_mass_kg": self.effective_mass_kg,
            "covering": {
                "reference": {
                    "v_pfl": p.v_pfl,
                    "v_max": p.v_max,
                    "v_cap": p.v_cap,
                    "a_max": p.a_max,
                    "a_max_clipped": p.a_max_clipped,
                    "v_star": p.v_star,
                    "v_up": p.v_up,
                    "d_max": p.d_max,
                    "braking": p.braking,
                    "set": p.kind,
                    "units": "m, m/s, m/s^2 (SI)",
                },
                "ellipses": self.covering.to_json(),
                "coverage": self.coverage,
                "outside_points": self.outside_points,
            },
        }


@dataclass(frozen=True)
class NominalProfile:
    """Along the nominal trajectory (towards a static person at the t = 0 positions)."""

    t: np.ndarray  # (T,) s
    v_max: np.ndarray  # (T, P) m/s
    a_max: np.ndarray  # (T, P) m/s^2
    d: np.ndarray  # (T, P) m
    active_fraction: tuple[float, ...]  # per pair
    unchanged_without_human: bool
    max_difference_rad: float

    def to_json(self, pairs: tuple[str, ...]) -> dict[str, Any]:
        return {
            "duration_s": float(self.t[-1]) if len(self.t) else 0.0,
            "pairs": [
                {
                    "pair": name,
                    "v_max_m_s": {
                        "min": float(self.v_max[:, i].min()),
                        "max": float(self.v_max[:, i].max()),
                    },
                    "a_max_m_s2": {
                        "min": float(self.a_max[:, i].min()),
                        "max": float(self.a_max[:, i].max()),
                    },
                    "min_distance_m": float(self.d[:, i].min()),
                    "would_be_active_fraction": self.active_fraction[i],
                    # Every SERIES_STRIDE-th control step (20 ms at the default 2 ms).
                    "series": {
                        "t_s": self.t[::SERIES_STRIDE].round(6).tolist(),
                        "v_max_m_s": self.v_max[::SERIES_STRIDE, i].round(6).tolist(),
                        "a_max_m_s2": self.a_max[::SERIES_STRIDE, i].round(6).tolist(),
                        "d_m": self.d[::SERIES_STRIDE, i].round(6).tolist(),
                    },
                }
                for i, name in enumerate(pairs)
            ],
            "filter_without_human": {
                "unchanged": self.unchanged_without_human,
                "max_joint_difference_rad": self.max_difference_rad,
            },
        }


#: Most pairs with their own safe-set figures (``AnalysisResult.figure_indices``).
MAX_PAIR_FIGURES = 6


@dataclass(frozen=True)
class AnalysisResult:
    cell: Cell
    pairs: tuple[PairAnalysis, ...]
    nominal: NominalProfile | None
    covering_build_s: float

    def to_json(self) -> dict[str, Any]:
        return {
            "isocert_version": __version__,
            "cell": {"name": self.cell.spec.name, "path": str(self.cell.path)},
            "robot": {
                "urdf": str(self.cell.urdf_path),
                "joints": list(self.cell.robot.joint_names),
                "moving_mass_kg": self.cell.moving_mass_kg,
                "robot_mass_kg": self.cell.robot_mass_kg,
                "robot_mass_source": self.cell.robot_mass_source,
            },
            "limits": [r.limits.to_json() for r in self.cell.regions],
            "pairs": [p.to_json() for p in self.pairs],
            "nominal_trajectory": None
            if self.nominal is None
            else self.nominal.to_json(self.cell.pair_names),
            "covering_build_time_s": self.covering_build_s,
            "robot_spheres": robot_spheres_json(self.cell),
            "figure_pairs": [self.pairs[i].pair for i in self.figure_indices()],
        }

    def figure_indices(self) -> list[int]:
        """Pairs that get their own Figs. 1, 3, 4: the first, then the nearest on the nominal
        task (smallest nominal distance), at most ``MAX_PAIR_FIGURES`` in all. A whole-body
        cell has hundreds of pairs; the table of analysis.json covers every one."""
        P = len(self.pairs)
        if P <= MAX_PAIR_FIGURES:
            return list(range(P))
        if self.nominal is None:
            return list(range(MAX_PAIR_FIGURES))
        near = np.argsort(self.nominal.d.min(axis=0), kind="stable")
        rest = [int(i) for i in near if int(i) != 0]
        return [0, *sorted(rest[: MAX_PAIR_FIGURES - 1])]


def robot_spheres_json(cell: Cell) -> dict[str, Any]:
    """The control points as spheres in their link frames, and how ``auto`` made them."""
    model = cell.sphere_model
    return {
        "points": [
            {
                "name": c.frame,
                "link": c.link or c.frame,
                "offset_m": list(c.offset_m),
                "radius_m": c.radius_m,
                "auto": c.auto,
            }
            for c in cell.control_points
        ],
        "auto": None
        if model is None
        else {
            "overshoot_m": model.overshoot_m,
            "overshoot_definition": "largest R - rho per sphere: rho is the radius of the "
            "smallest cylinder about the link's chain axis (through the sphere's centre) that "
            "holds the sphere's slab of the link geometry",
            "mesh_reader": model.mesh_reader,
            "links_without_geometry": list(model.links_without_geometry),
            "fixed_spheres_not_control_points": list(model.fixed_spheres),
            "links": [
                {
                    "link": link.link,
                    "source": link.source,
                    "shapes": list(link.shapes),
                    "spheres": len(link.spheres),
                    "max_overshoot_m": link.max_overshoot_m,
                    "end_bulge_m": link.end_bulge_m,
                    "surface_samples_inside": link.samples_checked,
                }
                for link in model.links
            ],
        },
    }


def _initial_human(cell: Cell) -> tuple[np.ndarray | None, str]:
    """Positions (R, 3) of the regions at t = 0, or None without a motion."""
    if cell.spec.human.motion is None:
        return None, "no human.motion: u_s = +z (a person straight below the control point)"
    from isocert.human import samples
    from isocert.sim.scenario import motion_source

    truth = samples(
        motion_source(cell, cell.spec.sim.seed),
        2 * cell.spec.controller.dt,
        cell.spec.controller.dt,
    )
    pos = truth.position[0]
    order = [truth.names.index(r.id) for r in cell.regions]
    return pos[order], "human.motion at t = 0"


def analyze_cell(
    cell: Cell, *, cache: CoveringCache | None = None, nominal: bool = True
) -> AnalysisResult:
    """Safe set and covering of every pair at the initial configuration, and the nominal walk."""
    cache = cache or CoveringCache(cell.spec.safety.ellipses)
    frame_ids, _ = task_frame_index(cell)
    safety = make_filter(cell, 1.0, enabled=True, solver="daqp", cache=cache)
    q0, zeros = cell.initial_q, np.zeros(cell.robot.n)
    kin = cell.robot.point_kinematics(q0, zeros, frame_ids)
    human0, source = _initial_human(cell)
    pr = pair_spec(cell)
    out = []
    for p, name in enumerate(cell.pair_names):
        c, r = int(pr.point_index[p]), int(pr.region_index[p])
        x_e = kin.position[c]
        x_h = x_e + DOWN if human0 is None else human0[r]
        if np.linalg.norm(x_e - x_h) < 1e-9:
            x_h = x_e + DOWN
        u_s = (x_e - x_h) / np.linalg.norm(x_e - x_h)
        uJ = u_s @ kin.jacobian[c]
        v_max = float(np.abs(uJ) @ cell.qdot_max)
        a_max = float(u_s @ kin.drift[c] + np.abs(uJ) @ cell.qddot_max)
        try:
            params = safety.safe_set(p, v_max, a_max)
            cov = cache.scaled(params)
        except ModelError as exc:
            raise CellError(str(cell.path), "safety", str(exc)) from None
        try:
            m_u: float | None = cell.robot.effective_mass(q0, frame_ids[c], u_s)
        except ModelError:
            m_u = None
        out.append(
            PairAnalysis(
                name, params, cov, coverage(cov, params), outside_points(cov, params), source, m_u
            )
        )
    walk = _nominal_profile(cell, cache, human0) if nominal and cell.spec.task else None
    return AnalysisResult(cell, tuple(out), walk, cache.build_seconds)


def _nominal_profile(cell: Cell, cache: CoveringCache, human0: np.ndarray | None) -> NominalProfile:
    from isocert.sim.loop import HumanTrack, KinematicPlant, run
    from isocert.sim.scenario import build_reference, run_spec

    dt = cell.spec.controller.dt
    frame_ids, task_point = task_frame_index(cell)
    reference = build_reference(cell, frame_ids, task_point)
    steps = round((reference.duration_s + 1.0) / dt)
    R = len(cell.regions)
    static = np.full((R, 3), 1e3) if human0 is None else human0
    far = np.full((steps, R, 3), 1e3)  # nobody in the cell
    zeros = np.zeros((steps, R, 3))
    here = np.broadcast_to(static, (steps, R, 3))

    def once(enabled: bool, human: np.ndarray) -> Any:
        safety = make_filter(cell, 15.0, enabled=enabled, solver="daqp", cache=cache)
        track = HumanTrack(human, zeros, human, zeros, zeros)
        spec = run_spec(cell, "nominal", steps, reference=reference)
        return run(spec, safety, track, KinematicPlant(dt))

    plain = once(False, far)
    filtered = once(True, far)
    n = min(len(plain.t), len(filtered.t))
    diff = float(np.max(np.abs(plain.q[:n] - filtered.q[:n]))) if n else 0.0
    monitored = once(False, np.ascontiguousarray(here))
    safety = make_filter(cell, 15.0, enabled=True, solver="daqp", cache=cache)
    active = []
    for p in range(len(cell.pair_names)):
        d_max = [
            safety.safe_set(p, float(vm), float(am)).d_max
            for vm, am in zip(monitored.v_max[:, p], monitored.a_max[:, p], strict=True)
        ]
        active.append(float(np.mean(monitored.d[:, p] <= np.array(d_max))))
    return NominalProfile(
        t=monitored.t,
        v_max=monitored.v_max,
        a_max=monitored.a_max,
        d=monitored.d,
        active_fraction=tuple(active),
        unchanged_without_human=diff == 0.0 and len(plain.t) == len(filtered.t),
        max_difference_rad=diff,
    )


def write_analysis(result: AnalysisResult, out: Path) -> list[Path]:
    """analysis.json, the paper's Figs. 1, 3, 4 (PNG + SVG) for every pair, and the robot
    with its control-point spheres (``robot_spheres.png``)."""
    from isocert.report.figures_safeset import figure_barrier, figure_covering, figure_safe_set
    from isocert.report.figures_spheres import figure_spheres

    out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(result.to_json(), indent=2, allow_nan=False) + "\n"
    written = [atomic_write(out / "analysis.json", text)]
    for i in result.figure_indices():
        pair = result.pairs[i]
        # The first pair's figures sit beside analysis.json; the others in pairs/<pair>/.
        folder = out if i == 0 else out / "pairs" / pair.pair.replace(":", "_")
        for make in (figure_safe_set, figure_covering, figure_barrier):
            written += list(make(pair.params, pair.covering, folder))
    written.append(figure_spheres(result.cell, out))  # what the filter protects
    return written
