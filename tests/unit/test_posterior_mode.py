"""The sampler's start: mode and Laplace covariance of the sampled density in z."""

import numpy as np
import pytest

from sgdstat.fit.likelihood import Likelihood
from sgdstat.fit.mle import fit_channel
from sgdstat.posterior.mode import posterior_mode
from sgdstat.posterior.priors import Prior
from sgdstat.posterior.sampler import LogPosterior, start_inside
from sgdstat.synth import NoiseModel, synthesize

TEMPER = 0.9


@pytest.fixture(scope="module")
def bounded():
    """SGD fit of silver-paint's blue channel, whose F0 ends on its bound 0."""
    material = synthesize("sgd", "silver-paint", dims=(20, 20, 40), noise=NoiseModel(sigma=0.05),
                          seed=3, name="silver-paint")
    data = material.channel("blue")
    fit = fit_channel(data, "sgd", subsample=None)
    full = Likelihood(data, "sgd")
    post = LogPosterior(None, full.space, Prior(full.space.names), temper=TEMPER)
    z0 = start_inside(full.space, post.prior, np.asarray(fit.z))
    return full, post, z0, np.asarray(fit.covariance), posterior_mode(full, post, z0)


def _density(full, post, z):
    """f(z) by the NumPy route: Likelihood.loglike plus the prior and Jacobian terms."""
    z = np.atleast_2d(z)
    base, natural = post.prior_and_jacobian(z)
    return base + post.temper * full.loglike({k: v[:, None] for k, v in natural.items()})


def test_fit_ends_on_the_bound(bounded):
    full, _, z0, fit_cov, _ = bounded
    j = full.space.names.index("F0")
    assert z0[j] < -15, "the maximum-likelihood F0 must sit on its bound (z moved by margin)"
    assert np.sqrt(fit_cov[j, j] / TEMPER) > 100, "its Laplace sd along z_F0 is then useless"


def test_mode_is_a_stationary_maximum_by_an_independent_route(bounded):
    """Central differences of the NumPy density: zero gradient, Hessian = -covariance^-1."""
    full, post, z0, _, mode = bounded
    assert mode.converged
    sd = np.sqrt(np.diag(mode.covariance))
    d = sd.size

    def f(z):
        return float(_density(full, post, z)[0])

    assert mode.log_density == pytest.approx(f(mode.z), rel=1e-12)
    assert mode.log_density > f(z0) + 1.0
    eye = np.eye(d)
    grad = np.array([(f(mode.z + 1e-3 * sd[j] * eye[j]) - f(mode.z - 1e-3 * sd[j] * eye[j]))
                     / 2e-3 for j in range(d)])  # d f / d (z_j / sd_j)
    assert np.max(np.abs(grad)) < 1e-3
    h = 1e-2
    scaled = np.empty((d, d))
    for i in range(d):
        for j in range(d):
            ei, ej = h * sd[i] * eye[i], h * sd[j] * eye[j]
            scaled[i, j] = -(f(mode.z + ei + ej) - f(mode.z + ei - ej) - f(mode.z - ei + ej)
                             + f(mode.z - ei - ej)) / (4 * h * h)
    precision = np.linalg.inv(mode.covariance) * np.outer(sd, sd)
    np.testing.assert_allclose(scaled, precision, atol=2e-3 * np.max(np.abs(precision)))


def test_mode_scale_is_finite_where_the_fit_is_on_a_bound(bounded):
    full, _, _, _, mode = bounded
    j = full.space.names.index("F0")
    assert np.sqrt(mode.covariance[j, j]) < 5.0


def test_start_outside_the_prior_is_refused(bounded):
    full, post, z0, _, _ = bounded
    z = z0.copy()
    z[full.space.names.index("sigma")] = np.log(1e3)  # prior: sigma ~ LogUniform(1e-4, 10)
    with pytest.raises(ValueError, match="not finite"):
        posterior_mode(full, post, z)


def test_prior_derivatives_match_closed_form(bounded):
    """rho_d ~ HalfNormal(1), rho_s ~ HalfNormal(2) with x = exp(z): f = z - exp(2z)/(2 s^2)."""
    from sgdstat.posterior.mode import _prior_derivatives

    full, post, _, _, mode = bounded
    value, grad, hess = _prior_derivatives(post, mode.z)
    assert value == pytest.approx(post.prior_and_jacobian(mode.z[None, :])[0][0], rel=1e-14)
    for name, scale in (("rho_d", 1.0), ("rho_s", 2.0)):
        j = full.space.names.index(name)
        e2z = np.exp(2 * mode.z[j])
        assert grad[j] == pytest.approx(1 - e2z / scale**2, rel=1e-6)
        assert hess[j, j] == pytest.approx(-2 * e2z / scale**2, rel=1e-4)
        others = [k for k in range(full.space.ndim) if k != j]
        np.testing.assert_allclose(hess[j, others], 0.0, atol=1e-6)
