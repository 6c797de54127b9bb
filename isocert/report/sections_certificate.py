"""Report section on the forward-invariance certificate (certificate.json of ``isocert
certify``): settings, results per pair and gamma, per nearest edge, worst states, coverings."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from isocert.evidence.verdict import CERTIFY_COMMAND
from isocert.report.format import Cell, cell_path, num
from isocert.results.folder import FolderData

EDGE_LABELS = {
    "contact": "contact wall d = 0",
    "braking": "braking curve v = −B(d)",
    "v_up": "upper bound v = v_up",
    "d_max": "far edge d = d_max",
}


def _angles(values: Sequence[float], unit: str) -> tuple[str, ...]:
    """A joint vector as breakable parts, three decimals (no '-0.000')."""
    parts = [f"{round(float(x), 3) + 0.0:.3f}" for x in values]
    return tuple([f"({parts[0]},"] + [f"{p}," for p in parts[1:-1]] + [f"{parts[-1]})\u00a0{unit}"])


def certificate_section(data: FolderData) -> dict[str, Any]:
    """The certificate section: settings, results per pair and gamma, worst cases, coverings."""
    command = CERTIFY_COMMAND.replace("CELL", cell_path(data))
    c = data.certificate
    if c is None:
        return {"run": False, "command": command}
    s, conf = c["settings"], c["configurations"]
    t = conf["t_s"]
    span = f", t = {num(min(t), 's')} to {num(max(t), 's')}" if t else ""
    accel = float(s.get("human_acceleration_m_s2", 0.0))
    repro = (
        f"isocert certify {c['path']} --out DIR --configurations {conf['count']} "
        f"--samples {s['samples_per_configuration_and_pair']} --seed {s['seed']}"
        + (f" --human-acceleration {accel:g}" if accel else "")
    )
    settings: list[tuple[str, str]] = [
        ("Robot states (q, q̇)", f"{conf['count']} from the {conf['source']}{span}"),
        (
            "Human states",
            f"{s['samples_per_configuration_and_pair']} per configuration and pair "
            f"({c['states']} in all)",
        ),
        ("ZCBF gains γ", ", ".join(num(g) for g in s["gammas"]) + "\u00a01/s"),
        ("Seed", str(s["seed"])),
    ]
    optional = (
        ("ellipse_scales", "Shrink factor toward the ellipse centre", None),
        ("tangential_speed_max_m_s", "Tangential relative speed up to", "m/s"),
        ("max_distance_m", "States drawn within d ≤", "m"),
        ("human_acceleration_m_s2", "Human acceleration along u_s", "m/s²"),
        ("boundary_samples_per_ellipse", "Boundary samples per ellipse", None),
        ("coverage_columns", "Coverage grid columns", None),
    )
    for key, label, unit in optional:
        if key in s:
            v = s[key]
            text = " to ".join(num(x) for x in v) if isinstance(v, list) else num(v, unit or "")
            settings.append((label, text))
    settings.append(("Command", repro))
    results, edges, worst = [], [], []
    edge_names: list[str] = []
    for r in c["results"]:
        n, bad = int(r["states"]), int(r["infeasible"])
        joint = r["joint"]
        gamma = num(r["gamma"], "1/s")
        results.append(
            {
                "bad": bad > 0 or int(joint["infeasible"]) > 0,
                "cells": [
                    r["pair"],
                    gamma,
                    str(n),
                    str(bad),
                    f"{100 * bad / n:.1f}\u00a0%" if n else "—",
                    num(r["min_margin_per_s"], "1/s") if n else "—",
                    f"{joint['infeasible']} of {joint['multi_row_states']}",
                    str(joint["fallback_states"]),
                    str(r["skipped_draws"]),
                ],
            }
        )
        by_edge = r.get("by_nearest_edge") or {}
        edge_names = edge_names or list(by_edge)
        if by_edge:
            row: list[Cell] = [r["pair"], gamma]
            for e in edge_names:
                k, m = int(by_edge[e]["infeasible"]), int(by_edge[e]["states"])
                row.append((f"{k} of {m}", f"({100 * k / m:.0f}\u00a0%)") if m else "0 of 0")
            edges.append(row)
        for w in r["worst"]:
            worst.append(
                {
                    "bad": float(w["margin_per_s"]) < 0.0,
                    "pair": r["pair"],
                    "gamma": gamma,
                    "cells": [
                        num(w["margin_per_s"], "1/s"),
                        (
                            num(w["achievable_per_s"], "1/s"),
                            f"vs {num(w['required_per_s'], '1/s')}",
                        ),
                        (f"d = {num(w['d_m'], 'm')},", f"v_rel = {num(w['v_rel_m_s'], 'm/s')}"),
                        num(w["h"]),
                        EDGE_LABELS.get(w["nearest_edge"], w["nearest_edge"]),
                        num(w["t_s"], "s"),
                        _angles(w["q"], "rad"),
                        (
                            f"v_max = {num(w.get('v_max_m_s'), 'm/s')},",
                            f"a_max = {num(w.get('a_max_m_s2'), 'm/s²')}",
                        ),
                    ],
                }
            )
    cov = c["coverings"]
    leaving = [
        (
            str(ch.get("key")),
            str(ch.get("uses")),
            str(ch.get("outside_points_normalised")),
            str(ch.get("outside_points_si")),
        )
        for ch in cov["checks"]
        if int(ch.get("outside_points_normalised", 0)) or int(ch.get("outside_points_si", 0))
    ]
    low = cov["min_coverage"]
    return {
        "run": True,
        "command": command,
        "settings": settings,
        "results": results,
        "edge_headers": [EDGE_LABELS.get(e, e) for e in edge_names],
        "edges": edges,
        "worst": worst,
        "coverings": [
            ("Coverings checked", str(cov["checked"])),
            ("Boundary samples outside S", str(cov["outside_points"])),
            ("Lowest coverage of S", f"{100 * float(low):.3f}\u00a0%" if low is not None else "—"),
        ],
        "leaving": leaving[:20],
        "leaving_more": max(len(leaving) - 20, 0),
        "states": int(c["states"]),
        "infeasible": sum(int(r["infeasible"]) for r in c["results"]),
        "evaluations": sum(int(r["states"]) for r in c["results"]),
    }
