"""``isocert compare CELL... --out DIR``: the scenario x method comparison (a thin command).

Registered in ``isocert.cli`` by ``register(app)``; the work is ``isocert.jobs.compare.compare``
and the files are ``isocert.report.comparison.write_comparison``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from isocert.commands.common import (
    EXIT_FAIL,
    EXIT_INCOMPLETE,
    EXIT_OK,
    _check_out,
    _run,
    _staged,
    console,
)


def compare_command(
    cells: Annotated[list[Path], typer.Argument(help="Scenario cell files (YAML).")],
    out: Annotated[
        Path, typer.Option("--out", help="Output folder for comparison.json/.html/.pdf.")
    ] = Path("reports/compare"),
    method: Annotated[
        list[str] | None,
        typer.Option("--method", help="Run only these methods (repeat); default all."),
    ] = None,
    gamma: Annotated[
        list[float] | None,
        typer.Option("--gamma", help="ZCBF gain gamma [1/s] (repeat); default each cell's."),
    ] = None,
    workers: Annotated[int, typer.Option("--workers", help="Local worker processes.")] = 1,
    kinematic: Annotated[
        bool, typer.Option("--kinematic", help="Pure kinematic loop (no PyBullet geometry).")
    ] = False,
    seed: Annotated[
        int | None, typer.Option("--seed", help="Seed of every random source; default sim.seed.")
    ] = None,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Horizon of every run, s.")
    ] = None,
    no_pdf: Annotated[bool, typer.Option("--no-pdf", help="Skip comparison.pdf.")] = False,
) -> None:
    """Every cell with every method: cycle time, worst E/E_max, verdict, one sentence each.

    Writes comparison.json, comparison.md, comparison.html, comparison.pdf, junit.xml and
    manifest.json (the folder is written whole and swapped in). Exit code 0 if every ZCBF
    run passed, 1 if one failed, 3 if one could not be judged, 2 on bad input.
    """
    from isocert.evidence.outputs import input_record, write_manifest
    from isocert.jobs.compare import compare
    from isocert.report.comparison import scenario_rows, write_comparison
    from isocert.sim.runtime import tune_malloc

    tune_malloc()
    _run(lambda: _check_out(out))
    if any(g <= 0 for g in gamma or []):
        _run(lambda: _bad("--gamma values must be > 0 (1/s)"))
    result = _run(
        lambda: compare(
            cells,
            methods=method,
            gammas=gamma,
            workers=workers,
            kinematic=kinematic,
            seed=seed,
            duration_s=duration,
        )
    )
    words = ["isocert", "compare", *map(str, cells), "--out", str(out)]
    words += [w for m in method or [] for w in ("--method", m)]
    words += [w for g in gamma or [] for w in ("--gamma", f"{g:g}")]
    words += ["--workers", str(workers)] + (["--kinematic"] if kinematic else [])
    words += [] if seed is None else ["--seed", str(seed)]
    words += [] if duration is None else ["--duration", f"{duration:g}"]
    meta = _meta(words)

    def write(stage: Path) -> list[Path]:
        files = write_comparison(result, stage, pdf=not no_pdf, meta=meta)
        inputs = {"cells": [input_record(Path(c)) for c in cells]}
        write_manifest(stage, command=meta["command"], inputs=inputs)
        return [out / p.relative_to(stage) for p in files]

    written = _run(lambda: _staged(out, write))
    for s in result.scenarios:
        table = Table(title=f"{s.name} ({s.cell}): {s.description}", show_lines=True)
        for col in ("run", "cycle", "worst E/E_max", "verdict", "outcome"):
            table.add_column(escape(col))
        for row in scenario_rows(s):
            table.add_row(*(escape(x) for x in row))
        console.print(table)
    console.print(f"wrote {', '.join(p.name for p in written)} to {out}/")
    code = EXIT_FAIL if result.failed else EXIT_INCOMPLETE if result.incomplete else EXIT_OK
    raise typer.Exit(code)


def _meta(words: list[str]) -> dict[str, str]:
    import shlex
    from datetime import UTC, datetime

    return {
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": shlex.join(words),
    }


def _bad(message: str) -> None:
    from isocert.errors import CellError

    raise CellError("command line", "", message)


def register(app: typer.Typer) -> None:
    """Add ``compare`` to the isocert command line."""
    app.command(name="compare")(compare_command)
