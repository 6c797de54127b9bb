"""``isocert analyze``: limits, safe set and ellipse covering per pair (paper Figs. 1, 3, 4).
A thin layer over :func:`isocert.jobs.analysis.analyze_cell`; registered in :mod:`isocert.cli`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

from isocert.commands.common import (
    EXIT_FAIL,
    EXIT_OK,
    CellArg,
    JunitOpt,
    NoPdfOpt,
    ReportOpt,
    VerdictJsonOpt,
    _check_args,
    _command,
    _default_out,
    _finish,
    _manifest,
    _print_cell_limits,
    _render,
    _run,
    _staged,
    console,
)


def analyze(
    ctx: typer.Context,
    cell: CellArg,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Output folder for analysis.json and the figures (replaced whole). "
            "Default: reports/<cell name>.",
        ),
    ] = None,
    report: ReportOpt = False,
    junit: JunitOpt = None,
    verdict_json: VerdictJsonOpt = None,
    no_pdf: NoPdfOpt = False,
) -> None:
    """Limits, safe set and ellipse covering of every pair, with the paper's Figs. 1, 3 and 4.

    Exit code 1 if a check fails (a covering leaves the safe set); the analysis alone
    simulates nobody, so its verdict is at best INCOMPLETE, which still exits 0 here.
    """
    from isocert.evidence.verdict import decide
    from isocert.jobs.analysis import analyze_cell
    from isocert.model.build import load_cell
    from isocert.report.analysis_figures import write_analysis

    _check_args(out=out, junit=junit, verdict_json=verdict_json)
    loaded = _run(lambda: load_cell(cell))
    out = out or _default_out(cell)
    result = _run(lambda: analyze_cell(loaded))
    verdict = decide(None, result.to_json())
    command = _command(ctx)

    def write(stage: Path) -> list[Path]:
        written = write_analysis(result, stage)
        _render(stage, verdict, report=report, pdf=not no_pdf)
        _manifest(stage, command, loaded)
        return written

    written = _run(lambda: _staged(out, write))
    _print_cell_limits(
        [r.limits.to_json() for r in loaded.regions],
        f"PFL limits of {cell} (m_r = {loaded.robot_mass_kg:.3f} kg, {loaded.robot_mass_source})",
    )
    _print_coverings(result.to_json())
    console.print(
        f"wrote {len(written)} file(s) to {escape(str(out))}/ (analysis.json and figures)"
    )
    code = EXIT_FAIL if verdict.status == "FAIL" else EXIT_OK
    _finish(
        verdict, out, report=report, pdf=not no_pdf, junit=junit, verdict_json=verdict_json,
        exit_code=code, why="an analysis simulates nobody, so INCOMPLETE is its best verdict",
    )  # fmt: skip
    if code != EXIT_OK:
        raise typer.Exit(code)


def _print_coverings(analysis: dict[str, Any]) -> None:
    pairs = analysis.get("pairs", [])
    if not pairs:
        return
    table = Table(title="Safe set and ellipse covering per pair (at the initial configuration)")
    for col in (
        "pair",
        "v_PFL [m/s]",
        "v_max [m/s]",
        "a_max [m/s²]",
        "d_max [m]",
        "ellipses",
        "coverage",
        "outside pts",
    ):
        table.add_column(escape(col), justify="left" if col == "pair" else "right")
    for p in pairs:
        c = p["covering"]
        ref = c["reference"]
        table.add_row(
            p["pair"],
            f"{ref['v_pfl']:.4f}",
            f"{ref['v_max']:.3f}",
            f"{ref['a_max']:.2f}",
            f"{ref['d_max']:.4f}",
            str(len(c["ellipses"])),
            f"{100 * c['coverage']:.2f} %",
            str(c["outside_points"]),
        )
    console.print(table)
