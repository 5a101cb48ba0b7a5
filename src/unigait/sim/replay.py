"""Replay a plan directory in MuJoCo and measure whether the robot really walks.

The robot (``unigait.sim.mjcf``) starts in the plan's first state: base pose and joint angles from
trajectory.csv, joint velocities from the file, and the base twist that keeps the first phase's
anchor sole at rest (the csv holds the base pose only; the anchor's six velocity constraints fix
the six base velocities, as in the verifier).  Every joint is then driven by

    tau = clip(tau_plan + kp (q_plan - q) + kd (dq_plan - dq), -effort, effort)

with the plan sampled (linearly interpolated) at every integration step.  The gains are the robot's,
the same for every gait, and the step is the one their damping needs on the plan's postures
(``unigait.sim.control``: 0.25 ms for kid13).

A cyclic plan covers one step; step c (c = 0, 1, ...) of the replay is the plan mirrored c times:
joint vectors through ``Robot.mirror_q``, legs swapped, and the world reflected in its xz-plane and
shifted c step lengths forward (p -> (x + c L, (-1)^c y, z); quaternion (w, x, y, z) -> (w, -x, y,
-z) per mirror), which is exactly how the plan's end maps to its start.  A walk or a kick runs
once and then holds its last posture for 2 s.

Measured (at 1 kHz; lengths in m, angles in rad, torques in N m, times in s from the start):

* stayed up: the torso (base) never more than ``max_drop`` below its planned height and never
  tilted more than ``max_tilt`` from vertical; else the time and what happened (the run stops);
* distance walked (base x) against planned, lateral and heading drift at the end;
* foot slip: for every interval in which a foot should be flat, the largest horizontal motion of
  its sole centre from where it was when the interval began; and where it stands against the plan;
* joint tracking error q - q_plan (peak and RMS, per joint), peak torque against the limits;
* the ZMP of MuJoCo's sole contact forces (when they carry at least 10 % of the weight) against the
  plan's zmp_x, zmp_y, raw (sample by sample, split into single and double support) and through a
  10 ms moving average (the stiff soles chatter at the millisecond scale in double support);
* the swing soles against the floor: the plan's clearance (lowest corner) and the floor's force on
  planned swing soles (``swing``); how the replay ended (``final``); for a kick, the kicking toe at
  the planned instant against the ball (``kick``) -- see ``unigait.sim.measures``;
* first-occurrence events that explain a failure: torque saturation, slip, a planned contact that
  is missing, a swing foot hitting the floor, large tracking error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from unigait.constants import GRAVITY
from unigait.errors import UnigaitError
from unigait.io import PlanFileError, read_plan, read_trajectory
from unigait.robot import Robot, load_robot
from unigait.robot.spec import SIDES
from unigait.sim.control import DAMPING_STEP, damping_rate, default_gains, stable_timestep
from unigait.sim.measures import SWING_TOUCH_LOAD, ZMP_MIN_LOAD, build_report, format_report, write_json_atomic
from unigait.sim.mjcf import load_model, sole_geom_name, sole_site_name

HOLD_S = 2.0  # [s] a non-cyclic gait holds its final posture this long
MAX_DROP = 0.10  # [m] torso below its planned height: fallen
MAX_TILT = 0.5  # [rad] torso tilt from vertical: fallen (about 29 deg)
TRACK_EVENT = 0.1  # [rad] tracking error reported as an event


class SimulationError(UnigaitError):
    """A plan that cannot be replayed (e.g. an unknown gait kind or inconsistent files)."""


@dataclass(frozen=True)
class PlanData:
    """A plan directory's motion.  N rows, n joints (``robot.joint_names`` order).

    t (N,) [s]; base_p (N, 3) [m]; base_quat (N, 4) (w, x, y, z); q, dq, ddq, tau (N, n) [rad,
    rad/s, rad/s^2, N m]; zmp (N, 2) [m]; contact (N, 2) of 'none'/'flat'/'heel'/'toe' for
    (left, right); anchor: the first phase's anchor foot; kind: gait kind; step [m]: forward shift
    per cycle (cyclic only); friction [-]; kick (kick only): {side, ball (3,) [m], t_ball [s],
    speed [m/s]}: the kicking foot's toe-edge midpoint is planned at the ball's x with that x speed
    at t_ball."""

    directory: Path
    robot: Robot
    kind: str
    t: np.ndarray
    base_p: np.ndarray
    base_quat: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    zmp: np.ndarray
    contact: np.ndarray
    anchor: str
    step: float
    friction: float
    kick: dict | None = None

    @property
    def period(self) -> float:
        return float(self.t[-1] - self.t[0])


def load_plan_data(directory: str | Path) -> PlanData:
    """Read plan.json, trajectory.csv and the plan's own robot.  PlanFileError names a bad file."""
    directory = Path(directory)
    plan = read_plan(directory)
    spec = directory / "robot.toml"
    if not spec.is_file():
        raise PlanFileError(f"{spec}: robot spec missing (a plan directory holds its robot)")
    robot = load_robot(spec)
    try:
        names = list(plan["robot"]["joint_names"])
        kind = plan["gait"]["kind"]
        params = plan["gait"]["parameters"]
        phases = plan["phases"]
    except (KeyError, TypeError) as exc:
        raise PlanFileError(f"{directory / 'plan.json'}: missing entry {exc}") from None
    if names != list(robot.joint_names):
        raise PlanFileError(f"{directory / 'plan.json'}: joint names {names} differ from {spec}'s "
                            f"{list(robot.joint_names)}")
    tr = read_trajectory(directory / "trajectory.csv", names)
    t = tr["t"]
    if len(t) < 2 or np.any(np.diff(t) <= 0):
        raise PlanFileError(f"{directory / 'trajectory.csv'}: times must increase (at least two rows)")
    by_name = {ph["name"]: ph for ph in phases}
    unknown = sorted(set(tr["phase"]) - set(by_name))
    if unknown:
        raise PlanFileError(f"{directory / 'trajectory.csv'}: phases {unknown} are not in plan.json")
    contact = np.array([[by_name[p]["contact"][s] for s in SIDES] for p in tr["phase"]])
    quat = np.column_stack([tr["base_qw"], tr["base_qx"], tr["base_qy"], tr["base_qz"]])
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    cols = lambda p: np.column_stack([tr[f"{p}_{n}"] for n in names])
    step = 0.0
    if kind == "cyclic":
        if "step_length" not in params:
            raise PlanFileError(f"{directory / 'plan.json'}: a cyclic plan needs gait.parameters.step_length")
        step = float(params["step_length"])
    elif kind not in ("walk", "kick", "start", "stop"):
        raise SimulationError(f"{directory / 'plan.json'}: gait kind {kind!r} is not one the replay knows "
                              "(cyclic, walk, kick, start, stop)")
    friction = float(params.get("friction", 0.6))
    kick = None
    if kind == "kick":
        try:
            kick = {"side": plan["swing"], "ball": [float(v) for v in plan["ball"]["position"]],
                    "t_ball": float(plan["events"]["t4_ball"]) - float(t[0]), "speed": float(params["kick_speed"])}
        except (KeyError, TypeError, ValueError) as exc:
            raise PlanFileError(f"{directory / 'plan.json'}: a kick plan needs swing, ball.position, "
                                f"events.t4_ball and gait.parameters.kick_speed ({exc!r})") from None
    return PlanData(directory, robot, kind, t - t[0], np.column_stack([tr["base_x"], tr["base_y"], tr["base_z"]]),
                    quat, cols("q"), cols("dq"), cols("ddq"), cols("tau"),
                    np.column_stack([tr["zmp_x"], tr["zmp_y"]]), contact, phases[0]["anchor"], step, friction, kick)


