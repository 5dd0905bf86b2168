"""Tests of the Mitsuba 3 export (sgdstat.export.mitsuba); the Mitsuba checks need the
optional ``render`` extra and skip without it."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy import integrate

from sgdstat.data.reference import CHANNELS
from sgdstat.export.mitsuba import average_fresnel, mitsuba_params, mitsuba_xml
from sgdstat.geometry import half_diff_from_dirs
from sgdstat.models.cook_torrance import specular
from sgdstat.models.fresnel import fresnel

FITS = {
    "ggx": {
        "red": dict(rho_d=0.05, rho_s=0.6, alpha=0.08, F0=0.9, F1=0.2),
        "green": dict(rho_d=0.03, rho_s=0.4, alpha=0.10, F0=0.3, F1=-0.4),
        "blue": dict(rho_d=0.02, rho_s=0.2, alpha=0.12, F0=1.5, F1=0.6),
    },
    "beckmann": {
        "red": dict(rho_d=0.20, rho_s=0.05, m=0.20, F0=0.05, F1=0.0),
        "green": dict(rho_d=0.10, rho_s=0.04, m=0.25, F0=0.04, F1=0.01),
        "blue": dict(rho_d=0.05, rho_s=0.03, m=0.30, F0=0.03, F1=-0.02),
    },
}
ROUGHNESS = {"ggx": "alpha", "beckmann": "m"}


def test_average_fresnel_is_the_cosine_weighted_mean():
    F0, F1 = np.array([0.0, 0.3, 6.05524]), np.array([0.1, -0.4, 5.05524])
    closed = F0 + (1 - F0) / 21 - 2 * F1 / 3  # 2 int mu (1 - mu)^5 = 1/21, 2 int mu^2 = 2/3
    np.testing.assert_allclose(average_fresnel(F0, F1), closed, rtol=1e-14)
    quad = [integrate.quad(lambda mu, a=a, b=b: 2 * mu * fresnel(mu, a, b), 0, 1)[0]
            for a, b in zip(F0, F1, strict=True)]
    np.testing.assert_allclose(average_fresnel(F0, F1), quad, rtol=1e-12)


@pytest.mark.parametrize("model", ["ggx", "beckmann"])
def test_xml_is_well_formed_and_holds_the_parameters(model):
    root = ET.fromstring(mitsuba_xml("mat", model, FITS[model]))
    assert root.tag == "scene" and root.get("version") == "3.0.0"
    blend = root.find("bsdf")
    assert blend.get("type") == "blendbsdf" and blend.get("id") == f"mat_{model}"
    w = float(blend.find("float[@name='weight']").get("value"))
    diffuse, conductor = blend.findall("bsdf")
    assert (diffuse.get("type"), conductor.get("type")) == ("diffuse", "roughconductor")
    assert conductor.find("string[@name='distribution']").get("value") == model
    assert conductor.find("string[@name='material']").get("value") == "none"

    def rgb(node, name):
        return np.array([float(v) for v in node.find(f"rgb[@name='{name}']").get("value")
                        .split(",")])

    fit = [FITS[model][c] for c in CHANNELS]
    rho_d = np.array([f["rho_d"] for f in fit])
    rough = np.array([f[ROUGHNESS[model]] for f in fit])
    f_avg = np.array([f["F0"] + (1 - f["F0"]) / 21 - 2 * f["F1"] / 3 for f in fit])
    spec = 4 * np.array([f["rho_s"] for f in fit]) * f_avg / np.pi
    np.testing.assert_allclose((1 - w) * rgb(diffuse, "reflectance"), rho_d, rtol=1e-14)
    np.testing.assert_allclose(w * rgb(conductor, "specular_reflectance"), spec, rtol=1e-14)
    assert float(conductor.find("float[@name='alpha']").get("value")) == pytest.approx(
        0.2126 * rough[0] + 0.7152 * rough[1] + 0.0722 * rough[2], rel=1e-12)
    largest = max(rgb(diffuse, "reflectance").max(), rgb(conductor, "specular_reflectance").max())
    assert largest == pytest.approx(spec.max() + rho_d.max(), rel=1e-12)


def test_params_edge_cases_and_errors():
    black = {c: dict(rho_d=0.0, rho_s=0.0, alpha=0.1, F0=0.0, F1=0.0) for c in CHANNELS}
    p = mitsuba_params("ggx", black)
    assert p["weight"] == 0.5 and p["reflectance"] == p["specular_reflectance"] == [0.0] * 3
    negative = {c: dict(rho_d=0.1, rho_s=0.5, alpha=0.1, F0=0.0, F1=0.1) for c in CHANNELS}
    p = mitsuba_params("ggx", negative)  # F_avg < 0: no specular part
    assert p["weight"] == 0.0 and p["specular_reflectance"] == [0.0] * 3
    np.testing.assert_allclose(p["reflectance"], [0.1] * 3)
    with pytest.raises(ValueError, match="no 'sgd' distribution"):
        mitsuba_params("sgd", black)
    with pytest.raises(ValueError, match="blue"):
        mitsuba_params("ggx", {c: black[c] for c in CHANNELS[:2]})


def _directions(n, rng, max_theta):
    theta = rng.uniform(0, max_theta, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


# float32 in Mitsuba; its Beckmann G1 is a rational approximation (0.35% per direction)
@pytest.mark.parametrize("model, rtol", [("ggx", 2e-4), ("beckmann", 1e-2)])
def test_mitsuba_loads_the_file_and_evaluates_our_model(tmp_path, model, rtol):
    mi = pytest.importorskip("mitsuba")
    mi.set_variant("scalar_rgb")
    path = tmp_path / f"mat_{model}.xml"
    path.write_text(mitsuba_xml("mat", model, FITS[model]))
    scene = mi.load_file(str(path))
    assert f"mat_{model}.weight.value" in mi.traverse(scene).keys()

    blend = ET.parse(path).getroot().find("bsdf")
    blend.set("version", "3.0.0")
    bsdf = mi.load_string(ET.tostring(blend, encoding="unicode"))
    alpha = float(blend.find("bsdf/float[@name='alpha']").get("value"))
    rng = np.random.default_rng(5)
    wi, wo = _directions(40, rng, 1.3), _directions(40, rng, 1.3)
    si = mi.SurfaceInteraction3f()
    got = []
    for a, b in zip(wi, wo, strict=True):
        si.wi = mi.Vector3f(*a)
        got.append(np.array(bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(*b))) / b[2])
    got = np.array(got)
    for ch, name in enumerate(CHANNELS):
        fit = {**FITS[model][name], ROUGHNESS[model]: alpha}
        f_avg = average_fresnel(fit["F0"], fit["F1"])
        # our BRDF with F replaced by F_avg: diffuse + F_avg * (the lobe with F = 1)
        lobe = specular(model, {**fit, "F0": 1.0, "F1": 0.0}, *half_diff_from_dirs(wi, wo)[:3])
        np.testing.assert_allclose(got[:, ch], fit["rho_d"] / np.pi + f_avg * lobe, rtol=rtol)
