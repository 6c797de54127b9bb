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

import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table
from rich.text import Text

from isocert import __version__
from isocert.commands import cli_args
from isocert.errors import IsocertError

app = typer.Typer(
    name="isocert",
    help="ISO/TS 15066 certification and analysis for collaborative robot cells: PFL limits per "
    "body region, the adaptive safe set of Ferraguti et al. and its ZCBF safety filter, "
    "simulated against recorded or synthetic human motion, with reports for people and CI.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
# Tables need room: when output is not a terminal (CI logs), do not squeeze them to 80 columns.
# emoji=False: a name or path holding ":x:" is printed as written, not as an emoji.
console = Console(width=None if sys.stdout.isatty() else 140, emoji=False)
err_console = Console(stderr=True, emoji=False)

EXIT_OK, EXIT_FAIL, EXIT_USAGE, EXIT_INCOMPLETE = 0, 1, 2, 3

T = TypeVar("T")

CellArg = Annotated[
    Path,
    typer.Argument(help="Cell file (YAML). `isocert schema` prints its JSON Schema."),
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]


def _run(action: Callable[[], T]) -> T:
    """Run a library call; turn the project's own errors into a message and exit code 2."""
    try:
        return action()
    except IsocertError as exc:
        _error(str(exc))
        raise typer.Exit(EXIT_USAGE) from None


def _error(message: str) -> None:
    """Print ``error: <message>`` on stderr: one line, never markup or emoji, control
    characters escaped, at most cli_args.MAX_MESSAGE_CHARS characters."""
    text = Text("error:", style="bold red")
    text.append(" " + cli_args.printable(message))
    err_console.print(text, highlight=False, soft_wrap=True)


def _print_json(data: Any) -> None:
    sys.stdout.write(json.dumps(data, indent=2, allow_nan=False) + "\n")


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


@app.command()
def schema() -> None:
    """Print the JSON Schema of the cell file (for editors and CI checks)."""
    from isocert.model.cell import cell_json_schema

    _print_json(cell_json_schema())


@app.command()
def regions(
    cell: Annotated[
        Path | None,
        typer.Option(
            "--cell",
            help="Show the limits of this cell's exposed regions, then every body region at "
            "the cell's m_r (and contact area).",
        ),
    ] = None,
    as_json: JsonOpt = False,
) -> None:
    """ISO/TS 15066 Annex A body regions, or the PFL limits (v_PFL, E_max) of a cell's regions."""
    if cell is None:
        from isocert.model.regions import region_table

        rows = _run(region_table)
        if as_json:
            _print_json(rows)
            return
        _print_body_regions(rows)
        return
    from isocert.model.build import load_cell
    from isocert.model.regions import cell_region_table

    loaded = _run(lambda: load_cell(cell))
    limits = [r.limits.to_json() for r in loaded.regions]
    pressure = next((r.limits.pressure for r in loaded.regions if r.limits.pressure), None)
    area = pressure.area_m2 if pressure is not None else None
    source = pressure.area_source if pressure is not None else "contact area"
    every = [
        x.to_json()
        for x in _run(
            lambda: cell_region_table(loaded.robot_mass_kg, loaded.robot_mass_source, area, source)
        )
    ]
    if as_json:
        _print_json(
            {
                "cell": str(cell),
                "robot_mass_kg": loaded.robot_mass_kg,
                "robot_mass_source": loaded.robot_mass_source,
                "contact_area_m2": area,
                "exposed": limits,
                "body_regions": every,
            }
        )
        return
    head = f"m_r = {loaded.robot_mass_kg:.3f} kg" + (f", A = {area:g} m²" if area else "")
    _print_cell_limits(limits, f"PFL limits of the exposed regions of {cell} ({head})")
    _print_cell_limits(every, f"Every ISO/TS 15066 body region at {head}")


@app.command()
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
            f"{checked.horizon_s:g} s ({checked.steps_per_run} steps each)"
        )
    )
    console.print(text, highlight=False, soft_wrap=True)


