"""``isocert simulate``: every method against the same human motion, with the verdict of this
run. A thin layer over :func:`isocert.jobs.simulate.simulate_cell`; registered in
:mod:`isocert.cli`.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

from isocert.commands import cli_args
from isocert.commands.common import (
    EXIT_USAGE,
    JunitOpt,
    NoPdfOpt,
    ReportOpt,
    StrictOpt,
    VerdictJsonOpt,
    _check_args,
    _check_out,
    _default_out,
    _error,
    _finish,
    _gammas,
    _manifest,
    _meta,
    _print_startup_warnings,
    _render,
    _run,
    _staged,
    console,
    err_console,
)

#: Least time between two redraws of the progress bars, s.
REDRAW_S = 0.1


def simulate(
    ctx: typer.Context,
    cell: Annotated[
        Path,
        typer.Argument(help="Cell file (YAML); default: cell.yaml in the working directory."),
    ] = Path("cell.yaml"),
    gamma: Annotated[
        list[float] | None,
        typer.Option(
            "--gamma",
            help="ZCBF gains gamma [1/s], space-separated: --gamma 1 15. Default: the cell's.",
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Output folder for results.json, time series, figures and the report; "
            "written whole and swapped in. Default: reports/<cell name>.",
        ),
    ] = None,
    solver: Annotated[
        str, typer.Option("--solver", help="QP back end: daqp (fast, default) or cvxpy.")
    ] = "daqp",
    seed: Annotated[
        int | None, typer.Option("--seed", help="Seed of every random source; default sim.seed.")
    ] = None,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Horizon of every run, s.")
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers",
            help="Processes that run the runs side by side (forked); default: one per core, "
            "at most one per run. 1: every run in this process. The results are the same.",
        ),
    ] = None,
    report: ReportOpt = False,
    junit: JunitOpt = None,
    verdict_json: VerdictJsonOpt = None,
    no_pdf: NoPdfOpt = False,
    strict: StrictOpt = False,
) -> None:
    """Run the task against the human motion: nominal, PFL-conservative, SSM and ZCBF per gamma.

    Writes results.json, analysis.json, the figures, <run>/timeseries.csv and manifest.json
    to --out. Exit code 0 PASS, 1 FAIL, 2 bad input, 3 INCOMPLETE (a check could not be
    made: the task did not complete, the person never came near, motion untrusted).
    """
    from isocert.jobs.analysis import analyze_cell
    from isocert.jobs.simulate import planned_runs, write_results
    from isocert.jobs.simulate_pool import resolve_workers
    from isocert.model.build import load_cell
    from isocert.report.analysis_figures import write_analysis
    from isocert.report.background import BackgroundFiles
    from isocert.safety.covering import CoveringCache

    gammas = _gammas(gamma, ctx.args)
    _check_args(seed=seed, duration=duration, out=out, junit=junit, verdict_json=verdict_json)
    _run(lambda: cli_args.solver(solver))
    if not cell.exists():
        hint = (
            " (no cell.yaml here: pass a cell file, or `isocert init`)"
            if cell == Path("cell.yaml")
            else ""
        )
        _error(f"{cell}: file not found{hint}")
        raise typer.Exit(EXIT_USAGE)
    from isocert.evidence.verdict import decide
    from isocert.sim.runtime import tune_malloc

    tune_malloc()
    loaded = _run(lambda: load_cell(cell))
    out = out or _default_out(cell)
    _run(lambda: _check_out(out))
    from isocert.jobs.preflight import preflight

    _run(lambda: preflight(loaded, gammas=gammas, duration_s=duration, seed=seed))
    _print_startup_warnings(loaded)
    plan = planned_runs(loaded, gammas)
    side_by_side = _run(lambda: resolve_workers(workers, len(plan))) > 1
    cache = CoveringCache(loaded.spec.safety.ellipses)
    analysis = _run(lambda: analyze_cell(loaded, cache=cache, nominal=False))
    # the cell's own files on the other core while this one samples the human motion
    ahead = BackgroundFiles.start(lambda d: write_analysis(analysis, d)) if side_by_side else None
    try:
        labels = [_label(m, g) for m, g in plan]
        result = _run(
            lambda: _simulate_with_progress(
                loaded, gammas, solver, seed, duration, labels, cache, workers
            )
        )
        from isocert.evidence.provenance import provenance

        meta = _meta(ctx, gamma=gammas) | {"provenance": provenance(loaded)}
        # The verdict of THIS run, from its results in memory (never re-read from --out).
        verdict = decide(result.to_json() | meta, analysis.to_json(), strict=strict)

        def write(stage: Path) -> None:
            if ahead is not None:
                ahead.into(stage)
            else:
                write_analysis(analysis, stage)
            write_results(result, stage, meta)
            _render(stage, verdict, report=report, pdf=not no_pdf)
            _manifest(stage, str(meta["command"]), loaded)

        _run(lambda: _staged(out, write))
    finally:  # its temporary folder goes in every case
        if ahead is not None:
            ahead.stop()
    _print_runs(result.to_json())
    console.print(f"wrote results.json and {len(result.runs)} time series to {escape(str(out))}/")
    _finish(verdict, out, report=report, pdf=not no_pdf, junit=junit, verdict_json=verdict_json)
    raise typer.Exit(verdict.exit_code)


def _label(method: str, gamma: float | None) -> str:
    return method if gamma is None else f"{method}_gamma{gamma:g}"


def _simulate_with_progress(
    cell: Any,
    gammas: list[float] | None,
    solver: str,
    seed: int | None,
    duration: float | None,
    labels: list[str],
    cache: Any,
    workers: int | None,
) -> Any:
    """``simulate_cell`` with one bar per run (runs in workers advance side by side).

    The bar is redrawn from the progress callback, not by rich's refresh thread: the runs'
    worker processes are forked, and a fork must not copy a thread that may hold a lock."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from isocert.jobs.simulate import simulate_cell

    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed:.0f}/{task.total:.0f} steps"),
        TimeElapsedColumn(),
        console=err_console,
        transient=False,
        auto_refresh=False,
    ) as bar:
        tasks: dict[int, Any] = {}
        drawn = [0.0]

        def advance(i: int, k: int, total: int) -> None:
            if i not in tasks:
                name = f"{labels[i]} ({i + 1}/{len(labels)})"
                tasks[i] = bar.add_task(name, total=total)
            bar.update(tasks[i], completed=k)
            now = time.monotonic()
            if k >= total or now - drawn[0] >= REDRAW_S:  # a bar drawn ~10 times a second
                drawn[0] = now
                bar.refresh()

        result = simulate_cell(
            cell, gammas=gammas, solver=solver, seed=seed, duration_s=duration,
            on_progress=advance, cache=cache, workers=workers, prepare_files=True,
        )  # fmt: skip
    return result


