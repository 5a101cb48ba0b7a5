"""A nonlinear program whose every constraint row has a name, a time and a phase, so a solve, an
infeasible result and the printed problem can all say "zmp, ds_heel, t = 0.41 s, 3 mm outside"."""

from __future__ import annotations

import copy
import operator
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

#: Row masks of ``NLP.rows(..., view=True)`` kept per NLP (each with its oracle view and solvers)
VIEWS = 4


@dataclass
class Block:
    name: list[str]  # per row
    expr: ca.MX
    lb: np.ndarray
    ub: np.ndarray
    t: np.ndarray
    phase: list[str]
    unit: list[str]
    #: per row (k,): ``expr`` is written per reference second^k (``NLP``'s time scale s): a rate
    #: k = 1, an acceleration 2.  The row is expr / s^k, in real units like its bounds
    time_power: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    #: ``NLP.linear_parts``' answer, once asked: (A, c), or False where the rows are not linear
    linear: tuple | bool | None = field(default=None, repr=False, compare=False)

    def select(self, rows, *, linear: bool = True) -> Block:
        """The block of only ``rows`` (indices into this block's rows, in order).  linear: its
        ``linear`` part sliced from this one's where known (False: left to be asked, as for a
        view's rows, whose oracle is its parent's: 255 -> 101 us for 1158 of the dynamic
        step's joint velocity limits)."""
        idx = np.asarray(rows, dtype=np.int64)
        rows = idx.tolist()
        pick = _picker(rows)
        lin = (self.linear[0][rows, :], self.linear[1][idx]) if self.linear and linear else None
        return Block(pick(self.name), self.expr[rows], self.lb[idx], self.ub[idx], self.t[idx],
                     pick(self.phase), pick(self.unit), self.time_power[idx], lin)


def _picker(rows: list[int]):
    """seq -> [seq[r] for r in rows], by ``operator.itemgetter`` (a warm start's view selects
    some 1000 rows of a block's names, phases and units: with the rows' other fields, 471 -> 255
    us for 1158 of the dynamic step's joint velocity limits)."""
    if len(rows) == 1:
        return lambda seq: [seq[rows[0]]]
    get = operator.itemgetter(*rows) if rows else None
    return lambda seq: list(get(seq)) if get else []


class Rows:
    """Constraint rows of one instant, as symbolic (SX) expressions, before they are mapped over
    the nodes of a phase."""

    def __init__(self) -> None:
        self.exprs: list = []
        self.lb: list[np.ndarray] = []
        self.ub: list[np.ndarray] = []
        self.names: list[str] = []
        self.units: list[str] = []

    def add(self, name: str, expr, lb, ub, unit: str = "") -> None:
        expr = ca.vec(expr)
        k = expr.shape[0]
        self.exprs.append(expr)
        self.lb.append(np.broadcast_to(np.asarray(lb, dtype=float), (k,)))
        self.ub.append(np.broadcast_to(np.asarray(ub, dtype=float), (k,)))
        self.names += [name] * k
        self.units += [unit] * k

    def equal(self, name: str, expr, value=0.0, unit: str = "") -> None:
        self.add(name, expr, value, value, unit)

    def stacked(self):
        """(expr (k,), lb (k,), ub (k,))."""
        return ca.vertcat(*self.exprs), np.concatenate(self.lb), np.concatenate(self.ub)


