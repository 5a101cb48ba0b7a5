#!/usr/bin/env python3
"""Generate the default unigait robot ``kid13``: URDF, robot spec (TOML) and PARAMETERS.md.

kid13 is a synthetic kid-size biped in the class of THBIP-II (the robot of Yi, Tian, Chen, "A
Universal 3D Gait Planning Based on Comprehensive Motion Constraints"): about 0.7 m tall, ~11 kg,
13 rigid bodies (torso with arms and head lumped in, 6 links per leg), 12 revolute leg joints.
Its numbers are not those of any one real robot: they are scaled from published kid-size figures
(ROBOTIS OP3 kinematics, Dynamixel datasheets) or stated engineering assumptions.  Every physical
number is defined exactly once below, through ``P(...)``, together with its unit and source; the
same table is written to PARAMETERS.md.  Link inertias are computed from simple solids (boxes,
cylinders) with the parallel-axis theorem.

Conventions: x forward, y left, z up; at zero joint angles the robot stands straight and every
link frame is aligned with the torso frame.  The torso frame origin is the pelvis centre, the
midpoint between the two hip-yaw joints.  The right leg is the exact mirror image (y -> -y) of the
left one; joint axes are the same on both legs (so mirrored roll/yaw limits swap and change sign).

Usage (from the repository root)::

    .venv/bin/python tools/make_kid13.py          # (re)write the three data files
    .venv/bin/python tools/make_kid13.py --check  # fail if the files on disk differ

The output is deterministic: running the script twice gives byte-identical files.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import pathlib
import sys
import tempfile

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
OUT_DIR = ROOT / "src" / "unigait" / "robot" / "data" / "kid13"
NAME = "kid13"

# --------------------------------------------------------------------------------------------
# Parameter registry: every physical number goes through P() exactly once.
# --------------------------------------------------------------------------------------------

PARAMS: list[tuple[str, float, str, str]] = []


def P(symbol: str, value: float, unit: str, source: str) -> float:
    """Register one physical number (symbol, value, unit, where it comes from) and return it."""
    assert symbol not in {p[0] for p in PARAMS}, f"parameter {symbol} defined twice"
    PARAMS.append((symbol, float(value), unit, source))
    return float(value)


# ---- reference robots and datasheets ---------------------------------------------------------
# ROBOTIS OP3 (kid-size, 0.51 m): kinematic chain from ROBOTIS-GIT/ROBOTIS-OP3,
# op3_kinematics_dynamics (hip yaw at y=+-0.035, yaw->roll/pitch cross 0.0285 m, thigh 0.110 m,
# calf 0.110 m, ankle->sole 0.0305 m; hip roll/pitch and ankle pitch/roll axes intersect).
OP3_HEIGHT = P("OP3_HEIGHT", 0.51, "m", "ROBOTIS OP3 e-Manual: overall height 510 mm")
OP3_HIP_YAW_TO_CROSS = P("OP3_HIP_YAW_TO_CROSS", 0.0285, "m",
                         "op3_kinematics_dynamics: hip yaw -> hip roll offset z = -0.0285 m")
OP3_THIGH = P("OP3_THIGH", 0.110, "m", "op3_kinematics_dynamics: hip pitch -> knee z = -0.110 m")
OP3_ANKLE_TO_SOLE = P("OP3_ANKLE_TO_SOLE", 0.0305, "m",
                      "op3_kinematics_dynamics: ankle roll -> leg end z = -0.0305 m")
# Dynamixel MX-106 (the servo class used in OP3-size robots): ROBOTIS e-Manual MX-106 datasheet.
MX106_MASS = P("MX106_MASS", 0.153, "kg", "Dynamixel MX-106 datasheet: weight 153 g")
MX106_W = P("MX106_W", 0.0402, "m", "Dynamixel MX-106 datasheet: 40.2 x 65.1 x 46 mm (W)")
MX106_H = P("MX106_H", 0.0651, "m", "Dynamixel MX-106 datasheet: 40.2 x 65.1 x 46 mm (H)")
MX106_D = P("MX106_D", 0.046, "m", "Dynamixel MX-106 datasheet: 40.2 x 65.1 x 46 mm (D)")
MX106_STALL = P("MX106_STALL", 10.0, "N m", "Dynamixel MX-106 datasheet: stall 10.0 N m @ 14.8 V")
MX106_SPEED = P("MX106_SPEED", 55.0 * 2.0 * math.pi / 60.0, "rad/s",
                "Dynamixel MX-106 datasheet: no-load 55 rev/min @ 14.8 V")
MX64_MASS = P("MX64_MASS", 0.135, "kg", "Dynamixel MX-64AT datasheet: weight 135 g (arm/neck servo)")

# ---- overall size ------------------------------------------------------------------------------
HEIGHT = P("HEIGHT", 0.70, "m", "brief: ~0.7 m, THBIP-II kid-size class; head height is derived from it")
SCALE = P("SCALE", HEIGHT / OP3_HEIGHT, "-", "derived: HEIGHT / OP3_HEIGHT (scale from OP3)")

# ---- leg kinematics -------------------------------------------------------------------------
HIP_HALF_WIDTH = P("HIP_HALF_WIDTH", 0.065, "m",
                   "brief (hips 0.13 m apart); paper Sect. 6 kicks a ball at y = 0.065 m, i.e. under "
                   "the hip; wider than OP3 0.035*SCALE = 0.048 m to fit 0.09 m wide feet with a 0.04 m gap")
HIP_YAW_TO_CROSS = P("HIP_YAW_TO_CROSS", 0.04, "m",
                     "OP3 0.0285 m * SCALE = 0.039 m, rounded; room for the hip-roll actuator")
THIGH = P("THIGH", 0.17, "m",
          "brief 0.16-0.18 m; OP3 0.110*SCALE = 0.151 m lengthened so 0.2 m steps keep the knee bent")
SHANK = P("SHANK", 0.17, "m", "equal to THIGH, as on OP3 / Darwin-OP / NAO (thigh ~= shank)")
ANKLE_HEIGHT = P("ANKLE_HEIGHT", 0.05, "m",
                 "brief (H_foot of the paper, Fig. 1); OP3 0.0305*SCALE = 0.042 m plus sole rubber")

# ---- sole ------------------------------------------------------------------------------------
SOLE_LENGTH = P("SOLE_LENGTH", 0.15, "m", "brief: rectangular sole 0.15 m long (paper: rectangular foot)")
SOLE_WIDTH = P("SOLE_WIDTH", 0.09, "m", "brief: sole 0.09 m wide")
SOLE_HEEL = P("SOLE_HEEL", SOLE_LENGTH / 3.0, "m",
              "derived: ankle at 1/3 of the foot length from the heel (more toe than heel, as a human foot)")
SOLE_CENTER_X = P("SOLE_CENTER_X", SOLE_LENGTH / 2.0 - SOLE_HEEL, "m",
                  "derived: sole centre ahead of the ankle = L/2 - heel part")
SOLE_PLATE_T = P("SOLE_PLATE_T", 0.012, "m", "assumption: 8 mm aluminium/CFRP plate + 4 mm rubber")

# ---- actuators -------------------------------------------------------------------------------
# Three actuator classes: L (hip pitch, knee, ankle pitch), M (hip roll, ankle roll), S (hip yaw).
EFFORT_L = P("EFFORT_L", 40.0, "N m", "assumption: peak torque of pitch/knee modules (brief 20-40 N m, "
             "largest for the sagittal joints that carry the body in a bent-knee stance)")
EFFORT_M = P("EFFORT_M", 30.0, "N m", "assumption: peak torque of roll modules (lateral gravity torque "
             "in single support ~ 11 kg*9.81*0.065 m = 7 N m static, x4 for dynamics)")
EFFORT_S = P("EFFORT_S", 20.0, "N m", "assumption: hip yaw peak torque; the paper (Sect. 5) reports up to "
             "12 N m at the hip rotation joint of THBIP-II in dynamic walking")
VEL_L = P("VEL_L", 6.5, "rad/s", "assumption: no-load speed of the L module (MX-106: 5.8 rad/s; brief 6-8)")
VEL_M = P("VEL_M", 7.0, "rad/s", "assumption: no-load speed of the M module (brief 6-8 rad/s)")
VEL_S = P("VEL_S", 8.0, "rad/s", "assumption: no-load speed of the S module (brief 6-8 rad/s)")
TORQUE_DENSITY = P("TORQUE_DENSITY", 115.0, "N m/kg",
                   "assumption: peak torque per module mass of a small BLDC + harmonic/planetary module; "
                   "~1.8x the MX-106 (10.0 N m / 0.153 kg = 65 N m/kg)")
ACT_AXIS_FROM_END = P("ACT_AXIS_FROM_END", 0.015, "m",
                      "assumption: output axis 15 mm from the end of the case (MX-series layout)")
ACT_CROSS_OFFSET = P("ACT_CROSS_OFFSET", 0.02, "m",
                     "assumption: at the hip/ankle cross, roll actuator body 20 mm behind, hip pitch "
                     "actuator body 20 mm ahead of the axes intersection")

# ---- structure, lumped upper body --------------------------------------------------------------
TRUNK_DEPTH = P("TRUNK_DEPTH", 0.10, "m", "assumption: trunk box depth (x)")
TRUNK_WIDTH = P("TRUNK_WIDTH", 0.18, "m", "assumption: trunk box width (y), covers both hip-yaw actuators")
TRUNK_HEIGHT = P("TRUNK_HEIGHT", 0.20, "m", "assumption: pelvis centre to shoulders")
TRUNK_MASS = P("TRUNK_MASS", 3.5, "kg", "assumption: frame, shell, PC, IMU, wiring and a 4S LiPo "
               "(~0.6 kg); chosen so the lumped torso is ~48 % of the total mass")
HEAD_SIZE = P("HEAD_SIZE", 0.08, "m", "assumption: head box depth and width")
HEAD_SHELL_MASS = P("HEAD_SHELL_MASS", 0.20, "kg", "assumption: camera, head board and shell")
HEAD_MASS = P("HEAD_MASS", 2.0 * MX64_MASS + HEAD_SHELL_MASS, "kg",
              "derived: 2 neck servos (pan, tilt; MX64_MASS) + HEAD_SHELL_MASS")
ARM_BRACKET_MASS = P("ARM_BRACKET_MASS", 0.15, "kg", "assumption: brackets, hand and cabling of one arm")
ARM_MASS = P("ARM_MASS", 3.0 * MX64_MASS + ARM_BRACKET_MASS, "kg",
             "derived: 3 arm servos (shoulder pitch/roll, elbow; MX64_MASS) + ARM_BRACKET_MASS")
ARM_RADIUS = P("ARM_RADIUS", 0.02, "m", "assumption: arm modelled as a cylinder hanging at the trunk side")
ARM_LENGTH = P("ARM_LENGTH", 0.24, "m", "assumption: shoulder to hand ~0.34*HEIGHT (human ~0.44*HEIGHT); the hanging arm ends at hip level")
ARM_Y = P("ARM_Y", 0.135, "m", "assumption: arm axis at TRUNK_WIDTH/2 + 25 mm shoulder servo + ARM_RADIUS")
SHOULDER_DROP = P("SHOULDER_DROP", 0.01, "m", "assumption: top of the arm below the top of the trunk")
HIP_YAW_BRACKET_MASS = P("HIP_YAW_BRACKET_MASS", 0.05, "kg", "assumption: U bracket under the yaw actuator")
HIP_YAW_BRACKET_SIZE = P("HIP_YAW_BRACKET_SIZE", 0.05, "m", "assumption: square bracket plate side")
HIP_YAW_BRACKET_T = P("HIP_YAW_BRACKET_T", 0.01, "m", "assumption: bracket plate thickness")
CROSS_SIZE = P("CROSS_SIZE", 0.04, "m", "assumption: cube of the hip/ankle universal-joint cross")
HIP_CROSS_MASS = P("HIP_CROSS_MASS", 0.08, "kg", "assumption: steel/aluminium hip cross + bearings")
ANKLE_CROSS_MASS = P("ANKLE_CROSS_MASS", 0.06, "kg", "assumption: ankle cross + bearings")
STRUCT_DEPTH = P("STRUCT_DEPTH", 0.045, "m", "assumption: thigh/shank frame depth (x)")
STRUCT_WIDTH = P("STRUCT_WIDTH", 0.07, "m", "assumption: thigh/shank frame width (y), two side plates")
STRUCT_CLEAR = P("STRUCT_CLEAR", 0.04, "m", "assumption: frame box stops 40 mm short of each joint axis "
                 "(the actuators fill the ends); keeps non-adjacent collision boxes apart in walking poses")
THIGH_STRUCT_MASS = P("THIGH_STRUCT_MASS", 0.40, "kg", "assumption: thigh frame, side plates, cabling")
SHANK_STRUCT_MASS = P("SHANK_STRUCT_MASS", 0.30, "kg", "assumption: shank frame, lighter than the thigh")
SOLE_MASS = P("SOLE_MASS", 0.28, "kg", "assumption: sole plate + rubber, 0.15 x 0.09 x 0.012 m")
FOOT_BRACKET_MASS = P("FOOT_BRACKET_MASS", 0.15, "kg", "assumption: ankle bracket + 6-axis F/T sensor")
FOOT_BRACKET_R = P("FOOT_BRACKET_R", 0.025, "m", "assumption: F/T sensor cylinder radius")

# ---- joint limits (left leg; axes hip_yaw +z, hip_roll +x, pitch joints +y, ankle_roll +x) ----
# Signs with these axes (left leg): +hip_yaw = toe out; +hip_roll = abduction (foot to +y);
# +hip_pitch = extension (foot backward); +knee = flexion (foot backward); +ankle_pitch =
# plantarflexion (toe down); +ankle_roll = inversion (outer edge up).
LIM = {
    "hip_yaw": (P("HIP_YAW_MIN", -0.6, "rad", "human internal rotation ~40 deg; less to keep the feet apart"),
                P("HIP_YAW_MAX", 0.8, "rad", "human external rotation ~45 deg")),
    "hip_roll": (P("HIP_ROLL_MIN", -0.4, "rad", "adduction ~23 deg, limited by the other leg (human ~30 deg)"),
                 P("HIP_ROLL_MAX", 0.8, "rad", "abduction ~46 deg (human ~45 deg; OP3 +-0.3*pi)")),
    "hip_pitch": (P("HIP_PITCH_MIN", -1.9, "rad", "flexion ~109 deg, enough for kicking (human ~120 deg)"),
                  P("HIP_PITCH_MAX", 0.6, "rad", "extension ~34 deg (human ~20-30 deg + torso lean margin)")),
    "knee": (P("KNEE_MIN", 0.0, "rad", "no hyperextension: the knee bends one way only"),
             P("KNEE_MAX", 2.3, "rad", "flexion ~132 deg (human ~135 deg; OP3 0.7*pi)")),
    "ankle_pitch": (P("ANKLE_PITCH_MIN", -1.2, "rad", "dorsiflexion ~69 deg, more than human (~20 deg) "
                      "because bent-knee walking with flat feet needs it (OP3 +-0.45*pi)"),
                    P("ANKLE_PITCH_MAX", 0.9, "rad", "plantarflexion ~52 deg (human ~50 deg)")),
    "ankle_roll": (P("ANKLE_ROLL_MIN", -0.5, "rad", "eversion ~29 deg (human ~15-20 deg)"),
                   P("ANKLE_ROLL_MAX", 0.6, "rad", "inversion ~34 deg (human ~35 deg)")),
}

# ---- feasibility-check settings (not robot properties, but documented the same way) ------------
CHECK_STEPS = (P("CHECK_STEP_A", 0.15, "m", "brief: step length to check (paper start/stop step 0.15 m)"),
               P("CHECK_STEP_B", 0.20, "m", "brief: step length to check"))
CHECK_SQUATS = (P("CHECK_SQUAT_A", 0.02, "m", "brief: pelvis 2 cm below full extension"),
                P("CHECK_SQUAT_B", 0.03, "m", "brief: pelvis 3 cm below full extension"),
                P("CHECK_SQUAT_C", 0.04, "m", "brief: pelvis 4 cm below full extension"))
CHECK_SWING_H = P("CHECK_SWING_H", 0.04, "m", "brief and paper Sect. 6: swing height 4 cm")
CHECK_SWAY = P("CHECK_SWAY", 0.04, "m", "assumption: lateral pelvis shift over the support foot in single support")
CHECK_LONG_STEP = P("CHECK_LONG_STEP", 0.30, "m", "paper Sect. 6: 0.3 m transition step (information only)")
KNEE_BENT_MIN = P("KNEE_BENT_MIN", 0.1, "rad", "assumption: a knee counts as bent (away from the "
                  "straight-leg singularity) above ~6 deg")


# --------------------------------------------------------------------------------------------
# Derived quantities (no new physical numbers below this line except exact 0, 1/2, 1/12 etc.)
# --------------------------------------------------------------------------------------------

def actuator(effort: float) -> tuple[float, tuple[float, float, float]]:
    """Mass and (W, H, D) case dimensions of an actuator of a given peak torque.

    Mass = effort / TORQUE_DENSITY (rounded to 1 g); the case is the MX-106 case scaled isotropically
    so that the overall density equals the MX-106's (rounded to 0.1 mm).
    """
    mass = round(effort / TORQUE_DENSITY, 3)          # to the gram
    s = (mass / MX106_MASS) ** (1.0 / 3.0)
    return mass, tuple(round(d * s, 4) for d in (MX106_W, MX106_H, MX106_D))  # to 0.1 mm


ACT_L_MASS, (ACT_L_W, ACT_L_H, ACT_L_D) = actuator(EFFORT_L)
ACT_M_MASS, (ACT_M_W, ACT_M_H, ACT_M_D) = actuator(EFFORT_M)
ACT_S_MASS, (ACT_S_W, ACT_S_H, ACT_S_D) = actuator(EFFORT_S)

LEG_LENGTH = THIGH + SHANK + ANKLE_HEIGHT            # hip pitch axis to sole, straight leg
PELVIS_HEIGHT = LEG_LENGTH + HIP_YAW_TO_CROSS        # torso origin above the ground at zero pose
HEAD_HEIGHT = HEIGHT - PELVIS_HEIGHT - TRUNK_HEIGHT  # head box height so the top is at HEIGHT


@dataclasses.dataclass(frozen=True)
class Part:
    """A solid of uniform density rigidly attached to a link (also its visual/collision shape)."""

    name: str
    shape: str                            # "box" (size = dx, dy, dz) or "cylinder" (size = r, length), axis z
    size: tuple[float, ...]
    center: tuple[float, float, float]    # in the link frame
    mass: float
    collision: bool
    material: str

    def inertia(self) -> np.ndarray:
        """Rotational inertia about the part's own centre, in the link frame."""
        m = self.mass
        if self.shape == "box":
            a, b, c = self.size
            return np.diag([m * (b * b + c * c) / 12.0, m * (a * a + c * c) / 12.0, m * (a * a + b * b) / 12.0])
        r, h = self.size
        ixx = m * (3.0 * r * r + h * h) / 12.0
        return np.diag([ixx, ixx, m * r * r / 2.0])

    def mirrored(self) -> "Part":
        x, y, z = self.center
        return dataclasses.replace(self, center=(x, -y, z))


