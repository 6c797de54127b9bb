"""Report content for hand-over: contact events and fallback reasons per run, the
validation plan for the real cell, the sign-off block and the PDF metadata.

Pure functions on the loaded JSON dicts; every number carries its unit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

#: Contact events listed per run in the report; the rest are counted.
MAX_CONTACT_ROWS = 20


def _n(x: float, unit: str, digits: int = 3) -> str:
    """A number to ``digits`` significant digits, never in exponent form below 1e6."""
    v = float(x)
    text = f"{v:.{digits}g}"
    if "e" in text and 1e-3 <= abs(v) < 1e6:
        text = f"{v:.0f}" if abs(v) >= 1.0 else f"{v:.{digits}f}"
    return f"{text}\u00a0{unit}" if unit else text


def plural(n: int, word: str) -> str:
    """``1 contact``, ``2 contacts``."""
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def contact_rows(run: Mapping[str, Any]) -> dict[str, Any]:
    """The contact events table of one run: time, robot part, region, speed, energy
    (and E / E_max), duration, and whether sustained; at most ``MAX_CONTACT_ROWS``."""
    e_max = {str(g["id"]): float(g["e_max_J"]) for g in run.get("regions") or []}
    events = sorted(run.get("contact_events") or [], key=lambda c: float(c["start_s"]))
    rows = []
    for c in events[:MAX_CONTACT_ROWS]:
        region = str(c.get("region"))
        energy = float(c["energy_J"])
        limit = e_max.get(region)
        if limit is None:
            ratio = "—"
        elif limit > 0.0:
            ratio = f"{energy / limit:.2f}\u00a0E_max"
        else:
            ratio = "contact not permitted"
        kind = "link" if c.get("kind") == "link" else "control point"
        rows.append(
            {
                "bad": (limit is not None and energy > limit) or bool(c.get("sustained")),
                "cells": [
                    _n(float(c["start_s"]), "s", 4),
                    f"{c.get('robot_part') or '?'} ({kind})",
                    region,
                    _n(float(c["speed_m_s"]), "m/s"),
                    _n(energy, "J"),
                    ratio,
                    _n(float(c["duration_s"]), "s"),
                    "yes" if c.get("sustained") else "no",
                ],
            }
        )
    return {
        "rows": rows,
        "count": plural(len(events), "contact event"),
        "more": max(len(events) - MAX_CONTACT_ROWS, 0),
        "by_part": contact_summary(run),
    }


def contact_summary(run: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Which robot part touched which region: one row per (robot part, region) over every
    contact event of the run (not capped), worst first: contacts, fastest approach, largest
    energy and E / E_max, longest contact, sustained ones."""
    e_max = {str(g["id"]): float(g["e_max_J"]) for g in run.get("regions") or []}
    groups: dict[tuple[str, str, str], list[Mapping[str, Any]]] = {}
    for c in run.get("contact_events") or []:
        kind = "link" if c.get("kind") == "link" else "control point"
        group = (str(c.get("robot_part") or "?"), kind, str(c.get("region")))
        groups.setdefault(group, []).append(c)
    rows: list[dict[str, Any]] = []
    order: list[float] = []
    for (part, kind, region), events in groups.items():
        speed = max(float(c["speed_m_s"]) for c in events)
        energy = max(float(c["energy_J"]) for c in events)
        limit = e_max.get(region)
        if limit is None:
            ratio, worst = "—", -1.0
        elif limit > 0.0:
            ratio, worst = f"{energy / limit:.2f}\u00a0E_max", energy / limit
        else:
            ratio, worst = "contact not permitted", math.inf
        sustained = sum(bool(c.get("sustained")) for c in events)
        order.append(worst)
        rows.append(
            {
                "bad": (limit is not None and energy > limit) or sustained > 0,
                "cells": [
                    f"{part} ({kind})",
                    region,
                    str(len(events)),
                    _n(speed, "m/s"),
                    _n(energy, "J"),
                    ratio,
                    _n(max(float(c["duration_s"]) for c in events), "s"),
                    str(sustained),
                ],
            }
        )
    ranked = sorted(
        range(len(rows)), key=lambda i: (-order[i], rows[i]["cells"][0], rows[i]["cells"][1])
    )
    return [rows[i] for i in ranked]


def fallback_text(run: Mapping[str, Any]) -> str:
    """Fallback steps of one run by reason, e.g. '15 fallback steps: 14 after an infeasible
    step, 1 contact'."""
    inv = run["invariance"]
    n = int(inv["fallback_steps"])
    reasons = inv.get("fallback_reasons") or {}
    if n == 0:
        return "No fallback step: the filter's QP gave every step."
    if not reasons:
        return f"{plural(n, 'fallback step')} (reasons not recorded in results.json)."
    listed = ", ".join(
        f"{int(k)} {reason}" for reason, k in sorted(reasons.items(), key=lambda x: -int(x[1]))
    )
    return f"{plural(n, 'fallback step')} (maximum braking along u_s): {listed}."


