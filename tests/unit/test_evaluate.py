"""Per-material metrics and the G1 refit over posterior draws, checked against values
recomputed from the data arrays, the fit file and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sgdstat.data.dataset import Material
from sgdstat.data.reference import CHANNELS, published_params, published_sgd
from sgdstat.data.synth import NoiseModel, synthesize
from sgdstat.evaluate import evaluate_material
from sgdstat.fit import FitResult, Likelihood
from sgdstat.models.cook_torrance import brdf
from sgdstat.pipeline import fit_material

DIMS = (8, 8, 16)
DATA = {"grazing_cut_deg": 80.0}


def _fit_at(material: Material, model: str, params_per_channel, kind="gaussian_cbrt") -> dict:
    """A fit JSON (FitResult layout) holding given parameters, noise at its ML value."""
    channels = {}
    for channel in CHANNELS:
        cd = material.channel(channel, grazing_cut_deg=80.0)
        like = Likelihood(cd, model, kind)
        nat = dict(params_per_channel[channel])
        nat["sigma"] = like.gaussian_sigma(nat)
        loglike = float(like.loglike(nat)) if nat["sigma"] > 0 else math.inf
        res = FitResult(
            material=material.name, channel=channel, model=model, kind=kind,
            names=list(like.space.names), params=nat, objective=float(like.objective(nat)),
            loglike=loglike, status="Solve_Succeeded", success=True, iterations=0,
            inf_du=0.0, kkt_residual=0.0, wall_time=0.0, n_samples=like.n,
            total_weight=like.total_weight, n_subsample=like.n, starts={}, active=[])
        channels[channel] = res.to_dict()
    return {"material": material.name, "model": model, "kind": kind, "channels": channels}


@pytest.fixture(scope="module")
def noisy():
    return synthesize("sgd", "green-plastic", dims=DIMS, seed=3, name="green-plastic",
                      noise=NoiseModel(kind="lognormal", sigma=0.05))


def test_true_parameters_on_noise_free_data_give_zero_error():
    material = synthesize("sgd", "green-plastic", dims=DIMS, noise=NoiseModel(kind="none"),
                          name="green-plastic")
    truth = {c: published_params("green-plastic", c) for c in CHANNELS}
    out = evaluate_material(material, {"sgd": _fit_at(material, "sgd", truth)}, data=DATA)
    for channel in CHANNELS:
        m = out["channels"][channel]["models"]["sgd"]
        assert m["cbrt_rms"] < 1e-12 and m["cosine_l2"] < 1e-12 and m["log_rms"] < 1e-12
        assert m["loglike"] == math.inf and m["bic"] == -math.inf
        # the data are the published model: the published metrics vanish too
        assert out["channels"][channel]["published"]["cbrt_rms"] < 1e-12
        assert out["channels"][channel]["published"]["loglike"] == math.inf


@pytest.fixture(scope="module")
def ggx_and_beckmann(noisy):
    """GGX and Beckmann fits of ``noisy`` and their metrics, evaluated together."""
    fits = {m: fit_material(noisy, m, data=DATA, subsample=0) for m in ("ggx", "beckmann")}
    return fits, evaluate_material(noisy, fits, data=DATA)


@pytest.mark.parametrize("model", ["ggx", "beckmann"])
def test_metrics_of_a_real_fit_match_the_data_arrays(noisy, ggx_and_beckmann, model):
    """Each model's metrics (the models of a channel share one geometry) are recomputed
    from the data arrays and a direct BRDF evaluation."""
    fits, out = ggx_and_beckmann
    fit = fits[model]
    assert out["kind"] == "gaussian_cbrt" and out["published"]
    for channel in CHANNELS:
        cd = noisy.channel(channel, grazing_cut_deg=80.0)
        entry = fit["channels"][channel]
        m = out["channels"][channel]["models"][model]
        f = brdf(model, entry["params"], cd.theta_h, cd.theta_d, cd.phi_d)
        r = np.cbrt(cd.value) - np.cbrt(f)
        assert m["cbrt_rms"] == pytest.approx(np.sqrt(np.mean(r**2)), rel=1e-12)
        # Gaussian cube-root objective = sum r^2 / (2 n): error = sqrt(2 objective)
        assert m["cbrt_rms"] == pytest.approx(math.sqrt(2 * entry["objective"]), rel=1e-9)
        cos_l2 = np.sqrt(np.mean(((cd.value - f) * cd.cos_i) ** 2))
        assert m["cosine_l2"] == pytest.approx(cos_l2, rel=1e-12)
        log_rms = np.sqrt(np.mean((np.log1p(cd.value * cd.cos_i) - np.log1p(f * cd.cos_i)) ** 2))
        assert m["log_rms"] == pytest.approx(log_rms, rel=1e-12)
        assert m["n_params"] == 6 and m["n_samples"] == len(cd)
        assert m["loglike"] == entry["loglike"]
        assert m["bic"] == pytest.approx(6 * math.log(len(cd)) - 2 * entry["loglike"], rel=1e-12)


def test_published_metrics_profile_the_noise(noisy):
    truth = {c: published_params("green-plastic", c) for c in CHANNELS}
    out = evaluate_material(noisy, {"sgd": _fit_at(noisy, "sgd", truth)}, data=DATA)
    for channel in CHANNELS:
        pub = out["channels"][channel]["published"]
        n = len(noisy.channel(channel, grazing_cut_deg=80.0))
        sigma = pub["cbrt_rms"]  # ML sigma of the Gaussian cube-root likelihood
        assert pub["noise"]["sigma"] == pytest.approx(sigma, rel=1e-9)
        expected = -0.5 * n * (1.0 + math.log(2 * math.pi * sigma**2))
        assert pub["loglike"] == pytest.approx(expected, rel=1e-9)
        assert pub["n_params"] == 7
        row = published_sgd().set_index(["material", "channel"]).loc[("green-plastic", channel)]
        assert pub["paper_error"] == row["error"] and pub["K"] == row["K"]
        # the fit file holds the same parameters: identical metrics
        ours = out["channels"][channel]["models"]["sgd"]
        assert ours["cbrt_rms"] == pytest.approx(pub["cbrt_rms"], rel=1e-12)


def test_other_cuts_than_the_fit_raise_naming_the_channel(noisy):
    truth = {c: published_params("green-plastic", c) for c in CHANNELS}
    fit = _fit_at(noisy, "sgd", truth)
    with pytest.raises(ValueError, match="green-plastic.*red.*used .* samples"):
        evaluate_material(noisy, {"sgd": fit}, data={"grazing_cut_deg": 60.0})


def test_mixed_likelihood_kinds_raise(noisy):
    truth = {c: published_params("green-plastic", c) for c in CHANNELS}
    a = _fit_at(noisy, "sgd", truth)
    b = _fit_at(noisy, "sgd", truth, kind="gaussian_log")
    b["model"] = "beckmann"
    with pytest.raises(ValueError, match="mix likelihood kinds"):
        evaluate_material(noisy, {"sgd": a, "beckmann": b}, data=DATA)
