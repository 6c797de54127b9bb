"""The stress test's data for the report, and its figure: a histogram of E / E_max.

Input is the loaded ``stress.json`` of ``isocert stress`` (``isocert.jobs.stress.write_stress``).
:func:`stress_ratios` gathers, per body region and gamma, the worst contact energy of every
sample's run over the region's E_max; :func:`figure_stress_histogram` draws them as a
matplotlib ``Figure`` (no pyplot state; serialise with ``figures_runs.png_bytes``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError
from isocert.evidence.verdict import energy_ratio
from isocert.report.figures_runs import _figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: One colour per gamma, in the order of the settings.
GAMMA_COLORS = ("#1f4fd1", "#d62728", "#2ca02c", "#9467bd", "#8c564b", "#e377c2")
BINS = 40


@dataclass(frozen=True)
class RegionGamma:
    """One region at one gamma [1/s], over the N samples that ran it (sample order).

    Attributes:
        sample: the sample indices (N,).
        energy_J: each run's worst contact energy on the region (N,) J; 0 without contact.
        e_max_J: the region's E_max [J].
        ratio: energy_J / e_max_J (N,); inf where E_max = 0 and the energy is not.
        contacts: contacts of the run with the region (N,).
    """

    region: str
    gamma: float
    sample: IntArray
    energy_J: FloatArray
    e_max_J: float
    ratio: FloatArray
    contacts: IntArray

    def __post_init__(self) -> None:
        for name in ("sample", "energy_J", "ratio", "contacts"):
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if np.isnan(self.ratio).any() or not np.isfinite(self.energy_J).all():
            raise ModelError(f"stress.json: region {self.region}: a non-finite contact energy")


def stress_ratios(stress: Mapping[str, Any]) -> tuple[RegionGamma, ...]:
    """Per region (first-seen order) and gamma (settings order): the samples' E / E_max."""
    gammas = [float(g) for g in stress["settings"]["gammas"]]
    rows: dict[tuple[str, float], list[tuple[int, float, float, int]]] = {}
    for o in stress["samples"]:
        for r in o["runs"]:
            g = float(r["gamma"])
            if g not in gammas:
                gammas.append(g)
            for reg in r["regions"]:
                key = (str(reg["id"]), g)
                item = (
                    int(o["index"]),
                    float(reg["worst_energy_J"]),
                    float(reg["e_max_J"]),
                    int(reg["contacts"]),
                )
                rows.setdefault(key, []).append(item)
    regions = list(dict.fromkeys(rid for rid, _ in rows))
    out = []
    for rid in regions:
        for g in gammas:
            items = rows.get((rid, g), [])
            if not items:
                continue
            e = np.array([x[1] for x in items])
            e_max = max(x[2] for x in items)  # one region, one E_max: all equal
            out.append(
                RegionGamma(
                    region=rid,
                    gamma=g,
                    sample=np.array([x[0] for x in items], dtype=np.intp),
                    energy_J=e,
                    e_max_J=e_max,
                    ratio=np.array([energy_ratio(x[1], x[2]) for x in items]),
                    contacts=np.array([x[3] for x in items], dtype=np.intp),
                )
            )
    return tuple(out)


def quantile(values: FloatArray, q: float) -> float:
    """The q-quantile by the inverted CDF (always a sampled value, as ``isocert.jobs.stress``)."""
    if values.size == 0:
        raise ModelError("quantile of no values")
    return float(np.quantile(values, q, method="inverted_cdf"))


def figure_stress_histogram(data: tuple[RegionGamma, ...]) -> Figure:
    """One panel per region: histograms (one per gamma) of the worst contact energy / E_max
    of the runs with a contact, a vertical line at 1 (= E_max). Runs without a contact
    (E = 0) are counted in the legend, not drawn; E > 0 where E_max = 0 sits at the right
    edge."""
    regions = list(dict.fromkeys(d.region for d in data))
    if not regions:
        raise ModelError("stress histogram: stress.json has no region to draw")
    finite = [float(x) for d in data for x in d.ratio if np.isfinite(x)]
    x_hi = max(1.25, 1.08 * max(finite, default=0.0))
    edges = np.linspace(0.0, x_hi, BINS + 1)
    from matplotlib.ticker import MaxNLocator

    fig = _figure(0.6 + 1.9 * len(regions))
    axes = fig.subplots(len(regions), 1, squeeze=False)[:, 0]
    for ax, rid in zip(axes, regions, strict=True):
        drawn = False
        for k, d in enumerate(x for x in data if x.region == rid):
            hit = d.energy_J > 0.0
            values = np.minimum(d.ratio[hit], x_hi * (1.0 - 1e-9))
            label = (
                f"γ = {d.gamma:g} 1/s: {int(hit.sum())} of {d.ratio.size} runs with contact"
                f" (max {_ratio_text(float(d.ratio.max()))})"
            )
            colour = GAMMA_COLORS[k % len(GAMMA_COLORS)]
            if values.size:
                ax.hist(values, bins=edges, histtype="step", lw=1.6, color=colour, label=label)
                drawn = True
            else:
                ax.plot([], [], color=colour, lw=1.6, label=label)
        ax.axvline(1.0, color="black", lw=1.2, ls="--", label="E_max (ratio 1)")
        if not drawn:
            ax.text(0.5, 0.5, "no contact in any sample", transform=ax.transAxes, ha="center")
        ax.set_xlim(0.0, x_hi)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylabel("runs")
        ax.set_title(f"region {rid}", fontsize=9, loc="left")
        ax.legend(fontsize=7, loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("worst contact energy / E_max of a run [-]")
    return fig


def _ratio_text(x: float) -> str:
    return "E > 0 with E_max = 0" if not np.isfinite(x) else f"{x:.3g} E_max"
