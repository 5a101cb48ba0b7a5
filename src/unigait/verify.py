"""The independent verifier: re-check a written plan directory with Pinocchio's numeric algorithms.

Nothing here uses unigait's symbolic model, problem or solution (nor CasADi): the robot comes from
the plan's own robot.urdf through Pinocchio, the motion from trajectory.csv, the schedule from
plan.json.  On every row of the 1 kHz grid:

* the base twist and its derivative are derived from the anchor sole being fixed:
  J_b v_b + J_j dq = 0 and J_b a_b + (J_j ddq + dJ v) = 0 (LOCAL frame Jacobian of the sole);
* the dynamics residual rnea(q, v, a) - sum_c J_c^T w_c - [0; tau], J_c the LOCAL_WORLD_ALIGNED
  Jacobian of a frame added at each sole centre, w_c the file's wrench (world axes, sole centre);
* the ZMP from the base rows of rnea (the total contact wrench) and the CoM, against the file;
* named constraint margins (contacts, clearances, limits, wrenches, ZMP, squat, periodicity).

Contacts are measured in metres as the largest distance of a sole corner that should be on the
ground (all four when flat, the two of the heel or toe edge otherwise) from where its foothold puts
it: this covers the sole centre / edge midpoint, the tilt and the yaw at once (an angle e shows as
about e times the half-length).  The foothold of a foot in a phase is the plan's foothold of that
side nearest to the sole at the phase's midpoint.  Centre-of-pressure violations, homogeneous in
[N m], are turned into metres by dividing by max(f_z, 1 % of the weight).

Sign convention: every check reports ``worst``, the largest VIOLATION over the rows, in the
check's unit.  For equalities it is the largest error (>= 0); for inequalities it is the largest
of -margin, so a negative worst means satisfied with that much slack.  A check passes when
worst <= tolerance.  Checks that do not apply to a plan (e.g. no heel contact) are left out.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from unigait.constants import CLEARANCE_WINDOW, GRAVITY
from unigait.io import PlanFileError, read_plan, read_trajectory

SIDES = ("left", "right")
MIRROR = np.diag([1.0, -1.0, 1.0])
CORNERS = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)  # heel_r, toe_r, toe_l, heel_l
EDGE = {"flat": [0, 1, 2, 3], "heel": [0, 3], "toe": [1, 2]}  # corners on the ground
FREE = {"heel": [1, 2], "toe": [0, 3]}  # corners that must stay above it
TOL = {
    "m": 1e-3,  # [m] contacts (anchor and others), swing / rolling sole clearance
    "tilt": 1e-3,  # [rad] anchor sole normal from vertical
    "dyn": 1e-3,  # [N m] / [N] dynamics residual (the file holds 9 significant digits)
    "fit": 1e-4,  # [m] file ZMP vs Pinocchio's
    "com": 1e-6,  # [m] file CoM vs Pinocchio's
    "N": 1e-3,  # [N] normal force, friction pyramid
    "zero": 1e-6,  # [N, N m] wrench of a foot off the ground
    "cop": 1e-4, "zmp": 1e-4,  # [m]
    "squat": 1e-3,  # [m] a position bound between nodes, checked like the contacts and clearances
    "per_q": 1e-6, "per_dq": 1e-5, "per_ddq": 1e-3, "per_base": 1e-6,  # periodicity [rad, rad/s, rad/s^2, m|rad]
    "limit": 1e-3,  # fraction of the narrowest joint's range (angle, velocity, torque)
}
COP_FORCE_FLOOR = 0.01  # CoP violations [N m] are divided by max(f_z, this * m g) to give metres


def _load(directory: Path):
    directory = Path(directory)
    plan = read_plan(directory)
    try:
        rob, phases, holds = plan["robot"], plan["phases"], plan["footholds"]
        names, feet = list(rob["joint_names"]), rob["feet"]
        params = plan["gait"]["parameters"]
    except (KeyError, TypeError) as exc:
        raise PlanFileError(f"{directory / 'plan.json'}: missing entry {exc}") from None
    urdf = directory / "robot.urdf"
    if not urdf.is_file():
        raise PlanFileError(f"{urdf}: robot file missing")
    try:
        model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    except Exception as exc:  # noqa: BLE001  (Pinocchio raises plain ValueError/RuntimeError)
        raise PlanFileError(f"{urdf}: Pinocchio cannot read it ({exc})") from None
    model.gravity = pin.Motion(np.array([0.0, 0.0, -GRAVITY]), np.zeros(3))
    pin_names = [model.names[i] for i in range(2, model.njoints)]
    if sorted(pin_names) != sorted(names) or model.nv != 6 + len(names):
        raise PlanFileError(f"{urdf}: joints {pin_names} do not match plan.json's {names}")
    perm = np.array([names.index(n) for n in pin_names])  # pinocchio order <- plan order
    sole_fid = {}
    for side in SIDES:
        f = model.frames[model.getFrameId(feet[side]["link"])]
        so = feet[side]["sole"]
        M = f.placement * pin.SE3(np.array(so["R"], dtype=float), np.array(so["center"], dtype=float))
        sole_fid[side] = model.addFrame(pin.Frame(f"{side}_sole", f.parentJoint, M, pin.FrameType.OP_FRAME))
    path = directory / "trajectory.csv"
    tr = read_trajectory(path, names)
    t = tr["t"]
    numeric = np.column_stack([v for k, v in tr.items() if k != "phase"])
    if not np.all(np.isfinite(numeric)):
        raise PlanFileError(f"{path}: holds a value that is not finite")
    t0, t1 = phases[0]["t0"], phases[-1]["t1"]
    if abs(t[0] - t0) > 1e-6 or abs(t[-1] - t1) > 1e-6 or np.any(np.diff(t) <= 0) or np.any(np.diff(t) > 1.001e-3):
        raise PlanFileError(f"{path}: samples cover [{t[0]:.6f}, {t[-1]:.6f}] s, not the plan's [{t0}, {t1}] s "
                            "at 1 kHz (truncated?)")
    by_name = {ph["name"]: ph for ph in phases}
    bad = sorted(set(tr["phase"]) - set(by_name))
    if bad:
        raise PlanFileError(f"{path}: phase labels {bad} are not in plan.json")
    present, which = np.unique(np.array(tr["phase"]), return_inverse=True)
    span = np.array([[by_name[x]["t0"], by_name[x]["t1"]] for x in present])[which]  # each row's phase
    if np.any(t < span[:, 0] - 1e-6) or np.any(t > span[:, 1] + 1e-6):
        k = int(np.argmax((t < span[:, 0] - 1e-6) | (t > span[:, 1] + 1e-6)))
        raise PlanFileError(f"{path}: row {k + 2} at t = {t[k]:.6f} s is labelled {tr['phase'][k]!r}, "
                            f"which plan.json puts at [{span[k, 0]}, {span[k, 1]}] s")
    return plan, model, names, perm, sole_fid, tr, by_name, holds, params, feet


#: Samples from which the verifier's per-sample pass is split over two processes where the
#: machine can (``unigait.parallel``): a walk of 16 steps has about 10k (1 kHz), a cyclic step 501.
PARALLEL_ROWS = 2000


def _quat_matrix(quat):
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4) in (x, y, z, w) order, by Eigen's
    formula (``Quaternion.toRotationMatrix``, the same numbers)."""
    x, y, z, w = quat.T
    tx, ty, tz = 2 * x, 2 * y, 2 * z
    twx, twy, twz, txx, txy, txz, tyy, tyz, tzz = tx * w, ty * w, tz * w, tx * x, ty * x, tz * x, ty * y, tz * y, tz * z
    return np.stack([np.stack([1 - (tyy + tzz), txy - twz, txz + twy], -1),
                     np.stack([txy + twz, 1 - (txx + tzz), tyz - twx], -1),
                     np.stack([txz - twy, tyz + twx, 1 - (txx + tyy)], -1)], -2)


