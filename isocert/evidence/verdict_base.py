"""The verdict's building blocks: the check families, ``Check``, ``Verdict``, the result of
each family (page 1 of the report) and the small helpers every family module uses.

The families live in ``verdict_limits`` (region limits, overrides, coverings),
``verdict_runs`` (the runs of results.json) and ``verdict_optional`` (certificate.json,
stress.json); ``verdict`` puts them together (``decide``). Pure functions on loaded data.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

Status = Literal["PASS", "FAIL", "INCOMPLETE"]
Number = float | int | str | bool | None

#: Check families, in report and JUnit order.
FAMILIES = (
    "region limits",
    "limit overrides",
    "covering",
    "task",
    "exposure",
    "human motion",
    "invariance",
    "contact energy",
    "sustained contact",
    "certificate",
    "stress",
)
#: The families made from results.json's runs.
RUN_FAMILIES = ("task", "exposure", "invariance", "contact energy", "sustained contact")
#: The families of the optional files (certificate.json, stress.json).
OPTIONAL_FAMILIES = ("certificate", "stress")
#: Methods that only serve as a comparison.
BASELINES = ("nominal", "pfl_conservative", "pfl_scaled", "ssm", "ssm_stop")
#: Exit codes of every command that gives a verdict (2 is bad input or usage).
EXIT_PASS, EXIT_FAIL, EXIT_BAD_INPUT, EXIT_INCOMPLETE = 0, 1, 2, 3


@dataclass(frozen=True)
class Check:
    """One check of one family.

    Attributes:
        family: one of ``FAMILIES``.
        name: what was checked, e.g. ``zcbf_gamma15/arm``.
        passed: True if the check was made and held (False if it failed or was not made).
        message: a sentence citing the numbers, with units.
        numbers: the numbers behind the message (SI, unit in the key), read-only.
        decisive: False for the baselines (reported, not deciding the verdict) and for an
            optional check that was not run.
        checked: False if the check could not be made (missing run or file) or not run.
        baseline: a baseline run's check (reported, not deciding).
        warning: a finding the reader must see although it does not fail the verdict
            (a limit more permissive than the standard; page 1 and JUnit flag it).
    """

    family: str
    name: str
    passed: bool
    message: str
    numbers: Mapping[str, Number] = field(default_factory=lambda: MappingProxyType({}))
    decisive: bool = True
    checked: bool = True
    baseline: bool = False
    warning: bool = False

    @property
    def outcome(self) -> Literal["pass", "fail", "not checked", "not run", "baseline"]:
        if self.baseline:
            return "baseline"
        if not self.checked:
            return "not checked" if self.decisive else "not run"
        if not self.decisive:
            return "baseline"
        return "pass" if self.passed else "fail"

    def to_json(self) -> dict[str, Any]:
        return {
            "family": self.family,
            "name": self.name,
            "passed": self.passed,
            "checked": self.checked,
            "decisive": self.decisive,
            "baseline": self.baseline,
            "warning": self.warning,
            "message": self.message,
            "numbers": dict(self.numbers),
        }


@dataclass(frozen=True)
class Verdict:
    """PASS / FAIL / INCOMPLETE with the reasons (sentences citing numbers) and every check."""

    passed: bool
    status: Status
    reasons: tuple[str, ...]
    checks: tuple[Check, ...]
    strict: bool = False

    @property
    def exit_code(self) -> int:
        """0 PASS, 1 FAIL, 3 INCOMPLETE (a check could not be made or did not run)."""
        return {"PASS": EXIT_PASS, "FAIL": EXIT_FAIL}.get(self.status, EXIT_INCOMPLETE)

    def to_json(self) -> dict[str, Any]:
        return {
            "status": self.status,
            "passed": self.passed,
            "strict": self.strict,
            "families": [f.to_json() for f in family_results(self)],
            "reasons": list(self.reasons),
            "checks": [c.to_json() for c in self.checks],
        }


def _check(
    family: str,
    name: str,
    passed: bool,
    message: str,
    numbers: Mapping[str, Number] | None = None,
    *,
    decisive: bool = True,
    checked: bool = True,
) -> Check:
    """A check; a run check with ``decisive`` False is a baseline's (RUN_FAMILIES)."""
    return Check(
        family,
        name,
        passed and checked,
        message,
        MappingProxyType(dict(numbers or {})),
        decisive,
        checked,
        baseline=not decisive and family in RUN_FAMILIES,
    )


def _missing(family: str, name: str, message: str) -> Check:
    return _check(family, name, False, message, checked=False)


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _g(x: float, digits: int = 3) -> str:
    """``digits`` significant digits; never exponent form between 1e-3 and 1e6 (1000 N,
    not 1e+03 N)."""
    text = f"{x:.{digits}g}"
    if "e" in text and 1.0 <= abs(x) < 1e6:
        return f"{x:.0f}"
    return text


FamilyStatus = Literal["PASS", "FAIL", "INCOMPLETE", "NOT RUN"]


@dataclass(frozen=True)
class FamilyResult:
    """The result of one check family, from its deciding checks (baselines are left out).

    Attributes:
        family: one of ``FAMILIES``.
        status: FAIL if a deciding check failed, INCOMPLETE if one could not be made,
            NOT RUN if the family did not run (no check, or only optional checks not run),
            else PASS.
        checks: deciding checks of the family (made or not).
        failed: deciding checks that failed.
        missing: deciding checks that could not be made.
        summary: one sentence: the first failure, the first missing check, or the counts.
    """

    family: str
    status: FamilyStatus
    checks: int
    failed: int
    missing: int
    summary: str

    def to_json(self) -> dict[str, Any]:
        return {
            "family": self.family,
            "status": self.status,
            "checks": self.checks,
            "failed": self.failed,
            "missing": self.missing,
            "summary": self.summary,
        }


def family_status(checks: Sequence[Check]) -> FamilyStatus:
    """PASS / FAIL / INCOMPLETE / NOT RUN of one family's checks (baselines do not count)."""
    own = [c for c in checks if not c.baseline]
    outcomes = {c.outcome for c in own}
    if "fail" in outcomes:
        return "FAIL"
    if "not checked" in outcomes:
        return "INCOMPLETE"
    if not own or outcomes <= {"not run"}:
        return "NOT RUN"
    return "PASS"


def family_results(verdict: Verdict) -> list[FamilyResult]:
    """Every family of ``FAMILIES``, in order, with its own result (page 1 of the report)."""
    out = []
    for family in FAMILIES:
        checks = [c for c in verdict.checks if c.family == family]
        own = [c for c in checks if not c.baseline]
        status = family_status(checks)
        failed = [c for c in own if c.outcome == "fail"]
        missing = [c for c in own if c.outcome == "not checked"]
        made = [c for c in own if c.outcome == "pass"]
        if failed:
            summary = failed[0].message
            if len(failed) > 1:
                summary += f" (and {len(failed) - 1} more failed)"
        elif missing:
            summary = missing[0].message
        elif any(c.warning for c in own):
            flagged = [c for c in own if c.warning]
            summary = "Flagged: " + flagged[0].message
            if len(flagged) > 1:
                summary += f" (and {len(flagged) - 1} more flagged)"
        elif status == "NOT RUN":
            not_run = [c for c in own if c.outcome == "not run"]
            summary = (
                not_run[0].message
                if not_run
                else "No check of this family applies to these results."
            )
        else:
            summary = f"{_plural(len(made), 'check')} made, all passed."
        out.append(FamilyResult(family, status, len(own), len(failed), len(missing), summary))
    return out
