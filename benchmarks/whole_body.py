"""Whole-body protection (``control_points: auto``) against the tool point alone: one full step.

Same seeded states for both cells: a UR5 near the paper cell's tool path, the arm region
placed near a random point of the robot (so that several sphere pairs are within d_max, as
in a crossing). One full step = control-point kinematics + ``SafetyFilter.step`` (bounds,
covering scaling, rows, QP), DAQP back end, the cells' own pairs and settings (gamma 15).
Prints JSON: pairs, active pairs per step, median and p99 (us), and the whole-body / tool
ratio. The machine is shared: read the ratio.

    .venv/bin/python benchmarks/whole_body.py [--steps 2000]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from isocert.model.build import Cell, load_cell
from isocert.safety.covering import CoveringCache
from isocert.sim.runtime import tune_malloc
from isocert.sim.scenario import make_filter, task_frame_index

REPO = Path(__file__).resolve().parents[1]


def _states(cell: Cell, steps: int, seed: int) -> list[tuple[Any, Any, Any]]:
    """(q, qdot, human position (1, 3)): the human 0.05-0.15 m from a random point of the arm."""
    rng = np.random.default_rng(seed)
    ids = [cell.robot.frame_id(n) for n in ("forearm_link", "wrist_1_link", "wrist_2_link")]
    out = []
    for _ in range(steps):
        q = cell.initial_q + rng.uniform(-0.3, 0.3, 6)
        qdot = rng.uniform(-1.5, 1.5, 6)
        anchor = cell.robot.forward_position(q, ids[int(rng.integers(0, 3))])
        d = rng.normal(size=3)
        human = anchor + d / np.linalg.norm(d) * rng.uniform(0.15, 0.3)
        out.append((q, qdot, human[None, :]))
    return out


def _time(cell: Cell, states: list[tuple[Any, Any, Any]]) -> dict[str, Any]:
    ids, task = task_frame_index(cell)
    safety = make_filter(cell, 15.0, enabled=True, solver="daqp", cache=CoveringCache(100))
    zeros = np.zeros((1, 3))
    xdd = np.array([0.0, -2.0, 0.5])
    for q, qdot, human in states:  # warm: every covering built once
        safety.step(cell.robot.point_kinematics(q, qdot, ids), q, qdot, task, xdd, human,
                    zeros, zeros)  # fmt: skip
    samples, active, fallback = [], [], 0
    for q, qdot, human in states:
        t0 = time.perf_counter()
        kin = cell.robot.point_kinematics(q, qdot, ids)
        res = safety.step(kin, q, qdot, task, xdd, human, zeros, zeros)
        samples.append(time.perf_counter() - t0)
        active.append(int(np.sum(res.active)))
        fallback += int(res.fallback)
    us = np.array(samples) * 1e6
    return {
        "pairs": len(safety.pairs.radius),
        "active_pairs_mean": float(np.mean(active)),
        "active_pairs_max": int(np.max(active)),
        "fallback_steps": fallback,
        "median_us": round(float(np.median(us)), 1),
        "p99_us": round(float(np.percentile(us, 99)), 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    tune_malloc()  # as `isocert simulate` does
    tool = load_cell(REPO / "cells" / "ur5_paper.yaml")
    whole = load_cell(REPO / "cells" / "ur5_paper_whole_body.yaml")
    states = _states(tool, args.steps, seed=11)
    t0 = time.perf_counter()
    load_cell(REPO / "cells" / "ur5_paper_whole_body.yaml")
    load_s = time.perf_counter() - t0
    a, b = _time(tool, states), _time(whole, states)
    print(
        json.dumps(
            {
                "benchmark": "whole_body",
                "machine": {
                    "python": platform.python_version(),
                    "cpu": platform.processor() or platform.machine(),
                },
                "ur5_tool0": a,
                "ur5_whole_body": b,
                "whole_over_tool_median": round(b["median_us"] / a["median_us"], 2),
                "load_cell_whole_body_s": round(load_s, 3),
                "target_us": {"ur5_whole_body_median": 200},
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
