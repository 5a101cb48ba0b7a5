"""The 3D scene of a plan for the HTML viewer and the animation: body poses per frame and shapes.

Body poses come from the plan's own files only: the base pose and joint angles of trajectory.csv,
put through unigait's numeric forward kinematics (``unigait.robot.tree.forward_kinematics``) of the
robot copied into the plan directory (robot.toml + robot.urdf).  The shapes are the URDF's
``<visual>`` boxes, cylinders and spheres (meshes are not drawn; a link without primitive visuals
gets a small box at its origin so that the chain stays visible).

Frames are rows of the CSV (no interpolation): the row nearest to every tick of a ``fps`` grid over
the motion, and the last row.

    scene = build_scene(load_plan("out/static"))
    json.dumps(scene)          # what the HTML page embeds
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from unigait.io import PlanFileError
from unigait.robot import Robot, load_robot
from unigait.robot.tree import forward_kinematics
from unigait.robot.urdf import rpy_to_matrix

#: Default frame rate of the embedded motion [1/s].
FPS = 50.0
#: Rounding of embedded positions and rotation entries: 1e-5 m, well below anything visible.
DECIMALS = 5
#: Edge [m] of the placeholder box of a link with no primitive visual.
PLACEHOLDER = 0.02
DEFAULT_RGB = (0.72, 0.72, 0.75)


def load_plan_robot(directory: str | Path) -> Robot:
    """The robot of a plan directory, from its copied robot.toml (which points at robot.urdf).

    Raises PlanFileError naming the file when it is missing or not a robot unigait can read."""
    from unigait.errors import UnigaitError

    spec = Path(directory) / "robot.toml"
    if not spec.is_file():
        raise PlanFileError(f"{spec}: robot spec missing (a plan directory carries its robot)")
    try:
        return load_robot(spec)
    except UnigaitError as exc:
        raise PlanFileError(f"{spec}: {exc}") from None


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    if text is None:
        return np.full(n, default)
    vals = np.array([float(v) for v in text.split()])
    if vals.shape != (n,):
        raise ValueError(text)
    return vals


def visual_shapes(urdf_path: str | Path) -> list[dict[str, Any]]:
    """Primitive ``<visual>`` geometry of every link of a URDF.

    Returns dicts with keys: link (name), kind ('box' | 'cylinder' | 'sphere'), size ([x, y, z]
    edges of a box [m]; [radius, length] of a cylinder along its local z [m]; [radius] of a
    sphere [m]), R (3x3 row-major list) and p ([m]) placing the shape in its link frame, and rgb
    (3 floats in [0, 1]).  Meshes are skipped.  PlanFileError names the file if it is not XML."""
    path = Path(urdf_path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise PlanFileError(f"{path}: cannot read the robot's URDF ({exc})") from None
    materials: dict[str, tuple[float, ...]] = {}
    for m in root.iter("material"):
        c = m.find("color")
        if m.get("name") and c is not None and c.get("rgba"):
            materials[m.get("name")] = tuple(_floats(c.get("rgba"), 4)[:3])
    shapes: list[dict[str, Any]] = []
    for link in root.findall("link"):
        name = link.get("name")
        for vis in link.findall("visual"):
            geo = vis.find("geometry")
            if geo is None or len(geo) == 0:
                continue
            g = geo[0]
            try:
                if g.tag == "box":
                    kind, size = "box", _floats(g.get("size"), 3).tolist()
                elif g.tag == "cylinder":
                    kind, size = "cylinder", [float(g.get("radius")), float(g.get("length"))]
                elif g.tag == "sphere":
                    kind, size = "sphere", [float(g.get("radius"))]
                else:
                    continue
                org = vis.find("origin")
                xyz = _floats(org.get("xyz") if org is not None else None, 3)
                rpy = _floats(org.get("rpy") if org is not None else None, 3)
            except (TypeError, ValueError):
                raise PlanFileError(f"{path}: link {name!r} has a visual with malformed numbers") from None
            rgb: tuple[float, ...] = DEFAULT_RGB
            mat = vis.find("material")
            if mat is not None:
                c = mat.find("color")
                if c is not None and c.get("rgba"):
                    rgb = tuple(_floats(c.get("rgba"), 4)[:3])
                elif mat.get("name") in materials:
                    rgb = materials[mat.get("name")]
            shapes.append({"link": name, "kind": kind, "size": [round(float(s), 6) for s in size],
                           "R": np.round(rpy_to_matrix(rpy), 6).tolist(), "p": np.round(xyz, 6).tolist(),
                           "rgb": [round(float(c), 3) for c in rgb]})
    return shapes


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) of quaternions (N, 4) given as x, y, z, w (normalised here)."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=1)


def frame_indices(t: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Rows of ``t`` [s] nearest to every 1/fps tick from t[0], plus the last row (sorted, unique)."""
    t = np.asarray(t, float)
    n = max(int(np.floor((t[-1] - t[0]) * fps + 1e-9)), 0)
    ticks = t[0] + np.arange(n + 1) / fps
    idx = np.clip(np.searchsorted(t, ticks), 0, len(t) - 1)
    prev = np.clip(idx - 1, 0, len(t) - 1)
    idx = np.where(np.abs(t[prev] - ticks) <= np.abs(t[idx] - ticks), prev, idx)
    return np.unique(np.append(idx, len(t) - 1))


