"""Benchmark of the Monte Carlo stress test (isocert.jobs.stress); prints JSON on stdout.

200 randomised scenarios of the bundled paper cell (``cells/ur5_paper.yaml``): random
reaching and the HumanRobotHandover take (right hand as the arm) with random placement,
each run in the fast kinematic loop at both gammas of the cell (1 and 15 1/s) over a SHORT
horizon of 1.0 s (500 control steps per gamma; the full task takes longer).

- scenarios per minute (wall clock, workers' start included) with 1 and 2 local worker
  processes, and the speed-up 1 -> 2 (target >= 1.7x);
- the same scenarios through a Dask ``LocalCluster`` of 2 single-threaded worker processes,
  and its ratio to the 2-process local pool (target within 10 %); beside it the previous
  way (``DaskTuning.previous()``: spawned workers, one task per scenario, Dask's event-loop
  defaults). With ``--repeat R`` the 2-worker local pool, Dask and the previous Dask way
  run R times in turn (the machine is shared: the ratios of each round and their median);
- the CPU seconds of one scenario in its worker (mean and median per executor), and what
  two free cores would give: 2 x 60 / (mean CPU s) scenarios per minute. The machine is
  shared: the wall-clock numbers depend on the others' load (``loadavg`` before and after
  each phase is printed), the CPU seconds much less;
- whether the aggregates are identical (they must be: same seed).

Run: .venv/bin/python benchmarks/stress.py [--samples N] [--duration S] [--repeat R]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
from pathlib import Path
from typing import Any

from isocert.jobs.stress import StressResult, Take, stress
from isocert.jobs.stress_exec import DaskTuning
from isocert.model.build import load_cell

ROOT = Path(__file__).resolve().parents[1]
TAKE = ROOT.parent / "shared" / "data" / "human_motion" / "vicon" / "HumanRobotHandover" / "0.csv"


def _entry(result: StressResult, load: tuple[float, float]) -> dict[str, Any]:
    timing = result.to_json()["timing"]
    cpu = [o.cpu_s for o in result.outcomes]
    mean_cpu = statistics.fmean(cpu)
    return {
        "executor": timing["executor"],
        "workers": timing["workers"],
        "wall_time_s": round(timing["wall_time_s"], 2),
        "scenarios_per_minute": round(timing["samples_per_minute"], 1),
        "scenario_cpu_s_mean": round(mean_cpu, 4),
        "scenario_cpu_s_median": round(statistics.median(cpu), 4),
        "per_minute_on_2_free_cores": round(2 * 60.0 / mean_cpu, 1),
        "loadavg_1min_before_after": [round(x, 2) for x in load],
    }


def _run(cell: Any, **kw: Any) -> tuple[StressResult, tuple[float, float]]:
    before = os.getloadavg()[0]
    result = stress(cell, **kw)
    return result, (before, os.getloadavg()[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--duration", type=float, default=1.0, help="horizon per scenario, s")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=1, help="rounds of local 2 / Dask / old Dask")
    args = parser.parse_args()
    cell = load_cell(ROOT / "cells" / "ur5_paper.yaml")
    takes = [Take(TAKE, {"arm": "right_hand"})] if TAKE.is_file() else []
    common: dict[str, Any] = {
        "samples": args.samples,
        "seed": args.seed,
        "duration_s": args.duration,
        "takes": takes,
    }
    one, load1 = _run(cell, executor="local", workers=1, **common)
    reference = json.dumps(one.to_json(timings=False))
    previous = DaskTuning.previous()
    rounds: list[dict[str, Any]] = []
    same: dict[str, bool] = {"local_2": True, "dask": True, "dask_previous": True}
    two_wall = 0.0
    for _ in range(args.repeat):
        two, load2 = _run(cell, executor="local", workers=2, **common)
        dask, load3 = _run(cell, executor="dask", workers=2, **common)
        old, load4 = _run(cell, executor="dask", workers=2, dask_tuning=previous, **common)
        two_wall = two.wall_s
        for name, r in (("local_2", two), ("dask", dask), ("dask_previous", old)):
            same[name] = same[name] and json.dumps(r.to_json(timings=False)) == reference
        entries = {
            "local_2": _entry(two, load2),
            "dask_local_cluster_2": _entry(dask, load3),
            "dask_previous_way": _entry(old, load4),
        }
        cpu = {k: v["scenario_cpu_s_mean"] for k, v in entries.items()}
        rounds.append(
            entries
            | {
                "dask_over_local_2_wall_time": round(dask.wall_s / two.wall_s, 3),
                "dask_previous_over_local_2_wall_time": round(old.wall_s / two.wall_s, 3),
                "dask_over_local_2_scenario_cpu": round(
                    cpu["dask_local_cluster_2"] / cpu["local_2"], 3
                ),
                "dask_previous_over_local_2_scenario_cpu": round(
                    cpu["dask_previous_way"] / cpu["local_2"], 3
                ),
            }
        )
    agg = one.to_json(timings=False)["aggregate"]
    last = rounds[-1]
    out = {
        "cell": str(cell.path.relative_to(ROOT)),
        "scenarios": args.samples,
        "horizon_s": args.duration,
        "gammas": list(one.settings.gammas),
        "kinds": agg["kinds"],
        "cpu_count": os.cpu_count(),
        "local_1": _entry(one, load1),
        "local_2": last["local_2"],
        "dask_local_cluster_2": last["dask_local_cluster_2"],
        "speedup_1_to_2": round(one.wall_s / two_wall, 3),
        "speedup_target": 1.7,
        "rounds": rounds,
        "median_over_rounds": {
            key: round(statistics.median(r[key] for r in rounds), 3)
            for key in (
                "dask_over_local_2_wall_time",
                "dask_previous_over_local_2_wall_time",
                "dask_over_local_2_scenario_cpu",
                "dask_previous_over_local_2_scenario_cpu",
            )
        },
        "dask_target": "within 10 % (0.9..1.1)",
        "scenarios_per_minute_target_2_workers": 600,
        "aggregates_identical": same,
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
