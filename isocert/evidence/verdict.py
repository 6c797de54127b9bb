"""The compliance verdict: pure functions on the loaded results.json and analysis.json dicts.

Rules (what decides PASS or FAIL):

- FAIL if any run of the ``zcbf`` method has a region whose worst contact energy exceeds
  E_max, or an active step outside the safe set S, or a sustained contact (longer than
  ``isocert.evidence.checks.SUSTAINED_CONTACT_S``: quasi-static, its force cannot be judged by a
  kinematic simulation); if a covering has boundary samples outside S; or if a region's
  limits do not satisfy eqs. 1, 3 and 5 with the numbers recorded beside them.
- The baselines (nominal, pfl_conservative, ssm) are checked the same way for comparison but
  do not decide the verdict. With ``safety.filter: none`` the zcbf runs are unfiltered and
  still decide it: such a cell fails on their contact energies.
- A check that could not be made (no zcbf run, no analysis.json, no results.json) makes the
  verdict INCOMPLETE, never PASS. FAIL wins over INCOMPLETE.
- Optional, when their files are in the folder: the sampled forward-invariance certificate
  (certificate.json of ``isocert certify``) FAILS the verdict if any sampled state whose row
  the filter enforces (not beyond v_up) has no admissible qddot or a covering it used has
  boundary samples outside S; the stress test (stress.json of ``isocert stress``) FAILS it if
  any sample's worst contact energy exceeds E_max or any of its runs has a step outside S or
  a sustained contact. Absent, they are "not run": listed, never
  counted as passed, and they do not change the verdict; with ``strict`` (CI, ``--strict``)
  an absent one makes the verdict INCOMPLETE.
- Page 1 lists every family with its own result (``family_results``): PASS, FAIL, NOT RUN
  or INCOMPLETE.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

from isocert.evidence.checks import SUSTAINED_CONTACT_S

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
#: Longest untrusted stretch of recorded motion (tracking gap placeholders) allowed while the
#: filter is active, s: beyond it the run's checks rest on invented positions.
MAX_GAP_IN_ACTIVE_WINDOW_S = 0.0
#: Relative tolerance of the recomputed eqs. 1, 3, 5 (the JSON carries full float precision).
LIMITS_RTOL = 1e-9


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


def covering_checks(analysis: Mapping[str, Any] | None) -> list[Check]:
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
    pairs = analysis.get("pairs") or []
    if not pairs:
        return [_missing("covering", "coverings", "analysis.json lists no pairs to check.")]
    out = []
    for p in pairs:
        cov = p["covering"]
        n_out, frac = int(cov["outside_points"]), float(cov["coverage"])
        n = len(cov["ellipses"])
        ok = n_out == 0
        verb = "no boundary sample" if ok else f"{n_out} boundary samples"
        msg = (
            f"{p['pair']}: covering of {n} ellipses at the initial configuration has {verb} "
            f"outside S (coverage {100 * frac:.2f} % of S)"
            + ("." if ok else "; an ellipse leaves S, so h > 0 does not imply safety.")
        )
        numbers = {"outside_points": n_out, "coverage": frac, "ellipses": n}
        out.append(_check("covering", str(p["pair"]), ok, msg, numbers))
    return out


# ---------------------------------------------------------------------------------------------
# Runs (results.json)


def _run_checks(run: Mapping[str, Any], *, decisive: bool, unfiltered: bool) -> list[Check]:
    name = str(run["name"])
    tag = " (unfiltered: safety.filter is none)" if unfiltered else ""
    kw = {"decisive": decisive}
    out = []
    inv = run["invariance"]
    n_out, active = int(inv["steps_outside_safe_set"]), int(inv["active_steps"])
    margin = inv["worst_safe_set_margin_m_s"]
    ctrl = (
        f"controller: {inv['steps_outside_covering']} steps outside the covering, "
        f"{inv['infeasible_steps']} infeasible, {inv['fallback_steps']} fallback"
    )
    if n_out == 0:
        where = (
            f"worst margin {margin:+.3g} m/s"
            if margin is not None
            else "no pair ever came within d_max"
        )
        msg = f"{name}{tag}: 0 of {active} active steps outside S ({where}; {ctrl})."
    else:
        msg = (
            f"{name}{tag}: {n_out} of {active} active steps outside S, first at "
            f"{inv['first_outside_safe_set_s']:.3f} s, worst margin {margin:+.3g} m/s ({ctrl})."
        )
    numbers = {
        "steps_outside_safe_set": n_out,
        "active_steps": active,
        "worst_safe_set_margin_m_s": margin,
        "steps_outside_covering": int(inv["steps_outside_covering"]),
        "infeasible_steps": int(inv["infeasible_steps"]),
        "fallback_steps": int(inv["fallback_steps"]),
    }
    out.append(_check("invariance", name, n_out == 0, msg, numbers, **kw))

    events = run["contact_events"]
    for reg in run["regions"]:
        out.append(_energy_check(name, tag, reg, events, kw["decisive"]))
    out.append(_sustained_check(name, tag, events, kw["decisive"]))
    return out


def _contact_text(c: Mapping[str, Any]) -> str:
    kind = "link" if c.get("kind") == "link" else "control point"
    text = (
        f"{kind} {c.get('robot_part') or '?'} at {float(c['start_s']):.3f} s, "
        f"{_g(float(c['speed_m_s']))} m/s along the contact normal, "
        f"{_g(float(c['energy_J']))} J, {float(c['duration_s']):.3g} s"
    )
    robot, person = c.get("robot_speed_m_s"), c.get("person_speed_m_s")
    if c.get("driver") and robot is not None and person is not None:
        text += (
            f", {c['driver']} (robot {_g(float(robot))} m/s toward the person, person "
            f"{_g(float(person))} m/s toward the robot)"
        )
    return text


def _energy_check(
    name: str, tag: str, reg: Mapping[str, Any], events: Sequence[Mapping[str, Any]], decisive: bool
) -> Check:
    rid = str(reg["id"])
    e_max = float(reg["e_max_J"])
    mine = [c for c in events if c.get("region") == rid]
    # Fail closed: the worst of the region's summary and of its own contact events.
    e = max([float(reg["worst_contact_energy_J"])] + [float(c["energy_J"]) for c in mine])
    n = max(len(mine), int(reg["contacts"]))
    ok = e <= e_max and not (e_max <= 0.0 and n > 0)
    ratio = reg.get("energy_ratio")
    if n == 0:
        msg = f"{name}{tag}: no contact with {rid} (0 J <= E_max {_g(e_max)} J)."
    else:
        worst = max(mine, key=lambda c: float(c["energy_J"]), default=None)
        where = f"worst: {_contact_text(worst)}" if worst is not None else ""
        if e_max <= 0.0:
            msg = (
                f"{name}{tag}: {_plural(n, 'contact')} with {rid}, where no contact is "
                f"permitted (E_max 0 J, v_PFL 0 m/s); {where}."
            )
        else:
            rel = "<=" if ok else ">"
            msg = (
                f"{name}{tag}: worst contact energy on {rid} {_g(e)} J {rel} E_max "
                f"{_g(e_max)} J ({float(ratio or 0.0):.2f} E_max; {_plural(n, 'contact')}; "
                f"{where}; v_PFL {_g(float(reg['v_pfl_m_s']))} m/s)."
            )
    numbers = {
        "worst_contact_energy_J": e,
        "e_max_J": e_max,
        "energy_ratio": None if ratio is None else float(ratio),
        "contacts": n,
        "control_point_contacts": int(reg.get("control_point_contacts", 0) or 0),
        "geometric_contacts": reg.get("geometric_contacts"),
        "max_contact_speed_m_s": float(reg["max_contact_speed_m_s"]),
        "v_pfl_m_s": float(reg["v_pfl_m_s"]),
        "worst_contact_part": reg.get("worst_contact_part"),
    }
    return _check("contact energy", f"{name}/{rid}", ok, msg, numbers, decisive=decisive)


def _sustained_check(
    name: str, tag: str, events: Sequence[Mapping[str, Any]], decisive: bool
) -> Check:
    sustained = [c for c in events if float(c["duration_s"]) > SUSTAINED_CONTACT_S]
    longest = max(events, key=lambda c: float(c["duration_s"]), default=None)
    if not sustained:
        msg = f"{name}{tag}: {_plural(len(events), 'contact')}, none longer than " + (
            f"{SUSTAINED_CONTACT_S:g} s (longest {float(longest['duration_s']):.3g} s)."
            if longest is not None
            else f"{SUSTAINED_CONTACT_S:g} s."
        )
    else:
        c = max(sustained, key=lambda c: float(c["duration_s"]))
        msg = (
            f"{name}{tag}: {len(sustained)} of {_plural(len(events), 'contact')} lasted longer "
            f"than {SUSTAINED_CONTACT_S:g} s (longest: {c.get('region')} and "
            f"{_contact_text(c)}): sustained contact is quasi-static and a kinematic "
            "simulation cannot measure its force."
        )
    numbers = {
        "sustained_contacts": len(sustained),
        "contacts": len(events),
        "longest_contact_s": float(longest["duration_s"]) if longest is not None else 0.0,
        "sustained_threshold_s": SUSTAINED_CONTACT_S,
    }
    return _check("sustained contact", name, not sustained, msg, numbers, decisive=decisive)


def _task_check(run: Mapping[str, Any], decisive: bool) -> Check:
    """The run completed its task cycle: every target reached in order, then at rest at
    the final waypoint. A run that did not cannot be credited with anything."""
    name = str(run["name"])
    prog = run.get("task_progress") or {}
    reached, targets = int(prog.get("targets_reached", 0)), int(prog.get("targets", 0))
    sim = float(run["sim_time_s"])
    numbers = {
        "completed": bool(run["completed"]),
        "cycle_time_s": run["cycle_time_s"],
        "sim_time_s": sim,
        "targets_reached": reached,
        "targets": targets,
        "path_length_m": prog.get("path_length_m"),
    }
    if run["completed"]:
        msg = (
            f"{name}: completed its task in {float(run['cycle_time_s']):.3f} s "
            f"({reached} of {targets} waypoints reached in order)."
        )
        return _check("task", name, True, msg, numbers, decisive=decisive)
    moved = float(prog.get("path_length_m") or 0.0)
    msg = (
        f"{name}: did not complete its task cycle in {sim:.3f} s simulated: {reached} of "
        f"{targets} waypoints reached in order (within "
        f"{float(prog.get('waypoint_tolerance_m') or 0.0) * 1000:.3g} mm), the task point "
        f"moved {moved:.3f} m. A run that does not do its task tests only part of it; "
        "check the horizon (--duration, sim.duration), the task timing and the joint limits."
    )
    return _check("task", name, False, msg, numbers, decisive=decisive, checked=False)


def _exposure_check(run: Mapping[str, Any], decisive: bool) -> Check:
    """Some pair came within d_max of the person: else the filter was never tested."""
    name = str(run["name"])
    active = int(run["invariance"]["active_steps"])
    dmin = run.get("min_distance_m")
    numbers = {"active_steps": active, "min_distance_m": dmin}
    if active > 0:
        msg = f"{name}: a robot/person pair was within d_max on {active} steps."
        return _check("exposure", name, True, msg, numbers, decisive=decisive)
    cp = run.get("min_distance_control_points_m", dmin)
    links = run.get("min_distance_links_m")
    near = f" (closest approach {float(cp):.3f} m)" if cp is not None else ""
    msg = (
        f"{name}: the person never comes near the robot's control points (no pair within "
        f"d_max{near}): this run tests nothing. Place the human motion so that it meets the "
        "task path."
    )
    if links is not None and (cp is None or float(links) < float(cp)):
        msg += (
            f" Robot links came within {float(links):.3f} m of the person, unseen by the "
            "filter: add control points on them (robot.control_points)."
        )
    return _check("exposure", name, False, msg, numbers, decisive=decisive, checked=False)


#: Name (after ``<run>/``) of the check that the robot links' own geometry was checked.
LINKS_CHECK = "robot links"
#: What a run in the kinematic loop (no PyBullet) leaves unchecked, and how to check it.
LINKS_NOT_CHECKED = (
    "the contacts of the robot links (their collision geometry) were not checked: the "
    "kinematic loop without PyBullet compares only the control-point spheres with the "
    "body-region spheres, so a link outside those spheres could touch the person unseen"
)


def _links_check(run: Mapping[str, Any], decisive: bool) -> list[Check]:
    """A run whose regions carry no geometric contact count (``geometric_contacts`` null:
    the kinematic loop, or an older file without the key) did not check the robot links:
    a missing check (INCOMPLETE), never a pass. Nothing when the geometry was checked (its
    contacts are already in the contact energy checks)."""
    regions = run["regions"]
    unseen = [str(g["id"]) for g in regions if g.get("geometric_contacts") is None]
    if not unseen:
        return []
    name = str(run["name"])
    msg = (
        f"{name}: {LINKS_NOT_CHECKED} ({', '.join(unseen)}); run the cell in PyBullet "
        "(`isocert simulate CELL`, or `isocert stress CELL --pybullet` for the stress test)."
    )
    numbers = {"regions_without_geometry": len(unseen), "regions": len(regions)}
    return [
        _check(
            "contact energy", f"{name}/{LINKS_CHECK}", False, msg, numbers,
            decisive=decisive, checked=False,
        )
    ]  # fmt: skip


def point_model_checks(checks: Iterable[Check]) -> list[Check]:
    """``checks`` without the "robot links not checked" ones: what the point-sphere model
    alone decides (``isocert sensitivity`` ranks sensing settings by it; its own status
    stays INCOMPLETE because the links were not checked)."""
    return [c for c in checks if c.name.rsplit("/", 1)[-1] != LINKS_CHECK]


def human_checks(results: Mapping[str, Any]) -> list[Check]:
    """The human motion the verdict rests on is plausible and tracked where it matters:
    no region faster than a person can move, no tracking-gap placeholder while a zcbf run's
    filter was active (``MAX_GAP_IN_ACTIVE_WINDOW_S``)."""
    human = results.get("human") or {}
    out = []
    speeds = human.get("speeds") or []
    bad = [h for h in speeds if h.get("implausible")]
    if bad:
        worst = max(bad, key=lambda h: float(h["peak_speed_m_s"]))
        msg = (
            f"Human motion: {', '.join(str(h['region']) for h in bad)} moves faster than "
            f"{_g(float(worst['limit_m_s']))} m/s for longer than a blink (peak "
            f"{_g(float(worst['peak_speed_m_s']))} m/s on {worst['region']}, "
            f"{float(worst['longest_above_limit_s']):.3g} s above): no person moves so; check "
            "the motion's unit, rate and placement."
        )
        numbers = {
            "peak_speed_m_s": float(worst["peak_speed_m_s"]),
            "limit_m_s": float(worst["limit_m_s"]),
        }
        out.append(_check("human motion", "speed", False, msg, numbers, checked=False))
    elif speeds:
        peak = max(float(h["peak_speed_m_s"]) for h in speeds)
        msg = f"Human motion: peak speed {_g(peak)} m/s, within what a person can do."
        out.append(_check("human motion", "speed", True, msg, {"peak_speed_m_s": peak}))
    gaps = [
        (str(r["name"]), g)
        for r in results["runs"]
        if r["method"] == "zcbf"
        for g in r.get("human_gaps_in_active_window") or []
        if float(g["active_overlap_s"]) > MAX_GAP_IN_ACTIVE_WINDOW_S
    ]
    if gaps:
        listed = "; ".join(
            f"{g['region']} {float(g['start_s']):.2f}-{float(g['end_s']):.2f} s in {run}"
            for run, g in gaps[:5]
        )
        more = f" and {len(gaps) - 5} more" if len(gaps) > 5 else ""
        msg = (
            f"Human motion: tracking gaps longer than the take's max_gap_s overlap the time "
            f"the filter was active ({listed}{more}): the checks there rest on placeholder "
            "positions, not on the recording. Choose a take or placement without gaps there."
        )
        numbers = {"gaps": len(gaps)}
        out.append(_check("human motion", "tracking gaps", False, msg, numbers, checked=False))
    return out


def run_checks(results: Mapping[str, Any] | None) -> list[Check]:
    """Invariance, contact energy per region and sustained contacts, for every run."""
    if results is None:
        msg = (
            "No results.json: nothing was simulated, so forward invariance, contact energy "
            "and sustained contacts were not checked (run `isocert simulate`)."
        )
        return [_missing(f, "runs", msg) for f in RUN_FAMILIES]
    unfiltered = results["settings"]["safety"]["filter"] == "none"
    runs = results["runs"]
    out: list[Check] = []
    if not any(r["method"] == "zcbf" for r in runs):
        methods = ", ".join(r["name"] for r in runs) or "none"
        msg = (
            f"No zcbf run in results.json (runs: {methods}), so the safety filter's "
            "invariance, contact energy and sustained contacts were not checked; add zcbf "
            "to sim.methods."
        )
        out += [_missing(f, "zcbf", msg) for f in RUN_FAMILIES]
    for r in runs:
        zcbf = r["method"] == "zcbf"
        out.append(_task_check(r, zcbf))
        out.append(_exposure_check(r, zcbf))
        out += _run_checks(r, decisive=zcbf, unfiltered=zcbf and unfiltered)
        out += _links_check(r, zcbf)
    out += human_checks(results)
    return out


# ---------------------------------------------------------------------------------------------
# The forward-invariance certificate (certificate.json) and the stress test (stress.json)

CERTIFY_COMMAND = "isocert certify CELL --out DIR"
STRESS_COMMAND = "isocert stress CELL --out DIR"


def _not_run(family: str, what: str, command: str, *, strict: bool = False) -> Check:
    label = {"certificate": "Forward-invariance certificate", "stress": "Stress test"}[family]
    if strict:
        msg = (
            f"{label} not run: no {what} in the folder, and --strict requires every check "
            f"family; run `{command}` into the results folder and re-render."
        )
        return _check(family, what, False, msg, checked=False)
    msg = (
        f"{label} not run: no {what} in the folder, so it is not part of this verdict "
        f"(neither passed nor failed); run `{command}` into the results folder and re-render."
    )
    return _check(family, what, False, msg, decisive=False, checked=False)


def certificate_checks(
    certificate: Mapping[str, Any] | None, *, strict: bool = False
) -> list[Check]:
    """Per pair and gamma: no sampled state without an admissible qddot (docs/method.md section 8
    item 3), alone or with every row the filter enforces; and the coverings used lie in S.
    Absent: "not run" (with ``strict``: a missing check, INCOMPLETE)."""
    if certificate is None:
        return [_not_run("certificate", "certificate.json", CERTIFY_COMMAND, strict=strict)]
    from isocert.evidence.certify_checks import (
        closed_loop_checks,  # the closed loop decides (issue 13)
    )

    out = closed_loop_checks(certificate, _check)
    zcbf_decides = not out  # an old certificate.json without a closed-loop part
    for r in certificate["results"]:
        name = f"{r['pair']}/gamma{float(r['gamma']):g}"
        # States separating faster than v_up get no row in the filter: not part of the check.
        skip = int(r.get("not_enforced", 0))
        n, bad = int(r["states"]) - skip, int(r["infeasible"])
        joint = r["joint"]
        j_bad, multi = int(joint["infeasible"]), int(joint["multi_row_states"])
        fallback = int(joint["fallback_states"])
        head = f"Certificate, {r['pair']} at gamma {float(r['gamma']):g} 1/s"
        if n == 0:
            msg = (
                f"{head}: no state could be drawn near the covering boundary within 0 < d <= "
                f"max_distance ({r['skipped_draws']} draws skipped), so feasibility was not "
                "sampled; re-run `isocert certify` with more samples or a larger distance."
            )
            out.append(
                _check(
                    "certificate", name, False, msg, {"states": 0},
                    checked=False, decisive=zcbf_decides,
                )
            )  # fmt: skip
            continue
        margin = float(r["min_margin_per_s"])
        rows = (
            f"with every row the filter enforces: {j_bad} of {multi} multi-row states "
            f"infeasible; {fallback} fallback states"
        )
        msg = (
            f"{head}: {bad} of {n} sampled near-boundary states ({100 * bad / n:.1f} %) have "
            f"no admissible qddot within the joint bounds (worst margin {margin:+.3g} 1/s; "
            f"{rows}; {skip} states beyond v_up, where no row is enforced, not counted)"
        )
        ok = bad == 0 and j_bad == 0
        msg += "." if ok else "; there the filter's QP is infeasible and h > 0 cannot be kept."
        numbers = {
            "gamma_per_s": float(r["gamma"]),
            "states": n,
            "infeasible": bad,
            "fraction_infeasible": bad / n,
            "min_margin_per_s": margin,
            "multi_row_states": multi,
            "joint_infeasible": j_bad,
            "fallback_states": fallback,
            "not_enforced": skip,
            "skipped_draws": int(r["skipped_draws"]),
        }
        if not zcbf_decides:
            msg = "ZCBF-only (not decisive; the closed loop decides): " + msg
        out.append(_check("certificate", name, ok, msg, numbers, decisive=zcbf_decides))
    cov = certificate["coverings"]
    n_cov, n_out, low = int(cov["checked"]), int(cov["outside_points"]), cov["min_coverage"]
    low_txt = f"lowest coverage {100 * float(low):.2f} % of S" if low is not None else "none"
    msg = (
        f"Certificate: {_plural(n_cov, 'covering')} used by the sampled states checked: {n_out} "
        "boundary "
        f"samples outside S ({low_txt})"
        + ("." if n_out == 0 else "; an ellipse leaves S, so h > 0 does not imply safety.")
    )
    numbers = {"coverings": n_cov, "outside_points": n_out, "min_coverage": low}
    out.append(_check("certificate", "coverings", n_out == 0, msg, numbers, checked=n_cov > 0))
    return out


def energy_ratio(energy_J: float, e_max_J: float) -> float:
    """E / E_max; inf for any energy where E_max = 0 (no contact permitted)."""
    if e_max_J > 0.0:
        return energy_J / e_max_J
    return 0.0 if energy_J == 0.0 else math.inf


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def stress_checks(stress: Mapping[str, Any] | None, *, strict: bool = False) -> list[Check]:
    """The stress test judged on the samples inside the cell's declared human bound
    (``human.max_speed``, ``human.max_acceleration``: what the cell claims to handle); the
    samples beyond it (``isocert stress --beyond-bound``) are reported in their own group,
    with the same checks, and do not decide. Absent: "not run" (with ``strict``: INCOMPLETE).
    A sample without ``inside_bound`` is judged (fail closed)."""
    if stress is None:
        return [_not_run("stress", "stress.json", STRESS_COMMAND, strict=strict)]
    inside = [o for o in stress["samples"] if o.get("inside_bound", True)]
    beyond = [o for o in stress["samples"] if not o.get("inside_bound", True)]
    out = _stress_group(dict(stress) | {"samples": inside}) + _stress_links(stress)
    if beyond:
        group = _stress_group(dict(stress) | {"samples": beyond})
        peak = max(float(o.get("person_peak_speed_m_s", 0.0)) for o in beyond)
        for c in group:
            msg = (
                f"Outside the declared human motion ({len(beyond)} samples, person up to "
                f"{_g(peak)} m/s; reported, not deciding): {c.message}"
            )
            out.append(
                Check(
                    c.family, f"beyond bound: {c.name}", c.passed, msg, c.numbers,
                    decisive=False, checked=c.checked,
                )
            )  # fmt: skip
    return out


def _stress_links(stress: Mapping[str, Any]) -> list[Check]:
    """The stress runs in the kinematic loop (``settings.plant`` other than ``pybullet``,
    the default of ``isocert stress``) checked no robot link geometry: INCOMPLETE."""
    plant = (stress.get("settings") or {}).get("plant")
    if plant == "pybullet":
        return []
    n = len(stress["samples"])
    how = "the kinematic loop" if plant == "kinematic" else f"plant {plant or 'not recorded'}"
    msg = (
        f"Stress test ({how}, {_plural(n, 'sample')}): {LINKS_NOT_CHECKED}; re-run "
        "`isocert stress CELL --pybullet` into the results folder to check them."
    )
    return [_check("stress", LINKS_CHECK, False, msg, {"samples": n}, checked=False)]


def _stress_group(stress: Mapping[str, Any]) -> list[Check]:
    """Over every sample and gamma of ``stress["samples"]``: per region, the worst contact
    energy is at most E_max; no run has a step outside S. Same test names as
    ``isocert stress``'s JUnit."""
    samples = stress["samples"]
    runs = [(int(o["index"]), r) for o in samples for r in o["runs"]]
    if not runs:
        msg = (
            "Stress test: no sample inside the cell's declared human bound (human.max_speed, "
            "human.max_acceleration); re-run `isocert stress` with --samples >= 1."
        )
        return [_check("stress", "samples", False, msg, checked=False)]
    replay = {int(w["index"]): str(w["file"]) for w in stress["worst"]}
    out = _stress_coverage(runs, len(samples))
    regions = list(dict.fromkeys(g["id"] for _, r in runs for g in r["regions"]))
    for rid in regions:
        rows = [(i, r, g) for i, r in runs for g in r["regions"] if g["id"] == rid]
        over = [x for x in rows if float(x[2]["worst_energy_J"]) > float(x[2]["e_max_J"])]
        i, r, g = max(
            rows,
            key=lambda x: (
                energy_ratio(float(x[2]["worst_energy_J"]), float(x[2]["e_max_J"])),
                float(x[2]["worst_energy_J"]),
                -x[0],
            ),
        )
        e, e_max = float(g["worst_energy_J"]), float(g["e_max_J"])
        ratio = energy_ratio(e, e_max)
        ok = not over
        where = f"sample {i} at gamma {float(r['gamma']):g} 1/s"
        if i in replay and e > 0.0:
            where += f", replay `isocert simulate {replay[i]}`"
        msg = (
            f"Stress test, {rid} over {_plural(len(samples), 'sample')} ({len(rows)} runs): worst "
            "contact "
            f"energy {_g(e)} J {'<=' if ok else '>'} E_max {_g(e_max)} J ({ratio:.2f} E_max, "
            f"{where}); {len(over)} of {len(rows)} runs over E_max."
        )
        numbers = {
            "worst_energy_J": e,
            "e_max_J": e_max,
            "energy_ratio": _finite(ratio),
            "worst_sample": i,
            "gamma_per_s": float(r["gamma"]),
            "runs": len(rows),
            "runs_over_e_max": len(over),
        }
        out.append(_check("stress", f"{rid}: worst contact energy <= E_max", ok, msg, numbers))
    outside = [(i, r) for i, r in runs if int(r["steps_outside_safe_set"]) > 0]
    steps = sum(int(r["steps_outside_safe_set"]) for _, r in outside)
    margins = [
        float(r["worst_safe_set_margin_m_s"])
        for _, r in runs
        if r["worst_safe_set_margin_m_s"] is not None
    ]
    worst_margin = min(margins) if margins else None
    totals = {k: sum(int(r[k]) for _, r in runs) for k in ("infeasible_steps", "fallback_steps")}
    sustained = sum(int(r["sustained_contacts"]) for _, r in runs)
    ctrl = (
        f"controller: {totals['infeasible_steps']} infeasible and {totals['fallback_steps']} "
        f"fallback steps in all; {_plural(sustained, 'sustained contact')}"
    )
    m_txt = f"worst margin {worst_margin:+.3g} m/s" if worst_margin is not None else "never active"
    if outside:
        i, r = max(outside, key=lambda x: (int(x[1]["steps_outside_safe_set"]), -x[0]))
        most = f"most in sample {i} at gamma {float(r['gamma']):g} 1/s"
        if i in replay:
            most += f", replay `isocert simulate {replay[i]}`"
        msg = (
            f"Stress test: {len(outside)} of {len(runs)} runs have active steps outside S "
            f"({steps} steps, "
            f"{most}; {m_txt}; {ctrl})."
        )
    else:
        msg = f"Stress test: 0 of {len(runs)} runs have an active step outside S ({m_txt}; {ctrl})."
    numbers = {
        "runs": len(runs),
        "runs_outside_safe_set": len(outside),
        "steps_outside_safe_set": steps,
        "worst_safe_set_margin_m_s": worst_margin,
        "infeasible_steps": totals["infeasible_steps"],
        "fallback_steps": totals["fallback_steps"],
        "sustained_contacts": sustained,
    }
    name = "forward invariance: no step outside S"
    out.append(_check("stress", name, not outside, msg, numbers))
    out.append(_stress_sustained(runs, len(samples)))
    return out


