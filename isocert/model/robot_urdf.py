"""Reading a robot from a URDF file: the path, the XML checks and Pinocchio's reduced model.

The file side of ``isocert.model.robot`` (which does no IO itself): ``resolve_urdf_path``
turns a cell's ``robot.urdf`` into a file, ``reduced_model`` reads and checks it
(``isocert.model.urdf_check``), builds the Pinocchio model, locks the joints left out and
shifts the root to the base position. ``RobotModel.from_urdf`` wraps the result.
"""

from __future__ import annotations

import difflib
import math
import unicodedata
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from isocert.errors import ModelError, UrdfError
from isocert.model.urdf_check import check_urdf, read_urdf

FloatArray = NDArray[np.float64]

PYBULLET_DATA_PREFIX = "pybullet_data://"

_MOVABLE_TYPES = ("revolute", "continuous", "prismatic")
# Unicode categories refused in a URDF path: control, format, surrogate, line separators.
_CONTROL = frozenset({"Cc", "Cf", "Cs", "Zl", "Zp"})


def _clip(text: str, limit: int = 120) -> str:
    return text if len(text) <= limit else text[: limit - 1] + "…"


@dataclass(frozen=True)
class ReducedModel:
    """A Pinocchio model reduced to the actuated joints, with what ``RobotModel`` needs:
    joint order (n,), the index map to Pinocchio's (None: identical), limits (n,) rad
    (m), speed limits (n,) rad/s, the locked joints' positions and the base (3,) m."""

    model: Any
    urdf_path: Path
    joint_names: tuple[str, ...]
    to_pin: NDArray[np.intp] | None
    q_lower: FloatArray
    q_upper: FloatArray
    velocity_limit: FloatArray
    locked: Mapping[str, float]
    base_position: FloatArray


def resolve_urdf_path(spec: str, relative_to: Path) -> Path:
    """Resolve a URDF reference from a cell file to an existing file.

    Args:
        spec: ``pybullet_data://dir/robot.urdf`` (a file shipped with the
            ``pybullet_data`` package; it may not leave the package), an absolute
            path, or a path relative to ``relative_to``.
        relative_to: folder the relative paths are taken from (the cell file's
            folder); if a file is given, its folder is used.

    Returns:
        The resolved absolute path.

    Raises:
        ModelError: the spec is empty, holds a control character (a NUL byte), leaves
            pybullet_data, or names no regular file.
    """
    if not spec.strip():
        raise ModelError("empty URDF path: give a file path or pybullet_data://dir/robot.urdf")
    bad = next((ch for ch in spec if unicodedata.category(ch) in _CONTROL), None)
    if bad is not None:
        raise ModelError(
            f"URDF path {_clip(repr(spec))} holds the control character U+{ord(bad):04X}; "
            f"give a plain file path"
        )
    if spec.startswith(PYBULLET_DATA_PREFIX):
        import pybullet_data  # lazy: only cells that use it pay for the import

        data_dir = Path(pybullet_data.getDataPath()).resolve()
        inner = spec[len(PYBULLET_DATA_PREFIX) :]
        path = (data_dir / inner).resolve()
        if Path(inner).is_absolute() or not path.is_relative_to(data_dir):
            raise ModelError(
                f"URDF {spec!r} leaves pybullet_data ({data_dir}): a pybullet_data:// path "
                f"names a file inside that package, e.g. pybullet_data://kuka_iiwa/model.urdf"
            )
        if not path.is_file():
            raise ModelError(
                f"URDF {spec!r} not found: {path} does not exist in pybullet_data ({data_dir}); "
                f"list that folder for the robots it ships"
            )
        return path
    base = relative_to.parent if relative_to.is_file() else relative_to
    path = Path(spec).expanduser()
    if not path.is_absolute():
        path = base / path
    path = path.resolve()
    if not path.is_file():
        what = "is not a regular file" if path.exists() else "does not exist"
        raise ModelError(
            f"URDF {spec!r} not found: {path} {what} (relative paths are taken from {base})"
        )
    return path


