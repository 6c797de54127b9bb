"""A recorded take seen from a cell: where its segments go relative to the robot and the
task path (data only; the picture is drawn by :mod:`isocert.report.motion_figure`).

:func:`take_in_cell` reads a motion file the way the cell reads it when the cell plays that
file (its unit, axes, placement, gap limit), or by its extension otherwise, and measures
each segment's closest approach to the task path: the smallest distance, over the take's
frames, between the segment and the nominal path of the task point (sampled at the
controller period, so the distance is exact to within half the path's step).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from isocert.errors import CellError, ModelError
from isocert.human.motion import Placement
from isocert.human.recorded import Unit
from isocert.human.summary import TakeSummary, read_take, summarize
from isocert.model.build import Cell, load_cell
from isocert.sim.scenario import (
    RecordedSpec,
    placement_of,
    recorded_take,
)

FloatArray = NDArray[np.float64]
REACH_SAMPLES = 2000
"""Random joint configurations (seed 0) used to estimate the robot's reach."""


@dataclass(frozen=True)
class Approach:
    """Closest approach of one segment to the task path.

    Attributes:
        segment: the segment; regions: the cell's region ids played by it ("" if none).
        distance_m: smallest segment-to-path distance over the take, m.
        take_time_s: take time of it, s; run_time_s: the run time showing that frame
            (None if the placement never shows it).
        segment_point, path_point: (3,) m, world frame, the two closest points.
    """

    segment: str
    regions: tuple[str, ...]
    distance_m: float
    take_time_s: float
    run_time_s: float | None
    segment_point: tuple[float, float, float]
    path_point: tuple[float, float, float]


@dataclass(frozen=True)
class CellView:
    """The cell around a take.

    Attributes:
        cell: the cell file; placed_by_cell: True when the cell plays this file and its
            placement was applied (else the take is shown as recorded).
        base: (3,) robot base, m; reach_m: largest distance from the base of any control
            point over :data:`REACH_SAMPLES` random joint configurations inside the limits.
        path: (N, 3) nominal task path, m (empty without a task).
        approaches: per segment, closest first.
    """

    cell: str
    placed_by_cell: bool
    base: FloatArray
    reach_m: float
    path: FloatArray
    approaches: tuple[Approach, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "cell": self.cell,
            "placed_by_cell": self.placed_by_cell,
            "robot_base_m": [float(x) for x in self.base],
            "reach_m": self.reach_m,
            "reach_definition": f"largest distance of a control point from the base over "
            f"{REACH_SAMPLES} random joint configurations (seed 0)",
            "closest_approach": [
                {
                    "segment": a.segment,
                    "regions": list(a.regions),
                    "distance_m": a.distance_m,
                    "take_time_s": a.take_time_s,
                    "run_time_s": a.run_time_s,
                    "segment_point_m": list(a.segment_point),
                    "path_point_m": list(a.path_point),
                }
                for a in self.approaches
            ],
        }


def robot_reach(cell: Cell, samples: int = REACH_SAMPLES, seed: int = 0) -> float:
    """Largest distance, m, of any control point from the robot base over ``samples``
    random configurations (uniform within the joint limits, clipped to +-pi)."""
    robot = cell.robot
    lo = np.maximum(np.asarray(robot.q_lower), -np.pi)
    hi = np.minimum(np.asarray(robot.q_upper), np.pi)
    rng = np.random.default_rng(seed)
    ids = [c.frame_id for c in cell.control_points]
    zeros = np.zeros(robot.n)
    base = np.asarray(robot.base_position)
    best = 0.0
    for q in rng.uniform(lo, hi, size=(samples, robot.n)):
        pos = np.asarray(robot.point_kinematics(q, zeros, ids).position)
        best = max(best, float(np.linalg.norm(pos - base, axis=1).max()))
    return best


def task_path(cell: Cell) -> FloatArray:
    """(N, 3) nominal path of the task point at the controller period, m (empty: no task)."""
    if cell.spec.task is None:
        return np.zeros((0, 3))
    from isocert.sim.plan import RunPlan

    return np.array(RunPlan.from_cell(cell).nominal_path)


def _same_file(cell: Cell, path: Path) -> bool:
    m = cell.spec.human.motion
    file = getattr(m, "file", None)
    return file is not None and (cell.path.parent / file).resolve() == path.resolve()


def _run_time(tau: float, take_start: float, placement: Placement) -> float | None:
    run = placement.delay_s + (tau - take_start - placement.start_at_s) / placement.time_scale
    return run if run >= placement.delay_s - 1e-12 else None


def take_in_cell(
    path: Path,
    cell_path: Path,
    *,
    unit: Unit | None = None,
    up_axis: Literal["y", "z"] = "y",
    euler: Literal["intrinsic", "extrinsic"] = "intrinsic",
    rotation_order: str | None = None,
) -> tuple[TakeSummary, CellView]:
    """The take at ``path`` summarised, and seen from the cell at ``cell_path``."""
    cell = load_cell(cell_path)
    placed = _same_file(cell, path)
    m = cell.spec.human.motion
    regions: dict[str, list[str]] = {}
    try:
        if placed and isinstance(m, RecordedSpec):
            take, mapping = recorded_take(m, cell.path.parent)
            placement, max_gap = placement_of(m), m.max_gap
            for region, name in mapping.items():
                regions.setdefault(name, []).append(region)
        else:
            take = read_take(
                path, unit=unit, up_axis=up_axis, euler=euler, rotation_order=rotation_order
            )
            placement, max_gap = Placement(), 0.1
        summary = summarize(take, placement, max_gap_s=max_gap)
    except ModelError as exc:
        raise CellError(str(path), "", str(exc)) from None
    path_points = task_path(cell)
    approaches: list[Approach] = []
    if len(path_points):
        tree = cKDTree(path_points)
        t = np.asarray(take.t)
        local = summary.motion.spline(t).reshape(len(t), len(summary.segments), 3)
        world = placement.position(local)
        for i, seg in enumerate(summary.segments):
            dist, idx = tree.query(world[:, i])
            k = int(np.argmin(dist))
            seg_point, path_point = world[k, i], path_points[int(idx[k])]
            approaches.append(
                Approach(
                    segment=seg.name,
                    regions=tuple(regions.get(seg.name, ())),
                    distance_m=float(dist[k]),
                    take_time_s=float(t[k]),
                    run_time_s=_run_time(float(t[k]), float(t[0]), placement),
                    segment_point=(float(seg_point[0]), float(seg_point[1]), float(seg_point[2])),
                    path_point=(float(path_point[0]), float(path_point[1]), float(path_point[2])),
                )
            )
    approaches.sort(key=lambda a: a.distance_m)
    view = CellView(
        cell=str(cell_path),
        placed_by_cell=placed,
        base=np.asarray(cell.robot.base_position, dtype=np.float64),
        reach_m=robot_reach(cell),
        path=path_points,
        approaches=tuple(approaches),
    )
    return summary, view
