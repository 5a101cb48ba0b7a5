"""Constraint screening (``unigait.solve.solve(..., screen=...)``): rows left out of the first
solve are checked at its solution and taken in when violated; the result is for every row."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from unigait.problem.nlp import NLP
from unigait.solve import far_rows, screened_rows, solve


def toy(cap: float) -> NLP:
    """min (x0 - 2)^2 + (x1 - 2)^2 with x0 <= cap ("cap", screenable) and x0 + x1 <= 10."""
    x = ca.MX.sym("x", 2)
    nlp = NLP(x)
    nlp.minimize((x[0] - 2) ** 2 + (x[1] - 2) ** 2)
    nlp.add("cap", x[0], -np.inf, cap, t=0.0, phase="all")
    nlp.add("sum", x[0] + x[1], -np.inf, 10.0, t=0.0, phase="all")
    nlp.equal("tie", x[1] - 2.0, t=0.0, phase="all")
    return nlp


def test_a_violated_left_out_row_is_taken_in():
    res = solve(toy(1.0), np.zeros(2), verbose=False, screen=("cap",))
    # the second round starts where the first broke the cap (its slack 1e-2 inside the bound,
    # unigait.warm.WARM_INFEASIBLE_IPOPT); at IPOPT's complementarity tolerance 1e-4 (the slack
    # times the cap's multiplier, 2) it may stop up to 5e-5 inside the cap (with the warm start's
    # centrality term, 1.1e-5)
    assert res.x == pytest.approx([1.0, 2.0], abs=5e-5)
    assert res.stats["screen"] == {"rows_left_out": 0, "far_rows_left_out": 0, "rounds": 2,
                                   "failed_round_iterations": 0}
    assert res.lam_g.shape == (3,) and res.lam_g[0] > 0.1  # the cap binds: its multiplier is 2 (x0 - 2)
    assert res.max_violation <= 1e-8


def test_an_inactive_left_out_row_stays_out_with_a_zero_multiplier():
    res = solve(toy(5.0), np.zeros(2), verbose=False, screen=("cap",))
    assert res.x == pytest.approx([2.0, 2.0], abs=1e-6)
    assert res.stats["screen"]["rows_left_out"] == 1 and res.stats["screen"]["rounds"] == 1
    assert res.lam_g[0] == 0.0


def boxed(lo: float, hi: float) -> NLP:
    """min (x0 - 5)^2 + (x1 - 1)^2 with lo <= x0 <= hi and -3 <= x1 <= 3 (two-sided rows) and
    x0 - x1 = x0 - 1 (an equality that holds everywhere x1 = 1)."""
    x = ca.MX.sym("x", 2)
    nlp = NLP(x)
    nlp.minimize((x[0] - 5) ** 2 + (x[1] - 1) ** 2)
    nlp.add("box", x[0], lo, hi, t=0.0, phase="all")
    nlp.add("wide", x[1], -3.0, 3.0, t=0.0, phase="all")
    nlp.equal("tie", x[1] - 1.0, t=0.0, phase="all")
    return nlp


def test_far_rows_are_the_two_sided_rows_a_tenth_of_their_width_inside():
    from unigait.warm import WARM_SCREEN_SLACK

    nlp = toy(1.0)  # one-sided rows each the only one of its kind (no spread), and an equality: never far
    assert not far_rows(nlp, np.array([-100.0, -100.0, 0.0])).any()
    nlp = boxed(-1.0, 1.0)
    edge = 1.0 - 2.0 * WARM_SCREEN_SLACK  # where the box's slack is that fraction of its width 2
    assert far_rows(nlp, np.array([edge - 0.01, 0.0, 0.0])).tolist() == [True, True, False]
    assert far_rows(nlp, np.array([edge + 0.01, 2.9, 0.0])).tolist() == [False, False, False]
    assert far_rows(nlp, np.array([1.5, -3.5, 0.0])).tolist() == [False, False, False]  # broken rows are near


def test_one_sided_rows_are_far_a_twentieth_of_their_kinds_spread_inside():
    from unigait.warm import WARM_SCREEN_SPREAD

    x = ca.MX.sym("x", 4)
    nlp = NLP(x)
    nlp.minimize(ca.sumsqr(x))
    nlp.add("floor", x[:3], 0.0, np.inf, t=np.zeros(3), phase="all")  # three rows, lower bounds
    nlp.add("ceiling", x[3], -np.inf, 1.0, t=0.0, phase="all")  # one row: no spread
    step = 2.0 * WARM_SCREEN_SPREAD  # the floor rows' spread at each g below is 2
    assert far_rows(nlp, np.array([0.0, step - 0.01, 2.0, -5.0])).tolist() == [False, False, True, False]
    assert far_rows(nlp, np.array([0.0, step + 0.01, 2.0, -5.0])).tolist() == [False, True, True, False]
    # a broken row is never far
    assert far_rows(nlp, np.array([-0.5, 0.5, 1.5, -5.0])).tolist() == [False, True, True, False]


def test_a_warm_start_leaves_far_rows_out_and_takes_in_the_ones_it_breaks():
    """From x = (0, 0) both two-sided rows are far from their bounds: the first solve has neither,
    its optimum (5, 1) breaks the box, which the second takes in; the wide row stays out."""
    res = solve(boxed(-1.0, 1.0), np.zeros(2), verbose=False, lam_g0=np.zeros(3), warm_screen=True)
    assert res.x == pytest.approx([1.0, 1.0], abs=5e-5)
    assert res.stats["screen"] == {"rows_left_out": 1, "far_rows_left_out": 1, "rounds": 2,
                                   "failed_round_iterations": 0}
    assert res.lam_g.shape == (3,) and res.lam_g[1] == 0.0
    assert res.lam_g[0] == pytest.approx(8.0, rel=1e-3)  # the box binds: its multiplier 2 (5 - 1)
    assert res.max_violation <= 1e-8
    for kw in ({}, {"lam_g0": np.zeros(3)}):  # cold, or warm without warm_screen: no row left out
        assert "screen" not in solve(boxed(-1.0, 1.0), np.zeros(2), verbose=False, **kw).stats


def test_a_warm_start_takes_in_a_broken_named_rows_kind_through_a_view():
    """Three "cap" rows (x0 <= 1, 8, 9) and an "other" row, all named: the first solve breaks
    x0 <= 1.  The rows' oracle of the second takes in every cap row (one oracle per set of
    kinds, for later re-plans), and the two caps that hold stay out of IPOPT's rows through its
    view; the result holds every row."""
    x = ca.MX.sym("x", 2)
    nlp = NLP(x)
    nlp.minimize((x[0] - 2) ** 2 + (x[1] - 2) ** 2)
    for cap in (1.0, 8.0, 9.0):
        nlp.add("cap", x[0], -np.inf, cap, t=0.0, phase="all")
    nlp.add("other", x[1], -np.inf, 9.0, t=0.0, phase="all")
    nlp.equal("tie", x[1] - 2.0, t=0.0, phase="all")
    res = solve(nlp, np.zeros(2), verbose=False, lam_g0=np.zeros(5), screen=("cap", "other"), warm_screen=True)
    assert res.x == pytest.approx([1.0, 2.0], abs=5e-5)
    assert res.stats["screen"]["rounds"] == 2 and res.stats["screen"]["rows_left_out"] == 3
    assert res.lam_g[0] > 0.1 and (res.lam_g[1:4] == 0.0).all()
    assert res.max_violation <= 1e-8
    kinds_in = np.array([True, True, True, False, True]).tobytes()  # every cap row and the tie
    assert [key[1] for key in nlp.shared["subsets"]].count(kinds_in) == 1


def test_only_inequality_rows_of_the_named_kinds_are_screened():
    nlp = toy(1.0)
    assert screened_rows(nlp, ("cap", "tie")).tolist() == [True, False, False]


def test_screened_cyclic_step_is_a_kkt_point_of_the_whole_problem(kid13):
    from unigait.gait.params import make_params
    from unigait.oracle import Oracle
    from unigait.problem.cyclic import CyclicProblem

    problem = CyclicProblem(kid13, make_params("dynamic"))
    x0 = problem.initial_guess()
    screened = problem.solve(x0, verbose=False)
    full = solve(problem.nlp, x0, verbose=False, ipopt=problem.ipopt())
    assert screened.stats["screen"]["rows_left_out"] > 1000
    assert screened.objective == pytest.approx(full.objective, rel=1e-5)
    assert screened.max_violation <= 1e-6  # over every row, the left-out ones too
    # stationarity of the whole problem's Lagrangian with the returned multipliers (zero on the
    # rows left out): the screened optimum is a KKT point of every row
    orc = Oracle(problem.nlp)
    grad = np.array(orc.grad_f(screened.x, orc.nlp.p_value)[1]).ravel()
    J = orc.jac_g(screened.x, orc.nlp.p_value)[1].sparse()
    residual = grad + J.T @ screened.lam_g
    assert np.max(np.abs(residual)) <= 1e-4 * np.max(np.abs(grad))
