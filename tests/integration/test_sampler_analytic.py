"""Statistical correctness of the ensemble sampler on analytic targets (emcee-style).

Tolerances use the Monte Carlo error of the run itself: a posterior mean is within
``4 * sd / sqrt(ESS_bulk)`` of the truth, a variance within ``4 * var * sqrt(2 / ESS)``
(normal approximation of the sample variance), and each marginal passes a K-S test at
level 0.01 with the sample size taken as the bulk ESS (thinned MCMC draws are not iid).
Seeds are fixed, so the outcome is deterministic.
"""

import numpy as np
import pytest
from scipy import stats

from sgdstat.posterior.ensemble import SamplerConfig, laplace_walkers, run_ensemble
from sgdstat.posterior.moves import LaplaceProposal

MU = np.array([1.0, -2.0, 0.5])
COV = np.array([[1.0, 0.8, 0.2], [0.8, 2.0, -0.3], [0.2, -0.3, 0.5]])


def ks_pvalue_ess(x, cdf, ess):
    """K-S p-value of draws ``x`` against ``cdf`` with ``ess`` effective draws."""
    d = stats.kstest(x, cdf).statistic
    return float(stats.kstwo.sf(d, int(ess)))


def mvn_logp(z):
    d = np.asarray(z) - MU
    return -0.5 * np.einsum("ni,ij,nj->n", d, np.linalg.inv(COV), d)


# The Laplace proposal is deliberately wrong (shifted by half a standard deviation, half
# the covariance): the moves must sample the target whatever the proposal.
MISFIT = LaplaceProposal(MU + 0.5 * np.sqrt(np.diag(COV)), 0.5 * COV)


@pytest.mark.parametrize("moves", ["laplace", "de", "stretch"])
def test_correlated_gaussian_moments_and_marginals(moves):
    cfg = SamplerConfig(moves=moves, progress=False, max_steps=20000)
    init = laplace_walkers(MU, 0.5 * COV, cfg.nwalkers, mvn_logp, seed=11)
    res = run_ensemble(mvn_logp, init, ("a", "b", "c"), seed=12, config=cfg, laplace=MISFIT)
    d = res.diagnostics
    assert d.converged, d.reason
    flat = res.flat()
    ess = d.ess_bulk
    sd = np.sqrt(np.diag(COV))
    assert np.all(np.abs(flat.mean(0) - MU) < 4 * sd / np.sqrt(ess))
    assert np.all(np.abs(flat.var(0) - np.diag(COV)) < 4 * np.diag(COV) * np.sqrt(2 / ess))
    for i in range(3):
        assert ks_pvalue_ess(flat[:, i], stats.norm(MU[i], sd[i]).cdf, ess[i]) > 0.01


def test_a_far_off_proposal_is_refitted_between_chunks():
    """Proposal 3 sd off with 1/20 of the covariance: the refits at the chunk boundaries
    move it onto the target, and the draws have the target's moments and marginals."""
    cfg = SamplerConfig(progress=False, chunk=200, max_steps=20000)
    far = LaplaceProposal(MU + 3.0 * np.sqrt(np.diag(COV)), 0.05 * COV)
    init = laplace_walkers(MU, 0.5 * COV, cfg.nwalkers, mvn_logp, seed=13)
    res = run_ensemble(mvn_logp, init, ("a", "b", "c"), seed=14, config=cfg, laplace=far)
    d = res.diagnostics
    assert d.converged, d.reason
    flat, ess, sd = res.flat(), d.ess_bulk, np.sqrt(np.diag(COV))
    assert np.all(np.abs(flat.mean(0) - MU) < 4 * sd / np.sqrt(ess))
    assert np.all(np.abs(flat.var(0) - np.diag(COV)) < 4 * np.diag(COV) * np.sqrt(2 / ess))
    for i in range(3):
        assert ks_pvalue_ess(flat[:, i], stats.norm(MU[i], sd[i]).cdf, ess[i]) > 0.01


B = 0.03  # twist of Haario et al.'s banana


def banana_logp(z):
    """Twisted Gaussian: x1 ~ N(0, 100), x2 + B (x1^2 - 100) ~ N(0, 1)."""
    z = np.asarray(z)
    u = z[:, 1] + B * (z[:, 0] ** 2 - 100.0)
    return -0.5 * (z[:, 0] ** 2 / 100.0 + u**2)


@pytest.mark.parametrize("moves", ["laplace", "de"])
def test_banana_untwisted_coordinates_are_standard_normal(moves):
    """The curved target is far from any Gaussian proposal (Var(x2) = 19, not 1)."""
    cfg = SamplerConfig(moves=moves, progress=False, max_steps=40000)
    cov = np.diag([100.0, 1.0])
    init = laplace_walkers(np.zeros(2), cov, cfg.nwalkers, banana_logp, seed=21)
    res = run_ensemble(banana_logp, init, ("x1", "x2"), seed=22, config=cfg,
                       laplace=LaplaceProposal(np.zeros(2), cov))
    d = res.diagnostics
    assert d.converged, d.reason
    flat = res.flat()
    u = np.column_stack([flat[:, 0] / 10.0, flat[:, 1] + B * (flat[:, 0] ** 2 - 100.0)])
    ess = d.ess_bulk
    for i in range(2):
        assert ks_pvalue_ess(u[:, i], stats.norm.cdf, ess[i]) > 0.01
    # Var(x2) = 1 + B^2 Var(x1^2) = 1 + B^2 * 2 * 100^2 = 19
    assert abs(flat[:, 1].mean()) < 4 * np.sqrt(19.0 / ess[1])
