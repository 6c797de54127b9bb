"""Where a result comes from: the block every results.json, certificate.json and stress.json
carries, so that files can be traced to one cell file, one body-region table and one
software stack, and files of different cells are never combined into one report.

    {"cell_path", "cell_sha256", "isocert_version", "dependencies": {name: version},
     "body_regions": {"file", "edition", "sha256"}, "motion_files": [{"path", "sha256"}]}
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from importlib.resources import files
from pathlib import Path
from typing import Any

from isocert import __version__
from isocert.model.regions_data import DATA_FILE, SAFE_LOADER


def body_regions_sha256() -> str:
    """SHA-256 of the packaged body-region table (isocert.body_regions/iso_ts_15066.yaml)."""
    data = (files("isocert.body_regions") / DATA_FILE).read_bytes()
    return hashlib.sha256(data).hexdigest()


def _motion_files(cell: Any) -> list[dict[str, str]]:
    motion = cell.spec.human.motion
    name = getattr(motion, "file", None)
    if not name:
        return []
    path = (cell.path.parent / str(name)).resolve()
    if not path.is_file():
        return []
    return [{"path": str(name), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}]


def provenance(cell: Any) -> dict[str, Any]:
    """The provenance block of a loaded cell (``isocert.model.build.Cell``)."""
    import yaml

    from isocert.evidence.outputs import dependency_versions

    table = (files("isocert.body_regions") / DATA_FILE).read_text(encoding="utf-8")
    edition = str((yaml.load(table, Loader=SAFE_LOADER) or {}).get("edition", "not recorded"))
    return {
        "cell_path": str(cell.path),
        "cell_sha256": hashlib.sha256(Path(cell.path).read_bytes()).hexdigest(),
        "isocert_version": __version__,
        "dependencies": dependency_versions(),
        "body_regions": {
            "file": f"isocert.body_regions/{DATA_FILE}",
            "edition": edition,
            "sha256": body_regions_sha256(),
        },
        "motion_files": _motion_files(cell),
    }


def cell_sha256_of(data: Mapping[str, Any] | None) -> str | None:
    """The cell SHA-256 a loaded results/certificate/stress dict records, or None."""
    if not data:
        return None
    prov = data.get("provenance") or {}
    if prov.get("cell_sha256"):
        return str(prov["cell_sha256"])
    cell = data.get("cell")
    if isinstance(cell, Mapping) and cell.get("sha256"):
        return str(cell["sha256"])
    return None
