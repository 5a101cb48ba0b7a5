"""The cyclic walking step (paper Sects. 2, 4, 5) as a named NLP.

Boundary constraints at the six instants (Eqs. 1-6), written without duplicating what the path
contacts already impose at those instants:
  toe-off / end  the end state is the start mirrored one step ahead (q, dq and ddq, so torque is
                 continuous into the next step); the rear sole pitched by q_b rolling on its toe
                 with zero edge velocity (Eq. 1, imposed at the end where the rear foot still
                 touches: by the mirror it holds at the start);
  swing apex     swing ankle at H_foot + H_step with zero vertical velocity (Eq. 2);
  heel strike    swing sole pitched by -q_f, its heel edge at rest (Eq. 3); front wrench zero;
  front flat     swing sole at rest, zero acceleration (Eq. 4); its wrench C2 through the change
                 from heel edge to flat, so the load is still on the heel edge as it lands flat;
  rear heel off  rear sole flat, at rest, zero acceleration (Eq. 5), so the base is the same
                 whichever foot anchors it;
  end            rear foot wrench zero (it leaves the ground unloaded).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from unigait.errors import ParameterError
from unigait.gait.params import CyclicParams
from unigait.gait.reach import check_cyclic_reach
from unigait.gait.schedule import Contact, Schedule, cyclic_schedule
from unigait.model.model import SymbolicModel
from unigait.problem import terms
from unigait.problem.guess import (bent_posture, fit_joint_guess, pitched_about_edge, rolling_sole, rot_y,
                                   smoothstep, wrench_guess)
from unigait.problem.nlp import NLP
from unigait.problem.nodes import NodeFunctions
from unigait.problem.transcription import Transcription
from unigait.robot import Robot


class CyclicProblem:
    """Build (not solve) the cyclic step of ``robot`` with parameters ``params``."""

    kind = "cyclic"

    def __init__(self, robot: Robot, params: CyclicParams, *, nodefns: NodeFunctions | None = None,
                 lifted: bool = True):
        """lifted: register the node functions' evaluations (``unigait.problem.lifting``) instead
        of inlining them, so ``unigait.oracle`` can derive the problem fast; the NLP is the same."""
        self.robot, self.params = robot, params
        check_cyclic_reach(robot, params.step_length, params.step_height, params.squat)
        need = robot.legs["left"].sole.width + params.foot_gap
        if params.foot_distance < need:
            raise ParameterError(
                f"foot_distance = {params.foot_distance} m leaves less than foot_gap = {params.foot_gap} m "
                f"between the soles ({robot.legs['left'].sole.width} m wide): use foot_distance >= {need:.3f} m"
            )
        self.fns = nodefns or NodeFunctions(SymbolicModel(robot))
        self.schedule: Schedule = cyclic_schedule(robot, params)
        s = self.schedule
        sections = {"ssp_rise": params.sections, "ssp_fall": params.sections,
                    "ds_heel": params.ds_sections, "ds_flat": params.ds_sections, "ds_toe": params.ds_sections}
        # contact equalities inside each double-support sub-phase: as many as a C2 quartic spline
        # of S sections has free parameters per component (2 S + 3) less the conditions its ends
        # already put on the contact (heel: position and rest at strike, position, rest and no
        # acceleration at flat = 5; flat: 3 + 3 = 6; toe: 3 at heel-off + position and rest = 5)
        S = params.ds_sections
        contact_nodes = {"ds_heel": 2 * S + 3 - 5, "ds_flat": 2 * S + 3 - 6, "ds_toe": 2 * S + 3 - 5}
        self.tr = Transcription(robot, s, self.fns, sections=sections, gl_points=params.nodes,
                                contact_nodes=contact_nodes, lifted=lifted)
        self.nlp = NLP(self.tr.x, lifting=self.tr.lifting)
        self._build()

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        p, r, tr, nlp, s = self.params, self.robot, self.tr, self.nlp, self.schedule
        for name, expr in tr.continuity():
            nlp.equal(name, expr, t=0.0, phase="all")
        terms.add_limits(nlp, tr)

        def rows_of(rows, ph, out, q, where, given):
            # the wrench-variable foot's rows are on the dense grid (add_wrench_grid)
            terms.path_rows(rows, r, ph, out, q, where, squat=p.squat, zmp_margin=p.zmp_margin,
                            friction=p.friction, foot_gap=p.foot_gap, skip_wrench=(given,) if given else ())

        def integrand(ph, out, iv):
            # Eq. 16/19: tau^T tau plus wrench_weight * u^T u in double support.  The paper's u is
            # the wrench of the foot that closes the chain, unweighted; with forces of ~100 N that
            # term dominates, keeps the landing foot unloaded and moves the weight in the last
            # milliseconds.  Both feet's wrenches, weighted, share the load smoothly instead.
            L = ca.dot(out["tau"], out["tau"])
            if iv is not None:
                for side in ("left", "right"):
                    L = L + p.wrench_weight * ca.dot(out[f"w_{side}"], out[f"w_{side}"])
            return L

        nlp.minimize(tr.map_phases(nlp, rows_of, integrand))
        terms.add_wrench_grid(nlp, tr, mu=p.friction)
        terms.add_wrench_junctions(nlp, tr)
        if p.lateral_coordination:
            terms.add_lateral_coordination(nlp, tr, ["ssp_rise", "ssp_fall"])
        self._boundary()

    def _boundary(self) -> None:
        p, r, tr, nlp, s = self.params, self.robot, self.tr, self.nlp, self.schedule
        ev = s.events
        st, sw = s.stance, s.swing
        P = ca.DM(r.mirror_matrix())
        T = ev["end"]
        for d, unit in ((0, "rad"), (1, "rad/s"), (2, "rad/s^2")):
            nlp.equal("periodicity (mirror)", tr.joints(T, d).T - P @ tr.joints(0.0, d).T, t=T, phase="ds_toe", unit=unit)
        names = ["swing_apex", "heel_strike", "front_flat", "rear_heel_off", "end"]
        times = np.array([ev[k] for k in names])
        phases = [min(s.phases.index(s.phase_at(t)), len(s.phases) - 1) for t in times]
        mo = tr.evaluate_nodes(times, phases, motion=True)
        no = tr.evaluate_nodes(times, phases)
        col = {k: i for i, k in enumerate(names)}
        cols = lambda out, j: {k: v[:, j] for k, v in out.items()}
        at = lambda k: {"t": ev[k], "phase": s.phases[phases[col[k]]].name}
        # Eq. 2: apex
        H = terms.ankle_height(r, sw) + p.step_height
        j = col["swing_apex"]
        nlp.equal("apex height", mo[f"ankle_p_{sw}"][2, j] - H, unit="m", **at("swing_apex"))
        nlp.equal("apex vertical velocity", mo[f"ankle_v_{sw}"][2, j], unit="m/s", **at("swing_apex"))
        # Eq. 3: heel strike
        j = col["heel_strike"]
        R = terms.sole_R(cols(no, j), sw)
        nlp.equal("heel strike angle", -R[2, 0] + np.sin(p.heel_strike_angle), unit="-", **at("heel_strike"))
        nlp.equal("heel strike at rest", terms.rolling_velocity(r, mo[f"twist_{sw}"][:, j], R, sw, Contact.HEEL),
                  unit="m/s", **at("heel_strike"))
        w0 = tr.wrench(tr.interval_index("ds_heel"), ev["heel_strike"])
        nlp.equal("landing foot unloaded", w0.T / tr.weight, unit="m g", **at("heel_strike"))
        # Eq. 4: front foot flat and at rest
        j = col["front_flat"]
        nlp.equal("front foot at rest", mo[f"twist_{sw}"][:, j], unit="m/s", **at("front_flat"))
        nlp.equal("front foot no acceleration", mo[f"dtwist_{sw}"][:, j], unit="m/s^2", **at("front_flat"))
        # Eq. 5: rear heel off (anchor is the front foot from here on)
        j = col["rear_heel_off"]
        R = terms.sole_R(cols(no, j), st)
        nlp.equal("rear foot flat at heel off", R[2, 0], unit="-", **at("rear_heel_off"))
        nlp.equal("rear foot at rest", mo[f"twist_{st}"][:, j], unit="m/s", **at("rear_heel_off"))
        nlp.equal("rear foot no acceleration", mo[f"dtwist_{st}"][:, j], unit="m/s^2", **at("rear_heel_off"))
        # Eq. 1 (by the mirror) and Eq. 6: the end
        j = col["end"]
        R = terms.sole_R(cols(no, j), st)
        nlp.equal("toe-off angle", -R[2, 0] - np.sin(p.toe_off_angle), unit="-", **at("end"))
        nlp.equal("toe-off at rest", terms.rolling_velocity(r, mo[f"twist_{st}"][:, j], R, st, Contact.TOE),
                  unit="m/s", **at("end"))
        i_toe = tr.interval_index("ds_toe")
        assert tr.intervals[i_toe].side == st  # the rear foot rolls on its toe: its wrench is the variable
        nlp.equal("rear foot unloaded", tr.wrench(i_toe, T).T / tr.weight, unit="m g", **at("end"))

    # ------------------------------------------------------------------ guess
    def initial_guess(self) -> np.ndarray:
        """x0 from inverse kinematics along target base and foot paths between the boundary postures."""
        p, r, s, tr = self.params, self.robot, self.schedule, self.tr
        T = p.period
        t_ssp = s.events["heel_strike"]
        half = r.legs[s.swing].sole.length / 2
        x0 = -p.speed * t_ssp / 2
        ys = s.phases[0].footholds[s.stance].y
        z0 = terms.standing_base_height(r) - p.squat - 0.01
        rear, front = s.footholds[0], s.footholds[2]

        def targets(t: float):
            ph = s.phase_at(t)
            base = (np.eye(3), np.array([x0 + p.speed * t, 0.6 * ys * np.cos(np.pi * (t - t_ssp / 2) / T), z0]))
            anchor = ph.footholds[ph.anchor]
            mover = s.stance if ph.anchor == s.swing else s.swing
            u = (t - ph.t0) / ph.duration
            if ph.contact[mover] is Contact.NONE:
                tau = t / t_ssp
                Ra, ca_ = pitched_about_edge(rear, np.array([half, 0, 0]), p.toe_off_angle)
                Rb, cb = pitched_about_edge(front, np.array([-half, 0, 0]), -p.heel_strike_angle)
                sm = smoothstep(tau)
                expo = np.log(0.5) / np.log(p.apex_timing)
                pitch = p.toe_off_angle + (-p.heel_strike_angle - p.toe_off_angle) * sm
                c = ca_ + (cb - ca_) * sm + np.array([0, 0, p.step_height * np.sin(np.pi * tau**expo)])
                sole = (front.rotation() @ rot_y(pitch), c)
            elif ph.contact[mover] is Contact.HEEL:
                sole = rolling_sole(ph, mover, u, -p.heel_strike_angle, 0.0, half)
            elif ph.contact[mover] is Contact.TOE:
                sole = rolling_sole(ph, mover, u, 0.0, p.toe_off_angle, half)
            else:
                h = ph.footholds[mover]
                sole = (h.rotation(), np.array([h.x, h.y, 0.0]))
            return ph.anchor, np.array([anchor.x, anchor.y, anchor.yaw]), base, sole

        C = fit_joint_guess(tr, targets, bent_posture(tr))
        W = wrench_guess(tr, s)
        return np.concatenate([C.ravel(order="F")] + [w.ravel(order="F") for w in W])
