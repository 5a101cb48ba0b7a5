"""Piecewise quartic trajectories (paper eq. 17) and the linear maps an optimiser needs.

On section ``k`` (``t_k <= t <= t_{k+1}``, length ``h_k = t_{k+1} - t_k``) every channel is

    q(t) = sum_{j=0..4} c_kj tau^j,      tau = (t - t_k) / h_k  in [0, 1].

The coefficients of all sections are stacked as ``C[5*k + j, d] = c_kj`` of channel ``d``; ``C``
has shape ``(n_coeffs, n_dims)`` with ``n_coeffs = 5 * n_sections``.  Coefficients carry the
unit of ``q`` (e.g. rad); time is in seconds and derivatives are in real time (unit of q / s^r).

Everything a trajectory optimiser needs is a *linear* map of ``C``: values at chosen times
(:meth:`QuarticSpline.basis`, :meth:`QuarticSpline.sampler`), continuity equalities
(:meth:`QuarticSpline.continuity_matrix`) or a basis of the continuous splines
(:meth:`QuarticSpline.nullspace`).  The maps are numpy matrices; :meth:`QuarticSpline.evaluate`
and :class:`Sampler` apply them to numpy arrays or to casadi ``SX``/``MX``/``DM`` alike.

At an interior knot the value belongs to the *right* section by default (``side="right"``);
``side="left"`` takes the limit from the left.  Both agree up to the chosen continuity order.
"""

from __future__ import annotations

import functools
from math import factorial
from typing import Any, Literal, Sequence

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

# scipy (linalg, sparse) is imported in the functions that use it: at the top it would add about
# 0.5 s to importing any module that needs a spline, as unigait.walk does.  The B-spline values
# are computed here (``bspline_values``), not by scipy.interpolate, whose import (with
# scipy.optimize) took 0.11-0.19 s of every new process's first plan.

__all__ = ["QuarticSpline", "Sampler", "gauss_legendre"]

DEGREE = 4
_NC = DEGREE + 1  # coefficients per section and channel
#: Times this far outside [t_0, t_N] (relative to the span) count as the end knot, not an error.
_RANGE_RTOL = 1e-12
Side = Literal["left", "right"]


def _falling(j: int, r: int) -> float:
    """j (j-1) ... (j-r+1): coefficient of tau^(j-r) in d^r/dtau^r tau^j (0 if r > j)."""
    return factorial(j) / factorial(j - r) if r <= j else 0.0


def _check_knots(knots: Sequence[float] | np.ndarray) -> np.ndarray:
    k = np.asarray(knots, dtype=float)
    if k.ndim != 1 or k.size < 2:
        raise ValueError(f"knots must be a 1-D sequence of at least 2 times, got shape {k.shape}")
    if not np.all(np.isfinite(k)):
        raise ValueError("knots must be finite")
    if np.any(np.diff(k) <= 0.0):
        i = int(np.flatnonzero(np.diff(k) <= 0.0)[0])
        raise ValueError(f"knots must be strictly increasing; knots[{i}]={k[i]!r} >= knots[{i + 1}]={k[i + 1]!r}")
    return k


def _check_derivative(derivative: int) -> int:
    if int(derivative) != derivative or not 0 <= derivative <= DEGREE:
        raise ValueError(f"derivative must be an integer in 0..{DEGREE}, got {derivative!r}")
    return int(derivative)


def _is_casadi(x: Any) -> bool:
    return isinstance(x, (ca.SX, ca.MX, ca.DM))



