"""Body-region limits for power and force limiting (ISO/TS 15066 Annex A; paper eqs. 1-5):
the records and the equations, pure (no file IO).

The Annex A data ship in ``isocert.body_regions/iso_ts_15066.yaml`` with published units; they
are read and converted to SI once, in :func:`isocert.model.regions_data.load_body_regions`.
The limits of one region of a cell are :mod:`isocert.model.pfl_limits`. Everything here is SI:
kg, N, N/m, Pa, m/s, J, m^2.

Equations (``docs/method.md`` section 1):

    m_r   = M/2 + m_l                  (4)  ISO simplification of the robot's effective mass
    mu    = (1/m_h + 1/m_r)^-1         (3)  reduced mass of the two-body contact
    v_PFL = F_max / sqrt(mu k)         (5)
    E_max = F_max^2 / (2 k)            (1)
    v_P   = p_max A / sqrt(mu k)            pressure-based limit for contact area A
    F_p   = p_max A                         force at which the contact reaches p_max
    v_PFL = min(F_max, F_p) / sqrt(mu k)    with a contact area: force- or pressure-bound
    E_max = min(F_max, F_p)^2 / (2 k)       the energy of the binding limit

p_max is the Table A.2 pressure of the region's strictest specific area (or a named one);
for transient contact it is transient_factor (2) x the quasi-static value, 0 where transient
contact is not permissible.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

from isocert.errors import ModelError

Contact = Literal["transient", "quasi_static"]
CONTACT_TYPES: tuple[str, ...] = ("transient", "quasi_static")

OVERRIDE_SOURCE = "cell file override"
ISO_ROBOT_MASS_SOURCE = "ISO/TS 15066 simplification m_r = M/2 + m_l (paper eq. 4)"


@dataclass(frozen=True)
class SourcedValue:
    """A published value, converted to SI, with where it comes from.

    Attributes:
        value: the value in SI ``unit``.
        unit: SI unit of ``value`` ("kg", "N/m", "N", "Pa", "J").
        sources: provenance mark, "2+" (two or more independent public sources) or "1".
        table: the Annex A table, e.g. "A.3".
        edition: e.g. "ISO/TS 15066:2016".
        published_value: the value as published, in ``published_unit``.
        published_unit: e.g. "N/mm".
    """

    value: float
    unit: str
    sources: str
    table: str
    edition: str
    published_value: float
    published_unit: str

    def source(self) -> str:
        """Human-readable source, e.g. ``ISO/TS 15066:2016 Table A.3 (2+)``."""
        return f"{self.edition} Table {self.table} ({self.sources})"


@dataclass(frozen=True)
class BodyArea:
    """A specific body area of Table A.2 (pressure limit).

    Attributes:
        number: its row number in Table A.2 (1-29).
        key: snake_case key, e.g. "forefinger_pad_dominant".
        name: e.g. "forefinger pad, dominant".
        region: key of the body region it belongs to.
        pressure_quasi_static: permissible quasi-static pressure, Pa.
    """

    number: int
    key: str
    name: str
    region: str
    pressure_quasi_static: SourcedValue


@dataclass(frozen=True)
class BodyRegion:
    """A body region of Annex A.

    Attributes:
        key: snake_case key, e.g. "hands_and_fingers".
        name: e.g. "hands and fingers".
        effective_mass: m_h, kg (Table A.3).
        stiffness: spring constant k, N/m (Table A.3).
        force_quasi_static: permissible quasi-static force, N (Table A.2).
        transient_permissible: False for skull/forehead and face (clause A.3.2).
        transient_factor: multiplier of the quasi-static force and pressure for transient contact.
        published_energy: Table A.4 energy, J, or None where no public source gives one.
        areas: the region's specific areas of Table A.2, in table order.
    """

    key: str
    name: str
    effective_mass: SourcedValue
    stiffness: SourcedValue
    force_quasi_static: SourcedValue
    transient_permissible: bool
    transient_factor: float
    published_energy: SourcedValue | None
    areas: tuple[BodyArea, ...]

    @property
    def force_transient_N(self) -> float:
        """Permissible transient force, N: factor x quasi-static, 0 where not permissible."""
        if not self.transient_permissible:
            return 0.0
        return self.transient_factor * self.force_quasi_static.value

    def permissible_force_N(self, contact: str) -> float:
        """Permissible force for ``contact`` ('transient' | 'quasi_static'), N."""
        check_contact(contact)
        if contact == "quasi_static":
            return self.force_quasi_static.value
        return self.force_transient_N


@dataclass(frozen=True)
class Override:
    """A limit of the cell compared with the standard's value.

    Attributes:
        quantity: "force_N", "stiffness_N_per_m" or "human_mass_kg".
        value: the cell's value, SI.
        standard: the Annex A value for this region and contact type, SI; None for a region
            given fully inline (nothing to compare with).
        unit: SI unit of both.
        more_permissive: True if the cell's value allows a higher v_PFL or E_max than the
            standard's (a larger force, a softer spring, a lighter body region); None when
            there is no standard value to compare with.
    """

    quantity: str
    value: float
    standard: float | None
    unit: str
    more_permissive: bool | None

    def text(self) -> str:
        sym = {"force_N": "F_max", "stiffness_N_per_m": "k", "human_mass_kg": "m_h"}
        name = sym.get(self.quantity, self.quantity)
        if self.standard is None:
            return (
                f"{name} = {self.value:g} {self.unit} given inline, with no ISO/TS 15066 "
                "value to compare with"
            )
        rel = "above" if self.quantity == "force_N" else "below"
        if not self.more_permissive:
            return (
                f"{name} = {self.value:g} {self.unit} (ISO/TS 15066: {self.standard:g} {self.unit})"
            )
        return (
            f"{name} = {self.value:g} {self.unit}, {rel} the ISO/TS 15066 value "
            f"{self.standard:g} {self.unit} ({self.value / self.standard:.3g} x): more "
            "permissive than the standard"
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "quantity": self.quantity,
            "value": self.value,
            "standard": self.standard,
            "unit": self.unit,
            "more_permissive": self.more_permissive,
            "text": self.text(),
        }


@dataclass(frozen=True)
class PressureLimit:
    """The pressure limit of a region for a contact area (ISO/TS 15066 Table A.2).

    Attributes:
        area_m2: A, the effective contact area of the robot part, m^2.
        area_source: where A comes from, e.g. "robot.control_points[0] (tool0)".
        body_area: key of the Table A.2 specific area whose pressure is used.
        body_area_name: its name, e.g. "forearm muscle".
        pressure_Pa: p_max for the contact type, Pa (transient: factor x quasi-static).
        force_N: F_p = p_max A, N.
        source: how p_max was chosen, with its table and provenance.
    """

    area_m2: float
    area_source: str
    body_area: str
    body_area_name: str
    pressure_Pa: float
    force_N: float
    source: str

    def to_json(self) -> dict[str, Any]:
        return {
            "area_m2": self.area_m2,
            "area_source": self.area_source,
            "body_area": self.body_area,
            "body_area_name": self.body_area_name,
            "pressure_Pa": self.pressure_Pa,
            "force_N": self.force_N,
            "source": self.source,
        }


@dataclass(frozen=True)
class RegionLimits:
    """PFL limits of one human region of a cell, all SI.

    Attributes:
        id: the cell's name for this region.
        region: key of the body-region data, or None for a fully inline region.
        contact: 'transient' or 'quasi_static'.
        force_N: F_max, the permissible force for this contact type, N.
        stiffness_N_per_m: k, N/m.
        human_mass_kg: m_h, kg.
        robot_mass_kg: m_r, kg.
        reduced_mass_kg: mu (eq. 3), kg.
        v_pfl_m_s: v_PFL (eq. 5), m/s; 0 where contact is not permissible.
        e_max_J: E_max (eq. 1) from F_max and k, J.
        published_e_max_J: Table A.4 energy for transient contact, J, or None.
        sources: field name -> human-readable source of that field's value.
        overrides: the cell's values of F_max, k, m_h that differ from the standard (or
            every one of a fully inline region), each compared with the standard.
        justification: the cell's text justifying its overrides, or None.
    """

    id: str
    region: str | None
    contact: str
    force_N: float
    stiffness_N_per_m: float
    human_mass_kg: float
    robot_mass_kg: float
    reduced_mass_kg: float
    v_pfl_m_s: float
    e_max_J: float
    published_e_max_J: float | None
    sources: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))
    overrides: tuple[Override, ...] = ()
    justification: str | None = None
    pressure: PressureLimit | None = None

    @property
    def binding(self) -> str:
        """ "pressure" if the pressure-based speed is below the force-based one, else "force"."""
        if self.pressure is not None and self.pressure.force_N < self.force_N:
            return "pressure"
        return "force"

    @property
    def v_pfl_force_m_s(self) -> float:
        """Force-based v_PFL = F_max / sqrt(mu k), m/s (eq. 5)."""
        return pfl_speed(self.force_N, self.reduced_mass_kg, self.stiffness_N_per_m)

    @property
    def v_pfl_pressure_m_s(self) -> float | None:
        """Pressure-based v_P = p_max A / sqrt(mu k), m/s; None without a contact area."""
        if self.pressure is None:
            return None
        return pfl_speed(self.pressure.force_N, self.reduced_mass_kg, self.stiffness_N_per_m)

    @property
    def above_standard(self) -> tuple[Override, ...]:
        """Overrides more permissive than the standard, or not comparable with it."""
        return tuple(o for o in self.overrides if o.more_permissive is not False)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict of every field (``sources`` as a plain dict)."""
        return {
            "id": self.id,
            "region": self.region,
            "contact": self.contact,
            "force_N": self.force_N,
            "stiffness_N_per_m": self.stiffness_N_per_m,
            "human_mass_kg": self.human_mass_kg,
            "robot_mass_kg": self.robot_mass_kg,
            "reduced_mass_kg": self.reduced_mass_kg,
            "v_pfl_m_s": self.v_pfl_m_s,
            "e_max_J": self.e_max_J,
            "published_e_max_J": self.published_e_max_J,
            "sources": dict(self.sources),
            "overrides": [o.to_json() for o in self.overrides],
            "justification": self.justification,
            "pressure": None if self.pressure is None else self.pressure.to_json(),
            "v_pfl_force_m_s": self.v_pfl_force_m_s,
            "v_pfl_pressure_m_s": self.v_pfl_pressure_m_s,
            "binding": self.binding,
            "e_max_force_J": max_energy(self.force_N, self.stiffness_N_per_m),
        }


