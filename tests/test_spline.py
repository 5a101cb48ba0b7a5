"""Tests of unigait.spline: piecewise quartic trajectories (paper eq. 17)."""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest

from unigait.spline import QuarticSpline, Sampler, gauss_legendre

#: Uneven knots (ratio of section lengths ~ 12) not starting at 0.
KNOTS = [0.3, 0.35, 0.62, 0.8, 1.4, 1.46]


def random_continuous(spline: QuarticSpline, rng: np.random.Generator) -> np.ndarray:
    """Random coefficients projected onto the continuous splines, shape (n_coeffs, n_dims)."""
    Z = spline.nullspace()
    return Z @ (Z.T @ rng.normal(size=(spline.n_coeffs, spline.n_dims)))


def direct(spline: QuarticSpline, C: np.ndarray, t: float, r: int = 0) -> np.ndarray:
    """Per-section polynomial evaluation with numpy.polynomial, independent of basis()."""
    k = int(np.clip(np.searchsorted(spline.knots, t, side="right") - 1, 0, spline.n_sections - 1))
    h = spline.knots[k + 1] - spline.knots[k]
    tau = (t - spline.knots[k]) / h
    out = []
    for d in range(spline.n_dims):
        p = np.polynomial.Polynomial(C[5 * k:5 * k + 5, d])
        out.append(p.deriv(r)(tau) / h ** r if r else p(tau))
    return np.array(out)


def interior_times(rng: np.random.Generator, knots, n: int, margin: float) -> np.ndarray:
    """Random times at least ``margin`` away from every knot."""
    k = np.asarray(knots)
    t = rng.uniform(k[0] + margin, k[-1] - margin, size=4 * n)
    ok = np.min(np.abs(t[:, None] - k[None, :]), axis=1) > margin
    return t[ok][:n]


# ---------------------------------------------------------------------------- structure
def test_sizes_and_section_of():
    s = QuarticSpline(KNOTS, n_dims=3, continuity=2)
    assert (s.n_sections, s.n_dims, s.continuity, s.n_coeffs) == (5, 3, 2, 25)
    assert s.continuity_matrix().shape == (3 * 4, 25)
    assert s.nullspace().shape == (25, 25 - 12)
    k = np.asarray(KNOTS)
    np.testing.assert_array_equal(s.section_of(k), [0, 1, 2, 3, 4, 4])
    np.testing.assert_array_equal(s.section_of(k, side="left"), [0, 0, 1, 2, 3, 4])
    np.testing.assert_array_equal(s.section_of([0.34, 0.36, 1.45]), [0, 1, 4])


@pytest.mark.parametrize("continuity", [0, 1, 2, 3])
def test_nullspace_orthonormal_and_complete(continuity):
    s = QuarticSpline(KNOTS, continuity=continuity)
    Z, A = s.nullspace(), s.continuity_matrix()
    n_free = 5 * s.n_sections - (continuity + 1) * (s.n_sections - 1)
    assert Z.shape == (s.n_coeffs, n_free)
    np.testing.assert_allclose(Z.T @ Z, np.eye(n_free), atol=1e-12)
    # A has full row rank, so Z spans the whole solution set of A C = 0.
    assert np.linalg.matrix_rank(A) == A.shape[0] == s.n_coeffs - n_free



def test_a_stretched_spline_shares_the_basis_it_would_make():
    """``share_basis``: knots stretched by one factor (and shifted) take the other's basis, which
    is the one they would make up to rounding; other knots, sections or continuity do not."""
    base = QuarticSpline([0.0, 0.1, 0.25, 0.3, 0.5], 2)
    stretched = QuarticSpline(0.2 + 1.1 * base.knots, 2)
    assert stretched.share_basis(base) and stretched.local_basis() is base.local_basis()
    np.testing.assert_allclose(QuarticSpline(stretched.knots, 2).local_basis(), base.local_basis(), atol=1e-12)
    uneven = QuarticSpline([0.0, 0.1, 0.2, 0.3, 0.5], 2)
    assert not uneven.share_basis(base) and uneven.local_basis() is not base.local_basis()
    assert not QuarticSpline(base.knots, 2, continuity=1).share_basis(base)
    assert not QuarticSpline(base.knots[:-1], 2).share_basis(base)


