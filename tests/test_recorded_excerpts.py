"""The recorded-take behaviours on the licensed excerpts of ``tests/data/human_motion``: the
unit tests of reading, gaps, interpolation, estimation and plausibility on real data, without
../shared. The same behaviours on the full takes are the ``suite`` tests of
``tests/test_human_recorded.py``, ``test_human_inputs.py`` and ``test_human_estimate.py``.

Expected values are independent of the reader: the frames and gaps are counted from the CSV
text with the standard library, and the excerpts' frame ranges are in their file names
(``tests/data/human_motion/README.md``).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from isocert.errors import CellError, ModelError
from isocert.human.estimate import estimate
from isocert.human.motion import samples
from isocert.human.recorded import RecordedTake, map_segments, read_bvh, read_vicon_csv

SEGMENTS = [
    "collar",
    "head",
    "left_elbow",
    "left_hand",
    "left_shoulder",
    "right_elbow",
    "right_hand",
    "right_shoulder",
    "hip",
]
HAMMERING = "hammering_frames_381_700.csv"  # left_hand lost in frames 406-663
HANDOVER = "handover_frames_951_1150.csv"  # right_hand lost in frame 1047
LIFTING = "lifting_frames_351_550.csv"  # no gap


def _csv_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    """Segment names (line 3) and data rows, by the standard library's csv reader."""
    with path.open(encoding="utf-8-sig", newline="") as f:
        rows = list(csv.reader(f))
    names = [cell.split(":")[-1] for cell in rows[2][2::6] if cell]
    return names, rows[5:]


@pytest.mark.parametrize(
    ("name", "first_frame", "frames"),
    [(HAMMERING, 381, 320), (HANDOVER, 951, 200), (LIFTING, 351, 200)],
)
def test_excerpts_read_frame_for_frame(
    motion_dir: Path, name: str, first_frame: int, frames: int
) -> None:
    path = motion_dir / name
    take = read_vicon_csv(path)
    names, rows = _csv_rows(path)
    assert names == SEGMENTS and list(take.segments) == SEGMENTS
    assert [int(r[0]) for r in rows] == list(range(first_frame, first_frame + frames))
    assert take.rate_hz == 100.0 and len(take.t) == frames
    np.testing.assert_allclose(take.t, np.arange(frames) / 100.0, rtol=0, atol=1e-12)
    for k, segment in enumerate(SEGMENTS):
        cells = [r[2 + 6 * k + 3 : 2 + 6 * k + 6] for r in rows]  # TX, TY, TZ in mm
        empty = np.array([all(c == "" for c in xyz) for xyz in cells])
        assert take.missing_frames(segment) == int(empty.sum()), segment
        assert np.isnan(take.segments[segment][empty]).all(), segment
        tracked = np.array(
            [[float(c) for c in xyz] for xyz, e in zip(cells, empty, strict=True) if not e]
        )
        np.testing.assert_allclose(take.segments[segment][~empty], tracked / 1000.0, rtol=1e-12)
        assert not np.any(np.all(take.segments[segment] == 0.0, axis=1)), segment


def test_excerpt_gaps_are_where_the_readme_says(motion_dir: Path) -> None:
    hammering = read_vicon_csv(motion_dir / HAMMERING)
    lost = np.flatnonzero(np.isnan(hammering.segments["left_hand"][:, 0]))
    np.testing.assert_array_equal(lost, np.arange(406 - 381, 663 - 381 + 1))  # 258 frames
    handover = read_vicon_csv(motion_dir / HANDOVER)
    assert np.flatnonzero(np.isnan(handover.segments["right_hand"][:, 0])).tolist() == [96]
    lifting = read_vicon_csv(motion_dir / LIFTING)
    assert sum(lifting.missing_frames(s) for s in SEGMENTS) == 0
    # first data row of the Lifting excerpt, hip TX TY TZ in mm: -599.696228,-1416.255615,...
    np.testing.assert_allclose(
        lifting.segments["hip"][0], [-0.599696228, -1.416255615, 0.270499115], rtol=1e-12
    )


def test_a_long_gap_of_a_real_take_is_flagged_never_zero(motion_dir: Path) -> None:
    take = read_vicon_csv(motion_dir / HAMMERING)
    s = samples(map_segments(take, {"hand": "left_hand", "arm": "right_elbow"}), 3.19)
    report = s.gaps[0]
    assert (report.segment, report.gaps, report.missing_frames) == ("left_hand", 1, 258)
    assert report.interpolated_frames == 0 and report.longest_gap_s == pytest.approx(2.58)
    # excerpt frames 25..282 (0-based) are missing: flagged between their neighbours, the
    # full take's (4.042, 6.628) s less the excerpt's start 3.80 s
    assert len(report.flagged_s) == 1
    assert report.flagged_s[0] == pytest.approx((0.242, 2.828), abs=1e-9)
    assert s.valid[:, 1].all() and s.gaps[1].flagged_s == ()
    assert np.isfinite(s.position).all() and np.isfinite(s.acceleration).all()
    assert not np.any(np.all(s.position == 0.0, axis=2))
    raw = take.segments["left_hand"]
    gap = ~s.valid[:, 0]
    assert gap.sum() > 0
    lo, hi = np.minimum(raw[24], raw[283]), np.maximum(raw[24], raw[283])
    assert np.all(s.position[gap, 0] >= lo - 0.005) and np.all(s.position[gap, 0] <= hi + 0.005)


