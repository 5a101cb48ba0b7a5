"""What every gait's problem shares: the transcription of its schedule, the path constraints
(continuity, joint limits, torque, squat, clearances, contacts, wrenches, ZMP), lateral
coordination and the cost (paper Eqs. 7-16).  A gait adds only its boundary constraints and
its initial guess (paper Sect. 6: "different boundary constraints, the same physical constraints
and stability constraints")."""

from __future__ import annotations

import copy

import casadi as ca
import numpy as np

from unigait.errors import ParameterError
from unigait.gait.params import CyclicParams
from unigait.gait.schedule import Contact, Schedule
from unigait.problem import terms
from unigait.problem.boundary import Boundary
from unigait.problem.nlp import NLP
from unigait.problem.nodes import NodeFunctions, node_functions
from unigait.problem.transcription import Transcription
from unigait.robot import Robot
from unigait.spline import same_times

SECTION_SSP, SECTION_DS = 0.12, 0.15  # [s] longest spline section in single / double support


def check_foot_distance(robot: Robot, params: CyclicParams) -> None:
    need = robot.legs["left"].sole.width + params.foot_gap
    if params.foot_distance < need:
        raise ParameterError(
            f"foot_distance = {params.foot_distance} m leaves less than foot_gap = {params.foot_gap} m "
            f"between the soles ({robot.legs['left'].sole.width} m wide): use foot_distance >= {need:.3f} m"
        )


def obstacle_in_lane(robot: Robot, params, side: str) -> dict | None:
    """The parameters' box placed in ``side``'s lane: y0, y1 [m] span that foot's sole (+1 cm)."""
    box = getattr(params, "obstacle", None)
    if box is None:
        return None
    y = params.foot_distance / 2 * (1.0 if side == "left" else -1.0)
    w = robot.legs[side].sole.width / 2 + 0.01
    return {**box, "y0": y - w, "y1": y + w, "lane": side,
            "outline": "a box on the ground in the swing foot's lane, world frame of the plan"}


def check_obstacle(robot: Robot, schedule: Schedule, box: dict) -> None:
    """ParameterError when a foothold's sole in the box's lane stands on the box."""
    for f in schedule.footholds:
        if f.side != box["lane"]:
            continue
        a = robot.legs[f.side].sole.length / 2
        if f.x + a > box["x0"] and f.x - a < box["x1"]:
            raise ParameterError(
                f"obstacle_x = {box['x0']} m: the box [{box['x0']:.3f}, {box['x1']:.3f}] m is under the {f.side} "
                f"foothold at x = {f.x:.3f} m (sole {2 * a:.3f} m long); put it between footholds")


def retime_factor(a: Schedule, b: Schedule, tol: float = 1e-12) -> float | None:
    """s where schedule b is a stretched by s in time (events and phase boundaries s times
    theirs, the same phases in order, contacts, anchors and footholds), else None."""
    if a.events.keys() != b.events.keys() or len(a.phases) != len(b.phases) or a.footholds != b.footholds:
        return None
    ends = np.array([[p.t0, p.t1] for p in a.phases]).ravel()
    s = float(b.phases[-1].t1 / a.phases[-1].t1) if a.phases[-1].t1 else float("nan")
    same = all(pa.name == pb.name and pa.contact == pb.contact and pa.anchor == pb.anchor
               and pa.footholds == pb.footholds for pa, pb in zip(a.phases, b.phases))
    if not (same and np.isfinite(s) and s > 0):
        return None
    times_b = np.array([[p.t0, p.t1] for p in b.phases]).ravel()
    events_a, events_b = (np.array(list(x.events.values())) for x in (a, b))
    if not (same_times(times_b, s * ends, tol) and same_times(events_b, s * events_a, tol)):
        return None
    return s


