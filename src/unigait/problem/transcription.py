"""From a schedule to decision variables and node values.

Decision vector x = [joint spline coefficients (n_coeffs * n), wrench spline coefficients]:
  * every joint is one quartic spline over the phase boundaries, each phase cut into sections;
    continuity (C2 by default) is imposed as sparse linear equalities;
  * each double-support interval has a quartic spline (C2) of one foot's contact wrench, in units
    of the robot's weight m g; the other foot carries what the dynamics leave.
Nodes: every section's start and its Gauss-Legendre points (which also carry the cost weights),
and the end of the motion.  The node functions are mapped over all nodes of one (anchor, given)
group in one call.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from unigait.constants import GRAVITY
from unigait.gait.schedule import Phase, Schedule
from unigait.problem.nlp import Rows
from unigait.problem.nodes import MOTION_OUT, NODE_OUT, NodeFunctions, other
from unigait.robot import Robot
from unigait.spline import QuarticSpline, gauss_legendre


@dataclass(frozen=True)
class WrenchInterval:
    """A double-support interval [t0, t1] whose ``side`` foot wrench is a decision variable."""

    t0: float
    t1: float
    side: str


@dataclass(frozen=True)
class Node:
    t: float
    phase: int
    weight: float  # quadrature weight [s]; 0 for section starts and the end


def wrench_intervals(schedule: Schedule, side_of: dict[str, str] | None = None) -> list[WrenchInterval]:
    """Maximal runs of phases with both feet in contact; the wrench variable belongs to the foot that
    is the non-anchor foot when the run starts (the foot that lands), unless ``side_of`` names it."""
    runs, cur = [], None
    for ph in schedule.phases:
        both = len(ph.in_contact()) == 2
        if both and cur is None:
            cur = [ph.t0, ph.t1, (side_of or {}).get(ph.name, other(ph.anchor))]
        elif both:
            cur[1] = ph.t1
        elif cur is not None:
            runs.append(WrenchInterval(*cur))
            cur = None
    if cur is not None:
        runs.append(WrenchInterval(*cur))
    return runs


class Transcription:
    """Variables, splines and nodes of one motion."""

    def __init__(self, robot: Robot, schedule: Schedule, nodefns: NodeFunctions, *,
                 sections: dict[str, int], gl_points: int = 3, continuity: int = 2,
                 intervals: list[WrenchInterval] | None = None, contact_nodes: dict[str, int] | None = None):
        self.robot, self.schedule, self.fns = robot, schedule, nodefns
        self.n = robot.n
        self.weight = robot.total_mass * GRAVITY  # wrench unit [N]
        knots = [schedule.t0]
        self.section_phase: list[int] = []
        for i, ph in enumerate(schedule.phases):
            k = sections.get(ph.name, 1)
            knots += list(np.linspace(ph.t0, ph.t1, k + 1)[1:])
            self.section_phase += [i] * k
        self.knots = np.array(knots)
        self.spline = QuarticSpline(self.knots, self.n, continuity=continuity)
        self.intervals = intervals if intervals is not None else wrench_intervals(schedule)
        self.wsplines = []
        for iv in self.intervals:
            ks = self.knots[(self.knots >= iv.t0 - 1e-12) & (self.knots <= iv.t1 + 1e-12)]
            self.wsplines.append(QuarticSpline(ks, 6, continuity=2))
        sizes = [self.spline.n_coeffs * self.n] + [s.n_coeffs * 6 for s in self.wsplines]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)])
        self.x = ca.MX.sym("x", int(self.offsets[-1]))
        self.C = ca.reshape(self.x[0 : sizes[0]], self.spline.n_coeffs, self.n)
        self.W = [
            ca.reshape(self.x[int(self.offsets[i + 1]) : int(self.offsets[i + 2])], s.n_coeffs, 6)
            for i, s in enumerate(self.wsplines)
        ]
        # nodes
        tg, wg = gauss_legendre(self.knots, gl_points)
        nodes = []
        for k in range(len(self.knots) - 1):
            ph = self.section_phase[k]
            nodes.append(Node(float(self.knots[k]), ph, 0.0))
            for j in range(gl_points):
                i = k * gl_points + j
                nodes.append(Node(float(tg[i]), ph, float(wg[i])))
        nodes.append(Node(float(self.knots[-1]), len(schedule.phases) - 1, 0.0))
        self.nodes = nodes
        self.t_nodes = np.array([nd.t for nd in nodes])
        # contact nodes: evenly spaced inside a phase, as many as the spline can honour (see the
        # problem's contact_nodes); the phase start (and the motion's end) carry contacts as well
        self.contact_times: dict[int, np.ndarray] = {}
        for i, ph in enumerate(schedule.phases):
            k = (contact_nodes or {}).get(ph.name, 0)
            self.contact_times[i] = ph.t0 + ph.duration * np.arange(1, k + 1) / (k + 1)

    # ------------------------------------------------------------- values
    def phase(self, i: int) -> Phase:
        return self.schedule.phases[i]

    def joints(self, t, derivative: int = 0) -> ca.MX:
        """(len(t), n) joint values (or derivatives) at times t, linear in x."""
        B = self.spline.basis(np.atleast_1d(t), derivative)
        return ca.mtimes(ca.DM(ca.sparsify(ca.DM(B))), self.C)

    def interval_of(self, t: float) -> int | None:
        for i, iv in enumerate(self.intervals):
            if iv.t0 - 1e-12 <= t <= iv.t1 + 1e-12:
                return i
        return None

    def wrench(self, i: int, t, derivative: int = 0) -> ca.MX:
        """(len(t), 6) wrench [N, N m] of interval i's foot at times t inside the interval."""
        B = self.wsplines[i].basis(np.atleast_1d(t), derivative)
        return self.weight * ca.mtimes(ca.DM(ca.sparsify(ca.DM(B))), self.W[i])

    def given_side(self, phase: Phase, t: float) -> tuple[str, int | None]:
        """Which foot's wrench is given at t in ``phase``, and from which interval (None: zero)."""
        i = self.interval_of(t) if len(phase.in_contact()) == 2 else None
        if i is None:
            return other(phase.anchor), None
        return self.intervals[i].side, i

    def continuity(self) -> list[tuple[str, ca.MX]]:
        """Linear equalities that make the splines continuous."""
        out = [("spline continuity", ca.mtimes(ca.DM(ca.sparsify(ca.DM(self.spline.continuity_matrix()))), self.C))]
        for s, W in zip(self.wsplines, self.W):
            if s.n_sections > 1:
                out.append(("wrench continuity", ca.mtimes(ca.DM(ca.sparsify(ca.DM(s.continuity_matrix()))), W)))
        return out

    # ------------------------------------------------------------- node evaluation
    def evaluate_nodes(self, times: np.ndarray, phases: list[int], *, motion: bool = False) -> dict[str, ca.MX]:
        """Outputs of the node (or motion) functions at ``times``: name -> MX (dim, len(times)),
        columns in the order of ``times``."""
        names = MOTION_OUT if motion else NODE_OUT
        groups: dict[tuple[str, str, int | None], list[int]] = {}
        given_of = []
        for j, (t, p) in enumerate(zip(times, phases)):
            ph = self.phase(p)
            g, iv = self.given_side(ph, t)
            key = (ph.anchor, "-" if motion else g, None if motion else iv)
            groups.setdefault(key, []).append(j)
            given_of.append(iv)
        cols: dict[str, list] = {k: [None] * len(times) for k in names}
        for (anchor, given, iv), idx in groups.items():
            ts = np.array([times[j] for j in idx])
            q, dq, ddq = (self.joints(ts, d).T for d in (0, 1, 2))
            anchors = ca.DM(np.array([[self.phase(phases[j]).footholds[anchor].x,
                                       self.phase(phases[j]).footholds[anchor].y,
                                       self.phase(phases[j]).footholds[anchor].yaw] for j in idx]).T)
            if motion:
                res = self.fns.motion[anchor].map(len(idx))(q, dq, ddq, anchors)
            else:
                w = self.wrench(iv, ts).T if iv is not None else ca.MX.zeros(6, len(idx))
                res = self.fns.node(anchor, given).map(len(idx))(q, dq, ddq, w, anchors)
            for name, val in zip(names, res):
                for c, j in enumerate(idx):
                    cols[name][j] = val[:, c]
        return {k: ca.horzcat(*v) for k, v in cols.items()}

    def map_phases(self, nlp, rows_of, integrand_of) -> ca.MX:
        """Per phase, SX functions of one node's (q, dq, ddq, w) giving its constraint rows and cost
        integrand, mapped over the phase's nodes; rows go to ``nlp``, the quadrature of the
        integrand is returned.  The phase's first node ("start"), its interior nodes and the
        motion's last node ("end") get functions of their own, so boundary instants can leave out
        rows that their boundary constraints already fix (which would make the constraints
        degenerate).  rows_of(rows, phase, out, q, where) fills a ``Rows``;
        integrand_of(phase, out, interval index or None) returns an SX scalar."""
        cost = ca.MX(0)
        last = len(self.schedule.phases) - 1
        for i, ph in enumerate(self.schedule.phases):
            idx = [j for j, nd in enumerate(self.nodes) if nd.phase == i]
            groups = {"start": idx[:1], "interior": idx[1:]}
            if i == last:  # the motion's final node belongs to the last phase
                groups["interior"], groups["end"] = idx[1:-1], idx[-1:]
            given, iv = self.given_side(ph, 0.5 * (ph.t0 + ph.t1))
            q, dq, ddq = (ca.SX.sym(k, self.n) for k in ("q", "dq", "ddq"))
            w = ca.SX.sym("w", 6)
            hold = ph.footholds[ph.anchor]
            anchor = ca.DM([hold.x, hold.y, hold.yaw])
            expr = self.fns._node_expr(ph.anchor, given, q, dq, ddq, w if iv is not None else ca.SX.zeros(6), anchor)
            out = dict(zip(NODE_OUT, expr))
            plan = [(where, self.t_nodes[js], np.array([self.nodes[j].weight for j in js]))
                    for where, js in groups.items() if js]
            if len(self.contact_times[i]):
                plan.append(("contact", self.contact_times[i], np.zeros(len(self.contact_times[i]))))
            for where, ts, weights in plan:
                rows = Rows()
                rows_of(rows, ph, out, q, where)
                g, _, _ = rows.stacked()
                f = ca.Function(f"phase_{ph.name}_{where}", [q, dq, ddq, w], [g, integrand_of(ph, out, iv)])
                Q, dQ, ddQ = (self.joints(ts, d).T for d in (0, 1, 2))
                W = self.wrench(iv, ts).T if iv is not None else ca.MX.zeros(6, len(ts))
                G, L = f.map(len(ts))(Q, dQ, ddQ, W)
                nlp.add_mapped(rows, G, ts, ph.name)
                if np.any(weights):
                    cost = cost + ca.mtimes(L, ca.DM(weights))
        return cost
