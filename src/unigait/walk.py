"""A whole walk (paper Sect. 6.1, Figs. 7-10): start gait, N cyclic steps, stop gait.

Solved in pieces, each matching the last exactly: the cyclic step is solved once; the start gait
ends at its toe-off state and the stop gait begins at the state after the N-th step (the cyclic
step, or its mirror image), both as joint angles, rates and accelerations, so position,
velocity, acceleration and torque are continuous at every join.  The N cyclic steps are that one
solution repeated, mirrored on every other step and shifted one step along x: the cost of a walk
does not grow with N beyond writing its samples.  Where the machine has two cores
(``unigait.parallel``) the start gait is built in a second process while the cyclic step is
solved (it depends on it only through its end state, the bounds of some rows, and its guess),
and solved there while this process solves the stop gait.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from unigait import __version__, io
from unigait.gait.params import WalkParams
from unigait.gait.schedule import Foothold, Phase, Polygon, Schedule
from unigait.gait.sequence import other, start_schedule, stop_schedule
from unigait.parallel import Inbox, start_job
from unigait.problem.cyclic import CyclicProblem
from unigait.problem.sequence import JointState, SequenceProblem, standing_posture
from unigait.robot import Robot
from unigait.solution import Samples, Solution
from unigait.solve import SolveResult, oracle_of
from unigait.warm import WALK_PIECES, WarmStart, pieces_from_dir, structure_key, warm_record


# ---------------------------------------------------------------------- transforms
def mirror_phase(ph: Phase) -> Phase:
    """The phase with legs swapped and the world reflected in y = 0."""
    sw = {"left": "right", "right": "left"}
    holds = {sw[s]: Foothold(sw[s], f.x, -f.y, -f.yaw) for s, f in ph.footholds.items()}
    A = ph.polygon.A * np.array([1.0, -1.0])
    poly = Polygon(ph.polygon.vertices * np.array([1.0, -1.0]), A, ph.polygon.b.copy())
    return Phase(ph.name, ph.t0, ph.t1, {sw[s]: c for s, c in ph.contact.items()}, sw[ph.anchor], holds, poly)


def shift_phase(ph: Phase, dt: float, dx: float, prefix: str) -> Phase:
    """The phase ``dt`` [s] later, ``dx`` [m] ahead, named ``prefix`` + its name."""
    holds = {s: Foothold(s, f.x + dx, f.y, f.yaw) for s, f in ph.footholds.items()}
    poly = Polygon(ph.polygon.vertices + np.array([dx, 0.0]), ph.polygon.A, ph.polygon.b + ph.polygon.A[:, 0] * dx)
    return Phase(prefix + ph.name, ph.t0 + dt, ph.t1 + dt, dict(ph.contact), ph.anchor, holds, poly)


def mirror_samples(robot: Robot, S: Samples) -> Samples:
    """Samples of the mirrored motion: joints by the robot's mirror map, the world in y = 0."""
    # M R M with M = diag(1, -1, 1): the axis mirrored as a pseudovector, (-x, y, -z), the angle
    # kept; w >= 0 as matrix_to_quat gives it (per sample through the matrices: 0.2 s a step)
    quat = S.base_quat * [-1.0, 1.0, -1.0, 1.0]
    quat = np.where(quat[:, 3:] < 0, -quat, quat)
    flip = lambda w: np.concatenate([w[:, :3] * [1, -1, 1], w[:, 3:] * [-1, 1, -1]], axis=1)  # noqa: E731
    m = robot.mirror_q
    return Samples(S.t, S.phase, m(S.q), m(S.dq), m(S.ddq), m(S.tau), S.base_p * [1, -1, 1], quat,
                   S.zmp * [1, -1], S.com * [1, -1, 1], {"left": flip(S.wrench["right"]), "right": flip(S.wrench["left"])})


def shift_samples(S: Samples, dt: float, dx: float, prefix: str) -> Samples:
    return Samples(S.t + dt, [prefix + p for p in S.phase], S.q, S.dq, S.ddq, S.tau, S.base_p + [dx, 0, 0],
                   S.base_quat, S.zmp + [dx, 0], S.com + [dx, 0, 0], {k: v.copy() for k, v in S.wrench.items()})


