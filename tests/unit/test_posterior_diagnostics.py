"""Unit tests of sgdstat.posterior.diagnostics."""

import arviz as az
import numpy as np
import pytest
from emcee.autocorr import integrated_time

from sgdstat.posterior.diagnostics import (
    ConvergenceCriteria,
    autocorr_times,
    burn_and_thin,
    diagnose,
)


def iid_chain(nsteps=2000, nwalkers=16, ndim=2, seed=0):
    return np.random.default_rng(seed).standard_normal((nsteps, nwalkers, ndim))


def test_autocorr_is_emcee_estimate():
    chain = iid_chain()
    np.testing.assert_array_equal(autocorr_times(chain), integrated_time(chain, tol=0, quiet=True))


def test_iid_chain_converges_and_matches_arviz():
    chain = iid_chain()
    d = diagnose(chain, np.full(16, 0.4), ("a", "b"))
    assert d.converged and d.reason == "converged"
    assert np.all(np.abs(d.tau - 1.0) < 0.2)
    kept = chain[d.burn :: d.thin]
    ds = az.convert_to_dataset({"a": kept[:, :, 0].T, "b": kept[:, :, 1].T})
    assert d.rhat[0] == pytest.approx(float(az.rhat(ds)["a"]), rel=1e-12)
    assert d.ess_bulk[1] == pytest.approx(float(az.ess(ds, method="bulk")["b"]), rel=1e-12)
    out = d.as_dict()
    assert set(out["tau"]) == {"a", "b"} and out["converged"]


def test_tail_ess_is_that_of_the_5_and_95_percent_quantiles():
    # Vehtari et al. (2021), section 4.3: the smaller ESS of the indicators I(x <= q) at the
    # 5% and 95% quantiles, each the split-chain ESS of a mean; ArviZ 1.x defaults to other
    # quantiles, so diagnose must name these
    rng = np.random.default_rng(7)
    walk = 0.05 * np.cumsum(rng.standard_normal((600, 16, 1)), axis=0)
    chain = walk + rng.exponential(size=(600, 16, 1))  # skewed and correlated
    d = diagnose(chain, np.full(16, 0.4), ("x",))
    kept = chain[d.burn :: d.thin, :, 0].T  # (chain, draw)
    ess_of_indicator = [
        float(az.ess(az.convert_to_dataset({"i": (kept <= np.quantile(kept, q)).astype(float)}),
                     method="mean")["i"])
        for q in (0.05, 0.95)
    ]
    assert d.ess_tail[0] == pytest.approx(min(ess_of_indicator), rel=1e-12)


def test_short_correlated_chain_is_flagged_with_reason():
    rng = np.random.default_rng(1)
    walk = np.cumsum(rng.standard_normal((300, 8, 1)), axis=0)  # random walk: huge tau
    d = diagnose(walk, np.full(8, 0.05), ("x",))
    assert not d.converged
    assert "tau_max" in d.reason and "R-hat x=" in d.reason and "acceptance" in d.reason


def test_burn_and_thin_rules():
    crit = ConvergenceCriteria()
    burn, thin = burn_and_thin(np.array([10.0, 20.0]), 5000, crit)
    assert burn == 60 and thin == 5
    assert burn_and_thin(np.array([1000.0]), 100, crit)[0] == 50  # capped at half
    with pytest.raises(ValueError, match="burn_tau"):
        ConvergenceCriteria(burn_tau=2.0)


def test_name_count_must_match():
    with pytest.raises(ValueError, match="names"):
        diagnose(iid_chain(ndim=2), np.full(16, 0.4), ("a",))


def test_stuck_walker_is_flagged_not_raised():
    chain = iid_chain(nsteps=1000, nwalkers=8, ndim=2, seed=3)
    chain[:, 0, 1] = 0.5  # walker 0 never moves in parameter b
    d = diagnose(chain, np.full(8, 0.3), ("a", "b"))
    assert not d.converged and "not finite" in d.reason
    assert d.burn == 500


def ar1_chains(phi, nchains, nsteps, ndim, seed):
    """Stationary AR(1) chains, ``array[nsteps, nchains, ndim]``, unit variance;
    integrated autocorrelation time ``(1 + phi) / (1 - phi)``."""
    rng = np.random.default_rng(seed)
    x = np.empty((nsteps, nchains, ndim))
    x[0] = rng.standard_normal((nchains, ndim))
    e = np.sqrt(1 - phi**2) * rng.standard_normal((nsteps, nchains, ndim))
    for t in range(1, nsteps):
        x[t] = phi * x[t - 1] + e[t]
    return x


@pytest.mark.parametrize("nchains, ess", [(32, 800), (32, 400), (16, 800)])
def test_split_rhat_follows_the_ess_relation_the_default_bound_relies_on(nchains, ess):
    # docs/posterior.md: the split R-hat of m chains holding ESS effective draws is about
    # sqrt(1 + 2 m / ESS) (Vats & Knudson 2021 with the split doubling m); checked on
    # AR(1) chains whose ESS is known in closed form, m * n / tau
    phi = 0.9
    tau = (1 + phi) / (1 - phi)
    nsteps = int(round(ess * tau / nchains))
    chain = ar1_chains(phi, nchains, nsteps, 200, seed=nchains + ess)
    ds = az.convert_to_dataset({f"x{i}": chain[:, :, i].T for i in range(200)})
    rhat = np.array([float(v) for v in az.rhat(ds).data_vars.values()])
    assert np.mean(rhat) == pytest.approx(np.sqrt(1 + 2 * nchains / ess), abs=0.006)


def test_diagnostics_record_and_name_the_bounds():
    chain = iid_chain()
    d = diagnose(chain, np.full(16, 0.4), ("a", "b"))
    assert (d.rhat_max, d.ess_min) == (1.02, 800.0)
    assert d.as_dict()["rhat_max"] == 1.02
    strict = diagnose(chain, np.full(16, 0.4), ("a", "b"),
                      ConvergenceCriteria(rhat_max=1.0, ess_min=1e6))
    assert not strict.converged
    assert "(needs < 1)" in strict.reason and "(needs > 1e+06)" in strict.reason
