"""The kick's schedule (paper Sect. 6.2): seven boundary instants, six sub-phases.

    t1 standing -> shift (both flat) -> t2 stable (weight on the stance foot) -> lift -> t3 kicking
    foot at H_max, the robot at rest -> swing -> t4 toe at the ball at v_max -> brake -> t5 toe at
    x_max at rest along x -> return (lands flat on its foothold) -> t6 stable again -> back (both
    flat) -> t7 standing.
"""

from __future__ import annotations

import numpy as np

from unigait.errors import ParameterError
from unigait.gait.params import KickParams
from unigait.gait.reach import leg_geometry
from unigait.gait.schedule import Contact, Foothold, Phase, Schedule, contact_points, support_polygon
from unigait.robot import Robot

EVENTS = ("t1_standing", "t2_stable", "t3_lifted", "t4_ball", "t5_x_max", "t6_stable", "t7_standing")


def kicking_side(p: KickParams) -> str:
    return "left" if p.ball_y >= 0 else "right"


def check_kick(robot: Robot, p: KickParams) -> None:
    """ParameterError naming the parameter and its limit when the ball or the speed is out of reach."""
    g = leg_geometry(robot)
    side = kicking_side(p)
    half_len = robot.legs[side].sole.length / 2
    foot_y = p.foot_distance / 2 * (1 if side == "left" else -1)
    if abs(p.ball_y - foot_y) > robot.legs[side].sole.width / 2:
        raise ParameterError(
            f"ball_y = {p.ball_y} m is off the kicking foot's line (y = {foot_y:+.3f} m, sole half-width "
            f"{robot.legs[side].sole.width / 2:.3f} m): the kick swings the foot forward along its line")
    vertical = g["hip_height"] - p.squat - g["ankle_height"]
    reach = 0.95 * g["leg"]
    ahead = float(np.sqrt(max(reach**2 - vertical**2, 0.0)))  # ankle ahead of the hip, foot at the ground
    x_max = p.ball_x + p.follow_through
    if x_max - half_len > ahead:
        raise ParameterError(
            f"ball_x + follow_through = {x_max:.3f} m is out of the kicking leg's reach: with squat = {p.squat} m "
            f"its toe reaches at most x = {ahead + half_len:.3f} m (move the ball closer or shorten follow_through)")
    # the most the sagittal joints can give the toe together: each joint's speed limit times its
    # distance to the toe (hip: the whole leg, knee: the shank, ankle: the half sole), 90 %
    leg = robot.legs[side]
    w = {role: float(robot.velocity[leg.index(role)]) for role in ("hip_pitch", "knee", "ankle_pitch")}
    vmax = 0.9 * (w["hip_pitch"] * (g["leg"] + g["ankle_height"]) + w["knee"] * (g["leg"] / 2 + g["ankle_height"])
                  + w["ankle_pitch"] * half_len)
    if p.kick_speed > vmax:
        raise ParameterError(
            f"kick_speed = {p.kick_speed} m/s is more than the joint velocity limits can give the toe: at most "
            f"about {vmax:.2f} m/s (hip, knee and ankle pitch at their limits together, 90 %)")


def kick_schedule(robot: Robot, p: KickParams) -> Schedule:
    kick = kicking_side(p)
    stance = "right" if kick == "left" else "left"
    half = p.foot_distance / 2
    holds = {"left": Foothold("left", 0.0, half), "right": Foothold("right", 0.0, -half)}
    durs = (p.shift_time, p.lift_time, p.swing_time, p.brake_time, p.return_time, p.back_time)
    times = np.concatenate([[0.0], np.cumsum(durs)])
    F, N = Contact.FLAT, Contact.NONE
    spec = [("shift", {stance: F, kick: F}), ("lift", {stance: F, kick: N}), ("swing", {stance: F, kick: N}),
            ("brake", {stance: F, kick: N}), ("return", {stance: F, kick: N}), ("back", {stance: F, kick: F})]
    phases = []
    for (name, contact), a, b in zip(spec, times[:-1], times[1:]):
        pts = np.concatenate([contact_points(robot, holds[s], c) for s, c in contact.items() if c is not N])
        phases.append(Phase(name, float(a), float(b), contact, stance, dict(holds), support_polygon(pts, p.zmp_margin)))
    return Schedule(dict(zip(EVENTS, map(float, times))), tuple(phases), (holds["left"], holds["right"]), stance, kick,
                    extra={"ball": {"position": [p.ball_x, p.ball_y, 0.0],
                                    "frame": "world: origin midway between the standing sole centres, x forward, y left, z up",
                                    "foot_point": f"{kick} toe edge midpoint"}})
