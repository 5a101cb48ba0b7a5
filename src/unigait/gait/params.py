"""Gait parameters: a typed, validated set, with presets and overrides from TOML or ``name=value``.

Every field carries its unit and allowed range; a value outside it raises ``ParameterError`` naming
the field, the value and the range before anything is solved.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from pydantic.fields import FieldInfo

from unigait.errors import ParameterError, read_toml, validation_message


class CyclicParams(BaseModel):
    """One cyclic walking step (paper Sect. 2): SSP (toe-off -> apex -> heel strike) then DSP
    (heel roll -> both flat -> toe roll), ending in the mirror image of its start one step ahead."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    speed: float = Field(0.4, gt=0.0, le=1.0, description="walking speed [m/s]")
    step_length: float = Field(0.2, gt=0.0, le=0.4, description="L_step, foothold to foothold along x [m]")
    step_height: float = Field(0.04, ge=0.0, le=0.15, description="H_step, swing ankle rise at the apex [m]")
    double_support: float = Field(0.3, gt=0.05, lt=0.8, description="share of the step in double support [-]")
    apex_timing: float = Field(0.5, gt=0.1, lt=0.9, description="swing apex as share of single support [-]")
    ds_heel: float = Field(0.3, gt=0.0, lt=1.0, description="heel-roll share of double support [-]")
    ds_flat: float = Field(0.4, gt=0.0, lt=1.0, description="both-feet-flat share of double support [-]")
    toe_off_angle: float = Field(0.1, ge=0.0, le=0.6, description="q_b, rear sole pitch at toe-off [rad]")
    heel_strike_angle: float = Field(0.1, ge=0.0, le=0.6, description="q_f, front sole pitch at heel strike [rad]")
    squat: float = Field(0.025, ge=0.005, le=0.15, description="Delta_z, minimum pelvis drop below straight legs [m]")
    foot_distance: float = Field(0.13, ge=0.09, le=0.4, description="L_width, lateral distance of the sole centres [m]")
    zmp_margin: float = Field(0.01, ge=0.0, le=0.04, description="ZMP and CoP safety margin inside the soles [m]")
    friction: float = Field(0.6, gt=0.05, le=2.0, description="Coulomb friction coefficient of the soles [-]")
    lateral_coordination: bool = Field(True, description="paper Eq. 9: hip and ankle roll equal in single support")
    wrench_weight: float = Field(0.01, ge=0.0, le=1e3, description="weight of both feet's squared contact wrenches in double support, in the cost [N^2 m^2 / N^2]")
    wrench_rate_weight: float = Field(0.0, ge=0.0, le=1e3, description="weight of the squared rate of the double-support wrench variable, in the cost [N^2 m^2 s^2 / N^2]: spreads weight shifts over their phase")
    swing_clearance: float = Field(0.005, ge=0.0, le=0.05, description="least height of every swing-sole corner above the ground in the middle of the swing (its middle 60 %; 0 elsewhere) [m]")
    foot_gap: float = Field(0.02, ge=0.0, le=0.2, description="least lateral gap between the swing and the stance sole [m]")
    obstacle_x: float = Field(0.0, ge=-5.0, le=50.0, description="near edge of a box on the ground across the path, x in the plan's world frame [m]")
    obstacle_height: float = Field(0.0, ge=0.0, le=0.15, description="height of that box (0: no obstacle) [m]")
    obstacle_depth: float = Field(0.0, ge=0.0, le=0.3, description="length of that box along x (0: no obstacle) [m]")
    sections: int = Field(3, ge=1, le=8, description="spline sections per single-support sub-phase [-]")
    ds_sections: int = Field(2, ge=2, le=8, description="spline sections per double-support sub-phase [-]")
    nodes: int = Field(3, ge=1, le=8, description="Gauss-Legendre nodes per section (cost and constraints) [-]")

    @property
    def ds_toe(self) -> float:
        """Toe-roll share of double support [-]: what heel roll and flat leave."""
        return 1.0 - self.ds_heel - self.ds_flat

    @property
    def period(self) -> float:
        """Duration of one step [s] = step_length / speed."""
        return self.step_length / self.speed

    @property
    def obstacle(self) -> dict | None:
        """The box to step over (x0, x1: its extent along x [m], height [m]), or None."""
        if self.obstacle_height <= 0 or self.obstacle_depth <= 0:
            return None
        return {"x0": self.obstacle_x, "x1": self.obstacle_x + self.obstacle_depth, "height": self.obstacle_height,
                "outline": "a box on the ground across the whole path, world frame of the plan"}

    @model_validator(mode="after")
    def _consistent(self) -> "CyclicParams":
        if (self.obstacle_height > 0) != (self.obstacle_depth > 0):
            raise ValueError(
                f"obstacle_height = {self.obstacle_height} m and obstacle_depth = {self.obstacle_depth} m: give both "
                "(> 0) for an obstacle, or neither")
        if self.ds_toe <= 0.02:
            raise ValueError(
                f"ds_heel + ds_flat = {self.ds_heel + self.ds_flat:.3f} must leave at least 0.02 "
                "of double support for the toe roll (ds_heel + ds_flat < 0.98)"
            )
        if self.period > 4.0 or self.period < 0.2:
            raise ValueError(
                f"step_length / speed = {self.period:.3f} s per step; allowed 0.2 to 4 s "
                f"(step_length {self.step_length} m, speed {self.speed} m/s)"
            )
        return self


