"""The test data of ``tests/data``: the licence beside the excerpts of the recorded takes, and
(suite tests, with ../shared) that every excerpt and reference copy is what its README or
header says it was copied from, byte for byte."""

from __future__ import annotations

from pathlib import Path

import pytest

#: excerpt -> (take under ../shared/data/human_motion/vicon, first line, last line) of the CSVs
CSV_EXCERPTS = {
    "hammering_frames_381_700.csv": ("CollaborativeHammering/0.csv", 386, 705),
    "handover_frames_951_1150.csv": ("HumanRobotHandover/0.csv", 956, 1155),
    "lifting_frames_351_550.csv": ("CollaborativeLifting/0.csv", 356, 555),
}
WHOLE_COPIES = {
    "test_fixture.bvh": "Test/test.bvh",
    "single_point_left_right.bvh": "SinglePoint/left_right.bvh",
    "LICENSE": "LICENSE",
}
REFERENCE_HEADER_LINES = 2


def test_the_licence_and_the_attribution_stay_with_the_excerpts(motion_dir: Path) -> None:
    licence = (motion_dir / "LICENSE").read_text(encoding="utf-8")
    assert licence.startswith("MIT License") and "Copyright (c) 2023 Jakob Thumm" in licence
    readme = (motion_dir / "README.md").read_text(encoding="utf-8")
    assert "MIT licence, copyright (c) 2023 Jakob Thumm" in readme
    listed = {p.name for p in motion_dir.iterdir()} - {"README.md", "LICENSE"}
    assert listed == set(CSV_EXCERPTS) | set(WHOLE_COPIES) - {"LICENSE"} | {
        "handover_first_200_frames.bvh"
    }
    for name in listed:
        assert f"`{name}`" in readme, name


@pytest.mark.suite
def test_the_csv_excerpts_are_their_lines_of_the_full_takes(
    motion_dir: Path, shared_dir: Path
) -> None:
    vicon = shared_dir / "data" / "human_motion" / "vicon"
    for name, (take, first, last) in CSV_EXCERPTS.items():
        full = (vicon / take).read_bytes().split(b"\n")
        assert (motion_dir / name).read_bytes().split(b"\n")[:-1] == (
            full[:5] + full[first - 1 : last]
        ), name
    for name, source in WHOLE_COPIES.items():
        assert (motion_dir / name).read_bytes() == (vicon / source).read_bytes(), name
    bvh = (vicon / "HumanRobotHandover" / "0.bvh").read_bytes().split(b"\n")
    excerpt = (motion_dir / "handover_first_200_frames.bvh").read_bytes().split(b"\n")[:-1]
    assert bvh[74] == b"Frames: 1451" and excerpt[74] == b"Frames: 200"
    assert excerpt[:74] + excerpt[75:] == bvh[:74] + bvh[75:276]


@pytest.mark.suite
@pytest.mark.parametrize("name", ["iso_ts_15066_annex_a.md", "ur5.md"])
def test_the_reference_copies_are_verbatim(
    reference_dir: Path, shared_dir: Path, name: str
) -> None:
    copy = (reference_dir / name).read_text(encoding="utf-8").split("\n")
    assert copy[0].startswith(
        f"<!-- Copied verbatim (below this comment) from ../shared/reference/{name}"
    )
    body = "\n".join(copy[REFERENCE_HEADER_LINES:])
    assert body == (shared_dir / "reference" / name).read_text(encoding="utf-8")
