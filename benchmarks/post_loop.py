"""CPU time of each run's work around the loop, old code against new in the same run.

The runs of `isocert simulate cells/ur5_paper.yaml --gamma 1 15` (PyBullet, 5 runs) execute
in one process (``simulate_cell(..., workers=1, prepare_files=True)``, what a forked worker
does per run), with the library's functions wrapped to add up the CPU seconds of: the world
built for each run (``open_session``), the loop (``loop.run``), the checks after it
(``_evaluate``), the outcome sentence, the sensing bound record, the text of
timeseries.csv (``timeseries_csv``), and the pickling of each run's result (what a worker
sends back; bytes and dump + load seconds). One untimed call first (numba's cache, the
coverings). The old code is a tree given by ``--old`` (default: ``git archive main``);
both trees run alternately, ``--repeat`` times, each in a fresh process. Prints JSON.

    .venv/bin/python benchmarks/post_loop.py --repeat 3
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
CELL = REPO / "cells" / "ur5_paper.yaml"

CHILD = r"""
import json, pickle, sys, time
from pathlib import Path
import isocert.jobs.simulate as S
import isocert.sim.world_log as W
from isocert.model.build import load_cell

cpu = {}
def wrap(mod, name, key):
    f = getattr(mod, name)
    def g(*a, **k):
        t = time.process_time()
        try:
            return f(*a, **k)
        finally:
            cpu[key] = cpu.get(key, 0.0) + time.process_time() - t
    setattr(mod, name, g)
for name in ("_evaluate", "outcome_of", "sensing_bound_record", "timeseries_csv", "_one_run"):
    wrap(S, name, name)
wrap(W, "open_session", "open_session")
wrap(W, "run", "loop.run")
cell = load_cell(Path(sys.argv[1]))
S.simulate_cell(cell, gammas=[1.0, 15.0], workers=1, prepare_files=True)  # untimed
cpu.clear()
result = S.simulate_cell(cell, gammas=[1.0, 15.0], workers=1, prepare_files=True)
size, dump, load = 0, 0.0, 0.0
for r in result.runs:
    t = time.process_time()
    data = pickle.dumps(r, protocol=pickle.HIGHEST_PROTOCOL)
    dump += time.process_time() - t
    t = time.process_time()
    pickle.loads(data)
    load += time.process_time() - t
    size += len(data)
cpu["pickle dump + load"] = dump + load
out = {k: round(v, 4) for k, v in cpu.items()}
out["pickled_MB"] = round(size / 1e6, 3)
out["steps"] = sum(r.log.steps for r in result.runs)
import isocert
out["isocert"] = str(Path(isocert.__file__).parent)
print(json.dumps(out))
"""

AFTER = ("_evaluate", "outcome_of", "sensing_bound_record", "timeseries_csv")


def _once(tree: Path, env: dict[str, str]) -> dict[str, Any]:
    run_env = env | {"PYTHONPATH": str(tree)}
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, str(CELL)],
        env=run_env, capture_output=True, text=True, check=False, cwd=tempfile.gettempdir(),
    )  # fmt: skip
    if proc.returncode != 0:
        raise SystemExit(f"the child failed ({tree}): {proc.stderr[-2000:]}")
    data: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    data["after the loop"] = round(sum(data.get(k, 0.0) for k in AFTER), 4)
    data["around the loop"] = round(data["after the loop"] + data["open_session"], 4)
    return data


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--old", type=Path, default=None, help="a tree with isocert/ (default: main)")
    args = ap.parse_args()
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # as an installed isocert runs
    env.setdefault("ISOCERT_CACHE_DIR", tempfile.mkdtemp(prefix="isocert-bench-"))
    with tempfile.TemporaryDirectory() as tmp:
        old = args.old
        if old is None:
            old = Path(tmp) / "old"
            old.mkdir()
            archive = subprocess.run(
                ["git", "-C", str(REPO), "archive", "main", "isocert", "body_regions", "cells"],
                capture_output=True, check=True,
            ).stdout  # fmt: skip
            subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        trees = {"old": old, "new": REPO}
        rounds: dict[str, list[dict[str, Any]]] = {"old": [], "new": []}
        for _ in range(args.repeat):
            for name, tree in trees.items():
                rounds[name].append(_once(tree, env))
    keys = [k for k in rounds["new"][0] if k not in ("steps", "pickled_MB", "isocert")]
    median = {
        name: {k: round(statistics.median(r[k] for r in rs), 4) for k in keys}
        for name, rs in rounds.items()
    }
    ratio = {
        k: round(median["old"][k] / median["new"][k], 2) if median["new"][k] > 0 else None
        for k in keys
    }
    print(
        json.dumps(
            {
                "command": "isocert simulate cells/ur5_paper.yaml --gamma 1 15 (5 runs, PyBullet)",
                "unit": "CPU s, summed over the 5 runs, median of the rounds",
                "steps": rounds["new"][0]["steps"],
                "pickled_MB": {n: rs[0]["pickled_MB"] for n, rs in rounds.items()},
                "old": median["old"],
                "new": median["new"],
                "old_over_new": ratio,
                "rounds": rounds,
            },
            indent=1,
        )
    )


if __name__ == "__main__":
    main()
