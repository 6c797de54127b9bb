"""Figures of one simulated run: the paper's Figs. 5, 6, 7, a (d, v_rel) phase portrait and
the approach energy against E_max.

Input is one run's ``timeseries.csv`` as a :class:`RunSeries` (SI units). Each ``figure_*``
returns a matplotlib ``Figure`` (no pyplot state, Agg backend, sized for an A4 text width of
about 17 cm); :func:`png_bytes` serialises it deterministically (Agg rasterises the same
figure to the same pixels; no software or date metadata). PNG rather than SVG: WeasyPrint
draws PNG exactly as the browser does, and the time series stay small.
"""

from __future__ import annotations

import io
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from isocert.safety.safeset import braking_bound, make_safe_set, safe_set_state

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Width of every figure [in]: the A4 text width (210 mm - 2 x 20 mm margins).
WIDTH_IN = 6.7
COLORS = {
    "nominal": "#1f4fd1",
    "executed": "#1f4fd1",
    "reference": "#7f7f7f",
    "human": "#d62728",
    "d": "#d62728",
    "v_rel": "#2ca02c",
    "v_pfl": "#000000",
    "v_max": "#c2189b",
    "active": "#f7e15c",
    "contact": "#d62728",
    "inside": "#1f4fd1",
    "outside": "#d62728",
}


def _steps(n: int) -> str:
    """'1 step', '2 steps' (legend counts)."""
    return f"{n} step" if n == 1 else f"{n} steps"


