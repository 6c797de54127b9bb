"""Recorded motion as untrusted input: time placement, plausibility, file checks, BVH depth,
no file content in errors (issues 10 and 18)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from isocert.errors import CellError, ModelError
from isocert.human import plausibility as plaus
from isocert.human import source_file
from isocert.human.motion import Placement, samples
from isocert.human.recorded import (
    RecordedTake,
    map_segments,
    read_bvh,
    read_generic_csv,
    read_vicon_csv,
)
from isocert.model.build import load_cell
from isocert.model.cell import parse_cell
from isocert.sim.scenario import motion_source

HERE = Path(__file__).resolve().parent
HANDOVER_CELL = HERE / "data" / "cells" / "vicon_handover.yaml"


@pytest.fixture(scope="module")
def vicon(shared_dir: Path) -> Path:
    return shared_dir / "data" / "human_motion" / "vicon"


@pytest.fixture(scope="module")
def handover(vicon: Path) -> RecordedTake:
    return read_vicon_csv(vicon / "HumanRobotHandover" / "0.csv")


# ------------------------------------------------------------------ time placement


@pytest.mark.suite
def test_start_at_and_delay_on_a_real_take(handover: RecordedTake) -> None:
    plain = map_segments(handover, {"hand": "right_hand"})
    t = np.linspace(0.0, 5.0, 501)
    # start_at: the take time shown at run time 0 (the take's beginning is skipped)
    skipped = map_segments(handover, {"hand": "right_hand"}, Placement(start_at_s=1.71))
    np.testing.assert_allclose(
        skipped.sample(t).position, plain.sample(t + 1.71).position, atol=1e-12
    )
    # delay: the run time at which the take starts; the person stands still before it
    delayed = map_segments(handover, {"hand": "right_hand"}, Placement(delay_s=1.71))
    before = delayed.sample(np.array([0.0, 0.5, 1.7]))
    np.testing.assert_allclose(before.position[1:], before.position[:1].repeat(2, axis=0))
    np.testing.assert_allclose(before.position[0], plain.sample(np.array([0.0])).position[0])
    assert np.all(before.velocity == 0.0)
    late = t[t >= 1.71]
    np.testing.assert_allclose(
        delayed.sample(late).position, plain.sample(late - 1.71).position, atol=1e-12
    )
    # both, with playback speed: tau = start_at + time_scale * (t - delay)
    both = map_segments(
        handover,
        {"hand": "right_hand"},
        Placement(start_at_s=2.0, delay_s=0.5, time_scale=1.5),
    )
    np.testing.assert_allclose(
        both.sample(late).position, plain.sample(2.0 + 1.5 * (late - 0.5)).position, atol=1e-12
    )
    with pytest.raises(ModelError, match="start_at"):
        map_segments(handover, {"hand": "right_hand"}, Placement(start_at_s=99.0))
    with pytest.raises(ModelError, match="delay_s"):
        Placement(delay_s=-1.0)


def _cell_data() -> dict:
    data = yaml.safe_load(HANDOVER_CELL.read_text())
    data["robot"]["urdf"] = str((HANDOVER_CELL.parent / data["robot"]["urdf"]).resolve())
    data["human"]["motion"]["file"] = str(
        (HANDOVER_CELL.parent / data["human"]["motion"]["file"]).resolve()
    )
    return data


@pytest.mark.parametrize(("shift", "hint"), [(1.71, "delay: s"), (-1.71, "start_at")])
def test_old_time_shift_key_is_refused_with_what_to_write(shift: float, hint: str) -> None:
    data = _cell_data()
    data["human"]["motion"]["placement"]["time_shift"] = shift
    with pytest.raises(CellError) as err:
        parse_cell(data, "cell.yaml")
    assert err.value.key_path == "human.motion.placement.time_shift"
    assert hint in err.value.expected


@pytest.mark.suite
def test_start_at_in_a_cell_is_the_take_time_at_run_time_zero(
    tmp_path: Path, handover: RecordedTake
) -> None:
    data = _cell_data()
    data["human"]["motion"]["placement"]["start_at"] = 3.0
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(data))
    source = motion_source(load_cell(path), 0)
    offset = np.array(data["human"]["motion"]["placement"]["offset"])
    hand = source.sample(np.array([0.0])).position[0, 0]
    raw = handover.segments["right_hand"][300]  # take time 3.0 s at 100 Hz
    assert np.linalg.norm(hand - (offset + raw)) < 0.01  # m; smoothing changes it slightly


# ------------------------------------------------------------------ plausibility


@pytest.mark.suite
def test_a_take_in_mm_declared_as_m_is_refused_naming_unit(tmp_path: Path, vicon: Path) -> None:
    text = (vicon / "HumanRobotHandover" / "0.csv").read_text(encoding="utf-8-sig").splitlines()
    text[4] = text[4].replace("mm", "m")
    path = tmp_path / "mm_as_m.csv"
    path.write_text("\n".join(text) + "\n")
    take = read_vicon_csv(path)
    with pytest.raises(ModelError, match=r"span 1\.[0-9]+e\+03 m.*check `unit`"):
        map_segments(take, {"hand": "right_hand"})


@pytest.mark.suite
def test_bvh_in_mm_read_with_the_default_cm_is_refused(vicon: Path) -> None:
    take = read_bvh(vicon / "HumanRobotHandover" / "0.bvh", euler="extrinsic", rotation_order="ZXY")
    with pytest.raises(ModelError, match=r"check `unit` .read as cm"):
        map_segments(take, {"hand": "right_hand"})
    right = read_bvh(
        vicon / "HumanRobotHandover" / "0.bvh", unit="mm", euler="extrinsic", rotation_order="ZXY"
    )
    record = map_segments(right, {"hand": "right_hand"}).plausibility
    assert record.marker_spread_m is not None and 0.5 < record.marker_spread_m < 2.0


def test_a_cell_with_a_take_in_mm_declared_as_m_names_its_unit_key(tmp_path: Path) -> None:
    data = _cell_data()
    data["human"]["motion"].update(
        type="csv",
        file=str(tmp_path / "hand.csv"),
        columns={r: ["x", "y", "z"] for r in ("hand", "forearm", "head")},
        rate_hz=100.0,
        unit="m",
    )
    del data["human"]["motion"]["segments"]
    rows = ["x,y,z"] + [f"{490 + k},{-120 + 0.5 * k},{430}" for k in range(200)]  # mm
    (tmp_path / "hand.csv").write_text("\n".join(rows) + "\n")
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CellError) as err:
        motion_source(load_cell(path), 0)
    assert err.value.key_path == "human.motion.unit"
    assert "moves at 112 m/s" in err.value.expected


def test_a_person_at_1e8_m_per_s_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "fast.csv"
    rows = ["t,x,y,z"] + [f"{k * 1e-9:.12f},{0.01 * k},0,1" for k in range(20)]
    path.write_text("\n".join(rows) + "\n")
    take = read_generic_csv(path, columns={"hand": ("x", "y", "z")}, time_column="t")
    with pytest.raises(ModelError, match=r"moves at 1e\+07 m/s .99th.*check `unit`"):
        map_segments(take, {"hand": "hand"}, smoothing_hz=1.0)


def test_sustained_fast_segment_is_a_warning_in_the_samples() -> None:
    t = np.arange(400) / 100.0
    hand = np.column_stack([np.sin(2 * np.pi * 1.5 * t), 0 * t, 1 + 0 * t])  # 9.4 m/s peak
    head = np.column_stack([0 * t, 0.3 + 0 * t, 1.6 + 0 * t])
    take = RecordedTake(100.0, t, {"hand": hand, "head": head}, "fast hand")
    s = samples(map_segments(take, {"h": "hand", "hd": "head"}), 3.0, 0.01)
    (record,) = s.plausibility
    speeds = {r.segment: r for r in record.speeds}
    # independent checks: the raw take peaks at A w = 9.4 m/s; the 8 Hz smoothing spline
    # has gain 1 / (1 + (f / 8)^4) at f = 1.5 Hz; a 0.05 s chord averages 2 A sin(w W / 2) / W
    # times |cos| of the phase, whose median is cos(pi / 4);
    # above 5 m/s while |cos(w t)| > 5 / (A w gain): 2 acos(.) / w per half period
    gain = 1.0 / (1.0 + (1.5 / 8.0) ** 4)
    w = 2 * np.pi * 1.5
    assert speeds["hand"].peak_mps == pytest.approx(w * gain, rel=0.005)
    chord = 2 * np.sin(w * 0.05 / 2) / 0.05 * np.cos(np.pi / 4)
    assert speeds["hand"].raw_median_mps == pytest.approx(chord, rel=0.03)  # 400 frames
    assert speeds["head"].peak_mps < 1e-6
    above = 2 * np.arccos(5.0 / (w * gain)) / w
    assert speeds["hand"].over_warn_s == pytest.approx(above, abs=0.011)  # one frame
    assert speeds["hand"].over_warn_s > plaus.SPEED_SUSTAINED_S
    assert len(record.warnings) == 1 and "'hand' moves faster than 5 m/s" in record.warnings[0]
    assert record.to_dict()["peak_speed_mps"] == speeds["hand"].peak_mps
    slow = samples(map_segments(take, {"hd": "head"}), 3.0, 0.01)
    assert slow.plausibility[0].warnings == ()


def test_a_marker_jump_is_a_warning_not_a_refusal() -> None:
    t = np.arange(1000) / 100.0
    hand = np.column_stack([0.2 * np.sin(t), 0 * t, 1 + 0 * t])
    hand[500:505, 1] += 2.0  # the marker swaps to another one 2 m away for 50 ms
    head = np.column_stack([0 * t, 0.3 + 0 * t, 1.6 + 0 * t])
    take = RecordedTake(100.0, t, {"hand": hand, "head": head}, "jumpy")
    record = map_segments(take, {"h": "hand"}).plausibility
    (speed,) = record.speeds
    assert speed.peak_mps > plaus.SPEED_ERROR_MPS > speed.p99_mps
    assert any("marker jump" in w for w in record.warnings)
    fast = RecordedTake(100.0, t, {"hand": hand * 100.0, "head": head * 100.0}, "x100")
    with pytest.raises(ModelError, match="check `unit`"):
        map_segments(fast, {"h": "hand"})


@pytest.mark.suite
def test_real_takes_are_plausible_and_one_point_has_no_spread(vicon: Path) -> None:
    for name in ("CollaborativeHammering", "HumanRobotHandover", "CollaborativeLifting"):
        take = read_vicon_csv(vicon / name / "0.csv")
        record = map_segments(take, {s: s for s in take.segments}).plausibility
        assert record.warnings == ()
        assert record.marker_spread_m is not None and 0.5 < record.marker_spread_m < 2.0
        assert 0.4 < record.peak_speed_mps < 2.5
    single = read_bvh(vicon / "SinglePoint" / "left_right.bvh")
    assert map_segments(single, {"p": "hip"}).plausibility.marker_spread_m is None


# ------------------------------------------------------------------ files as input


def test_motion_file_must_be_a_regular_file(tmp_path: Path) -> None:
    fifo = tmp_path / "take.csv"
    os.mkfifo(fifo)
    with pytest.raises(CellError, match="a regular Vicon CSV file, got a FIFO"):
        read_vicon_csv(fifo)  # must not block
    with pytest.raises(CellError, match="got a device"):
        read_bvh(Path("/dev/zero"))
    with pytest.raises(CellError, match="got a directory"):
        read_generic_csv(tmp_path, columns={"h": ("x", "y", "z")}, rate_hz=100.0)
    with pytest.raises(CellError, match="an existing, readable BVH file"):
        read_bvh(tmp_path / "missing.bvh")


def test_motion_file_size_cap(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "big.bvh"
    path.write_bytes(b"HIERARCHY\n" + b" " * 2000)
    monkeypatch.setattr(source_file, "MAX_MOTION_FILE_BYTES", 1024)
    with pytest.raises(CellError, match="at most 0 MiB"):
        read_bvh(path)


def test_bvh_nested_5000_deep_is_a_clear_error(tmp_path: Path) -> None:
    depth = 5000
    lines = [
        "HIERARCHY",
        "ROOT j0",
        "{",
        "OFFSET 0 0 0",
        "CHANNELS 3 Xposition Yposition Zposition",
    ]
    for k in range(1, depth):
        lines += [f"JOINT j{k}", "{", "OFFSET 0 0 1", "CHANNELS 1 Zrotation"]
    lines += ["}"] * depth + ["MOTION", "Frames: 1", "Frame Time: 0.01", " ".join(["0"] * 5002)]
    path = tmp_path / "deep.bvh"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(CellError, match="nested at most 100 deep"):
        read_bvh(path)
    # 60 levels is allowed: the iterative parser has no recursion limit
    lines = [
        "HIERARCHY",
        "ROOT j0",
        "{",
        "OFFSET 0 0 0",
        "CHANNELS 3 Xposition Yposition Zposition",
    ]
    for k in range(1, 60):
        lines += [f"JOINT j{k}", "{", "OFFSET 0 0 1", "CHANNELS 1 Zrotation"]
    lines += ["}"] * 60 + ["MOTION", "Frames: 1", "Frame Time: 0.01", " ".join(["0"] * 62)]
    path.write_text("\n".join(lines) + "\n")
    take = read_bvh(path, unit="m", up_axis="z")
    np.testing.assert_allclose(take.segments["j59"][0], [0.0, 0.0, 59.0])


SECRET = "root:x:0:0:secret-content:/root:/bin/bash"


@pytest.mark.parametrize(
    "content",
    [
        f"{SECRET}\nsecond line\n",
        f"Objects\n{SECRET}\n",
        f"Objects\n100\n{SECRET}\n{SECRET}\n{SECRET}\n1,0\n",
        "Objects\n100\n,,Global Angle a:a,,,,,\nFrame,Sub Frame,RX,RY,RZ,TX,TY,TZ\n"
        f",,rad,rad,rad,mm,mm,mm\n1,0,0,0,0,{SECRET},0,0\n",
    ],
)
def test_errors_on_a_motion_file_never_echo_its_content(tmp_path: Path, content: str) -> None:
    path = tmp_path / "take.csv"
    path.write_text(content)
    with pytest.raises(CellError) as err:
        read_vicon_csv(path)
    assert "secret" not in str(err.value) and "root:x" not in str(err.value)
    assert "line" in err.value.key_path


@pytest.mark.parametrize(
    "content",
    [
        f"{SECRET}\n1,2,3\n",
        f"x,y,z\n1,2,{SECRET}\n",
    ],
)
def test_generic_csv_errors_do_not_echo_content(tmp_path: Path, content: str) -> None:
    path = tmp_path / "take.csv"
    path.write_text(content)
    with pytest.raises(CellError) as err:
        read_generic_csv(path, columns={"h": ("x", "y", "z")}, rate_hz=100.0)
    assert "secret" not in str(err.value) and "root:x" not in str(err.value)


@pytest.mark.parametrize(
    "content",
    [
        f"{SECRET}\nMOTION\n",
        f"HIERARCHY\nROOT a\n{{\n{SECRET}\n}}\nMOTION\n",
        f"HIERARCHY\nROOT a\n{{\nOFFSET {SECRET} 0 0\n}}\nMOTION\n",
        "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 secretchannel\n}\nMOTION\n",
    ],
)
def test_bvh_errors_do_not_echo_content(tmp_path: Path, content: str) -> None:
    path = tmp_path / "take.bvh"
    path.write_text(content)
    with pytest.raises(CellError) as err:
        read_bvh(path)
    assert "secret" not in str(err.value).lower()
    assert err.value.key_path.startswith("line")


def test_a_binary_file_is_named_not_shown(tmp_path: Path) -> None:
    path = tmp_path / "take.csv"
    path.write_bytes(b"Objects\n\xff\xfe secret")
    with pytest.raises(CellError, match="byte 8: a UTF-8 text Vicon CSV file"):
        read_vicon_csv(path)


@pytest.mark.suite
def test_old_bvh_cells_that_rolled_the_take_must_choose_up_axis(tmp_path: Path) -> None:
    data = _cell_data()
    data["human"]["motion"] = {
        "type": "bvh",
        "file": str(HERE.parent.parent / "shared/data/human_motion/vicon/HumanRobotHandover/0.bvh"),
        "unit": "mm",
        "euler": "extrinsic",
        "rotation_order": "ZXY",
        "segments": {"hand": "right_hand", "forearm": "right_forearm", "head": "head"},
        "placement": {"rotation_rpy_deg": [90, 0, 0], "offset": [0.9, 0.5, 0.2]},
    }
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(CellError, match="up_axis: z"):
        motion_source(load_cell(path), 0)
    data["human"]["motion"]["up_axis"] = "z"  # the old meaning, explicitly
    path.write_text(yaml.safe_dump(data))
    old = motion_source(load_cell(path), 0).sample(np.array([1.0])).position
    data["human"]["motion"]["up_axis"] = "y"
    data["human"]["motion"]["placement"]["rotation_rpy_deg"] = [0, 0, 0]
    path.write_text(yaml.safe_dump(data))
    new = motion_source(load_cell(path), 0).sample(np.array([1.0])).position
    np.testing.assert_allclose(new, old, atol=1e-9)
    assert "Y up turned Z up" in motion_source(load_cell(path), 0).description
