"""A plain-text summary of a robot, for ``unigait robot show``."""

from __future__ import annotations

import numpy as np

from unigait.robot.robot import Robot
from unigait.robot.spec import ROLES, SIDES


def _lim(lo: float, hi: float, unit: str) -> str:
    return f"[{np.degrees(lo):7.1f}, {np.degrees(hi):6.1f}] deg" if unit == "rad" else f"{hi:6.1f} {unit}"


def robot_summary(robot: Robot) -> str:
    """Bodies and masses, joints by role with limits, soles, total mass and leg length."""
    out = [f"robot {robot.name}  ({robot.urdf.path})", f"spec  {robot.spec_path}", ""]
    out.append(f"bodies ({len(robot.tree.bodies)}):")
    for name, mass in robot.body_masses():
        out.append(f"  {name:<18s} {mass:7.3f} kg")
    out.append("")
    out.append("joints by role (angle limits, velocity limit, torque limit):")
    for side in SIDES:
        leg = robot.legs[side]
        out.append(f"  {side} leg")
        for role, name, i in zip(ROLES, leg.joints, leg.indices):
            out.append(
                f"    {role:<12s} {name:<16s} {_lim(robot.lower[i], robot.upper[i], 'rad')}"
                f"  {robot.velocity[i]:5.1f} rad/s  {robot.effort[i]:5.1f} N m"
            )
    out.append("")
    out.append("soles (rectangle in the foot link frame):")
    for side in SIDES:
        s = robot.legs[side].sole
        c = ", ".join(f"{v:+.3f}" for v in s.center)
        out.append(f"  {side:<5s} on {s.link:<10s} centre ({c}) m, {s.length:.3f} m long x {s.width:.3f} m wide")
    pairs = ", ".join(
        f"{robot.joint_names[i]}->{'-' if robot.mirror_sign[i] < 0 else ''}{robot.joint_names[robot.mirror_index[i]]}"
        for i in robot.legs["left"].indices
    )
    out.append("")
    out.append(f"mirror map (derived from the joint axes): {pairs}")
    out.append(f"total mass  {robot.total_mass:.3f} kg")
    out.append(f"leg length  {robot.leg_length:.3f} m (hip pitch axis to sole, standing straight)")
    return "\n".join(out)
