"""Held-out validation (sgdstat.validate) against the law of its own synthetic data."""

from __future__ import annotations

import numpy as np
import pytest

from sgdstat.data.merl_io import bin_angles
from sgdstat.data.reference import SGD_PARAMS, published_params
from sgdstat.data.synth import NoiseModel, synthesize
from sgdstat.validate import Block, channel_coverage, holdout_mask, validate_material

DIMS = (16, 16, 32)


def test_the_mask_holds_exactly_the_bins_of_the_block():
    block = Block("phi_d", 60.0, 90.0)
    mask = holdout_mask(DIMS, block)
    phi = np.degrees(bin_angles(DIMS)[2])
    assert mask.shape == DIMS
    np.testing.assert_array_equal(mask[0, 0], (phi >= 60.0) & (phi < 90.0))
    assert np.all(mask == mask[:1, :1, :])  # the same bins for every theta_h, theta_d


@pytest.mark.parametrize("sigma", [0.005, 0.02])
def test_coverage_of_the_true_law_is_its_level(sigma):
    """Draws all at the generating parameters: both bands are the noise's own 95% band."""
    truth = published_params("green-plastic", "red")
    material = synthesize("sgd", truth, dims=(30, 30, 60), seed=3,
                          noise=NoiseModel(kind="gaussian-cbrt", sigma=sigma))
    data = material.channel("red")
    draws = {k: np.full(400, v) for k, v in truth.items()} | {"sigma": np.full(400, sigma)}
    row = channel_coverage(data, "sgd", "gaussian_cbrt", draws, {**truth, "sigma": sigma},
                           level=0.95, ndraws=400, seed=1)
    n = row["n"]
    half = 4 * np.sqrt(0.95 * 0.05 / n)  # 4 binomial sd
    assert abs(row["plugin_coverage"] - 0.95) < half
    # the predictive band is the empirical one of 400 noise draws per sample: its 2.5% and
    # 97.5% quantiles have their own scatter, within 0.01 of the level at 400 draws
    assert abs(row["coverage"] - 0.95) < half + 0.01
    assert row["rms"] == pytest.approx(sigma, rel=0.05)


def test_a_misplaced_posterior_is_caught():
    truth = published_params("green-plastic", "red")
    material = synthesize("sgd", truth, dims=(30, 30, 60), seed=3,
                          noise=NoiseModel(kind="gaussian-cbrt", sigma=0.01))
    data = material.channel("red")
    wrong = {**truth, "rho_d": 1.5 * truth["rho_d"]}
    draws = {k: np.full(200, v) for k, v in wrong.items()} | {"sigma": np.full(200, 0.01)}
    row = channel_coverage(data, "sgd", "gaussian_cbrt", draws, {**wrong, "sigma": 0.01},
                           ndraws=200)
    assert row["coverage"] < 0.8 and row["plugin_coverage"] < 0.8


def test_validate_material_holds_out_the_block_and_reports_each_channel():
    truth = published_params("green-plastic", "red")
    material = synthesize("sgd", {k: truth[k] for k in SGD_PARAMS}, dims=(12, 12, 24), seed=4)
    out = validate_material(material, [Block("phi_d", 60.0, 90.0)], fit={"subsample": 0},
                            posterior={"nwalkers": 16, "max_steps": 1000, "subsample": 0},
                            seeds=[5], channels=["red"])
    (block,) = out["blocks"]
    assert block["block"] == "phi_d_60-90"
    row = block["channels"]["red"]
    held = holdout_mask(material.dims, Block("phi_d", 60.0, 90.0))
    full = material.channel("red")
    assert row["n"] == int(held[full.i, full.j, full.k].sum())
    assert row["n_fitted"] == len(full) - row["n"]
    assert 0.0 <= row["coverage"] <= 1.0 and 0.0 <= row["plugin_coverage"] <= 1.0
