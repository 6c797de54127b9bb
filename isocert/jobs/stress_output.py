"""Aggregates, JSON rows, JUnit and the output files of the stress test
(``isocert.jobs.stress``)."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from isocert.files import atomic_write

if TYPE_CHECKING:
    from isocert.jobs.stress import RunSummary, StressResult

#: Quantiles of the reported distributions (inverted CDF: always a sampled value).
QUANTILES = (0.5, 0.9, 0.99)


# --------------------------------------------------------------------------- aggregate


def _neg(key: tuple[float, int, int, int]) -> tuple[float, ...]:
    return tuple(-float(x) for x in key)


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _stats(values: Sequence[float]) -> dict[str, Any]:
    """count, min, quantiles (inverted CDF), max, mean; non-finite values become None."""
    if not values:
        return {"count": 0}
    arr = np.asarray(values, dtype=float)
    out: dict[str, Any] = {"count": int(arr.size), "min": _finite_or_none(float(arr.min()))}
    for q in QUANTILES:
        out[f"p{round(q * 100)}"] = _finite_or_none(
            float(np.quantile(arr, q, method="inverted_cdf"))
        )
    out["max"] = _finite_or_none(float(arr.max()))
    out["mean"] = _finite_or_none(float(arr.mean())) if np.all(np.isfinite(arr)) else None
    return out


def _runs_at(result: StressResult, gamma: float) -> list[tuple[int, RunSummary]]:
    return [(o.index, r) for o in result.outcomes for r in o.runs if r.gamma == gamma]


def aggregate(result: StressResult) -> dict[str, Any]:
    per_gamma = []
    for gamma in result.settings.gammas:
        runs = _runs_at(result, gamma)
        regions = []
        for k, rid in enumerate(result.regions):
            rs = [(i, r.regions[k]) for i, r in runs]
            ratios = [g.ratio for _, g in rs]
            worst_i, worst_g = max(rs, key=lambda x: (x[1].ratio, x[1].worst_energy_J, -x[0]))
            regions.append(
                {
                    "id": rid,
                    "e_max_J": worst_g.e_max_J,
                    "energy_ratio": _stats(ratios),
                    "worst_energy_J": _stats([g.worst_energy_J for _, g in rs]),
                    "samples_with_contact": sum(g.contacts > 0 for _, g in rs),
                    "samples_over_e_max": sum(not g.passed for _, g in rs),
                    "worst_sample": worst_i,
                }
            )
        cycle = [r.cycle_time_s for _, r in runs if r.cycle_time_s is not None]
        margins = [
            r.worst_safe_set_margin_m_s for _, r in runs if r.worst_safe_set_margin_m_s is not None
        ]
        per_gamma.append(
            {
                "gamma": gamma,
                "runs": len(runs),
                "regions": regions,
                "invariance": {
                    "samples_outside_safe_set": sum(r.steps_outside_safe_set > 0 for _, r in runs),
                    "steps_outside_safe_set": _counts([r.steps_outside_safe_set for _, r in runs]),
                    "worst_safe_set_margin_m_s": min(margins) if margins else None,
                    "steps_outside_covering": _counts([r.outside_covering_steps for _, r in runs]),
                },
                "infeasible_steps": _counts([r.infeasible_steps for _, r in runs]),
                "fallback_steps": _counts([r.fallback_steps for _, r in runs]),
                "contacts": _counts([r.contacts for _, r in runs]),
                "sustained_contacts": _counts([r.sustained_contacts for _, r in runs]),
                "cycle_time_s": _stats(cycle),
                "not_completed": sum(r.cycle_time_s is None for _, r in runs),
                "steps": _stats([float(r.steps) for _, r in runs]),
            }
        )
    kinds: dict[str, int] = {}
    for o in result.outcomes:
        kinds[o.kind] = kinds.get(o.kind, 0) + 1
    return {
        "samples": len(result.outcomes),
        "kinds": dict(sorted(kinds.items())),
        "gammas": per_gamma,
    }


def _counts(values: Sequence[int]) -> dict[str, Any]:
    return {
        "total": int(sum(values)),
        "samples_with_any": int(sum(v > 0 for v in values)),
        "max_per_sample": int(max(values, default=0)),
    }


def run_json(r: RunSummary, timings: bool) -> dict[str, Any]:
    out = {
        "gamma": r.gamma,
        "steps": r.steps,
        "regions": [
            {
                "id": g.id,
                "worst_energy_J": g.worst_energy_J,
                "e_max_J": g.e_max_J,
                "energy_ratio": _finite_or_none(g.ratio),
                "contacts": g.contacts,
                "max_contact_speed_m_s": g.max_contact_speed_m_s,
            }
            for g in r.regions
        ],
        "steps_outside_safe_set": r.steps_outside_safe_set,
        "worst_safe_set_margin_m_s": r.worst_safe_set_margin_m_s,
        "infeasible_steps": r.infeasible_steps,
        "fallback_steps": r.fallback_steps,
        "outside_covering_steps": r.outside_covering_steps,
        "contacts": r.contacts,
        "sustained_contacts": r.sustained_contacts,
        "cycle_time_s": r.cycle_time_s,
        "completed": r.completed,
        "active_steps": r.active_steps,
        "min_distance_m": r.min_distance_m,
    }
    if timings:
        out["wall_time_s"] = r.wall_s
    return out


def _strip_timing(run_json: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in run_json.items() if k != "wall_time_s"}


# --------------------------------------------------------------------------- output


def stress_junit(result: StressResult) -> bytes:
    """JUnit XML: testsuite "stress", one testcase per region (worst contact energy <= E_max
    over every sample and gamma), one for forward invariance (no step outside S) and, in the
    kinematic loop, "robot links" as an ``<error type="NotChecked">`` (the links' geometry
    was not checked: a CI job must not read the file as green; the same check as the
    verdict's, ``evidence.verdict_runs.LINKS_CHECK``)."""
    from isocert.evidence.verdict_runs import LINKS_CHECK, LINKS_NOT_CHECKED

    root = ET.Element("testsuites", name="isocert stress")
    cases: list[tuple[str, str | None, str]] = []
    for k, rid in enumerate(result.regions):
        rows = [(o, r, r.regions[k]) for o in result.outcomes for r in o.runs]
        bad = [(o, r, g) for o, r, g in rows if not g.passed]
        o, r, g = max(rows, key=lambda x: (x[2].ratio, x[2].worst_energy_J, -x[0].index))
        text = (
            f"worst contact energy {g.worst_energy_J:.6g} J (E_max {g.e_max_J:.6g} J) in sample "
            f"{o.index} at gamma {r.gamma:g}; {len(bad)} of {len(rows)} runs over E_max"
        )
        cases.append((f"{rid}: worst contact energy <= E_max", text if bad else None, text))
    outside = [(o, r) for o in result.outcomes for r in o.runs if r.steps_outside_safe_set]
    total = sum(r.steps_outside_safe_set for _, r in outside)
    text = f"{len(outside)} runs with steps outside S ({total} steps)"
    if outside:
        o, r = max(outside, key=lambda x: (x[1].steps_outside_safe_set, -x[0].index))
        text += f"; most in sample {o.index} at gamma {r.gamma:g}"
    cases.append(("forward invariance: no step outside S", text if outside else None, text))
    failures = sum(f is not None for _, f, _ in cases)
    unchecked = None
    if result.settings.plant != "pybullet":
        unchecked = f"{LINKS_NOT_CHECKED}; re-run `isocert stress CELL --pybullet` to check them"
    suite = ET.SubElement(
        root, "testsuite", name="stress", tests=str(len(cases) + (unchecked is not None)),
        failures=str(failures), errors=str(int(unchecked is not None)), skipped="0", time="0",
    )  # fmt: skip
    props = ET.SubElement(suite, "properties")
    for key, value in (
        ("cell", result.cell),
        ("samples", str(len(result.outcomes))),
        ("seed", str(result.settings.seed)),
    ):
        ET.SubElement(props, "property", name=key, value=value)
    for name, failure, text in cases:
        case = ET.SubElement(
            suite, "testcase", classname="isocert.jobs.stress", name=name, time="0"
        )
        if failure is not None:
            ET.SubElement(case, "failure", message=failure, type="StressFailure").text = failure
        ET.SubElement(case, "system-out").text = text
    if unchecked is not None:
        case = ET.SubElement(
            suite, "testcase", classname="isocert.jobs.stress", name=LINKS_CHECK, time="0"
        )
        ET.SubElement(case, "error", message=unchecked, type="NotChecked").text = unchecked
    root.set("tests", str(len(cases) + (unchecked is not None)))
    root.set("failures", str(failures))
    root.set("errors", str(int(unchecked is not None)))
    ET.indent(root)
    data: bytes = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    return data


def write_stress(result: StressResult, out: Path, meta: dict[str, Any] | None = None) -> list[Path]:
    """Write ``stress.json``, ``junit.xml`` and ``worst/<index>.yaml`` under ``out``, each
    atomically; returns the paths written. ``meta`` is merged into the top of stress.json."""
    out.mkdir(parents=True, exist_ok=True)
    data = result.to_json() | (meta or {})
    written = [
        atomic_write(out / "stress.json", json.dumps(data, indent=2, allow_nan=False) + "\n")
    ]
    written.append(atomic_write(out / "junit.xml", stress_junit(result)))
    folder = out / "worst"
    folder.mkdir(exist_ok=True)
    for o in result.worst_cases():
        header = (
            f"# isocert stress: worst case, sample {o.index} of {len(result.outcomes)} "
            f"(stress seed {result.settings.seed}, {o.kind}, plant {result.settings.plant}).\n"
            f"# Replay: isocert simulate {folder.name}/{o.index}.yaml; the numbers are in "
            "stress.json (worst).\n"
        )
        text = header + yaml.safe_dump(o.cell, sort_keys=False, allow_unicode=True)
        written.append(atomic_write(folder / f"{o.index}.yaml", text))
    return written
