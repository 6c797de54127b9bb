"""Body-region limits for power and force limiting (ISO/TS 15066 Annex A; paper eqs. 1-5).

The Annex A data ship in ``isocert.body_regions/iso_ts_15066.yaml`` with published units; they
are converted to SI once, in :func:`load_body_regions`. Everything here is SI: kg, N, N/m, Pa,
m/s, J, m^2.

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

import difflib
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.resources import files
from types import MappingProxyType
from typing import Any, Literal

import yaml

from isocert.errors import ModelError

Contact = Literal["transient", "quasi_static"]
CONTACT_TYPES: tuple[str, ...] = ("transient", "quasi_static")

DATA_FILE = "iso_ts_15066.yaml"
OVERRIDE_SOURCE = "cell file override"
ISO_ROBOT_MASS_SOURCE = "ISO/TS 15066 simplification m_r = M/2 + m_l (paper eq. 4)"

# Published unit -> (SI unit, factor to SI), per quantity; anything else in the file is an error.
_UNITS: Mapping[str, Mapping[str, tuple[str, float]]] = {
    "effective_mass": {"kg": ("kg", 1.0)},
    "spring_constant": {"N/mm": ("N/m", 1.0e3), "N/m": ("N/m", 1.0)},
    "force_quasi_static": {"N": ("N", 1.0)},
    "pressure_quasi_static": {"N/cm^2": ("Pa", 1.0e4), "Pa": ("Pa", 1.0)},
    "published_energy": {"J": ("J", 1.0)},
}
_PROVENANCE = ("2+", "1")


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
        _check_contact(contact)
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
    _check_contact(contact)
    A = _number("contact area A", area_m2, "m^2", allow_zero=False)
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
    F_p = _finite("F_p", p * A, f"p = {p!r} Pa, A = {A!r} m^2")
    return PressureLimit(A, area_source, area.key, area.name, p, F_p, source)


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


def _number(name: str, value: float, unit: str, *, allow_zero: bool) -> float:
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


def _finite(name: str, value: float, inputs: str) -> float:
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
    M = _number("moving mass M", moving_mass_kg, "kg", allow_zero=False)
    m_l = _number("payload m_l", payload_kg, "kg", allow_zero=True)
    return _finite("m_r", M / 2.0 + m_l, f"M = {M!r} kg, m_l = {m_l!r} kg")


def reduced_mass(m_h: float, m_r: float) -> float:
    """Reduced mass mu = (1/m_h + 1/m_r)^-1 of the human region and the robot (eq. 3), kg.

    Args:
        m_h: effective mass of the body region, kg (> 0).
        m_r: effective mass of the robot, kg (> 0).
    """
    a = _number("human effective mass m_h", m_h, "kg", allow_zero=False)
    b = _number("robot effective mass m_r", m_r, "kg", allow_zero=False)
    # a*b/(a+b) equals (1/a + 1/b)^-1 without forming reciprocals of tiny masses.
    mu = a * b / (a + b)
    if not (math.isfinite(mu) and mu > 0.0):
        mu = 1.0 / (1.0 / a + 1.0 / b)
    return _finite("mu", mu, f"m_h = {a!r} kg, m_r = {b!r} kg")


def pfl_speed(force_N: float, reduced_mass_kg: float, stiffness_N_per_m: float) -> float:
    """Highest relative speed at contact, v_PFL = F / sqrt(mu k) (eq. 5), m/s.

    Args:
        force_N: F_max, N (>= 0; 0 gives v_PFL = 0, contact not permissible).
        reduced_mass_kg: mu, kg (> 0).
        stiffness_N_per_m: k, N/m (> 0).
    """
    F = _number("force F_max", force_N, "N", allow_zero=True)
    mu = _number("reduced mass mu", reduced_mass_kg, "kg", allow_zero=False)
    k = _number("stiffness k", stiffness_N_per_m, "N/m", allow_zero=False)
    return _finite(
        "v_PFL", F / (math.sqrt(mu) * math.sqrt(k)), f"F = {F!r} N, mu = {mu!r} kg, k = {k!r} N/m"
    )


def max_energy(force_N: float, stiffness_N_per_m: float) -> float:
    """Energy stored in the body spring at F_max, E_max = F^2 / (2 k) (eq. 1), J.

    Args:
        force_N: F_max, N (>= 0).
        stiffness_N_per_m: k, N/m (> 0).
    """
    F = _number("force F_max", force_N, "N", allow_zero=True)
    k = _number("stiffness k", stiffness_N_per_m, "N/m", allow_zero=False)
    return _finite("E_max", F * F / (2.0 * k), f"F = {F!r} N, k = {k!r} N/m")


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
    p = _number("pressure p_max", pressure_Pa, "Pa", allow_zero=True)
    A = _number("contact area A", area_m2, "m^2", allow_zero=False)
    mu = _number("reduced mass mu", reduced_mass, "kg", allow_zero=False)
    k = _number("stiffness k", stiffness, "N/m", allow_zero=False)
    return _finite(
        "v_P",
        p * A / (math.sqrt(mu) * math.sqrt(k)),
        f"p = {p!r} Pa, A = {A!r} m^2, mu = {mu!r} kg, k = {k!r} N/m",
    )


# ---------------------------------------------------------------------------------------------
# Data file


def _bad_data(key_path: str, expected: str) -> ModelError:
    return ModelError(
        f"body-region data isocert.body_regions/{DATA_FILE}: {key_path}: {expected} "
        "(the packaged data file is damaged; reinstall isocert)"
    )


def _mapping(node: object, key_path: str) -> Mapping[str, Any]:
    if not isinstance(node, Mapping):
        raise _bad_data(key_path, f"expected a mapping, got {node!r}")
    return node


def _sourced(node: object, key_path: str, quantity: str) -> SourcedValue:
    m = _mapping(node, key_path)
    missing = [k for k in ("value", "unit", "sources", "table", "edition") if k not in m]
    if missing:
        raise _bad_data(key_path, f"missing {', '.join(missing)}")
    units = _UNITS[quantity]
    unit = m["unit"]
    if unit not in units:
        raise _bad_data(key_path, f"unit {unit!r} is not one of {', '.join(units)}")
    if m["sources"] not in _PROVENANCE:
        raise _bad_data(key_path, f"sources {m['sources']!r} is not one of {_PROVENANCE}")
    raw = m["value"]
    if isinstance(raw, bool) or not isinstance(raw, int | float) or not raw > 0:
        raise _bad_data(key_path, f"value {raw!r} is not a number > 0")
    si_unit, factor = units[unit]
    return SourcedValue(
        value=float(raw) * factor,
        unit=si_unit,
        sources=str(m["sources"]),
        table=str(m["table"]),
        edition=str(m["edition"]),
        published_value=float(raw),
        published_unit=str(unit),
    )


def _region(key: str, node: object, factor: float) -> BodyRegion:
    path = f"regions.{key}"
    m = _mapping(node, path)
    transient = m.get("transient_permissible")
    if not isinstance(transient, bool):
        raise _bad_data(f"{path}.transient_permissible", f"expected true/false, got {transient!r}")
    energy = m.get("published_energy")
    areas_node = m.get("areas")
    if not isinstance(areas_node, list) or not areas_node:
        raise _bad_data(f"{path}.areas", "expected a non-empty list")
    areas = []
    for i, a in enumerate(areas_node):
        apath = f"{path}.areas[{i}]"
        am = _mapping(a, apath)
        areas.append(
            BodyArea(
                number=int(am["number"]),
                key=str(am["key"]),
                name=str(am["name"]),
                region=key,
                pressure_quasi_static=_sourced(
                    am.get("pressure_quasi_static"),
                    f"{apath}.pressure_quasi_static",
                    "pressure_quasi_static",
                ),
            )
        )
    return BodyRegion(
        key=key,
        name=str(m.get("name", key)),
        effective_mass=_sourced(
            m.get("effective_mass"), f"{path}.effective_mass", "effective_mass"
        ),
        stiffness=_sourced(m.get("spring_constant"), f"{path}.spring_constant", "spring_constant"),
        force_quasi_static=_sourced(
            m.get("force_quasi_static"), f"{path}.force_quasi_static", "force_quasi_static"
        ),
        transient_permissible=transient,
        transient_factor=factor,
        published_energy=None
        if energy is None
        else _sourced(energy, f"{path}.published_energy", "published_energy"),
        areas=tuple(areas),
    )


@functools.cache
def load_body_regions() -> Mapping[str, BodyRegion]:
    """The 12 body regions of ISO/TS 15066 Annex A, keyed by snake_case key, values in SI.

    Read once from the packaged ``isocert.body_regions/iso_ts_15066.yaml`` and cached; the
    returned mapping is read-only.
    """
    text = (files("isocert.body_regions") / DATA_FILE).read_text(encoding="utf-8")
    doc = _mapping(yaml.safe_load(text), "(top level)")
    factor = doc.get("transient_factor")
    if isinstance(factor, bool) or not isinstance(factor, int | float) or not factor > 0:
        raise _bad_data("transient_factor", f"expected a number > 0, got {factor!r}")
    regions = _mapping(doc.get("regions"), "regions")
    return MappingProxyType({k: _region(k, v, float(factor)) for k, v in regions.items()})


def get_region(region_key: str) -> BodyRegion:
    """The body region ``region_key``; ModelError listing close matches if there is none."""
    regions = load_body_regions()
    if region_key in regions:
        return regions[region_key]
    query = str(region_key).strip().lower().replace(" ", "_").replace("-", "_")
    # Substring hits catch the short names people type ("hand", "arm") that difflib misses.
    close = [k for k in regions if query and query in k]
    close += difflib.get_close_matches(query, list(regions), n=3, cutoff=0.5)
    close = list(dict.fromkeys(close))
    hint = f"did you mean {', '.join(close)}?" if close else f"known: {', '.join(regions)}"
    raise ModelError(f"unknown body region {region_key!r}; {hint}")


# ---------------------------------------------------------------------------------------------
# Limits of one region of a cell


def _check_contact(contact: str) -> None:
    if contact not in CONTACT_TYPES:
        raise ModelError(
            f"contact must be one of {', '.join(CONTACT_TYPES)}, got {contact!r}; "
            "use 'transient' for a free-space impact, 'quasi_static' for a clamping contact"
        )


def _with_robot_mass(
    base: dict[str, Any],
    sources: dict[str, str],
    robot_mass_kg: float,
    robot_mass_source: str,
    **extra: Any,
) -> RegionLimits:
    """Complete ``base`` (id .. e_max) with m_r, mu and v_PFL (eqs. 3, 5)."""
    m_r = _number("robot effective mass m_r", robot_mass_kg, "kg", allow_zero=False)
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


def region_limits(
    id: str,
    region_key: str | None,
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
) -> RegionLimits:
    """PFL limits of one human region of a cell (eqs. 1, 3, 5).

    Args:
        id: the cell's name for the region (kept in outputs).
        region_key: a key of :func:`load_body_regions`, or None for a fully inline region
            (then ``force_N``, ``stiffness_N_per_m`` and ``human_mass_kg`` are all required).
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

    Every override is compared with the standard's value (``RegionLimits.overrides``).
    """
    _check_contact(contact)
    overrides = {
        "force_N": force_N,
        "stiffness_N_per_m": stiffness_N_per_m,
        "human_mass_kg": human_mass_kg,
    }
    sources: dict[str, str] = {k: OVERRIDE_SOURCE for k, v in overrides.items() if v is not None}
    published: float | None = None
    compared: list[Override] = []
    if region_key is None:
        if force_N is None or stiffness_N_per_m is None or human_mass_kg is None:
            missing = [k for k, v in overrides.items() if v is None]
            raise ModelError(
                f"region {id!r} has no body-region key, so its limits must be given inline; "
                f"missing: {', '.join(missing)} (or set region to one of "
                f"{', '.join(load_body_regions())})"
            )
        F = _number(f"region {id!r} force", force_N, "N", allow_zero=False)
        k = _number(f"region {id!r} stiffness", stiffness_N_per_m, "N/m", allow_zero=False)
        m_h = _number(f"region {id!r} mass", human_mass_kg, "kg", allow_zero=False)
        compared = [
            Override("force_N", F, None, "N", None),
            Override("stiffness_N_per_m", k, None, "N/m", None),
            Override("human_mass_kg", m_h, None, "kg", None),
        ]
    else:
        r = get_region(region_key)
        if force_N is not None:
            F = _number(f"region {id!r} force", force_N, "N", allow_zero=False)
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
            k = _number(f"region {id!r} stiffness", stiffness_N_per_m, "N/m", allow_zero=False)
        else:
            k = r.stiffness.value
            sources["stiffness_N_per_m"] = r.stiffness.source()
        if human_mass_kg is not None:
            m_h = _number(f"region {id!r} mass", human_mass_kg, "kg", allow_zero=False)
        else:
            m_h = r.effective_mass.value
            sources["human_mass_kg"] = r.effective_mass.source()
        if contact == "transient" and r.published_energy is not None:
            published = r.published_energy.value
            sources["published_e_max_J"] = r.published_energy.source()
        compared = _compare(r, contact, force_N, stiffness_N_per_m, human_mass_kg)
    pressure = None
    if contact_area_m2 is not None and region_key is not None:
        pressure = pressure_limit(
            get_region(region_key),
            contact,
            contact_area_m2,
            area_source=contact_area_source,
            body_area=body_area,
        )
    elif body_area is not None and region_key is None:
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


def cell_region_table(
    robot_mass_kg: float,
    robot_mass_source: str = ISO_ROBOT_MASS_SOURCE,
    contact_area_m2: float | None = None,
    contact_area_source: str = "contact area",
) -> list[RegionLimits]:
    """Every body region, transient and quasi-static, at one robot mass m_r and (optionally)
    one contact area: the limits a practitioner's calculator lists, in table order.

    Args:
        robot_mass_kg: m_r, kg (> 0).
        robot_mass_source: how m_r was obtained (recorded).
        contact_area_m2: A, m^2, or None for force-based limits only.
        contact_area_source: where A comes from (recorded).
    """
    return [
        region_limits(
            key,
            key,
            contact=contact,
            robot_mass_kg=robot_mass_kg,
            robot_mass_source=robot_mass_source,
            contact_area_m2=contact_area_m2,
            contact_area_source=contact_area_source,
        )
        for key in load_body_regions()
        for contact in CONTACT_TYPES
    ]


def region_table() -> list[dict[str, Any]]:
    """One JSON-ready row per body region, SI with units in the keys.

    Columns: key, name, human_mass_kg, stiffness_N_per_m, force_quasi_static_N,
    force_transient_N (0 where not permissible), transient_permissible, e_max_J (from the
    transient force and k), e_max_2x_quasi_static_J (E at twice the quasi-static force, for
    comparison with Table A.4 where transient contact is not permissible), published_e_max_J
    (Table A.4 or None), areas (count), provenance (column -> source).
    """
    rows = []
    for r in load_body_regions().values():
        provenance = {
            "human_mass_kg": r.effective_mass.source(),
            "stiffness_N_per_m": r.stiffness.source(),
            "force_quasi_static_N": r.force_quasi_static.source(),
        }
        if r.published_energy is not None:
            provenance["published_e_max_J"] = r.published_energy.source()
        k = r.stiffness.value
        rows.append(
            {
                "key": r.key,
                "name": r.name,
                "human_mass_kg": r.effective_mass.value,
                "stiffness_N_per_m": k,
                "force_quasi_static_N": r.force_quasi_static.value,
                "force_transient_N": r.force_transient_N,
                "transient_permissible": r.transient_permissible,
                "e_max_J": max_energy(r.force_transient_N, k),
                "e_max_2x_quasi_static_J": max_energy(
                    r.transient_factor * r.force_quasi_static.value, k
                ),
                "published_e_max_J": None
                if r.published_energy is None
                else r.published_energy.value,
                "areas": len(r.areas),
                "provenance": provenance,
            }
        )
    return rows


__all__ = [
    "CONTACT_TYPES",
    "BodyArea",
    "BodyRegion",
    "Contact",
    "Override",
    "PressureLimit",
    "RegionLimits",
    "SourcedValue",
    "cell_region_table",
    "get_region",
    "limits_with_robot_mass",
    "load_body_regions",
    "max_energy",
    "pfl_speed",
    "pressure_limit",
    "pressure_speed",
    "reduced_mass",
    "region_limits",
    "region_table",
    "robot_effective_mass_iso",
]
