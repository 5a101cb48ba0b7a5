"""Plan a gait end to end: build the problem, solve it, write the plan directory, verify it.

A plan is only written when the solve converged *and* the independent verifier passed; both run
on a staged copy that replaces the output directory only at the end.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from unigait import __version__
from unigait import io
from unigait.errors import UnigaitError
from unigait.gait.params import CyclicParams
from unigait.robot import Robot
from unigait.solution import Solution
from unigait.solve import SolveResult
from unigait.warm import WarmStart, structure_key, warm_record


#: The largest ``nodes`` a gait's parameters allow (``CyclicParams.nodes``).
NODES_MAX = next(m.le for m in CyclicParams.model_fields["nodes"].metadata if getattr(m, "le", None) is not None)


class VerificationError(UnigaitError):
    """The verifier refused a converged plan.  ``nodes``: the plan's Gauss-Legendre nodes per
    section (its ``nodes`` parameter), named in a hint: the solver met every row at its nodes, so
    a bound checked every millisecond can break between them."""

    def __init__(self, report: dict, nodes: int | None = None):
        self.report = report
        bad = [c for c in report["checks"] if not c["pass"]]
        lines = ["the independent verification failed:"]
        for c in bad[:8]:
            lines.append(f"  {c['name']:<32s} worst {c['worst']:.3g} {c['unit']} at t = {c['t']:.3f} s "
                         f"(tolerance {c['tolerance']:.3g})")
        if nodes is not None and nodes < NODES_MAX:
            lines.append(f"The solver met every row at its nodes; the verifier checks every millisecond. A bound "
                         f"broken between nodes may hold with more of them: --set nodes={nodes + 1} "
                         f"(this plan: {nodes} per section, at most {NODES_MAX}).")
        super().__init__("\n".join(lines))


@dataclass
class PlanResult:
    out: Path
    result: SolveResult
    solution: Solution
    verification: dict
    summary: str


def plan_json(robot: Robot, problem, result: SolveResult, *, gait: dict) -> dict:
    s = problem.schedule
    return {
        "format": io.FORMAT,
        "format_version": io.FORMAT_VERSION,
        "unigait_version": __version__,
        "robot": {**io.robot_section(robot), "urdf": "robot.urdf", "spec": "robot.toml"},
        "gait": gait,
        **s.to_dict(),
        "solver": {"status": result.status, "iterations": result.iterations, "wall_time_s": result.wall_time,
                   "objective": result.objective, "max_constraint_violation": result.max_violation,
                   "linear_solver": result.stats.get("linear_solver")},
        "units": "SI; angles in rad; wrenches in the world frame about each sole centre",
    }


def write_plan(directory: Path, robot: Robot, problem, solution: Solution, result: SolveResult, gait: dict) -> dict:
    """Write every file of a plan into ``directory`` (which exists).  Returns plan.json's dict."""
    s = problem.schedule
    io.copy_robot(robot, directory)
    t = io.sample_times(s.t0, s.t1, s.events)
    io.write_trajectory(directory / "trajectory.csv", robot.joint_names, solution.sample(t))
    sol = solution.to_dict()
    if result.lam_g is not None:  # for a warm start of the same rows (unigait.warm)
        sol["solver_state"] = {"structure": structure_key(problem.nlp), "lam_g": result.lam_g.tolist()}
    io.write_json(directory / "solution.json", sol)
    meta = plan_json(robot, problem, result, gait=gait)
    io.write_json(directory / "plan.json", meta)
    return meta


def summarize(meta: dict, samples, verification: dict | None) -> str:
    names = meta["robot"]["joint_names"]
    peak = np.max(np.abs(samples.tau), axis=0)
    sv = meta["solver"]
    lines = [
        f"status      {sv['status']}  ({sv['iterations']} iterations, {sv['wall_time_s']:.2f} s)",
        f"cost        {sv['objective']:.4g}  (integral of tau^T tau + weighted u^T u)",
        "peak |tau|  " + ", ".join(f"{n} {v:.2f}" for n, v in zip(names, peak)) + "  [N m]",
    ]
    if verification is not None:
        zmp = next((c for c in verification["checks"] if c["name"] == "zmp in support polygon"), None)
        if zmp is not None:
            lines.append(f"zmp margin  {-zmp['worst'] * 1000:.1f} mm inside the support polygon (worst)")
        lines.append(f"verify      {'passed' if verification['pass'] else 'FAILED'}")
    return "\n".join(lines)


def plan(robot: Robot, problem, out: Path, *, gait: dict, verbose: bool = True, x0=None,
         verify_fn=None, ipopt: dict | None = None, warm_start: WarmStart | str | Path | None = None) -> PlanResult:
    """Solve ``problem`` and write the verified plan to ``out``.  warm_start: a previous plan
    (directory or ``WarmStart``) of the same gait kind to start from instead of ``x0`` or the
    problem's own initial guess (see ``unigait.warm``)."""
    lam_g0 = None
    if warm_start is not None:
        ws = warm_start if isinstance(warm_start, WarmStart) else WarmStart.from_dir(warm_start)
        x0, lam_g0 = ws.guess(problem)
    if x0 is None:
        x0 = problem.initial_guess()
    result = problem.solve(x0, verbose=verbose, ipopt=ipopt, lam_g0=lam_g0)
    if warm_start is not None:
        gait = {**gait, "warm_start": {"from": ws.source, **warm_record(result.stats)}}
    solution = Solution(problem.tr, result.x)
    with io.staged_directory(out) as tmp:
        meta = write_plan(tmp, robot, problem, solution, result, gait)
        verification = None
        if verify_fn is not None:
            t0 = time.perf_counter()
            verification = verify_fn(tmp)
            verification["wall_time_s"] = time.perf_counter() - t0
            meta["verification"] = verification
            io.write_json(tmp / "plan.json", meta)
            if not verification["pass"]:
                raise VerificationError(verification, problem.params.nodes)
    samples = solution.sample(np.linspace(problem.schedule.t0, problem.schedule.t1, 201))
    return PlanResult(Path(out), result, solution, verification or {}, summarize(meta, samples, verification))
