"""Re-planning at another speed on the same NLP (``GaitProblem.with_params``): the NLP's time scale
(``NLP.at``), the rows in reference seconds whose bounds scale with it (``Block.time_power``),
and the cores' parameters that follow it (``Lifting.param_rows``, ``CoreBatch``'s parameter
input).  The retimed problem must be the problem built anew at the new speed."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from unigait.gait.params import make_params
from unigait.oracle import Oracle
from unigait.plan import plan
from unigait.problem.cyclic import CyclicProblem
from unigait.problem.nlp import NLP
from unigait.solve import oracle_of, screened_rows
from unigait.verify import verify_plan


@pytest.fixture(scope="module")
def retimed(kid13):
    """(the dynamic step built at 0.4 m/s, the same NLP at 0.44 m/s, that step built anew)."""
    built = CyclicProblem(kid13, make_params("dynamic"))
    faster = make_params("dynamic", overrides={"speed": 0.44})
    return built, built.with_params(faster), CyclicProblem(kid13, faster)


def _rows_and_cost(problem, x):
    nlp = problem.nlp
    g = np.array(ca.Function("g", [nlp.x], [nlp.g])(x)).ravel()
    return g, float(ca.Function("f", [nlp.x], [nlp.f])(x)), nlp.lbg, nlp.ubg


def _assert_same_rows(view, fresh, x):
    """The same cost, rows (to rounding) and bounds (to the bit) at x in both problems."""
    gv, fv, lbv, ubv = _rows_and_cost(view, x)
    gf, ff, lbf, ubf = _rows_and_cost(fresh, x)
    assert fv == pytest.approx(ff, rel=1e-12)
    np.testing.assert_allclose(gv, gf, rtol=1e-10, atol=1e-9)
    np.testing.assert_array_equal(lbv, lbf)
    np.testing.assert_array_equal(ubv, ubf)


def test_a_speed_change_reuses_the_nlp_at_another_time_scale(retimed):
    built, view, fresh = retimed
    assert view is not built and view.built is built
    assert view.nlp.blocks is built.nlp.blocks and view.nlp.shared is built.nlp.shared
    assert view.nlp.time_scale == pytest.approx(0.4 / 0.44, rel=1e-15) and built.nlp.time_scale == 1.0
    # its own schedule and transcription, in real seconds: those of the step built anew
    np.testing.assert_allclose(view.tr.knots, fresh.tr.knots, rtol=0, atol=1e-15)
    assert view.schedule.events == pytest.approx(fresh.schedule.events, abs=1e-15)
    assert view.tr.unloaded == fresh.tr.unloaded
    # (the view's splines keep the built problem's bases, the fresh one's are its own: the same
    # up to rounding, and view.tr's are exactly those of the NLP it solves)
    assert all(a.local_basis() is b.local_basis() for a, b in zip(view.tr._splines, built.tr._splines))
    x_fresh = fresh.initial_guess()
    np.testing.assert_allclose(view.initial_guess(), x_fresh, rtol=0, atol=1e-12 * np.abs(x_fresh).max())


def test_the_retimed_nlp_is_the_nlp_built_at_the_new_speed(retimed, rng):
    """At any x: the same cost, rows and bounds (in the same order), in real units."""
    _, view, fresh = retimed
    assert [b.name for b in view.nlp.blocks] == [b.name for b in fresh.nlp.blocks]
    x0 = fresh.initial_guess()
    # the rows written on rates per reference second (or their derivatives), divided by s^k: the
    # rate limits, and zero rates or jumps
    assert {n for n, kk in zip(view.nlp.names, view.nlp.time_power) if kk} == {
        "joint velocity limit", "periodicity (mirror)", "wrench continuity", "normal force", "friction",
        "centre of pressure"}
    for x in (x0, x0 + 0.01 * rng.standard_normal(x0.size)):
        _assert_same_rows(view, fresh, x)


def test_the_oracle_at_the_new_time_scale_equals_the_fresh_oracle(retimed, rng):
    """The built oracle, given the view's parameters, gives the fresh problem's values and
    derivatives: the cores' time-scale rows follow p in the batches, the linear rows' constant
    Jacobians are scaled by s^-k."""
    built, view, fresh = retimed
    x = fresh.initial_guess() + 0.01 * rng.standard_normal(fresh.tr.offsets[-1])
    ob, of = Oracle(built.nlp), Oracle(fresh.nlp)
    assert ob._batches, "the core derivatives in batches (their parameter rows are what is tested)"
    lam = rng.standard_normal(ob.ng)
    for _ in range(2):  # and back: the parameters written into the batches' plans both ways
        gb, Jb = (np.array(ca.densify(v)) for v in ob.jac_g(x, view.nlp.p_value))
        gf, Jf = (np.array(ca.densify(v)) for v in of.jac_g(x, fresh.nlp.p_value))
        np.testing.assert_allclose(gb.ravel(), gf.ravel(), rtol=1e-10, atol=1e-9)
        assert np.abs(Jb - Jf).max() <= 1e-9 * np.abs(Jf).max()
        fb, grad_b = (np.array(v).ravel() for v in ob.grad_f(x, view.nlp.p_value))
        ff, grad_f = (np.array(v).ravel() for v in of.grad_f(x, fresh.nlp.p_value))
        assert fb == pytest.approx(ff, rel=1e-12)
        np.testing.assert_allclose(grad_b, grad_f, rtol=1e-9, atol=1e-9 * np.abs(grad_f).max())
        Hb = np.array(ca.densify(ob.hess_lag(x, view.nlp.p_value, 0.7, lam)))
        Hf = np.array(ca.densify(of.hess_lag(x, fresh.nlp.p_value, 0.7, lam)))
        assert np.abs(Hb - Hf).max() <= 1e-9 * np.abs(Hf).max()
        g1 = np.array(ob.jac_g(x, built.nlp.p_value)[0]).ravel()  # at s = 1 again: the built rows
        np.testing.assert_allclose(g1, _rows_and_cost(built, x)[0], rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("over", [{"speed": 0.44}, {"step_height": 0.05}])
def test_a_retimed_replan_is_the_fresh_plan_and_passes_the_verifier(retimed, kid13, tmp_path, over):
    """Solved on the built NLP (no new oracle), warm-started from the built plan: the fresh
    problem's optimum, and the written plan (real seconds) passes the independent verifier."""
    built = retimed[0]
    params = make_params("dynamic", overrides=over)
    view, fresh = built.with_params(params), CyclicProblem(kid13, params)
    assert view.built is built
    prev = built.solve(verbose=False)
    sub = built.nlp.rows(~screened_rows(built.nlp, built.screened_rows))
    known = oracle_of(sub)
    gait = {"kind": "cyclic", "preset": "dynamic", "parameters": view.params.model_dump()}
    res = plan(view.robot, view, tmp_path / "faster", gait=gait,
               verbose=False, verify_fn=verify_plan, x0=prev.x)
    assert res.verification["pass"]
    assert oracle_of(view.nlp.rows(~screened_rows(view.nlp, view.screened_rows))) is known
    assert len(known.solvers) == 1  # both solves had the same options: one IPOPT solver, set up once
    cold = fresh.solve(verbose=False)
    assert res.result.objective == pytest.approx(cold.objective, rel=1e-5)
    assert np.abs(res.result.x - cold.x).max() <= 1e-3 * np.abs(cold.x).max()
    assert res.solution.tr is view.tr  # sampled in real seconds


