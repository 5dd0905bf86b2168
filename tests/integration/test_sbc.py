"""Simulation-based calibration of the BRDF posterior, CI-sized (full runs: workflow `sbc`).

Each test runs >= 40 replications on a reduced grid (GGX, whose maximum-likelihood fit
is fast; the sampler, priors and likelihood are the same code paths as SGD). Marked slow
(a few minutes on one core).

Tolerances. With an exact posterior the ranks are uniform and the number of
replications whose 90% interval covers the truth is Binomial(R, 0.9). Each parameter
must pass the chi-square rank test at p > 0.001 and have a coverage count inside the
central 99.8% range of Binomial(R, 0.9) (for R = 40: 30..40 of 40); with 6 parameters
the family-wise false-alarm probability of a correct sampler is below 2 * 6 * 0.001 ~ 1%.
Seeds are fixed, so each outcome is deterministic.
"""

import numpy as np
import pytest

from sgdstat.posterior.sbc import binomial_band, run_variant

GRID = (6, 6, 12)
NREPS = 40
SETTINGS = dict(
    replications=NREPS, grid=GRID, seed=5, model="ggx", nsteps=800, burn=300, progress=False
)


@pytest.mark.slow
def test_sbc_iid_noise_is_calibrated():
    result = run_variant("iid", **SETTINGS)
    table = result.table(nbins=5)  # 5 groups of 20 rank values: 8 expected per group
    lo, hi = binomial_band(NREPS, 0.9, 0.002)
    for name, row in table.iterrows():
        assert row.pvalue > 0.001, (name, row.pvalue)
        assert lo <= row.coverage <= hi, (name, row.coverage)


@pytest.mark.slow
def test_correlated_noise_needs_the_power_correction():
    model_params = ["rho_d", "rho_s", "alpha", "F0", "F1"]
    corrected = run_variant("correlated_corrected", **SETTINGS).table(nbins=5)
    plain = run_variant("correlated_uncorrected", **SETTINGS).table(nbins=5)
    lo, _ = binomial_band(NREPS, 0.9, 0.002)
    cov_c = corrected.loc[model_params, "coverage"].to_numpy()
    cov_u = plain.loc[model_params, "coverage"].to_numpy()
    # corrected: every model parameter keeps coverage (at least the 99.9% lower bound);
    # uncorrected: clearly lower on average (iid likelihood over-counts correlated samples)
    assert np.all(cov_c >= lo), dict(zip(model_params, cov_c, strict=True))
    assert cov_u.mean() < cov_c.mean() - 0.1, (cov_u, cov_c)