def test_a_one_frame_gap_of_a_real_take_is_interpolated_and_trusted(motion_dir: Path) -> None:
    take = read_vicon_csv(motion_dir / HANDOVER)
    s = samples(map_segments(take, {"hand": "right_hand"}), 1.99)
    assert s.valid.all()
    assert (s.gaps[0].gaps, s.gaps[0].interpolated_frames, s.gaps[0].flagged_s) == (1, 1, ())


def test_interpolation_recovers_frames_removed_from_a_real_take(motion_dir: Path) -> None:
    take = read_vicon_csv(motion_dir / LIFTING)
    holed = take.segments["right_hand"].copy()
    holed[100:108] = np.nan  # 0.08 s, under max_gap_s
    cut = RecordedTake(take.rate_hz, take.t, {"right_hand": holed}, "lifting with a hole")
    full = samples(map_segments(take, {"h": "right_hand"}), 1.99)
    filled = samples(map_segments(cut, {"h": "right_hand"}), 1.99)
    assert filled.valid.all() and filled.gaps[0].interpolated_frames == 8
    err = np.linalg.norm(filled.position - full.position, axis=2)
    assert 0.0 < err.max() < 0.002  # m: changed by the hole, but by under 2 mm


def test_the_estimate_predicts_through_a_real_gap_and_never_gives_nan(motion_dir: Path) -> None:
    take = read_vicon_csv(motion_dir / HAMMERING)
    s = samples(map_segments(take, {"hand": "left_hand", "arm": "right_elbow"}), 3.19)
    est = estimate(s, seed=3)
    for arr in (est.position, est.velocity, est.acceleration):
        assert np.isfinite(arr).all()
    assert est.valid[:, 1].all()
    gap = ~s.valid[:, 0]
    lost = ~est.valid[:, 0]
    frame = round(1 / 60 / 0.002) + 1  # lost only inside flagged gaps, or one camera frame after
    near_gap = np.convolve(gap, np.ones(frame, dtype=bool))[: len(gap)] > 0
    assert lost.sum() > 0 and np.all(near_gap[lost])
    k = np.flatnonzero(gap)[0] + round(0.4 / 0.002)  # past the 0.25 s coasting limit: held
    assert not est.valid[k, 0]
    np.testing.assert_allclose(est.position[k, 0], est.position[k + 100, 0])
    assert np.all(est.velocity[k, 0] == 0.0)
    after = np.flatnonzero(gap)[-1] + round(0.3 / 0.002)  # tracked again: recovered
    assert est.valid[after, 0]
    assert np.linalg.norm(est.position[after, 0] - s.position[after, 0]) < 0.02


def test_a_real_take_in_mm_declared_as_m_is_refused(tmp_path: Path, motion_dir: Path) -> None:
    text = (motion_dir / HANDOVER).read_text(encoding="utf-8-sig").splitlines()
    text[4] = text[4].replace("mm", "m")
    path = tmp_path / "mm_as_m.csv"
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(ModelError, match=r"span 1\.[0-9]+e\+03 m.*check `unit`"):
        map_segments(read_vicon_csv(path), {"hand": "right_hand"})
    plain = map_segments(read_vicon_csv(motion_dir / HANDOVER), {"hand": "right_hand"})
    assert plain.plausibility.warnings == ()


def test_the_bvh_excerpt_in_mm_read_as_cm_is_refused(motion_dir: Path) -> None:
    path = motion_dir / "handover_first_200_frames.bvh"
    take = read_bvh(path, euler="extrinsic", rotation_order="ZXY")
    with pytest.raises(ModelError, match=r"check `unit` .read as cm"):
        map_segments(take, {"hand": "right_hand"})
    right = read_bvh(path, unit="mm", euler="extrinsic", rotation_order="ZXY")
    assert len(right.t) == 200 and right.rate_hz == pytest.approx(100.0)
    record = map_segments(right, {"hand": "right_hand"}).plausibility
    assert record.marker_spread_m is not None and 0.5 < record.marker_spread_m < 2.0


def test_the_data_sets_small_bvh_files(motion_dir: Path) -> None:
    with pytest.raises(CellError, match=r"5 frame rows of 132 values.*got 19 rows of 133 values"):
        read_bvh(motion_dir / "test_fixture.bvh")
    take = read_bvh(motion_dir / "single_point_left_right.bvh")
    assert take.rate_hz == pytest.approx(100.0) and len(take.t) == 201
    x = take.segments["hip"][:, 0]
    assert x[100] == pytest.approx(1.0) and x[0] == x[200] == 0.0  # 100 cm
    assert map_segments(take, {"p": "hip"}).plausibility.marker_spread_m is None
