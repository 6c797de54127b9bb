"""One full filter step — kinematics, bounds, covering scaling, rows, QP — per implementation.

Three implementations of the same step, timed on the same recorded states, one pass each
(this machine is shared and noisy: read the ratios):

- ``fast``: the compiled hot path (``isocert.safety.fastpath``, numba) with DAQP, the default:
  one fused kernel that calls DAQP's C entry point (``isocert.safety.faststep``);
- ``split``: the same compiled path as three kernels with ``daqp.solve`` between them (what
  ``fast`` was before the fused step, and what it does with another QP back end);
- ``numpy``: the NumPy reference (``hot_path="numpy"``) with DAQP, the previous default;
- ``cvxpy``: the NumPy reference with cvxpy + Clarabel, the obvious alternative.

Cases: the paper cell's tool0 against one region; five UR5 frames against two regions (10
pairs); and whole-body protection, ``cells/ur5_paper_whole_body.yaml`` (``control_points:
auto``: the tool point and the moving link spheres, against the arm), with the cell's own
pairs and settings, the person 0.15-0.3 m from a random point of the forearm or wrist (so
that several sphere pairs are near, as in a crossing). Same states for every
implementation; cvxpy runs the first ``--cvxpy-steps`` of them and ``cvxpy_over_fast`` is
the ratio of the medians on those same steps.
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
from isocert.sim.scenario import task_frame_index

REPO = Path(__file__).resolve().parents[1]
UR5_POINTS = ["tool0", "wrist_3_link", "wrist_2_link", "wrist_1_link", "forearm_link"]
IMPLEMENTATIONS = (("fast", "daqp"), ("split", "daqp"), ("numpy", "daqp"), ("numpy", "cvxpy"))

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
    hot_path = "fast" if path == "split" else path
    f = SafetyFilter(
        pairs, cell.qdot_max, cell.qddot_max, r.q_lower, r.q_upper, make_backend(solver),
        FilterSettings(gamma=15.0, hot_path=hot_path), cache,  # type: ignore[arg-type]
    )  # fmt: skip
    return _split(f) if path == "split" else f


def _split(f: Any) -> Any:
    """The filter's compiled step as three kernels and ``daqp.solve`` (no fused kernel)."""
    assert f._fast is not None
    f._fast.native = None
    return f


def _whole_body_states(cell: Any, steps: int, seed: int) -> list[tuple[np.ndarray, ...]]:
    """(q, qdot, human (1, 3)): the person 0.15-0.3 m from a random point of the arm."""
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


def _cell_filter(cell: Any, path: str, solver: str, cache: Any) -> Any:
    """The cell's own filter (make_filter: its pairs and settings), on the given hot path."""
    from isocert.sim.scenario import make_filter

    os.environ["ISOCERT_HOT_PATH"] = "fast" if path == "split" else path
    try:
        f = make_filter(cell, 15.0, enabled=True, solver=solver, cache=cache)
    finally:
        os.environ.pop("ISOCERT_HOT_PATH")
    return _split(f) if path == "split" else f


