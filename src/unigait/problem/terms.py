"""Constraint terms shared by every gait: each written for one instant, stacked over nodes.

Physical constraints (paper Eqs. 7-11): squat, swing sole above the ground, lateral coordination,
joint angle, velocity and torque limits.  Contacts (Fig. 3): the non-anchor foot's heel edge, flat
sole or toe edge held at its foothold.  Wrenches: normal force >= 0, friction pyramid, each foot's
centre of pressure in its contact region.  ZMP in the support polygon (Eqs. 12-14).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from unigait.constants import CLEARANCE_WINDOW
from unigait.gait.schedule import Contact, Foothold, Phase
from unigait.problem.nlp import NLP, Rows
from unigait.problem.transcription import Transcription
from unigait.robot import Robot
from unigait.robot.tree import forward_kinematics
from unigait.spline import section_grid


def sole_R(out: dict, side: str):
    """Sole rotation (3, 3) from a node's outputs."""
    return ca.reshape(out[f"sole_R_{side}"], 3, 3)


def edge_point(robot: Robot, side: str, contact: Contact) -> np.ndarray:
    """Midpoint (3,) of the heel or toe edge in the sole frame [m]."""
    half = robot.legs[side].sole.length / 2
    return np.array([-half if contact is Contact.HEEL else half, 0.0, 0.0])


def standing_base_height(robot: Robot) -> float:
    """Height [m] of the base origin above flat soles with straight legs (all joints zero)."""
    poses = forward_kinematics(robot.tree, np.zeros(robot.n))
    leg = robot.legs["left"]
    R, p = poses[robot.tree.index(leg.foot_link)]
    return float(-(p + R @ leg.sole.center)[2])


def ankle_height(robot: Robot, side: str) -> float:
    """H_foot [m]: the ankle (foot link origin) above its flat sole."""
    sole = robot.legs[side].sole
    return float((sole.R.T @ (-sole.center))[2])


def contact_residual(robot: Robot, out: dict, side: str, contact: Contact, hold: Foothold, *,
                     coordinated: bool = False):
    """Equalities holding ``side``'s sole at ``hold``: 6 rows when flat, 5 on an edge (the foot is
    free to pitch about the edge).

    coordinated: the sole is flat at an instant where the lateral coordination (Eq. 9) holds with
    the other sole flat too (a foot lifting flat into single support, or landing flat from it).
    The coordination keeps both soles parallel to the pelvis in roll, so the sole's roll repeats
    the coordination exactly; its lateral position it repeats to first order (the parallelogram of
    the legs keeps the feet one hip spacing apart), leaving that row's gradient a combination of
    the others' while it still constrains, to second order, the pelvis yaw.  Both rows made every
    start gait's equality Jacobian rank-deficient at its optimum (singular values ~1e-11) and
    IPOPT crawl to it.  Here they are replaced by one regular row, the pelvis yaw relative to the
    foothold; the sole is then within 0.1 mm of its lateral position (measured, start gait)."""
    R = sole_R(out, side)
    p = out[f"sole_p_{side}"]
    Rh = ca.DM(hold.rotation())
    xh, yh = Rh[:, 0], Rh[:, 1]
    if contact is Contact.FLAT:
        target = ca.DM([hold.x, hold.y, 0.0])
        if coordinated:
            Rb = ca.reshape(out["base_R"], 3, 3)
            e = p - target
            return ca.vertcat(ca.dot(e, xh), e[2], R[2, 0], ca.dot(R[:, 0], yh), ca.dot(Rb[:, 0], yh))
        return ca.vertcat(p - target, R[2, 0], R[2, 1], ca.dot(R[:, 0], yh))
    e_local = edge_point(robot, side, contact)
    e = p + R @ ca.DM(e_local)
    target = ca.DM(hold.to_world(e_local[None, :])[0])
    d = R[:, 1]  # edge direction
    return ca.vertcat(e - target, d[2], ca.dot(d, xh))


