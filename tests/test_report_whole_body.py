"""Report pieces for whole-body cells (issue 11): which robot part touched which region, and
figures for the nearest pairs only (hundreds of pairs must not make hundreds of files)."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from isocert.jobs.analysis import MAX_PAIR_FIGURES, AnalysisResult
from isocert.report.evidence import contact_rows, contact_summary


def _event(part: str, kind: str, region: str, v: float, e: float, dur: float, sus: bool) -> Any:
    return {
        "robot_part": part, "kind": kind, "region": region, "speed_m_s": v, "energy_J": e,
        "duration_s": dur, "sustained": sus, "start_s": 0.1,
    }  # fmt: skip


def test_contact_summary_groups_by_part_and_region_worst_first() -> None:
    run = {
        "regions": [{"id": "arm", "e_max_J": 0.045}, {"id": "head", "e_max_J": 0.0}],
        "contact_events": [
            _event("forearm_link.s1", "control_point", "arm", 0.10, 0.010, 0.004, False),
            _event("forearm_link.s1", "control_point", "arm", 0.20, 0.030, 0.010, False),
            _event("wrist_1_link", "link", "arm", 0.372, 0.1154, 0.154, True),
            _event("forearm_link.s1", "control_point", "head", 0.01, 0.0001, 0.002, False),
        ],
    }
    rows = contact_summary(run)
    cells = [r["cells"] for r in rows]
    # contact not permitted (head) first, then 2.56 E_max, then 0.67 E_max
    assert [c[0] for c in cells] == [
        "forearm_link.s1 (control point)",
        "wrist_1_link (link)",
        "forearm_link.s1 (control point)",
    ]
    assert cells[0][1] == "head" and cells[0][5] == "contact not permitted"
    assert cells[1][2] == "1" and cells[1][5] == "2.56\u00a0E_max" and cells[1][7] == "1"
    assert cells[2][2] == "2" and cells[2][5] == "0.67\u00a0E_max"  # the worst of the two
    assert [r["bad"] for r in rows] == [True, True, False]
    assert contact_rows(run)["by_part"] == rows


def test_safe_set_figures_for_the_first_and_nearest_pairs_only() -> None:
    P = 40
    d = np.tile(np.linspace(1.0, 0.0, P), (5, 1))  # pair 39 nearest, then 38, ...
    result = AnalysisResult(
        cell=None,  # type: ignore[arg-type]
        pairs=tuple(SimpleNamespace(pair=f"p{i}") for i in range(P)),  # type: ignore[arg-type]
        nominal=SimpleNamespace(d=d),  # type: ignore[arg-type]
        covering_build_s=0.0,
    )
    assert result.figure_indices() == [0, 35, 36, 37, 38, 39]
    assert len(result.figure_indices()) == MAX_PAIR_FIGURES
    few = AnalysisResult(None, result.pairs[:4], None, 0.0)  # type: ignore[arg-type]
    assert few.figure_indices() == [0, 1, 2, 3]
