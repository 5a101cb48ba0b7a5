"""The core functions' evaluations of one oracle call on two threads (``batch.c``).

``CoreBatch`` is a CasADi Function (Z (nZ,) or x (nx,) with Z = S x + c made inside by a
``SplineMap``, [W (nW,)]) -> the blocks of each job, the same
values, to the bit, as the ``CoreDerivatives.over`` maps it replaces: a job is one compiled lane
function (``unigait.codegen.cached_functions``, which notes its ``.library``) at the N columns of
its core's inputs in Z (and, for a Hessian or a vector-Jacobian product, its multipliers in W).
Its calls are shared by the calling thread and one worker, which CasADi's threaded map also
does, but that starts its threads on every call (about 90 us; docs/benchmarks.md).  A batch runs on the
calling thread alone where the process has one core, or while it shares the cores with
side-by-side solves of its own (``unigait.parallel.sharing``).  The same worker runs the second
thread of ``unigait.linsol``'s factorisation and of the Hessian assembly kernel
(``pool_address``: the runner's entry point).  While it waits for the next run, the worker
reads through the lane functions' machine code, so that it is still in the processor's caches
when the next oracle call runs it (``warm_code``; ``batch.c`` has the measurements).

A batch's CasADi callback (its parameters' check, its memo, the spline map and the run) is one C
call of ``calls.c`` (``calls_library``, opened with ctypes.PyDLL), which reads CasADi's buffers
through CPython's buffer protocol: a call answered from the memo 21.9 -> 3.8 us, against 1.2 us
for a callback that does nothing; the dynamic re-plan 66.1 -> 62.0 ms in all (interleaved in
one process, 20 re-plans each).  Where that library does not load, the same steps run in Python.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from unigait import parallel
from unigait.assembly import SOURCE as KERNELS
from unigait.assembly import buffer_address
from unigait.codegen import CompiledLibrary

SOURCE = KERNELS.with_name("batch.c")
FLAGS = ("-O2", "-fPIC", "-shared", "-pthread")

def _declare(lib: ctypes.CDLL) -> None:
    lib.unigait_batch_plan_new.restype = ctypes.c_void_p
    lib.unigait_batch_plan_new.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * 5
    lib.unigait_batch_plan_free.argtypes = [ctypes.c_void_p]
    lib.unigait_batch_plan_set_P.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p]
    lib.unigait_batch_run.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
    lib.unigait_batch_warm_add.argtypes = [ctypes.c_void_p]
    lib.unigait_batch_warm_enable.argtypes = [ctypes.c_int]
    lib.unigait_batch_warm_bytes.restype = lib.unigait_batch_warm_read.restype = ctypes.c_long
    lib.unigait_spmv.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * 6


#: () -> the compiled runner (cached like the derivative libraries), None without a C compiler or
#: where it does not compile (a compiler without pthreads, say: a warning, and CasADi's maps)
library = CompiledLibrary("unigait_batch", SOURCE, FLAGS, _declare, fallback="the cores run in CasADi's maps")

CALLS = KERNELS.with_name("calls.c")


def _declare_calls(lib: ctypes.PyDLL) -> None:
    vp, i32, obj = ctypes.c_void_p, ctypes.c_int, ctypes.py_object
    lib.unigait_addresses.argtypes = [obj, i32, obj, vp]
    lib.unigait_smap_new.restype = vp
    lib.unigait_smap_new.argtypes = [i32, i32] + [vp] * 7
    lib.unigait_smap_free.argtypes = [vp]
    lib.unigait_smap_at.restype = vp
    lib.unigait_smap_at.argtypes = [vp, vp]
    lib.unigait_batch_call_new.restype = vp
    lib.unigait_batch_call_new.argtypes = [vp] * 4 + [i32, vp, i32, i32, i32, i32] + [vp] * 7 + [i32, vp, vp]
    lib.unigait_batch_call_free.argtypes = [vp]
    lib.unigait_batch_call_hits.restype = ctypes.c_longlong
    lib.unigait_batch_call_hits.argtypes = [vp]
    lib.unigait_batch_call_forget.argtypes = [vp]
    lib.unigait_batch_call.argtypes = [vp, obj, obj, obj, i32]


#: () -> ``calls.c`` opened with ctypes.PyDLL (a batch's CasADi callback in one C call, its
#: buffers read through CPython's buffer protocol), None where it does not compile or load (a
#: warning; the batches then run their Python bodies, the same values)
calls_library = CompiledLibrary("unigait_calls", CALLS, ("-O2", "-fPIC", "-shared"), _declare_calls,
                                fallback="the batches' callbacks run in Python", loader=ctypes.PyDLL)


def pool_address() -> int | None:
    """The address of the runner's ``unigait_pool_run`` (for ``unigait.linsol``'s factorisation and
    ``unigait.assembly.HessianAssembly``), None where the runner is not compiled."""
    lib = library()
    return None if lib is None else ctypes.cast(lib.unigait_pool_run, ctypes.c_void_p).value


def warm_code(on: bool = True) -> int:
    """Whether the worker reads the batches' machine code while it waits (``batch.c``: kept
    warm in the caches; on by default); returns the bytes of code it keeps warm (0 without the
    runner, or where the code's segments cannot be found: not Linux)."""
    lib = library()
    if lib is None:
        return 0
    lib.unigait_batch_warm_enable(int(bool(on)))
    return int(lib.unigait_batch_warm_bytes())


def warm_read() -> int:
    """Bytes of code the worker has read so far in this process (``warm_code``; tests)."""
    lib = library()
    return 0 if lib is None else int(lib.unigait_batch_warm_read())


def threads() -> int:
    """The threads a batch may use now: 2, or 1 where this process has one core or shares the
    cores with side-by-side solves (``unigait.parallel.sharing``)."""
    return 1 if parallel.sharing() or parallel.available_cores() < 2 else 2


@dataclass
class Job:
    """One lane function ``fn`` (compiled: ``fn.library``) over the N columns of Z[z_off:] (nz, N),
    P (np, N) and, where ``nw``, W[w_off:] (nw, N); its output has ``sparsity`` (the blocks side by
    side, as ``CoreDerivatives.over`` gives them).  ``param_rows`` {row of P: index into the
    batch's parameter input p}: those rows of P are p's entries in every column."""

    fn: ca.Function
    lanes: int
    N: int
    z_off: int
    P: np.ndarray
    sparsity: ca.Sparsity
    nw: int = 0
    w_off: int = 0
    param_rows: dict = field(default_factory=dict)


def _c_memcmp():
    """The C library's memcmp, or None where the process's symbols cannot be looked up."""
    try:
        fn = ctypes.CDLL(None).memcmp
    except (OSError, AttributeError, TypeError):
        return None
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t]
    fn.restype = ctypes.c_int
    return fn


