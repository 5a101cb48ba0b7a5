"""Figures of a solved plan directory (the paper's Figs. 4-6 and a few diagnostics).

Every curve is drawn from the plan's own files: trajectory.csv (base pose, joints, ZMP, CoM,
wrenches), plan.json (phases, events, footholds, support polygons, sole rectangles) and robot.urdf
(through Pinocchio, with a FreeFlyer root, for forward kinematics and effort limits).  Nothing is
re-planned or smoothed.

Figures are built on the Agg canvas directly (``matplotlib.figure.Figure`` + ``FigureCanvasAgg``),
so importing this module neither selects nor changes pyplot's backend and nothing is ever shown.

    plan = load_plan("out/static")
    fig = joint_angles(plan)
    save_all(plan, "docs/figures", prefix="static_")
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Polygon
from matplotlib.ticker import NullLocator

from unigait.io import PlanFileError, read_plan, read_trajectory

SIDES = ("left", "right")
SIDE_COLOR = {"left": "tab:blue", "right": "tab:red"}
DS_COLOR = "0.86"  # shading of double-support phases
SS_COLOR = "#eef3fa"  # shading of single-support phases
DPI = 110
SIZE = (10.0, 4.0)  # [in]
TORSO_LENGTH = 0.2  # [m] drawn length of the torso line (pelvis upwards along the torso z axis)
EVENT_ORDER = ("toe_off", "swing_apex", "heel_strike", "front_flat", "rear_heel_off", "end")


# ----------------------------------------------------------------------------------------------
# loading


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


# ----------------------------------------------------------------------------------------------
# shared decorations


def _figure(size=SIZE) -> Figure:
    fig = Figure(figsize=size, dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _identity(t):
    return t


def _shade_phases(ax, plan: Plan, label: bool = True, names: bool = True, tmap=_identity) -> None:
    """Every phase as a vertical band (gid ``phase:<name>``): double-support phases grey, single
    support a faint blue, one legend entry each; the phase's name at the foot of the panel.
    ``tmap`` maps a time [s] to the x axis (identity; a share of the step in comparisons)."""
    seen = set()
    for ph in plan.phases:
        x0, x1 = tmap(ph["t0"]), tmap(ph["t1"])
        kind = "double support" if all(ph["contact"][s] != "none" for s in SIDES) else "single support"
        ax.axvspan(x0, x1, color=DS_COLOR if kind == "double support" else SS_COLOR, zorder=0, lw=0,
                   label=kind if (label and kind not in seen) else None, gid=f"phase:{ph['name']}")
        seen.add(kind)
        if names:
            ax.text(0.5 * (x0 + x1), 0.012, ph["name"], transform=ax.get_xaxis_transform(), ha="center",
                    va="bottom", fontsize=6.5, color="0.3", zorder=2, clip_on=True, gid=f"phase_name:{ph['name']}")


def _events(ax, plan: Plan, labels: bool = True, tmap=_identity, style: dict | None = None,
            prefix: str = "event") -> None:
    """Dashed vertical line at every event (gid ``event:<name>``); the name written vertically at
    the top of the panel.  ``tmap`` as in ``_shade_phases``; ``style`` overrides the line style."""
    t_end = tmap(plan.phases[-1]["t1"])
    kw = {"color": "0.35", "ls": "--", "lw": 0.8} | (style or {})
    for name in EVENT_ORDER:
        if name not in plan.events:
            continue
        te = tmap(plan.events[name])
        ax.axvline(te, zorder=1, gid=f"{prefix}:{name}", **kw)
        if labels:
            ha = "right" if te >= t_end - 1e-9 else "left"
            ax.text(te, 0.98, f" {name} ", transform=ax.get_xaxis_transform(), rotation=90,
                    va="top", ha=ha, fontsize=7, color="0.25", clip_on=False)
    ax.set_xlim(tmap(plan.phases[0]["t0"]), t_end)


def _nice_step(span: float) -> float:
    """A 1-2-5 tick step giving about 3 ticks over ``span``."""
    raw = span / 3.0
    mag = 10 ** np.floor(np.log10(raw))
    return float(min((m * mag for m in (1, 2, 5, 10) if m * mag >= raw), default=10 * mag))


def _leg_colors(n):
    return [f"C{i}" for i in range(n)]


# ----------------------------------------------------------------------------------------------
# Fig. 4: stick figure


def _stick_extent(plan: Plan, pad: float = 0.03) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
    """x, y and z ranges [m] of everything a stick figure draws (body, soles, footholds, ground)."""
    kin = plan.kin
    allp = np.concatenate([kin["pelvis"], kin["torso_top"]]
                          + [kin[f"{s}_{k}"] for s in SIDES for k in ("hip_yaw", "hip", "knee", "ankle")]
                          + [kin[f"{s}_corners"].reshape(-1, 3) for s in SIDES])
    fh_xy = np.array([[f["x"], f["y"]] for f in plan.meta["footholds"]]).reshape(-1, 2)
    lims = []
    for c in (0, 1):
        lo, hi = min(allp[:, c].min(), fh_xy[:, c].min()), max(allp[:, c].max(), fh_xy[:, c].max())
        lims.append((lo - pad, hi + pad))
    return lims[0], lims[1], (min(allp[:, 2].min(), 0.0) - pad, allp[:, 2].max() + pad)


def _draw_sticks(plan: Plan, axes, n: int, lims, zlim) -> int:
    """Sagittal (axes[0], x-z) and frontal (axes[1], y-z) stick figures of ``plan`` at n evenly
    spaced instants; returns the number of instants drawn."""
    kin, t = plan.kin, plan.t
    idx = np.unique(np.round(np.linspace(0, len(t) - 1, n)).astype(int))
    views = ((0, "x [m]", "sagittal view (x-z)"), (1, "y [m]", "lateral (frontal) view (y-z)"))
    alphas = np.linspace(0.3, 1.0, len(idx))
    for ax, (c, xlabel, title) in zip(axes, views):
        for a, k in zip(alphas, idx):
            pel, top = kin["pelvis"][k], kin["torso_top"][k]
            ax.plot([pel[c], top[c]], [pel[2], top[2]], color="k", lw=2.2, alpha=a, gid="torso")
            for side in SIDES:
                pts = np.array([pel, kin[f"{side}_hip_yaw"][k], kin[f"{side}_hip"][k], kin[f"{side}_knee"][k],
                                kin[f"{side}_ankle"][k], kin[f"{side}_sole"][k]])
                ax.plot(pts[:, c], pts[:, 2], "-o", color=SIDE_COLOR[side], lw=1.5, ms=2.5, alpha=a,
                        gid=f"leg:{side}")
                cor = kin[f"{side}_corners"][k]
                cor = np.vstack([cor, cor[:1]])
                ax.plot(cor[:, c], cor[:, 2], color=SIDE_COLOR[side], lw=1.2, alpha=a, gid=f"sole:{side}")
        ax.axhline(0.0, color="0.3", lw=1.0, gid="ground")
        for fh in plan.meta["footholds"]:
            p = fh["x"] if c == 0 else fh["y"]
            ax.plot([p], [0.0], marker="^", ms=8, color=SIDE_COLOR[fh["side"]], mec="k", ls="none",
                    zorder=5, gid=f"foothold:{fh['side']}")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("z [m]")
        ax.set_title(title, fontsize=10)
        ax.set_xlim(*lims[c])
        ax.set_ylim(*zlim)
        ax.set_aspect("equal", adjustable="box")
        ax.set_anchor("E" if c == 0 else "W")  # height-limited boxes: keep the two views together
        ax.grid(True, lw=0.3)
    return len(idx)


def _stick_legend(fig, ax) -> None:
    """Legend by proxy lines (the drawn lines carry gids, not labels), at the foot of the figure."""
    ax.plot([], [], color="k", lw=2.2, label="torso")
    ax.plot([], [], "-o", color=SIDE_COLOR["left"], ms=2.5, label="left leg / sole")
    ax.plot([], [], "-o", color=SIDE_COLOR["right"], ms=2.5, label="right leg / sole")
    ax.plot([], [], "^", color="0.6", mec="k", ms=8, label="footholds")
    fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=4, fontsize=8, frameon=False)


def stick_figure(plan: Plan, n: int = 8) -> Figure:
    """Sagittal (x-z) and lateral (y-z) stick figures at n evenly spaced instants (later = darker):
    torso, both legs joint by joint, soles, the ground line and the footholds (paper Figs. 1, 4, 7)."""
    xl, yl, zlim = _stick_extent(plan)
    fig = _figure((10.0, 5.2))
    gs = fig.add_gridspec(1, 2, width_ratios=[xl[1] - xl[0], yl[1] - yl[0]])
    axes = [fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1])]
    drawn = _draw_sticks(plan, axes, n, (xl, yl), zlim)
    _stick_legend(fig, axes[0])
    t = plan.t
    fig.suptitle(f"{plan.name}: stick figure, {drawn} instants over t = "
                 f"{t[0]:.2f}-{t[-1]:.2f} s (later = darker)", fontsize=11)
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig


def compare_stick_figure(a: Plan, b: Plan, n: int = 8) -> Figure:
    """Stick figures of two plans, one row each, on the same scale (paper Fig. 4)."""
    ext = [_stick_extent(p) for p in (a, b)]
    xl, yl, zl = ((min(e[i][0] for e in ext), max(e[i][1] for e in ext)) for i in range(3))
    fig = _figure((10.0, 9.0))
    gs = fig.add_gridspec(2, 2, width_ratios=[xl[1] - xl[0], yl[1] - yl[0]])
    names = plan_labels([a, b])
    for row, plan in enumerate((a, b)):
        axes = [fig.add_subplot(gs[row, 0]), fig.add_subplot(gs[row, 1])]
        _draw_sticks(plan, axes, n, (xl, yl), zl)
        for ax in axes:
            ax.set_title(f"{'AB'[row]}: {ax.get_title()}", fontsize=10)
    _stick_legend(fig, fig.get_axes()[0])
    fig.suptitle(f"stick figures of A = {names[0]} and B = {names[1]}\n{n} instants over each motion "
                 "(later = darker)", fontsize=11)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return fig


# ----------------------------------------------------------------------------------------------
# Fig. 5: joint angles and torques


PLAN_LINESTYLES = ("-", "--")
PLAN_EVENT_STYLE = ({"color": "0.35", "ls": "--", "lw": 0.8}, {"color": "tab:olive", "ls": ":", "lw": 1.2})


def step_share(plan: Plan):
    """Map of a time [s] of ``plan`` to its share of the motion [%] (0 at the start, 100 at the end)."""
    t0, t1 = plan.phases[0]["t0"], plan.phases[-1]["t1"]
    return lambda t: 100.0 * (np.asarray(t, float) - t0) / (t1 - t0)


def plan_labels(plans: list[Plan]) -> list[str]:
    """Display names of plans to compare: their names, made unique with the directory name."""
    names = [p.name for p in plans]
    if len(set(names)) < len(names):
        names = [f"{p.name} ({p.directory.name})" for p in plans]
    return names


def _per_leg(plans: list[Plan], prefix: str, scale: float, ylabel: str, title: str, limits=None) -> Figure:
    """Per-leg panels of one joint quantity.  One plan: against t [s].  Two plans: overlaid against
    the share of each plan's motion [%] (plan A solid, B dashed; A's phases shaded, both's events)."""
    single = len(plans) == 1
    maps = [_identity] * len(plans) if single else [step_share(p) for p in plans]
    names = plan_labels(plans)
    fig = _figure((11.0, 4.4 if limits is None else 5.2) if single else (12.0, 5.6))
    axes = fig.subplots(1, 2, sharey=True)
    for ax, side in zip(axes, SIDES):
        _shade_phases(ax, plans[0], tmap=maps[0])
        for k, (plan, tmap) in enumerate(zip(plans, maps)):
            joints = plan.leg_joints(side)
            for i, (col, n) in enumerate(zip(_leg_colors(len(joints)), joints)):
                ax.plot(tmap(plan.t), scale * plan.traj[f"{prefix}_{n}"], color=col, lw=1.4,
                        ls=PLAN_LINESTYLES[k], label=n if k == 0 else None,
                        gid=f"joint:{n}" if single else f"joint:{k}:{n}")
                if limits is not None and k == 0:
                    for sgn in (1, -1):
                        # dotted, phase-shifted per joint: coinciding limits interleave their colours
                        ax.axhline(sgn * limits[n], color=col, ls=(1.5 * i, (1.5, 7.5)), lw=1.4, gid=f"limit:{n}")
            _events(ax, plan, labels=(k == 0), tmap=tmap, style=PLAN_EVENT_STYLE[k],
                    prefix="event" if k == 0 else f"event{k}")
        role = "stance" if side == plans[0].stance else "swing"
        ax.set_title(f"{side} leg ({role})", fontsize=10)
        ax.set_xlabel("t [s]" if single else "share of the motion [%]")
        ax.grid(True, lw=0.3)
        handles, labels = ax.get_legend_handles_labels()
        if limits is not None:
            handles.append(Line2D([], [], color="0.3", ls=":"))
            labels.append("± effort limit")
        if not single:
            for k, nm in enumerate(names):
                handles.append(Line2D([], [], color="0.2", ls=PLAN_LINESTYLES[k], lw=1.4))
                labels.append(f"{'AB'[k]}: {nm}")
        ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=4, fontsize=7.5,
                  frameon=False)
    if limits is not None:
        # the limits (20-40 N m) dwarf the torques; a symmetric-log axis keeps the torques linear
        # within +-linthresh (most of the height) and still shows every limit line beyond it
        peak = max(float(np.abs(p.traj[f"{prefix}_{n}"]).max()) for p in plans for n in p.joint_names)
        top = max(limits.values())
        if top > 1.5 * peak:
            linthresh = float(np.ceil(peak * 1.15))
            for ax in axes:
                ax.set_yscale("symlog", linthresh=linthresh, linscale=1.6)
                ax.set_ylim(-1.12 * top, 1.12 * top)
                step = _nice_step(linthresh)
                m = int(np.floor(linthresh / step + 1e-9))
                ticks = sorted({*(i * step for i in range(-m, m + 1)),
                                *(sgn * v for v in limits.values() for sgn in (1, -1))})
                ax.set_yticks(ticks)
                ax.set_yticklabels([f"{v:g}" for v in ticks], fontsize=8)
                ax.yaxis.set_minor_locator(NullLocator())
            ylabel = f"{ylabel}\n(linear within ±{linthresh:g}, log beyond)"
    for ax in axes:
        ax.set_ylabel(ylabel)
    axes[1].tick_params(labelleft=True)
    head = plans[0].name if single else " vs ".join(f"{'AB'[k]} {nm}" for k, nm in enumerate(names))
    fig.suptitle(f"{head}: {title}", fontsize=11)
    fig.tight_layout()
    return fig


