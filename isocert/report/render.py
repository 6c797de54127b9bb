"""The compliance report of a results folder: report.html, report.pdf, junit.xml.

Everything is read from the FILES of the folder (results.json, analysis.json, the safe-set
figures, ``<run>/timeseries.csv``, and when present certificate.json of ``isocert certify``
and stress.json of ``isocert stress``), so ``isocert report DIR`` re-renders any folder. A
folder from ``isocert analyze`` (analysis.json only) gives a report on limits and coverings.
junit.xml carries every check family, the certificate and the stress test included: it
replaces the junit.xml ``isocert stress`` wrote into the same folder without losing it.

report.html is one self-contained file: CSS inline, figures as PNG data URIs, no URL.
report.pdf is the same HTML through WeasyPrint (print CSS, A4). Every file is written to a
temporary file in the folder and renamed into place, so an interrupted render leaves the
previous report intact. Same inputs give the same HTML except the line ``id="rendered"``.
"""

from __future__ import annotations

import base64
import csv
import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from isocert.errors import IsocertError
from isocert.evidence.verdict import (
    BASELINES,
    CERTIFY_COMMAND,
    FAMILIES,
    STRESS_COMMAND,
    Verdict,
    decide,
    energy_ratio,
)
from isocert.files import atomic_write
from isocert.report.evidence import (
    contact_rows,
    fallback_text,
    general_measurements,
    pdf_metadata,
    signoff,
    validation_plan,
)
from isocert.report.figures_runs import (
    RunSeries,
    figure_distance_velocity,
    figure_energy,
    figure_paths_3d,
    figure_phase,
    figure_positions,
    phase_states,
    png_bytes,
    series_from_table,
)
from isocert.report.figures_stress import (
    RegionGamma,
    figure_stress_histogram,
    quantile,
    stress_ratios,
)
from isocert.report.junit import write_junit
from isocert.report.page1 import page1

HERE = Path(__file__).resolve().parent
SCHEMA_PATH = HERE / "results.schema.json"
TEMPLATES = HERE / "templates"
SAFESET_FIGURES = (
    ("fig1_safe_set", "Safe operating region S with its bounds (paper Fig. 1)"),
    ("fig3_covering", "Ellipse covering of S and a zoom near contact (paper Fig. 3)"),
    ("fig4_barrier", "Barrier function h(d, v_rel) of the covering (paper Fig. 4)"),
)
#: Columns a timeseries.csv must have besides the per-pair ones.
BASE_COLUMNS = ("t", "x_e.x", "x_e.y", "x_e.z", "x_ref.x", "x_nom.x")
PAIR_COLUMNS = ("d", "v_rel", "h", "v_pfl", "v_max", "a_max", "active")
#: The keys of analysis.json the report reads (no separate schema file: it is small).
ANALYSIS_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["isocert_version", "cell", "robot", "limits", "pairs"],
    "properties": {
        "cell": {"type": "object", "required": ["name", "path"]},
        "robot": {
            "type": "object",
            "required": ["urdf", "joints", "moving_mass_kg", "robot_mass_kg", "robot_mass_source"],
        },
        "limits": {"type": "array"},
        "pairs": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["pair", "direction_source", "covering"],
                "properties": {
                    "covering": {
                        "type": "object",
                        "required": ["reference", "ellipses", "coverage", "outside_points"],
                    }
                },
            },
        },
    },
}


