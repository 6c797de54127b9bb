"""Page 1 of the report: what was checked, how, and what the result does not cover.

A reader who sees only page 1 must learn: the verdict; every check family with its own
result (PASS / FAIL / NOT RUN / INCOMPLETE); that this is a simulation (kinematic or dynamic)
and what the controller sensed; which limits the cell sets above the standard; and the
validity limits of the evidence. Pure functions on the loaded JSON dicts and the verdict.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from isocert.evidence.verdict import Verdict, family_results

#: Sensing at least this fast, noiseless and without latency is "ideal sensing", Hz.
IDEAL_RATE_HZ = 500.0

#: Reasons shown in page 1's verdict box; the rest are in section 10.
MAX_REASONS = 6

#: Plain-language names of the check families, for page 1.
FAMILY_TEXT = {
    "region limits": "v_PFL and E_max recomputed from F_max, k, m_h, m_r (eqs. 1, 3, 5)",
    "limit overrides": "cell limits compared with ISO/TS 15066 Annex A",
    "covering": "ellipse covering inside the safe set S",
    "task": "the zcbf runs completed their task cycle",
    "exposure": "the person came within d_max of the robot",
    "human motion": "plausible, tracked human motion",
    "invariance": "no active step outside S (every zcbf step)",
    "contact energy": "worst contact energy <= E_max per region",
    "sustained contact": "no contact longer than the sustained-contact threshold",
    "certificate": "sampled ZCBF feasibility (isocert certify)",
    "stress": "randomised human motions (isocert stress)",
}


def is_ideal_sensing(sensing: Mapping[str, Any]) -> bool:
    """Rate >= 500 Hz, no noise and no latency: the controller sees the person exactly."""
    return (
        float(sensing["rate_hz"]) >= IDEAL_RATE_HZ
        and float(sensing["noise_std"]) == 0.0
        and float(sensing["latency"]) == 0.0
    )


def sensing_text(sensing: Mapping[str, Any] | None) -> str:
    """What the controller sensed, with units; "ideal sensing" named as such."""
    if sensing is None:
        return "not simulated: no sensing"
    rate, noise = float(sensing["rate_hz"]), float(sensing["noise_std"])
    latency, margin = float(sensing["latency"]), float(sensing.get("margin", 0.0))
    text = (
        f"{rate:g} Hz, noise {noise * 1000:g} mm (1σ), latency {latency * 1000:g} ms, "
        f"guard margin {margin * 1000:g} mm"
    )
    if is_ideal_sensing(sensing):
        return (
            f"ideal sensing ({text}): the controller sees the person's positions almost "
            "exactly; a real camera and tracker are slower, noisy and late"
        )
    return f"simulated camera + Kalman filter: {text}"


def simulation_text(results: Mapping[str, Any] | None) -> str:
    """Kind of simulation and its step, or that nothing was simulated."""
    if results is None:
        return (
            "no simulation: an analysis of the limits and the safe set only "
            "(isocert analyze); no run was checked"
        )
    mode = str(results["mode"])
    how = {
        "kinematic": "kinematic: the commanded joint accelerations are executed exactly "
        "(no robot dynamics, no contact forces)",
        "dynamic": "dynamic: PyBullet velocity motors (rigid bodies, no contact-force measurement)",
    }.get(mode, mode)
    return f"simulation, {how}; step {float(results['dt_s']) * 1000:g} ms, seed {results['seed']}"


def validity_limits(
    results: Mapping[str, Any] | None, certificate: Mapping[str, Any] | None
) -> list[str]:
    """The short box of what the evidence does not show."""
    if certificate is None:
        invariance = (
            "Forward invariance is observed at the simulated steps only: sampled, not "
            "proven; the feasibility certificate (isocert certify) was not run."
        )
    else:
        invariance = (
            "Forward invariance is observed at the simulated steps, and the certificate "
            f"samples the feasibility of the ZCBF condition at {int(certificate['states'])} "
            "human states: both are sampled, neither is a proof."
        )
    return [
        "Point and sphere models: each control point and each body region is a sphere; "
        "robot links are checked by their PyBullet distance to the region spheres; the "
        "person has no body model beyond those spheres.",
        invariance,
        "No quasi-static force or pressure was measured on the real cell: contact energies "
        "and speeds come from the ISO/TS 15066 two-body model (E = ½ μ v²), not from "
        "measurement.",
        "The ZCBF filter is not a safety-rated function under ISO 13849 (no performance "
        "level, no category): the real cell must still be validated by measurement "
        "(ISO/PAS 5672: force and pressure measurement of the collaborative application).",
    ]


def override_rows(limits: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per region limit above the standard's value: what, how much, and the justification."""
    out = []
    for lim in limits:
        for o in lim.get("overrides") or []:
            if o.get("more_permissive") is False:
                continue
            out.append(
                {
                    "id": str(lim["id"]),
                    "quantity": str(o["quantity"]),
                    "text": str(o["text"]),
                    "justification": lim.get("justification"),
                }
            )
    return out


def page1(
    verdict: Verdict,
    results: Mapping[str, Any] | None,
    certificate: Mapping[str, Any] | None,
    limits: Sequence[Mapping[str, Any]],
) -> dict[str, Any]:
    """The view model of page 1 (strings only)."""
    sensing = (results or {}).get("settings", {}).get("sensing")
    families = [
        {
            "family": f.family,
            "what": FAMILY_TEXT.get(f.family, ""),
            "status": f.status,
            "summary": f.summary,
        }
        for f in family_results(verdict)
    ]
    not_run = {c.message for c in verdict.checks if c.outcome == "not run"}
    # Not-run families are on the families table: the box keeps the deciding reasons.
    reasons = [r for r in verdict.reasons if r not in not_run]
    return {
        "reasons": reasons[:MAX_REASONS],
        "more_reasons": max(len(reasons) - MAX_REASONS, 0),
        "families": families,
        "strict": verdict.strict,
        "simulation": simulation_text(results),
        "sensing": sensing_text(sensing),
        "ideal_sensing": sensing is not None and is_ideal_sensing(sensing),
        "validity": validity_limits(results, certificate),
        "overrides": override_rows(limits),
    }
