"""Tests of the Beckmann and GGX distributions and their Smith shadowing."""

import casadi as ca
import numpy as np
import pytest
from scipy import integrate

from sgdstat.backend import CASADI
from sgdstat.models.beckmann import beckmann_D, beckmann_G1, beckmann_lambda
from sgdstat.models.ggx import ggx_D, ggx_G1, ggx_lambda

ROUGHNESS = [1e-3, 1e-2, 0.1, 0.3, 0.7, 1.0, 1.5, 2.0]
MODELS = {
    "beckmann": (beckmann_D, beckmann_lambda, beckmann_G1),
    "ggx": (ggx_D, ggx_lambda, ggx_G1),
}


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("r", ROUGHNESS)
def test_projected_area_normalisation(name, r):
    """int D cos dw = pi int_0^inf D(theta(x)) cos^4 theta dx with x = tan^2 = r^2 y."""
    D = MODELS[name][0]

    def integrand(y):
        x = r * r * y
        theta = np.arctan(np.sqrt(x))
        return np.pi * D(theta, r) * np.cos(theta) ** 4 * r * r

    val = integrate.quad(integrand, 0, 1, epsabs=1e-13, epsrel=1e-12, limit=200)[0]
    val += integrate.quad(integrand, 1, np.inf, epsabs=1e-13, epsrel=1e-12, limit=200)[0]
    assert val == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("r", [1e-3, 0.3, 2.0])
def test_normalisation_in_theta(name, r):
    """Same invariant by quadrature in theta (points at the lobe scale)."""
    D = MODELS[name][0]
    s = np.arctan(r)
    pts = [p for p in (s / 10, s, 3 * s, 10 * s) if p < np.pi / 2]
    val = integrate.quad(
        lambda t: 2 * np.pi * D(t, r) * np.cos(t) * np.sin(t),
        0,
        np.pi / 2,
        points=pts,
        epsabs=1e-13,
        limit=400,
    )[0]
    assert val == pytest.approx(1.0, abs=1e-6)


def _slope_density(D, r):
    """P22(sx, sy) = D(theta_m) cos^4 theta_m with tan^2 theta_m = sx^2 + sy^2."""

    def p22(sx, sy):
        theta = np.arctan(np.hypot(sx, sy))
        return D(theta, r) * np.cos(theta) ** 4

    return p22


def _lambda_numeric(D, r, theta):
    """Lambda = int_{cot theta}^inf (s tan theta - 1) P2(s) ds, P2 by marginalising P22."""
    p22 = _slope_density(D, r)

    def p2(s):
        f = lambda v: p22(s, r * v) * r  # noqa: E731  (sy = r v)
        return 2 * integrate.quad(f, 0, np.inf, epsabs=1e-16, epsrel=1e-12, limit=200)[0]

    t = np.tan(theta)
    lo = 1 / t
    g = lambda u: (lo + r * u) * t - 1  # noqa: E731  (s = cot theta + r u)
    return integrate.quad(
        lambda u: g(u) * p2(lo + r * u) * r, 0, np.inf, epsabs=1e-14, epsrel=1e-11, limit=200
    )[0]


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("r", [1e-3, 0.2, 1.0, 2.0])
def test_lambda_matches_slope_marginal_integral(name, r):
    D, lam, _ = MODELS[name]
    # angles where the shadowed slope fraction is not negligible
    thetas = np.pi / 2 - np.arctan(r * np.array([0.3, 1.0, 2.0]))
    for th in thetas:
        num = _lambda_numeric(D, r, th)
        assert lam(th, r) == pytest.approx(num, rel=1e-8, abs=1e-12)


def test_beckmann_lambda_at_known_point():
    """a = 1: Lambda = (exp(-1)/sqrt(pi) - erfc(1)) / 2."""
    from scipy.special import erfc

    m, th = 0.5, np.arctan(2.0)
    assert beckmann_lambda(th, m) == pytest.approx(
        (np.exp(-1) / np.sqrt(np.pi) - erfc(1.0)) / 2, rel=1e-13
    )


@pytest.mark.parametrize("name", MODELS)
def test_zero_above_horizon_and_limits(name):
    D, lam, G1 = MODELS[name]
    th = np.array([np.pi / 2 + 1e-12, 1.7, 2.5, np.pi])
    np.testing.assert_array_equal(D(th, 0.3), 0.0)
    np.testing.assert_array_equal(G1(th, 0.3), 0.0)
    assert lam(0.0, 0.3) == 0.0 and G1(0.0, 0.3) == 1.0
    g = G1(np.linspace(0, np.pi / 2 - 1e-9, 500), 0.4)
    assert np.all(np.diff(g) <= 0) and np.all((g >= 0) & (g <= 1))


@pytest.mark.parametrize("name", MODELS)
def test_broadcasting_and_finiteness(name):
    D, lam, G1 = MODELS[name]
    th = np.linspace(0, np.pi, 301)
    r = np.array([[1e-3], [0.5], [2.0]])
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        out = [D(th, r), lam(th[:150], r), G1(th, r)]
    assert out[0].shape == (3, 301) and all(np.all(np.isfinite(o)) for o in out)


@pytest.mark.parametrize("name", MODELS)
def test_casadi_matches_numpy_and_fd(name):
    D, _, G1 = MODELS[name]
    th, r = ca.SX.sym("th"), ca.SX.sym("r")
    ed, eg = D(th, r, xp=CASADI), G1(th, r, xp=CASADI)
    f = ca.Function("f", [th, r], [ed, eg, ca.jacobian(ed, r), ca.jacobian(eg, r)])
    rng = np.random.default_rng(2)
    thetas = rng.uniform(0, np.pi / 2, 200)
    rs = rng.uniform(0.05, 1.5, 200)
    vd, vg, jd, jg = (np.asarray(o).ravel() for o in f(thetas[None], rs[None]))
    np.testing.assert_allclose(vd, D(thetas, rs), rtol=1e-12)
    np.testing.assert_allclose(vg, G1(thetas, rs), rtol=1e-12)
    h = 1e-6 * rs
    np.testing.assert_allclose(
        jd, (D(thetas, rs + h) - D(thetas, rs - h)) / (2 * h), rtol=1e-6, atol=1e-9
    )
    np.testing.assert_allclose(
        jg, (G1(thetas, rs + h) - G1(thetas, rs - h)) / (2 * h), rtol=1e-6, atol=1e-9
    )
