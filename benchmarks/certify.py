"""Benchmark of the closed-loop certificate (isocert.jobs.certify_brake); prints JSON on stdout.

- CPU and wall time of ``isocert certify``'s parts on the paper cell: nominal configurations,
  ZCBF-only sampling, closed-loop classification, the envelope bisection;
- the envelope bisection with pruning (a state certified at V is not re-run below V; the
  first failure ends a step) against the obvious bisection that re-runs every state at every
  step: same envelope, ratio of brake runs and of time.

Run: .venv/bin/python benchmarks/certify.py [--configurations 40] [--samples 30]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from isocert.jobs.certify import certify, nominal_configurations
from isocert.jobs.certify_brake import (
    BrakeState,
    certified_speed,
    draw_states,
    human_bound,
    qp_feasible,
    rollout_check,
)
from isocert.model.build import load_cell
from isocert.safety.covering import CoveringCache
from isocert.sim.runtime import tune_malloc
from isocert.sim.scenario import make_filter

CELL = Path(__file__).resolve().parents[1] / "cells" / "ur5_paper.yaml"


def naive_speed(check, states: list[BrakeState], hi: float, tol: float) -> tuple[float, int]:  # type: ignore[no-untyped-def]
    """Bisection that checks every admissible state at every step; (V, brake runs)."""
    runs = 0

    def ok(v: float) -> bool:
        nonlocal runs
        good = True
        for s in states:
            if s.closing_speed <= v:
                runs += 1
                good &= bool(check(s, v))
        return good

    if ok(hi):
        return hi, runs
    lo, top = 0.0, hi
    if not ok(lo):
        return 0.0, runs
    while top - lo > tol:
        mid = 0.5 * (lo + top)
        lo, top = (mid, top) if ok(mid) else (lo, mid)
    return lo, runs


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--configurations", type=int, default=40)
    ap.add_argument("--samples", type=int, default=30)
    args = ap.parse_args()
    tune_malloc()
    cell = load_cell(CELL)
    t0, c0 = time.perf_counter(), time.process_time()
    cert = certify(cell, configurations=args.configurations, closed_loop_samples=args.samples)
    total = (time.perf_counter() - t0, time.process_time() - c0)
    loop = cert.closed_loop
    assert loop is not None

    cache = CoveringCache(cell.spec.safety.ellipses)
    conf = nominal_configurations(cell, args.configurations, cache=cache)
    safety = make_filter(cell, 1.0, enabled=True, solver="daqp", cache=cache)
    bound = human_bound(cell)
    rng = np.random.default_rng(np.random.SeedSequence([0, 13]))
    states = draw_states(cell, safety, conf.q, conf.qdot, args.samples, bound.max_speed_m_s,
                         2.0, rng).states  # fmt: skip
    gammas = tuple(cell.spec.safety.gamma)
    needing = [s for s in states if not qp_feasible(cell, safety, s, gammas,
                                                    bound.max_acceleration_m_s2)]  # fmt: skip
    base = rollout_check(cell, safety, bound.max_acceleration_m_s2, 1.0)
    calls = {"n": 0}

    def counted(s: BrakeState, v: float) -> bool:
        calls["n"] += 1
        return base(s, v)

    t1 = time.process_time()
    pruned, _, _ = certified_speed(counted, needing, 2.0, 0.01)
    pruned_s = time.process_time() - t1
    t2 = time.process_time()
    naive, naive_runs = naive_speed(base, needing, 2.0, 0.01)
    naive_s = time.process_time() - t2
    print(
        json.dumps(
            {
                "cell": str(CELL.name),
                "configurations": args.configurations,
                "closed_loop_samples": len(loop.verdicts),
                "certify_wall_s": round(total[0], 2),
                "certify_cpu_s": round(total[1], 2),
                "uncertified": loop.uncertified,
                "certified_human_speed_m_s": loop.certified_speed_m_s,
                "envelope_states": len(needing),
                "pruned": {
                    "speed_m_s": pruned,
                    "brake_runs": calls["n"],
                    "cpu_s": round(pruned_s, 2),
                },
                "naive": {"speed_m_s": naive, "brake_runs": naive_runs, "cpu_s": round(naive_s, 2)},
                "same_envelope": math.isclose(pruned, naive),
                "naive_over_pruned_cpu": round(naive_s / max(pruned_s, 1e-9), 2),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
