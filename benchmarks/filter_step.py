"""One full filter step — kinematics, bounds, covering scaling, rows, QP — timed per back end.

Prints JSON: median and p99 per case and back end (us), and the cvxpy / daqp ratio, all
measured in the same run on the same recorded steps (this machine is shared: read ratios).

    .venv/bin/python benchmarks/filter_step.py [--steps 2000]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from isocert.build import load_cell
from isocert.covering import CoveringCache
from isocert.filter import FilterSettings, PairSpec, SafetyFilter
from isocert.qp import make_backend
from isocert.runtime import tune_malloc

REPO = Path(__file__).resolve().parents[1]
UR5_POINTS = ["tool0", "wrist_3_link", "wrist_2_link", "wrist_1_link", "forearm_link"]


def _states(steps: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(q, qdot, human positions (2, 3)) near the paper cell's tool path, seeded."""
    rng = np.random.default_rng(seed)
    q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    out = []
    for _ in range(steps):
        q = q0 + rng.uniform(-0.3, 0.3, 6)
        qdot = rng.uniform(-1.5, 1.5, 6)
        human = np.array([0.49, -0.12, 0.43]) + rng.uniform(-0.15, 0.15, (2, 3))
        out.append((q, qdot, human))
    return out


def _filter(
    cell: Any, points: list[int], regions: int, backend: str, cache: CoveringCache
) -> SafetyFilter:
    C = len(points)
    pairs = PairSpec(
        point_index=np.repeat(np.arange(C), regions),
        region_index=np.tile(np.arange(regions), C),
        radius=np.full(C * regions, 0.1),
        v_pfl=np.full(C * regions, 0.2324),
        true_radius=np.full(C * regions, 0.1),
    )
    r = cell.robot
    return SafetyFilter(
        pairs, cell.qdot_max, cell.qddot_max, r.q_lower, r.q_upper, make_backend(backend),
        FilterSettings(gamma=15.0), cache,
    )  # fmt: skip


def _time_case(
    cell: Any, frames: list[str], regions: int, steps: int, backends: list[str]
) -> dict[str, Any]:
    ids = [cell.robot.frame_id(f) for f in frames]
    states = _states(steps, seed=len(frames) * 10 + regions)
    cache = CoveringCache(100)
    zeros = np.zeros((regions, 3))
    xdd = np.array([0.0, -2.0, 0.5])
    out: dict[str, Any] = {"pairs": len(ids) * regions, "ellipses": 100, "steps": steps}
    for name in backends:
        safety = _filter(cell, list(range(len(ids))), regions, name, cache)
        # Warm pass over the same states: every covering is built (or loaded) once, cvxpy
        # compiles; the timed pass then measures the per-step cost a run pays.
        for q, qdot, human in states:
            kin = cell.robot.point_kinematics(q, qdot, ids)
            safety.step(kin, q, qdot, 0, xdd, human[:regions], zeros, zeros)
        samples = []
        for q, qdot, human in states:
            t0 = time.perf_counter()
            kin = cell.robot.point_kinematics(q, qdot, ids)
            safety.step(kin, q, qdot, 0, xdd, human[:regions], zeros, zeros)
            samples.append(time.perf_counter() - t0)
        us = np.array(samples) * 1e6
        out[name] = {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99))}
    if "cvxpy" in out and "daqp" in out:
        out["cvxpy_over_daqp_median"] = out["cvxpy"]["median_us"] / out["daqp"]["median_us"]
    if "daqp-cold" in out and "daqp" in out:
        out["cold_over_warm_median"] = out["daqp-cold"]["median_us"] / out["daqp"]["median_us"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--cvxpy-steps", type=int, default=300)
    args = parser.parse_args()
    tune_malloc()  # as `isocert simulate` does
    cell = load_cell(REPO / "cells" / "ur5_paper.yaml")
    one = _time_case(cell, ["tool0"], 1, args.steps, ["daqp"])
    one_ref = _time_case(cell, ["tool0"], 1, args.cvxpy_steps, ["daqp", "daqp-cold", "cvxpy"])
    ten = _time_case(cell, UR5_POINTS, 2, args.steps, ["daqp"])
    ten_ref = _time_case(cell, UR5_POINTS, 2, args.cvxpy_steps, ["daqp", "daqp-cold", "cvxpy"])
    print(
        json.dumps(
            {
                "benchmark": "filter_step",
                "machine": {
                    "python": platform.python_version(),
                    "cpu": platform.processor() or platform.machine(),
                },
                "ur5_1_pair": one,
                "ur5_1_pair_vs_cvxpy": one_ref,
                "ur5_10_pairs": ten,
                "ur5_10_pairs_vs_cvxpy": ten_ref,
                "targets_us": {"1_pair_median": 50, "10_pairs_median": 150, "cvxpy_over_daqp": 50},
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
