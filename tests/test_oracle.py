"""The lifted NLP and its structured oracle against CasADi's own derivatives of the inlined NLP.

Fast: the reduced static problem, the oracle's core functions in CasADi's virtual machine (the
compiled ones compute the same expressions; one slow test compares them)."""

from __future__ import annotations

import gc

import casadi as ca
import numpy as np
import pytest

from unigait.gait.params import make_params
from unigait.model.model import SymbolicModel
from unigait.oracle import Oracle
from unigait.problem.cyclic import CyclicProblem
from unigait.problem.nodes import NodeFunctions

PARAMS = {"sections": 2}


@pytest.fixture(scope="module")
def problems(kid13):
    """(inlined, lifted) builds of the reduced static step, sharing the node functions."""
    fns = NodeFunctions(SymbolicModel(kid13))
    prm = make_params("static", overrides=PARAMS)
    return CyclicProblem(kid13, prm, nodefns=fns, lifted=False), CyclicProblem(kid13, prm, nodefns=fns, lifted=True)


@pytest.fixture(scope="module")
def oracle(problems):
    return Oracle(problems[1].nlp, compiled=False)


@pytest.fixture(scope="module")
def point(problems):
    """A random point near the initial guess, random multipliers and cost factor."""
    rng = np.random.default_rng(20261214)
    x0 = problems[0].initial_guess()
    ng = problems[0].nlp.g.shape[0]
    return x0 + 0.02 * rng.standard_normal(x0.size), rng.standard_normal(ng), 0.7


@pytest.fixture(scope="module")
def reference(problems):
    """CasADi's own derivatives of the inlined NLP (its AD on the MX graph; expanding it first
    gives the same numbers but takes 25 s), columnwise: (x, V (nx, 12), lam, sigma) ->
    (g, f, J V, grad f, H V) with H the Lagrangian's Hessian."""
    nlp = problems[0].nlp
    x, nx, ng = nlp.x, nlp.x.shape[0], nlp.g.shape[0]
    V, lam, s = ca.MX.sym("V", nx, 12), ca.MX.sym("lam", ng), ca.MX.sym("s")
    g, f = nlp.g, nlp.f
    grad_l = ca.gradient(s * f + ca.dot(lam, g), x)
    return ca.Function("ref", [x, V, lam, s], [g, f, ca.jtimes(g, x, V), ca.gradient(f, x),
                                                ca.jtimes(grad_l, x, V)])


def dense(m) -> np.ndarray:
    return np.array(ca.DM(m).full())


def rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def test_lifted_nlp_is_the_inlined_one(problems, point):
    old, new = (p.nlp for p in problems)
    assert [b.name for b in old.blocks] == [b.name for b in new.blocks]
    assert np.array_equal(old.lbg, new.lbg) and np.array_equal(old.ubg, new.ubg)
    fo = ca.Function("old", [old.x], [old.g, old.f])
    fn = ca.Function("new", [new.x], [new.g, new.f])
    x = point[0]
    (go, Fo), (gn, Fn) = fo(x), fn(x)
    assert rel(gn, go) < 1e-10 and abs(float(Fn - Fo)) <= 1e-10 * abs(float(Fo))


def test_lifted_inputs_are_the_affine_map(problems, point):
    nlp = problems[1].nlp
    lay = nlp.lifting.layout(nlp.x)
    x = point[0]
    for k in lay.keys:
        Zk = ca.horzcat(*[g.Z for g in nlp.lifting.groups if g.key == k])
        want = dense(ca.Function("z", [nlp.x], [ca.vec(Zk)])(x)).ravel()
        o = lay.z_offset[k]
        got = (dense(lay.S) @ x + lay.c)[o: o + want.size]
        assert rel(got, want) < 1e-13


def columns(nx: int) -> np.ndarray:
    """12 columns of the decision vector: spread over joint and wrench coefficients."""
    return np.unique(np.linspace(0, nx - 1, 12).astype(int))


