"""Exact first and second derivatives of a lifted NLP (``unigait.problem.lifting``) from compiled
derivatives of its few core functions.

With Z = S x + c (every core evaluation's inputs stacked), Y = C(Z) (the cores, column by
column), g(x) = G(x, Y) and f(x) = F(x, Y) (light: no dynamics in them):

    J   = G_x + G_Y T,                       T = blockdiag(J_C(Z_e)) S   (dY/dx)
    H   = [I; T]^T  d2/d(x,Y)2 (s F + l.G)  [I; T]  +  S^T blockdiag(H_C(Z_e, mu_e)) S,
    mu  = d/dY (s F + l.G)                   (the multiplier of each core output).

T itself is never formed (it is about 5 times denser than blockdiag(J_C)): J = G_x + (G_Y J_C) S,
grad f = F_x + S^T (J_C^T F_Y) (each J_C^T F_Y a core's vector-Jacobian product), and H = H_xx + A + A^T + S^T (J_C^T H_YY J_C + H_C) S with
A = (H_xY J_C) S, so the light and the core curvature meet in Z before one product with S.

The cores' y, J_C = dy/dz, H_C = d2(mu.y)/dz2 and J_C^T w are SX functions compiled to C once
per robot (``unigait.codegen.cached_functions``; the derivatives lane-vectorised, several core
evaluations per call, ``unigait.vectorize``); the light derivatives come from CasADi on G and F; the
assembly is an MX graph of constant sparse matrices, so every sparsity is fixed when the oracle
is built.  Its two large products, S^T (J_C^T H_YY J_C + H_C) S and G_Y J_C S, are calls of
compiled kernels (``unigait.assembly``) where a C compiler exists: the dynamic preset's Hessian
11.2 -> 6.8 ms.  ``Oracle.nlpsol_input`` and ``Oracle.nlpsol_options`` hand the same NLP (same x, g
rows and order, f) to ``ca.nlpsol``.
"""

from __future__ import annotations

import functools
import inspect
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from unigait.buffered import Buffered
from unigait.codegen import cached_functions
from unigait.problem.nlp import NLP