@pytest.mark.parametrize("over", [{"step_height": 0.05}, {"step_height": 0.03, "speed": 0.38}])
def test_a_step_height_change_sets_the_apex_rows_value_on_the_same_nlp(retimed, kid13, over):
    """Another step height (and speed): the built NLP with the apex height's value changed in a
    copy of its block, the same rows, bounds and cost as the step built anew; the built NLP's
    bounds stay."""
    built = retimed[0]
    params = make_params("dynamic", overrides=over)
    view, fresh = built.with_params(params), CyclicProblem(kid13, params)
    assert view.built is built and view.nlp.shared is built.nlp.shared
    before = built.nlp.lbg.copy()
    x = fresh.initial_guess()
    np.testing.assert_allclose(view.initial_guess(), x, rtol=0, atol=1e-12 * np.abs(x).max())  # (the bases' rounding)
    _assert_same_rows(view, fresh, x)
    np.testing.assert_array_equal(built.nlp.lbg, before)
    assert not np.array_equal(view.nlp.lbg, before)
    with pytest.raises(ValueError, match="no equality rows named 'apex'"):
        built.nlp.with_values({"apex": 0.1})


def test_other_changes_build_the_problem_anew(retimed, kid13):
    built = retimed[0]
    assert built.with_params(make_params("dynamic")) is built
    assert retimed[1].with_params(make_params("dynamic")) is built  # back to the built speed
    longer = built.with_params(make_params("dynamic", overrides={"step_length": 0.18}))
    assert longer.built is longer and longer.nlp is not built.nlp
    # a speed whose single support needs another section count is not a stretch of the schedule
    slow = built.with_params(make_params("dynamic", overrides={"speed": 0.15}))
    assert slow.built is slow and slow.tr.knots.size != built.tr.knots.size


