"""``isocert motion`` (what is in a recorded take, and where it goes in a cell) and
``isocert place`` (put a take in a cell so that a segment meets the task path).

A thin typer layer over :func:`isocert.human.summary.summarize`,
:func:`isocert.jobs.motion_view.take_in_cell` and :func:`isocert.jobs.place.place_segment`;
registered in ``cli.py`` by :func:`register`.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

from isocert.commands.common import EXIT_USAGE, _error, console
from isocert.errors import IsocertError


def _fail(exc: IsocertError) -> typer.Exit:
    """``error: <message>`` as every command prints it (one line, control characters
    escaped), and exit code 2."""
    _error(str(exc))
    return typer.Exit(EXIT_USAGE)


def _num(x: float | None, fmt: str = ".3f", unit: str = "") -> str:
    return "-" if x is None else f"{x:{fmt}}{unit}"


def _print_summary(data: dict[str, Any], cell: dict[str, Any] | None) -> None:
    out = console
    out.print(escape(f"{data['source']}"), highlight=False)
    out.print(escape(f"conventions: {data['conventions']}; unit {data['unit']}"), highlight=False)
    out.print(
        f"{data['frames']} frames at {data['rate_hz']:g} Hz, {data['duration_s']:.2f} s; "
        f"skeleton height {_num(data['skeleton_height_m'], '.2f', ' m')}, marker spread "
        f"{_num(data['marker_spread_m'], '.2f', ' m')}; {data['gaps_total']} gaps, longest "
        f"{data['longest_gap_s']:.2f} s",
        highlight=False,
    )
    proc = data["processing"]
    out.print(
        escape(f"processing: {proc['gap_fill']}; smoothing spline {proc['smoothing_hz']:g} Hz; "
               f"placement: {proc['placement']}"),
        highlight=False,
    )  # fmt: skip
    table = Table(title="segments (speeds smoothed, after placement)")
    for col in ("segment", "tracked", "gaps", "longest gap", "peak", "p99", "path"):
        table.add_column(col, justify="left" if col == "segment" else "right")
    for s in data["segments"]:
        table.add_row(
            escape(s["name"]),
            str(s["tracked_frames"]),
            str(s["gaps"]),
            f"{s['longest_gap_s']:.2f} s",
            f"{s['peak_mps']:.2f} m/s",
            f"{s['p99_mps']:.2f} m/s",
            f"{s['path_length_m']:.2f} m",
        )
    out.print(table)
    if data["never_tracked"]:
        out.print(escape(f"never tracked: {', '.join(data['never_tracked'])}"), highlight=False)
    for w in data["plausibility"]["warnings"]:
        out.print(f"[yellow]warning:[/] {escape(w)}", highlight=False)
    if cell is None:
        return
    out.print(
        escape(
            f"cell {cell['cell']}: robot base {cell['robot_base_m']} m, reach "
            f"{cell['reach_m']:.2f} m; take "
            + ("placed as in the cell" if cell["placed_by_cell"] else "shown as recorded")
        ),
        highlight=False,
    )
    near = Table(title="closest approach to the task path")
    for col in ("segment", "regions", "distance", "take time", "run time"):
        near.add_column(col, justify="left" if col in ("segment", "regions") else "right")
    for a in cell["closest_approach"]:
        near.add_row(
            escape(a["segment"]),
            escape(", ".join(a["regions"])),
            f"{a['distance_m']:.3f} m",
            f"{a['take_time_s']:.2f} s",
            _num(a["run_time_s"], ".2f", " s"),
        )
    out.print(near)


def motion(
    file: Annotated[Path, typer.Argument(help="Motion file: .csv (Vicon export), .bvh or .c3d.")],
    cell: Annotated[
        Path | None,
        typer.Option(
            "--cell", help="Show the take in this cell (its placement if it plays this file)."
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print strict JSON.")] = False,
    figure: Annotated[
        Path | None,
        typer.Option(
            "--figure",
            help="Picture path with --cell (.png/.svg); default "
            "motion_<file stem>.png in the current folder.",
        ),
    ] = None,
    unit: Annotated[
        str | None,
        typer.Option("--unit", help="Length unit m|cm|mm (BVH default cm; C3D: POINT:UNITS)."),
    ] = None,
    up_axis: Annotated[
        str, typer.Option("--up-axis", help="BVH vertical axis: y (default, turned Z up) or z.")
    ] = "y",
    euler: Annotated[
        str, typer.Option("--euler", help="BVH rotations: intrinsic (standard) or extrinsic.")
    ] = "intrinsic",
    rotation_order: Annotated[
        str | None, typer.Option("--rotation-order", help="BVH angle order override, e.g. ZXY.")
    ] = None,
) -> None:
    """What is in a recorded take: segments, rate, gaps, speeds, size, conventions; with
    --cell, its closest approach to the task path and a top/side picture."""
    from isocert.errors import CellError

    try:
        if unit not in (None, "m", "cm", "mm"):
            raise CellError("--unit", "", "m, cm or mm")
        if up_axis not in ("y", "z"):
            raise CellError("--up-axis", "", "y or z")
        if euler not in ("intrinsic", "extrinsic"):
            raise CellError("--euler", "", "intrinsic or extrinsic")
        options: dict[str, Any] = {
            "unit": unit,
            "up_axis": up_axis,
            "euler": euler,
            "rotation_order": rotation_order,
        }
        view_data: dict[str, Any] | None = None
        if cell is None:
            from isocert.human.summary import summarize_file

            summary = summarize_file(file, **options)
        else:
            from isocert.jobs.motion_view import take_in_cell
            from isocert.report.motion_figure import write_motion_figure

            summary, view = take_in_cell(file, cell, **options)
            view_data = view.to_dict()
            target = figure or Path(f"motion_{file.stem}.png")
            written = write_motion_figure(summary, view, target)
            view_data["figure"] = str(written)
    except IsocertError as exc:
        raise _fail(exc) from None
    data = summary.to_dict()
    if as_json:
        if view_data is not None:
            data["cell"] = view_data
        sys.stdout.write(json.dumps(data, indent=2, allow_nan=False) + "\n")
        return
    _print_summary(data, view_data)
    if view_data is not None:
        console.print(escape(f"figure: {view_data['figure']}"), highlight=False)


def place(
    cell: Annotated[Path, typer.Argument(help="Cell file with a recorded take.")],
    segment: Annotated[
        str, typer.Option("--segment", help="Take segment (or region id) to bring to the path.")
    ],
    target_distance: Annotated[
        float,
        typer.Option("--target-distance", help="Closest approach to reach, m (nominal path)."),
    ] = 0.05,
    as_json: Annotated[bool, typer.Option("--json", help="Print strict JSON.")] = False,
) -> None:
    """Search yaw, offset and start_at so that SEGMENT crosses the task path while the task
    point is there; print the placement block to paste under human.motion."""
    import yaml

    from isocert.jobs.place import place_segment

    try:
        result = place_segment(cell, segment, target_distance)
    except IsocertError as exc:
        raise _fail(exc) from None
    data = result.to_dict()
    if as_json:
        sys.stdout.write(json.dumps(data, indent=2, allow_nan=False) + "\n")
    else:
        search = data["search"]
        lines = [
            f"# isocert place {cell} --segment {segment} --target-distance {target_distance:g}",
            f"# {result.segment} ({', '.join(result.regions) or 'no region'}) meets the task "
            f"point at run time {result.closest_at_s:.2f} s: closest approach "
            f"{result.closest_m:.3f} m (nominal path, centres; target {target_distance:g} m)",
            f"# rest of the person >= {result.body_clearance_m:.2f} m from the robot base; "
            f"floor moved {result.lift_m:.3f} m; {search['kept']} of {search['candidates']} "
            "grid points kept",
        ]
        block = yaml.safe_dump({"placement": result.block()}, default_flow_style=None)
        sys.stdout.write("\n".join(lines) + "\n" + block)
    if not data["meets_target"]:
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add ``isocert motion`` and ``isocert place`` to ``app``."""
    app.command(name="motion")(motion)
    app.command(name="place")(place)
