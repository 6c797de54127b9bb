"""Benchmark of the human-motion stage of ``simulate`` (``isocert.sim.scenario.human_motion``):
the Kalman filter's NumPy reference frame loop against the fast one, in the same run, on the
same inputs, alternated; prints JSON on stdout.

Cases: the paper cell (500 Hz camera), its whole-body variant, a recorded-take cell
(``cells/scenarios/recorded_hammering.yaml``, a Vicon take from ../shared at 60 Hz; left out
when ../shared is missing) over the horizon ``simulate`` uses, and the motion part of the
stress samples of ``benchmarks/stress.py`` (random reaching and the handover take, 1 s).

Per case and path: the median wall (perf_counter) and CPU (process_time) seconds of
``estimate`` (camera + filter + sensing bound) and of the whole ``human_motion`` (motion
source, sampling, estimate), the compiled sensing bound's share, the ratios numpy / fast,
and whether the two paths' estimates are identical bit for bit (they must be). The first
call in a fresh process (numba's disk cache load of the kernels) is measured apart, in
subprocesses. The machine may be shared: CPU seconds and ratios are the numbers to read.

Run: .venv/bin/python benchmarks/estimate.py [--repeats N] [--stress-samples N]
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from isocert.human import HumanEstimate, samples
from isocert.jobs.simulate import planned_runs
from isocert.model.build import Cell, load_cell
from isocert.sim import scenario
from isocert.sim.plan import RunPlan

est = importlib.import_module(
    "isocert.human.estimate"
)  # the module (the package exports a function)
ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
TAKE = SHARED / "data" / "human_motion" / "vicon" / "HumanRobotHandover" / "0.csv"
CELLS = {
    "ur5_paper": ROOT / "cells" / "ur5_paper.yaml",
    "ur5_paper_whole_body": ROOT / "cells" / "ur5_paper_whole_body.yaml",
    "recorded_hammering": ROOT / "cells" / "scenarios" / "recorded_hammering.yaml",
}
PATHS = ("numpy", "fast")
FIELDS = ("position", "velocity", "acceleration", "valid", "position_bound")


class _BoundTimer:
    """Wraps the sensing bound's hot path to add up its wall seconds."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._inner = est.bound_series_for_hot_path

    def __call__(self) -> Callable[..., Any]:
        inner = self._inner()

        def timed(**kw: Any) -> Any:
            t0 = time.perf_counter()
            out = inner(**kw)
            self.seconds += time.perf_counter() - t0
            return out

        return timed


def _horizon(cell: Cell) -> float:
    rp = RunPlan.from_cell(cell)
    return rp.horizon_s([rp.method(n) for n, _ in planned_runs(cell, [1.0, 15.0], None)])


def _identical(a: HumanEstimate, b: HumanEstimate) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in FIELDS)


def _measure(jobs: list[tuple[Cell, float, int]], repeats: int) -> dict[str, Any]:
    """Alternate the paths ``repeats`` times over every (cell, horizon, seed) job."""
    timer = _BoundTimer()
    est.bound_series_for_hot_path = timer  # type: ignore[assignment]
    rows: dict[str, dict[str, list[float]]] = {
        p: {k: [] for k in ("est_wall", "est_cpu", "motion_wall", "motion_cpu", "bound")}
        for p in PATHS
    }
    same = True
    try:
        for _ in range(repeats):
            for path in PATHS:
                os.environ[est.ESTIMATE_PATH_ENV] = path
                est_wall = est_cpu = motion_wall = motion_cpu = 0.0
                timer.seconds = 0.0
                for cell, horizon, seed in jobs:
                    s = cell.spec.human.sensing
                    w0, c0 = time.perf_counter(), time.process_time()
                    truth = samples(
                        scenario.motion_source(cell, seed), horizon, cell.spec.controller.dt
                    )
                    w1, c1 = time.perf_counter(), time.process_time()
                    seen = est.estimate(
                        truth, rate_hz=s.rate_hz, noise_std_m=s.noise_std, latency_s=s.latency,
                        seed=seed, max_acceleration=scenario.human_acceleration_bound(cell),
                        max_speed=float(cell.spec.human.max_speed),
                    )  # fmt: skip
                    w2, c2 = time.perf_counter(), time.process_time()
                    scenario.human_track(truth, seen, [r.id for r in cell.regions])
                    w3, c3 = time.perf_counter(), time.process_time()
                    est_wall, est_cpu = est_wall + w2 - w1, est_cpu + c2 - c1
                    motion_wall, motion_cpu = motion_wall + w3 - w0, motion_cpu + c3 - c0
                r = rows[path]
                r["est_wall"].append(est_wall)
                r["est_cpu"].append(est_cpu)
                r["motion_wall"].append(motion_wall)
                r["motion_cpu"].append(motion_cpu)
                r["bound"].append(timer.seconds)
        for cell, horizon, seed in jobs:  # untimed: the two paths' estimates, compared
            got = []
            for path in PATHS:
                os.environ[est.ESTIMATE_PATH_ENV] = path
                got.append(scenario.human_motion(cell, horizon, seed)[1])
            same = same and _identical(got[0], got[1])
    finally:
        est.bound_series_for_hot_path = timer._inner  # type: ignore[method-assign]
        os.environ.pop(est.ESTIMATE_PATH_ENV, None)
    med = {p: {k: statistics.median(v) for k, v in rows[p].items()} for p in PATHS}
    out: dict[str, Any] = {p: {f"{k}_s": round(v, 4) for k, v in med[p].items()} for p in PATHS}
    out["numpy_over_fast"] = {
        k: round(med["numpy"][k] / med["fast"][k], 2)
        for k in ("est_wall", "est_cpu", "motion_wall", "motion_cpu")
    }
    out["identical_bit_for_bit"] = same
    return out