def test_oracle_values_and_derivatives_equal_casadis(problems, oracle, point, reference):
    x, lam, sigma = point
    nx = x.size
    cols = columns(nx)
    E = np.zeros((nx, 12))
    E[cols, np.arange(len(cols))] = 1.0
    g_ref, f_ref, JE, grad_ref, HE = (dense(v) for v in reference(x, E, lam, sigma))
    f, grad = (dense(v) for v in oracle.grad_f(x, oracle.nlp.p_value))
    g, J = oracle.jac_g(x, oracle.nlp.p_value)
    Hu = oracle.hess_lag(x, oracle.nlp.p_value, sigma, lam)
    assert Hu.sparsity().is_triu()
    H = dense(Hu + Hu.T - ca.diag(ca.diag(Hu)))
    assert rel(dense(g), g_ref) < 1e-12 and rel(f, f_ref) < 1e-12
    assert rel(grad, grad_ref) < 1e-8
    assert rel(dense(J)[:, cols], JE[:, : len(cols)]) < 1e-8
    assert rel(H[:, cols], HE[:, : len(cols)]) < 1e-8
    # the whole Hessian, by its action on a random direction
    v = np.random.default_rng(7).standard_normal(nx)
    V = np.zeros((nx, 12))
    V[:, 0] = v
    Hv = dense(reference(x, V, lam, sigma)[4])[:, 0]
    assert rel(H @ v, Hv) < 1e-8


def test_jacobian_without_the_rows_skips_them_to_the_same_bits(oracle, point):
    """A caller that keeps jac_g's Jacobian alone (IPOPT does) gets the same bits without the rows
    being evaluated; one that keeps the rows alone gets them."""
    x = point[0]
    g, J = oracle.jac_g(x, oracle.nlp.p_value)
    xs, ps = ca.MX.sym("x", x.size), ca.MX.sym("p", oracle.nlp.p.numel())
    runs = []
    inner = oracle.jac_g._run_both[1]
    oracle.jac_g._run_both = (oracle.jac_g._run_both[0], lambda: (runs.append(1), inner()))
    try:
        J_only = ca.Function("j", [xs, ps], [oracle.jac_g(xs, ps)[1]])(x, oracle.nlp.p_value)
        assert not runs  # the rows' Function was not run
        g_only = ca.Function("g", [xs, ps], [oracle.jac_g(xs, ps)[0]])(x, oracle.nlp.p_value)
        assert runs
    finally:
        oracle.jac_g._run_both = (oracle.jac_g._run_both[0], inner)
    assert np.array_equal(np.array(J_only.nonzeros()), np.array(J.nonzeros()))
    assert np.array_equal(dense(g_only), dense(g))


def test_rows_view_is_the_parents_rows_selected(oracle, point):
    """``RowsView`` (a warm start's rows near their bounds): the parent oracle's rows, Jacobian
    rows and cost to the same bits, and its Hessian with the left-out rows' multipliers zero."""
    from unigait.oracle import RowsView

    x, lam, sigma = point
    p = oracle.nlp.p_value
    keep = np.random.default_rng(3).random(lam.size) < 0.3
    view = RowsView(oracle, keep)
    g, J = oracle.jac_g(x, p)
    gv, Jv = view.jac_g(x, p)
    assert np.array_equal(dense(gv).ravel(), dense(g).ravel()[keep])
    assert np.array_equal(dense(Jv), dense(J)[keep])
    assert Jv.sparsity() == J[np.flatnonzero(keep).tolist(), :].sparsity()
    if oracle.assembly:  # its own kernel of the rows kept (no products of the others)
        assert view._jac_kernel.plan.nnz == Jv.nnz() < J.nnz()
    assert np.array_equal(view.rows(x, p), dense(g).ravel()[keep])
    Hv = view.hess_lag(x, p, sigma, lam[keep])
    H = oracle.hess_lag(x, p, sigma, np.where(keep, lam, 0.0))
    assert np.array_equal(dense(Hv), dense(H))
    inputs = ca.Function("in", [view.x, view.p], [view.nlpsol_input()["g"], view.nlpsol_input()["f"]])(x, p)
    assert np.array_equal(dense(inputs[0]).ravel(), dense(g).ravel()[keep])
    inner = np.zeros(keep.sum(), dtype=bool)
    inner[::2] = True  # a view of the view: the rows of both selections
    both = np.flatnonzero(keep)[inner]
    inner_view = RowsView(view, inner)
    assert inner_view.parent is oracle and np.array_equal(inner_view.rows_kept, both)
    assert np.array_equal(dense(inner_view.jac_g(x, p)[1]), dense(J)[both])