def _stress_coverage(runs: list[tuple[int, Mapping[str, Any]]], samples: int) -> list[Check]:
    """A stress test whose runs never met the person, or never finished a task cycle,
    tested nothing: INCOMPLETE, never PASS."""
    active = sum(int(r.get("active_steps", 0)) > 0 for _, r in runs)
    done = sum(bool(r.get("completed", False)) for _, r in runs)
    numbers = {"runs": len(runs), "runs_with_exposure": active, "runs_completed": done}
    out = []
    if active == 0:
        msg = (
            f"Stress test: in none of {len(runs)} runs over {_plural(samples, 'sample')} did "
            "the person come within d_max of the robot: the stress test tests nothing."
        )
        out.append(_check("stress", "exposure", False, msg, numbers, checked=False))
    if done == 0:
        msg = (
            f"Stress test: none of {len(runs)} runs completed its task cycle: the horizon "
            "(--duration) is shorter than the task, or the robot could not move."
        )
        out.append(_check("stress", "task", False, msg, numbers, checked=False))
    if not out:
        msg = (
            f"Stress test: {active} of {len(runs)} runs met the person, {done} completed "
            "their task cycle."
        )
        out.append(_check("stress", "coverage", True, msg, numbers))
    return out


def _stress_sustained(runs: list[tuple[int, Mapping[str, Any]]], samples: int) -> Check:
    """FAIL on any sustained contact of the stress runs, as in the main verdict: it is
    quasi-static and a kinematic simulation cannot measure its force."""
    hit = [(i, r) for i, r in runs if int(r["sustained_contacts"]) > 0]
    total = sum(int(r["sustained_contacts"]) for _, r in hit)
    if hit:
        i, r = max(hit, key=lambda x: (int(x[1]["sustained_contacts"]), -x[0]))
        msg = (
            f"Stress test: {_plural(total, 'sustained contact')} (longer than "
            f"{SUSTAINED_CONTACT_S:g} s) in "
            f"{len(hit)} of {len(runs)} runs, most in sample {i} at gamma "
            f"{float(r['gamma']):g} 1/s: sustained contact is quasi-static and a kinematic "
            "simulation cannot measure its force."
        )
    else:
        msg = (
            f"Stress test: no contact longer than {SUSTAINED_CONTACT_S:g} s in "
            f"{len(runs)} runs over {_plural(samples, 'sample')}."
        )
    numbers = {
        "runs": len(runs),
        "runs_with_sustained_contacts": len(hit),
        "sustained_contacts": total,
        "sustained_threshold_s": SUSTAINED_CONTACT_S,
    }
    return _check("stress", "no sustained contact", not hit, msg, numbers)


