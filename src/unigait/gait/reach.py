"""Geometric checks of gait parameters against the legs, before anything is solved."""

from __future__ import annotations

import numpy as np

from unigait.errors import ParameterError
from unigait.robot import Robot
from unigait.robot.tree import forward_kinematics


def leg_geometry(robot: Robot) -> dict[str, float]:
    """Hip pitch axis height above flat soles when straight [m], hip-to-ankle length [m], the
    shortest hip-to-ankle distance the knee's flexion limit allows [m], ankle height [m]."""
    leg = robot.legs["left"]
    poses = forward_kinematics(robot.tree, np.zeros(robot.n))
    idx = {r: robot.tree.index(robot.urdf.joint(j).child) for r, j in zip(
        ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll"), leg.joints)}
    hip, knee, ankle = poses[idx["hip_pitch"]][1], poses[idx["knee"]][1], poses[idx["ankle_pitch"]][1]
    R, p = poses[robot.tree.index(leg.foot_link)]
    sole_z = (p + R @ leg.sole.center)[2]
    thigh, shank = np.linalg.norm(knee - hip), np.linalg.norm(ankle - knee)
    kmax = robot.upper[leg.index("knee")]
    d_min = float(np.sqrt(thigh**2 + shank**2 - 2 * thigh * shank * np.cos(np.pi - min(kmax, np.pi))))
    return {"hip_height": float(hip[2] - sole_z), "leg": float(thigh + shank), "leg_min": d_min,
            "ankle_height": float(ankle[2] - sole_z)}


def check_cyclic_reach(robot: Robot, step_length: float, step_height: float, squat: float) -> None:
    """ParameterError naming the parameter and its limit if the boundary postures are out of reach:
    both feet flat a step apart with the pelvis between them, and the swing ankle at its apex."""
    g = leg_geometry(robot)
    vertical = g["hip_height"] - squat - g["ankle_height"]
    reach = 0.98 * g["leg"]
    if vertical >= reach:
        return
    longest = 2 * np.sqrt(max(reach**2 - vertical**2, 0.0))
    if step_length > longest:
        raise ParameterError(
            f"step_length = {step_length} m is beyond the legs' reach: with squat = {squat} m the longest "
            f"step of {robot.name} is {longest:.3f} m (raise squat to bend the knees more, or shorten the step)"
        )
    highest = vertical - g["leg_min"]
    if step_height > highest:
        raise ParameterError(
            f"step_height = {step_height} m is more than the knee allows: with squat = {squat} m the swing "
            f"ankle can rise at most {highest:.3f} m"
        )