def _print_startup_warnings(loaded: Any) -> None:
    """Start-up problems of the cell (start pose off the path, person inside the robot)."""
    from isocert.jobs.startup import startup_warnings

    for w in _run(lambda: startup_warnings(loaded)):
        line = Text("warning:", style="yellow")
        line.append(cli_args.printable(f" {w.key}: {w.message}"))
        err_console.print(line, highlight=False, soft_wrap=True)


ReportOpt = Annotated[
    bool,
    typer.Option("--report", help="Also write report.html, report.pdf and junit.xml in --out."),
]
JunitOpt = Annotated[
    Path | None, typer.Option("--junit", help="Write the JUnit XML of the checks to this path.")
]
VerdictJsonOpt = Annotated[
    Path | None,
    typer.Option("--json", help="Write the verdict and its checks as JSON to this path."),
]
NoPdfOpt = Annotated[bool, typer.Option("--no-pdf", help="With --report: HTML only, no PDF.")]
StrictOpt = Annotated[
    bool,
    typer.Option(
        "--strict",
        help="For CI: a check family that did not run (certificate, stress) makes the "
        "verdict INCOMPLETE (exit 3), and a limit above ISO/TS 15066 without a "
        "justification in the cell fails.",
    ),
]


@app.command()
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
    from isocert.jobs.analysis import analyze_cell, write_analysis
    from isocert.model.build import load_cell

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
    _finish(verdict, out, report=report, pdf=not no_pdf, junit=junit, verdict_json=verdict_json)
    if verdict.status == "FAIL":
        raise typer.Exit(EXIT_FAIL)


@app.command()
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


def _default_out(cell: Path) -> Path:
    """reports/<cell file name without suffix>: one folder per cell, never shared."""
    return Path("reports") / (cell.stem or "cell")


def _command(ctx: typer.Context) -> str:
    return str(_meta(ctx)["command"])


def _staged(out: Path, write: Callable[[Path], T], *, keep: bool = False) -> T:
    """Run ``write(staging folder)`` and swap the folder in as ``out`` whole."""
    from isocert.evidence.outputs import staged

    with staged(out, keep=keep) as stage:
        return write(stage)


def _inputs(cell: Any) -> dict[str, Any]:
    """The input files of a loaded cell with their SHA-256 (cell, URDF, motion files)."""
    from isocert.evidence.outputs import input_record

    out: dict[str, Any] = {"cell": input_record(cell.path), "urdf": input_record(cell.urdf_path)}
    motion = cell.spec.human.motion
    files = getattr(motion, "file", None) or getattr(motion, "files", None)
    if files:
        names = [files] if isinstance(files, str) else list(files)
        if isinstance(files, dict):
            names = list(files.values())
        records = []
        for name in names:
            path = (cell.path.parent / str(name)).resolve()
            if path.is_file():
                records.append(input_record(path))
        out["motion"] = records
    return out


def _manifest(
    stage: Path, command: str, cell: Any | None, previous: dict[str, Any] | None = None
) -> None:
    from isocert.evidence.outputs import write_manifest

    inputs = _inputs(cell) if cell is not None else dict((previous or {}).get("inputs", {}))
    write_manifest(stage, command=command, inputs=inputs, previous=previous)


def _render(stage: Path, verdict: Any, *, report: bool, pdf: bool) -> None:
    """Render the report of the staged set with the command's own verdict."""
    from isocert.report.junit import write_junit
    from isocert.report.render import render_report

    if report:
        render_report(stage, pdf=pdf, verdict=verdict)
    else:
        write_junit(verdict, stage / "junit.xml")


def _finish(
    verdict: Any,
    out: Path,
    *,
    report: bool,
    pdf: bool,
    junit: Path | None,
    verdict_json: Path | None,
) -> None:
    """Write --junit / --json where asked and print the verdict with its reasons."""
    from isocert.report.junit import write_junit
    from isocert.report.render import write_verdict_json

    if report:
        shown = [out / "report.html"] + ([out / "report.pdf"] if pdf else [])
        console.print(f"report: {escape(', '.join(str(p) for p in shown))}")
    if junit is not None:
        _run(lambda: _to_file(junit, lambda p: write_junit(verdict, p)))
    if verdict_json is not None:
        _run(lambda: _to_file(verdict_json, lambda p: write_verdict_json(verdict, p)))
    colour = {"PASS": "green", "FAIL": "red"}.get(verdict.status, "yellow")
    console.print(f"verdict: [bold {colour}]{verdict.status}[/] (exit code {verdict.exit_code})")
    reasons = list(verdict.reasons)
    for reason in reasons[:8]:
        console.print(f"  - {escape(reason)}", highlight=False)
    if len(reasons) > 8:
        console.print(f"  - and {len(reasons) - 8} more, see the report or --json")


