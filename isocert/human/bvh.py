"""BVH (Biovision hierarchy) reader: joints' global positions by forward kinematics.

Split from :mod:`isocert.human.recorded` (which re-exports :func:`read_bvh`). The parser is
iterative (no recursion) and refuses nesting deeper than :data:`MAX_BVH_DEPTH` and more
than :data:`MAX_BVH_JOINTS` joints; errors name the file and line, never its content.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from isocert.errors import CellError, ModelError
from isocert.human.motion import FloatArray
from isocert.human.source_file import read_motion_text
from isocert.human.take import UNIT_TO_M, RecordedTake, Unit


@dataclass(frozen=True)
class _BvhJoint:
    name: str
    parent: int  # index in the joint list, -1 for the root
    offset: FloatArray  # (3,), file units
    channels: tuple[str, ...]


MAX_BVH_DEPTH = 100
"""Deepest joint nesting read from a BVH file (a human skeleton has fewer than 30 levels)."""
MAX_BVH_JOINTS = 1000
"""Most joints (and end sites) read from a BVH file."""


def _parse_hierarchy(tokens: list[tuple[str, int]], path: Path) -> tuple[list[_BvhJoint], int]:
    """Joints in file order (parents first) and the index of the token after the hierarchy.

    Iterative (an explicit stack of open joints), so deep nesting cannot exhaust Python's
    recursion; nesting beyond :data:`MAX_BVH_DEPTH` is refused.
    """
    joints: list[_BvhJoint] = []
    pos = 0

    def take(expected: str | None = None) -> tuple[str, int]:
        nonlocal pos
        if pos >= len(tokens):
            raise CellError(
                str(path), "HIERARCHY", f"{expected or 'more tokens'} before the end of the file"
            )
        tok, line = tokens[pos]
        if expected is not None and tok != expected:
            raise CellError(str(path), f"line {line}", f"{expected!r} there (BVH HIERARCHY)")
        pos += 1
        return tok, line

    def numbers(n: int) -> FloatArray:
        vals = []
        for _ in range(n):
            tok, line = take()
            try:
                vals.append(float(tok))
            except ValueError:
                raise CellError(str(path), f"line {line}", "a number (an OFFSET value)") from None
        arr = np.array(vals)
        if not np.all(np.isfinite(arr)):
            raise CellError(str(path), f"line {line}", "finite OFFSET values")
        return arr

    def open_joint(name: str, parent: int) -> int:
        if len(joints) >= MAX_BVH_JOINTS:
            raise CellError(str(path), "HIERARCHY", f"at most {MAX_BVH_JOINTS} joints")
        take("{")
        take("OFFSET")
        offset = numbers(3)
        channels: tuple[str, ...] = ()
        if pos < len(tokens) and tokens[pos][0] == "CHANNELS":
            take("CHANNELS")
            count_tok, line = take()
            if not count_tok.isdigit() or int(count_tok) > 6:
                raise CellError(str(path), f"line {line}", "a channel count from 0 to 6")
            channels = tuple(take()[0] for _ in range(int(count_tok)))
            if any(c not in _CHANNELS for c in channels) or len(set(channels)) != len(channels):
                raise CellError(
                    str(path),
                    f"line {line}",
                    f"distinct channels among {', '.join(sorted(_CHANNELS))}",
                )
        joints.append(_BvhJoint(name, parent, offset, channels))
        return len(joints) - 1

    take("HIERARCHY")
    take("ROOT")
    stack = [open_joint(take()[0], -1)]
    while stack:
        tok, line = take()
        if tok == "}":
            stack.pop()
        elif tok == "JOINT":
            if len(stack) >= MAX_BVH_DEPTH:
                raise CellError(
                    str(path),
                    f"line {line}",
                    f"joints nested at most {MAX_BVH_DEPTH} deep (a human skeleton has fewer "
                    "than 30 levels)",
                )
            stack.append(open_joint(take()[0], stack[-1]))
        elif tok == "End":
            take("Site")
            take("{")
            take("OFFSET")
            end_offset = numbers(3)
            take("}")
            parent = stack[-1]
            joints.append(_BvhJoint(f"{joints[parent].name}_end", parent, end_offset, ()))
        else:
            raise CellError(str(path), f"line {line}", "JOINT, End Site or '}' there")
    if pos < len(tokens) and tokens[pos][0] == "ROOT":
        raise CellError(
            str(path),
            f"line {tokens[pos][1]}",
            "a single ROOT (several skeletons are not supported)",
        )
    return joints, pos


_CHANNELS = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"}


def read_bvh(
    path: str | Path,
    *,
    unit: Unit = "cm",
    euler: Literal["intrinsic", "extrinsic"] = "intrinsic",
    rotation_order: str | None = None,
    up_axis: Literal["y", "z"] = "y",
) -> RecordedTake:
    """Read a BVH file and compute every joint's global position by forward kinematics.

    Standard BVH (Biovision; Blender and most tools): a joint's rotation channels, in the
    order listed (e.g. ``Zrotation Xrotation Yrotation``, degrees), compose intrinsically,
    ``R = Rz @ Rx @ Ry``; the local translation is OFFSET (+ position channels); globally
    ``R_j = R_parent @ R_local`` and ``p_j = p_parent + R_parent @ t_local``. End sites
    become segments ``<joint>_end``.

    Args:
        unit: the file's length unit (BVH does not store one). Default ``"cm"``, the usual
            BVH unit; the human-robot-animations files are in ``"mm"``.
        euler: ``"extrinsic"`` reads the angles as rotations about fixed axes instead
            (``R = Ry @ Rx @ Rz`` for ``Z X Y``), for writers that used SciPy's lower-case
            ``as_euler``.
        rotation_order: e.g. ``"ZXY"``: read every joint's angles in this axis order,
            whatever its CHANNELS line says (for writers whose header disagrees with data).
        up_axis: the file's vertical axis. ``"y"`` (default: the BVH convention, Blender,
            MotionBuilder, CMU) is turned Z-up, isocert's convention, by
            ``(x, y, z) -> (x, -z, y)`` (a +90 deg roll about x); ``"z"`` keeps the axes.

    The human-robot-animations BVH files (written by its ``viconCSV_to_bvh.py``) need
    ``unit="mm", euler="extrinsic", rotation_order="ZXY"`` and are Y-up: their root line
    declares ``Zrotation Yrotation Xrotation`` but holds z, x, y angles from
    ``Rotation.as_euler('zxy')``. Read that way, the Handover take reproduces the Vicon
    CSV within about 1-2 cm with the default ``up_axis="y"``.
    """
    path = Path(path)
    if unit not in UNIT_TO_M:
        raise ModelError(f"unit must be one of {sorted(UNIT_TO_M)}, got {unit!r}")
    if up_axis not in ("y", "z"):
        raise ModelError(f"up_axis must be 'y' or 'z', got {up_axis!r}")
    if rotation_order is not None and sorted(rotation_order) != ["X", "Y", "Z"]:
        raise ModelError(f"rotation_order must be a permutation of 'XYZ', got {rotation_order!r}")
    text = read_motion_text(path, "BVH")
    head, sep, motion = text.partition("MOTION")
    if not sep:
        raise CellError(str(path), "", "a MOTION section after the HIERARCHY")
    tokens = [(tok, n + 1) for n, line in enumerate(head.splitlines()) for tok in line.split()]
    joints, _ = _parse_hierarchy(tokens, path)
    motion_lines = [ln.split() for ln in motion.splitlines() if ln.strip()]
    header_line = head.count("\n") + 1
    if (
        len(motion_lines) < 2
        or motion_lines[0][:1] != ["Frames:"]
        or motion_lines[1][:2] != ["Frame", "Time:"]
    ):
        raise CellError(
            str(path), f"line {header_line + 1}", "'Frames: N' and 'Frame Time: dt' after MOTION"
        )
    try:
        n_frames = int(motion_lines[0][1])
        frame_time = float(motion_lines[1][2])
    except (IndexError, ValueError):
        raise CellError(
            str(path), f"line {header_line + 1}", "an integer frame count and a frame time in s"
        ) from None
    if not (n_frames > 0 and np.isfinite(frame_time) and frame_time > 0.0):
        raise CellError(
            str(path), "MOTION", f"a positive frame count and time, got {n_frames}, {frame_time} s"
        )
    n_channels = sum(len(j.channels) for j in joints)
    rows = motion_lines[2:]
    widths = sorted({len(r) for r in rows})
    if len(rows) != n_frames or widths != [n_channels]:
        raise CellError(
            str(path),
            "MOTION",
            f"{n_frames} frame rows of {n_channels} values (the HIERARCHY declares "
            f"{n_channels} channels), got {len(rows)} rows of {_span(widths)} values",
        )
    try:
        data = np.array(rows, dtype=np.float64)
    except ValueError:
        raise CellError(str(path), "MOTION", "numbers only in the frame rows") from None
    if not np.all(np.isfinite(data)):
        raise CellError(str(path), "MOTION", "finite numbers only in the frame rows")
    positions = _forward_kinematics(joints, data, euler, rotation_order)
    factor = UNIT_TO_M[unit]
    if up_axis == "y":
        segments = {
            j.name: np.column_stack([p[:, 0], -p[:, 2], p[:, 1]]) * factor
            for j, p in zip(joints, positions, strict=True)
        }
        axes = "Y up turned Z up: (x, y, z) -> (x, -z, y)"
    else:
        segments = {j.name: positions[k] * factor for k, j in enumerate(joints)}
        axes = "Z up as in the file"
    t = np.arange(n_frames, dtype=np.float64) * frame_time
    convention = f"{euler} Euler" + (f", angles read as {rotation_order}" if rotation_order else "")
    return RecordedTake(
        1.0 / frame_time,
        t,
        segments,
        f"{path} (BVH, {n_frames} frames at {1 / frame_time:g} Hz, {unit}, {convention})",
        unit=f"{unit} (the cell's `unit`; BVH stores none, default cm)",
        conventions=f"BVH: {axes}; {convention}; end sites as <joint>_end",
    )


def _span(values: list[int]) -> str:
    """``"133"`` or ``"12-133"``: the range of a sorted list of counts."""
    if not values:
        return "no"
    return f"{values[0]}" if values[0] == values[-1] else f"{values[0]}-{values[-1]}"


def _forward_kinematics(
    joints: list[_BvhJoint], data: FloatArray, euler: str, rotation_order: str | None
) -> list[FloatArray]:
    """Global positions (F, 3) per joint, in file units."""
    from scipy.spatial.transform import Rotation  # scipy.spatial: ~0.25 s to import

    F = len(data)
    rotations: list[Rotation] = []
    positions: list[FloatArray] = []
    column = 0
    for joint in joints:
        values = data[:, column : column + len(joint.channels)]
        column += len(joint.channels)
        translation = np.broadcast_to(joint.offset, (F, 3)).copy()
        axes = ""
        angle_cols = []
        for k, ch in enumerate(joint.channels):
            if ch.endswith("position"):
                translation[:, "XYZ".index(ch[0])] += values[:, k]
            else:
                axes += ch[0]
                angle_cols.append(k)
        if axes:
            order = rotation_order if rotation_order and len(axes) == 3 else axes
            seq = order.upper() if euler == "intrinsic" else order.lower()
            local = Rotation.from_euler(seq, values[:, angle_cols], degrees=True)
        else:
            local = Rotation.identity(F)
        if joint.parent < 0:
            rotations.append(local)
            positions.append(translation)
        else:
            parent_rot = rotations[joint.parent]
            rotations.append(parent_rot * local)
            positions.append(positions[joint.parent] + parent_rot.apply(translation))
    return positions
