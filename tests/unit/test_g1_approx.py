"""Tests of the seed's G1 approximation (sgdstat.models.g1_approx)."""

import casadi as ca
import numpy as np
import pytest

import sgdstat
from sgdstat.backend import CASADI
from sgdstat.data.reference import published_g1
from sgdstat.models.g1_approx import g1_approx, g1_theta0


@pytest.fixture(scope="module")
def g1_table():
    return published_g1()


def test_top_level_exports():
    assert sgdstat.g1_approx is g1_approx
    assert sgdstat.g1_theta0 is g1_theta0


def test_theta0_reproduces_published_column(g1_table):
    t0 = g1_theta0(
        g1_table["lambda"].to_numpy(), g1_table["c"].to_numpy(), g1_table["k"].to_numpy()
    )
    assert t0.shape == (300,)
    np.testing.assert_allclose(t0, g1_table["theta0"].to_numpy(), rtol=0, atol=2e-5)


def test_theta0_log_c_keyword_matches_c(g1_table):
    lam, c, k = (g1_table[n].to_numpy() for n in ("lambda", "c", "k"))
    np.testing.assert_allclose(
        g1_theta0(lam, k=k, log_c=np.log(c)), g1_theta0(lam, c, k), rtol=0, atol=1e-15
    )


def test_theta0_matches_direct_formula_where_representable():
    lam, c, k = 2.5, 3.0, 4.0
    direct = np.pi / 2 - (np.log(1 + 1 / lam) / c) ** (1 / k)
    assert g1_theta0(lam, c, k) == pytest.approx(direct, rel=1e-14)


def test_exactly_one_of_c_and_log_c():
    with pytest.raises(ValueError):
        g1_theta0(1.0, 1.0, 2.0, log_c=0.0)
    with pytest.raises(ValueError):
        g1_approx(0.1, 1.0, k=2.0)


def test_piecewise_definition_against_direct_formula():
    lam, c, k = 1.7, 5.0, 3.0
    t0 = g1_theta0(lam, c, k)
    theta = np.linspace(0, np.pi / 2, 2001)
    direct = np.where(
        theta <= t0, 1.0, 1 + lam * (1 - np.exp(c * np.clip(theta - t0, 0, None) ** k))
    )
    np.testing.assert_allclose(
        g1_approx(theta, lam, c, k), np.clip(direct, 0, 1), rtol=0, atol=1e-13
    )


def test_reaches_zero_at_horizon_and_stays_in_unit_interval(g1_table):
    lam, c, k = (g1_table[n].to_numpy()[:, None] for n in ("lambda", "c", "k"))
    theta = np.linspace(0, np.pi / 2, 400)[None, :]
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        g = g1_approx(theta, lam, c, k)
    assert g.shape == (300, 400)
    assert np.all((g >= 0) & (g <= 1))
    np.testing.assert_allclose(g[:, -1], 0.0, atol=1e-9)
    # monotone non-increasing in theta
    assert np.all(np.diff(g, axis=1) <= 1e-12)


@pytest.mark.parametrize("c", [1e-8, 1e-3, 1.0, 1e20, 1e60, 1e110])
@pytest.mark.parametrize("k", [0.5, 3.0, 47.8, 354.0])
def test_finite_for_extreme_c(c, k):
    theta = np.linspace(-0.1, np.pi, 500)
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        t0 = g1_theta0(2.0, c, k)
        g = g1_approx(theta, 2.0, c, k)
    assert np.isfinite(t0)
    assert np.all(np.isfinite(g)) and np.all((g >= 0) & (g <= 1))
    np.testing.assert_allclose(g[theta >= np.pi / 2], 0.0, atol=1e-9)


def test_casadi_matches_numpy_and_gradient_matches_fd(g1_table):
    th, lam, lc, k = (ca.SX.sym(n) for n in ("th", "lam", "lc", "k"))
    expr = g1_approx(th, lam, k=k, log_c=lc, xp=CASADI)
    f = ca.Function("g1", [th, lam, lc, k], [expr, ca.gradient(expr, ca.vertcat(lam, lc, k))])
    rows = g1_table.iloc[::37]
    for _, r in rows.iterrows():
        t0 = g1_theta0(r["lambda"], r["c"], r["k"])
        p = np.array([r["lambda"], np.log(r["c"]), r["k"]])
        # angles where G1 = 0.7 and 0.3, so finite differences are not lost in rounding
        for target in (0.7, 0.3):
            u = np.log1p((1 - target) / r["lambda"])
            theta = t0 + np.exp((np.log(u) - p[1]) / p[2])
            val, grad = f(theta, *p)
            assert float(val) == pytest.approx(target, abs=1e-9)
            assert float(val) == pytest.approx(
                g1_approx(theta, p[0], k=p[2], log_c=p[1]), rel=1e-12, abs=1e-15
            )
            for j in range(3):
                fd = _richardson(lambda q, t=theta: g1_approx(t, q[0], k=q[2], log_c=q[1]), p, j)
                assert float(grad[j]) == pytest.approx(fd, rel=1e-6, abs=1e-9)


def _richardson(fun, p, j, rel_step=1e-5):
    """Central difference of ``fun`` in ``p[j]`` with one Richardson extrapolation step."""

    def central(h):
        pp, pm = p.copy(), p.copy()
        pp[j] += h
        pm[j] -= h
        return (fun(pp) - fun(pm)) / (2 * h)

    h = rel_step * abs(p[j])
    return (4 * central(h / 2) - central(h)) / 3