def joint_angles(plan: Plan) -> Figure:
    """Joint angles [deg] of each leg vs time, phases shaded, events dashed."""
    return _per_leg([plan], "q", np.degrees(1.0), "joint angle [deg]", "joint angles")


def joint_torques(plan: Plan) -> Figure:
    """Joint torques [N m] of each leg vs time with ± URDF effort limits (dotted, joint colour)."""
    return _per_leg([plan], "tau", 1.0, "joint torque [N m]", "joint torques (dotted: ± URDF effort limit)",
                    limits=effort_limits(plan))


def compare_joint_angles(a: Plan, b: Plan) -> Figure:
    """Joint angles [deg] of two plans overlaid against the share of each motion [%] (paper Figs. 8, 11)."""
    return _per_leg([a, b], "q", np.degrees(1.0), "joint angle [deg]", "joint angles")


def compare_joint_torques(a: Plan, b: Plan) -> Figure:
    """Joint torques [N m] of two plans overlaid (paper Fig. 5), with plan A's ± effort limits."""
    return _per_leg([a, b], "tau", 1.0, "joint torque [N m]", "joint torques (dotted: ± URDF effort limit of A)",
                    limits=effort_limits(a))


# ----------------------------------------------------------------------------------------------
# Fig. 6: ZMP and CoG


