"""Warm starts (``unigait.warm``, ``unigait plan ... --warm-start DIR``): the mapping of a previous
solution onto a new problem, the multipliers reused only for the same rows, a re-plan after a
speed change, and refusals that name what is wrong."""

import json
import shutil

import numpy as np
import pytest

from unigait.cli import main
from unigait.gait.params import CyclicParams
from unigait.io import PlanFileError
from unigait.problem.cyclic import CyclicProblem
from unigait.warm import WARM_INFEASIBLE_TOL, WarmStart, WarmStartError, fit_mapped, pieces_from_dir, structure_key


def params_of(plan_dir, **over) -> CyclicParams:
    p = json.loads((plan_dir / "plan.json").read_text())["gait"]["parameters"]
    return CyclicParams(**{**p, **over})


def solution_x(plan_dir, problem) -> np.ndarray:
    """The decision vector of ``problem`` holding solution.json's splines (power coefficients)."""
    sol = json.loads((plan_dir / "solution.json").read_text())
    return problem.tr.pack(np.array(sol["joints"]["coeffs"]), [np.array(w["spline"]["coeffs"]) for w in sol["wrenches"]])


def test_same_problem_maps_to_the_solution_itself(kid13, static_plan_dir):
    """Same parameters: the refit reproduces the previous coefficients (a quartic per section is
    determined by its samples) and the multipliers are offered, row for row."""
    problem = CyclicProblem(kid13, params_of(static_plan_dir))
    ws = WarmStart.from_dir(static_plan_dir)
    x0, lam = ws.guess(problem)
    np.testing.assert_allclose(x0, solution_x(static_plan_dir, problem), atol=1e-9)
    assert lam is not None and lam.shape == (len(problem.nlp.lbg),)
    assert ws.structure == structure_key(problem.nlp)


def test_a_stretched_schedule_takes_the_coefficients_as_they_are(kid13, static_plan_dir, monkeypatch):
    """10 % faster with the same sections: each section maps onto the previous one over the same
    normalised time, so the guess is the previous coefficients, which a least-squares fit of the
    mapped motion reproduces (to 1e-9)."""
    p = params_of(static_plan_dir)
    problem = CyclicProblem(kid13, params_of(static_plan_dir, speed=1.1 * p.speed))
    ws = WarmStart.from_dir(static_plan_dir)
    assert problem.tr.spline.n_sections == ws.joints[0].n_sections
    x0, _ = ws.guess(problem)
    np.testing.assert_array_equal(x0, solution_x(static_plan_dir, problem))
    monkeypatch.setattr(WarmStart, "_mapped", fit_mapped)
    np.testing.assert_allclose(ws.guess(problem)[0], x0, atol=1e-9)


def test_other_rows_get_no_multipliers(kid13, static_plan_dir):
    problem = CyclicProblem(kid13, params_of(static_plan_dir, sections=4))
    x0, lam = WarmStart.from_dir(static_plan_dir).guess(problem)
    assert lam is None and x0.shape == (problem.nlp.x.shape[0],)


def test_replan_after_a_speed_change(static_plan_dir, tmp_path):
    """10 % faster from the static plan: converges and passes the verifier, and says where it
    started from (the iteration counts against cold starts are in benchmarks/solve.py --warm)."""
    out = tmp_path / "faster"
    speed = 1.1 * params_of(static_plan_dir).speed
    code = main(["plan", "cyclic", "--preset", "static", "--set", f"speed={speed}", "--warm-start",
                 str(static_plan_dir), "--quiet", "--no-report", "--out", str(out)])
    assert code == 0
    meta = json.loads((out / "plan.json").read_text())
    assert meta["verification"]["pass"]
    ws = meta["gait"]["warm_start"]
    assert {k: ws[k] for k in ("from", "multipliers")} == {"from": str(static_plan_dir), "multipliers": True}
    # the previous motion played 10 % faster breaks the joint velocity limit it was at: the slacks
    # then start further inside their bounds (unigait.warm.WARM_INFEASIBLE_IPOPT)
    assert ws["guess_violation"] > WARM_INFEASIBLE_TOL


