"""Tests of the seed Fresnel term (sgdstat.models.fresnel)."""

import casadi as ca
import numpy as np
import pytest

from sgdstat.backend import CASADI
from sgdstat.models.fresnel import fresnel


def test_endpoints():
    assert fresnel(1.0, 0.3, 0.1) == pytest.approx(0.2, abs=1e-15)
    assert fresnel(0.0, 0.3, 0.1) == pytest.approx(1.0, abs=1e-15)


def test_matches_binomial_expansion():
    rng = np.random.default_rng(0)
    c = rng.uniform(0, 1, 1000)
    F0, F1 = rng.uniform(0, 1, 1000), rng.uniform(-1, 1, 1000)
    poly = 1 - 5 * c + 10 * c**2 - 10 * c**3 + 5 * c**4 - c**5
    np.testing.assert_allclose(
        fresnel(c, F0, F1), F0 + (1 - F0) * poly - F1 * c, rtol=0, atol=1e-13
    )


def test_broadcasting():
    c = np.linspace(0, 1, 7)
    F0 = np.array([[0.1], [0.5]])
    assert fresnel(c, F0, 0.2).shape == (2, 7)


def test_casadi_and_gradient():
    c, F0, F1 = ca.SX.sym("c"), ca.SX.sym("F0"), ca.SX.sym("F1")
    e = fresnel(c, F0, F1, xp=CASADI)
    f = ca.Function("F", [c, F0, F1], [e, ca.gradient(e, ca.vertcat(F0, F1))])
    val, g = f(0.3, 0.2, 0.1)
    assert float(val) == pytest.approx(fresnel(0.3, 0.2, 0.1), rel=1e-14)
    # F is affine in (F0, F1): the gradient is (1 - (1 - c)**5, -c)
    np.testing.assert_allclose(np.asarray(g).ravel(), [1 - 0.7**5, -0.3], rtol=1e-14)