def _frozen(a: np.ndarray) -> FloatArray:
    out = np.ascontiguousarray(a, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class PairSeries:
    """One pair's columns, each (T,): d [m], v_rel [m/s], h [-], v_pfl_m_s, v_max_m_s [m/s]
    (CSV columns ``<pair>.v_pfl``, ``.v_max``), a_max_m_s2 [m/s^2] (``.a_max``), active
    (the controller's flag)."""

    name: str
    d: FloatArray
    v_rel: FloatArray
    h: FloatArray
    v_pfl_m_s: FloatArray
    v_max_m_s: FloatArray
    a_max_m_s2: FloatArray
    active: BoolArray


@dataclass(frozen=True)
class RunSeries:
    """One run's time series: t (T,) s; x_e, x_ref, x_nom (T, 3) m; per-pair columns;
    ``human`` region id -> (T, 3) m, empty when the CSV has no ``human.<region>.x`` columns."""

    name: str
    t: FloatArray
    x_e: FloatArray
    x_ref: FloatArray
    x_nom: FloatArray
    pairs: tuple[PairSeries, ...]
    human: Mapping[str, FloatArray]


def series_from_table(
    name: str, header: Sequence[str], table: np.ndarray, pairs: Sequence[str]
) -> RunSeries:
    """Build a :class:`RunSeries` from the CSV header and its (T, C) numeric table.

    Raises:
        KeyError: a required column is missing (the caller turns it into a ReportError).
    """
    col = {h: i for i, h in enumerate(header)}

    def c(key: str) -> FloatArray:
        return _frozen(table[:, col[key]])

    def xyz(prefix: str) -> FloatArray:
        return _frozen(np.stack([table[:, col[f"{prefix}.{a}"]] for a in "xyz"], axis=1))

    per_pair = []
    for p in pairs:
        act = table[:, col[f"{p}.active"]] > 0.5
        act.setflags(write=False)
        per_pair.append(
            PairSeries(
                p,
                c(f"{p}.d"),
                c(f"{p}.v_rel"),
                c(f"{p}.h"),
                c(f"{p}.v_pfl"),
                c(f"{p}.v_max"),
                c(f"{p}.a_max"),
                act,
            )
        )
    regions = sorted(
        {h.split(".")[1] for h in header if h.startswith("human.") and h.endswith(".x")}
    )
    human = {r: xyz(f"human.{r}") for r in regions if all(f"human.{r}.{a}" in col for a in "yz")}
    return RunSeries(name, c("t"), xyz("x_e"), xyz("x_ref"), xyz("x_nom"), tuple(per_pair), human)


# ---------------------------------------------------------------------------------------------
# Phase states: which (d, v_rel) were in S, with the bounds of their own step


@dataclass(frozen=True)
class PhaseStates:
    """States of one pair at the steps where it was within d_max of its own safe set.

    d, v_rel (N,) [m], [m/s]; bound (N,) B(max(d, 0)) [m/s] at that step's v_max, a_max;
    inside (N,) v_rel >= -bound; d_max (N,) [m]; the parameters of the loosest and the
    tightest safe set met (for drawing the band of boundaries).
    """

    d: FloatArray
    v_rel: FloatArray
    bound: FloatArray
    inside: BoolArray
    steps: NDArray[np.int64]
    loose: tuple[float, float]  # (v_max [m/s], a_max [m/s^2]) with the largest B
    tight: tuple[float, float]  # ... with the smallest B


def phase_states(pair: PairSeries, safety: Mapping[str, Any]) -> PhaseStates:
    """The pair's active states and whether each was inside S (as ``isocert.evidence.checks`` does).

    ``safety`` is ``settings.safety`` of results.json (braking, v_star, set, v_h_max,
    v_up, d_max). A step counts when d <= d_max of the safe set built from that step's
    v_max and a_max; for d <= 0 the edge condition is v_rel >= -v_PFL (B(0)).
    """
    sets = [
        make_safe_set(
            float(pair.v_pfl_m_s[k]),
            float(pair.v_max_m_s[k]),
            float(pair.a_max_m_s2[k]),
            braking=safety["braking"],
            v_star=float(safety["v_star"]),
            kind=safety["set"],
            v_h_max=float(safety["v_h_max"]),
            v_up=safety["v_up"],
            d_max=safety["d_max"],
        )
        for k in range(len(pair.d))
    ]
    state = safe_set_state(pair.d, pair.v_rel, sets)
    bound = state.bound_m_s
    steps = np.flatnonzero(state.active)
    inside = state.inside[steps]
    inside.setflags(write=False)
    steps.setflags(write=False)
    if steps.size:
        vm, am = pair.v_max_m_s[steps], pair.a_max_m_s2[steps]
        loose = (float(vm.max()), float(am.max()))
        tight = (float(vm.min()), float(am.min()))
    else:
        loose = tight = (0.0, 0.0)
    return PhaseStates(
        _frozen(pair.d[steps]),
        _frozen(pair.v_rel[steps]),
        _frozen(bound[steps]),
        inside,
        steps,
        loose,
        tight,
    )


# ---------------------------------------------------------------------------------------------
# Figures


def _figure(height_in: float, *, width_in: float = WIDTH_IN) -> Figure:
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:  # never switch a backend someone else uses
        matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return Figure(figsize=(width_in, height_in), dpi=150, layout="constrained")


def _spans(ax: Axes, t: FloatArray, mask: BoolArray, color: str, label: str) -> None:
    """Shade the time intervals where ``mask`` holds (one legend entry)."""
    if not mask.any():
        return
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    for i, (a, b) in enumerate(zip(starts, stops, strict=True)):
        ax.axvspan(
            float(t[a]),
            float(t[b - 1]) + dt,
            color=color,
            alpha=0.45,
            lw=0,
            label=label if i == 0 else None,
        )


def _any_active(series: RunSeries) -> BoolArray:
    out = np.zeros(len(series.t), dtype=bool)
    for p in series.pairs:
        out |= p.active
    return out


def figure_paths_3d(series: RunSeries) -> Figure:
    """Paper Fig. 5: nominal (solid) and executed (dashed) task-point paths, and the human's;
    in 3D and seen from above (x-y)."""
    fig = _figure(3.5)
    grid = fig.add_gridspec(1, 2, width_ratios=(1.0, 1.25))
    top = fig.add_subplot(grid[0, 0])
    ax = fig.add_subplot(grid[0, 1], projection="3d")
    nom, exe = series.x_nom, series.x_e
    pts = [nom, exe]
    for a, dims in ((ax, slice(0, 3)), (top, slice(0, 2))):
        a.plot(*nom[:, dims].T, color=COLORS["nominal"], lw=1.6, label="nominal path")
        a.plot(*exe[:, dims].T, color=COLORS["executed"], lw=1.2, ls="--", label="executed path")
        for region, path in series.human.items():
            a.plot(
                *path[:, dims].T, color=COLORS["human"], lw=1.2, ls="--", label=f"human {region}"
            )
        a.plot(*exe[0, dims], "ko", ms=4, label="start")
        a.plot(*exe[-1, dims], "ks", ms=4, mfc="none", label="end")
    pts += list(series.human.values())
    span = np.maximum(np.ptp(np.vstack(pts), axis=0), 0.02)
    ax.set_box_aspect(tuple(float(s) for s in span / span.max()), zoom=1.1)
    for label, set_label in (("x", ax.set_xlabel), ("y", ax.set_ylabel), ("z", ax.set_zlabel)):
        set_label(f"{label} [m]", fontsize=7, labelpad=-1)
    ax.tick_params(labelsize=6, pad=0)
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(nbins=3))
    flat = span / span.max() < 0.3  # a flat axis would pile its tick labels up: one tick
    allp = np.vstack(pts)
    for i, setter in enumerate((ax.set_xticks, ax.set_yticks, ax.set_zticks)):
        if flat[i]:
            mid = float(0.5 * (allp[:, i].min() + allp[:, i].max()))
            setter([mid], [f"{mid:.3f}"])
    ax.view_init(elev=28, azim=-60)
    ax.set_title("3D", fontsize=8)
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x [m]", fontsize=8)
    top.set_ylabel("y [m]", fontsize=8)
    top.tick_params(labelsize=7)
    top.grid(alpha=0.3)
    top.set_title("seen from above", fontsize=8)
    top.legend(loc="best", fontsize=7)
    note = "" if series.human else " (human path not recorded in timeseries.csv)"
    fig.suptitle(f"{series.name}: task-point paths (paper Fig. 5){note}", fontsize=9)
    return fig