def _time_case(
    robot: Any,
    make: Any,
    ids: tuple[int, ...],
    task: int,
    states: list[tuple[np.ndarray, ...]],
    cvxpy_steps: int,
) -> dict[str, Any]:
    """Median and p99 of one full step (kinematics + ``SafetyFilter.step``) per
    implementation over ``states``; ``make(path, solver)`` builds a filter."""
    regions = states[0][2].shape[0]
    zeros = np.zeros((regions, 3))
    xdd = np.array([0.0, -2.0, 0.5])
    filters = {f"{path}_{solver}": make(path, solver) for path, solver in IMPLEMENTATIONS}

    def one(f: Any, q: np.ndarray, qdot: np.ndarray, human: np.ndarray) -> Any:
        kin = robot.point_kinematics(q, qdot, ids)
        return f.step(kin, q, qdot, task, xdd, human, zeros, zeros)

    # Warm pass: every covering is built (or loaded) once, cvxpy compiles, numba loads.
    for name, f in filters.items():
        for q, qdot, human in states[:cvxpy_steps] if name == "numpy_cvxpy" else states:
            one(f, q, qdot, human)
    # One pass per implementation over the same states (interleaving them state by state
    # lets cvxpy's allocations evict the caches the next fast step runs in).
    samples: dict[str, list[float]] = {name: [] for name in filters}
    active: list[int] = []
    qddot: dict[str, list[bytes]] = {"fast_daqp": [], "split_daqp": []}
    for name, f in filters.items():
        todo = states[:cvxpy_steps] if name == "numpy_cvxpy" else states
        for q, qdot, human in todo:
            t0 = time.perf_counter()
            result = one(f, q, qdot, human)
            samples[name].append(time.perf_counter() - t0)
            if name == "fast_daqp":
                active.append(int(result.active.sum()))
            if name in qddot:
                qddot[name].append(result.qddot.tobytes())
    us = {name: np.array(s) * 1e6 for name, s in samples.items()}
    n_same = min(len(v) for v in us.values())
    fast_same = float(np.median(us["fast_daqp"][:n_same]))
    split_same = float(np.median(us["split_daqp"][:n_same]))
    numpy_same = float(np.median(us["numpy_daqp"][:n_same]))
    cvxpy_same = float(np.median(us["numpy_cvxpy"][:n_same]))
    return {
        "pairs": len(filters["fast_daqp"].pairs.radius),
        "steps": len(states),
        "steps_with_an_active_pair": int(np.count_nonzero(active)),
        "active_pairs_mean": round(float(np.mean(active)), 2),
        "fast_median_us": round(float(np.median(us["fast_daqp"])), 1),
        "fast_p99_us": round(float(np.percentile(us["fast_daqp"], 99)), 1),
        "split_median_us": round(float(np.median(us["split_daqp"])), 1),
        "numpy_median_us": round(float(np.median(us["numpy_daqp"])), 1),
        "numpy_p99_us": round(float(np.percentile(us["numpy_daqp"], 99)), 1),
        "cvxpy_median_us": round(cvxpy_same, 1),
        "cvxpy_steps": n_same,
        "fast_median_us_same_steps": round(fast_same, 1),
        "cvxpy_over_fast": round(cvxpy_same / fast_same, 1),
        "numpy_over_fast": round(numpy_same / fast_same, 2),
        "split_over_fast": round(split_same / fast_same, 3),
        # the fused step and the three-kernel one, bit for bit (same filter state sequence)
        "fast_equals_split": qddot["fast_daqp"] == qddot["split_daqp"],
    }


def _medians(runs: list[dict[str, dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Per case and field the median over the runs; the spread (max - min) of the fast
    median and of cvxpy_over_fast beside them, and every run's values of those two."""
    out: dict[str, dict[str, Any]] = {}
    for case in runs[0]:
        rows = [r[case] for r in runs]
        merged: dict[str, Any] = {
            k: round(float(np.median([row[k] for row in rows])), 2)
            for k in rows[0]
            if not isinstance(rows[0][k], bool)
        }
        merged["fast_equals_split"] = all(row["fast_equals_split"] for row in rows)
        for k in ("pairs", "steps", "cvxpy_steps", "steps_with_an_active_pair"):
            merged[k] = int(rows[0][k])
        for k in ("fast_median_us", "cvxpy_over_fast", "split_over_fast"):
            values = [row[k] for row in rows]
            merged[f"{k}_runs"] = values
            merged[f"{k}_spread"] = round(max(values) - min(values), 2)
        out[case] = merged
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--cvxpy-steps", type=int, default=300)
    parser.add_argument("--no-startup", action="store_true", help="skip the compile timing")
    parser.add_argument("--repeat", type=int, default=1, help="runs of the cases (medians)")
    args = parser.parse_args()
    startup = None if args.no_startup else _startup()
    tune_malloc()  # as `isocert simulate` does
    cell = load_cell(REPO / "cells" / "ur5_paper.yaml")
    whole = load_cell(REPO / "cells" / "ur5_paper_whole_body.yaml")
    robot = cell.robot
    cache = CoveringCache(100)
    # frame ids as a tuple, as the loop passes them (``RunSpec.frame_ids``: checked once)
    tool = (robot.frame_id("tool0"),)
    five = tuple(robot.frame_id(f) for f in UR5_POINTS)
    wb_ids, wb_task = task_frame_index(whole)

    def plain(points: int, regions: int) -> Any:
        return lambda path, solver: _filter(cell, points, regions, path, solver, cache)

    steps, cv = args.steps, args.cvxpy_steps
    runs: list[dict[str, dict[str, Any]]] = []
    for _ in range(args.repeat):
        runs.append(
            {
                "ur5_1_pair": _time_case(robot, plain(1, 1), tool, 0, _states(steps, 11, 1), cv),
                "ur5_10_pairs": _time_case(robot, plain(5, 2), five, 0, _states(steps, 52, 2), cv),
                "ur5_whole_body": _time_case(
                    whole.robot,
                    lambda path, solver: _cell_filter(whole, path, solver, cache),
                    tuple(wb_ids),
                    wb_task,
                    _whole_body_states(whole, steps, seed=11),
                    cv,
                ),
            }
        )
    cases = _medians(runs)
    cases["ur5_whole_body"]["cell"] = "cells/ur5_paper_whole_body.yaml (control_points: auto)"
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
                "repeat": args.repeat,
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