# ---------------------------------------------------------------------------------------------
# The verdict


def decide(
    results: Mapping[str, Any] | None,
    analysis: Mapping[str, Any] | None = None,
    *,
    certificate: Mapping[str, Any] | None = None,
    stress: Mapping[str, Any] | None = None,
    strict: bool = False,
) -> Verdict:
    """The verdict from the loaded results.json, analysis.json and the optional
    certificate.json and stress.json (any may be None).

    ``strict`` (CI): a certificate or stress test that was not run makes the verdict
    INCOMPLETE instead of being listed as not run, and a limit more permissive than the
    standard without a justification fails."""
    limits = (results or {}).get("limits") or (analysis or {}).get("limits")
    checks = limit_checks(limits) + override_checks(limits, strict=strict)
    checks += covering_checks(analysis) + run_checks(results)
    checks += certificate_checks(certificate, strict=strict)
    checks += stress_checks(stress, strict=strict)
    order = {f: i for i, f in enumerate(FAMILIES)}
    checks.sort(key=lambda c: order[c.family])  # stable: keeps run order inside a family
    return verdict_of(checks, unfiltered=_unfiltered(results), strict=strict)


def _unfiltered(results: Mapping[str, Any] | None) -> bool:
    return results is not None and results["settings"]["safety"]["filter"] == "none"


