"""Evidence a safety engineer can hand over (issue 16): page 1, --strict, overrides,
pressure, contact events, PDF metadata, traceability.

One CLI simulation of the paper's cell (zcbf only, gamma 15, 6 s: one full task, one
contact) makes a results folder; the page-1 and strict tests read and re-render it.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner

from isocert.cli import app
from isocert.evidence.verdict import FAMILIES, decide, family_results

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "cells" / "ur5_paper.yaml"
runner = CliRunner()


def _cell_data(**changes: Any) -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load(PAPER.read_text())
    data["robot"]["urdf"] = str(REPO / "cells" / "robots" / "ur5.urdf")
    data["sim"]["methods"] = ["zcbf"]
    data.update(changes)
    return data


def _write(tmp: Path, data: dict[str, Any], name: str = "cell.yaml") -> Path:
    path = tmp / name
    path.write_text(yaml.safe_dump(data))
    return path


VOID = {"br", "col", "img", "meta", "hr", "input", "link", "wbr"}


class _Rows(HTMLParser):
    """Text of every <tr> inside the element with id ``wanted``, cell by cell."""

    def __init__(self, wanted: str) -> None:
        super().__init__()
        self.wanted, self.depth = wanted, 0
        self.rows: list[list[str]] = []
        self.text: list[str] = []
        self.cell: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag in VOID:
            return
        if self.depth:
            self.depth += 1
        elif dict(attrs).get("id") == self.wanted:
            self.depth = 1
        if not self.depth:
            return
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th"):
            self.cell = []

    def handle_endtag(self, tag: str) -> None:
        if not self.depth or tag in VOID:
            return
        self.depth -= 1
        if tag in ("td", "th") and self.cell is not None and self.rows:
            self.rows[-1].append(" ".join("".join(self.cell).split()))
            self.cell = None

    def handle_data(self, data: str) -> None:
        if self.depth:
            self.text.append(data)
            if self.cell is not None:
                self.cell.append(data)


def rows_of(html: str, wanted: str) -> tuple[list[list[str]], str]:
    """(rows, all text) of the element with id ``wanted``."""
    p = _Rows(wanted)
    p.feed(html)
    return [r for r in p.rows if r], " ".join("".join(p.text).split())


# ---------------------------------------------------------------------------------------------
# One simulation through the CLI


@pytest.fixture(scope="module")
def cli_folder(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    tmp = tmp_path_factory.mktemp("evidence")
    data = _cell_data()
    data["sim"]["methods"] = ["nominal", "zcbf"]  # the nominal run surely touches the arm
    cell = _write(tmp, data)
    out = tmp / "out"
    args = ["simulate", str(cell), "--gamma", "15", "--duration", "6", "--out", str(out)]
    result = runner.invoke(app, [*args, "--report", "--strict"])
    return out, result


def test_simulate_strict_without_certificate_and_stress_is_incomplete(
    cli_folder: tuple[Path, Any],
) -> None:
    out, result = cli_folder
    assert result.exit_code == 3, result.output
    assert "--strict requires every check family" in result.output
    html = (out / "report.html").read_text(encoding="utf-8")
    rows, _ = rows_of(html, "families")
    by_family = {_family(r[0]): r[1] for r in rows[1:]}
    assert by_family["certificate"] == "INCOMPLETE"
    assert by_family["stress"] == "INCOMPLETE"


def _family(header: str) -> str:
    """The family name at the start of a families-table row header."""
    return next(f for f in sorted(FAMILIES, key=len, reverse=True) if header.startswith(f))


def test_report_lists_every_family_and_strict_changes_only_the_missing_ones(
    cli_folder: tuple[Path, Any],
) -> None:
    out, _ = cli_folder
    result = runner.invoke(app, ["report", str(out), "--no-pdf"])
    assert result.exit_code == 0, result.output
    html = (out / "report.html").read_text(encoding="utf-8")
    rows, _ = rows_of(html, "families")
    assert rows[0] == ["family", "result", "finding"]
    got = {_family(r[0]): r[1] for r in rows[1:]}
    assert list(got) == list(FAMILIES)
    want = {f: "PASS" for f in FAMILIES} | {"certificate": "NOT RUN", "stress": "NOT RUN"}
    assert got == want
    junit = ET.parse(out / "junit.xml").getroot()
    suites = {
        s.get("name"): {p.get("name"): p.get("value") for p in s.iter("property")}
        for s in junit.iter("testsuite")
    }
    assert suites["stress"]["suite_result"] == "NOT RUN"
    assert suites["stress"]["strict"] == "false"

    strict = runner.invoke(app, ["report", str(out), "--no-pdf", "--strict"])
    assert strict.exit_code == 3, strict.output
    html = (out / "report.html").read_text(encoding="utf-8")
    rows, _ = rows_of(html, "families")
    got = {_family(r[0]): r[1] for r in rows[1:]}
    assert got == want | {"certificate": "INCOMPLETE", "stress": "INCOMPLETE"}


def test_page1_says_simulation_sensing_and_validity_limits(cli_folder: tuple[Path, Any]) -> None:
    out, _ = cli_folder
    html = (out / "report.html").read_text(encoding="utf-8")
    _, scope = rows_of(html, "scope")
    assert "simulation, kinematic" in scope
    assert "ideal sensing (500 Hz, noise 0 mm (1σ), latency 0 ms" in scope
    _, validity = rows_of(html, "validity")
    for words in ("sphere", "sampled, not proven", "ISO 13849", "ISO/PAS 5672", "measured"):
        assert words in validity, words
    # Page 1 comes before the cell section, and carries no literal backticks.
    verdict = html[html.index('id="verdict"') : html.index('id="cell"')]
    assert "`" not in verdict


def test_sensing_is_ideal_only_when_fast_noiseless_and_without_latency() -> None:
    from isocert.report.page1 import is_ideal_sensing, sensing_text

    ideal = {"rate_hz": 500.0, "noise_std": 0.0, "latency": 0.0, "margin": 0.0}
    assert is_ideal_sensing(ideal)
    for change in ({"rate_hz": 499.0}, {"noise_std": 0.002}, {"latency": 0.001}):
        s = ideal | change
        assert not is_ideal_sensing(s)
        assert sensing_text(s).startswith("simulated camera + Kalman filter")
    assert sensing_text(ideal | {"rate_hz": 60.0, "noise_std": 0.002}).endswith(
        "60 Hz, noise 2 mm (1σ), latency 0 ms, guard margin 0 mm"
    )


def test_family_results_from_verdict() -> None:
    v = decide(None, None)
    fams = {f.family: f.status for f in family_results(v)}
    assert fams["covering"] == "INCOMPLETE" and fams["certificate"] == "NOT RUN"
    strict = {f.family: f.status for f in family_results(decide(None, None, strict=True))}
    assert strict["certificate"] == "INCOMPLETE" and strict["stress"] == "INCOMPLETE"
    assert json.loads(json.dumps(v.to_json()))["families"][0]["family"] == FAMILIES[0]


# ---------------------------------------------------------------------------------------------
# Limits more permissive than the standard


def test_overrides_are_compared_with_the_table() -> None:
    from isocert.model.regions_data import region_limits

    loose = region_limits(
        "arm", "lower_arms_and_wrist_joints", contact="transient", robot_mass_kg=10.0,
        force_N=1000.0,
    )  # fmt: skip
    (o,) = loose.overrides
    # Table A.2: 160 N quasi-static, transient 2 x 160 = 320 N.
    assert (o.quantity, o.value, o.standard, o.more_permissive) == ("force_N", 1000.0, 320.0, True)
    assert "above the ISO/TS 15066 value 320 N" in o.text()
    strict = region_limits(
        "arm", "lower_arms_and_wrist_joints", contact="transient", robot_mass_kg=10.0,
        force_N=60.0, stiffness_N_per_m=40000.0, human_mass_kg=2.0,
    )  # fmt: skip
    assert [o.more_permissive for o in strict.overrides] == [False, False, False]
    assert strict.above_standard == ()
    soft = region_limits(
        "arm", "lower_arms_and_wrist_joints", contact="quasi_static", robot_mass_kg=10.0,
        stiffness_N_per_m=39999.0, human_mass_kg=1.9,
    )  # fmt: skip
    assert [o.quantity for o in soft.above_standard] == ["stiffness_N_per_m", "human_mass_kg"]
    inline = region_limits(
        "x", None, contact="transient", robot_mass_kg=10.0, force_N=50.0,
        stiffness_N_per_m=1e4, human_mass_kg=1.0,
    )  # fmt: skip
    assert [o.more_permissive for o in inline.overrides] == [None, None, None]
    assert len(inline.above_standard) == 3


def _loose_limits(justification: str | None = None) -> dict[str, Any]:
    from isocert.model.regions_data import region_limits

    lim = region_limits(
        "arm", "lower_arms_and_wrist_joints", contact="transient", robot_mass_kg=10.0,
        force_N=1000.0, justification=justification,
    )  # fmt: skip
    return lim.to_json()


def test_an_override_above_the_standard_is_flagged_and_strict_fails_it() -> None:
    from isocert.evidence.verdict import override_checks

    (c,) = override_checks([_loose_limits()])
    assert (c.passed, c.warning, c.outcome) == (True, True, "pass")
    assert "F_max = 1000 N, above the ISO/TS 15066 value 320 N" in c.message
    (c,) = override_checks([_loose_limits()], strict=True)
    assert (c.passed, c.outcome) == (False, "fail")
    assert "--strict requires a justification" in c.message
    (c,) = override_checks([_loose_limits("Measured 250 N on the cell, report M-17")], strict=True)
    assert (c.passed, c.warning) == (True, True)
    assert "Measured 250 N on the cell, report M-17" in c.message
    (c,) = override_checks([LIMITS_TABLE])
    assert (c.passed, c.warning) == (True, False)


LIMITS_TABLE = {"id": "arm", "overrides": [], "justification": None}


def test_flagged_override_reaches_page1_and_junit(tmp_path: Path) -> None:
    from isocert.evidence.verdict import override_checks, verdict_of
    from isocert.report.junit import junit_xml
    from isocert.report.render import FolderData, render_html
    from isocert.results.analysis import Analysis

    limits = [_loose_limits()]
    v = verdict_of(override_checks(limits))
    root = ET.fromstring(junit_xml(v))
    (suite,) = [s for s in root.iter("testsuite") if s.get("name") == "limit overrides"]
    props = {p.get("name"): p.get("value") for p in suite.find("properties") or []}
    assert props["warnings"] == "1"
    (case,) = suite.iter("testcase")
    warning = [p.get("value") for p in case.iter("property") if p.get("name") == "warning"]
    assert warning and "320 N" in str(warning[0])
    assert case.find("failure") is None
    strict = ET.fromstring(junit_xml(verdict_of(override_checks(limits, strict=True))))
    assert [f.get("type") for f in strict.iter("failure")] == ["ComplianceFailure"]

    analysis = {
        "isocert_version": "x",
        "cell": {"name": "c", "path": "c.yaml"},
        "robot": {
            "urdf": "r.urdf", "joints": ["j"], "moving_mass_kg": 17.0, "robot_mass_kg": 10.0,
            "robot_mass_source": "cell",
        },
        "limits": limits,
        "pairs": [],
    }  # fmt: skip
    data = FolderData(tmp_path, None, Analysis.from_json(analysis))
    html = render_html(data, decide(None, analysis), "t")
    _, box = rows_of(html, "overrides")
    assert "arm: F_max = 1000 N, above the ISO/TS 15066 value 320 N" in box
    assert "No justification given in the cell" in box
    why = dict(analysis, limits=[_loose_limits("risk assessment RA-3")])
    html = render_html(FolderData(tmp_path, None, Analysis.from_json(why)), decide(None, why), "t")
    _, box = rows_of(html, "overrides")
    assert "Justification given in the cell: “risk assessment RA-3”" in box


def test_cell_justification_is_read_and_paper_cell_has_no_flag(tmp_path: Path) -> None:
    from isocert.model.build import load_cell

    paper = load_cell(PAPER)
    assert [r.limits.above_standard for r in paper.regions] == [()]
    data = _cell_data()
    data["human"]["regions"][0]["limits"]["force"] = 1000
    data["human"]["regions"][0]["justification"] = "why"
    cell = load_cell(_write(tmp_path, data))
    lim = cell.regions[0].limits
    assert lim.justification == "why"
    assert [o.quantity for o in lim.above_standard] == ["force_N"]


# ---------------------------------------------------------------------------------------------
# Pressure (ISO/TS 15066 Table A.2)


def _area_cell(tmp: Path, *, table_force: bool, area: str | None = None) -> Path:
    data = _cell_data()
    data["robot"]["control_points"][0]["contact_area"] = 5.0e-5
    region = data["human"]["regions"][0]
    if table_force:
        del region["limits"]  # F_max, k, m_h from the table: 2 x 160 N, 40 N/mm, 2 kg
    if area is not None:
        region["area"] = area
    return _write(tmp, data, f"area_{table_force}_{area}.yaml")


def test_pressure_binds_with_the_table_force_at_0697_m_s(tmp_path: Path) -> None:
    # Independent arithmetic: strictest area of the lower arm is 180 N/cm^2 (forearm
    # muscle, arm nerve), transient 2 x 180 = 360 N/cm^2 = 3.6e6 Pa; F_p = 3.6e6 * 5e-5 =
    # 180 N. mu = 2 * 10 / 12 kg, k = 40 N/mm: v_P = 180 / sqrt(mu k).
    mu, k = 2.0 * 10.0 / 12.0, 40_000.0
    v_p = 180.0 / (mu * k) ** 0.5
    assert v_p == pytest.approx(0.6971, abs=5e-5)
    result = runner.invoke(app, ["regions", "--cell", str(_area_cell(tmp_path, table_force=True))
                                 , "--json"])  # fmt: skip
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["contact_area_m2"] == 5.0e-5
    (arm,) = data["exposed"]
    assert arm["force_N"] == 320.0
    assert arm["pressure"]["force_N"] == pytest.approx(180.0, rel=1e-12)
    assert arm["pressure"]["body_area"] == "forearm_muscle"
    assert arm["v_pfl_pressure_m_s"] == pytest.approx(v_p, rel=1e-12)
    assert arm["v_pfl_force_m_s"] == pytest.approx(320.0 / (mu * k) ** 0.5, rel=1e-12)
    assert arm["binding"] == "pressure"
    assert arm["v_pfl_m_s"] == pytest.approx(v_p, rel=1e-12)
    assert arm["e_max_J"] == pytest.approx(180.0**2 / (2 * k), rel=1e-12)  # 0.405 J
    # The region-limits check recomputes the pressure-bound numbers and agrees.
    from isocert.evidence.verdict import limit_checks

    (c,) = limit_checks([arm])
    assert c.passed and "pressure-bound" in c.message
    bad = dict(arm, v_pfl_m_s=arm["v_pfl_force_m_s"])
    assert not limit_checks([bad])[0].passed
    every = {(r["id"], r["contact"]): r for r in data["body_regions"]}
    assert len(every) == 24
    qs = every[("lower_arms_and_wrist_joints", "quasi_static")]
    assert qs["pressure"]["force_N"] == pytest.approx(90.0, rel=1e-12)  # 180 N/cm^2 x 0.5 cm^2
    assert every[("face", "transient")]["v_pfl_m_s"] == 0.0


def test_the_paper_cells_60_n_override_stays_force_bound(tmp_path: Path) -> None:
    # The paper cell overrides F_max = 60 N: 60 / sqrt(mu k) = 0.2324 m/s < 0.697 m/s, so
    # with the same contact area the force limit still binds.
    result = runner.invoke(
        app, ["regions", "--cell", str(_area_cell(tmp_path, table_force=False)), "--json"]
    )
    (arm,) = json.loads(result.stdout)["exposed"]
    assert arm["binding"] == "force"
    assert arm["v_pfl_m_s"] == pytest.approx(0.23238, abs=1e-5)
    assert arm["v_pfl_pressure_m_s"] == pytest.approx(0.69714, abs=1e-5)
    assert arm["e_max_J"] == pytest.approx(0.045, rel=1e-12)


def test_a_named_area_is_used_and_a_wrong_one_is_bad_input(tmp_path: Path) -> None:
    result = runner.invoke(
        app,
        ["regions", "--cell", str(_area_cell(tmp_path, table_force=True, area="radial_bone")),
         "--json"],
    )  # fmt: skip
    (arm,) = json.loads(result.stdout)["exposed"]
    # radial bone: 190 N/cm^2, transient 380 N/cm^2 x 0.5 cm^2 = 190 N
    assert arm["pressure"]["force_N"] == pytest.approx(190.0, rel=1e-12)
    path = _area_cell(tmp_path, table_force=True, area="kneecap")
    result = runner.invoke(app, ["regions", "--cell", str(path), "--json"])
    assert result.exit_code == 2
    assert "human.regions[0].area" in result.output and "radial_bone" in result.output


# ---------------------------------------------------------------------------------------------
# Report content: contact events, fallbacks, energy figure, validation plan, sign-off, PDF


def test_contact_events_table_lists_every_event_of_the_run(cli_folder: tuple[Path, Any]) -> None:
    out, _ = cli_folder
    results = json.loads((out / "results.json").read_text())
    html = (out / "report.html").read_text(encoding="utf-8")
    assert [r["name"] for r in results["runs"] if r["contact_events"]][:1] == ["nominal"]
    for run in results["runs"]:
        events = sorted(run["contact_events"], key=lambda c: c["start_s"])
        if not events:
            continue
        rows, text = rows_of(html, f"contacts-{run['name']}")
        assert rows[0] == [
            "start", "robot part", "region", "speed", "energy", "energy / E_max", "duration",
            "sustained",
        ]  # fmt: skip
        body = rows[1:]
        assert len(body) == len(events)
        e_max = {g["id"]: g["e_max_J"] for g in run["regions"]}
        for row, c in zip(body, events, strict=True):
            kind = "link" if c["kind"] == "link" else "control point"
            assert row[0] == f"{c['start_s']:.4g} s"
            assert row[1] == f"{c['robot_part']} ({kind})"
            assert row[2] == c["region"]
            assert row[3] == f"{c['speed_m_s']:.3g} m/s"
            assert row[4] == f"{c['energy_J']:.3g} J"
            assert row[5] == f"{c['energy_J'] / e_max[c['region']]:.2f} E_max"
            assert row[6] == f"{c['duration_s']:.3g} s"
        assert f"({len(events)} contact event" in text
    # the zcbf run's fallbacks, each reason with its count
    (run,) = [r for r in results["runs"] if r["method"] == "zcbf"]
    n = run["invariance"]["fallback_steps"]
    reasons = run["invariance"]["fallback_reasons"]
    fallback = html[html.index(f'id="contacts-{run["name"]}"') :]
    fallback = fallback[fallback.index("Fallbacks:") :][:400]
    assert n > 0 and reasons
    assert f"{n} fallback steps" in fallback
    for reason, k in reasons.items():
        assert f"{k} {reason}" in fallback


def test_contact_rows_flag_energy_above_e_max_and_sustained() -> None:
    from isocert.report.evidence import contact_rows, fallback_text

    run = {
        "regions": [{"id": "arm", "e_max_J": 0.045}, {"id": "face", "e_max_J": 0.0}],
        "contact_events": [
            {"region": "arm", "robot_part": "wrist_3_link", "kind": "link", "start_s": 2.0,
             "duration_s": 0.01, "speed_m_s": 0.1, "energy_J": 0.05, "sustained": False},
            {"region": "face", "robot_part": "tool0", "kind": "control_point", "start_s": 1.0,
             "duration_s": 0.2, "speed_m_s": 0.01, "energy_J": 1e-4, "sustained": True},
        ],
        "invariance": {"fallback_steps": 1, "fallback_reasons": {"contact": 1}},
    }  # fmt: skip
    got = contact_rows(run)
    assert got["count"] == "2 contact events"
    first, second = got["rows"]  # sorted by start time
    assert first["cells"][2] == "face" and first["cells"][5] == "contact not permitted"
    assert first["bad"] and second["bad"]  # sustained; 0.05 J > 0.045 J
    assert second["cells"][5] == "1.11\u00a0E_max"
    assert (
        contact_rows({"regions": [], "contact_events": [run["contact_events"][0]]})["count"]
        == "1 contact event"
    )
    assert fallback_text(run) == "1 fallback step (maximum braking along u_s): 1 contact."


def test_energy_figure_draws_e_max_and_half_mu_v_squared() -> None:
    import numpy as np

    from isocert.report.figures_runs import PairSeries, RunSeries, approach_energy, figure_energy

    v = np.array([-0.3, -0.1, 0.0, 0.2])
    assert approach_energy(v, 2.0).tolist() == pytest.approx([0.09, 0.01, 0.0, 0.0])
    t = np.arange(4) * 0.1
    z = np.zeros(4)
    pair = PairSeries("tool0:arm", np.array([0.1, 0.0, -0.01, 0.1]), v, z, z, z, z,
                      np.ones(4, dtype=bool))  # fmt: skip
    xyz = np.zeros((4, 3))
    fig = figure_energy(RunSeries("r", t, xyz, xyz, xyz, (pair,), {}), pair, 2.0, 0.045)
    (ax,) = fig.axes
    flat = [ln for ln in ax.lines if len(set(np.asarray(ln.get_ydata()).tolist())) == 1]
    assert [float(np.asarray(ln.get_ydata())[0]) for ln in flat] == [0.045]
    assert "E_max = 0.045 J" in [t.get_text() for t in ax.get_legend().get_texts()]


def test_numbers_in_sentences_are_not_in_exponent_form() -> None:
    from isocert.evidence.verdict import _g

    assert [_g(1000.0), _g(1234.5), _g(60.0), _g(0.0045)] == ["1000", "1234", "60", "0.0045"]


def test_validation_plan_signoff_and_pdf_metadata(cli_folder: tuple[Path, Any]) -> None:
    from pypdf import PdfReader

    out, _ = cli_folder
    result = runner.invoke(app, ["report", str(out)])  # with the PDF
    assert result.exit_code == 0, result.output
    results = json.loads((out / "results.json").read_text())
    html = (out / "report.html").read_text(encoding="utf-8")
    rows, text = rows_of(html, "validation")
    assert "ISO/PAS 5672" in text and "ISO 13849-1" in text
    arm = next(r for r in rows if r[0].startswith("arm"))
    assert "peak transient force ≤ 60 N" in arm[1]
    assert "k = 40 N/mm" in arm[2]
    rows, _ = rows_of(html, "signoff")
    doc = f"ISOCERT-ur5-paper-{results['cell']['sha256'][:8]}"
    assert rows[0] == ["Document id", doc]
    assert [r[0] for r in rows[-3:]] == ["Prepared by", "Reviewed by", "Approved by"]
    meta = PdfReader(out / "report.pdf").metadata
    assert meta is not None
    assert meta.title == "isocert compliance report — ur5-paper"
    assert meta.author and "isocert" in meta.author
    assert meta.subject == (
        "ISO/TS 15066 power and force limiting evidence for cell ur5-paper: verdict PASS"
    )
    assert "ISO/TS 15066" in str(meta.get("/Keywords"))
    assert "lower_arms_and_wrist_joints" in str(meta.get("/Keywords"))


# ---------------------------------------------------------------------------------------------
# Traceability


def test_results_carry_the_provenance_of_cell_table_and_software(
    cli_folder: tuple[Path, Any],
) -> None:
    import hashlib

    out, _ = cli_folder
    results = json.loads((out / "results.json").read_text())
    prov = results["provenance"]
    cell_file = Path(results["cell"]["path"])
    assert prov["cell_sha256"] == hashlib.sha256(cell_file.read_bytes()).hexdigest()
    assert prov["cell_sha256"] == results["cell"]["sha256"]
    table = REPO / "body_regions" / "iso_ts_15066.yaml"
    assert prov["body_regions"]["sha256"] == hashlib.sha256(table.read_bytes()).hexdigest()
    assert prov["body_regions"]["edition"] == "ISO/TS 15066:2016"
    assert {"python", "numpy", "pin", "pybullet", "daqp", "cvxpy"} <= set(prov["dependencies"])
    assert prov["dependencies"]["numpy"]
    html = (out / "report.html").read_text(encoding="utf-8")
    assert prov["body_regions"]["sha256"] in html


def test_report_refuses_files_of_another_cell_file(tmp_path: Path) -> None:
    from isocert.report.render import FolderData, ReportError, _same_cell

    a, b = "a" * 64, "b" * 64
    results = {"cell": {"name": "c", "sha256": a}, "provenance": {"cell_sha256": a}}
    same = {"cell": "c", "path": "c.yaml", "provenance": {"cell_sha256": a}}
    other = {"cell": "c", "path": "c.yaml", "provenance": {"cell_sha256": b}}
    _same_cell(FolderData(tmp_path, results, None, certificate=same, stress=same))
    for kw in ({"certificate": other}, {"stress": other}):
        with pytest.raises(ReportError, match="SHA-256 bbbbbbbbbbbb"):
            _same_cell(FolderData(tmp_path, results, None, **kw))


# ---------------------------------------------------------------------------------------------
# CLI help and messages


def test_help_has_no_bool_placeholders_and_no_hard_wrapped_sentences() -> None:
    result = runner.invoke(app, ["simulate", "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0
    assert "<bool>" not in result.stdout
    assert "--strict" in result.stdout
    # The docstring's second paragraph is one line at 200 columns.
    assert "timeseries.csv and manifest.json to --out. Exit code 0 PASS" in result.stdout


def test_unknown_keys_suggest_the_nearest_key(tmp_path: Path) -> None:
    data = _cell_data()
    data["robot"]["control_points"][0]["radious"] = 0.05
    path = _write(tmp_path, data)
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 2
    assert "robot.control_points[0].radious: unknown key (did you mean radius?" in " ".join(
        result.output.split()
    )
    data = _cell_data()
    data["human"]["motion"]["amplitud"] = [0.1, 0, 0]  # a key of the periodic motion
    result = runner.invoke(app, ["validate", str(_write(tmp_path, data))])
    assert "did you mean amplitude?" in " ".join(result.output.split())


def test_importing_the_simulator_prints_no_pybullet_banner() -> None:
    import subprocess
    import sys

    code = "import isocert.sim.world"
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=REPO
    )
    assert proc.returncode == 0, proc.stderr
    assert "pybullet build time" not in proc.stderr + proc.stdout
    # and without the redirect the banner is there: the test can fail
    raw = subprocess.run(
        [sys.executable, "-c", "import pybullet"], capture_output=True, text=True, timeout=120
    )
    assert "pybullet build time" in raw.stderr + raw.stdout