def _rows(model, data, perm, sole_fid, tr, names, anchor):
    """Per-row Pinocchio pass: sole poses, dynamics residual, ZMP, CoM, anchor acceleration check;
    on long plans in two halves side by side (``PARALLEL_ROWS``).  Only Pinocchio's calls run row
    by row (three sweeps, each needing the base motion solved from the one before); the rest is
    done on all rows at once, with the same arithmetic as row by row, to the bit: a stacked
    ``@`` / ``np.linalg.solve`` is numpy's per-row matrix-vector product / LAPACK solve."""
    from unigait.parallel import can_fork, solve_side_by_side

    N, n = len(tr["t"]), len(names)
    P = np.column_stack([tr[f"base_{k}"] for k in ("x", "y", "z", "qx", "qy", "qz", "qw")])
    Q, DQ, DDQ, TAU = (np.column_stack([tr[f"{p}_{names[i]}"] for i in perm]) for p in ("q", "dq", "ddq", "tau"))
    W = {s: np.column_stack([tr[f"{s}_{k}"] for k in ("fx", "fy", "fz", "mx", "my", "mz")]) for s in SIDES}
    quat = P[:, 3:] / np.linalg.norm(P[:, 3:], axis=1, keepdims=True)
    X = np.hstack([P[:, :3], quat, Q])  # Pinocchio's configurations, one a row
    fl, fr = sole_fid["left"], sole_fid["right"]
    fa = [sole_fid[a] for a in anchor]
    lwa, local, position = pin.LOCAL_WORLD_ALIGNED, pin.LOCAL, pin.KinematicLevel.POSITION

    def part(k0: int, k1: int) -> dict:
        rows = range(k0, k1)
        # the sole Jacobians and poses, then the base twist that keeps the anchor sole at rest
        Jl, Jr, Ja, Ml, Mr = [], [], [], [], []
        for k in rows:
            pin.computeJointJacobians(model, data, X[k])
            Jl.append(pin.getFrameJacobian(model, data, fl, lwa))
            Jr.append(pin.getFrameJacobian(model, data, fr, lwa))
            Ja.append(pin.getFrameJacobian(model, data, fa[k], local))
            Ml.append(data.oMf[fl].homogeneous)
            Mr.append(data.oMf[fr].homogeneous)
        Jl, Jr, Ja = np.array(Jl), np.array(Jr), np.array(Ja)
        H = np.stack([np.array(Ml), np.array(Mr)], axis=1)  # (m, 2, 4, 4)
        Jb = Ja[:, :, :6]
        V = np.hstack([-np.linalg.solve(Jb, Ja[:, :, 6:] @ DQ[k0:k1, :, None])[..., 0], DQ[k0:k1]])
        # the anchor sole's acceleration with the base at rest, then the base's that cancels it
        A = np.hstack([np.zeros((k1 - k0, 6)), DDQ[k0:k1]])
        drift = []
        for j, k in enumerate(rows):
            pin.forwardKinematics(model, data, X[k], V[j], A[j])
            drift.append(pin.getFrameAcceleration(model, data, fa[k], local).vector)
        A[:, :6] = -np.linalg.solve(Jb, np.array(drift)[..., None])[..., 0]
        acc, tau_full, com = [], [], []
        for j, k in enumerate(rows):
            pin.forwardKinematics(model, data, X[k], V[j], A[j])  # double check: the anchor sole is at rest
            acc.append(pin.getFrameAcceleration(model, data, fa[k], local).vector)
            com.append(pin.centerOfMass(model, data, position))  # of these kinematics: no second pass
            tau_full.append(pin.rnea(model, data, X[k], V[j], A[j]))
        tau_full = np.array(tau_full)
        res = (tau_full - (Jl.transpose(0, 2, 1) @ W["left"][k0:k1, :, None])[..., 0]
               - (Jr.transpose(0, 2, 1) @ W["right"][k0:k1, :, None])[..., 0])
        res[:, 6:] -= TAU[k0:k1]
        return {"R": H[:, :, :3, :3].copy(), "p": H[:, :, :3, 3].copy(), "res": res, "base": tau_full[:, :6],
                "com": np.array(com), "acc": np.linalg.norm(np.array(acc), axis=1)}

    if N >= PARALLEL_ROWS and can_fork():
        h = N // 2
        halves = solve_side_by_side([lambda: part(0, h), lambda: part(h, N)])
        out = {k: np.concatenate([halves[0][k], halves[1][k]]) for k in halves[0]}
    else:
        out = part(0, N)
    # the ZMP from the total contact wrench (rnea's base rows, in the base frame) moved to the world
    Rb = _quat_matrix(quat)
    base = out.pop("base")
    F = (Rb @ base[:, :3, None])[..., 0]
    Mo = (Rb @ base[:, 3:6, None])[..., 0] + np.cross(P[:, :3], F)
    up = F[:, 2] > 1e-9  # no ZMP in flight
    with np.errstate(divide="ignore", invalid="ignore"):
        out["zmp"] = np.where(up[:, None], np.column_stack([-Mo[:, 1] / F[:, 2], Mo[:, 0] / F[:, 2]]), np.nan)
    return out, P, Q, DQ, DDQ, TAU, W


