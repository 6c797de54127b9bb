"""`isocert motion FILE [--cell CELL] [--json]` on every shared take, and its numbers
against independent computations."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from isocert.cli import app
from isocert.human.recorded import map_segments, read_vicon_csv

HERE = Path(__file__).resolve().parent
HANDOVER_CELL = HERE / "data" / "cells" / "vicon_handover.yaml"
runner = CliRunner()


def _strict(text: str) -> dict:
    def refuse(name: str) -> None:
        raise ValueError(f"non-strict JSON constant {name}")

    data: dict = json.loads(text, parse_constant=refuse)
    return data


@pytest.fixture(scope="module")
def vicon(shared_dir: Path) -> Path:
    return shared_dir / "data" / "human_motion" / "vicon"


@pytest.mark.suite
@pytest.mark.parametrize(
    ("take", "options", "frames", "segments"),
    [
        ("CollaborativeHammering/0.csv", [], 1710, 9),
        ("HumanRobotHandover/0.csv", [], 1454, 9),
        ("CollaborativeLifting/0.csv", [], 930, 9),
        (
            "HumanRobotHandover/0.bvh",
            ["--unit", "mm", "--euler", "extrinsic", "--rotation-order", "ZXY"],
            1451,
            None,
        ),
        ("SinglePoint/left_right.bvh", [], 201, 3),  # hip, head, head_end
    ],
)
def test_motion_summarises_every_shared_take(
    vicon: Path, take: str, options: list[str], frames: int, segments: int | None
) -> None:
    result = runner.invoke(app, ["motion", str(vicon / take), *options, "--json"])
    assert result.exit_code == 0, result.output
    data = _strict(result.stdout)
    assert data["frames"] == frames and data["rate_hz"] == pytest.approx(100.0)
    assert data["duration_s"] == pytest.approx((frames - 1) / 100.0)
    if segments is not None:
        assert len(data["segments"]) + len(data["never_tracked"]) == segments
    assert data["conventions"] and data["processing"]["smoothing_hz"] == 8.0
    table = runner.invoke(app, ["motion", str(vicon / take), *options])
    assert table.exit_code == 0 and "segments" in table.stdout


@pytest.mark.suite
def test_motion_numbers_match_an_independent_computation(vicon: Path) -> None:
    path = vicon / "CollaborativeHammering" / "0.csv"
    data = _strict(runner.invoke(app, ["motion", str(path), "--json"]).stdout)
    rows = {s["name"]: s for s in data["segments"]}
    take = read_vicon_csv(path)
    raw = take.segments["left_hand"]
    missing = np.isnan(raw[:, 0])
    runs = np.diff(np.r_[0, missing.astype(int), 0])
    lengths = np.flatnonzero(runs == -1) - np.flatnonzero(runs == 1)
    assert rows["left_hand"]["gaps"] == len(lengths) == 2
    assert rows["left_hand"]["longest_gap_s"] == pytest.approx(lengths.max() / 100.0)
    assert rows["left_hand"]["tracked_frames"] == int((~missing).sum())
    assert data["gaps_total"] == 4 and data["longest_gap_s"] == pytest.approx(2.58)
    # speed by central differences of the smoothed path, not the spline's derivative
    motion = map_segments(take, {"h": "right_hand"})
    tt = np.arange(0.0, take.duration_s, 0.001)
    p = motion.sample(tt).position[:, 0]
    fd = np.linalg.norm((p[2:] - p[:-2]) / 0.002, axis=1)
    assert rows["right_hand"]["peak_mps"] == pytest.approx(fd.max(), rel=2e-3)
    z = np.stack([s[:, 2] for s in take.segments.values()], axis=1)
    ok = (~np.isnan(z)).sum(axis=1) >= 2
    height = np.median(np.nanmax(z[ok], axis=1) - np.nanmin(z[ok], axis=1))
    assert data["skeleton_height_m"] == pytest.approx(height)


@pytest.mark.suite
def test_motion_in_a_cell_draws_and_measures_the_closest_approach(
    vicon: Path, tmp_path: Path
) -> None:
    figure = tmp_path / "handover.png"
    path = vicon / "HumanRobotHandover" / "0.csv"
    args = ["motion", str(path), "--cell", str(HANDOVER_CELL), "--figure", str(figure)]
    result = runner.invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    data = _strict(result.stdout)
    cell = data["cell"]
    assert cell["placed_by_cell"] is True and figure.stat().st_size > 10_000
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    hand = next(a for a in cell["closest_approach"] if a["segment"] == "right_hand")
    assert hand["regions"] == ["hand"]
    # brute force: every frame of the placed, smoothed hand against the straight task
    # segment between the two waypoints (the path goes there and back)
    offset = np.array([0.944, 0.477, 0.184])
    take = read_vicon_csv(path)
    motion = map_segments(take, {"h": "right_hand"})
    world = motion.spline(np.asarray(take.t)) + offset
    a, b = np.array([0.49, 0.11, 0.43]), np.array([0.49, -0.35, 0.43])
    s = np.clip((world - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    distance = np.linalg.norm(world - (a + s[:, None] * (b - a)), axis=1)
    assert hand["distance_m"] == pytest.approx(distance.min(), abs=1e-3)  # path step ~1.6 mm
    assert hand["take_time_s"] == pytest.approx(take.t[int(np.argmin(distance))], abs=0.02)
    assert 0.9 < cell["reach_m"] < 1.1  # UR5: about 0.95 m to the tool flange
    text = runner.invoke(app, args)
    assert text.exit_code == 0 and "closest approach" in text.stdout


@pytest.mark.suite
def test_motion_wrong_unit_and_bad_files_exit_2(vicon: Path, tmp_path: Path) -> None:
    result = runner.invoke(app, ["motion", str(vicon / "HumanRobotHandover" / "0.bvh")])
    assert result.exit_code == 2
    assert "check `unit`" in result.output and "Traceback" not in result.output
    bad = runner.invoke(app, ["motion", str(vicon / "Test" / "test.bvh")])
    assert bad.exit_code == 2 and "frame rows" in bad.output
    plain_csv = tmp_path / "take.csv"
    plain_csv.write_text("x,y,z\n1,2,3\n")
    hint = runner.invoke(app, ["motion", str(plain_csv)])
    assert hint.exit_code == 2 and "--cell CELL" in hint.output and "1,2,3" not in hint.output
    other = tmp_path / "take.txt"
    other.write_text("x")
    assert runner.invoke(app, ["motion", str(other)]).exit_code == 2
    assert runner.invoke(app, ["motion", "/dev/zero.bvh"]).exit_code == 2
    fifo_like = runner.invoke(app, ["motion", str(tmp_path)])
    assert fifo_like.exit_code == 2