def rolling_velocity(robot: Robot, twist: ca.MX, R: ca.MX, side: str, contact: Contact) -> ca.MX:
    """Rows that vanish when a sole's twist (6,) is a pure rotation about its heel/toe edge."""
    e = R @ ca.DM(edge_point(robot, side, contact))
    v_e = twist[:3] + ca.cross(twist[3:], e)
    return ca.vertcat(v_e, ca.dot(twist[3:], R[:, 0]), ca.dot(twist[3:], R[:, 2]))


def coordinated_sides(schedule, ph: Phase, where: str, lateral_coordination: bool) -> tuple[str, ...]:
    """The foot that lifts flat at the end (``where`` = "end") of phase ``ph``, or lands flat at
    its start ("start"), where ``ph`` has both soles flat and the neighbouring phase is single
    support under the lateral coordination: its flat contact rows there take the coordinated
    form (``contact_residual``, ``Boundary.at_rest``).  () when there is none."""
    phases = schedule.phases
    j = phases.index(ph) + (1 if where == "end" else -1)
    if not lateral_coordination or where not in ("start", "end") or not 0 <= j < len(phases):
        return ()
    nb = phases[j]
    if len(nb.in_contact()) != 1 or any(c is not Contact.FLAT for c in ph.contact.values()):
        return ()
    return tuple(side for side in ph.contact if nb.contact[side] is Contact.NONE)


def lateral_pairs(robot: Robot) -> list[tuple[int, int, float]]:
    """Paper Eq. 9 as rows q_i = s q_j (j = left hip roll), signs derived from the joint axes at the
    zero posture: each ankle roll cancels its hip roll (sole parallel to the torso) and both hip
    rolls tilt their legs alike (swing sole parallel to the stance sole)."""
    poses = forward_kinematics(robot.tree, np.zeros(robot.n))

    def axis(side, role):
        name = robot.legs[side].joints[["hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch",
                                        "ankle_roll"].index(role)]
        b = next(i for i, bb in enumerate(robot.tree.bodies) if bb.joint == name)
        return poses[b][0] @ robot.tree.bodies[b].axis

    hl, al, hr, ar = axis("left", "hip_roll"), axis("left", "ankle_roll"), axis("right", "hip_roll"), axis("right", "ankle_roll")
    j = robot.index("left", "hip_roll")
    s_hr = float(np.dot(hl, hr))
    return [
        (robot.index("left", "ankle_roll"), j, -float(np.dot(hl, al))),
        (robot.index("right", "hip_roll"), j, s_hr),
        (robot.index("right", "ankle_roll"), j, -float(np.dot(hr, ar)) * s_hr),
    ]


#: Share of the velocity limit kept free between the grid points of ``add_limits`` (a quartic can
#: bulge a little between samples; the verifier checks every millisecond).
VELOCITY_GUARD = 0.02


def add_limits(nlp: NLP, tr: Transcription, per_section: int = 16, *, hull: bool = True) -> None:
    """Joint angle and velocity limits (Eq. 10), linear in x.  Angles, with ``hull`` in the
    B-spline basis: on q's control values (convex hull: the limits hold at every instant, not
    only at samples; one nonzero per row).  Velocities, and angles otherwise: on a dense grid.  (The
    hull of dq/dt is conservative where the velocity limit is active: the dynamic preset then
    costs 0.8 % more and takes 37 iterations instead of 26.)"""
    r = tr.robot
    vmax = (1.0 - VELOCITY_GUARD) * r.velocity
    t = section_grid(tr.knots, per_section)
    names = [tr.schedule.phase_at(x).name for x in t]
    if hull and tr.P is not None:
        tg = tr.spline.greville()
        nlp.add("joint angle limit", tr.P[0], np.tile(r.lower, (len(tg), 1)).ravel("F"),
                np.tile(r.upper, (len(tg), 1)).ravel("F"), t=np.tile(tg, r.n),
                phase=[tr.schedule.phase_at(x).name for x in tg] * r.n, unit="rad")
    else:
        nlp.add("joint angle limit", tr.joints(t, 0), np.tile(r.lower, (len(t), 1)).ravel("F"),
                np.tile(r.upper, (len(t), 1)).ravel("F"), t=np.tile(t, r.n), phase=names * r.n, unit="rad")
    # rates per reference second, divided by the time scale in the rows (Block.time_power)
    nlp.add("joint velocity limit", tr.joints(t, 1), np.tile(-vmax, (len(t), 1)).ravel("F"),
            np.tile(vmax, (len(t), 1)).ravel("F"), t=np.tile(t, r.n), phase=names * r.n, unit="rad/s", time_power=1)


