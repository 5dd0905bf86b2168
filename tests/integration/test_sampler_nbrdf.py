"""Posterior of every channel of the ten NBRDF stand-ins: converged, exact, centred.

Slow (maximum-likelihood fit plus a converged chain per channel). Each channel is read
on a reduced grid (``nbrdf_merl_dir`` fixture), fitted with ``fit_channel`` and sampled
with ``sample_posterior`` at default settings (sandwich honest scale). Every channel must
converge with every split R-hat and bulk and tail ESS within the default bounds, pass
the exactness check against the full-data density, have the fit inside every 95%
interval of a free parameter and a posterior-median fit within 1.05 of the fit's
cube-root RMS (the workflow's real-data criteria, here on a reduced grid).
"""

import numpy as np
import pytest

from sgdstat.data.dataset import Material
from sgdstat.fit.likelihood import Likelihood
from sgdstat.fit.mle import fit_channel
from sgdstat.posterior.ensemble import SamplerConfig
from sgdstat.posterior.sampler import sample_posterior

GRID = (16, 16, 32)
MATERIALS = [
    "alum-bronze",
    "black-fabric",
    "blue-acrylic",
    "chrome",
    "gold-metallic-paint",
    "nickel",
    "pink-felt",
    "red-plastic",
    "violet-rubber",
    "white-paint",
]


def _rms(full, params):
    r = full.residuals({k: np.array([float(params[k])]) for k in full.space.names})
    return float(np.sqrt(np.mean(r**2)))


@pytest.mark.slow
@pytest.mark.parametrize("material", MATERIALS)
def test_every_channel_converges_or_is_flagged(nbrdf_merl_dir, material, tmp_path):
    mat = Material.from_file(nbrdf_merl_dir(material, GRID), name=material)
    for channel in range(3):
        data = mat.channel(channel)
        fit = fit_channel(data, "sgd", "gaussian_cbrt", subsample=5000, seed=channel)
        res = sample_posterior(data, "sgd", "gaussian_cbrt", fit.params, seed=channel,
                               config=SamplerConfig(progress=False),
                               backend_path=tmp_path / f"{channel}.h5")
        d = res.diagnostics
        assert d.converged, (channel, d.reason)
        assert (d.rhat_max, d.ess_min) == (1.02, 800.0)
        assert np.all(d.rhat < d.rhat_max) and np.all(d.ess_bulk > d.ess_min)
        assert np.all(d.ess_tail > d.ess_min)
        assert res.exactness.passed, res.exactness.reason
        t = res.table
        for name in res.coords.names:
            assert t.loc[name, "eti95_low"] <= fit.params[name] <= t.loc[name, "eti95_high"]
        full = Likelihood(data, "sgd")
        assert _rms(full, t["median"]) <= 1.05 * _rms(full, fit.params), channel
        assert set(t.index) >= {"alpha", "p", "K", "sigma"}
