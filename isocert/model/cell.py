"""The cell file: its schema (pydantic) and its loader — the only place that reads cell files.

A cell file is YAML. It is validated in two stages, both raising :class:`CellError` with the
file, the key path (``robot.control_points[0].frame``) and what was expected:

1. ``parse_cell`` — YAML syntax (duplicate keys refused), then the schema: unknown keys,
   wrong types, non-positive masses and stiffnesses, unsupported ``schema_version``.
2. ``load_cell`` — the parts that need the robot: the URDF exists and loads, frames and joints
   exist, lists have one value per actuated joint, regions exist in the body-region data.

Adding a section is a local change: a new model class and a field on :class:`CellSpec`.
Units are SI throughout (m, s, kg, N, N/m, rad).
"""

from __future__ import annotations

import unicodedata
from collections.abc import Mapping, Sequence
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field, ValidationError, field_validator, model_validator

from isocert.errors import CellError
from isocert.model.cell_human import (
    ApproachMotionSpec,
    BvhMotionSpec,
    C3dMotionSpec,
    CsvMotionSpec,
    HumanRegionSpec,
    HumanSpec,
    MotionSpec,
    PeriodicMotionSpec,
    PlacementSpec,
    RandomReachingSpec,
    RegionLimitsSpec,
    SensingSpec,
    StaticMotionSpec,
    ViconMotionSpec,
)
from isocert.model.cell_types import (
    MAX_DESCRIPTION_CHARS,
    MAX_SEED,
    MAX_STRING_CHARS,
    SAFE_NAME_PATTERN,
    SAFE_NAME_RULE,
    SCHEMA_VERSION,
    Between,
    Distance,
    Gamma,
    JointAccel,
    JointSpeed,
    JointValue,
    Radius,
    Real,
    RobotMass,
    SafeName,
    Seconds,
    Seed,
    Speed,
    Vector3,
    is_safe_name,
)
from isocert.model.cell_types import StrictModel as _Strict
from isocert.model.yamlio import read_yaml

# Re-exported: the schema's parts live in cell_types / cell_human; callers import them here.
__all__ = [
    "MAX_SEED",
    "SAFE_NAME_PATTERN",
    "SAFE_NAME_RULE",
    "ApproachMotionSpec",
    "BvhMotionSpec",
    "C3dMotionSpec",
    "CellSpec",
    "CsvMotionSpec",
    "HumanRegionSpec",
    "HumanSpec",
    "MethodName",
    "MotionSpec",
    "PeriodicMotionSpec",
    "PlacementSpec",
    "RandomReachingSpec",
    "RegionLimitsSpec",
    "SensingSpec",
    "StaticMotionSpec",
    "ViconMotionSpec",
    "cell_json_schema",
    "is_safe_name",
    "key_path",
    "parse_cell",
    "read_yaml",
]


class ControlPointSpec(_Strict):
    frame: str = Field(description="URDF frame (link or joint frame) of the control point.")
    radius: Radius = Field(0.05, description="Sphere radius r_e around the frame, m (> 0).")
    offset: Vector3 = Field(
        [0.0, 0.0, 0.0], description="Point in the frame, m (e.g. along a forearm)."
    )
    name: SafeName | None = Field(
        None,
        description=f"Name in pairs and outputs ({SAFE_NAME_RULE}); null = the frame "
        "(required with a non-zero offset).",
    )
    contact_area: Annotated[Real, Between(1e-9, 10.0, "m^2")] | None = Field(
        None,
        description="Effective contact area A of this robot part, m^2 (e.g. 5.0e-5 for a "
        "small rounded tool edge); then the Table A.2 pressure limit applies too: "
        "v_PFL = min(F_max, p_max A) / sqrt(mu k).",
    )


