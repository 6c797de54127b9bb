"""C3D takes through ezc3d: round trips on files the tests write, units, gaps, axes,
virtual markers, and a C3D take simulated end to end."""

from __future__ import annotations

import json
from pathlib import Path

import ezc3d
import jsonschema
import numpy as np
import pytest
import yaml

from isocert.errors import CellError, ModelError
from isocert.human.c3d import add_virtual_markers, read_c3d
from isocert.human.recorded import RecordedTake, map_segments, read_vicon_csv
from isocert.jobs.simulate import simulate_cell
from isocert.model.build import load_cell
from isocert.report.render import results_schema
from isocert.sim.loop import KinematicPlant

HERE = Path(__file__).resolve().parent
HANDOVER_CELL = HERE / "data" / "cells" / "vicon_handover.yaml"


def write_c3d(
    path: Path,
    markers: dict[str, np.ndarray],
    rate: float,
    *,
    units: str | None = "mm",
    y_screen: str | None = None,
    gaps: dict[str, np.ndarray] | None = None,
) -> None:
    """Markers name -> (F, 3) in ``units``; ``gaps`` name -> (F,) bool: residual -1 there."""
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(markers)
    if units is not None:
        c["parameters"]["POINT"]["UNITS"]["value"] = [units]
    if y_screen is not None:
        c.add_parameter("POINT", "Y_SCREEN", [y_screen])
    F = len(next(iter(markers.values())))
    points = np.ones((4, len(markers), F))
    residuals = np.zeros((1, len(markers), F))
    for k, (name, xyz) in enumerate(markers.items()):
        points[:3, k, :] = np.nan_to_num(xyz).T
        bad = np.isnan(xyz).any(axis=1)
        if gaps and name in gaps:
            bad |= gaps[name]
        residuals[0, k, bad] = -1.0
    c["data"]["points"] = points
    c["data"]["meta_points"]["residuals"] = residuals
    c.write(str(path))


def _markers(F: int = 50) -> dict[str, np.ndarray]:
    t = np.arange(F) / 100.0
    return {
        "RFIN": np.column_stack([500 + 200 * t, 100 + 0 * t, 1000 + 50 * np.sin(t)]),
        "RWRA": np.column_stack([450 + 200 * t, 120 + 0 * t, 1000 + 0 * t]),
        "RWRB": np.column_stack([450 + 200 * t, 80 + 0 * t, 1000 + 0 * t]),
        "HEAD": np.column_stack([0 * t, 0 * t, 1700 + 0 * t]),
    }


def test_c3d_round_trip_units_rate_and_gaps(tmp_path: Path) -> None:
    markers = _markers()
    gap = np.zeros(50, dtype=bool)
    gap[10:13] = True
    path = tmp_path / "take.c3d"
    write_c3d(path, markers, 100.0, gaps={"RFIN": gap})
    take = read_c3d(path)
    assert take.rate_hz == pytest.approx(100.0)
    assert sorted(take.segments) == sorted(markers)
    np.testing.assert_allclose(take.t, np.arange(50) / 100.0)
    rfin = take.segments["RFIN"]
    assert np.isnan(rfin[10:13]).all() and not np.isnan(rfin[:10]).any()
    np.testing.assert_allclose(rfin[~gap], markers["RFIN"][~gap] / 1000.0, atol=1e-6)  # float32
    np.testing.assert_allclose(take.segments["HEAD"], markers["HEAD"] / 1000.0, atol=1e-6)
    assert take.unit.startswith("mm (POINT:UNITS)")
    assert "residual < 0 = gap" in take.conventions
    assert take.missing_frames("RFIN") == 3


def test_c3d_units_from_the_file_or_the_cell(tmp_path: Path) -> None:
    metres = {k: v / 1000.0 for k, v in _markers().items()}
    path = tmp_path / "m.c3d"
    write_c3d(path, metres, 200.0, units="m")
    take = read_c3d(path)
    assert take.rate_hz == pytest.approx(200.0)
    np.testing.assert_allclose(take.segments["HEAD"], metres["HEAD"], atol=1e-6)
    forced = read_c3d(path, unit="mm")  # the cell overrides POINT:UNITS
    np.testing.assert_allclose(forced.segments["HEAD"], metres["HEAD"] / 1000.0, atol=1e-9)
    with pytest.raises(ModelError, match="check `unit`"):  # 1.7 mm person
        map_segments(forced, {"hand": "RFIN"})
    bare = tmp_path / "bare.c3d"
    write_c3d(bare, _markers(), 100.0, units=None)
    with pytest.raises(CellError, match="POINT:UNITS"):
        read_c3d(bare)
    assert read_c3d(bare, unit="mm").segments["HEAD"][0, 2] == pytest.approx(1.7, abs=1e-6)


