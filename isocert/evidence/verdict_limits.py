"""Check families of the limits: each region's v_PFL and E_max recomputed (eqs. 1, 3, 5),
limits more permissive than ISO/TS 15066 Annex A, and the coverings of analysis.json."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from isocert.evidence.verdict_base import Check, Number, _check, _g, _missing, _plural
from isocert.results.analysis import Analysis

#: Relative tolerance of the recomputed eqs. 1, 3, 5 (the JSON carries full float precision).
LIMITS_RTOL = 1e-9


# ---------------------------------------------------------------------------------------------
# Region limits (eqs. 1, 3, 5)


def limit_checks(limits: Sequence[Mapping[str, Any]] | None) -> list[Check]:
    """Each region's mu, v_PFL and E_max recomputed from F_max, k, m_h, m_r (eqs. 1, 3, 5)."""
    if not limits:
        return [
            _missing(
                "region limits",
                "limits",
                "No region limits were found (neither results.json nor analysis.json has "
                "'limits'), so v_PFL and E_max could not be checked.",
            )
        ]
    out = []
    for lim in limits:
        F, k = float(lim["force_N"]), float(lim["stiffness_N_per_m"])
        m_h, m_r = float(lim["human_mass_kg"]), float(lim["robot_mass_kg"])
        mu = 1.0 / (1.0 / m_h + 1.0 / m_r)
        pressure = lim.get("pressure")
        # With a contact area the binding force is min(F_max, F_p = p_max A).
        F_eff = min(F, float(pressure["force_N"])) if pressure else F
        v_pfl = F_eff / math.sqrt(mu * k)
        e_max = F_eff * F_eff / (2.0 * k)
        got = {
            "mu": float(lim["reduced_mass_kg"]),
            "v_PFL": float(lim["v_pfl_m_s"]),
            "E_max": float(lim["e_max_J"]),
        }
        want = {"mu": mu, "v_PFL": v_pfl, "E_max": e_max}
        units = {"mu": "kg", "v_PFL": "m/s", "E_max": "J"}
        bad = [
            q for q in want if not math.isclose(got[q], want[q], rel_tol=LIMITS_RTOL, abs_tol=1e-15)
        ]
        head = f"{lim['id']}: F_max {_g(F)} N, k {_g(k, 6)} N/m, m_h {_g(m_h)} kg, m_r {_g(m_r)} kg"
        if pressure:
            head += (
                f", F_p = p_max A = {_g(float(pressure['pressure_Pa']) / 1e4)} N/cm² x "
                f"{_g(float(pressure['area_m2']) * 1e4)} cm² = {_g(float(pressure['force_N']))} N"
            )
        if bad:
            diffs = ", ".join(
                f"{q} recorded {_g(got[q], 6)} {units[q]} but eqs. give {_g(want[q], 6)} {units[q]}"
                for q in bad
            )
            msg = f"{head}: {diffs}; the limits file or the cell is inconsistent."
        else:
            bound = (
                ", pressure-bound"
                if pressure and F_eff < F
                else (", force-bound" if pressure else "")
            )
            msg = (
                f"{head} give mu = {_g(mu, 4)} kg, v_PFL = {_g(v_pfl, 4)} m/s{bound}, "
                f"E_max = {_g(e_max, 4)} J (eqs. 3, 5, 1), as recorded."
            )
        numbers = {
            "force_N": F,
            "stiffness_N_per_m": k,
            "human_mass_kg": m_h,
            "robot_mass_kg": m_r,
            "reduced_mass_kg": got["mu"],
            "v_pfl_m_s": got["v_PFL"],
            "e_max_J": got["E_max"],
        }
        out.append(_check("region limits", str(lim["id"]), not bad, msg, numbers))
    return out


def override_checks(
    limits: Sequence[Mapping[str, Any]] | None, *, strict: bool = False
) -> list[Check]:
    """Per region: are the cell's F_max, k, m_h at least as strict as ISO/TS 15066 Annex A?

    A limit more permissive than the standard (or a region given fully inline) is flagged
    (``Check.warning``) and passes with or without a justification; with ``strict`` it
    fails unless the cell gives ``justification:`` text for the region."""
    out: list[Check] = []
    for lim in limits or []:
        rid = str(lim["id"])
        flagged = [o for o in lim.get("overrides") or [] if o.get("more_permissive") is not False]
        why = lim.get("justification")
        numbers: dict[str, Number] = {"flagged": len(flagged), "justified": bool(why)}
        for o in flagged:
            numbers[f"{o['quantity']}_cell"] = o["value"]
            numbers[f"{o['quantity']}_standard"] = o["standard"]
        if not flagged:
            kept = len(lim.get("overrides") or [])
            msg = (
                f"{rid}: {_plural(kept, 'override')} of the cell, none more permissive than "
                "ISO/TS 15066 Annex A."
                if kept
                else f"{rid}: every limit from ISO/TS 15066 Annex A."
            )
            out.append(_check("limit overrides", rid, True, msg, numbers))
            continue
        listed = "; ".join(str(o["text"]) for o in flagged)
        if why:
            msg = f"{rid}: {listed}. Justification in the cell: {why}"
            ok = True
        elif strict:
            msg = (
                f"{rid}: {listed}; --strict requires a justification for it "
                f"(human.regions[].justification in the cell)."
            )
            ok = False
        else:
            msg = (
                f"{rid}: {listed}; no justification in the cell "
                "(human.regions[].justification; --strict fails it)."
            )
            ok = True
        check = _check("limit overrides", rid, ok, msg, numbers)
        out.append(
            Check(
                check.family,
                check.name,
                check.passed,
                check.message,
                check.numbers,
                check.decisive,
                check.checked,
                warning=True,
            )
        )
    return out


# ---------------------------------------------------------------------------------------------
# Coverings (analysis.json)


def covering_checks(analysis: Analysis | None) -> list[Check]:
    """Every pair's covering must have no boundary sample outside S (inner approximation)."""
    if analysis is None:
        return [
            _missing(
                "covering",
                "coverings",
                "No analysis.json: the ellipse coverings were not checked "
                "(run `isocert analyze` or `isocert simulate`, which writes it).",
            )
        ]
    if not analysis.pairs:
        return [_missing("covering", "coverings", "analysis.json lists no pairs to check.")]
    out = []
    for p in analysis.pairs:
        cov = p.covering
        n_out, frac = cov.outside_points, cov.coverage
        n = len(cov.ellipses)
        ok = n_out == 0
        verb = "no boundary sample" if ok else f"{n_out} boundary sample{'' if n_out == 1 else 's'}"
        msg = (
            f"{p.pair}: covering of {n} ellipses at the initial configuration has {verb} "
            f"outside S (coverage {100 * frac:.2f} % of S)"
            + ("." if ok else "; an ellipse leaves S, so h > 0 does not imply safety.")
        )
        numbers = {"outside_points": n_out, "coverage": frac, "ellipses": n}
        out.append(_check("covering", p.pair, ok, msg, numbers))
    return out
