"""JUnit XML of a verdict: one test suite per check family, one test case per check.

- a failed deciding check is a ``<failure>`` whose message is the check's sentence and whose
  text lists its numbers;
- a check that could not be made is an ``<error type="NotChecked">``;
- a baseline check (nominal, pfl_conservative, ssm) is a passing, informational test case:
  it is reported for comparison and does not decide the verdict; its outcome is in its
  ``system-out`` and in the ``outcome`` property;
- a flagged check (a limit more permissive than ISO/TS 15066) that passes carries a
  ``warning`` property with its sentence, and its suite a ``warnings`` count;
- an optional check whose file is absent (certificate.json, stress.json: "not run") is
  ``<skipped>`` too, with the command that makes the file: not checked is not failed.

The "stress" suite uses the test names of ``isocert stress``'s own junit.xml, so a folder
where both were written keeps the stress results when the report replaces that file.

No timestamps or host names are written, so the same verdict gives the same bytes.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from isocert.evidence.verdict import FAMILIES, Check, Verdict, family_status
from isocert.files import atomic_write


def _numbers_text(check: Check) -> str:
    return "\n".join(f"{k} = {v}" for k, v in check.numbers.items())


def _suite_id(family: str) -> str:
    return family.replace(" ", "_")


def junit_xml(verdict: Verdict, properties: dict[str, str] | None = None) -> bytes:
    """The JUnit XML document (UTF-8 bytes) of ``verdict``; ``properties`` (e.g. the cell's
    SHA-256, the report path) are added to every suite beside the isocert version."""
    from isocert import __version__

    common = {
        "isocert_version": __version__,
        "verdict": verdict.status,
        "strict": "true" if verdict.strict else "false",
    } | dict(properties or {})
    families = [f for f in FAMILIES if any(c.family == f for c in verdict.checks)]
    root = ET.Element("testsuites", name="isocert compliance")
    totals = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
    for family in families:
        checks = [c for c in verdict.checks if c.family == family]
        counts = {
            "tests": len(checks),
            "failures": sum(c.outcome == "fail" for c in checks),
            "errors": sum(c.outcome == "not checked" for c in checks),
            "skipped": sum(c.outcome == "not run" for c in checks),
        }
        attrs = {"name": family} | {k: str(v) for k, v in counts.items()} | {"time": "0"}
        suite = ET.SubElement(root, "testsuite", attrs)
        props = ET.SubElement(suite, "properties")
        for key, value in common.items():
            ET.SubElement(props, "property", name=key, value=str(value))
        ET.SubElement(props, "property", name="suite_result", value=family_status(checks))
        warnings = [c for c in checks if c.warning]
        if warnings:
            ET.SubElement(props, "property", name="warnings", value=str(len(warnings)))
        for c in checks:
            case = ET.SubElement(
                suite, "testcase", classname=f"isocert.{_suite_id(family)}", name=c.name, time="0"
            )
            if c.outcome == "fail":
                ET.SubElement(
                    case, "failure", message=c.message, type="ComplianceFailure"
                ).text = _numbers_text(c)
            elif c.outcome == "not checked":
                ET.SubElement(case, "error", message=c.message, type="NotChecked")
            elif c.outcome == "baseline":
                held = "holds" if c.passed else "does not hold"
                bprops = ET.SubElement(case, "properties")
                ET.SubElement(bprops, "property", name="outcome", value=f"baseline, {held}")
            elif c.warning:
                wprops = ET.SubElement(case, "properties")
                ET.SubElement(wprops, "property", name="warning", value=c.message)
            elif c.outcome == "not run":
                ET.SubElement(
                    case, "skipped", message=f"not run, does not decide the verdict: {c.message}"
                )
            if c.numbers:
                ET.SubElement(case, "system-out").text = f"{c.message}\n{_numbers_text(c)}"
        for k in totals:
            totals[k] += counts[k]
    for k, v in totals.items():
        root.set(k, str(v))
    ET.indent(root)
    out: bytes = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    return out + b"\n"


def write_junit(verdict: Verdict, path: Path, properties: dict[str, str] | None = None) -> Path:
    """Write ``junit_xml(verdict)`` to ``path`` atomically (temporary file + os.replace)."""
    return atomic_write(path, junit_xml(verdict, properties))