def test_c3d_y_up_is_turned_z_up(tmp_path: Path) -> None:
    markers = {"A": np.array([[1.0, 2.0, 3.0]] * 6), "B": np.array([[0.0, 0.0, 0.0]] * 6)}
    path = tmp_path / "y.c3d"
    write_c3d(path, markers, 100.0, units="m", y_screen="+Y")
    take = read_c3d(path)
    np.testing.assert_allclose(take.segments["A"][0], [1.0, -3.0, 2.0], atol=1e-6)
    assert "Y up (POINT:Y_SCREEN) turned Z up" in take.conventions
    write_c3d(path, markers, 100.0, units="m", y_screen="+Z")
    np.testing.assert_allclose(read_c3d(path).segments["A"][0], [1.0, 2.0, 3.0], atol=1e-6)
    write_c3d(path, markers, 100.0, units="m", y_screen="-X")
    with pytest.raises(CellError, match="POINT:Y_SCREEN"):
        read_c3d(path)


def test_virtual_marker_is_the_centroid_and_a_gap_where_any_is(tmp_path: Path) -> None:
    markers = _markers()
    gap = np.zeros(50, dtype=bool)
    gap[20] = True
    path = tmp_path / "take.c3d"
    write_c3d(path, markers, 100.0, gaps={"RWRB": gap})
    take = add_virtual_markers(read_c3d(path), {"wrist": ["RWRA", "RWRB"]})
    wrist = take.segments["wrist"]
    assert np.isnan(wrist[20]).all()
    expected = (markers["RWRA"] + markers["RWRB"]) / 2000.0
    np.testing.assert_allclose(wrist[~gap], expected[~gap], atol=1e-6)
    with pytest.raises(ModelError, match="unknown: 'NOPE'"):
        add_virtual_markers(take, {"w": ["RWRA", "NOPE"]})


def test_not_a_c3d_file_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "take.c3d"
    path.write_text("root:x:0:0:secret\n" * 40)
    with pytest.raises(CellError) as err:
        read_c3d(path)
    assert "secret" not in str(err.value) and "a readable C3D file" in str(err.value)
    with pytest.raises(CellError, match="got a device"):
        read_c3d(Path("/dev/zero"))


def handover_as_c3d(path: Path, take: RecordedTake) -> None:
    """The Vicon CSV take written as C3D in mm, its gaps as residual -1."""
    write_c3d(path, {k: v * 1000.0 for k, v in take.segments.items()}, take.rate_hz)


@pytest.mark.suite
def test_a_c3d_take_simulates_end_to_end_like_its_vicon_original(
    tmp_path: Path, shared_dir: Path
) -> None:
    csv = shared_dir / "data" / "human_motion" / "vicon" / "HumanRobotHandover" / "0.csv"
    c3d = tmp_path / "handover.c3d"
    handover_as_c3d(c3d, read_vicon_csv(csv))
    data = yaml.safe_load(HANDOVER_CELL.read_text())
    data["robot"]["urdf"] = str((HANDOVER_CELL.parent / data["robot"]["urdf"]).resolve())
    data["human"]["motion"]["file"] = str(csv)
    data["sim"]["methods"] = ["zcbf"]
    data["safety"] = {"gamma": [15]}
    (tmp_path / "vicon.yaml").write_text(yaml.safe_dump(data))
    data["human"]["motion"].update(type="c3d", file=str(c3d))
    data["human"]["motion"]["segments"]["forearm"] = ["right_elbow"]  # a 1-marker list
    (tmp_path / "c3d.yaml").write_text(yaml.safe_dump(data))

    def run(name: str):
        cell = load_cell(tmp_path / name)
        return simulate_cell(
            cell, duration_s=2.0, plant_factory=lambda c: KinematicPlant(c.spec.controller.dt)
        )

    ours, reference = run("c3d.yaml"), run("vicon.yaml")
    assert "C3D" in ours.human.source and "mm (POINT:UNITS)" in ours.human.source
    np.testing.assert_allclose(ours.human.position, reference.human.position, atol=1e-6)
    np.testing.assert_array_equal(ours.human.valid, reference.human.valid)
    (run_c3d,), (run_vicon,) = ours.runs, reference.runs
    assert run_c3d.log.q.shape == run_vicon.log.q.shape
    np.testing.assert_allclose(run_c3d.log.q, run_vicon.log.q, atol=1e-4)
    assert ours.human.plausibility[0].warnings == ()
    results = json.loads(json.dumps(ours.to_json(), allow_nan=False))
    jsonschema.Draft202012Validator(results_schema()).validate(results)
    (record,) = results["human"]["plausibility"]
    assert record["unit"] == "mm (POINT:UNITS)" and record["warnings"] == []
    assert 0.5 < record["peak_speed_mps"] < 2.0
