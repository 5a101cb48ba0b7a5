"""Small 3D helpers that work on CasADi SX/MX and on numpy alike."""

from __future__ import annotations

import casadi as ca
import numpy as np


def skew(w):
    """(3,) -> (3, 3) cross-product matrix."""
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


def vee(S):
    """(3, 3) skew-symmetric part -> (3,) vector."""
    return 0.5 * ca.vertcat(S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1])


def axis_rotation(axis: np.ndarray, angle):
    """Rotation (3, 3) by ``angle`` [rad] (symbolic) about the constant unit ``axis`` (3,).

    Coordinate axes give the familiar sparse matrices (CasADi drops the zero terms)."""
    axis = np.asarray(axis, dtype=float)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return ca.DM(np.eye(3)) + ca.sin(angle) * ca.DM(K) + (1 - ca.cos(angle)) * ca.DM(K @ K)


def rot_z(yaw):
    """Rotation (3, 3) about world z by ``yaw`` [rad]."""
    return axis_rotation(np.array([0.0, 0.0, 1.0]), yaw)


def quat_to_matrix(quat):
    """Unit quaternion (x, y, z, w) (Pinocchio's storage order) -> rotation (3, 3)."""
    x, y, z, w = quat[0], quat[1], quat[2], quat[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) (numpy) -> unit quaternion (x, y, z, w) with w >= 0."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, 0.0]
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
        q[3] = (R[k, j] - R[j, k]) / s
    q = np.array(q)
    return q if q[3] >= 0 else -q