def concat_samples(parts: list[Samples]) -> Samples:
    """Join pieces; where one ends as the next begins, the later piece's first row is dropped."""
    keep = [np.ones(len(parts[0].t), bool)] + [p.t > prev.t[-1] + 1e-9 for prev, p in zip(parts, parts[1:])]
    cat = lambda f: np.concatenate([f(p)[k] for p, k in zip(parts, keep)])  # noqa: E731
    return Samples(cat(lambda p: p.t), [x for p, k in zip(parts, keep) for x, kk in zip(p.phase, k) if kk],
                   cat(lambda p: p.q), cat(lambda p: p.dq), cat(lambda p: p.ddq), cat(lambda p: p.tau),
                   cat(lambda p: p.base_p), cat(lambda p: p.base_quat), cat(lambda p: p.zmp), cat(lambda p: p.com),
                   {s: cat(lambda p, s=s: p.wrench[s]) for s in ("left", "right")})


# ---------------------------------------------------------------------- pieces
@dataclass
class Piece:
    """A solved part of the walk placed in the world: ``dt`` [s] later, ``dx`` [m] ahead, mirrored."""

    name: str
    solution: Solution
    schedule: Schedule
    result: SolveResult | None
    dt: float = 0.0
    dx: float = 0.0
    mirrored: bool = False
    crosses_box: bool = False  # the cyclic step whose swing passes over the obstacle
    structure: str | None = None  # unigait.warm.structure_key of the solved problem's rows

    def phases(self) -> list[Phase]:
        out = []
        for ph in self.schedule.phases:
            ph = mirror_phase(ph) if self.mirrored else ph
            out.append(shift_phase(ph, self.dt, self.dx, f"{self.name}."))
        return out

    def samples(self, robot: Robot, raw: Samples | None = None) -> Samples:
        """The piece's samples in the walk (``raw``: its solution already sampled on its own grid)."""
        s = self.schedule
        S = raw if raw is not None else self.solution.sample(io.sample_times(s.t0, s.t1, s.events))
        if self.mirrored:
            S = mirror_samples(robot, S)
        return shift_samples(S, self.dt, self.dx, f"{self.name}.")


def walk_samples(robot: Robot, pieces: list[Piece]) -> Samples:
    """All pieces' samples joined; the cyclic solution, shared by N pieces, is sampled once."""
    raw: dict[int, Samples] = {}
    parts = []
    for pc in pieces:
        if id(pc.solution) not in raw:
            s = pc.schedule
            raw[id(pc.solution)] = pc.solution.sample(io.sample_times(s.t0, s.t1, s.events))
        parts.append(pc.samples(robot, raw[id(pc.solution)]))
    return concat_samples(parts)


def state_at(sol: Solution, t: float) -> JointState:
    return JointState(*(sol.joints(np.array([t]), d)[0] for d in range(3)))


def solve_result(problem, *, verbose: bool, ipopt: dict | None, label: str,
                 start: tuple[np.ndarray, np.ndarray | None] | None = None) -> SolveResult:
    """IPOPT on ``problem`` from its initial guess, or from ``start`` = (x0, lam_g0 or None): a
    warm start (``WarmStart.guess``), with a line before and after when verbose."""
    x0, lam = start if start is not None else (None, None)
    if verbose:
        how = "" if start is None else f", warm-started{' with multipliers' if lam is not None else ''}"
        print(f"-- {label}: {problem.nlp.x.shape[0]} variables{how}", flush=True)
    res = problem.solve(x0, verbose=False, ipopt=ipopt, lam_g0=lam)
    if verbose:
        fb = res.stats.get("warm_fallback")
        given_up = f" ({fb['iterations']} of them with the previous multipliers, given up)" if fb else ""
        print(f"   {label}: {res.status}, {res.iterations} iterations{given_up}, {res.wall_time:.1f} s", flush=True)
    return res


def solve_piece(problem, *, verbose: bool, ipopt: dict | None, label: str,
                warm: WarmStart | None = None) -> tuple[Solution, SolveResult]:
    res = solve_result(problem, verbose=verbose, ipopt=ipopt, label=label,
                       start=warm.guess(problem) if warm is not None else None)
    return Solution(problem.tr, res.x), res