def box(name, size, center, mass, collision=True, material="kid13_grey"):
    return Part(name, "box", tuple(float(v) for v in size), tuple(float(v) for v in center), float(mass),
                collision, material)


def cylinder(name, radius, length, center, mass, collision=True, material="kid13_grey"):
    return Part(name, "cylinder", (float(radius), float(length)), tuple(float(v) for v in center),
                float(mass), collision, material)


def act_z_center(joint_z: float, h: float) -> float:
    """Centre z of an actuator case standing along z whose output axis is at joint_z (case above)."""
    return joint_z + h / 2.0 - ACT_AXIS_FROM_END


def torso_parts() -> list[Part]:
    arm_top = TRUNK_HEIGHT - SHOULDER_DROP
    parts = [
        box("trunk", (TRUNK_DEPTH, TRUNK_WIDTH, TRUNK_HEIGHT), (0.0, 0.0, TRUNK_HEIGHT / 2.0), TRUNK_MASS),
        box("head", (HEAD_SIZE, HEAD_SIZE, HEAD_HEIGHT), (0.0, 0.0, TRUNK_HEIGHT + HEAD_HEIGHT / 2.0),
            HEAD_MASS, material="kid13_dark"),
    ]
    for side, s in (("l", 1.0), ("r", -1.0)):
        # hip-yaw actuator inside the pelvis, output (yaw axis) at its bottom face
        parts.append(box(f"{side}_hip_yaw_actuator", (ACT_S_H, ACT_S_W, ACT_S_D),
                         (0.0, s * HIP_HALF_WIDTH, ACT_S_D / 2.0), ACT_S_MASS, collision=False,
                         material="kid13_dark"))
    for side, s in (("l", 1.0), ("r", -1.0)):
        parts.append(cylinder(f"{side}_arm", ARM_RADIUS, ARM_LENGTH, (0.0, s * ARM_Y, arm_top - ARM_LENGTH / 2.0),
                              ARM_MASS))
    return parts


