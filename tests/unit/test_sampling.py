"""Tests of the seed importance sampling (sgdstat.models.sampling), issue item 8."""

import importlib.util

import numpy as np
import pytest
from scipy import integrate, stats

from sgdstat.data.reference import published_sgd
from sgdstat.geometry import half_diff_from_dirs
from sgdstat.models.cook_torrance import specular
from sgdstat.models.distributions import get_distribution
from sgdstat.models.ggx import ggx_D
from sgdstat.models.sampling import (
    directional_albedo,
    integrated_illumination,
    sample_cosine_hemisphere,
    sample_directions,
    sample_ggx_normals,
)

HAVE_SGD = all(
    importlib.util.find_spec(m) is not None
    for m in ("sgdstat.models.sgd", "sgdstat.models.sgd_table")
)


def _max_p_row():
    t = published_sgd()
    r = t.loc[t["p"].idxmax()]
    return {k: float(r[k]) for k in ("rho_d", "rho_s", "alpha", "p", "F0", "F1")}


# (model, params, theta_o, peaked, slow): "peaked" lobes are where importance sampling
# is meant to pay off; for broad lobes seen obliquely (roughness >~ 0.4) uniform
# hemisphere sampling has the smaller variance and only unbiasedness is asserted.
# Five sets run in the default suite (alpha = 1e-3 for GGX and SGD, SGD with p > 1);
# "slow" ones add coverage under -m slow.
CASES = [
    ("beckmann", dict(rho_d=0.2, rho_s=0.6, m=0.15, F0=0.9, F1=0.1), 0.6, True, False),
    ("beckmann", dict(rho_d=0.1, rho_s=0.8, m=1e-3, F0=0.5, F1=-0.2), 0.3, True, True),
    ("ggx", dict(rho_d=0.05, rho_s=1.0, alpha=1e-3, F0=1.0, F1=0.0), 0.4, True, False),
    ("ggx", dict(rho_d=0.3, rho_s=0.7, alpha=0.6, F0=0.2, F1=0.1), 1.2, False, False),
]
if HAVE_SGD:
    CASES += [
        ("sgd", dict(rho_d=0.1, rho_s=0.9, alpha=1e-3, p=0.6, F0=0.8, F1=0.1), 0.5, True, False),
        ("sgd", dict(rho_d=0.2, rho_s=0.5, alpha=0.05, p=1.2, F0=0.4, F1=-0.3), 0.9, True, False),
        ("sgd", _max_p_row(), 1.0, False, True),
    ]
IDS = [f"{c[0]}-{i}" for i, c in enumerate(CASES)]
ALL = [
    pytest.param(*c[:4], id=i, marks=[pytest.mark.slow] if c[4] else [])
    for i, c in zip(IDS, CASES, strict=True)
]
PEAKED = [pytest.param(*c[:3], id=i) for i, c in zip(IDS, CASES, strict=True) if c[3]]


def _gl_panels(a, b, panels, order=8):
    x, w = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(a, b, panels + 1)
    half = np.diff(edges)[:, None] / 2
    return ((edges[:-1, None] + half * (x + 1)).ravel(), (half * w).ravel())


def _specular_albedo_quadrature(model, params, theta_o, lighting=None):
    """int f_spec(i, o) cos theta_i L(i) di over the hemisphere, deterministically.

    Integration over the half vector h in spherical coordinates, di = 4 (o.h) dh, with
    theta_h = arctan(r s / (1 - s)) (r the lobe roughness) so sharp lobes are resolved:
    adaptive quad in s, composite Gauss-Legendre in phi_h over [0, pi] (symmetry), split
    where i crosses the horizon (cos phi_h = -cot theta_o cot 2 theta_h) so that each
    piece is smooth.
    """
    r = float(params[get_distribution(model).roughness_name])
    o = np.array([np.sin(theta_o), 0.0, np.cos(theta_o)])

    def inner(s):
        tau = s / (1 - s)
        th = np.arctan(r * tau)
        dth = r / (1 - s) ** 2 / (1 + (r * tau) ** 2)
        c_kink = -o[2] * np.cos(2 * th) / (o[0] * np.sin(2 * th)) if th > 0 else np.inf
        cuts = [0.0] + ([float(np.arccos(c_kink))] if abs(c_kink) < 1 else []) + [np.pi]
        nodes = [_gl_panels(a, b, 32) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
        phi, wphi = np.concatenate([x for x, _ in nodes]), np.concatenate([w for _, w in nodes])
        h = np.stack(
            [np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi), np.full_like(phi, np.cos(th))], -1
        )
        oh = h @ o
        i = 2 * oh[:, None] * h - o
        ok = (oh > 0) & (i[:, 2] > 0)
        f = np.zeros_like(phi)
        if ok.any():
            ang = half_diff_from_dirs(i[ok], o)[:3]
            val = specular(model, params, *ang) * i[ok, 2] * 4 * oh[ok]
            if lighting is not None:
                val = val * lighting(i[ok])
            f[ok] = val
        return 2 * np.sum(f * wphi) * np.sin(th) * dth

    return integrate.quad(inner, 0, 1, epsabs=1e-10, epsrel=1e-8, limit=400)


@pytest.fixture(scope="module")
def quadrature_albedo():
    cache = {}

    def get(model, params, theta_o):
        key = (model, tuple(sorted(params.items())), theta_o)
        if key not in cache:
            spec, err = _specular_albedo_quadrature(model, params, theta_o)
            cache[key] = (params["rho_d"] + spec, err)
        return cache[key]

    return get


