"""Benchmark of the Monte Carlo stress test (isocert.jobs.stress); prints JSON on stdout.

200 randomised scenarios of the bundled paper cell (``cells/ur5_paper.yaml``): random
reaching and the HumanRobotHandover take (right hand as the arm) with random placement,
each run in the fast kinematic loop at both gammas of the cell (1 and 15 1/s) over a SHORT
horizon of 1.0 s (500 control steps per gamma; the full task takes longer).

- scenarios per minute with 1 and 2 local worker processes, and the speed-up 1 -> 2
  (target >= 1.7x; the machine has 2 cores shared with others, so the numbers are noisy);
- the same 200 scenarios through a Dask ``LocalCluster`` of 2 single-threaded worker
  processes, and its ratio to the 2-process local pool (target within 15 %);
- the same through a LocalCluster whose workers also tick their event loop, memory and
  system monitors once a second (``QUIET``, an experiment on top of
  ``stress_exec.DASK_WORKER_CONFIG``);
- whether the aggregates are identical (they must be: same seed).

Wall times include starting the workers (imports, cell and covering loads).

Run: .venv/bin/python benchmarks/stress.py [--samples N] [--duration S]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from isocert.jobs import stress_exec
from isocert.jobs.stress import StressResult, Take, stress
from isocert.model.build import load_cell

ROOT = Path(__file__).resolve().parents[1]
#: Dask's periodic callbacks in a worker, slowed down (the defaults: 20 ms, 100 ms, 500 ms).
QUIET = {
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "1s",
}
TAKE = ROOT.parent / "shared" / "data" / "human_motion" / "vicon" / "HumanRobotHandover" / "0.csv"


def _entry(result: StressResult) -> dict[str, Any]:
    timing = result.to_json()["timing"]
    return {
        "executor": timing["executor"],
        "workers": timing["workers"],
        "wall_time_s": timing["wall_time_s"],
        "scenarios_per_minute": timing["samples_per_minute"],
        "mean_scenario_wall_time_s": timing["sample_wall_time_s"]["mean"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--duration", type=float, default=1.0, help="horizon per scenario, s")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cell = load_cell(ROOT / "cells" / "ur5_paper.yaml")
    takes = [Take(TAKE, {"arm": "right_hand"})] if TAKE.is_file() else []
    common: dict[str, Any] = {
        "samples": args.samples,
        "seed": args.seed,
        "duration_s": args.duration,
        "takes": takes,
    }
    one = stress(cell, executor="local", workers=1, **common)
    two = stress(cell, executor="local", workers=2, **common)
    dask = stress(cell, executor="dask", workers=2, **common)
    default = dict(stress_exec.DASK_WORKER_CONFIG)
    stress_exec.DASK_WORKER_CONFIG.update(QUIET)
    try:
        quiet = stress(cell, executor="dask", workers=2, **common)
    finally:
        stress_exec.DASK_WORKER_CONFIG.clear()
        stress_exec.DASK_WORKER_CONFIG.update(default)
    reference = json.dumps(one.to_json(timings=False))
    same = [json.dumps(r.to_json(timings=False)) == reference for r in (two, dask, quiet)]
    agg = one.to_json(timings=False)["aggregate"]
    out = {
        "cell": str(cell.path.relative_to(ROOT)),
        "scenarios": args.samples,
        "horizon_s": args.duration,
        "gammas": list(one.settings.gammas),
        "kinds": agg["kinds"],
        "cpu_count": os.cpu_count(),
        "local_1": _entry(one),
        "local_2": _entry(two),
        "dask_local_cluster_2": _entry(dask),
        "dask_quiet_2": _entry(quiet),
        "speedup_1_to_2": one.wall_s / two.wall_s,
        "speedup_target": 1.7,
        "dask_over_local_2_wall_time": dask.wall_s / two.wall_s,
        "dask_quiet_over_local_2_wall_time": quiet.wall_s / two.wall_s,
        "dask_target": "within 10 % (0.9..1.1)",
        "scenarios_per_minute_target_2_workers": 600,
        "aggregates_identical": {"local_2": same[0], "dask": same[1], "dask_quiet": same[2]},
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
