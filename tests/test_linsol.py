"""unigait's condensed KKT solver (``unigait.linsol``) against dense linear algebra, on matrices of
IPOPT's augmented-system blocks, and inside IPOPT against MUMPS."""

import casadi as ca
import numpy as np
import pytest

from unigait import linsol
from unigait.linsol import MA27



def kkt(rng, nx=40, nc=6, nd=90, *, band=4, convex=True, dc=0.0, dependent=False):
    """A random augmented system of IPOPT's blocks (x, s, c, d), banded in x as spline
    coefficients are: (dense matrix, 1-based triplets of its upper or lower triangle mixed,
    with some entries split in two, and the expected number of negative eigenvalues)."""
    n = nx + 2 * nd + nc
    K = np.zeros((n, n))
    H = np.zeros((nx, nx))
    for i in range(nx):
        for j in range(max(0, i - band), i + 1):
            H[i, j] = H[j, i] = rng.normal()
    H += np.eye(nx) * (2 * band + 2 if convex else 0.5)
    Jc = np.zeros((nc, nx))
    for r in range(nc):
        c0 = rng.integers(0, nx - band)
        Jc[r, c0:c0 + band] = rng.normal(size=band)
    if dependent:
        Jc[-1] = Jc[0]
    Jd = np.zeros((nd, nx))
    for r in range(nd):
        c0 = rng.integers(0, nx - band)
        Jd[r, c0:c0 + band] = rng.normal(size=band)
        if r % 3:  # rows of a node share their columns
            Jd[r] = np.where(Jd[r - 1] != 0, rng.normal(size=nx), 0.0)
    X, S, C, D = (slice(0, nx), slice(nx, nx + nd), slice(nx + nd, nx + nd + nc), slice(nx + nd + nc, n))
    K[X, X] = H
    K[S, S] = np.diag(rng.uniform(0.01, 100.0, nd))
    K[C, C] = -dc * np.eye(nc)
    K[D, D] = -1e-8 * np.eye(nd)
    K[D, S] = K[S, D] = -np.eye(nd)
    K[C, X], K[X, C] = Jc, Jc.T
    K[D, X], K[X, D] = Jd, Jd.T
    low = np.tril(K)
    i, j = np.nonzero(low)
    keep = (i == j) | (low[i, j] != 0)
    i, j = i[keep], j[keep]
    a = low[i, j]
    swap = rng.random(len(i)) < 0.5
    i, j = np.where(swap, j, i), np.where(swap, i, j)
    split = rng.random(len(a)) < 0.1  # repeated triplets are summed
    irn = np.concatenate([i, i[split]]) + 1
    icn = np.concatenate([j, j[split]]) + 1
    vals = np.concatenate([np.where(split, a / 2, a), a[split] / 2])
    return K, irn, icn, vals, nc + nd


@pytest.mark.parametrize("convex", [True, False])
def test_solve_and_inertia_match_dense_linear_algebra(convex):
    rng = np.random.default_rng(7 if convex else 8)
    K, irn, icn, vals, _ = kkt(rng, convex=convex)
    solver = MA27(len(K), irn, icn)
    assert solver.analysed == 0, solver.error
    flag, negs, blocks = solver.factor(vals)
    assert flag == 0
    ev = np.linalg.eigvalsh(K)
    assert negs == int((ev < 0).sum())
    assert blocks == 0
    rhs = rng.normal(size=len(K))
    x = solver.solve(rhs)
    np.testing.assert_allclose(x, np.linalg.solve(K, rhs), rtol=1e-7, atol=1e-9)
    # a second factorisation of other values on the same structure
    flag, negs, _ = solver.factor(vals * 1.5)
    assert flag == 0 and negs == int((ev < 0).sum())
    np.testing.assert_allclose(solver.solve(rhs), np.linalg.solve(1.5 * K, rhs), rtol=1e-7, atol=1e-9)


def test_the_same_structure_keeps_its_analysis():
    """A second analysis of the same triplets (another solve of the same NLP) gets the first one's
    slot back, and factors and solves as a fresh one would; other triplets get an analysis of
    their own, and the first one still holds for its matrix."""
    rng = np.random.default_rng(11)
    K, irn, icn, vals, _ = kkt(rng)
    first = MA27(len(K), irn, icn)
    again = MA27(len(K), irn, icn)
    assert first.analysed == again.analysed == 0
    assert again.ikeep[1] == first.ikeep[1]  # the same slot (ikeep holds the handle: magic, slot, stamp)
    K2, irn2, icn2, vals2, _ = kkt(np.random.default_rng(12))
    other = MA27(len(K2), irn2, icn2)
    assert other.analysed == 0 and other.ikeep[1] != first.ikeep[1]
    rhs = rng.normal(size=len(K))
    for solver, A, v in ((again, K, vals), (other, K2, vals2), (again, K, vals)):
        flag, negs, _ = solver.factor(v)
        assert flag == 0 and negs == int((np.linalg.eigvalsh(A) < 0).sum())
        np.testing.assert_allclose(solver.solve(rhs[: len(A)]), np.linalg.solve(A, rhs[: len(A)]), rtol=1e-7, atol=1e-9)


