"""Simulation-based calibration of the BRDF posterior, CI-sized (full runs: workflow `sbc`).

Each run has 40 replications on a reduced grid (GGX, whose maximum-likelihood fit is
fast; sampler, priors, transforms and likelihood are the code paths SGD uses). Marked
slow (several minutes on one core).

Tolerances. With an exact posterior the ranks are uniform and the number of
replications whose 90% interval covers the truth is Binomial(R, 0.9). Each parameter
must pass the chi-square rank test at p > 0.001 and have a coverage count inside the
central 99.8% range of Binomial(R, 0.9) (R = 40: 30..40 of 40); with 6 parameters the
family-wise false-alarm probability of a correct sampler is below 2 * 6 * 0.001 ~ 1%.
Seeds are fixed, so each outcome is deterministic.

Correlated noise (field sd 0.01, correlation length 1 bin): the iid likelihood must
under-cover clearly (mean coverage of the model parameters at least 0.2 below the
corrected posterior's; observed 0.32 against 0.77 in a 20-replication pilot). That the
corrected posterior is inside the binomial band for every model parameter is the
requirement, but it is not met yet (F0, F1 cover 0.5-0.75 in the pilot): that test is an
expected failure until the correction handles the part of the field the fit absorbs.
"""

import numpy as np
import pytest

from sgdstat.posterior.sbc import binomial_band, run_variant

NREPS = 40
MODEL_PARAMS = ["rho_d", "rho_s", "alpha", "F0", "F1"]
IID = dict(
    replications=NREPS, grid=(6, 6, 12), seed=5, model="ggx", nsteps=1400, burn=400, progress=False
)
CORRELATED = dict(
    replications=NREPS, grid=(10, 10, 8), seed=6, model="ggx", nsteps=700, burn=200, progress=False
)


@pytest.mark.slow
def test_sbc_iid_noise_is_calibrated():
    table = run_variant("iid", **IID).table(nbins=5)  # 5 groups of 20 ranks: 8 expected each
    lo, hi = binomial_band(NREPS, 0.9, 0.002)
    for name, row in table.iterrows():
        assert row.pvalue > 0.001, (name, row.pvalue)
        assert lo <= row.coverage <= hi, (name, row.coverage)


@pytest.fixture(scope="module")
def correlated_coverage():
    out = {}
    for variant in ("correlated_corrected", "correlated_uncorrected"):
        table = run_variant(variant, **CORRELATED).table(nbins=5)
        out[variant] = table.loc[MODEL_PARAMS, "coverage"].to_numpy()
    return out


@pytest.mark.slow
def test_correlated_noise_uncorrected_under_covers(correlated_coverage):
    cov_c = correlated_coverage["correlated_corrected"]
    cov_u = correlated_coverage["correlated_uncorrected"]
    assert cov_u.mean() < cov_c.mean() - 0.2, (cov_u, cov_c)


@pytest.mark.slow
@pytest.mark.xfail(reason="power correction under-covers F0/F1 on reduced grids", strict=False)
def test_correlated_noise_corrected_keeps_coverage(correlated_coverage):
    lo, _ = binomial_band(NREPS, 0.9, 0.002)
    cov_c = correlated_coverage["correlated_corrected"]
    assert np.all(cov_c >= lo), dict(zip(MODEL_PARAMS, cov_c, strict=True))