def _polygon_bounds(plan: Plan, axis: int):
    """Step band of the phase support polygons' vertex min/max along one axis."""
    ts, lo, hi = [], [], []
    for ph in plan.phases:
        v = np.asarray(ph["support_polygon"]["vertices"], float)
        ts += [ph["t0"], ph["t1"]]
        lo += [v[:, axis].min()] * 2
        hi += [v[:, axis].max()] * 2
    return np.array(ts), np.array(lo), np.array(hi)


def _sole_rect(plan: Plan, fh: dict) -> np.ndarray:
    so = plan.meta["robot"]["feet"][fh["side"]]["sole"]
    L, W = so["length"] / 2, so["width"] / 2
    c, s = np.cos(fh["yaw"]), np.sin(fh["yaw"])
    R = np.array([[c, -s], [s, c]])
    return np.array([[-L, -W], [L, -W], [L, W], [-L, W]]) @ R.T + [fh["x"], fh["y"]]


def _zmp_cog(plans: list[Plan]) -> Figure:
    single = len(plans) == 1
    maps = [_identity] if single else [step_share(p) for p in plans]
    names = plan_labels(plans)
    fig = _figure((12.0, 5.6) if single else (12.5, 6.2))
    gs = fig.add_gridspec(2, 2, width_ratios=[1.0, 1.15])
    ax_x = fig.add_subplot(gs[0, 0])
    ax_y = fig.add_subplot(gs[1, 0], sharex=ax_x)
    ax_top = fig.add_subplot(gs[:, 1])

    def gid(what, k):
        return what if single else f"{what}:{k}"

    for ax, axis, c in ((ax_x, 0, "x"), (ax_y, 1, "y")):
        _shade_phases(ax, plans[0], tmap=maps[0], names=(c == "y"))
        for k, (plan, tmap) in enumerate(zip(plans, maps)):
            tr = plan.traj
            ts, lo, hi = _polygon_bounds(plan, axis)
            if k == 0:
                ax.fill_between(tmap(ts), lo, hi, color="tab:green", alpha=0.18, lw=0,
                                label="support polygon bounds (vertex min/max)" + ("" if single else " of A"),
                                gid="polygon_band")
            ax.plot(tmap(ts), lo, color="tab:green", lw=0.8, ls=PLAN_LINESTYLES[k])
            ax.plot(tmap(ts), hi, color="tab:green", lw=0.8, ls=PLAN_LINESTYLES[k])
            sfx = "" if single else f" {'AB'[k]}"
            ax.plot(tmap(plan.t), tr[f"zmp_{c}"], color="tab:purple", lw=1.6, ls=PLAN_LINESTYLES[k],
                    label=f"ZMP{sfx}", gid=gid("zmp", k))
            ax.plot(tmap(plan.t), tr[f"com_{c}"], color="tab:orange", lw=1.6, ls=("--", ":")[k],
                    label=f"CoG (CoM ground projection){sfx}", gid=gid("cog", k))
            _events(ax, plan, labels=(c == "x" and k == 0), tmap=tmap, style=PLAN_EVENT_STYLE[k],
                    prefix="event" if k == 0 else f"event{k}")
        ax.set_xlabel("t [s]" if single else "share of the motion [%]")
        ax.set_ylabel(f"{c} [m]")
        ax.grid(True, lw=0.3)
    ax_x.tick_params(labelbottom=False)
    ax_x.set_xlabel("")  # shares the time axis of the panel below
    ax_y.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=2, fontsize=8, frameon=False)
    # top view
    pts: tuple[list, list] = ([], [])
    for k, plan in enumerate(plans):
        tr = plan.traj
        pts[0].extend([tr["zmp_x"], tr["com_x"]])
        pts[1].extend([tr["zmp_y"], tr["com_y"]])
        for fh in plan.meta["footholds"]:
            r = _sole_rect(plan, fh)
            ax_top.add_patch(Polygon(r, closed=True, fill=False, ec=SIDE_COLOR[fh["side"]], lw=1.3,
                                     ls=PLAN_LINESTYLES[k], gid=gid(f"footprint:{fh['side']}", k)))
            ax_top.plot([fh["x"]], [fh["y"]], "+", color=SIDE_COLOR[fh["side"]], ms=7)
            pts[0].append(r[:, 0])
            pts[1].append(r[:, 1])
        if k == 0:
            for ph in plan.phases:
                v = np.asarray(ph["support_polygon"]["vertices"], float)
                ax_top.add_patch(Polygon(v, closed=True, fill=False, ec="tab:green", lw=0.6, ls=(0, (3, 2)),
                                         alpha=0.8))
            v = np.asarray(plan.phases[0]["support_polygon"]["vertices"], float)
            ax_top.add_patch(Polygon(v, closed=True, fill=True, fc="tab:green", alpha=0.15, ec="none",
                                     label="single-support polygon (dashed: all phases)" + ("" if single else " of A")))
        sfx = "" if single else f" {'AB'[k]}"
        ax_top.plot(tr["zmp_x"], tr["zmp_y"], color="tab:purple", lw=1.6, ls=PLAN_LINESTYLES[k],
                    label=f"ZMP{sfx}", gid=gid("zmp", k))
        ax_top.plot(tr["com_x"], tr["com_y"], color="tab:orange", lw=1.6, ls=("--", ":")[k],
                    label=f"CoG{sfx}", gid=gid("cog", k))
        ax_top.plot(tr["zmp_x"][0], tr["zmp_y"][0], "o", color="tab:purple", ms=4)
        ax_top.plot(tr["com_x"][0], tr["com_y"][0], "o", color="tab:orange", ms=4)
    for side in SIDES:
        n = sum(fh["side"] == side for fh in plans[0].meta["footholds"])
        ax_top.plot([], [], color=SIDE_COLOR[side], label=f"{side} footprint{'s' if n > 1 else ''}")
    xs, ys = np.concatenate(pts[0]), np.concatenate(pts[1])
    pad = 0.02
    ax_top.set_xlim(xs.min() - pad, xs.max() + pad)
    ax_top.set_ylim(ys.min() - pad, ys.max() + pad)
    ax_top.set_aspect("equal", adjustable="box")
    ax_top.set_xlabel("x [m]")
    ax_top.set_ylabel("y [m]")
    ax_top.set_title("top view: footprints, ZMP path, CoG projection (dots: start)", fontsize=10)
    ax_top.grid(True, lw=0.3)
    ax_top.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, fontsize=8, frameon=False)
    ax_x.set_title("ZMP and CoG vs time" if single else "ZMP and CoG vs share of the motion", fontsize=10)
    head = plans[0].name if single else " vs ".join(f"{'AB'[k]} {nm}" for k, nm in enumerate(names))
    fig.suptitle(f"{head}: ZMP and CoG" + ("" if single else " (A solid, B dashed)"), fontsize=11)
    fig.tight_layout()
    return fig


