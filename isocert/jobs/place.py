"""``isocert place``: put a recorded take in a cell so that one segment crosses the task
path while the robot is there (a deterministic grid search; data only).

The search keeps the cell's roll, pitch, scale and playback speed and varies:

- the yaw added about the vertical axis, every :data:`YAW_STEP_DEG` degrees;
- ``start_at`` (take time shown at run time 0), every :data:`START_STEP_S` seconds over the
  take (at most :data:`MAX_STARTS` values);
- the meeting time t* on the task reference (:data:`MEETINGS` times over one cycle).

For each (yaw, start_at, t*) the offset is the one that puts the segment on the task point
p_ref(t*) at run time t*, so the nominal closest approach is 0 at t*. A candidate is kept
only if the rest of the person stays clear of the robot: every other tracked segment keeps
at least :data:`BODY_CLEARANCE_M` horizontally from the robot base over the task, and the
person's floor moves by at most :data:`MAX_LIFT_M` from the cell's offset z. Among those,
the chosen one moves the floor least, then keeps the body farthest from the base, then
comes first in grid order (yaw, start_at, t*): no randomness, the same cell always gives
the same placement.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from isocert.errors import CellError, ModelError
from isocert.human.motion import Placement
from isocert.human.recorded import map_segments
from isocert.model.build import load_cell
from isocert.sim.scenario import (
    RecordedSpec,
    build_reference,
    placement_of,
    recorded_take,
    task_frame_index,
)

FloatArray = NDArray[np.float64]

YAW_STEP_DEG = 15.0
START_STEP_S = 0.5
MAX_STARTS = 60
MEETINGS = 40
BODY_CLEARANCE_M = 0.3
"""Smallest horizontal distance of the person's other segments from the robot base, m."""
MAX_LIFT_M = 0.5
"""Largest change of the person's floor height (offset z) from the cell's, m."""
SEARCH_DT_S = 0.01
"""Time step of the search and of the nominal check, s."""


@dataclass(frozen=True)
class PlaceResult:
    """A placement found by :func:`place_segment`.

    Attributes:
        cell: the cell file; segment: the take segment placed; regions: its region ids.
        placement: the placement found (yaw, start_at and offset from the search).
        closest_m: nominal closest approach (segment centre to task point), m, checked on
            the run grid at :data:`SEARCH_DT_S` with the cell's smoothing and gap filling.
        closest_at_s: run time of it, s; target_m: the target distance, m.
        body_clearance_m: smallest horizontal distance of the other segments from the
            base over the task, m; lift_m: change of offset z from the cell's, m.
        candidates: grid points tried; kept: those that kept the body clear.
    """

    cell: str
    segment: str
    regions: tuple[str, ...]
    placement: Placement
    closest_m: float
    closest_at_s: float
    target_m: float
    body_clearance_m: float
    lift_m: float
    candidates: int
    kept: int

    def block(self) -> dict[str, Any]:
        """The ``placement`` block to paste under ``human.motion``."""
        p = self.placement
        return {
            "offset": [round(x, 4) for x in p.offset],
            "rotation_rpy_deg": [round(x, 3) for x in p.rotation_rpy_deg],
            "start_at": round(p.start_at_s, 4),
            "delay": round(p.delay_s, 4),
            "scale": p.scale,
            "time_scale": p.time_scale,
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "cell": self.cell,
            "segment": self.segment,
            "regions": list(self.regions),
            "placement": self.block(),
            "closest_approach_m": self.closest_m,
            "closest_approach_run_time_s": self.closest_at_s,
            "target_distance_m": self.target_m,
            "meets_target": self.closest_m <= self.target_m,
            "body_clearance_m": self.body_clearance_m,
            "floor_change_m": self.lift_m,
            "search": {
                "yaw_step_deg": YAW_STEP_DEG,
                "start_at_step_s": START_STEP_S,
                "meeting_times": MEETINGS,
                "body_clearance_min_m": BODY_CLEARANCE_M,
                "floor_change_max_m": MAX_LIFT_M,
                "candidates": self.candidates,
                "kept": self.kept,
            },
            "closest_approach_definition": "nominal task point against the segment centre "
            f"(no filter, no sphere radii), every {SEARCH_DT_S:g} s",
        }