def _to_file(path: Path, write: Callable[[Path], Path]) -> Path:
    from isocert.evidence.outputs import OutputError

    if path.is_dir():
        raise OutputError(f"{path}: is a folder; give a file path")
    return write(path)


@app.command()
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


@app.command(
    context_settings={"allow_extra_args": True, "ignore_unknown_options": False},
)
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
    from isocert.jobs.analysis import analyze_cell, write_analysis
    from isocert.jobs.simulate import planned_runs, write_results
    from isocert.model.build import load_cell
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
    cache = CoveringCache(loaded.spec.safety.ellipses)
    analysis = _run(lambda: analyze_cell(loaded, cache=cache, nominal=False))
    result = _run(
        lambda: _simulate_with_progress(loaded, gammas, solver, seed, duration, len(plan), cache)
    )
    from isocert.evidence.provenance import provenance

    meta = _meta(ctx, gamma=gammas) | {"provenance": provenance(loaded)}
    # The verdict of THIS run, from its results in memory (never re-read from --out).
    verdict = decide(result.to_json() | meta, analysis.to_json(), strict=strict)

    def write(stage: Path) -> None:
        write_analysis(analysis, stage)
        write_results(result, stage, meta)
        _render(stage, verdict, report=report, pdf=not no_pdf)
        _manifest(stage, str(meta["command"]), loaded)

    _run(lambda: _staged(out, write))
    _print_runs(result.to_json())
    console.print(f"wrote results.json and {len(result.runs)} time series to {escape(str(out))}/")
    _finish(verdict, out, report=report, pdf=not no_pdf, junit=junit, verdict_json=verdict_json)
    raise typer.Exit(verdict.exit_code)


def _check_out(out: Path) -> None:
    """Refuse an --out that cannot be replaced before spending minutes simulating."""
    from isocert.evidence.outputs import check_writable

    check_writable(out)


def _check_args(
    *,
    seed: int | None = None,
    duration: float | None = None,
    out: Path | None = None,
    junit: Path | None = None,
    verdict_json: Path | None = None,
) -> None:
    """Refuse malformed options before any work starts (exit code 2)."""
    _run(lambda: cli_args.seed(seed))
    _run(lambda: cli_args.duration(duration))
    if out is not None:
        _run(lambda: cli_args.output_folder(out))
    _run(lambda: cli_args.output_file(junit, "--junit"))
    _run(lambda: cli_args.output_file(verdict_json, "--json"))


def _meta(ctx: typer.Context, **parsed: Any) -> dict[str, Any]:
    """When and how the results were made (kept out of the library: it is the CLI's).

    The command line is rebuilt from the parsed options, so it is the same however isocert
    was started (console script, python -m, a test runner)."""
    import shlex
    from datetime import UTC, datetime

    words = ["isocert", str(ctx.info_name or "simulate")]
    for name, value in (ctx.params | parsed).items():
        if name == "cell":
            words.insert(2, str(value))
        elif isinstance(value, bool):
            words += [f"--{name.replace('_', '-')}"] if value else []
        elif isinstance(value, list):
            words += [f"--{name}", *(f"{v:g}" if isinstance(v, float) else str(v) for v in value)]
        elif value is not None:
            words += [f"--{name.replace('_', '-')}", str(value)]
    return {
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": shlex.join(words),
    }


def _gammas(values: list[float] | None, extra: list[str]) -> list[float] | None:
    """--gamma 1 15: click takes the first value; the rest arrive as extra arguments."""
    if values is None and not extra:
        return None
    out = list(values or [])
    for word in extra:
        try:
            out.append(float(word))
        except ValueError:
            _error(f"unexpected argument {word!r}; --gamma takes numbers")
            raise typer.Exit(EXIT_USAGE) from None
    return _run(lambda: cli_args.gammas(out))


