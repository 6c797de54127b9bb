"""The picture of ``isocert motion --cell``: a take's segment paths over the robot base,
its reach and the task path, top (x-y) and side (x-z) views, closest approaches marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from isocert.files import atomic_write
from isocert.human.summary import TakeSummary
from isocert.jobs.motion_view import CellView

MAX_SEGMENTS_DRAWN = 12
"""Segments drawn: those mapped to regions, then the closest to the path (a C3D take may
have 60 markers)."""


def write_motion_figure(summary: TakeSummary, view: CellView, path: Path) -> Path:
    """Draw the figure to ``path`` (.png or .svg), written atomically; returns ``path``."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [s.name for s in summary.segments]
    order = [a.segment for a in view.approaches] or names
    mapped_first = [a.segment for a in view.approaches if a.regions]
    drawn = (mapped_first + [n for n in order if n not in mapped_first])[:MAX_SEGMENTS_DRAWN]
    motion = summary.motion
    frames = np.linspace(motion.take_start_s, motion.take_end_s, min(summary.frames, 2000))
    local = summary.motion.spline(frames).reshape(len(frames), len(names), 3)
    world = summary.placement.position(local)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5))
    views = (("top view", 0, 1, "y [m]"), ("side view", 0, 2, "z [m]"))
    closest = {a.segment: a for a in view.approaches}
    for ax, (title, i, j, ylabel) in zip(axes, views, strict=True):
        angle = np.linspace(0.0, 2.0 * np.pi, 200)
        ax.plot(
            view.base[i] + view.reach_m * np.cos(angle),
            view.base[j] + view.reach_m * np.sin(angle),
            color="0.6",
            ls=":",
            label=f"reach {view.reach_m:.2f} m",
        )
        ax.plot(view.base[i], view.base[j], "ks", ms=9, label="robot base")
        if len(view.path):
            ax.plot(
                view.path[:, i], view.path[:, j], "k-", marker="o", ms=2, lw=2.5, label="task path"
            )
        mapped = [a.segment for a in view.approaches if a.regions]
        marked = set(mapped or [a.segment for a in view.approaches[:3]])
        for name in drawn:
            k = names.index(name)
            a = closest.get(name)
            label = f"{name} ({', '.join(a.regions)})" if a is not None and a.regions else name
            width = 1.8 if a is not None and a.regions else 0.8
            (line,) = ax.plot(world[:, k, i], world[:, k, j], lw=width, label=label)
            if a is not None and name in marked:
                ax.plot(
                    [a.segment_point[i], a.path_point[i]],
                    [a.segment_point[j], a.path_point[j]],
                    ls="--",
                    color=line.get_color(),
                )
                ax.annotate(
                    f"{a.distance_m:.3f} m",
                    (a.segment_point[i], a.segment_point[j]),
                    fontsize=7,
                    color=line.get_color(),
                )
        ax.set_title(title)
        ax.set_xlabel("x [m]")
        ax.set_ylabel(ylabel)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    placed = "placed as in the cell" if view.placed_by_cell else "as recorded (no placement)"
    fig.suptitle(f"{Path(summary.source.split(' (')[0]).name}: {placed}; dashed: closest approach")
    fig.tight_layout()
    buffer = io.BytesIO()
    svg = path.suffix.lower() == ".svg"
    fig.savefig(buffer, format="svg" if svg else "png", dpi=120)
    plt.close(fig)
    return atomic_write(path, buffer.getvalue())
