"""Lifted evaluations of the per-node core functions.

Instead of inlining the rigid-body dynamics into every constraint row, a problem built with a
``Lifting`` registers each use of a core function (a node or motion function, one of a handful
per gait) as an *evaluation group*: the core's key, its inputs ``Z`` (nz, N) as MX expressions
that are affine in the decision vector x, its constant parameters ``P`` (np, N) (anchor foothold,
contact frame), and a fresh MX symbol ``Y`` (ny, N) standing for its outputs.  The rows and the
cost are then light functions G(x, Y), F(x, Y) without any dynamics in them, and the original NLP
is g(x) = G(x, Y(x)) with Y(x) = core(Z(x), P) column by column.

``unigait.oracle`` uses the split to give IPOPT exact derivatives from compiled core derivatives
(``direct`` gives the substituted, x-only expressions for everything else).

Core functions take two inputs, ``z`` (nz,) and ``p`` (np,), and return one output ``y`` (ny,).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass
class Group:
    """Core ``key`` evaluated at N instants: inputs Z (nz, N), parameters P (np, N), outputs Y."""

    key: str
    Z: ca.MX
    P: np.ndarray
    Y: ca.MX  # symbol (ny, N)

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

    def __init__(self) -> None:
        self.cores: dict[str, ca.Function] = {}
        self.groups: list[Group] = []

    def lift(self, key: str, core: ca.Function, Z: ca.MX, P) -> ca.MX:
        """Register core ``key`` at the columns of Z (nz, N) (affine in x) with constant
        parameters P (np, N) (or (np,) for all columns); returns the symbol Y (ny, N) of its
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
        Y = ca.MX.sym(f"Y{len(self.groups)}_{key}", ny, N)
        self.groups.append(Group(key, Z, P, Y))
        return Y

    def symbols(self) -> list[ca.MX]:
        """The output symbols Y of every group, in registration order."""
        return [g.Y for g in self.groups]

    def direct(self) -> list[ca.MX]:
        """Each group's outputs as MX expressions of x (the core mapped over its columns)."""
        return [self.cores[g.key].map(g.n)(g.Z, ca.DM(g.P)) for g in self.groups]

    def substitute(self, x: ca.MX, exprs: list[ca.MX]) -> list[ca.MX]:
        """exprs of (x, Y...) rewritten as expressions of x alone."""
        if not self.groups:
            return list(exprs)
        fn = ca.Function("lifted", [x, *self.symbols()], list(exprs))
        return fn.call([x, *self.direct()])

    def keys(self) -> list[str]:
        """Core keys in first-registration order."""
        return list(dict.fromkeys(g.key for g in self.groups))

    def parameters(self, key: str) -> np.ndarray:
        """P_k (np, N_k): the parameters of every evaluation of core ``key``, groups in order."""
        return np.hstack([g.P for g in self.groups if g.key == key])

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
