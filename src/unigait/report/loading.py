"""A solved plan directory loaded for the figures and the report.

``load_plan(DIR)`` reads plan.json, trajectory.csv (checked to be complete) and robot.urdf (a
Pinocchio model with a free-flyer root) and returns a ``Plan``: the metadata, the trajectory's
columns and, on first use, the forward kinematics of every sample (``Plan.kin``).  Nothing is
re-planned or smoothed.

    plan = load_plan("out/walk")
    plan.swing_sides        # ['right', 'left']: the feet that swing at some point
    plan.kin["left_sole"]   # (N, 3) [m] left sole centre in the world, every sample
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from unigait.io import PlanFileError, read_plan, read_trajectory

SIDES = ("left", "right")
TORSO_LENGTH = 0.2  # [m] drawn length of the torso line (pelvis upwards along the torso z axis)


@dataclass
class Plan:
    """A loaded plan directory: plan.json, the trajectory columns and a Pinocchio model."""

    directory: Path
    meta: dict  # plan.json
    traj: dict  # column name -> np.ndarray ('phase' -> list[str])
    model: pin.Model
    name: str = ""
    _kin: dict | None = field(default=None, repr=False)

    # convenience views --------------------------------------------------------------------
    @property
    def t(self) -> np.ndarray:
        return self.traj["t"]

    @property
    def joint_names(self) -> list[str]:
        return list(self.meta["robot"]["joint_names"])

    @property
    def phases(self) -> list[dict]:
        return self.meta["phases"]

    @property
    def events(self) -> dict[str, float]:
        return self.meta["events"]

    @property
    def stance(self) -> str:
        return self.meta.get("stance", "left")

    @property
    def swing(self) -> str:
        return self.meta.get("swing", "right")

    @property
    def kind(self) -> str:
        """Gait kind of plan.json ('cyclic', 'walk', 'start', 'stop', 'kick'; '' if not given)."""
        return str(self.meta.get("gait", {}).get("kind", ""))

    @property
    def parameters(self) -> dict:
        """plan.json's gait parameters (SI units, see ``unigait.gait.params``); {} if none."""
        return self.meta.get("gait", {}).get("parameters", {}) or {}

    @property
    def swing_sides(self) -> list[str]:
        """The feet that leave the ground in some phase, in the order they first swing."""
        out: list[str] = []
        for ph in self.phases:
            out += [s for s in SIDES if ph["contact"][s] == "none" and s not in out]
        return out

    def role(self, side: str) -> str:
        """'stance' or 'swing' ('kicking' in a kick) when only one foot swings; '' when both do."""
        sw = self.swing_sides
        if len(sw) != 1:
            return ""
        if side in sw:
            return "kicking" if self.kind == "kick" else "swing"
        return "stance"

    @property
    def pieces(self) -> list[tuple[str, float, float]]:
        """(name, t0, t1) [s] of the pieces of a step sequence (phase names 'piece.phase'), in
        order; [] when the phases carry no piece prefix (a cyclic step, a kick)."""
        out: list[list] = []
        for ph in self.phases:
            if "." not in ph["name"]:
                return []
            name = ph["name"].split(".", 1)[0]
            if out and out[-1][0] == name:
                out[-1][2] = ph["t1"]
            else:
                out.append([name, ph["t0"], ph["t1"]])
        return [tuple(x) for x in out] if len(out) > 1 else []

    @property
    def obstacle(self) -> dict | None:
        """The box the plan steps over: x0, x1 [m] along x, height [m] and, if known, y0, y1 [m]
        and lane; from plan.json's ``obstacle`` (or ``gait.obstacle``), else from the gait
        parameters obstacle_x/_height/_depth; None without a box."""
        box = self.meta.get("obstacle") or self.meta.get("gait", {}).get("obstacle")
        if box:
            return dict(box)
        p = self.parameters
        h, d = p.get("obstacle_height", 0.0) or 0.0, p.get("obstacle_depth", 0.0) or 0.0
        if h > 0 and d > 0:
            return {"x0": p.get("obstacle_x", 0.0), "x1": p.get("obstacle_x", 0.0) + d, "height": h}
        return None

    @property
    def ball(self) -> dict | None:
        """plan.json's ``ball``: position [x, y, z] [m] in the world, foot_point (text); or None."""
        return self.meta.get("ball")

    def leg_joints(self, side: str) -> list[str]:
        return list(self.meta["robot"]["feet"][side]["joints"])

    def phase_of(self, k: int) -> dict:
        """The phase record of sample k (by the CSV's phase label)."""
        name = self.traj["phase"][k]
        for ph in self.phases:
            if ph["name"] == name:
                return ph
        raise KeyError(name)

    @property
    def kin(self) -> dict:
        """Forward kinematics of every sample (computed once)."""
        if self._kin is None:
            self._kin = _kinematics(self)
        return self._kin