def test_replan_of_the_same_problem_is_immediate(kid13, static_plan_dir):
    """From its own solution and multipliers the same problem is solved in a few iterations (the
    cold solve of this plan took tens): fails if the mapping or the multipliers are wrong."""
    from unigait.solve import solve

    problem = CyclicProblem(kid13, params_of(static_plan_dir))
    x0, lam = WarmStart.from_dir(static_plan_dir).guess(problem)
    r = solve(problem.nlp, x0, verbose=False, lam_g0=lam)
    cold = json.loads((static_plan_dir / "plan.json").read_text())["solver"]["iterations"]
    assert r.iterations <= 10 < cold
    assert r.stats["warm_guess_violation"] <= WARM_INFEASIBLE_TOL  # its own optimum meets every row


def test_a_warm_replan_leaves_out_the_rows_far_from_their_bounds(kid13, static_plan_dir):
    """10 % faster on the same NLP: the first solve leaves out the two-sided rows far from their
    bounds at the guess (most joint velocity limits; ``unigait.solve.far_rows``) through a view
    of the screened rows' oracle, not an oracle of their own, and reaches the optimum that the
    warm start with those rows in reaches, with zero multipliers on them."""
    from unigait.oracle import RowsView
    from unigait.solve import screened_rows, solve

    built = CyclicProblem(kid13, params_of(static_plan_dir))
    problem = built.with_params(params_of(static_plan_dir, speed=1.1 * params_of(static_plan_dir).speed))
    x0, lam = WarmStart.from_dir(static_plan_dir).guess(problem)
    r = problem.solve(x0, verbose=False, lam_g0=lam)
    screen = r.stats["screen"]
    assert screen["far_rows_left_out"] > 1000 and screen["rounds"] == 1
    base = problem.nlp.rows(~screened_rows(problem.nlp, problem.screened_rows))
    (view,) = base.shared["views"].values()
    assert isinstance(view[1][("view oracle", True)], RowsView)
    with_rows = solve(problem.nlp, x0, verbose=False, lam_g0=lam, ipopt=problem.ipopt(), screen=problem.screened_rows)
    assert "far_rows_left_out" not in with_rows.stats["screen"] or with_rows.stats["screen"]["far_rows_left_out"] == 0
    assert r.objective == pytest.approx(with_rows.objective, rel=1e-5)
    assert r.max_violation <= 1e-6  # every row, the left-out ones too
    assert (r.lam_g == 0).sum() >= screen["rows_left_out"]


