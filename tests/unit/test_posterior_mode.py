"""The sampler's start: mode and Laplace covariance of the sampled density."""

import numpy as np
import pytest

from sgdstat.fit.likelihood import Likelihood
from sgdstat.fit.mle import fit_channel
from sgdstat.posterior.density import Coordinates, LogPosterior
from sgdstat.posterior.mode import posterior_mode
from sgdstat.posterior.priors import Prior
from sgdstat.posterior.sampler import start_inside
from sgdstat.synth import NoiseModel, synthesize

TEMPER = 0.9


@pytest.fixture(scope="module")
def bounded():
    """SGD fit of silver-paint's blue channel, whose F0 ends on its bound 0 (pinned)."""
    material = synthesize("sgd", "silver-paint", dims=(20, 20, 40),
                          noise=NoiseModel(kind="lognormal", sigma=0.05),
                          seed=3, name="silver-paint")
    data = material.channel("blue")
    fit = fit_channel(data, "sgd", subsample=None)
    full = Likelihood(data, "sgd")
    space = full.space
    fitted = space.project({n: np.array([fit.params[n]]) for n in space.names})
    coords = Coordinates(space, space.to_box(fitted).reshape(-1), space.active(fitted))
    post = LogPosterior(None, coords, Prior(space.names), temper=TEMPER)
    x0 = start_inside(coords, post.prior, coords.x_hat)
    return full, post, x0, posterior_mode(full, post, x0)


def _density(full, post, x):
    """f(x) by the NumPy route: Likelihood.loglike plus the prior and Jacobian terms."""
    x = np.atleast_2d(x)
    base, _ = post.prior_and_jacobian(x)
    natural = full.space.box_to_natural(post.likelihood_point(x))
    return base + post.temper * full.loglike({k: np.asarray(v)[:, None] for k, v in
                                              natural.items()})


def test_the_bound_is_pinned(bounded):
    full, post, x0, mode = bounded
    assert "F0" in post.coords.pinned and "F0" not in post.names
    assert post.coords.to_natural(mode.z[None])["F0"][0] == 0.0


def test_mode_is_a_stationary_maximum_by_an_independent_route(bounded):
    """Central differences of the NumPy density: zero gradient, Hessian = -covariance^-1."""
    full, post, x0, mode = bounded
    assert mode.converged
    sd = np.sqrt(np.diag(mode.covariance))
    d = sd.size

    def f(x):
        return float(_density(full, post, x)[0])

    assert mode.log_density == pytest.approx(f(mode.z), rel=1e-12)
    assert mode.log_density >= f(x0)
    eye = np.eye(d)
    grad = np.array([(f(mode.z + 1e-3 * sd[j] * eye[j]) - f(mode.z - 1e-3 * sd[j] * eye[j]))
                     / 2e-3 for j in range(d)])  # d f / d (x_j / sd_j)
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


def test_start_outside_the_prior_is_refused(bounded):
    full, post, x0, _ = bounded
    x = x0.copy()
    x[post.names.index("sigma")] = np.log(1e3)  # prior: sigma ~ LogUniform(1e-4, 10)
    with pytest.raises(ValueError, match="not finite"):
        posterior_mode(full, post, x)


def test_prior_derivatives_match_closed_form(bounded):
    """rho_d ~ HalfNormal(1), rho_s ~ HalfNormal(2), linear coordinates: f = -x^2 / (2 s^2)
    (+ const); sigma ~ LogUniform in log coordinates: flat (its Jacobian cancels the 1/x)."""
    from sgdstat.posterior.mode import _prior_derivatives

    full, post, _, mode = bounded
    value, grad, hess = _prior_derivatives(post, mode.z)
    assert value == pytest.approx(post.prior_and_jacobian(mode.z[None, :])[0][0], rel=1e-14)
    for name, scale in (("rho_d", 1.0), ("rho_s", 2.0)):
        j = post.names.index(name)
        assert grad[j] == pytest.approx(-mode.z[j] / scale**2, rel=1e-6)
        assert hess[j, j] == pytest.approx(-1.0 / scale**2, rel=1e-4)
        others = [k for k in range(len(post.names)) if k != j]
        np.testing.assert_allclose(hess[j, others], 0.0, atol=1e-6)
    j = post.names.index("sigma")
    assert grad[j] == pytest.approx(0.0, abs=1e-8)