#: plan.json keys the figures and the report read.
REQUIRED_KEYS = ("robot", "events", "phases", "footholds")


def check_trajectory(path: Path, meta: dict, traj: dict) -> None:
    """PlanFileError naming ``path`` unless its times increase strictly and span the plan's phases
    (first row at the first phase's t0, last row at the last phase's t1, within 1 us) and every
    number is finite.  Catches a file cut at a row boundary, which the CSV reader cannot see."""
    t = traj["t"]
    t0, t1 = meta["phases"][0]["t0"], meta["phases"][-1]["t1"]
    if len(t) < 2 or np.any(np.diff(t) <= 0):
        raise PlanFileError(f"{path}: times do not increase from row to row")
    if abs(t[0] - t0) > 1e-6:
        raise PlanFileError(f"{path}: starts at t = {t[0]:.6f} s, but the plan starts at {t0:.6f} s")
    if abs(t[-1] - t1) > 1e-6:
        raise PlanFileError(f"{path}: ends at t = {t[-1]:.6f} s, but the plan runs to {t1:.6f} s (truncated?)")
    for c, v in traj.items():
        if c != "phase" and not np.all(np.isfinite(v)):
            raise PlanFileError(f"{path}: column {c!r} holds a value that is not finite")
    known = {ph["name"] for ph in meta["phases"]}
    bad = sorted(set(traj["phase"]) - known)
    if bad:
        raise PlanFileError(f"{path}: phase label(s) {', '.join(bad)} are not phases of plan.json")


def load_plan(directory: str | Path, name: str | None = None) -> Plan:
    """Read a plan directory: plan.json, trajectory.csv (checked to be complete, see
    ``check_trajectory``) and robot.urdf (a Pinocchio model with a free-flyer root).

    Raises PlanFileError naming the file that is missing, truncated or not unigait's."""
    directory = Path(directory)
    meta = read_plan(directory)
    missing = [k for k in REQUIRED_KEYS if k not in meta]
    if not missing and "joint_names" not in meta["robot"]:
        missing = ["robot.joint_names"]
    if missing or not meta["phases"]:
        raise PlanFileError(f"{directory / 'plan.json'}: incomplete plan (no {', '.join(missing) or 'phases'})")
    csv_path = directory / "trajectory.csv"
    traj = read_trajectory(csv_path, meta["robot"]["joint_names"])
    check_trajectory(csv_path, meta, traj)
    urdf = directory / "robot.urdf"
    if not urdf.is_file():
        raise PlanFileError(f"{urdf}: robot URDF missing (a plan directory carries its robot)")
    try:
        model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    except (ValueError, RuntimeError) as exc:
        raise PlanFileError(f"{urdf}: not a URDF Pinocchio can read ({exc})") from None
    if name is None:
        name = meta.get("gait", {}).get("preset") or directory.name
    return Plan(directory=directory, meta=meta, traj=traj, model=model, name=str(name))


def effort_limits(plan: Plan) -> dict[str, float]:
    """URDF effort limit [N m] of every joint, from the Pinocchio model."""
    m = plan.model
    out = {}
    for n in plan.joint_names:
        j = m.joints[m.getJointId(n)]
        out[n] = float(m.effortLimit[j.idx_v])
    return out


def configurations(plan: Plan) -> np.ndarray:
    """(N, nq) Pinocchio configurations of every sample (base pose, then joints by name)."""
    m, tr = plan.model, plan.traj
    N = len(tr["t"])
    Q = np.zeros((N, m.nq))
    Q[:, :3] = np.column_stack([tr["base_x"], tr["base_y"], tr["base_z"]])
    quat = np.column_stack([tr["base_qx"], tr["base_qy"], tr["base_qz"], tr["base_qw"]])
    Q[:, 3:7] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    for n in plan.joint_names:
        Q[:, m.joints[m.getJointId(n)].idx_q] = tr[f"q_{n}"]
    return Q