@pytest.mark.parametrize("model,params,theta_o,peaked", ALL)
def test_albedo_agrees_with_quadrature(model, params, theta_o, peaked, quadrature_albedo):
    ref, qerr = quadrature_albedo(model, params, theta_o)
    est = directional_albedo(model, params, theta_o, 10**6, np.random.default_rng(100))
    assert qerr < 0.1 * est.stderr
    assert abs(est.value - ref) <= 4 * est.stderr, (est, ref)
    comp = directional_albedo(
        model, params, theta_o, 2 * 10**5, np.random.default_rng(102), weights="component"
    )
    assert abs(comp.value - ref) <= 4 * comp.stderr, (comp, ref)


@pytest.mark.parametrize("model,params,theta_o", PEAKED)
def test_variance_lower_than_uniform(model, params, theta_o):
    est = directional_albedo(model, params, theta_o, 10**5, np.random.default_rng(103))
    uni = directional_albedo(
        model, params, theta_o, 10**5, np.random.default_rng(101), proposal="uniform"
    )
    assert est.stderr < uni.stderr


def test_ggx_normals_follow_returned_pdf():
    r = 0.3
    rng = np.random.default_rng(7)
    m, pdf = sample_ggx_normals(r, rng.random(200_000), rng.random(200_000))
    np.testing.assert_allclose(np.linalg.norm(m, axis=1), 1, atol=1e-14)
    theta = np.arccos(m[:, 2])
    edges = np.arctan(r * np.array([0, 0.2, 0.5, 1, 1.5, 2, 3, 5, 10, 1e3]))
    edges[-1] = np.pi / 2
    # expected bin masses: quadrature of D_GGX cos theta_m over each theta bin
    probs = np.array(
        [
            integrate.quad(lambda t: 2 * np.pi * ggx_D(t, r) * np.cos(t) * np.sin(t), a, b)[0]
            for a, b in zip(edges[:-1], edges[1:], strict=True)
        ]
    )
    assert probs.sum() == pytest.approx(1.0, abs=1e-9)
    counts = np.histogram(theta, edges)[0]
    assert stats.chisquare(counts, probs * counts.sum()).pvalue > 1e-3
    # the returned pdf is D_GGX cos theta_m at the sampled normals
    np.testing.assert_allclose(pdf, ggx_D(theta, r) * np.cos(theta), rtol=1e-12)
    # E[g / pdf] = int g dw for g = cos^2 (bounded weight): 2 pi / 3
    w = m[:, 2] ** 2 / pdf
    assert abs(w.mean() - 2 * np.pi / 3) < 4 * w.std() / np.sqrt(w.size)


def test_cosine_hemisphere():
    rng = np.random.default_rng(8)
    w = sample_cosine_hemisphere(rng.random(100_000), rng.random(100_000))
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), 1, atol=1e-14)
    # cos theta has density 2 c on [0, 1]: cos^2 theta is uniform
    assert stats.kstest(w[:, 2] ** 2, "uniform").pvalue > 1e-3


def test_diffuse_only_weights_are_exact():
    p = dict(rho_d=0.4, rho_s=0.0, m=0.2, F0=0.5, F1=0.0)
    w, weight = sample_directions("beckmann", p, [0.3, 0.0, 0.9], 1000, 3)
    np.testing.assert_allclose(weight, 0.4, rtol=1e-15)
    assert np.all(w[:, 2] >= 0)


def test_seeded_reproducibility_and_errors():
    p = dict(rho_d=0.2, rho_s=0.5, alpha=0.2, F0=0.5, F1=0.0)
    a = directional_albedo("ggx", p, 0.3, 1000, np.random.default_rng(5))
    b = directional_albedo("ggx", p, 0.3, 1000, np.random.default_rng(5))
    assert a == b
    with pytest.raises(ValueError, match="proposal"):
        directional_albedo("ggx", p, 0.3, 10, 1, proposal="nope")
    with pytest.raises(ValueError, match="weights"):
        directional_albedo("ggx", p, 0.3, 10, 1, weights="nope")
    with pytest.raises(ValueError, match="positive"):
        directional_albedo("ggx", dict(p, rho_d=0.0, rho_s=0.0), 0.3, 10, 1)


def test_integrated_illumination_constant_light_is_albedo():
    p = dict(rho_d=0.2, rho_s=0.5, alpha=0.2, F0=0.5, F1=0.0)
    th = 0.7
    wo = [np.sin(th), 0.0, np.cos(th)]
    a = directional_albedo("ggx", p, th, 10_000, np.random.default_rng(9))
    i = integrated_illumination(
        "ggx", p, wo, lambda d: np.full(len(d), 2.5), 10_000, np.random.default_rng(9)
    )
    assert i.value == pytest.approx(2.5 * a.value, rel=1e-12)


@pytest.mark.parametrize(
    "model,params", [CASES[0][:2], CASES[3][:2]], ids=["beckmann", "ggx-rough"]
)
def test_integrated_illumination_agrees_with_quadrature(model, params):
    """Lighting L(i) = 1 + 3 i_x^2 (smooth, non-constant)."""
    light = lambda d: 1 + 3 * d[:, 0] ** 2  # noqa: E731
    th = 0.5
    wo = np.array([np.sin(th), 0.0, np.cos(th)])
    est = integrated_illumination(model, params, wo, light, 3 * 10**5, np.random.default_rng(11))
    # diffuse part: rho_d/pi int cos (1 + 3 sin^2 cos^2 phi) dw = rho_d (1 + 3/4)
    spec, qerr = _specular_albedo_quadrature(model, params, th, lighting=light)
    ref = params["rho_d"] * 1.75 + spec
    assert qerr < 0.1 * est.stderr
    assert abs(est.value - ref) <= 4 * est.stderr, (est, ref)