@pytest.mark.parametrize("continuity", [0, 1, 2, 3])
def test_local_basis_is_a_banded_basis_of_the_continuous_splines(continuity, rng):
    """Every column is continuous, the columns span all continuous splines (as many as the null
    space), each section depends on 5 consecutive columns, and the basis sums to one (so q lies
    between its control values)."""
    s = QuarticSpline(KNOTS, n_dims=2, continuity=continuity)
    L, A = s.local_basis(), s.continuity_matrix()
    assert L.shape == (s.n_coeffs, s.n_free) == (s.n_coeffs, s.nullspace().shape[1])
    np.testing.assert_allclose(A @ L, 0.0, atol=1e-9 * np.abs(A).max())
    assert np.linalg.matrix_rank(L) == s.n_free
    for k in range(s.n_sections):
        cols = np.nonzero(np.abs(L[5 * k:5 * k + 5]).sum(axis=0))[0]
        assert len(cols) == 5 and cols[-1] - cols[0] == 4
    t = np.linspace(KNOTS[0], KNOTS[-1], 301)
    np.testing.assert_allclose(s.basis(t) @ L.sum(axis=1), 1.0, atol=1e-12)
    C = random_continuous(s, rng)
    np.testing.assert_allclose(L @ s.control_values(C), C, atol=1e-10)
    P = rng.uniform(-1.0, 2.0, size=(s.n_free, 2))
    q = s.evaluate(L @ P, t)
    assert np.all(q >= P.min(axis=0) - 1e-12) and np.all(q <= P.max(axis=0) + 1e-12)


def test_single_section_has_no_constraints():
    s = QuarticSpline([0.0, 2.0], n_dims=2)
    assert s.continuity_matrix().shape == (0, 5)
    np.testing.assert_array_equal(s.nullspace(), np.eye(5))


# ---------------------------------------------------------------------------- continuity
@pytest.mark.parametrize("continuity", [0, 1, 2, 3])
def test_continuity_at_knots(continuity):
    """Left and right limits agree to ~1e-12 relative up to `continuity`; the next order jumps."""
    rng = np.random.default_rng(10 + continuity)
    s = QuarticSpline(KNOTS, n_dims=4, continuity=continuity)
    C = random_continuous(s, rng)
    inner = np.asarray(KNOTS[1:-1])
    np.testing.assert_allclose(s.continuity_matrix() @ C, 0.0,
                               atol=1e-12 * np.abs(s.continuity_matrix()).max() * np.abs(C).max())
    for r in range(continuity + 2):
        left = s.evaluate(C, inner, r, side="left")
        right = s.evaluate(C, inner, r, side="right")
        scale = np.abs(left).max()
        jump = np.abs(left - right).max() / scale
        if r <= continuity:
            assert jump < 1e-12, (r, jump)
        else:  # shows the check above can fail: order continuity+1 is generally discontinuous
            assert jump > 1e-3, (r, jump)


# ---------------------------------------------------------------------------- derivatives
def test_derivatives_against_finite_differences():
    """Central differences of derivative r-1 match derivative r, r = 1..4 (q -> dq -> ... -> snap).

    For a quartic the central-difference error is exactly delta^2/6 * |d^(r+2) q| plus rounding,
    so with delta = 1e-5 s a relative tolerance of 1e-6 is generous and still discriminating.
    """
    rng = np.random.default_rng(1)
    s = QuarticSpline(KNOTS, n_dims=3, continuity=2)
    C = random_continuous(s, rng)
    delta = 1e-5
    t = interior_times(rng, KNOTS, 40, margin=3 * delta)
    for r in range(1, 5):
        fd = (s.evaluate(C, t + delta, r - 1) - s.evaluate(C, t - delta, r - 1)) / (2 * delta)
        exact = s.evaluate(C, t, r)
        np.testing.assert_allclose(fd, exact, rtol=1e-6, atol=1e-6 * np.abs(exact).max())


