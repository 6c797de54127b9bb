"""Simulated seconds per wall second for the bundled paper cell, every run, one core.

Compares, in the same process: the default (each run in a PyBullet world that also measures
geometric distances) and the pure kinematic loop (no PyBullet), each with the compiled hot
path (``fast``, the default) and the NumPy reference (``numpy``, ISOCERT_HOT_PATH=numpy).
Prints JSON with the real-time factors of the runs (excluding imports, human-motion
sampling and the report) and the peak memory (targets: >= 20x with PyBullet, >= 40x
kinematic, < 1 GB). The whole command's factor is measured separately (README).

    .venv/bin/python benchmarks/simulate.py
"""

from __future__ import annotations

import json
import os
import platform
import resource
import time
from pathlib import Path
from typing import Any

from isocert.jobs.simulate import simulate_cell
from isocert.model.build import load_cell
from isocert.safety.covering import CoveringCache
from isocert.sim.loop import KinematicPlant
from isocert.sim.runtime import tune_malloc

REPO = Path(__file__).resolve().parents[1]


def _measure(cell: Any, cache: CoveringCache, *, pybullet: bool) -> dict[str, Any]:
    plant = None if pybullet else (lambda c: KinematicPlant(c.spec.controller.dt))
    t0 = time.perf_counter()
    result = simulate_cell(cell, gammas=[1.0, 15.0], plant_factory=plant, cache=cache)
    wall = time.perf_counter() - t0
    runs = {
        r.name: {
            "sim_s": float(r.log.t[-1]),
            "wall_s": r.wall_s,
            "real_time_factor": float(r.log.t[-1]) / r.wall_s,
        }
        for r in result.runs
    }
    sim_total = sum(r["sim_s"] for r in runs.values())
    return {
        "runs": runs,
        "sim_s_total": sim_total,
        "wall_s_total": wall,
        "real_time_factor_total": sim_total / wall,
    }


def main() -> None:
    tune_malloc()  # as `isocert simulate` does
    cell = load_cell(REPO / "cells" / "ur5_paper.yaml")
    cache = CoveringCache(cell.spec.safety.ellipses)
    # Warm the covering cache first: building (or loading) coverings is a one-time cost per
    # normalised shape, timed separately from the runs.
    t0 = time.perf_counter()
    simulate_cell(
        cell, gammas=[1.0, 15.0], cache=cache, plant_factory=lambda c: KinematicPlant(0.002)
    )
    warm = time.perf_counter() - t0
    measured: dict[str, Any] = {}
    for path in ("fast", "numpy"):
        os.environ["ISOCERT_HOT_PATH"] = path
        measured[path] = {
            "pybullet": _measure(cell, cache, pybullet=True),
            "kinematic_only": _measure(cell, cache, pybullet=False),
        }
    os.environ.pop("ISOCERT_HOT_PATH")
    with_pybullet = measured["fast"]["pybullet"]
    kinematic_only = measured["fast"]["kinematic_only"]
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(
        json.dumps(
            {
                "benchmark": "simulate",
                "cell": "cells/ur5_paper.yaml (5 runs: nominal, pfl_conservative, ssm, zcbf x2)",
                "machine": {"python": platform.python_version(), "cpu": platform.machine()},
                "warm_up_s": warm,
                "pybullet": with_pybullet,
                "kinematic_only": kinematic_only,
                "pybullet_over_kinematic_wall": with_pybullet["wall_s_total"]
                / kinematic_only["wall_s_total"],
                "numpy_reference": {
                    "real_time_factor_pybullet": measured["numpy"]["pybullet"][
                        "real_time_factor_total"
                    ],
                    "real_time_factor_kinematic_only": measured["numpy"]["kinematic_only"][
                        "real_time_factor_total"
                    ],
                },
                "fast_over_numpy_wall": {
                    mode: measured["numpy"][mode]["wall_s_total"]
                    / measured["fast"][mode]["wall_s_total"]
                    for mode in ("pybullet", "kinematic_only")
                },
                "peak_memory_MB": peak_mb,
                "targets": {
                    "real_time_factor_pybullet": 20.0,
                    "real_time_factor_kinematic_only": 40.0,
                    "peak_memory_MB": 1024,
                },
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
