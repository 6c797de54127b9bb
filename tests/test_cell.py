"""The cell file reader and loader: every malformed file is a CellError naming file, key, need.

Cases come from ``tests/data/cells/malformed.yaml``: the bundled cell with one mutation each,
written to ``tmp_path``. ``tests/test_cli_input.py`` runs the same cases through the CLI and
imports the helpers below.
"""

from __future__ import annotations

import copy
import math
import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pybullet_data
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from isocert.errors import CellError, IsocertError
from isocert.model.build import Cell, load_cell
from isocert.model.cell import CellSpec, cell_json_schema, parse_cell, read_yaml

REPO = Path(__file__).resolve().parents[1]
BUNDLED = REPO / "cells" / "ur5_paper.yaml"
UR5_URDF = REPO / "cells" / "robots" / "ur5.urdf"
DATA = Path(__file__).resolve().parent / "data" / "cells"
PANDA = "pybullet_data://franka_panda/panda.urdf"
PANDA_ARM = [f"panda_joint{i}" for i in range(1, 8)]
PANDA_FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]

CASES: list[dict[str, Any]] = yaml.safe_load((DATA / "malformed.yaml").read_text())["cases"]
SCHEMA_CASES = [c for c in CASES if c["stage"] == "schema"]
LOAD_CASES = [c for c in CASES if c["stage"] == "load"]


def bundled() -> dict[str, Any]:
    """The bundled cell as a dict, with robot.urdf absolute so it can be written anywhere."""
    data: dict[str, Any] = yaml.safe_load(BUNDLED.read_text())
    data["robot"]["urdf"] = str(UR5_URDF)
    return data


Loc = tuple[str | int, ...]


def split_path(path: str) -> Loc:
    """``robot.control_points[0].frame`` -> ``('robot', 'control_points', 0, 'frame')``."""
    tokens = re.findall(r"\[\d+\]|[^.\[\]]+", path)
    return tuple(int(t[1:-1]) if t.startswith("[") else t for t in tokens)


