"""The one "inside S" test (``isocert.safety.safeset.safe_set_state``) against what it
replaced, on the same random states, one pass each (the machine is shared: read the ratios).

- ``violations``: steps outside S of a run log of T steps x P pairs, one safe set per step
  and pair: ``safe_set_state`` once per pair over all steps (now) against ``braking_bound``
  once per step and pair (the loop ``isocert.evidence.checks.safe_set_violations`` had).
- ``filter_active``: the pairs of one filter step within d_max: ``safe_set_state`` (now, in
  the NumPy reference filter) against the bare comparison ``d <= d_max`` it replaced (the
  compiled hot path, the default, does not call it).

    .venv/bin/python benchmarks/inside_s.py [--steps 2000]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from isocert.safety.safeset import SafeSetParams, braking_bound, make_safe_set, safe_set_state


def _sets(rng: np.random.Generator, n: int) -> list[SafeSetParams]:
    return [
        make_safe_set(0.23, float(rng.uniform(0.2, 1.5)), float(rng.uniform(1.0, 30.0)))
        for _ in range(n)
    ]


def _old_violations(d: np.ndarray, v: np.ndarray, sets: list[list[SafeSetParams]]) -> int:
    T, P = d.shape
    outside = 0
    for p in range(P):
        for k in range(T):
            params = sets[k][p]
            if d[k, p] > params.d_max:
                continue
            bound = float(braking_bound(np.array([max(float(d[k, p]), 0.0)]), params)[0])
            outside += bool(v[k, p] < -bound)
    return outside


def _new_violations(d: np.ndarray, v: np.ndarray, sets: list[list[SafeSetParams]]) -> int:
    T, P = d.shape
    return sum(
        int(safe_set_state(d[:, p], v[:, p], [sets[k][p] for k in range(T)]).outside.sum())
        for p in range(P)
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    out: dict[str, object] = {"steps": args.steps}
    for P in (1, 10, 20):
        sets = [_sets(rng, P) for _ in range(args.steps)]
        d = rng.uniform(-0.01, 0.1, (args.steps, P))
        v = rng.uniform(-1.5, 0.5, (args.steps, P))
        t0 = time.perf_counter()
        old = _old_violations(d, v, sets)
        t1 = time.perf_counter()
        new = _new_violations(d, v, sets)
        t2 = time.perf_counter()
        assert old == new, (old, new)  # the same answer, or the timing means nothing
        d_max = [np.array([s.d_max for s in row]) for row in sets]
        t3 = time.perf_counter()
        for k in range(args.steps):
            _ = safe_set_state(d[k], v[k], sets[k]).active
        t4 = time.perf_counter()
        for k in range(args.steps):
            _ = d[k] <= d_max[k]
        t5 = time.perf_counter()
        n = args.steps
        out[f"P{P}"] = {
            "outside_steps": new,
            "violations_old_us_per_step": 1e6 * (t1 - t0) / n,
            "violations_new_us_per_step": 1e6 * (t2 - t1) / n,
            "violations_speedup": (t1 - t0) / max(t2 - t1, 1e-12),
            "filter_active_safe_set_state_us": 1e6 * (t4 - t3) / n,
            "filter_active_compare_us": 1e6 * (t5 - t4) / n,
            "filter_active_cost_ratio": (t4 - t3) / max(t5 - t4, 1e-12),
        }
    print(json.dumps(out, indent=2, allow_nan=False))


if __name__ == "__main__":
    main()
