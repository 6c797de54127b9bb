"""Building blocks of the cell schema: number ranges with units, safe names, the strict base model.

Used by :mod:`isocert.model.cell` (robot, task, controller, safety, sim) and
:mod:`isocert.model.cell_human` (regions, sensing, human motion). Units are SI.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    GetCoreSchemaHandler,
    GetJsonSchemaHandler,
)
from pydantic_core import core_schema

SCHEMA_VERSION = 1

#: Names that become part of file names, pairs and report anchors (cell name, region ids,
#: control-point names): 1-64 characters from A-Z a-z 0-9 _ . - , not starting with . or -.
SAFE_NAME_PATTERN = r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}$"
SAFE_NAME_RULE = (
    "1-64 characters from A-Z a-z 0-9 _ . - (not starting with . or -), so that it cannot "
    "become a path"
)
#: Longest string anywhere in a cell file (characters); `description` may hold more.
MAX_STRING_CHARS = 1024
MAX_DESCRIPTION_CHARS = 4000
#: Seeds are 32-bit unsigned integers (every random source is seeded from them).
MAX_SEED = 2**32 - 1

_SAFE_NAME = re.compile(SAFE_NAME_PATTERN)

# strict: a YAML `true` is not 1.0 kg; allow_inf_nan=False: `.nan` and `.inf` are refused.
Real = Annotated[float, Field(strict=True, allow_inf_nan=False)]


@dataclass(frozen=True)
class Between:
    """Annotated metadata: a number in [lo, hi] (or (lo, hi] with ``open_lo``); the error
    gives the range with its unit, the JSON Schema the same bounds."""

    lo: float
    hi: float
    unit: str = ""
    open_lo: bool = False

    @property
    def text(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        low = "greater than" if self.open_lo else "greater than or equal to"
        return f"a number {low} {self.lo:g}{unit} and at most {self.hi:g}{unit}"

    def check(self, value: float) -> float:
        if (value <= self.lo if self.open_lo else value < self.lo) or value > self.hi:
            raise ValueError(self.text)
        return value

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> core_schema.CoreSchema:
        return core_schema.no_info_after_validator_function(self.check, handler(source))

    def __get_pydantic_json_schema__(
        self, schema: core_schema.CoreSchema, handler: GetJsonSchemaHandler
    ) -> dict[str, Any]:
        out = dict(handler(schema))
        out["exclusiveMinimum" if self.open_lo else "minimum"] = self.lo
        out["maximum"] = self.hi
        return out


def is_safe_name(value: str) -> bool:
    """True if ``value`` may name a cell, region or control point (``SAFE_NAME_RULE``)."""
    return _SAFE_NAME.fullmatch(value) is not None


def _safe_name(value: str) -> str:
    if not is_safe_name(value):
        raise ValueError(f"a name of {SAFE_NAME_RULE}")
    return value


SafeName = Annotated[str, AfterValidator(_safe_name)]
Metres = Annotated[Real, Between(-1e3, 1e3, "m")]
Vector3 = Annotated[list[Metres], Field(min_length=3, max_length=3)]
Degrees3 = Annotated[
    list[Annotated[Real, Between(-360.0, 360.0, "deg")]], Field(min_length=3, max_length=3)
]
JointValue = Annotated[Real, Between(-1e3, 1e3, "rad (m for prismatic joints)")]
Radius = Annotated[Real, Between(1e-3, 2.0, "m")]
Seconds = Annotated[Real, Between(0.0, 1e5, "s")]
Seed = Annotated[int, Field(strict=True, ge=0, le=MAX_SEED)]
Distance = Annotated[Real, Between(0.0, 10.0, "m")]
Speed = Annotated[Real, Between(1e-3, 100.0, "m/s")]
Gamma = Annotated[Real, Between(1e-3, 1e4, "1/s")]
JointSpeed = Annotated[Real, Between(0.0, 1e3, "rad/s (m/s for prismatic joints)", open_lo=True)]
JointAccel = Annotated[Real, Between(1e-3, 1e5, "rad/s^2 (m/s^2 for prismatic joints)")]
RobotMass = Annotated[Real, Between(1e-2, 1e5, "kg")]


class StrictModel(BaseModel):
    """Unknown keys are errors (a typo must not pass silently); models are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)
