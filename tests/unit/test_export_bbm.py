"""Tests of the bbm ``.fit`` writer and reader (sgdstat.export.bbm)."""

import numpy as np
import pytest

from sgdstat.data.reference import CHANNELS, published_g1, published_params
from sgdstat.export.bbm import bagher_inputs, bagher_line, parse_bagher_line, write_fit_file
from sgdstat.models.cook_torrance import brdf_dirs
from sgdstat.models.distributions import SGD_G1_APPROX
from sgdstat.models.g1_approx import g1_theta0
from sgdstat.models.sgd import sgd_K

# The alum-bronze line of bbm's published SGD fits: fits/bagher_sgd.fit of
# https://github.com/bsdfbenchmark/bbm (commit 9807fb3), a public file (the paper's numbers).
BBM_ALUM_BRONZE = (
    "alum-bronze = Aggregate(Lambertian(albedo = [0.0478786, 0.0313514, 0.0200638]), "
    "Bagher(albedo = [0.0364976, 0.664975, 0.268836], alpha = [0.014832, 0.0300126, "
    "0.0490339], p = [0.459076, 0.450056, 0.529272], eta = [[6.05524, 0.235756, 0.580647], "
    "[5.05524, 0.182842, 0.476088]], K = [46.3841, 24.5961, 14.8261], Lambda = [2.60672, "
    "2.97371, 2.7827], c = [1.12717e-07, 1.06401e-07, 5.27952e-08], k = [47.783, 36.2767, "
    "31.6066], theta0 = [0.205635, 0.066289, -0.0661091]))"
)


def _published(material):
    g1 = published_g1()
    rows = [g1[(g1.material == material) & (g1.channel == c)].iloc[0] for c in CHANNELS]
    return ([published_params(material, c) for c in CHANNELS],
            [{k: float(r[k]) for k in ("lambda", "c", "k", "theta0")} for r in rows])


def test_published_alum_bronze_equals_bbm_line():
    params, g1 = _published("alum-bronze")
    assert bagher_line("alum-bronze", params, g1, significant=6) == BBM_ALUM_BRONZE


def test_full_precision_line_round_trips():
    params, g1 = _published("brass")
    params = [{k: v * (1 + 1e-9 * (i + 1)) for i, (k, v) in enumerate(p.items())}
              for p in params]
    name, values = parse_bagher_line(bagher_line("brass", params, g1))
    assert name == "brass"
    for key in params[0]:
        assert values[key] == [p[key] for p in params]
    for key in g1[0]:
        assert values[key] == [g[key] for g in g1]
    assert values["K"] == [float(sgd_K(p["alpha"], p["p"])) for p in params]


def _bbm_bagher(v, ch, wi, wo):
    """bbm's Aggregate(Lambertian, Bagher) evaluated as its C++ sources write it
    (lambertian.h, microfacet.h with Cook's pi, sgd.h, bagher.h), from directions."""
    h = wi + wo
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    cos_h = h[..., 2]
    t = v["alpha"][ch] + (1 - cos_h**2) / cos_h**2 / v["alpha"][ch]
    D = v["K"][ch] * np.exp(-t) / t ** v["p"][ch] / (np.pi * cos_h**4)

    def g1(w):
        x = np.maximum(np.arccos(w[..., 2]) - v["theta0"][ch], 0.0)
        return np.where(x > 0, 1 + v["lambda"][ch] * (1 - np.exp(v["c"][ch] * x ** v["k"][ch])), 1)

    cos = 0.5 * (np.sum(wi * h, axis=-1) + np.sum(wo * h, axis=-1))
    F = v["F0"][ch] + (1 - v["F0"][ch]) * (1 - cos) ** 5 - v["F1"][ch] * cos
    spec = v["rho_s"][ch] * D * g1(wi) * g1(wo) * F / np.pi / (wi[..., 2] * wo[..., 2])
    return v["rho_d"][ch] / np.pi + spec


def _directions(n, rng, max_theta):
    theta = rng.uniform(0, max_theta, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


@pytest.mark.parametrize("material", ["alum-bronze", "chrome", "blue-fabric"])
def test_line_evaluates_to_our_model_in_bbm_form(material):
    params, g1 = _published(material)
    g1 = [{**g, "theta0": float(g1_theta0(g["lambda"], g["c"], g["k"]))} for g in g1]
    _, values = parse_bagher_line(bagher_line(material, params, g1))
    rng = np.random.default_rng(3)
    wi, wo = _directions(400, rng, 1.3), _directions(400, rng, 1.3)
    for ch in range(3):
        ours = brdf_dirs(SGD_G1_APPROX, {**params[ch], **g1[ch]}, wi, wo)
        np.testing.assert_allclose(_bbm_bagher(values, ch, wi, wo), ours, rtol=1e-10)


def test_parse_rejects_other_models_and_short_lists():
    with pytest.raises(ValueError, match="not a bbm"):
        parse_bagher_line("x = Lambertian(albedo = [0.1, 0.2, 0.3])")
    with pytest.raises(ValueError, match=r"k has 1 value\(s\)"):
        parse_bagher_line(BBM_ALUM_BRONZE.replace("k = [47.783, 36.2767, ", "k = ["))
    with pytest.raises(ValueError, match="no theta0"):
        parse_bagher_line(BBM_ALUM_BRONZE.replace("theta0", "theta1"))


def test_bagher_inputs_take_the_ml_fit_and_the_g1_point():
    fit = {"model": "sgd", "channels": {c: {"params": {"alpha": i}} for i, c in
                                        enumerate(CHANNELS)}}
    g1 = {c: {"point": {"lambda": i}} for i, c in enumerate(CHANNELS)}
    params, points = bagher_inputs(fit, g1)
    assert [p["alpha"] for p in params] == [0, 1, 2]
    assert [p["lambda"] for p in points] == [0, 1, 2]
    with pytest.raises(ValueError, match="needs an SGD fit"):
        bagher_inputs({**fit, "model": "ggx"}, g1)
    with pytest.raises(ValueError, match="blue"):
        bagher_inputs(fit, {c: g1[c] for c in CHANNELS[:2]})


def test_fit_file_has_comment_then_lines(tmp_path):
    path = tmp_path / "x.fit"
    write_fit_file(path, [BBM_ALUM_BRONZE], comment="made by\nsgdstat")
    assert path.read_text().splitlines() == ["# made by", "# sgdstat", BBM_ALUM_BRONZE]