def test_nonconvex_hessian_shows_in_the_inertia():
    """Where W is indefinite on the constraints' null space IPOPT must see more negative
    eigenvalues than rows, to regularise: the count is exact."""
    rng = np.random.default_rng(3)
    K, irn, icn, vals, rows = kkt(rng)
    K2, vals2 = K.copy(), vals.copy()
    diag = np.nonzero((irn == icn) & (irn <= 40))[0]
    _, once = np.unique(irn[diag], return_index=True)  # a diagonal entry may be split in two triplets
    vals2[diag[once]] -= 40.0  # W - 40 I on the x block
    K2[np.arange(40), np.arange(40)] -= 40.0
    solver = MA27(len(K), irn, icn)
    flag, negs, _ = solver.factor(vals2)
    assert flag == 0
    assert negs == int((np.linalg.eigvalsh(K2) < 0).sum()) > rows


def test_dependent_equality_rows():
    """Two equal equality rows: with IPOPT's regularisation -dc I the matrix is regular and
    solved; without it, singular (IFLAG -5), for IPOPT to regularise."""
    rng = np.random.default_rng(5)
    K, irn, icn, vals, rows = kkt(rng, dependent=True, dc=1e-8)
    solver = MA27(len(K), irn, icn)
    flag, negs, _ = solver.factor(vals)
    assert flag == 0 and negs == rows
    rhs = rng.normal(size=len(K))
    x = solver.solve(rhs)
    assert np.abs(K @ x - rhs).max() < 1e-6 * np.abs(rhs).max()
    # without -dc I: the same structure (the diagonal is there, zero)
    nx, nd, nc = 40, 90, 6
    c_diag = (irn == icn) & (irn > nx + nd) & (irn <= nx + nd + nc)
    flag, _, _ = solver.factor(np.where(c_diag, 0.0, vals))
    assert flag == -5


def _two_by_two_case(rng, free: int = 0):
    """(irn, icn, vals) of a KKT matrix with a variable (``free``) the Hessian and the inequality
    rows leave alone, fixed by an equality row of its own (``kkt``'s sizes)."""
    K, irn, icn, vals, rows = kkt(rng)
    nx, nd = 40, 90
    touching = (np.minimum(irn, icn) == free + 1) & (np.maximum(irn, icn) != free + 1)
    assert touching.any()
    # x0 alone in the first equality row; nothing else touches it, and W has nothing on it
    eq0 = nx + nd
    keep = ~touching
    keep &= ~((irn == icn) & (irn == free + 1))
    keep &= ~(((irn == eq0 + 1) | (icn == eq0 + 1)) & (irn != icn))
    irn, icn, vals = irn[keep], icn[keep], vals[keep]
    irn, icn = np.append(irn, [eq0 + 1, free + 1]), np.append(icn, [free + 1, free + 1])
    return irn, icn, np.append(vals, [1.0, 0.0])


def test_a_direction_of_no_curvature_takes_a_2x2_pivot():
    """A variable the Hessian and the inequality rows leave alone, fixed by an equality row of
    its own: its pivot cancels in this order, and a 2x2 block with the row takes it."""
    rng = np.random.default_rng(11)
    irn, icn, vals = _two_by_two_case(rng)
    n, rows = 40 + 2 * 90 + 6, 6 + 90  # kkt's sizes, and its rows' negative pivots
    K = np.zeros((n, n))
    np.add.at(K, (irn - 1, icn - 1), vals)
    K = K + K.T - np.diag(np.diag(K))
    solver = MA27(len(K), irn, icn)
    flag, negs, blocks = solver.factor(vals)
    assert flag == 0 and blocks >= 1
    assert negs == int((np.linalg.eigvalsh(K) < 0).sum()) == rows
    rhs = rng.normal(size=len(K))
    np.testing.assert_allclose(solver.solve(rhs), np.linalg.solve(K, rhs), rtol=1e-7, atol=1e-9)


