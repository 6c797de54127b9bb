"""Benchmark of the ellipse covering (isocert.safety.covering); prints JSON on stdout.

- coverage (of the TRUE SI set, not the rounded one) against n and q, both braking curves,
  with the greedy-only construction as the baseline it has to beat;
- the worst edge margin of dense ellipse boundary samples against the real edges;
- build time of a normalised covering against the cost of scaling it (the hot path);
- how many builds a configuration sweep of a UR5-like robot triggers.

Run: .venv/bin/python benchmarks/covering.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Any

import numpy as np

from isocert.safety.covering import (
    CoveringCache,
    build_normalised,
    coverage,
    outside_points,
    params_key,
)
from isocert.safety.safeset import (
    Braking,
    SafeSetParams,
    make_safe_set,
    safe_set_area,
    safe_set_margin,
)

V_MAX = 1.5  # m/s, UR5 along u_s (math.md section 4)
A_MAX = 30.0  # m/s^2
V_PFL = 0.2324  # m/s, paper Table I


def params_for(q: float, braking: Braking) -> SafeSetParams:
    v_pfl = q * V_MAX
    return make_safe_set(
        v_pfl, V_MAX, A_MAX, braking=braking, v_star=v_pfl if braking == "kinematic" else 0.0
    )


def edge_margin(cov: Any, p: SafeSetParams, samples: int = 4096) -> float:
    """Smallest normalised margin of ellipse boundary samples to the real edges (> 0 inside)."""
    th = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
    d = cov.D[:, None] + cov.a[:, None] * np.cos(th)[None, :]
    v = cov.V[:, None] + cov.b[:, None] * np.sin(th)[None, :]
    return float(safe_set_margin(d, v, p).min())


def coverage_table(qs: list[float], ns: list[int]) -> tuple[list[dict[str, Any]], float]:
    rows: list[dict[str, Any]] = []
    worst_margin = np.inf
    for braking in ("paper", "kinematic"):
        for q in qs:
            p = params_for(q, braking)
            for n in ns:
                cache = CoveringCache(n, directory=None)
                cov = cache.scaled(p)
                nc = cache.normalised(p)
                margin = edge_margin(cov, p)
                worst_margin = min(worst_margin, margin)
                row: dict[str, Any] = {
                    "braking": braking,
                    "v_star_over_v_pfl": 1.0 if braking == "kinematic" else 0.0,
                    "q": q,
                    "n": n,
                    "coverage": round(coverage(cov, p), 6),
                    "outside_points": outside_points(cov, p),
                    "min_edge_margin": margin,
                    "build_s": round(nc.build_seconds, 4),
                }
                if n in (20, 100):
                    crude = build_normalised(params_key(p, n), refine=False)
                    row["greedy_only_coverage"] = round(crude.coverage, 6)
                rows.append(row)
    return rows, float(worst_margin)


def hot_path(n: int, count: int, repeats: int) -> dict[str, Any]:
    """Time cache.scaled over a stream of configuration-like bounds, after warming the cache."""
    rng = np.random.default_rng(0)
    stream = [
        make_safe_set(V_PFL, float(vm), float(am))
        for vm, am in zip(rng.uniform(1.0, 1.9, count), rng.uniform(22.0, 42.0, count), strict=True)
    ]
    cache = CoveringCache(n, directory=None)
    t0 = time.perf_counter()
    for p in stream:
        cache.scaled(p)
    warm_s = time.perf_counter() - t0
    per_call, per_key = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        for p in stream:
            cache.scaled(p)
        per_call.append((time.perf_counter() - t) / count)
        t = time.perf_counter()
        for p in stream:
            params_key(p, n)
        per_key.append((time.perf_counter() - t) / count)
    scaled_us = statistics.median(per_call) * 1e6
    build_mean = cache.build_seconds / max(cache.builds, 1)
    return {
        "n": n,
        "stream": f"{count} bounds, v_max U[1.0, 1.9] m/s, a_max U[22, 42] m/s^2, v_PFL {V_PFL}",
        "distinct_keys_built": cache.builds,
        "total_build_s": round(cache.build_seconds, 3),
        "warm_up_s": round(warm_s, 3),
        "scaled_us_per_call_median": round(scaled_us, 3),
        "scaled_us_per_call_best": round(min(per_call) * 1e6, 3),
        "key_only_us_per_call": round(statistics.median(per_key) * 1e6, 3),
        "mean_build_s": round(build_mean, 4),
        "rebuild_over_scale_ratio": round(build_mean / (scaled_us * 1e-6)),
        "target_us": 5.0,
    }


def set_areas() -> dict[str, Any]:
    """Area gain of the kinematic curve with v* = v_PFL over the paper's (v* = 0)."""
    out = {}
    for q in (0.05, 0.1, 0.2, 0.5):
        paper = safe_set_area(params_for(q, "paper"))
        kin = safe_set_area(params_for(q, "kinematic"))
        out[str(q)] = round(kin / paper, 5)
    return {"kinematic_over_paper_area (same d_max, v_up)": out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer q and n, shorter timing")
    args = ap.parse_args()
    qs = [0.05, 0.2, 1.0] if args.quick else [0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0]
    ns = [20, 100] if args.quick else [10, 20, 50, 100]
    t0 = time.perf_counter()
    rows, worst = coverage_table(qs, ns)
    in_target = [r for r in rows if r["q"] >= 0.05]
    summary = {
        f"min_coverage_n{n}": min(r["coverage"] for r in in_target if r["n"] == n) for n in ns
    }
    for n in (20, 100):
        if n in ns:
            summary[f"min_greedy_only_coverage_n{n}"] = min(
                r["greedy_only_coverage"] for r in in_target if r["n"] == n
            )
    summary["outside_points_total"] = sum(r["outside_points"] for r in rows)
    summary["max_real_edge_violation"] = max(0.0, -worst)
    summary["min_real_edge_margin_normalised"] = worst
    summary["max_build_s"] = max(r["build_s"] for r in rows)
    result = {
        "setup": {"v_max_m_s": V_MAX, "a_max_m_s2": A_MAX, "coverage_of": "true SI set"},
        "summary": summary,
        "targets": {"coverage_n20": 0.96, "coverage_n100": 0.99, "scaled_us": 5.0},
        "hot_path": hot_path(100, 300 if args.quick else 2000, 5 if args.quick else 20),
        "areas": set_areas(),
        "table": rows,
        "benchmark_s": round(time.perf_counter() - t0, 1),
    }
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