def test_a_warm_replan_lags_its_hessian_to_the_same_optimum(kid13, static_plan_dir):
    """10 % faster: IPOPT's Hessian evaluated at every third iteration (the cyclic kind's
    ``warm_hessian_every``) and at every one reach the same optimum, every row met; the lagged
    solve evaluates it about a third as often as it iterates."""
    from unigait.solve import solve

    built = CyclicProblem(kid13, params_of(static_plan_dir))
    problem = built.with_params(params_of(static_plan_dir, speed=1.1 * params_of(static_plan_dir).speed))
    x0, lam = WarmStart.from_dir(static_plan_dir).guess(problem)
    every = problem.warm_hessian_every
    assert every == 3
    lagged = problem.solve(x0, verbose=False, lam_g0=lam)
    exact = solve(problem.nlp, x0, verbose=False, lam_g0=lam, ipopt=problem.ipopt(), screen=problem.screened_rows,
                  warm_screen=True)
    assert exact.stats["n_hessian_evaluations"] == exact.iterations
    n = lagged.stats["n_hessian_evaluations"]
    assert -(-lagged.iterations // every) <= n <= lagged.iterations // every + 1
    assert lagged.objective == pytest.approx(exact.objective, rel=1e-5)
    assert lagged.max_violation <= 1e-6


def test_refusals_name_the_problem(kid13, static_plan_dir, walk_plan_dir, kick_plan_dir, tmp_path, capsys):
    problem = CyclicProblem(kid13, params_of(static_plan_dir))
    with pytest.raises(WarmStartError, match="kick plan"):
        WarmStart.from_dir(kick_plan_dir).guess(problem)
    with pytest.raises(WarmStartError, match="several pieces"):
        WarmStart.from_dir(walk_plan_dir)
    broken = tmp_path / "broken"
    shutil.copytree(static_plan_dir, broken)
    (broken / "solution.json").write_text("{\"joints\": ")
    with pytest.raises(PlanFileError, match="solution.json"):
        WarmStart.from_dir(broken)
    code = main(["plan", "cyclic", "--preset", "static", "--warm-start", str(tmp_path / "nothing"), "--quiet",
                 "--no-report", "--out", str(tmp_path / "out")])
    assert code == 2 and not (tmp_path / "out").exists()
    assert "nothing" in capsys.readouterr().err


def walk_iterations(plan_dir) -> dict[str, int]:
    return {k: v["iterations"] for k, v in json.loads((plan_dir / "plan.json").read_text())["solver"]["pieces"].items()}


def test_walk_pieces_map_onto_their_own_phases(walk_plan_dir, static_plan_dir, kick_plan_dir):
    """A walk's plan gives its three solved pieces, each in its own time (phases from 0), with the
    multipliers of its rows; a cyclic plan gives the cyclic piece; a kick's is refused."""
    pieces = pieces_from_dir(walk_plan_dir)
    assert set(pieces) == {"start", "cyclic", "stop"}
    assert {ws.kind for ws in pieces.values()} == {"sequence", "cyclic"}
    for ws in pieces.values():
        assert min(t0 for t0, _ in ws.phases.values()) == pytest.approx(0.0, abs=1e-12)
        assert ws.lam_g is not None and ws.structure
    assert "shift" in pieces["start"].phases and "ssp_rise" in pieces["cyclic"].phases
    cyclic = pieces_from_dir(static_plan_dir)
    assert set(cyclic) == {"cyclic"} and cyclic["cyclic"].kind == "cyclic"
    with pytest.raises(WarmStartError, match="kick plan"):
        pieces_from_dir(kick_plan_dir)


def test_replan_of_the_same_walk_is_immediate(walk_plan_dir, tmp_path):
    """The same walk from its own plan: every piece starts at its solution with its multipliers
    and converges in a few iterations (fails if a piece's mapping, phases or multipliers are
    wrong: cold, each took tens)."""
    out = tmp_path / "again"
    params = json.loads((walk_plan_dir / "plan.json").read_text())["gait"]["parameters"]
    code = main(["plan", "walk", "--steps", str(params["steps"]), "--warm-start", str(walk_plan_dir), "--quiet",
                 "--no-report", "--out", str(out)])
    assert code == 0
    meta = json.loads((out / "plan.json").read_text())
    assert meta["verification"]["pass"]
    pieces = meta["gait"]["warm_start"]["pieces"]
    assert set(pieces) == {"start", "c1", "stop"}
    assert all(pc["multipliers"] for pc in pieces.values()), pieces
    # the cyclic step starts at its own solution; the start and stop gaits' boundary states are
    # the cyclic step's, which its re-solve moves within IPOPT's tolerance (their accelerations by
    # 3.6e-4 to 3.8e-3 rad/s^2 so far, as the re-solve's last steps fall); a wrong mapping breaks
    # rows by 0.1 or more
    assert pieces["c1"]["guess_violation"] <= WARM_INFEASIBLE_TOL, pieces
    assert all(pieces[k]["guess_violation"] <= 10 * WARM_INFEASIBLE_TOL for k in ("start", "stop")), pieces
    cold, warm = walk_iterations(walk_plan_dir), walk_iterations(out)
    assert all(warm[k] <= 10 < cold[k] for k in cold), (warm, cold)


def test_walk_replan_after_a_speed_change(walk_plan_dir, tmp_path):
    """10 % faster from the walk's plan: every piece warm-started, fewer iterations in all than the
    previous cold plan took, and the verifier passes (times: benchmarks/solve.py --warm).  Not
    piece by piece: the stop gait's count moves with the derivatives' rounding (warm 31 or 43
    against cold 42 or 40 with the same derivatives to 11 digits), the sum does not."""
    out = tmp_path / "faster"
    params = json.loads((walk_plan_dir / "plan.json").read_text())["gait"]["parameters"]
    code = main(["plan", "walk", "--steps", str(params["steps"]), "--set", f"speed={1.1 * params['speed']}",
                 "--warm-start", str(walk_plan_dir), "--quiet", "--no-report", "--out", str(out)])
    assert code == 0
    meta = json.loads((out / "plan.json").read_text())
    assert meta["verification"]["pass"]
    assert set(meta["gait"]["warm_start"]["pieces"]) == {"start", "c1", "stop"}
    cold, warm = walk_iterations(walk_plan_dir), walk_iterations(out)
    assert sum(warm.values()) < sum(cold.values()), (warm, cold)


def test_misleading_multipliers_are_given_up(kid13, static_plan_dir, monkeypatch):
    """A primal-dual warm start that reaches unigait.warm.WARM_MAX_ITER is given up: the same
    guess is solved again without the multipliers, and the result says so and counts both."""
    import unigait.warm
    from unigait.solve import solve

    problem = CyclicProblem(kid13, params_of(static_plan_dir))
    x0, lam = WarmStart.from_dir(static_plan_dir).guess(problem)
    monkeypatch.setattr(unigait.warm, "WARM_MAX_ITER", 2)
    # wrong signs, far too large; the warm attempt's Hessian at every second iteration
    r = solve(problem.nlp, x0, verbose=False, lam_g0=-100.0 * lam, warm_hessian_every=2)
    fb = r.stats["warm_fallback"]
    assert fb["status"] == "Maximum_Iterations_Exceeded" and fb["iterations"] == 2
    assert r.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and not r.stats["warm_start"]
    assert r.iterations > fb["iterations"] and r.max_violation < 1e-6
    # the cold solve's Hessian at every iteration, the given-up attempt's at its first of two
    assert r.stats["n_hessian_evaluations"] == r.iterations - fb["iterations"] + 1


def test_row_violation_is_the_worst_broken_row():
    """The warm start's test of its guess (unigait.solve.row_violation): the worst broken row,
    equality or inequality, in its own unit; 0 where every row holds."""
    import casadi as ca

    from unigait.problem.nlp import NLP
    from unigait.solve import row_violation

    x = ca.MX.sym("x", 2)
    nlp = NLP(x)
    nlp.add("cap", x[0], -np.inf, 1.0, t=0.0, phase="p")
    nlp.add("band", x[0] + x[1], 0.0, 4.0, t=0.0, phase="p")
    nlp.equal("pin", x[1], 0.0, t=0.0, phase="p")
    assert row_violation(nlp, np.array([0.5, 0.0])) == 0.0
    assert row_violation(nlp, np.array([0.5, 3.0])) == pytest.approx(3.0)  # pin: 3 != 0
    assert row_violation(nlp, np.array([2.0, 0.5])) == pytest.approx(1.0)  # cap: 2 > 1
    assert row_violation(nlp, np.array([-1.0, -0.5])) == pytest.approx(1.5)  # band: -1.5 < 0


def test_kick_replan_after_a_kick_speed_change_passes_the_verifier(kick_plan_dir, tmp_path):
    """The kick re-planned 10 % faster from its plan: converges with the previous multipliers and
    passes the verifier.  Before the kick's swing sole was bounded between its nodes
    (``terms.add_clearance_grid``), this re-plan's optimum put the kicking sole 2 mm below the
    ground between two nodes and the verifier refused it."""
    out = tmp_path / "harder"
    params = json.loads((kick_plan_dir / "plan.json").read_text())["gait"]["parameters"]
    code = main(["plan", "kick", "--set", f"kick_speed={1.1 * params['kick_speed']}", "--warm-start",
                 str(kick_plan_dir), "--quiet", "--no-report", "--out", str(out)])
    assert code == 0
    meta = json.loads((out / "plan.json").read_text())
    assert meta["verification"]["pass"] and meta["gait"]["warm_start"]["multipliers"]