def figure_positions(series: RunSeries) -> Figure:
    """Paper Fig. 6: Cartesian x, y, z of the task point against the nominal, over time."""
    fig = _figure(4.4)
    axes = fig.subplots(3, 1, sharex=True)
    active = _any_active(series)
    show_ref = bool(np.max(np.abs(series.x_ref - series.x_nom)) > 1e-3)
    for i, (ax, axis) in enumerate(zip(axes, "xyz", strict=True)):
        _spans(ax, series.t, active, COLORS["active"], "a pair active (person near)")
        ax.plot(series.t, series.x_nom[:, i], color="k", ls="--", lw=1.0, label="nominal")
        if show_ref:
            ax.plot(
                series.t,
                series.x_ref[:, i],
                color=COLORS["reference"],
                ls=":",
                lw=1.0,
                label="run's own reference (time-scaled or paused)",
            )
        ax.plot(series.t, series.x_e[:, i], color=COLORS["executed"], lw=1.2, label="executed")
        ax.set_ylabel(f"{axis} [m]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time t [s]", fontsize=8)
    axes[0].legend(
        loc="lower left",
        bbox_to_anchor=(0.0, 1.0),
        ncol=2 if show_ref else 3,
        fontsize=7,
        frameon=False,
    )
    fig.suptitle(f"{series.name}: task-point position (paper Fig. 6)", fontsize=9)
    return fig


