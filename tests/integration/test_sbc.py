"""Simulation-based calibration of the BRDF posterior, CI-sized (full runs: workflow `sbc`).

Each run has 40 replications on a reduced grid, through the workflow's own posterior
builder (GGX, whose maximum-likelihood fit is fast; honest scale, sampler, priors and
likelihood are the code paths SGD uses; the SGD calibration at 200 replications is the
workflow's ``sbc`` target, ``docs/results.md``). These run in CI: the three variants run
once per module, two at a time in their own processes (a few minutes on two cores; each
run is a deterministic function of its seed).

Tolerances. With an exact posterior the ranks are uniform and the number of
replications whose 90% interval covers the truth is Binomial(R, 0.9). Each parameter
must pass the chi-square rank test at p > 0.001 and have a coverage count inside the
central 99.8% range of Binomial(R, 0.9) (R = 40: 30..40 of 40); with 6 parameters the
family-wise false-alarm probability of a correct sampler is below 2 * 6 * 0.001 ~ 1%.
Seeds are fixed, so each outcome is deterministic.

Structured misfit (:data:`sgdstat.posterior.sbc.VARIANTS`: a correlated field of 3% of
the cube-root signal on top of the iid noise): the iid likelihood must under-cover
clearly (mean coverage of the model parameters at least 0.15 below the sandwich
posterior's). The sandwich posterior itself still under-covers there (its misfit law is
estimated from one field per replication, and the part of a field the fit absorbs is not
seen in the residuals): its coverage is reported by the workflow's ``sbc`` target
(``docs/results.md``), not asserted at a level it does not reach.
"""

import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import pytest

from sgdstat.posterior.sbc import binomial_band, run_variant

NREPS = 40
MODEL_PARAMS = ["rho_d", "rho_s", "alpha", "F0", "F1"]
IID = dict(
    replications=NREPS, grid=(6, 6, 12), seed=5, model="ggx", nsteps=1400, burn=400, progress=False
)
MISFIT = dict(
    replications=NREPS, grid=(12, 12, 24), seed=6, model="ggx", nsteps=700, burn=200,
    progress=False,
)
RUNS = {"iid": IID, "misfit": MISFIT, "misfit_none": MISFIT}


@pytest.fixture(scope="module")
def tables():
    """Rank tables (5 groups of 20 ranks: 8 expected each) of the :data:`RUNS` variants."""
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=2, mp_context=context) as pool:
        futures = {variant: pool.submit(run_variant, variant, **kwargs)
                   for variant, kwargs in RUNS.items()}
        return {variant: f.result().table(nbins=5) for variant, f in futures.items()}


def test_sbc_iid_noise_is_calibrated(tables):
    lo, hi = binomial_band(NREPS, 0.9, 0.002)
    for name, row in tables["iid"].iterrows():
        assert row.pvalue > 0.001, (name, row.pvalue)
        assert lo <= row.coverage <= hi, (name, row.coverage)


@pytest.fixture(scope="module")
def misfit_coverage(tables):
    return {variant: tables[variant].loc[MODEL_PARAMS, "coverage"].to_numpy()
            for variant in ("misfit", "misfit_none")}


def test_misfit_none_under_covers(misfit_coverage):
    cov_c = misfit_coverage["misfit"]
    cov_u = misfit_coverage["misfit_none"]
    assert cov_u.mean() < cov_c.mean() - 0.15, (cov_u, cov_c)