def render(loc: Loc) -> str:
    """Inverse of split_path."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else part)
    return out


def get_path(data: Any, path: str | Loc) -> Any:
    node = data
    for part in split_path(path) if isinstance(path, str) else path:
        node = node[part]
    return node


def set_path(data: Any, path: str | Loc, value: Any) -> None:
    """Set ``path`` in nested dicts/lists; creates missing keys, appends at index len(list)."""
    *parents, last = split_path(path) if isinstance(path, str) else path
    node = data
    for part in parents:
        node = node.setdefault(part, {}) if isinstance(part, str) else node[part]
    if isinstance(last, int) and last == len(node):
        node.append(value)
    else:
        node[last] = value


def delete_path(data: Any, path: str | Loc) -> None:
    *parents, last = split_path(path) if isinstance(path, str) else path
    del get_path(data, tuple(parents))[last]


def write_cell(folder: Path, data: Any, name: str = "cell.yaml") -> Path:
    path = folder / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def write_case(case: dict[str, Any], folder: Path) -> Path:
    """Write one case of malformed.yaml into ``folder`` (with the fixture URDFs beside it)."""
    path = folder / f"{case['id']}.yaml"
    if case.get("missing"):
        return path
    if "text" in case:
        text = case["text"]
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text, encoding="utf-8")
        return path
    for urdf in DATA.glob("*.urdf"):
        shutil.copy(urdf, folder / urdf.name)
    data = bundled()
    for key in case.get("delete", []):
        delete_path(data, key)
    for key, value in case.get("set", {}).items():
        set_path(data, key, value)
    return write_cell(folder, data, path.name)


def check_error(err: CellError, case: dict[str, Any], path: Path) -> None:
    assert err.file == str(path)
    assert err.key_path == case["key_path"]
    for fragment in case["expected"]:
        assert fragment.lower() in err.expected.lower(), (fragment, err.expected)
    assert str(path) in str(err)
    assert case["key_path"] in str(err)


def ids(cases: list[dict[str, Any]]) -> list[str]:
    return [c["id"] for c in cases]


# -- every malformed file is refused at the right stage, with file, key path and need ------


@pytest.mark.parametrize("case", CASES, ids=ids(CASES))
def test_load_cell_refuses_malformed_file(case: dict[str, Any], tmp_path: Path) -> None:
    path = write_case(case, tmp_path)
    with pytest.raises(CellError) as info:
        load_cell(path)
    check_error(info.value, case, path)


@pytest.mark.parametrize("case", SCHEMA_CASES, ids=ids(SCHEMA_CASES))
def test_parse_cell_refuses_schema_error(case: dict[str, Any], tmp_path: Path) -> None:
    path = write_case(case, tmp_path)
    data = read_yaml(path)
    with pytest.raises(CellError) as info:
        parse_cell(data, str(path))
    check_error(info.value, case, path)


@pytest.mark.parametrize("case", LOAD_CASES, ids=ids(LOAD_CASES))
def test_parse_cell_accepts_what_only_the_robot_can_refuse(
    case: dict[str, Any], tmp_path: Path
) -> None:
    path = write_case(case, tmp_path)
    assert isinstance(parse_cell(read_yaml(path), str(path)), CellSpec)


def test_cell_error_is_an_isocert_error_with_its_parts_in_the_message() -> None:
    err = CellError("a/cell.yaml", "robot.payload", "a mass >= 0 kg")
    assert isinstance(err, IsocertError)
    assert str(err) == "a/cell.yaml: robot.payload: a mass >= 0 kg"
    assert str(CellError("a/cell.yaml", "", "file not found")) == "a/cell.yaml: file not found"


def test_every_problem_is_counted_but_the_first_is_named(tmp_path: Path) -> None:
    data = bundled()
    data["robot"]["payload"] = -1
    data["robot"]["effective_mass"] = 0
    with pytest.raises(CellError) as info:
        parse_cell(data, "c.yaml")
    assert info.value.key_path == "robot.payload"
    assert "1 more problem" in info.value.expected


def test_directory_instead_of_file(tmp_path: Path) -> None:
    with pytest.raises(CellError) as info:
        load_cell(tmp_path)
    assert info.value.file == str(tmp_path)
    assert info.value.key_path == ""


# -- values refused at their own key (booleans, NaN, inf, unknown keys named like types) --


def _mutated(path: str, value: Any) -> dict[str, Any]:
    data = bundled()
    set_path(data, path, value)
    return data


@pytest.mark.parametrize(
    ("path", "value", "key_path"),
    [
        pytest.param(
            "robot.payload",
            True,
            "robot.payload",
            id="payload_true",
        ),
        pytest.param(
            "robot.joint_velocity_limit",
            True,
            "robot.joint_velocity_limit",
            id="velocity_limit_true",
        ),
        pytest.param(
            "robot.effective_mass",
            math.inf,
            "robot.effective_mass",
            id="effective_mass_inf",
        ),
        pytest.param(
            "human.regions[0].limits.stiffness",
            math.inf,
            "human.regions[0].limits.stiffness",
            id="stiffness_inf",
        ),
        pytest.param(
            "robot.initial_q",
            [0.0, -1.57, 1.57, -1.57, -1.57, math.nan],
            "robot.initial_q[5]",
            id="initial_q_nan",
        ),
        pytest.param(
            "robot.base_position",
            [0.0, 0.0, math.nan],
            "robot.base_position[2]",
            id="base_position_nan",
        ),
        pytest.param(
            "robot.list",
            1,
            "robot.list",
            id="unknown_key_named_list",
        ),
        pytest.param(
            "robot.paylaod",
            1,
            "robot.paylaod",
            id="unknown_key_control",
        ),
    ],
)
def test_refused_at_its_own_key(path: str, value: Any, key_path: str, tmp_path: Path) -> None:
    cell = write_cell(tmp_path, _mutated(path, value))
    with pytest.raises(CellError) as info:
        load_cell(cell)
    assert info.value.key_path == key_path


@pytest.mark.parametrize(
    "text",
    [
        pytest.param(
            "? [1, 2]\n: 3\n",
            id="sequence_key",
        ),
        pytest.param(
            "{{a: 1}: 2}\n",
            id="mapping_key",
        ),
        pytest.param(
            "robot: {payload: !!float heavy}\n",
            id="bad_float_tag",
        ),
        pytest.param(
            "[" * 1500 + "]" * 1500,
            id="deep_nesting",
        ),
        pytest.param("a: 1\n---\nb: 2\n", id="two_documents"),
        pytest.param("!!python/object/apply:os.getcwd []\n", id="python_tag"),
        pytest.param("a: \x00\n", id="nul_character"),
    ],
)
def test_read_yaml_refuses_with_cell_error(text: str, tmp_path: Path) -> None:
    path = tmp_path / "odd.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(CellError) as info:
        read_yaml(path)
    assert info.value.file == str(path)
    assert "YAML" in info.value.expected


# -- the positive side ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def ur5_cell() -> Cell:
    return load_cell(BUNDLED)


def test_bundled_cell_loads_with_its_values(ur5_cell: Cell) -> None:
    written = yaml.safe_load(BUNDLED.read_text())["robot"]
    assert ur5_cell.urdf_path == UR5_URDF
    assert ur5_cell.robot.n == 6
    assert ur5_cell.robot.joint_names[0] == "shoulder_pan_joint"
    np.testing.assert_array_equal(ur5_cell.initial_q, written["initial_q"])
    np.testing.assert_array_equal(ur5_cell.qdot_max, np.full(6, 1.8))  # paper Table I
    np.testing.assert_array_equal(ur5_cell.qddot_max, np.full(6, 40.0))
    assert ur5_cell.robot_mass_kg == 10.0
    assert "robot.effective_mass" in ur5_cell.robot_mass_source
    frames = [c["frame"] for c in written["control_points"]]
    assert [c.frame for c in ur5_cell.control_points] == frames
    assert [c.radius_m for c in ur5_cell.control_points] == [
        c["radius"] for c in written["control_points"]
    ]
    assert "tool0:arm" in ur5_cell.pair_names
    assert len(ur5_cell.pair_names) == len(frames) * len(ur5_cell.regions)
    for array in (ur5_cell.initial_q, ur5_cell.qdot_max, ur5_cell.qddot_max):
        assert not array.flags.writeable


def test_bundled_cell_pfl_limits_follow_eqs_1_3_5(ur5_cell: Cell) -> None:
    arm = next(r for r in ur5_cell.regions if r.id == "arm")
    limits = arm.limits
    mu = 1.0 / (1.0 / 2.0 + 1.0 / 10.0)  # eq. 3, m_h = 2 kg, m_r = 10 kg (Table I)
    assert limits.reduced_mass_kg == pytest.approx(mu, rel=1e-12)
    assert limits.v_pfl_m_s == pytest.approx(60.0 / math.sqrt(mu * 40000.0), rel=1e-12)
    assert limits.v_pfl_m_s == pytest.approx(0.2324, abs=1e-4)
    assert limits.e_max_J == pytest.approx(60.0**2 / (2 * 40000.0), rel=1e-12)
    assert arm.radius_m == 0.05


def _urdf_moving_mass(urdf: Path, fixed_links: set[str]) -> float:
    root = ET.parse(urdf).getroot()
    total = 0.0
    for link in root.findall("link"):
        mass = link.find("inertial/mass")
        if link.get("name") not in fixed_links and mass is not None:
            total += float(mass.get("value", "0"))
    return total


def test_iso_robot_mass_when_the_cell_gives_none(tmp_path: Path) -> None:
    data = bundled()
    del data["robot"]["effective_mass"]
    data["robot"]["payload"] = 1.5
    cell = load_cell(write_cell(tmp_path, data))
    moving = _urdf_moving_mass(UR5_URDF, {"base_link", "base"})
    assert cell.moving_mass_kg == pytest.approx(moving, rel=1e-9)
    assert cell.moving_mass_kg == pytest.approx(16.99, abs=0.01)  # tests/data/reference/ur5.md
    assert cell.robot_mass_kg == pytest.approx(moving / 2 + 1.5, rel=1e-9)  # ISO/TS A.3


def test_moving_mass_override(tmp_path: Path) -> None:
    data = bundled()
    del data["robot"]["effective_mass"]
    data["robot"]["moving_mass"] = 20.0
    cell = load_cell(write_cell(tmp_path, data))
    assert cell.moving_mass_kg == 20.0
    assert cell.robot_mass_kg == pytest.approx(10.0)


def test_relative_urdf_is_taken_from_the_cell_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "robots").mkdir()
    shutil.copy(UR5_URDF, tmp_path / "robots" / "arm.urdf")
    data = bundled()
    data["robot"]["urdf"] = "robots/arm.urdf"
    cell_path = write_cell(tmp_path, data)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert load_cell(cell_path).urdf_path == tmp_path / "robots" / "arm.urdf"


def test_velocity_limit_from_the_cell_when_the_urdf_has_none(tmp_path: Path) -> None:
    shutil.copy(DATA / "no_velocity_limit.urdf", tmp_path / "one.urdf")
    data = bundled()
    data["robot"].update(
        urdf="one.urdf",
        initial_q=None,
        joint_velocity_limit=[2.5],
        control_points=[{"frame": "tip"}],
    )
    cell = load_cell(write_cell(tmp_path, data))
    assert cell.robot.n == 1
    np.testing.assert_array_equal(cell.qdot_max, [2.5])
    np.testing.assert_array_equal(cell.initial_q, [0.0])


def test_json_schema_forbids_unknown_keys() -> None:
    schema = cell_json_schema()
    assert {"robot", "human", "task", "safety"} <= set(schema["properties"])
    assert schema["additionalProperties"] is False
    for name in ("RobotSpec", "ControlPointSpec", "RegionLimitsSpec", "HumanRegionSpec"):
        assert schema["$defs"][name]["additionalProperties"] is False


# -- Panda from pybullet_data: finger joints, `joints` and `locked` ------------------------


def _panda(**robot: Any) -> dict[str, Any]:
    data = bundled()
    data["robot"] = {
        "urdf": PANDA,
        "joints": None,
        "joint_velocity_limit": None,
        "control_points": [{"frame": "panda_hand", "radius": 0.08}],
        **robot,
    }
    return data


def _panda_urdf() -> Path:
    return Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"


def test_panda_with_every_movable_joint_actuates_the_fingers(tmp_path: Path) -> None:
    cell = load_cell(write_cell(tmp_path, _panda()))
    assert cell.urdf_path == _panda_urdf().resolve()
    assert cell.robot.n == 9
    assert list(cell.robot.joint_names) == PANDA_ARM + PANDA_FINGERS
    assert dict(cell.robot.locked) == {}
    # from the URDF <limit velocity>: 2.175 rad/s (joints 1-4), 2.61 (5-7), 0.2 m/s (fingers)
    np.testing.assert_allclose(cell.qdot_max, [2.175] * 4 + [2.61] * 3 + [0.2] * 2)


def test_panda_arm_with_locked_fingers(tmp_path: Path) -> None:
    locked = dict.fromkeys(PANDA_FINGERS, 0.02)  # m, half open
    cell = load_cell(write_cell(tmp_path, _panda(joints=PANDA_ARM, locked=locked)))
    assert cell.robot.n == 7
    assert list(cell.robot.joint_names) == PANDA_ARM
    assert dict(cell.robot.locked) == locked
    assert cell.initial_q.shape == (7,)
    assert cell.qdot_max.shape == (7,)
    # locked fingers still ride on the arm: they count in the moving mass
    moving = _urdf_moving_mass(_panda_urdf(), {"panda_link0"})
    assert cell.moving_mass_kg == pytest.approx(moving, rel=1e-9)
    assert cell.robot_mass_kg == pytest.approx(moving / 2, rel=1e-9)


def test_panda_fingers_not_listed_are_locked_at_zero(tmp_path: Path) -> None:
    cell = load_cell(write_cell(tmp_path, _panda(joints=PANDA_ARM)))
    assert cell.robot.n == 7
    assert dict(cell.robot.locked) == dict.fromkeys(PANDA_FINGERS, 0.0)


@pytest.mark.parametrize(
    ("robot", "key_path", "fragments"),
    [
        ({"locked": {"panda_finger_joint1": 0.5}}, "robot.locked", ["0.5", "[0.0, 0.04]"]),
        ({"locked": {"panda_fingr_joint1": 0.0}}, "robot.locked", ["panda_finger_joint1"]),
        ({"locked": {"panda_joint1": 0.0}}, "robot.locked", ["both actuated"]),
        ({"initial_q": [0.0] * 9}, "robot.initial_q", ["7 values", "got 9"]),
        ({"initial_q": [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]}, "robot.initial_q[3]", ["joint4"]),
    ],
    ids=["finger_outside_limits", "finger_typo", "locked_and_actuated", "q_of_9", "q_limit"],
)
def test_panda_locked_and_lengths_are_checked(
    robot: dict[str, Any], key_path: str, fragments: list[str], tmp_path: Path
) -> None:
    path = write_cell(tmp_path, _panda(joints=PANDA_ARM, **robot))
    with pytest.raises(CellError) as info:
        load_cell(path)
    assert info.value.key_path == key_path
    for fragment in fragments:
        assert fragment in info.value.expected


# -- property tests: nothing but CellSpec or CellError, whatever the input -----------------

_SCALARS = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**6), max_value=10**6)
    | st.integers()
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
)
_YAMLISH = st.recursive(
    _SCALARS,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)
# wrong-typed, negative, zero, empty and odd replacements for a value of the cell
_REPLACEMENTS: st.SearchStrategy[Any] = (
    _YAMLISH
    | st.sampled_from([0, -1, -1e-9, 1e9, "1.0", "abc", "", [], {}, [1.0], None])
    | st.floats(max_value=0.0)
)
# cannot be a field name: every field name of the schema is lower snake case without `_x`
_UNKNOWN_KEYS = st.from_regex(r"[a-z]{1,8}_x", fullmatch=True)


def _locations(node: Any, prefix: Loc = ()) -> list[Loc]:
    """Every location in ``node``: mapping keys and list items, recursively."""
    out: list[Loc] = []
    items = (
        node.items()
        if isinstance(node, dict)
        else enumerate(node)
        if isinstance(node, list)
        else ()
    )
    for key, value in items:
        out += [(*prefix, key), *_locations(value, (*prefix, key))]
    return out


def _mappings(data: Any) -> list[Loc]:
    return [(), *(loc for loc in _locations(data) if isinstance(get_path(data, loc), dict))]


_BASE = bundled()


@st.composite
def mutated_cells(draw: st.DrawFn) -> dict[str, Any]:
    """The bundled cell with 1-3 mutations: delete, replace (type, sign, None), insert."""
    data = copy.deepcopy(_BASE)
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        paths = _locations(data)
        if not paths:
            break
        op = draw(st.sampled_from(["delete", "replace", "insert"]))
        if op == "insert":
            get_path(data, draw(st.sampled_from(_mappings(data))))[draw(_UNKNOWN_KEYS)] = draw(
                _SCALARS
            )
            continue
        path = draw(st.sampled_from(paths))
        if op == "delete":
            delete_path(data, path)
        else:
            set_path(data, path, draw(_REPLACEMENTS))
    return data


def _parse_or_cell_error(data: Any) -> None:
    try:
        spec = parse_cell(data, "fuzz.yaml")
    except CellError as err:
        assert err.file == "fuzz.yaml"
        assert isinstance(err.key_path, str)
        assert err.expected
        return
    assert isinstance(spec, CellSpec)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(data=_YAMLISH)
def test_parse_cell_random_data_is_spec_or_cell_error(data: Any) -> None:
    _parse_or_cell_error(data)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(data=mutated_cells())
def test_parse_cell_mutated_bundled_cell_is_spec_or_cell_error(data: dict[str, Any]) -> None:
    _parse_or_cell_error(data)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(parent=st.sampled_from(_mappings(_BASE)), key=_UNKNOWN_KEYS, value=_SCALARS)
def test_an_unknown_key_anywhere_is_refused_at_its_path(parent: Loc, key: str, value: Any) -> None:
    data = copy.deepcopy(_BASE)
    get_path(data, parent)[key] = value
    with pytest.raises(CellError) as info:
        parse_cell(data, "typo.yaml")
    assert info.value.key_path == render((*parent, key))
    assert "unknown key" in info.value.expected


@settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(data=mutated_cells())
def test_load_cell_mutated_bundled_cell_is_cell_or_cell_error(
    data: dict[str, Any], tmp_path: Path
) -> None:
    path = write_cell(tmp_path, data)
    try:
        cell = load_cell(path)
    except CellError as err:
        assert err.file == str(path)
        return
    assert cell.robot.n == len(cell.initial_q) == len(cell.qdot_max) == len(cell.qddot_max)


_YAML_TEXT = st.text(
    alphabet=st.sampled_from(list("ab01.-:,[]{}!&*?#|>'\"%@` \n\t")) | st.characters(),
    max_size=60,
)


@settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(content=_YAML_TEXT | st.binary(max_size=40))
def test_read_yaml_random_text_is_data_or_cell_error(content: str | bytes, tmp_path: Path) -> None:
    path = tmp_path / "random.yaml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8", errors="surrogatepass")
    try:
        read_yaml(path)
    except CellError as err:
        assert err.file == str(path)
        assert err.key_path == ""


# -- issue 10: the YAML reader within bounds ------------------------------------------------


def test_read_yaml_refuses_what_is_not_a_regular_file(tmp_path: Path) -> None:
    import os

    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    with pytest.raises(CellError, match="not a regular file"):
        read_yaml(fifo)  # must not block waiting for a writer
    if Path("/dev/zero").exists():
        with pytest.raises(CellError, match="not a regular file"):
            read_yaml(Path("/dev/zero"))
    with pytest.raises(CellError, match="a regular file, got a folder"):
        read_yaml(tmp_path)


def test_read_yaml_refuses_a_huge_file(tmp_path: Path) -> None:
    from isocert.model.yamlio import MAX_CELL_BYTES

    path = tmp_path / "big.yaml"
    path.write_text("a: 1\n" + "#" * MAX_CELL_BYTES + "\n", encoding="utf-8")
    with pytest.raises(CellError, match=f"at most {MAX_CELL_BYTES} bytes"):
        read_yaml(path)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        pytest.param("a: &a [*a]\n", "recursive alias", id="recursive_list"),
        pytest.param("a: &a {b: *a}\n", "recursive alias", id="recursive_mapping"),
        pytest.param(
            "l0: &l0 [x, x, x, x, x, x, x, x, x, x]\n"
            + "".join(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 10)}]\n" for i in range(1, 9)),
            "more than 100000 values",
            id="billion_laughs",
        ),
    ],
)
def test_read_yaml_refuses_alias_bombs(text: str, fragment: str, tmp_path: Path) -> None:
    path = tmp_path / "bomb.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(CellError, match=fragment):
        read_yaml(path)


def test_read_yaml_accepts_a_few_aliases(tmp_path: Path) -> None:
    path = tmp_path / "ok.yaml"
    path.write_text("a: &r [1, 2, 3]\nb: *r\nc: [*r, *r]\n", encoding="utf-8")
    assert read_yaml(path) == {"a": [1, 2, 3], "b": [1, 2, 3], "c": [[1, 2, 3], [1, 2, 3]]}


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        pytest.param("b: &b {x: 1, y: 2}\nc:\n  <<: *b\n  y: 3\n", {"x": 1, "y": 3}, id="merge"),
        pytest.param(
            "b: &b {x: 1}\nd: &d {x: 2, z: 4}\nc:\n  <<: [*b, *d]\n", {"x": 1, "z": 4}, id="list"
        ),
    ],
)
def test_read_yaml_merge_keys(text: str, expected: dict[str, int], tmp_path: Path) -> None:
    path = tmp_path / "merge.yaml"
    path.write_text(text, encoding="utf-8")
    assert read_yaml(path)["c"] == expected


def test_read_yaml_merge_keys_do_not_hide_duplicates(tmp_path: Path) -> None:
    path = tmp_path / "merge.yaml"
    path.write_text("b: &b {x: 1}\nc:\n  <<: *b\n  y: 3\n  y: 4\n", encoding="utf-8")
    with pytest.raises(CellError, match="duplicate key 'y'"):
        read_yaml(path)


def test_safe_names() -> None:
    from isocert.model.cell import is_safe_name

    for good in ("arm", "ur5-paper", "tool0", "a.b_c-1", "_x", "9" * 64):
        assert is_safe_name(good), good
    for bad in ("", ".x", "-x", "a/b", "a\\b", "a b", "arm\n", "a:b", "x" * 65, "é", ".."):
        assert not is_safe_name(bad), bad


def test_bounds_carry_their_unit_in_the_error_and_the_schema() -> None:
    data = bundled()
    data["human"]["regions"][0]["radius"] = 0.0
    with pytest.raises(CellError) as info:
        parse_cell(data, "c.yaml")
    assert info.value.key_path == "human.regions[0].radius"
    assert info.value.expected == (
        "a number greater than or equal to 0.001 m and at most 2 m (got 0.0)"
    )
    radius = cell_json_schema()["$defs"]["HumanRegionSpec"]["properties"]["radius"]
    assert (radius["minimum"], radius["maximum"]) == (0.001, 2.0)


def test_cell_error_survives_pickling() -> None:
    """A stress worker's CellError reaches the parent process (was: BrokenProcessPool)."""
    import pickle

    err = pickle.loads(pickle.dumps(CellError("a.yaml", "sim.seed", "an integer")))
    assert (err.file, err.key_path, err.expected) == ("a.yaml", "sim.seed", "an integer")
    assert str(err) == "a.yaml: sim.seed: an integer"
