"""The ``human`` section of the cell file: body regions, sensing, and the person's motion
(synthetic or recorded). Part of the schema of :mod:`isocert.model.cell`. Units are SI."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator

from isocert.model.cell_types import (
    MAX_SEED,
    SAFE_NAME_RULE,
    Between,
    Degrees3,
    Distance,
    Radius,
    Real,
    SafeName,
    Seconds,
    Seed,
    Speed,
    Vector3,
)
from isocert.model.cell_types import StrictModel as _Strict


class RegionLimitsSpec(_Strict):
    force: Annotated[Real, Between(0.0, 1e4, "N", open_lo=True)] | None = Field(
        None, description="F_max, N, the permissible force for this contact type, used as is."
    )
    stiffness: Annotated[Real, Between(0.0, 1e8, "N/m", open_lo=True)] | None = Field(
        None, description="k, N/m."
    )
    mass: Annotated[Real, Between(0.0, 500.0, "kg", open_lo=True)] | None = Field(
        None, description="m_h, effective mass of the region, kg."
    )


class HumanRegionSpec(_Strict):
    id: SafeName = Field(
        description=f"The name of this region in the cell and in outputs ({SAFE_NAME_RULE})."
    )
    region: str | None = Field(
        None, description="A key of the body-region data (isocert regions); null = inline."
    )
    limits: RegionLimitsSpec = Field(
        RegionLimitsSpec(), description="Overrides of the body-region values, SI."
    )
    contact: Literal["transient", "quasi_static"] = "transient"
    radius: Radius = Field(0.05, description="Sphere radius r_h of the region, m (> 0).")
    area: str | None = Field(
        None,
        description="Table A.2 specific area of the region whose pressure limit applies "
        "with a contact area (e.g. forearm_muscle); null = the region's strictest area.",
    )
    justification: str | None = Field(
        None,
        description="Why limits more permissive than ISO/TS 15066 (or inline limits) are "
        "acceptable here, e.g. a risk assessment or measurement reference; printed in the "
        "report. Required by --strict for such limits.",
    )


class SensingSpec(_Strict):
    """How the controller sees the person: a camera with noise, then a Kalman filter."""

    rate_hz: Annotated[Real, Between(0.1, 1e4, "Hz")] = Field(
        60.0, description="Camera frame rate, Hz."
    )
    noise_std: Distance = Field(0.005, description="Position noise (1 sigma), m.")
    latency: Annotated[Real, Between(0.0, 60.0, "s")] = Field(0.0, description="Camera latency, s.")
    margin: Distance = Field(
        0.0,
        description="Added to every region radius in the controller only (not in the checks), "
        "m: a fixed guard band on top of the sensing bound.",
    )
    bound: bool = Field(
        True,
        description="Widen every region in the controller, each step, by the bound on the "
        "estimate's position error (posterior covariance, frame age and latency, human "
        "acceleration bound; isocert.human.estimate). false: trust the estimate (comparison).",
    )


class PlacementSpec(_Strict):
    """Where and when a recorded take plays: take time tau(t) = start_at + time_scale *
    max(t - delay, 0), s after the take's first frame, at run time t."""

    offset: Vector3 = Field([0.0, 0.0, 0.0], description="Added after rotation, m.")
    rotation_rpy_deg: Degrees3 = Field([0.0, 0.0, 0.0], description="Roll, pitch, yaw, deg.")
    start_at: Annotated[Real, Between(0.0, 1e6, "s")] = Field(
        0.0,
        description="Take time shown when the take starts to play, s after its first frame "
        "(skips the take's beginning).",
    )
    delay: Annotated[Real, Between(0.0, 1e6, "s")] = Field(
        0.0,
        description="Run time at which the take starts to play, s; until then the person "
        "stands still at the start_at frame.",
    )
    time_shift: Real | None = Field(
        None, description="Removed (read two ways): use start_at or delay instead."
    )
    scale: Annotated[Real, Between(1e-6, 1e6)] = Field(
        1.0, description="Spatial scale of the take."
    )
    time_scale: Annotated[Real, Between(1e-3, 1e3)] = Field(
        1.0, description="Playback speed of the take."
    )

    @field_validator("time_shift")
    @classmethod
    def _removed(cls, value: float | None) -> None:
        if value is not None:
            raise ValueError(
                "time_shift is no longer read (its sign was read two ways); a time_shift "
                "s > 0 held the first frame for s seconds: write `delay: s`; s < 0 started "
                "-s x time_scale seconds into the take: write `start_at: <that>`"
            )
        return None


class _Motion(_Strict):
    offsets: dict[str, Vector3] = Field(
        {}, description="Region id -> offset from the moving point, m (default 0)."
    )


class StaticMotionSpec(_Motion):
    type: Literal["static"]
    position: Vector3 = Field(description="m, world.")


