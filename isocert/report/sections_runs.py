"""Report sections on the runs of results.json: the performance, safety and energy tables,
and per run its figures (paper Figs. 5-7, phase portrait, approach energy) from its
timeseries.csv."""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from isocert.evidence.verdict import BASELINES
from isocert.report.evidence import contact_rows, fallback_text
from isocert.report.figures_runs import (
    RunSeries,
    figure_distance_velocity,
    figure_energy,
    figure_paths_3d,
    figure_phase,
    figure_positions,
    phase_states,
    series_from_table,
)
from isocert.report.format import figure_entry, num
from isocert.results.folder import FolderData
from isocert.results.io import ReportError

#: Columns a timeseries.csv must have besides the per-pair ones.
BASE_COLUMNS = ("t", "x_e.x", "x_e.y", "x_e.z", "x_ref.x", "x_nom.x")
PAIR_COLUMNS = ("d", "v_rel", "h", "v_pfl", "v_max", "a_max", "active")


def load_timeseries(folder: Path, run: str, pairs: Sequence[str]) -> RunSeries | None:
    """``<folder>/<run>/timeseries.csv`` as a RunSeries; None if the file is absent.

    Raises:
        ReportError: a column is missing or a value is not a finite number.
    """
    path = folder / run / "timeseries.csv"
    if not path.is_file():
        return None
    with path.open(newline="", encoding="utf-8") as fh:
        header = next(csv.reader(fh), [])
    need = list(BASE_COLUMNS) + [f"{p}.{c}" for p in pairs for c in PAIR_COLUMNS]
    missing = [c for c in need if c not in header]
    if missing:
        raise ReportError(
            f"{path}: missing columns {', '.join(missing[:6])}"
            f"{' ...' if len(missing) > 6 else ''}; it does not belong to results.json's "
            "pairs, re-run `isocert simulate`"
        )
    try:
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise ReportError(f"{path}: not numeric CSV ({exc})") from None
    if table.shape[0] == 0 or table.shape[1] != len(header) or not np.isfinite(table).all():
        raise ReportError(
            f"{path}: {table.shape[0]} rows x {table.shape[1]} columns for a header of "
            f"{len(header)}, or non-finite values; re-run `isocert simulate`"
        )
    return series_from_table(run, header, table, pairs)


def _ratio_key(g: Mapping[str, Any]) -> float:
    """E / E_max for sorting; a contact where none is permitted sorts above every ratio."""
    ratio = g["energy_ratio"]
    return math.inf if ratio is None else float(ratio)


def ratio_text(g: Mapping[str, Any], digits: int = 2) -> str:
    """E / E_max of a region outcome as text; "contact not permitted" where E_max = 0."""
    ratio = g["energy_ratio"]
    return "contact not permitted" if ratio is None else f"{float(ratio):.{digits}f} E_max"


def _worst_region(run: Mapping[str, Any]) -> Mapping[str, Any] | None:
    return max(run["regions"], key=_ratio_key, default=None)


def run_tables(results: Mapping[str, Any]) -> dict[str, Any]:
    perf, safety = [], []
    regions = [lim["id"] for lim in results["limits"]]
    energy = []
    for r in results["runs"]:
        inv = r["invariance"]
        decides = "no (baseline)" if r["method"] in BASELINES else "yes"
        cycle = (
            num(r["cycle_time_s"], "s")
            if r["cycle_time_s"] is not None
            else ("not completed", f"in {num(r['sim_time_s'], 's')}")
        )
        perf.append(
            [
                r["name"],
                r["method"],
                num(r["gamma"], "1/s") if r["gamma"] is not None else "—",
                cycle,
                f"{num(r['time_scale'], '', 3)}×",
                num(r["path_deviation_m"]["max"], "m"),
                num(r["min_distance_m"], "m"),
                decides,
            ]
        )
        worst = _worst_region(r)
        safety.append(
            [
                r["name"],
                (ratio_text(worst, 3), f"({worst['id']}, {worst.get('worst_contact_part')})")
                if worst and worst["contacts"]
                else "no contact",
                num(worst["worst_contact_energy_J"], "J") if worst else "—",
                (str(r["contacts"]), f"({r['sustained_contacts']} sustained)"),
                f"{inv['steps_outside_safe_set']} / {inv['active_steps']}",
                num(inv["worst_safe_set_margin_m_s"], "m/s"),
                str(inv["steps_outside_covering"]),
                str(inv["infeasible_steps"]),
                str(inv["fallback_steps"]),
            ]
        )
        by_id = {g["id"]: g for g in r["regions"]}
        energy.append(
            [r["name"]]
            + [
                (
                    num(by_id[g]["worst_contact_energy_J"], "J", 3),
                    f"({ratio_text(by_id[g])})",
                )
                if g in by_id
                else "—"
                for g in regions
            ]
        )
    return {"perf": perf, "safety": safety, "energy": energy, "regions": regions}


