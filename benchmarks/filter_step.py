"""One full filter step — kinematics, bounds, covering scaling, rows, QP — per implementation.

Three implementations of the same step, timed on the same recorded states, one pass each
(this machine is shared and noisy: read the ratios):

- ``fast``: the compiled hot path (``isocert.safety.fastpath``, numba) with DAQP, the default;
- ``numpy``: the NumPy reference (``hot_path="numpy"``) with DAQP, the previous default;
- ``cvxpy``: the NumPy reference with cvxpy + Clarabel, the obvious alternative.

Cases: the paper cell's tool0 against one region; five UR5 frames against two regions (10
pairs); and a whole-body emulation: 20 control points spread along the UR5 links with
``offset`` (whole-body control points are not in the cell format yet) against one region.
Also measures the numba compile time of a first run (empty NUMBA_CACHE_DIR) and the start
of a second run (compiled functions loaded from that cache), in fresh processes.

    .venv/bin/python benchmarks/filter_step.py [--steps 2000] [--cvxpy-steps 300]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from isocert.model.build import load_cell
from isocert.safety.covering import CoveringCache
from isocert.safety.filter import FilterSettings, PairSpec, SafetyFilter
from isocert.safety.qp import make_backend
from isocert.sim.runtime import tune_malloc

REPO = Path(__file__).resolve().parents[1]
UR5_POINTS = ["tool0", "wrist_3_link", "wrist_2_link", "wrist_1_link", "forearm_link"]
#: (frame, offset in the frame [m]) of the whole-body emulation: 20 points along the links.
WHOLE_BODY = (
    [("shoulder_link", (0.0, 0.0, 0.0))]
    + [("upper_arm_link", (0.0, 0.0, z)) for z in (0.05, 0.125, 0.2, 0.275, 0.35, 0.425)]
    + [("forearm_link", (0.0, 0.0, z)) for z in (0.0, 0.08, 0.16, 0.24, 0.32, 0.39)]
    + [("wrist_1_link", (0.0, 0.0, 0.0)), ("wrist_1_link", (0.0, 0.09, 0.0))]
    + [("wrist_2_link", (0.0, 0.0, 0.0)), ("wrist_2_link", (0.0, 0.0, 0.09))]
    + [("wrist_3_link", (0.0, 0.0, 0.0)), ("tool0", (0.0, 0.0, 0.0)), ("tool0", (0.0, 0.0, 0.05))]
)
IMPLEMENTATIONS = (("fast", "daqp"), ("numpy", "daqp"), ("numpy", "cvxpy"))

_STARTUP = """
import time, numpy as np
t0 = time.perf_counter()
from isocert.model.build import load_cell
from isocert.safety.covering import CoveringCache
from isocert.safety.filter import FilterSettings, PairSpec, SafetyFilter
from isocert.safety.qp import make_backend
cell = load_cell(sys.argv[1])
ids = [cell.robot.frame_id("tool0")]
r = cell.robot
pairs = PairSpec(np.zeros(1, int), np.zeros(1, int), np.full(1, 0.1), np.full(1, 0.23),
                 np.full(1, 0.1))
f = SafetyFilter(pairs, cell.qdot_max, cell.qddot_max, r.q_lower, r.q_upper,
                 make_backend("daqp"), FilterSettings(hot_path=sys.argv[2]), CoveringCache(100))
t1 = time.perf_counter()
q = cell.initial_q; qdot = np.full(6, 0.3)
kin = r.point_kinematics(q, qdot, ids)
h = kin.position[:1] + np.array([[0.0, 0.0, -0.15]])
z = np.zeros((1, 3))
f.step(kin, q, qdot, 0, np.zeros(3), h, z, z)
f.pair_bounds(kin, qdot, h, z, true_radius=True)
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def _startup() -> dict[str, float]:
    """Seconds to the first finished step in fresh processes: numba compiling into an empty
    cache, then loading from it, then the NumPy path (no numba at all)."""
    cell = str(REPO / "cells" / "ur5_paper.yaml")
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as numba_cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=numba_cache)
        code = "import sys\n" + _STARTUP
        for label, path in (("first_run", "fast"), ("second_run", "fast"), ("numpy", "numpy")):
            res = subprocess.run(
                [sys.executable, "-c", code, cell, path],
                env=env, capture_output=True, text=True, check=True,
            )  # fmt: skip
            _setup, first_step = (float(x) for x in res.stdout.split())
            out[f"{label}_first_step_s"] = round(first_step, 3)
    out["compile_s"] = round(out["first_run_first_step_s"] - out["second_run_first_step_s"], 3)
    return out


def _states(steps: int, seed: int, regions: int) -> list[tuple[np.ndarray, ...]]:
    """(q, qdot, human positions (R, 3)) near the paper cell's tool path, seeded."""
    rng = np.random.default_rng(seed)
    q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    out = []
    for _ in range(steps):
        q = q0 + rng.uniform(-0.3, 0.3, 6)
        qdot = rng.uniform(-1.5, 1.5, 6)
        human = np.array([0.49, -0.12, 0.43]) + rng.uniform(-0.15, 0.15, (regions, 3))
        out.append((q, qdot, human))
    return out


