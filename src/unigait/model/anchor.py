"""The anchor-foot base pose: the floating base placed so that one sole sits exactly where it is put.

Given which foot is flat on the ground (the *anchor*) and its sole frame's world pose (R_s, p_s),
the base pose follows from the joint angles:  T_wb(q) = T_ws * inv(T_bs(q)),  with T_bs(q) the sole
frame in the base frame.  Its velocity and acceleration follow from dq and ddq by forward-mode
automatic differentiation (exact, no finite differences):
    v_b = R_b^T dp_b/dt,   w_b = vee(R_b^T dR_b/dt),   a = d/dt [v_b; w_b],
in Pinocchio's free-flyer convention (base-frame twist and its time derivative).
"""

from __future__ import annotations

import casadi as ca

from unigait.model.model import SymbolicModel
from unigait.model.spatial import rot_z, vee


def sole_in_base(model: SymbolicModel, side: str, q):
    """Pose (R (3, 3), p (3,)) of ``side``'s sole frame in the base frame."""
    poses = model.body_poses(ca.DM.eye(3), ca.DM.zeros(3), q)
    return model.sole_frame(side, poses)


def anchor_base_pose(model: SymbolicModel, side: str, R_s, p_s, q):
    """Base pose (R_b (3, 3), p_b (3,)) that puts ``side``'s sole frame at (R_s, p_s) in the world."""
    R_bs, p_bs = sole_in_base(model, side, q)
    R_b = R_s @ R_bs.T
    return R_b, p_s - R_b @ p_bs


def flat_sole_pose(x, y, yaw):
    """World pose of a sole lying flat on the ground z = 0: centre (x, y, 0) [m], heading ``yaw`` [rad]."""
    return rot_z(yaw), ca.vertcat(x, y, 0)


def anchor_base_motion(model: SymbolicModel, side: str, R_s, p_s, q, dq, ddq):
    """Base pose, twist and acceleration with ``side``'s sole fixed at (R_s, p_s).

    q, dq, ddq: (n,) joint angles [rad], rates [rad/s], accelerations [rad/s^2], all SX symbols
    (or expressions of symbols).  Returns (R_b (3, 3), p_b (3,), v (6 + n,), a (6 + n,)) with v and
    a Pinocchio's generalised velocity and acceleration."""
    # Differentiate with respect to fresh symbols, then substitute: q may be an expression.
    n = model.n
    qs, dqs, ddqs = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("ddq", n)
    R_b, p_b = anchor_base_pose(model, side, R_s, p_s, qs)
    dp = ca.jtimes(p_b, qs, dqs)
    dR = ca.reshape(ca.jtimes(ca.reshape(R_b, 9, 1), qs, dqs), 3, 3)
    twist = ca.vertcat(R_b.T @ dp, vee(R_b.T @ dR))
    dtwist = ca.jtimes(twist, ca.vertcat(qs, dqs), ca.vertcat(dqs, ddqs))
    v = ca.vertcat(twist, dqs)
    a = ca.vertcat(dtwist, ddqs)
    out = ca.substitute([R_b, p_b, v, a], [qs, dqs, ddqs], [q, dq, ddq])
    return out[0], out[1], out[2], out[3]