def left_leg_parts() -> dict[str, list[Part]]:
    """Parts of every left-leg link, in that link's frame (origin at the link's joint)."""
    return {
        "l_hip_yaw_link": [
            box("hip_yaw_bracket", (HIP_YAW_BRACKET_SIZE, HIP_YAW_BRACKET_SIZE, HIP_YAW_BRACKET_T),
                (0.0, 0.0, -HIP_YAW_BRACKET_T / 2.0), HIP_YAW_BRACKET_MASS),
            box("hip_roll_actuator", (ACT_M_H, ACT_M_D, ACT_M_W), (-ACT_CROSS_OFFSET, 0.0, -HIP_YAW_TO_CROSS),
                ACT_M_MASS, material="kid13_dark"),
        ],
        "l_hip_roll_link": [
            box("hip_cross", (CROSS_SIZE,) * 3, (0.0, 0.0, 0.0), HIP_CROSS_MASS),
            box("hip_pitch_actuator", (ACT_L_H, ACT_L_D, ACT_L_W), (ACT_CROSS_OFFSET, 0.0, 0.0), ACT_L_MASS,
                material="kid13_dark"),
        ],
        "l_thigh": [
            box("thigh_frame", (STRUCT_DEPTH, STRUCT_WIDTH, THIGH - 2.0 * STRUCT_CLEAR), (0.0, 0.0, -THIGH / 2.0),
                THIGH_STRUCT_MASS),
            box("knee_actuator", (ACT_L_W, ACT_L_D, ACT_L_H), (0.0, 0.0, act_z_center(-THIGH, ACT_L_H)),
                ACT_L_MASS, material="kid13_dark"),
        ],
        "l_shank": [
            box("shank_frame", (STRUCT_DEPTH, STRUCT_WIDTH, SHANK - 2.0 * STRUCT_CLEAR), (0.0, 0.0, -SHANK / 2.0),
                SHANK_STRUCT_MASS),
            box("ankle_pitch_actuator", (ACT_L_W, ACT_L_D, ACT_L_H), (0.0, 0.0, act_z_center(-SHANK, ACT_L_H)),
                ACT_L_MASS, material="kid13_dark"),
        ],
        "l_ankle_link": [
            box("ankle_cross", (CROSS_SIZE,) * 3, (0.0, 0.0, 0.0), ANKLE_CROSS_MASS),
            box("ankle_roll_actuator", (ACT_M_H, ACT_M_D, ACT_M_W), (-ACT_CROSS_OFFSET, 0.0, 0.0), ACT_M_MASS,
                material="kid13_dark"),
        ],
        "l_foot": [
            box("sole", (SOLE_LENGTH, SOLE_WIDTH, SOLE_PLATE_T), (SOLE_CENTER_X, 0.0, -ANKLE_HEIGHT + SOLE_PLATE_T / 2.0),
                SOLE_MASS, material="kid13_sole"),
            cylinder("ft_sensor", FOOT_BRACKET_R, ANKLE_HEIGHT - SOLE_PLATE_T - CROSS_SIZE / 2.0,
                     (0.0, 0.0, -ANKLE_HEIGHT + SOLE_PLATE_T + (ANKLE_HEIGHT - SOLE_PLATE_T - CROSS_SIZE / 2.0) / 2.0),
                     FOOT_BRACKET_MASS, collision=False),
        ],
    }