def add_zmp_row(rows: Rows, ph: Phase, out: dict) -> None:
    """The ZMP inside phase ``ph``'s support polygon (its edges moved in by the margin): per edge,
    A (-M_y, M_x) - b F_z <= 0 [N m], the ground wrench (F, M) about the world origin."""
    F, M = out["F"], out["M"]
    A, b = ph.polygon.A, ph.polygon.b
    rows.add("zmp in support polygon", ca.DM(A) @ ca.vertcat(-M[1], M[0]) - ca.DM(b) * F[2], -np.inf, 0.0,
             unit="N m")


def path_rows(rows: Rows, r: Robot, ph: Phase, out: dict, q, where: str = "interior", *, squat: float,
              zmp_margin: float, friction: float, swing_clearance: float = 0.0, foot_gap: float = 0.02,
              skip_wrench: tuple[str, ...] = (), fixed_state: bool = False, obstacle: dict | None = None,
              coordinated: tuple[str, ...] = ()) -> None:
    """Every time-sampled constraint of one instant in phase ``ph`` (see the module docstring).
    out: the node outputs (SX) at that instant; q: its joint angles (SX, (n,)); where: "start",
    "interior" or "end" of the phase, or "contact" (a node that carries only the contact
    equalities: they are imposed at as many instants as the splines can honour, more would make
    them nearly linearly dependent), or "close" (the phase's end seen from inside it: the ZMP row
    alone, in ``ph``'s polygon, evaluated at the next phase's start where a foot lands then).  At
    a phase's start and end, ground clearance of a sole that the boundary constraints put on the
    ground is left out, and so are the wrench rows of
    the feet in ``skip_wrench`` (their wrench is fixed to zero there): both would only repeat, as
    active inequalities, what equalities already say.  ``skip_wrench``: feet whose wrench rows are
    imposed elsewhere (the wrench-variable foot, on a dense grid) or whose wrench is fixed.
    ``fixed_state``: the node's joint state is fixed by boundary constraints (a start or end at a
    given posture); rows that depend on it alone (contacts, squat, ZMP) are constants there and
    are left out (an active one would make the constraints degenerate); torque and wrench rows,
    which depend on how the load is split, stay.  ``coordinated``: feet whose flat contact here
    adjoins a single support under the lateral coordination (``coordinated_sides``)."""
    if where == "contact":
        for side, c in ph.contact.items():
            if c is not Contact.NONE and side != ph.anchor:
                rows.equal(f"contact {c.value}", contact_residual(r, out, side, c, ph.footholds[side]), unit="m")
        return
    if where == "close":
        add_zmp_row(rows, ph, out)
        return
    rows.add("torque limit", out["tau"], -r.effort, r.effort, unit="N m")
    if not fixed_state:
        rows.add("squat", out["base_p"][2], -np.inf, standing_base_height(r) - squat, unit="m")
        add_zmp_row(rows, ph, out)
    for side, c in ph.contact.items():
        hold = ph.footholds[side]
        corners = ca.DM(r.legs[side].sole.corners_local().T)
        R, p = sole_R(out, side), out[f"sole_p_{side}"]
        world = ca.repmat(p, 1, 4) + R @ corners
        if c is Contact.NONE:
            if where == "interior":
                rows.add("swing sole above ground", world[2, :].T, swing_clearance, np.inf, unit="m")
                if obstacle is not None:
                    add_obstacle_clearance(rows, r, out, side, obstacle)
                stance = next(s_ for s_, c_ in ph.contact.items() if c_ is not Contact.NONE)
                add_lateral_clearance(rows, r, out, side, stance, ph.footholds[stance], foot_gap)
            continue
        if side != ph.anchor and where in ("start", "end") and not fixed_state:
            rows.equal(f"contact {c.value}", contact_residual(r, out, side, c, hold, coordinated=side in coordinated),
                       unit="m")
        if side != ph.anchor and c is not Contact.FLAT and where == "interior":
            free = [1, 2] if c is Contact.HEEL else [0, 3]  # the corners off the ground edge
            rows.add("rolling sole above ground", world[2, free].T, 0.0, np.inf, unit="m")
        if side not in skip_wrench:
            # a foot's CoP may reach the edge of its contact region; the safety margin is the ZMP's
            add_wrench_rows(rows, r, out[f"w_{side}"], R, side, c, hold, 0.0, friction)


