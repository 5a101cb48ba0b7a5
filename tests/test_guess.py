"""The guesses' monotone cubic (``unigait.problem.guess.Pchip``) against scipy's PCHIP."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from unigait.problem.guess import Pchip


def test_pchip_is_scipys(rng):
    """The same values as scipy's PchipInterpolator (which a plan no longer imports) for scalar,
    vector and matrix key values, flat stretches and sign changes, at the keys, between them and
    extrapolated past both ends; the shape of a scalar call too."""
    for trial in range(300):
        n = int(rng.integers(2, 9))
        x = np.cumsum(rng.uniform(0.05, 1.0, n))
        y = rng.normal(size=[(n,), (n, 2), (n, 2, 3)][trial % 3])
        if trial % 4 == 0:
            y[rng.integers(n)] = y[0]  # a repeated value: a flat or turning key
        t = np.concatenate([rng.uniform(x[0] - 0.5, x[-1] + 0.5, 25), x])
        ours, theirs = Pchip(x, y), PchipInterpolator(x, y, axis=0)
        np.testing.assert_allclose(ours(t), theirs(t), rtol=0, atol=1e-14)
        assert np.shape(ours(float(t[0]))) == np.shape(theirs(float(t[0])))
    # monotone keys give a monotone curve that passes through them
    x, y = np.array([0.0, 1.0, 2.0, 4.0]), np.array([0.0, 0.1, 2.0, 2.05])
    t = np.linspace(0, 4, 401)
    assert (np.diff(Pchip(x, y)(t)) >= 0).all()
    np.testing.assert_allclose(Pchip(x, y)(x), y, atol=1e-15)


@pytest.mark.parametrize("x, y, match", [
    ([0.0], [1.0], "n >= 2"),
    ([0.0, 1.0], [1.0, 2.0, 3.0], r"y \(n, \.\.\.\)"),
    ([0.0, 0.0, 1.0], [1.0, 2.0, 3.0], "strictly increasing"),
    ([0.0, np.nan], [1.0, 2.0], "finite"),
])
def test_pchip_bad_keys(x, y, match):
    with pytest.raises(ValueError, match=match):
        Pchip(x, y)