def walk_pieces(robot: Robot, p: WalkParams, *, verbose: bool = True, ipopt: dict | None = None,
                parts: tuple[str, ...] = ("start", "cyclic", "stop"), parallel: bool | None = None,
                warm: dict[str, WarmStart] | None = None) -> list[Piece]:
    """Solve the cyclic step, then the start and stop gaits that join it; the walk's pieces in
    order.  ``parts`` may leave out the start or the stop (``plan start`` / ``plan stop``).
    ``parallel``: build and solve the start gait in a second process, beside the cyclic step
    and then the stop gait (``unigait.parallel``; default where the machine can).  ``warm``:
    previous pieces ("start", "cyclic", "stop"; ``unigait.warm.pieces_from_dir``) to start
    those problems from; the others start cold."""
    warm = warm or {}
    L, T = p.step_length, p.period
    x1 = p.start_step + L  # the stance foot of the first cyclic step
    n = p.steps if "cyclic" in parts else 0
    p_cyc, p, k_box = obstacle_in_cyclic_step(robot, p, x1, n)
    cyc = CyclicProblem(robot, p_cyc)
    q0 = standing_posture(robot, cyc.fns, p)
    heights = {1: p.step_height, 2: p.step_height}
    # the start gait depends on the cyclic step only through its end state (bounds of its rows)
    # and its guess: it is built, with its solver's derivatives, in a forked child while the
    # cyclic step is solved here, then solved there while the stop gait is built and solved here
    # (unigait.parallel.start_job; one after another where the machine cannot)
    sched = start_schedule(robot, p) if "start" in parts else None
    job = None
    if sched is not None:
        job = start_job(lambda inbox: _start_gait(robot, p, sched, q0, heights, cyc, inbox, verbose=verbose,
                                                  ipopt=ipopt, warm=warm.get("start")), parallel=parallel)
    stop = stop_res = None
    try:
        csol, cres = solve_piece(cyc, verbose=verbose, ipopt=ipopt, label="cyclic step", warm=warm.get("cyclic"))
        if job is not None:
            job.send(cres.x)
        if "stop" in parts:
            # solved in its own frame (stance foot at x = 0) from the cyclic step's start state and
            # placed: the same problem for every N, whatever the rounding of footholds far along x
            # would do.  After an odd N the walk stands on the other foot, in the mirror image of
            # that state (the N-th step is not mirrored): the stop gait is then mirrored, as the
            # even cyclic steps are, rather than solved again from the mirrored state (a problem
            # that differs by rounding only, yet took 631 iterations instead of 90, or failed)
            stop = SequenceProblem(robot, p, stop_schedule(robot, p, stance="left", x=0.0), state_at(csol, 0.0),
                                   JointState.at_rest(q0), heights=heights, nodefns=cyc.fns, joins=(csol, "start"))
            stop_res = solve_result(stop, verbose=verbose, ipopt=ipopt, label="stop gait",
                                    start=warm["stop"].guess(stop) if "stop" in warm else None)
    except BaseException:  # the cyclic step or the stop gait failed (or an interrupt): the start gait is
        # not waited for
        if job is not None:
            job.cancel()
        raise
    start_out = job.result() if job is not None else None
    pieces: list[Piece] = []
    t = 0.0
    if start_out is not None:
        start_res, key = start_out
        start_tr = SequenceProblem.transcription(robot, p, sched, cyc.fns)  # the child's x layout
        pieces.append(Piece("start", Solution(start_tr, start_res.x), sched, start_res, structure=key))
        t = sched.t1
    for k in range(1, n + 1):
        pieces.append(Piece(f"c{k}", csol, cyc.schedule, cres if k == 1 else None, t, x1 + (k - 1) * L, k % 2 == 0,
                            k == k_box, structure_key(cyc.nlp) if k == 1 else None))
        t += T
    if stop is not None:
        x = x1 + n * L if "start" in parts else 0.0
        pieces.append(Piece("stop", Solution(stop.tr, stop_res.x), stop.schedule, stop_res, t, x, n % 2 == 1,
                            structure=structure_key(stop.nlp)))
    return pieces