_NUMBER = {"type": "number"}
_COUNT = {"type": "integer", "minimum": 0}
#: The keys of certificate.json (``isocert.jobs.certify.Certificate.to_json``) the report reads.
CERTIFICATE_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["cell", "path", "settings", "configurations", "states", "results", "coverings"],
    "properties": {
        "settings": {
            "type": "object",
            "required": ["samples_per_configuration_and_pair", "seed", "gammas"],
        },
        "configurations": {"type": "object", "required": ["source", "count", "t_s"]},
        "states": _COUNT,
        "results": {
            "type": "array",
            "items": {
                "type": "object",
                "required": [
                    "pair",
                    "gamma",
                    "states",
                    "skipped_draws",
                    "infeasible",
                    "min_margin_per_s",
                    "joint",
                    "worst",
                ],
                "properties": {
                    "states": _COUNT,
                    "infeasible": _COUNT,
                    "gamma": _NUMBER,
                    "min_margin_per_s": _NUMBER,
                    "joint": {
                        "type": "object",
                        "required": ["multi_row_states", "infeasible", "fallback_states"],
                    },
                    "worst": {
                        "type": "array",
                        "items": {
                            "type": "object",
                            "required": [
                                "margin_per_s",
                                "achievable_per_s",
                                "required_per_s",
                                "t_s",
                                "q",
                                "d_m",
                                "v_rel_m_s",
                                "h",
                                "nearest_edge",
                            ],
                        },
                    },
                },
            },
        },
        "coverings": {
            "type": "object",
            "required": ["checked", "outside_points", "min_coverage", "checks"],
        },
    },
}
_STRESS_RUN = {
    "type": "object",
    "required": [
        "gamma",
        "regions",
        "steps_outside_safe_set",
        "worst_safe_set_margin_m_s",
        "infeasible_steps",
        "fallback_steps",
        "outside_covering_steps",
        "contacts",
        "sustained_contacts",
        "cycle_time_s",
    ],
    "properties": {
        "regions": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["id", "worst_energy_J", "e_max_J", "contacts"],
                "properties": {"worst_energy_J": _NUMBER, "e_max_J": _NUMBER},
            },
        }
    },
}
#: The keys of stress.json (``isocert.jobs.stress.StressResult.to_json``) the report reads.
STRESS_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": ["stress_version", "cell", "path", "settings", "aggregate", "worst", "samples"],
    "properties": {
        "stress_version": {"const": 1},
        "settings": {
            "type": "object",
            "required": ["samples", "seed", "gammas", "duration_s", "plant", "solver"],
        },
        "aggregate": {"type": "object", "required": ["kinds"]},
        "worst": {
            "type": "array",
            "items": {"type": "object", "required": ["index", "file", "kind", "runs"]},
        },
        "samples": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["index", "kind", "runs"],
                "properties": {"runs": {"type": "array", "items": _STRESS_RUN}},
            },
        },
    },
}


#: A table cell: one unbreakable "number unit" text, or several, breakable between them.
Cell = str | tuple[str, ...]


class ReportError(IsocertError):
    """A results folder cannot be reported on: a file is missing, unreadable or malformed."""


@dataclass(frozen=True)
class ReportFiles:
    """What ``render_report`` wrote (pdf is None when not asked for) and the verdict."""

    html: Path
    pdf: Path | None
    junit: Path
    verdict: Verdict
    html_seconds: float
    pdf_seconds: float


@dataclass(frozen=True)
class FolderData:
    """The JSON files of a results folder; results and analysis may not both be None, the
    optional certificate (certificate.json) and stress test (stress.json) may."""

    folder: Path
    results: Mapping[str, Any] | None
    analysis: Mapping[str, Any] | None
    certificate: Mapping[str, Any] | None = None
    stress: Mapping[str, Any] | None = None


# ---------------------------------------------------------------------------------------------
# Loading


