"""The files of a results folder, loaded and validated: results.json and analysis.json
(at least one), and the optional certificate.json and stress.json of the same cell."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from isocert.results.analysis import Analysis
from isocert.results.io import ReportError, read_json, validate
from isocert.results.schemas import (
    ANALYSIS_SCHEMA,
    CERTIFICATE_SCHEMA,
    STRESS_SCHEMA,
    results_schema,
)


@dataclass(frozen=True)
class FolderData:
    """The JSON files of a results folder; results and analysis may not both be None, the
    optional certificate (certificate.json) and stress test (stress.json) may."""

    folder: Path
    results: Mapping[str, Any] | None
    analysis: Analysis | None
    certificate: Mapping[str, Any] | None = None
    stress: Mapping[str, Any] | None = None

    @property
    def main_file(self) -> str:
        """The file the folder's cell is read from: results.json, else analysis.json."""
        return "results.json" if self.results is not None else "analysis.json"

    @property
    def cell_name(self) -> str:
        """The cell's name, from results.json, else analysis.json."""
        if self.results is not None:
            return str(self.results["cell"]["name"])
        if self.analysis is None:
            raise ReportError(f"{self.folder}: neither results.json nor analysis.json loaded")
        return self.analysis.cell_name

    @property
    def cell_path(self) -> str:
        """The cell file's path as recorded, from results.json, else analysis.json."""
        if self.results is not None:
            return str(self.results["cell"]["path"])
        if self.analysis is None:
            raise ReportError(f"{self.folder}: neither results.json nor analysis.json loaded")
        return self.analysis.cell_path

    @property
    def limits(self) -> list[Mapping[str, Any]]:
        """The region limits: results.json's, else analysis.json's, else none."""
        found = (self.results or {}).get("limits")
        if not found and self.analysis is not None:
            found = self.analysis.limits
        return list(found or [])


def load_results(folder: Path) -> dict[str, Any]:
    """results.json of ``folder``, validated against ``results.schema.json``.

    Raises:
        ReportError: the file is missing, not JSON, or does not match the schema.
    """
    path = folder / "results.json"
    if not path.is_file():
        raise ReportError(f"{path}: not found; make it with `isocert simulate CELL --out {folder}`")
    data = read_json(path)
    validate(data, results_schema(), path, "re-run `isocert simulate` with this isocert")
    out: dict[str, Any] = data
    return out


def load_analysis(folder: Path) -> Analysis | None:
    """analysis.json of ``folder`` (None if absent), checked for the keys the report reads,
    as an ``Analysis``.

    Raises:
        ReportError: the file exists but is not JSON or lacks a key the report needs.
    """
    path = folder / "analysis.json"
    if not path.is_file():
        return None
    data = read_json(path)
    validate(data, ANALYSIS_SCHEMA, path, "re-run `isocert analyze` with this isocert")
    return Analysis.from_json(data)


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
    data = read_json(path)
    validate(data, schema, path, f"re-run `{command}` with this isocert")
    out: dict[str, Any] = data
    return out


def same_cell(data: FolderData) -> None:
    """The optional files must be of the folder's cell (same name and, where recorded, the
    same cell-file SHA-256): else they would judge another cell, or another version of it."""
    from isocert.evidence.provenance import cell_sha256_of

    name, main_file = data.cell_name, data.main_file
    main_sha = cell_sha256_of(data.results)  # analysis.json records no cell hash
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
    same_cell(data)
    return data