#: Points of a sole's outline in the sole frame per unit half-length/width: the corners and three
#: points along each edge (a flat box's top is cleared when these are, see ``sole_outline``).
OUTLINE = np.array([[u, v] for u in np.linspace(-1, 1, 5) for v in (-1.0, 1.0)]
                   + [[u, v] for u in (-1.0, 1.0) for v in np.linspace(-1, 1, 5)[1:-1]])
#: [m] clearance planned beyond the box along x and above its top (the verifier checks the box
#: itself every millisecond; the planner sees nodes only), and the indicator's smoothing width
OBSTACLE_MARGIN, OBSTACLE_LIFT, OBSTACLE_BLEND = 0.02, 0.003, 0.003


def sole_outline(r: Robot, side: str) -> np.ndarray:
    """(k, 3) outline points of a sole in its frame [m]."""
    sole = r.legs[side].sole
    return np.column_stack([OUTLINE[:, 0] * sole.length / 2, OUTLINE[:, 1] * sole.width / 2, np.zeros(len(OUTLINE))])


def add_obstacle_clearance(rows: Rows, r: Robot, out: dict, side: str, obstacle: dict) -> None:
    """Every outline point of the swing sole above the box wherever it is over it: z >= height x
    (a smooth indicator of x in [x0 - margin, x1 + margin]).  The lowest point of a flat sole over
    a flat box top lies on the sole's outline."""
    R, p = sole_R(out, side), out[f"sole_p_{side}"]
    pts = ca.repmat(p, 1, len(OUTLINE)) + R @ ca.DM(sole_outline(r, side).T)
    x, z = pts[0, :], pts[2, :]
    a, b, w = obstacle["x0"] - OBSTACLE_MARGIN, obstacle["x1"] + OBSTACLE_MARGIN, OBSTACLE_BLEND
    over = 1 / (1 + ca.exp(-(x - a) / w)) * 1 / (1 + ca.exp(-(b - x) / w))  # the box is in this foot's lane
    rows.add("obstacle clearance", (z - (obstacle["height"] + OBSTACLE_LIFT) * over).T, 0.0, np.inf, unit="m")


def add_lateral_clearance(rows: Rows, r: Robot, out: dict, swing: str, stance: str, hold: Foothold,
                          gap: float) -> None:
    """The swing sole stays on its own side of the stance sole: every swing corner at least ``gap``
    [m] beyond the stance sole's inner edge, across the stance foothold's heading (the legs must
    not pass through each other; the paper's planar view does not need this, a 3D plan does)."""
    R, p = sole_R(out, swing), out[f"sole_p_{swing}"]
    corners = ca.repmat(p, 1, 4) + R @ ca.DM(r.legs[swing].sole.corners_local().T)
    y_h = ca.DM(hold.rotation()[:, 1])
    side = 1.0 if swing == "left" else -1.0  # +: the swing foot is to the left of the stance foot
    across = side * (y_h.T @ (corners - ca.repmat(ca.DM([hold.x, hold.y, 0.0]), 1, 4)))
    rows.add("swing foot lateral clearance", across.T, r.legs[stance].sole.width / 2 + gap, np.inf, unit="m")


