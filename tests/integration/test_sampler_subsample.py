"""The subsampled, control-variate posterior against the posterior of all samples.

The workflow's sampler evaluates the likelihood on a stratified subsample corrected by
the second-order control variate (``sgdstat.posterior.control_variate``) around the
likelihood point of the mode of the sampled density (``sgdstat.posterior.mode``). Here
the same channel is sampled twice, with a subsample of 1,500 and with all 7,805 samples
(no control variate), from the same seed, with the iid likelihood (``scale="none"``, the
narrowest posterior, where a subsample's error shows most) and with the sandwich: every
parameter's median must agree within 0.1 posterior sd and every sd within 10%. The
channel is GGX silver-paint blue, whose ``F0`` sits on its bound 0 (the fit ends on it,
and the posterior holds it there).
"""

import numpy as np
import pytest

from sgdstat.fit.mle import fit_channel
from sgdstat.posterior.ensemble import SamplerConfig
from sgdstat.posterior.sampler import sample_posterior
from sgdstat.synth import NoiseModel, synthesize


@pytest.fixture(scope="module")
def channel():
    material = synthesize("ggx", "silver-paint", dims=(18, 18, 36),
                          noise=NoiseModel(kind="lognormal", sigma=0.05),
                          seed=5, name="silver-paint")
    data = material.channel("blue")
    return data, fit_channel(data, "ggx", subsample=None)


def _posterior(data, fit, n_sub, scale):
    return sample_posterior(data, "ggx", "gaussian_cbrt", fit.params, scale=scale, n_sub=n_sub,
                            seed=4, config=SamplerConfig(progress=False))


@pytest.mark.parametrize("scale", ["none", "sandwich"])
def test_subsample_posterior_matches_the_full_one(channel, scale):
    data, fit = channel
    assert fit.params["F0"] < 1e-6, "the fit must end on the F0 bound"
    sub = _posterior(data, fit, 1500, scale)
    full = _posterior(data, fit, len(data), scale)
    assert sub.n_sub == 1500 and full.n_sub == len(data)
    for res in (sub, full):
        assert res.diagnostics.converged, res.diagnostics.reason
        assert res.exactness.passed, res.exactness.reason
        assert res.report()["moves"] == "laplace"
        assert "F0" in res.scale.pinned
    for name in sub.coords.names:
        ref = full.table.loc[name]
        got = sub.table.loc[name]
        assert abs(got["median"] - ref["median"]) < 0.1 * ref["sd"], name
        assert 0.9 < got["sd"] / ref["sd"] < 1.1, (name, got["sd"] / ref["sd"])
    assert np.isfinite(sub.table.to_numpy(dtype=float)).all()