@dataclass
class Reference:
    """The plan on the simulation grid.  K rows at times t (K,) [s]; arrays as in PlanData, with
    the cycles stitched (mirrored, shifted) and ``contact`` per world side."""

    t: np.ndarray
    base_p: np.ndarray
    base_quat: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    zmp: np.ndarray
    contact: np.ndarray
    cycle: np.ndarray
    extra: dict = field(default_factory=dict)


def _interp(t_plan: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t, t_plan, x[:, j]) for j in range(x.shape[1])])


def reference(plan: PlanData, cycles: int, dt: float) -> Reference:
    """The planned motion at times k dt over the whole replay (see the module docstring)."""
    T = plan.period
    if plan.kind == "cyclic":
        total = cycles * T
    else:
        total = T + HOLD_S
    t = np.arange(round(total / dt) + 1) * dt
    if plan.kind == "cyclic":
        c = np.minimum(np.floor(t / T + 1e-9).astype(int), cycles - 1)
        tau_ = np.clip(t - c * T, 0.0, T)
    else:
        c = np.zeros(len(t), dtype=int)
        tau_ = np.minimum(t, T)
    hold = t > T + 1e-9 if plan.kind != "cyclic" else np.zeros(len(t), dtype=bool)
    P = _interp(plan.t, plan.base_p, tau_)
    Qb = _interp(plan.t, plan.base_quat, tau_)
    Qb /= np.linalg.norm(Qb, axis=1, keepdims=True)
    q, dq, tq = (_interp(plan.t, x, tau_) for x in (plan.q, plan.dq, plan.tau))
    zmp = _interp(plan.t, plan.zmp, tau_)
    idx = np.clip(np.searchsorted(plan.t, tau_, side="right") - 1, 0, len(plan.t) - 1)
    contact = plan.contact[idx].copy()
    dq[hold] = 0.0
    odd = c % 2 == 1
    r = plan.robot
    q[odd], dq[odd], tq[odd] = r.mirror_q(q[odd]), r.mirror_q(dq[odd]), r.mirror_q(tq[odd])
    P[:, 0] += c * plan.step
    P[odd, 1] *= -1
    zmp[:, 0] += c * plan.step
    zmp[odd, 1] *= -1
    Qb[odd] *= np.array([1.0, -1.0, 1.0, -1.0])
    contact[odd] = contact[odd][:, ::-1]
    return Reference(t, P, Qb, q, dq, tq, zmp, contact, c)