@dataclass
class CoreDerivatives:
    """One core function and its derivatives, compiled or in CasADi's VM.

    y: (z (nz,), p (np,)) -> y (ny,), one column per call.  The others take ``lanes`` columns
    per call (``unigait.vectorize``: Z (nz, lanes), P (np, lanes), ... -> the blocks of each column
    side by side; use ``over``):
    jac: (z, p) -> dy/dz (ny, nz);  hess: (z, p, mu (ny,)) -> d2(mu . y)/dz2 (nz, nz), symmetric
    (both triangles);  vjp: (z, p, w (ny,)) -> d(w . y)/dz (nz,)."""

    y: ca.Function
    jac: ca.Function
    hess: ca.Function
    vjp: ca.Function
    lanes: int = 1

    def over(self, which: str, N: int, *args) -> ca.MX:
        """Derivative ``which`` at N columns of args (each (rows, N)): (rows_out, cols_out * N),
        the columns' blocks side by side.  The last column is repeated up to a whole number of
        calls; the copies' blocks are dropped."""
        fn, L = getattr(self, which), self.lanes
        calls = -(-N // L)
        pad = calls * L - N
        if pad:
            args = [ca.horzcat(a, ca.repmat(a[:, N - 1], 1, pad)) for a in args]
        out = fn.map(calls)(*args)
        return out[:, : out.shape[1] // (calls * L) * N] if pad else out


#: Derivatives evaluated ``vectorize.LANES`` columns per call (the value is small enough that
#: its instructions stay in the cache: 4 lanes gained nothing on it)
LANE_KINDS = ("jac", "hess", "vjp")


def _derivative_builders(core: ca.Function) -> dict:
    """name -> builder of the core's value, Jacobian, Hessian and vector-Jacobian product
    functions (SX, common subexpressions merged: a node core's sin and cos of each angle once
    instead of up to 377 times, its Hessian 161k -> 145k instructions)."""
    name = core.name()
    z = ca.SX.sym("z", core.size1_in(0))
    p = ca.SX.sym("p", core.size1_in(1))
    mu = ca.SX.sym("mu", core.size1_out(0))
    y = core(z, p)

    def value():
        return ca.Function(f"{name}_y", [z, p], [ca.cse(y)], ["z", "p"], ["y"])

    def jacobian():
        return ca.Function(f"{name}_jac", [z, p], [ca.cse(ca.jacobian(y, z))], ["z", "p"], ["jac"])

    def hessian():
        # the Jacobian of the gradient, not ca.hessian (symmetric colouring): a node core's Hessian
        # is then 161k instructions instead of 205k and runs in 56 us instead of 92 us (kid13, -Og)
        H = ca.jacobian(ca.gradient(ca.dot(mu, y), z), z)
        return ca.Function(f"{name}_hess", [z, p, mu], [ca.tril2symm(ca.cse(ca.tril(H)))], ["z", "p", "mu"], ["hess"])

    def vjp():
        # what the gradient of the cost needs (J^T w), a quarter of the Jacobian's instructions
        return ca.Function(f"{name}_vjp", [z, p, mu], [ca.cse(ca.gradient(ca.dot(mu, y), z))], ["z", "p", "w"], ["vjp"])

    return {"y": value, "jac": jacobian, "hess": hessian, "vjp": vjp}


def core_derivatives(cores: list[ca.Function], *, compiled: bool = True) -> list[CoreDerivatives]:
    """The value, Jacobian, Hessian and vector-Jacobian functions of each core; compiled (and
    cached, keyed by the serialised core; the missing ones compiled side by side; the
    derivatives lane-vectorised, ``unigait.vectorize``) unless ``compiled`` is False (CasADi's
    VM, one column per call: the same numbers, slower)."""
    from unigait.vectorize import LANES

    if not compiled:
        return [CoreDerivatives(**{k: b() for k, b in _derivative_builders(core).items()}) for core in cores]
    # the problems of one robot share their cores (a walk's three: ``NodeFunctions``): each core's
    # compiled derivatives are loaded once per process, not serialised, hashed and opened again
    # for every oracle (the stop gait's set-up 0.05 s less)
    todo = [core for core in dict.fromkeys(cores) if core not in _LOADED]
    if todo:
        builders = [_derivative_builders(core) for core in todo]
        # the cached libraries are keyed by the core and by how its derivatives are built
        how = inspect.getsource(_derivative_builders).encode()
        ids = [core.serialize().encode() + how for core in todo]  # once per core (~7 ms each)
        specs = [(f"{core.name()}_{k}" + (f"_x{LANES}" if k in LANE_KINDS else ""), i + k.encode(), b,
                  LANES if k in LANE_KINDS else 0)
                 for core, i, bs in zip(todo, ids, builders) for k, b in bs.items()]
        fns = iter(cached_functions(specs))
        for core, bs in zip(todo, builders):
            _LOADED[core] = CoreDerivatives(**{k: next(fns) for k in bs}, lanes=LANES)
    return [_LOADED[core] for core in cores]


#: core Function -> its compiled CoreDerivatives, while the core lives (``core_derivatives``)
_LOADED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


@dataclass
class OracleTimes:
    """Set-up wall times [s] of the oracle's parts."""

    cores: float = 0.0
    light: float = 0.0
    assembly: float = 0.0


class JacobianOnDemand(ca.Callback):
    """jac_g: (x (nx,), p (0,)) -> (g (ng,), dg/dx (ng, nx)), evaluating the rows g only where the
    caller asks for them.  IPOPT asks for the Jacobian alone (CasADi hands jac_g no buffer for g),
    and CasADi's virtual machine runs every node of a Function whatever its caller keeps: the
    dynamic preset's rows are 27 054 of the 41 900 light instructions a Jacobian ran before.
    ``both``: (x, p) -> (g, jac), or a callable that makes it; ``jac_only``: (x, p) -> jac, both
    through the same nodes (the same bits); evaluated in place through CasADi's FunctionBuffer."""

    def __init__(self, both: ca.Function | Callable[[], ca.Function], jac_only: ca.Function):
        ca.Callback.__init__(self)
        # the Jacobian's buffer now; the rows' Function and buffer where a caller first asks for
        # the rows (IPOPT never does: a view's rows' MX Function, 0.3 ms, and a buffer less)
        self._both, self._jac_only = both, jac_only
        self._ng = jac_only.size1_out(0)
        self._run_both, self._run_jac = None, jac_only.buffer()
        self._spare: np.ndarray | None = None  # the Jacobian where a caller asks for g alone
        self.construct("jac_g", {})

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 2

    def get_name_in(self, i: int) -> str:
        return ("x", "p")[i]

    def get_name_out(self, i: int) -> str:
        return ("g", "jac")[i]

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return self._jac_only.sparsity_in(i)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._ng, 1) if i == 0 else self._jac_only.sparsity_out(0)

    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(self, arg, res) -> int:
        if res[0] is None:
            buf, run = self._run_jac
            if res[1] is None:
                return 0
            buf.set_res(0, res[1])
        else:
            if self._run_both is None:
                self._both = made(self._both)  # (the FunctionBuffer keeps it)
                self._run_both = self._both.buffer()
            buf, run = self._run_both
            if res[1] is None:
                if self._spare is None:
                    self._spare = np.empty(self._jac_only.nnz_out(0))
                res = [res[0], memoryview(self._spare)]
            buf.set_res(0, res[0])
            buf.set_res(1, res[1])
        buf.set_arg(0, arg[0])
        if arg[1] is not None:  # p is empty: CasADi passes no buffer
            buf.set_arg(1, arg[1])
        run()
        return 0


def on_demand(both: ca.Function | Callable[[], ca.Function], jac_only: ca.Function) -> ca.Function:
    """``JacobianOnDemand`` of the two, where CasADi has FunctionBuffer (the casadi wheels
    unigait is tested with); else ``both`` (made where it is a callable)."""
    return JacobianOnDemand(both, jac_only) if hasattr(jac_only, "buffer") else made(both)


def made(fn: ca.Function | Callable[[], ca.Function]) -> ca.Function:
    """fn, or what the callable fn makes."""
    return fn if isinstance(fn, ca.Function) else fn()


class LaggedHessian(ca.Callback):
    """hess_lag: (x, p, lam_f, lam_g) -> the Lagrangian's Hessian, evaluated by ``hess`` at every
    ``every``-th call since ``restart`` and the last one's values returned in between (a lagged
    Hessian: IPOPT's steps in between from a Hessian up to every - 1 iterates old; its gradient,
    rows and Jacobian stay exact, so its convergence test and optimum are the NLP's own).
    Evaluated in place through CasADi's FunctionBuffer, one per ``hess`` (kept with it and shared
    by its lagged Hessians: one solve at a time calls them).

    rows (indices into hess's lam_g): the Hessian of those rows of hess's alone, the others'
    multipliers zero (a ``RowsView``'s): lam_g has their entries, scattered into hess's before an
    evaluation; the same bits as an MX Function of the scatter, without building one and its
    buffer for each view (0.7 ms of a warm re-plan's set-up)."""

    def __init__(self, hess: ca.Function, every: int, *, rows: np.ndarray | None = None):
        ca.Callback.__init__(self)
        if every < 1:
            raise ValueError(f"LaggedHessian: every is {every}; it must be at least 1")
        self._hess, self.every = hess, int(every)
        run = getattr(hess, "_lagged_buffer", None)
        if run is None:
            run = hess._lagged_buffer = hess.buffer()
        self._run = run
        self._last = np.empty(hess.nnz_out(0))
        self._rows = None if rows is None else np.asarray(rows, dtype=np.int64)
        if self._rows is not None:
            n = hess.nnz_in(3)
            if self._rows.size and not (0 <= self._rows.min() and self._rows.max() < n):
                raise ValueError(f"LaggedHessian: a row index outside hess's {n} rows")
            self._lam_all = np.zeros(n)
        self.calls = self.evaluations = 0
        self.construct("hess_lag", {})

    def restart(self) -> None:
        """The next call evaluates (a new solve)."""
        self.calls = 0

    def get_n_in(self) -> int:
        return 4

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return self._hess.name_in(i)

    def get_name_out(self, i: int) -> str:
        return "hess"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        if i == 3 and self._rows is not None:
            return ca.Sparsity.dense(self._rows.size, 1)
        return self._hess.sparsity_in(i)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self._hess.sparsity_out(0)

    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(self, arg, res) -> int:
        if self.calls % self.every == 0:
            buf, run = self._run
            for i, a in enumerate(arg):
                if i == 3 and self._rows is not None:
                    if a is not None:  # (no rows: nothing to scatter)
                        self._lam_all[self._rows] = np.frombuffer(a, dtype=float, count=self._rows.size)
                    a = memoryview(self._lam_all)
                if a is not None:  # (p is empty: CasADi passes no buffer)
                    buf.set_arg(i, a)
            buf.set_res(0, memoryview(self._last))
            run()
            self.evaluations += 1
        self.calls += 1
        if res[0] is not None:
            np.frombuffer(res[0], dtype=float)[:] = self._last
        return 0


class Oracle:
    """Functions for ``ca.nlpsol(..., "ipopt", ...)`` of a lifted NLP (see the module docstring).

    ``assembly``: the Hessian's S^T K S and the Jacobian's G_Y J_C S by ``unigait.assembly``'s
    compiled kernels (default: where a C compiler exists) rather than CasADi's sparse products
    (the same sparsities and values).  ``batch`` (with ``assembly``): the core derivatives of a
    Hessian or Jacobian evaluation shared by two threads (``unigait.assembly.batch``; default:
    where every core is compiled) rather than CasADi's maps, to the same bits.

    Attributes (MX Functions, all of x (nx,) and the NLP's parameters p (np,), ``NLP.p``):
      grad_f: (x, p) -> (f (1,), grad f (nx,));  jac_g: (x, p) -> (g (ng,), dg/dx (ng, nx));
      hess_lag: (x, p, lam_f (1,), lam_g (ng,)) -> upper triangle of the Lagrangian's Hessian (nx, nx).
    """

    def __init__(self, nlp: NLP, *, compiled: bool = True, assembly: bool | None = None, batch: bool | None = None):
        if nlp.lifting is None or not nlp.lifting.groups:
            raise ValueError("the oracle needs a lifted NLP (CyclicProblem(..., lifted=True))")
        if assembly is None:
            from unigait.assembly import available

            assembly = available()
        self.nlp, self.times, self.assembly, self.batch = nlp, OracleTimes(), assembly, batch
        #: IPOPT solvers of this oracle's NLP by their options (``unigait.solve.make_solver``)
        self.solvers: dict[tuple, ca.Function] = {}
        self._rows_call: Buffered | None = None  # ``rows`` and ``rows_of``'s core values, on first use
        self._values_call: Buffered | None = None
        lift = nlp.lifting
        t0 = time.perf_counter()
        keys = lift.keys()
        self.cores = dict(zip(keys, core_derivatives([lift.cores[k] for k in keys], compiled=compiled)))
        t1 = time.perf_counter()
        self.layout = lift.layout(nlp.x)
        self._light()
        t2 = time.perf_counter()
        self._assemble()
        t3 = time.perf_counter()
        self.times = OracleTimes(t1 - t0, t2 - t1, t3 - t2)

    # ---------------------------------------------------------------- light part
    def _light(self) -> None:
        """SX functions of (x, Y_all): the rows and cost, their first derivatives, and the
        Hessian of the light Lagrangian with the multipliers mu of the core outputs."""
        nlp, lay = self.nlp, self.layout
        nx, nY = nlp.x.shape[0], lay.nY
        light = self._light_function(nlp, [nlp.g_lifted, nlp.f_lifted])
        x, Y, p = ca.SX.sym("x", nx), ca.SX.sym("Y", nY), ca.SX.sym("p", nlp.p.numel())
        g, f = light(x, Y, p)
        ng = g.shape[0]
        self.ng = ng
        # the values alone, the rows and the cost apart: IPOPT asks for them in two calls, and
        # each call evaluates only its own (the cost alone is a tenth of the dynamic preset's
        # light instructions); the same SX nodes, so the same bits as one Function of both
        self.light_g = ca.Function("light_g", [x, Y, p], [g])
        self.light_f = ca.Function("light_f", [x, Y, p], [f])
        w = ca.vertcat(x, Y)
        J = self._light_jacobian(g, w, nx, nY, p)
        # the rows' Jacobian without the rows (``light_g``), which IPOPT does not ask jac_g for
        # (``JacobianOnDemand``)
        self.light_first = ca.Function("light_first", [x, Y, p], [J[:, :nx], J[:, nx:]])
        # the cost and its gradient alone, for grad_f (through the cores' vector-Jacobian products)
        self.light_cost = ca.Function("light_cost", [x, Y, p], [f, ca.gradient(f, x), ca.gradient(f, Y)])
        sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", ng)
        # the Lagrangian's gradient from J (already built) and its Jacobian: the start gait's set-up
        # 0.24 -> 0.19 s against ca.hessian; the same values up to rounding.  Only the rows whose
        # Jacobian is not constant have curvature (the start gait's 15 of 18 873, the cost aside):
        # J^T lam differentiated for them alone, 0.38 -> 0.03 s with the same Hessian to the bit
        gw = ca.gradient(f, w)
        curved = np.array(ca.which_depends(J.nz[:], w, 1, True), bool) if J.nnz() else np.zeros(0, bool)
        rows = np.unique(np.asarray(J.sparsity().row())[curved]).tolist()
        H = ca.jacobian(ca.mtimes(J[rows, :].T, lam[rows]) + sigma * gw, w)
        mu = ca.mtimes(J[:, nx:].T, lam) + sigma * gw[nx:]  # d/dY of the light Lagrangian, every row
        self.light_second = ca.Function(
            "light_second", [x, Y, p, sigma, lam], [H[:nx, :nx], H[:nx, nx:], H[nx:, nx:], mu])

    def _light_function(self, nlp: NLP, outs: list[ca.MX]) -> ca.Function:
        """outs (of nlp's x, p and its lifting's symbols) as an SX Function of (x, Y_all, p), Y_all
        the stacked core outputs of this oracle's layout (nlp's lifting is this oracle's)."""
        lay = self.layout
        Yall = ca.MX.sym("Y", lay.nY)
        args = [ca.reshape(Yall[ca.DM(sl.tolist())], g.Y.shape[0], g.Y.shape[1])
                for sl, g in zip(lay.group_slices, nlp.lifting.groups)]
        inner = ca.Function("lifted_rows", [nlp.x, nlp.p, *nlp.lifting.symbols()], outs)
        return ca.Function("light", [nlp.x, Yall, nlp.p], inner.call([nlp.x, nlp.p, *args])).expand()

    def _light_jacobian(self, g: ca.SX, w: ca.SX, nx: int, nY: int, p: ca.SX) -> ca.SX:
        """d g / d(x, Y) (ng, nx + nY) of the light rows g.  Blocks of rows that are linear in x
        alone (joint angle and rate limits, the wrench grid: the start gait's 15 156 of 18 873
        rows) have a constant Jacobian, read off their MX expressions (``NLP.linear_parts``; rows
        per reference second times s^-k, ``NLP.row_scale``, of the parameters p); only the others
        are differentiated here, in one SX Jacobian (the start gait's light rows 0.52 -> 0.16 s;
        before, one Jacobian in (x, Y) split was a quarter less than two)."""
        nlp = self.nlp
        lin = {bi: A for bi, (A, _) in nlp.linear_parts().items()}
        sizes = [len(b.lb) for b in nlp.blocks]
        edges = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        other = [r for bi in range(len(sizes)) if bi not in lin for r in range(edges[bi], edges[bi + 1])]
        Jo = ca.jacobian(g[other], w) if other else ca.SX(0, w.shape[0])
        pieces, k = [], 0
        for bi, n in enumerate(sizes):
            if bi in lin:
                A = ca.SX(lin[bi])  # of the block's expressions: the rows are those / s^k (NLP.row_expr)
                b = nlp.blocks[bi]
                if b.time_power.any():
                    A = ca.mtimes(ca.diag(nlp.row_scale(b, p[nlp.time_index])), A)
                pieces.append(ca.horzcat(A, ca.SX(n, nY)))
            else:
                pieces.append(Jo[k: k + n, :])
                k += n
        return ca.vertcat(*pieces)

    # ---------------------------------------------------------------- assembly
    def _cores_at(self, Z: ca.MX, per_key):
        """Per core key, its (Z_k (nz, N_k), P_k (np, N_k)) views of Z_all (P_k of the
        parameters ``self.p``), passed to per_key."""
        lay, lift = self.layout, self.nlp.lifting
        out = []
        for k in lay.keys:
            core, N = lift.cores[k], lay.n[k]
            nz = core.size1_in(0)
            Zk = ca.reshape(Z[lay.z_offset[k]: lay.z_offset[k] + nz * N], nz, N)
            out.append(per_key(k, Zk, lift.parameters_at(k, self.p), N))
        return out

    def _assemble(self) -> None:
        lay = self.layout
        nx = self.nlp.x.shape[0]
        x, p = ca.MX.sym("x", nx), ca.MX.sym("p", self.nlp.p.numel())
        self.p = p
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.ng)
        S = ca.DM(lay.S)
        Z = ca.mtimes(S, x) + ca.DM(lay.c)

        Yk = self._cores_at(Z, lambda k, Zk, Pk, N: self.cores[k].y.map(N)(Zk, Pk))  # (ny_k, N_k)
        Jk = self._cores_at(Z, lambda k, Zk, Pk, N: self.cores[k].over("jac", N, Zk, Pk))  # (ny_k, nz_k N_k)
        nz = [self.nlp.lifting.cores[k].size1_in(0) for k in lay.keys]
        threaded = self.assembly and self.batch is not False and self._batchable()
        self._batches = []
        if threaded:  # the same blocks, the maps' calls shared by two threads (unigait.assembly.batch)
            # kept by x: asked for again at the same x in one iteration (``CoreBatch``'s memo), so
            # that the Hessian's batch evaluates the cores' Hessians alone
            from unigait.assembly.batch import SplineMap

            self._smap = SplineMap(lay.S, lay.c)  # Z for all the batches (the last x's kept)
            Yk = self._batch("core_values", x, [("y", M) for M in Yk], memo=True)
            Jk = self._batch("core_jacobians", x, [("jac", J) for J in Jk], memo=True)
        Y = ca.vertcat(*[ca.vec(M) for M in Yk])
        self._values = ca.Function("core_values", [x, p], [Y])  # (``rows_of``)

        @functools.cache
        def JC():  # (nY, nZ) block-diagonal, for CasADi's products (the kernels take Jk as they are)
            return ca.diagcat(*[b for J, n in zip(Jk, nz) for b in ca.horzsplit(J, n)])

        # dY/dx = JC S is never formed: every product goes through the (block-diagonal) JC first
        # and the spline map S last, which is fewer flops than through JC S (about 5x denser)
        Gx, GY = self.light_first(x, Y, p)
        self.g, self.f = self.light_g(x, Y, p), self.light_f(x, Y, p)
        g = self.g
        self.x = x
        # grad f = F_x + S^T (J_C^T F_Y), the J_C^T F_Y of each core by its vector-Jacobian
        # product: the dynamic preset's gradient 2.2 -> 0.6 ms against forming J_C
        fc, fx, fY = self.light_cost(x, Y, p)

        def vjp_part(k, Zk, Pk, N):
            ny = self.nlp.lifting.cores[k].size1_out(0)
            wk = ca.reshape(fY[lay.y_offset[k]: lay.y_offset[k] + ny * N], ny, N)
            return self.cores[k].over("vjp", N, Zk, Pk, wk)  # (nz_k, N_k)

        gk = self._cores_at(Z, vjp_part)
        if threaded:
            gk = self._batch("core_vjps", x, [("vjp", M) for M in gk], fY)
        gZ = ca.vertcat(*[ca.vec(M) for M in gk])
        self.grad_f = ca.Function("grad_f", [x, p], [fc, fx + ca.mtimes(S.T, gZ)], ["x", "p"], ["f", "grad"])
        Hxx, HxY, HYY, mu = self.light_second(x, Y, p, lam_f, lam_g)
        blocks = ev = None
        if self.assembly:  # unigait.assembly's compiled kernels for the products through the cores
            from unigait.assembly import Block, Evaluations, HessianAssembly, JacobianAssembly, used_rows

            blocks = [Block(lay.n[k], n, self.nlp.lifting.cores[k].size1_out(0), J.sparsity(), None,
                            lay.z_offset[k], lay.y_offset[k]) for k, n, J in zip(lay.keys, nz, Jk)]
            ev = Evaluations(blocks, S, used_rows(lay.nY, GY.sparsity().T, HYY.sparsity()))
        if blocks and GY.nnz():
            self._jac_kernel = JacobianAssembly(blocks, Gx.sparsity(), GY.sparsity(), S, nx, ev)  # kept alive here
            self._jac_args = (*Jk, Gx, GY)  # (a view's kernel of its rows: ``RowsView``)
            jac = self._jac_kernel(*self._jac_args)
        else:
            jac = Gx + ca.mtimes(ca.mtimes(GY, JC()), S)
        both = ca.Function("jac_g", [x, p], [g, jac], ["x", "p"], ["g", "jac"])
        #: (x, p) -> (g, jac) and (x, p) -> jac, the MX Functions behind ``jac_g`` (``RowsView``)
        self.jac_functions = (both, ca.Function("jac_g_jac", [x, p], [jac]))
        self.jac_g = on_demand(*self.jac_functions)
        # a Python callback lives only as long as a Python reference to it: the Function's own
        # (``Oracle(nlp).jac_g(x, p)``), the oracle's, and the solver's (``unigait.solve``)
        self.jac_g.kernel = (getattr(self, "_jac_kernel", None), *self._batches)

        def hess_over(k, Zk, Pk, N):
            ny = self.nlp.lifting.cores[k].size1_out(0)
            mk = ca.reshape(mu[lay.y_offset[k]: lay.y_offset[k] + ny * N], ny, N)
            return self.cores[k].over("hess", N, Zk, Pk, mk)  # (nz_k, nz_k N_k)

        HCk = self._cores_at(Z, hess_over)
        if threaded:  # the Hessians alone: the Jacobians at this x are jac_g's, kept by the memo
            HCk = self._batch("core_hessians", x, [("hess", H) for H in HCk], mu)
        # the light part's own curvature in x (none in the gaits so far: their rows reach x
        # through the cores only)
        Hx = Hxx
        if HxY.nnz():
            A = ca.mtimes(ca.mtimes(HxY, JC()), S)
            Hx = Hx + A + A.T
        if blocks:  # S^T (J_C^T H_YY J_C + H_C) S
            blocks = [replace(b, hess=Hc.sparsity()) for b, Hc in zip(blocks, HCk)]
            self._hess_kernel = HessianAssembly(blocks, HYY.sparsity(), S, nx, ev)
            H = self._hess_kernel(*Jk, *HCk, HYY)
            H = H + ca.triu(Hx) if Hx.nnz() else H
        else:
            HC = ca.diagcat(*[b for Hc, n in zip(HCk, nz) for b in ca.horzsplit(Hc, n)])  # (nZ, nZ)
            K = ca.mtimes(JC().T, ca.mtimes(HYY, JC())) + HC  # (nZ, nZ): the light and core curvature in Z
            H = ca.triu(Hx + ca.mtimes(S.T, ca.mtimes(K, S)))
        self.hess_lag = ca.Function("hess_lag", [x, p, lam_f, lam_g], [H],
                                    ["x", "p", "lam_f", "lam_g"], ["hess"])
        self.hess_lag.kernel = (getattr(self, "_hess_kernel", None), *self._batches)

    def _batchable(self) -> bool:
        """True where every core's value and derivative functions are compiled and the batch
        runner is too (``unigait.assembly.batch``)."""
        from unigait.assembly.batch import runnable

        return all(runnable(getattr(self.cores[k], kind)) for k in self.layout.keys
                   for kind in ("y", "jac", "hess", "vjp"))

    def _batch(self, name: str, x: ca.MX, outs: list[tuple[str, ca.MX]], W: ca.MX | None = None, *,
               memo: bool = False) -> list[ca.MX]:
        """The core derivatives ``outs`` ((kind, the map's MX) in the order of the layout's keys,
        per kind) as the outputs of one ``CoreBatch`` of (x, W), which makes Z = S x + c itself
        (its ``smap``): the same sparsities and values."""
        from unigait.assembly.batch import CoreBatch, Job

        lay, lift = self.layout, self.nlp.lifting
        keys = list(lay.keys) * (len(outs) // len(lay.keys))
        jobs = []
        for k, (kind, M) in zip(keys, outs):
            cd = self.cores[k]
            ny = lift.cores[k].size1_out(0)
            w = kind in ("hess", "vjp")
            jobs.append(Job(getattr(cd, kind), cd.lanes if kind in LANE_KINDS else 1, lay.n[k], int(lay.z_offset[k]),
                            np.asarray(lift.parameters(k), dtype=float).reshape(-1, lay.n[k]), M.sparsity(),
                            ny if w else 0, int(lay.y_offset[k]) if w else 0, lift.param_rows(k)))
        nP = self.p.numel() if any(j.param_rows for j in jobs) else 0
        fn = CoreBatch(name, jobs, lay.S.size1(), 0 if W is None else W.shape[0], memo=memo, nP=nP,
                       smap=self._smap)
        self._batches.append(fn)  # kept alive here (a Python callback)
        out = fn(*[x] + ([] if W is None else [W]) + ([self.p] if nP else []))
        return list(out) if isinstance(out, (list, tuple)) else [out]

    def rows(self, x: np.ndarray, p) -> np.ndarray:
        """The rows g (ng,) at x (nx,) and the parameters p, through the compiled cores."""
        if self._rows_call is None:
            self._rows_call = Buffered(self.rows_function())
        return self._rows_call(x, p)[0].ravel().copy()

    def rows_of(self, nlp: NLP, x: np.ndarray, p) -> np.ndarray:
        """The rows (ng_nlp,) of ``nlp``, an NLP with this oracle's lifting (the screened solve's
        whole NLP), at x and p: the cores' values through this oracle's compiled cores, the rows
        by an SX Function of (x, Y, p) made once for nlp's rows (``NLP.per_rows``): the
        dynamic step's whole rows 3.6 -> 0.5 ms against ``NLP.rows_at``; both called in place
        (``unigait.buffered``: 477 -> 195 us at a new x, the conversions of Y and the rows to
        and from DM left out)."""
        if nlp.lifting is not self.nlp.lifting:
            raise ValueError("rows_of: the NLP has another lifting than the oracle's")
        rows = nlp.per_rows(("light_rows",), lambda: Buffered(self._light_function(nlp, [nlp.g_lifted])))
        if self._values_call is None:
            self._values_call = Buffered(self._values)
        return rows(x, self._values_call(x, p)[0], p)[0].ravel().copy()

    # ---------------------------------------------------------------- nlpsol
    def nlpsol_input(self) -> dict:
        """The NLP for ``ca.nlpsol``: x, p, f and g through the compiled cores (no expand)."""
        return {"x": self.x, "p": self.p, "f": self.f, "g": self.g}

    def nlpsol_options(self, hessian_every: int = 1) -> dict:
        """The derivative options of ``ca.nlpsol``.  CasADi's own gradient of the Lagrangian
        ("nlp_grad", for multipliers after the solve) cannot differentiate compiled cores: it is
        not built; f, g and the multipliers come from IPOPT.  hessian_every > 1: the Hessian a
        ``LaggedHessian`` (evaluated at every that many calls)."""
        hess = self.hess_lag if hessian_every == 1 else LaggedHessian(self.hess_lag, hessian_every)
        return {"grad_f": self.grad_f, "jac_g": self.jac_g, "hess_lag": hess,
                "no_nlp_grad": True, "calc_lam_p": False, "calc_lam_x": False, "calc_f": False,
                "calc_g": False}

    def rows_function(self) -> ca.Function:
        """(x, p) -> the rows g (ng,), through the compiled cores (made once)."""
        fn = self.__dict__.get("_rows")
        if fn is None:
            fn = self._rows = ca.Function("rows", [self.x, self.p], [self.g])
        return fn


class RowsView:
    """The oracle of the rows ``keep`` (ng,) of ``parent``'s NLP (``NLP.rows(keep, view=True)``):
    ``parent``'s functions, their rows selected and the others' multipliers zero, built in about
    2 to 4 ms where an ``Oracle`` of the rows' own takes 0.2 s.  Its Jacobian is the parent's
    kernel's of these rows alone (``JacobianAssembly.of_rows``, where the parent has one); its
    rows and Hessian evaluate all of the parent's (the others' multipliers zero).  A view of a
    view is one of the first parent.  The same attributes and methods as an ``Oracle`` for
    ``unigait.solve``."""

    def __init__(self, parent: Oracle | RowsView, keep: np.ndarray):
        idx = np.flatnonzero(np.asarray(keep, dtype=bool))
        if isinstance(parent, RowsView):  # a view of a view: the same rows of the first parent
            idx, parent = parent.rows_kept[idx], parent.parent
        self.parent, self.rows_kept = parent, idx
        self.solvers: dict[tuple, ca.Function] = {}
        x, p = self.x, self.p = parent.x, parent.p
        sel = ca.DM(idx.tolist())
        self.g, self.f = parent.g[sel], parent.f
        kernel = getattr(parent, "_jac_kernel", None)
        if kernel is not None:  # the Jacobian kernel of these rows alone, on the parent's inputs
            # (the dynamic re-plan's view keeps 472 of its parent's 3395 rows: IPOPT's Jacobian
            # 0.96 -> 0.71 ms per call, the view's set-up 0.7 ms longer, the re-plan in all 86.2
            # -> 77.5 ms; the same bits)
            keep = np.zeros(parent.ng, dtype=bool)
            keep[idx] = True
            self._jac_kernel = kernel.of_rows(keep)
            J = self._jac_kernel(*parent._jac_args)
        else:  # one row slice of the parent's Jacobian (1.5 ms to build), the rows apart
            J = parent.jac_functions[1](x, p)[sel, :]
        rows = parent.rows_function()
        self.jac_g = on_demand(lambda: ca.Function("jac_g", [x, p], [rows(x, p)[sel], J], ["x", "p"], ["g", "jac"]),
                               ca.Function("jac_g_jac", [x, p], [J]))
        self.jac_g.kernel = (getattr(self, "_jac_kernel", None),)
        self.ng = idx.size

    @functools.cached_property
    def hess_lag(self) -> ca.Function:
        """(x, p, lam_f, lam_g (ng,)) -> the parent's Hessian with the other rows' multipliers
        zero (made where asked: a lagged Hessian scatters them itself, ``nlpsol_options``)."""
        parent, x, p = self.parent, self.x, self.p
        lam_f, lam = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.ng)
        lam_all = ca.MX(parent.ng, 1)
        lam_all[ca.DM(self.rows_kept.tolist())] = lam
        return ca.Function("hess_lag", [x, p, lam_f, lam], [parent.hess_lag(x, p, lam_f, lam_all)],
                           ["x", "p", "lam_f", "lam_g"], ["hess"])

    def rows(self, x: np.ndarray, p) -> np.ndarray:
        """The rows (ng,) at x (nx,) and the parameters p."""
        return self.parent.rows(x, p)[self.rows_kept]

    rows_function = Oracle.rows_function  # (a view of this view needs it)

    def rows_of(self, nlp: NLP, x: np.ndarray, p) -> np.ndarray:
        """``Oracle.rows_of`` by the parent's."""
        return self.parent.rows_of(nlp, x, p)

    def nlpsol_input(self) -> dict:
        return {"x": self.x, "p": self.p, "f": self.f, "g": self.g}

    def nlpsol_options(self, hessian_every: int = 1) -> dict:
        """``Oracle.nlpsol_options`` with this view's Jacobian and Hessian (a lagged one over the
        parent's, scattering these rows' multipliers)."""
        hess = (self.hess_lag if hessian_every == 1 else
                LaggedHessian(self.parent.hess_lag, hessian_every, rows=self.rows_kept))
        return {**self.parent.nlpsol_options(), "jac_g": self.jac_g, "hess_lag": hess}
