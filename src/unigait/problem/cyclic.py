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

from unigait.gait.params import CyclicParams
from unigait.gait.reach import check_cyclic_reach
from unigait.gait.schedule import Contact, Schedule, cyclic_schedule
from unigait.problem import terms
from unigait.problem.base import GaitProblem
from unigait.problem.guess import (bent_posture, fit_joint_guess, pitched_about_edge, rolling_sole, rot_y,
                                   smoothstep, wrench_guess)
from unigait.problem.nodes import NodeFunctions
from unigait.robot import Robot
from unigait.solve import MUMPS_AMD


class CyclicProblem(GaitProblem):
    """Build (not solve) the cyclic step of ``robot`` with parameters ``params``."""

    kind = "cyclic"
    ipopt_options = MUMPS_AMD  # about half the factorisation flops (unigait.solve.MUMPS_AMD)
    # torque limits and the wrench rows of the foot that carries what the dynamics leave are dense
    # (each depends on every joint at its node: 40 % of the Jacobian's nonzeros in 2522 rows) and
    # inactive at the presets' optima; left out of the first solve, checked after it (measured:
    # dynamic 22 iterations, 0.71 s, against 26 and 1.39 s; static 43 and 1.65 s against 46 and
    # 3.4 s; the same optima)
    screened_rows = ("torque limit", "friction", "centre of pressure", "normal force")
    # a warm re-plan's two-sided rows far from their bounds (most of them joint velocity limits)
    # left out too: the dynamic preset after +10 % speed 3395 -> 965 rows, IPOPT's own work 5.2
    # -> 3.6 ms per iteration; over 16 guesses perturbed at rounding level, interleaved, the
    # re-plan 128.5 -> 118.7 ms in all (14.88 -> 16.38 iterations), the static one 166.7 ->
    # 134.0 ms (19.44 -> 18.38).  Not for the start and stop gaits: from their guesses the first
    # solve broke 41 left-out velocity limits by up to 5.2 rad/s, and three rounds took 49
    # iterations instead of 13
    warm_screened = True
    # a warm re-plan's Hessian evaluated at every third iteration (the steps of the others from
    # one up to two iterates old).  Over 16 guesses perturbed at rounding level, interleaved:
    # the dynamic preset after +10 % speed 128.7 -> 109.7 ms in all against every second
    # iteration (17.38 -> 16.06 iterations), the static one 76.5 -> 65.5 ms (14.06 -> 13.50);
    # every iteration was 100.8 and 150.6 ms where every second took 89.5 and 102.8.  Over 16
    # other re-plans (dynamic 0.3-0.52 m/s and static 0.12-0.18 m/s, +-10 % speed, 3-4 guesses
    # each, interleaved; most of them two screening rounds) about the same as every second
    # iteration: sums of medians 4497 -> 4385 ms and 3078 -> 3095 ms in two runs, no warm start
    # given up; ``benchmarks/solve.py --replans --lags 2 3`` (those re-plans, 3 guesses each):
    # 3917 -> 3572 ms.  Single re-plans move both ways (0.52 -> 0.56 m/s in ``plan cyclic
    # --sweep``: 69 against 108 iterations in one chain, 97 against 42 from another plan)
    warm_hessian_every = 3
    # every duration is a share of the period: another speed stretches the schedule in time
    retime_fields = ("speed",)
    # the step height is the apex row's value (``row_values``)
    value_fields = ("step_height",)

    def __init__(self, robot: Robot, params: CyclicParams, *, nodefns: NodeFunctions | None = None,
                 lifted: bool = True):
        check_cyclic_reach(robot, params.step_length, params.step_height, params.squat)
        super().__init__(robot, params, cyclic_schedule(robot, params), nodefns=nodefns, lifted=lifted)

    def schedule_for(self, params: CyclicParams) -> Schedule:
        check_cyclic_reach(self.robot, params.step_length, params.step_height, params.squat)
        return cyclic_schedule(self.robot, params)

    def row_values(self, params: CyclicParams) -> dict[str, float]:
        return {"apex height": terms.ankle_height(self.robot, self.schedule.swing) + params.step_height}

    def boundary(self) -> None:
        p, r, tr, nlp, s, bc = self.params, self.robot, self.tr, self.nlp, self.schedule, self.bc
        ev = s.events
        st, sw = s.stance, s.swing
        P = ca.DM(r.mirror_matrix())
        T = ev["end"]
        for d, unit in ((0, "rad"), (1, "rad/s"), (2, "rad/s^2")):
            nlp.equal("periodicity (mirror)", tr.joints(T, d).T - P @ tr.joints(0.0, d).T, t=T, phase="ds_toe", unit=unit,
                      time_power=d)
        ph = {k: s.phases[min(s.phases.index(s.phase_at(ev[k])), len(s.phases) - 1)]
              for k in ("swing_apex", "heel_strike", "front_flat", "rear_heel_off", "end")}
        bc.apex(sw, ev["swing_apex"], ph["swing_apex"], self.row_values(p)["apex height"])  # Eq. 2
        bc.heel_strike(sw, ev["heel_strike"], ph["heel_strike"], p.heel_strike_angle)  # Eq. 3
        bc.unloaded("ds_heel", ev["heel_strike"], "landing", ph["heel_strike"])
        bc.at_rest(sw, ev["front_flat"], ph["front_flat"], "front")  # Eq. 4
        # Eq. 5: rear heel off (anchor is the front foot from here on)
        bc.flat(st, ev["rear_heel_off"], ph["rear_heel_off"], "rear")
        bc.at_rest(st, ev["rear_heel_off"], ph["rear_heel_off"], "rear")
        # Eq. 1 (by the mirror) and Eq. 6: the end
        bc.toe_off(st, T, ph["end"], p.toe_off_angle)
        assert tr.intervals[tr.interval_index("ds_toe")].side == st  # the rear toe carries the variable
        bc.unloaded("ds_toe", T, "rear", ph["end"])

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

        C = fit_joint_guess(tr, targets, bent_posture(r))
        W = wrench_guess(tr, s)
        return self.tr.pack(C, W)
