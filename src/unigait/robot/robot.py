"""``Robot``: a URDF plus a spec, checked to be a biped unigait can plan for.

Joint vectors everywhere in unigait are ordered as ``Robot.joint_names``: the leg joints in URDF
tree order (depth-first from the base, children in file order, which is Pinocchio's order).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from unigait.errors import RobotSpecError
from unigait.robot.spec import ROLES, SIDES, RobotSpec, load_spec
from unigait.robot.tree import Tree, build_tree, forward_kinematics
from unigait.robot.urdf import MOVABLE, UrdfModel, load_urdf, rpy_to_matrix

#: Reflection of the world in its xz-plane (left <-> right).
MIRROR = np.diag([1.0, -1.0, 1.0])

#: Sole corner order: counter-clockwise seen from above, starting at the heel on the right.
CORNERS = ("heel_right", "toe_right", "toe_left", "heel_left")


@dataclass(frozen=True)
class Sole:
    """A rectangular sole.  R (3, 3) and center (3,) [m] place the sole frame (x forward, z out of
    the sole, into the foot) in the foot link frame; length and width [m]."""

    link: str
    center: np.ndarray
    R: np.ndarray
    length: float
    width: float

    def corners_local(self) -> np.ndarray:
        """(4, 3) corners in the sole frame, in CORNERS order."""
        a, b = self.length / 2, self.width / 2
        return np.array([[-a, -b, 0.0], [a, -b, 0.0], [a, b, 0.0], [-a, b, 0.0]])

    def to_link(self, points_sole: np.ndarray) -> np.ndarray:
        """(k, 3) points in the sole frame -> the foot link frame [m]."""
        return self.center + np.asarray(points_sole) @ self.R.T


@dataclass(frozen=True)
class Leg:
    side: str
    joints: tuple[str, ...]  # six names in ROLES order, hip to foot
    indices: tuple[int, ...]  # their positions in Robot.joint_names
    foot_link: str
    sole: Sole

    def index(self, role: str) -> int:
        return self.indices[ROLES.index(role)]


class Robot:
    """A biped: its tree, legs, soles, joint limits and left/right mirror map.

    Attributes (n = number of planned joints = 12 for a standard biped):
      joint_names (n,); lower, upper [rad]; velocity [rad/s]; effort [N m]: arrays (n,).
      mirror_index (n,), mirror_sign (n,): mirrored posture q'[i] = mirror_sign[i] * q[mirror_index[i]].
      total_mass [kg]; leg_length [m]: hip pitch axis to sole, standing straight.
    """

    def __init__(self, spec: RobotSpec, spec_path: Path, urdf: UrdfModel):
        self.spec = spec
        self.spec_path = spec_path
        self.urdf = urdf
        self.name = spec.name
        base = spec.base_link or urdf.root
        if base != urdf.root:
            raise RobotSpecError(
                f"{spec_path}: base_link {base!r} is not the URDF's root link {urdf.root!r}; "
                "unigait needs the floating base to be the root"
            )
        self.base_link = base
        leg_joints = []
        for side in SIDES:
            leg_joints += list(self._check_leg(side))
        self._check_nominal(leg_joints)
        self.tree: Tree = build_tree(urdf, tuple(leg_joints), spec.nominal)
        self.joint_names: tuple[str, ...] = self.tree.joint_names
        self.n = len(self.joint_names)
        joints = [urdf.joint(n) for n in self.joint_names]
        self.lower = np.array([j.lower for j in joints])
        self.upper = np.array([j.upper for j in joints])
        self.velocity = np.array([j.velocity for j in joints])
        self.effort = np.array([j.effort for j in joints])
        self.legs: dict[str, Leg] = {}
        for side in SIDES:
            ls = getattr(spec.legs, side)
            names = ls.joints()
            self.legs[side] = Leg(
                side,
                names,
                tuple(self.joint_names.index(n) for n in names),
                urdf.joint(ls.ankle_roll).child,
                Sole(
                    urdf.joint(ls.ankle_roll).child,
                    np.array(ls.sole.center, dtype=float),
                    rpy_to_matrix(np.array(ls.sole.rpy, dtype=float)),
                    ls.sole.length,
                    ls.sole.width,
                ),
            )
        self.total_mass = float(sum(b.mass for b in self.tree.bodies))
        self.mirror_index, self.mirror_sign = self._derive_mirror()
        self.leg_length = self._leg_length()

    # ----------------------------------------------------------------- checks
    def _check_leg(self, side: str) -> tuple[str, ...]:
        ls = getattr(self.spec.legs, side)
        names = ls.joints()
        known = [j.name for j in self.urdf.joints]
        for role, name in zip(ROLES, names):
            if name not in known:
                raise RobotSpecError(
                    f"{self.spec_path}: legs.{side}.{role} names joint {name!r}, which "
                    f"{self.urdf.path.name} lacks (its joints: {', '.join(known)})"
                )
            jt = self.urdf.joint(name).type
            if jt not in ("revolute", "continuous"):
                raise RobotSpecError(
                    f"{self.spec_path}: legs.{side}.{role} = {name!r} is a {jt} joint; "
                    "a leg must be six revolute joints"
                )
        foot = self.urdf.joint(ls.ankle_roll).child
        chain, link = [], foot
        while (j := self.urdf.parent_joint(link)) is not None:
            if j.type in MOVABLE:
                chain.append(j.name)
            link = j.parent
        chain.reverse()
        if tuple(chain) != names:
            raise RobotSpecError(
                f"{self.spec_path}: legs.{side} must be one chain of six revolute joints from the base "
                f"to the foot in the order {', '.join(ROLES)}; the URDF path to {foot!r} moves "
                f"through {', '.join(chain) or 'no joints'}"
            )
        return names

    def _check_nominal(self, leg_joints: list[str]) -> None:
        for name, value in self.spec.nominal.items():
            try:
                j = self.urdf.joint(name)
            except KeyError:
                raise RobotSpecError(f"{self.spec_path}: nominal.{name}: the URDF has no such joint") from None
            if name in leg_joints:
                raise RobotSpecError(f"{self.spec_path}: nominal.{name}: leg joints are planned, not held")
            if not j.lower <= value <= j.upper:
                raise RobotSpecError(
                    f"{self.spec_path}: nominal.{name} = {value} is outside the joint's limits "
                    f"[{j.lower}, {j.upper}]"
                )

    def _derive_mirror(self) -> tuple[np.ndarray, np.ndarray]:
        """Pair each left joint with the right joint of the same role and find the sign of the pair
        from the joint axes: reflecting a rotation about axis a in the xz-plane gives a rotation of
        the same angle about -MIRROR @ a (an axial vector).  Checked, not assumed: the axes must be
        parallel and the joint positions mirror images, else the robot is not left/right symmetric."""
        poses = forward_kinematics(self.tree, np.zeros(self.n))
        index = np.arange(self.n)
        sign = np.ones(self.n)
        for role in ROLES:
            bl = self.tree.index(self.urdf.joint(getattr(self.spec.legs.left, role)).child)
            br = self.tree.index(self.urdf.joint(getattr(self.spec.legs.right, role)).child)
            (Rl, pl), (Rr, pr) = poses[bl], poses[br]
            al = Rl @ self.tree.bodies[bl].axis
            ar = Rr @ self.tree.bodies[br].axis
            s = float(np.dot(-MIRROR @ al, ar))
            names = f"{self.tree.bodies[bl].joint!r} and {self.tree.bodies[br].joint!r}"
            if abs(abs(s) - 1.0) > 1e-6:
                raise RobotSpecError(
                    f"{self.spec_path}: {role} joints {names} are not mirror images: axes {al} and {ar}"
                )
            if np.linalg.norm(MIRROR @ pl - pr) > 1e-4:
                raise RobotSpecError(
                    f"{self.spec_path}: {role} joints {names} are not at mirror positions: {pl} and {pr} [m]"
                )
            il, ir = self.tree.bodies[bl].q_index, self.tree.bodies[br].q_index
            index[il], index[ir] = ir, il
            sign[il] = sign[ir] = np.sign(s)
        return index, sign

    def _leg_length(self) -> float:
        poses = forward_kinematics(self.tree, np.zeros(self.n))
        leg = self.legs["left"]
        hip = poses[self.tree.index(self.urdf.joint(leg.joints[2]).child)][1]
        R, p = poses[self.tree.index(leg.foot_link)]
        sole = p + R @ leg.sole.center
        return float(hip[2] - sole[2])

    # ----------------------------------------------------------------- helpers
    def mirror_q(self, q: np.ndarray) -> np.ndarray:
        """Mirror joint vectors (..., n): legs swapped, roll and yaw negated.  Works on velocities
        and accelerations too (the map is linear)."""
        return np.asarray(q)[..., self.mirror_index] * self.mirror_sign

    def mirror_matrix(self) -> np.ndarray:
        """(n, n) matrix P with mirror_q(q) == P @ q."""
        P = np.zeros((self.n, self.n))
        P[np.arange(self.n), self.mirror_index] = self.mirror_sign
        return P

    def index(self, side: str, role: str) -> int:
        return self.legs[side].index(role)

    def body_masses(self) -> list[tuple[str, float]]:
        return [(b.name, b.mass) for b in self.tree.bodies]

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, {self.n} joints, {self.total_mass:.3f} kg)"


def load_robot(spec: str | Path) -> Robot:
    """A robot from its spec file, or the name of a bundled robot (``"kid13"``)."""
    from unigait.robot.bundled import bundled_spec

    path = bundled_spec(str(spec)) or Path(spec)
    s = load_spec(path)
    urdf_path = (path.parent / s.urdf).resolve()
    return Robot(s, path.resolve(), load_urdf(urdf_path))
