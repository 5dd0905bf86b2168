"""Unit tests of sgdstat.posterior.priors."""

import warnings

import numpy as np
import pytest
from scipy import integrate, stats

from sgdstat.posterior.priors import (
    FresnelPolygon,
    HalfNormal,
    LogUniform,
    Prior,
    Uniform,
    default_priors,
    make_marginal,
)

SGD_NAMES = ("rho_d", "rho_s", "alpha", "p", "F0", "F1", "sigma")


@pytest.mark.parametrize(
    "dist, lo, hi",
    [
        (Uniform(0.0, 4.0), 0.0, 4.0),
        (LogUniform(1e-6, 2.0), 1e-6, 2.0),
        (HalfNormal(2.0), 0.0, np.inf),
    ],
)
def test_marginal_densities_integrate_to_one(dist, lo, hi):
    if isinstance(dist, LogUniform):  # integrate in log x: density * x
        total, _ = integrate.quad(
            lambda u: np.exp(dist.log_prob(np.exp(u)) + u), np.log(lo), np.log(hi)
        )
    else:
        total, _ = integrate.quad(lambda x: np.exp(dist.log_prob(x)), lo, hi)
    assert total == pytest.approx(1.0, abs=1e-8)


@pytest.mark.parametrize(
    "dist, cdf",
    [
        (Uniform(0.0, 4.0), stats.uniform(0, 4).cdf),
        (LogUniform(1e-6, 2.0), stats.loguniform(1e-6, 2.0).cdf),
        (HalfNormal(2.0), stats.halfnorm(scale=2.0).cdf),
    ],
)
def test_marginal_samples_follow_density(dist, cdf):
    x = dist.sample(np.random.default_rng(0), 4000)
    assert stats.kstest(x, cdf).pvalue > 0.01


def test_outside_support_is_minus_inf():
    assert Uniform(0, 4).log_prob(4.5) == -np.inf
    assert LogUniform(1e-6, 2).log_prob(0.0) == -np.inf
    assert HalfNormal(1.0).log_prob(-1e-3) == -np.inf
    assert FresnelPolygon().log_prob(0.5, -0.6) == -np.inf  # F0 - F1 = 1.1 > 1
    assert FresnelPolygon().log_prob(11.0, 10.5) == -np.inf  # F0 > f0_max
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert FresnelPolygon().log_prob(np.inf, np.inf) == -np.inf  # inf - inf: outside


def test_fresnel_polygon_is_normalised_and_samples_inside():
    f = FresnelPolygon(f0_max=10.0, f_normal_min=-0.1)
    assert f.area == pytest.approx(11.0)
    f0, f1 = f.sample(np.random.default_rng(1), 5000)
    assert np.all(np.isfinite(f.log_prob(f0, f1)))
    assert np.all(f1 >= -1.0) and np.all(f0 - f1 <= 1.0) and np.all(f0 >= 0)
    # Monte Carlo normalisation over the bounding box [0, 10] x [-1, 10.1]
    rng = np.random.default_rng(2)
    u0, u1 = rng.uniform(0, 10, 200_000), rng.uniform(-1, 10.1, 200_000)
    mc = np.mean(np.exp(f.log_prob(u0, u1))) * 10 * 11.1
    assert mc == pytest.approx(1.0, abs=0.02)  # binomial sd of the hit fraction ~ 0.002


def test_prior_sums_marginals_and_follows_names():
    prior = Prior(SGD_NAMES)
    draws = prior.sample(10, seed=3)
    assert tuple(draws) == SGD_NAMES
    lp = prior.log_prob(draws)
    assert lp.shape == (10,)
    expected = sum(
        make_marginal(default_priors()[n]).log_prob(draws[n]) for n in SGD_NAMES if n[0] != "F"
    )
    expected = expected + FresnelPolygon(**default_priors()["fresnel"]).log_prob(
        draws["F0"], draws["F1"]
    )
    np.testing.assert_allclose(lp, expected, rtol=1e-14)


def test_prior_is_seeded():
    a, b = Prior(SGD_NAMES).sample(5, seed=7), Prior(SGD_NAMES).sample(5, seed=7)
    for n in SGD_NAMES:
        np.testing.assert_array_equal(a[n], b[n])


def test_config_overrides_and_errors():
    prior = Prior(("rho_d", "sigma"), {"rho_d": {"dist": "halfnormal", "scale": 0.5}})
    assert prior.marginals["rho_d"] == HalfNormal(0.5)
    with pytest.raises(ValueError, match="no prior"):
        Prior(("rho_d", "unknown_param"))
    with pytest.raises(ValueError, match="F0 and F1"):
        Prior(("F0", "sigma"))
    with pytest.raises(ValueError, match="unknown prior dist"):
        make_marginal({"dist": "cauchy", "scale": 1.0})
    with pytest.raises(ValueError):
        Uniform(1.0, 1.0)
    with pytest.raises(ValueError):
        LogUniform(0.0, 1.0)


def test_clip_moves_values_onto_the_support_only_when_outside():
    prior = Prior(SGD_NAMES, {"sigma": {"dist": "loguniform", "low": 1e-3, "high": 0.05}})
    inside = prior.sample(3, seed=4)
    clipped = prior.clip(inside)
    for n in SGD_NAMES:
        np.testing.assert_array_equal(clipped[n], inside[n])
    outside = {
        **{n: v[:1] for n, v in inside.items()},
        "sigma": np.array([0.2]),
        "rho_s": np.array([-0.1]),
        "F0": np.array([12.0]),
        "F1": np.array([0.0]),
    }
    fixed = prior.clip(outside)
    assert np.isfinite(prior.log_prob(fixed)[0])
    assert fixed["sigma"][0] == 0.05 and fixed["rho_s"][0] == 0.0 and fixed["F0"][0] == 10.0
    assert fixed["F0"][0] - fixed["F1"][0] == 1.0  # F(0) clipped to its upper end


def test_default_priors_are_the_documented_ones():
    """The defaults of docs/posterior.md ("Priors"), from the model specs and NOISE_PRIORS."""
    assert default_priors() == {
        "rho_d": {"dist": "halfnormal", "scale": 1.0},
        "rho_s": {"dist": "halfnormal", "scale": 2.0},
        "fresnel": {"f0_max": 10.0, "f_normal_min": -0.1},
        "alpha": {"dist": "loguniform", "low": 1e-6, "high": 2.0},
        "p": {"dist": "uniform", "low": 0.0, "high": 4.0},
        "m": {"dist": "loguniform", "low": 1e-4, "high": 2.0},
        "sigma": {"dist": "loguniform", "low": 1e-4, "high": 10.0},
        "nu": {"dist": "loguniform", "low": 1.0, "high": 100.0},
    }