class RobotSpec(_Strict):
    urdf: str = Field(
        description="URDF path relative to the cell file, or pybullet_data://<path> for the "
        "robots that ship with pybullet_data (franka_panda/panda.urdf, kuka_iiwa/model.urdf)."
    )
    base_position: Vector3 = Field([0.0, 0.0, 0.0], description="Robot base in the world, m.")
    joints: list[str] | None = Field(
        None, description="Actuated joints, in order; null = every movable joint of the URDF."
    )
    initial_q: list[JointValue] | None = Field(
        None, description="Initial joint positions, rad, one per actuated joint; null = zeros."
    )
    locked: dict[str, JointValue] = Field(
        {}, description="Joint name -> position (rad or m) for movable joints not in `joints`."
    )
    joint_velocity_limit: JointSpeed | list[JointSpeed] | None = Field(
        None, description="qdot_max, rad/s, scalar or one per joint; null = from the URDF."
    )
    joint_acceleration_limit: JointAccel | list[JointAccel] = Field(
        40.0, description="qddot_max, rad/s^2, scalar or one per joint."
    )
    moving_mass: RobotMass | None = Field(
        None, description="M, kg; null = sum of the URDF link masses that move."
    )
    payload: Annotated[Real, Between(0.0, 1e3, "kg")] = Field(
        0.0, description="m_l, kg (tool and workpiece)."
    )
    effective_mass: RobotMass | None = Field(
        None, description="m_r, kg; null = M/2 + m_l (ISO/TS 15066 A.3)."
    )
    control_points: list[ControlPointSpec | Literal["auto"]] = Field(
        min_length=1,
        description="Robot points that may touch a person; `auto` (alone, or as one list item "
        "beside explicit points) = spheres containing every moving link's URDF geometry.",
    )
    sphere_overshoot: Distance = Field(
        0.02,
        description="For `auto` control points: the largest distance a sphere may reach "
        "beyond its link's geometry across the link's axis, m.",
    )

    @field_validator("control_points", mode="before")
    @classmethod
    def _auto_alone(cls, v: Any) -> Any:
        return ["auto"] if v == "auto" else v  # `control_points: auto` is `[auto]`

    @field_validator("control_points")
    @classmethod
    def _auto_once(
        cls, v: list[ControlPointSpec | Literal["auto"]]
    ) -> list[ControlPointSpec | Literal["auto"]]:
        if v.count("auto") > 1:
            raise ValueError("`auto` at most once")
        return v


class TaskSpec(_Strict):
    """The robot's task: Cartesian waypoints of a frame, or joint-space waypoints."""

    frame: str | None = Field(
        None, description="Frame that follows the waypoints; null = the first control point."
    )
    waypoints: list[Vector3] | None = Field(
        None, min_length=2, description="Cartesian waypoints of the frame in the world, m."
    )
    joint_waypoints: list[list[JointValue]] | None = Field(
        None, min_length=2, description="Joint-space waypoints, rad, one value per joint."
    )
    durations: list[Annotated[Real, Between(0.0, 1e5, "s", open_lo=True)]] | None = Field(
        None, description="Per-segment durations, s (one per segment of the closed cycle)."
    )
    speed: Annotated[Real, Between(1e-4, 100.0, "m/s (rad/s)")] | None = Field(
        None, description="Speed limit, m/s (rad/s for joint waypoints), instead of durations."
    )
    acceleration: Annotated[Real, Between(1e-4, 1e4, "m/s^2 (rad/s^2)")] | None = Field(
        None, description="Acceleration limit, m/s^2 (rad/s^2 for joint waypoints)."
    )
    profile: Literal["minimum_jerk", "trapezoidal"] = "minimum_jerk"
    cycles: Annotated[int, Field(strict=True, ge=1, le=10_000)] = 1
    dwell: Seconds = Field(0.0, description="Rest at each waypoint, s.")

    @model_validator(mode="after")
    def _one_path(self) -> TaskSpec:
        if (self.waypoints is None) == (self.joint_waypoints is None):
            raise ValueError("give exactly one of `waypoints` (m) or `joint_waypoints` (rad)")
        if (self.durations is None) == (self.speed is None):
            raise ValueError("give exactly one of `durations` (s) or `speed` (+ `acceleration`)")
        if self.speed is not None and self.acceleration is None:
            raise ValueError("`speed` needs `acceleration` too")
        return self