class NLP:
    """Decision vector x, cost f, named constraint blocks lb <= g(x) <= ub.

    With a ``lifting`` (``unigait.problem.lifting``), block expressions and the cost may use the
    lifting's output symbols Y as well as x (``g_lifted``, ``f_lifted``); ``g`` and ``f`` are
    always expressions of x alone (the core functions substituted for Y, the parameters p by
    their values ``p_value``).

    Parameters p (MX symbol, ``p_names``): values the rows and the cost depend on that a solve
    may change without building the NLP again (``at``).  ``"time_scale"`` s [-]: the NLP's times
    are reference seconds, a real one being s of them (``unigait.problem.transcription``); a
    block whose expressions are written per reference second^k (``Block.time_power``) is the
    row expr / s^k, so every row and bound is in real units at any s (the NLP built at another
    speed, up to rounding), and ``violations`` reports real times."""

    def __init__(self, x: ca.MX, lifting=None, *, p: ca.MX | None = None, p_names: tuple[str, ...] = (),
                 p_value=None):
        self.x = x
        self.lifting = lifting
        self.p = (lifting.p if lifting is not None else ca.MX.sym("p", 0)) if p is None else p
        self.p_names = tuple(p_names)
        if len(self.p_names) != self.p.numel():
            raise ValueError(f"p has {self.p.numel()} entries and {len(self.p_names)} names")
        self.p_value = np.ones(self.p.numel()) if p_value is None else np.asarray(p_value, dtype=float).ravel()
        self._f = ca.MX(0)
        self.blocks: list[Block] = []
        self.dropped: list[dict] = []  # see drop_dependent_linear_equalities
        self.dropped_blocks: list[Block] = []  # the dropped rows themselves, one block per block they left
        #: what views of this NLP share (``at``, ``rows``): its oracles, its row subsets
        self.shared: dict = {}
        #: (NLP, keep (ng,)) where this NLP is ``NLP.rows(keep, view=True)`` of that one: its
        #: oracle is a view of that NLP's (``unigait.oracle.RowsView``)
        self.view_of: tuple[NLP, np.ndarray] | None = None

    @property
    def time_index(self) -> int | None:
        """The index of "time_scale" in p (None without one)."""
        return self.p_names.index("time_scale") if "time_scale" in self.p_names else None

    @property
    def time_scale(self) -> float:
        """s [-]: a reference second lasts s real seconds (1 without a "time_scale" parameter)."""
        return 1.0 if self.time_index is None else float(self.p_value[self.time_index])

    def at(self, p_value) -> NLP:
        """This NLP (the same rows, cost and caches: ``shared``) at the parameters p_value."""
        p_value = np.asarray(p_value, dtype=float).ravel()
        if p_value.shape != self.p_value.shape:
            raise ValueError(f"p_value has {p_value.size} entries; the NLP has {self.p_value.size} parameters "
                             f"({', '.join(self.p_names) or 'none'})")
        out = copy.copy(self)
        out.p_value = p_value
        return out

    def with_values(self, values: dict[str, float]) -> NLP:
        """This NLP (``at``: the same expressions and caches) with the equality rows named in
        ``values`` set to those values (in their unit), in copies of their blocks:
        this NLP's bounds do not change.  ValueError for a name no equality block has."""
        out = copy.copy(self)
        out.blocks = list(self.blocks)
        for name, value in values.items():
            hits = [i for i, b in enumerate(self.blocks) if b.name and b.name[0] == name and np.array_equal(b.lb, b.ub)]
            if not hits:
                raise ValueError(f"no equality rows named {name!r} in the NLP")
            for i in hits:
                b = self.blocks[i]
                v = np.broadcast_to(np.asarray(value, dtype=float), b.lb.shape).copy()
                out.blocks[i] = replace(b, lb=v, ub=v.copy())
        return out

    def add(self, name: str, expr, lb, ub, *, t, phase, unit: str = "", time_power: int = 0) -> None:
        """Constraint rows lb <= expr <= ub; expr is (k,) or (k, m) (flattened column-major), t and
        phase are per row or one for all.  time_power k (per row or one for all): expr is per
        reference second^k (rates: 1), the row expr / s^k with s the time scale; lb and ub are
        the row's, in real units (``Block.time_power``)."""
        expr = ca.vec(ca.MX(expr)) if not isinstance(expr, ca.MX) else ca.vec(expr)
        k = expr.shape[0]
        if k == 0:
            return
        lb = np.broadcast_to(np.asarray(lb, dtype=float), (k,)).copy()
        ub = np.broadcast_to(np.asarray(ub, dtype=float), (k,)).copy()
        t = np.broadcast_to(np.asarray(t, dtype=float), (k,)).copy()
        phase = [phase] * k if isinstance(phase, str) else list(phase)
        names = [name] * k if isinstance(name, str) else list(name)
        units = [unit] * k if isinstance(unit, str) else list(unit)
        power = np.broadcast_to(np.asarray(time_power, dtype=int), (k,)).copy()
        self.blocks.append(Block(names, expr, lb, ub, t, phase, units, power))

    def equal(self, name: str, expr, value=0.0, **kw) -> None:
        self.add(name, expr, value, value, **kw)

    @property
    def time_power(self) -> np.ndarray:
        """Every row's power of the time scale (ng,) (``Block.time_power``)."""
        return np.concatenate([b.time_power for b in self.blocks]) if self.blocks else np.zeros(0, dtype=int)

    def add_mapped(self, rows: Rows, values: ca.MX, times: np.ndarray, phase: str, time_power: int = 0) -> None:
        """Rows of one instant evaluated at len(times) nodes: values (k, N), one column per node
        (``time_power``: see ``add``)."""
        N = len(times)
        _, lb, ub = rows.stacked()
        self.add(rows.names * N, ca.vec(values), np.tile(lb, N), np.tile(ub, N),
                 t=np.repeat(times, len(lb)), phase=phase, unit=rows.units * N, time_power=time_power)

    def minimize(self, f) -> None:
        self._f = self._f + f

    @property
    def f_lifted(self) -> ca.MX:
        """The cost, scalar, of x and the lifting's symbols."""
        return self._f

    @property
    def g_lifted(self) -> ca.MX:
        """Every block's rows stacked (ng,), of x, the lifting's symbols and the parameters (a
        block with ``time_power`` divided by s^k)."""
        return ca.vertcat(*[self.row_expr(b) for b in self.blocks])

    def row_expr(self, b: Block) -> ca.MX:
        """Block b's rows in real units: b.expr / s^k (``Block.time_power``)."""
        if not b.time_power.any():
            return b.expr
        return b.expr * self.row_scale(b, self.p[self.time_index])

    def row_scale(self, b: Block, s) -> np.ndarray | ca.SX:
        """s^-k (k,) of block b's rows at the time scale s (a number or a symbol)."""
        if isinstance(s, (ca.SX, ca.MX)):
            return ca.power(ca.repmat(s, len(b.lb), 1), ca.DM(-b.time_power.astype(float)))
        return float(s) ** -b.time_power.astype(float)

    @property
    def f(self) -> ca.MX:
        """The cost as an expression of x."""
        return self._x_only([self._f])[0]

    @property
    def g(self) -> ca.MX:
        """The constraint rows (ng,) as an expression of x, in block order."""
        return self._x_only([self.g_lifted])[0]

    def rows_at(self, x: np.ndarray) -> np.ndarray:
        """The rows g (ng,) at x (nx,) and the parameters ``p_value``, by a Function of (x, p)
        built once for these rows (kept in ``shared``: views at other parameters use it too)."""
        def make() -> ca.Function:
            p = ca.MX.sym("p", self.p.numel())
            return ca.Function("rows_at", [self.x, p], [self._x_only([self.g_lifted], p)[0]])

        return np.array(self.per_rows(("rows_at",), make)(x, self.p_value)).ravel()

    def _x_only(self, exprs: list[ca.MX], p=None) -> list[ca.MX]:
        """exprs of (x, p, Y...) as expressions of x at the parameters p (default ``p_value``), or of
        x and p where p is an MX symbol of p's size."""
        p = self.p_value if p is None else p
        if self.lifting is not None:
            return self.lifting.substitute(self.x, exprs, p)
        if not self.p.numel():
            return exprs
        pv = p if isinstance(p, ca.MX) else ca.DM(np.asarray(p, dtype=float).reshape(-1, 1))
        return ca.Function("at_p", [self.x, self.p], list(exprs)).call([self.x, pv])

    @property
    def lbg(self) -> np.ndarray:
        return np.concatenate([b.lb for b in self.blocks])

    @property
    def ubg(self) -> np.ndarray:
        return np.concatenate([b.ub for b in self.blocks])

    def row_violation(self, g: np.ndarray) -> np.ndarray:
        """Each row's violation (ng,) >= 0 at the row values g (ng,) [the row's own unit]."""
        return np.maximum(self.lbg - g, 0) + np.maximum(g - self.ubg, 0)

    def violations(self, g: np.ndarray, limit: int | None = None) -> list[dict]:
        """Every row's violation (> 0) with its name, time and phase, worst first (times in real
        seconds: s times the reference ones); with ``limit``, only the ``limit`` worst (a solution
        breaks a few hundred rows by 1e-9: their records took 1.2 ms)."""
        s = self.time_scale
        lbg, ubg = self.lbg, self.ubg
        allv = np.maximum(lbg - g, 0) + np.maximum(g - ubg, 0)
        rows = np.nonzero(allv > 0)[0]
        rows = rows[np.argsort(-allv[rows], kind="stable")][:limit]
        starts = np.cumsum([0] + [len(b.lb) for b in self.blocks])
        out = []
        for r, bi in zip(rows, np.searchsorted(starts, rows, side="right") - 1):
            b, j = self.blocks[bi], int(r - starts[bi])
            out.append({"name": b.name[j], "t": float(s * b.t[j]), "phase": b.phase[j],
                        "value": float(g[r]), "lb": float(lbg[r]), "ub": float(ubg[r]),
                        "violation": float(allv[r]), "unit": b.unit[j]})
        return out

    def drop_dependent_linear_equalities(self, tol: float = 1e-9, consistency: float | None = 1e-7,
                                         first: tuple[str, ...] = ()) -> list[dict]:
        """Remove equality rows that are *linear* in x and exact linear combinations of earlier
        linear equality rows (with consistent right-hand sides): e.g. a fixed joint state repeating
        the lateral coordination at the same instant.  Dependent rows make every KKT matrix
        singular; since they are linear, dropping them changes the feasible set nowhere.  The
        blocks named in ``first`` are kept first, then later blocks before earlier ones (a gait's
        boundary rows, added after the path rows, stay).  A dependent row whose right-hand side
        disagrees with the others' by more than ``consistency`` (its own unit) stays: the problem
        is then infeasible, and IPOPT says so.  ``consistency`` None: every dependent row is
        dropped whatever the right-hand sides (bounds not known yet); ``dropped_violation`` then
        says at a solution whether they held.  Returns the dropped rows (name, t, phase), also
        kept in ``self.dropped`` (and the rows themselves in ``self.dropped_blocks``)."""
        cand = []  # (block index, row index, jacobian row (nx,), constant)
        eqs = {bi: np.nonzero((b.lb == b.ub) | (np.isnan(b.lb) & np.isnan(b.ub)))[0]  # NaN: a value set later
               for bi, b in enumerate(self.blocks)}
        lin = self.linear_parts([bi for bi, eq in eqs.items() if len(eq)])
        order = list(reversed(range(len(self.blocks))))  # the later (boundary) rows are kept first
        order.sort(key=lambda bi: self.blocks[bi].name[0] not in first)  # stable: ``first`` before
        for bi in order:
            if bi not in lin:
                continue
            Jv, c = np.array(lin[bi][0]), lin[bi][1]
            b = self.blocks[bi]
            for r in eqs[bi]:
                cand.append((bi, r, Jv[r], float(c[r]) - b.lb[r]))
        if not cand:
            return []
        A = np.array([c[2] for c in cand])
        rhs = np.array([c[3] for c in cand])
        scale = np.linalg.norm(A, axis=1)
        A, rhs = A / scale[:, None], rhs / scale
        # in order: row k depends on the independent rows before it iff its residual is tiny
        # (the basis grows in place: stacking a copy per row cost the start gait's build 0.05 s)
        keep, dep, space = [], [], np.zeros((min(len(A), A.shape[1]), A.shape[1]))
        for k in range(len(A)):
            basis = space[:len(keep)]
            v = A[k] - basis.T @ (basis @ A[k])
            v -= basis.T @ (basis @ v)  # once more, for orthogonality to rounding
            if np.linalg.norm(v) > tol:
                space[len(keep)] = v / np.linalg.norm(v)
                keep.append(k)
            else:
                dep.append(k)
        drop = dep
        if consistency is not None and dep:  # consistent right-hand side: a row that contradicts the others stays
            # one least-squares solve for every dependent row (a factorisation each cost 17 ms)
            lam = np.linalg.lstsq(A[keep].T, A[dep].T, rcond=None)[0]  # (len(keep), len(dep))
            drop = [k for k, mis in zip(dep, np.abs(rhs[dep] - rhs[keep] @ lam)) if mis <= consistency]
        by_block: dict[int, set[int]] = {}
        for k in drop:
            by_block.setdefault(cand[k][0], set()).add(cand[k][1])
        dropped = []
        for bi, rows in by_block.items():
            b = self.blocks[bi]
            dropped += [{"name": b.name[r], "t": float(b.t[r]), "phase": b.phase[r]} for r in sorted(rows)]
            self.dropped_blocks.append(b.select(sorted(rows)))
            kept = [r for r in range(len(b.lb)) if r not in rows]
            self.blocks[bi] = b.select(kept)
        self.blocks = [b for b in self.blocks if len(b.lb)]
        self.dropped += dropped
        return dropped

    def linear_parts(self, blocks: list[int] | None = None) -> dict[int, tuple[ca.DM, np.ndarray]]:
        """Block index -> (A (k, nx), c (k,)), the block's rows being A x + c, for each of
        ``blocks`` (default: all) whose rows are linear in x and use no lifted output.  Read off
        the blocks' MX expressions, where a product by a constant matrix differentiates to that
        matrix (the start gait's 63 such blocks in 0.1 s, against 0.35 s of SX differentiation),
        with the product's structural zeros (a B-spline outside its support) dropped: the
        sparsity an SX Jacobian has.  Kept on each block (``Block.linear``), so the oracle reuses
        what the build found."""
        todo = [bi for bi in (range(len(self.blocks)) if blocks is None else blocks) if self.blocks[bi].linear is None]
        if todo:
            lifted = self.lifting.symbols() if self.lifting is not None else []
            # one test against all the lifted symbols at once: a tenth of the time of one per symbol
            allY = ca.vertcat(*[ca.vec(y) for y in lifted]) if lifted else None
            x0 = ca.DM.zeros(self.x.shape[0])
            for bi in todo:
                b = self.blocks[bi]
                b.linear = False
                if allY is not None and ca.depends_on(b.expr, allY):
                    continue
                if self.p.numel() and ca.depends_on(b.expr, self.p):
                    continue
                J = ca.jacobian(b.expr, self.x)
                if ca.depends_on(J, self.x):
                    continue
                A, c = ca.Function("lin", [self.x], [J, b.expr])(x0)
                b.linear = (ca.sparsify(A), np.array(c).ravel())
        wanted = range(len(self.blocks)) if blocks is None else blocks
        return {bi: self.blocks[bi].linear for bi in wanted if self.blocks[bi].linear}

    def dropped_violation(self, x: np.ndarray) -> list[dict]:
        """The dropped rows (``drop_dependent_linear_equalities``) violated at x (nx,), worst
        first: name, t, phase, violation [their own unit]; empty where all hold (to 1e-6)."""
        if not self.dropped_blocks:
            return []
        g = np.array(ca.Function("dropped", [self.x], [ca.vertcat(*[b.expr for b in self.dropped_blocks])])(x)).ravel()
        sc = self.time_scale
        g = g * np.concatenate([self.row_scale(b, sc) for b in self.dropped_blocks])  # in real units
        lb, ub = (np.concatenate([getattr(b, k) for b in self.dropped_blocks]) for k in ("lb", "ub"))
        v = np.maximum(lb - g, g - ub)
        rows = [(b, r) for b in self.dropped_blocks for r in range(len(b.lb))]
        out = [{"name": b.name[r], "t": float(sc * b.t[r]), "phase": b.phase[r], "violation": float(v[i]),
                "unit": b.unit[r]} for i, (b, r) in enumerate(rows) if not v[i] <= 1e-6]
        return sorted(out, key=lambda w: -np.nan_to_num(w["violation"], nan=np.inf))  # NaN: bounds not set

    def rows(self, keep: np.ndarray, *, view: bool = False) -> NLP:
        """The same x, lifting, parameters and cost with only the rows where ``keep`` (ng,) is
        True, in the same order (the row mask of the result's rows inside this NLP's is
        ``keep``).  The same mask again gives the same expressions and shared caches (its oracle
        is built once: ``unigait.solve.oracle_of``) while this NLP's expressions stay the same;
        the bounds are this NLP's, as they are at the call.

        view: the rows' oracle is to be this NLP's, its rows selected (``view_of``;
        ``unigait.oracle.RowsView``), rather than one of their own: a mask of one solve (a warm
        start's rows near their bounds, ``unigait.solve``), for which building an oracle would
        take longer than the solve.  The last ``VIEWS`` such masks are kept."""
        keep = np.asarray(keep, dtype=bool)
        if keep.shape != (len(self.lbg),):
            raise ValueError(f"keep has {keep.size} entries; the NLP has {len(self.lbg)} rows")
        subsets = self.shared.setdefault("views" if view else "subsets", {})
        key = (tuple(id(b.expr) for b in self.blocks), keep.tobytes())
        hit = subsets.pop(key, None)
        if hit is None:  # per block: (its index, the rows kept or None for all, that selection)
            plan, i = [], 0
            for bi, b in enumerate(self.blocks):
                k = len(b.lb)
                rows = np.nonzero(keep[i:i + k])[0]
                i += k
                if len(rows) == k:
                    plan.append((bi, None, None))
                elif len(rows):
                    plan.append((bi, rows, b.select(rows, linear=not view)))
            hit = (plan, {}, [b.expr for b in self.blocks])  # the exprs kept alive: their ids stay theirs
        subsets[key] = hit  # the most recent last
        if view:
            while len(subsets) > VIEWS:
                subsets.pop(next(iter(subsets)))
        # the selections' expressions (the oracle's key) with this NLP's bounds as they are now
        blocks = [self.blocks[bi] if rows is None else
                  replace(sel, lb=self.blocks[bi].lb[rows], ub=self.blocks[bi].ub[rows]) for bi, rows, sel in hit[0]]
        out = NLP(self.x, lifting=self.lifting, p=self.p, p_names=self.p_names, p_value=self.p_value)
        out._f, out.dropped, out.dropped_blocks = self._f, list(self.dropped), list(self.dropped_blocks)
        out.blocks, out.shared = blocks, hit[1]
        if view:
            out.view_of = (self, keep.copy())  # (the caller's mask may change after the call)
        return out

    def per_rows(self, key: tuple, make):
        """``make()``, made once for this NLP's rows and kept in ``shared`` under ``key`` and the
        rows' expressions (kept alive with it, so that their ids stay theirs): NLPs that share
        their caches (``at``, ``rows``) and rows share it."""
        full = (*key, tuple(id(b.expr) for b in self.blocks))
        hit = self.shared.get(full)
        if hit is None:
            hit = self.shared[full] = (make(), [b.expr for b in self.blocks])
        return hit[0]

    @property
    def names(self) -> list[str]:
        """Every row's name (ng,), in order."""
        return [n for b in self.blocks for n in b.name]

    def describe(self) -> str:
        """Sizes and the constraint blocks: name, rows, equality or inequality."""
        lines = [f"variables {self.x.shape[0]}, constraints {sum(len(b.lb) for b in self.blocks)}"]
        names: dict[str, list[int]] = {}
        for b in self.blocks:
            for name, lo, hi in zip(b.name, b.lb, b.ub):
                c = names.setdefault(name, [0, 0])
                c[0 if lo == hi else 1] += 1
        for name, (eq, ineq) in names.items():
            lines.append(f"  {name:<28s} {eq:5d} equalities {ineq:5d} inequalities")
        return "\n".join(lines)
