"""The ``isocert`` command line: a thin typer layer over library functions.

Commands parse options, call a library function that returns data, print it (rich tables for
people, ``--json`` for machines) and set the exit code: 0 success / PASS, 1 a compliance check
failed, 2 bad input or usage, 3 INCOMPLETE (a check could not be made or did not run).
Every verdict and exit code comes from the command's own results in memory, never from
re-reading its output folder; the folder is written whole (``isocert.evidence.outputs``). Heavy
modules (Pinocchio, PyBullet, matplotlib, cvxpy) are imported inside the commands so that
``isocert --help`` is instant.
"""

from __future__ import annotations

import gc
from typing import Annotated, Any

import typer
from rich.text import Text
from typer.core import TyperGroup

from isocert import __version__
from isocert.commands import (
    analyze_cmd,
    cell_cmd,
    certify_cmd,
    cli_args,
    compare_cmd,
    interrupt,
    motion_cmd,
    regions_cmd,
    report_cmd,
    sensitivity_cmd,
    simulate_cmd,
    stress_cmd,
)
from isocert.commands.common import (
    EXIT_FAIL,
    EXIT_INCOMPLETE,
    EXIT_OK,
    EXIT_USAGE,
    console,
    err_console,
)

__all__ = [
    "EXIT_FAIL",
    "EXIT_INCOMPLETE",
    "EXIT_OK",
    "EXIT_USAGE",
    "app",
    "console",
    "err_console",
    "main",
]


class _Commands(TyperGroup):
    """The command group; Ctrl-C in a command exits 130 with one line, never a verdict's code
    (``isocert.commands.interrupt``), whatever typer and click do with it."""

    def invoke(self, ctx: Any) -> Any:  # a click Context (typer vendors click since 0.2x)
        ran_on = False
        interrupt.reset()
        with interrupt.watch() as sigint:
            try:
                result = super().invoke(ctx)
            except typer.Exit:
                # a command that ran to its exit code after a swallowed SIGINT
                if not sigint.seen:
                    raise
                ran_on = True
            except BaseException as exc:
                # after a SIGINT, whatever else the command ended with (a broken process
                # pool, an error) is not its outcome
                if not (sigint.seen or isinstance(exc, KeyboardInterrupt)):
                    raise
            else:
                if not sigint.seen:
                    return result
                ran_on = True
        with interrupt.ignoring_sigint():  # a second Ctrl-C cannot change the outcome
            said = interrupt.message(ran_on=ran_on).removeprefix("interrupted:")
            text = Text("interrupted:", style="bold yellow")
            text.append(cli_args.printable(said))
            err_console.print(text, highlight=False, soft_wrap=True)
        raise typer.Exit(interrupt.EXIT_INTERRUPTED) from None


app = typer.Typer(
    name="isocert",
    cls=_Commands,
    help="ISO/TS 15066 certification and analysis for collaborative robot cells: PFL limits per "
    "body region, the adaptive safe set of Ferraguti et al. and its ZCBF safety filter, "
    "simulated against recorded or synthetic human motion, with reports for people and CI.",
    epilog="Exit codes: 0 PASS, 1 FAIL, 2 bad input or usage, 3 INCOMPLETE (a check could not "
    "be made or did not run), 130 interrupted (Ctrl-C: no verdict; an output folder holds its "
    "previous set or this run's complete set, never a mix).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version_callback(value: bool) -> None:
    if value:
        console.print(f"isocert {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version_callback, is_eager=True, help="Show version."),
    ] = False,
) -> None:
    """ISO/TS 15066 certification and analysis for collaborative robot cells."""


# The commands, in the order `isocert --help` lists them; each body is in isocert/commands/.
app.command()(cell_cmd.schema)
app.command()(regions_cmd.regions)
app.command()(cell_cmd.validate)
app.command()(analyze_cmd.analyze)
app.command()(report_cmd.report)
app.command()(cell_cmd.init)
app.command(
    context_settings={"allow_extra_args": True, "ignore_unknown_options": False},
)(simulate_cmd.simulate)
app.command()(certify_cmd.certify)
app.command()(stress_cmd.stress)
app.command()(sensitivity_cmd.sensitivity)

# Commands in their own modules that register themselves with a few lines.
compare_cmd.register(app)
motion_cmd.register(app)


def _polish_help() -> None:
    """Help without hard-wrapped sentences and without ``<bool>`` after flags.

    Docstrings are wrapped at 100 columns in the source; the help joins the lines of each
    paragraph (lines starting with "- " stay list items) so the terminal wraps them. Typer
    prints the type of every option, ``<bool>`` for flags, which take no value: flags show
    none."""
    import inspect
    import re

    from typer.core import TyperOption

    for info in app.registered_commands:
        doc = info.callback.__doc__ if info.callback is not None else None
        if doc:
            paragraphs = inspect.cleandoc(doc).split("\n\n")
            joined = [re.sub(r"\n(?!- )", " ", p) for p in paragraphs]
            info.callback.__doc__ = "\n\n".join(joined)  # type: ignore[union-attr]
    show = getattr(TyperOption, "display_type_rich", None)
    if show is not None and not getattr(show, "_isocert", False):

        def display_type_rich(self: TyperOption, ctx: Any) -> str | None:
            return None if self.is_flag else show(self, ctx)

        display_type_rich._isocert = True  # type: ignore[attr-defined]
        TyperOption.display_type_rich = display_type_rich  # type: ignore[method-assign]


_polish_help()


#: Allocations between two young collections in a command's process (Python: 700).
GC_YOUNG_THRESHOLD = 50_000


def main() -> None:
    """Console entry point (``isocert`` in ``[project.scripts]``): ``app()`` with fewer
    garbage collections, then the process ends without the interpreter's own.

    A command imports ~150k objects (numba, Pinocchio, pydantic) that live to its end; with
    Python's default thresholds the collector walks them again and again while they load
    (~0.1 s of every ``isocert simulate``, 0.04 s at this threshold; the older generations
    keep theirs, so cyclic garbage is still freed). While Python tears its modules down it
    collects the whole heap several times to free memory the ending process gives back
    anyway: 0.25-0.45 s of every simulate (``benchmarks/simulate.py``). Freezing the heap
    first moves every object to the generation the collector never visits. Nothing is skipped
    that writes a file: outputs are closed where they are written and the atexit handlers
    still run. ``CliRunner`` and library callers use ``app`` and keep Python's defaults."""
    gc.set_threshold(GC_YOUNG_THRESHOLD, *gc.get_threshold()[1:])
    try:
        app()
    finally:
        gc.freeze()


if __name__ == "__main__":
    main()