def _close_matches(name: str, candidates: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, candidates, n=3, cutoff=0.6)
    return f"did you mean {', '.join(repr(c) for c in close)}? " if close else ""


@dataclass(frozen=True)
class _JointSpec:
    """What the URDF text says about one movable joint's limits (SI, inf = none)."""

    lower: float
    upper: float
    velocity: float


def _read_attr(limit: ET.Element, key: str, joint: str, urdf: Path) -> float | None:
    text = limit.get(key)
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise ModelError(
            f"{urdf}: joint {joint!r} has <limit {key}={text!r}>, which is not a number"
        ) from None
    if math.isnan(value):
        raise ModelError(f"{urdf}: joint {joint!r} has <limit {key}=NaN>; give a number")
    return value


def _parse_urdf(urdf: Path) -> tuple[str, dict[str, _JointSpec], float]:
    """Read and check the URDF (``isocert.model.urdf_check``), turn continuous joints into
    revolute ones, collect the limits.

    Returns the URDF text Pinocchio should load, the limits per movable joint and the
    total link mass (kg) the text lists.
    A missing lower/upper attribute (or a continuous joint) means no position
    limit: URDFs in the wild omit them to say "unlimited", and the URDF default
    of 0 would otherwise freeze the joint. A missing or non-positive velocity
    means no velocity limit.
    """
    root = read_urdf(urdf)
    total_mass = check_urdf(root, urdf)
    specs: dict[str, _JointSpec] = {}
    for joint in root.findall("joint"):
        name = joint.get("name", "")
        kind = joint.get("type", "")
        if kind not in _MOVABLE_TYPES:
            continue
        limit = joint.find("limit")
        if limit is None:
            # urdfdom rejects revolute/prismatic joints without <limit>.
            limit = ET.SubElement(joint, "limit", {"effort": "0", "velocity": "0"})
        lower = _read_attr(limit, "lower", name, urdf)
        upper = _read_attr(limit, "upper", name, urdf)
        velocity = _read_attr(limit, "velocity", name, urdf)
        if kind == "continuous":
            lower = upper = None
            joint.set("type", "revolute")
        lo = -math.inf if lower is None else lower
        hi = math.inf if upper is None else upper
        if lo > hi:
            raise ModelError(
                f"{urdf}: joint {name!r} has lower limit {lo} > upper limit {hi}; "
                f"swap them, or remove both attributes if the joint has no limit"
            )
        vel = math.inf if velocity is None or velocity <= 0.0 else velocity
        specs[name] = _JointSpec(lo, hi, vel)
        for key in ("effort", "velocity"):
            limit.attrib.setdefault(key, "0")
    return ET.tostring(root, encoding="unicode"), specs, total_mass


def _shift_root(model: Any, offset: FloatArray) -> None:
    """Translate everything attached to the universe joint by offset (3,) m, in place."""
    for j in range(1, model.njoints):
        if model.parents[j] == 0:
            placement = model.jointPlacements[j]
            model.jointPlacements[j] = pin.SE3(placement.rotation, placement.translation + offset)
    for i in range(1, model.nframes):
        frame = model.frames[i]
        if frame.parentJoint == 0:
            frame.placement = pin.SE3(
                frame.placement.rotation, frame.placement.translation + offset
            )
            model.frames[i] = frame
    body = model.inertias[0]
    model.inertias[0] = pin.Inertia(body.mass, body.lever + offset, body.inertia)


