"""IPOPT's linear solver for gait problems: the KKT matrix condensed onto the variables and
equality rows, factored in C (``condensed.c``, compiled once and cached like the derivative
libraries).

A gait's NLP has 7 to 40 times as many inequality rows as variables, and IPOPT's augmented
system carries a slack and a multiplier for each of them: 38 307 rows for the paper walk's start
gait, whose variables and equality rows are 1435.  Eliminating each slack and its row first (two
scalar pivots of known sign) leaves that many rows, banded in the spline coefficients; MUMPS,
ordering the whole system, kept 1.75M numbers in its factor where the condensed one has 118k
(``docs/benchmarks.md``).

``DEFAULT_IPOPT``'s ``linear_solver`` is ``"condensed"``, a name of unigait's: ``ipopt_options``
turns it into IPOPT's own options (the library behind IPOPT's MA27 interface, ``hsllib``) or,
with no C compiler or no inequality rows, into MUMPS (with a warning where there is no
compiler).  IPOPT's restoration phase solves its systems through the same solver: its own
augmented system, whose variables include two per row, is reduced to the original problem's
(IPOPT's AugRestoSystemSolver).
"""

from __future__ import annotations

import ctypes
import warnings
from pathlib import Path

import numpy as np

#: the name that selects this solver in unigait's IPOPT options
NAME = "condensed"
SOURCE = Path(__file__).with_name("condensed.c")
FLAGS = ("-O3", "-march=native", "-fopenmp-simd", "-fPIC", "-shared")

#: IPOPT's options for the library (its path is added as ``hsllib``).  MA27's pivot tolerance is
#: not this solver's (it pivots statically): pinned so that IPOPT never asks for a refactorisation
#: at a higher one; IPOPT's scaling of the linear system (MC19) is not in the library.
#: Iterative refinement to a residual of 1e-12 instead of 1e-10 (and up to 50 steps): near the
#: optimum the active rows' E reaches 1/mu, and the condensed matrix's factor loses digits that
#: refinement against IPOPT's full system recovers; at 1e-10 the static preset's iterations
#: parted from MUMPS's at mu ~ 1e-6 and took 44 instead of 41 to a less converged point
#: (71.802169 against 71.802149), and a re-plan of it from there 6 instead of 2.
IPOPT = {"linear_solver": "ma27", "linear_system_scaling": "none", "ma27_pivtol": 1e-8,
         "ma27_pivtolmax": 1e-8, "residual_ratio_max": 1e-12,
         "max_refinement_steps": 50}

_library: Path | None = None
_handles: dict[str, ctypes.CDLL] = {}


def library() -> Path | None:
    """The compiled solver (``$UNIGAIT_CACHE``), compiled on first use; None without a C compiler."""
    global _library
    if _library is None or not _library.exists():
        from unigait.codegen import c_source, compiled_library

        _library = compiled_library("unigait_condensed", c_source(SOURCE), FLAGS)
    return _library


def _handle(lib: str) -> ctypes.CDLL:
    """The solver at ``lib`` (an ``hsllib`` path): the object IPOPT loads, since dlopen of the
    same file shares its state."""
    if lib not in _handles:
        h = ctypes.CDLL(lib)
        h.unigait_condensed_refusals.restype = ctypes.c_int
        if hasattr(h, "unigait_condensed_set_pool"):  # not in a stand-in library (tests)
            h.unigait_condensed_set_pool.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
        _handles[lib] = h
    return _handles[lib]


def refusals(lib: str) -> int:
    """How many matrices the solver at ``lib`` (an ``hsllib`` path) has refused in this process
    (IPOPT then stops; ``unigait.solve`` solves again with MUMPS where a solve's count grew)."""
    return int(_handle(lib).unigait_condensed_refusals())


#: Condensed rows from which the factorisation runs on two threads (the cyclic steps have about
#: 640, the start gait about 2000): below, waking the worker costs more than it saves.
PARALLEL_ROWS = 200


def set_threads(lib: str, threads: int, *, min_rows: int | None = None) -> None:
    """Let the solver at ``lib`` factor matrices of ``min_rows`` (default ``PARALLEL_ROWS``) condensed rows or more on
    ``threads`` threads (1 or 2), the second being the batch worker (``unigait.assembly.batch``);
    one where that runner is not compiled.  The factor is the same to the bit either way (the
    blocks of rows are pipelined, each computed as on one thread): a factorisation of the
    dynamic step's KKT matrix (637 condensed rows) took 0.71 ms instead of 1.05 ms (interleaved,
    medians of 400), one of the default walk's start gait 1.88 ms instead of 2.11 ms; before the
    rows went in blocks, the dynamic re-plan's 15 factorisations took 23 ms instead of 30 ms, and
    the kick solved in 1.74-1.78 s instead of 1.93 s."""
    from unigait.assembly import batch

    h = _handle(lib)
    if hasattr(h, "unigait_condensed_set_pool"):
        run = batch.pool_address()
        h.unigait_condensed_set_pool(run, int(threads) if run else 1, PARALLEL_ROWS if min_rows is None else int(min_rows))