ROLES = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
CHILD = {"hip_yaw": "hip_yaw_link", "hip_roll": "hip_roll_link", "hip_pitch": "thigh", "knee": "shank",
         "ankle_pitch": "ankle_link", "ankle_roll": "foot"}
AXIS = {"hip_yaw": (0.0, 0.0, 1.0), "hip_roll": (1.0, 0.0, 0.0), "hip_pitch": (0.0, 1.0, 0.0),
        "knee": (0.0, 1.0, 0.0), "ankle_pitch": (0.0, 1.0, 0.0), "ankle_roll": (1.0, 0.0, 0.0)}
# joint origin in the parent link frame (left leg)
ORIGIN = {"hip_yaw": (0.0, HIP_HALF_WIDTH, 0.0), "hip_roll": (0.0, 0.0, -HIP_YAW_TO_CROSS),
          "hip_pitch": (0.0, 0.0, 0.0), "knee": (0.0, 0.0, -THIGH), "ankle_pitch": (0.0, 0.0, -SHANK),
          "ankle_roll": (0.0, 0.0, 0.0)}
CLASS = {"hip_yaw": (EFFORT_S, VEL_S), "hip_roll": (EFFORT_M, VEL_M), "hip_pitch": (EFFORT_L, VEL_L),
         "knee": (EFFORT_L, VEL_L), "ankle_pitch": (EFFORT_L, VEL_L), "ankle_roll": (EFFORT_M, VEL_M)}
MIRROR_SIGN = {"hip_yaw": -1.0, "hip_roll": -1.0, "hip_pitch": 1.0, "knee": 1.0, "ankle_pitch": 1.0,
               "ankle_roll": -1.0}


def limits(side: str, role: str) -> tuple[float, float]:
    lo, hi = LIM[role]
    if side == "r" and MIRROR_SIGN[role] < 0:
        lo, hi = -hi, -lo
    return lo, hi