def bspline_values(x: ArrayLike, t: ArrayLike, k: int) -> np.ndarray:
    """The B-splines of degree ``k`` on the knots ``t`` (nt,) at the times ``x`` (m,), each in
    ``[t[k], t[nt - k - 1]]``: the dense design matrix (m, nt - k - 1), row i holding the k + 1
    splines that can be nonzero at x[i].

    Cox-de Boor's recurrence in the order of scipy's ``BSpline.design_matrix`` (``_deBoor_D``:
    the same operations on the same numbers, with scipy 1.17 the same bits; tests/test_spline.py
    compares them), for each x on its interval ``t[l] <= x < t[l + 1]`` (the last one closed)."""
    x, t = np.asarray(x, dtype=float), np.asarray(t, dtype=float)
    n = len(t) - k - 1
    if n < k + 1 or np.any(np.diff(t) < 0):
        raise ValueError(f"knots: {len(t)} of them, sorted, at least 2 k + 2 = {2 * k + 2} needed")
    if not t[k] < t[n]:
        raise ValueError(f"knots: t[k] = {t[k]} and t[nt - k - 1] = {t[n]} span no interval")
    if np.any(x < t[k]) or np.any(x > t[n]):
        raise ValueError(f"times outside the knots' span [{t[k]}, {t[n]}]")
    ell = np.minimum(np.searchsorted(t, x, side="right") - 1, n - 1)
    while np.any(t[ell] == t[ell + 1]):  # x == t[n] with t[n - 1] == t[n]: the last proper interval
        ell = np.where(t[ell] == t[ell + 1], ell - 1, ell)
    h = np.zeros((len(x), k + 1))
    h[:, 0] = 1.0
    for j in range(1, k + 1):
        hh = h[:, :j].copy()
        h[:, 0] = 0.0
        for m in range(1, j + 1):
            xb, xa = t[ell + m], t[ell + m - j]
            same = xb == xa
            with np.errstate(divide="ignore", invalid="ignore"):
                w = hh[:, m - 1] / (xb - xa)
            h[:, m - 1] = np.where(same, h[:, m - 1], h[:, m - 1] + w * (xb - x))
            h[:, m] = np.where(same, 0.0, w * (x - xa))
    D = np.zeros((len(x), n))
    D[np.arange(len(x))[:, None], ell[:, None] - k + np.arange(k + 1)[None, :]] = h
    return D


