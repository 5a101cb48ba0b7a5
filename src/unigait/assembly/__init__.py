"""The oracle's two large sparse products in compiled C (``kernels.c``; the algorithms are
described there) instead of CasADi's sparse products:

* ``HessianAssembly``: (J_1 .. J_K, Hc_1 .. Hc_K, H_YY) -> triu(S^T (J_C^T H_YY J_C + H_C) S)
  (nx, nx), the Lagrangian Hessian through the cores;
* ``JacobianAssembly``: (J_1 .. J_K, G_x, G_Y) -> G_x + G_Y J_C S (ng, nx), the rows'
  Jacobian.

Both are CasADi Functions (``ca.Callback``) for the core keys k = 1..K of a lifted NLP's layout
(``unigait.problem.lifting.Layout``, described by a list of ``Block``): J_k (ny_k, nz_k N_k) and
Hc_k (nz_k, nz_k N_k) are the core's Jacobians and Hessians at its N_k evaluations side by side
(as ``unigait.oracle.CoreDerivatives.over`` gives them), H_YY (nY, nY) the light Lagrangian's
curvature and G_x (ng, nx), G_Y (ng, nY) the light rows' Jacobian in x and in the core outputs.  Every sparsity is
worked out once, here, when the Function is made; its output has exactly the sparsity of the
CasADi products it replaces (tests compare both).  ``available()`` is False where there is no C
compiler; the oracle then keeps CasADi's products.  Both kernels of one oracle can share their
``Evaluations`` (made with ``used_rows`` of both).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import scipy.sparse as sp

from unigait.codegen import CompiledLibrary

SOURCE = Path(__file__).with_name("kernels.c")
FLAGS = ("-O3", "-march=native", "-fPIC", "-shared")

def _declare(lib: ctypes.CDLL) -> None:
    for name, n in (("unigait_hess_plan_new", 15), ("unigait_jac_plan_new", 13)):
        getattr(lib, name).restype = ctypes.c_void_p
        getattr(lib, name).argtypes = [ctypes.c_void_p] * n
    lib.unigait_hess_plan_free.argtypes = lib.unigait_jac_plan_free.argtypes = [ctypes.c_void_p]
    lib.unigait_hess_assemble.argtypes = [ctypes.c_void_p] * 5 + [ctypes.c_int, ctypes.c_void_p, ctypes.c_int]
    lib.unigait_jac_assemble.argtypes = [ctypes.c_void_p] * 5 + [ctypes.c_int]


#: () -> the compiled kernels (cached like the derivative libraries), None without a C compiler
library = CompiledLibrary("unigait_assembly", SOURCE, FLAGS, _declare)


def available() -> bool:
    return library() is not None


class _PyBuffer(ctypes.Structure):  # CPython's Py_buffer
    _fields_ = [("buf", ctypes.c_void_p), ("obj", ctypes.c_void_p), ("len", ctypes.c_ssize_t),
                ("itemsize", ctypes.c_ssize_t), ("readonly", ctypes.c_int), ("ndim", ctypes.c_int),
                ("format", ctypes.c_char_p), ("shape", ctypes.c_void_p), ("strides", ctypes.c_void_p),
                ("suboffsets", ctypes.c_void_p), ("internal", ctypes.c_void_p)]


_VIEW = _PyBuffer()
try:
    _get_buffer, _release_buffer = ctypes.pythonapi.PyObject_GetBuffer, ctypes.pythonapi.PyBuffer_Release
    _get_buffer.argtypes, _get_buffer.restype = [ctypes.py_object, ctypes.POINTER(_PyBuffer), ctypes.c_int], ctypes.c_int
    _release_buffer.argtypes, _release_buffer.restype = [ctypes.POINTER(_PyBuffer)], None
except AttributeError:  # not CPython
    _get_buffer = None


def buffer_address(buf) -> int:
    """The address of the first byte of ``buf`` (a CasADi callback's memoryview of its work vector,
    read-only for the inputs), valid while CasADi holds the buffer: about 1 us against 4 us through
    ``np.frombuffer(buf).ctypes.data`` (a Hessian evaluation passes some 30 buffers to callbacks).
    Called with the GIL held (callbacks are), so one Py_buffer serves every call."""
    if _get_buffer is None:
        return np.frombuffer(buf, dtype=np.uint8).ctypes.data
    if _get_buffer(buf, _VIEW, 0) != 0:
        raise TypeError(f"{type(buf).__name__} is not a buffer")
    address = _VIEW.buf
    _release_buffer(_VIEW)
    return address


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


def _ccs(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> tuple[ca.Sparsity, np.ndarray]:
    """The sparsity of the (row, col) pairs (repeats allowed) and each pair's nonzero index in it."""
    key = np.asarray(cols, dtype=np.int64) * shape[0] + rows
    # np.unique(key, return_inverse=True) by hand: a stable argsort is a third of its time here
    order = np.argsort(key, kind="stable")
    sk = key[order]
    new = np.empty(len(sk), bool)
    new[:1] = True
    np.not_equal(sk[1:], sk[:-1], out=new[1:])
    uniq = sk[new]
    index = np.empty(len(key), np.int64)
    index[order] = np.cumsum(new) - 1
    colind = np.concatenate([[0], np.cumsum(np.bincount(uniq // shape[0], minlength=shape[1]))])
    # one list for Sparsity.compressed: half the time of the constructor's two (the paper walk's
    # start gait's Jacobian, 325k nonzeros: 25 ms against 46 ms)
    return ca.Sparsity.compressed(np.concatenate([shape, colind, uniq % shape[0]]).tolist()), index


def used_rows(nY: int, *sparsities: ca.Sparsity) -> np.ndarray:
    """Mask (nY,) of the core outputs in the rows of any of ``sparsities`` (each (nY, .)): the
    Jacobian rows a kernel reads."""
    used = np.zeros(nY, bool)
    for spy in sparsities:
        used[np.asarray(spy.row(), dtype=np.int64)] = True
    return used


class Evaluations:
    """The core evaluations, in the layout's order: their sizes; where the Jacobian inputs'
    nonzeros in the rows ``used`` (nY,) go in the dense row-major Jacobians (input index
    ``jsrc`` to ``jpos``, by key ``jptr``; ``joff`` [e]: J_e's offset; ``jpat``: which entries
    can be nonzero); each one's rows of S as CSR over the local columns of x they touch
    (``cols`` [e], ``srow``/``scol``/``sval``, ``ev_row`` [e]: its first row pointer; ``Sb`` [e]:
    that pattern dense (nz_e, ncol_e))."""

    def __init__(self, blocks: list[Block], S: ca.DM, used: np.ndarray):
        S = sp.csc_matrix((np.asarray(S.nonzeros()), np.asarray(S.row()), np.asarray(S.colind())),
                          shape=S.shape).tocsr()
        S.sort_indices()  # each row's columns ascending: the Hessian kernel's diagonal blocks rely on it
        nz, ny, z0, y0 = ([v for b in blocks for v in f(b)] for f in (
            lambda b: [b.nz] * b.N, lambda b: [b.ny] * b.N,
            lambda b: range(b.z0, b.z0 + b.N * b.nz, b.nz), lambda b: range(b.y0, b.y0 + b.N * b.ny, b.ny)))
        self.nz, self.ny, self.y0 = np.array(nz), np.array(ny), np.array(y0, dtype=np.int64)
        self.E = E = len(nz)
        self.joff = np.concatenate([[0], np.cumsum(self.ny * self.nz)])
        self.jptr, jsrc, jpos = [0], [], []
        self.jpat = np.zeros(int(self.joff[-1]), bool)
        e0 = 0
        for b in blocks:
            r, c = _triplets(b.jac)
            pos = self.joff[e0 + c // b.nz] + r * b.nz + c % b.nz
            self.jpat[pos] = True
            keep = np.flatnonzero(used[b.y0 + (c // b.nz) * b.ny + r])  # the rows the kernel reads
            jsrc.append(keep), jpos.append(pos[keep])
            self.jptr.append(self.jptr[-1] + len(keep))
            e0 += b.N
        self.jsrc, self.jpos = np.concatenate(jsrc), np.concatenate(jpos)
        # the evaluation of each core output and its row in J_e
        self.of_y = np.repeat(np.arange(E), self.ny)
        self.loc_y = np.arange(len(self.of_y)) - np.repeat(self.y0, self.ny)
        srow, scol, sval, self.ev_row, self.cols, self.Sb = [], [], [], [], [], []
        nsnz = nsrow = 0
        for e in range(E):  # each evaluation's rows of S, sliced by hand (scipy's slicing took 0.2 ms each)
            p0, p1 = S.indptr[z0[e]], S.indptr[z0[e] + nz[e]]
            indptr, indices = S.indptr[z0[e]: z0[e] + nz[e] + 1] - p0, S.indices[p0:p1]
            C = np.unique(indices)
            local = np.searchsorted(C, indices)
            m = np.zeros((nz[e], len(C)))
            m[np.repeat(np.arange(nz[e]), np.diff(indptr)), local] = 1.0
            self.cols.append(C), self.Sb.append(m), self.ev_row.append(nsrow)
            srow.append(indptr + nsnz), scol.append(local), sval.append(S.data[p0:p1])
            nsnz, nsrow = nsnz + (p1 - p0), nsrow + len(indptr)
        self.srow, self.scol = np.concatenate(srow), np.concatenate(scol)
        self.sval = np.ascontiguousarray(np.concatenate(sval), dtype=float)
        self.ncol = np.array([len(c) for c in self.cols])

    def jmat(self, e: int) -> np.ndarray:
        """J_e's pattern, 1.0 where an entry can be nonzero (ny_e, nz_e)."""
        return self.jpat[self.joff[e]: self.joff[e + 1]].reshape(self.ny[e], self.nz[e]).astype(float)

    def scatter_of(self, starts: np.ndarray, lens: np.ndarray) -> dict:
        """``arrays()``' scatter of the Jacobian inputs (jptr, jsrc, jpos) into the rows of Jd that
        start at ``starts``, ``lens`` long (rows of the J_e) alone, for a kernel
        that reads only those (entries it does not read stay 0 in its Jd): a row view's
        Jacobian kernel (the dynamic re-plan's: the scatter was 55 of its 100 us).  (The Hessian
        kernel's, to H_YY's rows: 33 972 -> 23 610 entries, the same time: 2217 against 2244 us.)"""
        lens = np.asarray(lens, dtype=np.int64)
        first = np.repeat(starts - np.concatenate([[0], np.cumsum(lens)[:-1]]), lens)
        read = np.zeros(int(self.joff[-1]), bool)
        read[first + np.arange(int(lens.sum()))] = True
        kept = read[self.jpos]
        nkeys = len(self.jptr) - 1
        per_key = np.bincount(np.repeat(np.arange(nkeys), np.diff(self.jptr))[kept], minlength=nkeys)
        return {"jptr": _i32(np.concatenate([[0], np.cumsum(per_key)])), "jsrc": _i32(self.jsrc[kept]),
                "jpos": _i32(self.jpos[kept])}

    def arrays(self) -> dict:
        return {"jptr": _i32(self.jptr), "jsrc": _i32(self.jsrc), "jpos": _i32(self.jpos), "srow": _i32(self.srow),
                "scol": _i32(self.scol), "sval": self.sval,
                "ev": _i32(np.concatenate([self.nz, self.ncol, self.ev_row]))}


class HessianPlan:
    """The Hessian kernel's plan (see ``kernels.c``): the dense blocks of K, where the Hessian
    inputs' nonzeros and H_YY's entries go in them, and each block's scatter into H's pattern
    (``sparsity``)."""

    def __init__(self, blocks: list[Block], hyy: ca.Sparsity, S: ca.DM, nx: int, ev: Evaluations | None = None):
        hr, hc = _triplets(hyy)
        ev = ev if ev is not None else Evaluations(blocks, S, used_rows(hyy.size1(), hyy))
        E, nz = ev.E, ev.nz
        kdiag = np.concatenate([[0], np.cumsum(nz * nz)])  # the diagonal blocks first in Kb
        hptr, hpos = [0], []
        kpat = {}  # block (e, f) -> boolean K_ef (nz_e, nz_f)
        e0 = 0
        for b in blocks:
            r, c = _triplets(b.hess)
            hpos.append(kdiag[e0 + c // b.nz] + (c % b.nz) * b.nz + r)
            hptr.append(hptr[-1] + len(r))
            pat = np.zeros((b.N, b.nz, b.nz), bool)
            pat[c // b.nz, r, c % b.nz] = True
            for j in range(b.N):
                kpat[(e0 + j, e0 + j)] = pat[j]
            e0 += b.N
        # H_YY's entries (e, f) with e <= f (the others are their mirror images)
        mirror = sp.csc_matrix((np.ones(len(hr)), (hr, hc)), shape=hyy.shape)
        if (mirror != mirror.T).nnz:
            raise ValueError("H_YY's sparsity is not symmetric")
        fe, ff = ev.of_y[hr], ev.of_y[hc]
        keep = np.flatnonzero(fe <= ff)
        koff, nkb = {(e, e): int(kdiag[e]) for e in range(E)}, int(kdiag[-1])
        for e, f in sorted(set(zip(fe[keep].tolist(), ff[keep].tolist()))):
            if e != f:
                koff[(e, f)] = nkb
                nkb += int(nz[e] * nz[f])
                kpat[(e, f)] = np.zeros((nz[e], nz[f]), bool)
        e, f = fe[keep], ff[keep]
        r, c = ev.loc_y[hr[keep]], ev.loc_y[hc[keep]]
        k_of = np.array([koff[(a, b)] for a, b in zip(e.tolist(), f.tolist())] if len(keep) else [], np.int64)
        hy = np.stack([keep, ev.joff[e] + r * nz[e], ev.joff[f] + c * nz[f], k_of, nz[e], nz[f]]) \
            if len(keep) else np.zeros((6, 0), np.int64)
        for k in np.unique(e):  # each block's pattern: J_e^T (H_YY's entries' pattern) J_f
            for g in np.unique(f[e == k]):
                m = (e == k) & (f == g)
                Hp = np.zeros((ev.ny[k], ev.ny[g]))
                Hp[r[m], c[m]] = 1.0
                kpat[(k, g)] |= (ev.jmat(k).T @ Hp @ ev.jmat(g)) > 0
        # blocks: X = S_e^T K_ef S_f's structural nonzeros, scattered into H's upper triangle
        bk, bptr, sc_local, hrow, hcol = [], [0], [], [], []
        maxw = maxx = 1
        for (e, f), K in kpat.items():
            al, cl = np.nonzero(ev.Sb[e].T @ K @ ev.Sb[f])  # (ncol_e, ncol_f)
            a, c = ev.cols[e][al], ev.cols[f][cl]
            if e == f:
                up = a <= c
                al, cl, a, c = al[up], cl[up], a[up], c[up]
            else:  # K_ef and K_fe: X + X^T, the diagonal twice
                twice = a == c
                al, cl = np.concatenate([al, al[twice]]), np.concatenate([cl, cl[twice]])
                a, c = np.concatenate([a, a[twice]]), np.concatenate([c, c[twice]])
            bk.append((e, f, koff[(e, f)]))
            sc_local.append(cl * ev.ncol[e] + al)
            hrow.append(np.minimum(a, c)), hcol.append(np.maximum(a, c))
            bptr.append(bptr[-1] + len(al))
            maxw, maxx = max(maxw, ev.ncol[f] * nz[e]), max(maxx, ev.ncol[f] * ev.ncol[e])
        self.sparsity, sc_out = _ccs(np.concatenate(hrow), np.concatenate(hcol), (nx, nx))
        self.nnz = self.sparsity.nnz()
        bk = np.array(bk).T
        self.arrays = {
            "sizes": _i32([len(blocks), E, bk.shape[1], len(keep), ev.joff[-1], nkb, maxw, maxx, len(ev.srow),
                           len(ev.scol), len(sc_out)]),
            **ev.arrays(), "hptr": _i32(hptr), "hpos": _i32(np.concatenate(hpos)), "hyy": _i32(hy.ravel()),
            "bk": _i32(bk.ravel()), "bk_ptr": _i32(bptr), "sc_local": _i32(np.concatenate(sc_local)),
            "sc_out": _i32(sc_out)}


class JacobianPlan:
    """The Jacobian kernel's plan (see ``kernels.c``): G_Y's (row, evaluation) pairs, their
    entries, each pair's scatter and G_x's into the pattern of G_x + G_Y J_C S (``sparsity``)."""

    def __init__(self, blocks: list[Block], gx: ca.Sparsity, gy: ca.Sparsity, S: ca.DM, nx: int,
                 ev: Evaluations | None = None):
        ng = gy.size1()
        r, y = _triplets(gy)
        ev = ev if ev is not None else Evaluations(blocks, S, used_rows(gy.size2(), gy.T))
        e = ev.of_y[y]
        order = np.lexsort((r, e))  # by evaluation, then row
        r, y, e, nzi = r[order], y[order], e[order], order
        start = np.flatnonzero(np.r_[True, (np.diff(r) != 0) | (np.diff(e) != 0)])
        pr_e, pr_r = e[start], r[start]
        gptr = np.r_[start, len(r)]
        gy_joff = ev.joff[e] + ev.loc_y[y] * ev.nz[e]
        # the pairs of one evaluation are consecutive, and so are their entries
        pair_of = np.repeat(np.arange(len(pr_e)), np.diff(gptr))
        bounds = np.r_[np.flatnonzero(np.r_[True, np.diff(pr_e) != 0]), len(pr_e)]
        lens = np.zeros(len(pr_e), np.int64)
        sc_local, cols_of = [], []  # per evaluation, its pairs' local columns and their columns of x
        for q0, q1 in zip(bounds[:-1], bounds[1:]):
            k, t = pr_e[q0], slice(gptr[q0], gptr[q1])
            G = np.zeros((q1 - q0, ev.ny[k]))  # each pair's entries in Y_e
            G[pair_of[t] - q0, ev.loc_y[y[t]]] = 1.0
            pi, cl = np.nonzero((G @ ev.jmat(k)) @ ev.Sb[k])  # each pair's structural nonzeros, in order
            lens[q0:q1] = np.bincount(pi, minlength=q1 - q0)
            sc_local.append(cl), cols_of.append(ev.cols[k][cl])
        sptr = np.concatenate([[0], np.cumsum(lens)])
        rows_of = np.repeat(pr_r, lens)
        cols_of = np.concatenate(cols_of) if cols_of else np.zeros(0, np.int64)
        xr, xc = _triplets(gx)
        self.sparsity, index = _ccs(np.concatenate([xr, rows_of]), np.concatenate([xc, cols_of]), (ng, nx))
        gx_out, sc_out = index[:len(xr)], index[len(xr):]
        sc_local = np.concatenate(sc_local) if sc_local else np.zeros(0, np.int64)
        self._ev, self._parts = ev, (pr_r, pr_e, gptr, sptr, nzi, gy_joff, sc_local, sc_out, xr, gx_out)
        self._out = None  # (rows, cols) of the output's nonzeros, for ``of_rows``
        self._set(self.sparsity, pr_e, gptr, sptr, nzi, gy_joff, sc_local, sc_out, np.arange(len(xr)), gx_out,
                  len(blocks))

    def _set(self, sparsity, pr_e, gptr, sptr, gy_nz, gy_joff, sc_local, sc_out, gx_in, gx_out, nkeys,
             scatter: dict | None = None) -> None:
        ev = self._ev
        self.sparsity, self.nnz = sparsity, sparsity.nnz()
        self.arrays = {
            "sizes": _i32([nkeys, len(pr_e), ev.joff[-1], max(ev.nz), max(ev.ncol), ev.E, len(ev.srow),
                           len(ev.scol), len(gy_nz), len(sc_out), len(gx_out)]),
            **ev.arrays(), **(scatter or {}), "gx": _i32(np.concatenate([gx_in, gx_out])),
            "pairs": _i32(np.concatenate([pr_e, gptr, sptr])), "gy": _i32(np.concatenate([gy_nz, gy_joff])),
            "sc_local": _i32(sc_local), "sc_out": _i32(sc_out)}

    def of_rows(self, keep: np.ndarray) -> "JacobianPlan":
        """The plan of the rows ``keep`` (ng,) alone (of the same inputs, the pairs of the other
        rows left out): its output is this plan's rows ``keep``, in order, with their nonzeros
        (the sparsity of ``self.sparsity[keep, :]``, the same values to the bit)."""
        keep = np.asarray(keep, dtype=bool)
        pr_r, pr_e, gptr, sptr, gy_nz, gy_joff, sc_local, sc_out, xr, gx_out = self._parts
        nx = self.sparsity.size2()
        if self._out is None:  # (kept for the next view: 2.3 ms on the dynamic step)
            self._out = _triplets(self.sparsity)
        out_r, out_c = self._out
        kept_nz = keep[out_r]
        renum = np.cumsum(kept_nz) - 1  # a kept nonzero's index among the kept (CCS order stays)
        new_row = np.cumsum(keep) - 1
        colind = np.concatenate([[0], np.cumsum(np.bincount(out_c[kept_nz], minlength=nx))])
        sparsity = ca.Sparsity.compressed(np.concatenate([[int(keep.sum()), nx], colind,
                                                          new_row[out_r[kept_nz]]]).tolist())
        q = keep[pr_r]
        t = np.repeat(q, np.diff(gptr))
        s = np.repeat(q, np.diff(sptr))
        x = keep[xr]
        plan = object.__new__(JacobianPlan)
        plan._ev, plan._parts = self._ev, None
        plan._set(sparsity, pr_e[q], np.concatenate([[0], np.cumsum(np.diff(gptr)[q])]),
                  np.concatenate([[0], np.cumsum(np.diff(sptr)[q])]), gy_nz[t], gy_joff[t], sc_local[s],
                  renum[sc_out[s]], np.flatnonzero(x), renum[gx_out[x]], int(self.arrays["sizes"][0]),
                  self._ev.scatter_of(gy_joff[t], self._ev.nz[np.repeat(pr_e[q], np.diff(gptr)[q])]))
        return plan



HESS_ORDER = ("sizes", "jptr", "jsrc", "jpos", "hptr", "hpos", "hyy", "ev", "srow", "scol", "sval", "bk", "bk_ptr",
              "sc_local", "sc_out")
JAC_ORDER = ("sizes", "jptr", "jsrc", "jpos", "gx", "pairs", "gy", "ev", "srow", "scol", "sval", "sc_local", "sc_out")


class _Kernel(ca.Callback):
    """A kernel as a CasADi Function: the plan's C copy (freed with the object), inputs' and
    output's sparsities, and the call through buffers (no copies)."""

    kind = ""
    order: tuple[str, ...] = ()

    def __init__(self, name: str, plan, sp_in: list[ca.Sparsity]):
        ca.Callback.__init__(self)
        lib = library()
        if lib is None:
            raise RuntimeError(f"{name} needs a C compiler")
        self.plan, self._lib, self._sp_in = plan, lib, sp_in
        self._handle = getattr(lib, f"unigait_{self.kind}_plan_new")(*[plan.arrays[k].ctypes.data for k in self.order])
        if not self._handle:
            raise MemoryError(f"{name}: its plan does not fit in memory")
        # every input's address (the first ones the kernel's pointer arrays: its J's, then its
        # Hessian inputs), and the output's
        self._in_at, self._out_at = (ctypes.c_void_p * len(sp_in))(), (ctypes.c_void_p * 1)()
        from unigait.assembly.batch import calls_library

        self._calls = calls_library()  # (where it loads: the addresses in one C call)
        self._run = getattr(lib, f"unigait_{self.kind}_assemble")
        self.construct(name, {})

    def __del__(self):
        if getattr(self, "_handle", None):
            getattr(self._lib, f"unigait_{self.kind}_plan_free")(self._handle)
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

    def _addresses(self, arg, res) -> tuple[int, int]:
        """Every input's address into ``_in_at``; (the address of ``_in_at``, the output's)."""
        if self._calls is not None:
            self._calls.unigait_addresses(arg, len(self._in_at), None, ctypes.addressof(self._in_at))
            self._calls.unigait_addresses(res, 1, None, ctypes.addressof(self._out_at))
            return ctypes.addressof(self._in_at), self._out_at[0]
        self._in_at[:] = [buffer_address(a) for a in arg]
        return ctypes.addressof(self._in_at), buffer_address(res[0])


class HessianAssembly(_Kernel):
    """(J_1 .. J_K, Hc_1 .. Hc_K, H_YY) -> triu(S^T (J_C^T H_YY J_C + H_C) S) (nx, nx), its tasks
    shared with the batch worker where ``batch.threads()`` is 2 (the same bits on one thread or
    two: every sum in the same order; the dynamic preset's Hessian about 14 % faster)."""

    kind, order = "hess", HESS_ORDER

    def __init__(self, blocks: list[Block], hyy: ca.Sparsity, S: ca.DM, nx: int, ev: Evaluations | None = None):
        self._K = len(blocks)
        self.threads: int | None = None  # None: ``batch.threads()`` at each call; 1 or 2 to fix it (tests)
        self._pool: int | None = None  # the batch runner's unigait_pool_run (0: not compiled), on first use
        super().__init__("hessian_assembly", HessianPlan(blocks, hyy, S, nx, ev),
                         [b.jac for b in blocks] + [b.hess for b in blocks] + [hyy])

    def eval_buffer(self, arg, res) -> int:
        from unigait.assembly import batch

        base, out = self._addresses(arg, res)
        threads = self.threads or batch.threads()
        if threads > 1 and self._pool is None:  # the runner's entry point, looked up once
            self._pool = batch.pool_address() or 0
        pool = self._pool if threads > 1 else None
        self._run(self._handle, base, base + self._K * ctypes.sizeof(ctypes.c_void_p), self._in_at[2 * self._K], out,
                  self.plan.nnz, pool, threads if pool else 1)
        return 0


class JacobianAssembly(_Kernel):
    """(J_1 .. J_K, G_x, G_Y) -> G_x + G_Y J_C S (ng, nx)."""

    kind, order = "jac", JAC_ORDER

    def __init__(self, blocks: list[Block], gx: ca.Sparsity, gy: ca.Sparsity, S: ca.DM, nx: int,
                 ev: Evaluations | None = None, *, plan: JacobianPlan | None = None):
        self._made = (blocks, gx, gy, S, nx)
        super().__init__("jacobian_assembly", plan or JacobianPlan(blocks, gx, gy, S, nx, ev),
                         [b.jac for b in blocks] + [gx, gy])

    def of_rows(self, keep: np.ndarray) -> "JacobianAssembly":
        """The kernel of this one's rows ``keep`` (ng,) alone, of the same inputs: (J_1 .. J_K,
        G_x, G_Y) -> (G_x + G_Y J_C S)[keep, :], without the products of the other rows
        (``JacobianPlan.of_rows``; a warm start's view of its rows near their bounds keeps about
        one in seven of the dynamic step's)."""
        return JacobianAssembly(*self._made, plan=self.plan.of_rows(keep))

    def eval_buffer(self, arg, res) -> int:
        base, out = self._addresses(arg, res)
        n = len(self._in_at)
        self._run(self._handle, base, self._in_at[n - 2], self._in_at[n - 1], out, self.plan.nnz)
        return 0
