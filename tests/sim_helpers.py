"""A synthetic plan directory for the replay tests: the robot standing still on both feet.

It follows the output contract (plan.json, trajectory.csv, robot.urdf/robot.toml) without solving
anything: a symmetric crouch is its own mirror image, so it is a valid 'cyclic' plan with step
length 0.  The feed-forward torques are the static ones: the base rows of g(q) = S^T tau +
J_l^T w_l + J_r^T w_r fix the two soles' wrenches (minimum norm), the joint rows then give tau.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np

from unigait.io import (
    FORMAT,
    FORMAT_VERSION,
    copy_robot,
    robot_section,
    write_trajectory,
)
from unigait.robot.spec import SIDES
from unigait.sim.mjcf import load_model, sole_site_name

CROUCH = {"hip_pitch": -0.3, "knee": 0.6, "ankle_pitch": -0.3}  # [rad]


def standing_state(robot):
    """(qpos (7 + n,) MuJoCo order, tau (n,) [N m], wrenches {side: (6,)}, com (3,)) of the crouch with
    both soles flat on z = 0 and the robot's CoM over the middle of the feet."""
    q = np.zeros(robot.n)
    for side in SIDES:
        for role, v in CROUCH.items():
            q[robot.index(side, role)] = v
    m = load_model(robot, visuals=False)
    d = mujoco.MjData(m)
    d.qpos[3:7] = [1, 0, 0, 0]
    d.qpos[7:] = q
    mujoco.mj_forward(m, d)
    sites = [m.site(sole_site_name(s)).id for s in SIDES]
    mid = np.mean([d.site_xpos[i] for i in sites], axis=0)
    com = d.subtree_com[1]
    d.qpos[0] -= com[0] - (mid[0] - 0.0)  # CoM above the feet's midpoint
    d.qpos[2] -= mid[2]  # soles on the floor
    mujoco.mj_forward(m, d)
    J = []
    for i in sites:
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, i)
        J.append(np.vstack([jp, jr]))
    g = d.qfrc_bias.copy()  # v = 0: gravity only
    Jb = np.hstack([Jc[:, :6].T for Jc in J])  # (6, 12)
    w = np.linalg.lstsq(Jb, g[:6], rcond=None)[0]
    tau = g[6:] - sum(Jc[:, 6:].T @ w[6 * k:6 * k + 6] for k, Jc in enumerate(J))
    return d.qpos.copy(), tau, {s: w[6 * k:6 * k + 6] for k, s in enumerate(SIDES)}, d.subtree_com[1].copy()


def write_standing_plan(robot, out: Path, duration: float = 0.5, friction: float = 0.6) -> Path:
    """Write the standing plan to ``out`` (created) and return it."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    qpos, tau, w, com = standing_state(robot)
    t = np.arange(round(duration * 1000) + 1) / 1000.0
    N = len(t)
    rep = lambda x: np.tile(np.asarray(x, dtype=float), (N, 1))
    quat_xyzw = np.array([qpos[4], qpos[5], qpos[6], qpos[3]])
    samples = SimpleNamespace(
        t=t, phase=["stand"] * N, base_p=rep(qpos[:3]), base_quat=rep(quat_xyzw), q=rep(qpos[7:]),
        dq=np.zeros((N, robot.n)), ddq=np.zeros((N, robot.n)), tau=rep(tau), zmp=rep(com[:2]), com=rep(com),
        wrench={s: rep(w[s]) for s in SIDES})
    write_trajectory(out / "trajectory.csv", robot.joint_names, samples)
    files = copy_robot(robot, out)
    polygon = {"vertices": [], "A": [], "b": []}
    plan = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "robot": {**robot_section(robot), **files},
        "gait": {"kind": "cyclic", "preset": "test-standing",
                 "parameters": {"step_length": 0.0, "friction": friction}},
        "events": {"start": 0.0, "end": float(t[-1])},
        "phases": [{"name": "stand", "t0": 0.0, "t1": float(t[-1]), "contact": {"left": "flat", "right": "flat"},
                    "anchor": "left", "support_polygon": polygon}],
        "footholds": [],
    }
    (out / "plan.json").write_text(json.dumps(plan, indent=1))
    return out
