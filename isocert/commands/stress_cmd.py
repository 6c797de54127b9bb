"""``isocert stress``: Monte Carlo over randomised human motions. A thin layer over
:func:`isocert.jobs.stress.stress`; registered in :mod:`isocert.cli`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape

from isocert.commands.common import (
    EXIT_USAGE,
    CellArg,
    _add_to_folder,
    _check_args,
    _command,
    _default_out,
    _error,
    _run,
    console,
    err_console,
)


def stress(
    ctx: typer.Context,
    cell: CellArg,
    samples: Annotated[int, typer.Option("--samples", help="Randomised human motions.")] = 20,
    seed: Annotated[int, typer.Option("--seed", help="Master seed of every draw.")] = 0,
    executor: Annotated[
        str, typer.Option("--executor", help="local (process pool) or dask (distributed).")
    ] = "local",
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786."),
    ] = None,
    workers: Annotated[
        int | None, typer.Option("--workers", help="Processes; default: all cores.")
    ] = None,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Horizon of every run, s.")
    ] = None,
    pybullet: Annotated[
        bool, typer.Option("--pybullet", help="Run in PyBullet (geometric contacts; slower).")
    ] = False,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Results folder to add stress.json and worst/ to (its report and junit.xml "
            "are re-rendered). Default: reports/<cell name>.",
        ),
    ] = None,
    target_probability: Annotated[
        float | None,
        typer.Option(
            "--target-probability",
            help="Run until the 95 % upper bound on the violation probability is below P "
            "(or a violation appears, or --max-samples); replaces --samples.",
        ),
    ] = None,
    max_samples: Annotated[
        int, typer.Option("--max-samples", help="Cap on samples with --target-probability.")
    ] = 2000,
    beyond_bound: Annotated[
        bool,
        typer.Option(
            "--beyond-bound",
            help="Also draw random reaches beyond the cell's declared human bound "
            "(human.max_speed): reported in their own group, they do not decide.",
        ),
    ] = False,
) -> None:
    """Monte Carlo stress test: N randomised human motions against the ZCBF runs.

    Random reaches are drawn inside the cell's declared human bound (human.max_speed,
    human.max_acceleration), and no sample starts within 5 cm of a control point; each
    sample records the person's peak speed and whether it stayed inside the bound.

    The same seed gives the same aggregate whatever the executor and the number of workers.
    The worst cases are saved as cell files that `isocert simulate` replays.
    Exit code 0 if every sample passes, 1 if any fails, 3 if the runs tested nothing
    (the person never came near, no task cycle completed), 2 on bad input.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from isocert.jobs.stress import stress as run_stress
    from isocert.jobs.stress import write_stress
    from isocert.model.build import load_cell

    if executor not in ("local", "dask"):
        _error(f"--executor {executor}: use local or dask")
        raise typer.Exit(EXIT_USAGE)
    _check_args(seed=seed, duration=duration, out=out)
    loaded = _run(lambda: load_cell(cell))
    if duration is not None:
        from isocert.jobs.preflight import check_steps

        _run(lambda: check_steps(loaded, duration, duration, 1))
    with Progress(
        "[bold]stress", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
        console=err_console,
    ) as bar:  # fmt: skip
        task = bar.add_task("samples", total=samples)
        common: dict[str, Any] = {
            "seed": seed,
            "executor": executor,
            "workers": workers,
            "scheduler": scheduler,
            "duration_s": duration,
            "beyond_bound": beyond_bound,
            "plant": "pybullet" if pybullet else "kinematic",
            "progress": lambda done, total: bar.update(task, completed=done, total=total),
        }
        meta: dict[str, Any] = {}
        if target_probability is None:
            result = _run(lambda: run_stress(loaded, samples=samples, **common))
        else:
            from isocert.evidence.stress_stats import stress_until

            p = target_probability
            result, reached = _run(
                lambda: stress_until(loaded, p, max_samples=max_samples, **common)
            )
            meta = {"target": reached.to_json()}
    from isocert.evidence.stress_stats import violation_summary

    console.print(violation_summary(result)["violation_sentence"], highlight=False)
    if meta:
        t = meta["target"]
        console.print(
            f"target {100 * t['target']:.3g} %: {t['stopped_by']} after "
            f"{len(result.outcomes)} samples ({t['samples_needed']} needed with no violation, "
            f"cap {t['max_samples']})",
            highlight=False,
        )
    from isocert.evidence.verdict import stress_checks, verdict_of

    out = out or _default_out(cell)
    # The verdict of THIS stress run, from its results in memory.
    verdict = verdict_of(stress_checks(result.to_json()))
    from isocert.evidence.provenance import provenance

    meta = meta | {"provenance": provenance(loaded)}
    _run(
        lambda: _add_to_folder(out, loaded, _command(ctx), lambda s: write_stress(result, s, meta))
    )
    console.print(f"wrote {escape(str(out))}/stress.json, junit.xml and worst/*.yaml")
    colour = {"PASS": "green", "FAIL": "red"}.get(verdict.status, "yellow")
    console.print(f"stress: [bold {colour}]{verdict.status}[/] (exit code {verdict.exit_code})")
    failed = [c for c in verdict.checks if c.outcome in ("fail", "not checked")]
    for c in failed[:8]:
        console.print(f"  - {escape(c.message)}", highlight=False)
    if len(failed) > 8:
        console.print(f"  - and {len(failed) - 8} more, see {escape(str(out))}/stress.json")
    raise typer.Exit(verdict.exit_code)