class ControllerSpec(_Strict):
    """Nominal Cartesian PD (paper Table I) and the control period."""

    dt: Annotated[Real, Between(1e-5, 0.05, "s")] = Field(0.002, description="Control period, s.")
    kp: Annotated[Real, Between(0.0, 1e6, "1/s^2", open_lo=True)] = Field(
        60.0, description="K_P, 1/s^2 (paper Table I)."
    )
    kd: Annotated[Real, Between(0.0, 1e4, "1/s", open_lo=True)] = Field(
        20.0, description="K_D, 1/s (paper Table I)."
    )
    regularization: Annotated[Real, Between(1e-12, 1e3)] = Field(
        1e-3, description="lambda of the QP's |qddot|^2 term (makes it strictly convex)."
    )


class SsmSpec(_Strict):
    """Speed and separation monitoring baselines ``ssm`` / ``ssm_stop`` (ISO/TS 15066 5.5.4),
    SI units. T_r = sensor_time + reaction_time; ``isocert.methods.ssm`` gives the formula."""

    human_speed: Literal["iso", "tracked"] = Field(
        "iso",
        description="`iso`: the constant v_h (ISO 13855); `tracked`: the person's tracked speed "
        "toward the robot (camera + Kalman estimate).",
    )
    v_h: Speed = Field(
        1.6, description="Human speed for `iso`, m/s (ISO 13855: 1.6; 2.0 for reaching)."
    )
    sensor_time: Annotated[Real, Between(0.0, 60.0, "s")] | None = Field(
        None,
        description="Detection time of the sensor, s (part of T_r); null = one camera period "
        "1/human.sensing.rate_hz + human.sensing.latency.",
    )
    reaction_time: Annotated[Real, Between(0.0, 60.0, "s")] = Field(
        0.1, description="Reaction time of the robot system, s (part of T_r)."
    )
    stopping_time: Annotated[Real, Between(0.0, 60.0, "s")] | None = Field(
        None,
        description="T_s, s; null = the robot's own stopping time at the current state, "
        "max_j |qdot_j| / qddot_max_j (the default was a constant 0.3 s before issue 14).",
    )
    intrusion: Distance = Field(0.2, description="C, m.")
    human_uncertainty: Distance = Field(0.1, description="Z_d, m.")
    robot_uncertainty: Distance = Field(0.05, description="Z_r, m.")


class SafetySpec(_Strict):
    """The adaptive safe set, its covering and the ZCBF filter (paper sections III-IV)."""

    filter: Literal["zcbf", "none"] = Field(
        "zcbf", description="`none` runs the zcbf method unfiltered (to show a failing cell)."
    )
    gamma: list[Gamma] = Field([1.0, 15.0], min_length=1, description="alpha(h) = gamma h, 1/s.")
    braking: Literal["paper", "kinematic"] = "paper"
    v_star: Annotated[Real, Between(0.0, 100.0, "m/s")] = Field(
        0.0, description="v*, m/s (paper braking: only 0)."
    )
    set: Literal["paper", "extended"] = "paper"
    v_h_max: Annotated[Real, Between(0.0, 100.0, "m/s")] = Field(
        1.6, description="Human's max speed for the `extended` set, m/s."
    )
    v_up: Annotated[Real, Between(1e-3, 1e3, "m/s")] | None = Field(
        None, description="Bound for separating motion, m/s."
    )
    d_max: Annotated[Real, Between(1e-3, 1e3, "m")] | None = Field(
        None, description="Pair activation distance, m."
    )
    ellipses: Annotated[int, Field(strict=True, ge=1, le=1000)] = 100
    braking_accel: Literal["paper", "velocity_box"] = "paper"
    discrete_guard: bool = Field(
        True,
        description="Brake (fallback) when the QP's step is predicted to leave S within one "
        "control period: the ZCBF guarantee is continuous-time.",
    )
    ssm: SsmSpec = SsmSpec()


MethodName = Literal["nominal", "pfl_conservative", "pfl_scaled", "ssm", "ssm_stop", "zcbf"]


