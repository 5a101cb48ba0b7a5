"""Symbolic floating-base rigid-body algorithms (CasADi SX), written for unigait's ``Tree``.

Conventions are Pinocchio's, so the two can be compared number for number:
  * base pose: rotation R_b (3, 3) and position p_b (3,) [m] of the base link in the world;
  * generalised velocity v = [v_b (3) [m/s], w_b (3) [rad/s], dq (n)], base twist in the BASE frame;
  * generalised acceleration a = dv/dt (spatial acceleration of the base, base coordinates);
  * generalised force = [f (3) [N], m (3) [N m], tau (n)], the base rows in the base frame.
Spatial vectors are (linear, angular).  Gravity is ``unigait.constants.GRAVITY`` along world -z.

Inverse dynamics is the recursive Newton-Euler algorithm: O(n) and far smaller expression graphs
than forming M(q) and h(q, v); the mass matrix, where wanted, is its Jacobian in ``a``.
"""

from __future__ import annotations

import casadi as ca

from unigait.constants import GRAVITY
from unigait.model.spatial import axis_rotation
from unigait.robot.tree import Tree

Pose = tuple[ca.SX, ca.SX]  # (R (3, 3), p (3,))


def _joint_transform(body, q):
    """Body frame in its parent frame: (R (3, 3), p (3,))."""
    R, p = ca.DM(body.R0), ca.DM(body.p0)
    if body.kind == "revolute":
        R = R @ axis_rotation(body.axis, q[body.q_index])
    elif body.kind == "prismatic":
        p = p + ca.DM(body.R0 @ body.axis) * q[body.q_index]
    return R, p


def body_poses(tree: Tree, R_b, p_b, q) -> list[Pose]:
    """World poses of every body, in tree order."""
    poses: list[Pose] = []
    for b in tree.bodies:
        if b.parent < 0:
            poses.append((R_b, p_b))
            continue
        Rp, pp = poses[b.parent]
        R, p = _joint_transform(b, q)
        poses.append((Rp @ R, pp + Rp @ p))
    return poses


def center_of_mass(tree: Tree, poses: list[Pose]):
    """CoM (3,) [m] in the world from the bodies' world poses."""
    total = sum(b.mass for b in tree.bodies)
    acc = ca.DM.zeros(3)
    for b, (R, p) in zip(tree.bodies, poses):
        if b.mass > 0:
            acc = acc + b.mass * (p + R @ ca.DM(b.com))
    return acc / total


def body_twists(tree: Tree, q, v) -> list[tuple]:
    """Twist (v (3), w (3)) of every body in its own frame, from v = [base twist; dq]."""
    out: list[tuple] = []
    for b in tree.bodies:
        if b.parent < 0:
            out.append((v[0:3], v[3:6]))
            continue
        R, p = _joint_transform(b, q)
        vp, wp = out[b.parent]
        w = R.T @ wp
        lin = R.T @ (vp + ca.cross(wp, p))
        if b.kind == "revolute":
            w = w + ca.DM(b.axis) * v[6 + b.q_index]
        elif b.kind == "prismatic":
            lin = lin + ca.DM(b.axis) * v[6 + b.q_index]
        out.append((lin, w))
    return out


def _inertia_times(b, lin, ang):
    """Spatial inertia of body b times motion (lin, ang) -> force (f, n) about the body origin."""
    c = ca.DM(b.com)
    f = b.mass * (lin + ca.cross(ang, c))
    n = ca.DM(b.inertia) @ ang + ca.cross(c, f)
    return f, n


def rnea(tree: Tree, R_b, q, v, a, gravity: float = GRAVITY):
    """Inverse dynamics M(q) a + h(q, v) of the floating-base tree: (6 + n,) generalised forces.

    R_b (3, 3): base orientation (the base position does not enter); q (n,), v, a (6 + n,)."""
    n_b = len(tree.bodies)
    vel: list = [None] * n_b
    acc: list = [None] * n_b
    force: list = [None] * n_b
    xforms: list = [None] * n_b
    g_base = R_b.T @ ca.DM([0.0, 0.0, gravity])  # the fictitious upward acceleration, base frame
    for i, b in enumerate(tree.bodies):
        if b.parent < 0:
            vel[i] = (v[0:3], v[3:6])
            acc[i] = (a[0:3] + g_base, a[3:6])
        else:
            R, p = _joint_transform(b, q)
            xforms[i] = (R, p)
            vp, wp = vel[b.parent]
            ap, alp = acc[b.parent]
            w = R.T @ wp
            lin = R.T @ (vp + ca.cross(wp, p))
            al = R.T @ alp
            la = R.T @ (ap + ca.cross(alp, p))
            if b.kind in ("revolute", "prismatic"):
                k = 6 + b.q_index
                s_lin, s_ang = (ca.DM.zeros(3), ca.DM(b.axis)) if b.kind == "revolute" else (ca.DM(b.axis), ca.DM.zeros(3))
                # a = X a_parent + S ddq + v x S dq, with v the body's own twist (after adding S dq)
                lin = lin + s_lin * v[k]
                w = w + s_ang * v[k]
                la = la + s_lin * a[k] + (ca.cross(w, s_lin) + ca.cross(lin, s_ang)) * v[k]
                al = al + s_ang * a[k] + ca.cross(w, s_ang) * v[k]
            vel[i] = (lin, w)
            acc[i] = (la, al)
        lin, w = vel[i]
        hf, hn = _inertia_times(b, lin, w)
        ff, fn = _inertia_times(b, *acc[i])
        force[i] = [ff + ca.cross(w, hf), fn + ca.cross(w, hn) + ca.cross(lin, hf)]
    tau = [None] * len(tree.joint_names)
    for i in range(n_b - 1, 0, -1):
        b = tree.bodies[i]
        f, nn = force[i]
        if b.kind == "revolute":
            tau[b.q_index] = ca.dot(ca.DM(b.axis), nn)
        elif b.kind == "prismatic":
            tau[b.q_index] = ca.dot(ca.DM(b.axis), f)
        R, p = xforms[i]
        fp = R @ f
        force[b.parent][0] = force[b.parent][0] + fp
        force[b.parent][1] = force[b.parent][1] + R @ nn + ca.cross(p, fp)
    return ca.vertcat(force[0][0], force[0][1], *tau)


def point_twist_world(tree: Tree, body: int, point, R_b, q, v):
    """Twist (6,) = (velocity [m/s] of a point fixed on ``body`` given in its frame, angular
    velocity [rad/s]), both in world axes (Pinocchio's LOCAL_WORLD_ALIGNED)."""
    poses = body_poses(tree, R_b, ca.DM.zeros(3), q)
    twists = body_twists(tree, q, v)
    R = poses[body][0]
    lin, w = twists[body]
    return ca.vertcat(R @ (lin + ca.cross(w, point)), R @ w)