def verdict_of(
    checks: Iterable[Check], *, unfiltered: bool = False, strict: bool = False
) -> Verdict:
    """Status and reasons from the checks (FAIL > INCOMPLETE > PASS)."""
    checks = tuple(checks)
    decisive = [c for c in checks if c.decisive]
    failed = [c for c in decisive if c.checked and not c.passed]
    missing = [c for c in decisive if not c.checked]
    reasons: list[str] = []
    if unfiltered:
        reasons.append(
            "safety.filter is none: the zcbf runs ran without the safety filter, and their "
            "contact energies decide the verdict."
        )
    # One sentence per missing file or run, not one per family it blocks.
    missing_msgs = list(dict.fromkeys(c.message for c in missing))
    if failed:
        status: Status = "FAIL"
        reasons += [c.message for c in failed] + missing_msgs
    elif missing or not decisive:
        status = "INCOMPLETE"
        reasons += missing_msgs or ["No check could be made."]
        n_ok = sum(c.checked for c in decisive)
        if n_ok:
            reasons.append(f"The {n_ok} checks that could be made passed.")
    else:
        status = "PASS"
        reasons += _pass_reasons(decisive)
    reasons += [c.message for c in checks if c.outcome == "not run"]
    return Verdict(status == "PASS", status, tuple(reasons), checks, strict)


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