def test_reference_time_rows_are_real_rates_at_any_time_scale():
    x = ca.MX.sym("x", 2)
    p = ca.MX.sym("p", 1)
    nlp = NLP(x, p=p, p_names=("time_scale",))
    nlp.add("rate limit", x, -2.0, 2.0, t=[0.5, 1.0], phase="a", unit="rad/s", time_power=1)
    nlp.add("angle limit", x, -3.0, 3.0, t=[0.5, 1.0], phase="a", unit="rad")
    half = nlp.at([0.5])
    assert nlp.time_scale == 1.0 and half.time_scale == 0.5
    np.testing.assert_array_equal(half.ubg, nlp.ubg)
    g = half.rows_at(np.array([1.5, 0.0]))  # 1.5 rad per reference second: 3 rad/s at s = 0.5
    np.testing.assert_allclose(g, [3.0, 0.0, 1.5, 0.0], rtol=1e-15)
    np.testing.assert_allclose(nlp.rows_at(np.array([1.5, 0.0])), [1.5, 0.0, 1.5, 0.0], rtol=1e-15)
    assert half.violations(g) == [{"name": "rate limit", "t": 0.25, "phase": "a", "value": 3.0, "lb": -2.0,
                                   "ub": 2.0, "violation": 1.0, "unit": "rad/s"}]
    with pytest.raises(ValueError, match="1 parameters"):
        nlp.at([0.5, 1.0])


def test_a_speed_sweep_plans_each_value_on_the_first_nlp(tmp_path, capsys):
    """``unigait plan cyclic --sweep speed=...``: one verified plan per value, each after the first
    warm-started from the one before and solved on the first one's NLP."""
    import json

    from unigait.cli import main

    out = tmp_path / "sweep"
    code = main(["plan", "cyclic", "--preset", "dynamic", "--sweep", "speed=0.4,0.44", "--quiet", "--no-report",
                 "--out", str(out)])
    assert code == 0
    metas = [json.loads((out / f"speed_{v}" / "plan.json").read_text()) for v in ("0.4", "0.44")]
    assert [m["gait"]["parameters"]["speed"] for m in metas] == [0.4, 0.44]
    assert all(m["verification"]["pass"] for m in metas)
    assert [m["gait"]["sweep"]["same_nlp"] for m in metas] == [False, True]
    assert "warm_start" not in metas[0]["gait"] and metas[1]["gait"]["warm_start"]["from"] == str(out / "speed_0.4")
    assert "same NLP" in capsys.readouterr().out


def test_a_sweep_value_out_of_range_stops_before_any_plan(tmp_path, capsys):
    from unigait.cli import main

    out = tmp_path / "sweep"
    assert main(["plan", "cyclic", "--sweep", "speed=0.4,1.5", "--quiet", "--no-report", "--out", str(out)]) == 2
    assert "speed" in capsys.readouterr().err and not out.exists()
    assert main(["plan", "cyclic", "--sweep", "speed", "--quiet", "--out", str(out)]) == 2
    assert "expected name=v1,v2" in capsys.readouterr().err