# ---------------------------------------------------------------------------------------------
# Equations


def checked_number(name: str, value: float, unit: str, *, allow_zero: bool) -> float:
    """``value`` as a finite float, > 0 (or >= 0 if ``allow_zero``); else ModelError."""
    bound = ">= 0" if allow_zero else "> 0"
    if isinstance(value, bool):
        raise ModelError(f"{name} must be a number {bound} {unit}, got the boolean {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"{name} must be a number {bound} {unit}, got {value!r}") from None
    if not math.isfinite(x) or x < 0.0 or (x == 0.0 and not allow_zero):
        raise ModelError(
            f"{name} must be a finite number {bound} {unit}, got {value!r}; give it in SI ({unit})"
        )
    return x


def checked_finite(name: str, value: float, inputs: str) -> float:
    """``value`` if finite; ModelError if extreme inputs overflowed float arithmetic."""
    if not math.isfinite(value):
        raise ModelError(
            f"{name} overflowed ({value!r}) for {inputs}; check the units of the inputs"
        )
    return value


def robot_effective_mass_iso(moving_mass_kg: float, payload_kg: float = 0.0) -> float:
    """ISO/TS 15066 effective robot mass m_r = M/2 + m_l (eq. 4), kg.

    Args:
        moving_mass_kg: M, total mass of the robot's moving parts, kg (> 0).
        payload_kg: m_l, effective payload including the tool, kg (>= 0).
    """
    M = checked_number("moving mass M", moving_mass_kg, "kg", allow_zero=False)
    m_l = checked_number("payload m_l", payload_kg, "kg", allow_zero=True)
    return checked_finite("m_r", M / 2.0 + m_l, f"M = {M!r} kg, m_l = {m_l!r} kg")


def reduced_mass(m_h: float, m_r: float) -> float:
    """Reduced mass mu = (1/m_h + 1/m_r)^-1 of the human region and the robot (eq. 3), kg.

    Args:
        m_h: effective mass of the body region, kg (> 0).
        m_r: effective mass of the robot, kg (> 0).
    """
    a = checked_number("human effective mass m_h", m_h, "kg", allow_zero=False)
    b = checked_number("robot effective mass m_r", m_r, "kg", allow_zero=False)
    # a*b/(a+b) equals (1/a + 1/b)^-1 without forming reciprocals of tiny masses.
    mu = a * b / (a + b)
    if not (math.isfinite(mu) and mu > 0.0):
        mu = 1.0 / (1.0 / a + 1.0 / b)
    return checked_finite("mu", mu, f"m_h = {a!r} kg, m_r = {b!r} kg")


def pfl_speed(force_N: float, reduced_mass_kg: float, stiffness_N_per_m: float) -> float:
    """Highest relative speed at contact, v_PFL = F / sqrt(mu k) (eq. 5), m/s.

    Args:
        force_N: F_max, N (>= 0; 0 gives v_PFL = 0, contact not permissible).
        reduced_mass_kg: mu, kg (> 0).
        stiffness_N_per_m: k, N/m (> 0).
    """
    F = checked_number("force F_max", force_N, "N", allow_zero=True)
    mu = checked_number("reduced mass mu", reduced_mass_kg, "kg", allow_zero=False)
    k = checked_number("stiffness k", stiffness_N_per_m, "N/m", allow_zero=False)
    return checked_finite(
        "v_PFL", F / (math.sqrt(mu) * math.sqrt(k)), f"F = {F!r} N, mu = {mu!r} kg, k = {k!r} N/m"
    )


def max_energy(force_N: float, stiffness_N_per_m: float) -> float:
    """Energy stored in the body spring at F_max, E_max = F^2 / (2 k) (eq. 1), J.

    Args:
        force_N: F_max, N (>= 0).
        stiffness_N_per_m: k, N/m (> 0).
    """
    F = checked_number("force F_max", force_N, "N", allow_zero=True)
    k = checked_number("stiffness k", stiffness_N_per_m, "N/m", allow_zero=False)
    return checked_finite("E_max", F * F / (2.0 * k), f"F = {F!r} N, k = {k!r} N/m")


def pressure_speed(
    pressure_Pa: float, area_m2: float, reduced_mass: float, stiffness: float
) -> float:
    """Pressure-based speed limit v_P = p_max A / sqrt(mu k), m/s.

    The governing limit is min(v_PFL, v_P).

    Args:
        pressure_Pa: p_max, Pa (>= 0).
        area_m2: contact area A, m^2 (> 0).
        reduced_mass: mu, kg (> 0).
        stiffness: k, N/m (> 0).
    """
    p = checked_number("pressure p_max", pressure_Pa, "Pa", allow_zero=True)
    A = checked_number("contact area A", area_m2, "m^2", allow_zero=False)
    mu = checked_number("reduced mass mu", reduced_mass, "kg", allow_zero=False)
    k = checked_number("stiffness k", stiffness, "N/m", allow_zero=False)
    return checked_finite(
        "v_P",
        p * A / (math.sqrt(mu) * math.sqrt(k)),
        f"p = {p!r} Pa, A = {A!r} m^2, mu = {mu!r} kg, k = {k!r} N/m",
    )


def check_contact(contact: str) -> None:
    """ModelError unless ``contact`` is one of ``CONTACT_TYPES``."""
    if contact not in CONTACT_TYPES:
        raise ModelError(
            f"contact must be one of {', '.join(CONTACT_TYPES)}, got {contact!r}; "
            "use 'transient' for a free-space impact, 'quasi_static' for a clamping contact"
        )


__all__ = [
    "CONTACT_TYPES",
    "ISO_ROBOT_MASS_SOURCE",
    "OVERRIDE_SOURCE",
    "BodyArea",
    "BodyRegion",
    "Contact",
    "Override",
    "PressureLimit",
    "RegionLimits",
    "SourcedValue",
    "check_contact",
    "checked_finite",
    "checked_number",
    "max_energy",
    "pfl_speed",
    "pressure_speed",
    "reduced_mass",
    "robot_effective_mass_iso",
]