def _swings(phases: list[dict]) -> list[tuple[str, tuple[float, float]]]:
    """(side, (liftoff, touchdown) [s]) of every run of phases with that foot off the ground."""
    out = []
    for side in SIDES:
        start = None
        for ph in phases:
            off = ph["contact"][side] == "none"
            if off and start is None:
                start = ph["t0"]
            if not off and start is not None:
                out.append((side, (start, ph["t0"])))
                start = None
        if start is not None:
            out.append((side, (start, phases[-1]["t1"])))
    return out


def _standing_height(model, sole_fid) -> float:
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    return float(-data.oMf[sole_fid["left"]].translation[2])


def _rmax(x):
    """Max over all but the first axis, ignoring NaN (NaN where a row is all NaN), without warnings."""
    x = np.asarray(x, dtype=float)
    return np.fmax.reduce(x.reshape(len(x), -1), axis=1) if x.ndim > 1 else x


def _rot(yaw):
    """Rotations about z, (..., 3, 3), for an array of yaw angles (NaN stays NaN)."""
    c, s, z = np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, z + 1], -1)], -2)


def verify_plan(directory) -> dict:
    """Re-check the plan in ``directory``; see the module docstring.  PlanFileError on bad files."""
    start = time.perf_counter()
    directory = Path(directory)
    plan, model, names, perm, sole_fid, tr, phases, holds, params, feet = _load(directory)
    t, label = tr["t"], list(tr["phase"])
    N = len(t)
    # the phases present and each row's index among them, then each phase's rows (grouped once)
    names_in, which = np.unique(np.array(label), return_inverse=True)
    rows_of = {x: np.flatnonzero(which == i) for i, x in enumerate(names_in)}
    anchor = [phases[x]["anchor"] for x in label]
    data = model.createData()
    o, P, Q, DQ, DDQ, TAU, W = _rows(model, data, perm, sole_fid, tr, names, anchor)
    checks: list[dict] = []

    def add(name, unit, tol, viol, rows=None):
        viol = np.asarray(viol, dtype=float)
        if viol.size == 0 or np.all(np.isnan(viol)):
            return
        k = int(np.nanargmax(viol))
        kr = k if rows is None else rows
        worst = float(viol[k])
        checks.append({"name": name, "worst": worst, "t": float(t[kr]), "phase": label[kr], "unit": unit,
                       "tolerance": float(tol), "pass": bool(worst <= tol),
                       "rows_violated": int(np.sum(viol > tol))})

    # footholds per phase and side: the one of that side nearest the sole at the phase midpoint
    hold = np.full((N, 2, 3), np.nan)  # x, y, yaw
    for name, ph in phases.items():
        if name not in rows_of:
            continue
        rows = rows_of[name]
        mid = rows[np.argmin(np.abs(t[rows] - 0.5 * (ph["t0"] + ph["t1"])))]
        for i, s in enumerate(SIDES):
            cand = [h for h in holds if h["side"] == s]
            if ph["contact"][s] == "none":
                continue
            if not cand:
                raise PlanFileError(f"{directory / 'plan.json'}: phase {name!r} has the {s} foot in contact "
                                    f"but there is no {s} foothold")
            h = min(cand, key=lambda h: np.hypot(h["x"] - o["p"][mid, i, 0], h["y"] - o["p"][mid, i, 1]))
            hold[rows, i] = [h["x"], h["y"], h.get("yaw", 0.0)]

    # sole corners (N, 2, 4, 3) in the world and where a held sole's corners belong
    half = {s: np.array([feet[s]["sole"]["length"], feet[s]["sole"]["width"]]) / 2 for s in SIDES}
    loc = np.stack([np.column_stack([CORNERS * half[s], np.zeros(4)]) for s in SIDES])  # (2, 4, 3)
    world = o["p"][:, :, None, :] + np.einsum("nsij,skj->nski", o["R"], loc)
    Rh = _rot(hold[..., 2])  # (N, 2, 3, 3), NaN where a foot has no foothold
    target = np.concatenate([hold[..., :2], np.zeros((N, 2, 1))], axis=2)[:, :, None, :] \
        + np.einsum("nsij,skj->nski", Rh, loc)
    err = np.linalg.norm(world - target, axis=3)  # (N, 2, 4)
    contact = np.array([[phases[x]["contact"][s] for s in SIDES] for x in names_in])[which]  # (N, 2)
    ia = np.array([SIDES.index(phases[x]["anchor"]) for x in names_in])[which]

    # 1. anchor and dynamics
    ar = np.arange(N)
    add("anchor sole at foothold", "m", TOL["m"], _rmax(err[ar, ia]))
    tilt = np.arctan2(np.linalg.norm(o["R"][ar, ia, :2, 2], axis=1), o["R"][ar, ia, 2, 2])
    add("anchor sole tilt", "rad", TOL["tilt"], tilt)
    base_res, joint_res = np.abs(o["res"][:, :6]).max(axis=1), np.abs(o["res"][:, 6:]).max(axis=1)
    add("dynamics residual (base)", "N, N m", TOL["dyn"], base_res)
    add("dynamics residual (joints)", "N m", TOL["dyn"], joint_res)
    zmp_file = np.column_stack([tr["zmp_x"], tr["zmp_y"]])
    add("zmp agrees with dynamics", "m", TOL["fit"], np.linalg.norm(o["zmp"] - zmp_file, axis=1))
    com_file = np.column_stack([tr["com_x"], tr["com_y"], tr["com_z"]])
    add("com agrees with kinematics", "m", TOL["com"], np.linalg.norm(o["com"] - com_file, axis=1))

    # 2. contacts and clearances
    nonanchor = np.arange(2)[None, :] != ia[:, None]
    for c in ("flat", "heel", "toe"):
        e = np.fmax.reduce(err[:, :, EDGE[c]], axis=2)  # (N, 2): worst corner on the ground
        add(f"contact {c}", "m", TOL["m"], _rmax(np.where((contact == c) & nonanchor, e, np.nan)))
    z = world[..., 2]
    add("swing sole above ground", "m", TOL["m"], _rmax(np.where(contact == "none", -z.min(axis=2), np.nan)))
    clearance = float(params.get("swing_clearance", 0.0) or 0.0)
    if clearance > 0:  # in the middle of every swing (CLEARANCE_WINDOW), the gait's clearance
        mid = np.zeros((N, 2), dtype=bool)
        for side, (t_off, t_on) in _swings(sorted(phases.values(), key=lambda ph: ph["t0"])):
            lo, hi = (t_off + f * (t_on - t_off) for f in CLEARANCE_WINDOW)
            mid[:, SIDES.index(side)] |= (t >= lo) & (t <= hi)
        add(f"swing clearance ({clearance * 1e3:g} mm, mid-swing)", "m", TOL["m"],
            _rmax(np.where(mid & (contact == "none"), clearance - z.min(axis=2), np.nan)))
    roll = np.full((N, 2), np.nan)
    for c, free in FREE.items():
        roll = np.where(contact == c, -z[:, :, free].min(axis=2), roll)
    add("rolling sole above ground", "m", TOL["m"], _rmax(roll))
    box = plan.get("obstacle")
    if box:  # every outline point of a swing sole that is over the box is above its top
        u = np.linspace(-1, 1, 21)
        ring = np.array([[x, y] for x in u for y in (-1.0, 1.0)] + [[x, y] for x in (-1.0, 1.0) for y in u])
        ol = np.stack([np.column_stack([ring * half[s], np.zeros(len(ring))]) for s in SIDES])  # (2, k, 3)
        pts = o["p"][:, :, None, :] + np.einsum("nsij,skj->nski", o["R"], ol)
        over = ((pts[..., 0] >= box["x0"]) & (pts[..., 0] <= box["x1"])
                & (pts[..., 1] >= box.get("y0", -np.inf)) & (pts[..., 1] <= box.get("y1", np.inf)))
        gap = np.where(over, box["height"] - pts[..., 2], -np.inf).max(axis=2)  # (N, 2)
        add("obstacle clearance", "m", TOL["m"], _rmax(np.where(contact == "none", gap, np.nan)))

    # 3. limits (URDF via Pinocchio, joints in Pinocchio order)
    lo, hi = model.lowerPositionLimit[7:], model.upperPositionLimit[7:]
    vel, eff = model.velocityLimit[6:], model.effortLimit[6:]
    add("joint angle limit", "rad", TOL["limit"] * np.min(hi - lo), np.max(np.maximum(Q - hi, lo - Q), axis=1))
    add("joint velocity limit", "rad/s", TOL["limit"] * np.min(2 * vel), np.max(np.abs(DQ) - vel, axis=1))
    add("torque limit", "N m", TOL["limit"] * np.min(2 * eff), np.max(np.abs(TAU) - eff, axis=1))

    # 4. wrenches in each foothold's ground frame
    mg = float(pin.computeTotalMass(model)) * GRAVITY
    mu = float(params["friction"])
    Wn = np.stack([W[s] for s in SIDES], axis=1)  # (N, 2, 6)
    add("no wrench on a foot off the ground", "N, N m", TOL["zero"],
        _rmax(np.where(contact == "none", np.abs(Wn).max(axis=2), np.nan)))
    f = np.einsum("nsji,nsj->nsi", Rh, Wn[..., :3])  # Rh^T f
    incontact = contact != "none"
    sel = lambda x: _rmax(np.where(incontact, x, np.nan))  # noqa: E731
    add("normal force", "N", TOL["N"], sel(-f[..., 2]))
    add("friction", "N", TOL["N"], sel(np.maximum(np.abs(f[..., 0]), np.abs(f[..., 1])) - mu * f[..., 2]))
    edge_mid = np.zeros((N, 2, 3))
    for c, sgn in (("heel", -1.0), ("toe", 1.0)):
        for i, s in enumerate(SIDES):
            m = contact[:, i] == c
            edge_mid[m, i] = o["R"][m, i, :, 0] * sgn * half[s][0]
    m_e = np.einsum("nsji,nsj->nsi", Rh, Wn[..., 3:] - np.cross(edge_mid, Wn[..., :3]))  # about edge midpoint
    # a foot's CoP may reach the edge of its contact region; the safety margin is the ZMP's
    bx = np.array([half[s][0] for s in SIDES])
    by = np.array([half[s][1] for s in SIDES])
    fz = np.maximum(f[..., 2], 0.0)  # a pulling foot (normal force check) has no CoP: moments count whole
    flat_v = np.maximum(np.abs(m_e[..., 1]) - bx * fz, np.abs(m_e[..., 0]) - by * fz)
    edge_v = np.maximum(np.abs(m_e[..., 1]), np.abs(m_e[..., 0]) - by * fz)
    cop = np.where(contact == "flat", flat_v, edge_v) / np.maximum(f[..., 2], COP_FORCE_FLOOR * mg)
    add("centre of pressure", "m", TOL["cop"], sel(cop))

    # 5. ZMP, squat
    zv = np.empty(N)  # per phase, its polygon A z <= b against both ZMPs of its rows
    for x, rows in rows_of.items():
        A = np.array(phases[x]["support_polygon"]["A"], dtype=float)
        b = np.array(phases[x]["support_polygon"]["b"], dtype=float)
        # (A @ z[rows, :, None]) is the per-row product A @ z of before, bit for bit (z @ A.T is not)
        over = [-np.min(b - (A @ z[rows, :, None])[..., 0], axis=1) for z in (o["zmp"], zmp_file)]
        zv[rows] = np.maximum(*over)
    zv[~np.isfinite(zv)] = np.inf  # the dynamics' ZMP undefined (no upward force): fails
    add("zmp in support polygon", "m", TOL["zmp"], zv)
    if "squat" in params:
        add("squat", "m", TOL["squat"], P[:, 2] - (_standing_height(model, sole_fid) - float(params["squat"])))

    # 6. periodicity: the last row is the first mirrored and one step ahead
    if plan["gait"].get("kind") == "cyclic":
        mi, ms = np.array(plan["robot"]["mirror_index"]), np.array(plan["robot"]["mirror_sign"])
        inv = np.argsort(perm)  # plan order <- pinocchio order
        for arr, unit, key, what in ((Q, "rad", "per_q", "angles"), (DQ, "rad/s", "per_dq", "velocities"),
                                     (DDQ, "rad/s^2", "per_ddq", "accelerations")):
            first, last = arr[0, inv], arr[-1, inv]
            add(f"periodicity (joint {what})", unit, TOL[key], [np.max(np.abs(last - ms * first[mi]))], N - 1)
        p_goal = MIRROR @ P[0, :3] + np.array([float(params["step_length"]), 0.0, 0.0])
        add("periodicity (base position)", "m", TOL["per_base"], [np.linalg.norm(P[-1, :3] - p_goal)], N - 1)
        R0, R1 = (pin.Quaternion(x[6], *x[3:6]).normalized().toRotationMatrix() for x in (P[0], P[-1]))
        dR = pin.log3((MIRROR @ R0 @ MIRROR).T @ R1)
        add("periodicity (base orientation)", "rad", TOL["per_base"], [np.linalg.norm(dR)], N - 1)

    kj, kb = int(np.argmax(joint_res)), int(np.argmax(base_res))
    return {"pass": all(c["pass"] for c in checks), "checks": checks, "rows": N,
            "dynamics_residual": {"joints_max": float(joint_res[kj]), "joints_t": float(t[kj]),
                                  "base_max": float(base_res[kb]), "base_t": float(t[kb]),
                                  "anchor_acceleration_max": float(o["acc"].max()), "unit": "N m / N, m/s^2"},
            "elapsed_s": time.perf_counter() - start}