def figure_distance_velocity(series: RunSeries, pair: PairSeries) -> Figure:
    """Paper Fig. 7: d, v_rel, the PFL bound -v_PFL and -v_max over time, for one pair."""
    fig = _figure(3.6)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(1.0, 1.3))
    t = series.t
    contact = pair.d <= 0.0
    for ax in (top, bottom):
        _spans(ax, t, pair.active, COLORS["active"], "pair active")
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    top.plot(t, pair.d, color=COLORS["d"], lw=1.2, label="distance d")
    if contact.any():
        top.plot(
            t[contact],
            np.zeros(int(contact.sum())),
            "|",
            color="k",
            ms=7,
            label=f"contact, d <= 0 ({_steps(int(contact.sum()))})",
        )
    top.axhline(0.0, color="k", lw=0.6)
    top.set_ylabel("d [m]", fontsize=8)
    bottom.plot(t, pair.v_rel, color=COLORS["v_rel"], lw=1.1, label="v_rel")
    bottom.plot(t, -pair.v_pfl_m_s, color=COLORS["v_pfl"], ls=":", lw=1.3, label="-v_PFL")
    bottom.plot(t, -pair.v_max_m_s, color=COLORS["v_max"], ls="--", lw=1.1, label="-v_max")
    bottom.axhline(0.0, color="k", lw=0.6)
    bottom.set_ylabel("velocity [m/s]", fontsize=8)
    bottom.set_xlabel("time t [s]", fontsize=8)
    for ax in (top, bottom):
        ax.legend(
            loc="lower left",
            bbox_to_anchor=(0.0, 1.0),
            ncol=4,
            fontsize=7,
            frameon=False,
            borderaxespad=0.1,
        )
    fig.suptitle(
        f"{series.name}, pair {pair.name}: distance and relative velocity (paper Fig. 7)",
        fontsize=9,
    )
    return fig


def _bound_curves(
    dd: FloatArray, v_pfl: float, states: PhaseStates, safety: Mapping[str, Any]
) -> list[FloatArray]:
    """-B(d) [m/s] at the loosest and the tightest (v_max, a_max) of the states."""
    out = []
    for v_max, a_max in (states.loose, states.tight):
        p = make_safe_set(
            v_pfl,
            v_max,
            a_max,
            braking=safety["braking"],
            v_star=float(safety["v_star"]),
            kind=safety["set"],
            v_h_max=float(safety["v_h_max"]),
        )
        out.append(-braking_bound(dd, p))
    return out


def figure_phase(
    series: RunSeries, pair: PairSeries, states: PhaseStates, safety: Mapping[str, Any]
) -> Figure:
    """The run's (d, v_rel) states over the band of safe-set boundaries -B(d) it met: the
    whole active range, and a zoom on the band next to the person."""
    fig = _figure(3.3)
    whole, zoom = fig.subplots(1, 2, width_ratios=(1.5, 1.0))
    v_pfl = float(np.max(pair.v_pfl_m_s)) if len(pair.v_pfl_m_s) else 0.0
    d_hi = max(float(states.d.max()) if states.d.size else 0.0, 1e-3) * 1.05
    d_lo = min(float(states.d.min()) if states.d.size else 0.0, 0.0)
    # Zoom: a few times the distance at which braking from v_PFL takes the whole gap.
    a_tight = max(states.tight[1], 1e-6)
    d_zoom = min(d_hi, max(0.005, 4.0 * v_pfl * v_pfl / (2.0 * a_tight)))
    ins, out = states.inside, ~states.inside
    for ax, right in ((whole, d_hi), (zoom, d_zoom)):
        dd = np.linspace(0.0, right, 400)
        if states.d.size:
            lo, hi = _bound_curves(dd, v_pfl, states, safety)
            ax.fill_between(
                dd,
                lo,
                hi,
                color="#bbbbbb",
                alpha=0.6,
                lw=0,
                label="-B(d) over the run's v_max, a_max",
            )
            ax.plot(dd, lo, color="k", lw=0.8)
            ax.plot(dd, hi, color="k", lw=0.8)
        ax.axhline(
            -v_pfl, color=COLORS["v_pfl"], ls=":", lw=1.2, label=f"-v_PFL = {-v_pfl:.3g} m/s"
        )
        ax.axvline(0.0, color="k", lw=0.8)
        ax.axhline(0.0, color="k", lw=0.4, alpha=0.6)
        ax.scatter(
            states.d[ins],
            states.v_rel[ins],
            s=3,
            color=COLORS["inside"],
            alpha=0.6,
            lw=0,
            label=f"in S ({_steps(int(ins.sum()))})",
            rasterized=True,
        )
        ax.scatter(
            states.d[out],
            states.v_rel[out],
            s=9,
            color=COLORS["outside"],
            marker="x",
            lw=0.8,
            label=f"outside S ({_steps(int(out.sum()))})",
            rasterized=True,
        )
        ax.set_xlabel("distance d [m]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    whole.set_xlim(d_lo - 0.03 * (d_hi - d_lo), d_hi)
    whole.set_ylabel("relative velocity v_rel [m/s]", fontsize=8)
    whole.set_title("all states within d_max", fontsize=8)
    near = np.abs(states.d) <= d_zoom  # deep penetrations stay in the whole view only
    z_lo = min(float(states.d[near].min()) if near.any() else 0.0, 0.0)
    zoom.set_xlim(z_lo - 0.05 * (d_zoom - z_lo), d_zoom)
    v_near = states.v_rel[near] if near.any() else np.zeros(1)
    bottom = min(float(v_near.min()), -1.3 * v_pfl, -0.05)
    top = max(float(v_near.max()), 0.5 * v_pfl, 0.05)
    zoom.set_ylim(bottom - 0.1 * (top - bottom), top + 0.1 * (top - bottom))
    zoom.set_title(f"zoom: |d| <= {d_zoom * 1000:.3g} mm", fontsize=8)
    from matplotlib.ticker import MaxNLocator

    zoom.xaxis.set_major_locator(MaxNLocator(nbins=3))  # mm-scale ticks must not collide
    handles, labels = whole.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=7, frameon=False)
    fig.suptitle(
        f"{series.name}, pair {pair.name}: (d, v_rel) states over the safe-set boundary",
        fontsize=9,
    )
    return fig