def _print_runs(data: dict[str, Any]) -> None:
    table = Table(title="Runs (same human motion, same cycle-time definition)")
    for col in (
        "run", "cycle [s]", "min d [m]", "dev max [m]", "contacts", "worst E/E_max",
        "outside S", "outside cov.", "infeasible", "fallback",
    ):  # fmt: skip
        table.add_column(escape(col), justify="left" if col == "run" else "right")
    for r in data["runs"]:
        inv = r["invariance"]
        ratios = [x["energy_ratio"] for x in r["regions"] if x["contacts"]]
        ratio = (
            "not permitted"
            if any(x is None for x in ratios)
            else f"{max((float(x) for x in ratios), default=0.0):.2f}"
        )
        cycle = "not completed" if r["cycle_time_s"] is None else f"{r['cycle_time_s']:.3f}"
        dmin = "—" if r["min_distance_m"] is None else f"{r['min_distance_m']:.4f}"
        table.add_row(
            r["name"], cycle, dmin, f"{r['path_deviation_m']['max']:.4f}",
            str(r["contacts"]), ratio, str(inv["steps_outside_safe_set"]),
            str(inv["steps_outside_covering"]), str(inv["infeasible_steps"]),
            str(inv["fallback_steps"]),
        )  # fmt: skip
    console.print(table)
    for r in data["runs"]:
        if r.get("outcome"):
            console.print(f"[bold]{escape(r['name'])}[/]: {escape(r['outcome'])}", highlight=False)
