"""The control-variate subsample likelihood tracks the full likelihood near the optimum.

Points are box coordinates of the likelihood (``u``), drawn from the iid posterior's
Gaussian approximation around the fit, the region the sandwich-adjusted sampler visits.
"""

import numpy as np
import pytest

from sgdstat.data.reductions import subsample
from sgdstat.data.synth import NoiseModel, synthesize
from sgdstat.fit.likelihood import Likelihood
from sgdstat.fit.mle import fit_channel
from sgdstat.posterior.control_variate import loglike_derivatives, quadratic_correction


@pytest.fixture(scope="module")
def setting():
    material = synthesize(
        "ggx",
        "green-plastic",
        dims=(30, 30, 60),
        noise=NoiseModel(kind="lognormal", sigma=0.05),
        seed=3,
        name="green-plastic",
    )
    data = material.channel("red")
    fit = fit_channel(data, "ggx", subsample=None)
    full = Likelihood(data, "ggx")
    sub = Likelihood(subsample(data, 3000, seed=1), "ggx", space=full.space)
    u_hat = full.space.to_box(fit.params)
    cov_u = np.linalg.inv(-quadratic_correction(full, full, u_hat).l2)
    return full, sub, np.asarray(fit.z), np.asarray(fit.covariance), u_hat, cov_u


def test_derivatives_match_finite_differences(setting):
    """Exact gradient and Hessian against central differences one sd away from the optimum."""
    full, _, z_hat, cov, _, _ = setting
    sd = np.sqrt(np.diag(cov))
    z1 = z_hat + sd * np.linspace(-1.0, 1.0, z_hat.size)
    value, grad, hess = loglike_derivatives(full, z1)

    def ll(z):
        nat = {k: np.array([[float(v)]]) for k, v in full.space.to_natural(z).items()}
        return float(np.asarray(full.loglike(nat)).item())

    def grad_fd(z, j, h):
        e = np.zeros_like(z)
        e[j] = h
        return (ll(z + e) - ll(z - e)) / (2 * h)

    assert value == pytest.approx(ll(z1), rel=1e-12)
    for j in range(z1.size):
        assert grad[j] == pytest.approx(grad_fd(z1, j, 1e-3 * sd[j]), rel=1e-5)
    j, k = 0, z1.size - 1
    e = np.zeros_like(z1)
    e[k] = 1e-2 * sd[k]
    mixed = (grad_fd(z1 + e, j, 1e-2 * sd[j]) - grad_fd(z1 - e, j, 1e-2 * sd[j])) / (2 * e[k])
    assert hess[j, k] == pytest.approx(mixed, rel=1e-3)


def _loglike(lik, u):
    nat = {k: np.asarray(v)[:, None] for k, v in lik.space.box_to_natural(np.atleast_2d(u))
           .items()}
    return lik.loglike(nat)


def test_corrected_subsample_tracks_full_likelihood(setting):
    """Over the Laplace posterior bulk the corrected error is far below 1 nat, the raw is not."""
    full, sub, _, _, u_hat, cov = setting
    corr = quadratic_correction(full, sub, u_hat)
    rng = np.random.default_rng(0)
    u = u_hat + rng.multivariate_normal(np.zeros(u_hat.size), cov, size=64)
    l_full, l_sub = _loglike(full, u), _loglike(sub, u)
    raw = l_sub + corr.d0 - l_full
    assert np.ptp(raw) > 5.0, "the subsample alone must visibly distort the likelihood"
    assert np.max(np.abs(corr(u, l_sub) - l_full)) < 0.05


def test_taper_keeps_the_bulk_and_falls_off_outside(setting):
    """Inside r_inner the tapered value is the corrected subsample; beyond r_outer it is the
    full data's own quadratic expansion (the subsample value is not used), below the mode."""
    full, sub, _, _, u_hat, cov = setting
    plain = quadratic_correction(full, sub, u_hat, taper=False)
    tapered = quadratic_correction(full, sub, u_hat)
    rng = np.random.default_rng(1)
    bulk = u_hat + rng.multivariate_normal(np.zeros(u_hat.size), cov, size=32)
    l_sub = _loglike(sub, bulk)
    np.testing.assert_allclose(tapered(bulk, l_sub), plain(bulk, l_sub), rtol=0, atol=1e-9)
    direction = np.linalg.cholesky(cov) @ np.ones(u_hat.size) / np.sqrt(u_hat.size)
    far = u_hat + np.outer([20.0, 50.0, 1e3], direction)
    np.testing.assert_array_equal(tapered(far, np.full(3, np.nan)), tapered.full_expansion(far))
    assert np.all(tapered.full_expansion(far) < _loglike(full, u_hat)[0] - 100.0)
    mid = u_hat + np.outer(np.linspace(8.0, 16.0, 50), direction)
    assert np.all(np.isfinite(tapered(mid, _loglike(sub, mid))))


def test_no_spurious_mode_outside_the_bulk(setting):
    """Along random rays from the mode, the tapered likelihood at 4 to 40 standard radii stays
    below its value at the mode: the walkers have nowhere else to go."""
    full, sub, _, _, u_hat, cov = setting
    tapered = quadratic_correction(full, sub, u_hat)
    at_mode = tapered(u_hat, _loglike(sub, u_hat))[0]
    rng = np.random.default_rng(2)
    root = np.linalg.cholesky(cov)
    for _ in range(8):
        v = rng.standard_normal(u_hat.size)
        ray = u_hat + np.outer(np.linspace(4.0, 40.0, 60), root @ (v / np.linalg.norm(v)))
        assert np.all(tapered(ray, _loglike(sub, ray)) < at_mode)


@pytest.mark.parametrize("kind", ["gaussian_cbrt", "student_t_cbrt", "gaussian_log"])
@pytest.mark.parametrize("model", ["sgd", "beckmann", "ggx"])
def test_compiled_derivatives_match_symbolic_ad(model, kind):
    """The compiled route (box derivatives of the fit kernel chained to z) against CasADi
    AD of the symbolic log-likelihood in z."""
    from sgdstat.data.reference import published_params
    from sgdstat.data.synth import params_from_sgd
    from sgdstat.fit.kernel import compiler

    if compiler() is None:
        pytest.skip("needs a C compiler")
    data = synthesize(model, "green-plastic", dims=(12, 12, 24),
                      noise=NoiseModel(kind="lognormal", sigma=0.05),
                      seed=3, name="green-plastic").channel("red")
    lik = Likelihood(data, model, kind)
    nat = {**params_from_sgd(model, published_params("green-plastic", "red")),
           "sigma": 0.07, "nu": 5.0}
    z = lik.space.to_unconstrained({k: nat[k] for k in lik.space.names})
    value, grad, hess = loglike_derivatives(lik, z, "compiled")
    ref_value, ref_grad, ref_hess = loglike_derivatives(lik, z, "symbolic")
    assert value == pytest.approx(ref_value, rel=1e-12)
    np.testing.assert_allclose(grad, ref_grad, rtol=0, atol=1e-11 * np.max(np.abs(ref_grad)))
    np.testing.assert_allclose(hess, ref_hess, rtol=0, atol=1e-11 * np.max(np.abs(ref_hess)))