# ---------------------------------------------------------------------------------------------
# Serialisation


def approach_energy(v_rel: FloatArray, mu_kg: float) -> FloatArray:
    """E(t) = 1/2 mu max(-v_rel, 0)^2 [J], (T,): the energy a contact would have now (v_rel
    < 0 approaches; eq. 1's two-body model)."""
    v = np.maximum(-np.asarray(v_rel, dtype=float), 0.0)
    out: FloatArray = 0.5 * float(mu_kg) * v * v
    return out


def figure_energy(series: RunSeries, pair: PairSeries, mu_kg: float, e_max_J: float) -> Figure:
    """Approach energy 1/2 mu max(-v_rel, 0)^2 of one pair over time, with the E_max line and
    the contact steps (d <= 0) marked."""
    fig = _figure(2.2)
    ax = fig.subplots(1, 1)
    t = series.t
    energy = approach_energy(pair.v_rel, mu_kg)
    _spans(ax, t, pair.active, COLORS["active"], "pair active")
    ax.plot(t, energy, color=COLORS["v_rel"], lw=1.1, label="½ μ max(−v_rel, 0)²")
    contact = pair.d <= 0.0
    if contact.any():
        ax.plot(
            t[contact],
            energy[contact],
            ".",
            color=COLORS["contact"],
            ms=3,
            label=f"in contact, d <= 0 ({_steps(int(contact.sum()))})",
        )
    ax.axhline(e_max_J, color="k", ls="--", lw=1.2, label=f"E_max = {e_max_J:.4g} J")
    top = max(float(energy.max()) if energy.size else 0.0, e_max_J) * 1.15
    ax.set_ylim(0.0, top if top > 0.0 else 1e-3)
    ax.set_xlabel("time t [s]", fontsize=8)
    ax.set_ylabel("energy [J]", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=7, ncol=2, frameon=False)
    fig.suptitle(f"{series.name}, pair {pair.name}: approach energy and E_max", fontsize=9)
    return fig


def png_bytes(fig: Figure, dpi: int = 150) -> bytes:
    """The figure as PNG (no software/date metadata)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()
