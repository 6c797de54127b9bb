"""``isocert sensitivity``: the ZCBF runs over a grid of camera rate x noise x latency. A thin
layer over :func:`isocert.jobs.sensitivity.sensitivity`; registered in :mod:`isocert.cli`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from isocert.commands.common import (
    EXIT_FAIL,
    EXIT_INCOMPLETE,
    EXIT_OK,
    CellArg,
    _add_to_folder,
    _check_args,
    _command,
    _default_out,
    _gammas,
    _run,
    console,
    err_console,
)


def sensitivity(
    ctx: typer.Context,
    cell: CellArg,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Results folder to add sensitivity.json and the heat map to. Default: "
            "reports/<cell name>.",
        ),
    ] = None,
    rate: Annotated[
        list[float] | None, typer.Option("--rate", help="Camera rates, Hz (repeat).")
    ] = None,
    noise: Annotated[
        list[float] | None, typer.Option("--noise", help="Position noise, m, 1 sigma (repeat).")
    ] = None,
    latency: Annotated[
        list[float] | None, typer.Option("--latency", help="Camera latencies, s (repeat).")
    ] = None,
    gamma: Annotated[
        list[float] | None, typer.Option("--gamma", help="ZCBF gains, 1/s (repeat).")
    ] = None,
    workers: Annotated[
        int | None, typer.Option("--workers", help="Processes; default: all cores.")
    ] = None,
    seed: Annotated[int | None, typer.Option("--seed", help="Seed; default sim.seed.")] = None,
    executor: Annotated[
        str, typer.Option("--executor", help="local (process pool) or dask (distributed).")
    ] = "local",
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="Dask scheduler address, e.g. tcp://host:8786."),
    ] = None,
    plant: Annotated[
        str,
        typer.Option(
            "--plant",
            help="kinematic (point model, fast; at best INCOMPLETE) or pybullet (every link's "
            "geometric contacts).",
        ),
    ] = "kinematic",
) -> None:
    """Sweep the camera's rate, noise and latency: the ZCBF runs at every gamma per setting.

    Default grid: latency 0/33/66/100/150 ms x rate 30/60/120 Hz x noise 0/2/5 mm. Writes
    sensitivity.json and sensitivity.png/.svg (heat map of worst E/E_max and cycle time) and
    prints the hardest sensing at which the cell still passes. Runs go through the executors
    of `isocert stress` (--executor local|dask, --scheduler). With the kinematic plant the
    robot links are not checked, so the sweep is at best INCOMPLETE (exit 3); --plant pybullet
    checks them. Exit code 0 if every setting
    passes, 1 if one fails, 3 if one is incomplete, 2 on bad input.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from isocert.files import atomic_write
    from isocert.jobs.sensitivity import (
        DEFAULT_LATENCIES_S,
        DEFAULT_NOISES_M,
        DEFAULT_RATES_HZ,
        grid,
    )
    from isocert.jobs.sensitivity import sensitivity as run_sensitivity
    from isocert.model.build import load_cell
    from isocert.report.figures_sensitivity import write_sensitivity_figure

    _check_args(seed=seed, out=out)
    loaded = _run(lambda: load_cell(cell))
    out = out or _default_out(cell)
    points = _run(
        lambda: grid(
            rate or DEFAULT_RATES_HZ, noise or DEFAULT_NOISES_M, latency or DEFAULT_LATENCIES_S
        )
    )
    with Progress(
        "[bold]sensitivity", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
        console=err_console,
    ) as bar:  # fmt: skip
        task = bar.add_task("settings", total=len(points))
        result = _run(
            lambda: run_sensitivity(
                loaded,
                points=points,
                gammas=_gammas(gamma, []),
                seed=seed,
                executor=executor,  # type: ignore[arg-type]  # checked by the job
                workers=workers,
                scheduler=scheduler,
                plant=plant,  # type: ignore[arg-type]  # checked by the job
                progress=lambda done, total: bar.update(task, completed=done, total=total),
            )
        )
    data = result.to_json()

    def write_own(stage: Path) -> None:
        atomic_write(stage / "sensitivity.json", json.dumps(data, indent=2, allow_nan=False))
        write_sensitivity_figure(result, stage)

    _run(lambda: _add_to_folder(out, loaded, _command(ctx), write_own))
    table = Table(title=f"Sensing sensitivity (zcbf, {result.to_json()['plant']})")
    for col in ("rate [Hz]", "noise [mm]", "latency [ms]", "gamma [1/s]", "status",
                "worst E/E_max", "cycle [s]", "outside bound"):  # fmt: skip
        table.add_column(escape(col), justify="right")
    for r in result.runs:
        ratio = "not permitted" if r.worst_energy_ratio is None else f"{r.worst_energy_ratio:.2f}"
        cycle = "not completed" if r.cycle_time_s is None else f"{r.cycle_time_s:.2f}"
        table.add_row(
            f"{r.point.rate_hz:g}", f"{1000 * r.point.noise_std_m:g}",
            f"{1000 * r.point.latency_s:g}", f"{r.gamma:g}", r.status, ratio, cycle,
            f"{r.bound_violations} of {r.bound_steps} steps",
        )  # fmt: skip
    console.print(table)
    frontier = result.passing_frontier()
    if frontier:
        listed = "; ".join(
            f"{p.rate_hz:g} Hz, {1000 * p.noise_std_m:g} mm, {1000 * p.latency_s:g} ms"
            for p in frontier
        )
        console.print(f"hardest sensing at which every gamma passes: {listed}")
    else:
        console.print("no sensing setting of the grid passes at every gamma")
    console.print(f"wrote {escape(str(out))}/sensitivity.json and sensitivity.png")
    console.print(escape(result.not_checked))
    code = {"PASS": EXIT_OK, "FAIL": EXIT_FAIL}.get(result.status, EXIT_INCOMPLETE)
    raise typer.Exit(code)
