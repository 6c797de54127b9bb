"""The verdict's closed-loop certificate check, read from certificate.json (issue 13).

``isocert.evidence.verdict.certificate_checks`` calls ``closed_loop_checks`` with its own check
constructor; this module reads JSON only (no models), so the report stays light.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from isocert.evidence.verdict import Check


def closed_loop_checks(certificate: Mapping[str, Any], make: Callable[..., Check]) -> list[Check]:
    """One decisive check per body region: every sampled state admissible at the human bound
    is QP-feasible or brake-certified. [] when the file has no closed-loop part (an older
    certificate.json: the ZCBF-only checks then decide)."""
    loop = certificate.get("closed_loop")
    if not loop:
        return []
    b = loop["human_bound"]
    speed, accel = float(b["max_speed_m_s"]), float(b["max_acceleration_m_s2"])
    out = []
    for r in loop["regions"]:
        n, bad = int(r["samples"]), int(r["uncertified"])
        qp, brake = int(r["qp_feasible"]), int(r["brake_certified"])
        env = float(r["certified_human_speed_m_s"])
        if r["certified_at_search_top"]:
            envelope = f"certified for human approach speeds up to at least {env:.2f} m/s"
        elif not r["certified_at_zero_speed"]:
            envelope = (
                f"not certified at any approach speed with accelerations up to {accel:.3g} m/s²"
            )
        else:
            envelope = f"certified for human approach speeds up to {env:.2f} m/s"
        head = f"Closed-loop certificate, region {r['region']}"
        numbers = {
            "samples": n,
            "qp_feasible": qp,
            "brake_certified": brake,
            "uncertified": bad,
            "human_speed_bound_m_s": speed,
            "human_acceleration_bound_m_s2": accel,
            "certified_human_speed_m_s": env,
        }
        if n == 0:
            msg = f"{head}: no state admissible at the human bound was sampled."
            out.append(make("certificate", f"closed_loop/{r['region']}", False, msg, numbers,
                            checked=False))  # fmt: skip
            continue
        msg = (
            f"{head}: of {n} sampled states near the edges of S, {qp} are QP-feasible, {brake} "
            f"brake-certified and {bad} uncertified against a person up to {speed:.3g} m/s and "
            f"{accel:.3g} m/s² ({b['source']}); {envelope}"
        )
        msg += "." if bad == 0 else "; there a contact faster than v_PFL is possible."
        out.append(make("certificate", f"closed_loop/{r['region']}", bad == 0, msg, numbers))
    return out
