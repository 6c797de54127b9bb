"""Every record ``isocert regions`` and the verdict read, word for word: the limits of every
body region (both contacts, with and without a contact area), cell overrides (stricter and
more permissive force, stiffness and mass; justified; a named Table A.2 area), a fully
inline region, the configuration-dependent robot mass, and every refusal of bad input,
against ``tests/data/regions/records.json``. The values themselves are checked by hand and
against the reference note in ``tests/test_regions.py``; this file pins the sources, the
override sentences and the error messages a user reads (found by mutation testing: they
were pinned nowhere).

After a deliberate change, run with ``ISOCERT_WRITE_RECORDS=1`` to rewrite the file (the
test then fails, so that the diff is read), and review the diff.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from isocert.errors import ModelError
from isocert.model.pfl_limits import limits_for_region, limits_with_robot_mass
from isocert.model.regions import (
    max_energy,
    pfl_speed,
    pressure_speed,
    reduced_mass,
    robot_effective_mass_iso,
)
from isocert.model.regions_data import cell_region_table, get_region, region_limits, region_table

RECORDS = Path(__file__).resolve().parent / "data" / "regions" / "records.json"
WRITE = "ISOCERT_WRITE_RECORDS"

LIMIT_CASES: dict[str, Callable[[], Any]] = {
    "table, m_r 10 kg, A 1 cm^2": lambda: [
        r.to_json() for r in cell_region_table(10.0, "measured", 1e-4, "tool0")
    ],
    "table, m_r 12.5 kg": lambda: [r.to_json() for r in cell_region_table(12.5)],
    "region table": region_table,
    "stricter force": lambda: region_limits(
        "arm", "lower_arms_and_wrist_joints", contact="transient", robot_mass_kg=10.0,
        force_N=100.0,
    ).to_json(),
    "larger force, softer, lighter, justified": lambda: region_limits(
        "hand", "hands_and_fingers", contact="quasi_static", robot_mass_kg=10.0,
        force_N=200.0, stiffness_N_per_m=50000.0, human_mass_kg=0.5,
        justification="padded glove, measured",
    ).to_json(),
    "stiffer, heavier": lambda: region_limits(
        "chest", "chest", contact="transient", robot_mass_kg=10.0,
        stiffness_N_per_m=30000.0, human_mass_kg=50.0,
    ).to_json(),
    "named area, quasi-static": lambda: region_limits(
        "arm", "lower_arms_and_wrist_joints", contact="quasi_static", robot_mass_kg=10.0,
        contact_area_m2=2e-4, contact_area_source="tool0 pad", body_area="radial_bone",
    ).to_json(),
    "face transient, with area": lambda: region_limits(
        "face", "face", contact="transient", robot_mass_kg=10.0, contact_area_m2=1e-4
    ).to_json(),
    "inline": lambda: region_limits(
        "custom", None, contact="transient", robot_mass_kg=10.0, force_N=50.0,
        stiffness_N_per_m=10000.0, human_mass_kg=1.0,
    ).to_json(),
    "configuration-dependent m_r": lambda: limits_with_robot_mass(
        region_limits(
            "back", "back_and_shoulders", contact="transient", robot_mass_kg=10.0,
            contact_area_m2=1e-4, force_N=300.0,
        ),
        4.0,
    ).to_json(),
    "overrides equal to the standard": lambda: region_limits(
        "arm", "lower_arms_and_wrist_joints", contact="transient", robot_mass_kg=10.0,
        force_N=320.0, stiffness_N_per_m=40000.0, human_mass_kg=2.0,
    ).to_json(),
    "justified, other m_r": lambda: limits_with_robot_mass(
        region_limits(
            "hand", "hands_and_fingers", contact="transient", robot_mass_kg=10.0,
            force_N=400.0, justification="measured on the padded tool",
        ),
        2.5,
        "measured",
    ).to_json(),
    "pure, area without its source": lambda: limits_for_region(
        "arm", get_region("lower_arms_and_wrist_joints"), contact="transient",
        robot_mass_kg=10.0, contact_area_m2=1e-4,
    ).to_json(),
    "table, area without its source": lambda: cell_region_table(10.0, "x", 1e-4)[0].to_json(),
    "reduced mass of tiny masses": lambda: reduced_mass(1e-300, 1e-300),
}  # fmt: skip

ERROR_CASES: dict[str, Callable[[], object]] = {
    "unknown region": lambda: get_region("hand"),
    "unknown region, no hint": lambda: get_region("zzz"),
    "bad contact": lambda: region_limits("a", "chest", contact="impact", robot_mass_kg=10.0),
    "inline missing": lambda: region_limits(
        "x", None, contact="transient", robot_mass_kg=10.0, force_N=10.0
    ),
    "inline mass missing": lambda: region_limits(
        "x", None, contact="transient", robot_mass_kg=10.0, force_N=10.0, stiffness_N_per_m=1.0
    ),
    "inline stiffness missing": lambda: region_limits(
        "x", None, contact="transient", robot_mass_kg=10.0, force_N=10.0, human_mass_kg=1.0
    ),
    "two close regions": lambda: get_region("arm"),
    "F_p overflow": lambda: region_limits(
        "x", "chest", contact="transient", robot_mass_kg=10.0, contact_area_m2=1e303
    ),
    "inline area": lambda: region_limits(
        "x", None, contact="transient", robot_mass_kg=10.0, force_N=10.0,
        stiffness_N_per_m=1.0, human_mass_kg=1.0, body_area="radial_bone",
    ),
    "force 0 override": lambda: region_limits(
        "x", "chest", contact="transient", robot_mass_kg=10.0, force_N=0.0
    ),
    "stiffness NaN": lambda: region_limits(
        "x", "chest", contact="transient", robot_mass_kg=10.0, stiffness_N_per_m=float("nan")
    ),
    "mass text": lambda: region_limits(
        "x", "chest", contact="transient", robot_mass_kg=10.0, human_mass_kg="heavy"
    ),
    "inline force bool": lambda: region_limits(
        "x", None, contact="transient", robot_mass_kg=10.0, force_N=True,
        stiffness_N_per_m=1.0, human_mass_kg=1.0,
    ),
    "inline stiffness 0": lambda: region_limits(
        "x", None, contact="transient", robot_mass_kg=10.0, force_N=1.0,
        stiffness_N_per_m=0.0, human_mass_kg=1.0,
    ),
    "inline mass -1": lambda: region_limits(
        "x", None, contact="transient", robot_mass_kg=10.0, force_N=1.0,
        stiffness_N_per_m=1.0, human_mass_kg=-1.0,
    ),
    "robot mass 0": lambda: region_limits("x", "chest", contact="transient", robot_mass_kg=0.0),
    "other robot mass inf": lambda: limits_with_robot_mass(
        region_limits("x", "chest", contact="transient", robot_mass_kg=10.0), float("inf")
    ),
    "M 0": lambda: robot_effective_mass_iso(0.0),
    "payload -1": lambda: robot_effective_mass_iso(10.0, -1.0),
    "m_r overflow": lambda: robot_effective_mass_iso(1e308, 1.7e308),
    "m_h 0": lambda: reduced_mass(0.0, 1.0),
    "m_r bool": lambda: reduced_mass(1.0, False),
    "F -1": lambda: pfl_speed(-1.0, 1.0, 1.0),
    "mu 0": lambda: pfl_speed(1.0, 0.0, 1.0),
    "k inf": lambda: pfl_speed(1.0, 1.0, float("inf")),
    "v overflow": lambda: pfl_speed(1e300, 1e-300, 1e-300),
    "E k 0": lambda: max_energy(1.0, 0.0),
    "E F nan": lambda: max_energy(float("nan"), 1.0),
    "E overflow": lambda: max_energy(1e200, 1e-200),
    "p -1": lambda: pressure_speed(-1.0, 1.0, 1.0, 1.0),
    "A 0": lambda: pressure_speed(1.0, 0.0, 1.0, 1.0),
    "p mu none": lambda: pressure_speed(1.0, 1.0, None, 1.0),  # type: ignore[arg-type]
    "p k 0": lambda: pressure_speed(1.0, 1.0, 1.0, 0.0),
    "v_P overflow": lambda: pressure_speed(1e300, 1e300, 1e-300, 1e-300),
    "area of another region": lambda: region_limits(
        "x", "chest", contact="transient", robot_mass_kg=10.0, contact_area_m2=1e-4,
        body_area="radial_bone",
    ),
}  # fmt: skip


def _error(call: Callable[[], object]) -> str:
    try:
        call()
    except ModelError as exc:
        return str(exc)
    return "no error"


def _record() -> dict[str, Any]:
    return {
        "limits": {name: build() for name, build in LIMIT_CASES.items()},
        "errors": {name: _error(call) for name, call in ERROR_CASES.items()},
    }


@pytest.fixture(scope="module")
def expected() -> dict[str, Any]:
    if os.environ.get(WRITE):
        RECORDS.write_text(json.dumps(_record(), indent=1, ensure_ascii=False) + "\n")
        pytest.fail(f"{WRITE} set: wrote {RECORDS}; review its diff, then run without it")
    data: dict[str, Any] = json.loads(RECORDS.read_text(encoding="utf-8"))
    return data


# Each test computes its own case (no shared fixture): mutation testing maps each test to
# the functions it calls.


@pytest.mark.parametrize("name", list(LIMIT_CASES))
def test_limit_records_word_for_word(name: str, expected: dict[str, Any]) -> None:
    got = json.loads(json.dumps(LIMIT_CASES[name](), allow_nan=False))
    assert got == expected["limits"][name]


@pytest.mark.parametrize("name", list(ERROR_CASES))
def test_refusals_word_for_word(name: str, expected: dict[str, Any]) -> None:
    message = _error(ERROR_CASES[name])
    assert message != "no error"
    assert message == expected["errors"][name]