def reduced_model(
    urdf: Path,
    *,
    joints: Sequence[str] | None = None,
    locked: Mapping[str, float] | None = None,
    base_position: Sequence[float] = (0.0, 0.0, 0.0),
) -> ReducedModel:
    """Read ``urdf`` and build its model reduced to ``joints`` (``RobotModel.from_urdf``)."""
    urdf = Path(urdf)
    text, specs, total_mass = _parse_urdf(urdf)
    try:
        full = pin.buildModelFromXML(text)
    except (ValueError, RuntimeError) as exc:
        raise UrdfError(f"Pinocchio cannot build a model from {urdf}: {exc}") from exc
    built_mass = float(sum(full.inertias[j].mass for j in range(full.njoints)))
    if not math.isclose(built_mass, total_mass, rel_tol=1e-9, abs_tol=1e-9):
        raise UrdfError(
            f"{urdf}: Pinocchio built {built_mass:.6g} kg of links from a URDF that lists "
            f"{total_mass:.6g} kg; a link's <inertial> was dropped (see its messages above)"
        )
    movable: list[str] = []
    for j in range(1, full.njoints):
        name = str(full.names[j])
        joint = full.joints[j]
        if joint.nq != 1 or joint.nv != 1:
            raise ModelError(
                f"{urdf}: joint {name!r} is a {joint.shortname()} with {joint.nv} DoF; "
                f"isocert models fixed-base arms with 1-DoF joints: make it fixed in the URDF"
            )
        movable.append(name)
    if not movable:
        raise ModelError(f"{urdf} has no movable (revolute/continuous/prismatic) joint")

    actuated = list(movable) if joints is None else [str(name) for name in joints]
    if not actuated:
        raise ModelError(f"{urdf}: joints is empty; list at least one of {movable}")
    _check_joint_names(actuated, movable, urdf, "joints")
    if len(set(actuated)) != len(actuated):
        dupes = sorted({name for name in actuated if actuated.count(name) > 1})
        raise ModelError(f"{urdf}: joints lists {dupes} more than once; list each joint once")
    locked = dict(locked or {})
    _check_joint_names(list(locked), movable, urdf, "locked")
    both = sorted(set(locked) & set(actuated))
    if both:
        raise ModelError(
            f"{urdf}: {both} are both actuated (joints) and locked; remove them from one list"
        )

    q_ref = pin.neutral(full)
    lock_ids: list[int] = []
    lock_values: dict[str, float] = {}
    for name in movable:
        if name in actuated:
            continue
        value = float(locked.get(name, 0.0))
        spec = specs[name]
        if not (math.isfinite(value) and spec.lower <= value <= spec.upper):
            raise ModelError(
                f"{urdf}: joint {name!r} would be locked at {value}, outside its limits "
                f"[{spec.lower}, {spec.upper}]; give a position inside them in locked"
            )
        jid = full.getJointId(name)
        q_ref[full.idx_qs[jid]] = value
        lock_ids.append(jid)
        lock_values[name] = value
    model = pin.buildReducedModel(full, lock_ids, q_ref)

    position = np.asarray(base_position, dtype=np.float64)
    if position.shape != (3,) or not np.all(np.isfinite(position)):
        raise ModelError(
            f"base_position must be 3 finite numbers in m, got {list(np.ravel(position))}"
        )
    if np.any(position != 0.0):
        _shift_root(model, position)

    pin_index = [model.idx_vs[model.getJointId(name)] for name in actuated]
    to_pin = np.asarray(pin_index, dtype=np.intp)
    identity = bool(np.array_equal(to_pin, np.arange(len(actuated))))
    return ReducedModel(
        model,
        urdf_path=urdf,
        joint_names=tuple(actuated),
        to_pin=None if identity else to_pin,
        q_lower=np.array([specs[name].lower for name in actuated]),
        q_upper=np.array([specs[name].upper for name in actuated]),
        velocity_limit=np.array([specs[name].velocity for name in actuated]),
        locked=lock_values,
        base_position=position,
    )


def _check_joint_names(names: list[str], movable: list[str], urdf: Path, what: str) -> None:
    for name in names:
        if name not in movable:
            raise ModelError(
                f"{urdf}: {what} names {name!r}, which is not a movable joint; "
                f"{_close_matches(name, movable)}available joints are {movable}"
            )