def zmp_cog(plan: Plan) -> Figure:
    """ZMP and CoG (CoM ground projection): x(t), y(t) [m] with the support-polygon bounds, and a
    top view of the footprints with the ZMP path and the CoG projection (paper Figs. 6, 10, 12)."""
    return _zmp_cog([plan])


def compare_zmp_cog(a: Plan, b: Plan) -> Figure:
    """ZMP and CoG of two plans overlaid: x, y [m] against the share of each motion, and the top
    view with both plans' footprints and paths (paper Fig. 6)."""
    return _zmp_cog([a, b])


# ----------------------------------------------------------------------------------------------
# swing foot and contact forces


def swing_foot(plan: Plan) -> Figure:
    """Swing sole-centre and ankle height vs forward position, and heights vs time."""
    kin, t, sw = plan.kin, plan.t, plan.swing
    sole, ankle, cor = kin[f"{sw}_sole"], kin[f"{sw}_ankle"], kin[f"{sw}_corners"]
    fig = _figure((11.0, 4.6))
    gs = fig.add_gridspec(1, 2, width_ratios=[1.25, 1.0])
    ax, ax_t = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1])
    ax.plot(sole[:, 0], sole[:, 2], color=SIDE_COLOR[sw], lw=1.8, label=f"{sw} sole centre", gid="sole")
    ax.plot(ankle[:, 0], ankle[:, 2], color="k", lw=1.4, ls="--", label=f"{sw} ankle", gid="ankle")
    for name, mk in (("swing_apex", "^"), ("heel_strike", "v"), ("front_flat", "s")):
        if name in plan.events:
            k = int(np.argmin(np.abs(t - plan.events[name])))
            ax.plot(sole[k, 0], sole[k, 2], mk, color="0.2", ms=6, ls="none", label=name)
    ax.axhline(0.0, color="0.3", lw=1.0)
    ax.set_xlabel("forward position x [m]")
    ax.set_ylabel("height z [m]")
    ax.set_title("swing foot path (side view)", fontsize=10)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, frameon=False)
    _shade_phases(ax_t, plan)
    ax_t.plot(t, sole[:, 2], color=SIDE_COLOR[sw], lw=1.8, label="sole centre", gid="sole_t")
    ax_t.plot(t, ankle[:, 2], color="k", lw=1.4, ls="--", label="ankle", gid="ankle_t")
    ax_t.plot(t, cor[:, :, 2].min(axis=1), color="tab:green", lw=1.0, label="lowest sole corner",
              gid="corner_t")
    ax_t.axhline(0.0, color="0.3", lw=1.0)
    _events(ax_t, plan)
    ax_t.set_xlabel("t [s]")
    ax_t.set_ylabel("height z [m]")
    ax_t.set_title("swing foot heights vs time", fontsize=10)
    ax_t.grid(True, lw=0.3)
    ax_t.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    fig.suptitle(f"{plan.name}: swing foot ({sw})", fontsize=11)
    fig.tight_layout()
    return fig