def test_a_kick_speed_change_solves_the_same_kick_nlp_and_passes_the_verifier(kid13, tmp_path):
    """The kick's ball position, speed and follow-through are its rows' values: another kick speed
    is the built kick's NLP with that value (the rows and bounds of the kick built anew), and its
    plan, warm-started from the first, passes the verifier."""
    from unigait.gait.params import KickParams
    from unigait.problem.kick import KickProblem

    built = KickProblem(kid13, make_params("paper-kick", model=KickParams))
    harder = make_params("paper-kick", model=KickParams, overrides={"kick_speed": 2.2})
    view, fresh = built.with_params(harder), KickProblem(kid13, harder)
    assert view.built is built and view.nlp.shared is built.nlp.shared
    x = fresh.initial_guess()
    _assert_same_rows(view, fresh, x)
    first = {"kind": "kick", "preset": "paper-kick", "parameters": built.params.model_dump()}
    plan(kid13, built, tmp_path / "first", gait=first, verbose=False, verify_fn=verify_plan)
    known = oracle_of(built.nlp)
    gait = {"kind": "kick", "preset": "paper-kick", "parameters": harder.model_dump()}
    res = plan(kid13, view, tmp_path / "harder", gait=gait, verbose=False, verify_fn=verify_plan,
               warm_start=tmp_path / "first")
    assert res.verification["pass"] and res.result.stats["warm_start"]
    assert oracle_of(view.nlp) is known  # (the kick screens no rows: its NLP's own oracle)


def test_a_kick_sweep_checks_its_values_as_kick_parameters(tmp_path, capsys):
    from unigait.cli import main

    out = tmp_path / "kicks"
    assert main(["plan", "kick", "--sweep", "kick_speed=2.0,9", "--quiet", "--no-report", "--out", str(out)]) == 2
    assert "kick_speed" in capsys.readouterr().err and not out.exists()


def test_the_rows_through_a_screened_oracle_are_the_whole_nlps(retimed, rng):
    """``Oracle.rows_of``: a screened solve's oracle gives its whole NLP's rows (the left-out
    ones too) through the compiled cores, as ``NLP.rows_at`` does in CasADi's VM, at any scale."""
    _, view, fresh = retimed
    sub = view.nlp.rows(~screened_rows(view.nlp, view.screened_rows))
    orc = oracle_of(sub)
    x = fresh.initial_guess() + 0.01 * rng.standard_normal(fresh.tr.offsets[-1])
    for nlp in (view.nlp, view.built.nlp):
        np.testing.assert_allclose(orc.rows_of(nlp, x, nlp.p_value), nlp.rows_at(x), rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(orc.rows(x, view.nlp.p_value), sub.rows_at(x), rtol=1e-12, atol=1e-10)
    with pytest.raises(ValueError, match="another lifting"):
        orc.rows_of(fresh.nlp, x, fresh.nlp.p_value)


def test_a_failed_sweep_plan_stops_it_and_lists_the_plans_before(tmp_path, capsys, monkeypatch):
    """The second plan fails (its solve is made to raise): the first stays written and is listed,
    the error names the value, and the exit status is 2."""
    import unigait.plan
    from unigait.cli import main
    from unigait.solve import SolveError

    real, calls = unigait.plan.plan, []

    def second_fails(*a, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise SolveError("Maximum_Iterations_Exceeded", [], 3)
        return real(*a, **kw)

    monkeypatch.setattr(unigait.plan, "plan", second_fails)
    out = tmp_path / "sweep"
    assert main(["plan", "cyclic", "--sweep", "speed=0.4,0.44", "--quiet", "--no-report", "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert "--sweep speed = 0.44" in captured.err and "the 1 plans before it are written" in captured.err
    assert (out / "speed_0.4" / "plan.json").exists() and not (out / "speed_0.44").exists()
    assert f"{out / 'speed_0.4'}/" in captured.out
