"""The files of ``isocert compare``: comparison.json, comparison.md, comparison.html/.pdf,
junit.xml.

The HTML is one self-contained page (CSS inline, the bar chart as a PNG data URI): a table
scenario x method (cycle time, E/E_max, verdict), a bar chart of cycle times with E/E_max
written on each bar, and every run's sentence. The PDF is the same HTML through WeasyPrint.
JUnit: one test case per run; a failed ZCBF run is a ``<failure>``; baselines and methods
that cannot run are ``<skipped>`` with their sentence (they do not decide anything).
"""

from __future__ import annotations

import base64
import html
import json
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from isocert.files import atomic_write
from isocert.jobs.compare import ComparedRun, Comparison, ScenarioResult, best_zcbf
from isocert.methods import takes_gamma


def _cycle(r: ComparedRun) -> str:
    if r.verdict == "NOT APPLICABLE":
        return "n/a"
    if r.cycle_time_s is None:
        return "not completed"
    return f"{r.cycle_time_s:.2f} s"


def _ratio(r: ComparedRun) -> str:
    if r.verdict == "NOT APPLICABLE":
        return "n/a"
    if r.contact_where_forbidden:
        return "contact, E_max = 0"
    return f"{r.worst_energy_ratio:.2f}" if r.worst_energy_ratio is not None else "-"


def _columns(c: Comparison) -> list[str]:
    """Run names in table order: every name seen, in the order of the first scenario."""
    out: list[str] = []
    for s in c.scenarios:
        for r in s.runs:
            if r.name not in out:
                out.append(r.name)
    return out


def _cell_text(r: ComparedRun | None) -> str:
    if r is None:
        return "-"
    if r.verdict == "NOT APPLICABLE":
        return "n/a"
    return f"{_cycle(r)}, E/E_max {_ratio(r)}, {r.verdict}"


def markdown_table(c: Comparison) -> str:
    """Scenario x run table (cycle time, worst E/E_max, verdict) in Markdown."""
    cols = _columns(c)
    lines = [
        "| scenario | " + " | ".join(cols) + " |",
        "| --- | " + " | ".join("---" for _ in cols) + " |",
    ]
    for s in c.scenarios:
        by = {r.name: r for r in s.runs}
        lines.append(f"| {s.name} | " + " | ".join(_cell_text(by.get(n)) for n in cols) + " |")
    return "\n".join(lines) + "\n"