class SimSpec(_Strict):
    mode: Literal["kinematic", "dynamic"] = "kinematic"
    duration: Annotated[Real, Between(0.0, 1e5, "s", open_lo=True)] | None = Field(
        None, description="Horizon of every run, s; null = 2 x the slowest reference + 2 s."
    )
    seed: Seed = Field(0, description=f"Seed of every random source, 0 to {MAX_SEED}.")
    methods: list[MethodName] = Field(
        ["nominal", "pfl_conservative", "ssm", "zcbf"],
        min_length=1,
        description="Methods to run (isocert.methods): nominal, pfl_conservative (speed cap at "
        "v_PFL), pfl_scaled (uniform slow-down), ssm (speed scaling), ssm_stop (stop and go), "
        "zcbf (once per gamma).",
    )


class CellSpec(_Strict):
    """The validated content of a cell file (schema stage only)."""

    schema_version: Literal[1] = Field(description="Cell file format version; this isocert: 1.")
    name: SafeName = Field(description=f"The cell's name in outputs ({SAFE_NAME_RULE}).")
    description: str = Field(
        "", max_length=MAX_DESCRIPTION_CHARS, description="Free text (tabs and newlines allowed)."
    )
    robot: RobotSpec
    human: HumanSpec
    task: TaskSpec | None = None
    controller: ControllerSpec = ControllerSpec()
    safety: SafetySpec = SafetySpec()
    sim: SimSpec = SimSpec()


def cell_json_schema() -> dict[str, Any]:
    """JSON Schema of the cell file, for editors and CI checks."""
    schema = CellSpec.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "isocert cell file"
    return schema


def key_path(loc: Sequence[str | int]) -> str:
    """Render a pydantic location as ``robot.control_points[0].frame``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def _describe(error: Mapping[str, Any], data: Any) -> tuple[str, str]:
    """(key path, expected) for one pydantic error.

    Pydantic's location mixes real keys with union-branch and type tags (``float``,
    ``static``, ``function-after[...]``); a part is kept only if it indexes the input data.
    """
    loc: list[str | int] = []
    node = data
    for part in error["loc"]:
        if (isinstance(node, dict) and part in node) or (
            isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node)
        ):
            loc.append(part)
            node = node[part]
        elif error["type"] in ("extra_forbidden", "missing") and part == error["loc"][-1]:
            loc.append(part)  # the key itself is absent from (missing) or unknown to the schema
    kind = error["type"]
    if kind == "extra_forbidden":
        near = _nearest_key(loc, data)
        hint = f"did you mean {near}? " if near else ""
        return key_path(loc), f"unknown key ({hint}`isocert schema` lists the keys)"
    if kind == "missing":
        return key_path(loc), "required key is missing"
    if kind == "literal_error" and loc and loc[-1] == "schema_version":
        expected = f"schema_version {SCHEMA_VERSION} (the only version this isocert reads)"
        return key_path(loc), expected
    message = str(error["msg"]).removeprefix("Value error, ")
    return key_path(loc), f"{message} (got {_excerpt(error.get('input'))})"


def _excerpt(value: Any, limit: int = 80) -> str:
    """A short repr of the user's own value (repr escapes control characters)."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 1]}… ({len(text)} characters)"


#: Characters refused in every string of a cell: control characters (C0, DEL, C1), format
#: characters (bidirectional overrides, zero-width), line/paragraph separators, surrogates.
_REFUSED_CATEGORIES = frozenset({"Cc", "Cf", "Cs", "Zl", "Zp"})


def _bad_character(text: str, allowed: str = "") -> str | None:
    for ch in text:
        if ch not in allowed and unicodedata.category(ch) in _REFUSED_CATEGORIES:
            return ch
    return None