def format_report(report: dict) -> str:
    """The report as a plain-text table, one check per line."""
    head = (f"{'check':<36s} {'worst':>11s} {'tolerance':>9s} {'unit':<8s} {'t [s]':>7s} {'phase':<10s} "
            f"{'rows over':>9s} ok")
    lines = [head, "-" * len(head)]
    for c in report["checks"]:
        lines.append(f"{c['name']:<36s} {c['worst']:>11.4g} {c['tolerance']:>9.3g} {c['unit']:<8s} "
                     f"{c['t']:>7.3f} {c['phase']:<10s} {c.get('rows_violated', 0):>9d} {'yes' if c['pass'] else 'NO'}")
    d = report["dynamics_residual"]
    lines.append("worst = largest violation over the rows (negative: slack); a check passes when worst <= tolerance")
    lines.append(f"{report['rows']} rows; max residual joints {d['joints_max']:.3g} N m (t = {d['joints_t']:.3f} s), "
                 f"base {d['base_max']:.3g} (t = {d['base_t']:.3f} s); anchor sole acceleration "
                 f"{d['anchor_acceleration_max']:.2g}; verification {'PASSED' if report['pass'] else 'FAILED'}")
    return "\n".join(lines)


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m unigait.verify PLAN_DIR", file=sys.stderr)
        return 2
    try:
        report = verify_plan(Path(args[0]))
    except PlanFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(format_report(report))
    return 0 if report["pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
