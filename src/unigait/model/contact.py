"""Contact wrenches and the ZMP on flat ground.

The six unactuated (base) rows of the floating-base dynamics fix the total contact wrench on the
robot, independently of how it is split between the feet:
    [R_b^T F ; R_b^T M_b] = (M a + h)[0:6],
with F the total contact force and M_b the total moment about the base origin, world axes.
"""

from __future__ import annotations

import casadi as ca


def total_contact_wrench(R_b, p_b, base_rows):
    """Total contact wrench on the robot from the base rows (6,) of M a + h.

    Returns (F (3,) [N], M (3,) [N m] about the world origin), world axes."""
    F = R_b @ base_rows[0:3]
    M_base = R_b @ base_rows[3:6]
    return F, M_base + ca.cross(p_b, F)


def shift_moment(F, M, point):
    """Moment (3,) about ``point`` (3,) of a wrench whose moment M is about the world origin."""
    return M - ca.cross(point, F)


def zmp(F, M):
    """ZMP (2,) [m] on the ground z = 0 of a wrench (F, M about the world origin): the point where
    the horizontal moment vanishes, x = -M_y / F_z, y = M_x / F_z.  F, M may also be (3, N)
    (one wrench per column): then (2, N)."""
    return ca.vertcat(-M[1, :] / F[2, :], M[0, :] / F[2, :])
