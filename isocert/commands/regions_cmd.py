"""``isocert regions``: the ISO/TS 15066 Annex A body regions, or the PFL limits of a cell's
regions. Registered in :mod:`isocert.cli`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

from isocert.commands.common import (
    JsonOpt,
    _print_cell_limits,
    _print_json,
    _run,
    console,
)


def regions(
    cell: Annotated[
        Path | None,
        typer.Option(
            "--cell",
            help="Show the limits of this cell's exposed regions, then every body region at "
            "the cell's m_r (and contact area).",
        ),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """ISO/TS 15066 Annex A body regions, or the PFL limits (v_PFL, E_max) of a cell's regions."""
    if cell is None:
        from isocert.model.regions_data import region_table

        rows = _run(region_table)
        if as_json:
            _print_json(rows)
            return
        _print_body_regions(rows)
        return
    from isocert.model.build import load_cell
    from isocert.model.regions_data import cell_region_table

    loaded = _run(lambda: load_cell(cell))
    limits = [r.limits.to_json() for r in loaded.regions]
    pressure = next((r.limits.pressure for r in loaded.regions if r.limits.pressure), None)
    area = pressure.area_m2 if pressure is not None else None
    source = pressure.area_source if pressure is not None else "contact area"
    every = [
        x.to_json()
        for x in _run(
            lambda: cell_region_table(loaded.robot_mass_kg, loaded.robot_mass_source, area, source)
        )
    ]
    if as_json:
        _print_json(
            {
                "cell": str(cell),
                "robot_mass_kg": loaded.robot_mass_kg,
                "robot_mass_source": loaded.robot_mass_source,
                "contact_area_m2": area,
                "exposed": limits,
                "body_regions": every,
            }
        )
        return
    head = f"m_r = {loaded.robot_mass_kg:.3f} kg" + (f", A = {area:g} m²" if area else "")
    _print_cell_limits(limits, f"PFL limits of the exposed regions of {cell} ({head})")
    _print_cell_limits(every, f"Every ISO/TS 15066 body region at {head}")


def _print_body_regions(rows: Sequence[dict[str, Any]]) -> None:
    table = Table(title="ISO/TS 15066:2016 Annex A body regions")
    for col in (
        "region",
        "m_h [kg]",
        "k [N/m]",
        "F quasi-static [N]",
        "F transient [N]",
        "E_max transient [J]",
        "E published [J]",
        "sources",
    ):
        wrap = col in ("region", "sources")
        table.add_column(escape(col), justify="left" if wrap else "right", no_wrap=not wrap)
    for r in rows:
        published = r.get("published_e_max_J")
        table.add_row(
            r["key"],
            f"{r['human_mass_kg']:g}",
            f"{r['stiffness_N_per_m']:.0f}",
            f"{r['force_quasi_static_N']:g}",
            f"{r['force_transient_N']:g}" if r["transient_permissible"] else "not permissible",
            f"{r['e_max_J']:.3f}",
            "—" if published is None else f"{published:g}",
            _provenance(r.get("provenance", {})),
        )
    console.print(table)
    console.print("sources: ISO/TS 15066:2016; 2+ = seen in two or more independent sources")


_SHORT = {
    "human_mass_kg": "m_h",
    "stiffness_N_per_m": "k",
    "force_quasi_static_N": "F",
    "published_e_max_J": "E",
}


def _provenance(sources: dict[str, str]) -> str:
    """'m_h, k: A.3 (2+); F: A.2 (1)' from {field: 'ISO/TS 15066:2016 Table A.3 (2+)'}."""
    grouped: dict[str, list[str]] = {}
    for field, text in sources.items():
        grouped.setdefault(text.replace("ISO/TS 15066:2016 Table ", ""), []).append(
            _SHORT.get(field, field)
        )
    return "; ".join(f"{', '.join(names)}: {where}" for where, names in grouped.items())