class ApproachMotionSpec(_Motion):
    type: Literal["approach_retreat"]
    start: Vector3
    end: Vector3
    t_start: Seconds = 0.0
    t_move: Annotated[Real, Between(1e-3, 1e5, "s")] = 1.0
    t_hold: Seconds = 1.0
    repeat: bool = False
    t_pause: Seconds | None = Field(
        None, description="With `repeat`: rest at `start` between approaches, s; null = t_hold."
    )


class PeriodicMotionSpec(_Motion):
    type: Literal["periodic"]
    center: Vector3
    amplitude: Vector3
    period: Annotated[Real, Between(1e-2, 1e5, "s")] = Field(description="s.")
    phase: Annotated[Real, Between(-1e3, 1e3, "rad")] = Field(0.0, description="rad.")


class RandomReachingSpec(_Motion):
    type: Literal["random_reaching"]
    box_min: Vector3
    box_max: Vector3
    v_max: Speed = Field(2.0, description="m/s (ISO 13855 reaching speed).")
    a_max: Annotated[Real, Between(1e-2, 1e3, "m/s^2")] | None = Field(
        None, description="m/s^2; null = the module default."
    )
    seed: Seed | None = Field(None, description=f"0 to {MAX_SEED}; null = sim.seed.")


class _Recorded(_Strict):
    file: str = Field(description="Path relative to the cell file.")
    placement: PlacementSpec = PlacementSpec()
    max_gap: Annotated[Real, Between(0.0, 3600.0, "s")] = Field(
        0.1, description="Longer gaps are flagged, s."
    )
    beyond_end: Literal["hold", "loop"] = "hold"


class ViconMotionSpec(_Recorded):
    type: Literal["vicon_csv"]
    segments: dict[str, str] = Field(min_length=1, description="Region id -> Vicon segment.")


class BvhMotionSpec(_Recorded):
    type: Literal["bvh"]
    segments: dict[str, str] = Field(min_length=1, description="Region id -> BVH joint.")
    unit: Literal["m", "cm", "mm"] = "cm"
    euler: Literal["intrinsic", "extrinsic"] = Field(
        "intrinsic", description="How the rotation channels compose (standard BVH: intrinsic)."
    )
    rotation_order: str | None = Field(
        None, description="Override of the channel order, e.g. ZXY; null = as declared."
    )
    up_axis: Literal["y", "z"] = Field(
        "y",
        description="Vertical axis of the file: y (the BVH convention; turned Z-up) or z.",
    )


class C3dMotionSpec(_Recorded):
    type: Literal["c3d"]
    segments: dict[str, str | Annotated[list[str], Field(min_length=1)]] = Field(
        min_length=1,
        description="Region id -> marker label, or a list of labels (their centroid, a "
        "virtual marker).",
    )
    unit: Literal["m", "cm", "mm"] | None = Field(
        None, description="Length unit; null = the file's POINT:UNITS."
    )


class CsvMotionSpec(_Recorded):
    type: Literal["csv"]
    columns: dict[str, Annotated[list[str], Field(min_length=3, max_length=3)]] = Field(
        min_length=1, description="Region id -> [x, y, z] column names."
    )
    time_column: str | None = None
    rate_hz: Annotated[Real, Between(1e-2, 1e5, "Hz")] | None = None
    unit: Literal["m", "cm", "mm"] = "m"


MotionSpec = Annotated[
    StaticMotionSpec
    | ApproachMotionSpec
    | PeriodicMotionSpec
    | RandomReachingSpec
    | ViconMotionSpec
    | BvhMotionSpec
    | C3dMotionSpec
    | CsvMotionSpec,
    Field(discriminator="type"),
]


class HumanSpec(_Strict):
    regions: list[HumanRegionSpec] = Field(min_length=1)
    motion: MotionSpec | None = None
    sensing: SensingSpec = SensingSpec()
    # The human motion bound of the closed-loop certificate (isocert.jobs.certify_brake).
    max_speed: Speed = Field(
        2.0,
        description="Bound on the person's approach speed, m/s, for `isocert certify`. Default "
        "ISO 13855:2010 K = 2000 mm/s (hand and arm approach); 1.6 m/s is its walking speed.",
    )
    max_acceleration: Annotated[Real, Between(1e-3, 1e3, "m/s^2")] = Field(
        10.0,
        description="Bound on the person's acceleration, m/s^2, for `isocert certify` and the "
        "controller's sensing bound (human.sensing.bound). No "
        "standard gives one; default: a fast minimum-jerk reach (Flash & Hogan 1985, J. "
        "Neurosci. 5:1688), 0.4 m in 0.5 s, peaks at 9.2 m/s^2.",
    )

    @field_validator("regions")
    @classmethod
    def _unique_ids(cls, regions: list[HumanRegionSpec]) -> list[HumanRegionSpec]:
        ids = [r.id for r in regions]
        duplicates = sorted({i for i in ids if ids.count(i) > 1})
        if duplicates:
            raise ValueError(f"region ids must be unique; repeated: {', '.join(duplicates)}")
        return regions
