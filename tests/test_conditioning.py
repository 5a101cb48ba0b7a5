"""The equality constraints of every gait's NLP are well posed at the initial guess: no row is a
constant (its Jacobian row zero: 0 == 0 makes every KKT matrix singular, and IPOPT then pays for
it with regularised factorisations at every iteration), and the cyclic step's equalities are
linearly independent (the rows of the other gaits that repeat a fixed joint state are left to
IPOPT's dependency detector, ``unigait.solve.DEFAULT_IPOPT``)."""

import numpy as np
import pytest

from unigait.gait.params import KickParams, WalkParams, make_params
from unigait.gait.sequence import start_schedule, stop_schedule
from unigait.oracle import Oracle
from unigait.problem.cyclic import CyclicProblem
from unigait.problem.kick import KickProblem
from unigait.problem.sequence import JointState, SequenceProblem, standing_posture
from unigait.problem.terms import lateral_pairs
from unigait.solution import Solution
from unigait.walk import state_at


def equality_jacobian(problem) -> tuple[np.ndarray, list[str]]:
    """(rows of dg/dx at the initial guess for the equality rows, their names)."""
    nlp = problem.nlp
    J = np.array(Oracle(nlp).jac_g(problem.initial_guess(), nlp.p_value)[1])
    eq = np.nonzero(nlp.lbg == nlp.ubg)[0]
    names = [n for b in nlp.blocks for n in b.name]
    return J[eq], [names[i] for i in eq]


def zero_rows(J: np.ndarray, names: list[str]) -> list[str]:
    return [names[i] for i in np.nonzero(np.linalg.norm(J, axis=1) == 0)[0]]


def rank_deficiency(J: np.ndarray) -> int:
    Jn = J / np.linalg.norm(J, axis=1, keepdims=True)
    s = np.linalg.svd(Jn, compute_uv=False)
    return int(np.sum(s <= 1e-9 * s[0]))


@pytest.fixture(scope="module")
def walk_problems(kid13):
    p = make_params("paper-walk", model=WalkParams)
    cyc = CyclicProblem(kid13, p)
    sol = Solution(cyc.tr, cyc.initial_guess())
    q0 = standing_posture(kid13, cyc.fns, p)
    heights = {1: p.step_height, 2: p.step_height}
    start = SequenceProblem(kid13, p, start_schedule(kid13, p), JointState.at_rest(q0), state_at(sol, 0.0),
                            heights=heights, nodefns=cyc.fns)
    stop = SequenceProblem(kid13, p, stop_schedule(kid13, p, stance="left", x=0.0), state_at(sol, 0.0),
                           JointState.at_rest(q0), heights=heights, nodefns=cyc.fns)
    return {"cyclic": cyc, "start": start, "stop": stop}


@pytest.mark.parametrize("preset", ["static", "dynamic"])
def test_cyclic_equalities_independent(kid13, preset):
    J, names = equality_jacobian(CyclicProblem(kid13, make_params(preset)))
    assert zero_rows(J, names) == []
    assert rank_deficiency(J) == 0


def test_no_constant_equality_in_any_gait(kid13, walk_problems):
    problems = dict(walk_problems, kick=KickProblem(kid13, make_params("paper-kick", model=KickParams)))
    for name, pb in problems.items():
        J, names = equality_jacobian(pb)
        assert zero_rows(J, names) == [], name


def test_repeated_linear_rows_are_dropped_exactly(kid13):
    """The stop gait's fixed start state repeats the lateral coordination there: those linear rows
    are dropped, and every dropped row still holds wherever the kept rows do (here at a random
    x made to satisfy the kept linear equalities)."""
    p = make_params("paper-walk", model=WalkParams)
    cyc = CyclicProblem(kid13, p)
    rest = JointState.at_rest(standing_posture(kid13, cyc.fns, p))
    heights = {1: p.step_height, 2: p.step_height}
    # a start state that satisfies the lateral coordination exactly (as a solved cyclic step does)
    first = state_at(Solution(cyc.tr, cyc.initial_guess()), 0.0)
    for i, j, sign in lateral_pairs(kid13):
        for v in (first.q, first.dq, first.ddq):
            v[i] = sign * v[j]
    schedule = stop_schedule(kid13, p, stance="left", x=0.0)
    pb = SequenceProblem(kid13, p, schedule, first, rest, heights=heights, nodefns=cyc.fns)
    dropped = pb.nlp.dropped
    assert dropped and {d["name"] for d in dropped} == {"lateral coordination"}
    assert all(abs(d["t"]) < 1e-12 for d in dropped)
    # the same problem with every row: the dropped ones are linear combinations of the kept ones
    every = SequenceProblem.__new__(SequenceProblem)
    every.drop_dependent_rows = False
    every.__init__(kid13, p, stop_schedule(kid13, p, stance="left", x=0.0), first, rest, heights=heights,
                   nodefns=cyc.fns)
    assert len(every.nlp.lbg) == len(pb.nlp.lbg) + len(dropped)
    J_all, _ = equality_jacobian(every)
    J_kept, _ = equality_jacobian(pb)
    assert rank_deficiency(J_all) - rank_deficiency(J_kept) == len(dropped)


def test_checks_can_fail():
    J = np.array([[1.0, 0.0], [0.0, 0.0], [2.0, 0.0]])
    assert zero_rows(J, ["a", "b", "c"]) == ["b"]
    assert rank_deficiency(J[[0, 2]]) == 1