class GaitProblem:
    """Build (not solve) the NLP of ``schedule``; subclasses add ``boundary()`` and a guess."""

    kind = "gait"
    #: (start, end): is the joint state fixed there (by the gait's boundary constraints)?
    fixed_ends = (False, False)
    #: IPOPT options this kind of problem needs (``unigait.solve.solve`` takes them; the caller's win)
    ipopt_options: dict = {}
    #: how x holds the splines (``unigait.problem.transcription.BASES``)
    spline_basis = "bspline"
    #: drop linear equality rows that repeat others (``NLP.drop_dependent_linear_equalities``)
    drop_dependent_rows = True
    #: joint angle limits on the B-spline control values (``terms.add_limits``), else on a grid
    hull_angle_limits = True
    #: inequality rows left out of the first solve and checked at its solution (``solve``'s
    #: ``screen``: constraint screening); none unless a kind measured a gain
    screened_rows: tuple[str, ...] = ()
    #: a warm start (``solve``'s ``lam_g0``) leaves out of its first solve the rows far from their
    #: bounds at its guess too (two-sided and one-sided: ``unigait.solve.far_rows``); not unless a
    #: kind measured a gain
    warm_screened = False
    #: a warm start's IPOPT evaluates the Lagrangian's Hessian once every this many iterations and
    #: reuses the last one in between (``unigait.oracle.LaggedHessian``); 1 unless a kind measured
    #: a gain
    warm_hessian_every = 1

    #: parameters a re-plan may change on the same NLP, at another time scale (``with_params``),
    #: where the schedule they give is the built one stretched in time
    retime_fields: tuple[str, ...] = ()
    #: parameters a re-plan may change on the same NLP that set only equality rows' values
    #: (``row_values``)
    value_fields: tuple[str, ...] = ()

    def __init__(self, robot: Robot, params: CyclicParams, schedule: Schedule, *,
                 nodefns: NodeFunctions | None = None, lifted: bool = True):
        """lifted: register the node functions' evaluations (``unigait.problem.lifting``) instead
        of inlining them, so ``unigait.oracle`` can derive the problem fast; the NLP is the same."""
        self.robot, self.params, self.schedule = robot, params, schedule
        #: the problem whose NLP this one solves (itself; another where ``with_params`` retimed it)
        self.built: GaitProblem = self
        check_foot_distance(robot, params)
        self.obstacle = obstacle_in_lane(robot, params, schedule.swing)
        if self.obstacle is not None:
            check_obstacle(robot, schedule, self.obstacle)
            schedule.extra["obstacle"] = self.obstacle
        self.fns = nodefns or node_functions(robot)
        self.tr = self.transcription(robot, params, schedule, self.fns, lifted=lifted)
        self.nlp = NLP(self.tr.x, lifting=self.tr.lifting, p=self.tr.p, p_names=self.tr.p_names)
        self.bc = Boundary(self.nlp, self.tr)
        self._build_path()
        self.boundary()
        # after the boundary: the grid leaves out the instants where it fixes a wrench to zero
        terms.add_wrench_grid(self.nlp, self.tr, mu=params.friction)
        #: dependent rows dropped without their right-hand sides (``drop_options``): checked after a solve
        self.drop_unchecked = False
        # e.g. a fixed joint state (start, stop, kick) repeats the lateral coordination there
        if self.drop_dependent_rows:
            opts = self.drop_options()
            self.drop_unchecked = "consistency" in opts and opts["consistency"] is None
            self.nlp.drop_dependent_linear_equalities(**opts)

    @classmethod
    def transcription(cls, robot: Robot, params: CyclicParams, schedule: Schedule, nodefns: NodeFunctions, *,
                      lifted: bool = True, like: Transcription | None = None) -> Transcription:
        """The transcription (variables, splines, nodes) this kind of problem builds on ``schedule``:
        the same x layout as the problem's, without its rows (a ``Solution`` of a problem solved
        in another process).  like: a transcription whose spline bases this one's share where its
        knots are theirs stretched (``Transcription``)."""
        p = params
        # sections per phase: the parameter, or more where a phase is long (a weight shift, a
        # settle): at most 0.12 s per section in single support, 0.15 s in double support (long
        # double-support sections: fewer contact nodes; shorter ones made the start gait crawl)
        single = {ph.name: len(ph.in_contact()) == 1 for ph in schedule.phases}
        sections = {ph.name: max(p.sections if single[ph.name] else p.ds_sections,
                                 int(np.ceil(ph.duration / (SECTION_SSP if single[ph.name] else SECTION_DS) - 1e-9)))
                    for ph in schedule.phases}
        # contact equalities inside each double-support sub-phase: as many as a C2 quartic spline
        # of S sections has free parameters per component (2 S + 3) less the conditions its ends
        # already put on the contact: a rolling (heel or toe) phase starts or ends where the edge
        # is placed and at rest (2 conditions) and ends or starts at rest with zero acceleration
        # (3): 5 in all; a flat phase has 3 + 3 = 6
        # (a fixed joint state at the motion's start or end fixes 3 as well)
        contact_nodes = {}
        for i, ph in enumerate(schedule.phases):
            if len(ph.in_contact()) == 2:
                flat = all(ph.contact[s] is Contact.FLAT for s in ph.in_contact())
                start = 3 if (flat or ph.kind == "ds_toe" or (i == 0 and cls.fixed_ends[0])) else 2
                end = 3 if (flat or ph.kind == "ds_heel" or (i == len(schedule.phases) - 1 and cls.fixed_ends[1])) else 2
                contact_nodes[ph.name] = 2 * sections[ph.name] + 3 - start - end
        return Transcription(robot, schedule, nodefns, sections=sections, gl_points=p.nodes,
                             contact_nodes=contact_nodes, lifted=lifted, basis=cls.spline_basis, like=like)

    def with_params(self, params: CyclicParams) -> GaitProblem:
        """This kind of problem for ``params``.  Where they differ from the built problem's only
        in ``retime_fields`` and ``value_fields`` and their schedule is the built one stretched by
        one factor s (every event and phase boundary s times as late, the same phases, footholds
        and sections; s = 1 where no retime field changed), the result solves the built NLP at
        time scale s with the equality rows' values of ``row_values(params)`` (``NLP.at``,
        ``NLP.with_values``: no new rows, no new oracle, the compiled derivatives and the
        solver's set-up reused; its own schedule and transcription, in real seconds, for the
        solution); otherwise it is built anew."""
        built = self.built
        if type(params) is not type(built.params):
            return self.rebuilt(params)
        changed = {k for k in type(params).model_fields if getattr(params, k) != getattr(built.params, k)}
        if not changed:
            return built
        if not changed <= set(self.retime_fields) | set(self.value_fields) or not self.lifted:
            return self.rebuilt(params)
        schedule = self.schedule_for(params)
        s = retime_factor(built.schedule, schedule)
        tr = None if s is None else self.transcription(self.robot, params, schedule, built.fns, lifted=False,
                                                       like=built.tr)
        if tr is None or tr.knots.shape != built.tr.knots.shape or not same_times(
                tr.knots, s * built.tr.knots, 1e-12) or tr.offsets.tolist() != built.tr.offsets.tolist():
            return self.rebuilt(params)  # e.g. a longer phase cut into more sections
        # the wrench variable's unloaded ends, marked on the built transcription by its boundary rows
        for i, t in built.tr.unloaded:
            iv, mine = built.tr.intervals[i], tr.intervals[i]
            tr.unloaded.add((i, float(mine.t0 if t == iv.t0 else mine.t1 if t == iv.t1 else s * t)))
        out = copy.copy(built)
        out.params, out.schedule, out.tr = params, schedule, tr
        out.nlp = built.nlp.at([s if n == "time_scale" else v for n, v in zip(built.nlp.p_names, built.nlp.p_value)])
        if changed & set(self.value_fields):
            out.nlp = out.nlp.with_values(self.row_values(params))
        return out

    def rebuilt(self, params: CyclicParams) -> GaitProblem:
        """This kind of problem built anew for ``params`` (``with_params``), sharing the robot's
        node functions."""
        return type(self)(self.robot, params, nodefns=self.fns)

    @property
    def lifted(self) -> bool:
        """Are the node functions lifted (``unigait.problem.lifting``)?  Only then can the NLP be
        solved at another time scale."""
        return self.built.tr.lifting is not None

    def schedule_for(self, params: CyclicParams) -> Schedule:
        """The schedule this kind of problem builds for ``params`` (``with_params``)."""
        raise NotImplementedError

    def row_values(self, params: CyclicParams) -> dict[str, float]:
        """The values of the equality rows ``value_fields`` set, for ``params``: row name ->
        value (``NLP.with_values``)."""
        return {}

    def drop_options(self) -> dict:
        """Keyword arguments of ``NLP.drop_dependent_linear_equalities`` for this problem."""
        return {}

    def ipopt(self, overrides: dict | None = None) -> dict:
        """IPOPT options for this problem: its kind's ``ipopt_options`` under the caller's."""
        return {**self.ipopt_options, **(overrides or {})}

    def solve(self, x0: np.ndarray | None = None, *, verbose: bool = True, ipopt: dict | None = None,
              lam_g0: np.ndarray | None = None):
        """``unigait.solve.solve`` of this problem from x0 (nx,) (default: ``initial_guess()``) with
        its kind's IPOPT options under ``ipopt`` and its ``screened_rows``; a SolveResult."""
        from unigait.solve import solve

        if np.isnan(self.nlp.lbg).any():
            raise ValueError("rows without bounds yet (a SequenceProblem's state not set: set_ends)")
        x0 = self.initial_guess() if x0 is None else x0
        res = solve(self.nlp, x0, verbose=verbose, ipopt=self.ipopt(ipopt), lam_g0=lam_g0,
                    screen=self.screened_rows, warm_screen=self.warm_screened,
                    warm_hessian_every=self.warm_hessian_every)
        # rows dropped as dependent before their bounds were known: did they hold after all?
        bad = self.nlp.dropped_violation(res.x) if self.drop_unchecked else []
        if bad:
            from unigait.solve import SolveError

            raise SolveError("Infeasible_Problem_Detected (a fixed state contradicts rows dropped as its repeats)",
                             bad, res.iterations)
        return res

    def phase(self, name: str):
        return next(ph for ph in self.schedule.phases if ph.name == name)

    def _build_path(self) -> None:
        p, r, tr, nlp = self.params, self.robot, self.tr, self.nlp
        for name, expr, power in tr.continuity():
            nlp.equal(name, expr, t=0.0, phase="all", time_power=power)
        terms.add_limits(nlp, tr, hull=self.hull_angle_limits)

        first = self.schedule.phases[0]

        def rows_of(rows, ph, out, q, where, given):
            # the wrench-variable foot's rows are on the dense grid (add_wrench_grid)
            fixed = (where == "start" and ph is first and self.fixed_ends[0]) or (where == "end" and self.fixed_ends[1])
            coordinated = terms.coordinated_sides(self.schedule, ph, where, p.lateral_coordination)
            terms.path_rows(rows, r, ph, out, q, where, squat=p.squat, zmp_margin=p.zmp_margin,
                            friction=p.friction, foot_gap=p.foot_gap, skip_wrench=(given,) if given else (),
                            fixed_state=fixed, obstacle=self.obstacle, coordinated=coordinated)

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
        if p.wrench_rate_weight > 0:  # the wrench variable's rate, by Gauss-Legendre quadrature
            from unigait.spline import gauss_legendre

            for i, (iv, ws) in enumerate(zip(tr.intervals, tr.wsplines)):
                tq, wq = gauss_legendre(ws.knots, p.nodes)
                dW = tr.wrench(i, tq, 1)  # (len(tq), 6) [N, N m per reference second]
                # in real seconds: the rate / s, the weights s wq
                nlp.minimize(p.wrench_rate_weight / tr.p * ca.sum1(ca.DM(wq) * ca.sum2(dW * dW)))
        terms.add_wrench_junctions(nlp, tr)
        terms.add_clearance_grid(nlp, tr, p.swing_clearance)
        if p.lateral_coordination:
            terms.add_lateral_coordination(nlp, tr, [ph.name for ph in self.schedule.phases if len(ph.in_contact()) == 1])

    def boundary(self) -> None:
        raise NotImplementedError

    def initial_guess(self) -> np.ndarray:
        raise NotImplementedError
