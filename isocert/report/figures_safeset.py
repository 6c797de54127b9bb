"""Figures of the safe set and its covering: the paper's Figs. 1, 3 and 4, as PNG and SVG.

Each function takes the SI safe set and covering of one pair and a folder, writes
``<stem>.png`` and ``<stem>.svg`` there and returns both paths. Only ``Figure`` objects are
used (no pyplot state); matplotlib is imported lazily with the Agg backend.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from isocert.safety.covering import Covering, barrier, coverage, outside_points
from isocert.safety.safeset import SafeSetParams, braking_bound

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

YELLOW = "#f7e15c"
COLORS = {"pfl": "#c2189b", "curve": "#1f4fd1", "cap": "#d62728", "edge": "#555555"}


def _figure(size: tuple[float, float]) -> Figure:
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:  # never switch a backend someone else uses
        matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return Figure(figsize=size, dpi=110, layout="constrained")


def _save(fig: Figure, folder: Path, stem: str) -> tuple[Path, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    png, svg = folder / f"{stem}.png", folder / f"{stem}.svg"
    fig.savefig(png)
    fig.savefig(svg)
    return png, svg


def _describe(p: SafeSetParams) -> str:
    extra = f", v* = {p.v_star:.3g} m/s" if p.v_star else ""
    kind = f", extended (v_h,max = {p.v_h_max:.3g} m/s)" if p.kind == "extended" else ""
    clipped = " [a_max clipped]" if p.a_max_clipped else ""
    head = f"v_PFL = {p.v_pfl:.3g} m/s, v_max = {p.v_max:.3g} m/s, a_max = {p.a_max:.3g} m/s²"
    tail = f"braking: {p.braking}{extra}{kind}"
    sep = "\n" if len(head) + len(clipped) + len(tail) > 90 else ", "
    return f"{head}{clipped}{sep}{tail}"


def _curve(d: np.ndarray, p: SafeSetParams) -> np.ndarray:
    if p.braking == "paper":
        c: np.ndarray = p.v_star + np.sqrt(2.0 * p.a_max * d)
    else:
        c = np.sqrt(p.v_star**2 + 2.0 * p.a_max * d)
    return c


def _draw_set(ax: Axes, p: SafeSetParams, d_hi: float, v_lo: float, *, bounds: bool) -> None:
    """Yellow S, its real lower edge, the artificial edges and (optionally) the three bounds."""
    d = np.linspace(0.0, p.d_max, 800)
    lower = -braking_bound(d, p)
    ax.fill_between(d, lower, p.v_up, color=YELLOW, alpha=0.85, lw=0, label="safe set S")
    ax.plot([p.d_max, p.d_max], [-float(braking_bound(p.d_max, p)), p.v_up], color=COLORS["edge"],
            ls="--", lw=1.0, label="artificial edges d_max, v_up")  # fmt: skip
    ax.plot([0.0, p.d_max], [p.v_up, p.v_up], color=COLORS["edge"], ls="--", lw=1.0)
    if bounds:
        dd = np.linspace(0.0, d_hi, 800)
        ax.plot(dd, np.full_like(dd, -p.v_pfl), color=COLORS["pfl"], lw=2.6, alpha=0.75,
                label=f"v = -v_PFL = {-p.v_pfl:.3g} m/s")  # fmt: skip
        c = _curve(dd, p)
        keep = c <= -v_lo
        ax.plot(dd[keep], -c[keep], color=COLORS["curve"], lw=2.6, alpha=0.75,
                label="braking curve v = -c(d) at a_max")  # fmt: skip
        ax.plot(dd, np.full_like(dd, -p.v_cap), color=COLORS["cap"], lw=2.6, alpha=0.75,
                label=f"v = -v_cap = {-p.v_cap:.3g} m/s")  # fmt: skip
    ax.plot(d, lower, color="k", lw=1.2, label="real edges v = -B(d), d = 0")
    ax.plot([0.0, 0.0], [-p.v_pfl, p.v_up], color="k", lw=1.2)
    ax.axhline(0.0, color="k", lw=0.5, alpha=0.5)
    ax.set_xlabel("distance d [m]")
    ax.set_ylabel("relative velocity v_rel [m/s]")
    ax.set_xlim(-0.02 * d_hi, d_hi)


def figure_safe_set(p: SafeSetParams, cov: Covering, folder: Path) -> tuple[Path, Path]:
    """Paper Fig. 1: the safe set with its bounds v_PFL, the braking curve and v_cap."""
    del cov  # same signature as the other figures; Fig. 1 shows the set alone
    fig = _figure((9.5, 4.8))
    ax = fig.add_subplot()
    w = p.v_norm
    v_lo = -1.15 * max(p.v_cap, p.v_pfl)
    _draw_set(ax, p, 1.08 * p.d_max, v_lo, bounds=True)
    ax.set_ylim(v_lo, p.v_up + 0.08 * w)
    ax.set_title(f"Safe operating region S (paper Fig. 1)\n{_describe(p)}", fontsize=9.5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    return _save(fig, folder, "fig1_safe_set")


def _ellipses(ax: Axes, cov: Covering, **kw: Any) -> None:
    from matplotlib.patches import Ellipse

    for D, V, a, b in zip(cov.D, cov.V, cov.a, cov.b, strict=True):
        ax.add_patch(Ellipse((D, V), 2 * a, 2 * b, fill=False, **kw))


def figure_covering(p: SafeSetParams, cov: Covering, folder: Path) -> tuple[Path, Path]:
    """Paper Fig. 3: the ellipse covering over S, and a zoom on the band next to the person."""
    fig = _figure((11.0, 5.0))
    ax, zoom = fig.subplots(1, 2, width_ratios=(1.7, 1.0))
    d_hi = max(float(np.max(cov.D + cov.a)), p.d_max) * 1.03
    v_hi = max(float(np.max(cov.V + cov.b)), p.v_up) * 1.03
    v_lo = -1.1 * max(p.v_cap, p.v_pfl)
    for axis, right in ((ax, d_hi), (zoom, 0.12 * p.d_max)):
        _draw_set(axis, p, right, v_lo, bounds=False)
        _ellipses(axis, cov, color=COLORS["curve"], lw=0.6, alpha=0.8)
    ax.set_ylim(v_lo, v_hi)
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    ax.set_title("whole covering (ellipses may overhang the artificial edges)", fontsize=9)
    # Next to the person the active band is thin: d_q = v_PFL^2 / (2 a_max) for v* = 0.
    zv = float(braking_bound(0.12 * p.d_max, p))
    zoom.set_ylim(-1.15 * zv, 0.6 * zv + 0.05 * p.v_up)
    zoom.set_title("zoom near contact", fontsize=9)
    fig.suptitle(
        f"Ellipse covering of S, n = {cov.n}: coverage {100 * coverage(cov, p):.2f} %, "
        f"{outside_points(cov, p)} boundary samples outside the real edges (paper Fig. 3)"
        f"\n{_describe(p)}",
        fontsize=9.5,
    )
    return _save(fig, folder, "fig3_covering")


def figure_barrier(p: SafeSetParams, cov: Covering, folder: Path) -> tuple[Path, Path]:
    """Paper Fig. 4: the barrier h(d, v_rel) = sum of the ellipses' paraboloids, in 3D."""
    fig = _figure((8.0, 6.0))
    ax = fig.add_subplot(projection="3d")
    d = np.linspace(0.0, 1.15 * p.d_max, 180)
    v = np.linspace(-1.1 * max(p.v_cap, p.v_pfl), 1.1 * p.v_up, 160)
    dd, vv = np.meshgrid(d, v)
    h = barrier(cov, dd, vv)
    ax.plot_surface(dd, vv, h, cmap="viridis", rstride=2, cstride=2, lw=0, antialiased=True,
                    alpha=0.9)  # fmt: skip
    edge_d = np.linspace(0.0, 1.15 * p.d_max, 400)
    lift = 0.01 * float(h.max())  # keep the h = 0 edge visible above the flat surface
    ax.plot(edge_d, -braking_bound(edge_d, p), lift, color=COLORS["cap"], lw=2.0, zorder=10,
            label="real edge v = -B(d), where h = 0")  # fmt: skip
    ax.set_xlabel("distance d [m]")
    ax.set_ylabel("v_rel [m/s]")
    ax.set_zlabel("h [-]")
    ax.view_init(elev=32, azim=-55)
    ax.set_title(
        f"Barrier h = Σ max(0, 1 - ((d-D_i)/a_i)² - ((v-V_i)/b_i)²), n = {cov.n} (paper Fig. 4)"
        f"\n{_describe(p)}",
        fontsize=9,
    )
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, folder, "fig4_barrier")


def write_safeset_figures(
    p: SafeSetParams, cov: Covering, folder: Path
) -> dict[str, tuple[Path, Path]]:
    """All three figures; returns {"fig1": (png, svg), "fig3": ..., "fig4": ...}."""
    return {
        "fig1": figure_safe_set(p, cov, folder),
        "fig3": figure_covering(p, cov, folder),
        "fig4": figure_barrier(p, cov, folder),
    }