class WalkParams(CyclicParams):
    """A whole walk (paper Sect. 6.1): standing, a start step and a transition step into the
    cyclic gait, ``steps`` cyclic steps, a transition step and a stop step back to standing.
    The cyclic parameters apply to every step; a cyclic step moves the foot 2 x step_length."""

    steps: int = Field(4, ge=1, le=64, description="cyclic steps between the start and the stop gait [-]")
    start_step: float = Field(0.15, gt=0.0, le=0.3, description="foot travel of the start step [m]")
    stop_step: float = Field(0.15, gt=0.0, le=0.3, description="foot travel of the stop step [m]")
    shift_time: float = Field(0.6, ge=0.2, le=3.0, description="weight shift from standing before the first step [s]")
    settle_time: float = Field(0.6, ge=0.2, le=3.0, description="double support from the last landing to standing still [s]")

    @model_validator(mode="after")
    def _steps_fit(self) -> "WalkParams":
        if self.start_step > 2 * self.step_length or self.stop_step > 2 * self.step_length:
            raise ValueError(
                f"start_step = {self.start_step} m and stop_step = {self.stop_step} m may not exceed a cyclic "
                f"step's foot travel 2 x step_length = {2 * self.step_length:.3f} m"
            )
        return self


class KickParams(CyclicParams):
    """A ball kick from standing (paper Sect. 6.2, Eqs. 25-31).  The ball's position is given in
    the world frame whose origin is midway between the standing sole centres (x forward, y left,
    on the ground); the foot touches it with the midpoint of its toe edge.  The kicking foot is the
    one on the ball's side (y > 0: left).  The walking fields (speed, step_length, ...) are unused."""

    ball_x: float = Field(0.02, ge=-0.1, le=0.3, description="ball position x, world frame above [m]")
    ball_y: float = Field(0.065, ge=-0.3, le=0.3, description="ball position y, world frame above [m]")
    kick_speed: float = Field(2.0, gt=0.0, le=5.0, description="v_max, toe speed along x at the ball [m/s]")
    lift_height: float = Field(0.05, ge=0.01, le=0.15, description="H_max, kicking ankle rise at the lift instant [m]")
    follow_through: float = Field(0.05, gt=0.0, le=0.2, description="x_max - ball_x: toe travel after the ball [m]")
    shift_time: float = Field(0.8, ge=0.2, le=3.0, description="weight shift onto the stance foot [s]")
    lift_time: float = Field(0.5, ge=0.1, le=3.0, description="lift of the kicking foot to H_max [s]")
    swing_time: float = Field(0.3, ge=0.05, le=2.0, description="swing from H_max to the ball [s]")
    brake_time: float = Field(0.2, ge=0.05, le=2.0, description="from the ball to x_max, slowing to zero [s]")
    return_time: float = Field(0.6, ge=0.1, le=3.0, description="back to the stable posture, landing flat [s]")
    back_time: float = Field(0.8, ge=0.2, le=3.0, description="weight shift back to standing [s]")
    # the kick's own defaults where the walking ones do not plan a kick: with them (no wrench-rate
    # weight, 3 nodes, 5 mm swing clearance) the solve converges but the verifier fails (the swing
    # sole 3 mm under the ground between nodes, the CoP 3 cm outside); these are paper-kick's (the
    # walking field's bounds and description, another default)
    wrench_rate_weight: float = FieldInfo.merge_field_infos(CyclicParams.model_fields["wrench_rate_weight"], default=1e-3)
    swing_clearance: float = FieldInfo.merge_field_infos(CyclicParams.model_fields["swing_clearance"], default=0.0)
    nodes: int = FieldInfo.merge_field_infos(CyclicParams.model_fields["nodes"], default=4)

PRESETS: dict[str, dict[str, Any]] = {
    # paper Sect. 5: static 0.15 m/s, dynamic 0.4 m/s.  Step lengths for kid13 (0.15-0.2 m).
    "static": {"speed": 0.15, "step_length": 0.15, "double_support": 0.3},
    "dynamic": {"speed": 0.4, "step_length": 0.2, "double_support": 0.3},
    # paper Sect. 6.1: 0.15 m/s, start and stop steps 0.15 m, transition step 0.3 m of foot travel
    # (a cyclic step of step_length 0.15 m), swing 4 cm, 30 % double support
    # paper Sect. 6.2: ball at [0.02, 0.065, 0] m, v_max = 2 m/s
    # (the kick's toe passes the ball on the ground: no swing clearance)
    "paper-kick": {"ball_x": 0.02, "ball_y": 0.065, "kick_speed": 2.0, "wrench_rate_weight": 1e-3,
                   "nodes": 4, "swing_clearance": 0.0},
    "paper-walk": {"speed": 0.15, "step_length": 0.15, "step_height": 0.04, "double_support": 0.3,
                   "start_step": 0.15, "stop_step": 0.15},
}


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (numbers, true/false, strings)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def make_params(
    preset: str | None = "dynamic",
    *,
    gait_file: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    model: type[CyclicParams] = CyclicParams,
) -> CyclicParams:
    """Preset, then the TOML gait file, then ``overrides``: each later one wins.  ``model``: the
    parameter set (CyclicParams, WalkParams); a preset's fields the model lacks are left out."""
    values: dict[str, Any] = {}
    if preset is not None:
        if preset not in PRESETS:
            raise ParameterError(f"preset {preset!r} unknown; choose one of {', '.join(PRESETS)}")
        values.update({k: v for k, v in PRESETS[preset].items() if k in model.model_fields})
    if gait_file is not None:
        values.update(read_toml(gait_file, "gait file", ParameterError))
    values.update(overrides or {})
    unknown = sorted(set(values) - set(model.model_fields))
    if unknown:
        raise ParameterError(
            f"unknown gait parameter(s) {', '.join(unknown)}; known: {', '.join(model.model_fields)}"
        )
    try:
        return model.model_validate(values)
    except ValidationError as exc:
        raise ParameterError(validation_message(exc)) from None