_memcmp = _c_memcmp()


def _same_bytes(a: int, b: int, n: int) -> bool:
    """True where the n bytes at addresses a and b are equal."""
    if _memcmp is None:
        return ctypes.string_at(a, n) == ctypes.string_at(b, n)
    return _memcmp(a, b, n) == 0


def runnable(fn: ca.Function) -> bool:
    """True where ``fn``'s C entry point can be called here (compiled, and the runner too)."""
    return getattr(fn, "library", None) is not None and library() is not None


class SplineMap:
    """Z = S x + c (S (nZ, nx) sparse, c (nZ,)) for the batches of one oracle (``CoreBatch``'s
    ``smap``), made in C (``unigait_spmv``) and kept for the last x: the batches of one oracle
    call (the values, Jacobians, vector-Jacobian products, Hessians) take the same x."""

    def __init__(self, S: ca.DM, c: np.ndarray):
        lib = library()
        if lib is None:
            raise RuntimeError("a spline map needs the compiled batch runner")
        if np.size(c) != S.size1():
            raise ValueError(f"a spline map of {S.size1()} rows with c of {np.size(c)}")
        self._lib, self.S, self.nZ, self.nx = lib, S, S.size1(), S.size2()
        self.c = np.ascontiguousarray(c, dtype=float).ravel()
        T = S.T  # its compressed columns are S's compressed rows
        self._csr = (np.asarray(T.colind(), dtype=np.int32), np.asarray(T.row(), dtype=np.int32),
                     np.asarray(T.nonzeros(), dtype=float))
        self._Z, self._x = np.empty(self.nZ), np.empty(self.nx)
        self._args = [a.ctypes.data for a in self._csr] + [self.c.ctypes.data, self._Z.ctypes.data]
        self._x_at, self._known = self._x.ctypes.data, False
        calls = calls_library()
        #: the same map in C (``calls.c``), for the batches' calls there; its arrays are this object's
        self.handle = None if calls is None else calls.unigait_smap_new(
            self.nZ, self.nx, *self._args, self._x_at, ctypes.cast(lib.unigait_spmv, ctypes.c_void_p).value)
        self._calls = calls

    def __del__(self):
        if getattr(self, "handle", None):
            self._calls.unigait_smap_free(self.handle)
            self.handle = None

    def at(self, x: int) -> int:
        """The address of Z for the nx numbers at address x (made again where they differ from
        the last ones' bytes)."""
        if self.handle:
            return self._calls.unigait_smap_at(self.handle, x)
        if not (self._known and _same_bytes(x, self._x_at, 8 * self.nx)):
            ptr, idx, val, c, Z = self._args
            self._lib.unigait_spmv(self.nZ, ptr, idx, val, x, c, Z)
            ctypes.memmove(self._x_at, x, 8 * self.nx)
            self._known = True
        return self._args[-1]