def swing_windows(schedule) -> dict[str, tuple[float, float]]:
    """Phase name -> (liftoff, touchdown) [s] of the foot that swings in it (phases where one foot
    is off the ground; a swing may span several phases)."""
    phs, out = schedule.phases, {}
    for i, ph in enumerate(phs):
        for side, c in ph.contact.items():
            if c is Contact.NONE:
                a = b = i
                while a > 0 and phs[a - 1].contact[side] is Contact.NONE:
                    a -= 1
                while b < len(phs) - 1 and phs[b + 1].contact[side] is Contact.NONE:
                    b += 1
                out[ph.name] = (phs[a].t0, phs[b].t1)
    return out


#: Grid points per spline section where the swing sole's clearance is bounded (``add_clearance_grid``).
CLEARANCE_GRID = 4


def add_clearance_grid(nlp: NLP, tr: Transcription, height: float, per_section: int = CLEARANCE_GRID) -> None:
    """Every swing-sole corner at least ``height`` [m] above the ground in the middle of its swing
    (``CLEARANCE_WINDOW``), on a grid of ``per_section`` points per spline section that includes
    the window's ends: with a bound of zero the optimum lets the pitched toe graze the floor for
    half the swing, which a physics engine turns into impacts (the MuJoCo replay of the dynamic
    preset fell from them).  Near liftoff and touchdown the bound is the nodes' zero.

    With ``height`` 0 (the kick) the grid bounds the whole swing at 0 instead, between the nodes
    and the swing's ends (a point at a node's time would repeat that node's row): bounded at
    the nodes only, the kicking sole sank 2.0 mm below the ground between them, where the
    verifier checks at 1 kHz, when the paper kick was re-planned warm at 2.2 m/s (and the paper
    kick solves in 38 iterations instead of 58).  Not with ``height`` > 0: the same zero grid
    around the window made the paper walk's pieces twice as slow (38 s against 19 s to plan),
    and no plan of those gaits broke the bound between its nodes there.

    The heights come from a kinematics-only core (``NodeFunctions.corners``, q alone), so the
    grid costs little.  Bounded at the nodes only (3 per section), the sole sank up to 4.3 mm
    below the bound between them (static walk's stop gait: a corner at 2.7 mm between nodes at
    5.8 and 9.7 mm, 45 ms apart; dynamic start gait: 2.95 mm at the window's end, 18 ms after
    its last node)."""
    lo, hi = CLEARANCE_WINDOW
    sched = tr.schedule
    for (t0, t1) in sorted(set(swing_windows(sched).values())):
        a, z = t0 + lo * (t1 - t0), t0 + hi * (t1 - t0)
        if height > 0:
            t = section_grid(np.unique(np.concatenate([[a, z], tr.knots[(tr.knots > a) & (tr.knots < z)]])), per_section)
        else:  # the same points, and the same grid on either side of the window
            t = section_grid(np.unique(np.concatenate([[t0, a, z, t1], tr.knots[(tr.knots > t0) & (tr.knots < t1)]])),
                             per_section)
            near_node = np.min(np.abs(t[:, None] - tr.t_nodes[None, :]), axis=1) < 1e-9
            t = t[(t > t0) & (t < t1) & ~near_node]
            if t.size == 0:
                continue
        phases = [sched.phases.index(sched.phase_at(x)) for x in t]
        side = next(s for s, c in sched.phases[phases[0]].contact.items() if c is Contact.NONE)
        off = 0 if side == "left" else 4
        Z = tr.corner_heights(t, phases)[off:off + 4, :]  # (4, len(t))
        nlp.add("swing clearance", Z, height, np.inf, t=np.repeat(t, 4),
                phase=[sched.phases[i].name for i in phases for _ in range(4)], unit="m")