def _filter(cell: Any, points: int, regions: int, path: str, solver: str, cache: Any) -> Any:
    P = points * regions
    pairs = PairSpec(
        point_index=np.repeat(np.arange(points), regions),
        region_index=np.tile(np.arange(regions), points),
        radius=np.full(P, 0.1),
        v_pfl=np.full(P, 0.2324),
        true_radius=np.full(P, 0.1),
    )
    r = cell.robot
    return SafetyFilter(
        pairs, cell.qdot_max, cell.qddot_max, r.q_lower, r.q_upper, make_backend(solver),
        FilterSettings(gamma=15.0, hot_path=path), cache,  # type: ignore[arg-type]
    )  # fmt: skip


def _time_case(
    cell: Any, ids: list[int], regions: int, steps: int, cvxpy_steps: int, cache: Any
) -> dict[str, Any]:
    states = _states(steps, seed=len(ids) * 10 + regions, regions=regions)
    zeros = np.zeros((regions, 3))
    xdd = np.array([0.0, -2.0, 0.5])
    filters = {
        f"{path}_{solver}": _filter(cell, len(ids), regions, path, solver, cache)
        for path, solver in IMPLEMENTATIONS
    }
    robot = cell.robot

    def one(f: Any, q: np.ndarray, qdot: np.ndarray, human: np.ndarray) -> Any:
        kin = robot.point_kinematics(q, qdot, ids)
        return f.step(kin, q, qdot, 0, xdd, human, zeros, zeros)

    # Warm pass: every covering is built (or loaded) once, cvxpy compiles, numba loads.
    for name, f in filters.items():
        for q, qdot, human in states[:cvxpy_steps] if name == "numpy_cvxpy" else states:
            one(f, q, qdot, human)
    # One pass per implementation over the same states (interleaving them state by state
    # lets cvxpy's allocations evict the caches the next fast step runs in).
    samples: dict[str, list[float]] = {name: [] for name in filters}
    active = 0
    for name, f in filters.items():
        todo = states[:cvxpy_steps] if name == "numpy_cvxpy" else states
        for q, qdot, human in todo:
            t0 = time.perf_counter()
            result = one(f, q, qdot, human)
            samples[name].append(time.perf_counter() - t0)
            if name == "fast_daqp":
                active += bool(result.active.any())
    us = {name: np.array(s) * 1e6 for name, s in samples.items()}
    n_same = min(len(v) for v in us.values())
    fast_same = float(np.median(us["fast_daqp"][:n_same]))
    numpy_same = float(np.median(us["numpy_daqp"][:n_same]))
    cvxpy_same = float(np.median(us["numpy_cvxpy"][:n_same]))
    return {
        "pairs": len(ids) * regions,
        "steps": steps,
        "steps_with_an_active_pair": active,
        "fast_median_us": round(float(np.median(us["fast_daqp"])), 1),
        "fast_p99_us": round(float(np.percentile(us["fast_daqp"], 99)), 1),
        "numpy_median_us": round(float(np.median(us["numpy_daqp"])), 1),
        "numpy_p99_us": round(float(np.percentile(us["numpy_daqp"], 99)), 1),
        "cvxpy_median_us": round(cvxpy_same, 1),
        "cvxpy_steps": n_same,
        "cvxpy_over_fast": round(cvxpy_same / fast_same, 1),
        "numpy_over_fast": round(numpy_same / fast_same, 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--cvxpy-steps", type=int, default=300)
    parser.add_argument("--no-startup", action="store_true", help="skip the compile timing")
    args = parser.parse_args()
    startup = None if args.no_startup else _startup()
    tune_malloc()  # as `isocert simulate` does
    cell = load_cell(REPO / "cells" / "ur5_paper.yaml")
    robot = cell.robot
    body = [
        robot.add_point_frame(f"bench:{frame}@{off}", frame, off) if any(off) else
        robot.frame_id(frame)
        for frame, off in WHOLE_BODY
    ]  # fmt: skip
    cache = CoveringCache(100)
    cases = {
        "ur5_1_pair": _time_case(
            cell, [robot.frame_id("tool0")], 1, args.steps, args.cvxpy_steps, cache
        ),
        "ur5_10_pairs": _time_case(
            cell, [robot.frame_id(f) for f in UR5_POINTS], 2, args.steps, args.cvxpy_steps, cache
        ),
        "ur5_whole_body": _time_case(cell, body, 1, args.steps, args.cvxpy_steps, cache),
    }
    cases["ur5_whole_body"]["emulated"] = (
        f"{len(body)} control points along the UR5 links (offsets), one region"
    )
    print(
        json.dumps(
            {
                "benchmark": "filter_step",
                "machine": {
                    "python": platform.python_version(),
                    "system": f"{platform.system()} {platform.machine()}",
                    "cpus": os.cpu_count(),
                },
                "ellipses": 100,
                "cases": cases,
                "startup": startup,
                "targets": {
                    "ur5_1_pair_median_us": 30,
                    "ur5_1_pair_cvxpy_over_fast": 70,
                    "ur5_10_pairs_median_us": 60,
                    "ur5_whole_body_median_us": 200,
                },
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
