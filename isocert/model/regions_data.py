"""The packaged ISO/TS 15066 Annex A data (``isocert.body_regions/iso_ts_15066.yaml``): read
once, validated, converted to SI (:func:`load_body_regions`), and the tables and limits that
look body regions up by key. The records and equations are :mod:`isocert.model.regions`, the
limits of one region :mod:`isocert.model.pfl_limits` (both pure).
"""

from __future__ import annotations

import difflib
import functools
from collections.abc import Mapping
from importlib.resources import files
from types import MappingProxyType
from typing import Any

import yaml

from isocert.errors import ModelError
from isocert.model.pfl_limits import limits_for_region
from isocert.model.regions import (
    CONTACT_TYPES,
    ISO_ROBOT_MASS_SOURCE,
    BodyArea,
    BodyRegion,
    RegionLimits,
    SourcedValue,
    check_contact,
    max_energy,
)

DATA_FILE = "iso_ts_15066.yaml"
#: PyYAML's safe loader on libyaml's parser where the wheel has it (the same constructors, so
#: the same values; 3 ms instead of 40 ms for the packaged table, read by every command).
SAFE_LOADER: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


# Published unit -> (SI unit, factor to SI), per quantity; anything else in the file is an error.
_UNITS: Mapping[str, Mapping[str, tuple[str, float]]] = {
    "effective_mass": {"kg": ("kg", 1.0)},
    "spring_constant": {"N/mm": ("N/m", 1.0e3), "N/m": ("N/m", 1.0)},
    "force_quasi_static": {"N": ("N", 1.0)},
    "pressure_quasi_static": {"N/cm^2": ("Pa", 1.0e4), "Pa": ("Pa", 1.0)},
    "published_energy": {"J": ("J", 1.0)},
}
_PROVENANCE = ("2+", "1")


def _bad_data(key_path: str, expected: str) -> ModelError:
    return ModelError(
        f"body-region data isocert.body_regions/{DATA_FILE}: {key_path}: {expected} "
        "(the packaged data file is damaged; reinstall isocert)"
    )


def _mapping(node: object, key_path: str) -> Mapping[str, Any]:
    if not isinstance(node, Mapping):
        raise _bad_data(key_path, f"expected a mapping, got {node!r}")
    return node


def _sourced(node: object, key_path: str, quantity: str) -> SourcedValue:
    m = _mapping(node, key_path)
    missing = [k for k in ("value", "unit", "sources", "table", "edition") if k not in m]
    if missing:
        raise _bad_data(key_path, f"missing {', '.join(missing)}")
    units = _UNITS[quantity]
    unit = m["unit"]
    if unit not in units:
        raise _bad_data(key_path, f"unit {unit!r} is not one of {', '.join(units)}")
    if m["sources"] not in _PROVENANCE:
        raise _bad_data(key_path, f"sources {m['sources']!r} is not one of {_PROVENANCE}")
    raw = m["value"]
    if isinstance(raw, bool) or not isinstance(raw, int | float) or not raw > 0:
        raise _bad_data(key_path, f"value {raw!r} is not a number > 0")
    si_unit, factor = units[unit]
    return SourcedValue(
        value=float(raw) * factor,
        unit=si_unit,
        sources=str(m["sources"]),
        table=str(m["table"]),
        edition=str(m["edition"]),
        published_value=float(raw),
        published_unit=str(unit),
    )


def _region(key: str, node: object, factor: float) -> BodyRegion:
    path = f"regions.{key}"
    m = _mapping(node, path)
    transient = m.get("transient_permissible")
    if not isinstance(transient, bool):
        raise _bad_data(f"{path}.transient_permissible", f"expected true/false, got {transient!r}")
    energy = m.get("published_energy")
    areas_node = m.get("areas")
    if not isinstance(areas_node, list) or not areas_node:
        raise _bad_data(f"{path}.areas", "expected a non-empty list")
    areas = []
    for i, a in enumerate(areas_node):
        apath = f"{path}.areas[{i}]"
        am = _mapping(a, apath)
        areas.append(
            BodyArea(
                number=int(am["number"]),
                key=str(am["key"]),
                name=str(am["name"]),
                region=key,
                pressure_quasi_static=_sourced(
                    am.get("pressure_quasi_static"),
                    f"{apath}.pressure_quasi_static",
                    "pressure_quasi_static",
                ),
            )
        )
    return BodyRegion(
        key=key,
        name=str(m.get("name", key)),
        effective_mass=_sourced(
            m.get("effective_mass"), f"{path}.effective_mass", "effective_mass"
        ),
        stiffness=_sourced(m.get("spring_constant"), f"{path}.spring_constant", "spring_constant"),
        force_quasi_static=_sourced(
            m.get("force_quasi_static"), f"{path}.force_quasi_static", "force_quasi_static"
        ),
        transient_permissible=transient,
        transient_factor=factor,
        published_energy=None
        if energy is None
        else _sourced(energy, f"{path}.published_energy", "published_energy"),
        areas=tuple(areas),
    )


@functools.cache
def load_body_regions() -> Mapping[str, BodyRegion]:
    """The 12 body regions of ISO/TS 15066 Annex A, keyed by snake_case key, values in SI.

    Read once from the packaged ``isocert.body_regions/iso_ts_15066.yaml`` and cached; the
    returned mapping is read-only.
    """
    return parse_body_regions(
        (files("isocert.body_regions") / DATA_FILE).read_text(encoding="utf-8")
    )


