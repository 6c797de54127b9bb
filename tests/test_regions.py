"""Body-region data (ISO/TS 15066 Annex A) and the PFL equations 1-5."""

from __future__ import annotations

import json
import math
import re
from importlib.resources import files
from pathlib import Path

import pytest

from isocert.errors import ModelError
from isocert.model.pfl_limits import limits_with_robot_mass
from isocert.model.regions import (
    max_energy,
    pfl_speed,
    pressure_speed,
    reduced_mass,
    robot_effective_mass_iso,
)
from isocert.model.regions_data import load_body_regions, region_limits, region_table

EDITION = "ISO/TS 15066:2016"
REGION_KEYS = [
    "skull_and_forehead",
    "face",
    "neck",
    "back_and_shoulders",
    "chest",
    "abdomen",
    "pelvis",
    "upper_arms_and_elbow_joints",
    "lower_arms_and_wrist_joints",
    "hands_and_fingers",
    "thighs_and_knees",
    "lower_legs",
]


def _key(name: str) -> str:
    return name.strip().replace(" ", "_")


def _table_rows(text: str, header_start: str) -> list[list[str]]:
    """Cells of the markdown table whose header row starts with ``header_start``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(header_start))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows


@pytest.fixture(scope="module")
def reference(reference_dir: Path) -> str:
    return (reference_dir / "iso_ts_15066_annex_a.md").read_text(encoding="utf-8")


# --- the data file against the reference note --------------------------------------------------


def test_all_twelve_regions_in_order() -> None:
    assert list(load_body_regions()) == REGION_KEYS


def test_table_a3_matches_reference_in_si(reference: str) -> None:
    rows = _table_rows(reference, "| region | m_h")
    assert len(rows) == 12
    regions = load_body_regions()
    for name, m_h, k, force in rows:
        r = regions[_key(name)]
        assert r.name == name
        assert r.effective_mass.value == pytest.approx(float(m_h))
        assert (r.effective_mass.unit, r.effective_mass.sources) == ("kg", "2+")
        assert r.stiffness.value == pytest.approx(float(k) * 1000.0)  # N/mm -> N/m
        assert (r.stiffness.unit, r.stiffness.published_unit) == ("N/m", "N/mm")
        assert r.stiffness.published_value == pytest.approx(float(k))
        assert r.stiffness.sources == "2+"
        value, mark = re.fullmatch(r"(\d+) \((2\+|1)\)", force).groups()  # type: ignore[union-attr]
        assert r.force_quasi_static.value == pytest.approx(float(value))
        assert (r.force_quasi_static.unit, r.force_quasi_static.sources) == ("N", mark)
        for v in (r.effective_mass, r.stiffness):
            assert (v.table, v.edition) == ("A.3", EDITION)
        assert (r.force_quasi_static.table, r.force_quasi_static.edition) == ("A.2", EDITION)


def test_table_a2_all_29_areas_match_reference_in_si(reference: str) -> None:
    rows = _table_rows(reference, "| # | area")
    assert len(rows) == 29
    areas = {a.number: a for r in load_body_regions().values() for a in r.areas}
    assert sorted(areas) == list(range(1, 30))
    for number, name, region, p, mark in rows:
        a = areas[int(number)]
        assert (a.name, a.region) == (name, _key(region))
        v = a.pressure_quasi_static
        assert v.value == pytest.approx(float(p) * 1.0e4)  # N/cm^2 -> Pa
        assert (v.unit, v.published_unit, v.published_value) == ("Pa", "N/cm^2", float(p))
        assert (v.sources, v.table, v.edition) == (mark, "A.2", EDITION)
    keys = [a.key for a in areas.values()]
    assert len(set(keys)) == 29
    assert all(re.fullmatch(r"[a-z_]+", k) for k in keys)


def test_table_a4_published_energies_match_reference(reference: str) -> None:
    line = next(x for x in reference.splitlines() if x.startswith("Seen in sources:"))
    block = reference[reference.index(line) :].split("\n\n")[0].replace("\n", " ")
    found = re.findall(r"([a-z ]+?) (\d+(?:\.\d+)?) \((2\+|1)\)", block.split(":", 1)[1])
    assert len(found) == 7
    aliases = {
        "upper arms": "upper_arms_and_elbow_joints",
        "lower arms": "lower_arms_and_wrist_joints",
    }
    regions = load_body_regions()
    seen = set()
    for name, value, mark in found:
        key = aliases.get(name.strip(" ,"), _key(name.strip(" ,")))
        e = regions[key].published_energy
        assert e is not None, key
        assert (e.value, e.unit, e.sources, e.table, e.edition) == (
            float(value),
            "J",
            mark,
            "A.4",
            EDITION,
        )
        seen.add(key)
    for key in set(REGION_KEYS) - seen:
        assert regions[key].published_energy is None


def test_transient_not_permissible_only_for_head_and_face() -> None:
    regions = load_body_regions()
    closed = {k for k, r in regions.items() if not r.transient_permissible}
    assert closed == {"skull_and_forehead", "face"}
    for r in regions.values():
        expected = 0.0 if r.key in closed else 2.0 * r.force_quasi_static.value
        assert r.force_transient_N == expected
        assert r.permissible_force_N("transient") == expected
        assert r.permissible_force_N("quasi_static") == r.force_quasi_static.value


def test_lower_arms_stiffness_in_si() -> None:
    assert load_body_regions()["lower_arms_and_wrist_joints"].stiffness.value == 40000.0


def test_loaded_data_is_cached_and_read_only() -> None:
    regions = load_body_regions()
    assert load_body_regions() is regions
    with pytest.raises(TypeError):
        regions["x"] = regions["face"]  # type: ignore[index]


# --- equations: the reference test vectors -----------------------------------------------------


def test_paper_table_1() -> None:
    mu = reduced_mass(2.0, 10.0)
    assert mu == pytest.approx(1.667, abs=5e-4)
    assert pfl_speed(60.0, mu, 40_000.0) == pytest.approx(0.2324, abs=5e-5)
    assert max_energy(60.0, 40_000.0) == pytest.approx(0.045, abs=5e-7)


def test_paper_arm_through_region_limits() -> None:
    lim = region_limits(
        "arm", "lower_arms_and_wrist_joints", contact="transient", robot_mass_kg=10.0, force_N=60.0
    )
    assert lim.force_N == 60.0  # an override is the permissible force as is, not doubled
    assert lim.stiffness_N_per_m == 40_000.0
    assert lim.human_mass_kg == 2.0
    assert lim.reduced_mass_kg == pytest.approx(1.667, abs=5e-4)
    assert lim.v_pfl_m_s == pytest.approx(0.2324, abs=5e-5)
    assert lim.e_max_J == pytest.approx(0.045, abs=5e-7)
    assert lim.sources["force_N"] == "cell file override"
    assert lim.sources["stiffness_N_per_m"] == "ISO/TS 15066:2016 Table A.3 (2+)"


def test_hands_quasi_static_franka_fr3() -> None:
    m_r = robot_effective_mass_iso(17.8)
    assert m_r == pytest.approx(8.9)
    lim = region_limits("hand", "hands_and_fingers", contact="quasi_static", robot_mass_kg=m_r)
    assert lim.force_N == 140.0
    assert lim.stiffness_N_per_m == 75_000.0
    assert lim.reduced_mass_kg == pytest.approx(0.5620, abs=5e-4)
    assert lim.v_pfl_m_s == pytest.approx(0.682, abs=5e-4)
    assert lim.published_e_max_J is None  # Table A.4 is for transient contact


def test_hands_transient() -> None:
    lim = region_limits("hand", "hands_and_fingers", contact="transient", robot_mass_kg=15.0)
    assert lim.force_N == 280.0
    assert lim.v_pfl_m_s == pytest.approx(1.346, abs=5e-4)


def test_chest_transient() -> None:
    lim = region_limits("chest", "chest", contact="transient", robot_mass_kg=15.0)
    assert lim.force_N == 280.0
    assert lim.reduced_mass_kg == pytest.approx(10.909, abs=5e-4)
    assert lim.v_pfl_m_s == pytest.approx(0.536, abs=5e-4)


def test_upper_arms_energy() -> None:
    assert max_energy(300.0, 30_000.0) == pytest.approx(1.500, abs=5e-7)
    lim = region_limits("ua", "upper_arms_and_elbow_joints", contact="transient", robot_mass_kg=5)
    assert lim.e_max_J == pytest.approx(1.500, abs=5e-7)


def test_payload_adds_to_half_the_moving_mass() -> None:
    assert robot_effective_mass_iso(20.0, 3.0) == pytest.approx(13.0)


def test_equations_are_consistent() -> None:
    # E_max is the kinetic energy of the reduced mass at v_PFL: 1/2 mu v^2 = F^2/(2k).
    for F, k, m_h, m_r in [
        (60.0, 4e4, 2.0, 10.0),
        (280.0, 2.5e4, 40.0, 15.0),
        (7.0, 1e3, 0.1, 1e3),
    ]:
        mu = reduced_mass(m_h, m_r)
        assert 1.0 / mu == pytest.approx(1.0 / m_h + 1.0 / m_r)
        v = pfl_speed(F, mu, k)
        assert 0.5 * mu * v * v == pytest.approx(max_energy(F, k))
        # a pressure limit p over area A is a force limit F = p A
        assert pressure_speed(F / 2e-4, 2e-4, mu, k) == pytest.approx(v)


def test_pressure_speed_value() -> None:
    # dominant forefinger pad 300 N/cm^2 on 1 cm^2 = 300 N; hands k, mu from m_h 0.6, m_r 15.
    p = next(a for a in load_body_regions()["hands_and_fingers"].areas if a.number == 17)
    mu = reduced_mass(0.6, 15.0)
    v = pressure_speed(p.pressure_quasi_static.value, 1e-4, mu, 75_000.0)
    assert v == pytest.approx(300.0 / math.sqrt(mu * 75_000.0))


# --- head and face, transient ------------------------------------------------------------------


@pytest.mark.parametrize("key", ["skull_and_forehead", "face"])
def test_head_and_face_transient_speed_is_zero(key: str) -> None:
    lim = region_limits("head", key, contact="transient", robot_mass_kg=10.0)
    assert (lim.force_N, lim.v_pfl_m_s, lim.e_max_J) == (0.0, 0.0, 0.0)
    for name in ("force_N", "v_pfl_m_s", "e_max_J"):
        assert "not permissible" in lim.sources[name]
    qs = region_limits("head", key, contact="quasi_static", robot_mass_kg=10.0)
    assert qs.v_pfl_m_s > 0.0


def test_face_published_energy_shown_beside_zero() -> None:
    lim = region_limits("face", "face", contact="transient", robot_mass_kg=10.0)
    assert lim.e_max_J == 0.0
    assert lim.published_e_max_J == 0.11


# --- computed E_max against Table A.4 ----------------------------------------------------------


def _two_significant(x: float) -> float:
    return float(f"{x:.2g}")


def test_energy_computed_vs_published() -> None:
    rows = {row["key"]: row for row in region_table()}
    published = {k: r for k, r in rows.items() if r["published_e_max_J"] is not None}
    assert len(published) == 7
    for key, row in published.items():
        # twice the quasi-static force: Table A.4 lists the face although transient is closed
        computed = row["e_max_2x_quasi_static_J"]
        if key == "hands_and_fingers":
            continue
        assert _two_significant(computed) == row["published_e_max_J"], key
    hands = rows["hands_and_fingers"]
    assert hands["e_max_J"] == pytest.approx(0.5227, abs=5e-5)  # known discrepancy
    assert hands["published_e_max_J"] == 0.49
    lim = region_limits("hand", "hands_and_fingers", contact="transient", robot_mass_kg=15.0)
    assert lim.e_max_J == pytest.approx(0.5227, abs=5e-5)
    assert lim.published_e_max_J == 0.49


def test_region_table_rows() -> None:
    rows = region_table()
    assert [r["key"] for r in rows] == REGION_KEYS
    json.dumps(rows)
    for r in rows:
        assert r["e_max_J"] == pytest.approx(
            r["force_transient_N"] ** 2 / (2 * r["stiffness_N_per_m"])
        )
        assert set(r["provenance"]) >= {
            "human_mass_kg",
            "stiffness_N_per_m",
            "force_quasi_static_N",
        }
        assert all(s.startswith("ISO/TS 15066:2016 Table A.") for s in r["provenance"].values())
    assert sum(r["areas"] for r in rows) == 29
    chest = rows[REGION_KEYS.index("chest")]
    assert (chest["human_mass_kg"], chest["stiffness_N_per_m"]) == (40.0, 25_000.0)
    assert (chest["force_quasi_static_N"], chest["force_transient_N"]) == (140.0, 280.0)


# --- overrides, inline regions, other robot masses ---------------------------------------------


def test_to_json_keys() -> None:
    lim = region_limits("chest", "chest", contact="transient", robot_mass_kg=15.0)
    d = lim.to_json()
    required = {
        "id",
        "force_N",
        "stiffness_N_per_m",
        "human_mass_kg",
        "robot_mass_kg",
        "reduced_mass_kg",
        "v_pfl_m_s",
        "e_max_J",
    }
    assert required <= set(d)
    assert json.loads(json.dumps(d)) == d
    assert d["sources"]["force_N"].startswith("2 x quasi-static ISO/TS 15066:2016 Table A.2 (2+)")


def test_inline_region() -> None:
    lim = region_limits(
        "arm",
        None,
        contact="transient",
        robot_mass_kg=10.0,
        force_N=60.0,
        stiffness_N_per_m=40_000.0,
        human_mass_kg=2.0,
    )
    assert lim.region is None
    assert lim.v_pfl_m_s == pytest.approx(0.2324, abs=5e-5)
    assert lim.published_e_max_J is None
    for name in ("force_N", "stiffness_N_per_m", "human_mass_kg"):
        assert lim.sources[name] == "cell file override"


def test_inline_region_missing_values_named() -> None:
    with pytest.raises(ModelError, match="missing: stiffness_N_per_m, human_mass_kg"):
        region_limits("arm", None, contact="transient", robot_mass_kg=10.0, force_N=60.0)


def test_overrides_of_stiffness_and_mass() -> None:
    lim = region_limits(
        "c",
        "chest",
        contact="quasi_static",
        robot_mass_kg=15.0,
        stiffness_N_per_m=1e4,
        human_mass_kg=20,
    )
    assert (lim.force_N, lim.stiffness_N_per_m, lim.human_mass_kg) == (140.0, 1e4, 20.0)
    assert lim.v_pfl_m_s == pytest.approx(140.0 / math.sqrt(20 * 15 / 35 * 1e4))


def test_limits_with_configuration_dependent_robot_mass() -> None:
    iso = region_limits("hand", "hands_and_fingers", contact="transient", robot_mass_kg=15.0)
    other = limits_with_robot_mass(iso, 3.0, source="Pinocchio m_u")
    assert other.robot_mass_kg == 3.0
    assert other.reduced_mass_kg == pytest.approx(reduced_mass(0.6, 3.0))
    assert other.v_pfl_m_s == pytest.approx(pfl_speed(280.0, reduced_mass(0.6, 3.0), 75_000.0))
    assert other.v_pfl_m_s > iso.v_pfl_m_s  # lighter robot, smaller mu, faster permitted
    assert (other.force_N, other.e_max_J, other.published_e_max_J) == (
        iso.force_N,
        iso.e_max_J,
        iso.published_e_max_J,
    )
    assert other.sources["robot_mass_kg"] == "Pinocchio m_u"
    assert iso.sources["robot_mass_kg"] != "Pinocchio m_u"


# --- bad inputs --------------------------------------------------------------------------------


def test_unknown_region_lists_close_matches() -> None:
    with pytest.raises(ModelError, match="hands_and_fingers"):
        region_limits("h", "hand", contact="transient", robot_mass_kg=10.0)
    with pytest.raises(ModelError, match="did you mean chest"):
        region_limits("h", "chset", contact="transient", robot_mass_kg=10.0)


def test_bad_contact_type() -> None:
    with pytest.raises(ModelError, match="contact must be one of transient, quasi_static"):
        region_limits("h", "chest", contact="impact", robot_mass_kg=10.0)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: reduced_mass(0.0, 10.0), "m_h must be a finite number > 0 kg, got 0.0"),
        (lambda: reduced_mass(2.0, -1.0), "m_r must be a finite number > 0 kg, got -1.0"),
        (lambda: reduced_mass(float("nan"), 1.0), "got nan"),
        (lambda: pfl_speed(-1.0, 1.0, 1.0), "F_max must be a finite number >= 0 N, got -1.0"),
        (lambda: pfl_speed(1.0, 1.0, 0.0), "stiffness k must be a finite number > 0 N/m"),
        (lambda: pfl_speed(1.0, float("inf"), 1.0), "got inf"),
        (lambda: max_energy(1.0, -5.0), "got -5.0"),
        (lambda: pressure_speed(1.0, 0.0, 1.0, 1.0), "contact area A"),
        (lambda: robot_effective_mass_iso(0.0), "moving mass M"),
        (lambda: robot_effective_mass_iso(10.0, -1.0), "payload m_l must be a finite number >= 0"),
        (lambda: reduced_mass("two", 1.0), "got 'two'"),  # type: ignore[arg-type]
        (lambda: reduced_mass(True, 1.0), "boolean"),
        (
            lambda: region_limits("c", "chest", contact="transient", robot_mass_kg=0.0),
            "m_r must be a finite number > 0 kg, got 0.0",
        ),
        (
            lambda: region_limits("c", "chest", contact="transient", robot_mass_kg=9, force_N=-3),
            "region 'c' force must be a finite number > 0 N, got -3",
        ),
        (
            lambda: limits_with_robot_mass(
                region_limits("c", "chest", contact="transient", robot_mass_kg=9), -2.0
            ),
            "got -2.0",
        ),
    ],
)
def test_bad_inputs_raise_model_error(call: object, message: str) -> None:
    with pytest.raises(ModelError, match=re.escape(message)):
        call()  # type: ignore[operator]


def test_zero_force_gives_zero_speed_and_energy() -> None:
    assert pfl_speed(0.0, 1.0, 1.0) == 0.0
    assert max_energy(0.0, 1.0) == 0.0


def test_extreme_inputs_never_return_inf_or_nan() -> None:
    with pytest.raises(ModelError, match="E_max overflowed"):
        max_energy(1e200, 1.0)
    with pytest.raises(ModelError, match="v_PFL overflowed"):
        pfl_speed(1e300, 1e-300, 1e-10)
    assert reduced_mass(1e300, 1e300) == pytest.approx(5e299)
    assert pfl_speed(1.0, 1e-300, 1e-300) == pytest.approx(1e300)


# ---------------------------------------------------------------------------------------------
# The data file's own checks (regions_data.parse_body_regions) on copies damaged one key at a
# time: the message names the file, the key path and what was expected.

PREFIX = "body-region data isocert.body_regions/iso_ts_15066.yaml: "
SUFFIX = " (the packaged data file is damaged; reinstall isocert)"
A2_NECK = ' sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}\n  neck:'
HEAD_NOTE = "  # clause A.3.2; see the header\n    published_energy: null"


def _packaged_text() -> str:
    from importlib.resources import files

    return (files("isocert.body_regions") / "iso_ts_15066.yaml").read_text(encoding="utf-8")


def test_parsing_the_packaged_text_gives_the_loaded_regions() -> None:
    from isocert.model.regions_data import parse_body_regions

    parsed = parse_body_regions(_packaged_text())
    assert parsed == load_body_regions() and parsed is not load_body_regions()
    face = parsed["face"]
    assert (face.transient_factor, face.effective_mass.value, face.stiffness.value) == (
        2.0,
        4.4,
        75000.0,
    )
    assert face.published_energy is not None and face.published_energy.value == 0.11
    assert parsed["skull_and_forehead"].published_energy is None
    assert [a.number for a in face.areas] == [3] and face.areas[0].region == "face"
    assert face.areas[0].pressure_quasi_static.value == 1.1e6  # 110 N/cm^2


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "transient_factor: 2\n",
            "transient_factor: 0\n",
            "transient_factor: expected a number > 0, got 0",
        ),
        (
            "transient_factor: 2\n",
            "transient_factor: true\n",
            "transient_factor: expected a number > 0, got True",
        ),
        ("\nregions:\n", "\nregions: []\nold_regions:\n", "regions: expected a mapping, got []"),
        (
            "{value: 4.4, unit: kg,",
            "{value: 4.4, unit: g,",
            "regions.skull_and_forehead.effective_mass: unit 'g' is not one of kg",
        ),
        (
            '{value: 4.4, unit: kg, sources: "2+"',
            '{value: 4.4, unit: kg, sources: "3"',
            "regions.skull_and_forehead.effective_mass: sources '3' is not one of ('2+', '1')",
        ),
        (
            "{value: 4.4, unit: kg,",
            "{value: -4.4, unit: kg,",
            "regions.skull_and_forehead.effective_mass: value -4.4 is not a number > 0",
        ),
        (
            "{value: 4.4, unit: kg,",
            "{value: true, unit: kg,",
            "regions.skull_and_forehead.effective_mass: value True is not a number > 0",
        ),
        (
            "{value: 4.4, unit: kg,",
            "{unit: kg,",
            "regions.skull_and_forehead.effective_mass: missing value",
        ),
        (
            '{value: 150, unit: N/mm, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}',
            "{value: 150, unit: N/mm}",
            "regions.skull_and_forehead.spring_constant: missing sources, table, edition",
        ),
        (
            "transient_permissible: false" + HEAD_NOTE,
            "transient_permissible: no_idea\n    published_energy: null",
            "regions.skull_and_forehead.transient_permissible: expected true/false, got 'no_idea'",
        ),
        (
            "    published_energy: {value: 0.11, unit: J,",
            "    published_energy: {value: 0.11, unit: kJ,",
            "regions.face.published_energy: unit 'kJ' is not one of J",
        ),
        (
            "      - number: 3\n",
            "      - 3\n      - number: 3\n",
            "regions.face.areas[0]: expected a mapping, got 3",
        ),
        (
            "{value: 110, unit: N/cm^2," + A2_NECK,
            "{value: 110, unit: bar," + A2_NECK,
            "regions.face.areas[0].pressure_quasi_static: unit 'bar' is not one of N/cm^2, Pa",
        ),
        (
            '    effective_mass: {value: 4.4, unit: kg, sources: "2+", table: A.3, '
            'edition: "ISO/TS 15066:2016"}\n    spring_constant: {value: 75,',
            "    effective_mass: 4.4\n    spring_constant: {value: 75,",
            "regions.face.effective_mass: expected a mapping, got 4.4",
        ),
        (
            "  face:\n    name: face\n",
            "  face: 3\n  old_face:\n    name: face\n",
            "regions.face: expected a mapping, got 3",
        ),
        (
            "{value: 4.4, unit: kg,",
            "{value: 0, unit: kg,",
            "regions.skull_and_forehead.effective_mass: value 0 is not a number > 0",
        ),
        (
            "    force_quasi_static: {value: 65, unit: N,",
            "    force_quasi_static: {value: 65, unit: kN,",
            "regions.face.force_quasi_static: unit 'kN' is not one of N",
        ),
    ],
)
def test_a_damaged_data_file_names_the_key_path(old: str, new: str, message: str) -> None:
    from isocert.model.regions_data import parse_body_regions

    text = _packaged_text()
    assert text.count(old) >= 1, old
    with pytest.raises(ModelError) as info:
        parse_body_regions(text.replace(old, new, 1))
    assert str(info.value) == PREFIX + message + SUFFIX


def test_a_data_file_that_is_not_a_mapping_or_has_no_areas() -> None:
    from isocert.model.regions_data import parse_body_regions

    with pytest.raises(ModelError) as info:
        parse_body_regions("- 1\n")
    assert str(info.value) == PREFIX + "(top level): expected a mapping, got [1]" + SUFFIX
    text = _packaged_text()
    start = text.index("    areas:\n      - number: 3")
    end = text.index("  neck:")
    with pytest.raises(ModelError) as info:
        parse_body_regions(text[:start] + "    areas: []\n" + text[end:])
    assert str(info.value) == PREFIX + "regions.face.areas: expected a non-empty list" + SUFFIX
    unit_si = parse_body_regions(
        text.replace(
            "spring_constant: {value: 75, unit: N/mm,",
            "spring_constant: {value: 75000, unit: N/m,",
            1,
        ).replace(
            "{value: 110, unit: N/cm^2," + A2_NECK,
            "{value: 1100000, unit: Pa," + A2_NECK,
            1,
        )
    )
    unnamed = parse_body_regions(
        text.replace("    name: face\n", "", 1).replace(
            "transient_factor: 2\n", "transient_factor: 0.5\n"
        )
    )
    assert (unnamed["face"].name, unnamed["neck"].transient_factor) == ("face", 0.5)
    assert unnamed["neck"].force_transient_N == 0.5 * unnamed["neck"].force_quasi_static.value
    face = unit_si["face"]
    assert (face.stiffness.value, face.stiffness.unit, face.stiffness.published_unit) == (
        75000.0,
        "N/m",
        "N/m",
    )
    assert face.areas[0].pressure_quasi_static.value == 1.1e6
    assert (face.name, unit_si["neck"].name) == ("face", "neck")


# ---------------------------------------------------------------------------------------------
# Table A.2 pressure, the override records and the calculator table, by hand (mutation testing
# found them tested only through the cell and CLI tests).


def test_pressure_limit_by_hand() -> None:
    from isocert.model.pfl_limits import pressure_limit
    from isocert.model.regions_data import get_region

    arm = get_region("lower_arms_and_wrist_joints")  # areas 14 (190), 15 and 16 (180 N/cm^2)
    qs = pressure_limit(arm, "quasi_static", 2e-4, area_source="tool0 pad")
    # the strictest area is the first of the two at 180 N/cm^2 (min keeps the first)
    assert (qs.body_area, qs.body_area_name, qs.area_source) == (
        "forearm_muscle",
        "forearm muscle",
        "tool0 pad",
    )
    assert (qs.area_m2, qs.pressure_Pa) == (2e-4, 1.8e6)
    assert qs.force_N == pytest.approx(360.0, rel=1e-15)  # 180 N/cm^2 x 2 cm^2
    assert qs.source == (
        "ISO/TS 15066:2016 Table A.2 (2+), area 15 forearm muscle (the strictest of the 3 "
        "areas of lower arms and wrist joints), 180 N/cm^2 quasi-static; quasi-static"
    )
    tr = pressure_limit(arm, "transient", 1e-4, body_area="radial_bone")
    assert (tr.body_area, tr.pressure_Pa, tr.area_source) == ("radial_bone", 3.8e6, "contact area")
    assert tr.force_N == pytest.approx(380.0, rel=1e-15)  # 2 x 190 N/cm^2 x 1 cm^2
    assert tr.source == (
        "ISO/TS 15066:2016 Table A.2 (2+), area 14 radial bone (named in the cell), 190 N/cm^2 "
        "quasi-static; 2 x quasi-static, transient (clause A.3.2)"
    )
    face = pressure_limit(get_region("face"), "transient", 1e-4)
    assert (face.pressure_Pa, face.force_N) == (0.0, 0.0)
    assert face.source.endswith("; 0: transient contact is not permissible (clause A.3.2)")
    assert tr.to_json() == {
        "area_m2": 1e-4,
        "area_source": "contact area",
        "body_area": "radial_bone",
        "body_area_name": "radial bone",
        "pressure_Pa": 3.8e6,
        "force_N": tr.force_N,
        "source": tr.source,
    }
    with pytest.raises(ModelError) as info:
        pressure_limit(arm, "transient", 1e-4, body_area="elbow")
    assert str(info.value) == (
        "'elbow' is not a Table A.2 area of lower_arms_and_wrist_joints; use radial_bone, "
        "forearm_muscle, arm_nerve"
    )
    with pytest.raises(ModelError, match="contact area A must be a finite number > 0 m"):
        pressure_limit(arm, "transient", 0.0)


def test_override_records_and_their_sentences() -> None:
    from isocert.model.regions import Override

    stricter = Override("force_N", 100.0, 320.0, "N", False)
    assert stricter.text() == "F_max = 100 N (ISO/TS 15066: 320 N)"
    softer = Override("stiffness_N_per_m", 20000.0, 75000.0, "N/m", True)
    assert softer.text() == (
        "k = 20000 N/m, below the ISO/TS 15066 value 75000 N/m (0.267 x): more permissive "
        "than the standard"
    )
    larger = Override("force_N", 400.0, 320.0, "N", True)
    assert larger.text() == (
        "F_max = 400 N, above the ISO/TS 15066 value 320 N (1.25 x): more permissive than the "
        "standard"
    )
    inline = Override("human_mass_kg", 3.0, None, "kg", None)
    assert inline.text() == "m_h = 3 kg given inline, with no ISO/TS 15066 value to compare with"
    assert Override("other", 1.0, 2.0, "N", False).text() == "other = 1 N (ISO/TS 15066: 2 N)"
    assert softer.to_json() == {
        "quantity": "stiffness_N_per_m",
        "value": 20000.0,
        "standard": 75000.0,
        "unit": "N/m",
        "more_permissive": True,
        "text": softer.text(),
    }


def test_cell_region_table_lists_every_region_both_contacts_in_order() -> None:
    from isocert.model.regions_data import cell_region_table

    rows = cell_region_table(10.0, "measured m_r", 1e-4, "tool0")
    assert [(r.id, r.contact) for r in rows] == [
        (k, c) for k in REGION_KEYS for c in ("transient", "quasi_static")
    ]
    back = rows[2 * REGION_KEYS.index("back_and_shoulders")]  # transient
    assert (back.region, back.force_N, back.robot_mass_kg) == ("back_and_shoulders", 420.0, 10.0)
    assert back.sources["robot_mass_kg"] == "measured m_r"
    assert back.pressure is not None and back.pressure.area_source == "tool0"
    assert back.pressure.force_N == pytest.approx(320.0, rel=1e-15)  # 2 x 160 N/cm^2 x 1 cm^2
    assert back.binding == "pressure"
    assert back.v_pfl_m_s == pytest.approx(320.0 / math.sqrt(8.0 * 35000.0), rel=1e-12)
    plain = cell_region_table(10.0)
    assert all(r.pressure is None for r in plain)
    assert plain[0].sources["robot_mass_kg"] == (
        "ISO/TS 15066 simplification m_r = M/2 + m_l (paper eq. 4)"
    )


def test_the_table_reads_the_same_with_libyaml_and_pure_python() -> None:
    import yaml

    from isocert.model import regions_data

    text = (files("isocert.body_regions") / regions_data.DATA_FILE).read_text(encoding="utf-8")
    assert yaml.load(text, Loader=regions_data.SAFE_LOADER) == yaml.load(
        text, Loader=yaml.SafeLoader
    )
    if yaml.__with_libyaml__:  # the wheels have it: the fast parser is the one used
        assert regions_data.SAFE_LOADER is yaml.CSafeLoader