def ipopt_options(opts: dict, *, n_inequalities: int) -> dict:
    """``opts`` (IPOPT options) with ``linear_solver`` ``"condensed"`` replaced by IPOPT's options
    for it (``IPOPT``, under the other options of ``opts``), or by MUMPS: with a warning where no
    C compiler exists, silently for an NLP of no inequality rows (nothing to condense).  Other
    linear solvers pass through."""
    if opts.get("linear_solver") != NAME:
        return opts
    out = {k: v for k, v in opts.items() if k != "linear_solver"}
    lib = library() if n_inequalities > 0 else None
    if lib is None:
        if n_inequalities > 0:
            warnings.warn("no C compiler found: IPOPT uses MUMPS instead of unigait's condensed KKT solver "
                          "(slower on gait problems)")
        return {**out, "linear_solver": "mumps"}
    return {**IPOPT, "hsllib": str(lib), **out}


class MA27:
    """The solver's MA27 entry points on one matrix of n rows, its 1-based triplets (irn, icn)
    (the lower or upper triangle, repeated entries summed), as IPOPT calls them: the analysis at
    construction (``analysed``: its flag, 0 where taken; ``error``: the refusal's reason), then
    ``factor`` and ``solve`` (tests, ``benchmarks/linsol.py``).  lib: another build of the solver
    (default: ``library()``)."""

    def __init__(self, n: int, irn: np.ndarray, icn: np.ndarray, lib: str | Path | None = None):
        path = str(lib or library())
        self.lib = ctypes.CDLL(path)
        self.lib.unigait_condensed_error.restype = ctypes.c_char_p
        self.n, self.nz = n, len(irn)
        self.irn, self.icn = np.ascontiguousarray(irn, np.int32), np.ascontiguousarray(icn, np.int32)
        self.icntl, self.cntl, self.info = np.zeros(30, np.int32), np.zeros(5), np.zeros(20, np.int32)
        self.iw, self.ikeep = np.zeros(16, np.int32), np.zeros(3 * n, np.int32)
        self.lib.ma27id_(_ip(self.icntl), _dp(self.cntl))
        nsteps, iflag, ops = ctypes.c_int(0), ctypes.c_int(0), ctypes.c_double(0)
        self.lib.ma27ad_(*_refs(n, self.nz), _ip(self.irn), _ip(self.icn), _ip(self.iw),
                         ctypes.byref(ctypes.c_int(16)), _ip(self.ikeep), _ip(np.zeros(2 * n, np.int32)),
                         ctypes.byref(nsteps), ctypes.byref(iflag), _ip(self.icntl), _dp(self.cntl),
                         _ip(self.info), ctypes.byref(ops))
        self.analysed = int(self.info[0])
        self.error = self.lib.unigait_condensed_error().decode()

    def factor(self, a: np.ndarray) -> tuple[int, int, int]:
        """Factor the values a (nz,) at the triplets: (IFLAG, negative eigenvalues, 2x2 pivots)."""
        self.a = np.ascontiguousarray(a, float)
        maxfrt = ctypes.c_int(0)
        self.lib.ma27bd_(*_refs(self.n, self.nz), _ip(self.irn), _ip(self.icn), _dp(self.a),
                         ctypes.byref(ctypes.c_int(self.nz)), _ip(self.iw), ctypes.byref(ctypes.c_int(16)),
                         _ip(self.ikeep), ctypes.byref(ctypes.c_int(1)), ctypes.byref(maxfrt),
                         _ip(np.zeros(2 * self.n, np.int32)), _ip(self.icntl), _dp(self.cntl), _ip(self.info))
        return int(self.info[0]), int(self.info[14]), int(self.info[1])

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """The solution (n,) of the last factored matrix times it = rhs (n,)."""
        x = np.ascontiguousarray(rhs, float).copy()
        self.lib.ma27cd_(ctypes.byref(ctypes.c_int(self.n)), _dp(self.a), ctypes.byref(ctypes.c_int(self.nz)),
                         _ip(self.iw), ctypes.byref(ctypes.c_int(16)), _dp(np.zeros(4)), ctypes.byref(ctypes.c_int(1)),
                         _dp(x), _ip(np.zeros(4, np.int32)), ctypes.byref(ctypes.c_int(1)), _ip(self.icntl),
                         _ip(self.info))
        return x


def _ip(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_int))


def _dp(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def _refs(*ints: int) -> list:
    return [ctypes.byref(ctypes.c_int(v)) for v in ints]
