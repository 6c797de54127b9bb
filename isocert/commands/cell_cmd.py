"""The cell file: ``isocert schema`` (its JSON Schema), ``isocert validate`` (the checks
``simulate`` makes before running) and ``isocert init`` (a commented cell to start from).
Registered in :mod:`isocert.cli`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.text import Text

from isocert.commands import cli_args
from isocert.commands.common import (
    CellArg,
    _print_json,
    _print_startup_warnings,
    _run,
    console,
)


def schema() -> None:
    """Print the JSON Schema of the cell file (for editors and CI checks)."""
    from isocert.model.cell import cell_json_schema

    _print_json(cell_json_schema())


def validate(cell: CellArg) -> None:
    """Check a cell file as simulate does before running: schema, URDF and meshes, frames,
    joints, regions, task, human motion, methods, step budget. Exit 0 if valid, 2 if not."""
    from isocert.jobs.preflight import preflight
    from isocert.model.build import load_cell

    loaded = _run(lambda: load_cell(cell))
    _print_startup_warnings(loaded)
    checked = _run(lambda: preflight(loaded))
    text = Text("valid:", style="green")
    text.append(
        cli_args.printable(
            f" {cell} — robot {loaded.urdf_path.name} with {loaded.robot.n} joints, "
            f"{len(loaded.control_points)} control point(s), {len(loaded.regions)} region(s), "
            f"{len(loaded.pair_names)} pair(s); {len(checked.runs)} run(s) of "
            f"{checked.horizon_s:g} s (at most {checked.steps_per_run} steps each)"
        )
    )
    console.print(text, highlight=False, soft_wrap=True)


def init(
    path: Annotated[Path, typer.Argument(help="Cell file to write.")] = Path("cell.yaml"),
    example: Annotated[
        str,
        typer.Option("--example", help="Template: ur5_paper (default) or panda_pick_place."),
    ] = "ur5_paper",
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
) -> None:
    """Write a commented cell file to start from (a bundled cell; its URDF copied beside it).

    Then: `isocert simulate cell.yaml --report` gives a first report.
    """
    from isocert.model.templates import write_example

    written = _run(lambda: write_example(example, path, force=force))
    for p in written:
        console.print(f"wrote {escape(str(p))}")
    console.print(
        escape(f"next: isocert simulate {path} --report --out reports/{path.stem}"),
        highlight=False,
    )
