"""Laplace approximation: the z Hessian by AD, by the box-coordinate chain rule and by FD agree."""

from __future__ import annotations

import numpy as np
import pytest

from sgdstat.fit.laplace import laplace_approximation, nll_box_derivatives, nll_hessian
from sgdstat.fit.likelihood import Likelihood
from sgdstat.fit.mle import IpoptProblem
from sgdstat.synth import NoiseModel, synthesize

TRUTH = {"rho_d": 0.15, "rho_s": 0.4, "alpha": 0.2, "F0": 0.1, "F1": 0.05}


@pytest.fixture(scope="module")
def channel():
    return synthesize("ggx", TRUTH, dims=(10, 10, 20),
                      noise=NoiseModel(kind="lognormal", sigma=0.05),
                      seed=5).channel(0)


def _nll_numpy(lik, z):
    nat = {k: float(v) for k, v in lik.space.to_natural(z).items()}
    return -lik.loglike(nat)


@pytest.mark.parametrize("kind", ["gaussian_cbrt", "student_t_cbrt"])
def test_hessian_routes_agree_with_finite_differences(channel, kind):
    lik = Likelihood(channel, "ggx", kind)
    space = lik.space
    nat = dict(TRUTH, sigma=0.02, nu=6.0)
    nat = {n: nat[n] for n in space.names}
    z = space.to_unconstrained(nat)
    h_ad = nll_hessian(lik, z)
    d, eps = space.ndim, 1e-4
    fd = np.zeros((d, d))
    for i in range(d):
        for j in range(d):
            ei, ej = np.eye(d)[i] * eps, np.eye(d)[j] * eps
            fd[i, j] = (_nll_numpy(lik, z + ei + ej) - _nll_numpy(lik, z + ei - ej)
                        - _nll_numpy(lik, z - ei + ej)
                        + _nll_numpy(lik, z - ei - ej)) / (4 * eps**2)
    scale = np.max(np.abs(h_ad))
    np.testing.assert_allclose(h_ad, fd, rtol=1e-4, atol=1e-6 * scale)
    names = space.model_names if kind == "gaussian_cbrt" else space.names
    prob = IpoptProblem(lik, names)
    y = space.to_box(nat)[prob.index]
    grad, hess = nll_box_derivatives(lik, nat, prob.gradient(y), prob.hessian(y))
    lap = laplace_approximation(lik, nat, box_derivatives=(grad, hess))
    np.testing.assert_allclose(lap.hessian, h_ad, rtol=1e-9, atol=1e-12 * scale)


def test_covariance_and_delta_method(channel):
    lik = Likelihood(channel, "ggx")
    space = lik.space
    nat = dict(TRUTH, sigma=0.02)
    lap = laplace_approximation(lik, nat)
    assert lap.positive_definite
    np.testing.assert_allclose(lap.covariance @ lap.hessian, np.eye(space.ndim), atol=1e-8)
    jac = space.dnatural_dz(lap.z)
    expect = np.sqrt(np.diag(jac @ lap.covariance @ jac.T))
    np.testing.assert_allclose(lap.std_errors, expect, rtol=1e-12)
    # sigma = exp(z_sigma): its standard error is sigma times that of z_sigma
    k = space.names.index("sigma")
    assert lap.std_errors[k] == pytest.approx(
        nat["sigma"] * np.sqrt(lap.covariance[k, k]), rel=1e-6)
