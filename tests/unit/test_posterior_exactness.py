"""The exactness check: the exact full-data density against the sampler's, at draws.

A synthetic GGX channel (18 x 18 x 36 grid, about 7,800 samples, 5% log-normal noise, so
the Gaussian cube-root likelihood is misspecified and the sandwich adjustment is active).
The check must pass for the sampler's own density, and catch a density whose subsample
is wrong (no control variate on 300 samples, or a subsample whose values are off by 20%),
as well as draws centred away from the fit; the posterior builder must then sample again
with a larger subsample.
"""

import numpy as np
import pytest

from sgdstat.data.synth import NoiseModel, synthesize
from sgdstat.fit.likelihood import Likelihood
from sgdstat.fit.mle import fit_channel
from sgdstat.posterior.control_variate import quadratic_correction
from sgdstat.posterior.density import Coordinates, LogPosterior, batched_loglike
from sgdstat.posterior.ensemble import SamplerConfig
from sgdstat.posterior.exactness import check_exactness
from sgdstat.posterior.priors import Prior
from sgdstat.posterior.sampler import sample_posterior
from sgdstat.posterior.scale import honest_scale


@pytest.fixture(scope="module")
def channel():
    material = synthesize("ggx", "green-plastic", dims=(18, 18, 36),
                          noise=NoiseModel(kind="lognormal", sigma=0.05), seed=5,
                          name="green-plastic")
    data = material.channel("green")
    fit = fit_channel(data, "ggx", subsample=None)
    full = Likelihood(data, "ggx")
    space = full.space
    fitted = space.project({n: np.array([fit.params[n]]) for n in space.names})
    coords = Coordinates(space, space.to_box(fitted).reshape(-1), space.active(fitted))
    honest = honest_scale("sandwich", full, coords, np.column_stack([data.i, data.j, data.k]),
                          tuple(data.dims))
    prior = Prior(space.names)
    exact = LogPosterior(batched_loglike(full), coords, prior, adjustment=honest.adjustment)
    # draws of the adjusted posterior's Gaussian approximation around the fit
    rng = np.random.default_rng(3)
    u_cov = np.linalg.inv(-quadratic_correction(full, full, coords.y_hat).l2)
    c = honest.adjustment.matrix
    cov = np.linalg.solve(c, np.linalg.solve(c, u_cov).T)  # x - x_hat = C^-1 (u - u_hat)
    draws = rng.multivariate_normal(coords.x_hat, cov, size=200)
    draws = draws[np.isfinite(exact(draws))]
    return data, fit, full, coords, prior, honest, exact, draws


def test_the_exact_density_passes_its_own_check(channel):
    data, fit, full, coords, prior, honest, exact, draws = channel
    check = check_exactness(exact, draws, exact(draws) + 3.0, coords.x_hat)
    assert check.passed, check.reason
    assert check.sd < 1e-9 and check.ess_fraction > 0.999
    assert check.ml_gap >= 0  # the fit beats every draw
    assert check.gap_median == pytest.approx(check.gap_expected, rel=0.5)


def test_a_density_without_control_variate_on_a_small_subsample_is_caught(channel):
    from sgdstat.data.reductions import subsample

    data, fit, full, coords, prior, honest, exact, draws = channel
    small = Likelihood(subsample(data, 300, seed=1), "ggx", space=full.space)
    wrong = LogPosterior(batched_loglike(small), coords, prior, adjustment=honest.adjustment)
    check = check_exactness(exact, draws, wrong(draws), coords.x_hat)
    assert not check.passed
    assert check.sd > 0.2 and "sd of log p - log q" in check.reason


def test_a_subsample_with_wrong_values_is_caught_even_with_its_control_variate(channel):
    from sgdstat.data.reductions import subsample

    data, fit, full, coords, prior, honest, exact, draws = channel
    sub = subsample(data, 2000, seed=1)
    bad = Likelihood(sub.take(np.arange(len(sub)), value=1.2 * sub.value), "ggx",
                     space=full.space)
    cv = quadratic_correction(full, bad, coords.y_hat)
    wrong = LogPosterior(batched_loglike(bad), coords, prior, adjustment=honest.adjustment,
                         control_variate=cv)
    check = check_exactness(exact, draws, wrong(draws), coords.x_hat)
    assert not check.passed, check


def test_draws_centred_away_from_the_fit_fail_the_gap_criterion(channel):
    data, fit, full, coords, prior, honest, exact, draws = channel
    shifted = draws + 8.0 * (draws.std(axis=0) * np.eye(len(coords.names))[1])  # rho_s
    shifted = shifted[np.isfinite(exact(shifted))]
    check = check_exactness(exact, shifted, exact(shifted), coords.x_hat)
    assert not check.passed and "likelihood gap" in check.reason


def test_the_builder_resamples_with_a_larger_subsample_when_the_check_fails(channel,
                                                                           monkeypatch):
    """Within the iid posterior's reach of the fit the control variate repairs even a wrong
    subsample to second order, so the first run is sabotaged by dropping it (the raw
    subsample of 300 samples): the check must fail and the builder run again with 1,200."""
    import sgdstat.posterior.control_variate as control_variate

    data, fit, *_ = channel
    real = control_variate.quadratic_correction
    calls = []

    def none_first(full, sub, u_hat, **kw):
        calls.append(sub.n)
        return (lambda u, ll: ll) if len(calls) == 1 else real(full, sub, u_hat, **kw)

    monkeypatch.setattr(control_variate, "quadratic_correction", none_first)
    res = sample_posterior(data, "ggx", "gaussian_cbrt", fit.params, n_sub=300, seed=2,
                           config=SamplerConfig(progress=False, max_steps=3000))
    assert calls == [300, 1200]
    assert res.attempts == 2 and res.n_sub == 1200 and res.group == "mcmc_1200"
    assert res.exactness.passed, res.exactness.reason
    assert res.report()["attempts"] == 2