def _first_call(cell: Path, path: str) -> float:
    """Wall seconds of the first ``human_motion`` in a fresh process (imports excluded)."""
    code = (
        "import time, sys\n"
        "from isocert.model.build import load_cell\n"
        "from isocert.sim.scenario import human_motion\n"
        "import isocert.human.estimate_bound_fast, isocert.human.estimate_fast\n"
        f"cell = load_cell({str(cell)!r})\n"
        "t = time.perf_counter(); human_motion(cell, 19.59, 0)\n"
        "print(time.perf_counter() - t)\n"
    )
    env = dict(os.environ, **{est.ESTIMATE_PATH_ENV: path})
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return float(done.stdout.strip().splitlines()[-1])


def _stress_jobs(n: int) -> list[tuple[Cell, float, int]]:
    from isocert.jobs.stress import StressSettings, Take, draw_variants
    from isocert.model.cell import parse_cell

    base = load_cell(CELLS["ur5_paper"])
    takes = (Take(TAKE, {"arm": "right_hand"}),) if TAKE.is_file() else ()
    settings = StressSettings(samples=n, seed=0, gammas=(1.0, 15.0), duration_s=1.0, takes=takes)
    jobs = []
    for seed, _, variant in draw_variants(base, settings):
        cell = replace(base, spec=parse_cell(variant, str(base.path)))
        jobs.append((cell, 1.0, seed))
    return jobs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--stress-samples", type=int, default=40)
    args = parser.parse_args()
    cases: dict[str, Any] = {}
    for name, path in CELLS.items():
        if name == "recorded_hammering" and not SHARED.is_dir():
            cases[name] = "left out: ../shared (the Vicon take) is missing"
            continue
        cell = load_cell(path)
        horizon = _horizon(cell)
        seed = cell.spec.sim.seed
        truth = samples(scenario.motion_source(cell, seed), horizon, cell.spec.controller.dt)
        s = cell.spec.human.sensing
        _measure([(cell, horizon, seed)], 1)  # warm: numba kernels loaded, take read
        cases[name] = {
            "horizon_s": round(horizon, 3),
            "control_steps": len(truth.t),
            "points": len(truth.names),
            "camera": {"rate_hz": s.rate_hz, "noise_std_m": s.noise_std, "latency_s": s.latency},
            **_measure([(cell, horizon, seed)], args.repeats),
        }
    jobs = _stress_jobs(args.stress_samples)
    _measure(jobs[:2], 1)
    cases["stress_samples"] = {
        "samples": len(jobs),
        "horizon_s": 1.0,
        "note": "summed over the samples; simulate_cell's human_motion of each stress sample",
        **_measure(jobs, max(args.repeats // 2, 1)),
    }
    first = {p: round(_first_call(CELLS["ur5_paper"], p), 3) for p in PATHS}
    out = {
        "what": "human_motion of simulate: NumPy reference frame loop vs the fast one",
        "cpu_count": os.cpu_count(),
        "loadavg_1min": round(os.getloadavg()[0], 2),
        "repeats": args.repeats,
        "cases": cases,
        "first_call_in_fresh_process_s": {
            "ur5_paper": first,
            "note": "numba's disk-cache load of the kernels (the bound's for both paths)",
        },
    }
    print(json.dumps(out, indent=2, allow_nan=False))


if __name__ == "__main__":
    main()