def _start_gait(robot: Robot, p: WalkParams, schedule: Schedule, q0: np.ndarray, heights: dict[int, float],
                cyc: CyclicProblem, inbox: Inbox, *, verbose: bool, ipopt: dict | None,
                warm: WarmStart | None) -> tuple[SolveResult, str]:
    """The start gait from standing at q0 [rad] to the cyclic step's toe-off state: built (rows
    and the solver's derivatives) before that state is known, then solved from the cyclic step's
    x, which ``inbox`` gives.  Returns (its result, ``structure_key`` of its rows)."""
    pr = SequenceProblem(robot, p, schedule, JointState.at_rest(q0), None, heights=heights, nodefns=cyc.fns)
    oracle_of(pr.nlp)
    csol = Solution(cyc.tr, inbox.get())
    pr.set_ends(last=state_at(csol, 0.0), joins=(csol, "end"))
    res = solve_result(pr, verbose=verbose, ipopt=ipopt, label="start gait",
                       start=warm.guess(pr) if warm is not None else None)
    return res, structure_key(pr.nlp)


def obstacle_in_cyclic_step(robot: Robot, p: WalkParams, x1: float, n: int) -> tuple[WalkParams, WalkParams, int]:
    """(parameters of the cyclic step, of the start and stop gaits).  A box to step over must lie
    in the swing of one cyclic step (between its rear and front footholds); that step's frame gets
    it, and every cyclic step, being the same solution, clears a box there; start and stop get none."""
    box = p.obstacle
    if box is None:
        return p, p, 0
    L, a = p.step_length, robot.legs["left"].sole.length / 2
    for k in range(1, n + 1):
        dx = x1 + (k - 1) * L
        if dx - L + a < box["x0"] and box["x1"] < dx + L - a:
            local = p.model_copy(update={"obstacle_x": box["x0"] - dx})
            return local, p.model_copy(update={"obstacle_height": 0.0, "obstacle_depth": 0.0}), k
    from unigait.errors import ParameterError

    ranges = ", ".join(f"[{x1 + (k - 2) * L + a:.3f}, {x1 + k * L - a:.3f}]" for k in range(1, min(n, 3) + 1))
    raise ParameterError(f"obstacle_x = {box['x0']} m: in a walk the box must lie inside one cyclic step's swing, "
                         f"between its footholds' soles: x in {ranges}{' ...' if n > 3 else ''} m")


def combined_schedule(pieces: list[Piece], extra: dict | None = None) -> Schedule:
    phases, events, holds = [], {}, {}
    for pc in pieces:
        for ph in pc.phases():
            phases.append(ph)
            for f in ph.footholds.values():
                holds[(f.side, round(f.x, 9), round(f.y, 9))] = f
        for k, v in pc.schedule.events.items():
            events[f"{pc.name}.{k}"] = v + pc.dt
    first = phases[0]
    stance = first.anchor
    return Schedule(dict(sorted(events.items(), key=lambda kv: kv[1])), tuple(phases), tuple(holds.values()),
                    stance, other(stance), extra=dict(extra or {}))


def _solver_state(pc: Piece) -> dict:
    """A solved piece's multipliers with the key of its rows, for a warm start (``unigait.warm``)."""
    if pc.result is None or pc.result.lam_g is None or pc.structure is None:
        return {}
    return {"solver_state": {"structure": pc.structure, "lam_g": pc.result.lam_g.tolist()}}