def check_strings(node: Any, loc: tuple[str | int, ...] = ()) -> tuple[str, str] | None:
    """(key path, problem) of the first key or string value holding a control character or
    longer than ``MAX_STRING_CHARS`` (``description``: tabs, newlines and
    ``MAX_DESCRIPTION_CHARS``); None if every string is clean. These strings reach the
    terminal, JUnit XML, HTML and PDF reports: they must be plain printable text."""
    stack: list[tuple[Any, tuple[str | int, ...]]] = [(node, loc)]
    while stack:
        value, where = stack.pop()
        if isinstance(value, dict):
            for key in value:
                if isinstance(key, str):
                    problem = _string_problem(key, "", MAX_STRING_CHARS, "key")
                    if problem:
                        return key_path(where), problem
            stack.extend((value[k], (*where, k)) for k in reversed(list(value)))
        elif isinstance(value, list):
            stack.extend((value[i], (*where, i)) for i in reversed(range(len(value))))
        elif isinstance(value, str):
            is_description = where == ("description",)
            allowed, limit = (
                ("\t\n", MAX_DESCRIPTION_CHARS) if is_description else ("", MAX_STRING_CHARS)
            )
            problem = _string_problem(value, allowed, limit, "text")
            if problem:
                return key_path(where), problem
    return None


def _string_problem(text: str, allowed: str, limit: int, what: str) -> str | None:
    if len(text) > limit:
        return f"{what} of at most {limit} characters, got {len(text)}"
    ch = _bad_character(text, allowed)
    if ch is not None:
        return (
            f"{what} without control or format characters; found U+{ord(ch):04X} in "
            f"{_excerpt(text)}"
        )
    return None


def _model_of(annotation: Any, node: Any) -> type[BaseModel] | None:
    """The model class an annotation holds for ``node`` (through Optional, list, Annotated
    and the ``type``-discriminated unions of human.motion)."""
    import typing

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    origin = typing.get_origin(annotation)
    if origin is list and args:
        return _model_of(args[0], None)
    models = [m for m in (_model_of(a, node) for a in args) if m is not None]
    if len(models) > 1 and isinstance(node, dict):
        for m in models:
            field = m.model_fields.get("type")
            if field is not None and node.get("type") in typing.get_args(field.annotation):
                return m
        return None
    return models[0] if len(models) == 1 else None


def _nearest_key(loc: Sequence[str | int], data: Any) -> str | None:
    """The known key closest to the unknown ``loc[-1]`` at its place in the cell, or None."""
    import difflib

    model: type[BaseModel] | None = CellSpec
    node = data
    for part in loc[:-1]:
        if model is None:
            return None
        if isinstance(part, int):
            node = node[part] if isinstance(node, list) and part < len(node) else None
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        node = node.get(part) if isinstance(node, dict) else None
        model = _model_of(field.annotation, node)
    if model is None or not loc or not isinstance(loc[-1], str):
        return None
    close = difflib.get_close_matches(loc[-1], list(model.model_fields), n=1, cutoff=0.6)
    return close[0] if close else None


def _most_specific(errors: Sequence[Mapping[str, Any]]) -> Mapping[str, Any]:
    """The error to report: the first, unless it only says a value of a union is not of its
    first type (``str``) while another branch at the same key refused it for a reason (a
    chain `{along: ..., count: 1}` is no string, but the count is what is wrong)."""
    first = errors[0]
    if not str(first["type"]).endswith("_type") or len(first["loc"]) < 2:
        return first
    prefix = tuple(first["loc"][:-1])
    for e in errors[1:]:
        loc = tuple(e["loc"])
        if loc[: len(prefix)] == prefix and not str(e["type"]).endswith("_type"):
            return e
    return first


def parse_cell(data: Any, file: str) -> CellSpec:
    """Validate already-parsed YAML data against the schema; ``file`` names it in errors."""
    if not isinstance(data, dict):
        raise CellError(
            file,
            "",
            f"a mapping of keys (schema_version, name, robot, human), got {type(data).__name__}",
        )
    try:
        spec = CellSpec.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()
        path, expected = _describe(_most_specific(errors), data)
        more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
        raise CellError(file, path, expected + more) from None
    bad = check_strings(data)
    if bad is not None:
        raise CellError(file, *bad)
    return spec