def test_oracle_jacobian_against_finite_differences(oracle, point):
    x = point[0]
    J = dense(oracle.jac_g(x, oracle.nlp.p_value)[1])
    g = lambda y: dense(oracle.jac_g(y, oracle.nlp.p_value)[0]).ravel()
    h = 1e-6
    for j in columns(x.size):
        e = np.zeros(x.size)
        e[j] = h
        fd = (g(x + e) - g(x - e)) / (2 * h)
        assert np.max(np.abs(fd - J[:, j])) <= 1e-6 * max(1.0, np.max(np.abs(J[:, j])))


@pytest.mark.slow
def test_compiled_oracle_equals_the_virtual_machine(problems, oracle, point):
    from unigait.codegen import compiler

    if compiler() is None:
        pytest.skip("no C compiler")
    fast = Oracle(problems[1].nlp, compiled=True)
    x, lam, sigma = point
    assert rel(dense(fast.jac_g(x, fast.nlp.p_value)[1]), dense(oracle.jac_g(x, oracle.nlp.p_value)[1])) < 1e-12
    assert rel(dense(fast.hess_lag(x, fast.nlp.p_value, sigma, lam)), dense(oracle.hess_lag(x, oracle.nlp.p_value, sigma, lam))) < 1e-12


def test_core_derivatives_over_pad_to_whole_calls(problems):
    """CoreDerivatives.over at a column count that is not a whole number of calls: the padded
    columns' blocks are dropped and the rest equal one column per call."""
    from unigait.oracle import core_derivatives

    lift = problems[1].nlp.lifting
    key = lift.keys()[0]
    core = lift.cores[key]
    one = core_derivatives([core], compiled=False)[0]
    lanes = type(one)(one.y, one.jac.map(3), one.hess.map(3), one.vjp.map(3), lanes=3)
    rng = np.random.default_rng(11)
    N = 5
    Z = 0.2 * rng.standard_normal((core.size1_in(0), N))
    P = np.repeat(lift.parameters(key)[:, :1], N, axis=1)
    mu = rng.standard_normal((core.size1_out(0), N))
    for which, args in (("jac", (Z, P)), ("hess", (Z, P, mu)), ("vjp", (Z, P, mu))):
        a, b = (dense(d.over(which, N, *(ca.DM(v) for v in args))) for d in (lanes, one))
        assert a.shape == b.shape and rel(a, b) < 1e-14


@pytest.mark.skipif(not __import__("unigait.assembly").assembly.available(), reason="no C compiler")
def test_compiled_assembly_equals_casadis_products(problems, oracle, point):
    """The Hessian and the Jacobian by unigait.assembly's kernels (the oracle's default with a C
    compiler) and by the CasADi products they replace: the same sparsities and values (added in
    another order)."""
    assert oracle.assembly
    rows = oracle._hess_kernel.plan.arrays["bk"].reshape(3, -1)
    assert np.any(rows[0] != rows[1]), "the gait's H_YY links evaluations (the off-diagonal blocks)"
    mx = Oracle(problems[1].nlp, compiled=False, assembly=False)
    # the kernels are Python callbacks: they live as long as the Functions that call them
    fresh = Oracle(problems[1].nlp, compiled=False)
    hess_lag, jac_g = fresh.hess_lag, fresh.jac_g
    del fresh
    gc.collect()
    x, lam, s = point
    for a, b in ((mx.hess_lag(x, mx.nlp.p_value, s, lam), hess_lag(x, mx.nlp.p_value, s, lam)), (mx.jac_g(x, mx.nlp.p_value)[1], jac_g(x, mx.nlp.p_value)[1])):
        assert a.sparsity() == b.sparsity()
        a, b = np.array(a.nonzeros()), np.array(b.nonzeros())
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(a))