def _simulate_with_progress(
    cell: Any,
    gammas: list[float] | None,
    solver: str,
    seed: int | None,
    duration: float | None,
    runs: int,
    cache: Any,
) -> Any:
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from isocert.jobs.simulate import simulate_cell

    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed:.0f}/{task.total:.0f} steps"),
        TimeElapsedColumn(),
        console=err_console,
        transient=False,
    ) as bar:
        current: list[Any] = []

        def start(name: str, steps: int) -> None:
            if current:
                bar.update(current[-1], completed=bar.tasks[-1].total)
            current.append(bar.add_task(f"{name} ({len(current) + 1}/{runs})", total=steps))

        def advance(k: int) -> None:
            bar.update(current[-1], completed=k)

        result = simulate_cell(
            cell,
            gammas=gammas,
            solver=solver,
            seed=seed,
            duration_s=duration,
            on_run_start=start,
            progress=advance,
            cache=cache,
        )  # fmt: skip
        if current:
            bar.update(current[-1], completed=bar.tasks[-1].total)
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


@app.command()
def certify(
    ctx: typer.Context,
    cell: CellArg,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Results folder to add certificate.json to (its report and junit.xml are "
            "re-rendered). Default: reports/<cell name>.",
        ),
    ] = None,
    configurations: Annotated[
        int, typer.Option("--configurations", help="Robot states along the nominal task.")
    ] = 40,
    samples: Annotated[
        int, typer.Option("--samples", help="Human states per configuration and pair.")
    ] = 100,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the state sampling.")] = 0,
    human_acceleration: Annotated[
        float,
        typer.Option(
            "--human-acceleration",
            help="ZCBF-only check: the person's acceleration toward the robot, m/s^2.",
        ),
    ] = 0.0,
    human_bound: Annotated[
        str,
        typer.Option(
            "--human-bound",
            help="Closed loop: 'cell' (human.max_speed / max_acceleration) or 'motion' "
            "(the maximum of the cell's own motion).",
        ),
    ] = "cell",
    closed_loop_samples: Annotated[
        int,
        typer.Option(
            "--closed-loop-samples", help="Closed-loop states per configuration and pair."
        ),
    ] = 30,
    criterion: Annotated[
        str,
        typer.Option(
            "--criterion",
            help="Brake run: 'contact' (no contact faster than v_PFL) or 'safe_set' (also "
            "never across the braking curve).",
        ),
    ] = "contact",
) -> None:
    """Closed-loop certificate: the QP where feasible, the fallback brake where not.

    For configurations along the nominal task and human states near and on the real edges of
    S, classifies each state as QP-feasible, brake-certified against every admissible human
    motion, or uncertified; finds the largest certified human speed; keeps the ZCBF-only
    feasibility figures and checks every covering inside S. Exit code 0 if no sampled state
    is uncertified at the human bound, 1 otherwise, 2 on bad input.
    """
    from isocert.errors import CellError
    from isocert.files import atomic_write
    from isocert.jobs.certify import certify as run_certify
    from isocert.jobs.certify_brake import human_bound as make_bound
    from isocert.model.build import load_cell

    _check_args(seed=seed, out=out)
    if criterion not in ("contact", "safe_set"):
        _run(
            lambda: _raise(CellError("--criterion", "", f"{criterion!r}; use contact or safe_set"))
        )
    loaded = _run(lambda: load_cell(cell))
    bound = _run(lambda: make_bound(loaded, human_bound))  # type: ignore[arg-type]
    result = _run(
        lambda: run_certify(
            loaded,
            configurations=configurations,
            samples=samples,
            seed=seed,
            human_acceleration_m_s2=human_acceleration,
            bound=bound,
            closed_loop_samples=closed_loop_samples,
            criterion=criterion,  # type: ignore[arg-type]
        )
    )
    from isocert.evidence.provenance import provenance

    data = result.to_json() | {"provenance": provenance(loaded)}
    out = out or _default_out(cell)
    path = out / "certificate.json"

    def write_own(stage: Path) -> None:
        atomic_write(stage / "certificate.json", json.dumps(data, indent=2, allow_nan=False))

    _run(lambda: _add_to_folder(out, loaded, _command(ctx), write_own))
    colour = "green" if result.passed else "red"
    share = 100.0 * result.fraction_infeasible
    zcbf = (
        f"ZCBF-only: {result.infeasible} sampled states ({share:.1f} %) have no admissible "
        f"qddot for the QP row alone; {result.outside_points} covering boundary samples outside S."
    )
    loop = result.closed_loop
    if loop is None:
        head = zcbf
    else:
        b = loop.bound
        head = (
            f"closed loop: {loop.count('qp_feasible')} of {len(loop.verdicts)} sampled states "
            f"QP-feasible, {loop.count('brake_certified')} brake-certified, {loop.uncertified} "
            f"uncertified, against a person up to {b.max_speed_m_s:.3g} m/s and "
            f"{b.max_acceleration_m_s2:.3g} m/s^2 ({escape(b.source)}). "
        )
        head += _envelope_sentence(loop) + " " + zcbf
    console.print(
        f"[bold {colour}]{'PASS' if result.passed else 'FAIL'}[/]: {escape(head)} "
        f"Details: {escape(str(path))}"
    )
    raise typer.Exit(EXIT_OK if result.passed else EXIT_FAIL)


