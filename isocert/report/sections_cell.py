"""Report sections on the cell: its settings and traceability, the region limits with their
sources, the safe set and covering of every pair, the nominal path's bounds."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from isocert.report.format import Cell, file_uri, joint_list, num
from isocert.results.folder import FolderData
from isocert.results.io import ReportError

SAFESET_FIGURES = (
    ("fig1_safe_set", "Safe operating region S with its bounds (paper Fig. 1)"),
    ("fig3_covering", "Ellipse covering of S and a zoom near contact (paper Fig. 3)"),
    ("fig4_barrier", "Barrier function h(d, v_rel) of the covering (paper Fig. 4)"),
)


def cell_rows(data: FolderData) -> list[tuple[str, str]]:
    r, a = data.results, data.analysis
    if r is not None:
        c = r["cell"]
        s = r["settings"]
        rows = [
            ("Cell", f"{c['name']} — {c.get('description') or 'no description'}"),
            ("Cell file", f"{c['path']} (SHA-256 {c['sha256']})"),
            ("Robot URDF", f"{c['urdf']} (SHA-256 {c['urdf_sha256']})"),
            ("Joints", f"{len(c['joints'])}: {', '.join(c['joints'])}"),
            ("Joint speed limits q̇_max", joint_list(c["joint_velocity_limit_rad_s"], "rad/s")),
            (
                "Joint acceleration limits q̈_max",
                joint_list(c["joint_acceleration_limit_rad_s2"], "rad/s²"),
            ),
            ("Payload m_l", num(c["payload_kg"], "kg")),
            ("Moving mass M", num(c["moving_mass_kg"], "kg")),
            ("Robot mass m_r", f"{num(c['robot_mass_kg'], 'kg')}, from {c['robot_mass_source']}"),
            (
                "Control points",
                ", ".join(
                    f"{p['frame']} (r_e = {num(p['radius_m'], 'm')})" for p in c["control_points"]
                ),
            ),
            (
                "Body regions",
                ", ".join(f"{g['id']} (r_h = {num(g['radius_m'], 'm')})" for g in c["regions"]),
            ),
            ("Pairs", ", ".join(r["pairs"])),
            ("Human motion", r["human"]["source"]),
            ("Sensing", sensing_text(s["sensing"])),
            (
                "Controller",
                f"dt = {num(s['controller']['dt'], 's')}, "
                f"K_P = {num(s['controller']['kp'], '1/s²')}, "
                f"K_D = {num(s['controller']['kd'], '1/s')}",
            ),
            ("Safety filter", safety_text(s["safety"])),
            (
                "Simulation",
                f"mode {r['mode']}, step {num(r['dt_s'], 's')}, seed {r['seed']}, "
                f"QP solver {r['solver']}",
            ),
            ("Cycle time", s["cycle_time_definition"]),
            ("isocert version", str(r["isocert_version"])),
            *traceability(data),
            ("Results created", str(r.get("created", "not recorded"))),
            ("Command line", str(r.get("command", "not recorded"))),
        ]
        return rows
    if a is None:
        raise ReportError(f"{data.folder}: neither results.json nor analysis.json loaded")
    rob = a.robot
    return [
        ("Cell", f"{a.cell_name}"),
        ("Cell file", f"{a.cell_path} (hash not recorded in analysis.json)"),
        ("Robot URDF", f"{rob.urdf} (hash not recorded in analysis.json)"),
        ("Joints", f"{len(rob.joints)}: {', '.join(rob.joints)}"),
        ("Moving mass M", num(rob.moving_mass_kg, "kg")),
        ("Robot mass m_r", f"{num(rob.robot_mass_kg, 'kg')}, from {rob.robot_mass_source}"),
        ("Pairs", ", ".join(p.pair for p in a.pairs)),
        ("isocert version", str(a.isocert_version)),
        ("Results created", "not recorded (an `isocert analyze` folder: no results.json)"),
        ("Command line", "not recorded"),
    ]


def traceability(data: FolderData) -> list[tuple[str, str]]:
    """Body-region table, software versions and the cell hash each file records."""
    from isocert.evidence.provenance import cell_sha256_of

    prov = (data.results or {}).get("provenance")
    if not prov:
        return [("Provenance", "not recorded in results.json (made by an older isocert)")]
    table = prov["body_regions"]
    deps = ", ".join(f"{k} {v or 'not installed'}" for k, v in prov["dependencies"].items())
    files = []
    for file, d in (
        ("results.json", data.results),
        ("certificate.json", data.certificate),
        ("stress.json", data.stress),
    ):
        if d is not None:
            sha = cell_sha256_of(d)
            files.append(f"{file} {sha[:12] + '…' if sha else 'not recorded'}")
    motion = ", ".join(f"{m['path']} (SHA-256 {m['sha256']})" for m in prov["motion_files"])
    rows = [
        (
            "Body-region table",
            f"{table['file']}, {table['edition']} (SHA-256 {table['sha256']})",
        ),
        ("Software", f"isocert {prov['isocert_version']}; {deps}"),
        ("Cell SHA-256 per file", "; ".join(files)),
    ]
    if motion:
        rows.append(("Motion files", motion))
    return rows


def sensing_text(s: Mapping[str, Any]) -> str:
    return (
        f"{num(s['rate_hz'], 'Hz')}, noise {num(s['noise_std'], 'm')} (1σ), "
        f"latency {num(s['latency'], 's')}, margin {num(s.get('margin', 0.0), 'm')}"
    )


def safety_text(s: Mapping[str, Any]) -> str:
    gammas = ", ".join(num(g) for g in s["gamma"])
    return (
        f"{s['filter']}; γ = {gammas} 1/s; braking curve {s['braking']} (v* = "
        f"{num(s['v_star'], 'm/s')}); set {s['set']}; {s['ellipses']} ellipses"
    )


LIMIT_FIELDS = (
    ("force_N", "F_max", "N"),
    ("stiffness_N_per_m", "k", "N/m"),
    ("human_mass_kg", "m_h", "kg"),
    ("robot_mass_kg", "m_r", "kg"),
    ("reduced_mass_kg", "μ", "kg"),
    ("v_pfl_m_s", "v_PFL", "m/s"),
    ("e_max_J", "E_max", "J"),
    ("published_e_max_J", "E (Table A.4)", "J"),
)


def limit_rows(data: FolderData) -> list[dict[str, Any]]:
    limits = data.limits
    out = []
    for lim in limits:
        src = lim.get("sources", {})
        out.append(
            {
                "pressure": pressure_text(lim),
                "id": lim["id"],
                "region": lim["region"] or "inline (cell file)",
                "contact": lim["contact"].replace("_", "-"),
                "values": [num(lim[k], u) for k, _, u in LIMIT_FIELDS],
                "sources": [
                    (sym, num(lim[k], u), src.get(k, "not recorded")) for k, sym, u in LIMIT_FIELDS
                ],
            }
        )
    return out


def pressure_text(lim: Mapping[str, Any]) -> str | None:
    """How the pressure limit of Table A.2 enters v_PFL, or None without a contact area."""
    p = lim.get("pressure")
    if not p:
        return None
    F, F_p = float(lim["force_N"]), float(p["force_N"])
    binds = "pressure-bound" if F_p < F else "force-bound"
    v_f, v_p = lim.get("v_pfl_force_m_s"), lim.get("v_pfl_pressure_m_s")
    return (
        f"{lim['id']}: contact area A = {num(float(p['area_m2']) * 1e4, 'cm²')} "
        f"({p['area_source']}); p_max = {num(float(p['pressure_Pa']) / 1e4, 'N/cm²')} "
        f"({p['source']}) gives F_p = p_max A = {num(F_p, 'N')} against F_max = "
        f"{num(F, 'N')}: {binds}, v_PFL = min({num(v_f, 'm/s')}, {num(v_p, 'm/s')}) = "
        f"{num(lim['v_pfl_m_s'], 'm/s')} and E_max = {num(lim['e_max_J'], 'J')}."
    )


def pair_folder(folder: Path, index: int, pair: str) -> Path:
    """Where ``report.analysis_figures.write_analysis`` put the figures of the index-th pair."""
    return folder if index == 0 else folder / "pairs" / pair.replace(":", "_")


def covering_rows(data: FolderData) -> list[dict[str, Any]]:
    if data.analysis is None:
        return []
    out = []
    drawn = data.analysis.figure_pairs  # None (an older analysis.json): every pair
    for i, p in enumerate(data.analysis.pairs):
        cov, ref = p.covering, p.covering.reference
        where = pair_folder(data.folder, i, p.pair)
        figures = []
        for stem, caption in SAFESET_FIGURES if drawn is None or p.pair in drawn else ():
            uri = file_uri(where / f"{stem}.png")
            figures.append(
                {
                    "stem": stem,
                    "caption": caption,
                    "uri": uri,
                    "file": str((where / f"{stem}.png").relative_to(data.folder)),
                }
            )
        m_u = p.configuration_effective_mass_kg
        out.append(
            {
                "pair": p.pair,
                "cells": [
                    num(ref.v_pfl_m_s, "m/s"),
                    num(ref.v_max_m_s, "m/s"),
                    (num(ref.a_max_m_s2, "m/s²"), "(clipped)")
                    if ref.a_max_clipped
                    else num(ref.a_max_m_s2, "m/s²"),
                    num(ref.d_max_m, "m"),
                    str(len(cov.ellipses)),
                    f"{100 * cov.coverage:.2f} %",
                    str(cov.outside_points),
                    num(m_u, "kg") if m_u is not None else "singular",
                ],
                "direction": p.direction_source,
                "braking": f"{ref.braking}, set {ref.set_kind}",
                "figures": figures,
            }
        )
    return out


def nominal_walk(data: FolderData) -> list[list[Cell]]:
    walk = data.analysis.nominal_trajectory if data.analysis is not None else None
    if walk is None:
        return []
    return [
        [
            p.pair,
            (f"{num(p.v_max_m_s.min, 'm/s')} –", num(p.v_max_m_s.max, "m/s")),
            (f"{num(p.a_max_m_s2.min, 'm/s²')} –", num(p.a_max_m_s2.max, "m/s²")),
            num(p.min_distance_m, "m"),
            f"{100 * p.would_be_active_fraction:.1f} %",
        ]
        for p in walk.pairs
    ]
