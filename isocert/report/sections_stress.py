"""Report section on the stress test (stress.json of ``isocert stress``): settings, the
histogram and distribution of E / E_max, invariance and cycle times per gamma, worst cases."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from isocert.evidence.verdict import STRESS_COMMAND, energy_ratio
from isocert.report.figures_stress import (
    RegionGamma,
    figure_stress_histogram,
    quantile,
    stress_ratios,
)
from isocert.report.format import Cell, cell_path, figure_entry, num
from isocert.results.folder import FolderData
from isocert.results.io import ReportError


def _ratio_text(x: float) -> str:
    return "E > 0 at E_max = 0" if not math.isfinite(x) else f"{x:.3f}\u00a0E_max"


def _range(v: Sequence[float], unit: str) -> str:
    return f"{num(v[0])} to {num(v[1], unit)}"


def _stress_settings(st: Mapping[str, Any]) -> list[tuple[str, str]]:
    s, agg = st["settings"], st["aggregate"]
    kinds = ", ".join(f"{k} {n}" for k, n in agg["kinds"].items())
    plant = (
        "kinematic loop (point-sphere model, commanded accelerations executed exactly)"
        if s["plant"] == "kinematic"
        else f"{s['plant']} (the cell's sim.mode)"
    )
    takes = s.get("takes") or []
    rows = [
        ("Samples", f"{len(st['samples'])} randomised human motions ({kinds})"),
        ("Seed", f"{s['seed']} (one child seed per sample index: the same seed, the same draws)"),
        ("ZCBF gains γ", ", ".join(num(g) for g in s["gammas"]) + "\u00a01/s, every sample"),
        ("Horizon of every run", num(s["duration_s"], "s")),
        ("Plant and QP solver", f"{plant}; {s['solver']}"),
    ]
    if "reaching_speed_m_s" in s:
        rows.append(
            (
                "Random reaching",
                f"speed {_range(s['reaching_speed_m_s'], 'm/s')}, in the task path's bounding "
                f"box + {num(s.get('reaching_margin_m'), 'm')}",
            )
        )
    if takes:
        rows.append(
            (
                "Recorded takes",
                f"{', '.join(str(t['file']) for t in takes)}; share "
                f"{num(s.get('recorded_fraction'))}, placement ± "
                f"{num(s.get('placement_spread_m'), 'm')} per axis, yaw "
                f"{_range(s.get('yaw_deg', (0, 0)), '°')}, playback speed "
                f"{_range(s.get('time_scale', (1, 1)), '×')}",
            )
        )
    else:
        rows.append(("Recorded takes", "none (the cell's motion is not a recorded take)"))
    timing = st.get("timing")
    if timing:
        spm = timing.get("samples_per_minute")
        rows.append(
            (
                "Executor (timing only)",
                f"{timing['executor']}, {timing['workers']} workers, wall time "
                f"{num(timing['wall_time_s'], 's')}"
                + (f" ({num(spm, 'samples/min', 3)})" if spm else "")
                + "; the results depend on the seed and the settings above, not on the "
                "executor or the number of workers",
            )
        )
    command = (
        f"isocert stress {st['path']} --samples {len(st['samples'])} --seed {s['seed']} "
        f"--duration {float(s['duration_s']):g}"
        + (" --pybullet" if s["plant"] == "pybullet" else "")
        + " --out DIR"
    )
    rows.append(("Command", command))
    return rows


def _stress_distribution(ratios: Sequence[RegionGamma]) -> list[list[Cell]]:
    rows: list[list[Cell]] = []
    for d in ratios:
        rows.append(
            [
                d.region,
                num(d.gamma, "1/s"),
                str(d.ratio.size),
                _ratio_text(quantile(d.ratio, 0.5)),
                _ratio_text(quantile(d.ratio, 0.95)),
                (_ratio_text(float(d.ratio.max())), f"({num(float(d.energy_J.max()), 'J')})"),
                num(d.e_max_J, "J"),
                str(int((d.contacts > 0).sum())),
                str(int((d.energy_J > d.e_max_J).sum())),
            ]
        )
    return rows


def _counts(values: Sequence[int]) -> tuple[str, ...]:
    n_any = sum(v > 0 for v in values)
    runs = "run" if n_any == 1 else "runs"
    return (str(sum(values)), f"({n_any} {runs}, max {max(values, default=0)})")


def _stress_per_gamma(st: Mapping[str, Any]) -> tuple[list[list[Cell]], list[list[Cell]]]:
    """Per gamma: the invariance and controller counts, and the cycle times."""
    inv: list[list[Cell]] = []
    cycle: list[list[Cell]] = []
    gammas = list(dict.fromkeys(float(r["gamma"]) for o in st["samples"] for r in o["runs"]))
    horizon = num(st["settings"]["duration_s"], "s")
    for g in gammas:
        runs = [r for o in st["samples"] for r in o["runs"] if float(r["gamma"]) == g]
        outside = [int(r["steps_outside_safe_set"]) for r in runs]
        margins = [
            float(r["worst_safe_set_margin_m_s"])
            for r in runs
            if r["worst_safe_set_margin_m_s"] is not None
        ]
        inv.append(
            [
                num(g, "1/s"),
                str(len(runs)),
                (str(sum(v > 0 for v in outside)), f"({sum(outside)} steps)"),
                num(min(margins), "m/s") if margins else "never active",
                _counts([int(r["outside_covering_steps"]) for r in runs]),
                _counts([int(r["infeasible_steps"]) for r in runs]),
                _counts([int(r["fallback_steps"]) for r in runs]),
                _counts([int(r["contacts"]) for r in runs]),
                str(sum(int(r["sustained_contacts"]) for r in runs)),
            ]
        )
        done = np.array([float(r["cycle_time_s"]) for r in runs if r["cycle_time_s"] is not None])
        stats: list[Cell] = (
            [
                num(quantile(done, 0.5), "s"),
                num(quantile(done, 0.95), "s"),
                num(float(done.max()), "s"),
            ]
            if done.size
            else ["—", "—", "—"]
        )
        cycle.append(
            [
                num(g, "1/s"),
                f"{done.size} of {len(runs)}",
                *stats,
                (str(len(runs) - done.size), f"(horizon {horizon})"),
            ]
        )
    return inv, cycle


def _motion_text(motion: Mapping[str, Any]) -> str:
    if motion.get("type") == "random_reaching" and "v_max" in motion:
        return f"hand speed up to {num(motion['v_max'], 'm/s', 3)}"
    placement = motion.get("placement") or {}
    if "time_scale" in placement:
        yaw = (placement.get("rotation_rpy_deg") or [0, 0, 0])[2]
        return f"yaw {num(yaw, '°', 3)}, playback speed {num(placement['time_scale'], '', 3)}×"
    return str(motion.get("type", "—"))


def _stress_worst(data: FolderData, st: Mapping[str, Any]) -> list[dict[str, Any]]:
    by_index = {int(o["index"]): o for o in st["samples"]}
    out = []
    for w in st["worst"]:
        o = by_index.get(int(w["index"]))
        if o is None:
            raise ReportError(
                f"{data.folder / 'stress.json'}: worst case {w['index']} is not among the "
                "samples; re-run `isocert stress`"
            )
        best = (-1.0, "—", 0.0)
        for r in o["runs"]:
            for g in r["regions"]:
                x = energy_ratio(float(g["worst_energy_J"]), float(g["e_max_J"]))
                if x > best[0]:
                    best = (x, str(g["id"]), float(r["gamma"]))
        outside = sum(int(r["steps_outside_safe_set"]) for r in o["runs"])
        infeasible = sum(int(r["infeasible_steps"]) for r in o["runs"])
        fallback = sum(int(r["fallback_steps"]) for r in o["runs"])
        present = (data.folder / str(w["file"])).is_file()
        out.append(
            {
                "bad": best[0] > 1.0 or outside > 0,
                "index": str(w["index"]),
                "kind": str(w["kind"]),
                "motion": _motion_text(o.get("motion") or {}),
                "region": best[1],
                "gamma": num(best[2], "1/s"),
                "cells": [
                    _ratio_text(best[0]) if best[0] >= 0.0 else "—",
                    str(outside),
                    f"{infeasible} / {fallback}",
                ],
                "command": f"isocert simulate {w['file']}",
                "present": present,
            }
        )
    return out


def stress_section(data: FolderData) -> dict[str, Any]:
    """The stress section: settings, histogram, distribution, counts, cycle times, worst."""
    command = STRESS_COMMAND.replace("CELL", cell_path(data))
    st = data.stress
    if st is None:
        return {"run": False, "command": command}
    ratios = stress_ratios(st)
    inv, cycle = _stress_per_gamma(st)
    n = len(st["samples"])
    figure = (
        figure_entry(
            figure_stress_histogram(ratios),
            f"Worst contact energy of each run over the region's E_max, {n} samples per γ; "
            "the dashed line is E_max (ratio 1). Runs without a contact (E = 0 J) are "
            "counted in the legend and not drawn.",
        )
        if ratios
        else None
    )
    return {
        "run": True,
        "command": command,
        "settings": _stress_settings(st),
        "figure": figure,
        "distribution": _stress_distribution(ratios),
        "invariance": inv,
        "cycle": cycle,
        "worst": _stress_worst(data, st),
        "samples": n,
    }
