"""``isocert report DIR``: re-render the report of a results folder after checking its
manifest. Registered in :mod:`isocert.cli`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from isocert.commands.common import (
    JunitOpt,
    NoPdfOpt,
    StrictOpt,
    VerdictJsonOpt,
    _check_args,
    _finish,
    _manifest,
    _render,
    _run,
    _staged,
)


def report(
    ctx: typer.Context,
    folder: Annotated[
        Path, typer.Argument(help="A results folder of `isocert simulate` or `isocert analyze`.")
    ],
    junit: JunitOpt = None,
    verdict_json: VerdictJsonOpt = None,
    no_pdf: NoPdfOpt = False,
    strict: StrictOpt = False,
) -> None:
    """Re-render report.html, report.pdf and junit.xml from a results folder.

    The folder is first checked against its manifest.json (every file and its SHA-256), so
    a report is never made from files changed, added or removed after isocert wrote them.
    Exit code 0 PASS, 1 FAIL, 3 INCOMPLETE, 2 if the folder cannot be read or fails its
    manifest.
    """
    _check_args(junit=junit, verdict_json=verdict_json)
    from isocert.evidence.outputs import read_manifest, verify
    from isocert.report.render import folder_verdict

    _run(lambda: verify(folder))
    verdict = _run(lambda: folder_verdict(folder, strict=strict))
    previous = _run(lambda: read_manifest(folder))

    def write(stage: Path) -> None:
        _render(stage, verdict, report=True, pdf=not no_pdf)
        _manifest(stage, f"isocert report {folder}", None, previous)

    _run(lambda: _staged(folder, write, keep=True))
    _finish(verdict, folder, report=True, pdf=not no_pdf, junit=junit, verdict_json=verdict_json)
    raise typer.Exit(verdict.exit_code)