def _initial_base_velocity(m, d, anchor_site: int) -> np.ndarray:
    """Base qvel (6,) (v_world, omega_body) that keeps the anchor sole site at rest, given d.qpos
    and the joint part of d.qvel."""
    import mujoco

    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jp, jr, anchor_site)
    J = np.vstack([jp, jr])
    return -np.linalg.solve(J[:, :6], J[:, 6:] @ d.qvel[6:])


def _lowest_corner(m, d, gid: int) -> float:
    """Height [m] of the lowest corner of box geom ``gid``."""
    R = d.geom_xmat[gid].reshape(3, 3)
    return float(d.geom_xpos[gid][2] - np.abs(R[2]) @ m.geom_size[gid])


def _tilt(xmat: np.ndarray) -> float:
    return float(math.acos(max(-1.0, min(1.0, xmat[8]))))


def simulate(plan_dir: str | Path, cycles: int = 10, *, gain_scale: float = 1.0, torque_scale: float = 1.0,
             max_drop: float = MAX_DROP, max_tilt: float = MAX_TILT, video: bool = False,
             write: bool = True, fps: float = 25.0, verbose: bool = True) -> dict:
    """Replay the plan in ``plan_dir`` in MuJoCo; return the report (and write DIR/sim.json).

    cycles: steps of a cyclic plan (>= 1).  gain_scale, torque_scale: multiply the PD gains and the
    feed-forward torques (1 = as designed; 0 makes the replay deliberately infeasible).  max_drop
    [m], max_tilt [rad]: fall bounds.  video: also render DIR/sim.gif and DIR/sim_strip.png.
    write: write DIR/sim.json (atomically).  The report's keys are described in the module
    docstring; ``report["stayed_up"]`` is False when the robot fell."""
    if video:
        from unigait.sim.render import select_backend

        select_backend()
    import mujoco

    if cycles < 1:
        raise SimulationError(f"cycles must be at least 1, got {cycles}")
    plan = load_plan_data(plan_dir)
    robot = plan.robot
    kp0, kd0 = default_gains(robot)
    kp, kd = kp0 * gain_scale, kd0 * gain_scale
    postures = plan.q[::10] if plan.kind != "cyclic" else np.vstack([plan.q[::10], robot.mirror_q(plan.q[::10])])
    rate = damping_rate(robot, kd, np.vstack([postures, plan.q[-1:]]))
    m = load_model(robot, friction=plan.friction, kp=kp, kd=kd, timestep=stable_timestep(rate))
    d = mujoco.MjData(m)
    dt = m.opt.timestep
    ref = reference(plan, cycles, dt)
    site = {s: m.site(sole_site_name(s)).id for s in SIDES}
    sole_geom = {m.geom(sole_geom_name(s)).id: i for i, s in enumerate(SIDES)}
    sole_gid = [m.geom(sole_geom_name(s)).id for s in SIDES]
    toe = {s: np.array([robot.legs[s].sole.length / 2, 0.0, 0.0]) for s in SIDES}  # toe-edge midpoint, sole frame
    floor = m.geom("floor").id
    base_body = 1
    mg = robot.total_mass * GRAVITY

    d.qpos[:3] = ref.base_p[0]
    d.qpos[3:7] = ref.base_quat[0]
    d.qpos[7:] = ref.q[0]
    d.qvel[6:] = ref.dq[0]
    d.qvel[:6] = _initial_base_velocity(m, d, site[plan.anchor])
    mujoco.mj_forward(m, d)
    # the plan's own kinematics (sole positions), for the foothold comparison
    d_ref = mujoco.MjData(m)

    renderer = None
    frames: list[np.ndarray] = []  # oblique view, for the GIF
    stills: list[np.ndarray] = []  # side view, for the strip
    if video:
        from unigait.sim.render import make_renderer

        renderer = make_renderer(m)
    frame_every = max(1, round(1.0 / (fps * dt)))

    rec_every = max(1, round(0.001 / dt))
    steps = len(ref.t) - 1
    log = {k: [] for k in ("t", "q_err", "tau", "zmp", "zmp_ref", "fz", "base", "base_ref", "tilt", "tilt_ref", "sole",
                           "sole_ref", "ncontact", "clearance_ref", "toe", "toe_ref")}
    events: dict[str, dict] = {}
    fall = None
    f6 = np.zeros(6)

    def event(key: str, t: float, what: str) -> None:
        if key not in events:
            events[key] = {"t": round(t, 4), "what": what}

    missing_since = [None, None]
    k = 0
    for k in range(steps):
        q_ref, dq_ref = ref.q[k], ref.dq[k]
        d.ctrl[:] = torque_scale * ref.tau[k] + kp * q_ref + kd * dq_ref
        q_now = d.qpos[7:].copy()
        if renderer is not None and k % frame_every == 0:
            frames.append(_frame(renderer, d, "oblique"))
            stills.append(_frame(renderer, d, "side"))
        mujoco.mj_step(m, d)  # after this, kinematics, contacts and forces belong to time t_k
        if k % rec_every:
            continue
        t = ref.t[k]
        if not np.all(np.isfinite(d.qpos)) or d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:
            fall = {"t": t, "what": "the simulation diverged (non-finite state)"}
            break
        # contacts
        F = np.zeros(3)
        Mo = np.zeros(3)
        ncon = [0, 0]
        fz_feet = [0.0, 0.0]
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = c.geom1, c.geom2
            if floor not in (g1, g2):
                continue
            g = g2 if g1 == floor else g1
            if g not in sole_geom:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            f = c.frame.reshape(3, 3).T @ f6[:3]  # world force on geom2
            if g != g2:
                f = -f
            F += f
            Mo += np.cross(c.pos, f)
            ncon[sole_geom[g]] += 1
            fz_feet[sole_geom[g]] += f[2]
        zmp = np.array([-Mo[1] / F[2], Mo[0] / F[2]]) if F[2] > ZMP_MIN_LOAD * mg else np.full(2, np.nan)
        xmat = d.xmat[base_body]
        tilt = _tilt(xmat)
        base = d.xpos[base_body].copy()
        d_ref.qpos[:3], d_ref.qpos[3:7], d_ref.qpos[7:] = ref.base_p[k], ref.base_quat[k], q_ref
        mujoco.mj_kinematics(m, d_ref)
        err = q_now - q_ref
        log["t"].append(t)
        log["q_err"].append(err)
        log["tau"].append(d.actuator_force.copy())
        log["zmp"].append(zmp)
        log["zmp_ref"].append(ref.zmp[k])
        log["fz"].append(fz_feet)
        log["base"].append(base)
        log["base_ref"].append(ref.base_p[k])
        log["tilt"].append(tilt)
        log["tilt_ref"].append(_tilt(d_ref.xmat[base_body]))
        log["sole"].append(np.array([d.site_xpos[site[s]] for s in SIDES]))
        log["sole_ref"].append(np.array([d_ref.site_xpos[site[s]] for s in SIDES]))
        log["toe"].append(np.array([d.site_xpos[site[s]] + d.site_xmat[site[s]].reshape(3, 3) @ toe[s] for s in SIDES]))
        log["toe_ref"].append(np.array([d_ref.site_xpos[site[s]] + d_ref.site_xmat[site[s]].reshape(3, 3) @ toe[s]
                                        for s in SIDES]))
        log["ncontact"].append(ncon)
        clear = [_lowest_corner(m, d_ref, g) for g in sole_gid]
        log["clearance_ref"].append(clear)
        # events
        sat = np.abs(d.actuator_force) >= 0.999 * robot.effort
        if np.any(sat):
            j = int(np.argmax(np.abs(d.actuator_force) / robot.effort))
            event("torque_saturated", t, f"torque at its limit on {robot.joint_names[j]} "
                  f"({d.actuator_force[j]:+.1f} of {robot.effort[j]:.0f} N m)")
        j = int(np.argmax(np.abs(err)))
        if abs(err[j]) > TRACK_EVENT:
            event("tracking", t, f"tracking error {err[j]:+.3f} rad on {robot.joint_names[j]}")
        for i, s in enumerate(SIDES):
            planned = ref.contact[k, i]
            if planned != "none" and ncon[i] == 0:
                missing_since[i] = t if missing_since[i] is None else missing_since[i]
                if t - missing_since[i] >= 0.02:
                    event(f"lost_{s}", missing_since[i], f"{s} foot off the floor for 20 ms in planned "
                          f"{planned} contact")
            else:
                missing_since[i] = None
            if planned == "none" and fz_feet[i] > SWING_TOUCH_LOAD * mg:
                event(f"scuff_{s}", t, f"{s} swing foot hits the floor ({fz_feet[i]:.0f} N) where the plan has its "
                      f"lowest corner {1000 * clear[i]:.1f} mm up")
        if base[2] < ref.base_p[k, 2] - max_drop:
            fall = {"t": t, "what": f"torso {ref.base_p[k, 2] - base[2]:.3f} m below its planned height "
                    f"(bound {max_drop} m)"}
            break
        if tilt > max_tilt:
            fall = {"t": t, "what": f"torso tilted {tilt:.2f} rad from vertical (bound {max_tilt} rad)"}
            break
    if not log["t"]:
        raise SimulationError(f"{plan.directory}: the replay ended before its first sample")
    report = build_report(plan, ref, log, events, fall, cycles, kp0, kd0, gain_scale, torque_scale, max_drop, max_tilt,
                          m)
    report["model"]["damping_rate_per_s"] = rate
    report["model"]["timestep_rule"] = (f"largest 1 ms / k with timestep * damping rate <= {DAMPING_STEP} "
                                        f"(here {rate * m.opt.timestep:.2f})")
    if renderer is not None:
        from unigait.sim.render import write_gif, write_strip

        frames.append(_frame(renderer, d, "oblique"))
        stills.append(_frame(renderer, d, "side"))
        gif = plan.directory / "sim.gif"
        strip = plan.directory / "sim_strip.png"
        write_gif(frames, gif, fps)
        write_strip(stills, strip, fps, n=8, span=min(len(frames) / fps, 2 * plan.period))
        report["video"] = {"gif": gif.name, "strip": strip.name, "frames": len(frames), "fps": fps}
        renderer.close()
    if write:
        write_json_atomic(plan.directory / "sim.json", report)
    if verbose:
        print(format_report(report))
    return report


def _frame(renderer, d, camera: str) -> np.ndarray:
    renderer.update_scene(d, camera=camera)
    return renderer.render().copy()