def test_2x2_pivots_anywhere_in_a_block_of_rows():
    """The factor goes a block of eight rows at a time (condensed.c); a 2x2 pivot takes the row
    after its own, in the same block or the next one (which the other thread may hold).  Thirteen
    free variables land its rows at different places in the blocks: each factor takes the 2x2
    pivot or none (where the order puts the variable after its row), has the dense matrix's
    inertia and solves like it, the same to the bit on one thread or two."""
    from unigait.assembly import batch

    lib = str(linsol.library())
    n, rows = 40 + 2 * 90 + 6, 6 + 90
    took = 0
    try:
        for free in range(0, 39, 3):
            rng = np.random.default_rng(100 + free)
            irn, icn, vals = _two_by_two_case(rng, free)
            K = np.zeros((n, n))
            np.add.at(K, (irn - 1, icn - 1), vals)
            K = K + K.T - np.diag(np.diag(K))
            rhs = rng.normal(size=n)
            got = []
            for threads in (1, 2) if batch.library() is not None else (1,):
                linsol.set_threads(lib, threads, min_rows=0)
                solver = MA27(n, irn, icn)
                flag, negs, blocks = solver.factor(vals)
                assert flag == 0 and negs == rows, free
                took += blocks > 0
                x = solver.solve(rhs)
                np.testing.assert_allclose(x, np.linalg.solve(K, rhs), rtol=1e-7, atol=1e-9)
                got.append(x)
            assert all(np.array_equal(g, got[0]) for g in got[1:]), free
    finally:
        linsol.set_threads(lib, 1)
    assert took >= 5


def test_refuses_a_matrix_without_inequality_rows():
    # [[W, J^T], [J, 0]] of two variables and one equality row: no node has the one neighbour a slack has
    solver = MA27(3, np.array([1, 2, 2, 3, 3, 3]), np.array([1, 1, 2, 1, 2, 3]))
    assert solver.analysed == -1
    assert "no inequality rows" in solver.error


def toy_nlp():
    """A small nonconvex NLP with equality and inequality rows, some active at the optimum."""
    x = ca.MX.sym("x", 12)
    f = ca.sumsqr(x[1:] - x[:-1] ** 2) + 0.1 * ca.sumsqr(x - 1.5)
    g = ca.vertcat(ca.sum1(x) - 6.0, x[0] * x[1] - 0.5, x[2:] + 0.3 * ca.sin(x[:-2]), x[::2] ** 2 + x[1::2])
    lbg = np.concatenate([[0.0, 0.0], -np.inf * np.ones(10), np.zeros(6)])
    ubg = np.concatenate([[0.0, 0.0], 0.9 * np.ones(10), 2.0 * np.ones(6)])
    return {"x": x, "f": f, "g": g}, lbg, ubg


@pytest.mark.parametrize("resto", ["no", "yes"])
def test_ipopt_with_the_condensed_solver_matches_mumps(resto):
    """The same optimum as with MUMPS; also through IPOPT's restoration phase (``start_with_resto``),
    whose systems IPOPT reduces to the problem's own blocks before they reach the solver."""
    nlp, lbg, ubg = toy_nlp()
    out = {}
    for name in ("mumps", linsol.NAME):
        opts = linsol.ipopt_options({"linear_solver": name, "print_level": 0, "tol": 1e-10, "sb": "yes",
                                     "start_with_resto": resto}, n_inequalities=16)
        assert (opts["linear_solver"] == "ma27") == (name == linsol.NAME)
        solver = ca.nlpsol("toy", "ipopt", nlp, {"ipopt": opts, "print_time": False})
        sol = solver(x0=np.full(12, 0.2), lbg=lbg, ubg=ubg)
        assert solver.stats()["return_status"] == "Solve_Succeeded"
        out[name] = np.array(sol["x"]).ravel()
    np.testing.assert_allclose(out[linsol.NAME], out["mumps"], atol=1e-7)
    g = np.array(ca.Function("g", [nlp["x"]], [nlp["g"]])(out[linsol.NAME])).ravel()
    ineq = lbg < ubg
    active = (np.abs(g - ubg) < 1e-6) | (np.abs(g - lbg) < 1e-6)
    assert (active & ineq).any()  # an inequality is active: the inequality rows mattered


def test_without_a_compiler_ipopt_uses_mumps(monkeypatch):
    import unigait.codegen

    monkeypatch.setattr(linsol, "_library", None)
    monkeypatch.setattr(unigait.codegen, "compiler", lambda: None)
    with pytest.warns(UserWarning, match="no C compiler"):
        opts = linsol.ipopt_options({"linear_solver": linsol.NAME, "tol": 1e-4}, n_inequalities=5)
    assert opts == {"linear_solver": "mumps", "tol": 1e-4}
    # an NLP of equality rows only has nothing to condense: MUMPS, no warning
    monkeypatch.setattr(unigait.codegen, "compiler", lambda: "cc")
    assert linsol.ipopt_options({"linear_solver": linsol.NAME}, n_inequalities=0) == {"linear_solver": "mumps"}
    assert linsol.ipopt_options({"linear_solver": "ma57"}, n_inequalities=5) == {"linear_solver": "ma57"}