def _raise(exc: Exception) -> None:
    raise exc


def _envelope_sentence(loop: Any) -> str:
    """'Region arm: certified for human approach speeds up to 1.23 m/s.' per region."""
    parts = []
    for r in loop.regions:
        if r.certified_at_top:
            parts.append(
                f"Region {r.region}: certified for human approach speeds up to at least "
                f"{r.certified_speed_m_s:.2f} m/s (the top of the search)."
            )
        elif not r.certified_at_zero:
            parts.append(
                f"Region {r.region}: not certified even for a person at rest or moving away "
                f"who accelerates at {loop.bound.max_acceleration_m_s2:.3g} m/s^2."
            )
        else:
            parts.append(
                f"Region {r.region}: certified for human approach speeds up to "
                f"{r.certified_speed_m_s:.2f} m/s."
            )
    return " ".join(parts)


@app.command()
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


def _add_to_folder(out: Path, cell: Any, command: str, write_own: Callable[[Path], Any]) -> None:
    """Add a command's files to the results folder ``out`` (created if absent), as a new
    whole set: the folder must be of the same cell; its report and junit.xml are
    re-rendered so that they include the new files."""
    from isocert.evidence.outputs import OutputError, read_manifest, sha256_file, verify
    from isocert.report.render import folder_verdict

    previous = read_manifest(out) if out.is_dir() else None
    if previous is not None:
        verify(out)
        theirs = (previous.get("inputs") or {}).get("cell", {}).get("sha256")
        if theirs is not None and theirs != sha256_file(cell.path):
            raise OutputError(
                f"--out {out}: holds the results of another cell "
                f"({previous['inputs']['cell'].get('path')}); give this cell its own folder"
            )

    def write(stage: Path) -> None:
        write_own(stage)
        if (stage / "results.json").is_file() or (stage / "analysis.json").is_file():
            verdict = folder_verdict(stage)
            has_report = (stage / "report.html").is_file()
            _render(stage, verdict, report=has_report, pdf=(stage / "report.pdf").is_file())
        _manifest(stage, command, cell, previous)

    _staged(out, write, keep=True)


def _print_body_regions(rows: Sequence[dict[str, Any]]) -> None:
    table = Table(title="ISO/TS 15066:2016 Annex A body regions")
    for col in (
        "region",
        "m_h [kg]",
        "k [N/m]",
        "F quasi-static [N]",
        "F transient [N]",
        "E_max transient [J]",
        "E published [J]",
        "sources",
    ):
        wrap = col in ("region", "sources")
        table.add_column(escape(col), justify="left" if wrap else "right", no_wrap=not wrap)
    for r in rows:
        published = r.get("published_e_max_J")
        table.add_row(
            r["key"],
            f"{r['human_mass_kg']:g}",
            f"{r['stiffness_N_per_m']:.0f}",
            f"{r['force_quasi_static_N']:g}",
            f"{r['force_transient_N']:g}" if r["transient_permissible"] else "not permissible",
            f"{r['e_max_J']:.3f}",
            "—" if published is None else f"{published:g}",
            _provenance(r.get("provenance", {})),
        )
    console.print(table)
    console.print("sources: ISO/TS 15066:2016; 2+ = seen in two or more independent sources")