def contact_forces(plan: Plan) -> Figure:
    """Contact forces of both feet vs time, phases shaded: normal force f_z [N] with the sum and
    m g (top), and the tangential force |f_t| = sqrt(f_x^2 + f_y^2) [N] with the friction bound
    mu f_z of the plan's friction coefficient (bottom)."""
    tr, t = plan.traj, plan.t
    fig = _figure((10.0, 6.4))
    ax, ax_t = fig.subplots(2, 1, sharex=True)
    _shade_phases(ax, plan)
    for side in SIDES:
        ax.plot(t, tr[f"{side}_fz"], color=SIDE_COLOR[side], lw=1.6, label=f"{side} f_z", gid=f"fz:{side}")
    ax.plot(t, tr["left_fz"] + tr["right_fz"], color="k", lw=1.0, ls="-.", label="sum", gid="fz:sum")
    mg = plan.meta["robot"].get("total_mass", float(pin.computeTotalMass(plan.model))) * 9.81
    ax.axhline(mg, color="0.4", ls=":", lw=1.0, label=f"m g = {mg:.0f} N")
    ax.axhline(0.0, color="0.3", lw=0.8)
    _events(ax, plan)
    ax.set_ylabel("normal force f_z [N]")
    ax.grid(True, lw=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    ax.set_title("normal forces", fontsize=10)
    ax.tick_params(labelbottom=False)
    mu = plan.meta.get("gait", {}).get("parameters", {}).get("friction")
    _shade_phases(ax_t, plan, names=False)
    for side in SIDES:
        ft = np.hypot(tr[f"{side}_fx"], tr[f"{side}_fy"])
        ax_t.plot(t, ft, color=SIDE_COLOR[side], lw=1.6, label=f"{side} |f_t|", gid=f"ft:{side}")
        if mu is not None:
            ax_t.plot(t, mu * tr[f"{side}_fz"], color=SIDE_COLOR[side], lw=1.0, ls=":",
                      label=f"{side} \u03bc f_z (\u03bc = {mu:g})", gid=f"friction:{side}")
    ax_t.axhline(0.0, color="0.3", lw=0.8)
    _events(ax_t, plan, labels=False)
    ax_t.set_xlabel("t [s]")
    ax_t.set_ylabel("tangential force |f_t| [N]")
    ax_t.grid(True, lw=0.3)
    ax_t.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    ax_t.set_title("tangential forces and friction bound", fontsize=10)
    fig.suptitle(f"{plan.name}: contact forces (world axes)", fontsize=11)
    fig.tight_layout()
    return fig


# ----------------------------------------------------------------------------------------------

FIGURES = {
    "stick_figure": stick_figure,
    "joint_angles": joint_angles,
    "joint_torques": joint_torques,
    "zmp_cog": zmp_cog,
    "swing_foot": swing_foot,
    "contact_forces": contact_forces,
}


#: Figures overlaying two plans (``unigait report DIR_A DIR_B``).
COMPARE = {
    "compare_stick_figure": compare_stick_figure,
    "compare_joint_angles": compare_joint_angles,
    "compare_joint_torques": compare_joint_torques,
    "compare_zmp_cog": compare_zmp_cog,
}


def save_all(plan: Plan, outdir, prefix: str = "") -> list[Path]:
    """Every figure as outdir/<prefix><name>.png (dpi 110, tight); returns the paths."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fn in FIGURES.items():
        fig = fn(plan)
        path = outdir / f"{prefix}{name}.png"
        fig.savefig(path, dpi=DPI, bbox_inches="tight")
        paths.append(path)
    return paths


__all__ = [
    "COMPARE",
    "FIGURES",
    "Plan",
    "check_trajectory",
    "compare_joint_angles",
    "compare_joint_torques",
    "compare_stick_figure",
    "compare_zmp_cog",
    "configurations",
    "contact_forces",
    "effort_limits",
    "joint_angles",
    "joint_torques",
    "load_plan",
    "plan_labels",
    "save_all",
    "step_share",
    "stick_figure",
    "swing_foot",
    "torso_pitch",
    "zmp_cog",
]
