"""The kinematic tree unigait computes with: bodies in depth-first order from the base.

Joints the planner does not move (fixed joints, and movable joints outside the legs, held at their
nominal angle) become rigid attachments, so the tree's coordinates are exactly the planned joints.
Numeric forward kinematics here serves the robot's own checks (mirror map, leg length); the
optimiser uses the symbolic version in ``unigait.model``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from unigait.robot.urdf import UrdfModel


@dataclass(frozen=True)
class Body:
    """One rigid body.  R0 (3, 3), p0 (3,) [m]: joint frame in the parent body frame at q = 0;
    axis (3,): joint axis in the body frame; kind: 'root', 'revolute', 'prismatic' or 'fixed';
    q_index: the body's coordinate in the planned joint vector, -1 if none.
    mass [kg], com (3,) [m] and inertia (3, 3) [kg m^2] about the CoM, in the body frame."""

    name: str
    parent: int
    joint: str | None
    kind: str
    R0: np.ndarray
    p0: np.ndarray
    axis: np.ndarray
    q_index: int
    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class Tree:
    bodies: tuple[Body, ...]
    joint_names: tuple[str, ...]

    def index(self, body: str) -> int:
        for i, b in enumerate(self.bodies):
            if b.name == body:
                return i
        raise KeyError(body)

    def path_to_root(self, body: str) -> list[int]:
        """Body indices from ``body`` up to (and including) the root."""
        i, out = self.index(body), []
        while i >= 0:
            out.append(i)
            i = self.bodies[i].parent
        return out


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) of ``angle`` [rad] about unit ``axis`` (3,)."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    C = 1 - c
    return np.array(
        [
            [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
        ]
    )


def build_tree(urdf: UrdfModel, planned: tuple[str, ...], nominal: dict[str, float]) -> Tree:
    """Depth-first tree from the URDF root (children in file order).  ``planned`` joints keep their
    degree of freedom; every other movable joint is frozen at ``nominal`` (default 0)."""
    bodies: list[Body] = []
    order: list[str] = []

    def visit(link: str, parent: int, joint) -> None:
        inert = urdf.links[link]
        if joint is None:
            kind, R0, p0, axis = "root", np.eye(3), np.zeros(3), np.zeros(3)
        else:
            R0, p0, axis = joint.origin_R, joint.origin_p, joint.axis
            if joint.name in planned:
                kind = "prismatic" if joint.type == "prismatic" else "revolute"
            else:
                kind = "fixed"
                if joint.type in ("revolute", "continuous"):
                    R0 = R0 @ axis_angle(axis, nominal.get(joint.name, 0.0))
                elif joint.type == "prismatic":
                    p0 = p0 + R0 @ axis * nominal.get(joint.name, 0.0)
        q_index = -1
        if kind in ("revolute", "prismatic"):
            q_index = len(order)
            order.append(joint.name)
        bodies.append(
            Body(link, parent, joint.name if joint else None, kind, R0, p0, axis, q_index,
                 inert.mass, inert.com, inert.inertia)
        )
        me = len(bodies) - 1
        for j in urdf.child_joints(link):
            visit(j.child, me, j)

    visit(urdf.root, -1, None)
    return Tree(tuple(bodies), tuple(order))


def forward_kinematics(tree: Tree, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """World poses (R (3, 3), p (3,)) of every body with the base at the identity, joints ``q``."""
    poses: list[tuple[np.ndarray, np.ndarray]] = []
    for b in tree.bodies:
        if b.parent < 0:
            poses.append((np.eye(3), np.zeros(3)))
            continue
        Rp, pp = poses[b.parent]
        R, p = b.R0, b.p0
        if b.kind == "revolute":
            R = R @ axis_angle(b.axis, q[b.q_index])
        elif b.kind == "prismatic":
            p = p + b.R0 @ b.axis * q[b.q_index]
        poses.append((Rp @ R, pp + Rp @ p))
    return poses