def write_walk(directory: Path, robot: Robot, pieces: list[Piece], gait: dict,
               samples: Samples | None = None) -> dict:
    """Every file of a walk's plan directory (see the README's output contract).  ``samples``:
    the pieces' joined samples, if already computed."""
    world_box = gait.get("obstacle")
    s = combined_schedule(pieces, {"obstacle": world_box} if world_box else None)
    io.copy_robot(robot, directory)
    if samples is None:
        samples = walk_samples(robot, pieces)
    io.write_trajectory(directory / "trajectory.csv", robot.joint_names, samples)
    io.write_json(directory / "solution.json", {
        "pieces": [{"name": pc.name, "time_offset_s": pc.dt, "x_offset_m": pc.dx, "mirrored": pc.mirrored,
                    "t0": pc.schedule.t0, "t1": pc.schedule.t1, **pc.solution.to_dict(), **_solver_state(pc)}
                   for pc in pieces],
        "about": "each piece's splines in its own time and frame: world = mirror (y -> -y, legs swapped by the "
                 "robot's mirror map) if mirrored, then + x_offset_m; time = t + time_offset_s"})
    solved = [pc for pc in pieces if pc.result is not None]
    meta = {
        "format": io.FORMAT, "format_version": io.FORMAT_VERSION, "unigait_version": __version__,
        "robot": {**io.robot_section(robot), "urdf": "robot.urdf", "spec": "robot.toml"},
        "gait": gait, **s.to_dict(),
        "solver": {"status": "; ".join(f"{pc.name}: {pc.result.status}" for pc in solved),
                   "iterations": sum(pc.result.iterations for pc in solved),
                   "wall_time_s": sum(pc.result.wall_time for pc in solved),
                   "objective": sum(pc.result.objective for pc in solved),
                   "max_constraint_violation": max(pc.result.max_violation for pc in solved),
                   "pieces": {pc.name: {"status": pc.result.status, "iterations": pc.result.iterations,
                                        "wall_time_s": pc.result.wall_time, "objective": pc.result.objective,
                                        "linear_solver": pc.result.stats.get("linear_solver")}
                              for pc in solved}},
        "units": "SI; angles in rad; wrenches in the world frame about each sole centre",
    }
    io.write_json(directory / "plan.json", meta)
    return meta


def plan_walk(robot: Robot, p: WalkParams, out: Path, *, kind: str = "walk", verbose: bool = True,
              verify_fn=None, ipopt: dict | None = None, preset: str | None = None, parallel: bool | None = None,
              warm_start: str | Path | None = None):
    """Solve, write and verify a walk (or, with kind "start"/"stop", that gait alone) to ``out``.
    ``parallel``: see ``walk_pieces``.  ``warm_start``: a previous walk, start, stop or cyclic
    plan directory; each of its solved pieces starts the same piece here
    (``unigait.warm.pieces_from_dir``)."""
    from unigait.plan import PlanResult, VerificationError, summarize

    parts = {"walk": ("start", "cyclic", "stop"), "start": ("start",), "stop": ("stop",)}[kind]
    warm = pieces_from_dir(warm_start) if warm_start is not None else None
    t0 = time.perf_counter()
    pieces = walk_pieces(robot, p, verbose=verbose, ipopt=ipopt, parts=parts, parallel=parallel, warm=warm)
    gait = {"kind": kind, "preset": preset, "parameters": p.model_dump(),
            "pieces": [pc.name for pc in pieces], "planning_wall_time_s": time.perf_counter() - t0}
    if warm is not None:  # which pieces started warm, and which of them with multipliers
        keys = {name: key for key, (name, _) in WALK_PIECES.items()}
        gait["warm_start"] = {"from": str(warm_start), "pieces": {
            pc.name: warm_record(pc.result.stats)
            for pc in pieces if pc.result is not None and keys.get(pc.name) in warm}}
    box = next((pc.schedule.extra.get("obstacle") for pc in pieces if pc.schedule.extra.get("obstacle")), None)
    if box is not None:  # the cyclic step's box, in the world: at the step that crosses it
        pc = next(pc for pc in pieces if pc.crosses_box)
        side = box["lane"] if not pc.mirrored else other(box["lane"])
        gait["obstacle"] = {**box, "x0": box["x0"] + pc.dx, "x1": box["x1"] + pc.dx, "lane": side,
                            "y0": -box["y1"] if pc.mirrored else box["y0"], "y1": -box["y0"] if pc.mirrored else box["y1"]}
    with io.staged_directory(out) as tmp:
        samples = walk_samples(robot, pieces)  # sampled once, for the files and the summary
        meta = write_walk(tmp, robot, pieces, gait, samples)
        verification = None
        if verify_fn is not None:
            verification = verify_fn(tmp)
            meta["verification"] = verification
            io.write_json(tmp / "plan.json", meta)
            if not verification["pass"]:
                raise VerificationError(verification, p.nodes)
    first = next(pc for pc in pieces if pc.result is not None)
    return PlanResult(Path(out), replace(first.result), first.solution, verification or {},
                      summarize(meta, samples, verification))
