"""End-to-end posterior of a synthetic channel: fit, honest scale, sampling, outputs.

Slow (a maximum-likelihood fit and a converged chain). GGX on a reduced grid with the
likelihood's own iid noise (``cbrt(y) = cbrt(f) + sigma eps``), where the Laplace
approximation is accurate: the posterior mean must lie within 0.5 posterior sd of the
maximum-likelihood point and the posterior sd within 25% of the Laplace sd (iid noise on
~800 samples; the remaining differences are curvature of the likelihood) times the
square root of the sandwich's inflation, which must stay near 1 (no residual
correlation: at most 1.6 in every direction).
"""

import json

import numpy as np
import pytest

from sgdstat.fit.mle import fit_channel
from sgdstat.posterior.ensemble import SamplerConfig
from sgdstat.posterior.sampler import sample_posterior
from sgdstat.posterior.sbc_brdf import SBC_PRIORS, BRDFSimulation, _simulate_channel


@pytest.mark.slow
def test_synthetic_channel_posterior(tmp_path):
    sim = BRDFSimulation(model="ggx", dims=(8, 8, 16))
    truth = {"rho_d": 0.2, "rho_s": 0.8, "alpha": 0.15, "F0": 0.3, "F1": 0.1, "sigma": 0.01}
    data, _ = _simulate_channel(sim, truth, np.random.default_rng(0))
    fit = fit_channel(data, "ggx", "gaussian_cbrt", subsample=None)
    res = sample_posterior(data, "ggx", "gaussian_cbrt", fit.params, prior_config=SBC_PRIORS,
                           seed=3, config=SamplerConfig(progress=False),
                           backend_path=tmp_path / "chain.h5")
    d = res.diagnostics
    assert d.converged, d.reason
    assert res.exactness.passed, res.exactness.reason
    assert np.all(res.scale.inflation < 1.6), res.scale.inflation
    assert res.n_sub == len(data)  # small data: the subsample is all samples
    t = res.table
    widen = np.sqrt(res.scale.inflation.max())
    for name in fit.params:
        mle = fit.params[name]
        assert abs(t.loc[name, "mean"] - mle) < 0.5 * t.loc[name, "sd"], name
        ratio = t.loc[name, "sd"] / fit.std_errors[name]
        assert 0.75 < ratio < 1.25 * widen, (name, ratio)
    assert res.coords.names == tuple(fit.names)
    idata = res.inference_data()
    idata.to_netcdf(tmp_path / "post.nc")
    report = json.loads(idata.posterior.attrs["sgdstat"])
    assert report["mode"]["converged"]
    assert report["scale"]["method"] == "sandwich" and report["converged"]