def test_basis_matches_direct_evaluation():
    rng = np.random.default_rng(2)
    s = QuarticSpline(KNOTS, n_dims=2, continuity=1)
    C = rng.normal(size=(s.n_coeffs, 2))  # need not be continuous
    t = np.concatenate([rng.uniform(KNOTS[0], KNOTS[-1], 25), KNOTS])
    for r in range(5):
        B = s.basis(t, r)
        assert B.shape == (t.size, s.n_coeffs)
        assert np.all(np.count_nonzero(B, axis=1) <= 5 - r)
        expected = np.array([direct(s, C, ti, r) for ti in t])
        np.testing.assert_allclose(B @ C, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


# ---------------------------------------------------------------------------- casadi
@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_evaluate_casadi_symbolic(sym):
    rng = np.random.default_rng(3)
    s = QuarticSpline(KNOTS, n_dims=2)
    t = rng.uniform(KNOTS[0], KNOTS[-1], 7)
    Csym = sym.sym("C", s.n_coeffs, 2)
    out = s.evaluate(Csym, t, derivative=1)
    assert isinstance(out, sym) and out.shape == (7, 2)
    f = ca.Function("dq", [Csym], [out])
    C = random_continuous(s, rng)
    np.testing.assert_allclose(np.asarray(f(C)), s.evaluate(C, t, 1), rtol=1e-13, atol=1e-12)
    # the constant map is sparse: each value depends on the 4 coefficients of one section only
    assert ca.jacobian(out, Csym).nnz() == 7 * 2 * 4


def test_evaluate_casadi_dm_and_sampler():
    rng = np.random.default_rng(4)
    s = QuarticSpline(KNOTS, n_dims=3)
    C = random_continuous(s, rng)
    t = np.linspace(KNOTS[0], KNOTS[-1], 11)
    out = s.evaluate(ca.DM(C), t, 2)
    assert isinstance(out, ca.DM)
    np.testing.assert_allclose(np.asarray(out), s.evaluate(C, t, 2), rtol=1e-13, atol=1e-12)

    smp = s.sampler(t)
    assert isinstance(smp, Sampler) and sorted(smp.B) == [0, 1, 2]
    Csym = ca.SX.sym("C", s.n_coeffs, 3)
    f = ca.Function("qs", [Csym], list(smp.values(Csym)))
    for r, (num, sym_out) in enumerate(zip(smp.values(C), f(C))):
        ref = s.evaluate(C, t, r)
        np.testing.assert_array_equal(num, ref)
        np.testing.assert_allclose(np.asarray(sym_out), ref, rtol=1e-13, atol=1e-12)
    with pytest.raises(ValueError, match="derivative"):
        smp.evaluate(C, 3)


# ---------------------------------------------------------------------------- fitting
def test_fit_reproduces_quartic_exactly():
    rng = np.random.default_rng(5)
    s = QuarticSpline(KNOTS, n_dims=2, continuity=3)
    p = [np.polynomial.Polynomial(rng.normal(size=5)) for _ in range(2)]
    t = np.linspace(KNOTS[0], KNOTS[-1], 40)
    C = s.fit(t, np.column_stack([pi(t) for pi in p]))
    tt = rng.uniform(KNOTS[0], KNOTS[-1], 50)
    for r in range(5):
        expected = np.column_stack([pi.deriv(r)(tt) for pi in p])
        np.testing.assert_allclose(s.evaluate(C, tt, r), expected, rtol=1e-9,
                                   atol=1e-9 * np.abs(expected).max())


def test_fit_smooth_function_with_velocities():
    s = QuarticSpline(np.linspace(0.0, 2.0, 9), n_dims=1, continuity=2)
    t = np.linspace(0.0, 2.0, 60)
    C = s.fit(t, np.sin(3 * t), dvalues=3 * np.cos(3 * t))
    assert np.abs(s.continuity_matrix() @ C).max() < 1e-10
    tt = np.linspace(0.0, 2.0, 301)
    assert np.abs(s.evaluate(C, tt)[:, 0] - np.sin(3 * tt)).max() < 1e-4
    assert np.abs(s.evaluate(C, tt, 1)[:, 0] - 3 * np.cos(3 * tt)).max() < 2e-3


# ---------------------------------------------------------------------------- quadrature
@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_gauss_legendre_exact_degree(n):
    t, w = gauss_legendre(KNOTS, n)
    k = np.asarray(KNOTS)
    assert t.shape == w.shape == (n * (len(KNOTS) - 1),)
    sec = np.searchsorted(k, t, side="right") - 1
    assert np.all((t > k[sec]) & (t < k[sec + 1]))  # strictly inside their sections
    np.testing.assert_allclose(w.sum(), k[-1] - k[0], rtol=1e-14)
    rng = np.random.default_rng(6 + n)
    p = np.polynomial.Polynomial(rng.normal(size=2 * n))  # degree 2n-1
    exact = p.integ()(k[-1]) - p.integ()(k[0])
    np.testing.assert_allclose(np.sum(w * p(t)), exact, rtol=1e-12)
    # and one degree more is generally not exact
    q = np.polynomial.Polynomial(np.r_[np.zeros(2 * n), 1.0])
    assert abs(np.sum(w * q(t)) - (q.integ()(k[-1]) - q.integ()(k[0]))) > 1e-12


# ---------------------------------------------------------------------------- serialisation
def test_dict_round_trip_exact():
    rng = np.random.default_rng(7)
    s = QuarticSpline(KNOTS, n_dims=3, continuity=1)
    C = random_continuous(s, rng)
    d = json.loads(json.dumps(s.to_dict(C)))
    s2, C2 = QuarticSpline.from_dict(d)
    assert (s2.n_dims, s2.continuity) == (3, 1)
    np.testing.assert_array_equal(s2.knots, s.knots)
    np.testing.assert_array_equal(C2, C)
    t = rng.uniform(KNOTS[0], KNOTS[-1], 20)
    np.testing.assert_array_equal(s2.evaluate(C2, t, 2), s.evaluate(C, t, 2))
    with pytest.raises(TypeError):
        s.to_dict(ca.SX.sym("C", s.n_coeffs, 3))


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, match", [
    (dict(knots=[0.0, 1.0, 1.0, 2.0]), "knots"),
    (dict(knots=[0.0, 2.0, 1.0]), "knots"),
    (dict(knots=[0.0]), "knots"),
    (dict(knots=[0.0, np.nan]), "knots"),
    (dict(knots=[0.0, 1.0], continuity=5), r"continuity.*0\.\.3"),
    (dict(knots=[0.0, 1.0], continuity=-1), "continuity"),
    (dict(knots=[0.0, 1.0], n_dims=0), "n_dims"),
])
def test_bad_constructor_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        QuarticSpline(**kwargs)


