"""Formatting for the report: every number with its unit, figures as PNG data URIs."""

from __future__ import annotations

import base64
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from isocert.results.folder import FolderData

#: A table cell: one unbreakable "number unit" text, or several, breakable between them.
Cell = str | tuple[str, ...]


def num(x: Any, unit: str = "", digits: int = 4) -> str:
    """``x`` to ``digits`` significant digits with its unit; '—' for None."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        s = str(x)
    else:
        v = float(x)
        if not math.isfinite(v):
            s = str(v)
        elif abs(v) >= 10**digits:
            s = f"{v:.0f}"
        elif v != 0.0 and abs(v) < 1e-3:
            s = f"{v:.{digits - 1}e}"
        else:
            s = f"{v:.{digits}g}"
    return f"{s}\u00a0{unit}" if unit else s  # never break a number from its unit


def data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def file_uri(path: Path) -> str | None:
    return data_uri(path.read_bytes()) if path.is_file() else None


def joint_list(values: Sequence[float], unit: str) -> str:
    if values and all(v == values[0] for v in values):
        return f"{num(values[0], unit)} for all {len(values)} joints"
    return ", ".join(num(v) for v in values) + f" {unit}"


def figure_entry(fig: Any, caption: str) -> dict[str, str]:
    """A figure of the report: its PNG as a data URI and its caption."""
    from isocert.report.figures_runs import png_bytes

    return {"uri": data_uri(png_bytes(fig)), "caption": caption}


def cell_path(data: FolderData) -> str:
    return data.cell_path