def test_flat_contact_under_lateral_coordination_is_regular(kid13):
    """Both soles flat side by side with the lateral coordination holding (a foot lifting flat into
    single support): the sole's six flat-contact rows repeat the coordination, its roll exactly
    and its lateral position to first order, so with the coordination's rows they are rank
    deficient by two; the coordinated form (``contact_residual(..., coordinated=True)``) is not,
    and the roll it leaves out does hold there."""
    import casadi as ca

    from unigait.gait.schedule import Contact, Foothold
    from unigait.problem import terms
    from unigait.problem.ik import PoseIK
    from unigait.problem.nodes import NODE_OUT, NodeFunctions
    from unigait.model.model import SymbolicModel

    p = make_params("paper-walk", model=WalkParams)
    fns = NodeFunctions(SymbolicModel(kid13))
    half = p.foot_distance / 2
    z = terms.standing_base_height(kid13) - p.squat
    # the pelvis upright, swayed over the left foot and forward: the legs' rolls then satisfy Eq. 9
    q = PoseIK(fns.model).solve("left", np.array([0.0, half, 0.0]), (np.eye(3), np.array([0.02, 0.03, z])),
                                (np.eye(3), np.array([0.0, -half, 0.0])), np.zeros(kid13.n))
    lc = lambda v: ca.vertcat(*[v[i] - s * v[j] for i, j, s in lateral_pairs(kid13)])  # noqa: E731
    assert np.abs(np.array(lc(q))).max() < 1e-9 and abs(q[kid13.index("left", "hip_roll")]) > 0.05
    qs = ca.SX.sym("q", kid13.n)
    out = dict(zip(NODE_OUT, fns.node("left", "right")(qs, np.zeros(kid13.n), np.zeros(kid13.n), np.zeros(6),
                                                      [0.0, half, 0.0], np.zeros(4))))
    hold = Foothold("right", 0.0, -half)

    def jac_and_value(coordinated):
        rows = terms.contact_residual(kid13, out, "right", Contact.FLAT, hold, coordinated=coordinated)
        g = ca.vertcat(rows, lc(qs))
        fn = ca.Function("f", [qs], [ca.jacobian(g, qs), rows])
        return (np.array(v) for v in fn(q))

    J_all, r_all = jac_and_value(False)
    J_co, r_co = jac_and_value(True)
    assert np.abs(r_all).max() < 1e-9 and np.abs(r_co).max() < 1e-9  # the posture satisfies both
    assert rank_deficiency(J_all) == 2
    assert rank_deficiency(J_co) == 0
    # the roll the coordinated form leaves out holds wherever Eq. 9 and the kept rows do: along
    # the kept rows' null space the roll's gradient vanishes
    roll = ca.Function("roll", [qs], [ca.jacobian(terms.sole_R(out, "right")[2, 1], qs)])
    N = np.linalg.svd(J_co)[2][J_co.shape[0]:].T  # (n, n - rows) null space of the kept rows
    assert np.abs(np.array(roll(q)) @ N).max() < 1e-9


def test_a_state_given_later_makes_the_same_problem(kid13):
    """A stop gait built before its start state is known (``first=None``, then ``set_ends``) has the
    rows, bounds and dropped rows of one built with it, and solves to the same x; before the state
    is given its guess and solve refuse; a state that contradicts the rows dropped as its repeats
    (the lateral coordination broken by 1e-4 rad) is refused after the solve, naming them."""
    from unigait.solve import SolveError

    p = make_params("paper-walk", model=WalkParams)
    cyc = CyclicProblem(kid13, p)
    rest = JointState.at_rest(standing_posture(kid13, cyc.fns, p))
    first = state_at(Solution(cyc.tr, cyc.solve(verbose=False).x), 0.0)
    kw = dict(heights={1: p.step_height, 2: p.step_height}, nodefns=cyc.fns)
    direct = SequenceProblem(kid13, p, stop_schedule(kid13, p, stance="left", x=0.0), first, rest, **kw)
    later = SequenceProblem(kid13, p, stop_schedule(kid13, p, stance="left", x=0.0), None, rest, **kw)
    with pytest.raises(ValueError, match="set_ends"):
        later.initial_guess()
    with pytest.raises(ValueError, match="set_ends"):
        later.solve(verbose=False)
    later.set_ends(first=first)
    assert later.nlp.names == direct.nlp.names
    np.testing.assert_array_equal(later.nlp.lbg, direct.nlp.lbg)
    np.testing.assert_array_equal(later.nlp.ubg, direct.nlp.ubg)
    assert later.nlp.dropped == direct.nlp.dropped and {d["name"] for d in direct.nlp.dropped} == {"lateral coordination"}
    a, b = direct.solve(verbose=False), later.solve(verbose=False)
    assert a.iterations == b.iterations
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-9)

    i, j, sign = lateral_pairs(kid13)[0]
    q = first.q.copy()
    q[i] += 1e-4
    later.set_ends(first=JointState(q, first.dq, first.ddq))
    with pytest.raises(SolveError, match="contradicts") as info:
        later.solve(verbose=False)
    assert {w["name"] for w in info.value.worst} == {"lateral coordination"}
    assert info.value.worst[0]["violation"] == pytest.approx(1e-4, rel=1e-3)
    with pytest.raises(ValueError, match="expected one block"):
        later.set_ends(first=JointState(q[:-1], first.dq[:-1], first.ddq[:-1]))