def test_a_robots_problems_share_their_compiled_functions(kid13):
    """Problems of one Robot object share its node functions (``node_functions``), and a core's
    compiled derivatives are loaded once (``core_derivatives``) and let go with the core."""
    from unigait.codegen import compiler
    from unigait.oracle import _LOADED, core_derivatives
    from unigait.problem.nodes import node_functions

    prm = make_params("static", overrides=PARAMS)
    a, b = CyclicProblem(kid13, prm), CyclicProblem(kid13, prm)
    assert a.fns is b.fns is node_functions(kid13)
    assert NodeFunctions(SymbolicModel(kid13)) is not a.fns  # made on purpose: a new one
    if compiler() is None:
        pytest.skip("no C compiler")
    own = NodeFunctions(SymbolicModel(kid13))
    core = own.corners_core("left")
    first = core_derivatives([core])[0]
    assert core_derivatives([core])[0] is first
    assert core_derivatives([own.corners_core("left")])[0] is first  # the same Function, kept by its owner
    before = len(_LOADED)
    del own, core
    gc.collect()
    assert len(_LOADED) == before - 1


def test_lagged_hessian_reuses_the_last_evaluation_until_its_turn(oracle, point):
    """every=2: calls 0, 2, ... evaluate the Hessian, the others return the last values; a restart
    evaluates at the next call."""
    from unigait.oracle import LaggedHessian

    x, lam, sigma = point
    p = oracle.nlp.p_value
    xb = x * 1.01
    hess = oracle.hess_lag
    at_a, at_b = (dense(hess(v, p, sigma, lam)) for v in (x, xb))
    assert rel(at_a, at_b) > 1e-6  # the two points' Hessians differ
    lagged = LaggedHessian(hess, 2)
    seen = [dense(lagged(v, p, sigma, lam)) for v in (x, xb, xb, x)]
    assert np.array_equal(seen[0], at_a) and np.array_equal(seen[1], at_a)  # the second call: the first's
    assert np.array_equal(seen[2], at_b) and np.array_equal(seen[3], at_b)
    assert lagged.evaluations == 2
    lagged.restart()
    assert np.array_equal(dense(lagged(x, p, sigma, lam)), at_a) and lagged.evaluations == 3
    with pytest.raises(ValueError, match="every is 0"):
        LaggedHessian(hess, 0)


def test_a_views_lagged_hessian_scatters_its_rows_multipliers(oracle, point):
    """A ``RowsView``'s lagged Hessian (``nlpsol_options(3)``) is the parent's with the other rows'
    multipliers zero, to the bit, as the view's own MX Function; it shares the parent's buffer."""
    from unigait.oracle import LaggedHessian, RowsView

    x, lam, sigma = point
    p = oracle.nlp.p_value
    keep = np.random.default_rng(5).random(lam.size) < 0.3
    view = RowsView(oracle, keep)
    lagged = view.nlpsol_options(3)["hess_lag"]
    assert isinstance(lagged, LaggedHessian) and "hess_lag" not in view.__dict__  # no MX Function made
    H = dense(oracle.hess_lag(x, p, sigma, np.where(keep, lam, 0.0)))
    assert np.array_equal(dense(lagged(x, p, sigma, lam[keep])), H)
    assert np.array_equal(dense(view.hess_lag(x, p, sigma, lam[keep])), H)
    other = view.nlpsol_options(3)["hess_lag"]
    assert other._run is lagged._run  # one buffer of the parent's Hessian
    assert np.array_equal(dense(other(x * 1.01, p, sigma, lam[keep])),
                          dense(oracle.hess_lag(x * 1.01, p, sigma, np.where(keep, lam, 0.0))))
    with pytest.raises(ValueError, match="outside"):
        LaggedHessian(oracle.hess_lag, 2, rows=np.array([lam.size]))
