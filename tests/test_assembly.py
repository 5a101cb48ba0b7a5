"""The compiled Hessian assembly (``unigait.assembly``) against dense numpy and against the
oracle's CasADi products it replaces."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from unigait import assembly
from unigait.assembly import Block, HessianAssembly, JacobianAssembly

pytestmark = pytest.mark.skipif(not assembly.available(), reason="no C compiler")


def _random_sparsity(rng, rows, cols, density, symmetric=False) -> np.ndarray:
    m = rng.random((rows, cols)) < density
    return (m | m.T) if symmetric else m


def _dm(mask: np.ndarray, values: np.ndarray) -> ca.DM:
    r, c = np.nonzero(mask.T)  # column-major order
    return ca.DM(ca.Sparsity.triplet(mask.shape[0], mask.shape[1], c.tolist(), r.tolist()), values[c, r].tolist())


#: (keys (N, nz, ny), nx, columns per row of S): small evaluations, and wider ones whose rows of S
#: touch up to 30 columns of x (the kernel's products then run four columns at a time with a rest)
CASES = [([(3, 4, 5), (2, 3, 2)], 9, 3), ([(3, 7, 5), (2, 6, 3)], 30, 5)]


@pytest.fixture(scope="module", params=CASES, ids=["small", "wide"])
def case(request):
    """Two core keys (e.g. 3 evaluations of nz 4, ny 5; 2 of nz 3, ny 2), S of a few columns per
    row out of nx, random sparse Jacobians and symmetric Hessians per evaluation and their
    block-diagonal J_C, H_C (dense, with their masks)."""
    rng = np.random.default_rng(7)
    keys, nx, per_row = request.param
    nZ = sum(N * nz for N, nz, _ in keys)
    nY = sum(N * ny for N, _, ny in keys)
    Smask = np.zeros((nZ, nx), bool)
    for i in range(nZ):
        Smask[i, rng.choice(nx, size=per_row, replace=False)] = True
    S = np.where(Smask, rng.standard_normal((nZ, nx)), 0.0)
    blocks, Jins, Hins = [], [], []
    JC, HC = np.zeros((nY, nZ)), np.zeros((nZ, nZ))
    JCmask, HCmask = np.zeros((nY, nZ), bool), np.zeros((nZ, nZ), bool)
    z0 = y0 = 0
    for N, nz, ny in keys:
        jm = _random_sparsity(rng, ny, nz, 0.6)
        hm = _random_sparsity(rng, nz, nz, 0.5, symmetric=True)
        Jk = np.hstack([np.where(jm, rng.standard_normal((ny, nz)), 0.0) for _ in range(N)])
        Hk = []
        for _ in range(N):
            h = np.where(hm, rng.standard_normal((nz, nz)), 0.0)
            Hk.append(np.where(hm, h + h.T, 0.0))
        Hk = np.hstack(Hk)
        Jins.append(_dm(np.tile(jm, (1, N)), Jk))
        Hins.append(_dm(np.tile(hm, (1, N)), Hk))
        blocks.append(Block(N, nz, ny, Jins[-1].sparsity(), Hins[-1].sparsity(), z0, y0))
        for j in range(N):
            rz, ry = slice(z0 + j * nz, z0 + (j + 1) * nz), slice(y0 + j * ny, y0 + (j + 1) * ny)
            JC[ry, rz], JCmask[ry, rz] = Jk[:, j * nz:(j + 1) * nz], jm
            HC[rz, rz], HCmask[rz, rz] = Hk[:, j * nz:(j + 1) * nz], hm
        z0, y0 = z0 + N * nz, y0 + N * ny
    return {"rng": rng, "nx": nx, "nY": nY, "S": S, "Smask": Smask, "blocks": blocks, "Jins": Jins,
            "Hins": Hins, "JC": JC, "HC": HC, "JCmask": JCmask, "HCmask": HCmask}


def _call(kernel, *args):
    syms = [ca.MX.sym(f"a{i}", s) for i, s in enumerate(kernel._sp_in)]
    return ca.Function("f", syms, [kernel(*syms)])(*args)


def _b(m: np.ndarray) -> np.ndarray:
    return m.astype(int)


def test_hessian_kernel_equals_dense_numpy(case):
    """H_YY linking evaluations of both keys: triu(S^T (J_C^T H_YY J_C + H_C) S) against the
    dense formula, and its pattern against the structural product's (what CasADi's sparse
    products give)."""
    c = case
    nY = c["nY"]
    Hmask = _random_sparsity(c["rng"], nY, nY, 0.04, symmetric=True)
    Hyy = np.where(Hmask, c["rng"].standard_normal((nY, nY)), 0.0)
    Hyy = np.where(Hmask, (Hyy + Hyy.T) / 2, 0.0)
    asm = HessianAssembly(c["blocks"], _dm(Hmask, Hyy).sparsity(), _dm(c["Smask"], c["S"]), c["nx"])
    plan = asm.plan.arrays["bk"].reshape(3, -1)
    assert np.any(plan[0] != plan[1]), "the case should link two evaluations"
    H = _call(asm, *c["Jins"], *c["Hins"], _dm(Hmask, Hyy))
    S, JC = c["S"], c["JC"]
    want = np.triu(S.T @ (JC.T @ Hyy @ JC + c["HC"]) @ S)
    assert np.max(np.abs(np.array(ca.densify(H)) - want)) <= 1e-12 * np.max(np.abs(want))
    Kp = (_b(c["JCmask"]).T @ _b(Hmask) @ _b(c["JCmask"]) + _b(c["HCmask"])) > 0
    structural = np.triu((_b(c["Smask"]).T @ _b(Kp) @ _b(c["Smask"])) > 0)
    assert np.array_equal(np.array(ca.DM(H.sparsity(), 1).full()) > 0, structural)


def test_hessian_kernel_gives_the_same_bits_on_one_thread_and_two(case):
    """The kernel's tasks shared with the batch worker (unigait.assembly.batch) sum every entry in
    the same order as on the calling thread alone: the same bits, call after call."""
    from unigait.assembly import batch

    if batch.pool_address() is None:
        pytest.skip("the batch runner did not compile")
    c = case
    nY = c["nY"]
    Hmask = _random_sparsity(c["rng"], nY, nY, 0.04, symmetric=True)
    Hyy = np.where(Hmask, c["rng"].standard_normal((nY, nY)), 0.0)
    Hyy = _dm(Hmask, np.where(Hmask, (Hyy + Hyy.T) / 2, 0.0))
    asm = HessianAssembly(c["blocks"], Hyy.sparsity(), _dm(c["Smask"], c["S"]), c["nx"])
    out = {}
    for threads in (1, 2, 1, 2):
        asm.threads = threads
        out.setdefault(threads, []).append(np.array(_call(asm, *c["Jins"], *c["Hins"], Hyy).nonzeros()))
    assert all(np.array_equal(out[1][0], v) for v in out[1] + out[2])


def test_jacobian_kernel_equals_dense_numpy(case):
    """Rows with entries in two evaluations' outputs and rows in x alone: G_x + G_Y J_C S
    against the dense formula, and its pattern against the structural one."""
    c = case
    ng, nx, nY = 12, c["nx"], c["nY"]
    rng = c["rng"]
    GYmask = _random_sparsity(rng, ng, nY, 0.15)
    GYmask[0, [0, nY - 1]] = True  # a row through the first and the last evaluation
    GYmask[1] = False  # a row in x alone
    GXmask = _random_sparsity(rng, ng, nx, 0.2)
    GY = np.where(GYmask, rng.standard_normal((ng, nY)), 0.0)
    GX = np.where(GXmask, rng.standard_normal((ng, nx)), 0.0)
    asm = JacobianAssembly(c["blocks"], _dm(GXmask, GX).sparsity(), _dm(GYmask, GY).sparsity(),
                           _dm(c["Smask"], c["S"]), nx)
    J = _call(asm, *c["Jins"], _dm(GXmask, GX), _dm(GYmask, GY))
    want = GX + GY @ c["JC"] @ c["S"]
    assert np.max(np.abs(np.array(ca.densify(J)) - want)) <= 1e-12 * np.max(np.abs(want))
    structural = (_b(GXmask) + _b(GYmask) @ _b(c["JCmask"]) @ _b(c["Smask"])) > 0
    assert np.array_equal(np.array(ca.DM(J.sparsity(), 1).full()) > 0, structural)
    # the kernel of some rows alone (a row view's): those rows, to the bits, with their pattern
    keep = np.zeros(ng, dtype=bool)
    keep[[0, 1, 4, 5, 9]] = True
    part = asm.of_rows(keep)
    Jk = _call(part, *c["Jins"], _dm(GXmask, GX), _dm(GYmask, GY))
    assert Jk.sparsity() == J[np.flatnonzero(keep).tolist(), :].sparsity()
    assert np.array_equal(np.array(ca.densify(Jk)), np.array(ca.densify(J))[keep])
    # ... and their scatter of J_C only (a row in x alone: none of it)
    assert part.plan.arrays["jpos"].size < asm.plan.arrays["jpos"].size
    x_only = asm.of_rows(np.arange(ng) == 1)
    assert x_only.plan.arrays["jpos"].size == 0
    J1 = _call(x_only, *c["Jins"], _dm(GXmask, GX), _dm(GYmask, GY))
    assert np.array_equal(np.array(ca.densify(J1)), np.array(ca.densify(J))[1:2])


def _toy_nlp():
    """A lifted NLP of 6 variables: one core (3 inputs, 3 outputs) at 3 columns sharing variables;
    rows linking two evaluations, rows with curvature in x directly (x0 x1, x2^2) and in x with Y
    (x3 Y), linear rows; cost sum Y^2 + 0.1 sum x^2."""
    from unigait.problem.lifting import Lifting
    from unigait.problem.nlp import NLP

    z, p = ca.SX.sym("z", 3), ca.SX.sym("p", 1)
    core = ca.Function("toy", [z, p], [ca.vertcat(ca.sin(z[0]) * z[1], z[1] ** 2 + p[0] * z[2], ca.exp(0.3 * z[2]))])
    x = ca.MX.sym("x", 6)
    lift = Lifting()
    Z = ca.horzcat(x[0:3], x[2:5] + 1.0, 2 * x[3:6])
    Y = lift.lift("toy", core, Z, np.array([[0.5, -1.0, 2.0]]))
    nlp = NLP(x, lifting=lift)
    nlp.add("cross", Y[0, 0] * Y[1, 2] + Y[2, 1], -10, 10, t=0.0, phase="a")
    nlp.add("in x", ca.vertcat(x[0] * x[1], x[2] ** 2), -5, 5, t=0.0, phase="a")
    nlp.add("x with Y", x[3] * Y[0, 1] - Y[1, 0], -5, 5, t=0.0, phase="a")
    nlp.add("linear", Y[2, :] + x[5], -5, 5, t=0.0, phase="a")
    nlp.minimize(ca.sumsqr(Y) + 0.1 * ca.sumsqr(x))
    return nlp


def test_oracle_with_light_curvature_in_x_equals_casadis_derivatives():
    """The toy NLP's Jacobian and Hessian from the oracle, by the kernels and by CasADi's
    products, against CasADi's own derivatives of the inlined NLP (no gait has light curvature
    in x, so this is the only check of the kernel path's H_xx + A + A^T)."""
    from unigait.oracle import Oracle

    nlp = _toy_nlp()
    x = nlp.x
    rng = np.random.default_rng(11)
    xv, lam, s = 0.5 * rng.standard_normal(6), rng.standard_normal(7), 0.8
    L = s * nlp.f + ca.dot(ca.MX(lam), nlp.g)
    ref = ca.Function("ref", [x], [ca.jacobian(nlp.g, x), ca.triu(ca.hessian(L, x)[0])])
    J_ref, H_ref = (np.array(ca.densify(m)) for m in ref(xv))
    for assembly in (True, False):
        orc = Oracle(nlp, compiled=False, assembly=assembly)
        assert (getattr(orc, "_hess_kernel", None) is not None) == assembly
        assert orc.light_second.sparsity_out(0).nnz() and orc.light_second.sparsity_out(1).nnz()  # H_xx, H_xY
        if assembly:
            e, f, _ = orc._hess_kernel.plan.arrays["bk"].reshape(3, -1)
            assert np.any(e != f), "the cross row links two evaluations"
        J = np.array(ca.densify(orc.jac_g(xv, orc.nlp.p_value)[1]))
        H = np.array(ca.densify(orc.hess_lag(xv, orc.nlp.p_value, s, lam)))
        assert np.max(np.abs(J - J_ref)) <= 1e-12 * np.max(np.abs(J_ref))
        assert np.max(np.abs(H - H_ref)) <= 1e-12 * np.max(np.abs(H_ref))


def test_without_a_compiler_the_oracle_keeps_casadis_products(monkeypatch):
    """No C compiler: the kernels are not available and the oracle's default is CasADi's products."""
    from unigait import codegen
    from unigait.oracle import Oracle

    monkeypatch.setattr(codegen, "compiler", lambda: None)
    monkeypatch.setattr(assembly.library, "_lib", None)
    monkeypatch.setattr(assembly.library, "_tried", False)
    assert not assembly.available()
    orc = Oracle(_toy_nlp(), compiled=False)
    assert not orc.assembly and not hasattr(orc, "_hess_kernel") and not hasattr(orc, "_jac_kernel")


def test_buffer_address_is_the_first_byte_of_read_only_and_writable_buffers():
    a = np.arange(5.0)
    for buf in (memoryview(a), memoryview(a).toreadonly(), memoryview(a)[2:]):
        assert assembly.buffer_address(buf) == np.frombuffer(buf, dtype=np.uint8).ctypes.data
    with pytest.raises(TypeError):
        assembly.buffer_address(3.0)
