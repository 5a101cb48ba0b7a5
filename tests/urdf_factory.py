"""Random URDF trees for testing the rigid-body algorithms on geometry nothing was tuned for:
rotated joint origins, oblique axes, offset and rotated inertias, a fixed joint and a prismatic one."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _inertial(rng: np.random.Generator) -> str:
    A = rng.normal(size=(3, 3))
    d = np.abs(rng.normal(size=3)) * 0.01 + 0.002
    I = 0.01 * (A @ A.T) * 0.1 + np.diag(d)
    xyz = " ".join(f"{v:.6f}" for v in rng.normal(scale=0.05, size=3))
    rpy = " ".join(f"{v:.6f}" for v in rng.uniform(-1, 1, size=3))
    return (
        f'<inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{rng.uniform(0.2, 2.0):.6f}"/>'
        f'<inertia ixx="{I[0,0]:.8f}" ixy="{I[0,1]:.8f}" ixz="{I[0,2]:.8f}" iyy="{I[1,1]:.8f}" '
        f'iyz="{I[1,2]:.8f}" izz="{I[2,2]:.8f}"/></inertial>'
    )


def random_tree_urdf(path: Path, seed: int = 0) -> Path:
    """Write a 9-joint branching URDF to ``path`` and return it."""
    rng = np.random.default_rng(seed)
    parts = ['<robot name="random_tree">', f'<link name="base">{_inertial(rng)}</link>']
    # (name, parent, type)
    spec = [
        ("a1", "base", "revolute"), ("a2", "a1", "revolute"), ("a3", "a2", "revolute"),
        ("b1", "base", "revolute"), ("b2", "b1", "prismatic"), ("b3", "b2", "revolute"),
        ("c0", "base", "fixed"), ("c1", "c0", "revolute"), ("a4", "a3", "revolute"),
        ("b4", "b3", "revolute"),
    ]
    for name, parent, jtype in spec:
        parts.append(f'<link name="{name}_link">{_inertial(rng)}</link>')
        xyz = " ".join(f"{v:.6f}" for v in rng.normal(scale=0.15, size=3))
        rpy = " ".join(f"{v:.6f}" for v in rng.uniform(-1.5, 1.5, size=3))
        ax = rng.normal(size=3)
        ax /= np.linalg.norm(ax)
        axis = " ".join(f"{v:.9f}" for v in ax)
        par = "base" if parent == "base" else f"{parent}_link"
        parts.append(
            f'<joint name="{name}" type="{jtype}"><parent link="{par}"/><child link="{name}_link"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
            '<limit lower="-3" upper="3" velocity="10" effort="50"/></joint>'
        )
    parts.append("</robot>")
    path.write_text("\n".join(parts))
    return path
