"""The compiled sensing bound (isocert.human.estimate_bound_fast) against an earlier version
of the same file, on the same inputs, alternated; prints JSON on stdout.

The inputs are the ones ``human_motion`` hands to ``bound_series`` for the paper cell, its
whole-body variant and the recorded-take cell (that one needs ../shared). Reports the median
CPU seconds of each version, the ratio old / new, and whether the outputs are identical bit
for bit. The old file is compiled without numba's disk cache (its first call is excluded).

Run:
    git show ea9ef78:isocert/human/estimate_bound_fast.py > /tmp/bound_old.py
    .venv/bin/python benchmarks/estimate_bound_ab.py /tmp/bound_old.py [--repeats N]
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from isocert.human import estimate_bound_fast as new
from isocert.model.build import load_cell
from isocert.sim.scenario import human_motion

est = importlib.import_module(
    "isocert.human.estimate"
)  # the module (the package exports a function)
ROOT = Path(__file__).resolve().parents[1]
CELLS = {
    "ur5_paper": (ROOT / "cells" / "ur5_paper.yaml", 19.59),
    "ur5_paper_whole_body": (ROOT / "cells" / "ur5_paper_whole_body.yaml", 24.0),
    "recorded_hammering": (ROOT / "cells" / "scenarios" / "recorded_hammering.yaml", 30.0),
}


def _load_old(path: Path) -> Any:
    text = path.read_text(encoding="utf-8").replace("cache=True", "cache=False")
    spec = importlib.util.spec_from_loader("bound_old", loader=None)
    assert spec is not None
    module = importlib.util.module_from_spec(spec)
    exec(compile(text, str(path), "exec"), module.__dict__)
    return module


def _inputs(cell_path: Path, horizon: float) -> dict[str, Any]:
    captured: dict[str, Any] = {}
    original = est.bound_series_for_hot_path

    def capture() -> Any:
        def keep(**kw: Any) -> Any:
            captured.update(kw)
            return original()(**kw)

        return keep

    est.bound_series_for_hot_path = capture
    try:
        human_motion(load_cell(cell_path), horizon, 0)
    finally:
        est.bound_series_for_hot_path = original
    return captured


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path, help="an earlier estimate_bound_fast.py")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    old = _load_old(args.old)
    cases: dict[str, Any] = {}
    for name, (path, horizon) in CELLS.items():
        if not (ROOT.parent / "shared").is_dir() and name == "recorded_hammering":
            cases[name] = "left out: ../shared (the Vicon take) is missing"
            continue
        kw = _inputs(path, horizon)
        outs = {"old": old.bound_series(**kw), "new": new.bound_series(**kw)}  # compiled, loaded
        cpu: dict[str, list[float]] = {"old": [], "new": []}
        for _ in range(args.repeats):
            for label, module in (("old", old), ("new", new)):
                c0 = time.process_time()
                outs[label] = module.bound_series(**kw)
                cpu[label].append(time.process_time() - c0)
        med = {k: statistics.median(v) for k, v in cpu.items()}
        cases[name] = {
            "frames": int(kw["gain"].shape[0]),
            "points": int(kw["gain"].shape[1]),
            "window": int(kw["window"]),
            "old_cpu_ms": round(med["old"] * 1e3, 2),
            "new_cpu_ms": round(med["new"] * 1e3, 2),
            "old_over_new": round(med["old"] / med["new"], 2),
            "identical_bit_for_bit": all(
                np.array_equal(a, b) for a, b in zip(outs["old"], outs["new"], strict=True)
            ),
        }
    print(json.dumps({"old": str(args.old), "repeats": args.repeats, "cases": cases}, indent=2))


if __name__ == "__main__":
    main()
