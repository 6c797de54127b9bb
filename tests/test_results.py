"""The typed results layer (isocert.results): loaders that validate, typed views whose
``to_json`` gives back the file's keys in the file's order."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

from isocert.results.analysis import Analysis
from isocert.results.folder import load_analysis
from isocert.results.io import ReportError

DATA = Path(__file__).resolve().parent / "data"


def _analysis_json(nominal: bool = True) -> dict[str, Any]:
    """An analysis.json as ``isocert analyze`` writes it (keys in the writer's order)."""
    reference = {
        "v_pfl": 0.23237900077244503,
        "v_max": 1.3595675352358179,
        "v_cap": 1.3595675352358179,
        "a_max": 30.212611894129285,
        "a_max_clipped": False,
        "v_star": 0.0,
        "v_up": 1.3595675352358179,
        "d_max": 0.04588540431420886,
        "braking": "paper",
        "set": "paper",
        "units": "m, m/s, m/s^2 (SI)",
    }
    pair = {
        "pair": "tool0:arm",
        "direction_source": "human.motion at t = 0",
        "configuration_effective_mass_kg": 0.263388092957937,
        "covering": {
            "reference": reference,
            "ellipses": [{"D": 0.0385, "V": 0.2779, "a": 0.0261, "b": 1.6373}],
            "coverage": 0.9998241056631776,
            "outside_points": 0,
        },
    }
    walk = {
        "duration_s": 1.4,
        "pairs": [
            {
                "pair": "tool0:arm",
                "v_max_m_s": {"min": 0.9, "max": 1.4},
                "a_max_m_s2": {"min": 20.0, "max": 31.5},
                "min_distance_m": 0.012,
                "would_be_active_fraction": 0.25,
                "series": {"t_s": [0.0, 0.02], "v_max_m_s": [1.0, 1.1], "a_max_m_s2": [20.0, 21.0],
                           "d_m": [0.3, 0.29]},
            }
        ],
        "filter_without_human": {"unchanged": True, "max_joint_difference_rad": 0.0},
    }  # fmt: skip
    return {
        "isocert_version": "0.1.0",
        "cell": {"name": "ur5-paper", "path": "cells/ur5_paper.yaml"},
        "robot": {
            "urdf": "/x/ur5.urdf",
            "joints": ["a", "b"],
            "moving_mass_kg": 16.9939,
            "robot_mass_kg": 10.0,
            "robot_mass_source": "cell file (robot.effective_mass)",
        },
        "limits": [{"id": "arm", "v_pfl_m_s": 0.23237900077244503, "e_max_J": 0.045}],
        "pairs": [pair],
        "nominal_trajectory": walk if nominal else None,
        "covering_build_time_s": 0.5,
        "robot_spheres": {"points": [], "auto": None},
    }


@pytest.mark.parametrize("nominal", [True, False])
def test_analysis_round_trips_key_for_key_and_in_order(nominal: bool) -> None:
    data = _analysis_json(nominal)
    typed = Analysis.from_json(data)
    text = json.dumps(data, indent=2, allow_nan=False)
    assert json.dumps(typed.to_json(), indent=2, allow_nan=False) == text  # order included
    ref = typed.pairs[0].covering.reference
    # One name per quantity with its unit (the JSON key "v_pfl" is v_pfl_m_s).
    assert (ref.v_pfl_m_s, ref.a_max_m_s2, ref.d_max_m, ref.set_kind) == (
        0.23237900077244503,
        30.212611894129285,
        0.04588540431420886,
        "paper",
    )
    assert typed.robot.joints == ("a", "b")
    if nominal:
        assert typed.nominal_trajectory is not None
        assert typed.nominal_trajectory.pairs[0].a_max_m_s2.max == 31.5
    else:
        assert typed.nominal_trajectory is None


def test_the_paper_cells_analysis_json_round_trips() -> None:
    """What ``isocert analyze`` writes for the bundled paper cell (nominal walk included)
    reads back to the same text, key order and all."""
    from isocert.jobs.analysis import analyze_cell
    from isocert.model.build import load_cell

    repo = Path(__file__).resolve().parents[1]
    data = analyze_cell(load_cell(repo / "cells" / "ur5_paper.yaml")).to_json()
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    assert data["nominal_trajectory"] is not None
    assert json.dumps(Analysis.from_json(data).to_json(), indent=2, allow_nan=False) + "\n" == text


@pytest.mark.parametrize(
    ("path", "where"),
    [
        (("pairs", 0, "covering", "reference", "v_pfl"), "/pairs/0/covering/reference/v_pfl"),
        (("robot", "urdf"), "/robot/urdf"),
        (("nominal_trajectory", "pairs", 0, "min_distance_m"),
         "/nominal_trajectory/pairs/0/min_distance_m"),
    ],
)  # fmt: skip
def test_a_missing_key_is_named_with_its_path(path: tuple[Any, ...], where: str) -> None:
    data = copy.deepcopy(_analysis_json())
    node: Any = data
    for key in path[:-1]:
        node = node[key]
    del node[path[-1]]
    with pytest.raises(ReportError, match=f"analysis.json: {where}: missing"):
        Analysis.from_json(data)


def test_load_analysis_validates_then_types(tmp_path: Path) -> None:
    (tmp_path / "analysis.json").write_text(json.dumps(_analysis_json()))
    typed = load_analysis(tmp_path)
    assert isinstance(typed, Analysis) and typed.cell_name == "ur5-paper"
    bad = _analysis_json()
    del bad["pairs"][0]["covering"]["outside_points"]
    (tmp_path / "analysis.json").write_text(json.dumps(bad))
    with pytest.raises(ReportError, match="pairs/0/covering: 'outside_points' is a required"):
        load_analysis(tmp_path)
    # Every key the typed view reads is in the schema: the error names the file and the path.
    bad = _analysis_json()
    del bad["pairs"][0]["covering"]["reference"]["v_pfl"]
    (tmp_path / "analysis.json").write_text(json.dumps(bad))
    with pytest.raises(
        ReportError,
        match=r"analysis.json: does not match its schema: "
        r"pairs/0/covering/reference: 'v_pfl' is a required property",
    ):
        load_analysis(tmp_path)
    assert load_analysis(tmp_path / "nothing") is None