def add_lateral_coordination(nlp: NLP, tr: Transcription, phases: list[str]) -> None:
    """Paper Eq. 9 exactly, over the whole of the named (single-support) phases: the spline of
    q_i - s q_j vanishes identically.  With continuity built in, that is all 5 coefficients of the
    first section and the top (continuity + 1 .. 4) coefficients of every later one, so no row
    repeats another."""
    ph_idx = [i for i, ph in enumerate(tr.schedule.phases) if ph.name in phases]
    secs = [k for k, p in enumerate(tr.section_phase) if p in ph_idx]
    if not secs:
        return
    c = tr.spline.continuity
    for i, j, s in lateral_pairs(tr.robot):
        h = tr.C[:, i] - s * tr.C[:, j]
        for n, k in enumerate(secs):
            first = n == 0 or secs[n - 1] != k - 1
            rows = range(5) if first else range(c + 1, 5)
            ph = tr.schedule.phases[tr.section_phase[k]]
            nlp.equal("lateral coordination", ca.vertcat(*[h[5 * k + m] for m in rows]), t=tr.knots[k],
                      phase=ph.name, unit="rad")


def local_wrench_rows(rows: Rows, r: Robot, w, side: str, c: Contact, margin: float, mu: float) -> None:
    """Normal force >= 0, friction pyramid and centre of pressure of a wrench (6,) in a foot's
    contact frame (foothold axes, about the sole centre when flat or the edge midpoint on an edge):
    all linear in it."""
    f, m = w[:3], w[3:]
    sole = r.legs[side].sole
    a, bb = sole.length / 2 - margin, sole.width / 2 - margin
    rows.add("normal force", f[2], 0.0, np.inf, unit="N")
    rows.add("friction", ca.vertcat(f[0] - mu * f[2], -f[0] - mu * f[2], f[1] - mu * f[2], -f[1] - mu * f[2]),
             -np.inf, 0.0, unit="N")
    lateral = ca.vertcat(m[0] - bb * f[2], -m[0] - bb * f[2])
    if c is Contact.FLAT:
        rows.add("centre of pressure", ca.vertcat(m[1] - a * f[2], -m[1] - a * f[2], lateral), -np.inf, 0.0,
                 unit="N m")
    else:  # the moment about the edge line is zero by construction: the CoP lies on the edge
        rows.add("centre of pressure", lateral, -np.inf, 0.0, unit="N m")


def add_wrench_grid(nlp: NLP, tr: Transcription, *, mu: float, per_section: int = 32) -> None:
    """The decision-variable foot's wrench is a spline in its contact frame, linear in x, and so
    are its normal force, friction and centre-of-pressure rows: they are imposed on a dense grid
    (``per_section`` points per section, offset from the knots) at the cost of linear rows only,
    and at the start of an interval where the wrench variable changes feet (there the wrench is
    fixed by continuity, not by a zero-load condition).  The CoP may reach the edge of the
    contact region (no margin: the safety margin is the ZMP's)."""
    starts = {j for _, j in tr.junctions(same_side=False)}
    joined = {j for _, j in tr.junctions(same_side=True)} | {i for i, _ in tr.junctions(same_side=True)}
    for i, iv in enumerate(tr.intervals):
        ks = [k for k in range(len(tr.knots) - 1) if iv.t0 - 1e-12 <= tr.knots[k] and tr.knots[k + 1] <= iv.t1 + 1e-12]
        # interval ends: where the variable changes feet, and where a run of double support starts
        # or ends without a zero-load condition (e.g. standing still); not where the same foot
        # changes contact state (there both regions' rows would be active at once)
        ends = []
        for t_end, first in ((iv.t0, True), (iv.t1, False)):
            open_end = not any(abs(tr.intervals[j].t1 - iv.t0) < 1e-12 for j in range(len(tr.intervals))) if first \
                else not any(abs(tr.intervals[j].t0 - iv.t1) < 1e-12 for j in range(len(tr.intervals)))
            if (first and i in starts) or (open_end and (i, float(t_end)) not in tr.unloaded and i not in joined):
                ends.append(t_end)
        t = np.concatenate([ends] + [
            tr.knots[k] + (tr.knots[k + 1] - tr.knots[k]) * (np.arange(per_section) + 0.5) / per_section for k in ks])
        W = tr.wrench(i, t)  # (len(t), 6)
        rows, w = Rows(), ca.SX.sym("w", 6)
        local_wrench_rows(rows, tr.robot, w, iv.side, iv.contact, 0.0, mu)
        f = ca.Function("wrench_rows", [w], [rows.stacked()[0]])
        nlp.add_mapped(rows, f.map(len(t))(W.T), t, iv.phase)
        # where the foot lands or leaves unloaded the wrench is zero and its CoP the limit of
        # m / f_z: the same rows on the wrench's rate there (leaving: minus the rate) keep that
        # limit inside the contact region, and the normal force growing from (or falling to) zero
        for t_end, sign in ((iv.t0, 1.0), (iv.t1, -1.0)):
            if (i, float(t_end)) in tr.unloaded:
                dW = sign * tr.wrench(i, t_end, 1)
                nlp.add_mapped(rows, f(dW.T), np.array([t_end]), iv.phase, time_power=1)


