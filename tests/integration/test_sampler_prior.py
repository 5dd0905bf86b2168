"""With a flat likelihood the sampled posterior is the prior: checks coordinates + Jacobian.

Samples ``prior * |Jacobian|`` in the sampler's box coordinates
(:class:`sgdstat.posterior.density.Coordinates`) with a zero log-likelihood and compares
each natural marginal with the prior's by a K-S test at level 0.01, sample size = the
run's bulk
ESS (thinned MCMC draws are not iid). A wrong Jacobian term shifts mass towards a bound
and fails this test. Slow (about a minute: the convergence criteria need long chains).
"""

import numpy as np
import pytest
from scipy import stats

from sgdstat.fit.transforms import parameter_space
from sgdstat.posterior.density import LogPosterior
from sgdstat.posterior.ensemble import SamplerConfig, laplace_walkers, run_ensemble
from sgdstat.posterior.priors import Prior
from sgdstat.posterior.summary import natural_draws

CDFS = {
    "rho_d": stats.halfnorm(scale=1.0).cdf,
    "rho_s": stats.halfnorm(scale=2.0).cdf,
    "alpha": stats.loguniform(1e-6, 2.0).cdf,
    "p": stats.uniform(0.0, 4.0).cdf,
    "F0": stats.uniform(0.0, 10.0).cdf,
    "sigma": stats.loguniform(1e-4, 10.0).cdf,
}


def flat_loglike(natural):
    return np.zeros(np.asarray(natural["sigma"]).shape[0])


@pytest.mark.slow
@pytest.mark.parametrize("model", ["sgd", "ggx"])
def test_prior_is_recovered_in_natural_coordinates(model):
    space = parameter_space(model, "gaussian_cbrt")
    prior = Prior(space.names)
    post = LogPosterior(flat_loglike, space, prior)
    start = post.coords.from_natural({k: float(v[0]) for k, v in prior.sample(1, seed=0).items()})
    cfg = SamplerConfig(moves="de", progress=False, max_steps=30000)  # no mode to propose from
    init = laplace_walkers(start, 0.1 * np.eye(space.ndim), cfg.nwalkers, post, seed=1)
    res = run_ensemble(post, init, space.names, seed=2, config=cfg)
    d = res.diagnostics
    assert d.converged, d.reason
    nat = natural_draws(post.coords, res.kept())
    ess = dict(zip(space.names, d.ess_bulk, strict=True))
    checks = {n: (nat[n].ravel(), CDFS[n]) for n in space.names if n in CDFS}
    checks["F(0)"] = ((nat["F0"] - nat["F1"]).ravel(), stats.uniform(-0.1, 1.1).cdf)
    ess["F(0)"] = min(ess["F0"], ess["F1"])
    for name, (x, cdf) in checks.items():
        dstat = stats.kstest(x, cdf).statistic
        assert stats.kstwo.sf(dstat, int(ess[name])) > 0.01, (name, dstat, ess[name])
