"""The JSON Schemas of the files the jobs write and the report and verdict read.

``results.schema.json`` (draft 2020-12) is the full, public schema of results.json. The
others list the keys the readers need (analysis.json, certificate.json, stress.json): a
file that lacks one is refused with its key path before anything is judged.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

SCHEMA_PATH = Path(__file__).resolve().parent / "results.schema.json"


def results_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of results.json."""
    schema: dict[str, Any] = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    return schema


#: The keys of analysis.json the report reads (no separate schema file: it is small).
_RANGE = {"type": "object", "required": ["min", "max"]}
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
                "required": [
                    "pair",
                    "direction_source",
                    "configuration_effective_mass_kg",
                    "covering",
                ],
                "properties": {
                    "covering": {
                        "type": "object",
                        "required": ["reference", "ellipses", "coverage", "outside_points"],
                        "properties": {
                            "reference": {
                                "type": "object",
                                "required": [
                                    "v_pfl",
                                    "v_max",
                                    "v_cap",
                                    "a_max",
                                    "a_max_clipped",
                                    "v_star",
                                    "v_up",
                                    "d_max",
                                    "braking",
                                    "set",
                                    "units",
                                ],
                            },
                            "ellipses": {"type": "array"},
                        },
                    }
                },
            },
        },
        "nominal_trajectory": {
            "type": ["object", "null"],
            "required": ["duration_s", "pairs", "filter_without_human"],
            "properties": {
                "pairs": {
                    "type": "array",
                    "items": {
                        "type": "object",
                        "required": [
                            "pair",
                            "v_max_m_s",
                            "a_max_m_s2",
                            "min_distance_m",
                            "would_be_active_fraction",
                            "series",
                        ],
                        "properties": {"v_max_m_s": _RANGE, "a_max_m_s2": _RANGE},
                    },
                }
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