_SHORT = {
    "human_mass_kg": "m_h",
    "stiffness_N_per_m": "k",
    "force_quasi_static_N": "F",
    "published_e_max_J": "E",
}


def _provenance(sources: dict[str, str]) -> str:
    """'m_h, k: A.3 (2+); F: A.2 (1)' from {field: 'ISO/TS 15066:2016 Table A.3 (2+)'}."""
    grouped: dict[str, list[str]] = {}
    for field, text in sources.items():
        grouped.setdefault(text.replace("ISO/TS 15066:2016 Table ", ""), []).append(
            _SHORT.get(field, field)
        )
    return "; ".join(f"{', '.join(names)}: {where}" for where, names in grouped.items())


def _print_cell_limits(limits: Sequence[dict[str, Any]], title: str) -> None:
    """F_p, v_P and the binding limit are shown when some region has a contact area."""
    pressure = any(r.get("pressure") for r in limits)
    cols = ["id", "contact", "F_max [N]", "k [N/m]", "m_h [kg]", "mu [kg]", "v_F [m/s]"]
    cols += ["F_p [N]", "v_P [m/s]", "binds"] if pressure else []
    cols += ["v_PFL [m/s]", "E_max [J]"]
    table = Table(title=escape(title))
    for col in cols:
        left = col in ("id", "contact")
        head = escape(col.replace(" [", "\n["))  # unit on a second line: narrow columns
        table.add_column(head, justify="left" if left else "right", no_wrap=True)
    for r in limits:
        p = r.get("pressure")
        v_p = r.get("v_pfl_pressure_m_s")
        row = [
            r["id"],
            r["contact"],
            f"{r['force_N']:g}",
            f"{r['stiffness_N_per_m']:.0f}",
            f"{r['human_mass_kg']:g}",
            f"{r['reduced_mass_kg']:.4f}",
            f"{r.get('v_pfl_force_m_s', r['v_pfl_m_s']):.4f}",
        ]
        if pressure:
            row += [
                "—" if not p else f"{p['force_N']:.4g}",
                "—" if v_p is None else f"{v_p:.4f}",
                str(r.get("binding", "force")),
            ]
        row += [f"{r['v_pfl_m_s']:.4f}", f"{r['e_max_J']:.4f}"]
        table.add_row(*row)
    console.print(table)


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


@app.command()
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
            help="kinematic (point model, fast) or pybullet (every link's geometric contacts).",
        ),
    ] = "kinematic",
) -> None:
    """Sweep the camera's rate, noise and latency: the ZCBF runs at every gamma per setting.

    Default grid: latency 0/33/66/100/150 ms x rate 30/60/120 Hz x noise 0/2/5 mm. Writes
    sensitivity.json and sensitivity.png/.svg (heat map of worst E/E_max and cycle time) and
    prints the hardest sensing at which the cell still passes. Runs go through the executors
    of `isocert stress` (--executor local|dask, --scheduler). Exit code 0 if every setting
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
    table = Table(title=f"Sensing sensitivity (zcbf, {data['plant']})")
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
    code = {"PASS": EXIT_OK, "FAIL": EXIT_FAIL}.get(result.status, EXIT_INCOMPLETE)
    raise typer.Exit(code)


from isocert.commands.compare_cmd import register as _register_compare  # noqa: E402

_register_compare(app)

# Commands in their own modules (each registers itself with a few lines).
from isocert.commands.motion_cmd import register as _register_motion  # noqa: E402

_register_motion(app)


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


def main() -> None:
    """Console entry point."""
    app()


if __name__ == "__main__":
    main()