def results_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of results.json."""
    schema: dict[str, Any] = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    return schema


def _read_json(path: Path) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ReportError(f"{path}: cannot be read ({exc.strerror})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ReportError(
            f"{path}: not valid JSON at line {exc.lineno}, column {exc.colno} ({exc.msg}); "
            "re-run the command that wrote it"
        ) from None


def _validate(data: Any, schema: Mapping[str, Any], path: Path, fix: str) -> None:
    import jsonschema

    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(validator.iter_errors(data), key=lambda e: list(e.absolute_path))
    if errors:
        shown = "; ".join(
            f"{'/'.join(str(p) for p in e.absolute_path) or '(top level)'}: {e.message}"
            for e in errors[:5]
        )
        more = f" (and {len(errors) - 5} more)" if len(errors) > 5 else ""
        raise ReportError(f"{path}: does not match its schema: {shown}{more}; {fix}")


def load_results(folder: Path) -> dict[str, Any]:
    """results.json of ``folder``, validated against ``results.schema.json``.

    Raises:
        ReportError: the file is missing, not JSON, or does not match the schema.
    """
    path = folder / "results.json"
    if not path.is_file():
        raise ReportError(f"{path}: not found; make it with `isocert simulate CELL --out {folder}`")
    data = _read_json(path)
    _validate(data, results_schema(), path, "re-run `isocert simulate` with this isocert")
    out: dict[str, Any] = data
    return out


def load_analysis(folder: Path) -> dict[str, Any] | None:
    """analysis.json of ``folder`` (None if absent), checked for the keys the report reads.

    Raises:
        ReportError: the file exists but is not JSON or lacks a key the report needs.
    """
    path = folder / "analysis.json"
    if not path.is_file():
        return None
    data = _read_json(path)
    _validate(data, ANALYSIS_SCHEMA, path, "re-run `isocert analyze` with this isocert")
    out: dict[str, Any] = data
    return out


def load_optional(folder: Path, name: str) -> dict[str, Any] | None:
    """certificate.json or stress.json of ``folder`` (None if absent), checked for the keys
    the report reads.

    Raises:
        ReportError: the file exists but is not JSON or lacks a key the report needs.
    """
    schema, command = {
        "certificate.json": (CERTIFICATE_SCHEMA, "isocert certify"),
        "stress.json": (STRESS_SCHEMA, "isocert stress"),
    }[name]
    path = folder / name
    if not path.is_file():
        return None
    data = _read_json(path)
    _validate(data, schema, path, f"re-run `{command}` with this isocert")
    out: dict[str, Any] = data
    return out


def _same_cell(data: FolderData) -> None:
    """The optional files must be of the folder's cell (same name and, where recorded, the
    same cell-file SHA-256): else they would judge another cell, or another version of it."""
    from isocert.evidence.provenance import cell_sha256_of

    main = data.results if data.results is not None else data.analysis
    name = (main or {})["cell"]["name"]
    main_file = "results.json" if data.results is not None else "analysis.json"
    main_sha = cell_sha256_of(main)
    for file, extra in (("certificate.json", data.certificate), ("stress.json", data.stress)):
        if extra is None:
            continue
        if extra["cell"] != name:
            raise ReportError(
                f"{data.folder / file}: made for cell {extra['cell']!r} ({extra['path']}), but "
                f"this folder's results are of cell {name!r}; re-run it for this cell into "
                "the folder, or move it elsewhere"
            )
        sha = cell_sha256_of(extra)
        if sha is not None and main_sha is not None and sha != main_sha:
            raise ReportError(
                f"{data.folder / file}: made from cell file SHA-256 {sha[:12]}…, but "
                f"{main_file} from {main_sha[:12]}… (the cell {name!r} was changed in "
                "between); re-run it with the current cell file into the folder"
            )


def load_folder(folder: Path) -> FolderData:
    """results.json and analysis.json of ``folder`` (at least one must exist), and the
    optional certificate.json and stress.json.

    Raises:
        ReportError: neither results.json nor analysis.json exists, a file is malformed, or
            an optional file is of another cell.
    """
    if not folder.is_dir():
        raise ReportError(f"{folder}: not a folder; pass the --out folder of isocert simulate")
    has_results = (folder / "results.json").is_file()
    analysis = load_analysis(folder)
    if not has_results and analysis is None:
        raise ReportError(
            f"{folder}: neither results.json nor analysis.json found; run "
            f"`isocert simulate CELL --out {folder}` (or `isocert analyze`) first"
        )
    results = load_results(folder) if has_results else None
    certificate = load_optional(folder, "certificate.json")
    stress = load_optional(folder, "stress.json")
    data = FolderData(folder, results, analysis, certificate, stress)
    _same_cell(data)
    return data


def verdict_of_folder(data: FolderData, *, strict: bool = False) -> Verdict:
    """The verdict of loaded folder data, the optional files included (``strict``: see
    ``isocert.evidence.verdict.decide``)."""
    return decide(
        data.results,
        data.analysis,
        certificate=data.certificate,
        stress=data.stress,
        strict=strict,
    )


def folder_verdict(folder: Path, *, strict: bool = False) -> Verdict:
    """The verdict of a results folder (the CLI's exit code: ``verdict.exit_code``)."""
    return verdict_of_folder(load_folder(folder), strict=strict)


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


# ---------------------------------------------------------------------------------------------
# Formatting: every number with its unit


def num(x: Any, unit: str = "", digits: int = 4) -> str:
    """``x`` to ``digits`` significant digits with its unit; '—' for None."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        s = str(x)
    else:
        v = float(x)
        if not math.isfinite(v):
            s = str(v)
        elif abs(v) >= 10**digits:
            s = f"{v:.0f}"
        elif v != 0.0 and abs(v) < 1e-3:
            s = f"{v:.{digits - 1}e}"
        else:
            s = f"{v:.{digits}g}"
    return f"{s}\u00a0{unit}" if unit else s  # never break a number from its unit


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _file_uri(path: Path) -> str | None:
    return _data_uri(path.read_bytes()) if path.is_file() else None


# ---------------------------------------------------------------------------------------------
# The view model: plain dicts of strings for the template


def _cell_rows(data: FolderData) -> list[tuple[str, str]]:
    r, a = data.results, data.analysis
    if r is not None:
        c = r["cell"]
        s = r["settings"]
        rows = [
            ("Cell", f"{c['name']} — {c.get('description') or 'no description'}"),
            ("Cell file", f"{c['path']} (SHA-256 {c['sha256']})"),
            ("Robot URDF", f"{c['urdf']} (SHA-256 {c['urdf_sha256']})"),
            ("Joints", f"{len(c['joints'])}: {', '.join(c['joints'])}"),
            ("Joint speed limits q̇_max", _list(c["joint_velocity_limit_rad_s"], "rad/s")),
            (
                "Joint acceleration limits q̈_max",
                _list(c["joint_acceleration_limit_rad_s2"], "rad/s²"),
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
            ("Sensing", _sensing(s["sensing"])),
            (
                "Controller",
                f"dt = {num(s['controller']['dt'], 's')}, "
                f"K_P = {num(s['controller']['kp'], '1/s²')}, "
                f"K_D = {num(s['controller']['kd'], '1/s')}",
            ),
            ("Safety filter", _safety(s["safety"])),
            (
                "Simulation",
                f"mode {r['mode']}, step {num(r['dt_s'], 's')}, seed {r['seed']}, "
                f"QP solver {r['solver']}",
            ),
            ("Cycle time", s["cycle_time_definition"]),
            ("isocert version", str(r["isocert_version"])),
            *_traceability(data),
            ("Results created", str(r.get("created", "not recorded"))),
            ("Command line", str(r.get("command", "not recorded"))),
        ]
        return rows
    an = a or {}
    rob = an["robot"]
    return [
        ("Cell", f"{an['cell']['name']}"),
        ("Cell file", f"{an['cell']['path']} (hash not recorded in analysis.json)"),
        ("Robot URDF", f"{rob['urdf']} (hash not recorded in analysis.json)"),
        ("Joints", f"{len(rob['joints'])}: {', '.join(rob['joints'])}"),
        ("Moving mass M", num(rob["moving_mass_kg"], "kg")),
        ("Robot mass m_r", f"{num(rob['robot_mass_kg'], 'kg')}, from {rob['robot_mass_source']}"),
        ("Pairs", ", ".join(p["pair"] for p in an["pairs"])),
        ("isocert version", str(an["isocert_version"])),
        ("Results created", "not recorded (an `isocert analyze` folder: no results.json)"),
        ("Command line", "not recorded"),
    ]


def _traceability(data: FolderData) -> list[tuple[str, str]]:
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


def _list(values: Sequence[float], unit: str) -> str:
    if values and all(v == values[0] for v in values):
        return f"{num(values[0], unit)} for all {len(values)} joints"
    return ", ".join(num(v) for v in values) + f" {unit}"


def _sensing(s: Mapping[str, Any]) -> str:
    return (
        f"{num(s['rate_hz'], 'Hz')}, noise {num(s['noise_std'], 'm')} (1σ), "
        f"latency {num(s['latency'], 's')}, margin {num(s.get('margin', 0.0), 'm')}"
    )


def _safety(s: Mapping[str, Any]) -> str:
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


def _limits(data: FolderData) -> list[dict[str, Any]]:
    limits = (data.results or {}).get("limits") or (data.analysis or {}).get("limits") or []
    out = []
    for lim in limits:
        src = lim.get("sources", {})
        out.append(
            {
                "pressure": _pressure_text(lim),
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


def _pressure_text(lim: Mapping[str, Any]) -> str | None:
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


def _pair_folder(folder: Path, index: int, pair: str) -> Path:
    """Where ``isocert.jobs.analysis.write_analysis`` put the figures of the index-th pair."""
    return folder if index == 0 else folder / "pairs" / pair.replace(":", "_")


def _coverings(data: FolderData) -> list[dict[str, Any]]:
    if data.analysis is None:
        return []
    out = []
    drawn = data.analysis.get("figure_pairs")  # absent (older analysis.json): every pair
    for i, p in enumerate(data.analysis["pairs"]):
        cov, ref = p["covering"], p["covering"]["reference"]
        where = _pair_folder(data.folder, i, p["pair"])
        figures = []
        for stem, caption in SAFESET_FIGURES if drawn is None or p["pair"] in drawn else ():
            uri = _file_uri(where / f"{stem}.png")
            figures.append(
                {
                    "stem": stem,
                    "caption": caption,
                    "uri": uri,
                    "file": str((where / f"{stem}.png").relative_to(data.folder)),
                }
            )
        m_u = p.get("configuration_effective_mass_kg")
        out.append(
            {
                "pair": p["pair"],
                "cells": [
                    num(ref["v_pfl"], "m/s"),
                    num(ref["v_max"], "m/s"),
                    (num(ref["a_max"], "m/s²"), "(clipped)")
                    if ref["a_max_clipped"]
                    else num(ref["a_max"], "m/s²"),
                    num(ref["d_max"], "m"),
                    str(len(cov["ellipses"])),
                    f"{100 * float(cov['coverage']):.2f} %",
                    str(cov["outside_points"]),
                    num(m_u, "kg") if m_u is not None else "singular",
                ],
                "direction": p["direction_source"],
                "braking": f"{ref['braking']}, set {ref['set']}",
                "figures": figures,
            }
        )
    return out


def _nominal_walk(data: FolderData) -> list[list[Cell]]:
    walk = (data.analysis or {}).get("nominal_trajectory")
    if not walk:
        return []
    return [
        [
            p["pair"],
            (f"{num(p['v_max_m_s']['min'], 'm/s')} –", num(p["v_max_m_s"]["max"], "m/s")),
            (f"{num(p['a_max_m_s2']['min'], 'm/s²')} –", num(p["a_max_m_s2"]["max"], "m/s²")),
            num(p["min_distance_m"], "m"),
            f"{100 * float(p['would_be_active_fraction']):.1f} %",
        ]
        for p in walk["pairs"]
    ]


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


def _runs(results: Mapping[str, Any]) -> dict[str, Any]:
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


def _run_figures(data: FolderData) -> list[dict[str, Any]]:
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
        _fig(
            figure_paths_3d(series),
            f"Fig. 5 style: nominal (solid) and executed (dashed) paths of the task point, "
            f"{name}. {human}",
        ),
        _fig(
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
        v_pfl, d_min = num(float(pair.v_pfl.max()), "m/s"), num(float(pair.d.min()), "m")
        figs.append(
            _fig(
                figure_distance_velocity(series, pair),
                f"Fig. 7 style: distance d, relative velocity v_rel, -v_PFL ({v_pfl}) and the "
                f"adaptive -v_max, pair {pair.name}; minimum d {d_min}.",
            )
        )
        figs.append(
            _fig(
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
                _fig(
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


def _fig(fig: Any, caption: str) -> dict[str, str]:
    return {"uri": _data_uri(png_bytes(fig)), "caption": caption}


# ---------------------------------------------------------------------------------------------
# The forward-invariance certificate (certificate.json)

EDGE_LABELS = {
    "contact": "contact wall d = 0",
    "braking": "braking curve v = −B(d)",
    "v_up": "upper bound v = v_up",
    "d_max": "far edge d = d_max",
}


def _cell_path(data: FolderData) -> str:
    main = data.results if data.results is not None else data.analysis
    return str((main or {})["cell"]["path"])


def _angles(values: Sequence[float], unit: str) -> tuple[str, ...]:
    """A joint vector as breakable parts, three decimals (no '-0.000')."""
    parts = [f"{round(float(x), 3) + 0.0:.3f}" for x in values]
    return tuple([f"({parts[0]},"] + [f"{p}," for p in parts[1:-1]] + [f"{parts[-1]})\u00a0{unit}"])


def _certificate(data: FolderData) -> dict[str, Any]:
    """The certificate section: settings, results per pair and gamma, worst cases, coverings."""
    command = CERTIFY_COMMAND.replace("CELL", _cell_path(data))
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


# ---------------------------------------------------------------------------------------------
# The stress test (stress.json)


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


def _stress(data: FolderData) -> dict[str, Any]:
    """The stress section: settings, histogram, distribution, counts, cycle times, worst."""
    command = STRESS_COMMAND.replace("CELL", _cell_path(data))
    st = data.stress
    if st is None:
        return {"run": False, "command": command}
    ratios = stress_ratios(st)
    inv, cycle = _stress_per_gamma(st)
    n = len(st["samples"])
    figure = (
        _fig(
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


def _assumptions(data: FolderData) -> list[str]:
    from isocert.evidence.checks import SUSTAINED_CONTACT_S

    r, a = data.results, data.analysis
    cell = (r or {}).get("cell")
    robot = cell or (a or {}).get("robot", {})
    M, m_l = robot.get("moving_mass_kg"), (cell or {}).get("payload_kg")
    out = []
    if M is not None and m_l is not None:
        iso = (
            f"gives {num(float(M) / 2.0 + float(m_l), 'kg')} with M = {num(M, 'kg')} and "
            f"m_l = {num(m_l, 'kg')}"
        )
    else:
        iso = f"with M = {num(M, 'kg')} needs the payload m_l, which analysis.json does not record"
    out.append(
        f"Robot mass: m_r = {num(robot['robot_mass_kg'], 'kg')}, from "
        f"{robot['robot_mass_source']}. The ISO/TS 15066 simplification m_r = M/2 + m_l {iso}; "
        "the configuration-dependent effective mass m_u along u_s is listed with the "
        "coverings but not used for v_PFL."
    )
    out.append(
        "Transient contact: F_max = 2 × the quasi-static force of ISO/TS 15066 Table A.2 "
        "(clause A.3.2), except where the cell overrides it (see the sources above); where "
        "transient contact is not permissible (skull, face) v_PFL = 0."
    )
    out.append(
        "Contact energy: E = ½ μ v² with v the largest approach speed during a contact and "
        "the step before it, compared with E_max = F_max² / (2k) (eq. 1), not with the "
        "published Table A.4 energies."
    )
    radii = ""
    if cell:
        radii = (
            " (control points: "
            + ", ".join(f"{p['frame']} {num(p['radius_m'], 'm')}" for p in cell["control_points"])
            + "; regions: "
            + ", ".join(f"{g['id']} {num(g['radius_m'], 'm')}" for g in cell["regions"])
            + ")"
        )
    out.append(
        "Point-sphere model: each control point and each body region is a sphere around one "
        f"point{radii}; d is the distance between sphere surfaces. Robot links between "
        "control points and body parts without a region are not checked."
    )
    mode = (r or {}).get("mode", "not simulated")
    out.append(
        f"Simulation mode {mode}: a kinematic simulation executes the commanded joint "
        "accelerations exactly and cannot measure contact forces. Quasi-static (clamping) "
        f"forces are therefore not checked: contacts longer than {SUSTAINED_CONTACT_S:g} s are "
        "flagged as sustained and fail the verdict."
    )
    out.append(
        "Forward invariance is measured on the true human motion at every step: a step is "
        "outside S when an active pair's (d, v_rel) is below -B(d) of that step's bounds "
        "v_max, a_max (eqs. 12, 13); the controller's own counts (outside the covering, "
        "infeasible, fallback) are reported beside."
    )
    if data.certificate is not None:
        feasible = (
            "a proof of the feasibility of the ZCBF condition under the joint bounds (the "
            "certificate samples it at the robot states and human states of its settings)"
        )
    else:
        feasible = (
            "the feasibility of the ZCBF condition under the joint bounds beyond the "
            "infeasible steps counted (no certificate.json), coverings other than the one at "
            "the initial configuration (the run uses scaled copies of normalised coverings)"
        )
    if data.stress is not None:
        motions = (
            f"human motions other than the one simulated and the "
            f"{len(data.stress['samples'])} stress samples"
        )
    else:
        motions = "any human motion other than the one simulated (no stress.json)"
    limits = (r or {}).get("limits") or (a or {}).get("limits") or []
    no_area = [str(lim["id"]) for lim in limits if not lim.get("pressure")]
    pressure = (
        f"pressure limits of {', '.join(no_area)} (p_max of Table A.2: no control point "
        "gives a contact_area, so v_PFL is force-based), "
        if no_area
        else ""
    )
    out.append(f"Not checked: {pressure}{feasible}, sensor or controller faults, and {motions}.")
    if len(no_area) < len(limits):
        out.append(
            "Pressure: with a contact area A (robot.control_points[].contact_area; the "
            "smallest given binds every region), F_p = p_max A with p_max of the region's "
            "strictest Table A.2 area (or the named human.regions[].area), 2 × for transient "
            "contact; v_PFL = min(F_max, F_p) / √(μ k) and E_max = min(F_max, F_p)² / (2k)."
        )
    out.append(
        "Baselines (nominal, pfl_conservative, ssm) are simulated against the same human "
        "motion for comparison; they do not decide the verdict."
    )
    return out


def _checks_table(verdict: Verdict) -> list[dict[str, Any]]:
    return [
        {
            "family": f,
            "rows": [(c.name, c.outcome, c.message) for c in verdict.checks if c.family == f],
        }
        for f in FAMILIES
        if any(c.family == f for c in verdict.checks)
    ]


def _sensitivity(folder: Path) -> dict[str, Any]:
    """The sensing sweep of ``isocert sensitivity`` (sensitivity.json + its heat map), if the
    folder has one: informational, it does not enter the verdict."""
    path = folder / "sensitivity.json"
    figure = _file_uri(folder / "sensitivity.png")
    if not path.is_file() or figure is None:
        return {"run": False}
    data = _read_json(path)
    frontier = data.get("passing_frontier") or []
    if frontier:
        listed = "; ".join(
            f"{num(p['rate_hz'], 'Hz', 3)}, {num(1000 * p['noise_std_m'], 'mm', 3)}, "
            f"{num(1000 * p['latency_s'], 'ms', 3)}"
            for p in frontier
        )
        sentence = f"Hardest sensing at which every γ passes: {listed}."
    else:
        sentence = "No sensing setting of the grid passes at every γ."
    return {"run": True, "sentence": sentence, "figure": figure}


def report_context(data: FolderData, verdict: Verdict, rendered: str) -> dict[str, Any]:
    """Everything the template shows, as strings (figures as PNG data URIs)."""
    name = (
        data.results["cell"]["name"]
        if data.results is not None
        else (data.analysis or {})["cell"]["name"]
    )
    limits = (data.results or {}).get("limits") or (data.analysis or {}).get("limits") or []
    cell = dict((data.results or data.analysis or {}).get("cell") or {})
    return {
        "title": f"isocert compliance report — {name}",
        "cell_name": name,
        "rendered": rendered,
        "verdict": verdict,
        "page1": page1(verdict, data.results, data.certificate, limits),
        "has_results": data.results is not None,
        "has_analysis": data.analysis is not None,
        "cell_rows": _cell_rows(data),
        "limits": _limits(data),
        "limit_headers": [(sym, f"[{u}]") for _, sym, u in LIMIT_FIELDS],
        "coverings": _coverings(data),
        "nominal_walk": _nominal_walk(data),
        "runs": _runs(data.results) if data.results is not None else None,
        "run_figures": _run_figures(data),
        "certificate": _certificate(data),
        "stress": _stress(data),
        "sensitivity": _sensitivity(data.folder),
        "assumptions": _assumptions(data),
        "checks": _checks_table(verdict),
        "validation": validation_plan(limits, (data.results or {}).get("runs")),
        "measurements": general_measurements(
            (data.results or {}).get("settings", {}).get("sensing")
        ),
        "signoff": signoff(cell, (data.results or {}).get("created")),
        "meta": pdf_metadata(name, verdict.status, limits),
    }


# ---------------------------------------------------------------------------------------------
# Rendering and writing


def render_html(data: FolderData, verdict: Verdict, rendered: str) -> str:
    """The self-contained report HTML; ``rendered`` is the timestamp line's text."""
    from jinja2 import Environment, FileSystemLoader, StrictUndefined, select_autoescape

    env = Environment(
        loader=FileSystemLoader(TEMPLATES),
        autoescape=select_autoescape(["html", "j2"]),
        undefined=StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["code"] = code_markup
    return env.get_template("report.html.j2").render(report_context(data, verdict, rendered))


def code_markup(text: str) -> Any:
    """``text`` HTML-escaped, with every `command` in backticks as <code>command</code>."""
    import re

    from markupsafe import Markup, escape

    parts = re.split(r"`([^`]*)`", str(text))
    out = "".join(
        f"<code>{escape(p)}</code>" if i % 2 else str(escape(p)) for i, p in enumerate(parts)
    )
    return Markup(out)


def _fetcher() -> Any:
    """WeasyPrint URL fetcher for data: URIs only (the report must not need the network)."""
    try:
        from weasyprint.urls import URLFetcher
    except ImportError:  # WeasyPrint < 68 takes a function
        from weasyprint import default_url_fetcher

        def fetch(url: str, *args: Any, **kwargs: Any) -> Any:
            if not url.startswith("data:"):
                raise ReportError(f"report.pdf: the HTML refers to {url!r}; only data: URIs")
            return default_url_fetcher(url, *args, **kwargs)

        return fetch
    return URLFetcher(allowed_protocols={"data"}, fail_on_errors=True)


def html_to_pdf(html: str) -> bytes:
    """report.pdf bytes from the report HTML with WeasyPrint (print CSS, A4)."""
    from weasyprint import HTML

    pdf: bytes = HTML(string=html, url_fetcher=_fetcher()).write_pdf()
    return pdf


def write_verdict_json(verdict: Verdict, path: Path) -> Path:
    """The verdict and every check as JSON (for ``--json PATH``), written atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(verdict.to_json(), indent=2, allow_nan=False) + "\n"
    return atomic_write(path, text.encode("utf-8"))


def render_report(folder: Path, *, pdf: bool = True, verdict: Verdict | None = None) -> ReportFiles:
    """Write report.html, report.pdf (if ``pdf``; else a stale one is removed) and
    junit.xml into ``folder``. ``verdict`` is the caller's own (computed from the results
    it holds in memory); by default it is computed from the folder's files.

    Raises:
        ReportError: the folder has no readable results.json / analysis.json, or a file in
            it is malformed.
    """
    data = load_folder(folder)
    if verdict is None:
        verdict = verdict_of_folder(data)
    t0 = time.perf_counter()
    stamp = datetime.now(UTC).isoformat(timespec="seconds")
    html = render_html(data, verdict, f"Report rendered {stamp} by isocert")
    t1 = time.perf_counter()
    pdf_bytes = html_to_pdf(html) if pdf else None
    t2 = time.perf_counter()
    # Everything is made before anything is replaced: an interruption keeps the old set whole.
    html_path = atomic_write(folder / "report.html", html.encode("utf-8"))
    pdf_path = atomic_write(folder / "report.pdf", pdf_bytes) if pdf_bytes is not None else None
    if pdf_bytes is None:
        (folder / "report.pdf").unlink(missing_ok=True)  # never a PDF of another verdict
    main = data.results if data.results is not None else data.analysis
    cell = (main or {}).get("cell") or {}
    props = {"report": "report.html"}
    if isinstance(cell, dict) and cell.get("sha256"):
        props["cell_sha256"] = str(cell["sha256"])
    junit = write_junit(verdict, folder / "junit.xml", props)
    return ReportFiles(html_path, pdf_path, junit, verdict, t1 - t0, t2 - t1)