def test_bad_call_arguments():
    s = QuarticSpline(KNOTS, n_dims=2)
    C = np.zeros((s.n_coeffs, 2))
    for t in ([0.2], [KNOTS[-1] + 1e-6], [np.nan]):
        with pytest.raises(ValueError, match=r"\bt\b"):
            s.evaluate(C, t)
    with pytest.raises(ValueError, match=r"\bt\b"):
        s.section_of(2.0)
    with pytest.raises(ValueError, match="derivative"):
        s.basis([0.5], derivative=5)
    with pytest.raises(ValueError, match="coeffs"):
        s.evaluate(np.zeros((s.n_coeffs, 3)), [0.5])
    with pytest.raises(ValueError, match="coeffs"):
        s.evaluate(ca.SX.sym("C", s.n_coeffs + 1, 2), [0.5])
    with pytest.raises(ValueError, match="values"):
        s.fit([0.5, 0.6], np.zeros((3, 2)))
    with pytest.raises(ValueError, match="n_per_section"):
        gauss_legendre(KNOTS, 0)
    with pytest.raises(ValueError, match="knots"):
        gauss_legendre([1.0, 0.0], 2)
    # within 1e-12 of the span a time counts as the end knot (rounding in t0 + k*dt)
    assert s.section_of(KNOTS[-1] + 1e-15)[0] == s.n_sections - 1


def test_bspline_values_are_scipys_design_matrix(rng):
    """unigait's Cox-de Boor recurrence gives scipy's B-spline values (its own replaces scipy's so
    that a plan does not import scipy.interpolate): random degrees, knots and multiplicities,
    times inside the sections, on the knots and at both ends."""
    from scipy.interpolate import BSpline

    from unigait.spline import bspline_values

    for _ in range(300):
        k = int(rng.integers(1, 6))
        knots = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0, 1, int(rng.integers(1, 10)))]))
        mult = int(rng.integers(1, k + 1))
        t = np.concatenate([[knots[0]] * (k + 1), np.repeat(knots[1:-1], mult), [knots[-1]] * (k + 1)])
        x = np.concatenate([rng.uniform(0, 1, 15), knots])
        D = bspline_values(x, t, k)
        # the same operations in the same order: with scipy 1.17 equal to the last bit (the
        # tolerance leaves room for another scipy's rounding)
        np.testing.assert_allclose(D, BSpline.design_matrix(x, t, k).toarray(), rtol=0, atol=1e-15)
        np.testing.assert_allclose(D.sum(axis=1), 1.0, atol=1e-14)  # a partition of unity
        assert (D >= 0).all()
    with pytest.raises(ValueError, match="outside the knots' span"):
        bspline_values([1.5], [0, 0, 1, 1], 1)
    with pytest.raises(ValueError, match="at least 2 k"):
        bspline_values([0.5], [0, 0, 1], 1)
    with pytest.raises(ValueError, match="span no interval"):
        bspline_values([0.0], [0, 0, 0, 0], 1)