def _kinematics(plan: Plan) -> dict:
    """World positions per sample: pelvis, torso top, and per side the chain points
    (hip-yaw joint, hip centre, knee, ankle, sole centre) and the 4 sole corners."""
    m = plan.model
    d = m.createData()
    Q = configurations(plan)
    N = len(Q)
    feet = plan.meta["robot"]["feet"]
    fid = {}
    for side in SIDES:
        legj = feet[side]["joints"]
        fid[side] = {
            "hip_yaw": m.getFrameId(legj[0], pin.FrameType.JOINT),
            "hip": m.getFrameId(legj[2], pin.FrameType.JOINT),
            "knee": m.getFrameId(legj[3], pin.FrameType.JOINT),
            "ankle": m.getFrameId(legj[4], pin.FrameType.JOINT),
            "foot": m.getFrameId(feet[side]["link"], pin.FrameType.BODY),
        }
    base_fid = next(i for i, f in enumerate(m.frames) if f.parentJoint == 1 and f.type == pin.FrameType.BODY)
    sole = {}
    for side in SIDES:
        so = feet[side]["sole"]
        c, R = np.array(so["center"], float), np.array(so["R"], float)
        L, W = so["length"] / 2, so["width"] / 2
        corners = np.array([[-L, -W, 0], [L, -W, 0], [L, W, 0], [-L, W, 0]])  # heel_r toe_r toe_l heel_l
        sole[side] = (c, c + corners @ R.T)
    out = {"pelvis": np.zeros((N, 3)), "torso_top": np.zeros((N, 3)), "torso_pitch": np.zeros(N),
           "torso_roll": np.zeros(N), "torso_yaw": np.zeros(N)}
    for side in SIDES:
        for key in ("hip_yaw", "hip", "knee", "ankle", "sole"):
            out[f"{side}_{key}"] = np.zeros((N, 3))
        out[f"{side}_corners"] = np.zeros((N, 4, 3))
    for k in range(N):
        pin.framesForwardKinematics(m, d, Q[k])
        Mb = d.oMf[base_fid]
        out["pelvis"][k] = Mb.translation
        out["torso_top"][k] = Mb.translation + Mb.rotation[:, 2] * TORSO_LENGTH
        out["torso_roll"][k], out["torso_pitch"][k], out["torso_yaw"][k] = pin.rpy.matrixToRpy(Mb.rotation)
        for side in SIDES:
            for key in ("hip_yaw", "hip", "knee", "ankle"):
                out[f"{side}_{key}"][k] = d.oMf[fid[side][key]].translation
            Mf = d.oMf[fid[side]["foot"]]
            c, corners = sole[side]
            out[f"{side}_sole"][k] = Mf.act(c)
            out[f"{side}_corners"][k] = corners @ Mf.rotation.T + Mf.translation
    return out


def torso_pitch(plan: Plan) -> np.ndarray:
    """Torso pitch [rad] (Z-Y-X Euler, positive = leaning forward) from the base quaternion."""
    return plan.kin["torso_pitch"]


def is_double_support(phase: dict) -> bool:
    """True when both feet touch the ground in ``phase`` (a plan.json phase record)."""
    return all(phase["contact"][s] != "none" for s in SIDES)


def double_support_intervals(plan: Plan) -> list[list[dict]]:
    """Maximal runs of consecutive double-support phases (each a list of phase records)."""
    runs: list[list[dict]] = []
    prev_ds = False
    for ph in plan.phases:
        ds = is_double_support(ph)
        if ds and prev_ds:
            runs[-1].append(ph)
        elif ds:
            runs.append([ph])
        prev_ds = ds
    return runs


def swing_intervals(plan: Plan, side: str) -> list[tuple[int, int]]:
    """[k0, k1] sample index ranges (inclusive) over which ``side`` is off the ground: from the
    last sample before its lift to the first sample at its touchdown."""
    t, out = plan.t, []
    for ph in plan.phases:
        if ph["contact"][side] != "none":
            continue
        k0 = int(np.searchsorted(t, ph["t0"] - 1e-9))
        k1 = min(int(np.searchsorted(t, ph["t1"] - 1e-9)), len(t) - 1)
        if out and k0 <= out[-1][1]:
            out[-1] = (out[-1][0], k1)
        else:
            out.append((k0, k1))
    return out


def edge_midpoint(plan: Plan, side: str, edge: str) -> np.ndarray:
    """(N, 3) [m] world position of the midpoint of a sole's ``edge`` ('toe' or 'heel')."""
    cor = plan.kin[f"{side}_corners"]  # heel_r, toe_r, toe_l, heel_l
    return 0.5 * (cor[:, 1] + cor[:, 2]) if edge == "toe" else 0.5 * (cor[:, 0] + cor[:, 3])


def velocity(plan: Plan, p: np.ndarray) -> np.ndarray:
    """(N, 3) [m/s] time derivative of positions p (N, 3) [m] sampled at plan.t (second-order
    finite differences on the plan's own, possibly uneven, sample times)."""
    return np.gradient(p, plan.t, axis=0)
