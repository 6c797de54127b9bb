"""The paper cell's five runs, this tree against an older one: CPU seconds per run of the
control loop (``loop.run``) and of the whole worker task (``simulate._one_run``: the loop, the
checks, the sentence and the timeseries.csv text). Prints JSON.

The old code is a source tree of an earlier commit, e.g. main before the loop's work:

    git archive ea9ef78 isocert body_regions cells | tar -x -C /tmp/old
    mv /tmp/old/body_regions /tmp/old/isocert/ && cp -r /tmp/old/cells /tmp/old/isocert/
    .venv/bin/python benchmarks/loop_runs.py --old /tmp/old --rounds 3

Each measurement is a fresh process of either tree (the old one imported ahead of the
installed package), alternated, so a change of the machine's load hits both; each process
runs the five runs ``--repeat`` + 1 times (the first untimed: numba and covering caches) in
one process (``workers=1``) and keeps the least CPU time per run. CPU time, not wall time:
the machine may be shared. ``--plant`` pybullet (the command's, default) or kinematic.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
CELL = REPO / "cells" / "ur5_paper.yaml"


def _child(plant: str, repeat: int) -> dict[str, Any]:
    """In a fresh process of one tree: the least CPU seconds per run."""
    import isocert.jobs.simulate as js
    import isocert.sim.world_log as wl
    from isocert.model.build import load_cell
    from isocert.sim.loop import KinematicPlant
    from isocert.sim.runtime import tune_malloc

    tune_malloc()
    cell = load_cell(CELL)
    factory = (lambda c: KinematicPlant(c.spec.controller.dt)) if plant == "kinematic" else None
    best: dict[str, dict[str, float]] = {}
    loop_cpu: list[float] = []
    one, run_js = js._one_run, js.run  # world_log.run is the same function

    def timed_run(*a: Any, **k: Any) -> Any:
        c0 = time.process_time()
        out = run_js(*a, **k)
        loop_cpu.append(time.process_time() - c0)
        return out

    def timed_one(s: Any, i: int, progress: Any) -> Any:
        c0 = time.process_time()
        out = one(s, i, progress)
        row = best.setdefault(out[0].name, {"loop_s": float("inf"), "run_s": float("inf")})
        row["loop_s"] = min(row["loop_s"], loop_cpu.pop())
        row["run_s"] = min(row["run_s"], time.process_time() - c0)
        row["steps"] = float(out[0].log.steps)
        return out

    js._one_run, js.run, wl.run = timed_one, timed_run, timed_run
    for k in range(repeat + 1):
        if k == 1:
            best.clear()
        js.simulate_cell(
            cell, gammas=[1.0, 15.0], plant_factory=factory, workers=1, prepare_files=True
        )
    return best


def _spawn(tree: Path | None, plant: str, repeat: int) -> Any:
    """Run ``_child`` in a fresh interpreter importing ``tree`` (None: this tree)."""
    prelude = ""
    if tree is not None:  # the old tree ahead of the installed (editable) package
        prelude = (
            "import sys; sys.meta_path[:] = [f for f in sys.meta_path "
            "if 'editable' not in repr(f)]; "
            f"sys.path.insert(0, {str(tree)!r}); "
        )
    code = (
        f"{prelude}import json, runpy; m = runpy.run_path({str(Path(__file__))!r}); "
        f"print(json.dumps(m['_child']({plant!r}, {repeat})))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=False
    )
    if out.returncode:
        raise SystemExit(out.stderr[-3000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", type=Path, required=True, help="source tree of the old code")
    parser.add_argument("--rounds", type=int, default=3, help="old/new process pairs")
    parser.add_argument("--repeat", type=int, default=2, help="timed passes per process")
    parser.add_argument("--plant", choices=["pybullet", "kinematic"], default="pybullet")
    a = parser.parse_args()
    rows: dict[str, list[dict[str, Any]]] = {"old": [], "new": []}
    for k in range(a.rounds):
        ways: list[tuple[str, Path | None]] = [("old", a.old), ("new", None)]
        for way, tree in ways if k % 2 == 0 else reversed(ways):
            rows[way].append(_spawn(tree, a.plant, a.repeat))
    runs: dict[str, Any] = {}
    for name in rows["new"][0]:
        entry: dict[str, Any] = {"steps": int(rows["new"][0][name]["steps"])}
        for part in ("loop_s", "run_s"):
            old = min(r[name][part] for r in rows["old"])
            new = min(r[name][part] for r in rows["new"])
            entry[part] = {"old": round(old, 4), "new": round(new, 4)}
            entry[part]["old_over_new"] = round(old / new, 3)
            entry[f"{part[:-2]}_us_per_step"] = {
                "old": round(old / entry["steps"] * 1e6, 1),
                "new": round(new / entry["steps"] * 1e6, 1),
            }
        runs[name] = entry
    print(
        json.dumps(
            {
                "benchmark": "loop_runs (paper cell, five runs, CPU s per run)",
                "plant": a.plant,
                "old_tree": str(a.old),
                "rounds": a.rounds,
                "load_average_1_5_15": [round(x, 2) for x in os.getloadavg()],
                "runs": runs,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