def bar_chart_png(c: Comparison) -> bytes:
    """Grouped bars: cycle time per scenario and run; E/E_max on each bar; a run that did not
    complete is a hatched bar at the horizon; a method that cannot run is marked n/a."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from isocert.report.figures_runs import png_bytes

    cols = _columns(c)
    n, m = len(c.scenarios), max(len(cols), 1)
    width = 0.8 / m
    fig, ax = plt.subplots(figsize=(max(8.0, 1.6 * n + 2), 4.8), layout="constrained")
    colours = plt.get_cmap("tab10")
    for j, name in enumerate(cols):
        for i, s in enumerate(c.scenarios):
            r = next((x for x in s.runs if x.name == name), None)
            if r is None:
                continue
            x = i - 0.4 + width * (j + 0.5)
            if r.verdict == "NOT APPLICABLE":
                ax.text(x, 0.2, "n/a", rotation=90, ha="center", va="bottom", fontsize=7)
                continue
            done = r.cycle_time_s is not None
            height = r.cycle_time_s if r.cycle_time_s is not None else s.horizon_s
            ax.bar(
                x,
                height,
                width,
                color=colours(j % 10),
                hatch=None if done else "//",
                alpha=1.0 if done else 0.35,
                edgecolor="red" if r.verdict == "FAIL" else "black",
                linewidth=1.5 if r.verdict == "FAIL" else 0.5,
                label=name if i == 0 else None,
            )
            label = _ratio(r)
            ax.text(x, height, label, rotation=90, ha="center", va="bottom", fontsize=6)
    ax.set_xticks(range(n), [s.name for s in c.scenarios], rotation=20, ha="right")
    ax.set_ylabel("cycle time [s] (hatched: not completed, bar = horizon)")
    ax.set_title("Cycle time per scenario and method; E/E_max written on each bar, red edge = FAIL")
    ax.legend(fontsize=7, ncols=min(m, 4), loc="upper left")
    ax.set_ylim(0, max((s.horizon_s for s in c.scenarios), default=1.0) * 1.25)
    png = png_bytes(fig)
    plt.close(fig)
    return png


_CSS = """
body { font-family: sans-serif; font-size: 10pt; margin: 1.5em; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #999; padding: 3px 6px; text-align: left; vertical-align: top; }
td.FAIL { background: #f8d0d0; } td.PASS { background: #d8f0d8; }
td.na { color: #777; } img { max-width: 100%; }
@page { size: A4 landscape; margin: 1cm; }
"""


def comparison_html(c: Comparison, rendered: str) -> str:
    """The comparison page (self-contained HTML)."""
    e = html.escape
    cols = _columns(c)
    rows = []
    for s in c.scenarios:
        by = {r.name: r for r in s.runs}
        cells = []
        for name in cols:
            r = by.get(name)
            if r is None:
                cells.append("<td>-</td>")
                continue
            cls = "na" if r.verdict == "NOT APPLICABLE" else r.verdict
            cells.append(
                f'<td class="{cls}">{e(_cycle(r))}<br>E/E<sub>max</sub> {e(_ratio(r))}'
                f"<br>{e(r.verdict)}</td>"
            )
        best = best_zcbf(s)
        best_text = f"{best.name} ({_cycle(best)})" if best else "none"
        rows.append(
            f"<tr><th>{e(s.name)}<br><small>{e(s.cell)}</small></th>{''.join(cells)}"
            f"<td>{e(best_text)}</td></tr>"
        )
    head = "".join(f"<th>{e(n)}</th>" for n in cols)
    png = base64.b64encode(bar_chart_png(c)).decode("ascii")
    details = []
    for s in c.scenarios:
        items = "".join(f"<li><b>{e(r.name)}</b>: {e(r.outcome)}</li>" for r in s.runs)
        details.append(
            f"<h3>{e(s.name)}</h3><p>{e(s.description)} Horizon {s.horizon_s:.1f} s.</p>"
            f"<ul>{items}</ul>"
        )
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8">'
        f"<title>isocert comparison</title><style>{_CSS}</style></head><body>"
        "<h1>Scenario x method comparison</h1>"
        f"<p>Mode: {e(c.mode)}. Every method of a scenario sees the same human motion over "
        "the same horizon. Verdict per run: PASS if every contact is within E_max and none "
        "is sustained (the ZCBF also: no active step outside its safe set S). Cycle time: the "
        "project's one definition (reference finished, task point within 5 mm of the final "
        "waypoint, slower than 0.05 m/s).</p>"
        f"<table><tr><th>scenario</th>{head}<th>best ZCBF within E_max</th></tr>"
        f"{''.join(rows)}</table>"
        f'<img alt="cycle times" src="data:image/png;base64,{png}">'
        f"<h2>What happened</h2>{''.join(details)}"
        f'<p id="rendered">{e(rendered)}</p></body></html>'
    )


def comparison_junit(c: Comparison) -> bytes:
    """JUnit XML: one test case per scenario and run (no timestamps: same input, same bytes)."""
    root = ET.Element("testsuites", name="isocert compare")
    for s in c.scenarios:
        suite = ET.SubElement(root, "testsuite", name=s.name, tests=str(len(s.runs)))
        failures = 0
        for r in s.runs:
            case = ET.SubElement(suite, "testcase", classname=f"compare.{s.name}", name=r.name)
            if r.verdict == "NOT APPLICABLE":
                ET.SubElement(case, "skipped", message=r.outcome)
            elif not takes_gamma(r.method):
                ET.SubElement(case, "skipped", message=f"baseline, {r.verdict}: {r.outcome}")
            elif r.verdict == "FAIL":
                failures += 1
                ET.SubElement(case, "failure", message=r.outcome).text = json.dumps(
                    r.to_json(), allow_nan=False
                )
        suite.set("failures", str(failures))
    out: bytes = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    return out


def write_comparison(
    c: Comparison, out: Path, *, pdf: bool = True, meta: dict[str, Any] | None = None
) -> list[Path]:
    """comparison.json, comparison.md, comparison.html (+ .pdf), junit.xml under ``out``."""
    from datetime import UTC, datetime

    out.mkdir(parents=True, exist_ok=True)
    data = c.to_json() | (meta or {})
    written = [
        atomic_write(out / "comparison.json", json.dumps(data, indent=2, allow_nan=False)),
        atomic_write(out / "comparison.md", markdown_table(c)),
    ]
    stamp = datetime.now(UTC).isoformat(timespec="seconds")
    page = comparison_html(c, f"Rendered {stamp} by isocert compare")
    written.append(atomic_write(out / "comparison.html", page.encode("utf-8")))
    if pdf:
        from isocert.report.render import html_to_pdf

        written.append(atomic_write(out / "comparison.pdf", html_to_pdf(page)))
    written.append(atomic_write(out / "junit.xml", comparison_junit(c)))
    return written


def scenario_rows(s: ScenarioResult) -> list[tuple[str, str, str, str, str]]:
    """(run, cycle, E/E_max, verdict, sentence) per run, for the console."""
    return [(r.name, _cycle(r), _ratio(r), r.verdict, r.outcome) for r in s.runs]
