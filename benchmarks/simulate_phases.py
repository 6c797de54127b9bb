"""Where the wall time of one `isocert simulate cells/ur5_paper.yaml --gamma 1 15` goes.

Runs the real command in a fresh process (warm caches: one untimed run first) with the
command's own library functions wrapped to record when each phase of the PARENT process
starts and ends (wall and CPU seconds): imports, cell load, analysis, human motion, warm-up,
the runs (in the forked workers: the parent waits), verdict and files. The runs' own wall
times come from results.json (each run's ``wall_time_s``, measured in its worker), and the
critical path is the busiest worker's sum when the runs are dealt longest first. Nothing
here changes what the command computes. Prints JSON.

    .venv/bin/python benchmarks/simulate_phases.py --repeat 3
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
CELL = REPO / "cells" / "ur5_paper.yaml"

#: (module, function) pairs the child wraps; looked up by name at call time.
PHASES = [
    ("isocert.model.build", "load_cell"),
    ("isocert.jobs.analysis", "analyze_cell"),
    ("isocert.jobs.simulate", "human_motion"),
    ("isocert.jobs.simulate", "warm_up"),
    ("isocert.jobs.simulate", "run_all"),
    ("isocert.commands.simulate_cmd", "_staged"),
]

CHILD = r"""
import functools, importlib, json, os, sys, time
T0, C0 = time.perf_counter(), time.process_time()
PID, MARKS = os.getpid(), sys.argv[2]  # kept: sys.argv becomes the command's below
marks = []
import isocert.cli as cli
marks.append(["imports (isocert.cli)", 0.0, time.perf_counter() - T0, time.process_time() - C0])
def wrap(mod, name):
    m = importlib.import_module(mod)
    f = getattr(m, name)
    @functools.wraps(f)
    def g(*a, **k):
        t, c = time.perf_counter(), time.process_time()
        try:
            return f(*a, **k)
        finally:
            if os.getpid() == PID:
                marks.append([name, t - T0, time.perf_counter() - t, time.process_time() - c])
    setattr(m, name, g)
for mod, name in json.loads(sys.argv[1]):
    wrap(mod, name)
def dump():
    end = [time.perf_counter() - T0, time.process_time() - C0]
    with open(MARKS, "w") as fh:
        json.dump({"marks": marks, "end_s": end[0], "parent_cpu_s": end[1]}, fh)
import atexit
atexit.register(dump)
sys.argv = ["isocert", *sys.argv[3:]]
cli.main()
"""


def _once(out: Path, marks: Path, env: dict[str, str]) -> dict[str, Any]:
    args = ["simulate", str(CELL), "--gamma", "1", "15", "--out", str(out)]
    cmd = [sys.executable, "-c", CHILD, json.dumps(PHASES), str(marks), *args]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode not in (0, 1, 3):
        raise SystemExit(f"isocert simulate exited {proc.returncode}: {proc.stderr[-2000:]}")
    data = json.loads(marks.read_text())
    runs = json.loads((out / "results.json").read_text())["runs"]
    phases = {name: {"start_s": s, "wall_s": w, "cpu_s": c} for name, s, w, c in data["marks"]}
    run_walls = {r["name"]: r["wall_time_s"] for r in runs}
    return {"phases": phases, "end_s": data["end_s"], "parent_cpu_s": data["parent_cpu_s"],
            "runs_wall_s": run_walls, "runs_steps": {r["name"]: r["steps"] for r in runs},
            "sim_s": sum(float(r["sim_time_s"]) for r in runs), "wall_s": wall}  # fmt: skip


def _busiest_worker(walls: list[float], workers: int = 2) -> float:
    """The longest-first deal of the runs' wall times over ``workers``: the busiest one's sum."""
    load = [0.0] * workers
    for w in sorted(walls, reverse=True):
        load[load.index(min(load))] += w
    return max(load)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    a = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="isocert-phases-") as tmp:
        root = Path(tmp)
        env = os.environ | {"ISOCERT_CACHE_DIR": str(root / "cache"), "COLUMNS": "200"}
        # as installed: Python's bytecode cache on (the warm-up run writes it for this checkout)
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        _once(root / "warm", root / "warm.json", env)
        rows = [_once(root / f"o{k}", root / f"m{k}.json", env) for k in range(a.repeat)]
    names = ["imports (isocert.cli)"] + [n for _, n in PHASES]
    median = statistics.median
    summary: dict[str, Any] = {
        name: {
            "start_s": round(median(r["phases"][name]["start_s"] for r in rows), 3),
            "wall_s": round(median(r["phases"][name]["wall_s"] for r in rows), 3),
            "cpu_s": round(median(r["phases"][name]["cpu_s"] for r in rows), 3),
        }
        for name in names
        if all(name in r["phases"] for r in rows)
    }
    runs = {n: round(median(r["runs_wall_s"][n] for r in rows), 3) for n in rows[0]["runs_wall_s"]}
    end = median(r["end_s"] for r in rows)
    print(
        json.dumps(
            {
                "benchmark": "simulate phases (parent process, wall from its start)",
                "repeat": a.repeat,
                "load_average_1_5_15": [round(x, 2) for x in os.getloadavg()],
                "phases": summary,
                "command_end_s": round(end, 3),
                "command_wall_s_from_outside": round(median(r["wall_s"] for r in rows), 3),
                "imports_and_checks_before_load_cell_s": summary.get("load_cell", {}).get(
                    "start_s"
                ),
                "parent_cpu_s": round(median(r["parent_cpu_s"] for r in rows), 3),
                "runs_wall_s": runs,
                "runs_steps": rows[0]["runs_steps"],
                "runs_us_per_step": {
                    n: round(1e6 * runs[n] / rows[0]["runs_steps"][n], 1) for n in runs
                },
                "busiest_of_2_workers_s": round(_busiest_worker(list(runs.values())), 3),
                "sim_s": round(rows[0]["sim_s"], 3),
                "real_time_factor": round(rows[0]["sim_s"] / median(r["wall_s"] for r in rows), 2),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
