"""The Mitsuba 3 SGD plugin (sgdstat.export.mitsuba_sgd) against the NumPy model; skips
without Mitsuba 3 (the ``render`` extra) or a working LLVM variant."""

import subprocess
import sys

import numpy as np
import pytest

from sgdstat.data.reference import CHANNELS, published_g1, published_params
from sgdstat.models.cook_torrance import brdf_dirs
from sgdstat.models.distributions import SGD_G1_APPROX


@pytest.fixture(scope="module")
def mi():
    mi = pytest.importorskip("mitsuba")
    # an LLVM that cannot compile Dr.Jit's kernels aborts the process: try it in another one
    probe = ("import mitsuba as mi, drjit as dr; mi.set_variant('llvm_ad_rgb'); "
             "print(dr.minimum(dr.maximum(mi.Float([0.5, 2.0]), 0.0), 1.0))")
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"Mitsuba's llvm_ad_rgb variant does not work here: {proc.stderr[-200:]}")
    mi.set_variant("llvm_ad_rgb")
    from sgdstat.export.mitsuba_sgd import register

    register()
    return mi


def _material(name):
    g1 = published_g1()
    rows = [g1[(g1.material == name) & (g1.channel == c)].iloc[0] for c in CHANNELS]
    return ([published_params(name, c) for c in CHANNELS],
            [{k: float(r[k]) for k in ("lambda", "c", "k")} for r in rows])


def _vectors(mi, d):
    return mi.Vector3f(*(mi.Float(np.ascontiguousarray(d[:, i], dtype=np.float32))
                         for i in range(3)))


def _directions(n, rng, max_theta):
    theta = rng.uniform(0, max_theta, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


def _bsdf_and_si(mi, name, wi):
    import drjit as dr

    from sgdstat.export.mitsuba_sgd import sgd_bsdf_dict

    params, g1 = _material(name)
    si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
    si.wi = _vectors(mi, wi)
    return mi.load_dict(sgd_bsdf_dict(params, g1)), si, params, g1


@pytest.mark.parametrize("name", ["alum-bronze", "blue-fabric", "dark-red-paint"])
def test_plugin_evaluates_our_model(mi, name):
    rng = np.random.default_rng(2)
    wi, wo = _directions(3000, rng, 1.35), _directions(3000, rng, 1.35)
    bsdf, si, params, g1 = _bsdf_and_si(mi, name, wi)
    got = np.array(bsdf.eval(mi.BSDFContext(), si, _vectors(mi, wo)))
    for ch in range(3):
        ours = brdf_dirs(SGD_G1_APPROX, {**params[ch], **g1[ch]}, wi, wo) * wo[:, 2]
        np.testing.assert_allclose(got[ch], ours, rtol=1e-3)  # float32 in Mitsuba


def test_sampling_matches_its_pdf_and_weights_are_eval_over_pdf(mi):
    n_t, n_p = 600, 300
    t = (np.arange(n_t) + 0.5) * (np.pi / 2) / n_t
    p = (np.arange(n_p) + 0.5) * 2 * np.pi / n_p
    tt, pp = (a.reshape(-1) for a in np.meshgrid(t, p, indexing="ij"))
    wo = np.stack([np.sin(tt) * np.cos(pp), np.sin(tt) * np.sin(pp), np.cos(tt)], -1)
    wi = np.tile([[np.sin(0.5), 0.0, np.cos(0.5)]], (len(wo), 1))
    bsdf, si, _, _ = _bsdf_and_si(mi, "dark-red-paint", wi)
    pdf = np.array(bsdf.pdf(mi.BSDFContext(), si, _vectors(mi, wo)))
    total = np.sum(pdf * np.sin(tt)) * (np.pi / 2 / n_t) * (2 * np.pi / n_p)

    rng = np.random.default_rng(4)
    bs, weight = bsdf.sample(mi.BSDFContext(), si, mi.Float(rng.random(len(wi), np.float32)),
                             mi.Point2f(*(mi.Float(rng.random(len(wi), np.float32))
                                          for _ in range(2))))
    ok = np.array(bs.pdf) > 0
    # the pdf's mass above the horizon is the share of samples that stay above it
    assert total == pytest.approx(ok.mean(), abs=0.005)
    f = np.array(bsdf.eval(mi.BSDFContext(), si, bs.wo))
    np.testing.assert_allclose(np.array(weight)[:, ok], f[:, ok] / np.array(bs.pdf)[ok],
                               rtol=1e-4)