def test_plans_record_the_condensed_solver(static_plan_dir, walk_plan_dir):
    """The planned gaits of the suite were solved with it (the default), and plan.json says so."""
    import json

    assert json.loads((static_plan_dir / "plan.json").read_text())["solver"]["linear_solver"] == linsol.NAME
    pieces = json.loads((walk_plan_dir / "plan.json").read_text())["solver"]["pieces"]
    assert {pc["linear_solver"] for pc in pieces.values()} == {linsol.NAME}


REFUSING = r"""
#include <string.h>
static int refused = 0;
int unigait_condensed_refusals(void) { return refused; }
void ma27id_(int *icntl, double *cntl) { memset(icntl, 0, 30 * sizeof(int)); memset(cntl, 0, 5 * sizeof(double)); }
void ma27ad_(int *n, int *nz, const int *irn, const int *icn, int *iw, int *liw, int *ikeep, int *iw1, int *nsteps,
             int *iflag, int *icntl, double *cntl, int *info, double *ops) {
    memset(info, 0, 20 * sizeof(int)); info[0] = -1; refused++;
}
void ma27bd_(int *n, int *nz, const int *irn, const int *icn, double *a, int *la, int *iw, int *liw, int *ikeep,
             int *nsteps, int *maxfrt, int *iw1, int *icntl, double *cntl, int *info) {
    memset(info, 0, 20 * sizeof(int)); info[0] = -1; refused++;
}
void ma27cd_(int *n, double *a, int *la, int *iw, int *liw, double *w, int *maxfrt, double *rhs, int *iw1, int *nsteps,
             int *icntl, int *info) {}
"""


def test_a_refused_matrix_is_solved_again_with_mumps(tmp_path, monkeypatch):
    """Where the solver refuses IPOPT's matrix (here a stand-in that refuses every one), IPOPT
    stops, and ``unigait.solve`` solves the same NLP again with MUMPS, with a warning."""
    import subprocess

    from unigait.codegen import compiler
    from unigait.problem.nlp import NLP
    from unigait.solve import solve

    src, lib = tmp_path / "refusing.c", tmp_path / "librefusing.so"
    src.write_text(REFUSING)
    subprocess.run([compiler(), "-shared", "-fPIC", str(src), "-o", str(lib)], check=True)
    monkeypatch.setattr(linsol, "library", lambda: lib)
    toy, lbg, ubg = toy_nlp()
    nlp = NLP(toy["x"])
    nlp.minimize(toy["f"])
    nlp.add("toy rows", toy["g"], lbg, ubg, t=0.0, phase="toy")
    with pytest.warns(UserWarning, match="solving again with MUMPS"):
        res = solve(nlp, np.full(12, 0.2), verbose=False)
    assert res.stats["linear_solver"] == "mumps"
    assert res.stats["linear_solver_fallback"]["status"] != "Solve_Succeeded"
    assert linsol.refusals(str(lib)) >= 1


@pytest.mark.parametrize("case", ["convex", "nonconvex", "dependent", "2x2", "large"])
def test_two_threads_factor_to_the_same_bits(case):
    """The factorisation's rows pipelined on two threads (``set_threads``): the same flag,
    inertia, 2x2 pivots and solution, to the bit, as on one thread; a matrix with a 2x2 pivot
    and one large enough for the threads to overlap."""
    from unigait.assembly import batch

    if batch.library() is None:
        pytest.skip("no batch runner")
    rng = np.random.default_rng(23)
    if case == "2x2":
        matrix = _two_by_two_case(rng)
    else:
        kw = {"convex": {}, "nonconvex": {"convex": False}, "dependent": {"dependent": True},
              "large": {"nx": 400, "nc": 30, "nd": 900, "band": 12}}[case]
        matrix = kkt(rng, **kw)[1:4]
    irn, icn, vals = matrix
    rhs = rng.normal(size=int(max(irn.max(), icn.max())))
    lib = str(linsol.library())
    got = []
    try:
        for threads in (1, 2, 2):
            linsol.set_threads(lib, threads, min_rows=0)
            solver = MA27(len(rhs), irn, icn)
            flag, negs, blocks = solver.factor(vals)
            got.append((flag, negs, blocks, solver.solve(rhs) if flag == 0 else None))
    finally:
        linsol.set_threads(lib, 1)
    assert (got[0][0] == 0) == (case != "dependent")
    if case == "2x2":
        assert got[0][2] >= 1
    for other in got[1:]:
        assert other[:3] == got[0][:3]
        assert (other[3] is None and got[0][3] is None) or np.array_equal(other[3], got[0][3])
