"""``SymbolicModel``: the robot's kinematics and dynamics as CasADi expressions and functions.

Expression builders take CasADi SX arguments and return SX, so the optimiser can compose them per
node; the ``*_function`` methods wrap them with Pinocchio's calling convention (configuration
q = [p_b (3), quaternion x y z w (4), joints (n)]) for checks and benchmarks.
"""

from __future__ import annotations

import hashlib
import pickle
from functools import cached_property

import casadi as ca
import numpy as np

from unigait.model import rbd
from unigait.model.spatial import quat_to_matrix
from unigait.robot import Robot


class SymbolicModel:
    """Symbolic model of ``robot``; n = robot.n planned joints."""

    def __init__(self, robot: Robot):
        self.robot = robot
        self.tree = robot.tree
        self.n = robot.n
        self.nv = 6 + robot.n

    @cached_property
    def fingerprint(self) -> bytes:
        """sha256 of what this model's expressions read of the robot (its tree, legs and joint
        names, pickled): with unigait's code, the identity of every function built from them
        (``unigait.codegen.saved_function``)."""
        r = self.robot
        return hashlib.sha256(pickle.dumps((r.tree, r.legs, r.joint_names), protocol=4)).digest()

    # ------------------------------------------------------------ expressions
    def body_poses(self, R_b, p_b, q) -> list[rbd.Pose]:
        """World poses (R, p) of every body in tree order."""
        return rbd.body_poses(self.tree, R_b, p_b, q)

    def body_index(self, name: str) -> int:
        return self.tree.index(name)

    def pose(self, body: str, R_b, p_b, q) -> rbd.Pose:
        """World pose of one body's frame."""
        return self.body_poses(R_b, p_b, q)[self.body_index(body)]

    def com(self, R_b, p_b, q):
        """Centre of mass (3,) [m]."""
        return rbd.center_of_mass(self.tree, self.body_poses(R_b, p_b, q))

    def rnea(self, R_b, q, v, a):
        """M(q) a + h(q, v): (6 + n,) [N, N m]."""
        return rbd.rnea(self.tree, R_b, q, v, a)

    def sole_frame(self, side: str, poses: list[rbd.Pose]) -> rbd.Pose:
        """World pose (R (3, 3), p (3,)) of a sole frame: origin at the sole centre, z normal."""
        sole = self.robot.legs[side].sole
        R, p = poses[self.body_index(sole.link)]
        return R @ ca.DM(sole.R), p + R @ ca.DM(sole.center)

    def sole_points(self, side: str, poses: list[rbd.Pose], points_sole: np.ndarray):
        """World positions (3, k) of points (k, 3) given in the sole frame [m]."""
        Rs, ps = self.sole_frame(side, poses)
        return ca.repmat(ps, 1, len(points_sole)) + Rs @ ca.DM(np.asarray(points_sole).T)

    def sole_corners(self, side: str, poses: list[rbd.Pose]):
        """World positions (3, 4) of the sole corners in ``unigait.robot.CORNERS`` order."""
        return self.sole_points(side, poses, self.robot.legs[side].sole.corners_local())

    def point_jacobian(self, body: str, point_local, R_b, q):
        """(6, 6 + n) Jacobian of the world-aligned twist of a point fixed on ``body``."""
        v = ca.SX.sym("v", self.nv)
        tw = rbd.point_twist_world(self.tree, self.body_index(body), ca.DM(point_local), R_b, q, v)
        return ca.jacobian(tw, v)

    def contact_generalized_force(self, side: str, R_b, q, wrench):
        """J_c^T w (6 + n,): generalised force of a contact wrench w = (f (3) [N], m (3) [N m]) in
        world axes, acting on the foot at the sole centre."""
        sole = self.robot.legs[side].sole
        v = ca.SX.sym("v", self.nv)
        tw = rbd.point_twist_world(self.tree, self.body_index(sole.link), ca.DM(sole.center), R_b, q, v)
        power = ca.dot(wrench, tw)
        return ca.substitute(ca.gradient(power, v), v, ca.DM.zeros(self.nv))

    # ------------------------------------------------- Pinocchio-convention functions
    @staticmethod
    def split_pin_q(qp):
        """Pinocchio configuration (7 + n,) -> (R_b, p_b, joints)."""
        return quat_to_matrix(qp[3:7]), qp[0:3], qp[7:]

    @cached_property
    def rnea_function(self) -> ca.Function:
        """(q_pin (7 + n), v (6 + n), a (6 + n)) -> M a + h (6 + n)."""
        qp, v, a = ca.SX.sym("q", 7 + self.n), ca.SX.sym("v", self.nv), ca.SX.sym("a", self.nv)
        R_b, _, q = self.split_pin_q(qp)
        return ca.Function("rnea", [qp, v, a], [self.rnea(R_b, q, v, a)], ["q", "v", "a"], ["tau"])

    @cached_property
    def mass_matrix_function(self) -> ca.Function:
        """q_pin -> M (6 + n, 6 + n), the Jacobian of inverse dynamics in a (CRBA's result)."""
        qp, a = ca.SX.sym("q", 7 + self.n), ca.SX.sym("a", self.nv)
        R_b, _, q = self.split_pin_q(qp)
        zero = ca.DM.zeros(self.nv)
        M = ca.jacobian(rbd.rnea(self.tree, R_b, q, zero, a, gravity=0.0), a)
        return ca.Function("crba", [qp], [ca.substitute(M, a, zero)], ["q"], ["M"])

    @cached_property
    def poses_function(self) -> ca.Function:
        """q_pin -> (R (3, 3 * n_bodies) stacked side by side, p (3, n_bodies)) in tree order."""
        qp = ca.SX.sym("q", 7 + self.n)
        poses = self.body_poses(*self.split_pin_q(qp))
        return ca.Function(
            "poses", [qp], [ca.horzcat(*[R for R, _ in poses]), ca.horzcat(*[p for _, p in poses])]
        )

    @cached_property
    def com_function(self) -> ca.Function:
        qp = ca.SX.sym("q", 7 + self.n)
        return ca.Function("com", [qp], [self.com(*self.split_pin_q(qp))])

    def jacobian_function(self, body: str, point_local=(0.0, 0.0, 0.0)) -> ca.Function:
        """q_pin -> (6, 6 + n) world-aligned Jacobian of a point on ``body``."""
        qp = ca.SX.sym("q", 7 + self.n)
        R_b, _, q = self.split_pin_q(qp)
        return ca.Function("J_" + body, [qp], [self.point_jacobian(body, point_local, R_b, q)])
