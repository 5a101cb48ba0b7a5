"""The Lagrangian Hessian's assembly, H = triu(S^T (J_C^T H_YY J_C + H_C) S), in compiled C
(``hessian.c``; see there for the algorithm) instead of CasADi's sparse products.

``HessianAssembly(blocks, HYY_sparsity, S, nx)`` is a CasADi Function (a ``ca.Callback``) of
(J_1 .. J_K, Hc_1 .. Hc_K, H_YY) -> H's upper triangle (nx, nx), for the core keys k = 1..K of a
lifted NLP's layout (``unigait.problem.lifting.Layout``): J_k (ny_k, nz_k N_k) and Hc_k
(nz_k, nz_k N_k) are the core's Jacobians and Hessians at its N_k evaluations side by side (as
``unigait.oracle.CoreDerivatives.over`` gives them), H_YY (nY, nY) the light Lagrangian's
curvature in the core outputs.  Its output has exactly the sparsity of the MX products it
replaces (a test compares both).  ``available()`` is False where there is no C compiler; the
oracle then keeps CasADi's products.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import scipy.sparse as sp

SOURCE = Path(__file__).with_name("hessian.c")
FLAGS = ("-O3", "-march=native", "-fPIC", "-shared")

_lib: ctypes.CDLL | None = None
_tried = False


def library() -> ctypes.CDLL | None:
    """The compiled kernel (cached like the derivative libraries), None without a C compiler."""
    global _lib, _tried
    if not _tried:
        _tried = True
        from unigait.codegen import compiled_library

        path = compiled_library("unigait_hessian", SOURCE.read_bytes(), FLAGS)
        if path is not None:
            lib = ctypes.CDLL(str(path))
            lib.unigait_hess_plan_new.restype = ctypes.c_void_p
            lib.unigait_hess_plan_new.argtypes = [ctypes.c_void_p] * 14
            lib.unigait_hess_plan_free.argtypes = [ctypes.c_void_p]
            lib.unigait_hess_assemble.argtypes = [ctypes.c_void_p] * 5 + [ctypes.c_int]
            _lib = lib
    return _lib


def available() -> bool:
    return library() is not None


@dataclass
class Block:
    """A core key's evaluations: N of them, nz inputs and ny outputs each; the sparsities of its
    Jacobian (ny, nz N) and Hessian (nz, nz N) inputs; its rows in Z and Y start at z0, y0."""

    N: int
    nz: int
    ny: int
    jac: ca.Sparsity
    hess: ca.Sparsity
    z0: int
    y0: int


def _i32(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.int32)


def _triplets(spy: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of a sparsity's nonzeros, in CasADi's (column-major) order."""
    colind = np.asarray(spy.colind())
    return np.asarray(spy.row(), dtype=np.int64), np.repeat(np.arange(spy.size2()), np.diff(colind))


