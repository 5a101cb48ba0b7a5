"""The compiled Hessian assembly (``unigait.assembly``) against dense numpy and against the
oracle's CasADi products it replaces."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from unigait import assembly
from unigait.assembly import Block, HessianAssembly

pytestmark = pytest.mark.skipif(not assembly.available(), reason="no C compiler")


def _random_sparsity(rng, rows, cols, density, symmetric=False) -> np.ndarray:
    m = rng.random((rows, cols)) < density
    return (m | m.T) if symmetric else m


def _dm(mask: np.ndarray, values: np.ndarray) -> ca.DM:
    r, c = np.nonzero(mask.T)  # column-major order
    return ca.DM(ca.Sparsity.triplet(mask.shape[0], mask.shape[1], c.tolist(), r.tolist()), values[c, r].tolist())


def test_random_blocks_equal_dense_numpy():
    """Two core keys, H_YY linking evaluations of both, S with shared columns: every product
    against the dense formula, and the pattern against the structural one."""
    rng = np.random.default_rng(7)
    keys = [(3, 4, 5), (2, 3, 2)]  # (N, nz, ny)
    nx = 9
    nZ = sum(N * nz for N, nz, _ in keys)
    nY = sum(N * ny for N, _, ny in keys)
    Smask = np.zeros((nZ, nx), bool)
    for i in range(nZ):  # a few columns per row, around a band
        Smask[i, rng.choice(nx, size=3, replace=False)] = True
    S = np.where(Smask, rng.standard_normal((nZ, nx)), 0.0)
    Hmask = _random_sparsity(rng, nY, nY, 0.04, symmetric=True)
    Hyy = np.where(Hmask, rng.standard_normal((nY, nY)), 0.0)
    Hyy = np.where(Hmask, (Hyy + Hyy.T) / 2, 0.0)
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
    asm = HessianAssembly(blocks, _dm(Hmask, Hyy).sparsity(), _dm(Smask, S), nx)
    plan = asm.plan.arrays["bk"].reshape(3, -1)
    assert np.any(plan[0] != plan[1]), "the case should link two evaluations"
    syms = [ca.MX.sym(f"a{i}", s) for i, s in enumerate(asm._sp_in)]
    fn = ca.Function("f", syms, [asm(*syms)])
    H = fn(*Jins, *Hins, _dm(Hmask, Hyy))
    want = np.triu(S.T @ (JC.T @ Hyy @ JC + HC) @ S)
    assert np.max(np.abs(np.array(ca.densify(H)) - want)) <= 1e-12 * np.max(np.abs(want))
    # the pattern is the structural product's, as CasADi's sparse products would give it
    b = lambda m: m.astype(int)  # noqa: E731
    Kp = (b(JCmask).T @ b(Hmask) @ b(JCmask) + b(HCmask)) > 0
    structural = np.triu((b(Smask).T @ b(Kp) @ b(Smask)) > 0)
    assert np.array_equal(np.array(ca.DM(H.sparsity(), 1).full()) > 0, structural)
