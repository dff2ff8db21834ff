"""The engines' lean log-space reductions against NumPy / SciPy computed directly."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import logsumexp as scipy_lse

from bayesteach.inference._numeric import exp_below, logsumexp


def test_exp_below_is_exp_above_the_floor_and_exactly_zero_below():
    a = np.array([0.0, -1.0, -699.9, -700.0, -700.1, -744.0, -1e4, -np.inf])
    top = 0.0
    e = exp_below(a, top)
    np.testing.assert_array_equal(e[:4], np.exp(a[:4]))
    np.testing.assert_array_equal(e[4:], 0.0)
    assert e is not a and np.array_equal(a[:2], [0.0, -1.0])       # the input is untouched
    shifted = exp_below(a + 50.0, 50.0)
    np.testing.assert_allclose(shifted[:4], np.exp(a[:4]), rtol=1e-15)


def test_logsumexp_matches_scipy_and_is_minus_inf_on_empty_mass():
    rng = np.random.default_rng(3)
    a = rng.normal(scale=300.0, size=(40, 7))
    a[3] = -np.inf
    got = logsumexp(a, axis=1)
    assert got[3] == -np.inf
    keep = np.arange(40) != 3
    np.testing.assert_allclose(got[keep], scipy_lse(a[keep], axis=1), rtol=1e-13)
    assert logsumexp(a[keep]) == pytest.approx(float(scipy_lse(a[keep])), rel=1e-13)