def validation_plan(
    limits: Sequence[Mapping[str, Any]], runs: Sequence[Mapping[str, Any]] | None
) -> list[dict[str, Any]]:
    """What to measure on the real cell, per exposed region: the limit to verify (with its
    source), the device class, and where (the worst simulated contact)."""
    worst: dict[str, Mapping[str, Any]] = {}
    for r in runs or []:
        if r.get("method") != "zcbf":
            continue
        for c in r.get("contact_events") or []:
            rid = str(c.get("region"))
            if rid not in worst or float(c["energy_J"]) > float(worst[rid]["energy_J"]):
                worst[rid] = dict(c) | {"run": r["name"]}
    out = []
    for lim in limits:
        rid = str(lim["id"])
        contact = str(lim["contact"]).replace("_", "-")
        k = float(lim["stiffness_N_per_m"])
        p = lim.get("pressure")
        quantity = f"peak {contact} force ≤ {_n(float(lim['force_N']), 'N')}"
        if p:
            quantity += f" and peak pressure ≤ {_n(float(p['pressure_Pa']) / 1e4, 'N/cm²')}"
        else:
            quantity += " and peak pressure ≤ p_max of Table A.2 (no contact area in the cell)"
        c = worst.get(rid)
        where = (
            f"{c.get('robot_part')} at {_n(float(c['speed_m_s']), 'm/s')} (worst zcbf contact, "
            f"{c['run']} at {_n(float(c['start_s']), 's', 4)})"
            if c
            else "every robot part that can reach the region, at the task speed"
        )
        out.append(
            {
                "region": f"{rid} ({lim.get('region') or 'inline'})",
                "quantity": quantity,
                "device": (
                    f"force measuring device with a spring of k = {_n(k / 1000.0, 'N/mm')} "
                    "and the damping material of ISO/PAS 5672 for this body region; "
                    "pressure-sensitive film or sensor foil on its contact face"
                ),
                "where": where,
            }
        )
    return out


def general_measurements(sensing: Mapping[str, Any] | None) -> list[str]:
    """Checks of the real cell that do not belong to one region."""
    rate = f" (simulated at {float(sensing['rate_hz']):g} Hz" if sensing else ""
    latency = f", latency {float(sensing['latency']) * 1000:g} ms)" if sensing else ""
    return [
        "Speed at the contact points: measure the robot's speed at each control point "
        "approaching the person's position (e.g. with the robot's safety-rated speed "
        "monitoring or an external tracker) and compare with v_PFL of the region.",
        f"Person tracking: rate, latency and position error of the real sensor{rate}{latency}; "
        "the margins of the cell must cover the measured error.",
        "Safety functions: the functions that enforce the limits on the real cell (safety-"
        "rated speed and force limiting of the robot controller) must reach the required "
        "performance level under ISO 13849-1; the ZCBF filter is not such a function.",
        "Repeat every measurement at least three times per location (ISO/PAS 5672) and "
        "record the device, its calibration and the robot program version.",
    ]


def signoff(cell: Mapping[str, Any], created: str | None) -> dict[str, Any]:
    """Document id and revision of the report, with blank prepared / reviewed / approved
    lines. The id is derived from the cell name and the first 8 hex digits of the cell
    file's SHA-256 (another cell file, another document); the revision is the time the
    results were made."""
    sha = str(cell.get("sha256") or "")
    doc_id = f"ISOCERT-{cell.get('name', 'cell')}" + (f"-{sha[:8]}" if sha else "")
    revision = f"results of {created}" if created else "not recorded"
    return {
        "document_id": doc_id,
        "revision": revision,
        "roles": ["Prepared by", "Reviewed by", "Approved by"],
    }


def pdf_metadata(
    cell_name: str, status: str, limits: Sequence[Mapping[str, Any]]
) -> dict[str, str]:
    """<meta> values WeasyPrint writes into the PDF's Info dictionary (author, subject via
    description, keywords)."""
    regions = ", ".join(str(lim.get("region") or lim["id"]) for lim in limits)
    return {
        "author": "isocert (prepared for the cell owner; see the sign-off block)",
        "description": (
            f"ISO/TS 15066 power and force limiting evidence for cell {cell_name}: verdict {status}"
        ),
        "keywords": ", ".join(
            k
            for k in (
                "ISO/TS 15066",
                "power and force limiting",
                "collaborative robot",
                "control barrier function",
                cell_name,
                regions,
                status,
            )
            if k
        ),
    }
