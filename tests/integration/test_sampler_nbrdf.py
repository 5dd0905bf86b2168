"""Posterior of every channel of the ten NBRDF stand-ins: converged or flagged with a reason.

Slow (maximum-likelihood fit plus a converged chain per channel). Each channel is read
on a reduced grid (``nbrdf_merl_dir`` fixture), fitted with ``fit_channel`` and sampled
with ``sample_posterior`` at default settings (power correction). A channel passes when
its run is converged with every split R-hat and every bulk and tail ESS within the
default bounds (R-hat < 1.02, ESS > 800, recorded in the diagnostics), or when it is
flagged (``converged`` False) with a reason naming the failed criterion.
"""

import numpy as np
import pytest

from sgdstat.dataset import Material
from sgdstat.fit.mle import fit_channel
from sgdstat.posterior.sampler import SamplerConfig, sample_posterior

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


@pytest.mark.slow
@pytest.mark.parametrize("material", MATERIALS)
def test_every_channel_converges_or_is_flagged(nbrdf_merl_dir, material, tmp_path):
    mat = Material.from_file(nbrdf_merl_dir(material, GRID), name=material)
    for channel in range(3):
        data = mat.channel(channel)
        fit = fit_channel(data, "sgd", "gaussian_cbrt", seed=channel)
        res = sample_posterior(
            data,
            "sgd",
            "gaussian_cbrt",
            fit.z,
            fit.covariance,
            seed=channel,
            config=SamplerConfig(progress=False),
            backend_path=tmp_path / f"{channel}.h5",
        )
        d = res.diagnostics
        if d.converged:
            assert (d.rhat_max, d.ess_min) == (1.02, 800.0)
            assert np.all(d.rhat < d.rhat_max) and np.all(d.ess_bulk > d.ess_min)
            assert np.all(d.ess_tail > d.ess_min)
            assert d.reason == "converged"
        else:
            assert any(
                key in d.reason for key in ("tau_max", "R-hat", "ESS", "acceptance", "finite")
            )
        assert set(res.table.index) >= {"alpha", "p", "K", "sigma"}
