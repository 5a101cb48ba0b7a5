"""From a schedule to decision variables and node values.

Decision vector x = [joint spline parameters, wrench spline parameters]:
  * every joint is one quartic spline over the phase boundaries, each phase cut into sections,
    C2 by default; x holds its B-spline control values (continuous by construction, banded), or
    with ``basis="power"`` every section's own coefficients joined by linear equalities;
  * each double-support phase has a quartic spline (C2) of one foot's contact wrench in that
    foot's contact frame, in units of the robot's weight m g (forces) and m g x 1 m (moments); the
    other foot carries what the dynamics leave.
Nodes: every section's start and its Gauss-Legendre points (which also carry the cost weights),
and the end of the motion.  The node functions are mapped over all nodes of one (anchor, given)
group in one call.

Time: every time here (knots, nodes, ``joints(t, d)``'s derivatives) is in reference seconds, and
the NLP's parameter ``time_scale`` s (``self.p``) says how long the motion really lasts: a time t
of the transcription is the real time s t, and a rate per real second is the rate per reference
second divided by s (an acceleration by s^2).  The node and motion functions get the real rates
(their cores divide by s: ``unigait.problem.nodes.TIME_ROW``), the cost's quadrature weights are s
times the reference ones, and rows written on the rates themselves (joint velocity limits, zero
rates) are divided by s^k in the NLP (``Block.time_power``), so every row is in real units.  Built
at s = 1 the transcription is the motion in real seconds; the same NLP at another s is the same
motion played 1 / s times as fast (``GaitProblem.with_params``).

With ``lifted=True`` the node and motion functions are not inlined: every use registers an
evaluation group with ``self.lifting`` (see ``unigait.problem.lifting``) and the rows see its
output symbols instead; the NLP is the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from unigait.constants import GRAVITY
from unigait.gait.schedule import Contact, Phase, Schedule
from unigait.problem.lifting import Lifting
from unigait.problem.nlp import Rows
from unigait.problem.nodes import (
    MOTION_OUT,
    NODE_OUT,
    TIME_ROW,
    NodeFunctions,
    core_outputs,
    other,
    split_outputs,
)
from unigait.robot import Robot
from unigait.spline import QuarticSpline, gauss_legendre


#: Parameterisations of the splines in x (see ``Transcription``).
BASES = ("bspline", "power")


@dataclass(frozen=True)
class WrenchInterval:
    """A double-support phase [t0, t1] whose ``side`` foot wrench is a decision variable, in that
    foot's contact frame (see ``unigait.problem.nodes``): foothold axes, about the sole centre when
    ``contact`` is flat or the edge midpoint when it rolls on its heel or toe.  On an edge the
    moment about the edge line is zero by construction (5 components, no m_y)."""

    t0: float
    t1: float
    side: str
    phase: str
    contact: Contact

    @property
    def components(self) -> list[int]:
        """Which of (fx, fy, fz, mx, my, mz) are variables."""
        return [0, 1, 2, 3, 4, 5] if self.contact is Contact.FLAT else [0, 1, 2, 3, 5]


@dataclass(frozen=True)
class Node:
    t: float
    phase: int
    weight: float  # quadrature weight [s]; 0 for section starts and the end


def wrench_intervals(schedule: Schedule) -> list[WrenchInterval]:
    """One interval per double-support phase.  Its foot: the one rolling on an edge if only one
    does (its edge moment is then zero exactly, by construction, not only at nodes), else the foot
    of the previous interval when it continues without a break, else the non-anchor foot."""
    out: list[WrenchInterval] = []
    for ph in schedule.phases:
        if len(ph.in_contact()) < 2:
            continue
        edge = [s for s in ph.in_contact() if ph.contact[s] is not Contact.FLAT]
        if len(edge) == 1:
            side = edge[0]
        elif out and abs(out[-1].t1 - ph.t0) < 1e-12:
            side = out[-1].side
        else:
            side = other(ph.anchor)
        out.append(WrenchInterval(ph.t0, ph.t1, side, ph.name, ph.contact[side]))
    return out


class Transcription:
    """Variables, splines and nodes of one motion."""

    def __init__(self, robot: Robot, schedule: Schedule, nodefns: NodeFunctions, *,
                 sections: dict[str, int], gl_points: int = 3, continuity: int = 2,
                 contact_nodes: dict[str, int] | None = None, lifted: bool = False,
                 basis: str = "bspline", like: Transcription | None = None):
        if basis not in BASES:
            raise ValueError(f"basis must be one of {', '.join(BASES)}, got {basis!r}")
        self.basis = basis
        self.robot, self.schedule, self.fns = robot, schedule, nodefns
        #: the NLP's parameters p: the time scale s [-] (see the module docstring)
        self.p = ca.MX.sym("time_scale")
        self.p_names = ("time_scale",)
        self.lifting: Lifting | None = Lifting(self.p) if lifted else None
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
        self.intervals = wrench_intervals(schedule)
        #: (interval, t) where a boundary constraint fixes the wrench variable to zero
        self.unloaded: set[tuple[int, float]] = set()
        self.wsplines = []
        for iv in self.intervals:
            ks = self.knots[(self.knots >= iv.t0 - 1e-12) & (self.knots <= iv.t1 + 1e-12)]
            self.wsplines.append(QuarticSpline(ks, len(iv.components), continuity=2))
        # basis "bspline": x holds B-spline control values (QuarticSpline.local_basis), continuous
        # by construction; each section depends on 5 consecutive values per channel, so the KKT
        # systems stay banded.  "power": x holds every section's own coefficients, and
        # continuity() adds the equalities that join them (twice the variables)
        self._splines = [self.spline] + self.wsplines
        self._dims = [self.n] + [len(iv.components) for iv in self.intervals]
        if like is not None and basis == "bspline" and len(like._splines) == len(self._splines):
            # the bases of the NLP built on ``like`` (``GaitProblem.with_params``: 1.1 of its 3.6 ms)
            for mine, theirs in zip(self._splines, like._splines):
                mine.share_basis(theirs)
        self._maps = [s.local_basis() if basis == "bspline" else None for s in self._splines]
        sizes = [(s.n_free if L is not None else s.n_coeffs) * d
                 for s, d, L in zip(self._splines, self._dims, self._maps)]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)])
        self._symbols: tuple | None = None  # (x, C, W, P), made where asked for (``x``)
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

    # ------------------------------------------------------------- decision vector
    @property
    def x(self) -> ca.MX:
        """The decision vector's symbol (nx,) (made at the first use: a transcription for a
        solution alone, ``GaitProblem.with_params``'s, never builds rows on it)."""
        return self._made_symbols()[0]

    @property
    def C(self) -> ca.MX:
        """The joints' power coefficients (n_coeffs, n) [rad], linear in x."""
        return self._made_symbols()[1]

    @property
    def W(self) -> list[ca.MX]:
        """Each wrench interval's power coefficients (n_coeffs_i, k_i) [m g, m g 1 m], linear in x."""
        return self._made_symbols()[2]

    @property
    def P(self) -> list[ca.MX] | None:
        """B-spline control values (n_free, channels) of the joints [rad] and of each wrench
        interval [m g, m g 1 m] (x itself); None in the power basis."""
        return self._made_symbols()[3]

    def _made_symbols(self) -> tuple:
        if self._symbols is None:
            x = ca.MX.sym("x", int(self.offsets[-1]))
            params = [ca.reshape(x[int(a): int(b)], s.n_coeffs if L is None else s.n_free, d)
                      for s, d, L, a, b in zip(self._splines, self._dims, self._maps, self.offsets[:-1],
                                               self.offsets[1:])]
            coeffs = [P if L is None else ca.mtimes(ca.DM(ca.sparsify(ca.DM(L))), P)
                      for P, L in zip(params, self._maps)]
            self._symbols = (x, coeffs[0], coeffs[1:], None if self.basis == "power" else params)
        return self._symbols

    def pack(self, C: np.ndarray, W: list[np.ndarray]) -> np.ndarray:
        """x (nx,) from continuous joint coefficients C (n_coeffs, n) and the wrench intervals'
        coefficients W[i] (n_coeffs_i, k_i) (power basis, as ``QuarticSpline``)."""
        return np.concatenate([(s.control_values(c) if L is not None else np.asarray(c, dtype=float)).ravel(order="F")
                               for s, c, L in zip(self._splines, [C, *W], self._maps)])

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """(C, W) of ``pack``'s shapes from x (nx,)."""
        x = np.asarray(x, dtype=float)
        out = []
        for s, d, L, a, b in zip(self._splines, self._dims, self._maps, self.offsets[:-1], self.offsets[1:]):
            xi = x[int(a): int(b)]
            out.append(xi.reshape(s.n_coeffs, d, order="F") if L is None else L @ xi.reshape(s.n_free, d, order="F"))
        return out[0], out[1:]

    # ------------------------------------------------------------- values
    def phase(self, i: int) -> Phase:
        return self.schedule.phases[i]

    def joints(self, t, derivative: int = 0) -> ca.MX:
        """(len(t), n) joint values (or derivatives) at times t, linear in x."""
        B = self.spline.basis(np.atleast_1d(t), derivative)
        return ca.mtimes(ca.DM(ca.sparsify(ca.DM(B))), self.C)

    def interval_index(self, phase: str) -> int | None:
        """The wrench interval of the named phase (None in single support)."""
        return next((i for i, iv in enumerate(self.intervals) if iv.phase == phase), None)

    def expand_components(self, i: int) -> np.ndarray:
        """(k, 6) matrix putting interval i's k variable components in the 6-vector."""
        E = np.zeros((len(self.intervals[i].components), 6))
        E[np.arange(E.shape[0]), self.intervals[i].components] = 1.0
        return E

    def wrench(self, i: int, t, derivative: int = 0) -> ca.MX:
        """(len(t), 6) wrench [N, N m] of interval i's foot at times t inside the interval, in its
        contact frame (foothold axes, about its contact point)."""
        B = self.wsplines[i].basis(np.atleast_1d(t), derivative)
        return self.weight * ca.mtimes(ca.mtimes(ca.DM(ca.sparsify(ca.DM(B))), self.W[i]),
                                       ca.DM(self.expand_components(i)))

    def contact_point(self, i: int) -> np.ndarray:
        """Interval i's contact point (3,) in the sole frame [m]."""
        iv = self.intervals[i]
        if iv.contact is Contact.FLAT:
            return np.zeros(3)
        half = self.robot.legs[iv.side].sole.length / 2
        return np.array([-half if iv.contact is Contact.HEEL else half, 0.0, 0.0])

    def frame(self, i: int | None) -> np.ndarray:
        """The node functions' ``frame`` input (4,) for interval i (zeros when no wrench is given)."""
        if i is None:
            return np.zeros(4)
        iv = self.intervals[i]
        hold = next(ph for ph in self.schedule.phases if ph.name == iv.phase).footholds[iv.side]
        return np.concatenate([[hold.yaw], self.contact_point(i)])

    def given_side(self, phase: Phase, t: float | None = None) -> tuple[str, int | None]:
        """Which foot's wrench is given in ``phase``, and its interval (None: single support, zero)."""
        i = self.interval_index(phase.name)
        if i is None:
            return other(phase.anchor), None
        return self.intervals[i].side, i

    def continuity(self) -> list[tuple[str, ca.MX, np.ndarray]]:
        """Linear equalities that join the splines' sections (power basis only: the B-spline basis
        is continuous by construction), and the wrench where one foot's interval follows another
        of the same foot: (name, rows, each row's derivative order: its ``time_power``)."""
        out = []

        def joined(spline, C):  # (continuity + 1) (N - 1) rows per channel: order r at each knot
            A = ca.DM(ca.sparsify(ca.DM(spline.continuity_matrix())))
            orders = np.tile(np.arange(spline.continuity + 1), spline.n_sections - 1)
            return ca.mtimes(A, C), np.tile(orders, C.shape[1])

        if self.basis == "power":
            out.append(("spline continuity", *joined(self.spline, self.C)))
            for s, W in zip(self.wsplines, self.W):
                if s.n_sections > 1:
                    out.append(("wrench continuity", *joined(s, W)))
        for i, j in self.junctions(same_side=True):
            # the foot changes contact state (e.g. heel roll -> flat) at rest, flat on its foothold:
            # there both contact frames have the foothold's axes, so the change of reference point
            # is a constant matrix, and C2 of the wrench is linear in the coefficients
            d = self.contact_point(i) - self.contact_point(j)
            T = np.eye(6)
            T[3:, :3] = np.array([[0, -d[2], d[1]], [d[2], 0, -d[0]], [-d[1], d[0], 0]])
            t = self.intervals[j].t0
            rows = [self.wrench(j, t, k) - ca.mtimes(self.wrench(i, t, k), ca.DM(T.T)) for k in range(3)]
            out.append(("wrench continuity", ca.vertcat(*rows) / self.weight, np.tile(np.arange(3), 6)))
        return out

    def junctions(self, *, same_side: bool) -> list[tuple[int, int]]:
        """Pairs (i, j) of wrench intervals where j starts as i ends, with the same foot
        (``same_side``) or the other one (then the wrench variable changes feet)."""
        ivs = self.intervals
        return [(i, i + 1) for i in range(len(ivs) - 1)
                if abs(ivs[i].t1 - ivs[i + 1].t0) < 1e-12 and (ivs[i].side == ivs[i + 1].side) == same_side]

    # ------------------------------------------------------------- node evaluation
    def _anchors(self, side: str, phases: list[int]) -> np.ndarray:
        """(3, len(phases)): x, y [m], yaw [rad] of ``side``'s foothold in each phase."""
        return np.array([[h.x, h.y, h.yaw] for h in (self.phase(p).footholds[side] for p in phases)]).T

    def corner_heights(self, times: np.ndarray, phases: list[int]) -> ca.MX:
        """Heights [m] of the sole corners above the ground at ``times`` (phase indices ``phases``
        give the anchor): (8, len(times)), left sole's 4 then right's (``NodeFunctions.corners``)."""
        cols: list = [None] * len(times)
        groups: dict[str, list[int]] = {}
        for j, p in enumerate(phases):
            groups.setdefault(self.phase(p).anchor, []).append(j)
        for anchor, idx in groups.items():
            q = self.joints(np.array([times[j] for j in idx]), 0).T
            anchors = self._anchors(anchor, [phases[j] for j in idx])
            if self.lifting is not None:
                core = self.fns.corners_core(anchor)
                Z = self.lifting.lift(core.name(), core, q, anchors)
            else:
                Z = self.fns.corners[anchor].map(len(idx))(q, ca.DM(anchors))
            for c, j in enumerate(idx):
                cols[j] = Z[:, c]
        return ca.horzcat(*cols)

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
            anchors = ca.DM(self._anchors(anchor, [phases[j] for j in idx]))
            s = self.p
            if motion:
                if self.lifting is not None:
                    core = self.fns.motion_core(anchor)
                    Y = self._lift(core, ca.vertcat(q, dq, ddq), np.array(anchors), "motion")
                    res = list(split_outputs(self.fns.motion[anchor], names, Y).values())
                else:
                    res = self.fns.motion[anchor].map(len(idx))(q, dq / s, ddq / s ** 2, anchors)
            else:
                w = self.wrench(iv, ts).T if iv is not None else ca.MX.zeros(6, len(idx))
                frames = ca.repmat(ca.DM(self.frame(iv)), 1, len(idx))
                if self.lifting is not None:
                    core = self.fns.node_core(anchor, given)
                    Y = self._lift(core, ca.vertcat(q, dq, ddq, w), np.vstack([np.array(anchors), np.array(frames)]),
                                   "node")
                    res = list(core_outputs(self.fns.node(anchor, given), Y).values())
                else:
                    res = self.fns.node(anchor, given).map(len(idx))(q, dq / s, ddq / s ** 2, w, anchors, frames)
            for name, val in zip(names, res):
                for c, j in enumerate(idx):
                    cols[name][j] = val[:, c]
        return {k: ca.horzcat(*v) for k, v in cols.items()}

    def _lift(self, core: ca.Function, Z: ca.MX, P: np.ndarray, kind: str) -> ca.MX:
        """``Lifting.lift`` of a node or motion core (``kind``) at Z with its constants P
        (np - 1, N) or (np - 1,): the time scale's row (``TIME_ROW[kind]``, the last) appended at
        its build value 1 and taken from the NLP's parameter."""
        P = np.asarray(P, dtype=float)
        P = np.concatenate([P, np.ones((1,) + P.shape[1:])])
        return self.lifting.lift(core.name(), core, Z, P, {TIME_ROW[kind]: self.p_names.index("time_scale")})

    def map_phases(self, nlp, rows_of, integrand_of) -> ca.MX:
        """Per phase, SX functions of one node's (q, dq, ddq, w) giving its constraint rows and cost
        integrand, mapped over the phase's nodes; rows go to ``nlp``, the quadrature of the
        integrand is returned (``given``: the foot whose wrench is a variable there, or None).  The
        phase's first node ("start"), its interior nodes and the
        motion's last node ("end") get functions of their own, so boundary instants can leave out
        rows that their boundary constraints already fix (which would make the constraints
        degenerate); so do its contact nodes ("contact").  Where a foot lands at a phase's start
        (``_lands``), its start node also has the previous phase's "close" rows.
        rows_of(rows, phase, out, q, where, given) fills a ``Rows``;
        integrand_of(phase, out, interval index or None) returns an SX scalar."""
        cost = ca.MX(0)
        last = len(self.schedule.phases) - 1
        for i, ph in enumerate(self.schedule.phases):
            idx = [j for j, nd in enumerate(self.nodes) if nd.phase == i]
            groups = {"start": idx[:1], "interior": idx[1:]}
            if i == last:  # the motion's final node belongs to the last phase
                groups["interior"], groups["end"] = idx[1:-1], idx[-1:]
            given, iv = self.given_side(ph)
            q, dq, ddq = (ca.SX.sym(k, self.n) for k in ("q", "dq", "ddq"))
            w = ca.SX.sym("w", 6)
            hold = ph.footholds[ph.anchor]
            anchor = ca.DM([hold.x, hold.y, hold.yaw])
            lifted = self.lifting is not None
            if lifted:
                core = self.fns.node_core(ph.anchor, given)
                y = ca.SX.sym("y", core.size1_out(0))
                out = core_outputs(self.fns.node(ph.anchor, given), y)
                params = np.concatenate([np.array(anchor).ravel(), self.frame(iv)])
            else:
                expr = self.fns._node_expr(ph.anchor, given, q, dq, ddq, w if iv is not None else ca.SX.zeros(6),
                                           anchor, ca.DM(self.frame(iv)))
                out = dict(zip(NODE_OUT, expr))
            plan = [(where, self.t_nodes[js], np.array([self.nodes[j].weight for j in js]))
                    for where, js in groups.items() if js]
            if len(self.contact_times[i]):
                plan.append(("contact", self.contact_times[i], np.zeros(len(self.contact_times[i]))))
            before = self.schedule.phases[i - 1] if i > 0 else None
            for where, ts, weights in plan:
                rows = Rows()
                rows_of(rows, ph, out, q, where, given if iv is not None else None)
                if where == "start" and before is not None and _lands(before, ph):
                    # the landing seen from the phase before: this node checks the ZMP in the
                    # grown polygon, and that phase's last node lies a fraction of a section
                    # earlier (the dynamic step at 0.52 m/s: 8.4 mm outside there).  The total
                    # ground wrench is a function of (q, dq, ddq), continuous (C2 splines)
                    rows_of(rows, before, out, q, "close", None)
                g, _, _ = rows.stacked()
                Q, dQ, ddQ = (self.joints(ts, d).T for d in (0, 1, 2))
                W = self.wrench(iv, ts).T if iv is not None else ca.MX.zeros(6, len(ts))
                fname = ph.name.replace(".", "_")  # CasADi function names: letters, digits, _
                if lifted:  # (the rows see q and the core's outputs: rates per reference second are unused)
                    f = ca.Function(f"phase_{fname}_{where}", [q, dq, ddq, w, y], [g, integrand_of(ph, out, iv)])
                    Y = self._lift(core, ca.vertcat(Q, dQ, ddQ, W), params, "node")
                    G, L = f.map(len(ts))(Q, dQ, ddQ, W, Y)
                else:
                    f = ca.Function(f"phase_{fname}_{where}", [q, dq, ddq, w], [g, integrand_of(ph, out, iv)])
                    G, L = f.map(len(ts))(Q, dQ / self.p, ddQ / self.p ** 2, W)
                nlp.add_mapped(rows, G, ts, ph.name)
                if np.any(weights):  # the weights in real seconds: s times the reference ones
                    cost = cost + self.p * ca.mtimes(L, ca.DM(weights))
        return cost


def _lands(ph: Phase, nxt: Phase) -> bool:
    """A foot lands at the end of ``ph`` (``nxt`` has more feet on the ground) and the support
    polygon grows there.  Not a heel rolling flat (ds_heel -> ds_flat), where it grows too: no
    plan has come near that edge (the verifier checks those instants as every other), and with
    those rows as well the paper walk's start gait took 65 iterations instead of 42."""
    return _feet_down(nxt) > _feet_down(ph) and not ph.polygon.contains(nxt.polygon)


def _feet_down(ph: Phase) -> int:
    return sum(c is not Contact.NONE for c in ph.contact.values())