def _pass_reasons(checks: Sequence[Check]) -> list[str]:
    """The deciding numbers of a PASS: worst energy, invariance, contacts per run; totals."""
    out = []
    fam = {f: [c for c in checks if c.family == f] for f in FAMILIES}
    runs = list(dict.fromkeys(c.name for c in fam["invariance"]))
    for run in runs:
        energy = [c for c in fam["contact energy"] if c.name.split("/")[0] == run]
        if energy:
            worst = max(energy, key=lambda c: float(c.numbers["energy_ratio"] or 0.0))
            out.append(worst.message)
        out += [c.message for c in fam["invariance"] + fam["sustained contact"] if c.name == run]
    if fam["covering"]:
        n = len(fam["covering"])
        low = min(float(c.numbers["coverage"] or 0.0) for c in fam["covering"])
        which = "The covering lies" if n == 1 else f"All {n} coverings lie"
        out.append(
            f"{which} inside S (0 boundary samples outside; lowest coverage {100 * low:.2f} %)."
        )
    for family in OPTIONAL_FAMILIES:
        out += [c.message for c in fam[family]]
    out += [c.message for c in fam["limit overrides"] if c.warning]
    if fam["region limits"]:
        n = len(fam["region limits"])
        which = (
            "The limits of the region agree" if n == 1 else f"The limits of all {n} regions agree"
        )
        out.append(f"{which} with eqs. 1, 3 and 5.")
    return out