class QuarticSpline:
    """A chain of quartic polynomials over knots ``t_0 < t_1 < ... < t_N``, ``n_dims`` channels.

    Parameters
    ----------
    knots : sequence of float, shape (N+1,)
        Section boundaries [s], strictly increasing, at least 2.
    n_dims : int
        Number of channels (e.g. joints) sharing the knots.
    continuity : int
        Order of continuity at interior knots: 0 = C0 (position), 1 = C1, 2 = C2 (position,
        velocity and acceleration continuous; default), 3 = C3.

    Attributes
    ----------
    knots : np.ndarray, shape (N+1,)
    n_sections : int
        N.
    n_dims, continuity : int
    n_coeffs : int
        ``5 * n_sections``, rows of a coefficient matrix ``C`` (per channel).
    """

    def __init__(self, knots: Sequence[float], n_dims: int = 1, continuity: int = 2) -> None:
        self.knots: np.ndarray = _check_knots(knots).copy()  # own copy: made read-only below
        if int(n_dims) != n_dims or n_dims < 1:
            raise ValueError(f"n_dims must be a positive integer, got {n_dims!r}")
        if int(continuity) != continuity or not 0 <= continuity <= 3:
            raise ValueError(f"continuity must be an integer in 0..3, got {continuity!r}")
        self.knots.setflags(write=False)
        self.n_dims: int = int(n_dims)
        self.continuity: int = int(continuity)
        self.n_sections: int = self.knots.size - 1
        self.n_coeffs: int = _NC * self.n_sections
        self._h = np.diff(self.knots)
        self._nullspace: np.ndarray | None = None
        self._local: np.ndarray | None = None

    def __repr__(self) -> str:
        return (f"QuarticSpline(knots={self.knots.tolist()!r}, n_dims={self.n_dims}, "
                f"continuity={self.continuity})")

    @property
    def duration(self) -> float:
        """``t_N - t_0`` [s]."""
        return float(self.knots[-1] - self.knots[0])

    # ------------------------------------------------------------------ sections and bases
    def section_of(self, t: ArrayLike, side: Side = "right") -> np.ndarray:
        """Section index of each time.

        Parameters
        ----------
        t : array_like, shape (m,) or scalar
            Times [s] in ``[t_0, t_N]`` (up to ``1e-12 * duration``).
        side : {"right", "left"}
            Which section owns an interior knot: ``"right"`` maps ``t in [t_k, t_{k+1})`` to
            ``k``; ``"left"`` maps ``t in (t_k, t_{k+1}]`` to ``k``.  ``t_N`` is always in
            section ``N-1`` and ``t_0`` in section 0.

        Returns
        -------
        np.ndarray of int, shape (m,)

        Raises
        ------
        ValueError
            If a time is not finite or lies outside ``[t_0, t_N]``.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.ndim != 1:
            raise ValueError(f"t must be a scalar or 1-D array of times, got shape {t.shape}")
        if side not in ("left", "right"):
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        t0, tn = self.knots[0], self.knots[-1]
        tol = _RANGE_RTOL * (tn - t0)
        bad = ~np.isfinite(t) | (t < t0 - tol) | (t > tn + tol)
        if np.any(bad):
            raise ValueError(f"t must lie in [{t0!r}, {tn!r}] s; got t={t[bad][0]!r}")
        k = np.searchsorted(self.knots, t, side=side) - 1
        return np.clip(k, 0, self.n_sections - 1)

    def basis(self, t: ArrayLike, derivative: int = 0, side: Side = "right") -> np.ndarray:
        """Dense matrix mapping coefficients to the ``derivative``-th time derivative at ``t``.

        Parameters
        ----------
        t : array_like, shape (m,) or scalar
            Times [s], see :meth:`section_of` (also for ``side``).
        derivative : int
            Order r in 0..4 of the real-time derivative.

        Returns
        -------
        np.ndarray, shape (m, n_coeffs)
            ``B`` with ``d^r q/dt^r (t) = B @ C`` [unit of q / s^r]; at most ``5 - r`` nonzeros a row.
        """
        r = _check_derivative(derivative)
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = self.section_of(t, side)
        h = self._h[k]
        tau = (t - self.knots[k]) / h
        j = np.arange(r, _NC)
        fall = np.array([_falling(int(jj), r) for jj in j])
        vals = fall[None, :] * tau[:, None] ** (j - r)[None, :] / h[:, None] ** r
        B = np.zeros((t.size, self.n_coeffs))
        B[np.arange(t.size)[:, None], _NC * k[:, None] + j[None, :]] = vals
        return B

    def sampler(self, t: ArrayLike, derivatives: Sequence[int] = (0, 1, 2),
                side: Side = "right") -> Sampler:
        """Precompute the maps from coefficients to derivatives at fixed times, see :class:`Sampler`."""
        return Sampler(self, t, derivatives, side)

    # ------------------------------------------------------------------ continuity
    def continuity_matrix(self) -> np.ndarray:
        """Continuity equalities at the interior knots.

        Returns
        -------
        np.ndarray, shape ((continuity+1)*(N-1), n_coeffs)
            ``A`` with ``A @ C == 0`` iff derivatives 0..continuity are continuous at every
            interior knot.  Row ``(i-1)*(continuity+1) + r`` is the jump (left minus right limit)
            of the r-th real-time derivative at knot ``t_i`` [unit of q / s^r].
        """
        n_ord = self.continuity + 1
        A = np.zeros((n_ord * (self.n_sections - 1), self.n_coeffs))
        for i in range(1, self.n_sections):
            hl, hr = self._h[i - 1], self._h[i]
            for r in range(n_ord):
                row = (i - 1) * n_ord + r
                for j in range(r, _NC):  # left section at tau = 1
                    A[row, _NC * (i - 1) + j] = _falling(j, r) / hl ** r
                A[row, _NC * i + r] = -factorial(r) / hr ** r  # right section at tau = 0
        return A

    def nullspace(self) -> np.ndarray:
        """Orthonormal basis ``Z`` of the continuous splines (cached).

        Returns
        -------
        np.ndarray, shape (n_coeffs, n_free)
            ``n_free = 5*N - (continuity+1)*(N-1)``; every ``C = Z @ W`` (``W`` of shape
            ``(n_free, n_dims)``) satisfies the continuity equalities, and every continuous ``C``
            is of that form.  Note ``Z`` is dense: each column touches many sections.
        """
        if self._nullspace is None:
            A = self.continuity_matrix()
            if A.shape[0] == 0:
                Z = np.eye(self.n_coeffs)
            else:
                import scipy.linalg

                # Row scaling does not change the null space but equalises 1/h^r magnitudes.
                A = A / np.linalg.norm(A, axis=1, keepdims=True)
                Z = scipy.linalg.null_space(A)
            Z.setflags(write=False)
            self._nullspace = Z
        return self._nullspace

    @property
    def n_free(self) -> int:
        """Free parameters per channel of a spline with the chosen continuity:
        ``5 + (4 - continuity) (N - 1)``."""
        return _NC + (DEGREE - self.continuity) * (self.n_sections - 1)

    def local_basis(self) -> np.ndarray:
        """A banded basis ``L`` of the continuous splines: the B-splines of degree 4 whose interior
        knots have multiplicity ``4 - continuity`` (cached).

        Returns
        -------
        np.ndarray, shape (n_coeffs, n_free)
            ``C = L @ P`` (``P`` of shape ``(n_free, n_dims)``, the B-spline control values, in the
            unit of q) is continuous for every ``P``, and every continuous ``C`` is of that form.
            Each section depends on 5 consecutive control values, so an optimiser over ``P``
            keeps the problem's per-section sparsity (unlike :meth:`nullspace`), and since the
            B-splines are non-negative and sum to one, ``q`` lies in the range of those 5 values
            (the convex-hull property).
        """
        if self._local is None:
            t = self._extended_knots()
            # each section's power coefficients from 5 interior samples of the B-splines: exact
            # (a quartic through 5 points), the Vandermonde of these tau is well conditioned
            tau = (np.arange(_NC) + 0.5) / _NC
            V_inv = np.linalg.inv(tau[:, None] ** np.arange(_NC)[None, :])
            L = np.zeros((self.n_coeffs, self.n_free))
            # every section's samples in one call (row by row the same operations as one call per
            # section: the same bits, in a fifth of the time)
            D = bspline_values((self.knots[:-1, None] + tau[None, :] * self._h[:, None]).ravel(), t, DEGREE)
            for k in range(self.n_sections):
                L[_NC * k: _NC * (k + 1)] = V_inv @ D[_NC * k: _NC * (k + 1)]
            L[np.abs(L) < 1e-13] = 0.0
            L.setflags(write=False)
            self._local = L
        return self._local

    def share_basis(self, other: "QuarticSpline") -> bool:
        """Take ``other``'s :meth:`local_basis` where this spline's knots are ``other``'s stretched
        by one factor (the same sections and continuity): each section's basis in its
        normalised time is then the same, up to rounding.  Returns whether it did."""
        if self.n_sections != other.n_sections or self.continuity != other.continuity:
            return False
        k = self.duration / other.duration
        if not same_times(self.knots - self.knots[0], k * (other.knots - other.knots[0]), 1e-12 * self.duration):
            return False
        self._local = other.local_basis()
        return True

    def _extended_knots(self) -> np.ndarray:
        mult = DEGREE - self.continuity
        return np.concatenate([[self.knots[0]] * _NC, np.repeat(self.knots[1:-1], mult), [self.knots[-1]] * _NC])

    def greville(self) -> np.ndarray:
        """The Greville times (n_free,) [s] of the control values of :meth:`local_basis`: where
        each B-spline weighs most on average (the mean of its 4 inner knots), t_0 and t_N at the
        ends."""
        t = self._extended_knots()
        return np.array([t[i + 1:i + 1 + DEGREE].mean() for i in range(self.n_free)])

    def control_values(self, coeffs: ArrayLike) -> np.ndarray:
        """Inverse of :meth:`local_basis`: ``P`` (n_free, n_dims) with ``local_basis() @ P`` equal
        to the continuous ``coeffs`` (n_coeffs, n_dims) (least squares if they are not)."""
        C = np.asarray(coeffs, dtype=float)
        return np.linalg.lstsq(self.local_basis(), C.reshape(self.n_coeffs, -1), rcond=None)[0]

    # ------------------------------------------------------------------ evaluation and fitting
    def _check_coeffs(self, coeffs: Any) -> Any:
        if _is_casadi(coeffs):
            shape = coeffs.shape
        else:
            coeffs = np.asarray(coeffs, dtype=float)
            if coeffs.ndim == 1 and self.n_dims == 1:
                coeffs = coeffs[:, None]
            shape = coeffs.shape
        if tuple(shape) != (self.n_coeffs, self.n_dims):
            raise ValueError(f"coeffs must have shape (n_coeffs, n_dims) = "
                             f"({self.n_coeffs}, {self.n_dims}), got {tuple(shape)}")
        return coeffs

    def evaluate(self, coeffs: Any, t: ArrayLike, derivative: int = 0, side: Side = "right") -> Any:
        """``derivative``-th real-time derivative at times ``t``.

        Parameters
        ----------
        coeffs : np.ndarray or casadi SX/MX/DM, shape (n_coeffs, n_dims)
            (A 1-D numpy array is accepted when ``n_dims == 1``.)
        t, derivative, side
            As in :meth:`basis`.

        Returns
        -------
        Same kind as ``coeffs``, shape (m, n_dims) [unit of q / s^r].
        """
        return _apply(self.basis(t, derivative, side), self._check_coeffs(coeffs))

    def fit(self, t: ArrayLike, values: ArrayLike, *, dvalues: ArrayLike | None = None,
            velocity_weight: float = 1.0) -> np.ndarray:
        """Least-squares coefficients of a continuous spline through samples (initial guesses).

        Minimises ``||q(t) - values||^2 + velocity_weight^2 * ||dq/dt(t) - dvalues||^2`` over
        ``C = Z @ W`` so the continuity holds exactly.  Underdetermined fits return the
        minimum-norm coefficients.

        Parameters
        ----------
        t : array_like, shape (m,)
            Sample times [s] in ``[t_0, t_N]``.
        values : array_like, shape (m, n_dims) (or (m,) when ``n_dims == 1``)
            Samples of q.
        dvalues : array_like, shape (m, n_dims), optional
            Samples of dq/dt at the same times [unit of q / s].
        velocity_weight : float
            Weight [s] of the velocity residuals relative to the position residuals.

        Returns
        -------
        np.ndarray, shape (n_coeffs, n_dims)
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))

        def samples(v: ArrayLike, name: str) -> np.ndarray:
            v = np.asarray(v, dtype=float)
            if v.ndim == 1 and self.n_dims == 1:
                v = v[:, None]
            if v.shape != (t.size, self.n_dims):
                raise ValueError(f"{name} must have shape (len(t), n_dims) = ({t.size}, {self.n_dims}), "
                                 f"got {v.shape}")
            return v

        Z = self.nullspace()
        M, rhs = [self.basis(t, 0) @ Z], [samples(values, "values")]
        if dvalues is not None:
            M.append(velocity_weight * (self.basis(t, 1) @ Z))
            rhs.append(velocity_weight * samples(dvalues, "dvalues"))
        W = np.linalg.lstsq(np.vstack(M), np.vstack(rhs), rcond=None)[0]
        return Z @ W

    # ------------------------------------------------------------------ serialisation
    def to_dict(self, coeffs: Any) -> dict[str, Any]:
        """JSON-serialisable description (plain lists and numbers) of this spline with ``coeffs``.

        ``coeffs`` must be numeric (numpy or casadi DM), shape (n_coeffs, n_dims).  Floats are
        stored as Python floats, which ``json`` round-trips exactly.
        """
        if isinstance(coeffs, (ca.SX, ca.MX)):
            raise TypeError("coeffs must be numeric (numpy or casadi DM) to serialise, got a symbolic "
                            f"{type(coeffs).__name__}")
        C = np.asarray(self._check_coeffs(coeffs), dtype=float)
        return {"type": "QuarticSpline", "version": 1, "knots": self.knots.tolist(),
                "n_dims": self.n_dims, "continuity": self.continuity, "coeffs": C.tolist()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> tuple[QuarticSpline, np.ndarray]:
        """Inverse of :meth:`to_dict`: ``(spline, coeffs)`` with coeffs of shape (n_coeffs, n_dims)."""
        if d.get("type") != "QuarticSpline":
            raise ValueError(f"d['type'] must be 'QuarticSpline', got {d.get('type')!r}")
        spline = cls(d["knots"], n_dims=d["n_dims"], continuity=d["continuity"])
        C = spline._check_coeffs(np.array(d["coeffs"], dtype=float))
        return spline, C


def _apply(B: np.ndarray, coeffs: Any) -> Any:
    """``B @ coeffs`` for numpy or casadi ``coeffs``; casadi sees B as a sparse constant."""
    if _is_casadi(coeffs):
        import scipy.sparse

        return ca.DM(scipy.sparse.csc_matrix(B)) @ coeffs
    return B @ coeffs


class Sampler:
    """Linear maps from coefficients to derivatives at fixed times, built once.

    Attributes
    ----------
    spline : QuarticSpline
    t : np.ndarray, shape (m,)
        Sample times [s].
    B : dict[int, np.ndarray]
        ``B[r]`` of shape (m, n_coeffs) maps ``C`` to the r-th derivative, for each requested r.
    """

    def __init__(self, spline: QuarticSpline, t: ArrayLike, derivatives: Sequence[int] = (0, 1, 2),
                 side: Side = "right") -> None:
        self.spline = spline
        self.t: np.ndarray = np.atleast_1d(np.asarray(t, dtype=float)).copy()
        self.derivatives: tuple[int, ...] = tuple(_check_derivative(r) for r in derivatives)
        self.B: dict[int, np.ndarray] = {r: spline.basis(self.t, r, side) for r in self.derivatives}
        self._B_ca: dict[int, ca.DM] = {}

    def evaluate(self, coeffs: Any, derivative: int = 0) -> Any:
        """r-th derivative at ``self.t``, shape (m, n_dims), same kind as ``coeffs``."""
        if derivative not in self.B:
            raise ValueError(f"derivative must be one of the precomputed {self.derivatives}, got {derivative!r}")
        coeffs = self.spline._check_coeffs(coeffs)
        if not _is_casadi(coeffs):
            return self.B[derivative] @ coeffs
        if derivative not in self._B_ca:
            import scipy.sparse

            self._B_ca[derivative] = ca.DM(scipy.sparse.csc_matrix(self.B[derivative]))
        return self._B_ca[derivative] @ coeffs

    def values(self, coeffs: Any) -> tuple[Any, ...]:
        """All precomputed derivatives, in order (by default ``(q, dq, ddq)``), each (m, n_dims)."""
        return tuple(self.evaluate(coeffs, r) for r in self.derivatives)


def section_grid(knots: Sequence[float] | np.ndarray, per_section: int) -> np.ndarray:
    """Sample times (N * per_section + 1,) [s]: every section of ``knots`` (N + 1,) cut into
    ``per_section`` equal parts, the knots included."""
    k = np.asarray(knots, dtype=float)
    return np.unique(np.concatenate([np.linspace(a, b, per_section + 1) for a, b in zip(k[:-1], k[1:])]))


def same_times(a: ArrayLike, b: ArrayLike, atol: float) -> bool:
    """Whether times a and b (the same shape) differ by at most atol [s] everywhere (NaN: not):
    ``np.allclose(a, b, rtol=0, atol=atol)`` in a fifth of its time (a re-plan compares its
    schedule's and splines' times seven times: 0.2 ms with ``np.allclose``)."""
    d = np.subtract(a, b)
    return d.shape == np.shape(a) and bool(np.all(np.abs(d) <= atol))


@functools.lru_cache(maxsize=16)
def _leggauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    """numpy's Gauss-Legendre nodes and weights (n,) on [-1, 1], kept read-only by n (numpy
    makes them again from the companion matrix's eigenvalues at every call: 0.14 ms of a
    re-plan's ``with_params``)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def gauss_legendre(knots: Sequence[float], n_per_section: int) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre quadrature over ``[t_0, t_N]``.

    Parameters
    ----------
    knots : sequence of float, shape (N+1,)
        Strictly increasing section boundaries [s].
    n_per_section : int
        Nodes per section, >= 1; exact for polynomials of degree ``2 * n_per_section - 1`` on
        each section.

    Returns
    -------
    t : np.ndarray, shape (N * n_per_section,)
        Nodes [s], increasing, strictly inside the sections.
    w : np.ndarray, shape (N * n_per_section,)
        Weights [s]: ``sum(w * f(t))`` approximates the integral of f over ``[t_0, t_N]``.
    """
    k = _check_knots(knots)
    if int(n_per_section) != n_per_section or n_per_section < 1:
        raise ValueError(f"n_per_section must be a positive integer, got {n_per_section!r}")
    x, wx = _leggauss(int(n_per_section))
    h = np.diff(k)[:, None]
    t = k[:-1, None] + 0.5 * h * (x[None, :] + 1.0)
    w = 0.5 * h * wx[None, :]
    return t.ravel(), w.ravel()
