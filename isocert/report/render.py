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

import json
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from isocert.evidence.verdict import Verdict, decide
from isocert.files import atomic_write
from isocert.report.evidence import general_measurements, pdf_metadata, signoff, validation_plan
from isocert.report.format import num
from isocert.report.junit import write_junit
from isocert.report.page1 import page1
from isocert.report.sections_cell import (
    LIMIT_FIELDS,
    cell_rows,
    covering_rows,
    limit_rows,
    nominal_walk,
)
from isocert.report.sections_certificate import certificate_section
from isocert.report.sections_notes import assumptions, checks_table, sensitivity_section
from isocert.report.sections_runs import load_timeseries, ratio_text, run_figures, run_tables
from isocert.report.sections_stress import stress_section
from isocert.results.folder import (
    FolderData,
    load_analysis,
    load_folder,
    load_optional,
    load_results,
    same_cell,
)
from isocert.results.io import ReportError
from isocert.results.schemas import results_schema

# The names other modules and tests import from here (the report's public face).
__all__ = [
    "FolderData",
    "ReportError",
    "ReportFiles",
    "folder_verdict",
    "html_to_pdf",
    "load_analysis",
    "load_folder",
    "load_optional",
    "load_results",
    "load_timeseries",
    "num",
    "ratio_text",
    "render_html",
    "render_report",
    "report_context",
    "results_schema",
    "verdict_of_folder",
    "write_verdict_json",
]
_same_cell = same_cell  # older name, used by tests
_sensitivity = sensitivity_section  # older name, used by tests
TEMPLATES = Path(__file__).resolve().parent / "templates"


@dataclass(frozen=True)
class ReportFiles:
    """What ``render_report`` wrote (pdf is None when not asked for) and the verdict."""

    html: Path
    pdf: Path | None
    junit: Path
    verdict: Verdict
    html_seconds: float
    pdf_seconds: float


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


def report_context(data: FolderData, verdict: Verdict, rendered: str) -> dict[str, Any]:
    """Everything the template shows, as strings (figures as PNG data URIs)."""
    name = data.cell_name
    limits = data.limits
    if data.results is not None:
        cell = dict(data.results.get("cell") or {})
    else:
        cell = {"name": name, "path": data.cell_path}
    return {
        "title": f"isocert compliance report — {name}",
        "cell_name": name,
        "rendered": rendered,
        "verdict": verdict,
        "page1": page1(verdict, data.results, data.certificate, limits),
        "has_results": data.results is not None,
        "has_analysis": data.analysis is not None,
        "cell_rows": cell_rows(data),
        "limits": limit_rows(data),
        "limit_headers": [(sym, f"[{u}]") for _, sym, u in LIMIT_FIELDS],
        "coverings": covering_rows(data),
        "nominal_walk": nominal_walk(data),
        "runs": run_tables(data.results) if data.results is not None else None,
        "run_figures": run_figures(data),
        "certificate": certificate_section(data),
        "stress": stress_section(data),
        "sensitivity": sensitivity_section(data.folder),
        "assumptions": assumptions(data),
        "checks": checks_table(verdict),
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
    cell = (data.results or {}).get("cell") or {}  # analysis.json records no cell hash
    props = {"report": "report.html"}
    if isinstance(cell, dict) and cell.get("sha256"):
        props["cell_sha256"] = str(cell["sha256"])
    junit = write_junit(verdict, folder / "junit.xml", props)
    return ReportFiles(html_path, pdf_path, junit, verdict, t1 - t0, t2 - t1)
