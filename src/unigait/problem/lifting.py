"""Lifted evaluations of the per-node core functions.

Instead of inlining the rigid-body dynamics into every constraint row, a problem built with a
``Lifting`` registers each use of a core function (a node or motion function, one of a handful
per gait) as an *evaluation group*: the core's key, its inputs ``Z`` (nz, N) as MX expressions
that are affine in the decision vector x, its parameters ``P`` (np, N) (anchor foothold,
contact frame: constants; the time scale: a row of the NLP's parameter vector p, ``param_rows``),
and a fresh MX symbol ``Y`` (ny, N) standing for its outputs.  The rows and the
cost are then light functions G(x, Y), F(x, Y) without any dynamics in them, and the original NLP
is g(x) = G(x, Y(x)) with Y(x) = core(Z(x), P(p)) column by column.

``unigait.oracle`` uses the split to give IPOPT exact derivatives from compiled core derivatives
(``direct`` gives the substituted, x-only expressions for everything else).

Core functions take two inputs, ``z`` (nz,) and ``p`` (np,), and return one output ``y`` (ny,).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np


@dataclass
class Group:
    """Core ``key`` evaluated at N instants: inputs Z (nz, N), parameters P (np, N), outputs Y.
    ``param_rows`` {row of P: index into the NLP's parameters p}: rows that are p's entries in
    every column, not P's (which holds their values at the build)."""

    key: str
    Z: ca.MX
    P: np.ndarray
    Y: ca.MX  # symbol (ny, N)
    param_rows: dict[int, int] = field(default_factory=dict)

    def P_at(self, p) -> ca.DM | ca.MX:
        """P (np, N) with the ``param_rows`` taken from p (np_nlp,) (numbers: DM; symbols: MX)."""
        if not self.param_rows:
            return ca.DM(self.P)
        if not isinstance(p, ca.MX):
            P = np.array(self.P)
            for row, i in self.param_rows.items():
                P[row, :] = np.asarray(p, dtype=float).ravel()[i]
            return ca.DM(P)
        rows = [ca.repmat(p[self.param_rows[r]], 1, self.n) if r in self.param_rows else ca.DM(self.P[r:r + 1, :])
                for r in range(self.P.shape[0])]
        return ca.vertcat(*rows)

    @property
    def n(self) -> int:
        return int(self.Y.shape[1])


@dataclass
class Layout:
    """All evaluations stacked, core by core (in ``keys`` order), column-major per core.

    ``S`` (nZ, nx) and ``c`` (nZ,): Z_all = S x + c, with Z_all = [vec(Z_k) for k in keys];
    ``n`` [k]: evaluations of core k; ``z_offset`` / ``y_offset`` [k]: start of core k in
    Z_all / Y_all (Y_all = [vec(Y_k) for k in keys]); ``group_slices``: per group (in
    registration order) the indices (ny * N,) of its vec(Y) inside Y_all."""

    keys: list[str]
    n: dict[str, int]
    S: ca.DM
    c: np.ndarray
    z_offset: dict[str, int]
    y_offset: dict[str, int]
    group_slices: list[np.ndarray]
    nY: int


class Lifting:
    """Registry of core functions and their evaluation groups (see the module docstring)."""

    def __init__(self, p: ca.MX | None = None) -> None:
        """p: the NLP's parameter vector (MX symbol), which ``param_rows`` index."""
        self.p = ca.MX.sym("p", 0) if p is None else p
        self.cores: dict[str, ca.Function] = {}
        self.groups: list[Group] = []

    def lift(self, key: str, core: ca.Function, Z: ca.MX, P, param_rows: dict[int, int] | None = None) -> ca.MX:
        """Register core ``key`` at the columns of Z (nz, N) (affine in x) with parameters P
        (np, N) (or (np,) for all columns), of which ``param_rows`` {row: index into p} are the
        NLP's parameters (P holds their values at the build); returns the symbol Y (ny, N) of its
        outputs."""
        known = self.cores.setdefault(key, core)
        if known is not core:
            raise ValueError(f"two different core functions registered as {key!r}")
        N = int(Z.shape[1])
        P = np.asarray(P, dtype=float)
        if P.ndim == 1:
            P = np.repeat(P[:, None], N, axis=1)
        nz, npar, ny = core.size1_in(0), core.size1_in(1), core.size1_out(0)
        if Z.shape[0] != nz or P.shape != (npar, N):
            raise ValueError(f"{key}: Z {Z.shape}, P {P.shape}; expected ({nz}, N), ({npar}, {N})")
        if any(not 0 <= r < npar or not 0 <= i < self.p.numel() for r, i in (param_rows or {}).items()):
            raise ValueError(f"{key}: param_rows {param_rows} outside P's {npar} rows or p's {self.p.numel()}")
        Y = ca.MX.sym(f"Y{len(self.groups)}_{key}", ny, N)
        self.groups.append(Group(key, Z, P, Y, dict(param_rows or {})))
        return Y

    def symbols(self) -> list[ca.MX]:
        """The output symbols Y of every group, in registration order."""
        return [g.Y for g in self.groups]

    def direct(self, p) -> list[ca.MX]:
        """Each group's outputs as MX expressions of x (the core mapped over its columns) at the
        parameters p (numbers, or the symbol ``self.p``)."""
        return [self.cores[g.key].map(g.n)(g.Z, g.P_at(p)) for g in self.groups]

    def substitute(self, x: ca.MX, exprs: list[ca.MX], p) -> list[ca.MX]:
        """exprs of (x, p, Y...) rewritten as expressions of x alone at the parameters p (numbers),
        or of x and p (p: an MX symbol of p's size)."""
        fn = ca.Function("lifted", [x, self.p, *self.symbols()], list(exprs))
        pv = p if isinstance(p, ca.MX) else ca.DM(np.asarray(p, dtype=float).reshape(-1, 1))
        return fn.call([x, pv, *self.direct(p)])

    def keys(self) -> list[str]:
        """Core keys in first-registration order."""
        return list(dict.fromkeys(g.key for g in self.groups))

    def parameters(self, key: str) -> np.ndarray:
        """P_k (np, N_k): the parameters of every evaluation of core ``key``, groups in order (the
        ``param_rows`` at their values at the build)."""
        return np.hstack([g.P for g in self.groups if g.key == key])

    def param_rows(self, key: str) -> dict[int, int]:
        """The ``param_rows`` of core ``key`` (the same in each of its groups; ValueError if not)."""
        rows = {tuple(sorted(g.param_rows.items())) for g in self.groups if g.key == key}
        if len(rows) > 1:
            raise ValueError(f"{key}: its groups take different rows of P from the parameters")
        return dict(rows.pop()) if rows else {}

    def parameters_at(self, key: str, p) -> ca.DM | ca.MX:
        """P_k (np, N_k) with the ``param_rows`` from p (numbers: DM; the symbol ``self.p``: MX)."""
        parts = [g.P_at(p) for g in self.groups if g.key == key]
        return ca.horzcat(*parts)

    def layout(self, x: ca.MX) -> Layout:
        """Stack every evaluation (see ``Layout``) and extract the affine map Z_all = S x + c.
        Raises ValueError if some core input is not affine in x."""
        keys = self.keys()
        n = {k: sum(g.n for g in self.groups if g.key == k) for k in keys}
        z_off, y_off, zo, yo = {}, {}, 0, 0
        for k in keys:
            z_off[k], y_off[k] = zo, yo
            zo += self.cores[k].size1_in(0) * n[k]
            yo += self.cores[k].size1_out(0) * n[k]
        Zs = ca.vertcat(*[ca.vec(ca.horzcat(*[g.Z for g in self.groups if g.key == k])) for k in keys])
        J = ca.jacobian(Zs, x)
        if ca.depends_on(J, x):
            raise ValueError("a lifted core input is not affine in the decision vector")
        S, c = ca.Function("affine", [x], [J, Zs])(ca.DM.zeros(x.shape[0]))
        slices, cursor = [], dict(y_off)
        for g in self.groups:
            m = self.cores[g.key].size1_out(0) * g.n
            slices.append(np.arange(cursor[g.key], cursor[g.key] + m))
            cursor[g.key] += m
        return Layout(keys, n, ca.DM(S), np.array(c).ravel(), z_off, y_off, slices, yo)
