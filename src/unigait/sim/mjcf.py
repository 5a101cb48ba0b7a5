"""The robot as a MuJoCo model (MJCF), built from the same tree unigait plans with.

MuJoCo's own URDF import welds the root to the world; a walking robot needs a free-floating base,
so the model is written here from ``Robot.tree`` (the URDF's links with their inertias, the
planned joints as hinges, every other joint frozen at its nominal angle exactly as the planner
freezes it).  Body frames are the URDF link frames, so masses, CoMs, inertias and joint axes are
copied verbatim and the joint order of ``qpos[7:]`` is ``Robot.joint_names``.

Modelling choices (the numbers are the defaults of :func:`build_mjcf`):

* **Time step**: at most 0.5 ms (the default here), semi-implicit ``Euler`` integrator.  The PD
  damping is explicit, so the replay chooses the step its gains need on the plan's postures
  (``unigait.sim.control.stable_timestep``: 0.25 ms for kid13).  An earlier version of this note
  judged 0.5 ms stable from the diagonal of the mass matrix (``kd dt / M_ii`` = 0.58); the
  eigenvalues of ``M^-1 Kd`` are four times larger, 0.5 ms was unstable, and the "double-support
  chatter" measured with it was that instability.  At 0.25 ms ``Euler`` tracks the static preset
  better than ``implicitfast`` at 0.5 ms (measured ZMP RMS error over 10 cycles 4.9 mm against
  11.0 mm, double support 5.5 against 17.6 mm).
* **Contacts**: only soles against the floor (sole ``contype=1 conaffinity=0``, floor
  ``contype=0 conaffinity=1``; every other geom is visual only, ``contype=conaffinity=0``), so no
  self-collision.  Each sole is a thin box (4 mm) of the spec's rectangle whose bottom face is the
  sole plane; box-plane collision gives up to one contact per corner, so the centre of pressure,
  edge (heel/toe) contact and the yaw friction moment come out of the corner forces.
  ``condim=3`` with an **elliptic** (Coulomb, isotropic) cone, ``impratio=10`` so friction is
  nearly hard (little creep), friction coefficient from the argument (the gait's ``friction``).
  Note the planner bounds each tangential axis separately (a pyramid); a planned force in the
  pyramid's corners can lie outside the true cone, which the replay's slip measure would show.
* **Contact stiffness**: ``solref="0.004 2"`` (4 ms time constant, damping ratio 2) and
  ``solimp="0.95 0.99 0.001"``: stiff (tens of micrometres of penetration under the robot's
  weight) and over-damped.  With the stable step the choice hardly matters: on the dynamic preset
  (with a swing clearance, see the README) ``0.002 1``, ``0.002 2``, ``0.004 1`` and ``0.008 2``
  all gave a ZMP RMS error of 21.5 to 24.1 mm and 0.2 to 0.5 mm slip.
* **Actuators**: one per planned joint, ``force = ctrl - kp q - kd dq`` clipped to the URDF effort
  limit with ``forcerange`` (the total torque is what the motor limits; ``ctrl`` carries the
  feed-forward torque plus ``kp q_ref + kd dq_ref``).  With ``kp = kd = 0`` it is a plain torque
  motor.  Joint ranges from the URDF are enforced as limits (``limited="true"``); no joint
  damping, friction or armature (the planner's model has none).
* Gravity 9.81 m/s^2 (``unigait.constants.GRAVITY``); geoms carry no mass
  (``inertiafromgeom="false"``), inertias are the URDF's.

Visual geometry (boxes, cylinders, spheres of the URDF's ``<visual>`` elements) is copied for
rendering; meshes are skipped.  A ground plane, a directional light and two cameras that follow the
robot's centre of mass (``side``, ``oblique``) complete the scene.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from unigait.constants import GRAVITY
from unigait.errors import RobotSpecError
from unigait.robot import Robot
from unigait.robot.spec import SIDES
from unigait.robot.urdf import rpy_to_matrix

TIMESTEP = 0.0005  # [s] default and largest step (the replay picks its own, unigait.sim.control)
SOLE_THICKNESS = 0.004  # [m]
SOLREF = (0.004, 2.0)  # contact time constant [s], damping ratio
SOLIMP = (0.95, 0.99, 0.001)  # impedance at zero / full width, width [m]
IMPRATIO = 10.0


def sole_geom_name(side: str) -> str:
    return f"{side}_sole"


def sole_site_name(side: str) -> str:
    return f"{side}_sole_site"


def actuator_name(joint: str) -> str:
    return f"{joint}_motor"


def _f(x) -> str:
    return " ".join(f"{float(v):.12g}" for v in np.atleast_1d(x))


def mat_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) -> unit quaternion (w, x, y, z), MuJoCo's order."""
    R = np.asarray(R, dtype=float)
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = math.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2
    y = math.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2
    z = math.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2
    x = math.copysign(x, R[2, 1] - R[1, 2])
    y = math.copysign(y, R[0, 2] - R[2, 0])
    z = math.copysign(z, R[1, 0] - R[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def _urdf_visuals(path: Path) -> dict[str, list[str]]:
    """MJCF geom elements (strings) per link for the URDF's box/cylinder/sphere visuals."""
    root = ET.parse(path).getroot()
    colors = {}
    for m in root.findall("material"):
        c = m.find("color")
        if c is not None and m.get("name"):
            colors[m.get("name")] = c.get("rgba", "0.7 0.7 0.7 1")
    out: dict[str, list[str]] = {}
    for link in root.findall("link"):
        geoms = []
        for vis in link.findall("visual"):
            g = vis.find("geometry")
            if g is None or len(g) == 0:
                continue
            shape = g[0]
            o = vis.find("origin")
            xyz = np.array([float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()])
            rpy = np.array([float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()])
            if shape.tag == "box":
                size = "size=" + quoteattr(_f(np.array([float(v) for v in shape.get("size").split()]) / 2))
                kind = "box"
            elif shape.tag == "cylinder":
                size = "size=" + quoteattr(_f([float(shape.get("radius")), float(shape.get("length")) / 2]))
                kind = "cylinder"
            elif shape.tag == "sphere":
                size = "size=" + quoteattr(_f([float(shape.get("radius"))]))
                kind = "sphere"
            else:
                continue  # meshes: not rendered
            rgba = "0.7 0.7 0.75 1"
            mat = vis.find("material")
            if mat is not None:
                c = mat.find("color")
                rgba = c.get("rgba") if c is not None else colors.get(mat.get("name"), rgba)
            geoms.append(f'<geom type="{kind}" {size} pos="{_f(xyz)}" quat="{_f(mat_to_quat(rpy_to_matrix(rpy)))}" '
                         f'rgba="{rgba}" contype="0" conaffinity="0" group="1"/>')
        out[link.get("name")] = geoms
    return out


def build_mjcf(robot: Robot, *, friction: float = 0.6, kp: np.ndarray | None = None,
               kd: np.ndarray | None = None, timestep: float = TIMESTEP, visuals: bool = True) -> str:
    """MJCF XML of ``robot`` on a floor, free-floating.

    friction: Coulomb coefficient sole/floor [-] (> 0).  kp (n,) [N m/rad], kd (n,) [N m s/rad]:
    joint PD gains built into the actuators (see the module docstring), default 0 (torque motors).
    timestep [s].  visuals: copy the URDF's simple visual shapes.  Joint order of the model is
    ``robot.joint_names``.  Raises RobotSpecError for a non-positive friction or a gain of the wrong
    shape.
    """
    n = robot.n
    if not (np.isfinite(friction) and friction > 0):
        raise RobotSpecError(f"MuJoCo model of {robot.name}: friction must be a positive number, got {friction}")
    if not (0 < timestep <= 0.01):
        raise RobotSpecError(f"MuJoCo model of {robot.name}: timestep {timestep} s is outside (0, 0.01]")
    gains = {}
    for name, g in (("kp", kp), ("kd", kd)):
        g = np.zeros(n) if g is None else np.asarray(g, dtype=float)
        if g.shape != (n,) or not np.all(np.isfinite(g)) or np.any(g < 0):
            raise RobotSpecError(f"MuJoCo model of {robot.name}: {name} must be {n} finite non-negative gains "
                                 f"(one per joint in {robot.joint_names}), got shape {g.shape}")
        gains[name] = g
    vis = _urdf_visuals(robot.urdf.path) if visuals else {}
    tree = robot.tree
    children: dict[int, list[int]] = {i: [] for i in range(len(tree.bodies))}
    for i, b in enumerate(tree.bodies):
        if b.parent >= 0:
            children[b.parent].append(i)
    sole_of = {robot.legs[s].foot_link: s for s in SIDES}
    jidx = {nm: i for i, nm in enumerate(robot.joint_names)}
    lines: list[str] = []

    def body(i: int, depth: int) -> None:
        b = tree.bodies[i]
        ind = "  " * depth
        if b.parent < 0:
            lines.append(f'{ind}<body name="{b.name}" pos="0 0 1">')
            lines.append(f'{ind}  <freejoint name="base"/>')
            lines.append(f'{ind}  <camera name="side" mode="trackcom" pos="0 -1.3 -0.05" xyaxes="1 0 0 0 0 1"/>')
            lines.append(f'{ind}  <camera name="oblique" mode="trackcom" pos="1.0 -1.1 0.2" '
                         f'xyaxes="0.74 0.673 0 -0.09 0.099 0.991"/>')
        else:
            lines.append(f'{ind}<body name="{b.name}" pos="{_f(b.p0)}" quat="{_f(mat_to_quat(b.R0))}">')
        if b.kind == "revolute":
            k = jidx[b.joint]
            lo, hi = robot.lower[k], robot.upper[k]
            lim = f' range="{_f([lo, hi])}" limited="true"' if np.isfinite(lo) and np.isfinite(hi) else ""
            lines.append(f'{ind}  <joint name="{b.joint}" type="hinge" axis="{_f(b.axis)}"{lim}/>')
        elif b.kind == "prismatic":
            raise RobotSpecError(f"MuJoCo model of {robot.name}: joint {b.joint!r} is prismatic; unigait's "
                                 "simulator supports revolute leg joints only")
        if b.mass > 0:
            I = b.inertia
            full = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
            lines.append(f'{ind}  <inertial pos="{_f(b.com)}" mass="{b.mass:.12g}" fullinertia="{_f(full)}"/>')
        elif b.kind != "fixed" or not children[i]:
            raise RobotSpecError(f"MuJoCo model of {robot.name}: link {b.name!r} has no mass; MuJoCo needs a "
                                 "positive mass on every moving body")
        for g in vis.get(b.name, []):
            lines.append(f"{ind}  {g}")
        if b.name in sole_of:
            s = sole_of[b.name]
            sole = robot.legs[s].sole
            c = sole.center + sole.R @ np.array([0.0, 0.0, SOLE_THICKNESS / 2])
            half = [sole.length / 2, sole.width / 2, SOLE_THICKNESS / 2]
            lines.append(f'{ind}  <geom name="{sole_geom_name(s)}" type="box" size="{_f(half)}" pos="{_f(c)}" '
                         f'quat="{_f(mat_to_quat(sole.R))}" contype="1" conaffinity="0" condim="3" '
                         f'friction="{friction:.12g} 0.005 0.0001" rgba="0.15 0.15 0.15 1" group="2"/>')
            lines.append(f'{ind}  <site name="{sole_site_name(s)}" pos="{_f(sole.center)}" '
                         f'quat="{_f(mat_to_quat(sole.R))}" size="0.005"/>')
        for c in children[i]:
            body(c, depth + 1)
        lines.append(f"{ind}</body>")

    body(0, 2)
    acts = []
    for k, nm in enumerate(robot.joint_names):
        e = robot.effort[k]
        fr = f' forcerange="{_f([-e, e])}" forcelimited="true"' if np.isfinite(e) else ""
        acts.append(f'    <general name="{actuator_name(nm)}" joint="{nm}" gaintype="fixed" gainprm="1" '
                    f'biastype="affine" biasprm="0 {-gains["kp"][k]:.12g} {-gains["kd"][k]:.12g}"{fr}/>')
    return "\n".join([
        f'<mujoco model="{robot.name}">',
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        (f'  <option timestep="{timestep:.12g}" gravity="0 0 {-GRAVITY:.12g}" integrator="Euler" '
        f'cone="elliptic" impratio="{IMPRATIO:.12g}" solver="Newton" iterations="100" tolerance="1e-10"/>'),
        f'  <default><geom solref="{_f(SOLREF)}" solimp="{_f(SOLIMP)}"/></default>',
        '  <visual><global offwidth="1280" offheight="960"/><headlight ambient="0.35 0.35 0.35" diffuse="0.4 0.4 0.4"/></visual>',
        "  <asset>",
        ('    <texture name="grid" type="2d" builtin="checker" width="512" height="512" '
        'rgb1="0.82 0.84 0.86" rgb2="0.68 0.70 0.73"/>'),
        '    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>',
        ('    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.95 0.96 0.98" rgb2="0.75 0.8 0.86" '
        'width="64" height="64"/>'),
        "  </asset>",
        "  <worldbody>",
        ('    <light name="sun" directional="true" pos="0 0 4" dir="-0.3 0.4 -1" diffuse="0.8 0.8 0.8" '
        'castshadow="false"/>'),
        ('    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="0" conaffinity="1" '
        f'condim="3" friction="{friction:.12g} 0.005 0.0001"/>'),
        *lines,
        "  </worldbody>",
        "  <actuator>",
        *acts,
        "  </actuator>",
        "</mujoco>",
        "",
    ])


def load_model(robot: Robot, **kwargs):
    """Compile :func:`build_mjcf` into an ``mujoco.MjModel`` (keyword arguments as there)."""
    import mujoco

    xml = build_mjcf(robot, **kwargs)
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise RobotSpecError(f"MuJoCo cannot compile the model of {robot.name}: {exc}") from None
