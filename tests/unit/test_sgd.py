"""Tests of sgdstat.models.sgd: K, P22, D, P2 and the exact Lambda / G1 of the SGD.

Every check uses a route independent of the implementation: SciPy's incomplete gamma
(with the downward recurrence for orders <= 0) or mpmath for K, adaptive quadrature for
the normalisations, a direct marginalisation of P22 for P2, the P2 tail integral for
Lambda, the published tables, and Beckmann's closed form at p = 0.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy import integrate, special

from sgdstat.backend import CASADI
from sgdstat.data.reference import published_g1, published_sgd
from sgdstat.models import sgd as sgd_module
from sgdstat.models.sgd import (
    sgd_D,
    sgd_G1,
    sgd_K,
    sgd_lambda,
    sgd_lambda_quad,
    sgd_P2,
    sgd_P22,
)

ALPHAS = (1e-5, 1e-3, 0.05, 0.3, 1.0, 2.0)
PS = (0.0, 1e-12, 0.5, 1.0, 1.25, 2.5)
GRID = [(a, p) for a in ALPHAS for p in PS]


# ---------------------------------------------------------------- independent references
def _upper_gamma_scipy(s, x):
    """Gamma(s, x) from SciPy: gammaincc * gamma for s > 0, recurrence downwards otherwise.

    ``Gamma(s, x) = (Gamma(s + 1, x) - x**s exp(-x)) / s`` started at ``s + n`` in (0, 1)
    (or at ``Gamma(0, x) = E1(x)`` for integer ``s``); no cancellation for ``x <= 2``.
    """
    if s > 0:
        return special.gammaincc(s, x) * special.gamma(s)
    if s == np.round(s):
        g, top = special.exp1(x), 0.0
    else:
        top = s + np.ceil(-s)
        g = special.gammaincc(top, x) * special.gamma(top)
    for k in range(int(round(top - s))):
        order = top - 1.0 - k
        g = (g - x**order * np.exp(-x)) / order
    return g


def _panel_gauss(f, edges, n=16):
    """Composite Gauss-Legendre sum of a vectorised ``f`` over consecutive ``edges``."""
    x, w = np.polynomial.legendre.leggauss(n)
    lo, hi = edges[:-1, None], edges[1:, None]
    nodes = 0.5 * (hi - lo) * x + 0.5 * (hi + lo)
    return np.sum(f(nodes) * w * 0.5 * (hi - lo))


def _p2_marginal(r, alpha, p):
    """P2(r) = (2/pi) int_0^inf P22(r**2 + y**2) dy, composite Gauss-Legendre in y.

    With ``y = sqrt(alpha z) w`` the integrand is ``exp(-z w**2) (1 + w**2)**-p`` times
    constants: geometric panels from ``1e-3 min(1, z**-1/2)`` to ``sqrt(60/z) + 3``.
    """
    z = alpha + r * r / alpha
    scale = np.sqrt(alpha * z)
    w_lo = 1e-3 * min(1.0, 1.0 / np.sqrt(z))
    w_hi = np.sqrt(60.0 / z) + 3.0
    edges = np.concatenate([[0.0], np.geomspace(w_lo, w_hi, 60)])
    integral = _panel_gauss(lambda w: sgd_P22(r * r + (scale * w) ** 2, alpha, p), edges)
    return 2.0 / np.pi * scale * integral


def _beckmann_lambda(theta, m):
    """Beckmann Lambda = (exp(-a**2) / (a sqrt(pi)) - erfc(a)) / 2, a = cot(theta) / m."""
    a = 1.0 / (m * np.tan(theta))
    return 0.5 * np.exp(-a * a) * (1.0 / (a * np.sqrt(np.pi)) - special.erfcx(a))


# ------------------------------------------------------------------------------------- K
def test_K_reproduces_published_column():
    df = published_sgd()
    k = sgd_K(df["alpha"].to_numpy(), df["p"].to_numpy())
    rel = np.abs(k / df["K"].to_numpy() - 1.0)
    assert len(df) == 300
    assert rel.max() < 2e-5


def test_K_matches_scipy_incomplete_gamma_on_grid():
    alpha = np.geomspace(1e-6, 2.0, 25)
    p = np.linspace(0.0, 4.0, 41)
    k = sgd_K(alpha[:, None], p[None, :])
    ref = np.array([[1.0 / (a * _upper_gamma_scipy(1.0 - q, a)) for q in p] for a in alpha])
    assert k.shape == (25, 41)
    np.testing.assert_allclose(k, ref, rtol=1e-12, atol=0)


def test_K_matches_mpmath():
    mpmath = pytest.importorskip("mpmath")
    mpmath.mp.dps = 30
    rng = np.random.default_rng(11)
    alpha = 10 ** rng.uniform(-6, np.log10(2.0), 40)
    p = np.concatenate([[0.0, 1e-12, 1.0, 2.0, 3.0, 4.0], rng.uniform(0, 4, 34)])
    ref = [
        float(1 / (mpmath.mpf(a) * mpmath.gammainc(1 - mpmath.mpf(q), a)))
        for a, q in zip(alpha, p, strict=True)
    ]
    np.testing.assert_allclose(sgd_K(alpha, p), ref, rtol=1e-12, atol=0)


@pytest.fixture(scope="module")
def casadi_K():
    a, p = ca.SX.sym("alpha"), ca.SX.sym("p")
    k = sgd_K(a, p, xp=CASADI)
    return ca.Function("K", [a, p], [k, ca.jacobian(k, ca.vertcat(a, p))])


@pytest.mark.parametrize(
    "alpha,p",
    [(1e-6, 0.0), (1e-4, 1e-12), (3e-3, 1.0), (0.05, 0.46), (0.3, 1.25), (1.0, 2.5), (2.0, 4.0)],
)
def test_K_casadi_equals_numpy_and_jacobian_equals_fd(casadi_K, alpha, p):
    k, jac = casadi_K(alpha, p)
    assert float(k) == pytest.approx(sgd_K(alpha, p), rel=1e-12, abs=0)
    h = 1e-6
    d_alpha = (sgd_K(alpha * (1 + h), p) - sgd_K(alpha * (1 - h), p)) / (2 * h * alpha)
    hp = h * max(p, 1.0)
    d_p = (sgd_K(alpha, p + hp) - sgd_K(alpha, p - hp)) / (2 * hp)
    np.testing.assert_allclose(np.array(jac).ravel(), [d_alpha, d_p], rtol=1e-7, atol=0)


# ------------------------------------------------------------------------------- P22, D
def test_D_casadi_equals_numpy_and_is_zero_at_horizon():
    a, p = ca.SX.sym("alpha"), ca.SX.sym("p")
    theta = np.array([0.0, 0.2, 0.7, 1.3, np.pi / 2 - 1e-9, np.pi / 2, 2.0, np.pi])
    d = sgd_D(theta, a, p, xp=CASADI)
    f = ca.Function("D", [a, p], [d, ca.jacobian(d, ca.vertcat(a, p))])
    val, jac = f(0.1, 1.2)
    ref = sgd_D(theta, 0.1, 1.2)
    np.testing.assert_allclose(np.array(val).ravel(), ref, rtol=1e-12, atol=0)
    assert np.all(np.isfinite(np.array(jac)))
    assert np.all(ref[theta >= np.pi / 2] == 0.0)
    assert np.all(np.array(jac)[theta >= np.pi / 2] == 0.0)


def test_D_matches_P22_definition_and_broadcasts():
    theta = np.linspace(0.0, 1.5, 7)[:, None]
    alpha = np.array([0.01, 0.2, 1.0])[None, :]
    d = sgd_D(theta, alpha, 0.7)
    x = np.tan(theta) ** 2
    expected = sgd_P22(x, alpha, 0.7) / (np.pi * np.cos(theta) ** 4)
    assert d.shape == (7, 3)
    # tan^2 and sin^2/cos^2 differ by ulps; exp(-x/alpha) amplifies that by x/alpha.
    rtol = 8 * np.finfo(float).eps * (1.0 + x / alpha)
    keep = expected > 1e-300
    assert keep.sum() >= 15
    assert np.all(np.abs(d[keep] / expected[keep] - 1.0) <= rtol[keep])
    assert np.all(d[~keep] < 1e-290)


@pytest.mark.parametrize("alpha,p", GRID)
def test_D_cos_integrates_to_one_over_hemisphere(alpha, p):
    # 2 pi int D cos sin dtheta with x = tan^2 theta: d theta = dx / (2 sqrt(x) (1 + x)),
    # cos sin = sqrt(x) / (1 + x), so the integral is int_0^inf pi D(arctan sqrt x) / (1+x)^2 dx.
    def integrand(x):
        return np.pi * sgd_D(np.arctan(np.sqrt(x)), alpha, p) / (1.0 + x) ** 2

    # alpha + x/alpha = t: features at t - alpha ~ alpha (p > 0) and ~ 1; stop at t = 60.
    edges = np.concatenate([[0.0], alpha * np.geomspace(alpha * 1e-3, 60.0, 25)])
    total = sum(
        integrate.quad(integrand, lo, hi, epsabs=0, epsrel=1e-12, limit=200)[0]
        for lo, hi in zip(edges[:-1], edges[1:], strict=True)
    )
    assert total == pytest.approx(1.0, abs=1e-12)  # the tracker asks for 1e-6


# ------------------------------------------------------------------------------------ P2
def _r_grid(alpha):
    return np.sqrt(alpha) * np.concatenate([[0.0], np.geomspace(1e-4, 25.0, 30)])


@pytest.mark.parametrize("alpha,p", GRID)
def test_P2_U_form_equals_marginal_of_P22(alpha, p):
    r = _r_grid(alpha)
    u_form = sgd_P2(r, alpha, p)
    assert np.all(np.isfinite(u_form))
    marginal = np.array([_p2_marginal(x, alpha, p) for x in r])
    keep = marginal > 1e-300
    assert keep.sum() >= 25
    np.testing.assert_allclose(u_form[keep], marginal[keep], rtol=1e-8, atol=0)


@pytest.mark.parametrize("alpha,p", GRID)
def test_P2_integrates_to_one(alpha, p):
    # P2 has features at r ~ alpha (where z = alpha + r^2/alpha leaves alpha) and ~ sqrt(alpha).
    edges = np.concatenate([[0.0], np.geomspace(1e-3 * alpha, np.sqrt(70.0 * alpha), 50)])
    assert 2.0 * _panel_gauss(lambda r: sgd_P2(r, alpha, p), edges) == pytest.approx(1.0, abs=1e-12)


def test_P2_guard_real_hyperu_nan():
    mpmath = pytest.importorskip("mpmath")
    p, z = 0.961, 13.436637989471713
    raw = special.hyperu(p, p + 0.5, z)
    if np.isfinite(raw):
        pytest.skip(f"this scipy returns {raw} at the former NaN point")
    r = np.sqrt(z - 1.0)
    val = sgd_P2(r, 1.0, p)
    zz = 1.0 + mpmath.mpf(r) ** 2
    ref = (
        mpmath.hyperu(p, p + 0.5, zz)
        * mpmath.exp(-zz)
        / (mpmath.sqrt(mpmath.pi) * mpmath.gammainc(1 - p, 1.0))
    )
    assert np.isfinite(val)
    assert val == pytest.approx(float(ref), rel=1e-12)
    assert val == pytest.approx(_p2_marginal(r, 1.0, p), rel=1e-10)


def test_P2_guard_replaces_nan_and_inaccurate_hyperu(monkeypatch):
    r = _r_grid(0.05)
    good = sgd_P2(r, 0.05, 1.25)
    true_hyperu = special.hyperu

    def broken(a, b, z):
        u = np.array(true_hyperu(a, b, z), dtype=float)
        u.flat[3] = np.nan
        u.flat[7] = np.inf
        u.flat[11] *= 1 + 1e-7
        return u

    monkeypatch.setattr(sgd_module.special, "hyperu", broken)
    patched = sgd_P2(r, 0.05, 1.25)
    np.testing.assert_allclose(patched, good, rtol=1e-11, atol=0)


def test_P2_near_zero_p_is_beckmann_marginal():
    # p -> 0: U -> 1, P2 -> exp(-r^2/alpha) / sqrt(pi alpha), where raw hyperu errs by ~1e-4.
    r = _r_grid(0.02)
    np.testing.assert_allclose(
        sgd_P2(r, 0.02, 1e-12), np.exp(-r * r / 0.02) / np.sqrt(np.pi * 0.02), rtol=1e-10
    )


# ------------------------------------------------------------------------------ Lambda, G1
def test_G1_fast_and_tail_integral_routes_agree():
    rng = np.random.default_rng(2012)
    n = 24
    theta = rng.uniform(0.0, np.pi / 2, n)
    theta[:4] = np.pi / 2 - np.array([1e-9, 1e-6, 1e-3, 3e-2])
    theta[4:6] = [1e-3, 0.05]
    alpha = 10 ** rng.uniform(-5, np.log10(2.0), n)
    p = rng.uniform(0.0, 3.0, n)
    p[6:9] = [0.0, 1e-12, 1.0]
    g_fast = sgd_G1(theta, alpha, p)
    g_quad = 1.0 / (1.0 + sgd_lambda_quad(theta, alpha, p))
    np.testing.assert_allclose(g_fast, g_quad, rtol=0, atol=1e-7)


def test_G1_edges_and_broadcasting():
    theta = np.array([0.0, 1e-300, 1e-3, np.pi / 2 - 1e-12, np.pi / 2, 2.0, np.pi, -0.4])
    g = sgd_G1(
        theta[:, None, None],
        np.array([1e-5, 0.1, 2.0])[None, :, None],
        np.array([0.0, 1.0, 3.0])[None, None, :],
    )
    assert g.shape == (8, 3, 3)
    assert np.all(np.isfinite(g)) and np.all((g >= 0) & (g <= 1))
    assert np.all(g[:2] == 1.0)
    assert np.all(g[3] < 1e-3)
    assert np.all(g[4:7] == 0.0)
    np.testing.assert_array_equal(
        g[7], sgd_G1(0.4, np.array([1e-5, 0.1, 2.0])[:, None], np.array([0.0, 1.0, 3.0])[None, :])
    )
    assert np.all(sgd_lambda(np.array([0.0, 0.3]), 0.1, 1.0) >= 0)
    assert sgd_lambda(np.pi / 2, 0.1, 1.0) == np.inf


def test_lambda_invalid_inputs_give_nan():
    lam = sgd_lambda(
        np.array([np.nan, 0.5, 0.5, 0.5, 0.5]),
        np.array([0.1, 0.0, -0.1, np.nan, 0.1]),
        np.array([1.0, 1.0, 1.0, 1.0, -0.5]),
    )
    assert np.all(np.isnan(lam))


def test_G1_decreases_with_theta():
    theta = np.linspace(0.0, np.pi / 2 - 1e-6, 2001)
    for alpha, p in [(1e-4, 0.0), (0.05, 1.25), (1.0, 2.5)]:
        assert np.all(np.diff(sgd_G1(theta, alpha, p)) <= 0.0)


def test_published_G1_approximation_is_close_to_exact(capsys):
    g1_approx = pytest.importorskip("sgdstat.models.g1_approx").g1_approx
    sgd, g1 = published_sgd(), published_g1()
    assert (sgd[["material", "channel"]].to_numpy() == g1[["material", "channel"]].to_numpy()).all()
    # The worst error of a row often sits within a few 1e-3 rad of the horizon.
    theta = np.concatenate(
        [np.linspace(0.0, np.pi / 2, 1001)[:-1], np.pi / 2 - np.geomspace(1e-7, 0.1, 500)]
    )
    exact = sgd_G1(theta[None, :], sgd["alpha"].to_numpy()[:, None], sgd["p"].to_numpy()[:, None])
    approx = g1_approx(
        theta[None, :],
        g1["lambda"].to_numpy()[:, None],
        g1["c"].to_numpy()[:, None],
        g1["k"].to_numpy()[:, None],
    )
    err = np.max(np.abs(approx - exact), axis=1)
    with capsys.disabled():
        print(
            f"\npublished G1 approximation: per-row max |error| median {np.median(err):.2e}, "
            f"max {err.max():.2e}"
        )
    assert err.shape == (300,)
    assert err.max() < 1e-2


# ------------------------------------------------------------------------- p = 0: Beckmann
@pytest.mark.parametrize("alpha", [1e-4, 0.01, 0.3, 2.0])
def test_p0_is_beckmann(alpha):
    m = np.sqrt(alpha)
    # Beckmann's a = cot(theta) / m from grazing (1e-6) to Lambda ~ exp(-625).
    theta = np.arctan(1.0 / (m * np.geomspace(1e-6, 25.0, 400)))
    d_beck = np.exp(-(np.tan(theta) ** 2) / alpha) / (np.pi * alpha * np.cos(theta) ** 4)
    d = sgd_D(theta, alpha, 0.0)
    keep = d_beck > 1e-300
    np.testing.assert_allclose(d[keep], d_beck[keep], rtol=1e-10, atol=0)
    lam_beck = _beckmann_lambda(theta, m)
    lam = sgd_lambda(theta, alpha, 0.0)
    keep = lam_beck > 1e-280
    assert keep.sum() > 390
    np.testing.assert_allclose(lam[keep], lam_beck[keep], rtol=1e-10, atol=0)
    np.testing.assert_allclose(1.0 / (1.0 + lam), 1.0 / (1.0 + lam_beck), rtol=0, atol=1e-14)


def test_lambda_compiled_kernel_equals_the_numpy_quadrature(monkeypatch):
    """The compiled quadrature (sgdstat.models.sgd_kernel) and the NumPy route of the same
    formula agree to rounding, from the horizon down to the smallest normal doubles (the
    kernel flushes subnormal values to zero)."""
    from sgdstat.models import sgd_kernel

    if sgd_kernel.compiled_lambda() is None:
        pytest.skip("no C compiler")
    rng = np.random.default_rng(31)
    n = 3000
    alpha = np.exp(rng.uniform(np.log(1.6e-5), np.log(0.9), n))
    p = np.concatenate([rng.uniform(0.0, 1.3, n - 2), [1e-12, 0.0]])
    theta = np.concatenate([rng.uniform(0.0, np.pi / 2, n - 500),
                            np.pi / 2 - np.exp(rng.uniform(np.log(1e-9), -2, 500))])
    compiled = sgd_lambda(theta, alpha, p)
    monkeypatch.setattr(sgd_kernel, "compiled_lambda", lambda: None)
    reference = sgd_lambda(theta, alpha, p)
    assert np.array_equal(np.isfinite(compiled), np.isfinite(reference))
    finite = np.isfinite(reference) & (reference > 0)
    assert finite.sum() > n // 2
    np.testing.assert_allclose(compiled[finite], reference[finite], rtol=1e-12,
                               atol=np.finfo(float).tiny)
    np.testing.assert_array_equal(compiled[~finite], reference[~finite])
