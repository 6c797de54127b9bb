"""``isocert certify``: the closed-loop certificate (QP where feasible, the fallback brake
where not). A thin layer over :func:`isocert.jobs.certify.certify`; registered in
:mod:`isocert.cli`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape

from isocert.commands.common import (
    EXIT_FAIL,
    EXIT_OK,
    CellArg,
    _add_to_folder,
    _check_args,
    _command,
    _default_out,
    _raise,
    _run,
    console,
    err_console,
)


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
    # The certificate reports no progress (minutes on a large cell): a terminal at least
    # shows that it runs, and for how long (nothing is printed when stderr is not a terminal).
    working = (
        f"certify: {configurations} robot configurations, {samples} + {closed_loop_samples} "
        "human states per configuration and pair"
    )
    with err_console.status(escape(working)):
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