def place_segment(cell_path: Path, segment: str, target_m: float = 0.05) -> PlaceResult:
    """Search a placement of the cell's recorded take so that ``segment`` (a take segment
    or a region id) crosses the task path while the task point is there."""
    file = str(cell_path)
    if not (np.isfinite(target_m) and 0.0 < target_m < 10.0):
        raise CellError(file, "--target-distance", "a distance in m, > 0 and < 10")
    cell = load_cell(cell_path)
    m = cell.spec.human.motion
    if not isinstance(m, RecordedSpec):
        raise CellError(file, "human.motion.type", "a recorded take (vicon_csv, bvh, c3d, csv)")
    try:
        take, mapping = recorded_take(m, cell.path.parent)
    except ModelError as exc:
        raise CellError(file, "human.motion", str(exc)) from None
    name = mapping.get(segment, segment)
    if name not in take.segments:
        raise CellError(
            file,
            "--segment",
            f"a segment of the take or a region id of the cell ({len(take.segments)} "
            "segments; `isocert motion FILE` lists them)",
        )
    if cell.spec.task is None:
        raise CellError(file, "task", "a task to place the person against")
    frame_ids, task_point = task_frame_index(cell)
    reference = build_reference(cell, frame_ids, task_point)
    cycle = reference.duration_s
    run_t = np.arange(0.0, cycle + SEARCH_DT_S, SEARCH_DT_S)
    p_ref = np.asarray(reference.sample_many(run_t)[0])  # (T, 3)
    base = np.asarray(cell.robot.base_position, dtype=np.float64)
    cell_place = placement_of(m)
    tracked = [n for n in take.segments if take.missing_frames(n) < len(take.t)]
    try:
        motion = map_segments(take, {n: n for n in tracked}, max_gap_s=m.max_gap)
    except ModelError as exc:
        raise CellError(file, "human.motion", str(exc)) from None
    k_seg = tracked.index(name)
    others = [i for i, n in enumerate(tracked) if n != name]
    t0, t_end = motion.take_start_s, motion.take_end_s
    span = t_end - t0
    starts = np.arange(0.0, span, START_STEP_S)[:MAX_STARTS]
    meet = np.unique(np.linspace(0, len(run_t) - 1, MEETINGS).round().astype(int))
    yaws = np.arange(0.0, 360.0, YAW_STEP_DEG)
    roll, pitch, yaw0 = cell_place.rotation_rpy_deg
    best: tuple[tuple[float, float, int], dict[str, Any]] | None = None
    kept = 0
    for ys, yaw in enumerate(yaws):
        R = Rotation.from_euler("xyz", [roll, pitch, yaw0 + yaw], degrees=True).as_matrix()
        for ss, start in enumerate(starts):
            tau = np.clip(t0 + start + cell_place.time_scale * run_t, t0, t_end)
            local = motion.spline(tau).reshape(len(run_t), len(tracked), 3)
            world = cell_place.scale * local @ R.T  # (T, S, 3) before the offset
            offsets = p_ref[meet] - world[meet, k_seg]  # (K, 3)
            lift = np.abs(offsets[:, 2] - cell_place.offset[2])
            if others:
                body = world[:, others, :2]  # (T, S', 2)
                horiz = body[None] + offsets[:, None, None, :2] - base[:2]  # (K, T, S', 2)
                clearance = np.linalg.norm(horiz, axis=3).min(axis=(1, 2))
            else:
                clearance = np.full(len(meet), np.inf)
            ok = (clearance >= BODY_CLEARANCE_M) & (lift <= MAX_LIFT_M)
            kept += int(ok.sum())
            for j in np.flatnonzero(ok):
                order = ys * len(starts) * len(meet) + ss * len(meet) + int(j)
                key = (round(float(lift[j]), 3), -round(float(min(clearance[j], 1e3)), 3), order)
                if best is None or key < best[0]:
                    best = (
                        key,
                        {
                            "yaw": float(yaw0 + yaw),
                            "start": float(start),
                            "offset": offsets[j],
                            "clearance": float(min(clearance[j], 1e3)),
                            "lift": float(lift[j]),
                        },
                    )
    candidates = len(yaws) * len(starts) * len(meet)
    if best is None:
        raise CellError(
            file,
            "human.motion.placement",
            f"a placement where {name!r} reaches the task path while the rest of the person "
            f"stays {BODY_CLEARANCE_M:g} m from the robot base: none of {candidates} tried",
        )
    chosen = best[1]
    off = chosen["offset"]
    placement = Placement(
        offset=(float(off[0]), float(off[1]), float(off[2])),
        rotation_rpy_deg=(roll, pitch, chosen["yaw"]),
        start_at_s=chosen["start"],
        delay_s=0.0,
        scale=cell_place.scale,
        time_scale=cell_place.time_scale,
    )
    check = map_segments(take, {"segment": name}, placement, max_gap_s=m.max_gap)
    seg = check.sample(run_t).position[:, 0]
    distance = np.linalg.norm(seg - p_ref, axis=1)
    k = int(np.argmin(distance))
    regions = tuple(r for r, s in mapping.items() if s == name)
    return PlaceResult(
        cell=file,
        segment=name,
        regions=regions,
        placement=placement,
        closest_m=float(distance[k]),
        closest_at_s=float(run_t[k]),
        target_m=float(target_m),
        body_clearance_m=chosen["clearance"],
        lift_m=chosen["lift"],
        candidates=candidates,
        kept=kept,
    )
