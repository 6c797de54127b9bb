"""Human motion: synthetic and recorded sources, placement, sampling, camera + Kalman estimate."""

from isocert.human.estimate import CameraTrack, estimate, kalman_filter, track
from isocert.human.motion import (
    GapReport,
    HumanEstimate,
    HumanSamples,
    MotionArrays,
    MotionSource,
    Placement,
    combine,
    samples,
)
from isocert.human.recorded import (
    RecordedMotion,
    RecordedTake,
    map_segments,
    read_bvh,
    read_generic_csv,
    read_vicon_csv,
)
from isocert.human.synthetic import linear_approach_retreat, periodic, random_reaching, static

__all__ = [
    "CameraTrack",
    "GapReport",
    "HumanEstimate",
    "HumanSamples",
    "MotionArrays",
    "MotionSource",
    "Placement",
    "RecordedMotion",
    "RecordedTake",
    "combine",
    "estimate",
    "kalman_filter",
    "linear_approach_retreat",
    "map_segments",
    "periodic",
    "random_reaching",
    "read_bvh",
    "read_generic_csv",
    "read_vicon_csv",
    "samples",
    "static",
    "track",
]