def link_inertial(parts: list[Part]) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia about the centre of mass (link frame) of a set of solids."""
    mass = sum(p.mass for p in parts)
    com = sum(p.mass * np.array(p.center) for p in parts) / mass
    inertia = np.zeros((3, 3))
    for p in parts:
        d = np.array(p.center) - com
        inertia += p.inertia() + p.mass * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


MIRROR = np.diag([1.0, -1.0, 1.0])


def build_links() -> dict[str, tuple[list[Part], float, np.ndarray, np.ndarray]]:
    """All 13 links: parts and inertial data; the right leg is the mirror of the left."""
    links = {"torso": (torso_parts(), *link_inertial(torso_parts()))}
    left = left_leg_parts()
    for name, parts in left.items():
        links[name] = (parts, *link_inertial(parts))
    for name, parts in left.items():
        m, com, inertia = links[name][1:]
        links["r" + name[1:]] = ([p.mirrored() for p in parts], m, MIRROR @ com, MIRROR @ inertia @ MIRROR)
    return links


# --------------------------------------------------------------------------------------------
# Writers
# --------------------------------------------------------------------------------------------

def f(v: float) -> str:
    """Deterministic short float formatting (9 significant digits, no negative zero)."""
    s = f"{float(v):.9g}"
    return "0" if s in ("-0", "0") else s


def v3(v) -> str:
    return " ".join(f(x) for x in v)


def geometry_xml(p: Part) -> str:
    if p.shape == "box":
        return f'<box size="{v3(p.size)}"/>'
    return f'<cylinder radius="{f(p.size[0])}" length="{f(p.size[1])}"/>'


def link_xml(name: str, parts: list[Part], mass: float, com: np.ndarray, inertia: np.ndarray) -> list[str]:
    i = inertia
    out = [f'  <link name="{name}">',
           "    <inertial>",
           f'      <origin xyz="{v3(com)}" rpy="0 0 0"/>',
           f'      <mass value="{f(mass)}"/>',
           f'      <inertia ixx="{f(i[0, 0])}" ixy="{f(i[0, 1])}" ixz="{f(i[0, 2])}" iyy="{f(i[1, 1])}" '
           f'iyz="{f(i[1, 2])}" izz="{f(i[2, 2])}"/>',
           "    </inertial>"]
    for p in parts:
        out += [f'    <visual name="{name}_{p.name}_visual">',
                f'      <origin xyz="{v3(p.center)}" rpy="0 0 0"/>',
                f"      <geometry>{geometry_xml(p)}</geometry>",
                f'      <material name="{p.material}"/>',
                "    </visual>"]
    for p in parts:
        if p.collision:
            out += [f'    <collision name="{name}_{p.name}">',
                    f'      <origin xyz="{v3(p.center)}" rpy="0 0 0"/>',
                    f"      <geometry>{geometry_xml(p)}</geometry>",
                    "    </collision>"]
    out.append("  </link>")
    return out


def joint_xml(side: str, role: str) -> list[str]:
    s = 1.0 if side == "l" else -1.0
    x, y, z = ORIGIN[role]
    parent = "torso" if role == "hip_yaw" else f"{side}_{CHILD[ROLES[ROLES.index(role) - 1]]}"
    lo, hi = limits(side, role)
    effort, vel = CLASS[role]
    return [f'  <joint name="{side}_{role}" type="revolute">',
            f'    <origin xyz="{v3((x, s * y, z))}" rpy="0 0 0"/>',
            f'    <parent link="{parent}"/>',
            f'    <child link="{side}_{CHILD[role]}"/>',
            f'    <axis xyz="{v3(AXIS[role])}"/>',
            f'    <limit lower="{f(lo)}" upper="{f(hi)}" effort="{f(effort)}" velocity="{f(vel)}"/>',
            '    <dynamics damping="0" friction="0"/>',
            "  </joint>"]


def urdf_text(links) -> str:
    out = ['<?xml version="1.0"?>',
           "<!-- kid13: synthetic kid-size biped for unigait.  GENERATED by tools/make_kid13.py, do not edit;",
           "     every number is documented in PARAMETERS.md.  x forward, y left, z up; zero pose = standing",
           "     straight, all link frames aligned with the torso frame (origin at the pelvis centre). -->",
           f'<robot name="{NAME}">',
           '  <material name="kid13_grey"><color rgba="0.75 0.75 0.78 1"/></material>',
           '  <material name="kid13_dark"><color rgba="0.2 0.2 0.22 1"/></material>',
           '  <material name="kid13_sole"><color rgba="0.1 0.1 0.1 1"/></material>']
    out += link_xml("torso", *links["torso"])
    for side in ("l", "r"):
        for role in ROLES:
            out += joint_xml(side, role)
            name = f"{side}_{CHILD[role]}"
            out += link_xml(name, *links[name])
    out.append("</robot>")
    return "\n".join(out) + "\n"


def tf(v: float) -> str:
    """TOML float: like f() but always with a decimal point."""
    s = f(v)
    return s if any(c in s for c in ".en") else s + ".0"


def toml_text() -> str:
    cz = -ANKLE_HEIGHT
    out = [f"# unigait robot spec for {NAME}: leg joints by role and sole rectangles",
           "# GENERATED by tools/make_kid13.py, do not edit; numbers documented in PARAMETERS.md",
           f'name = "{NAME}"',
           f'urdf = "{NAME}.urdf"        # path relative to this file',
           'base_link = "torso"']
    for side, leg, s in (("l", "left", 1.0), ("r", "right", -1.0)):
        out += ["", f"[legs.{leg}]"]
        out += [f'{role} = "{side}_{role}"' for role in ROLES]
        out += ["", f"[legs.{leg}.sole]",
                "# rectangle in the frame of the ankle-roll joint's child link (the foot link), axis-aligned with it",
                f"center = [{tf(SOLE_CENTER_X)}, {tf(s * 0.0)}, {tf(cz)}]   # [m] sole centre in the foot link frame",
                f"length = {tf(SOLE_LENGTH)}                  # [m] along the foot x axis",
                f"width = {tf(SOLE_WIDTH)}                   # [m] along the foot y axis"]
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------------------------
# Checks with pinocchio: load, masses, mirror symmetry, inertia validity, IK feasibility, collisions
# --------------------------------------------------------------------------------------------

def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def leg_ik(side: str, pelvis: np.ndarray, ankle: np.ndarray) -> dict[str, float] | None:
    """Closed-form leg IK, torso upright and foot flat with zero yaw (ankle = foot frame origin)."""
    s = 1.0 if side == "l" else -1.0
    hip = pelvis + np.array([0.0, s * HIP_HALF_WIDTH, -HIP_YAW_TO_CROSS])   # hip roll/pitch cross
    r = hip - ankle                                                          # in the (flat) foot frame
    c = float(np.linalg.norm(r))
    cos_k = (c * c - THIGH * THIGH - SHANK * SHANK) / (2.0 * THIGH * SHANK)
    if cos_k > 1.0 or cos_k < -1.0:
        return None
    knee = math.acos(cos_k)
    ankle_roll = math.atan2(r[1], r[2])
    vx, vz = -THIGH * math.sin(knee), SHANK + THIGH * math.cos(knee)       # ankle->hip in the shank frame
    ankle_pitch = math.atan2(vx, vz) - math.atan2(r[0], math.hypot(r[1], r[2]))
    m = rot_x(-ankle_roll) @ rot_y(-(ankle_pitch + knee))                    # = Rz(yaw) Rx(roll) Ry(pitch)
    return {"hip_yaw": math.atan2(-m[0, 1], m[1, 1]), "hip_roll": math.asin(max(-1.0, min(1.0, m[2, 1]))),
            "hip_pitch": math.atan2(-m[2, 0], m[2, 2]), "knee": knee, "ankle_pitch": ankle_pitch,
            "ankle_roll": ankle_roll}


def check_model(urdf_path: pathlib.Path, links) -> dict:
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf_path), pin.JointModelFreeFlyer())
    data = model.createData()
    res: dict = {"nq": model.nq, "nv": model.nv, "njoints": model.njoints - 1,
                 "nbodies": len([fr for fr in model.frames if fr.type == pin.FrameType.BODY]),
                 "joint_order": [model.names[i] for i in range(2, model.njoints)]}
    res["mass"] = pin.computeTotalMass(model)

    # zero pose, soles on the ground
    q0 = pin.neutral(model)
    q0[2] = PELVIS_HEIGHT
    com0 = pin.centerOfMass(model, data, q0)
    pin.framesForwardKinematics(model, data, q0)
    fid = {n: model.getFrameId(n) for n in ("l_foot", "r_foot", "l_thigh", "l_hip_roll_link")}
    sole_z = data.oMf[fid["l_foot"]].translation[2] - ANKLE_HEIGHT
    hip_pitch_z = data.oMi[model.getJointId("l_hip_pitch")].translation[2]
    res.update(com0=com0, sole_z=sole_z, leg_length=hip_pitch_z - sole_z,
               foot_y=(data.oMf[fid["l_foot"]].translation[1], data.oMf[fid["r_foot"]].translation[1]))

    # inertia validity and mirror symmetry, as pinocchio read them
    worst_tri = math.inf
    for inert in model.inertias[1:]:
        ev = np.linalg.eigvalsh(inert.inertia)
        assert ev.min() > 0.0, "inertia not positive definite"
        worst_tri = min(worst_tri, ev[0] + ev[1] - ev[2])
    res["min_eig_triangle_margin"] = worst_tri
    mirror_err = 0.0
    for role in ROLES:
        jl, jr = model.getJointId(f"l_{role}"), model.getJointId(f"r_{role}")
        pl, pr = model.jointPlacements[jl], model.jointPlacements[jr]
        il, ir = model.inertias[jl], model.inertias[jr]
        mirror_err = max(mirror_err, np.abs(MIRROR @ pl.translation - pr.translation).max(),
                         abs(il.mass - ir.mass), np.abs(MIRROR @ il.lever - ir.lever).max(),
                         np.abs(MIRROR @ il.inertia @ MIRROR - ir.inertia).max())
    res["mirror_err"] = mirror_err

    # IK feasibility
    def q_of(pelvis, angles_l, angles_r):
        q = pin.neutral(model)
        q[:3] = pelvis
        for side, ang in (("l", angles_l), ("r", angles_r)):
            for role in ROLES:
                q[model.joints[model.getJointId(f"{side}_{role}")].idx_q] = ang[role]
        return q

    lo_lim, hi_lim = model.lowerPositionLimit, model.upperPositionLimit

    def solve(label, pelvis, ankle_l, ankle_r, case):
        al, ar = leg_ik("l", pelvis, ankle_l), leg_ik("r", pelvis, ankle_r)
        row = {"label": label, "case": case, "pelvis_z": pelvis[2], "reach": al is not None and ar is not None}
        if not row["reach"]:
            row.update(ok=False)
            return row
        q = q_of(pelvis, al, ar)
        pin.framesForwardKinematics(model, data, q)
        err = max(np.abs(data.oMf[fid["l_foot"]].translation - ankle_l).max(),
                  np.abs(data.oMf[fid["r_foot"]].translation - ankle_r).max(),
                  np.abs(data.oMf[fid["l_foot"]].rotation - np.eye(3)).max(),
                  np.abs(data.oMf[fid["r_foot"]].rotation - np.eye(3)).max())
        margin = min(min(q[7:] - lo_lim[7:]), min(hi_lim[7:] - q[7:]))
        row.update(q=q, al=al, ar=ar, fk_err=err, limit_margin=margin,
                   min_knee=min(al["knee"], ar["knee"]),
                   ok=bool(margin >= 0.0 and min(al["knee"], ar["knee"]) >= KNEE_BENT_MIN and err < 1e-9))
        return row

    rows = []
    y = HIP_HALF_WIDTH
    za = ANKLE_HEIGHT
    for step in CHECK_STEPS:
        for d in CHECK_SQUATS:
            pz = PELVIS_HEIGHT - d
            h = step / 2.0
            rows.append(solve(f"{step:.2f}/{d * 100:.0f}", np.array([0.0, 0.0, pz]),
                              np.array([h, y, za]), np.array([-h, -y, za]), "double support, L ahead"))
            rows.append(solve(f"{step:.2f}/{d * 100:.0f}", np.array([0.0, 0.0, pz]),
                              np.array([h, y, za + CHECK_SWING_H]), np.array([-h, -y, za]),
                              "late swing: L 4 cm up, ahead"))
            rows.append(solve(f"{step:.2f}/{d * 100:.0f}", np.array([0.0, 0.0, pz]),
                              np.array([-h, y, za + CHECK_SWING_H]), np.array([h, -y, za]),
                              "early swing: L 4 cm up, behind"))
            rows.append(solve(f"{step:.2f}/{d * 100:.0f}", np.array([0.0, -CHECK_SWAY, pz]),
                              np.array([0.0, y, za + CHECK_SWING_H]), np.array([0.0, -y, za]),
                              "mid swing + 4 cm sway over R"))
    res["ik_rows"] = rows
    long = []
    for d in CHECK_SQUATS:
        pz = PELVIS_HEIGHT - d
        h = CHECK_LONG_STEP / 2.0
        long.append(solve(f"{CHECK_LONG_STEP:.2f}/{d * 100:.0f}", np.array([0.0, 0.0, pz]),
                          np.array([h, y, za]), np.array([-h, -y, za]), "double support, L ahead"))
    res["long_rows"] = long
    # longest double-support step with both knees >= KNEE_BENT_MIN (flat feet, upright torso)
    c_max = math.sqrt(THIGH ** 2 + SHANK ** 2 + 2.0 * THIGH * SHANK * math.cos(KNEE_BENT_MIN))
    res["max_step"] = [(d, 2.0 * math.sqrt(max(0.0, c_max ** 2 - (PELVIS_HEIGHT - d - HIP_YAW_TO_CROSS - za) ** 2)))
                       for d in CHECK_SQUATS]

    # self-collision of non-adjacent links (coal), at the zero pose and at every checked pose
    try:
        gmodel = pin.buildGeomFromUrdf(model, str(urdf_path), pin.GeometryType.COLLISION)
    except Exception as exc:  # pragma: no cover - only if the pinocchio build lacks coal
        res["collision"] = f"not checked ({exc})"
        return res
    parent_of = {i: model.parents[i] for i in range(model.njoints)}
    for i in range(len(gmodel.geometryObjects)):
        for j in range(i + 1, len(gmodel.geometryObjects)):
            a, b = gmodel.geometryObjects[i].parentJoint, gmodel.geometryObjects[j].parentJoint
            if a != b and parent_of[a] != b and parent_of[b] != a:
                gmodel.addCollisionPair(pin.CollisionPair(i, j))
    gdata = pin.GeometryData(gmodel)

    def min_dist(q):
        pin.computeDistances(model, data, gmodel, gdata, q)
        best = (math.inf, "")
        for k, cp in enumerate(gmodel.collisionPairs):
            dist = gdata.distanceResults[k].min_distance
            if dist < best[0]:
                best = (dist, f"{gmodel.geometryObjects[cp.first].name} / {gmodel.geometryObjects[cp.second].name}")
        return best

    res["ncollision_pairs"] = len(gmodel.collisionPairs)
    res["collision_zero"] = min_dist(q0)
    res["collision_ik"] = min((min_dist(r["q"]) for r in rows if r["reach"]), key=lambda t: t[0])
    return res


# --------------------------------------------------------------------------------------------
# PARAMETERS.md
# --------------------------------------------------------------------------------------------

def nz(v: float, nd: int = 4) -> str:
    """Fixed-point formatting without a negative zero."""
    return f"{round(float(v), nd) + 0.0:.{nd}f}"


def params_md(links, chk) -> str:
    total = sum(v[1] for v in links.values())
    leg_mass = sum(links[n][1] for n in links if n.startswith("l_"))
    o = [f"# {NAME} parameters",
         "",
         "GENERATED by `tools/make_kid13.py` (run `.venv/bin/python tools/make_kid13.py`); do not edit by hand.",
         "This is the one place that documents every number of `kid13.urdf` and `kid13.toml`.",
         "",
         "kid13 is a synthetic kid-size biped of the THBIP-II class (the robot of Yi, Tian, Chen, \"A Universal",
         "3D Gait Planning Based on Comprehensive Motion Constraints\"): 13 rigid bodies (torso with arms and head",
         "lumped in, six links per leg), 12 revolute leg joints. Its numbers are scaled from ROBOTIS OP3 (kinematic",
         "chain of `op3_kinematics_dynamics`), from Dynamixel datasheets, or are stated engineering assumptions;",
         "they are not the (unpublished) numbers of THBIP-II.",
         "",
         "## Conventions",
         "",
         "- World and every link frame: x forward, y left, z up. At zero joint angles the robot stands straight and",
         "  all link frames are aligned with the torso frame.",
         f"- Torso frame origin: pelvis centre, midpoint of the two hip-yaw joints (at y = +-{f(HIP_HALF_WIDTH)} m).",
         "- Axes (both legs): hip_yaw +z, hip_roll +x, hip_pitch +y, knee +y, ankle_pitch +y, ankle_roll +x.",
         "  Hip roll and hip pitch axes intersect (hip cross); ankle pitch and ankle roll axes intersect at the",
         f"  ankle centre, the origin of `*_ankle_link` and `*_foot`, {f(ANKLE_HEIGHT)} m above the sole.",
         "- Signs (left leg): +hip_yaw toe out; +hip_roll abduction (foot to +y); +hip_pitch extension (foot",
         "  backward); +knee flexion (rotating (0,0,-L) about +y by +q gives (-L sin q, 0, -L cos q): the foot goes",
         "  backward, as a human knee flexing); +ankle_pitch plantarflexion (toe down); +ankle_roll inversion.",
         "- Right leg: exact mirror (y -> -y) of the left in geometry, masses, COMs and inertias (ixy, iyz change",
         "  sign). With identical axes the mirror map negates roll and yaw angles, so the right roll/yaw limits are",
         "  the left ones negated and swapped; pitch and knee limits are identical.",
         "- Actuator i is lumped in the link that carries its case: hip yaw in the torso, hip roll in",
         "  `hip_yaw_link`, hip pitch in `hip_roll_link`, knee in `thigh`, ankle pitch in `shank`, ankle roll in",
         "  `ankle_link`.",
         "",
         "## Source parameters",
         "",
         "Every physical number of the generator, defined once (`P(...)` in `tools/make_kid13.py`).",
         "",
         "| quantity | value | unit | source / reason |",
         "|---|---|---|---|"]
    for sym, val, unit, src in PARAMS:
        o.append(f"| `{sym}` | {f(round(val, 6))} | {unit} | {src} |")
    o += ["",
          "## Derived geometry",
          "",
          "| quantity | value | unit | how |",
          "|---|---|---|---|",
          f"| hip pitch axis to sole (leg length) | {f(LEG_LENGTH)} | m | THIGH + SHANK + ANKLE_HEIGHT |",
          f"| pelvis (torso origin) height at zero pose | {f(PELVIS_HEIGHT)} | m | LEG_LENGTH + HIP_YAW_TO_CROSS |",
          f"| head box height | {f(round(HEAD_HEIGHT, 9))} | m | HEIGHT - pelvis height - TRUNK_HEIGHT |",
          f"| total height | {f(PELVIS_HEIGHT + TRUNK_HEIGHT + HEAD_HEIGHT)} | m | sole to top of head |",
          f"| hip yaw joint in torso | (0, +-{f(HIP_HALF_WIDTH)}, 0) | m | HIP_HALF_WIDTH |",
          f"| hip roll/pitch cross below hip yaw | {f(HIP_YAW_TO_CROSS)} | m | HIP_YAW_TO_CROSS (pitch and roll axes intersect exactly) |",
          f"| sole rectangle in foot frame | centre ({f(SOLE_CENTER_X)}, 0, {f(-ANKLE_HEIGHT)}), {f(SOLE_LENGTH)} x {f(SOLE_WIDTH)} | m | heel {f(SOLE_HEEL)} m behind, toe {f(SOLE_LENGTH - SOLE_HEEL)} m ahead of the ankle |",
          f"| gap between the soles (inner edges) | {f(2 * HIP_HALF_WIDTH - SOLE_WIDTH)} | m | 2 HIP_HALF_WIDTH - SOLE_WIDTH |",
          "",
          "## Actuator classes",
          "",
          "Mass = effort / TORQUE_DENSITY (to 1 g); case = MX-106 case scaled isotropically (same overall density, to 0.1 mm).",
          "",
          "| class | joints | effort [N m] | velocity [rad/s] | mass [kg] | case W x H x D [m] |",
          "|---|---|---|---|---|---|"]
    for cls, joints, e, vel, m, dims in (
            ("L", "hip_pitch, knee, ankle_pitch", EFFORT_L, VEL_L, ACT_L_MASS, (ACT_L_W, ACT_L_H, ACT_L_D)),
            ("M", "hip_roll, ankle_roll", EFFORT_M, VEL_M, ACT_M_MASS, (ACT_M_W, ACT_M_H, ACT_M_D)),
            ("S", "hip_yaw", EFFORT_S, VEL_S, ACT_S_MASS, (ACT_S_W, ACT_S_H, ACT_S_D))):
        o.append(f"| {cls} | {joints} | {f(e)} | {f(vel)} | {m:.4f} | {' x '.join(f'{x:.4f}' for x in dims)} |")
    o += ["",
          "## Joints",
          "",
          "| joint | parent -> child | origin in parent [m] | axis | lower [rad] | upper [rad] | effort [N m] | velocity [rad/s] |",
          "|---|---|---|---|---|---|---|---|"]
    for side in ("l", "r"):
        s = 1.0 if side == "l" else -1.0
        for role in ROLES:
            parent = "torso" if role == "hip_yaw" else f"{side}_{CHILD[ROLES[ROLES.index(role) - 1]]}"
            x, y, z = ORIGIN[role]
            lo, hi = limits(side, role)
            e, vel = CLASS[role]
            o.append(f"| `{side}_{role}` | {parent} -> {side}_{CHILD[role]} | ({v3((x, s * y, z)).replace(' ', ', ')}) | "
                     f"{v3(AXIS[role])} | {f(lo)} | {f(hi)} | {f(e)} | {f(vel)} |")
    o += ["",
          "## Links (computed from the solids below; inertia about the COM, link frame)",
          "",
          "| link | mass [kg] | COM [m] | ixx | iyy | izz | ixy | ixz | iyz [kg m^2] |",
          "|---|---|---|---|---|---|---|---|---|"]
    for name, (parts, m, com, i) in links.items():
        o.append(f"| `{name}` | {m:.4f} | ({nz(com[0])}, {nz(com[1])}, {nz(com[2])}) | {i[0, 0]:.3e} | {i[1, 1]:.3e} | "
                 f"{i[2, 2]:.3e} | {i[0, 1]:.2e} | {i[0, 2]:.2e} | {i[1, 2]:.2e} |")
    o += ["",
          f"Total mass {total:.3f} kg; torso (lumped upper body) {links['torso'][1]:.3f} kg = "
          f"{100 * links['torso'][1] / total:.1f} %; one leg {leg_mass:.3f} kg = {100 * leg_mass / total:.1f} %.",
          "",
          "### Solids (left side; the right leg parts are mirrored)",
          "",
          "Each solid is also the link's visual shape; those marked `coll` are its collision shapes too. The foot",
          "collision is exactly the sole rectangle, bottom face at the sole (z = -ANKLE_HEIGHT in the foot frame).",
          "",
          "| link | solid | shape, size [m] | centre in link frame [m] | mass [kg] | coll |",
          "|---|---|---|---|---|---|"]
    for name, (parts, *_r) in links.items():
        if name.startswith("r_"):
            continue
        for p in parts:
            if name == "torso" and p.name.startswith("r_"):
                continue
            size = (f"box {' x '.join(f'{x:.4f}' for x in p.size)}" if p.shape == "box"
                    else f"cylinder r {p.size[0]:.4f}, l {p.size[1]:.4f}")
            o.append(f"| `{name}` | {p.name} | {size} | ({p.center[0]:.4f}, {p.center[1]:.4f}, {p.center[2]:.4f}) | "
                     f"{p.mass:.4f} | {'yes' if p.collision else 'no'} |")

    o += ["",
          "## Pinocchio load check",
          "",
          "`pinocchio.buildModelFromUrdf(kid13.urdf, pinocchio.JointModelFreeFlyer())`:",
          "",
          f"- nq = {chk['nq']}, nv = {chk['nv']}, revolute joints = {chk['njoints'] - 1} (+ free flyer), "
          f"body frames = {chk['nbodies']}",
          f"- joint order: {', '.join(chk['joint_order'])}",
          f"- total mass = {chk['mass']:.3f} kg",
          f"- zero pose with the soles on the ground (base at z = {f(PELVIS_HEIGHT)} m): CoM = "
          f"({nz(chk['com0'][0])}, {nz(chk['com0'][1])}, {nz(chk['com0'][2])}) m, i.e. CoM height "
          f"{nz(chk['com0'][2])} m; sole z = {nz(chk['sole_z'])} m",
          f"- leg length (hip pitch axis to sole) = {chk['leg_length']:.4f} m; feet at y = "
          f"{chk['foot_y'][0]:+.3f} / {chk['foot_y'][1]:+.3f} m",
          f"- every link inertia positive definite; smallest triangle margin (l1 + l2 - l3 over principal moments) "
          f"= {chk['min_eig_triangle_margin']:.2e} kg m^2 (> 0)",
          f"- right leg vs mirrored left leg (placements, masses, COMs, inertias): max difference "
          f"{chk['mirror_err']:.1e}",
          ""]
    coll = chk.get("collision_zero")
    if coll is not None:
        o += [f"- self-collision (coal, {chk['ncollision_pairs']} pairs of collision shapes on non-adjacent links): "
              f"smallest distance at the zero pose {1000 * coll[0]:.1f} mm ({coll[1]}); over all IK poses below "
              f"{1000 * chk['collision_ik'][0]:.1f} mm ({chk['collision_ik'][1]})",
              ""]
    o += ["## Step feasibility (inverse kinematics)",
          "",
          "Torso upright at (0, y, z), both feet flat with zero yaw, soles at the ground (or 4 cm above it for the",
          "swing foot), feet at y = +-HIP_HALF_WIDTH. Closed-form leg IK (hip cross and ankle cross make it a",
          "spherical-hip / spherical-ankle leg), each solution verified by pinocchio forward kinematics (foot",
          "position and orientation error < 1e-9) and checked against the URDF joint limits. A case passes when",
          f"the poses are reachable, within limits, and both knees are bent at least KNEE_BENT_MIN = {f(KNEE_BENT_MIN)} rad.",
          "Step = distance between the two ankles along x; squat = pelvis drop below the straight-leg height",
          f"{f(PELVIS_HEIGHT)} m.",
          "",
          "| step [m] / squat [cm] | case | pelvis z [m] | knee L, R [rad] | hip pitch L, R | ankle pitch L, R | "
          "hip roll L, R | ankle roll L, R | limit margin [rad] | ok |",
          "|---|---|---|---|---|---|---|---|---|---|"]

    def fmt_row(r):
        if not r["reach"]:
            return f"| {r['label']} | {r['case']} | {r['pelvis_z']:.3f} | unreachable | | | | | | no |"
        al, ar = r["al"], r["ar"]
        pair = lambda k: f"{round(al[k], 3) + 0.0:+.3f}, {round(ar[k], 3) + 0.0:+.3f}"
        return (f"| {r['label']} | {r['case']} | {r['pelvis_z']:.3f} | {pair('knee')} | {pair('hip_pitch')} | "
                f"{pair('ankle_pitch')} | {pair('hip_roll')} | {pair('ankle_roll')} | {r['limit_margin']:.3f} | "
                f"{'yes' if r['ok'] else 'NO'} |")

    for r in chk["ik_rows"]:
        o.append(fmt_row(r))
    n_ok = sum(r["ok"] for r in chk["ik_rows"])
    o += ["",
          f"Result: {n_ok} of {len(chk['ik_rows'])} cases pass. Smallest knee flexion over all cases "
          f"{min(r['min_knee'] for r in chk['ik_rows'] if r['reach']):.3f} rad; smallest joint-limit margin "
          f"{min(r['limit_margin'] for r in chk['ik_rows'] if r['reach']):.3f} rad.",
          "",
          f"Longest double-support step with both knees bent >= {f(KNEE_BENT_MIN)} rad: "
          + "; ".join(f"squat {d * 100:.0f} cm: {s:.3f} m" for d, s in chk["max_step"]) + ".",
          "",
          f"Information only, the paper's {f(CHECK_LONG_STEP)} m transition step (double support):",
          "",
          "| step [m] / squat [cm] | case | pelvis z [m] | knee L, R [rad] | hip pitch L, R | ankle pitch L, R | "
          "hip roll L, R | ankle roll L, R | limit margin [rad] | ok |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for r in chk["long_rows"]:
        o.append(fmt_row(r))
    o.append("")
    return "\n".join(o)


# --------------------------------------------------------------------------------------------

def sanity(links, chk) -> None:
    total = sum(v[1] for v in links.values())
    share = links["torso"][1] / total
    assert 10.0 <= total <= 15.0, total
    assert 0.45 <= share <= 0.50, share
    assert abs(PELVIS_HEIGHT + TRUNK_HEIGHT + HEAD_HEIGHT - HEIGHT) < 1e-12
    assert chk["nq"] == 19 and chk["nbodies"] == 13, chk["nq"]
    assert abs(chk["mass"] - total) < 1e-6
    assert abs(chk["sole_z"]) < 1e-12
    assert chk["mirror_err"] < 1e-15, chk["mirror_err"]
    assert chk["min_eig_triangle_margin"] > 0.0
    assert all(r["ok"] for r in chk["ik_rows"]), [r["case"] for r in chk["ik_rows"] if not r["ok"]]
    if "collision_zero" in chk:
        assert chk["collision_zero"][0] > 0.0, chk["collision_zero"]


def generate() -> dict[str, str]:
    links = build_links()
    urdf = urdf_text(links)
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / f"{NAME}.urdf"
        path.write_text(urdf)
        chk = check_model(path, links)
    sanity(links, chk)
    return {f"{NAME}.urdf": urdf, f"{NAME}.toml": toml_text(), "PARAMETERS.md": params_md(links, chk)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="do not write; fail if the files on disk differ")
    args = ap.parse_args(argv)
    files = generate()
    stale = []
    for name, text in files.items():
        path = OUT_DIR / name
        if args.check:
            if not path.exists() or path.read_text() != text:
                stale.append(name)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            print(f"wrote {path.relative_to(ROOT)}")
    if stale:
        print("out of date: " + ", ".join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
