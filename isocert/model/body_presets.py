"""``human.body`` presets: the ISO/TS 15066 regions of a body and the take segments that carry
them, so a cell need not list twenty lines of regions and segments.

``upper_body`` covers hands, lower arms, upper arms, chest and head of a Vicon "Global Angle"
CSV (segments of ``../shared/data/human_motion/vicon``) or a BVH skeleton (its joints): the
arms as chains of spheres between their joints (``ChainSpec``), hands, chest and head as one
sphere each. Radii (m) are those of an adult's limbs (hand and forearm 0.045-0.05, upper arm
0.055, chest 0.12, head 0.10, roughly half the widths of DIN 33402-2 50th percentile), rounded
up: the sphere of a region must hold the body part, not its bone.
"""

from __future__ import annotations

from typing import Any

#: (region id, ISO region key, radius [m], segment or [segment, segment] for a chain)
Row = tuple[str, str, float, str | list[str]]

_ARM = "upper_arms_and_elbow_joints"
_FOREARM = "lower_arms_and_wrist_joints"

PRESETS: dict[str, dict[str, list[Row]]] = {
    "upper_body": {
        "vicon_csv": [
            ("right_hand", "hands_and_fingers", 0.05, "right_hand"),
            ("left_hand", "hands_and_fingers", 0.05, "left_hand"),
            ("right_lower_arm", _FOREARM, 0.045, ["right_elbow", "right_hand"]),
            ("left_lower_arm", _FOREARM, 0.045, ["left_elbow", "left_hand"]),
            ("right_upper_arm", _ARM, 0.055, ["right_shoulder", "right_elbow"]),
            ("left_upper_arm", _ARM, 0.055, ["left_shoulder", "left_elbow"]),
            ("chest", "chest", 0.12, "collar"),
            ("head", "skull_and_forehead", 0.10, "head"),
        ],
        "bvh": [
            ("right_hand", "hands_and_fingers", 0.05, "right_hand"),
            ("left_hand", "hands_and_fingers", 0.05, "left_hand"),
            ("right_lower_arm", _FOREARM, 0.045, ["right_forearm", "right_hand"]),
            ("left_lower_arm", _FOREARM, 0.045, ["left_forearm", "left_hand"]),
            ("right_upper_arm", _ARM, 0.055, ["right_upper_arm", "right_forearm"]),
            ("left_upper_arm", _ARM, 0.055, ["left_upper_arm", "left_forearm"]),
            ("chest", "chest", 0.12, "neck"),
            ("head", "skull_and_forehead", 0.10, "head"),
        ],
    }
}


def expand_body(data: dict[str, Any]) -> dict[str, Any]:
    """The ``human`` mapping with ``body: <preset>`` written out as ``regions`` and
    ``motion.segments`` (raw YAML data, validated afterwards like any cell); ValueError if
    the preset cannot apply (unknown preset, no recorded motion of a supported type, or
    regions / segments given as well)."""
    body = data.get("body")
    if body is None:
        return data
    if not isinstance(body, str) or body not in PRESETS:
        raise ValueError(f"body: one of {', '.join(sorted(PRESETS))}, got {body!r}")
    table = PRESETS[body]
    motion = data.get("motion")
    kind = motion.get("type") if isinstance(motion, dict) else None
    if kind not in table:
        raise ValueError(
            f"body: {body} maps regions to the segments of a recorded take: human.motion "
            f"needs type {' or '.join(sorted(table))} (got {kind!r})"
        )
    assert isinstance(motion, dict)
    if "regions" in data:
        raise ValueError(f"body: {body} writes human.regions: omit `regions` (or `body`)")
    if "segments" in motion:
        raise ValueError(f"body: {body} writes human.motion.segments: omit `segments`")
    rows = table[kind]
    out = {k: v for k, v in data.items() if k != "body"}
    out["regions"] = [
        {"id": rid, "region": key, "radius": radius, "contact": "transient"}
        for rid, key, radius, _ in rows
    ]
    out["motion"] = {**motion, "segments": {rid: seg for rid, _, _, seg in rows}}
    out["body"] = body
    return out
