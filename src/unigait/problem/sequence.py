"""Start and stop gaits (paper Sect. 6.1, Eqs. 21-24): a few steps between two fixed joint states.

A ``SequenceProblem`` is a step sequence (``unigait.gait.sequence``) with the joint state fixed at
its start and end (angles, rates and accelerations: the standing posture at rest, or the cyclic
gait's state at toe-off, so torque is continuous where the pieces meet) and, at every step, the
same boundary constraints as the cyclic step: apex, heel strike, front foot flat and at rest, rear
heel off, toe-off, feet landing and leaving unloaded.  No periodicity.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from unigait.gait.params import CyclicParams
from unigait.gait.schedule import Contact, Foothold, Schedule
from unigait.problem import terms
from unigait.problem.base import GaitProblem
from unigait.problem.boundary import set_state, state_row_names
from unigait.problem.guess import (Pchip, bent_posture, blend_joint_guess, fit_joint_guess, pitched_about_edge,
                                   rolling_sole, rot_y, smoothstep, wrench_guess)
from unigait.problem.ik import PoseIK
from unigait.problem.nodes import NodeFunctions
from unigait.robot import Robot
from unigait.solution import Solution
from unigait.solve import MUMPS_AMD


@dataclass(frozen=True)
class JointState:
    """q, dq, ddq (n,) each [rad, rad/s, rad/s^2]."""

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray

    @classmethod
    def at_rest(cls, q: np.ndarray) -> JointState:
        z = np.zeros_like(np.asarray(q, dtype=float))
        return cls(np.asarray(q, dtype=float), z, z.copy())


def standing_posture(robot: Robot, fns: NodeFunctions, params: CyclicParams, x: float = 0.0) -> np.ndarray:
    """q0 [rad]: both soles flat side by side at x, y = +-foot_distance/2, the pelvis ``squat``
    below its straight-leg height (knees bent, away from the singularity), torso upright, and the
    CoM over the centre of the two soles (found by moving the pelvis forward or back)."""
    ik = PoseIK(fns.model)
    half = params.foot_distance / 2
    z = terms.standing_base_height(robot) - params.squat
    node = fns.node("left", "right")
    bx, q = x, bent_posture(robot)
    for _ in range(8):
        q = ik.solve("left", np.array([x, half, 0.0]), (np.eye(3), np.array([bx, 0.0, z])),
                     (np.eye(3), np.array([x, -half, 0.0])), q, lower=robot.lower, upper=robot.upper)
        out = node(q, np.zeros(robot.n), np.zeros(robot.n), np.zeros(6), [x, half, 0.0], np.zeros(4))
        com_x = float(np.array(out[4]).ravel()[0])
        if abs(com_x - x) < 1e-9:
            break
        bx -= com_x - x
    return q


class SequenceProblem(GaitProblem):
    """Steps of ``schedule`` from joint state ``first`` to ``last`` (see the module docstring)."""

    kind = "sequence"
    fixed_ends = (True, True)
    # a foot lifting flat into single support (or landing flat from it) repeated the lateral
    # coordination (Eq. 9) in its roll and, to first order, its lateral position, so the equality
    # Jacobian was rank-deficient at the optimum; IPOPT needed a constant regularisation of it
    # ("perturb_always_cd") and then crawled (paper walk: start 181 iterations, stop 95).  Those
    # rows now take the coordinated form (``terms.contact_residual``) and the Jacobian is regular:
    # start 70, stop 46 (92 and 44 with the clearance grid), both to the full tolerance, with no
    # regularisation; MUMPS as for the cyclic step (unigait.solve.MUMPS_AMD): 26.1 -> 18.4 s and
    # 9.0 -> 6.5 s
    ipopt_options = MUMPS_AMD
    # the angle limits on the control values are tighter than the grid where a start or stop
    # crouches near a limit: the start gait then took 973 iterations instead of 237
    hull_angle_limits = False

    def __init__(self, robot: Robot, params: CyclicParams, schedule: Schedule, first: JointState | None,
                 last: JointState | None, *, heights: dict[int, float], nodefns: NodeFunctions | None = None,
                 lifted: bool = True, joins: tuple[Solution, str] | None = None):
        """joins: (the cyclic step, "end" or "start") when this sequence ends in the cyclic step's
        toe-off state (a start gait: its last period is then guessed as the mirrored cyclic step,
        the step before it in a walk) or begins there (a stop gait: its first period as the
        cyclic step), blended over that step's single support into the IK guess
        (``initial_guess``).  first or last None: that state is not known yet and is given
        later (``set_ends``), before the guess and the solve.  No row's expression depends on
        the states (they are in the bounds), so the problem and its solver's derivatives can be
        built first: a walk builds its start gait while the cyclic step is solved."""
        if joins is not None and joins[1] not in ("start", "end"):
            raise ValueError(f"joins[1] = {joins[1]!r}: must be 'start' or 'end'")
        self.first, self.last, self.heights, self.joins = first, last, heights, joins
        super().__init__(robot, params, schedule, nodefns=nodefns, lifted=lifted)

    def rebuilt(self, params: CyclicParams) -> GaitProblem:
        raise NotImplementedError("a sequence (start, stop or walk piece) is built from its schedule and end states: "
                                  "plan it again with unigait.walk")

    def drop_options(self) -> dict:
        # the fixed states are kept over rows they repeat, so set_ends finds each whole; without
        # both states every dependent row goes, and the solve checks the dropped rows after
        return {"first": state_row_names("start state") + state_row_names("end state"),
                "consistency": None if self.first is None or self.last is None else 1e-7}

    def set_ends(self, first: JointState | None = None, last: JointState | None = None,
                 joins: tuple[Solution, str] | None = None) -> None:
        """Give the start or end state (and the cyclic step ``joins``) of a problem built
        without them (see ``__init__``); the rows and the solver's derivatives stay as built."""
        for what, st in (("start state", first), ("end state", last)):
            if st is not None:
                set_state(self.nlp, what, st.q, st.dq, st.ddq)
        self.first = first if first is not None else self.first
        self.last = last if last is not None else self.last
        self.joins = joins if joins is not None else self.joins

    def _steps(self) -> list[int]:
        return sorted({int(m.group(1)) for k in self.schedule.events if (m := re.match(r"s(\d+)\.", k))})

    def boundary(self) -> None:
        p, r, s, bc = self.params, self.robot, self.schedule, self.bc
        ev = s.events
        phases = {ph.name: ph for ph in s.phases}
        for t, ph, st, what in ((s.t0, s.phases[0], self.first, "start state"), (s.t1, s.phases[-1], self.last, "end state")):
            bc.state(t, ph, *((st.q, st.dq, st.ddq) if st is not None else (None,) * 3), what)
        if s.phases[-1].kind == "ds_toe":  # ends at a toe-off: the rear foot leaves unloaded
            bc.unloaded(s.phases[-1].name, s.t1, "rear", s.phases[-1])
        for k in self._steps():
            rise, fall = phases[f"s{k}.ssp_rise"], phases[f"s{k}.ssp_fall"]
            sw = next(side for side, c in rise.contact.items() if c is Contact.NONE)
            sp = "right" if sw == "left" else "left"
            t_lift = ev[f"s{k}.lift"]
            before = next((ph for ph in s.phases if abs(ph.t1 - t_lift) < 1e-12), None)
            if before is not None:  # the foot leaves the ground inside this piece
                if before.kind == "ds_toe":  # Eq. 1
                    bc.toe_off(sw, t_lift, before, p.toe_off_angle)
                    bc.contact(sw, t_lift, before)
                else:  # lifts flat from standing: at rest, zero acceleration
                    co = sw in terms.coordinated_sides(s, before, "end", p.lateral_coordination)
                    bc.at_rest(sw, t_lift, before, "lifting", coordinated=co)
                    bc.contact(sw, t_lift, before, coordinated=co)
                bc.unloaded(before.name, t_lift, "lifting", before)
            bc.apex(sw, ev[f"s{k}.apex"], fall, terms.ankle_height(r, sw) + self.heights[k])  # Eq. 2
            t_td = ev[f"s{k}.touchdown"]
            if f"s{k}.ds_heel" in phases:
                heel = phases[f"s{k}.ds_heel"]
                bc.heel_strike(sw, t_td, heel, p.heel_strike_angle)  # Eq. 3
                bc.unloaded(heel.name, t_td, "landing", heel)
                flat = phases[f"s{k}.ds_flat"]
                bc.at_rest(sw, ev[f"s{k}.front_flat"], flat, "front")  # Eq. 4
            else:  # lands flat, at rest
                flat = phases[f"s{k}.ds_flat"]
                co = sw in terms.coordinated_sides(s, flat, "start", p.lateral_coordination)
                bc.at_rest(sw, t_td, flat, "landing", coordinated=co)
                bc.unloaded(flat.name, t_td, "landing", flat)
            if f"s{k}.ds_toe" in phases:  # Eq. 5: rear heel off
                toe = phases[f"s{k}.ds_toe"]
                bc.flat(sp, ev[f"s{k}.rear_heel_off"], toe, "rear")
                bc.at_rest(sp, ev[f"s{k}.rear_heel_off"], toe, "rear")

    # ------------------------------------------------------------------ guess
    def initial_guess(self) -> np.ndarray:
        """IK along a pelvis path through the start and end states' pelvis positions, swaying
        over each stance foot, and the moving foot's arcs and rolls; then spline fits."""
        if self.first is None or self.last is None:
            raise ValueError("the start or end state is not set yet (SequenceProblem.set_ends)")
        p, r, s, tr = self.params, self.robot, self.schedule, self.tr
        half = {side: r.legs[side].sole.length / 2 for side in ("left", "right")}
        z0 = terms.standing_base_height(r) - p.squat - 0.01
        b0, b1 = self.base_position(self.first, s.phases[0]), self.base_position(self.last, s.phases[-1])
        keys_t, keys_xy = [s.t0], [b0[:2]]
        for ph in s.phases:
            if ph.kind == "ssp_fall":
                st = ph.footholds[ph.anchor]
                keys_t.append(ph.t0)
                keys_xy.append(np.array([st.x, 0.6 * st.y]))
        keys_t.append(s.t1)
        keys_xy.append(b1[:2])
        keys_xy = np.array(keys_xy)
        path = Pchip(np.array(keys_t), keys_xy)
        hold_of = {}  # swing foot: origin and target footholds and times per step
        for ph in s.phases:
            if ph.kind == "ssp_rise":
                k = ph.name.split(".")[0]
                sw = next(side for side, c in ph.contact.items() if c is Contact.NONE)
                nxt = s.phases[s.phases.index(ph) + 2]
                prev = s.phases[s.phases.index(ph) - 1] if s.phases.index(ph) > 0 else None
                hold_of[k] = (sw, ph.footholds[sw], nxt.footholds[sw], ph.t0, nxt.t0,
                              prev is not None and prev.kind == "ds_toe", nxt.kind == "ds_heel")

        def targets(t: float):
            ph = s.phase_at(t)
            xy = path(t)
            base = (np.eye(3), np.array([xy[0], xy[1], z0]))
            anchor = ph.footholds[ph.anchor]
            mover = "right" if ph.anchor == "left" else "left"
            u = (t - ph.t0) / ph.duration
            c = ph.contact[mover]
            if c is Contact.NONE:
                sw, a, b, ta, tb, toe, heel = hold_of[ph.name.split(".")[0]]
                tau = (t - ta) / (tb - ta)
                pa = p.toe_off_angle if toe else 0.0
                pb = -p.heel_strike_angle if heel else 0.0
                _, ca_ = pitched_about_edge(a, np.array([half[sw], 0, 0]), pa)
                _, cb = pitched_about_edge(b, np.array([-half[sw], 0, 0]), pb)
                sm = smoothstep(tau)
                expo = np.log(0.5) / np.log(p.apex_timing)
                k = int(ph.name.split(".")[0][1:])
                cpos = ca_ + (cb - ca_) * sm + np.array([0, 0, self.heights[k] * np.sin(np.pi * tau**expo)])
                sole = (b.rotation() @ rot_y(pa + (pb - pa) * sm), cpos)
            elif c is Contact.HEEL:
                sole = rolling_sole(ph, mover, u, -p.heel_strike_angle, 0.0, half[mover])
            elif c is Contact.TOE:
                sole = rolling_sole(ph, mover, u, 0.0, p.toe_off_angle, half[mover])
            else:
                h = ph.footholds[mover]
                sole = (h.rotation(), np.array([h.x, h.y, 0.0]))
            return ph.anchor, np.array([anchor.x, anchor.y, anchor.yaw]), base, sole

        C = fit_joint_guess(tr, targets, self.first.q)
        if self.joins is not None:
            C = self._blend_cyclic(C)
        W = wrench_guess(tr, s)
        return self.tr.pack(C, W)

    def _blend_cyclic(self, C: np.ndarray) -> np.ndarray:
        """The IK guess C blended into the cyclic step over the single support of the step that
        joins it (see ``__init__``'s ``joins``).  Measured, paper walk: start gait 95 -> 48
        iterations, stop 44 -> 41, the same optima; dynamic: start 49 -> 38, stop 44 -> 39."""
        cyc, end = self.joins
        T, s = self.params.period, self.schedule
        ramp = (1 - self.params.double_support) * T  # the step's single support [s]
        if end == "end":
            a = s.t1 - T
            return blend_joint_guess(self.tr, C, lambda t: self.robot.mirror_q(cyc.joints(np.array([t - a]))[0]),
                                     lambda t: smoothstep(np.clip((t - a) / ramp, 0.0, 1.0)) if t >= a else 0.0)
        return blend_joint_guess(self.tr, C, lambda t: cyc.joints(np.array([t - s.t0]))[0],
                                 lambda t: 1 - smoothstep(np.clip((t - s.t0) / ramp, 0.0, 1.0)))

    def base_position(self, state: JointState, ph) -> np.ndarray:
        """Pelvis position (3,) [m] of a joint state with ``ph``'s anchor foot on its foothold."""
        hold: Foothold = ph.footholds[ph.anchor]
        out = self.fns.node(ph.anchor, "right" if ph.anchor == "left" else "left")(
            state.q, state.dq, state.ddq, np.zeros(6), [hold.x, hold.y, hold.yaw], np.zeros(4))
        return np.array(out[5]).ravel()