class CoreBatch(ca.Callback):
    """(Z (nZ,), W (nW,) where a job has multipliers, p (nP,) where ``nP``) -> one output per job
    (see the module).  p: the parameters the jobs' ``param_rows`` read, written into their P
    when they change (between solves: a call compares nP numbers).  ``smap`` (a ``SplineMap``
    of S (nZ, nx) and c (nZ,)): the first input is x (nx,) instead, and the batch makes
    Z = S x + c itself (``unigait_spmv``: the same bits as CasADi's product, which copied S's
    15 522 nonzeros into its work vector at every oracle call of the dynamic step: 19 us a
    product there).

    ``memo``: the batch keeps its last inputs and outputs, and a call with the same inputs, to
    the bit, copies its outputs instead of evaluating again.  An IPOPT iteration asks for the
    cores' values at one x in up to five oracle calls (the rows, the cost, the gradient, the
    Jacobian, the Hessian) and for their Jacobians in two (the Jacobian, then the Hessian)."""

    def __init__(self, name: str, jobs: list[Job], nZ: int, nW: int = 0, *, memo: bool = False, nP: int = 0,
                 smap: SplineMap | None = None):
        ca.Callback.__init__(self)
        lib = library()
        if lib is None or not all(runnable(j.fn) for j in jobs):
            raise RuntimeError(f"{name} needs the compiled lane functions and a C compiler")
        self._lib, self._jobs, self._nZ, self._nW, self._nP = lib, jobs, nZ, nW, nP
        self._nin = nZ  # the first input's size: Z's, or x's with a spline map
        self.smap = smap
        if smap is not None:
            if smap.nZ != nZ:
                raise ValueError(f"{name}: a spline map of {smap.nZ} rows for Z of {nZ}")
            self._nin = smap.nx
        if any(not 0 <= i < nP for j in jobs for i in j.param_rows.values()):
            raise ValueError(f"{name}: a job's param_rows index past p's {nP} entries")
        self._dlls = [ctypes.CDLL(str(j.fn.library)) for j in jobs]  # kept open while the plan lives
        fns, ints, longs = [], [], []
        for j, dll in zip(jobs, self._dlls):
            name_ = j.fn.name()
            fns.append(ctypes.cast(getattr(dll, name_), ctypes.c_void_p).value)
            sz = [ctypes.c_longlong() for _ in range(4)]
            getattr(dll, f"{name_}_work")(*[ctypes.byref(s) for s in sz])
            if sz[0].value > 8 or sz[1].value > 8:
                raise RuntimeError(f"{name_}: more than 8 argument pointers")
            nz, npar = j.fn.size1_in(0), j.P.shape[0]
            if j.fn.nnz_out(0) % j.lanes:
                raise RuntimeError(f"{name_}: {j.fn.nnz_out(0)} nonzeros for {j.lanes} lanes")
            out_nnz = j.fn.nnz_out(0) // j.lanes
            if j.sparsity.nnz() != out_nnz * j.N:
                raise RuntimeError(f"{name_}: its output sparsity has {j.sparsity.nnz()} nonzeros, not {out_nnz * j.N}")
            ints += [j.fn.n_in(), j.lanes, j.N, nz, npar, j.nw]
            longs += [j.z_off, j.w_off, out_nnz, sz[3].value, sz[2].value]
        for address in fns:  # the worker keeps their code warm in the caches (batch.c)
            lib.unigait_batch_warm_add(address)
        self._P = [np.ascontiguousarray(j.P, dtype=float).reshape(-1, order="F") for j in jobs]
        self._p_last = np.full(nP, np.nan)  # the parameters last written into the jobs' P
        order = np.argsort([-j.fn.nnz_out(0) for j in jobs], kind="stable").astype(np.int32)
        arrays = [np.array(fns, dtype=np.uintp), np.array(ints, dtype=np.int32), np.array(longs, dtype=np.int64),
                  np.array([p.ctypes.data for p in self._P], dtype=np.uintp), order]
        self._handle = lib.unigait_batch_plan_new(len(jobs), *[a.ctypes.data for a in arrays])
        if not self._handle:
            raise MemoryError(f"{name}: its plan does not fit in memory")
        self._outs = (ctypes.c_void_p * len(jobs))()
        self.threads: int | None = None  # None: ``threads()`` at each call; 1 or 2 to fix it (tests)
        self._spare: dict[int, np.ndarray] = {}  # outputs CasADi does not need, by index
        self._bytes = [8 * j.sparsity.nnz() for j in jobs]  # each output's size [bytes]
        self.memo = memo
        self._hits = 0  # calls answered from the memo (``hits``)
        if memo:  # the last inputs (Z or x, then W) and every output, with their addresses
            self._last_in = np.empty(self._nin + nW)
            self._last_out = [np.empty(b // 8) for b in self._bytes]
            self._last_in_at = self._last_in.ctypes.data
            self._last_out_at = [a.ctypes.data for a in self._last_out]
            self._known = False
        self._call, self._calls = None, calls_library()
        if self._calls is not None and (smap is None or smap.handle):
            self._call = self._c_call(lib)
        self.construct(name, {})

    def _c_call(self, lib) -> int | None:
        """The same call in C (``calls.c``): this object's arrays, kept alive here, and its plan."""
        jobs = self._jobs
        rows = [(j, row, i) for j, job in enumerate(jobs) for row, i in job.param_rows.items()]
        pr = np.array(rows, dtype=np.int32).reshape(-1, 3).T.copy()
        memo = self.memo
        keep = {"bytes": np.array(self._bytes, dtype=np.dtype(ctypes.c_long)), "pr": pr,
                "np": np.array([j.P.shape[0] for j in jobs], dtype=np.int32),
                "N": np.array([j.N for j in jobs], dtype=np.int32),
                "P": np.array([P.ctypes.data for P in self._P], dtype=np.uintp),
                "last_out": np.array(self._last_out_at if memo else [0] * len(jobs), dtype=np.uintp)}
        self._c_arrays = keep
        address = lambda f: ctypes.cast(f, ctypes.c_void_p).value  # noqa: E731
        call = self._calls.unigait_batch_call_new(
            self._handle, address(lib.unigait_batch_run), address(lib.unigait_batch_plan_set_P),
            self.smap.handle if self.smap is not None else None, len(jobs), keep["bytes"].ctypes.data, self._nin,
            self._nW, self._nP, len(rows), *[pr[k].ctypes.data for k in range(3)], keep["np"].ctypes.data,
            keep["N"].ctypes.data, keep["P"].ctypes.data, self._p_last.ctypes.data, int(memo),
            self._last_in_at if memo else None, keep["last_out"].ctypes.data)
        if not call:
            raise MemoryError("a core batch's call does not fit in memory")
        return call

    @property
    def hits(self) -> int:
        """Calls answered from the memo so far (tests, benchmarks)."""
        return int(self._calls.unigait_batch_call_hits(self._call)) if self._call else self._hits

    def __del__(self):
        if getattr(self, "_call", None):
            self._calls.unigait_batch_call_free(self._call)
            self._call = None
        if getattr(self, "_handle", None):
            self._lib.unigait_batch_plan_free(self._handle)
            self._handle = None

    def get_n_in(self) -> int:
        return 1 + bool(self._nW) + bool(self._nP)

    def get_n_out(self) -> int:
        return len(self._jobs)

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        sizes = [self._nin] + ([self._nW] if self._nW else []) + ([self._nP] if self._nP else [])
        return ca.Sparsity.dense(sizes[i], 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self._jobs[i].sparsity

    def has_eval_buffer(self) -> bool:
        return True

    def _parameters(self, arg) -> None:
        """Write the parameter input (the last) into the jobs' ``param_rows`` where it changed
        since the last call (and forget the memo, whose outputs were at the old values)."""
        at = buffer_address(arg[-1])
        if _same_bytes(at, self._p_last.ctypes.data, 8 * self._nP):  # (the NaN it starts with matches no parameter)
            return
        p = np.frombuffer(arg[-1], dtype=float, count=self._nP)
        for j, (job, P) in enumerate(zip(self._jobs, self._P)):
            if not job.param_rows:
                continue
            M = P.reshape(job.P.shape[0], job.N, order="F")  # a view of P
            for row, i in job.param_rows.items():
                M[row, :] = p[i]
            self._lib.unigait_batch_plan_set_P(self._handle, j, P.ctypes.data)  # the plan's copy
        self._p_last[:] = p
        if self.memo:
            self._known = False

    def eval_buffer(self, arg, res) -> int:
        if self._call:
            if self._calls.unigait_batch_call(self._call, arg, res, None, self.threads or threads()):
                raise MemoryError(f"{self.name()}: an output's buffer does not fit in memory")
            return 0
        if self._nP:
            self._parameters(arg)
        if self.memo:
            return self._eval_memo(arg, res)
        for i, r in enumerate(res):
            if r is None or r.nbytes < self._bytes[i]:  # an output CasADi does not need: no buffer
                if i not in self._spare:
                    self._spare[i] = np.empty(self._bytes[i] // 8)
                self._outs[i] = self._spare[i].ctypes.data
            else:
                self._outs[i] = buffer_address(r)
        Z = buffer_address(arg[0])
        W = buffer_address(arg[1]) if self._nW else None
        self._run(Z, W)
        return 0

    def _run(self, Z: int, W: int | None) -> None:
        """Every job at the inputs at addresses Z (or x, with a spline map) and W into the outputs
        ``self._outs`` points to."""
        if self.smap is not None:
            Z = self.smap.at(Z)
        self._lib.unigait_batch_run(self._handle, Z, W, ctypes.addressof(self._outs), self.threads or threads())

    def forget(self) -> None:
        """Drop the memo: the next call evaluates (tests)."""
        self._known = False
        if self._call:
            self._calls.unigait_batch_call_forget(self._call)

    def _eval_memo(self, arg, res) -> int:
        """eval_buffer with the memo: the outputs are evaluated into the memo's own buffers (or
        found there) and copied into CasADi's."""
        Z = buffer_address(arg[0])
        W = buffer_address(arg[1]) if self._nW else None
        nz, nw = 8 * self._nin, 8 * self._nW
        last = self._last_in_at
        if self._known and _same_bytes(Z, last, nz) and (W is None or _same_bytes(W, last + nz, nw)):
            self._hits += 1
        else:
            self._known = False  # until the outputs are in
            self._outs[:] = self._last_out_at
            self._run(Z, W)
            ctypes.memmove(last, Z, nz)
            if W is not None:
                ctypes.memmove(last + nz, W, nw)
            self._known = True
        for i, r in enumerate(res):
            if r is not None and r.nbytes >= self._bytes[i]:
                ctypes.memmove(buffer_address(r), self._last_out_at[i], self._bytes[i])
        return 0
