"""The robot spec file (TOML): which URDF joints are which leg joints, and where each sole is.

Example (the spec of the bundled ``kid13``)::

    name = "kid13"
    urdf = "kid13.urdf"          # relative to the spec file
    base_link = "torso"          # optional; default: the URDF's root link

    [legs.left]
    hip_yaw = "l_hip_yaw"        # ... and hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll
    [legs.left.sole]
    center = [0.025, 0.0, -0.05] # [m] sole centre in the foot link frame (child of ankle_roll)
    length = 0.15                # [m] along the foot link's x axis
    width = 0.09                 # [m] along the foot link's y axis

    [nominal]                    # optional: angles [rad] for joints outside the legs
    head_pan = 0.0
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from unigait.errors import RobotSpecError, read_toml, validation_message

ROLES = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
SIDES = ("left", "right")


class SoleSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    center: tuple[float, float, float] = Field(description="sole centre in the foot link frame [m]")
    length: float = Field(gt=0, le=1.0, description="sole length along the foot x axis [m]")
    width: float = Field(gt=0, le=1.0, description="sole width along the foot y axis [m]")
    rpy: tuple[float, float, float] = Field(
        default=(0.0, 0.0, 0.0), description="sole frame orientation in the foot link frame [rad]"
    )


class LegSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    hip_yaw: str
    hip_roll: str
    hip_pitch: str
    knee: str
    ankle_pitch: str
    ankle_roll: str
    sole: SoleSpec

    def joints(self) -> tuple[str, ...]:
        """The six joint names in hip-to-foot order (ROLES)."""
        return tuple(getattr(self, r) for r in ROLES)


class LegsSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    left: LegSpec
    right: LegSpec


class RobotSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: str = Field(min_length=1)
    urdf: str = Field(min_length=1, description="URDF path, relative to the spec file")
    base_link: str | None = None
    legs: LegsSpec
    nominal: dict[str, float] = Field(default_factory=dict)


def load_spec(path: str | Path) -> RobotSpec:
    """Read and validate a spec file; errors name the file and the field."""
    data = read_toml(path, "robot spec file", RobotSpecError)
    try:
        return RobotSpec.model_validate(data)
    except ValidationError as exc:
        raise RobotSpecError(validation_message(exc, f"{path}: field ")) from None
