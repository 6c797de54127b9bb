"""The PFL limits of one human region of a cell (ISO/TS 15066 Annex A; paper eqs. 1, 3, 5),
from a body region's record and the cell's overrides: pure (the records come from
:mod:`isocert.model.regions_data`). All SI: kg, N, N/m, Pa, m/s, J, m^2.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import MappingProxyType
from typing import Any

from isocert.errors import ModelError
from isocert.model.regions import (
    ISO_ROBOT_MASS_SOURCE,
    OVERRIDE_SOURCE,
    BodyRegion,
    Override,
    PressureLimit,
    RegionLimits,
    check_contact,
    checked_finite,
    checked_number,
    max_energy,
    pfl_speed,
    reduced_mass,
)


def pressure_limit(
    region: BodyRegion,
    contact: str,
    area_m2: float,
    *,
    area_source: str = "contact area",
    body_area: str | None = None,
) -> PressureLimit:
    """F_p = p_max A of ``region`` for ``contact``: p_max of the named Table A.2 area, or of
    the region's strictest area (the lowest pressure); transient: factor x quasi-static, and
    0 where transient contact is not permissible.

    Raises:
        ModelError: ``body_area`` is not an area of the region, or ``area_m2`` is not > 0.
    """
    check_contact(contact)
    A = checked_number("contact area A", area_m2, "m^2", allow_zero=False)
    if body_area is not None:
        named = [a for a in region.areas if a.key == body_area]
        if not named:
            keys = ", ".join(a.key for a in region.areas)
            raise ModelError(f"{body_area!r} is not a Table A.2 area of {region.key}; use {keys}")
        area, how = named[0], "named in the cell"
    else:
        area = min(region.areas, key=lambda a: a.pressure_quasi_static.value)
        how = f"the strictest of the {len(region.areas)} areas of {region.name}"
    p_qs = area.pressure_quasi_static
    if contact == "quasi_static":
        p, factor = p_qs.value, "quasi-static"
    elif region.transient_permissible:
        p = region.transient_factor * p_qs.value
        factor = f"{region.transient_factor:g} x quasi-static, transient (clause A.3.2)"
    else:
        p, factor = 0.0, "0: transient contact is not permissible (clause A.3.2)"
    source = (
        f"{p_qs.source()}, area {area.number} {area.name} ({how}), "
        f"{p_qs.published_value:g} {p_qs.published_unit} quasi-static; {factor}"
    )
    F_p = checked_finite("F_p", p * A, f"p = {p!r} Pa, A = {A!r} m^2")
    return PressureLimit(A, area_source, area.key, area.name, p, F_p, source)


def _with_robot_mass(
    base: dict[str, Any],
    sources: dict[str, str],
    robot_mass_kg: float,
    robot_mass_source: str,
    **extra: Any,
) -> RegionLimits:
    """Complete ``base`` (id .. e_max) with m_r, mu and v_PFL (eqs. 3, 5)."""
    m_r = checked_number("robot effective mass m_r", robot_mass_kg, "kg", allow_zero=False)
    mu = reduced_mass(base["human_mass_kg"], m_r)
    pressure = extra.get("pressure")
    F = base["force_N"] if pressure is None else min(base["force_N"], pressure.force_N)
    v = pfl_speed(F, mu, base["stiffness_N_per_m"])
    sources = dict(sources)
    sources["robot_mass_kg"] = robot_mass_source
    sources["reduced_mass_kg"] = "eq. 3: mu = (1/m_h + 1/m_r)^-1"
    sources["v_pfl_m_s"] = sources.get("v_pfl_m_s", "eq. 5: v_PFL = F_max / sqrt(mu k)")
    return RegionLimits(
        **base,
        robot_mass_kg=m_r,
        reduced_mass_kg=mu,
        v_pfl_m_s=v,
        sources=MappingProxyType(sources),
        **extra,
    )


def limits_for_region(
    id: str,
    body: BodyRegion | None,
    *,
    contact: str,
    robot_mass_kg: float,
    force_N: float | None = None,
    stiffness_N_per_m: float | None = None,
    human_mass_kg: float | None = None,
    robot_mass_source: str = ISO_ROBOT_MASS_SOURCE,
    justification: str | None = None,
    contact_area_m2: float | None = None,
    contact_area_source: str = "contact area",
    body_area: str | None = None,
    region_keys: Sequence[str] = (),
) -> RegionLimits:
    """PFL limits of one human region of a cell (eqs. 1, 3, 5).

    Args:
        id: the cell's name for the region (kept in outputs).
        body: the Annex A body region (``isocert.model.regions_data.get_region``), or None
            for a fully inline region (then ``force_N``, ``stiffness_N_per_m`` and
            ``human_mass_kg`` are all required).
        contact: 'transient' (F_max = 2 x quasi-static, 0 where not permissible) or
            'quasi_static' (F_max = the Table A.2 force).
        robot_mass_kg: m_r, kg (> 0), e.g. from :func:`robot_effective_mass_iso`.
        force_N: override of F_max, N, used as is: it is the permissible force for ``contact``.
        stiffness_N_per_m: override of k, N/m.
        human_mass_kg: override of m_h, kg.
        robot_mass_source: how ``robot_mass_kg`` was obtained (recorded in ``sources``).
        justification: the cell's reason for values more permissive than the standard.
        contact_area_m2: A, the effective contact area of the robot part, m^2; with it the
            pressure limit of Table A.2 applies too (``pressure_limit``): v_PFL and E_max
            are those of min(F_max, p_max A). Needs a body-region key.
        contact_area_source: where A comes from (recorded).
        body_area: a Table A.2 area of the region whose pressure is used; default: the
            region's strictest area.
        region_keys: the known body-region keys, named in the error for an inline region
            with a limit missing.

    Every override is compared with the standard's value (``RegionLimits.overrides``).
    """
    check_contact(contact)
    overrides = {
        "force_N": force_N,
        "stiffness_N_per_m": stiffness_N_per_m,
        "human_mass_kg": human_mass_kg,
    }
    sources: dict[str, str] = {k: OVERRIDE_SOURCE for k, v in overrides.items() if v is not None}
    published: float | None = None
    compared: list[Override] = []
    region_key = None if body is None else body.key
    if body is None:
        if force_N is None or stiffness_N_per_m is None or human_mass_kg is None:
            missing = [k for k, v in overrides.items() if v is None]
            raise ModelError(
                f"region {id!r} has no body-region key, so its limits must be given inline; "
                f"missing: {', '.join(missing)} (or set region to one of "
                f"{', '.join(region_keys)})"
            )
        F = checked_number(f"region {id!r} force", force_N, "N", allow_zero=False)
        k = checked_number(f"region {id!r} stiffness", stiffness_N_per_m, "N/m", allow_zero=False)
        m_h = checked_number(f"region {id!r} mass", human_mass_kg, "kg", allow_zero=False)
        compared = [
            Override("force_N", F, None, "N", None),
            Override("stiffness_N_per_m", k, None, "N/m", None),
            Override("human_mass_kg", m_h, None, "kg", None),
        ]
    else:
        r = body
        if force_N is not None:
            F = checked_number(f"region {id!r} force", force_N, "N", allow_zero=False)
        elif contact == "quasi_static":
            F = r.force_quasi_static.value
            sources["force_N"] = r.force_quasi_static.source() + ", quasi-static"
        elif r.transient_permissible:
            F = r.force_transient_N
            sources["force_N"] = (
                f"{r.transient_factor:g} x quasi-static {r.force_quasi_static.source()}, "
                "transient (clause A.3.2)"
            )
        else:
            F = 0.0
            note = (
                f"transient contact is not permissible for {r.name} "
                f"({r.force_quasi_static.edition} clause A.3.2)"
            )
            sources["force_N"] = f"0 N: {note}"
            sources["v_pfl_m_s"] = f"0 m/s: {note}"
            sources["e_max_J"] = f"0 J: {note}"
        if stiffness_N_per_m is not None:
            k = checked_number(
                f"region {id!r} stiffness", stiffness_N_per_m, "N/m", allow_zero=False
            )
        else:
            k = r.stiffness.value
            sources["stiffness_N_per_m"] = r.stiffness.source()
        if human_mass_kg is not None:
            m_h = checked_number(f"region {id!r} mass", human_mass_kg, "kg", allow_zero=False)
        else:
            m_h = r.effective_mass.value
            sources["human_mass_kg"] = r.effective_mass.source()
        if contact == "transient" and r.published_energy is not None:
            published = r.published_energy.value
            sources["published_e_max_J"] = r.published_energy.source()
        compared = _compare(r, contact, force_N, stiffness_N_per_m, human_mass_kg)
    pressure = None
    if contact_area_m2 is not None and body is not None:
        pressure = pressure_limit(
            body,
            contact,
            contact_area_m2,
            area_source=contact_area_source,
            body_area=body_area,
        )
    elif body_area is not None and body is None:
        raise ModelError(f"region {id!r}: `area` needs a body-region key (region)")
    F_eff = F
    if pressure is not None and pressure.force_N < F:
        F_eff = pressure.force_N
        note = f"pressure-bound: F_p = p_max A = {pressure.force_N:.4g} N < F_max {F:.4g} N"
        sources["e_max_J"] = f"eq. 1 with F_p: E_max = F_p^2 / (2 k); {note}"
        sources["v_pfl_m_s"] = f"v_P = F_p / sqrt(mu k); {note}"
    sources.setdefault("e_max_J", "eq. 1: E_max = F_max^2 / (2 k)")
    base = {
        "id": id,
        "region": region_key,
        "contact": contact,
        "force_N": F,
        "stiffness_N_per_m": k,
        "human_mass_kg": m_h,
        "e_max_J": max_energy(F_eff, k),
        "published_e_max_J": published,
    }
    return _with_robot_mass(
        base,
        sources,
        robot_mass_kg,
        robot_mass_source,
        overrides=tuple(compared),
        justification=justification,
        pressure=pressure,
    )


def _compare(
    r: BodyRegion, contact: str, force: float | None, k: float | None, m_h: float | None
) -> list[Override]:
    """The cell's overrides against the standard: a larger force, a softer spring or a
    lighter body region raise v_PFL (eq. 5) or E_max (eq. 1), so they are more permissive."""
    out = []
    if force is not None:
        std = r.permissible_force_N(contact)
        out.append(Override("force_N", float(force), std, "N", float(force) > std))
    if k is not None:
        std = r.stiffness.value
        out.append(Override("stiffness_N_per_m", float(k), std, "N/m", float(k) < std))
    if m_h is not None:
        std = r.effective_mass.value
        out.append(Override("human_mass_kg", float(m_h), std, "kg", float(m_h) < std))
    return out


def limits_with_robot_mass(
    limits: RegionLimits,
    robot_mass_kg: float,
    source: str = "configuration-dependent effective mass (u^T J M(q)^-1 J^T u)^-1",
) -> RegionLimits:
    """``limits`` recomputed for another robot mass m_r (mu and v_PFL change; E_max does not).

    Used to report the configuration-dependent effective mass beside the ISO simplification.

    Args:
        limits: limits computed by :func:`region_limits`.
        robot_mass_kg: the other m_r, kg (> 0).
        source: how ``robot_mass_kg`` was obtained (recorded in ``sources``).
    """
    base = {
        "id": limits.id,
        "region": limits.region,
        "contact": limits.contact,
        "force_N": limits.force_N,
        "stiffness_N_per_m": limits.stiffness_N_per_m,
        "human_mass_kg": limits.human_mass_kg,
        "e_max_J": limits.e_max_J,
        "published_e_max_J": limits.published_e_max_J,
    }
    return _with_robot_mass(
        base,
        dict(limits.sources),
        robot_mass_kg,
        source,
        overrides=limits.overrides,
        justification=limits.justification,
        pressure=limits.pressure,
    )


__all__ = ["limits_for_region", "limits_with_robot_mass", "pressure_limit"]