def parse_body_regions(text: str) -> Mapping[str, BodyRegion]:
    """The body regions of the text of a body-region data file (the layout of
    ``iso_ts_15066.yaml``), converted to SI and checked; ModelError naming the key path of
    the first damaged entry. ``load_body_regions`` reads the packaged file with it."""
    doc = _mapping(yaml.load(text, Loader=SAFE_LOADER), "(top level)")
    factor = doc.get("transient_factor")
    if isinstance(factor, bool) or not isinstance(factor, int | float) or not factor > 0:
        raise _bad_data("transient_factor", f"expected a number > 0, got {factor!r}")
    regions = _mapping(doc.get("regions"), "regions")
    return MappingProxyType({k: _region(k, v, float(factor)) for k, v in regions.items()})


def get_region(region_key: str) -> BodyRegion:
    """The body region ``region_key``; ModelError listing close matches if there is none."""
    regions = load_body_regions()
    if region_key in regions:
        return regions[region_key]
    query = str(region_key).strip().lower().replace(" ", "_").replace("-", "_")
    # Substring hits catch the short names people type ("hand", "arm") that difflib misses.
    close = [k for k in regions if query and query in k]
    close += difflib.get_close_matches(query, list(regions), n=3, cutoff=0.5)
    close = list(dict.fromkeys(close))
    hint = f"did you mean {', '.join(close)}?" if close else f"known: {', '.join(regions)}"
    raise ModelError(f"unknown body region {region_key!r}; {hint}")


def region_limits(
    id: str,
    region_key: str | None,
    *,
    contact: str,
    robot_mass_kg: float,
    force_N: float | None = None,
    stiffness_N_per_m: float | None = None,
    human_mass_kg: float | None = None,
    robot_mass_source: str = ISO_ROBOT_MASS_SOURCE,
    justification: str | None = None,
    contact_area_m2: float | None = None,
    contact_area_source: str = "contact area",
    body_area: str | None = None,
) -> RegionLimits:
    """PFL limits of one human region of a cell (eqs. 1, 3, 5): ``limits_for_region`` of the
    body region ``region_key`` (a key of :func:`load_body_regions`, ModelError naming close
    matches if unknown), or of a fully inline region for None; the other arguments are
    those of :func:`isocert.model.pfl_limits.limits_for_region`."""
    check_contact(contact)
    return limits_for_region(
        id,
        None if region_key is None else get_region(region_key),
        contact=contact,
        robot_mass_kg=robot_mass_kg,
        force_N=force_N,
        stiffness_N_per_m=stiffness_N_per_m,
        human_mass_kg=human_mass_kg,
        robot_mass_source=robot_mass_source,
        justification=justification,
        contact_area_m2=contact_area_m2,
        contact_area_source=contact_area_source,
        body_area=body_area,
        region_keys=tuple(load_body_regions()),
    )


def cell_region_table(
    robot_mass_kg: float,
    robot_mass_source: str = ISO_ROBOT_MASS_SOURCE,
    contact_area_m2: float | None = None,
    contact_area_source: str = "contact area",
) -> list[RegionLimits]:
    """Every body region, transient and quasi-static, at one robot mass m_r and (optionally)
    one contact area: the limits a practitioner's calculator lists, in table order.

    Args:
        robot_mass_kg: m_r, kg (> 0).
        robot_mass_source: how m_r was obtained (recorded).
        contact_area_m2: A, m^2, or None for force-based limits only.
        contact_area_source: where A comes from (recorded).
    """
    return [
        region_limits(
            key,
            key,
            contact=contact,
            robot_mass_kg=robot_mass_kg,
            robot_mass_source=robot_mass_source,
            contact_area_m2=contact_area_m2,
            contact_area_source=contact_area_source,
        )
        for key in load_body_regions()
        for contact in CONTACT_TYPES
    ]


def region_table() -> list[dict[str, Any]]:
    """One JSON-ready row per body region, SI with units in the keys.

    Columns: key, name, human_mass_kg, stiffness_N_per_m, force_quasi_static_N,
    force_transient_N (0 where not permissible), transient_permissible, e_max_J (from the
    transient force and k), e_max_2x_quasi_static_J (E at twice the quasi-static force, for
    comparison with Table A.4 where transient contact is not permissible), published_e_max_J
    (Table A.4 or None), areas (count), provenance (column -> source).
    """
    rows = []
    for r in load_body_regions().values():
        provenance = {
            "human_mass_kg": r.effective_mass.source(),
            "stiffness_N_per_m": r.stiffness.source(),
            "force_quasi_static_N": r.force_quasi_static.source(),
        }
        if r.published_energy is not None:
            provenance["published_e_max_J"] = r.published_energy.source()
        k = r.stiffness.value
        rows.append(
            {
                "key": r.key,
                "name": r.name,
                "human_mass_kg": r.effective_mass.value,
                "stiffness_N_per_m": k,
                "force_quasi_static_N": r.force_quasi_static.value,
                "force_transient_N": r.force_transient_N,
                "transient_permissible": r.transient_permissible,
                "e_max_J": max_energy(r.force_transient_N, k),
                "e_max_2x_quasi_static_J": max_energy(
                    r.transient_factor * r.force_quasi_static.value, k
                ),
                "published_e_max_J": None
                if r.published_energy is None
                else r.published_energy.value,
                "areas": len(r.areas),
                "provenance": provenance,
            }
        )
    return rows


__all__ = [
    "DATA_FILE",
    "cell_region_table",
    "get_region",
    "load_body_regions",
    "parse_body_regions",
    "region_limits",
    "region_table",
]
