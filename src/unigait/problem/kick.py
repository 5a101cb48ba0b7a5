"""The ball kick (paper Sect. 6.2, Eqs. 25-31) on the shared gait machinery.

Boundary constraints: standing at rest at t1 and t7 (Eqs. 25, 31); the stable posture q_stable at
t2 and t6 at rest (Eqs. 26, 30), found by the optimiser (q(t2) = q(t6) as equalities, not typed
in); the kicking ankle at H_max with the whole robot at rest at t3 (Eq. 27); the toe at the ball
with speed v_max along x at t4 (Eq. 28); at x_max with zero x speed at t5 (Eq. 29); the foot lands
flat and at rest at t6.  Same path constraints and cost as every gait.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from unigait.gait.kick import check_kick, kick_schedule
from unigait.gait.params import KickParams
from unigait.gait.schedule import Schedule
from unigait.problem import terms
from unigait.problem.base import GaitProblem
from unigait.problem.guess import Pchip, fit_joint_guess, wrench_guess
from unigait.problem.nodes import NodeFunctions
from unigait.problem.sequence import JointState, standing_posture
from unigait.robot import Robot


class KickProblem(GaitProblem):
    """Build (not solve) the kick of ``robot`` with parameters ``params``."""

    kind = "kick"
    fixed_ends = (True, True)
    # the stable posture at rest (q(t2) = q(t6), rates and accelerations zero) and the rest at
    # H_max repeat parts of the lateral coordination (Eq. 9) exactly: IPOPT's dependency detector
    # drops those rows at the start (measured: 95 iterations, 27 s; without it 295 iterations;
    # 61 iterations since the lifting and landing foot's contacts take the coordinated form)
    ipopt_options = {"dependency_detector": "mumps"}
    # with B-spline parameters, or with the repeated linear rows dropped, IPOPT reaches the
    # kick's optimum (cost 261.44 in about 40 iterations) but its dual infeasibility then stalls
    # for hundreds of iterations (the kick's repeated rows include nonlinear ones: the foot's
    # contact at t2 and t6 with q(t6) = q(t2)); measured: power basis, all rows: 95 iterations
    spline_basis = "power"
    drop_dependent_rows = False
    # the ball's x, the kick speed and the follow-through are rows' values: a re-plan of them
    # solves the same NLP (``GaitProblem.with_params``)
    value_fields = ("ball_x", "kick_speed", "follow_through")

    def __init__(self, robot: Robot, params: KickParams, *, nodefns: NodeFunctions | None = None):
        check_kick(robot, params)
        self.q0: np.ndarray | None = None
        schedule = kick_schedule(robot, params)
        super().__init__(robot, params, schedule, nodefns=nodefns)

    def schedule_for(self, params: KickParams) -> Schedule:
        check_kick(self.robot, params)
        return kick_schedule(self.robot, params)

    def row_values(self, params: KickParams) -> dict[str, float]:
        return {"toe at the ball (x)": params.ball_x, "kick speed (x)": params.kick_speed,
                "toe at x_max (x)": params.ball_x + params.follow_through}

    def toe(self, t: float, phase: str):
        """Kicking toe-edge midpoint: position (3,), velocity (3,) [m, m/s] (MX) at t."""
        ph = self.phase(phase)
        side = self.schedule.swing
        no, mo = self.bc.at(t, ph)
        R = terms.sole_R(no, side)
        e = R @ ca.DM(terms.edge_point(self.robot, side, terms.Contact.TOE))
        tw = mo[f"twist_{side}"]
        return no[f"sole_p_{side}"] + e, tw[:3] + ca.cross(tw[3:], e)

    def boundary(self) -> None:
        p, r, tr, bc, s = self.params, self.robot, self.tr, self.bc, self.schedule
        ev, kick = s.events, s.swing
        self.q0 = standing_posture(r, self.fns, p)
        rest = JointState.at_rest(self.q0)
        ph = {x.name: x for x in s.phases}
        bc.state(ev["t1_standing"], ph["shift"], rest.q, rest.dq, rest.ddq, "standing (t1)")  # Eq. 25
        bc.state(ev["t7_standing"], ph["back"], rest.q, rest.dq, rest.ddq, "standing (t7)")  # Eq. 31
        t2, t6 = ev["t2_stable"], ev["t6_stable"]
        # Eqs. 26, 30: one stable posture, at rest, chosen by the optimiser
        self.nlp.equal("stable posture repeats (t6 = t2)", tr.joints(t6, 0).T - tr.joints(t2, 0).T, t=t6,
                       phase="back", unit="rad")
        for t, name in ((t2, "lift"), (t6, "back")):
            for d, unit in ((1, "rad/s"), (2, "rad/s^2")):
                self.nlp.equal(f"stable posture at rest ({['', 'rates', 'accelerations'][d]})", tr.joints(t, d).T,
                               t=t, phase=name, unit=unit, time_power=d)
        # the foot leaves the ground flat and unloaded at t2 (at rest: all joint rates are zero);
        # like its landing at t6 (the path's contact rows at the start of 'back'), in the form
        # that does not repeat the lateral coordination (terms.contact_residual)
        co = kick in terms.coordinated_sides(s, ph["shift"], "end", p.lateral_coordination)
        bc.contact(kick, t2, ph["shift"], coordinated=co)
        bc.unloaded("shift", t2, "kicking", ph["shift"])
        # Eq. 27: H_max with the robot at rest
        t3 = ev["t3_lifted"]
        _, mo = bc.at(t3, ph["swing"])
        self.nlp.equal("lift height", mo[f"ankle_p_{kick}"][2] - (terms.ankle_height(r, kick) + p.lift_height),
                       t=t3, phase="swing", unit="m")
        self.nlp.equal("at rest at H_max (rates)", tr.joints(t3, 1).T, t=t3, phase="swing", unit="rad/s", time_power=1)
        # Eq. 28: toe at the ball with v_max along x;  Eq. 29: x_max with zero x speed
        # (the ball, the speed and x_max in the rows' values: ``row_values``)
        values = self.row_values(p)
        pt, vt = self.toe(ev["t4_ball"], "brake")
        self.nlp.equal("toe at the ball (x)", pt[0], values["toe at the ball (x)"], t=ev["t4_ball"], phase="brake",
                       unit="m")
        self.nlp.equal("kick speed (x)", vt[0], values["kick speed (x)"], t=ev["t4_ball"], phase="brake", unit="m/s")
        pt, vt = self.toe(ev["t5_x_max"], "return")
        self.nlp.equal("toe at x_max (x)", pt[0], values["toe at x_max (x)"], t=ev["t5_x_max"], phase="return",
                       unit="m")
        self.nlp.equal("toe at rest along x at x_max", vt[0], t=ev["t5_x_max"], phase="return", unit="m/s")
        # the foot lands flat (its contact rows at the start of 'back') and unloaded at t6
        bc.unloaded("back", t6, "landing", ph["back"])

    # ------------------------------------------------------------------ guess
    def initial_guess(self) -> np.ndarray:
        """IK along a pelvis path over the stance foot and a kicking-foot path through the lift,
        ball and x_max points; spline fits."""
        p, r, s, tr = self.params, self.robot, self.schedule, self.tr
        ev, kick, stance = s.events, s.swing, s.stance
        hold_k, hold_s = s.phases[0].footholds[kick], s.phases[0].footholds[stance]
        half = r.legs[kick].sole.length / 2
        z0 = terms.standing_base_height(r) - p.squat - 0.01
        base = Pchip([ev["t1_standing"], ev["t2_stable"], ev["t6_stable"], ev["t7_standing"]],
                                 [0.0, 0.8 * hold_s.y, 0.8 * hold_s.y, 0.0])
        keys_t = [ev["t2_stable"], ev["t3_lifted"], ev["t4_ball"], ev["t5_x_max"], ev["t6_stable"]]
        keys_x = [hold_k.x, hold_k.x - 0.02, p.ball_x - half, p.ball_x + p.follow_through - half, hold_k.x]
        keys_z = [0.0, p.lift_height, 0.02, 0.03, 0.0]
        fx, fz = Pchip(keys_t, keys_x), Pchip(keys_t, keys_z)

        def targets(t: float):
            ph = s.phase_at(t)
            b = (np.eye(3), np.array([0.0, float(base(t)), z0]))
            if ph.contact[kick].value == "none":
                sole = (np.eye(3), np.array([float(fx(t)), hold_k.y, float(fz(t))]))
            else:
                sole = (np.eye(3), np.array([hold_k.x, hold_k.y, 0.0]))
            return stance, np.array([hold_s.x, hold_s.y, hold_s.yaw]), b, sole

        C = fit_joint_guess(tr, targets, self.q0)
        W = wrench_guess(tr, s)
        return self.tr.pack(C, W)