class Plan:
    """Everything about the sparsity, worked out once (see ``hessian.c``): scatter maps, the
    dense blocks of K, each evaluation's rows of S, and H's pattern (``sparsity``)."""

    def __init__(self, blocks: list[Block], hyy: ca.Sparsity, S: ca.DM, nx: int):
        S = sp.csc_matrix((np.asarray(S.nonzeros()), np.asarray(S.row()), np.asarray(S.colind())),
                          shape=S.shape).tocsr()
        # evaluations: key, nz, ny, first row in Z and Y
        ev_nz, ev_ny, ev_z, ev_y = [], [], [], []
        for b in blocks:
            for j in range(b.N):
                ev_nz.append(b.nz), ev_ny.append(b.ny), ev_z.append(b.z0 + j * b.nz), ev_y.append(b.y0 + j * b.ny)
        ev_nz, ev_ny = np.array(ev_nz), np.array(ev_ny)
        E = len(ev_nz)
        joff = np.concatenate([[0], np.cumsum(ev_ny * ev_nz)])
        # Jacobian and Hessian inputs: where each nonzero goes; the Jacobians' row patterns
        jptr, jpos, hptr, hpos = [0], [], [0], []
        kdiag = np.concatenate([[0], np.cumsum(ev_nz * ev_nz)])  # diagonal blocks first in Kb
        jpat = np.zeros(int(joff[-1]), bool)
        kpat = {}  # block (e, f) -> boolean K_ef (nz_e, nz_f)
        e0 = 0
        for b in blocks:
            r, c = _triplets(b.jac)
            pos = joff[e0 + c // b.nz] + r * b.nz + c % b.nz
            jpos.append(pos), jptr.append(jptr[-1] + len(pos))
            jpat[pos] = True
            r, c = _triplets(b.hess)
            e = e0 + c // b.nz
            hpos.append(kdiag[e] + (c % b.nz) * b.nz + r), hptr.append(hptr[-1] + len(r))
            pat = np.zeros((b.N, b.nz, b.nz), bool)
            pat[c // b.nz, r, c % b.nz] = True
            for j in range(b.N):
                kpat[(e0 + j, e0 + j)] = pat[j]
            e0 += b.N
        # H_YY's entries, (e, f) with e <= f (the others are their mirror images)
        ev_of_y = np.repeat(np.arange(E), ev_ny)
        loc_y = np.arange(len(ev_of_y)) - np.repeat(np.asarray(ev_y), ev_ny)
        hr, hc = _triplets(hyy)
        mirror = sp.csc_matrix((np.ones(len(hr)), (hr, hc)), shape=hyy.shape)
        if (mirror != mirror.T).nnz:
            raise ValueError("H_YY's sparsity is not symmetric")
        fe, ff = ev_of_y[hr], ev_of_y[hc]
        keep = np.flatnonzero(fe <= ff)
        koff, nkb = {}, int(kdiag[-1])
        for e in range(E):
            koff[(e, e)] = int(kdiag[e])
        for e, f in sorted(set(zip(fe[keep].tolist(), ff[keep].tolist()))):
            if e != f:
                koff[(e, f)] = nkb
                nkb += int(ev_nz[e] * ev_nz[f])
                kpat[(e, f)] = np.zeros((ev_nz[e], ev_nz[f]), bool)
        Jrow = lambda e, r: jpat[joff[e] + r * ev_nz[e]: joff[e] + (r + 1) * ev_nz[e]]  # noqa: E731
        hy = np.zeros((6, len(keep)), np.int64)
        for t, i in enumerate(keep):
            e, f, r, s = fe[i], ff[i], loc_y[hr[i]], loc_y[hc[i]]
            hy[:, t] = (i, joff[e] + r * ev_nz[e], joff[f] + s * ev_nz[f], koff[(e, f)], ev_nz[e], ev_nz[f])
            kpat[(e, f)] |= np.outer(Jrow(e, r), Jrow(f, s))
        # each evaluation's rows of S over its local columns
        srow, scol, sval, ev_row, cols = [], [], [], [], []
        nsnz = nsrow = 0
        for e in range(E):
            Se = S[ev_z[e]: ev_z[e] + ev_nz[e]]
            C = np.unique(Se.indices)
            cols.append(C)
            ev_row.append(nsrow)
            srow.append(Se.indptr + nsnz)
            scol.append(np.searchsorted(C, Se.indices)), sval.append(Se.data)
            nsnz, nsrow = nsnz + Se.nnz, nsrow + len(Se.indptr)
        # blocks: X = S_e^T K_ef S_f's structural nonzeros, scattered into H's upper triangle
        bk, bptr, sc_local, hrow, hcol = [], [0], [], [], []
        maxw = maxx = 1
        for (e, f), K in kpat.items():
            Se = sp.csr_matrix((np.ones_like(sval[e]), scol[e], srow[e] - srow[e][0]), shape=(ev_nz[e], len(cols[e])))
            Sf = sp.csr_matrix((np.ones_like(sval[f]), scol[f], srow[f] - srow[f][0]), shape=(ev_nz[f], len(cols[f])))
            Xp = np.asarray((Se.T @ sp.csr_matrix(K.astype(float)) @ Sf).todense()) != 0  # (ce, cf)
            al, cl = np.nonzero(Xp)
            a, c = cols[e][al], cols[f][cl]
            if e == f:
                up = a <= c
                al, cl, a, c = al[up], cl[up], a[up], c[up]
            else:  # K_ef and K_fe: X + X^T, the diagonal twice
                twice = a == c
                al, cl = np.concatenate([al, al[twice]]), np.concatenate([cl, cl[twice]])
                a, c = np.concatenate([a, a[twice]]), np.concatenate([c, c[twice]])
            bk.append((e, f, koff[(e, f)]))
            sc_local.append(cl * len(cols[e]) + al)
            hrow.append(np.minimum(a, c)), hcol.append(np.maximum(a, c))
            bptr.append(bptr[-1] + len(al))
            maxw, maxx = max(maxw, len(cols[f]) * ev_nz[e]), max(maxx, len(cols[f]) * len(cols[e]))
        hrow, hcol = np.concatenate(hrow), np.concatenate(hcol)
        key = hcol * nx + hrow
        uniq, sc_out = np.unique(key, return_inverse=True)
        urow, ucol = uniq % nx, uniq // nx
        colind = np.concatenate([[0], np.cumsum(np.bincount(ucol, minlength=nx))])
        self.sparsity = ca.Sparsity(nx, nx, colind.tolist(), urow.tolist())
        self.nnz = len(uniq)
        bk = np.array(bk).T
        self.arrays = {
            "sizes": _i32([len(blocks), E, len(bk[0]), len(keep), joff[-1], nkb, maxw, maxx, nsrow, nsnz,
                           len(sc_out)]),
            "jptr": _i32(jptr), "jpos": _i32(np.concatenate(jpos)), "hptr": _i32(hptr),
            "hpos": _i32(np.concatenate(hpos)), "hyy": _i32(hy.ravel()),
            "ev": _i32(np.concatenate([ev_nz, [len(c) for c in cols], ev_row])),
            "srow": _i32(np.concatenate(srow)), "scol": _i32(np.concatenate(scol)),
            "sval": np.ascontiguousarray(np.concatenate(sval), dtype=float),
            "bk": _i32(bk.ravel()), "bk_ptr": _i32(bptr), "sc_local": _i32(np.concatenate(sc_local)),
            "sc_out": _i32(sc_out)}


ORDER = ("sizes", "jptr", "jpos", "hptr", "hpos", "hyy", "ev", "srow", "scol", "sval", "bk", "bk_ptr",
         "sc_local", "sc_out")


class HessianAssembly(ca.Callback):
    """(J_1 .. J_K, Hc_1 .. Hc_K, H_YY) -> triu(S^T (J_C^T H_YY J_C + H_C) S) (nx, nx), by the
    compiled kernel (see the module docstring)."""

    def __init__(self, blocks: list[Block], hyy: ca.Sparsity, S: ca.DM, nx: int):
        ca.Callback.__init__(self)
        lib = library()
        if lib is None:
            raise RuntimeError("the Hessian assembly needs a C compiler")
        self.plan = Plan(blocks, hyy, S, nx)
        self._lib = lib
        self._handle = lib.unigait_hess_plan_new(*[self.plan.arrays[k].ctypes.data for k in ORDER])
        if not self._handle:
            raise MemoryError("the Hessian assembly's plan does not fit in memory")
        self._sp_in = [b.jac for b in blocks] + [b.hess for b in blocks] + [hyy]
        self._K = len(blocks)
        self._ptrs = (ctypes.c_void_p * (2 * self._K))()
        self.construct("hessian_assembly", {})

    def __del__(self):
        if getattr(self, "_handle", None):
            self._lib.unigait_hess_plan_free(self._handle)
            self._handle = None

    def get_n_in(self) -> int:
        return len(self._sp_in)

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return self._sp_in[i]

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self.plan.sparsity

    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(self, arg, res) -> int:
        addr = [np.frombuffer(a, dtype=float).ctypes.data for a in arg]
        ptrs = self._ptrs
        for i in range(2 * self._K):
            ptrs[i] = addr[i]
        out = np.frombuffer(res[0], dtype=float)
        self._lib.unigait_hess_assemble(self._handle, ctypes.addressof(ptrs),
                                        ctypes.addressof(ptrs) + self._K * ctypes.sizeof(ctypes.c_void_p),
                                        addr[-1], out.ctypes.data, self.plan.nnz)
        return 0
