"""Drawing the variants of the stress test (``isocert.jobs.stress``): random reaching in a box
around the task path, or a recorded take with a random placement; each a complete cell file.
Deterministic: one ``SeedSequence`` child per sample index."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from isocert.errors import CellError, ModelError
from isocert.model.build import Cell
from isocert.model.cell import parse_cell

if TYPE_CHECKING:
    from isocert.jobs.stress import StressSettings, Take

FloatArray = NDArray[np.float64]

#: Clearance between every region sphere and every control-point sphere at t = 0 [m]: no
#: sample starts in contact (a contact at t = 0 has no impact the robot could have avoided).
START_CLEARANCE_M = 0.05
#: Redraws of a sample whose person starts too close to the robot before giving up.
MAX_START_REDRAWS = 50


def draw_variants(cell: Cell, settings: StressSettings) -> list[tuple[int, str, dict[str, Any]]]:
    """(seed, kind, cell file content) of every sample, in index order (module docstring)."""
    from isocert.sim.plan import RunPlan

    path = RunPlan.from_cell(cell).nominal_path  # (T, 3) m, every control step
    takes = [_TakeInfo.read(t, cell) for t in settings.takes]
    base = cell.spec.model_dump(mode="json")
    base["robot"]["urdf"] = str(cell.urdf_path)
    base["sim"]["methods"] = ["zcbf"]
    base["sim"]["duration"] = settings.duration_s
    base["safety"]["gamma"] = list(settings.gammas)
    offsets = _offsets(cell)
    out = []
    children = np.random.SeedSequence(settings.seed).spawn(settings.samples)
    for index, child in enumerate(children):
        rng = np.random.default_rng(child)
        for _ in range(MAX_START_REDRAWS):
            seed = int(rng.integers(0, 2**31 - 1))
            if takes and rng.random() < settings.recorded_fraction:
                take = takes[int(rng.integers(0, len(takes)))]
                kind, motion = take.name, take.motion(rng, path, settings)
            else:
                kind, motion = "random_reaching", _reaching(rng, path, settings, seed, offsets)
            variant = json.loads(json.dumps(base))
            variant["human"]["motion"] = motion
            variant["sim"]["seed"] = seed
            if _start_clear(cell, variant, seed, settings.start_clearance_m):
                break
        else:
            raise ModelError(
                f"stress: sample {index}: {MAX_START_REDRAWS} draws all started the person "
                f"within {settings.start_clearance_m} m of a control point; widen the reaching "
                "box (reaching_margin_m) or move the task path"
            )
        variant["name"] = f"{cell.spec.name[:32]}-stress-{settings.seed}-{index}"  # a safe name
        out.append((seed, kind, variant))
    return out


def draw_bound(cell: Cell) -> dict[str, float]:
    """The declared human acceleration bound of ``cell`` as a StressSettings field."""
    return {"human_max_acceleration_m_s2": float(cell.spec.human.max_acceleration)}


def _start_clear(cell: Cell, variant: dict[str, Any], seed: int, clearance: float) -> bool:
    """Every region sphere starts at least ``clearance`` m from every control-point sphere
    (at the robot's initial configuration)."""
    from isocert.sim.scenario import motion_source

    try:
        v = dataclasses.replace(cell, spec=parse_cell(variant, str(cell.path)))
        source = motion_source(v, seed)
        at0 = source.sample(np.zeros(1)).position[0]  # (R, 3), the source's order
    except (CellError, ModelError):
        return True  # the run itself reports the problem
    ids = [c.frame_id for c in cell.control_points]
    kin = cell.robot.point_kinematics(cell.initial_q, np.zeros(cell.robot.n), ids)
    names = list(source.names)
    for c, point in enumerate(cell.control_points):
        for region in cell.regions:
            gap = float(np.linalg.norm(kin.position[c] - at0[names.index(region.id)]))
            if gap - point.radius_m - region.radius_m < clearance:
                return False
    return True


def _offsets(cell: Cell) -> dict[str, list[float]]:
    """The cell's own offsets of the regions from the moving point (synthetic motions)."""
    offsets = getattr(cell.spec.human.motion, "offsets", None) or {}
    return {k: [float(x) for x in v] for k, v in offsets.items()}


def _reaching(
    rng: np.random.Generator,
    path: FloatArray,
    s: StressSettings,
    seed: int,
    offsets: dict[str, list[float]],
) -> dict[str, Any]:
    lo = path.min(axis=0) - s.reaching_margin_m
    hi = path.max(axis=0) + s.reaching_margin_m
    v_lo, v_hi = s.reaching_speed_m_s
    a_max: float | None = None
    bound = s.human_max_speed_m_s
    if bound is not None:
        beyond = s.beyond_bound and rng.random() < 0.5
        if beyond:  # beyond the declared bound: their own group in the verdict
            v_lo, v_hi = bound, max(v_hi, 1.5 * bound)
        else:
            v_lo, v_hi = min(v_lo, 0.5 * bound), min(v_hi, bound)
            a_max = s.human_max_acceleration_m_s2
    motion = {
        "type": "random_reaching",
        "box_min": [float(x) for x in lo],
        "box_max": [float(x) for x in hi],
        "v_max": float(rng.uniform(v_lo, v_hi)),
        "seed": seed,
        "offsets": offsets,
    }
    if a_max is not None:
        motion["a_max"] = float(a_max)
    return motion


@dataclass(frozen=True)
class _TakeInfo:
    take: Take
    name: str
    anchor: FloatArray  # mean position of the anchor segment, take frame [m]
    duration_s: float

    @staticmethod
    def read(t: Take, cell: Cell) -> _TakeInfo:
        from isocert.human import read_vicon_csv

        ids = [r.id for r in cell.regions]
        missing = sorted(set(ids) - set(t.segments))
        if missing:
            raise CellError(
                str(t.file), "segments", f"a segment for every region of the cell; none for "
                f"{missing}"
            )  # fmt: skip
        try:
            rec = read_vicon_csv(t.file)
        except ModelError as exc:
            raise CellError(str(t.file), "", str(exc)) from None
        segment = t.anchor or t.segments[ids[0]]
        if segment not in rec.segments:
            raise CellError(
                str(t.file), "anchor", f"a segment of the take ({sorted(rec.segments)}); "
                f"got {segment!r}"
            )  # fmt: skip
        pos = rec.segments[segment]
        tracked = ~np.isnan(pos).any(axis=1)
        if not tracked.any():
            raise CellError(str(t.file), "anchor", f"segment {segment!r} is never tracked")
        name = f"{t.file.parent.name}/{t.file.name}"
        duration = float(rec.t[-1] - rec.t[0])
        return _TakeInfo(t, name, pos[tracked].mean(axis=0), duration)

    def motion(
        self, rng: np.random.Generator, path: FloatArray, s: StressSettings
    ) -> dict[str, Any]:
        roll, pitch, yaw0 = self.take.rotation_rpy_deg
        yaw = float(rng.uniform(*s.yaw_deg))
        time_scale = float(rng.uniform(*s.time_scale))
        target = path[int(rng.integers(0, path.shape[0]))] + rng.uniform(
            -s.placement_spread_m, s.placement_spread_m, size=3
        )
        rpy = np.radians([roll, pitch, yaw0 + yaw])
        offset = target - _rotation(rpy) @ self.anchor
        # Start anywhere in the take that leaves a full horizon of it (take time skipped).
        room = max(self.duration_s - s.duration_s * time_scale, 0.0)
        start_at = float(rng.uniform(0.0, room))
        return {
            "type": "vicon_csv",
            "file": str(self.take.file),
            "segments": dict(self.take.segments),
            "placement": {
                "offset": [float(x) for x in offset],
                "rotation_rpy_deg": [float(roll), float(pitch), float(yaw0 + yaw)],
                "start_at": start_at,
                "scale": 1.0,
                "time_scale": time_scale,
            },
            "max_gap": self.take.max_gap,
        }


def _rotation(rpy: FloatArray) -> FloatArray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (the Placement convention)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    out: FloatArray = rz @ ry @ rx
    return out


# --------------------------------------------------------------------------- running
