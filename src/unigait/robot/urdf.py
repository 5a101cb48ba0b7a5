"""A small, strict URDF reader: links with their inertia, joints with origin, axis and limits.

Only what rigid-body dynamics needs is read (no meshes).  Errors name the file and the element.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from unigait.errors import RobotSpecError

MOVABLE = ("revolute", "continuous", "prismatic")
SUPPORTED = MOVABLE + ("fixed",)


@dataclass(frozen=True)
class Inertial:
    """Inertia of one link, in the link frame.

    mass [kg]; com (3,) [m] centre of mass; inertia (3, 3) [kg m^2] about the CoM, link axes.
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class Joint:
    """One URDF joint.  origin_R (3, 3) and origin_p (3,) [m] place the joint frame in the parent link
    frame; axis (3,) is a unit vector in the joint frame.  Limits: lower/upper [rad] (or [m]),
    velocity [rad/s], effort [N m]; unbounded limits are +-inf."""

    name: str
    type: str
    parent: str
    child: str
    origin_R: np.ndarray
    origin_p: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    velocity: float
    effort: float


@dataclass(frozen=True)
class UrdfModel:
    """A parsed URDF: links by name, joints in file order, and the root link."""

    name: str
    path: Path
    links: dict[str, Inertial]
    joints: tuple[Joint, ...]
    root: str

    def joint(self, name: str) -> Joint:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)

    def child_joints(self, link: str) -> list[Joint]:
        return [j for j in self.joints if j.parent == link]

    def parent_joint(self, link: str) -> Joint | None:
        for j in self.joints:
            if j.child == link:
                return j
        return None


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes x, y, z) [rad] -> rotation matrix (3, 3)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _floats(text: str | None, n: int, what: str, path: Path) -> np.ndarray:
    if text is None:
        return np.zeros(n)
    try:
        vals = np.array([float(v) for v in text.split()])
    except ValueError:
        raise RobotSpecError(f"{path}: {what} must be {n} numbers, got {text!r}") from None
    if vals.shape != (n,):
        raise RobotSpecError(f"{path}: {what} must be {n} numbers, got {text!r}")
    return vals


def _origin(el: ET.Element | None, what: str, path: Path) -> tuple[np.ndarray, np.ndarray]:
    if el is None:
        return np.eye(3), np.zeros(3)
    xyz = _floats(el.get("xyz"), 3, f"{what} origin xyz", path)
    rpy = _floats(el.get("rpy"), 3, f"{what} origin rpy", path)
    return rpy_to_matrix(rpy), xyz


def _inertial(link: ET.Element, path: Path) -> Inertial:
    name = link.get("name")
    el = link.find("inertial")
    if el is None:
        return Inertial(0.0, np.zeros(3), np.zeros((3, 3)))
    R, p = _origin(el.find("origin"), f"link {name!r} inertial", path)
    mass_el = el.find("mass")
    mass = float(mass_el.get("value", "0")) if mass_el is not None else 0.0
    if mass < 0:
        raise RobotSpecError(f"{path}: link {name!r} has negative mass {mass}")
    ie = el.find("inertia")
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    vals = {k: float(ie.get(k, "0")) if ie is not None else 0.0 for k in keys}
    inertia_local = np.array(
        [
            [vals["ixx"], vals["ixy"], vals["ixz"]],
            [vals["ixy"], vals["iyy"], vals["iyz"]],
            [vals["ixz"], vals["iyz"], vals["izz"]],
        ]
    )
    return Inertial(mass, p, R @ inertia_local @ R.T)


def _joint(el: ET.Element, path: Path) -> Joint:
    name = el.get("name")
    jtype = el.get("type")
    if jtype not in SUPPORTED:
        raise RobotSpecError(
            f"{path}: joint {name!r} has type {jtype!r}; supported types are {', '.join(SUPPORTED)}"
        )
    parent = el.find("parent")
    child = el.find("child")
    if parent is None or child is None:
        raise RobotSpecError(f"{path}: joint {name!r} needs a <parent link=...> and a <child link=...>")
    R, p = _origin(el.find("origin"), f"joint {name!r}", path)
    axis_el = el.find("axis")
    axis = _floats(axis_el.get("xyz") if axis_el is not None else "1 0 0", 3, f"joint {name!r} axis", path)
    norm = float(np.linalg.norm(axis))
    if jtype in MOVABLE and norm < 1e-9:
        raise RobotSpecError(f"{path}: joint {name!r} has a zero axis")
    axis = axis / norm if norm > 0 else axis
    lim = el.find("limit")
    inf = math.inf
    lower, upper, vel, eff = -inf, inf, inf, inf
    if lim is not None:
        if jtype != "continuous":
            lower = float(lim.get("lower", "-inf"))
            upper = float(lim.get("upper", "inf"))
        vel = float(lim.get("velocity", "inf"))
        eff = float(lim.get("effort", "inf"))
    if lower > upper:
        raise RobotSpecError(f"{path}: joint {name!r} has lower limit {lower} above upper limit {upper}")
    return Joint(name, jtype, parent.get("link"), child.get("link"), R, p, axis, lower, upper, vel, eff)


def load_urdf(path: str | Path) -> UrdfModel:
    """Read a URDF file.  Raises RobotSpecError naming the file for anything missing or malformed."""
    path = Path(path)
    if not path.is_file():
        raise RobotSpecError(f"URDF file not found: {path}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotSpecError(f"{path}: not valid XML ({exc})") from None
    if root.tag != "robot":
        raise RobotSpecError(f"{path}: the top element is <{root.tag}>, a URDF needs <robot>")
    links = {}
    for link in root.findall("link"):
        links[link.get("name")] = _inertial(link, path)
    joints = tuple(_joint(el, path) for el in root.findall("joint"))
    for j in joints:
        for end in (j.parent, j.child):
            if end not in links:
                raise RobotSpecError(f"{path}: joint {j.name!r} refers to link {end!r}, which is not defined")
    children = {j.child for j in joints}
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise RobotSpecError(f"{path}: the links must form one tree, found roots {roots}")
    return UrdfModel(root.get("name", path.stem), path, links, joints, roots[0])