def body_poses(robot: Robot, traj: dict, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rotations (F, B, 3, 3) and positions (F, B, 3) [m] of every tree body at ``rows``
    of the trajectory columns ``traj``, by numeric forward kinematics from the CSV base pose."""
    Rb = quat_to_matrix(np.column_stack([traj[f"base_q{c}"][rows] for c in "xyzw"]))
    pb = np.column_stack([traj[f"base_{c}"][rows] for c in "xyz"])
    Q = np.column_stack([traj[f"q_{n}"][rows] for n in robot.joint_names])
    B = len(robot.tree.bodies)
    R = np.zeros((len(rows), B, 3, 3))
    p = np.zeros((len(rows), B, 3))
    for f in range(len(rows)):
        for b, (Rl, pl) in enumerate(forward_kinematics(robot.tree, Q[f])):
            R[f, b] = Rb[f] @ Rl
            p[f, b] = pb[f] + Rb[f] @ pl
    return R, p


def sole_rectangle(sole: dict, x: float, y: float, yaw: float) -> list[list[float]]:
    """Ground corners [[x, y], ...] [m] of a sole of plan.json's robot.feet.*.sole at a foothold."""
    L, W = sole["length"] / 2, sole["width"] / 2
    c, s = np.cos(yaw), np.sin(yaw)
    pts = np.array([[-L, -W], [L, -W], [L, W], [-L, W]]) @ np.array([[c, -s], [s, c]]).T + [x, y]
    return np.round(pts, DECIMALS).tolist()


def _radius(shape: dict[str, Any]) -> float:
    """Half-diagonal [m] of a shape: a ball around its centre that holds it."""
    size = shape["size"]
    if shape["kind"] == "box":
        return 0.5 * float(np.linalg.norm(size))
    if shape["kind"] == "cylinder":
        return float(np.hypot(size[0], 0.5 * size[1]))
    return float(size[0])


def build_scene(plan, fps: float = FPS, robot: Robot | None = None) -> dict[str, Any]:
    """The JSON-able scene of one plan (``unigait.report.figures.Plan``).

    Keys: name; t (F frame times [s]); bodies (B link names); shapes (see ``visual_shapes``, with
    'body' = index into bodies); poses (F x B x 12: position [m] then the rotation matrix row-major);
    footholds ([{side, corners}]); zmp, com (F x 2 ground paths [m]); phase (F phase names);
    events ({name: t [s]}); extent ([xmin, xmax, ymin, ymax, zmax] [m] of the shapes' bounding
    balls and the footholds over the motion)."""
    robot = robot or load_plan_robot(plan.directory)
    missing = [n for n in robot.joint_names if f"q_{n}" not in plan.traj]
    if missing:
        raise PlanFileError(f"{plan.directory / 'trajectory.csv'}: no column for joint(s) {', '.join(missing)}")
    rows = frame_indices(plan.t, fps)
    R, p = body_poses(robot, plan.traj, rows)
    names = [b.name for b in robot.tree.bodies]
    shapes = []
    for s in visual_shapes(robot.urdf.path):
        if s["link"] in names:
            shapes.append({**s, "body": names.index(s["link"])})
    for b, n in enumerate(names):
        if not any(s["body"] == b for s in shapes):
            shapes.append({"link": n, "body": b, "kind": "box", "size": [PLACEHOLDER] * 3,
                           "R": np.eye(3).tolist(), "p": [0.0, 0.0, 0.0], "rgb": list(DEFAULT_RGB)})
    poses = np.concatenate([p, R.reshape(len(rows), len(names), 9)], axis=2)
    feet = plan.meta["robot"]["feet"]
    footholds = [{"side": fh["side"], "corners": sole_rectangle(feet[fh["side"]]["sole"], fh["x"], fh["y"],
                                                                 fh.get("yaw", 0.0))}
                 for fh in plan.meta.get("footholds", [])]
    tr = plan.traj
    # bounds of every shape over the motion: its centre in the world plus its half-diagonal
    centres = np.stack([p[:, s["body"]] + R[:, s["body"]] @ np.array(s["p"]) for s in shapes], axis=1)
    radius = np.array([_radius(s) for s in shapes])
    lo, hi = (centres - radius[:, None]).reshape(-1, 3).min(axis=0), (centres + radius[:, None]).reshape(-1, 3).max(axis=0)
    xy = np.concatenate([lo[None, :2], hi[None, :2]] + [np.array(f["corners"]) for f in footholds])
    return {
        "name": plan.name,
        "t": np.round(plan.t[rows], 6).tolist(),
        "bodies": names,
        "shapes": shapes,
        "poses": np.round(poses, DECIMALS).tolist(),
        "footholds": footholds,
        "zmp": np.round(np.column_stack([tr["zmp_x"][rows], tr["zmp_y"][rows]]), DECIMALS).tolist(),
        "com": np.round(np.column_stack([tr["com_x"][rows], tr["com_y"][rows]]), DECIMALS).tolist(),
        "phase": [tr["phase"][k] for k in rows],
        "events": dict(plan.events),
        "extent": [float(xy[:, 0].min()), float(xy[:, 0].max()), float(xy[:, 1].min()), float(xy[:, 1].max()),
                   float(hi[2])],
    }


__all__ = [
    "FPS",
    "body_poses",
    "build_scene",
    "frame_indices",
    "load_plan_robot",
    "quat_to_matrix",
    "sole_rectangle",
    "visual_shapes",
]
