"""Heat maps of ``isocert sensitivity``: worst E/E_max and cycle time per sensing point."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from isocert.files import atomic_write
from isocert.jobs.sensitivity import SensitivityResult


def figure_sensitivity(result: SensitivityResult) -> Figure:
    """One panel per gamma: rows (rate, noise), columns latency; colour worst E/E_max
    (capped at 2; a contact where none is permitted is drawn at the cap and marked),
    text the cycle time in s ('—' not completed), the status, and 'b' where the measured
    prediction bound was violated on some step."""
    gammas = result.gammas
    rows = sorted({(r.point.rate_hz, r.point.noise_std_m) for r in result.runs}, reverse=True)
    cols = sorted({r.point.latency_s for r in result.runs})
    fig, axes = plt.subplots(
        1, len(gammas), figsize=(4.2 * len(gammas) + 1.0, 0.42 * len(rows) + 1.8), squeeze=False
    )
    image = None
    for ax, gamma in zip(axes[0], gammas, strict=True):
        grid = np.full((len(rows), len(cols)), np.nan)
        for r in result.runs:
            if r.gamma != gamma:
                continue
            i = rows.index((r.point.rate_hz, r.point.noise_std_m))
            j = cols.index(r.point.latency_s)
            grid[i, j] = 2.0 if r.worst_energy_ratio is None else min(r.worst_energy_ratio, 2.0)
            cycle = "—" if r.cycle_time_s is None else f"{r.cycle_time_s:.1f}"
            mark = {"PASS": "", "FAIL": "✗", "INCOMPLETE": "?"}.get(r.status, "?")
            if r.bound_violations:  # the true position left the widened sphere
                mark += "b"
            ax.text(j, i, f"{cycle}{mark}", ha="center", va="center", fontsize=7)
        image = ax.imshow(grid, cmap="RdYlGn_r", vmin=0.0, vmax=2.0, aspect="auto")
        ax.set_xticks(range(len(cols)), [f"{1000 * c:g}" for c in cols])
        ax.set_yticks(range(len(rows)), [f"{r:g} Hz, {1000 * n:g} mm" for r, n in rows])
        ax.set_xlabel("latency [ms]")
        ax.set_title(f"gamma {gamma:g} 1/s")
    if image is not None:
        fig.colorbar(image, ax=axes[0].tolist(), label="worst E / E_max (capped at 2)")
    fig.suptitle(
        f"Sensing sensitivity ({result.plant}): text = cycle time [s]; ✗ FAIL, ? INCOMPLETE, "
        "b the true position left the prediction bound",
        fontsize=9,
    )
    return fig


def write_sensitivity_figure(result: SensitivityResult, folder: Path) -> list[Path]:
    """sensitivity.png and sensitivity.svg in ``folder``."""
    import io

    fig = figure_sensitivity(result)
    out = []
    for ext in ("png", "svg"):
        buf = io.BytesIO()
        fig.savefig(buf, format=ext, dpi=120, bbox_inches="tight")
        out.append(atomic_write(folder / f"sensitivity.{ext}", buf.getvalue()))
    plt.close(fig)
    return out