def run_figures(data: FolderData) -> list[dict[str, Any]]:
    """Per run: Figs. 5, 6 and, per pair that came within d_max, Fig. 7 and the phase plot."""
    results = data.results
    if results is None:
        return []
    out = []
    for r in results["runs"]:
        series = load_timeseries(data.folder, r["name"], results["pairs"])
        if series is None:
            note = f"{r['name']}/timeseries.csv not found: this run's figures are omitted."
            out.append(
                {
                    "name": r["name"],
                    "figures": [],
                    "notes": [note],
                    "contacts": contact_rows(r),
                    "fallback": fallback_text(r),
                }
            )
            continue
        out.append(_one_run(r, series, results["settings"]["safety"], results["limits"]))
    return out


#: Most pairs per run with distance, phase and energy figures (the nearest ones).
MAX_RUN_PAIR_FIGURES = 6


def _one_run(
    r: Mapping[str, Any],
    series: RunSeries,
    safety: Mapping[str, Any],
    limits: Sequence[Mapping[str, Any]],
) -> dict[str, Any]:
    name, dev = r["name"], r["path_deviation_m"]
    by_region = {str(lim["id"]): lim for lim in limits}
    human = (
        "The human's path is drawn (dashed red)."
        if series.human
        else "The human's path is not recorded in timeseries.csv and is not drawn."
    )
    figs = [
        figure_entry(
            figure_paths_3d(series),
            f"Fig. 5 style: nominal (solid) and executed (dashed) paths of the task point, "
            f"{name}. {human}",
        ),
        figure_entry(
            figure_positions(series),
            f"Fig. 6 style: task-point x, y, z against the nominal (dashed), {name}; yellow: a "
            f"pair active. Deviation from the nominal path: max {num(dev['max'], 'm')}, "
            f"RMS {num(dev['rms'], 'm')}.",
        ),
    ]
    quiet, near = [], []
    total_out = r["invariance"]["steps_outside_safe_set"]
    for pair in series.pairs:
        states = phase_states(pair, safety)
        if states.d.size == 0 and not (pair.d <= 0.0).any():
            quiet.append(pair.name)
            continue
        near.append((float(pair.d.min()), pair.name, pair, states))
    # A whole-body cell has hundreds of pairs: figures for the nearest few, a line for the rest.
    near.sort(key=lambda n: (n[0], n[1]))
    others = near[MAX_RUN_PAIR_FIGURES:]
    for _, _, pair, states in near[:MAX_RUN_PAIR_FIGURES]:
        v_pfl, d_min = num(float(pair.v_pfl_m_s.max()), "m/s"), num(float(pair.d.min()), "m")
        figs.append(
            figure_entry(
                figure_distance_velocity(series, pair),
                f"Fig. 7 style: distance d, relative velocity v_rel, -v_PFL ({v_pfl}) and the "
                f"adaptive -v_max, pair {pair.name}; minimum d {d_min}.",
            )
        )
        figs.append(
            figure_entry(
                figure_phase(series, pair, states, safety),
                f"Phase portrait of pair {pair.name}: {states.d.size} steps within d_max, "
                f"{int((~states.inside).sum())} outside S by this CSV (results.json: "
                f"{total_out} steps outside S over all pairs). The grey band spans "
                "-B(d) = -max(v_PFL, min(v_cap, c(d))) between the tightest and the loosest "
                "v_max, a_max of those steps.",
            )
        )
        lim = by_region.get(pair.name.split(":")[-1])
        if lim is not None:
            e_max, mu = float(lim["e_max_J"]), float(lim["reduced_mass_kg"])
            figs.append(
                figure_entry(
                    figure_energy(series, pair, mu, e_max),
                    f"Approach energy ½ μ max(−v_rel, 0)² of pair {pair.name} (μ = "
                    f"{num(mu, 'kg')}): the energy a contact would have at that moment, "
                    f"against E_max = {num(e_max, 'J')} (dashed; eq. 1). Red: steps in "
                    "contact (d ≤ 0). From the time series of the control-point spheres; "
                    "link contacts are in the contact events table.",
                )
            )
    notes = []
    if others:
        listed = ", ".join(f"{name} {num(d, 'm')}" for d, name, _, _ in others[:40])
        more = f" and {len(others) - 40} more" if len(others) > 40 else ""
        notes.append(
            f"Figures for the {MAX_RUN_PAIR_FIGURES} pairs that came nearest; "
            f"{len(others)} more came within d_max (minimum d): {listed}{more}."
        )
    if quiet:
        shown = ", ".join(quiet[:40]) + (f" and {len(quiet) - 40} more" if len(quiet) > 40 else "")
        notes.append(
            f"Pairs never within d_max of their safe set: {shown} (no distance or phase figure)."
        )
    return {
        "name": name,
        "figures": figs,
        "notes": notes,
        "contacts": contact_rows(r),
        "fallback": fallback_text(r),
    }
