"""The subsample reconstruction of sgdstat.export.idata against the sampler's own subsample
(the whole InferenceData is tested on a real workflow output in tests/workflow)."""

import json

import numpy as np
import pytest

import sgdstat.data.reductions
from sgdstat.export.idata import sampler_subsample
from sgdstat.fit.mle import fit_channel
from sgdstat.posterior.ensemble import SamplerConfig
from sgdstat.posterior.sampler import sample_posterior
from sgdstat.posterior.sbc_brdf import BRDFSimulation, _simulate_channel


def test_reconstructed_subsample_is_the_one_the_sampler_used(tmp_path, monkeypatch):
    data, _ = _simulate_channel(
        BRDFSimulation(model="ggx", dims=(8, 8, 16)),
        {"rho_d": 0.2, "rho_s": 0.8, "alpha": 0.15, "F0": 0.3, "F1": 0.1, "sigma": 0.01},
        np.random.default_rng(0))
    fit = fit_channel(data, "ggx", "gaussian_cbrt", subsample=None)
    used = []
    original = sgdstat.data.reductions.subsample

    def recording(*args, **kwargs):
        used.append(original(*args, **kwargs))
        return used[-1]

    monkeypatch.setattr(sgdstat.data.reductions, "subsample", recording)
    result = sample_posterior(
        data, "ggx", "gaussian_cbrt", fit.params, n_sub=150, seed=12345,
        backend_path=tmp_path / "chain.h5", engine="symbolic",
        config=SamplerConfig(nwalkers=12, chunk=100, max_steps=100, progress=False))
    monkeypatch.undo()
    (tmp_path / "diagnostics.json").write_text(json.dumps(result.report()))
    assert len(used) == 1 and len(used[0]) == 150 < len(data)
    got = sampler_subsample(data, tmp_path)
    for column in ("i", "j", "k", "value", "count"):
        np.testing.assert_array_equal(getattr(got, column), getattr(used[0], column))


def test_missing_seed_or_size_names_the_file(tmp_path):
    import h5py

    (tmp_path / "diagnostics.json").write_text("{}")
    with pytest.raises(ValueError, match="diagnostics.json: no n_sub"):
        sampler_subsample(None, tmp_path)
    (tmp_path / "diagnostics.json").write_text('{"n_sub": 10}')
    with h5py.File(tmp_path / "chain.h5", "w") as fh:
        fh.create_group("mcmc")
    with pytest.raises(ValueError, match="chain.h5: no sampler seed"):
        sampler_subsample(None, tmp_path)