def add_wrench_junctions(nlp: NLP, tr: Transcription) -> None:
    """Where the wrench variable changes feet (interval i ends as j starts), the foot of i, now
    carrying what the dynamics leave, starts with the wrench its spline ended with: both feet's
    wrenches, and so the torques, are continuous."""
    for i, j in tr.junctions(same_side=False):
        t = tr.intervals[j].t0
        ph = tr.schedule.phases.index(next(p for p in tr.schedule.phases if p.name == tr.intervals[j].phase))
        out = tr.evaluate_nodes(np.array([t]), [ph])
        side = tr.intervals[i].side
        R = ca.reshape(out[f"sole_R_{side}"][:, 0], 3, 3)
        yaw_e = tr.frame(i)
        Rz = ca.DM(Foothold(side, 0.0, 0.0, float(yaw_e[0])).rotation())
        w = tr.wrench(i, t).T
        f = Rz @ w[:3]
        spline_world = ca.vertcat(f, Rz @ w[3:] + ca.cross(R @ ca.DM(yaw_e[1:]), f))
        nlp.equal("wrench continuity (feet swap)", (out[f"w_{side}"][:, 0] - spline_world) / tr.weight,
                  t=t, phase=tr.intervals[j].phase, unit="m g")


def edge_cop_rows(r: Robot, w, R, side: str, c: Contact, hold: Foothold, margin: float):
    """(moment about the edge line (1,), lateral CoP bounds (2,) <= 0) of a wrench (6,) about the
    sole centre, for a foot whose load sits on its heel or toe edge."""
    Rh = ca.DM(hold.rotation())
    f = Rh.T @ w[:3]
    e = R @ ca.DM(edge_point(r, side, c))
    me = Rh.T @ (w[3:] - ca.cross(e, w[:3]))  # moment about the edge midpoint, ground frame
    bb = r.legs[side].sole.width / 2 - margin
    return me[1], ca.vertcat(me[0] - bb * f[2], -me[0] - bb * f[2])


def add_wrench_rows(rows: Rows, r: Robot, w, R, side: str, c: Contact, hold: Foothold,
                    margin: float, mu: float) -> None:
    """Normal force >= 0, friction pyramid and centre of pressure in the contact region, in the
    foothold's ground frame."""
    Rh = ca.DM(hold.rotation())
    f = Rh.T @ w[:3]
    m = w[3:]
    sole = r.legs[side].sole
    rows.add("normal force", f[2], 0.0, np.inf, unit="N")
    rows.add("friction", ca.vertcat(f[0] - mu * f[2], -f[0] - mu * f[2], f[1] - mu * f[2], -f[1] - mu * f[2]),
             -np.inf, 0.0, unit="N")
    if c is Contact.FLAT:
        ml = Rh.T @ m
        a, bb = sole.length / 2 - margin, sole.width / 2 - margin
        rows.add("centre of pressure", ca.vertcat(ml[1] - a * f[2], -ml[1] - a * f[2], ml[0] - bb * f[2],
                                                  -ml[0] - bb * f[2]), -np.inf, 0.0, unit="N m")
    else:
        about_edge, lateral = edge_cop_rows(r, w, R, side, c, hold, margin)
        rows.equal("edge moment", about_edge, unit="N m")
        rows.add("centre of pressure", lateral, -np.inf, 0.0, unit="N m")
